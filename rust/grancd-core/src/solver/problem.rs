//! The contact problem handed to the solvers, and the conversions between local impulses and
//! per-particle boundary vectors that the integrator needs (`R_p = Σ_α H_αpᵀ P_α`, `c_p = G_p R_p`).

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::contact::{Antagonist, Contact};
use crate::error::{GrancdError, Result};
use crate::simd::wide_dispatch;

/// Velocity-level interaction law (docs/method.md#contact-law): how the gap enters the formal
/// normal velocity `Ũ_n = U_n + e`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ContactLaw {
    /// GAP_SGR_CLB (default, LMGC90's choice for deformable bodies): `e = gap_scale · g / h`.
    #[default]
    GapSgr,
    /// IQS_CLB: `e = gap_scale · max(0, g) / h` (no push-back of an existing penetration).
    Iqs,
}

/// A view of one contact problem: the frozen contact set with its frames and gaps, the boundary
/// compliance of every particle, and the free local velocities.
///
/// Conventions (see [`crate::contact`]): boundary node `k` of a particle owns boundary DOFs
/// `2k, 2k + 1`; `compliance[p]` is `G_p`, the dense symmetric positive definite boundary block of
/// `A_p⁻¹` (`2 n_b × 2 n_b`); walls are rigid and contribute no compliance. Particles without
/// contacts may have an empty (0 × 0) compliance.
#[derive(Debug, Clone, Copy)]
pub struct ContactProblem<'a> {
    pub contacts: &'a [Contact],
    /// `G_p`, indexed by particle.
    pub compliance: &'a [DMatrix<f64>],
    /// Free local velocity `U_free,α = H_α v_free` per contact, ordered `(t, n)`, including the
    /// wall-velocity term for wall contacts. Does not include the gap term.
    pub free_velocity: &'a [[f64; 2]],
    /// Time step `h > 0`.
    pub h: f64,
    pub law: ContactLaw,
    /// Multiplier of the gap term (1 = LMGC90; `1/θ` removes a penetration in one step, §4.5).
    pub gap_scale: f64,
    /// Optional stamp per particle that changes whenever `compliance[p]` is rewritten (and only
    /// then, for the lifetime of one solver): a rebuild of the solver form keeps the parts it
    /// derived from an unchanged `G_p`. `None` assumes every compliance changed.
    pub compliance_stamps: Option<&'a [u64]>,
}

impl<'a> ContactProblem<'a> {
    /// A problem with the default law ([`ContactLaw::GapSgr`]) and `gap_scale = 1`.
    pub fn new(
        contacts: &'a [Contact],
        compliance: &'a [DMatrix<f64>],
        free_velocity: &'a [[f64; 2]],
        h: f64,
    ) -> Self {
        ContactProblem {
            contacts,
            compliance,
            free_velocity,
            h,
            law: ContactLaw::GapSgr,
            gap_scale: 1.0,
            compliance_stamps: None,
        }
    }

    pub fn with_law(mut self, law: ContactLaw) -> Self {
        self.law = law;
        self
    }

    pub fn with_gap_scale(mut self, gap_scale: f64) -> Self {
        self.gap_scale = gap_scale;
        self
    }

    pub fn with_compliance_stamps(mut self, stamps: &'a [u64]) -> Self {
        self.compliance_stamps = Some(stamps);
        self
    }

    /// The gap term `e_α` of a contact's formal normal velocity.
    pub fn gap_velocity(&self, contact: &Contact) -> f64 {
        let g = match self.law {
            ContactLaw::GapSgr => contact.gap,
            ContactLaw::Iqs => contact.gap.max(0.0),
        };
        self.gap_scale * g / self.h
    }

