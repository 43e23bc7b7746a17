//! # Lesson 6 — Lasso masks and the two credit routes
//!
//! **What it teaches.** The paper learns its masks with an L1 penalty (J_reg, §3.1) and keeps the
//! latents that matter for reward (Theorem 1). There are two ways to get that *credit mask*:
//! - **structural route**: learn all masks (here: Lasso regressions of each g_{i,t} and r_t on
//!   L_{t-1}, λ by stability selection), then take g^min of the learned graph — the latents
//!   with a directed path to r. Exact masks ⇒ exact credit; one missed edge on a path can drop
//!   a whole chain of ancestors.
//! - **direct route**: regress future reward on the current latents and keep the support. A
//!   single return-to-go regression shrinks a latent k steps from r by γ^k and tends to lose
//!   distant ancestors, so the crate's default (`direct_credit_default`) fits one L1 regression of
//!   r_{t+1+k} on (g_t, r_t) per horizon k < d and screens each support with episode-clustered
//!   Wald tests under Holm: a latent is credited if it predicts reward at *some* horizon.
//!
//! Both are compared with the true g^min, and the lesson prints the horizon at which each
//! latent first enters — which is its distance to r in the graph.
//!
//! **Paper.** §3.1 (J_reg, the L1-sparse masks; Theorem 1, g^min); DESIGN §4; the seed studies in
//! docs/EXPERIMENTS.md (`examples/credit_seeds.rs` runs this lesson over 100 seeds).
//!
//! **Run.** `cargo run --release --example lasso_credit [-- --seed 0]` (a few seconds).

use adacred::causal::credit::SetMetrics;
use adacred::causal::lasso::StabilityParams;
use adacred::causal::recover::compare_masks;
use adacred::causal::{
    LassoLearner, LassoParams, MaskLearner, Selection, direct_credit, direct_credit_default,
    g_min, structural_credit,
};
use adacred::synthetic::{Generator, GeneratorConfig};
use clap::Parser;

#[derive(Parser)]
struct Args {
    /// Seed of the embedded default latent MDP (and of the selection procedures).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// What the lesson computed.
struct Summary {
    g_min: Vec<usize>,
    /// Lasso masks vs truth.
    lasso_shd: usize,
    lasso_exact: bool,
    /// Structural route: g^min of the Lasso masks.
    structural: Vec<usize>,
    /// Direct route (multi-horizon, clustered Holm): the credited latents and, per latent, the
    /// first horizon k at which it entered.
    direct: Vec<usize>,
    first_horizon: Vec<Option<usize>>,
    horizons: usize,
    /// Shortest directed path length (edges) from each latent to r in the true graph.
    distance: Vec<Option<usize>>,
    /// The single return-to-go regression (γ = 0.5), as a contrast.
    rtg_single: Vec<usize>,
}

/// Breadth-first distance from every latent to r along directed g → g → … → r edges.
fn distance_to_reward(m: &adacred::causal::Masks) -> Vec<Option<usize>> {
    let d = m.d();
    let mut dist: Vec<Option<usize>> = (0..d).map(|i| m.g_to_r(i).then_some(1)).collect();
    for len in 1..d {
        for j in 0..d {
            if dist[j].is_none()
                && (0..d).any(|i| m.g_to_g(i, j) && dist[i] == Some(len))
            {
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
    let metrics = compare_masks(truth, &learned.masks)?;

    // Structural route: the credit mask is g^min of whatever graph was learned.
    let structural = structural_credit(&learned.masks);

    // Direct route, the project's default (`adacred verify` runs the same call).
    let direct = direct_credit_default(&x, seed)?;

    // Contrast: one Lasso regression of the discounted return-to-go on (g_t, r_t).
    let rtg = dataset.lagged_returns_to_go(0.5)?;
    let single = direct_credit(&x, &rtg, &params)?;

    Ok(Summary {
        g_min: g_min(truth),
        lasso_shd: metrics.shd,
        lasso_exact: metrics.exact,
        structural,
        first_horizon: direct.first_horizon(x.d()),
        horizons: direct.per_horizon.len(),
        direct: direct.latents,
        distance: distance_to_reward(truth),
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
        "Lasso masks (stability selection): SHD {} ({})",
        s.lasso_shd,
        if s.lasso_exact { "exact" } else { "not exact" }
    );
    println!(
        "structural route, g^min of the Lasso masks:      {:?} {}",
        s.structural,
        verdict(&s.structural, &s.g_min)
    );
    println!(
        "direct route, {} horizons + clustered Holm:       {:?} {}",
        s.horizons,
        s.direct,
        verdict(&s.direct, &s.g_min)
    );
    println!(
        "single return-to-go regression (γ = 0.5):        {:?} {}",
        s.rtg_single,
        verdict(&s.rtg_single, &s.g_min)
    );
    println!("\nlatent | distance to r (edges) | first horizon k credited (r_(t+1+k))");
    for (i, (dist, k)) in s.distance.iter().zip(&s.first_horizon).enumerate() {
        let show = |v: &Option<usize>| v.map_or("—".to_string(), |x| x.to_string());
        println!("  g{i:<4} | {:>21} | {:>5}", show(dist), show(k));
    }
    println!(
        "\na latent at distance L first moves r_(t+L), so it enters at k = L − 1 (never earlier):\n\
         the horizon table reads the graph's depth off the data. Distant latents are the hard\n\
         ones — their effect is a product of L weights — and exactly what the single discounted\n\
         regression tends to lose (shrunk by γ^(L−1)); a g^min latent with \"—\" above was missed."
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seed 0: the Lasso masks are exact, so the structural route is exact. The direct route
    /// is screened by Holm at family-wise α = 0.01, so a credited latent outside g^min has
    /// probability ≤ 0.01: assert no false credit (its recall is what docs/EXPERIMENTS.md
    /// measures over seeds; at this seed it misses g5, three edges from r).
    #[test]
    fn structural_route_is_exact_direct_route_credits_no_distractor() {
        let s = lesson(0).unwrap();
        assert_eq!(s.g_min.len(), 7);
        assert!(s.lasso_exact, "SHD {}", s.lasso_shd);
        assert_eq!(s.structural, s.g_min);
        assert!(s.direct.iter().all(|i| s.g_min.contains(i)), "{:?}", s.direct);
        assert!(!s.direct.is_empty());
        assert_eq!(s.horizons, 10);
        for i in 0..s.distance.len() {
            // g^min = latents with a finite distance to r
            assert_eq!(s.distance[i].is_some(), s.g_min.contains(&i), "g{i}");
            // a credited latent cannot enter before its first reward effect (k + 1 ≥ L): the
            // population coefficient of g_i on r_{t+1+k} is exactly 0 for k + 1 < L
            if let (Some(l), Some(k)) = (s.distance[i], s.first_horizon[i]) {
                assert!(k + 1 >= l, "g{i}: distance {l}, entered at k = {k}");
            }
        }
    }
}
