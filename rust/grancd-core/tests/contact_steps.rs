//! What every contact dynamics step measures about itself: its energy budget (the work of the
//! walls equals the change of the kinetic and elastic energies plus what friction, the gap law,
//! velocity jumps and the θ-scheme dissipate, each computed from its own definition), and the
//! penetration it creates, which the penetration guard bounds.

use grancd_core::contact::box_walls;
use grancd_core::integrator::{ContactSystem, EnergyBalance, RejectionCause, SolverParams};
use grancd_core::GrancdError;

mod common;
use common::disk_body;

/// Two disks side by side between the side walls of the box, and a smaller one in the groove
/// between them, 0.1 mm clear of its neighbours and 0.5 mm below the top wall, which comes down
/// at 2 cm/s; Coulomb coefficient `mu` between the disks.
fn squeezed_disks(mu: f64, theta: f64) -> ContactSystem {
    squeezed_disks_with(
        mu,
        SolverParams {
            dt: 2e-4,
            theta,
            ..Default::default()
        },
    )
}

fn squeezed_disks_with(mu: f64, params: SolverParams) -> ContactSystem {
    let r: f64 = 0.005;
    let c = 1e-6;
    let top_y = r + c + ((1.8 * r + 1e-4).powi(2) - (r + c).powi(2)).sqrt();
    let bodies = vec![
        disk_body(r, 24, [r + c, r + c], 0.34),
        disk_body(r, 24, [3.0 * r + 3.0 * c, r + c], 0.34),
        disk_body(0.8 * r, 24, [2.0 * r + 2.0 * c, top_y], 0.34),
    ];
    let walls = box_walls(4.0 * r + 4.0 * c, top_y + 0.8 * r + 5e-4, [0.0, -0.02]).unwrap();
    ContactSystem::new(bodies, walls, mu, params).unwrap()
}

fn budget(sim: &mut ContactSystem, steps: u64) -> EnergyBalance {
    sim.take_interval();
    sim.advance(steps).unwrap();
    sim.take_interval().energy
}

#[test]
fn wall_work_is_stored_or_dissipated() {
    let mut sim = squeezed_disks(0.3, 0.5);
    // the top wall meets the small disk after 125 steps and presses it in for 175 more
    let e = budget(&mut sim, 300);
    eprintln!("{e:?}");
    assert!(e.wall_work > 1e-4, "the walls must do work: {e:?}");
    // the balance holds up to the Newton residual (measured ~1e-9 of the wall work)
    assert!(
        e.residual().abs() <= 1e-6 * e.wall_work,
        "residual {:.3e} of wall work {:.3e}: {e:?}",
        e.residual(),
        e.wall_work
    );
    // Coulomb friction only takes energy
    assert!(e.friction_dissipation > 0.0, "{e:?}");
    // θ = ½ conserves energy to third order in the step: far below the physical terms
    assert!(
        e.numerical_dissipation.abs() <= 1e-3 * e.wall_work,
        "numerical dissipation {:.3e}: {e:?}",
        e.numerical_dissipation
    );
    let (kinetic, elastic) = sim.energies().unwrap();
    assert!(elastic > 0.0 && kinetic >= 0.0);
}

#[test]
fn frictionless_contacts_dissipate_nothing_by_friction() {
    let mut sim = squeezed_disks(0.0, 0.5);
    let e = budget(&mut sim, 300);
    assert_eq!(e.friction_dissipation, 0.0);
    assert!(e.residual().abs() <= 1e-6 * e.wall_work, "{e:?}");
}

#[test]
fn backward_euler_dissipates_numerically() {
    // θ = 1 damps the disks' vibrations: its own dissipation is positive and no longer small
    let mut sim = squeezed_disks(0.3, 1.0);
    let e = budget(&mut sim, 300);
    assert!(e.residual().abs() <= 1e-6 * e.wall_work, "{e:?}");
    assert!(
        e.numerical_dissipation > 1e-3 * e.wall_work,
        "numerical dissipation {:.3e} of wall work {:.3e}",
        e.numerical_dissipation,
        e.wall_work
    );
}

