//! The multi-head attention core over a fused projection as one op forward and one backward:
//! scores q·k/√d_h, an optional causal mask, the DynamicViT policy softmax with key-keep
//! weights, the weighted sum of values. Parallel over fixed blocks of [`LANES`] batch rows
//! (the lane kernels of `lanes.rs`).

use crate::dispatch::Isa;
use crate::lanes::{LANES, attention_block, attention_block_bwd};
use crate::op::{self, Bwd, CResult, Grads, In, Kernel, inputs};
use candle_core::{DType, Shape, Tensor, bail};
use rayon::prelude::*;

/// Static description of one attention call.
#[derive(Clone, Copy)]
pub(crate) struct AttnShape {
    /// Batch rows.
    pub b: usize,
    /// Tokens per row.
    pub n: usize,
    /// Model width (all heads).
    pub dim: usize,
    /// Heads.
    pub heads: usize,
    /// Causal mask over the token order.
    pub causal: bool,
}

impl AttnShape {
    /// The shape of a `qkv` `[b, n, 3·dim]` input.
    fn of_qkv(shape: &Shape, heads: usize, causal: bool) -> CResult<AttnShape> {
        let (b, n, d3) = shape.dims3()?;
        if d3 % 3 != 0 || heads == 0 || (d3 / 3) % heads != 0 {
            bail!("attention: qkv width {d3} is not 3 × heads ({heads}) × head width")
        }
        Ok(AttnShape {
            b,
            n,
            dim: d3 / 3,
            heads,
            causal,
        })
    }

    /// Width of one head.
    pub(crate) fn dh(&self) -> usize {
        self.dim / self.heads
    }

    /// The score scale 1/√d_h.
    pub(crate) fn scale(&self) -> f32 {
        1.0 / (self.dh() as f32).sqrt()
    }
}

/// Attention output `[b, n, dim]` of `qkv` `[b, n, 3·dim]` and optional key-keep `[b, n]`.
pub(crate) fn attn_forward(
    isa: Isa,
    sh: &AttnShape,
    qkv: &[f32],
    keep: Option<&[f32]>,
) -> Vec<f32> {
    let (n, dim) = (sh.n, sh.dim);
    let mut y = vec![0f32; sh.b * n * dim];
    y.par_chunks_mut(LANES * n * dim)
        .enumerate()
        .for_each(|(blk, yb)| {
            let r0 = blk * LANES;
            let rows = yb.len() / (n * dim);
            let q3 = &qkv[r0 * n * 3 * dim..(r0 + rows) * n * 3 * dim];
            let kp = keep.map(|k| &k[r0 * n..(r0 + rows) * n]);
            attention_block(isa, sh, q3, kp, rows, yb);
        });
    y
}

/// Gradients per token `[dq, dk, dv (3·dim), dkeep (1)]`, block of batch rows by block.
pub(crate) fn attn_backward(
    isa: Isa,
    sh: &AttnShape,
    qkv: &[f32],
    keep: Option<&[f32]>,
    dy: &[f32],
) -> Vec<f32> {
    let (n, dim) = (sh.n, sh.dim);
    let st = 3 * dim + 1; // output stride per token
    let mut out = vec![0f32; sh.b * n * st];
    out.par_chunks_mut(LANES * n * st)
        .enumerate()
        .for_each(|(blk, ob)| {
            let r0 = blk * LANES;
            let rows = ob.len() / (n * st);
            let q3 = &qkv[r0 * n * 3 * dim..(r0 + rows) * n * 3 * dim];
            let dyb = &dy[r0 * n * dim..(r0 + rows) * n * dim];
            let kp = keep.map(|k| &k[r0 * n..(r0 + rows) * n]);
            attention_block_bwd(isa, sh, q3, kp, dyb, rows, ob);
        });
    out
}

/// Attention of (qkv) or, with `policy`, of (qkv, keep).
struct AttnOp {
    isa: Isa,
    heads: usize,
    causal: bool,
    policy: bool,
}

/// Of (qkv, keep, dy): `[b, n, 3·dim + 1]`, per token dq, dk, dv and dkeep. Without a policy
/// the keep input is all ones and ignored.
struct AttnBwd {
    isa: Isa,
    heads: usize,
    causal: bool,
    policy: bool,
}

