//! The regression design of the linear learners: candidate features (the lagged slice
//! L_{t-1}, discrete actions one-hot encoded) and targets, centered once, with the Gram matrix
//! of all columns computed once by one gemm ([`crate::gram`]); per-target standardized
//! [`GramProblem`]s are then cut out of it without touching the data again.
//!
//! **Scaling** (as scikit-learn's `Lasso` on a `StandardScaler`-ed X): feature columns are
//! centered and divided by their population standard deviation (divisor n), so ‖X_j‖²/n = 1
//! and G = XᵀX/n is the correlation matrix of the candidates; the target is centered, not
//! scaled, so λ is in the units of y.
//!
//! **Discrete actions** (`LaggedData::action_levels() = Some(K)`): the action column holds codes
//! 0..K−1 and enters as K−1 dummies 1[a = k], k = 1..K−1 (level 0 is the baseline). An action
//! edge is present when any of its dummies is selected. The support can depend on the baseline
//! choice when only level 0 differs from the rest (then every dummy carries the same effect and
//! all are selected together).
//!
//! **Constant columns**: a feature whose standard deviation is ≤ 1e-10 of its root mean square
//! (or exactly zero) is dropped from that fit with a warning; its coefficient is 0, never NaN.

use std::borrow::Cow;

use nalgebra::{DMatrix, DMatrixView};

use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::lasso::path::GramProblem;
use crate::var::{Node, Var};

/// Relative standard deviation under which a column counts as constant.
pub const CONSTANT_REL_TOL: f64 = 1e-10;

/// A candidate feature: a lagged variable, or one dummy of a discrete action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct Feature {
    /// The variable (time −1 in the lagged view).
    pub var: Var,
    /// `Some(k)`: the dummy 1[var = k] of a discrete action; `None`: the column itself.
    pub level: Option<usize>,
}

impl std::fmt::Display for Feature {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.level {
            None => write!(f, "{}", self.var),
            Some(k) => write!(f, "{}=={k}", self.var),
        }
    }
}

/// Centered features and targets (column-major), their means, episode ids, and the labels.
#[derive(Debug, Clone)]
pub struct Design {
    features: Vec<Feature>,
    targets: Vec<String>,
    n: usize,
    centered: Vec<f64>,
    means: Vec<f64>,
    episodes: Vec<u32>,
}

/// Sums over a block of rows of the globally centered columns: count, column sums, cross
/// products (all columns: features then targets).
#[derive(Debug, Clone)]
pub(crate) struct BlockStats {
    pub n: usize,
    pub sum: Vec<f64>,
    pub cross: DMatrix<f64>,
}

/// Means and covariance (divisor n) of all columns over some set of rows. Only the entries a
/// fit reads are meaningful: feature × any column and the target diagonal (see
/// [`partial_gram`]); target × target off-diagonal entries are not computed.
#[derive(Debug, Clone)]
pub(crate) struct Moments {
    pub n: usize,
    pub mean: Vec<f64>,
    pub cov: DMatrix<f64>,
}

/// A per-target standardized problem cut out of [`Moments`].
#[derive(Debug, Clone)]
pub(crate) struct StdProblem {
    pub problem: GramProblem,
    /// Indices (into the design's features) of the features kept (non-constant).
    pub kept: Vec<usize>,
    /// Population standard deviations of the kept features.
    pub scale: Vec<f64>,
    /// Means of the kept features.
    pub mean_x: Vec<f64>,
    /// Mean and population standard deviation of the target.
    pub mean_y: f64,
    pub sd_y: f64,
    /// Feature indices dropped as constant.
    pub dropped: Vec<usize>,
}

fn is_constant(mean: f64, var: f64) -> bool {
    let var = var.max(0.0);
    var == 0.0 || var.sqrt() <= CONSTANT_REL_TOL * (mean * mean + var).sqrt()
}

