//! The transformer's data abstraction: episodes of patch-token observations, actions and
//! rewards, and batches of length-K windows cut from them.
//!
//! Indexing (docs/THEORY.md, Definitions, paper lags): `rewards[t]` is r_t, produced by the transition from slice
//! t−1 — the reward earned by `actions[t−1]` (r_0 is whatever the generator emits at reset).
//! In the usual RL tuple (s_t, a_t, r_t, s_{t+1}) the reward of a_t is our `rewards[t+1]`.
//! The model's step-t group holds {a_{t−1}, r_t, o_t} and predicts a_t, so the reward of the
//! action being predicted never reaches the input. Return-to-go (DT conditioning) at t is
//! R̂_t = Σ_{k>t} γ^{k−t−1} r_k — the future rewards that a_t can still influence.
//!
//! An adapter from another generator only has to fill [`Episode`]s.

use candle_core::{DType, Device, Tensor};
use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result};

/// Action space of a dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ActionSpace {
    /// `dim` real action components (loss: MSE).
    Continuous {
        /// Number of components m.
        dim: usize,
    },
    /// One action in `0..n` (loss: cross-entropy; inputs one-hot).
    Discrete {
        /// Number of actions.
        n: usize,
    },
}

impl ActionSpace {
    /// Width of the action as a model input / output (m, or n one-hot logits).
    pub fn width(self) -> usize {
        match self {
            ActionSpace::Continuous { dim } => dim,
            ActionSpace::Discrete { n } => n,
        }
    }
    /// Values stored per step in [`Episode::actions`] (m, or 1 code).
    pub fn stored(self) -> usize {
        match self {
            ActionSpace::Continuous { dim } => dim,
            ActionSpace::Discrete { .. } => 1,
        }
    }
}

/// One episode of length T.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// Observations, row-major `[T, n_patches, patch_dim]`.
    pub observations: Vec<f32>,
    /// Actions, `[T, m]` (continuous) or `[T]` integer codes stored as f32 (discrete).
    pub actions: Vec<f32>,
    /// Rewards `[T]`; `rewards[t]` = r_t, earned by `actions[t−1]` (module docs).
    pub rewards: Vec<f32>,
}

impl Episode {
    /// Episode length T.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }
    /// True for an empty episode.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

/// A validated set of episodes with patch-token observations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryData {
    n_patches: usize,
    patch_dim: usize,
    action_space: ActionSpace,
    episodes: Vec<Episode>,
}

/// The target actions of a batch.
#[derive(Debug, Clone)]
pub enum ActionTarget {
    /// `[B, K, m]` real actions.
    Continuous(Tensor),
    /// `[B, K]` u32 action codes.
    Discrete(Tensor),
}

/// A batch of B windows of length K, as tensors.
#[derive(Debug, Clone)]
pub struct WindowBatch {
    /// Observations `[B, K, n_patches, patch_dim]`.
    pub obs: Tensor,
    /// Previous action a_{t−1} `[B, K, width]` (zeros before the episode's first step;
    /// one-hot for discrete actions).
    pub prev_action: Tensor,
    /// Reward r_t `[B, K, 1]`.
    pub reward: Tensor,
    /// Scaled return-to-go R̂_t `[B, K, 1]`.
    pub rtg: Tensor,
    /// Action a_t to predict.
    pub target: ActionTarget,
    /// Targets of the reward heads (training with `model.credit.reward_horizons > 0`).
    pub future: Option<FutureRewards>,
}

/// Targets of the reward heads: the standardized future rewards of every step of a batch.
#[derive(Debug, Clone)]
pub struct FutureRewards {
    /// `[B, K, H]`: entry (b, j, h) is (r_{t+1+h} − mean) / std for the step t of window b at
    /// position j (0 past the episode's end).
    pub values: Tensor,
    /// `[B, K, H]`: 1 where t + 1 + h is inside the episode, else 0.
    pub valid: Tensor,
    /// `[B, K, H·width]`: the actions a_t, …, a_{t+H−1} taken from step t (one-hot for discrete
    /// actions; zeros past the episode's end) — the interventions the predicted rewards follow.
    pub actions: Tensor,
}

