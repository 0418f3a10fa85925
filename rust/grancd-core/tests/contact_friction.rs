//! Coulomb friction in the contact integrator (docs/verification.md#hertz): a soft square block on
//! an inclined frictional support, μ = 0.4.
//!
//! The support stays horizontal and gravity is tilted instead: g = 9.81 (sin α, −cos α) in the
//! plane frame. Two supports:
//! - a rigid frictional wall (node-to-wall contacts, wall friction 0.4);
//! - a meshed slab (20 × E of the block) lying on a frictionless floor between frictionless side
//!   walls, with particle–particle friction 0.4 (node-to-segment contacts). Both body orders are
//!   run: block after slab (the block's nodes are the candidates, the slab's top polyline the
//!   antagonist) and block before slab (the slab's top nodes are the candidates against the
//!   block's bottom segments, which exercises the antagonist-side H).
//!
//! Protocol of every run. (1) Pre-settling: 40 steps of θ = 1, h = 1e-3 s, for the stick runs
//! under the normal component of gravity only, (0, −g cos α), so that the contact pressure is
//! established without the tangential load (for the slide runs see below). (2) At t = 0 gravity
//! is switched to the tilted one (a new `ContactSystem` from the settled bodies; a run's gravity is
//! fixed) and the run continues with θ = 0.6, h = 1e-3 s. θ = 0.6 rather than 0.5 because the
//! elastic vibrations excited by the sudden loading must decay: with θ = 0.5 (no numerical
//! damping) they never do, and the oscillating normal force lets the block creep down the slope
//! at α = 20° (measured on the rigid plane, block released unsettled: ≈ 1.3 mm in 0.2 s, with
//! most contacts sliding at every step), which is real vibration-induced creep of an undamped
//! block, not a solver error. With θ = 0.55 or 0.6 the same run sticks.
//!
//! For a rigid body sliding under a constant force the θ-scheme gives v_n = a t_n exactly and
//! x_n = ½ a t_n² + (θ − ½) a h t_n; the slide check compares with that (the θ term is 0.2 % of
//! x at t = 0.1 s). The slide runs are pre-settled at α = 20° (sticking, with the static shear
//! already in the block) and tilted to 30° at t = 0, the start of sliding. Tilting from a block
//! without shear instead lets its centre of mass run ahead by ≈ 0.18 mm (+2.4 % at 0.1 s):
//! the base traction needs a shear-wave transit time to build up, during which the block
//! accelerates at more than a. That is physics of the deformable block, not an error, but it
//! is not the "x(0.1 s) from the start of sliding" of §8.6.
//!
//! The slide with the slab's nodes as candidates (block as antagonist) found a detection defect:
//! see the comment on that test.

mod common;

use common::block_mesh;
use grancd_core::contact::Wall;
use grancd_core::fem::{Body, BodyOptions};
use grancd_core::integrator::{ContactSystem, SolverParams};
use grancd_core::material::NeoHookean;
use grancd_core::solver::LocalStatus;

const G: f64 = 9.81;
const MU: f64 = 0.4;
const E_BLOCK: f64 = 0.45e6;
const NU: f64 = 0.34;
const RHO: f64 = 1180.0;
const SIDE: f64 = 0.02;
const DT: f64 = 1e-3;
const THETA: f64 = 0.6;
const PRESETTLE_STEPS: u64 = 40;
/// Slab: 0.05 × 0.01 m, 20 × 4 quads (2.5 mm boundary segments, as the block's).
const SLAB_W: f64 = 0.05;
const SLAB_H: f64 = 0.01;
const SLAB_STIFFNESS: f64 = 20.0;
/// Block's left edge on the slab: half a slab segment off the slab's nodes, so that no node of
/// either body starts exactly on a vertex of the other.
const BLOCK_X0: f64 = 0.00875;

fn block(x0: f64, y0: f64) -> Body {
    let mesh = block_mesh(SIDE, SIDE, 8, 8, 0.0, 1)
        .transformed(1.0, 0.0, [x0, y0])
        .unwrap();
    Body::new(
        mesh,
        NeoHookean::new(E_BLOCK, NU).unwrap(),
        RHO,
        BodyOptions::default(),
    )
    .unwrap()
}

