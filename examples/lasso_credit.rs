//! # Lesson 6 — Lasso masks and the two credit routes
//!
//! **What it teaches.** The paper learns its masks with an L1 penalty (J_reg, §3.1) and keeps the
//! latents that matter for reward (Theorem 1). There are two ways to get that *credit mask*:
//! - **structural route**: learn all masks (here: Lasso regressions of each g_{i,t} and r_t on
//!   L_{t-1}, λ by stability selection, then every selected edge confirmed by a Fisher-z test
//!   given the target's other selected parents, Holm at 0.05 — as `adacred verify` does), then
//!   take g^min of the learned graph — the latents with a directed path to r. Exact masks ⇒
//!   exact credit; one missed edge on a path can drop a whole chain of ancestors, one extra
//!   edge into a g^min latent can add a distractor.
//! - **direct route**: regress future reward on the current latents and keep the support. A
//!   single return-to-go regression shrinks a latent k steps from r by γ^k and tends to lose
//!   distant ancestors, so the crate's default (`direct_credit_default`) fits one L1 regression of
//!   r_{t+1+k} on (g_t, r_t) per horizon k < d, then tests each latent jointly over all horizons
//!   (episode-clustered Wald, Holm over latents): a latent is credited if it predicts reward at
//!   *some* horizon.
//!
//! Both are compared with the true g^min. Why several horizons are needed is visible in the
//! population: E[r_{t+1+k} | g_t] = w_grᵀ A^k g_t, so the coefficient of a latent at graph
//! distance L from r is exactly 0 for k < L − 1 and appears at k = L − 1. The lesson prints
//! that first nonzero horizon next to the distance, and the first horizon at which the
//! (deliberately liberal, cross-validated) Lasso screen selected the latent.
//!
//! **Paper.** §3.1 (J_reg, the L1-sparse masks; Theorem 1, g^min); docs/THEORY.md; the seed studies in
//! docs/EXPERIMENTS.md (`examples/credit_seeds.rs` runs this lesson over 100 seeds).
//!
//! **Run.** `cargo run --release --example lasso_credit [-- --seed 0]` (a few seconds).

use adacred::causal::credit::SetMetrics;
use adacred::causal::lasso::StabilityParams;
use adacred::causal::recover::compare_masks;
use adacred::causal::{
    Correction, FisherZ, LassoLearner, LassoParams, MaskLearner, Selection, confirm_edges,
    direct_credit, direct_credit_default, g_min, population_horizon_coefficients,
    structural_credit,
};
use adacred::synthetic::{Generator, GeneratorConfig};
use clap::Parser;
use nalgebra::{DMatrix, DVector};

