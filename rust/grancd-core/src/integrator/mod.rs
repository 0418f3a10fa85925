//! Moreau–Jean contact dynamics of many deformable particles between rigid walls
//! (docs/method.md#theta-method).
//!
//! One step is a pipeline, each stage timed and counted in a [`StepReport`]:
//! detection (broad + narrow phase on `q_n + (1 − θ) h v_n`) → Newton loop { bulk residual and
//! iteration-matrix refresh → free velocity → NLGS on the condensed compliance → velocity update }
//! → acceptance (positions, warm start, walls). Particles never share degrees of freedom, so every
//! bulk stage runs in parallel over particles; the contact solver couples them.
//!
//! A step that fails (inverted element after backtracking, Newton or NLGS without convergence, a
//! failed factorisation, a free velocity blow-up) leaves the state at t_n untouched and is retried
//! with half the time step, down to `dt · dt_min_factor`; after `dt_regrow_after` good steps the
//! step grows back by `dt_regrow_factor`.

mod checkpoint;
mod params;
mod particle;
mod regrow;
mod report;
pub mod schema;
mod step;
mod table;

pub use checkpoint::{Checkpoint, CHECKPOINT_FORMAT, WALL_COLUMNS, WARM_KEY_COLUMNS};
pub use params::{ContactParams, Predictor, RegrowPolicy, SolverParams};
pub use particle::{fitted_increment_factor, RefreshState, VelocityIncrements};
pub use regrow::Backoff;
pub use report::{
    EnergyBalance, IntervalCounters, NewtonIteration, RunCounters, StepReport, WallForce,
};
pub use schema::{
    find_spec, param_spec, params_from_values, unknown_key, CountBound, ParamKind, ParamSection,
    ParamSpec, ParamValue, CONTACT_PARAMS, SOLVER_PARAMS,
};
pub use table::{ContactStatus, ContactTable};

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::contact::{check_friction, Contact, ContactKey, Detector, Wall, WarmStart};
use crate::error::{GrancdError, Result};
use crate::fem::{Body, ThetaParams};
use crate::solver::{LocalStatus, NlgsSolver};
use particle::Particle;

/// A box of deformable particles with rigid walls, advanced by Moreau–Jean steps.
pub struct ContactSystem {
    params: SolverParams,
    particles: Vec<Particle>,
    /// `G_p` of every particle (0 × 0 until the particle first touches something).
    compliances: Vec<DMatrix<f64>>,
    walls: Vec<Wall>,
    friction: f64,
    alert_distance: f64,
    /// Nodal force scale E·ℓ (N/m) with ℓ the shortest boundary segment: the Newton residual
    /// test is relative to max(h‖f_int‖, ‖M Δv‖, 1e-3·h·E·ℓ), so that a body at rest, whose
    /// forces are round-off, is converged.
    force_scale: f64,
    /// Largest penetration increase a step may create (m; 0 = no guard).
    penetration_limit: f64,
    detector: Detector,
    /// Detection of the end-of-step geometry (penetration measure), apart from the step's own.
    end_detector: Detector,
    solver: NlgsSolver,
    warm: WarmStart,
    /// Contacts, impulses and statuses of the last accepted step.
    contacts: Vec<Contact>,
    impulses: Vec<[f64; 2]>,
    statuses: Vec<LocalStatus>,
    time: f64,
    step: u64,
    h: f64,
    good_steps_since_cut: u64,
    /// Inside an interval of the backoff policy: the size it was first tried at (0 outside
    /// one); and the policy's learnt state.
    interval_start: f64,
    backoff: Backoff,
    last_report: StepReport,
    totals: RunCounters,
    interval: IntervalCounters,
    scratch: step::StepScratch,
}

/// A clock a system can run from: a finite time and a finite, positive step.
fn check_clock(time: f64, dt: f64) -> Result<()> {
    if time.is_finite() && dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(GrancdError::InvalidInput(format!(
            "clock time {time}, dt {dt}: must be finite with dt > 0"
        )))
    }
}

