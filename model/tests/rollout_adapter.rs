//! The synthetic-dataset adapter and rollout evaluation.

use adacred_model::candle_core::{DType, Device, Tensor};
use adacred_model::toy::{tiny_patch_mixture, tiny_run_config};
use adacred_model::{
    ActionSpace, DataShape, Model, ModelKind, PatchMixture, RolloutConfig, RolloutShape,
    TrainedRun, TrajectoryData, evaluate_run, patch_latents, rollout,
};
use adacred_synthetic::{Generator, GeneratorConfig, ObservationSpec};

/// A small linear-quadratic mixture dataset with patch observations (LQR expert defined).
fn lq_patch_config(distractors: usize) -> GeneratorConfig {
    PatchMixture {
        distractor_patches: distractors,
        episodes: 4,
        ..tiny_patch_mixture()
    }
    .config()
}

#[test]
fn adapter_keeps_rows_and_patch_order() {
    let cfg = lq_patch_config(2);
    let ds = Generator::new(&cfg).unwrap().generate().unwrap();
    let data = TrajectoryData::from_dataset(&ds).unwrap();
    let latents = patch_latents(&ds).unwrap();
    let layout = &ds.observations().unwrap().layout;
    assert_eq!(data.n_patches(), layout.token_latent.len());
    assert_eq!(data.patch_dim(), 3);
    assert_eq!(data.action_space(), ActionSpace::Continuous { dim: 2 });
    // latent patches first in increasing latent order, then the two distractors
    let n_lat = latents.iter().filter(|l| l.is_some()).count();
    assert!(latents[..n_lat].windows(2).all(|w| w[0] < w[1]));
    assert!(latents[n_lat..].iter().all(Option::is_none));
    assert_eq!(latents.len() - n_lat, 2);
    // rows map one to one: rewards, actions and observation values (f32 of the stored f64)
    for (e, ep) in ds.iter_episodes().enumerate() {
        let me = &data.episodes()[e];
        assert_eq!(me.len(), ep.len());
        for t in 0..ep.len() {
            assert_eq!(me.rewards[t], ep.r(t) as f32);
            assert_eq!(
                me.actions[2 * t..2 * t + 2],
                [ep.a(t)[0] as f32, ep.a(t)[1] as f32]
            );
            let o = ep.o(t).unwrap();
            for (j, lat) in latents.iter().enumerate() {
                // the stored token of model patch j
                let src = layout
                    .token_latent
                    .iter()
                    .enumerate()
                    .filter(|(_, l)| *l == lat)
                    .map(|(s, _)| s)
                    .nth(if lat.is_some() { 0 } else { j - n_lat })
                    .unwrap();
                let n = data.n_patches();
                for q in 0..3 {
                    assert_eq!(me.observations[(t * n + j) * 3 + q], o[src * 3 + q] as f32);
                }
            }
        }
    }
}

#[test]
fn adapter_names_missing_patch_observations() {
    let mut cfg = lq_patch_config(0);
    cfg.observation = ObservationSpec::Identity;
    let ds = Generator::new(&cfg).unwrap().generate().unwrap();
    let err = TrajectoryData::from_dataset(&ds).unwrap_err().to_string();
    assert!(err.contains("patch"), "{err}");
    cfg.observation = ObservationSpec::LinearMixing {
        dim: 4,
        noise_scale: 0.1,
    };
    let ds = Generator::new(&cfg).unwrap().generate().unwrap();
    let err = TrajectoryData::from_dataset(&ds).unwrap_err().to_string();
    assert!(err.contains("linear_mixing"), "{err}");
}

fn shape(k: usize) -> RolloutShape {
    RolloutShape {
        context_len: k,
        gamma: 1.0,
        rtg_scale: 0.01,
        action_space: ActionSpace::Continuous { dim: 2 },
    }
}

