//! Sparse LLᵀ factorisation of a particle's iteration matrix with faer.
//!
//! The symbolic analysis (AMD ordering, elimination tree, factor pattern) depends only on the
//! sparsity pattern, which depends only on the mesh connectivity (and element kind). It is done
//! once per pattern in [`SymbolicFactor::new`] and shared through an `Arc` by every
//! [`CholeskyFactor`] of every particle built from the same template; each refactorisation is
//! numeric only.
//!
//! The analysis can be asked to eliminate a given list of DOFs last, in the given order (an AMD
//! ordering of the others first). With a particle's boundary DOFs last, the trailing block L_BB
//! of the factor satisfies L_BB L_BBᵀ = S, the Schur complement of the interior, so the boundary
//! block of A⁻¹ is S⁻¹ = L_BB⁻ᵀ L_BB⁻¹: the boundary compliance is a small dense inverse of a
//! triangle already computed by the factorisation, instead of one sparse solve per boundary DOF.
//!
//! Matrices are given by their upper triangle (row ≤ column) in compressed sparse column form,
//! rows sorted within each column, diagonal present. `values[s]` is the entry in slot `s`.

use crate::error::{GrancdError, Result};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::linalg::cholesky::llt::inverse::{inverse as llt_inverse, inverse_scratch};
use faer::perm::PermRef;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::supernodal::SupernodalLltRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, MatRef, Par, Side};
use nalgebra::DMatrix;
use std::cell::RefCell;
use std::sync::Arc;

/// Which numeric LLᵀ variant the symbolic analysis prepares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FactorVariant {
    /// faer's choice from the flop count per factor entry (default).
    #[default]
    Auto,
    /// Column-by-column (best for very sparse factors).
    Simplicial,
    /// Dense blocks of columns (best for larger fill).
    Supernodal,
    /// Column by column, with an AMD ordering of the nodes (DOFs 2i, 2i + 1 of node i kept
    /// together): the factor is made of 2 × 2 blocks, and solves run over node blocks (one row
    /// index per four entries). For the iteration matrices of 2D meshes, whose solves dominate
    /// a contact step.
    NodePaired,
}

/// Sparsity pattern (upper triangle, CSC) of a symmetric matrix and its symbolic Cholesky
/// analysis. Immutable; share it with `Arc`.
#[derive(Debug)]
pub struct SymbolicFactor {
    pattern: SymbolicSparseColMat<usize>,
    diagonal_slots: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
    /// DOFs eliminated last, in this order (empty: plain AMD ordering of everything).
    trailing: Vec<usize>,
    /// Simplicial factor of 2 × 2 node blocks ([`FactorVariant::NodePaired`]): the layout of
    /// its solves.
    node_blocks: Option<NodeBlockPattern>,
}

/// The pattern of a node-paired factor as its solves read it: per node column, its 2 × 2
/// off-diagonal blocks stored contiguously, one 32-bit row index per block. The simplicial
/// factor keeps two row indices (machine words) per four entries and the two columns of a node
/// in separate runs. The solves stream every factor twice per Newton iteration, so this layout,
/// 4 bytes of index per 32 of values instead of 16, runs the same operations in the same order
/// on fewer bytes.
#[derive(Debug)]
struct NodeBlockPattern {
    /// Node column `i` owns blocks `first[i]..first[i + 1]`.
    first: Vec<u32>,
    /// First row (`2 ×` the row node) of every block.
    rows: Vec<u32>,
    /// Elimination order, new → old (`None`: the identity).
    perm: Option<Vec<u32>>,
}

impl NodeBlockPattern {
    fn new(
        col_ptr: &[usize],
        row_idx: &[usize],
        perm: Option<&[usize]>,
    ) -> Result<NodeBlockPattern> {
        let n = col_ptr.len() - 1;
        let narrow = |x: usize| {
            u32::try_from(x).map_err(|_| {
                GrancdError::InvalidInput(format!(
                    "a node-paired factor of {n} DOFs with {} entries is too large for 32-bit \
                     indices",
                    row_idx.len()
                ))
            })
        };
        let mut first = vec![0];
        let mut rows = Vec::with_capacity(row_idx.len() / 4);
        for j in (0..n).step_by(2) {
            let (b, c) = (col_ptr[j + 1], col_ptr[j + 2]);
            for r in row_idx[b + 1..c].chunks_exact(2) {
                rows.push(narrow(r[0])?);
            }
            first.push(narrow(rows.len())?);
        }
        let perm = perm
            .map(|p| p.iter().map(|&x| narrow(x)).collect::<Result<Vec<u32>>>())
            .transpose()?;
        Ok(NodeBlockPattern { first, rows, perm })
    }
}

fn factorisation_failed(detail: String) -> GrancdError {
    GrancdError::FactorisationFailed {
        step: None,
        particle: None,
        detail,
    }
}

