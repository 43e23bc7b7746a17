//! Shared helpers of the integration tests: OLS from one covariance matrix.
#![allow(dead_code)]

use adacred_causal::{LaggedData, Var};
use nalgebra::DMatrix;

/// OLS of `y` on `xs` (with intercept) from the sample covariance of `data`: coefficients and
/// their standard errors sqrt(σ̂² · [(XᵀX)⁻¹]_jj), X centered, σ̂² = RSS/(n − p − 1).
pub fn ols(data: &LaggedData, y: Var, xs: &[Var]) -> (Vec<f64>, Vec<f64>) {
    let c = data.covariance().unwrap();
    let yi = data.index_of(y).unwrap();
    let xi: Vec<usize> = xs.iter().map(|&v| data.index_of(v).unwrap()).collect();
    let p = xi.len();
    let sxx = DMatrix::from_fn(p, p, |a, b| c[(xi[a], xi[b])]);
    let sxy = DMatrix::from_fn(p, 1, |a, _| c[(xi[a], yi)]);
    let inv = sxx.try_inverse().unwrap();
    let beta = &inv * &sxy;
    let n = data.n() as f64;
    // residual variance: (n-1)(s_yy - s_yx β) / (n - p - 1)
    let rss = (n - 1.0) * (c[(yi, yi)] - (sxy.transpose() * &beta)[(0, 0)]);
    let s2 = rss / (n - p as f64 - 1.0);
    let se = (0..p)
        .map(|j| (s2 * inv[(j, j)] / (n - 1.0)).sqrt())
        .collect();
    (beta.iter().copied().collect(), se)
}
