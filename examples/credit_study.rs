//! Experiment: does the AdaCred credit keep exactly g^min? The paper's architecture at several
//! budgets, against a credit objective tied to Theorem 1 (docs/EXPERIMENTS.md, "Credit and
//! g^min").
//!
//! Per cell and seed:
//! 1. Generates the companion patch mixture (`PatchMixture::companion`, whose seed-4 instance
//!    `verify --with-model` trains on:
//!    d = 6, two latents without a path to the reward, one 4-dim patch per latent plus 2
//!    pure-noise patches, random / medium / expert-LQR episodes) with the cell's episode count;
//!    the data seed is the seed.
//! 2. Trains AdaCred with the cell's architecture — h⁰ as the paper writes it (`paper`:
//!    h⁰_t = Embed(o_t) + e_t) or h⁰_t = e_t (`etemp`) — objective (`action`: the paper's action
//!    loss; `reward`: plus the reward heads r_{t+1..t+H} from the credited summary g^L_t), keep
//!    ratios, width, layers and steps per stage.
//! 3. Reads the credit on the held-out 20% of episodes (`credit_analysis`): AUROC of the
//!    per-patch keep probability for g^min against the other latents, the credit mask (held-out
//!    hard keep rate > 0.5, [`credit_mask`]) and whether it equals g^min; the same against the
//!    latents the expert's LQR gain reads (E3: `gain_support ⊊ g^min` on some seeds).
//! 4. Scores the policy by rollouts (normalized score 100·(R − R_random)/(R_expert − R_random)).
//!
//! The JSONL is **resumable**: a (cell, seed) already in the file is skipped, and each finished
//! one is appended as one line (a reader sees whole lines), so an interrupted study continues
//! where it stopped. `--shard i/n` runs every n-th job (a job array across machines).
//!
//! Run: `cargo run --release --example credit_study -- --grid budget --jsonl docs/figures/credit_study.jsonl`
//! (`--grid probe|objective|budget|wide|e3|preset|all`, `--summarize FILE` prints the tables
//! only, `--summarize FILE --figure DIR` also draws `DIR/credit_budget.{svg,png}`).

use std::io::Write;
use std::path::{Path, PathBuf};

use adacred::causal::g_min;
use adacred::experiments::model_run::{scratch_dir, train_score_credit};
use adacred::model::{
    PatchMixture, RunConfig, TrajectoryData, credit_mask, latent_auroc, patch_latents,
};
use adacred::synthetic::Generator;
use clap::Parser;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

#[derive(Parser)]
struct Args {
    /// Which cells: probe (small budget, every arch × objective at 50/100), objective (the
    /// ablation arch × objective × keep at 3200 steps), budget (the paper's architecture at
    /// steps {800, 3200, 12800} × episodes {120, 1000}), wide (D 64, 2 + 2 layers, 3200 steps),
    /// e3 (data whose expert gain reads a strict subset of g^min), preset (`--preset credit` and
    /// its 100% baseline on d = 6 and d = 8, 10 seeds), preset1600 (the same at 1600 steps per
    /// stage), preset1000 (the credit cell of d = 8 with 3 distractors at 1600 steps, on 1000
    /// episodes, 5 seeds), horizons (the credit preset with H = 10 reward heads on the d = 8 /
    /// 3-distractor mixture, then the companion, 10 seeds), all.
    #[arg(long, default_value = "probe")]
    grid: String,
    /// Seeds per cell (0..N); the default is the grid's own (5, or 3 for `wide`).
    #[arg(long)]
    seeds: Option<u64>,
    /// Rollout episodes per evaluation.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Append one JSON line per finished (cell, seed) here, skipping those already present.
    #[arg(long)]
    jsonl: Option<PathBuf>,
    /// Run job i of every n (`i/n`, 0-based), for job arrays.
    #[arg(long)]
    shard: Option<String>,
    /// Do not train: print the tables of a JSONL an earlier run wrote.
    #[arg(long)]
    summarize: Option<PathBuf>,
    /// With `--summarize`: also draw the budget figure (AUROC g^min and normalized score vs
    /// steps, one curve per cell of the `budget` and `wide` grids) as `credit_budget.{svg,png}`
    /// in this directory.
    #[arg(long, requires = "summarize")]
    figure: Option<PathBuf>,
    /// Do not train: print the masks, g^min and the expert's gain of the companion data of
    /// this seed.
    #[arg(long)]
    show: Option<u64>,
    /// Do not train: print the generator config (JSON, for `adacred generate --config`) of the
    /// data of `--grid`'s cell number `--cell` at this seed.
    #[arg(long)]
    data_config: Option<u64>,
    /// With `--data-config`: the cell's index in the grid (0-based, in the order `grid` builds
    /// the cells; `--summarize` lists cells in the order the JSONL first holds them, which can
    /// differ).
    #[arg(long, default_value_t = 0, requires = "data_config")]
    cell: usize,
    /// Run only these cells of the grid (0-based indices in the order `grid` builds them,
    /// comma-separated, e.g. `--only 1,5`), to spend the CPU on the cells a question needs.
    #[arg(long, value_delimiter = ',')]
    only: Vec<usize>,
}

