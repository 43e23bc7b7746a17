//! Model and training configurations: plain serde structs with `Default` (paper appendix values,
//! scaled down for CPU), validated once by `check()`.

use serde::{Deserialize, Serialize};

use crate::device::DeviceKind;
use crate::error::{ModelError, Result};
use crate::optim::AdamWConfig;

/// Which sequence model to train.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// The AdaCred spatial + temporal causal transformer (paper §3.2).
    AdaCred,
    /// A plain GPT-style Decision Transformer over (R̂, s, a) tokens (Chen et al. 2021).
    DecisionTransformer,
}

/// Token crediting (paper §3.2 "feature crediting"). `enabled = false` is the 100%-token
/// baseline: stage 2 is then ordinary training with the action loss only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CreditConfig {
    /// Crediting on/off.
    pub enabled: bool,
    /// Target fraction ρ_S of observation-patch tokens kept in every spatial block.
    pub spatial_keep: f64,
    /// Target fraction ρ_T of spatial-summary tokens g_t kept in every temporal block.
    pub temporal_keep: f64,
    /// Gumbel-sigmoid temperature τ.
    pub tau: f64,
    /// Weight α of L_eff in stage 2.
    pub alpha: f64,
}

impl Default for CreditConfig {
    fn default() -> Self {
        CreditConfig {
            enabled: true,
            spatial_keep: 0.75,
            temporal_keep: 0.75,
            tau: 1.0,
            alpha: 2.0,
        }
    }
}

/// Architecture (paper appendix: 6 layers, spatial 192-d / 8 heads, temporal 64-d / 4 heads,
/// GELU, dropout 0.1; scaled here to 2 layers, 64-d, 4 heads, no dropout).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ModelConfig {
    /// Model family.
    pub kind: ModelKind,
    /// Spatial token width D_S.
    pub spatial_dim: usize,
    /// Temporal token width D_T (also the DT width).
    pub temporal_dim: usize,
    /// Spatial attention heads.
    pub spatial_heads: usize,
    /// Temporal attention heads.
    pub temporal_heads: usize,
    /// Layers: spatial = temporal = `layers` (each temporal layer reads its spatial layer).
    pub layers: usize,
    /// MLP hidden width as a multiple of the token width.
    pub mlp_ratio: usize,
    /// Residual dropout (masks from the seeded RNG).
    pub dropout: f64,
    /// Context length K (window of steps).
    pub context_len: usize,
    /// Condition on return-to-go (added to the pure-state tokens h⁰; DT: the R̂ token).
    pub rtg_conditioning: bool,
    /// Feed rewards r_t as tokens; `false` = the paper's imitation setting (no reward token,
    /// and no return-to-go either).
    pub use_reward: bool,
    /// h⁰_t = Embed(o_t) + e_temporal as the paper writes it (`true`). `false` is an
    /// ablation: h⁰_t = e_temporal (+ the RTG term), so the raw observation reaches the
    /// temporal stream only through the credited spatial tokens. With `true` the temporal
    /// stream sees every patch uncredited, so dropping a spatial token costs the action loss
    /// little and the spatial keep probabilities get a weak gradient (docs/EXPERIMENTS.md).
    pub state_embedding: bool,
    /// Token crediting.
    pub credit: CreditConfig,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            kind: ModelKind::AdaCred,
            spatial_dim: 64,
            temporal_dim: 64,
            spatial_heads: 4,
            temporal_heads: 4,
            layers: 2,
            mlp_ratio: 4,
            dropout: 0.0,
            context_len: 10,
            rtg_conditioning: true,
            use_reward: true,
            state_embedding: true,
            credit: CreditConfig::default(),
        }
    }
}

