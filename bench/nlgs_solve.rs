//! Contact-solver benchmark (plain `main`, no harness) on a jammed-like packing: time per solve
//! with a full rebuild of the solver form (`solve`) vs the Newton-iteration path
//! (`solve_updated`), sweeps of a warm-started second solve, the cost of a convergence check,
//! and a sweep on 1 vs 2 threads.
//!
//! Packing: a 10 × 10 triangular lattice of polar-disk meshes (R = 6 mm ± 10 %, 64 boundary
//! nodes, E = 0.45 MPa, ν = 0.34) overlapping by ~6 % of R inside a rigid box, so that every
//! disk touches its neighbours; contacts come from the real detector, compliances `G_p` from the
//! real θ-stepper (h = 1e-4 s). The gaps are scaled to 1e-3 of the geometric overlap and the free
//! velocities are those of a uniform compression at 1 /s, as in a packing just past jamming.
//! Every figure is the median over `REPEATS` timed runs. Run with
//! `cargo bench -p grancd-core --bench nlgs_solve [-- --side N --spacing S]`: an N × N lattice
//! (default 10) at centre spacing S · 2R (default 0.97; smaller packs the disks closer, so that
//! more boundary nodes touch). It prints the compact compliances' total size against the L3
//! cache, since a sweep streams one of them per pair body: the time per contact and sweep at
//! N = 10 against N = 20 shows what the cache costs.

use grancd_core::contact::{box_walls, Contact, DetectionParams, Detector};
use grancd_core::fem::{Body, BodyOptions, BodyStepper, Mesh, ThetaParams};
use grancd_core::material::NeoHookean;
use grancd_core::solver::{ContactProblem, NlgsParams, NlgsSolver, SplitMix64};
use nalgebra::DMatrix;
use std::time::Instant;

const REPEATS: usize = 11;

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    t[t.len() / 2]
}

