"""Analyses of a compaction's series (ALGORITHMS.md §7): the jamming point and its sensitivity
to the stress threshold."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .errors import ConfigError, check_range


@dataclass(frozen=True)
class JammingPoint:
    """ε_J, Φ_J and the output index at which ⟨σ_yy⟩/E* rises above the threshold for good."""

    index: int
    strain: float
    phi: float
    threshold: float


def jamming_point(
    strain: ArrayLike, phi: ArrayLike, stress_over_e_star: ArrayLike, threshold: float = 1e-5
) -> JammingPoint | None:
    """The first output after which ``stress_over_e_star`` stays above ``threshold`` for every
    later output (a transient impact that relaxes does not count); ``None`` if the series never
    jams."""
    threshold = check_range("analysis.jamming_threshold", threshold, low=0.0)
    eps = np.asarray(strain, dtype=float)
    ph = np.asarray(phi, dtype=float)
    s = np.asarray(stress_over_e_star, dtype=float)
    if not (eps.shape == ph.shape == s.shape) or eps.ndim != 1:
        raise ConfigError(
            f"invalid value for `series`: arrays of shapes {eps.shape}, {ph.shape}, {s.shape} "
            "(allowed: three 1D arrays of the same length)"
        )
    below = np.flatnonzero(~(s > threshold))
    start = 0 if below.size == 0 else int(below[-1]) + 1
    if start >= len(s):
        return None
    return JammingPoint(start, float(eps[start]), float(ph[start]), threshold)


def jamming_sensitivity(
    strain: ArrayLike,
    phi: ArrayLike,
    stress_over_e_star: ArrayLike,
    thresholds: tuple[float, ...] = (3e-6, 1e-5, 3e-5),
) -> dict[float, JammingPoint | None]:
    """:func:`jamming_point` for each threshold (ALGORITHMS.md §7.8)."""
    return {t: jamming_point(strain, phi, stress_over_e_star, t) for t in thresholds}