impl ContactSystem {
    /// A simulation of `bodies` (their current positions and velocities are the initial state)
    /// inside `walls`, with Coulomb coefficient `friction` between particles.
    pub fn new(
        bodies: Vec<Body>,
        walls: Vec<Wall>,
        friction: f64,
        params: SolverParams,
    ) -> Result<Self> {
        params.validate()?;
        check_friction("contact.friction", friction)?;
        if bodies.is_empty() {
            return Err(GrancdError::InvalidInput(
                "a contact system needs at least one particle".into(),
            ));
        }
        for (i, w) in walls.iter().enumerate() {
            w.validate(i)?;
        }
        let shortest = shortest_boundary_segment(&bodies);
        let alert_distance = if params.alert_distance > 0.0 {
            params.alert_distance
        } else {
            0.25 * shortest
        };
        let stiffest = bodies
            .iter()
            .map(|b| b.material().youngs_modulus())
            .fold(0.0, f64::max);
        let force_scale = stiffest * shortest;
        let penetration_limit = params.penetration_guard * shortest;
        let mut particles = bodies
            .into_iter()
            .map(Particle::new)
            .collect::<Result<Vec<_>>>()?;
        for (p, part) in particles.iter_mut().enumerate() {
            part.stepper
                .set_gravity(params.gravity)
                .map_err(|e| e.in_particle(p))?;
        }
        let n = particles.len();
        Ok(ContactSystem {
            solver: NlgsSolver::new(params.nlgs.clone())?,
            h: params.dt,
            params,
            particles,
            compliances: vec![DMatrix::zeros(0, 0); n],
            walls,
            friction,
            alert_distance,
            force_scale,
            penetration_limit,
            detector: Detector::new(),
            end_detector: Detector::new(),
            warm: WarmStart::new(),
            contacts: Vec::new(),
            impulses: Vec::new(),
            statuses: Vec::new(),
            time: 0.0,
            step: 0,
            good_steps_since_cut: 0,
            interval_start: 0.0,
            backoff: Backoff::default(),
            last_report: StepReport::default(),
            totals: RunCounters::default(),
            interval: IntervalCounters::default(),
            scratch: step::StepScratch::default(),
        })
    }

