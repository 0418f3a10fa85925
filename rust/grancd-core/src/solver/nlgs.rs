//! Nonlinear Gauss–Seidel on the condensed compliance (docs/method.md#nlgs).
//!
//! State per particle: the boundary velocity correction `c_p = G_p R_p`, maintained incrementally
//! (two compliance columns per touched boundary node and update). The local velocity of a contact
//! is then `U_α = U_free,α + H_αp c_p + H_αq c_q`, exact and O(1), without any `W_αβ` storage and
//! without a solve per contact. Variants: plain contact-by-contact GS, pair-block GS (inner sweeps
//! on the dense block `W_PP` of one particle pair, then the net impulse change applied to `c`
//! once), and colour-parallel GS (pairs that share no particle run concurrently; bit-identical
//! for any number of threads).

use std::time::Instant;

use nalgebra::DMatrix;
use rayon::prelude::*;

use super::local::{gs_update, LocalCounts, LocalStatus};
use super::prepared::{
    add_columns, is_check_sweep, mat_vec, CheckSums, ContactData, LawResidual, Pair, Prepared,
    Schedule, StatusCounts,
};
use super::problem::{compliance_times, describe_contact, ContactProblem};
use crate::contact::Contact;
use crate::error::{GrancdError, Result};
use crate::simd::wide_dispatch;

/// Convergence test (LMGC90 `checktype`, §4.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ConvergenceNorm {
    /// `|MeanDVoR| < 1`, `QuadDV < 1`, `QuadDVR < 1`.
    #[default]
    Quad,
    /// `|MeanDVoR| < 1`, `MaxmDV < 1`, `MaxmDVR < 1`.
    Maxm,
    /// "QM/16": the Quad conditions and `MaxmDV < 16.666`, `MaxmDVR < 16.666`.
    QuadMaxm16,
}

/// Direction of the sweeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SweepDirection {
    Forward,
    Backward,
    /// Even sweeps forward, odd sweeps backward (§4.7).
    #[default]
    Alternating,
}

/// Plain or pair-block Gauss–Seidel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NlgsVariant {
    /// One local solve per contact, `c` updated after each.
    Plain,
    /// Per pair: assemble `W_PP`, run at most `max_inner_sweeps` inner GS sweeps (stopping when
    /// the inner velocity change `‖ΔU‖ / ‖W P‖` is below `inner_tol_factor · tol`), then apply
    /// the pair's net `ΔR` to `c_p`, `c_q` once.
    #[default]
    PairBlock,
}

/// Every knob of the contact solver. Defaults: docs/method.md#nlgs and §9.
#[derive(Debug, Clone, PartialEq)]
pub struct NlgsParams {
    /// LMGC90 tolerance of the norms (`tol ≥ 0`; 0 never converges, which runs exactly
    /// `max_sweeps` sweeps).
    pub tol: f64,
    pub max_sweeps: usize,
    /// Convergence is checked every `check_every` sweeps and after the last sweep.
    pub check_every: usize,
    /// Relaxation `ω ∈ (0, 2)`: `P ← ω P_loc + (1 − ω) P_old`.
    pub relaxation: f64,
    pub norm: ConvergenceNorm,
    /// Randomise the order of the schedule units (pairs, or colours when `parallel`) every sweep.
    pub shuffle: bool,
    /// Seed of the shuffle; the generator is re-seeded at the start of every solve.
    pub seed: u64,
    pub direction: SweepDirection,
    pub variant: NlgsVariant,
    /// Pair-block variant: inner sweeps per pair update, and their tolerance relative to `tol`.
    pub max_inner_sweeps: usize,
    pub inner_tol_factor: f64,
    /// Colour the pair graph and process the pairs of one colour concurrently with rayon.
    /// Changes the update order (colour by colour) but the result does not depend on the
    /// number of threads.
    pub parallel: bool,
}

impl Default for NlgsParams {
    fn default() -> Self {
        NlgsParams {
            tol: 1.666e-5,
            max_sweeps: 2000,
            check_every: 10,
            relaxation: 1.0,
            norm: ConvergenceNorm::Quad,
            shuffle: true,
            seed: 0x5EED_6CD0,
            direction: SweepDirection::Alternating,
            variant: NlgsVariant::default(),
            max_inner_sweeps: 10,
            inner_tol_factor: 0.1,
            parallel: true,
        }
    }
}

impl NlgsParams {
    /// Plain sequential GS (no pair blocks, no colouring), otherwise the defaults.
    pub fn plain() -> Self {
        NlgsParams {
            variant: NlgsVariant::Plain,
            parallel: false,
            ..Default::default()
        }
    }

