//! Per-solve precomputation shared by the condensed NLGS and the stored-Delassus reference:
//! H maps of every contact as at most three weighted boundary nodes, `W_αα`, gap terms, grouping
//! into particle pairs, greedy colouring of the pair graph, the sweep schedule and the LMGC90
//! convergence sums.

use nalgebra::{DMatrix, Matrix2};
use rayon::prelude::*;

use super::local::{natural_map_residual, LocalStatus};
use super::nlgs::PARALLEL_MIN_PARTICLES;
use super::problem::ContactProblem;
use super::rng::SplitMix64;
use crate::contact::Antagonist;

/// One weighted boundary node of a contact's H map: `H_α` restricted to this node is
/// `weight · [tᵀ; nᵀ]`.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Entry {
    pub particle: usize,
    /// Index of `particle` among the bodies of the contact's pair (0 or 1).
    pub slot: usize,
    /// First boundary DOF (`2 · node`).
    pub dof: usize,
    /// The same DOF among the particle's *active* boundary DOFs (those some contact of the
    /// problem touches), the rows of its compact compliance and correction vector.
    pub cdof: usize,
    pub weight: f64,
}

/// A contact in solver form.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactData {
    /// Index in the problem's contact list.
    pub index: usize,
    pub entries: [Entry; 3],
    pub n_entries: usize,
    pub t: [f64; 2],
    pub n: [f64; 2],
    /// `W_αα`.
    pub w: Matrix2<f64>,
    pub ufree: [f64; 2],
    /// Gap term added to the normal component.
    pub e: f64,
    pub mu: f64,
}

impl ContactData {
    pub fn entries(&self) -> &[Entry] {
        &self.entries[..self.n_entries]
    }

    /// Global (x, y) impulse of a local `(P_t, P_n)`.
    #[inline]
    pub fn global_impulse(&self, p: [f64; 2]) -> [f64; 2] {
        [
            p[0] * self.t[0] + p[1] * self.n[0],
            p[0] * self.t[1] + p[1] * self.n[1],
        ]
    }

    /// Local velocity `U_free + H c` from the boundary corrections of the pair's bodies.
    #[inline]
    pub fn velocity(&self, c: &[Vec<f64>; 2]) -> [f64; 2] {
        self.velocity_by(|e| &c[e.slot])
    }

    /// Local velocity `U_free + H c` from the boundary corrections of all particles.
    #[inline]
    pub fn velocity_global(&self, c: &[Vec<f64>]) -> [f64; 2] {
        self.velocity_by(|e| &c[e.particle])
    }

    #[inline]
    fn velocity_by<'c>(&self, c_of: impl Fn(&Entry) -> &'c [f64]) -> [f64; 2] {
        let mut vx = 0.0;
        let mut vy = 0.0;
        for e in self.entries() {
            let cs = c_of(e);
            vx += e.weight * cs[e.cdof];
            vy += e.weight * cs[e.cdof + 1];
        }
        [
            self.ufree[0] + self.t[0] * vx + self.t[1] * vy,
            self.ufree[1] + self.n[0] * vx + self.n[1] * vy,
        ]
    }

    /// `c += G H_αᵀ ΔP` for the bodies of the pair.
    #[inline]
    pub fn apply(&self, dp: [f64; 2], c: &mut [Vec<f64>; 2], g: [&DMatrix<f64>; 2]) {
        let dg = self.global_impulse(dp);
        for e in self.entries() {
            add_columns(
                g[e.slot],
                e.cdof,
                e.weight * dg[0],
                e.weight * dg[1],
                &mut c[e.slot],
            );
        }
    }
}

/// `c += a · G[:, j] + b · G[:, j + 1]` (column-major `G`).
#[inline(always)]
pub(crate) fn add_columns(g: &DMatrix<f64>, j: usize, a: f64, b: f64, c: &mut [f64]) {
    let n = g.nrows();
    let data = g.as_slice();
    let c0 = &data[j * n..(j + 1) * n];
    let c1 = &data[(j + 1) * n..(j + 2) * n];
    for ((ci, x), y) in c.iter_mut().zip(c0).zip(c1) {
        *ci += a * x + b * y;
    }
}

/// `W_αβ = Σ_{p ∈ bodies(α) ∩ bodies(β)} H_αp G_p H_βpᵀ`.
pub(crate) fn coupling(a: &ContactData, b: &ContactData, g: &[DMatrix<f64>]) -> Matrix2<f64> {
    let mut m = Matrix2::zeros();
    let fa = [a.t, a.n];
    let fb = [b.t, b.n];
    for ea in a.entries() {
        for eb in b.entries() {
            if ea.particle != eb.particle {
                continue;
            }
            let gm = &g[ea.particle];
            let blk = [
                [gm[(ea.dof, eb.dof)], gm[(ea.dof, eb.dof + 1)]],
                [gm[(ea.dof + 1, eb.dof)], gm[(ea.dof + 1, eb.dof + 1)]],
            ];
            let s = ea.weight * eb.weight;
            for i in 0..2 {
                // row vector f_a,i · blk
                let r0 = fa[i][0] * blk[0][0] + fa[i][1] * blk[1][0];
                let r1 = fa[i][0] * blk[0][1] + fa[i][1] * blk[1][1];
                for j in 0..2 {
                    m[(i, j)] += s * (r0 * fb[j][0] + r1 * fb[j][1]);
                }
            }
        }
    }
    m
}

