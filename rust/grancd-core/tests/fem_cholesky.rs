//! Sparse Cholesky of a particle's iteration matrix: boundary compliance against a dense inverse,
//! sharing of the pattern and symbolic analysis, reuse across refactorisations, failure on
//! non-SPD matrices.

mod common;

use common::*;
use grancd_core::fem::{
    Body, BodyOptions, BodyStepper, CholeskyFactor, ElementKind, MassKind, Mesh, ThetaParams,
};
use grancd_core::material::NeoHookean;
use grancd_core::GrancdError;
use std::sync::Arc;

const R: f64 = 0.012;

fn disk_body(kind: ElementKind, mass: MassKind) -> Body {
    Body::new(
        Mesh::polar_disk(R, 64).unwrap(),
        NeoHookean::new(0.45e6, 0.34).unwrap(),
        1180.0,
        BodyOptions {
            element: kind,
            mass,
        },
    )
    .unwrap()
}

/// Upper values of A = M + s K_T at a deformed configuration.
fn iteration_matrix(b: &Body, s: f64) -> Vec<f64> {
    let q = wavy_positions(b.mesh(), 0.03, 0.002, 9);
    let mut f = vec![0.0; q.len()];
    let mut a = vec![0.0; b.symbolic().nnz()];
    b.internal_force_and_tangent(&q, 0.0, &mut f, &mut a)
        .unwrap();
    a.iter_mut().for_each(|x| *x *= s);
    b.add_mass_to(&mut a, 1.0);
    a
}

#[test]
fn boundary_compliance_matches_dense_inverse() {
    for (kind, mass) in [
        (ElementKind::T3, MassKind::Lumped),
        (ElementKind::T3, MassKind::Consistent),
        (ElementKind::AveragedNodalJ, MassKind::Lumped),
    ] {
        let b = disk_body(kind, mass);
        // θ²h² with θ = 0.5 and h = 1e-3 (larger than production, so K matters)
        let a = iteration_matrix(&b, 0.25e-6);
        let mut factor = CholeskyFactor::new(b.symbolic().clone());
        factor.refactor(&a).unwrap();
        let g = factor.boundary_compliance(b.boundary()).unwrap();
        let dense = b.symbolic().to_dense(&a);
        let inv = dense.clone().cholesky().expect("SPD").inverse();
        let dofs = b.mesh().boundary_dofs();
        assert_eq!(g.nrows(), 128);
        let mut worst = 0.0f64;
        for r in 0..dofs.len() {
            for c in 0..dofs.len() {
                worst = worst.max((g[(r, c)] - inv[(dofs[r], dofs[c])]).abs());
            }
        }
        let rel = worst / g.amax();
        assert!(
            rel < 1e-10,
            "{kind:?} {mass:?}: max |G - G_dense| / max |G| = {rel:.3e}"
        );
        assert_eq!(g, g.transpose());
        // single and multi-RHS solves agree and solve A x = b
        let n = b.n_dofs();
        let rhs: Vec<f64> = (0..2 * n).map(|i| (0.37 * i as f64).sin()).collect();
        let mut x = rhs.clone();
        factor.solve_many_in_place(&mut x, 2).unwrap();
        for col in 0..2 {
            let mut xs = rhs[col * n..(col + 1) * n].to_vec();
            factor.solve_in_place(&mut xs).unwrap();
            let diff: Vec<f64> = xs.iter().zip(&x[col * n..]).map(|(p, q)| p - q).collect();
            assert!(max_abs(&diff) < 1e-13 * max_abs(&xs));
            let mut ax = vec![0.0; n];
            b.symbolic().symmetric_matvec(&a, &xs, &mut ax);
            let res: Vec<f64> = ax.iter().zip(&rhs[col * n..]).map(|(p, q)| p - q).collect();
            assert!(max_abs(&res) < 1e-12 * max_abs(&rhs[col * n..(col + 1) * n]));
        }
    }
}

