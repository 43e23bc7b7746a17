//! Sample covariance of all columns of a [`LaggedData`], blocked over rows and parallel.
//!
//! The same two-pass estimator as [`LaggedData::covariance`] (exact column means first, then
//! Σ_i (x_i − μ)(x_i − μ)ᵀ / (n − 1)), but the centered copy is made one block of
//! [`COV_BLOCK_ROWS`] rows at a time (it stays in cache and nothing of size n × p is
//! allocated), each block's gram runs through nalgebra's gemm on a rayon thread, and the block
//! grams are summed in block order, so the result is bit-identical for any thread count.

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::data::{LaggedData, gram};
use crate::error::{CausalError, Result};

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
/// let reference = data.covariance().unwrap();
/// assert!((c - reference).amax() < 1e-12);
/// ```
pub fn sample_covariance(data: &LaggedData) -> Result<DMatrix<f64>> {
    let (n, p) = (data.n(), data.p());
    if n < 2 {
        return Err(CausalError::Data(format!(
            "covariance needs n >= 2, have n = {n}"
        )));
    }
    let means: Vec<f64> = (0..p)
        .into_par_iter()
        .map(|j| data.col(j).iter().sum::<f64>() / n as f64)
        .collect();
    let blocks = n.div_ceil(COV_BLOCK_ROWS);
    let grams: Vec<DMatrix<f64>> = (0..blocks)
        .into_par_iter()
        .map(|b| {
            let r0 = b * COV_BLOCK_ROWS;
            let len = COV_BLOCK_ROWS.min(n - r0);
            let mut buf = Vec::with_capacity(len * p);
            for (j, &mu) in means.iter().enumerate() {
                buf.extend(data.col(j)[r0..r0 + len].iter().map(|&x| x - mu));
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
