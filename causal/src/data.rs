//! The lagged-sample view: rows = transitions t-1 → t, columns = the lagged slice
//! L_{t-1} = (g_{t-1}, a_{t-1}, r_{t-1}) and the targets (g_t, r_t), each column tagged with its
//! [`Var`] (lagged columns have `time = -1`, targets `time = 0`).
//!
//! The view does not know where the data came from: `adacred-synthetic` builds it from episodes,
//! a CSV from elsewhere builds it the same way. Data are stored column-major (n × p), so a column
//! is a contiguous slice and `X^T X` runs through nalgebra's gemm.

use nalgebra::{DMatrix, DMatrixView};

use crate::error::{CausalError, Result};
use crate::var::{Node, Var};

/// Lagged samples with tagged columns and an episode id per row.
#[derive(Debug, Clone, PartialEq)]
pub struct LaggedData {
    columns: Vec<Var>,
    data: Vec<f64>,
    n: usize,
    episode: Vec<u32>,
    d: usize,
    m: usize,
    action_levels: Option<usize>,
}

impl LaggedData {
    /// Builds the view from column-major data (`data[j * n + row]`).
    ///
    /// `d` latents and `m` action dimensions; `action_levels = Some(K)` marks discrete actions
    /// (one action column holding integer codes 0..K-1).
    ///
    /// # Errors
    /// [`CausalError::Data`] if lengths disagree, a value is not finite (naming row and column),
    /// a column tag is duplicated or outside the d/m ranges, or n = 0.
    pub fn new(
        columns: Vec<Var>,
        data: Vec<f64>,
        episode: Vec<u32>,
        d: usize,
        m: usize,
        action_levels: Option<usize>,
    ) -> Result<Self> {
        let n = episode.len();
        if n == 0 {
            return Err(CausalError::Data("no transitions (n = 0)".into()));
        }
        if data.len() != n * columns.len() {
            return Err(CausalError::Data(format!(
                "data has {} values, expected n × p = {} × {}",
                data.len(),
                n,
                columns.len()
            )));
        }
        for (j, c) in columns.iter().enumerate() {
            let ok_node = match c.node {
                Node::Latent(i) => i < d,
                Node::Action(k) => k < m,
                Node::Reward => true,
            };
            if !ok_node || !(c.time == -1 || c.time == 0) {
                return Err(CausalError::Data(format!(
                    "column {j} tagged {c}: must be a latent < {d}, action < {m} or r, at time -1 or 0"
                )));
            }
            if columns[..j].contains(c) {
                return Err(CausalError::Data(format!(
                    "column {j} tag {c} is duplicated"
                )));
            }
        }
        if let Some(pos) = data.iter().position(|x| !x.is_finite()) {
            return Err(CausalError::Data(format!(
                "non-finite value {} at row {}, column {} ({})",
                data[pos],
                pos % n,
                pos / n,
                columns[pos / n]
            )));
        }
        Ok(LaggedData {
            columns,
            data,
            n,
            episode,
            d,
            m,
            action_levels,
        })
    }

