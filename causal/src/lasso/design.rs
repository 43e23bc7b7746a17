//! The regression design of the linear learners: candidate features (the lagged slice
//! L_{t-1}, discrete actions one-hot encoded) and targets. One pass over the data forms the
//! covariance of the features against every column (row chunks centered on the fly, one gemm
//! per chunk; the target × target block is never needed and is skipped, which halves the flops
//! when targets ≈ features); per-target standardized [`GramProblem`]s are then cut out of it
//! without touching the data again.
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
use std::sync::{Arc, OnceLock};

use nalgebra::DMatrix;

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

/// Features and targets (columns borrowed from the source where possible; one-hot dummies
/// owned), a centering shift per column, episode ids, and the labels. No centered copy of the
/// data is stored: row chunks are shifted on the fly into small per-thread buffers when the
/// Gram is formed, and the exact means come out of the same pass (the column sums).
#[derive(Debug, Clone)]
pub struct Design<'a> {
    features: Vec<Feature>,
    targets: Vec<String>,
    n: usize,
    cols: Vec<Cow<'a, [f64]>>,
    shift: Vec<f64>,
    episodes: Cow<'a, [u32]>,
}

/// Sums over a block of rows of the shifted columns (x − shift): count, column sums, cross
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
    /// The standardized feature Gram over all non-constant features, built by the first
    /// [`Moments::standardized`] call on every feature and shared by every target after it
    /// (it does not depend on the target): one p × p matrix per moments, not one per target.
    pub gram_cache: OnceLock<Arc<DMatrix<f64>>>,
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

/// Magnitudes outside which a column is rescaled before its moments are taken: squares of
/// |x| < 1e-100 approach underflow, of |x| > 1e100 overflow in sums over many rows.
const UNIT_SCALE_RANGE: (f64, f64) = (1e-100, 1e100);

/// The column itself, or (when its largest |value| is outside [`UNIT_SCALE_RANGE`]) the column
/// times the power of two that brings that value into [1, 2): exact, and the standardized
/// Lasso problem is invariant to it, so the masks do not depend on a column's units (a column
/// of ~1e-200 would otherwise have variance 0 and be dropped as constant). Coefficients of
/// such a column are then in the rescaled units.
fn unit_scale(x: &[f64]) -> Cow<'_, [f64]> {
    let max = x.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
    if max == 0.0 || !max.is_finite() || (UNIT_SCALE_RANGE.0..=UNIT_SCALE_RANGE.1).contains(&max) {
        return Cow::Borrowed(x);
    }
    let e = max.log2().floor() as i32;
    // 2^-e in two steps: a single factor may itself be out of range for |e| > 1022
    let (a, b) = (2f64.powi(-e / 2), 2f64.powi(-e + e / 2));
    Cow::Owned(x.iter().map(|&v| v * a * b).collect())
}

fn is_constant(mean: f64, var: f64) -> bool {
    let var = var.max(0.0);
    var == 0.0 || var.sqrt() <= CONSTANT_REL_TOL * (mean * mean + var).sqrt()
}

