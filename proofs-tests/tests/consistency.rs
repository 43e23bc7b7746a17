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
use std::sync::atomic::{AtomicUsize, Ordering};

use adacred_proofs_tests::strategies::{MaskSpace, SemCase, config, sems_with};
use proptest::prelude::*;
use proptest::test_runner::TestRunner;

const ALPHA: f64 = 1e-3;
const SIZES: [usize; 3] = [2_000, 20_000, 200_000];
const SEEDS: [u64; 3] = [11, 22, 33];

/// Weak weights (magnitudes in [0.08, 0.35]) so margins fall near 0.05–0.2 and n = 2k misses
/// edges: the monotonicity is exercised, not vacuous.
const WEAK: (f64, f64) = (0.08, 0.35);

static ERRORS_AT_2K: AtomicUsize = AtomicUsize::new(0);

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

#[test]
fn fisher_z_fullci_errors_shrink_with_n_and_vanish_at_200k() {
    let mut cfg = config(8);
    cfg.cases = cfg.cases.min(64);
    let mut runner = TestRunner::new(cfg);
    let space = MaskSpace::default().d(2..=5).m(0..=2);
    runner
        .run(&sems_with(space, WEAK.0, WEAK.1), |c: SemCase| {
            let pop = c.sem.population().map_err(fail)?;
            let Some(margin) = pop.faithfulness_margin().map_err(fail)? else {
                return Ok(());
            };
            prop_assume!(margin.margin >= 0.05);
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
                    ERRORS_AT_2K.fetch_add(total, Ordering::Relaxed);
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
    assert!(
        ERRORS_AT_2K.load(Ordering::Relaxed) > 0,
        "no case had errors at n = 2k: the monotonicity was not exercised"
    );
}
