"""The Python handle of the contact-dynamics core: parameter twin, validation, state and
counters, and failures reported as grancd errors rather than crashes."""

from __future__ import annotations

import dataclasses
import pathlib
import types
import typing

import numpy as np
import pytest

import grancd
from grancd import ConfigError, ContactSystem, SolverParams, box_walls, reports

MAT = grancd.NeoHookean(E=0.45e6, nu=0.34)


def two_disks(**params) -> ContactSystem:
    r = 0.005
    meshes = [
        grancd.disk_mesh(r, 16).translated((0.02, r + 1e-6)),
        grancd.disk_mesh(r, 16).translated((0.02, 3 * r + 3e-6)),
    ]
    return ContactSystem(
        meshes,
        MAT,
        1180.0,
        box_walls(0.04, 4 * r + 4e-6, top_velocity=0.01),
        friction=0.3,
        params=SolverParams(**params),
    )


def test_solver_params_are_the_native_schema() -> None:
    schema = grancd._core.solver_param_schema()
    fields = dataclasses.fields(SolverParams)
    assert [f.name for f in fields] == [s["name"] for s in schema]
    defaults = SolverParams().to_dict()
    types = {"float": float, "count": int, "flag": bool, "choice": str, "vector2": tuple}
    for spec in schema:
        value = defaults[spec["name"]]
        assert type(value) is types[spec["kind"]], spec["name"]
        assert value == (tuple(spec["default"]) if spec["kind"] == "vector2" else spec["default"])
        assert spec["unit"] and spec["doc"], spec["name"]
        assert (spec["kind"] == "choice") == bool(spec["choices"]), spec["name"]
        if spec["kind"] == "choice":
            assert value in spec["choices"]
        assert spec["name"] in SolverParams.__doc__
    # the knob added through the schema alone reaches the step (docs/method.md#nlgs)
    assert defaults["nlgs_inexact_check_every"] == 4


def test_static_types_of_the_schema_classes_are_current() -> None:
    """The typing view is generated from the schema; regenerate it (python -m grancd._typegen)
    when this fails, never edit it."""
    from grancd import _param_types, _typegen

    assert _typegen.render() == pathlib.Path(_param_types.__file__).read_text()
    # and it says what the run-time class has: names, defaults, spellings
    runtime = {f.name: f.default for f in dataclasses.fields(SolverParams)}
    static = {f.name: f.default for f in dataclasses.fields(_param_types.SolverParams)}
    assert static == runtime
    assert _param_types.SolverParams.__annotations__["nlgs_norm"] == (
        "Literal['quad', 'maxm', 'qm16']"
    )


def test_solver_params_are_checked_without_a_simulation() -> None:
    grancd._core.check_solver_params(SolverParams().to_dict())
    with pytest.raises(ConfigError, match=r"`solver.nlgs_norm`: l2 \(allowed: one of \"quad\""):
        grancd._core.check_solver_params({"nlgs_norm": "l2"})
    with pytest.raises(ConfigError, match="`solver.newton_max_iter`: True"):
        grancd._core.check_solver_params({"newton_max_iter": True})
    with pytest.raises(ConfigError, match="`solver.nlgs_inexact_check_every`: 0"):
        grancd._core.check_solver_params({"nlgs_inexact_check_every": 0})


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ({"theta": 0.3}, "`solver.theta`: 0.3 (allowed: 0.5 <= theta <= 1)"),
        ({"dt": -1e-4}, "`solver.dt`: -0.0001"),
        ({"nlgs_tol": float("nan")}, "`solver.nlgs_tol`"),
        ({"contact_law": "soft"}, "`solver.contact_law`: soft"),
        ({"nlgs_variant": "apgd"}, "`solver.nlgs_variant`: apgd"),
        ({"nlgs_relaxation": 2.5}, "`solver.nlgs_relaxation`: 2.5"),
        ({"j_min": 1.5}, "`solver.j_min`: 1.5"),
    ],
)
def test_bad_solver_parameters_are_named(change: dict, fragment: str) -> None:
    with pytest.raises(ConfigError) as err:
        two_disks(**change)
    assert fragment in str(err.value)


