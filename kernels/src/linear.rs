//! The linear layer `x W + b`, and `GELU(x W + b)`, as fused ops: one gemm per fixed block of
//! rows with the bias added in place; backward `dz Wᵀ`, `xᵀ dz` and the column sums of `dz`.

use crate::dispatch::Isa;
use crate::gelu::{gelu_grad_vec, gelu_vec};
use crate::gemm::{Mat, gemm_into, linear_rows};
use crate::op::{self, Bwd, CResult, Grads, In, Kernel, inputs};
use candle_core::{Shape, Tensor, bail};
use rayon::prelude::*;
use std::sync::Arc;

/// Rows per parallel gemm block (forward and dx). Fine enough to balance 2 threads on the pruned
/// inference shapes (640 × 8 token rows: 20 blocks; at 1024 rows it was 5, and 2 threads ran
/// 3 + 2); results do not depend on it (each output entry sums its products in one fixed order).
const GEMM_ROWS: usize = 256;
/// Rows per partial sum of the weight gradient xᵀ·dz.
const WGRAD_ROWS: usize = 1024;

/// (rows, in, out) of `x` `[.., in]` times `w` `[in, out]`.
fn linear_dims(x: &Shape, w: &Shape) -> CResult<(usize, usize, usize)> {
    let (inp, out) = w.dims2()?;
    if x.dims().last() != Some(&inp) {
        bail!("linear: input {x:?} does not end in {inp}")
    }
    Ok((x.elem_count() / inp.max(1), inp, out))
}

/// `x W + b` (+ `residual`) for row-major `x` `[rows, inp]`, `w` `[inp, out]`: one gemm per
/// fixed block of rows, bias and residual added by the kernel ([`linear_rows`]), so the output
/// is written once.
///
/// # Errors
/// If the lengths do not match `inp → out`.
pub(crate) fn linear_fwd(
    isa: Isa,
    x: &[f32],
    w: &[f32],
    b: &[f32],
    (inp, out): (usize, usize),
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
    Ok(linear_rows(isa, x, w, b, residual, inp, out, GEMM_ROWS))
}

