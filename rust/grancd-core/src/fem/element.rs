//! Linear triangle (T3) kernels, total Lagrangian, per unit thickness (docs/method.md#elements),
//! and the pointwise law of the averaged-nodal-J element.
//!
//! Local DOF order of an element is node-major: `(x_1, y_1, x_2, y_2, x_3, y_3)`, i.e. local DOF
//! `2a + i` is component `i` of local node `a`. Tangents of the material are 4×4 over the
//! ordering (11, 12, 21, 22) of [`crate::material::voigt_index`].
//!
//! F is constant in a T3, so one-point integration is exact: every kernel is "reference area
//! times a pointwise quantity".

use crate::error::{GrancdError, Result};
use crate::material::NeoHookean;
use nalgebra::{Matrix2, Matrix3, Matrix4, SMatrix, Vector4};

/// 6×6 element matrix over the local DOF order.
pub type Matrix6 = SMatrix<f64, 6, 6>;

/// Reference data of one T3: the constant shape-function gradients `g_a = ∇_X N_a` and the
/// reference area `A0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceTriangle {
    pub grads: [[f64; 2]; 3],
    pub area: f64,
}

/// Shape-function gradients and area of the triangle with reference vertices `x` (counter-
/// clockwise). Errors if the signed area is not positive.
pub fn reference_triangle(x: [[f64; 2]; 3]) -> Result<ReferenceTriangle> {
    let [a, b, c] = x;
    let twice_area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if !(twice_area > 0.0 && twice_area.is_finite()) {
        return Err(GrancdError::InvalidInput(format!(
            "reference triangle {x:?} has non-positive signed area {:.6e}",
            0.5 * twice_area
        )));
    }
    // ∇N_a = (y_b − y_c, x_c − x_b) / (2A) for (a, b, c) a cyclic permutation.
    let g = |p: [f64; 2], q: [f64; 2]| [(p[1] - q[1]) / twice_area, (q[0] - p[0]) / twice_area];
    Ok(ReferenceTriangle {
        grads: [g(b, c), g(c, a), g(a, b)],
        area: 0.5 * twice_area,
    })
}

/// F = Σ_a x_a ⊗ g_a from the current nodal positions of the element.
#[inline]
pub fn deformation_gradient(tri: &ReferenceTriangle, x: &[[f64; 2]; 3]) -> Matrix2<f64> {
    let mut f = Matrix2::zeros();
    for (xa, g) in x.iter().zip(&tri.grads) {
        f[(0, 0)] += xa[0] * g[0];
        f[(0, 1)] += xa[0] * g[1];
        f[(1, 0)] += xa[1] * g[0];
        f[(1, 1)] += xa[1] * g[1];
    }
    f
}

/// Internal nodal forces f_a = A0 P g_a, in local DOF order.
#[inline]
pub fn internal_force(tri: &ReferenceTriangle, piola: &Matrix2<f64>) -> [f64; 6] {
    let mut f = [0.0; 6];
    for a in 0..3 {
        let g = tri.grads[a];
        for i in 0..2 {
            f[2 * a + i] = tri.area * (piola[(i, 0)] * g[0] + piola[(i, 1)] * g[1]);
        }
    }
    f
}

/// Element tangent K_(a i),(b k) = A0 Σ_JL g_a,J A_iJkL g_b,L (material and geometric parts
/// together, because A = ∂P/∂F). Symmetric when `tangent` has major symmetry.
#[inline]
pub fn stiffness(tri: &ReferenceTriangle, tangent: &Matrix4<f64>) -> Matrix6 {
    let mut k = Matrix6::zeros();
    let g = &tri.grads;
    for i in 0..2 {
        for kk in 0..2 {
            // 2×2 block A_i·k· over (J, L).
            let blk = [
                [tangent[(2 * i, 2 * kk)], tangent[(2 * i, 2 * kk + 1)]],
                [
                    tangent[(2 * i + 1, 2 * kk)],
                    tangent[(2 * i + 1, 2 * kk + 1)],
                ],
            ];
            for b in 0..3 {
                let t0 = blk[0][0] * g[b][0] + blk[0][1] * g[b][1];
                let t1 = blk[1][0] * g[b][0] + blk[1][1] * g[b][1];
                for a in 0..3 {
                    k[(2 * a + i, 2 * b + kk)] = tri.area * (g[a][0] * t0 + g[a][1] * t1);
                }
            }
        }
    }
    k
}

