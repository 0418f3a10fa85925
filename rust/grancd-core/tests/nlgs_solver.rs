//! Contact-solver verification (docs/verification.md#contact-solver): exact local solver on random
//! 2×2 problems, condensed NLGS = stored-Delassus NLGS iterate by iterate, frictionless NLGS =
//! exact LCP, Coulomb law at convergence, pair-block = plain, colour-parallel bit-identical for
//! 1, 2, 4 threads, counters and error reporting.
//!
//! Everything that the solver computes is checked against quantities built here independently:
//! the Delassus matrix is assembled from `Contact::local_velocity` applied to unit boundary
//! velocities (not from the solver's own H entries), the LCP is solved by enumerating active sets.

use grancd_core::contact::{Antagonist, Contact};
use grancd_core::solver::local::{natural_map_residual, projected_fixed_point};
use grancd_core::solver::{
    assemble_delassus, boundary_impulses, boundary_velocity_corrections, solve_local, ContactLaw,
    ContactProblem, ConvergenceNorm, DelassusSolver, LocalStatus, NlgsParams, NlgsSolver,
    NlgsVariant, SplitMix64, SweepDirection,
};
use grancd_core::GrancdError;
use nalgebra::{DMatrix, DVector, Matrix2};

// ---------------------------------------------------------------------------------------------
// local solver
// ---------------------------------------------------------------------------------------------

/// Independent exact solution of the 2×2 law by the 1D reduction (U_n = 0 eliminates P_n; the
/// tangential problem is a monotone VI on an interval, solved by clamping).
fn reference_local(w: &Matrix2<f64>, u: [f64; 2], mu: f64) -> [f64; 2] {
    let (wtt, wtn, wnt, wnn) = (w[(0, 0)], w[(0, 1)], w[(1, 0)], w[(1, 1)]);
    if u[1] >= 0.0 {
        return [0.0, 0.0];
    }
    let c0 = -u[1] / wnn;
    let k = wnt / wnn;
    let a = u[0] + wtn * c0;
    let b = wtt - wtn * k;
    let lo = if mu * k < 1.0 {
        -mu * c0 / (1.0 - mu * k)
    } else {
        f64::NEG_INFINITY
    };
    let hi = if mu * k > -1.0 {
        mu * c0 / (1.0 + mu * k)
    } else {
        f64::INFINITY
    };
    let pt = (-a / b).clamp(lo, hi);
    [pt, c0 - k * pt]
}

fn random_w(rng: &mut SplitMix64) -> Matrix2<f64> {
    let a = 10f64.powf(rng.uniform(-3.0, 3.0));
    let b = 10f64.powf(rng.uniform(-3.0, 3.0));
    let x = rng.next_f64();
    let r = if x < 0.35 {
        // strongly off-diagonal: |r| = 1 - 10^[-6, -1]
        let s = if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
        s * (1.0 - 10f64.powf(rng.uniform(-6.0, -1.0)))
    } else if x < 0.7 {
        rng.uniform(-0.99, 0.99)
    } else {
        rng.uniform(-0.3, 0.3)
    };
    let c = r * (a * b).sqrt();
    Matrix2::new(a, c, c, b)
}

fn random_mu(rng: &mut SplitMix64) -> f64 {
    let x = rng.next_f64();
    if x < 0.1 {
        0.0
    } else if x < 0.15 {
        1.0
    } else {
        rng.next_f64()
    }
}

fn velocity(w: &Matrix2<f64>, u0: [f64; 2], p: [f64; 2]) -> [f64; 2] {
    [
        u0[0] + w[(0, 0)] * p[0] + w[(0, 1)] * p[1],
        u0[1] + w[(1, 0)] * p[0] + w[(1, 1)] * p[1],
    ]
}

/// Scale of each velocity component: sum of the magnitudes of its terms.
fn velocity_scale(w: &Matrix2<f64>, u0: [f64; 2], p: [f64; 2]) -> [f64; 2] {
    [
        u0[0].abs() + (w[(0, 0)] * p[0]).abs() + (w[(0, 1)] * p[1]).abs(),
        u0[1].abs() + (w[(1, 0)] * p[0]).abs() + (w[(1, 1)] * p[1]).abs(),
    ]
}

/// Signorini–Coulomb conditions on one contact, relative tolerance `tol`.
fn check_law(
    w: &Matrix2<f64>,
    u0: [f64; 2],
    mu: f64,
    p: [f64; 2],
    status: Option<LocalStatus>,
    tol: f64,
) -> Result<(), String> {
    let u = velocity(w, u0, p);
    let s = velocity_scale(w, u0, p);
    let (pt, pn) = (p[0], p[1]);
    if pn < 0.0 {
        return Err(format!("P_n = {pn} < 0"));
    }
    if u[1] < -tol * s[1] {
        return Err(format!("U_n = {} < -tol*{}", u[1], s[1]));
    }
    if (pn * u[1]).abs() > tol * pn * s[1] {
        return Err(format!("complementarity P_n U_n = {}", pn * u[1]));
    }
    if pt.abs() > mu * pn * (1.0 + tol) {
        return Err(format!("|P_t| = {} > mu P_n = {}", pt.abs(), mu * pn));
    }
    let ut_zero = u[0].abs() <= tol * s[0];
    if pt.abs() < mu * pn * (1.0 - 1e-9) && !ut_zero {
        return Err(format!(
            "inside the cone but U_t = {} (scale {})",
            u[0], s[0]
        ));
    }
    if !ut_zero && pn > 0.0 {
        let expected = -mu * pn * u[0].signum();
        if (pt - expected).abs() > tol * mu * pn.max(f64::MIN_POSITIVE) {
            return Err(format!("sliding with P_t = {pt}, expected {expected}"));
        }
    }
    match status {
        Some(LocalStatus::Open) if p != [0.0, 0.0] => return Err("open with P != 0".into()),
        Some(LocalStatus::Stick) if !ut_zero => return Err(format!("stick with U_t = {}", u[0])),
        Some(LocalStatus::SlideForward) if pt != -mu * pn || u[0] < -tol * s[0] => {
            return Err(format!("forward slide with P_t = {pt}, U_t = {}", u[0]))
        }
        Some(LocalStatus::SlideBackward) if pt != mu * pn || u[0] > tol * s[0] => {
            return Err(format!("backward slide with P_t = {pt}, U_t = {}", u[0]))
        }
        Some(LocalStatus::Fallback) => return Err("fallback".into()),
        _ => {}
    }
    Ok(())
}

fn condition_number(w: &Matrix2<f64>) -> f64 {
    let ev = w.symmetric_eigenvalues();
    let (lo, hi) = (ev[0].min(ev[1]), ev[0].max(ev[1]));
    hi / lo
}