def test_unknown_parameter_key_is_rejected() -> None:
    @dataclasses.dataclass(frozen=True)
    class Extra(SolverParams):
        warp_speed: float = 9.0

    mesh = grancd.disk_mesh(0.005, 16).translated((0.02, 0.02))
    with pytest.raises(ConfigError, match="solver.warp_speed"):
        ContactSystem([mesh], MAT, 1180.0, box_walls(0.04, 0.04), params=Extra())


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"rho": 0.0}, "`material.rho`: 0.0"),
        ({"friction": -0.1}, "`contact.friction`: -0.1"),
        ({"friction": "rough"}, "`contact.friction`: 'rough'"),
        ({"element": "q4"}, "`material.element`: q4"),
        ({"mass": "heavy"}, "`material.mass`: heavy"),
    ],
)
def test_bad_system_inputs_are_named(kwargs: dict, fragment: str) -> None:
    args = {"rho": 1180.0, "friction": 0.0, "element": "t3", "mass": "lumped"} | kwargs
    mesh = grancd.disk_mesh(0.005, 16).translated((0.02, 0.02))
    with pytest.raises(ConfigError) as err:
        ContactSystem(
            [mesh],
            MAT,
            args["rho"],
            box_walls(0.04, 0.04),
            friction=args["friction"],
            element=args["element"],
            mass=args["mass"],
        )
    assert fragment in str(err.value)


def test_state_contacts_and_counters() -> None:
    system = two_disks(dt=1e-3, theta=1.0)
    system.advance(30)
    assert system.step == 30
    assert system.time == pytest.approx(0.03, rel=1e-12)
    c = system.contacts()
    n = len(c["candidate"])
    assert n > 0
    for key in ("node", "antagonist", "wall", "xi", "gap", "impulse_t", "impulse_n", "status"):
        assert c[key].shape == (n,)
    assert c["normal"].shape == (n, 2)
    np.testing.assert_allclose(np.linalg.norm(c["normal"], axis=1), 1.0, rtol=1e-12)
    # Coulomb cone holds on every contact, open contacts carry nothing
    assert np.all(np.abs(c["impulse_t"]) <= 0.3 * c["impulse_n"] * (1 + 1e-10) + 1e-300)
    assert np.all(c["impulse_n"] >= 0)
    assert np.all(c["impulse_n"][c["status"] == grancd.dynamics.OPEN] == 0)
    # between particles, non-symmetric detection: candidate has the higher index
    between = c["antagonist"] >= 0
    assert np.all(c["candidate"][between] > c["antagonist"][between])
    forces, normal = system.wall_forces()
    assert forces.shape == (4, 2) and normal.shape == (4,)
    report = system.last_report()
    for key in ("newton_iterations", "nlgs_sweeps", "time_nlgs", "max_penetration", "dt"):
        assert key in report
    assert report["newton_iterations"] >= 1
    totals = system.totals()
    assert totals["steps"] == 30
    assert totals["time_total"] > 0
    assert system.positions(1).shape == (system.meshes[1].n_nodes, 2)
    with pytest.raises(ConfigError, match="particle index 2 out of range"):
        system.positions(2)


def test_same_input_gives_same_numbers() -> None:
    a, b = two_disks(dt=1e-3, theta=1.0), two_disks(dt=1e-3, theta=1.0)
    a.advance(20)
    b.advance(20)
    for p in range(2):
        assert np.array_equal(a.positions(p), b.positions(p))
    assert np.array_equal(a.contacts()["impulse_n"], b.contacts()["impulse_n"])


