//! **Consistency in samples** (corrected Theorem 2 realized by Fisher-z FullCI). On generic
//! linear-Gaussian SEMs with faithfulness margin ≥ 0.05 (the smallest |full-conditional partial
//! correlation| over true edges, from the population oracle), for fixed seeds:
//! - the mean number of errors (SHD) over seeds is non-increasing over n ∈ {2k, 20k, 200k};
//! - at n = 200k recovery is exact.
//!
//! **Why 200k suffices.** FullCI runs N = (d + 1)(d + m + 1) ≤ 54 tests (d ≤ 5, m ≤ 2) with
//! Holm at family-wise level α = 1e-3, so each true edge is tested at level ≥ α/N. The Fisher-z
//! power formula (`FaithfulnessMargin::fisher_z_sample_size`, Cohen 1988 §3.4)
//! n = ((z_{1−α/(2N)} + z_{power}) / atanh(margin))² + |Z| + 3 gives, at margin 0.05 and power
//! 0.999, n ≈ 22k — the test asserts the exact figure of every case is below 200k. False edges
//! have family-wise probability ≤ α = 1e-3 per run (Holm), so exactness at 200k fails with
//! probability ≤ 1e-3 + (1 − 0.999)·#edges per run on the fixed seeds.

use adacred_causal::FisherZ;
use adacred_causal::recover::{FullCiParams, compare_masks, full_ci};
use adacred_proofs_tests::coverage::Coverage;
use adacred_proofs_tests::strategies::{MaskSpace, SemCase, cases, config, sems_with};
use proptest::prelude::*;
use proptest::test_runner::TestRunner;

const ALPHA: f64 = 1e-3;
const SIZES: [usize; 3] = [2_000, 20_000, 200_000];
const SEEDS: [u64; 3] = [11, 22, 33];

/// Weak weights (magnitudes in [0.08, 0.35]) so margins fall near 0.05–0.2 and n = 2k misses
/// edges: the monotonicity is exercised, not vacuous.
const WEAK: (f64, f64) = (0.08, 0.35);

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

#[test]
fn fisher_z_fullci_errors_shrink_with_n_and_vanish_at_200k() {
    let cov = Coverage::new("Fisher-z FullCI consistency");
    let mut cfg = config(16);
    cfg.cases = cfg.cases.min(64);
    let mut runner = TestRunner::new(cfg);
    let space = MaskSpace::default().d(2..=5).m(0..=2);
    runner
        .run(&sems_with(space, WEAK.0, WEAK.1), |c: SemCase| {
            let pop = c.sem.population().map_err(fail)?;
            // a structure without edges has no margin: it is rejected (not a passing case),
            // and so is a margin below 0.05 — proptest counts both rejections and fails the
            // run beyond its local-reject limit; the accepted cases are counted below
            let margin = pop.faithfulness_margin().map_err(fail)?;
            prop_assume!(margin.is_some_and(|m| m.margin >= 0.05));
            let margin = margin.expect("assumed");
            cov.case();
            cov.add("true edges", c.structure.n_edges() as u64);
            cov.hit_if("reward feedback", c.structure.has_reward_feedback());
            cov.hit_if("margin below 0.1", margin.margin < 0.1);
            let (d, m) = (c.sem.d(), c.sem.m());
            let n_tests = (d + 1) * (d + m + 1);
            let needed = margin
                .fisher_z_sample_size(ALPHA / n_tests as f64, 0.999)
                .map_err(fail)?;
            prop_assert!(
                needed <= SIZES[2],
                "margin {} needs n = {needed}",
                margin.margin
            );
            let params = FullCiParams {
                alpha: ALPHA,
                ..Default::default()
            };
            let mut mean = Vec::new();
            for &n in &SIZES {
                let mut total = 0usize;
                for &seed in &SEEDS {
                    let data = c.sem.sample_lagged(n, seed).map_err(fail)?;
                    let fz = FisherZ::new(&data).map_err(fail)?;
                    let rec = full_ci(&fz, d, m, &params).map_err(fail)?;
                    let metrics = compare_masks(&c.structure, &rec.masks).map_err(fail)?;
                    total += metrics.shd;
                    if n == SIZES[2] {
                        prop_assert!(
                            metrics.exact,
                            "n = {n}, seed {seed}: shd {}\n{}",
                            metrics.shd,
                            rec.masks
                        );
                    }
                }
                if n == SIZES[0] {
                    cov.add("errors at 2k", total as u64);
                    cov.hit_if("cases with errors at 2k", total > 0);
                }
                mean.push(total as f64 / SEEDS.len() as f64);
            }
            println!(
                "margin {:.3} (needs n ≈ {needed}): mean SHD {mean:?}",
                margin.margin
            );
            prop_assert!(mean[0] >= mean[1] && mean[1] >= mean[2], "{mean:?}");
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    // every accepted case has edges; the monotonicity is exercised (errors at 2k) on a
    // good share of them
    assert!(cov.get("cases") >= cases(16).min(64) as u64);
    cov.require(&[
        ("true edges", 1.0),
        ("cases with errors at 2k", 0.25),
        ("reward feedback", 0.2),
        ("margin below 0.1", 0.2),
    ]);
}
