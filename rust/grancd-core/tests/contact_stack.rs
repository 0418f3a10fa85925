//! Two identical disks stacked between two plates (docs/verification.md#hertz), and a disk dropped
//! on a floor under gravity.
//!
//! Stack set-up and why it deviates from "frictionless plates":
//! - R = 0.00625 m, `Mesh::polar_disk(R, 64)`, E = 0.45 MPa, ν = 0.34, ρ = 1180; θ = 1,
//!   h = 2e-3 s; the plates approach at 0.004 m/s in total until the mean diametral strain
//!   (4R − plate gap)/(4R) is 1.5 % (48 steps of h; with the default Newton tolerances each run
//!   also has 2–3 rejected steps, after which h is halved for 20 steps: 74–96 steps in all).
//! - Both disks are rotated by π/64 (half a boundary segment) so that a boundary *segment*, not a
//!   node, faces each plate and the other disk: every contact zone starts with two nodes, and the
//!   contact nodes of the two disks face each other (node on node), which keeps the candidate /
//!   antagonist swap a genuine symmetry of the discrete problem.
//! - Friction μ = 0.5 on the plates and between the disks. A frictionless stack of faceted disks
//!   is a mechanism: measured with the same meshes, without side walls the upper disk slides off
//!   sideways at a mean strain of ≈ 0.6–0.8 % (a node pressed on a facet, or a facet pressed on a
//!   plate, does not push through the disk's centre, so the column and the disks' rotations are
//!   unstable from the first contact on), and with frictionless side walls the disks spin
//!   (0.4 rad by 1.75 %) and the plate forces chatter by ±10 % from step to step. Friction removes
//!   the mechanism and changes none of the identities checked here (plate friction is
//!   horizontal, the middle contact's normal stays vertical).
//! - Frictionless lateral stops 20 µm beyond the disks' equators. They are touched only in the
//!   mirror run, where the friction forces of the two plates add up instead of cancelling and
//!   drive the one mode friction leaves free, both disks rolling sideways together (8 µm by 0.5 %
//!   strain, 0.43 mm by 1.5 % without the stops); their force stays < 1.1 % of the plate force.
//! - `polar_disk` is *not* mirror symmetric: its node set is symmetric about both axes, but 116
//!   of its 404 triangles have no mirror image (checked below). The mirror-symmetry test therefore
//!   builds the upper disk as the explicit mirror image of the lower one (nodes mirrored, triangles
//!   and boundary reversed) and moves both plates, at ±0.002 m/s, so that the whole problem is
//!   symmetric about the fixed mid-plane.

use grancd_core::contact::{Antagonist, Wall};
use grancd_core::fem::{Body, BodyOptions, Mesh};
use grancd_core::integrator::{ContactSystem, SolverParams};
use grancd_core::material::NeoHookean;
use std::sync::OnceLock;

const R: f64 = 0.00625;
const N_B: usize = 64;
const E: f64 = 0.45e6;
const NU: f64 = 0.34;
const RHO: f64 = 1180.0;
/// Initial clearance between the disks and the plates and between the two disks.
const GAP: f64 = 1e-6;
const SPEED: f64 = 0.004;
const DT: f64 = 2e-3;
const MU: f64 = 0.5;
/// Clearance of the frictionless lateral stops beyond the disks' equators.
const STOP: f64 = 2e-5;
/// Mean diametral strains at which the runs are compared.
const CHECKPOINTS: [f64; 3] = [0.005, 0.01, 0.015];

fn body(mesh: Mesh) -> Body {
    Body::new(
        mesh,
        NeoHookean::new(E, NU).unwrap(),
        RHO,
        BodyOptions::default(),
    )
    .unwrap()
}

/// The polar disk rotated by half a boundary segment (a segment faces up and down), centred at `c`.
fn disk_mesh(c: [f64; 2]) -> Mesh {
    Mesh::polar_disk(R, N_B)
        .unwrap()
        .transformed(1.0, std::f64::consts::PI / N_B as f64, c)
        .unwrap()
}

