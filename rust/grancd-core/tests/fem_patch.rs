//! FE patch tests (docs/verification.md#elements-and-locking), momentum-conserving internal forces,
//! areas, and the inverted-element error.

mod common;

use common::*;
use grancd_core::fem::{solve_static, Body, BodyOptions, ElementKind, StaticParams};
use grancd_core::material::NeoHookean;
use grancd_core::GrancdError;
use nalgebra::{Matrix2, Rotation2};

const SIZE: f64 = 0.01;
const E: f64 = 0.45e6;
const KINDS: [ElementKind; 2] = [ElementKind::T3, ElementKind::AveragedNodalJ];

fn body(kind: ElementKind, nu: f64) -> Body {
    let m = NeoHookean::new(E, nu).unwrap();
    Body::new(
        patch_mesh(SIZE),
        m,
        1180.0,
        BodyOptions {
            element: kind,
            ..Default::default()
        },
    )
    .unwrap()
}

fn boundary_prescribed(b: &Body, x: &[f64]) -> Vec<(usize, f64)> {
    b.boundary()
        .iter()
        .flat_map(|&a| [(2 * a, x[2 * a]), (2 * a + 1, x[2 * a + 1])])
        .collect()
}

/// (a) Boundary nodes on x = F̄X, interior free: the interior reproduces the affine map and every
/// element carries P(F̄).
#[test]
fn affine_patch_test() {
    let stretch = Matrix2::new(1.1, 0.0, 0.0, 0.95);
    let rot30 = Rotation2::new(30f64.to_radians()).into_inner();
    for kind in KINDS {
        for nu in [0.05, 0.34, 0.495] {
            for fbar in [stretch, rot30 * stretch] {
                let mut b = body(kind, nu);
                assert!(b.mesh().n_triangles() >= 10 && b.mesh().n_triangles() <= 20);
                let fa = [[fbar[(0, 0)], fbar[(0, 1)]], [fbar[(1, 0)], fbar[(1, 1)]]];
                let exact = affine_positions(b.mesh(), fa, [0.0, 0.0]);
                let bc = boundary_prescribed(&b, &exact);
                solve_static(&mut b, &bc, None, &StaticParams::default()).unwrap();
                let interior = interior_nodes(b.mesh());
                assert!(interior.len() >= 4);
                for &a in &interior {
                    for i in 0..2 {
                        let err = (b.q()[2 * a + i] - exact[2 * a + i]).abs();
                        assert!(
                            err < 1e-10 * SIZE,
                            "{kind:?} nu {nu}: node {a} error {err:.3e}"
                        );
                    }
                }
                let p_exact = b.material().piola(&fbar).unwrap();
                for (e, p) in b.element_first_piola(b.q()).unwrap().iter().enumerate() {
                    let err = (p - p_exact).amax() / p_exact.amax();
                    assert!(
                        err < 1e-10,
                        "{kind:?} nu {nu}: element {e} P error {err:.3e}"
                    );
                }
            }
        }
    }
}

/// (b) Rigid rotation by 90° in 10 increments of the boundary: no stress.
#[test]
fn rigid_rotation_is_stress_free() {
    for kind in KINDS {
        for nu in [0.34, 0.495] {
            let mut b = body(kind, nu);
            for inc in 1..=10 {
                let angle = 9f64.to_radians() * inc as f64;
                let r = Rotation2::new(angle).into_inner();
                let fa = [[r[(0, 0)], r[(0, 1)]], [r[(1, 0)], r[(1, 1)]]];
                let exact = affine_positions(b.mesh(), fa, [0.0, 0.0]);
                let bc = boundary_prescribed(&b, &exact);
                solve_static(&mut b, &bc, None, &StaticParams::default()).unwrap();
                let worst = b
                    .element_cauchy(b.q())
                    .unwrap()
                    .iter()
                    .map(|s| s.in_plane.amax().max(s.zz.abs()))
                    .fold(0.0, f64::max);
                assert!(
                    worst < 1e-10 * E,
                    "{kind:?} nu {nu} increment {inc}: |σ| = {worst:.3e}"
                );
            }
            // the final interior is the 90° rotation of the reference
            let exact = affine_positions(b.mesh(), [[0.0, -1.0], [1.0, 0.0]], [0.0, 0.0]);
            let err = b
                .q()
                .iter()
                .zip(&exact)
                .fold(0.0f64, |m, (a, c)| m.max((a - c).abs()));
            assert!(err < 1e-10 * SIZE, "{kind:?}: {err:.3e}");
        }
    }
}