    /// Number of transitions (rows).
    pub fn n(&self) -> usize {
        self.n
    }
    /// Number of columns.
    pub fn p(&self) -> usize {
        self.columns.len()
    }
    /// Number of latents.
    pub fn d(&self) -> usize {
        self.d
    }
    /// Number of action dimensions.
    pub fn m(&self) -> usize {
        self.m
    }
    /// `Some(K)` for discrete actions with K levels.
    pub fn action_levels(&self) -> Option<usize> {
        self.action_levels
    }
    /// Column tags, in storage order.
    pub fn columns(&self) -> &[Var] {
        &self.columns
    }
    /// Episode id of each row.
    pub fn episodes(&self) -> &[u32] {
        &self.episode
    }
    /// Column-major data (n × p).
    pub fn raw(&self) -> &[f64] {
        &self.data
    }
    /// Index of the column tagged `v`.
    pub fn index_of(&self, v: Var) -> Option<usize> {
        self.columns.iter().position(|c| *c == v)
    }
    /// The column tagged `v`.
    ///
    /// # Errors
    /// [`CausalError::UnknownVariable`] if no column has that tag.
    pub fn column(&self, v: Var) -> Result<&[f64]> {
        let j = self
            .index_of(v)
            .ok_or_else(|| CausalError::UnknownVariable {
                var: v,
                why: "no such column in the lagged data".into(),
            })?;
        Ok(self.col(j))
    }
    /// Column by index.
    pub fn col(&self, j: usize) -> &[f64] {
        &self.data[j * self.n..(j + 1) * self.n]
    }
    /// The lagged variables L_{t-1} (columns with time -1), in storage order.
    pub fn lagged(&self) -> Vec<Var> {
        self.columns
            .iter()
            .copied()
            .filter(|c| c.time == -1)
            .collect()
    }
    /// The targets (g_t, r_t): latent and reward columns with time 0.
    pub fn targets(&self) -> Vec<Var> {
        self.columns
            .iter()
            .copied()
            .filter(|c| c.time == 0 && !matches!(c.node, Node::Action(_)))
            .collect()
    }
    /// The data as an n × p nalgebra view (no copy).
    pub fn matrix(&self) -> DMatrixView<'_, f64> {
        DMatrixView::from_slice(&self.data, self.n, self.columns.len())
    }
    /// Column means.
    pub fn means(&self) -> Vec<f64> {
        (0..self.p())
            .map(|j| self.col(j).iter().sum::<f64>() / self.n as f64)
            .collect()
    }

    /// Sample covariance (divisor n − 1) of all columns, p × p, exactly symmetric: the blocked
    /// two-pass estimator [`crate::ci::covariance::sample_covariance`] (one algorithm for both).
    ///
    /// # Errors
    /// [`CausalError::Data`] if n < 2.
    pub fn covariance(&self) -> Result<DMatrix<f64>> {
        crate::ci::covariance::sample_covariance(self)
    }

    /// The rows whose episode id satisfies `keep`, as a new view.
    ///
    /// # Errors
    /// [`CausalError::Data`] if no row is kept.
    pub fn filter_episodes(&self, keep: impl Fn(u32) -> bool) -> Result<LaggedData> {
        let rows: Vec<usize> = (0..self.n).filter(|&r| keep(self.episode[r])).collect();
        self.select_rows(&rows)
    }

    /// The given rows (in the given order), as a new view.
    ///
    /// # Errors
    /// [`CausalError::Data`] if `rows` is empty or an index is out of range.
    pub fn select_rows(&self, rows: &[usize]) -> Result<LaggedData> {
        if let Some(&r) = rows.iter().find(|&&r| r >= self.n) {
            return Err(CausalError::Data(format!(
                "row {r} out of range (n = {})",
                self.n
            )));
        }
        let mut data = Vec::with_capacity(rows.len() * self.p());
        for j in 0..self.p() {
            let c = self.col(j);
            data.extend(rows.iter().map(|&r| c[r]));
        }
        let episode = rows.iter().map(|&r| self.episode[r]).collect();
        LaggedData::new(
            self.columns.clone(),
            data,
            episode,
            self.d,
            self.m,
            self.action_levels,
        )
    }

    /// Number of distinct episode ids.
    pub fn n_episodes(&self) -> usize {
        let mut ids = self.episode.clone();
        ids.sort_unstable();
        ids.dedup();
        ids.len()
    }

    /// The same rows with the episode ids replaced by `blocks` contiguous blocks of rows in
    /// storage order (row r goes to block ⌊r·blocks/n⌋: sizes differ by at most one), so the resampling
    /// and clustering units that read episode ids (CV folds, stability subsamples, clustered
    /// tests) become the blocks. This is how a single long episode is resampled: each row is
    /// already one whole transition t−1 → t, so no row straddles a block boundary, and
    /// contiguous blocks keep most of the serial dependence inside a unit.
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] (`folds`) unless 2 ≤ `blocks` ≤ n.
    ///
    /// ```
    /// use adacred_causal::{LaggedData, Var};
    /// let x = LaggedData::new(vec![Var::g(0, -1), Var::g(0, 0)], (0..20).map(f64::from).collect(),
    ///     vec![0; 10], 1, 0, None).unwrap();
    /// let b = x.with_contiguous_blocks(3).unwrap();
    /// assert_eq!(b.episodes(), &[0, 0, 0, 0, 1, 1, 1, 2, 2, 2]);
    /// assert_eq!((b.n_episodes(), b.raw()), (3, x.raw()));
    /// ```
    pub fn with_contiguous_blocks(&self, blocks: usize) -> Result<LaggedData> {
        if !(2..=self.n).contains(&blocks) {
            return Err(CausalError::InvalidParam {
                name: "folds",
                value: blocks.to_string(),
                allowed: format!("2 ..= the number of transitions ({})", self.n),
            });
        }
        let mut out = self.clone();
        for (r, e) in out.episode.iter_mut().enumerate() {
            *e = ((r * blocks) / self.n) as u32;
        }
        Ok(out)
    }

    /// Split by episode: episodes with `hash(seed, id) < train_fraction` go to train, the rest to
    /// test, so no episode straddles the split. Deterministic in (`seed`, ids).
    ///
    /// # Errors
    /// `InvalidParam` unless 0 < `train_fraction` < 1; `Data` if either side is empty.
    pub fn split_by_episode(
        &self,
        train_fraction: f64,
        seed: u64,
    ) -> Result<(LaggedData, LaggedData)> {
        if !(train_fraction > 0.0 && train_fraction < 1.0) {
            return Err(CausalError::InvalidParam {
                name: "train_fraction",
                value: train_fraction.to_string(),
                allowed: "0 < train_fraction < 1".into(),
            });
        }
        let goes_train = |id: u32| unit_hash(seed, id as u64) < train_fraction;
        let train = self.filter_episodes(goes_train)?;
        let test = self.filter_episodes(|id| !goes_train(id))?;
        Ok((train, test))
    }
}

