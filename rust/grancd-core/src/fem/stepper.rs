//! Moreau–Jean θ-scheme for one body, without contact (docs/method.md#theta-method,
//! docs/method.md#step-control), built from pieces that the contact integrator calls per particle.
//!
//! With f(q) = f_ext − f_int(q), one step t_n → t_n + h solves for the end-of-step velocity v:
//!
//! R(v) = M(v − v_n) − h(1−θ) f(q_n) − hθ f(q(v)) = Hᵀ P,   q(v) = q_n + h[(1−θ)v_n + θv],
//!
//! by Newton with the iteration matrix A = ∂R/∂v = M + θ²h² K_T. The body's stored state (`q`, `v`)
//! is the state at t_n until [`BodyStepper::accept_step`]; f(q_n) is kept from the previous step.
//!
//! A contact integrator's Newton iteration k, per particle, is:
//! 1. `residual(v_k)` (→ R_k, errors on J ≤ J_min: backtrack with [`BodyStepper::backtrack`]);
//! 2. if stale, `refresh_iteration_matrix(v_k)` and `boundary_compliance()`;
//! 3. `free_velocity(v_k, R_k)` = v_k − A⁻¹R_k;
//! 4. contact solve on the boundary, then `apply_boundary_impulse(r_b, v)` (v += A⁻¹ Bᵀ r_b);
//! 5. convergence with [`ResidualNorms`]; finally `accept_step(v)`.
//!
//! [`BodyStepper::step_without_contact`] is exactly that loop with no impulses.

use super::body::Body;
use super::cholesky::CholeskyFactor;
use crate::error::{GrancdError, Result};
use crate::numeric::{max_abs, max_abs_difference};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use nalgebra::DMatrix;

/// How many growing mass shifts (0.25 M, M, 4 M, … 4¹⁸ M) are tried before a failed
/// factorisation is reported.
const MAX_MASS_SHIFTS: usize = 20;

/// Relative difference of step sizes below which an iteration matrix is reused.
const FACTOR_STEP_TOLERANCE: f64 = 1e-9;

/// Energy terms of one θ-step of one body, from v_n to v (with v_m = (v_n + v)/2), before the
/// step is accepted. With M(v − v_n) = h f_θ + r + ρ (r the contact impulse, ρ what Newton left),
/// `kinetic_change = h f_extᵀ v_m − internal_work + rᵀ v_m + ρᵀ v_m` holds exactly, and
/// `internal_work − ΔW` is the scheme's own dissipation (for θ = ½ the error of the trapezoidal
/// rule on ∫ f_int·dq, of third order in the step).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepEnergy {
    /// ½ vᵀMv − ½ v_nᵀMv_n.
    pub kinetic_change: f64,
    /// h f_int,θᵀ v_m, f_int,θ = (1 − θ) f_int(q_n) + θ f_int(q(v)).
    pub internal_work: f64,
    /// h f_extᵀ v_m.
    pub external_work: f64,
}

/// Parameters of the θ-step and its Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThetaParams {
    /// Time step (s).
    pub h: f64,
    /// Integration parameter, 0.5 ≤ θ ≤ 1.
    pub theta: f64,
    /// Velocity test: ‖v_{k+1} − v_k‖∞ ≤ tol_v · max(‖v_{k+1}‖∞, v_ref).
    pub tol_v: f64,
    /// Residual test: ‖R‖∞ ≤ tol_r · max(h‖f_int‖∞, ‖M(v − v_n)‖∞, f_ref).
    pub tol_r: f64,
    pub max_iter: usize,
    /// Elements with J ≤ j_min make a trial velocity inadmissible (backtracking).
    pub j_min: f64,
    /// Refactorise A at every Newton iteration (reference mode) instead of modified Newton.
    pub full_newton: bool,
    /// Velocity scale of the velocity test (m/s), e.g. the wall speed.
    pub v_ref: f64,
    /// Impulse scale of the residual test (N·s/m); 0 means none.
    pub f_ref: f64,
    /// Maximum number of halvings of a Newton correction that inverts an element.
    pub max_halvings: usize,
    /// Modified Newton refreshes A when ‖Δv_k‖∞/‖Δv_{k−1}‖∞ exceeds this ratio.
    pub refresh_ratio: f64,
}