    pub fn validate(&self) -> Result<()> {
        if !(self.tol.is_finite() && self.tol >= 0.0) {
            return Err(GrancdError::invalid_parameter(
                "nlgs.tol",
                self.tol,
                "finite and >= 0",
            ));
        }
        if self.max_sweeps == 0 {
            return Err(GrancdError::invalid_parameter("nlgs.max_sweeps", 0, ">= 1"));
        }
        if self.check_every == 0 {
            return Err(GrancdError::invalid_parameter(
                "nlgs.check_every",
                0,
                ">= 1",
            ));
        }
        if !(self.relaxation > 0.0 && self.relaxation < 2.0) {
            return Err(GrancdError::invalid_parameter(
                "nlgs.relaxation",
                self.relaxation,
                "0 < relaxation < 2",
            ));
        }
        if self.variant == NlgsVariant::PairBlock {
            let (max_inner_sweeps, inner_tol_factor) =
                (self.max_inner_sweeps, self.inner_tol_factor);
            if max_inner_sweeps == 0 {
                return Err(GrancdError::invalid_parameter(
                    "nlgs.max_inner_sweeps",
                    0,
                    ">= 1",
                ));
            }
            if !(inner_tol_factor.is_finite() && inner_tol_factor >= 0.0) {
                return Err(GrancdError::invalid_parameter(
                    "nlgs.inner_tol_factor",
                    inner_tol_factor,
                    "finite and >= 0",
                ));
            }
        }
        Ok(())
    }
}

/// LMGC90 norms of the last check sweep (already divided by `tol`, so "< 1" means met).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConvergenceNorms {
    pub quad_dv: f64,
    pub maxm_dv: f64,
    pub quad_dvr: f64,
    pub maxm_dvr: f64,
    pub mean_dvor: f64,
    /// Contacts with a non-vanishing mean impulse in the check sweep (LMGC90 `Nactif`).
    pub n_active: usize,
}

impl ConvergenceNorms {
    /// LMGC90 `check_convergence_nlgs`.
    pub fn satisfied(&self, norm: ConvergenceNorm) -> bool {
        let mean = self.mean_dvor.abs() < 1.0;
        match norm {
            ConvergenceNorm::Quad => mean && self.quad_dv < 1.0 && self.quad_dvr < 1.0,
            ConvergenceNorm::Maxm => mean && self.maxm_dv < 1.0 && self.maxm_dvr < 1.0,
            ConvergenceNorm::QuadMaxm16 => {
                mean && self.quad_dv < 1.0
                    && self.quad_dvr < 1.0
                    && self.maxm_dv < 16.666
                    && self.maxm_dvr < 16.666
            }
        }
    }
}

/// Counters and residuals of one solve.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NlgsReport {
    /// The chosen norm was met at a check sweep.
    pub converged: bool,
    /// A non-finite value appeared (the solve stopped early, `converged = false`).
    pub diverged: bool,
    pub sweeps: usize,
    pub checks: usize,
    /// Local solves performed (inner pair-block updates included).
    pub local_solves: u64,
    /// Local solves that found no consistent branch (§4.6 step 4, §3.5).
    pub local_fallbacks: u64,
    /// Norms of the last check sweep.
    pub norms: ConvergenceNorms,
    /// Natural-map residual `‖P − proj_K(P − ρ Û)‖₂ / ‖P‖₂` over all contacts at the end
    /// (`ρ_α = 1/W_nn,α`, `Û` = De Saxcé modified formal velocity, see
    /// [`super::local::natural_map_residual`]); 0 when every impulse and residual vanishes,
    /// +∞ when only the impulses do.
    pub law_residual: f64,
    /// Largest per-contact natural-map residual `|r_α|` (impulse units).
    pub max_contact_residual: f64,
    /// Index (in the problem's contact list) of the contact with the largest residual.
    pub worst_contact: Option<usize>,
    pub n_contacts: usize,
    pub n_pairs: usize,
    /// Colours of the pair graph (0 unless `parallel`).
    pub n_colours: usize,
    /// Final statuses (of the last update of each contact).
    pub n_open: usize,
    pub n_stick: usize,
    pub n_slide: usize,
    /// Wall-clock time of the solve, in seconds.
    pub wall_time: f64,
    /// The part of `wall_time` spent in sweeps; the rest (validation, solver form, initial
    /// corrections, law residual) is the solve's fixed cost.
    pub sweep_time: f64,
}

impl NlgsReport {
    /// The error to raise when the integrator gives up on this solve.
    pub fn to_error(&self, contacts: &[Contact]) -> GrancdError {
        GrancdError::ContactNotConverged {
            step: None,
            sweeps: self.sweeps,
            residual: self.law_residual,
            contact: self
                .worst_contact
                .and_then(|i| contacts.get(i))
                .map(describe_contact),
        }
    }

    /// `Ok(self)` if converged, else the [`GrancdError::ContactNotConverged`] of
    /// [`Self::to_error`].
    pub fn into_result(self, contacts: &[Contact]) -> Result<NlgsReport> {
        if self.converged {
            Ok(self)
        } else {
            Err(self.to_error(contacts))
        }
    }
}