#[derive(Parser)]
struct Args {
    /// Seed of the embedded default latent MDP (and of the selection procedures).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// What the lesson computed.
struct Summary {
    g_min: Vec<usize>,
    /// Lasso masks vs truth, before and after the confirmation tests.
    lasso_raw_shd: usize,
    lasso_shd: usize,
    lasso_exact: bool,
    /// Structural route: g^min of the confirmed Lasso masks.
    structural: Vec<usize>,
    /// Direct route (multi-horizon, joint clustered test): the credited latents and, per
    /// latent, the first horizon k whose Lasso screen selected it.
    direct: Vec<usize>,
    first_horizon: Vec<Option<usize>>,
    horizons: usize,
    /// Shortest directed path length (edges) from each latent to r in the true graph.
    distance: Vec<Option<usize>>,
    /// Per latent, the first k < H whose population coefficient ((A^k)ᵀ w_gr)_i is nonzero.
    population_first: Vec<Option<usize>>,
    /// The single return-to-go regression (γ = 0.5), as a contrast.
    rtg_single: Vec<usize>,
}

/// Breadth-first distance from every latent to r along directed g → g → … → r edges.
fn distance_to_reward(m: &adacred::causal::Masks) -> Vec<Option<usize>> {
    let d = m.d();
    let mut dist: Vec<Option<usize>> = (0..d).map(|i| m.g_to_r(i).then_some(1)).collect();
    for len in 1..d {
        for j in 0..d {
            if dist[j].is_none() && (0..d).any(|i| m.g_to_g(i, j) && dist[i] == Some(len)) {
                dist[j] = Some(len + 1);
            }
        }
    }
    dist
}

fn lesson(seed: u64) -> anyhow::Result<Summary> {
    let config = GeneratorConfig {
        seed,
        ..GeneratorConfig::default()
    };
    let generator = Generator::new(&config)?;
    let truth = generator.masks();
    let dataset = generator.generate()?;
    let x = dataset.lagged()?;

    // The Lasso mask learner: one L1 regression per target on all of L_{t-1}. λ by stability
    // selection (Meinshausen & Bühlmann 2010): refit on random half-samples and keep the
    // edges selected in most of them — a rule that controls false edges instead of
    // optimizing prediction (cross-validation would keep small spurious coefficients).
    let params = LassoParams::new()
        .selection(Selection::Stability(StabilityParams {
            seed,
            ..StabilityParams::default()
        }))
        .check()?;
    let learned = LassoLearner::new(params.clone()).learn(&x)?;
    let raw = compare_masks(truth, &learned.masks)?;
    // Post-selection confirmation: the Lasso's typical error is an extra weak edge; each
    // selected edge j → i must survive x_j ⟂̸ y_i | (other selected parents of i), Holm 0.05.
    let confirmed = confirm_edges(&learned.masks, &FisherZ::new(&x)?, 0.05, Correction::Holm)?;
    let metrics = compare_masks(truth, &confirmed.masks)?;

    // Structural route: the credit mask is g^min of whatever graph was learned.
    let structural = structural_credit(&confirmed.masks);

    // Direct route, the project's default (`adacred verify` runs the same call).
    let direct = direct_credit_default(&x, seed)?;

    // The population view of the direct route (linear mechanism, exogenous actions, no r → g,
    // as in the default): β_k = (A^k)ᵀ w_gr is the coefficient vector of g_t for r_{t+1+k}.
    let w = generator.weights();
    let d = x.d();
    let a = DMatrix::from_fn(d, d, |i, j| w.g_to_g[i][j]);
    let w_gr = DVector::from_column_slice(&w.g_to_r);
    let betas = population_horizon_coefficients(&a, &w_gr, direct.per_horizon.len())?;
    let scale = betas.iter().map(|b| b.amax()).fold(0.0, f64::max);
    let population_first: Vec<Option<usize>> = (0..d)
        .map(|i| betas.iter().position(|b| b[i].abs() > 1e-12 * scale))
        .collect();

    // Contrast: one Lasso regression of the discounted return-to-go on (g_t, r_t).
    let rtg = dataset.lagged_returns_to_go(0.5)?;
    let single = direct_credit(&x, &rtg, &params)?;

    Ok(Summary {
        g_min: g_min(truth),
        lasso_raw_shd: raw.shd,
        lasso_shd: metrics.shd,
        lasso_exact: metrics.exact,
        structural,
        first_horizon: direct.first_horizon(x.d()),
        horizons: direct.per_horizon.len(),
        direct: direct.latents,
        distance: distance_to_reward(truth),
        population_first,
        rtg_single: single.latents,
    })
}

fn verdict(est: &[usize], truth: &[usize]) -> String {
    let m = SetMetrics::compare(est, truth);
    if m.exact {
        "= g^min ✓".into()
    } else {
        format!(
            "≠ g^min ✗ ({} extra, {} missed)",
            m.false_positives, m.false_negatives
        )
    }
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let s = lesson(args.seed)?;
    println!("true g^min = {:?}", s.g_min);
    println!(
        "Lasso masks (stability selection): SHD {}; after Fisher-z confirmation: SHD {} ({})",
        s.lasso_raw_shd,
        s.lasso_shd,
        if s.lasso_exact { "exact" } else { "not exact" }
    );
    println!(
        "structural route, g^min of the confirmed masks:  {:?} {}",
        s.structural,
        verdict(&s.structural, &s.g_min)
    );
    println!(
        "direct route, {} horizons + joint clustered test: {:?} {}",
        s.horizons,
        s.direct,
        verdict(&s.direct, &s.g_min)
    );
    println!(
        "single return-to-go regression (γ = 0.5):        {:?} {}",
        s.rtg_single,
        verdict(&s.rtg_single, &s.g_min)
    );
    println!(
        "\nlatent | distance L to r | first k with population β_k ≠ 0 | first k the Lasso screen selected"
    );
    let show = |v: &Option<usize>| v.map_or("—".to_string(), |x| x.to_string());
    for i in 0..s.distance.len() {
        println!(
            "  g{i:<4} | {:>14} | {:>32} | {:>33}",
            show(&s.distance[i]),
            show(&s.population_first[i]),
            show(&s.first_horizon[i])
        );
    }
    println!(
        "\nr_(t+1+k) depends on g_i,t only through paths of k + 1 edges, so a latent at distance L\n\
         has β_k = 0 for k < L − 1 exactly: the population column reads the graph's depth. The\n\
         Lasso screen is tuned to be liberal (cross-validation minimum), so it can pick a latent\n\
         up earlier through correlated regressors; the joint clustered test then decides. A\n\
         single discounted regression sums the horizons with weights γ^k and loses distant\n\
         latents."
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seed 0: the confirmed Lasso masks are exact, so the structural route is exact. The direct route
    /// is screened by Holm at family-wise α = 0.01, so a credited latent outside g^min has
    /// probability ≤ 0.01: assert no false credit (its recall over seeds is what
    /// docs/EXPERIMENTS.md measures). The population coefficients are exact linear algebra:
    /// distractors are 0 at every horizon, a latent at distance L first at k = L − 1 (the
    /// default graph has self-loops and generic weights, so no cancellation at k = L − 1).
    #[test]
    fn structural_route_is_exact_and_population_horizons_follow_graph_distance() {
        let s = lesson(0).unwrap();
        assert_eq!(s.g_min.len(), 7);
        assert!(s.lasso_exact, "SHD {}", s.lasso_shd);
        assert_eq!(s.structural, s.g_min);
        assert!(
            s.direct.iter().all(|i| s.g_min.contains(i)),
            "{:?}",
            s.direct
        );
        assert!(!s.direct.is_empty());
        assert_eq!(s.horizons, 10);
        for i in 0..s.distance.len() {
            // g^min = latents with a finite distance to r
            assert_eq!(s.distance[i].is_some(), s.g_min.contains(&i), "g{i}");
            assert_eq!(s.population_first[i], s.distance[i].map(|l| l - 1), "g{i}");
        }
    }
}
