//! Homogeneous finite-strain states of an irregularly meshed square block, solved by the static
//! Newton solver, against closed forms of the plane-strain neo-Hookean law.
//!
//! For F = diag(λ1, λ2), J = λ1 λ2: σ11 = [μ(λ1² − 1) + λ ln J]/J, σ22 = [μ(λ2² − 1) + λ ln J]/J,
//! σ12 = 0, σ33 = λ ln J / J. With free sides (σ11 = 0) λ1 solves μ(λ1² − 1) + λ ln(λ1 λ2) = 0.

mod common;

use common::*;
use grancd_core::fem::{solve_static, Body, BodyOptions, ElementKind, Mesh, StaticParams};
use grancd_core::material::NeoHookean;

const L: f64 = 0.02;
const E: f64 = 0.45e6;

#[derive(Clone, Copy, Debug)]
enum Loading {
    /// y-stretch 0.9, x fixed on the sides (rollers on all four sides).
    Confined,
    /// y-stretch 0.9 between frictionless plates, sides traction-free.
    FreeSides,
    /// stretch 0.9 in x and y (rollers on all four sides).
    Biaxial,
}

/// Closed-form stretches (λ1, λ2) of a loading case.
fn stretches(m: &NeoHookean, loading: Loading) -> (f64, f64) {
    match loading {
        Loading::Confined => (1.0, 0.9),
        Loading::Biaxial => (0.9, 0.9),
        Loading::FreeSides => {
            let (mu, la, l2) = (m.shear_modulus(), m.lame_lambda(), 0.9);
            let mut l1: f64 = 1.0;
            for _ in 0..50 {
                let g = mu * (l1 * l1 - 1.0) + la * (l1 * l2).ln();
                let dg = 2.0 * mu * l1 + la / l1;
                l1 -= g / dg;
            }
            (l1, l2)
        }
    }
}

fn closed_form_cauchy(m: &NeoHookean, l1: f64, l2: f64) -> [f64; 4] {
    let (mu, la) = (m.shear_modulus(), m.lame_lambda());
    let j = l1 * l2;
    [
        (mu * (l1 * l1 - 1.0) + la * j.ln()) / j,
        (mu * (l2 * l2 - 1.0) + la * j.ln()) / j,
        0.0,
        la * j.ln() / j,
    ]
}

fn boundary_conditions(mesh: &Mesh, loading: Loading) -> Vec<(usize, f64)> {
    let mut bc = Vec::new();
    let top_y = 0.9 * L;
    for a in nodes_on(mesh, 1, 0.0) {
        bc.push((2 * a + 1, 0.0));
    }
    for a in nodes_on(mesh, 1, L) {
        bc.push((2 * a + 1, top_y));
    }
    match loading {
        Loading::Confined | Loading::Biaxial => {
            let right_x = if matches!(loading, Loading::Biaxial) {
                0.9 * L
            } else {
                L
            };
            for a in nodes_on(mesh, 0, 0.0) {
                bc.push((2 * a, 0.0));
            }
            for a in nodes_on(mesh, 0, L) {
                bc.push((2 * a, right_x));
            }
        }
        Loading::FreeSides => {
            // only the x-translation is removed: node 0 is the corner (0, 0)
            assert_eq!(mesh.nodes()[0], [0.0, 0.0]);
            bc.push((0, 0.0));
        }
    }
    bc
}

