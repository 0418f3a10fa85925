"""Analyses on synthetic series with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from grancd.analysis import jamming_point, jamming_sensitivity
from grancd.errors import ConfigError


def synthetic(eps_j: float = 0.05):
    eps = np.linspace(0, 0.2, 201)
    phi = 0.8 * np.exp(eps)
    stress = 1e-3 * np.clip(eps - eps_j, 0.0, None) ** 1.5 / 0.15**1.5
    return eps, phi, stress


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
