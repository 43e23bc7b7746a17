//! `adacred train`, `adacred eval`, `adacred credit`: the AdaCred transformer on a synthetic
//! dataset with patch observations (docs/EXPERIMENTS.md). Thin wrappers over `adacred_model`.
//!
//! `train` writes a complete run directory (`adacred_model::RunFile` has the schema): the model
//! side, and `generator_config.json` (so `eval` can rebuild the simulator) and `run_data.json`
//! (the dataset path, the held-out fraction and split seed, the patch → latent map and the
//! truth's g^min and policy-read latents when known), so `credit` analyses the same held-out
//! episodes. `verify --with-model` writes the same files.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;

use adacred::experiments::verify::latent_set;
use adacred_model::{
    CREDIT_MASK_THRESHOLD, HARD_KEEP_SEED, ModelError, Preset, RolloutConfig, RunConfig, RunData,
    TrainAction, TrajectoryData, credit_analysis, credit_mask, evaluate_run, latent_auroc,
    read_run, train_on_dataset,
};
use adacred_synthetic::Dataset;

/// Train the AdaCred transformer (or a baseline) on a dataset with patch observations.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
adacred generate --reward quadratic --policy mixture --observation patches --seed 1 --out data/mix\n  \
adacred train --data data/mix --out runs/r1\n  \
adacred train --data data/mix --preset credit --out runs/r3\n  \
adacred train --print-default-config > model.json\n  \
adacred train --data data/mix --config model.json --out runs/r2")]
pub struct TrainArgs {
    /// Dataset directory (generated with `observation.kind = \"patches\"`).
    #[arg(long, required_unless_present = "print_default_config")]
    pub data: Option<PathBuf>,
    /// Run config JSON (`--print-default-config` shows every field; missing fields default).
    #[arg(long, conflicts_with = "preset")]
    pub config: Option<PathBuf>,
    /// Named run config: `paper` (the paper's architecture and loss, the default) or `credit`
    /// (reward heads on the credited summary, so the credit keeps g^min; docs/EXPERIMENTS.md).
    /// The run's config.json records every field; `--print-default-config --preset credit`
    /// shows them.
    #[arg(long, value_parser = ["paper", "credit"])]
    pub preset: Option<String>,
    /// Run directory (created; an existing one with a checkpoint resumes).
    #[arg(long, required_unless_present = "print_default_config")]
    pub out: Option<PathBuf>,
    /// Fraction of episodes held out for `adacred credit` (0 = train on everything).
    #[arg(long, default_value_t = 0.2)]
    pub holdout: f64,
    /// Print the default run config as JSON and exit.
    #[arg(long)]
    pub print_default_config: bool,
}

/// Evaluate a trained run by rollouts in the dataset's simulator.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
adacred generate --reward quadratic --policy mixture --observation patches --seed 1 --out data/mix\n  \
adacred train --data data/mix --out runs/r1\n  \
adacred eval --run runs/r1\n  \
adacred eval --run runs/r1 --episodes 20 --json")]
pub struct EvalArgs {
    /// Run directory written by `adacred train` or `adacred verify --with-model`.
    #[arg(long)]
    pub run: PathBuf,
    /// Episodes (environment seeds seed, seed+1, …).
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// First environment seed.
    #[arg(long, default_value_t = 1_000_000)]
    pub seed: u64,
    /// Target return R̂_0 (default: the expert/LQR return on the same seeds).
    #[arg(long)]
    pub target_return: Option<f64>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Per-patch spatial and per-position temporal keep rates of a run, read against g^min.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
adacred generate --reward quadratic --policy mixture --observation patches --seed 1 --out data/mix\n  \
adacred train --data data/mix --out runs/r1\n  \
adacred credit --run runs/r1\n  \
adacred generate --reward quadratic --policy mixture --observation patches --seed 2 --out data/mix2\n  \
adacred credit --run runs/r1 --data data/mix2 --json")]
pub struct CreditArgs {
    /// Run directory written by `adacred train` or `adacred verify --with-model`.
    #[arg(long)]
    pub run: PathBuf,
    /// Dataset to analyse instead of the run's held-out episodes (all its episodes are used).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Window stride within episodes.
    #[arg(long, default_value_t = 1)]
    pub stride: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `adacred train`.
pub fn run_train(args: &TrainArgs) -> Result<()> {
    let preset: Preset = args.preset.as_deref().unwrap_or("paper").parse()?;
    if args.print_default_config {
        println!(
            "{}",
            serde_json::to_string_pretty(&RunConfig::preset(preset))?
        );
        return Ok(());
    }
    let (Some(data_dir), Some(out)) = (&args.data, &args.out) else {
        bail!("--data and --out are required");
    };
    // unknown keys and out-of-range fields are refused, naming the file (and line / column)
    let cfg: RunConfig = match &args.config {
        Some(p) => RunConfig::from_file(p)?,
        None => RunConfig::preset(preset),
    };
    cfg.check()?;
    let ds = Dataset::load(data_dir)?;
    // absolute, so `credit` finds the data from any working directory
    let source = std::fs::canonicalize(data_dir).unwrap_or_else(|_| data_dir.clone());
    let run = train_on_dataset(&cfg, &ds, Some(source), args.holdout, out).map_err(
        |e| -> anyhow::Error {
            match (e, &args.config) {
                // the memory estimate is the config file's doing: name it
                (e @ ModelError::OutOfMemory { .. }, Some(p)) => e.in_file(p).into(),
                // so is a divergence (e.g. a learning rate far too large): say which config
                (e @ ModelError::Diverged { .. }, Some(p)) => anyhow::Error::from(e)
                    .context(format!("training with the config {}", p.display())),
                (e, _) => e.into(),
            }
        },
    )?;
    match &run.action {
        TrainAction::Trained { .. } => {}
        TrainAction::UpToDate { step } => eprintln!(
            "{}: already trained to step {step}; nothing to do (summary.json unchanged)",
            out.display()
        ),
        TrainAction::Repaired { step, why } => eprintln!(
            "{}: already trained to step {step}; rewrote summary.json from the checkpoint and \
             metrics.jsonl ({why})",
            out.display()
        ),
    }
    println!("{}", serde_json::to_string_pretty(&run.summary)?);
    Ok(())
}

/// Runs `adacred eval`.
pub fn run_eval(args: &EvalArgs) -> Result<()> {
    let run = read_run(&args.run)?;
    let rc = RolloutConfig {
        episodes: args.episodes,
        seed: args.seed,
        target_return: args.target_return,
    };
    let rep = evaluate_run(&run.model, &run.generator, &rc)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rep)?);
    } else {
        println!(
            "normalized score {:.1} ± {:.1} over {} episodes (seeds {}..{}); return {:.3} ± {:.3} \
             (random {:.3}, expert {:.3}, target {:.3})",
            rep.mean_score,
            rep.std_score,
            rep.episodes,
            rep.seed,
            rep.seed + rep.episodes as u64,
            rep.mean_return,
            rep.std_return,
            rep.random_return,
            rep.expert_return,
            rep.target_return
        );
    }
    Ok(())
}

