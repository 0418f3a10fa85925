"""Synthetic families with known answers for the claim verdicts (tests of analysis and of the
reproduce report).

A stress family: log10 y = L·Φ + a_s + e_gs + Δ_g − 8 with Φ = 0.8 + c_g·ε, for groups g (ν) and
seeds s. a_s is the packing's share (common to every ν of a seed), e_gs the run's own scatter,
Δ_g a ν effect and c_g how much Φ one unit of strain buys (compressible particles: less). Against
Φ the groups differ by e and Δ only; against ε they also differ by L·(c_g − c_h)·ε.
"""

from __future__ import annotations

import itertools

import numpy as np

#: e_gs (3 groups × 3 seeds): group means −0.003, −0.004, 0.011/3; no two relabellings within
#: seeds spread alike (the closest differ by 0.001), so interpolation cannot swap their order.
RUN_SCATTER = np.array([[0.0, -0.02, 0.011], [0.01, 0.0, -0.022], [-0.021, 0.012, 0.02]])
PACKING = (0.0, 0.05, -0.05)
GAIN = (0.6, 0.8, 1.0)
NU = (0.05, 0.34, 0.495)


def stress_family(
    effect=(0.0, 0.0, 0.0),
    packing=PACKING,
    gain=GAIN,
    scatter=RUN_SCATTER,
    slope: float = 10.0,
    n_seeds: int = 3,
    n_groups: int = 3,
    n_points: int = 401,
):
    """(against Φ, against ε): ν → seed → (x, y), seeds 1…n_seeds."""
    eps = np.linspace(0.0, 0.2, n_points)
    by_phi: dict = {}
    by_eps: dict = {}
    for g in range(n_groups):
        nu = NU[g]
        by_phi[nu], by_eps[nu] = {}, {}
        for s in range(n_seeds):
            phi = 0.8 + gain[g] * eps
            y = 10 ** (slope * phi + packing[s] + scatter[g][s] + effect[g] - 8)
            by_phi[nu][s + 1] = (phi, y)
            by_eps[nu][s + 1] = (eps, y)
    return by_phi, by_eps


def offsets(effect=(0.0, 0.0, 0.0), packing=PACKING, scatter=RUN_SCATTER) -> np.ndarray:
    """The (groups, seeds) offsets of log10 y in :func:`stress_family`."""
    return np.asarray(packing)[None, :] + np.asarray(scatter) + np.asarray(effect)[:, None]


def expected_spread(off: np.ndarray) -> float:
    """Range over groups of the seed-averaged offsets: the spread against Φ."""
    means = off.mean(axis=1)
    return float(means.max() - means.min())


def expected_seed_sd(off: np.ndarray) -> float:
    """Pooled within-group standard deviation of the offsets over seeds."""
    r = off - off.mean(axis=1, keepdims=True)
    return float(np.sqrt((r**2).sum() / (off.shape[0] * (off.shape[1] - 1))))


def expected_shuffle_p(off: np.ndarray) -> float:
    """Fraction of the relabellings within seeds 2… (seed 1 fixed) whose spread is at least
    the true one; the offsets alone decide it, the L·Φ term being common to every group."""
    n_groups, n_seeds = off.shape
    actual = expected_spread(off)
    spreads = []
    for perms in itertools.product(itertools.permutations(range(n_groups)), repeat=n_seeds - 1):
        shuffled = off.copy()
        for s, perm in enumerate(perms, start=1):
            shuffled[:, s] = off[list(perm), s]
        spreads.append(expected_spread(shuffled))
    return float(np.mean(np.array(spreads) >= actual - 1e-12))


def eps_j_family(shift=(0.0, 0.0, 0.0), noise=None, friction_shift: float = -0.02):
    """(ε_J at one μ_f, ε_J at another μ_f): ν → seed → ε_J. Packings scatter ε_J by about
    0.01; ``shift`` is a ν effect, ``noise`` the (ν, seed) scatter of one run."""
    base = {1: 0.050, 2: 0.062, 3: 0.041}
    noise = np.zeros((3, 3)) if noise is None else np.asarray(noise)
    values = {
        nu: {s: base[s] + shift[g] + noise[g][i] for i, s in enumerate(base)}
        for g, nu in enumerate(NU)
    }
    control = {nu: {s: v + friction_shift for s, v in fam.items()} for nu, fam in values.items()}
    return values, control


def u_na(spikes, height: float = 1.0, n: int = 200) -> np.ndarray:
    """A non-affine series: a bounded wiggle (|·| ≤ 0.051 = 0.95 robust σ, never an event)
    plus spikes of ``height`` at ``spikes`` (1.0 ≈ 19 robust σ, 0.3 ≈ 5.6)."""
    u = 1.0 + 0.05 * np.sin(1.7 * np.arange(n))
    u[list(spikes)] += height
    return u
