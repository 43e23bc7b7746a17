//! Fused CPU kernels with their own backward pass, as candle custom ops: the linear layer (and
//! linear + GELU-erf), layer norm, GELU-erf, the whole multi-head attention core (QKᵀ,
//! DynamicViT policy softmax, ·V), a whole transformer block built from those ([`block`]),
//! token scaling for pooling, and an inference-only token gather/scatter.
//!
//! Why: candle's CPU backend runs every elementwise op as its own pass with a fresh buffer, and
//! its autograd builds the backward of a composed op out of many more, each gradient
//! contribution costing a zero-filled buffer plus an add (layer norm ≈ 10 ops forward, ≈ 25
//! backward; the policy softmax ≈ 15 forward over `[B, h, n, n]`; the per-head matmuls are
//! thousands of 12 × 16 gemm calls). Each kernel here is one op forward and one backward,
//! parallel over fixed blocks of rows (rayon) with partial sums reduced in block order, so
//! results are bit-identical for any thread count. The inner loops live in `kernels.rs`,
//! compiled for AVX-512 / AVX2 + FMA / baseline with runtime dispatch.
//!
//! The math is exactly that of the composed reference ops (`candle_nn::ops::layer_norm_slow`,
//! `Tensor::gelu_erf` (here with a < 5e-7 erf), [`crate::attention::attention_composed`],
//! matmul + bias, `broadcast_mul`); `model/tests/fused.rs` checks values and every input's
//! gradient against them. The kernels serve f32 tensors on the CPU ([`fusable`]); every other
//! device runs the composed ops (DESIGN §6: only ops that record a backward pass).

use candle_core::{
    CpuStorage, CustomOp1, CustomOp2, CustomOp3, DType, Layout, Shape, Tensor, bail,
};
use rayon::prelude::*;
use std::sync::{Arc, Mutex};

mod block;
mod kernels;
pub use block::{BlockWeights, block};
use kernels::AttnShape;

type CResult<T> = candle_core::Result<T>;

/// Rows per parallel work item (fixed, so the reduction order never depends on threads).
const ROW_CHUNK: usize = 64;
/// Elements per parallel work item of the elementwise kernels.
const ELEM_CHUNK: usize = 16 * 1024;

/// Runs `f` on a worker thread of the current rayon pool (inline if already on one).
///
/// A parallel loop started from a thread outside the pool is injected into it while the caller
/// sleeps until it is done: two thread hand-offs for every fused op. Running a whole forward
/// pass or training step on a worker makes each op's parallel loop an in-pool fork instead
/// (at 2 threads: inference 56–62 → 38–40 ms per batch in `step_timing`).
///
/// With the default `mimalloc` feature it also tells the allocator, once, to keep freed pages
/// (see `alloc.rs`): otherwise every step's buffers come back page-faulted and kernel-zeroed.
pub fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    #[cfg(feature = "mimalloc")]
    crate::alloc::keep_freed_pages();
    if rayon::current_thread_index().is_some() {
        return f();
    }
    rayon::join(f, || ()).0
}

/// Whether the fused kernels serve `t`: f32 on the CPU.
pub fn fusable(t: &Tensor) -> bool {
    t.device().is_cpu() && t.dtype() == DType::F32
}

fn f32_slice<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> CResult<&'a [f32]> {
    let CpuStorage::F32(v) = s else {
        bail!("{what}: the fused kernel takes f32 tensors")
    };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => bail!("{what}: the fused kernel takes contiguous tensors"),
    }
}

// ---------------------------------------------------------------------------------------------
// GELU-erf
// ---------------------------------------------------------------------------------------------

struct Gelu;
struct GeluBwd;

/// dy · GELU'(z) elementwise, in parallel.
fn gelu_grad(z: &[f32], dy: &[f32]) -> CResult<Vec<f32>> {
    if z.len() != dy.len() {
        bail!("gelu bwd: {} values vs {} gradients", z.len(), dy.len())
    }
    Ok(kernels::gelu_grad_vec(z, dy, ELEM_CHUNK))
}