/// Elimination order (forward: new → old, inverse: old → new) with `trailing` last in the given
/// order and an AMD ordering of the remaining DOFs, computed on their own submatrix, first.
fn trailing_last_ordering(
    pattern: SymbolicSparseColMatRef<'_, usize>,
    trailing: &[usize],
) -> Result<(Vec<usize>, Vec<usize>)> {
    let n = pattern.nrows();
    const NONE: usize = usize::MAX;
    // old index → position among the leading DOFs (NONE for trailing ones)
    let mut lead_of = vec![0usize; n];
    for &d in trailing {
        if d >= n || lead_of[d] == NONE {
            return Err(GrancdError::InvalidInput(format!(
                "trailing DOF {d} repeated or outside a matrix of size {n}"
            )));
        }
        lead_of[d] = NONE;
    }
    let mut lead = Vec::with_capacity(n - trailing.len());
    for (d, l) in lead_of.iter_mut().enumerate() {
        if *l != NONE {
            *l = lead.len();
            lead.push(d);
        }
    }
    let n_lead = lead.len();
    let mut col_ptr = Vec::with_capacity(n_lead + 1);
    let mut row_idx = Vec::new();
    col_ptr.push(0);
    for &d in &lead {
        let rows = &pattern.row_idx()[pattern.col_ptr()[d]..pattern.col_ptr()[d + 1]];
        // rows are sorted and `lead_of` is increasing on leading DOFs, so these stay sorted
        row_idx.extend(rows.iter().map(|&r| lead_of[r]).filter(|&r| r != NONE));
        col_ptr.push(row_idx.len());
    }
    let mut fwd = vec![0usize; n];
    let mut inv = vec![0usize; n];
    if n_lead > 0 {
        let sub = SymbolicSparseColMatRef::new_checked(n_lead, n_lead, &col_ptr, None, &row_idx);
        let mut mem = MemBuffer::new(amd::order_maybe_unsorted_scratch::<usize>(
            n_lead,
            row_idx.len(),
        ));
        amd::order_maybe_unsorted(
            &mut fwd[..n_lead],
            &mut inv[..n_lead],
            sub,
            amd::Control::default(),
            MemStack::new(&mut mem),
        )
        .map_err(|e| factorisation_failed(format!("AMD ordering failed: {e:?}")))?;
    }
    for f in &mut fwd[..n_lead] {
        *f = lead[*f];
    }
    fwd[n_lead..].copy_from_slice(trailing);
    for (new, &old) in fwd.iter().enumerate() {
        inv[old] = new;
    }
    Ok((fwd, inv))
}

/// Column pointers and row indices of per-column row lists (sorted and deduplicated in place).
fn compress_columns(cols: &mut [Vec<usize>]) -> (Vec<usize>, Vec<usize>) {
    let mut col_ptr = Vec::with_capacity(cols.len() + 1);
    let mut row_idx = Vec::new();
    col_ptr.push(0);
    for col in cols {
        col.sort_unstable();
        col.dedup();
        row_idx.extend_from_slice(col);
        col_ptr.push(row_idx.len());
    }
    (col_ptr, row_idx)
}

/// Elimination order (forward: new → old, inverse: old → new) of an AMD ordering of the node
/// graph (node i owns DOFs 2i and 2i + 1; n even), each node's two DOFs consecutive.
fn node_paired_ordering(
    pattern: SymbolicSparseColMatRef<'_, usize>,
) -> Result<(Vec<usize>, Vec<usize>)> {
    let n = pattern.nrows();
    if n % 2 != 0 {
        return Err(GrancdError::InvalidInput(format!(
            "a node-paired factor needs an even matrix size, got {n}"
        )));
    }
    let nodes = n / 2;
    let mut cols: Vec<Vec<usize>> = (0..nodes).map(|i| vec![i]).collect();
    for c in 0..n {
        for &r in &pattern.row_idx()[pattern.col_ptr()[c]..pattern.col_ptr()[c + 1]] {
            let (lo, hi) = ((r / 2).min(c / 2), (r / 2).max(c / 2));
            cols[hi].push(lo);
        }
    }
    let (col_ptr, row_idx) = compress_columns(&mut cols);
    let graph = SymbolicSparseColMatRef::new_checked(nodes, nodes, &col_ptr, None, &row_idx);
    let (mut node_fwd, mut node_inv) = (vec![0usize; nodes], vec![0usize; nodes]);
    let mut mem = MemBuffer::new(amd::order_scratch::<usize>(nodes, row_idx.len()));
    amd::order(
        &mut node_fwd,
        &mut node_inv,
        graph,
        amd::Control::default(),
        MemStack::new(&mut mem),
    )
    .map_err(|e| factorisation_failed(format!("AMD ordering of the nodes failed: {e:?}")))?;
    let fwd: Vec<usize> = node_fwd.iter().flat_map(|&i| [2 * i, 2 * i + 1]).collect();
    let mut inv = vec![0usize; n];
    for (new, &old) in fwd.iter().enumerate() {
        inv[old] = new;
    }
    Ok((fwd, inv))
}

/// Whether a simplicial factor pattern is made of 2 × 2 node blocks: for every even column j,
/// column j holds rows j, j + 1, then the rows of column j + 1 after its diagonal, and those come
/// in pairs 2i, 2i + 1. The node-block solve relies on exactly this.
fn is_node_paired(col_ptr: &[usize], row_idx: &[usize]) -> bool {
    let n = col_ptr.len() - 1;
    n % 2 == 0
        && (0..n).step_by(2).all(|j| {
            let (a, b, c) = (col_ptr[j], col_ptr[j + 1], col_ptr[j + 2]);
            let (first, second) = (&row_idx[a..b], &row_idx[b..c]);
            first.len() == second.len() + 1
                && first[..2] == [j, j + 1]
                && second[0] == j + 1
                && first[2..] == second[1..]
                && second[1..]
                    .chunks(2)
                    .all(|p| p.len() == 2 && p[0] % 2 == 0 && p[1] == p[0] + 1)
        })
}

