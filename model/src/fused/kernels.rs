//! The slice-level loops of the fused ops, compiled for several CPU feature levels (AVX-512,
//! AVX2 + FMA, baseline) with runtime dispatch by `multiversion`.
//!
//! Every reduction accumulates in 8 fixed lanes combined in a fixed order, and no product is
//! contracted into an FMA (Rust never does that on its own), so each kernel computes the same
//! IEEE operations in the same order on every feature level: results are bit-identical across
//! machines and thread counts.

// `multiversion` expands to `unsafe` calls of the feature-specific clones after its runtime
// CPU check; this module writes no unsafe code itself.
#![allow(unsafe_code)]
// the kernels index several arrays with one loop counter
#![allow(clippy::needless_range_loop)]

use multiversion::multiversion;

// ---------------------------------------------------------------------------------------------
// scalar math that vectorizes
// ---------------------------------------------------------------------------------------------

/// e^x in f32, branch-free so loops over slices vectorize: x = n·ln2 + r with |r| ≤ ln2/2, e^r by
/// its degree-7 Taylor polynomial (relative error < 1e-8 from truncation, ≈ 1 ulp in all), 2ⁿ by
/// the exponent bits. Inputs below −87 give 0 (no subnormals), above 88 saturate at e^88.
#[inline(always)]
pub(super) fn exp_f32(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    let xc = x.clamp(-87.0, 88.0);
    // round to nearest by the 1.5·2²³ trick (exact for |v| < 2²²); the integer n sits in the
    // low mantissa bits of t, so 2ⁿ is built with integer ops only (all of it vectorizes)
    let t = xc * LOG2E + 12_582_912.0;
    let n = t - 12_582_912.0;
    let r = (xc - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r / 5040.0))))));
    let n_bits = t.to_bits().wrapping_sub(0x4B40_0000);
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    if x < -87.0 { 0.0 } else { p * scale }
}

/// erf(x) by Abramowitz & Stegun 7.1.26, odd-extended: absolute error ≤ 1.5e-7 in exact
/// arithmetic, < 5e-7 evaluated in f32 (the unit test checks it on a 0.001 grid over [−6, 6]).
#[inline(always)]
pub(super) fn erf_f32(x: f32) -> f32 {
    let a = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * a);
    let poly = t
        * (0.254_829_6
            + t * (-0.284_496_74 + t * (1.421_413_7 + t * (-1.453_152 + t * 1.061_405_4))));
    let y = 1.0 - poly * exp_f32(-a * a);
    y.copysign(x)
}

const FRAC_1_SQRT_2: f32 = std::f32::consts::FRAC_1_SQRT_2;
/// 1/√(2π).
const INV_SQRT_2PI: f32 = 0.398_942_3;

/// Σ aᵢbᵢ in 8 lanes (vectorizable; fixed summation order).
#[inline(always)]
pub(super) fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let body = n - n % 8;
    let mut acc = [0f32; 8];
    for (x, y) in a[..body].chunks_exact(8).zip(b[..body].chunks_exact(8)) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in a[body..n].iter().zip(&b[body..n]) {
        s += x * y;
    }
    s
}

