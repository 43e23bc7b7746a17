//! Model and training configurations: plain serde structs with `Default` (paper appendix values,
//! scaled down for CPU), validated once by `check()`.
//!
//! Every struct refuses unknown keys (a misspelt `"layerz"` is an error naming the key, the
//! file, line and column, not a silent default), every size has a stated upper bound
//! ([`RunConfig::check`]), and [`RunConfig::check_memory`] compares an estimate of the memory a
//! run needs ([`RunConfig::memory_estimate`]) with what the machine has before anything is
//! allocated.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::adacred::DataShape;
use crate::device::DeviceKind;
use crate::error::{ModelError, Result};
use crate::optim::AdamWConfig;

/// Largest token width (`model.spatial_dim`, `model.temporal_dim`).
pub const MAX_DIM: usize = 4096;
/// Most attention heads per block.
pub const MAX_HEADS: usize = 64;
/// Most layers.
pub const MAX_LAYERS: usize = 48;
/// Largest MLP width multiple.
pub const MAX_MLP_RATIO: usize = 16;
/// Longest context (steps per window).
pub const MAX_CONTEXT: usize = 1024;
/// Largest batch (windows per step).
pub const MAX_BATCH: usize = 65_536;
/// Most optimizer steps of a run (both stages) and largest step-valued setting. The checkpoint
/// records the step as an f32 (`meta.step`), exact up to 2^24 = 16 777 216.
pub const MAX_STEPS: usize = 10_000_000;
/// Most reward heads (`model.credit.reward_horizons`).
pub const MAX_REWARD_HORIZONS: usize = 64;
/// Largest `model.credit.keep_penalty`.
pub const MAX_KEEP_PENALTY: f64 = 100.0;

/// Largest patch count, patch width and action width of the data a model is built for.
pub const MAX_DATA_WIDTH: usize = 4096;

/// Which sequence model to train.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// The AdaCred spatial + temporal causal transformer (paper §3.2).
    AdaCred,
    /// A plain GPT-style Decision Transformer over (R̂, s, a) tokens (Chen et al. 2021).
    DecisionTransformer,
}

/// How L_eff holds a block's kept fraction to its keep ratio ρ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KeepRule {
    /// (kept − ρ)²: the paper's target ratio, so every block keeps about ρ of its tokens
    /// (paper §3.2, L_eff).
    #[default]
    Target,
    /// max(0, kept − ρ)²: ρ is a budget, not a target; with `keep_penalty` the credit keeps
    /// only the tokens that pay for themselves, however many that is.
    AtMost,
}

/// Token crediting (paper §3.2 "feature crediting"). `enabled = false` is the 100%-token
/// baseline: stage 2 is then ordinary training with the action loss only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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
    /// Reward heads (0 = the paper: the action loss alone trains the credit). H > 0 adds an
    /// MLP head that predicts the standardized rewards r_{t+1}, …, r_{t+H} from the last spatial
    /// summary g^L_t — which reads only the credited patches (plus a_{t−1} and r_t) — and the
    /// actions a_t, …, a_{t+H−1} actually taken. By the corrected Theorem 1, g^min_t is
    /// sufficient for every future reward under any action sequence, so the latents that pay
    /// for these predictions are g^min; with the actions given, a latent that only reveals the
    /// episode's behavior policy does not. 0..=64.
    pub reward_horizons: usize,
    /// Weight β of the reward heads' loss (mean squared error over the valid horizons) in
    /// both stages; ignored when `reward_horizons = 0`.
    pub reward_weight: f64,
    /// Whether the action loss trains the spatial stream and its credit (`true`, the paper).
    /// `false` (with reward heads) passes g^l_t to the temporal stream detached: the spatial
    /// transformer, its pooling and the spatial credit are then trained by the reward heads
    /// (and L_eff) alone, so a patch is not kept for revealing the logged action (the behavior
    /// policy's inputs, or whatever reveals the episode's behavior type).
    pub action_trains_credit: bool,
    /// How L_eff holds each block's kept fraction to ρ ([`KeepRule`]; `target`, the paper,
    /// or `at_most`).
    pub keep_rule: KeepRule,
    /// Weight γ of a sparsity term in L_eff: γ times the mean of the sampled spatial keep
    /// masks, the fraction of patches kept (in expectation; the L0 relaxation of Louizos et al. 2018, "Learning
    /// Sparse Neural Networks through L0 Regularization"). A patch then stays only while it
    /// lowers the other losses by more than α·γ/P (P patches). With reward heads this is the
    /// Lagrangian of Theorem 1's minimality: g^min is the smallest set sufficient for future
    /// reward, and every non-member adds nothing once g^min is kept. 0 (the paper) ..= 100.
    pub keep_penalty: f64,
}