impl SymbolicFactor {
    /// Build the pattern from a list of (row, column) positions of a symmetric matrix of size `n`
    /// (either triangle, duplicates allowed; the diagonal is always included) and run the
    /// symbolic analysis with an AMD ordering.
    pub fn from_entries(
        n: usize,
        entries: impl IntoIterator<Item = (usize, usize)>,
    ) -> Result<Self> {
        Self::from_entries_with_trailing(n, entries, &[])
    }

    /// [`SymbolicFactor::from_entries`] with the DOFs `trailing` eliminated last, in the given
    /// order (see [`SymbolicFactor::from_upper_csc_ordered`]).
    pub fn from_entries_with_trailing(
        n: usize,
        entries: impl IntoIterator<Item = (usize, usize)>,
        trailing: &[usize],
    ) -> Result<Self> {
        let mut cols: Vec<Vec<usize>> = (0..n).map(|j| vec![j]).collect();
        for (r, c) in entries {
            if r >= n || c >= n {
                return Err(GrancdError::InvalidInput(format!(
                    "pattern entry ({r}, {c}) outside a {n}×{n} matrix"
                )));
            }
            let (lo, hi) = if r <= c { (r, c) } else { (c, r) };
            cols[hi].push(lo);
        }
        let (col_ptr, row_idx) = compress_columns(&mut cols);
        Self::from_upper_csc_ordered(n, col_ptr, row_idx, FactorVariant::Auto, trailing)
    }

    /// Build from an upper-triangular CSC pattern (rows sorted and unique in each column, every
    /// diagonal entry present).
    pub fn from_upper_csc(n: usize, col_ptr: Vec<usize>, row_idx: Vec<usize>) -> Result<Self> {
        Self::from_upper_csc_with(n, col_ptr, row_idx, FactorVariant::Auto)
    }

    /// [`SymbolicFactor::from_upper_csc`] with an explicit factorisation variant.
    pub fn from_upper_csc_with(
        n: usize,
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
        variant: FactorVariant,
    ) -> Result<Self> {
        Self::from_upper_csc_ordered(n, col_ptr, row_idx, variant, &[])
    }