impl Design {
    /// The design of a lagged view: features = the lagged columns L_{t-1} (storage order,
    /// discrete actions one-hot as in the module docs), targets = the latent and reward columns
    /// at time 0 (labels as `Var` text, e.g. `g3@0`).
    ///
    /// # Errors
    /// [`CausalError::Data`] if there is no lagged column or no target, or a discrete action
    /// code is not an integer in 0..K (naming row, column and value), or K < 2.
    pub fn from_lagged(data: &LaggedData) -> Result<Self> {
        let n = data.n();
        let lagged = data.lagged();
        let targets = data.targets();
        if lagged.is_empty() {
            return Err(CausalError::Data(
                "no lagged (time -1) column: nothing to regress on".into(),
            ));
        }
        if targets.is_empty() {
            return Err(CausalError::Data(
                "no target column (latent or reward at time 0)".into(),
            ));
        }
        let mut features = Vec::new();
        let mut cols: Vec<Cow<'_, [f64]>> = Vec::new();
        for &v in &lagged {
            let x = data.column(v)?;
            match (v.node, data.action_levels()) {
                (Node::Action(_), Some(k)) => {
                    if k < 2 {
                        return Err(CausalError::Data(format!(
                            "discrete actions need K >= 2 levels, have action_levels = {k}"
                        )));
                    }
                    if let Some(r) = x
                        .iter()
                        .position(|&a| a.fract() != 0.0 || a < 0.0 || a >= k as f64)
                    {
                        return Err(CausalError::Data(format!(
                            "discrete action column {v}, row {r}: code {} is not an integer in 0..{k}",
                            x[r]
                        )));
                    }
                    for level in 1..k {
                        features.push(Feature {
                            var: v,
                            level: Some(level),
                        });
                        cols.push(Cow::Owned(
                            x.iter()
                                .map(|&a| if a as usize == level { 1.0 } else { 0.0 })
                                .collect(),
                        ));
                    }
                }
                _ => {
                    features.push(Feature {
                        var: v,
                        level: None,
                    });
                    cols.push(Cow::Borrowed(x));
                }
            }
        }
        let mut labels = Vec::with_capacity(targets.len());
        for &t in &targets {
            labels.push(t.to_string());
            cols.push(Cow::Borrowed(data.column(t)?));
        }
        Ok(Self::assemble(
            features,
            labels,
            n,
            cols,
            data.episodes().to_vec(),
        ))
    }

    /// A design from plain columns: `x` column-major n × len(features), `y` column-major
    /// n × len(targets), one episode id per row.
    ///
    /// # Errors
    /// [`CausalError::Data`] on length mismatch, n < 2, no feature/target, or non-finite values.
    pub fn from_columns(
        features: Vec<Feature>,
        x: &[f64],
        targets: Vec<String>,
        y: &[f64],
        episodes: Vec<u32>,
    ) -> Result<Self> {
        let n = episodes.len();
        if n < 2 {
            return Err(CausalError::Data(format!("need n >= 2 rows, have {n}")));
        }
        if features.is_empty() || targets.is_empty() {
            return Err(CausalError::Data(
                "need at least one feature and one target".into(),
            ));
        }
        if x.len() != n * features.len() || y.len() != n * targets.len() {
            return Err(CausalError::Data(format!(
                "x has {} values (expected {} × {}), y has {} (expected {} × {})",
                x.len(),
                n,
                features.len(),
                y.len(),
                n,
                targets.len()
            )));
        }
        if let Some(k) = x.iter().chain(y).position(|v| !v.is_finite()) {
            return Err(CausalError::Data(format!(
                "non-finite value at flat position {k} of x then y"
            )));
        }
        let cols = x.chunks(n).chain(y.chunks(n)).map(Cow::Borrowed).collect();
        Ok(Self::assemble(features, targets, n, cols, episodes))
    }

    fn assemble(
        features: Vec<Feature>,
        targets: Vec<String>,
        n: usize,
        cols: Vec<Cow<'_, [f64]>>,
        episodes: Vec<u32>,
    ) -> Self {
        use rayon::prelude::*;
        // one column per task: each mean is a sequential sum, so the result does not depend on
        // the thread count
        let mut centered = vec![0.0; n * cols.len()];
        let means: Vec<f64> = centered
            .par_chunks_mut(n)
            .zip(cols.par_iter())
            .map(|(out, c)| {
                let mu = c.iter().sum::<f64>() / n as f64;
                for (o, v) in out.iter_mut().zip(c.iter()) {
                    *o = v - mu;
                }
                mu
            })
            .collect();
        Design {
            features,
            targets,
            n,
            centered,
            means,
            episodes,
        }
    }

    /// Number of rows.
    pub fn n(&self) -> usize {
        self.n
    }
    /// The candidate features.
    pub fn features(&self) -> &[Feature] {
        &self.features
    }
    /// The target labels.
    pub fn targets(&self) -> &[String] {
        &self.targets
    }
    /// Episode id of each row.
    pub fn episodes(&self) -> &[u32] {
        &self.episodes
    }
    /// Column means (features then targets).
    pub fn means(&self) -> &[f64] {
        &self.means
    }
    /// Centered column `j` (features then targets).
    pub fn centered_col(&self, j: usize) -> &[f64] {
        &self.centered[j * self.n..(j + 1) * self.n]
    }
    fn n_cols(&self) -> usize {
        self.features.len() + self.targets.len()
    }

    /// Moments over all rows: one gemm on the centered data.
    pub(crate) fn full_moments(&self) -> Moments {
        let p = self.n_cols();
        let mut cov = partial_gram(&self.centered, self.n, p, self.features.len());
        cov /= self.n as f64;
        Moments {
            n: self.n,
            mean: self.means.clone(),
            cov,
        }
    }

