//! Tests of the AdaCred transformer and the DT baseline on the in-crate toy data.

mod common;

use adacred_model::candle_core::{Device, Tensor};
use adacred_model::{
    CREDIT_PREFIX, CreditMode, ModelConfig, ModelKind, RunConfig, TrainConfig, TrajectoryData,
    load_run, losses, train,
};
use adacred_model::{MetricsLog, Model};
use common::{shape, tiny};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

fn data(discrete: bool, episodes: usize) -> TrajectoryData {
    common::toy(discrete, episodes)
}

fn grad_norms(
    model: &Model,
    ps: &adacred_model::ParamStore,
    cfg: &ModelConfig,
    d: &TrajectoryData,
    mode: CreditMode,
) -> Vec<(String, f32)> {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let w = d.sample_windows(6, cfg.context_len, &mut rng).unwrap();
    let b = d
        .batch(&w, cfg.context_len, 1.0, 0.1, &Device::Cpu)
        .unwrap();
    let out = model.forward(&b, mode, Some(&mut rng)).unwrap();
    let l = losses(&out, &b, cfg).unwrap();
    let g = l.total.backward().unwrap();
    ps.iter()
        .map(|(n, p)| {
            let v = g
                .get(p.var.as_tensor())
                .map(|t| {
                    t.sqr()
                        .unwrap()
                        .sum_all()
                        .unwrap()
                        .to_scalar::<f32>()
                        .unwrap()
                })
                .unwrap_or(0.0);
            (n.to_string(), v)
        })
        .collect()
}

#[test]
fn every_trainable_var_gets_a_nonzero_gradient_in_both_stages() {
    for discrete in [false, true] {
        let d = data(discrete, 4);
        for kind in [ModelKind::AdaCred, ModelKind::DecisionTransformer] {
            let cfg = tiny(kind);
            let (model, ps) = Model::build(&cfg, shape(&d), 1, &Device::Cpu).unwrap();
            // stage 1: every non-credit parameter
            for (n, g) in grad_norms(&model, &ps, &cfg, &d, CreditMode::Off) {
                if !n.starts_with(CREDIT_PREFIX) {
                    assert!(g > 0.0 && g.is_finite(), "stage 1 {kind:?}: {n} grad {g}");
                }
            }
            if kind == ModelKind::AdaCred {
                // stage 2: every parameter, the crediting functions included
                for (n, g) in grad_norms(&model, &ps, &cfg, &d, CreditMode::Gumbel { tau: 1.0 }) {
                    assert!(g > 0.0 && g.is_finite(), "stage 2: {n} grad {g}");
                }
            }
        }
    }
}

#[test]
fn dropping_pruned_tokens_equals_masking_them_for_kept_outputs() {
    for (rs, rt) in [(0.5, 0.5), (0.25, 1.0), (1.0, 0.5)] {
        let d = data(false, 4);
        let mut cfg = tiny(ModelKind::AdaCred);
        cfg.credit.spatial_keep = rs;
        cfg.credit.temporal_keep = rt;
        let (model, _ps) = Model::build(&cfg, shape(&d), 5, &Device::Cpu).unwrap();
        let w: Vec<_> = d.windows(4).into_iter().step_by(7).collect();
        let b = d.batch(&w, 4, 1.0, 0.1, &Device::Cpu).unwrap();
        let masked = model
            .forward(&b, CreditMode::TopK { drop: false }, None)
            .unwrap();
        let dropped = model
            .forward(&b, CreditMode::TopK { drop: true }, None)
            .unwrap();
        // same keep decisions
        for (a, c) in masked.spatial_keep.iter().zip(&dropped.spatial_keep) {
            assert_eq!(a.to_vec2::<f32>().unwrap(), c.to_vec2::<f32>().unwrap());
        }
        let kept: f32 = masked.spatial_keep[0]
            .mean_all()
            .unwrap()
            .to_scalar()
            .unwrap();
        assert!((kept - (rs * 6.0f64).ceil() as f32 / 6.0).abs() < 1e-6);
        let diff = (masked.pred - dropped.pred)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(
            diff < 1e-5,
            "keep ({rs}, {rt}): max |masked - dropped| = {diff}"
        );
    }
}

#[test]
fn masked_blocks_stay_finite_when_every_prunable_token_is_masked() {
    let d = data(false, 4);
    let cfg = tiny(ModelKind::AdaCred);
    let (model, _ps) = Model::build(&cfg, shape(&d), 2, &Device::Cpu).unwrap();
    let mut ps = adacred_model::ParamStore::new(0, &Device::Cpu);
    let blk = adacred_model::Block::new(&mut ps, "b", 16, 2, 2, 0.0).unwrap();
    let x = Tensor::ones(
        (3, 5, 16),
        adacred_model::candle_core::DType::F32,
        &Device::Cpu,
    )
    .unwrap();
    let zero = Tensor::zeros((3, 5), adacred_model::candle_core::DType::F32, &Device::Cpu).unwrap();
    for causal in [false, true] {
        let y = blk.forward(&x, causal, Some(&zero), None).unwrap();
        let v: Vec<f32> = y.flatten_all().unwrap().to_vec1().unwrap();
        assert!(v.iter().all(|x| x.is_finite()));
    }
    // and through the model with Gumbel noise on hugely negative logits (all pruned)
    let w = d.windows(4);
    let b = d.batch(&w[..5], 4, 1.0, 0.1, &Device::Cpu).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let out = model
        .forward(&b, CreditMode::Gumbel { tau: 1e-3 }, Some(&mut rng))
        .unwrap();
    let v: Vec<f32> = out.pred.flatten_all().unwrap().to_vec1().unwrap();
    assert!(v.iter().all(|x| x.is_finite()));
}