/// A disk flying at 1 m/s into a fixed wall: no wall work, so the kinetic energy lost goes into
/// elastic energy, the inelastic impact and the gap law.
#[test]
fn an_inelastic_impact_takes_kinetic_energy() {
    let r = 0.005;
    let mut body = disk_body(r, 24, [0.02, 0.02], 0.34);
    let v: Vec<f64> = (0..body.n_dofs())
        .map(|i| if i % 2 == 0 { 1.0 } else { 0.0 })
        .collect();
    body.set_velocities(&v).unwrap();
    let kinetic0 = body.kinetic_energy(body.v());
    let walls = box_walls(0.0251 + r, 0.04, [0.0, 0.0]).unwrap();
    let params = SolverParams {
        dt: 1e-4,
        ..Default::default()
    };
    let mut sim = ContactSystem::new(vec![body], walls, 0.0, params).unwrap();
    let e = budget(&mut sim, 60);
    assert_eq!(e.wall_work, 0.0);
    assert!(e.kinetic_change < -0.1 * kinetic0, "{e:?}");
    assert!(e.impact_dissipation > 0.01 * kinetic0, "{e:?}");
    assert!(e.residual().abs() <= 1e-6 * kinetic0, "{e:?}");
}

/// Shortest boundary segment of the squeezed disks (the small disk's, 24 nodes on r = 4 mm).
fn shortest_segment() -> f64 {
    2.0 * 0.004 * (std::f64::consts::PI / 24.0).sin()
}

#[test]
fn the_penetration_guard_cuts_the_steps_that_sink_contacts() {
    let run = |guard: f64| {
        let mut sim = squeezed_disks_with(
            0.3,
            SolverParams {
                dt: 2e-4,
                penetration_guard: guard,
                ..Default::default()
            },
        );
        let mut worst_guarded: f64 = 0.0;
        let mut worst: f64 = 0.0;
        for _ in 0..300 {
            sim.advance(1).unwrap();
            let r = sim.last_report();
            worst = worst.max(r.new_penetration);
            if r.unguarded == 0 {
                worst_guarded = worst_guarded.max(r.new_penetration);
            }
        }
        (worst, worst_guarded, sim.totals().clone(), sim.time())
    };
    // without the guard some steps deepen a contact by more than 5e-6 of a segment (measured
    // 2.8e-8 m, 1.3e-5 of a segment: a slow squeeze sinks contacts very little)
    let (worst_free, _, free, t_free) = run(0.0);
    let limit = 5e-6 * shortest_segment();
    assert!(worst_free > limit, "worst increase {worst_free:.3e}");
    assert_eq!((free.rejections, free.unguarded), (0, 0));
    // with a guard of 5e-6 of a segment such steps are cut; every step accepted as guarded
    // stays within it, and those still over it at the smallest step are counted
    let (_, worst_guarded, guarded, t_guarded) = run(5e-6);
    assert!(guarded.rejections > 0, "{guarded:?}");
    assert!(worst_guarded <= limit, "{worst_guarded:.3e} > {limit:.3e}");
    // the cut steps are shorter: the same number of accepted steps covers less time
    assert!(t_guarded < t_free, "{t_guarded} vs {t_free}");
}

/// The penetration created is measured the same after a restore as in the uninterrupted run.
#[test]
fn penetration_measures_survive_a_restore() {
    let mut reference = squeezed_disks(0.3, 0.5);
    reference.advance(200).unwrap();
    let checkpoint = reference.state();
    reference.advance(20).unwrap();
    let mut resumed = squeezed_disks(0.3, 0.5);
    resumed.restore(&checkpoint).unwrap();
    resumed.advance(20).unwrap();
    let (a, b) = (reference.last_report(), resumed.last_report());
    assert!(a.max_penetration > 0.0);
    assert_eq!(a.max_penetration, b.max_penetration);
    assert_eq!(a.new_penetration, b.new_penetration);
    assert_eq!(resumed.state(), reference.state());
}

/// Moving a wall checks its point and velocity before either changes: a refused move (not
/// finite, no such wall) leaves every wall as it was.
#[test]
fn a_refused_wall_move_changes_no_wall() {
    let mut sim = squeezed_disks(0.3, 0.5);
    let before: Vec<_> = sim.walls().iter().map(|w| (w.point, w.velocity)).collect();
    assert!(sim.set_wall(1, [0.0, f64::NAN], [0.0, -0.01]).is_err());
    assert!(sim.set_wall(1, [0.0, 0.02], [f64::INFINITY, 0.0]).is_err());
    assert!(sim.set_wall(9, [0.0, 0.02], [0.0, 0.0]).is_err());
    let after: Vec<_> = sim.walls().iter().map(|w| (w.point, w.velocity)).collect();
    assert_eq!(before, after);
    sim.set_wall(1, [0.0, 0.02], [0.0, -0.01]).unwrap();
    assert_eq!(
        (sim.walls()[1].point, sim.walls()[1].velocity),
        ([0.0, 0.02], [0.0, -0.01])
    );
}

/// One free disk (no contact) whose boundary node 0 moves inward at `speed` while the rest is at
/// rest: a mesh-scale motion that the step of 2·10⁻⁴ s does not resolve.
fn ringing_node(speed: f64, reversed_start: bool) -> ContactSystem {
    ringing_node_with(
        speed,
        SolverParams {
            dt: 2e-4,
            theta: 0.5,
            reversed_start,
            ..Default::default()
        },
    )
}

