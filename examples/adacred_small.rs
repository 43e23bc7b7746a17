//! # Lesson 8 — a small AdaCred training run and its credit readout
//!
//! **What it teaches.** The AdaCred transformer (paper §3.2) on data whose truth we know. Each
//! observation is one *patch token per latent* (a fixed random nonlinear embedding of g_{i,t}
//! plus noise) plus pure-noise distractor patches, so a spatial token *is* a latent and the
//! model's spatial credit can be read directly against g^min:
//! 1. build a linear-quadratic latent MDP (6 latents, 2 of them outside g^min) and a mixture of
//!    random / medium / expert-LQR episodes, as offline-RL datasets are;
//! 2. train in two stages — stage 1 the action loss only, stage 2 adds the crediting gates
//!    (Gumbel-sigmoid, straight-through) and L_eff, which pulls the kept fraction to ρ = 75%;
//! 3. score the policy by rollouts in the generator's simulator (normalized: random = 0,
//!    expert = 100), conditioned on the expert's return (Decision-Transformer style);
//! 4. read the credit: per patch, how often it survives the spatial block (top-⌈ρN⌉ rule) and
//!    its mean keep probability; the AUROC of the keep probability for "in g^min".
//!
//! The model and training are deliberately tiny, so the credit printed here demonstrates the
//! pipeline, not a result: docs/EXPERIMENTS.md holds the measured ablations, and the training
//! curves of the run can be drawn with `adacred plot --results <out>/metrics.jsonl --out DIR`.
//!
//! **Paper.** §3.2 (spatial + temporal causal transformer, token crediting, L_eff; stage 1 and
//! stage 2), §3.1 Theorem 1 (g^min, the set credit should keep); docs/EXPERIMENTS.md.
//!
//! **Run.** `cargo run --release --example adacred_small [-- --stage1-steps 120 --stage2-steps 120
//! --out DIR]` (about 20 s on 2 cores). Its test trains 10 + 10 steps and checks the plumbing
//! (log, stages, keep budget), not the quality of the credit.

use std::path::PathBuf;

use adacred::causal::g_min;
use adacred::model::{
    MetricsLog, MetricsRecord, RolloutConfig, RunConfig, TrajectoryData, auroc, credit_analysis,
    evaluate_run, load_run, patch_latents, train,
};
use adacred::synthetic::Generator;
use clap::Parser;