/// Mirror image of `m` about the line y = `y_m`: node `a` of the result is the image of node `a`.
fn mirrored(m: &Mesh, y_m: f64) -> Mesh {
    let nodes = m.nodes().iter().map(|p| [p[0], 2.0 * y_m - p[1]]).collect();
    let triangles = m.triangles().iter().map(|t| [t[0], t[2], t[1]]).collect();
    let b = m.boundary();
    let boundary = (0..b.len()).map(|k| b[(b.len() - k) % b.len()]).collect();
    Mesh::new(nodes, triangles, boundary).unwrap()
}

fn segment_length() -> f64 {
    2.0 * R * (std::f64::consts::PI / N_B as f64).sin()
}

fn com(b: &Body) -> [f64; 2] {
    let (m, q) = (b.lumped_mass(), b.q());
    let mut s = [0.0; 2];
    for i in 0..q.len() {
        s[i % 2] += m[i] * q[i];
    }
    [s[0] / b.total_mass(), s[1] / b.total_mass()]
}

#[derive(Clone, Copy, Debug, Default)]
struct Config {
    /// Upper disk first: the lower disk's nodes become the candidates.
    swapped: bool,
    symmetric_detection: bool,
    /// Upper disk = mirror image of the lower one, plates moving symmetrically.
    mirror: bool,
    /// Only the lower disk, between the bottom plate and a plate at the stack's mid-height.
    single: bool,
}

/// State at one checkpoint.
#[derive(Clone)]
struct Sample {
    strain: f64,
    bottom: f64,
    top: f64,
    /// Normal force on the two lateral stops.
    side: f64,
    /// Σ P_n / h and Σ |vertical component| / h over the disk–disk contacts.
    middle: f64,
    middle_vertical: f64,
    /// Positions of the lower and the upper disk (upper empty for `single`).
    q_lower: Vec<f64>,
    q_upper: Vec<f64>,
    mid_plane: f64,
    kinetic: f64,
    elastic: f64,
    momentum: [f64; 2],
    /// Horizontal centre-of-mass position of each disk, relative to the start.
    lateral: Vec<f64>,
}

impl Sample {
    fn brief(&self) -> String {
        format!(
            "strain {:.4} %: bottom {:.6} top {:.6} middle {:.6} (vertical {:.6}) N/m, \
             E_kin {:.3e} E_el {:.3e} J/m",
            100.0 * self.strain,
            self.bottom,
            self.top,
            self.middle,
            self.middle_vertical,
            self.kinetic,
            self.elastic
        )
    }
}

struct StackRun {
    samples: Vec<Sample>,
    max_penetration: f64,
    steps: u64,
    rejections: u64,
    /// ∫ (F_top v_top + F_bottom v_bottom) dt: work of the plates on the disks.
    plate_work: f64,
}

