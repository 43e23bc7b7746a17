//! The shared candle training pieces: gradients reach every parameter, masked attention is
//! NaN-free, the straight-through estimator passes the soft gradient, AdamW follows the PyTorch
//! update rule, checkpoints round-trip.

use adacred_model::candle_core::{D, DType, Device, Tensor};
use adacred_model::{
    AdamW, AdamWConfig, Block, LayerNorm, Linear, ParamGroup, ParamStore, causal_bias,
    gumbel_sigmoid, load_tensors, mse, save_tensors, softmax_with_policy, straight_through,
};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

fn randn(shape: &[usize], seed: u64) -> Tensor {
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n: usize = shape.iter().product();
    let v: Vec<f32> = (0..n).map(|_| StandardNormal.sample(&mut rng)).collect();
    Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
}

#[test]
fn every_parameter_of_a_block_stack_gets_a_nonzero_gradient() {
    let dev = Device::Cpu;
    let mut ps = ParamStore::new(1, &dev);
    let inp = Linear::new(&mut ps, "inp", 5, 16, true).unwrap();
    let b1 = Block::new(&mut ps, "b1", 16, 4, 4, 0.0).unwrap();
    let ln = LayerNorm::new(&mut ps, "ln", 16).unwrap();
    let head = Linear::new(&mut ps, "head", 16, 2, true).unwrap();
    let x = randn(&[3, 6, 5], 2);
    let y = randn(&[3, 6, 2], 3);
    let policy = Tensor::new(&[[1f32, 1., 0., 1., 1., 1.]; 3], &dev).unwrap();
    let h = inp.forward(&x).unwrap();
    let h = b1.forward(&h, true, Some(&policy), None).unwrap();
    let out = head.forward(&ln.forward(&h).unwrap()).unwrap();
    let loss = mse(&out, &y).unwrap();
    let grads = loss.backward().unwrap();
    for (name, p) in ps.iter() {
        let g = grads
            .get(p.var.as_tensor())
            .unwrap_or_else(|| panic!("no gradient for {name}"));
        let n: f32 = g.sqr().unwrap().sum_all().unwrap().to_scalar().unwrap();
        assert!(n > 0.0 && n.is_finite(), "gradient of {name} is {n}");
    }
}

#[test]
fn masked_softmax_is_finite_with_every_token_masked_and_rows_sum_to_one() {
    let dev = Device::Cpu;
    let scores = (randn(&[2, 3, 5, 5], 4) * 50.0).unwrap();
    let zero_policy = Tensor::zeros((2, 5), DType::F32, &dev).unwrap();
    for bias in [None, Some(causal_bias(5, &dev).unwrap())] {
        let att = softmax_with_policy(&scores, bias.as_ref(), Some(&zero_policy)).unwrap();
        let v: Vec<f32> = att.flatten_all().unwrap().to_vec1().unwrap();
        assert!(v.iter().all(|x| x.is_finite()));
        // every token masked: each attends only to itself
        let diag = att
            .broadcast_mul(&Tensor::eye(5, DType::F32, &dev).unwrap())
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!((diag - 2.0 * 3.0 * 5.0).abs() < 1e-4, "diag mass {diag}");
    }
    // partial policy: rows sum to 1 and masked keys get exactly zero weight off the diagonal
    let policy = Tensor::new(&[[1f32, 0., 1., 0., 1.], [0., 0., 0., 1., 1.]], &dev).unwrap();
    let att = softmax_with_policy(&scores, None, Some(&policy)).unwrap();
    let sums: Vec<f32> = att
        .sum(D::Minus1)
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    assert!(sums.iter().all(|s| (s - 1.0).abs() < 1e-5));
    let row = att
        .get(0)
        .unwrap()
        .get(0)
        .unwrap()
        .get(0)
        .unwrap()
        .to_vec1::<f32>()
        .unwrap();
    assert_eq!(row[1], 0.0);
    assert_eq!(row[3], 0.0);
}

#[test]
fn straight_through_forward_is_hard_and_gradient_is_soft() {
    let dev = Device::Cpu;
    let logits = adacred_model::candle_core::Var::new(&[0.3f32, -0.2, 2.0, -3.0], &dev).unwrap();
    let soft = adacred_model::candle_nn::ops::sigmoid(logits.as_tensor()).unwrap();
    let st = straight_through(&soft).unwrap();
    let fwd: Vec<f32> = st.to_vec1().unwrap();
    assert_eq!(fwd, vec![1.0, 0.0, 1.0, 0.0]);
    let w = Tensor::new(&[1f32, 2., 3., 4.], &dev).unwrap();
    let g_st = st.mul(&w).unwrap().sum_all().unwrap().backward().unwrap();
    let g_soft = soft.mul(&w).unwrap().sum_all().unwrap().backward().unwrap();
    let a: Vec<f32> = g_st.get(logits.as_tensor()).unwrap().to_vec1().unwrap();
    let b: Vec<f32> = g_soft.get(logits.as_tensor()).unwrap().to_vec1().unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-7 && *y != 0.0);
    }
    // Gumbel sample: frequency of keeps ≈ σ(ℓ); 4000 draws, ±4 standard errors (≤ 0.032)
    let l = Tensor::from_vec(vec![0.5f32; 4000], 4000, &dev).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let y = gumbel_sigmoid(&l, 0.7, true, &mut rng).unwrap();
    let rate = y.mean_all().unwrap().to_scalar::<f32>().unwrap();
    let p = 1.0 / (1.0 + (-0.5f32).exp());
    assert!((rate - p).abs() < 0.032, "keep rate {rate} vs {p}");
}