#[test]
fn pattern_and_symbolic_are_shared_and_reused() {
    let template = Mesh::polar_disk(1.0, 64).unwrap();
    let m = NeoHookean::new(0.45e6, 0.34).unwrap();
    let first = Body::new(
        template.transformed(R, 0.3, [0.0, 0.0]).unwrap(),
        m,
        1180.0,
        BodyOptions::default(),
    )
    .unwrap();
    let second = Body::with_topology(
        first.topology().clone(),
        template.transformed(0.8 * R, 2.1, [0.05, 0.02]).unwrap(),
        m,
        1180.0,
        MassKind::Lumped,
    )
    .unwrap();
    assert!(Arc::ptr_eq(first.topology(), second.topology()));
    assert!(Arc::ptr_eq(first.symbolic(), second.symbolic()));
    // a body built on its own gets its own pattern
    let third = disk_body(ElementKind::T3, MassKind::Lumped);
    assert!(!Arc::ptr_eq(first.symbolic(), third.symbolic()));
    // a mesh of another connectivity is refused
    let other = Mesh::polar_disk(R, 32).unwrap();
    assert!(
        Body::with_topology(first.topology().clone(), other, m, 1180.0, MassKind::Lumped).is_err()
    );

    let mut s1 = BodyStepper::new(first).unwrap();
    let mut s2 = BodyStepper::new(second).unwrap();
    let p = ThetaParams {
        h: 1e-4,
        ..Default::default()
    };
    let sym = s1.body().symbolic().clone();
    for (k, s) in [&mut s1, &mut s2].into_iter().enumerate() {
        let v = vec![0.01 * (k as f64 + 1.0); s.body().n_dofs()];
        for it in 1..=3 {
            s.refresh_iteration_matrix(&v, &p).unwrap();
            assert_eq!(s.factor().refactorisations(), it);
            assert!(Arc::ptr_eq(s.factor().symbolic(), &sym));
        }
    }
    // both factors + 2 bodies' topology + our handle (symbolic is held by the topology)
    assert!(Arc::strong_count(&sym) >= 4);
    // the two bodies have different geometry, so different compliances, of the same size
    let (g1, g2) = (
        s1.boundary_compliance().unwrap(),
        s2.boundary_compliance().unwrap(),
    );
    assert_eq!(g1.shape(), g2.shape());
    assert!((g1 - g2).amax() > 0.0);
}

#[test]
fn non_spd_matrix_fails_cleanly() {
    let b = disk_body(ElementKind::T3, MassKind::Lumped);
    let mut factor = CholeskyFactor::new(b.symbolic().clone());
    // M − 10 h² K-like indefinite: negate the mass on one node
    let mut a = iteration_matrix(&b, 1e-8);
    let s = b.symbolic().diagonal_slot(17);
    a[s] = -a[s];
    match factor.refactor(&a) {
        Err(GrancdError::FactorisationFailed { detail, .. }) => {
            assert!(detail.contains("positive definite"), "{detail}")
        }
        other => panic!("expected FactorisationFailed, got {other:?}"),
    }
    assert!(!factor.is_factored());
    assert!(factor.boundary_compliance(b.boundary()).is_err());
    // the factor is usable again after a successful refactorisation
    factor.refactor(&iteration_matrix(&b, 1e-8)).unwrap();
    assert!(factor.is_factored());
    // K_T alone of a compressed free body (negative geometric stiffness) is not SPD either
    let q = affine_positions(b.mesh(), [[0.8, 0.0], [0.0, 0.8]], [0.0, 0.0]);
    let mut f = vec![0.0; q.len()];
    let mut k = vec![0.0; b.symbolic().nnz()];
    b.internal_force_and_tangent(&q, 0.0, &mut f, &mut k)
        .unwrap();
    let err = factor.refactor(&k).unwrap_err();
    assert!(matches!(err, GrancdError::FactorisationFailed { .. }));
    assert!(err.in_particle(3).to_string().contains("particle 3"));
    // wrong length is an input error
    assert!(factor.refactor(&k[1..]).unwrap_err().is_input_error());
}
