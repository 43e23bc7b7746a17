//! Every kernel level this CPU runs ([`available_levels`]) against the others and against
//! composed candle ops, in values and in the gradient of every input.
//!
//! What must hold: the layer-norm, GELU, attention and token kernels compute the same IEEE
//! operations in the same order at every level, so they must agree bit for bit; the ops with
//! matrix products (linear, linear + GELU, the whole block) run a different gemm per level and
//! must agree within the summation bound of [`tol`]; every level must match the composed
//! candle ops within it; and every level must be bit-identical across thread counts.
//!
//! The level is process-wide, so every test here holds [`LOCK`] while it switches levels.
//! Levels this CPU lacks are skipped with a printed note (on an AVX2 host: scalar vs avx2).

use adacred_kernels::{BlockWeights, Level, NO_TOKEN, available_levels, level, set_level};
use candle_core::{D, DType, Device, Tensor, Var};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::sync::Mutex;

/// Held by every test while it switches the process-wide level.
static LOCK: Mutex<()> = Mutex::new(());

/// `f` at every level this CPU runs, lowest first (the level restored afterwards).
fn at_levels<R>(f: impl Fn() -> R) -> Vec<(Level, R)> {
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    for l in Level::ALL.into_iter().filter(|l| !l.is_available()) {
        eprintln!("note: kernel level {l} is not available on this CPU, not tested");
    }
    let before = level();
    let out = available_levels()
        .into_iter()
        .map(|l| {
            set_level(l).unwrap();
            (l, f())
        })
        .collect();
    set_level(before).unwrap();
    out
}

/// u = 2⁻²⁴, the unit roundoff of f32.
const U: f64 = 5.960_464_477_539_063e-8;

/// Largest |a − b| allowed between two f32 evaluations of the same formula, relative to the
/// larger of 1 and the largest |b|, when the longest sum in it has `n` terms and `stages` such
/// sums feed one another.
///
/// Each evaluation of a sum of n terms, in any order (FMA or not), lies within γₙ·Σ|terms| of
/// the exact value, γₙ = n·u/(1 − n·u) (Higham, *Accuracy and Stability of Numerical
/// Algorithms*, 2nd ed., §3.1), so two evaluations lie within 2·γₙ·Σ|terms|. With the O(1)
/// inputs here every term is at most about the output scale, so Σ|terms| ≤ n·scale; and each of
/// `stages` chained sums can add that much again (the functions between them, normalization,
/// softmax, GELU, have derivatives of order 1 at these inputs). A formula error (a missing term,
/// a wrong sign or index) is off by O(0.1·scale) or more, far outside it.
fn tol(n: usize, stages: usize) -> f32 {
    let g = n as f64 * U / (1.0 - n as f64 * U);
    (2.0 * stages as f64 * g * n as f64) as f32
}

fn randn(shape: &[usize], seed: u64) -> Tensor {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n: usize = shape.iter().product();
    let v: Vec<f32> = (0..n).map(|_| StandardNormal.sample(&mut rng)).collect();
    Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
}

fn hard_policy(b: usize, n: usize, seed: u64) -> Tensor {
    let v: Vec<f32> = randn(&[b * n], seed)
        .to_vec1::<f32>()
        .unwrap()
        .iter()
        .map(|&z| if z < -0.25 { 0.0 } else { 1.0 })
        .collect();
    Tensor::from_vec(v, (b, n), &Device::Cpu).unwrap()
}

fn flat(t: &Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1().unwrap()
}

/// The value of `f` and the gradient of Σ f(inputs)·r for every input (r fixed random), as
/// flat vectors: `[value, grad of input 0, …]`.
fn value_and_grads(inputs: &[Tensor], f: &dyn Fn(&[Tensor]) -> Tensor) -> Vec<Vec<f32>> {
    let vars: Vec<Var> = inputs
        .iter()
        .map(|t| Var::from_tensor(t).unwrap())
        .collect();
    let ts: Vec<Tensor> = vars.iter().map(|v| v.as_tensor().clone()).collect();
    let y = f(&ts);
    let r = randn(y.dims(), 99);
    let g = (&y * &r).unwrap().sum_all().unwrap().backward().unwrap();
    let mut out = vec![flat(&y)];
    for t in &ts {
        out.push(flat(g.get(t).expect("every input gets a gradient")));
    }
    out
}

