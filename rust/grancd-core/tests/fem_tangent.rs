//! Consistency of the assembled body operators: K_T against central finite differences of
//! f_int, and f_int against central finite differences of the elastic energy, for both element
//! kinds at generic (non-affine) finite-strain configurations.

mod common;

use common::*;
use grancd_core::fem::{Body, BodyOptions, ElementKind, Mesh};
use grancd_core::material::NeoHookean;

const KINDS: [ElementKind; 2] = [ElementKind::T3, ElementKind::AveragedNodalJ];

fn meshes() -> Vec<(&'static str, Mesh)> {
    vec![
        ("block", block_mesh(0.02, 0.015, 6, 5, 0.25, 5)),
        ("disk", Mesh::polar_disk(0.012, 24).unwrap()),
    ]
}

fn make(mesh: &Mesh, kind: ElementKind, nu: f64) -> Body {
    Body::new(
        mesh.clone(),
        NeoHookean::new(0.45e6, nu).unwrap(),
        1180.0,
        BodyOptions {
            element: kind,
            ..Default::default()
        },
    )
    .unwrap()
}

/// Smallest element edge-ish length: sqrt of the smallest element area.
fn element_size(b: &Body) -> f64 {
    b.reference_elements()
        .iter()
        .map(|t| t.area)
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

#[test]
fn tangent_matches_finite_differences_of_force() {
    for (name, mesh) in meshes() {
        for kind in KINDS {
            for nu in [0.05, 0.34, 0.495] {
                let b = make(&mesh, kind, nu);
                let q = wavy_positions(&mesh, 0.06, 0.01, 3);
                let n = q.len();
                let sym = b.symbolic().clone();
                let mut f = vec![0.0; n];
                let mut k = vec![0.0; sym.nnz()];
                b.internal_force_and_tangent(&q, 0.0, &mut f, &mut k)
                    .unwrap();
                let kd = sym.to_dense(&k);
                let eps = 1e-6 * element_size(&b);
                let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
                let mut worst = 0.0f64;
                for d in 0..n {
                    let mut qp = q.clone();
                    let mut qm = q.clone();
                    qp[d] += eps;
                    qm[d] -= eps;
                    b.internal_force(&qp, 0.0, &mut fp).unwrap();
                    b.internal_force(&qm, 0.0, &mut fm).unwrap();
                    for r in 0..n {
                        let fd = (fp[r] - fm[r]) / (2.0 * eps);
                        worst = worst.max((fd - kd[(r, d)]).abs());
                    }
                }
                let rel = worst / kd.amax();
                eprintln!("{name} {kind:?} nu {nu}: max |K - K_fd| / max |K| = {rel:.2e}");
                assert!(rel < 1e-6, "{name} {kind:?} nu {nu}: {rel:.3e}");
            }
        }
    }
}

#[test]
fn force_matches_finite_differences_of_energy() {
    for (name, mesh) in meshes() {
        for kind in KINDS {
            for nu in [0.05, 0.34, 0.495] {
                let b = make(&mesh, kind, nu);
                let q = wavy_positions(&mesh, 0.06, 0.01, 4);
                let n = q.len();
                let mut f = vec![0.0; n];
                b.internal_force(&q, 0.0, &mut f).unwrap();
                let eps = 1e-6 * element_size(&b);
                let mut worst = 0.0f64;
                for d in 0..n {
                    let mut qp = q.clone();
                    let mut qm = q.clone();
                    qp[d] += eps;
                    qm[d] -= eps;
                    let fd = (b.elastic_energy(&qp).unwrap() - b.elastic_energy(&qm).unwrap())
                        / (2.0 * eps);
                    worst = worst.max((fd - f[d]).abs());
                }
                let rel = worst / max_abs(&f);
                eprintln!("{name} {kind:?} nu {nu}: max |f - f_fd| / max |f| = {rel:.2e}");
                assert!(rel < 1e-6, "{name} {kind:?} nu {nu}: {rel:.3e}");
            }
        }
    }
}

/// The two kinds differ where J varies (otherwise the averaging would be a no-op) and agree
/// where it does not (affine states).
#[test]
fn averaged_kind_differs_only_for_nonuniform_j() {
    let mesh = block_mesh(0.02, 0.015, 6, 5, 0.25, 5);
    let (t3, avg) = (
        make(&mesh, ElementKind::T3, 0.495),
        make(&mesh, ElementKind::AveragedNodalJ, 0.495),
    );
    let n = mesh.n_dofs();
    let (mut f1, mut f2) = (vec![0.0; n], vec![0.0; n]);
    let q = wavy_positions(&mesh, 0.06, 0.01, 4);
    t3.internal_force(&q, 0.0, &mut f1).unwrap();
    avg.internal_force(&q, 0.0, &mut f2).unwrap();
    let diff: Vec<f64> = f1.iter().zip(&f2).map(|(a, b)| a - b).collect();
    assert!(max_abs(&diff) > 1e-2 * max_abs(&f1));
    let q = affine_positions(&mesh, [[1.05, 0.1], [-0.03, 0.92]], [0.001, 0.0]);
    t3.internal_force(&q, 0.0, &mut f1).unwrap();
    avg.internal_force(&q, 0.0, &mut f2).unwrap();
    let diff: Vec<f64> = f1.iter().zip(&f2).map(|(a, b)| a - b).collect();
    assert!(max_abs(&diff) < 1e-10 * max_abs(&f1));
    let (e1, e2) = (
        t3.elastic_energy(&q).unwrap(),
        avg.elastic_energy(&q).unwrap(),
    );
    assert!((e1 - e2).abs() < 1e-12 * e1);
}