/// GELU of every element, in parallel.
fn gelu_all(z: &[f32]) -> Vec<f32> {
    kernels::gelu_vec(z, ELEM_CHUNK)
}

impl CustomOp1 for Gelu {
    fn name(&self) -> &'static str {
        "adacred-gelu-erf"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> CResult<(CpuStorage, Shape)> {
        let y = gelu_all(f32_slice(s, l, "gelu")?);
        Ok((CpuStorage::F32(y), l.shape().clone()))
    }

    fn bwd(&self, x: &Tensor, _res: &Tensor, dy: &Tensor) -> CResult<Option<Tensor>> {
        let dx = x
            .contiguous()?
            .apply_op2_no_bwd(&dy.contiguous()?, &GeluBwd)?;
        Ok(Some(dx))
    }
}

impl CustomOp2 for GeluBwd {
    fn name(&self) -> &'static str {
        "adacred-gelu-erf-bwd"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> CResult<(CpuStorage, Shape)> {
        let dx = gelu_grad(
            f32_slice(s1, l1, "gelu bwd")?,
            f32_slice(s2, l2, "gelu bwd")?,
        )?;
        Ok((CpuStorage::F32(dx), l1.shape().clone()))
    }
}

/// GELU with the exact (erf) form, 0.5·x·(1 + erf(x/√2)), as one fused op forward and backward.
///
/// # Errors
/// If `x` is not f32 on the CPU.
pub fn gelu_erf(x: &Tensor) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op1(Gelu)
}

// ---------------------------------------------------------------------------------------------
// layer norm
// ---------------------------------------------------------------------------------------------

struct LayerNormOp {
    eps: f32,
}
struct LayerNormBwd {
    eps: f32,
}

/// Layer norm of rows of width `g.len()`, in parallel.
fn layer_norm_fwd(x: &[f32], g: &[f32], b: &[f32], eps: f32) -> CResult<Vec<f32>> {
    let d = g.len();
    if d == 0 || b.len() != d || !x.len().is_multiple_of(d) {
        bail!(
            "layer norm: gain {d}, offset {}, input {}",
            b.len(),
            x.len()
        )
    }
    Ok(kernels::layer_norm_vec(x, g, b, eps, ROW_CHUNK))
}

/// Layer-norm backward: `[dx (rows·d), dg (d), db (d)]`, the parameter sums over fixed row
/// blocks added in block order.
fn layer_norm_bwd(x: &[f32], g: &[f32], dy: &[f32], eps: f32) -> CResult<Vec<f32>> {
    let d = g.len();
    if d == 0 || !x.len().is_multiple_of(d) || dy.len() != x.len() {
        bail!(
            "layer norm bwd: gain {d}, input {}, grad {}",
            x.len(),
            dy.len()
        )
    }
    let rows = x.len() / d;
    let mut out = vec![0f32; (rows + 2) * d];
    let (dx, tail) = out.split_at_mut(rows * d);
    // per chunk: dx rows, and partial (dg, db)
    let partials: Vec<Vec<f32>> = dx
        .par_chunks_mut(d * ROW_CHUNK)
        .zip(
            x.par_chunks(d * ROW_CHUNK)
                .zip(dy.par_chunks(d * ROW_CHUNK)),
        )
        .map(|(dxc, (xc, gc))| {
            let mut part = vec![0f32; 2 * d];
            kernels::layer_norm_bwd_rows(xc, gc, g, eps, dxc, &mut part);
            part
        })
        .collect();
    for part in &partials {
        for (t, p) in tail.iter_mut().zip(part) {
            *t += p;
        }
    }
    Ok(out)
}

