//! Exact 2×2 Signorini–Coulomb solver for one contact with the others frozen
//! (docs/method.md#contact-law), the projection onto the Coulomb cone and the natural-map residual
//! of the law.
//!
//! Local vectors are ordered `(t, n)`. Given the local compliance `W = [[W_tt, W_tn], [W_nt, W_nn]]`
//! and the formal free velocity `Ũ⁰` (the free local velocity plus the velocities produced by all
//! other contacts, with the gap term `e` already added to the normal component), find `P` with
//! `Ũ = Ũ⁰ + W P` and
//! - Signorini: `P_n ≥ 0`, `Ũ_n ≥ 0`, `P_n Ũ_n = 0`;
//! - Coulomb: `|P_t| ≤ μ P_n`; `|P_t| < μ P_n ⇒ U_t = 0`; `U_t ≠ 0 ⇒ P_t = −μ P_n sign(U_t)`.
//!
//! Why the branch enumeration is exhaustive (so that [`LocalStatus::Fallback`] signals round-off or
//! a non-positive-definite `W`, never a legitimate case): for `Ũ⁰_n < 0` the impulse cannot vanish,
//! so `Ũ_n = 0`, which fixes `P_n = (−Ũ⁰_n − W_nt P_t)/W_nn`. Substituting gives
//! `U_t = a + b P_t` with `b = W_tt − W_tn W_nt / W_nn > 0` for an SPD `W`, and the cone becomes an
//! interval for `P_t` (bounded below only if `μ W_nt < W_nn`, above only if `−μ W_nt < W_nn`).
//! A strongly monotone 1D variational inequality on an interval has exactly one solution: the
//! stick point, the lower end (forward slide, `P_t = −μ P_n`, needs `W_nn − μ W_nt > 0`) or the
//! upper end (backward slide, needs `W_nn + μ W_nt > 0`). For `Ũ⁰_n ≥ 0`, `P = 0` is a solution (the
//! only one when `μ |W_nt| < W_nn`; when `μ |W_nt| ≥ W_nn` a second, impacting solution can exist and
//! the open one is returned, as LMGC90 does).

use nalgebra::Matrix2;

/// Which branch of the law the local solution lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LocalStatus {
    /// `P = 0` (separating or grazing).
    Open,
    /// `U = 0` with `P` inside (or on the boundary of) the cone.
    Stick,
    /// `P_t = −μ P_n`, `U_t ≥ 0` (LMGC90 `slifw`).
    SlideForward,
    /// `P_t = +μ P_n`, `U_t ≤ 0` (LMGC90 `slibw`).
    SlideBackward,
    /// No branch was consistent (round-off on a degenerate case, or `W` not positive definite);
    /// the impulse comes from the projected fixed point and may be approximate.
    Fallback,
}

/// Result of [`solve_local`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalSolution {
    /// `(P_t, P_n)`.
    pub impulse: [f64; 2],
    pub status: LocalStatus,
}

/// Number of projected fixed-point iterations of the fallback (§4.6 step 4).
pub const FALLBACK_ITERATIONS: usize = 20;

/// Relative slack accepted on the sign condition of a sliding branch. Without it, a solution at
/// the stick/slide boundary can be rejected by every branch because of round-off.
const BRANCH_SLACK: f64 = 1e-13;

/// Local solves and fallbacks of a Gauss–Seidel run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct LocalCounts {
    pub solves: u64,
    pub fallbacks: u64,
}

impl LocalCounts {
    pub fn merge(&mut self, o: &LocalCounts) {
        self.solves += o.solves;
        self.fallbacks += o.fallbacks;
    }
}

/// One Gauss–Seidel update of a contact, shared by every NLGS variant so that they stay
/// update-for-update identical: solve locally from `u0`, count, record the status, relax.
/// Returns `(P_loc, P_new)`.
#[inline]
pub(crate) fn gs_update(
    w: &Matrix2<f64>,
    u0: [f64; 2],
    mu: f64,
    p_old: [f64; 2],
    omega: f64,
    status: &mut LocalStatus,
    counts: &mut LocalCounts,
) -> ([f64; 2], [f64; 2]) {
    let sol = solve_local(w, u0, mu);
    counts.solves += 1;
    if sol.status == LocalStatus::Fallback {
        counts.fallbacks += 1;
    }
    *status = sol.status;
    (
        sol.impulse,
        super::prepared::relax(p_old, sol.impulse, omega),
    )
}

