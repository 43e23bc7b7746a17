//! Masked nonlinear world model: the paper's J_reg (§3.1) as per-target MLPs with gated inputs.
//!
//! Every target Y_i ∈ {g_{i,t}, r_t} gets its own MLP whose input x_j ∈ L_{t-1} enters as
//! `z_ij · x_j`, z_ij a gate on the learnable logit ℓ_ij: a binary-concrete sample with the
//! relaxed binary-concrete sample σ((ℓ + L)/τ) in training ([`GateMode::Relaxed`], default), its
//! straight-through hard version ([`GateMode::HardConcrete`], forward z ∈ {0,1} with
//! P(z = 1) = σ(ℓ)) or σ(ℓ) itself ([`GateMode::Deterministic`]). The MLPs are first pretrained
//! with random input dropout (logits frozen), then gates and weights train jointly. Objective (standardized data):
//! `Σ_i MSE_i + λ_mask · Σ_ij σ(ℓ_ij) + λ_l1 · ‖W_1‖₁` — σ(ℓ) is the expected edge count, since an
//! L1 on binary masks has no gradient (docs/THEORY.md/§6). Edges: σ(ℓ_ij) > threshold (0.5).
//!
//! All targets are one batched computation: gates `[T, B, P]` times inputs `[1, B, P]`, then a
//! batched matmul with weights `[T, P, H]` — no Rust loop over targets.

use adacred_causal::{
    CausalError, LaggedData, LearnedStructure, MaskLearner, Masks, Node, ScoreKind, Var,
};
use adacred_causal::{StructureBuilder, TargetSummary};
use candle_core::{DType, Device, Tensor};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result};
use crate::gumbel::{logistic_noise, straight_through};
use crate::optim::{AdamW, AdamWConfig, lr_at};
use crate::params::{ParamGroup, ParamStore};

/// How the input gates are applied in training.
///
/// `Relaxed` is the default: with hard straight-through gates the gradient of a closed gate is
/// the network's linearization at z = 0, which is blind to even effects (x² has zero slope at 0)
/// — measured on [`crate::toy::nonlinear_additive`], strong x² parents were pruned and replaced
/// by proxies; relaxed samples z ∈ (0, 1) see them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GateMode {
    /// Binary-concrete sample with straight-through gradient.
    HardConcrete,
    /// Relaxed binary-concrete sample σ((ℓ + L)/τ) (default).
    Relaxed,
    /// The expected gate σ(ℓ), no noise.
    Deterministic,
}

/// Settings of [`fit_masked_world_model`].
///
/// | field | default | purpose | range |
/// |---|---|---|---|
/// | `hidden` | 32 | hidden units per target MLP | ≥ 1 |
/// | `lambda_mask` | 0.01 | penalty per expected edge (in units of standardized MSE) | ≥ 0 |
/// | `lambda_l1` | 1e-4 | L1 on first-layer weights | ≥ 0 |
/// | `steps` | 2000 | optimizer steps | ≥ 1 |
/// | `batch_size` | 1024 | rows per step | ≥ 1 |
/// | `lr` | 1e-2 | peak Adam learning rate | > 0 |
/// | `pretrain_fraction` | 0.3 | steps of input-dropout pretraining (logits frozen) | [0, 1) |
/// | `penalty_warmup` | 0.2 | fraction of the rest before λ_mask reaches its value | [0, 1) |
/// | `tau` | 0.5 | concrete temperature | > 0 |
/// | `init_logit` | 2.0 | initial ℓ (σ = 0.88: start with every edge) | finite |
/// | `threshold` | 0.5 | σ(ℓ) above it is an edge | (0, 1) |
/// | `gate_samples` | 8 | gate samples per step (row groups) | ≥ 1 |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldModelConfig {
    /// Hidden units per target MLP.
    pub hidden: usize,
    /// λ_mask: penalty per expected edge.
    pub lambda_mask: f64,
    /// λ_l1: L1 penalty on first-layer weights (the ‖θ‖₁ term).
    pub lambda_l1: f64,
    /// Optimizer steps.
    pub steps: usize,
    /// Minibatch rows per step.
    pub batch_size: usize,
    /// Peak learning rate (warm-up 5% of steps, cosine to 10%).
    pub lr: f64,
    /// Fraction of the steps spent pretraining the MLPs with random input dropout
    /// (gates ~ Bernoulli(σ(init_logit)), logits frozen, no penalty), so every input's weights
    /// are trained before gates compete; without it a strong parent can be displaced by its
    /// proxies early and never recover (its weights stop learning while its gate is closed).
    pub pretrain_fraction: f64,
    /// Fraction of the remaining steps over which λ_mask ramps up linearly from 0.
    pub penalty_warmup: f64,
    /// Concrete temperature τ.
    pub tau: f64,
    /// Gate form in training.
    pub gate: GateMode,
    /// Initial mask logit.
    pub init_logit: f64,
    /// Edge threshold on σ(ℓ).
    pub threshold: f64,
    /// Independent gate samples per step (the batch is split into this many row groups).
    pub gate_samples: usize,
    /// Seed of initialization, minibatches and gate noise.
    pub seed: u64,
}