impl<'a> Design<'a> {
    /// The design of a lagged view: features = the lagged columns L_{t-1} (storage order,
    /// discrete actions one-hot as in the module docs), targets = the latent and reward columns
    /// at time 0 (labels as `Var` text, e.g. `g3@0`).
    ///
    /// # Errors
    /// [`CausalError::Data`] if there is no lagged column or no target, or a discrete action
    /// code is not an integer in 0..K (naming row, column and value), or K < 2.
    pub fn from_lagged(data: &'a LaggedData) -> Result<Self> {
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
                    cols.push(unit_scale(x));
                }
            }
        }
        let mut labels = Vec::with_capacity(targets.len());
        for &t in &targets {
            labels.push(t.to_string());
            cols.push(unit_scale(data.column(t)?));
        }
        Ok(Self::assemble(
            features,
            labels,
            n,
            cols,
            Cow::Borrowed(data.episodes()),
        ))
    }

    /// A design from plain columns: `x` column-major n × len(features), `y` column-major
    /// n × len(targets), one episode id per row.
    ///
    /// # Errors
    /// [`CausalError::Data`] on length mismatch, n < 2, no feature/target, or non-finite values.
    pub fn from_columns(
        features: Vec<Feature>,
        x: &'a [f64],
        targets: Vec<String>,
        y: &'a [f64],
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
        Ok(Self::assemble(
            features,
            targets,
            n,
            cols,
            Cow::Owned(episodes),
        ))
    }

    /// As [`Design::from_columns`] with every column its own slice (borrowed, not copied):
    /// `x[j]` is feature j, `y[t]` target t, each of length n = len(episodes).
    ///
    /// # Errors
    /// As [`Design::from_columns`].
    pub fn from_column_slices(
        features: Vec<Feature>,
        x: Vec<&'a [f64]>,
        targets: Vec<String>,
        y: Vec<&'a [f64]>,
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
        if x.len() != features.len() || y.len() != targets.len() {
            return Err(CausalError::Data(format!(
                "{} feature columns for {} features, {} target columns for {} targets",
                x.len(),
                features.len(),
                y.len(),
                targets.len()
            )));
        }
        let cols: Vec<Cow<'a, [f64]>> = x.into_iter().chain(y).map(Cow::Borrowed).collect();
        for (j, c) in cols.iter().enumerate() {
            if c.len() != n {
                return Err(CausalError::Data(format!(
                    "column {j} has {} values, expected n = {n}",
                    c.len()
                )));
            }
            if let Some(r) = c.iter().position(|v| !v.is_finite()) {
                return Err(CausalError::Data(format!(
                    "non-finite value in column {j}, row {r}"
                )));
            }
        }
        Ok(Self::assemble(
            features,
            targets,
            n,
            cols,
            Cow::Owned(episodes),
        ))
    }

    fn assemble(
        features: Vec<Feature>,
        targets: Vec<String>,
        n: usize,
        cols: Vec<Cow<'a, [f64]>>,
        episodes: Cow<'a, [u32]>,
    ) -> Self {
        // Centering shift: the mean of the first ≤ 4096 rows. It is within a few standard
        // deviations of the mean, so (x − shift) has no cancellation problem, and it costs no
        // extra pass over the data (the exact moments follow from the shifted sums).
        let k = n.min(GRAM_CHUNK_ROWS);
        let shift: Vec<f64> = cols
            .iter()
            .map(|c| c[..k].iter().sum::<f64>() / k as f64)
            .collect();
        Design {
            features,
            targets,
            n,
            cols,
            shift,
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
    /// Column `j` (features then targets), uncentered.
    pub fn column(&self, j: usize) -> &[f64] {
        &self.cols[j]
    }
    /// Moments over all rows.
    pub(crate) fn full_moments(&self) -> Moments {
        let b = self.stats_of_rows(None);
        let mut cov = b.cross;
        cov /= self.n as f64;
        // shifted data: cov = E[(x−s)(x−s)ᵀ] − (μ−s)(μ−s)ᵀ, μ = s + sum/n
        let m: Vec<f64> = b.sum.iter().map(|s| s / self.n as f64).collect();
        for j in 0..cov.ncols() {
            for i in 0..cov.nrows() {
                cov[(i, j)] -= m[i] * m[j];
            }
        }
        symmetrize(&mut cov);
        Moments {
            n: self.n,
            mean: self.shift.iter().zip(&m).map(|(a, b)| a + b).collect(),
            cov,
            gram_cache: OnceLock::new(),
        }
    }

    /// Statistics of the centered columns over `rows` (all rows if `None`): see
    /// [`column_stats`].
    pub(crate) fn stats_of_rows(&self, rows: Option<&[usize]>) -> BlockStats {
        let cols: Vec<&[f64]> = self.cols.iter().map(|c| &c[..]).collect();
        column_stats(&cols, &self.shift, self.features.len(), self.n, rows)
    }

    /// The centering shift of every column (features then targets).
    pub(crate) fn shift(&self) -> &[f64] {
        &self.shift
    }

    /// Block statistics: `block[row]` in 0..n_blocks. Blocks are processed in index order.
    pub(crate) fn block_stats(&self, block: &[usize], n_blocks: usize) -> Vec<BlockStats> {
        let mut rows: Vec<Vec<usize>> = vec![Vec::new(); n_blocks];
        for (r, &b) in block.iter().enumerate() {
            rows[b].push(r);
        }
        rows.iter().map(|rs| self.stats_of_rows(Some(rs))).collect()
    }
}

/// Statistics of the shifted columns `cols[j] − shift[j]` (each of length `n`; the first `nf`
/// are features) over `rows` (all rows if `None`): row chunks of a fixed size are centered into
/// per-thread buffers, multiplied ([`partial_gram`]) and summed in chunk order, so the
/// result does not depend on the thread count.
pub(crate) fn column_stats(
    cols: &[&[f64]],
    shift: &[f64],
    nf: usize,
    n: usize,
    rows: Option<&[usize]>,
) -> BlockStats {
    use rayon::prelude::*;
    let p = cols.len();
    let total = rows.map_or(n, <[usize]>::len);
    let chunks: Vec<(usize, usize)> = (0..total.div_ceil(GRAM_CHUNK_ROWS))
        .map(|c| (c * GRAM_CHUNK_ROWS, ((c + 1) * GRAM_CHUNK_ROWS).min(total)))
        .collect();
    let mut sum = vec![0.0; p];
    let mut cross = DMatrix::zeros(p, p);
    // waves of a fixed number of chunks: at most GRAM_WAVE p × p partial Grams alive at once
    // (all 25 of a 100k-row pass were 200 MB of freshly zeroed pages at p = 1003), summed in
    // chunk order as before
    for wave in chunks.chunks(GRAM_WAVE) {
        let parts: Vec<(Vec<f64>, DMatrix<f64>)> = wave
            .par_iter()
            .map_init(
                || Vec::with_capacity(GRAM_CHUNK_ROWS * p),
                |buf: &mut Vec<f64>, &(lo, hi)| {
                    let len = hi - lo;
                    buf.clear();
                    let mut sum = Vec::with_capacity(p);
                    for j in 0..p {
                        let (c, mu) = (cols[j], shift[j]);
                        let start = buf.len();
                        match rows {
                            None => buf.extend(c[lo..hi].iter().map(|v| v - mu)),
                            Some(r) => buf.extend(r[lo..hi].iter().map(|&ri| c[ri] - mu)),
                        }
                        sum.push(buf[start..].iter().sum::<f64>());
                    }
                    (sum, partial_gram(buf, len, p, nf))
                },
            )
            .collect();
        for (s, c) in &parts {
            for (a, b) in sum.iter_mut().zip(s) {
                *a += b;
            }
            cross += c;
        }
    }
    BlockStats {
        n: total,
        sum,
        cross,
    }
}

/// Moments of the union of the given blocks of columns shifted by `shift`.
pub(crate) fn moments_of_blocks(shift: &[f64], blocks: &[&BlockStats]) -> Moments {
    let p = shift.len();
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
        mean: shift.iter().zip(&m).map(|(a, b)| a + b).collect(),
        cov: c,
        gram_cache: OnceLock::new(),
    }
}