def test_every_vector_width_gives_the_same_numbers() -> None:
    """The native kernels run their widest copy by default; the narrower ones give the same bits
    (docs/method.md#vector-width). A width that does not exist is a ConfigError naming it."""
    widest = grancd._core.vector_width()
    runs = []
    try:
        for width in ["baseline", "avx2", "avx512"]:
            grancd._core.set_vector_width(width)
            system = two_disks(dt=1e-3, theta=0.5)
            system.advance(20)
            runs.append(system)
        assert runs[0].contacts()["impulse_n"].max() > 0  # the disks are pressed together
        for other in runs[1:]:
            for p in range(2):
                assert np.array_equal(runs[0].positions(p), other.positions(p))
                assert np.array_equal(runs[0].velocities(p), other.velocities(p))
            assert np.array_equal(runs[0].contacts()["impulse_n"], other.contacts()["impulse_n"])
        with pytest.raises(grancd.ConfigError, match=r"vector_width.*sse9.*baseline, avx2 or"):
            grancd._core.set_vector_width("sse9")
    finally:
        assert grancd._core.set_vector_width(widest) == widest


def test_impact_is_cut_not_crashed() -> None:
    """A disk thrown at a wall at 30 m/s with a coarse step: the step is rejected and halved
    (counted), never a crash. The run is deterministic and is resolved: 2 rejections, h/4 after
    10 steps. (A step that cannot be resolved names its step: tests/test_run.py.)"""
    r = 0.005
    mesh = grancd.disk_mesh(r, 16).translated((0.02, 0.02))
    system = ContactSystem(
        [mesh], MAT, 1180.0, box_walls(0.04, 0.04), params=SolverParams(dt=5e-4, theta=0.5)
    )
    v = np.zeros((mesh.n_nodes, 2))
    v[:, 0] = 30.0
    system.set_state(0, mesh.nodes, v)
    system.advance(10)
    assert system.step == 10
    assert system.totals()["rejections"] >= 1
    assert system.dt < 5e-4


def test_a_smallest_step_that_inverts_an_element_is_rescued_and_counted() -> None:
    """One boundary node of a free disk moving inward at 6 m/s: q_n + h v_n pushes it through
    its element. With no cut allowed (``dt_min_factor = 1``) that step used to end the run; it
    is now solved on a last try started behind v_n, and every counter says so."""
    r, centre = 0.005, np.array([0.02, 0.02])
    mesh = grancd.disk_mesh(r, 24).translated(tuple(centre))
    params = SolverParams(dt=2e-4, theta=0.5, dt_min_factor=1.0)
    system = ContactSystem([mesh], MAT, 1180.0, box_walls(0.04, 0.04), params=params)
    node = int(mesh.boundary[0])
    v = np.zeros((mesh.n_nodes, 2))
    v[node] = -6.0 * (mesh.nodes[node] - centre) / r
    system.set_state(0, mesh.nodes, v)
    system.advance(1)
    report = system.last_report()
    assert (report["rescued"], report["rejections"], report["reversed_starts"]) == (True, 1, 1)
    assert report["dt"] == 2e-4
    totals = system.totals()
    assert (totals["rescued"], totals["rejected_element_inverted"]) == (1.0, 1.0)
    assert system.take_interval()["rescued"] == 1


def test_advance_to_refuses_a_time_it_would_never_reach() -> None:
    """The native loop holds no interpreter to check Ctrl-C: an infinite or NaN target would
    never return, so it is refused before any step."""
    mesh = grancd.disk_mesh(0.005, 16).translated((0.02, 0.02))
    system = ContactSystem([mesh], MAT, 1180.0, box_walls(0.04, 0.04))
    for bad in (float("inf"), float("nan")):
        with pytest.raises(grancd.ConfigError, match="invalid value for `time`"):
            system.advance_to(bad)
    assert system.step == 0


def test_a_native_panic_is_a_solver_error() -> None:
    """Every binding calls the core inside a guard that turns a panic (a bug) into
    grancd.SolverError with its message; pyo3's own PanicException derives from BaseException
    and would get past `except Exception` in a sweep."""
    with pytest.raises(grancd.SolverError, match=r"internal error in the native core \(please"):
        grancd._core._panic_inside_guard("a planted bug")
    try:
        grancd._core._panic_inside_guard("a planted bug")
    except Exception as err:  # noqa: BLE001 - what a sweep's worker catches
        assert "a planted bug" in str(err)