#[derive(Parser)]
struct Args {
    /// Seed of the latent MDP.
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Steps of stage 1 (action loss only).
    #[arg(long, default_value_t = 120)]
    stage1_steps: usize,
    /// Steps of stage 2 (crediting + L_eff).
    #[arg(long, default_value_t = 120)]
    stage2_steps: usize,
    /// Rollout episodes for the normalized score.
    #[arg(long, default_value_t = 8)]
    rollouts: usize,
    /// Run directory (default: a fresh directory under the system temp dir).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The lesson's knobs.
struct Settings {
    seed: u64,
    stage1_steps: usize,
    stage2_steps: usize,
    rollouts: usize,
    episodes: usize,
    out: PathBuf,
}

/// One observation patch and its credit.
struct PatchCredit {
    /// The latent it renders (`None`: a distractor patch).
    latent: Option<usize>,
    in_g_min: bool,
    keep_rate: f64,
    keep_prob: f64,
}

/// What the lesson computed.
struct Summary {
    steps: usize,
    seconds: f64,
    final_action_loss: f64,
    spatial_keep: f64,
    temporal_keep: f64,
    /// The metrics log the run wrote (one record per `log_every` = 5 steps).
    log: Vec<MetricsRecord>,
    mean_score: f64,
    std_score: f64,
    random_return: f64,
    expert_return: f64,
    patches: Vec<PatchCredit>,
    /// ⌈ρ_S · patches⌉: how many patches the top-k rule keeps per window.
    kept_per_window: usize,
    auroc: Option<f64>,
}

fn lesson(set: &Settings) -> anyhow::Result<Summary> {
    // 1. A linear-quadratic latent MDP: 6 latents, 2 of them distractors (no path to reward),
    //    rendered as one 4-dim patch each plus 2 pure-noise patches. The behavior data mixes
    //    random, medium (a damped LQR gain) and expert (LQR) episodes.
    //    (`adacred::experiments::verify::model_dataset_config`, shared with the ablations;
    //    `verify --with-model` trains on its seed-4 instance at 300 episodes; quadratic reward,
    //    so the LQ expert is the exact optimum.)
    let mut g = adacred::experiments::verify::model_dataset_config(set.seed);
    g.episodes.n_episodes = set.episodes;
    g.episodes.horizon = 40;
    let ds = Generator::new(&g)?.generate()?;
    let gmin = g_min(ds.masks().expect("generated data carries its truth"));
    // patch j renders latent latents[j] (None for the distractor patches)
    let latents = patch_latents(&ds)?;
    let data = TrajectoryData::from_dataset(&ds)?;
    let (train_data, held_out) = data.split(0.8, 0)?; // by episode

    // 2. A tiny model (1 layer, 32-d, context of 5 steps); stage 1 then stage 2 with the
    //    default crediting targets ρ_S = ρ_T = 0.75.
    let mut rc = RunConfig::default();
    rc.model.spatial_dim = 32;
    rc.model.temporal_dim = 32;
    rc.model.layers = 1;
    rc.model.context_len = 5;
    rc.train.stage1_steps = set.stage1_steps;
    rc.train.stage2_steps = set.stage2_steps;
    rc.train.batch_size = 32;
    rc.train.log_every = 5; // one metrics record (means over 5 steps) every 5 steps
    rc.train.progress = false;
    rc.train.checkpoint_every = 0;
    let _ = std::fs::remove_dir_all(&set.out); // a fresh run, not a resume
    let summary = train(&rc, &train_data, &set.out)?;
    let log = MetricsLog::read(&set.out.join("metrics.jsonl"))?;

    // 3. Rollouts in the simulator, conditioned on the expert's return.
    let run = load_run(&set.out)?;
    let ev = evaluate_run(
        &run,
        &g,
        &RolloutConfig {
            episodes: set.rollouts,
            ..Default::default()
        },
    )?;

    // 4. Credit on held-out episodes: every window (stride 1), in batches of 64.
    let cr = credit_analysis(&run, &held_out, 1, 64)?;
    let patches: Vec<PatchCredit> = latents
        .iter()
        .enumerate()
        .map(|(j, l)| PatchCredit {
            latent: *l,
            in_g_min: l.is_some_and(|i| gmin.contains(&i)),
            keep_rate: cr.spatial_keep_rate[j],
            keep_prob: cr.spatial_keep_prob[j],
        })
        .collect();
    // AUROC over the latent patches only: does a higher keep probability mean "in g^min"?
    let (scores, labels): (Vec<f64>, Vec<bool>) = patches
        .iter()
        .filter(|p| p.latent.is_some())
        .map(|p| (p.keep_prob, p.in_g_min))
        .unzip();
    Ok(Summary {
        steps: summary.steps,
        seconds: summary.seconds,
        final_action_loss: summary.final_action_loss,
        spatial_keep: summary.spatial_keep,
        temporal_keep: summary.temporal_keep,
        log,
        mean_score: ev.mean_score,
        std_score: ev.std_score,
        random_return: ev.random_return,
        expert_return: ev.expert_return,
        kept_per_window: (rc.model.credit.spatial_keep * patches.len() as f64).ceil() as usize,
        patches,
        auroc: auroc(&scores, &labels),
    })
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let out = args
        .out
        .unwrap_or_else(|| std::env::temp_dir().join(format!("adacred_small_{}", args.seed)));
    let s = lesson(&Settings {
        seed: args.seed,
        stage1_steps: args.stage1_steps,
        stage2_steps: args.stage2_steps,
        rollouts: args.rollouts,
        episodes: 60,
        out: out.clone(),
    })?;
    println!(
        "trained {} steps in {:.1} s: action loss {:.3}, keep S {:.2} / T {:.2} (targets 0.75)",
        s.steps, s.seconds, s.final_action_loss, s.spatial_keep, s.temporal_keep
    );
    if let (Some(first), Some(last)) = (s.log.first(), s.log.last()) {
        println!(
            "metrics log {}: {} records, loss {:.3} at step {} → {:.3} at step {}",
            out.join("metrics.jsonl").display(),
            s.log.len(),
            first.loss,
            first.step,
            last.loss,
            last.step
        );
    }
    println!(
        "normalized score {:.1} ± {:.1} (random = 0 at return {:.1}, expert = 100 at {:.1})",
        s.mean_score, s.std_score, s.random_return, s.expert_return
    );
    println!(
        "\npatch  latent      in g^min  keep rate  keep prob   (top-{} of {} patches per window)",
        s.kept_per_window,
        s.patches.len()
    );
    for (j, p) in s.patches.iter().enumerate() {
        let name = p
            .latent
            .map_or("distractor".to_string(), |i| format!("g{i}"));
        println!(
            "{j:>5}  {name:<11} {:<9} {:>9.3}  {:>9.3}",
            if p.in_g_min { "yes" } else { "no" },
            p.keep_rate,
            p.keep_prob
        );
    }
    match s.auroc {
        Some(a) => println!("AUROC (keep prob, g^min vs other latents) = {a:.3}  (0.5 = chance)"),
        None => println!("AUROC undefined (one class empty)"),
    }
    println!(
        "curves: adacred plot --results {} --out figures/",
        out.join("metrics.jsonl").display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reduced size (10 + 10 steps, 20 episodes, 2 rollouts: a few seconds). A run this short
    /// learns nothing worth asserting about credit quality; asserted is what must hold for any
    /// run: the log has one record per 5 steps with stage 1 then stage 2, stage 1 keeps every
    /// token (no crediting, L_eff = 0), every loss is finite, and at inference every window
    /// keeps exactly ⌈ρ_S · N⌉ patches, so the keep rates sum to that count.
    #[test]
    fn tiny_run_logs_both_stages_and_keeps_the_budget() {
        let dir = tempfile::tempdir().unwrap();
        let s = lesson(&Settings {
            seed: 3,
            stage1_steps: 10,
            stage2_steps: 10,
            rollouts: 2,
            episodes: 20,
            out: dir.path().join("run"),
        })
        .unwrap();
        assert_eq!(s.steps, 20);
        let steps: Vec<usize> = s.log.iter().map(|r| r.step).collect();
        assert_eq!(steps, [5, 10, 15, 20]);
        for r in &s.log {
            assert_eq!(r.stage, if r.step <= 10 { 1 } else { 2 }, "step {}", r.step);
            assert!(r.loss.is_finite() && r.action_loss.is_finite() && r.grad_norm.is_finite());
            if r.stage == 1 {
                assert_eq!(
                    (r.spatial_keep, r.temporal_keep, r.eff_loss),
                    (1.0, 1.0, 0.0)
                );
            }
        }
        // 6 latent patches + 2 distractors; 4 of the 6 latents in g^min
        assert_eq!(s.patches.len(), 8);
        assert_eq!(s.patches.iter().filter(|p| p.latent.is_none()).count(), 2);
        assert_eq!(s.patches.iter().filter(|p| p.in_g_min).count(), 4);
        assert_eq!(s.kept_per_window, 6);
        let total: f64 = s.patches.iter().map(|p| p.keep_rate).sum();
        assert!((total - 6.0).abs() < 1e-6, "{total}");
        assert!(s.patches.iter().all(|p| (0.0..=1.0).contains(&p.keep_prob)));
        assert!(s.mean_score.is_finite() && s.auroc.is_some());
    }
}