#[test]
fn adamw_matches_the_pytorch_rule_and_skips_decay_for_no_decay_params() {
    let dev = Device::Cpu;
    let mut ps = ParamStore::new(0, &dev);
    let w = ps.constant("w", &[2], 1.0, ParamGroup::Decay).unwrap();
    let b = ps.constant("b", &[2], 1.0, ParamGroup::NoDecay).unwrap();
    let cfg = AdamWConfig {
        lr: 0.1,
        weight_decay: 0.5,
        grad_clip: 0.0,
        ..AdamWConfig::default()
    };
    let mut opt = AdamW::new(ps.trainable(&[]), cfg).unwrap();
    // loss = sum(3 w + 3 b): gradient 3 everywhere; first Adam step moves by lr·sign(g)
    let loss =
        ((&w * 3.0).unwrap().sum_all().unwrap() + (&b * 3.0).unwrap().sum_all().unwrap()).unwrap();
    let info = opt.step(&loss.backward().unwrap(), 0.1).unwrap();
    assert!((info.grad_norm - 6.0).abs() < 1e-5);
    let wv: Vec<f32> = ps.get("w").unwrap().var.to_vec1().unwrap();
    let bv: Vec<f32> = ps.get("b").unwrap().var.to_vec1().unwrap();
    // decayed: 1·(1 − 0.1·0.5) − 0.1 = 0.85 ; not decayed: 1 − 0.1 = 0.9
    assert!((wv[0] - 0.85).abs() < 1e-5, "{wv:?}");
    assert!((bv[0] - 0.9).abs() < 1e-5, "{bv:?}");
}

#[test]
fn clipping_scales_the_global_norm() {
    let dev = Device::Cpu;
    let mut ps = ParamStore::new(0, &dev);
    let w = ps.constant("w", &[4], 0.0, ParamGroup::NoDecay).unwrap();
    let cfg = AdamWConfig {
        lr: 1.0,
        grad_clip: 1.0,
        weight_decay: 0.0,
        beta1: 0.0,
        beta2: 0.0,
        eps: 1e-12,
    };
    let mut opt = AdamW::new(ps.trainable(&[]), cfg).unwrap();
    let loss = (&w * 10.0).unwrap().sum_all().unwrap();
    let info = opt.step(&loss.backward().unwrap(), 1.0).unwrap();
    assert!((info.grad_norm - 20.0).abs() < 1e-4);
    // beta = 0: the update is g/|g| = 1 regardless of clipping; the moment holds the clipped g
    let st = opt.state().unwrap();
    let m: Vec<f32> = st["optim.m.w"].to_vec1().unwrap();
    assert!((m[0] - 0.5).abs() < 1e-4, "clipped grad {m:?}"); // 10 · 1/20
}

#[test]
fn a_non_finite_gradient_is_refused_and_named() {
    let dev = Device::Cpu;
    let mut ps = ParamStore::new(0, &dev);
    let w = ps.constant("fine.w", &[2], 1.0, ParamGroup::Decay).unwrap();
    let v = ps.constant("bad.v", &[2], 0.0, ParamGroup::Decay).unwrap();
    let mut opt = AdamW::new(ps.trainable(&[]), AdamWConfig::default()).unwrap();
    // d/dv sqrt(v) at v = 0 is +inf: a finite loss whose gradient is not finite for `bad.v` only
    let loss = (w.sum_all().unwrap() + v.sqrt().unwrap().sum_all().unwrap()).unwrap();
    let err = opt.step(&loss.backward().unwrap(), 0.1).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("not finite for 1 of 2 parameters: bad.v"),
        "{msg}"
    );
    assert!(!msg.contains("fine.w"), "{msg}");
    // no parameter moved, and the step was not counted
    let wv: Vec<f32> = ps.get("fine.w").unwrap().var.to_vec1().unwrap();
    assert_eq!(wv, vec![1.0, 1.0]);
    assert_eq!(opt.steps(), 0);
}

#[test]
fn checkpoint_roundtrip_and_non_finite_guard() {
    let dev = Device::Cpu;
    let dir = tempfile::tempdir().unwrap();
    let mut ps = ParamStore::new(5, &dev);
    ps.normal("a.w", &[3, 2], 1.0, ParamGroup::Decay).unwrap();
    let path = dir.path().join("ck.safetensors");
    save_tensors(&path, &ps.tensors()).unwrap();
    let mut other = ParamStore::new(6, &dev);
    other
        .normal("a.w", &[3, 2], 1.0, ParamGroup::Decay)
        .unwrap();
    other
        .assign(&load_tensors(&path, &dev).unwrap(), &path)
        .unwrap();
    assert_eq!(
        ps.get("a.w").unwrap().var.to_vec2::<f32>().unwrap(),
        other.get("a.w").unwrap().var.to_vec2::<f32>().unwrap()
    );
    let mut wrong = ParamStore::new(6, &dev);
    wrong
        .normal("a.w", &[2, 2], 1.0, ParamGroup::Decay)
        .unwrap();
    assert!(
        wrong
            .assign(&load_tensors(&path, &dev).unwrap(), &path)
            .is_err()
    );
    // NaN gradient: the optimizer refuses and names the step
    let w = ps.get("a.w").unwrap().var.as_tensor().clone();
    let mut opt = AdamW::new(ps.trainable(&[]), AdamWConfig::default()).unwrap();
    let loss = (w.sum_all().unwrap() * f64::NAN).unwrap();
    let err = opt.step(&loss.backward().unwrap(), 1e-3).unwrap_err();
    assert!(err.to_string().contains("step 1"), "{err}");
}