fn local_solver_random(n: usize) {
    let mut rng = SplitMix64::new(20240611);
    let mut counts = [0usize; 5];
    let mut worst_rel = 0.0f64;
    let mut worst_rel_over_kappa = 0.0f64;
    let mut fp_tried = 0usize;
    let mut fp_converged = 0usize;
    let mut strong = 0usize;
    for case in 0..n {
        let w = random_w(&mut rng);
        let scale = 10f64.powf(rng.uniform(-3.0, 3.0));
        let u0 = [rng.normal() * scale, rng.normal() * scale];
        let mu = random_mu(&mut rng);
        if mu * w[(1, 0)].abs() >= w[(1, 1)] {
            strong += 1;
        }
        let sol = solve_local(&w, u0, mu);
        counts[sol.status as usize] += 1;
        if let Err(e) = check_law(&w, u0, mu, sol.impulse, Some(sol.status), 1e-12) {
            panic!(
                "case {case}: W = {w:?}, u0 = {u0:?}, mu = {mu}: {e}, P = {:?}",
                sol.impulse
            );
        }
        // fixed point of the natural map (ρ = 1/W_nn), relative to the impulse scale
        let p = sol.impulse;
        let u = velocity(&w, u0, p);
        let s = velocity_scale(&w, u0, p);
        let rho = 1.0 / w[(1, 1)];
        let r = natural_map_residual(p, u, mu, rho);
        let pscale = p[0].abs() + p[1].abs() + rho * (s[0] + s[1]);
        assert!(
            r[0].abs() + r[1].abs() <= 1e-12 * pscale,
            "case {case}: natural-map residual {r:?} (scale {pscale})"
        );
        // independent exact solution (unique unless u0_n >= 0, where both return P = 0)
        let pr = reference_local(&w, u0, mu);
        let kappa = condition_number(&w);
        let den = pr[0].abs().max(pr[1].abs());
        let err = (p[0] - pr[0]).abs().max((p[1] - pr[1]).abs());
        if den > 0.0 {
            worst_rel = worst_rel.max(err / den);
            worst_rel_over_kappa = worst_rel_over_kappa.max(err / den / kappa);
        }
        assert!(
            err <= 1e-13 * kappa * den || err == 0.0,
            "case {case}: P = {p:?}, reference {pr:?}, kappa = {kappa:e}"
        );
        // a converged projected fixed point (independent iteration) gives the same impulse
        if case % 50 == 0 {
            fp_tried += 1;
            let ev = w.symmetric_eigenvalues();
            let rho_fp = 1.0 / ev[0].max(ev[1]);
            let fp = projected_fixed_point(&w, u0, mu, [0.0, 0.0], rho_fp, 3000);
            let ufp = velocity(&w, u0, fp);
            let rfp = natural_map_residual(fp, ufp, mu, rho_fp);
            let fscale = fp[0].abs() + fp[1].abs();
            if rfp[0].abs() + rfp[1].abs() <= 1e-14 * fscale || fp == [0.0, 0.0] {
                fp_converged += 1;
                let e = (fp[0] - p[0]).abs().max((fp[1] - p[1]).abs());
                assert!(
                    e <= 1e-10 * kappa * den.max(fscale) || e == 0.0,
                    "case {case}: fixed point {fp:?} vs {p:?} (kappa {kappa:e})"
                );
            }
        }
    }
    println!(
        "local solver: {n} cases; open/stick/fw/bw/fallback = {counts:?}; mu|W_nt| >= W_nn in \
         {strong}; max rel. diff to 1D reference {worst_rel:.2e} (max over kappa \
         {worst_rel_over_kappa:.2e}); projected fixed point converged in {fp_converged}/{fp_tried}"
    );
    assert_eq!(counts[LocalStatus::Fallback as usize], 0);
    for s in 0..4 {
        assert!(counts[s] > n / 50, "status {s} under-sampled: {counts:?}");
    }
    assert!(
        strong > n / 20,
        "too few strongly off-diagonal cases: {strong}"
    );
    assert!(
        fp_converged * 2 > fp_tried,
        "fixed point converged in {fp_converged}/{fp_tried}"
    );
}

/// docs/verification.md#contact-solver: 10⁶ random SPD W, Ũ⁰, μ ∈ [0, 1].
#[test]
fn local_solver_one_million_random_problems() {
    local_solver_random(1_000_000);
}

