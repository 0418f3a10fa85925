//! One particle of the integrator: its θ-stepper, the Newton iterate and every per-particle
//! scratch buffer of a step, and the rule that decides when its iteration matrix is refreshed.

use nalgebra::{DMatrix, Matrix2};

use super::Predictor;
use crate::error::{GrancdError, Result};
use crate::fem::{Body, BodyStepper, ResidualNorms, StepEnergy, ThetaParams};
use crate::numeric::{above, max_abs, max_abs_difference};

/// Where a particle's iteration matrix was assembled: positions, (h, θ), and the step.
#[derive(Debug, Clone, PartialEq)]
pub struct RefreshState {
    pub positions: Vec<f64>,
    pub h: f64,
    pub theta: f64,
    pub step: u64,
}

/// Convergence measures of one particle after a Newton update.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct UpdateMeasures {
    /// ‖v_{k+1} − v_k‖∞ over max(‖v_{k+1}‖∞, v_ref).
    pub scaled_change: f64,
    /// ‖R(v_{k+1}) − Bᵀ R_p‖∞ over the residual scale.
    pub scaled_residual: f64,
    pub halvings: usize,
}

#[derive(Debug, Clone)]
pub(super) struct Particle {
    pub stepper: BodyStepper,
    /// Deformation gradients when the iteration matrix was last refreshed.
    f_at_refresh: Vec<Matrix2<f64>>,
    refreshed_at_step: u64,
    /// Where and with which (h, θ) the current iteration matrix was assembled (checkpoints store
    /// it so that a resumed run refactorises the same matrix).
    pub refresh_state: Option<RefreshState>,
    /// The boundary compliance G_p matches the current factor.
    pub compliance_valid: bool,
    /// How many times G_p was written into the particle's compliance slot (never reset): the
    /// contact solver's stamp of that slot, by which a rebuild keeps what it derived from an
    /// unchanged G_p.
    pub compliance_writes: u64,
    /// Some contact of this step touches the particle.
    pub touching: bool,
    /// Newton iterate, next iterate, residual R(v) and free velocity.
    pub v: Vec<f64>,
    v_next: Vec<f64>,
    r: Vec<f64>,
    pub v_free: Vec<f64>,
    /// Scratch: R(v) − Bᵀ R_p for the residual test, positions for refresh decisions.
    r_contact: Vec<f64>,
    q: Vec<f64>,
    /// Boundary velocity (2 n_b): of v_free during the contact solve, of v at acceptance.
    pub boundary_velocity: Vec<f64>,
    /// Boundary velocity of v_n at acceptance (the contacts' velocity jump over the step).
    pub boundary_velocity_start: Vec<f64>,
    /// Elastic energy at the accepted state (`None` after the state was set from outside).
    elastic_energy: Option<f64>,
    /// Energy terms of the last accepted step, and its elastic energy change.
    pub energy: StepEnergy,
    pub elastic_change: f64,
    /// Boundary impulse vector R_p = Σ_α H_αpᵀ P_α of the current contact solution.
    pub boundary_impulse: Vec<f64>,
    /// Detection configuration q_n + (1 − θ) h v_n, as boundary points.
    pub boundary_points: Vec<[f64; 2]>,
    pub measures: UpdateMeasures,
    /// ‖Δv‖∞ of the previous Newton update of this step (contraction test).
    previous_change: f64,
    /// Refresh before the next Newton iteration (the particle did not contract).
    pub refresh_next: bool,
    /// Error of the last parallel stage, collected in particle order (deterministic reporting).
    pub error: Option<GrancdError>,
    /// Which of this particle's stage outcomes happened (for the step counters).
    pub refreshed: bool,
    pub compliance_updated: bool,
    pub shifted: bool,
    /// The last accepted velocity increments, newest first (at most two; checkpoints keep
    /// them, so that a resumed run predicts as the uninterrupted one).
    pub increments: VelocityIncrements,
    /// This step's Newton loop started behind v_n (`SolverParams::reversed_start`).
    pub started_reversed: bool,
}

/// The last two accepted increments d_n = v_n − v_{n−1} and d_{n−1} of one particle.
#[derive(Debug, Clone, Default)]
pub struct VelocityIncrements {
    last: Vec<f64>,
    before: Vec<f64>,
    known: usize,
}