/// Asserts `a ≈ b` within `tol` relative to max(1, max|b|), output by output.
fn close(a: &[Vec<f32>], b: &[Vec<f32>], tol: f32, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: number of outputs");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(x.len(), y.len(), "{what}: output {k} length");
        let scale = y.iter().fold(1f32, |m, v| m.max(v.abs()));
        let diff = x.iter().zip(y).fold(0f32, |m, (p, q)| m.max((p - q).abs()));
        assert!(
            diff <= tol * scale,
            "{what}: output {k} (0 = value, then the gradients): max |diff| {diff} > {} (scale {scale})",
            tol * scale
        );
    }
}

fn bits(v: &[Vec<f32>]) -> Vec<Vec<u32>> {
    v.iter()
        .map(|x| x.iter().map(|f| f.to_bits()).collect())
        .collect()
}

/// Runs `fused` at every level and `reference` once, and checks: every level matches the
/// reference within `tol_ref`; the levels match each other bit for bit (`same_bits`) or
/// within `tol_levels`.
fn check(
    what: &str,
    inputs: &[Tensor],
    fused: &dyn Fn(&[Tensor]) -> Tensor,
    reference: &dyn Fn(&[Tensor]) -> Tensor,
    tol_ref: f32,
    levels: Agreement,
) {
    let want = value_and_grads(inputs, reference);
    let runs = at_levels(|| value_and_grads(inputs, fused));
    let (first_level, first) = &runs[0];
    for (l, got) in &runs {
        close(
            got,
            &want,
            tol_ref,
            &format!("{what} at {l} vs composed candle ops"),
        );
        match levels {
            Agreement::Bits => assert!(
                bits(got) == bits(first),
                "{what}: {l} differs from {first_level} in some bit"
            ),
            Agreement::Within(t) => {
                close(got, first, t, &format!("{what}: {l} vs {first_level}"));
            }
        }
    }
}

#[derive(Clone, Copy)]
enum Agreement {
    /// Bit-identical across levels.
    Bits,
    /// Within this tolerance (as [`close`]).
    Within(f32),
}

// ---------------------------------------------------------------------------------------------
// composed references (candle-core ops only)
// ---------------------------------------------------------------------------------------------

fn layer_norm_ref(x: &Tensor, g: &Tensor, b: &Tensor, eps: f64) -> Tensor {
    let mean = x.mean_keepdim(D::Minus1).unwrap();
    let xc = x.broadcast_sub(&mean).unwrap();
    let var = xc.sqr().unwrap().mean_keepdim(D::Minus1).unwrap();
    let rstd = (var + eps).unwrap().sqrt().unwrap().recip().unwrap();
    xc.broadcast_mul(&rstd)
        .unwrap()
        .broadcast_mul(g)
        .unwrap()
        .broadcast_add(b)
        .unwrap()
}

fn linear_ref(x: &Tensor, w: &Tensor, b: &Tensor) -> Tensor {
    x.broadcast_matmul(w).unwrap().broadcast_add(b).unwrap()
}