/// Contacts of one particle pair (or particle–wall pair), contiguous in the solver order.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pair {
    pub bodies: [usize; 2],
    pub n_bodies: usize,
    pub start: usize,
    pub end: usize,
    /// Offset of the pair's dense block `W_PP` in the block storage (pair-block variant).
    pub block_offset: usize,
}

impl Pair {
    pub fn len(&self) -> usize {
        self.end - self.start
    }
}

/// Sort key of a pair: particle pairs `(lo, 0, hi)`, wall pairs `(p, 1, wall)`.
type PairKey = (usize, u8, usize);

/// Everything precomputed for one solve, in two layers: the structure (solver order, pairs,
/// colours, H maps) depends only on the contact set and the boundary sizes, the numbers (`W_αα`,
/// `W_PP`) also on the compliances. Within a time step the contact set is frozen while a few
/// `G_p` change between Newton iterations, so the structure is built once and only the numbers
/// touching a changed particle are recomputed.
#[derive(Debug, Default)]
pub(crate) struct Prepared {
    /// Contacts in solver order (grouped by pair; pairs grouped by colour when coloured).
    pub data: Vec<ContactData>,
    pub pairs: Vec<Pair>,
    /// Colour `k` owns pairs `colour_start[k]..colour_start[k + 1]` (coloured schedule only).
    pub colour_start: Vec<usize>,
    pub coloured: bool,
    pub with_blocks: bool,
    /// Dense `W_PP` blocks, row-major `2m × 2m` each (pair-block variant only).
    pub blocks: Vec<f64>,
    /// `G_p.nrows()` per particle when the structure was built: the within-pair order depends
    /// on the number of boundary nodes.
    pub rows: Vec<usize>,
    /// Particles with a changed compliance, for [`Self::update_numbers`].
    dirty: Vec<bool>,
    /// Per particle, the first DOF of every boundary node some contact touches, ascending: the
    /// solver works on `G_p` restricted to them (`compact`) and keeps `c_p` only there. A jammed
    /// 64-node disk has about half its nodes in contact, so a contact update costs half the
    /// multiply-adds, with the same products in the same order (bit-identical results).
    pub active: Vec<Vec<usize>>,
    /// `G_p` restricted to the active DOFs (column-major), per particle.
    pub compact: Vec<DMatrix<f64>>,
    /// The compliance stamp of the `G_p` each `compact` was restricted from, while its active
    /// DOFs are still those of `active` (else `None`): a rebuild for the next time step keeps
    /// such a compact instead of copying it again (the copy dominated the rebuild at 400 disks).
    compact_stamp: Vec<Option<u64>>,
    /// The active DOFs of the structure being built, compared with `active` (which is only
    /// rewritten where they differ, so that neither buffer allocates in a steady state).
    next_active: Vec<Vec<usize>>,
    /// Buffers of [`Self::build_structure`], kept so that a rebuild does not allocate.
    scratch: StructureScratch,
}

#[derive(Debug, Default)]
struct StructureScratch {
    keys: Vec<PairKey>,
    order: Vec<usize>,
    /// Key, start, end in `order`.
    pairs_by_key: Vec<(PairKey, usize, usize)>,
    pair_order: Vec<usize>,
    /// Colours already used at each particle.
    used: Vec<Vec<usize>>,
    colour: Vec<usize>,
    counts: Vec<usize>,
}

impl Prepared {
    /// Build the solver form of `problem` (which must have been validated): structure and
    /// numbers.
    pub fn build(&mut self, problem: &ContactProblem, coloured: bool, with_blocks: bool) {
        self.build_structure(problem, coloured, with_blocks);
        self.update_numbers(problem, None);
    }