impl CustomOp3 for LayerNormOp {
    fn name(&self) -> &'static str {
        "adacred-layer-norm"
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
        let x = f32_slice(s1, l1, "layer norm")?;
        let g = f32_slice(s2, l2, "layer norm")?;
        let b = f32_slice(s3, l3, "layer norm")?;
        let y = layer_norm_fwd(x, g, b, self.eps)?;
        Ok((CpuStorage::F32(y), l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        g: &Tensor,
        _b: &Tensor,
        _res: &Tensor,
        dy: &Tensor,
    ) -> CResult<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let d = g.elem_count();
        let rows = x.elem_count() / d;
        let out = x.contiguous()?.apply_op3_no_bwd(
            &g.contiguous()?,
            &dy.contiguous()?,
            &LayerNormBwd { eps: self.eps },
        )?; // [rows + 2, d]: dx, then dg, then db
        let dx = out.narrow(0, 0, rows)?.reshape(x.shape())?;
        let dg = out.narrow(0, rows, 1)?.reshape(g.shape())?;
        let db = out.narrow(0, rows + 1, 1)?.reshape(g.shape())?;
        Ok((Some(dx), Some(dg), Some(db)))
    }
}

impl CustomOp3 for LayerNormBwd {
    fn name(&self) -> &'static str {
        "adacred-layer-norm-bwd"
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
        let x = f32_slice(s1, l1, "layer norm bwd")?;
        let g = f32_slice(s2, l2, "layer norm bwd")?;
        let dy = f32_slice(s3, l3, "layer norm bwd")?;
        let out = layer_norm_bwd(x, g, dy, self.eps)?;
        let d = g.len();
        let rows = x.len() / d;
        Ok((CpuStorage::F32(out), Shape::from((rows + 2, d))))
    }
}

/// Layer norm over the last dimension, `(x − mean)/√(var + eps)·g + b` (biased variance, as
/// PyTorch), as one fused op forward and backward (gradients for `x`, `g` and `b`).
///
/// # Errors
/// If the tensors are not f32 on the CPU or `g`/`b` do not match the last dimension.
pub fn layer_norm(x: &Tensor, g: &Tensor, b: &Tensor, eps: f64) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op3(
        &g.contiguous()?,
        &b.contiguous()?,
        LayerNormOp { eps: eps as f32 },
    )
}

// ---------------------------------------------------------------------------------------------
// linear layer
// ---------------------------------------------------------------------------------------------

/// `x W + b`, optionally followed by GELU; with GELU the pre-activations are kept for the
/// backward pass (what the separate GELU node would have kept).
struct LinearOp {
    gelu: bool,
    pre: Mutex<Option<Arc<Vec<f32>>>>,
}

/// (rows, in, out) of `x` `[.., in]` times `w` `[in, out]`.
fn linear_dims(xl: &Layout, wl: &Layout) -> CResult<(usize, usize, usize)> {
    let (inp, out) = wl.shape().dims2()?;
    let n = xl.shape().elem_count();
    if xl.shape().dims().last() != Some(&inp) {
        bail!("linear: input {:?} does not end in {inp}", xl.shape())
    }
    Ok((n / inp.max(1), inp, out))
}

/// Rows per parallel gemm block (forward and dx). Fine enough to balance 2 threads on the pruned
/// inference shapes (640 × 8 token rows: 20 blocks; at 1024 rows it was 5, and 2 threads ran
/// 3 + 2); results do not depend on it (each output entry sums its products in one fixed order).
const GEMM_ROWS: usize = 256;
/// Rows per partial sum of the weight gradient xᵀ·dz.
const WGRAD_ROWS: usize = 1024;

/// `x W + b` (+ `residual`) for row-major `x` `[rows, inp]`, `w` `[inp, out]`: one gemm per
/// fixed block of rows, bias and residual added by the kernel ([`kernels::linear_rows`]), so
/// the output is written once (no zero fill by the allocator).
fn linear_fwd(
    x: &[f32],
    w: &[f32],
    b: &[f32],
    inp: usize,
    out: usize,
    residual: Option<&[f32]>,
) -> CResult<Vec<f32>> {
    if b.len() != out
        || inp == 0
        || out == 0
        || w.len() != inp * out
        || !x.len().is_multiple_of(inp)
    {
        bail!(
            "linear: bias {}, weight {} for {inp} → {out}, input {}",
            b.len(),
            w.len(),
            x.len()
        )
    }
    let rows = x.len() / inp;
    if residual.is_some_and(|r| r.len() != rows * out) {
        bail!("linear: residual for {rows} × {out} has the wrong length")
    }
    Ok(kernels::linear_rows(x, w, b, residual, inp, out, GEMM_ROWS))
}

