//! Compressible neo-Hookean law in plane strain (docs/method.md#material-law,
//! docs/method.md#reference-setup).
//!
//! Ψ(F) = μ/2 (I1 − 3) − μ ln J + λ/2 (ln J)², with I1 = tr(FᵀF) + 1 because F33 = 1, and the 3D
//! Lamé constants μ = E/(2(1+ν)), λ = Eν/((1+ν)(1−2ν)). The paper prints μ/(1−2ν) as the
//! coefficient of (ln J)²; only ν/(1−2ν) (i.e. λ/2μ) reduces to Hooke's law, so that is used.
//!
//! All functions take the in-plane 2×2 block F2 of the deformation gradient.

use crate::error::{GrancdError, Result};
use nalgebra::{Matrix2, Matrix4};

/// Plane-strain compressible neo-Hookean material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeoHookean {
    youngs_modulus: f64,
    poisson_ratio: f64,
    mu: f64,
    lambda: f64,
}

/// Cauchy stress: the in-plane block and the out-of-plane component σ33.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CauchyStress {
    pub in_plane: Matrix2<f64>,
    pub zz: f64,
}

/// J = det F2, rejecting J ≤ 0 (or non-finite) before any logarithm is taken.
pub fn jacobian(f: &Matrix2<f64>) -> Result<f64> {
    let j = f.determinant();
    if j > 0.0 && j.is_finite() {
        Ok(j)
    } else {
        Err(GrancdError::ElementInverted {
            step: None,
            particle: None,
            element: None,
            jacobian: j,
        })
    }
}

/// Inverse of an invertible 2×2 matrix with known determinant.
fn inverse_2x2(f: &Matrix2<f64>, j: f64) -> Matrix2<f64> {
    Matrix2::new(f[(1, 1)], -f[(0, 1)], -f[(1, 0)], f[(0, 0)]) / j
}

/// Row-major flat index of (i, J) in the ordering (11, 12, 21, 22) used for tangents.
#[inline]
pub fn voigt_index(i: usize, big_j: usize) -> usize {
    2 * i + big_j
}

impl NeoHookean {
    /// A material from Young's modulus `E > 0` and Poisson's ratio `-1 < nu < 0.5`.
    pub fn new(youngs_modulus: f64, poisson_ratio: f64) -> Result<Self> {
        if !(youngs_modulus.is_finite() && youngs_modulus > 0.0) {
            return Err(GrancdError::invalid_parameter(
                "E",
                youngs_modulus,
                "0 < E < inf (Pa)",
            ));
        }
        if !(poisson_ratio.is_finite() && poisson_ratio > -1.0 && poisson_ratio < 0.5) {
            return Err(GrancdError::invalid_parameter(
                "nu",
                poisson_ratio,
                "-1 < nu < 0.5",
            ));
        }
        let mu = youngs_modulus / (2.0 * (1.0 + poisson_ratio));
        let lambda =
            youngs_modulus * poisson_ratio / ((1.0 + poisson_ratio) * (1.0 - 2.0 * poisson_ratio));
        Ok(NeoHookean {
            youngs_modulus,
            poisson_ratio,
            mu,
            lambda,
        })
    }

    pub fn youngs_modulus(&self) -> f64 {
        self.youngs_modulus
    }
    pub fn poisson_ratio(&self) -> f64 {
        self.poisson_ratio
    }
    /// Shear modulus μ = E / (2(1 + ν)).
    pub fn shear_modulus(&self) -> f64 {
        self.mu
    }
    /// First Lamé constant λ = Eν / ((1 + ν)(1 − 2ν)).
    pub fn lame_lambda(&self) -> f64 {
        self.lambda
    }
    /// Plane-strain modulus E* = E / (1 − ν²), the paper's normaliser of stresses.
    pub fn plane_strain_modulus(&self) -> f64 {
        self.youngs_modulus / (1.0 - self.poisson_ratio * self.poisson_ratio)
    }

    /// Strain energy density Ψ (J/m³ of reference volume).
    pub fn energy(&self, f: &Matrix2<f64>) -> Result<f64> {
        let j = jacobian(f)?;
        let ln_j = j.ln();
        let i1 = f.norm_squared() + 1.0;
        Ok(0.5 * self.mu * (i1 - 3.0) - self.mu * ln_j + 0.5 * self.lambda * ln_j * ln_j)
    }

    /// First Piola–Kirchhoff stress P = μ F + (λ ln J − μ) F⁻ᵀ (in-plane block).
    #[inline]
    pub fn piola(&self, f: &Matrix2<f64>) -> Result<Matrix2<f64>> {
        let j = jacobian(f)?;
        let f_inv_t = inverse_2x2(f, j).transpose();
        Ok(f * self.mu + f_inv_t * (self.lambda * j.ln() - self.mu))
    }

