//! The fused CPU kernels (`adacred_kernels`) against the composed candle ops they replace:
//! same values and same gradients (for every input), on random data.
//!
//! Tolerances: f32 kernels that sum in a different order than the reference differ by a few
//! ulp of the largest partial sum; the inputs are O(1) with sums of ≤ 256 terms, so 1e-5
//! relative to the largest entry leaves ~2 orders of margin while any formula error (a missing
//! term, a wrong sign, a transposed index) shows up at O(1e-2) or more.

use adacred_model::candle_core::{D, DType, Device, Tensor, Var};
use adacred_model::{Block, attention_composed};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn randn(shape: &[usize], seed: u64) -> Tensor {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n: usize = shape.iter().product();
    let v: Vec<f32> = (0..n).map(|_| StandardNormal.sample(&mut rng)).collect();
    Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
}

fn max_abs(t: &Tensor) -> f32 {
    t.abs()
        .unwrap()
        .flatten_all()
        .unwrap()
        .max(0)
        .unwrap()
        .to_scalar()
        .unwrap()
}

/// Asserts `a ≈ b` to `tol` relative to the larger magnitude in `b` (at least 1).
fn close(a: &Tensor, b: &Tensor, tol: f32, what: &str) {
    assert_eq!(a.dims(), b.dims(), "{what}: shapes");
    let diff = max_abs(&(a - b).unwrap());
    let scale = max_abs(b).max(1.0);
    assert!(
        diff <= tol * scale,
        "{what}: max |diff| {diff} (scale {scale})"
    );
}

/// Values of `f` and gradients of Σ f(inputs)·r for every input, one list per call.
fn value_and_grads(
    inputs: &[Tensor],
    r_seed: u64,
    f: impl Fn(&[Tensor]) -> Tensor,
) -> (Tensor, Vec<Tensor>) {
    let vars: Vec<Var> = inputs
        .iter()
        .map(|t| Var::from_tensor(t).unwrap())
        .collect();
    let ts: Vec<Tensor> = vars.iter().map(|v| v.as_tensor().clone()).collect();
    let y = f(&ts);
    let r = randn(y.dims(), r_seed);
    let loss = (&y * &r).unwrap().sum_all().unwrap();
    let g = loss.backward().unwrap();
    let grads = ts
        .iter()
        .map(|t| g.get(t).expect("every input gets a gradient").clone())
        .collect();
    (y.detach(), grads)
}

fn compare(
    inputs: &[Tensor],
    what: &str,
    fused_f: impl Fn(&[Tensor]) -> Tensor,
    reference: impl Fn(&[Tensor]) -> Tensor,
) {
    let (y1, g1) = value_and_grads(inputs, 99, fused_f);
    let (y2, g2) = value_and_grads(inputs, 99, reference);
    close(&y1, &y2, 1e-5, &format!("{what}: values"));
    for (k, (a, b)) in g1.iter().zip(&g2).enumerate() {
        close(a, b, 1e-5, &format!("{what}: gradient of input {k}"));
    }
}

#[test]
fn layer_norm_matches_layer_norm_slow_in_values_and_all_three_gradients() {
    // 3·70 rows: more than one parallel chunk of 64 rows, and a ragged last chunk
    let x = (randn(&[3, 70, 24], 1) * 3.0)
        .unwrap()
        .affine(1.0, 0.5)
        .unwrap();
    let g = randn(&[24], 2).affine(0.3, 1.0).unwrap();
    let b = randn(&[24], 3);
    compare(
        &[x, g, b],
        "layer norm",
        |t| adacred_kernels::layer_norm(&t[0], &t[1], &t[2], 1e-5).unwrap(),
        |t| adacred_model::candle_nn::ops::layer_norm_slow(&t[0], &t[1], &t[2], 1e-5).unwrap(),
    );
}

