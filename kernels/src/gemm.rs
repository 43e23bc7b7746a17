//! Matrix products `C = [C +] A·B` for the linear layers, by level: the AVX-512 register tiles
//! (`avx512.rs`), the gemm crate's kernel (as candle's own matmul uses it), or a blocked scalar
//! gemm. Callers split rows across threads; every product here runs on the calling thread, and
//! each output entry sums its k products in one fixed order, so results never depend on the
//! thread count. Across levels they differ by rounding only (the gemm crate and the tiles use
//! FMA and their own inner orders), within the bound the tests state.

use crate::dispatch::{Isa, Level};
#[cfg(target_arch = "x86_64")]
use crate::{avx512, uninit::new_par};
use rayon::prelude::*;

/// A strided read-only matrix view: element (i, j) at `data[i·rs + j·cs]`.
#[derive(Clone, Copy)]
pub(crate) struct Mat<'a> {
    /// The values.
    pub data: &'a [f32],
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// Row stride.
    pub rs: usize,
    /// Column stride.
    pub cs: usize,
}

impl<'a> Mat<'a> {
    /// A row-major `rows × cols` view of `data`.
    pub(crate) fn rows(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Mat {
            data,
            rows,
            cols,
            rs: cols,
            cs: 1,
        }
    }

    /// Whether every (i, j) of the view indexes inside `data`.
    pub(crate) fn covers(&self) -> bool {
        self.rows == 0
            || self.cols == 0
            || (self.rows - 1) * self.rs + (self.cols - 1) * self.cs < self.data.len()
    }
}

/// `dst` (row-major `lhs.rows × rhs.cols`, contiguous) `= dst·[acc] + lhs·rhs`, on the calling
/// thread, by the gemm of level `isa`.
///
/// # Panics
/// If the views do not fit their slices or the shapes do not chain (a caller bug, checked
/// before any unsafe call).
pub(crate) fn gemm_into(isa: Isa, dst: &mut [f32], lhs: Mat<'_>, rhs: Mat<'_>, acc: bool) {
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
    match isa.level() {
        Level::Scalar => gemm_scalar(dst, lhs, rhs, acc),
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 => {
            let epi = if acc {
                avx512::Epi::Acc
            } else {
                avx512::Epi::Zero
            };
            // SAFETY: the CPU has AVX-512F (an `Isa` at `Avx512` is made only after detecting
            // it); k ≥ 1; `dst` holds m·n floats and is borrowed mutably; the views cover
            // their slices and chain (the assert above).
            unsafe { avx512::gemm(dst.as_mut_ptr(), lhs, rhs, epi) };
        }
        _ => gemm_crate(dst, lhs, rhs, acc),
    }
}

/// [`gemm_into`] by the gemm crate.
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

/// Columns of B per packed panel of the scalar gemm.
const SCALAR_NB: usize = 64;
/// Inner indices per packed panel: 256 × 64 floats = 64 KiB.
const SCALAR_KB: usize = 256;

/// [`gemm_into`] in portable Rust: for each panel of ≤ 256 × 64 entries of B (copied
/// contiguous, so strided or transposed B reads sequentially), every row of C adds a·B-row for
/// each of its inner indices in order. Each entry sums its products p = 0, 1, … onto its start
/// value (0 or C), one rounding per multiply and per add (no FMA).
fn gemm_scalar(dst: &mut [f32], lhs: Mat<'_>, rhs: Mat<'_>, acc: bool) {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    assert!(rhs.rows == k && dst.len() == m * n && lhs.covers() && rhs.covers());
    if !acc {
        dst.fill(0.0);
    }
    let mut panel = vec![0f32; k.min(SCALAR_KB) * n.min(SCALAR_NB)];
    for j0 in (0..n).step_by(SCALAR_NB) {
        let nb = (n - j0).min(SCALAR_NB);
        for p0 in (0..k).step_by(SCALAR_KB) {
            let kb = (k - p0).min(SCALAR_KB);
            for (p, row) in panel.chunks_exact_mut(nb).take(kb).enumerate() {
                let start = (p0 + p) * rhs.rs + j0 * rhs.cs;
                for (j, v) in row.iter_mut().enumerate() {
                    *v = rhs.data[start + j * rhs.cs];
                }
            }
            for i in 0..m {
                let c = &mut dst[i * n + j0..i * n + j0 + nb];
                for (p, b) in panel.chunks_exact(nb).take(kb).enumerate() {
                    let a = lhs.data[i * lhs.rs + (p0 + p) * lhs.cs];
                    for (o, &bv) in c.iter_mut().zip(b) {
                        *o += a * bv;
                    }
                }
            }
        }
    }
}