/// DynamicViT `softmax_with_policy` over `[b, h, n, n]` scores: weight w[i, j] = keep[j] off
/// the diagonal, 1 on it, 0 above it when causal; exp of the scores less the row max over the
/// weighted entries (clamped at `POLICY_EXP_CAP`), times w, normalized (+1e-20).
fn policy_softmax_ref(s: &Tensor, keep: &Tensor, causal: bool) -> Tensor {
    let (b, _, n, _) = s.dims4().unwrap();
    let eye = Tensor::eye(n, DType::F32, s.device()).unwrap();
    let keep = keep.reshape((b, 1, 1, n)).unwrap();
    let mut w = keep
        .broadcast_add(&keep.affine(-1.0, 1.0).unwrap().broadcast_mul(&eye).unwrap())
        .unwrap();
    if causal {
        let lower: Vec<f32> = (0..n * n)
            .map(|k| if k % n > k / n { 0.0 } else { 1.0 })
            .collect();
        let lower = Tensor::from_vec(lower, (n, n), s.device()).unwrap();
        w = w.broadcast_mul(&lower).unwrap();
    }
    let carries = w.gt(0.0).unwrap().broadcast_as(s.shape()).unwrap();
    let floor = Tensor::full(-1e30f32, s.shape(), s.device()).unwrap();
    let max = carries
        .where_cond(&s.detach(), &floor)
        .unwrap()
        .max_keepdim(D::Minus1)
        .unwrap();
    let e = s
        .broadcast_sub(&max)
        .unwrap()
        .minimum(adacred_kernels::POLICY_EXP_CAP as f64)
        .unwrap()
        .exp()
        .unwrap();
    let num = e.broadcast_mul(&w).unwrap();
    let den = (num.sum_keepdim(D::Minus1).unwrap() + 1e-20).unwrap();
    num.broadcast_div(&den).unwrap()
}

fn attention_ref(qkv: &Tensor, heads: usize, causal: bool, policy: Option<&Tensor>) -> Tensor {
    let (b, n, d3) = qkv.dims3().unwrap();
    let (dim, dh) = (d3 / 3, d3 / 3 / heads);
    let qkv = qkv
        .reshape((b, n, 3, heads, dh))
        .unwrap()
        .permute((2, 0, 3, 1, 4))
        .unwrap();
    let part = |i| qkv.get(i).unwrap().contiguous().unwrap();
    let (q, k, v) = (part(0), part(1), part(2));
    let s = (q.matmul(&k.t().unwrap()).unwrap() * (1.0 / (dh as f64).sqrt())).unwrap();
    let ones = Tensor::ones((b, n), DType::F32, &Device::Cpu).unwrap();
    let a = policy_softmax_ref(&s, policy.unwrap_or(&ones), causal);
    a.matmul(&v)
        .unwrap()
        .transpose(1, 2)
        .unwrap()
        .reshape((b, n, dim))
        .unwrap()
}

/// The pre-LN block composed of the references above (eps 1e-5, GELU-erf MLP).
fn block_ref(t: &[Tensor], heads: usize, causal: bool, policy: Option<&Tensor>) -> Tensor {
    let x = &t[0];
    let x1 = (x + linear_ref(
        &attention_ref(
            &linear_ref(&layer_norm_ref(x, &t[1], &t[2], 1e-5), &t[3], &t[4]),
            heads,
            causal,
            policy,
        ),
        &t[5],
        &t[6],
    ))
    .unwrap();
    let hid = linear_ref(&layer_norm_ref(&x1, &t[7], &t[8], 1e-5), &t[9], &t[10])
        .gelu_erf()
        .unwrap();
    (&x1 + linear_ref(&hid, &t[11], &t[12])).unwrap()
}

/// The fused block of `[x, 12 parameters]`.
fn block_fused(t: &[Tensor], heads: usize, causal: bool, policy: Option<&Tensor>) -> Tensor {
    let w = BlockWeights {
        ln1: (&t[1], &t[2]),
        qkv: (&t[3], &t[4]),
        proj: (&t[5], &t[6]),
        ln2: (&t[7], &t[8]),
        fc1: (&t[9], &t[10]),
        fc2: (&t[11], &t[12]),
    };
    adacred_kernels::block(&t[0], &w, heads, causal, policy).unwrap()
}