impl Default for WorldModelConfig {
    fn default() -> Self {
        WorldModelConfig {
            hidden: 32,
            lambda_mask: 0.01,
            lambda_l1: 1e-4,
            steps: 2000,
            batch_size: 1024,
            lr: 1e-2,
            pretrain_fraction: 0.3,
            penalty_warmup: 0.2,
            tau: 0.5,
            gate: GateMode::Relaxed,
            init_logit: 2.0,
            threshold: 0.5,
            gate_samples: 8,
            seed: 0,
        }
    }
}

impl WorldModelConfig {
    /// Validates every field.
    ///
    /// # Errors
    /// [`ModelError::Config`] naming the field and its allowed range.
    pub fn check(&self) -> Result<()> {
        let f = |ok: bool, field: &'static str, v: String, allowed: &str| {
            if ok {
                Ok(())
            } else {
                Err(ModelError::config(field, v, allowed))
            }
        };
        f(self.hidden >= 1, "hidden", self.hidden.to_string(), ">= 1")?;
        f(
            self.lambda_mask >= 0.0 && self.lambda_mask.is_finite(),
            "lambda_mask",
            self.lambda_mask.to_string(),
            ">= 0",
        )?;
        f(
            self.lambda_l1 >= 0.0 && self.lambda_l1.is_finite(),
            "lambda_l1",
            self.lambda_l1.to_string(),
            ">= 0",
        )?;
        f(self.steps >= 1, "steps", self.steps.to_string(), ">= 1")?;
        f(
            self.batch_size >= 1,
            "batch_size",
            self.batch_size.to_string(),
            ">= 1",
        )?;
        f(
            self.gate_samples >= 1,
            "gate_samples",
            self.gate_samples.to_string(),
            ">= 1",
        )?;
        f(
            self.lr > 0.0 && self.lr.is_finite(),
            "lr",
            self.lr.to_string(),
            "> 0",
        )?;
        f(
            (0.0..1.0).contains(&self.pretrain_fraction),
            "pretrain_fraction",
            self.pretrain_fraction.to_string(),
            "[0, 1)",
        )?;
        f(
            (0.0..1.0).contains(&self.penalty_warmup),
            "penalty_warmup",
            self.penalty_warmup.to_string(),
            "[0, 1)",
        )?;
        f(
            self.tau > 0.0 && self.tau.is_finite(),
            "tau",
            self.tau.to_string(),
            "> 0",
        )?;
        f(
            self.init_logit.is_finite(),
            "init_logit",
            self.init_logit.to_string(),
            "finite",
        )?;
        f(
            self.threshold > 0.0 && self.threshold < 1.0,
            "threshold",
            self.threshold.to_string(),
            "(0, 1)",
        )
    }
}