/// Boundary of the cone: stick trial exactly on the cone edge must not fall through.
#[test]
fn local_solver_on_cone_boundary() {
    let w = Matrix2::new(2.0, 0.5, 0.5, 1.0);
    let mu = 0.5;
    // choose P* on the edge P_t = -mu P_n and u0 = -W P*
    for pn in [1e-8, 1.0, 1e8] {
        for s in [1.0, -1.0] {
            let pstar = [-s * mu * pn, pn];
            let u0 = [
                -(w[(0, 0)] * pstar[0] + w[(0, 1)] * pstar[1]),
                -(w[(1, 0)] * pstar[0] + w[(1, 1)] * pstar[1]),
            ];
            let sol = solve_local(&w, u0, mu);
            assert_ne!(sol.status, LocalStatus::Fallback);
            check_law(&w, u0, mu, sol.impulse, Some(sol.status), 1e-12).unwrap();
            assert!((sol.impulse[0] - pstar[0]).abs() <= 1e-12 * pn);
            assert!((sol.impulse[1] - pstar[1]).abs() <= 1e-12 * pn);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// synthetic multi-body problems
// ---------------------------------------------------------------------------------------------

const NB: usize = 8; // boundary nodes per body

struct Synthetic {
    contacts: Vec<Contact>,
    g: Vec<DMatrix<f64>>,
    ufree: Vec<[f64; 2]>,
    h: f64,
}

impl Synthetic {
    fn problem(&self) -> ContactProblem<'_> {
        ContactProblem::new(&self.contacts, &self.g, &self.ufree, self.h)
    }
}

/// G = B⁻¹ for a random SPD B.
fn random_compliance(rng: &mut SplitMix64, n: usize) -> DMatrix<f64> {
    let a = DMatrix::from_fn(n, n, |_, _| rng.normal());
    let b = a.transpose() * &a / n as f64 + DMatrix::identity(n, n) * 0.2;
    let g = b.cholesky().expect("SPD").inverse();
    (&g + g.transpose()) * 0.5
}

/// Compliance of a ring of nodes tied by stiff springs (strong coupling between neighbours),
/// weakly anchored: G = (k L ⊗ I₂ + ε I)⁻¹.
fn ring_compliance(k: f64, eps: f64) -> DMatrix<f64> {
    let n = 2 * NB;
    let mut b = DMatrix::identity(n, n) * eps;
    for i in 0..NB {
        let j = (i + 1) % NB;
        for d in 0..2 {
            let (a, c) = (2 * i + d, 2 * j + d);
            b[(a, a)] += k;
            b[(c, c)] += k;
            b[(a, c)] -= k;
            b[(c, a)] -= k;
        }
    }
    let g = b.cholesky().expect("SPD").inverse();
    (&g + g.transpose()) * 0.5
}

fn frame(angle: f64) -> ([f64; 2], [f64; 2]) {
    let n = [angle.cos(), angle.sin()];
    (n, [n[1], -n[0]])
}

/// Random bodies, particle–particle contacts (candidate = higher index) and wall contacts.
fn synthetic(
    seed: u64,
    n_bodies: usize,
    n_pp: usize,
    n_wall: usize,
    mu: f64,
    approach_fraction: f64,
) -> Synthetic {
    let mut rng = SplitMix64::new(seed);
    let g: Vec<DMatrix<f64>> = (0..n_bodies)
        .map(|_| random_compliance(&mut rng, 2 * NB))
        .collect();
    let mut contacts: Vec<Contact> = Vec::new();
    let mut used = std::collections::HashSet::new();
    let h = 1e-2;
    while contacts.len() < n_pp {
        let p = rng.below(n_bodies);
        let q = rng.below(n_bodies);
        if p == q {
            continue;
        }
        let (cand, ant) = (p.max(q), p.min(q));
        let node = rng.below(NB);
        if !used.insert((cand, node, Some(ant))) {
            continue;
        }
        let seg_start = rng.below(NB);
        let xi = match rng.below(10) {
            0 => 0.0,
            1 => 1.0,
            _ => rng.next_f64(),
        };
        let (n, t) = frame(rng.uniform(0.0, std::f64::consts::TAU));
        contacts.push(Contact {
            candidate: cand,
            node,
            antagonist: Antagonist::Particle {
                particle: ant,
                seg_start,
                seg_end: (seg_start + 1) % NB,
                xi,
            },
            normal: n,
            tangent: t,
            gap: rng.uniform(-1e-4, 1e-4),
            friction: mu,
            second: false,
        });
    }
    while contacts.len() < n_pp + n_wall {
        let p = rng.below(n_bodies);
        let node = rng.below(NB);
        if !used.insert((p, node, None)) {
            continue;
        }
        let wall = rng.below(4);
        let (n, t) = frame(wall as f64 * std::f64::consts::FRAC_PI_2);
        contacts.push(Contact {
            candidate: p,
            node,
            antagonist: Antagonist::Wall {
                wall,
                wall_velocity: [0.0, rng.uniform(-0.1, 0.1)],
            },
            normal: n,
            tangent: t,
            gap: rng.uniform(-1e-4, 1e-4),
            friction: 0.0,
            second: false,
        });
    }
    let ufree = (0..contacts.len())
        .map(|_| {
            let un = if rng.next_f64() < approach_fraction {
                -rng.uniform(0.1, 1.0)
            } else {
                rng.uniform(0.0, 0.5)
            };
            [rng.uniform(-1.0, 1.0), un]
        })
        .collect();
    Synthetic {
        contacts,
        g,
        ufree,
        h,
    }
}

/// Global H (2m × Σ n_bd) from `Contact::local_velocity` applied to unit boundary velocities.
fn dense_h(s: &Synthetic) -> (DMatrix<f64>, Vec<usize>) {
    let sizes: Vec<usize> = s.g.iter().map(|g| g.nrows()).collect();
    let mut offsets = vec![0];
    for n in &sizes {
        offsets.push(offsets.last().unwrap() + n);
    }
    let total = *offsets.last().unwrap();
    let m = s.contacts.len();
    let mut h = DMatrix::zeros(2 * m, total);
    for (a, c) in s.contacts.iter().enumerate() {
        let ant = c.antagonist_particle();
        let zc = vec![0.0; sizes[c.candidate]];
        let za = ant.map(|q| vec![0.0; sizes[q]]).unwrap_or_default();
        let u0 = c.local_velocity(&zc, &za);
        for j in 0..sizes[c.candidate] {
            let mut vc = zc.clone();
            vc[j] = 1.0;
            let u = c.local_velocity(&vc, &za);
            h[(2 * a, offsets[c.candidate] + j)] += u[0] - u0[0];
            h[(2 * a + 1, offsets[c.candidate] + j)] += u[1] - u0[1];
        }
        if let Some(q) = ant {
            for j in 0..sizes[q] {
                let mut va = za.clone();
                va[j] = 1.0;
                let u = c.local_velocity(&zc, &va);
                h[(2 * a, offsets[q] + j)] += u[0] - u0[0];
                h[(2 * a + 1, offsets[q] + j)] += u[1] - u0[1];
            }
        }
    }
    (h, offsets)
}

/// Independent Delassus matrix H blockdiag(G) Hᵀ.
fn dense_w(s: &Synthetic) -> DMatrix<f64> {
    let (h, offsets) = dense_h(s);
    let total = *offsets.last().unwrap();
    let mut gb = DMatrix::zeros(total, total);
    for (p, g) in s.g.iter().enumerate() {
        gb.view_mut((offsets[p], offsets[p]), (g.nrows(), g.ncols()))
            .copy_from(g);
    }
    &h * gb * h.transpose()
}

fn gap_terms(s: &Synthetic) -> Vec<f64> {
    let pb = s.problem();
    s.contacts.iter().map(|c| pb.gap_velocity(c)).collect()
}

/// Formal local velocities Ũ = U_free + W P + (0, e) from the independent W.
fn formal_velocities(s: &Synthetic, w: &DMatrix<f64>, p: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let m = p.len();
    let pv = DVector::from_iterator(2 * m, p.iter().flat_map(|x| [x[0], x[1]]));
    let wp = w * pv;
    let e = gap_terms(s);
    (0..m)
        .map(|a| {
            [
                s.ufree[a][0] + wp[2 * a],
                s.ufree[a][1] + wp[2 * a + 1] + e[a],
            ]
        })
        .collect()
}

/// ‖P − proj_K(P − ρ Û)‖ / ‖P‖ with the independent W.
fn independent_law_residual(s: &Synthetic, w: &DMatrix<f64>, p: &[[f64; 2]]) -> f64 {
    let u = formal_velocities(s, w, p);
    let (mut r2, mut p2) = (0.0, 0.0);
    for a in 0..p.len() {
        let rho = 1.0 / w[(2 * a + 1, 2 * a + 1)];
        let r = natural_map_residual(p[a], u[a], s.contacts[a].friction, rho);
        r2 += r[0] * r[0] + r[1] * r[1];
        p2 += p[a][0] * p[a][0] + p[a][1] * p[a][1];
    }
    (r2 / p2).sqrt()
}

fn max_abs(p: &[[f64; 2]]) -> f64 {
    p.iter()
        .flat_map(|x| [x[0].abs(), x[1].abs()])
        .fold(0.0, f64::max)
}

fn max_diff(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| [(x[0] - y[0]).abs(), (x[1] - y[1]).abs()])
        .fold(0.0, f64::max)
}

fn solve_condensed(
    s: &Synthetic,
    params: NlgsParams,
    p0: &[[f64; 2]],
) -> (Vec<[f64; 2]>, grancd_core::solver::NlgsReport) {
    let mut p = p0.to_vec();
    let mut solver = NlgsSolver::new(params).unwrap();
    let rep = solver.solve(&s.problem(), &mut p).unwrap();
    (p, rep)
}

fn tight(params: NlgsParams) -> NlgsParams {
    NlgsParams {
        tol: 1e-11,
        max_sweeps: 200_000,
        ..params
    }
}

#[test]
fn delassus_assembly_matches_independent_h_g_ht() {
    let s = synthetic(11, 4, 14, 6, 0.3, 0.7);
    let w = assemble_delassus(&s.problem()).unwrap();
    let wr = dense_w(&s);
    let err = (&w - &wr).abs().max();
    println!(
        "|W - H G H^T|_max = {err:.2e} (|W|_max = {:.2e})",
        wr.abs().max()
    );
    assert!(err <= 1e-13 * wr.abs().max());
}

/// docs/verification.md#contact-solver: identical iterates after k sweeps for the same order and
/// parameters.
#[test]
fn condensed_and_stored_delassus_iterates_agree() {
    let variants: Vec<(&str, NlgsParams)> = vec![
        (
            "plain forward",
            NlgsParams {
                shuffle: false,
                direction: SweepDirection::Forward,
                ..NlgsParams::plain()
            },
        ),
        ("plain shuffled alternating", NlgsParams::plain()),
        (
            "shuffled backward, relaxation 0.8",
            NlgsParams {
                direction: SweepDirection::Backward,
                relaxation: 0.8,
                seed: 99,
                ..NlgsParams::plain()
            },
        ),
        (
            "coloured order",
            NlgsParams {
                parallel: true,
                ..NlgsParams::plain()
            },
        ),
    ];
    let mut worst = 0.0f64;
    for seed in 1..=4u64 {
        let s = synthetic(seed, 5, 24, 8, 0.4, 0.6);
        let mut rng = SplitMix64::new(seed + 1000);
        let warm: Vec<[f64; 2]> = (0..s.contacts.len())
            .map(|_| [rng.uniform(-0.1, 0.1), rng.uniform(0.0, 0.3)])
            .collect();
        for (name, base) in &variants {
            for start in [vec![[0.0, 0.0]; s.contacts.len()], warm.clone()] {
                for k in [1usize, 3, 10] {
                    let params = NlgsParams {
                        tol: 0.0,
                        max_sweeps: k,
                        check_every: 2,
                        ..base.clone()
                    };
                    let (pc, rc) = solve_condensed(&s, params.clone(), &start);
                    let mut pd = start.clone();
                    let rd = DelassusSolver::new(params)
                        .unwrap()
                        .solve(&s.problem(), &mut pd)
                        .unwrap();
                    assert_eq!(rc.sweeps, k);
                    assert_eq!(rd.sweeps, k);
                    assert!(!rc.converged && !rd.converged);
                    let scale = max_abs(&pd);
                    assert!(scale > 0.0);
                    let d = max_diff(&pc, &pd) / scale;
                    worst = worst.max(d);
                    assert!(d <= 1e-12, "{name}, seed {seed}, k = {k}: rel. diff {d:e}");
                    assert_eq!(rc.local_solves, rd.local_solves);
                }
            }
        }
    }
    println!("condensed vs stored Delassus: worst relative iterate difference {worst:.2e}");
}

/// Exact solution of the frictionless problem: LCP (q + W_nn x ≥ 0, x ≥ 0, ⊥) by enumerating
/// active sets (W_nn SPD, so exactly one set passes).
fn exact_lcp(w_nn: &DMatrix<f64>, q: &DVector<f64>) -> DVector<f64> {
    let m = q.len();
    assert!(m <= 12);
    let mut best: Option<(f64, DVector<f64>)> = None;
    for mask in 0u32..(1 << m) {
        let act: Vec<usize> = (0..m).filter(|i| mask & (1 << i) != 0).collect();
        let mut x = DVector::zeros(m);
        if !act.is_empty() {
            let a = DMatrix::from_fn(act.len(), act.len(), |i, j| w_nn[(act[i], act[j])]);
            let b = DVector::from_iterator(act.len(), act.iter().map(|&i| -q[i]));
            let Some(ch) = a.cholesky() else { continue };
            let xs = ch.solve(&b);
            for (k, &i) in act.iter().enumerate() {
                x[i] = xs[k];
            }
        }
        let y = q + w_nn * &x;
        let scale = q.abs().max() + (w_nn.abs() * x.abs()).max();
        let viol = (0..m)
            .map(|i| (-x[i]).max(0.0).max((-y[i]).max(0.0)) / scale)
            .fold(0.0, f64::max);
        if best.as_ref().is_none_or(|b| viol < b.0) {
            best = Some((viol, x));
        }
    }
    let (viol, x) = best.unwrap();
    assert!(viol < 1e-12, "no consistent active set ({viol:e})");
    x
}

/// docs/verification.md#contact-solver: μ = 0, NLGS = exact LCP solution to 1e-8 relative.
#[test]
fn frictionless_nlgs_equals_exact_lcp() {
    let mut worst = 0.0f64;
    for seed in 0..6u64 {
        let s = synthetic(100 + seed, 3, 6, 4, 0.0, 0.7);
        let m = s.contacts.len();
        assert!(m <= 10);
        let w = dense_w(&s);
        let e = gap_terms(&s);
        let w_nn = DMatrix::from_fn(m, m, |i, j| w[(2 * i + 1, 2 * j + 1)]);
        let q = DVector::from_iterator(m, (0..m).map(|a| s.ufree[a][1] + e[a]));
        let x = exact_lcp(&w_nn, &q);
        let scale = x.abs().max();
        assert!(scale > 0.0 && x.iter().filter(|v| **v > 0.0).count() >= 2);
        for params in [NlgsParams::plain(), NlgsParams::default()] {
            let (p, rep) = solve_condensed(&s, tight(params), &vec![[0.0, 0.0]; m]);
            assert!(rep.converged, "seed {seed}: {rep:?}");
            for a in 0..m {
                assert_eq!(p[a][0], 0.0);
                let d = (p[a][1] - x[a]).abs() / scale;
                worst = worst.max(d);
                assert!(
                    d <= 1e-8,
                    "seed {seed} contact {a}: {} vs {} ({d:e})",
                    p[a][1],
                    x[a]
                );
            }
        }
    }
    println!("frictionless NLGS vs exact LCP: worst relative difference {worst:.2e}");
}

/// Converged frictional NLGS satisfies the Signorini–Coulomb law at every contact.
#[test]
fn frictional_nlgs_satisfies_coulomb_law() {
    for (seed, mu) in [(7u64, 0.2), (8, 0.5), (9, 0.8), (10, 0.3)] {
        let s = synthetic(seed, 5, 20, 8, mu, 0.6);
        let m = s.contacts.len();
        let w = dense_w(&s);
        for params in [NlgsParams::plain(), NlgsParams::default()] {
            let (p, rep) = solve_condensed(&s, tight(params), &vec![[0.0, 0.0]; m]);
            assert!(rep.converged, "seed {seed}: {rep:?}");
            let indep = independent_law_residual(&s, &w, &p);
            println!(
                "mu = {mu}: {} sweeps, law residual {:.2e} (independent {indep:.2e}), \
                 open/stick/slide = {}/{}/{}",
                rep.sweeps, rep.law_residual, rep.n_open, rep.n_stick, rep.n_slide
            );
            assert!(rep.law_residual < 1e-8 && indep < 1e-8);
            assert!((rep.law_residual - indep).abs() <= 1e-6 * indep + 1e-13);
            // per-contact law with the independent W
            let u = formal_velocities(&s, &w, &p);
            let pscale = max_abs(&p);
            for a in 0..m {
                let wa = Matrix2::new(
                    w[(2 * a, 2 * a)],
                    w[(2 * a, 2 * a + 1)],
                    w[(2 * a + 1, 2 * a)],
                    w[(2 * a + 1, 2 * a + 1)],
                );
                let u0 = [
                    u[a][0] - (wa[(0, 0)] * p[a][0] + wa[(0, 1)] * p[a][1]),
                    u[a][1] - (wa[(1, 0)] * p[a][0] + wa[(1, 1)] * p[a][1]),
                ];
                // relative to the global impulse scale: contacts with tiny P are judged on velocity
                let pa = if max_abs(&p[a..a + 1]) < 1e-6 * pscale {
                    [0.0, 0.0]
                } else {
                    p[a]
                };
                check_law(&wa, u0, s.contacts[a].friction, pa, None, 1e-7)
                    .unwrap_or_else(|e| panic!("seed {seed} contact {a}: {e}"));
            }
        }
    }
}

/// One strongly coupled pair: neighbouring candidate nodes against neighbouring segments of a
/// ring-spring body, both bodies held by walls.
fn coupled_pair(mu: f64) -> Synthetic {
    let g = vec![ring_compliance(50.0, 0.05), ring_compliance(50.0, 0.05)];
    let mut contacts = Vec::new();
    // normal close to +y (body 1 above body 0), tilted so that normal and tangential couple
    let (n, t) = frame(std::f64::consts::FRAC_PI_2 + 0.3);
    for k in 0..5 {
        contacts.push(Contact {
            candidate: 1,
            node: k,
            antagonist: Antagonist::Particle {
                particle: 0,
                seg_start: 6 - k,
                seg_end: (7 - k) % NB,
                xi: 0.3 + 0.05 * k as f64,
            },
            normal: n,
            tangent: t,
            gap: -1e-5 * k as f64,
            friction: mu,
            second: false,
        });
    }
    // walls: body 0 on the floor, body 1 under the lid
    for (body, node, wall, ang) in [
        (0, 2, 0, 0.5),
        (0, 3, 0, 0.5),
        (1, 6, 1, 1.5),
        (1, 7, 1, 1.5),
    ] {
        let (n, t) = frame(ang * std::f64::consts::PI);
        contacts.push(Contact {
            candidate: body,
            node,
            antagonist: Antagonist::Wall {
                wall,
                wall_velocity: [0.0, 0.0],
            },
            normal: n,
            tangent: t,
            gap: 0.0,
            friction: 0.0,
            second: false,
        });
    }
    let mut ufree = vec![[0.2, -1.0]; 5];
    ufree.extend([[0.0, -0.5], [0.0, -0.5], [0.0, -0.5], [0.0, -0.5]]);
    Synthetic {
        contacts,
        g,
        ufree,
        h: 1e-2,
    }
}

/// Pair-block and plain NLGS converge to the same solution (1e-8).
#[test]
fn pair_block_and_plain_agree_on_strongly_coupled_pair() {
    for mu in [0.0, 0.3] {
        let s = coupled_pair(mu);
        let m = s.contacts.len();
        let w = dense_w(&s);
        // coupling strength: off-diagonal normal entries relative to the diagonal
        let c01 = w[(1, 3)] / (w[(1, 1)] * w[(3, 3)]).sqrt();
        let zero = vec![[0.0, 0.0]; m];
        let plain = NlgsParams {
            tol: 1e-12,
            max_sweeps: 500_000,
            shuffle: false,
            ..NlgsParams::plain()
        };
        let block = NlgsParams {
            variant: NlgsVariant::PairBlock,
            max_inner_sweeps: 50,
            inner_tol_factor: 0.1,
            ..plain.clone()
        };
        let (pp, rp) = solve_condensed(&s, plain, &zero);
        let (pb, rb) = solve_condensed(&s, block, &zero);
        assert!(rp.converged && rb.converged, "{rp:?} {rb:?}");
        let d = max_diff(&pp, &pb) / max_abs(&pp);
        println!(
            "mu = {mu}: normal coupling W_12/sqrt(W_11 W_22) = {c01:.3}; plain {} sweeps, \
             pair-block {} sweeps ({} local solves vs {}); rel. diff {d:.2e}; law residuals \
             {:.1e} / {:.1e}",
            rp.sweeps,
            rb.sweeps,
            rp.local_solves,
            rb.local_solves,
            rp.law_residual,
            rb.law_residual
        );
        assert!(c01 > 0.5, "pair not strongly coupled: {c01}");
        assert!(d <= 1e-8, "pair-block vs plain: {d:e}");
        assert!(rb.sweeps < rp.sweeps);
        assert!(independent_law_residual(&s, &w, &pb) < 1e-8);
    }
}

/// Counters are consistent with the tolerance and with each other; errors name the contact.
#[test]
fn report_counters_are_consistent() {
    let s = synthetic(21, 5, 20, 8, 0.3, 0.6);
    let m = s.contacts.len();
    let w = dense_w(&s);
    for norm in [
        ConvergenceNorm::Quad,
        ConvergenceNorm::Maxm,
        ConvergenceNorm::QuadMaxm16,
    ] {
        let params = NlgsParams {
            tol: 1e-6,
            check_every: 7,
            norm,
            ..NlgsParams::plain()
        };
        let (p, rep) = solve_condensed(&s, params, &vec![[0.0, 0.0]; m]);
        assert!(rep.converged);
        assert!(rep.norms.satisfied(norm));
        assert!(rep.norms.mean_dvor.abs() < 1.0);
        match norm {
            ConvergenceNorm::Quad => assert!(rep.norms.quad_dv < 1.0 && rep.norms.quad_dvr < 1.0),
            ConvergenceNorm::Maxm => assert!(rep.norms.maxm_dv < 1.0 && rep.norms.maxm_dvr < 1.0),
            ConvergenceNorm::QuadMaxm16 => {
                assert!(rep.norms.quad_dv < 1.0 && rep.norms.maxm_dv < 16.666)
            }
        }
        assert_eq!(rep.sweeps % 7, 0);
        assert_eq!(rep.checks, rep.sweeps / 7);
        assert_eq!(rep.local_solves, (rep.sweeps * m) as u64);
        assert_eq!(rep.n_open + rep.n_stick + rep.n_slide, m);
        assert_eq!(rep.n_contacts, m);
        let indep = independent_law_residual(&s, &w, &p);
        assert!((rep.law_residual - indep).abs() <= 1e-6 * indep + 1e-13);
        assert!(rep.worst_contact.is_some() && rep.max_contact_residual > 0.0);
        assert!(rep.wall_time > 0.0);
        println!(
            "{norm:?}: {} sweeps, norms {:?}, law residual {:.2e}",
            rep.sweeps, rep.norms, rep.law_residual
        );
        // warm start from the converged impulses: converged at the first check
        let (_, rep2) = solve_condensed(
            &s,
            NlgsParams {
                tol: 1e-6,
                check_every: 7,
                norm,
                ..NlgsParams::plain()
            },
            &p,
        );
        assert!(rep2.converged && rep2.sweeps == 7, "{rep2:?}");
    }
    // a tighter tolerance needs more sweeps and gives a smaller law residual
    let loose = solve_condensed(
        &s,
        NlgsParams {
            tol: 1e-4,
            ..NlgsParams::plain()
        },
        &vec![[0.0, 0.0]; m],
    )
    .1;
    let strict = solve_condensed(
        &s,
        NlgsParams {
            tol: 1e-9,
            ..NlgsParams::plain()
        },
        &vec![[0.0, 0.0]; m],
    )
    .1;
    assert!(loose.converged && strict.converged);
    assert!(strict.sweeps > loose.sweeps && strict.law_residual < loose.law_residual);
    // not converged: flag, sweeps = max, error names the worst contact
    let (_, rep) = solve_condensed(
        &s,
        NlgsParams {
            tol: 1e-12,
            max_sweeps: 3,
            ..NlgsParams::plain()
        },
        &vec![[0.0, 0.0]; m],
    );
    assert!(!rep.converged && rep.sweeps == 3 && rep.checks == 1);
    let worst = rep.worst_contact.unwrap();
    let err = rep.clone().into_result(&s.contacts).unwrap_err();
    match &err {
        GrancdError::ContactNotConverged {
            sweeps,
            contact,
            residual,
            ..
        } => {
            assert_eq!(*sweeps, 3);
            assert_eq!(*residual, rep.law_residual);
            let c = &s.contacts[worst];
            let text = contact.as_ref().unwrap();
            assert!(text.contains(&format!(
                "candidate particle {} node {}",
                c.candidate, c.node
            )));
        }
        e => panic!("unexpected error {e:?}"),
    }
    assert!(!err.is_input_error());
    println!("{err}");
}

/// R_p, c_p = G_p R_p and the local velocities after a solve agree with independent products.
#[test]
fn boundary_impulses_and_corrections() {
    let s = synthetic(31, 4, 16, 6, 0.3, 0.6);
    let m = s.contacts.len();
    let (p, _) = solve_condensed(&s, tight(NlgsParams::plain()), &vec![[0.0, 0.0]; m]);
    let sizes: Vec<usize> = s.g.iter().map(|g| g.nrows()).collect();
    let r = boundary_impulses(&s.contacts, &p, &sizes).unwrap();
    // independent: scatter_impulse of the contact records
    let mut r2: Vec<Vec<f64>> = sizes.iter().map(|&n| vec![0.0; n]).collect();
    for (c, pa) in s.contacts.iter().zip(&p) {
        let mut rc = r2[c.candidate].clone();
        let mut ra = c
            .antagonist_particle()
            .map(|q| r2[q].clone())
            .unwrap_or_default();
        c.scatter_impulse(*pa, &mut rc, &mut ra);
        r2[c.candidate] = rc;
        if let Some(q) = c.antagonist_particle() {
            r2[q] = ra;
        }
    }
    for (a, b) in r.iter().zip(&r2) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= 1e-14);
        }
    }
    let c = boundary_velocity_corrections(&s.g, &r).unwrap();
    let mut solver = NlgsSolver::new(tight(NlgsParams::plain())).unwrap();
    let mut p2 = vec![[0.0, 0.0]; m];
    solver.solve(&s.problem(), &mut p2).unwrap();
    let cmax = c.iter().flatten().fold(0.0f64, |a, x| a.max(x.abs()));
    // the solver keeps c_p on the DOFs of the boundary nodes some contact touches, zero elsewhere
    let mut active: Vec<Vec<bool>> = sizes.iter().map(|&n| vec![false; n]).collect();
    for ct in &s.contacts {
        active[ct.candidate][2 * ct.node] = true;
        if let Antagonist::Particle {
            particle,
            seg_start,
            seg_end,
            xi,
        } = ct.antagonist
        {
            for (k, w) in [(seg_start, 1.0 - xi), (seg_end, xi)] {
                if w != 0.0 {
                    active[particle][2 * k] = true;
                }
            }
        }
    }
    let mut n_active = 0;
    for ((cp, cs), act) in c.iter().zip(solver.boundary_corrections()).zip(&active) {
        assert_eq!(cs.len(), cp.len());
        for (i, (x, y)) in cp.iter().zip(&cs).enumerate() {
            if act[i - i % 2] {
                n_active += 1;
                assert!((x - y).abs() <= 1e-12 * cmax, "{x} vs {y}");
            } else {
                assert_eq!(*y, 0.0, "inactive DOF {i}");
            }
        }
    }
    assert!(n_active >= 2 * m, "{n_active} active DOFs for {m} contacts");
    // statuses in problem order: open contacts carry no impulse, sliding ones sit on the cone
    let st = solver.statuses();
    assert_eq!(st.len(), m);
    assert_eq!(
        solver.first_fallback(),
        st.iter().position(|x| *x == LocalStatus::Fallback)
    );
    for a in 0..m {
        let mu = s.contacts[a].friction;
        match st[a] {
            LocalStatus::Open => assert_eq!(p2[a], [0.0, 0.0]),
            LocalStatus::SlideForward => assert_eq!(p2[a][0], -mu * p2[a][1]),
            LocalStatus::SlideBackward => assert_eq!(p2[a][0], mu * p2[a][1]),
            LocalStatus::Stick => assert!(p2[a][0].abs() <= mu * p2[a][1]),
            LocalStatus::Fallback => panic!("fallback"),
        }
    }
    assert!(solver.set_tolerance(-1.0).is_err());
    solver.set_tolerance(1e-3).unwrap();
    assert_eq!(solver.params().tol, 1e-3);
    // U = U_free + H c equals U_free + W P with the independent W
    let w = dense_w(&s);
    let uf = formal_velocities(&s, &w, &p2);
    let e = gap_terms(&s);
    let u = solver.local_velocities();
    for a in 0..m {
        assert!((u[a][0] - uf[a][0]).abs() <= 1e-12 * (1.0 + uf[a][0].abs()));
        assert!((u[a][1] + e[a] - uf[a][1]).abs() <= 1e-12 * (1.0 + uf[a][1].abs()));
    }
}

