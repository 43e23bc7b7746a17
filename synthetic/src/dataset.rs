//! The dataset: trajectories (g, a, r, o) per episode plus, when known, the truth that made
//! them (config, masks, weights).

use std::fmt;

use adacred_causal::unit_hash;
use adacred_causal::{Masks, VarNames, compact_set, distractors, g_min};
use serde::{Deserialize, Serialize};

use crate::config::GeneratorConfig;
use crate::error::{Result, SynthError};
use crate::generator::EpisodeKind;
use crate::observation::ObservationLayout;
use crate::weights::Weights;

/// Where one episode lives in a [`Dataset`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct EpisodeInfo {
    /// Episode id (the CSV `episode` column).
    pub id: u32,
    /// First row of the episode in the dataset's row-major storage.
    pub start: usize,
    /// Number of rows T_e (≥ 1); the episode holds T_e − 1 transitions.
    pub len: usize,
    /// Time index of the first row (0 for generated data; external CSVs may start elsewhere).
    pub t0: i64,
    /// Which policy produced it.
    pub kind: EpisodeKind,
}

/// Stored observations (patch tokens or linear mixing; identity observations are not stored).
#[derive(Debug, Clone, PartialEq)]
pub struct Observations {
    /// Layout of one observation vector.
    pub layout: ObservationLayout,
    /// Row-major, rows × `layout.dim`, aligned with the trajectory rows.
    pub data: Vec<f64>,
}

/// Trajectories of a latent MDP, with their truth when known.
///
/// # Rows and the RL tuple
/// Row t of an episode holds (g_t, a_t, r_t) in paper indexing (docs/THEORY.md, Definitions): g_t is the latent
/// state of slice t, a_t the action taken in slice t (after seeing o_t), and r_t the reward
/// *earned by the transition into slice t*, i.e. produced together with g_t from
/// (g_{t-1}, a_{t-1}); r_0 := 0 because no transition has happened yet (with a burn-in, r_0 is
/// the reward of the last discarded transition). The usual RL tuple (s_t, a_t, r_t, s_{t+1}) is
/// therefore (g_t, a_t, **r_{t+1}**, g_{t+1}): the RL reward of row t is stored in row t + 1.
/// An episode of T rows holds T − 1 transitions, and [`Dataset::lagged`] turns each into one
/// lagged sample (L_{t-1} = (g_{t-1}, a_{t-1}, r_{t-1}); targets (g_t, r_t)).
///
/// Storage is row-major and contiguous over all episodes (`latents()` is rows × d), so a
/// dataset of n rows holds exactly n·(d + m + 1) f64 (+ n·obs_dim with stored observations).
///
/// ```
/// use adacred_synthetic::{Generator, GeneratorConfig};
/// let mut cfg = GeneratorConfig::default();
/// cfg.episodes.n_episodes = 2;
/// cfg.episodes.horizon = 5;
/// let ds = Generator::new(&cfg).unwrap().generate().unwrap();
/// let ep = ds.episode(1);
/// assert_eq!(ep.len(), 5);
/// assert_eq!(ep.r(0), 0.0);             // r_0 := 0
/// assert_eq!(ep.g(2).len(), 10);        // g_2
/// let x = ds.lagged().unwrap();
/// assert_eq!(x.n(), 2 * 4);             // T − 1 transitions per episode
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    d: usize,
    m: usize,
    action_levels: Option<usize>,
    g: Vec<f64>,
    a: Vec<f64>,
    r: Vec<f64>,
    episodes: Vec<EpisodeInfo>,
    observations: Option<Observations>,
    config: Option<GeneratorConfig>,
    masks: Option<Masks>,
    weights: Option<Weights>,
    /// Display names of the variables (canonical unless read through a schema).
    var_names: VarNames,
}

/// One episode's rows (borrowed from a [`Dataset`]).
#[derive(Debug, Clone, Copy)]
pub struct EpisodeRef<'a> {
    /// Its place in the dataset.
    pub info: EpisodeInfo,
    d: usize,
    m: usize,
    g: &'a [f64],
    a: &'a [f64],
    r: &'a [f64],
    o: Option<(&'a [f64], usize)>,
}