    /// Checks sizes, indices and finiteness; every solver calls it first.
    pub fn validate(&self) -> Result<()> {
        if !(self.h.is_finite() && self.h > 0.0) {
            return Err(GrancdError::invalid_parameter(
                "h",
                self.h,
                "finite and > 0",
            ));
        }
        if !(self.gap_scale.is_finite() && self.gap_scale >= 0.0) {
            return Err(GrancdError::invalid_parameter(
                "gap_scale",
                self.gap_scale,
                "finite and >= 0",
            ));
        }
        if self.free_velocity.len() != self.contacts.len() {
            return Err(GrancdError::InvalidInput(format!(
                "{} free velocities for {} contacts",
                self.free_velocity.len(),
                self.contacts.len()
            )));
        }
        let n_particles = self.compliance.len();
        if let Some(stamps) = self.compliance_stamps {
            if stamps.len() != n_particles {
                return Err(GrancdError::InvalidInput(format!(
                    "{} compliance stamps for {n_particles} compliances",
                    stamps.len()
                )));
            }
        }
        let node_ok = |p: usize, k: usize, what: &str, alpha: usize| -> Result<()> {
            let g = &self.compliance[p];
            if g.nrows() != g.ncols() || (g.nrows() & 1) != 0 {
                return Err(GrancdError::InvalidInput(format!(
                    "compliance of particle {p} is {}x{}, expected square 2n_b x 2n_b",
                    g.nrows(),
                    g.ncols()
                )));
            }
            if 2 * k + 1 >= g.nrows() {
                return Err(GrancdError::InvalidInput(format!(
                    "contact {alpha}: {what} node {k} outside the {} boundary nodes of particle {p}",
                    g.nrows() / 2
                )));
            }
            Ok(())
        };
        for (alpha, (c, u)) in self.contacts.iter().zip(self.free_velocity).enumerate() {
            if c.candidate >= n_particles {
                return Err(GrancdError::InvalidInput(format!(
                    "contact {alpha}: candidate particle {} but only {n_particles} compliances",
                    c.candidate
                )));
            }
            node_ok(c.candidate, c.node, "candidate", alpha)?;
            let finite = c.normal.iter().chain(&c.tangent).all(|x| x.is_finite())
                && c.gap.is_finite()
                && u.iter().all(|x| x.is_finite());
            if !finite {
                return Err(GrancdError::InvalidInput(format!(
                    "contact {alpha}: non-finite frame, gap or free velocity"
                )));
            }
            if !(c.friction.is_finite() && c.friction >= 0.0) {
                return Err(GrancdError::InvalidInput(format!(
                    "contact {alpha}: friction coefficient {} (must be finite and >= 0)",
                    c.friction
                )));
            }
            match c.antagonist {
                Antagonist::Particle {
                    particle,
                    seg_start,
                    seg_end,
                    xi,
                } => {
                    if particle >= n_particles {
                        return Err(GrancdError::InvalidInput(format!(
                            "contact {alpha}: antagonist particle {particle} but only \
                             {n_particles} compliances"
                        )));
                    }
                    node_ok(particle, seg_start, "segment start", alpha)?;
                    node_ok(particle, seg_end, "segment end", alpha)?;
                    if !xi.is_finite() {
                        return Err(GrancdError::InvalidInput(format!(
                            "contact {alpha}: non-finite segment parameter xi"
                        )));
                    }
                }
                Antagonist::Wall { wall_velocity, .. } => {
                    if !wall_velocity.iter().all(|x| x.is_finite()) {
                        return Err(GrancdError::InvalidInput(format!(
                            "contact {alpha}: non-finite wall velocity"
                        )));
                    }
                }
            }
        }
        Ok(())
    }
}

/// Human-readable identification of a contact, for error messages.
pub fn describe_contact(contact: &Contact) -> String {
    let ant = match contact.antagonist {
        Antagonist::Particle {
            particle,
            seg_start,
            seg_end,
            xi,
        } => format!("particle {particle} segment {seg_start}-{seg_end} (xi = {xi:.3})"),
        Antagonist::Wall { wall, .. } => format!("wall {wall}"),
    };
    format!(
        "candidate particle {} node {} against {}",
        contact.candidate, contact.node, ant
    )
}