/// docs/verification.md#contact-solver: colour-parallel NLGS gives bit-identical results for 1, 2,
/// 4 threads.
#[test]
fn colour_parallel_is_bit_identical_for_1_2_4_threads() {
    let s = synthetic(41, 80, 200, 50, 0.3, 0.6);
    let m = s.contacts.len();
    for variant in [NlgsVariant::Plain, NlgsVariant::default()] {
        let params = NlgsParams {
            tol: 1e-8,
            max_sweeps: 5000,
            variant,
            parallel: true,
            ..Default::default()
        };
        let mut results = Vec::new();
        for threads in [1usize, 2, 4] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let (p, rep) =
                pool.install(|| solve_condensed(&s, params.clone(), &vec![[0.0, 0.0]; m]));
            results.push((threads, p, rep));
        }
        let (_, p1, r1) = &results[0];
        println!(
            "{variant:?}: {} pairs, {} colours, {} sweeps, converged {}, law residual {:.2e}",
            r1.n_pairs, r1.n_colours, r1.sweeps, r1.converged, r1.law_residual
        );
        assert!(r1.converged && r1.law_residual < 1e-7);
        // on average at least 8 pairs per colour: the rayon path is exercised
        assert!(r1.n_colours > 1 && r1.n_pairs >= 8 * r1.n_colours);
        for (threads, p, rep) in &results[1..] {
            for (a, b) in p1.iter().zip(p) {
                assert_eq!(a[0].to_bits(), b[0].to_bits(), "{threads} threads");
                assert_eq!(a[1].to_bits(), b[1].to_bits(), "{threads} threads");
            }
            assert_eq!(rep.sweeps, r1.sweeps);
            assert_eq!(rep.norms, r1.norms);
            assert_eq!(rep.law_residual.to_bits(), r1.law_residual.to_bits());
        }
    }
}