impl Default for CreditConfig {
    fn default() -> Self {
        CreditConfig {
            enabled: true,
            spatial_keep: 0.75,
            temporal_keep: 0.75,
            tau: 1.0,
            alpha: 2.0,
            reward_horizons: 0,
            reward_weight: 1.0,
            action_trains_credit: true,
            keep_rule: KeepRule::Target,
            keep_penalty: 0.0,
        }
    }
}

/// Architecture (paper appendix: 6 layers, spatial 192-d / 8 heads, temporal 64-d / 4 heads,
/// GELU, dropout 0.1; scaled here to 2 layers, 64-d, 4 heads, no dropout).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    /// Model family.
    pub kind: ModelKind,
    /// Spatial token width D_S (1..=4096, a multiple of `spatial_heads`).
    pub spatial_dim: usize,
    /// Temporal token width D_T (also the DT width; 1..=4096, a multiple of `temporal_heads`).
    pub temporal_dim: usize,
    /// Spatial attention heads (1..=64).
    pub spatial_heads: usize,
    /// Temporal attention heads (1..=64).
    pub temporal_heads: usize,
    /// Layers: spatial = temporal = `layers` (each temporal layer reads its spatial layer;
    /// 1..=48).
    pub layers: usize,
    /// MLP hidden width as a multiple of the token width (1..=16).
    pub mlp_ratio: usize,
    /// Residual dropout (masks from the seeded RNG).
    pub dropout: f64,
    /// Context length K (window of steps; 1..=1024).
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
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Seed of initialization, batches, dropout and Gumbel noise.
    pub seed: u64,
    /// Stage-1 steps (action loss, crediting off); 1 <= stage1 + stage2 <= 10 000 000.
    pub stage1_steps: usize,
    /// Stage-2 steps (crediting on, L_action + α·L_eff); with crediting disabled these are
    /// more stage-1 steps, so baselines train equally long.
    pub stage2_steps: usize,
    /// Windows per batch (1..=65536).
    pub batch_size: usize,
    /// AdamW settings.
    pub optim: AdamWConfig,
    /// Warm-up steps of each stage's schedule (0..=10 000 000).
    pub warmup_steps: usize,
    /// Final learning rate as a fraction of the peak.
    pub min_lr_frac: f64,
    /// Discount of the return-to-go.
    pub gamma: f64,
    /// Multiplier applied to R̂ before it enters the model.
    pub rtg_scale: f64,
    /// Write a checkpoint every this many steps (0: only at the end; 0..=10 000 000).
    pub checkpoint_every: usize,
    /// Append a metrics line every this many steps (1..=10 000 000).
    pub log_every: usize,
    /// Show the progress bar.
    pub progress: bool,
    /// Compute device.
    pub device: DeviceKind,
    /// Stop this call after this many steps in total have been trained (0: no limit); a later
    /// call on the same directory resumes. Not part of the run's identity. 0..=10 000 000.
    pub stop_after: usize,
}