    /// Block statistics: `block[row]` in 0..n_blocks. Blocks are processed in index order.
    pub(crate) fn block_stats(&self, block: &[usize], n_blocks: usize) -> Vec<BlockStats> {
        let p = self.n_cols();
        let mut rows: Vec<Vec<usize>> = vec![Vec::new(); n_blocks];
        for (r, &b) in block.iter().enumerate() {
            rows[b].push(r);
        }
        use rayon::prelude::*;
        rows.par_iter()
            .map(|rs| {
                let nb = rs.len();
                let mut buf = Vec::with_capacity(nb * p);
                let mut sum = Vec::with_capacity(p);
                for j in 0..p {
                    let c = self.centered_col(j);
                    let start = buf.len();
                    buf.extend(rs.iter().map(|&r| c[r]));
                    sum.push(buf[start..].iter().sum());
                }
                let cross = if nb == 0 {
                    DMatrix::zeros(p, p)
                } else {
                    partial_gram(&buf, nb, p, self.features.len())
                };
                BlockStats { n: nb, sum, cross }
            })
            .collect()
    }

    /// Moments of the union of the given blocks.
    pub(crate) fn moments_of(&self, blocks: &[&BlockStats]) -> Moments {
        let p = self.n_cols();
        let mut n = 0usize;
        let mut s = vec![0.0; p];
        let mut c = DMatrix::zeros(p, p);
        for b in blocks {
            n += b.n;
            for (a, x) in s.iter_mut().zip(&b.sum) {
                *a += x;
            }
            c += &b.cross;
        }
        let nf = n.max(1) as f64;
        let m: Vec<f64> = s.iter().map(|x| x / nf).collect();
        c /= nf;
        for j in 0..p {
            for i in 0..p {
                c[(i, j)] -= m[i] * m[j];
            }
        }
        symmetrize(&mut c);
        Moments {
            n,
            mean: self.means.iter().zip(&m).map(|(a, b)| a + b).collect(),
            cov: c,
        }
    }

    /// Sum of squared residuals over a block of y_t − b0 − Σ_j coef_j x_j (original scale).
    pub(crate) fn block_sse(
        &self,
        b: &BlockStats,
        target: usize,
        feats: &[usize],
        coef: &[f64],
        intercept: f64,
    ) -> f64 {
        let t = self.features.len() + target;
        // e = wᵀz + c0 with z the globally centered columns.
        let mut w: Vec<(usize, f64)> = feats
            .iter()
            .zip(coef)
            .filter(|(_, c)| **c != 0.0)
            .map(|(&j, &c)| (j, -c))
            .collect();
        w.push((t, 1.0));
        let c0 = self.means[t]
            - intercept
            - feats
                .iter()
                .zip(coef)
                .map(|(&j, &c)| c * self.means[j])
                .sum::<f64>();
        let mut quad = 0.0;
        for &(i, wi) in &w {
            for &(j, wj) in &w {
                quad += wi * wj * b.cross[(i, j)];
            }
        }
        let lin: f64 = w.iter().map(|&(i, wi)| wi * b.sum[i]).sum();
        (quad + 2.0 * c0 * lin + b.n as f64 * c0 * c0).max(0.0)
    }
}

/// Rows per chunk of the parallel Gram: a fixed size (not the thread count), so the summation
/// order and hence the result are the same on any number of threads.
const GRAM_CHUNK_ROWS: usize = 16_384;

/// The "partial Gram" of a column-major n × p block whose first `nf` columns are features:
/// every feature × column entry (Zᵀ X_f by gemm, mirrored) and the diagonal of the target
/// columns; target × target off-diagonal entries are left 0 (no fit reads them). Halves the
/// flops of the full Gram when there are as many targets as features. Row chunks of fixed size
/// run in parallel and are summed in chunk order (deterministic).
pub(crate) fn partial_gram(data: &[f64], n: usize, p: usize, nf: usize) -> DMatrix<f64> {
    debug_assert_eq!(data.len(), n * p);
    use rayon::prelude::*;
    let chunks: Vec<(usize, usize)> = (0..n.div_ceil(GRAM_CHUNK_ROWS))
        .map(|c| (c * GRAM_CHUNK_ROWS, ((c + 1) * GRAM_CHUNK_ROWS).min(n)))
        .collect();
    let parts: Vec<DMatrix<f64>> = chunks
        .par_iter()
        .map(|&(lo, hi)| {
            let len = hi - lo;
            let span = &data[lo..(p - 1) * n + hi];
            let z = DMatrixView::from_slice_with_strides(span, len, p, 1, n);
            let x = DMatrixView::from_slice_with_strides(span, len, nf, 1, n);
            // nalgebra's small-matrix path mis-indexes strided views (see `crate::gram`)
            if len <= 5 || p <= 5 || nf <= 5 {
                z.clone_owned().tr_mul(&x.clone_owned())
            } else {
                let zt = DMatrixView::from_slice_with_strides(span, p, len, n, 1);
                zt * x
            }
        })
        .collect();
    let mut zx = DMatrix::zeros(p, nf);
    for part in &parts {
        zx += part;
    }
    let mut out = DMatrix::zeros(p, p);
    for j in 0..nf {
        for i in 0..p {
            out[(i, j)] = zx[(i, j)];
        }
    }
    for j in 0..nf {
        for i in nf..p {
            out[(j, i)] = zx[(i, j)];
        }
    }
    let diag: Vec<f64> = (nf..p)
        .into_par_iter()
        .map(|t| data[t * n..(t + 1) * n].iter().map(|v| v * v).sum())
        .collect();
    for (k, v) in diag.into_iter().enumerate() {
        out[(nf + k, nf + k)] = v;
    }
    symmetrize(&mut out);
    out
}

