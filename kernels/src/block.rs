//! A whole pre-LN transformer block as one op: `x₁ = x + Attn(LN₁(x))`,
//! `y = x₁ + MLP(LN₂(x₁))` (GPT-2 / minGPT layout), forward and backward built from the
//! slice-level kernels of the single fused ops.
//!
//! Why: composed of single ops, a block is nine autograd nodes, and candle accumulates every
//! gradient contribution into a fresh zero-filled buffer plus an add. At the spatial shapes
//! (7680 token rows × 64) that is ≈ 16 activation-sized buffers zeroed, read twice and written
//! once per block and step. Here the backward hands its intermediate gradients from kernel to
//! kernel, and only `dx`, the parameter gradients (one packed vector, split back by candle's
//! `cat` backward) and the keep-policy gradient leave the op. The residual adds ride on the
//! output projections (their rows start as `residual + bias`).
//!
//! Saved activations: [`block`] runs the forward up to the MLP's hidden layer first
//! ([`Saved`]), then builds the op with them; the op's forward adds the last projection, and
//! its backward reads the same `Arc<Saved>`. Nothing is stored after construction.

use crate::ELEM_CHUNK;
use crate::attention::{AttnShape, attn_backward, attn_forward};
use crate::dispatch::Isa;
use crate::gelu::{gelu_grad_vec, gelu_vec};
use crate::layer_norm::{layer_norm_bwd, layer_norm_fwd};
use crate::linear::{linear_bwd, linear_fwd};
use crate::op::{self, Bwd, CResult, Grads, In, Kernel};
use candle_core::{Shape, Tensor, bail};
use rayon::prelude::*;
use std::sync::Arc;

/// Layer-norm epsilon of the block's two layer norms (that of `adacred_model::LayerNorm`).
const EPS: f32 = 1e-5;

/// The parameters of one block, in the order they are packed for the op.
pub struct BlockWeights<'a> {
    /// LN₁ gain and offset `[D]`.
    pub ln1: (&'a Tensor, &'a Tensor),
    /// QKV projection `[D, 3D]`, `[3D]`.
    pub qkv: (&'a Tensor, &'a Tensor),
    /// Output projection `[D, D]`, `[D]`.
    pub proj: (&'a Tensor, &'a Tensor),
    /// LN₂ gain and offset `[D]`.
    pub ln2: (&'a Tensor, &'a Tensor),
    /// MLP input layer `[D, H]`, `[H]`.
    pub fc1: (&'a Tensor, &'a Tensor),
    /// MLP output layer `[H, D]`, `[D]`.
    pub fc2: (&'a Tensor, &'a Tensor),
}

impl BlockWeights<'_> {
    fn flat(&self) -> [&Tensor; 12] {
        [
            self.ln1.0,
            self.ln1.1,
            self.qkv.0,
            self.qkv.1,
            self.proj.0,
            self.proj.1,
            self.ln2.0,
            self.ln2.1,
            self.fc1.0,
            self.fc1.1,
            self.fc2.0,
            self.fc2.1,
        ]
    }
}

/// Sizes of the 12 packed parameters for width `d` and MLP width `h`.
fn sizes(d: usize, h: usize) -> [usize; 12] {
    [d, d, d * 3 * d, 3 * d, d * d, d, d, d, d * h, h, h * d, d]
}

/// The 12 parameter slices of the packed vector.
fn split(p: &[f32], d: usize, h: usize) -> CResult<[&[f32]; 12]> {
    let sz = sizes(d, h);
    if p.len() != sz.iter().sum::<usize>() {
        bail!(
            "block: {} packed parameters for width {d}, MLP {h}",
            p.len()
        )
    }
    let mut out: [&[f32]; 12] = [&[]; 12];
    let mut rest = p;
    for (o, &n) in out.iter_mut().zip(&sz) {
        let (a, b) = rest.split_at(n);
        *o = a;
        rest = b;
    }
    Ok(out)
}

/// What the op's forward and backward need of the forward stage (the block input and the
/// parameters come back as the op's inputs).
struct Saved {
    sh: AttnShape,
    xn1: Vec<f32>,
    qkv: Vec<f32>,
    att: Vec<f32>,
    x1: Vec<f32>,
    xn2: Vec<f32>,
    z: Vec<f32>,
    hid: Vec<f32>,
    keep: Option<Vec<f32>>,
}