impl Default for ThetaParams {
    fn default() -> Self {
        ThetaParams {
            h: 1.0179e-4,
            theta: 0.5,
            tol_v: 1e-6,
            tol_r: 1e-6,
            max_iter: 15,
            j_min: 0.05,
            full_newton: false,
            v_ref: 0.035,
            f_ref: 0.0,
            max_halvings: 5,
            refresh_ratio: 0.25,
        }
    }
}

impl ThetaParams {
    /// Check every parameter, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        let pos = |name: &str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(GrancdError::invalid_parameter(name, x, "0 < value < inf"))
            }
        };
        let nonneg = |name: &str, x: f64| {
            if x.is_finite() && x >= 0.0 {
                Ok(())
            } else {
                Err(GrancdError::invalid_parameter(name, x, "0 <= value < inf"))
            }
        };
        pos("h", self.h)?;
        if !(self.theta.is_finite() && (0.5..=1.0).contains(&self.theta)) {
            return Err(GrancdError::invalid_parameter(
                "theta",
                self.theta,
                "0.5 <= theta <= 1",
            ));
        }
        pos("tol_v", self.tol_v)?;
        pos("tol_r", self.tol_r)?;
        if self.max_iter == 0 {
            return Err(GrancdError::invalid_parameter(
                "max_iter",
                0,
                "max_iter >= 1",
            ));
        }
        if !(self.j_min.is_finite() && (0.0..1.0).contains(&self.j_min)) {
            return Err(GrancdError::invalid_parameter(
                "j_min",
                self.j_min,
                "0 <= j_min < 1",
            ));
        }
        nonneg("v_ref", self.v_ref)?;
        nonneg("f_ref", self.f_ref)?;
        pos("refresh_ratio", self.refresh_ratio)?;
        Ok(())
    }
}

/// Max-norms entering the residual test at one velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResidualNorms {
    /// ‖R(v)‖∞ (impulse units, before subtracting any contact impulse).
    pub residual: f64,
    /// h‖f_int(q(v))‖∞.
    pub internal: f64,
    /// ‖M(v − v_n)‖∞.
    pub inertia: f64,
}

impl ResidualNorms {
    /// Denominator of the residual test: max(h‖f_int‖∞, ‖M(v − v_n)‖∞, f_ref).
    pub fn scale(&self, f_ref: f64) -> f64 {
        self.internal.max(self.inertia).max(f_ref)
    }
}

/// What one step did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ThetaReport {
    /// Newton iterations (solves with A).
    pub iterations: usize,
    /// Numeric factorisations of A during the step.
    pub refactorisations: usize,
    /// Halvings of Newton corrections because of J ≤ J_min.
    pub halvings: usize,
    /// Scaled velocity change ‖Δv‖∞ / max(‖v‖∞, v_ref) of each iteration.
    pub velocity_changes: Vec<f64>,
    /// Scaled residual ‖R‖∞ / scale after each iteration.
    pub residuals: Vec<f64>,
}

/// Workspace of a sparse solve, kept so that repeated solves do not allocate (a clone gets a
/// fresh workspace of the same size).
struct SolveWorkspace {
    req: StackReq,
    buffer: MemBuffer,
}

impl SolveWorkspace {
    fn new(req: StackReq) -> Self {
        SolveWorkspace {
            req,
            buffer: MemBuffer::new(req),
        }
    }
}

impl Clone for SolveWorkspace {
    fn clone(&self) -> Self {
        SolveWorkspace::new(self.req)
    }
}

impl std::fmt::Debug for SolveWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SolveWorkspace")
            .field("bytes", &self.req.size_bytes())
            .finish()
    }
}

