//! Sample covariance of all columns of a [`LaggedData`] (or any [`ColumnSource`], or rows
//! streamed from a file through [`CovAccumulator`]), blocked over rows and parallel.
//!
//! One pass over the rows in blocks of [`block_rows`]`(p)` rows: each block is centred on its
//! own mean and its Gram XᵀX taken by faer's lower-triangular matmul (a syrk: half the flops of
//! a gemm), blocks of a batch run in parallel (rayon), and the block moments are merged in block
//! order with the pairwise update of Chan, Golub & LeVeque (1979): for blocks a, b with
//! δ = μ_b − μ_a, M2 = M2_a + M2_b + δδᵀ·n_a·n_b / (n_a + n_b). The partition and the merge order
//! depend only on n and p, so the result is bit-identical for any thread count and for any two
//! sources holding the same values (a materialized [`LaggedData`], a dataset's lagged rows read
//! on the fly, a trajectories file streamed from disk). Memory: one batch of blocks
//! (threads · ~32 MB) plus O(p²) per block in flight; nothing of size n × p.

use std::ops::Range;

use faer::linalg::matmul::triangular::{BlockStructure, matmul as tri_matmul};
use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::var::Var;

/// A table of n rows × p tagged columns that the blocked covariance reads column by column:
/// the materialized [`LaggedData`], or a view that computes lagged rows from per-time-step
/// storage (`adacred-synthetic`'s `Dataset::lagged_rows`).
///
/// Contract: every call returns the same values for the same (column, row); `column_sum` adds
/// the column in row order with [`Iterator::sum`], so two sources holding the same values give
/// bit-identical covariances.
pub trait ColumnSource: Sync {
    /// Column tags, in order (p of them).
    fn columns(&self) -> &[Var];
    /// Number of rows n.
    fn n_rows(&self) -> usize;
    /// Σ_r x_{r,j} in row order (`Iterator::sum`).
    fn column_sum(&self, j: usize) -> f64;
    /// Whether every value of column `j` equals its first (an exactly constant column).
    fn column_is_constant(&self, j: usize) -> bool;
    /// Appends x_{r,j} − `shift` for r in `rows`, in row order, to `out`.
    fn extend_centered(&self, j: usize, rows: Range<usize>, shift: f64, out: &mut Vec<f64>);
}

impl ColumnSource for LaggedData {
    fn columns(&self) -> &[Var] {
        LaggedData::columns(self)
    }
    fn n_rows(&self) -> usize {
        self.n()
    }
    fn column_sum(&self, j: usize) -> f64 {
        self.col(j).iter().sum::<f64>()
    }
    fn column_is_constant(&self, j: usize) -> bool {
        let c = self.col(j);
        c.iter().all(|&v| v == c[0])
    }
    fn extend_centered(&self, j: usize, rows: Range<usize>, shift: f64, out: &mut Vec<f64>) {
        out.extend(self.col(j)[rows].iter().map(|&x| x - shift));
    }
}

/// 2^e as an f64, exactly (e clamped to the normal range −1022 ..= 1023).
fn pow2(e: i32) -> f64 {
    f64::from_bits(((e.clamp(-1022, 1023) + 1023) as u64) << 52)
}

/// A source whose column j reads as x_j · `scale[j]` (powers of two, so the scaling is exact).
struct Scaled<'a, S: ?Sized> {
    src: &'a S,
    scale: Vec<f64>,
}

impl<S: ColumnSource + ?Sized> ColumnSource for Scaled<'_, S> {
    fn columns(&self) -> &[Var] {
        self.src.columns()
    }
    fn n_rows(&self) -> usize {
        self.src.n_rows()
    }
    fn column_sum(&self, j: usize) -> f64 {
        self.src.column_sum(j) * self.scale[j]
    }
    fn column_is_constant(&self, j: usize) -> bool {
        self.src.column_is_constant(j)
    }
    fn extend_centered(&self, j: usize, rows: Range<usize>, shift: f64, out: &mut Vec<f64>) {
        let (s, at) = (self.scale[j], out.len());
        self.src.extend_centered(j, rows, shift / s, out);
        for v in &mut out[at..] {
            *v *= s;
        }
    }
}

