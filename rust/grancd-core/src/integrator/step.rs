//! One Moreau–Jean step as a pipeline of stages: detection → predictor → Newton loop
//! { refresh of stale iteration matrices → free velocities → contact solve → velocity update }
//! → acceptance. Each stage times itself into the [`StepReport`]; per-particle work runs in
//! parallel and writes into the particle's own buffers, so that a Newton iteration allocates
//! nothing once the buffers have their sizes.

use std::time::Instant;

use nalgebra::DMatrix;
use rayon::prelude::*;

use super::particle::{Particle, RefreshPolicy};
use super::{ContactSystem, EnergyBalance, NewtonIteration, SolverParams, StepReport, WallForce};
use crate::contact::{Antagonist, Contact, DetectionParams, Wall};
use crate::error::{GrancdError, Result};
use crate::fem::ThetaParams;
use crate::numeric::{above, max_abs, nan_max};
use crate::solver::{describe_contact, ContactProblem};

/// Buffers of the step that are not per particle, reused from step to step.
#[derive(Debug, Default)]
pub(super) struct StepScratch {
    walls: Vec<Wall>,
    contacts: Vec<Contact>,
    impulses: Vec<[f64; 2]>,
    free_velocity: Vec<[f64; 2]>,
    compliance_changed: Vec<bool>,
    /// Each particle's `compliance_writes`, handed to the contact solver with the compliances.
    compliance_stamps: Vec<u64>,
    /// Contacts re-detected on the end-of-step geometry (with the step's detection rules), of
    /// this step and of the previous one: the penetration measure and what the step added to it.
    end_contacts: Vec<Contact>,
    previous_end_contacts: Vec<Contact>,
    /// `previous_end_contacts` describe the current accepted state (false after the state was
    /// set from outside: they are then re-detected, so that a restored run measures the same).
    pub(super) previous_end_valid: bool,
}

/// Newton stopping rule of one step: the scaled residual and velocity tests, and the
/// inexact-Newton contact tolerance (loose while the bulk residual is large; the step converges
/// only once the contact problem was solved at the full tolerance). The velocity test is on the
/// error left after the last update: the update itself, or, once two updates have contracted
/// fast (ratio ρ ≤ [`MAX_ESTIMATE_RATE`]), the geometric remainder ρ/(1 − ρ) of it. Modified
/// Newton contracts by about 10⁻² per iteration in a jammed packing, so the plain test spends a
/// whole iteration (a quarter of the step) confirming a change a hundred times below the
/// tolerance. Stopping early cannot loosen the contact law: every iterate satisfies it to the
/// contact solver's tolerance (its boundary velocities are v_free + G R exactly), and the
/// penetration guard rejects a step that deepens a contact too far.
struct NewtonControl {
    nlgs_tol: f64,
    inexact: bool,
    max_iter: usize,
    velocity_tol: f64,
    residual_tol: f64,
    last_residual: f64,
    last_change: f64,
    /// Contraction ratios of the velocity change seen in this step, and the largest of them.
    ratios: usize,
    rate: f64,
    contact_tol: f64,
}

/// Contact tolerance, relative to the NLGS tolerance, of an iteration whose predecessor had
/// already solved the step equation.
const CONTACT_TIGHTENING: f64 = 0.1;

/// Largest contraction ratio of the velocity change for which the remaining error is estimated
/// from it (slower contraction: the last update itself must pass the test).
const MAX_ESTIMATE_RATE: f64 = 0.2;

impl NewtonControl {
    fn new(params: &SolverParams, tp: &ThetaParams) -> Self {
        let nlgs_tol = params.nlgs.tol;
        NewtonControl {
            nlgs_tol,
            inexact: params.inexact_newton,
            max_iter: tp.max_iter,
            // The velocity change between iterations carries the contact solver's own error
            // (relative size ~ its tolerance): demanding much less than that rejects steps whose
            // residual has long converged.
            velocity_tol: tp.tol_v.max(0.1 * nlgs_tol),
            residual_tol: tp.tol_r,
            last_residual: f64::INFINITY,
            last_change: f64::INFINITY,
            ratios: 0,
            rate: 0.0,
            contact_tol: nlgs_tol,
        }
    }

    fn contact_tolerance(&mut self, k: usize) -> f64 {
        self.contact_tol = if self.bulk_converged() {
            // Only the contact solution still moves the velocities: a solve that stops after
            // one or two sweeps from its warm start leaves a slowly drifting remainder, and
            // another Newton iteration costs many sweeps. Solve this one tighter instead.
            CONTACT_TIGHTENING * self.nlgs_tol
        } else if self.inexact && k + 1 < self.max_iter {
            self.nlgs_tol.max((0.1 * self.last_residual).min(1e-2))
        } else {
            self.nlgs_tol
        };
        self.contact_tol
    }

