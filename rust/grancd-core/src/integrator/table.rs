//! The contacts of the last accepted step as flat columns, one row per contact: the form in
//! which Python reads them (a dict of arrays), decided here rather than in the binding.

use super::ContactSystem;
use crate::contact::Antagonist;
use crate::solver::LocalStatus;

/// What a contact did in the last accepted step, as [`ContactTable::status`] codes it (Python's
/// `grancd.dynamics.OPEN` … `FALLBACK` are read from [`ContactStatus::ALL`]): the code, the
/// name and the local solution it stands for are defined together here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactStatus {
    Open = 0,
    Stick = 1,
    /// Both sliding directions.
    Slide = 2,
    Fallback = 3,
}

impl ContactStatus {
    /// Every status, in code order.
    pub const ALL: [ContactStatus; 4] = [Self::Open, Self::Stick, Self::Slide, Self::Fallback];

    pub fn of(s: LocalStatus) -> Self {
        match s {
            LocalStatus::Open => Self::Open,
            LocalStatus::Stick => Self::Stick,
            LocalStatus::SlideForward | LocalStatus::SlideBackward => Self::Slide,
            LocalStatus::Fallback => Self::Fallback,
        }
    }

    pub fn code(self) -> i8 {
        self as i8
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Open => "open",
            Self::Stick => "stick",
            Self::Slide => "slide",
            Self::Fallback => "fallback",
        }
    }
}

/// Columns of the contacts; −1 (indices) and NaN (`xi`) mark what a wall contact lacks.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ContactTable {
    /// Particle of the candidate node, and the node (its boundary index).
    pub candidate: Vec<i64>,
    pub node: Vec<i64>,
    /// Antagonist particle (−1 for a wall) and wall (−1 for a particle).
    pub antagonist: Vec<i64>,
    pub wall: Vec<i64>,
    /// Antagonist segment's two boundary nodes (2 per row) and the projection's parameter.
    pub segment: Vec<i64>,
    pub xi: Vec<f64>,
    /// Unit normal (2 per row), gap (m), impulses (N·s per metre of thickness).
    pub normal: Vec<f64>,
    pub gap: Vec<f64>,
    pub impulse_t: Vec<f64>,
    pub impulse_n: Vec<f64>,
    /// [`ContactStatus`] code of the local solution (−1: not solved).
    pub status: Vec<i8>,
}

impl ContactTable {
    pub fn len(&self) -> usize {
        self.candidate.len()
    }

    pub fn is_empty(&self) -> bool {
        self.candidate.is_empty()
    }
}

impl ContactSystem {
    /// The contacts of the last accepted step, their impulses and statuses, as columns.
    pub fn contact_table(&self) -> ContactTable {
        let n = self.contacts.len();
        let mut t = ContactTable {
            candidate: Vec::with_capacity(n),
            node: Vec::with_capacity(n),
            antagonist: Vec::with_capacity(n),
            wall: Vec::with_capacity(n),
            segment: Vec::with_capacity(2 * n),
            xi: Vec::with_capacity(n),
            normal: Vec::with_capacity(2 * n),
            gap: Vec::with_capacity(n),
            impulse_t: Vec::with_capacity(n),
            impulse_n: Vec::with_capacity(n),
            status: Vec::with_capacity(n),
        };
        for (i, c) in self.contacts.iter().enumerate() {
            t.candidate.push(c.candidate as i64);
            t.node.push(c.node as i64);
            match c.antagonist {
                Antagonist::Particle {
                    particle,
                    seg_start,
                    seg_end,
                    xi,
                } => {
                    t.antagonist.push(particle as i64);
                    t.wall.push(-1);
                    t.segment.extend([seg_start as i64, seg_end as i64]);
                    t.xi.push(xi);
                }
                Antagonist::Wall { wall, .. } => {
                    t.antagonist.push(-1);
                    t.wall.push(wall as i64);
                    t.segment.extend([-1, -1]);
                    t.xi.push(f64::NAN);
                }
            }
            t.normal.extend(c.normal);
            t.gap.push(c.gap);
            let p = self.impulses.get(i).copied().unwrap_or([0.0; 2]);
            t.impulse_t.push(p[0]);
            t.impulse_n.push(p[1]);
            t.status.push(
                self.statuses
                    .get(i)
                    .copied()
                    .map(|st| ContactStatus::of(st).code())
                    .unwrap_or(-1),
            );
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_codes_index_their_list_in_name_order() {
        for (i, s) in ContactStatus::ALL.iter().enumerate() {
            assert_eq!(s.code() as usize, i);
        }
        let names: Vec<_> = ContactStatus::ALL.iter().map(|s| s.name()).collect();
        assert_eq!(names, ["open", "stick", "slide", "fallback"]);
        assert_eq!(
            ContactStatus::of(LocalStatus::SlideBackward),
            ContactStatus::Slide
        );
        assert_eq!(
            ContactStatus::of(LocalStatus::SlideForward),
            ContactStatus::Slide
        );
    }
}
