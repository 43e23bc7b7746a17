//! # Lesson 1 — quickstart: a latent MDP with known masks, and its structure recovered
//!
//! **What it teaches.** The whole loop of the project in forty lines: generate trajectories
//! from a synthetic latent MDP whose causal masks are *known*, print the truth (the six mask
//! blocks, g^min, the compact set, S_t), recover the masks from the data alone with FullCI
//! (corrected Theorem 2), and compare edge by edge.
//!
//! **Paper.** §3.1 (the masks c^{g→g}, c^{a→g}, c^{r→g}, c^{g→r}, c^{a→r}, c^{g→o} and the minimal
//! set g^min of Theorem 1), App. B.2 (Theorem 2, structural identifiability). The conditioning
//! sets used here are the *corrected* ones (docs/THEORY.md, erratum E4): every lagged variable
//! L_{t-1} = (g_{t-1}, a_{t-1}, r_{t-1}) except the tested one.
//!
//! **Run.** `cargo run --release --example quickstart [-- --seed 3]` (about a second).
//! `cargo test --release --example quickstart` checks that the recovery is exact.

use adacred::causal::recover::{FullCiParams, compare_masks, full_ci, render_comparison};
use adacred::causal::{FisherZ, Masks, g_min, sufficient_set};
use adacred::synthetic::{Generator, GeneratorConfig, describe_truth};
use clap::Parser;

/// Command line: only the seed of the embedded default latent MDP.
#[derive(Parser)]
struct Args {
    /// Seed of the generator (structure, weights, noise).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// What the lesson computed.
struct Summary {
    /// The generator's masks (the truth).
    truth: Masks,
    /// The masks FullCI recovered from data.
    recovered: Masks,
    /// Transitions in the lagged view.
    n: usize,
    /// Number of CI tests (the Holm family).
    n_tests: usize,
    /// True g^min and g^min of the recovered masks.
    g_min_true: Vec<usize>,
    g_min_recovered: Vec<usize>,
    /// Structural Hamming distance truth vs recovered.
    shd: usize,
    /// All blocks equal.
    exact: bool,
    /// The printed report (truth, comparison table).
    text: String,
}

fn lesson(seed: u64) -> anyhow::Result<Summary> {
    use std::fmt::Write;
    let mut text = String::new();

    // 1. The embedded default: d = 10 latents (3 of them distractors), m = 2 actions,
    //    linear-Gaussian transitions, exogenous actions, 200 episodes of 100 transitions.
    //    Only the seed changes here; `adacred generate --print-default-config` prints the rest.
    let config = GeneratorConfig {
        seed,
        ..GeneratorConfig::default()
    };
    let generator = Generator::new(&config)?;
    let truth = generator.masks().clone();
    writeln!(text, "== the truth (known because we generated it) ==")?;
    write!(text, "{}", describe_truth(&truth))?;
    let s = sufficient_set(&truth);
    writeln!(
        text,
        "S_t = g^min_t{}",
        if s.reward { " ∪ {r_t}" } else { "" }
    )?;

    // 2. The data. `lagged()` is the view every learner consumes: one row per transition,
    //    columns tagged with their time (-1 = the parents' slice, 0 = the children's slice).
    let dataset = generator.generate()?;
    let x = dataset.lagged()?;

    // 3. FullCI: for every target Y ∈ {g_{i,t}, r_t} and every lagged X, test
    //    Y ⟂ X | L_{t-1} \ {X} with Fisher-z (one covariance matrix serves every test), Holm at
    //    family-wise α = 0.05. An edge is kept iff the test rejects independence.
    let params = FullCiParams::default();
    let test = FisherZ::new(&x)?;
    let rec = full_ci(&test, x.d(), x.m(), &params)?;

    // 4. Compare. `render_comparison` marks `1` found, `.` correct non-edge, `+` extra, `-` missed.
    let metrics = compare_masks(&truth, &rec.masks)?;
    writeln!(
        text,
        "\n== FullCI ({}, α = {}, {}) on {} transitions: {} tests ==",
        rec.test,
        params.alpha,
        params.correction,
        x.n(),
        rec.n_tests
    )?;
    write!(text, "{}", render_comparison(Some(&truth), &rec.masks))?;
    Ok(Summary {
        g_min_true: g_min(&truth),
        g_min_recovered: g_min(&rec.masks),
        truth,
        recovered: rec.masks,
        n: x.n(),
        n_tests: rec.n_tests,
        shd: metrics.shd,
        exact: metrics.exact,
        text,
    })
}

/// Edges of the blocks FullCI can see (everything but the rendering mask g_to_o).
fn lagged_edges(m: &Masks) -> usize {
    m.n_edges() - (0..m.d()).filter(|&i| m.g_to_o(i)).count()
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let s = lesson(args.seed)?;
    print!("{}", s.text);
    println!(
        "\n{} transitions, {} tests; lagged edges: {} true, {} recovered; SHD {} — {}",
        s.n,
        s.n_tests,
        lagged_edges(&s.truth),
        lagged_edges(&s.recovered),
        s.shd,
        if s.exact {
            "every mask block recovered exactly"
        } else {
            "not exact (see + / - above)"
        }
    );
    println!(
        "g^min: true {:?}, from the recovered masks {:?} ({})",
        s.g_min_true,
        s.g_min_recovered,
        if s.g_min_true == s.g_min_recovered {
            "equal"
        } else {
            "different"
        }
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default MDP at seed 0 is what `adacred verify` checks: 20 000 transitions make the
    /// weakest true edge's partial correlation far above the Holm threshold, so recovery is
    /// exact (a property of this seed's data, which is bit-identical on every machine).
    #[test]
    fn default_mdp_is_recovered_exactly() {
        let s = lesson(0).unwrap();
        assert_eq!(s.n, 20_000);
        // (d + 1) targets × (d + m + 1) candidates = 11 × 13
        assert_eq!(s.n_tests, 11 * 13);
        assert!(s.exact, "SHD {}", s.shd);
        // edge by edge, independently of `compare_masks`
        let (d, m) = (s.truth.d(), s.truth.m());
        for i in 0..d {
            for j in 0..d {
                assert_eq!(s.recovered.g_to_g(i, j), s.truth.g_to_g(i, j), "g{j}→g{i}");
            }
            for k in 0..m {
                assert_eq!(s.recovered.a_to_g(i, k), s.truth.a_to_g(i, k), "a{k}→g{i}");
            }
            assert_eq!(s.recovered.g_to_r(i), s.truth.g_to_r(i), "g{i}→r");
            assert_eq!(s.recovered.r_to_g(i), s.truth.r_to_g(i), "r→g{i}");
        }
        assert_eq!(s.g_min_true, s.g_min_recovered);
        assert_eq!(s.g_min_true.len(), 7); // 10 latents, 3 distractors
        assert!(s.text.contains("g^min"));
    }
}
