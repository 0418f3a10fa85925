//! Finite elements of one particle (docs/method.md#theta-method): validated T3 meshes, element
//! kernels, per-particle bodies (assembly into a sparsity pattern shared per mesh connectivity),
//! sparse Cholesky with shared symbolic analysis and boundary compliance, a static Newton solver,
//! and the pieces of the Moreau–Jean θ-step that the contact integrator calls per particle.
//!
//! DOF convention everywhere: node-major `(x0, y0, x1, y1, …)`; boundary node `k` (k-th entry of
//! the mesh's counter-clockwise boundary list) owns the boundary DOFs `2k` (x), `2k+1` (y).

pub mod body;
pub mod cholesky;
pub mod element;
pub mod mesh;
pub mod newton;
pub mod stepper;
pub mod template;

pub use body::{Body, BodyOptions, ElementKind, MassKind, Topology};
pub use cholesky::{CholeskyFactor, FactorVariant, SymbolicFactor};
pub use element::{Matrix6, ReferenceTriangle};
pub use mesh::Mesh;
pub use newton::{solve_static, StaticParams, StaticReport};
pub use stepper::{BodyStepper, ResidualNorms, StepEnergy, ThetaParams, ThetaReport};
pub use template::{bodies_from_templates, MeshTemplate};