@pytest.mark.parametrize("predictor", ["constant", "adaptive"])
def test_checkpoint_round_trip_through_npz_is_bit_identical(tmp_path, predictor) -> None:
    reference = two_disks(dt=5e-4, predictor=predictor)
    reference.advance(40)
    np.savez(tmp_path / "state.npz", **reference.get_state())
    reference.advance(40)
    resumed = two_disks(dt=5e-4, predictor=predictor)
    with np.load(tmp_path / "state.npz") as f:
        resumed.set_state_all(dict(f))
    assert resumed.step == 40
    resumed.advance(40)
    assert len(reference.contacts()["candidate"]) > 0
    for p in range(2):
        assert np.array_equal(resumed.positions(p), reference.positions(p))
        assert np.array_equal(resumed.velocities(p), reference.velocities(p))
    assert np.array_equal(resumed.wall_forces()[1], reference.wall_forces()[1])


def test_corrupt_checkpoint_is_a_config_error() -> None:
    system = two_disks()
    state = system.get_state()
    state["dof_offsets"] = state["dof_offsets"][:-1]
    with pytest.raises(ConfigError, match="inconsistent"):
        system.set_state_all(state)
    with pytest.raises(ConfigError, match="lacks `clock`"):
        system.set_state_all({k: v for k, v in system.get_state().items() if k != "clock"})
    # a clock it could not run from is refused before any particle changes
    system.advance(2)
    before = [system.positions(p).copy() for p in range(2)]
    for clock in ([0.0, 0.0], [float("nan"), 1e-4], [0.0, -1e-4]):
        bad = system.get_state()
        bad["clock"] = np.array(clock)
        bad["positions"] = bad["positions"] + 1e-4
        with pytest.raises(ConfigError, match="must be finite with dt > 0"):
            system.set_state_all(bad)
        for p in range(2):
            np.testing.assert_array_equal(system.positions(p), before[p])


def test_checkpoint_of_another_format_is_refused() -> None:
    system = two_disks(dt=1e-3)
    system.advance(3)
    state = system.get_state()
    assert state["format"].tolist() == [2]
    newer = dict(state, format=np.array([3], dtype=np.int64))
    with pytest.raises(
        ConfigError, match=r"checkpoint format \[3\]; this grancd reads formats \[1, 2\]"
    ):
        system.set_state_all(newer)
    # refused before anything changed: the system continues from where it was
    assert system.step == 3
    system.set_state_all(state)
    assert system.step == 3


def test_checkpoint_of_format_1_is_read_without_velocity_increments() -> None:
    """Format 1 (and an unversioned checkpoint, which has its arrays) lacks the velocity
    increments of the adaptive predictor: it is read with none, and the next two steps rebuild
    them."""
    system = two_disks(dt=1e-3)
    system.advance(3)
    state = system.get_state()
    # two increments of each particle's DOFs, newest first
    dofs = np.diff(state["dof_offsets"])
    assert np.array_equal(np.diff(state["increment_offsets"]), 2 * dofs)
    old = {k: v for k, v in state.items() if k not in ("increments", "increment_offsets")}
    for format_1 in (
        dict(old, format=np.array([1], dtype=np.int64)),
        {k: v for k, v in old.items() if k != "format"},
    ):
        system.set_state_all(format_1)
        assert system.step == 3
        assert system.get_state()["increments"].size == 0
        system.advance(2)
        assert system.step == 5
        again = system.get_state()
        assert np.array_equal(np.diff(again["increment_offsets"]), 2 * dofs)
        assert np.isfinite(again["increments"]).all()
        system.set_state_all(state)
    with pytest.raises(ConfigError, match="inconsistent"):
        system.set_state_all(dict(old, format=np.array([2], dtype=np.int64)))


