//! The credit objective tied to Theorem 1: reward heads r_{t+1..t+H} on the credited spatial
//! summary (given the actions taken), and the option that keeps the action loss out of the
//! spatial stream.

mod common;

use adacred_model::candle_core::{Device, Tensor};
use adacred_model::{
    CreditMode, KeepRule, Model, ModelConfig, ModelError, ModelKind, RunConfig, TrajectoryData,
    WindowBatch, losses,
};
use common::shape;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

fn data(discrete: bool) -> TrajectoryData {
    common::toy(discrete, 4)
}

/// The tiny AdaCred config with `h` reward heads.
fn tiny(h: usize) -> ModelConfig {
    let mut c = common::tiny(ModelKind::AdaCred);
    c.credit.reward_horizons = h;
    c
}

fn batch(d: &TrajectoryData, k: usize, h: usize) -> (Vec<(usize, usize)>, WindowBatch) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let w = d.sample_windows(6, k, &mut rng).unwrap();
    let mut b = d.batch(&w, k, 1.0, 0.1, &Device::Cpu).unwrap();
    if h > 0 {
        b.future = Some(
            d.future_rewards(&w, k, h, d.reward_scale(), &Device::Cpu)
                .unwrap(),
        );
    }
    (w, b)
}

fn flat(t: &Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1::<f32>().unwrap()
}

/// Entry (b, j, h) is the standardized r_{t+1+h} of step t = t0 + j, valid iff inside the
/// episode, with the action a_{t+h} that earned it — recomputed here from the episodes.
#[test]
fn future_reward_targets_are_the_standardized_later_rewards_and_their_actions() {
    for discrete in [false, true] {
        let d = data(discrete);
        let (k, h) = (4, 3);
        // windows that end at the episode's end, so some horizons fall outside
        let w: Vec<(usize, usize)> = vec![(0, 0), (1, 20), (3, 19)];
        let scale = d.reward_scale();
        let f = d.future_rewards(&w, k, h, scale, &Device::Cpu).unwrap();
        let (values, valid, actions) = (flat(&f.values), flat(&f.valid), flat(&f.actions));
        let aw = d.action_space().width();
        let mut outside = 0;
        for (bi, &(e, t0)) in w.iter().enumerate() {
            let ep = &d.episodes()[e];
            for j in 0..k {
                for hi in 0..h {
                    let at = (bi * k + j) * h + hi;
                    let t = t0 + j + 1 + hi;
                    if t < ep.len() {
                        let want = (f64::from(ep.rewards[t]) - scale.mean) / scale.std;
                        assert!((f64::from(values[at]) - want).abs() < 1e-5, "{e} {t}");
                        assert_eq!(valid[at], 1.0);
                        let a = &actions[at * aw..(at + 1) * aw];
                        if discrete {
                            let code = ep.actions[t - 1] as usize;
                            for (c, v) in a.iter().enumerate() {
                                assert_eq!(*v, if c == code { 1.0 } else { 0.0 });
                            }
                        } else {
                            assert_eq!(a, &ep.actions[(t - 1) * aw..t * aw]);
                        }
                    } else {
                        outside += 1;
                        assert_eq!((values[at], valid[at]), (0.0, 0.0));
                        assert!(actions[at * aw..(at + 1) * aw].iter().all(|v| *v == 0.0));
                    }
                }
            }
        }
        // the windows at the end make both cases occur
        assert!(outside > 0 && outside < w.len() * k * h, "{outside}");
        // the scale standardizes: the valid targets of every step have mean near 0
        let all = d
            .future_rewards(&d.windows(k), k, 1, scale, &Device::Cpu)
            .unwrap();
        let (v, ok) = (flat(&all.values), flat(&all.valid));
        let n: f32 = ok.iter().sum();
        let mean: f32 = v.iter().zip(&ok).map(|(x, o)| x * o).sum::<f32>() / n;
        assert!(mean.abs() < 0.5, "mean of standardized targets {mean}");
    }
}

