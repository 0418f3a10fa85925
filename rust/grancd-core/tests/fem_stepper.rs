//! Dynamics of one free disk without contact (docs/verification.md#dynamics-without-contact), and
//! the per-particle pieces of the θ-step that the contact integrator uses.
//!
//! Disk: R = 0.012 m, 404 T3 (polar mesh, 64 boundary nodes), E = 0.45 MPa, ν = 0.34,
//! ρ = 1180 kg/m³; initial velocity = rigid rotation ω = 20 rad/s + radial breathing mode
//! v_r = 0.05 m/s · r/R.

mod common;

use common::*;
use grancd_core::fem::{Body, BodyOptions, BodyStepper, ElementKind, MassKind, Mesh, ThetaParams};
use grancd_core::material::NeoHookean;
use grancd_core::GrancdError;
use std::time::Instant;

const R: f64 = 0.012;
const RHO: f64 = 1180.0;

fn disk(kind: ElementKind, mass: MassKind) -> BodyStepper {
    let mesh = Mesh::polar_disk(R, 64).unwrap();
    let mut body = Body::new(
        mesh.clone(),
        NeoHookean::new(0.45e6, 0.34).unwrap(),
        RHO,
        BodyOptions {
            element: kind,
            mass,
        },
    )
    .unwrap();
    let (omega, breathing) = (20.0, 0.05);
    let v: Vec<f64> = mesh
        .nodes()
        .iter()
        .flat_map(|p| {
            [
                -omega * p[1] + breathing * p[0] / R,
                omega * p[0] + breathing * p[1] / R,
            ]
        })
        .collect();
    body.set_velocities(&v).unwrap();
    BodyStepper::new(body).unwrap()
}

/// Momentum scale Σ_a m_a |v_a| (the disk's total linear momentum is zero by symmetry).
fn momentum_scale(b: &Body) -> f64 {
    let (m, v) = (b.lumped_mass(), b.v());
    (0..v.len() / 2)
        .map(|a| m[2 * a] * (v[2 * a].powi(2) + v[2 * a + 1].powi(2)).sqrt())
        .sum()
}

struct Run {
    max_energy_error: f64,
    max_momentum_error: f64,
    energies: Vec<f64>,
    iterations: usize,
    refactorisations: usize,
}

fn run(s: &mut BodyStepper, p: &ThetaParams, steps: usize) -> Run {
    let e0 = s.total_energy().unwrap();
    let p0 = s.body().linear_momentum(s.body().v());
    let scale = momentum_scale(s.body());
    let mut out = Run {
        max_energy_error: 0.0,
        max_momentum_error: 0.0,
        energies: vec![e0],
        iterations: 0,
        refactorisations: 0,
    };
    for _ in 0..steps {
        let rep = s.step_without_contact(p).unwrap();
        out.iterations += rep.iterations;
        out.refactorisations += rep.refactorisations;
        let e = s.total_energy().unwrap();
        out.energies.push(e);
        out.max_energy_error = out.max_energy_error.max((e - e0).abs() / e0);
        let pm = s.body().linear_momentum(s.body().v());
        let dp = ((pm[0] - p0[0]).powi(2) + (pm[1] - p0[1]).powi(2)).sqrt();
        out.max_momentum_error = out.max_momentum_error.max(dp / scale);
    }
    out
}

fn tight(h: f64, theta: f64) -> ThetaParams {
    // The scaled residual of this barely strained disk has a round-off floor near 1e-10 (internal
    // forces are ~1e-6 of μ × element size), so the residual tolerance is 1e-8, and residual
    // impulses below 1e-8 · f_ref = 1e-14 N·s/m (≈ 1e-13 of the disk's momentum) count as zero.
    ThetaParams {
        h,
        theta,
        tol_v: 1e-10,
        tol_r: 1e-8,
        f_ref: 1e-6,
        max_iter: 40,
        ..Default::default()
    }
}