fn assert_bits_equal(a: &[[f64; 2]], b: &[[f64; 2]], what: &str) {
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x[0].to_bits(), y[0].to_bits(), "{what}");
        assert_eq!(x[1].to_bits(), y[1].to_bits(), "{what}");
    }
}

/// `solve_updated` (solver form kept, only the `W` of changed compliances recomputed) gives
/// bit for bit what a full rebuild gives, in a Newton-like sequence: new free velocities, a few
/// new compliances, warm start from the previous iteration.
#[test]
fn solve_updated_is_bit_identical_to_a_full_rebuild() {
    let s = synthetic(41, 80, 200, 50, 0.3, 0.6);
    let m = s.contacts.len();
    let mut rng = SplitMix64::new(77);
    for variant in [NlgsVariant::Plain, NlgsVariant::default()] {
        for parallel in [false, true] {
            let params = NlgsParams {
                variant,
                parallel,
                ..Default::default()
            };
            let mut updated = NlgsSolver::new(params.clone()).unwrap();
            let mut p = vec![[0.0, 0.0]; m];
            updated.solve(&s.problem(), &mut p).unwrap();
            assert!(updated.last_solve_rebuilt());
            let mut g = s.g.clone();
            let mut ufree = s.ufree.clone();
            for iteration in 0..3 {
                // a Newton iteration: all free velocities move, a few compliances are refreshed
                let mut changed = vec![false; g.len()];
                for _ in 0..3 {
                    let q = rng.below(g.len());
                    changed[q] = true;
                    g[q] *= rng.uniform(0.9, 1.1);
                }
                for u in &mut ufree {
                    u[0] += rng.uniform(-1e-3, 1e-3);
                    u[1] += rng.uniform(-1e-3, 1e-3);
                }
                let problem = ContactProblem::new(&s.contacts, &g, &ufree, s.h);
                let mut pu = p.clone();
                let ru = updated.solve_updated(&problem, &mut pu, &changed).unwrap();
                assert!(!updated.last_solve_rebuilt());
                let mut pf = p.clone();
                let rf = NlgsSolver::new(params.clone())
                    .unwrap()
                    .solve(&problem, &mut pf)
                    .unwrap();
                let what = format!("{variant:?}, parallel {parallel}, iteration {iteration}");
                assert!(ru.converged, "{what}");
                assert_bits_equal(&pu, &pf, &what);
                assert_eq!((ru.sweeps, ru.norms), (rf.sweeps, rf.norms), "{what}");
                assert_eq!(ru.law_residual.to_bits(), rf.law_residual.to_bits());
                assert_eq!(updated.local_velocities(), {
                    let mut f = NlgsSolver::new(params.clone()).unwrap();
                    let mut pf2 = p.clone();
                    f.solve(&problem, &mut pf2).unwrap();
                    f.local_velocities()
                });
                p = pu;
            }
            // a different contact set (one frame turned) is detected and rebuilt
            let mut contacts = s.contacts.clone();
            let (n, t) = (contacts[5].normal, contacts[5].tangent);
            contacts[5].normal = t;
            contacts[5].tangent = [-n[0], -n[1]];
            let problem = ContactProblem::new(&contacts, &g, &ufree, s.h);
            let mut pu = p.clone();
            updated
                .solve_updated(&problem, &mut pu, &vec![false; g.len()])
                .unwrap();
            assert!(updated.last_solve_rebuilt());
            let mut pf = p.clone();
            NlgsSolver::new(params.clone())
                .unwrap()
                .solve(&problem, &mut pf)
                .unwrap();
            assert_bits_equal(&pu, &pf, "rebuilt after a contact change");
            // prepare, then an update without changes
            updated.prepare(&s.problem()).unwrap();
            let mut pu = vec![[0.0, 0.0]; m];
            updated
                .solve_updated(&s.problem(), &mut pu, &vec![false; s.g.len()])
                .unwrap();
            assert!(!updated.last_solve_rebuilt());
            let (pf, _) = solve_condensed(&s, params.clone(), &vec![[0.0, 0.0]; m]);
            assert_bits_equal(&pu, &pf, "after prepare");
            // one flag per particle
            assert!(updated
                .solve_updated(&s.problem(), &mut pu, &[true])
                .unwrap_err()
                .is_input_error());
        }
    }
}

