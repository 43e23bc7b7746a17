//! The generator: a validated config compiled into sparse row lists, and the episode loop.
//!
//! Cost model: per transition O(nnz(c_gg) + nnz(c_ag) + d) flops and d + 1 noise draws; no
//! allocation per step (rows are written in place into the preallocated output). Episodes draw
//! from independent streams (`rng::EPISODE_STREAM_BASE + e`), so they run in parallel (rayon)
//! and still give bit-identical output for any thread count.

use std::path::Path;

use adacred_causal::Masks;
use nalgebra::DMatrix;
use rand::Rng;
use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use rand::seq::SliceRandom;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{
    ActionDistribution, EdgeFn, GeneratorConfig, InitialState, MechanismKind, RewardFamily,
    StructureSource,
};
use crate::dataset::{Dataset, EpisodeInfo, Observations};
use crate::error::{Result, SynthError};
use crate::linalg::psd_sqrt;
use crate::noise::NoiseSampler;
use crate::rng::{EPISODE_STREAM_BASE, MIXTURE_STREAM, stream_rng};
use crate::structure::sample_structure;
use crate::weights::{PolicyParams, Weights};

/// One episode's output slices: (index, g, a, r, observations).
type EpisodeJob<'a> = (
    usize,
    &'a mut [f64],
    &'a mut [f64],
    &'a mut [f64],
    Option<&'a mut [f64]>,
);

/// Which policy produced an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeKind {
    /// The configured behavior policy (exogenous, linear feedback or LQR).
    Behavior,
    /// Mixture: exogenous random actions.
    Random,
    /// Mixture: the LQR gain scaled by `medium_gain`, plus noise.
    Medium,
    /// Mixture: the LQR policy plus noise.
    Expert,
    /// Unknown (an external CSV).
    Unknown,
}

/// How actions are chosen in one episode.
#[derive(Debug, Clone)]
pub(crate) enum ActionRule {
    /// Exogenous: N(0, s²) or U(−√3 s, √3 s) per dimension; uniform levels if discrete.
    Random { gaussian: bool, scale: f64 },
    /// Linear in g_t (sparse rows): continuous a_k = row_k·g + noise·N(0,1); discrete
    /// a = argmax_l row_l·g + noise·Gumbel.
    Linear {
        rows: Vec<Vec<(usize, f64)>>,
        noise: f64,
    },
}

/// Sparse compiled mechanism (CSR rows of parents).
#[derive(Debug, Clone)]
pub(crate) struct Compiled {
    pub d: usize,
    pub m: usize,
    pub levels: Option<usize>,
    linear: bool,
    gg_ptr: Vec<usize>,
    gg_col: Vec<usize>,
    gg_w: Vec<f64>,
    gg_f: Vec<EdgeFn>,
    ag_ptr: Vec<usize>,
    ag_col: Vec<usize>,
    ag_w: Vec<f64>,
    ag_table: Vec<f64>,
    rg: Vec<(usize, f64)>,
    reward: RewardFamily,
    gr: Vec<(usize, f64, EdgeFn)>,
    ar: Vec<(usize, f64)>,
    ar_table: Vec<f64>,
    noise_g: NoiseSampler,
    noise_r: NoiseSampler,
}

fn sparse_rows(g: &DMatrix<f64>) -> Vec<Vec<(usize, f64)>> {
    (0..g.nrows())
        .map(|k| {
            (0..g.ncols())
                .filter(|&j| g[(k, j)] != 0.0)
                .map(|j| (j, g[(k, j)]))
                .collect()
        })
        .collect()
}

