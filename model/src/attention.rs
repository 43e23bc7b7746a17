//! Multi-head self-attention with token-keep policies, and the pre-LN transformer block.
//!
//! Masked attention for pruned tokens follows DynamicViT (`softmax_with_policy`, raoyongming/
//! DynamicViT): the attention weight of query i on key j is multiplied by
//! `keep[j] + (1 − keep[j])·[i = j]`, so a pruned token is invisible to every other token and
//! attends only to itself; no row is ever empty, hence no NaN. A structural mask (causal) enters
//! as an additive bias of −1e9 before the exponent. Weights are
//! `exp(s − max) · w / (Σ exp(s − max) · w + 1e-20)`; the row max is taken (detached) over the
//! entries that carry weight — the diagonal always does — so a kept row never underflows, and
//! exponents of weightless entries are clamped at [`adacred_kernels::POLICY_EXP_CAP`] (30)
//! above it: none overflows (inf · 0 would be NaN), and the gradient a pruned key's keep
//! weight receives stays finite through the credit net (see the constant's docs).

use candle_core::{D, DType, Device, Tensor};
use rand::rngs::ChaCha8Rng;

use crate::error::Result;
use crate::nn::{LayerNorm, Linear, Mlp, dropout};
use crate::params::ParamStore;

/// The additive causal bias `[n, n]`: 0 where key j ≤ query i, −1e9 above the diagonal.
///
/// # Errors
/// On a tensor error.
pub fn causal_bias(n: usize, device: &Device) -> Result<Tensor> {
    let v: Vec<f32> = (0..n * n)
        .map(|k| if k % n > k / n { -1e9 } else { 0.0 })
        .collect();
    Ok(Tensor::from_vec(v, (n, n), device)?)
}

/// Softmax over the last axis of `scores` `[b, h, n, n]` with an optional additive `bias`
/// (broadcastable to the scores) and an optional key-keep `policy` `[b, n]`
/// (DynamicViT `softmax_with_policy`, see the module docs). Without a policy this is
/// `ops::softmax(scores + bias)`.
///
/// # Errors
/// On a shape mismatch.
pub fn softmax_with_policy(
    scores: &Tensor,
    bias: Option<&Tensor>,
    policy: Option<&Tensor>,
) -> Result<Tensor> {
    let s = match bias {
        Some(b) => scores.broadcast_add(b)?,
        None => scores.clone(),
    };
    let Some(policy) = policy else {
        return Ok(candle_nn::ops::softmax(&s, D::Minus1)?);
    };
    let (b, _h, n, _) = s.dims4()?;
    let eye = Tensor::eye(n, DType::F32, s.device())?;
    let keep = policy.reshape((b, 1, 1, n))?;
    // w[i, j] = keep[j] + (1 - keep[j]) * eye[i, j]
    let w = keep.broadcast_add(&keep.affine(-1.0, 1.0)?.broadcast_mul(&eye)?)?;
    // Row max over the entries that carry weight (always includes the diagonal), detached, so
    // the kept row never underflows; pruned entries above it are clamped before exp.
    let carries = w.gt(0.0)?.broadcast_as(s.shape())?;
    let floor = Tensor::full(-1e30f32, s.shape(), s.device())?;
    let max = carries
        .where_cond(&s.detach(), &floor)?
        .max_keepdim(D::Minus1)?;
    let e = s
        .broadcast_sub(&max)?
        .minimum(adacred_kernels::POLICY_EXP_CAP as f64)?
        .exp()?;
    let num = e.broadcast_mul(&w)?;
    let den = (num.sum_keepdim(D::Minus1)? + 1e-20)?;
    Ok(num.broadcast_div(&den)?)
}

/// Multi-head self-attention (`{name}.qkv`, `{name}.proj`).
#[derive(Debug, Clone)]
pub struct Attention {
    qkv: Linear,
    proj: Linear,
    heads: usize,
}

impl Attention {
    /// Registers the fused QKV projection and the output projection.
    ///
    /// # Errors
    /// If a name is already registered.
    pub fn new(ps: &mut ParamStore, name: &str, dim: usize, heads: usize) -> Result<Self> {
        Ok(Attention {
            qkv: Linear::new(ps, &format!("{name}.qkv"), dim, 3 * dim, true)?,
            proj: Linear::new(ps, &format!("{name}.proj"), dim, dim, true)?,
            heads,
        })
    }

    /// Attention over `x` `[b, n, dim]`, causal over the token order if `causal`, with key-keep
    /// `policy` `[b, n]`: the fused kernel on the CPU ([`adacred_kernels::attention`]), the composed ops
    /// ([`attention_composed`]) elsewhere.
    ///
    /// # Errors
    /// On a shape mismatch.
    pub fn forward(&self, x: &Tensor, causal: bool, policy: Option<&Tensor>) -> Result<Tensor> {
        let qkv = self.qkv.forward(x)?; // [b, n, 3·dim]
        let y = if adacred_kernels::fusable(&qkv) {
            adacred_kernels::attention(&qkv, self.heads, causal, policy)?
        } else {
            attention_composed(&qkv, self.heads, causal, policy)?
        };
        self.proj.forward(&y)
    }
}