/// A body plus everything its θ-steps need: external force, f(q_n), the factorised iteration
/// matrix, and a cache of the last residual evaluation.
#[derive(Debug, Clone)]
pub struct BodyStepper {
    body: Body,
    gravity: [f64; 2],
    nodal_force: Vec<f64>,
    external_force: Vec<f64>,
    /// f(q_n) = f_ext − f_int(q_n).
    force_n: Vec<f64>,
    factor: CholeskyFactor,
    /// Factor of the same matrix with the boundary DOFs last, refactorised only when the
    /// boundary compliance is asked for (its trailing block gives G without solves).
    compliance_factor: CholeskyFactor,
    matrix_values: Vec<f64>,
    /// Scratch: K_T in the pattern's slots (kept apart to rebuild A with a mass shift).
    tangent_values: Vec<f64>,
    softened_factorisations: u64,
    /// (h, θ) of the current factor; `None` when there is none.
    factor_params: Option<(f64, f64)>,
    /// Last residual evaluation: v, (h, θ), q(v), f_int(q(v)).
    cache_v: Vec<f64>,
    cache_params: Option<(f64, f64)>,
    cache_q: Vec<f64>,
    cache_f_int: Vec<f64>,
    /// Scratch of length 2n: velocity increments, impulse right-hand sides, assembled forces.
    scratch: Vec<f64>,
    /// Workspace of single right-hand-side solves, sized once for this factor.
    solve_stack: SolveWorkspace,
    /// Scratch of the step energy: M (v − v_n).
    energy_scratch: Vec<f64>,
    steps: u64,
}

impl BodyStepper {
    /// Wrap a body (its current q, v are the state at t_0). Errors if an element of the current
    /// configuration is inverted (J ≤ 0).
    pub fn new(body: Body) -> Result<Self> {
        let n = body.n_dofs();
        let factor = CholeskyFactor::new(body.symbolic().clone());
        let compliance_factor = CholeskyFactor::new(body.compliance_symbolic().clone());
        let solve_stack = SolveWorkspace::new(factor.single_solve_scratch());
        let nnz = body.symbolic().nnz();
        let mut s = BodyStepper {
            body,
            gravity: [0.0, 0.0],
            nodal_force: vec![0.0; n],
            external_force: vec![0.0; n],
            force_n: vec![0.0; n],
            factor,
            compliance_factor,
            matrix_values: vec![0.0; nnz],
            tangent_values: vec![0.0; nnz],
            softened_factorisations: 0,
            factor_params: None,
            cache_v: vec![0.0; n],
            cache_params: None,
            cache_q: vec![0.0; n],
            cache_f_int: vec![0.0; n],
            scratch: vec![0.0; n],
            solve_stack,
            energy_scratch: Vec::new(),
            steps: 0,
        };
        s.update_force_n()?;
        Ok(s)
    }

    pub fn body(&self) -> &Body {
        &self.body
    }
    /// Give the body back.
    pub fn into_body(self) -> Body {
        self.body
    }
    /// Number of accepted steps.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The current iteration-matrix factor (e.g. for its refactorisation count).
    pub fn factor(&self) -> &CholeskyFactor {
        &self.factor
    }
    /// Upper triangle of the last assembled A = M + θ²h²K_T (pattern slots).
    pub fn iteration_matrix_values(&self) -> &[f64] {
        &self.matrix_values
    }
    /// f(q_n) = f_ext − f_int(q_n), the force at the start of the step.
    pub fn force_at_start(&self) -> &[f64] {
        &self.force_n
    }
    /// Constant external force f_ext = M g + nodal forces.
    pub fn external_force(&self) -> &[f64] {
        &self.external_force
    }

    fn update_force_n(&mut self) -> Result<()> {
        let q = self.body.q().to_vec();
        self.body.internal_force(&q, 0.0, &mut self.force_n)?;
        for (f, e) in self.force_n.iter_mut().zip(&self.external_force) {
            *f = e - *f;
        }
        self.cache_params = None;
        Ok(())
    }

    fn update_external(&mut self) -> Result<()> {
        let g = self.body.body_force(self.gravity);
        for ((e, g), p) in self.external_force.iter_mut().zip(g).zip(&self.nodal_force) {
            *e = g + p;
        }
        self.update_force_n()
    }

    /// Uniform body-force acceleration (e.g. gravity, m/s²): contributes f_ext = M g.
    pub fn set_gravity(&mut self, g: [f64; 2]) -> Result<()> {
        if !(g[0].is_finite() && g[1].is_finite()) {
            return Err(GrancdError::InvalidInput(format!(
                "non-finite gravity {g:?}"
            )));
        }
        self.gravity = g;
        self.update_external()
    }

    /// Constant nodal external forces (N/m, length 2n), added to M g.
    pub fn set_nodal_forces(&mut self, f: &[f64]) -> Result<()> {
        if f.len() != self.body.n_dofs() || f.iter().any(|x| !x.is_finite()) {
            return Err(GrancdError::InvalidInput(format!(
                "nodal forces must be {} finite values",
                self.body.n_dofs()
            )));
        }
        self.nodal_force.copy_from_slice(f);
        self.update_external()
    }

