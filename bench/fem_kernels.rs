//! FEM kernel benchmark (plain `main`, no harness): element throughput for f_int and f_int + K_T,
//! and numeric Cholesky refactorisation / solves / boundary compliance of one particle body, for
//! the plain AMD ordering (scalar, or of the nodes with 2 × 2 block solves) and the boundary-last ordering (boundary compliance by 128-RHS solves,
//! option A, or from the trailing block of the factor, option B).
//!
//! Body: polar disk mesh, R = 0.012 m, 64 boundary nodes, 404 T3, 235 nodes (470 DOFs), E = 0.45
//! MPa, ν = 0.34, at a mildly deformed configuration. Every figure is the median over `REPEATS`
//! timed batches. Run with `cargo bench -p grancd-core --bench fem_kernels`.

use grancd_core::fem::element::{deformation_gradient, internal_force, stiffness};
use grancd_core::fem::{Body, BodyOptions, CholeskyFactor, ElementKind, FactorVariant, Mesh};
use grancd_core::material::NeoHookean;
use nalgebra::DMatrix;
use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

const REPEATS: usize = 21;

/// Median wall time (s) of one call of `f`, from `REPEATS` batches of `batch` calls.
fn median_time(batch: usize, mut f: impl FnMut()) -> f64 {
    f(); // warm-up
    let mut t: Vec<f64> = (0..REPEATS)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..batch {
                f();
            }
            start.elapsed().as_secs_f64() / batch as f64
        })
        .collect();
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    t[REPEATS / 2]
}

fn deformed_positions(mesh: &Mesh) -> Vec<f64> {
    mesh.nodes()
        .iter()
        .flat_map(|p| {
            let (x, y) = (p[0], p[1]);
            [
                x * 1.02 + 0.05 * y + 1e-4 * (300.0 * y).sin(),
                0.97 * y - 0.02 * x + 1e-4 * (250.0 * x).cos(),
            ]
        })
        .collect()
}

