"""End-to-end physics of a compaction on a reduced quick preset: 50 disks,
frictionless, loaded quasi-statically (θ = 1, dt = 5e-4 s) to Φ = 0.90, for ν = 0.495 and
ν = 0.05 on the same packing."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

import grancd
from grancd.analysis import series_jamming_point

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
    # Read on min(top, bottom): Φ_J = 0.7459 and 0.7486. On the mobile wall alone the 50-disk
    # packing's impacts on the top plate (σ_yy/E* up to 7e-5 before jamming) make the reading at
    # s_J = 1e-5 noisier: 0.7405 and 0.7486, 0.008 apart.
    phi_j = {}
    for nu, run in runs.items():
        e_star = run.config.material().E_star
        threshold = run.config.analysis.jamming_threshold
        jp = series_jamming_point(run.series, e_star, threshold, wall="min")
        assert jp is not None
        phi_j[nu] = jp.phi
    assert abs(phi_j[0.495] - phi_j[0.05]) < 0.005, phi_j


def quasi_static_outputs(run) -> np.ndarray:
    """Jammed (σ_yy/E* above 1e-4 on both plates) and nearly at rest: kinetic energy below 10 %
    of the elastic energy (the affine motion of the packing alone is 4–6 % of it just past
    jamming)."""
    s = run.series
    e_star = run.config.material().E_star
    jammed = np.minimum(s["sigma_yy_top"], s["sigma_yy_bottom"]) / e_star > 1e-4
    return jammed & (s["kinetic_energy"] < 0.1 * s["elastic_energy"])


def yy_stresses(run, outputs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each output index: Σ_p A_p σ^p_yy, Σ_p A_p σ^LW,p_yy (Love–Weber) and
    Σ_p |σ^p_yy − σ^LW,p_yy| / Σ_p |σ^p_yy|, from results.h5."""
    mean, love, per_particle = [], [], []
    with h5py.File(run.path / "results.h5") as h5:
        for k in outputs:
            g = h5[f"output_{k:06d}"]
            area = g["particle_area"][:]
            s, lw = g["particle_stress"][:, 1, 1], g["love_weber_stress"][:, 1, 1]
            mean.append((area * s).sum())
            love.append((area * lw).sum())
            per_particle.append(np.abs(s - lw).sum() / np.abs(s).sum())
    return np.array(mean), np.array(love), np.array(per_particle)


def test_love_weber_stress_matches_particle_stress_when_quasi_static(runs) -> None:
    # The Love–Weber stress of the contact forces equals the mean particle stress up to the
    # inertia of the last step (test_observe checks that identity), so it must agree on outputs
    # near rest. Past Φ ≈ 0.81 (ν = 0.495) and 0.85 (ν = 0.05) the packing rings (kinetic energy
    # 3–6 J/m, ~100 times that of its affine motion): over all jammed outputs the aggregate is
    # 0.9 % and 1.7 %, not asserted.
    for nu, run in runs.items():
        s = run.series
        quasi_static = quasi_static_outputs(run)
        assert quasi_static.sum() >= 15, nu  # measured 21 and 39 outputs
        outputs = s["output"][quasi_static].astype(int)
        mean, love, per_particle = yy_stresses(run, outputs)
        # the series column is the per-particle relative difference of each output
        np.testing.assert_allclose(s["love_weber_error"][quasi_static], per_particle, rtol=1e-12)
        system = np.abs(love - mean).sum() / np.abs(mean).sum()
        assert system < 0.01, (nu, system)  # measured 0.06 % and 0.07 %
        column = (per_particle * np.abs(mean)).sum() / np.abs(mean).sum()
        assert column < 0.01, (nu, column)  # measured 0.20 % and 0.20 %