    /// Replace the state at t_n (positions and velocities); recomputes f(q_n). A state refused
    /// (wrong length, not finite, an inverted element) leaves the stepper as it was.
    pub fn set_state(&mut self, q: &[f64], v: &[f64]) -> Result<()> {
        let (q_old, v_old) = (self.body.q().to_vec(), self.body.v().to_vec());
        let set = self
            .body
            .set_positions(q)
            .and_then(|()| self.body.set_velocities(v))
            .and_then(|()| self.update_force_n());
        if set.is_err() {
            self.body.set_positions(&q_old)?;
            self.body.set_velocities(&v_old)?;
            self.update_force_n()?;
        }
        set
    }

    /// q(v) = q_n + h[(1−θ)v_n + θ v].
    pub fn positions_for(&self, v: &[f64], p: &ThetaParams, out: &mut [f64]) {
        let (qn, vn) = (self.body.q(), self.body.v());
        for i in 0..out.len() {
            out[i] = qn[i] + p.h * ((1.0 - p.theta) * vn[i] + p.theta * v[i]);
        }
    }

    /// Configuration on which contacts are detected, q_n + (1−θ) h v_n (independent of v).
    pub fn detection_configuration(&self, p: &ThetaParams) -> Vec<f64> {
        let mut q = vec![0.0; self.body.n_dofs()];
        self.detection_configuration_into(p, &mut q);
        q
    }

    /// [`BodyStepper::detection_configuration`] into `out` (length 2n).
    pub fn detection_configuration_into(&self, p: &ThetaParams, out: &mut [f64]) {
        let (qn, vn) = (self.body.q(), self.body.v());
        let a = p.h * (1.0 - p.theta);
        for ((o, q), v) in out.iter_mut().zip(qn).zip(vn) {
            *o = q + a * v;
        }
    }

    /// R(v) into `r` (length 2n). Errors with `ElementInverted` (naming the element) if q(v)
    /// has an element with J ≤ j_min.
    pub fn residual(&mut self, v: &[f64], p: &ThetaParams, r: &mut [f64]) -> Result<ResidualNorms> {
        let n = self.body.n_dofs();
        if v.len() != n || r.len() != n {
            return Err(GrancdError::InvalidInput(format!(
                "velocity/residual of length {}/{}, expected {n}",
                v.len(),
                r.len()
            )));
        }
        let mut q = std::mem::take(&mut self.cache_q);
        self.positions_for(v, p, &mut q);
        let mut f_int = std::mem::take(&mut self.cache_f_int);
        let res = self.body.internal_force(&q, p.j_min, &mut f_int);
        self.cache_q = q;
        self.cache_f_int = f_int;
        if let Err(e) = res {
            self.cache_params = None;
            return Err(e);
        }
        self.cache_v.copy_from_slice(v);
        self.cache_params = Some((p.h, p.theta));
        // r = M(v − v_n) − h(1−θ) f_n − hθ (f_ext − f_int)
        let mut dv = std::mem::take(&mut self.scratch);
        for ((d, a), b) in dv.iter_mut().zip(v).zip(self.body.v()) {
            *d = a - b;
        }
        self.body.mass_times(&dv, r);
        self.scratch = dv;
        let inertia = max_abs(r);
        let (a, b) = (p.h * (1.0 - p.theta), p.h * p.theta);
        for (((ri, fn_i), fe), fi) in r
            .iter_mut()
            .zip(&self.force_n)
            .zip(&self.external_force)
            .zip(&self.cache_f_int)
        {
            *ri -= a * fn_i + b * (fe - fi);
        }
        Ok(ResidualNorms {
            residual: max_abs(r),
            internal: p.h * max_abs(&self.cache_f_int),
            inertia,
        })
    }

    /// Assemble A = M + θ²h² K_T(q(v)) and factorise it (numeric only: the symbolic analysis is
    /// the body's shared one). Errors: `ElementInverted`, or `FactorisationFailed` if A is not SPD.
    pub fn refresh_iteration_matrix(&mut self, v: &[f64], p: &ThetaParams) -> Result<()> {
        let n = self.body.n_dofs();
        let mut q = vec![0.0; n];
        self.positions_for(v, p, &mut q);
        self.refresh_iteration_matrix_at(&q, p.h, p.theta, p.j_min)
    }

