//! Every knob of a contact-dynamics run in two structs, with their defaults and validation: the
//! solver's ([`SolverParams`], the `[solver]` section) and the contact law's coefficients
//! ([`ContactParams`], `[contact]`). Each knob is named, typed and documented once in
//! [`super::schema`], from which the binding builds `grancd.SolverParams` and the `[contact]`
//! section, and the configuration reference (docs/configuration.md) is generated.

use crate::contact::check_friction;
use crate::error::{GrancdError, Result};
use crate::solver::{ContactLaw, NlgsParams};

/// The Newton predictor v⁰ of a particle's step.
///
/// Under θ = ½ the contact nodes of a jammed packing ring from step to step (the scheme does
/// not damp the highest modes), so v_{n+1} is often closer to v_{n−1} than to v_n, while a
/// particle driven smoothly keeps its trend. `Adaptive` fits one factor α per particle to its
/// last two accepted increments d_n = v_n − v_{n−1}, d_{n−1}: α = d_n·d_{n−1} / |d_{n−1}|²
/// clipped to [−1, 1] (−1 for a period-2 oscillation, +1 for a constant trend), and starts at
/// v_n + α d_n. It changes where Newton starts, not what it converges to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Predictor {
    /// v⁰ = v_n.
    Constant,
    /// v⁰ = v_n + α (v_n − v_{n−1}), α fitted per particle (v_n until two steps are known).
    Adaptive,
}

/// How a cut step grows back (`SolverParams::dt_regrow`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RegrowPolicy {
    /// After `dt_regrow_after` good steps the step grows by `dt_regrow_factor`; with
    /// `dt_regrow_after = 0` every interval of dt is first tried at dt.
    #[default]
    Steps,
    /// Whole intervals of dt, each first tried at a start size that halves after a cut
    /// interval and doubles back after a learnt number of clean ones, at most
    /// `dt_regrow_after` (see `integrator/regrow.rs`).
    Backoff,
}

/// Parameters of the Moreau–Jean integrator, the Newton loop, detection and the contact solver.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverParams {
    /// Time step h (s).
    pub dt: f64,
    /// θ of the Moreau–Jean scheme, in [0.5, 1].
    pub theta: f64,
    /// Newton: scaled max-norm tolerances on the velocity change and on the residual.
    pub newton_tol_v: f64,
    pub newton_tol_r: f64,
    pub newton_max_iter: usize,
    /// Velocity scale of the velocity test (m/s); 0 means "use the wall speed".
    pub newton_v_ref: f64,
    /// Smallest admissible element J; below it the Newton update is backtracked.
    pub j_min: f64,
    /// Refactorise every particle at every Newton iteration (reference mode).
    pub full_newton: bool,
    /// Modified Newton: refresh a particle's iteration matrix when its deformation changed by
    /// more than this (max over elements of |F − F_ref|) since its last refresh ...
    pub refresh_delta_f: f64,
    /// ... or every this many steps ...
    pub refresh_every: u64,
    /// ... or when the Newton contraction ratio exceeded this in the previous iteration.
    pub refresh_contraction: f64,
    /// Contact solver knobs. The integrator checks a full-tolerance solve every 5 sweeps, not
    /// LMGC90's 10 (the solver's own default): in a jammed packing every such solve stopped at
    /// its first check, and judged over five packings the earlier stop, with `newton_tol_v` =
    /// 1e-5 and the adaptive predictor, moves neither σ_yy/E*(Φ) nor Φ_J nor Z
    /// (docs/method.md#defaults).
    pub nlgs: NlgsParams,
    /// Inexact Newton: loose contact tolerance while the bulk residual is large (§4.8).
    pub inexact_newton: bool,
    /// An inexact contact solve (tolerance looser than `nlgs.tol`) is checked every this many
    /// sweeps instead of every `nlgs.check_every`: its tolerance is loose by design and the step
    /// converges only after a solve at the full tolerance, checked at the usual cadence, so an
    /// early stop costs nothing, while checking only after ten sweeps made the loose tolerance
    /// moot (every solve of a jammed packing stopped at its first check). 4 took a 100-disk
    /// packing at Φ = 0.86 from 35 to 23 sweeps per step with the same Newton iterations (2: 22
    /// sweeps but 3.8 instead of 3.5 iterations).
    pub inexact_check_every: usize,
    /// Where each particle's Newton loop starts (see [`Predictor`]).
    pub predictor: Predictor,
    /// When even v_n would invert an element at the full step, start a particle's Newton loop
    /// from v_n moved toward −(1 − θ)/θ v_n (the velocity that keeps q = q_n) until no element
    /// inverts, instead of rejecting and cutting the step. Under θ = ½ a mesh-scale mode of a
    /// boundary node can ring at metres per second in a packing compressed at centimetres per
    /// second; such a mode reverses within the step, so q_n + h v_n inverts its element while the
    /// step's solution does not. Off by default: it changes the trajectory of every run whose
    /// steps were cut that way (`StepReport::reversed_starts` counts where it acts).
    pub reversed_start: bool,
    /// Velocity-level interaction law and gap multiplier.
    pub contact_law: ContactLaw,
    pub gap_scale: f64,
    /// Alert distance of detection (m); 0 means 0.25 × the shortest boundary segment.
    pub alert_distance: f64,
    /// Detect both directions of every particle pair.
    pub symmetric_detection: bool,
    /// A node near a concave antagonist vertex (within the alert distance of it) where the
    /// boundary turns inward by at least this angle (rad) is held against both segments of
    /// the vertex, not only the nearer one: outside a concave vertex is outside both lines,
    /// and a node held against one of them can cross the other within a step, unseen by the
    /// step's frozen frames (docs/method.md#concave-vertices). 0 turns it off.
    pub concave_vertex_turn: f64,
    /// A step that pushes a boundary node deeper (measured on the end-of-step geometry,
    /// re-detected) by more than this fraction of the shortest boundary segment, or pushes it
    /// further in to more than twice that, is rejected and cut; at the smallest step it is
    /// accepted and counted in `StepReport::unguarded`. 0 turns the guard off. Existing
    /// penetration only decays under the gap law, so the guard is on what a step adds, never on
    /// a depth the step did not increase (that would stall the run).
    pub penetration_guard: f64,
    /// Step-size control: smallest step as a fraction of `dt`, and regrowth. With
    /// `dt_regrow_after = 0` a rejected step is completed in halved sub-steps
    /// within its own interval of `dt` and the next step starts at `dt` again, so that
    /// [`super::ContactSystem::advance`] always covers whole intervals (outputs stay on the dt grid
    /// and a rejection costs one extra sub-step, not a run of short steps). Otherwise (the
    /// default, 20) the step stays cut and grows by `dt_regrow_factor` after every
    /// `dt_regrow_after` good steps: retrying dt right after a hard impact lost one run of the
    /// 25-disk benchmark packing (an element inverted at every step size), which the gradual
    /// regrowth survives.
    pub dt_min_factor: f64,
    pub dt_regrow_after: u64,
    pub dt_regrow_factor: f64,
    /// [`RegrowPolicy::Backoff`] covers whole intervals like `dt_regrow_after = 0`, but starts
    /// an interval at the size the last ones could take; `dt_regrow_after` is then the longest
    /// wait, in intervals, before it tries the doubled size.
    pub dt_regrow: RegrowPolicy,
    /// A step whose free velocity exceeds this many times the larger of the reference velocity
    /// and the fastest nodal speed at the start of the step is rejected and cut
    /// (docs/method.md#step-control, impacts).
    pub max_velocity_ratio: f64,
    /// Body force per unit mass (m/s²).
    pub gravity: [f64; 2],
}

