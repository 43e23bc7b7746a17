//! Scalar f32 math written so that loops over slices vectorize: e^x, erf, and sums in 8 fixed
//! lanes (a fixed summation order, the same at every [`crate::Level`]).

// the lane loops index several arrays with one counter
#![allow(clippy::needless_range_loop)]

/// e^x in f32, branch-free so loops over slices vectorize: x = n·ln2 + r with |r| ≤ ln2/2, e^r by
/// its degree-7 Taylor polynomial (relative error < 1e-8 from truncation, ≈ 1 ulp in all), 2ⁿ by
/// the exponent bits. Inputs below −87 give 0 (no subnormals), above 88 saturate at e^88. Every
/// coefficient is a multiplication (a division by a constant is not folded by the compiler and
/// costs a `vdivps` per element).
#[inline(always)]
pub(crate) fn exp_f32(x: f32) -> f32 {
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
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    let n_bits = t.to_bits().wrapping_sub(0x4B40_0000);
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    if x < -87.0 { 0.0 } else { p * scale }
}

/// erf(x) by Abramowitz & Stegun 7.1.26, odd-extended: absolute error ≤ 1.5e-7 in exact
/// arithmetic, < 5e-7 evaluated in f32 (the unit test checks it on a 0.001 grid over [−6, 6]).
#[inline(always)]
pub(crate) fn erf_f32(x: f32) -> f32 {
    let a = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * a);
    let poly = t
        * (0.254_829_6
            + t * (-0.284_496_74 + t * (1.421_413_7 + t * (-1.453_152 + t * 1.061_405_4))));
    let y = 1.0 - poly * exp_f32(-a * a);
    y.copysign(x)
}

pub(crate) const FRAC_1_SQRT_2: f32 = std::f32::consts::FRAC_1_SQRT_2;
/// 1/√(2π).
pub(crate) const INV_SQRT_2PI: f32 = 0.398_942_3;

/// Σ aᵢbᵢ in 8 lanes (vectorizable; fixed summation order).
#[inline(always)]
pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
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
pub(crate) fn sum(a: &[f32]) -> f32 {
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
pub(crate) fn sum_sq_dev(a: &[f32], c: f32) -> f32 {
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
