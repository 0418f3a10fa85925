//! Stored-Delassus reference NLGS for small systems (docs/method.md#nlgs,
//! docs/verification.md#contact-solver c).
//!
//! Assembles `W_αβ = Σ_p H_αp G_p H_βpᵀ` explicitly as a dense `2m × 2m` matrix and runs the same
//! Gauss–Seidel updates, in the same order (same pair grouping, colouring, shuffle and sweep
//! direction), as [`super::nlgs::NlgsSolver`] with the plain variant. It exists to cross-check the
//! condensed solver: both must produce the same iterates up to round-off. Memory and time are
//! O(m²): use it for tests only.

use std::time::Instant;

use nalgebra::DMatrix;

use super::local::{gs_update, LocalCounts, LocalStatus};
use super::nlgs::{check_diagonal, check_impulses, NlgsParams, NlgsReport, NlgsVariant};
use super::prepared::{
    coupling, is_check_sweep, mat_vec, CheckSums, LawResidual, Prepared, Schedule, StatusCounts,
};
use super::problem::ContactProblem;
use crate::error::{GrancdError, Result};

/// The dense Delassus matrix of `problem`, in the problem's contact order (rows and columns
/// `2α` = tangential, `2α + 1` = normal of contact `α`).
pub fn assemble_delassus(problem: &ContactProblem) -> Result<DMatrix<f64>> {
    problem.validate()?;
    let mut prep = Prepared::default();
    prep.build(problem, false, false);
    let m = prep.data.len();
    let mut w = DMatrix::zeros(2 * m, 2 * m);
    for a in &prep.data {
        for b in &prep.data {
            let wab = coupling(a, b, problem.compliance);
            for i in 0..2 {
                for j in 0..2 {
                    w[(2 * a.index + i, 2 * b.index + j)] = wab[(i, j)];
                }
            }
        }
    }
    Ok(w)
}

/// NLGS on an explicitly stored Delassus matrix (reference implementation).
#[derive(Debug, Clone, Default)]
pub struct DelassusSolver {
    params: NlgsParams,
}

impl DelassusSolver {
    /// Only the plain variant is supported (pair-block is rejected).
    pub fn new(params: NlgsParams) -> Result<Self> {
        params.validate()?;
        if params.variant != NlgsVariant::Plain {
            return Err(GrancdError::invalid_parameter(
                "nlgs.variant",
                "pair_block",
                "Plain (the stored-Delassus reference has no pair-block variant)",
            ));
        }
        Ok(DelassusSolver { params })
    }

    /// Same contract as [`super::nlgs::NlgsSolver::solve`].
    pub fn solve(&self, problem: &ContactProblem, impulses: &mut [[f64; 2]]) -> Result<NlgsReport> {
        let t0 = Instant::now();
        problem.validate()?;
        check_impulses(problem, impulses)?;
        let params = &self.params;
        let mut prep = Prepared::default();
        prep.build(problem, params.parallel, false);
        check_diagonal(problem, &prep.data)?;
        let m = prep.data.len();
        // W in solver order
        let mut w = DMatrix::zeros(2 * m, 2 * m);
        for (a, da) in prep.data.iter().enumerate() {
            for (b, db) in prep.data.iter().enumerate() {
                let wab = coupling(da, db, problem.compliance);
                for i in 0..2 {
                    for j in 0..2 {
                        w[(2 * a + i, 2 * b + j)] = wab[(i, j)];
                    }
                }
            }
        }
        let mut p: Vec<[f64; 2]> = prep.data.iter().map(|d| impulses[d.index]).collect();
        let mut status = vec![LocalStatus::Open; m];
        let mut report = NlgsReport {
            n_contacts: m,
            n_pairs: prep.pairs.len(),
            n_colours: if params.parallel { prep.n_units() } else { 0 },
            converged: m == 0,
            ..Default::default()
        };
        let others = |a: usize, p: &[[f64; 2]]| -> [f64; 2] {
            let mut u = [0.0, 0.0];
            for (b, pb) in p.iter().enumerate() {
                if b != a {
                    u[0] += w[(2 * a, 2 * b)] * pb[0] + w[(2 * a, 2 * b + 1)] * pb[1];
                    u[1] += w[(2 * a + 1, 2 * b)] * pb[0] + w[(2 * a + 1, 2 * b + 1)] * pb[1];
                }
            }
            u
        };
        let mut schedule = Schedule::new(params.seed);
        let n_units = prep.n_units();
        for sweep in 0..params.max_sweeps {
            if m == 0 {
                break;
            }
            let check = is_check_sweep(sweep, params.check_every, params.max_sweeps);
            let (order, reverse) = schedule.sweep(sweep, n_units, params.shuffle, params.direction);
            let order = order.to_vec();
            let mut sums = CheckSums::default();
            let mut counts = LocalCounts::default();
            for unit in order {
                let range = prep.unit_pairs(unit);
                let pairs: Vec<usize> = if reverse {
                    range.rev().collect()
                } else {
                    range.collect()
                };
                for k in pairs {
                    let pair = prep.pairs[k];
                    let contacts: Vec<usize> = if reverse {
                        (pair.start..pair.end).rev().collect()
                    } else {
                        (pair.start..pair.end).collect()
                    };
                    for a in contacts {
                        let d = &prep.data[a];
                        let o = others(a, &p);
                        let u0 = [d.ufree[0] + o[0], d.ufree[1] + o[1] + d.e];
                        let p_old = p[a];
                        let (p_loc, p_new) = gs_update(
                            &d.w,
                            u0,
                            d.mu,
                            p_old,
                            params.relaxation,
                            &mut status[a],
                            &mut counts,
                        );
                        if check {
                            let dv = mat_vec(&d.w, [p_old[0] - p_loc[0], p_old[1] - p_loc[1]]);
                            sums.add(&d.w, p_old, p_loc, dv);
                        }
                        p[a] = p_new;
                    }
                }
            }
            report.sweeps = sweep + 1;
            report.local_solves += counts.solves;
            report.local_fallbacks += counts.fallbacks;
            if check {
                report.checks += 1;
                report.norms = sums.norms(params.tol);
                if !sums.is_finite() {
                    report.diverged = true;
                    break;
                }
                if report.norms.satisfied(params.norm) {
                    report.converged = true;
                    break;
                }
            }
        }
        let mut law = LawResidual::default();
        let mut counts = StatusCounts::default();
        for (a, d) in prep.data.iter().enumerate() {
            let o = others(a, &p);
            let wp = mat_vec(&d.w, p[a]);
            let u = [d.ufree[0] + o[0] + wp[0], d.ufree[1] + o[1] + wp[1] + d.e];
            law.add(a, d, p[a], u);
            counts.add(status[a]);
            impulses[d.index] = p[a];
        }
        report.law_residual = law.relative();
        report.max_contact_residual = if law.worst.is_some() { law.max_r } else { 0.0 };
        report.worst_contact = law.worst.map(|a| prep.data[a].index);
        report.n_open = counts.open;
        report.n_stick = counts.stick;
        report.n_slide = counts.slide;
        report.wall_time = t0.elapsed().as_secs_f64();
        Ok(report)
    }
}