/// Per-particle boundary impulse vectors `R_p = Σ_α H_αpᵀ P_α` (length `2 n_b`, boundary DOF
/// ordering). `n_boundary_dofs[p]` is the length of `R_p` (`compliance[p].nrows()`); particles
/// without contacts get zero vectors.
pub fn boundary_impulses(
    contacts: &[Contact],
    impulses: &[[f64; 2]],
    n_boundary_dofs: &[usize],
) -> Result<Vec<Vec<f64>>> {
    if impulses.len() != contacts.len() {
        return Err(GrancdError::InvalidInput(format!(
            "{} impulses for {} contacts",
            impulses.len(),
            contacts.len()
        )));
    }
    let mut r: Vec<Vec<f64>> = n_boundary_dofs.iter().map(|&n| vec![0.0; n]).collect();
    let check = |p: usize, k: usize, alpha: usize| -> Result<()> {
        if p >= n_boundary_dofs.len() || 2 * k + 1 >= n_boundary_dofs[p] {
            return Err(GrancdError::InvalidInput(format!(
                "contact {alpha}: particle {p} node {k} outside the boundary vectors"
            )));
        }
        Ok(())
    };
    for (alpha, (c, p)) in contacts.iter().zip(impulses).enumerate() {
        check(c.candidate, c.node, alpha)?;
        let g = c.global_impulse(*p);
        let rc = &mut r[c.candidate];
        rc[2 * c.node] += g[0];
        rc[2 * c.node + 1] += g[1];
        if let Antagonist::Particle {
            particle,
            seg_start,
            seg_end,
            xi,
        } = c.antagonist
        {
            check(particle, seg_start, alpha)?;
            check(particle, seg_end, alpha)?;
            let ra = &mut r[particle];
            for (k, w) in [(seg_start, 1.0 - xi), (seg_end, xi)] {
                ra[2 * k] -= w * g[0];
                ra[2 * k + 1] -= w * g[1];
            }
        }
    }
    Ok(r)
}

/// Boundary velocity corrections `c_p = G_p R_p` (in parallel over particles; particles whose
/// `R_p` is identically zero get a zero vector without a product).
pub fn boundary_velocity_corrections(
    compliance: &[DMatrix<f64>],
    boundary_impulses: &[Vec<f64>],
) -> Result<Vec<Vec<f64>>> {
    if compliance.len() != boundary_impulses.len() {
        return Err(GrancdError::InvalidInput(format!(
            "{} compliances for {} boundary impulse vectors",
            compliance.len(),
            boundary_impulses.len()
        )));
    }
    for (p, (g, r)) in compliance.iter().zip(boundary_impulses).enumerate() {
        if g.nrows() != r.len() || g.ncols() != r.len() {
            return Err(GrancdError::InvalidInput(format!(
                "particle {p}: compliance {}x{} but boundary impulse of length {}",
                g.nrows(),
                g.ncols(),
                r.len()
            )));
        }
    }
    Ok(compliance
        .par_iter()
        .zip(boundary_impulses.par_iter())
        .map(|(g, r)| {
            let mut c = vec![0.0; r.len()];
            compliance_times(g, r, &mut c);
            c
        })
        .collect())
}

wide_dispatch! {
    /// `out = G r` for a column-major dense `G`, skipping zero entries of `r`.
    pub(crate) fn compliance_times(g: &DMatrix<f64>, r: &[f64], out: &mut [f64])
        => (compliance_times_impl, compliance_times_avx2, compliance_times_avx512) {
        let n = g.nrows();
        out.iter_mut().for_each(|x| *x = 0.0);
        let data = g.as_slice();
        for (j, &rj) in r.iter().enumerate() {
            if rj != 0.0 {
                let col = &data[j * n..(j + 1) * n];
                for (o, gij) in out.iter_mut().zip(col) {
                    *o += gij * rj;
                }
            }
        }
    }
}
