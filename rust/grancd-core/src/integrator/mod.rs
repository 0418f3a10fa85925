//! Moreau–Jean contact dynamics of many deformable particles between rigid walls
//! (ALGORITHMS.md §3–4).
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

mod params;
mod report;

pub use params::SimulationParams;

pub use report::{RunCounters, StepReport, WallForce};

use std::time::Instant;

use nalgebra::{DMatrix, Matrix2};
use rayon::prelude::*;

use crate::contact::{Antagonist, Contact, ContactKey, DetectionParams, Detector, Wall, WarmStart};
use crate::error::{GrancdError, Result};
use crate::fem::{Body, BodyStepper, ResidualNorms, ThetaParams};
use crate::solver::{boundary_impulses, ContactProblem, LocalStatus, NlgsReport, NlgsSolver};

/// One particle: its θ-stepper, the deformation at its last refresh, and Newton scratch.
#[derive(Debug, Clone)]
struct Particle {
    stepper: BodyStepper,
    /// Deformation gradients when the iteration matrix was last refreshed.
    f_at_refresh: Vec<Matrix2<f64>>,
    refreshed_at_step: u64,
    /// Where and with which (h, θ) the current iteration matrix was assembled (checkpoints
    /// store it so that a resumed run refactorises the same matrix).
    refresh_state: Option<RefreshState>,
    compliance_valid: bool,
    /// Newton iterate, next iterate, residual R(v) and free velocity.
    v: Vec<f64>,
    v_next: Vec<f64>,
    r: Vec<f64>,
    v_free: Vec<f64>,
    norms: Option<ResidualNorms>,
}

impl Particle {
    fn new(body: Body) -> Result<Self> {
        let n = body.n_dofs();
        Ok(Particle {
            stepper: BodyStepper::new(body)?,
            f_at_refresh: Vec::new(),
            refreshed_at_step: 0,
            refresh_state: None,
            compliance_valid: false,
            v: vec![0.0; n],
            v_next: vec![0.0; n],
            r: vec![0.0; n],
            v_free: vec![0.0; n],
            norms: None,
        })
    }

    fn boundary_of(&self, x: &[f64]) -> Vec<f64> {
        self.stepper
            .body()
            .boundary()
            .iter()
            .flat_map(|&n| [x[2 * n], x[2 * n + 1]])
            .collect()
    }

    /// Largest change of an element's F since the last refresh, at velocity `v`.
    fn deformation_change(&self, v: &[f64], tp: &ThetaParams) -> Result<f64> {
        if self.f_at_refresh.is_empty() {
            return Ok(f64::INFINITY);
        }
        let mut q = vec![0.0; v.len()];
        self.stepper.positions_for(v, tp, &mut q);
        let f = self.stepper.body().deformation_gradients(&q)?;
        Ok(f.iter()
            .zip(&self.f_at_refresh)
            .map(|(a, b)| (a - b).amax())
            .fold(0.0, f64::max))
    }

    fn refresh(&mut self, tp: &ThetaParams, step: u64) -> Result<()> {
        let mut q = vec![0.0; self.v.len()];
        self.stepper.positions_for(&self.v, tp, &mut q);
        self.refresh_at(
            RefreshState {
                positions: q,
                h: tp.h,
                theta: tp.theta,
                step,
            },
            tp.j_min,
        )
    }

    fn refresh_at(&mut self, state: RefreshState, j_min: f64) -> Result<()> {
        self.stepper
            .refresh_iteration_matrix_at(&state.positions, state.h, state.theta, j_min)?;
        self.f_at_refresh = self
            .stepper
            .body()
            .deformation_gradients(&state.positions)?;
        self.refreshed_at_step = state.step;
        self.compliance_valid = false;
        self.refresh_state = Some(state);
        Ok(())
    }
}

fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// The first error of a parallel map, tagged with its particle.
fn first_error(results: Vec<Result<()>>) -> Result<()> {
    for (p, r) in results.into_iter().enumerate() {
        r.map_err(|e| e.in_particle(p))?;
    }
    Ok(())
}

/// A box of deformable particles with rigid walls, advanced by Moreau–Jean steps.
pub struct Simulation {
    params: SimulationParams,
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
    detector: Detector,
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
    last_report: StepReport,
    totals: RunCounters,
}