impl VelocityIncrements {
    /// Record the increment of an accepted step from `v_start` to `v_end`.
    fn push(&mut self, v_end: &[f64], v_start: &[f64]) {
        std::mem::swap(&mut self.last, &mut self.before);
        self.last.clear();
        self.last
            .extend(v_end.iter().zip(v_start).map(|(a, b)| a - b));
        self.known = (self.known + 1).min(2);
    }

    pub fn clear(&mut self) {
        self.known = 0;
    }

    /// The known increments, newest first, concatenated (0, 1 or 2 vectors).
    pub fn to_flat(&self) -> Vec<f64> {
        let mut out = Vec::new();
        if self.known >= 1 {
            out.extend_from_slice(&self.last);
        }
        if self.known >= 2 {
            out.extend_from_slice(&self.before);
        }
        out
    }

    /// From [`Self::to_flat`] of a body with `n` DOFs.
    pub fn from_flat(flat: &[f64], n: usize) -> Result<Self> {
        if n == 0 || flat.len() % n != 0 || flat.len() > 2 * n {
            return Err(GrancdError::InvalidInput(format!(
                "checkpoint is corrupt: {} velocity-increment entries for a body of {n} DOFs \
                 (allowed: 0, {n} or {})",
                flat.len(),
                2 * n
            )));
        }
        let known = flat.len() / n;
        let part = |k: usize| {
            if k < known {
                flat[k * n..(k + 1) * n].to_vec()
            } else {
                Vec::new()
            }
        };
        Ok(VelocityIncrements {
            last: part(0),
            before: part(1),
            known,
        })
    }

    /// α of [`Predictor::Adaptive`], once two increments are known.
    fn factor(&self) -> Option<f64> {
        (self.known == 2).then(|| fitted_increment_factor(&self.last, &self.before))
    }
}

/// α = d_n·d_{n−1} / |d_{n−1}|² clipped to [−1, 1] (0 when d_{n−1} vanishes): −1 continues a
/// period-2 oscillation, +1 a constant trend.
pub fn fitted_increment_factor(last: &[f64], before: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (a, b) in last.iter().zip(before) {
        num += a * b;
        den += b * b;
    }
    if den > 0.0 {
        (num / den).clamp(-1.0, 1.0)
    } else {
        0.0
    }
}

impl Particle {
    pub fn new(body: Body) -> Result<Self> {
        let n = body.n_dofs();
        let nb = body.boundary().len();
        Ok(Particle {
            stepper: BodyStepper::new(body)?,
            f_at_refresh: Vec::new(),
            refreshed_at_step: 0,
            refresh_state: None,
            compliance_valid: false,
            touching: false,
            v: vec![0.0; n],
            v_next: vec![0.0; n],
            r: vec![0.0; n],
            v_free: vec![0.0; n],
            r_contact: vec![0.0; n],
            q: vec![0.0; n],
            boundary_velocity: vec![0.0; 2 * nb],
            boundary_velocity_start: vec![0.0; 2 * nb],
            elastic_energy: None,
            energy: StepEnergy::default(),
            elastic_change: 0.0,
            boundary_impulse: vec![0.0; 2 * nb],
            boundary_points: vec![[0.0; 2]; nb],
            measures: UpdateMeasures::default(),
            previous_change: f64::INFINITY,
            refresh_next: false,
            error: None,
            refreshed: false,
            compliance_updated: false,
            compliance_writes: 0,
            shifted: false,
            increments: VelocityIncrements::default(),
            started_reversed: false,
        })
    }

    /// Forget the refresh history (a checkpoint is being restored).
    pub fn reset_refresh(&mut self) {
        self.elastic_energy = None;
        self.f_at_refresh.clear();
        self.refresh_state = None;
        self.compliance_valid = false;
        self.increments.clear();
    }

    /// The state was set from outside: the deformation reference no longer applies, so a
    /// touching particle is refreshed at its next step.
    pub fn forget_deformation_reference(&mut self) {
        self.elastic_energy = None;
        self.f_at_refresh.clear();
        self.increments.clear();
    }

    /// Boundary points of the detection configuration q_n + (1 − θ) h v_n.
    pub fn prepare_detection(&mut self, tp: &ThetaParams) {
        self.stepper.detection_configuration_into(tp, &mut self.q);
        gather_points(
            self.stepper.body().boundary(),
            &self.q,
            &mut self.boundary_points,
        );
    }