    /// [`SymbolicFactor::from_upper_csc_with`] with the DOFs `trailing` (distinct) eliminated
    /// last, in the given order, after an AMD ordering of the other DOFs. Empty `trailing` is a
    /// plain AMD ordering of the whole matrix.
    pub fn from_upper_csc_ordered(
        n: usize,
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
        variant: FactorVariant,
        trailing: &[usize],
    ) -> Result<Self> {
        if n == 0 {
            return Err(GrancdError::InvalidInput("empty matrix pattern".into()));
        }
        if col_ptr.len() != n + 1 || col_ptr[0] != 0 || col_ptr[n] != row_idx.len() {
            return Err(GrancdError::InvalidInput(format!(
                "malformed CSC pattern: {} column pointers for n = {n}, {} row indices",
                col_ptr.len(),
                row_idx.len()
            )));
        }
        let mut diagonal_slots = Vec::with_capacity(n);
        for j in 0..n {
            let (s, e) = (col_ptr[j], col_ptr[j + 1]);
            if s > e {
                return Err(GrancdError::InvalidInput(format!(
                    "CSC column pointers decrease at column {j}"
                )));
            }
            let rows = &row_idx[s..e];
            if rows.windows(2).any(|w| w[0] >= w[1]) || rows.iter().any(|&r| r > j) {
                return Err(GrancdError::InvalidInput(format!(
                    "column {j} of the upper-triangular pattern has unsorted, repeated or \
                     below-diagonal rows"
                )));
            }
            if rows.last() != Some(&j) {
                return Err(GrancdError::InvalidInput(format!(
                    "column {j} of the pattern has no diagonal entry"
                )));
            }
            diagonal_slots.push(e - 1);
        }
        let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: match variant {
                FactorVariant::Auto => SupernodalThreshold::AUTO,
                FactorVariant::Simplicial | FactorVariant::NodePaired => {
                    SupernodalThreshold::FORCE_SIMPLICIAL
                }
                FactorVariant::Supernodal => SupernodalThreshold::FORCE_SUPERNODAL,
            },
            ..Default::default()
        };
        let symbolic = if variant == FactorVariant::NodePaired {
            if !trailing.is_empty() {
                return Err(GrancdError::InvalidInput(
                    "a node-paired factor has no trailing DOFs".into(),
                ));
            }
            let (fwd, inv) = node_paired_ordering(pattern.as_ref())?;
            factorize_symbolic_cholesky(
                pattern.as_ref(),
                Side::Upper,
                SymmetricOrdering::Custom(PermRef::new_checked(&fwd, &inv, n)),
                params,
            )
        } else if trailing.is_empty() {
            factorize_symbolic_cholesky(
                pattern.as_ref(),
                Side::Upper,
                SymmetricOrdering::Amd,
                params,
            )
        } else {
            let (fwd, inv) = trailing_last_ordering(pattern.as_ref(), trailing)?;
            factorize_symbolic_cholesky(
                pattern.as_ref(),
                Side::Upper,
                SymmetricOrdering::Custom(PermRef::new_checked(&fwd, &inv, n)),
                params,
            )
        }
        .map_err(|e| factorisation_failed(format!("symbolic analysis failed: {e:?}")))?;
        let node_paired = match symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(l) => {
                variant == FactorVariant::NodePaired && is_node_paired(l.col_ptr(), l.row_idx())
            }
            SymbolicCholeskyRaw::Supernodal(_) => false,
        };
        let node_blocks = match (node_paired, symbolic.raw()) {
            (true, SymbolicCholeskyRaw::Simplicial(l)) => Some(NodeBlockPattern::new(
                l.col_ptr(),
                l.row_idx(),
                symbolic.perm().map(|p| p.arrays().0),
            )?),
            _ => None,
        };
        if variant == FactorVariant::NodePaired && !node_paired {
            return Err(factorisation_failed(
                "the pattern's factor is not made of 2 × 2 node blocks (DOFs 2i, 2i + 1 of a \
                 node must share their couplings)"
                    .into(),
            ));
        }
        Ok(SymbolicFactor {
            pattern,
            diagonal_slots,
            symbolic,
            trailing: trailing.to_vec(),
            node_blocks,
        })
    }

    /// Matrix size.
    pub fn n(&self) -> usize {
        self.pattern.nrows()
    }
    /// Number of stored (upper-triangle) entries, i.e. the length of a values vector.
    pub fn nnz(&self) -> usize {
        self.pattern.row_idx().len()
    }
    /// Whether solves run over 2 × 2 node blocks ([`FactorVariant::NodePaired`]).
    pub fn is_node_paired(&self) -> bool {
        self.node_blocks.is_some()
    }

    /// Whether the numeric factorisation is supernodal (otherwise simplicial).
    pub fn is_supernodal(&self) -> bool {
        matches!(self.symbolic.raw(), SymbolicCholeskyRaw::Supernodal(_))
    }
    /// The same pattern and trailing DOFs analysed for another factorisation variant.
    pub fn with_variant(&self, variant: FactorVariant) -> Result<Self> {
        self.with_ordering(variant, &self.trailing)
    }
    /// The same pattern analysed for another variant and another list of trailing DOFs (empty:
    /// plain AMD ordering).
    pub fn with_ordering(&self, variant: FactorVariant, trailing: &[usize]) -> Result<Self> {
        Self::from_upper_csc_ordered(
            self.n(),
            self.col_ptr().to_vec(),
            self.row_idx().to_vec(),
            variant,
            trailing,
        )
    }
    /// The DOFs eliminated last, in elimination order (empty for a plain AMD ordering).
    pub fn trailing(&self) -> &[usize] {
        &self.trailing
    }
    /// Number of stored entries of the Cholesky factor L.
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }
    pub fn col_ptr(&self) -> &[usize] {
        self.pattern.col_ptr()
    }
    pub fn row_idx(&self) -> &[usize] {
        self.pattern.row_idx()
    }
    /// Slot of the diagonal entry (j, j).
    pub fn diagonal_slot(&self, j: usize) -> usize {
        self.diagonal_slots[j]
    }
    /// Slot of entry (r, c) (either order), if it is in the pattern.
    pub fn slot(&self, r: usize, c: usize) -> Option<usize> {
        let (lo, hi) = if r <= c { (r, c) } else { (c, r) };
        if hi >= self.n() {
            return None;
        }
        let (s, e) = (self.col_ptr()[hi], self.col_ptr()[hi + 1]);
        self.row_idx()[s..e].binary_search(&lo).ok().map(|k| s + k)
    }

    /// y = A x for the symmetric matrix whose upper triangle is `values`.
    pub fn symmetric_matvec(&self, values: &[f64], x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.n() {
            let range = self.col_ptr()[j]..self.col_ptr()[j + 1];
            for (&i, &a) in self.row_idx()[range.clone()].iter().zip(&values[range]) {
                y[i] += a * x[j];
                if i != j {
                    y[j] += a * x[i];
                }
            }
        }
    }

    /// Dense copy of the symmetric matrix whose upper triangle is `values` (for tests).
    pub fn to_dense(&self, values: &[f64]) -> DMatrix<f64> {
        let n = self.n();
        let mut a = DMatrix::zeros(n, n);
        for j in 0..n {
            let range = self.col_ptr()[j]..self.col_ptr()[j + 1];
            for (&i, &v) in self.row_idx()[range.clone()].iter().zip(&values[range]) {
                a[(i, j)] = v;
                a[(j, i)] = v;
            }
        }
        a
    }
}

/// Numeric LLᵀ factor of one matrix with a shared [`SymbolicFactor`].
pub struct CholeskyFactor {
    symbolic: Arc<SymbolicFactor>,
    l_values: Vec<f64>,
    /// Node-paired factor: per node column `j = 2i`, `[1 / L_jj, 1 / L_j+1,j+1, L_j+1,j]` (solves
    /// multiply instead of dividing), and its off-diagonal blocks `[L_rj, L_r+1,j, L_r,j+1,
    /// L_r+1,j+1]` in the order of [`NodeBlockPattern`].
    node_diagonal: Vec<[f64; 3]>,
    node_values: Vec<[f64; 4]>,
    factored: bool,
    refactorisations: usize,
    factor_scratch: MemBuffer,
}

