//! Triangle meshes of one particle (docs/method.md#elements).
//!
//! A [`Mesh`] is validated once, at construction, so that everything downstream (element
//! kernels, assembly, contact) can rely on: indices in range, counter-clockwise triangles of
//! positive area, no unused node, and a single closed counter-clockwise boundary polyline whose
//! segments are exactly the boundary edges of the triangulation.

use crate::error::{GrancdError, Result};
use std::collections::HashMap;

/// A validated T3 mesh in its reference configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    nodes: Vec<[f64; 2]>,
    triangles: Vec<[usize; 3]>,
    boundary: Vec<usize>,
}

/// Twice the signed area of the triangle (a, b, c); positive when counter-clockwise.
#[inline]
pub fn twice_signed_area(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Signed area of a closed polygon given by its vertices (shoelace formula).
pub fn polygon_area(vertices: impl IntoIterator<Item = [f64; 2]>) -> f64 {
    let pts: Vec<[f64; 2]> = vertices.into_iter().collect();
    let n = pts.len();
    let mut twice = 0.0;
    for k in 0..n {
        let a = pts[k];
        let b = pts[(k + 1) % n];
        twice += a[0] * b[1] - a[1] * b[0];
    }
    0.5 * twice
}

fn invalid(msg: String) -> GrancdError {
    GrancdError::InvalidInput(msg)
}

impl Mesh {
    /// Validate and build a mesh.
    ///
    /// Requirements: at least one triangle; finite coordinates; triangle indices in range and
    /// distinct; every triangle counter-clockwise with an area above round-off (relative to its
    /// longest edge); every node used by a triangle; consistent orientation (no directed edge used
    /// twice); `boundary` is the closed counter-clockwise list of distinct nodes whose consecutive
    /// pairs (including last → first) are exactly the boundary edges of the triangulation (one
    /// boundary loop: particles have no holes).
    pub fn new(
        nodes: Vec<[f64; 2]>,
        triangles: Vec<[usize; 3]>,
        boundary: Vec<usize>,
    ) -> Result<Mesh> {
        let n = nodes.len();
        if triangles.is_empty() {
            return Err(invalid("mesh has no triangles".into()));
        }
        if let Some((i, p)) = nodes
            .iter()
            .enumerate()
            .find(|(_, p)| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(invalid(format!(
                "node {i} has non-finite coordinates {p:?}"
            )));
        }
        let mut used = vec![false; n];
        // Directed edge -> owning triangle; an edge seen twice in the same direction means two
        // triangles overlap or disagree in orientation.
        let mut directed: HashMap<(usize, usize), usize> =
            HashMap::with_capacity(3 * triangles.len());
        for (e, t) in triangles.iter().enumerate() {
            if let Some(&bad) = t.iter().find(|&&a| a >= n) {
                return Err(invalid(format!(
                    "triangle {e} refers to node {bad}, but the mesh has {n} nodes"
                )));
            }
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                return Err(invalid(format!("triangle {e} repeats a node: {t:?}")));
            }
            let (a, b, c) = (nodes[t[0]], nodes[t[1]], nodes[t[2]]);
            let area2 = twice_signed_area(a, b, c);
            let longest2 = [(a, b), (b, c), (c, a)]
                .iter()
                .map(|(p, q)| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))
                .fold(0.0, f64::max);
            // written so that a NaN area is rejected too
            if area2.partial_cmp(&(1e-12 * longest2)) != Some(std::cmp::Ordering::Greater) {
                return Err(invalid(format!(
                    "triangle {e} ({t:?}) is not counter-clockwise with positive area \
                     (signed area {:.6e})",
                    0.5 * area2
                )));
            }
            for k in 0..3 {
                used[t[k]] = true;
                let edge = (t[k], t[(k + 1) % 3]);
                if let Some(other) = directed.insert(edge, e) {
                    return Err(invalid(format!(
                        "edge {edge:?} is used in the same direction by triangles {other} and {e} \
                         (overlap or inconsistent orientation)"
                    )));
                }
            }
        }
        if let Some(i) = used.iter().position(|u| !u) {
            return Err(invalid(format!("node {i} is not used by any triangle")));
        }

        let nb = boundary.len();
        if nb < 3 {
            return Err(invalid(format!(
                "boundary has {nb} nodes; a closed polyline needs at least 3"
            )));
        }
        let mut on_boundary = vec![false; n];
        for (k, &b) in boundary.iter().enumerate() {
            if b >= n {
                return Err(invalid(format!(
                    "boundary entry {k} refers to node {b}, but the mesh has {n} nodes"
                )));
            }
            if on_boundary[b] {
                return Err(invalid(format!("boundary node {b} is listed twice")));
            }
            on_boundary[b] = true;
        }
        // Boundary edges of the triangulation: directed edges whose reverse is absent. With ccw
        // triangles they run counter-clockwise around the domain.
        let n_boundary_edges = directed
            .keys()
            .filter(|(a, b)| !directed.contains_key(&(*b, *a)))
            .count();
        for k in 0..nb {
            let edge = (boundary[k], boundary[(k + 1) % nb]);
            let is_boundary_edge =
                directed.contains_key(&edge) && !directed.contains_key(&(edge.1, edge.0));
            if !is_boundary_edge {
                return Err(invalid(format!(
                    "boundary segment {k} {edge:?} is not a counter-clockwise boundary edge of \
                     the triangulation"
                )));
            }
        }
        if n_boundary_edges != nb {
            return Err(invalid(format!(
                "the triangulation has {n_boundary_edges} boundary edges but the boundary list \
                 has {nb} segments (a single closed boundary loop is required)"
            )));
        }
        Ok(Mesh {
            nodes,
            triangles,
            boundary,
        })
    }

    pub fn nodes(&self) -> &[[f64; 2]] {
        &self.nodes
    }
    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.triangles
    }
    /// Counter-clockwise boundary node list; boundary node `k` owns boundary DOFs `2k`, `2k+1`.
    pub fn boundary(&self) -> &[usize] {
        &self.boundary
    }
    pub fn n_nodes(&self) -> usize {
        self.nodes.len()
    }
    pub fn n_triangles(&self) -> usize {
        self.triangles.len()
    }
    /// Number of degrees of freedom, 2 per node, node-major (x, y).
    pub fn n_dofs(&self) -> usize {
        2 * self.nodes.len()
    }

    /// Global DOF indices of the boundary DOFs in boundary order: `[2 b_0, 2 b_0 + 1, 2 b_1, …]`.
    pub fn boundary_dofs(&self) -> Vec<usize> {
        self.boundary
            .iter()
            .flat_map(|&b| [2 * b, 2 * b + 1])
            .collect()
    }

    /// Reference nodal positions as a flat node-major vector `(x0, y0, x1, y1, …)`.
    pub fn positions(&self) -> Vec<f64> {
        self.nodes.iter().flat_map(|p| [p[0], p[1]]).collect()
    }

    /// Total reference area (sum of triangle areas).
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| 0.5 * twice_signed_area(self.nodes[t[0]], self.nodes[t[1]], self.nodes[t[2]]))
            .sum()
    }

    /// The same connectivity with nodes mapped by `x ↦ centre + scale · R(angle) x`: how a particle
    /// instance is made from a template mesh. `scale` must be positive and finite.
    pub fn transformed(&self, scale: f64, angle: f64, centre: [f64; 2]) -> Result<Mesh> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(GrancdError::invalid_parameter(
                "scale",
                scale,
                "0 < scale < inf",
            ));
        }
        if !(angle.is_finite() && centre[0].is_finite() && centre[1].is_finite()) {
            return Err(invalid(format!(
                "non-finite transform: angle {angle}, centre {centre:?}"
            )));
        }
        let (s, c) = angle.sin_cos();
        let nodes = self
            .nodes
            .iter()
            .map(|p| {
                [
                    centre[0] + scale * (c * p[0] - s * p[1]),
                    centre[1] + scale * (s * p[0] + c * p[1]),
                ]
            })
            .collect();
        Ok(Mesh {
            nodes,
            triangles: self.triangles.clone(),
            boundary: self.boundary.clone(),
        })
    }

    /// A polar ("ring") mesh of the disk of radius `radius` centred at the origin.
    ///
    /// `ring_nodes[0]` is the number of boundary nodes, the following entries the node counts of
    /// the inner rings (strictly decreasing, each ≥ 3); ring `k` sits at radius
    /// `radius · ring_nodes[k] / ring_nodes[0]`, so the tangential spacing is the same on every
    /// ring. A centre node is fanned to the innermost ring. Consecutive rings are stitched by
    /// walking both by angle; alternate rings are rotated by half a spacing to avoid slivers.
    /// Triangles: Σ_k (n_k + n_{k+1}) + n_last.
    pub fn ring_disk(radius: f64, ring_nodes: &[usize]) -> Result<Mesh> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(GrancdError::invalid_parameter(
                "radius",
                radius,
                "0 < radius < inf",
            ));
        }
        if ring_nodes.is_empty()
            || ring_nodes.iter().any(|&k| k < 3)
            || ring_nodes.windows(2).any(|w| w[1] >= w[0])
        {
            return Err(invalid(format!(
                "ring node counts must be strictly decreasing and at least 3, got {ring_nodes:?}"
            )));
        }
        use std::f64::consts::TAU;
        let n_outer = ring_nodes[0] as f64;
        let mut nodes = Vec::new();
        let mut ring_start = Vec::new();
        let mut ring_offset = Vec::new();
        for (k, &nk) in ring_nodes.iter().enumerate() {
            let r = radius * nk as f64 / n_outer;
            let offset = if k % 2 == 1 {
                0.5 * TAU / nk as f64
            } else {
                0.0
            };
            ring_start.push(nodes.len());
            ring_offset.push(offset);
            for i in 0..nk {
                let a = offset + TAU * i as f64 / nk as f64;
                nodes.push([r * a.cos(), r * a.sin()]);
            }
        }
        let centre = nodes.len();
        nodes.push([0.0, 0.0]);
        let mut triangles = Vec::new();
        for k in 0..ring_nodes.len() - 1 {
            let (na, nb) = (ring_nodes[k], ring_nodes[k + 1]);
            let (sa, sb) = (ring_start[k], ring_start[k + 1]);
            let angle_a = |i: usize| ring_offset[k] + TAU * i as f64 / na as f64;
            let angle_b = |j: usize| ring_offset[k + 1] + TAU * j as f64 / nb as f64;
            let (mut i, mut j) = (0, 0);
            while i < na || j < nb {
                let advance_outer = j == nb || (i < na && angle_a(i + 1) <= angle_b(j + 1));
                if advance_outer {
                    // (A_i, A_{i+1}, B_j) is counter-clockwise: the inner node lies to the left
                    // of the outer edge walked in increasing angle.
                    triangles.push([sa + i % na, sa + (i + 1) % na, sb + j % nb]);
                    i += 1;
                } else {
                    triangles.push([sb + j % nb, sa + i % na, sb + (j + 1) % nb]);
                    j += 1;
                }
            }
        }
        let last = ring_nodes.len() - 1;
        let (sl, nl) = (ring_start[last], ring_nodes[last]);
        for j in 0..nl {
            triangles.push([centre, sl + j, sl + (j + 1) % nl]);
        }
        let boundary = (0..ring_nodes[0]).collect();
        Mesh::new(nodes, triangles, boundary)
    }

    /// A polar disk mesh with `n_boundary` boundary nodes and about `6.3 n_boundary` triangles
    /// (404 triangles, 235 nodes for `n_boundary = 64`; cf. docs/method.md#elements). The ring
    /// counts decrease by `round(5 n_boundary / 32)` per ring until fewer than 6 would remain.
    pub fn polar_disk(radius: f64, n_boundary: usize) -> Result<Mesh> {
        if n_boundary < 6 {
            return Err(GrancdError::invalid_parameter(
                "n_boundary",
                n_boundary,
                "n_boundary >= 6",
            ));
        }
        let step = ((5 * n_boundary) as f64 / 32.0).round().max(1.0) as usize;
        let mut rings = vec![n_boundary];
        while let Some(next) = rings.last().unwrap().checked_sub(step) {
            if next < 6 {
                break;
            }
            rings.push(next);
        }
        Mesh::ring_disk(radius, &rings)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> (Vec<[f64; 2]>, Vec<[usize; 3]>, Vec<usize>) {
        (
            vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            vec![[0, 1, 2], [0, 2, 3]],
            vec![0, 1, 2, 3],
        )
    }

    #[test]
    fn valid_square() {
        let (n, t, b) = square();
        let m = Mesh::new(n, t, b).unwrap();
        assert_eq!(m.n_dofs(), 8);
        assert!((m.area() - 1.0).abs() < 1e-15);
        assert_eq!(m.boundary_dofs(), vec![0, 1, 2, 3, 4, 5, 6, 7]);
    }

    #[test]
    fn rejects_bad_meshes() {
        let (n, t, b) = square();
        // clockwise triangle
        assert!(Mesh::new(n.clone(), vec![[0, 2, 1], [0, 2, 3]], b.clone()).is_err());
        // index out of range
        assert!(Mesh::new(n.clone(), vec![[0, 1, 4], [0, 2, 3]], b.clone()).is_err());
        // unused node
        let mut n5 = n.clone();
        n5.push([2.0, 2.0]);
        assert!(Mesh::new(n5, t.clone(), b.clone()).is_err());
        // clockwise boundary
        assert!(Mesh::new(n.clone(), t.clone(), vec![0, 3, 2, 1]).is_err());
        // boundary not closed / incomplete
        assert!(Mesh::new(n.clone(), t.clone(), vec![0, 1, 2]).is_err());
        // repeated boundary node
        assert!(Mesh::new(n.clone(), t.clone(), vec![0, 1, 2, 2]).is_err());
        // degenerate
        let flat = vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        assert!(Mesh::new(flat, vec![[0, 1, 2]], vec![0, 1, 2]).is_err());
        // all are input errors
        let e = Mesh::new(n, vec![[0, 2, 1], [0, 2, 3]], b).unwrap_err();
        assert!(e.is_input_error());
    }

    #[test]
    fn polar_disk_counts_and_area() {
        let m = Mesh::polar_disk(0.012, 64).unwrap();
        assert_eq!(m.n_triangles(), 404);
        assert_eq!(m.n_nodes(), 235);
        assert_eq!(m.boundary().len(), 64);
        // polygon of 64 sides inscribed in the circle
        let exact = 0.5 * 64.0 * 0.012f64.powi(2) * (std::f64::consts::TAU / 64.0).sin();
        assert!((m.area() - exact).abs() < 1e-14 * exact);
        let shoelace = polygon_area(m.boundary().iter().map(|&b| m.nodes()[b]));
        assert!((shoelace - exact).abs() < 1e-14 * exact);
    }

    #[test]
    fn transformed_keeps_area_scaled() {
        let m = Mesh::polar_disk(1.0, 32).unwrap();
        let t = m.transformed(0.5, 0.7, [1.0, -2.0]).unwrap();
        assert!((t.area() - 0.25 * m.area()).abs() < 1e-14);
        assert!(m.transformed(0.0, 0.0, [0.0, 0.0]).is_err());
    }
}