/// Exact local solver (docs/method.md#contact-law). `w` is `[[W_tt, W_tn], [W_nt, W_nn]]`
/// (row-major as a `Matrix2`), `u0 = (Ũ⁰_t, Ũ⁰_n)` already includes the gap term on the normal
/// component, `mu ≥ 0`.
///
/// Never panics. Non-finite input, `W_nn ≤ 0` or `mu < 0` give `P = 0` with status
/// [`LocalStatus::Fallback`].
pub fn solve_local(w: &Matrix2<f64>, u0: [f64; 2], mu: f64) -> LocalSolution {
    let (wtt, wtn, wnt, wnn) = (w[(0, 0)], w[(0, 1)], w[(1, 0)], w[(1, 1)]);
    let [ut, un] = u0;
    let finite = wtt.is_finite()
        && wtn.is_finite()
        && wnt.is_finite()
        && wnn.is_finite()
        && ut.is_finite()
        && un.is_finite()
        && mu.is_finite();
    if !finite || wnn <= 0.0 || mu < 0.0 {
        return LocalSolution {
            impulse: [0.0, 0.0],
            status: LocalStatus::Fallback,
        };
    }
    // 1. No contact.
    if un >= 0.0 {
        return LocalSolution {
            impulse: [0.0, 0.0],
            status: LocalStatus::Open,
        };
    }
    // μ = 0: frictionless, P_t = 0, the normal equation decouples.
    if mu == 0.0 {
        let pn = -un / wnn;
        let vt = ut + wtn * pn;
        let status = if vt > 0.0 {
            LocalStatus::SlideForward
        } else if vt < 0.0 {
            LocalStatus::SlideBackward
        } else {
            LocalStatus::Stick
        };
        return LocalSolution {
            impulse: [0.0, pn],
            status,
        };
    }
    // 2. Stick trial P* = −W⁻¹ Ũ⁰.
    let det = wtt * wnn - wtn * wnt;
    if det > 0.0 {
        let pt = -(wnn * ut - wtn * un) / det;
        let pn = -(wtt * un - wnt * ut) / det;
        if pn > 0.0 && pt.abs() <= mu * pn {
            return LocalSolution {
                impulse: [pt, pn],
                status: LocalStatus::Stick,
            };
        }
    }
    // 3. Slide forward (s = +1, P_t = −μ P_n) then backward (s = −1, P_t = +μ P_n).
    for (s, status) in [
        (1.0, LocalStatus::SlideForward),
        (-1.0, LocalStatus::SlideBackward),
    ] {
        let d = wnn - s * mu * wnt;
        if d > 0.0 {
            let pn = -un / d;
            let pt = -s * mu * pn;
            let vt = ut + wtt * pt + wtn * pn;
            let scale = ut.abs() + (wtt * pt).abs() + (wtn * pn).abs();
            if s * vt >= -BRANCH_SLACK * scale {
                return LocalSolution {
                    impulse: [pt, pn],
                    status,
                };
            }
        }
    }
    // 4. Fallback: projected fixed point on the natural map.
    let start = if det > 0.0 {
        project_coulomb(
            [-(wnn * ut - wtn * un) / det, -(wtt * un - wnt * ut) / det],
            mu,
        )
    } else {
        [0.0, 0.0]
    };
    LocalSolution {
        impulse: projected_fixed_point(w, u0, mu, start, 1.0 / wnn, FALLBACK_ITERATIONS),
        status: LocalStatus::Fallback,
    }
}

/// Euclidean projection of `x = (x_t, x_n)` onto the Coulomb cone
/// `K = {P_n ≥ 0, |P_t| ≤ μ P_n}` (for `μ = 0`, the half-line `P_t = 0, P_n ≥ 0`).
pub fn project_coulomb(x: [f64; 2], mu: f64) -> [f64; 2] {
    let [xt, xn] = x;
    if xt.abs() <= mu * xn {
        return [xt, xn]; // inside K (includes μ = 0 with x_t = 0, x_n ≥ 0)
    }
    if mu * xt.abs() <= -xn {
        return [0.0, 0.0]; // in the polar cone
    }
    // onto the boundary ray d = (sign(x_t) μ, 1) / sqrt(1 + μ²)
    let st = if xt >= 0.0 { mu } else { -mu };
    let a = (st * xt + xn) / (1.0 + mu * mu);
    [st * a, a]
}

/// De Saxcé's modified velocity `Û = (U_t, U_n + μ |U_t|)`. The law holds iff `P ∈ K`,
/// `Û ∈ K*` and `P · Û = 0`, i.e. iff `P = proj_K(P − ρ Û)` for any `ρ > 0`.
pub fn de_saxce_velocity(u: [f64; 2], mu: f64) -> [f64; 2] {
    [u[0], u[1] + mu * u[0].abs()]
}

/// Natural-map residual of the local law: `r = P − proj_K(P − ρ Û)` with `Û` the De Saxcé modified
/// velocity of `u` (`u` = formal local velocity `Ũ = Ũ⁰ + W P`, gap term included). It vanishes
/// exactly on solutions of the Signorini–Coulomb law. (The modification `μ |U_t|` is what makes a
/// sliding contact, where `U_n = 0 ≠ U_t`, a zero of the map; without it the map characterises the
/// convexified law that separates sliding contacts.)
pub fn natural_map_residual(p: [f64; 2], u: [f64; 2], mu: f64, rho: f64) -> [f64; 2] {
    let uh = de_saxce_velocity(u, mu);
    let q = project_coulomb([p[0] - rho * uh[0], p[1] - rho * uh[1]], mu);
    [p[0] - q[0], p[1] - q[1]]
}