impl std::fmt::Debug for CholeskyFactor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CholeskyFactor")
            .field("n", &self.symbolic.n())
            .field("factor_nnz", &self.symbolic.factor_nnz())
            .field("factored", &self.factored)
            .field("refactorisations", &self.refactorisations)
            .finish()
    }
}

impl Clone for CholeskyFactor {
    fn clone(&self) -> Self {
        CholeskyFactor {
            symbolic: Arc::clone(&self.symbolic),
            l_values: self.l_values.clone(),
            node_diagonal: self.node_diagonal.clone(),
            node_values: self.node_values.clone(),
            factored: self.factored,
            refactorisations: self.refactorisations,
            factor_scratch: MemBuffer::new(Self::factor_scratch_req(&self.symbolic)),
        }
    }
}

impl CholeskyFactor {
    fn factor_scratch_req(symbolic: &SymbolicFactor) -> StackReq {
        symbolic
            .symbolic
            .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
    }

    fn solve_scratch_req(&self, n_rhs: usize) -> StackReq {
        self.symbolic
            .symbolic
            .solve_in_place_scratch::<f64>(n_rhs, Par::Seq)
            .or(StackReq::new::<f64>(self.symbolic.n()))
    }

    /// An empty (not yet factored) factor for matrices with the given pattern.
    pub fn new(symbolic: Arc<SymbolicFactor>) -> Self {
        let factor_scratch = MemBuffer::new(Self::factor_scratch_req(&symbolic));
        CholeskyFactor {
            l_values: vec![0.0; symbolic.factor_nnz()],
            node_diagonal: Vec::new(),
            node_values: Vec::new(),
            symbolic,
            factored: false,
            refactorisations: 0,
            factor_scratch,
        }
    }

    /// The shared symbolic analysis.
    pub fn symbolic(&self) -> &Arc<SymbolicFactor> {
        &self.symbolic
    }
    /// Whether the last [`CholeskyFactor::refactor`] succeeded.
    pub fn is_factored(&self) -> bool {
        self.factored
    }
    /// Number of successful numeric factorisations so far.
    pub fn refactorisations(&self) -> usize {
        self.refactorisations
    }