fn ringing_node_with(speed: f64, params: SolverParams) -> ContactSystem {
    let (r, centre) = (0.005, [0.02, 0.02]);
    let walls = box_walls(0.04, 0.04, [0.0, 0.0]).unwrap();
    let mut sim =
        ContactSystem::new(vec![disk_body(r, 24, centre, 0.34)], walls, 0.0, params).unwrap();
    let body = sim.body(0).unwrap();
    let q = body.q().to_vec();
    let node = body.boundary()[0];
    let mut v = vec![0.0; q.len()];
    v[2 * node] = -speed * (q[2 * node] - centre[0]) / r;
    v[2 * node + 1] = -speed * (q[2 * node + 1] - centre[1]) / r;
    sim.set_particle_state(0, &q, &v).unwrap();
    sim
}

#[test]
fn a_step_whose_start_inverts_an_element_is_solved_from_behind_v_n() {
    let speed = 6.0;
    // q_n + h v_n pushes the node 1.2 mm in, through its element: without the reversed start
    // the step is rejected and cut
    let mut cut = ringing_node(speed, false);
    cut.step_once(None).unwrap();
    let report = cut.last_report();
    eprintln!("cut: {report:?}");
    assert!(report.rejections >= 1, "{report:?}");
    assert!(cut.current_dt() < 2e-4);
    // from behind v_n the full step converges: no rejection, a closed energy budget, and
    // under θ = ½ without contact hardly any numerical dissipation (θ = ½ conserves energy up
    // to the nonlinearity of the forces within the step: measured 0.5 % here)
    let mut sim = ringing_node(speed, true);
    let (k0, e0) = sim.energies().unwrap();
    let report = sim.step_once(None).unwrap().clone();
    assert_eq!(report.rejections, 0, "{report:?}");
    assert_eq!(report.reversed_starts, 1);
    assert_eq!(report.dt, 2e-4);
    let (k1, e1) = sim.energies().unwrap();
    let total = k0 + e0;
    let e = report.energy;
    assert!(e.residual().abs() <= 1e-6 * total, "{e:?}");
    assert!(
        e.numerical_dissipation.abs() <= 0.01 * total,
        "energy {total:.6e} -> {:.6e}: {e:?}",
        k1 + e1
    );
    // the mode turned back within the step, as θ = ½ makes a mode with ω h ≫ 1 do
    assert!(k1 > 0.2 * k0, "kinetic {k0:.3e} -> {k1:.3e}");
    assert_eq!(sim.totals().reversed_starts, 1);
}

#[test]
fn the_smallest_step_whose_start_inverts_an_element_gets_a_last_try_from_behind_v_n() {
    // no cut allowed (the smallest step is dt): the inverted start used to end the run here
    let params = SolverParams {
        dt: 2e-4,
        theta: 0.5,
        dt_min_factor: 1.0,
        ..Default::default()
    };
    let mut sim = ringing_node_with(6.0, params.clone());
    let report = sim.step_once(None).unwrap().clone();
    assert_eq!(report.rejections, 1, "{report:?}");
    assert!(report.rescued);
    assert_eq!(report.reversed_starts, 1);
    assert!(report
        .last_rejection
        .as_deref()
        .is_some_and(|r| r.starts_with("element inverted")));
    assert_eq!(report.dt, 2e-4);
    let totals = sim.totals();
    assert_eq!((totals.rescued, totals.rejections), (1, 1));
    assert_eq!(
        totals.rejections_by_cause[RejectionCause::ElementInverted as usize],
        1
    );
    // the last try is the step that `reversed_start` solves directly, to the bit
    let mut direct = ringing_node_with(
        6.0,
        SolverParams {
            reversed_start: true,
            ..params.clone()
        },
    );
    let direct_report = direct.step_once(None).unwrap().clone();
    assert!(!direct_report.rescued && direct_report.rejections == 0);
    assert_eq!(sim.body(0).unwrap().q(), direct.body(0).unwrap().q());
    assert_eq!(sim.body(0).unwrap().v(), direct.body(0).unwrap().v());
    // a node so fast that even 1/32 of h v_n inverts its element: the run ends, naming it
    let mut hopeless = ringing_node_with(6.0 * 64.0, params);
    match hopeless.step_once(None) {
        Err(GrancdError::ElementInverted { particle, .. }) => assert_eq!(particle, Some(0)),
        other => panic!("expected an inverted element, got {other:?}"),
    }
    assert_eq!(hopeless.totals().rescued, 0);
}