/// Linear backward for `dz` `[rows, out]` with row stride `ldz` ≥ `out` (a column block of a
/// wider gradient): `[dx (rows·inp), dW (inp·out), db (out)]`, dW and db as partial sums over
/// fixed blocks of rows added in block order.
fn linear_bwd(
    x: &[f32],
    w: &[f32],
    dz: &[f32],
    ldz: usize,
    inp: usize,
    out: usize,
) -> CResult<Vec<f32>> {
    let rows = x.len() / inp.max(1);
    if inp == 0 || out == 0 || ldz < out || w.len() != inp * out || dz.len() != rows * ldz {
        bail!(
            "linear bwd: grad {} (stride {ldz}) for {rows} × {out}, weight {}",
            dz.len(),
            w.len()
        )
    }
    let mut packed = vec![0f32; rows * inp + inp * out + out];
    let (dx, rest) = packed.split_at_mut(rows * inp);
    let (dw, db) = rest.split_at_mut(inp * out);
    fn dz_rows(data: &[f32], r: usize, out: usize, ldz: usize) -> kernels::Mat<'_> {
        kernels::Mat {
            data,
            rows: r,
            cols: out,
            rs: ldz,
            cs: 1,
        }
    }
    // dx = dz Wᵀ. Wᵀ is transposed once here: the gemm copies its right operand into
    // contiguous panels for every block of rows, which for a strided Wᵀ was one scalar load per
    // weight and block
    let w_t: Vec<f32> = (0..out)
        .flat_map(|o| w.iter().skip(o).step_by(out).copied())
        .collect();
    let wt = kernels::Mat {
        data: &w_t,
        rows: out,
        cols: inp,
        rs: inp,
        cs: 1,
    };
    dx.par_chunks_mut(inp * GEMM_ROWS)
        .zip(dz.par_chunks(ldz * GEMM_ROWS))
        .for_each(|(dxc, dzc)| {
            let r = dzc.len() / ldz;
            kernels::gemm_into(dxc, dz_rows(dzc, r, out, ldz), wt, false);
        });
    // dW and db: partial sums over fixed blocks of rows, added in block order
    let partials: Vec<Vec<f32>> = x
        .par_chunks(inp * WGRAD_ROWS)
        .zip(dz.par_chunks(ldz * WGRAD_ROWS))
        .map(|(xc, dzc)| {
            let r = xc.len() / inp;
            let mut part = vec![0f32; inp * out + out];
            let (pw, pb) = part.split_at_mut(inp * out);
            let xt = kernels::Mat {
                data: xc,
                rows: inp,
                cols: r,
                rs: 1,
                cs: inp,
            };
            kernels::gemm_into(pw, xt, dz_rows(dzc, r, out, ldz), false);
            for row in dzc.chunks(ldz) {
                for (a, &v) in pb.iter_mut().zip(&row[..out]) {
                    *a += v;
                }
            }
            part
        })
        .collect();
    for part in &partials {
        for (a, &v) in dw.iter_mut().chain(db.iter_mut()).zip(part) {
            *a += v;
        }
    }
    Ok(packed)
}