/// The heads are registered after every other parameter, so a model with heads has the same
/// weights — and the same action predictions — as the model without them; the predictions
/// appear only when the batch carries the targets' actions.
#[test]
fn reward_heads_add_a_prediction_and_change_nothing_else() {
    let d = data(false);
    let (plain_cfg, heads_cfg) = (tiny(0), tiny(3));
    let (plain, _) = Model::build(&plain_cfg, shape(&d), 1, &Device::Cpu).unwrap();
    let (heads, _) = Model::build(&heads_cfg, shape(&d), 1, &Device::Cpu).unwrap();
    let (_, b) = batch(&d, 4, 3);
    let mut no_future = b.clone();
    no_future.future = None;
    for mode in [CreditMode::Off, CreditMode::TopK { drop: false }] {
        let p = plain.forward(&b, mode, None).unwrap();
        let q = heads.forward(&b, mode, None).unwrap();
        assert_eq!(flat(&p.pred), flat(&q.pred), "{mode:?}");
        assert!(p.reward_pred.is_none());
        let r = q.reward_pred.as_ref().expect("reward predictions");
        assert_eq!(r.dims(), &[6, 4, 3]);
        assert!(flat(r).iter().all(|v| v.is_finite()));
        let q2 = heads.forward(&no_future, mode, None).unwrap();
        assert!(q2.reward_pred.is_none());
    }
    // the reward term enters the total only with heads and targets
    let out = heads.forward(&b, CreditMode::Off, None).unwrap();
    let l = losses(&out, &b, &heads_cfg).unwrap();
    let (total, action, reward) = (
        l.total.to_scalar::<f32>().unwrap(),
        l.action.to_scalar::<f32>().unwrap(),
        l.reward.to_scalar::<f32>().unwrap(),
    );
    assert!(reward > 0.0);
    let beta = heads_cfg.credit.reward_weight as f32;
    assert!((total - (action + beta * reward)).abs() < 1e-5 * total.abs().max(1.0));
}

/// Squared gradient norm of `loss` over the parameters whose name starts with `prefix`.
fn grad_of(loss: &Tensor, ps: &adacred_model::ParamStore, prefix: &str) -> f32 {
    let g = loss.backward().unwrap();
    ps.iter()
        .filter(|(n, _)| n.starts_with(prefix))
        .map(|(_, p)| {
            g.get(p.var.as_tensor()).map_or(0.0, |t| {
                t.sqr()
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .to_scalar::<f32>()
                    .unwrap()
            })
        })
        .sum()
}

/// `action_trains_credit = false`: the action loss sends no gradient to the spatial stream,
/// its pooling or the spatial credit; the reward heads do. With `true` (the paper) the action
/// loss reaches the spatial credit.
#[test]
fn the_action_loss_can_be_kept_out_of_the_spatial_credit() {
    let d = data(false);
    for action_trains in [true, false] {
        let mut cfg = tiny(3);
        cfg.credit.action_trains_credit = action_trains;
        let (model, ps) = Model::build(&cfg, shape(&d), 1, &Device::Cpu).unwrap();
        let (_, b) = batch(&d, 4, 3);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let out = model
            .forward(&b, CreditMode::Gumbel { tau: 1.0 }, Some(&mut rng))
            .unwrap();
        let l = losses(&out, &b, &cfg).unwrap();
        for prefix in ["credit.spatial.", "spatial.", "pool.", "embed.patch"] {
            let from_action = grad_of(&l.action, &ps, prefix);
            let from_reward = grad_of(&l.reward, &ps, prefix);
            assert!(from_reward > 0.0 && from_reward.is_finite(), "{prefix}");
            if action_trains {
                assert!(from_action > 0.0, "{prefix}: {from_action}");
            } else {
                assert_eq!(from_action, 0.0, "{prefix}");
            }
        }
        // the temporal stream is trained by the action loss either way
        assert!(grad_of(&l.action, &ps, "temporal.") > 0.0);
    }
}