/// One configuration of the study.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
struct Cell {
    /// `paper` (h⁰ = Embed(o_t) + e_t) or `etemp` (h⁰ = e_t).
    arch: String,
    /// `action` (the paper's loss), `reward` (plus the reward heads), or `reward-only` (the
    /// reward heads alone train the spatial stream and its credit).
    objective: String,
    spatial_keep: f64,
    temporal_keep: f64,
    /// Steps per stage.
    steps: usize,
    /// Episodes of the dataset (80% train, 20% held out for the credit).
    data_episodes: usize,
    dim: usize,
    layers: usize,
    /// Reward heads' weight β (objective `reward`; the credit preset's when absent).
    #[serde(default)]
    reward_weight: Option<f64>,
    /// Density of the a→g edges of the data (the companion's 0.5 when absent). The `e3` grid
    /// lowers it so that some reward latents move autonomously: the expert's LQR gain then
    /// reads a strict subset of g^min (erratum E3), and only seeds where it does are run.
    #[serde(default)]
    density_ag: Option<f64>,
    /// `credit`: the run config is `RunConfig::preset(Preset::Credit)` itself (its keep ratios
    /// replaced by this cell's, for the 100% baseline, and its steps per stage by `steps` when
    /// they differ, warm-up a tenth of them); the other fields above only label it.
    #[serde(default)]
    preset: Option<String>,
    /// Latents of the data (the companion's d = 6 with 2 distractor latents when absent; 8
    /// means the larger mixture: d = 8 with the companion's 4 non-distractor latents, so 4
    /// distractor latents, 2 noise patches as ever).
    #[serde(default)]
    data_d: Option<usize>,
    /// Distractor latents of the `data_d` mixture (d − 4 when absent: the companion's 4
    /// non-distractor latents kept). `Some(3)` with `data_d = 8` is the larger mixture:
    /// 5 latents that may reach the reward, 3 that cannot, 10 patches.
    #[serde(default)]
    data_distractors: Option<usize>,
    /// `model.credit.keep_penalty` γ with `keep_rule = at_most` (the paper's target ratio and no
    /// penalty when absent).
    #[serde(default)]
    keep_penalty: Option<f64>,
    /// Reward heads H (`model.credit.reward_horizons`; the credit preset's 5 when absent).
    #[serde(default)]
    reward_horizons: Option<usize>,
}

impl Cell {
    fn label(&self) -> String {
        let beta = self
            .reward_weight
            .map_or(String::new(), |b| format!(" β {b}"));
        let preset = self
            .preset
            .as_ref()
            .map_or(String::new(), |p| format!("--preset {p}, "));
        let data = self.data_d.map_or(String::new(), |d| format!(", d {d}"))
            + &self
                .data_distractors
                .map_or(String::new(), |k| format!(" ({k} distractors)"))
            + &self
                .density_ag
                .map_or(String::new(), |r| format!(", a→g density {r}"));
        let keep = self
            .keep_penalty
            .map_or(String::new(), |g| format!(" at most, γ {g}"));
        let beta = beta
            + &self
                .reward_horizons
                .map_or(String::new(), |h| format!(" H {h}"));
        format!(
            "{preset}{} h0, {} loss{beta}, {:.0}/{:.0}{keep}, {} steps, {} ep{data}, D {}, {}+{}",
            self.arch,
            self.objective,
            100.0 * self.spatial_keep,
            100.0 * self.temporal_keep,
            self.steps,
            self.data_episodes,
            self.dim,
            self.layers,
            self.layers
        )
    }

    /// The run config of this cell for `seed` (the credit preset's reward heads when the
    /// objective is `reward`).
    fn run_config(&self, seed: u64) -> RunConfig {
        let credit = RunConfig::preset(adacred::model::Preset::Credit);
        let mut rc = if self.preset.is_some() {
            let mut rc = credit;
            if self.steps != rc.train.stage1_steps {
                rc.train.set_steps(self.steps);
            }
            rc
        } else {
            let mut rc = RunConfig::default();
            rc.model.spatial_dim = self.dim;
            rc.model.temporal_dim = self.dim;
            rc.model.layers = self.layers;
            rc.model.context_len = 10;
            rc.model.state_embedding = self.arch == "paper";
            if self.objective.starts_with("reward") {
                rc.model.credit.action_trains_credit = self.objective != "reward-only";
                rc.model.credit.reward_horizons = credit.model.credit.reward_horizons;
                rc.model.credit.reward_weight = self
                    .reward_weight
                    .unwrap_or(credit.model.credit.reward_weight);
            }
            rc.train.set_steps(self.steps);
            rc.train.batch_size = 32;
            rc
        };
        rc.model.credit.spatial_keep = self.spatial_keep;
        rc.model.credit.temporal_keep = self.temporal_keep;
        if let Some(g) = self.keep_penalty {
            rc.model.credit.keep_rule = adacred::model::KeepRule::AtMost;
            rc.model.credit.keep_penalty = g;
        }
        if let Some(h) = self.reward_horizons {
            rc.model.credit.reward_horizons = h;
        }
        rc.train.seed = seed;
        rc.train.progress = false;
        rc.train.checkpoint_every = 0;
        rc
    }
}

