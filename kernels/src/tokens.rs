//! Token scaling (pooling with zero-filled pruned slots; forward and backward) and an
//! inference-only token gather/scatter (dropped tokens). Plain loops: they only multiply or
//! copy, so every level runs the same code.

use crate::ROW_CHUNK;
use crate::op::{self, Bwd, CResult, Grads, In, Kernel, inputs};
use crate::uninit::new_par;
use candle_core::{Shape, Tensor, bail};
use rayon::prelude::*;

/// Index of "no token": the output slot is zero-filled.
pub const NO_TOKEN: u32 = u32::MAX;

/// (tokens, width) of `x` `[.., T, D]` scaled by `m` `[.., T]`.
fn scale_dims(x: &Shape, m: &Shape) -> CResult<(usize, usize)> {
    let t = m.elem_count();
    let n = x.elem_count();
    if t == 0 || !n.is_multiple_of(t) || x.rank() != m.rank() + 1 {
        bail!("scale tokens: {x:?} by {m:?}")
    }
    Ok((t, n / t))
}

/// `x · m` per token of (x, m).
struct ScaleTokens;

/// Of (x, m, dy): `[t, d + 1]`, per token dx (d values) and dm (1).
struct ScaleTokensBwd;

impl Kernel for ScaleTokens {
    fn name(&self) -> &'static str {
        "adacred-scale-tokens"
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let [x, m] = inputs(ins, self.name())?;
        let (_, d) = scale_dims(x.shape, m.shape)?;
        let mut y = vec![0f32; x.v.len()];
        y.par_chunks_mut(d * ROW_CHUNK)
            .zip(x.v.par_chunks(d * ROW_CHUNK).zip(m.v.par_chunks(ROW_CHUNK)))
            .for_each(|(yc, (xc, mc))| {
                for ((yr, xr), &mm) in yc.chunks_mut(d).zip(xc.chunks(d)).zip(mc) {
                    for (o, &v) in yr.iter_mut().zip(xr) {
                        *o = v * mm;
                    }
                }
            });
        Ok((y, x.shape.clone()))
    }

    fn backward(&self, g: Bwd<'_>) -> CResult<Grads> {
        let &[x, m] = g.args else {
            bail!("scale tokens bwd: {} inputs", g.args.len())
        };
        let d = x.elem_count() / m.elem_count().max(1);
        let out = op::apply_no_bwd(ScaleTokensBwd, &[x, m, &g.dy.contiguous()?])?;
        op::unpack(&out, 1, &[(d, x.shape()), (1, m.shape())])
    }
}

impl Kernel for ScaleTokensBwd {
    fn name(&self) -> &'static str {
        "adacred-scale-tokens-bwd"
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let [x, m, dy] = inputs(ins, self.name())?;
        let (t, d) = scale_dims(x.shape, m.shape)?;
        if dy.v.len() != x.v.len() {
            bail!(
                "scale tokens bwd: grad {} for {} values",
                dy.v.len(),
                x.v.len()
            )
        }
        let mut out = vec![0f32; t * (d + 1)];
        out.par_chunks_mut((d + 1) * ROW_CHUNK)
            .zip(
                x.v.par_chunks(d * ROW_CHUNK)
                    .zip(dy.v.par_chunks(d * ROW_CHUNK)),
            )
            .zip(m.v.par_chunks(ROW_CHUNK))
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
        Ok((out, Shape::from((t, d + 1))))
    }
}

/// Tokens `x` `[.., T, D]` each scaled by its weight in `m` `[.., T]` (pooling with zero-filled
/// pruned slots): one op forward and backward (gradients for `x` and `m`).
///
/// ```
/// use candle_core::{Device, Tensor};
/// let x = Tensor::new(&[[1f32, 2.0], [3.0, 4.0]], &Device::Cpu).unwrap();
/// let m = Tensor::new(&[1f32, 0.0], &Device::Cpu).unwrap();
/// let y = adacred_kernels::scale_tokens(&x, &m).unwrap();
/// assert_eq!(y.to_vec2::<f32>().unwrap(), [[1.0, 2.0], [0.0, 0.0]]);
/// ```
///
/// # Errors
/// If the tensors are not f32 on the CPU or the shapes do not match.
pub fn scale_tokens(x: &Tensor, m: &Tensor) -> candle_core::Result<Tensor> {
    op::apply(ScaleTokens, &[&x.contiguous()?, &m.contiguous()?])
}