impl TrainConfig {
    /// Sets both stages to `steps` and the learning-rate warm-up to a tenth of them (at least
    /// 1): the budget rule of the presets, `verify` and the credit studies.
    ///
    /// ```
    /// let mut t = adacred_model::TrainConfig::default();
    /// t.set_steps(1600);
    /// assert_eq!((t.stage1_steps, t.stage2_steps, t.warmup_steps), (1600, 1600, 160));
    /// ```
    pub fn set_steps(&mut self, steps: usize) {
        self.stage1_steps = steps;
        self.stage2_steps = steps;
        self.warmup_steps = (steps / 10).max(1);
    }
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
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// Architecture.
    pub model: ModelConfig,
    /// Optimization.
    pub train: TrainConfig,
}

/// A named starting point of a run config (`adacred train --preset`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The paper's architecture and loss ([`RunConfig::default`]): h⁰_t = Embed(o_t) + e_t, the
    /// action loss (+ α·L_eff) trains the credit, keep 75% / 75%.
    Paper,
    /// The variant whose credit keeps g^min (docs/EXPERIMENTS.md, "Credit and g^min"): reward
    /// heads r_{t+1..t+H} on the credited spatial summary (corrected Theorem 1: g^min is what
    /// future rewards need), at a budget that trains a d = 8, 300 × 40 patch mixture in a few
    /// minutes on 2 cores.
    Credit,
}

impl Preset {
    /// Every preset, in `--preset` order.
    pub const ALL: [Preset; 2] = [Preset::Paper, Preset::Credit];

    /// The `--preset` name.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Credit => "credit",
        }
    }
}

impl std::str::FromStr for Preset {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| ModelError::config("preset", s, "paper, credit"))
    }
}

impl RunConfig {
    /// The run config of a preset ([`Preset`]).
    pub fn preset(p: Preset) -> RunConfig {
        match p {
            Preset::Paper => RunConfig::default(),
            Preset::Credit => {
                let mut rc = RunConfig::default();
                rc.model.spatial_dim = 32;
                rc.model.temporal_dim = 32;
                rc.model.layers = 1;
                rc.model.credit.spatial_keep = 0.5;
                rc.model.credit.temporal_keep = 1.0;
                rc.model.credit.reward_horizons = 5;
                rc.model.credit.reward_weight = 1.0;
                // 3200 steps per stage: on the companion mixture the credit keeps exactly
                // g^min on 10 of 10 seeds, against 9 of 10 at 1600 (docs/EXPERIMENTS.md)
                rc.train.set_steps(3200);
                rc.train.batch_size = 32;
                rc
            }
        }
    }
}

fn bad(field: &'static str, v: impl ToString, allowed: &str) -> ModelError {
    ModelError::config(field, v, allowed)
}

/// `Err(Config)` unless `lo <= v <= hi`.
fn within(field: &'static str, v: usize, lo: usize, hi: usize) -> Result<()> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(bad(field, v, &format!("{lo}..={hi}")))
    }
}

/// The dotted name of an [`AdamWConfig`] field inside the run config.
fn optim_field(f: &'static str) -> &'static str {
    match f {
        "lr" => "train.optim.lr",
        "beta1" => "train.optim.beta1",
        "beta2" => "train.optim.beta2",
        "eps" => "train.optim.eps",
        "weight_decay" => "train.optim.weight_decay",
        "grad_clip" => "train.optim.grad_clip",
        other => other,
    }
}

/// Bytes of one f32.
const F32: f64 = 4.0;

/// The order-of-magnitude memory a training run needs ([`RunConfig::memory_estimate`]), in
/// bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct MemoryEstimate {
    /// Scalar parameters (an estimate, not the exact count of the built model).
    pub parameters: u64,
    /// Bytes of the parameters with their gradients, the two AdamW moments and the buffers of a
    /// checkpoint being written: 10 f32 per parameter.
    pub state: u64,
    /// Bytes of the activations of one batch, forward and backward.
    pub activations: u64,
}

impl MemoryEstimate {
    /// `state + activations` (saturating).
    pub fn total(&self) -> u64 {
        self.state.saturating_add(self.activations)
    }
}