/// θ = 0.5, h = 1e-4, 2000 steps: linear momentum constant to 1e-12 (relative to Σ m|v|), energy
/// error < 1e-3, and second order: with h/2 (4000 steps, same final time) the maximum energy
/// error over the run is divided by 3…5.
#[test]
fn free_disk_theta_half_conserves_momentum_and_energy_to_second_order() {
    let t0 = Instant::now();
    let mut s = disk(ElementKind::T3, MassKind::Lumped);
    let coarse = run(&mut s, &tight(1e-4, 0.5), 2000);
    let t_coarse = t0.elapsed();
    let mut s2 = disk(ElementKind::T3, MassKind::Lumped);
    let fine = run(&mut s2, &tight(5e-5, 0.5), 4000);
    let ratio = coarse.max_energy_error / fine.max_energy_error;
    eprintln!(
        "theta 0.5: h=1e-4: energy error {:.3e}, momentum error {:.1e}, {} Newton iterations, {} factorisations, {:.2?}; \
         h=5e-5: energy error {:.3e}; ratio {ratio:.3}; total {:.2?}",
        coarse.max_energy_error, coarse.max_momentum_error, coarse.iterations, coarse.refactorisations, t_coarse,
        fine.max_energy_error, t0.elapsed()
    );
    assert!(
        coarse.max_momentum_error < 1e-12,
        "{:.3e}",
        coarse.max_momentum_error
    );
    assert!(
        fine.max_momentum_error < 1e-12,
        "{:.3e}",
        fine.max_momentum_error
    );
    assert!(coarse.max_energy_error < 1e-3);
    assert!((3.0..=5.0).contains(&ratio), "energy error ratio {ratio}");
    // the two runs end at the same time
    assert_eq!(s.steps(), 2000);
    assert_eq!(s2.steps(), 4000);
}

/// Backward Euler's exact energy balance: with M(v − v_n) = −h f_int(q) and q − q_n = h v,
/// E − E_n = −½ΔvᵀMΔv − [W(q_n) − W(q) − f_int(q)·(q_n − q)]; the bracket is ≥ 0 when W is
/// convex along the step. Returns (E_n − E, ½ΔvᵀMΔv, bracket) of the step just taken.
fn backward_euler_step_balance(s: &mut BodyStepper, p: &ThetaParams) -> (f64, f64, f64) {
    let (qn, vn) = (s.body().q().to_vec(), s.body().v().to_vec());
    let e_n = s.total_energy().unwrap();
    let w_n = s.body().elastic_energy(&qn).unwrap();
    s.step_without_contact(p).unwrap();
    let (q, v) = (s.body().q().to_vec(), s.body().v().to_vec());
    let e = s.total_energy().unwrap();
    let mut f = vec![0.0; q.len()];
    s.body().internal_force(&q, 0.0, &mut f).unwrap();
    let dv: Vec<f64> = v.iter().zip(&vn).map(|(a, b)| a - b).collect();
    let kinetic_loss = s.body().kinetic_energy(&dv);
    let work: f64 = f
        .iter()
        .zip(qn.iter().zip(&q))
        .map(|(f, (a, b))| f * (a - b))
        .sum();
    let curvature = w_n - s.body().elastic_energy(&q).unwrap() - work;
    (e_n - e, kinetic_loss, curvature)
}

