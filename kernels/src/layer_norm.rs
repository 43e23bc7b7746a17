//! Layer norm over the last dimension, `(x − mean)/√(var + eps)·g + b` (biased variance, as
//! PyTorch and `candle_nn::ops::layer_norm_slow`), as row kernels and as one fused op forward
//! and backward (gradients for `x`, `g` and `b`).

use crate::ROW_CHUNK;
use crate::dispatch::{Isa, multilevel};
use crate::math::{dot, sum, sum_sq_dev};
use crate::op::{self, Bwd, CResult, Grads, In, Kernel, inputs};
use crate::uninit::new_par;
use candle_core::{Shape, Tensor, bail};
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// (mean, 1/√(var + eps)) of one row, two-pass.
#[inline(always)]
fn row_moments(x: &[f32], eps: f32) -> (f32, f32) {
    let d = x.len() as f32;
    let mean = sum(x) / d;
    let var = sum_sq_dev(x, mean) / d;
    (mean, 1.0 / (var + eps).sqrt())
}

multilevel! {
    /// Layer norm of the rows of `x` (width `g.len()`) into `y`.
    fn layer_norm_rows(
        isa: Isa,
        x: &[f32],
        g: &[f32],
        b: &[f32],
        eps: f32,
        y: &mut [MaybeUninit<f32>],
    ) {
        let d = g.len();
        assert!(d > 0 && b.len() == d && x.len() == y.len() && x.len().is_multiple_of(d));
        for (yr, xr) in y.chunks_mut(d).zip(x.chunks(d)) {
            let (mean, rstd) = row_moments(xr, eps);
            // zipped iterators: no bounds checks, so the loop vectorizes
            for (((o, &xv), &gv), &bv) in yr.iter_mut().zip(xr).zip(g).zip(b) {
                o.write((xv - mean) * rstd * gv + bv);
            }
        }
    }
}

multilevel! {
    /// Layer-norm backward of the rows of `x` with upstream `dy`: writes dx and adds this
    /// chunk's Σ dy·x̂ and Σ dy to `part[..d]` and `part[d..]`.
    fn layer_norm_bwd_rows(
        isa: Isa,
        x: &[f32],
        dy: &[f32],
        g: &[f32],
        eps: f32,
        dx: &mut [f32],
        part: &mut [f32],
    ) {
        let d = g.len();
        let inv_d = 1.0 / d as f32;
        let mut xhat = vec![0f32; d];
        let mut gy = vec![0f32; d];
        let (pg, pb) = part.split_at_mut(d);
        let (pg, pb) = (&mut pg[..d], &mut pb[..d]);
        for ((dxr, xr), gr) in dx.chunks_mut(d).zip(x.chunks(d)).zip(dy.chunks(d)) {
            let (mean, rstd) = row_moments(xr, eps);
            // zipped iterators: no bounds checks, so the loops vectorize
            for ((((xh, gyv), &xv), &dyv), &gv) in
                xhat.iter_mut().zip(&mut gy).zip(xr).zip(gr).zip(g)
            {
                *xh = (xv - mean) * rstd;
                *gyv = dyv * gv;
            }
            for (((a, c), &dyv), &xh) in pg.iter_mut().zip(pb.iter_mut()).zip(gr).zip(&xhat) {
                *a += dyv * xh;
                *c += dyv;
            }
            let m1 = sum(&gy) * inv_d;
            let m2 = dot(&gy, &xhat) * inv_d;
            for ((o, &gyv), &xh) in dxr.iter_mut().zip(&gy).zip(&xhat) {
                *o = rstd * (gyv - m1 - xh * m2);
            }
        }
    }
}