    /// Whether the solver form was built for this contact set (every contact's particles,
    /// nodes, H weights, frame and friction, bit for bit), these boundary sizes and options: then
    /// only velocities and the numbers of changed compliances need updating.
    pub fn matches(&self, problem: &ContactProblem, coloured: bool, with_blocks: bool) -> bool {
        if self.coloured != coloured
            || self.with_blocks != with_blocks
            || self.data.len() != problem.contacts.len()
            || self.rows.len() != problem.compliance.len()
            || self
                .rows
                .iter()
                .zip(problem.compliance)
                .any(|(&n, g)| n != g.nrows())
        {
            return false;
        }
        self.pairs.iter().all(|pair| {
            self.data[pair.start..pair.end].iter().all(|d| {
                let x = contact_data(problem, d.index, &pair.bodies[..pair.n_bodies]);
                let same_entries = d.n_entries == x.n_entries
                    && d.entries().iter().zip(x.entries()).all(|(a, b)| {
                        a.particle == b.particle
                            && a.slot == b.slot
                            && a.dof == b.dof
                            && a.weight.to_bits() == b.weight.to_bits()
                    });
                let bits = |v: [f64; 2]| [v[0].to_bits(), v[1].to_bits()];
                same_entries
                    && bits(d.t) == bits(x.t)
                    && bits(d.n) == bits(x.n)
                    && d.mu.to_bits() == x.mu.to_bits()
            })
        })
    }

    /// Solver order, pairs, colours and the H maps of `problem`'s contact set. The numbers are
    /// left for [`Self::update_numbers`].
    pub fn build_structure(&mut self, problem: &ContactProblem, coloured: bool, with_blocks: bool) {
        let contacts = problem.contacts;
        let StructureScratch {
            keys,
            order,
            pairs_by_key,
            pair_order,
            used,
            colour,
            counts,
        } = &mut self.scratch;
        // pair key of each contact, then the solver order
        keys.clear();
        keys.extend(contacts.iter().map(|c| match c.antagonist {
            Antagonist::Particle { particle, .. } => {
                (c.candidate.min(particle), 0, c.candidate.max(particle))
            }
            Antagonist::Wall { wall, .. } => (c.candidate, 1, wall),
        }));
        order.clear();
        order.extend(0..contacts.len());
        // the key is unique (it ends with the index), so the unstable sort (which, unlike the
        // stable one, needs no buffer) gives the same order
        order.sort_unstable_by_key(|&i| (keys[i], contacts[i].candidate, contacts[i].node, i));

        // pairs in key order
        pairs_by_key.clear();
        for (pos, &i) in order.iter().enumerate() {
            match pairs_by_key.last_mut() {
                Some(last) if last.0 == keys[i] => last.2 = pos + 1,
                _ => pairs_by_key.push((keys[i], pos, pos + 1)),
            }
        }
        // within a pair, sweep along the boundary: the nodes of each candidate are sorted, then
        // rotated to start after the largest cyclic gap (a zone across node 0 stays contiguous)
        for &(_, s, e) in pairs_by_key.iter() {
            let mut a = s;
            while a < e {
                let cand = contacts[order[a]].candidate;
                let mut b = a + 1;
                while b < e && contacts[order[b]].candidate == cand {
                    b += 1;
                }
                let nb = problem.compliance[cand].nrows() / 2;
                let group = &mut order[a..b];
                let len = group.len();
                if len > 1 && nb > 0 {
                    let node = |k: usize| contacts[group[k]].node;
                    let mut best = (0usize, len - 1);
                    for k in 0..len {
                        let gap = (node((k + 1) % len) + nb - node(k)) % nb;
                        let gap = if gap == 0 && k == len - 1 { nb } else { gap };
                        if gap > best.0 {
                            best = (gap, k);
                        }
                    }
                    group.rotate_left((best.1 + 1) % len);
                }
                a = b;
            }
        }

        // optional greedy colouring: no two pairs of a colour share a particle
        pair_order.clear();
        pair_order.extend(0..pairs_by_key.len());
        self.colour_start.clear();
        self.coloured = coloured;
        self.with_blocks = with_blocks;
        if coloured {
            used.resize_with(problem.compliance.len(), Vec::new);
            used.iter_mut().for_each(Vec::clear);
            colour.clear();
            colour.resize(pairs_by_key.len(), 0);
            let mut n_colours = 0;
            for (k, &(key, _, _)) in pairs_by_key.iter().enumerate() {
                let bodies: &[usize] = if key.1 == 0 {
                    &[key.0, key.2]
                } else {
                    &[key.0]
                };
                let mut col = 0;
                while bodies.iter().any(|&b| used[b].contains(&col)) {
                    col += 1;
                }
                for &b in bodies {
                    used[b].push(col);
                }
                colour[k] = col;
                n_colours = n_colours.max(col + 1);
            }
            // unique keys again: unstable sort, same order
            pair_order.sort_unstable_by_key(|&k| (colour[k], k));
            counts.clear();
            counts.resize(n_colours, 0);
            for &c in colour.iter() {
                counts[c] += 1;
            }
            self.colour_start.push(0);
            for &c in counts.iter() {
                let last = *self.colour_start.last().unwrap_or(&0);
                self.colour_start.push(last + c);
            }
        }

        // contact data in final order, block storage laid out
        self.data.clear();
        self.pairs.clear();
        let mut block_len = 0;
        for &k in pair_order.iter() {
            let (key, s, e) = pairs_by_key[k];
            let (bodies, n_bodies) = if key.1 == 0 && key.0 != key.2 {
                ([key.0, key.2], 2)
            } else {
                ([key.0, key.0], 1)
            };
            let start = self.data.len();
            for &i in &order[s..e] {
                self.data
                    .push(contact_data(problem, i, &bodies[..n_bodies]));
            }
            let end = self.data.len();
            let block_offset = block_len;
            if with_blocks {
                let dim = 2 * (end - start);
                block_len += dim * dim;
            }
            self.pairs.push(Pair {
                bodies,
                n_bodies,
                start,
                end,
                block_offset,
            });
        }
        self.blocks.clear();
        self.blocks.resize(block_len, 0.0);
        self.index_active_dofs(problem.compliance.len());
        self.rows.clear();
        self.rows
            .extend(problem.compliance.iter().map(|g| g.nrows()));
        self.dirty.clear();
        self.dirty.resize(problem.compliance.len(), false);
    }