    /// Start the Newton loop at the predictor v⁰ (see [`Predictor`]): R(v⁰). An extrapolated
    /// v⁰ that would invert an element is replaced by v_n: the predictor is only a starting
    /// point, and v_n is the one the step is known to start from. If v_n inverts one too, the
    /// step is cut, or with `reversed_start` the loop starts behind v_n
    /// (`BodyStepper::start_behind_v_n`; `started_reversed` says so).
    pub fn predict(
        &mut self,
        tp: &ThetaParams,
        predictor: Predictor,
        reversed_start: bool,
    ) -> Result<()> {
        self.previous_change = f64::INFINITY;
        self.refresh_next = false;
        self.started_reversed = false;
        self.v.copy_from_slice(self.stepper.body().v());
        let alpha = match predictor {
            Predictor::Constant => None,
            Predictor::Adaptive => self.increments.factor(),
        };
        if let Some(alpha) = alpha {
            for (v, d) in self.v.iter_mut().zip(&self.increments.last) {
                *v += alpha * d;
            }
            match self.stepper.residual(&self.v, tp, &mut self.r) {
                Err(GrancdError::ElementInverted { .. }) => {
                    self.v.copy_from_slice(self.stepper.body().v());
                }
                other => return other.map(|_| ()),
            }
        }
        match self.stepper.residual(&self.v, tp, &mut self.r) {
            Err(GrancdError::ElementInverted { .. }) if reversed_start => {
                self.started_reversed = true;
                self.stepper
                    .start_behind_v_n(&mut self.v, &mut self.v_next, tp, &mut self.r)
                    .map(|_| ())
            }
            other => other.map(|_| ()),
        }
    }

    /// Refresh the iteration matrix if `policy` says it is stale, then bring G_p up to date for
    /// a touching particle (written into `compliance`).
    pub fn refresh_if_stale(
        &mut self,
        policy: &RefreshPolicy,
        tp: &ThetaParams,
        compliance: &mut DMatrix<f64>,
    ) -> Result<()> {
        let shifted_before = self.stepper.softened_factorisations();
        self.refreshed = false;
        self.compliance_updated = false;
        if policy.needs_refresh(self, tp)? {
            self.refresh(tp, policy.step)?;
            self.refreshed = true;
        }
        self.shifted = self.stepper.softened_factorisations() > shifted_before;
        if self.touching && !self.compliance_valid {
            // counted before the write: a write that fails part-way has still changed the slot
            self.compliance_writes += 1;
            self.stepper.boundary_compliance_into(compliance)?;
            self.compliance_valid = true;
            self.compliance_updated = true;
        }
        Ok(())
    }

    fn refresh(&mut self, tp: &ThetaParams, step: u64) -> Result<()> {
        self.stepper.positions_for(&self.v, tp, &mut self.q);
        // reuse the previous state's position buffer: a refresh must not allocate
        let mut state = self.refresh_state.take().unwrap_or(RefreshState {
            positions: Vec::new(),
            h: tp.h,
            theta: tp.theta,
            step,
        });
        state.positions.clear();
        state.positions.extend_from_slice(&self.q);
        state.h = tp.h;
        state.theta = tp.theta;
        state.step = step;
        self.refresh_at(state, tp.j_min)
    }

    /// Assemble and factorise the iteration matrix where `state` says (also used on restore).
    pub fn refresh_at(&mut self, state: RefreshState, j_min: f64) -> Result<()> {
        self.compliance_valid = false;
        self.stepper
            .refresh_iteration_matrix_at(&state.positions, state.h, state.theta, j_min)?;
        self.stepper
            .body()
            .deformation_gradients_into(&state.positions, &mut self.f_at_refresh)?;
        self.refreshed_at_step = state.step;
        self.refresh_state = Some(state);
        Ok(())
    }

    /// Free velocity v_free = v − A⁻¹ R(v), and its boundary values for a touching particle.
    pub fn free_velocity(&mut self) -> Result<()> {
        self.stepper
            .free_velocity(&self.v, &self.r, &mut self.v_free)?;
        if self.touching {
            gather_boundary(
                self.stepper.body().boundary(),
                &self.v_free,
                &mut self.boundary_velocity,
            );
        }
        Ok(())
    }

