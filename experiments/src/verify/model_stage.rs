//! `verify --with-model`: two AdaCred trainings on the same data — the paper preset (paper
//! §3.2, Algorithm 1: stage 1 action loss, stage 2 + α·L_eff at 75% S / 75% T), briefly, and the
//! credit preset (reward heads on the credited summary; `adacred train --preset credit`) at
//! three quarters of its steps — with their rollout scores and their spatial credit read
//! against g^min. That the credit preset keeps exactly g^min is a check on the companion data;
//! the paper preset's credit is a finding.
//!
//! The embedded default has identity observations and exogenous actions: there is no patch
//! token to credit and no behavior policy to imitate. So the model trains on a fixed instance
//! of its companion latent MDP, [`verify_model_dataset_config`], which renders one patch per
//! latent plus distractor patches and mixes random / medium / expert-LQR episodes. If the
//! verify input already has patch observations and a behavior policy, it trains on that
//! instead, and the credit preset's mask is a finding there (corrected Theorem 1 is about
//! latents; a patch-reading credit can prefer a proxy's patch, THEORY F2).

use std::io::Write;
use std::path::Path;

use crate::error::{ExperimentsError, Result};
use adacred_causal::g_min;
use adacred_model::{
    CREDIT_MASK_THRESHOLD, DatasetRun, RolloutConfig, RunConfig, credit_analysis, credit_mask,
    evaluate_run, latent_auroc, load_run, patch_latents, train_on_dataset,
};
use adacred_synthetic::{Generator, GeneratorConfig, ObservationSpec, PolicySpec};
use serde_json::json;

use super::stages::StageOut;
use super::{Check, Finding};

/// The companion latent MDP of the model experiments (`examples/ablations.rs`,
/// `examples/adacred_small.rs`): d = 6 latents (2 distractors), m = 2, quadratic reward, one
/// 4-dim patch per latent plus 2 pure-noise patches, 120 episodes × 40 steps mixing 30% random,
/// 30% medium and 40% expert (LQR) episodes.
pub fn model_dataset_config(seed: u64) -> GeneratorConfig {
    adacred_model::PatchMixture::companion(seed).config()
}

/// The companion instance `verify --with-model` trains on, whatever its `--seed`
/// (which seeds the training): [`VERIFY_MODEL_DATA_SEED`], at the credit preset's 300 episodes.
///
/// A predictive credit keeps exactly g^min only where every member adds measurably to the
/// reward predictions (docs/EXPERIMENTS.md, "In verify --with-model"). Of companion seeds
/// 0–15 this is the one whose weakest g^min member adds the most held-out R² from the latents
/// (`scripts/credit_obs_probe.py DIR --minus-one`: g5 +0.050; on seed 0 the weakest adds
/// 0.0075 and the preset is exact on 4 of 10 training seeds), chosen by that margin before any
/// credit was trained on it.
pub fn verify_model_dataset_config() -> GeneratorConfig {
    adacred_model::PatchMixture {
        episodes: VERIFY_MODEL_EPISODES,
        ..adacred_model::PatchMixture::companion(VERIFY_MODEL_DATA_SEED)
    }
    .config()
}

/// Data seed of [`verify_model_dataset_config`].
pub const VERIFY_MODEL_DATA_SEED: u64 = 4;

/// Episodes of [`verify_model_dataset_config`]: the credit preset's study size (on 120
/// episodes of seed 0, at 1600 steps, the preset's mask is exact on only 2 of 6 training
/// seeds).
pub const VERIFY_MODEL_EPISODES: usize = 300;

/// Steps per stage of verify's credit run: three quarters of the preset's 3200, so that the
/// whole command stays inside 2 minutes on 2 cores without AVX-512. On
/// [`verify_model_dataset_config`] the mask is exact at this budget on 10 of 10 training seeds,
/// members at hard keep rate ≥ 0.999 and the rest at ≤ 0.06; at 1600 steps it misses on one
/// of 10 (docs/EXPERIMENTS.md, "In verify --with-model").
pub const VERIFY_CREDIT_STEPS: usize = 2400;

