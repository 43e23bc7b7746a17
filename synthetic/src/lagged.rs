//! The lagged-sample view of a dataset for `adacred-causal` (DESIGN §3, Theorem 2).

use std::ops::Range;

use adacred_causal::ci::covariance::ColumnSource;
use adacred_causal::{CausalError, LaggedData, Var};

use crate::dataset::Dataset;
use crate::error::Result;

/// The lagged view of a [`Dataset`] read on the fly, without the n × p copy of
/// [`Dataset::lagged`]: the same columns in the same order and the same row order, each value
/// looked up in the per-time-step storage. It implements [`ColumnSource`], so
/// [`adacred_causal::FisherZ::from_source`] builds a Fisher-z test bit-identical to
/// `FisherZ::new(&dataset.lagged()?)` while allocating only one index per transition and the
/// p × p covariance (issue 3: "beyond the loaded data, FullCI needs O(p²)").
///
/// ```
/// use adacred_causal::{CiTest, FisherZ, Var};
/// use adacred_synthetic::{Generator, GeneratorConfig};
/// let mut cfg = GeneratorConfig::default();
/// cfg.episodes.n_episodes = 3;
/// let ds = Generator::new(&cfg).unwrap().generate().unwrap();
/// let on_the_fly = FisherZ::from_source(&ds.lagged_rows().unwrap()).unwrap();
/// let copied = FisherZ::new(&ds.lagged().unwrap()).unwrap();
/// assert_eq!(on_the_fly, copied); // same covariance, bit for bit
/// ```
#[derive(Debug, Clone)]
pub struct LaggedRows<'a> {
    ds: &'a Dataset,
    columns: Vec<Var>,
    /// Storage row of t-1 for each transition (t is the next row).
    prev: Vec<usize>,
}

/// Where a lagged-view column lives in the per-time-step storage.
enum Source {
    Latent(usize),
    Action(usize),
    Reward,
}

impl LaggedRows<'_> {
    /// Number of transitions (rows).
    pub fn n(&self) -> usize {
        self.prev.len()
    }
    /// Number of latents.
    pub fn d(&self) -> usize {
        self.ds.d()
    }
    /// Number of action dimensions.
    pub fn m(&self) -> usize {
        self.ds.m()
    }

    /// (storage, row offset 0 = t-1 / 1 = t) of column `j`, in the order of [`Dataset::lagged`].
    fn locate(&self, j: usize) -> (Source, usize) {
        let (d, m) = (self.ds.d(), self.ds.m());
        match j {
            j if j < d => (Source::Latent(j), 0),
            j if j < d + m => (Source::Action(j - d), 0),
            j if j == d + m => (Source::Reward, 0),
            j if j < 2 * d + m + 1 => (Source::Latent(j - d - m - 1), 1),
            _ => (Source::Reward, 1),
        }
    }

    /// The values of column `j` for the transitions in `rows`, in row order.
    fn values(&self, j: usize, rows: Range<usize>) -> impl Iterator<Item = f64> + '_ {
        let (src, off) = self.locate(j);
        let (d, m) = (self.ds.d(), self.ds.m());
        let (store, stride, k) = match src {
            Source::Latent(i) => (self.ds.latents(), d, i),
            Source::Action(k) => (self.ds.actions(), m, k),
            Source::Reward => (self.ds.rewards(), 1, 0),
        };
        self.prev[rows]
            .iter()
            .map(move |&r| store[(r + off) * stride + k])
    }
}

impl ColumnSource for LaggedRows<'_> {
    fn columns(&self) -> &[Var] {
        &self.columns
    }
    fn n_rows(&self) -> usize {
        self.prev.len()
    }
    fn column_sum(&self, j: usize) -> f64 {
        self.values(j, 0..self.n()).sum::<f64>()
    }
    fn column_is_constant(&self, j: usize) -> bool {
        let mut it = self.values(j, 0..self.n());
        match it.next() {
            None => true,
            Some(first) => it.all(|v| v == first),
        }
    }
    fn extend_centered(&self, j: usize, rows: Range<usize>, shift: f64, out: &mut Vec<f64>) {
        out.extend(self.values(j, rows).map(|x| x - shift));
    }
}

