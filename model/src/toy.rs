//! Tiny in-crate generators for tests, examples and benchmarks — not the project's generator
//! (that is `adacred-synthetic`); they exist so this crate can be checked on its own.
//!
//! * [`nonlinear_additive`]: a latent MDP with sparse random masks and additive nonlinear edge
//!   functions (tanh, sin, clipped square), returned as [`LaggedData`] with its true [`Masks`].
//! * [`toy_trajectories`]: patch-token episodes for the transformer (one patch per latent, a
//!   random nonlinear embedding of it, plus distractor patches).
//! * [`tiny_patch_mixture`] and [`tiny_run_config`]: the smallest synthetic dataset and run
//!   config the end-to-end tests (train → run directory → eval / credit) use.

// The simulators index several parallel mask / mechanism tables by the same (i, j, k): index
// loops read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use adacred_causal::{LaggedData, Masks, Var};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use crate::config::RunConfig;
use crate::data::{ActionSpace, Episode, TrajectoryData};
use crate::error::Result;
use crate::patch_mixture::PatchMixture;

/// A 12-episode × 12-step patch mixture: d = 5 (2 distractor latents), 3-dim patches plus 2
/// noise patches, 40% / 30% / 30% random / medium / expert.
pub fn tiny_patch_mixture() -> PatchMixture {
    PatchMixture {
        seed: 21,
        d: 5,
        n_distractors: 2,
        patch_dim: 3,
        distractor_patches: 2,
        episodes: 12,
        horizon: 12,
        mix: [0.4, 0.3, 0.3],
    }
}

/// A run config that trains in well under a second: D = 8, 2 heads, 1 layer, K = 4, batch 4,
/// 4 + 4 steps, no progress bar.
pub fn tiny_run_config() -> RunConfig {
    let mut rc = RunConfig::default();
    rc.model.spatial_dim = 8;
    rc.model.temporal_dim = 8;
    rc.model.spatial_heads = 2;
    rc.model.temporal_heads = 2;
    rc.model.layers = 1;
    rc.model.context_len = 4;
    rc.train.stage1_steps = 4;
    rc.train.stage2_steps = 4;
    rc.train.batch_size = 4;
    rc.train.progress = false;
    rc
}

/// One nonlinear edge function: `kind` 0 = tanh(1.5x), 1 = sin(1.5x), 2 = min(x², 4)/2 − 0.5.
#[derive(Debug, Clone, Copy)]
struct EdgeFn {
    kind: u8,
    w: f64,
}

impl EdgeFn {
    fn eval(self, x: f64) -> f64 {
        self.w
            * match self.kind {
                0 => (1.5 * x).tanh(),
                1 => (1.5 * x).sin(),
                _ => (x * x).min(4.0) / 2.0 - 0.5,
            }
    }
    fn random(rng: &mut ChaCha8Rng, kinds: u8) -> Self {
        let mag = rng.random_range(0.6..1.0);
        let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
        EdgeFn {
            kind: rng.random_range(0..kinds),
            w: mag * sign,
        }
    }
}