/// Layer norm of rows of width `g.len()`, in parallel blocks of rows, into a new vector.
///
/// # Errors
/// If `x` is not whole rows or `b` does not match `g`.
pub(crate) fn layer_norm_fwd(
    isa: Isa,
    x: &[f32],
    g: &[f32],
    b: &[f32],
    eps: f32,
) -> CResult<Vec<f32>> {
    let d = g.len();
    if d == 0 || b.len() != d || !x.len().is_multiple_of(d) {
        bail!(
            "layer norm: gain {d}, offset {}, input {}",
            b.len(),
            x.len()
        )
    }
    let chunk = d * ROW_CHUNK;
    // SAFETY: output chunk i has the length of input chunk i (whole rows, as chunk is a
    // multiple of d), and `layer_norm_rows` writes every element of its output.
    Ok(unsafe {
        new_par(x.len(), chunk, |i, y| {
            layer_norm_rows(isa, &x[i * chunk..i * chunk + y.len()], g, b, eps, y)
        })
    })
}

/// Layer-norm backward: `[dx (rows·d), dg (d), db (d)]`, the parameter sums over fixed row
/// blocks added in block order.
///
/// # Errors
/// If `x` is not whole rows or `dy` does not match it.
pub(crate) fn layer_norm_bwd(
    isa: Isa,
    x: &[f32],
    g: &[f32],
    dy: &[f32],
    eps: f32,
) -> CResult<Vec<f32>> {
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
            layer_norm_bwd_rows(isa, xc, gc, g, eps, dxc, &mut part);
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

/// Layer norm of (x, g, b).
struct LayerNormOp {
    isa: Isa,
    eps: f32,
}

/// Of (x, g, dy): `[rows + 2, d]` = dx, then dg, then db.
struct LayerNormBwd {
    isa: Isa,
    eps: f32,
}

impl Kernel for LayerNormOp {
    fn name(&self) -> &'static str {
        "adacred-layer-norm"
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let [x, g, b] = inputs(ins, self.name())?;
        let y = layer_norm_fwd(self.isa, x.v, g.v, b.v, self.eps)?;
        Ok((y, x.shape.clone()))
    }

    fn backward(&self, grad: Bwd<'_>) -> CResult<Grads> {
        let &[x, g, _] = grad.args else {
            bail!("layer norm bwd: {} inputs", grad.args.len())
        };
        let rows = x.elem_count() / g.elem_count().max(1);
        let bwd = LayerNormBwd {
            isa: self.isa,
            eps: self.eps,
        };
        let out = op::apply_no_bwd(bwd, &[x, g, &grad.dy.contiguous()?])?;
        op::unpack(
            &out,
            0,
            &[(rows, x.shape()), (1, g.shape()), (1, g.shape())],
        )
    }
}

impl Kernel for LayerNormBwd {
    fn name(&self) -> &'static str {
        "adacred-layer-norm-bwd"
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let [x, g, dy] = inputs(ins, self.name())?;
        let out = layer_norm_bwd(self.isa, x.v, g.v, dy.v, self.eps)?;
        let d = g.v.len();
        Ok((out, Shape::from((x.v.len() / d + 2, d))))
    }
}

/// Layer norm over the last dimension, `(x − mean)/√(var + eps)·g + b` (biased variance, as
/// PyTorch), as one fused op forward and backward (gradients for `x`, `g` and `b`).
///
/// ```
/// use candle_core::{Device, Tensor};
/// let x = Tensor::new(&[[1f32, 2.0, 3.0]], &Device::Cpu).unwrap();
/// let g = Tensor::new(&[1f32, 1.0, 1.0], &Device::Cpu).unwrap();
/// let b = Tensor::new(&[0f32, 0.0, 0.0], &Device::Cpu).unwrap();
/// let y = adacred_kernels::layer_norm(&x, &g, &b, 0.0).unwrap();
/// let y = y.flatten_all().unwrap().to_vec1::<f32>().unwrap();
/// // mean 2, variance 2/3: (−1, 0, 1)·√1.5
/// assert!((y[0] + 1.5f32.sqrt()).abs() < 1e-6 && y[1] == 0.0);
/// ```
///
/// # Errors
/// If the tensors are not f32 on the CPU or `g`/`b` do not match the last dimension.
pub fn layer_norm(x: &Tensor, g: &Tensor, b: &Tensor, eps: f64) -> candle_core::Result<Tensor> {
    let op = LayerNormOp {
        isa: Isa::current(),
        eps: eps as f32,
    };
    op::apply(op, &[&x.contiguous()?, &g.contiguous()?, &b.contiguous()?])
}