/// `[x, ln1 g, b, Wqkv, bqkv, Wproj, bproj, ln2 g, b, W1, b1, W2, b2]` for width `d`, MLP 4·d,
/// gains around 1 and the rest O(0.3), so no gradient is trivially zero.
fn block_inputs(b: usize, n: usize, d: usize, seed: u64) -> Vec<Tensor> {
    let h = 4 * d;
    let shapes: [&[usize]; 12] = [
        &[d],
        &[d],
        &[d, 3 * d],
        &[3 * d],
        &[d, d],
        &[d],
        &[d],
        &[d],
        &[d, h],
        &[h],
        &[h, d],
        &[d],
    ];
    let mut out = vec![randn(&[b, n, d], seed)];
    for (k, s) in shapes.iter().enumerate() {
        let r = (randn(s, seed + 1 + k as u64) * 0.3).unwrap();
        out.push(if k == 0 || k == 6 {
            (r + 1.0).unwrap()
        } else {
            r
        });
    }
    out
}

// ---------------------------------------------------------------------------------------------
// the tests
// ---------------------------------------------------------------------------------------------

#[test]
fn layer_norm_is_bit_identical_across_levels_and_matches_the_composed_ops() {
    // 2·90 rows: two parallel chunks of 64 rows and a ragged last one; width 44 (five 8-lane
    // blocks and a 4-entry tail); mean, variance and output are 3 chained sums
    let g = randn(&[44], 102).affine(0.3, 1.0).unwrap();
    let b = randn(&[44], 103);
    let x = randn(&[2, 90, 44], 101).affine(2.5, -0.3).unwrap();
    check(
        "layer norm",
        &[x, g, b],
        &|t| adacred_kernels::layer_norm(&t[0], &t[1], &t[2], 1e-5).unwrap(),
        &|t| layer_norm_ref(&t[0], &t[1], &t[2], 1e-5),
        // the gradients of g and b sum over all 180 rows
        tol(180, 3),
        Agreement::Bits,
    );
}

#[test]
fn gelu_is_bit_identical_across_levels_and_matches_candle_gelu_erf() {
    // 40 000 values: more than one parallel chunk of 16 Ki. No sums: the difference is the erf
    // approximation (absolute error < 5e-7, so |Δ GELU| ≤ |x|/2·5e-7 and |Δ GELU'| ≤ 5e-7
    // plus the e^x error of the density, ≈ 1e-7) and a few roundings of O(1) values
    let x = (randn(&[200, 200], 4) * 2.0).unwrap();
    check(
        "gelu",
        &[x],
        &|t| adacred_kernels::gelu_erf(&t[0]).unwrap(),
        &|t| t[0].gelu_erf().unwrap(),
        2e-6,
        Agreement::Bits,
    );
}

#[test]
fn linear_levels_agree_within_the_summation_bound_and_match_matmul() {
    // 2100 rows: several 256-row gemm blocks and 1024-row weight-gradient partial sums; the
    // longest sum is the weight gradient's, over 2100 rows; with and without GELU
    let x = randn(&[3, 700, 24], 5);
    let w = (randn(&[24, 40], 6) * 0.3).unwrap();
    let b = randn(&[40], 7);
    let t = tol(2100, 2);
    for gelu in [false, true] {
        check(
            &format!("linear gelu={gelu}"),
            &[x.clone(), w.clone(), b.clone()],
            &|t| {
                if gelu {
                    adacred_kernels::linear_gelu(&t[0], &t[1], &t[2]).unwrap()
                } else {
                    adacred_kernels::linear(&t[0], &t[1], &t[2]).unwrap()
                }
            },
            &|t| {
                let z = linear_ref(&t[0], &t[1], &t[2]);
                if gelu { z.gelu_erf().unwrap() } else { z }
            },
            t,
            Agreement::Within(t),
        );
    }
}