/// A nonlinear additive latent MDP with `d` latents and `m` exogenous N(0,1) actions:
/// `g_{i,t} = Σ_j f_ij(g_{j,t-1}) + Σ_k f_ik(a_{k,t-1}) + f_i(r_{t-1}) + 0.5 ε`,
/// `r_t = Σ_j f_j(g_{j,t-1}) + Σ_k f_k(a_{k,t-1}) + 0.3 ε`, every f a random tanh / sin /
/// clipped square with weight ±[0.6, 1) (self edges: 0.4–0.6 · tanh(1.5x), so no latent is
/// bistable). Masks: every latent has its self edge, one extra latent
/// parent with probability 0.6; a→g edges with probability 0.2; r→g with probability 0.15;
/// g→r for 2 random latents (at least); a→r with probability 0.5. All latents rendered.
///
/// Returns the masks, `n_episodes · (t_len − 1)` lagged transitions, and for every true edge
/// its signal share Var(f(x)) / Var(target) on the sample (how hard it is to detect).
///
/// # Errors
/// If `d < 2`, `t_len < 2` or `n_episodes = 0` (as [`crate::ModelError::Data`]).
pub fn nonlinear_additive(
    d: usize,
    m: usize,
    n_episodes: usize,
    t_len: usize,
    seed: u64,
) -> Result<NonlinearAdditive> {
    if d < 2 || t_len < 2 || n_episodes == 0 {
        return Err(crate::ModelError::Data(format!(
            "nonlinear_additive needs d >= 2, t_len >= 2, n_episodes >= 1 (got {d}, {t_len}, {n_episodes})"
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut masks = Masks::empty(d, m)?;
    let mut fg = vec![vec![None; d]; d];
    let mut fa = vec![vec![None; m]; d];
    let mut frg = vec![None; d];
    for i in 0..d {
        masks.set_g_to_g(i, i, true)?;
        // self edge: slope 1.5·w < 1 keeps each latent unimodal (w ≥ 0.67 makes tanh
        // dynamics bistable, and even functions of a bistable latent are nearly constant)
        fg[i][i] = Some(EdgeFn {
            kind: 0,
            w: rng.random_range(0.4..0.6),
        });
        if rng.random::<f64>() < 0.6 {
            let mut j = rng.random_range(0..d - 1);
            if j >= i {
                j += 1;
            }
            masks.set_g_to_g(i, j, true)?;
            fg[i][j] = Some(EdgeFn::random(&mut rng, 3));
        }
        for k in 0..m {
            if rng.random::<f64>() < 0.2 {
                masks.set_a_to_g(i, k, true)?;
                fa[i][k] = Some(EdgeFn::random(&mut rng, 2));
            }
        }
        if rng.random::<f64>() < 0.15 {
            masks.set_r_to_g(i, true)?;
            frg[i] = Some(EdgeFn::random(&mut rng, 2));
        }
        masks.set_g_to_o(i, true)?;
    }
    let mut fgr = vec![None; d];
    let first = rng.random_range(0..d);
    let mut second = rng.random_range(0..d - 1);
    if second >= first {
        second += 1;
    }
    for j in [first, second] {
        masks.set_g_to_r(j, true)?;
        fgr[j] = Some(EdgeFn::random(&mut rng, 3));
    }
    let mut far = vec![None; m];
    for (k, f) in far.iter_mut().enumerate() {
        if rng.random::<f64>() < 0.5 {
            masks.set_a_to_r(k, true)?;
            *f = Some(EdgeFn::random(&mut rng, 2));
        }
    }

    let n = n_episodes * (t_len - 1);
    let mut columns = Vec::new();
    for i in 0..d {
        columns.push(Var::g(i, -1));
    }
    for k in 0..m {
        columns.push(Var::a(k, -1));
    }
    columns.push(Var::r(-1));
    for i in 0..d {
        columns.push(Var::g(i, 0));
    }
    columns.push(Var::r(0));
    let p = columns.len();
    let mut data = vec![0.0; n * p];
    let mut episode = Vec::with_capacity(n);
    let mut row = 0;
    let normal = |rng: &mut ChaCha8Rng| -> f64 { StandardNormal.sample(rng) };
    for ep in 0..n_episodes {
        let mut g: Vec<f64> = (0..d).map(|_| normal(&mut rng)).collect();
        let mut r = 0.0;
        let mut a: Vec<f64> = (0..m).map(|_| normal(&mut rng)).collect();
        // burn-in so episodes start near stationarity
        for step in 0..(t_len - 1 + 20) {
            let mut g2 = vec![0.0; d];
            for i in 0..d {
                let mut s = 0.5 * normal(&mut rng);
                for j in 0..d {
                    if let Some(f) = fg[i][j] {
                        s += f.eval(g[j]);
                    }
                }
                for k in 0..m {
                    if let Some(f) = fa[i][k] {
                        s += f.eval(a[k]);
                    }
                }
                if let Some(f) = frg[i] {
                    s += f.eval(r);
                }
                g2[i] = s;
            }
            let mut r2 = 0.3 * normal(&mut rng);
            for j in 0..d {
                if let Some(f) = fgr[j] {
                    r2 += f.eval(g[j]);
                }
            }
            for k in 0..m {
                if let Some(f) = far[k] {
                    r2 += f.eval(a[k]);
                }
            }
            if step >= 20 {
                let mut c = 0;
                for &x in g.iter().chain(a.iter()).chain([r].iter()) {
                    data[c * n + row] = x;
                    c += 1;
                }
                for &x in g2.iter().chain([r2].iter()) {
                    data[c * n + row] = x;
                    c += 1;
                }
                episode.push(ep as u32);
                row += 1;
            }
            g = g2;
            r = r2;
            a = (0..m).map(|_| normal(&mut rng)).collect();
        }
    }
    // signal share of every true edge
    let var = |v: &[f64]| {
        let mu = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|x| (x - mu) * (x - mu)).sum::<f64>() / v.len() as f64
    };
    let col = |j: usize| &data[j * n..(j + 1) * n];
    let mut edge_share = Vec::new();
    let mut push = |parent: Var, pj: usize, child: Var, cj: usize, f: EdgeFn| {
        let fx: Vec<f64> = col(pj).iter().map(|&x| f.eval(x)).collect();
        edge_share.push((parent, child, var(&fx) / var(col(cj))));
    };
    let rcol = d + m; // r@-1
    for i in 0..d {
        let child = d + m + 1 + i;
        for j in 0..d {
            if let Some(f) = fg[i][j] {
                push(Var::g(j, -1), j, Var::g(i, 0), child, f);
            }
        }
        for k in 0..m {
            if let Some(f) = fa[i][k] {
                push(Var::a(k, -1), d + k, Var::g(i, 0), child, f);
            }
        }
        if let Some(f) = frg[i] {
            push(Var::r(-1), rcol, Var::g(i, 0), child, f);
        }
    }
    let rchild = 2 * d + m + 1;
    for j in 0..d {
        if let Some(f) = fgr[j] {
            push(Var::g(j, -1), j, Var::r(0), rchild, f);
        }
    }
    for k in 0..m {
        if let Some(f) = far[k] {
            push(Var::a(k, -1), d + k, Var::r(0), rchild, f);
        }
    }
    let data = LaggedData::new(columns, data, episode, d, m, None)?;
    Ok(NonlinearAdditive {
        masks,
        data,
        edge_share,
    })
}

/// Output of [`nonlinear_additive`].
#[derive(Debug, Clone)]
pub struct NonlinearAdditive {
    /// The true masks.
    pub masks: Masks,
    /// The lagged transitions.
    pub data: LaggedData,
    /// (parent, child, Var(f(parent)) / Var(child)) for every true edge.
    pub edge_share: Vec<(Var, Var, f64)>,
}

/// Toy patch-token episodes for the transformer tests: `d` latents following
/// `g_{t} = 0.8 g_{t-1} + 0.3 a_{t-1}[i mod m] + 0.4 ε`; the behavior policy is
/// `a_t = tanh(Σ_{i < informative} g_{i,t}) + 0.1 ε` (continuous, clipped to [−1, 1]) or its
/// sign bucket (discrete, 3 levels); reward r_t = −(g_{0,t-1})² + 0.1 a-dependent term.
/// Each observation patch i (i < d) is `tanh(E_i g_i + b_i)` for a fixed random `E_i, b_i` in
/// R^{patch_dim}; patches d..d+distractors are pure noise.
///
/// # Errors
/// On invalid sizes (as [`crate::ModelError::Data`]).
#[allow(clippy::too_many_arguments)]
pub fn toy_trajectories(
    d: usize,
    distractors: usize,
    patch_dim: usize,
    informative: usize,
    discrete: bool,
    n_episodes: usize,
    t_len: usize,
    seed: u64,
) -> Result<TrajectoryData> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let m = 1;
    let n_patches = d + distractors;
    let emb: Vec<(f64, f64)> = (0..n_patches * patch_dim)
        .map(|_| (rng.random_range(-1.5..1.5), rng.random_range(-0.5..0.5)))
        .collect();
    let normal = |rng: &mut ChaCha8Rng| -> f64 { StandardNormal.sample(rng) };
    let mut episodes = Vec::with_capacity(n_episodes);
    for _ in 0..n_episodes {
        let mut g: Vec<f64> = (0..d).map(|_| normal(&mut rng)).collect();
        let mut prev_a = 0.0f64;
        let mut prev_g0 = 0.0f64;
        let mut obs = Vec::with_capacity(t_len * n_patches * patch_dim);
        let mut actions = Vec::with_capacity(t_len);
        let mut rewards = Vec::with_capacity(t_len);
        for t in 0..t_len {
            if t > 0 {
                for (i, gi) in g.iter_mut().enumerate() {
                    *gi = 0.8 * *gi
                        + 0.3 * prev_a * if i % 2 == 0 { 1.0 } else { -1.0 }
                        + 0.4 * normal(&mut rng);
                }
            }
            let r = if t == 0 {
                0.0
            } else {
                -(prev_g0 * prev_g0) + 0.1 * prev_a
            };
            for pch in 0..n_patches {
                for c in 0..patch_dim {
                    let v = if pch < d {
                        let (e, b) = emb[pch * patch_dim + c];
                        (e * g[pch] + b).tanh() + 0.05 * normal(&mut rng)
                    } else {
                        normal(&mut rng) * 0.5
                    };
                    obs.push(v as f32);
                }
            }
            let drive: f64 = g.iter().take(informative).sum();
            let a = ((drive).tanh() + 0.1 * normal(&mut rng)).clamp(-1.0, 1.0);
            let stored = if discrete {
                if a < -0.33 {
                    0.0
                } else if a > 0.33 {
                    2.0
                } else {
                    1.0
                }
            } else {
                a
            };
            actions.push(stored as f32);
            rewards.push(r as f32);
            prev_a = a;
            prev_g0 = g[0];
        }
        episodes.push(Episode {
            observations: obs,
            actions,
            rewards,
        });
    }
    let space = if discrete {
        ActionSpace::Discrete { n: 3 }
    } else {
        ActionSpace::Continuous { dim: m }
    };
    TrajectoryData::new(n_patches, patch_dim, space, episodes)
}