impl<'a> EpisodeRef<'a> {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.r.len()
    }
    /// Whether the episode has no rows (never true for a valid dataset).
    pub fn is_empty(&self) -> bool {
        self.r.is_empty()
    }
    /// g_t (length d).
    pub fn g(&self, t: usize) -> &'a [f64] {
        &self.g[t * self.d..(t + 1) * self.d]
    }
    /// a_t (length m; discrete actions hold the level code).
    pub fn a(&self, t: usize) -> &'a [f64] {
        &self.a[t * self.m..(t + 1) * self.m]
    }
    /// r_t (reward of the transition into slice t).
    pub fn r(&self, t: usize) -> f64 {
        self.r[t]
    }
    /// o_t, when observations are stored.
    pub fn o(&self, t: usize) -> Option<&'a [f64]> {
        self.o.map(|(o, k)| &o[t * k..(t + 1) * k])
    }
    /// All stored observations of the episode, row-major T × obs_dim.
    pub fn observations(&self) -> Option<&'a [f64]> {
        self.o.map(|(o, _)| o)
    }
    /// All latents of the episode, row-major T × d.
    pub fn latents(&self) -> &'a [f64] {
        self.g
    }
    /// All actions, row-major T × m.
    pub fn actions(&self) -> &'a [f64] {
        self.a
    }
    /// All rewards, length T.
    pub fn rewards(&self) -> &'a [f64] {
        self.r
    }
    /// Discounted returns-to-go R̂_t = Σ_{k>t} γ^{k−t−1} r_k: the discounted sum of the RL
    /// rewards from row t on (the reward of a_t is r_{t+1}); R̂_{T−1} = 0
    /// ([`adacred_causal::returns_to_go`] on this episode's rewards).
    ///
    /// # Errors
    /// [`SynthError::Causal`] unless 0 ≤ γ ≤ 1.
    pub fn returns_to_go(&self, gamma: f64) -> Result<Vec<f64>> {
        Ok(adacred_causal::returns_to_go(
            self.r,
            &vec![0; self.r.len()],
            gamma,
        )?)
    }
    /// Undiscounted return Σ_{t≥1} r_t (the episode's total reward).
    pub fn total_return(&self) -> f64 {
        self.r.iter().skip(1).sum()
    }
}

