//! Gumbel-sigmoid (binary concrete) keep decisions with a straight-through estimator.
//!
//! Source: Maddison et al. / Jang et al. (concrete relaxation); the straight-through form
//! `y = y_hard − stopgrad(y_soft) + y_soft` as in DynamicViT (`F.gumbel_softmax(hard=True)`),
//! written for a single logit per token: logistic noise L = ln u − ln(1−u),
//! y_soft = σ((ℓ + L)/τ), y_hard = [y_soft > 0.5]. The noise comes from the seeded Rust RNG
//! (candle's CPU RNG cannot be seeded, docs/EXPERIMENTS.md).

use candle_core::{DType, Tensor};
use rand::RngExt;
use rand::rngs::ChaCha8Rng;

use crate::error::Result;

/// Logistic noise `ln u − ln(1 − u)`, u ~ U(1e-6, 1 − 1e-6), with the shape of `like`.
///
/// # Errors
/// On a tensor error.
pub fn logistic_noise(like: &Tensor, rng: &mut ChaCha8Rng) -> Result<Tensor> {
    let n = like.elem_count();
    let v: Vec<f32> = (0..n)
        .map(|_| {
            let u: f64 = rng.random_range(1e-6..1.0 - 1e-6);
            (u.ln() - (1.0 - u).ln()) as f32
        })
        .collect();
    Ok(Tensor::from_vec(v, like.shape(), like.device())?)
}

/// A binary-concrete sample of keep decisions for `logits` at temperature `tau`.
///
/// `hard = true` returns the straight-through value (forward exactly 0/1 up to rounding,
/// gradient of the soft sample); `hard = false` the relaxed sample y_soft.
///
/// ```
/// use adacred_model::gumbel_sigmoid;
/// use rand::SeedableRng;
/// let logits = candle_core::Tensor::new(&[20f32, -20.0], &candle_core::Device::Cpu).unwrap();
/// let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(0);
/// let y = gumbel_sigmoid(&logits, 1.0, true, &mut rng).unwrap().to_vec1::<f32>().unwrap();
/// assert_eq!(y, vec![1.0, 0.0]);
/// ```
///
/// # Errors
/// On a tensor error.
pub fn gumbel_sigmoid(
    logits: &Tensor,
    tau: f64,
    hard: bool,
    rng: &mut ChaCha8Rng,
) -> Result<Tensor> {
    let noise = logistic_noise(logits, rng)?;
    let y_soft = candle_nn::ops::sigmoid(&(logits.add(&noise)? / tau)?)?;
    if !hard {
        return Ok(y_soft);
    }
    straight_through(&y_soft)
}

/// `y_hard − stopgrad(y_soft) + y_soft` with `y_hard = [y_soft > 0.5]`: forward value of the
/// hard decision, gradient of `y_soft`.
///
/// # Errors
/// On a tensor error.
pub fn straight_through(y_soft: &Tensor) -> Result<Tensor> {
    let y_hard = y_soft.gt(0.5)?.to_dtype(DType::F32)?;
    Ok(y_hard.sub(&y_soft.detach())?.add(y_soft)?)
}