fn slab() -> Body {
    Body::new(
        block_mesh(SLAB_W, SLAB_H, 20, 4, 0.0, 2),
        NeoHookean::new(SLAB_STIFFNESS * E_BLOCK, NU).unwrap(),
        RHO,
        BodyOptions::default(),
    )
    .unwrap()
}

fn centre_of_mass(b: &Body) -> [f64; 2] {
    let (m, q) = (b.lumped_mass(), b.q());
    let mut s = [0.0; 2];
    for i in 0..q.len() {
        s[i % 2] += m[i] * q[i];
    }
    [s[0] / b.total_mass(), s[1] / b.total_mass()]
}

fn com_velocity(b: &Body) -> [f64; 2] {
    let p = b.linear_momentum(b.v());
    [p[0] / b.total_mass(), p[1] / b.total_mass()]
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Support {
    /// Rigid frictional wall y = 0.
    Plane,
    /// Meshed slab; `block_first`: the block is particle 0 (the slab's nodes are candidates).
    Slab { block_first: bool },
}

/// One sample of the tilted phase.
#[derive(Clone, Debug)]
struct Sample {
    time: f64,
    com: [f64; 2],
    velocity: [f64; 2],
    /// Σ P_n / h and Σ P_t / h over the block's frictional contacts (P_t in the contact frames).
    normal: f64,
    tangential: f64,
    /// Active contacts (P_n > 0) by status.
    stick: usize,
    slide_forward: usize,
    other_active: usize,
    /// max over contacts of |P_t| / (μ P_n) − 1.
    cone_excess: f64,
    /// max over sliding contacts of | |P_t| − μ P_n | / (μ P_n).
    slide_mismatch: f64,
}

struct Run {
    samples: Vec<Sample>,
    mass: f64,
}

fn tilted_gravity(alpha_deg: f64) -> [f64; 2] {
    let a = alpha_deg.to_radians();
    [G * a.sin(), -G * a.cos()]
}

fn simulation(support: Support, bodies: Vec<Body>, gravity: [f64; 2], theta: f64) -> ContactSystem {
    let (walls, friction) = match support {
        Support::Plane => (
            vec![Wall::new([0.0, 0.0], [0.0, 1.0], [0.0, 0.0])
                .unwrap()
                .with_friction(MU)
                .unwrap()],
            0.0,
        ),
        Support::Slab { .. } => (
            vec![
                Wall::new([0.0, 0.0], [0.0, 1.0], [0.0, 0.0]).unwrap(),
                Wall::new([0.0, 0.0], [1.0, 0.0], [0.0, 0.0]).unwrap(),
                Wall::new([SLAB_W, 0.0], [-1.0, 0.0], [0.0, 0.0]).unwrap(),
            ],
            MU,
        ),
    };
    let params = SolverParams {
        dt: DT,
        theta,
        gravity,
        ..Default::default()
    };
    ContactSystem::new(bodies, walls, friction, params).unwrap()
}

/// Pre-settle with gravity `settle_gravity` (θ = 1), then switch to `gravity` and run `duration`
/// seconds with θ = [`THETA`].
fn run(support: Support, settle_gravity: [f64; 2], gravity: [f64; 2], duration: f64) -> Run {
    let (bodies, block_index) = match support {
        Support::Plane => (vec![block(0.0, 0.0)], 0),
        Support::Slab { block_first: false } => (vec![slab(), block(BLOCK_X0, SLAB_H)], 1),
        Support::Slab { block_first: true } => (vec![block(BLOCK_X0, SLAB_H), slab()], 0),
    };
    let mut settle = simulation(support, bodies, settle_gravity, 1.0);
    settle.advance(PRESETTLE_STEPS).unwrap();
    let settled: Vec<Body> = settle.bodies().cloned().collect();
    let mut sim = simulation(support, settled, gravity, THETA);
    let mass = sim.body(block_index).unwrap().total_mass();
    let sample = |sim: &ContactSystem| {
        let b = sim.body(block_index).unwrap();
        let h = sim.last_report().dt;
        let mut s = Sample {
            time: sim.time(),
            com: centre_of_mass(b),
            velocity: com_velocity(b),
            normal: 0.0,
            tangential: 0.0,
            stick: 0,
            slide_forward: 0,
            other_active: 0,
            cone_excess: f64::NEG_INFINITY,
            slide_mismatch: 0.0,
        };
        for ((c, p), st) in sim
            .contacts()
            .iter()
            .zip(sim.impulses())
            .zip(sim.statuses())
        {
            if c.friction == 0.0 {
                continue; // slab on the floor and side walls
            }
            assert!(p[1] >= 0.0, "negative normal impulse {p:?}");
            if p[1] == 0.0 {
                assert_eq!(p[0], 0.0, "tangential impulse on an open contact");
                continue;
            }
            s.normal += p[1] / h;
            s.tangential += p[0] / h;
            s.cone_excess = s.cone_excess.max(p[0].abs() / (c.friction * p[1]) - 1.0);
            match st {
                LocalStatus::Stick => s.stick += 1,
                LocalStatus::SlideForward => {
                    s.slide_forward += 1;
                    let m = (p[0].abs() - c.friction * p[1]).abs() / (c.friction * p[1]);
                    s.slide_mismatch = s.slide_mismatch.max(m);
                }
                _ => s.other_active += 1,
            }
        }
        s
    };
    let mut samples = vec![Sample {
        time: 0.0,
        com: centre_of_mass(sim.body(block_index).unwrap()),
        velocity: com_velocity(sim.body(block_index).unwrap()),
        normal: 0.0,
        tangential: 0.0,
        stick: 0,
        slide_forward: 0,
        other_active: 0,
        cone_excess: f64::NEG_INFINITY,
        slide_mismatch: 0.0,
    }];
    let n = (duration / DT).round() as u64;
    for _ in 0..n {
        sim.advance(1).unwrap();
        samples.push(sample(&sim));
    }
    Run { samples, mass }
}

fn at(run: &Run, t: f64) -> &Sample {
    run.samples
        .iter()
        .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs()))
        .unwrap()
}