    /// Assemble and factorise A = M + θ²h² K_T(q) at given positions `q` (a resumed run uses it
    /// to rebuild the exact matrix of the interrupted one).
    pub fn refresh_iteration_matrix_at(
        &mut self,
        q: &[f64],
        h: f64,
        theta: f64,
        j_min: f64,
    ) -> Result<()> {
        let mut f = std::mem::take(&mut self.scratch);
        self.factor_params = None;
        let mut tangent = std::mem::take(&mut self.tangent_values);
        tangent.resize(self.matrix_values.len(), 0.0);
        let assembled = self
            .body
            .internal_force_and_tangent(q, j_min, &mut f, &mut tangent);
        let result = assembled.and_then(|_| {
            // K_T of a strongly compressed body can be indefinite (initial-stress terms); then
            // M + θ²h²K_T is not SPD for large h. Any SPD iteration matrix gives the same
            // converged step (R(v) = HᵀP), only the Newton rate changes, so a growing multiple
            // of M is added until the factorisation succeeds (a Levenberg–Marquardt-like shift,
            // docs/method.md#step-control).
            let s = theta * theta * h * h;
            let mut shift = 0.0;
            let mut attempt = 0;
            loop {
                for (a, k) in self.matrix_values.iter_mut().zip(&tangent) {
                    *a = s * k;
                }
                self.body.add_mass_to(&mut self.matrix_values, 1.0 + shift);
                match self.factor.refactor(&self.matrix_values) {
                    Ok(()) => {
                        if attempt > 0 {
                            self.softened_factorisations += 1;
                        }
                        return Ok(());
                    }
                    Err(GrancdError::FactorisationFailed { .. }) if attempt < MAX_MASS_SHIFTS => {
                        shift = if shift == 0.0 { 0.25 } else { 4.0 * shift };
                        attempt += 1;
                    }
                    Err(e) => return Err(e),
                }
            }
        });
        self.tangent_values = tangent;
        self.scratch = f;
        result?;
        self.factor_params = Some((h, theta));
        Ok(())
    }

    /// Iteration matrices that needed a mass shift to be SPD.
    pub fn softened_factorisations(&self) -> u64 {
        self.softened_factorisations
    }

    /// Whether a factor of A exists for this (h, θ). Step sizes that differ by round-off (a
    /// step regrown to the nominal one) share the factor: any SPD matrix close to ∂R/∂v gives the
    /// same converged step, and refactorising for a 1e-9 change would double the cost.
    pub fn has_iteration_matrix(&self, p: &ThetaParams) -> bool {
        self.factor.is_factored()
            && self.factor_params.is_some_and(|(h, theta)| {
                theta == p.theta && (h - p.h).abs() <= FACTOR_STEP_TOLERANCE * p.h
            })
    }

    /// Overwrite `rhs` with A⁻¹ rhs (no allocation: the solve workspace is the stepper's).
    pub fn solve(&mut self, rhs: &mut [f64]) -> Result<()> {
        self.factor
            .solve_in_place_with(rhs, MemStack::new(&mut self.solve_stack.buffer))
    }

    /// Boundary compliance G = B A⁻¹ Bᵀ of the current iteration matrix (boundary node k ↔ rows
    /// 2k, 2k+1).
    pub fn boundary_compliance(&mut self) -> Result<DMatrix<f64>> {
        let mut g = DMatrix::zeros(0, 0);
        self.boundary_compliance_into(&mut g)?;
        Ok(g)
    }

    /// The factor the boundary compliance is taken from (boundary DOFs last).
    pub fn compliance_factor(&self) -> &CholeskyFactor {
        &self.compliance_factor
    }

    /// [`BodyStepper::boundary_compliance`] written into `g` (no allocation when `g` already has
    /// the right shape).
    pub fn boundary_compliance_into(&mut self, g: &mut DMatrix<f64>) -> Result<()> {
        if !self.factor.is_factored() {
            return self
                .factor
                .boundary_compliance_into(self.body.boundary(), g);
        }
        // the last assembled matrix is the one the solve factor holds (mass shift included)
        self.compliance_factor.refactor(&self.matrix_values)?;
        self.compliance_factor
            .boundary_compliance_into(self.body.boundary(), g)
    }

