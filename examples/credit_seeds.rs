//! Lesson: how often do the credit masks keep exactly g^min? (the targets)
//!
//! For each seed of the embedded default latent MDP (linear-Gaussian, d = 10, 20k transitions)
//! this example recovers the masks three ways — FullCI (Fisher-z, Holm), the Lasso (λ by
//! `--select`, default stability selection) — and derives the credit mask by the structural route (g^min of
//! the learned masks) and by the direct route: the multi-horizon form that `verify` runs (one L1
//! regression of r_{t+1+k} on g_t, r_t per horizon k < d, screened by episode-clustered Wald
//! tests with Holm) and, for contrast, the single L1 regression of the return-to-go.
//! It prints how many seeds give exact masks and exact g^min for each.
//!
//! Run: `cargo run --release --example credit_seeds -- --seeds 100`

use adacred::causal::recover::{FullCiParams, compare_masks, full_ci};
use adacred::causal::{
    CreditAnalysis, FisherZ, HorizonScreen, SelectionRule, Var, direct_credit,
    direct_credit_horizons, g_min, returns_to_go,
};
use adacred::synthetic::{Generator, GeneratorConfig};
use clap::Parser;
use rayon::prelude::*;

#[derive(Parser)]
struct Args {
    /// Number of seeds (0..N).
    #[arg(long, default_value_t = 100)]
    seeds: u64,
    /// λ selection of the Lasso mask learner: bic, ebic, cv, cv-min, stability.
    #[arg(long, default_value = "stability")]
    select: String,
    /// Discount of the return-to-go (direct route).
    #[arg(long, default_value_t = 0.5)]
    gamma: f64,
    /// First seed (seeds first..first + N).
    #[arg(long, default_value_t = 0)]
    first: u64,
    /// Horizons of the multi-horizon direct route (default d = 10, as `verify`).
    #[arg(long, default_value_t = 10)]
    horizons: usize,
    /// Family-wise level of the clustered tests.
    #[arg(long, default_value_t = 0.01)]
    alpha: f64,
}

/// One row of the printed table for one seed: exact masks (where the method learns masks) and
/// exact g^min; the direct-route rows also record a false positive / negative.
struct Row {
    label: String,
    exact_masks: Option<bool>,
    exact_gmin: bool,
    false_positive: bool,
    false_negative: bool,
}

impl Row {
    fn masks(label: String, m: &adacred::causal::recover::RecoveryMetrics) -> Self {
        Row {
            label,
            exact_masks: Some(m.exact),
            exact_gmin: m.g_min_exact,
            false_positive: false,
            false_negative: false,
        }
    }

    fn credit(label: String, est: &[usize], truth: &[usize]) -> Self {
        Row {
            label,
            exact_masks: None,
            exact_gmin: est == truth,
            false_positive: est.iter().any(|i| !truth.contains(i)),
            false_negative: truth.iter().any(|i| !est.contains(i)),
        }
    }
}