fn run_cfg(kind: ModelKind, steps1: usize, steps2: usize) -> RunConfig {
    RunConfig {
        model: tiny(kind),
        train: TrainConfig {
            seed: 4,
            stage1_steps: steps1,
            stage2_steps: steps2,
            batch_size: 8,
            warmup_steps: 5,
            checkpoint_every: 3,
            log_every: 2,
            progress: false,
            ..TrainConfig::default()
        },
    }
}

#[test]
fn training_is_deterministic_and_resumes_exactly_and_reloads_identically() {
    let d = data(false, 4);
    let cfg = run_cfg(ModelKind::AdaCred, 4, 4);
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let c = tempfile::tempdir().unwrap();
    let sa = train(&cfg, &d, a.path()).unwrap();
    let sb = train(&cfg, &d, b.path()).unwrap();
    assert_eq!(sa.final_loss, sb.final_loss);
    let bytes = |p: &std::path::Path| std::fs::read(p.join("model.safetensors")).unwrap();
    assert_eq!(
        bytes(a.path()),
        bytes(b.path()),
        "same seed, same threads: same weights"
    );
    // split across two calls: stop after 5 steps (inside stage 2), then resume
    let mut part = cfg.clone();
    part.train.stop_after = 5;
    let s1 = train(&part, &d, c.path()).unwrap();
    assert_eq!(s1.steps, 5);
    assert!(!c.path().join("model.safetensors").exists());
    let s2 = train(&cfg, &d, c.path()).unwrap();
    assert_eq!(s2.resumed_from, Some(5));
    assert_eq!(
        bytes(a.path()),
        bytes(c.path()),
        "resumed run must equal the straight run"
    );
    let log = MetricsLog::read(&c.path().join("metrics.jsonl")).unwrap();
    let steps: Vec<usize> = log.iter().map(|r| r.step).collect();
    assert_eq!(steps, vec![2, 4, 5, 6, 8]);
    // save -> load -> identical outputs
    let run = load_run(a.path()).unwrap();
    let e = tempfile::tempdir().unwrap();
    run.save(e.path()).unwrap();
    let again = load_run(e.path()).unwrap();
    let w = d.windows(4);
    let batch = d.batch(&w[..9], 4, 1.0, 0.01, &Device::Cpu).unwrap();
    for drop in [false, true] {
        let p1: Vec<f32> = run
            .predict(&batch, drop)
            .unwrap()
            .pred
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let p2: Vec<f32> = again
            .predict(&batch, drop)
            .unwrap()
            .pred
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        assert_eq!(p1, p2);
    }
    // a different config in the same directory is refused
    let mut other = cfg.clone();
    other.model.layers = 1;
    assert!(train(&other, &d, a.path()).is_err());
}

#[test]
fn training_is_bit_identical_across_thread_counts() {
    // The fused CPU kernels split work into fixed blocks of rows and reduce partial sums in
    // block order, and the remaining candle ops are elementwise, so the thread count must not
    // change a single bit of the trained weights (AdaCred with crediting, and the DT).
    let d = data(false, 4);
    for kind in [ModelKind::AdaCred, ModelKind::DecisionTransformer] {
        let cfg = run_cfg(kind, 3, 3);
        let weights = |threads: usize| {
            let dir = tempfile::tempdir().unwrap();
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| train(&cfg, &d, dir.path()).unwrap());
            std::fs::read(dir.path().join("model.safetensors")).unwrap()
        };
        assert_eq!(weights(1), weights(3), "{kind:?}: 1 vs 3 threads");
    }
}

#[test]
fn tiny_models_overfit_four_episodes() {
    // Toy actions are tanh(g0 + g1) + 0.1 ε clipped to [-1, 1]: noise floor 0.01, action
    // variance ≈ 0.4. Bound 0.05 = 5× the floor, ≈ 8× below predicting the mean.
    let d = data(false, 4);
    for kind in [ModelKind::AdaCred, ModelKind::DecisionTransformer] {
        let mut cfg = run_cfg(kind, 250, 150);
        cfg.train.optim.lr = 3e-3;
        cfg.train.optim.weight_decay = 0.0;
        cfg.train.batch_size = 16;
        cfg.train.checkpoint_every = 0;
        cfg.train.log_every = 50;
        let dir = tempfile::tempdir().unwrap();
        let s = train(&cfg, &d, dir.path()).unwrap();
        assert!(
            s.final_action_loss < 0.05,
            "{kind:?}: final action loss {}",
            s.final_action_loss
        );
        if kind == ModelKind::AdaCred {
            // L_eff pulled the stage-2 keep rates near the 50% targets
            assert!(
                (s.spatial_keep - 0.5).abs() < 0.2,
                "spatial keep {}",
                s.spatial_keep
            );
            assert!(
                (s.temporal_keep - 0.5).abs() < 0.2,
                "temporal keep {}",
                s.temporal_keep
            );
        }
    }
}
