//! Contact dynamics of meshed disks between rigid walls.

use grancd_core::contact::{box_walls, Wall};
use grancd_core::integrator::{ContactSystem, RegrowPolicy, SolverParams};

mod common;
use common::disk_body;

/// Johnson's plane-strain Hertz law for a disk between rigid plates: Δ/D as a function of
/// P/(E* R), inverted by bisection.
fn hertz_load(delta_over_d: f64) -> f64 {
    let diameter_change = |p: f64| {
        let b = (4.0 * p / std::f64::consts::PI).sqrt();
        (p / std::f64::consts::PI) * (2.0 * (4.0 / b).ln() - 1.0)
    };
    let (mut lo, mut hi) = (1e-8, 0.5);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if diameter_change(mid) < delta_over_d {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn hertz_reference_table() {
    // Johnson's law evaluated at four compressions (independent of the bisection)
    for (d, p) in [
        (0.005, 2.032e-3),
        (0.01, 4.535e-3),
        (0.02, 1.029e-2),
        (0.05, 3.148e-2),
    ] {
        assert!(
            (hertz_load(d) / p - 1.0).abs() < 2e-3,
            "{d}: {}",
            hertz_load(d)
        );
    }
}

/// Compression Δ/D from which the Hertz contact width 2a = 2R √(4P/(π E* R)) (≈ 0.15 R at
/// Δ/D = 0.01) spans more than one node spacing 2πR/64 ≈ 0.098 R of the 64-node boundary; below
/// it one node carries the load and the coarse mesh is stiffer than Hertz (+40 % at Δ/D = 2e-4,
/// +15 % at 4e-3, the point-load singularity it cannot represent).
const HERTZ_RESOLVED_FROM: f64 = 0.01;

/// |P/P_Hertz − 1| allowed from HERTZ_RESOLVED_FROM to the end of the loading (Δ/D = 0.022):
/// measured between −0.1 % and +6.1 % (the mesh error of a contact 2–3 nodes wide), while a
/// stiffness 20 % off fails at once (measured with E × 0.8: −21 %, E × 1.2: +32 % at Δ/D = 0.01).
const HERTZ_TOLERANCE: f64 = 0.10;

#[test]
fn disk_between_plates_quasi_static() {
    let r = 0.00625;
    let nu = 0.34;
    let body = disk_body(r, 64, [2.0 * r, r + 1e-6], nu);
    let e_star = 0.45e6 / (1.0 - nu * nu);
    let speed = 0.002;
    let walls = box_walls(4.0 * r, 2.0 * r + 2e-6, [0.0, -speed]).unwrap();
    let params = SolverParams {
        dt: 2e-3,
        theta: 1.0,
        ..Default::default()
    };
    let mut sim = ContactSystem::new(vec![body], walls, 0.0, params).unwrap();
    let mut resolved = 0;
    for _ in 0..70 {
        sim.advance(1).unwrap();
        let rep = sim.last_report();
        let walls: &[Wall] = sim.walls();
        let gap = walls[1].point[1] - walls[0].point[1];
        let delta_over_d = (2.0 * r - gap) / (2.0 * r);
        let p_bottom = rep.wall_forces[0].normal_force / (e_star * r);
        let p_top = rep.wall_forces[1].normal_force / (e_star * r);
        let hertz = if delta_over_d > 0.0 {
            hertz_load(delta_over_d)
        } else {
            0.0
        };
        eprintln!(
            "{delta_over_d:.5} {p_bottom:.4e} {p_top:.4e} hertz {hertz:.4e} newton {} sweeps {} \
             pen {:.2e}",
            rep.newton_iterations, rep.nlgs_sweeps, rep.max_penetration
        );
        // quasi-static: both plates carry the same load (measured within 3e-4 once loaded)
        if delta_over_d > 0.002 {
            assert!(
                (p_top / p_bottom - 1.0).abs() < 1e-3,
                "{delta_over_d}: {p_top} {p_bottom}"
            );
        }
        if delta_over_d >= HERTZ_RESOLVED_FROM {
            let error = p_bottom / hertz - 1.0;
            assert!(
                error.abs() < HERTZ_TOLERANCE,
                "Δ/D = {delta_over_d}: P/(E*R) = {p_bottom}, Hertz {hertz} ({error:+.3})"
            );
            resolved += 1;
        }
    }
    // the loading reaches Δ/D = 0.022: 39 steps past HERTZ_RESOLVED_FROM
    assert_eq!(resolved, 39);
}

fn three_disks() -> ContactSystem {
    let r = 0.005;
    let bodies = vec![
        disk_body(r, 24, [0.012, r + 1e-6], 0.34),
        disk_body(r, 24, [0.023, r + 1e-6], 0.34),
        disk_body(0.8 * r, 24, [0.0175, 2.2 * r], 0.34),
    ];
    let walls = box_walls(0.035, 0.021, [0.0, -0.05]).unwrap();
    let params = SolverParams {
        dt: 2e-4,
        ..Default::default()
    };
    ContactSystem::new(bodies, walls, 0.3, params).unwrap()
}

/// A run resumed from a checkpoint continues bit for bit like the uninterrupted run.
#[test]
fn restored_state_continues_identically() {
    let mut reference = three_disks();
    reference.advance(60).unwrap();
    let checkpoint = reference.state();
    reference.advance(60).unwrap();

    let mut resumed = three_disks();
    resumed.restore(&checkpoint).unwrap();
    assert_eq!(resumed.step_count(), 60);
    resumed.advance(60).unwrap();
    assert!(
        !reference.contacts().is_empty(),
        "the test must exercise contacts"
    );
    for p in 0..3 {
        assert_eq!(resumed.body(p).unwrap().q(), reference.body(p).unwrap().q());
        assert_eq!(resumed.body(p).unwrap().v(), reference.body(p).unwrap().v());
    }
    assert_eq!(resumed.impulses(), reference.impulses());
    assert_eq!(resumed.time(), reference.time());
    assert_eq!(resumed.state(), reference.state());
}

/// A checkpoint refused part-way (the last particle's positions mirrored, which inverts every
/// element of it, after the others were set) leaves the system as it was: it goes on exactly
/// like a system that never saw it.
#[test]
fn a_refused_checkpoint_changes_nothing() {
    let mut reference = three_disks();
    reference.advance(60).unwrap();
    let mut refused = three_disks();
    refused.advance(60).unwrap();
    let mut other = three_disks();
    other.advance(30).unwrap();
    let mut bad = other.state();
    let last = bad.particles.len() - 1;
    bad.particles[last]
        .positions
        .iter_mut()
        .step_by(2)
        .for_each(|x| *x = -*x);
    let err = refused.restore(&bad).unwrap_err().to_string();
    assert!(
        err.contains("particle 2") && err.contains("inverted"),
        "{err}"
    );
    assert_eq!(refused.state(), reference.state());
    reference.advance(60).unwrap();
    refused.advance(60).unwrap();
    assert!(
        !reference.contacts().is_empty(),
        "the test must exercise contacts"
    );
    assert_eq!(refused.state(), reference.state());
}

/// A disk (R = 5 mm, 24 boundary nodes) flying at 30 m/s into the right wall of a fixed box:
/// an impact the first steps cannot resolve at dt = 5e-4.
fn impact(params: SolverParams) -> ContactSystem {
    let r = 0.005;
    let mut body = disk_body(r, 24, [0.02, 0.02], 0.34);
    let v: Vec<f64> = (0..body.n_dofs())
        .map(|i| if i % 2 == 0 { 30.0 } else { 0.0 })
        .collect();
    body.set_velocities(&v).unwrap();
    let walls = box_walls(0.0251 + r, 0.04, [0.0, 0.0]).unwrap();
    ContactSystem::new(vec![body], walls, 0.0, params).unwrap()
}

/// An impact the step cannot resolve is rejected and the step halved; after `dt_regrow_after`
/// good steps it grows back by `dt_regrow_factor`, up to `dt`.
#[test]
fn step_is_cut_at_an_impact_and_grows_back() {
    let r = 0.005;
    let params = SolverParams {
        dt: 5e-4,
        theta: 1.0,
        dt_regrow_after: 5,
        dt_regrow_factor: 2.0,
        ..Default::default()
    };
    let dt = params.dt;
    let mut sim = impact(params);
    let mut min_dt = dt;
    let mut rejections = 0;
    for _ in 0..200 {
        sim.step_once(None).unwrap();
        rejections += sim.last_report().rejections;
        min_dt = min_dt.min(sim.last_report().dt);
    }
    assert!(rejections >= 1, "the impact must be cut");
    assert!(min_dt < dt);
    assert_eq!(sim.current_dt(), dt, "the step grows back to dt");
    assert!(sim.totals().max_penetration < 0.01 * 2.0 * std::f64::consts::PI * r / 24.0);
}

/// With `dt_regrow_after = 0` a rejected step is completed in sub-steps within its own
/// interval: `advance(n)` ends exactly on the dt grid, the step after a cut is dt again, and no
/// more steps are taken than intervals plus rejections.
#[test]
fn cut_step_is_completed_within_its_interval() {
    let params = SolverParams {
        dt: 5e-4,
        theta: 1.0,
        dt_regrow_after: 0,
        ..Default::default()
    };
    let dt = params.dt;
    let mut sim = impact(params);
    let n = 200u64;
    let mut min_dt = dt;
    for k in 1..=n {
        sim.advance(1).unwrap();
        min_dt = min_dt.min(sim.last_report().dt);
        let grid = k as f64 * dt;
        assert!(
            (sim.time() - grid).abs() <= 1e-12 * grid,
            "interval {k} ends at {} instead of {grid}",
            sim.time()
        );
        assert_eq!(sim.current_dt(), dt);
    }
    let rejections = sim.totals().rejections;
    assert!(rejections >= 1, "the impact must be cut");
    assert!(min_dt < dt);
    assert!(
        sim.step_count() <= n + rejections,
        "{} steps for {n} intervals and {rejections} rejections",
        sim.step_count()
    );
    assert!(sim.step_count() > n, "the cut interval took sub-steps");
    // every rejection is counted under the failure that caused it
    let by_cause = sim.totals().rejections_by_cause;
    assert_eq!(by_cause.iter().sum::<u64>(), rejections, "{by_cause:?}");
    let reason = sim.last_report().last_rejection.clone();
    println!("rejections by cause {by_cause:?}; a reason: {reason:?}");
}

/// The backoff policy covers whole intervals like `dt_regrow_after = 0`, starts the interval
/// after a cut one at the size it needed while the full step keeps failing, and a run restored
/// from a checkpoint taken in between goes on exactly as the uninterrupted one (the learnt wait
/// is part of the state).
#[test]
fn backoff_covers_whole_intervals_and_resumes_exactly() {
    let params = SolverParams {
        dt: 5e-4,
        theta: 1.0,
        dt_regrow: RegrowPolicy::Backoff,
        ..Default::default()
    };
    let dt = params.dt;
    let mut sim = impact(params.clone());
    let (n, half) = (200u64, 20u64);
    let mut started_below_dt = 0;
    let mut saved = None;
    for k in 1..=n {
        started_below_dt += (sim.current_dt() < dt) as u32;
        sim.advance(1).unwrap();
        let grid = k as f64 * dt;
        assert!(
            (sim.time() - grid).abs() <= 1e-12 * grid,
            "interval {k} ends at {} instead of {grid}",
            sim.time()
        );
        assert!(sim.current_dt() <= dt && sim.current_dt() >= dt / 16.0);
        if k == half {
            saved = Some(sim.state());
        }
    }
    let rejections = sim.totals().rejections;
    assert!(rejections >= 1, "the impact must be cut");
    assert!(sim.step_count() > n, "the cut intervals took sub-steps");
    assert!(
        started_below_dt >= 1,
        "a cut that followed a regrowth must keep the next interval's start cut"
    );
    println!(
        "backoff: {} steps for {n} intervals, {rejections} rejections, \
         {started_below_dt} intervals started below dt",
        sim.step_count()
    );
    let mut resumed = impact(params);
    resumed.restore(&saved.expect("saved")).unwrap();
    resumed.advance(n - half).unwrap();
    assert_eq!(resumed.state(), sim.state());
}

/// A node resting on a disk that spins fast slides over segments that turn by ω h per step: the
/// step's frozen frames miss the end geometry (the node ends inside the antagonist although the
/// linearised law holds it on the surface). The guard finds it, the step is re-solved at the same
/// h on a contact set re-detected on its end geometry, and no step is cut.
#[test]
fn a_step_whose_frames_miss_its_end_geometry_is_resolved_on_it() {
    let r = 0.005;
    let n_b = 24;
    let params = SolverParams {
        dt: 5e-4,
        theta: 0.5,
        gravity: [0.0, -2000.0],
        ..Default::default()
    };
    let centre = [0.02, r];
    let mut spinning = disk_body(r, n_b, centre, 0.34);
    let omega = 300.0;
    let q = spinning.q().to_vec();
    let v: Vec<f64> = (0..q.len() / 2)
        .flat_map(|i| {
            let (dx, dy) = (q[2 * i] - centre[0], q[2 * i + 1] - centre[1]);
            [-omega * dy, omega * dx]
        })
        .collect();
    spinning.set_velocities(&v).unwrap();
    // a node of the resting disk on the spinning one's top, mid-segment
    let resting = disk_body(r, n_b, [centre[0], centre[1] + 2.0 * r], 0.34);
    let walls = box_walls(0.04, 0.04, [0.0, 0.0]).unwrap();
    let guard = params.penetration_guard;
    let mut sim = ContactSystem::new(vec![spinning, resting], walls, 0.0, params).unwrap();
    let limit = guard * 2.0 * r * (std::f64::consts::PI / n_b as f64).sin();
    let mut resolved = 0;
    for _ in 0..20 {
        sim.step_once(None).unwrap();
        let rep = sim.last_report();
        if rep.relinearisations > 0 {
            resolved += 1;
            assert_eq!(rep.rejections, 0, "step {} was cut", rep.step);
            assert!(
                rep.new_penetration <= limit,
                "step {}: {:e} m created, limit {limit:e}",
                rep.step,
                rep.new_penetration
            );
            // the budget of the re-solved step closes on its final contact set
            let e = &rep.energy;
            let scale = e.kinetic_change.abs() + e.external_work.abs() + e.elastic_change.abs();
            println!(
                "step {}: residual {:e} of {scale:e}",
                rep.step,
                e.residual()
            );
            assert!(e.residual().abs() <= 1e-6 * scale, "{e:?}");
        }
    }
    assert!(resolved >= 1, "{:?}", sim.totals());
    assert_eq!(sim.totals().relinearisations, resolved);
}
