//! Static equilibrium of one body by Newton's method, with prescribed positions on some DOFs and
//! optional constant nodal external forces (used by the verification tests: homogeneous states,
//! patch tests, rigid rotations).
//!
//! Solves f_int(q) = f_ext on the free DOFs. The prescribed values enter through the first Newton
//! correction (Δq_p = target − q_p, K_ff Δq_f = −r_f − K_fp Δq_p), so the solver never evaluates
//! the strongly distorted configuration "boundary moved, interior not". The linear systems use the
//! body's sparsity pattern (prescribed rows/columns replaced by the identity), so the symbolic
//! factorisation is the shared one.

use super::body::Body;
use super::cholesky::CholeskyFactor;
use crate::error::{GrancdError, Result};
use crate::numeric::{max_abs, max_abs_difference, nan_max};

/// Tolerances of [`solve_static`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticParams {
    /// Converged when ‖r_free‖∞ ≤ tol_force · max(‖f_int‖∞, ‖f_ext‖∞) …
    pub tol_force: f64,
    /// … or when the last correction ‖Δq‖∞ ≤ tol_displacement · (size of the reference mesh).
    pub tol_displacement: f64,
    pub max_iter: usize,
    /// Trial configurations with an element J ≤ j_min are halved back.
    pub j_min: f64,
    pub max_halvings: usize,
}

impl Default for StaticParams {
    fn default() -> Self {
        StaticParams {
            tol_force: 1e-12,
            tol_displacement: 1e-14,
            max_iter: 30,
            j_min: 0.0,
            max_halvings: 10,
        }
    }
}

/// History of a static solve.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StaticReport {
    pub iterations: usize,
    /// ‖r_free‖∞ (N/m) at each iterate, starting with the initial one.
    pub residuals: Vec<f64>,
    /// ‖Δq‖∞ (m) of each correction.
    pub corrections: Vec<f64>,
    pub halvings: usize,
}

/// Solve f_int(q) = f_ext for the free DOFs with q[d] = value for every `(d, value)` in
/// `prescribed`, starting from the body's current positions, and store the solution in the body.
/// `external_force` (length 2n) defaults to zero. Errors: invalid input, `ElementInverted` if no
/// admissible correction is found, `FactorisationFailed` if K_ff is not SPD, `NewtonNotConverged`.
pub fn solve_static(
    body: &mut Body,
    prescribed: &[(usize, f64)],
    external_force: Option<&[f64]>,
    params: &StaticParams,
) -> Result<StaticReport> {
    let n = body.n_dofs();
    let mut fixed = vec![false; n];
    let mut target = vec![0.0; n];
    for &(d, x) in prescribed {
        if d >= n {
            return Err(GrancdError::InvalidInput(format!(
                "prescribed DOF {d} outside 0..{n}"
            )));
        }
        if fixed[d] {
            return Err(GrancdError::InvalidInput(format!(
                "DOF {d} prescribed twice"
            )));
        }
        if !x.is_finite() {
            return Err(GrancdError::InvalidInput(format!(
                "prescribed value of DOF {d} is not finite"
            )));
        }
        fixed[d] = true;
        target[d] = x;
    }
    let zero = vec![0.0; n];
    let f_ext = external_force.unwrap_or(&zero);
    if f_ext.len() != n || f_ext.iter().any(|x| !x.is_finite()) {
        return Err(GrancdError::InvalidInput(format!(
            "external force must be {n} finite values"
        )));
    }
    let size = {
        let nodes = body.mesh().nodes();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in nodes {
            for i in 0..2 {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
        ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2)).sqrt()
    };

    let sym = body.symbolic().clone();
    let mut factor = CholeskyFactor::new(sym.clone());
    let mut k = vec![0.0; sym.nnz()];
    let mut f_int = vec![0.0; n];
    let mut q = body.q().to_vec();
    let mut report = StaticReport::default();
    let mut last_correction = f64::INFINITY;
    for _ in 0..=params.max_iter {
        body.internal_force_and_tangent(&q, params.j_min, &mut f_int, &mut k)?;
        let r: Vec<f64> = f_int.iter().zip(f_ext).map(|(a, b)| a - b).collect();
        let r_free = r
            .iter()
            .zip(&fixed)
            .filter(|(_, f)| !**f)
            .fold(0.0f64, |m, (x, _)| nan_max(m, x.abs()));
        report.residuals.push(r_free);
        let dq_p: Vec<f64> = (0..n)
            .map(|i| if fixed[i] { target[i] - q[i] } else { 0.0 })
            .collect();
        let prescribed_done = max_abs(&dq_p) == 0.0;
        let force_scale = max_abs(&f_int).max(max_abs(f_ext));
        if prescribed_done
            && (r_free <= params.tol_force * force_scale
                || last_correction <= params.tol_displacement * size)
        {
            body.set_positions(&q)?;
            return Ok(report);
        }
        if report.iterations == params.max_iter {
            break;
        }
        // rhs_f = −r_f − K_fp Δq_p ; rhs_p = Δq_p ; K rows/cols of prescribed DOFs → identity.
        let mut kdq = vec![0.0; n];
        sym.symmetric_matvec(&k, &dq_p, &mut kdq);
        let mut dq: Vec<f64> = (0..n)
            .map(|i| if fixed[i] { dq_p[i] } else { -r[i] - kdq[i] })
            .collect();
        for j in 0..n {
            let range = sym.col_ptr()[j]..sym.col_ptr()[j + 1];
            for (&i, kv) in sym.row_idx()[range.clone()].iter().zip(&mut k[range]) {
                if fixed[i] || fixed[j] {
                    *kv = if i == j { 1.0 } else { 0.0 };
                }
            }
        }
        factor.refactor(&k)?;
        factor.solve_in_place(&mut dq)?;
        // Halve the correction while it inverts an element.
        let mut trial: Vec<f64> = q.iter().zip(&dq).map(|(a, b)| a + b).collect();
        let mut halvings = 0;
        loop {
            let (e, j) = body.min_jacobian(&trial)?;
            if j > params.j_min {
                break;
            }
            if halvings == params.max_halvings {
                return Err(GrancdError::ElementInverted {
                    step: None,
                    particle: None,
                    element: Some(e),
                    jacobian: j,
                });
            }
            halvings += 1;
            for ((t, a), b) in trial.iter_mut().zip(&q).zip(&dq) {
                *t = a + 0.5f64.powi(halvings as i32) * b;
            }
        }
        report.halvings += halvings;
        last_correction = max_abs_difference(&trial, &q);
        report.corrections.push(last_correction);
        q = trial;
        report.iterations += 1;
    }
    Err(GrancdError::NewtonNotConverged {
        step: None,
        iterations: report.iterations,
        residual: *report.residuals.last().unwrap_or(&f64::NAN),
    })
}