    /// The previous iteration solved the step equation but failed the velocity test.
    fn bulk_converged(&self) -> bool {
        self.last_residual <= self.residual_tol && self.last_change.is_finite()
    }

    fn converged(&mut self, scaled_change: f64, scaled_residual: f64) -> bool {
        // The first ratio compares with the predictor's update, which measures the step's
        // dynamics rather than the iteration's contraction: an estimate needs two ratios.
        if self.last_change.is_finite() {
            self.ratios += 1;
            self.rate = nan_max(self.rate, scaled_change / self.last_change);
        }
        let remaining = if self.ratios >= 2 && self.rate <= MAX_ESTIMATE_RATE {
            scaled_change * self.rate / (1.0 - self.rate)
        } else {
            scaled_change
        };
        self.last_residual = scaled_residual;
        self.last_change = scaled_change;
        remaining <= self.velocity_tol
            && scaled_residual <= self.residual_tol
            && self.contact_tol <= self.nlgs_tol
    }
}

/// Run `stage` on every particle (with its compliance slot) in parallel; the first error in
/// particle order is returned, tagged with its particle and step, whatever the thread timing.
fn for_each_particle(
    particles: &mut [Particle],
    compliances: &mut [DMatrix<f64>],
    step: u64,
    stage: impl Fn(usize, &mut Particle, &mut DMatrix<f64>) -> Result<()> + Sync,
) -> Result<()> {
    particles
        .par_iter_mut()
        .zip(compliances.par_iter_mut())
        .enumerate()
        .for_each(|(p, (part, g))| part.error = stage(p, part, g).err());
    let mut first = None;
    for (p, part) in particles.iter_mut().enumerate() {
        if let Some(e) = part.error.take() {
            first.get_or_insert(e.in_particle(p).at_step(step));
        }
    }
    first.map_or(Ok(()), Err)
}

/// Local velocity (U_t, U_n) of a contact from the particles' `boundary_velocity` (the free
/// velocity during the Newton loop, the iterate's after `measure_penetration`).
fn boundary_local_velocity(particles: &[Particle], c: &Contact) -> [f64; 2] {
    let ant: &[f64] = c
        .antagonist_particle()
        .map_or(&[], |q| &particles[q].boundary_velocity);
    c.local_velocity(&particles[c.candidate].boundary_velocity, ant)
}

/// Two distinct particles, mutably.
fn two_mut(particles: &mut [Particle], a: usize, b: usize) -> (&mut Particle, &mut Particle) {
    debug_assert_ne!(a, b);
    if a < b {
        let (lo, hi) = particles.split_at_mut(b);
        (&mut lo[a], &mut hi[0])
    } else {
        let (lo, hi) = particles.split_at_mut(a);
        (&mut hi[0], &mut lo[b])
    }
}

impl ContactSystem {
    /// One step of size `h` from the accepted state, each particle's Newton loop started behind
    /// v_n where v_n inverts an element if `reversed_start`; on error the state at t_n is
    /// untouched.
    pub(super) fn try_step(&mut self, h: f64, reversed_start: bool) -> Result<StepReport> {
        let t_start = Instant::now();
        let tp = self.theta_params(h);
        let mut report = StepReport {
            step: self.step + 1,
            dt: h,
            newton_trace: Vec::with_capacity(tp.max_iter),
            ..Default::default()
        };
        let fastest = self.fastest_nodal_speed();
        self.detect(&tp, fastest, &mut report)?;
        self.predict(&tp, reversed_start, &mut report)?;
        // far above both the driving speed and the speeds the particles already have
        let speed_limit = self.params.max_velocity_ratio * tp.v_ref.max(fastest).max(1e-3);
        let mut converged = self
            .newton(&tp, true, speed_limit, &mut report)
            .and_then(|()| self.measure_penetration(&tp, &mut report));
        if matches!(&converged, Err(e) if frame_error(e)) {
            self.follow_end_geometry(&tp, fastest)?;
            report.relinearisations += 1;
            converged = self
                .newton(&tp, false, speed_limit, &mut report)
                .and_then(|()| self.measure_penetration(&tp, &mut report));
        }
        converged?;
        self.accept(&tp, &mut report)?;
        report.time_total = t_start.elapsed().as_secs_f64();
        Ok(report)
    }

