//! The slice-level loops of the fused ops, compiled for several CPU feature levels (AVX-512,
//! AVX2 + FMA, baseline) with runtime dispatch by `multiversion`.
//!
//! Every reduction accumulates in 8 fixed lanes combined in a fixed order, and no product is
//! contracted into an FMA (Rust never does that on its own), so each elementwise, layer-norm and
//! attention kernel computes the same IEEE operations in the same order on every feature level:
//! bit-identical across thread counts (tested) and, by construction, across feature levels (not
//! tested: one machine runs one level). The exception is [`gemm_into`]: on AVX-512 CPUs it runs
//! the register-tile kernel of the `avx512` module (FMA), elsewhere the gemm crate, which picks
//! an FMA microkernel where the CPU has one (as candle's own matmul does); so matrix products
//! agree across thread counts but not bit-for-bit across CPU generations.

// `multiversion` expands to `unsafe` calls of the feature-specific clones after its runtime
// CPU check; the unsafe code written here is the gemm crate call in `gemm_crate` and the
// AVX-512 intrinsics of the `avx512` module (pointer reads and writes inside bounds checked
// before the loops).
#![allow(unsafe_code)]
// the kernels index several arrays with one loop counter
#![allow(clippy::needless_range_loop)]

use multiversion::multiversion;
use std::mem::MaybeUninit;

// ---------------------------------------------------------------------------------------------
// scalar math that vectorizes
// ---------------------------------------------------------------------------------------------

/// e^x in f32, branch-free so loops over slices vectorize: x = n·ln2 + r with |r| ≤ ln2/2, e^r by
/// its degree-7 Taylor polynomial (relative error < 1e-8 from truncation, ≈ 1 ulp in all), 2ⁿ by
/// the exponent bits. Inputs below −87 give 0 (no subnormals), above 88 saturate at e^88. Every
/// coefficient is a multiplication (a division by a constant is not folded by the compiler and
/// costs a `vdivps` per element).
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
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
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
// gemm
// ---------------------------------------------------------------------------------------------

/// A strided read-only matrix view: element (i, j) at `data[i·rs + j·cs]`.
#[derive(Clone, Copy)]
pub(super) struct Mat<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub rs: usize,
    pub cs: usize,
}

impl Mat<'_> {
    fn covers(&self) -> bool {
        self.rows == 0
            || self.cols == 0
            || (self.rows - 1) * self.rs + (self.cols - 1) * self.cs < self.data.len()
    }
}

/// `dst` (row-major `lhs.rows × rhs.cols`, contiguous) `= dst·[acc] + lhs·rhs`, on the calling
/// thread (callers split rows across threads). The gemm crate's kernel, as candle uses it.
///
/// # Panics
/// If the views do not fit their slices or the shapes do not chain (a caller bug, checked
/// before the unsafe call).
pub(super) fn gemm_into(dst: &mut [f32], lhs: Mat<'_>, rhs: Mat<'_>, acc: bool) {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    assert!(rhs.rows == k && dst.len() == m * n && lhs.covers() && rhs.covers());
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !acc {
            dst.fill(0.0);
        }
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if avx512::available() {
        // SAFETY: the CPU has AVX-512F (checked at run time just above); the shapes and views
        // are checked by the assert above.
        let epi = if acc {
            avx512::Epi::Acc
        } else {
            avx512::Epi::Zero
        };
        unsafe { avx512::gemm(dst.as_mut_ptr(), lhs, rhs, epi) };
        return;
    }
    gemm_crate(dst, lhs, rhs, acc);
}