#[test]
fn gelu_matches_gelu_erf_in_value_and_gradient() {
    let x = (randn(&[5, 4000], 4) * 2.5).unwrap(); // 20 000 values: two parallel chunks
    compare(
        &[x],
        "gelu",
        |t| adacred_kernels::gelu_erf(&t[0]).unwrap(),
        |t| t[0].gelu_erf().unwrap(),
    );
}

#[test]
fn linear_matches_matmul_plus_bias_for_every_input() {
    // 4·370 rows: more than one gemm block (1024 rows) and a ragged last one
    let x = randn(&[4, 370, 16], 5);
    let w = (randn(&[16, 9], 6) * 0.3).unwrap();
    let b = randn(&[9], 7);
    compare(
        &[x, w, b],
        "linear",
        |t| adacred_kernels::linear(&t[0], &t[1], &t[2]).unwrap(),
        |t| {
            t[0].reshape((4 * 370, 16))
                .unwrap()
                .matmul(&t[1])
                .unwrap()
                .broadcast_add(&t[2])
                .unwrap()
                .reshape((4, 370, 9))
                .unwrap()
        },
    );
}

#[test]
fn linear_gelu_matches_linear_then_gelu_erf_for_every_input() {
    let x = randn(&[3, 50, 16], 18);
    let w = (randn(&[16, 40], 19) * 0.4).unwrap();
    let b = randn(&[40], 20);
    compare(
        &[x, w, b],
        "linear + gelu",
        |t| adacred_kernels::linear_gelu(&t[0], &t[1], &t[2]).unwrap(),
        |t| {
            t[0].reshape((150, 16))
                .unwrap()
                .matmul(&t[1])
                .unwrap()
                .broadcast_add(&t[2])
                .unwrap()
                .gelu_erf()
                .unwrap()
                .reshape((3, 50, 40))
                .unwrap()
        },
    );
}

#[test]
fn scale_tokens_matches_broadcast_mul_for_both_inputs() {
    let x = randn(&[9, 13, 24], 21); // 117 tokens: two parallel chunks of 64
    let m = randn(&[9, 13], 22);
    compare(
        &[x, m],
        "scale tokens",
        |t| adacred_kernels::scale_tokens(&t[0], &t[1]).unwrap(),
        |t| t[0].broadcast_mul(&t[1].unsqueeze(2).unwrap()).unwrap(),
    );
}

#[test]
fn take_tokens_copies_picked_tokens_zero_fills_the_rest_and_rejects_bad_indices() {
    let x = randn(&[3, 4, 5], 23);
    let src = vec![
        2,
        adacred_kernels::NO_TOKEN,
        0,
        3,
        1,
        1,
        adacred_kernels::NO_TOKEN,
        adacred_kernels::NO_TOKEN,
        0,
    ];
    let y = adacred_kernels::take_tokens(&x, src.clone(), 3).unwrap();
    assert_eq!(y.dims(), &[3, 3, 5]);
    let xv: Vec<Vec<Vec<f32>>> = x.to_vec3().unwrap();
    let yv: Vec<Vec<Vec<f32>>> = y.to_vec3().unwrap();
    for r in 0..3 {
        for s in 0..3 {
            let j = src[r * 3 + s];
            let want = if j == adacred_kernels::NO_TOKEN {
                vec![0.0; 5]
            } else {
                xv[r][j as usize].clone()
            };
            assert_eq!(yv[r][s], want, "row {r} slot {s}");
        }
    }
    assert!(
        adacred_kernels::take_tokens(&x, vec![4; 9], 3).is_err(),
        "index 4 of 4 tokens"
    );
    assert!(
        adacred_kernels::take_tokens(&x, vec![0; 8], 3).is_err(),
        "8 indices for 3 × 3"
    );
}

fn hard_policy(b: usize, n: usize, seed: u64) -> Tensor {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let v: Vec<f32> = (0..b * n)
        .map(|_| {
            let u: f64 = rand::RngExt::random(&mut rng);
            if u < 0.4 { 0.0 } else { 1.0 }
        })
        .collect();
    Tensor::from_vec(v, (b, n), &Device::Cpu).unwrap()
}