    /// Newton iterations on the step's contact set from the current iterate, until the stopping
    /// rule holds and no contact's last local solve fell back to a projection. The solver's
    /// prepared form is built at its first iteration; `first_pass` is false when the step
    /// continues on a contact set re-detected within the step.
    fn newton(
        &mut self,
        tp: &ThetaParams,
        first_pass: bool,
        speed_limit: f64,
        report: &mut StepReport,
    ) -> Result<()> {
        let mut newton = NewtonControl::new(&self.params, tp);
        for k in 0..tp.max_iter {
            let (sweeps, refreshes) = (report.nlgs_sweeps, report.refactorisations);
            self.refresh_stale(tp, first_pass && k == 0, report)?;
            self.free_velocities(speed_limit, report)?;
            self.solve_contacts(tp.h, k == 0, newton.contact_tolerance(k), report)?;
            let (change, residual) = self.update_velocities(tp, newton.velocity_tol, report)?;
            report.newton_trace.push(NewtonIteration {
                velocity_change: change,
                residual,
                nlgs_sweeps: (report.nlgs_sweeps - sweeps) as u32,
                refactorisations: report.refactorisations - refreshes,
            });
            if newton.converged(change, residual) {
                return self.reject_fallbacks();
            }
        }
        Err(GrancdError::NewtonNotConverged {
            step: Some(self.step + 1),
            iterations: report.newton_iterations as usize,
            residual: newton.last_residual,
        })
    }

    fn fastest_nodal_speed(&self) -> f64 {
        self.particles
            .iter()
            .map(|p| max_abs(p.stepper.body().v()))
            .fold(0.0, nan_max)
    }

