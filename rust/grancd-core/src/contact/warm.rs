//! Warm start of contact impulses across steps (docs/method.md#detection): impulses are stored in
//! global coordinates `P_t t + P_n n` keyed by [`ContactKey`] and projected onto the new frame.

use std::collections::HashMap;

use super::record::{Contact, ContactKey};
use crate::error::{GrancdError, Result};

#[derive(Debug, Clone, Default)]
pub struct WarmStart {
    map: HashMap<ContactKey, [f64; 2]>,
}

impl WarmStart {
    pub fn new() -> Self {
        Self::default()
    }

    /// Replace the stored impulses by those of `contacts` (local `(P_t, P_n)` in `impulses`,
    /// one per contact), converted to global vectors. Contacts absent from `contacts` are dropped.
    pub fn store(&mut self, contacts: &[Contact], impulses: &[[f64; 2]]) -> Result<()> {
        if contacts.len() != impulses.len() {
            return Err(GrancdError::InvalidInput(format!(
                "warm start: {} contacts but {} impulses",
                contacts.len(),
                impulses.len()
            )));
        }
        self.map.clear();
        for (c, p) in contacts.iter().zip(impulses) {
            self.map.insert(c.key(), c.global_impulse(*p));
        }
        Ok(())
    }

    /// Local impulses `(P_t, P_n) = (G . t, G . n)` for `contacts` from the stored global
    /// impulses `G`; zero for contacts not stored.
    pub fn fetch(&self, contacts: &[Contact]) -> Vec<[f64; 2]> {
        let mut out = Vec::with_capacity(contacts.len());
        self.fetch_into(contacts, &mut out);
        out
    }

    /// As [`WarmStart::fetch`], writing into `out` (cleared first).
    pub fn fetch_into(&self, contacts: &[Contact], out: &mut Vec<[f64; 2]>) {
        out.clear();
        out.extend(contacts.iter().map(|c| match self.map.get(&c.key()) {
            Some(&g) => c.local_impulse(g),
            None => [0.0, 0.0],
        }));
    }

    /// Number of stored impulses.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    pub fn clear(&mut self) {
        self.map.clear();
    }

    /// Every stored entry, sorted by key (for checkpoints).
    pub fn entries(&self) -> Vec<(ContactKey, [f64; 2])> {
        let mut e: Vec<_> = self.map.iter().map(|(k, v)| (*k, *v)).collect();
        e.sort_by_key(|a| a.0);
        e
    }

    /// Replace the stored entries (restoring a checkpoint).
    pub fn set_entries(&mut self, entries: impl IntoIterator<Item = (ContactKey, [f64; 2])>) {
        self.map.clear();
        self.map.extend(entries);
    }
}

#[cfg(test)]
mod tests {
    use super::super::record::Antagonist;
    use super::*;

    fn wall_contact(node: usize, angle: f64) -> Contact {
        let n = [angle.cos(), angle.sin()];
        Contact {
            candidate: 0,
            node,
            antagonist: Antagonist::Wall {
                wall: 1,
                wall_velocity: [0.0, 0.0],
            },
            normal: n,
            tangent: [n[1], -n[0]],
            gap: 0.0,
            friction: 0.0,
            second: false,
        }
    }

    #[test]
    fn same_frame_round_trip_and_new_contacts() {
        let a = [wall_contact(0, 0.3), wall_contact(1, 1.1)];
        let mut ws = WarmStart::new();
        ws.store(&a, &[[0.2, 1.5], [-0.4, 2.5]]).unwrap();
        assert_eq!(ws.len(), 2);
        let b = [wall_contact(1, 1.1), wall_contact(7, 0.0)];
        let p = ws.fetch(&b);
        assert!((p[0][0] + 0.4).abs() < 1e-15 && (p[0][1] - 2.5).abs() < 1e-15);
        assert_eq!(p[1], [0.0, 0.0]);
        assert!(ws.store(&a, &[[0.0; 2]]).is_err());
        // store replaces: contact 0 is gone afterwards
        ws.store(&b[..1], &[[1.0, 1.0]]).unwrap();
        assert_eq!(ws.fetch(&a[..1]), vec![[0.0, 0.0]]);
    }
}
