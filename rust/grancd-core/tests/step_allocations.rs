//! A Newton iteration of a contact-dynamics step allocates nothing: two runs restored from the
//! same state, one with a much tighter Newton residual tolerance, take their first step on the
//! same contact set (the same detection, the same buffers to size) but with more Newton
//! iterations in the tight one, and allocate exactly as often. The binary has one test, so the
//! global counter sees only it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use grancd_core::contact::box_walls;
use grancd_core::integrator::{ContactSystem, SolverParams};

mod common;
use common::disk_body;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn three_disks(params: SolverParams) -> ContactSystem {
    let r = 0.005;
    let bodies = vec![
        disk_body(r, 24, [0.012, r + 1e-6], 0.34),
        disk_body(r, 24, [0.023, r + 1e-6], 0.34),
        disk_body(0.8 * r, 24, [0.0175, 2.2 * r], 0.34),
    ];
    let walls = box_walls(0.035, 0.021, [0.0, -0.05]).unwrap();
    ContactSystem::new(bodies, walls, 0.3, params).unwrap()
}

/// Allocations and Newton iterations of one step.
fn counted_step(sim: &mut ContactSystem) -> (u64, u32) {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    sim.advance(1).unwrap();
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    // a rejected attempt would be a second step, not more iterations of one
    assert_eq!(sim.last_report().rejections, 0);
    (after - before, sim.last_report().newton_iterations)
}

#[test]
fn newton_iterations_do_not_allocate() {
    let params = SolverParams {
        dt: 2e-4,
        ..Default::default()
    };
    let mut warm_up = three_disks(params.clone());
    warm_up.advance(80).unwrap();
    assert!(
        warm_up.contacts().len() > 10,
        "the disks must be in contact with each other and the walls"
    );
    let state = warm_up.state();

    let tight = SolverParams {
        newton_tol_r: 1e-9,
        ..params.clone()
    };
    let mut loose_run = three_disks(params);
    let mut tight_run = three_disks(tight);
    loose_run.restore(&state).unwrap();
    tight_run.restore(&state).unwrap();
    let (loose_allocations, loose_iterations) = counted_step(&mut loose_run);
    let (tight_allocations, tight_iterations) = counted_step(&mut tight_run);
    assert!(
        tight_iterations > loose_iterations,
        "the tight run must take more Newton iterations ({tight_iterations} vs {loose_iterations})"
    );
    assert_eq!(
        tight_allocations,
        loose_allocations,
        "{} extra Newton iterations allocated {} times",
        tight_iterations - loose_iterations,
        tight_allocations as i64 - loose_allocations as i64
    );
}
