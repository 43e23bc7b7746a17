//! The trainable sequence model (AdaCred or the DT baseline) and its losses.

use candle_core::{Device, Tensor};
use rand::rngs::ChaCha8Rng;

use crate::adacred::{AdaCred, CreditMode, DataShape, ForwardOut};
use crate::config::{KeepRule, ModelConfig, ModelKind};
use crate::data::{ActionTarget, WindowBatch};
use crate::dt::DecisionTransformer;
use crate::error::Result;
use crate::nn::{cross_entropy, mse};
use crate::params::ParamStore;

/// Name prefix of the crediting-function parameters (left out of the stage-1 optimizer).
pub const CREDIT_PREFIX: &str = "credit.";

/// AdaCred or the Decision Transformer, behind one forward signature.
#[derive(Debug, Clone)]
pub enum Model {
    /// The AdaCred transformer.
    AdaCred(AdaCred),
    /// The Decision Transformer baseline (ignores the credit mode).
    DecisionTransformer(DecisionTransformer),
}

impl Model {
    /// Builds the model of `cfg.kind` with weights drawn from `ChaCha8Rng(seed)`.
    ///
    /// # Errors
    /// On an inconsistent config.
    pub fn build(
        cfg: &ModelConfig,
        shape: DataShape,
        seed: u64,
        device: &Device,
    ) -> Result<(Model, ParamStore)> {
        let mut ps = ParamStore::new(seed, device);
        let m = match cfg.kind {
            ModelKind::AdaCred => Model::AdaCred(AdaCred::new(cfg, shape, &mut ps)?),
            ModelKind::DecisionTransformer => {
                Model::DecisionTransformer(DecisionTransformer::new(cfg, shape, &mut ps)?)
            }
        };
        Ok((m, ps))
    }

    /// Forward pass (see [`AdaCred::forward`]); `rng` feeds dropout and Gumbel noise.
    ///
    /// # Errors
    /// On a shape mismatch.
    pub fn forward(
        &self,
        batch: &WindowBatch,
        mode: CreditMode,
        rng: Option<&mut ChaCha8Rng>,
    ) -> Result<ForwardOut> {
        // on a rayon worker, so the fused ops fork inside the pool (see `adacred_kernels::on_pool`)
        adacred_kernels::on_pool(|| match self {
            Model::AdaCred(m) => m.forward(batch, mode, rng),
            Model::DecisionTransformer(m) => m.forward(batch, rng),
        })
    }

    /// Whether the model has crediting functions.
    pub fn has_credit(&self) -> bool {
        matches!(self, Model::AdaCred(_))
    }
}

/// The three loss terms of one batch.
#[derive(Debug, Clone)]
pub struct Losses {
    /// L_action (+ α·L_eff in stage 2) (+ β·L_reward with reward heads).
    pub total: Tensor,
    /// Action loss: MSE (continuous) or cross-entropy (discrete), mean over B·K steps.
    pub action: Tensor,
    /// L_eff = mean over blocks of MSE(ω_d·T_activ/T_total, ω_d·T_target/T_total), per sample
    /// (per step for spatial blocks, per window for temporal blocks), ω_d = block width / the
    /// largest width (with [`KeepRule::AtMost`] only the excess over the target counts), plus
    /// γ·(mean of the spatial keep masks) when `keep_penalty` γ > 0. Zero without crediting.
    pub eff: Tensor,
    /// Reward heads' loss: mean squared error over the valid (step, horizon) entries of the
    /// standardized future rewards. Zero without reward heads or targets.
    pub reward: Tensor,
}

/// Computes the losses (paper §3.2, stage 1 and stage 2; the reward heads' term when the model
/// has them and the batch carries [`crate::FutureRewards`]).
///
/// # Errors
/// On a shape mismatch.
pub fn losses(out: &ForwardOut, batch: &WindowBatch, cfg: &ModelConfig) -> Result<Losses> {
    let action = match &batch.target {
        ActionTarget::Continuous(t) => mse(&out.pred, t)?,
        ActionTarget::Discrete(t) => cross_entropy(&out.pred, t)?,
    };
    let dev = out.pred.device();
    let wmax = cfg.spatial_dim.max(cfg.temporal_dim) as f64;
    let mut terms = Vec::new();
    for (keeps, rho, w) in [
        (
            &out.spatial_keep,
            cfg.credit.spatial_keep,
            cfg.spatial_dim as f64 / wmax,
        ),
        (
            &out.temporal_keep,
            cfg.credit.temporal_keep,
            cfg.temporal_dim as f64 / wmax,
        ),
    ] {
        for k in keeps {
            let ratio = k.mean(1)?; // per sample
            let excess = match cfg.credit.keep_rule {
                KeepRule::Target => (ratio - rho)?,
                KeepRule::AtMost => (ratio - rho)?.relu()?,
            };
            terms.push(((excess * w)?.sqr()?.mean_all())?);
        }
    }
    let mut eff = if terms.is_empty() {
        Tensor::new(0f32, dev)?
    } else {
        (Tensor::stack(&terms, 0)?.mean_all())?
    };
    // the sparsity term: γ · the expected fraction of patches kept, mean over spatial blocks
    if cfg.credit.keep_penalty > 0.0 && !out.spatial_keep.is_empty() {
        let kept: Vec<Tensor> = out
            .spatial_keep
            .iter()
            .map(|k| k.mean_all())
            .collect::<candle_core::Result<_>>()?;
        let kept = Tensor::stack(&kept, 0)?.mean_all()?;
        eff = (eff + (kept * cfg.credit.keep_penalty)?)?;
    }
    let total = if terms.is_empty() {
        action.clone()
    } else {
        (&action + (&eff * cfg.credit.alpha)?)?
    };
    let (total, reward) = match (&out.reward_pred, &batch.future) {
        (Some(pred), Some(f)) => {
            let sq = (pred - &f.values)?.sqr()?.mul(&f.valid)?.sum_all()?;
            let count = f.valid.sum_all()?.maximum(1f64)?;
            let reward = sq.div(&count)?;
            ((&total + (&reward * cfg.credit.reward_weight)?)?, reward)
        }
        _ => (total, Tensor::new(0f32, dev)?),
    };
    Ok(Losses {
        total,
        action,
        eff,
        reward,
    })
}