/// [`gemm_into`] by the gemm crate (shapes checked by the caller).
fn gemm_crate(dst: &mut [f32], lhs: Mat<'_>, rhs: Mat<'_>, acc: bool) {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    assert!(rhs.rows == k && dst.len() == m * n && lhs.covers() && rhs.covers());
    // SAFETY: every index the kernel reads, (i·rs + j·cs) for i < rows, j < cols, lies inside
    // the slice (checked by `covers`), and it writes exactly the m·n contiguous entries of `dst`
    // (checked length), which is borrowed mutably, so nothing aliases it.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            acc,
            lhs.data.as_ptr(),
            lhs.cs as isize,
            lhs.rs as isize,
            rhs.data.as_ptr(),
            rhs.cs as isize,
            rhs.rs as isize,
            if acc { 1.0 } else { 0.0 },
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// AVX-512 register-tile gemm (x86_64 only; [`gemm_into`] uses it when the CPU has AVX-512F).
///
/// Why not the gemm crate here: on stable Rust its f32 microkernel is AVX2 (8 lanes), which
/// caps it at half the FMA throughput of an AVX-512 core; at our shapes (k, n ≤ 256, blocks of
/// 1024 rows) 8 × 32 register tiles run the linear layers' three products ≈ 1.6× faster
/// (criterion `fused_ops_spatial/linear_*`, docs/BENCHMARKS.md).
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::Mat;
    use std::arch::x86_64::*;

    /// Rows of a tile: 8 × 2 accumulators are 16 of the 32 zmm registers.
    const MR: usize = 8;
    /// Columns of a tile: two zmm registers of 16 f32.
    const NR: usize = 32;
    /// Inner indices per block: a 256 × 32 panel of B is 32 KiB, inside L1.
    const KC: usize = 256;

    /// Whether the CPU runs this kernel (cached by the standard library's detection).
    pub(super) fn available() -> bool {
        std::arch::is_x86_feature_detected!("avx512f")
    }

    /// Lane masks of the two column vectors of a tile `width` ≤ 32 columns wide.
    fn masks(width: usize) -> [u16; 2] {
        let m = |w: usize| if w >= 16 { u16::MAX } else { (1u16 << w) - 1 };
        [m(width), m(width.saturating_sub(16))]
    }

    /// What a tile adds to A·B as it stores C: nothing, C's old value, a bias row, or a bias row
    /// plus a residual matrix laid out as C (`(residual + bias) + A·B`, the order of the
    /// prefilled rows of the gemm crate path, so both paths add the same way).
    #[derive(Clone, Copy)]
    pub(super) enum Epi {
        /// C = A·B.
        Zero,
        /// C += A·B.
        Acc,
        /// C = bias + A·B; the pointer is at the tile's first column.
        Bias(*const f32),
        /// C = (residual + bias) + A·B; pointers at the tile's first column / entry.
        BiasRes(*const f32, *const f32),
    }

    /// One R × (16·W) tile of C = A·B (+ the epilogue `epi`): the accumulators stay in
    /// registers for the whole k loop, A's entries are broadcast from where they lie, B is a
    /// packed panel (row stride 32, zero-padded). Each entry sums its k products in order
    /// p = 0, 1, … with FMA, so the result depends neither on the tiling nor on the thread
    /// count.
    ///
    /// # Safety
    /// AVX-512F; `a + i·ars + p·acs` readable for i < R, p < k; `panel` holds k·32 floats;
    /// `c + i·ldc + lane` writable (and readable for `Acc`) for i < R and the lanes set in
    /// `mask`; the epilogue's bias readable at those lanes, its residual at `i·ldc + lane`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn tile<const R: usize, const W: usize>(
        a: *const f32,
        ars: usize,
        acs: usize,
        panel: *const f32,
        k: usize,
        c: *mut f32,
        ldc: usize,
        mask: [u16; 2],
        epi: Epi,
    ) {
        unsafe {
            let mut t = [[_mm512_setzero_ps(); W]; R];
            let mut rows = [a; R];
            for (i, r) in rows.iter_mut().enumerate() {
                *r = a.add(i * ars);
            }
            for p in 0..k {
                let mut bv = [_mm512_setzero_ps(); W];
                for (w, v) in bv.iter_mut().enumerate() {
                    *v = _mm512_loadu_ps(panel.add(p * NR + 16 * w));
                }
                for i in 0..R {
                    let av = _mm512_set1_ps(*rows[i].add(p * acs));
                    for w in 0..W {
                        t[i][w] = _mm512_fmadd_ps(av, bv[w], t[i][w]);
                    }
                }
            }
            for i in 0..R {
                for w in 0..W {
                    let (off, m) = (i * ldc + 16 * w, mask[w]);
                    let v = match epi {
                        Epi::Zero => t[i][w],
                        Epi::Acc => _mm512_add_ps(_mm512_maskz_loadu_ps(m, c.add(off)), t[i][w]),
                        Epi::Bias(b) => {
                            _mm512_add_ps(_mm512_maskz_loadu_ps(m, b.add(16 * w)), t[i][w])
                        }
                        Epi::BiasRes(b, r) => {
                            let rb = _mm512_add_ps(
                                _mm512_maskz_loadu_ps(m, r.add(off)),
                                _mm512_maskz_loadu_ps(m, b.add(16 * w)),
                            );
                            _mm512_add_ps(rb, t[i][w])
                        }
                    };
                    _mm512_mask_storeu_ps(c.add(off), m, v);
                }
            }
        }
    }

    /// Dispatches a tile of `rows` ≤ 8 rows (a const generic per row count).
    ///
    /// # Safety
    /// As [`tile`], for R = `rows`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn tile_rows<const W: usize>(
        rows: usize,
        a: *const f32,
        ars: usize,
        acs: usize,
        panel: *const f32,
        k: usize,
        c: *mut f32,
        ldc: usize,
        mask: [u16; 2],
        epi: Epi,
    ) {
        unsafe {
            match rows {
                8 => tile::<8, W>(a, ars, acs, panel, k, c, ldc, mask, epi),
                7 => tile::<7, W>(a, ars, acs, panel, k, c, ldc, mask, epi),
                6 => tile::<6, W>(a, ars, acs, panel, k, c, ldc, mask, epi),
                5 => tile::<5, W>(a, ars, acs, panel, k, c, ldc, mask, epi),
                4 => tile::<4, W>(a, ars, acs, panel, k, c, ldc, mask, epi),
                3 => tile::<3, W>(a, ars, acs, panel, k, c, ldc, mask, epi),
                2 => tile::<2, W>(a, ars, acs, panel, k, c, ldc, mask, epi),
                _ => tile::<1, W>(a, ars, acs, panel, k, c, ldc, mask, epi),
            }
        }
    }

    /// C (`dst`, row-major m × n) = A·B + the epilogue: for each block of ≤ 256 inner indices
    /// and each panel of 32 columns of B (copied contiguous and zero-padded: ≤ 32 KiB, it stays
    /// in L1, and strided or transposed B and 1 KiB row strides cost nothing in the loop),
    /// 8-row tiles down A; the last columns by lane masks. The first inner block applies
    /// `epi`, the later ones accumulate into C (a fixed order, so still independent of the
    /// thread count). Every one of the m·n entries is stored by the first inner block, so `dst`
    /// may start uninitialized unless `epi` is `Acc`.
    ///
    /// # Safety
    /// The CPU has AVX-512F; k ≥ 1; `dst` is valid for writes of m·n floats (and reads, for
    /// `Acc`); `lhs`/`rhs` cover their views and chain (the checks of [`super::gemm_into`]);
    /// a `Bias` pointer holds n floats, a `BiasRes` residual m·n (row-major like C).
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn gemm(dst: *mut f32, lhs: Mat<'_>, rhs: Mat<'_>, epi: Epi) {
        let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
        let mut panel = vec![0f32; k.min(KC) * NR];
        let mut p0 = 0;
        while p0 < k {
            let kc = (k - p0).min(KC);
            let epi = if p0 > 0 { Epi::Acc } else { epi };
            let mut j0 = 0;
            while j0 < n {
                let width = (n - j0).min(NR);
                for (p, row) in panel.chunks_exact_mut(NR).take(kc).enumerate() {
                    let (used, pad) = row.split_at_mut(width);
                    let start = (p0 + p) * rhs.rs + j0 * rhs.cs;
                    if rhs.cs == 1 {
                        used.copy_from_slice(&rhs.data[start..start + width]);
                    } else {
                        for (j, v) in used.iter_mut().enumerate() {
                            *v = rhs.data[start + j * rhs.cs];
                        }
                    }
                    pad.fill(0.0);
                }
                let mask = masks(width);
                let mut i0 = 0;
                while i0 < m {
                    let rows = (m - i0).min(MR);
                    // SAFETY: rows i0..i0+rows < m and inner indices p0..p0+kc ≤ k lie in `lhs`
                    // (it covers its view); the panel holds ≥ kc·32 floats; the stored lanes
                    // j0..j0+width ≤ n of rows < m lie in `dst` (m·n floats), and so do the
                    // bias (n) and residual (m·n) lanes the epilogue reads.
                    unsafe {
                        let a = lhs.data.as_ptr().add(i0 * lhs.rs + p0 * lhs.cs);
                        let c = dst.add(i0 * n + j0);
                        let e = match epi {
                            Epi::Bias(b) => Epi::Bias(b.add(j0)),
                            Epi::BiasRes(b, r) => Epi::BiasRes(b.add(j0), r.add(i0 * n + j0)),
                            other => other,
                        };
                        let b = panel.as_ptr();
                        let (rs, cs) = (lhs.rs, lhs.cs);
                        if width > 16 {
                            tile_rows::<2>(rows, a, rs, cs, b, kc, c, n, mask, e);
                        } else {
                            tile_rows::<1>(rows, a, rs, cs, b, kc, c, n, mask, e);
                        }
                    }
                    i0 += rows;
                }
                j0 += NR;
            }
            p0 += kc;
        }
    }
}