/// What [`fit_masked_world_model`] learned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MaskedWorldModelFit {
    /// Input variables (the lagged slice L_{t-1}, storage order of the data).
    pub inputs: Vec<Var>,
    /// Target variables (g_t, r_t).
    pub targets: Vec<Var>,
    /// σ(ℓ) per `[target][input]`.
    pub scores: Vec<Vec<f64>>,
    /// `scores > threshold` per `[target][input]`.
    pub edges: Vec<Vec<bool>>,
    /// Standardized MSE per target on all rows with the hard gates `edges`.
    pub mse: Vec<f64>,
    /// Steps taken.
    pub steps: usize,
}

impl MaskedWorldModelFit {
    /// Whether `input → target` was selected (`None` if either is not a column).
    pub fn edge(&self, target: Var, input: Var) -> Option<bool> {
        let i = self.targets.iter().position(|v| *v == target)?;
        let j = self.inputs.iter().position(|v| *v == input)?;
        Some(self.edges[i][j])
    }

    /// The learned edges as [`Masks`] with `d` latents and `m` actions (rows = children).
    /// `r_{t-1} → r_t` has no field in `Masks` and is dropped; `g_to_o` is unknown from lagged
    /// data and set to false everywhere.
    ///
    /// # Errors
    /// If a variable index is outside d / m.
    pub fn to_masks(&self, d: usize, m: usize) -> Result<Masks> {
        let mut masks = Masks::empty(d, m)?;
        for (ti, t) in self.targets.iter().enumerate() {
            for (ij, x) in self.inputs.iter().enumerate() {
                if !self.edges[ti][ij] {
                    continue;
                }
                match (t.node, x.node) {
                    (Node::Latent(i), Node::Latent(j)) => masks.set_g_to_g(i, j, true)?,
                    (Node::Latent(i), Node::Action(k)) => masks.set_a_to_g(i, k, true)?,
                    (Node::Latent(i), Node::Reward) => masks.set_r_to_g(i, true)?,
                    (Node::Reward, Node::Latent(j)) => masks.set_g_to_r(j, true)?,
                    (Node::Reward, Node::Action(k)) => masks.set_a_to_r(k, true)?,
                    _ => {}
                }
            }
        }
        Ok(masks)
    }
}

/// The masked world model as an [`adacred_causal::MaskLearner`]: [`fit_masked_world_model`]
/// with `config`, its gate probabilities σ(ℓ) as the edge scores
/// ([`ScoreKind::SelectionProbability`]) and its edges σ(ℓ) > threshold as the masks
/// ([`MaskedWorldModelFit::to_masks`]). The full fit (inputs, targets, gate probabilities per
/// `[target][input]` including r→r, MSE, steps) is in [`LearnedStructure::details`].
///
/// Errors map onto [`CausalError`]: config fields to `InvalidParam` (same field, value and
/// range), data problems to `Data`, everything else (candle, non-finite loss) to `Numerical`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MaskedWorldModel {
    /// Settings of the fit.
    pub config: WorldModelConfig,
}

impl MaskedWorldModel {
    /// The learner with `config`.
    pub fn new(config: WorldModelConfig) -> Self {
        MaskedWorldModel { config }
    }
}

/// [`ModelError`] as the learner interface's [`CausalError`] (see [`MaskedWorldModel`]).
fn to_causal(e: ModelError) -> CausalError {
    match e {
        ModelError::Causal(c) => c,
        ModelError::Config {
            field,
            value,
            allowed,
        } => CausalError::InvalidParam {
            name: field,
            value,
            allowed,
        },
        ModelError::Data(why) => CausalError::Data(why),
        other => CausalError::Numerical(format!("masked world model: {other}")),
    }
}