/// Variances outside [2^−900, 2^900] are rescaled (their squares, and so a Gram, would
/// under- or overflow).
const SAFE_VARIANCE: (f64, f64) = (1.2e-271, 8.5e270);

/// The covariance of the columns rescaled by powers of two where their scale is extreme, and
/// the scales: entry (i, j) is cov(x_i·s_i, x_j·s_j). Columns whose variance is within
/// [1.2e-271, 8.5e270] (or that are exactly constant) keep s = 1, so for such data the matrix is
/// [`covariance_of`] bit for bit. A column of values ~1e−200 (variance 1e−400 underflows to 0)
/// or ~1e200 (variance overflows) is brought to magnitude ~1, so correlations, and every rank
/// or collinearity decision taken on them, do not depend on the units of a column.
///
/// # Errors
/// [`CausalError::Data`] if n < 2.
pub fn scale_free_covariance_of<S: ColumnSource + ?Sized>(
    src: &S,
) -> Result<(DMatrix<f64>, Vec<f64>)> {
    let (m, scale) = scale_free_moments_of(src)?;
    Ok((m.cov, scale))
}

/// [`Moments`] of a [`ColumnSource`] with the rescaling of [`scale_free_covariance_of`]: a
/// second pass over the data only when some column's variance is extreme
/// ([`Moments::extreme_scales`]).
///
/// # Errors
/// [`CausalError::Data`] if n < 2.
pub fn scale_free_moments_of<S: ColumnSource + ?Sized>(src: &S) -> Result<(Moments, Vec<f64>)> {
    let m = moments_of(src)?;
    match m.extreme_scales() {
        None => {
            let p = m.mean.len();
            Ok((m, vec![1.0; p]))
        }
        Some(scale) => {
            let scaled = Scaled {
                src,
                scale: scale.clone(),
            };
            let mut again = moments_of(&scaled)?;
            // constant flags and magnitudes describe the data as given
            again.max_abs = m.max_abs;
            Ok((again, scale))
        }
    }
}

/// Rows per block for p columns: about 4 Mi values (32 MB) per block, between 256 and 8192 rows
/// (8192 × 104 at d = 50; 2093 × 2004 at d = 1000). Part of the estimator's definition: the
/// block partition fixes the rounding, so every source uses this rule.
pub fn block_rows(p: usize) -> usize {
    ((1usize << 22) / p.max(1)).clamp(256, 8192)
}

/// Upper bound of [`block_rows`] (the block size of narrow tables).
pub const COV_BLOCK_ROWS: usize = 8192;

/// The first two moments of n rows × p columns: the sample covariance (divisor n − 1, exactly
/// symmetric) and what the CI tests and the scale rule need besides.
#[derive(Debug, Clone, PartialEq)]
pub struct Moments {
    /// Number of rows.
    pub n: usize,
    /// Column means.
    pub mean: Vec<f64>,
    /// Sample covariance, p × p.
    pub cov: DMatrix<f64>,
    /// Whether every value of column j equals its first (an exactly constant column).
    pub constant: Vec<bool>,
    /// max_r |x_{r,j}| per column (of the values as given, before any rescaling).
    pub max_abs: Vec<f64>,
    /// `Some(q)` when only the blocks FullCI reads were accumulated
    /// ([`CovAccumulator::targets_from`]): for i ≠ j both ≥ q, `cov[(i, j)]` was not computed
    /// (it holds 0) and a CI test built on these moments refuses queries that need it.
    pub targets_from: Option<usize>,
}