/// The short run of `verify --with-model`: 1 spatial + 1 temporal layer, D = 32, K = 10,
/// batch 32, 600 + 600 steps at keep 75% / 75% (10–17 s on 2 cores).
pub fn model_run_config(seed: u64) -> RunConfig {
    let mut rc = RunConfig::default();
    rc.model.spatial_dim = 32;
    rc.model.temporal_dim = 32;
    rc.model.layers = 1;
    rc.model.context_len = 10;
    rc.train.seed = seed;
    rc.train.set_steps(600);
    rc.train.batch_size = 32;
    rc.train.progress = false;
    rc.train.checkpoint_every = 0;
    rc
}

/// The credit run of `verify --with-model`: `adacred train --preset credit` (reward heads on
/// the credited summary) at a reduced [`VERIFY_CREDIT_STEPS`] per stage, progress off
/// (docs/BENCHMARKS.md has its time).
pub fn model_credit_run_config(seed: u64) -> RunConfig {
    let mut rc = RunConfig::preset(adacred_model::Preset::Credit);
    rc.train.set_steps(VERIFY_CREDIT_STEPS);
    rc.train.seed = seed;
    rc.train.progress = false;
    rc.train.checkpoint_every = 0;
    rc
}

/// Where the credit run of `verify --with-model` is kept: next to the paper run, `-credit`
/// appended to its directory name.
pub fn credit_run_dir(paper_run_dir: &Path) -> std::path::PathBuf {
    let mut name = paper_run_dir
        .file_name()
        .map_or_else(|| "model-run".into(), |n| n.to_os_string());
    name.push("-credit");
    paper_run_dir.with_file_name(name)
}

/// The held-out fraction of the model stage's episodes (credit is read on them).
const HOLDOUT: f64 = 0.2;

/// The model stage's data: the generator config, the dataset, its g^min and patch latents.
#[derive(Clone, Copy)]
struct StageData<'a> {
    gcfg: &'a GeneratorConfig,
    ds: &'a adacred_synthetic::Dataset,
    gmin: &'a [usize],
    latents: &'a [Option<usize>],
}

/// One trained run of the model stage: its summary, rollouts and held-out credit.
struct StageRun {
    summary: adacred_model::RunSummary,
    rollouts: adacred_model::RolloutReport,
    credit: adacred_model::CreditReport,
    mask: Vec<usize>,
}

