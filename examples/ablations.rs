//! Experiment: the paper's ablations (§4, Tables 3–5) on synthetic data.
//!
//! What it does, per cell and seed:
//! 1. Generates the companion latent MDP (`adacred::experiments::verify::model_dataset_config`:
//!    d = 6, two of them distractors; `verify --with-model` trains on its seed-4 instance). It is rendered
//!    as one 4-dim patch per latent plus 2 pure-noise patches, with a mixture of random /
//!    medium / expert-LQR episodes. The data seed is the cell's seed.
//! 2. Trains the model of the cell: AdaCred at keep ratios (S, T), the 100% baseline, or the
//!    Decision Transformer, with context K.
//! 3. Scores the policy by rollouts in the simulator, conditioned on the expert's return:
//!    normalized score 100·(R − R_random)/(R_expert − R_random).
//! 4. Reads the spatial credit on held-out episodes: AUROC of the per-patch keep probability
//!    for g^min vs the other latents, and for the latents the expert (LQR) gain reads vs the
//!    rest.
//!
//! Cells run in parallel (rayon), each seeded. Training is bit-identical for any thread count
//! (`training_is_bit_identical_across_thread_counts` in `model/tests/transformer.rs`), so the
//! numbers do not depend on `RAYON_NUM_THREADS`. They can differ between CPUs with and without
//! AVX-512: the matrix kernels round differently, and training amplifies it (see
//! `adacred_kernels`).
//!
//! Run: `RAYON_NUM_THREADS=2 cargo run --release --example ablations -- --seeds 3`
//! (`--cells keep|context|dt|all`, `--steps N` per stage, `--jsonl FILE`).

use adacred::causal::g_min;
use adacred::experiments::model_run::{scratch_dir, train_score_credit};
use adacred::model::{ModelKind, RunConfig, TrajectoryData, auroc, latent_auroc, patch_latents};
use adacred::synthetic::Generator;
use clap::Parser;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