    /// The active boundary DOFs of every particle and each entry's compact DOF; a compact whose
    /// active DOFs changed no longer fits.
    fn index_active_dofs(&mut self, n_particles: usize) {
        self.active.resize_with(n_particles, Vec::new);
        self.next_active.resize_with(n_particles, Vec::new);
        self.next_active.iter_mut().for_each(Vec::clear);
        for d in &self.data {
            for e in d.entries() {
                self.next_active[e.particle].push(e.dof);
            }
        }
        self.compact_stamp.resize(n_particles, None);
        for ((next, active), stamp) in self
            .next_active
            .iter_mut()
            .zip(&mut self.active)
            .zip(&mut self.compact_stamp)
        {
            next.sort_unstable();
            next.dedup();
            if next != active {
                active.clear();
                active.extend_from_slice(next);
                *stamp = None;
            }
        }
        for d in &mut self.data {
            let n = d.n_entries;
            for e in &mut d.entries[..n] {
                let k = self.active[e.particle]
                    .binary_search(&e.dof)
                    .expect("every entry's DOF was indexed above");
                e.cdof = 2 * k;
            }
        }
        self.compact
            .resize_with(n_particles, || DMatrix::zeros(0, 0));
    }

    /// Free velocities and gap terms of every contact (they change with every problem even
    /// when the contact set does not).
    pub fn update_velocities(&mut self, problem: &ContactProblem) {
        for d in &mut self.data {
            let c = &problem.contacts[d.index];
            d.ufree = problem.free_velocity[d.index];
            d.e = problem.gap_velocity(c);
        }
    }

    /// Recompute `W_αα` and `W_PP` from `problem.compliance`: all of them (`changed = None`), or
    /// only those involving a particle `p` with `changed[p]` (`changed.len()` = number of
    /// particles). The same products as a full rebuild, so the result is bit-identical. A full
    /// update keeps the compacts of particles whose compliance stamp and active DOFs are those
    /// they were made from (an exact copy, so also bit-identical).
    pub fn update_numbers(&mut self, problem: &ContactProblem, changed: Option<&[bool]>) {
        let g = problem.compliance;
        let stamps = problem.compliance_stamps;
        let all = changed.is_none();
        if let Some(ch) = changed {
            self.dirty.clear();
            self.dirty.extend_from_slice(ch);
        }
        let dirty = &self.dirty;
        let touched = |p: usize| all || dirty[p];
        // the coloured (parallel) layout computes its numbers in parallel too: every number is
        // written by one task from the same products, so the result does not depend on it
        let parallel = self.coloured;
        if self.with_blocks {
            fill_pair_blocks(
                &self.pairs,
                &self.data,
                g,
                &mut self.blocks,
                0,
                &touched,
                parallel,
            );
        }
        let update_w = |d: &mut ContactData| {
            if d.entries().iter().any(|e| touched(e.particle)) {
                d.w = coupling(d, d, g);
            }
        };
        let stamp_of = |p: usize| stamps.map(|s| s[p]);
        type CompactSlot<'s> = (&'s mut DMatrix<f64>, &'s mut Option<u64>);
        let update_compact =
            |(p, ((gc, made_from), active)): (usize, (CompactSlot, &Vec<usize>))| {
                let fits = made_from.is_some() && *made_from == stamp_of(p);
                let stale = if all { !fits } else { dirty[p] };
                if stale {
                    restrict(&g[p], active, gc);
                    *made_from = stamp_of(p);
                }
            };
        if parallel {
            self.data
                .par_iter_mut()
                .with_min_len(PARALLEL_MIN_CONTACTS)
                .for_each(update_w);
            self.compact
                .par_iter_mut()
                .zip(self.compact_stamp.par_iter_mut())
                .zip(self.active.par_iter())
                .enumerate()
                .with_min_len(PARALLEL_MIN_PARTICLES)
                .for_each(update_compact);
        } else {
            self.data.iter_mut().for_each(update_w);
            self.compact
                .iter_mut()
                .zip(self.compact_stamp.iter_mut())
                .zip(&self.active)
                .enumerate()
                .for_each(update_compact);
        }
    }