    /// First Piola–Kirchhoff stress and its consistent tangent A = ∂P/∂F, stored as a 4×4
    /// matrix over the ordering (11, 12, 21, 22): `A[(voigt(i,J), voigt(k,L))] = A_iJkL`.
    #[inline]
    pub fn piola_and_tangent(&self, f: &Matrix2<f64>) -> Result<(Matrix2<f64>, Matrix4<f64>)> {
        let j = jacobian(f)?;
        let ln_j = j.ln();
        let f_inv = inverse_2x2(f, j);
        let p = f * self.mu + f_inv.transpose() * (self.lambda * ln_j - self.mu);
        let c = self.mu - self.lambda * ln_j;
        let mut a = Matrix4::zeros();
        for i in 0..2 {
            for big_j in 0..2 {
                for k in 0..2 {
                    for l in 0..2 {
                        let delta = if i == k && big_j == l { self.mu } else { 0.0 };
                        a[(voigt_index(i, big_j), voigt_index(k, l))] = delta
                            + self.lambda * f_inv[(big_j, i)] * f_inv[(l, k)]
                            + c * f_inv[(l, i)] * f_inv[(big_j, k)];
                    }
                }
            }
        }
        Ok((p, a))
    }

    /// Consistent tangent A = ∂P/∂F (see [`NeoHookean::piola_and_tangent`]).
    pub fn tangent(&self, f: &Matrix2<f64>) -> Result<Matrix4<f64>> {
        Ok(self.piola_and_tangent(f)?.1)
    }