#[test]
fn attention_is_bit_identical_across_levels_and_matches_the_composed_policy_softmax() {
    // 40 batch rows: two full blocks of 16 lanes and a ragged one; scores are sums of 16
    // products, softmax sums of ≤ 11 entries, outputs of 11: 3 chained sums of ≤ 16 terms
    let (b, n) = (40, 11);
    let policies = [
        None,
        Some(hard_policy(b, n, 9)),
        Some(
            randn(&[b, n], 10)
                .affine(0.2, 0.5)
                .unwrap()
                .clamp(0.05, 1.0)
                .unwrap(),
        ),
        Some(Tensor::zeros((b, n), DType::F32, &Device::Cpu).unwrap()),
    ];
    for (k, policy) in policies.iter().enumerate() {
        for causal in [false, true] {
            let qkv = (randn(&[b, n, 3 * 32], 11 + k as u64) * 1.5).unwrap();
            let mut inputs = vec![qkv];
            inputs.extend(policy.clone());
            check(
                &format!("attention policy #{k} causal={causal}"),
                &inputs,
                &|t| adacred_kernels::attention(&t[0], 2, causal, t.get(1)).unwrap(),
                &|t| attention_ref(&t[0], 2, causal, t.get(1)),
                tol(16, 3),
                Agreement::Bits,
            );
        }
    }
}

#[test]
fn a_pruned_key_far_above_the_kept_ones_gets_a_bounded_keep_gradient() {
    // one head of width 4, three tokens; token 2 is pruned and its key scores 200 nats above
    // every kept key (q·k/√4 = 200): forward it is invisible, and its keep weight's gradient,
    // (dA − Σ dA·a)/den · exp(s − max), is bounded by e^POLICY_EXP_CAP · |dA − Σ dA·a| ≤
    // e³⁰ · 2·max|v|·|dy| summed over 2 queries. Clamped at 80 it would be ~e⁸⁰ ≈ 5.5·10³⁴.
    let dim = 4;
    let mut v = vec![0f32; 3 * 3 * dim];
    let q = [1.0, 0.0, 0.0, 0.0];
    for t in 0..3 {
        v[t * 3 * dim..t * 3 * dim + dim].copy_from_slice(&q);
        v[t * 3 * dim + 2 * dim..t * 3 * dim + 3 * dim].copy_from_slice(&[t as f32 + 1.0; 4]);
    }
    v[2 * 3 * dim + dim] = 400.0; // k_2 = (400, 0, 0, 0): q·k/√4 = 200
    let qkv =
        Var::from_tensor(&Tensor::from_vec(v, (1, 3, 3 * dim), &Device::Cpu).unwrap()).unwrap();
    let keep = Var::from_tensor(&Tensor::new(&[[1f32, 1.0, 0.0]], &Device::Cpu).unwrap()).unwrap();
    let y = adacred_kernels::attention(qkv.as_tensor(), 1, false, Some(keep.as_tensor())).unwrap();
    let yv = flat(&y);
    // queries 0 and 1 see only tokens 0 and 1 (equal scores 0): the mean of their values
    assert!(
        yv[..2 * dim].iter().all(|&x| (x - 1.5).abs() < 1e-6),
        "{yv:?}"
    );
    let g = y.sum_all().unwrap().backward().unwrap();
    let dkeep = flat(g.get(keep.as_tensor()).unwrap());
    let bound = (adacred_kernels::POLICY_EXP_CAP as f64).exp() * 2.0 * 2.0 * 3.0 * dim as f64;
    assert!(
        dkeep
            .iter()
            .all(|d| d.is_finite() && (*d as f64).abs() <= bound),
        "keep gradient {dkeep:?} vs bound {bound:e}"
    );
    // and it is the capped value, not zero: per query (dA − Σ dA·a)/den = (3·4 − 1.5·4)/2 = 3
    // (den: two kept keys at e⁰), two queries (0 and 1), times e^cap
    let want = 2.0 * 3.0 * (adacred_kernels::POLICY_EXP_CAP as f64).exp();
    assert!(
        ((dkeep[2] as f64) - want).abs() < 1e-5 * want,
        "{} vs {want:e}",
        dkeep[2]
    );
}