/// `x·w + bias (+ residual)` for row-major `x` `[rows, inp]` and `w` `[inp, out]`: a new
/// row-major `[rows, out]` vector, fixed blocks of `block` rows in parallel. With AVX-512 the
/// tile kernel stores each output entry once, bias and residual added as the tiles are stored
/// (no zero fill, no prefill pass: the output is written by the kernel only); elsewhere the
/// rows start as `residual + bias` and the gemm crate accumulates into them.
///
/// # Panics
/// If the shapes do not chain or `inp == 0` (a caller bug: `linear_fwd` checks them first).
pub(super) fn linear_rows(
    x: &[f32],
    w: &[f32],
    bias: &[f32],
    residual: Option<&[f32]>,
    inp: usize,
    out: usize,
    block: usize,
) -> Vec<f32> {
    use rayon::prelude::*;
    assert!(inp > 0 && out > 0 && block > 0);
    let rows = x.len() / inp;
    assert!(x.len() == rows * inp && w.len() == inp * out && bias.len() == out);
    assert!(residual.is_none_or(|r| r.len() == rows * out));
    let mat = |data, rows, cols| Mat {
        data,
        rows,
        cols,
        rs: cols,
        cs: 1,
    };
    #[cfg(target_arch = "x86_64")]
    if avx512::available() {
        let mut y: Vec<f32> = Vec::with_capacity(rows * out);
        y.spare_capacity_mut()[..rows * out]
            .par_chunks_mut(out * block)
            .zip(x.par_chunks(inp * block))
            .enumerate()
            .for_each(|(bi, (yc, xc))| {
                let r = xc.len() / inp;
                let epi = match residual {
                    Some(rr) => {
                        avx512::Epi::BiasRes(bias.as_ptr(), rr[bi * block * out..].as_ptr())
                    }
                    None => avx512::Epi::Bias(bias.as_ptr()),
                };
                // SAFETY: the CPU has AVX-512F; k = inp ≥ 1; `yc` holds r·out floats (the
                // chunk of the spare capacity) and the views are checked above (x's chunk
                // has r rows of inp, w is inp × out); bias holds out floats and the residual
                // from this block's first row on at least r·out (its length is rows·out).
                unsafe {
                    avx512::gemm(
                        yc.as_mut_ptr().cast::<f32>(),
                        mat(xc, r, inp),
                        mat(w, inp, out),
                        epi,
                    )
                };
            });
        // SAFETY: the gemm stored every one of the rows·out entries (each block's first inner
        // pass stores all of its tiles, see `avx512::gemm`), so the first rows·out floats
        // of the capacity are initialized.
        unsafe { y.set_len(rows * out) };
        return y;
    }
    let mut y = Vec::with_capacity(rows * out);
    match residual {
        Some(r) => {
            for rr in r.chunks_exact(out) {
                y.extend(rr.iter().zip(bias).map(|(a, c)| a + c));
            }
        }
        None => {
            for _ in 0..rows {
                y.extend_from_slice(bias);
            }
        }
    }
    y.par_chunks_mut(out * block)
        .zip(x.par_chunks(inp * block))
        .for_each(|(yc, xc)| {
            let r = xc.len() / inp;
            gemm_crate(yc, mat(xc, r, inp), mat(w, inp, out), true);
        });
    y
}