/// Colours with at least this many pairs are processed with rayon (the result is the same).
const PARALLEL_MIN_PAIRS: usize = 8;

/// A parallel colour is split recursively (by contact count) down to at most this many pairs
/// per rayon task. Two pairs per task spent the sweep in task overhead (2 threads took as long as
/// one); 16 cut the 2-thread contact solve of a 100-disk packing at Φ = 0.86 from 16.5 to
/// 10–13 ms per step (48 leaves most colours of that packing unsplit: 12–14 ms).
const LEAF_PAIRS: usize = 16;

/// Particles per rayon task in the per-particle parts of a solve's fixed cost (initial
/// corrections, compact compliances).
pub(crate) const PARALLEL_MIN_PARTICLES: usize = 8;

/// Read-only context of the pair kernels.
#[derive(Clone, Copy)]
pub(crate) struct Kernel<'a> {
    pub data: &'a [ContactData],
    pub blocks: &'a [f64],
    pub omega: f64,
    pub variant: NlgsVariant,
    /// Pair-block inner sweeps and inner tolerance factor.
    pub inner: (usize, f64),
    pub tol: f64,
}

/// What one pair update returns.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct PairOutcome {
    pub sums: CheckSums,
    pub counts: LocalCounts,
}

impl PairOutcome {
    fn merge(&mut self, o: &PairOutcome) {
        self.sums.merge(&o.sums);
        self.counts.merge(&o.counts);
    }
}

/// Buffers of the pair-block kernel, kept between pairs and sweeps so that a sweep does not
/// allocate.
#[derive(Debug, Default)]
pub(crate) struct PairScratch {
    /// Impulses of the pair before the update.
    p0: Vec<[f64; 2]>,
    /// Block-local free velocities.
    b: Vec<[f64; 2]>,
    /// Net `ΔR` per touched boundary node: `(slot, dof, x, y)`.
    touched: Vec<(usize, usize, f64, f64)>,
}

