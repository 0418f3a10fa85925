//! Broad phase (docs/method.md#detection): per-particle AABBs from the boundary nodes, inflated by
//! the alert distance, overlapping pairs from a parry2d-f64 [`Bvh`] self-traversal, and
//! particle–wall candidates by an AABB-versus-half-plane test.

use parry2d_f64::bounding_volume::Aabb;
use parry2d_f64::math::Vector;
use parry2d_f64::partitioning::{Bvh, BvhBuildStrategy, BvhWorkspace};

use super::geom::dot;
use super::wall::Wall;
use crate::error::{GrancdError, Result};

/// An axis-aligned box in plain `f64` arrays (kept independent of parry's glam types).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb2 {
    pub mins: [f64; 2],
    pub maxs: [f64; 2],
}

impl Aabb2 {
    /// Bounding box of `points` inflated by `margin` on every side; `None` for no points.
    pub fn from_points(points: &[[f64; 2]], margin: f64) -> Option<Aabb2> {
        let first = points.first()?;
        let mut b = Aabb2 {
            mins: *first,
            maxs: *first,
        };
        for p in &points[1..] {
            b.mins = [b.mins[0].min(p[0]), b.mins[1].min(p[1])];
            b.maxs = [b.maxs[0].max(p[0]), b.maxs[1].max(p[1])];
        }
        Some(b.inflated(margin))
    }

    pub fn inflated(&self, margin: f64) -> Aabb2 {
        Aabb2 {
            mins: [self.mins[0] - margin, self.mins[1] - margin],
            maxs: [self.maxs[0] + margin, self.maxs[1] + margin],
        }
    }

    /// Closed-box overlap (touching boxes intersect), the same test as parry's `BvhNode`.
    pub fn intersects(&self, other: &Aabb2) -> bool {
        self.mins[0] <= other.maxs[0]
            && self.mins[1] <= other.maxs[1]
            && self.maxs[0] >= other.mins[0]
            && self.maxs[1] >= other.mins[1]
    }

    pub fn contains_point(&self, x: [f64; 2]) -> bool {
        x[0] >= self.mins[0] && x[0] <= self.maxs[0] && x[1] >= self.mins[1] && x[1] <= self.maxs[1]
    }

    /// Smallest signed distance `(c - x_w) . n_w` over the four corners `c`.
    pub fn min_wall_gap(&self, wall: &Wall) -> f64 {
        // the minimising corner takes the min coordinate where n_d > 0, the max where n_d < 0
        let c = [
            if wall.normal[0] >= 0.0 {
                self.mins[0]
            } else {
                self.maxs[0]
            },
            if wall.normal[1] >= 0.0 {
                self.mins[1]
            } else {
                self.maxs[1]
            },
        ];
        dot([c[0] - wall.point[0], c[1] - wall.point[1]], wall.normal)
    }

    fn to_parry(self) -> Aabb {
        Aabb::new(
            Vector::new(self.mins[0], self.mins[1]),
            Vector::new(self.maxs[0], self.maxs[1]),
        )
    }
}

/// Overlapping pairs `(p, q)`, `p < q`, sorted and deduplicated, by testing all pairs (O(N²)).
/// Reference for [`BroadPhase`]; also fine for a handful of particles.
pub fn brute_force_pairs(aabbs: &[Aabb2]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for p in 0..aabbs.len() {
        for q in p + 1..aabbs.len() {
            if aabbs[p].intersects(&aabbs[q]) {
                out.push((p, q));
            }
        }
    }
    out
}

/// Particle–wall candidates `(particle, wall)`, sorted: the AABB (already inflated by the alert
/// distance `d_a`) reaches the non-admissible side of the wall line. Since a unit normal has
/// `|n_x| + |n_y| >= 1`, every node with `g <= d_a` lies in an AABB passing this test.
pub fn wall_pairs(aabbs: &[Aabb2], walls: &[Wall], out: &mut Vec<(usize, usize)>) {
    out.clear();
    for (p, b) in aabbs.iter().enumerate() {
        for (w, wall) in walls.iter().enumerate() {
            if b.min_wall_gap(wall) <= 0.0 {
                out.push((p, w));
            }
        }
    }
}

