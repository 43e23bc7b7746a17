//! `adacred learn-masks`: sparse-regression mask learning (the paper's J_reg, §3.1) and the two
//! credit routes derived from it.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::json;

use adacred_causal::credit::SetMetrics;
use adacred_causal::lasso::StabilityParams;
use adacred_causal::recover::{compare_masks, render_comparison};
use adacred_causal::{
    LassoLearner, LassoParams, MaskLearner, Selection, direct_credit, direct_credit_default, g_min,
    structural_credit,
};
use adacred_synthetic::Dataset;

/// Learn the transition/reward masks of a dataset by L1-sparse regression.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  adacred generate --seed 1 --out data/ex1\n  adacred learn-masks --data data/ex1 --method lasso --select cv"
)]
pub struct LearnArgs {
    /// Dataset directory or trajectories CSV / NPY file.
    #[arg(long)]
    pub data: PathBuf,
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
    #[arg(long, default_value_t = 0.05)]
    pub confirm_alpha: f64,
    /// Skip the confirmation (raw Lasso masks).
    #[arg(long)]
    pub no_confirm: bool,
    /// Seed of CV folds / stability subsamples.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print JSON (masks.json schema + coefficients + chosen λ + credit routes).
    #[arg(long)]
    pub json: bool,
}

/// The Lasso settings for a `--select` name.
pub fn lasso_params(select: &str, seed: u64) -> Result<LassoParams> {
    let selection = match select {
        "bic" => Selection::Bic,
        "ebic" => Selection::Ebic { gamma: 0.5 },
        "cv" => Selection::CrossValidation {
            folds: 5,
            seed,
            one_se: true,
        },
        "stability" => Selection::Stability(StabilityParams {
            seed,
            ..StabilityParams::default()
        }),
        other => anyhow::bail!("--select `{other}`: allowed bic, ebic, cv, stability"),
    };
    Ok(LassoParams::new().selection(selection))
}

/// Prints the learned masks next to the truth and, with a truth, the SHD / F1 / exact line.
fn print_comparison(
    truth: Option<&adacred_causal::Masks>,
    masks: &adacred_causal::Masks,
    metrics: Option<&adacred_causal::recover::RecoveryMetrics>,
) {
    print!("{}", render_comparison(truth, masks));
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
    if !(args.confirm_alpha > 0.0 && args.confirm_alpha < 1.0) {
        anyhow::bail!(
            "--confirm-alpha {}: allowed 0 < alpha < 1",
            args.confirm_alpha
        );
    }
    let params = lasso_params(&args.select, args.seed)?.check()?;
    let data = Dataset::load(&args.data)?;
    let lagged = data.lagged()?;
    let learned = match args.method.as_str() {
        "lasso" => LassoLearner::new(params.clone()).learn(&lagged)?,
        "masked-mlp" => return run_masked_mlp(args, &data, &lagged),
        other => anyhow::bail!("--method `{other}`: allowed lasso, masked-mlp"),
    };
    let raw_masks = learned.masks.clone();
    let confirmation = if args.no_confirm {
        None
    } else {
        Some(adacred_causal::confirm_edges(
            &learned.masks,
            &adacred_causal::FisherZ::new(&lagged)?,
            args.confirm_alpha,
            adacred_causal::Correction::Holm,
        )?)
    };
    let mut learned = learned;
    if let Some(c) = &confirmation {
        learned.masks = c.masks.clone();
    }
    let structural = structural_credit(&learned.masks);
    let rtg = data.lagged_returns_to_go(args.gamma)?;
    let direct = direct_credit(&lagged, &rtg, &params)?;
    let horizons = direct_credit_default(&lagged, args.seed)?;
    let truth = data.masks();
    let metrics = truth
        .map(|t| compare_masks(t, &learned.masks))
        .transpose()?;
    let true_gmin = truth.map(g_min);
    let cmp = |est: &[usize]| true_gmin.as_ref().map(|t| SetMetrics::compare(est, t));
    if args.json {
        let out = json!({
            "method": learned.method,
            "select": args.select,
            "masks": learned.masks,
            "raw_lasso_masks": raw_masks,
            "confirmation": confirmation.as_ref().map(|c| json!({"alpha": args.confirm_alpha, "correction": "holm", "tests": c.tests})),
            "scores": learned.scores,
            "score_kind": learned.score_kind,
            "targets": learned.targets,
            "warnings": learned.warnings,
            "metrics": metrics,
            "credit": {
                "structural": {"latents": structural, "vs_g_min": cmp(&structural)},
                "direct": {"method": "multi-horizon: L1 (CV min) of r_(t+1+k) on g_t, r_t per k < d, joint episode-clustered Wald test per latent, Holm 0.01",
                           "latents": horizons.latents, "first_horizon": horizons.first_horizon(lagged.d()),
                           "tests": horizons.tests, "vs_g_min": cmp(&horizons.latents)},
                "return_to_go": {"gamma": args.gamma, "latents": direct.latents, "reward": direct.reward,
                           "coef_g": direct.coef_g, "lambda": direct.lambda, "vs_g_min": cmp(&direct.latents)},
                "true_g_min": true_gmin,
            },
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "Lasso ({}{}) on {} transitions, d = {}, m = {}",
        args.select,
        match &confirmation {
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
    print_comparison(truth, &learned.masks, metrics.as_ref());
    for w in &learned.warnings {
        println!("warning: {w}");
    }
    let verdict = |est: &[usize]| match cmp(est) {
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
        "credit, structural route (g^min of the learned masks): {structural:?} {}",
        verdict(&structural)
    );
    println!(
        "credit, direct route (multi-horizon L1 regressions of r_(t+1+k) on g_t, r_t, one joint clustered Wald test per latent, Holm 0.01): {:?} {}",
        horizons.latents,
        verdict(&horizons.latents)
    );
    println!(
        "credit, single return-to-go regression (γ = {}, λ by --select): {:?} {}",
        args.gamma,
        direct.latents,
        verdict(&direct.latents)
    );
    if let Some(t) = &true_gmin {
        println!("true g^min: {t:?}");
    }
    Ok(())
}

/// `--method masked-mlp`: the nonlinear masked world model; edges are σ(ℓ) > 0.5.
fn run_masked_mlp(
    args: &LearnArgs,
    data: &Dataset,
    lagged: &adacred_causal::LaggedData,
) -> Result<()> {
    use adacred_model::{WorldModelConfig, fit_masked_world_model};
    let fit = fit_masked_world_model(
        lagged,
        &WorldModelConfig {
            seed: args.seed,
            ..WorldModelConfig::default()
        },
    )?;
    let masks = fit.to_masks(lagged.d(), lagged.m())?;
    let truth = data.masks();
    let metrics = truth.map(|t| compare_masks(t, &masks)).transpose()?;
    let structural = structural_credit(&masks);
    let true_gmin = truth.map(g_min);
    if args.json {
        let out = json!({
            "method": "masked-mlp",
            "masks": masks,
            "inputs": fit.inputs.iter().map(|v| v.to_string()).collect::<Vec<_>>(),
            "targets": fit.targets.iter().map(|v| v.to_string()).collect::<Vec<_>>(),
            "gate_probabilities": fit.scores,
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
    print_comparison(truth, &masks, metrics.as_ref());
    println!("credit, structural route (g^min of the learned masks): {structural:?}");
    if let Some(t) = &true_gmin {
        println!(
            "true g^min: {t:?} ({})",
            if *t == structural { "✓" } else { "✗" }
        );
    }
    Ok(())
}