/// The measured outcome of one (cell, seed).
#[derive(Serialize, Deserialize, Clone)]
struct Outcome {
    cell: Cell,
    seed: u64,
    g_min: Vec<usize>,
    /// Latents the expert's LQR gain reads.
    gain_support: Vec<usize>,
    /// Latents with a patch (the order of `spatial_*` below, distractor patches as null).
    patch_latents: Vec<Option<usize>>,
    spatial_keep_prob: Vec<f64>,
    spatial_hard_keep_rate: Vec<f64>,
    credit_mask: Vec<usize>,
    g_min_exact: bool,
    gain_support_exact: bool,
    auroc_g_min: Option<f64>,
    auroc_gain_support: Option<f64>,
    score_mean: f64,
    final_action_loss: f64,
    train_seconds: f64,
}

fn grid(which: &str) -> anyhow::Result<(Vec<Cell>, u64)> {
    let cell = |arch: &str, objective: &str, s: f64, t: f64, steps, eps, dim, layers| Cell {
        arch: arch.into(),
        objective: objective.into(),
        spatial_keep: s,
        temporal_keep: t,
        steps,
        data_episodes: eps,
        dim,
        layers,
        reward_weight: None,
        density_ag: None,
        preset: None,
        data_d: None,
        data_distractors: None,
        keep_penalty: None,
        reward_horizons: None,
    };
    // the credit preset as `adacred train --preset credit` runs it (at `steps` per stage), and
    // its 100% baseline, on the companion (d = 6) and the larger d = 8 mixtures (4 or 3
    // distractor latents), 300 episodes each
    let credit = RunConfig::preset(adacred::model::Preset::Credit);
    let preset_at = |steps: usize| {
        let mut cells = Vec::new();
        for (data_d, data_distractors) in [(None, None), (Some(8), None), (Some(8), Some(3))] {
            for (s, t) in [
                (
                    credit.model.credit.spatial_keep,
                    credit.model.credit.temporal_keep,
                ),
                (1.0, 1.0),
            ] {
                cells.push(Cell {
                    preset: Some("credit".into()),
                    data_d,
                    data_distractors,
                    ..cell(
                        "paper",
                        "reward",
                        s,
                        t,
                        steps,
                        300,
                        credit.model.spatial_dim,
                        credit.model.layers,
                    )
                });
            }
        }
        cells
    };
    let preset = preset_at(credit.train.stage1_steps);
    // the preset at its earlier budget, 1600 steps per stage
    let preset1600 = preset_at(1600);
    // at 1600 steps, on 1000 episodes of the d = 8 / 3-distractor mixture: are its misses there
    // a data-size effect?
    let preset1000: Vec<Cell> = preset1600
        .iter()
        .filter(|c| c.spatial_keep < 1.0 && c.data_distractors == Some(3))
        .map(|c| Cell {
            data_episodes: 1000,
            ..c.clone()
        })
        .collect();
    let e3: Vec<Cell> = ["action", "reward"]
        .into_iter()
        .map(|obj| Cell {
            density_ag: Some(E3_DENSITY_AG),
            ..cell("paper", obj, 0.5, 1.0, 3200, 300, 32, 1)
        })
        .collect();
    // the credit preset with ρ_S a budget (at most 100%) and the sparsity term
    let mut probe4 = Vec::new();
    for gamma in [0.02, 0.1] {
        for data_d in [None, Some(8)] {
            let mut c = preset1600[0].clone();
            c.spatial_keep = 1.0;
            c.data_d = data_d;
            c.keep_penalty = Some(gamma);
            probe4.push(c);
        }
    }
    // the credit preset (3200 steps, keep 50/100) with H = 10 reward heads: one per patch of
    // the d = 8 mixtures, enough for any member's shortest path to r (at most d − 1 g→g edges,
    // so r by horizon d ≤ 10); first the 3-distractor mixture, then the companion
    let credit_cell_of = |data_d: Option<usize>, distractors: Option<usize>| {
        preset
            .iter()
            .find(|c| {
                c.spatial_keep < 1.0 && c.data_d == data_d && c.data_distractors == distractors
            })
            .expect("the preset grid has a credit cell for each mixture")
    };
    let horizons: Vec<Cell> = [credit_cell_of(Some(8), Some(3)), credit_cell_of(None, None)]
        .into_iter()
        .map(|c| Cell {
            reward_horizons: Some(10),
            ..c.clone()
        })
        .collect();
    let mut probe3 = Vec::new();
    for (s, t) in [(0.5, 1.0), (0.75, 0.75)] {
        for arch in ["paper", "etemp"] {
            probe3.push(cell(arch, "reward-only", s, t, 1600, 300, 32, 1));
        }
    }
    let mut probe2 = Vec::new();
    for (s, t) in [(0.5, 1.0), (0.75, 0.75)] {
        for beta in [1.0, 4.0] {
            probe2.push(Cell {
                reward_weight: Some(beta),
                ..cell("paper", "reward", s, t, 1600, 300, 32, 1)
            });
        }
    }
    let mut probe = Vec::new();
    for arch in ["paper", "etemp"] {
        for obj in ["action", "reward"] {
            probe.push(cell(arch, obj, 0.5, 1.0, 800, 300, 32, 1));
        }
    }
    let mut objective = Vec::new();
    for (s, t) in [(0.75, 0.75), (0.5, 1.0)] {
        for arch in ["paper", "etemp"] {
            for obj in ["action", "reward"] {
                objective.push(cell(arch, obj, s, t, 3200, 300, 32, 1));
            }
        }
    }
    let mut budget = Vec::new();
    for (s, t) in [(0.75, 0.75), (0.5, 1.0)] {
        for eps in [120, 1000] {
            for steps in [800, 3200, 12800] {
                budget.push(cell("paper", "action", s, t, steps, eps, 32, 1));
            }
        }
    }
    let wide: Vec<Cell> = [(0.75, 0.75), (0.5, 1.0)]
        .into_iter()
        .map(|(s, t)| cell("paper", "action", s, t, 3200, 1000, 64, 2))
        .collect();
    Ok(match which {
        "probe" => (probe, 2),
        "probe2" => (probe2, 2),
        "probe3" => (probe3, 2),
        "probe4" => (probe4, 2),
        "objective" => (objective, 5),
        "budget" => (budget, 5),
        "wide" => (wide, 3),
        "e3" => (e3, 5),
        "preset" => (preset, 10),
        "preset1600" => (preset1600, 10),
        "preset1000" => (preset1000, 5),
        "horizons" => (horizons, 10),
        "all" => ([objective, budget, wide, e3].concat(), 5),
        other => {
            anyhow::bail!(
                "--grid `{other}`: allowed probe, probe2, probe3, probe4, objective, budget, wide, e3, \
                 preset, preset1600, preset1000, horizons, all"
            )
        }
    })
}