    pub fn params(&self) -> &SolverParams {
        &self.params
    }
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Number of accepted steps.
    pub fn step_count(&self) -> u64 {
        self.step
    }
    /// Current (possibly reduced) time step.
    pub fn current_dt(&self) -> f64 {
        self.h
    }
    pub fn alert_distance(&self) -> f64 {
        self.alert_distance
    }
    pub fn n_particles(&self) -> usize {
        self.particles.len()
    }
    pub fn body(&self, p: usize) -> Option<&Body> {
        self.particles.get(p).map(|part| part.stepper.body())
    }
    pub fn bodies(&self) -> impl Iterator<Item = &Body> {
        self.particles.iter().map(|p| p.stepper.body())
    }
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }
    /// Contacts of the last accepted step, with their impulses `(P_t, P_n)` over the step and
    /// the final status of their local law.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }
    pub fn impulses(&self) -> &[[f64; 2]] {
        &self.impulses
    }
    pub fn statuses(&self) -> &[LocalStatus] {
        &self.statuses
    }
    pub fn last_report(&self) -> &StepReport {
        &self.last_report
    }
    pub fn totals(&self) -> &RunCounters {
        &self.totals
    }
    /// The counters of the steps since the last call (or since the simulation was created or
    /// restored), and start a new interval.
    pub fn take_interval(&mut self) -> IntervalCounters {
        std::mem::take(&mut self.interval)
    }

    /// Replace the state of particle `p` (positions and velocities at the current time).
    pub fn set_particle_state(&mut self, p: usize, q: &[f64], v: &[f64]) -> Result<()> {
        let part = self
            .particles
            .get_mut(p)
            .ok_or_else(|| GrancdError::InvalidInput(format!("no particle {p}")))?;
        part.stepper.set_state(q, v).map_err(|e| e.in_particle(p))?;
        part.forget_deformation_reference();
        self.scratch.previous_end_valid = false;
        Ok(())
    }

    /// Change the velocity of wall `w` (m/s).
    pub fn set_wall_velocity(&mut self, w: usize, velocity: [f64; 2]) -> Result<()> {
        if !velocity.iter().all(|x| x.is_finite()) {
            return Err(GrancdError::invalid_parameter(
                "wall_velocity",
                format!("{velocity:?}"),
                "finite",
            ));
        }
        let wall = self
            .walls
            .get_mut(w)
            .ok_or_else(|| GrancdError::InvalidInput(format!("no wall {w}")))?;
        wall.velocity = velocity;
        Ok(())
    }

    /// Restore the clock (for resuming from a checkpoint): time, accepted steps, current step.
    pub fn set_clock(&mut self, time: f64, step: u64, dt: f64) -> Result<()> {
        check_clock(time, dt)?;
        self.time = time;
        self.step = step;
        self.h = dt.min(self.params.dt);
        Ok(())
    }

    /// Move wall `w` to `point` with `velocity` (resume from a checkpoint); both are checked
    /// before either changes.
    pub fn set_wall(&mut self, w: usize, point: [f64; 2], velocity: [f64; 2]) -> Result<()> {
        if !point.iter().chain(&velocity).all(|x| x.is_finite()) {
            return Err(GrancdError::invalid_parameter(
                "wall point and velocity",
                format!("{point:?}, {velocity:?}"),
                "finite",
            ));
        }
        let wall = self
            .walls
            .get_mut(w)
            .ok_or_else(|| GrancdError::InvalidInput(format!("no wall {w}")))?;
        wall.point = point;
        wall.velocity = velocity;
        self.scratch.previous_end_valid = false;
        Ok(())
    }

    /// Advance `n` steps: `n` intervals of `dt` when `dt_regrow_after = 0` or under the backoff
    /// policy (each one step, or sub-steps), else `n` accepted steps of the current size.
    pub fn advance(&mut self, n: u64) -> Result<()> {
        // Run the steps on a worker of the thread pool: the parallel stages then split work
        // inside the pool instead of each waking it from outside (which costs a cross-thread
        // hand-off per stage and, now and then, a job-queue allocation).
        rayon::scope(|_| {
            for _ in 0..n {
                if self.whole_intervals() {
                    self.advance_interval()?;
                } else {
                    self.step_once(None)?;
                }
            }
            Ok(())
        })
    }

    /// `advance` covers whole intervals of dt.
    fn whole_intervals(&self) -> bool {
        self.params.dt_regrow_after == 0 || self.params.dt_regrow == RegrowPolicy::Backoff
    }

    /// One interval of `dt`, first tried at dt (or, under the backoff policy, at the start size
    /// the state carries in `h`): after a rejection the remaining part is covered by the largest
    /// step that fits it (halved again when rejected). The sizes are dyadic fractions of dt, so
    /// the covered sum is exact and the interval ends on the dt grid.
    fn advance_interval(&mut self) -> Result<()> {
        let dt = self.params.dt;
        let backoff = self.params.dt_regrow == RegrowPolicy::Backoff;
        if !(backoff && self.h > 0.0 && self.h <= dt) {
            self.h = dt;
        }
        if backoff {
            self.interval_start = self.h;
        }
        let rejections_before = self.totals.rejections;
        let mut covered = 0.0;
        let result = loop {
            let remaining = dt - covered;
            if remaining <= 0.0 {
                break Ok(());
            }
            self.h = self.h.min(remaining);
            match self.step_once(None) {
                Ok(report) => covered += report.dt,
                Err(e) => break Err(e),
            }
        };
        self.h = if backoff {
            let cut = self.totals.rejections > rejections_before;
            let h_min = dt * self.params.dt_min_factor;
            let limits = (dt, h_min, self.params.dt_regrow_after);
            let start = std::mem::take(&mut self.interval_start);
            match result {
                Ok(()) => {
                    self.backoff
                        .next_start(cut, start, &mut self.good_steps_since_cut, limits)
                }
                // the state stays the interval's start (a failed interval is not resumed)
                Err(_) => start,
            }
        } else {
            dt
        };
        result
    }

    /// Advance until `time` is reached exactly (the last step is shortened to land on it), or
    /// `max_steps` steps were taken. Returns the number of steps taken.
    pub fn advance_to(&mut self, time: f64, max_steps: u64) -> Result<u64> {
        let mut taken = 0;
        while self.time < time * (1.0 - 1e-14) && taken < max_steps {
            self.step_once(Some(time))?;
            taken += 1;
        }
        Ok(taken)
    }

    /// One accepted step (with step-size control). `land_on` shortens the step so that the
    /// clock does not pass that time.
    pub fn step_once(&mut self, land_on: Option<f64>) -> Result<&StepReport> {
        let mut rejections = 0u32;
        let mut last_reason = None;
        let h_min = self.params.dt * self.params.dt_min_factor;
        // true once the smallest step inverted an element: its last try starts behind v_n
        let mut rescue = false;
        loop {
            let mut h = self.h;
            if let Some(t_end) = land_on {
                let remaining = t_end - self.time;
                if remaining < h * (1.0 + 1e-9) {
                    h = remaining;
                }
            }
            match self.try_step(h, self.params.reversed_start || rescue) {
                Ok(mut report) => {
                    report.rejections = rejections;
                    report.last_rejection = last_reason;
                    report.rescued = rescue;
                    self.regrow_after_good_step();
                    self.totals.add(&report);
                    self.interval.add(&report);
                    self.last_report = report;
                    return Ok(&self.last_report);
                }
                // Halve, and try the smallest step itself before giving up. There an inverted
                // element gets one more try from behind v_n (a ringing node's v_n overshoots
                // even at the smallest step, while the step's solution turns back): only where
                // the run would otherwise end, so no run that went on changes.
                Err(e) => match RejectionCause::of(&e) {
                    Some(cause) if self.h > h_min * (1.0 + 1e-12) => {
                        self.count_rejection(cause, &e, &mut rejections, &mut last_reason);
                        self.h = (self.h * 0.5).max(h_min);
                        self.good_steps_since_cut = 0;
                    }
                    Some(cause @ RejectionCause::ElementInverted)
                        if !self.params.reversed_start && !rescue =>
                    {
                        self.count_rejection(cause, &e, &mut rejections, &mut last_reason);
                        rescue = true;
                    }
                    _ => return Err(e.at_step(self.step)),
                },
            }
        }
    }

    /// The size of the step after an accepted one.
    fn regrow_after_good_step(&mut self) {
        if self.interval_start > 0.0 {
            // inside a backoff interval: the next sub-step tries the interval's start size
            // again (`good_steps_since_cut` counts clean intervals there)
            self.h = self.interval_start;
            return;
        }
        self.good_steps_since_cut += 1;
        if self.params.dt_regrow_after == 0 {
            // the step that follows a cut one tries dt again
            self.h = self.params.dt;
        } else if self.h < self.params.dt
            && self.good_steps_since_cut >= self.params.dt_regrow_after
        {
            self.h = (self.h * self.params.dt_regrow_factor).min(self.params.dt);
            self.good_steps_since_cut = 0;
        }
    }

    fn count_rejection(
        &mut self,
        cause: RejectionCause,
        e: &GrancdError,
        rejections: &mut u32,
        last_reason: &mut Option<String>,
    ) {
        *rejections += 1;
        self.totals.rejections += 1;
        self.totals.rejections_by_cause[cause as usize] += 1;
        *last_reason = Some(e.to_string());
    }

    fn theta_params(&self, h: f64) -> ThetaParams {
        let p = &self.params;
        let wall_speed = self
            .walls
            .iter()
            .map(|w| w.velocity[0].hypot(w.velocity[1]))
            .fold(0.0, f64::max);
        let v_ref = if p.newton_v_ref > 0.0 {
            p.newton_v_ref
        } else if wall_speed > 0.0 {
            wall_speed
        } else {
            1e-3
        };
        ThetaParams {
            h,
            theta: p.theta,
            tol_v: p.newton_tol_v,
            tol_r: p.newton_tol_r,
            max_iter: p.newton_max_iter,
            j_min: p.j_min,
            full_newton: p.full_newton,
            v_ref,
            f_ref: 1e-3 * h * self.force_scale,
            max_halvings: 5,
            refresh_ratio: p.refresh_contraction,
        }
    }

    /// Everything a resumed run needs to continue exactly as this one would.
    pub fn state(&self) -> SystemState {
        SystemState {
            particles: self.particle_states(),
            warm_start: self.warm.entries(),
            walls: self.walls.clone(),
            time: self.time,
            step: self.step,
            dt: self.h,
            good_steps_since_cut: self.good_steps_since_cut,
            backoff: self.backoff,
        }
    }

    fn particle_states(&self) -> Vec<ParticleState> {
        self.particles
            .iter()
            .map(|p| ParticleState {
                positions: p.stepper.body().q().to_vec(),
                velocities: p.stepper.body().v().to_vec(),
                refresh: p.refresh_state.clone(),
                increments: p.increments.to_flat(),
            })
            .collect()
    }

    /// Continue from a state returned by [`ContactSystem::state`] of a system built from the
    /// same bodies, walls and parameters: positions, velocities, the iteration matrices (refactorised
    /// where they were assembled), warm-start impulses, walls and clock. A state that is
    /// refused (a particle's positions invert an element, a clock or wall is not finite, …)
    /// leaves the system as it was.
    pub fn restore(&mut self, state: &SystemState) -> Result<()> {
        if state.particles.len() != self.particles.len() || state.walls.len() != self.walls.len() {
            return Err(GrancdError::InvalidInput(format!(
                "checkpoint has {} particles and {} walls, the system {} and {}",
                state.particles.len(),
                state.walls.len(),
                self.particles.len(),
                self.walls.len()
            )));
        }
        check_clock(state.time, state.dt)?;
        if let Some(w) = state.walls.iter().find(|w| {
            !w.point
                .iter()
                .chain(&w.normal)
                .chain(&w.velocity)
                .all(|x| x.is_finite())
        }) {
            return Err(GrancdError::InvalidInput(format!(
                "checkpoint wall {:?} is not finite",
                (w.point, w.normal, w.velocity)
            )));
        }
        // a particle's own state can only be checked by setting it; if one is refused, the
        // particles go back to the states they had, so a refused checkpoint changes nothing
        let before = self.particle_states();
        if let Err(e) = self.restore_particles(&state.particles) {
            return match self.restore_particles(&before) {
                Ok(()) => Err(e),
                Err(back) => Err(GrancdError::InvalidInput(format!(
                    "{e}; setting the particles back failed too ({back}): build a new system"
                ))),
            };
        }
        self.warm.set_entries(state.warm_start.iter().copied());
        self.walls = state.walls.clone();
        self.scratch.previous_end_valid = false;
        self.time = state.time;
        self.step = state.step;
        self.h = state.dt;
        self.good_steps_since_cut = state.good_steps_since_cut;
        self.backoff = state.backoff;
        self.interval_start = 0.0;
        self.interval = IntervalCounters::default();
        self.contacts.clear();
        self.impulses.clear();
        self.statuses.clear();
        Ok(())
    }

    /// Set every particle to its state in `states` (one per particle), the iteration
    /// matrices refactorised where they were assembled; the error names the first particle
    /// refused.
    fn restore_particles(&mut self, states: &[ParticleState]) -> Result<()> {
        let j_min = self.params.j_min;
        let results: Vec<Result<()>> = self
            .particles
            .par_iter_mut()
            .zip(states.par_iter())
            .map(|(part, ps)| {
                part.stepper.set_state(&ps.positions, &ps.velocities)?;
                part.reset_refresh();
                if let Some(r) = &ps.refresh {
                    part.refresh_at(r.clone(), j_min)?;
                }
                part.increments =
                    VelocityIncrements::from_flat(&ps.increments, ps.velocities.len())?;
                Ok(())
            })
            .collect();
        for (p, r) in results.into_iter().enumerate() {
            r.map_err(|e| e.in_particle(p))?;
        }
        Ok(())
    }

    /// Σ_p of the deformed particle areas (m² per unit thickness).
    pub fn total_particle_area(&self) -> Result<f64> {
        self.particles
            .iter()
            .map(|p| p.stepper.body().deformed_area(p.stepper.body().q()))
            .sum()
    }

    /// Kinetic and elastic energy of the current state.
    pub fn energies(&self) -> Result<(f64, f64)> {
        let mut kinetic = 0.0;
        let mut elastic = 0.0;
        for p in &self.particles {
            let b = p.stepper.body();
            kinetic += b.kinetic_energy(b.v());
            elastic += b.elastic_energy(b.q())?;
        }
        Ok((kinetic, elastic))
    }
}