impl MaskLearner for MaskedWorldModel {
    fn name(&self) -> &'static str {
        "masked-mlp"
    }

    fn learn(&self, data: &LaggedData) -> std::result::Result<LearnedStructure, CausalError> {
        let fit = fit_masked_world_model(data, &self.config).map_err(to_causal)?;
        let (d, m) = (data.d(), data.m());
        let mut b = StructureBuilder::new(d, m, ScoreKind::SelectionProbability)?;
        for (ti, &y) in fit.targets.iter().enumerate() {
            for (ij, &x) in fit.inputs.iter().enumerate() {
                b.edge(x, y, fit.edges[ti][ij], fit.scores[ti][ij])?;
            }
            b.target(TargetSummary {
                target: y,
                lambda: None,
                intercept: None,
                coefficients: Vec::new(),
                n_selected: fit.edges[ti].iter().filter(|e| **e).count(),
            });
        }
        let mut s = b.finish(self.name());
        s.masks = fit.to_masks(d, m).map_err(to_causal)?;
        s.details = serde_json::json!({
            "inputs": fit.inputs.iter().map(Var::to_string).collect::<Vec<_>>(),
            "targets": fit.targets.iter().map(Var::to_string).collect::<Vec<_>>(),
            "gate_probabilities": fit.scores,
            "mse": fit.mse,
            "steps": fit.steps,
        });
        Ok(s)
    }
}

/// Standardized design: input columns (discrete actions one-hot) and targets, row-major f32.
struct Design {
    x: Vec<f32>, // n × pc
    y: Vec<f32>, // n × t
    n: usize,
    pc: usize,
    nt: usize,
    col_var: Vec<u32>, // input column -> input variable index
}

fn standardize(col: &[f64]) -> (f64, f64) {
    let n = col.len() as f64;
    let mu = col.iter().sum::<f64>() / n;
    let var = col.iter().map(|x| (x - mu) * (x - mu)).sum::<f64>() / n;
    (mu, var.sqrt())
}

fn design(data: &LaggedData, inputs: &[Var], targets: &[Var]) -> Result<Design> {
    let n = data.n();
    let mut cols: Vec<Vec<f32>> = Vec::new();
    let mut col_var = Vec::new();
    for (vi, v) in inputs.iter().enumerate() {
        let c = data.column(*v)?;
        match (v.node, data.action_levels()) {
            (Node::Action(_), Some(levels)) => {
                for lvl in 0..levels {
                    let ind: Vec<f64> = c
                        .iter()
                        .map(|&a| if a as usize == lvl { 1.0 } else { 0.0 })
                        .collect();
                    let (mu, sd) = standardize(&ind);
                    let sd = if sd > 0.0 { sd } else { 1.0 };
                    cols.push(ind.iter().map(|x| ((x - mu) / sd) as f32).collect());
                    col_var.push(vi as u32);
                }
            }
            _ => {
                let (mu, sd) = standardize(c);
                // a constant input carries no information: it enters as zeros
                let sd = if sd > 0.0 { sd } else { f64::INFINITY };
                cols.push(c.iter().map(|x| ((x - mu) / sd) as f32).collect());
                col_var.push(vi as u32);
            }
        }
    }
    let pc = cols.len();
    let mut x = vec![0f32; n * pc];
    for (j, c) in cols.iter().enumerate() {
        for (r, v) in c.iter().enumerate() {
            x[r * pc + j] = *v;
        }
    }
    let nt = targets.len();
    let mut y = vec![0f32; n * nt];
    for (ti, v) in targets.iter().enumerate() {
        let c = data.column(*v)?;
        let (mu, sd) = standardize(c);
        if sd <= 0.0 {
            return Err(ModelError::Data(format!(
                "target column {v} is constant: nothing to regress"
            )));
        }
        for (r, val) in c.iter().enumerate() {
            y[r * nt + ti] = ((val - mu) / sd) as f32;
        }
    }
    Ok(Design {
        x,
        y,
        n,
        pc,
        nt,
        col_var,
    })
}

/// The batched per-target MLPs.
struct Net {
    logits: Tensor, // [T, V]
    w1: Tensor,     // [Pc, T, H]
    b1: Tensor,     // [T·H]
    w2: Tensor,     // [T·H, 1]
    b2: Tensor,     // [T]
    block: Tensor,  // [T·H, T] constant block-diagonal 0/1 pattern
    expand: Tensor, // [Pc] u32: column -> variable
}

