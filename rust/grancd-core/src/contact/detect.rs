//! Contact detection driver: broad phase, narrow phase and walls in one call per step.

use std::time::Instant;

use rayon::prelude::*;

use super::broad::{wall_pairs, Aabb2, BroadPhase};
use super::narrow::{detect_pair, validate_boundary, PairCounters, PairScratch};
use super::record::{Contact, ContactKind};
use super::wall::Wall;
use crate::error::{GrancdError, Result};

/// Parameters of one detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectionParams {
    /// Alert distance `d_a` (> 0): contacts with `g <= d_a` are kept.
    pub alert_distance: f64,
    /// Coulomb coefficient between particles (walls carry their own).
    pub friction: f64,
    /// Detect both directions of every pair (default: only candidate = higher index against
    /// antagonist = lower index).
    pub symmetric: bool,
    /// Smallest inward turn (rad) of a concave vertex whose nearby nodes are held against both
    /// of its segments; 0 = off (one contact per node and antagonist).
    pub concave_turn: f64,
}

impl DetectionParams {
    pub fn new(alert_distance: f64, friction: f64) -> Self {
        DetectionParams {
            alert_distance,
            friction,
            symmetric: false,
            concave_turn: 0.0,
        }
    }

    pub fn validate(&self) -> Result<()> {
        if !(self.alert_distance.is_finite() && self.alert_distance > 0.0) {
            return Err(GrancdError::invalid_parameter(
                "alert_distance",
                self.alert_distance,
                "finite, > 0",
            ));
        }
        if !(self.concave_turn.is_finite()
            && (0.0..std::f64::consts::FRAC_PI_2).contains(&self.concave_turn))
        {
            return Err(GrancdError::invalid_parameter(
                "concave_turn",
                self.concave_turn,
                "0 <= concave_turn < pi/2 (rad)",
            ));
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(GrancdError::invalid_parameter(
                "friction",
                self.friction,
                "finite, >= 0",
            ));
        }
        Ok(())
    }
}

/// Counters of the last detection.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DetectionStats {
    /// Overlapping particle AABB pairs from the broad phase.
    pub broad_pairs: usize,
    /// Particle–wall candidate pairs.
    pub wall_pairs: usize,
    /// Candidate nodes tested in the narrow phase (inside the antagonist's inflated AABB).
    pub nodes_tested: usize,
    /// Nodes for which the near-segment search had to fall back to a full scan.
    pub full_scans: usize,
    /// Contacts found, total and per kind.
    pub contacts: usize,
    pub node_segment: usize,
    pub node_vertex: usize,
    pub concave_vertex: usize,
    pub wall_contacts: usize,
    /// Wall-clock time of the broad phase (AABBs, Bvh, wall pairs), of the narrow phase (incl.
    /// walls and sorting), and in total, in seconds.
    pub broad_seconds: f64,
    pub narrow_seconds: f64,
    pub total_seconds: f64,
}

/// Contact detector. Owns the broad-phase tree and scratch buffers; call [`Detector::detect`]
/// once per step on the detection configuration (`q_n + (1 - theta) h v_n`).
#[derive(Default)]
pub struct Detector {
    broad: BroadPhase,
    aabbs: Vec<Aabb2>,
    pairs: Vec<(usize, usize)>,
    wall_candidates: Vec<(usize, usize)>,
    found: Vec<(Contact, ContactKind)>,
    kinds: Vec<ContactKind>,
    stats: DetectionStats,
}

/// Pairs per rayon task; below this many pairs in total the narrow phase runs sequentially.
const CHUNK: usize = 64;

impl Detector {
    pub fn new() -> Self {
        Self::default()
    }

    /// Detect all contacts. `boundaries[p]` are the boundary node positions of particle `p` in
    /// CCW order. Returns the contacts sorted by [`Contact::key`] (deterministic, independent of
    /// the thread count).
    pub fn detect<B: AsRef<[[f64; 2]]> + Sync>(
        &mut self,
        boundaries: &[B],
        walls: &[Wall],
        params: &DetectionParams,
    ) -> Result<Vec<Contact>> {
        let mut out = Vec::new();
        self.detect_into(boundaries, walls, params, &mut out)?;
        Ok(out)
    }