// ---------------------------------------------------------------------------------------------
// GELU
// ---------------------------------------------------------------------------------------------

/// y = GELU(z) = 0.5·z·(1 + erf(z/√2)), elementwise.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
fn gelu(z: &[f32], y: &mut [MaybeUninit<f32>]) {
    assert_eq!(z.len(), y.len());
    for (o, &x) in y.iter_mut().zip(z) {
        o.write(0.5 * x * (1.0 + erf_f32(x * FRAC_1_SQRT_2)));
    }
}

/// dx = dy · GELU'(z) = dy · (Φ(z) + z·φ(z)), elementwise.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
fn gelu_grad(z: &[f32], dy: &[f32], dx: &mut [MaybeUninit<f32>]) {
    assert!(z.len() == dx.len() && dy.len() == dx.len());
    for ((d, &x), &g) in dx.iter_mut().zip(z).zip(dy) {
        let cdf = 0.5 * (1.0 + erf_f32(x * FRAC_1_SQRT_2));
        let pdf = INV_SQRT_2PI * exp_f32(-0.5 * x * x);
        d.write(g * (cdf + x * pdf));
    }
}

/// A new vector of `n` floats, `fill` run on fixed chunks of `chunk` floats of it in parallel
/// (with the chunk index); no zero fill.
///
/// # Safety
/// `fill` must write every element of the chunk it is given.
unsafe fn new_par(
    n: usize,
    chunk: usize,
    fill: impl Fn(usize, &mut [MaybeUninit<f32>]) + Sync,
) -> Vec<f32> {
    use rayon::prelude::*;
    let mut y: Vec<f32> = Vec::with_capacity(n);
    y.spare_capacity_mut()[..n]
        .par_chunks_mut(chunk.max(1))
        .enumerate()
        .for_each(|(i, c)| fill(i, c));
    // SAFETY: the chunks cover the first n floats of the capacity, and `fill` wrote every
    // element of each (the caller's contract).
    unsafe { y.set_len(n) };
    y
}