impl Saved {
    /// The forward of the block up to the MLP's hidden layer `hid = GELU(fc1(LN₂(x₁)))`.
    fn forward(
        isa: Isa,
        sh: AttnShape,
        (d, h): (usize, usize),
        x: &[f32],
        p: &[f32],
        keep: Option<&[f32]>,
    ) -> CResult<Saved> {
        if keep.is_some_and(|k| k.len() != sh.b * sh.n) {
            bail!("block: policy does not have one entry per token")
        }
        if x.len() != sh.b * sh.n * d {
            bail!(
                "block: input of {} values for {} × {} × {d}",
                x.len(),
                sh.b,
                sh.n
            )
        }
        let [g1, b1, wq, bq, wp, bp, g2, b2, w1, c1, _, _] = split(p, d, h)?;
        let xn1 = layer_norm_fwd(isa, x, g1, b1, EPS)?;
        let qkv = linear_fwd(isa, &xn1, wq, bq, (d, 3 * d), None)?;
        let att = attn_forward(isa, &sh, &qkv, keep);
        let x1 = linear_fwd(isa, &att, wp, bp, (d, d), Some(x))?;
        let xn2 = layer_norm_fwd(isa, &x1, g2, b2, EPS)?;
        let z = linear_fwd(isa, &xn2, w1, c1, (d, h), None)?;
        let hid = gelu_vec(isa, &z);
        Ok(Saved {
            sh,
            xn1,
            qkv,
            att,
            x1,
            xn2,
            z,
            hid,
            keep: keep.map(<[f32]>::to_vec),
        })
    }
}

/// The block of (x, packed parameters) or (x, packed parameters, keep): `y = x₁ + fc2(hid)`
/// from the saved activations.
struct BlockOp {
    isa: Isa,
    d: usize,
    h: usize,
    saved: Arc<Saved>,
}

/// Of (x, packed parameters, dy): `[dx, dparams, dkeep]` packed flat.
struct BlockBwd {
    isa: Isa,
    d: usize,
    h: usize,
    saved: Arc<Saved>,
}

/// `a += b`, in parallel over fixed chunks.
fn add_into(a: &mut [f32], b: &[f32]) {
    a.par_chunks_mut(ELEM_CHUNK)
        .zip(b.par_chunks(ELEM_CHUNK))
        .for_each(|(ac, bc)| {
            for (x, &y) in ac.iter_mut().zip(bc) {
                *x += y;
            }
        });
}

impl Kernel for BlockOp {
    fn name(&self) -> &'static str {
        if self.saved.keep.is_some() {
            "adacred-block-policy"
        } else {
            "adacred-block"
        }
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let (x, p) = match ins {
            [x, p] | [x, p, _] => (x, p),
            _ => bail!("block: {} inputs", ins.len()),
        };
        let (d, h) = (self.d, self.h);
        let [.., w2, c2] = split(p.v, d, h)?;
        let s = &*self.saved;
        if x.v.len() != s.x1.len() {
            bail!("block: input of {} values, saved {}", x.v.len(), s.x1.len())
        }
        let y = linear_fwd(self.isa, &s.hid, w2, c2, (h, d), Some(&s.x1))?;
        Ok((y, x.shape.clone()))
    }

    fn backward(&self, g: Bwd<'_>) -> CResult<Grads> {
        let bwd = BlockBwd {
            isa: self.isa,
            d: self.d,
            h: self.h,
            saved: Arc::clone(&self.saved),
        };
        let (x, p) = (g.args[0], g.args[1]);
        let out = op::apply_no_bwd(bwd, &[x, p, &g.dy.contiguous()?])?;
        // dx, dparams, and dkeep if the op has a policy input
        let pieces: Vec<_> = g.args.iter().map(|t| (t.elem_count(), t.shape())).collect();
        op::unpack(&out, 0, &pieces)
    }
}

