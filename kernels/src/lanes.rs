//! The attention kernels of one block of batch rows, transposed so that every inner loop runs
//! across the rows (structure of arrays): the policy softmax, the weighted sum of values, and
//! their gradients. Each lane computes the same IEEE operations in the same order at every
//! level (no contraction into FMA), so the results are bit-identical across levels.

// the kernels index several arrays with one loop counter
#![allow(clippy::needless_range_loop)]

use crate::attention::AttnShape;
use crate::dispatch::multilevel;
use crate::math::exp_f32;

/// Batch rows processed together, one per SIMD lane: with n ≤ 20 tokens and 16-wide heads the
/// per-row loops are too short to vectorize, so the kernels work on a transposed block
/// (structure of arrays) and every inner loop runs across the rows of the block.
pub(crate) const LANES: usize = 16;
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
    /// q·k/√d_h, the row max over the entries that carry weight, exponentials clamped at
    /// [`POLICY_EXP_CAP`](crate::POLICY_EXP_CAP) above it, probabilities, denominators (+1e-20).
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
                    e[l] = exp_f32((e[l] - m[l]).min(crate::POLICY_EXP_CAP));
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

multilevel! {
    /// Attention output `y` `[lanes, n, dim]` of a block of batch rows from their `qkv`
    /// `[lanes, n, 3·dim]` and key-keep weights `keep` `[lanes, n]`.
    pub(crate) fn attention_block(
        isa: Isa,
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
}

multilevel! {
    /// Gradients of a block of batch rows into `ob` `[lanes, n, 3·dim + 1]` (per token dq, dk,
    /// dv, dkeep) from the upstream `dy` `[lanes, n, dim]`.
    pub(crate) fn attention_block_bwd(
        isa: Isa,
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
}