impl Kernel for AttnOp {
    fn name(&self) -> &'static str {
        if self.policy {
            "adacred-attention-policy"
        } else {
            "adacred-attention"
        }
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let (qkv, keep) = match ins {
            [q] if !self.policy => (q, None),
            [q, k] if self.policy => (q, Some(k.v)),
            _ => bail!("{}: {} inputs", self.name(), ins.len()),
        };
        let sh = AttnShape::of_qkv(qkv.shape, self.heads, self.causal)?;
        if let Some(k) = keep
            && k.len() != sh.b * sh.n
        {
            bail!(
                "attention: policy has {} entries for {} × {} tokens",
                k.len(),
                sh.b,
                sh.n
            )
        }
        let y = attn_forward(self.isa, &sh, qkv.v, keep);
        Ok((y, Shape::from((sh.b, sh.n, sh.dim))))
    }

    fn backward(&self, g: Bwd<'_>) -> CResult<Grads> {
        let qkv = g.args[0];
        let (b, n, d3) = qkv.dims3()?;
        let ones;
        let keep = match g.args {
            [_, k] => *k,
            _ => {
                ones = Tensor::ones((b, n), DType::F32, qkv.device())?;
                &ones
            }
        };
        let bwd = AttnBwd {
            isa: self.isa,
            heads: self.heads,
            causal: self.causal,
            policy: self.policy,
        };
        let out = op::apply_no_bwd(bwd, &[qkv, keep, &g.dy.contiguous()?])?;
        let mut pieces = vec![(d3, qkv.shape())];
        if self.policy {
            pieces.push((1, keep.shape()));
        }
        op::unpack(&out, 2, &pieces)
    }
}

impl Kernel for AttnBwd {
    fn name(&self) -> &'static str {
        "adacred-attention-bwd"
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let [qkv, keep, dy] = inputs(ins, self.name())?;
        let sh = AttnShape::of_qkv(qkv.shape, self.heads, self.causal)?;
        if keep.v.len() != sh.b * sh.n || dy.v.len() != sh.b * sh.n * sh.dim {
            bail!(
                "attention bwd: policy {} / grad {} do not match qkv",
                keep.v.len(),
                dy.v.len()
            )
        }
        let keep = self.policy.then_some(keep.v);
        let out = attn_backward(self.isa, &sh, qkv.v, keep, dy.v);
        Ok((out, Shape::from((sh.b, sh.n, 3 * sh.dim + 1))))
    }
}

/// The cap on the exponent `s − max` of an entry that carries no weight (a pruned key), in
/// nats above the row max over the entries that do. Forward, such an entry is multiplied by 0,
/// so the cap only bounds the gradient a pruned key's keep weight receives,
/// `(dA − Σ dA·a)/den · exp(s − max)`: uncapped (or at 80, where exp stays finite) one key
/// scoring far above the kept ones sends ~10³⁵ into the credit and overflows f32 on the way to
/// the credit net's weights (a deterministic divergence of training). At 30 nats the factor is
/// at most e³⁰ ≈ 1.1·10¹³: finite through every sum, and the global gradient clip then bounds
/// the step.
pub const POLICY_EXP_CAP: f32 = 30.0;

/// Multi-head attention core over a fused projection `qkv` `[b, n, 3·dim]` (per token
/// `[q_heads…, k_heads…, v_heads…]`), returning `[b, n, dim]` with heads side by side: scores
/// q·k/√d_h, an optional causal mask, the DynamicViT policy softmax with key-keep `policy`
/// `[b, n]` (a pruned key is invisible to the others; every token still attends to itself, so
/// no row is empty), then the weighted sum of values. One op forward, one backward (gradients
/// for `qkv` and `policy`).
///
/// ```
/// use candle_core::{Device, Tensor};
/// // one token: it attends only to itself, so the output is its value vector
/// let qkv = Tensor::new(&[[[0.3f32, -1.0, 2.0, 0.5, 7.0, -3.0]]], &Device::Cpu).unwrap();
/// let y = adacred_kernels::attention(&qkv, 1, false, None).unwrap();
/// let y = y.flatten_all().unwrap().to_vec1::<f32>().unwrap();
/// assert!((y[0] - 7.0).abs() < 1e-5 && (y[1] + 3.0).abs() < 1e-5);
/// ```
///
/// # Errors
/// If the tensors are not f32 on the CPU or the shapes do not match.
pub fn attention(
    qkv: &Tensor,
    heads: usize,
    causal: bool,
    policy: Option<&Tensor>,
) -> candle_core::Result<Tensor> {
    let op = AttnOp {
        isa: Isa::current(),
        heads,
        causal,
        policy: policy.is_some(),
    };
    let qkv = qkv.contiguous()?;
    match policy {
        None => op::apply(op, &[&qkv]),
        Some(p) => op::apply(op, &[&qkv, &p.contiguous()?]),
    }
}