impl CustomOp3 for LinearOp {
    fn name(&self) -> &'static str {
        if self.gelu {
            "adacred-linear-gelu"
        } else {
            "adacred-linear"
        }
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
        let (_, inp, out) = linear_dims(l1, l2)?;
        let x = f32_slice(s1, l1, "linear")?;
        let w = f32_slice(s2, l2, "linear weight")?;
        let b = f32_slice(s3, l3, "linear bias")?;
        let mut y = linear_fwd(x, w, b, inp, out, None)?;
        if self.gelu {
            let h = gelu_all(&y);
            if let Ok(mut pre) = self.pre.lock() {
                *pre = Some(Arc::new(y));
            }
            y = h;
        }
        let mut dims = l1.shape().dims().to_vec();
        if let Some(last) = dims.last_mut() {
            *last = out;
        }
        Ok((CpuStorage::F32(y), Shape::from(dims)))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        b: &Tensor,
        _res: &Tensor,
        dy: &Tensor,
    ) -> CResult<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (inp, out) = w.dims2()?;
        let rows = x.elem_count() / inp.max(1);
        let pre = if self.gelu {
            match self.pre.lock().ok().and_then(|p| p.clone()) {
                Some(z) => Some(z),
                None => bail!("linear + gelu: the forward pre-activations are missing"),
            }
        } else {
            None
        };
        // packed [dx (rows·in), dW (in·out), db (out)]
        let packed = x.contiguous()?.apply_op3_no_bwd(
            &w.contiguous()?,
            &dy.contiguous()?,
            &LinearBwd { pre },
        )?;
        let dx = packed.narrow(0, 0, rows * inp)?.reshape(x.shape())?;
        let dw = packed
            .narrow(0, rows * inp, inp * out)?
            .reshape((inp, out))?;
        let db = packed
            .narrow(0, rows * inp + inp * out, out)?
            .reshape(b.shape())?;
        Ok((Some(dx), Some(dw), Some(db)))
    }
}

/// Backward of [`LinearOp`]: dz = dy (· GELU'(z) with kept pre-activations), dx = dz Wᵀ,
/// dW = xᵀ dz, db = Σ_rows dz.
struct LinearBwd {
    pre: Option<Arc<Vec<f32>>>,
}

impl CustomOp3 for LinearBwd {
    fn name(&self) -> &'static str {
        "adacred-linear-bwd"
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
        let (rows, inp, out) = linear_dims(l1, l2)?;
        let x = f32_slice(s1, l1, "linear bwd")?;
        let w = f32_slice(s2, l2, "linear bwd")?;
        let dy = f32_slice(s3, l3, "linear bwd")?;
        if dy.len() != rows * out || inp == 0 || out == 0 {
            bail!("linear bwd: grad {} for {rows} × {out}", dy.len())
        }
        let dz_owned;
        let dz: &[f32] = match &self.pre {
            Some(z) => {
                dz_owned = gelu_grad(z, dy)?;
                &dz_owned
            }
            None => dy,
        };
        let packed = linear_bwd(x, w, dz, out, inp, out)?;
        let n = packed.len();
        Ok((CpuStorage::F32(packed), Shape::from(n)))
    }
}

/// `x W + b` over the last dimension of `x` `[.., in]` (`W` `[in, out]`, `b` `[out]`) as one op:
/// one gemm over all leading dimensions with the bias added in place; backward: `dy Wᵀ`,
/// `xᵀ dy` and the column sums of `dy`.
///
/// # Errors
/// If the tensors are not f32 on the CPU or the shapes do not match.
pub fn linear(x: &Tensor, w: &Tensor, b: &Tensor) -> candle_core::Result<Tensor> {
    linear_op(x, w, b, false)
}

/// `GELU(x W + b)` as one op (see [`linear`] and [`gelu_erf`]): the pre-activations are kept
/// for the backward pass instead of a separate GELU node and its gradient buffers.
///
/// # Errors
/// If the tensors are not f32 on the CPU or the shapes do not match.
pub fn linear_gelu(x: &Tensor, w: &Tensor, b: &Tensor) -> candle_core::Result<Tensor> {
    linear_op(x, w, b, true)
}

fn linear_op(x: &Tensor, w: &Tensor, b: &Tensor, gelu: bool) -> candle_core::Result<Tensor> {
    let op = LinearOp {
        gelu,
        pre: Mutex::new(None),
    };
    x.contiguous()?
        .apply_op3(&w.contiguous()?, &b.contiguous()?, op)
}

// ---------------------------------------------------------------------------------------------
// token scaling
// ---------------------------------------------------------------------------------------------

struct ScaleTokens;
struct ScaleTokensBwd;