    /// Number of schedule units: colours, or pairs.
    pub fn n_units(&self) -> usize {
        if self.coloured {
            self.colour_start.len().saturating_sub(1)
        } else {
            self.pairs.len()
        }
    }

    /// Pairs of a schedule unit.
    pub fn unit_pairs(&self, unit: usize) -> std::ops::Range<usize> {
        if self.coloured {
            self.colour_start[unit]..self.colour_start[unit + 1]
        } else {
            unit..unit + 1
        }
    }
}

/// Contacts per rayon task when the `W_αα` are computed in parallel.
const PARALLEL_MIN_CONTACTS: usize = 256;

/// Pairs per rayon task when the pair blocks are computed in parallel.
const LEAF_BLOCK_PAIRS: usize = 64;

/// `W_PP` of every pair with a touched particle into `blocks` (the block storage from the
/// offset `base` on), split recursively into `rayon::join` tasks when `parallel`: block offsets
/// grow with the pair order, so each half owns a contiguous part of the storage (no allocation).
fn fill_pair_blocks(
    pairs: &[Pair],
    data: &[ContactData],
    g: &[DMatrix<f64>],
    blocks: &mut [f64],
    base: usize,
    touched: &(impl Fn(usize) -> bool + Sync),
    parallel: bool,
) {
    if !parallel || pairs.len() <= LEAF_BLOCK_PAIRS {
        for pair in pairs {
            if pair.bodies[..pair.n_bodies].iter().any(|&p| touched(p)) {
                let dim = 2 * pair.len();
                let start = pair.block_offset - base;
                pair_block(pair, data, g, &mut blocks[start..start + dim * dim]);
            }
        }
        return;
    }
    let mid = pairs.len() / 2;
    let split = pairs[mid].block_offset;
    let (left, right) = blocks.split_at_mut(split - base);
    let (first, second) = pairs.split_at(mid);
    rayon::join(
        || fill_pair_blocks(first, data, g, left, base, touched, true),
        || fill_pair_blocks(second, data, g, right, split, touched, true),
    );
}

/// The dense `W_PP` of one pair, row-major `2m × 2m`.
fn pair_block(pair: &Pair, data: &[ContactData], g: &[DMatrix<f64>], blk: &mut [f64]) {
    let (start, m) = (pair.start, pair.len());
    let dim = 2 * m;
    for a in 0..m {
        for b in 0..m {
            let wab = coupling(&data[start + a], &data[start + b], g);
            for i in 0..2 {
                for j in 0..2 {
                    blk[(2 * a + i) * dim + 2 * b + j] = wab[(i, j)];
                }
            }
        }
    }
}

/// `out = G[D, D]` for the DOFs `D` = {d, d + 1 : d in `first_dofs`}, in that order (resized
/// only when its shape changes).
fn restrict(g: &DMatrix<f64>, first_dofs: &[usize], out: &mut DMatrix<f64>) {
    let m = 2 * first_dofs.len();
    if out.shape() != (m, m) {
        *out = DMatrix::zeros(m, m);
    }
    for (b, &db) in first_dofs.iter().enumerate() {
        for (j, col) in [db, db + 1].into_iter().enumerate() {
            let src = g.column(col);
            let mut dst = out.column_mut(2 * b + j);
            for (a, &da) in first_dofs.iter().enumerate() {
                dst[2 * a] = src[da];
                dst[2 * a + 1] = src[da + 1];
            }
        }
    }
}

fn contact_data(problem: &ContactProblem, index: usize, bodies: &[usize]) -> ContactData {
    let c = &problem.contacts[index];
    let slot = |p: usize| bodies.iter().position(|&b| b == p).unwrap_or(0);
    let mut entries = [Entry::default(); 3];
    entries[0] = Entry {
        particle: c.candidate,
        slot: slot(c.candidate),
        dof: 2 * c.node,
        cdof: 0,
        weight: 1.0,
    };
    let mut n_entries = 1;
    if let Antagonist::Particle {
        particle,
        seg_start,
        seg_end,
        xi,
    } = c.antagonist
    {
        for (k, w) in [(seg_start, 1.0 - xi), (seg_end, xi)] {
            if w != 0.0 {
                entries[n_entries] = Entry {
                    particle,
                    slot: slot(particle),
                    dof: 2 * k,
                    cdof: 0,
                    weight: -w,
                };
                n_entries += 1;
            }
        }
    }
    ContactData {
        index,
        entries,
        n_entries,
        t: c.tangent,
        n: c.normal,
        w: Matrix2::zeros(),
        ufree: problem.free_velocity[index],
        e: problem.gap_velocity(c),
        mu: c.friction,
    }
}