impl Compiled {
    fn new(w: &Weights) -> Self {
        let d = w.d;
        let m = w.m;
        let (mut gg_ptr, mut gg_col, mut gg_w, mut gg_f) = (vec![0], vec![], vec![], vec![]);
        for i in 0..d {
            for j in 0..d {
                if w.g_to_g[i][j] != 0.0 {
                    gg_col.push(j);
                    gg_w.push(w.g_to_g[i][j]);
                    gg_f.push(w.g_to_g_fn.as_ref().map_or(EdgeFn::Linear, |f| f[i][j]));
                }
            }
            gg_ptr.push(gg_col.len());
        }
        let (mut ag_ptr, mut ag_col, mut ag_w) = (vec![0], vec![], vec![]);
        let mut ag_table = vec![];
        match w.action_levels {
            None => {
                for i in 0..d {
                    for k in 0..m {
                        if w.a_to_g[i][k] != 0.0 {
                            ag_col.push(k);
                            ag_w.push(w.a_to_g[i][k]);
                        }
                    }
                    ag_ptr.push(ag_col.len());
                }
            }
            Some(_) => {
                for row in &w.a_to_g {
                    ag_table.extend_from_slice(row);
                }
            }
        }
        let rg = (0..d)
            .filter(|&i| w.r_to_g[i] != 0.0)
            .map(|i| (i, w.r_to_g[i]))
            .collect();
        let gr = (0..d)
            .filter(|&i| w.g_to_r[i] != 0.0)
            .map(|i| {
                let f = w.g_to_r_fn.as_ref().map_or(EdgeFn::Linear, |f| f[i]);
                (i, w.g_to_r[i], f)
            })
            .collect();
        let (ar, ar_table) = match w.action_levels {
            None => (
                (0..m)
                    .filter(|&k| w.a_to_r[k] != 0.0)
                    .map(|k| (k, w.a_to_r[k]))
                    .collect(),
                vec![],
            ),
            Some(_) => (vec![], w.a_to_r.clone()),
        };
        Compiled {
            d,
            m,
            levels: w.action_levels,
            linear: w.mechanism == MechanismKind::Linear,
            gg_ptr,
            gg_col,
            gg_w,
            gg_f,
            ag_ptr,
            ag_col,
            ag_w,
            ag_table,
            rg,
            reward: w.reward,
            gr,
            ar,
            ar_table,
            noise_g: w.noise.sampler(w.latent_noise_scale),
            noise_r: w.noise.sampler(w.reward_noise_scale),
        }
    }

    /// One transition: writes g_t into `g_out` and returns r_t (paper indexing, docs/THEORY.md, Definitions).
    #[inline]
    pub(crate) fn transition<R: Rng + ?Sized>(
        &self,
        g_prev: &[f64],
        a_prev: &[f64],
        r_prev: f64,
        g_out: &mut [f64],
        rng: &mut R,
    ) -> f64 {
        let d = self.d;
        for x in g_out.iter_mut() {
            *x = self.noise_g.draw(rng);
        }
        if self.linear {
            for (i, out) in g_out.iter_mut().enumerate().take(d) {
                let (lo, hi) = (self.gg_ptr[i], self.gg_ptr[i + 1]);
                let mut s = 0.0;
                for e in lo..hi {
                    s += self.gg_w[e] * g_prev[self.gg_col[e]];
                }
                *out += s;
            }
        } else {
            for (i, out) in g_out.iter_mut().enumerate().take(d) {
                let (lo, hi) = (self.gg_ptr[i], self.gg_ptr[i + 1]);
                let mut s = 0.0;
                for e in lo..hi {
                    s += self.gg_w[e] * self.gg_f[e].eval(g_prev[self.gg_col[e]]);
                }
                *out += s;
            }
        }
        match self.levels {
            None => {
                for (i, out) in g_out.iter_mut().enumerate().take(d) {
                    let (lo, hi) = (self.ag_ptr[i], self.ag_ptr[i + 1]);
                    for e in lo..hi {
                        *out += self.ag_w[e] * a_prev[self.ag_col[e]];
                    }
                }
            }
            Some(kl) => {
                let level = a_prev[0] as usize;
                for (i, out) in g_out.iter_mut().enumerate().take(d) {
                    *out += self.ag_table[i * kl + level];
                }
            }
        }
        for &(i, w) in &self.rg {
            g_out[i] += w * r_prev;
        }
        self.reward(g_prev, a_prev, rng)
    }