    /// Numeric factorisation of the matrix whose upper triangle is `values` (slots of the shared
    /// pattern). A matrix that is not numerically SPD (or has non-finite entries) gives
    /// [`GrancdError::FactorisationFailed`] and leaves the factor unusable until the next
    /// successful call.
    pub fn refactor(&mut self, values: &[f64]) -> Result<()> {
        self.factored = false;
        let sym = &self.symbolic;
        if values.len() != sym.nnz() {
            return Err(GrancdError::InvalidInput(format!(
                "{} matrix values for a pattern with {} entries",
                values.len(),
                sym.nnz()
            )));
        }
        if let Some(s) = values.iter().position(|v| !v.is_finite()) {
            return Err(factorisation_failed(format!(
                "matrix entry in slot {s} is not finite ({})",
                values[s]
            )));
        }
        let a = SparseColMatRef::new(sym.pattern.as_ref(), values);
        sym.symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.l_values,
                a,
                Side::Upper,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut self.factor_scratch),
                Default::default(),
            )
            .map_err(|e| {
                factorisation_failed(format!("matrix is not positive definite ({e:?})"))
            })?;
        if let (true, SymbolicCholeskyRaw::Simplicial(l)) =
            (sym.is_node_paired(), sym.symbolic.raw())
        {
            let (cp, lv) = (l.col_ptr(), &self.l_values);
            self.node_diagonal.clear();
            self.node_values.clear();
            for j in (0..sym.n()).step_by(2) {
                let (a, b, c) = (cp[j], cp[j + 1], cp[j + 2]);
                self.node_diagonal
                    .push([1.0 / lv[a], 1.0 / lv[b], lv[a + 1]]);
                let col0 = lv[a + 2..b].chunks_exact(2);
                let col1 = lv[b + 1..c].chunks_exact(2);
                self.node_values
                    .extend(col0.zip(col1).map(|(l0, l1)| [l0[0], l0[1], l1[0], l1[1]]));
            }
        }
        self.factored = true;
        self.refactorisations += 1;
        Ok(())
    }

    fn require_factored(&self) -> Result<()> {
        if self.factored {
            Ok(())
        } else {
            Err(factorisation_failed(
                "solve requested without a successful factorisation".into(),
            ))
        }
    }

    /// Workspace that [`CholeskyFactor::solve_in_place_with`] needs for one right-hand side.
    pub fn single_solve_scratch(&self) -> StackReq {
        self.solve_scratch_req(1)
    }

    /// Overwrite `rhs` (length n) with A⁻¹ rhs using the caller's workspace (at least
    /// [`CholeskyFactor::single_solve_scratch`]), so that repeated solves do not allocate.
    pub fn solve_in_place_with(&self, rhs: &mut [f64], stack: &mut MemStack) -> Result<()> {
        self.require_factored()?;
        let n = self.symbolic.n();
        if rhs.len() != n {
            return Err(GrancdError::InvalidInput(format!(
                "right-hand side of length {}, expected {n}",
                rhs.len()
            )));
        }
        if let Some(blocks) = &self.symbolic.node_blocks {
            let (mut x, _) = stack.make_with::<f64>(n, |_| 0.0);
            self.node_block_solve(blocks, rhs, &mut x);
            return Ok(());
        }
        let llt = LltRef::new(&self.symbolic.symbolic, &self.l_values);
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            Par::Seq,
            stack,
        );
        Ok(())
    }

    /// rhs ← A⁻¹ rhs for a node-paired simplicial factor P A Pᵀ = L Lᵀ, with `x` (length n) as
    /// the permuted work vector. Columns 2i, 2i + 1 of L share their rows below the 2 × 2
    /// diagonal block, so each off-diagonal block is four multiply-adds for one row index.
    fn node_block_solve(&self, blocks: &NodeBlockPattern, rhs: &mut [f64], x: &mut [f64]) {
        let NodeBlockPattern { first, rows, perm } = blocks;
        let (diagonal, values) = (&self.node_diagonal[..], &self.node_values[..]);
        match perm {
            Some(fwd) => x
                .iter_mut()
                .zip(fwd)
                .for_each(|(xi, &old)| *xi = rhs[old as usize]),
            None => x.copy_from_slice(rhs),
        }
        let node_blocks = |i: usize| {
            let range = first[i] as usize..first[i + 1] as usize;
            rows[range.clone()].iter().zip(&values[range])
        };
        // L y = P rhs, by node columns
        for (i, &[d0, d1, l10]) in diagonal.iter().enumerate() {
            let j = 2 * i;
            let y0 = x[j] * d0;
            let y1 = (x[j + 1] - l10 * y0) * d1;
            x[j] = y0;
            x[j + 1] = y1;
            for (&r, l) in node_blocks(i) {
                let pair = &mut x[r as usize..r as usize + 2];
                pair[0] -= l[0] * y0 + l[2] * y1;
                pair[1] -= l[1] * y0 + l[3] * y1;
            }
        }
        // Lᵀ z = y, by node rows from the last
        for (i, &[d0, d1, l10]) in diagonal.iter().enumerate().rev() {
            let j = 2 * i;
            let (mut s0, mut s1) = (x[j], x[j + 1]);
            for (&r, l) in node_blocks(i) {
                let pair = &x[r as usize..r as usize + 2];
                s0 -= l[0] * pair[0] + l[1] * pair[1];
                s1 -= l[2] * pair[0] + l[3] * pair[1];
            }
            let z1 = s1 * d1;
            x[j + 1] = z1;
            x[j] = (s0 - l10 * z1) * d0;
        }
        match perm {
            Some(fwd) => x
                .iter()
                .zip(fwd)
                .for_each(|(&xi, &old)| rhs[old as usize] = xi),
            None => rhs.copy_from_slice(x),
        }
    }

    /// Overwrite `rhs` (length n) with A⁻¹ rhs.
    pub fn solve_in_place(&self, rhs: &mut [f64]) -> Result<()> {
        self.solve_many_in_place(rhs, 1)
    }

    /// Overwrite the column-major n × `n_rhs` block `rhs` with A⁻¹ rhs.
    pub fn solve_many_in_place(&self, rhs: &mut [f64], n_rhs: usize) -> Result<()> {
        self.require_factored()?;
        let n = self.symbolic.n();
        if rhs.len() != n * n_rhs {
            return Err(GrancdError::InvalidInput(format!(
                "right-hand side of length {} for {n_rhs} columns of size {n}",
                rhs.len()
            )));
        }
        if n_rhs == 0 {
            return Ok(());
        }
        let mut scratch = MemBuffer::new(self.solve_scratch_req(n_rhs));
        let llt = LltRef::new(&self.symbolic.symbolic, &self.l_values);
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, n_rhs),
            Par::Seq,
            MemStack::new(&mut scratch),
        );
        Ok(())
    }

    /// Boundary compliance G = B A⁻¹ Bᵀ for the boundary node list `boundary` (mesh node
    /// indices, in boundary order): G[(2k+i, 2l+j)] = (A⁻¹)[(2b_k+i, 2b_l+j)], i.e. boundary node
    /// k owns rows/columns 2k (x) and 2k+1 (y). Exactly symmetric (the contact solver relies on
    /// it). Taken from the trailing block of the factor when the symbolic analysis put exactly
    /// these DOFs last in this order (see [`CholeskyFactor::uses_trailing_block`]), otherwise by
    /// [`CholeskyFactor::boundary_compliance_by_solves`].
    pub fn boundary_compliance(&self, boundary: &[usize]) -> Result<DMatrix<f64>> {
        let mut g = DMatrix::zeros(0, 0);
        self.boundary_compliance_into(boundary, &mut g)?;
        Ok(g)
    }

    /// [`CholeskyFactor::boundary_compliance`] written into `g` (resized only if its shape is
    /// not 2 n_b × 2 n_b, so a reused matrix costs no allocation).
    pub fn boundary_compliance_into(&self, boundary: &[usize], g: &mut DMatrix<f64>) -> Result<()> {
        self.require_factored()?;
        if !self.uses_trailing_block(boundary) {
            *g = self.boundary_compliance_by_solves(boundary)?;
            return Ok(());
        }
        let m = 2 * boundary.len();
        if g.shape() != (m, m) {
            *g = DMatrix::zeros(m, m);
        }
        DENSE_SCRATCH.with(|cell| {
            let mut cell = cell.borrow_mut();
            if cell.as_ref().is_none_or(|sc| sc.dim < m) {
                *cell = Some(DenseScratch {
                    dim: m,
                    l: vec![0.0; m * m],
                    stack: MemBuffer::new(inverse_scratch::<f64>(m, Par::Seq)),
                });
            }
            let sc = cell.as_mut().expect("scratch allocated above");
            let l = match self.trailing_supernode_block(m) {
                Some(block) => block,
                None => {
                    let l = &mut sc.l[..m * m];
                    self.copy_trailing_factor(l, m);
                    MatRef::from_column_major_slice(l, m, m)
                }
            };
            llt_inverse(
                MatMut::from_column_major_slice_mut(g.as_mut_slice(), m, m),
                l,
                Par::Seq,
                MemStack::new(&mut sc.stack),
            );
        });
        // only the lower triangle was computed; mirroring makes G exactly symmetric
        for c in 1..m {
            for r in 0..c {
                g[(r, c)] = g[(c, r)];
            }
        }
        Ok(())
    }

    /// Whether [`CholeskyFactor::boundary_compliance`] of `boundary` reads the trailing block of
    /// the factor (the symbolic analysis ordered exactly the DOFs 2b_k, 2b_k+1 last, in boundary
    /// order), rather than solving for every boundary DOF.
    pub fn uses_trailing_block(&self, boundary: &[usize]) -> bool {
        let t = self.symbolic.trailing();
        !t.is_empty()
            && t.len() == 2 * boundary.len()
            && boundary
                .iter()
                .zip(t.chunks_exact(2))
                .all(|(&b, d)| d[0] == 2 * b && d[1] == 2 * b + 1)
    }

    /// The trailing m × m block of L as a view into the factor, when it lies in the diagonal block
    /// of the last supernode (the usual case: the boundary block is dense, so its columns form
    /// one supernode). Only its lower triangle is meaningful.
    fn trailing_supernode_block(&self, m: usize) -> Option<MatRef<'_, f64>> {
        let SymbolicCholeskyRaw::Supernodal(s) = self.symbolic.symbolic.raw() else {
            return None;
        };
        let n = self.symbolic.n();
        let node = SupernodalLltRef::new(s, &self.l_values).supernode(s.n_supernodes() - 1);
        let val = node.val();
        let start = node.start();
        (start + m <= n && start + val.ncols() == n).then(|| {
            let k = n - m - start;
            val.submatrix(k, k, m, m)
        })
    }

    /// Dense lower triangle of the trailing m × m block of L (column-major into `l`, the strict
    /// upper part zeroed).
    fn copy_trailing_factor(&self, l: &mut [f64], m: usize) {
        l.fill(0.0);
        let n = self.symbolic.n();
        let first = n - m;
        match self.symbolic.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                let (col_ptr, row_idx) = (s.col_ptr(), s.row_idx());
                for j in first..n {
                    let col = &mut l[(j - first) * m..(j - first + 1) * m];
                    for p in col_ptr[j]..col_ptr[j + 1] {
                        col[row_idx[p] - first] = self.l_values[p];
                    }
                }
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                let llt = SupernodalLltRef::new(s, &self.l_values);
                // supernodes are consecutive column ranges, so scan back from the last one
                for sn in (0..s.n_supernodes()).rev() {
                    let node = llt.supernode(sn);
                    let (start, val, pattern) = (node.start(), node.val(), node.pattern());
                    let ncols = val.ncols();
                    if start + ncols <= first {
                        break;
                    }
                    for c in first.saturating_sub(start)..ncols {
                        let col = &mut l[(start + c - first) * m..(start + c - first + 1) * m];
                        for r in c..ncols {
                            col[start + r - first] = val[(r, c)];
                        }
                        for (p, &i) in pattern.iter().enumerate() {
                            col[i - first] = val[(ncols + p, c)];
                        }
                    }
                }
            }
        }
    }

    /// Boundary compliance by one multi-RHS solve on the unit columns of the boundary DOFs, then
    /// symmetrised (the two triangles agree to round-off). Works with any ordering; the reference
    /// for the trailing-block path.
    pub fn boundary_compliance_by_solves(&self, boundary: &[usize]) -> Result<DMatrix<f64>> {
        self.require_factored()?;
        let n = self.symbolic.n();
        let dofs: Vec<usize> = boundary.iter().flat_map(|&b| [2 * b, 2 * b + 1]).collect();
        if let Some(&d) = dofs.iter().find(|&&d| d >= n) {
            return Err(GrancdError::InvalidInput(format!(
                "boundary DOF {d} outside a matrix of size {n}"
            )));
        }
        let m = dofs.len();
        let mut x = vec![0.0; n * m];
        for (col, &d) in dofs.iter().enumerate() {
            x[col * n + d] = 1.0;
        }
        self.solve_many_in_place(&mut x, m)?;
        let mut g = DMatrix::from_fn(m, m, |r, c| x[c * n + dofs[r]]);
        for c in 0..m {
            for r in 0..c {
                let s = 0.5 * (g[(r, c)] + g[(c, r)]);
                g[(r, c)] = s;
                g[(c, r)] = s;
            }
        }
        Ok(g)
    }
}