/// a→g density of the `e3` grid's data.
const E3_DENSITY_AG: f64 = 0.2;

/// The generator config of a cell's data for `seed`.
fn data_config(cell: &Cell, seed: u64) -> adacred::synthetic::GeneratorConfig {
    let companion = PatchMixture::companion(seed);
    let mix = match cell.data_d {
        Some(d) => PatchMixture {
            d,
            // by default the companion's reward-relevant latent count (d − n_distractors = 4)
            n_distractors: cell
                .data_distractors
                .unwrap_or(d - (companion.d - companion.n_distractors)),
            episodes: cell.data_episodes,
            ..companion
        },
        None => PatchMixture {
            episodes: cell.data_episodes,
            ..companion
        },
    };
    let mut gcfg = mix.config();
    if let (Some(rho), adacred::synthetic::StructureSource::Sampled(spec)) =
        (cell.density_ag, &mut gcfg.structure)
    {
        spec.density_ag = rho;
    }
    gcfg
}

/// Whether the data of (cell, seed) is an E3 instance: the expert's gain reads a strict subset
/// of g^min.
fn is_e3(cell: &Cell, seed: u64) -> anyhow::Result<bool> {
    let generator = Generator::new(&data_config(cell, seed))?;
    let gmin = g_min(generator.masks());
    let Some(gain) = generator.weights().lqr_gain() else {
        return Ok(false);
    };
    let support = adacred::synthetic::gain_support(&gain);
    Ok(support.len() < gmin.len() && support.iter().all(|i| gmin.contains(i)))
}

/// The seeds of a cell: 0..n, or for the `e3` data the first n E3 instances.
fn seeds_of(cell: &Cell, n: u64) -> anyhow::Result<Vec<u64>> {
    if cell.density_ag.is_none() {
        return Ok((0..n).collect());
    }
    let mut out = Vec::new();
    let mut s = 0;
    while (out.len() as u64) < n {
        anyhow::ensure!(s < 10_000, "fewer than {n} E3 instances among 10 000 seeds");
        if is_e3(cell, s)? {
            out.push(s);
        }
        s += 1;
    }
    Ok(out)
}