impl Default for SolverParams {
    fn default() -> Self {
        SolverParams {
            dt: 1.0179e-4,
            theta: 0.5,
            newton_tol_v: 1e-5,
            newton_tol_r: 1e-6,
            newton_max_iter: 15,
            newton_v_ref: 0.0,
            j_min: 0.05,
            full_newton: false,
            refresh_delta_f: 0.02,
            refresh_every: 50,
            refresh_contraction: 0.25,
            nlgs: NlgsParams {
                check_every: 5,
                ..NlgsParams::default()
            },
            inexact_newton: true,
            inexact_check_every: 4,
            predictor: Predictor::Adaptive,
            reversed_start: false,
            contact_law: ContactLaw::GapSgr,
            gap_scale: 1.0,
            alert_distance: 0.0,
            symmetric_detection: false,
            concave_vertex_turn: 0.0,
            penetration_guard: 0.005,
            dt_min_factor: 1.0 / 16.0,
            dt_regrow_after: 20,
            dt_regrow_factor: 1.5,
            dt_regrow: RegrowPolicy::Steps,
            max_velocity_ratio: 1e4,
            gravity: [0.0, 0.0],
        }
    }
}

fn check(ok: bool, name: &str, value: impl std::fmt::Display, allowed: &str) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(GrancdError::invalid_parameter(name, value, allowed))
    }
}

fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

/// The Coulomb coefficients of the `[contact]` section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactParams {
    /// Between particles (the paper's μ_f; its middle value is the default).
    pub friction: f64,
    /// Between particles and the walls of the box (frictionless in the paper). A wall built by
    /// hand carries its own coefficient, checked by the same rule ([`check_friction`]).
    pub wall_friction: f64,
}

impl Default for ContactParams {
    fn default() -> Self {
        ContactParams {
            friction: 0.2,
            wall_friction: 0.0,
        }
    }
}

impl ContactParams {
    /// Both coefficients in range, else an error naming the key.
    pub fn validate(&self) -> Result<()> {
        check_friction("contact.friction", self.friction)?;
        check_friction("contact.wall_friction", self.wall_friction)
    }
}

