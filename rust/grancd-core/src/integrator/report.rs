//! Counters of one step and of a whole run, read by Python after each chunk of steps.

/// Force of the particles on one wall over the last step (impulse / h), N per metre of thickness.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WallForce {
    /// Force vector on the wall.
    pub force: [f64; 2],
    /// Sum of the normal contact forces (compression positive).
    pub normal_force: f64,
    /// Contacts with this wall.
    pub contacts: usize,
}

/// Convergence of one Newton iteration of a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NewtonIteration {
    /// Largest scaled velocity change ‖Δv‖∞ / max(‖v‖∞, v_ref) over the particles.
    pub velocity_change: f64,
    /// Largest scaled residual ‖R(v) − Bᵀ R_p‖∞ / scale over the particles.
    pub residual: f64,
    /// NLGS sweeps and iteration-matrix refreshes of this iteration.
    pub nlgs_sweeps: u32,
    pub refactorisations: u32,
}

/// What one accepted step did and what it cost.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepReport {
    /// Index of the step (1 for the first) and the time at its end.
    pub step: u64,
    pub time: f64,
    /// Time step used.
    pub dt: f64,
    /// Attempts rejected before this one (step cut in half each time) and why the last was.
    pub rejections: u32,
    pub last_rejection: Option<String>,
    pub newton_iterations: u32,
    /// Scaled velocity change and residual of the last Newton iteration.
    pub newton_velocity_change: f64,
    pub newton_residual: f64,
    pub halvings: u32,
    /// Particles whose Newton loop started behind v_n (`SolverParams::reversed_start`, or
    /// `rescued`).
    pub reversed_starts: u32,
    /// The step was tried at the smallest step size, an element inverted, and it was solved
    /// on a last try started behind v_n (with `reversed_start` off; without it the run ends).
    pub rescued: bool,
    /// Every Newton iteration of the step, in order.
    pub newton_trace: Vec<NewtonIteration>,
    /// Numeric factorisations of iteration matrices and boundary-compliance computations.
    pub refactorisations: u32,
    pub compliance_updates: u32,
    /// Iteration matrices that were not SPD and needed a mass shift (flagged,
    /// docs/method.md#step-control).
    pub shifted_factorisations: u32,
    /// NLGS sweeps summed over the Newton iterations, and number of NLGS solves.
    pub nlgs_sweeps: u64,
    pub nlgs_solves: u32,
    /// Natural-map residual of the last contact solve.
    pub law_residual: f64,
    pub contacts: usize,
    /// Contacts with P_n > 0.
    pub active_contacts: usize,
    /// Deepest penetration on the end-of-step geometry, re-detected with the step's detection
    /// rules, m (0 if none).
    pub max_penetration: f64,
    /// Deepest increase of a node's penetration over the end of the previous step, m.
    pub new_penetration: f64,
    /// 1 if this step exceeded the penetration guard at the smallest step and was accepted.
    pub unguarded: u32,
    /// 1 if the guard found end-of-step penetration that the step's frozen contact frames did
    /// not predict, and the step was re-solved, at the same h, on a contact set re-detected on
    /// its end geometry.
    pub relinearisations: u32,
    pub energy: EnergyBalance,
    pub wall_forces: Vec<WallForce>,
    /// Wall-clock seconds per stage.
    pub time_detection: f64,
    pub time_bulk: f64,
    pub time_factorisation: f64,
    pub time_free_velocity: f64,
    pub time_nlgs: f64,
    /// The part of `time_nlgs` spent in contact-solver sweeps (the rest: building the solver
    /// form, free velocities, impulses onto the boundaries).
    pub time_nlgs_sweeps: f64,
    pub time_update: f64,
    pub time_total: f64,
}

/// Energy budget of a step (J per metre of thickness), summed over particles and contacts. With
/// v_m = (v_n + v_{n+1})/2 and the contact velocities U = H v on the step's frozen frames:
/// `wall_work + external_work = kinetic_change + elastic_change + friction_dissipation +
/// normal_dissipation + impact_dissipation + numerical_dissipation` up to the Newton residual
/// (ρᵀ v_m), because every term is computed from its own definition:
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyBalance {
    /// Work of the walls on the particles: Σ over wall contacts of the impulse · wall velocity.
    pub wall_work: f64,
    /// h f_extᵀ v_m (gravity, nodal loads).
    pub external_work: f64,
    pub kinetic_change: f64,
    pub elastic_change: f64,
    /// −Σ P_t U_t(v_{n+1}): μ P_n |U_t| at sliding contacts, 0 at sticking ones.
    pub friction_dissipation: f64,
    /// −Σ P_n U_n(v_{n+1}) = Σ P_n e: the gap law's work, negative where it pushes a penetrated
    /// node back out (energy put in).
    pub normal_dissipation: f64,
    /// ½ Σ P·(U(v_{n+1}) − U(v_n)): what the velocity jumps of the step take (a perfectly
    /// inelastic impact loses ½ m ΔU² here).
    pub impact_dissipation: f64,
    /// Σ_p h f_int,θᵀ v_m − ΔW_p: the θ-scheme's own dissipation (for θ = ½ the trapezoidal
    /// rule's error, third order in the step; positive for θ > ½).
    pub numerical_dissipation: f64,
}