    /// r_t from (g_{t-1}, a_{t-1}).
    #[inline]
    fn reward<R: Rng + ?Sized>(&self, g_prev: &[f64], a_prev: &[f64], rng: &mut R) -> f64 {
        let mut r = 0.0;
        match self.reward {
            RewardFamily::Linear => {
                for &(i, w, _) in &self.gr {
                    r += w * g_prev[i];
                }
                for &(k, w) in &self.ar {
                    r += w * a_prev[k];
                }
            }
            RewardFamily::Quadratic => {
                for &(i, q, _) in &self.gr {
                    r -= q * g_prev[i] * g_prev[i];
                }
                for &(k, c) in &self.ar {
                    r -= c * a_prev[k] * a_prev[k];
                }
            }
            RewardFamily::Nonlinear => {
                for &(i, w, f) in &self.gr {
                    r += w * f.eval(g_prev[i]);
                }
                for &(k, w) in &self.ar {
                    r += w * a_prev[k];
                }
            }
        }
        if self.levels.is_some() {
            r += self.ar_table[a_prev[0] as usize];
        }
        r + self.noise_r.draw(rng)
    }

    /// Draws a_t from `rule` at latent state `g` into `out`.
    #[inline]
    pub(crate) fn act<R: Rng + ?Sized>(
        &self,
        rule: &ActionRule,
        g: &[f64],
        rng: &mut R,
        out: &mut [f64],
    ) {
        match (rule, self.levels) {
            (ActionRule::Random { .. }, Some(kl)) => out[0] = rng.random_range(0..kl) as f64,
            (ActionRule::Random { gaussian, scale }, None) => {
                for x in out.iter_mut() {
                    *x = if *gaussian {
                        let z: f64 = StandardNormal.sample(rng);
                        scale * z
                    } else {
                        let h = scale * 3f64.sqrt();
                        rng.random_range(-h..h)
                    };
                }
            }
            (ActionRule::Linear { rows, noise }, None) => {
                for (x, row) in out.iter_mut().zip(rows) {
                    let mut s: f64 = row.iter().map(|&(j, w)| w * g[j]).sum();
                    if *noise > 0.0 {
                        let z: f64 = StandardNormal.sample(rng);
                        s += noise * z;
                    }
                    *x = s;
                }
            }
            (ActionRule::Linear { rows, noise }, Some(_)) => {
                let mut best = (f64::NEG_INFINITY, 0usize);
                for (l, row) in rows.iter().enumerate() {
                    let mut s: f64 = row.iter().map(|&(j, w)| w * g[j]).sum();
                    if *noise > 0.0 {
                        let u: f64 = rng.random::<f64>().max(1e-300);
                        s += noise * -(-u.ln()).ln();
                    }
                    if s > best.0 {
                        best = (s, l);
                    }
                }
                out[0] = best.1 as f64;
            }
        }
    }
}

/// A validated, compiled generator: masks, weights, and everything needed to draw episodes.
///
/// ```
/// use adacred_synthetic::{Generator, GeneratorConfig};
/// let mut cfg = GeneratorConfig::default();
/// cfg.episodes.n_episodes = 3;
/// let generator = Generator::new(&cfg).unwrap();
/// let ds = generator.generate().unwrap();
/// assert_eq!(ds.n_rows(), 3 * 101);
/// assert_eq!(ds.n_transitions(), 3 * 100);
/// assert_eq!(generator.generate().unwrap(), ds); // deterministic
/// ```
#[derive(Debug, Clone)]
pub struct Generator {
    config: GeneratorConfig,
    masks: Masks,
    weights: Weights,
    compiled: Compiled,
    kinds: Vec<EpisodeKind>,
    init_factor: Option<DMatrix<f64>>,
}

