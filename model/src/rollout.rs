//! Rollout evaluation of a trained policy in the generator's [`Simulator`] with return-to-go
//! conditioning (Decision Transformer evaluation, Chen et al. 2021 §4: condition on a target
//! return and decrement it by the rewards received), scored by the D4RL normalized score
//! 100·(R − R_random)/(R_expert − R_random) (Fu et al. 2020).
//!
//! All `episodes` episodes run in lock step (one batched forward pass per time step); episode i
//! is reset with seed `seed + i`, the same seeds as [`Simulator::random_return`] and
//! [`Simulator::expert_return`] (common random numbers). At step t the model sees the last
//! min(t + 1, K) steps {a_{t−1}, r_t, o_t, R̂_t} and acts with the prediction at the last
//! position (continuous: the predicted values; discrete: the arg-max level). The return-to-go
//! follows the training convention R̂_t = Σ_{k>t} γ^{k−t−1} r_k ([`crate::data`]): R̂_0 is the
//! target and R̂_{t+1} = (R̂_t − r_{t+1})/γ.

use adacred_synthetic::{GeneratorConfig, Simulator, normalized_score};
use candle_core::{DType, Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::adapter::{layout_order, reorder_row};
use crate::data::{ActionSpace, ActionTarget, WindowBatch};
use crate::error::{ModelError, Result};
use crate::train::TrainedRun;

/// Settings of a rollout evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RolloutConfig {
    /// Episodes (≥ 1), reset with seeds `seed, seed + 1, …`.
    pub episodes: usize,
    /// First environment seed.
    pub seed: u64,
    /// Target return R̂_0 (undiscounted units, before `rtg_scale`); `None`: the expert (LQR)
    /// return on the same seeds.
    pub target_return: Option<f64>,
}

impl Default for RolloutConfig {
    fn default() -> Self {
        RolloutConfig {
            episodes: 10,
            seed: 1_000_000,
            target_return: None,
        }
    }
}

/// Returns and normalized scores of a rollout evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutReport {
    /// Return Σ_{t≥1} r_t of each episode.
    pub returns: Vec<f64>,
    /// Normalized score of each episode.
    pub scores: Vec<f64>,
    /// Mean return.
    pub mean_return: f64,
    /// Sample standard deviation of the returns (0 for one episode).
    pub std_return: f64,
    /// Mean normalized score.
    pub mean_score: f64,
    /// Sample standard deviation of the normalized scores (0 for one episode).
    pub std_score: f64,
    /// Mean return of the random policy on the same seeds.
    pub random_return: f64,
    /// Mean return of the expert (LQR) policy on the same seeds.
    pub expert_return: f64,
    /// The target return R̂_0 used.
    pub target_return: f64,
    /// Episodes run.
    pub episodes: usize,
    /// First environment seed.
    pub seed: u64,
}

/// Mean and sample standard deviation (0 for fewer than two values).
fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        return (m, 0.0);
    }
    let v = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

/// How a rollout feeds the policy: context length, discount and R̂ scale of the training run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RolloutShape {
    /// Context length K.
    pub context_len: usize,
    /// Discount γ of the return-to-go (> 0).
    pub gamma: f64,
    /// Multiplier of R̂ before it enters the model.
    pub rtg_scale: f64,
    /// The action space the policy outputs.
    pub action_space: ActionSpace,
}