/// The attention core from composed candle ops (the reference of [`adacred_kernels::attention`]):
/// `qkv` `[b, n, 3·dim]` → `[b, n, dim]`, all heads and batch entries in one batched matmul,
/// then [`softmax_with_policy`] with the additive [`causal_bias`] if `causal`.
///
/// # Errors
/// On a shape mismatch.
pub fn attention_composed(
    qkv: &Tensor,
    heads: usize,
    causal: bool,
    policy: Option<&Tensor>,
) -> Result<Tensor> {
    let (b, n, d3) = qkv.dims3()?;
    let dim = d3 / 3;
    let dh = dim / heads;
    let qkv = qkv
        .reshape((b, n, 3, heads, dh))?
        .permute((2, 0, 3, 1, 4))?; // [3, b, h, n, dh]
    let q = qkv.get(0)?.contiguous()?;
    let k = qkv.get(1)?.contiguous()?;
    let v = qkv.get(2)?.contiguous()?;
    let scores = (q.matmul(&k.t()?)? * (1.0 / (dh as f64).sqrt()))?;
    let bias = if causal {
        Some(causal_bias(n, qkv.device())?)
    } else {
        None
    };
    let att = softmax_with_policy(&scores, bias.as_ref(), policy)?;
    Ok(att.matmul(&v)?.transpose(1, 2)?.reshape((b, n, dim))?)
}

/// Pre-LN transformer block: `x + Attn(LN(x))`, then `x + MLP(LN(x))` (GPT-2 / minGPT layout).
#[derive(Debug, Clone)]
pub struct Block {
    ln1: LayerNorm,
    attn: Attention,
    ln2: LayerNorm,
    mlp: Mlp,
    dropout: f64,
}

impl Block {
    /// Registers `{name}.ln1`, `{name}.attn`, `{name}.ln2`, `{name}.mlp` (hidden = ratio·dim).
    ///
    /// # Errors
    /// If a name is already registered.
    pub fn new(
        ps: &mut ParamStore,
        name: &str,
        dim: usize,
        heads: usize,
        mlp_ratio: usize,
        dropout: f64,
    ) -> Result<Self> {
        Ok(Block {
            ln1: LayerNorm::new(ps, &format!("{name}.ln1"), dim)?,
            attn: Attention::new(ps, &format!("{name}.attn"), dim, heads)?,
            ln2: LayerNorm::new(ps, &format!("{name}.ln2"), dim)?,
            mlp: Mlp::new(ps, &format!("{name}.mlp"), dim, mlp_ratio * dim, dim)?,
            dropout,
        })
    }

    /// The parameters for [`adacred_kernels::block`] (`None` if a layer has no bias: never, as built).
    fn weights(&self) -> Option<adacred_kernels::BlockWeights<'_>> {
        fn lin(l: &Linear) -> Option<(&Tensor, &Tensor)> {
            match l.parts() {
                (w, Some(b)) => Some((w, b)),
                (_, None) => None,
            }
        }
        let (fc1, fc2) = self.mlp.layers();
        Some(adacred_kernels::BlockWeights {
            ln1: self.ln1.parts(),
            qkv: lin(&self.attn.qkv)?,
            proj: lin(&self.attn.proj)?,
            ln2: self.ln2.parts(),
            fc1: lin(fc1)?,
            fc2: lin(fc2)?,
        })
    }

    /// The block composed of single (fused or candle) ops: the reference of [`adacred_kernels::block`]
    /// and the path with dropout or off the CPU.
    ///
    /// # Errors
    /// On a shape mismatch.
    pub fn forward_composed(
        &self,
        x: &Tensor,
        causal: bool,
        policy: Option<&Tensor>,
        mut rng: Option<&mut ChaCha8Rng>,
    ) -> Result<Tensor> {
        let a = self.attn.forward(&self.ln1.forward(x)?, causal, policy)?;
        let a = dropout(&a, self.dropout, rng.as_deref_mut())?;
        let x = (x + a)?;
        let m = self.mlp.forward(&self.ln2.forward(&x)?)?;
        let m = dropout(&m, self.dropout, rng)?;
        Ok((x + m)?)
    }

    /// Applies the block; `rng = Some` enables residual dropout (training).
    ///
    /// # Errors
    /// On a shape mismatch.
    pub fn forward(
        &self,
        x: &Tensor,
        causal: bool,
        policy: Option<&Tensor>,
        rng: Option<&mut ChaCha8Rng>,
    ) -> Result<Tensor> {
        let no_dropout = self.dropout <= 0.0 || rng.is_none();
        if no_dropout
            && adacred_kernels::fusable(x)
            && x.rank() == 3
            && let Some(w) = self.weights()
        {
            return Ok(adacred_kernels::block(
                x,
                &w,
                self.attn.heads,
                causal,
                policy,
            )?);
        }
        self.forward_composed(x, causal, policy, rng)
    }
}
