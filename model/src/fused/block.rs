//! A whole pre-LN transformer block as one op: `x₁ = x + Attn(LN₁(x))`,
//! `y = x₁ + MLP(LN₂(x₁))` (GPT-2 / minGPT layout, [`crate::attention::Block`]), forward and
//! backward built from the slice-level kernels of the single fused ops.
//!
//! Why: composed of single ops, a block is nine autograd nodes, and candle accumulates every
//! gradient contribution into a fresh zero-filled buffer plus an add. At the spatial shapes
//! (7680 token rows × 64) that is ≈ 16 activation-sized buffers zeroed, read twice and written
//! once per block and step. Here the backward hands its intermediate gradients from kernel to
//! kernel, and only `dx`, the parameter gradients (one packed vector, split back by candle's
//! `cat` backward) and the keep-policy gradient leave the op. The residual adds ride on the
//! output projections (their rows start as `residual + bias`).

use super::kernels::AttnShape;
use super::{
    CResult, ELEM_CHUNK, attn_backward, attn_forward, f32_slice, gelu_all, gelu_grad,
    layer_norm_bwd, layer_norm_fwd, linear_bwd, linear_fwd,
};
use candle_core::{CpuStorage, CustomOp2, CustomOp3, Layout, Shape, Tensor, bail};
use rayon::prelude::*;
use std::sync::{Arc, Mutex};

/// Layer-norm epsilon of [`crate::nn::LayerNorm`].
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

/// What the backward pass needs of the forward (the block input comes back as an argument).
struct Stash {
    xn1: Vec<f32>,
    qkv: Vec<f32>,
    att: Vec<f32>,
    x1: Vec<f32>,
    xn2: Vec<f32>,
    z: Vec<f32>,
    hid: Vec<f32>,
    keep: Option<Vec<f32>>,
}

struct BlockOp {
    heads: usize,
    causal: bool,
    d: usize,
    h: usize,
    stash: Mutex<Option<Arc<Stash>>>,
}

struct BlockBwd {
    heads: usize,
    causal: bool,
    d: usize,
    h: usize,
    stash: Arc<Stash>,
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

impl BlockOp {
    fn shape(&self, l: &Layout) -> CResult<AttnShape> {
        let (b, n, d) = l.shape().dims3()?;
        if d != self.d || self.heads == 0 || !d.is_multiple_of(self.heads) {
            bail!(
                "block: input width {d}, expected {} with {} heads",
                self.d,
                self.heads
            )
        }
        Ok(AttnShape {
            b,
            n,
            dim: d,
            heads: self.heads,
            causal: self.causal,
        })
    }

    fn run(&self, x: &[f32], l: &Layout, p: &[f32], keep: Option<&[f32]>) -> CResult<CpuStorage> {
        let sh = self.shape(l)?;
        let (d, h) = (self.d, self.h);
        if keep.is_some_and(|k| k.len() != sh.b * sh.n) {
            bail!("block: policy does not have one entry per token")
        }
        let [g1, b1, wq, bq, wp, bp, g2, b2, w1, c1, w2, c2] = split(p, d, h)?;
        let xn1 = layer_norm_fwd(x, g1, b1, EPS)?;
        let qkv = linear_fwd(&xn1, wq, bq, d, 3 * d, None)?;
        let att = attn_forward(&sh, &qkv, keep);
        let x1 = linear_fwd(&att, wp, bp, d, d, Some(x))?;
        let xn2 = layer_norm_fwd(&x1, g2, b2, EPS)?;
        let z = linear_fwd(&xn2, w1, c1, d, h, None)?;
        let hid = gelu_all(&z);
        let y = linear_fwd(&hid, w2, c2, h, d, Some(&x1))?;
        if let Ok(mut s) = self.stash.lock() {
            *s = Some(Arc::new(Stash {
                xn1,
                qkv,
                att,
                x1,
                xn2,
                z,
                hid,
                keep: keep.map(<[f32]>::to_vec),
            }));
        }
        Ok(CpuStorage::F32(y))
    }