/// α = 20°: after 0.08 s of settling the block's centre of mass moves by < 1e-7 m along the
/// slope up to t = 0.2 s, every loaded contact sticks, and the contact forces carry the weight.
fn check_stick(support: Support) {
    let alpha = 20.0f64;
    let g = tilted_gravity(alpha);
    let r = run(support, [0.0, g[1]], g, 0.2);
    let t_settle = 0.08;
    let x_settle = at(&r, t_settle).com[0];
    let window: Vec<&Sample> = r
        .samples
        .iter()
        .filter(|s| s.time >= t_settle - 1e-9)
        .collect();
    let drift = window
        .iter()
        .map(|s| (s.com[0] - x_settle).abs())
        .fold(0.0, f64::max);
    let settling_shift = x_settle - r.samples[0].com[0];
    let last = r.samples.last().unwrap();
    let weight = r.mass * G;
    let (n_exp, t_exp) = (
        weight * alpha.to_radians().cos(),
        weight * alpha.to_radians().sin(),
    );
    eprintln!(
        "{support:?} stick: settling shift {settling_shift:.3e} m, drift after {t_settle} s \
         {drift:.3e} m, N {:.5} (mg cos α {n_exp:.5}), |T| {:.5} (mg sin α {t_exp:.5}), \
         stick {} slide {} other {}, max |P_t|/(μP_n) − 1 = {:.3e}",
        last.normal,
        last.tangential.abs(),
        last.stick,
        last.slide_forward,
        last.other_active,
        r.samples
            .iter()
            .map(|s| s.cone_excess)
            .fold(f64::NEG_INFINITY, f64::max)
    );
    assert!(drift < 1e-7, "{support:?}: drift {drift:e} m");
    // the block did stick: no sliding contact in the window, every loaded contact sticks
    for s in &window {
        assert_eq!(s.slide_forward + s.other_active, 0, "{support:?} {s:?}");
        assert!(s.stick >= 4, "{support:?} {s:?}");
    }
    // ... with the friction inside the cone everywhere and the forces balancing the weight
    for s in &r.samples {
        assert!(s.cone_excess <= 1e-10, "{support:?} {s:?}");
    }
    assert!((last.normal / n_exp - 1.0).abs() < 2e-3, "{support:?}");
    assert!(
        (last.tangential.abs() / t_exp - 1.0).abs() < 2e-3,
        "{support:?}"
    );
    assert!(last.tangential.abs() < MU * last.normal);
}

