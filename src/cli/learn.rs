//! `adacred learn-masks`: sparse-regression mask learning (the paper's J_reg, §3.1) and the two
//! credit routes derived from it.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use adacred_causal::VarNames;
use adacred_causal::credit::SetMetrics;
use adacred_causal::recover::render_comparison_named;
use adacred_experiments::jobs::ArgStyle;
use adacred_experiments::jobs::learn::{LearnJob, LearnOutcome, LearnSettings, Learner};

/// Learn the transition/reward masks of a dataset by L1-sparse regression.
#[derive(Debug, Args)]
#[command(
    after_help = "Examples:\n  adacred generate --seed 1 --out data/ex1\n  adacred learn-masks --data data/ex1 --method lasso --select cv\n  \
adacred learn-masks --data data/ex1 --method masked-mlp --steps 500\n  \
adacred learn-masks --data shop.csv --schema shop-schema.json --folds 20   # own columns, one long episode"
)]
pub struct LearnArgs {
    /// Dataset directory or trajectories CSV / NPY file.
    #[arg(long)]
    pub data: PathBuf,
    /// The user's own columns.
    #[command(flatten)]
    pub own: super::data::SchemaArgs,
    /// Learner: lasso (linear, Gram coordinate descent) or masked-mlp (nonlinear masked world
    /// model in candle: per-target MLPs with gated inputs, penalty λ·Σσ(ℓ) + L1).
    #[arg(long, default_value = "lasso")]
    pub method: String,
    /// λ selection: bic, ebic, cv (5-fold by episode, one-SE rule), stability (the default:
    /// best exact-g^min rate over 100 seeds of the default dataset, docs/EXPERIMENTS.md).
    #[arg(long, default_value = "stability")]
    pub select: String,
    /// Discount of the single return-to-go regression (reported next to the multi-horizon
    /// direct route).
    #[arg(long, default_value_t = 0.5)]
    pub gamma: f64,
    /// Family-wise level of the Fisher-z confirmation of every Lasso edge given the target's
    /// other learned parents (Holm); the structural credit route reads the confirmed masks.
    #[arg(long, value_parser = super::probability, default_value_t = 0.05)]
    pub confirm_alpha: f64,
    /// Skip the confirmation (raw Lasso masks).
    #[arg(long)]
    pub no_confirm: bool,
    /// Seed of CV folds / stability subsamples.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Resample by N contiguous blocks of rows instead of by episode: the rows (in file order)
    /// are split into N blocks that replace the episodes as the unit of the CV folds, the
    /// stability subsamples and the clustered tests of the direct credit route. Needed for a
    /// single long episode (or too few episodes for the chosen --select); N >= 2.
    #[arg(long, value_name = "N")]
    pub folds: Option<usize>,
    /// `--method masked-mlp`: optimizer steps of the masked world model (default: its config's
    /// 2000).
    #[arg(long, value_name = "N")]
    pub steps: Option<usize>,
    /// Print JSON (masks.json schema + coefficients + chosen λ + credit routes).
    #[arg(long)]
    pub json: bool,
    /// Also write the learned masks to DIR as `recover --export` does (graph.npy, p_matrix.npy,
    /// val_matrix.npy, var_names.json, edges.csv, graph.dot, graph.graphml); p-values are the
    /// Fisher-z confirmation's (untested entries p = 1; no effects: val = 0).
    #[arg(long, value_name = "DIR")]
    pub export: Option<PathBuf>,
}

/// Writes `--export DIR`: the masks, with the confirmation's raw p-values where edges were
/// tested.
fn export(
    dir: &std::path::Path,
    names: &VarNames,
    masks: &adacred_causal::Masks,
    confirmation: Option<&adacred_causal::Confirmation>,
) -> Result<()> {
    use adacred_causal::recover::EdgeMatrix;
    use adacred_experiments::export::{ExportInput, write_export};
    let mut input = ExportInput::masks(names, masks);
    let (mut p, mut tested) = (
        EdgeMatrix::filled(masks.d(), masks.m(), 1.0),
        EdgeMatrix::filled(masks.d(), masks.m(), 0.0),
    );
    if let Some(c) = confirmation {
        for t in &c.tests {
            p.set(t.child, t.parent, t.p)?;
            tested.set(t.child, t.parent, 1.0)?;
        }
        input.p_values = Some(&p);
        input.tested = Some(&tested);
    }
    let files = write_export(dir, &input).with_context(|| format!("--export {}", dir.display()))?;
    eprintln!("exported {} files to {}", files.len(), dir.display());
    Ok(())
}

