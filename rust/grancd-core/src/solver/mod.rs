//! Contact solver: exact local Signorini–Coulomb solver, NLGS on the condensed boundary
//! compliance (plain, pair-block, colour-parallel), LMGC90 convergence norms, and a
//! stored-Delassus reference NLGS for small systems (docs/method.md#nlgs,
//! docs/method.md#contact-law, docs/verification.md#contact-solver).
//!
//! Typical use by the integrator (one Newton iteration `k` of a step; the contact set is frozen
//! within the step, `changed[p]`: `G_p` was recomputed in this iteration):
//! ```ignore
//! let problem = ContactProblem::new(&contacts, &compliance, &u_free, h);
//! let report = if k == 0 {
//!     solver.solve(&problem, &mut impulses)?                 // impulses: warm start in, result out
//! } else {
//!     solver.solve_updated(&problem, &mut impulses, &changed)? // same result, W mostly reused
//! };
//! let report = report.into_result(&contacts)?;               // or decide yourself on non-convergence
//! let c = solver.boundary_corrections();                      // c_p = G_p R_p, boundary DOFs
//! let r = boundary_impulses(&contacts, &impulses, &n_bd)?;    // R_p, for the interior solve
//! ```

pub mod delassus;
pub mod local;
pub mod nlgs;
mod prepared;
pub mod problem;
pub mod rng;

pub use delassus::{assemble_delassus, DelassusSolver};
pub use local::{natural_map_residual, project_coulomb, solve_local, LocalSolution, LocalStatus};
pub use nlgs::{
    ConvergenceNorm, ConvergenceNorms, NlgsParams, NlgsReport, NlgsSolver, NlgsVariant,
    SweepDirection,
};
pub use problem::{
    boundary_impulses, boundary_velocity_corrections, describe_contact, ContactLaw, ContactProblem,
};
pub use rng::SplitMix64;
