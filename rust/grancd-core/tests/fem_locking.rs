//! Volumetric locking of plain T3 at ν = 0.495 and its relief by the averaged-nodal-J element.
//!
//! Block 20 × 20 mm on an irregular mesh, bottom clamped, top pushed down by a parabolic profile
//! (1e-6 relative, linear regime), sides free: a nearly incompressible block has to flow sideways,
//! which T3 on irregular meshes over-constrains. Measured: the secant stiffness (total top force /
//! peak indentation) against a 32 × 32 averaged-J reference.

mod common;

use common::*;
use grancd_core::fem::{solve_static, Body, BodyOptions, ElementKind, StaticParams};
use grancd_core::material::NeoHookean;

const L: f64 = 0.02;

fn indentation_stiffness(n: usize, nu: f64, kind: ElementKind) -> f64 {
    let mesh = block_mesh(L, L, n, n, 0.25, 1);
    let mut b = Body::new(
        mesh.clone(),
        NeoHookean::new(0.45e6, nu).unwrap(),
        1180.0,
        BodyOptions {
            element: kind,
            ..Default::default()
        },
    )
    .unwrap();
    let delta = 1e-6 * L;
    let mut bc = Vec::new();
    for a in nodes_on(&mesh, 1, 0.0) {
        bc.push((2 * a, mesh.nodes()[a][0]));
        bc.push((2 * a + 1, 0.0));
    }
    let top = nodes_on(&mesh, 1, L);
    for &a in &top {
        let x = mesh.nodes()[a][0] / L;
        bc.push((2 * a + 1, L - delta * 4.0 * x * (1.0 - x)));
    }
    solve_static(&mut b, &bc, None, &StaticParams::default()).unwrap();
    let mut f = vec![0.0; mesh.n_dofs()];
    b.internal_force(b.q(), 0.0, &mut f).unwrap();
    top.iter().map(|&a| -f[2 * a + 1]).sum::<f64>() / delta
}

#[test]
fn averaged_nodal_j_relieves_volumetric_locking() {
    let reference = indentation_stiffness(32, 0.495, ElementKind::AveragedNodalJ);
    let reference_t3 = indentation_stiffness(32, 0.495, ElementKind::T3);
    // the two kinds converge to the same stiffness
    assert!(
        (reference_t3 / reference - 1.0).abs() < 0.01,
        "{reference_t3} vs {reference}"
    );
    for n in [4, 8] {
        let t3 = indentation_stiffness(n, 0.495, ElementKind::T3) / reference - 1.0;
        let avg = indentation_stiffness(n, 0.495, ElementKind::AveragedNodalJ) / reference - 1.0;
        eprintln!(
            "nu 0.495, {n}x{n}: stiffness error T3 {:+.2} %, averaged-J {:+.2} %",
            100.0 * t3,
            100.0 * avg
        );
        assert!(t3 > 0.04, "T3 should lock: {t3}");
        assert!(avg.abs() < 0.3 * t3, "averaged-J error {avg} vs T3 {t3}");
    }
    // compressible material: no locking, both kinds close
    let r3 = indentation_stiffness(16, 0.3, ElementKind::AveragedNodalJ);
    for kind in [ElementKind::T3, ElementKind::AveragedNodalJ] {
        let e = indentation_stiffness(4, 0.3, kind) / r3 - 1.0;
        assert!(e.abs() < 0.08, "{kind:?} at nu 0.3: {e}");
    }
}
