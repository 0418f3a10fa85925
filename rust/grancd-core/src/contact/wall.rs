//! Rigid walls (half-planes) and node-to-wall detection (docs/method.md#detection).

use super::check_friction;
use super::geom::{dot, sub};
use super::record::{Antagonist, Contact};
use crate::error::{GrancdError, Result};

/// Index of the bottom wall in [`box_walls`].
pub const BOTTOM: usize = 0;
/// Index of the top (driven) wall in [`box_walls`].
pub const TOP: usize = 1;
/// Index of the left wall in [`box_walls`].
pub const LEFT: usize = 2;
/// Index of the right wall in [`box_walls`].
pub const RIGHT: usize = 3;

/// A rigid half-plane `{x : (x - point) . normal >= 0}` (the admissible side), moving rigidly
/// with `velocity`. `normal` is unit and points into the admissible region (into the box).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    pub point: [f64; 2],
    pub normal: [f64; 2],
    pub velocity: [f64; 2],
    /// Coulomb coefficient between this wall and particle nodes (0 = frictionless, the default).
    pub friction: f64,
}

fn finite2(v: [f64; 2]) -> bool {
    v[0].is_finite() && v[1].is_finite()
}

impl Wall {
    /// A frictionless wall. `normal` need not be unit (it is normalised) but must be finite and
    /// non-zero; it points into the admissible side.
    pub fn new(point: [f64; 2], normal: [f64; 2], velocity: [f64; 2]) -> Result<Wall> {
        if !finite2(point) || !finite2(velocity) {
            return Err(GrancdError::InvalidInput(format!(
                "wall point {point:?} and velocity {velocity:?} must be finite"
            )));
        }
        let len = dot(normal, normal).sqrt();
        if !(len.is_finite() && len > 0.0) {
            return Err(GrancdError::InvalidInput(format!(
                "wall normal {normal:?} must be finite and non-zero"
            )));
        }
        Ok(Wall {
            point,
            normal: [normal[0] / len, normal[1] / len],
            velocity,
            friction: 0.0,
        })
    }

    /// The same wall with Coulomb coefficient `mu` (must be finite and `>= 0`).
    pub fn with_friction(mut self, mu: f64) -> Result<Wall> {
        check_friction("contact.wall_friction", mu)?;
        self.friction = mu;
        Ok(self)
    }

    /// Unit tangent `t = (n_y, -n_x)`.
    pub fn tangent(&self) -> [f64; 2] {
        [self.normal[1], -self.normal[0]]
    }

    /// Signed distance of `x` from the wall line (negative = beyond the wall).
    pub fn gap(&self, x: [f64; 2]) -> f64 {
        dot(sub(x, self.point), self.normal)
    }

    /// Rigid translation by `d`.
    pub fn translate(&mut self, d: [f64; 2]) {
        self.point[0] += d[0];
        self.point[1] += d[1];
    }

    /// Move the wall with its own velocity over a time `h` (`point += h * velocity`).
    pub fn advance(&mut self, h: f64) {
        let v = self.velocity;
        self.translate([h * v[0], h * v[1]]);
    }

    /// Check the invariants (finite data, unit normal, admissible friction); used by the detector
    /// because the fields are public.
    pub fn validate(&self, index: usize) -> Result<()> {
        let len = dot(self.normal, self.normal).sqrt();
        let unit = (len - 1.0).abs() < 1e-9; // false for NaN
        if !finite2(self.point) || !finite2(self.velocity) || !unit {
            return Err(GrancdError::InvalidInput(format!(
                "wall {index}: point {:?} and velocity {:?} must be finite and normal {:?} unit",
                self.point, self.velocity, self.normal
            )));
        }
        check_friction(&format!("friction of wall {index}"), self.friction)
    }

    /// Node-to-wall contact of candidate node `node` of particle `particle` at position `x`
    /// against this wall (index `wall`): `g = (x - x_w) . n_w`, `n = n_w`, accepted if
    /// `g <= alert`.
    pub fn detect_node(
        &self,
        wall: usize,
        particle: usize,
        node: usize,
        x: [f64; 2],
        alert: f64,
    ) -> Option<Contact> {
        let g = self.gap(x);
        (g <= alert).then(|| Contact {
            candidate: particle,
            node,
            antagonist: Antagonist::Wall {
                wall,
                wall_velocity: self.velocity,
            },
            normal: self.normal,
            tangent: self.tangent(),
            gap: g,
            friction: self.friction,
            second: false,
        })
    }
}

/// The four frictionless walls of the box `[0, width] x [0, height]`, in the order
/// [`BOTTOM`], [`TOP`], [`LEFT`], [`RIGHT`]; the top wall moves with `top_velocity`
/// (e.g. `[0.0, -0.035]`), the others are fixed.
pub fn box_walls(width: f64, height: f64, top_velocity: [f64; 2]) -> Result<Vec<Wall>> {
    if !(width.is_finite() && width > 0.0) {
        return Err(GrancdError::invalid_parameter("box width", width, "> 0"));
    }
    if !(height.is_finite() && height > 0.0) {
        return Err(GrancdError::invalid_parameter("box height", height, "> 0"));
    }
    Ok(vec![
        Wall::new([0.0, 0.0], [0.0, 1.0], [0.0, 0.0])?,
        Wall::new([0.0, height], [0.0, -1.0], top_velocity)?,
        Wall::new([0.0, 0.0], [1.0, 0.0], [0.0, 0.0])?,
        Wall::new([width, 0.0], [-1.0, 0.0], [0.0, 0.0])?,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_walls_layout_and_motion() {
        let mut w = box_walls(0.42, 0.51, [0.0, -0.035]).unwrap();
        assert_eq!(w.len(), 4);
        assert_eq!(w[BOTTOM].normal, [0.0, 1.0]);
        assert_eq!(w[TOP].normal, [0.0, -1.0]);
        assert_eq!(w[LEFT].normal, [1.0, 0.0]);
        assert_eq!(w[RIGHT].normal, [-1.0, 0.0]);
        // the box centre is inside every wall at its half-size
        let c = [0.21, 0.255];
        let g: Vec<f64> = w.iter().map(|w| w.gap(c)).collect();
        assert_eq!(g, vec![0.255, 0.255, 0.21, 0.21]);
        w[TOP].advance(1e-4);
        assert!((w[TOP].point[1] - (0.51 - 3.5e-6)).abs() < 1e-15);
        assert!((w[TOP].gap(c) - (0.255 - 3.5e-6)).abs() < 1e-15);
        assert!(box_walls(-1.0, 1.0, [0.0; 2]).is_err());
        assert!(box_walls(1.0, f64::NAN, [0.0; 2]).is_err());
    }

    #[test]
    fn wall_constructor_normalises_and_validates() {
        let w = Wall::new([0.0, 0.0], [3.0, 4.0], [0.0, 0.0]).unwrap();
        assert!((w.normal[0] - 0.6).abs() < 1e-15 && (w.normal[1] - 0.8).abs() < 1e-15);
        assert_eq!(w.tangent(), [w.normal[1], -w.normal[0]]);
        assert!(Wall::new([0.0, 0.0], [0.0, 0.0], [0.0, 0.0]).is_err());
        assert!(w.with_friction(-0.1).is_err());
        assert_eq!(w.with_friction(0.4).unwrap().friction, 0.4);
        let mut bad = w;
        bad.normal = [1.0, 1.0];
        assert!(bad.validate(0).is_err());
        assert!(w.validate(0).is_ok());
    }
}