fn symmetrize(c: &mut DMatrix<f64>) {
    let p = c.nrows();
    for i in 0..p {
        for j in 0..i {
            let v = 0.5 * (c[(i, j)] + c[(j, i)]);
            c[(i, j)] = v;
            c[(j, i)] = v;
        }
    }
}

impl Moments {
    /// The standardized problem of target `target` (index into the targets) on the candidate
    /// features `cand` (indices into the features), constants dropped. `None` if the target
    /// itself is constant.
    pub(crate) fn standardized(
        &self,
        n_features: usize,
        target: usize,
        cand: &[usize],
    ) -> Result<Option<StdProblem>> {
        let t = n_features + target;
        let var_y = self.cov[(t, t)].max(0.0);
        let mean_y = self.mean[t];
        let mut kept = Vec::new();
        let mut dropped = Vec::new();
        for &j in cand {
            if is_constant(self.mean[j], self.cov[(j, j)]) {
                dropped.push(j);
            } else {
                kept.push(j);
            }
        }
        if is_constant(mean_y, var_y) {
            return Ok(None);
        }
        let scale: Vec<f64> = kept.iter().map(|&j| self.cov[(j, j)].sqrt()).collect();
        let p = kept.len();
        let mut g = DMatrix::zeros(p, p);
        for (b, &j) in kept.iter().enumerate() {
            for (a, &i) in kept.iter().enumerate() {
                g[(a, b)] = if a == b {
                    1.0
                } else {
                    self.cov[(i, j)] / (scale[a] * scale[b])
                };
            }
        }
        let c = kept
            .iter()
            .zip(&scale)
            .map(|(&j, s)| self.cov[(j, t)] / s)
            .collect();
        let mean_x = kept.iter().map(|&j| self.mean[j]).collect();
        let problem = GramProblem::new(g, c, var_y)?;
        Ok(Some(StdProblem {
            problem,
            kept,
            scale,
            mean_x,
            mean_y,
            sd_y: var_y.sqrt(),
            dropped,
        }))
    }
}

/// Indices of feature pairs whose absolute correlation exceeds 1 − 1e-10 (exact collinearity).
pub(crate) fn collinear_pairs(g: &DMatrix<f64>) -> Vec<(usize, usize)> {
    let p = g.nrows();
    let mut out = Vec::new();
    for j in 0..p {
        for i in 0..j {
            if g[(i, j)].abs() > 1.0 - 1e-10 {
                out.push((i, j));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_gram_matches_naive_across_chunks() {
        // 3 row chunks; nf = 3 takes the small-matrix path, nf = 6 the strided gemm path
        for (n, p, nf) in [(40_000, 8, 3), (40_000, 9, 6), (7, 7, 6)] {
            let data: Vec<f64> = (0..n * p)
                .map(|k| ((k * 7919) % 101) as f64 / 50.0 - 1.0)
                .collect();
            let g = partial_gram(&data, n, p, nf);
            let dot = |a: usize, b: usize| -> f64 {
                (0..n).map(|r| data[a * n + r] * data[b * n + r]).sum()
            };
            for i in 0..p {
                for j in 0..p {
                    if i < nf || j < nf || i == j {
                        let want = dot(i, j);
                        assert!(
                            (g[(i, j)] - want).abs() <= 1e-9 * want.abs().max(1.0),
                            "n={n} p={p} nf={nf} ({i},{j}): {} vs {want}",
                            g[(i, j)]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn constant_detection_is_relative() {
        assert!(is_constant(5.0, 0.0));
        assert!(is_constant(1e6, 1e-20));
        assert!(!is_constant(1e6, 1e-2));
        assert!(!is_constant(0.0, 1e-30));
    }
}