impl Moments {
    /// Power-of-two scales for the columns whose variance is outside [1.2e-271, 8.5e270] and
    /// that are not constant (1 for the others), or `None` when every column is of ordinary
    /// scale: the rule of [`scale_free_covariance_of`]. A caller that streams its rows passes
    /// them to [`CovAccumulator::scaled`] for a second pass.
    pub fn extreme_scales(&self) -> Option<Vec<f64>> {
        let p = self.mean.len();
        let extreme = |j: usize| {
            let v = self.cov[(j, j)];
            !(SAFE_VARIANCE.0..=SAFE_VARIANCE.1).contains(&v) && !self.constant[j]
        };
        if !(0..p).any(extreme) {
            return None;
        }
        Some(
            (0..p)
                .map(|j| {
                    let max = self.max_abs[j];
                    if extreme(j) && max > 0.0 && max.is_finite() {
                        pow2(-(max.log2().floor() as i32))
                    } else {
                        1.0
                    }
                })
                .collect(),
        )
    }
}

/// Moments of one block: centred on the block mean, Gram in the lower triangle.
struct BlockMoments {
    n: usize,
    mean: Vec<f64>,
    m2: faer::Mat<f64>,
    first: Vec<f64>,
    constant: Vec<bool>,
    max_abs: Vec<f64>,
}

/// A queued block: its values, its rows, and whether it is stored row by row.
struct Pending {
    x: Vec<f64>,
    len: usize,
    row_major: bool,
}

/// Centres a `len` × p block in place (column- or row-major) and takes its moments into `m2`
/// (a reused p × p buffer: only the entries the block defines are written); with
/// `targets_from = Some(q)`, the Gram of columns ≥ q among themselves is only its diagonal.
/// Every per-column statistic adds the rows in row order, whatever the layout.
fn block_moments(
    b: Pending,
    p: usize,
    scale: Option<&[f64]>,
    targets_from: Option<usize>,
    mut m2: faer::Mat<f64>,
) -> (BlockMoments, Vec<f64>) {
    let Pending {
        mut x,
        len,
        row_major,
    } = b;
    let (rs, cs) = if row_major { (p, 1) } else { (1, len) };
    let at = |r: usize, j: usize| r * rs + j * cs;
    let first: Vec<f64> = (0..p).map(|j| x[at(0, j)]).collect();
    let mut constant = vec![true; p];
    let mut max_abs = vec![0.0f64; p];
    let mut sum = vec![0.0f64; p];
    if let Some(s) = scale {
        for r in 0..len {
            for j in 0..p {
                let v = x[at(r, j)];
                constant[j] &= v == first[j];
                max_abs[j] = max_abs[j].max(v.abs());
                x[at(r, j)] = v * s[j];
            }
        }
    }
    if row_major {
        for row in x.chunks_exact(p) {
            if scale.is_none() {
                for ((c, m), (&v, &f)) in constant
                    .iter_mut()
                    .zip(max_abs.iter_mut())
                    .zip(row.iter().zip(&first))
                {
                    *c &= v == f;
                    *m = m.max(v.abs());
                }
            }
            for (a, &v) in sum.iter_mut().zip(row) {
                *a += v;
            }
        }
    } else {
        for (j, col) in x.chunks_exact(len).enumerate() {
            if scale.is_none() {
                constant[j] = col.iter().all(|&v| v == first[j]);
                max_abs[j] = col.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
            }
            sum[j] = col.iter().sum::<f64>();
        }
    }
    let mean: Vec<f64> = sum.iter().map(|s| s / len as f64).collect();
    let q = targets_from.unwrap_or(p);
    // the targets' sums of squares (their Gram is only its diagonal) are taken in the centring
    // pass: the same centred values added in row order, without a second pass over the block
    let mut sq = vec![0.0f64; p - q];
    if row_major {
        for row in x.chunks_exact_mut(p) {
            for (v, mu) in row.iter_mut().zip(&mean) {
                *v -= mu;
            }
            for (a, &v) in sq.iter_mut().zip(&row[q..]) {
                *a += v * v;
            }
        }
    } else {
        for (j, (col, mu)) in x.chunks_exact_mut(len).zip(&mean).enumerate() {
            for v in col.iter_mut() {
                *v -= mu;
            }
            if j >= q {
                sq[j - q] = col.iter().fold(0.0, |a, &v| a + v * v);
            }
        }
    }
    let xm = if row_major {
        faer::MatRef::from_row_major_slice(&x, len, p)
    } else {
        faer::MatRef::from_column_major_slice(&x, len, p)
    };
    let (xl, xt) = (xm.subcols(0, q), xm.subcols(q, p - q));
    tri_matmul(
        m2.as_mut().submatrix_mut(0, 0, q, q),
        BlockStructure::TriangularLower,
        faer::Accum::Replace,
        xl.transpose(),
        BlockStructure::Rectangular,
        xl,
        BlockStructure::Rectangular,
        1.0,
        faer::Par::Seq,
    );
    if q < p {
        faer::linalg::matmul::matmul(
            m2.as_mut().submatrix_mut(q, 0, p - q, q),
            faer::Accum::Replace,
            xt.transpose(),
            xl,
            1.0,
            faer::Par::Seq,
        );
        for (a, j) in sq.into_iter().zip(q..p) {
            m2[(j, j)] = a;
        }
    }
    (
        BlockMoments {
            n: len,
            mean,
            m2,
            first,
            constant,
            max_abs,
        },
        x,
    )
}