/// State of one particle in a checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleState {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub refresh: Option<RefreshState>,
    /// The last accepted velocity increments, newest first (0, 1 or 2 vectors of the body's
    /// DOFs, concatenated), for the adaptive predictor.
    pub increments: Vec<f64>,
}

/// A complete checkpoint of a [`ContactSystem`] (plain data; the Python side stores it).
#[derive(Debug, Clone, PartialEq)]
pub struct SystemState {
    pub particles: Vec<ParticleState>,
    pub warm_start: Vec<(ContactKey, [f64; 2])>,
    pub walls: Vec<Wall>,
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    pub good_steps_since_cut: u64,
    /// The backoff policy's learnt wait (default for checkpoints written before it existed).
    pub backoff: Backoff,
}

/// The failures that cut a step (the others end the run), as they are counted in
/// [`RunCounters::rejections_by_cause`] (indexed by `cause as usize`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RejectionCause {
    ElementInverted,
    FactorisationFailed,
    NewtonNotConverged,
    ContactNotConverged,
    VelocityBlowUp,
    PenetrationCreated,
    CompliancePoorlyConditioned,
}

impl RejectionCause {
    pub const COUNT: usize = 7;
    pub const ALL: [RejectionCause; Self::COUNT] = [
        Self::ElementInverted,
        Self::FactorisationFailed,
        Self::NewtonNotConverged,
        Self::ContactNotConverged,
        Self::VelocityBlowUp,
        Self::PenetrationCreated,
        Self::CompliancePoorlyConditioned,
    ];