fn run_stack(cfg: Config) -> StackRun {
    let c1 = [R, R + GAP];
    let c2 = [R, 3.0 * R + 2.0 * GAP];
    let (height, n_disks) = if cfg.single {
        (2.0 * R + 2.0 * GAP, 1)
    } else {
        (4.0 * R + 3.0 * GAP, 2)
    };
    let lower = disk_mesh(c1);
    let upper = if cfg.mirror {
        mirrored(&lower, 0.5 * height)
    } else {
        disk_mesh(c2)
    };
    let mut bodies = vec![body(lower)];
    if !cfg.single {
        bodies.push(body(upper));
    }
    if cfg.swapped {
        bodies.reverse();
    }
    let (lower_index, upper_index) = if cfg.swapped { (1, 0) } else { (0, 1) };
    // (the single-disk reference is loaded at the same plate speed: twice the strain rate, which
    // does not matter quasi-statically)
    let (v_bottom, v_top) = if cfg.mirror {
        ([0.0, 0.5 * SPEED], [0.0, -0.5 * SPEED])
    } else {
        ([0.0, 0.0], [0.0, -SPEED])
    };
    let walls = vec![
        Wall::new([0.0, 0.0], [0.0, 1.0], v_bottom)
            .unwrap()
            .with_friction(MU)
            .unwrap(),
        Wall::new([0.0, height], [0.0, -1.0], v_top)
            .unwrap()
            .with_friction(MU)
            .unwrap(),
        Wall::new([-STOP, 0.0], [1.0, 0.0], [0.0; 2]).unwrap(),
        Wall::new([2.0 * R + STOP, 0.0], [-1.0, 0.0], [0.0; 2]).unwrap(),
    ];
    let mut params = SolverParams {
        dt: DT,
        theta: 1.0,
        symmetric_detection: cfg.symmetric_detection,
        ..Default::default()
    };
    if cfg.mirror {
        // Mirror symmetry to 1e-6 R needs a contact solution tighter than the default
        // tolerance (the Newton velocity test is never tighter than the NLGS tolerance).
        params.nlgs.tol = 1e-7;
    }
    let mut sim = ContactSystem::new(bodies, walls, MU, params).unwrap();
    let diameters = 2.0 * n_disks as f64 * R;
    // time at which the mean strain reaches s (the plates close the gaps first)
    let time_at = |s: f64| (s * diameters + (n_disks as f64 + 1.0) * GAP) / SPEED;
    let mut samples = Vec::new();
    let mut plate_work = 0.0;
    let mut max_penetration: f64 = 0.0;
    for &s in &CHECKPOINTS {
        let t = time_at(s);
        while sim.time() < t * (1.0 - 1e-12) {
            sim.step_once(Some(t)).unwrap();
            let rep = sim.last_report();
            max_penetration = max_penetration.max(rep.max_penetration);
            // force of the disks on the wall · wall velocity = − power of the wall on the disks
            for (w, f) in sim.walls().iter().zip(&rep.wall_forces) {
                plate_work -= rep.dt * (f.force[0] * w.velocity[0] + f.force[1] * w.velocity[1]);
            }
        }
        let rep = sim.last_report();
        let h = rep.dt;
        let (mut middle, mut middle_vertical) = (0.0, 0.0);
        for (c, p) in sim.contacts().iter().zip(sim.impulses()) {
            if let Antagonist::Particle { .. } = c.antagonist {
                middle += p[1] / h;
                middle_vertical += c.global_impulse(*p)[1].abs() / h;
            }
        }
        let w = sim.walls();
        let (kinetic, elastic) = sim.energies().unwrap();
        let mut momentum = [0.0; 2];
        for b in sim.bodies() {
            let p = b.linear_momentum(b.v());
            momentum[0] += p[0];
            momentum[1] += p[1];
        }
        samples.push(Sample {
            strain: (diameters - (w[1].point[1] - w[0].point[1])) / diameters,
            bottom: rep.wall_forces[0].normal_force,
            top: rep.wall_forces[1].normal_force,
            side: rep.wall_forces[2].normal_force + rep.wall_forces[3].normal_force,
            middle,
            middle_vertical,
            q_lower: sim.body(lower_index).unwrap().q().to_vec(),
            q_upper: if cfg.single {
                Vec::new()
            } else {
                sim.body(upper_index).unwrap().q().to_vec()
            },
            mid_plane: 0.5 * (w[0].point[1] + w[1].point[1]),
            kinetic,
            elastic,
            momentum,
            lateral: sim.bodies().map(|b| com(b)[0] - R).collect(),
        });
    }
    StackRun {
        samples,
        max_penetration,
        steps: sim.step_count(),
        rejections: sim.totals().rejections,
        plate_work,
    }
}

/// The default stack run, shared by the tests that need it.
fn base_run() -> &'static StackRun {
    static BASE: OnceLock<StackRun> = OnceLock::new();
    BASE.get_or_init(|| run_stack(Config::default()))
}