impl Dataset {
    /// Assembles a dataset from row-major parts, validating every invariant.
    ///
    /// # Errors
    /// [`SynthError::InvalidArgument`] if lengths disagree with d, m and the episodes, an
    /// episode is empty or out of order, a value is not finite, a discrete action code is not an
    /// integer in 0..K, or the truth (masks / weights) has other dimensions.
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        d: usize,
        m: usize,
        action_levels: Option<usize>,
        g: Vec<f64>,
        a: Vec<f64>,
        r: Vec<f64>,
        episodes: Vec<EpisodeInfo>,
        observations: Option<Observations>,
        config: Option<GeneratorConfig>,
        masks: Option<Masks>,
        weights: Option<Weights>,
    ) -> Result<Self> {
        let bad =
            |name: &'static str, value: String, allowed: String| SynthError::InvalidArgument {
                name,
                value,
                allowed,
            };
        let n = r.len();
        if d == 0 {
            return Err(bad("d", "0".into(), ">= 1".into()));
        }
        if g.len() != n * d || a.len() != n * m {
            return Err(bad(
                "lengths",
                format!("g {}, a {}, r {}", g.len(), a.len(), n),
                format!("g = rows·d, a = rows·m with d = {d}, m = {m}"),
            ));
        }
        let mut next = 0;
        for (k, e) in episodes.iter().enumerate() {
            if e.start != next || e.len == 0 {
                return Err(bad(
                    "episodes",
                    format!("episode #{k} (id {}) start {} len {}", e.id, e.start, e.len),
                    format!("contiguous non-empty episodes; expected start {next}"),
                ));
            }
            next += e.len;
        }
        if next != n || n == 0 {
            return Err(bad(
                "episodes",
                format!("{next} rows covered"),
                format!("all {n} rows (n >= 1) covered"),
            ));
        }
        for (name, v) in [("g", &g), ("a", &a), ("r", &r)] {
            if let Some(p) = v.iter().position(|x| !x.is_finite()) {
                return Err(bad(name, format!("{} at index {p}", v[p]), "finite".into()));
            }
        }
        if let Some(k) = action_levels
            && let Some(p) = a
                .iter()
                .position(|&x| !(x >= 0.0 && x < k as f64 && x.fract() == 0.0))
        {
            return Err(bad(
                "a",
                format!("{} at row {}", a[p], p),
                format!("an integer level code in 0..{k}"),
            ));
        }
        if let Some(o) = &observations
            && o.data.len() != n * o.layout.dim
        {
            return Err(bad(
                "observations",
                format!("{} values", o.data.len()),
                format!("rows × dim = {n} × {}", o.layout.dim),
            ));
        }
        if let Some(mk) = &masks
            && (mk.d() != d || mk.m() != m)
        {
            return Err(bad(
                "masks",
                format!("d = {}, m = {}", mk.d(), mk.m()),
                format!("d = {d}, m = {m} as in the trajectories"),
            ));
        }
        if let Some(w) = &weights
            && (w.d != d || w.m != m)
        {
            return Err(bad(
                "weights",
                format!("d = {}, m = {}", w.d, w.m),
                format!("d = {d}, m = {m} as in the trajectories"),
            ));
        }
        Self::from_parts_unchecked(
            d,
            m,
            action_levels,
            g,
            a,
            r,
            episodes,
            observations,
            config,
            masks,
            weights,
        )
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn from_parts_unchecked(
        d: usize,
        m: usize,
        action_levels: Option<usize>,
        g: Vec<f64>,
        a: Vec<f64>,
        r: Vec<f64>,
        episodes: Vec<EpisodeInfo>,
        observations: Option<Observations>,
        config: Option<GeneratorConfig>,
        masks: Option<Masks>,
        weights: Option<Weights>,
    ) -> Result<Self> {
        Ok(Dataset {
            d,
            m,
            action_levels,
            g,
            a,
            r,
            episodes,
            observations,
            config,
            masks,
            weights,
            var_names: VarNames::canonical(d, m),
        })
    }

    /// The display names of the variables: the user's column names when the data were read
    /// through a [`crate::Schema`], else the canonical `g0…`, `a0…`, `r`.
    pub fn var_names(&self) -> &VarNames {
        &self.var_names
    }

    /// The same dataset with other display names (validated, d and m must agree).
    ///
    /// # Errors
    /// [`SynthError::InvalidArgument`] if the names have other dimensions;
    /// [`SynthError::Causal`] if a name is invalid or repeated.
    pub fn with_var_names(mut self, names: VarNames) -> Result<Self> {
        names.check()?;
        if (names.d(), names.m()) != (self.d, self.m) {
            return Err(SynthError::InvalidArgument {
                name: "var_names",
                value: format!("d = {}, m = {}", names.d(), names.m()),
                allowed: format!("d = {}, m = {} as in the trajectories", self.d, self.m),
            });
        }
        self.var_names = names;
        Ok(self)
    }

    /// Number of latents d.
    pub fn d(&self) -> usize {
        self.d
    }
    /// Number of action dimensions m (1 for discrete actions).
    pub fn m(&self) -> usize {
        self.m
    }
    /// `Some(K)` for discrete actions.
    pub fn action_levels(&self) -> Option<usize> {
        self.action_levels
    }
    /// Total rows Σ T_e.
    pub fn n_rows(&self) -> usize {
        self.r.len()
    }
    /// Total transitions Σ (T_e − 1) (= rows of [`Dataset::lagged`]).
    pub fn n_transitions(&self) -> usize {
        self.n_rows() - self.episodes.len()
    }
    /// Number of episodes.
    pub fn n_episodes(&self) -> usize {
        self.episodes.len()
    }
    /// Episode table.
    pub fn episodes(&self) -> &[EpisodeInfo] {
        &self.episodes
    }
    /// Episode number `k` (0-based position, not id).
    ///
    /// # Panics
    /// If `k >= n_episodes()`.
    pub fn episode(&self, k: usize) -> EpisodeRef<'_> {
        let info = self.episodes[k];
        let rows = info.start..info.start + info.len;
        EpisodeRef {
            info,
            d: self.d,
            m: self.m,
            g: &self.g[rows.start * self.d..rows.end * self.d],
            a: &self.a[rows.start * self.m..rows.end * self.m],
            r: &self.r[rows.clone()],
            o: self.observations.as_ref().map(|o| {
                let k = o.layout.dim;
                (&o.data[rows.start * k..rows.end * k], k)
            }),
        }
    }
    /// Iterates over the episodes.
    pub fn iter_episodes(&self) -> impl Iterator<Item = EpisodeRef<'_>> {
        (0..self.n_episodes()).map(|k| self.episode(k))
    }
    /// All latents, row-major rows × d.
    pub fn latents(&self) -> &[f64] {
        &self.g
    }
    /// All actions, row-major rows × m.
    pub fn actions(&self) -> &[f64] {
        &self.a
    }
    /// All rewards.
    pub fn rewards(&self) -> &[f64] {
        &self.r
    }
    /// Stored observations (patches / linear mixing).
    pub fn observations(&self) -> Option<&Observations> {
        self.observations.as_ref()
    }
    /// The generator config (absent for external CSVs).
    pub fn config(&self) -> Option<&GeneratorConfig> {
        self.config.as_ref()
    }
    /// The true masks (absent for external CSVs).
    pub fn masks(&self) -> Option<&Masks> {
        self.masks.as_ref()
    }
    /// The true weights (absent for external CSVs).
    pub fn weights(&self) -> Option<&Weights> {
        self.weights.as_ref()
    }
    pub(crate) fn into_rows(self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        (self.g, self.a, self.r)
    }
    /// The same trajectories without any truth (what an external CSV gives).
    pub fn without_truth(mut self) -> Self {
        self.config = None;
        self.masks = None;
        self.weights = None;
        self
    }
    /// Trajectory column names: `episode, t, g0..g{d-1}, a0..a{m-1}, r`.
    pub fn column_names(&self) -> Vec<String> {
        column_names(self.d, self.m)
    }
    /// Returns-to-go of every row (see [`EpisodeRef::returns_to_go`]), in row order.
    ///
    /// # Errors
    /// [`SynthError::Causal`] unless 0 ≤ γ ≤ 1.
    pub fn returns_to_go(&self, gamma: f64) -> Result<Vec<f64>> {
        let mut out = Vec::new();
        for e in self.iter_episodes() {
            out.extend(e.returns_to_go(gamma)?);
        }
        Ok(out)
    }

    /// Split by episode with the same rule as [`adacred_causal::LaggedData::split_by_episode`]
    /// (`unit_hash(seed, id) < train_fraction` goes to train), so a dataset split and a split of
    /// its lagged view agree.
    ///
    /// # Errors
    /// `InvalidArgument` unless 0 < train_fraction < 1 and both sides are non-empty.
    pub fn split_by_episode(&self, train_fraction: f64, seed: u64) -> Result<(Dataset, Dataset)> {
        if !(train_fraction > 0.0 && train_fraction < 1.0) {
            return Err(SynthError::InvalidArgument {
                name: "train_fraction",
                value: train_fraction.to_string(),
                allowed: "0 < train_fraction < 1".into(),
            });
        }
        let train = self.filter_episodes(|id| unit_hash(seed, id as u64) < train_fraction)?;
        let test = self.filter_episodes(|id| unit_hash(seed, id as u64) >= train_fraction)?;
        Ok((train, test))
    }

    /// The episodes whose id satisfies `keep`, with the same truth.
    ///
    /// # Errors
    /// `InvalidArgument` if no episode is kept.
    pub fn filter_episodes(&self, keep: impl Fn(u32) -> bool) -> Result<Dataset> {
        let (d, m) = (self.d, self.m);
        let (mut g, mut a, mut r, mut o, mut eps) = (vec![], vec![], vec![], vec![], vec![]);
        for e in self.iter_episodes().filter(|e| keep(e.info.id)) {
            let start = r.len();
            g.extend_from_slice(e.g);
            a.extend_from_slice(e.a);
            r.extend_from_slice(e.r);
            if let Some((od_data, _)) = e.o {
                o.extend_from_slice(od_data);
            }
            eps.push(EpisodeInfo { start, ..e.info });
        }
        if eps.is_empty() {
            return Err(SynthError::InvalidArgument {
                name: "train_fraction",
                value: "a split".into(),
                allowed: "both sides with at least one episode".into(),
            });
        }
        let observations = self.observations.as_ref().map(|ob| Observations {
            layout: ob.layout.clone(),
            data: o,
        });
        Self::from_parts_unchecked(
            d,
            m,
            self.action_levels,
            g,
            a,
            r,
            eps,
            observations,
            self.config.clone(),
            self.masks.clone(),
            self.weights.clone(),
        )
        .map(|mut ds| {
            ds.var_names = self.var_names.clone();
            ds
        })
    }

    /// Summary statistics (what `adacred verify` prints).
    pub fn summary(&self) -> DatasetSummary {
        let n = self.n_rows();
        let mean_sd = |get: &dyn Fn(usize) -> f64| {
            let mu = (0..n).map(get).sum::<f64>() / n as f64;
            let var = (0..n).map(|r| (get(r) - mu).powi(2)).sum::<f64>() / (n.max(2) - 1) as f64;
            (mu, var.sqrt())
        };
        let latent = (0..self.d)
            .map(|i| mean_sd(&|r| self.g[r * self.d + i]))
            .collect();
        let action = (0..self.m)
            .map(|k| mean_sd(&|r| self.a[r * self.m + k]))
            .collect();
        let reward = mean_sd(&|r| self.r[r]);
        let returns: Vec<f64> = self.iter_episodes().map(|e| e.total_return()).collect();
        let rmean = returns.iter().sum::<f64>() / returns.len() as f64;
        DatasetSummary {
            d: self.d,
            m: self.m,
            action_levels: self.action_levels,
            n_episodes: self.n_episodes(),
            n_rows: n,
            n_transitions: self.n_transitions(),
            latent,
            action,
            reward,
            mean_return: rmean,
            observation_dim: self.observations.as_ref().map(|o| o.layout.dim),
        }
    }
}