    /// v_free = v − A⁻¹ R.
    pub fn free_velocity(&mut self, v: &[f64], r: &[f64], out: &mut [f64]) -> Result<()> {
        out.copy_from_slice(r);
        self.solve(out)?;
        for (o, x) in out.iter_mut().zip(v) {
            *o = x - *o;
        }
        Ok(())
    }

    /// v += A⁻¹ Bᵀ r_b for a boundary impulse vector `r_boundary` (length 2 n_b, boundary node k
    /// owns entries 2k, 2k+1).
    pub fn apply_boundary_impulse(&mut self, r_boundary: &[f64], v: &mut [f64]) -> Result<()> {
        let b = self.body.boundary();
        if r_boundary.len() != 2 * b.len() {
            return Err(GrancdError::InvalidInput(format!(
                "boundary impulse of length {}, expected {}",
                r_boundary.len(),
                2 * b.len()
            )));
        }
        let mut x = std::mem::take(&mut self.scratch);
        x.iter_mut().for_each(|xi| *xi = 0.0);
        for (k, &node) in self.body.boundary().iter().enumerate() {
            x[2 * node] = r_boundary[2 * k];
            x[2 * node + 1] = r_boundary[2 * k + 1];
        }
        let solved = self.solve(&mut x);
        for (vi, xi) in v.iter_mut().zip(&x) {
            *vi += xi;
        }
        self.scratch = x;
        solved
    }