/// Runs `adacred credit`.
pub fn run_credit(args: &CreditArgs) -> Result<()> {
    let run = read_run(&args.run)?;
    let (data, info) = match &args.data {
        Some(p) => {
            let ds = Dataset::load(p)?;
            let info = RunData::from_dataset(&ds, Some(p.clone()), 0.0, 0)?;
            (TrajectoryData::from_dataset(&ds)?, info)
        }
        None => {
            let data = run.analysis_data().with_context(|| {
                let from = run.data.data.as_ref().map_or_else(
                    || "regenerated from generator_config.json".to_string(),
                    |p| p.display().to_string(),
                );
                format!("reading the run's held-out episodes ({from}; or pass --data)")
            })?;
            (data, run.data.clone())
        }
    };
    let RunData {
        patch_latents: latents,
        g_min: gmin,
        policy_reads: reads,
        ..
    } = info;
    let rep = credit_analysis(&run.model, &data, args.stride, 64)?;
    // the tie-free keep probability separates better when most patches are always kept
    let auroc_gmin = gmin
        .as_ref()
        .and_then(|g| latent_auroc(&rep.spatial_keep_rate, &latents, g));
    let auroc_gmin_prob = gmin
        .as_ref()
        .and_then(|g| latent_auroc(&rep.spatial_keep_prob, &latents, g));
    let auroc_reads = reads
        .as_ref()
        .and_then(|r| latent_auroc(&rep.spatial_keep_rate, &latents, r));
    // the kept latents by a rule that reads neither the truth nor a target count
    let mask = credit_mask(&rep.spatial_hard_keep_rate, &latents);
    let exact = gmin.as_ref().map(|g| *g == mask);
    if args.json {
        let v = serde_json::json!({
            "spatial_keep_rate": rep.spatial_keep_rate,
            "spatial_keep_prob": rep.spatial_keep_prob,
            "spatial_hard_keep_rate": rep.spatial_hard_keep_rate,
            "credit_mask": mask,
            "credit_mask_rule": format!("latents whose patch's held-out hard keep rate (Gumbel-sigmoid samples of training, seed {HARD_KEEP_SEED:#x}) is > {CREDIT_MASK_THRESHOLD}"),
            "g_min_exact": exact,
            "temporal_keep_rate": rep.temporal_keep_rate,
            "patch_latents": latents,
            "g_min": gmin,
            "policy_reads": reads,
            "auroc_g_min": auroc_gmin,
            "auroc_g_min_prob": auroc_gmin_prob,
            "auroc_policy_reads": auroc_reads,
            "n_windows": rep.n_windows,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    if let Some(g) = &gmin {
        println!("g^min = {}", latent_set(g));
    }
    if let Some(r) = &reads {
        println!("behavior policy reads {}", latent_set(r));
    }
    println!("patch  latent     in g^min  keep rate  keep prob  hard keep");
    for (j, l) in latents.iter().enumerate() {
        let (name, inmin) = match l {
            Some(i) => (
                format!("g{i}"),
                gmin.as_ref()
                    .map_or("?", |g| if g.contains(i) { "yes" } else { "no" }),
            ),
            None => ("distractor".to_string(), "no"),
        };
        println!(
            "{j:>5}  {name:<10} {inmin:<9} {:>9.3}  {:>9.3}  {:>9.3}",
            rep.spatial_keep_rate[j], rep.spatial_keep_prob[j], rep.spatial_hard_keep_rate[j]
        );
    }
    let t: Vec<String> = rep
        .temporal_keep_rate
        .iter()
        .map(|v| format!("{v:.2}"))
        .collect();
    println!("temporal keep rate per position: [{}]", t.join(", "));
    println!(
        "credit keeps {} (hard keep rate > {CREDIT_MASK_THRESHOLD}){}",
        latent_set(&mask),
        match exact {
            Some(true) => ": exactly g^min",
            Some(false) => ": not g^min",
            None => "",
        }
    );
    let fmt = |x: Option<f64>| x.map_or("n/a".to_string(), |v| format!("{v:.3}"));
    println!(
        "AUROC g^min vs other latents: keep rate {}, keep prob {}; policy-read latents: {}  ({} windows)",
        fmt(auroc_gmin),
        fmt(auroc_gmin_prob),
        fmt(auroc_reads),
        rep.n_windows
    );
    Ok(())
}