/// Relaxed impulse `ω P_loc + (1 − ω) P_old` (exactly `P_loc` for `ω = 1`).
#[inline]
pub(crate) fn relax(p_old: [f64; 2], p_loc: [f64; 2], omega: f64) -> [f64; 2] {
    if omega == 1.0 {
        p_loc
    } else {
        [
            omega * p_loc[0] + (1.0 - omega) * p_old[0],
            omega * p_loc[1] + (1.0 - omega) * p_old[1],
        ]
    }
}

/// Sweep order generator: the same sequence for the condensed and the stored-Delassus solvers.
#[derive(Debug, Clone)]
pub(crate) struct Schedule {
    rng: SplitMix64,
    order: Vec<usize>,
}

impl Default for Schedule {
    fn default() -> Self {
        Schedule::new(0)
    }
}

impl Schedule {
    pub fn new(seed: u64) -> Self {
        Schedule {
            rng: SplitMix64::new(seed),
            order: Vec::new(),
        }
    }

    /// Restart the sequence of [`Self::new`]`(seed)`, keeping the buffer.
    pub fn reset(&mut self, seed: u64) {
        self.rng = SplitMix64::new(seed);
    }

    /// Unit order of one sweep and whether the sweep runs backward (pairs and contacts within
    /// a pair in reverse).
    pub fn sweep(
        &mut self,
        sweep: usize,
        n_units: usize,
        shuffle: bool,
        direction: super::nlgs::SweepDirection,
    ) -> (&[usize], bool) {
        use super::nlgs::SweepDirection;
        self.order.clear();
        self.order.extend(0..n_units);
        if shuffle {
            self.rng.shuffle(&mut self.order);
        }
        let reverse = match direction {
            SweepDirection::Forward => false,
            SweepDirection::Backward => true,
            SweepDirection::Alternating => sweep % 2 == 1,
        };
        if reverse {
            self.order.reverse();
        }
        (&self.order, reverse)
    }
}

/// Whether sweep `sweep` (0-based) ends with a convergence check.
#[inline]
pub(crate) fn is_check_sweep(sweep: usize, check_every: usize, max_sweeps: usize) -> bool {
    let done = sweep + 1;
    done % check_every == 0 || done == max_sweeps
}

/// LMGC90's convergence sums (`solve_nlgs`, `i_check` branch), accumulated over the contacts
/// of a check sweep.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct CheckSums {
    pub n_active: usize,
    pub sum_dvdv: f64,
    pub max_dvdv: f64,
    pub sum_dvdvrr: f64,
    pub max_dvdvrr: f64,
    pub sum_dvor: f64,
    pub sum_wrr: f64,
    pub sum_wrwr: f64,
}

impl CheckSums {
    /// Add one contact: impulse before (`p_old`) and after (`p_new`) its update, `dv` = the
    /// change of its local velocity caused by the update (`U_old − U_new`), `w` = `W_αα`.
    #[inline]
    pub fn add(&mut self, w: &Matrix2<f64>, p_old: [f64; 2], p_new: [f64; 2], dv: [f64; 2]) {
        let pm = [0.5 * (p_old[0] + p_new[0]), 0.5 * (p_old[1] + p_new[1])];
        let modrl = pm[0] * pm[0] + pm[1] * pm[1];
        if modrl == 0.0 {
            return; // LMGC90 `Nvnish`: vanishing reactions do not count
        }
        let dvdv = dv[0] * dv[0] + dv[1] * dv[1];
        let wo = mat_vec(w, p_old);
        let wn = mat_vec(w, p_new);
        self.n_active += 1;
        self.sum_dvdv += dvdv;
        self.max_dvdv = self.max_dvdv.max(dvdv);
        self.sum_dvdvrr += dvdv * modrl;
        self.max_dvdvrr = self.max_dvdvrr.max(dvdv * modrl);
        self.sum_dvor += pm[0] * dv[0] + pm[1] * dv[1];
        self.sum_wrr += 0.5 * (dot(wo, p_old) + dot(wn, p_new));
        self.sum_wrwr += 0.5 * (dot(wo, wo) + dot(wn, wn));
    }

    pub fn merge(&mut self, o: &CheckSums) {
        self.n_active += o.n_active;
        self.sum_dvdv += o.sum_dvdv;
        self.max_dvdv = self.max_dvdv.max(o.max_dvdv);
        self.sum_dvdvrr += o.sum_dvdvrr;
        self.max_dvdvrr = self.max_dvdvrr.max(o.max_dvdvrr);
        self.sum_dvor += o.sum_dvor;
        self.sum_wrr += o.sum_wrr;
        self.sum_wrwr += o.sum_wrwr;
    }