impl Net {
    /// Predictions `[G, Bg, T]` for inputs `x` `[G, Bg, Pc]` under variable gates `gates`
    /// `[G, T, V]` (one gate sample per row group). The gate of (target i, column j) scales the
    /// first-layer weights, so all targets share one gemm `[Bg, Pc] × [Pc, T·H]`; the output
    /// layer is one gemm with a block-diagonal `[T·H, T]` matrix.
    fn forward(&self, x: &Tensor, gates: &Tensor) -> Result<Tensor> {
        let (g, _bg, pc) = x.dims3()?;
        let (_, nt, h) = self.w1.dims3()?;
        let gc = gates.index_select(&self.expand, 2)?; // [G, T, Pc]
        let gc = gc.transpose(1, 2)?.unsqueeze(3)?; // [G, Pc, T, 1]
        let w = gc.broadcast_mul(&self.w1.unsqueeze(0)?)?; // [G, Pc, T, H]
        let w = w.reshape((g, pc, nt * h))?;
        let hid = x.matmul(&w)?.broadcast_add(&self.b1)?.relu()?; // [G, Bg, T·H]
        let w2 = self.w2.broadcast_mul(&self.block)?; // [T·H, T]
        let out = hid.broadcast_matmul(&w2)?; // [G, Bg, T]
        Ok(out.broadcast_add(&self.b2)?)
    }
}