/// θ = 1 without rigid rotation (breathing mode + translation, W convex along every step): the
/// energy decreases strictly at every step while the vibration energy (total minus the kinetic
/// energy of the mean velocity) exceeds 1e-10 of the initial energy, and never rises by more than
/// round-off (1e-12 of the energy) afterwards; the balance above holds to 1e-6 of the step's loss (or round-off).
#[test]
fn free_disk_theta_one_energy_decreases_monotonically() {
    let mut s = disk(ElementKind::T3, MassKind::Lumped);
    let v: Vec<f64> = s
        .body()
        .mesh()
        .nodes()
        .iter()
        .flat_map(|p| [0.1 + 0.05 * p[0] / R, -0.2 + 0.05 * p[1] / R])
        .collect();
    let q = s.body().q().to_vec();
    s.set_state(&q, &v).unwrap();
    let p = tight(1e-4, 1.0);
    let e0 = s.total_energy().unwrap();
    let m = s.body().total_mass();
    let mut strict_steps = 0;
    for n in 0..2000 {
        let pm = s.body().linear_momentum(s.body().v());
        let vibration = s.total_energy().unwrap() - 0.5 * (pm[0].powi(2) + pm[1].powi(2)) / m;
        let (loss, kinetic, curvature) = backward_euler_step_balance(&mut s, &p);
        assert!(
            curvature > -1e-12 * e0,
            "step {n}: negative curvature {curvature:e}"
        );
        assert!(
            (loss - kinetic - curvature).abs() < (1e-6 * loss).max(1e-13 * e0),
            "step {n}: balance {loss:e} vs {kinetic:e} + {curvature:e}"
        );
        if vibration > 1e-10 * e0 {
            assert!(loss > 0.0, "step {n}: energy rose by {:.3e}", -loss);
            strict_steps += 1;
        } else {
            assert!(loss > -1e-12 * e0, "step {n}: energy rose by {:.3e}", -loss);
        }
    }
    assert!(strict_steps > 100, "{strict_steps}");
    eprintln!("theta 1, no rotation: energy {e0:.4e} -> {:.4e}, strictly decreasing over the first {strict_steps} steps", s.total_energy().unwrap());
}

/// θ = 1 with the rotating + breathing disk of §8.3: the energy decreases overall, but not at
/// every step: rotating the disk while its breathing mode is in compression moves along a
/// direction of negative curvature of W (for a rigid rotation, (Wq)ᵀK(Wq) = f_int·q < 0 in
/// compression), so the bracket of the balance is negative and a step can gain energy. The test
/// checks that every such step is explained by the balance (bracket < 0, identity to 1e-6 or
/// 1e-12 of the energy) and
/// stays below 1e-6 of the energy.
#[test]
fn free_disk_theta_one_rotating_dissipates_except_on_negative_curvature() {
    let mut s = disk(ElementKind::T3, MassKind::Lumped);
    let p = tight(1e-4, 1.0);
    let e0 = s.total_energy().unwrap();
    let p0 = s.body().linear_momentum(s.body().v());
    let scale = momentum_scale(s.body());
    let mut rises = Vec::new();
    for n in 0..2000 {
        let (loss, kinetic, curvature) = backward_euler_step_balance(&mut s, &p);
        let tol = (1e-6 * loss.abs().max(kinetic)).max(1e-12 * e0);
        assert!(
            (loss - kinetic - curvature).abs() < tol,
            "step {n}: balance {loss:e} vs {kinetic:e} + {curvature:e}"
        );
        if loss <= 0.0 {
            assert!(curvature < 0.0, "step {n}");
            assert!(-loss < 1e-6 * e0, "step {n}: energy rose by {:.3e}", -loss);
            rises.push((n, -loss / e0));
        }
    }
    let e = s.total_energy().unwrap();
    let pm = s.body().linear_momentum(s.body().v());
    assert!(((pm[0] - p0[0]).powi(2) + (pm[1] - p0[1]).powi(2)).sqrt() < 1e-12 * scale);
    assert!(e < 0.97 * e0);
    assert!(rises.len() <= 5, "{rises:?}");
    eprintln!(
        "theta 1, rotating: energy {e0:.4e} -> {e:.4e}; steps with a (relative) rise: {rises:?}"
    );
}

/// Both masses give total mass ρ·area and conserve momentum; the averaged element too; full
/// Newton converges in few iterations.
#[test]
fn masses_and_element_kinds_conserve_momentum() {
    for (kind, mass) in [
        (ElementKind::T3, MassKind::Consistent),
        (ElementKind::AveragedNodalJ, MassKind::Lumped),
        (ElementKind::AveragedNodalJ, MassKind::Consistent),
    ] {
        let mut s = disk(kind, mass);
        let area = s.body().mesh().area();
        assert!((s.body().total_mass() - RHO * area).abs() < 1e-13 * RHO * area);
        // total mass via M·1
        let ones = vec![1.0; s.body().n_dofs()];
        let p = s.body().linear_momentum(&ones);
        assert!(
            (p[0] - RHO * area).abs() < 1e-13 * RHO * area
                && (p[1] - RHO * area).abs() < 1e-13 * RHO * area
        );
        let params = ThetaParams {
            full_newton: true,
            ..tight(1e-4, 0.5)
        };
        let r = run(&mut s, &params, 100);
        assert!(
            r.max_momentum_error < 1e-12,
            "{kind:?} {mass:?}: {:.3e}",
            r.max_momentum_error
        );
        assert!(
            r.max_energy_error < 1e-3,
            "{kind:?} {mass:?}: {:.3e}",
            r.max_energy_error
        );
        assert!(
            r.iterations <= 4 * 100,
            "{kind:?} {mass:?}: {} iterations",
            r.iterations
        );
        assert_eq!(r.iterations, r.refactorisations);
    }
}