    pub fn is_finite(&self) -> bool {
        [
            self.sum_dvdv,
            self.sum_dvdvrr,
            self.sum_dvor,
            self.sum_wrr,
            self.sum_wrwr,
        ]
        .iter()
        .all(|x| x.is_finite())
    }

    /// LMGC90 `compute_convergence_norms_nlgs`. With no active contact (or vanishing energy)
    /// every norm is 0 (LMGC90 writes 0.111e-11; its absolute 1e-18 thresholds are replaced by
    /// "strictly positive" because they depend on the unit system).
    pub fn norms(&self, tol: f64) -> super::nlgs::ConvergenceNorms {
        let mut out = super::nlgs::ConvergenceNorms {
            n_active: self.n_active,
            ..Default::default()
        };
        if self.n_active >= 1 && self.sum_wrr > 0.0 && self.sum_wrwr > 0.0 {
            let na = self.n_active as f64;
            let quad_wr = (self.sum_wrwr / na).sqrt();
            let mean_wrr = self.sum_wrr / na;
            out.quad_dv = (self.sum_dvdv / na).sqrt() / (quad_wr * tol);
            out.maxm_dv = self.max_dvdv.sqrt() / (quad_wr * tol);
            out.quad_dvr = (self.sum_dvdvrr / na).sqrt() / (mean_wrr * tol);
            out.maxm_dvr = self.max_dvdvrr.sqrt() / (mean_wrr * tol);
            out.mean_dvor = self.sum_dvor / (self.sum_wrr * tol);
        }
        out
    }
}

#[inline]
pub(crate) fn mat_vec(w: &Matrix2<f64>, p: [f64; 2]) -> [f64; 2] {
    [
        w[(0, 0)] * p[0] + w[(0, 1)] * p[1],
        w[(1, 0)] * p[0] + w[(1, 1)] * p[1],
    ]
}

#[inline]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Natural-map residual summary over all contacts.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct LawResidual {
    pub sum_r2: f64,
    pub sum_p2: f64,
    pub max_r: f64,
    /// Solver-order position of the worst contact.
    pub worst: Option<usize>,
}

impl LawResidual {
    /// Add contact at solver position `pos` with impulse `p` and formal velocity `u_formal`.
    pub fn add(&mut self, pos: usize, d: &ContactData, p: [f64; 2], u_formal: [f64; 2]) {
        let rho = 1.0 / d.w[(1, 1)];
        let r = natural_map_residual(p, u_formal, d.mu, rho);
        let r2 = r[0] * r[0] + r[1] * r[1];
        self.sum_r2 += r2;
        self.sum_p2 += p[0] * p[0] + p[1] * p[1];
        let rn = r2.sqrt();
        let worse = match self.worst {
            None => true,
            Some(_) => rn > self.max_r || (rn.is_nan() && !self.max_r.is_nan()),
        };
        if worse {
            self.max_r = rn;
            self.worst = Some(pos);
        }
    }

    /// `‖r‖ / ‖P‖` (0 when both vanish, +∞ when only `P` does).
    pub fn relative(&self) -> f64 {
        if self.sum_p2 > 0.0 {
            (self.sum_r2 / self.sum_p2).sqrt()
        } else if self.sum_r2 == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    }
}

/// Final status counts.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct StatusCounts {
    pub open: usize,
    pub stick: usize,
    pub slide: usize,
    pub fallback: usize,
}