    /// Replace the trial `v_new` by `v_old + ½(v_new − v_old)` until q(v_new) has no element
    /// with J ≤ j_min (at most `max_halvings` times), evaluating the residual into `r`. Returns the
    /// norms and the number of halvings, or the last `ElementInverted` error.
    pub fn backtrack(
        &mut self,
        v_old: &[f64],
        v_new: &mut [f64],
        p: &ThetaParams,
        r: &mut [f64],
    ) -> Result<(ResidualNorms, usize)> {
        let mut halvings = 0;
        loop {
            match self.residual(v_new, p, r) {
                Ok(norms) => return Ok((norms, halvings)),
                Err(e @ GrancdError::ElementInverted { .. }) => {
                    if halvings == p.max_halvings {
                        return Err(e);
                    }
                    halvings += 1;
                    for (n, o) in v_new.iter_mut().zip(v_old) {
                        *n = o + 0.5 * (*n - o);
                    }
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Start a step whose v_n inverts an element at q_n + h v_n from v_n (in `v` on entry) moved
    /// toward −(1 − θ)/θ v_n, the velocity that keeps q = q_n, by [`Self::backtrack`] halvings
    /// (q(v) = q_n + s h v_n with s = 1, ½, ¼, …); `v_safe` is scratch of the same length.
    pub fn start_behind_v_n(
        &mut self,
        v: &mut [f64],
        v_safe: &mut [f64],
        p: &ThetaParams,
        r: &mut [f64],
    ) -> Result<(ResidualNorms, usize)> {
        let back = -(1.0 - p.theta) / p.theta;
        for (s, vn) in v_safe.iter_mut().zip(self.body.v()) {
            *s = back * vn;
        }
        self.backtrack(v_safe, v, p, r)
    }

    /// Energy terms of a step ending at velocity `v` (see [`StepEnergy`]), from the forces of the
    /// last residual evaluation at `v` (evaluated again if that was elsewhere).
    pub fn step_energy(&mut self, v: &[f64], p: &ThetaParams) -> Result<StepEnergy> {
        let n = self.body.n_dofs();
        if self.cache_params != Some((p.h, p.theta)) || self.cache_v.as_slice() != v {
            let mut r = vec![0.0; n];
            self.residual(v, p, &mut r)?;
        }
        let v_n = self.body.v();
        let mut dv = std::mem::take(&mut self.scratch);
        for ((d, a), b) in dv.iter_mut().zip(v).zip(v_n) {
            *d = a - b;
        }
        self.energy_scratch.resize(n, 0.0);
        self.body.mass_times(&dv, &mut self.energy_scratch);
        self.scratch = dv;
        let mut e = StepEnergy::default();
        for i in 0..n {
            let v_m = 0.5 * (v[i] + v_n[i]);
            let f_int_n = self.external_force[i] - self.force_n[i];
            let f_int_theta = (1.0 - p.theta) * f_int_n + p.theta * self.cache_f_int[i];
            e.kinetic_change += self.energy_scratch[i] * v_m;
            e.internal_work += p.h * f_int_theta * v_m;
            e.external_work += p.h * self.external_force[i] * v_m;
        }
        Ok(e)
    }

    /// End the step with velocity v: q_{n+1} = q(v), v_{n+1} = v, and store f(q_{n+1}) (reusing the
    /// last residual evaluation when it was at this v).
    pub fn accept_step(&mut self, v: &[f64], p: &ThetaParams) -> Result<()> {
        let n = self.body.n_dofs();
        if self.cache_params != Some((p.h, p.theta)) || self.cache_v.as_slice() != v {
            let mut r = vec![0.0; n];
            self.residual(v, p, &mut r)?;
        }
        let q = std::mem::take(&mut self.cache_q);
        let positioned = self.body.set_positions(&q);
        self.cache_q = q;
        positioned?;
        self.body.set_velocities(v)?;
        for i in 0..n {
            self.force_n[i] = self.external_force[i] - self.cache_f_int[i];
        }
        // v_n changed: the cached residual no longer corresponds to this step.
        self.cache_params = None;
        self.steps += 1;
        Ok(())
    }

    /// One θ-step without contact: Newton from v⁰ = v_n with the two scaled max-norm tests,
    /// backtracking on J ≤ j_min, modified Newton (refresh A when there is none for this (h, θ)
    /// or when the contraction ratio exceeds `refresh_ratio`) unless `full_newton`.
    pub fn step_without_contact(&mut self, p: &ThetaParams) -> Result<ThetaReport> {
        p.validate()?;
        let n = self.body.n_dofs();
        let step = self.steps;
        let at = |e: GrancdError| e.at_step(step);
        let mut report = ThetaReport::default();
        let mut v = self.body.v().to_vec();
        let mut r = vec![0.0; n];
        // Predictor v⁰ = v_n; if q(v_n) = q_n + h v_n inverts an element, back it off toward the
        // velocity that keeps q = q_n, v = −(1−θ)/θ v_n.
        let mut norms = match self.residual(&v, p, &mut r) {
            Ok(norms) => norms,
            Err(GrancdError::ElementInverted { .. }) => {
                let mut v_safe = vec![0.0; n];
                let (norms, halvings) = self
                    .start_behind_v_n(&mut v, &mut v_safe, p, &mut r)
                    .map_err(at)?;
                report.halvings += halvings;
                norms
            }
            Err(e) => return Err(at(e)),
        };
        let mut v_new = vec![0.0; n];
        let mut previous_change = f64::INFINITY;
        let mut refresh = p.full_newton || !self.has_iteration_matrix(p);
        for _ in 0..p.max_iter {
            if refresh {
                self.refresh_iteration_matrix(&v, p).map_err(at)?;
                report.refactorisations += 1;
            }
            self.free_velocity(&v, &r, &mut v_new).map_err(at)?;
            let (new_norms, halvings) = self.backtrack(&v, &mut v_new, p, &mut r).map_err(at)?;
            report.halvings += halvings;
            report.iterations += 1;
            let change = max_abs_difference(&v_new, &v);
            let dv_scaled = change / max_abs(&v_new).max(p.v_ref);
            let r_scaled = new_norms.residual / new_norms.scale(p.f_ref);
            report.velocity_changes.push(dv_scaled);
            report.residuals.push(r_scaled);
            std::mem::swap(&mut v, &mut v_new);
            norms = new_norms;
            let converged = change <= p.tol_v * max_abs(&v).max(p.v_ref)
                && norms.residual <= p.tol_r * norms.scale(p.f_ref);
            if converged {
                self.accept_step(&v, p).map_err(at)?;
                return Ok(report);
            }
            refresh = p.full_newton || change > p.refresh_ratio * previous_change;
            previous_change = change;
        }
        Err(GrancdError::NewtonNotConverged {
            step: Some(step),
            iterations: report.iterations,
            residual: norms.residual / norms.scale(p.f_ref),
        })
    }

    /// Kinetic + elastic energy of the current state (no external work term).
    pub fn total_energy(&self) -> Result<f64> {
        Ok(self.body.kinetic_energy(self.body.v()) + self.body.elastic_energy(self.body.q())?)
    }
}