impl EnergyBalance {
    pub fn add(&mut self, o: &EnergyBalance) {
        self.wall_work += o.wall_work;
        self.external_work += o.external_work;
        self.kinetic_change += o.kinetic_change;
        self.elastic_change += o.elastic_change;
        self.friction_dissipation += o.friction_dissipation;
        self.normal_dissipation += o.normal_dissipation;
        self.impact_dissipation += o.impact_dissipation;
        self.numerical_dissipation += o.numerical_dissipation;
    }

    /// Work in minus energy stored and dissipated: the Newton residual's share, ≈ 0.
    pub fn residual(&self) -> f64 {
        self.wall_work + self.external_work
            - self.kinetic_change
            - self.elastic_change
            - self.friction_dissipation
            - self.normal_dissipation
            - self.impact_dissipation
            - self.numerical_dissipation
    }
}

/// Totals over all accepted steps since the simulation was created.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunCounters {
    pub steps: u64,
    pub rejections: u64,
    /// Rejected steps by the failure that cut them, indexed by [`super::RejectionCause`].
    pub rejections_by_cause: [u64; super::RejectionCause::COUNT],
    pub newton_iterations: u64,
    pub refactorisations: u64,
    pub compliance_updates: u64,
    pub shifted_factorisations: u64,
    pub nlgs_sweeps: u64,
    pub nlgs_solves: u64,
    pub max_penetration: f64,
    pub new_penetration: f64,
    pub unguarded: u64,
    /// Accepted steps re-solved on a contact set re-detected on their end geometry.
    pub relinearisations: u64,
    pub reversed_starts: u64,
    /// Steps solved on a last try from behind v_n (see [`StepReport::rescued`]).
    pub rescued: u64,
    pub time_detection: f64,
    pub time_bulk: f64,
    pub time_factorisation: f64,
    pub time_free_velocity: f64,
    pub time_nlgs: f64,
    /// The part of `time_nlgs` spent in contact-solver sweeps (the rest: building the solver
    /// form, free velocities, impulses onto the boundaries).
    pub time_nlgs_sweeps: f64,
    pub time_update: f64,
    pub time_total: f64,
}

impl RunCounters {
    pub fn add(&mut self, r: &StepReport) {
        self.steps += 1;
        self.newton_iterations += r.newton_iterations as u64;
        self.refactorisations += r.refactorisations as u64;
        self.compliance_updates += r.compliance_updates as u64;
        self.shifted_factorisations += r.shifted_factorisations as u64;
        self.nlgs_sweeps += r.nlgs_sweeps;
        self.nlgs_solves += r.nlgs_solves as u64;
        self.max_penetration = crate::numeric::nan_max(self.max_penetration, r.max_penetration);
        self.new_penetration = crate::numeric::nan_max(self.new_penetration, r.new_penetration);
        self.unguarded += r.unguarded as u64;
        self.relinearisations += r.relinearisations as u64;
        self.reversed_starts += r.reversed_starts as u64;
        self.rescued += r.rescued as u64;
        self.time_detection += r.time_detection;
        self.time_bulk += r.time_bulk;
        self.time_factorisation += r.time_factorisation;
        self.time_free_velocity += r.time_free_velocity;
        self.time_nlgs += r.time_nlgs;
        self.time_nlgs_sweeps += r.time_nlgs_sweeps;
        self.time_update += r.time_update;
        self.time_total += r.time_total;
    }
}

/// Sums and maxima over the accepted steps since the last [`super::ContactSystem::take_interval`]:
/// what an output that stands for a whole interval reports (wall stresses as impulse over
/// duration, the worst penetration of any step, the solver work done).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IntervalCounters {
    pub steps: u64,
    /// Σ h over the steps (s).
    pub duration: f64,
    pub rejections: u64,
    pub newton_iterations: u64,
    pub nlgs_sweeps: u64,
    pub refactorisations: u64,
    /// Largest end-of-step penetration of any step, and largest increase in one step (m).
    pub max_penetration: f64,
    pub new_penetration: f64,
    pub unguarded: u64,
    pub rescued: u64,
    pub energy: EnergyBalance,
    /// Impulse of the particles on each wall (N·s per metre of thickness): vector and normal.
    pub wall_impulse: Vec<[f64; 2]>,
    pub wall_normal_impulse: Vec<f64>,
}

impl IntervalCounters {
    pub fn add(&mut self, r: &StepReport) {
        self.steps += 1;
        self.duration += r.dt;
        self.rejections += r.rejections as u64;
        self.newton_iterations += r.newton_iterations as u64;
        self.nlgs_sweeps += r.nlgs_sweeps;
        self.refactorisations += r.refactorisations as u64;
        self.max_penetration = crate::numeric::nan_max(self.max_penetration, r.max_penetration);
        self.new_penetration = crate::numeric::nan_max(self.new_penetration, r.new_penetration);
        self.unguarded += r.unguarded as u64;
        self.rescued += r.rescued as u64;
        self.energy.add(&r.energy);
        let n = r.wall_forces.len();
        self.wall_impulse.resize(n, [0.0; 2]);
        self.wall_normal_impulse.resize(n, 0.0);
        for (w, f) in r.wall_forces.iter().enumerate() {
            self.wall_impulse[w][0] += f.force[0] * r.dt;
            self.wall_impulse[w][1] += f.force[1] * r.dt;
            self.wall_normal_impulse[w] += f.normal_force * r.dt;
        }
    }
}