/// Writes action `t` of `ep` as a model input into `dst` (width `space.width()`): its values,
/// or one-hot for a discrete code.
fn write_action(space: ActionSpace, ep: &Episode, t: usize, dst: &mut [f32]) {
    match space {
        ActionSpace::Continuous { dim } => dst.copy_from_slice(&ep.actions[t * dim..(t + 1) * dim]),
        ActionSpace::Discrete { .. } => dst[ep.actions[t] as usize] = 1.0,
    }
}

/// Mean and standard deviation of the rewards (the scale of the reward heads' targets).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardScale {
    /// Mean reward.
    pub mean: f64,
    /// Standard deviation (1 when the rewards are constant).
    pub std: f64,
}

impl WindowBatch {
    /// Batch size B.
    pub fn batch_size(&self) -> usize {
        self.obs.dims()[0]
    }
    /// Window length K.
    pub fn window(&self) -> usize {
        self.obs.dims()[1]
    }
}

impl TrajectoryData {
    /// Validates and wraps episodes.
    ///
    /// # Errors
    /// [`ModelError::Data`] naming the episode if a length disagrees with the sizes, a value is
    /// not finite, a discrete code is out of range, or there is no episode / no patch.
    pub fn new(
        n_patches: usize,
        patch_dim: usize,
        action_space: ActionSpace,
        episodes: Vec<Episode>,
    ) -> Result<Self> {
        if episodes.is_empty() || n_patches == 0 || patch_dim == 0 || action_space.width() == 0 {
            return Err(ModelError::Data(format!(
                "need >= 1 episode, n_patches >= 1, patch_dim >= 1, action width >= 1 (got {} episodes, {n_patches}, {patch_dim}, {})",
                episodes.len(),
                action_space.width()
            )));
        }
        for (e, ep) in episodes.iter().enumerate() {
            let t = ep.len();
            if t == 0
                || ep.observations.len() != t * n_patches * patch_dim
                || ep.actions.len() != t * action_space.stored()
            {
                return Err(ModelError::Data(format!(
                    "episode {e}: T = {t} rewards, {} observation values (expected T·{n_patches}·{patch_dim}), {} action values (expected T·{})",
                    ep.observations.len(),
                    ep.actions.len(),
                    action_space.stored()
                )));
            }
            let all = ep.observations.iter().chain(&ep.actions).chain(&ep.rewards);
            if let Some(x) = all.clone().find(|x| !x.is_finite()) {
                return Err(ModelError::Data(format!(
                    "episode {e}: non-finite value {x}"
                )));
            }
            if let ActionSpace::Discrete { n } = action_space
                && let Some(a) = ep
                    .actions
                    .iter()
                    .find(|a| a.fract() != 0.0 || **a < 0.0 || **a >= n as f32)
            {
                return Err(ModelError::Data(format!(
                    "episode {e}: action code {a} not an integer in 0..{n}"
                )));
            }
        }
        Ok(TrajectoryData {
            n_patches,
            patch_dim,
            action_space,
            episodes,
        })
    }

    /// Number of observation patches per step.
    pub fn n_patches(&self) -> usize {
        self.n_patches
    }
    /// Values per patch.
    pub fn patch_dim(&self) -> usize {
        self.patch_dim
    }
    /// The action space.
    pub fn action_space(&self) -> ActionSpace {
        self.action_space
    }
    /// The episodes.
    pub fn episodes(&self) -> &[Episode] {
        &self.episodes
    }
    /// Total number of steps over all episodes.
    pub fn n_steps(&self) -> usize {
        self.episodes.iter().map(Episode::len).sum()
    }

    /// Return-to-go of episode `e`: R̂_t = Σ_{k>t} γ^{k−t−1} r_k (module docs).
    ///
    /// # Errors
    /// As [`returns_to_go`]; [`ModelError::Data`] if `e` is out of range.
    pub fn returns_to_go(&self, e: usize, gamma: f64) -> Result<Vec<f32>> {
        let ep = self
            .episodes
            .get(e)
            .ok_or_else(|| ModelError::Data(format!("episode {e} out of range")))?;
        returns_to_go(&ep.rewards, gamma)
    }