    /// v_{k+1} = v_free + A⁻¹ Bᵀ R_p, backtracked to keep J > J_min; measures convergence and
    /// decides whether the particle's matrix is refreshed before the next iteration.
    pub fn update(&mut self, tp: &ThetaParams, velocity_tol: f64) -> Result<()> {
        self.v_next.copy_from_slice(&self.v_free);
        if self.touching {
            self.stepper
                .apply_boundary_impulse(&self.boundary_impulse, &mut self.v_next)?;
        }
        let (norms, halvings) =
            self.stepper
                .backtrack(&self.v, &mut self.v_next, tp, &mut self.r)?;
        let scaled_residual = self.contact_residual(&norms) / norms.scale(tp.f_ref).max(1e-300);
        let change = max_abs_difference(&self.v_next, &self.v);
        let scaled_change = change / max_abs(&self.v_next).max(tp.v_ref);
        // A particle whose update did not contract, and whose step equation is not yet solved,
        // gets a fresh matrix. Once its residual has converged, what still moves it is the
        // contact solution (solved to its own tolerance in each iteration), which a fresh
        // matrix would not change.
        self.refresh_next = !tp.full_newton
            && change > tp.refresh_ratio * self.previous_change
            && above(scaled_change, velocity_tol)
            && above(scaled_residual, tp.tol_r);
        self.previous_change = change;
        self.measures = UpdateMeasures {
            scaled_change,
            scaled_residual,
            halvings,
        };
        std::mem::swap(&mut self.v, &mut self.v_next);
        Ok(())
    }

    /// ‖R(v) − Bᵀ R_p‖∞: the residual of the step equation with the contact impulses.
    fn contact_residual(&mut self, norms: &ResidualNorms) -> f64 {
        if !self.touching {
            return norms.residual;
        }
        self.r_contact.copy_from_slice(&self.r);
        for (kb, &node) in self.stepper.body().boundary().iter().enumerate() {
            self.r_contact[2 * node] -= self.boundary_impulse[2 * kb];
            self.r_contact[2 * node + 1] -= self.boundary_impulse[2 * kb + 1];
        }
        max_abs(&self.r_contact)
    }

    /// Boundary points of the accepted state q_n.
    pub fn place_boundary_at_start(&mut self) {
        let body = self.stepper.body();
        gather_points(body.boundary(), body.q(), &mut self.boundary_points);
    }

    /// Boundary points of q(v) at the current iterate (the end-of-step geometry), and its
    /// boundary velocity in `boundary_velocity` (which holds the free velocity during the
    /// Newton loop: this is for after it).
    pub fn place_boundary_at_iterate(&mut self, tp: &ThetaParams) {
        self.stepper.positions_for(&self.v, tp, &mut self.q);
        let boundary = self.stepper.body().boundary();
        gather_points(boundary, &self.q, &mut self.boundary_points);
        gather_boundary(boundary, &self.v, &mut self.boundary_velocity);
    }

    /// End the step at the current iterate; the boundary velocity is left in
    /// `boundary_velocity` (for the end-of-step penetration).
    pub fn accept(&mut self, tp: &ThetaParams) -> Result<()> {
        let body = self.stepper.body();
        let w_start = match self.elastic_energy {
            Some(w) => w,
            None => body.elastic_energy(body.q())?,
        };
        gather_boundary(body.boundary(), body.v(), &mut self.boundary_velocity_start);
        gather_boundary(body.boundary(), &self.v, &mut self.boundary_velocity);
        self.energy = self.stepper.step_energy(&self.v, tp)?;
        self.increments.push(&self.v, self.stepper.body().v());
        self.stepper.accept_step(&self.v, tp)?;
        let body = self.stepper.body();
        let w_end = body.elastic_energy(body.q())?;
        self.elastic_change = w_end - w_start;
        self.elastic_energy = Some(w_end);
        Ok(())
    }
}

/// The detection configuration's boundary points (what the detector reads per particle).
impl AsRef<[[f64; 2]]> for Particle {
    fn as_ref(&self) -> &[[f64; 2]] {
        &self.boundary_points
    }
}

