"""Contact dynamics against analytic results (docs/verification.md#hertz,
docs/verification.md#compaction): a disk squeezed between rigid frictionless plates follows
Johnson's plane-strain Hertz law, and a compacted assembly of nearly incompressible disks keeps Φ =
Φ0·exp(ε)."""

from __future__ import annotations

import numpy as np
import pytest

import grancd
from grancd.packing import Packing
from grancd.plates import hertz_load, squeeze_between_plates

E = 0.45e6
R = 0.00625
TARGETS = np.array([0.005, 0.01, 0.02])


def test_hertz_reference_table() -> None:
    # docs/verification.md#hertz: the dimensionless targets of the tests below
    for dd, p in [(0.005, 2.032e-3), (0.01, 4.535e-3), (0.02, 1.029e-2), (0.05, 3.148e-2)]:
        assert hertz_load(dd) == pytest.approx(p, rel=2e-3)
    # solved to a relative tolerance, so far below the table too
    tiny = hertz_load(1e-12)
    b = np.sqrt(4 * tiny / np.pi)
    assert (tiny / np.pi) * (2 * np.log(4 / b) - 1) == pytest.approx(1e-12, rel=1e-12)
    for bad in (0.0, -0.01, 0.4, float("nan")):
        with pytest.raises(grancd.ConfigError, match="invalid value for `delta_over_d`"):
            hertz_load(bad)


@pytest.mark.parametrize(
    "kwargs, key",
    [({"to": 1.5}, "to"), ({"radius": -R}, "radius"), ({"speed": 0.0}, "speed")],
)
def test_squeeze_refuses_bad_input_when_called(kwargs, key) -> None:
    """Refused at the call, before a system is built or a step taken (a plate that does not
    move would never reach the squeeze)."""
    args = {"radius": R, "to": 0.01, **kwargs}
    with pytest.raises(grancd.ConfigError, match=f"invalid value for `{key}`"):
        squeeze_between_plates(grancd.NeoHookean(E=E, nu=0.3), n_boundary=16, **args)


def squeeze_disk(
    nu: float, n_boundary: int, element: str, predictor: str = "constant"
) -> dict[str, np.ndarray]:
    """Load a disk slowly between plates to Δ/D = 2.1 %; return the plate forces against Δ/D,
    and the worst penetration relative to a boundary segment."""
    mat = grancd.NeoHookean(E=E, nu=nu)
    segment = 2 * R * np.sin(np.pi / n_boundary)
    dd, bottom, top, pen = [0.0], [0.0], [0.0], 0.0
    for system, d, load in squeeze_between_plates(
        mat, R, n_boundary, 0.021, element=element, predictor=predictor
    ):
        dd.append(d)
        bottom.append(load[0])
        top.append(load[1])
        pen = max(pen, system.last_report()["max_penetration"] / segment)
    return {
        "dd": np.array(dd),
        "bottom": np.array(bottom),
        "top": np.array(top),
        "penetration": np.array(pen),
        "newton_iterations": np.array(system.totals()["newton_iterations"]),
    }


def hertz_errors(run: dict[str, np.ndarray]) -> np.ndarray:
    load = np.interp(TARGETS, run["dd"], run["bottom"])
    return load / np.array([hertz_load(t) for t in TARGETS]) - 1


@pytest.mark.parametrize(
    ("nu", "element"),
    [(0.05, "t3"), (0.34, "t3"), (0.495, "averaged_nodal_j")],
)
def test_hertz_refined_mesh_within_3_percent(nu: float, element: str) -> None:
    run = squeeze_disk(nu, 256, element)
    err = hertz_errors(run)
    assert np.all(np.abs(err) < 0.03), f"errors at Δ/D = {TARGETS}: {err}"
    # quasi-static: top and bottom plates carry the same load
    np.testing.assert_allclose(run["top"][-1], run["bottom"][-1], rtol=1e-3)
    assert run["penetration"] < 1e-3


@pytest.mark.parametrize("nu", [0.05, 0.34])
def test_hertz_production_mesh_within_10_percent(nu: float) -> None:
    run = squeeze_disk(nu, 64, "t3")
    err = hertz_errors(run)[1:]  # Δ/D = 1 % and 2 %
    assert np.all(np.abs(err) < 0.10), err
    assert run["penetration"] < 1e-3


def test_the_adaptive_predictor_changes_where_newton_starts_not_where_it_ends() -> None:
    """The same squeeze with the adaptive predictor: the plate loads agree with the constant
    predictor's to the Newton tolerance (measured: 2e-10 relative at Δ/D = 2.1 %)."""
    constant = squeeze_disk(0.34, 64, "t3")
    adaptive = squeeze_disk(0.34, 64, "t3", predictor="adaptive")
    np.testing.assert_array_equal(adaptive["dd"], constant["dd"])
    np.testing.assert_allclose(adaptive["bottom"], constant["bottom"], rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(adaptive["top"], constant["top"], rtol=1e-6, atol=1e-12)


def test_plain_t3_locks_for_nearly_incompressible_disks() -> None:
    """ν = 0.495 with plain T3 is over-stiff (volumetric locking); the averaged-nodal-J element
    removes most of it on the same mesh. Measured (n_b = 64): T3 +25–49 %, averaged −11 to +2 %."""
    locked = hertz_errors(squeeze_disk(0.495, 64, "t3"))
    relieved = hertz_errors(squeeze_disk(0.495, 64, "averaged_nodal_j"))
    assert np.all(locked[1:] > 0.15), locked
    assert np.all(np.abs(relieved[1:]) < np.abs(locked[1:]) / 2), (locked, relieved)


def test_compaction_of_incompressible_disks_keeps_phi0_exp_eps() -> None:
    """25 coarse disks, ν = 0.495, frictionless, compacted by the top wall to Φ = 0.90: Φ(ε)
    follows Φ0·exp(ε) (Φ0 from the meshed areas) within 0.5 %, no penetration beyond 1 % of a
    boundary segment."""
    packing = Packing.generate(n=25, phi0=0.72, d_min=0.02, size_ratio=1.5, seed=1)
    W, H = packing.box
    meshes = packing.meshes(n_boundary=16)
    mat = grancd.NeoHookean(E=E, nu=0.495)
    system = grancd.ContactSystem(
        meshes,
        mat,
        1180.0,
        grancd.box_walls(W, H, top_velocity=0.07),
        params=grancd.SolverParams(dt=2e-4),
    )
    area0 = system.particle_areas().sum()
    phi0 = area0 / (W * H)
    segment = min(m.boundary_lengths().min() for m in meshes)
    worst, phi, pen = 0.0, phi0, 0.0
    while phi < 0.90:
        system.advance(25)
        height = system.walls()[1, 0, 1]
        eps = -np.log(height / H)
        phi = system.particle_areas().sum() / (W * height)
        worst = max(worst, abs(phi / (phi0 * np.exp(eps)) - 1))
        pen = max(pen, system.last_report()["max_penetration"])
    assert worst < 5e-3
    assert pen < 0.01 * segment
    _, normal = system.wall_forces()
    assert normal[1] > 0 and normal[0] > 0  # jammed: both plates loaded
