//! A plain Decision Transformer baseline (Chen et al. 2021, kzl/decision-transformer, GPT-style):
//! tokens (R̂_t, s_t, a_t) per step (s_t = Linear(flattened patches), a_t = Linear(action)),
//! plus a learned position embedding per step, a causal transformer, and a linear head reading
//! a_t from the s_t token's output. Without RTG conditioning (or in the imitation setting) the
//! tokens are (s_t, a_t).

use candle_core::{DType, Tensor};
use rand::rngs::ChaCha8Rng;

use crate::adacred::{DataShape, ForwardOut};
use crate::attention::Block;
use crate::config::ModelConfig;
use crate::data::{ActionTarget, WindowBatch};
use crate::error::{ModelError, Result};
use crate::nn::{INIT_STD, LayerNorm, Linear};
use crate::params::{ParamGroup, ParamStore};

/// The Decision Transformer baseline (width `temporal_dim`, `layers` blocks).
#[derive(Debug, Clone)]
pub struct DecisionTransformer {
    cfg: ModelConfig,
    shape: DataShape,
    state_emb: Linear,
    act_emb: Linear,
    rtg_emb: Option<Linear>,
    t_pos: Tensor,
    blocks: Vec<Block>,
    ln_f: LayerNorm,
    head: Linear,
}

impl DecisionTransformer {
    /// Registers every parameter (seeded init from `ps`).
    ///
    /// # Errors
    /// If a parameter name is registered twice.
    pub fn new(cfg: &ModelConfig, shape: DataShape, ps: &mut ParamStore) -> Result<Self> {
        let d = cfg.temporal_dim;
        let a = shape.action_space.width();
        let mut blocks = Vec::new();
        for i in 0..cfg.layers {
            blocks.push(Block::new(
                ps,
                &format!("dt.{i}"),
                d,
                cfg.temporal_heads,
                cfg.mlp_ratio,
                cfg.dropout,
            )?);
        }
        Ok(DecisionTransformer {
            cfg: cfg.clone(),
            shape,
            state_emb: Linear::new(
                ps,
                "embed.state",
                shape.n_patches * shape.patch_dim,
                d,
                true,
            )?,
            act_emb: Linear::new(ps, "embed.action", a, d, true)?,
            rtg_emb: if cfg.rtg_conditioning && cfg.use_reward {
                Some(Linear::new(ps, "embed.rtg", 1, d, true)?)
            } else {
                None
            },
            t_pos: ps.normal(
                "embed.time",
                &[cfg.context_len, d],
                INIT_STD,
                ParamGroup::NoDecay,
            )?,
            blocks,
            ln_f: LayerNorm::new(ps, "head.ln", d)?,
            head: Linear::new(ps, "head.out", d, a, true)?,
        })
    }

    /// Forward pass; the action token of step t embeds the *target* a_t (causally invisible to
    /// the s_t token that predicts it).
    ///
    /// # Errors
    /// [`ModelError::Data`] if the batch does not match the model.
    pub fn forward(&self, batch: &WindowBatch, rng: Option<&mut ChaCha8Rng>) -> Result<ForwardOut> {
        let (b, k, n, p) = batch.obs.dims4()?;
        if n != self.shape.n_patches || p != self.shape.patch_dim || k > self.cfg.context_len {
            return Err(ModelError::Data(format!(
                "batch has {n} patches × {p} values, K = {k}; model expects {} × {}, K <= {}",
                self.shape.n_patches, self.shape.patch_dim, self.cfg.context_len
            )));
        }
        let d = self.cfg.temporal_dim;
        let a_w = self.shape.action_space.width();
        let dev = batch.obs.device();
        let pos = self.t_pos.narrow(0, 0, k)?;
        let s = self
            .state_emb
            .forward(&batch.obs.reshape((b, k, n * p))?)?
            .broadcast_add(&pos)?;
        let act_in = match &batch.target {
            ActionTarget::Continuous(t) => t.clone(),
            ActionTarget::Discrete(t) => {
                let eye = Tensor::eye(a_w, DType::F32, dev)?;
                eye.index_select(&t.flatten_all()?, 0)?
                    .reshape((b, k, a_w))?
            }
        };
        let a = self.act_emb.forward(&act_in)?.broadcast_add(&pos)?;
        let mut toks = Vec::new();
        if let Some(re) = &self.rtg_emb {
            toks.push(re.forward(&batch.rtg)?.broadcast_add(&pos)?);
        }
        toks.push(s);
        toks.push(a);
        let per = toks.len();
        let x = Tensor::stack(&toks, 2)?.reshape((b, per * k, d))?;
        let mut x = x;
        let mut rng = rng;
        for blk in &self.blocks {
            x = blk.forward(&x, true, None, rng.as_deref_mut())?;
        }
        let s_out = x
            .reshape((b, k, per, d))?
            .narrow(2, per - 2, 1)?
            .squeeze(2)?;
        Ok(ForwardOut {
            pred: self.head.forward(&self.ln_f.forward(&s_out)?)?,
            spatial_keep: vec![],
            spatial_prob: vec![],
            temporal_keep: vec![],
            temporal_prob: vec![],
            reward_pred: None,
        })
    }
}
