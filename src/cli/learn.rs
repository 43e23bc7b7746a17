//! `adacred learn-masks`: sparse-regression mask learning (the paper's J_reg, §3.1) and the two
//! credit routes derived from it.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use adacred_causal::credit::SetMetrics;
use adacred_causal::recover::{compare_masks, render_comparison_named};
use adacred_causal::{
    CreditAnalysis, LassoLearner, LearnedStructure, MaskLearner, VarNames, g_min, structural_credit,
};
use adacred_model::{MaskedWorldModel, WorldModelConfig};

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

/// The learners `--method` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Method {
    Lasso,
    MaskedMlp,
}

impl Method {
    fn parse(name: &str) -> Result<Self> {
        match name {
            "lasso" => Ok(Method::Lasso),
            "masked-mlp" => Ok(Method::MaskedMlp),
            other => anyhow::bail!("--method `{other}`: allowed lasso, masked-mlp"),
        }
    }

    /// The learner behind the common interface.
    fn learner(
        self,
        analysis: &CreditAnalysis,
        steps: Option<usize>,
    ) -> Result<Box<dyn MaskLearner>> {
        Ok(match self {
            Method::Lasso => Box::new(LassoLearner::new(analysis.lasso_params().clone())),
            Method::MaskedMlp => {
                let defaults = WorldModelConfig::default();
                let config = WorldModelConfig {
                    seed: analysis.seed(),
                    steps: steps.unwrap_or(defaults.steps),
                    ..defaults
                };
                config
                    .check()
                    .map_err(|e| anyhow::anyhow!("--steps: {e}"))?;
                Box::new(MaskedWorldModel::new(config))
            }
        })
    }
}

/// The fewest resampling units (episodes, or `--folds` blocks) the Lasso run needs: 5 CV
/// folds that never split a unit (`--select cv`, and the λ of every horizon of the direct credit
/// route), and more units than the d horizons of the direct route's joint clustered test (its
/// d × d clustered covariance is singular otherwise).
fn units_needed(d: usize) -> usize {
    (d + 1).max(5)
}

/// Applies `--folds N` (contiguous blocks as the resampling unit), or refuses data with too
/// few episodes for `--select`, naming the flag that helps.
fn resampling_units(
    lagged: adacred_causal::LaggedData,
    args: &LearnArgs,
    method: Method,
) -> Result<adacred_causal::LaggedData> {
    if let Some(n) = args.folds {
        return lagged
            .with_contiguous_blocks(n)
            .map_err(|e| anyhow::anyhow!("--folds {n}: {e}"));
    }
    let have = lagged.n_episodes();
    let need = units_needed(lagged.d());
    if method == Method::Lasso && have < need {
        let suggest = (4 * lagged.d()).max(20).min(lagged.n() / 2).max(need);
        anyhow::bail!(
            "the data hold {have} episode(s) ({} transitions), and learn-masks resamples whole \
             episodes (CV folds, stability subsamples, the clustered tests of the direct credit \
             route), needing at least {need} for d = {}: pass --folds N to split the rows into \
             N contiguous blocks used as the resampling units instead, e.g. --folds {suggest}",
            lagged.n(),
            lagged.d()
        );
    }
    Ok(lagged)
}