impl SolverParams {
    /// Every value in range, else an error naming the parameter, its value and the range.
    pub fn validate(&self) -> Result<()> {
        check(
            positive(self.dt),
            "solver.dt",
            self.dt,
            "0 < dt (s), finite",
        )?;
        check(
            (0.5..=1.0).contains(&self.theta),
            "solver.theta",
            self.theta,
            "0.5 <= theta <= 1",
        )?;
        check(
            positive(self.newton_tol_v),
            "solver.newton_tol_v",
            self.newton_tol_v,
            "0 < newton_tol_v",
        )?;
        check(
            positive(self.newton_tol_r),
            "solver.newton_tol_r",
            self.newton_tol_r,
            "0 < newton_tol_r",
        )?;
        check(
            self.newton_max_iter >= 1,
            "solver.newton_max_iter",
            self.newton_max_iter,
            ">= 1",
        )?;
        check(
            self.newton_v_ref.is_finite() && self.newton_v_ref >= 0.0,
            "solver.newton_v_ref",
            self.newton_v_ref,
            ">= 0 (0 = wall speed)",
        )?;
        check(
            self.j_min > 0.0 && self.j_min < 1.0,
            "solver.j_min",
            self.j_min,
            "0 < j_min < 1",
        )?;
        check(
            positive(self.refresh_delta_f),
            "solver.refresh_delta_f",
            self.refresh_delta_f,
            "0 < refresh_delta_f",
        )?;
        check(
            self.refresh_every >= 1,
            "solver.refresh_every",
            self.refresh_every,
            ">= 1",
        )?;
        check(
            positive(self.refresh_contraction),
            "solver.refresh_contraction",
            self.refresh_contraction,
            "0 < refresh_contraction",
        )?;
        // The contact solver names its knobs `nlgs.<knob>`; here they are `solver.nlgs_<knob>`.
        self.nlgs.validate().map_err(|e| match e {
            GrancdError::InvalidParameter {
                name,
                value,
                allowed,
            } => GrancdError::InvalidParameter {
                name: format!("solver.{}", name.replacen("nlgs.", "nlgs_", 1)),
                value,
                allowed,
            },
            other => other,
        })?;
        check(
            self.inexact_check_every >= 1,
            "solver.nlgs_inexact_check_every",
            self.inexact_check_every,
            ">= 1",
        )?;
        check(
            positive(self.gap_scale),
            "solver.gap_scale",
            self.gap_scale,
            "0 < gap_scale",
        )?;
        check(
            self.alert_distance.is_finite() && self.alert_distance >= 0.0,
            "solver.alert_distance",
            self.alert_distance,
            ">= 0 (m; 0 = a quarter of the shortest boundary segment)",
        )?;
        check(
            self.concave_vertex_turn.is_finite()
                && (0.0..std::f64::consts::FRAC_PI_2).contains(&self.concave_vertex_turn),
            "solver.concave_vertex_turn",
            self.concave_vertex_turn,
            "0 <= concave_vertex_turn < pi/2 (rad; 0 = off)",
        )?;
        check(
            self.penetration_guard.is_finite() && (0.0..1.0).contains(&self.penetration_guard),
            "solver.penetration_guard",
            self.penetration_guard,
            "0 <= penetration_guard < 1 (fraction of the shortest boundary segment; 0 = off)",
        )?;
        check(
            self.dt_min_factor > 0.0 && self.dt_min_factor <= 1.0,
            "solver.dt_min_factor",
            self.dt_min_factor,
            "0 < dt_min_factor <= 1",
        )?;
        check(
            self.dt_regrow_factor >= 1.0 && self.dt_regrow_factor.is_finite(),
            "solver.dt_regrow_factor",
            self.dt_regrow_factor,
            ">= 1",
        )?;
        check(
            positive(self.max_velocity_ratio),
            "solver.max_velocity_ratio",
            self.max_velocity_ratio,
            "> 0",
        )?;
        check(
            self.gravity.iter().all(|g| g.is_finite()),
            "solver.gravity",
            format!("{:?}", self.gravity),
            "finite",
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_the_spec() {
        let p = SolverParams::default();
        p.validate().unwrap();
        assert_eq!(p.dt, 1.0179e-4);
        assert_eq!(p.theta, 0.5);
        assert_eq!(p.nlgs.tol, 1.666e-5);
    }

    #[test]
    fn out_of_range_values_are_named() {
        let p = SolverParams {
            theta: 0.4,
            ..Default::default()
        };
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "invalid value for `solver.theta`: 0.4 (allowed: 0.5 <= theta <= 1)"
        );
        let p = SolverParams {
            dt: -1.0,
            ..Default::default()
        };
        assert!(p.validate().unwrap_err().to_string().contains("solver.dt"));
    }

    #[test]
    fn friction_coefficients_are_non_negative_and_finite() {
        ContactParams::default().validate().unwrap();
        let p = ContactParams {
            wall_friction: -0.1,
            ..Default::default()
        };
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "invalid value for `contact.wall_friction`: -0.1 (allowed: 0 <= contact.wall_friction, \
             finite)"
        );
        let p = ContactParams {
            friction: f64::INFINITY,
            ..Default::default()
        };
        assert!(p
            .validate()
            .unwrap_err()
            .to_string()
            .contains("contact.friction"));
        assert!(check_friction("contact.friction", 0.0).is_ok());
    }
}