impl Kernel for BlockBwd {
    fn name(&self) -> &'static str {
        "adacred-block-bwd"
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let [x, p, dy] = op::inputs(ins, self.name())?;
        let (x, p, dy) = (x.v, p.v, dy.v);
        let (isa, d, h) = (self.isa, self.d, self.h);
        let st = &*self.saved;
        let sh = st.sh;
        let rows = sh.b * sh.n;
        if dy.len() != x.len() || x.len() != rows * d {
            bail!("block bwd: grad {} for input {}", dy.len(), x.len())
        }
        let [g1, _, wq, _, wp, _, g2, _, w1, _, w2, _] = split(p, d, h)?;
        // MLP: y = x₁ + fc2(GELU(fc1(LN₂(x₁))))
        let gf2 = linear_bwd(isa, &st.hid, w2, dy, d, (h, d))?; // [dhid, dW2, db2]
        let dz = gelu_grad_vec(isa, &st.z, &gf2[..rows * h])?;
        let gf1 = linear_bwd(isa, &st.xn2, w1, &dz, h, (d, h))?; // [dxn2, dW1, db1]
        let mut gl2 = layer_norm_bwd(isa, &st.x1, g2, &gf1[..rows * d], EPS)?; // [dx₁, dg2, db2]
        add_into(&mut gl2[..rows * d], dy);
        let dx1 = &gl2[..rows * d];
        // attention: x₁ = x + proj(Attn(qkv(LN₁(x))))
        let gp = linear_bwd(isa, &st.att, wp, dx1, d, (d, d))?; // [datt, dWp, dbp]
        let ga = attn_backward(isa, &sh, &st.qkv, st.keep.as_deref(), &gp[..rows * d]);
        let gq = linear_bwd(isa, &st.xn1, wq, &ga, 3 * d + 1, (d, 3 * d))?; // [dxn1, dWq, dbq]
        let mut gl1 = layer_norm_bwd(isa, x, g1, &gq[..rows * d], EPS)?; // [dx, dg1, db1]
        add_into(&mut gl1[..rows * d], dx1);
        // packed [dx, dparams (in packing order), dkeep]
        let np = p.len();
        let nk = if st.keep.is_some() { rows } else { 0 };
        let mut out = Vec::with_capacity(rows * d + np + nk);
        out.extend_from_slice(&gl1[..rows * d]);
        out.extend_from_slice(&gl1[rows * d..]); // dg1, db1
        out.extend_from_slice(&gq[rows * d..]); // dWq, dbq
        out.extend_from_slice(&gp[rows * d..]); // dWp, dbp
        out.extend_from_slice(&gl2[rows * d..]); // dg2, db2
        out.extend_from_slice(&gf1[rows * d..]); // dW1, db1
        out.extend_from_slice(&gf2[rows * h..]); // dW2, db2
        if st.keep.is_some() {
            out.extend(ga.chunks_exact(3 * d + 1).map(|t| t[3 * d]));
        }
        if out.len() != rows * d + np + nk {
            bail!(
                "block bwd: {} gradients packed, expected {}",
                out.len(),
                rows * d + np + nk
            )
        }
        let len = out.len();
        Ok((out, Shape::from(len)))
    }
}

/// One pre-LN transformer block on `x` `[b, n, D]` as a single fused op, forward and backward
/// (gradients for `x`, every weight and the key-keep `policy` `[b, n]`): the same math as the
/// block composed of [`crate::layer_norm`], [`crate::linear`], [`crate::attention`] and
/// [`crate::linear_gelu`], with the residual adds folded into the output projections.
///
/// # Errors
/// If the tensors are not f32 on the CPU or the shapes do not match.
pub fn block(
    x: &Tensor,
    w: &BlockWeights<'_>,
    heads: usize,
    causal: bool,
    policy: Option<&Tensor>,
) -> candle_core::Result<Tensor> {
    let isa = Isa::current();
    let d = w.ln1.0.elem_count();
    let h = w.fc1.1.elem_count();
    let flat = w.flat();
    let want = sizes(d, h);
    for (i, (t, &n)) in flat.iter().zip(&want).enumerate() {
        if t.elem_count() != n {
            bail!(
                "block: parameter {i} has {} entries, expected {n}",
                t.elem_count()
            )
        }
    }
    let parts = flat
        .iter()
        .map(|t| t.flatten_all())
        .collect::<candle_core::Result<Vec<_>>>()?;
    let packed = Tensor::cat(&parts, 0)?;
    let x = x.contiguous()?;
    let (b, n, dx) = x.dims3()?;
    if dx != d || heads == 0 || !d.is_multiple_of(heads) {
        bail!("block: input width {dx}, expected {d} with {heads} heads")
    }
    let sh = AttnShape {
        b,
        n,
        dim: d,
        heads,
        causal,
    };
    let keep = policy.map(Tensor::contiguous).transpose()?;
    let mut args = vec![&x, &packed];
    args.extend(keep.as_ref());
    let saved = op::with_f32s(&args, "block", |s| {
        Saved::forward(isa, sh, (d, h), s[0], s[1], s.get(2).copied())
    })?;
    let op = BlockOp {
        isa,
        d,
        h,
        saved: Arc::new(saved),
    };
    op::apply(op, &args)
}
