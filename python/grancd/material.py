"""The plane-strain compressible neo-Hookean material, evaluated in Rust.

Ψ(F) = μ/2 (I1 − 3) − μ ln J + λ/2 (ln J)², I1 = tr(FᵀF) + 1 (F33 = 1), with the 3D Lamé
constants of (E, ν). The paper prints μ/(1−2ν) as the coefficient of (ln J)²; grancd uses
ν/(1−2ν) (= λ/2μ), the only form that reduces to Hooke's law (docs/method.md#reference-setup).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from .errors import ConfigError, check_range


def _as_gradients(F: ArrayLike) -> tuple[NDArray[np.float64], tuple[int, ...]]:
    arr = np.asarray(F, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-2:] != (2, 2):
        raise ConfigError(
            f"invalid value for `F`: array of shape {arr.shape} (allowed: shape (..., 2, 2))"
        )
    lead = arr.shape[:-2]
    return np.ascontiguousarray(arr.reshape(-1, 2, 2)), lead


class NeoHookean:
    """Plane-strain neo-Hookean material with Young's modulus ``E`` (Pa) and Poisson's ratio
    ``nu`` (−1 < ν < 0.5).

    Every method takes deformation gradients of shape ``(..., 2, 2)`` (the in-plane block) and is
    vectorised over the leading axes.

    >>> import numpy as np, grancd
    >>> mat = grancd.NeoHookean(E=0.45e6, nu=0.34)
    >>> round(float(mat.cauchy(np.diag([1.1, 0.95]))[0, 0]), 3)
    48772.101
    """

    def __init__(self, E: float, nu: float) -> None:
        E = check_range("E", E, low=0.0)
        nu = check_range("nu", nu, low=-1.0, high=0.5)
        self._native = _core.NeoHookean(E, nu)

    @property
    def E(self) -> float:
        return float(self._native.E)

    @property
    def nu(self) -> float:
        return float(self._native.nu)

    @property
    def mu(self) -> float:
        """Shear modulus μ = E / (2(1 + ν))."""
        return float(self._native.mu)

    @property
    def lam(self) -> float:
        """First Lamé constant λ = Eν / ((1 + ν)(1 − 2ν))."""
        return float(self._native.lam)

    @property
    def E_star(self) -> float:
        """Plane-strain modulus E* = E / (1 − ν²), the paper's stress normaliser."""
        return float(self._native.e_star)

    def energy(self, F: ArrayLike) -> NDArray[np.float64]:
        """Strain energy density Ψ (J/m³), shape ``(...)``."""
        f, lead = _as_gradients(F)
        return self._native.energy(f).reshape(lead)

    def piola(self, F: ArrayLike) -> NDArray[np.float64]:
        """First Piola–Kirchhoff stress P (Pa), shape ``(..., 2, 2)``."""
        f, lead = _as_gradients(F)
        return self._native.piola(f).reshape(lead + (2, 2))

    def tangent(self, F: ArrayLike) -> NDArray[np.float64]:
        """Consistent tangent ∂P/∂F as ``(..., 4, 4)`` over the ordering (11, 12, 21, 22)."""
        f, lead = _as_gradients(F)
        return self._native.tangent(f).reshape(lead + (4, 4))

    def cauchy(self, F: ArrayLike, *, with_zz: bool = False):
        """In-plane Cauchy stress σ (Pa), shape ``(..., 2, 2)``; with ``with_zz=True`` also the
        out-of-plane component σ33, shape ``(...)``."""
        f, lead = _as_gradients(F)
        s, zz = self._native.cauchy(f)
        s = s.reshape(lead + (2, 2))
        return (s, zz.reshape(lead)) if with_zz else s

    def __repr__(self) -> str:
        return f"NeoHookean(E={self.E:g}, nu={self.nu:g})"