#[derive(Parser)]
struct Args {
    /// Seeds per cell (data and model seed 0..N).
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Which ablation: keep (keep ratios at K = 10), context (K at 75/75), dt, arch (h⁰
    /// without the observation embedding), all.
    #[arg(long, default_value = "all")]
    cells: String,
    /// Steps per training stage.
    #[arg(long, default_value_t = 600)]
    steps: usize,
    /// Spatial = temporal layers.
    #[arg(long, default_value_t = 1)]
    layers: usize,
    /// Batch size (windows).
    #[arg(long, default_value_t = 32)]
    batch: usize,
    /// Rollout episodes per evaluation.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Run only the cell with this index (0-based, in table order).
    #[arg(long)]
    only: Option<usize>,
    /// Do not train: print the tables from a JSONL an earlier run wrote (e.g.
    /// docs/figures/ablations.jsonl).
    #[arg(long)]
    summarize: Option<std::path::PathBuf>,
    /// Append one JSON line per (cell, seed) here.
    #[arg(long)]
    jsonl: Option<std::path::PathBuf>,
}

#[derive(Clone, Copy, Debug)]
struct Cell {
    label: &'static str,
    kind: ModelKind,
    credit: bool,
    s: f64,
    t: f64,
    k: usize,
    state_emb: bool,
}

#[derive(Serialize, Deserialize, Clone)]
struct Outcome {
    cell: String,
    seed: u64,
    k: usize,
    spatial_keep_target: f64,
    temporal_keep_target: f64,
    score_mean: f64,
    score_std: f64,
    auroc_gmin: Option<f64>,
    auroc_policy: Option<f64>,
    expert_reads_all_gmin: bool,
    g_min: Vec<usize>,
    expert_reads: Vec<usize>,
    action_driven: Vec<usize>,
    spatial_keep_prob: Vec<f64>,
    spatial_keep: f64,
    temporal_keep: f64,
    final_action_loss: f64,
    train_seconds: f64,
}

fn cells(which: &str) -> anyhow::Result<Vec<Cell>> {
    let ada = |label, s, t, k| Cell {
        label,
        kind: ModelKind::AdaCred,
        credit: s < 1.0 || t < 1.0,
        s,
        t,
        k,
        state_emb: true,
    };
    let keep = vec![
        ada("AdaCred 100% S / 100% T (credit off)", 1.0, 1.0, 10),
        ada("AdaCred 75% S / 75% T", 0.75, 0.75, 10),
        ada("AdaCred 50% S / 100% T", 0.5, 1.0, 10),
        ada("AdaCred 100% S / 50% T", 1.0, 0.5, 10),
        ada("AdaCred 50% S / 50% T", 0.5, 0.5, 10),
    ];
    let context = vec![
        ada("AdaCred 75/75, K = 5", 0.75, 0.75, 5),
        ada("AdaCred 75/75, K = 20", 0.75, 0.75, 20),
    ];
    let dt = vec![Cell {
        label: "Decision Transformer, K = 10",
        kind: ModelKind::DecisionTransformer,
        credit: false,
        s: 1.0,
        t: 1.0,
        k: 10,
        state_emb: true,
    }];
    let no_state = |label, s, t| Cell {
        state_emb: false,
        ..ada(label, s, t, 10)
    };
    let arch = vec![
        no_state("AdaCred 100/100, h⁰ without Embed(o_t)", 1.0, 1.0),
        no_state("AdaCred 75/75, h⁰ without Embed(o_t)", 0.75, 0.75),
        no_state("AdaCred 50/100, h⁰ without Embed(o_t)", 0.5, 1.0),
    ];
    Ok(match which {
        "keep" => keep,
        "context" => context,
        "dt" => dt,
        "arch" => arch,
        "all" => [keep, context, dt, arch].concat(),
        other => anyhow::bail!("--cells `{other}`: allowed keep, context, dt, arch, all"),
    })
}

fn run_cell(cell: Cell, seed: u64, args: &Args) -> anyhow::Result<Outcome> {
    let gcfg = adacred::experiments::verify::model_dataset_config(seed);
    let generator = Generator::new(&gcfg)?;
    let ds = generator.generate()?;
    let gmin = g_min(generator.masks());
    // latents the expert (LQR) gain reads: nonzero columns of K
    let gain = generator
        .weights()
        .lqr_gain()
        .ok_or_else(|| anyhow::anyhow!("seed {seed}: no LQR gain"))?;
    let read = adacred::synthetic::gain_support(&gain);
    // latents driven by the actions (a → g): they reveal past actions and so the episode's
    // behavior policy, which makes them useful for imitation although they are not in g^min
    let masks = generator.masks();
    let action_driven: Vec<usize> = (0..masks.d())
        .filter(|&i| (0..masks.m()).any(|k| masks.a_to_g(i, k)))
        .collect();
    let latents = patch_latents(&ds)?;
    let data = TrajectoryData::from_dataset(&ds)?;
    let (train_data, held) = data.split(0.8, seed)?;
    let mut rc = RunConfig::default();
    rc.model.kind = cell.kind;
    rc.model.spatial_dim = 32;
    rc.model.temporal_dim = 32;
    rc.model.layers = args.layers;
    rc.model.state_embedding = cell.state_emb;
    rc.model.context_len = cell.k;
    rc.model.credit.enabled = cell.credit;
    rc.model.credit.spatial_keep = cell.s;
    rc.model.credit.temporal_keep = cell.t;
    rc.train.seed = seed;
    rc.train.set_steps(args.steps);
    rc.train.batch_size = args.batch;
    rc.train.progress = false;
    rc.train.checkpoint_every = 0;
    let credit = cell.kind == ModelKind::AdaCred && cell.credit;
    let scratch = scratch_dir("ablation", seed, cell.label);
    let run = train_score_credit(
        &rc,
        &gcfg,
        &train_data,
        credit.then_some(&held),
        args.episodes,
        &scratch,
    )?;
    let (summary, ev) = (&run.summary, &run.rollouts);
    let (auroc_gmin, auroc_policy, prob) = match run.credit {
        Some(cr) => {
            let score_of = |set: &[usize]| latent_auroc(&cr.spatial_keep_prob, &latents, set);
            (score_of(&gmin), score_of(&read), cr.spatial_keep_prob)
        }
        None => (None, None, Vec::new()),
    };
    eprintln!(
        "{} seed {seed}: g^min {gmin:?}, expert reads {read:?}, action-driven {action_driven:?}; train {:.1} s, eval + credit {:.1} s",
        cell.label, summary.seconds, run.eval_seconds
    );
    Ok(Outcome {
        cell: cell.label.to_string(),
        seed,
        k: cell.k,
        spatial_keep_target: cell.s,
        temporal_keep_target: cell.t,
        score_mean: ev.mean_score,
        score_std: ev.std_score,
        auroc_gmin,
        auroc_policy,
        expert_reads_all_gmin: gmin.iter().all(|i| read.contains(i)),
        g_min: gmin.clone(),
        expert_reads: read.clone(),
        action_driven: action_driven.clone(),
        spatial_keep_prob: prob,
        spatial_keep: summary.spatial_keep,
        temporal_keep: summary.temporal_keep,
        final_action_loss: summary.final_action_loss,
        train_seconds: summary.seconds,
    })
}

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = if x.len() > 1 {
        x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, v.sqrt())
}