    /// The cause of a failure that cuts the step; `None` for one that ends the run.
    pub fn of(e: &GrancdError) -> Option<Self> {
        Some(match e {
            GrancdError::ElementInverted { .. } => Self::ElementInverted,
            GrancdError::FactorisationFailed { .. } => Self::FactorisationFailed,
            GrancdError::NewtonNotConverged { .. } => Self::NewtonNotConverged,
            GrancdError::ContactNotConverged { .. } => Self::ContactNotConverged,
            GrancdError::VelocityBlowUp { .. } => Self::VelocityBlowUp,
            GrancdError::PenetrationCreated { .. } => Self::PenetrationCreated,
            GrancdError::CompliancePoorlyConditioned { .. } => Self::CompliancePoorlyConditioned,
            _ => return None,
        })
    }

    /// Snake-case name, as in `totals()` keys (`rejected_<name>`).
    pub fn name(self) -> &'static str {
        match self {
            Self::ElementInverted => "element_inverted",
            Self::FactorisationFailed => "factorisation_failed",
            Self::NewtonNotConverged => "newton_not_converged",
            Self::ContactNotConverged => "contact_not_converged",
            Self::VelocityBlowUp => "velocity_blow_up",
            Self::PenetrationCreated => "penetration_created",
            Self::CompliancePoorlyConditioned => "compliance_poorly_conditioned",
        }
    }
}

fn shortest_boundary_segment(bodies: &[Body]) -> f64 {
    bodies
        .iter()
        .flat_map(|b| {
            let q = b.q();
            let bd = b.boundary();
            (0..bd.len()).map(move |k| {
                let (i, j) = (bd[k], bd[(k + 1) % bd.len()]);
                (q[2 * i] - q[2 * j]).hypot(q[2 * i + 1] - q[2 * j + 1])
            })
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejection_causes_index_their_counters_and_have_distinct_names() {
        for (i, cause) in RejectionCause::ALL.iter().enumerate() {
            assert_eq!(*cause as usize, i);
        }
        let mut names: Vec<_> = RejectionCause::ALL.iter().map(|c| c.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), RejectionCause::COUNT);
        let trip = GrancdError::PenetrationCreated {
            step: None,
            contact: String::new(),
            increase: 1e-6,
            depth: 1e-6,
            predicted_depth: f64::NAN,
            limit: 1e-7,
        };
        assert_eq!(
            RejectionCause::of(&trip),
            Some(RejectionCause::PenetrationCreated)
        );
        assert_eq!(
            RejectionCause::of(&GrancdError::InvalidInput("x".into())),
            None
        );
    }
}
