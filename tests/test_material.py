"""The neo-Hookean law through the Python façade: reference values
(docs/verification.md#material-law), vectorisation, moduli, consistency of the native tangent,
and input errors. The small-strain limit (Hooke) is tested in the core,
`material.rs::small_strain_limit_is_hooke`."""

from __future__ import annotations

import numpy as np
import pytest

import grancd
from grancd import ConfigError, NeoHookean

E = 0.45e6


def closed_form_cauchy(mat: NeoHookean, F: np.ndarray) -> np.ndarray:
    """σ = μ/J (b − I) + λ ln J / J · I, written out independently of the Rust code."""
    J = np.linalg.det(F)
    b = F @ np.swapaxes(F, -1, -2)
    eye = np.broadcast_to(np.eye(2), F.shape)
    return (mat.mu / J)[..., None, None] * (b - eye) + (mat.lam * np.log(J) / J)[
        ..., None, None
    ] * eye


def test_reference_values_stretch() -> None:
    mat = NeoHookean(E=E, nu=0.34)
    F = np.diag([1.1, 0.95])
    P = mat.piola(F)
    s, szz = mat.cauchy(F, with_zz=True)
    # the reference values are given to 8 significant digits
    np.testing.assert_allclose(np.diag(P), [46333.496, -700.649], rtol=2e-8, atol=1e-3)
    np.testing.assert_allclose(np.diag(s), [48772.101, -636.954], rtol=2e-8, atol=1e-3)
    assert szz == pytest.approx(15029.332, rel=2e-8)
    assert mat.energy(F) == pytest.approx(2399.725, rel=2e-7)


def test_simple_shear_matches_closed_form() -> None:
    mat = NeoHookean(E=E, nu=0.34)
    gamma = 0.2
    s = mat.cauchy(np.array([[1.0, gamma], [0.0, 1.0]]))
    assert s[0, 1] == pytest.approx(mat.mu * gamma, rel=1e-12)
    assert s[0, 0] == pytest.approx(mat.mu * gamma**2, rel=1e-12)
    assert abs(s[1, 1]) < 1e-10 * mat.mu


@pytest.mark.parametrize("nu", [0.05, 0.34, 0.495])
def test_vectorised_over_leading_axes(nu: float) -> None:
    mat = NeoHookean(E=E, nu=nu)
    rng = np.random.default_rng(3)
    F = np.eye(2) + 0.15 * rng.standard_normal((4, 5, 2, 2))
    s = mat.cauchy(F)
    assert s.shape == (4, 5, 2, 2)
    np.testing.assert_allclose(s, closed_form_cauchy(mat, F), rtol=1e-10, atol=1e-9 * E)
    assert mat.energy(F).shape == (4, 5)
    assert mat.piola(F).shape == (4, 5, 2, 2)
    assert mat.tangent(F).shape == (4, 5, 4, 4)
    # σ = P Fᵀ / J
    P = mat.piola(F)
    J = np.linalg.det(F)
    np.testing.assert_allclose(
        P @ np.swapaxes(F, -1, -2) / J[..., None, None], s, rtol=1e-10, atol=1e-9 * E
    )


def test_tangent_is_derivative_of_piola() -> None:
    mat = NeoHookean(E=E, nu=0.495)
    F = np.array([[1.05, 0.1], [-0.07, 0.9]])
    A = mat.tangent(F)
    h = 1e-6
    for k in range(2):
        for L in range(2):
            dF = np.zeros((2, 2))
            dF[k, L] = h
            dP = (mat.piola(F + dF) - mat.piola(F - dF)) / (2 * h)
            np.testing.assert_allclose(
                dP.ravel(), A[:, 2 * k + L], rtol=0, atol=1e-7 * np.abs(A).max()
            )


@pytest.mark.parametrize("nu", [0.05, 0.34, 0.495])
def test_moduli(nu: float) -> None:
    mat = NeoHookean(E=E, nu=nu)
    assert mat.mu == pytest.approx(E / (2 * (1 + nu)), rel=1e-15)
    assert mat.lam == pytest.approx(E * nu / ((1 + nu) * (1 - 2 * nu)), rel=1e-14)
    assert mat.E_star == pytest.approx(E / (1 - nu**2), rel=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "name", "value"),
    [
        ({"E": 0.0, "nu": 0.3}, "E", "0.0"),
        ({"E": -1.0, "nu": 0.3}, "E", "-1.0"),
        ({"E": float("nan"), "nu": 0.3}, "E", "nan"),
        ({"E": 1e6, "nu": 0.5}, "nu", "0.5"),
        ({"E": 1e6, "nu": -1.0}, "nu", "-1.0"),
        ({"E": 1e6, "nu": 0.7}, "nu", "0.7"),
    ],
)
def test_bad_parameters_are_named(kwargs: dict, name: str, value: str) -> None:
    with pytest.raises(ConfigError) as err:
        NeoHookean(**kwargs)
    msg = str(err.value)
    assert f"`{name}`" in msg and value in msg and "allowed" in msg


def test_native_layer_validates_too() -> None:
    with pytest.raises(ConfigError, match=r"`nu`: 0.5 \(allowed: -1 < nu < 0.5\)"):
        grancd._core.NeoHookean(1e6, 0.5)


@pytest.mark.parametrize(
    ("F", "fragment"),
    [
        (np.array([[np.nan, 0.0], [0.0, 1.0]]), "non-finite"),
        (np.array([[1.0, 0.0], [0.0, -0.5]]), "J = det F = -5.000000e-1"),
        (np.zeros((3, 3)), "shape (..., 2, 2)"),
    ],
)
def test_bad_gradients(F: np.ndarray, fragment: str) -> None:
    mat = NeoHookean(E=E, nu=0.3)
    with pytest.raises(ConfigError) as err:
        mat.cauchy(F)
    assert fragment in str(err.value)


def test_errors_are_grancd_errors() -> None:
    assert issubclass(ConfigError, grancd.GrancdError)
    assert issubclass(ConfigError, ValueError)
    assert issubclass(grancd.SolverError, grancd.GrancdError)