/// Sum of squared residuals over a block of y_t − b0 − Σ_j coef_j x_j (original scale), for
/// columns shifted by `shift` of which the first `nf` are features.
pub(crate) fn block_sse(
    shift: &[f64],
    nf: usize,
    b: &BlockStats,
    target: usize,
    feats: &[usize],
    coef: &[f64],
    intercept: f64,
) -> f64 {
    let t = nf + target;
    // e = wᵀz + c0 with z the globally centered columns.
    let mut w: Vec<(usize, f64)> = feats
        .iter()
        .zip(coef)
        .filter(|(_, c)| **c != 0.0)
        .map(|(&j, &c)| (j, -c))
        .collect();
    w.push((t, 1.0));
    let c0 = shift[t]
        - intercept
        - feats
            .iter()
            .zip(coef)
            .map(|(&j, &c)| c * shift[j])
            .sum::<f64>();
    // wᵀCw by columns of C (contiguous in the column-major store) with four partial sums per
    // column: one running sum over all |w|² terms was a chain of dependent additions
    let p = b.cross.nrows();
    let cross = b.cross.as_slice();
    let mut quad = 0.0;
    for &(i, wi) in &w {
        let col = &cross[i * p..(i + 1) * p];
        let mut acc = [0.0f64; 4];
        let chunks = w.chunks_exact(4);
        let rest = chunks.remainder();
        for q in chunks {
            for k in 0..4 {
                acc[k] += q[k].1 * col[q[k].0];
            }
        }
        let tail: f64 = rest.iter().map(|&(j, wj)| wj * col[j]).sum();
        quad += wi * (((acc[0] + acc[1]) + (acc[2] + acc[3])) + tail);
    }
    let lin: f64 = w.iter().map(|&(i, wi)| wi * b.sum[i]).sum();
    (quad + 2.0 * c0 * lin + b.n as f64 * c0 * c0).max(0.0)
}

/// Rows per chunk of the Gram: a fixed size (not the thread count), so the summation order
/// and hence the result are the same on any number of threads; 4096 rows × 104 columns is a
/// 3.4 MB buffer per thread.
const GRAM_CHUNK_ROWS: usize = 4096;

/// Chunks of [`column_stats`] reduced per parallel wave.
const GRAM_WAVE: usize = 8;