#[test]
fn attention_matches_the_composed_ops_without_and_with_a_causal_mask() {
    for causal in [false, true] {
        let qkv = (randn(&[6, 11, 3 * 16], 8) * 1.5).unwrap();
        compare(
            &[qkv],
            &format!("attention causal={causal}"),
            |t| adacred_kernels::attention(&t[0], 4, causal, None).unwrap(),
            |t| attention_composed(&t[0], 4, causal, None).unwrap(),
        );
    }
}

#[test]
fn attention_with_a_policy_matches_including_the_gradient_of_the_keep_values() {
    // hard 0/1 policies (what training and top-k produce) and soft ones (the gradient formula
    // holds for any weight); the keep gradient is what the straight-through estimator carries
    for (k, policy) in [
        hard_policy(6, 11, 9),
        randn(&[6, 11], 10)
            .affine(0.2, 0.5)
            .unwrap()
            .clamp(0.05, 1.0)
            .unwrap(),
        Tensor::zeros((6, 11), DType::F32, &Device::Cpu).unwrap(),
    ]
    .into_iter()
    .enumerate()
    {
        for causal in [false, true] {
            // large scores: pruned keys far above the row max exercise the exponent clamp
            let qkv = (randn(&[6, 11, 3 * 16], 11 + k as u64) * 4.0).unwrap();
            compare(
                &[qkv, policy.clone()],
                &format!("attention policy #{k} causal={causal}"),
                |t| adacred_kernels::attention(&t[0], 4, causal, Some(&t[1])).unwrap(),
                |t| attention_composed(&t[0], 4, causal, Some(&t[1])).unwrap(),
            );
        }
    }
}

#[test]
fn fully_pruned_attention_is_finite_and_each_token_reads_only_itself() {
    let qkv = (randn(&[2, 7, 3 * 8], 12) * 50.0).unwrap();
    let zero = Tensor::zeros((2, 7), DType::F32, &Device::Cpu).unwrap();
    let y = adacred_kernels::attention(&qkv, 2, false, Some(&zero)).unwrap();
    // attending only to itself, the output is the token's own value vector
    let v = qkv.narrow(D::Minus1, 16, 8).unwrap();
    close(&y, &v, 1e-6, "self-only attention");
}

