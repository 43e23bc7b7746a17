//! AdamW with two parameter groups, global-norm gradient clipping and a warm-up + cosine
//! learning-rate schedule.
//!
//! candle's `AdamW` decays every variable, has no clipping and keeps its moments private (so a
//! run could not be resumed exactly); this one follows minGPT (`configure_optimizers`: no decay
//! for biases, norms, embeddings) and PyTorch's `AdamW` / `clip_grad_norm_` update rules.

use std::collections::BTreeMap;

use candle_core::Tensor;
use candle_core::backprop::GradStore;
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result};
use crate::params::{Param, ParamGroup};

/// Optimizer settings (defaults: the paper's appendix tables, DT/minGPT values).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdamWConfig {
    /// Peak learning rate.
    pub lr: f64,
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Denominator epsilon.
    pub eps: f64,
    /// Decoupled weight decay, applied to [`ParamGroup::Decay`] only.
    pub weight_decay: f64,
    /// Global gradient-norm clip (`0` disables).
    pub grad_clip: f64,
}

impl Default for AdamWConfig {
    fn default() -> Self {
        AdamWConfig {
            lr: 6e-4,
            beta1: 0.9,
            beta2: 0.95,
            eps: 1e-8,
            weight_decay: 0.1,
            grad_clip: 1.0,
        }
    }
}

impl AdamWConfig {
    /// Validates every field.
    ///
    /// # Errors
    /// [`ModelError::Config`] naming the field and its allowed range.
    pub fn check(&self) -> Result<()> {
        let chk = |ok: bool, f: &'static str, v: f64, a: &str| {
            if ok {
                Ok(())
            } else {
                Err(ModelError::config(f, v, a))
            }
        };
        chk(self.lr > 0.0 && self.lr.is_finite(), "lr", self.lr, "> 0")?;
        chk(
            (0.0..1.0).contains(&self.beta1),
            "beta1",
            self.beta1,
            "[0, 1)",
        )?;
        chk(
            (0.0..1.0).contains(&self.beta2),
            "beta2",
            self.beta2,
            "[0, 1)",
        )?;
        chk(
            self.eps > 0.0 && self.eps.is_finite(),
            "eps",
            self.eps,
            "> 0",
        )?;
        chk(
            self.weight_decay >= 0.0 && self.weight_decay.is_finite(),
            "weight_decay",
            self.weight_decay,
            ">= 0",
        )?;
        chk(
            self.grad_clip >= 0.0 && self.grad_clip.is_finite(),
            "grad_clip",
            self.grad_clip,
            ">= 0 (0 = off)",
        )
    }
}

/// What one optimizer step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    /// Learning rate used.
    pub lr: f64,
}

/// AdamW over named parameters; moments can be exported / imported for exact resumption.
#[derive(Debug)]
pub struct AdamW {
    params: Vec<(String, Param)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    t: usize,
    cfg: AdamWConfig,
}

/// ‖g‖² of every parameter with a gradient in `grads`, with its name, in registration order
/// (scalar tensors: the norm sums them in one reduction, and a diverged step reads them one by
/// one to name the culprits).
fn grad_squares<'a>(
    grads: &GradStore,
    params: &'a [(String, Param)],
) -> Result<Vec<(&'a str, Tensor)>> {
    let mut sq = Vec::with_capacity(params.len());
    for (name, p) in params {
        if let Some(g) = grads.get(p.var.as_tensor()) {
            sq.push((name.as_str(), g.sqr()?.sum_all()?));
        }
    }
    Ok(sq)
}

/// The global L2 norm of the gradients, sqrt(Σ‖g‖²), from [`grad_squares`].
fn norm_of(sq: &[(&str, Tensor)]) -> Result<f64> {
    if sq.is_empty() {
        return Ok(0.0);
    }
    let all: Vec<&Tensor> = sq.iter().map(|(_, t)| t).collect();
    let total = Tensor::stack(&all, 0)?.sum_all()?.to_scalar::<f32>()? as f64;
    Ok(total.sqrt())
}

/// Which parameters' gradients are not finite, for the error of a diverged step: the first
/// few names in registration order and how many of how many (a reader then knows where in the
/// network the NaN/Inf arose).
fn non_finite_grads(sq: &[(&str, Tensor)]) -> Result<String> {
    const SHOWN: usize = 4;
    let mut bad = Vec::new();
    for (name, t) in sq {
        if !t.to_scalar::<f32>()?.is_finite() {
            bad.push(*name);
        }
    }
    let more = if bad.len() > SHOWN { ", …" } else { "" };
    Ok(format!(
        "not finite for {} of {} parameters: {}{more}",
        bad.len(),
        sq.len(),
        bad[..bad.len().min(SHOWN)].join(", ")
    ))
}

impl AdamW {
    /// An optimizer over `params` (name, parameter) in the given order.
    ///
    /// # Errors
    /// [`ModelError::Config`] if `cfg` is invalid.
    pub fn new(params: Vec<(String, Param)>, cfg: AdamWConfig) -> Result<Self> {
        cfg.check()?;
        let mut m = Vec::with_capacity(params.len());
        let mut v = Vec::with_capacity(params.len());
        for (_, p) in &params {
            m.push(p.var.zeros_like()?);
            v.push(p.var.zeros_like()?);
        }
        Ok(AdamW {
            params,
            m,
            v,
            t: 0,
            cfg,
        })
    }

    /// The parameters this optimizer updates.
    pub fn params(&self) -> &[(String, Param)] {
        &self.params
    }