/// (tokens, width) of `x` `[.., T, D]` scaled by `m` `[.., T]`.
fn scale_dims(xl: &Layout, ml: &Layout) -> CResult<(usize, usize)> {
    let t = ml.shape().elem_count();
    let n = xl.shape().elem_count();
    if t == 0 || !n.is_multiple_of(t) || xl.shape().rank() != ml.shape().rank() + 1 {
        bail!("scale tokens: {:?} by {:?}", xl.shape(), ml.shape())
    }
    Ok((t, n / t))
}

impl CustomOp2 for ScaleTokens {
    fn name(&self) -> &'static str {
        "adacred-scale-tokens"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> CResult<(CpuStorage, Shape)> {
        let (_, d) = scale_dims(l1, l2)?;
        let x = f32_slice(s1, l1, "scale tokens")?;
        let m = f32_slice(s2, l2, "scale tokens")?;
        let mut y = vec![0f32; x.len()];
        y.par_chunks_mut(d * ROW_CHUNK)
            .zip(x.par_chunks(d * ROW_CHUNK).zip(m.par_chunks(ROW_CHUNK)))
            .for_each(|(yc, (xc, mc))| {
                for ((yr, xr), &mm) in yc.chunks_mut(d).zip(xc.chunks(d)).zip(mc) {
                    for (o, &v) in yr.iter_mut().zip(xr) {
                        *o = v * mm;
                    }
                }
            });
        Ok((CpuStorage::F32(y), l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        m: &Tensor,
        _res: &Tensor,
        dy: &Tensor,
    ) -> CResult<(Option<Tensor>, Option<Tensor>)> {
        let t = m.elem_count();
        let d = x.elem_count() / t.max(1);
        // [t, d + 1]: per token dx (d values) and dm (1)
        let out = x.contiguous()?.apply_op3_no_bwd(
            &m.contiguous()?,
            &dy.contiguous()?,
            &ScaleTokensBwd,
        )?;
        let dx = out.narrow(1, 0, d)?.reshape(x.shape())?;
        let dm = out.narrow(1, d, 1)?.reshape(m.shape())?;
        Ok((Some(dx), Some(dm)))
    }
}

impl CustomOp3 for ScaleTokensBwd {
    fn name(&self) -> &'static str {
        "adacred-scale-tokens-bwd"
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
        let (t, d) = scale_dims(l1, l2)?;
        let x = f32_slice(s1, l1, "scale tokens bwd")?;
        let m = f32_slice(s2, l2, "scale tokens bwd")?;
        let dy = f32_slice(s3, l3, "scale tokens bwd")?;
        if dy.len() != x.len() {
            bail!("scale tokens bwd: grad {} for {} values", dy.len(), x.len())
        }
        let mut out = vec![0f32; t * (d + 1)];
        out.par_chunks_mut((d + 1) * ROW_CHUNK)
            .zip(
                x.par_chunks(d * ROW_CHUNK)
                    .zip(dy.par_chunks(d * ROW_CHUNK)),
            )
            .zip(m.par_chunks(ROW_CHUNK))
            .for_each(|((oc, (xc, gc)), mc)| {
                for (((or, xr), gr), &mm) in oc
                    .chunks_mut(d + 1)
                    .zip(xc.chunks(d))
                    .zip(gc.chunks(d))
                    .zip(mc)
                {
                    let mut dm = 0f32;
                    for j in 0..d {
                        or[j] = gr[j] * mm;
                        dm += gr[j] * xr[j];
                    }
                    or[d] = dm;
                }
            });
        Ok((CpuStorage::F32(out), Shape::from((t, d + 1))))
    }
}

/// Tokens `x` `[.., T, D]` each scaled by its weight in `m` `[.., T]` (pooling with zero-filled
/// pruned slots): one op forward and backward (gradients for `x` and `m`).
///
/// # Errors
/// If the tensors are not f32 on the CPU or the shapes do not match.
pub fn scale_tokens(x: &Tensor, m: &Tensor) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op2(&m.contiguous()?, ScaleTokens)
}

// ---------------------------------------------------------------------------------------------
// token gather / scatter (inference: dropped tokens)
// ---------------------------------------------------------------------------------------------