/// Strain energy of the element, A0 Ψ(F).
#[inline]
pub fn element_energy(tri: &ReferenceTriangle, energy_density: f64) -> f64 {
    tri.area * energy_density
}

/// Current element area J A0.
#[inline]
pub fn current_area(tri: &ReferenceTriangle, jacobian: f64) -> f64 {
    tri.area * jacobian
}

/// Row-sum lumped mass of one node of the element, ρ A0 / 3 (same for both components).
#[inline]
pub fn lumped_nodal_mass(density: f64, tri: &ReferenceTriangle) -> f64 {
    density * tri.area / 3.0
}

/// Consistent mass per component, (ρ A0 / 12) [[2,1,1],[1,2,1],[1,1,2]]; the full 6×6 matrix is
/// this ⊗ I2 (the x and y components do not couple).
pub fn consistent_mass(density: f64, tri: &ReferenceTriangle) -> Matrix3<f64> {
    let m = density * tri.area / 12.0;
    Matrix3::new(2.0, 1.0, 1.0, 1.0, 2.0, 1.0, 1.0, 1.0, 2.0) * m
}

/// Cofactor matrix C = ∂J/∂F = J F⁻ᵀ of a 2×2 F (linear in F, defined also for J ≤ 0).
#[inline]
pub fn cofactor(f: &Matrix2<f64>) -> Matrix2<f64> {
    Matrix2::new(f[(1, 1)], -f[(1, 0)], -f[(0, 1)], f[(0, 0)])
}

/// Flatten a 2×2 matrix in the tangent ordering (11, 12, 21, 22).
#[inline]
pub fn flatten(m: &Matrix2<f64>) -> Vector4<f64> {
    Vector4::new(m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)])
}

/// ∂C/∂F = ∂²J/∂F∂F in 2D: constant, with H_(11),(22) = H_(22),(11) = 1 and
/// H_(12),(21) = H_(21),(12) = −1.
pub fn jacobian_hessian() -> Matrix4<f64> {
    Matrix4::new(
        0.0, 0.0, 0.0, 1.0, //
        0.0, 0.0, -1.0, 0.0, //
        0.0, -1.0, 0.0, 0.0, //
        1.0, 0.0, 0.0, 0.0,
    )
}

/// Pointwise quantities of the averaged-nodal-J ("F-bar") element at one element.
///
/// The element uses F̄ = (J̄/J)^{1/2} F, so det F̄ = J̄ in 2D, and the neo-Hookean energy becomes
/// Ψ̄(F, J̄) = Ψ(F̄) = μ/2 (J̄ |F|²/J − 2) − μ ln J̄ + λ/2 (ln J̄)² (with I1 = |F̄|² + 1).
/// Everything the assembly needs is a partial derivative of Ψ̄ at fixed J̄ or fixed F.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AveragedJPoint {
    /// Ψ̄(F, J̄).
    pub energy: f64,
    /// ∂Ψ̄/∂F at fixed J̄ (2×2).
    pub piola_at_fixed_jbar: Matrix2<f64>,
    /// p = ∂Ψ̄/∂J̄ at fixed F.
    pub pressure: f64,
    /// ∂²Ψ̄/∂F∂F at fixed J̄ (4×4, tangent ordering).
    pub tangent_ff: Matrix4<f64>,
    /// ∂²Ψ̄/∂F∂J̄ (= ∂Ψ̄/∂F / J̄, flattened).
    pub tangent_fj: Vector4<f64>,
    /// ∂²Ψ̄/∂J̄².
    pub tangent_jj: f64,
}

