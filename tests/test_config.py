"""Run configuration (grancd.config): presets, TOML round trips, layering and overrides, the hash,
derived boxes, and one clear message per invalid value (docs/configuration.md)."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import math
import re
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import grancd
from grancd import ContactSystem, NeoHookean, SolverParams, box_walls
from grancd.cli import check, main
from grancd.config import (
    _SECTION_TYPES,
    COUNTS,
    MAX_NODES,
    PAPER_FAST_SOLVER,
    PRESETS,
    SECTIONS,
    Config,
    ContactConfig,
    _dump_tables,
    _section_keys,
    _toml_key,
    _toml_value,
)
from grancd.config import _toml as tomllib
from grancd.errors import ConfigError
from grancd.mesh import default_triangles
from grancd.packing import PAPER_ASPECT, mesh_area_factor

PARTICLES = [[0.05, 0.05, 0.04], [0.15, 0.05, 0.04], [0.1, 0.1 + 0.2, 0.03]]


def explicit_config() -> Config:
    return Config.preset("smoke").with_overrides(
        {"packing.particles": PARTICLES, "box.width": 0.2, "box.height": 0.4}
    )


# ------------------------------------------------------------------------------ presets


def test_presets_load_and_validate() -> None:
    assert Config.presets() == ("quick", "paper", "paper-fast", "smoke") == tuple(PRESETS)
    for name in Config.presets():
        cfg = Config.preset(name)
        assert cfg.validate() is cfg
        assert isinstance(cfg.solver, SolverParams)
        assert cfg == Config.preset(name)


def test_unknown_preset_lists_the_presets() -> None:
    with pytest.raises(ConfigError, match="'large'.*quick, paper, paper-fast, smoke"):
        Config.preset("large")
    with pytest.raises(ConfigError, match="quick, paper, paper-fast, smoke"):
        Config.loads('preset = "large"\n')


def test_paper_fast_preset_differs_from_the_paper_preset_only_in_its_solver_changes() -> None:
    paper, fast = Config.preset("paper"), Config.preset("paper-fast")
    assert fast == paper.with_overrides(PAPER_FAST_SOLVER)
    assert (fast.solver.theta, fast.solver.dt) == (0.55, 2 * paper.solver.dt)
    # every other solver knob is the paper preset's
    assert dataclasses.replace(fast.solver, theta=0.5, dt=paper.solver.dt) == paper.solver
    # the same outputs at the same wall travel, of half as many steps
    assert fast.output == paper.output
    assert 2 * fast.steps_per_output() == paper.steps_per_output() == 32
    for section in ("packing", "box", "material", "mesh", "contact", "loading", "analysis"):
        assert getattr(fast, section) == getattr(paper, section), section
    assert fast.hash() != paper.hash()
    assert Config.loads('preset = "paper-fast"\n') == fast


def test_paper_preset_values_and_packing() -> None:
    cfg = Config.preset("paper")
    assert (cfg.packing.n, cfg.packing.phi0, cfg.packing.size_ratio) == (400, 0.81, 1.5)
    assert (cfg.box.width, cfg.box.height) == (0.42, 0.51)
    assert not cfg.box_is_derived and cfg.resolved_box() == (0.42, 0.51)
    m = cfg.material
    assert (m.E, m.nu, m.rho, m.element, m.mass) == (0.45e6, 0.34, 1180.0, "t3", "lumped")
    assert (cfg.mesh.n_boundary, cfg.mesh.n_triangles) == (64, 400)
    assert (cfg.contact.friction, cfg.contact.wall_friction) == (0.2, 0.0)
    assert (cfg.loading.wall_speed, cfg.loading.stop_phi) == (0.035, 0.97)
    assert (cfg.solver.dt, cfg.solver.theta) == (1.0179e-4, 0.5)
    assert cfg.output.every == 1.14e-4
    # 32 steps per output (docs/method.md#reference-setup)
    assert cfg.output.every / (cfg.loading.wall_speed * cfg.solver.dt) == pytest.approx(32, 1e-4)
    assert cfg.analysis.jamming_threshold == 1e-5 and cfg.rattler_min_contacts == 2
    p = cfg.make_packing()  # 400 disks, about 1 s
    assert p.n == 400 and p.box == (0.42, 0.51)
    # Φ0 is the meshes' (64-gons, 0.16 % less area than the circles)
    assert p.mesh_phi(64, 400) == pytest.approx(0.81, rel=1e-12)
    assert p.phi == pytest.approx(0.81 / mesh_area_factor(64, 400), rel=1e-12)
    # d_min = sqrt(4 Φ0 W L / (1.5 π N)) = 0.0192 m (the sample's minimum bound)
    assert math.sqrt(4 * 0.81 * 0.42 * 0.51 / (1.5 * math.pi * 400)) == pytest.approx(0.0192, 1e-2)
    assert p.d_min == pytest.approx(0.0192, rel=0.02)
    assert p.d_max == pytest.approx(1.5 * p.d_min, rel=1e-12)


def test_quick_preset_generates_a_small_packing_in_a_derived_box() -> None:
    cfg = Config.preset("quick")
    assert 40 <= cfg.packing.n <= 60 and 16 <= cfg.mesh.n_boundary <= 24
    assert cfg.mesh.n_triangles is None
    assert cfg.packing.phi0 == pytest.approx(0.72, abs=0.02)
    assert cfg.packing.d_min == 0.02 and cfg.box_is_derived
    assert (cfg.material.nu, cfg.contact.friction, cfg.loading.wall_speed) == (0.34, 0.2, 0.035)
    assert (cfg.loading.stop_phi, cfg.solver.dt, cfg.solver.theta) == (0.90, 2e-4, 0.5)
    k = cfg.output.every / 1.14e-4
    assert k == pytest.approx(round(k), rel=1e-12) and round(k) >= 1
    p = cfg.make_packing()
    assert p.n == cfg.packing.n
    assert p.mesh_phi(cfg.mesh.n_boundary) == pytest.approx(cfg.packing.phi0, rel=1e-12)
    assert p.box == cfg.resolved_box()  # exactly the box the generator derives
    assert p.box[0] / p.box[1] == pytest.approx(PAPER_ASPECT, rel=1e-12)
    assert p.d_min == 0.02 and p.d_max == pytest.approx(0.03, rel=1e-12)
    assert p.min_gap() > 0


def test_smoke_preset_is_tiny_and_generates() -> None:
    cfg = Config.preset("smoke")
    assert 12 <= cfg.packing.n <= 16 and 12 <= cfg.mesh.n_boundary <= 16
    assert cfg.packing.phi0 == pytest.approx(0.70, abs=0.02) and cfg.loading.stop_phi == 0.80
    p = cfg.make_packing()
    assert p.n == cfg.packing.n and p.box == cfg.resolved_box()
    assert p.mesh_phi(cfg.mesh.n_boundary) == pytest.approx(cfg.packing.phi0, rel=1e-12)


def test_material_walls_and_meshes_from_config() -> None:
    cfg = Config.preset("quick")
    mat = cfg.material()
    assert isinstance(mat, NeoHookean) and (mat.E, mat.nu) == (0.45e6, 0.34)
    assert cfg.material.E_star == pytest.approx(0.45e6 / (1 - 0.34**2))
    w, h = cfg.resolved_box()
    walls = cfg.walls()
    assert walls[1].point == (0.0, h) and walls[1].velocity == (0.0, -0.035)
    assert walls[3].point == (w, 0.0) and all(wall.friction == 0.0 for wall in walls)
    assert cfg.mesh.resolved_n_triangles == default_triangles(cfg.mesh.n_boundary)


# ------------------------------------------------------------------------------ TOML round trips


@pytest.mark.parametrize("name", list(PRESETS))
def test_toml_round_trip_of_every_preset(name: str, tmp_path) -> None:
    cfg = Config.preset(name)
    text = cfg.dumps()
    again = Config.loads(text)
    assert again == cfg and again.dumps() == text and again.hash() == cfg.hash()
    path = tmp_path / "run.toml"
    cfg.to_toml(path)
    assert Config.from_toml(path) == cfg
    assert Config.from_dict(cfg.to_dict()) == cfg
    assert set(tomllib.loads(text)) == set(SECTIONS)
    resolved = cfg.resolved()
    assert Config.loads(resolved.dumps()) == resolved


def test_toml_round_trip_with_explicit_particles_and_awkward_floats() -> None:
    cfg = explicit_config().with_overrides(
        {
            "solver.dt": 1.0 / 3.0 * 1e-4,
            "solver.gravity": (1e-300, -9.80665),
            "solver.nlgs_tol": 2.2250738585072014e-308,
            "material.E": 1.2345678901234567e16,
            "loading.stop_strain": 0.1 + 0.2,
        }
    )
    assert cfg.packing.mode == "particles" and cfg.packing.n is None
    assert cfg.packing.particles[2][1] == 0.1 + 0.2  # 0.30000000000000004
    text = cfg.dumps()
    assert not re.search(r"^(n|phi0|d_min) =", text, re.M)  # None keys are omitted
    again = Config.loads(text)
    assert again == cfg and again.dumps() == text
    assert again.solver.gravity == (1e-300, -9.80665)
    p = again.make_packing()
    assert np.array_equal(p.to_array(), np.array(PARTICLES)) and p.box == (0.2, 0.4)
    assert p.seed == cfg.packing.seed  # mesh rotations stay deterministic


def test_toml_writer_quotes_and_escapes() -> None:
    data = {"s": {"plain": 'a "quoted" \\ back\nslash\ttab é', "odd key": 1, "f": -0.0}}
    back = tomllib.loads(_dump_tables(data))
    assert back == data and math.copysign(1.0, back["s"]["f"]) == -1.0


def test_file_preset_key_starts_from_the_preset() -> None:
    text = 'preset = "quick"\n[material]\nnu = 0.05\n[contact]\nfriction = 0\n'
    cfg = Config.loads(text)
    assert cfg == Config.preset("quick").with_overrides(
        {"material.nu": 0.05, "contact.friction": 0.0}
    )
    assert isinstance(cfg.contact.friction, float) and cfg.rattler_min_contacts == 3


def test_integers_for_float_keys_give_equal_configs() -> None:
    base = Config.preset("paper")
    cfg = Config.loads('preset = "paper"\n[material]\nE = 450000\nrho = 1180\n')
    assert cfg == base and cfg.hash() == base.hash()


def test_solver_section_is_solver_params_and_every_field_is_settable() -> None:
    names = [f.name for f in dataclasses.fields(SolverParams)]
    text = Config.preset("paper").dumps()
    solver_table = tomllib.loads(text)["solver"]
    assert list(solver_table) == names
    # every field can be given in a file (here: all of them, with their written values)
    cfg = Config.loads('preset = "quick"\n' + _dump_tables({"solver": solver_table}))
    assert cfg.solver == Config.preset("paper").solver
    changed = Config.loads(
        'preset = "quick"\n[solver]\nnlgs_variant = "plain"\nnlgs_norm = "maxm"\n'
        "newton_max_iter = 30\nfull_newton = true\ngravity = [0, -9.81]\n"
    )
    assert changed.solver.nlgs_variant == "plain" and changed.solver.newton_max_iter == 30
    assert changed.solver.full_newton is True and changed.solver.gravity == (0.0, -9.81)


def test_sections_may_be_given_as_mappings() -> None:
    cfg = Config(
        packing={"n": 10, "phi0": 0.5, "d_min": 0.01},
        loading={"stop_strain": 0.2},
        solver={"dt": 1e-4},
    )
    assert cfg.packing.n == 10 and cfg.solver.dt == 1e-4 and cfg.loading.stop_phi is None
    assert cfg.material == Config.preset("paper").material  # section defaults = paper values
    assert Config.from_dict(cfg.to_dict()) == cfg


# ------------------------------------------------------------------------------ overrides


def test_overrides_and_get() -> None:
    cfg = Config.preset("quick")
    new = cfg.with_overrides({"material.nu": 0.05, "contact.friction": 0.8})
    assert (new.get("material.nu"), new.get("contact.friction")) == (0.05, 0.8)
    assert cfg.get("material.nu") == 0.34  # unchanged
    assert cfg.replace("material.nu", 0.05) == new.replace("contact.friction", 0.2)
    assert cfg.get("solver.dt") == 2e-4 and cfg.get("solver") is cfg.solver
    assert cfg.replace("solver.theta", 1).solver.theta == 1.0
    assert new.replace("solver", {"dt": 1e-4, "theta": 0.6}).solver.theta == 0.6
    with pytest.raises(ConfigError, match="`material.poisson`"):
        cfg.get("material.poisson")
    with pytest.raises(ConfigError, match=r"`material.nu`: 0\.5"):
        cfg.replace("material.nu", 0.5)
    with pytest.raises(ConfigError, match="`contact.mu`"):
        cfg.with_overrides({"contact.mu": 0.5})


def test_none_unsets_and_packing_mode_switches() -> None:
    cfg = Config.preset("smoke")
    both = cfg.replace("loading.stop_strain", 0.1)
    assert (both.loading.stop_phi, both.loading.stop_strain) == (0.80, 0.1)
    only_strain = both.replace("loading.stop_phi", None)
    assert only_strain.loading.stop_phi is None
    assert Config.loads(only_strain.dumps()) == only_strain
    with pytest.raises(ConfigError, match="stop criterion"):
        only_strain.replace("loading.stop_strain", None)
    # explicit particles drop n/phi0/d_min of the base; n + phi0 drop the particles again
    exp = explicit_config()
    assert (exp.packing.n, exp.packing.phi0, exp.packing.d_min) == (None, None, None)
    back = exp.with_overrides({"packing.n": 16, "packing.phi0": 0.7, "packing.d_min": 0.02})
    assert back.packing.particles is None
    assert back.replace("box.width", 0.42).replace("box.height", 0.51) == cfg
    text = 'preset = "quick"\n[packing]\nparticles = [[0.1, 0.1, 0.05]]\n'
    assert Config.loads(text).packing.mode == "particles"


def test_derived_box_follows_seed_and_size() -> None:
    cfg = Config.preset("quick")
    a, b = cfg.resolved_box(), cfg.replace("packing.seed", 7).resolved_box()
    assert a != b and a[0] / a[1] == pytest.approx(b[0] / b[1], rel=1e-12)
    bigger = cfg.replace("packing.d_min", 0.04).resolved_box()
    assert bigger[0] == pytest.approx(2 * a[0], rel=1e-12)
    both = cfg.with_overrides({"packing.d_max": 0.03, "packing.size_ratio": None})
    assert both.resolved_box() == a and both.packing.resolved_size_ratio == pytest.approx(1.5)


def test_resolved_fills_defaults() -> None:
    cfg = Config.preset("quick")
    r = cfg.resolved()
    assert r.mesh.n_triangles == default_triangles(20) == 62
    assert r.analysis.rattler_min_contacts == 2 and r.packing.size_ratio == 1.5
    assert cfg.replace("contact.friction", 0.0).resolved().analysis.rattler_min_contacts == 3
    assert cfg.replace("analysis.rattler_min_contacts", 1).rattler_min_contacts == 1
    assert r.resolved() == r


def test_hash_is_stable_and_sensitive() -> None:
    cfg = Config.preset("paper")
    h = cfg.hash()
    assert len(h) == 16 and int(h, 16) >= 0
    assert h == Config.preset("paper").hash() == Config.loads(cfg.dumps()).hash()
    quick = Config.preset("quick")
    # the same run written with or without its defaults hashes the same
    assert quick.hash() == quick.resolved().hash()
    assert quick.replace("mesh.n_triangles", 62).hash() == quick.hash()
    changed = [
        cfg.replace("material.nu", 0.05),
        cfg.replace("contact.friction", 0.4),
        cfg.replace("packing.seed", 2),
        cfg.replace("solver.dt", 1e-4),
        cfg.replace("solver.nlgs_shuffle", False),
        cfg.replace("output.every", 2.28e-4),
    ]
    hashes = {c.hash() for c in changed}
    assert h not in hashes and len(hashes) == len(changed)


def test_a_key_added_later_keeps_the_hashes_of_earlier_runs() -> None:
    """A key of HASH_OMITS_AT at its listed value is left out of the hashed text, so the runs
    made before it existed keep their hashes (their point and checkpoint names); any other
    value changes the hash."""
    from grancd.config import HASH_OMITS_AT, _toml_value

    other_value = {
        "solver.reversed_start": True,
        "solver.dt_regrow": "backoff",
        "solver.concave_vertex_turn": 0.3,
    }
    assert set(other_value) == set(HASH_OMITS_AT)
    cfg = Config.preset("paper")
    text = cfg.resolved().dumps()
    for key, value in HASH_OMITS_AT.items():
        line = f"{key.partition('.')[2]} = {_toml_value(value)}"
        assert line in text.splitlines(), key
        text = "".join(f"{t}\n" for t in text.splitlines() if t != line)
        assert cfg.replace(key, other_value[key]).hash() != cfg.hash()
    assert cfg.hash() == hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def test_unreachable_phi0_is_reported_by_make_packing() -> None:
    cfg = Config.preset("smoke").with_overrides(
        {"packing.n": 6, "packing.phi0": 0.88, "loading.stop_phi": 0.95}
    )
    with pytest.raises(ConfigError, match=r"`packing.phi0`: 0.88 cannot be reached") as err:
        cfg.make_packing(max_time=20.0)
    assert err.value.best_phi < 0.88
    assert "packing fraction reached (of the meshes)" in str(err.value)


def test_contact_section_is_built_from_the_native_schema() -> None:
    schema = grancd._core.contact_param_schema()
    section = ContactConfig()
    assert [(s["name"], s["kind"], s["unit"]) for s in schema] == [
        ("friction", "float", "—"),
        ("wall_friction", "float", "—"),
    ]
    assert (
        section.to_dict()
        == {s["name"]: s["default"] for s in schema}
        == {
            "friction": 0.2,
            "wall_friction": 0.0,
        }
    )
    # the core checks the range, and says so in the key's own words
    with pytest.raises(ConfigError) as err:
        Config.preset("smoke").with_overrides({"contact.wall_friction": -1})
    assert str(err.value) == (
        "invalid value for `contact.wall_friction`: -1 (allowed: 0 <= contact.wall_friction, "
        "finite)"
    )
    with pytest.raises(ConfigError, match=r"`contact.friction`: 'rough' \(allowed: a number\)"):
        ContactConfig(friction="rough")
    # a wall built by hand is held to the same rule
    mesh = grancd.disk_mesh(0.005, 16).translated((0.02, 0.02))
    walls = box_walls(0.04, 0.04)
    walls[0] = dataclasses.replace(walls[0], friction=-0.5)
    with pytest.raises(ConfigError, match=r"`contact.wall_friction`: -0.5 \(allowed: 0 <="):
        ContactSystem([mesh], NeoHookean(E=1e6, nu=0.3), 1000.0, walls)


# ------------------------------------------------------------------------------ invalid input

BAD = [
    # (overrides on the smoke preset, dotted key, value as printed)
    ({"material.E": 0.0}, "material.E", "0.0"),
    ({"material.E": -1e6}, "material.E", "-1000000.0"),
    ({"material.nu": 0.5}, "material.nu", "0.5"),
    ({"material.nu": -1.0}, "material.nu", "-1.0"),
    ({"material.nu": 0.7}, "material.nu", "0.7"),
    ({"material.nu": "0.3"}, "material.nu", "'0.3'"),
    ({"material.nu": float("nan")}, "material.nu", "nan"),
    ({"material.rho": 0}, "material.rho", "0"),
    ({"material.element": "q4"}, "material.element", "'q4'"),
    ({"material.mass": "heavy"}, "material.mass", "'heavy'"),
    ({"contact.friction": -0.1}, "contact.friction", "-0.1"),
    ({"contact.wall_friction": -1}, "contact.wall_friction", "-1"),
    ({"solver.dt": 0.0}, "solver.dt", "0"),
    ({"solver.dt": -1e-4}, "solver.dt", "-0.0001"),
    ({"solver.theta": 0.4}, "solver.theta", "0.4"),
    ({"solver.theta": 1.1}, "solver.theta", "1.1"),
    ({"solver.nlgs_relaxation": 2.5}, "solver.nlgs_relaxation", "2.5"),
    ({"solver.contact_law": "soft"}, "solver.contact_law", "soft"),
    ({"solver.newton_max_iter": 0}, "solver.newton_max_iter", "0"),
    ({"solver.newton_max_iter": 2.5}, "solver.newton_max_iter", "2.5"),
    ({"solver.full_newton": "yes"}, "solver.full_newton", "'yes'"),
    ({"solver.gravity": [0.0]}, "solver.gravity", "[0.0]"),
    ({"solver.warp_speed": 9}, "solver.warp_speed", "9"),
    ({"packing.phi0": 0.0}, "packing.phi0", "0.0"),
    ({"packing.phi0": 1.0}, "packing.phi0", "1.0"),
    ({"packing.phi0": 1.2}, "packing.phi0", "1.2"),
    ({"packing.phi0": None}, "packing.phi0", "None"),
    ({"packing.n": 0}, "packing.n", "0"),
    ({"packing.n": 2.5}, "packing.n", "2.5"),
    ({"packing.n": True}, "packing.n", "True"),
    ({"packing.n": 10**20}, "packing.n", "100000000000000000000"),
    ({"packing.seed": 2**63}, "packing.seed", "9223372036854775808"),
    ({"packing.size_ratio": 0.9}, "packing.size_ratio", "0.9"),
    ({"packing.size_ratio": 2.0, "packing.d_max": 0.03}, "packing.size_ratio", "2.0"),
    ({"packing.d_max": 0.01}, "packing.d_max", "0.01"),
    ({"packing.seed": -1}, "packing.seed", "-1"),
    ({"packing.d_min": -0.01}, "packing.d_min", "-0.01"),
    ({"packing.overlap_tol": -1e-6}, "packing.overlap_tol", "-1e-06"),
    ({"packing.overlap_tol": float("nan")}, "packing.overlap_tol", "nan"),
    ({"packing.overlap_tol": 0.5}, "packing.overlap_tol", "0.5"),
    ({"packing.overlap_tol": "1e-6"}, "packing.overlap_tol", "'1e-6'"),
    ({"box.width": 0.0}, "box.width", "0.0"),
    ({"box.height": -1}, "box.height", "-1"),
    ({"mesh.n_boundary": 4}, "mesh.n_boundary", "4"),
    ({"mesh.n_boundary": 2000}, "mesh.n_boundary", "2000"),
    ({"mesh.n_triangles": 5}, "mesh.n_triangles", "5"),
    ({"loading.wall_speed": 0.0}, "loading.wall_speed", "0.0"),
    ({"loading.stop_phi": 1.0}, "loading.stop_phi", "1.0"),
    ({"loading.stop_strain": 0}, "loading.stop_strain", "0"),
    ({"loading.stop_wall_displacement": 0.2}, "loading.stop_wall_displacement", "0.2"),
    ({"loading.stop_wall_displacement": -0.01}, "loading.stop_wall_displacement", "-0.01"),
    ({"loading.stop_phi": None}, "loading.stop_phi", "None"),
    ({"loading.stop_phi": 0.6}, "loading.stop_phi", "0.6"),
    ({"loading.max_strain": 0.0}, "loading.max_strain", "0.0"),
    ({"loading.max_strain": float("inf")}, "loading.max_strain", "inf"),
    ({"loading.max_strain": "1"}, "loading.max_strain", "'1'"),
    ({"output.every": 0.0}, "output.every", "0.0"),
    ({"output.frames": "yes"}, "output.frames", "'yes'"),
    ({"output.frames_every": 0}, "output.frames_every", "0"),
    ({"output.checkpoint_every": 0}, "output.checkpoint_every", "0"),
    ({"output.threads": -1}, "output.threads", "-1"),
    ({"output.threads": 100_000}, "output.threads", "100000"),
    ({"solver.newton_max_iter": 10**6}, "solver.newton_max_iter", "1000000"),
    ({"solver.nlgs_seed": 2**64}, "solver.nlgs_seed", "18446744073709551616"),
    ({"solver.concave_vertex_turn": 1.6}, "solver.concave_vertex_turn", "1.6"),
    ({"solver.concave_vertex_turn": -0.1}, "solver.concave_vertex_turn", "-0.1"),
    ({"analysis.jamming_threshold": 0.0}, "analysis.jamming_threshold", "0.0"),
    ({"analysis.rattler_min_contacts": -1}, "analysis.rattler_min_contacts", "-1"),
    ({"material.poisson": 0.3}, "material.poisson", "0.3"),
    ({"frobnicate.x": 1}, "frobnicate", "{'x': 1}"),
]


@pytest.mark.parametrize(("overrides", "key", "value"), BAD, ids=[f"{b[1]}={b[2]}" for b in BAD])
def test_invalid_values_name_key_and_value(overrides: dict, key: str, value: str) -> None:
    with pytest.raises(ConfigError) as err:
        Config.preset("smoke").with_overrides(overrides)
    msg = str(err.value)
    assert f"`{key}`" in msg and value in msg, msg
    assert "allowed" in msg or "missing" in msg, msg


BAD_TOML = [
    ('preset = "smoke"\n[material]\nfoo = 1\n', "material.foo", "E, nu, rho, element, mass"),
    ('preset = "smoke"\n[frobnicate]\nx = 1\n', "frobnicate", "packing, box, material"),
    ('preset = "smoke"\nfrobnicate = 1\n', "frobnicate", "preset"),
    ('preset = "smoke"\nmaterial = 1\n', "material", "E, nu, rho"),
    ('preset = "smoke"\n[solver]\nwarp = 1\n', "solver.warp", "dt, theta"),
    ("preset = 3\n", "preset", "quick, paper, paper-fast, smoke"),
    # no preset: the section defaults need a packing and a stop criterion
    ("[packing]\nn = 10\nphi0 = 0.5\n", "loading", "loading.stop_phi"),
    ("[loading]\nstop_phi = 0.9\n", "packing.n", "required unless"),
    ("[packing]\nn = 10\n[loading]\nstop_phi = 0.9\n", "packing.phi0", "required unless"),
    # explicit particles and a count in the same layer
    (
        "[packing]\nn = 2\nparticles = [[0.1, 0.1, 0.05]]\n[loading]\nstop_phi = 0.9\n",
        "packing.n",
        "omitted when `packing.particles` is given",
    ),
    ("[packing\n", "invalid TOML", "line 1"),
]


@pytest.mark.parametrize(("text", "key", "fragment"), BAD_TOML)
def test_invalid_files_name_the_key(text: str, key: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as err:
        Config.loads(text)
    msg = str(err.value)
    assert key in msg and fragment in msg, msg


BAD_PARTICLES = [
    # overlapping pair (0, 1)
    ([[0.05, 0.05, 0.04], [0.1, 0.05, 0.04], [0.1, 0.3, 0.03]], "overlapping", "(0, 1)"),
    # particle 2 crosses the right wall of the 0.2 x 0.4 box
    ([[0.05, 0.05, 0.04], [0.15, 0.05, 0.04], [0.19, 0.3, 0.03]], "not inside", "particle(s) 2"),
    ([[0.05, 0.05, 0.04], [0.15, 0.05]], "packing.particles[1]", "[0.15, 0.05]"),
    ([[0.05, 0.05, 0.04], [0.15, 0.05, -0.01]], "packing.particles[1]", "-0.01"),
    ([[0.05, 0.05, 0.04], [0.15, 0.05, "r"]], "packing.particles[1]", "'r'"),
    ([], "packing.particles", "[]"),
]


@pytest.mark.parametrize(("rows", "what", "where"), BAD_PARTICLES)
def test_invalid_particles_name_the_indices(rows: list, what: str, where: str) -> None:
    with pytest.raises(ConfigError) as err:
        explicit_config().replace("packing.particles", rows)
    msg = str(err.value)
    assert "`packing.particles" in msg and what in msg and where in msg, msg


def test_touching_particles_are_cleaned_within_packing_overlap_tol() -> None:
    """Disks 0 and 1 overlap by 2e-7 of their radius (a packing saved to printed precision):
    accepted and cleaned with the default packing.overlap_tol = 1e-6, refused with 1e-8."""
    rows = [[0.05, 0.05, 0.04], [0.13 - 0.04 * 2e-7, 0.05, 0.04], [0.1, 0.3, 0.03]]
    cfg = explicit_config().replace("packing.particles", rows)
    assert cfg.packing.overlap_tol == 1e-6
    p = cfg.make_packing()
    assert p.cleaning is not None and p.cleaning.n_pairs == 1 and p.min_gap() >= 0
    assert p.cleaning.max_pair_overlap == pytest.approx(2e-7, rel=1e-6)
    assert Config.loads(cfg.dumps()) == cfg and "overlap_tol = 1e-06\n" in cfg.dumps()
    with pytest.raises(ConfigError) as err:
        cfg.replace("packing.overlap_tol", 1e-8)
    msg = str(err.value)
    assert "`packing.particles`: overlapping particle pairs (0, 1)" in msg, msg
    assert "overlap_tol = 1e-08" in msg, msg


def test_particles_checked_against_the_box_in_files() -> None:
    text = explicit_config().dumps()
    assert "width = 0.2\n" in text and Config.loads(text) == explicit_config()
    with pytest.raises(ConfigError, match=r"`packing.particles`.*particle\(s\) 1"):
        Config.loads(text.replace("width = 0.2\n", "width = 0.18\n"))


def test_stop_wall_displacement_below_the_derived_height() -> None:
    cfg = Config.preset("quick")
    h = cfg.resolved_box()[1]
    assert cfg.replace("loading.stop_wall_displacement", 0.99 * h).loading.stop_phi == 0.9
    # the box of the meshes at Φ0 (before: of the disks, 0.2006 m high)
    with pytest.raises(ConfigError, match=r"stop_wall_displacement`: .* < 0\.1990.*derived box"):
        cfg.replace("loading.stop_wall_displacement", 1.01 * h)


# ------------------------------------------------------------------------------ upper bounds


def _integer_keys() -> list[str]:
    """Every integer key of the configuration: section fields annotated ``int`` and the int
    fields of SolverParams."""
    keys = []
    for section, cls in _SECTION_TYPES.items():
        for f in dataclasses.fields(cls):
            if "int" in str(f.type).replace(" ", "").split("|"):
                keys.append(f"{section}.{f.name}")
    for f in dataclasses.fields(SolverParams):
        if type(f.default) is int:
            keys.append(f"solver.{f.name}")
    return keys


def test_every_count_has_an_upper_bound_with_its_reason() -> None:
    keys = _integer_keys()
    assert len(keys) == 16 and {"packing.n", "mesh.n_triangles", "solver.nlgs_seed"} <= set(keys)
    base = Config.preset("smoke")
    for key in keys:
        high, why = COUNTS[key]
        assert len(why) > 20, key
        for value in (high + 1, 10**20):
            with pytest.raises(ConfigError) as err:
                base.replace(key, value)
            msg = str(err.value)
            assert f"`{key}`: {value}" in msg and f"<= {high}; the upper bound: {why})" in msg
    # list counts: explicit particles and the non-affine map targets
    assert COUNTS["packing.particles"][0] == COUNTS["packing.n"][0] == MAX_NODES // 10
    with pytest.raises(ConfigError, match=r"`analysis.nonaffine_map_phi`: a list of 1001 "):
        base.replace("analysis.nonaffine_map_phi", [0.9] * 1001)


def test_total_mesh_nodes_are_bounded() -> None:
    """Within its own bound, packing.n times the nodes of a disk mesh is at most MAX_NODES."""
    cfg = Config.preset("smoke")
    assert cfg.mesh.nodes_per_disk == 20 and MAX_NODES == 10**7
    assert cfg.replace("packing.n", 500_000).packing.n == 500_000
    with pytest.raises(
        ConfigError, match=r"`packing.n`: 500001 disks .*at most 500000 disks of 20"
    ):
        cfg.replace("packing.n", 500_001)
    big_mesh = cfg.replace("mesh.n_boundary", 1024)  # 102 396 triangles: 51 711 nodes per disk
    assert big_mesh.mesh.nodes_per_disk == 1024 + (102_396 - 1024 + 2) // 2 == 51_711
    assert big_mesh.replace("packing.n", 193).packing.n == 193
    with pytest.raises(ConfigError, match=r"`packing.n`: 194 disks .*at most 193 disks of 51711"):
        big_mesh.replace("packing.n", 194)


def test_steps_per_output_and_outputs_are_bounded() -> None:
    cfg = Config.preset("smoke")  # 0.035 m/s × 2e-4 s = 7e-6 m of wall travel per step
    assert cfg.replace("output.every", 7.0).steps_per_output() == 10**6
    with pytest.raises(ConfigError, match=r"`output.every`: 7.1 .*<= 7 m, 1000000 time steps"):
        cfg.replace("output.every", 7.1)
    with pytest.raises(ConfigError, match=r"`output.every`: 0.000342 .*1000000 time steps"):
        cfg.replace("solver.dt", 1e-320)  # subnormal: every / (v dt) overflows
    # an output every step of 3.5e-12 m up to max_strain = 1: 2e10 outputs
    tiny = {"solver.dt": 1e-10, "output.every": 3.5e-12}
    with pytest.raises(ConfigError, match=r"`output.every`: 3.5e-12 .*at most 1000000 outputs"):
        cfg.with_overrides(tiny)
    # the same cadence is fine for a run that stops after a short travel
    short = cfg.with_overrides({**tiny, "loading.stop_wall_displacement": 3e-6})
    assert short.steps_per_output() == 1


def test_max_strain_must_let_a_strain_criterion_be_reached() -> None:
    cfg = Config.preset("smoke").with_overrides(
        {"loading.stop_phi": None, "loading.stop_strain": 0.5}
    )
    assert cfg.loading.max_strain == 1.0
    with pytest.raises(ConfigError, match=r"`loading.max_strain`: 0.3 .*>= 0.5, the strain of"):
        cfg.replace("loading.max_strain", 0.3)
    h = cfg.resolved_box()[1]  # stop_wall_displacement = h / 2 is ε = ln 2
    by_travel = {"loading.stop_strain": None, "loading.stop_wall_displacement": h / 2}
    with pytest.raises(ConfigError, match=r"`loading.max_strain`: 0.5 .*>= 0.693147"):
        cfg.with_overrides({**by_travel, "loading.max_strain": 0.5})
    assert cfg.with_overrides({**by_travel, "loading.max_strain": 0.7}).loading.max_strain == 0.7
    # with stop_phi the guard is what ends a run that cannot reach it
    assert Config.preset("smoke").replace("loading.max_strain", 0.01).loading.max_strain == 0.01


def test_unreadable_configuration_files_are_config_errors(tmp_path) -> None:
    with pytest.raises(ConfigError, match=r"invalid configuration file .*missing.toml"):
        Config.from_toml(tmp_path / "missing.toml")
    path = tmp_path / "latin1.toml"
    path.write_bytes('preset = "smoke"\n# \xe9\n'.encode("latin-1"))
    with pytest.raises(ConfigError, match=r"invalid TOML in .*latin1.toml"):
        Config.from_toml(path)
    with pytest.raises(ConfigError, match=r"invalid configuration file"):
        Config.from_toml(tmp_path)  # a directory


# ------------------------------------------------------------------------------ random input


#: Any value: wrong types, NaN, ±inf, huge, tiny and empty values.
_JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.sampled_from([0, 1, -1, 2**31, 2**63, 2**64, 10**6, 10**7, 10**20, 10**400]),
    st.floats(),  # NaN, ±inf, subnormals, ±1e308
    st.sampled_from(["", "x", "t3", "lumped", "quad", "iqs", "plain", "smoke", [], {}]),
    st.lists(st.floats(), max_size=3),
    st.lists(st.lists(st.floats(0, 0.2), max_size=4), max_size=3),  # particles rows
    st.just({"x": 1}),
)
_FACTORS = st.sampled_from(
    [-1.0, 0.0, 1e-300, 1e-6, 0.01, 0.5, 0.9, 0.99, 1.0, 1.0, 1.0, 1.01, 1.1, 2.0, 1e3, 1e300]
)


def _near(base: float) -> st.SearchStrategy[Any]:
    """Scaled and sign-flipped versions of a preset value, to get past the section checks
    into the cross-checks."""
    kind = type(base)
    return _FACTORS.map(lambda f: kind(base * f) if math.isfinite(base * f) else base * f)


_BASE = Config.preset("smoke").to_dict()
_KEYS = [(s, k) for s in SECTIONS for k in _section_keys(s)] + [
    ("packing", "radius"),
    ("solver", "warp"),
    ("frobnicate", "x"),
    ("", ""),
]
#: The values drawn for each key: near its smoke-preset value three times as often as junk.
_VALUES = {
    (section, key): st.one_of(_near(v), _near(v), _near(v), _JUNK)
    if isinstance(v, (int, float)) and not isinstance(v, bool)
    else _JUNK
    for section, key in _KEYS
    for v in [_BASE.get(section, {}).get(key)]
}


@st.composite
def _config_dicts(draw: st.DrawFn) -> dict[str, Any]:
    preset = draw(st.sampled_from([None, "smoke", "smoke", "smoke", "quick", "paper", "large"]))
    data: dict[str, Any] = {} if preset is None else {"preset": preset}
    if preset is None:  # a packing and a stop criterion, as a file without a preset needs
        data = {"packing": {"n": 16, "phi0": 0.7}, "loading": {"stop_phi": 0.8}}
    for section, key in draw(st.lists(st.sampled_from(_KEYS), min_size=1, max_size=2)):
        value = draw(_VALUES[section, key])
        table = data.setdefault(section, {})
        if isinstance(table, dict):
            table[key] = value
    if draw(st.sampled_from([False] * 19 + [True])):  # a section that is not a table
        data[draw(st.sampled_from(SECTIONS))] = draw(_JUNK)
    return data


def _toml_or_none(data: dict[str, Any]) -> str | None:
    """``data`` as TOML text, or None if TOML cannot say it (None values, nested tables)."""

    def representable(v: Any) -> bool:
        if isinstance(v, (list, tuple)):
            return all(representable(x) for x in v)
        return v is not None and not isinstance(v, dict)

    head = {k: v for k, v in data.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    if not all(representable(v) for v in head.values()) or not all(
        representable(v) for t in tables.values() for v in t.values()
    ):
        return None
    top = "".join(f"{_toml_key(k)} = {_toml_value(v)}\n" for k, v in head.items())
    return top + _dump_tables(tables)


#: Reproducible runs (the same examples every time) that leave no example database behind.
_RANDOM = settings(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.function_scoped_fixture,
    ],
)


def _valid_or_config_error(data: dict[str, Any]) -> None:
    try:
        cfg = Config.from_dict(data)
    except ConfigError as err:
        cfg = None
        assert re.search(r"`[^`]+`|invalid TOML|configuration", str(err)), str(err)
    else:
        assert Config.loads(check(cfg)) == cfg.resolved()
    text = _toml_or_none(data)
    if text is not None:
        try:
            again = Config.loads(text)
        except ConfigError:
            again = None
        assert again == cfg


@given(batch=st.lists(_config_dicts(), min_size=10, max_size=10))
@settings(_RANDOM, max_examples=1_000)
def test_random_configurations_are_valid_or_a_config_error(batch: list[dict[str, Any]]) -> None:
    """10 000 random configurations (1 000 examples of 10: a batch costs hypothesis half the
    time per configuration) through Config.from_dict, the TOML reader and what `grancd check`
    prints: each is a Config whose check round-trips, or a ConfigError naming a key (`...`);
    nothing else is raised."""
    for data in batch:
        _valid_or_config_error(data)


@given(data=_config_dicts())
@settings(_RANDOM, max_examples=300)
def test_grancd_check_exits_0_or_2_without_a_traceback(data: dict[str, Any], tmp_path) -> None:
    """`grancd check FILE` in-process on random files: exit 0 with the resolved configuration
    on standard output, or 2 with one `grancd: error:` line on standard error."""
    text = _toml_or_none(data)
    if text is None:
        return
    path = tmp_path / "run.toml"
    path.write_text(text)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["check", str(path)])
    try:
        cfg = Config.loads(text)
    except ConfigError as error:
        assert (code, out.getvalue()) == (2, "")
        assert err.getvalue() == f"grancd: error: {error}\n"
    else:
        assert (code, err.getvalue()) == (0, "")
        assert Config.loads(out.getvalue()) == cfg.resolved()