fn sci(x: &[f64]) -> String {
    x.iter()
        .map(|v| format!("{v:.3e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn run_case(nu: f64, loading: Loading, kind: ElementKind) -> Vec<f64> {
    let mesh = block_mesh(L, L, 8, 8, 0.25, 11);
    let m = NeoHookean::new(E, nu).unwrap();
    let mut body = Body::new(
        mesh.clone(),
        m,
        1180.0,
        BodyOptions {
            element: kind,
            ..Default::default()
        },
    )
    .unwrap();
    let bc = boundary_conditions(&mesh, loading);
    let report = solve_static(&mut body, &bc, None, &StaticParams::default())
        .unwrap_or_else(|e| panic!("nu {nu} {loading:?} {kind:?}: {e}"));
    let (l1, l2) = stretches(&m, loading);
    let exact = closed_form_cauchy(&m, l1, l2);
    let scale = exact[0].abs().max(exact[1].abs());
    let stresses = body.element_cauchy(body.q()).unwrap();
    let mut worst = 0.0f64;
    for s in &stresses {
        let got = [
            s.in_plane[(0, 0)],
            s.in_plane[(1, 1)],
            s.in_plane[(0, 1)],
            s.zz,
        ];
        assert!((s.in_plane[(0, 1)] - s.in_plane[(1, 0)]).abs() <= 1e-12 * scale);
        for c in 0..4 {
            worst = worst.max((got[c] - exact[c]).abs() / scale);
        }
    }
    assert!(
        worst < 1e-8,
        "nu {nu} {loading:?} {kind:?}: worst relative stress error {worst:.3e}"
    );
    // every node on the affine map x = diag(λ1, λ2) X
    let affine = affine_positions(&mesh, [[l1, 0.0], [0.0, l2]], [0.0, 0.0]);
    let err = body
        .q()
        .iter()
        .zip(&affine)
        .fold(0.0f64, |w, (a, b)| w.max((a - b).abs()));
    assert!(
        err < 1e-10 * L,
        "nu {nu} {loading:?} {kind:?}: position error {err:.3e}"
    );
    report.residuals
}

#[test]
fn homogeneous_states_match_closed_forms() {
    for kind in [ElementKind::T3, ElementKind::AveragedNodalJ] {
        for nu in [0.05, 0.34, 0.495] {
            for loading in [Loading::Confined, Loading::FreeSides, Loading::Biaxial] {
                let hist = run_case(nu, loading, kind);
                eprintln!("{kind:?} nu {nu} {loading:?}: residuals {}", sci(&hist));
            }
        }
    }
}

/// Newton converges quadratically: once the residual is below 0.1 of its first nonzero value,
/// each iterate squares the relative residual (up to a factor ≤ 10), until round-off (100 × the
/// residual of the unloaded mesh).
#[test]
fn static_newton_converges_quadratically() {
    for kind in [ElementKind::T3, ElementKind::AveragedNodalJ] {
        for nu in [0.34, 0.495] {
            let hist = run_case(nu, Loading::FreeSides, kind);
            // residuals[0] is at the reference configuration (zero force); use the first
            // nonzero one as the scale.
            let r0 = hist[1];
            let rel: Vec<f64> = hist[1..].iter().map(|r| r / r0).collect();
            // residual of the unloaded reference state = round-off level of the force assembly
            let floor = 100.0 * hist[0] / r0;
            let mut checked = 0;
            for w in rel.windows(2) {
                if w[0] < 0.1 && w[1] > floor {
                    assert!(
                        w[1] <= 10.0 * w[0] * w[0],
                        "{kind:?} nu {nu}: {}",
                        sci(&rel)
                    );
                    checked += 1;
                }
            }
            assert!(
                checked >= 1,
                "{kind:?} nu {nu}: no quadratic phase in {}",
                sci(&rel)
            );
            assert!(
                hist.len() <= 10,
                "{kind:?} nu {nu}: too many iterations {}",
                hist.len()
            );
        }
    }
}

/// Too few iterations is an error, not a silently wrong state; bad input is an input error.
#[test]
fn static_newton_reports_failure() {
    let mesh = block_mesh(L, L, 4, 4, 0.25, 2);
    let mut body = Body::new(
        mesh.clone(),
        NeoHookean::new(E, 0.34).unwrap(),
        1180.0,
        BodyOptions::default(),
    )
    .unwrap();
    let bc = boundary_conditions(&mesh, Loading::FreeSides);
    let one = StaticParams {
        max_iter: 1,
        ..Default::default()
    };
    let q0 = body.q().to_vec();
    match solve_static(&mut body, &bc, None, &one) {
        Err(grancd_core::GrancdError::NewtonNotConverged { iterations, .. }) => {
            assert_eq!(iterations, 1)
        }
        other => panic!("expected NewtonNotConverged, got {other:?}"),
    }
    assert_eq!(
        body.q(),
        q0.as_slice(),
        "a failed solve leaves the body unchanged"
    );
    let dup = vec![(0, 0.0), (0, 0.0)];
    assert!(
        solve_static(&mut body, &dup, None, &StaticParams::default())
            .unwrap_err()
            .is_input_error()
    );
    let out = vec![(2 * mesh.n_nodes(), 0.0)];
    assert!(
        solve_static(&mut body, &out, None, &StaticParams::default())
            .unwrap_err()
            .is_input_error()
    );
}
