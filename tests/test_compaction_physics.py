"""End-to-end physics of a compaction (ALGORITHMS.md §8.10) on a reduced quick preset: 50 disks,
frictionless, loaded quasi-statically (θ = 1, dt = 5e-4 s) to Φ = 0.90, for ν = 0.495 and
ν = 0.05 on the same packing."""

from __future__ import annotations

import numpy as np
import pytest

import grancd
from grancd.analysis import jamming_load, jamming_point

REDUCED = {
    "contact.friction": 0.0,
    "solver.theta": 1.0,
    "solver.dt": 5e-4,
    "output.frames": False,
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("compaction")
    result = {}
    for nu in (0.495, 0.05):
        cfg = grancd.Config.preset("quick").with_overrides(REDUCED | {"material.nu": nu})
        result[nu] = grancd.Simulation(cfg, out / f"nu{nu}").run()
    return result


def jammed_outputs(run, level: float = 1e-3) -> np.ndarray:
    """Outputs well past jamming: σ_yy/E* above ``level`` on both plates."""
    s = run.series
    e_star = run.config.material().E_star
    return np.minimum(s["sigma_yy_top"], s["sigma_yy_bottom"]) / e_star > level


def test_reaches_target_packing_fraction(runs) -> None:
    for run in runs.values():
        assert run.status == "finished"
        assert 0.90 <= run.series["phi"][-1] < 0.905


def test_incompressible_particles_follow_phi0_exp_strain(runs) -> None:
    s = runs[0.495].series
    deviation = np.abs(s["phi"] / (s["phi"][0] * np.exp(s["strain"])) - 1)
    assert deviation.max() < 5e-3  # measured 2.9e-3 (the particles still lose 0.3 % of area)


def test_compressible_particles_lose_area(runs) -> None:
    s = runs[0.05].series
    assert s["phi"][-1] < 0.97 * s["phi"][0] * np.exp(s["strain"][-1])


def test_quasi_static_wall_and_particle_stresses(runs) -> None:
    for nu, run in runs.items():
        s = run.series
        jammed = jammed_outputs(run)
        assert jammed.sum() >= 30, nu
        top, bottom = s["sigma_yy_top"][jammed], s["sigma_yy_bottom"][jammed]
        mismatch = np.abs(top - bottom) / top
        # median over the jammed outputs: rearrangements make single outputs dynamic
        assert np.median(mismatch) < 0.05, (nu, np.median(mismatch))  # measured 2.0 %, 2.7 %
        # Σ A_p σ^p_yy / (W H) against the plate stresses. The median over the jammed outputs
        # depends on the packing for ν = 0.05, whose run keeps internal vibrations of a few
        # particles (KE/EE 0.2-0.6 at the median jammed output): over seeds 1-3 it is
        # 0.036/0.018/0.047 (0.017/0.014/0.035 with the earlier generator, whose meshes started
        # below Φ0), against 0.010-0.012 for ν = 0.495.
        bound = {0.495: 0.02, 0.05: 0.05}[nu]
        assert np.median(s["stress_balance"][jammed]) < bound, nu
        assert s["max_penetration"].max() < 0.01 * 2 * np.pi * 0.01 / 20


def test_jamming_point_does_not_depend_on_compressibility(runs) -> None:
    phi_j = {}
    for nu, run in runs.items():
        s = run.series
        e_star = run.config.material().E_star
        load = jamming_load(s) / e_star  # the load must cross the packing
        jp = jamming_point(s["strain"], s["phi"], load, run.config.analysis.jamming_threshold)
        assert jp is not None
        phi_j[nu] = jp.phi
    assert abs(phi_j[0.495] - phi_j[0.05]) < 0.005, phi_j