    /// Detection on q_n + (1 − θ) h v_n with the walls at t_n + (1 − θ) h; warm-start impulses.
    fn detect(&mut self, tp: &ThetaParams, fastest: f64, report: &mut StepReport) -> Result<()> {
        let t0 = Instant::now();
        self.particles
            .par_iter_mut()
            .for_each(|part| part.prepare_detection(tp));
        let detection = self.step_detection(tp, fastest);
        let walls = &mut self.scratch.walls;
        walls.clone_from(&self.walls);
        for w in walls.iter_mut() {
            w.advance((1.0 - tp.theta) * tp.h);
        }
        let contacts = &mut self.scratch.contacts;
        self.detector
            .detect_into(&self.particles, walls, &detection, contacts)?;
        self.warm.fetch_into(contacts, &mut self.scratch.impulses);
        self.mark_touching();
        report.contacts = self.scratch.contacts.len();
        report.time_detection = t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// `touching`: the particle has a contact in the step's set.
    fn mark_touching(&mut self) {
        for part in &mut self.particles {
            part.touching = false;
        }
        for c in &self.scratch.contacts {
            self.particles[c.candidate].touching = true;
            if let Some(q) = c.antagonist_particle() {
                self.particles[q].touching = true;
            }
        }
    }

    /// The contact set of a step whose end geometry its frozen frames did not follow (a node
    /// sliding fast over a segment that turns), re-detected on the end-of-step geometry q(v) of
    /// the current iterate with the step's rules. The law stays the step's: each gap is taken
    /// back to the detection configuration along the new frame, g − θ h U_n(v), since
    /// q(v) = q_pred + θ h v. Impulses start from this step's solution where the contact was
    /// already in the set. Needs the boundaries at the iterate and their velocities
    /// (`measure_penetration` leaves both).
    fn follow_end_geometry(&mut self, tp: &ThetaParams, fastest: f64) -> Result<()> {
        let detection = self.step_detection(tp, fastest);
        let s = &mut self.scratch;
        self.end_detector.detect_into(
            &self.particles,
            &s.walls,
            &detection,
            &mut s.end_contacts,
        )?;
        for c in s.end_contacts.iter_mut() {
            c.gap -= tp.theta * tp.h * boundary_local_velocity(&self.particles, c)[1];
        }
        // as the warm start across steps does: the global impulse, in the new frame
        let warm = s
            .end_contacts
            .iter()
            .map(|c| match find_by_key(&s.contacts, c) {
                Some(i) => c.local_impulse(s.contacts[i].global_impulse(s.impulses[i])),
                None => [0.0, 0.0],
            })
            .collect();
        std::mem::swap(&mut s.contacts, &mut s.end_contacts);
        s.impulses = warm;
        self.mark_touching();
        Ok(())
    }

    /// Detection rules of a step.
    fn step_detection(&self, tp: &ThetaParams, fastest: f64) -> DetectionParams {
        // A node must not cross the alert band in one step unseen: the band is at least 5 times
        // the largest nodal travel of a step at the current speeds.
        DetectionParams {
            alert_distance: self
                .alert_distance
                .max(5.0 * tp.h * fastest * std::f64::consts::SQRT_2),
            friction: self.friction,
            symmetric: self.params.symmetric_detection,
            concave_turn: self.params.concave_vertex_turn,
        }
    }

    /// Newton predictor v⁰ (`params.predictor`) and its residual.
    fn predict(&mut self, tp: &ThetaParams, reversed: bool, report: &mut StepReport) -> Result<()> {
        let t0 = Instant::now();
        let step = self.step + 1;
        let predictor = self.params.predictor;
        for_each_particle(
            &mut self.particles,
            &mut self.compliances,
            step,
            |_, part, _| part.predict(tp, predictor, reversed),
        )?;
        report.reversed_starts =
            self.particles.iter().filter(|p| p.started_reversed).count() as u32;
        report.time_bulk += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Refresh the iteration matrices that are stale, and the compliances G_p they invalidate.
    fn refresh_stale(
        &mut self,
        tp: &ThetaParams,
        first_iteration: bool,
        report: &mut StepReport,
    ) -> Result<()> {
        let t0 = Instant::now();
        let policy = RefreshPolicy {
            first_iteration,
            step: self.step,
            every: self.params.refresh_every,
            delta_f: self.params.refresh_delta_f,
        };
        let step = self.step + 1;
        for_each_particle(
            &mut self.particles,
            &mut self.compliances,
            step,
            |_, part, g| part.refresh_if_stale(&policy, tp, g),
        )?;
        let changed = &mut self.scratch.compliance_changed;
        changed.clear();
        for part in &self.particles {
            report.refactorisations += part.refreshed as u32;
            report.compliance_updates += part.compliance_updated as u32;
            report.shifted_factorisations += part.shifted as u32;
            changed.push(part.compliance_updated);
        }
        report.time_factorisation += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// v_free = v − A⁻¹ R(v) for every particle, rejecting a blow-up.
    fn free_velocities(&mut self, speed_limit: f64, report: &mut StepReport) -> Result<()> {
        let t0 = Instant::now();
        let step = self.step + 1;
        for_each_particle(
            &mut self.particles,
            &mut self.compliances,
            step,
            |p, part, _| {
                part.free_velocity()?;
                let speed = max_abs(&part.v_free);
                if speed.is_nan() || speed > speed_limit {
                    return Err(GrancdError::VelocityBlowUp {
                        step: Some(step),
                        particle: p,
                        speed,
                        limit: speed_limit,
                    });
                }
                Ok(())
            },
        )?;
        report.time_free_velocity += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// The contact problem on the frozen contact set, from the free boundary velocities; leaves
    /// each touching particle's boundary impulse vector R_p. The solver's prepared form (order,
    /// pairs, colours, W blocks) is built at the first Newton iteration of the step; later ones
    /// only update the W blocks of particles whose compliance changed.
    fn solve_contacts(
        &mut self,
        h: f64,
        first_iteration: bool,
        tol: f64,
        report: &mut StepReport,
    ) -> Result<()> {
        let t0 = Instant::now();
        let s = &mut self.scratch;
        let particles = &self.particles;
        s.free_velocity.clear();
        s.free_velocity.extend(
            s.contacts
                .iter()
                .map(|c| boundary_local_velocity(particles, c)),
        );
        let nlgs = &self.params.nlgs;
        let check_every = if tol > nlgs.tol {
            self.params.inexact_check_every.min(nlgs.check_every)
        } else {
            nlgs.check_every
        };
        self.solver.set_tolerance_and_checks(tol, check_every)?;
        s.compliance_stamps.clear();
        s.compliance_stamps
            .extend(particles.iter().map(|p| p.compliance_writes));
        let problem = ContactProblem::new(&s.contacts, &self.compliances, &s.free_velocity, h)
            .with_law(self.params.contact_law)
            .with_gap_scale(self.params.gap_scale)
            .with_compliance_stamps(&s.compliance_stamps);
        let nlgs = if first_iteration {
            self.solver.solve(&problem, &mut s.impulses)?
        } else {
            self.solver
                .solve_updated(&problem, &mut s.impulses, &s.compliance_changed)?
        };
        report.nlgs_sweeps += nlgs.sweeps as u64;
        report.nlgs_solves += 1;
        report.time_nlgs_sweeps += nlgs.sweep_time;
        report.law_residual = nlgs.law_residual;
        if !nlgs.converged {
            return Err(nlgs.to_error(&s.contacts).at_step(self.step + 1));
        }
        for part in self.particles.iter_mut().filter(|p| p.touching) {
            part.boundary_impulse.iter_mut().for_each(|x| *x = 0.0);
        }
        for (c, p) in s.contacts.iter().zip(&s.impulses) {
            match c.antagonist_particle() {
                Some(q) => {
                    let (cand, ant) = two_mut(&mut self.particles, c.candidate, q);
                    c.scatter_impulse(*p, &mut cand.boundary_impulse, &mut ant.boundary_impulse);
                }
                None => {
                    let cand = &mut self.particles[c.candidate];
                    c.scatter_impulse(*p, &mut cand.boundary_impulse, &mut []);
                }
            }
        }
        report.time_nlgs += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// v_{k+1} = v_free + A⁻¹ Bᵀ R_p (backtracked); returns the largest scaled velocity change
    /// and scaled residual over the particles.
    fn update_velocities(
        &mut self,
        tp: &ThetaParams,
        velocity_tol: f64,
        report: &mut StepReport,
    ) -> Result<(f64, f64)> {
        let t0 = Instant::now();
        let step = self.step + 1;
        for_each_particle(
            &mut self.particles,
            &mut self.compliances,
            step,
            |_, part, _| part.update(tp, velocity_tol),
        )?;
        let (mut change, mut residual) = (0.0f64, 0.0f64);
        for part in &self.particles {
            change = nan_max(change, part.measures.scaled_change);
            residual = nan_max(residual, part.measures.scaled_residual);
            report.halvings += part.measures.halvings as u32;
        }
        report.newton_iterations += 1;
        report.newton_velocity_change = change;
        report.newton_residual = residual;
        report.time_bulk += t0.elapsed().as_secs_f64();
        Ok((change, residual))
    }

    /// Accept the converged iterate: positions, end-of-step penetration, warm start, wall forces,
    /// walls and clock.
    fn accept(&mut self, tp: &ThetaParams, report: &mut StepReport) -> Result<()> {
        let t0 = Instant::now();
        let step = self.step + 1;
        for_each_particle(
            &mut self.particles,
            &mut self.compliances,
            step,
            |_, part, _| part.accept(tp),
        )?;
        report.energy = self.energy_balance();
        let s = &mut self.scratch;
        self.warm.store(&s.contacts, &s.impulses)?;
        let mut wall_forces = vec![WallForce::default(); self.walls.len()];
        for (c, p) in s.contacts.iter().zip(&s.impulses) {
            if let Antagonist::Wall { wall, .. } = c.antagonist {
                let g = c.global_impulse(*p);
                let wf = &mut wall_forces[wall];
                // Force of the particles on the wall (the wall pushes the particles with +g/h).
                wf.force[0] -= g[0] / tp.h;
                wf.force[1] -= g[1] / tp.h;
                wf.normal_force += p[1] / tp.h;
                wf.contacts += 1;
            }
        }
        for w in &mut self.walls {
            w.advance(tp.h);
        }
        let s = &mut self.scratch;
        std::mem::swap(&mut s.end_contacts, &mut s.previous_end_contacts);
        s.previous_end_valid = true;
        self.statuses = self.solver.statuses();
        report.active_contacts = s.impulses.iter().filter(|p| p[1] > 0.0).count();
        report.wall_forces = wall_forces;
        std::mem::swap(&mut self.contacts, &mut s.contacts);
        std::mem::swap(&mut self.impulses, &mut s.impulses);
        self.time += tp.h;
        self.step += 1;
        report.time = self.time;
        report.time_update = t0.elapsed().as_secs_f64();
        Ok(())
    }
}

impl ContactSystem {
    /// Penetration on the geometry at t_{n+1} = q(v) of the converged iterate, re-detected with
    /// the step's rules (the step's own gaps are those of the detection configuration, and
    /// their linearised end values miss what the frozen geometry does not see, such as a node
    /// sliding onto the next segment): the deepest one, and the deepest increase over the same
    /// node's penetration at t_n (what this step created), which the guard bounds.
    fn measure_penetration(&mut self, tp: &ThetaParams, report: &mut StepReport) -> Result<()> {
        let t0 = Instant::now();
        let rules = DetectionParams {
            alert_distance: self.alert_distance,
            friction: self.friction,
            symmetric: self.params.symmetric_detection,
            concave_turn: self.params.concave_vertex_turn,
        };
        let s = &mut self.scratch;
        if !s.previous_end_valid {
            self.particles
                .par_iter_mut()
                .for_each(|part| part.place_boundary_at_start());
            self.end_detector.detect_into(
                &self.particles,
                &self.walls,
                &rules,
                &mut s.previous_end_contacts,
            )?;
            s.previous_end_valid = true;
        }
        self.particles
            .par_iter_mut()
            .for_each(|part| part.place_boundary_at_iterate(tp));
        s.walls.clone_from(&self.walls);
        for w in s.walls.iter_mut() {
            w.advance(tp.h);
        }
        self.end_detector
            .detect_into(&self.particles, &s.walls, &rules, &mut s.end_contacts)?;
        let limit = self.penetration_limit;
        let m = penetration_measures(
            &s.end_contacts,
            &s.previous_end_contacts,
            DEEPENING_FRACTION * limit,
        );
        report.max_penetration = m.deepest;
        report.new_penetration = m.created;
        report.time_update += t0.elapsed().as_secs_f64();
        // per step, and in all for a node this step pushed further in
        let worst = if above(m.created, limit) {
            Some(m.worst_created)
        } else if above(m.deepest_deepened, 2.0 * limit) {
            Some(m.worst_deepened)
        } else {
            None
        };
        if let (true, Some(i)) = (limit > 0.0, worst) {
            let h_min = self.params.dt * self.params.dt_min_factor;
            if tp.h > h_min * (1.0 + 1e-12) {
                let c = s.end_contacts[i];
                let before = s
                    .previous_end_contacts
                    .iter()
                    .find(|b| b.key() == c.key())
                    .map_or(0.0, |b| (-b.gap).max(0.0));
                return Err(GrancdError::PenetrationCreated {
                    step: Some(self.step + 1),
                    contact: describe_contact(&c),
                    increase: -c.gap - before,
                    depth: -c.gap,
                    predicted_depth: self.linearised_end_depth(&c, tp),
                    limit,
                });
            }
            report.unguarded += 1;
        }
        Ok(())
    }
}

impl ContactSystem {
    /// End-of-step depth of `end`'s node as the step's own frozen contact predicts it,
    /// −(g + θ h U_n) with the iterate's velocities: when it matches the re-detected depth, the
    /// penetration is the gap law's (under θ < 1 a node arriving at normal speed V ends about
    /// (1 − θ)² h V deep), not a frame the step could not follow. NaN when the node was not in
    /// the step's contact set. Needs the iterate's boundary velocities (`measure_penetration`
    /// leaves them).
    fn linearised_end_depth(&self, end: &Contact, tp: &ThetaParams) -> f64 {
        let Some(i) = find_by_key(&self.scratch.contacts, end) else {
            return f64::NAN;
        };
        let c = &self.scratch.contacts[i];
        -(c.gap + tp.theta * tp.h * boundary_local_velocity(&self.particles, c)[1])
    }

    /// A converged contact solution whose last update of some contact found no consistent
    /// branch of the local law (it kept a projected fixed point instead) is not a solution of
    /// the law: the step is rejected and cut.
    fn reject_fallbacks(&self) -> Result<()> {
        match self.solver.first_fallback() {
            Some(i) => Err(GrancdError::ContactNotConverged {
                step: Some(self.step + 1),
                sweeps: 0,
                residual: f64::NAN,
                contact: Some(format!(
                    "{} (its local solve fell back to a projection)",
                    describe_contact(&self.scratch.contacts[i])
                )),
            }),
            None => Ok(()),
        }
    }

    /// Energy budget of the step just accepted (see [`EnergyBalance`]).
    fn energy_balance(&self) -> EnergyBalance {
        let mut e = EnergyBalance::default();
        for part in &self.particles {
            e.kinetic_change += part.energy.kinetic_change;
            e.elastic_change += part.elastic_change;
            e.external_work += part.energy.external_work;
            e.numerical_dissipation += part.energy.internal_work - part.elastic_change;
        }
        let s = &self.scratch;
        for (c, p) in s.contacts.iter().zip(&s.impulses) {
            let cand = &self.particles[c.candidate];
            let ant = c.antagonist_particle().map(|q| &self.particles[q]);
            let ant_end: &[f64] = ant.map_or(&[], |a| &a.boundary_velocity);
            let ant_start: &[f64] = ant.map_or(&[], |a| &a.boundary_velocity_start);
            let u_end = c.local_velocity(&cand.boundary_velocity, ant_end);
            let u_start = c.local_velocity(&cand.boundary_velocity_start, ant_start);
            e.friction_dissipation -= p[0] * u_end[0];
            e.normal_dissipation -= p[1] * u_end[1];
            e.impact_dissipation +=
                0.5 * (p[0] * (u_end[0] - u_start[0]) + p[1] * (u_end[1] - u_start[1]));
            if let Antagonist::Wall { wall_velocity, .. } = c.antagonist {
                let g = c.global_impulse(*p);
                e.wall_work += g[0] * wall_velocity[0] + g[1] * wall_velocity[1];
            }
        }
        e
    }
}

/// Index of the contact with `c`'s key in `contacts`, sorted by key (the detector's order).
fn find_by_key(contacts: &[Contact], c: &Contact) -> Option<usize> {
    contacts.binary_search_by_key(&c.key(), Contact::key).ok()
}

/// A guard trip that a contact set re-detected within the step can remove: the re-detected
/// depth exceeds what the step's own frozen contact predicted by more than half the per-step
/// limit, or the node was not in the set. (A depth the linearised law predicted is the gap
/// law's own penetration: a new contact set does not change it, a shorter step does.)
fn frame_error(e: &GrancdError) -> bool {
    match e {
        GrancdError::PenetrationCreated {
            depth,
            predicted_depth,
            limit,
            ..
        } => predicted_depth.is_nan() || depth - predicted_depth.max(0.0) > 0.5 * limit,
        _ => false,
    }
}

/// Penetration of an end-of-step geometry: deepest, deepest increase, deepest among the nodes
/// that went deeper, and where.
struct PenetrationMeasures {
    deepest: f64,
    created: f64,
    worst_created: usize,
    deepest_deepened: f64,
    worst_deepened: usize,
}

/// A node deepened by less than this fraction of the per-step limit counts as not deepened
/// (round-off and the gap law's slow decay must not trip the guard on the total depth).
const DEEPENING_FRACTION: f64 = 0.1;

/// Deepest penetration of `now` and deepest increase over `before` (contacts matched by key;
/// both lists sorted by key, as the detector returns them). NaN gaps propagate.
fn penetration_measures(
    now: &[Contact],
    before: &[Contact],
    deepening: f64,
) -> PenetrationMeasures {
    let mut m = PenetrationMeasures {
        deepest: 0.0,
        created: 0.0,
        worst_created: 0,
        deepest_deepened: 0.0,
        worst_deepened: 0,
    };
    let mut j = 0;
    for (i, c) in now.iter().enumerate() {
        let depth = -c.gap;
        m.deepest = nan_max(m.deepest, depth);
        let key = c.key();
        while j < before.len() && before[j].key() < key {
            j += 1;
        }
        let earlier = match before.get(j) {
            Some(b) if b.key() == key => (-b.gap).max(0.0),
            _ => 0.0,
        };
        let increase = depth - earlier;
        if above(increase, m.created) {
            m.worst_created = i;
        }
        m.created = nan_max(m.created, increase);
        if above(increase, deepening) && above(depth, m.deepest_deepened) {
            m.worst_deepened = i;
            m.deepest_deepened = nan_max(m.deepest_deepened, depth);
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A control whose velocity tolerance is the floor: a tenth of the contact tolerance.
    fn control() -> NewtonControl {
        let params = SolverParams {
            newton_tol_v: 1e-6,
            ..Default::default()
        };
        let tp = ThetaParams {
            tol_v: params.newton_tol_v,
            tol_r: params.newton_tol_r,
            max_iter: params.newton_max_iter,
            ..Default::default()
        };
        let mut c = NewtonControl::new(&params, &tp);
        c.contact_tolerance(14); // the last iteration always solves at the full tolerance
        c
    }

    #[test]
    fn the_velocity_tolerance_is_never_below_a_tenth_of_the_contact_tolerance() {
        let params = SolverParams::default();
        let tp = |tol_v| ThetaParams {
            tol_v,
            ..Default::default()
        };
        assert_eq!(NewtonControl::new(&params, &tp(1e-5)).velocity_tol, 1e-5);
        assert!((NewtonControl::new(&params, &tp(1e-8)).velocity_tol - 1.666e-6).abs() < 1e-12);
    }

    #[test]
    fn the_last_update_is_tested_against_the_tolerance() {
        let mut c = control();
        assert!((c.velocity_tol - 1.666e-6).abs() < 1e-12);
        assert!(!c.converged(1.2, 2.5e-4));
        assert!(!c.converged(7.9e-3, 3.0e-6));
        // ratios 6.6e-3 and 8.2e-3: the error left is 8.2e-3/(1 − 8.2e-3) × 6.5e-5 = 5.4e-7
        assert!(c.converged(6.5e-5, 3.0e-8));
        // the same updates with the residual not yet solved do not stop
        let mut c = control();
        assert!(!c.converged(1.2, 2.5e-4));
        assert!(!c.converged(7.9e-3, 3.0e-6));
        assert!(!c.converged(6.5e-5, 3.0e-6));
    }

    #[test]
    fn the_estimate_needs_two_fast_contractions() {
        // one ratio only (it compares with the predictor's update): the update itself is tested
        let mut c = control();
        assert!(!c.converged(1.0, 1e-3));
        assert!(!c.converged(1e-5, 3.0e-8));
        assert!(c.converged(1.5e-6, 3.0e-8));
        // a slow second ratio (0.5) disables the estimate: 2.5e-6 itself is above 1.67e-6
        let mut c = control();
        assert!(!c.converged(1.0, 1e-3));
        assert!(!c.converged(5e-6, 3.0e-8));
        assert!(!c.converged(2.5e-6, 3.0e-8));
        // ... and stays disabled: the largest ratio of the step (now 0.8) decides
        assert!(!c.converged(2.0e-6, 3.0e-8));
        assert!(c.converged(1.6e-6, 3.0e-8));
    }

    fn node_contact(candidate: usize, node: usize, antagonist: usize, gap: f64) -> Contact {
        Contact {
            candidate,
            node,
            antagonist: Antagonist::Particle {
                particle: antagonist,
                seg_start: 0,
                seg_end: 1,
                xi: 0.5,
            },
            normal: [0.0, 1.0],
            tangent: [1.0, 0.0],
            gap,
            friction: 0.0,
            second: false,
        }
    }

    #[test]
    fn a_trip_is_a_frame_error_when_the_linearised_contact_did_not_predict_it() {
        let trip = |depth: f64, predicted_depth: f64| GrancdError::PenetrationCreated {
            step: Some(1),
            contact: String::new(),
            increase: depth,
            depth,
            predicted_depth,
            limit: 2.18e-6,
        };
        // the gap law's own penetration (a trip of the shared 100-disk packing): cut, not re-solved
        assert!(!frame_error(&trip(4.209e-6, 4.195e-6)));
        // the linearised contact held the node on the surface: the frame missed 7.4e-6 m
        assert!(frame_error(&trip(7.419e-6, -1.5e-12)));
        assert!(frame_error(&trip(4.209e-6, 4.209e-6 - 1.2e-6)));
        assert!(!frame_error(&trip(4.209e-6, 4.209e-6 - 1.0e-6)));
        // the node was not in the step's contact set
        assert!(frame_error(&trip(3e-6, f64::NAN)));
        let other = GrancdError::NewtonNotConverged {
            step: Some(1),
            iterations: 15,
            residual: 1.0,
        };
        assert!(!frame_error(&other));
    }

    #[test]
    fn penetration_created_is_measured_per_node() {
        let before = [
            node_contact(1, 3, 0, -2e-6),
            node_contact(1, 4, 0, 1e-6),
            node_contact(2, 0, 1, -5e-6),
        ];
        let now = [
            node_contact(1, 3, 0, -3e-6),   // 1e-6 deeper than before
            node_contact(1, 4, 0, -0.5e-6), // from open to 0.5e-6 deep
            node_contact(1, 5, 0, -1.5e-6), // new contact, 1.5e-6 deep: the worst increase
            node_contact(2, 0, 1, -4e-6),   // deepest, but less deep than before
        ];
        let m = penetration_measures(&now, &before, 0.2e-6);
        assert_eq!(m.deepest, 4e-6);
        assert!((m.created - 1.5e-6).abs() < 1e-18, "{}", m.created);
        assert_eq!(m.worst_created, 2);
        // of the nodes that went deeper by more than 0.2e-6, node 3 is the deepest
        assert_eq!((m.deepest_deepened, m.worst_deepened), (3e-6, 0));
        // nothing touching: no penetration
        let m = penetration_measures(&[], &before, 0.2e-6);
        assert_eq!((m.deepest, m.created), (0.0, 0.0));
        // a NaN gap is never hidden
        let m = penetration_measures(&[node_contact(1, 3, 0, f64::NAN)], &before, 0.2e-6);
        assert!(m.deepest.is_nan() && m.created.is_nan());
    }

    #[test]
    fn residual_and_nan_block_convergence() {
        let mut c = control();
        assert!(!c.converged(1e-2, 1e-9));
        assert!(!c.converged(1e-8, 2e-6)); // velocity fine, residual above 1e-6
        assert!(!c.converged(f64::NAN, 1e-9));
        assert!(!c.converged(1e-9, f64::NAN));
    }
}
