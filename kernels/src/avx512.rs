//! AVX-512 register-tile gemm (x86_64 only; [`crate::gemm::gemm_into`] uses it at [`crate::Level::Avx512`]).
//!
//! Why not the gemm crate here: on stable Rust its f32 microkernel is AVX2 (8 lanes), which
//! caps it at half the FMA throughput of an AVX-512 core; at our shapes (k, n ≤ 256, blocks of
//! 1024 rows) 8 × 32 register tiles run the linear layers' three products ≈ 1.6× faster
//! (criterion `fused_ops_spatial/linear_*`, docs/BENCHMARKS.md).

// the tiles index several register arrays with one counter
#![allow(clippy::needless_range_loop)]

use crate::gemm::Mat;
use std::arch::x86_64::*;

/// Rows of a tile: 8 × 2 accumulators are 16 of the 32 zmm registers.
const MR: usize = 8;
/// Columns of a tile: two zmm registers of 16 f32.
const NR: usize = 32;
/// Inner indices per block: a 256 × 32 panel of B is 32 KiB, inside L1.
const KC: usize = 256;

/// Lane masks of the two column vectors of a tile `width` ≤ 32 columns wide.
fn masks(width: usize) -> [u16; 2] {
    let m = |w: usize| if w >= 16 { u16::MAX } else { (1u16 << w) - 1 };
    [m(width), m(width.saturating_sub(16))]
}

/// What a tile adds to A·B as it stores C: nothing, C's old value, a bias row, or a bias row
/// plus a residual matrix laid out as C (`(residual + bias) + A·B`, the order of the
/// prefilled rows of the gemm crate path, so both paths add the same way).
#[derive(Clone, Copy)]
pub(crate) enum Epi {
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
                    Epi::Bias(b) => _mm512_add_ps(_mm512_maskz_loadu_ps(m, b.add(16 * w)), t[i][w]),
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
/// `Acc`); `lhs`/`rhs` cover their views and chain (the checks of [`crate::gemm::gemm_into`]);
/// a `Bias` pointer holds n floats, a `BiasRes` residual m·n (row-major like C).
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn gemm(dst: *mut f32, lhs: Mat<'_>, rhs: Mat<'_>, epi: Epi) {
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