#[test]
fn fused_kernels_are_bit_identical_across_thread_counts() {
    let x = randn(&[3, 200, 32], 13);
    let g = randn(&[32], 14);
    let b = randn(&[32], 15);
    let qkv = randn(&[40, 9, 3 * 32], 16);
    let pol = hard_policy(40, 9, 17);
    // 2100 rows: several gemm blocks and weight-gradient partial sums
    let xl = randn(&[3, 700, 24], 24);
    let wl = randn(&[24, 40], 25);
    let bl = randn(&[40], 26);
    let run = || {
        let (_, g1) = value_and_grads(&[x.clone(), g.clone(), b.clone()], 1, |t| {
            adacred_kernels::gelu_erf(
                &adacred_kernels::layer_norm(&t[0], &t[1], &t[2], 1e-5).unwrap(),
            )
            .unwrap()
        });
        let (y, g2) = value_and_grads(&[qkv.clone(), pol.clone()], 2, |t| {
            adacred_kernels::attention(&t[0], 4, true, Some(&t[1])).unwrap()
        });
        let (_, g3) = value_and_grads(&[xl.clone(), wl.clone(), bl.clone()], 3, |t| {
            adacred_kernels::linear_gelu(&t[0], &t[1], &t[2]).unwrap()
        });
        let mut all: Vec<f32> = y.flatten_all().unwrap().to_vec1().unwrap();
        for t in g1.iter().chain(&g2).chain(&g3) {
            all.extend(t.flatten_all().unwrap().to_vec1::<f32>().unwrap());
        }
        all
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(run);
    let three = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap()
        .install(run);
    assert_eq!(one.len(), three.len());
    assert!(
        one.iter()
            .zip(&three)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
}

/// A block with every parameter random (gains around 1, the rest O(0.3)), so no gradient is
/// trivially zero.
fn random_block(dim: usize, heads: usize, seed: u64) -> (adacred_model::ParamStore, Block) {
    let mut ps = adacred_model::ParamStore::new(seed, &Device::Cpu);
    let block = Block::new(&mut ps, "blk", dim, heads, 4, 0.0).unwrap();
    for (k, (name, p)) in ps.iter().enumerate() {
        let r = (randn(p.var.dims(), seed + 100 + k as u64) * 0.3).unwrap();
        let v = if name.ends_with(".g") {
            (r + 1.0).unwrap()
        } else {
            r
        };
        p.var.set(&v).unwrap();
    }
    (ps, block)
}

#[test]
fn block_op_matches_the_composed_block_in_values_and_every_gradient() {
    // x, every one of the 12 parameters and the policy; non-causal (spatial) and causal
    // (temporal), with and without a policy, including a policy that prunes every token
    let (b, n, dim) = (5, 9, 16);
    let policies = [
        None,
        Some(hard_policy(b, n, 21)),
        Some(Tensor::zeros((b, n), DType::F32, &Device::Cpu).unwrap()),
    ];
    for causal in [false, true] {
        for (pk, policy) in policies.iter().enumerate() {
            let (ps, block) = random_block(dim, 4, 7 + pk as u64);
            let x = Var::from_tensor(&randn(&[b, n, dim], 30 + pk as u64)).unwrap();
            let pol = policy.as_ref().map(|p| Var::from_tensor(p).unwrap());
            let run = |fused_path: bool| {
                let polt = pol.as_ref().map(|p| p.as_tensor());
                let y = if fused_path {
                    block.forward(x.as_tensor(), causal, polt, None).unwrap()
                } else {
                    block
                        .forward_composed(x.as_tensor(), causal, polt, None)
                        .unwrap()
                };
                let r = randn(y.dims(), 99);
                let g = (&y * &r).unwrap().sum_all().unwrap().backward().unwrap();
                let mut grads = vec![("x".to_string(), g.get(x.as_tensor()).unwrap().clone())];
                for (name, p) in ps.iter() {
                    let gp = g
                        .get(p.var.as_tensor())
                        .expect("every parameter gets a gradient");
                    grads.push((name.to_string(), gp.clone()));
                }
                if let Some(p) = &pol {
                    grads.push(("policy".into(), g.get(p.as_tensor()).unwrap().clone()));
                }
                (y, grads)
            };
            let (y1, g1) = run(true);
            let (y2, g2) = run(false);
            let what = format!("block causal={causal} policy #{pk}");
            close(&y1, &y2, 1e-5, &format!("{what}: values"));
            assert_eq!(g1.len(), g2.len());
            for ((name, a), (_, b)) in g1.iter().zip(&g2) {
                close(a, b, 1e-5, &format!("{what}: gradient of {name}"));
            }
        }
    }
}

#[test]
fn a_block_with_dropout_trains_through_the_composed_path_with_seeded_masks() {
    let mut ps = adacred_model::ParamStore::new(3, &Device::Cpu);
    let block = Block::new(&mut ps, "blk", 16, 4, 4, 0.5).unwrap();
    let x = randn(&[3, 5, 16], 40);
    let bits = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    // without an RNG (evaluation) dropout is off: the fused block, equal to the composed one
    let eval = block.forward(&x, false, None, None).unwrap();
    let comp = block.forward_composed(&x, false, None, None).unwrap();
    close(&eval, &comp, 1e-5, "dropout block at evaluation");
    // with an RNG the masks come from it: same seed, same output; other seed, other output
    let train = |seed: u64| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        bits(&block.forward(&x, false, None, Some(&mut rng)).unwrap())
    };
    assert_eq!(train(1), train(1));
    assert_ne!(train(1), train(2));
    assert_ne!(train(1), bits(&eval));
}
