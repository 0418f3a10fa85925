//! Contact geometry: rigid walls, broad phase, node-to-segment narrow phase, and the contact
//! records that the solver consumes.
//!
//! Conventions shared with `solver` and the integrator (docs/method.md#detection):
//! - every particle's boundary is a closed counter-clockwise polyline of `n_b` nodes; boundary node
//!   `k` owns the boundary degrees of freedom `2k` (x) and `2k + 1` (y). The boundary compliance
//!   `G_p` of a particle and its boundary velocity/impulse vectors use exactly this ordering;
//! - local vectors are ordered `(t, n)`: `U = (U_t, U_n)`, `P = (P_t, P_n)`, with `t = (n_y, -n_x)`;
//! - `P_n > 0` is compression; the candidate node receives `+P`, the antagonist `-P` split over
//!   its segment nodes with weights `1 - xi` and `xi`.

//!
//! Pipeline per step: [`Detector::detect`] computes particle AABBs (inflated by the alert
//! distance), overlapping pairs from a parry2d-f64 Bvh ([`BroadPhase`]), particle–wall candidates,
//! then node-to-segment contacts ([`narrow`]) and node-to-wall contacts ([`Wall::detect_node`]).
//! [`WarmStart`] carries impulses from one step to the next.

pub mod broad;
mod detect;
mod geom;
pub mod narrow;
mod record;
pub mod wall;
mod warm;

pub use broad::{brute_force_pairs, Aabb2, BroadPhase};
pub use detect::{detect, DetectionParams, DetectionStats, Detector};
pub use narrow::{detect_node, NodeGeometry};
pub use record::{Antagonist, Contact, ContactKey, ContactKind};
pub use wall::{box_walls, Wall};
pub use warm::WarmStart;

use crate::error::{GrancdError, Result};

/// A Coulomb coefficient named `key` is finite and ≥ 0 (μ = 0 is frictionless): the one rule for
/// the particles' coefficient, the walls' and the `[contact]` section's.
pub fn check_friction(key: &str, mu: f64) -> Result<()> {
    if mu.is_finite() && mu >= 0.0 {
        Ok(())
    } else {
        Err(GrancdError::invalid_parameter(
            key,
            mu,
            format!("0 <= {key}, finite"),
        ))
    }
}
