//! `adacred train`, `adacred eval`, `adacred credit`: the AdaCred transformer on a synthetic
//! dataset with patch observations (DESIGN §6, issue 6). Thin wrappers over `adacred_model`.
//!
//! `train` writes, besides the model crate's run files, `generator_config.json` (the dataset's
//! generator config, so `eval` can rebuild the simulator) and `run_data.json` (the dataset
//! path, the held-out fraction and split seed, the patch → latent map and the truth's g^min and
//! policy-read latents when known), so `credit` analyses the same held-out episodes.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::{Deserialize, Serialize};

use adacred_causal::g_min;
use adacred_model::{
    RolloutConfig, RunConfig, TrajectoryData, credit_analysis, evaluate_run, latent_auroc,
    load_run, patch_latents, train, write_json_atomic,
};
use adacred_synthetic::{Dataset, GeneratorConfig};

/// Train the AdaCred transformer (or a baseline) on a dataset with patch observations.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  adacred train --print-default-config > model.json\n  adacred train --data data/mix --config model.json --out runs/r1"
)]
pub struct TrainArgs {
    /// Dataset directory (generated with `observation.kind = \"patches\"`).
    #[arg(long, required_unless_present = "print_default_config")]
    pub data: Option<PathBuf>,
    /// Run config JSON (`--print-default-config` shows every field; missing fields default).
    #[arg(long)]
    pub config: Option<PathBuf>,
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
pub struct EvalArgs {
    /// Run directory written by `adacred train`.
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
pub struct CreditArgs {
    /// Run directory written by `adacred train`.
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

/// What `train` records about its data (file `run_data.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunData {
    /// The dataset path given to `train` (made absolute).
    pub data: PathBuf,
    /// Held-out fraction (0: none).
    pub holdout: f64,
    /// Seed of the episode split (the run's training seed).
    pub split_seed: u64,
    /// Latent of each model patch (`None`: distractor).
    pub patch_latents: Vec<Option<usize>>,
    /// g^min of the truth, when the dataset carries it.
    pub g_min: Option<Vec<usize>>,
    /// Latents read by the behavior policy (policy mask), when known.
    pub policy_reads: Option<Vec<usize>>,
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let s = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&s).with_context(|| format!("parsing {}", path.display()))
}

/// The (train, held-out) split `train` uses; held-out is `None` for `holdout == 0`.
fn split(
    data: TrajectoryData,
    holdout: f64,
    seed: u64,
) -> Result<(TrajectoryData, Option<TrajectoryData>)> {
    if holdout == 0.0 {
        return Ok((data, None));
    }
    if !(holdout > 0.0 && holdout < 1.0) {
        bail!("--holdout {holdout}: allowed 0 <= holdout < 1");
    }
    let (a, b) = data.split(1.0 - holdout, seed)?;
    Ok((a, Some(b)))
}

/// Runs `adacred train`.
pub fn run_train(args: &TrainArgs) -> Result<()> {
    if args.print_default_config {
        println!("{}", serde_json::to_string_pretty(&RunConfig::default())?);
        return Ok(());
    }
    let (Some(data_dir), Some(out)) = (&args.data, &args.out) else {
        bail!("--data and --out are required");
    };
    let cfg: RunConfig = match &args.config {
        Some(p) => read_json(p)?,
        None => RunConfig::default(),
    };
    cfg.check()?;
    let ds = Dataset::load(data_dir)?;
    let gen_cfg = ds.config().context(
        "the dataset has no generator config (config.json): `eval` needs it to build the simulator",
    )?;
    let data = TrajectoryData::from_dataset(&ds)?;
    let (train_data, _) = split(data, args.holdout, cfg.train.seed)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_json_atomic(&out.join("generator_config.json"), gen_cfg)?;
    let masks = ds.masks();
    let run_data = RunData {
        // absolute, so `credit` finds the data from any working directory
        data: std::fs::canonicalize(data_dir).unwrap_or_else(|_| data_dir.clone()),
        holdout: args.holdout,
        split_seed: cfg.train.seed,
        patch_latents: patch_latents(&ds)?,
        g_min: masks.map(g_min),
        policy_reads: masks.filter(|m| m.has_policy()).map(|m| {
            (0..m.d())
                .filter(|&j| (0..m.m()).any(|k| m.policy(k, j)))
                .collect()
        }),
    };
    write_json_atomic(&out.join("run_data.json"), &run_data)?;
    let summary = train(&cfg, &train_data, out)?;
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}

/// Runs `adacred eval`.
pub fn run_eval(args: &EvalArgs) -> Result<()> {
    let run = load_run(&args.run)?;
    let gen_cfg: GeneratorConfig = read_json(&args.run.join("generator_config.json"))?;
    let rc = RolloutConfig {
        episodes: args.episodes,
        seed: args.seed,
        target_return: args.target_return,
    };
    let rep = evaluate_run(&run, &gen_cfg, &rc)?;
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
    let run = load_run(&args.run)?;
    let rd: RunData = read_json(&args.run.join("run_data.json"))?;
    let (data, latents, gmin, reads) = match &args.data {
        Some(p) => {
            let ds = Dataset::load(p)?;
            let masks = ds.masks();
            let reads = masks.filter(|m| m.has_policy()).map(|m| {
                (0..m.d())
                    .filter(|&j| (0..m.m()).any(|k| m.policy(k, j)))
                    .collect()
            });
            (
                TrajectoryData::from_dataset(&ds)?,
                patch_latents(&ds)?,
                masks.map(g_min),
                reads,
            )
        }
        None => {
            let ds = Dataset::load(&rd.data).with_context(|| {
                format!(
                    "reloading the run's dataset {} (or pass --data)",
                    rd.data.display()
                )
            })?;
            let data = TrajectoryData::from_dataset(&ds)?;
            let (train_part, held) = split(data, rd.holdout, rd.split_seed)?;
            (
                held.unwrap_or(train_part),
                rd.patch_latents.clone(),
                rd.g_min.clone(),
                rd.policy_reads.clone(),
            )
        }
    };
    let rep = credit_analysis(&run, &data, args.stride, 64)?;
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
    if args.json {
        let v = serde_json::json!({
            "spatial_keep_rate": rep.spatial_keep_rate,
            "spatial_keep_prob": rep.spatial_keep_prob,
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
    println!("patch  latent     in g^min  keep rate  keep prob");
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
            "{j:>5}  {name:<10} {inmin:<9} {:>9.3}  {:>9.3}",
            rep.spatial_keep_rate[j], rep.spatial_keep_prob[j]
        );
    }
    let t: Vec<String> = rep
        .temporal_keep_rate
        .iter()
        .map(|v| format!("{v:.2}"))
        .collect();
    println!("temporal keep rate per position: [{}]", t.join(", "));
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