/// α = 30°: the block slides with a = g (sin α − μ cos α) = 1.507 m/s².
fn check_slide(support: Support, tolerance: f64) {
    let alpha = 30.0f64;
    let (s, c) = alpha.to_radians().sin_cos();
    let a = G * (s - MU * c);
    assert!((a - 1.5067).abs() < 1e-4);
    let t = 0.1;
    let r = run(support, tilted_gravity(20.0), tilted_gravity(alpha), t);
    let start = &r.samples[0];
    let end = r.samples.last().unwrap();
    assert!((end.time - t).abs() < 1e-12);
    let x = end.com[0] - start.com[0];
    let x_exact = 0.5 * a * t * t;
    let x_discrete = x_exact + (THETA - 0.5) * a * DT * t;
    let mid = at(&r, 0.05);
    let a_measured = (end.velocity[0] - mid.velocity[0]) / (end.time - mid.time);
    let weight = r.mass * G;
    eprintln!(
        "{support:?} slide: x(0.1 s) {:.5} mm (½at² {:.5} mm, with θ term {:.5} mm, ratio {:.5}), \
         a over [0.05, 0.1] s {a_measured:.5} (exact {a:.5}, ratio {:.5}), N {:.5} \
         (mg cos α {:.5}), |T|/N {:.6}, slide {} stick {} other {}, max cone excess {:.2e}, \
         max slide mismatch {:.2e}",
        1e3 * x,
        1e3 * x_exact,
        1e3 * x_discrete,
        x / x_discrete,
        a_measured / a,
        end.normal,
        weight * c,
        end.tangential.abs() / end.normal,
        end.slide_forward,
        end.stick,
        end.other_active,
        r.samples
            .iter()
            .map(|s| s.cone_excess)
            .fold(f64::NEG_INFINITY, f64::max),
        r.samples
            .iter()
            .map(|s| s.slide_mismatch)
            .fold(0.0, f64::max),
    );
    assert!(
        (x / x_discrete - 1.0).abs() < tolerance,
        "{support:?}: x {x:e} vs {x_discrete:e}"
    );
    assert!(
        (a_measured / a - 1.0).abs() < tolerance,
        "{support:?}: a {a_measured} vs {a}"
    );
    for s in &r.samples {
        assert!(s.cone_excess <= 1e-10, "{support:?} {s:?}");
        assert!(s.slide_mismatch <= 1e-10, "{support:?} {s:?}");
    }
    // once sliding is established every loaded contact slides forward (U_t > 0), none sticks
    for s in r.samples.iter().filter(|s| s.time >= 0.02) {
        assert_eq!(s.stick + s.other_active, 0, "{support:?} {s:?}");
        assert!(s.slide_forward >= 4, "{support:?} {s:?}");
    }
    // the normal force carries the normal weight component (mean over the second half: with a
    // meshed support, nodes entering and leaving the contact make it fluctuate from step to step)
    let late: Vec<&Sample> = r.samples.iter().filter(|s| s.time >= 0.05).collect();
    let mean_normal = late.iter().map(|s| s.normal).sum::<f64>() / late.len() as f64;
    assert!(
        (mean_normal / (weight * c) - 1.0).abs() < 5e-3,
        "{support:?}: mean normal force {mean_normal}"
    );
}

#[test]
fn block_sticks_on_rigid_plane_at_20_degrees() {
    check_stick(Support::Plane);
}

#[test]
fn block_slides_on_rigid_plane_at_30_degrees() {
    check_slide(Support::Plane, 1e-2);
}

#[test]
fn block_sticks_on_meshed_slab_block_candidate() {
    check_stick(Support::Slab { block_first: false });
}

#[test]
fn block_sticks_on_meshed_slab_block_antagonist() {
    check_stick(Support::Slab { block_first: true });
}

#[test]
fn block_slides_on_meshed_slab_block_candidate() {
    check_slide(Support::Slab { block_first: false }, 2e-2);
}

/// With the slab's nodes as candidates, the block's front bottom corner (an antagonist vertex,
/// never tested against the slab) sinks ≈ 5 µm into the slab's top segment under the
/// forward-tipping friction moment; the next slab node ahead projects onto the block's vertical
/// front face with n_c · n = −0.0012. The original rule-1 threshold (−1e-3) accepted it, and that
/// horizontal contact stopped the block after 1.25 mm (x(0.1 s) = 1.58 mm instead of 7.55 mm).
/// The threshold is now −0.1 (`contact::narrow::ORIENTATION_TOL`).
#[test]
fn block_slides_on_meshed_slab_block_antagonist() {
    check_slide(Support::Slab { block_first: true }, 2e-2);
}