impl Kernel<'_> {
    wide_dispatch! {
        /// Update the contacts of one pair. `p`, `status` are the pair's slices; `c` holds the
        /// boundary corrections of the pair's bodies (slot order), `g` their compliances.
        pub fn pair(
            &self,
            pair: &Pair,
            p: &mut [[f64; 2]],
            status: &mut [LocalStatus],
            c: &mut [Vec<f64>; 2],
            g: [&DMatrix<f64>; 2],
            reverse: bool,
            check: bool,
            scratch: &mut PairScratch,
        ) -> PairOutcome => (pair_impl, pair_avx2, pair_avx512) {
            match self.variant {
                NlgsVariant::PairBlock if pair.len() > 1 => {
                    self.pair_block(pair, p, status, c, g, (reverse, check), self.inner, scratch)
                }
                _ => self.pair_plain(pair, p, status, c, g, reverse, check),
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn pair_plain(
        &self,
        pair: &Pair,
        p: &mut [[f64; 2]],
        status: &mut [LocalStatus],
        c: &mut [Vec<f64>; 2],
        g: [&DMatrix<f64>; 2],
        reverse: bool,
        check: bool,
    ) -> PairOutcome {
        let mut out = PairOutcome::default();
        let m = pair.len();
        for i in 0..m {
            let k = if reverse { m - 1 - i } else { i };
            let d = &self.data[pair.start + k];
            let u = d.velocity(c);
            let wp = mat_vec(&d.w, p[k]);
            let u0 = [u[0] - wp[0], u[1] - wp[1] + d.e];
            let p_old = p[k];
            let (p_loc, p_new) = gs_update(
                &d.w,
                u0,
                d.mu,
                p_old,
                self.omega,
                &mut status[k],
                &mut out.counts,
            );
            if check {
                let dv = mat_vec(&d.w, [p_old[0] - p_loc[0], p_old[1] - p_loc[1]]);
                out.sums.add(&d.w, p_old, p_loc, dv);
            }
            let dp = [p_new[0] - p_old[0], p_new[1] - p_old[1]];
            if dp != [0.0, 0.0] {
                d.apply(dp, c, g);
            }
            p[k] = p_new;
        }
        out
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn pair_block(
        &self,
        pair: &Pair,
        p: &mut [[f64; 2]],
        status: &mut [LocalStatus],
        c: &mut [Vec<f64>; 2],
        g: [&DMatrix<f64>; 2],
        (reverse, check): (bool, bool),
        (max_inner, inner_tol_factor): (usize, f64),
        scratch: &mut PairScratch,
    ) -> PairOutcome {
        let mut out = PairOutcome::default();
        let m = pair.len();
        let dim = 2 * m;
        let blk = &self.blocks[pair.block_offset..pair.block_offset + dim * dim];
        let w_ab = |a: usize, b: usize, x: [f64; 2]| -> [f64; 2] {
            let r0 = (2 * a) * dim + 2 * b;
            let r1 = r0 + dim;
            [
                blk[r0] * x[0] + blk[r0 + 1] * x[1],
                blk[r1] * x[0] + blk[r1 + 1] * x[1],
            ]
        };
        let data = &self.data[pair.start..pair.end];
        let PairScratch { p0, b, touched } = scratch;
        // block-local free velocities: U(c) without the pair's own impulses, plus the gap term
        p0.clear();
        p0.extend_from_slice(p);
        b.clear();
        for (a, d) in data.iter().enumerate() {
            let mut u = d.velocity(c);
            for (bb, pb) in p0.iter().enumerate() {
                let wp = w_ab(a, bb, *pb);
                u[0] -= wp[0];
                u[1] -= wp[1];
            }
            u[1] += d.e;
            b.push(u);
        }
        let inner_tol2 = (inner_tol_factor * self.tol).powi(2);
        for _ in 0..max_inner {
            let mut du2 = 0.0;
            let mut wp2 = 0.0;
            for i in 0..m {
                let a = if reverse { m - 1 - i } else { i };
                let d = &data[a];
                let mut u0 = b[a];
                for (bb, pb) in p.iter().enumerate() {
                    if bb != a {
                        let wp = w_ab(a, bb, *pb);
                        u0[0] += wp[0];
                        u0[1] += wp[1];
                    }
                }
                let p_old = p[a];
                let (_, p_new) = gs_update(
                    &d.w,
                    u0,
                    d.mu,
                    p_old,
                    self.omega,
                    &mut status[a],
                    &mut out.counts,
                );
                let du = mat_vec(&d.w, [p_new[0] - p_old[0], p_new[1] - p_old[1]]);
                let wp = mat_vec(&d.w, p_new);
                du2 += du[0] * du[0] + du[1] * du[1];
                wp2 += wp[0] * wp[0] + wp[1] * wp[1];
                p[a] = p_new;
            }
            if du2 <= inner_tol2 * wp2 {
                break;
            }
        }
        // net ΔR of the pair, merged per boundary node, applied once
        touched.clear();
        for (a, d) in data.iter().enumerate() {
            let dp = [p[a][0] - p0[a][0], p[a][1] - p0[a][1]];
            if dp == [0.0, 0.0] {
                continue;
            }
            let dg = d.global_impulse(dp);
            for e in d.entries() {
                let (x, y) = (e.weight * dg[0], e.weight * dg[1]);
                match touched.iter_mut().find(|t| t.0 == e.slot && t.1 == e.cdof) {
                    Some(t) => {
                        t.2 += x;
                        t.3 += y;
                    }
                    None => touched.push((e.slot, e.cdof, x, y)),
                }
            }
        }
        for &(slot, dof, x, y) in touched.iter() {
            add_columns(g[slot], dof, x, y, &mut c[slot]);
        }
        if check {
            for (a, d) in data.iter().enumerate() {
                let mut dv = [0.0, 0.0];
                for bb in 0..m {
                    let v = w_ab(a, bb, [p0[bb][0] - p[bb][0], p0[bb][1] - p[bb][1]]);
                    dv[0] += v[0];
                    dv[1] += v[1];
                }
                out.sums.add(&d.w, p0[a], p[a], dv);
            }
        }
        out
    }
}

/// Per-pair working state of a schedule unit, reused across units and sweeps: the boundary
/// corrections of the pair's bodies (moved in and out, never copied), the kernel's buffers and
/// the outcome, merged afterwards in processing order.
#[derive(Debug, Default)]
struct Slot {
    c: [Vec<f64>; 2],
    scratch: PairScratch,
    out: PairOutcome,
}

/// Condensed-compliance NLGS. Owns its scratch (per-particle `c_p`, per-contact `W_αα`, pair
/// grouping, colouring, order, kernel buffers), reused across solves: after a first solve, a
/// solve of a problem of the same size does not allocate.
///
/// Within a time step the contact set is frozen and only the free velocities and a few
/// compliances change between Newton iterations. [`Self::solve_updated`] exploits this: it keeps
/// the solver order, pairs, colours and every `W_αα`, `W_PP` not involving a changed particle,
/// with results bit-identical to [`Self::solve`].
#[derive(Debug, Default)]
pub struct NlgsSolver {
    params: NlgsParams,
    prep: Prepared,
    /// `prep` holds the structure and numbers of the last solved or prepared problem.
    prepared: bool,
    /// The last solve rebuilt `prep` entirely.
    rebuilt: bool,
    /// Impulses in solver order.
    p: Vec<[f64; 2]>,
    status: Vec<LocalStatus>,
    /// `c_p = G_p R_p`, one per particle (length `G_p.nrows()`).
    c: Vec<Vec<f64>>,
    /// `R_p` scratch of the initial corrections, and which particles it touches.
    r: Vec<Vec<f64>>,
    r_touched: Vec<bool>,
    schedule: Schedule,
    slots: Vec<Slot>,
}

impl NlgsSolver {
    pub fn new(params: NlgsParams) -> Result<Self> {
        params.validate()?;
        Ok(NlgsSolver {
            params,
            ..Default::default()
        })
    }

    pub fn params(&self) -> &NlgsParams {
        &self.params
    }

    /// Change the parameters (e.g. the inexact-Newton tolerance, §4.8).
    pub fn set_params(&mut self, params: NlgsParams) -> Result<()> {
        params.validate()?;
        self.params = params;
        Ok(())
    }

    /// The preparation layout implied by the parameters: coloured, with pair blocks.
    fn layout(&self) -> (bool, bool) {
        (
            self.params.parallel,
            self.params.variant == NlgsVariant::PairBlock,
        )
    }

    /// Solve `problem`. `impulses` (one `(P_t, P_n)` per contact, in the problem's order) is the
    /// initial guess (warm start) and receives the result. Input errors give `Err`;
    /// non-convergence gives `Ok` with `converged = false` (see [`NlgsReport::into_result`]).
    ///
    /// Rebuilds everything (solver order, pairs, colours, all `W_αα` and `W_PP`) except the
    /// restricted copies of the `G_p` whose [`ContactProblem::compliance_stamps`] and touched
    /// nodes are those of the last solve; see [`Self::solve_updated`] for the Newton iterations
    /// of one time step.
    pub fn solve(
        &mut self,
        problem: &ContactProblem,
        impulses: &mut [[f64; 2]],
    ) -> Result<NlgsReport> {
        let t0 = Instant::now();
        problem.validate()?;
        check_impulses(problem, impulses)?;
        self.in_pool(|solver| {
            solver.rebuild(problem)?;
            solver.run(problem, impulses, t0)
        })
    }

    /// Build the solver form of `problem` (structure and every `W`) without solving, e.g. once
    /// per time step. The next [`Self::solve_updated`] of the same contact set then only
    /// recomputes what its `changed` flags require.
    pub fn prepare(&mut self, problem: &ContactProblem) -> Result<()> {
        problem.validate()?;
        self.in_pool(|solver| solver.rebuild(problem))
    }

    /// As [`Self::solve`], reusing the solver form of the last solved or prepared problem when
    /// the contact set is the same. `changed[p]` (one flag per particle) says that `G_p` differs
    /// from the compliance of that last problem; only the `W_αα` of contacts and the `W_PP` of
    /// pairs involving such a particle are recomputed, and free velocities and gap terms are
    /// always taken from `problem`. The result is bit-identical to [`Self::solve`].
    ///
    /// The contact set is compared contact by contact (particles, nodes, H weights, frames,
    /// friction; O(contacts)) together with the boundary sizes and the parameters that shape the
    /// solver form (`parallel`, `variant`); on any difference everything is rebuilt, so a stale
    /// solver form is never used. An unflagged change of a `G_p` is not detected.
    ///
    /// Per time step of the integrator: Newton iteration 0 calls [`Self::solve`] (or
    /// [`Self::prepare`] then this), later iterations call this with `changed[p]` set for the
    /// particles whose compliance was recomputed in that iteration.
    pub fn solve_updated(
        &mut self,
        problem: &ContactProblem,
        impulses: &mut [[f64; 2]],
        changed: &[bool],
    ) -> Result<NlgsReport> {
        let t0 = Instant::now();
        problem.validate()?;
        check_impulses(problem, impulses)?;
        if changed.len() != problem.compliance.len() {
            return Err(GrancdError::InvalidInput(format!(
                "{} change flags for {} particles",
                changed.len(),
                problem.compliance.len()
            )));
        }
        self.in_pool(|solver| {
            let (coloured, with_blocks) = solver.layout();
            if solver.prepared && solver.prep.matches(problem, coloured, with_blocks) {
                solver.prep.update_velocities(problem);
                if changed.iter().any(|&ch| ch) {
                    solver.prepared = false;
                    solver.prep.update_numbers(problem, Some(changed));
                    check_diagonal(problem, &solver.prep.data)?;
                    solver.prepared = true;
                }
                solver.rebuilt = false;
            } else {
                solver.rebuild(problem)?;
            }
            solver.run(problem, impulses, t0)
        })
    }

    /// Run `work` inside the thread pool when the solve is parallel: one entry into the pool
    /// per solve (from outside it, each entry is a job injected through rayon's global queue),
    /// so that the parallel parts of the solver form, the corrections and the colour splits of
    /// the sweeps all run as worker-local joins.
    fn in_pool<R: Send>(&mut self, work: impl FnOnce(&mut Self) -> R + Send) -> R {
        if self.params.parallel {
            rayon::scope(|_| work(self))
        } else {
            work(self)
        }
    }

    /// Whether the last solve rebuilt the solver form entirely (always for [`Self::solve`]).
    pub fn last_solve_rebuilt(&self) -> bool {
        self.rebuilt
    }

    fn rebuild(&mut self, problem: &ContactProblem) -> Result<()> {
        let (coloured, with_blocks) = self.layout();
        self.prepared = false;
        self.prep.build(problem, coloured, with_blocks);
        check_diagonal(problem, &self.prep.data)?;
        self.prepared = true;
        self.rebuilt = true;
        Ok(())
    }

    /// The sweeps on the solver form in `self.prep`, which matches `problem` (inside
    /// [`Self::in_pool`]).
    fn run(
        &mut self,
        problem: &ContactProblem,
        impulses: &mut [[f64; 2]],
        t0: Instant,
    ) -> Result<NlgsReport> {
        let params = self.params.clone();
        let n = self.prep.data.len();
        self.p.clear();
        self.p
            .extend(self.prep.data.iter().map(|d| impulses[d.index]));
        self.status.clear();
        self.status.resize(n, LocalStatus::Open);
        self.init_corrections(problem);

        let mut report = NlgsReport {
            n_contacts: n,
            n_pairs: self.prep.pairs.len(),
            n_colours: if params.parallel {
                self.prep.n_units()
            } else {
                0
            },
            ..Default::default()
        };
        let t_sweeps = Instant::now();
        if n > 0 {
            self.sweeps(&params, &mut report);
        } else {
            report.converged = true;
        }
        report.sweep_time = t_sweeps.elapsed().as_secs_f64();
        self.finish(impulses, &mut report);
        report.wall_time = t0.elapsed().as_secs_f64();
        Ok(report)
    }

    fn init_corrections(&mut self, problem: &ContactProblem) {
        debug_assert_eq!(self.prep.compact.len(), problem.compliance.len());
        let g = &self.prep.compact;
        self.c.resize_with(g.len(), Vec::new);
        self.r.resize_with(g.len(), Vec::new);
        self.r_touched.clear();
        self.r_touched.resize(g.len(), false);
        // every R_p is sized, not only those with an impulse: a particle whose first non-zero
        // impulse comes in a later solve would otherwise allocate then
        for ((cp, rp), gp) in self.c.iter_mut().zip(self.r.iter_mut()).zip(g) {
            cp.clear();
            cp.resize(gp.nrows(), 0.0);
            rp.clear();
            rp.resize(gp.nrows(), 0.0);
        }
        for (d, p) in self.prep.data.iter().zip(&self.p) {
            if *p == [0.0, 0.0] {
                continue;
            }
            let dg = d.global_impulse(*p);
            for e in d.entries() {
                let rp = &mut self.r[e.particle];
                self.r_touched[e.particle] = true;
                rp[e.cdof] += e.weight * dg[0];
                rp[e.cdof + 1] += e.weight * dg[1];
            }
        }
        let (r, touched) = (&self.r, &self.r_touched);
        let correct = |(i, cp): (usize, &mut Vec<f64>)| {
            if touched[i] {
                compliance_times(&g[i], &r[i], cp);
            }
        };
        if self.params.parallel {
            self.c
                .par_iter_mut()
                .enumerate()
                .with_min_len(PARALLEL_MIN_PARTICLES)
                .for_each(correct);
        } else {
            self.c.iter_mut().enumerate().for_each(correct);
        }
    }

    fn sweeps(&mut self, params: &NlgsParams, report: &mut NlgsReport) {
        self.schedule.reset(params.seed);
        let n_units = self.prep.n_units();
        let widest = (0..n_units)
            .map(|u| self.prep.unit_pairs(u).len())
            .max()
            .unwrap_or(0);
        if self.slots.len() < widest.max(1) {
            self.slots.resize_with(widest.max(1), Slot::default);
        }
        let kernel = Kernel {
            data: &self.prep.data,
            blocks: &self.prep.blocks,
            omega: params.relaxation,
            variant: params.variant,
            inner: (params.max_inner_sweeps, params.inner_tol_factor),
            tol: params.tol,
        };
        let g = &self.prep.compact;
        for sweep in 0..params.max_sweeps {
            let check = is_check_sweep(sweep, params.check_every, params.max_sweeps);
            let (order, reverse) =
                self.schedule
                    .sweep(sweep, n_units, params.shuffle, params.direction);
            let ctx = SweepCtx {
                kernel: &kernel,
                g,
                reverse,
                check,
            };
            let mut total = PairOutcome::default();
            for &unit in order {
                let range = self.prep.unit_pairs(unit);
                let parallel = params.parallel && range.len() >= PARALLEL_MIN_PAIRS;
                let out = run_pairs(
                    ctx,
                    &self.prep.pairs[range],
                    &mut self.p,
                    &mut self.status,
                    &mut self.c,
                    &mut self.slots,
                    parallel,
                );
                total.merge(&out);
            }
            report.sweeps = sweep + 1;
            report.local_solves += total.counts.solves;
            report.local_fallbacks += total.counts.fallbacks;
            if check {
                report.checks += 1;
                report.norms = total.sums.norms(params.tol);
                let finite = total.sums.is_finite()
                    && self.p.iter().all(|p| p[0].is_finite() && p[1].is_finite());
                if !finite {
                    report.diverged = true;
                    break;
                }
                if report.norms.satisfied(params.norm) {
                    report.converged = true;
                    break;
                }
            }
        }
    }

    fn finish(&mut self, impulses: &mut [[f64; 2]], report: &mut NlgsReport) {
        let mut law = LawResidual::default();
        let mut counts = StatusCounts::default();
        for (pos, d) in self.prep.data.iter().enumerate() {
            let u = d.velocity_global(&self.c);
            law.add(pos, d, self.p[pos], [u[0], u[1] + d.e]);
            counts.add(self.status[pos]);
            impulses[d.index] = self.p[pos];
        }
        report.law_residual = law.relative();
        report.max_contact_residual = if law.worst.is_some() { law.max_r } else { 0.0 };
        report.worst_contact = law.worst.map(|pos| self.prep.data[pos].index);
        report.n_open = counts.open;
        report.n_stick = counts.stick;
        report.n_slide = counts.slide;
    }

    /// Boundary velocity corrections `c_p = G_p R_p` after the last solve (one vector of length
    /// `G_p.nrows()` per particle, zero for particles without contact). Maintained incrementally
    /// on the active DOFs only, and zero elsewhere here (no contact reads them); on the active
    /// DOFs equal to [`super::problem::boundary_velocity_corrections`] of the final impulses up
    /// to round-off.
    pub fn boundary_corrections(&self) -> Vec<Vec<f64>> {
        self.prep
            .rows
            .iter()
            .zip(&self.prep.active)
            .zip(&self.c)
            .map(|((&n, active), cp)| {
                let mut full = vec![0.0; n];
                for (k, &d) in active.iter().enumerate() {
                    full[d] = cp[2 * k];
                    full[d + 1] = cp[2 * k + 1];
                }
                full
            })
            .collect()
    }

    /// Per particle, how many boundary nodes some contact of the last prepared problem touches:
    /// its compact compliance (the one a sweep reads) is `2n × 2n`.
    pub fn active_boundary_nodes(&self) -> Vec<usize> {
        self.prep.active.iter().map(Vec::len).collect()
    }

    /// Set only the tolerance (inexact Newton, §4.8: `tol_k = max(tol, 0.1 · ratio)`).
    pub fn set_tolerance(&mut self, tol: f64) -> Result<()> {
        let check_every = self.params.check_every;
        self.set_tolerance_and_checks(tol, check_every)
    }

    /// Set the tolerance and how often it is checked (an inexact solve is checked more often).
    pub fn set_tolerance_and_checks(&mut self, tol: f64, check_every: usize) -> Result<()> {
        let params = NlgsParams {
            tol,
            check_every,
            ..self.params.clone()
        };
        self.set_params(params)
    }

    /// Status of the last local solve of every contact, in the problem's contact order.
    /// A contact (problem order) whose final local status is a fallback, if any.
    pub fn first_fallback(&self) -> Option<usize> {
        self.prep
            .data
            .iter()
            .zip(&self.status)
            .filter(|(_, st)| **st == LocalStatus::Fallback)
            .map(|(d, _)| d.index)
            .min()
    }

    pub fn statuses(&self) -> Vec<LocalStatus> {
        let mut s = vec![LocalStatus::Open; self.prep.data.len()];
        for (d, st) in self.prep.data.iter().zip(&self.status) {
            s[d.index] = *st;
        }
        s
    }

    /// Actual local velocities `U_α = U_free,α + H_α c` after the last solve (gap term not
    /// included), in the problem's contact order.
    pub fn local_velocities(&self) -> Vec<[f64; 2]> {
        let mut u = vec![[0.0, 0.0]; self.prep.data.len()];
        for d in &self.prep.data {
            u[d.index] = d.velocity_global(&self.c);
        }
        u
    }
}

pub(crate) fn check_impulses(problem: &ContactProblem, impulses: &[[f64; 2]]) -> Result<()> {
    if impulses.len() != problem.contacts.len() {
        return Err(GrancdError::InvalidInput(format!(
            "{} impulses for {} contacts",
            impulses.len(),
            problem.contacts.len()
        )));
    }
    if let Some(i) = impulses
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(GrancdError::InvalidInput(format!(
            "contact {i}: non-finite initial impulse"
        )));
    }
    Ok(())
}

pub(crate) fn check_diagonal(problem: &ContactProblem, data: &[ContactData]) -> Result<()> {
    for d in data {
        let finite = d.w.iter().all(|x| x.is_finite());
        if !finite || d.w[(1, 1)] <= 0.0 {
            return Err(GrancdError::CompliancePoorlyConditioned {
                step: None,
                contact: describe_contact(&problem.contacts[d.index]),
                w_nn: d.w[(1, 1)],
            });
        }
    }
    Ok(())
}

/// What every pair update of one sweep shares.
#[derive(Clone, Copy)]
struct SweepCtx<'a> {
    kernel: &'a Kernel<'a>,
    g: &'a [DMatrix<f64>],
    reverse: bool,
    check: bool,
}

impl SweepCtx<'_> {
    fn pair(&self, pair: &Pair, p: &mut [[f64; 2]], st: &mut [LocalStatus], slot: &mut Slot) {
        let g = [&self.g[pair.bodies[0]], &self.g[pair.bodies[1]]];
        slot.out = self.kernel.pair(
            pair,
            p,
            st,
            &mut slot.c,
            g,
            self.reverse,
            self.check,
            &mut slot.scratch,
        );
    }
}