/// Rebuild the tree from scratch after this many refits (keeps the tree quality as particles move).
const REBUILD_EVERY: usize = 64;

/// Bvh-based particle–particle broad phase. Owns the tree and its workspace; the tree is refitted
/// when the number of particles is unchanged and rebuilt every [`REBUILD_EVERY`] updates.
#[derive(Default)]
pub struct BroadPhase {
    bvh: Bvh,
    workspace: BvhWorkspace,
    leaves: Vec<Aabb>,
    n_leaves: usize,
    refits: usize,
}

impl BroadPhase {
    pub fn new() -> Self {
        Self::default()
    }

    /// Update the tree with `aabbs` (leaf `i` = particle `i`) and write the overlapping pairs
    /// `(p, q)`, `p < q`, sorted and deduplicated, to `out`.
    pub fn pairs(&mut self, aabbs: &[Aabb2], out: &mut Vec<(usize, usize)>) -> Result<()> {
        out.clear();
        if aabbs.len() > u32::MAX as usize {
            return Err(GrancdError::InvalidInput(format!(
                "too many particles for the broad phase: {}",
                aabbs.len()
            )));
        }
        if aabbs.len() < 2 {
            return Ok(());
        }
        if self.n_leaves != aabbs.len() || self.refits >= REBUILD_EVERY {
            self.leaves.clear();
            self.leaves.extend(aabbs.iter().map(|b| b.to_parry()));
            self.bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &self.leaves);
            self.n_leaves = aabbs.len();
            self.refits = 0;
        } else {
            for (i, b) in aabbs.iter().enumerate() {
                self.bvh
                    .insert_or_update_partially(b.to_parry(), i as u32, 0.0);
            }
            self.bvh.refit(&mut self.workspace);
            self.refits += 1;
        }
        self.bvh
            .traverse_bvtt_single_tree::<false>(&mut self.workspace, &mut |a, b| {
                let (a, b) = (a as usize, b as usize);
                if a != b {
                    out.push((a.min(b), a.max(b)));
                }
            });
        out.sort_unstable();
        out.dedup();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aabb_from_points_and_wall_gap() {
        let b = Aabb2::from_points(&[[0.0, 1.0], [2.0, -1.0], [1.0, 3.0]], 0.5).unwrap();
        assert_eq!(b.mins, [-0.5, -1.5]);
        assert_eq!(b.maxs, [2.5, 3.5]);
        let floor = Wall::new([0.0, -2.0], [0.0, 1.0], [0.0, 0.0]).unwrap();
        assert!((b.min_wall_gap(&floor) - 0.5).abs() < 1e-15);
        let roof = Wall::new([0.0, 3.0], [0.0, -1.0], [0.0, 0.0]).unwrap();
        assert!((b.min_wall_gap(&roof) + 0.5).abs() < 1e-15);
        let mut out = Vec::new();
        wall_pairs(&[b], &[floor, roof], &mut out);
        assert_eq!(out, vec![(0, 1)]);
        assert!(Aabb2::from_points(&[], 1.0).is_none());
    }

    #[test]
    fn bvh_small_cases() {
        let mut bp = BroadPhase::new();
        let mut out = vec![(9, 9)];
        bp.pairs(&[], &mut out).unwrap();
        assert!(out.is_empty());
        let one = Aabb2 {
            mins: [0.0; 2],
            maxs: [1.0; 2],
        };
        bp.pairs(&[one], &mut out).unwrap();
        assert!(out.is_empty());
        let two = Aabb2 {
            mins: [1.0, 0.5],
            maxs: [2.0, 2.0],
        }; // touches `one` along x = 1
        let far = Aabb2 {
            mins: [5.0; 2],
            maxs: [6.0; 2],
        };
        bp.pairs(&[one, far, two], &mut out).unwrap();
        assert_eq!(out, vec![(0, 2)]);
    }
}