fn seed_rows(seed: u64, args: &Args) -> anyhow::Result<Vec<Row>> {
    let generator = Generator::new(&GeneratorConfig {
        seed,
        ..GeneratorConfig::default()
    })?;
    let data = generator.generate()?;
    let x = data.lagged()?;
    let truth = generator.masks();
    let gm = g_min(truth);
    // one Fisher-z engine (one covariance) for FullCI and the Lasso confirmation
    let fz = FisherZ::new(&x)?;
    let rec = full_ci(&fz, x.d(), x.m(), &FullCiParams::default())?;
    // the pipeline `verify` and `learn-masks` run: Lasso (--select) → Fisher-z confirmation
    // (Holm α = 0.05) → structural credit, multi-horizon direct route, RTG regression (BIC here)
    let (h, a) = (args.horizons, args.alpha);
    let analysis = CreditAnalysis::builder()
        .selection(args.select.parse()?)
        .rtg_selection(SelectionRule::Bic)
        .gamma(args.gamma)
        .horizons(Some(h))
        .horizon_alpha(a)
        .seed(seed)
        .build()?;
    let report = analysis.run_with_test(&x, &fz, Some(truth))?;
    let raw = &report
        .learned
        .as_ref()
        .expect("run_with_test keeps it")
        .masks;
    let rtg = returns_to_go(x.column(Var::r(0))?, x.episodes(), args.gamma)?;
    let (bic, cv, cvmin) = (
        SelectionRule::Bic.params(seed)?,
        SelectionRule::Cv.params(seed)?,
        SelectionRule::CvMin.params(seed)?,
    );
    let per_test = |p, screen| direct_credit_horizons(&x, h, p, screen);
    let s = &args.select;
    Ok(vec![
        Row::masks(
            "FullCI Fisher-z, Holm α = 0.05 (structural credit)".into(),
            &compare_masks(truth, &rec.masks)?,
        ),
        Row::masks(
            format!("Lasso, {s}, raw masks (structural credit)"),
            &compare_masks(truth, raw)?,
        ),
        Row::masks(
            format!(
                "Lasso, {s}, edges confirmed by Fisher-z given the learned parents, Holm α = 0.05 (structural credit)"
            ),
            &compare_masks(truth, &report.masks)?,
        ),
        Row::credit(
            format!(
                "direct route, single RTG regression γ = {}, BIC",
                args.gamma
            ),
            &report.return_to_go.credit.latents,
            &gm,
        ),
        Row::credit(
            format!(
                "direct route, single RTG regression γ = {}, CV one-SE",
                args.gamma
            ),
            &direct_credit(&x, &rtg, &cv)?.latents,
            &gm,
        ),
        Row::credit(
            format!(
                "direct route, {h} horizons, union of the per-horizon BIC Lasso supports, no test"
            ),
            &per_test(&bic, HorizonScreen::None)?.latents,
            &gm,
        ),
        Row::credit(
            format!(
                "direct route, {h} horizons, BIC Lasso screen, one clustered Wald test per (horizon, latent), Holm α = {a}"
            ),
            &per_test(&bic, HorizonScreen::LassoThenCluster { alpha: a })?.latents,
            &gm,
        ),
        Row::credit(
            format!(
                "direct route, {h} horizons, CV-min Lasso screen, one clustered Wald test per (horizon, latent), Holm α = {a}"
            ),
            &per_test(&cvmin, HorizonScreen::LassoThenCluster { alpha: a })?.latents,
            &gm,
        ),
        Row::credit(
            format!(
                "direct route (default = verify at H = d, α = 0.01): {h} horizons, CV-min Lasso screen, joint clustered Wald test per latent, Holm α = {a}"
            ),
            &report.direct.credit.latents,
            &gm,
        ),
    ])
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    anyhow::ensure!(args.seeds >= 1, "--seeds {}: at least 1", args.seeds);
    let per_seed: Vec<Vec<Row>> = (args.first..args.first + args.seeds)
        .into_par_iter()
        .map(|seed| seed_rows(seed, &args))
        .collect::<anyhow::Result<_>>()?;
    let n = args.seeds;
    println!(
        "seeds: {n} from {} (embedded default: linear-Gaussian, d = 10, m = 2, 20k transitions)",
        args.first
    );
    println!("| method | exact masks | exact g^min | seeds with a false positive / negative |");
    println!("|---|---|---|---|");
    for (r, row) in per_seed[0].iter().enumerate() {
        let count = |f: fn(&Row) -> bool| per_seed.iter().filter(|rows| f(&rows[r])).count();
        let masks = match row.exact_masks {
            Some(_) => format!("{}/{n}", count(|x| x.exact_masks == Some(true))),
            None => "—".into(),
        };
        let errors = match row.exact_masks {
            Some(_) => "—".into(),
            None => format!(
                "{} / {}",
                count(|x| x.false_positive),
                count(|x| x.false_negative)
            ),
        };
        println!(
            "| {} | {masks} | {}/{n} | {errors} |",
            row.label,
            count(|x| x.exact_gmin)
        );
    }
    Ok(())
}