/// Rows of `m` tokens of width `d` picked from rows of `c` tokens of `x` by `src`
/// ([`NO_TOKEN`] = a zero token), one parallel task per row, into a new vector: every slot is
/// written once, as a copy or as zeros.
///
/// # Panics
/// If the lengths do not match or an index is ≥ `c` (a caller bug: `TakeTokens` checks them).
fn gather_tokens(x: &[f32], src: &[u32], c: usize, m: usize, d: usize) -> Vec<f32> {
    let r = src.len() / m.max(1);
    assert!(m > 0 && d > 0 && src.len() == r * m && x.len() == r * c * d);
    assert!(src.iter().all(|&j| j == NO_TOKEN || (j as usize) < c));
    // SAFETY: output chunk i is row i (m·d floats) and every one of its m slots of d floats is
    // written below, by a copy or a fill.
    unsafe {
        new_par(r * m * d, m * d, |row, y| {
            let xr = &x[row * c * d..(row + 1) * c * d];
            for (slot, &j) in y.chunks_mut(d).zip(&src[row * m..(row + 1) * m]) {
                if j == NO_TOKEN {
                    for v in slot.iter_mut() {
                        v.write(0.0);
                    }
                } else {
                    let t = &xr[j as usize * d..(j as usize + 1) * d];
                    for (v, &a) in slot.iter_mut().zip(t) {
                        v.write(a);
                    }
                }
            }
        })
    }
}

/// `[R, m, D]` tokens of (x `[R, c, D]`) picked by `src`.
struct TakeTokens {
    src: Vec<u32>,
    m: usize,
}

impl Kernel for TakeTokens {
    fn name(&self) -> &'static str {
        "adacred-take-tokens"
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let [x] = inputs(ins, self.name())?;
        let (r, c, d) = x.shape.dims3()?;
        let m = self.m;
        if m == 0 || d == 0 || self.src.len() != r * m {
            bail!("take tokens: {} indices for {r} rows × {m}", self.src.len())
        }
        if let Some(&bad) = self.src.iter().find(|&&j| j != NO_TOKEN && j as usize >= c) {
            bail!("take tokens: index {bad} out of {c} tokens")
        }
        let y = gather_tokens(x.v, &self.src, c, m, d);
        Ok((y, Shape::from((r, m, d))))
    }
}

/// Rows of tokens picked by index: `x` `[R, c, D]`, `src` `[R·m]` (row-major; [`NO_TOKEN`]
/// leaves the slot zero) → `[R, m, D]`, values copied exactly. Gathers kept tokens and puts
/// them back at their original slots at inference; no backward pass.
///
/// ```
/// use adacred_kernels::{NO_TOKEN, take_tokens};
/// use candle_core::{Device, Tensor};
/// let x = Tensor::new(&[[[1f32], [2.0], [3.0]]], &Device::Cpu).unwrap();
/// let y = take_tokens(&x, vec![2, NO_TOKEN], 2).unwrap();
/// assert_eq!(y.flatten_all().unwrap().to_vec1::<f32>().unwrap(), [3.0, 0.0]);
/// assert!(take_tokens(&x, vec![3, 0], 2).is_err());
/// ```
///
/// # Errors
/// If `x` is not f32 on the CPU, or an index is out of range.
pub fn take_tokens(x: &Tensor, src: Vec<u32>, m: usize) -> candle_core::Result<Tensor> {
    op::apply_no_bwd(TakeTokens { src, m }, &[&x.contiguous()?])
}