impl Dataset {
    /// One row per transition t-1 → t (within episodes), columns in this order:
    /// g_0..g_{d-1}@-1, a_0..a_{m-1}@-1, r@-1 (the lagged slice L_{t-1}), then the targets
    /// g_0..g_{d-1}@0, r@0. Episode ids are kept per row for splits.
    ///
    /// # Complexity
    /// O(n·p) copies into column-major storage.
    ///
    /// # Errors
    /// [`adacred_causal::CausalError::Data`] (wrapped) if there is no transition at all.
    ///
    /// ```
    /// use adacred_causal::Var;
    /// use adacred_synthetic::{Generator, GeneratorConfig};
    /// let mut cfg = GeneratorConfig::default();
    /// cfg.episodes.n_episodes = 2;
    /// let ds = Generator::new(&cfg).unwrap().generate().unwrap();
    /// let x = ds.lagged().unwrap();
    /// assert_eq!(x.n(), ds.n_transitions());
    /// // row 0 is the transition 0 -> 1 of the first episode
    /// assert_eq!(x.column(Var::g(3, -1)).unwrap()[0], ds.episode(0).g(0)[3]);
    /// assert_eq!(x.column(Var::g(3, 0)).unwrap()[0], ds.episode(0).g(1)[3]);
    /// assert_eq!(x.column(Var::r(0)).unwrap()[0], ds.episode(0).r(1));
    /// ```
    pub fn lagged(&self) -> Result<LaggedData> {
        self.lagged_impl(false)
    }

    /// As [`Dataset::lagged`], plus the current actions a_0..a_{m-1}@0 as extra columns (for
    /// checking behavior-policy edges g_t → a_t, which the targets exclude).
    ///
    /// # Errors
    /// As [`Dataset::lagged`].
    pub fn lagged_with_actions(&self) -> Result<LaggedData> {
        self.lagged_impl(true)
    }

    /// Discounted returns-to-go aligned with the rows of [`Dataset::lagged`]: for the transition
    /// into slice t, R̂_t = Σ_{k>t} γ^{k−t−1} r_k (the return earned after slice t, the target of
    /// the direct credit route). Truncated at the episode end.
    ///
    /// # Errors
    /// `InvalidConfig` naming `gamma` unless 0 < γ ≤ 1.
    pub fn lagged_returns_to_go(&self, gamma: f64) -> Result<Vec<f64>> {
        if !(gamma > 0.0 && gamma <= 1.0) {
            return Err(crate::SynthError::config("gamma", gamma, "0 < gamma <= 1"));
        }
        let rtg = self.returns_to_go(gamma)?;
        let mut out = Vec::with_capacity(self.n_transitions());
        for e in self.episodes() {
            out.extend_from_slice(&rtg[e.start + 1..e.start + e.len]);
        }
        Ok(out)
    }

    /// The lagged view of [`Dataset::lagged`] without copying it: see [`LaggedRows`].
    ///
    /// # Complexity
    /// O(n) (one storage index per transition).
    ///
    /// # Errors
    /// As [`Dataset::lagged`]: [`CausalError::Data`] (wrapped) if there is no transition.
    pub fn lagged_rows(&self) -> Result<LaggedRows<'_>> {
        let (d, m) = (self.d(), self.m());
        let mut columns: Vec<Var> = (0..d).map(|i| Var::g(i, -1)).collect();
        columns.extend((0..m).map(|k| Var::a(k, -1)));
        columns.push(Var::r(-1));
        columns.extend((0..d).map(|i| Var::g(i, 0)));
        columns.push(Var::r(0));
        let mut prev = Vec::with_capacity(self.n_transitions());
        for e in self.episodes() {
            prev.extend((1..e.len).map(|t| e.start + t - 1));
        }
        if prev.is_empty() {
            return Err(CausalError::Data("no transitions (n = 0)".into()).into());
        }
        Ok(LaggedRows {
            ds: self,
            columns,
            prev,
        })
    }

    fn lagged_impl(&self, current_actions: bool) -> Result<LaggedData> {
        let (d, m) = (self.d(), self.m());
        let mut columns: Vec<Var> = (0..d).map(|i| Var::g(i, -1)).collect();
        columns.extend((0..m).map(|k| Var::a(k, -1)));
        columns.push(Var::r(-1));
        columns.extend((0..d).map(|i| Var::g(i, 0)));
        columns.push(Var::r(0));
        if current_actions {
            columns.extend((0..m).map(|k| Var::a(k, 0)));
        }
        let n = self.n_transitions();
        let p = columns.len();
        let mut data = vec![0.0; n * p];
        let mut episode = Vec::with_capacity(n);
        let (g, a, r) = (self.latents(), self.actions(), self.rewards());
        let mut row = 0;
        for e in self.episodes() {
            for t in 1..e.len {
                let (prev, cur) = (e.start + t - 1, e.start + t);
                let mut j = 0;
                let mut put = |v: f64| {
                    data[j * n + row] = v;
                    j += 1;
                };
                for i in 0..d {
                    put(g[prev * d + i]);
                }
                for k in 0..m {
                    put(a[prev * m + k]);
                }
                put(r[prev]);
                for i in 0..d {
                    put(g[cur * d + i]);
                }
                put(r[cur]);
                if current_actions {
                    for k in 0..m {
                        put(a[cur * m + k]);
                    }
                }
                episode.push(e.id);
                row += 1;
            }
        }
        Ok(LaggedData::new(
            columns,
            data,
            episode,
            d,
            m,
            self.action_levels(),
        )?)
    }
}
