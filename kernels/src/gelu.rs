//! GELU with the exact (erf) form, 0.5·z·(1 + erf(z/√2)), and its derivative, as slice kernels
//! and as one fused op forward and backward.

use crate::ELEM_CHUNK;
use crate::dispatch::{Isa, multilevel};
use crate::math::{FRAC_1_SQRT_2, INV_SQRT_2PI, erf_f32, exp_f32};
use crate::op::{self, Bwd, CResult, Grads, In, Kernel, inputs};
use crate::uninit::new_par;
use candle_core::{Shape, Tensor, bail};
use std::mem::MaybeUninit;

multilevel! {
    /// y = GELU(z) elementwise.
    fn gelu_slice(isa: Isa, z: &[f32], y: &mut [MaybeUninit<f32>]) {
        assert_eq!(z.len(), y.len());
        for (o, &x) in y.iter_mut().zip(z) {
            o.write(0.5 * x * (1.0 + erf_f32(x * FRAC_1_SQRT_2)));
        }
    }
}

multilevel! {
    /// dx = dy · GELU'(z) = dy · (Φ(z) + z·φ(z)), elementwise.
    fn gelu_grad_slice(isa: Isa, z: &[f32], dy: &[f32], dx: &mut [MaybeUninit<f32>]) {
        assert!(z.len() == dx.len() && dy.len() == dx.len());
        for ((d, &x), &g) in dx.iter_mut().zip(z).zip(dy) {
            let cdf = 0.5 * (1.0 + erf_f32(x * FRAC_1_SQRT_2));
            let pdf = INV_SQRT_2PI * exp_f32(-0.5 * x * x);
            d.write(g * (cdf + x * pdf));
        }
    }
}

/// GELU of every element of `z`, in parallel chunks, into a new vector.
pub(crate) fn gelu_vec(isa: Isa, z: &[f32]) -> Vec<f32> {
    let chunk = ELEM_CHUNK;
    // SAFETY: chunk i of the output has the length of chunk i of z (same chunk size, same
    // total), and `gelu_slice` writes every element of its output (it asserts equal lengths).
    unsafe {
        new_par(z.len(), chunk, |i, y| {
            gelu_slice(isa, &z[i * chunk..i * chunk + y.len()], y)
        })
    }
}

/// dy · GELU'(z) elementwise, in parallel chunks, into a new vector.
///
/// # Errors
/// If `z` and `dy` differ in length.
pub(crate) fn gelu_grad_vec(isa: Isa, z: &[f32], dy: &[f32]) -> CResult<Vec<f32>> {
    if z.len() != dy.len() {
        bail!("gelu bwd: {} values vs {} gradients", z.len(), dy.len())
    }
    let chunk = ELEM_CHUNK;
    // SAFETY: as in `gelu_vec`; `gelu_grad_slice` writes every element of its output.
    Ok(unsafe {
        new_par(z.len(), chunk, |i, dx| {
            let r = i * chunk..i * chunk + dx.len();
            gelu_grad_slice(isa, &z[r.clone()], &dy[r], dx)
        })
    })
}

/// GELU forward; backward by [`GeluBwd`] from the input.
struct Gelu(Isa);

/// dy · GELU'(z) of inputs (z, dy).
struct GeluBwd(Isa);

impl Kernel for Gelu {
    fn name(&self) -> &'static str {
        "adacred-gelu-erf"
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let [z] = inputs(ins, self.name())?;
        Ok((gelu_vec(self.0, z.v), z.shape.clone()))
    }

    fn backward(&self, g: Bwd<'_>) -> CResult<Grads> {
        let dx = op::apply_no_bwd(GeluBwd(self.0), &[g.args[0], &g.dy.contiguous()?])?;
        Ok(vec![Some(dx)])
    }
}

impl Kernel for GeluBwd {
    fn name(&self) -> &'static str {
        "adacred-gelu-erf-bwd"
    }

    fn forward(&self, ins: &[In<'_>]) -> CResult<(Vec<f32>, Shape)> {
        let [z, dy] = inputs(ins, self.name())?;
        Ok((gelu_grad_vec(self.0, z.v, dy.v)?, z.shape.clone()))
    }
}

/// GELU with the exact (erf) form, 0.5·x·(1 + erf(x/√2)), as one fused op forward and backward
/// (erf by Abramowitz & Stegun 7.1.26, absolute error < 5e-7 in f32).
///
/// ```
/// use candle_core::{Device, Tensor};
/// let x = Tensor::new(&[-1f32, 0.0, 2.0], &Device::Cpu).unwrap();
/// let y = adacred_kernels::gelu_erf(&x).unwrap().to_vec1::<f32>().unwrap();
/// assert!((y[0] + 0.158_655_25).abs() < 1e-6 && y[1] == 0.0);
/// assert!((y[2] - 1.954_5).abs() < 1e-4);
/// ```
///
/// # Errors
/// If `x` is not f32 on the CPU.
pub fn gelu_erf(x: &Tensor) -> candle_core::Result<Tensor> {
    op::apply(Gelu(Isa::current()), &[&x.contiguous()?])
}