/// The "partial Gram" of a contiguous column-major n × p block whose first `nf` columns are
/// features: every feature × column entry and the diagonal of the target columns; target ×
/// target off-diagonal entries are left 0 (no fit reads them). Halves the flops of the full
/// Gram when there are as many targets as features. By faer (sequential: the caller runs chunks
/// in parallel): the feature block as a lower-triangular product X_fᵀX_f (a syrk, half its
/// flops), the target × feature block as one gemm; ~2× nalgebra + matrixmultiply at p = 1003.
pub(crate) fn partial_gram(data: &[f64], n: usize, p: usize, nf: usize) -> DMatrix<f64> {
    use faer::linalg::matmul::matmul;
    use faer::linalg::matmul::triangular::{BlockStructure, matmul as tri_matmul};
    debug_assert_eq!(data.len(), n * p);
    let z = faer::MatRef::from_column_major_slice(data, n, p);
    let x = z.subcols(0, nf);
    let mut ff = faer::Mat::<f64>::zeros(nf, nf);
    tri_matmul(
        ff.as_mut(),
        BlockStructure::TriangularLower,
        faer::Accum::Replace,
        x.transpose(),
        BlockStructure::Rectangular,
        x,
        BlockStructure::Rectangular,
        1.0,
        faer::Par::Seq,
    );
    let nt = p - nf;
    let mut tf = faer::Mat::<f64>::zeros(nt, nf);
    if nt > 0 && nf > 0 {
        matmul(
            tf.as_mut(),
            faer::Accum::Replace,
            z.subcols(nf, nt).transpose(),
            x,
            1.0,
            faer::Par::Seq,
        );
    }
    let mut out = DMatrix::zeros(p, p);
    for j in 0..nf {
        for i in j..nf {
            let v = ff[(i, j)];
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
        for t in 0..nt {
            let v = tf[(t, j)];
            out[(nf + t, j)] = v;
            out[(j, nf + t)] = v;
        }
    }
    for t in nf..p {
        out[(t, t)] = data[t * n..(t + 1) * n].iter().map(|v| v * v).sum();
    }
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
        let build = || {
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
            g
        };
        let c: Vec<f64> = kept
            .iter()
            .zip(&scale)
            .map(|(&j, s)| self.cov[(j, t)] / s)
            .collect();
        // every feature a candidate: the kept set (and so G) is the same for every target
        let problem = if cand.len() == n_features && cand.iter().enumerate().all(|(a, &j)| a == j) {
            let g = match self.gram_cache.get() {
                Some(g) => g.clone(),
                None => {
                    let g = build();
                    GramProblem::check_gram(&g)?;
                    // a racing target built the same matrix: either copy serves
                    self.gram_cache.get_or_init(|| Arc::new(g)).clone()
                }
            };
            GramProblem::with_checked_gram(g, c, var_y)?
        } else {
            GramProblem::new(build(), c, var_y)?
        };
        let mean_x = kept.iter().map(|&j| self.mean[j]).collect();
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

#[cfg(test)]
mod moment_tests {
    use super::*;
    use crate::var::Var;

    fn lagged(n: usize) -> LaggedData {
        let cols = vec![
            Var::g(0, -1),
            Var::g(1, -1),
            Var::r(-1),
            Var::g(0, 0),
            Var::g(1, 0),
            Var::r(0),
        ];
        let data: Vec<f64> = (0..n * 6)
            .map(|k| ((k * 7919 + k / 3) % 1009) as f64 / 100.0 + 50.0)
            .collect();
        let ep = (0..n as u32).map(|r| r / 100).collect();
        LaggedData::new(cols, data, ep, 2, 0, None).unwrap()
    }

    #[test]
    fn full_moments_match_lagged_covariance() {
        // n spans several 4096-row chunks; means ≈ 55 test the on-the-fly centering
        let n = 10_000;
        let data = lagged(n);
        let d = Design::from_lagged(&data).unwrap();
        let m = d.full_moments();
        let c = data.covariance().unwrap();
        let scale = (n - 1) as f64 / n as f64;
        for i in 0..6 {
            for j in 0..6 {
                if i < 3 || j < 3 || i == j {
                    let want = c[(i, j)] * scale;
                    assert!((m.cov[(i, j)] - want).abs() < 1e-10, "({i},{j})");
                }
            }
        }
        // a row subset: block statistics equal the moments of the selected rows
        let rows: Vec<usize> = (0..n).filter(|r| r % 3 != 0).collect();
        let b = d.stats_of_rows(Some(&rows));
        let sub = data.select_rows(&rows).unwrap();
        let mb = moments_of_blocks(d.shift(), &[&b]);
        let cs = sub.covariance().unwrap();
        let sc = (rows.len() - 1) as f64 / rows.len() as f64;
        for i in 0..3 {
            for j in 0..6 {
                assert!((mb.cov[(i, j)] - cs[(i, j)] * sc).abs() < 1e-10);
            }
            assert!((mb.mean[i] - sub.means()[i]).abs() < 1e-10);
        }
    }
}