fn main() {
    // `--vector-width NAME`: run the dispatched kernels at most that wide (the default: the widest)
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--vector-width") {
        let name = args.get(i + 1).map_or("", String::as_str);
        let width = grancd_core::simd::VectorWidth::from_name(name).expect("--vector-width");
        grancd_core::simd::set_vector_width(width);
    }
    println!("vector width: {}", grancd_core::simd::vector_width().name());
    let mesh = Mesh::polar_disk(0.012, 64).expect("disk mesh");
    let material = NeoHookean::new(0.45e6, 0.34).expect("material");
    let q = deformed_positions(&mesh);
    let n_el = mesh.n_triangles();
    println!(
        "body: {} T3, {} nodes, {} DOFs, {} boundary nodes",
        n_el,
        mesh.n_nodes(),
        mesh.n_dofs(),
        mesh.boundary().len()
    );

    // Pure element kernels (no scatter): F, P (and A), element force (and 6×6 K).
    let body = Body::new(mesh.clone(), material, 1180.0, BodyOptions::default()).expect("body");
    let tris = body.reference_elements().to_vec();
    let xs: Vec<[[f64; 2]; 3]> = mesh
        .triangles()
        .iter()
        .map(|t| [0, 1, 2].map(|a| [q[2 * t[a]], q[2 * t[a] + 1]]))
        .collect();
    let t_kernel_f = median_time(200, || {
        for (tri, x) in tris.iter().zip(&xs) {
            let f = deformation_gradient(tri, x);
            let p = material.piola(&f).unwrap();
            black_box(internal_force(tri, &p));
        }
    });
    let t_kernel_fk = median_time(200, || {
        for (tri, x) in tris.iter().zip(&xs) {
            let f = deformation_gradient(tri, x);
            let (p, a) = material.piola_and_tangent(&f).unwrap();
            black_box(internal_force(tri, &p));
            black_box(stiffness(tri, &a));
        }
    });
    println!(
        "element kernels (no scatter): f {:.3} M elem/s, f+K {:.3} M elem/s, (f+K)/f time ratio {:.2}",
        n_el as f64 / t_kernel_f / 1e6,
        n_el as f64 / t_kernel_fk / 1e6,
        t_kernel_fk / t_kernel_f
    );

    for kind in [ElementKind::T3, ElementKind::AveragedNodalJ] {
        let body = Body::new(
            mesh.clone(),
            material,
            1180.0,
            BodyOptions {
                element: kind,
                ..Default::default()
            },
        )
        .expect("body");
        let sym = body.symbolic().clone();
        let mut f = vec![0.0; q.len()];
        let mut k = vec![0.0; sym.nnz()];
        let t_f = median_time(100, || {
            body.internal_force(black_box(&q), 0.0, &mut f).unwrap()
        });
        let t_fk = median_time(100, || {
            body.internal_force_and_tangent(black_box(&q), 0.0, &mut f, &mut k)
                .unwrap()
        });
        println!(
            "{kind:?} body assembly: f {:.1} us ({:.3} M elem/s), f+K {:.1} us ({:.3} M elem/s), ratio (f+K)/f {:.2}",
            t_f * 1e6,
            n_el as f64 / t_f / 1e6,
            t_fk * 1e6,
            n_el as f64 / t_fk / 1e6,
            t_fk / t_f
        );

        // Iteration matrix A = M + θ²h²K (θ = 0.5, h = 1e-4) and its factorisation.
        let mut a = k.clone();
        a.iter_mut().for_each(|x| *x *= 0.25e-8);
        body.add_mass_to(&mut a, 1.0);
        // Old ordering (AMD on everything) vs boundary-last (AMD on the interior, boundary DOFs
        // last); G by 128-RHS solves (option A) vs from the trailing block of L (option B).
        let trailing = sym.trailing().to_vec();
        for (order_label, last) in [("AMD", &[][..]), ("boundary-last", &trailing[..])] {
            for variant in [
                FactorVariant::Simplicial,
                FactorVariant::Supernodal,
                FactorVariant::NodePaired,
            ] {
                if variant == FactorVariant::NodePaired && !last.is_empty() {
                    continue; // node blocks are an ordering of their own
                }
                let sym_v = Arc::new(sym.with_ordering(variant, last).expect("symbolic"));
                let auto = sym
                    .with_ordering(FactorVariant::Auto, last)
                    .expect("symbolic");
                let mut factor = CholeskyFactor::new(sym_v.clone());
                let t_refactor = median_time(50, || factor.refactor(black_box(&a)).unwrap());
                let mut rhs: Vec<f64> = (0..q.len()).map(|i| (i as f64).sin()).collect();
                let t_solve =
                    median_time(200, || factor.solve_in_place(black_box(&mut rhs)).unwrap());
                let t_g_a = median_time(10, || {
                    black_box(
                        factor
                            .boundary_compliance_by_solves(body.boundary())
                            .unwrap(),
                    );
                });
                let mut g = DMatrix::zeros(0, 0);
                let t_g_b = if factor.uses_trailing_block(body.boundary()) {
                    Some(median_time(50, || {
                        factor
                            .boundary_compliance_into(body.boundary(), black_box(&mut g))
                            .unwrap();
                    }))
                } else {
                    None
                };
                let t_g = t_g_b.unwrap_or(t_g_a);
                println!(
                    "{kind:?} Cholesky {order_label} ({variant:?}{}): nnz(A upper) {}, nnz(L) {}; \
                     refactor {:.1} us, solve {:.1} us, G by solves (A) {:.1} us, G from L_BB (B) {}; \
                     refactor + G {:.1} us",
                    if auto.is_supernodal() == (variant == FactorVariant::Supernodal) {
                        ", = Auto"
                    } else {
                        ""
                    },
                    sym_v.nnz(),
                    sym_v.factor_nnz(),
                    t_refactor * 1e6,
                    t_solve * 1e6,
                    t_g_a * 1e6,
                    t_g_b.map_or("n/a".to_string(), |t| format!("{:.1} us", t * 1e6)),
                    (t_refactor + t_g) * 1e6
                );
            }
        }
    }
}