#[test]
fn token_scaling_is_bit_identical_across_levels_and_matches_broadcast_mul() {
    // values are one product each (exact agreement); the keep gradient sums 24 products
    let x = randn(&[5, 30, 24], 12);
    let m = randn(&[5, 30], 13);
    check(
        "scale tokens",
        &[x, m],
        &|t| adacred_kernels::scale_tokens(&t[0], &t[1]).unwrap(),
        &|t| t[0].broadcast_mul(&t[1].unsqueeze(2).unwrap()).unwrap(),
        tol(24, 1),
        Agreement::Bits,
    );
}

#[test]
fn take_tokens_copies_exactly_at_every_level() {
    let x = randn(&[4, 6, 5], 14);
    let xs = flat(&x);
    let src: Vec<u32> = (0..4 * 3)
        .map(|k| {
            if k % 4 == 3 {
                NO_TOKEN
            } else {
                (k * 5 % 6) as u32
            }
        })
        .collect();
    for (l, y) in at_levels(|| flat(&adacred_kernels::take_tokens(&x, src.clone(), 3).unwrap())) {
        for (slot, &j) in src.iter().enumerate() {
            let row = slot / 3;
            for c in 0..5 {
                let want = if j == NO_TOKEN {
                    0.0
                } else {
                    xs[(row * 6 + j as usize) * 5 + c]
                };
                assert_eq!(
                    y[slot * 5 + c].to_bits(),
                    want.to_bits(),
                    "{l}: slot {slot}"
                );
            }
        }
    }
}

#[test]
fn block_levels_agree_within_the_summation_bound_and_match_the_composed_block() {
    // width 16, 4 heads, MLP 64: the longest sums are the weight gradients over b·n = 45 rows
    // and the MLP's 64 inputs; about 10 sums feed one another through the block and back
    let (b, n, d) = (5, 9, 16);
    let t = tol(64, 10);
    for causal in [false, true] {
        for (k, policy) in [None, Some(hard_policy(b, n, 21))].into_iter().enumerate() {
            let mut inputs = block_inputs(b, n, d, 30 + k as u64);
            let with_policy = policy.is_some();
            inputs.extend(policy);
            let pol = |t: &[Tensor]| {
                if with_policy {
                    Some(t[13].clone())
                } else {
                    None
                }
            };
            check(
                &format!("block causal={causal} policy={with_policy}"),
                &inputs,
                &|t| block_fused(t, 4, causal, pol(t).as_ref()),
                &|t| block_ref(t, 4, causal, pol(t).as_ref()),
                t,
                Agreement::Within(t),
            );
        }
    }
}

#[test]
fn every_level_is_bit_identical_across_thread_counts() {
    // the block (every kernel but the token ops) forward and backward at 1 and 3 threads: rows
    // split in fixed blocks and partial sums added in block order, at every level's gemm
    let mut inputs = block_inputs(40, 9, 16, 50);
    inputs.push(hard_policy(40, 9, 51));
    let run = || value_and_grads(&inputs, &|t| block_fused(t, 4, true, Some(&t[13])));
    let pool = |k| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(k)
            .build()
            .unwrap()
    };
    for (l, (one, three)) in at_levels(|| (pool(1).install(run), pool(3).install(run))) {
        assert!(bits(&one) == bits(&three), "{l}: 1 and 3 threads differ");
    }
}

#[test]
fn an_unavailable_or_unknown_level_is_an_error_not_a_panic() {
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let before = level();
    for l in Level::ALL {
        match set_level(l) {
            Ok(_) => assert_eq!(level(), l),
            Err(e) => {
                assert!(!l.is_available());
                assert!(e.to_string().contains(l.name()), "{e}");
            }
        }
    }
    set_level(before).unwrap();
    assert!("avx1024".parse::<Level>().is_err());
}