#[test]
fn gap_laws() {
    let s = synthetic(51, 2, 2, 2, 0.0, 1.0);
    let c = Contact {
        gap: -2e-4,
        ..s.contacts[0]
    };
    let pb = s.problem();
    assert!((pb.gap_velocity(&c) - (-2e-4 / s.h)).abs() < 1e-18);
    let iqs = pb.with_law(ContactLaw::Iqs);
    assert_eq!(iqs.gap_velocity(&c), 0.0);
    let c2 = Contact { gap: 3e-4, ..c };
    assert!((iqs.gap_velocity(&c2) - 3e-4 / s.h).abs() < 1e-18);
    assert!((pb.with_gap_scale(2.0).gap_velocity(&c2) - 6e-4 / s.h).abs() < 1e-18);
}

#[test]
fn invalid_input_is_an_error_not_a_panic() {
    let s = synthetic(61, 3, 6, 2, 0.3, 0.6);
    let m = s.contacts.len();
    let mut solver = NlgsSolver::new(NlgsParams::default()).unwrap();
    // wrong number of impulses
    let mut p = vec![[0.0, 0.0]; m - 1];
    assert!(matches!(
        solver.solve(&s.problem(), &mut p),
        Err(GrancdError::InvalidInput(_))
    ));
    // wrong number of free velocities
    let mut p = vec![[0.0, 0.0]; m];
    let pb = ContactProblem::new(&s.contacts, &s.g, &s.ufree[1..], s.h);
    assert!(solver.solve(&pb, &mut p).is_err());
    // node out of range
    let mut bad = s.contacts.clone();
    bad[0].node = NB;
    let pb = ContactProblem::new(&bad, &s.g, &s.ufree, s.h);
    assert!(matches!(
        solver.solve(&pb, &mut p),
        Err(GrancdError::InvalidInput(_))
    ));
    // unknown particle
    let mut bad = s.contacts.clone();
    bad[0].candidate = 17;
    let pb = ContactProblem::new(&bad, &s.g, &s.ufree, s.h);
    assert!(solver.solve(&pb, &mut p).is_err());
    // non-finite data, negative friction, bad h
    let mut bad = s.contacts.clone();
    bad[1].gap = f64::NAN;
    assert!(solver
        .solve(&ContactProblem::new(&bad, &s.g, &s.ufree, s.h), &mut p)
        .is_err());
    let mut bad = s.contacts.clone();
    bad[1].friction = -0.1;
    assert!(solver
        .solve(&ContactProblem::new(&bad, &s.g, &s.ufree, s.h), &mut p)
        .is_err());
    assert!(solver
        .solve(
            &ContactProblem::new(&s.contacts, &s.g, &s.ufree, 0.0),
            &mut p
        )
        .is_err());
    let mut pnan = vec![[0.0, 0.0]; m];
    pnan[0][1] = f64::INFINITY;
    assert!(solver.solve(&s.problem(), &mut pnan).is_err());
    // a compliance that is not positive on the contact node
    let mut g = s.g.clone();
    g[s.contacts[0].candidate].fill(0.0);
    if let Some(q) = s.contacts[0].antagonist_particle() {
        g[q].fill(0.0);
    }
    assert!(solver
        .solve(&ContactProblem::new(&s.contacts, &g, &s.ufree, s.h), &mut p)
        .is_err());
    // parameters
    for bad in [
        NlgsParams {
            tol: -1.0,
            ..Default::default()
        },
        NlgsParams {
            max_sweeps: 0,
            ..Default::default()
        },
        NlgsParams {
            check_every: 0,
            ..Default::default()
        },
        NlgsParams {
            relaxation: 2.0,
            ..Default::default()
        },
        NlgsParams {
            variant: NlgsVariant::PairBlock,
            max_inner_sweeps: 0,
            ..Default::default()
        },
    ] {
        assert!(NlgsSolver::new(bad).unwrap_err().is_input_error());
    }
    assert!(DelassusSolver::new(NlgsParams::default()).is_err());
    // no contacts at all
    let mut empty: Vec<[f64; 2]> = Vec::new();
    let rep = solver
        .solve(&ContactProblem::new(&[], &s.g, &[], s.h), &mut empty)
        .unwrap();
    assert!(rep.converged && rep.sweeps == 0 && rep.law_residual == 0.0);
}

/// A local compliance W_nn ≤ 0 comes from a state whose boundary compliance is not positive
/// definite, not from bad input: a solver error that the integrator retries with a smaller step.
#[test]
fn non_positive_local_compliance_is_a_solver_error() {
    let mut s = synthetic(31, 4, 16, 6, 0.3, 0.6);
    for g in &mut s.g {
        *g = -g.clone();
    }
    let mut solver = NlgsSolver::new(NlgsParams::plain()).unwrap();
    let mut p = vec![[0.0, 0.0]; s.contacts.len()];
    let err = solver.solve(&s.problem(), &mut p).unwrap_err();
    assert!(
        matches!(err, GrancdError::CompliancePoorlyConditioned { w_nn, .. } if w_nn < 0.0),
        "{err}"
    );
    assert!(!err.is_input_error());
    assert!(err.to_string().contains("candidate particle"), "{err}");
}