/// Gravity (f_ext = M g): the momentum grows by exactly h·m·g per step.
#[test]
fn gravity_gives_exact_momentum_growth() {
    for mass in [MassKind::Lumped, MassKind::Consistent] {
        let mut s = disk(ElementKind::T3, mass);
        let g = [0.0, -9.81];
        s.set_gravity(g).unwrap();
        let m = s.body().total_mass();
        let p0 = s.body().linear_momentum(s.body().v());
        let params = ThetaParams::default();
        let steps = 50;
        for _ in 0..steps {
            s.step_without_contact(&params).unwrap();
        }
        let p = s.body().linear_momentum(s.body().v());
        let expected = p0[1] + steps as f64 * params.h * m * g[1];
        assert!(
            (p[1] - expected).abs() < 1e-12 * m * 9.81 * params.h * steps as f64,
            "{mass:?}"
        );
        assert!((p[0] - p0[0]).abs() < 1e-12 * momentum_scale(s.body()));
    }
}

/// The contact-integrator pieces: with a constant boundary impulse vector r_b, the loop
/// v_free = v − A⁻¹R, v = v_free + A⁻¹Bᵀr_b converges to R(v) = Bᵀr_b; the boundary part of
/// A⁻¹Bᵀr_b is G r_b; momentum changes by exactly Σ r_b.
#[test]
fn boundary_impulse_pieces_are_consistent() {
    let mut s = disk(ElementKind::T3, MassKind::Lumped);
    let p = tight(1e-4, 0.5);
    let body_boundary = s.body().boundary().to_vec();
    let nb = body_boundary.len();
    // squeeze the disk between two "plates": impulses on the top and bottom few nodes
    let mut rb = vec![0.0; 2 * nb];
    for (k, &a) in body_boundary.iter().enumerate() {
        let y = s.body().q()[2 * a + 1];
        if y.abs() > 0.98 * R {
            rb[2 * k + 1] = -1e-4 * y.signum();
            rb[2 * k] = 2e-5;
        }
    }
    let n = s.body().n_dofs();
    let p0 = s.body().linear_momentum(s.body().v());
    let mut v = s.body().v().to_vec();
    let mut r = vec![0.0; n];
    let mut v_free = vec![0.0; n];
    let mut converged = false;
    for k in 0..20 {
        let norms = s.residual(&v, &p, &mut r).unwrap();
        // R − Bᵀ r_b
        let mut rc = r.clone();
        for (kk, &a) in body_boundary.iter().enumerate() {
            rc[2 * a] -= rb[2 * kk];
            rc[2 * a + 1] -= rb[2 * kk + 1];
        }
        if k > 0 && max_abs(&rc) <= 1e-10 * norms.scale(0.0) {
            converged = true;
            break;
        }
        if k == 0 {
            s.refresh_iteration_matrix(&v, &p).unwrap();
            // boundary part of A⁻¹ Bᵀ r_b equals G r_b
            let g = s.boundary_compliance().unwrap();
            let mut dv = vec![0.0; n];
            s.apply_boundary_impulse(&rb, &mut dv).unwrap();
            let grb = &g * nalgebra::DVector::from_column_slice(&rb);
            for (kk, &a) in body_boundary.iter().enumerate() {
                for i in 0..2 {
                    assert!((dv[2 * a + i] - grb[2 * kk + i]).abs() < 1e-12 * grb.amax());
                }
            }
        }
        s.free_velocity(&v, &r, &mut v_free).unwrap();
        v.copy_from_slice(&v_free);
        s.apply_boundary_impulse(&rb, &mut v).unwrap();
    }
    assert!(converged, "contact-like loop did not converge");
    s.accept_step(&v, &p).unwrap();
    let p1 = s.body().linear_momentum(s.body().v());
    let sum: [f64; 2] = [
        rb.iter().step_by(2).sum(),
        rb.iter().skip(1).step_by(2).sum(),
    ];
    for i in 0..2 {
        assert!(
            (p1[i] - p0[i] - sum[i]).abs() < 1e-10 * 1e-4,
            "component {i}"
        );
    }
    // the detection configuration is q_n + (1−θ)h v_n of the new step
    let qtt = s.detection_configuration(&p);
    for ((x, q), v) in qtt.iter().zip(s.body().q()).zip(s.body().v()) {
        assert!((x - (q + 0.5 * p.h * v)).abs() < 1e-15);
    }
}