/// `iterations` steps of the projected fixed point `P ← proj_K(P − ρ (Û(W P + u0)))` from `start`.
/// Used by the fallback of [`solve_local`]; public for tests and diagnostics.
pub fn projected_fixed_point(
    w: &Matrix2<f64>,
    u0: [f64; 2],
    mu: f64,
    start: [f64; 2],
    rho: f64,
    iterations: usize,
) -> [f64; 2] {
    let mut p = start;
    for _ in 0..iterations {
        let u = [
            u0[0] + w[(0, 0)] * p[0] + w[(0, 1)] * p[1],
            u0[1] + w[(1, 0)] * p[0] + w[(1, 1)] * p[1],
        ];
        let r = natural_map_residual(p, u, mu, rho);
        p = [p[0] - r[0], p[1] - r[1]];
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    fn velocity(w: &Matrix2<f64>, u0: [f64; 2], p: [f64; 2]) -> [f64; 2] {
        [
            u0[0] + w[(0, 0)] * p[0] + w[(0, 1)] * p[1],
            u0[1] + w[(1, 0)] * p[0] + w[(1, 1)] * p[1],
        ]
    }

    #[test]
    fn open_stick_and_both_slides() {
        let w = Matrix2::new(2.0, 0.3, 0.3, 1.0);
        // separating
        let s = solve_local(&w, [1.0, 0.5], 0.5);
        assert_eq!(s.status, LocalStatus::Open);
        assert_eq!(s.impulse, [0.0, 0.0]);
        // purely normal impact: sticks
        let s = solve_local(&w, [0.0, -1.0], 0.5);
        assert_eq!(s.status, LocalStatus::Stick);
        let u = velocity(&w, [0.0, -1.0], s.impulse);
        assert!(u[0].abs() < 1e-15 && u[1].abs() < 1e-15);
        // strong tangential velocity forward: slides forward, P_t = -mu P_n, U_n = 0, U_t > 0
        let s = solve_local(&w, [10.0, -1.0], 0.5);
        assert_eq!(s.status, LocalStatus::SlideForward);
        let u = velocity(&w, [10.0, -1.0], s.impulse);
        assert!((s.impulse[0] + 0.5 * s.impulse[1]).abs() < 1e-15);
        assert!(u[1].abs() < 1e-14 && u[0] > 0.0);
        let s = solve_local(&w, [-10.0, -1.0], 0.5);
        assert_eq!(s.status, LocalStatus::SlideBackward);
        let u = velocity(&w, [-10.0, -1.0], s.impulse);
        assert!((s.impulse[0] - 0.5 * s.impulse[1]).abs() < 1e-15);
        assert!(u[1].abs() < 1e-14 && u[0] < 0.0);
    }

    #[test]
    fn frictionless_fast_path() {
        let w = Matrix2::new(2.0, 0.3, 0.3, 1.0);
        let s = solve_local(&w, [4.0, -2.0], 0.0);
        assert_eq!(s.impulse, [0.0, 2.0]);
        assert_eq!(s.status, LocalStatus::SlideForward);
    }

    #[test]
    fn projection_onto_cone() {
        let mu = 0.5;
        assert_eq!(project_coulomb([0.1, 1.0], mu), [0.1, 1.0]);
        assert_eq!(project_coulomb([0.1, -1.0], mu), [0.0, 0.0]);
        let p = project_coulomb([2.0, 1.0], mu);
        assert!((p[0] - mu * p[1]).abs() < 1e-15);
        // the residual x - proj(x) is orthogonal to proj(x)
        let r = [2.0 - p[0], 1.0 - p[1]];
        assert!((r[0] * p[0] + r[1] * p[1]).abs() < 1e-15);
        assert_eq!(project_coulomb([3.0, 2.0], 0.0), [0.0, 2.0]);
        assert_eq!(project_coulomb([3.0, -2.0], 0.0), [0.0, 0.0]);
    }

    #[test]
    fn bad_input_does_not_panic() {
        let w = Matrix2::new(1.0, 0.0, 0.0, 0.0);
        assert_eq!(
            solve_local(&w, [0.0, -1.0], 0.3).status,
            LocalStatus::Fallback
        );
        let w = Matrix2::new(1.0, 0.0, 0.0, 1.0);
        assert_eq!(
            solve_local(&w, [f64::NAN, -1.0], 0.3).status,
            LocalStatus::Fallback
        );
    }

    #[test]
    fn fixed_point_converges_to_exact_solution() {
        let w = Matrix2::new(2.0, 0.3, 0.3, 1.0);
        for u0 in [[0.3, -1.0], [5.0, -1.0], [-5.0, -1.0]] {
            let exact = solve_local(&w, u0, 0.4).impulse;
            let fp = projected_fixed_point(&w, u0, 0.4, [0.0, 0.0], 0.5, 400);
            assert!((fp[0] - exact[0]).abs() < 1e-12 && (fp[1] - exact[1]).abs() < 1e-12);
        }
    }
}
