//! Episodes: initial states, burn-in, returns-to-go, splits, every noise family and mechanism.
// Tests start from the default config and change one field at a time, for readability.
#![allow(clippy::field_reassign_with_default)]

use adacred_synthetic::{
    Generator, GeneratorConfig, InitialState, MechanismKind, NoiseFamily, ObservationSpec,
    RewardFamily, Simulator,
};

#[test]
fn initial_state_burn_in_and_returns_to_go() {
    let mut cfg = GeneratorConfig::default();
    cfg.episodes.n_episodes = 4;
    cfg.episodes.horizon = 12;
    let ds = Generator::new(&cfg).unwrap().generate().unwrap();
    assert!(ds.iter_episodes().all(|e| e.r(0) == 0.0)); // r_0 := 0
    let e = ds.episode(2);
    let gamma = 0.9;
    let rtg = e.returns_to_go(gamma).unwrap();
    for (t, &got) in rtg.iter().enumerate() {
        let direct: f64 = (t + 1..e.len())
            .map(|k| gamma.powi((k - t - 1) as i32) * e.r(k))
            .sum();
        assert!((got - direct).abs() < 1e-12);
    }
    assert_eq!(rtg[e.len() - 1], 0.0);
    assert!((e.total_return() - e.rewards()[1..].iter().sum::<f64>()).abs() < 1e-12);
    // with burn-in, r_0 is the reward of the last discarded transition
    cfg.episodes.burn_in = 5;
    let ds = Generator::new(&cfg).unwrap().generate().unwrap();
    assert!(ds.iter_episodes().all(|e| e.r(0) != 0.0));
}

/// g_0 drawn from the stationary distribution has the stationary variance: over 4000 episodes
/// the standard error of a variance estimate is σ²·√(2/4000) = 0.022·σ²; the bound 0.15·σ² is
/// ~7 of them.
#[test]
fn stationary_start_has_stationary_variance() {
    let mut cfg = GeneratorConfig::default();
    cfg.episodes.initial = InitialState::Stationary;
    cfg.episodes.n_episodes = 4000;
    cfg.episodes.horizon = 2;
    let generator = Generator::new(&cfg).unwrap();
    let sigma = generator
        .weights()
        .augmented_system()
        .unwrap()
        .stationary_covariance()
        .unwrap();
    let ds = generator.generate().unwrap();
    for i in 0..10 {
        let xs: Vec<f64> = ds.iter_episodes().map(|e| e.g(0)[i]).collect();
        let n = xs.len() as f64;
        let var = xs.iter().map(|x| x * x).sum::<f64>() / n;
        assert!(
            (var / sigma[(i, i)] - 1.0).abs() < 0.15,
            "g{i}: sample {var}, stationary {}",
            sigma[(i, i)]
        );
    }
    // r_0 comes from the stationary joint as well
    assert!(ds.iter_episodes().any(|e| e.r(0) != 0.0));
}

#[test]
fn dataset_and_lagged_splits_agree() {
    let mut cfg = GeneratorConfig::default();
    cfg.episodes.n_episodes = 30;
    cfg.episodes.horizon = 5;
    let ds = Generator::new(&cfg).unwrap().generate().unwrap();
    let (train, test) = ds.split_by_episode(0.7, 42).unwrap();
    let (ltrain, ltest) = ds.lagged().unwrap().split_by_episode(0.7, 42).unwrap();
    assert_eq!(train.lagged().unwrap(), ltrain);
    assert_eq!(test.lagged().unwrap(), ltest);
    assert_eq!(train.n_episodes() + test.n_episodes(), 30);
    assert!(train.masks().is_some());
}

#[test]
fn every_family_generates_finite_data() {
    for mech in [MechanismKind::Linear, MechanismKind::NonlinearAdditive] {
        for noise in [
            NoiseFamily::Gaussian,
            NoiseFamily::Laplace,
            NoiseFamily::StudentT { dof: 3.0 },
            NoiseFamily::Uniform,
        ] {
            for reward in [
                RewardFamily::Linear,
                RewardFamily::Quadratic,
                RewardFamily::Nonlinear,
            ] {
                let mut cfg = GeneratorConfig::default();
                cfg.mechanism.kind = mech;
                cfg.noise.family = noise;
                cfg.reward.family = reward;
                cfg.episodes.n_episodes = 3;
                cfg.observation = ObservationSpec::LinearMixing {
                    dim: 4,
                    noise_scale: 0.1,
                };
                let ds = Generator::new(&cfg).unwrap().generate().unwrap();
                assert!(ds.latents().iter().all(|x| x.is_finite()));
                assert!(ds.rewards().iter().all(|x| x.is_finite()));
                assert_eq!(ds.observations().unwrap().layout.dim, 4);
                let s = ds.summary();
                // stable dynamics: latent spread stays moderate
                assert!(
                    s.latent.iter().all(|&(_, sd)| sd < 20.0),
                    "{mech:?} {noise:?} {s}"
                );
            }
        }
    }
}

#[test]
fn simulator_renders_the_dataset_observation_model() {
    let mut cfg = GeneratorConfig::default();
    cfg.observation = ObservationSpec::Patches {
        patch_dim: 6,
        noise_scale: 0.0,
        distractor_patches: 2,
    };
    let mut sim = Simulator::new(&cfg).unwrap();
    let o = sim.reset(1);
    assert_eq!(o.len(), (10 + 2) * 6);
    assert_eq!(sim.observation_dim(), o.len());
    // the first token is a deterministic function of g0 (noise 0)
    let params = &sim.generator().weights().observation;
    let mut again = vec![0.0; o.len()];
    let g = sim.latent().to_vec();
    params.render(
        &g,
        &mut adacred_synthetic::rng::stream_rng(9, 9),
        &mut again,
    );
    assert_eq!(o[..60], again[..60]);
    let before = sim.t();
    sim.step(&[0.1, 0.2]).unwrap();
    assert_eq!(sim.t(), before + 1);
}