    /// Number of steps taken.
    pub fn steps(&self) -> usize {
        self.t
    }

    /// One update at learning rate `lr`: clip the global gradient norm to `grad_clip`, then
    /// AdamW (decay only on [`ParamGroup::Decay`]). Parameters without a gradient are left
    /// untouched (their moments too).
    ///
    /// # Errors
    /// [`ModelError::NonFinite`] (step = the optimizer's next step) if the gradient norm is
    /// NaN/Inf — no parameter is changed then.
    pub fn step(&mut self, grads: &GradStore, lr: f64) -> Result<StepInfo> {
        let sq = grad_squares(grads, &self.params)?;
        let grad_norm = norm_of(&sq)?;
        if !grad_norm.is_finite() {
            return Err(ModelError::NonFinite {
                step: self.t + 1,
                what: format!("gradient norm ({})", non_finite_grads(&sq)?),
            });
        }
        let clip = if self.cfg.grad_clip > 0.0 && grad_norm > self.cfg.grad_clip {
            self.cfg.grad_clip / (grad_norm + 1e-6)
        } else {
            1.0
        };
        self.t += 1;
        let (b1, b2) = (self.cfg.beta1, self.cfg.beta2);
        let bc1 = 1.0 - b1.powi(self.t as i32);
        let bc2 = 1.0 - b2.powi(self.t as i32);
        for (k, (_, p)) in self.params.iter().enumerate() {
            let Some(g) = grads.get(p.var.as_tensor()) else {
                continue;
            };
            // Gradients from candle's backward can still carry an op graph that references this
            // step's forward activations; moments built from them would chain every step's
            // graph together (a memory leak), so everything stored is detached.
            let g = g.detach();
            let g = if clip != 1.0 { (g * clip)? } else { g };
            let m = ((&self.m[k] * b1)? + (&g * (1.0 - b1))?)?;
            let v = ((&self.v[k] * b2)? + (g.sqr()? * (1.0 - b2))?)?;
            let denom = ((&v / bc2)?.sqrt()? + self.cfg.eps)?;
            let upd = ((&m / bc1)? / denom)?;
            let theta = p.var.as_tensor();
            let theta = match p.group {
                ParamGroup::Decay if self.cfg.weight_decay > 0.0 => {
                    (theta * (1.0 - lr * self.cfg.weight_decay))?
                }
                _ => theta.clone(),
            };
            p.var.set(&(theta - (upd * lr)?)?)?;
            self.m[k] = m.detach();
            self.v[k] = v.detach();
        }
        Ok(StepInfo { grad_norm, lr })
    }

    /// Optimizer state as named tensors (`optim.m.<name>`, `optim.v.<name>`, `optim.t`).
    ///
    /// # Errors
    /// On a tensor error.
    pub fn state(&self) -> Result<BTreeMap<String, Tensor>> {
        let mut out = BTreeMap::new();
        for (k, (name, _)) in self.params.iter().enumerate() {
            out.insert(format!("optim.m.{name}"), self.m[k].clone());
            out.insert(format!("optim.v.{name}"), self.v[k].clone());
        }
        let dev = self.m.first().map(|t| t.device().clone());
        if let Some(dev) = dev {
            out.insert("optim.t".into(), Tensor::new(&[self.t as f32], &dev)?);
        }
        Ok(out)
    }

    /// Restores the state written by [`AdamW::state`]. Missing moments (a parameter that was
    /// not trained before) start at zero.
    ///
    /// # Errors
    /// On a tensor error or a shape mismatch.
    pub fn load_state(&mut self, state: &BTreeMap<String, Tensor>) -> Result<()> {
        for (k, (name, p)) in self.params.iter().enumerate() {
            for (slot, key) in [
                (0, format!("optim.m.{name}")),
                (1, format!("optim.v.{name}")),
            ] {
                if let Some(t) = state.get(&key) {
                    if t.dims() != p.var.dims() {
                        return Err(ModelError::Checkpoint {
                            path: key.into(),
                            why: "optimizer moment shape differs from its parameter".into(),
                        });
                    }
                    let t = t.to_device(p.var.device())?;
                    if slot == 0 {
                        self.m[k] = t;
                    } else {
                        self.v[k] = t;
                    }
                }
            }
        }
        if let Some(t) = state.get("optim.t") {
            self.t = t.flatten_all()?.to_vec1::<f32>()?[0] as usize;
        }
        Ok(())
    }
}

/// Linear warm-up from 0 to `lr` over `warmup` steps, then cosine decay to `min_frac · lr` at
/// `total` steps (minGPT / Decision Transformer schedule, expressed in steps, not tokens).
///
/// ```
/// use adacred_model::lr_at;
/// assert_eq!(lr_at(0, 1.0, 10, 100, 0.1), 0.1);   // step 0 of warm-up: lr/10
/// assert_eq!(lr_at(9, 1.0, 10, 100, 0.1), 1.0);
/// assert!((lr_at(100, 1.0, 10, 100, 0.1) - 0.1).abs() < 1e-12);
/// ```
pub fn lr_at(step: usize, lr: f64, warmup: usize, total: usize, min_frac: f64) -> f64 {
    if step < warmup {
        return lr * (step + 1) as f64 / warmup as f64;
    }
    let span = total.saturating_sub(warmup).max(1) as f64;
    let progress = ((step - warmup) as f64 / span).min(1.0);
    let cos = 0.5 * (1.0 + (std::f64::consts::PI * progress).cos());
    lr * (min_frac + (1.0 - min_frac) * cos)
}