#[test]
fn reward_head_settings_are_validated() {
    let mut rc = RunConfig::default();
    rc.model.credit.reward_horizons = 65;
    let e = rc.check().unwrap_err();
    assert!(
        matches!(&e, ModelError::Config { field, .. } if *field == "model.credit.reward_horizons"),
        "{e}"
    );
    let mut rc = RunConfig::default();
    rc.model.credit.action_trains_credit = false;
    let e = rc.check().unwrap_err();
    assert!(e.to_string().contains("reward_horizons"), "{e}");
    let mut rc = RunConfig::default();
    rc.model.credit.reward_horizons = 2;
    rc.model.credit.reward_weight = f64::NAN;
    assert!(rc.check().is_err());
    // the presets are valid, the paper preset is the default, and the credit preset has heads
    for p in adacred_model::Preset::ALL {
        RunConfig::preset(p).check().unwrap();
        assert_eq!(p.name().parse::<adacred_model::Preset>().unwrap(), p);
    }
    assert_eq!(
        RunConfig::preset(adacred_model::Preset::Paper),
        RunConfig::default()
    );
    assert!(
        RunConfig::preset(adacred_model::Preset::Credit)
            .model
            .credit
            .reward_horizons
            > 0
    );
    assert!("papr".parse::<adacred_model::Preset>().is_err());
    // an older config without the new keys still reads, with the paper's values
    let old: RunConfig = serde_json::from_str(r#"{"model": {"credit": {"alpha": 1.0}}}"#).unwrap();
    assert_eq!(old.model.credit.reward_horizons, 0);
    assert!(old.model.credit.action_trains_credit);
}

/// A planted easy case (seconds): d = 4 latents, three of them in g^min, two pure-noise
/// patches, the credit preset at a tiny budget. Its held-out keep probabilities must
/// rank every g^min patch above every noise patch (AUROC 1 of g^min patches vs noise patches;
/// the latent outside g^min is left out).
/// Under chance — exchangeable keep scores — that order has probability 1 / C(5, 2) = 0.1; the
/// paper preset at the same budget is not asked for it (its credit barely moves, see
/// docs/EXPERIMENTS.md).
#[test]
fn the_credit_preset_ranks_g_min_above_noise_patches() {
    let mix = adacred_model::PatchMixture {
        d: 4,
        n_distractors: 1,
        distractor_patches: 2,
        episodes: 60,
        horizon: 24,
        ..adacred_model::PatchMixture::companion(2)
    };
    let generator = adacred_synthetic::Generator::new(&mix.config()).unwrap();
    let ds = generator.generate().unwrap();
    let gmin = adacred_causal::g_min(generator.masks());
    let latents = adacred_model::patch_latents(&ds).unwrap();
    let data = TrajectoryData::from_dataset(&ds).unwrap();
    let (train_data, held) = data.split(0.8, 2).unwrap();
    let mut rc = RunConfig::preset(adacred_model::Preset::Credit);
    rc.model.spatial_dim = 16;
    rc.model.temporal_dim = 16;
    rc.model.context_len = 4;
    rc.train.set_steps(800);
    rc.train.batch_size = 32;
    rc.train.progress = false;
    rc.train.checkpoint_every = 0;
    let dir = tempfile::tempdir().unwrap();
    adacred_model::train(&rc, &train_data, dir.path()).unwrap();
    let run = adacred_model::load_run(dir.path()).unwrap();
    let cr = adacred_model::credit_analysis(&run, &held, 1, 64).unwrap();
    let (mut scores, mut labels) = (Vec::new(), Vec::new());
    for (p, l) in cr.spatial_keep_prob.iter().zip(&latents) {
        match l {
            Some(i) if gmin.contains(i) => {
                scores.push(*p);
                labels.push(true);
            }
            None => {
                scores.push(*p);
                labels.push(false);
            }
            Some(_) => {}
        }
    }
    assert!(labels.iter().filter(|l| **l).count() >= 2, "g^min {gmin:?}");
    let a = adacred_model::auroc(&scores, &labels).unwrap();
    assert_eq!(
        a, 1.0,
        "keep probabilities {:?} of {latents:?}, g^min {gmin:?}",
        cr.spatial_keep_prob
    );
}

/// Mean of a keep tensor.
fn mean_of(t: &Tensor) -> f64 {
    t.mean_all().unwrap().to_scalar::<f32>().unwrap() as f64
}

/// L_eff recomputed from the keep masks: the ratio terms ((mean per sample − ρ)·ω)², with only
/// the excess counted under `at_most`, averaged over blocks, plus γ·(mean spatial kept
/// fraction).
fn eff_by_hand(out: &adacred_model::ForwardOut, cfg: &ModelConfig) -> f64 {
    let wmax = cfg.spatial_dim.max(cfg.temporal_dim) as f64;
    let mut terms = Vec::new();
    for (keeps, rho, w) in [
        (
            &out.spatial_keep,
            cfg.credit.spatial_keep,
            cfg.spatial_dim as f64 / wmax,
        ),
        (
            &out.temporal_keep,
            cfg.credit.temporal_keep,
            cfg.temporal_dim as f64 / wmax,
        ),
    ] {
        for k in keeps {
            let per_sample = k.mean(1).unwrap().to_vec1::<f32>().unwrap();
            let sq: Vec<f64> = per_sample
                .iter()
                .map(|&r| {
                    let e = r as f64 - rho;
                    let e = match cfg.credit.keep_rule {
                        KeepRule::Target => e,
                        KeepRule::AtMost => e.max(0.0),
                    };
                    (e * w).powi(2)
                })
                .collect();
            terms.push(sq.iter().sum::<f64>() / sq.len() as f64);
        }
    }
    let ratio = terms.iter().sum::<f64>() / terms.len() as f64;
    let kept = out.spatial_keep.iter().map(mean_of).sum::<f64>() / out.spatial_keep.len() as f64;
    ratio + cfg.credit.keep_penalty * kept
}

/// `keep_rule = at_most` counts only a kept fraction above ρ (so a 100% budget costs nothing),
/// and `keep_penalty` γ adds γ times the mean kept fraction of the spatial blocks; both checked
/// against a recomputation from the same forward pass, with ρ below and above the kept
/// fractions so that each branch of the rule is taken.
#[test]
fn the_keep_rule_and_the_keep_penalty_enter_l_eff_as_documented() {
    let d = data(false);
    let base = tiny(3);
    let (model, _) = Model::build(&base, shape(&d), 1, &Device::Cpu).unwrap();
    let (_, b) = batch(&d, 4, 3);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let out = model
        .forward(&b, CreditMode::Gumbel { tau: 1.0 }, Some(&mut rng))
        .unwrap();
    let kept: Vec<f64> = out.spatial_keep.iter().map(mean_of).collect();
    // the kept fractions lie strictly inside (0, 1), so ρ = 0.05 and ρ = 1 sit on either side
    assert!(kept.iter().all(|k| *k > 0.05 && *k < 1.0), "{kept:?}");
    let mut seen_zero = false;
    for rule in [KeepRule::Target, KeepRule::AtMost] {
        for rho in [0.05, 0.5, 1.0] {
            for gamma in [0.0, 0.3] {
                let mut cfg = base.clone();
                cfg.credit.keep_rule = rule;
                cfg.credit.spatial_keep = rho;
                cfg.credit.temporal_keep = rho;
                cfg.credit.keep_penalty = gamma;
                let l = losses(&out, &b, &cfg).unwrap();
                let eff = l.eff.to_scalar::<f32>().unwrap() as f64;
                let want = eff_by_hand(&out, &cfg);
                // f32 sums of a few hundred values: 1e-5 relative is ~50 ulps of slack
                assert!(
                    (eff - want).abs() <= 1e-5 * want.abs().max(1e-3),
                    "{rule:?} ρ {rho} γ {gamma}: {eff} vs {want}"
                );
                if rule == KeepRule::AtMost && rho == 1.0 && gamma == 0.0 {
                    assert_eq!(eff, 0.0, "a 100% budget is never exceeded");
                    seen_zero = true;
                }
                if rule == KeepRule::Target && rho == 1.0 {
                    assert!(eff > 0.0, "the target rule pulls toward 100%");
                }
            }
        }
    }
    assert!(seen_zero);
}

#[test]
fn keep_settings_are_validated_and_default_to_the_paper() {
    for bad in [
        -0.1,
        f64::NAN,
        f64::INFINITY,
        adacred_model::MAX_KEEP_PENALTY * 2.0,
    ] {
        let mut rc = RunConfig::default();
        rc.model.credit.keep_penalty = bad;
        let e = rc.check().unwrap_err();
        assert!(
            matches!(&e, ModelError::Config { field, .. } if *field == "model.credit.keep_penalty"),
            "{bad}: {e}"
        );
    }
    let e =
        serde_json::from_str::<RunConfig>(r#"{"model": {"credit": {"keep_rule": "at_least"}}}"#)
            .unwrap_err();
    assert!(e.to_string().contains("at_most"), "{e}");
    let old: RunConfig = serde_json::from_str(r#"{"model": {"credit": {"alpha": 1.0}}}"#).unwrap();
    assert_eq!(old.model.credit.keep_rule, KeepRule::Target);
    assert_eq!(old.model.credit.keep_penalty, 0.0);
    let rc: RunConfig = serde_json::from_str(
        r#"{"model": {"credit": {"keep_rule": "at_most", "keep_penalty": 0.5}}}"#,
    )
    .unwrap();
    rc.check().unwrap();
    assert_eq!(rc.model.credit.keep_rule, KeepRule::AtMost);
}
