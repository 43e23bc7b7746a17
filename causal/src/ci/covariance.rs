//! Sample covariance of all columns of a [`LaggedData`], blocked over rows and parallel.
//!
//! A two-pass estimator (exact column means first, then Σ_i (x_i − μ)(x_i − μ)ᵀ / (n − 1),
//! the one behind [`LaggedData::covariance`] too); the centered copy is made one block of
//! [`COV_BLOCK_ROWS`] rows at a time (it stays in cache and nothing of size n × p is
//! allocated), each block's gram runs through nalgebra's gemm on a rayon thread, and the block
//! grams are summed in block order, so the result is bit-identical for any thread count.
//!
//! The estimator reads its input through [`ColumnSource`], so a dataset stored per time step can
//! feed it lagged rows on the fly ([`covariance_of`]) and Fisher-z then needs no n × p lagged
//! copy, only O(p²) beyond the loaded data (issue 3 memory bar).

use std::ops::Range;

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::data::{LaggedData, gram};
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
    let c = covariance_of(src)?;
    let (n, p) = (src.n_rows(), src.columns().len());
    let extreme = |j: usize| {
        let v = c[(j, j)];
        let safe = (SAFE_VARIANCE.0..=SAFE_VARIANCE.1).contains(&v);
        !safe && !src.column_is_constant(j)
    };
    if !(0..p).any(extreme) {
        return Ok((c, vec![1.0; p]));
    }
    let scale: Vec<f64> = (0..p)
        .map(|j| {
            if !extreme(j) {
                return 1.0;
            }
            let mut col = Vec::with_capacity(n);
            src.extend_centered(j, 0..n, 0.0, &mut col);
            let max = col.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
            if max > 0.0 && max.is_finite() {
                pow2(-(max.log2().floor() as i32))
            } else {
                1.0
            }
        })
        .collect();
    let scaled = Scaled {
        src,
        scale: scale.clone(),
    };
    Ok((covariance_of(&scaled)?, scale))
}

/// Rows per block (8192 × p doubles: 6.8 MB at p = 104).
pub const COV_BLOCK_ROWS: usize = 8192;

/// Sample covariance (divisor n − 1), p × p, exactly symmetric.
///
/// # Errors
/// [`CausalError::Data`] if n < 2.
///
/// # Complexity
/// O(n p²) flops in ⌈n / 8192⌉ parallel gemm blocks; O(threads · 8192 · p + blocks · p²) memory.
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

/// [`sample_covariance`] of any [`ColumnSource`]: the same two-pass blocked estimator, so a
/// source with the same values as a [`LaggedData`] gives a bit-identical matrix.
///
/// # Errors
/// [`CausalError::Data`] if n < 2.
///
/// # Complexity
/// As [`sample_covariance`]; nothing of size n × p is allocated.
pub fn covariance_of<S: ColumnSource + ?Sized>(src: &S) -> Result<DMatrix<f64>> {
    let (n, p) = (src.n_rows(), src.columns().len());
    if n < 2 {
        return Err(CausalError::Data(format!(
            "covariance needs at least 2 rows (transitions), have {n}: too few rows for any test"
        )));
    }
    let means: Vec<f64> = (0..p)
        .into_par_iter()
        .map(|j| src.column_sum(j) / n as f64)
        .collect();
    let blocks = n.div_ceil(COV_BLOCK_ROWS);
    let grams: Vec<DMatrix<f64>> = (0..blocks)
        .into_par_iter()
        .map(|b| {
            let r0 = b * COV_BLOCK_ROWS;
            let len = COV_BLOCK_ROWS.min(n - r0);
            let mut buf = Vec::with_capacity(len * p);
            for (j, &mu) in means.iter().enumerate() {
                src.extend_centered(j, r0..r0 + len, mu, &mut buf);
            }
            gram(&buf, len, p)
        })
        .collect();
    let mut c = DMatrix::zeros(p, p);
    for g in &grams {
        c += g;
    }
    c /= (n - 1) as f64;
    for i in 0..p {
        for j in 0..i {
            let v = 0.5 * (c[(i, j)] + c[(j, i)]);
            c[(i, j)] = v;
            c[(j, i)] = v;
        }
    }
    Ok(c)
}