/// Bodies and steppers can be moved to and shared between rayon threads.
#[test]
fn bodies_are_send_and_sync() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Body>();
    assert_send_sync::<BodyStepper>();
    assert_send_sync::<grancd_core::fem::CholeskyFactor>();
}

/// Backtracking halves an inadmissible correction; without halvings allowed the error names the
/// element; a predictor q_n + h v_n that inverts is backed off; errors carry the step.
#[test]
fn backtracking_and_errors() {
    let mut s = disk(ElementKind::T3, MassKind::Lumped);
    let p = ThetaParams {
        h: 1e-4,
        ..Default::default()
    };
    let n = s.body().n_dofs();
    let v_old = s.body().v().to_vec();
    // a velocity that sends interior node 200 across its patch within the step
    let mut v_bad = v_old.clone();
    v_bad[400] += 40.0;
    let mut q = vec![0.0; n];
    s.positions_for(&v_bad, &p, &mut q);
    let js = s.body().element_jacobians(&q).unwrap();
    let first = js
        .iter()
        .position(|&j| j <= p.j_min)
        .expect("inadmissible trial");
    let mut r = vec![0.0; n];
    let mut v_try = v_bad.clone();
    let (_, halvings) = s.backtrack(&v_old, &mut v_try, &p, &mut r).unwrap();
    assert!(halvings >= 1);
    s.positions_for(&v_try, &p, &mut q);
    assert!(s.body().min_jacobian(&q).unwrap().1 > p.j_min);
    let strict = ThetaParams {
        max_halvings: 0,
        ..p
    };
    let mut v_try = v_bad.clone();
    match s.backtrack(&v_old, &mut v_try, &strict, &mut r) {
        Err(GrancdError::ElementInverted { element, .. }) => assert_eq!(element, Some(first)),
        other => panic!("expected ElementInverted, got {other:?}"),
    }
    // start a step from that velocity: the predictor inverts and is backed off
    let q0 = s.body().q().to_vec();
    let mut v0 = vec![0.0; n];
    v0[400] = 40.0;
    s.set_state(&q0, &v0).unwrap();
    // (deterministic: it is backed off and converges; an inversion error would fail here)
    let rep = s.step_without_contact(&p).unwrap();
    assert!(rep.halvings >= 1, "{rep:?}");
    // Newton that cannot converge in one iteration
    let mut s = disk(ElementKind::T3, MassKind::Lumped);
    let one = ThetaParams {
        max_iter: 1,
        tol_v: 1e-14,
        tol_r: 1e-14,
        ..p
    };
    assert!(matches!(
        s.step_without_contact(&one),
        Err(GrancdError::NewtonNotConverged {
            step: Some(0),
            iterations: 1,
            ..
        })
    ));
    // invalid parameters
    for bad in [
        ThetaParams { theta: 0.3, ..p },
        ThetaParams { h: 0.0, ..p },
        ThetaParams { j_min: -0.1, ..p },
    ] {
        assert!(s.step_without_contact(&bad).unwrap_err().is_input_error());
    }
}

