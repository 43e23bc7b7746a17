//! # adacred-model
//!
//! Candle models for adacred: the AdaCred transformer (spatial + temporal causal transformer with
//! Gumbel-sigmoid token crediting, paper §3.2), a Decision Transformer baseline, and a masked
//! nonlinear world model (the paper's J_reg, §3.1).
//!
//! Shared training pieces (DESIGN §6): seeded initialization ([`ParamStore`]), layers built only
//! from ops with a backward pass ([`Linear`], [`LayerNorm`], [`Mlp`]), AdamW with two parameter
//! groups and global-norm clipping ([`AdamW`]), warm-up + cosine schedule ([`lr_at`]), atomic
//! safetensors checkpoints ([`save_tensors`]), a JSONL metrics log and a progress bar.
//!
//! On the CPU the hot layers run as fused custom ops with their own backward pass ([`fused`]:
//! linear, linear + GELU, layer norm, the policy-attention core, whole transformer blocks, token
//! scaling); the composed candle ops they replace stay as the reference (and as the path on
//! other devices), and `tests/fused.rs` checks values and every gradient against them.
//!
//! Unsafe code is denied crate-wide; the exceptions are `fused/kernels.rs` (runtime CPU-feature
//! dispatch, the gemm crate call and the AVX-512 gemm tiles, all behind shape and bounds checks)
//! and one mimalloc option call in `alloc.rs`.
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod adacred;
pub mod adapter;
#[cfg(feature = "mimalloc")]
mod alloc;
pub mod attention;
pub mod checkpoint;
pub mod config;
pub mod credit;
pub mod data;
pub mod device;
pub mod dt;
pub mod error;
pub mod fused;
pub mod gumbel;
pub mod metrics;
pub mod model;
pub mod nn;
pub mod optim;
pub mod params;
pub mod patch_mixture;
pub mod rollout;
pub mod toy;
pub mod train;
pub mod world_model;

pub use adacred::{AdaCred, CreditMode, DataShape, ForwardOut};
pub use adapter::patch_latents;
pub use attention::{Attention, Block, attention_composed, causal_bias, softmax_with_policy};
pub use candle_core;
pub use candle_nn;
pub use checkpoint::{load_tensors, save_tensors, write_atomic, write_json_atomic};
pub use config::{CreditConfig, ModelConfig, ModelKind, RunConfig, TrainConfig};
pub use credit::{CreditReport, auroc, credit_analysis, latent_auroc};
pub use data::{ActionSpace, ActionTarget, Episode, TrajectoryData, WindowBatch};
pub use device::DeviceKind;
pub use dt::DecisionTransformer;
pub use error::{ModelError, Result};
pub use gumbel::{gumbel_sigmoid, logistic_noise, straight_through};
pub use metrics::{MetricsLog, MetricsRecord, Progress};
pub use model::{CREDIT_PREFIX, Losses, Model, losses};
pub use nn::{LayerNorm, Linear, Mlp, cross_entropy, dropout, mse};
pub use optim::{AdamW, AdamWConfig, StepInfo, global_grad_norm, lr_at};
pub use params::{Param, ParamGroup, ParamStore};
pub use patch_mixture::PatchMixture;
pub use rollout::{RolloutConfig, RolloutReport, RolloutShape, evaluate_run, rollout};
pub use train::{RunSummary, TrainedRun, load_run, step_seed, train};
pub use world_model::{
    GateMode, MaskedWorldModel, MaskedWorldModelFit, WorldModelConfig, fit_masked_world_model,
};