/// Boundary points of a nodal position vector (2 n).
fn gather_points(boundary: &[usize], q: &[f64], out: &mut [[f64; 2]]) {
    for (pt, &n) in out.iter_mut().zip(boundary) {
        *pt = [q[2 * n], q[2 * n + 1]];
    }
}

/// Boundary values (2 n_b) of a nodal vector (2 n).
fn gather_boundary(boundary: &[usize], x: &[f64], out: &mut [f64]) {
    for (k, &n) in boundary.iter().enumerate() {
        out[2 * k] = x[2 * n];
        out[2 * k + 1] = x[2 * n + 1];
    }
}

/// When a particle's iteration matrix is refreshed (modified Newton, per particle): when it has
/// none for this (h, θ); at the first iteration of a step when it is `every` steps old or its
/// deformation moved by more than `delta_f` since it was assembled; and after an iteration in
/// which that particle's update did not contract. Free particles (rattlers) follow the same
/// rule: they vibrate freely, and one with a matrix from long ago converged at a tenth per
/// iteration and set the iteration count of the whole packing.
pub(super) struct RefreshPolicy {
    pub first_iteration: bool,
    pub step: u64,
    pub every: u64,
    pub delta_f: f64,
}

impl RefreshPolicy {
    fn needs_refresh(&self, part: &mut Particle, tp: &ThetaParams) -> Result<bool> {
        if tp.full_newton || !part.stepper.has_iteration_matrix(tp) {
            return Ok(true);
        }
        if !self.first_iteration {
            return Ok(part.refresh_next);
        }
        if self.step.saturating_sub(part.refreshed_at_step) >= self.every {
            return Ok(true);
        }
        // measured on the accepted state q_n: the predictor q_n + h v_n of a vibrating particle
        // (whose velocity may reverse within a step) is not a configuration it passes through
        let body = part.stepper.body();
        let moved = body.max_deformation_change(body.q(), &part.f_at_refresh)?;
        // NaN (a broken state) refreshes, and the factorisation then reports it
        Ok(above(moved, self.delta_f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fitted_factor_continues_an_oscillation_or_a_trend() {
        let d = [0.3, -0.1, 0.2];
        let minus: Vec<f64> = d.iter().map(|x| -x).collect();
        let half: Vec<f64> = d.iter().map(|x| 0.5 * x).collect();
        // period 2: v_{n+1} = v_{n−1}
        assert_eq!(fitted_increment_factor(&minus, &d), -1.0);
        // constant trend: the next increment is the last one
        assert_eq!(fitted_increment_factor(&d, &d), 1.0);
        // a decaying trend: the ratio of the increments
        assert!((fitted_increment_factor(&half, &d) - 0.5).abs() < 1e-15);
        // clipped: a growing increment is not extrapolated beyond the last one
        let triple: Vec<f64> = d.iter().map(|x| 3.0 * x).collect();
        assert_eq!(fitted_increment_factor(&triple, &d), 1.0);
        // orthogonal or no history: no extrapolation
        assert_eq!(fitted_increment_factor(&[1.0, 0.0], &[0.0, 1.0]), 0.0);
        assert_eq!(fitted_increment_factor(&[1.0, 0.0], &[0.0, 0.0]), 0.0);
    }

    #[test]
    fn increments_are_kept_newest_first_and_round_trip() {
        let mut inc = VelocityIncrements::default();
        assert_eq!(inc.factor(), None);
        inc.push(&[1.0, 2.0], &[0.0, 0.0]);
        assert_eq!(inc.to_flat(), vec![1.0, 2.0]);
        assert_eq!(inc.factor(), None, "one increment fits no factor");
        inc.push(&[0.0, 0.0], &[1.0, 2.0]);
        assert_eq!(inc.to_flat(), vec![-1.0, -2.0, 1.0, 2.0]);
        assert_eq!(inc.factor(), Some(-1.0));
        let back = VelocityIncrements::from_flat(&inc.to_flat(), 2).unwrap();
        assert_eq!(back.to_flat(), inc.to_flat());
        assert_eq!(back.factor(), Some(-1.0));
        let e = VelocityIncrements::from_flat(&[1.0, 2.0, 3.0], 2)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("3 velocity-increment entries for a body of 2 DOFs"),
            "{e}"
        );
        inc.clear();
        assert!(inc.to_flat().is_empty());
    }
}