fn fmt_mean_std(v: &[f64]) -> String {
    if v.is_empty() {
        "—".to_string()
    } else {
        let (m, s) = mean_std(v);
        format!("{m:.2} ± {s:.2}")
    }
}

/// The results table, one row per cell in `labels` order.
fn print_results(labels: &[String], outcomes: &[Outcome]) {
    println!(
        "| model | K | normalized score (mean ± std over seeds) | AUROC g^min | AUROC expert-read | seeds where the expert reads all of g^min | train s/run |"
    );
    println!("|---|---|---|---|---|---|---|");
    for label in labels {
        let os: Vec<&Outcome> = outcomes.iter().filter(|o| &o.cell == label).collect();
        let scores: Vec<f64> = os.iter().map(|o| o.score_mean).collect();
        let (m, s) = mean_std(&scores);
        println!(
            "| {label} | {} | {m:.1} ± {s:.1} | {} | {} | {}/{} | {:.0} |",
            os.first().map_or(0, |o| o.k),
            fmt_mean_std(&os.iter().filter_map(|o| o.auroc_gmin).collect::<Vec<_>>()),
            fmt_mean_std(&os.iter().filter_map(|o| o.auroc_policy).collect::<Vec<_>>()),
            os.iter().filter(|o| o.expert_reads_all_gmin).count(),
            os.len(),
            mean_std(&os.iter().map(|o| o.train_seconds).collect::<Vec<_>>()).0
        );
    }
}

/// What the keep probabilities do separate, for the crediting cells: their spread, latent
/// patches vs the pure-noise patches, and action-driven latents vs the other latents. The
/// patch layout is regenerated from each outcome's data seed.
fn print_credit_readout(labels: &[String], outcomes: &[Outcome]) -> anyhow::Result<()> {
    println!(
        "\n| model | keep-prob range over patches (mean over seeds) | AUROC latent patches vs noise patches | AUROC action-driven vs other latents |"
    );
    println!("|---|---|---|---|");
    for label in labels {
        let os: Vec<&Outcome> = outcomes
            .iter()
            .filter(|o| &o.cell == label && !o.spatial_keep_prob.is_empty())
            .collect();
        if os.is_empty() {
            continue;
        }
        let (mut lo, mut hi, mut noise, mut driven) = (vec![], vec![], vec![], vec![]);
        for o in &os {
            let ds = Generator::new(&adacred::experiments::verify::model_dataset_config(o.seed))?
                .generate()?;
            let latents = patch_latents(&ds)?;
            let p = &o.spatial_keep_prob;
            lo.push(p.iter().copied().fold(f64::INFINITY, f64::min));
            hi.push(p.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            let is_latent: Vec<bool> = latents.iter().map(Option::is_some).collect();
            noise.extend(auroc(p, &is_latent));
            driven.extend(latent_auroc(p, &latents, &o.action_driven));
        }
        println!(
            "| {label} | {:.2}–{:.2} | {} | {} |",
            mean_std(&lo).0,
            mean_std(&hi).0,
            fmt_mean_std(&noise),
            fmt_mean_std(&driven)
        );
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if let Some(p) = &args.summarize {
        let text =
            std::fs::read_to_string(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
        let outcomes: Vec<Outcome> = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| {
                serde_json::from_str(l)
                    .map_err(|e| anyhow::anyhow!("{} line {}: {e}", p.display(), i + 1))
            })
            .collect::<anyhow::Result<_>>()?;
        let mut labels: Vec<String> = Vec::new();
        for o in &outcomes {
            if !labels.contains(&o.cell) {
                labels.push(o.cell.clone());
            }
        }
        print_results(&labels, &outcomes);
        return print_credit_readout(&labels, &outcomes);
    }
    let mut cells = cells(&args.cells)?;
    if let Some(i) = args.only {
        anyhow::ensure!(i < cells.len(), "--only {i}: {} cells", cells.len());
        cells = vec![cells[i]];
    }
    let jobs: Vec<(Cell, u64)> = cells
        .iter()
        .flat_map(|&c| (0..args.seeds).map(move |s| (c, s)))
        .collect();
    let outcomes: Vec<anyhow::Result<Outcome>> = jobs
        .par_iter()
        .map(|&(c, s)| run_cell(c, s, &args))
        .collect();
    let outcomes: Vec<Outcome> = outcomes.into_iter().collect::<anyhow::Result<_>>()?;
    if let Some(p) = &args.jsonl {
        let mut text = String::new();
        for o in &outcomes {
            text.push_str(&serde_json::to_string(o)?);
            text.push('\n');
        }
        adacred::experiments::atomic_write(p, text.as_bytes())?;
    }
    let labels: Vec<String> = cells.iter().map(|c| c.label.to_string()).collect();
    print_results(&labels, &outcomes);
    print_credit_readout(&labels, &outcomes)
}