/// Evaluate [`AveragedJPoint`] for an element with gradient `f` (J = det F > 0 required) and
/// averaged Jacobian `jbar > 0`. With J̄ = J it reduces to the plain law: ∂Ψ̄/∂F + p C = P(F).
pub fn averaged_j_point(
    material: &NeoHookean,
    f: &Matrix2<f64>,
    jbar: f64,
    with_tangent: bool,
) -> Result<AveragedJPoint> {
    let j = crate::material::jacobian(f)?;
    if !(jbar > 0.0 && jbar.is_finite()) {
        return Err(GrancdError::ElementInverted {
            step: None,
            particle: None,
            element: None,
            jacobian: jbar,
        });
    }
    let mu = material.shear_modulus();
    let lambda = material.lame_lambda();
    let ln_jbar = jbar.ln();
    let f2 = f.norm_squared();
    let c = cofactor(f);
    let r = jbar / j;
    let energy = 0.5 * mu * (r * f2 - 2.0) - mu * ln_jbar + 0.5 * lambda * ln_jbar * ln_jbar;
    // ∂/∂F [J̄ |F|² / J] = J̄ (2F/J − |F|² C / J²)
    let piola = (f * (1.0 / j) - c * (0.5 * f2 / (j * j))) * (mu * jbar);
    let pressure = 0.5 * mu * f2 / j + (lambda * ln_jbar - mu) / jbar;
    let (tangent_ff, tangent_fj, tangent_jj) = if with_tangent {
        let fv = flatten(f);
        let cv = flatten(&c);
        let h = jacobian_hessian();
        let a = (Matrix4::identity() * (1.0 / j)
            - (fv * cv.transpose() + cv * fv.transpose()) * (1.0 / (j * j))
            - h * (0.5 * f2 / (j * j))
            + cv * cv.transpose() * (f2 / (j * j * j)))
            * (mu * jbar);
        let b = flatten(&piola) / jbar;
        let cjj = (mu + lambda * (1.0 - ln_jbar)) / (jbar * jbar);
        (a, b, cjj)
    } else {
        (Matrix4::zeros(), Vector4::zeros(), 0.0)
    };
    Ok(AveragedJPoint {
        energy,
        piola_at_fixed_jbar: piola,
        pressure,
        tangent_ff,
        tangent_fj,
        tangent_jj,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> ReferenceTriangle {
        reference_triangle([[0.1, 0.0], [1.2, 0.3], [0.4, 0.9]]).unwrap()
    }

    fn positions() -> [[f64; 2]; 3] {
        [[0.15, 0.02], [1.1, 0.45], [0.3, 0.95]]
    }

    #[test]
    fn gradients_sum_to_zero_and_reproduce_identity() {
        let t = tri();
        let sx: f64 = t.grads.iter().map(|g| g[0]).sum();
        let sy: f64 = t.grads.iter().map(|g| g[1]).sum();
        assert!(sx.abs() < 1e-15 && sy.abs() < 1e-15);
        let f = deformation_gradient(&t, &[[0.1, 0.0], [1.2, 0.3], [0.4, 0.9]]);
        assert!((f - Matrix2::identity()).norm() < 1e-14);
        assert!((t.area - 0.5 * (1.1 * 0.9 - 0.3 * 0.3)).abs() < 1e-15);
        assert!(reference_triangle([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]]).is_err());
    }

    #[test]
    fn element_force_and_stiffness_against_finite_differences() {
        let m = NeoHookean::new(0.45e6, 0.34).unwrap();
        let t = tri();
        let x = positions();
        let eps = 1e-7;
        let f_of = |x: &[[f64; 2]; 3]| {
            let p = m.piola(&deformation_gradient(&t, x)).unwrap();
            internal_force(&t, &p)
        };
        let e_of =
            |x: &[[f64; 2]; 3]| element_energy(&t, m.energy(&deformation_gradient(&t, x)).unwrap());
        let (_, a) = m.piola_and_tangent(&deformation_gradient(&t, &x)).unwrap();
        let k = stiffness(&t, &a);
        let f0 = f_of(&x);
        let fnorm = f0.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        assert!((k - k.transpose()).norm() < 1e-12 * k.norm());
        for d in 0..6 {
            let mut xp = x;
            let mut xm = x;
            xp[d / 2][d % 2] += eps;
            xm[d / 2][d % 2] -= eps;
            let de = (e_of(&xp) - e_of(&xm)) / (2.0 * eps);
            assert!(
                (de - f0[d]).abs() < 1e-6 * fnorm,
                "dof {d}: {de} vs {}",
                f0[d]
            );
            let (fp, fm) = (f_of(&xp), f_of(&xm));
            for r in 0..6 {
                let fd = (fp[r] - fm[r]) / (2.0 * eps);
                assert!((fd - k[(r, d)]).abs() < 1e-6 * k.amax(), "K[{r},{d}]");
            }
        }
    }

    #[test]
    fn masses_sum_to_element_mass() {
        let t = tri();
        let rho = 1180.0;
        assert!((3.0 * lumped_nodal_mass(rho, &t) - rho * t.area).abs() < 1e-12);
        assert!((consistent_mass(rho, &t).sum() - rho * t.area).abs() < 1e-12);
    }

    #[test]
    fn averaged_point_reduces_to_plain_law_and_matches_fd() {
        let m = NeoHookean::new(0.45e6, 0.495).unwrap();
        let f = Matrix2::new(1.05, 0.12, -0.07, 0.93);
        let j = f.determinant();
        let pt = averaged_j_point(&m, &f, j, true).unwrap();
        let p_plain = m.piola(&f).unwrap();
        let p_mix = pt.piola_at_fixed_jbar + cofactor(&f) * pt.pressure;
        assert!((p_mix - p_plain).norm() < 1e-10 * p_plain.norm());
        assert!((pt.energy - m.energy(&f).unwrap()).abs() < 1e-10 * pt.energy.abs());
        // derivatives at J̄ ≠ J
        let jbar = 0.97 * j;
        let pt = averaged_j_point(&m, &f, jbar, true).unwrap();
        let eps = 1e-7;
        for d in 0..4 {
            let mut fp = f;
            let mut fm = f;
            fp[(d / 2, d % 2)] += eps;
            fm[(d / 2, d % 2)] -= eps;
            let pp = averaged_j_point(&m, &fp, jbar, false).unwrap();
            let pm = averaged_j_point(&m, &fm, jbar, false).unwrap();
            let de = (pp.energy - pm.energy) / (2.0 * eps);
            let scale = pt.piola_at_fixed_jbar.norm();
            assert!((de - flatten(&pt.piola_at_fixed_jbar)[d]).abs() < 1e-6 * scale);
            let dp = flatten(&(pp.piola_at_fixed_jbar - pm.piola_at_fixed_jbar)) / (2.0 * eps);
            for r in 0..4 {
                assert!((dp[r] - pt.tangent_ff[(r, d)]).abs() < 1e-6 * pt.tangent_ff.norm());
            }
        }
        let ej = 1e-7;
        let pp = averaged_j_point(&m, &f, jbar + ej, false).unwrap();
        let pm = averaged_j_point(&m, &f, jbar - ej, false).unwrap();
        assert!(
            ((pp.energy - pm.energy) / (2.0 * ej) - pt.pressure).abs()
                < 1e-6 * pt.pressure.abs().max(m.shear_modulus())
        );
        assert!(
            ((pp.pressure - pm.pressure) / (2.0 * ej) - pt.tangent_jj).abs()
                < 1e-6 * pt.tangent_jj.abs()
        );
        let dpj = flatten(&(pp.piola_at_fixed_jbar - pm.piola_at_fixed_jbar)) / (2.0 * ej);
        assert!((dpj - pt.tangent_fj).norm() < 1e-6 * pt.tangent_fj.norm());
    }
}