/// Per-thread dense workspace of the trailing-block compliance: factors are used from rayon
/// workers through `&self`, and a 2n_b × 2n_b buffer per call would cost an allocation (and, at
/// this size, fresh pages) comparable to the arithmetic.
struct DenseScratch {
    dim: usize,
    l: Vec<f64>,
    stack: MemBuffer,
}

thread_local! {
    static DENSE_SCRATCH: RefCell<Option<DenseScratch>> = const { RefCell::new(None) };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1D Laplacian-like tridiagonal SPD matrix plus a long-range coupling.
    fn test_matrix(n: usize) -> (Arc<SymbolicFactor>, Vec<f64>) {
        let mut entries = Vec::new();
        for i in 0..n - 1 {
            entries.push((i, i + 1));
        }
        entries.push((0, n - 1));
        let sym = Arc::new(SymbolicFactor::from_entries(n, entries).unwrap());
        let mut v = vec![0.0; sym.nnz()];
        for i in 0..n {
            v[sym.diagonal_slot(i)] = 4.0 + i as f64 * 0.1;
            if i + 1 < n {
                v[sym.slot(i, i + 1).unwrap()] = -1.0;
            }
        }
        v[sym.slot(n - 1, 0).unwrap()] = 0.5;
        (sym, v)
    }

    #[test]
    fn solve_matches_dense() {
        let (sym, v) = test_matrix(12);
        let mut f = CholeskyFactor::new(sym.clone());
        f.refactor(&v).unwrap();
        let a = sym.to_dense(&v);
        let b: Vec<f64> = (0..12).map(|i| (i as f64).sin()).collect();
        let mut x = b.clone();
        f.solve_in_place(&mut x).unwrap();
        let r = &a * nalgebra::DVector::from_vec(x) - nalgebra::DVector::from_vec(b);
        assert!(r.amax() < 1e-14);
        assert_eq!(f.refactorisations(), 1);
    }

    #[test]
    fn indefinite_and_nonfinite_fail() {
        let (sym, mut v) = test_matrix(8);
        let mut f = CholeskyFactor::new(sym.clone());
        v[sym.diagonal_slot(3)] = -1.0;
        assert!(matches!(
            f.refactor(&v),
            Err(GrancdError::FactorisationFailed { .. })
        ));
        assert!(!f.is_factored());
        assert!(f.solve_in_place(&mut [0.0; 8]).is_err());
        v[sym.diagonal_slot(3)] = f64::NAN;
        assert!(matches!(
            f.refactor(&v),
            Err(GrancdError::FactorisationFailed { .. })
        ));
    }

    #[test]
    fn trailing_block_view_matches_copy() {
        use crate::fem::{Body, BodyOptions, Mesh};
        use crate::material::NeoHookean;
        let body = Body::new(
            Mesh::polar_disk(0.012, 16).unwrap(),
            NeoHookean::new(0.45e6, 0.34).unwrap(),
            1180.0,
            BodyOptions::default(),
        )
        .unwrap();
        let sym = body.compliance_symbolic();
        let m = sym.trailing().len();
        assert_eq!(m, 32);
        let mut a = vec![0.0; sym.nnz()];
        body.add_mass_to(&mut a, 1.0);
        for j in 0..sym.n() {
            a[sym.diagonal_slot(j)] *= 1.0 + 0.01 * j as f64;
        }
        for (i, j) in [(0, 1), (2, 3), (1, 7)] {
            if let Some(s) = sym.slot(2 * body.boundary()[i], 2 * body.boundary()[j]) {
                a[s] = 0.1 * a[sym.diagonal_slot(2 * body.boundary()[i])];
            }
        }
        let sn = Arc::new(sym.with_variant(FactorVariant::Supernodal).unwrap());
        let mut f = CholeskyFactor::new(sn);
        f.refactor(&a).unwrap();
        let view = f
            .trailing_supernode_block(m)
            .expect("boundary block in the last supernode");
        let mut copy = vec![0.0; m * m];
        f.copy_trailing_factor(&mut copy, m);
        for c in 0..m {
            for r in c..m {
                assert_eq!(view[(r, c)], copy[c * m + r]);
            }
        }
        let simplicial = Arc::new(sym.with_variant(FactorVariant::Simplicial).unwrap());
        let mut f = CholeskyFactor::new(simplicial);
        f.refactor(&a).unwrap();
        assert!(f.trailing_supernode_block(m).is_none());
    }

    #[test]
    fn rejects_bad_patterns() {
        assert!(SymbolicFactor::from_entries(3, [(0, 3)]).is_err());
        assert!(SymbolicFactor::from_upper_csc(2, vec![0, 1, 2], vec![0, 0]).is_err());
        assert!(SymbolicFactor::from_upper_csc(2, vec![0, 1, 3], vec![0, 1, 0]).is_err());
    }
}