/// Index of "no token": the output slot is zero-filled.
pub const NO_TOKEN: u32 = u32::MAX;

struct TakeTokens {
    src: Vec<u32>,
    m: usize,
}

impl CustomOp1 for TakeTokens {
    fn name(&self) -> &'static str {
        "adacred-take-tokens"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> CResult<(CpuStorage, Shape)> {
        let (r, c, d) = l.shape().dims3()?;
        let x = f32_slice(s, l, "take tokens")?;
        let m = self.m;
        if self.src.len() != r * m {
            bail!("take tokens: {} indices for {r} rows × {m}", self.src.len())
        }
        if let Some(&bad) = self.src.iter().find(|&&j| j != NO_TOKEN && j as usize >= c) {
            bail!("take tokens: index {bad} out of {c} tokens")
        }
        let y = kernels::gather_tokens(x, &self.src, c, m, d);
        Ok((CpuStorage::F32(y), Shape::from((r, m, d))))
    }
}

/// Rows of tokens picked by index: `x` `[R, c, D]`, `src` `[R·m]` (row-major; [`NO_TOKEN`]
/// leaves the slot zero) → `[R, m, D]`, values copied exactly. Gathers kept tokens and puts
/// them back at their original slots at inference; no backward pass.
///
/// # Errors
/// If `x` is not f32 on the CPU, or an index is out of range.
pub fn take_tokens(x: &Tensor, src: Vec<u32>, m: usize) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op1_no_bwd(&TakeTokens { src, m })
}

// ---------------------------------------------------------------------------------------------
// attention core
// ---------------------------------------------------------------------------------------------

fn attn_forward(sh: &AttnShape, qkv: &[f32], keep: Option<&[f32]>) -> Vec<f32> {
    let (n, dim, lanes) = (sh.n, sh.dim, kernels::LANES);
    let mut y = vec![0f32; sh.b * n * dim];
    y.par_chunks_mut(lanes * n * dim)
        .enumerate()
        .for_each(|(blk, yb)| {
            let r0 = blk * lanes;
            let rows = yb.len() / (n * dim);
            let q3 = &qkv[r0 * n * 3 * dim..(r0 + rows) * n * 3 * dim];
            let kp = keep.map(|k| &k[r0 * n..(r0 + rows) * n]);
            kernels::attention_block(sh, q3, kp, rows, yb);
        });
    y
}

/// Gradients per token `[dq, dk, dv (3·dim), dkeep (1)]`, block of batch rows by block.
fn attn_backward(sh: &AttnShape, qkv: &[f32], keep: Option<&[f32]>, dy: &[f32]) -> Vec<f32> {
    let (n, dim, lanes) = (sh.n, sh.dim, kernels::LANES);
    let st = 3 * dim + 1; // output stride per token
    let mut out = vec![0f32; sh.b * n * st];
    out.par_chunks_mut(lanes * n * st)
        .enumerate()
        .for_each(|(blk, ob)| {
            let r0 = blk * lanes;
            let rows = ob.len() / (n * st);
            let q3 = &qkv[r0 * n * 3 * dim..(r0 + rows) * n * 3 * dim];
            let dyb = &dy[r0 * n * dim..(r0 + rows) * n * dim];
            let kp = keep.map(|k| &k[r0 * n..(r0 + rows) * n]);
            kernels::attention_block_bwd(sh, q3, kp, dyb, rows, ob);
        });
    out
}