/// (c) Σ_a f_a = 0 and Σ_a x_a × f_a = 0 to round-off at arbitrary configurations.
#[test]
fn internal_forces_have_zero_resultant_and_moment() {
    for kind in KINDS {
        for seed in 0..5 {
            let mesh = block_mesh(0.02, 0.015, 6, 5, 0.25, 100 + seed);
            let m = NeoHookean::new(E, 0.34).unwrap();
            let b = Body::new(
                mesh.clone(),
                m,
                1180.0,
                BodyOptions {
                    element: kind,
                    ..Default::default()
                },
            )
            .unwrap();
            let q = wavy_positions(&mesh, 0.08, 0.01, seed);
            let mut f = vec![0.0; q.len()];
            b.internal_force(&q, 0.0, &mut f).unwrap();
            let (mut sx, mut sy, mut mz, mut abs_f, mut abs_m) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for a in 0..mesh.n_nodes() {
                let (x, y, fx, fy) = (q[2 * a], q[2 * a + 1], f[2 * a], f[2 * a + 1]);
                sx += fx;
                sy += fy;
                mz += x * fy - y * fx;
                abs_f += fx.abs() + fy.abs();
                abs_m += (x * fy).abs() + (y * fx).abs();
            }
            assert!(abs_f > 0.0);
            assert!(
                sx.abs() < 1e-13 * abs_f && sy.abs() < 1e-13 * abs_f,
                "{kind:?}: {sx:e} {sy:e} vs {abs_f:e}"
            );
            assert!(
                mz.abs() < 1e-13 * abs_m,
                "{kind:?}: moment {mz:e} vs {abs_m:e}"
            );
        }
    }
}

/// Σ_e J_e A_e equals the shoelace area of the deformed boundary (docs/method.md#outputs).
#[test]
fn deformed_area_equals_boundary_polygon_area() {
    let mesh = block_mesh(0.02, 0.015, 6, 5, 0.25, 3);
    let b = Body::new(
        mesh.clone(),
        NeoHookean::new(E, 0.34).unwrap(),
        1180.0,
        BodyOptions::default(),
    )
    .unwrap();
    let q = wavy_positions(&mesh, 0.08, 0.01, 1);
    let a1 = b.deformed_area(&q).unwrap();
    let a2 = b.boundary_polygon_area(&q).unwrap();
    assert!((a1 - a2).abs() < 1e-12 * a2, "{a1} vs {a2}");
    assert!((b.deformed_area(b.q()).unwrap() - 0.02 * 0.015).abs() < 1e-15);
}

/// An inverted element is reported with its index (and J), for both kinds; J ≤ j_min likewise.
#[test]
fn inverted_element_is_named() {
    for kind in KINDS {
        let b = body(kind, 0.34);
        let interior = interior_nodes(b.mesh());
        let a = interior[0];
        // push the interior node far beyond its patch: some incident elements invert
        let mut q = b.q().to_vec();
        q[2 * a] += 0.8 * SIZE;
        q[2 * a + 1] += 0.8 * SIZE;
        let js = b.element_jacobians(&q).unwrap();
        let first = js
            .iter()
            .position(|&j| j <= 0.0)
            .expect("an inverted element");
        let mut f = vec![0.0; q.len()];
        match b.internal_force(&q, 0.0, &mut f) {
            Err(GrancdError::ElementInverted {
                element, jacobian, ..
            }) => {
                assert_eq!(element, Some(first));
                assert_eq!(jacobian, js[first]);
            }
            other => panic!("{kind:?}: expected ElementInverted, got {other:?}"),
        }
        assert!(
            matches!(b.elastic_energy(&q), Err(GrancdError::ElementInverted { element: Some(e), .. }) if e == first)
        );
        assert!(b.element_cauchy(&q).is_err());
        // J below j_min (not inverted): a uniform 50 % area reduction with j_min = 0.6
        let q_half = affine_positions(
            b.mesh(),
            [[0.5f64.sqrt(), 0.0], [0.0, 0.5f64.sqrt()]],
            [0.0, 0.0],
        );
        assert!(b.internal_force(&q_half, 0.0, &mut f).is_ok());
        let err = b.internal_force(&q_half, 0.6, &mut f).unwrap_err();
        assert!(
            matches!(
                err,
                GrancdError::ElementInverted {
                    element: Some(0),
                    ..
                }
            ),
            "{err:?}"
        );
        let msg = err.in_particle(4).at_step(17).to_string();
        assert!(msg.contains("element 0 of particle 4"), "{msg}");
        // invalid j_min is a parameter error
        assert!(b
            .internal_force(b.q(), 1.5, &mut f)
            .unwrap_err()
            .is_input_error());
    }
}
