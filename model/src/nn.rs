//! Basic layers built only from ops that record a backward pass (docs/EXPERIMENTS.md): a linear layer,
//! layer norm (on the CPU the fused kernel of [`adacred_kernels`], elsewhere
//! `ops::layer_norm_slow`; never candle's gradient-less `ops::layer_norm` /
//! `candle_nn::LayerNorm`), a GELU MLP, and dropout whose masks come from the seeded Rust RNG.
//!
//! Initialization follows minGPT (`karpathy/minGPT`, `_init_weights`): weights N(0, 0.02²),
//! biases 0, norm gain 1 / offset 0.

use candle_core::{D, DType, Tensor};
use rand::RngExt;
use rand::rngs::ChaCha8Rng;

use crate::error::Result;
use crate::params::{ParamGroup, ParamStore};

/// Standard deviation of the initial weights (minGPT).
pub const INIT_STD: f64 = 0.02;

/// `y = x W + b` over the last dimension; `W` is stored `[in, out]` (so no transpose is needed).
#[derive(Debug, Clone)]
pub struct Linear {
    w: Tensor,
    b: Option<Tensor>,
    out: usize,
}

impl Linear {
    /// Registers `{name}.w` (decayed) and, if `bias`, `{name}.b` (not decayed).
    ///
    /// # Errors
    /// If a name is already registered.
    pub fn new(
        ps: &mut ParamStore,
        name: &str,
        inp: usize,
        out: usize,
        bias: bool,
    ) -> Result<Self> {
        let w = ps.normal(
            &format!("{name}.w"),
            &[inp, out],
            INIT_STD,
            ParamGroup::Decay,
        )?;
        let b = if bias {
            Some(ps.constant(&format!("{name}.b"), &[out], 0.0, ParamGroup::NoDecay)?)
        } else {
            None
        };
        Ok(Linear { w, b, out })
    }

    /// The weight `[in, out]` and the bias `[out]` (if any).
    pub(crate) fn parts(&self) -> (&Tensor, Option<&Tensor>) {
        (&self.w, self.b.as_ref())
    }

    /// Applies the layer to `x` of shape `[.., in]`: one gemm over all leading dimensions (on the
    /// CPU with a bias, the fused op [`adacred_kernels::linear`]).
    ///
    /// # Errors
    /// On a shape mismatch.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        if let (Some(b), true) = (&self.b, adacred_kernels::fusable(x)) {
            return Ok(adacred_kernels::linear(x, &self.w, b)?);
        }
        let dims = x.dims().to_vec();
        let inp = *dims.last().unwrap_or(&0);
        let rows = x.elem_count() / inp.max(1);
        let y = x.reshape((rows, inp))?.matmul(&self.w)?;
        let y = match &self.b {
            Some(b) => y.broadcast_add(b)?,
            None => y,
        };
        let mut out_dims = dims;
        if let Some(l) = out_dims.last_mut() {
            *l = self.out;
        }
        Ok(y.reshape(out_dims)?)
    }
}

/// Layer norm over the last dimension with learned gain and offset (`{name}.g`, `{name}.b`).
#[derive(Debug, Clone)]
pub struct LayerNorm {
    g: Tensor,
    b: Tensor,
}

impl LayerNorm {
    /// Registers the gain (ones) and offset (zeros), both undecayed.
    ///
    /// # Errors
    /// If a name is already registered.
    pub fn new(ps: &mut ParamStore, name: &str, dim: usize) -> Result<Self> {
        Ok(LayerNorm {
            g: ps.constant(&format!("{name}.g"), &[dim], 1.0, ParamGroup::NoDecay)?,
            b: ps.constant(&format!("{name}.b"), &[dim], 0.0, ParamGroup::NoDecay)?,
        })
    }

    /// The gain and the offset `[dim]`.
    pub(crate) fn parts(&self) -> (&Tensor, &Tensor) {
        (&self.g, &self.b)
    }

    /// Normalizes `x` over its last dimension (eps 1e-5, as PyTorch).
    ///
    /// # Errors
    /// On a shape mismatch.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        if adacred_kernels::fusable(x) {
            return Ok(adacred_kernels::layer_norm(x, &self.g, &self.b, 1e-5)?);
        }
        Ok(candle_nn::ops::layer_norm_slow(x, &self.g, &self.b, 1e-5)?)
    }
}

/// Two-layer perceptron `Linear(in, hidden) → GELU(erf) → Linear(hidden, out)`.
#[derive(Debug, Clone)]
pub struct Mlp {
    fc1: Linear,
    fc2: Linear,
}

impl Mlp {
    /// Registers `{name}.fc1` and `{name}.fc2`.
    ///
    /// # Errors
    /// If a name is already registered.
    pub fn new(
        ps: &mut ParamStore,
        name: &str,
        inp: usize,
        hidden: usize,
        out: usize,
    ) -> Result<Self> {
        Ok(Mlp {
            fc1: Linear::new(ps, &format!("{name}.fc1"), inp, hidden, true)?,
            fc2: Linear::new(ps, &format!("{name}.fc2"), hidden, out, true)?,
        })
    }

    /// The input and the output layer.
    pub(crate) fn layers(&self) -> (&Linear, &Linear) {
        (&self.fc1, &self.fc2)
    }

    /// Applies the MLP over the last dimension (on the CPU, fc1 and GELU run as one fused op,
    /// [`adacred_kernels::linear_gelu`]).
    ///
    /// # Errors
    /// On a shape mismatch.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        if let (Some(b1), true) = (&self.fc1.b, adacred_kernels::fusable(x)) {
            return self
                .fc2
                .forward(&adacred_kernels::linear_gelu(x, &self.fc1.w, b1)?);
        }
        self.fc2.forward(&self.fc1.forward(x)?.gelu_erf()?)
    }
}

/// Inverted dropout with a mask drawn from the seeded RNG (candle's own RNG cannot be seeded).
///
/// Returns `x` unchanged when `p == 0` or `rng` is `None` (evaluation).
///
/// # Errors
/// On a tensor error.
pub fn dropout(x: &Tensor, p: f64, rng: Option<&mut ChaCha8Rng>) -> Result<Tensor> {
    let Some(rng) = rng else {
        return Ok(x.clone());
    };
    if p <= 0.0 {
        return Ok(x.clone());
    }
    let scale = (1.0 / (1.0 - p)) as f32;
    let n = x.elem_count();
    let mask: Vec<f32> = (0..n)
        .map(|_| if rng.random::<f64>() < p { 0.0 } else { scale })
        .collect();
    let mask = Tensor::from_vec(mask, x.shape(), x.device())?;
    Ok(x.mul(&mask)?)
}

/// Mean squared error over all elements.
///
/// # Errors
/// On a shape mismatch.
pub fn mse(pred: &Tensor, target: &Tensor) -> Result<Tensor> {
    Ok(pred.sub(target)?.sqr()?.mean_all()?)
}

/// Mean cross-entropy of `logits` `[.., K]` against integer class `targets` `[..]` (u32).
///
/// Built from `ops::log_softmax` and `gather`, both with a backward pass.
///
/// # Errors
/// On a shape mismatch or a class index out of range.
pub fn cross_entropy(logits: &Tensor, targets: &Tensor) -> Result<Tensor> {
    let k = logits.dim(D::Minus1)?;
    let logits = logits.reshape(((), k))?;
    let targets = targets.flatten_all()?.to_dtype(DType::U32)?.unsqueeze(1)?;
    let logp = candle_nn::ops::log_softmax(&logits, D::Minus1)?;
    Ok(logp.gather(&targets, 1)?.mean_all()?.neg()?)
}