/// `x·w + bias (+ residual)` for row-major `x` `[rows, inp]` and `w` `[inp, out]`: a new
/// row-major `[rows, out]` vector, fixed blocks of `block` rows in parallel. At
/// [`Level::Avx512`] the tile kernel stores each output entry once, bias and residual added as
/// the tiles are stored (no zero fill, no prefill pass); at the other levels the rows start as
/// `residual + bias` and the gemm accumulates into them (the same additions in the same order).
///
/// # Panics
/// If the shapes do not chain or `inp == 0` (a caller bug: `linear_fwd` checks them first).
#[allow(clippy::too_many_arguments)]
pub(crate) fn linear_rows(
    isa: Isa,
    x: &[f32],
    w: &[f32],
    bias: &[f32],
    residual: Option<&[f32]>,
    inp: usize,
    out: usize,
    block: usize,
) -> Vec<f32> {
    assert!(inp > 0 && out > 0 && block > 0);
    let rows = x.len() / inp;
    assert!(x.len() == rows * inp && w.len() == inp * out && bias.len() == out);
    assert!(residual.is_none_or(|r| r.len() == rows * out));
    #[cfg(target_arch = "x86_64")]
    if isa.level() == Level::Avx512 {
        let fill = |bi: usize, yc: &mut [std::mem::MaybeUninit<f32>]| {
            let xc = &x[bi * block * inp..(bi * block * inp + yc.len() / out * inp)];
            let r = xc.len() / inp;
            let epi = match residual {
                Some(rr) => avx512::Epi::BiasRes(bias.as_ptr(), rr[bi * block * out..].as_ptr()),
                None => avx512::Epi::Bias(bias.as_ptr()),
            };
            // SAFETY: the CPU has AVX-512F (the `Isa`); k = inp ≥ 1; `yc` holds r·out
            // floats; x's chunk has r rows of inp and w is inp × out (checked above); bias
            // holds out floats and the residual from this block's first row on at least r·out
            // (its length is rows·out).
            unsafe {
                avx512::gemm(
                    yc.as_mut_ptr().cast::<f32>(),
                    Mat::rows(xc, r, inp),
                    Mat::rows(w, inp, out),
                    epi,
                )
            }
        };
        // SAFETY: chunk bi is rows bi·block.. of the output, r·out floats, and the gemm stores
        // every entry of it (its first inner pass stores all of its tiles, see `avx512::gemm`).
        return unsafe { new_par(rows * out, out * block, fill) };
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
            gemm_into(isa, yc, Mat::rows(xc, r, inp), Mat::rows(w, inp, out), true);
        });
    y
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{gamma, lcg, levels};

    /// |A|·|B| + |C₀|: what the rounding error of each entry of C₀ + A·B is proportional to.
    fn abs_bound(c0: &[f32], lhs: Mat<'_>, rhs: Mat<'_>) -> Vec<f64> {
        let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
        let mut out = vec![0f64; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut s = c0.get(i * n + j).map_or(0.0, |v| f64::from(v.abs()));
                for p in 0..k {
                    let a = f64::from(lhs.data[i * lhs.rs + p * lhs.cs]);
                    s += (a * f64::from(rhs.data[p * rhs.rs + j * rhs.cs])).abs();
                }
                out[i * n + j] = s;
            }
        }
        out
    }

    #[test]
    fn every_level_agrees_with_scalar_and_with_f64_on_every_tile_edge() {
        // m, k, n straddle the 8-row and 16/32-column tiles, the 64-column and 256-index
        // panels of the scalar gemm; A plain and transposed, B plain and transposed (the three
        // products of the linear op), with and without accumulation
        for &(m, k, n) in &[
            (8, 64, 32),
            (13, 7, 50),
            (1, 3, 16),
            (1030, 64, 192),
            (9, 1, 17),
            (5, 300, 70),
        ] {
            for &(ta, tb, acc) in &[
                (false, false, true),
                (false, true, false),
                (true, false, false),
            ] {
                let a = lcg(1 + m as u64, m * k);
                let b = lcg(7 + n as u64, k * n);
                let (ars, acs) = if ta { (1, m) } else { (k, 1) };
                let (brs, bcs) = if tb { (1, k) } else { (n, 1) };
                let lhs = Mat {
                    data: &a,
                    rows: m,
                    cols: k,
                    rs: ars,
                    cs: acs,
                };
                let rhs = Mat {
                    data: &b,
                    rows: k,
                    cols: n,
                    rs: brs,
                    cs: bcs,
                };
                let init = lcg(99, m * n);
                let exact: Vec<f64> = (0..m * n)
                    .map(|ij| {
                        let (i, j) = (ij / n, ij % n);
                        let c0 = if acc { init[ij] as f64 } else { 0.0 };
                        c0 + (0..k)
                            .map(|p| a[i * ars + p * acs] as f64 * b[p * brs + j * bcs] as f64)
                            .sum::<f64>()
                    })
                    .collect();
                let bound = abs_bound(if acc { &init } else { &[] }, lhs, rhs);
                let mut results = Vec::new();
                for isa in levels() {
                    let mut c = init.clone();
                    gemm_into(isa, &mut c, lhs, rhs, acc);
                    // any summation order of k products (plus the start value) lies within
                    // γ_{k+1}·(|C₀| + Σ|a·b|) of the exact sum (Higham, Accuracy and Stability,
                    // eq. 3.5; an FMA only removes roundings); a wrong index or a missed entry
                    // is off by O(0.1)
                    for (ij, (&got, &want)) in c.iter().zip(&exact).enumerate() {
                        let tol = gamma(k + 1) * bound[ij];
                        assert!(
                            (got as f64 - want).abs() <= tol,
                            "{isa:?} m {m} k {k} n {n} ta {ta} tb {tb}: entry {ij} {got} vs {want}"
                        );
                    }
                    results.push(c);
                }
                // so two levels lie within twice that of each other: implied by the above
                assert!(!results.is_empty());
            }
        }
    }

    #[test]
    fn linear_rows_writes_every_entry_with_bias_and_residual_at_every_level() {
        // blocks of 16 rows (so several parallel blocks and a ragged last one), tile edges in
        // both dimensions; against residual + bias + the product in f64
        for &(rows, inp, out) in &[(37, 64, 50), (16, 7, 32), (5, 300, 17)] {
            let x = lcg(3, rows * inp);
            let w = lcg(4, inp * out);
            let bias: Vec<f32> = lcg(5, out).iter().map(|v| v + 2.0).collect();
            let res = lcg(6, rows * out);
            for residual in [None, Some(&res[..])] {
                for isa in levels() {
                    let ours = linear_rows(isa, &x, &w, &bias, residual, inp, out, 16);
                    assert_eq!(ours.len(), rows * out);
                    for (ij, &got) in ours.iter().enumerate() {
                        let (i, j) = (ij / out, ij % out);
                        let r0 = residual.map_or(0.0, |r| r[ij] as f64);
                        let mut abs = r0.abs() + bias[j].abs() as f64;
                        let mut want = r0 + bias[j] as f64;
                        for p in 0..inp {
                            let t = x[i * inp + p] as f64 * w[p * out + j] as f64;
                            want += t;
                            abs += t.abs();
                        }
                        // the bias (≥ 1.5) keeps every expected entry away from zero, so an
                        // entry the kernel never wrote is off by ≥ 1; a sum of inp + 2 terms
                        // is within γ_{inp+2}·Σ|terms| of the exact one
                        let tol = gamma(inp + 2) * abs;
                        assert!(
                            (got as f64 - want).abs() <= tol,
                            "{isa:?} {rows}×{inp}→{out}: entry {ij} {got} vs {want}"
                        );
                    }
                }
            }
        }
    }
}