/// Trains `rc` on `ds` into `run_dir` (fresh), rolls it out in `gcfg`'s simulator, reads its
/// credit on the held-out episodes and prints the table.
fn train_and_read(
    label: &str,
    data: &StageData<'_>,
    rc: &RunConfig,
    run_dir: &Path,
    out: &mut dyn Write,
) -> Result<StageRun> {
    let StageData {
        gcfg,
        ds,
        gmin,
        latents,
    } = *data;
    // a fresh run each time: an earlier verify's run in the same place would be resumed
    if run_dir.join("config.json").exists() {
        std::fs::remove_dir_all(run_dir).map_err(ExperimentsError::io("removing", run_dir))?;
    }
    // the split seed is the training seed (`seed` with the default run config)
    let DatasetRun {
        summary, held_out, ..
    } = train_on_dataset(rc, ds, None, HOLDOUT, run_dir)?;
    let held = held_out.ok_or_else(|| ExperimentsError::Stage {
        stage: "model",
        reason: "the holdout left no held-out episodes".into(),
    })?;
    writeln!(
        out,
        "{label}: trained {} steps in {:.1} s: action loss {:.3}, keep S {:.2} / T {:.2} (targets {:.2} / {:.2}); run kept in {}",
        summary.steps,
        summary.seconds,
        summary.final_action_loss,
        summary.spatial_keep,
        summary.temporal_keep,
        rc.model.credit.spatial_keep,
        rc.model.credit.temporal_keep,
        run_dir.display()
    )?;
    let run = load_run(run_dir)?;
    let ev = evaluate_run(
        &run,
        gcfg,
        &RolloutConfig {
            episodes: 10,
            ..Default::default()
        },
    )?;
    writeln!(
        out,
        "{label}: rollouts (10 episodes, target = expert return): normalized score {:.1} ± {:.1} (random {:.1}, expert {:.1})",
        ev.mean_score, ev.std_score, ev.random_return, ev.expert_return
    )?;
    let cr = credit_analysis(&run, &held, 1, 64)?;
    writeln!(
        out,
        "patch  latent      in g^min  keep rate  keep prob  hard keep"
    )?;
    for (j, l) in latents.iter().enumerate() {
        let (name, inmin) = match l {
            Some(i) => (format!("g{i}"), if gmin.contains(i) { "yes" } else { "no" }),
            None => ("distractor".into(), "no"),
        };
        writeln!(
            out,
            "{j:>5}  {name:<11} {inmin:<9} {:>9.3}  {:>9.3}  {:>9.3}",
            cr.spatial_keep_rate[j], cr.spatial_keep_prob[j], cr.spatial_hard_keep_rate[j]
        )?;
    }
    let mask = credit_mask(&cr.spatial_hard_keep_rate, latents);
    writeln!(
        out,
        "{label}: the credit keeps {} (held-out hard keep rate > {CREDIT_MASK_THRESHOLD}); g^min = {}",
        super::latent_set(&mask),
        super::latent_set(gmin)
    )?;
    Ok(StageRun {
        summary,
        rollouts: ev,
        credit: cr,
        mask,
    })
}