/// Memory available to this process in bytes and where it was read: the smallest of
/// `MemAvailable` of `/proc/meminfo` and the room left under a cgroup memory limit (v2
/// `memory.max − memory.current`, v1 `memory.limit_in_bytes − memory.usage_in_bytes`).
/// `None` where none of them can be read (not Linux): the memory check is then skipped.
pub fn available_memory() -> Option<(u64, String)> {
    let mut best: Option<(u64, String)> = None;
    let mut offer = |bytes: u64, what: &str| {
        if best.as_ref().is_none_or(|(b, _)| bytes < *b) {
            best = Some((bytes, what.to_string()));
        }
    };
    if let Ok(s) = std::fs::read_to_string("/proc/meminfo")
        && let Some(kb) = s.lines().find_map(|l| {
            l.strip_prefix("MemAvailable:")
                .and_then(|r| r.trim().strip_suffix("kB"))
                .and_then(|v| v.trim().parse::<u64>().ok())
        })
    {
        offer(kb.saturating_mul(1024), "MemAvailable of /proc/meminfo");
    }
    let read_u64 = |p: &str| {
        std::fs::read_to_string(p)
            .ok()
            .and_then(|s| s.trim().parse::<u64>().ok())
    };
    for (limit, usage, what) in [
        (
            "/sys/fs/cgroup/memory.max",
            "/sys/fs/cgroup/memory.current",
            "cgroup memory.max − memory.current",
        ),
        (
            "/sys/fs/cgroup/memory/memory.limit_in_bytes",
            "/sys/fs/cgroup/memory/memory.usage_in_bytes",
            "cgroup memory.limit_in_bytes − memory.usage_in_bytes",
        ),
    ] {
        // "max" (v2) does not parse: no limit
        if let (Some(l), Some(u)) = (read_u64(limit), read_u64(usage)) {
            offer(l.saturating_sub(u), what);
        }
    }
    best
}

