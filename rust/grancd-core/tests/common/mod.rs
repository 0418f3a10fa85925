//! Test meshes and helpers shared by the integration tests.
#![allow(dead_code)]

use grancd_core::fem::{Body, BodyOptions, Mesh};
use grancd_core::material::NeoHookean;

/// A meshed neo-Hookean disk (E = 0.45 MPa, ρ = 1180 kg/m³, the paper's particles) of `radius`
/// with `n_boundary` boundary nodes, centred at `centre`.
pub fn disk_body(radius: f64, n_boundary: usize, centre: [f64; 2], nu: f64) -> Body {
    let mesh = Mesh::polar_disk(radius, n_boundary)
        .unwrap()
        .transformed(1.0, 0.0, centre)
        .unwrap();
    Body::new(
        mesh,
        NeoHookean::new(0.45e6, nu).unwrap(),
        1180.0,
        BodyOptions::default(),
    )
    .unwrap()
}

/// Deterministic pseudo-random numbers in [-1, 1] (xorshift64*), so test meshes are reproducible.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// Rectangle [0, lx] × [0, ly] cut into nx × ny quads, each split into two T3 with alternating
/// diagonals. Interior nodes are displaced randomly by up to `jitter` × spacing in both
/// directions, boundary nodes (corners excepted) along their edge: an irregular mesh whose
/// boundary is still the straight rectangle.
pub fn block_mesh(lx: f64, ly: f64, nx: usize, ny: usize, jitter: f64, seed: u64) -> Mesh {
    let mut rng = Rng::new(seed);
    let (dx, dy) = (lx / nx as f64, ly / ny as f64);
    let id = |i: usize, j: usize| j * (nx + 1) + i;
    let mut nodes = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            let mut p = [i as f64 * dx, j as f64 * dy];
            let (bx, by) = (i == 0 || i == nx, j == 0 || j == ny);
            if !bx {
                p[0] += jitter * dx * rng.uniform();
            }
            if !by {
                p[1] += jitter * dy * rng.uniform();
            }
            nodes.push(p);
        }
    }
    let mut triangles = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let (n00, n10, n11, n01) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                triangles.push([n00, n10, n11]);
                triangles.push([n00, n11, n01]);
            } else {
                triangles.push([n00, n10, n01]);
                triangles.push([n10, n11, n01]);
            }
        }
    }
    let mut boundary = Vec::new();
    boundary.extend((0..nx).map(|i| id(i, 0)));
    boundary.extend((0..ny).map(|j| id(nx, j)));
    boundary.extend((1..=nx).rev().map(|i| id(i, ny)));
    boundary.extend((1..=ny).rev().map(|j| id(0, j)));
    Mesh::new(nodes, triangles, boundary).expect("valid block mesh")
}

/// The irregular patch of the patch tests: 3 × 3 quads on the unit square scaled to `size`,
/// 18 T3, 16 nodes of which 4 interior ones are strongly displaced.
pub fn patch_mesh(size: f64) -> Mesh {
    block_mesh(size, size, 3, 3, 0.3, 7)
}

/// Nodes of `mesh` lying on the line x = value (or y = value if `axis == 1`).
pub fn nodes_on(mesh: &Mesh, axis: usize, value: f64) -> Vec<usize> {
    let scale = mesh
        .nodes()
        .iter()
        .fold(0.0f64, |m, p| m.max(p[0].abs()).max(p[1].abs()));
    (0..mesh.n_nodes())
        .filter(|&a| (mesh.nodes()[a][axis] - value).abs() < 1e-12 * scale)
        .collect()
}

/// Interior (non-boundary) nodes.
pub fn interior_nodes(mesh: &Mesh) -> Vec<usize> {
    let mut on_b = vec![false; mesh.n_nodes()];
    for &b in mesh.boundary() {
        on_b[b] = true;
    }
    (0..mesh.n_nodes()).filter(|&a| !on_b[a]).collect()
}

pub fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// Positions x = F X + c of all nodes.
pub fn affine_positions(mesh: &Mesh, f: [[f64; 2]; 2], c: [f64; 2]) -> Vec<f64> {
    mesh.nodes()
        .iter()
        .flat_map(|p| {
            [
                f[0][0] * p[0] + f[0][1] * p[1] + c[0],
                f[1][0] * p[0] + f[1][1] * p[1] + c[1],
            ]
        })
        .collect()
}

/// A smooth nonlinear deformation with some nodal noise: q = X + a L (sin, cos terms) + noise,
/// for force/tangent checks at a "generic" configuration.
pub fn wavy_positions(mesh: &Mesh, amplitude: f64, noise: f64, seed: u64) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    let size = mesh
        .nodes()
        .iter()
        .fold(0.0f64, |m, p| m.max(p[0].abs()).max(p[1].abs()));
    let k = std::f64::consts::PI / size;
    mesh.nodes()
        .iter()
        .flat_map(|p| {
            let (x, y) = (p[0], p[1]);
            [
                x + amplitude * size * ((k * y).sin() + 0.5 * (1.3 * k * x).cos() * 0.4)
                    + noise * size * rng.uniform(),
                y + amplitude * size * (0.7 * (k * x).sin() - 0.3 * (k * x * y / size).cos())
                    + noise * size * rng.uniform(),
            ]
        })
        .collect()
}