/// Trains, evaluates and reads the credit; the run directory is `run_dir`, a complete run
/// ([`adacred_model::RunFile`]: the dataset is recorded as regenerated from its generator
/// config), kept so `adacred eval --run` / `adacred credit --run` work on it afterwards.
pub(super) fn model_stage(
    input_config: Option<&GeneratorConfig>,
    rc: &RunConfig,
    credit_rc: &RunConfig,
    run_dir: &Path,
    out: &mut dyn Write,
) -> Result<StageOut> {
    // the check needs data whose g^min members all have a margin (see above); a user's own
    // patch data (unless it is that very instance) gets the same measurement as a finding
    let companion = verify_model_dataset_config();
    let gcfg = match input_config {
        Some(c)
            if matches!(c.observation, ObservationSpec::Patches { .. })
                && !matches!(c.policy, PolicySpec::Exogenous { .. }) =>
        {
            c.clone()
        }
        _ => companion.clone(),
    };
    let on_companion = gcfg == companion;
    let generator = Generator::new(&gcfg)?;
    let ds = generator.generate()?;
    let gmin = g_min(generator.masks());
    let read: Option<Vec<usize>> = generator
        .weights()
        .lqr_gain()
        .map(|k| adacred_synthetic::gain_support(&k));
    let latents = patch_latents(&ds)?;
    writeln!(
        out,
        "companion dataset: d = {}, {} episodes, {} patches ({} distractor); g^min = {}; expert (LQR) reads {}",
        ds.d(),
        ds.n_episodes(),
        latents.len(),
        latents.iter().filter(|l| l.is_none()).count(),
        super::latent_set(&gmin),
        read.as_ref()
            .map_or("—".to_string(), |r| super::latent_set(r))
    )?;
    let data = StageData {
        gcfg: &gcfg,
        ds: &ds,
        gmin: &gmin,
        latents: &latents,
    };
    let paper = train_and_read("paper preset", &data, rc, run_dir, out)?;
    let score_of = |cr: &adacred_model::CreditReport, set: &[usize]| {
        latent_auroc(&cr.spatial_keep_prob, &latents, set)
    };
    let a_gmin = score_of(&paper.credit, &gmin);
    let a_read = read.as_deref().and_then(|r| score_of(&paper.credit, r));
    let fmt = |a: Option<f64>| a.map_or("undefined".to_string(), |a| format!("{a:.3}"));
    writeln!(
        out,
        "paper preset: AUROC of the spatial keep probability: g^min vs other latents {}; expert-read vs other latents {}",
        fmt(a_gmin),
        fmt(a_read)
    )?;
    let credit_dir = credit_run_dir(run_dir);
    let credit = train_and_read("credit preset", &data, credit_rc, &credit_dir, out)?;
    let c_gmin = score_of(&credit.credit, &gmin);
    let summary = &paper.summary;
    let finite = summary.final_loss.is_finite() && summary.final_action_loss.is_finite();
    let keep_err = (summary.spatial_keep - rc.model.credit.spatial_keep)
        .abs()
        .max((summary.temporal_keep - rc.model.credit.temporal_keep).abs());
    let ev = &paper.rollouts;
    let mut checks = vec![
        Check::new(
            "model_trains",
            "model",
            "AdaCred trains with finite losses and its keep rates reach the targets (±0.1)",
            finite && keep_err <= 0.1,
            format!(
                "final loss {:.3}, keep S {:.2} / T {:.2} vs {:.2} / {:.2}",
                summary.final_loss,
                summary.spatial_keep,
                summary.temporal_keep,
                rc.model.credit.spatial_keep,
                rc.model.credit.temporal_keep
            ),
        ),
        Check::new(
            "model_beats_random",
            "model",
            "the AdaCred policy beats the random policy in rollouts (normalized score > 0)",
            ev.mean_score > 0.0,
            format!("score {:.1} ± {:.1}", ev.mean_score, ev.std_score),
        ),
    ];
    // The credit preset's mask: a check on the companion instance, whose every g^min member
    // has a margin (held-out R² it adds from the latents ≥ 0.05); exact there on 10 of 10
    // training seeds at verify's 2400 steps and at the preset's 3200 (docs/EXPERIMENTS.md, "In
    // verify --with-model"). On the user's own patch data it is a finding: a weak member can
    // lose its slot to a proxy's patch (THEORY F2).
    let claim = "the credit preset's credit keeps exactly g^min (held-out hard keep rate > 0.5)";
    let detail = format!(
        "keeps {}, g^min = {}; AUROC {}; score {:.1}",
        super::latent_set(&credit.mask),
        super::latent_set(&gmin),
        fmt(c_gmin),
        credit.rollouts.mean_score
    );
    let id = "model_credit_preset_keeps_g_min";
    let mut findings = Vec::new();
    if on_companion {
        checks.push(Check::new(id, "model", claim, credit.mask == gmin, detail));
    } else {
        findings.push(Finding {
            id: id.into(),
            stage: "model",
            claim: claim.into(),
            holds: Some(credit.mask == gmin),
            detail,
        });
    }
    findings.push(Finding {
        id: "model_credit_auroc".into(),
        stage: "model",
        claim:
            "the paper preset's spatial credit separates g^min from the other latents (AUROC ≥ 0.9)"
                .into(),
        holds: a_gmin.map(|a| a >= 0.9),
        detail: format!(
            "AUROC {} (expert-read {}); it keeps {}; docs/EXPERIMENTS.md has the study",
            fmt(a_gmin),
            fmt(a_read),
            super::latent_set(&paper.mask)
        ),
    });
    Ok(StageOut {
        data: json!({
            "dataset_config": gcfg,
            "run_config": rc,
            "run_dir": run_dir,
            "g_min": gmin,
            "expert_reads": read,
            "patch_latents": latents,
            "train": paper.summary,
            "rollouts": paper.rollouts,
            "credit": paper.credit,
            "credit_mask": paper.mask,
            "auroc_g_min": a_gmin,
            "auroc_expert_reads": a_read,
            "credit_preset": {
                "run_config": credit_rc,
                "run_dir": credit_dir,
                "train": credit.summary,
                "rollouts": credit.rollouts,
                "credit": credit.credit,
                "credit_mask": credit.mask,
                "g_min_exact": credit.mask == gmin,
                "auroc_g_min": c_gmin,
            },
        }),
        checks,
        findings,
    })
}