/// Streams rows into the covariance: push column-major blocks of [`block_rows`]`(p)` rows (the
/// last may be shorter) in row order, then [`CovAccumulator::finish`]. Blocks are queued and
/// processed a batch at a time in parallel; the merge is in block order, so the result does not
/// depend on the thread count. A caller holding all its rows uses [`moments_of`] instead.
///
/// ```
/// use adacred_causal::ci::covariance::CovAccumulator;
/// // two columns (1, 2, 4) and (1, 3, 8), pushed as one block
/// let mut acc = CovAccumulator::new(2);
/// acc.push(vec![1.0, 2.0, 4.0, 1.0, 3.0, 8.0], 3).unwrap();
/// let m = acc.finish().unwrap();
/// assert!((m.cov[(0, 1)] - 5.5).abs() < 1e-12 && (m.cov[(1, 1)] - 13.0).abs() < 1e-12);
/// ```
pub struct CovAccumulator {
    p: usize,
    scale: Option<Vec<f64>>,
    targets_from: Option<usize>,
    pending: Vec<Pending>,
    merged: Option<BlockMoments>,
    /// p × p Gram buffers of merged blocks, reused (fresh pages would be zeroed by the kernel).
    spare_grams: Vec<faer::Mat<f64>>,
    /// Value buffers of reduced blocks, for the caller to refill ([`CovAccumulator::spare_block`]).
    spare_blocks: Vec<Vec<f64>>,
}

impl CovAccumulator {
    /// An empty accumulator of p columns.
    pub fn new(p: usize) -> Self {
        CovAccumulator {
            p,
            scale: None,
            targets_from: None,
            pending: Vec::new(),
            merged: None,
            spare_grams: Vec::new(),
            spare_blocks: Vec::new(),
        }
    }