/// Median wall time (s) of `f` over `REPEATS` runs after one warm-up run.
fn time(mut f: impl FnMut()) -> f64 {
    f();
    median(
        (0..REPEATS)
            .map(|_| {
                let t0 = Instant::now();
                f();
                t0.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

struct Packing {
    contacts: Vec<Contact>,
    g: Vec<DMatrix<f64>>,
    /// Free local velocities of the compression field.
    ufree: Vec<[f64; 2]>,
}

/// Lattice side and spacing factor from `--side N --spacing S`.
fn lattice_args() -> (usize, f64) {
    let args: Vec<String> = std::env::args().collect();
    let value = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .map(|v| {
                v.parse::<f64>()
                    .unwrap_or_else(|_| panic!("{name} {v}: expected a number"))
            })
    };
    let side = value("--side").unwrap_or(10.0);
    let spacing = value("--spacing").unwrap_or(0.97);
    assert!(
        side >= 2.0 && side.fract() == 0.0,
        "--side {side}: expected an integer >= 2"
    );
    assert!(
        (0.8..=1.0).contains(&spacing),
        "--spacing {spacing}: expected 0.8 ..= 1.0"
    );
    (side as usize, spacing)
}

fn packing(side: usize, spacing_factor: f64) -> Packing {
    let (nx, ny, r0, n_b) = (side, side, 0.006, 64usize);
    let spacing = 2.0 * r0 * spacing_factor;
    let mut rng = SplitMix64::new(7);
    let material = NeoHookean::new(0.45e6, 0.34).expect("material");
    let mut bodies = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let x = r0 + spacing * (i as f64 + 0.5 * (j % 2) as f64);
            let y = r0 + spacing * 0.866 * j as f64;
            let r = r0 * rng.uniform(0.97, 1.0);
            let mesh = Mesh::polar_disk(r, n_b)
                .expect("mesh")
                .transformed(1.0, 0.0, [x, y])
                .expect("mesh");
            bodies.push(Body::new(mesh, material, 1180.0, BodyOptions::default()).expect("body"));
        }
    }
    let width = spacing * (nx as f64 + 0.5) + 2.0 * r0 - spacing;
    let height = spacing * 0.866 * (ny - 1) as f64 + 2.0 * r0;
    let walls = box_walls(width * 0.995, height * 0.995, [0.0, 0.0]).expect("walls");
    let boundaries: Vec<Vec<[f64; 2]>> = bodies
        .iter()
        .map(|b| {
            let q = b.q();
            b.boundary()
                .iter()
                .map(|&n| [q[2 * n], q[2 * n + 1]])
                .collect()
        })
        .collect();
    let params = DetectionParams::new(0.1 * r0, 0.2);
    let mut contacts = Detector::new()
        .detect(&boundaries, &walls, &params)
        .expect("detection");
    for c in &mut contacts {
        c.gap *= 1e-3;
    }
    let tp = ThetaParams {
        h: 1e-4,
        ..Default::default()
    };
    let centre = [0.5 * width, 0.5 * height];
    let mut g = Vec::new();
    let mut boundary_v = Vec::new();
    for body in &bodies {
        let v: Vec<f64> = body
            .q()
            .chunks(2)
            .flat_map(|x| [-(x[0] - centre[0]), -(x[1] - centre[1])])
            .collect();
        let mut stepper = BodyStepper::new(body.clone()).expect("stepper");
        stepper.refresh_iteration_matrix(&v, &tp).expect("refresh");
        g.push(stepper.boundary_compliance().expect("compliance"));
        boundary_v.push(
            body.boundary()
                .iter()
                .flat_map(|&n| [v[2 * n], v[2 * n + 1]])
                .collect::<Vec<f64>>(),
        );
    }
    let ufree = contacts
        .iter()
        .map(|c| {
            let ant: &[f64] = c
                .antagonist_particle()
                .map(|q| boundary_v[q].as_slice())
                .unwrap_or(&[]);
            c.local_velocity(&boundary_v[c.candidate], ant)
        })
        .collect();
    Packing { contacts, g, ufree }
}

fn main() {
    let (side, spacing) = lattice_args();
    let s = packing(side, spacing);
    let h = 1e-4;
    let m = s.contacts.len();
    let params = NlgsParams::default();
    let problem = ContactProblem::new(&s.contacts, &s.g, &s.ufree, h);
    let mut solver = NlgsSolver::new(params.clone()).expect("solver");
    let mut p0 = vec![[0.0, 0.0]; m];
    let first = solver.solve(&problem, &mut p0).expect("solve");
    let active = solver.active_boundary_nodes();
    let compact_mb: f64 = active
        .iter()
        .map(|&n| (2 * n * 2 * n * 8) as f64 / 1e6)
        .sum();
    println!(
        "lattice {side} x {side} at spacing {spacing} x 2R: active boundary nodes per disk \
         {:.1} of 64 (mean); compact compliances {compact_mb:.1} MB in all",
        active.iter().sum::<usize>() as f64 / active.len() as f64
    );
    println!(
        "packing: {} disks, {} contacts, {} pairs, {} colours; cold solve: {} sweeps, converged {}",
        s.g.len(),
        m,
        first.n_pairs,
        first.n_colours,
        first.sweeps,
        first.converged
    );

    // A Newton-like second solve: free velocities moved by ~1 %, warm start from the first.
    let mut rng = SplitMix64::new(11);
    let ufree2: Vec<[f64; 2]> = s
        .ufree
        .iter()
        .map(|u| {
            [
                u[0] * (1.0 + 0.01 * rng.uniform(-1.0, 1.0)),
                u[1] * (1.0 + 0.01 * rng.uniform(-1.0, 1.0)),
            ]
        })
        .collect();
    let problem2 = ContactProblem::new(&s.contacts, &s.g, &ufree2, h);
    let changed: Vec<bool> = (0..s.g.len()).map(|p| p % 20 == 0).collect();
    for check_every in [1usize, 10] {
        let mut p = p0.clone();
        let rep = NlgsSolver::new(NlgsParams {
            check_every,
            ..params.clone()
        })
        .expect("solver")
        .solve(&problem2, &mut p)
        .expect("solve");
        println!(
            "warm-started 2nd solve, check_every {check_every:2}: {} sweeps, {} checks, \
             converged {}",
            rep.sweeps, rep.checks, rep.converged
        );
    }

    let old = time(|| {
        let mut p = p0.clone();
        solver.solve(&problem2, &mut p).expect("solve");
    });
    let new = time(|| {
        let mut p = p0.clone();
        solver
            .solve_updated(&problem2, &mut p, &changed)
            .expect("solve");
    });
    let unchanged = vec![false; s.g.len()];
    let new0 = time(|| {
        let mut p = p0.clone();
        solver
            .solve_updated(&problem2, &mut p, &unchanged)
            .expect("solve");
    });
    let prep = time(|| solver.prepare(&problem2).expect("prepare"));
    println!(
        "time per warm-started solve: solve (full rebuild) {:.3} ms, solve_updated (5 % of G \
         changed) {:.3} ms, solve_updated (none changed) {:.3} ms; prepare alone {:.3} ms",
        1e3 * old,
        1e3 * new,
        1e3 * new0,
        1e3 * prep
    );
    // The rebuild at a new time step, as the integrator calls it: every G_p stamped, none
    // rewritten since the last solve, so the compact compliances are kept.
    let stamps = vec![1u64; s.g.len()];
    let stamped = problem2.with_compliance_stamps(&stamps);
    let kept = time(|| {
        let mut p = p0.clone();
        solver.solve(&stamped, &mut p).expect("solve");
    });
    let prep_kept = time(|| solver.prepare(&stamped).expect("prepare"));
    println!(
        "full rebuild with unchanged compliance stamps (compacts kept): solve {:.3} ms, \
         prepare alone {:.3} ms",
        1e3 * kept,
        1e3 * prep_kept
    );

    // Fixed sweeps (tol = 0): cost of a check, and 1 vs 2 threads.
    let fixed = |check_every: usize, parallel: bool| NlgsParams {
        tol: 0.0,
        max_sweeps: 40,
        check_every,
        parallel,
        ..params.clone()
    };
    let sweep_time = |params: NlgsParams, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        let mut solver = NlgsSolver::new(params.clone()).expect("solver");
        let mut p = p0.clone();
        solver.solve(&problem2, &mut p).expect("solve");
        let t = pool.install(|| {
            time(|| {
                let mut p = p0.clone();
                solver
                    .solve_updated(&problem2, &mut p, &unchanged)
                    .expect("solve");
            })
        });
        t / params.max_sweeps as f64
    };
    let no_check = sweep_time(fixed(40, true), 1);
    let check = sweep_time(fixed(1, true), 1);
    println!(
        "sweep on 1 thread: {:.3} ms without check, {:.3} ms with check (+{:.1} %)",
        1e3 * no_check,
        1e3 * check,
        100.0 * (check / no_check - 1.0)
    );
    let seq = sweep_time(fixed(40, false), 1);
    let t1 = sweep_time(fixed(40, true), 1);
    let t2 = sweep_time(fixed(40, true), 2);
    println!(
        "sweep: sequential schedule {:.3} ms; coloured 1 thread {:.3} ms, 2 threads {:.3} ms \
         (ratio {:.2})",
        1e3 * seq,
        1e3 * t1,
        1e3 * t2,
        t2 / t1
    );
    println!(
        "per contact and sweep: sequential {:.0} ns, coloured 1 thread {:.0} ns",
        1e9 * seq / m as f64,
        1e9 * t1 / m as f64
    );
}