/// Prints the learned masks next to the truth and, with a truth, the SHD / F1 / exact line.
fn print_comparison(
    truth: Option<&adacred_causal::Masks>,
    masks: &adacred_causal::Masks,
    metrics: Option<&adacred_causal::recover::RecoveryMetrics>,
    names: &VarNames,
) {
    print!("{}", render_comparison_named(truth, masks, names));
    if let Some(m) = metrics {
        println!(
            "SHD {}  F1 {:.3}  exact {}",
            m.shd,
            m.overall.f1,
            if m.exact { "✓" } else { "✗" }
        );
    }
}

/// Runs `adacred learn-masks`.
pub fn run(args: &LearnArgs) -> Result<()> {
    let job = LearnJob::new(
        &LearnSettings {
            method: &args.method,
            select: &args.select,
            gamma: args.gamma,
            confirm_alpha: (!args.no_confirm).then_some(args.confirm_alpha),
            seed: args.seed,
            folds: args.folds,
            steps: args.steps,
        },
        ArgStyle::Cli,
    )?;
    let data = args.own.load(&args.data)?;
    (|| -> Result<()> {
        let out = job.run(&data)?;
        let (names, truth, masks) = (&out.names, data.masks(), out.masks());
        if let Some(dir) = &args.export {
            export(dir, names, masks, out.confirmation())?;
        }
        if args.json {
            println!("{}", serde_json::to_string_pretty(&out.json())?);
            return Ok(());
        }
        let (learned, report) = match &out.learner {
            Learner::MaskedMlp {
                structural,
                true_g_min,
                ..
            } => {
                print_masked_mlp(&out, truth, structural, true_g_min.as_ref());
                return Ok(());
            }
            Learner::Lasso {
                learned, report, ..
            } => (learned, report),
        };
        let (structural, direct, rtg) = (&report.structural, &report.direct, &report.return_to_go);
        let confirmation = out.confirmation();
        println!(
            "Lasso ({}{}) on {} transitions, d = {}, m = {}",
            args.select,
            match confirmation {
                Some(c) => format!(
                    ", {} of {} edges confirmed by Fisher-z at Holm α = {}",
                    c.tests.iter().filter(|t| t.kept).count(),
                    c.tests.len(),
                    args.confirm_alpha
                ),
                None => String::new(),
            },
            out.n,
            out.d,
            out.m
        );
        print_comparison(truth, masks, out.metrics.as_ref(), names);
        for w in &learned.warnings {
            println!("warning: {w}");
        }
        let verdict = |m: &Option<SetMetrics>| match m {
            Some(c) => format!(
                "{} (precision {:.2}, recall {:.2})",
                if c.exact {
                    "✓ = g^min"
                } else {
                    "✗ ≠ g^min"
                },
                c.precision,
                c.recall
            ),
            None => String::new(),
        };
        println!(
            "credit, structural route (g^min of the learned masks): {} {}",
            names.latent_set(&structural.latents),
            verdict(&structural.vs_g_min)
        );
        println!(
            "credit, direct route (multi-horizon L1 regressions of r_(t+1+k) on g_t, r_t, one joint clustered Wald test per latent, Holm 0.01): {} {}",
            names.latent_set(&direct.credit.latents),
            verdict(&direct.vs_g_min)
        );
        println!(
            "credit, single return-to-go regression (γ = {}, λ by --select): {} {}",
            args.gamma,
            names.latent_set(&rtg.credit.latents),
            verdict(&rtg.vs_g_min)
        );
        if let Some(t) = &report.true_g_min {
            println!("true g^min: {}", names.latent_set(t));
        }
        Ok(())
    })()
    .with_context(|| format!("data {}", args.data.display()))
}

/// `--method masked-mlp`: the nonlinear masked world model's masks (edges are σ(ℓ) > 0.5) and
/// their structural credit.
fn print_masked_mlp(
    out: &LearnOutcome,
    truth: Option<&adacred_causal::Masks>,
    structural: &[usize],
    true_g_min: Option<&Vec<usize>>,
) {
    let names = &out.names;
    println!(
        "masked world model on {} transitions, d = {}, m = {}",
        out.n, out.d, out.m
    );
    print_comparison(truth, out.masks(), out.metrics.as_ref(), names);
    println!(
        "credit, structural route (g^min of the learned masks): {}",
        names.latent_set(structural)
    );
    if let Some(t) = true_g_min {
        println!(
            "true g^min: {} ({})",
            names.latent_set(t),
            if t == structural { "✓" } else { "✗" }
        );
    }
}