fn take_corrections(c: &mut [Vec<f64>], pair: &Pair, slot: &mut Slot) {
    slot.c[0] = std::mem::take(&mut c[pair.bodies[0]]);
    if pair.n_bodies == 2 {
        slot.c[1] = std::mem::take(&mut c[pair.bodies[1]]);
    }
}

fn give_back_corrections(c: &mut [Vec<f64>], pair: &Pair, slot: &mut Slot) {
    c[pair.bodies[0]] = std::mem::take(&mut slot.c[0]);
    if pair.n_bodies == 2 {
        c[pair.bodies[1]] = std::mem::take(&mut slot.c[1]);
    }
}

/// Run the pairs of one schedule unit, in order (reversed when `reverse`), optionally in
/// parallel. Per-pair outcomes are merged in processing order in both cases, so the result does
/// not depend on `parallel` nor on the number of threads.
fn run_pairs(
    ctx: SweepCtx,
    pairs: &[Pair],
    p: &mut [[f64; 2]],
    status: &mut [LocalStatus],
    c: &mut [Vec<f64>],
    slots: &mut [Slot],
    parallel: bool,
) -> PairOutcome {
    let mut total = PairOutcome::default();
    let len = pairs.len();
    if !parallel {
        let slot = &mut slots[0];
        for i in 0..len {
            let pair = &pairs[if ctx.reverse { len - 1 - i } else { i }];
            take_corrections(c, pair, slot);
            let range = pair.start..pair.end;
            ctx.pair(pair, &mut p[range.clone()], &mut status[range], slot);
            give_back_corrections(c, pair, slot);
            total.merge(&slot.out);
        }
        return total;
    }
    // pairs of one colour share no particle and are contiguous in the solver order, and so are
    // their contacts
    let slots = &mut slots[..len];
    for (pair, slot) in pairs.iter().zip(slots.iter_mut()) {
        take_corrections(c, pair, slot);
    }
    let (first, last) = (pairs[0].start, pairs[len - 1].end);
    run_split(
        ctx,
        pairs,
        &mut p[first..last],
        &mut status[first..last],
        slots,
        first,
    );
    let mut collect = |pair: &Pair, slot: &mut Slot| {
        total.merge(&slot.out);
        give_back_corrections(c, pair, slot);
    };
    if ctx.reverse {
        pairs
            .iter()
            .zip(slots.iter_mut())
            .rev()
            .for_each(|(pair, slot)| collect(pair, slot));
    } else {
        pairs
            .iter()
            .zip(slots.iter_mut())
            .for_each(|(pair, slot)| collect(pair, slot));
    }
    total
}

/// Recursive halving of a colour (at the middle contact) into `rayon::join` tasks: no
/// allocation, unlike collecting per-pair tasks. `p`, `status` start at contact `base`.
fn run_split(
    ctx: SweepCtx,
    pairs: &[Pair],
    p: &mut [[f64; 2]],
    status: &mut [LocalStatus],
    slots: &mut [Slot],
    base: usize,
) {
    if pairs.len() <= LEAF_PAIRS {
        for (pair, slot) in pairs.iter().zip(slots.iter_mut()) {
            let range = pair.start - base..pair.end - base;
            ctx.pair(pair, &mut p[range.clone()], &mut status[range], slot);
        }
        return;
    }
    let half = base + p.len() / 2;
    let mid = pairs
        .partition_point(|q| q.end <= half)
        .clamp(1, pairs.len() - 1);
    let split = pairs[mid].start;
    let (pl, pr) = p.split_at_mut(split - base);
    let (sl, sr) = status.split_at_mut(split - base);
    let (kl, kr) = slots.split_at_mut(mid);
    let (ql, qr) = pairs.split_at(mid);
    rayon::join(
        || run_split(ctx, ql, pl, sl, kl, base),
        || run_split(ctx, qr, pr, sr, kr, split),
    );
}