/// X^T X of a column-major n × p matrix stored in `data`, through nalgebra's gemm
/// (matrixmultiply) via a strided transposed view: ~7× faster than `tr_mul` at 100k × 60
/// (measured: docs/BENCHMARKS.md).
///
/// nalgebra's small-matrix fallback (any dimension ≤ 5) mis-indexes strided views, so small
/// problems take the plain `tr_mul` path.
///
/// # Panics
/// If `data.len() != n * p` (an internal invariant of callers).
pub fn gram(data: &[f64], n: usize, p: usize) -> DMatrix<f64> {
    assert_eq!(data.len(), n * p, "gram: data length must be n * p");
    let x = DMatrixView::from_slice(data, n, p);
    if n <= 5 || p <= 5 {
        return x.tr_mul(&x);
    }
    let xt = DMatrixView::from_slice_with_strides(data, p, n, n, 1);
    xt * x
}

/// SplitMix64 of (seed, x) mapped to [0, 1): a portable, seedable hash for deterministic splits.
pub fn unit_hash(seed: u64, x: u64) -> f64 {
    let mut z = seed ^ x.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> LaggedData {
        let cols = vec![Var::g(0, -1), Var::r(-1), Var::g(0, 0), Var::r(0)];
        let n = 6;
        let mut data = Vec::new();
        for j in 0..4 {
            for r in 0..n {
                data.push(((r * (j + 2)) % 5) as f64 + 0.5 * j as f64);
            }
        }
        LaggedData::new(cols, data, vec![0, 0, 1, 1, 2, 2], 1, 0, None).unwrap()
    }

    #[test]
    fn covariance_matches_naive() {
        let x = small();
        let c = x.covariance().unwrap();
        let mu = x.means();
        for a in 0..4 {
            for b in 0..4 {
                let naive: f64 = (0..6)
                    .map(|r| (x.col(a)[r] - mu[a]) * (x.col(b)[r] - mu[b]))
                    .sum::<f64>()
                    / 5.0;
                assert!((c[(a, b)] - naive).abs() < 1e-12);
            }
        }
        assert_eq!(x.lagged(), vec![Var::g(0, -1), Var::r(-1)]);
        assert_eq!(x.targets(), vec![Var::g(0, 0), Var::r(0)]);
    }

    #[test]
    fn gram_strided_path_matches_naive() {
        for (n, p) in [(3, 2), (20, 8), (7, 6)] {
            let data: Vec<f64> = (0..n * p).map(|k| ((k * 37) % 11) as f64 - 5.0).collect();
            let g = gram(&data, n, p);
            for a in 0..p {
                for b in 0..p {
                    let naive: f64 = (0..n).map(|r| data[a * n + r] * data[b * n + r]).sum();
                    assert_eq!(g[(a, b)], naive, "n={n} p={p} ({a},{b})");
                }
            }
        }
    }

    #[test]
    fn rejects_bad_input() {
        let cols = vec![Var::g(0, -1)];
        assert!(
            LaggedData::new(cols.clone(), vec![1.0, f64::NAN], vec![0, 0], 1, 0, None)
                .unwrap_err()
                .to_string()
                .contains("row 1")
        );
        assert!(LaggedData::new(cols.clone(), vec![1.0], vec![0, 0], 1, 0, None).is_err());
        assert!(LaggedData::new(vec![Var::g(3, -1)], vec![1.0], vec![0], 1, 0, None).is_err());
        assert!(LaggedData::new(vec![Var::g(0, -2)], vec![1.0], vec![0], 1, 0, None).is_err());
        assert!(
            LaggedData::new(
                vec![Var::r(0), Var::r(0)],
                vec![1.0, 1.0],
                vec![0],
                1,
                0,
                None
            )
            .is_err()
        );
    }

    #[test]
    fn split_keeps_episodes_whole_and_is_deterministic() {
        let x = small();
        let (a, b) = x
            .split_by_episode(0.5, 7)
            .unwrap_or_else(|_| x.split_by_episode(0.5, 8).unwrap());
        assert_eq!(a.n() + b.n(), 6);
        for id in a.episodes() {
            assert!(!b.episodes().contains(id));
        }
        assert!(x.split_by_episode(1.0, 0).is_err());
    }
}