impl Simulation {
    /// A simulation of `bodies` (their current positions and velocities are the initial state)
    /// inside `walls`, with Coulomb coefficient `friction` between particles.
    pub fn new(
        bodies: Vec<Body>,
        walls: Vec<Wall>,
        friction: f64,
        params: SimulationParams,
    ) -> Result<Self> {
        params.validate()?;
        if !(friction.is_finite() && friction >= 0.0) {
            return Err(GrancdError::invalid_parameter(
                "contact.friction",
                friction,
                "0 <= friction, finite",
            ));
        }
        if bodies.is_empty() {
            return Err(GrancdError::InvalidInput(
                "a simulation needs at least one particle".into(),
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
        Ok(Simulation {
            solver: NlgsSolver::new(params.nlgs.clone())?,
            h: params.dt,
            params,
            particles,
            compliances: vec![DMatrix::zeros(0, 0); n],
            walls,
            friction,
            alert_distance,
            force_scale,
            detector: Detector::new(),
            warm: WarmStart::new(),
            contacts: Vec::new(),
            impulses: Vec::new(),
            statuses: Vec::new(),
            time: 0.0,
            step: 0,
            good_steps_since_cut: 0,
            last_report: StepReport::default(),
            totals: RunCounters::default(),
        })
    }

    pub fn params(&self) -> &SimulationParams {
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

    /// Replace the state of particle `p` (positions and velocities at the current time).
    pub fn set_particle_state(&mut self, p: usize, q: &[f64], v: &[f64]) -> Result<()> {
        let part = self
            .particles
            .get_mut(p)
            .ok_or_else(|| GrancdError::InvalidInput(format!("no particle {p}")))?;
        part.stepper.set_state(q, v).map_err(|e| e.in_particle(p))?;
        part.f_at_refresh.clear();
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
        if !(time.is_finite() && dt.is_finite() && dt > 0.0) {
            return Err(GrancdError::InvalidInput(format!(
                "clock time {time}, dt {dt}: must be finite with dt > 0"
            )));
        }
        self.time = time;
        self.step = step;
        self.h = dt.min(self.params.dt);
        Ok(())
    }

    /// Set the wall positions (for resuming from a checkpoint).
    pub fn set_wall_point(&mut self, w: usize, point: [f64; 2]) -> Result<()> {
        let wall = self
            .walls
            .get_mut(w)
            .ok_or_else(|| GrancdError::InvalidInput(format!("no wall {w}")))?;
        wall.point = point;
        Ok(())
    }

    /// Advance `n` accepted steps.
    pub fn advance(&mut self, n: u64) -> Result<()> {
        for _ in 0..n {
            self.step_once(None)?;
        }
        Ok(())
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
        loop {
            let mut h = self.h;
            if let Some(t_end) = land_on {
                let remaining = t_end - self.time;
                if remaining < h * (1.0 + 1e-9) {
                    h = remaining;
                }
            }
            match self.try_step(h) {
                Ok(mut report) => {
                    report.rejections = rejections;
                    report.last_rejection = last_reason;
                    self.good_steps_since_cut += 1;
                    if self.h < self.params.dt
                        && self.good_steps_since_cut >= self.params.dt_regrow_after
                    {
                        self.h = (self.h * self.params.dt_regrow_factor).min(self.params.dt);
                        self.good_steps_since_cut = 0;
                    }
                    self.totals.add(&report);
                    self.last_report = report;
                    return Ok(&self.last_report);
                }
                // Halve, and try the smallest step itself before giving up.
                Err(e) if is_recoverable(&e) && self.h > h_min * (1.0 + 1e-12) => {
                    rejections += 1;
                    self.totals.rejections += 1;
                    last_reason = Some(e.to_string());
                    self.h = (self.h * 0.5).max(h_min);
                    self.good_steps_since_cut = 0;
                }
                Err(e) => return Err(e.at_step(self.step)),
            }
        }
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

    /// One step of size `h` from the accepted state; on error nothing is changed.
    fn try_step(&mut self, h: f64) -> Result<StepReport> {
        let t_start = Instant::now();
        let tp = self.theta_params(h);
        let step = self.step;
        let theta = self.params.theta;
        let mut report = StepReport {
            step: step + 1,
            dt: h,
            ..Default::default()
        };

        // Stage 1: detection on q_n + (1 − θ) h v_n, walls at t_n + (1 − θ) h.
        let t0 = Instant::now();
        let boundaries: Vec<Vec<[f64; 2]>> = self
            .particles
            .par_iter()
            .map(|part| {
                let q = part.stepper.detection_configuration(&tp);
                part.stepper
                    .body()
                    .boundary()
                    .iter()
                    .map(|&n| [q[2 * n], q[2 * n + 1]])
                    .collect()
            })
            .collect();
        let mut walls_tt = self.walls.clone();
        for w in &mut walls_tt {
            w.advance((1.0 - theta) * h);
        }
        // A node must not cross the alert band in one step unseen (ALGORITHMS.md §4.2): the
        // band is at least 5 times the largest nodal travel of a step at the current speeds.
        let fastest = self
            .particles
            .iter()
            .map(|p| max_abs(p.stepper.body().v()))
            .fold(0.0, f64::max);
        let detection = DetectionParams {
            alert_distance: self
                .alert_distance
                .max(5.0 * h * fastest * std::f64::consts::SQRT_2),
            friction: self.friction,
            symmetric: self.params.symmetric_detection,
        };
        let mut contacts = Vec::new();
        self.detector
            .detect_into(&boundaries, &walls_tt, &detection, &mut contacts)?;
        let mut impulses = self.warm.fetch(&contacts);
        let mut in_contact = vec![false; self.particles.len()];
        for c in &contacts {
            in_contact[c.candidate] = true;
            if let Some(q) = c.antagonist_particle() {
                in_contact[q] = true;
            }
        }
        report.contacts = contacts.len();
        report.time_detection = t0.elapsed().as_secs_f64();

        // Stage 2: Newton loop.
        let t0 = Instant::now();
        let results: Vec<Result<()>> = self
            .particles
            .par_iter_mut()
            .map(|part| {
                part.v.copy_from_slice(part.stepper.body().v());
                let mut r = std::mem::take(&mut part.r);
                let norms = part.stepper.residual(&part.v.clone(), &tp, &mut r);
                part.r = r;
                part.norms = Some(norms?);
                Ok(())
            })
            .collect();
        first_error(results)?;
        report.time_bulk += t0.elapsed().as_secs_f64();

        let n_bd: Vec<usize> = self
            .particles
            .iter()
            .map(|p| 2 * p.stepper.body().boundary().len())
            .collect();
        let tol = self.params.nlgs.tol;
        let mut previous_change = f64::INFINITY;
        let mut contraction_exceeded = false;
        let mut last_scaled_residual = f64::INFINITY;
        for k in 0..tp.max_iter {
            // Stage 2a: refresh the iteration matrices that are stale, and their compliances.
            let t0 = Instant::now();
            let policy = RefreshPolicy {
                first_iteration: k == 0,
                contraction_exceeded,
                step,
                every: self.params.refresh_every,
                delta_f: self.params.refresh_delta_f,
            };
            let outcomes: Vec<Result<(bool, bool, bool)>> = self
                .particles
                .par_iter_mut()
                .zip(self.compliances.par_iter_mut())
                .zip(in_contact.par_iter())
                .map(|((part, g), &touching)| {
                    let shifted_before = part.stepper.softened_factorisations();
                    let refreshed = if policy.needs_refresh(part, touching, &tp)? {
                        part.refresh(&tp, step)?;
                        true
                    } else {
                        false
                    };
                    let shifted = part.stepper.softened_factorisations() > shifted_before;
                    let mut compliance = false;
                    if touching && !part.compliance_valid {
                        part.stepper.boundary_compliance_into(g)?;
                        part.compliance_valid = true;
                        compliance = true;
                    }
                    Ok((refreshed, compliance, shifted))
                })
                .collect();
            for (p, o) in outcomes.into_iter().enumerate() {
                let (refreshed, compliance, shifted) =
                    o.map_err(|e| e.in_particle(p).at_step(step + 1))?;
                report.refactorisations += refreshed as u32;
                report.compliance_updates += compliance as u32;
                report.shifted_factorisations += shifted as u32;
            }
            report.time_factorisation += t0.elapsed().as_secs_f64();

            // Stage 2b: free velocities v_free = v − A⁻¹ R(v).
            let t0 = Instant::now();
            let results: Vec<Result<()>> = self
                .particles
                .par_iter_mut()
                .map(|part| {
                    let mut v_free = std::mem::take(&mut part.v_free);
                    let res = part.stepper.free_velocity(&part.v, &part.r, &mut v_free);
                    part.v_free = v_free;
                    res
                })
                .collect();
            first_error(results)?;
            // far above both the driving speed and the speeds the particles already have
            let speed_limit = self.params.max_velocity_ratio * tp.v_ref.max(fastest).max(1e-3);
            for (p, part) in self.particles.iter().enumerate() {
                let speed = max_abs(&part.v_free);
                if speed.is_nan() || speed > speed_limit {
                    return Err(GrancdError::VelocityBlowUp {
                        step: Some(step + 1),
                        particle: p,
                        speed,
                        limit: speed_limit,
                    });
                }
            }
            report.time_free_velocity += t0.elapsed().as_secs_f64();

            // Stage 2c: contact problem on the frozen contact set.
            let t0 = Instant::now();
            let boundary_free: Vec<Vec<f64>> = self
                .particles
                .par_iter()
                .zip(in_contact.par_iter())
                .map(|(part, &touching)| {
                    if touching {
                        part.boundary_of(&part.v_free)
                    } else {
                        Vec::new()
                    }
                })
                .collect();
            let u_free: Vec<[f64; 2]> = contacts
                .iter()
                .map(|c| {
                    let ant: &[f64] = c
                        .antagonist_particle()
                        .map(|q| boundary_free[q].as_slice())
                        .unwrap_or(&[]);
                    c.local_velocity(&boundary_free[c.candidate], ant)
                })
                .collect();
            let last_iteration = k + 1 == tp.max_iter;
            let tol_k = if self.params.inexact_newton && !last_iteration {
                tol.max((0.1 * last_scaled_residual).min(1e-2))
            } else {
                tol
            };
            self.solver.set_tolerance(tol_k)?;
            let problem = ContactProblem::new(&contacts, &self.compliances, &u_free, h)
                .with_law(self.params.contact_law)
                .with_gap_scale(self.params.gap_scale);
            let nlgs_report = self.solver.solve(&problem, &mut impulses)?;
            report.nlgs_sweeps += nlgs_report.sweeps as u64;
            report.nlgs_solves += 1;
            if !nlgs_report.converged {
                return Err(nlgs_report.to_error(&contacts).at_step(step + 1));
            }
            report.time_nlgs += t0.elapsed().as_secs_f64();

            // Stage 2d: v_{k+1} = v_free + A⁻¹ Bᵀ R_p, backtracked to keep J > J_min.
            let t0 = Instant::now();
            let r_boundary = boundary_impulses(&contacts, &impulses, &n_bd)?;
            let outcomes: Vec<Result<(f64, f64, f64, usize)>> = self
                .particles
                .par_iter_mut()
                .zip(r_boundary.par_iter())
                .zip(in_contact.par_iter())
                .map(|((part, rb), &touching)| {
                    let mut v_next = std::mem::take(&mut part.v_next);
                    v_next.copy_from_slice(&part.v_free);
                    if touching {
                        part.stepper.apply_boundary_impulse(rb, &mut v_next)?;
                    }
                    let mut r = std::mem::take(&mut part.r);
                    let backtracked = part.stepper.backtrack(&part.v, &mut v_next, &tp, &mut r);
                    part.r = r;
                    let (norms, halvings) = match backtracked {
                        Ok(x) => x,
                        Err(e) => {
                            part.v_next = v_next;
                            return Err(e);
                        }
                    };
                    // Residual of the step equation with the contact impulses: R(v) − Bᵀ R_p.
                    let mut contact_residual = norms.residual;
                    if touching {
                        let b = part.stepper.body().boundary();
                        let mut r_c = part.r.clone();
                        for (kb, &node) in b.iter().enumerate() {
                            r_c[2 * node] -= rb[2 * kb];
                            r_c[2 * node + 1] -= rb[2 * kb + 1];
                        }
                        contact_residual = max_abs(&r_c);
                    }
                    let change = v_next
                        .iter()
                        .zip(&part.v)
                        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                    let scaled_change = change / max_abs(&v_next).max(tp.v_ref);
                    let scaled_residual = contact_residual / norms.scale(tp.f_ref).max(1e-300);
                    std::mem::swap(&mut part.v, &mut v_next);
                    part.v_next = v_next;
                    part.norms = Some(norms);
                    Ok((change, scaled_change, scaled_residual, halvings))
                })
                .collect();
            let mut change = 0.0f64;
            let mut scaled_change = 0.0f64;
            let mut scaled_residual = 0.0f64;
            for (p, o) in outcomes.into_iter().enumerate() {
                let (c, sc, sr, halvings) = o.map_err(|e| e.in_particle(p).at_step(step + 1))?;
                change = change.max(c);
                scaled_change = scaled_change.max(sc);
                scaled_residual = scaled_residual.max(sr);
                report.halvings += halvings as u32;
            }
            report.time_bulk += t0.elapsed().as_secs_f64();
            report.newton_iterations += 1;
            report.newton_velocity_change = scaled_change;
            report.newton_residual = scaled_residual;
            last_scaled_residual = scaled_residual;
            // The velocity change between iterations carries the contact solver's own error
            // (relative size ~ its tolerance): demanding much more than that rejects steps whose
            // residual has long converged. At the full NLGS tolerance, penetrations of coarse
            // packings grew past 1 % of a segment; a tenth of it keeps them below.
            let velocity_tol = tp.tol_v.max(0.1 * tol);
            let converged = scaled_change <= velocity_tol && scaled_residual <= tp.tol_r;
            if converged && tol_k <= tol {
                self.accept(
                    h,
                    &tp,
                    contacts,
                    impulses,
                    &nlgs_report,
                    &mut report,
                    t_start,
                )?;
                return Ok(report);
            }
            contraction_exceeded = change > tp.refresh_ratio * previous_change;
            previous_change = change;
        }
        Err(GrancdError::NewtonNotConverged {
            step: Some(step + 1),
            iterations: report.newton_iterations as usize,
            residual: last_scaled_residual,
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn accept(
        &mut self,
        h: f64,
        tp: &ThetaParams,
        contacts: Vec<Contact>,
        impulses: Vec<[f64; 2]>,
        nlgs: &NlgsReport,
        report: &mut StepReport,
        t_start: Instant,
    ) -> Result<()> {
        let t0 = Instant::now();
        let theta = self.params.theta;
        // End-of-step gaps g + θ h U_n on the frozen geometry: the largest penetration.
        let boundary_v: Vec<Vec<f64>> = self
            .particles
            .par_iter()
            .map(|part| part.boundary_of(&part.v))
            .collect();
        let mut max_penetration = 0.0f64;
        for c in &contacts {
            let ant: &[f64] = c
                .antagonist_particle()
                .map(|q| boundary_v[q].as_slice())
                .unwrap_or(&[]);
            let u = c.local_velocity(&boundary_v[c.candidate], ant);
            max_penetration = max_penetration.max(-(c.gap + theta * h * u[1]));
        }
        let results: Vec<Result<()>> = self
            .particles
            .par_iter_mut()
            .map(|part| {
                let v = part.v.clone();
                part.stepper.accept_step(&v, tp)
            })
            .collect();
        first_error(results)?;
        self.warm.store(&contacts, &impulses)?;
        let mut wall_forces = vec![WallForce::default(); self.walls.len()];
        for (c, p) in contacts.iter().zip(&impulses) {
            if let Antagonist::Wall { wall, .. } = c.antagonist {
                let g = c.global_impulse(*p);
                let wf = &mut wall_forces[wall];
                // Force of the particles on the wall (the wall pushes the particles with +g/h).
                wf.force[0] -= g[0] / h;
                wf.force[1] -= g[1] / h;
                wf.normal_force += p[1] / h;
                wf.contacts += 1;
            }
        }
        for w in &mut self.walls {
            w.advance(h);
        }
        self.statuses = self.solver.statuses();
        report.active_contacts = impulses.iter().filter(|p| p[1] > 0.0).count();
        report.max_penetration = max_penetration.max(0.0);
        report.law_residual = nlgs.law_residual;
        report.wall_forces = wall_forces;
        self.contacts = contacts;
        self.impulses = impulses;
        self.time += h;
        self.step += 1;
        report.time = self.time;
        report.time_update = t0.elapsed().as_secs_f64();
        report.time_total = t_start.elapsed().as_secs_f64();
        Ok(())
    }

    /// Everything a resumed run needs to continue exactly as this one would.
    pub fn state(&self) -> SimulationState {
        SimulationState {
            particles: self
                .particles
                .iter()
                .map(|p| ParticleState {
                    positions: p.stepper.body().q().to_vec(),
                    velocities: p.stepper.body().v().to_vec(),
                    refresh: p.refresh_state.clone(),
                })
                .collect(),
            warm_start: self.warm.entries(),
            walls: self.walls.clone(),
            time: self.time,
            step: self.step,
            dt: self.h,
            good_steps_since_cut: self.good_steps_since_cut,
        }
    }

    /// Continue from a state returned by [`Simulation::state`] of a simulation built from the
    /// same bodies, walls and parameters: positions, velocities, the iteration matrices (refactorised
    /// where they were assembled), warm-start impulses, walls and clock.
    pub fn restore(&mut self, state: &SimulationState) -> Result<()> {
        if state.particles.len() != self.particles.len() || state.walls.len() != self.walls.len() {
            return Err(GrancdError::InvalidInput(format!(
                "checkpoint has {} particles and {} walls, the simulation {} and {}",
                state.particles.len(),
                state.walls.len(),
                self.particles.len(),
                self.walls.len()
            )));
        }
        let j_min = self.params.j_min;
        let results: Vec<Result<()>> = self
            .particles
            .par_iter_mut()
            .zip(state.particles.par_iter())
            .map(|(part, ps)| {
                part.stepper.set_state(&ps.positions, &ps.velocities)?;
                part.f_at_refresh.clear();
                part.refresh_state = None;
                part.compliance_valid = false;
                if let Some(r) = &ps.refresh {
                    part.refresh_at(r.clone(), j_min)?;
                }
                Ok(())
            })
            .collect();
        first_error(results)?;
        self.warm.set_entries(state.warm_start.iter().copied());
        self.walls = state.walls.clone();
        self.time = state.time;
        self.step = state.step;
        self.h = state.dt;
        self.good_steps_since_cut = state.good_steps_since_cut;
        self.contacts.clear();
        self.impulses.clear();
        self.statuses.clear();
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

/// Where a particle's iteration matrix was assembled: positions, (h, θ), and the step.
#[derive(Debug, Clone, PartialEq)]
pub struct RefreshState {
    pub positions: Vec<f64>,
    pub h: f64,
    pub theta: f64,
    pub step: u64,
}

/// State of one particle in a checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleState {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub refresh: Option<RefreshState>,
}

/// A complete checkpoint of a [`Simulation`] (plain data; the Python side stores it).
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationState {
    pub particles: Vec<ParticleState>,
    pub warm_start: Vec<(ContactKey, [f64; 2])>,
    pub walls: Vec<Wall>,
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    pub good_steps_since_cut: u64,
}

/// When a particle's iteration matrix is refreshed (ALGORITHMS.md §3.4).
struct RefreshPolicy {
    first_iteration: bool,
    contraction_exceeded: bool,
    step: u64,
    every: u64,
    delta_f: f64,
}

impl RefreshPolicy {
    fn needs_refresh(&self, part: &Particle, touching: bool, tp: &ThetaParams) -> Result<bool> {
        if tp.full_newton || !part.stepper.has_iteration_matrix(tp) {
            return Ok(true);
        }
        if !touching {
            // A free particle's matrix only scales its own dynamics: one factorisation per h.
            return Ok(false);
        }
        if self.contraction_exceeded {
            return Ok(true);
        }
        if self.first_iteration {
            if self.step.saturating_sub(part.refreshed_at_step) >= self.every {
                return Ok(true);
            }
            return Ok(part.deformation_change(&part.v, tp)? > self.delta_f);
        }
        Ok(false)
    }
}

fn is_recoverable(e: &GrancdError) -> bool {
    matches!(
        e,
        GrancdError::ElementInverted { .. }
            | GrancdError::FactorisationFailed { .. }
            | GrancdError::NewtonNotConverged { .. }
            | GrancdError::ContactNotConverged { .. }
            | GrancdError::VelocityBlowUp { .. }
    )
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
