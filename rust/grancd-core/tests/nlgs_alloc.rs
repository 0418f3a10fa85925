//! Steady-state NLGS solves do not allocate. A binary of its own because the counting global
//! allocator sees every allocation of the process, and a single test keeps other tests out of
//! the count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use grancd_core::contact::{Antagonist, Contact};
use grancd_core::solver::{ContactProblem, NlgsParams, NlgsSolver, NlgsVariant, SplitMix64};
use nalgebra::DMatrix;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    f();
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

const NB: usize = 8;

struct Problem {
    contacts: Vec<Contact>,
    g: Vec<DMatrix<f64>>,
    ufree: Vec<[f64; 2]>,
}

/// Random SPD compliances, particle pairs with several contacts each (so that pair blocks and
/// wide colours occur), and wall contacts.
fn problem(seed: u64, n_bodies: usize, n_pairs: usize) -> Problem {
    let mut rng = SplitMix64::new(seed);
    let g: Vec<DMatrix<f64>> = (0..n_bodies)
        .map(|_| {
            let n = 2 * NB;
            let a = DMatrix::from_fn(n, n, |_, _| rng.normal());
            let b = a.transpose() * &a / n as f64 + DMatrix::identity(n, n) * 0.2;
            let g = b.cholesky().expect("SPD").inverse();
            (&g + g.transpose()) * 0.5
        })
        .collect();
    let mut contacts = Vec::new();
    let mut seen = std::collections::HashSet::new();
    while seen.len() < n_pairs {
        let (p, q) = (rng.below(n_bodies), rng.below(n_bodies));
        if p == q || !seen.insert((p.max(q), p.min(q))) {
            continue;
        }
        let first = rng.below(NB);
        for k in 0..1 + rng.below(3) {
            let angle = rng.uniform(0.0, std::f64::consts::TAU);
            let n = [angle.cos(), angle.sin()];
            contacts.push(Contact {
                candidate: p.max(q),
                node: (first + k) % NB,
                antagonist: Antagonist::Particle {
                    particle: p.min(q),
                    seg_start: k,
                    seg_end: k + 1,
                    xi: rng.next_f64(),
                },
                normal: n,
                tangent: [n[1], -n[0]],
                gap: rng.uniform(-1e-4, 1e-4),
                friction: 0.3,
                second: false,
            });
        }
    }
    for p in 0..n_bodies / 4 {
        contacts.push(Contact {
            candidate: p,
            node: 0,
            antagonist: Antagonist::Wall {
                wall: 0,
                wall_velocity: [0.0, 0.0],
            },
            normal: [0.0, 1.0],
            tangent: [1.0, 0.0],
            gap: -1e-5,
            friction: 0.3,
            second: false,
        });
    }
    let ufree = (0..contacts.len())
        .map(|_| [rng.uniform(-1.0, 1.0), -rng.uniform(0.0, 1.0)])
        .collect();
    Problem { contacts, g, ufree }
}

/// Allocations of: a full `solve`, a `solve_updated` without changes, one with three changed
/// compliances, each after warm-up solves of the same contact set.
fn steady_state_allocations(s: &Problem, params: &NlgsParams) -> [u64; 3] {
    let problem = ContactProblem::new(&s.contacts, &s.g, &s.ufree, 1e-2);
    let mut changed = vec![false; s.g.len()];
    let mut solver = NlgsSolver::new(params.clone()).unwrap();
    let mut p = vec![[0.0, 0.0]; s.contacts.len()];
    solver.solve(&problem, &mut p).unwrap();
    solver.solve_updated(&problem, &mut p, &changed).unwrap();
    let mut cold = vec![[0.0, 0.0]; s.contacts.len()];
    let full = allocations_during(|| {
        let report = solver.solve(&problem, &mut cold).unwrap();
        assert!(report.converged && report.sweeps > 10);
    });
    let same = allocations_during(|| {
        solver.solve_updated(&problem, &mut p, &changed).unwrap();
    });
    changed[1] = true;
    changed[7] = true;
    changed[30] = true;
    let updated = allocations_during(|| {
        solver.solve_updated(&problem, &mut p, &changed).unwrap();
    });
    [full, same, updated]
}

#[test]
fn steady_state_solves_do_not_allocate() {
    let s = problem(3, 60, 150);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    for variant in [NlgsVariant::Plain, NlgsVariant::default()] {
        for parallel in [false, true] {
            let params = NlgsParams {
                variant,
                parallel,
                tol: 1e-8,
                ..Default::default()
            };
            // called from a worker thread: everything stays inside the pool
            let inside = pool.install(|| steady_state_allocations(&s, &params));
            println!("{variant:?}, parallel {parallel}: inside the pool {inside:?}");
            assert_eq!(inside, [0, 0, 0], "{variant:?}, parallel {parallel}");
            // called from outside the pool, as the integrator does: see below
            let outside = steady_state_allocations(&s, &params);
            println!("{variant:?}, parallel {parallel}: outside the pool {outside:?}");
            assert!(outside.iter().sum::<u64>() <= 1, "{outside:?}");
        }
    }
    // Many solves of one solver, from outside and from inside the pool. The parallel sweeps of
    // a solve run in one job handed to the pool; from outside, rayon injects that job through
    // its global queue, which allocates one block per 63 jobs (crossbeam-deque's injector).
    // The same solves from inside the pool, and sequential solves, allocate nothing.
    let params = NlgsParams {
        tol: 1e-8,
        ..Default::default()
    };
    let problem = ContactProblem::new(&s.contacts, &s.g, &s.ufree, 1e-2);
    let changed = vec![false; s.g.len()];
    let n = 252;
    for parallel in [true, false] {
        let mut solver = NlgsSolver::new(NlgsParams {
            parallel,
            ..params.clone()
        })
        .unwrap();
        let mut p = vec![[0.0, 0.0]; s.contacts.len()];
        solver.solve(&problem, &mut p).unwrap();
        let mut repeat = || {
            allocations_during(|| {
                for _ in 0..n {
                    solver.solve_updated(&problem, &mut p, &changed).unwrap();
                }
            })
        };
        let outside = repeat();
        let inside = pool.install(repeat);
        println!("{n} solves, parallel {parallel}: {outside} allocations from outside the pool, {inside} from inside");
        assert_eq!(inside, 0);
        if parallel {
            assert!(outside <= 1 + n as u64 / 63, "{outside}");
        } else {
            assert_eq!(outside, 0);
        }
    }
}