fn attn_shape_of(l: &Layout, heads: usize, causal: bool) -> CResult<AttnShape> {
    let (b, n, d3) = l.shape().dims3()?;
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

struct AttnOp {
    heads: usize,
    causal: bool,
}
struct AttnPolicyOp {
    heads: usize,
    causal: bool,
}
struct AttnBwd {
    heads: usize,
    causal: bool,
    policy: bool,
}

impl CustomOp1 for AttnOp {
    fn name(&self) -> &'static str {
        "adacred-attention"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> CResult<(CpuStorage, Shape)> {
        let sh = attn_shape_of(l, self.heads, self.causal)?;
        let y = attn_forward(&sh, f32_slice(s, l, "attention")?, None);
        Ok((CpuStorage::F32(y), Shape::from((sh.b, sh.n, sh.dim))))
    }

    fn bwd(&self, qkv: &Tensor, _res: &Tensor, dy: &Tensor) -> CResult<Option<Tensor>> {
        let (b, n, d3) = qkv.dims3()?;
        let ones = Tensor::ones((b, n), DType::F32, qkv.device())?;
        let out = qkv.apply_op3_no_bwd(
            &ones,
            &dy.contiguous()?,
            &AttnBwd {
                heads: self.heads,
                causal: self.causal,
                policy: false,
            },
        )?;
        Ok(Some(out.narrow(2, 0, d3)?))
    }
}

impl CustomOp2 for AttnPolicyOp {
    fn name(&self) -> &'static str {
        "adacred-attention-policy"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> CResult<(CpuStorage, Shape)> {
        let sh = attn_shape_of(l1, self.heads, self.causal)?;
        let keep = f32_slice(s2, l2, "attention policy")?;
        if keep.len() != sh.b * sh.n {
            bail!(
                "attention: policy has {} entries for {} × {} tokens",
                keep.len(),
                sh.b,
                sh.n
            )
        }
        let y = attn_forward(&sh, f32_slice(s1, l1, "attention")?, Some(keep));
        Ok((CpuStorage::F32(y), Shape::from((sh.b, sh.n, sh.dim))))
    }

    fn bwd(
        &self,
        qkv: &Tensor,
        keep: &Tensor,
        _res: &Tensor,
        dy: &Tensor,
    ) -> CResult<(Option<Tensor>, Option<Tensor>)> {
        let (_, _, d3) = qkv.dims3()?;
        let out = qkv.apply_op3_no_bwd(
            keep,
            &dy.contiguous()?,
            &AttnBwd {
                heads: self.heads,
                causal: self.causal,
                policy: true,
            },
        )?;
        let dqkv = out.narrow(2, 0, d3)?;
        let dkeep = out.narrow(2, d3, 1)?.squeeze(2)?.reshape(keep.shape())?;
        Ok((Some(dqkv), Some(dkeep)))
    }
}

impl CustomOp3 for AttnBwd {
    fn name(&self) -> &'static str {
        "adacred-attention-bwd"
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
        let sh = attn_shape_of(l1, self.heads, self.causal)?;
        let qkv = f32_slice(s1, l1, "attention bwd")?;
        let keep = f32_slice(s2, l2, "attention bwd")?;
        let dy = f32_slice(s3, l3, "attention bwd")?;
        if keep.len() != sh.b * sh.n || dy.len() != sh.b * sh.n * sh.dim {
            bail!(
                "attention bwd: policy {} / grad {} do not match qkv",
                keep.len(),
                dy.len()
            )
        }
        let out = attn_backward(&sh, qkv, self.policy.then_some(keep), dy);
        Ok((
            CpuStorage::F32(out),
            Shape::from((sh.b, sh.n, 3 * sh.dim + 1)),
        ))
    }
}

/// Multi-head attention core over a fused projection `qkv` `[b, n, 3·dim]` (per token
/// `[q_heads…, k_heads…, v_heads…]`), returning `[b, n, dim]` with heads side by side: scores
/// q·k/√d_h, an optional causal mask, the DynamicViT policy softmax with key-keep `policy`
/// `[b, n]` (see [`crate::attention`]), then the weighted sum of values. One op forward, one
/// backward (gradients for `qkv` and `policy`).
///
/// # Errors
/// If the tensors are not f32 on the CPU or the shapes do not match.
pub fn attention(
    qkv: &Tensor,
    heads: usize,
    causal: bool,
    policy: Option<&Tensor>,
) -> candle_core::Result<Tensor> {
    let qkv = qkv.contiguous()?;
    match policy {
        None => qkv.apply_op1(AttnOp { heads, causal }),
        Some(p) => qkv.apply_op2(&p.contiguous()?, AttnPolicyOp { heads, causal }),
    }
}