impl Generator {
    /// Validates `config`, resolves the masks (sampled / explicit / file), draws the weights and
    /// checks stability and the LQR solution.
    ///
    /// # Errors
    /// Any [`GeneratorConfig::validate`] or [`Weights::sample`] error; [`SynthError::Io`] /
    /// `InvalidConfig` if a masks file cannot be read; `NotApplicable` for a stationary initial
    /// state outside the linear-Gaussian model.
    pub fn new(config: &GeneratorConfig) -> Result<Self> {
        config.validate()?;
        let input_masks = match &config.structure {
            StructureSource::Sampled(spec) => sample_structure(spec, config.seed)?,
            StructureSource::Explicit { masks } => masks.clone(),
            StructureSource::File { path } => read_masks_file(path)?,
        };
        if input_masks.m() == 0 {
            return Err(SynthError::config(
                "structure masks a_to_r",
                "0 entries",
                "m >= 1 action dimensions",
            ));
        }
        let (weights, masks) = Weights::sample(config, &input_masks)?;
        // A `file` source becomes `explicit` with the masks as read (before the policy block is
        // completed), so that the written config.json regenerates the same dataset alone.
        let mut resolved = config.clone();
        if let StructureSource::File { .. } = &config.structure {
            resolved.structure = StructureSource::Explicit { masks: input_masks };
        }
        let compiled = Compiled::new(&weights);
        let kinds = episode_kinds(config, &weights);
        let init_factor = match config.episodes.initial {
            InitialState::StandardNormal => None,
            InitialState::Stationary => {
                let sys = weights.augmented_system().map_err(|e| {
                    SynthError::NotApplicable(format!(
                        "episodes.initial = stationary needs the augmented linear system ({e}); \
                         use standard_normal with episodes.burn_in instead"
                    ))
                })?;
                let s = sys.stationary_covariance()?;
                let (d, m) = (weights.d, weights.m);
                let idx: Vec<usize> = (0..d).chain(std::iter::once(d + m)).collect();
                let sub = DMatrix::from_fn(d + 1, d + 1, |i, j| s[(idx[i], idx[j])]);
                Some(psd_sqrt(&sub))
            }
        };
        Ok(Generator {
            config: resolved,
            masks,
            weights,
            compiled,
            kinds,
            init_factor,
        })
    }

    /// The resolved config: a `file` structure source is replaced by the explicit masks.
    pub fn config(&self) -> &GeneratorConfig {
        &self.config
    }
    /// The true masks (policy block completed for LQR / mixture policies).
    pub fn masks(&self) -> &Masks {
        &self.masks
    }
    /// The true weights.
    pub fn weights(&self) -> &Weights {
        &self.weights
    }
    /// Kind of each episode (all [`EpisodeKind::Behavior`] unless the policy is a mixture).
    pub fn episode_kinds(&self) -> &[EpisodeKind] {
        &self.kinds
    }
    /// Number of latents.
    pub fn d(&self) -> usize {
        self.weights.d
    }
    /// Number of action dimensions.
    pub fn m(&self) -> usize {
        self.weights.m
    }
    pub(crate) fn compiled(&self) -> &Compiled {
        &self.compiled
    }

    /// The action rule of an episode kind.
    pub(crate) fn rule(&self, kind: EpisodeKind) -> ActionRule {
        match (&self.weights.policy, kind) {
            (
                PolicyParams::Exogenous {
                    distribution,
                    scale,
                },
                _,
            ) => ActionRule::Random {
                gaussian: *distribution == ActionDistribution::Gaussian,
                scale: *scale,
            },
            (PolicyParams::LinearFeedback { gain, noise_scale }, _) => ActionRule::Linear {
                rows: sparse_rows(&DMatrix::from_fn(gain.len(), self.d(), |k, j| gain[k][j])),
                noise: *noise_scale,
            },
            (PolicyParams::Lqr { noise_scale }, _) => self.lqr_rule(1.0, *noise_scale),
            (PolicyParams::Mixture { random_scale, .. }, EpisodeKind::Random) => {
                ActionRule::Random {
                    gaussian: true,
                    scale: *random_scale,
                }
            }
            (
                PolicyParams::Mixture {
                    medium_gain,
                    noise_scale,
                    ..
                },
                EpisodeKind::Medium,
            ) => self.lqr_rule(*medium_gain, *noise_scale),
            (PolicyParams::Mixture { noise_scale, .. }, _) => self.lqr_rule(1.0, *noise_scale),
        }
    }

