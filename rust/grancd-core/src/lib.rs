//! grancd-core: finite-strain neo-Hookean finite elements and nonsmooth contact dynamics
//! (Moreau–Jean time stepping, NLGS contact solver) for 2D assemblies of soft disks.
//!
//! Pure Rust: nothing here knows about Python, so `cargo test` needs no interpreter.
//! The pyo3 crate `grancd-py` only converts arrays and maps [`GrancdError`] to Python exceptions.

pub mod contact;
pub mod error;
pub mod fem;
pub mod integrator;
pub mod material;
pub mod numeric;
pub mod simd;
pub mod solver;

pub use error::{GrancdError, Result};
