//! # adacred-model
//!
//! Candle models for adacred: the AdaCred transformer (spatial + temporal causal transformer with
//! Gumbel-sigmoid token crediting, paper §3.2), a Decision Transformer baseline, and a masked
//! nonlinear world model (the paper's J_reg, §3.1).
//!
//! Shared training pieces (docs/EXPERIMENTS.md): seeded initialization ([`ParamStore`]), layers built only
//! from ops with a backward pass ([`Linear`], [`LayerNorm`], [`Mlp`]), AdamW with two parameter
//! groups and global-norm clipping ([`AdamW`]), warm-up + cosine schedule ([`lr_at`]), atomic
//! safetensors checkpoints ([`save_tensors`]), a JSONL metrics log and a progress bar.
//!
//! A run directory has one schema ([`RunFile`]): [`train`] writes its model side,
//! [`write_dataset_files`] its dataset side, [`train_on_dataset`] both; [`load_run`] reads the
//! model back and [`read_run`] a complete run (what `adacred eval` / `credit` need).
//!
//! The `testing` feature adds [`toy`], small data generators for tests, benches and examples.
//!
//! On the CPU the hot layers run as fused custom ops with their own backward pass (the
//! `adacred-kernels` crate: linear, linear + GELU, layer norm, the policy-attention core, whole
//! transformer blocks, token scaling); the composed candle ops they replace stay as the
//! reference (and as the path on other devices), and `tests/fused.rs` checks values and every
//! gradient against them. All unsafe code lives in that crate; this one forbids it, and sets no
//! global allocator (the binaries choose theirs).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

// Every module is private and its public items are re-exported below, so each item has one
// path (`adacred_model::Name`); `toy` stays a module (test data, behind the `testing` feature).
mod adacred;
mod adapter;
mod attention;
mod checkpoint;
mod config;
mod credit;
mod data;
mod device;
mod dt;
mod error;
mod gumbel;
mod metrics;
mod model;
mod nn;
mod optim;
mod params;
mod patch_mixture;
mod rollout;
mod run_dir;
#[cfg(any(feature = "testing", doc))]
pub mod toy;
mod train;
mod world_model;

pub use adacred::{AdaCred, CreditMode, DataShape, ForwardOut};
pub use adapter::patch_latents;
pub use attention::{Attention, Block, attention_composed, causal_bias, softmax_with_policy};
pub use candle_core;
pub use candle_nn;
pub use checkpoint::{load_tensors, save_tensors, write_json_if_changed};
pub use config::{
    CreditConfig, KeepRule, MAX_BATCH, MAX_CONTEXT, MAX_DATA_WIDTH, MAX_DIM, MAX_HEADS,
    MAX_KEEP_PENALTY, MAX_LAYERS, MAX_MLP_RATIO, MAX_REWARD_HORIZONS, MAX_STEPS, MemoryEstimate,
    ModelConfig, ModelKind, Preset, RunConfig, TrainConfig, available_memory,
};
pub use credit::{
    CREDIT_MASK_THRESHOLD, CreditReport, HARD_KEEP_SEED, auroc, credit_analysis, credit_mask,
    latent_auroc,
};
pub use data::{
    ActionSpace, ActionTarget, Episode, FutureRewards, RewardScale, TrajectoryData, WindowBatch,
    returns_to_go,
};
pub use device::DeviceKind;
pub use dt::DecisionTransformer;
pub use error::{ModelError, Result};
pub use gumbel::{gumbel_sigmoid, logistic_noise, straight_through};
pub use metrics::{MetricsLog, MetricsRecord};
pub use model::{CREDIT_PREFIX, Losses, Model, losses};
pub use nn::{LayerNorm, Linear, Mlp, cross_entropy, dropout, mse};
pub use optim::{AdamW, AdamWConfig, StepInfo, lr_at};
pub use params::{Param, ParamGroup, ParamStore};
pub use patch_mixture::PatchMixture;
pub use rollout::{RolloutConfig, RolloutReport, RolloutShape, evaluate_run, rollout};
pub use run_dir::{
    DatasetRun, RunData, RunFile, SavedRun, load_run, read_run, train_on_dataset,
    write_dataset_files,
};
pub use train::{RunSummary, TrainAction, TrainedRun, read_summary, train, train_with_action};
pub use world_model::{
    GateMode, MaskedWorldModel, MaskedWorldModelFit, WorldModelConfig, fit_masked_world_model,
    fit_masked_world_model_observed,
};
