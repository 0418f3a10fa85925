//! Contact records and their H maps (local velocity from nodal velocities, nodal impulses from
//! a local impulse). See the module documentation of [`crate::contact`] for the conventions.

/// What the candidate node touches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Antagonist {
    /// A segment `[seg_start, seg_end]` (boundary-local node indices, `seg_end = seg_start + 1`
    /// modulo `n_b`) of another particle, at parameter `xi` in `[0, 1]` along it. Node-to-vertex
    /// contacts use `xi = 0` or `xi = 1` on one of the two segments adjacent to the vertex.
    Particle {
        particle: usize,
        seg_start: usize,
        seg_end: usize,
        xi: f64,
    },
    /// A rigid wall (index into the wall list) moving with `wall_velocity`.
    Wall {
        wall: usize,
        wall_velocity: [f64; 2],
    },
}

/// Which detection rule produced a contact (docs/method.md#detection); for diagnostics only, the
/// solver does not need it. Reported by the detector alongside the contacts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ContactKind {
    /// Candidate node projects inside an antagonist segment (rule 3).
    NodeSegment,
    /// Candidate node faces a convex antagonist vertex (rule 4).
    NodeVertex,
    /// Candidate node near a concave antagonist vertex: projects inside both adjacent segments
    /// (rule 5, the one with smaller |g| kept) or lies in its inner cone.
    ConcaveVertex,
    /// Node-to-wall contact.
    Wall,
}

/// Key for warm starting across steps: candidate particle, candidate boundary node, antagonist
/// (`Some(particle)`), or wall (`None` with the wall index in `wall`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ContactKey {
    pub candidate: usize,
    pub node: usize,
    pub antagonist_particle: Option<usize>,
    pub wall: Option<usize>,
    /// The second contact of a node near a concave vertex (on the vertex's other segment).
    pub second: bool,
}

/// One contact: a candidate boundary node against an antagonist, with its frozen local frame
/// and gap (computed once per step on the configuration `q_n + (1 - theta) h v_n`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Candidate particle index.
    pub candidate: usize,
    /// Boundary-local index of the candidate node (`0..n_b`).
    pub node: usize,
    pub antagonist: Antagonist,
    /// Unit normal, pointing from the antagonist toward the candidate.
    pub normal: [f64; 2],
    /// Unit tangent `t = (n_y, -n_x)`.
    pub tangent: [f64; 2],
    /// Signed gap (negative = penetration).
    pub gap: f64,
    /// Coulomb coefficient of this contact.
    pub friction: f64,
    /// The second contact of a node near a concave antagonist vertex: the node held against the
    /// vertex's other segment as well, since outside a concave vertex is outside both lines.
    pub second: bool,
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn node_velocity(boundary_velocity: &[f64], k: usize) -> [f64; 2] {
    [boundary_velocity[2 * k], boundary_velocity[2 * k + 1]]
}

impl Contact {
    pub fn key(&self) -> ContactKey {
        let (antagonist_particle, wall) = match self.antagonist {
            Antagonist::Particle { particle, .. } => (Some(particle), None),
            Antagonist::Wall { wall, .. } => (None, Some(wall)),
        };
        ContactKey {
            candidate: self.candidate,
            node: self.node,
            antagonist_particle,
            wall,
            second: self.second,
        }
    }

    /// Antagonist particle index, if the antagonist is a particle.
    pub fn antagonist_particle(&self) -> Option<usize> {
        match self.antagonist {
            Antagonist::Particle { particle, .. } => Some(particle),
            Antagonist::Wall { .. } => None,
        }
    }

    /// Relative velocity of the candidate with respect to the antagonist at the contact, in the
    /// global frame: `v_c - (1 - xi) v_a - xi v_b`, or `v_c - v_wall`.
    /// `candidate_boundary` and `antagonist_boundary` are boundary velocity vectors
    /// (`2 n_b` entries, see the module conventions); the latter is ignored for walls.
    pub fn relative_velocity(
        &self,
        candidate_boundary: &[f64],
        antagonist_boundary: &[f64],
    ) -> [f64; 2] {
        let vc = node_velocity(candidate_boundary, self.node);
        let va = match self.antagonist {
            Antagonist::Particle {
                seg_start,
                seg_end,
                xi,
                ..
            } => {
                let a = node_velocity(antagonist_boundary, seg_start);
                let b = node_velocity(antagonist_boundary, seg_end);
                [(1.0 - xi) * a[0] + xi * b[0], (1.0 - xi) * a[1] + xi * b[1]]
            }
            Antagonist::Wall { wall_velocity, .. } => wall_velocity,
        };
        [vc[0] - va[0], vc[1] - va[1]]
    }