    /// Column j of every pushed block multiplied by `scale[j]` (powers of two from
    /// [`Moments::extreme_scales`]: exact).
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] unless there is one scale per column.
    pub fn scaled(mut self, scale: Vec<f64>) -> Result<Self> {
        if scale.len() != self.p {
            return Err(CausalError::InvalidParam {
                name: "scale",
                value: format!("{} scales", scale.len()),
                allowed: format!("{} (one per column)", self.p),
            });
        }
        self.scale = Some(scale);
        Ok(self)
    }

    /// Accumulates only what FullCI reads when columns ≥ `q` are the targets: the lagged
    /// block (columns < q) in full, the targets' covariances with it, and the targets'
    /// variances, but not the covariances between two targets. At d = 1000 that is 3/4 of the
    /// flops of the full Gram. The moments say so ([`Moments::targets_from`]).
    pub fn targets_from(mut self, q: usize) -> Self {
        if q < self.p {
            self.targets_from = Some(q);
        }
        self
    }

    /// Number of columns.
    pub fn p(&self) -> usize {
        self.p
    }

    /// Queues a column-major block of `len` rows (`block.len() == len · p`); every block but
    /// the last must hold [`block_rows`]`(p)` rows, so that the partition, and with it the
    /// rounding, is the same for every source.
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] for a block of the wrong shape.
    pub fn push(&mut self, block: Vec<f64>, len: usize) -> Result<()> {
        self.queue(block, len, false)
    }

    /// As [`CovAccumulator::push`] for a row-major block (row r at `block[r·p..(r+1)·p]`): what
    /// a reader of row-oriented files fills without a transpose.
    ///
    /// # Errors
    /// As [`CovAccumulator::push`].
    pub fn push_rows(&mut self, block: Vec<f64>, len: usize) -> Result<()> {
        self.queue(block, len, true)
    }

    /// A value buffer of an already reduced block (its contents are stale), to fill with the
    /// next block instead of allocating one.
    pub fn spare_block(&mut self) -> Option<Vec<f64>> {
        self.spare_blocks.pop()
    }

    fn queue(&mut self, x: Vec<f64>, len: usize, row_major: bool) -> Result<()> {
        if len == 0 || x.len() != len * self.p || len > block_rows(self.p) {
            return Err(CausalError::InvalidParam {
                name: "block",
                value: format!("{} values for {len} rows × {} columns", x.len(), self.p),
                allowed: format!(
                    "len · p values, 1 <= len <= {} rows per block",
                    block_rows(self.p)
                ),
            });
        }
        self.pending.push(Pending { x, len, row_major });
        // one block per thread: a deeper batch keeps more blocks in flight, and a streaming
        // reader fills every one of them from fresh, kernel-zeroed pages before the first
        // comes back as a spare (at d = 500 two per thread cost 0.2–1.5 s of system time and
        // 150 MB of peak RSS, docs/BENCHMARKS.md)
        if self.pending.len() >= rayon::current_num_threads() {
            self.flush();
        }
        Ok(())
    }

    fn flush(&mut self) {
        let (p, scale, tf) = (self.p, self.scale.as_deref(), self.targets_from);
        let jobs: Vec<(Pending, faer::Mat<f64>)> = std::mem::take(&mut self.pending)
            .into_iter()
            .map(|b| {
                let m2 = self
                    .spare_grams
                    .pop()
                    .unwrap_or_else(|| faer::Mat::zeros(p, p));
                (b, m2)
            })
            .collect();
        let done: Vec<(BlockMoments, Vec<f64>)> = jobs
            .into_par_iter()
            .map(|(b, m2)| block_moments(b, p, scale, tf, m2))
            .collect();
        for (b, x) in done {
            // a few spares serve a caller that refills them; more would hold the data
            if self.spare_blocks.len() < 2 * rayon::current_num_threads() {
                self.spare_blocks.push(x);
            }
            self.merged = Some(match self.merged.take() {
                None => b,
                Some(a) => {
                    let (m, spare) = merge(a, b, tf.unwrap_or(p));
                    self.spare_grams.push(spare);
                    m
                }
            });
        }
    }

    /// The moments of every row pushed.
    ///
    /// # Errors
    /// [`CausalError::Data`] if fewer than 2 rows were pushed.
    pub fn finish(mut self) -> Result<Moments> {
        self.flush();
        let n = self.merged.as_ref().map_or(0, |m| m.n);
        if n < 2 {
            return Err(CausalError::Data(format!(
                "covariance needs at least 2 rows (transitions), have {n}: too few rows for any test"
            )));
        }
        let b = self.merged.expect("n >= 2 rows were merged");
        let p = self.p;
        let div = (n - 1) as f64;
        let mut cov = DMatrix::zeros(p, p);
        let q = self.targets_from.unwrap_or(p);
        for j in 0..p {
            for i in j..p {
                if j >= q && i != j {
                    continue;
                }
                let v = b.m2[(i, j)] / div;
                cov[(i, j)] = v;
                cov[(j, i)] = v;
            }
        }
        Ok(Moments {
            n,
            mean: b.mean,
            cov,
            constant: b.constant,
            max_abs: b.max_abs,
            targets_from: self.targets_from,
        })
    }
}