    /// As [`Detector::detect`], writing into `out` (cleared first) to reuse its allocation.
    pub fn detect_into<B: AsRef<[[f64; 2]]> + Sync>(
        &mut self,
        boundaries: &[B],
        walls: &[Wall],
        params: &DetectionParams,
        out: &mut Vec<Contact>,
    ) -> Result<()> {
        let t0 = Instant::now();
        out.clear();
        self.kinds.clear();
        params.validate()?;
        for (w, wall) in walls.iter().enumerate() {
            wall.validate(w)?;
        }
        let d_a = params.alert_distance;
        self.aabbs.clear();
        for (p, b) in boundaries.iter().enumerate() {
            let b = b.as_ref();
            validate_boundary(b, p)?;
            self.aabbs
                .push(Aabb2::from_points(b, d_a).expect("validated boundary is not empty"));
        }
        self.broad.pairs(&self.aabbs, &mut self.pairs)?;
        wall_pairs(&self.aabbs, walls, &mut self.wall_candidates);
        let t1 = Instant::now();

        // narrow phase over particle pairs (p < q)
        self.found.clear();
        let aabbs = &self.aabbs;
        let symmetric = params.symmetric;
        let mu = params.friction;
        let concave_turn = params.concave_turn;
        let run_chunk = |chunk: &[(usize, usize)],
                         found: &mut Vec<(Contact, ContactKind)>,
                         counters: &mut PairCounters| {
            let mut scratch = PairScratch::default();
            for &(p, q) in chunk {
                let (bp, bq) = (boundaries[p].as_ref(), boundaries[q].as_ref());
                // default direction: candidate = higher index, antagonist = lower index
                detect_pair(
                    q,
                    bq,
                    &aabbs[q],
                    p,
                    bp,
                    &aabbs[p],
                    d_a,
                    mu,
                    concave_turn,
                    &mut scratch,
                    counters,
                    found,
                );
                if symmetric {
                    detect_pair(
                        p,
                        bp,
                        &aabbs[p],
                        q,
                        bq,
                        &aabbs[q],
                        d_a,
                        mu,
                        concave_turn,
                        &mut scratch,
                        counters,
                        found,
                    );
                }
            }
        };
        let mut counters = PairCounters::default();
        if self.pairs.len() <= CHUNK {
            run_chunk(&self.pairs, &mut self.found, &mut counters);
        } else {
            let parts: Vec<(Vec<(Contact, ContactKind)>, PairCounters)> = self
                .pairs
                .par_chunks(CHUNK)
                .map(|chunk| {
                    let mut found = Vec::new();
                    let mut c = PairCounters::default();
                    run_chunk(chunk, &mut found, &mut c);
                    (found, c)
                })
                .collect();
            for (mut f, c) in parts {
                self.found.append(&mut f);
                counters.nodes_tested += c.nodes_tested;
                counters.full_scans += c.full_scans;
            }
        }

        // walls
        for &(p, w) in &self.wall_candidates {
            let wall = &walls[w];
            for (k, &x) in boundaries[p].as_ref().iter().enumerate() {
                if let Some(c) = wall.detect_node(w, p, k, x, d_a) {
                    self.found.push((c, ContactKind::Wall));
                }
            }
        }

        self.found.sort_unstable_by_key(|(c, _)| c.key());
        out.extend(self.found.iter().map(|(c, _)| *c));
        self.kinds.extend(self.found.iter().map(|(_, k)| *k));
        let t2 = Instant::now();

        let count = |k: ContactKind| self.kinds.iter().filter(|&&x| x == k).count();
        self.stats = DetectionStats {
            broad_pairs: self.pairs.len(),
            wall_pairs: self.wall_candidates.len(),
            nodes_tested: counters.nodes_tested,
            full_scans: counters.full_scans,
            contacts: out.len(),
            node_segment: count(ContactKind::NodeSegment),
            node_vertex: count(ContactKind::NodeVertex),
            concave_vertex: count(ContactKind::ConcaveVertex),
            wall_contacts: count(ContactKind::Wall),
            broad_seconds: (t1 - t0).as_secs_f64(),
            narrow_seconds: (t2 - t1).as_secs_f64(),
            total_seconds: (t2 - t0).as_secs_f64(),
        };
        Ok(())
    }

    /// Counters of the last detection.
    pub fn stats(&self) -> &DetectionStats {
        &self.stats
    }

    /// Kind of each contact of the last detection, aligned with the returned contacts.
    pub fn kinds(&self) -> &[ContactKind] {
        &self.kinds
    }

    /// Inflated particle AABBs of the last detection.
    pub fn aabbs(&self) -> &[Aabb2] {
        &self.aabbs
    }

    /// Broad-phase pairs `(p, q)`, `p < q`, of the last detection (sorted).
    pub fn broad_pairs(&self) -> &[(usize, usize)] {
        &self.pairs
    }

    /// Particle–wall candidates `(particle, wall)` of the last detection (sorted).
    pub fn wall_candidates(&self) -> &[(usize, usize)] {
        &self.wall_candidates
    }
}

/// One-shot detection with a fresh [`Detector`] (prefer a long-lived detector in a time loop).
pub fn detect<B: AsRef<[[f64; 2]]> + Sync>(
    boundaries: &[B],
    walls: &[Wall],
    params: &DetectionParams,
) -> Result<Vec<Contact>> {
    Detector::new().detect(boundaries, walls, params)
}