    /// Local relative velocity `U = H v = (U_t, U_n)`.
    pub fn local_velocity(
        &self,
        candidate_boundary: &[f64],
        antagonist_boundary: &[f64],
    ) -> [f64; 2] {
        let w = self.relative_velocity(candidate_boundary, antagonist_boundary);
        [dot(self.tangent, w), dot(self.normal, w)]
    }

    /// Global impulse vector of a local impulse `P = (P_t, P_n)`: `P_t t + P_n n`.
    pub fn global_impulse(&self, local: [f64; 2]) -> [f64; 2] {
        [
            local[0] * self.tangent[0] + local[1] * self.normal[0],
            local[0] * self.tangent[1] + local[1] * self.normal[1],
        ]
    }

    /// Local components `(P_t, P_n)` of a global impulse vector in this contact's frame.
    pub fn local_impulse(&self, global: [f64; 2]) -> [f64; 2] {
        [dot(global, self.tangent), dot(global, self.normal)]
    }

    /// Add `H_p^T P` to the candidate's boundary impulse vector and `H_q^T P` to the
    /// antagonist's (ignored for walls, which are rigid and driven).
    pub fn scatter_impulse(
        &self,
        local: [f64; 2],
        candidate_boundary: &mut [f64],
        antagonist_boundary: &mut [f64],
    ) {
        let g = self.global_impulse(local);
        candidate_boundary[2 * self.node] += g[0];
        candidate_boundary[2 * self.node + 1] += g[1];
        if let Antagonist::Particle {
            seg_start,
            seg_end,
            xi,
            ..
        } = self.antagonist
        {
            for (k, w) in [(seg_start, 1.0 - xi), (seg_end, xi)] {
                antagonist_boundary[2 * k] -= w * g[0];
                antagonist_boundary[2 * k + 1] -= w * g[1];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn segment_contact(xi: f64) -> Contact {
        let n = [0.6, 0.8];
        Contact {
            candidate: 1,
            node: 2,
            antagonist: Antagonist::Particle {
                particle: 0,
                seg_start: 3,
                seg_end: 0,
                xi,
            },
            normal: n,
            tangent: [n[1], -n[0]],
            gap: 1e-4,
            friction: 0.3,
            second: false,
        }
    }

    /// Virtual power: U . P = v . (H^T P) for any nodal velocities and local impulse.
    #[test]
    fn virtual_power_identity() {
        let c = segment_contact(0.37);
        let vp: Vec<f64> = (0..8).map(|i| (i as f64 * 0.77).sin()).collect();
        let vq: Vec<f64> = (0..8).map(|i| (i as f64 * 1.31).cos()).collect();
        let p = [0.41, -1.7];
        let u = c.local_velocity(&vp, &vq);
        let mut rp = vec![0.0; 8];
        let mut rq = vec![0.0; 8];
        c.scatter_impulse(p, &mut rp, &mut rq);
        let lhs = u[0] * p[0] + u[1] * p[1];
        let rhs: f64 = vp.iter().zip(&rp).map(|(a, b)| a * b).sum::<f64>()
            + vq.iter().zip(&rq).map(|(a, b)| a * b).sum::<f64>();
        assert!((lhs - rhs).abs() < 1e-14, "{lhs} vs {rhs}");
    }

    #[test]
    fn wall_contact_subtracts_wall_velocity() {
        let c = Contact {
            candidate: 0,
            node: 1,
            antagonist: Antagonist::Wall {
                wall: 3,
                wall_velocity: [0.0, -0.035],
            },
            normal: [0.0, -1.0],
            tangent: [-1.0, 0.0],
            gap: 0.0,
            friction: 0.0,
            second: false,
        };
        let v = vec![0.0, 0.0, 0.1, 0.2];
        let u = c.local_velocity(&v, &[]);
        // relative velocity (0.1, 0.235); U_t = -0.1, U_n = -0.235 (approaching)
        assert!((u[0] + 0.1).abs() < 1e-15);
        assert!((u[1] + 0.235).abs() < 1e-15);
        assert_eq!(c.key().wall, Some(3));
        assert_eq!(c.key().antagonist_particle, None);
    }

    /// Momentum: the impulses scattered on the two bodies sum to zero.
    #[test]
    fn impulses_balance() {
        let c = segment_contact(0.8);
        let mut rp = vec![0.0; 8];
        let mut rq = vec![0.0; 8];
        c.scatter_impulse([0.3, 2.0], &mut rp, &mut rq);
        for d in 0..2 {
            let s: f64 = rp.iter().skip(d).step_by(2).sum::<f64>()
                + rq.iter().skip(d).step_by(2).sum::<f64>();
            assert!(s.abs() < 1e-15);
        }
    }
}
