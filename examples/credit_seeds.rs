//! Lesson: how often do the credit masks keep exactly g^min? (issue 5 targets)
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
    Correction, FisherZ, HorizonScreen, LassoLearner, LassoParams, MaskLearner, Selection,
    confirm_edges, direct_credit, direct_credit_default, direct_credit_horizons, g_min,
};
use adacred::synthetic::{Generator, GeneratorConfig};
use clap::Parser;
use rayon::prelude::*;

#[derive(Parser)]
struct Args {
    /// Number of seeds (0..N).
    #[arg(long, default_value_t = 100)]
    seeds: u64,
    /// λ selection of the Lasso mask learner: bic, ebic, cv, stability.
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

#[derive(Default, Clone, Copy)]
struct Tally {
    fullci_exact: u32,
    fullci_gmin: u32,
    lasso_exact: u32,
    lasso_gmin: u32,
    confirmed_exact: u32,
    confirmed_gmin: u32,
    direct_bic_gmin: u32,
    direct_cv_gmin: u32,
    horizon_gmin: u32,
    horizon_ols_gmin: u32,
    horizon_fp: u32,
    horizon_fn: u32,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let per_seed: Vec<anyhow::Result<Tally>> = (args.first..args.first + args.seeds)
        .into_par_iter()
        .map(|seed| {
            let generator = Generator::new(&GeneratorConfig {
                seed,
                ..GeneratorConfig::default()
            })?;
            let data = generator.generate()?;
            let x = data.lagged()?;
            let truth = generator.masks();
            let gm = g_min(truth);
            let rec = full_ci(&FisherZ::new(&x)?, x.d(), x.m(), &FullCiParams::default())?;
            let mf = compare_masks(truth, &rec.masks)?;
            let cv = LassoParams::new()
                .selection(Selection::CrossValidation {
                    folds: 5,
                    seed,
                    one_se: true,
                })
                .check()?;
            let sel = match args.select.as_str() {
                "bic" => LassoParams::new().check()?,
                "ebic" => LassoParams::new()
                    .selection(Selection::Ebic { gamma: 0.5 })
                    .check()?,
                "stability" => LassoParams::new()
                    .selection(Selection::Stability(
                        adacred::causal::lasso::StabilityParams {
                            seed,
                            ..Default::default()
                        },
                    ))
                    .check()?,
                "cv" => cv.clone(),
                other => anyhow::bail!("--select `{other}`: allowed bic, ebic, cv, stability"),
            };
            let learned = LassoLearner::new(sel.clone()).learn(&x)?;
            let ml = compare_masks(truth, &learned.masks)?;
            let fz = FisherZ::new(&x)?;
            let conf = confirm_edges(&learned.masks, &fz, 0.05, Correction::Holm)?;
            let mc = compare_masks(truth, &conf.masks)?;
            let rtg = data.lagged_returns_to_go(args.gamma)?;
            let bic = LassoParams::new().check()?;
            let d_bic = direct_credit(&x, &rtg, &bic)?;
            let d_cv = direct_credit(&x, &rtg, &cv)?;
            let cvmin = LassoParams::new()
                .selection(Selection::CrossValidation {
                    folds: 5,
                    seed,
                    one_se: false,
                })
                .check()?;
            let h_lasso = direct_credit_horizons(
                &x,
                args.horizons,
                &cvmin,
                HorizonScreen::LassoThenCluster { alpha: args.alpha },
            )?;
            let h_ols = if args.horizons == x.d() && args.alpha == 0.01 {
                direct_credit_default(&x, seed)?
            } else {
                direct_credit_horizons(
                    &x,
                    args.horizons,
                    &cvmin,
                    HorizonScreen::JointCluster { alpha: args.alpha },
                )?
            };
            let hm = h_ols.metrics(truth);
            Ok(Tally {
                fullci_exact: mf.exact as u32,
                fullci_gmin: mf.g_min_exact as u32,
                lasso_exact: ml.exact as u32,
                lasso_gmin: ml.g_min_exact as u32,
                confirmed_exact: mc.exact as u32,
                confirmed_gmin: mc.g_min_exact as u32,
                direct_bic_gmin: (d_bic.latents == gm) as u32,
                direct_cv_gmin: (d_cv.latents == gm) as u32,
                horizon_gmin: (h_lasso.latents == gm) as u32,
                horizon_ols_gmin: (h_ols.latents == gm) as u32,
                horizon_fp: (hm.precision < 1.0) as u32,
                horizon_fn: (hm.recall < 1.0) as u32,
            })
        })
        .collect();
    let mut t = Tally::default();
    for r in per_seed {
        let r = r?;
        t.fullci_exact += r.fullci_exact;
        t.fullci_gmin += r.fullci_gmin;
        t.lasso_exact += r.lasso_exact;
        t.lasso_gmin += r.lasso_gmin;
        t.confirmed_exact += r.confirmed_exact;
        t.confirmed_gmin += r.confirmed_gmin;
        t.direct_bic_gmin += r.direct_bic_gmin;
        t.direct_cv_gmin += r.direct_cv_gmin;
        t.horizon_gmin += r.horizon_gmin;
        t.horizon_ols_gmin += r.horizon_ols_gmin;
        t.horizon_fp += r.horizon_fp;
        t.horizon_fn += r.horizon_fn;
    }
    let n = args.seeds;
    println!(
        "seeds: {n} from {} (embedded default: linear-Gaussian, d = 10, m = 2, 20k transitions)",
        args.first
    );
    println!("| method | exact masks | exact g^min |");
    println!("|---|---|---|");
    println!(
        "| FullCI Fisher-z, Holm α = 0.05 (structural credit) | {}/{n} | {}/{n} |",
        t.fullci_exact, t.fullci_gmin
    );
    println!(
        "| Lasso, {} (structural credit) | {}/{n} | {}/{n} |",
        args.select, t.lasso_exact, t.lasso_gmin
    );
    println!(
        "| Lasso, {}, edges confirmed by Fisher-z given the learned parents, Holm α = 0.05 (structural credit) | {}/{n} | {}/{n} |",
        args.select, t.confirmed_exact, t.confirmed_gmin
    );
    println!(
        "| direct route, RTG γ = {}, BIC | — | {}/{n} |",
        args.gamma, t.direct_bic_gmin
    );
    println!(
        "| direct route, RTG γ = {}, CV one-SE | — | {}/{n} |",
        args.gamma, t.direct_cv_gmin
    );
    println!(
        "| direct route, {} horizons r_(t+1+k), L1 with CV-min λ, one clustered Wald test per (horizon, latent) + Holm α = {} | — | {}/{n} |",
        args.horizons, args.alpha, t.horizon_gmin
    );
    println!(
        "| direct route (default = verify at H = d, α = 0.01): {} horizons, L1 CV-min, joint clustered Wald per latent + Holm α = {} (seeds with a false positive: {}, a false negative: {}) | — | {}/{n} |",
        args.horizons, args.alpha, t.horizon_fp, t.horizon_fn, t.horizon_ols_gmin
    );
    Ok(())
}
