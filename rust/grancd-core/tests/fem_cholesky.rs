//! Sparse Cholesky of a particle's iteration matrix: boundary compliance against a dense inverse,
//! sharing of the pattern and symbolic analysis, reuse across refactorisations, failure on
//! non-SPD matrices.

mod common;

use common::*;
use grancd_core::fem::{
    Body, BodyOptions, BodyStepper, CholeskyFactor, ElementKind, FactorVariant, MassKind, Mesh,
    ThetaParams,
};
use grancd_core::material::NeoHookean;
use grancd_core::GrancdError;
use nalgebra::DMatrix;
use std::sync::Arc;

const R: f64 = 0.012;

/// Element and mass kinds whose iteration matrices are checked.
const BODY_KINDS: [(ElementKind, MassKind); 3] = [
    (ElementKind::T3, MassKind::Lumped),
    (ElementKind::T3, MassKind::Consistent),
    (ElementKind::AveragedNodalJ, MassKind::Lumped),
];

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
fn node_block_solves_match_the_dense_solve() {
    for (kind, mass) in BODY_KINDS {
        let b = disk_body(kind, mass);
        assert!(b.symbolic().is_node_paired(), "{kind:?}/{mass:?}");
        let a = iteration_matrix(&b, 0.25e-6);
        let mut paired = CholeskyFactor::new(b.symbolic().clone());
        paired.refactor(&a).unwrap();
        let plain = b.symbolic().with_variant(FactorVariant::Auto).unwrap();
        assert!(!plain.is_node_paired());
        let mut reference = CholeskyFactor::new(Arc::new(plain));
        reference.refactor(&a).unwrap();
        let dense = b.symbolic().to_dense(&a);
        let n = dense.nrows();
        let rhs: Vec<f64> = (0..n).map(|i| ((i * 7919) % 101) as f64 - 50.0).collect();
        let exact = dense
            .clone()
            .cholesky()
            .expect("SPD")
            .solve(&nalgebra::DVector::from_column_slice(&rhs));
        let (mut x, mut y) = (rhs.clone(), rhs.clone());
        paired.solve_in_place(&mut x).unwrap();
        reference.solve_in_place(&mut y).unwrap();
        let scale = exact.amax();
        let err_paired = x
            .iter()
            .zip(exact.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let err_plain = y
            .iter()
            .zip(exact.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            err_paired <= 1e-10 * scale,
            "{kind:?}/{mass:?}: {err_paired:e} of {scale:e}"
        );
        assert!(
            err_plain <= 1e-10 * scale,
            "{kind:?}/{mass:?}: {err_plain:e} of {scale:e}"
        );
        // a refactorisation replaces the solves' copy of the blocks: (2A)⁻¹ b = x / 2
        let doubled: Vec<f64> = a.iter().map(|v| 2.0 * v).collect();
        paired.refactor(&doubled).unwrap();
        let mut half = rhs.clone();
        paired.solve_in_place(&mut half).unwrap();
        for (h, full) in half.iter().zip(&x) {
            assert!(
                (h - 0.5 * full).abs() <= 1e-12 * scale,
                "{kind:?}: {h} vs {full}/2"
            );
        }
        // the same factor fill as the scalar AMD ordering, within a tenth
        let (np, na) = (b.symbolic().factor_nnz(), reference.symbolic().factor_nnz());
        assert!(
            (np as f64) <= 1.1 * na as f64,
            "{kind:?}: nnz(L) {np} against {na}"
        );
    }
}

#[test]
fn node_pairing_needs_an_even_size() {
    let col_ptr = vec![0, 1, 3, 5];
    let row_idx = vec![0, 0, 1, 1, 2];
    let err = grancd_core::fem::SymbolicFactor::from_upper_csc_with(
        3,
        col_ptr,
        row_idx,
        FactorVariant::NodePaired,
    )
    .unwrap_err();
    assert!(err.to_string().contains("even matrix size"), "{err}");
}

#[test]
fn boundary_compliance_matches_dense_inverse() {
    for (kind, mass) in BODY_KINDS {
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

/// max |x − y| / max |y|.
fn rel_diff(x: &DMatrix<f64>, y: &DMatrix<f64>) -> f64 {
    (x - y).amax() / y.amax()
}

/// The boundary block of the dense inverse of A (boundary node k ↔ rows 2k, 2k+1).
fn dense_boundary_inverse(b: &Body, a: &[f64]) -> DMatrix<f64> {
    let inv = b.symbolic().to_dense(a).cholesky().expect("SPD").inverse();
    let dofs = b.mesh().boundary_dofs();
    DMatrix::from_fn(dofs.len(), dofs.len(), |r, c| inv[(dofs[r], dofs[c])])
}

#[test]
fn trailing_block_compliance_matches_solves_and_dense_inverse() {
    for (kind, mass) in [
        (ElementKind::T3, MassKind::Lumped),
        (ElementKind::T3, MassKind::Consistent),
        (ElementKind::AveragedNodalJ, MassKind::Lumped),
        (ElementKind::AveragedNodalJ, MassKind::Consistent),
    ] {
        let b = disk_body(kind, mass);
        assert!(b.symbolic().trailing().is_empty());
        let sym = b.compliance_symbolic();
        assert_eq!(sym.trailing(), b.mesh().boundary_dofs().as_slice());
        let a = iteration_matrix(&b, 0.25e-6);
        let reference = dense_boundary_inverse(&b, &a);
        let plain_amd = Arc::new(sym.with_ordering(FactorVariant::Auto, &[]).unwrap());
        for (label, s) in [
            ("boundary-last, auto", sym.clone()),
            (
                "boundary-last, simplicial",
                Arc::new(sym.with_variant(FactorVariant::Simplicial).unwrap()),
            ),
            (
                "boundary-last, supernodal",
                Arc::new(sym.with_variant(FactorVariant::Supernodal).unwrap()),
            ),
            ("plain AMD", plain_amd.clone()),
        ] {
            let mut factor = CholeskyFactor::new(s.clone());
            factor.refactor(&a).unwrap();
            assert_eq!(
                factor.uses_trailing_block(b.boundary()),
                !s.trailing().is_empty(),
                "{label}"
            );
            let g = factor.boundary_compliance(b.boundary()).unwrap();
            let g_solves = factor.boundary_compliance_by_solves(b.boundary()).unwrap();
            assert_eq!(
                g,
                g.transpose(),
                "{kind:?} {mass:?} {label}: G not symmetric"
            );
            for (what, x) in [("G", &g), ("G by solves", &g_solves)] {
                let rel = rel_diff(x, &reference);
                assert!(
                    rel < 1e-10,
                    "{kind:?} {mass:?} {label}: {what} vs dense inverse {rel:.3e}"
                );
            }
            let rel = rel_diff(&g, &g_solves);
            assert!(
                rel < 1e-10,
                "{kind:?} {mass:?} {label}: G vs solves {rel:.3e}"
            );
            // writing into a reused matrix (of the wrong shape, then the right one)
            let mut into = DMatrix::from_element(3, 5, f64::NAN);
            for _ in 0..2 {
                factor
                    .boundary_compliance_into(b.boundary(), &mut into)
                    .unwrap();
                assert_eq!(into, g);
            }
            // another boundary list than the trailing one falls back to the solves
            let some: Vec<usize> = b.boundary()[..5].to_vec();
            assert!(!factor.uses_trailing_block(&some));
            let part = factor.boundary_compliance(&some).unwrap();
            assert_eq!(part.shape(), (10, 10));
            assert!(rel_diff(&part, &reference.view((0, 0), (10, 10)).into_owned()) < 1e-10);
        }
        // the ordering changes the factor, not the matrix it solves
        let n = b.n_dofs();
        let rhs: Vec<f64> = (0..n).map(|i| (0.91 * i as f64).cos()).collect();
        let mut x_new = rhs.clone();
        let mut x_old = rhs.clone();
        let mut f_new = CholeskyFactor::new(sym.clone());
        let mut f_old = CholeskyFactor::new(plain_amd);
        f_new.refactor(&a).unwrap();
        f_old.refactor(&a).unwrap();
        f_new.solve_in_place(&mut x_new).unwrap();
        f_old.solve_in_place(&mut x_old).unwrap();
        let diff: Vec<f64> = x_new.iter().zip(&x_old).map(|(p, q)| p - q).collect();
        assert!(max_abs(&diff) < 1e-12 * max_abs(&x_old));
    }
}

#[test]
fn stepper_compliance_uses_the_trailing_block() {
    let b = disk_body(ElementKind::T3, MassKind::Lumped);
    let mut s = BodyStepper::new(b).unwrap();
    let p = ThetaParams {
        h: 1e-4,
        ..Default::default()
    };
    let v = vec![0.02; s.body().n_dofs()];
    s.refresh_iteration_matrix(&v, &p).unwrap();
    // solves use the plain fill-reducing order, the compliance the boundary-last one
    assert!(!s.factor().uses_trailing_block(s.body().boundary()));
    let g = s.boundary_compliance().unwrap();
    assert!(s
        .compliance_factor()
        .uses_trailing_block(s.body().boundary()));
    let mut into = DMatrix::zeros(0, 0);
    s.boundary_compliance_into(&mut into).unwrap();
    assert_eq!(g, into);
    let g_solves = s
        .factor()
        .boundary_compliance_by_solves(s.body().boundary())
        .unwrap();
    assert!(rel_diff(&g, &g_solves) < 1e-10);
}

#[test]
fn bad_trailing_lists_are_refused() {
    let b = disk_body(ElementKind::T3, MassKind::Lumped);
    let sym = b.symbolic();
    let n = b.n_dofs();
    assert!(sym.with_ordering(FactorVariant::Auto, &[0, 1, 0]).is_err());
    assert!(sym.with_ordering(FactorVariant::Auto, &[n]).is_err());
    // every DOF trailing is a valid (identity-like) ordering
    let all: Vec<usize> = (0..n).rev().collect();
    let s = Arc::new(sym.with_ordering(FactorVariant::Auto, &all).unwrap());
    let mut f = CholeskyFactor::new(s);
    f.refactor(&iteration_matrix(&b, 1e-8)).unwrap();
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