impl RunConfig {
    /// Reads a run config from a JSON file and validates it ([`RunConfig::check`]). Missing keys
    /// take their defaults; unknown keys are refused.
    ///
    /// # Errors
    /// [`ModelError::Io`] if the file cannot be read; [`ModelError::ConfigSyntax`] naming the
    /// file, line and column of a syntax error, a mistyped value or an unknown key;
    /// [`ModelError::InFile`] wrapping the [`ModelError::Config`] of a field out of range.
    ///
    /// ```
    /// let dir = std::env::temp_dir().join(format!("adacred-cfg-doc-{}", std::process::id()));
    /// std::fs::create_dir_all(&dir).unwrap();
    /// let p = dir.join("model.json");
    /// std::fs::write(&p, r#"{"model": {"layers": 3}}"#).unwrap();
    /// assert_eq!(adacred_model::RunConfig::from_file(&p).unwrap().model.layers, 3);
    /// std::fs::write(&p, "{\"model\": {\n  \"layerz\": 3}}").unwrap();
    /// let e = adacred_model::RunConfig::from_file(&p).unwrap_err().to_string();
    /// assert!(e.contains("model.json line 2 column") && e.contains("`layerz`"), "{e}");
    /// std::fs::remove_dir_all(&dir).unwrap();
    /// ```
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::io(path, e))?;
        let text = adacred_synthetic::io::strip_bom(&text);
        let de = &mut serde_json::Deserializer::from_str(text);
        let cfg: RunConfig = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
            let field = e.path().to_string();
            let mut err = syntax_error(path, e.inner());
            if let ModelError::ConfigSyntax { message, .. } = &mut err
                && field != "."
            {
                *message = format!("field `{field}`: {message}");
            }
            err
        })?;
        de.end().map_err(|e| syntax_error(path, &e))?;
        cfg.check().map_err(|e| e.in_file(path))?;
        Ok(cfg)
    }

    /// Validates every field once: ranges, and an upper bound on every size (so a config can
    /// not ask for an allocation that aborts the process).
    ///
    /// # Errors
    /// [`ModelError::Config`] naming the field (dotted), its value and its allowed range.
    pub fn check(&self) -> Result<()> {
        let m = &self.model;
        within("model.spatial_heads", m.spatial_heads, 1, MAX_HEADS)?;
        within("model.temporal_heads", m.temporal_heads, 1, MAX_HEADS)?;
        within("model.spatial_dim", m.spatial_dim, 1, MAX_DIM)?;
        within("model.temporal_dim", m.temporal_dim, 1, MAX_DIM)?;
        if !m.spatial_dim.is_multiple_of(m.spatial_heads) {
            return Err(bad(
                "model.spatial_dim",
                m.spatial_dim,
                "1..=4096 and divisible by model.spatial_heads",
            ));
        }
        if !m.temporal_dim.is_multiple_of(m.temporal_heads) {
            return Err(bad(
                "model.temporal_dim",
                m.temporal_dim,
                "1..=4096 and divisible by model.temporal_heads",
            ));
        }
        within("model.layers", m.layers, 1, MAX_LAYERS)?;
        within("model.mlp_ratio", m.mlp_ratio, 1, MAX_MLP_RATIO)?;
        if !(0.0..1.0).contains(&m.dropout) {
            return Err(bad("model.dropout", m.dropout, "[0, 1)"));
        }
        within("model.context_len", m.context_len, 1, MAX_CONTEXT)?;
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
        within(
            "model.credit.reward_horizons",
            c.reward_horizons,
            0,
            MAX_REWARD_HORIZONS,
        )?;
        if !c.action_trains_credit && c.reward_horizons == 0 {
            return Err(bad(
                "model.credit.action_trains_credit",
                false,
                "true unless model.credit.reward_horizons > 0 (nothing else would train the spatial stream)",
            ));
        }
        if !(c.reward_weight >= 0.0 && c.reward_weight.is_finite()) {
            return Err(bad(
                "model.credit.reward_weight",
                c.reward_weight,
                "finite, >= 0",
            ));
        }
        if !(0.0..=MAX_KEEP_PENALTY).contains(&c.keep_penalty) {
            return Err(bad(
                "model.credit.keep_penalty",
                c.keep_penalty,
                &format!("0..={MAX_KEEP_PENALTY}"),
            ));
        }
        let t = &self.train;
        within("train.stage1_steps", t.stage1_steps, 0, MAX_STEPS)?;
        within("train.stage2_steps", t.stage2_steps, 0, MAX_STEPS)?;
        let steps = t.stage1_steps + t.stage2_steps;
        if !(1..=MAX_STEPS).contains(&steps) {
            return Err(bad(
                "train.stage1_steps",
                t.stage1_steps,
                "stage1_steps + stage2_steps in 1..=10000000",
            ));
        }
        within("train.batch_size", t.batch_size, 1, MAX_BATCH)?;
        t.optim.check().map_err(|e| match e {
            ModelError::Config {
                field,
                value,
                allowed,
            } => ModelError::Config {
                field: optim_field(field),
                value,
                allowed,
            },
            e => e,
        })?;
        within("train.warmup_steps", t.warmup_steps, 0, MAX_STEPS)?;
        if !(0.0..=1.0).contains(&t.min_lr_frac) {
            return Err(bad("train.min_lr_frac", t.min_lr_frac, "[0, 1]"));
        }
        if !(0.0..=1.0).contains(&t.gamma) {
            return Err(bad("train.gamma", t.gamma, "[0, 1]"));
        }
        if !t.rtg_scale.is_finite() {
            return Err(bad("train.rtg_scale", t.rtg_scale, "finite"));
        }
        within("train.checkpoint_every", t.checkpoint_every, 0, MAX_STEPS)?;
        within("train.log_every", t.log_every, 1, MAX_STEPS)?;
        within("train.stop_after", t.stop_after, 0, MAX_STEPS)?;
        Ok(())
    }

    /// An order-of-magnitude estimate of the memory that training this config on data of
    /// `shape` needs (f32 everywhere; `N` patches of width `p`, action width `a`, widths `D_S`,
    /// `D_T`, `H_S`, `H_T` heads, `L` layers, MLP ratio `r`, context `K`, batch `B`):
    ///
    /// * parameters `P ≈ L·((5 + 2r)·(D_S² + D_T²) + D_S·D_T) + (p + N + a + 4)·D_S +
    ///   (N·p + 3K + a + 4)·D_T` (attention 4D² and MLP 2rD² per block, the crediting MLPs,
    ///   the pooling, embeddings and positions of both models; the DT counts as its temporal
    ///   part);
    /// * `state = 10·4·P` bytes: weights, gradients and the two AdamW moments, and the tensors
    ///   of a checkpoint being written (gathered, then serialized);
    /// * `activations = 2·4·L·(S + T)` bytes with `S = B·K·(N+2)·((12 + 2r)·D_S + 2·H_S·(N+2))`
    ///   for the spatial stream (N patches, the action and the reward token per step) and
    ///   `T = B·3K·((12 + 2r)·D_T + 2·H_T·3K)` for the temporal / DT stream (at most 3 tokens
    ///   per step): per block and token the q/k/v, attention output, residuals, norms and MLP
    ///   hidden values kept for backward, and the attention scores and probabilities; doubled
    ///   for the gradients of the backward pass.
    ///
    /// Computed in f64 and saturated, so no config overflows it.
    pub fn memory_estimate(&self, shape: &DataShape) -> MemoryEstimate {
        let m = &self.model;
        let f = |v: usize| v as f64;
        let (ds, dt, hs, ht) = (
            f(m.spatial_dim),
            f(m.temporal_dim),
            f(m.spatial_heads),
            f(m.temporal_heads),
        );
        let (l, r, k, b) = (
            f(m.layers),
            f(m.mlp_ratio),
            f(m.context_len),
            f(self.train.batch_size),
        );
        let (n, p, a) = (
            f(shape.n_patches),
            f(shape.patch_dim),
            f(shape.action_space.width()),
        );
        let params = l * ((5.0 + 2.0 * r) * (ds * ds + dt * dt) + ds * dt)
            + (p + n + a + 4.0) * ds
            + (n * p + 3.0 * k + a + 4.0) * dt;
        let spatial = b * k * (n + 2.0) * ((12.0 + 2.0 * r) * ds + 2.0 * hs * (n + 2.0));
        let temporal = b * 3.0 * k * ((12.0 + 2.0 * r) * dt + 2.0 * ht * 3.0 * k);
        let activations = 2.0 * F32 * l * (spatial + temporal);
        // `as` saturates (and maps NaN to 0, which the finite inputs never give)
        MemoryEstimate {
            parameters: params as u64,
            state: (10.0 * F32 * params) as u64,
            activations: activations as u64,
        }
    }

    /// Refuses a run whose [`memory_estimate`](RunConfig::memory_estimate) exceeds the memory
    /// available ([`available_memory`]); passes where that cannot be read. `config` names the
    /// config in the error (its file, or e.g. "the run config").
    ///
    /// # Errors
    /// [`ModelError::OutOfMemory`] with the estimate, its parts and the memory available.
    pub fn check_memory(&self, shape: &DataShape, config: &str) -> Result<MemoryEstimate> {
        let est = self.memory_estimate(shape);
        if let Some((available, source_of_available)) = available_memory()
            && est.total() > available
        {
            return Err(ModelError::OutOfMemory {
                config: config.to_string(),
                estimate: est.total(),
                state: est.state,
                activations: est.activations,
                available,
                source_of_available,
            });
        }
        Ok(est)
    }
}

/// A serde_json error of config file `path` as [`ModelError::ConfigSyntax`] (its message
/// without serde's own " at line L column C", which the variant carries).
pub(crate) fn syntax_error(path: &Path, e: &serde_json::Error) -> ModelError {
    let full = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    let message = full.strip_suffix(&suffix).unwrap_or(&full).to_string();
    ModelError::ConfigSyntax {
        path: path.into(),
        line: e.line(),
        column: e.column(),
        message,
    }
}