/// Runs `adacred learn-masks`.
pub fn run(args: &LearnArgs) -> Result<()> {
    let analysis = CreditAnalysis::builder()
        .selection(args.select.parse()?)
        .gamma(args.gamma)
        .confirm_alpha((!args.no_confirm).then_some(args.confirm_alpha))
        .seed(args.seed)
        .build()?;
    let method = Method::parse(&args.method)?;
    if args.steps.is_some() && method != Method::MaskedMlp {
        anyhow::bail!("--steps applies to --method masked-mlp only (the Lasso has no steps)");
    }
    let data = args.own.load(&args.data)?;
    (|| -> Result<()> {
        let names = data.var_names();
        let lagged = data.lagged()?;
        let lagged = resampling_units(lagged, args, method)?;
        let truth = data.masks();
        let report = match method {
            Method::MaskedMlp => {
                let learned = method.learner(&analysis, args.steps)?.learn(&lagged)?;
                return print_masked_mlp(args, &lagged, truth, &learned, names);
            }
            // the Lasso and the confirmation's Fisher-z share one pass over the data
            Method::Lasso => analysis.run(&lagged, truth)?,
        };
        let learned = report
            .learned
            .as_ref()
            .ok_or_else(|| anyhow::anyhow!("the credit analysis lost the learned structure"))?;
        let confirmation = report.confirmation.as_ref();
        let masks = &report.masks;
        let metrics = truth.map(|t| compare_masks(t, masks)).transpose()?;
        if let Some(dir) = &args.export {
            export(dir, names, masks, confirmation)?;
        }
        let (structural, direct, rtg) = (&report.structural, &report.direct, &report.return_to_go);
        if args.json {
            let out = json!({
                "var_names": names.all(),
                "method": learned.method,
                "select": args.select,
                "masks": masks,
                "raw_lasso_masks": learned.masks,
                "confirmation": confirmation.map(|c| json!({"alpha": args.confirm_alpha, "correction": "holm", "tests": c.tests})),
                "scores": learned.scores,
                "score_kind": learned.score_kind,
                "targets": learned.targets,
                "warnings": learned.warnings,
                "metrics": metrics,
                "credit": {
                    "structural": {"latents": structural.latents, "vs_g_min": structural.vs_g_min},
                    "direct": {"method": "multi-horizon: L1 (CV min) of r_(t+1+k) on g_t, r_t per k < H (H = min(d, L+2), L the longest shortest g->r path of the masks), joint episode-clustered Wald test per latent, Holm 0.01",
                               "horizons": direct.horizons,
                               "latents": direct.credit.latents, "first_horizon": direct.first_horizon,
                               "tests": direct.credit.tests, "vs_g_min": direct.vs_g_min},
                    "return_to_go": {"gamma": rtg.gamma, "latents": rtg.credit.latents, "reward": rtg.credit.reward,
                               "coef_g": rtg.credit.coef_g, "lambda": rtg.credit.lambda, "vs_g_min": rtg.vs_g_min},
                    "true_g_min": report.true_g_min,
                },
            });
            println!("{}", serde_json::to_string_pretty(&out)?);
            return Ok(());
        }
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
            lagged.n(),
            lagged.d(),
            lagged.m()
        );
        print_comparison(truth, masks, metrics.as_ref(), names);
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
    args: &LearnArgs,
    lagged: &adacred_causal::LaggedData,
    truth: Option<&adacred_causal::Masks>,
    learned: &LearnedStructure,
    names: &VarNames,
) -> Result<()> {
    let masks = &learned.masks;
    let metrics = truth.map(|t| compare_masks(t, masks)).transpose()?;
    if let Some(dir) = &args.export {
        export(dir, names, masks, None)?;
    }
    let structural = structural_credit(masks);
    let true_gmin = truth.map(g_min);
    if args.json {
        let out = json!({
            "var_names": names.all(),
            "method": "masked-mlp",
            "masks": masks,
            "inputs": learned.details["inputs"],
            "targets": learned.details["targets"],
            "gate_probabilities": learned.details["gate_probabilities"],
            "metrics": metrics,
            "credit": {"structural": {"latents": structural, "vs_g_min": true_gmin.as_ref().map(|t| SetMetrics::compare(&structural, t))},
                       "true_g_min": true_gmin},
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "masked world model on {} transitions, d = {}, m = {}",
        lagged.n(),
        lagged.d(),
        lagged.m()
    );
    print_comparison(truth, masks, metrics.as_ref(), names);
    println!(
        "credit, structural route (g^min of the learned masks): {}",
        names.latent_set(&structural)
    );
    if let Some(t) = &true_gmin {
        println!(
            "true g^min: {} ({})",
            names.latent_set(t),
            if *t == structural { "✓" } else { "✗" }
        );
    }
    Ok(())
}
