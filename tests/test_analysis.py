"""Analyses on synthetic data with known answers, and the run-directory readers on a smoke run."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest
from scipy.stats import spearmanr

import grancd
from claims_data import (
    NU,
    RUN_SCATTER,
    eps_j_family,
    expected_seed_sd,
    expected_shuffle_p,
    expected_spread,
    offsets,
    stress_family,
    u_na,
)
from grancd import analysis, digest
from grancd.analysis import (
    CONTROL_FACTOR,
    DOES_NOT_HOLD,
    EVENT_FACTORS,
    HOLDS,
    INCONCLUSIVE,
    K_SEED,
    ClaimVerdict,
    backbone_point,
    claim_collapse,
    claim_decreasing,
    claim_independent,
    claim_more_events,
    collapse,
    collapse_bootstrap,
    count_events,
    cv,
    cv_series,
    find_events,
    jamming_load,
    jamming_point,
    jamming_sensitivity,
    non_affine_map,
    non_affine_series,
    paired_difference,
    particle_stress_samples,
    series_jamming_point,
    stress_pdf,
    z_excess,
    z_excess_from_series,
)
from grancd.errors import ConfigError


def synthetic(eps_j: float = 0.05):
    eps = np.linspace(0, 0.2, 201)
    phi = 0.8 * np.exp(eps)
    stress = 1e-3 * np.clip(eps - eps_j, 0.0, None) ** 1.5 / 0.15**1.5
    return eps, phi, stress


def test_backbone_point_is_where_a_backbone_holds_for_good() -> None:
    """The first output from which not every particle is a rattler at every later output: a
    backbone that forms and breaks again (output 1) does not count."""
    series = {
        "strain": np.linspace(0.0, 0.05, 6),
        "phi": np.array([0.80, 0.805, 0.81, 0.815, 0.82, 0.825]),
        "n_rattlers": np.array([10, 9, 10, 8, 5, 2]),
    }
    bp = backbone_point(series, 10)
    assert (bp.index, bp.phi, bp.strain) == (3, 0.815, 0.03)
    assert backbone_point({**series, "n_rattlers": np.full(6, 10)}, 10) is None
    with pytest.raises(ConfigError, match="n_particles"):
        backbone_point(series, 0)


def test_jamming_point_of_a_power_law_onset() -> None:
    eps, phi, stress = synthetic(0.05)
    jp = jamming_point(eps, phi, stress, 1e-5)
    # 1e-3 (x / 0.15)^1.5 = 1e-5  ->  x = 0.15 * 1e-2^(2/3)
    expected = 0.05 + 0.15 * (1e-2) ** (2 / 3)
    assert jp is not None
    assert jp.strain == pytest.approx(expected, abs=1e-3)  # grid spacing 1e-3
    assert jp.phi == pytest.approx(0.8 * np.exp(jp.strain), rel=1e-12)
    assert stress[jp.index - 1] <= 1e-5 < stress[jp.index]


def test_transient_impacts_do_not_count() -> None:
    eps, phi, stress = synthetic(0.1)
    stress = stress.copy()
    stress[10:15] = 1e-2  # an impact on the moving wall that relaxes
    jp = jamming_point(eps, phi, stress, 1e-5)
    assert jp is not None and jp.strain > 0.1


def test_sensitivity_is_monotone_in_threshold() -> None:
    eps, phi, stress = synthetic(0.05)
    sens = jamming_sensitivity(eps, phi, stress)
    strains = [sens[t].strain for t in (3e-6, 1e-5, 3e-5)]
    assert strains == sorted(strains) and strains[0] < strains[-1]


def test_never_jammed_and_bad_input() -> None:
    eps, phi, _ = synthetic()
    assert jamming_point(eps, phi, np.zeros_like(eps)) is None
    with pytest.raises(ConfigError, match="analysis.jamming_threshold"):
        jamming_point(eps, phi, eps, threshold=-1.0)
    with pytest.raises(ConfigError, match="same length"):
        jamming_point(eps, phi[:-1], eps)


# ------------------------------------------------------------------------------ stress pdf


def exp_bin_density(edges: np.ndarray, low: float, high: float) -> np.ndarray:
    """Bin averages of e^{-x} truncated to [low, high] and renormalised."""
    mass = np.exp(-edges[:-1]) - np.exp(-edges[1:])
    return mass / np.diff(edges) / (np.exp(-low) - np.exp(-high))


def test_pdf_of_exponential_samples_pooled_over_seeds() -> None:
    rng = np.random.default_rng(1)
    # three "seeds" with different stress scales: each is normalised by its own mean
    seeds = [rng.exponential(scale, 100_000) for scale in (1.0, 2.0, 5e3)]
    centres, density = stress_pdf(seeds, bins=40, range=(0.0, 6.0))
    width = 6.0 / 40
    assert centres.shape == density.shape == (40,)
    np.testing.assert_allclose(centres, np.arange(40) * width + width / 2, rtol=1e-12)
    assert (density * width).sum() == pytest.approx(1.0, rel=1e-12)
    expected = exp_bin_density(np.linspace(0, 6, 41), 0.0, 6.0)
    # 3e5 samples: the bins up to x = 3 hold > 3000 each (relative noise < 2 %)
    np.testing.assert_allclose(density[:20], expected[:20], rtol=0.06)
    assert np.max(np.abs(density - expected)) < 0.02


def test_pdf_wall_normaliser() -> None:
    rng = np.random.default_rng(2)
    seeds = [rng.exponential(3.0, 50_000), rng.exponential(7.0, 50_000)]
    means = [float(s.mean()) for s in seeds]
    by_mean = stress_pdf(seeds, bins=30, range=(0.0, 5.0))
    # the wall normaliser with the particle means is the same thing
    same = stress_pdf(seeds, "wall", wall_stresses=means, bins=30, range=(0.0, 5.0))
    np.testing.assert_allclose(same[1], by_mean[1], rtol=1e-12)
    # a wall stress twice the particle mean halves every normalised sample
    c, d = stress_pdf(seeds, "wall", wall_stresses=[2 * m for m in means], bins=50)
    w = c[1] - c[0]
    assert (d * w).sum() == pytest.approx(1.0, rel=1e-12)
    assert (c * d * w).sum() == pytest.approx(0.5, abs=0.01)  # pdf mean (binning error < w/2)


def test_pdf_bad_input() -> None:
    s = [np.array([1.0, 2.0, 3.0])]
    with pytest.raises(ConfigError, match="normaliser"):
        stress_pdf(s, "median")
    with pytest.raises(ConfigError, match="wall_stresses"):
        stress_pdf(s, "wall")
    with pytest.raises(ConfigError, match="wall_stresses"):
        stress_pdf(s, "wall", wall_stresses=[1.0, 2.0])
    with pytest.raises(ConfigError, match="wall_stresses"):
        stress_pdf(s, "wall", wall_stresses=[-1.0])
    with pytest.raises(ConfigError, match=r"samples_list\[0\].*positive mean"):
        stress_pdf([np.array([-1.0, -2.0])])
    with pytest.raises(ConfigError, match="bins"):
        stress_pdf(s, bins=0)
    with pytest.raises(ConfigError, match="range"):
        stress_pdf(s, range=(2.0, 1.0))
    with pytest.raises(ConfigError, match="range"):
        stress_pdf(s, range=(10.0, 11.0))
    with pytest.raises(ConfigError, match="samples_list"):
        stress_pdf([])
    with pytest.raises(ConfigError, match=r"samples_list\[1\]"):
        stress_pdf([np.ones(3), np.array([1.0, np.nan])])


# ------------------------------------------------------------------------------ cv


def test_cv_exact_and_of_exponential() -> None:
    # mean 2.5, population variance 1.25
    cp, cs = cv([1.0, 2.0, 3.0, 4.0])
    assert cp == pytest.approx(0.2, rel=1e-14)
    assert cs == pytest.approx(np.sqrt(0.2), rel=1e-14)
    assert cv([5.0, 5.0, 5.0]) == (0.0, 0.0)
    # exponential: variance = mean^2, so both are 1 (sd of the estimate ~ 2/sqrt(n))
    cp, cs = cv(np.random.default_rng(3).exponential(4.0, 200_000))
    assert cp == pytest.approx(1.0, abs=0.02) and cs == pytest.approx(1.0, abs=0.01)
    assert cp == pytest.approx(cs**2, rel=1e-12)
    with pytest.raises(ConfigError, match="samples.*positive mean"):
        cv([-1.0, 1.0])
    with pytest.raises(ConfigError, match="samples"):
        cv([])


# ------------------------------------------------------------------------------ coordination


def synthetic_series(eps_j: float = 0.05) -> dict[str, np.ndarray]:
    eps, phi, stress = synthetic(eps_j)
    e_star = 2e5
    z = 1.0 + 3.0 * np.sqrt(np.clip(eps - eps_j, 0.0, None))
    return {
        "strain": eps,
        "phi": phi,
        "sigma_yy_top": stress * e_star,
        "z": z,
        "z_no_rattlers": z + 0.5,
        "z_walls": z + 0.25,
    }


def test_z_excess_on_a_synthetic_series() -> None:
    series = synthetic_series(0.05)
    out = z_excess_from_series(series, 2e5, 1e-5)
    jp = jamming_point(series["strain"], series["phi"], series["sigma_yy_top"] / 2e5, 1e-5)
    assert jp is not None
    i = out["jamming_index"]
    assert i == jp.index and out["phi_j"] == jp.phi and out["strain_j"] == jp.strain
    np.testing.assert_allclose(out["phi_minus_phi_j"], series["phi"] - jp.phi, rtol=0, atol=0)
    assert out["phi_minus_phi_j"][i] == 0.0
    assert np.all(out["phi_minus_phi_j"][:i] < 0) and np.all(out["phi_minus_phi_j"][i + 1 :] > 0)
    # onset x_J = 0.15 (1e-2)^(2/3) past eps_j, so Z(eps_J) = 1 + 3 sqrt(x_J) within the grid
    x_j = 0.15 * (1e-2) ** (2 / 3)
    assert out["z_at_jamming"] == pytest.approx(1.0 + 3.0 * np.sqrt(x_j), abs=0.03)
    assert out["z_no_rattlers_at_jamming"] == out["z_at_jamming"] + 0.5
    assert out["z_walls_at_jamming"] == out["z_at_jamming"] + 0.25
    np.testing.assert_array_equal(out["z"], series["z"])


def plates_series() -> dict[str, np.ndarray]:
    """The mobile (top) wall loaded from ε = 0.05 (1e-3 (x / 0.15)^1.5, x = ε − 0.05), the fixed
    bottom wall only from ε = 0.08 (1.5e-3 (x / 0.15)^1.5, x = ε − 0.08: the load takes that long
    to cross the packing); the bottom stress passes the top one at ε = 0.177."""
    series = synthetic_series(0.05)
    bottom = 1.5 * synthetic(0.08)[2] * 2e5
    assert bottom[-1] > series["sigma_yy_top"][-1]  # min(top, bottom) switches plate
    return series | {"sigma_yy_bottom": bottom}


def test_jamming_is_read_on_the_mobile_wall_by_default() -> None:
    series = plates_series()
    mobile = series_jamming_point(series, 2e5, 1e-5)
    both = series_jamming_point(series, 2e5, 1e-5, wall="min")
    assert mobile is not None and both is not None
    # the onsets: 1e-3 (x / 0.15)^1.5 = 1e-5 on the top plate, 1.5e-3 (…) = 1e-5 on the bottom
    eps_top = 0.05 + 0.15 * (1e-5 / 1e-3) ** (2 / 3)  # 0.0570
    eps_bottom = 0.08 + 0.15 * (1e-5 / 1.5e-3) ** (2 / 3)  # 0.0853
    assert mobile.strain == pytest.approx(eps_top, abs=1e-3)  # the grid spacing
    assert both.strain == pytest.approx(eps_bottom, abs=1e-3)
    assert mobile.phi == pytest.approx(0.8 * np.exp(eps_top), abs=1e-3)  # 0.8469
    assert both.phi == pytest.approx(0.8 * np.exp(eps_bottom), abs=1e-3)  # 0.8712
    np.testing.assert_array_equal(jamming_load(series), series["sigma_yy_top"])
    np.testing.assert_array_equal(
        jamming_load(series, "min"), np.minimum(series["sigma_yy_top"], series["sigma_yy_bottom"])
    )
    # z_excess_from_series follows the same readings
    z_mobile = z_excess_from_series(series, 2e5, 1e-5)
    z_min = z_excess_from_series(series, 2e5, 1e-5, wall="min")
    assert (z_mobile["phi_j"], z_mobile["jamming_index"], z_mobile["wall"]) == (
        mobile.phi,
        mobile.index,
        "mobile",
    )
    assert (z_min["phi_j"], z_min["jamming_index"], z_min["wall"]) == (both.phi, both.index, "min")
    assert z_min["z_at_jamming"] == series["z"][both.index]


def test_loose_stress_is_the_largest_plate_stress_before_one_contact_per_particle() -> None:
    e_star = 2e5
    series = {
        "z": np.array([0.0, 0.4, 0.9, 1.0, 2.5, 0.8]),
        "sigma_yy_top": np.array([9.0, 20.0, 40.0, 1e3, 5e3, 60.0]),
        "sigma_yy_bottom": np.array([0.0, 0.0, 10.0, 1e3, 5e3, 30.0]),
    }
    # outputs 1, 2 and 5 are loose (output 0 is the start, Z = 1.0 is not below 1)
    assert grancd.analysis.loose_stress(series, e_star) == 60.0 / e_star
    assert grancd.analysis.loose_stress(series, e_star, wall="min") == 30.0 / e_star
    assert grancd.analysis.loose_stress(series, e_star, z_below=3.0) == 5e3 / e_star
    series["z"][1:] = 1.5
    assert np.isnan(grancd.analysis.loose_stress(series, e_star))
    with pytest.raises(ConfigError, match="missing columns"):
        grancd.analysis.loose_stress({"sigma_yy_top": np.ones(3)}, e_star)


def test_jamming_wall_bad_input() -> None:
    series = plates_series()
    with pytest.raises(ConfigError, match=r"`wall`: 'top' \(allowed: 'mobile', 'min'\)"):
        jamming_load(series, "top")
    with pytest.raises(ConfigError, match="`wall`"):
        z_excess_from_series(series, 2e5, wall="bottom")
    no_bottom = synthetic_series()
    with pytest.raises(ConfigError, match=r"missing columns \['sigma_yy_bottom'\].*wall='min'"):
        series_jamming_point(no_bottom, 2e5, wall="min")
    with pytest.raises(ConfigError, match="sigma_yy_top"):
        jamming_load({"sigma_yy_bottom": np.ones(3)})
    with pytest.raises(ConfigError, match="e_star"):
        series_jamming_point(series, -1.0)


def test_z_excess_bad_input() -> None:
    series = synthetic_series()
    series["sigma_yy_top"] = np.zeros_like(series["phi"])
    with pytest.raises(ConfigError, match="never jams"):
        z_excess_from_series(series, 2e5)
    with pytest.raises(ConfigError, match="z_walls"):
        z_excess_from_series({k: v for k, v in synthetic_series().items() if k != "z_walls"}, 1.0)
    with pytest.raises(ConfigError, match="e_star"):
        z_excess_from_series(synthetic_series(), 0.0)


# ------------------------------------------------------------------------------ events


def spiky(trend: float = 0.0) -> tuple[np.ndarray, list[int]]:
    rng = np.random.default_rng(4)
    u = 1.0 + 0.05 * rng.standard_normal(600) + trend * np.linspace(0, 1, 600)
    spikes = [40, 151, 300, 420, 555]
    for k in spikes:
        u[k] += 1.0
    u[301] += 0.6  # a two-output event: still one peak, at its maximum
    return u, spikes


def test_count_events_on_baseline_plus_spikes() -> None:
    u, spikes = spiky()
    assert count_events(u) == 5
    np.testing.assert_array_equal(find_events(u), spikes)
    assert count_events(u[:30]) == 0  # noise alone: no 5-sigma excursion
    assert count_events(np.ones(50)) == 0
    flat = np.ones(50)
    flat[[10, 30]] = 3.0
    assert count_events(flat) == 2  # zero MAD: anything above the baseline
    # a higher threshold than the spikes (1.0 = 20 sigma) finds none
    assert count_events(u, factor=30.0) == 0


def test_an_oscillating_episode_is_one_event() -> None:
    """Samples that alternate about the threshold from one output to the next (a measured
    medium run at 5 robust s.d. = 2.25: 2.62, 1.39, 2.72, 1.10, ...) are one episode: the
    event lasts until the residual falls back below the release level (1 s.d.)."""
    rng = np.random.default_rng(7)
    u = 0.6 + 0.33 * rng.standard_normal(400)  # threshold about 0.6 + 5 × 0.33 = 2.25
    burst = [2.62, 1.39, 2.72, 1.10, 2.65, 1.23, 2.56, 1.19, 2.59]
    u[200 : 200 + len(burst)] = burst
    u[320] = 2.5
    np.testing.assert_array_equal(find_events(u), [202, 320])
    # without hysteresis every excursion above the threshold counts
    assert count_events(u, release=5.0) == 6
    with pytest.raises(ConfigError, match="release"):
        count_events(u, factor=3.0, release=4.0)
    with pytest.raises(ConfigError, match="release"):
        count_events(u, release=-1.0)


def test_count_events_with_a_drifting_baseline() -> None:
    u, spikes = spiky(trend=3.0)
    # the global median baseline mistakes the upper end of the drift for events
    assert count_events(u) != 5
    np.testing.assert_array_equal(find_events(u, window=21), spikes)
    with pytest.raises(ConfigError, match="window"):
        count_events(u, window=20)
    with pytest.raises(ConfigError, match="window"):
        count_events(u, window=1)
    with pytest.raises(ConfigError, match="factor"):
        count_events(u, factor=0.0)
    with pytest.raises(ConfigError, match="u_na"):
        count_events([1.0, np.inf])


# ------------------------------------------------------------------------------ collapse


def line(c: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return x, c * (1.0 + x)


def test_collapse_known_spreads() -> None:
    xa, xb, xc = np.linspace(0, 1, 11), np.linspace(0.2, 1.5, 7), np.linspace(-1, 0.9, 50)
    same = collapse([line(1.0, xa), line(1.0, xb), line(1.0, xc)])
    assert same.spread == pytest.approx(0.0, abs=1e-14)
    assert same.x_range == pytest.approx((0.2, 0.9), rel=1e-14)
    assert same.grid.shape == same.pointwise.shape == (100,)
    # y and 2y: (2 - 1)/1.5 at every x (linear interpolation of lines is exact)
    two = collapse([line(1.0, xa), line(2.0, xb)], n_grid=17)
    assert two.spread == pytest.approx(2 / 3, rel=1e-12)
    assert collapse([line(1.0, xa), line(2.0, xb)], log=True).spread == pytest.approx(
        np.log10(2.0), rel=1e-12
    )
    three = collapse([line(1.0, xa), line(1.1, xb), line(1.2, xc)])
    assert three.spread == pytest.approx(0.2 / 1.1, rel=1e-12)
    # unsorted input is sorted; x_range clips the common range
    shuffled = (xa[::-1], line(2.0, xa)[1][::-1])
    clipped = collapse([line(1.0, xa), shuffled], x_range=(0.5, 2.0))
    assert clipped.x_range == (0.5, 1.0) and clipped.spread == pytest.approx(2 / 3, rel=1e-12)


def test_collapse_of_curves_differing_only_somewhere() -> None:
    x = np.linspace(0, 1, 101)
    y1 = np.ones_like(x)
    y2 = np.where(x > 0.5, 3.0, 1.0)  # ratio 3 on the upper half: pointwise spread 1
    res = collapse([(x, y1), (x, y2)], n_grid=1001)
    # the interpolated step ramps over one sample spacing (0.01), which bounds the error
    assert res.spread == pytest.approx(0.5, abs=0.01)
    assert res.pointwise[res.grid > 0.51] == pytest.approx(1.0, rel=1e-12)
    assert np.all(res.pointwise[res.grid <= 0.5] == 0.0)


def test_collapse_bad_input() -> None:
    x = np.linspace(0, 1, 5)
    with pytest.raises(ConfigError, match="at least 2 curves"):
        collapse([line(1.0, x)])
    with pytest.raises(ConfigError, match="overlap"):
        collapse([line(1.0, x), line(1.0, x + 2)])
    with pytest.raises(ConfigError, match="x_range"):
        collapse([line(1.0, x), line(1.0, x)], x_range=(1.0, 0.0))
    with pytest.raises(ConfigError, match="positive y"):
        collapse([(x, x - 0.5), line(1.0, x)], log=True)
    with pytest.raises(ConfigError, match="mean y"):
        collapse([(x, -1 - x), line(1.0, x)])
    with pytest.raises(ConfigError, match="same length"):
        collapse([(x, x[:-1]), line(1.0, x)])
    with pytest.raises(ConfigError, match="n_grid"):
        collapse([line(1.0, x), line(1.0, x)], n_grid=1)


def noisy_groups(sd: float = 0.01, n_seeds: int = 4) -> dict[float, list]:
    rng = np.random.default_rng(5)
    groups = {}
    for c in (1.0, 1.1, 1.2):
        curves = []
        for _ in range(n_seeds):
            x = np.sort(rng.uniform(0, 1, 40))
            x[0], x[-1] = 0.0, 1.0
            curves.append((x, c * (1.0 + x) * (1.0 + sd * rng.standard_normal())))
        groups[c] = curves
    return groups


def test_collapse_bootstrap() -> None:
    true = 0.2 / 1.1
    spread, lo, hi = collapse_bootstrap(noisy_groups(), n_boot=300, seed=7)
    assert lo <= true <= hi
    assert lo <= spread <= hi and hi - lo < 0.05
    # deterministic with its seed, different with another
    assert collapse_bootstrap(noisy_groups(), n_boot=300, seed=7) == (spread, lo, hi)
    assert collapse_bootstrap(noisy_groups(), n_boot=300, seed=8) != (spread, lo, hi)
    # without seed scatter every replicate is the point estimate, which is exact
    s0, l0, h0 = collapse_bootstrap(noisy_groups(sd=0.0), n_boot=20)
    assert s0 == pytest.approx(true, rel=1e-12)
    assert l0 == pytest.approx(true, rel=1e-12) and h0 == pytest.approx(true, rel=1e-12)
    # more seed scatter, wider interval
    _, l2, h2 = collapse_bootstrap(noisy_groups(sd=0.05), n_boot=300, seed=7)
    assert h2 - l2 > hi - lo
    with pytest.raises(ConfigError, match="curves_by_group"):
        collapse_bootstrap({1.0: noisy_groups()[1.0]})
    with pytest.raises(ConfigError, match="n_boot"):
        collapse_bootstrap(noisy_groups(), n_boot=0)
    with pytest.raises(ConfigError, match="ci"):
        collapse_bootstrap(noisy_groups(), ci=1.0)


# ------------------------------------------------------------------------------ claims

# Linear interpolation of the exponential curves between samples (401 per curve) biases the
# spreads by at most ~1e-4 decade: the bound the expected numbers are asserted to.
INTERP = 2e-4


def test_claim_collapse_holds_with_its_numbers() -> None:
    by_phi, by_eps = stress_family()
    v = claim_collapse(by_phi, by_eps, default_tolerance=0.15, log=True, what="σ", control_what="ε")
    off = offsets()
    assert isinstance(v, ClaimVerdict) and v.verdict == HOLDS and v.holds
    assert v.statistic == pytest.approx(expected_spread(off), abs=INTERP)  # 0.0077
    assert v.details["seed_sd"] == pytest.approx(expected_seed_sd(off), abs=INTERP)
    assert v.tolerance == pytest.approx(K_SEED * v.details["seed_sd"], rel=1e-12)
    assert v.tolerance_rule == f"2 × seed s.d. {v.details['seed_sd']:.3g}"
    # against ε the groups part by L·(c_3 − c_1)·ε: 10 · 0.4 · mean ε (0.1), plus e_3 − e_1
    means = RUN_SCATTER.mean(axis=1)
    assert v.control == pytest.approx(0.4 + means[2] - means[0], abs=INTERP)
    assert v.control >= CONTROL_FACTOR * v.tolerance
    assert v.details["shuffle_p"] == pytest.approx(expected_shuffle_p(off), rel=1e-12)
    assert v.details["shuffle_assignments"] == 36
    assert v.n_seeds == 3 and v.calibration == "calibrated on 3 seeds"
    assert "\n" not in v.text and f"spread {v.statistic:.3g} decades" in v.text
    # deterministic
    assert claim_collapse(by_phi, by_eps, default_tolerance=0.15, log=True) == claim_collapse(
        by_phi, by_eps, default_tolerance=0.15, log=True
    )


def test_claim_collapse_violated_does_not_hold() -> None:
    effect = (0.0, 0.15, 0.3)  # a ν effect of 0.3 decade, three times the tolerance
    by_phi, by_eps = stress_family(effect=effect)
    v = claim_collapse(by_phi, by_eps, default_tolerance=0.15, log=True)
    assert v.verdict == DOES_NOT_HOLD
    assert v.statistic == pytest.approx(expected_spread(offsets(effect)), abs=INTERP)
    assert v.statistic > v.tolerance == pytest.approx(2 * expected_seed_sd(offsets()), abs=1e-3)
    assert v.reason.startswith(f"spread {v.statistic:.3g} decades > tolerance")
    # the ν ordering is the same in every seed: the true labels are the most spread of all 36
    assert v.details["shuffle_p"] == pytest.approx(1 / 36, rel=1e-12)


def test_claim_collapse_negative_controls() -> None:
    # Φ(ε) the same for every ν: the curves collapse as well against ε as against Φ, so the
    # test cannot tell a collapse from no collapse
    by_phi, by_eps = stress_family(gain=(0.8, 0.8, 0.8))
    v = claim_collapse(by_phi, by_eps, default_tolerance=0.15, log=True, control_what="ε")
    assert v.verdict == INCONCLUSIVE and v.statistic <= v.tolerance
    assert v.control == pytest.approx(v.statistic, abs=INTERP)
    assert "against ε the curves spread" in v.reason
    # a consistent ν effect (0, 0.05, 0.1 decade) hidden in a packing scatter of 0.2: within the
    # tolerance, but the true labels are the most spread of the 36 relabellings within seeds
    effect, packing = (0.0, 0.05, 0.1), (-0.2, 0.0, 0.2)
    zero = np.zeros((3, 3))
    by_phi, by_eps = stress_family(effect, packing, scatter=zero, slope=40.0)
    w = claim_collapse(by_phi, by_eps, default_tolerance=0.15, log=True)
    assert w.statistic == pytest.approx(0.1, abs=2e-3)  # the steeper curve: 2e-3 interpolation
    assert w.tolerance == pytest.approx(0.4, abs=2e-3) and w.statistic < w.tolerance
    assert w.control >= CONTROL_FACTOR * w.tolerance
    assert w.details["shuffle_p"] == pytest.approx(1 / 36, rel=1e-12)
    assert w.verdict == DOES_NOT_HOLD and "shuffled labels collapse better" in w.reason
    # two ν × three seeds: 4 relabellings, p ≥ 1/4 can never reach 0.05
    by_phi, by_eps = stress_family(n_groups=2)
    u = claim_collapse(by_phi, by_eps, default_tolerance=0.15, log=True)
    assert u.verdict == INCONCLUSIVE and "only 4 assignments" in u.reason
    # sampling the relabellings: 10 of them cannot reach 0.05 either
    t = claim_collapse(*stress_family(), default_tolerance=0.15, log=True, max_shuffles=10)
    assert t.verdict == INCONCLUSIVE and t.details["shuffle_assignments"] == 10


def test_claim_collapse_with_one_seed_is_uncalibrated() -> None:
    by_phi, by_eps = stress_family(n_seeds=1)
    v = claim_collapse(by_phi, by_eps, default_tolerance=0.15, log=True)
    assert v.tolerance == 0.15 and np.isnan(v.details["seed_sd"])
    assert v.tolerance_rule == "declared default 0.15, uncalibrated (1 seed)"
    assert v.calibration == "uncalibrated (1 seed)" and v.n_seeds == 1
    # e_g1 = (0, 0.01, −0.021): spread 0.031 within 0.15, but no label shuffle with one seed
    assert v.statistic == pytest.approx(0.031, abs=INTERP)
    assert v.verdict == INCONCLUSIVE and v.reason == "label shuffle needs 2 seeds or more"
    by_phi, by_eps = stress_family(effect=(0.0, 0.1, 0.2), n_seeds=1)
    w = claim_collapse(by_phi, by_eps, default_tolerance=0.15, log=True)
    assert w.verdict == DOES_NOT_HOLD and w.statistic == pytest.approx(0.179, abs=INTERP)


def test_claim_collapse_relative_and_bad_input() -> None:
    # relative spread (Z-like): y = c_g (1 + x) per seed, c = 1, 1.1, 1.2, exact on the grid
    x = np.linspace(0.0, 1.0, 11)
    curves = {c: {s: (x, c * (1 + x) * (1 + 0.1 * (s - 2))) for s in (1, 2, 3)} for c in NU}
    flat = {c: {s: (x, 1 + x) for s in (1, 2, 3)} for c in NU}
    v = claim_collapse(curves, flat, default_tolerance=0.15)
    means = np.array(NU)
    assert v.statistic == pytest.approx(np.ptp(means) / means.mean(), rel=1e-12)
    # seed factors 0.9, 1, 1.1: s.d. 0.1·c over seeds, pooled √(mean c²)·0.1, over the mean c
    pooled = 0.1 * np.sqrt(np.mean(means**2)) / means.mean()
    assert v.details["seed_sd"] == pytest.approx(pooled, rel=1e-12)
    assert v.control == 0.0 and v.verdict == DOES_NOT_HOLD  # 0.98 > 2·0.11
    # a seed missing from one group is dropped: the comparison is between the same packings
    partial = {c: dict(fam) for c, fam in curves.items()}
    del partial[NU[0]][3]
    assert claim_collapse(partial, flat, default_tolerance=0.15).n_seeds == 2
    with pytest.raises(ConfigError, match="no seed common"):
        claim_collapse({1: {1: (x, x + 1)}, 2: {2: (x, x + 1)}}, flat, default_tolerance=0.1)
    with pytest.raises(ConfigError, match="at least 2 group"):
        claim_collapse({1: {1: (x, x + 1)}}, flat, default_tolerance=0.1)
    with pytest.raises(ConfigError, match=r"curves\[0.05\]"):
        claim_collapse({0.05: [(x, x + 1)], 0.34: {1: (x, x)}}, flat, default_tolerance=0.1)
    with pytest.raises(ConfigError, match="default_tolerance"):
        claim_collapse(curves, flat, default_tolerance=-0.1)
    with pytest.raises(ConfigError, match="factor"):
        claim_collapse(curves, flat, default_tolerance=0.1, factor=0.5)
    with pytest.raises(ConfigError, match="alpha"):
        claim_collapse(curves, flat, default_tolerance=0.1, alpha=1.0)


def test_paired_difference() -> None:
    d = paired_difference({1: 1.0, 2: 2.0, 3: 4.0, 9: 0.0}, {1: 0.5, 2: 1.0, 3: 3.5})
    # differences 0.5, 1.0, 0.5 over the common seeds 1–3
    assert d.n == 3 and d.mean == pytest.approx(2 / 3, rel=1e-12)
    assert d.se == pytest.approx(np.std([0.5, 1.0, 0.5], ddof=1) / np.sqrt(3), rel=1e-12)
    one = paired_difference({1: 1.0}, {1: 0.25})
    assert one.mean == 0.75 and np.isnan(one.se)


def test_claim_independent_holds_with_its_numbers() -> None:
    # ν = 0.34 differs from ν = 0.05 by (6, −2, −1)e-4 per seed, ν = 0.495 equals ν = 0.05
    noise = [[0, 0, 0], [6e-4, -2e-4, -1e-4], [0, 0, 0]]
    values, control = eps_j_family(noise=noise)
    v = claim_independent(values, control, default_tolerance=5e-3, what="ε_J")
    d = np.array([-6e-4, 2e-4, 1e-4])  # 0.05 − 0.34
    se = np.std(d, ddof=1) / np.sqrt(3)
    assert v.verdict == HOLDS and v.n_seeds == 3
    assert v.statistic == pytest.approx(abs(d.mean()), rel=1e-9)
    assert v.details["difference_se"] == pytest.approx(se, rel=1e-9)
    assert v.tolerance == pytest.approx(2 * se, rel=1e-9)
    assert v.tolerance_rule == f"2 × paired s.e. {se:.3g}"
    assert v.control == pytest.approx(0.02, rel=1e-9)  # the μ_f shift of every (ν, seed)
    assert "worst pair 0.05 vs 0.34" in v.text


def test_claim_independent_violated_does_not_hold() -> None:
    # a ν effect of 0.003 per step of ν, identical in every packing; the packings scatter ε_J
    # by ~0.01, so unpaired standard errors would hide it
    values, control = eps_j_family(shift=(0.0, 0.003, 0.006))
    v = claim_independent(values, control, default_tolerance=5e-3, resolution=5e-4)
    assert v.verdict == DOES_NOT_HOLD
    assert v.statistic == pytest.approx(0.006, rel=1e-9)
    assert v.tolerance == 5e-4 and "raised to the resolution 0.0005" in v.tolerance_rule
    unpaired_se = np.hypot(
        *(np.std(list(values[nu].values()), ddof=1) / np.sqrt(3) for nu in (0.05, 0.495))
    )
    assert 0.006 / unpaired_se < K_SEED  # an unpaired test would have called it independent


def test_claim_independent_negative_controls() -> None:
    noise = [[0, 0, 0], [6e-4, -2e-4, -1e-4], [0, 0, 0]]
    # ε_J barely moves with μ_f either: the test cannot tell independence from dependence
    values, control = eps_j_family(noise=noise, friction_shift=5e-4)
    v = claim_independent(values, control, default_tolerance=5e-3)
    assert v.verdict == INCONCLUSIVE and v.control == pytest.approx(5e-4, rel=1e-9)
    assert v.control < CONTROL_FACTOR * v.details["widest_tolerance"]
    # no control condition at all
    w = claim_independent(values, None, default_tolerance=5e-3)
    assert w.verdict == INCONCLUSIVE and np.isnan(w.control)
    # one seed: the declared default, uncalibrated
    one = {nu: {1: fam[1]} for nu, fam in values.items()}
    shifted = {nu: {1: fam[1] - 0.02} for nu, fam in values.items()}
    u = claim_independent(one, shifted, default_tolerance=5e-3)
    assert u.tolerance == 5e-3 and u.calibration == "uncalibrated (1 seed)"
    assert u.verdict == HOLDS  # Δ = 0 ≤ 0.005 and the μ_f shift 0.02 ≥ 3 × 0.005
    with pytest.raises(ConfigError, match="values_by_group"):
        claim_independent({1: {1: 0.5}}, default_tolerance=0.1)
    with pytest.raises(ConfigError, match="control_by_group"):
        claim_independent(values, {9: {9: 0.0}}, default_tolerance=0.1)
    with pytest.raises(ConfigError, match="resolution"):
        claim_independent(values, default_tolerance=0.1, resolution=-1.0)


def test_claim_decreasing() -> None:
    x = np.linspace(0.7, 0.95, 61)
    peak = np.where(x < 0.8, 10 * (x - 0.7), 1.0 / x)  # rises up to Φ_J = 0.8, then falls
    falling = {s: (x, peak * (1 + 0.1 * s)) for s in (1, 2, 3)}
    v = claim_decreasing(falling, 0.8, what="C_v")
    n = int(np.count_nonzero(x > 0.8))
    assert v.verdict == HOLDS and v.statistic == pytest.approx(-1.0, rel=1e-12)
    assert v.tolerance == 0.0 and v.details["rho_se"] == 0.0 and v.details["n_points"] == n
    # the shuffled mean of 3 ρ over n points: sd ≈ 1/√(3(n − 1)); its 5 % quantile ≈ −1.645 sd
    assert v.control == pytest.approx(-1.645 / np.sqrt(3 * (n - 1)), abs=0.02)
    assert claim_decreasing(falling, 0.8) == claim_decreasing(falling, 0.8)  # seeded shuffles
    # per-seed noise: ρ̄ and its s.e. as scipy computes them
    rng = np.random.default_rng(6)
    noisy = {s: (x, 1.0 / x + 0.02 * rng.standard_normal(x.size)) for s in (1, 2, 3)}
    rhos = [spearmanr(x[x > 0.8], y[x > 0.8]).statistic for _, y in noisy.values()]
    w = claim_decreasing(noisy, {1: 0.8, 2: 0.8, 3: 0.8})
    assert w.statistic == pytest.approx(np.mean(rhos), rel=1e-12)
    assert w.tolerance == pytest.approx(-2 * np.std(rhos, ddof=1) / np.sqrt(3), rel=1e-12)
    assert w.verdict == HOLDS
    # violated: C_v rising beyond Φ_J
    rising = {s: (x, x * (1 + 0.1 * s)) for s in (1, 2, 3)}
    u = claim_decreasing(rising, 0.8)
    assert u.verdict == DOES_NOT_HOLD and u.statistic == pytest.approx(1.0)
    # two seeds fall, one rises (ρ = 0.33): ρ̄ = −0.56 ± 0.44, neither resolved nor refuted
    mixed = {1: falling[1], 2: falling[2], 3: (x, 1.0 / x + 0.4 * (x > 0.9))}
    m = claim_decreasing(mixed, 0.8)
    m_rho = np.mean([-1.0, -1.0, spearmanr(x[x > 0.8], mixed[3][1][x > 0.8]).statistic])
    assert m.statistic == pytest.approx(m_rho, rel=1e-12)
    assert m.tolerance < m.statistic < -m.tolerance and m.verdict == INCONCLUSIVE
    assert "the decrease is not resolved" in m.reason
    # negative control: 3 points per seed fall, but a random order falls as often (1 in 6)
    short = {1: (x[:3], 1.0 / x[:3])}
    t = claim_decreasing(short, 0.0)
    assert t.statistic == -1.0 and t.control == -1.0 and t.verdict == INCONCLUSIVE
    assert t.calibration == "uncalibrated (1 seed)" and t.tolerance == 0.0
    with pytest.raises(ConfigError, match="beyond"):
        claim_decreasing(falling, 0.949)
    with pytest.raises(ConfigError, match="curves"):
        claim_decreasing({}, 0.8)


def test_claim_more_events() -> None:
    more = {s: u_na([20, 90, 150]) for s in (1, 2, 3)}
    fewer = {s: u_na([60]) for s in (1, 2, 3)}
    v = claim_more_events(more, fewer, fewer, fewer)
    assert v.verdict == HOLDS and v.statistic == 2.0 and v.control == 0.0
    assert v.tolerance == 0.0 and v.tolerance_rule == "2 × paired s.e. 0"
    assert [v.details[f"difference_at_{f:g}"] for f in EVENT_FACTORS] == [2.0, 2.0, 2.0]
    # one seed more in `more`: only common seeds count, with a paired s.e. from seed 3's 3 extra
    extra = {**more, 3: u_na([20, 90, 150, 170, 185])}
    w = claim_more_events(extra, fewer, fewer, fewer)
    assert w.statistic == pytest.approx(8 / 3) and w.tolerance == pytest.approx(
        2 * np.std([2, 2, 4], ddof=1) / np.sqrt(3)
    )
    # violated: as many events for both ν
    u = claim_more_events(fewer, fewer, fewer, fewer)
    assert u.verdict == DOES_NOT_HOLD and u.statistic == 0.0
    # differences 2, 0, −1: Δ = 1/3 ± 0.88, neither resolved nor refuted
    scattered = {1: more[1], 2: fewer[2], 3: u_na([])}
    s3 = claim_more_events(scattered, fewer, fewer, fewer)
    assert s3.statistic == pytest.approx(1 / 3) and s3.verdict == INCONCLUSIVE
    assert s3.tolerance == pytest.approx(2 * np.std([2, 0, -1], ddof=1) / np.sqrt(3))
    # negative control: the same difference at μ_f = 0, where the paper sees none
    t = claim_more_events(more, fewer, more, fewer)
    assert t.verdict == INCONCLUSIVE and t.control == 2.0
    # spikes of 5.6 robust σ: events at 3σ and 5σ, none at 8σ — the threshold decides
    bumps = np.where(np.isin(np.arange(200), [20, 90]), 0.3, 0.0)
    weak = {s: u_na([60]) + bumps for s in (1, 2, 3)}
    r = claim_more_events(weak, fewer, fewer, fewer)
    assert r.verdict == INCONCLUSIVE and "depends on the threshold" in r.reason
    assert [r.details[f"difference_at_{f:g}"] for f in EVENT_FACTORS] == [2.0, 2.0, 0.0]
    # the rate per 0.1 of strain, reported only when the strains are given
    assert "strain" not in v.text and "rate_difference_per_0.1_strain" not in v.details
    spans = {
        "strain_more": dict.fromkeys((1, 2, 3), 0.2),
        "strain_fewer": dict.fromkeys((1, 2, 3), 0.1),
    }
    p = claim_more_events(more, fewer, fewer, fewer, **spans)
    assert p.details["rate_difference_per_0.1_strain"] == pytest.approx(0.5)  # 3/2 − 1/1
    assert "Per 0.1 of strain (not judged): Δ = 0.5 ± 0, from ε = 0.2 against 0.1 per run" in p.text
    assert p.verdict == v.verdict and p.statistic == v.statistic  # not judged
    # twice the strain and twice the events: Δ = 1 event per run, the same rate per strain
    longer = {s: u_na([20, 150], n=400) for s in (1, 2, 3)}
    q = claim_more_events(longer, fewer, fewer, fewer, **spans)
    assert q.statistic == 1.0 and q.details["rate_difference_per_0.1_strain"] == 0.0
    with pytest.raises(ConfigError, match="strain_fewer"):
        claim_more_events(more, fewer, fewer, fewer, **{**spans, "strain_fewer": {1: 0.1}})
    with pytest.raises(ConfigError, match="strain_more"):
        claim_more_events(
            more, fewer, fewer, fewer, **{**spans, "strain_more": {1: 0.2, 2: 0.0, 3: 0.2}}
        )
    one = claim_more_events({1: more[1]}, {1: fewer[1]}, {1: fewer[1]}, {1: fewer[1]})
    assert one.verdict == HOLDS and one.calibration == "uncalibrated (1 seed)"
    with pytest.raises(ConfigError, match="control_fewer"):
        claim_more_events(more, fewer, fewer, {})
    with pytest.raises(ConfigError, match="factors"):
        claim_more_events(more, fewer, fewer, fewer, factors=())


# ------------------------------------------------------------------------------ readers


MAP_PHI = 0.75


@pytest.fixture(scope="module")
def smoke(tmp_path_factory) -> grancd.Run:
    out = tmp_path_factory.mktemp("analysis") / "smoke"
    cfg = grancd.Config.preset("smoke").replace("analysis.nonaffine_map_phi", [MAP_PHI])
    return grancd.Simulation(cfg, out).run()


def test_particle_stress_samples(smoke: grancd.Run) -> None:
    s = smoke.series
    target = 0.7612
    samples, info = particle_stress_samples(smoke.path, target)  # from a directory
    k = int(np.argmin(np.abs(s["phi"] - target)))
    assert info.output == int(s["output"][k]) and info.phi == s["phi"][k]
    assert abs(info.phi - target) <= np.max(np.diff(s["phi"]))
    assert info.phi_target == target and info.strain == s["strain"][k]
    assert info.wall_stress == s["sigma_yy_top"][k] > 0
    n = smoke.config.packing.n
    assert samples.shape == (n,)
    with h5py.File(smoke.path / "results.h5") as h5:
        stress = h5[f"output_{info.output:06d}/particle_stress"][()]
    np.testing.assert_array_equal(samples, -stress[:, 1, 1])
    assert info.particle_mean == pytest.approx(samples.mean(), rel=1e-14)
    # the same from the Run object
    again, info2 = particle_stress_samples(smoke, target)
    np.testing.assert_array_equal(again, samples)
    assert info2 == info
    # both normalisations of the pdf integrate to one
    for norm in ("particle_mean", "wall"):
        c, d = stress_pdf([samples], norm, wall_stresses=[info.wall_stress], bins=8)
        assert (d * (c[1] - c[0])).sum() == pytest.approx(1.0, rel=1e-12)
    top = float(s["phi"].max())
    with pytest.raises(ConfigError, match="phi_target.*covers"):
        particle_stress_samples(smoke, top + 0.02)
    assert particle_stress_samples(smoke, top + 0.02, tolerance=0.03)[1].phi == top
    with pytest.raises(ConfigError, match="run_or_dir"):
        particle_stress_samples(smoke.path / "nowhere", target)


def test_cv_series_matches_samples(smoke: grancd.Run) -> None:
    c = cv_series(smoke)
    s = smoke.series
    assert set(c) >= {"phi", "cv_paper", "cv_std"}
    assert np.all(c["mean"] > 0) and 0 < c["phi"].size <= len(smoke)
    rows = np.searchsorted(s["output"], c["output"])
    np.testing.assert_array_equal(c["phi"], s["phi"][rows])
    np.testing.assert_allclose(c["cv_paper"], c["cv_std"] ** 2, rtol=1e-12)
    samples, info = particle_stress_samples(smoke, 0.78)
    j = int(np.flatnonzero(c["output"] == info.output)[0])
    assert (c["cv_paper"][j], c["cv_std"][j]) == pytest.approx(cv(samples), rel=1e-12)


def test_z_excess_of_a_run(smoke: grancd.Run) -> None:
    s = smoke.series
    out = z_excess(smoke)
    e_star = smoke.config.material().E_star
    jp = jamming_point(s["strain"], s["phi"], s["sigma_yy_top"] / e_star, 1e-5)  # mobile wall
    assert jp is not None and out["phi_j"] == jp.phi
    both = np.minimum(s["sigma_yy_top"], s["sigma_yy_bottom"]) / e_star
    jp_min = jamming_point(s["strain"], s["phi"], both, 1e-5)
    assert jp_min is not None and z_excess(smoke, wall="min")["phi_j"] == jp_min.phi
    assert out["phi_minus_phi_j"].shape == (len(smoke),)
    assert out["z_at_jamming"] == s["z"][jp.index]
    np.testing.assert_array_equal(out["z_no_rattlers"], s["z_no_rattlers"])
    assert z_excess(smoke, threshold=3e-5)["phi_j"] >= out["phi_j"]


def test_non_affine_readers(smoke: grancd.Run) -> None:
    s = smoke.series
    na = non_affine_series(smoke)
    np.testing.assert_array_equal(na["output"], s["output"][1:])
    np.testing.assert_array_equal(na["phi"], s["phi"][1:])
    np.testing.assert_allclose(na["u_na"], s["non_affine"][1:], rtol=1e-15)
    assert np.all(na["u_na"] > 0)
    positions, values, phi = non_affine_map(smoke, MAP_PHI)
    first = int(np.flatnonzero(s["phi"] >= MAP_PHI)[0])  # the first output at or beyond
    assert phi == s["phi"][first] and s["phi"][first - 1] < MAP_PHI
    assert positions.shape == (values.size, 2) and values.size > smoke.config.packing.n
    assert values.mean() == pytest.approx(s["non_affine"][first], rel=1e-12)
    assert non_affine_map(smoke, phi + 0.004)[2] == phi  # nearest stored map within tolerance
    with pytest.raises(ConfigError, match="phi.*no non-affine map"):
        non_affine_map(smoke, 0.95)


def test_digest_answers_as_results_h5_does(smoke: grancd.Run, tmp_path) -> None:
    # a copy of the run without results.h5: the readers fall back to nothing but the digest
    # the run wrote when it finished, and give the same numbers
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in ("series.csv", "config.toml", "status.json", *digest.FILES):
        shutil.copy2(smoke.path / name, bare / name)
    for reader in (cv_series, non_affine_series):
        full, small = reader(smoke), reader(bare)
        assert set(full) == set(small)
        for key in full:
            np.testing.assert_array_equal(small[key], full[key], err_msg=key)
    phis = smoke.series["phi"]
    grid = [k / 100 for k in range(int(np.ceil(phis.min() * 100)), int(phis.max() * 100) + 1)]
    assert len(grid) >= 2
    for target in grid:
        full_s, full_info = particle_stress_samples(smoke, target, tolerance=0.01)
        small_s, small_info = particle_stress_samples(bare, target, tolerance=0.01)
        np.testing.assert_array_equal(small_s, full_s)
        assert small_info == full_info
    with pytest.raises(ConfigError, match="phi_target.*0.01 k only"):
        particle_stress_samples(bare, grid[0] + 0.005, tolerance=0.01)
    from_digest, from_h5 = non_affine_map(bare, MAP_PHI), non_affine_map(smoke, MAP_PHI)
    for got, want in zip(from_digest, from_h5, strict=True):
        np.testing.assert_array_equal(got, want)
    (bare / digest.OBSERVABLES).unlink()  # neither results.h5 nor a whole digest
    with pytest.raises(ConfigError, match="no results.h5"):
        cv_series(bare)


def test_range_quantile_against_closed_form_and_sampling() -> None:
    # two normals: the range is √2 |N(0, 1)|, whose 95 % quantile is √2 · 1.95996
    assert grancd.analysis.range_quantile(2) == pytest.approx(np.sqrt(2) * 1.959964, rel=1e-6)
    # three and four: against a seeded sample of 400 000 ranges (quantile s.e. ≈ 0.004)
    rng = np.random.default_rng(7)
    for groups in (3, 4):
        x = rng.standard_normal((400_000, groups))
        sampled = np.quantile(x.max(axis=1) - x.min(axis=1), 0.95)
        assert grancd.analysis.range_quantile(groups) == pytest.approx(sampled, abs=0.015)
    assert grancd.analysis.null_factor("difference") == pytest.approx(1.959964, rel=1e-6)
    assert grancd.analysis.null_factor("one_sided") == pytest.approx(1.644854, rel=1e-6)
    with pytest.raises(grancd.ConfigError, match="`kind`: 'two'"):
        grancd.analysis.null_factor("two")


def test_quasi_static_counts_only_the_outputs_from_phi_on() -> None:
    """Kinetic/elastic energy and wall mismatch from Φ on: earlier outputs, and outputs without
    elastic energy or top-wall stress, are left out; a missing column is a ConfigError."""
    s = {
        "phi": [0.80, 0.85, 0.86, 0.90, 0.95],
        "kinetic_energy": [9.0, 1.0, 0.05, 0.2, 0.3],
        "elastic_energy": [1.0, 0.0, 100.0, 100.0, 200.0],
        "sigma_yy_top": [1.0, 5.0, 10.0, 20.0, 40.0],
        "sigma_yy_bottom": [0.0, 5.0, 10.0, 19.0, 30.0],
    }
    q = analysis.quasi_static(s, 0.85)
    # the output at Φ 0.85 has no elastic energy: three outputs remain
    assert q.outputs == 3
    assert q.kinetic_ratio_median == pytest.approx(1.5e-3, rel=1e-12)
    assert (q.kinetic_ratio_max, q.phi_at_max) == (pytest.approx(2e-3, rel=1e-12), 0.90)
    assert q.share_dynamic == pytest.approx(2 / 3, rel=1e-12)
    assert q.wall_mismatch_median == pytest.approx(0.05, rel=1e-12)
    assert q.wall_mismatch_max == pytest.approx(0.25, rel=1e-12)
    assert analysis.quasi_static(s, 0.96) is None
    with pytest.raises(ConfigError, match="kinetic_energy"):
        analysis.quasi_static({k: v for k, v in s.items() if k != "kinetic_energy"}, 0.85)