/// Σ aᵢ in 8 lanes (vectorizable; fixed summation order).
#[inline(always)]
fn sum(a: &[f32]) -> f32 {
    let body = a.len() - a.len() % 8;
    let mut acc = [0f32; 8];
    for x in a[..body].chunks_exact(8) {
        for l in 0..8 {
            acc[l] += x[l];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for x in &a[body..] {
        s += x;
    }
    s
}

/// Σ (aᵢ − c)² in 8 lanes.
#[inline(always)]
fn sum_sq_dev(a: &[f32], c: f32) -> f32 {
    let body = a.len() - a.len() % 8;
    let mut acc = [0f32; 8];
    for x in a[..body].chunks_exact(8) {
        for l in 0..8 {
            let d = x[l] - c;
            acc[l] += d * d;
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for x in &a[body..] {
        s += (x - c) * (x - c);
    }
    s
}

// ---------------------------------------------------------------------------------------------
// GELU
// ---------------------------------------------------------------------------------------------

/// y = GELU(z) = 0.5·z·(1 + erf(z/√2)), elementwise.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
pub(super) fn gelu(z: &[f32], y: &mut [f32]) {
    for (o, &x) in y.iter_mut().zip(z) {
        *o = 0.5 * x * (1.0 + erf_f32(x * FRAC_1_SQRT_2));
    }
}

/// dx = dy · GELU'(z) = dy · (Φ(z) + z·φ(z)), elementwise.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
pub(super) fn gelu_grad(z: &[f32], dy: &[f32], dx: &mut [f32]) {
    for ((d, &x), &g) in dx.iter_mut().zip(z).zip(dy) {
        let cdf = 0.5 * (1.0 + erf_f32(x * FRAC_1_SQRT_2));
        let pdf = INV_SQRT_2PI * exp_f32(-0.5 * x * x);
        *d = g * (cdf + x * pdf);
    }
}

// ---------------------------------------------------------------------------------------------
// layer norm
// ---------------------------------------------------------------------------------------------

/// (mean, 1/√(var + eps)) of one row, two-pass.
#[inline(always)]
fn row_moments(x: &[f32], eps: f32) -> (f32, f32) {
    let d = x.len() as f32;
    let mean = sum(x) / d;
    let var = sum_sq_dev(x, mean) / d;
    (mean, 1.0 / (var + eps).sqrt())
}

/// Layer norm of the rows of `x` (width `g.len()`) into `y`.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
pub(super) fn layer_norm_rows(x: &[f32], g: &[f32], b: &[f32], eps: f32, y: &mut [f32]) {
    let d = g.len();
    for (yr, xr) in y.chunks_mut(d).zip(x.chunks(d)) {
        let (mean, rstd) = row_moments(xr, eps);
        for j in 0..d {
            yr[j] = (xr[j] - mean) * rstd * g[j] + b[j];
        }
    }
}

/// Layer-norm backward of the rows of `x` with upstream `dy`: writes dx and adds this chunk's
/// Σ dy·x̂ and Σ dy to `part[..d]` and `part[d..]`.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
pub(super) fn layer_norm_bwd_rows(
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
    for ((dxr, xr), gr) in dx.chunks_mut(d).zip(x.chunks(d)).zip(dy.chunks(d)) {
        let (mean, rstd) = row_moments(xr, eps);
        for j in 0..d {
            xhat[j] = (xr[j] - mean) * rstd;
            gy[j] = gr[j] * g[j];
            part[j] += gr[j] * xhat[j];
            part[d + j] += gr[j];
        }
        let m1 = sum(&gy) * inv_d;
        let m2 = dot(&gy, &xhat) * inv_d;
        for j in 0..d {
            dxr[j] = rstd * (gy[j] - m1 - xhat[j] * m2);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// attention
// ---------------------------------------------------------------------------------------------

/// Static description of one attention call.
#[derive(Clone, Copy)]
pub(super) struct AttnShape {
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
    fn dh(&self) -> usize {
        self.dim / self.heads
    }
    fn scale(&self) -> f32 {
        1.0 / (self.dh() as f32).sqrt()
    }
}

/// y += a·x over equal-length slices (vectorizable).
#[inline(always)]
fn axpy(a: f32, x: &[f32], y: &mut [f32]) {
    for (o, &v) in y.iter_mut().zip(x) {
        *o += a * v;
    }
}

/// Work space of one batch row, reused across heads: the head's q, k, v copied contiguous
/// `[n, dh]`, and the policy softmax (exponentials, weights, probabilities, denominators).
struct Head {
    n: usize,
    dh: usize,
    q: Vec<f32>,
    k: Vec<f32>,
    /// k transposed `[dh, n]`: scores of one query are `dh` axpys over the keys
    kt: Vec<f32>,
    v: Vec<f32>,
    e: Vec<f32>,
    w: Vec<f32>,
    a: Vec<f32>,
    den: Vec<f32>,
}

impl Head {
    fn new(n: usize, dh: usize) -> Self {
        Head {
            n,
            dh,
            q: vec![0.0; n * dh],
            k: vec![0.0; n * dh],
            kt: vec![0.0; n * dh],
            v: vec![0.0; n * dh],
            e: vec![0.0; n * n],
            w: vec![0.0; n * n],
            a: vec![0.0; n * n],
            den: vec![0.0; n],
        }
    }

    /// Copies head `h` of `q3` `[n, 3·dim]` and fills the policy softmax with key-keep
    /// `keep` `[n]`. Entries j > i under the causal mask stay 0 (the reference's −1e9 bias gives
    /// exactly 0).
    #[inline(always)]
    fn fill(&mut self, sh: &AttnShape, q3: &[f32], keep: Option<&[f32]>, h: usize) {
        let (n, dh, dim) = (self.n, self.dh, sh.dim);
        for t in 0..n {
            let base = t * 3 * dim + h * dh;
            self.q[t * dh..(t + 1) * dh].copy_from_slice(&q3[base..base + dh]);
            self.k[t * dh..(t + 1) * dh].copy_from_slice(&q3[base + dim..base + dim + dh]);
            self.v[t * dh..(t + 1) * dh].copy_from_slice(&q3[base + 2 * dim..base + 2 * dim + dh]);
        }
        for t in 0..n {
            for c in 0..dh {
                self.kt[c * n + t] = self.k[t * dh + c];
            }
        }
        let scale = sh.scale();
        // scores of all pairs, vectorized over the keys: s_i = Σ_c q_ic k_c (order of c fixed)
        for i in 0..n {
            let srow = &mut self.e[i * n..(i + 1) * n];
            srow.fill(0.0);
            for c in 0..dh {
                axpy(self.q[i * dh + c], &self.kt[c * n..(c + 1) * n], srow);
            }
        }
        // weights (keep[j], 1 on the diagonal, 0 above it when causal), the row max over the
        // entries that carry weight, and the shifted, clamped exponent
        for i in 0..n {
            let row = i * n;
            let mut m = f32::NEG_INFINITY;
            for j in 0..n {
                let w = if sh.causal && j > i {
                    0.0
                } else if j == i {
                    1.0
                } else {
                    keep.map_or(1.0, |kp| kp[j])
                };
                self.w[row + j] = w;
                let sc = self.e[row + j] * scale;
                self.e[row + j] = sc;
                if w > 0.0 && sc > m {
                    m = sc;
                }
            }
            for j in 0..n {
                let x = &mut self.e[row + j];
                *x = if sh.causal && j > i {
                    f32::NEG_INFINITY
                } else {
                    (*x - m).min(80.0)
                };
            }
        }
        // one long exponent pass over all n² entries (masked ones give exactly 0)
        for x in self.e.iter_mut() {
            *x = exp_f32(*x);
        }
        for i in 0..n {
            let row = i * n;
            let den = dot(&self.e[row..row + n], &self.w[row..row + n]) + 1e-20;
            self.den[i] = den;
            for j in 0..n {
                self.a[row + j] = self.e[row + j] * self.w[row + j] / den;
            }
        }
    }
}

/// Attention output `yb` `[n, dim]` of one batch row from its `q3` `[n, 3·dim]`.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
pub(super) fn attention_row(sh: &AttnShape, q3: &[f32], keep: Option<&[f32]>, yb: &mut [f32]) {
    let (n, dim, dh) = (sh.n, sh.dim, sh.dh());
    let mut hd = Head::new(n, dh);
    for h in 0..sh.heads {
        hd.fill(sh, q3, keep, h);
        for i in 0..n {
            let yi = &mut yb[i * dim + h * dh..i * dim + (h + 1) * dh];
            for (j, &a) in hd.a[i * n..(i + 1) * n].iter().enumerate() {
                if a != 0.0 {
                    axpy(a, &hd.v[j * dh..(j + 1) * dh], yi);
                }
            }
        }
    }
}

/// Gradients of one batch row into `ob` `[n, 3·dim + 1]` (per token dq, dk, dv, dkeep) from
/// the upstream `dyb` `[n, dim]`.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
pub(super) fn attention_row_bwd(
    sh: &AttnShape,
    q3: &[f32],
    keep: Option<&[f32]>,
    dyb: &[f32],
    ob: &mut [f32],
) {
    let (n, dim, dh) = (sh.n, sh.dim, sh.dh());
    let scale = sh.scale();
    let st = 3 * dim + 1;
    let mut hd = Head::new(n, dh);
    let mut da = vec![0f32; n];
    let mut dq = vec![0f32; n * dh];
    let mut dk = vec![0f32; n * dh];
    let mut dv = vec![0f32; n * dh];
    for h in 0..sh.heads {
        hd.fill(sh, q3, keep, h);
        dq.fill(0.0);
        dk.fill(0.0);
        dv.fill(0.0);
        for i in 0..n {
            let jmax = if sh.causal { i + 1 } else { n };
            let dyi = &dyb[i * dim + h * dh..i * dim + (h + 1) * dh];
            let row = i * n;
            // dA_ij = dy_i · v_j, and the row's Σ_j dA_ij a_ij
            let mut rowdot = 0f32;
            for j in 0..jmax {
                let d = dot(dyi, &hd.v[j * dh..(j + 1) * dh]);
                da[j] = d;
                rowdot += d * hd.a[row + j];
            }
            let den = hd.den[i];
            let qi = &hd.q[i * dh..(i + 1) * dh];
            let dqi = &mut dq[i * dh..(i + 1) * dh];
            for j in 0..jmax {
                let (a, e, w) = (hd.a[row + j], hd.e[row + j], hd.w[row + j]);
                // a = e·w/den: ∂/∂num = (dA − Σ dA·a)/den
                let dnum = (da[j] - rowdot) / den;
                if j != i && keep.is_some() {
                    ob[j * st + 3 * dim] += dnum * e;
                }
                if a != 0.0 {
                    axpy(a, dyi, &mut dv[j * dh..(j + 1) * dh]);
                }
                let ds = dnum * w * e * scale;
                if ds != 0.0 {
                    axpy(ds, &hd.k[j * dh..(j + 1) * dh], dqi);
                    axpy(ds, qi, &mut dk[j * dh..(j + 1) * dh]);
                }
            }
        }
        for t in 0..n {
            let base = t * st + h * dh;
            ob[base..base + dh].copy_from_slice(&dq[t * dh..(t + 1) * dh]);
            ob[base + dim..base + dim + dh].copy_from_slice(&dk[t * dh..(t + 1) * dh]);
            ob[base + 2 * dim..base + 2 * dim + dh].copy_from_slice(&dv[t * dh..(t + 1) * dh]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_matches_std_to_a_few_ulp() {
        let mut worst = 0f32;
        let mut x = -87.0f32;
        while x < 88.0 {
            let (a, b) = (exp_f32(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
            x += 0.0137;
        }
        // 4 ulp of f32 (2⁻²³ ≈ 1.19e-7 each)
        assert!(worst < 4.8e-7, "worst relative error {worst}");
        assert_eq!(exp_f32(-200.0), 0.0);
        assert_eq!(exp_f32(0.0), 1.0);
    }

    #[test]
    fn erf_matches_reference_within_the_stated_bound() {
        let mut worst = 0f64;
        let mut x = -6.0f64;
        while x < 6.0 {
            let e = (erf_f32(x as f32) as f64 - candle_core::cpu::erf::erf_f64(x)).abs();
            worst = worst.max(e);
            x += 0.001;
        }
        // A&S 7.1.26: 1.5e-7, plus the f32 rounding of t, the polynomial and 1 − p·e^(−x²)
        // (a few ulp of values ≤ 1, each ≤ 6e-8): measured 4.7e-7
        assert!(worst < 5e-7, "worst absolute error {worst}");
        assert!(erf_f32(0.0).abs() < 1e-7);
    }

    #[test]
    fn lane_sums_match_plain_sums() {
        let a: Vec<f32> = (0..37).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..37).map(|i| (i as f32 * 0.11).cos()).collect();
        let plain: f64 = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (*x as f64) * (*y as f64))
            .sum();
        assert!((dot(&a, &b) as f64 - plain).abs() < 1e-5);
        let plain: f64 = a.iter().map(|x| *x as f64).sum();
        assert!((sum(&a) as f64 - plain).abs() < 1e-5);
    }
}