/// Rows of `m` tokens of width `d` picked from rows of `c` tokens of `x` by `src`
/// ([`super::NO_TOKEN`] = a zero token), one parallel task per row, into a new vector: every slot is written once,
/// as a copy or as zeros.
///
/// # Panics
/// If the lengths do not match or an index is ≥ `c` (a caller bug: `TakeTokens` checks them).
pub(super) fn gather_tokens(x: &[f32], src: &[u32], c: usize, m: usize, d: usize) -> Vec<f32> {
    let r = src.len() / m.max(1);
    assert!(m > 0 && d > 0 && src.len() == r * m && x.len() == r * c * d);
    assert!(
        src.iter()
            .all(|&j| j == super::NO_TOKEN || (j as usize) < c)
    );
    // SAFETY: output chunk i is row i (m·d floats) and every one of its m slots of d floats is
    // written below, by a copy or a fill.
    unsafe {
        new_par(r * m * d, m * d, |row, y| {
            let xr = &x[row * c * d..(row + 1) * c * d];
            for (slot, &j) in y.chunks_mut(d).zip(&src[row * m..(row + 1) * m]) {
                if j == super::NO_TOKEN {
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

/// GELU of every element of `z`, in parallel chunks of `chunk`, into a new vector.
pub(super) fn gelu_vec(z: &[f32], chunk: usize) -> Vec<f32> {
    let chunk = chunk.max(1);
    // SAFETY: chunk i of the output has the length of chunk i of z (same chunk size, same
    // total), and `gelu` writes every element of its output (it asserts equal lengths).
    unsafe {
        new_par(z.len(), chunk, |i, y| {
            gelu(&z[i * chunk..i * chunk + y.len()], y)
        })
    }
}

/// dy · GELU'(z) elementwise, in parallel chunks of `chunk`, into a new vector.
///
/// # Panics
/// If `z` and `dy` differ in length (a caller bug).
pub(super) fn gelu_grad_vec(z: &[f32], dy: &[f32], chunk: usize) -> Vec<f32> {
    assert_eq!(z.len(), dy.len());
    let chunk = chunk.max(1);
    // SAFETY: as in `gelu_vec`; `gelu_grad` writes every element of its output.
    unsafe {
        new_par(z.len(), chunk, |i, dx| {
            let r = i * chunk..i * chunk + dx.len();
            gelu_grad(&z[r.clone()], &dy[r], dx)
        })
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
fn layer_norm_rows(x: &[f32], g: &[f32], b: &[f32], eps: f32, y: &mut [MaybeUninit<f32>]) {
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

/// Layer norm of the rows of `x` (width `g.len()`), in parallel blocks of `rows` rows, into a
/// new vector.
///
/// # Panics
/// If `x` is not whole rows or `b` does not match `g` (a caller bug).
pub(super) fn layer_norm_vec(x: &[f32], g: &[f32], b: &[f32], eps: f32, rows: usize) -> Vec<f32> {
    let d = g.len();
    assert!(d > 0 && b.len() == d && x.len().is_multiple_of(d));
    let chunk = d * rows.max(1);
    // SAFETY: output chunk i has the length of input chunk i (whole rows, as chunk is a
    // multiple of d), and `layer_norm_rows` writes every element of its output.
    unsafe {
        new_par(x.len(), chunk, |i, y| {
            layer_norm_rows(&x[i * chunk..i * chunk + y.len()], g, b, eps, y)
        })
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
    let (pg, pb) = part.split_at_mut(d);
    let (pg, pb) = (&mut pg[..d], &mut pb[..d]);
    for ((dxr, xr), gr) in dx.chunks_mut(d).zip(x.chunks(d)).zip(dy.chunks(d)) {
        let (mean, rstd) = row_moments(xr, eps);
        // zipped iterators: no bounds checks, so the loops vectorize
        for ((((xh, gyv), &xv), &dyv), &gv) in xhat.iter_mut().zip(&mut gy).zip(xr).zip(gr).zip(g) {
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

/// Batch rows processed together, one per SIMD lane: with n ≤ 20 tokens and 16-wide heads the
/// per-row loops are too short to vectorize, so the kernels work on a transposed block
/// (structure of arrays) and every inner loop runs across the rows of the block.
pub(super) const LANES: usize = 16;
type V = [f32; LANES];
const ZERO: V = [0.0; LANES];

/// `dst[t·dh + c][l] = src[l][t·width + off + c]`: one head's `[n, dh]` slice of `lanes` rows of
/// width `width`, transposed into lanes (padding lanes keep their zeros).
#[inline(always)]
fn load_head(dst: &mut [V], src: &[f32], lanes: usize, n: usize, width: usize, off: usize) {
    let dh = dst.len() / n;
    for l in 0..lanes {
        let row = &src[l * n * width..(l + 1) * n * width];
        for t in 0..n {
            for (c, &v) in row[t * width + off..t * width + off + dh]
                .iter()
                .enumerate()
            {
                dst[t * dh + c][l] = v;
            }
        }
    }
}

/// The inverse of [`load_head`]: writes lane `l` of `src` `[n·dh]` into row `l` of `dst`.
#[inline(always)]
fn store_head(dst: &mut [f32], src: &[V], lanes: usize, n: usize, width: usize, off: usize) {
    let dh = src.len() / n;
    for l in 0..lanes {
        let row = &mut dst[l * n * width..(l + 1) * n * width];
        for t in 0..n {
            for (c, o) in row[t * width + off..t * width + off + dh]
                .iter_mut()
                .enumerate()
            {
                *o = src[t * dh + c][l];
            }
        }
    }
}

/// s += x ⊙ y over one lane vector. Written over runtime-length slices: with the constant
/// 16 LLVM unrolls this loop fully and then vectorizes the loop *around* it across the lanes'
/// stride with gathers; a loop it cannot unroll stays the innermost one and becomes one vector
/// operation.
#[inline(always)]
fn lane_fma(s: &mut V, x: &V, y: &V, lanes: usize) {
    for ((o, a), b) in s[..lanes].iter_mut().zip(&x[..lanes]).zip(&y[..lanes]) {
        *o += a * b;
    }
}

/// Σ_c a_c ⊙ b_c over two `[dh]` lane slices.
#[inline(always)]
fn lane_dot(a: &[V], b: &[V]) -> V {
    let lanes = std::hint::black_box(LANES);
    let mut s = ZERO;
    for (x, y) in a.iter().zip(b) {
        lane_fma(&mut s, x, y, lanes);
    }
    s
}

/// y_c += a ⊙ x_c over `[dh]` lane slices.
#[inline(always)]
fn lane_axpy(a: &V, x: &[V], y: &mut [V]) {
    let lanes = std::hint::black_box(LANES);
    for (o, v) in y.iter_mut().zip(x) {
        lane_fma(o, a, v, lanes);
    }
}

/// Transposed work space of one block of batch rows, one head at a time.
struct LaneBlock {
    n: usize,
    dh: usize,
    causal: bool,
    /// the head's q, k, v `[n·dh]` lanes
    q: Vec<V>,
    k: Vec<V>,
    v: Vec<V>,
    /// exponentials, weights (head-independent), probabilities `[n·n]`; denominators `[n]`
    e: Vec<V>,
    w: Vec<V>,
    a: Vec<V>,
    den: Vec<V>,
}

impl LaneBlock {
    /// The key-keep weights of `lanes` rows (`keep` `[lanes, n]`): w[i, j] = keep[j] off the
    /// diagonal, 1 on it, 0 above it when causal; padding lanes get weight 1 (finite, unused).
    #[inline(always)]
    fn new(sh: &AttnShape, keep: Option<&[f32]>, lanes: usize) -> Self {
        let (n, dh) = (sh.n, sh.dh());
        let mut w = vec![[1.0; LANES]; n * n];
        for i in 0..n {
            for j in 0..n {
                let wij = &mut w[i * n + j];
                if sh.causal && j > i {
                    *wij = ZERO;
                } else if let (true, Some(kp)) = (j != i, keep) {
                    for l in 0..lanes {
                        wij[l] = kp[l * n + j];
                    }
                }
            }
        }
        LaneBlock {
            n,
            dh,
            causal: sh.causal,
            q: vec![ZERO; n * dh],
            k: vec![ZERO; n * dh],
            v: vec![ZERO; n * dh],
            e: vec![ZERO; n * n],
            w,
            a: vec![ZERO; n * n],
            den: vec![ZERO; n],
        }
    }

    fn jmax(&self, i: usize) -> usize {
        if self.causal { i + 1 } else { self.n }
    }

    /// Loads head `h` of `qkv` (`[lanes, n, 3·dim]`) and computes its policy softmax: scores
    /// q·k/√d_h, the row max over the entries that carry weight, exponentials clamped at 80
    /// above it, probabilities, denominators (+1e-20).
    #[inline(always)]
    fn head(&mut self, sh: &AttnShape, qkv: &[f32], lanes: usize, h: usize) {
        let (n, dh, dim) = (self.n, self.dh, sh.dim);
        load_head(&mut self.q, qkv, lanes, n, 3 * dim, h * dh);
        load_head(&mut self.k, qkv, lanes, n, 3 * dim, dim + h * dh);
        load_head(&mut self.v, qkv, lanes, n, 3 * dim, 2 * dim + h * dh);
        let scale = sh.scale();
        for i in 0..n {
            let jmax = self.jmax(i);
            let qi = &self.q[i * dh..(i + 1) * dh];
            let mut m = [f32::NEG_INFINITY; LANES];
            for j in 0..jmax {
                let mut s = lane_dot(qi, &self.k[j * dh..(j + 1) * dh]);
                let w = &self.w[i * n + j];
                for l in 0..LANES {
                    s[l] *= scale;
                    if w[l] > 0.0 && s[l] > m[l] {
                        m[l] = s[l];
                    }
                }
                self.e[i * n + j] = s;
            }
            let mut den = ZERO;
            for (e, w) in self.e[i * n..i * n + jmax]
                .iter_mut()
                .zip(&self.w[i * n..i * n + jmax])
            {
                for l in 0..LANES {
                    e[l] = exp_f32((e[l] - m[l]).min(80.0));
                    den[l] += e[l] * w[l];
                }
            }
            for d in den.iter_mut() {
                *d += 1e-20;
            }
            for ((a, e), w) in self.a[i * n..i * n + jmax]
                .iter_mut()
                .zip(&self.e[i * n..i * n + jmax])
                .zip(&self.w[i * n..i * n + jmax])
            {
                for l in 0..LANES {
                    a[l] = e[l] * w[l] / den[l];
                }
            }
            self.den[i] = den;
        }
    }
}

/// Attention output `y` `[lanes, n, dim]` of a block of batch rows from their `qkv`
/// `[lanes, n, 3·dim]` and key-keep weights `keep` `[lanes, n]`.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
pub(super) fn attention_block(
    sh: &AttnShape,
    qkv: &[f32],
    keep: Option<&[f32]>,
    lanes: usize,
    y: &mut [f32],
) {
    let (n, dim, dh) = (sh.n, sh.dim, sh.dh());
    let mut blk = LaneBlock::new(sh, keep, lanes);
    let mut out = vec![ZERO; n * dh];
    for h in 0..sh.heads {
        blk.head(sh, qkv, lanes, h);
        out.fill(ZERO);
        for i in 0..n {
            let oi = &mut out[i * dh..(i + 1) * dh];
            for j in 0..blk.jmax(i) {
                lane_axpy(&blk.a[i * n + j], &blk.v[j * dh..(j + 1) * dh], oi);
            }
        }
        store_head(y, &out, lanes, n, dim, h * dh);
    }
}

/// Gradients of a block of batch rows into `ob` `[lanes, n, 3·dim + 1]` (per token dq, dk,
/// dv, dkeep) from the upstream `dy` `[lanes, n, dim]`.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
pub(super) fn attention_block_bwd(
    sh: &AttnShape,
    qkv: &[f32],
    keep: Option<&[f32]>,
    dy: &[f32],
    lanes: usize,
    ob: &mut [f32],
) {
    let (n, dim, dh) = (sh.n, sh.dim, sh.dh());
    let st = 3 * dim + 1;
    let scale = sh.scale();
    let mut blk = LaneBlock::new(sh, keep, lanes);
    let mut g = vec![ZERO; n * dh];
    let (mut dq, mut dk, mut dv) = (vec![ZERO; n * dh], vec![ZERO; n * dh], vec![ZERO; n * dh]);
    let mut dkeep = vec![ZERO; n];
    let mut da = vec![ZERO; n];
    for h in 0..sh.heads {
        blk.head(sh, qkv, lanes, h);
        load_head(&mut g, dy, lanes, n, dim, h * dh);
        dq.fill(ZERO);
        dk.fill(ZERO);
        dv.fill(ZERO);
        for i in 0..n {
            let jmax = blk.jmax(i);
            let gi = &g[i * dh..(i + 1) * dh];
            // dA_ij = dy_i · v_j, and the row's Σ_j dA_ij a_ij
            let mut rowdot = ZERO;
            for j in 0..jmax {
                let acc = lane_dot(gi, &blk.v[j * dh..(j + 1) * dh]);
                let a = &blk.a[i * n + j];
                for l in 0..LANES {
                    rowdot[l] += acc[l] * a[l];
                }
                da[j] = acc;
            }
            let den = blk.den[i];
            for j in 0..jmax {
                let (a, e, w) = (&blk.a[i * n + j], &blk.e[i * n + j], &blk.w[i * n + j]);
                // a = e·w/den: ∂/∂num = (dA − Σ dA·a)/den
                let mut dnum = ZERO;
                let mut ds = ZERO;
                for l in 0..LANES {
                    dnum[l] = (da[j][l] - rowdot[l]) / den[l];
                    ds[l] = dnum[l] * w[l] * e[l] * scale;
                }
                if j != i && keep.is_some() {
                    for l in 0..LANES {
                        dkeep[j][l] += dnum[l] * e[l];
                    }
                }
                lane_axpy(a, gi, &mut dv[j * dh..(j + 1) * dh]);
                lane_axpy(
                    &ds,
                    &blk.k[j * dh..(j + 1) * dh],
                    &mut dq[i * dh..(i + 1) * dh],
                );
                lane_axpy(
                    &ds,
                    &blk.q[i * dh..(i + 1) * dh],
                    &mut dk[j * dh..(j + 1) * dh],
                );
            }
        }
        store_head(ob, &dq, lanes, n, st, h * dh);
        store_head(ob, &dk, lanes, n, st, dim + h * dh);
        store_head(ob, &dv, lanes, n, st, 2 * dim + h * dh);
    }
    store_head(ob, &dkeep, lanes, n, st, 3 * dim);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: u64, n: usize) -> Vec<f32> {
        let mut x = seed;
        (0..n)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((x >> 40) as f32 / (1u64 << 24) as f32) - 0.5
            })
            .collect()
    }

    fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0f32, f32::max)
    }

    #[test]
    fn gemm_into_matches_the_gemm_crate_on_every_tile_edge() {
        // m, k, n straddle the 8-row and 16/32-column tiles; A plain and transposed, B plain
        // and transposed (the three products of the linear op), with and without accumulation
        for &(m, k, n) in &[
            (8, 64, 32),
            (13, 7, 50),
            (1, 3, 16),
            (1030, 64, 192),
            (9, 1, 17),
        ] {
            for &(ta, tb, acc) in &[
                (false, false, true),
                (false, true, false),
                (true, false, false),
            ] {
                let a = lcg(1 + m as u64, m * k);
                let b = lcg(7 + n as u64, k * n);
                let lhs = if ta {
                    Mat {
                        data: &a,
                        rows: m,
                        cols: k,
                        rs: 1,
                        cs: m,
                    }
                } else {
                    Mat {
                        data: &a,
                        rows: m,
                        cols: k,
                        rs: k,
                        cs: 1,
                    }
                };
                let rhs = if tb {
                    Mat {
                        data: &b,
                        rows: k,
                        cols: n,
                        rs: 1,
                        cs: k,
                    }
                } else {
                    Mat {
                        data: &b,
                        rows: k,
                        cols: n,
                        rs: n,
                        cs: 1,
                    }
                };
                let init = lcg(99, m * n);
                let (mut ours, mut reference) = (init.clone(), init);
                gemm_into(&mut ours, lhs, rhs, acc);
                gemm_crate(&mut reference, lhs, rhs, acc);
                // both sum k ≤ 64 products of |·| ≤ 0.25 (plus |init| ≤ 0.5) in f32, in
                // different orders: each within (k + 1)·2⁻²⁴·(k/4 + 0.5) ≈ 6.4e-5 of the exact
                // value in the worst case, so 1.3e-4 apart; a wrong index or a missed entry is
                // off by O(0.1)
                let worst = max_abs_diff(&ours, &reference);
                assert!(worst < 1.3e-4, "m {m} k {k} n {n} ta {ta} tb {tb}: {worst}");
            }
        }
    }

    #[test]
    fn linear_rows_writes_every_entry_with_bias_and_residual() {
        // blocks of 16 rows (so several parallel blocks and a ragged last one), tile edges in
        // both dimensions; against rows prefilled with residual + bias and the gemm crate
        for &(rows, inp, out) in &[(37, 64, 50), (16, 7, 32), (5, 300, 17)] {
            let x = lcg(3, rows * inp);
            let w = lcg(4, inp * out);
            let bias: Vec<f32> = lcg(5, out).iter().map(|v| v + 2.0).collect();
            let res = lcg(6, rows * out);
            for residual in [None, Some(&res[..])] {
                let ours = linear_rows(&x, &w, &bias, residual, inp, out, 16);
                let mut reference: Vec<f32> = match residual {
                    Some(r) => r
                        .chunks(out)
                        .flat_map(|rr| rr.iter().zip(&bias).map(|(a, c)| a + c))
                        .collect(),
                    None => bias.iter().cycle().take(rows * out).copied().collect(),
                };
                let xm = Mat {
                    data: &x,
                    rows,
                    cols: inp,
                    rs: inp,
                    cs: 1,
                };
                let wm = Mat {
                    data: &w,
                    rows: inp,
                    cols: out,
                    rs: out,
                    cs: 1,
                };
                gemm_crate(&mut reference, xm, wm, true);
                assert_eq!(ours.len(), reference.len());
                // the bias (≥ 1.5) keeps every expected entry away from zero, so an entry the
                // kernel never wrote is off by ≥ 1; both sides sum ≤ 300 products of |·| ≤ 0.25
                // (plus bias and residual, |·| ≤ 3) in different orders: each within
                // 302·2⁻²⁴·78 ≈ 1.4e-3 of the exact value in the worst case, so 2.8e-3 apart
                let worst = max_abs_diff(&ours, &reference);
                assert!(worst < 2.8e-3, "{rows}×{inp}→{out}: {worst}");
            }
        }
    }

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