fn run_job(cell: &Cell, seed: u64, args: &Args) -> anyhow::Result<Outcome> {
    let gcfg = data_config(cell, seed);
    let generator = Generator::new(&gcfg)?;
    let ds = generator.generate()?;
    let gmin = g_min(generator.masks());
    let gain = generator
        .weights()
        .lqr_gain()
        .ok_or_else(|| anyhow::anyhow!("seed {seed}: no LQR gain"))?;
    let support = adacred::synthetic::gain_support(&gain);
    let latents = patch_latents(&ds)?;
    let data = TrajectoryData::from_dataset(&ds)?;
    let (train_data, held) = data.split(0.8, seed)?;
    let rc = cell.run_config(seed);
    let scratch = scratch_dir("credit_study", seed, &cell.label());
    let run = train_score_credit(
        &rc,
        &gcfg,
        &train_data,
        Some(&held),
        args.episodes,
        &scratch,
    )?;
    let (summary, ev) = (run.summary, run.rollouts);
    let cr = run
        .credit
        .ok_or_else(|| anyhow::anyhow!("seed {seed}: the run returned no credit report"))?;
    let mask = credit_mask(&cr.spatial_hard_keep_rate, &latents);
    let o = Outcome {
        cell: cell.clone(),
        seed,
        g_min_exact: mask == gmin,
        gain_support_exact: mask == support,
        auroc_g_min: latent_auroc(&cr.spatial_keep_prob, &latents, &gmin),
        auroc_gain_support: latent_auroc(&cr.spatial_keep_prob, &latents, &support),
        g_min: gmin,
        gain_support: support,
        patch_latents: latents,
        spatial_keep_prob: cr.spatial_keep_prob,
        spatial_hard_keep_rate: cr.spatial_hard_keep_rate,
        credit_mask: mask,
        score_mean: ev.mean_score,
        final_action_loss: summary.final_action_loss,
        train_seconds: summary.seconds,
    };
    eprintln!(
        "{} seed {seed}: g^min {:?}, gain reads {:?}, credit keeps {:?}; AUROC {:?}; score {:.1}; {:.0} s",
        cell.label(),
        o.g_min,
        o.gain_support,
        o.credit_mask,
        o.auroc_g_min,
        o.score_mean,
        o.train_seconds
    );
    Ok(o)
}

fn read_jsonl(p: &Path) -> anyhow::Result<Vec<Outcome>> {
    let text = match std::fs::read_to_string(p) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => anyhow::bail!("{}: {e}", p.display()),
    };
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .map_err(|e| anyhow::anyhow!("{} line {}: {e}", p.display(), i + 1))
        })
        .collect()
}