    /// a = −scale·K g + noise.
    pub(crate) fn lqr_rule(&self, scale: f64, noise: f64) -> ActionRule {
        let k = self.weights.lqr_gain().expect("LQR present for LQR rules");
        ActionRule::Linear {
            rows: sparse_rows(&(-k * scale)),
            noise,
        }
    }

    /// Draws the initial (g_0, r_0) into `g` and returns r_0.
    pub(crate) fn initial_state(&self, rng: &mut ChaCha8Rng, g: &mut [f64]) -> f64 {
        let d = self.d();
        match &self.init_factor {
            None => {
                for x in g.iter_mut() {
                    *x = StandardNormal.sample(rng);
                }
                0.0
            }
            Some(l) => {
                let z: Vec<f64> = (0..=d).map(|_| StandardNormal.sample(rng)).collect();
                for (i, x) in g.iter_mut().enumerate() {
                    *x = (0..=d).map(|j| l[(i, j)] * z[j]).sum();
                }
                (0..=d).map(|j| l[(d, j)] * z[j]).sum()
            }
        }
    }

    /// Fills one episode's rows (`g`: T×d, `a`: T×m, `r`: T, `o`: T×obs_dim when stored).
    pub(crate) fn run_episode(
        &self,
        e: usize,
        g: &mut [f64],
        a: &mut [f64],
        r: &mut [f64],
        mut o: Option<&mut [f64]>,
    ) {
        let c = &self.compiled;
        let (d, m) = (c.d, c.m);
        let horizon = r.len();
        let mut rng = stream_rng(self.config.seed, EPISODE_STREAM_BASE + e as u64);
        let rule = self.rule(self.kinds[e]);
        let obs = &self.weights.observation;
        let od = obs.dim();
        // row 0 (after burn-in)
        r[0] = self.initial_state(&mut rng, &mut g[..d]);
        let burn = self.config.episodes.burn_in;
        if burn > 0 {
            let mut cur = g[..d].to_vec();
            let mut next = vec![0.0; d];
            let mut act = vec![0.0; m];
            let mut rc = r[0];
            for _ in 0..burn {
                c.act(&rule, &cur, &mut rng, &mut act);
                rc = c.transition(&cur, &act, rc, &mut next, &mut rng);
                std::mem::swap(&mut cur, &mut next);
            }
            g[..d].copy_from_slice(&cur);
            r[0] = rc;
        }
        for t in 0..horizon {
            if t > 0 {
                let (prev, cur) = g.split_at_mut(t * d);
                r[t] = c.transition(
                    &prev[(t - 1) * d..],
                    &a[(t - 1) * m..t * m],
                    r[t - 1],
                    &mut cur[..d],
                    &mut rng,
                );
            }
            c.act(
                &rule,
                &g[t * d..(t + 1) * d],
                &mut rng,
                &mut a[t * m..(t + 1) * m],
            );
            if let Some(o) = o.as_deref_mut() {
                obs.render(
                    &g[t * d..(t + 1) * d],
                    &mut rng,
                    &mut o[t * od..(t + 1) * od],
                );
            }
        }
    }