/// Trajectory column names for d latents and m actions.
pub fn column_names(d: usize, m: usize) -> Vec<String> {
    ["episode".to_string(), "t".to_string()]
        .into_iter()
        .chain((0..d).map(|i| format!("g{i}")))
        .chain((0..m).map(|k| format!("a{k}")))
        .chain(std::iter::once("r".to_string()))
        .collect()
}

/// Summary of a dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetSummary {
    /// Latents.
    pub d: usize,
    /// Action dimensions.
    pub m: usize,
    /// Discrete levels.
    pub action_levels: Option<usize>,
    /// Episodes.
    pub n_episodes: usize,
    /// Rows.
    pub n_rows: usize,
    /// Transitions.
    pub n_transitions: usize,
    /// (mean, sd) of each latent.
    pub latent: Vec<(f64, f64)>,
    /// (mean, sd) of each action dimension.
    pub action: Vec<(f64, f64)>,
    /// (mean, sd) of the reward.
    pub reward: (f64, f64),
    /// Mean undiscounted episode return.
    pub mean_return: f64,
    /// Observation dimension when observations are stored.
    pub observation_dim: Option<usize>,
}

impl fmt::Display for DatasetSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} episodes, {} rows, {} transitions; d = {}, m = {}{}",
            self.n_episodes,
            self.n_rows,
            self.n_transitions,
            self.d,
            self.m,
            match self.action_levels {
                Some(k) => format!(" (discrete, {k} levels)"),
                None => " (continuous)".into(),
            }
        )?;
        write!(f, "latent mean/sd:")?;
        for (i, (mu, sd)) in self.latent.iter().enumerate() {
            write!(f, " g{i} {mu:+.2}/{sd:.2}")?;
        }
        writeln!(f)?;
        write!(f, "action mean/sd:")?;
        for (k, (mu, sd)) in self.action.iter().enumerate() {
            write!(f, " a{k} {mu:+.2}/{sd:.2}")?;
        }
        writeln!(f)?;
        writeln!(
            f,
            "reward mean/sd: {:+.3}/{:.3}; mean episode return {:+.2}",
            self.reward.0, self.reward.1, self.mean_return
        )?;
        if let Some(k) = self.observation_dim {
            writeln!(f, "observations: {k} values per row")?;
        }
        Ok(())
    }
}

/// The true structure of a dataset, as `adacred verify` prints it.
pub fn describe_truth(masks: &Masks) -> String {
    let fmt_set = |v: Vec<usize>| {
        let items: Vec<String> = v.iter().map(|i| format!("g{i}")).collect();
        format!("{{{}}}", items.join(", "))
    };
    format!(
        "{masks}g^min       = {}\ncompact set = {}\ndistractors = {}\n",
        fmt_set(g_min(masks)),
        fmt_set(compact_set(masks)),
        fmt_set(distractors(masks))
    )
}