fn mean_sd(x: &[f64]) -> String {
    if x.is_empty() {
        return "n/a".into();
    }
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let sd = if x.len() > 1 {
        (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    format!("{m:.2} ± {sd:.2}")
}

/// One-sided Fisher exact test that arm B's rate exceeds arm A's: P(X ≥ `b`) for X the
/// successes of B under the hypergeometric law with B's `nb` runs, A's `na`, and `a + b`
/// successes in all (statrs' hypergeometric survival function).
fn fisher_greater(a: usize, na: usize, b: usize, nb: usize) -> f64 {
    use statrs::distribution::{DiscreteCDF, Hypergeometric};
    let law = Hypergeometric::new((na + nb) as u64, (a + b) as u64, nb as u64)
        .expect("a + b <= na + nb successes, nb <= na + nb draws");
    if b == 0 { 1.0 } else { law.sf(b as u64 - 1) }
}

/// Mann–Whitney U of `x` against `y`: pairs with x > y, ties counting ½.
fn mann_whitney_u(x: &[f64], y: &[f64]) -> f64 {
    x.iter()
        .flat_map(|a| {
            y.iter()
                .map(move |b| (a > b) as u8 as f64 + 0.5 * (a == b) as u8 as f64)
        })
        .sum()
}

/// Two-sided exact permutation p-value of the Mann–Whitney U between `x` and `y`: the share
/// of the C(n, |x|) relabelings of the pooled values whose U is at least as far from its mean
/// |x|·|y|/2 as the observed one. `None` past a million relabelings.
fn permutation_p_u(x: &[f64], y: &[f64]) -> Option<f64> {
    let pooled: Vec<f64> = x.iter().chain(y).copied().collect();
    let (n, k) = (pooled.len(), x.len());
    if k == 0 || k == n || statrs::function::factorial::binomial(n as u64, k as u64) > 1e6 {
        return None;
    }
    let centre = (k * (n - k)) as f64 / 2.0;
    let observed = (mann_whitney_u(x, y) - centre).abs();
    // the k-subsets of 0..n in lexicographic order
    let mut idx: Vec<usize> = (0..k).collect();
    let (mut hits, mut total) = (0u64, 0u64);
    let (mut xs, mut ys) = (Vec::with_capacity(k), Vec::with_capacity(n - k));
    loop {
        xs.clear();
        ys.clear();
        let mut next = idx.iter().peekable();
        for (i, &v) in pooled.iter().enumerate() {
            if next.peek() == Some(&&i) {
                next.next();
                xs.push(v);
            } else {
                ys.push(v);
            }
        }
        total += 1;
        // the tolerance keeps relabelings tied with the observed |U − centre| (halves) in
        hits += ((mann_whitney_u(&xs, &ys) - centre).abs() >= observed - 1e-9) as u64;
        let Some(i) = (0..k).rev().find(|&i| idx[i] < n - k + i) else {
            break;
        };
        idx[i] += 1;
        for j in i + 1..k {
            idx[j] = idx[j - 1] + 1;
        }
    }
    Some(hits as f64 / total as f64)
}

/// The budget and wide grids seed by seed (each seed's AUROC, the table EXPERIMENTS shows),
/// and the budget grid pooled: exact masks with their Wilson 95% interval, the mean AUROC
/// with mean ± 1.96 standard errors.
fn summarize_budget(outcomes: &[Outcome]) -> anyhow::Result<()> {
    use adacred::experiments::plot::{
        stats::{Z95, mean_band},
        wilson,
    };
    let budget = grid("budget")?.0;
    let wide = grid("wide")?.0;
    let mut pooled: Vec<&Outcome> = Vec::new();
    let mut header = false;
    for c in budget.iter().chain(&wide) {
        let mut of: Vec<&Outcome> = outcomes.iter().filter(|o| &o.cell == c).collect();
        if of.is_empty() {
            continue;
        }
        if !header {
            println!("\nThe budget and wide grids, seed by seed:");
            println!("| cell | seeds | AUROC g^min (each seed) | credit mask = g^min |");
            println!("|---|---|---|---|");
            header = true;
        }
        of.sort_by_key(|o| o.seed);
        let each =
            |f: &dyn Fn(&Outcome) -> String| of.iter().map(|o| f(o)).collect::<Vec<_>>().join(", ");
        println!(
            "| {} | {} | {} | {}/{} |",
            c.label(),
            each(&|o| o.seed.to_string()),
            each(&|o| o.auroc_g_min.map_or("n/a".into(), |a| format!("{a:.2}"))),
            of.iter().filter(|o| o.g_min_exact).count(),
            of.len()
        );
        if budget.contains(c) {
            pooled.extend(of);
        }
    }
    if pooled.is_empty() {
        return Ok(());
    }
    let exact = pooled.iter().filter(|o| o.g_min_exact).count();
    let (lo, hi) = wilson(exact, pooled.len(), Z95);
    let au: Vec<f64> = pooled.iter().filter_map(|o| o.auroc_g_min).collect();
    let (m, (alo, ahi)) = mean_band(&au);
    println!(
        "budget grid pooled: {} runs, {exact} exact (Wilson 95% {lo:.2}–{hi:.2}); mean AUROC {m:.2} (95% interval of the mean {alo:.2}–{ahi:.2})",
        pooled.len()
    );
    Ok(())
}

/// The objective grid pooled over its keep ratios: {paper h⁰, h⁰ = e_t} × {action, + reward
/// heads}, with the exact rate of h⁰ = e_t tested against the paper's h⁰ per loss.
fn summarize_objective(outcomes: &[Outcome]) -> anyhow::Result<()> {
    let cells = grid("objective")?.0;
    let arm = |arch: &str, obj: &str| -> Vec<&Outcome> {
        outcomes
            .iter()
            .filter(|o| cells.contains(&o.cell) && o.cell.arch == arch && o.cell.objective == obj)
            .collect()
    };
    if cells.iter().all(|c| !outcomes.iter().any(|o| &o.cell == c)) {
        return Ok(());
    }
    println!("\nThe objective grid pooled over keep ratios:");
    println!("| loss | h⁰ | runs | AUROC g^min | credit mask = g^min | normalized score |");
    println!("|---|---|---|---|---|---|");
    for obj in ["action", "reward"] {
        let (mut exact, mut aurocs) = (Vec::new(), Vec::new());
        for arch in ["paper", "etemp"] {
            let of = arm(arch, obj);
            let au: Vec<f64> = of.iter().filter_map(|o| o.auroc_g_min).collect();
            let sc: Vec<f64> = of.iter().map(|o| o.score_mean).collect();
            let e = of.iter().filter(|o| o.g_min_exact).count();
            exact.push((e, of.len()));
            println!(
                "| {obj} | {} | {} | {} | {e}/{} | {} |",
                if arch == "paper" {
                    "Embed(o_t) + e_t"
                } else {
                    "e_t"
                },
                of.len(),
                mean_sd(&au),
                of.len(),
                mean_sd(&sc)
            );
            aurocs.push(au);
        }
        let ((a, na), (b, nb)) = (exact[0], exact[1]);
        if na > 0 && nb > 0 {
            println!(
                "{obj} loss: exact rate with h⁰ = e_t above the paper's h⁰, one-sided Fisher p = {:.3}",
                fisher_greater(a, na, b, nb)
            );
        }
        if let Some(p) = permutation_p_u(&aurocs[0], &aurocs[1]) {
            println!(
                "{obj} loss: AUROC, h⁰ = e_t against the paper's h⁰, two-sided exact permutation p of the Mann–Whitney U = {p:.3}"
            );
        }
    }
    Ok(())
}

fn summarize(outcomes: &[Outcome]) {
    let mut cells: Vec<&Cell> = Vec::new();
    for o in outcomes {
        if !cells.contains(&&o.cell) {
            cells.push(&o.cell);
        }
    }
    println!("| cell | seeds | AUROC g^min | credit mask = g^min | normalized score | train s |");
    println!("|---|---|---|---|---|---|");
    for c in &cells {
        let of: Vec<&Outcome> = outcomes.iter().filter(|o| &&o.cell == c).collect();
        let au: Vec<f64> = of.iter().filter_map(|o| o.auroc_g_min).collect();
        let sc: Vec<f64> = of.iter().map(|o| o.score_mean).collect();
        let ts: Vec<f64> = of.iter().map(|o| o.train_seconds).collect();
        let exact = of.iter().filter(|o| o.g_min_exact).count();
        println!(
            "| {} | {} | {} | {exact}/{} | {} | {} |",
            c.label(),
            of.len(),
            mean_sd(&au),
            of.len(),
            mean_sd(&sc),
            mean_sd(&ts)
        );
    }
    // E3: seeds whose expert gain reads a strict subset of g^min
    println!("\nE3 seeds (gain support ⊊ g^min): which set does the credit mask equal?");
    println!("| cell | E3 seeds | mask = g^min | mask = gain support | other |");
    println!("|---|---|---|---|---|");
    for c in &cells {
        let of: Vec<&Outcome> = outcomes
            .iter()
            .filter(|o| &&o.cell == c)
            .filter(|o| {
                o.gain_support.len() < o.g_min.len()
                    && o.gain_support.iter().all(|i| o.g_min.contains(i))
            })
            .collect();
        if of.is_empty() {
            continue;
        }
        let a = of.iter().filter(|o| o.g_min_exact).count();
        let b = of.iter().filter(|o| o.gain_support_exact).count();
        println!(
            "| {} | {} | {a} | {b} | {} |",
            c.label(),
            of.len(),
            of.len() - a - b
        );
    }
    if let Err(e) = summarize_budget(outcomes) {
        eprintln!("budget grid summary: {e}");
    }
    if let Err(e) = summarize_objective(outcomes) {
        eprintln!("objective grid summary: {e}");
    }
}

/// Draws `credit_budget.{svg,png}` into `dir` from the outcomes of the `budget` and `wide`
/// grids' cells (a curve per cell without its step count).
fn budget_figure(outcomes: &[Outcome], dir: &Path) -> anyhow::Result<()> {
    use adacred::experiments::plot::{BudgetRun, budget_curves, write_budget_figure};
    let unstepped = |c: &Cell| Cell {
        steps: 0,
        ..c.clone()
    };
    let cells: Vec<Cell> = [grid("budget")?.0, grid("wide")?.0]
        .concat()
        .iter()
        .map(unstepped)
        .collect();
    let runs: Vec<BudgetRun> = outcomes
        .iter()
        .filter(|o| cells.contains(&unstepped(&o.cell)))
        .map(|o| BudgetRun {
            label: format!(
                "{:.0}/{:.0}, {} ep, D {}, {}+{}",
                100.0 * o.cell.spatial_keep,
                100.0 * o.cell.temporal_keep,
                o.cell.data_episodes,
                o.cell.dim,
                o.cell.layers,
                o.cell.layers
            ),
            steps: o.cell.steps as u64,
            auroc: o.auroc_g_min,
            score: o.score_mean,
        })
        .collect();
    anyhow::ensure!(
        !runs.is_empty(),
        "--figure: no outcome of the budget or wide grids in the JSONL"
    );
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    for f in write_budget_figure(&budget_curves(&runs), dir, "credit_budget")? {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if let Some(p) = &args.summarize {
        let outcomes = read_jsonl(p)?;
        summarize(&outcomes);
        if let Some(dir) = &args.figure {
            budget_figure(&outcomes, dir)?;
        }
        return Ok(());
    }
    if let Some(seed) = args.show {
        let generator = Generator::new(&PatchMixture::companion(seed).config())?;
        println!("{}", generator.masks());
        println!("g^min = {:?}", g_min(generator.masks()));
        if let Some(k) = generator.weights().lqr_gain() {
            println!("LQR gain K =\n{k:.3}");
        }
        println!("{}", serde_json::to_string(generator.weights())?);
        return Ok(());
    }
    let (cells, default_seeds) = grid(&args.grid)?;
    if let Some(seed) = args.data_config {
        let c = cells.get(args.cell).ok_or_else(|| {
            anyhow::anyhow!(
                "--cell {}: grid `{}` has {} cells",
                args.cell,
                args.grid,
                cells.len()
            )
        })?;
        eprintln!("{}, seed {seed}", c.label());
        println!("{}", serde_json::to_string_pretty(&data_config(c, seed))?);
        return Ok(());
    }
    let seeds = args.seeds.unwrap_or(default_seeds);
    let done: Vec<(Cell, u64)> = match &args.jsonl {
        Some(p) => read_jsonl(p)?
            .into_iter()
            .map(|o| (o.cell, o.seed))
            .collect(),
        None => Vec::new(),
    };
    let (shard, shards) = match &args.shard {
        Some(s) => {
            let (i, n) = s
                .split_once('/')
                .ok_or_else(|| anyhow::anyhow!("--shard `{s}`: i/n"))?;
            let (i, n): (usize, usize) = (i.parse()?, n.parse()?);
            anyhow::ensure!(n >= 1 && i < n, "--shard {s}: 0 <= i < n");
            (i, n)
        }
        None => (0, 1),
    };
    if let Some(bad) = args.only.iter().find(|&&i| i >= cells.len()) {
        anyhow::bail!(
            "--only {bad}: grid `{}` has {} cells (0..{})",
            args.grid,
            cells.len(),
            cells.len()
        );
    }
    let mut all = Vec::new();
    for (i, c) in cells.iter().enumerate() {
        if !args.only.is_empty() && !args.only.contains(&i) {
            continue;
        }
        for s in seeds_of(c, seeds)? {
            all.push((c.clone(), s));
        }
    }
    let jobs: Vec<(Cell, u64)> = all
        .into_iter()
        .enumerate()
        .filter(|(j, _)| j % shards == shard)
        .map(|(_, job)| job)
        .filter(|job| !done.contains(job))
        .collect();
    eprintln!(
        "{} jobs to run ({} already in the JSONL)",
        jobs.len(),
        done.len()
    );
    let file = std::sync::Mutex::new(match &args.jsonl {
        Some(p) => Some(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(p)
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?,
        ),
        None => None,
    });
    let outcomes: Vec<Option<Outcome>> = jobs
        .par_iter()
        .map(|(c, s)| {
            // one job's failure (e.g. a diverged training) is reported and skipped, not the
            // end of the study; it is not recorded, so a rerun tries it again
            let o = match run_job(c, *s, &args) {
                Ok(o) => o,
                Err(e) => {
                    eprintln!("{} seed {s}: FAILED: {e}", c.label());
                    return Ok(None);
                }
            };
            if let Some(f) = file
                .lock()
                .map_err(|_| anyhow::anyhow!("poisoned"))?
                .as_mut()
            {
                // one write of one whole line: an interrupted study leaves whole lines
                let line = format!("{}\n", serde_json::to_string(&o)?);
                f.write_all(line.as_bytes())?;
                f.flush()?;
            }
            Ok(Some(o))
        })
        .collect::<anyhow::Result<_>>()?;
    let failed = outcomes.iter().filter(|o| o.is_none()).count();
    let outcomes: Vec<Outcome> = outcomes.into_iter().flatten().collect();
    if failed > 0 {
        eprintln!("{failed} job(s) failed (see above); a rerun retries them");
    }
    match &args.jsonl {
        Some(p) => summarize(&read_jsonl(p)?),
        None => summarize(&outcomes),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 0 of 10 against 5 of 10: P(X ≥ 5) = C(10,5)·C(10,0) / C(20,5) = 252 / 15504, the only
    /// table as extreme; and a B that is not above A is not significant.
    #[test]
    fn fisher_greater_matches_the_hypergeometric_tail() {
        assert!((fisher_greater(0, 10, 5, 10) - 252.0 / 15504.0).abs() < 1e-12);
        assert!((fisher_greater(3, 10, 0, 10) - 1.0).abs() < 1e-12);
        // the reversed arms: 5 of 10 against 0 of 10 is the other tail entirely
        assert!(fisher_greater(5, 10, 0, 10) > 0.99);
    }

    /// Fully separated 3 vs 3: of the C(6,3) = 20 relabelings only the observed one and its
    /// mirror are as extreme, p = 2/20; identical samples give p = 1; U counts ties as ½.
    #[test]
    fn the_permutation_p_of_u_counts_relabelings_as_extreme() {
        assert_eq!(mann_whitney_u(&[1.0, 2.0], &[2.0, 0.0]), 2.5);
        let p = permutation_p_u(&[4.0, 5.0, 6.0], &[1.0, 2.0, 3.0]).unwrap();
        assert!((p - 0.1).abs() < 1e-12, "{p}");
        let q = permutation_p_u(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]).unwrap();
        assert_eq!(p, q, "two-sided");
        assert_eq!(permutation_p_u(&[1.0; 3], &[1.0; 3]), Some(1.0));
        assert_eq!(permutation_p_u(&[], &[1.0]), None);
    }
}