impl StatusCounts {
    pub fn add(&mut self, s: LocalStatus) {
        match s {
            LocalStatus::Open => self.open += 1,
            LocalStatus::Stick => self.stick += 1,
            LocalStatus::SlideForward | LocalStatus::SlideBackward => self.slide += 1,
            LocalStatus::Fallback => self.fallback += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::Contact;

    fn contact(candidate: usize, node: usize, antagonist: usize) -> Contact {
        Contact {
            candidate,
            node,
            antagonist: Antagonist::Particle {
                particle: antagonist,
                seg_start: node,
                seg_end: (node + 1) % 8,
                xi: 0.5,
            },
            normal: [0.0, 1.0],
            tangent: [1.0, 0.0],
            gap: 0.0,
            friction: 0.0,
            second: false,
        }
    }

    fn order_of(contacts: &[Contact], coloured: bool) -> (Vec<usize>, Prepared) {
        let g: Vec<DMatrix<f64>> = (0..4).map(|_| DMatrix::identity(16, 16)).collect();
        let u = vec![[0.0, 0.0]; contacts.len()];
        let pb = ContactProblem::new(contacts, &g, &u, 1.0);
        let mut prep = Prepared::default();
        prep.build(&pb, coloured, true);
        (prep.data.iter().map(|d| d.index).collect(), prep)
    }

    #[test]
    fn pairs_grouped_and_swept_along_the_boundary() {
        // pair (1,0): nodes 0, 7, 1, 6 -> zone 6, 7, 0, 1 across node 0; pair (2,0): nodes 3, 2
        let cs = [
            contact(1, 0, 0),
            contact(2, 3, 0),
            contact(1, 7, 0),
            contact(1, 1, 0),
            contact(2, 2, 0),
            contact(1, 6, 0),
        ];
        let (order, prep) = order_of(&cs, false);
        let nodes: Vec<usize> = order.iter().map(|&i| cs[i].node).collect();
        assert_eq!(nodes, vec![6, 7, 0, 1, 2, 3]);
        assert_eq!(prep.pairs.len(), 2);
        assert_eq!((prep.pairs[0].start, prep.pairs[0].end), (0, 4));
        // W_PP of the first pair: 8x8, diagonal blocks equal W_aa
        let w00 = prep.blocks[0];
        assert_eq!(w00, prep.data[0].w[(0, 0)]);
        assert_eq!(prep.blocks.len(), 64 + 16);
    }

    #[test]
    fn colouring_separates_pairs_sharing_a_particle() {
        // pairs (1,0), (2,0), (3,2), (3,1): (1,0) and (3,2) can share a colour, and so can
        // (2,0) and (3,1)
        let cs = [
            contact(1, 0, 0),
            contact(2, 0, 0),
            contact(3, 0, 2),
            contact(3, 4, 1),
        ];
        let (_, prep) = order_of(&cs, true);
        assert_eq!(prep.n_units(), 2);
        for unit in 0..prep.n_units() {
            let mut seen = std::collections::HashSet::new();
            for k in prep.unit_pairs(unit) {
                let pair = prep.pairs[k];
                for &b in &pair.bodies[..pair.n_bodies] {
                    assert!(seen.insert(b), "particle {b} twice in colour {unit}");
                }
            }
        }
    }

    /// A symmetric 16 × 16 compliance whose entries all differ, scaled by `scale`.
    fn distinct_compliance(scale: f64) -> DMatrix<f64> {
        DMatrix::from_fn(16, 16, |i, j| {
            scale * (1.0 + (i.max(j) * 17 + i.min(j)) as f64)
        })
    }

    #[test]
    fn a_rebuild_keeps_the_compacts_of_unchanged_compliances_and_only_those() {
        let cs = [contact(1, 0, 0), contact(1, 3, 0), contact(2, 5, 0)];
        let u = vec![[0.0, 0.0]; cs.len()];
        let mut g: Vec<DMatrix<f64>> = (0..4)
            .map(|p| distinct_compliance(1.0 + p as f64))
            .collect();
        let restricted = |g: &DMatrix<f64>, active: &[usize]| {
            let mut out = DMatrix::zeros(0, 0);
            restrict(g, active, &mut out);
            out
        };
        let mut prep = Prepared::default();
        let stamps = [7, 7, 7, 7];
        prep.build(
            &ContactProblem::new(&cs, &g, &u, 1.0).with_compliance_stamps(&stamps),
            false,
            true,
        );
        for (p, gp) in g.iter().enumerate().take(3) {
            assert_eq!(prep.compact[p], restricted(gp, &prep.active[p]));
        }
        // particle 1's G_p rewritten behind unchanged stamps: the stamp is what is trusted, so the
        // old compact is kept (this is what makes the rebuild cheap) ...
        let old_compact_1 = prep.compact[1].clone();
        g[1] = distinct_compliance(10.0);
        g[2] = distinct_compliance(20.0);
        let stamps = [7, 7, 8, 7];
        prep.build(
            &ContactProblem::new(&cs, &g, &u, 1.0).with_compliance_stamps(&stamps),
            false,
            true,
        );
        assert_eq!(prep.compact[1], old_compact_1);
        // ... while a new stamp (particle 2) makes it restrict again
        assert_eq!(prep.compact[2], restricted(&g[2], &prep.active[2]));
        // a changed active set (particle 1 touched at node 4 instead of 3) restricts again too
        let moved = [contact(1, 0, 0), contact(1, 4, 0), contact(2, 5, 0)];
        prep.build(
            &ContactProblem::new(&moved, &g, &u, 1.0).with_compliance_stamps(&stamps),
            false,
            true,
        );
        assert_eq!(prep.active[1], vec![0, 8]);
        assert_eq!(prep.compact[1], restricted(&g[1], &[0, 8]));
        // without stamps every compact is restricted again
        g[0] = distinct_compliance(30.0);
        prep.build(&ContactProblem::new(&moved, &g, &u, 1.0), false, true);
        assert_eq!(prep.compact[0], restricted(&g[0], &prep.active[0]));
    }
}
