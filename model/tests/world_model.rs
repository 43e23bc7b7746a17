//! Issue 5: the masked nonlinear world model recovers planted nonlinear masks.

use adacred_causal::g_min;
use adacred_model::toy::nonlinear_additive;
use adacred_model::{WorldModelConfig, fit_masked_world_model, fit_masked_world_model_observed};

fn cfg(seed: u64) -> WorldModelConfig {
    WorldModelConfig {
        steps: 1200,
        batch_size: 256,
        lr: 0.02,
        seed,
        ..WorldModelConfig::default()
    }
}

#[test]
fn recovers_a_planted_nonlinear_additive_model_exactly() {
    // d = 4, m = 1, 6000 transitions: every edge of this seed carries ≥ 5% of its target's
    // variance (checked below), well above λ_mask = 0.01, and non-edges have population gain 0.
    let sim = nonlinear_additive(4, 1, 12, 501, 3).unwrap();
    assert!(
        sim.edge_share.iter().all(|e| e.2 > 0.05),
        "{:?}",
        sim.edge_share
    );
    let fit = fit_masked_world_model(&sim.data, &cfg(1)).unwrap();
    let mut learned = fit.to_masks(4, 1).unwrap();
    for i in 0..4 {
        learned.set_g_to_o(i, true).unwrap();
    }
    assert_eq!(learned, sim.masks, "scores {:?}", fit.scores);
    assert_eq!(g_min(&learned), g_min(&sim.masks));
    // true edges are decisive
    for (ti, row) in fit.edges.iter().enumerate() {
        for (xi, e) in row.iter().enumerate() {
            assert!(!e || fit.scores[ti][xi] > 0.9, "{:?}", fit.scores);
        }
    }
    assert!(fit.mse.iter().all(|m| m.is_finite() && *m < 1.0));
}

#[test]
fn deterministic_for_a_seed_and_validates_its_config() {
    let sim = nonlinear_additive(3, 1, 4, 201, 0).unwrap();
    let short = WorldModelConfig {
        steps: 60,
        batch_size: 128,
        ..cfg(2)
    };
    let a = fit_masked_world_model(&sim.data, &short).unwrap();
    let b = fit_masked_world_model(&sim.data, &short).unwrap();
    assert_eq!(a, b);
    for bad in [
        WorldModelConfig {
            hidden: 0,
            ..short.clone()
        },
        WorldModelConfig {
            threshold: 1.0,
            ..short.clone()
        },
        WorldModelConfig {
            tau: 0.0,
            ..short.clone()
        },
    ] {
        let e = fit_masked_world_model(&sim.data, &bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("allowed"), "{e}");
    }
}

/// The learner interface (`MaskLearner`) returns the fit's masks and gate probabilities and maps
/// a config error onto `CausalError::InvalidParam` with the same field.
#[test]
fn mask_learner_interface_wraps_the_fit() {
    use adacred_causal::{CausalError, MaskLearner, ScoreKind};
    use adacred_model::MaskedWorldModel;
    let sim = nonlinear_additive(3, 1, 4, 201, 0).unwrap();
    let short = WorldModelConfig {
        steps: 60,
        batch_size: 128,
        ..cfg(2)
    };
    let fit = fit_masked_world_model(&sim.data, &short).unwrap();
    let learner = MaskedWorldModel::new(short.clone());
    let boxed: Box<dyn MaskLearner> = Box::new(learner);
    assert_eq!(boxed.name(), "masked-mlp");
    let s = boxed.learn(&sim.data).unwrap();
    assert_eq!(s.masks, fit.to_masks(3, 1).unwrap());
    assert_eq!(s.score_kind, ScoreKind::SelectionProbability);
    assert_eq!(
        s.details["gate_probabilities"],
        serde_json::to_value(&fit.scores).unwrap()
    );
    assert_eq!(s.targets.len(), fit.targets.len());
    let bad = MaskedWorldModel::new(WorldModelConfig { hidden: 0, ..short });
    match bad.learn(&sim.data) {
        Err(CausalError::InvalidParam { name, .. }) => assert_eq!(name, "hidden"),
        other => panic!("{other:?}"),
    }
}

/// The progress bar is a side channel: the observer sees every step once, in order, with a
/// finite loss, and neither it nor `progress` (the stderr bar) changes the fit.
#[test]
fn progress_reports_every_step_and_changes_nothing() {
    let sim = nonlinear_additive(3, 1, 4, 201, 0).unwrap();
    let quiet = WorldModelConfig {
        steps: 40,
        batch_size: 64,
        progress: false,
        ..cfg(5)
    };
    let shown = WorldModelConfig {
        progress: true,
        ..quiet.clone()
    };
    let mut seen = Vec::new();
    let observed = fit_masked_world_model_observed(&sim.data, &quiet, &mut |step, total, loss| {
        seen.push((step, total, loss));
    })
    .unwrap();
    assert_eq!(
        seen.iter().map(|s| s.0).collect::<Vec<_>>(),
        (1..=40).collect::<Vec<_>>()
    );
    assert!(seen.iter().all(|s| s.1 == 40 && s.2.is_finite()));
    let a = fit_masked_world_model(&sim.data, &quiet).unwrap();
    let b = fit_masked_world_model(&sim.data, &shown).unwrap();
    assert_eq!(a, b);
    assert_eq!(a, observed);
    // `progress` is a config field (JSON), default on
    assert!(WorldModelConfig::default().progress);
    let from_json: WorldModelConfig = serde_json::from_str(r#"{"progress": false}"#).unwrap();
    assert!(!from_json.progress);
}
