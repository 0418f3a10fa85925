//! The kernels' AVX2 and AVX-512 copies give the bits of the baseline build
//! (docs/method.md#vector-width). One test in its own binary, because the vector width is
//! process-wide.

use grancd_core::contact::box_walls;
use grancd_core::fem::{Body, BodyOptions, ElementKind, MassKind, Mesh};
use grancd_core::integrator::{ContactSystem, SolverParams, SystemState};
use grancd_core::material::NeoHookean;
use grancd_core::simd::{set_vector_width, widest_supported, VectorWidth};

/// Nine disks in a 3 × 3 block, 50 µm apart, in a box whose top wall comes down at 0.1 m/s.
fn block_of_disks(element: ElementKind, mu: f64) -> ContactSystem {
    let r = 0.005;
    let gap = 5e-5;
    let mut bodies = Vec::new();
    for row in 0..3 {
        for col in 0..3 {
            let centre = [
                r + gap + col as f64 * (2.0 * r + gap),
                r + gap + row as f64 * (2.0 * r + gap),
            ];
            let mesh = Mesh::polar_disk(r, 20)
                .unwrap()
                .transformed(1.0, 0.0, centre)
                .unwrap();
            let options = BodyOptions {
                element,
                mass: MassKind::Lumped,
            };
            let material = NeoHookean::new(0.45e6, 0.45).unwrap();
            bodies.push(Body::new(mesh, material, 1180.0, options).unwrap());
        }
    }
    let side = 6.0 * r + 4.0 * gap;
    let walls = box_walls(side, side + 1e-4, [0.0, -0.1]).unwrap();
    let params = SolverParams {
        dt: 1e-4,
        ..Default::default()
    };
    ContactSystem::new(bodies, walls, mu, params).unwrap()
}

fn run(element: ElementKind, mu: f64, width: VectorWidth, steps: u64) -> (SystemState, usize) {
    assert_eq!(set_vector_width(width), width.min(widest_supported()));
    let mut sim = block_of_disks(element, mu);
    sim.advance(steps).unwrap();
    let contacts = sim.contacts().len();
    (sim.state(), contacts)
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn every_vector_width_gives_the_same_bits() {
    let widths = [
        VectorWidth::Baseline,
        VectorWidth::Avx2,
        VectorWidth::Avx512,
    ];
    eprintln!("widest on this CPU: {:?}", widest_supported());
    for (element, mu) in [(ElementKind::T3, 0.3), (ElementKind::AveragedNodalJ, 0.0)] {
        let (reference, contacts) = run(element, mu, VectorWidth::Baseline, 150);
        // the block is compressed: every disk touches its neighbours or a wall
        assert!(contacts >= 30, "{element:?}: only {contacts} contacts");
        for &width in &widths[1..] {
            let (state, _) = run(element, mu, width, 150);
            for (a, b) in reference.particles.iter().zip(&state.particles) {
                assert_eq!(
                    bits(&a.positions),
                    bits(&b.positions),
                    "{element:?} {width:?}"
                );
                assert_eq!(
                    bits(&a.velocities),
                    bits(&b.velocities),
                    "{element:?} {width:?}"
                );
            }
            let impulses = |s: &SystemState| {
                s.warm_start
                    .iter()
                    .flat_map(|e| [e.1[0].to_bits(), e.1[1].to_bits()])
                    .collect::<Vec<_>>()
            };
            assert_eq!(
                impulses(&reference),
                impulses(&state),
                "{element:?} {width:?}"
            );
        }
    }
    set_vector_width(VectorWidth::Avx512);
    assert_eq!(VectorWidth::from_name("avx2").unwrap(), VectorWidth::Avx2);
    let err = VectorWidth::from_name("sse9").unwrap_err().to_string();
    assert!(
        err.contains("vector_width") && err.contains("sse9") && err.contains("avx512"),
        "{err}"
    );
}