/// The pairwise update (Chan, Golub & LeVeque 1979) of two blocks' moments, a before b; columns
/// ≥ q keep only their diagonal among themselves.
fn merge(mut a: BlockMoments, b: BlockMoments, q: usize) -> (BlockMoments, faer::Mat<f64>) {
    let n = a.n + b.n;
    let f = a.n as f64 * b.n as f64 / n as f64;
    let w = b.n as f64 / n as f64;
    let delta: Vec<f64> = b.mean.iter().zip(&a.mean).map(|(y, x)| y - x).collect();
    let p = delta.len();
    for j in 0..p {
        let fj = f * delta[j];
        let col_a = a.m2.col_as_slice_mut(j);
        let col_b = b.m2.col_as_slice(j);
        let end = if j >= q { j + 1 } else { p };
        for i in j..end {
            col_a[i] += col_b[i] + fj * delta[i];
        }
    }
    for (mu, d) in a.mean.iter_mut().zip(&delta) {
        *mu += d * w;
    }
    for j in 0..p {
        a.constant[j] = a.constant[j] && b.constant[j] && a.first[j] == b.first[j];
        a.max_abs[j] = a.max_abs[j].max(b.max_abs[j]);
    }
    a.n = n;
    (a, b.m2)
}

/// Sample covariance (divisor n − 1), p × p, exactly symmetric.
///
/// # Errors
/// [`CausalError::Data`] if n < 2.
///
/// # Complexity
/// O(n p² / 2) flops (syrk) in ⌈n / [`block_rows`]`(p)`⌉ parallel blocks; memory one batch of
/// blocks (≈ threads · 32 MB) plus O(p²) per block.
///
/// ```
/// use adacred_causal::{LaggedData, Var, ci::covariance::sample_covariance};
/// let data = LaggedData::new(vec![Var::g(0, -1), Var::g(0, 0)],
///     vec![1.0, 2.0, 4.0, 1.0, 3.0, 8.0], vec![0; 3], 1, 0, None).unwrap();
/// let c = sample_covariance(&data).unwrap();
/// // columns (1, 2, 4) and (1, 3, 8): variances 7/3 and 13, covariance 11/2
/// assert!((c[(0, 0)] - 7.0 / 3.0).abs() < 1e-12 && (c[(1, 1)] - 13.0).abs() < 1e-12);
/// assert!((c[(0, 1)] - 5.5).abs() < 1e-12 && c[(0, 1)] == c[(1, 0)]);
/// ```
pub fn sample_covariance(data: &LaggedData) -> Result<DMatrix<f64>> {
    covariance_of(data)
}

/// [`sample_covariance`] of any [`ColumnSource`]: the same blocked estimator, so a source with
/// the same values as a [`LaggedData`] gives a bit-identical matrix.
///
/// # Errors
/// [`CausalError::Data`] if n < 2.
///
/// # Complexity
/// As [`sample_covariance`]; nothing of size n × p is allocated.
pub fn covariance_of<S: ColumnSource + ?Sized>(src: &S) -> Result<DMatrix<f64>> {
    Ok(moments_of(src)?.cov)
}

/// [`Moments`] of any [`ColumnSource`]: each batch's blocks are gathered and reduced in
/// parallel, then merged in order ([`CovAccumulator`]).
///
/// # Errors
/// [`CausalError::Data`] if n < 2.
pub fn moments_of<S: ColumnSource + ?Sized>(src: &S) -> Result<Moments> {
    let (n, p) = (src.n_rows(), src.columns().len());
    let rows = block_rows(p);
    let mut acc = CovAccumulator::new(p);
    // one block per thread, the accumulator's own batch (each push of a batch flushes it)
    let batch = rayon::current_num_threads();
    let blocks = n.div_ceil(rows);
    for b0 in (0..blocks).step_by(batch) {
        let bufs: Vec<(Vec<f64>, usize)> = (b0..(b0 + batch).min(blocks))
            .into_par_iter()
            .map(|b| {
                let r0 = b * rows;
                let len = rows.min(n - r0);
                let mut buf = Vec::with_capacity(len * p);
                for j in 0..p {
                    src.extend_centered(j, r0..r0 + len, 0.0, &mut buf);
                }
                (buf, len)
            })
            .collect();
        for (buf, len) in bufs {
            acc.push(buf, len)?;
        }
    }
    acc.finish()
}