def test_interval_counters_sum_the_steps_since_the_last_call() -> None:
    """``take_interval`` returns the wall impulses, solver work and worst penetration of the
    steps since the previous call, and starts a new interval (what an output reports)."""
    system = two_disks(dt=2e-4, theta=1.0)
    system.advance(40)  # the stack is squeezed: both plates carry load
    system.take_interval()
    impulse = np.zeros(4)
    newton = sweeps = 0
    duration = penetration = 0.0
    for _ in range(12):
        system.advance(1)
        report = system.last_report()
        _, normal = system.wall_forces()
        impulse += normal * report["dt"]
        duration += report["dt"]
        newton += report["newton_iterations"]
        sweeps += report["nlgs_sweeps"]
        penetration = max(penetration, report["max_penetration"])
    interval = system.take_interval()
    assert impulse[0] > 0 and impulse[1] > 0
    assert interval["steps"] == 12
    assert interval["duration"] == pytest.approx(duration, rel=1e-14)
    np.testing.assert_allclose(interval["wall_normal_impulse"], impulse, rtol=1e-12)
    assert interval["newton_iterations"] == newton and interval["nlgs_sweeps"] == sweeps
    assert interval["max_penetration"] == penetration
    assert interval["wall_impulse"].shape == (4, 2)
    empty = system.take_interval()  # a new interval has begun
    assert empty["steps"] == 0 and empty["duration"] == 0.0
    assert not np.any(empty["wall_normal_impulse"])


def _conforms(value: object, hint: object) -> bool:
    """Whether ``value`` has the type ``hint`` of a report TypedDict (the forms they use)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if typing.is_typeddict(hint):
        return isinstance(value, dict) and _mismatches(value, hint) == []
    if hint is float:
        return type(value) is float
    if hint is int:
        return type(value) is int
    if hint is bool:
        return type(value) is bool
    if hint is str:
        return type(value) is str
    if origin in (typing.Union, types.UnionType):
        return any(_conforms(value, a) for a in args)
    if hint is type(None):
        return value is None
    if origin is list:
        return isinstance(value, list) and all(_conforms(v, args[0]) for v in value)
    if origin is tuple:
        return (
            isinstance(value, tuple)
            and len(value) == len(args)
            and all(_conforms(v, a) for v, a in zip(value, args, strict=True))
        )
    if origin is np.ndarray:
        dtype = typing.get_args(args[1])[0]
        return isinstance(value, np.ndarray) and value.dtype == np.dtype(dtype)
    raise AssertionError(f"no check for the annotation {hint!r}")


def _mismatches(d: dict, cls: type) -> list[str]:
    hints = typing.get_type_hints(cls)
    wrong = [f"{cls.__name__} lacks {k!r}" for k in sorted(set(d) - set(hints))]
    wrong += [f"{k!r} of {cls.__name__} missing" for k in sorted(set(hints) - set(d))]
    wrong += [
        f"{cls.__name__}[{k!r}] = {d[k]!r} is not {hints[k]}"
        for k in hints
        if k in d and not _conforms(d[k], hints[k])
    ]
    return wrong


def test_native_dicts_have_exactly_the_typed_keys_and_types() -> None:
    system = two_disks(dt=1e-3, theta=1.0)
    system.advance(30)
    checked = {
        "last_report": (system.last_report(), reports.StepReport),
        "take_interval": (system.take_interval(), reports.Interval),
        "totals": (system.totals(), reports.Totals),
        "native contacts": (system._native.contacts(), reports.NativeContacts),
        "contacts": (system.contacts(), reports.Contacts),
        "get_state": (system.get_state(), reports.Checkpoint),
    }
    assert len(system.contacts()["candidate"]) > 0  # the contact arrays are not empty
    wrong = [f"{name}: {m}" for name, (d, cls) in checked.items() for m in _mismatches(d, cls)]
    assert wrong == []
    # the check itself sees a missing key, an extra key and a wrong type
    report = dict(system.last_report())
    report["extra"] = report.pop("dt")
    report["step"] = 1.0
    assert len(_mismatches(report, reports.StepReport)) == 3