    /// `[dx, dparams, dkeep]` from the backward op, split and shaped as the inputs.
    fn grads(
        &self,
        x: &Tensor,
        p: &Tensor,
        keep: Option<&Tensor>,
        dy: &Tensor,
    ) -> CResult<(Tensor, Tensor, Option<Tensor>)> {
        let Some(stash) = self.stash.lock().ok().and_then(|s| s.clone()) else {
            bail!("block: the forward intermediates are missing")
        };
        let bwd = BlockBwd {
            heads: self.heads,
            causal: self.causal,
            d: self.d,
            h: self.h,
            stash,
        };
        let out = x.apply_op3_no_bwd(p, &dy.contiguous()?, &bwd)?;
        let (nx, np) = (x.elem_count(), p.elem_count());
        let dx = out.narrow(0, 0, nx)?.reshape(x.shape())?;
        let dp = out.narrow(0, nx, np)?;
        let dk = match keep {
            Some(k) => Some(out.narrow(0, nx + np, k.elem_count())?.reshape(k.shape())?),
            None => None,
        };
        Ok((dx, dp, dk))
    }
}

impl CustomOp2 for BlockOp {
    fn name(&self) -> &'static str {
        "adacred-block"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> CResult<(CpuStorage, Shape)> {
        let x = f32_slice(s1, l1, "block")?;
        let p = f32_slice(s2, l2, "block parameters")?;
        Ok((self.run(x, l1, p, None)?, l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        p: &Tensor,
        _res: &Tensor,
        dy: &Tensor,
    ) -> CResult<(Option<Tensor>, Option<Tensor>)> {
        let (dx, dp, _) = self.grads(x, p, None, dy)?;
        Ok((Some(dx), Some(dp)))
    }
}

impl CustomOp3 for BlockOp {
    fn name(&self) -> &'static str {
        "adacred-block-policy"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> CResult<(CpuStorage, Shape)> {
        let x = f32_slice(s1, l1, "block")?;
        let p = f32_slice(s2, l2, "block parameters")?;
        let k = f32_slice(s3, l3, "block policy")?;
        Ok((self.run(x, l1, p, Some(k))?, l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        p: &Tensor,
        keep: &Tensor,
        _res: &Tensor,
        dy: &Tensor,
    ) -> CResult<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (dx, dp, dk) = self.grads(x, p, Some(keep), dy)?;
        Ok((Some(dx), Some(dp), dk))
    }
}

impl CustomOp3 for BlockBwd {
    fn name(&self) -> &'static str {
        "adacred-block-bwd"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> CResult<(CpuStorage, Shape)> {
        let x = f32_slice(s1, l1, "block bwd")?;
        let p = f32_slice(s2, l2, "block bwd")?;
        let dy = f32_slice(s3, l3, "block bwd")?;
        let (d, h) = (self.d, self.h);
        let (b, n, _) = l1.shape().dims3()?;
        let rows = b * n;
        if dy.len() != x.len() || x.len() != rows * d {
            bail!("block bwd: grad {} for input {}", dy.len(), x.len())
        }
        let sh = AttnShape {
            b,
            n,
            dim: d,
            heads: self.heads,
            causal: self.causal,
        };
        let st = &*self.stash;
        let [g1, _, wq, _, wp, _, g2, _, w1, _, w2, _] = split(p, d, h)?;
        // MLP: y = x₁ + fc2(GELU(fc1(LN₂(x₁))))
        let gf2 = linear_bwd(&st.hid, w2, dy, d, h, d)?; // [dhid, dW2, db2]
        let dz = gelu_grad(&st.z, &gf2[..rows * h])?;
        let gf1 = linear_bwd(&st.xn2, w1, &dz, h, d, h)?; // [dxn2, dW1, db1]
        let mut gl2 = layer_norm_bwd(&st.x1, g2, &gf1[..rows * d], EPS)?; // [dx₁, dg2, db2]
        add_into(&mut gl2[..rows * d], dy);
        let dx1 = &gl2[..rows * d];
        // attention: x₁ = x + proj(Attn(qkv(LN₁(x))))
        let gp = linear_bwd(&st.att, wp, dx1, d, d, d)?; // [datt, dWp, dbp]
        let ga = attn_backward(&sh, &st.qkv, st.keep.as_deref(), &gp[..rows * d]);
        let gq = linear_bwd(&st.xn1, wq, &ga, 3 * d + 1, d, 3 * d)?; // [dxn1, dWq, dbq]
        let mut gl1 = layer_norm_bwd(x, g1, &gq[..rows * d], EPS)?; // [dx, dg1, db1]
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
        Ok((CpuStorage::F32(out), Shape::from(len)))
    }
}

/// One pre-LN transformer block on `x` `[b, n, D]` as a single fused op, forward and backward
/// (gradients for `x`, every weight and the key-keep `policy` `[b, n]`): the same math as the
/// block composed of [`super::layer_norm`], [`super::linear`], [`super::attention`] and
/// [`super::linear_gelu`], with the residual adds folded into the output projections.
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
    let op = BlockOp {
        heads,
        causal,
        d,
        h,
        stash: Mutex::new(None),
    };
    let x = x.contiguous()?;
    match policy {
        None => x.apply_op2(&packed, op),
        Some(k) => x.apply_op3(&packed, &k.contiguous()?, op),
    }
}