/// Runs `cfg.episodes` episodes of `policy` in the simulator of `sim_config` and scores them.
/// `policy` maps a batch of windows (one per episode, `[E, k, …]`, k ≤ K) to predictions
/// `[E, k, width]`; the last position is acted on.
///
/// # Errors
/// [`ModelError::Config`] if `episodes` is 0, γ ≤ 0 or the action space disagrees with the
/// simulator; [`ModelError::Data`] if the simulator has no patch observations;
/// [`ModelError::Synthetic`] if the expert (LQR) return is undefined for this config; the
/// policy's errors.
pub fn rollout<F>(
    sim_config: &GeneratorConfig,
    shape: RolloutShape,
    cfg: &RolloutConfig,
    device: &Device,
    mut policy: F,
) -> Result<RolloutReport>
where
    F: FnMut(&WindowBatch) -> Result<Tensor>,
{
    if cfg.episodes == 0 {
        return Err(ModelError::config("episodes", 0, ">= 1"));
    }
    if !(shape.gamma > 0.0 && shape.gamma <= 1.0) {
        return Err(ModelError::config(
            "train.gamma",
            shape.gamma,
            "(0, 1] for rollouts",
        ));
    }
    if shape.context_len == 0 {
        return Err(ModelError::config("model.context_len", 0, ">= 1"));
    }
    let mut base = Simulator::new(sim_config)?;
    let sim_space = match base.action_levels() {
        Some(k) => ActionSpace::Discrete { n: k },
        None => ActionSpace::Continuous {
            dim: base.action_dim(),
        },
    };
    if sim_space != shape.action_space {
        return Err(ModelError::config(
            "action_space",
            format!("{:?}", shape.action_space),
            format!("the simulator's {sim_space:?}"),
        ));
    }
    let layout = base.generator().weights().observation.layout();
    if layout.kind != "patches" {
        return Err(ModelError::Data(format!(
            "simulator observations are `{}`; the policy needs `patches`",
            layout.kind
        )));
    }
    let order = layout_order(&layout);
    let (np, pd) = (layout.token_latent.len(), layout.token_dim);
    let e = cfg.episodes;
    let r_random = base.random_return(e, cfg.seed)?;
    let r_expert = base.expert_return(e, cfg.seed)?;
    let target = cfg.target_return.unwrap_or(r_expert);
    if !target.is_finite() {
        return Err(ModelError::config("target_return", target, "finite"));
    }
    let mut sims: Vec<Simulator> = (0..e)
        .map(|_| Simulator::from_generator(base.generator().clone()))
        .collect();
    let horizon = base.horizon();
    let w = shape.action_space.width();
    let k_max = shape.context_len;
    // per-episode history, one entry per step: obs [np·pd], prev action one-hot/values [w],
    // reward r_t, return-to-go R̂_t
    let mut obs: Vec<Vec<Vec<f32>>> = vec![Vec::new(); e];
    let mut prev: Vec<Vec<Vec<f32>>> = vec![Vec::new(); e];
    let mut rew: Vec<Vec<f32>> = vec![Vec::new(); e];
    let mut rtg: Vec<Vec<f64>> = vec![Vec::new(); e];
    let mut returns = vec![0f64; e];
    for (i, sim) in sims.iter_mut().enumerate() {
        let o = sim.reset(cfg.seed.wrapping_add(i as u64));
        let mut row = Vec::with_capacity(np * pd);
        reorder_row(&order, pd, &o, &mut row);
        obs[i].push(row);
        prev[i].push(vec![0.0; w]);
        rew[i].push(sim.last_reward() as f32);
        rtg[i].push(target);
    }
    for t in 0..horizon.saturating_sub(1) {
        let k = (t + 1).min(k_max);
        let t0 = t + 1 - k;
        let mut bo = Vec::with_capacity(e * k * np * pd);
        let mut bp = Vec::with_capacity(e * k * w);
        let mut br = Vec::with_capacity(e * k);
        let mut bg = Vec::with_capacity(e * k);
        for i in 0..e {
            for s in t0..=t {
                bo.extend_from_slice(&obs[i][s]);
                bp.extend_from_slice(&prev[i][s]);
                br.push(rew[i][s]);
                bg.push((rtg[i][s] * shape.rtg_scale) as f32);
            }
        }
        let target_t = match shape.action_space {
            ActionSpace::Continuous { dim } => {
                ActionTarget::Continuous(Tensor::zeros((e, k, dim), DType::F32, device)?)
            }
            ActionSpace::Discrete { .. } => {
                ActionTarget::Discrete(Tensor::zeros((e, k), DType::U32, device)?)
            }
        };
        let batch = WindowBatch {
            obs: Tensor::from_vec(bo, (e, k, np, pd), device)?,
            prev_action: Tensor::from_vec(bp, (e, k, w), device)?,
            reward: Tensor::from_vec(br, (e, k, 1), device)?,
            rtg: Tensor::from_vec(bg, (e, k, 1), device)?,
            target: target_t,
            future: None,
        };
        let pred = policy(&batch)?;
        let dims = pred.dims().to_vec();
        if dims != [e, k, w] {
            return Err(ModelError::Data(format!(
                "policy returned shape {dims:?}, expected [{e}, {k}, {w}]"
            )));
        }
        let last = pred.narrow(1, k - 1, 1)?.squeeze(1)?.to_vec2::<f32>()?;
        for (i, sim) in sims.iter_mut().enumerate() {
            let out = &last[i];
            let (action, onehot): (Vec<f64>, Vec<f32>) = match shape.action_space {
                ActionSpace::Continuous { .. } => {
                    if let Some(x) = out.iter().find(|x| !x.is_finite()) {
                        return Err(ModelError::NonFinite {
                            step: t,
                            what: format!("rollout action {x} (episode {i})"),
                        });
                    }
                    (out.iter().map(|&x| x as f64).collect(), out.clone())
                }
                ActionSpace::Discrete { n } => {
                    let mut best = 0usize;
                    for (j, v) in out.iter().enumerate() {
                        if *v > out[best] {
                            best = j;
                        }
                    }
                    let mut oh = vec![0f32; n];
                    oh[best] = 1.0;
                    (vec![best as f64], oh)
                }
            };
            let (o, r) = sim.step(&action)?;
            returns[i] += r;
            let mut row = Vec::with_capacity(np * pd);
            reorder_row(&order, pd, &o, &mut row);
            obs[i].push(row);
            prev[i].push(onehot);
            rew[i].push(r as f32);
            let next = (rtg[i][t] - r) / shape.gamma;
            rtg[i].push(next);
        }
    }
    let scores = returns
        .iter()
        .map(|&r| normalized_score(r, r_random, r_expert))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let (mean_return, std_return) = mean_std(&returns);
    let (mean_score, std_score) = mean_std(&scores);
    Ok(RolloutReport {
        returns,
        scores,
        mean_return,
        std_return,
        mean_score,
        std_score,
        random_return: r_random,
        expert_return: r_expert,
        target_return: target,
        episodes: e,
        seed: cfg.seed,
    })
}

/// Evaluates a trained run by rollouts ([`rollout`]) with its inference forward pass (hard
/// top-⌈ρN⌉ token dropping when crediting is on).
///
/// # Errors
/// As [`rollout`]; [`ModelError::Data`] if the simulator's patches disagree with the run's
/// data shape.
pub fn evaluate_run(
    run: &TrainedRun,
    sim_config: &GeneratorConfig,
    cfg: &RolloutConfig,
) -> Result<RolloutReport> {
    let shape = RolloutShape {
        context_len: run.config.model.context_len,
        gamma: run.config.train.gamma,
        rtg_scale: run.config.train.rtg_scale,
        action_space: run.shape.action_space,
    };
    let dev = run.params.device().clone();
    adacred_kernels::on_pool(|| {
        rollout(sim_config, shape, cfg, &dev, |b| {
            Ok(run.predict(b, true)?.pred)
        })
    })
}