    /// Cauchy stress σ = (μ/J)(b − I) + (λ ln J / J) I and σ33 = λ ln J / J.
    pub fn cauchy(&self, f: &Matrix2<f64>) -> Result<CauchyStress> {
        let j = jacobian(f)?;
        let ln_j = j.ln();
        let b = f * f.transpose();
        let in_plane = (b - Matrix2::identity()) * (self.mu / j)
            + Matrix2::identity() * (self.lambda * ln_j / j);
        Ok(CauchyStress {
            in_plane,
            zz: self.lambda * ln_j / j,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mat034() -> NeoHookean {
        NeoHookean::new(0.45e6, 0.34).unwrap()
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
    }

    fn arbitrary_f(seed: u64) -> Matrix2<f64> {
        // deterministic, well inside J > 0
        let s = seed as f64;
        Matrix2::new(
            1.0 + 0.2 * (1.3 * s).sin(),
            0.15 * (2.1 * s).cos(),
            -0.1 * (0.7 * s).sin(),
            0.9 + 0.15 * (1.7 * s).cos(),
        )
    }

    /// Reference values of docs/verification.md#material-law (given there to 8 significant digits,
    /// so the comparison is at 2e-8: it checks the closed form, not round-off).
    #[test]
    fn reference_values_stretch() {
        let m = mat034();
        let f = Matrix2::new(1.1, 0.0, 0.0, 0.95);
        let p = m.piola(&f).unwrap();
        assert!(rel(p[(0, 0)], 46333.496) < 2e-8, "{}", p[(0, 0)]);
        assert!(rel(p[(1, 1)], -700.649) < 2e-6, "{}", p[(1, 1)]);
        assert_eq!(p[(0, 1)], 0.0);
        let s = m.cauchy(&f).unwrap();
        assert!(rel(s.in_plane[(0, 0)], 48772.101) < 2e-8);
        assert!(rel(s.in_plane[(1, 1)], -636.954) < 2e-6);
        assert!(rel(s.zz, 15029.332) < 2e-8);
        assert!(rel(m.energy(&f).unwrap(), 2399.725) < 2e-7);
    }

    #[test]
    fn reference_values_simple_shear() {
        let m = mat034();
        let f = Matrix2::new(1.0, 0.2, 0.0, 1.0);
        let mu = m.shear_modulus();
        let s = m.cauchy(&f).unwrap();
        assert!(rel(s.in_plane[(0, 1)], mu * 0.2) < 1e-12);
        assert!(rel(s.in_plane[(0, 0)], mu * 0.04) < 1e-12);
        assert!(s.in_plane[(1, 1)].abs() < 1e-10 * mu);
        assert!(rel(mu * 0.2, 33582.090) < 2e-8);
        let p = m.piola(&f).unwrap();
        assert!(p[(0, 0)].abs() < 1e-10 * mu);
        assert!(rel(p[(0, 1)], 33582.090) < 2e-8);
        assert!(rel(p[(1, 0)], 33582.090) < 2e-8);
    }

    #[test]
    fn piola_is_derivative_of_energy() {
        let m = mat034();
        let eps = 1e-6;
        for seed in 0..20 {
            let f = arbitrary_f(seed);
            let p = m.piola(&f).unwrap();
            for i in 0..2 {
                for j in 0..2 {
                    let mut fp = f;
                    let mut fm = f;
                    fp[(i, j)] += eps;
                    fm[(i, j)] -= eps;
                    let fd = (m.energy(&fp).unwrap() - m.energy(&fm).unwrap()) / (2.0 * eps);
                    let err = (fd - p[(i, j)]).abs() / p.norm();
                    assert!(err < 1e-7, "seed {seed} ({i},{j}): {err}");
                }
            }
        }
    }

    #[test]
    fn tangent_is_derivative_of_piola() {
        for nu in [0.05, 0.34, 0.495] {
            let m = NeoHookean::new(0.45e6, nu).unwrap();
            let eps = 1e-6;
            for seed in 0..20 {
                let f = arbitrary_f(seed);
                let a = m.tangent(&f).unwrap();
                // major symmetry
                assert!((a - a.transpose()).norm() < 1e-12 * a.norm());
                for k in 0..2 {
                    for l in 0..2 {
                        let mut fp = f;
                        let mut fm = f;
                        fp[(k, l)] += eps;
                        fm[(k, l)] -= eps;
                        let dp = (m.piola(&fp).unwrap() - m.piola(&fm).unwrap()) / (2.0 * eps);
                        for i in 0..2 {
                            for j in 0..2 {
                                let err = (dp[(i, j)] - a[(voigt_index(i, j), voigt_index(k, l))])
                                    .abs()
                                    / a.norm();
                                assert!(err < 1e-7, "nu {nu} seed {seed}: {err}");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn objectivity() {
        let m = mat034();
        for seed in 0..10 {
            let f = arbitrary_f(seed);
            let angle = 0.3 + 0.7 * seed as f64;
            let q = nalgebra::Rotation2::new(angle).into_inner();
            let qf = q * f;
            assert!(rel(m.energy(&qf).unwrap(), m.energy(&f).unwrap()) < 1e-12);
            let diff = m.piola(&qf).unwrap() - q * m.piola(&f).unwrap();
            assert!(diff.norm() < 1e-10 * m.piola(&f).unwrap().norm());
            // σ(QF) = Q σ(F) Qᵀ
            let s1 = m.cauchy(&qf).unwrap().in_plane;
            let s2 = q * m.cauchy(&f).unwrap().in_plane * q.transpose();
            assert!((s1 - s2).norm() < 1e-10 * s2.norm());
        }
    }

    /// For F = I + δH, P → 2με + λ tr(ε) I (Hooke's law with E and ν).
    #[test]
    fn small_strain_limit_is_hooke() {
        for nu in [0.05, 0.34, 0.495] {
            let m = NeoHookean::new(0.45e6, nu).unwrap();
            let (mu, la) = (m.shear_modulus(), m.lame_lambda());
            let delta = 1e-7;
            let h = Matrix2::new(0.3, -0.8, 0.5, -0.2);
            let f = Matrix2::identity() + h * delta;
            let eps = (h + h.transpose()) * (0.5 * delta);
            let hooke = eps * (2.0 * mu) + Matrix2::identity() * (la * eps.trace());
            let p = m.piola(&f).unwrap();
            let err = (p - hooke).norm() / hooke.norm();
            assert!(err < 1e-6, "nu {nu}: {err}");
        }
    }

    /// Uniaxial in-plane stress with the other in-plane side free (σ22 = 0), small strain:
    /// σ11/ε11 = E/(1−ν²) and −ε22/ε11 = ν/(1−ν).
    #[test]
    fn plane_strain_uniaxial_modulus() {
        for nu in [0.05, 0.34, 0.495] {
            let m = NeoHookean::new(0.45e6, nu).unwrap();
            let e11 = 1e-6;
            // find e22 with σ22 = 0 by Newton on the scalar equation
            let mut e22 = 0.0;
            for _ in 0..20 {
                let f = |e22: f64| {
                    m.cauchy(&Matrix2::new(1.0 + e11, 0.0, 0.0, 1.0 + e22))
                        .unwrap()
                        .in_plane[(1, 1)]
                };
                let d = (f(e22 + 1e-9) - f(e22 - 1e-9)) / 2e-9;
                e22 -= f(e22) / d;
            }
            let s11 = m
                .cauchy(&Matrix2::new(1.0 + e11, 0.0, 0.0, 1.0 + e22))
                .unwrap()
                .in_plane[(0, 0)];
            assert!(rel(s11 / e11, m.plane_strain_modulus()) < 1e-5, "nu {nu}");
            assert!(rel(-e22 / e11, nu / (1.0 - nu)) < 1e-5, "nu {nu}");
        }
    }

    #[test]
    fn inverted_and_invalid_input_are_errors() {
        let m = mat034();
        let f = Matrix2::new(1.0, 0.0, 0.0, -0.1);
        assert!(matches!(
            m.energy(&f),
            Err(GrancdError::ElementInverted { .. })
        ));
        assert!(m.piola(&Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)).is_err());
        assert!(m.cauchy(&Matrix2::zeros()).is_err());
        for (e, nu) in [
            (0.0, 0.3),
            (-1.0, 0.3),
            (f64::NAN, 0.3),
            (1e6, 0.5),
            (1e6, -1.0),
            (1e6, f64::INFINITY),
        ] {
            let err = NeoHookean::new(e, nu).unwrap_err();
            assert!(err.is_input_error());
        }
        let msg = NeoHookean::new(1e6, 0.5).unwrap_err().to_string();
        assert_eq!(msg, "invalid value for `nu`: 0.5 (allowed: -1 < nu < 0.5)");
    }
}