/// Temporal order of the positions at t = 0.05 s by self-convergence,
/// ‖q_h − q_{h/2}‖∞ / ‖q_{h/2} − q_{h/4}‖∞ ≈ 2^order: 4 for θ = 0.5, 2 for θ = 0.6.
///
/// Measured on a two-triangle 20 mm square with the same material and initial velocity field
/// (rotation 20 rad/s + 0.05 m/s expansion): the order is an asymptotic property, and it only shows
/// once h ω_max ≪ 1 and the accumulated phase error ω³ t h² / 12 (θ = 0.5) or damping
/// (θ − ½) h ω² t (θ = 0.6) of the highest excited mode is small. For the 404-element disk at
/// h = 1e-4…1.25e-5 this is not the case (ω_max ≈ 5e4 rad/s): its position differences stall
/// near 1e-6 m, so it cannot show the order at these step sizes (energy errors still do, see the
/// θ = 0.5 test above).
#[test]
fn temporal_order_of_positions() {
    let mesh = block_mesh(0.02, 0.02, 1, 1, 0.0, 1);
    let c = 0.01;
    for (theta, steps, lo, hi) in [
        (0.5, [6250usize, 12500, 25000], 3.6, 4.4),
        (0.6, [12500, 25000, 50000], 1.6, 2.2),
    ] {
        let mut finals = Vec::new();
        for n in steps {
            let mut body = Body::new(
                mesh.clone(),
                NeoHookean::new(0.45e6, 0.34).unwrap(),
                RHO,
                BodyOptions::default(),
            )
            .unwrap();
            let v: Vec<f64> = mesh
                .nodes()
                .iter()
                .flat_map(|p| {
                    [
                        -20.0 * (p[1] - c) + 0.05 * (p[0] - c) / R,
                        20.0 * (p[0] - c) + 0.05 * (p[1] - c) / R,
                    ]
                })
                .collect();
            body.set_velocities(&v).unwrap();
            let mut s = BodyStepper::new(body).unwrap();
            let p = ThetaParams {
                full_newton: true,
                ..tight(0.05 / n as f64, theta)
            };
            for _ in 0..n {
                s.step_without_contact(&p).unwrap();
            }
            finals.push(s.body().q().to_vec());
        }
        let diff = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        };
        let (e1, e2) = (diff(&finals[0], &finals[1]), diff(&finals[1], &finals[2]));
        let ratio = e1 / e2;
        eprintln!("theta {theta}: position differences {e1:.3e}, {e2:.3e}, ratio {ratio:.3}");
        assert!((lo..=hi).contains(&ratio), "theta {theta}: ratio {ratio}");
    }
}

/// A refused state (an inverted element; non-finite velocities) leaves the stepper exactly as it
/// was: its positions, velocities and the force f(q_n) its next step starts from (its residual
/// at a trial velocity is bit-identical).
#[test]
fn refused_state_leaves_the_stepper_unchanged() {
    let mut s = disk(ElementKind::T3, MassKind::Lumped);
    let v: Vec<f64> = s.body().q().iter().map(|x| 0.3 * x).collect();
    let q = s.body().q().to_vec();
    s.set_state(&q, &v).unwrap();
    let p = tight(1e-4, 0.5);
    let trial: Vec<f64> = v.iter().map(|x| 1.01 * x).collect();
    let mut before = vec![0.0; q.len()];
    s.residual(&trial, &p, &mut before).unwrap();
    // mirrored in x: every element turns inside out (J < 0)
    let flipped: Vec<f64> = q
        .iter()
        .enumerate()
        .map(|(i, x)| if i % 2 == 0 { -x } else { *x })
        .collect();
    let mut nan = v.clone();
    nan[3] = f64::NAN;
    for (bad_q, bad_v) in [(&flipped, &v), (&q, &nan)] {
        assert!(s.set_state(bad_q, bad_v).is_err());
        assert_eq!(s.body().q(), &q[..]);
        assert_eq!(s.body().v(), &v[..]);
        let mut after = vec![0.0; q.len()];
        s.residual(&trial, &p, &mut after).unwrap();
        assert_eq!(before, after);
    }
}