/// Fits the masked world model on `data`: inputs = the lagged columns L_{t-1}, targets = the
/// g_t and r_t columns (data standardized per column; discrete actions one-hot with one gate
/// per action variable). Deterministic for a fixed config (seed) and thread count.
///
/// # Complexity
/// `steps · T · batch · (P·H + H)` multiply-adds; ~2 s for d = 8, defaults, on 2 cores.
///
/// # Errors
/// [`ModelError::Config`] on an invalid config; [`ModelError::Data`] if there is no lagged
/// input or target column, or a target is constant.
pub fn fit_masked_world_model(
    data: &LaggedData,
    cfg: &WorldModelConfig,
) -> Result<MaskedWorldModelFit> {
    cfg.check()?;
    let inputs = data.lagged();
    let targets = data.targets();
    if inputs.is_empty() || targets.is_empty() {
        return Err(ModelError::Data(
            "masked world model needs lagged (time -1) inputs and g_t / r_t targets".into(),
        ));
    }
    let des = design(data, &inputs, &targets)?;
    let dev = Device::Cpu;
    let (nt, nv, pc, h) = (des.nt, inputs.len(), des.pc, cfg.hidden);
    let mut ps = ParamStore::new(cfg.seed, &dev);
    let logits = ps.constant(
        "gate.logits",
        &[nt, nv],
        cfg.init_logit,
        ParamGroup::NoDecay,
    )?;
    let w1 = ps.normal(
        "mlp.w1",
        &[pc, nt, h],
        1.0 / (pc as f64).sqrt(),
        ParamGroup::Decay,
    )?;
    let b1 = ps.constant("mlp.b1", &[nt * h], 0.0, ParamGroup::NoDecay)?;
    let w2 = ps.normal(
        "mlp.w2",
        &[nt * h, 1],
        1.0 / (h as f64).sqrt(),
        ParamGroup::Decay,
    )?;
    let block: Vec<f32> = (0..nt * h * nt)
        .map(|k| if (k / nt) / h == k % nt { 1.0 } else { 0.0 })
        .collect();
    let block = Tensor::from_vec(block, (nt * h, nt), &dev)?;
    let b2 = ps.constant("mlp.b2", &[nt], 0.0, ParamGroup::NoDecay)?;
    let net = Net {
        logits,
        w1,
        b1,
        w2,
        b2,
        block,
        expand: Tensor::from_vec(des.col_var.clone(), pc, &dev)?,
    };
    let mut opt = AdamW::new(
        ps.trainable(&[]),
        AdamWConfig {
            lr: cfg.lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
            grad_clip: 0.0,
        },
    )?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x5EED_6A7E);
    let groups = cfg.gate_samples.min(cfg.batch_size);
    let bg = (cfg.batch_size / groups).max(1);
    let bsz = bg * groups;
    let warm = (cfg.steps / 20).max(1);
    let pre_steps = (cfg.pretrain_fraction * cfg.steps as f64) as usize;
    let ramp = (cfg.penalty_warmup * (cfg.steps - pre_steps) as f64).max(1.0);
    for step in 0..cfg.steps {
        let mut xb = Vec::with_capacity(bsz * pc);
        let mut yb = Vec::with_capacity(bsz * nt);
        for _ in 0..bsz {
            let r = rng.random_range(0..des.n);
            xb.extend_from_slice(&des.x[r * pc..(r + 1) * pc]);
            yb.extend_from_slice(&des.y[r * nt..(r + 1) * nt]);
        }
        let xb = Tensor::from_vec(xb, (groups, bg, pc), &dev)?;
        let yb = Tensor::from_vec(yb, (groups, bg, nt), &dev)?;
        let pretrain = step < pre_steps;
        // pretraining: gates are Bernoulli(σ(init_logit)) input dropout, logits frozen
        let lg = if pretrain {
            net.logits.detach()
        } else {
            net.logits.clone()
        };
        let l = lg.unsqueeze(0)?.broadcast_as((groups, nt, nv))?;
        let gates = match cfg.gate {
            GateMode::Deterministic => candle_nn::ops::sigmoid(&l)?,
            GateMode::Relaxed | GateMode::HardConcrete => {
                let noise = logistic_noise(&l, &mut rng)?;
                let soft = candle_nn::ops::sigmoid(&((l + noise)? / cfg.tau)?)?;
                if cfg.gate == GateMode::HardConcrete {
                    straight_through(&soft)?
                } else {
                    soft
                }
            }
        };
        let pred = net.forward(&xb, &gates)?;
        // Σ_i MSE_i = T · mean over all entries
        let fit = (pred.sub(&yb)?.sqr()?.mean_all()? * nt as f64)?;
        let l1 = (net.w1.abs()?.sum_all()? * cfg.lambda_l1)?;
        let loss = if pretrain {
            (fit + l1)?
        } else {
            let lam = cfg.lambda_mask * ((step + 1 - pre_steps) as f64 / ramp).min(1.0);
            let pen = (candle_nn::ops::sigmoid(&net.logits)?.sum_all()? * lam)?;
            ((fit + pen)? + l1)?
        };
        let lv = loss.to_scalar::<f32>()?;
        if !lv.is_finite() {
            return Err(ModelError::NonFinite {
                step: step + 1,
                what: "world-model loss".into(),
            });
        }
        let grads = loss.backward()?;
        opt.step(&grads, lr_at(step, cfg.lr, warm, cfg.steps, 0.1))?;
    }
    let scores_t = candle_nn::ops::sigmoid(&net.logits)?;
    let scores: Vec<Vec<f64>> = scores_t
        .to_vec2::<f32>()?
        .into_iter()
        .map(|r| r.into_iter().map(f64::from).collect())
        .collect();
    let edges: Vec<Vec<bool>> = scores
        .iter()
        .map(|r| r.iter().map(|&s| s > cfg.threshold).collect())
        .collect();
    let hard = scores_t
        .gt(cfg.threshold)?
        .to_dtype(DType::F32)?
        .unsqueeze(0)?;
    let xa = Tensor::from_vec(des.x.clone(), (1, des.n, pc), &dev)?;
    let ya = Tensor::from_vec(des.y.clone(), (1, des.n, nt), &dev)?;
    let err = net.forward(&xa, &hard)?.sub(&ya)?.sqr()?.mean(1)?;
    let mse: Vec<f64> = err
        .flatten_all()?
        .to_vec1::<f32>()?
        .into_iter()
        .map(f64::from)
        .collect();
    Ok(MaskedWorldModelFit {
        inputs,
        targets,
        scores,
        edges,
        mse,
        steps: cfg.steps,
    })
}