    /// Every window start (episode, t0) with `t0 + k ≤ T`; episodes shorter than `k` are skipped.
    pub fn windows(&self, k: usize) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for (e, ep) in self.episodes.iter().enumerate() {
            if ep.len() >= k {
                out.extend((0..=ep.len() - k).map(|t0| (e, t0)));
            }
        }
        out
    }

    /// `batch` windows drawn uniformly (with replacement) from [`TrajectoryData::windows`].
    ///
    /// # Errors
    /// [`ModelError::Data`] if no episode has length ≥ `k`.
    pub fn sample_windows(
        &self,
        batch: usize,
        k: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<(usize, usize)>> {
        let all = self.windows(k);
        if all.is_empty() {
            return Err(ModelError::Data(format!(
                "no episode has length >= context length {k}"
            )));
        }
        Ok((0..batch)
            .map(|_| all[rng.random_range(0..all.len())])
            .collect())
    }

    /// Builds the tensors of the given windows (length `k`); R̂ is multiplied by `rtg_scale`.
    ///
    /// # Errors
    /// [`ModelError::Data`] if a window does not fit its episode.
    pub fn batch(
        &self,
        windows: &[(usize, usize)],
        k: usize,
        gamma: f64,
        rtg_scale: f64,
        device: &Device,
    ) -> Result<WindowBatch> {
        let b = windows.len();
        let (np, pd) = (self.n_patches, self.patch_dim);
        let w = self.action_space.width();
        let st = self.action_space.stored();
        let mut obs = Vec::with_capacity(b * k * np * pd);
        let mut prev = vec![0f32; b * k * w];
        let mut rew = Vec::with_capacity(b * k);
        let mut rtg = Vec::with_capacity(b * k);
        let mut tgt = Vec::with_capacity(b * k * st);
        for (bi, &(e, t0)) in windows.iter().enumerate() {
            let ep = self.window_episode(e, t0, k)?;
            let r2g = returns_to_go(&ep.rewards, gamma)?;
            obs.extend_from_slice(&ep.observations[t0 * np * pd..(t0 + k) * np * pd]);
            for j in 0..k {
                let t = t0 + j;
                rew.push(ep.rewards[t]);
                rtg.push((r2g[t] as f64 * rtg_scale) as f32);
                tgt.extend_from_slice(&ep.actions[t * st..(t + 1) * st]);
                if t > 0 {
                    let dst = &mut prev[(bi * k + j) * w..(bi * k + j + 1) * w];
                    write_action(self.action_space, ep, t - 1, dst);
                }
            }
        }
        let target = match self.action_space {
            ActionSpace::Continuous { dim } => {
                ActionTarget::Continuous(Tensor::from_vec(tgt, (b, k, dim), device)?)
            }
            ActionSpace::Discrete { .. } => {
                ActionTarget::Discrete(Tensor::from_vec(tgt, (b, k), device)?.to_dtype(DType::U32)?)
            }
        };
        Ok(WindowBatch {
            obs: Tensor::from_vec(obs, (b, k, np, pd), device)?,
            prev_action: Tensor::from_vec(prev, (b, k, w), device)?,
            reward: Tensor::from_vec(rew, (b, k, 1), device)?,
            rtg: Tensor::from_vec(rtg, (b, k, 1), device)?,
            target,
            future: None,
        })
    }

    /// The episode of window (`e`, `t0`) of length `k`, checked to hold it.
    fn window_episode(&self, e: usize, t0: usize, k: usize) -> Result<&Episode> {
        let ep = self
            .episodes
            .get(e)
            .ok_or_else(|| ModelError::Data(format!("window episode {e} out of range")))?;
        if t0 + k > ep.len() {
            return Err(ModelError::Data(format!(
                "window ({e}, {t0}) of length {k} exceeds episode length {}",
                ep.len()
            )));
        }
        Ok(ep)
    }

    /// Mean and standard deviation of every reward of the data (Welford; std 1 when constant).
    pub fn reward_scale(&self) -> RewardScale {
        let (mut n, mut mean, mut m2) = (0f64, 0f64, 0f64);
        for r in self.episodes.iter().flat_map(|e| &e.rewards) {
            n += 1.0;
            let x = f64::from(*r);
            let delta = x - mean;
            mean += delta / n;
            m2 += delta * (x - mean);
        }
        let std = if n > 1.0 {
            (m2 / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        RewardScale {
            mean,
            std: if std > 1e-12 { std } else { 1.0 },
        }
    }

    /// The reward heads' targets of `windows` (length `k`, as [`TrajectoryData::batch`]):
    /// r_{t+1}, …, r_{t+h} of every step t, standardized by `scale`, with their validity and
    /// the actions a_t, …, a_{t+h−1} that earned them.
    ///
    /// # Errors
    /// [`ModelError::Data`] if a window does not fit its episode.
    pub fn future_rewards(
        &self,
        windows: &[(usize, usize)],
        k: usize,
        h: usize,
        scale: RewardScale,
        device: &Device,
    ) -> Result<FutureRewards> {
        let b = windows.len();
        let w = self.action_space.width();
        let mut values = vec![0f32; b * k * h];
        let mut valid = vec![0f32; b * k * h];
        let mut actions = vec![0f32; b * k * h * w];
        for (bi, &(e, t0)) in windows.iter().enumerate() {
            let ep = self.window_episode(e, t0, k)?;
            for j in 0..k {
                for hi in 0..h {
                    let t = t0 + j + 1 + hi;
                    if let Some(r) = ep.rewards.get(t) {
                        let at = (bi * k + j) * h + hi;
                        values[at] = ((f64::from(*r) - scale.mean) / scale.std) as f32;
                        valid[at] = 1.0;
                        // a_{t−1}: the action that earned r_t
                        let dst = &mut actions[at * w..(at + 1) * w];
                        write_action(self.action_space, ep, t - 1, dst);
                    }
                }
            }
        }
        Ok(FutureRewards {
            values: Tensor::from_vec(values, (b, k, h), device)?,
            valid: Tensor::from_vec(valid, (b, k, h), device)?,
            actions: Tensor::from_vec(actions, (b, k, h * w), device)?,
        })
    }

    /// Splits episodes into (train, held-out): episode e goes to held-out iff
    /// `unit_hash(seed, e) ≥ train_fraction` (deterministic; adacred_causal's hash).
    ///
    /// # Errors
    /// [`ModelError::Config`] unless 0 < `train_fraction` < 1; [`ModelError::Data`] if a side
    /// is empty.
    pub fn split(&self, train_fraction: f64, seed: u64) -> Result<(Self, Self)> {
        if !(train_fraction > 0.0 && train_fraction < 1.0) {
            return Err(ModelError::config(
                "train_fraction",
                train_fraction,
                "0 < train_fraction < 1",
            ));
        }
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for (e, ep) in self.episodes.iter().enumerate() {
            if adacred_causal::unit_hash(seed, e as u64) < train_fraction {
                a.push(ep.clone());
            } else {
                b.push(ep.clone());
            }
        }
        if a.is_empty() || b.is_empty() {
            return Err(ModelError::Data(format!(
                "episode split {train_fraction} leaves a side empty ({} / {})",
                a.len(),
                b.len()
            )));
        }
        Ok((
            TrajectoryData::new(self.n_patches, self.patch_dim, self.action_space, a)?,
            TrajectoryData::new(self.n_patches, self.patch_dim, self.action_space, b)?,
        ))
    }
}

/// R̂_t = Σ_{k>t} γ^{k−t−1} r_k for one reward sequence (module docs): the f64 recursion of
/// [`adacred_causal::returns_to_go`] on the rewards widened to f64, rounded to f32 at the end.
///
/// # Errors
/// [`ModelError::Causal`] unless 0 ≤ γ ≤ 1 and every reward is finite.
///
/// ```
/// let r = adacred_model::returns_to_go(&[9.0, 1.0, 2.0], 1.0).unwrap();
/// assert_eq!(r, vec![3.0, 2.0, 0.0]);
/// ```
pub fn returns_to_go(rewards: &[f32], gamma: f64) -> Result<Vec<f32>> {
    let wide: Vec<f64> = rewards.iter().map(|&r| f64::from(r)).collect();
    let rtg = adacred_causal::returns_to_go(&wide, &vec![0; wide.len()], gamma)?;
    Ok(rtg.into_iter().map(|x| x as f32).collect())
}