#[test]
fn trivial_policy_scores_finite_and_deterministically() {
    let cfg = lq_patch_config(1);
    let rc = RolloutConfig {
        episodes: 3,
        seed: 5,
        target_return: None,
    };
    let zero = |b: &adacred_model::WindowBatch| {
        let (e, k) = (b.obs.dims()[0], b.obs.dims()[1]);
        Ok(Tensor::zeros((e, k, 2), DType::F32, &Device::Cpu)?)
    };
    let a = rollout(&cfg, shape(4), &rc, &Device::Cpu, zero).unwrap();
    let b = rollout(&cfg, shape(4), &rc, &Device::Cpu, zero).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.scores.len(), 3);
    assert!(a.mean_score.is_finite() && a.std_score.is_finite());
    assert!(a.expert_return > a.random_return);
    // the target defaults to the expert return on the same seeds
    assert_eq!(a.target_return, a.expert_return);
    // another seed gives other episodes
    let c = rollout(
        &cfg,
        shape(4),
        &RolloutConfig {
            seed: 6,
            ..rc.clone()
        },
        &Device::Cpu,
        zero,
    )
    .unwrap();
    assert_ne!(a.returns, c.returns);
    // the expert policy scores 100 by definition: feed back −K g through a cheating closure is
    // not possible (the policy sees observations only), so check the score formula instead
    for (r, s) in a.returns.iter().zip(&a.scores) {
        let want = 100.0 * (r - a.random_return) / (a.expert_return - a.random_return);
        assert!((s - want).abs() < 1e-9);
    }
}

#[test]
fn rollout_windows_grow_to_context_and_track_return_to_go() {
    let cfg = lq_patch_config(0);
    let rc = RolloutConfig {
        episodes: 2,
        seed: 0,
        target_return: Some(-5.0),
    };
    let mut seen = Vec::new();
    let rep = rollout(&cfg, shape(3), &rc, &Device::Cpu, |b| {
        let (e, k) = (b.obs.dims()[0], b.obs.dims()[1]);
        seen.push((k, b.rtg.to_vec3::<f32>()?, b.reward.to_vec3::<f32>()?));
        Ok(Tensor::zeros((e, k, 2), DType::F32, &Device::Cpu)?)
    })
    .unwrap();
    assert_eq!(seen.len(), cfg.episodes.horizon - 1);
    let ks: Vec<usize> = seen.iter().map(|s| s.0).collect();
    assert_eq!(&ks[..4], &[1, 2, 3, 3]);
    // R̂_0 = target (scaled), and R̂_{t+1} = R̂_t − r_{t+1} (γ = 1)
    assert!((seen[0].1[0][0][0] - (-0.05)).abs() < 1e-6);
    let (_, rtg, rew) = &seen[1];
    let expect = -0.05 - 0.01 * rew[0][1][0];
    assert!((rtg[0][1][0] - expect).abs() < 1e-5);
    assert_eq!(rep.target_return, -5.0);
}

#[test]
fn untrained_model_evaluates_deterministically() {
    let gen_cfg = lq_patch_config(1);
    let ds = Generator::new(&gen_cfg).unwrap().generate().unwrap();
    let data = TrajectoryData::from_dataset(&ds).unwrap();
    let mut rc = tiny_run_config();
    rc.model.spatial_dim = 16;
    rc.model.temporal_dim = 16;
    for kind in [ModelKind::AdaCred, ModelKind::DecisionTransformer] {
        rc.model.kind = kind;
        let shape = DataShape {
            n_patches: data.n_patches(),
            patch_dim: data.patch_dim(),
            action_space: data.action_space(),
        };
        let (model, params) = Model::build(&rc.model, shape, 3, &Device::Cpu).unwrap();
        let run = TrainedRun {
            config: rc.clone(),
            shape,
            model,
            params,
        };
        let ev = RolloutConfig {
            episodes: 2,
            seed: 9,
            target_return: None,
        };
        let a = evaluate_run(&run, &gen_cfg, &ev).unwrap();
        let b = evaluate_run(&run, &gen_cfg, &ev).unwrap();
        assert_eq!(a, b);
        assert!(a.mean_score.is_finite());
    }
}