fn print_run(name: &str, r: &StackRun) {
    for s in &r.samples {
        eprintln!(
            "{name}: strain {:.4} % bottom {:.5} top {:.5} middle ΣP_n/h {:.5} (vertical {:.5}) N/m, \
             lateral stops {:.3e} N/m, E_kin/E_el {:.2e}, momentum ({:.2e}, {:.2e}), lateral drift {:.2e} m",
            100.0 * s.strain,
            s.bottom,
            s.top,
            s.middle,
            s.middle_vertical,
            s.side,
            s.kinetic / s.elastic,
            s.momentum[0],
            s.momentum[1],
            s.lateral.iter().fold(0.0f64, |m, x| m.max(x.abs()))
        );
    }
    eprintln!(
        "{name}: {} steps, {} rejections, max penetration {:.2e} m ({:.2e} segment), plate work \
         {:.4e} J/m vs elastic energy {:.4e} J/m",
        r.steps,
        r.rejections,
        r.max_penetration,
        r.max_penetration / segment_length(),
        r.plate_work,
        r.samples.last().unwrap().elastic
    );
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

#[test]
fn polar_disk_mesh_is_not_mirror_symmetric_but_its_node_set_is() {
    let m = Mesh::polar_disk(1.0, N_B).unwrap();
    let image = |a: usize, axis: usize| {
        let p = m.nodes()[a];
        let q = if axis == 0 {
            [p[0], -p[1]]
        } else {
            [-p[0], p[1]]
        };
        m.nodes()
            .iter()
            .position(|x| (x[0] - q[0]).abs() < 1e-12 && (x[1] - q[1]).abs() < 1e-12)
            .expect("node set is mirror symmetric")
    };
    let mut sorted: Vec<[usize; 3]> = m
        .triangles()
        .iter()
        .map(|t| {
            let mut s = *t;
            s.sort();
            s
        })
        .collect();
    sorted.sort();
    for axis in 0..2 {
        let missing = m
            .triangles()
            .iter()
            .filter(|t| {
                let mut s = [image(t[0], axis), image(t[1], axis), image(t[2], axis)];
                s.sort();
                sorted.binary_search(&s).is_err()
            })
            .count();
        assert_eq!(missing, 116, "axis {axis}");
    }
    // the explicit mirror image used by the stack test is a valid (ccw) mesh with the same area
    let lower = disk_mesh([R, R]);
    let upper = mirrored(&lower, 2.0 * R);
    assert!(rel(upper.area(), lower.area()) < 1e-12);
}

/// Middle contact force = plate forces, and the stack behaves like two single disks in series.
#[test]
fn stacked_disks_force_balance() {
    let base = base_run();
    print_run("stack", base);
    let single = run_stack(Config {
        single: true,
        ..Default::default()
    });
    print_run("single", &single);
    for (s, s1) in base.samples.iter().zip(&single.samples) {
        assert!(rel(s.middle, s.bottom) < 5e-3, "{}", s.brief());
        assert!(rel(s.middle, s.top) < 5e-3, "{}", s.brief());
        assert!(rel(s.top, s.bottom) < 5e-3, "{}", s.brief());
        assert!(rel(s.middle_vertical, s.bottom) < 5e-3, "{}", s.brief());
        assert!(s.side == 0.0 && s1.side == 0.0, "lateral stops touched");
        // quasi-static (the kinetic energy is mostly the upper disk's translation at ≈ SPEED)
        assert!(s.kinetic < 1e-2 * s.elastic, "{}", s.brief());
        // by symmetry the mid-plane acts on each disk like a plate: the stack's force at a mean
        // strain equals the single disk's at the same strain
        let ratio = s.bottom / s1.bottom;
        eprintln!(
            "strain {:.3} %: stack / single disk force {ratio:.5}",
            100.0 * s.strain
        );
        assert!((ratio - 1.0).abs() < 0.02, "{ratio}");
    }
    let last = base.samples.last().unwrap();
    assert!(last.strain > 0.0149 && last.bottom > 10.0);
    assert!(base.max_penetration < 1e-3 * segment_length());
    // the plates' work is stored elastically, up to the (small) dissipation of θ = 1 and impacts
    assert!(base.plate_work >= last.elastic && last.elastic > 0.95 * base.plate_work);
}

/// Swapping candidate and antagonist roles (the order of the bodies) changes the forces by < 1 %.
#[test]
fn stacked_disks_swapped_roles() {
    let base = base_run();
    let swapped = run_stack(Config {
        swapped: true,
        ..Default::default()
    });
    print_run("swapped", &swapped);
    for (b, s) in base.samples.iter().zip(&swapped.samples) {
        assert!(rel(b.strain, s.strain) < 1e-9);
        eprintln!(
            "strain {:.3} %: swapped / base plate force {:.7}, middle force {:.7}",
            100.0 * b.strain,
            s.bottom / b.bottom,
            s.middle / b.middle
        );
        assert!(rel(s.bottom, b.bottom) < 1e-2);
        assert!(rel(s.middle, b.middle) < 1e-2);
        assert!(rel(s.middle, s.bottom) < 5e-3);
    }
    assert!(swapped.max_penetration < 1e-3 * segment_length());
}

/// Symmetric detection (both directions of the pair) changes the forces by < 2 %.
#[test]
fn stacked_disks_symmetric_detection() {
    let base = base_run();
    let symmetric = run_stack(Config {
        symmetric_detection: true,
        ..Default::default()
    });
    print_run("symmetric", &symmetric);
    for (b, y) in base.samples.iter().zip(&symmetric.samples) {
        assert!(rel(b.strain, y.strain) < 1e-9);
        eprintln!(
            "strain {:.3} %: symmetric / non-symmetric detection plate force {:.7}",
            100.0 * b.strain,
            y.bottom / b.bottom
        );
        assert!(rel(y.bottom, b.bottom) < 2e-2);
        assert!(rel(y.top, y.bottom) < 5e-3);
        assert!(rel(y.middle_vertical, y.bottom) < 5e-3);
    }
    assert!(symmetric.max_penetration < 1e-3 * segment_length());
}

/// The nodes of the upper disk mirror those of the lower disk about the mid-plane.
#[test]
fn stacked_disks_mirror_symmetry() {
    let r = run_stack(Config {
        mirror: true,
        ..Default::default()
    });
    print_run("mirror", &r);
    for s in &r.samples {
        let err = (0..s.q_lower.len() / 2)
            .map(|a| {
                let dx = s.q_lower[2 * a] - s.q_upper[2 * a];
                let dy = s.q_lower[2 * a + 1] + s.q_upper[2 * a + 1] - 2.0 * s.mid_plane;
                dx.abs().max(dy.abs())
            })
            .fold(0.0, f64::max);
        eprintln!(
            "mirror: strain {:.3} %: max mirror error {:.3e} R",
            100.0 * s.strain,
            err / R
        );
        assert!(err < 1e-6 * R, "{err:e}");
        assert!(rel(s.top, s.bottom) < 1e-6);
        assert!(s.side < 0.02 * s.bottom, "lateral stops {}", s.side);
        assert!(rel(s.middle_vertical, s.bottom) < 5e-3);
        // symmetric loading: no net vertical momentum
        let m_v = 2.0 * RHO * std::f64::consts::PI * R * R * SPEED;
        assert!(s.momentum[1].abs() < 1e-4 * m_v, "{:?}", s.momentum);
    }
    assert!(r.max_penetration < 1e-3 * segment_length());
}

/// A disk dropped from 0.2 mm onto a frictionless floor under gravity, θ = 1, h = 1e-3 s, 0.2 s.
#[test]
fn disk_dropped_on_floor() {
    let g = 9.81;
    let drop = 2e-4;
    let h = 1e-3;
    let disk = body(disk_mesh([0.0, R + drop]));
    let mass = disk.total_mass();
    let floor = vec![Wall::new([0.0, 0.0], [0.0, 1.0], [0.0, 0.0]).unwrap()];
    let params = SolverParams {
        dt: h,
        theta: 1.0,
        gravity: [0.0, -g],
        ..Default::default()
    };
    let mut sim = ContactSystem::new(vec![disk], floor, 0.0, params).unwrap();
    let y0 = com(sim.body(0).unwrap())[1];
    let mut v_prev = 0.0;
    let mut free_steps = 0u64;
    let mut max_acc_error: f64 = 0.0;
    let mut max_pos_error: f64 = 0.0;
    let mut in_flight = true;
    let (mut rest_speed, mut rest_com_speed) = (0.0f64, 0.0f64);
    for n in 1..=200u64 {
        sim.advance(1).unwrap();
        let b = sim.body(0).unwrap();
        let v = b.linear_momentum(b.v())[1] / mass;
        if in_flight && sim.last_report().active_contacts == 0 {
            free_steps += 1;
            max_acc_error = max_acc_error.max(((v - v_prev) / h / -g - 1.0).abs());
            // backward Euler under a constant force: y_n = y_0 − g h² n(n+1)/2
            let y_exact = y0 - g * h * h * (n * (n + 1)) as f64 / 2.0;
            max_pos_error = max_pos_error.max((com(b)[1] - y_exact).abs());
        } else {
            in_flight = false;
        }
        v_prev = v;
        if n > 180 {
            // at rest: max nodal speed and centre-of-mass speed over the last 20 steps
            let p = b.linear_momentum(b.v());
            rest_speed = b.v().iter().fold(rest_speed, |m, x| m.max(x.abs()));
            rest_com_speed = rest_com_speed.max(p[0].hypot(p[1]) / mass);
        }
    }
    let rep = sim.last_report();
    let b = sim.body(0).unwrap();
    let weight = mass * g;
    let impact_speed = (2.0 * g * drop).sqrt();
    let (kinetic, elastic) = sim.energies().unwrap();
    eprintln!(
        "drop: {free_steps} free steps, max |a/g − 1| {max_acc_error:.2e}, max position error \
         {max_pos_error:.2e} m; at t = {:.3} s floor force {:.6} N/m vs weight {weight:.6} \
         (ratio {:.6}); over the last 20 steps max nodal speed {rest_speed:.2e} m/s, centre-of-mass \
         speed {rest_com_speed:.2e} m/s (impact speed {impact_speed:.3e}); E_kin {kinetic:.2e} \
         E_el {elastic:.3e} J/m, max penetration over the run {:.2e} m ({:.2e} segment)",
        sim.time(),
        rep.wall_forces[0].normal_force,
        rep.wall_forces[0].normal_force / weight,
        sim.totals().max_penetration,
        sim.totals().max_penetration / segment_length()
    );
    // 6.4 ms of free fall: 6 steps without contact force
    assert!(free_steps >= 5, "{free_steps}");
    assert!(max_acc_error < 1e-10);
    assert!(max_pos_error < 1e-12);
    assert!(sim.totals().max_penetration < 1e-3 * segment_length());
    assert!(rel(rep.wall_forces[0].normal_force, weight) < 5e-3);
    // at rest: what remains is a slowly decaying rocking of the disk on its bottom segment (a
    // low mode, ωh ≪ 1, which backward Euler damps only weakly)
    assert!(rest_speed < 1e-3 * impact_speed, "{rest_speed}");
    assert!(rest_com_speed < 1e-5 * impact_speed, "{rest_com_speed}");
    // at rest on the floor: the centre of mass sits below R by the elastic sag
    let y = com(b)[1];
    assert!(y < R && y > R * (1.0 - 1e-2), "{y}");
}