/// Linear backward for `dz` `[rows, out]` with row stride `ldz` ≥ `out` (a column block of a
/// wider gradient): `[dx (rows·inp), dW (inp·out), db (out)]`, dW and db as partial sums over
/// fixed blocks of rows added in block order.
///
/// # Errors
/// If the lengths do not match.
pub(crate) fn linear_bwd(
    isa: Isa,
    x: &[f32],
    w: &[f32],
    dz: &[f32],
    ldz: usize,
    (inp, out): (usize, usize),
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
    let dz_rows = |data, r| Mat {
        data,
        rows: r,
        cols: out,
        rs: ldz,
        cs: 1,
    };
    // dx = dz Wᵀ. Wᵀ is transposed once here: the gemm copies its right operand into
    // contiguous panels for every block of rows, which for a strided Wᵀ was one scalar load per
    // weight and block
    let w_t: Vec<f32> = (0..out)
        .flat_map(|o| w.iter().skip(o).step_by(out).copied())
        .collect();
    let wt = Mat::rows(&w_t, out, inp);
    dx.par_chunks_mut(inp * GEMM_ROWS)
        .zip(dz.par_chunks(ldz * GEMM_ROWS))
        .for_each(|(dxc, dzc)| {
            let r = dzc.len() / ldz;
            gemm_into(isa, dxc, dz_rows(dzc, r), wt, false);
        });
    // dW and db: partial sums over fixed blocks of rows, added in block order
    let partials: Vec<Vec<f32>> = x
        .par_chunks(inp * WGRAD_ROWS)
        .zip(dz.par_chunks(ldz * WGRAD_ROWS))
        .map(|(xc, dzc)| {
            let r = xc.len() / inp;
            let mut part = vec![0f32; inp * out + out];
            let (pw, pb) = part.split_at_mut(inp * out);
            let xt = Mat {
                data: xc,
                rows: inp,
                cols: r,
                rs: 1,
                cs: inp,
            };
            gemm_into(isa, pw, xt, dz_rows(dzc, r), false);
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

/// `x W + b` of (x, w, b); with `pre` (the pre-activations z = x W + b, computed by
/// [`linear_gelu`] before building the op and kept for the backward pass), `GELU(z)`.
struct LinearOp {
    isa: Isa,
    pre: Option<Arc<Vec<f32>>>,
}

/// Of (x, w, dy): dz = dy (· GELU'(z) with the kept pre-activations), then the packed
/// `[dx (rows·in), dW (in·out), db (out)]` of [`linear_bwd`].
struct LinearBwd {
    isa: Isa,
    pre: Option<Arc<Vec<f32>>>,
}

impl Kernel for LinearOp {
    fn name(&self) -> &'static str {
        if self.pre.is_some() {
            "adacred-linear-gelu"
        } else {
            "adacred-linear"
        }
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let [x, w, b] = inputs(ins, self.name())?;
        let (rows, inp, out) = linear_dims(x.shape, w.shape)?;
        let y = match &self.pre {
            Some(z) if z.len() == rows * out => gelu_vec(self.isa, z),
            Some(z) => bail!(
                "linear + gelu: {} pre-activations for {rows} × {out}",
                z.len()
            ),
            None => linear_fwd(self.isa, x.v, w.v, b.v, (inp, out), None)?,
        };
        let mut dims = x.shape.dims().to_vec();
        if let Some(last) = dims.last_mut() {
            *last = out;
        }
        Ok((y, Shape::from(dims)))
    }

    fn backward(&self, g: Bwd<'_>) -> CResult<Grads> {
        let &[x, w, b] = g.args else {
            bail!("linear bwd: {} inputs", g.args.len())
        };
        let bwd = LinearBwd {
            isa: self.isa,
            pre: self.pre.clone(),
        };
        let packed = op::apply_no_bwd(bwd, &[x, w, &g.dy.contiguous()?])?;
        // [dx (rows·in), dW (in·out), db (out)]
        let pieces: Vec<_> = [x, w, b]
            .iter()
            .map(|t| (t.elem_count(), t.shape()))
            .collect();
        op::unpack(&packed, 0, &pieces)
    }
}

impl Kernel for LinearBwd {
    fn name(&self) -> &'static str {
        "adacred-linear-bwd"
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let [x, w, dy] = inputs(ins, self.name())?;
        let (rows, inp, out) = linear_dims(x.shape, w.shape)?;
        if dy.v.len() != rows * out || inp == 0 || out == 0 {
            bail!("linear bwd: grad {} for {rows} × {out}", dy.v.len())
        }
        let dz_owned;
        let dz: &[f32] = match &self.pre {
            Some(z) => {
                dz_owned = gelu_grad_vec(self.isa, z, dy.v)?;
                &dz_owned
            }
            None => dy.v,
        };
        let packed = linear_bwd(self.isa, x.v, w.v, dz, out, (inp, out))?;
        let n = packed.len();
        Ok((packed, Shape::from(n)))
    }
}

/// `x W + b` over the last dimension of `x` `[.., in]` (`W` `[in, out]`, `b` `[out]`) as one op:
/// one gemm over all leading dimensions with the bias added in place; backward: `dy Wᵀ`,
/// `xᵀ dy` and the column sums of `dy`.
///
/// ```
/// use candle_core::{Device, Tensor};
/// let x = Tensor::new(&[[1f32, 2.0]], &Device::Cpu).unwrap();
/// let w = Tensor::new(&[[1f32, 0.0, 1.0], [0.0, 1.0, 1.0]], &Device::Cpu).unwrap();
/// let b = Tensor::new(&[0.5f32, 0.0, 0.0], &Device::Cpu).unwrap();
/// let y = adacred_kernels::linear(&x, &w, &b).unwrap();
/// assert_eq!(y.to_vec2::<f32>().unwrap(), [[1.5, 2.0, 3.0]]);
/// ```
///
/// # Errors
/// If the tensors are not f32 on the CPU or the shapes do not match.
pub fn linear(x: &Tensor, w: &Tensor, b: &Tensor) -> candle_core::Result<Tensor> {
    let op = LinearOp {
        isa: Isa::current(),
        pre: None,
    };
    op::apply(op, &[&x.contiguous()?, &w.contiguous()?, &b.contiguous()?])
}

/// `GELU(x W + b)` as one op (see [`linear`] and [`crate::gelu_erf`]): the pre-activations
/// are computed first and handed to the op, which keeps them for the backward pass instead of
/// a separate GELU node and its gradient buffers.
///
/// # Errors
/// If the tensors are not f32 on the CPU or the shapes do not match.
pub fn linear_gelu(x: &Tensor, w: &Tensor, b: &Tensor) -> candle_core::Result<Tensor> {
    let isa = Isa::current();
    let (x, w, b) = (x.contiguous()?, w.contiguous()?, b.contiguous()?);
    let (_, inp, out) = linear_dims(x.shape(), w.shape())?;
    let z = op::with_f32s(&[&x, &w, &b], "linear + gelu", |s| {
        linear_fwd(isa, s[0], s[1], s[2], (inp, out), None)
    })?;
    let op = LinearOp {
        isa,
        pre: Some(Arc::new(z)),
    };
    op::apply(op, &[&x, &w, &b])
}