/// Optimization (paper appendix: lr 6e-4, betas (0.9, 0.95), clip 1.0, wd 0.1, linear warm-up
/// and cosine decay).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainConfig {
    /// Seed of initialization, batches, dropout and Gumbel noise.
    pub seed: u64,
    /// Stage-1 steps (action loss, crediting off).
    pub stage1_steps: usize,
    /// Stage-2 steps (crediting on, L_action + α·L_eff); with crediting disabled these are
    /// more stage-1 steps, so baselines train equally long.
    pub stage2_steps: usize,
    /// Windows per batch.
    pub batch_size: usize,
    /// AdamW settings.
    pub optim: AdamWConfig,
    /// Warm-up steps of each stage's schedule.
    pub warmup_steps: usize,
    /// Final learning rate as a fraction of the peak.
    pub min_lr_frac: f64,
    /// Discount of the return-to-go.
    pub gamma: f64,
    /// Multiplier applied to R̂ before it enters the model.
    pub rtg_scale: f64,
    /// Write a checkpoint every this many steps (0: only at the end).
    pub checkpoint_every: usize,
    /// Append a metrics line every this many steps.
    pub log_every: usize,
    /// Show the progress bar.
    pub progress: bool,
    /// Compute device.
    pub device: DeviceKind,
    /// Stop this call after this many steps in total have been trained (0: no limit); a later
    /// call on the same directory resumes. Not part of the run's identity.
    pub stop_after: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            seed: 0,
            stage1_steps: 1500,
            stage2_steps: 1500,
            batch_size: 64,
            optim: AdamWConfig::default(),
            warmup_steps: 100,
            min_lr_frac: 0.1,
            gamma: 1.0,
            rtg_scale: 0.01,
            checkpoint_every: 500,
            log_every: 10,
            progress: true,
            device: DeviceKind::Cpu,
            stop_after: 0,
        }
    }
}

/// Everything a run needs (written to `config.json` of the run directory).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default)]
pub struct RunConfig {
    /// Architecture.
    pub model: ModelConfig,
    /// Optimization.
    pub train: TrainConfig,
}

fn bad(field: &'static str, v: impl ToString, allowed: &str) -> ModelError {
    ModelError::config(field, v, allowed)
}

impl RunConfig {
    /// Validates every field once.
    ///
    /// # Errors
    /// [`ModelError::Config`] naming the field (dotted) and its allowed range.
    pub fn check(&self) -> Result<()> {
        let m = &self.model;
        if m.spatial_dim == 0
            || m.spatial_heads == 0
            || !m.spatial_dim.is_multiple_of(m.spatial_heads)
        {
            return Err(bad(
                "model.spatial_dim",
                m.spatial_dim,
                "> 0 and divisible by model.spatial_heads",
            ));
        }
        if m.temporal_dim == 0
            || m.temporal_heads == 0
            || !m.temporal_dim.is_multiple_of(m.temporal_heads)
        {
            return Err(bad(
                "model.temporal_dim",
                m.temporal_dim,
                "> 0 and divisible by model.temporal_heads",
            ));
        }
        if m.layers == 0 {
            return Err(bad("model.layers", m.layers, ">= 1"));
        }
        if m.mlp_ratio == 0 {
            return Err(bad("model.mlp_ratio", m.mlp_ratio, ">= 1"));
        }
        if !(0.0..1.0).contains(&m.dropout) {
            return Err(bad("model.dropout", m.dropout, "[0, 1)"));
        }
        if m.context_len == 0 {
            return Err(bad("model.context_len", m.context_len, ">= 1"));
        }
        let c = &m.credit;
        if !(c.spatial_keep > 0.0 && c.spatial_keep <= 1.0) {
            return Err(bad("model.credit.spatial_keep", c.spatial_keep, "(0, 1]"));
        }
        if !(c.temporal_keep > 0.0 && c.temporal_keep <= 1.0) {
            return Err(bad("model.credit.temporal_keep", c.temporal_keep, "(0, 1]"));
        }
        if !(c.tau > 0.0 && c.tau.is_finite()) {
            return Err(bad("model.credit.tau", c.tau, "> 0"));
        }
        if !(c.alpha >= 0.0 && c.alpha.is_finite()) {
            return Err(bad("model.credit.alpha", c.alpha, ">= 0"));
        }
        let t = &self.train;
        if t.stage1_steps + t.stage2_steps == 0 {
            return Err(bad(
                "train.stage1_steps",
                0,
                "stage1_steps + stage2_steps >= 1",
            ));
        }
        if t.batch_size == 0 {
            return Err(bad("train.batch_size", 0, ">= 1"));
        }
        t.optim.check()?;
        if !(0.0..=1.0).contains(&t.min_lr_frac) {
            return Err(bad("train.min_lr_frac", t.min_lr_frac, "[0, 1]"));
        }
        if !(0.0..=1.0).contains(&t.gamma) {
            return Err(bad("train.gamma", t.gamma, "[0, 1]"));
        }
        if !t.rtg_scale.is_finite() {
            return Err(bad("train.rtg_scale", t.rtg_scale, "finite"));
        }
        if t.log_every == 0 {
            return Err(bad("train.log_every", 0, ">= 1"));
        }
        Ok(())
    }
}