    /// Generates the whole dataset in memory (episodes in parallel; output independent of the
    /// number of threads).
    ///
    /// # Errors
    /// `InvalidConfig` if the row count does not fit in memory addressing.
    pub fn generate(&self) -> Result<Dataset> {
        let ep = &self.config.episodes;
        let (n, t) = (ep.n_episodes, ep.horizon);
        let (d, m) = (self.d(), self.m());
        let rows = n
            .checked_mul(t)
            .filter(|r| r.checked_mul(d.max(m).max(1)).is_some())
            .ok_or_else(|| {
                SynthError::config(
                    "episodes.n_episodes × episodes.horizon",
                    n * t,
                    "fits memory",
                )
            })?;
        let obs = &self.weights.observation;
        let od = if obs.is_stored() { obs.dim() } else { 0 };
        let mut g = vec![0.0; rows * d];
        let mut a = vec![0.0; rows * m];
        let mut r = vec![0.0; rows];
        let mut o = vec![0.0; rows * od];
        {
            let mut jobs: Vec<EpisodeJob<'_>> = Vec::with_capacity(n);
            let mut gi = g.chunks_mut(t * d);
            let mut ai = a.chunks_mut((t * m).max(1));
            let mut ri = r.chunks_mut(t);
            let mut oi = (od > 0).then(|| o.chunks_mut(t * od));
            for e in 0..n {
                let ge = gi.next().expect("sized");
                let ae: &mut [f64] = if m > 0 {
                    ai.next().expect("sized")
                } else {
                    &mut []
                };
                let re = ri.next().expect("sized");
                let oe = oi.as_mut().map(|it| it.next().expect("sized"));
                jobs.push((e, ge, ae, re, oe));
            }
            jobs.into_par_iter().for_each(|(e, ge, ae, re, oe)| {
                self.run_episode(e, ge, ae, re, oe);
            });
        }
        let episodes = (0..n)
            .map(|e| EpisodeInfo {
                id: e as u32,
                start: e * t,
                len: t,
                t0: 0,
                kind: self.kinds[e],
            })
            .collect();
        let observations = (od > 0).then(|| Observations {
            layout: obs.layout(),
            data: o,
        });
        Dataset::from_parts_unchecked(
            d,
            m,
            self.weights.action_levels,
            g,
            a,
            r,
            episodes,
            observations,
            Some(self.config.clone()),
            Some(self.masks.clone()),
            Some(self.weights.clone()),
        )
    }
}

fn read_masks_file(path: &Path) -> Result<Masks> {
    let text = std::fs::read_to_string(path).map_err(|e| SynthError::io(path, e))?;
    Masks::from_json(crate::io::strip_bom(&text)).map_err(|e| SynthError::InFile {
        file: path.to_path_buf(),
        error: Box::new(SynthError::Causal(e)),
    })
}

/// Episode kinds: exact counts by largest remainder, shuffled on the mixture stream.
fn episode_kinds(config: &GeneratorConfig, w: &Weights) -> Vec<EpisodeKind> {
    let n = config.episodes.n_episodes;
    match &w.policy {
        PolicyParams::Mixture { fractions, .. } => {
            let raw: Vec<f64> = fractions.iter().map(|f| f * n as f64).collect();
            let mut counts: Vec<usize> = raw.iter().map(|x| x.floor() as usize).collect();
            let mut rest = n - counts.iter().sum::<usize>();
            let mut order: Vec<usize> = (0..3).collect();
            order.sort_by(|&i, &j| {
                let (fi, fj) = (raw[i] - raw[i].floor(), raw[j] - raw[j].floor());
                fj.total_cmp(&fi).then(i.cmp(&j))
            });
            for &i in order.iter().cycle() {
                if rest == 0 {
                    break;
                }
                counts[i] += 1;
                rest -= 1;
            }
            let mut kinds = Vec::with_capacity(n);
            for (kind, c) in [
                EpisodeKind::Random,
                EpisodeKind::Medium,
                EpisodeKind::Expert,
            ]
            .into_iter()
            .zip(counts)
            {
                kinds.extend(std::iter::repeat_n(kind, c));
            }
            kinds.shuffle(&mut stream_rng(config.seed, MIXTURE_STREAM));
            kinds
        }
        _ => vec![EpisodeKind::Behavior; n],
    }
}
