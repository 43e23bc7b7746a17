//! **Erratum E3 — minimal for reward ≠ read by the optimal policy** (paper §3.1 Theorem 1:
//! g^min is "necessary to maximize the expected future rewards"). On linear-quadratic models
//! without r → g edges — state g, dynamics g' = A g + B a + ε with A = W_gg, B = W_ag, stage cost
//! gᵀQg + aᵀRa with Q supported on the reward latents (c_gr) — the optimal LQR gain K
//! (a = −K g):
//! - reads only g^min: column support of K ⊆ g^min (latents outside g^min never reach a costed
//!   latent, so their rows of the Riccati solution P and their columns of K are 0);
//! - with an additive cost (Q diagonal), never reads a reward latent whose weakly connected
//!   g→g component contains no action-driven latent (an autonomous reward latent): the system
//!   is block diagonal there, so P and K decouple;
//! - so the inclusion is strict on generated cases; the shrunk case is printed.
//!
//! The gain comes from `adacred_synthetic::lq::lqr_gain`, i.e. `adacred_synthetic::solve_dare`
//! (structure-preserving doubling); "reads" means a column above 1e-9 · max |K|.

use adacred_causal::g_min;
use adacred_proofs_tests::strategies::{Feedback, MaskSpace, SemCase, config, describe, sems};
use adacred_synthetic::lq::{LqModel, autonomous, gain_support};
use nalgebra::DMatrix;
use proptest::prelude::*;
use proptest::test_runner::{TestError, TestRunner};

/// Discount of the generated LQR problems (γ < 1 with stable A: the DARE always has a solution).
const DISCOUNT: f64 = 0.95;

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

fn space() -> MaskSpace {
    MaskSpace::default()
        .d(1..=6)
        .m(1..=2)
        .feedback(Feedback::Without)
}

/// (A, B, Q, R): Q = diag(c_gr) + u uᵀ with u = w_gr (cross terms among reward latents) when
/// `cross`, else diag(c_gr); R = I.
fn model(c: &SemCase, cross: bool) -> LqModel {
    let sem = &c.sem;
    let d = sem.d();
    let u = sem.g_to_r();
    let q = DMatrix::from_fn(d, d, |i, j| {
        let diag = if i == j && u[i] != 0.0 { 1.0 } else { 0.0 };
        diag + if cross { u[i] * u[j] } else { 0.0 }
    });
    LqModel {
        a: sem.g_to_g().clone(),
        b: sem.a_to_g().clone(),
        q,
        r: DMatrix::identity(sem.m(), sem.m()),
    }
}

#[test]
fn lqr_gain_reads_only_g_min() {
    let mut runner = TestRunner::new(config(192));
    runner
        .run(&sems(space()), |c| {
            let k = model(&c, true).gain(DISCOUNT).map_err(fail)?;
            let gm = g_min(&c.structure);
            for j in gain_support(&k) {
                prop_assert!(gm.contains(&j), "K reads g{j} ∉ g^min {gm:?}: K = {k}");
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn autonomous_reward_latents_are_not_read_under_additive_cost() {
    let mut runner = TestRunner::new(config(192));
    runner
        .run(&sems(space()), |c| {
            let k = model(&c, false).gain(DISCOUNT).map_err(fail)?;
            let sup = gain_support(&k);
            for (i, auto) in autonomous(&c.structure).into_iter().enumerate() {
                if auto {
                    prop_assert!(!sup.contains(&i), "autonomous g{i} read: K = {k}");
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn strict_inclusion_on_a_generated_case() {
    // search "a nonzero gain reads all of g^min" and shrink the first failure
    let mut runner = TestRunner::new(config(64));
    let result = runner.run(&sems(space()), |c| {
        let k = model(&c, false).gain(DISCOUNT).map_err(fail)?;
        let sup = gain_support(&k);
        if !sup.is_empty() {
            prop_assert_eq!(sup, g_min(&c.structure));
        }
        Ok(())
    });
    let c = match result {
        Err(TestError::Fail(_, c)) => c,
        other => panic!("expected a strict case: {other:?}"),
    };
    let k = model(&c, false).gain(DISCOUNT).unwrap();
    let sup = gain_support(&k);
    let gm = g_min(&c.structure);
    println!(
        "E3 shrunk: {} — g^min {gm:?}, gain support {sup:?}, K = {k}",
        describe(&c.structure)
    );
    assert!(sup.len() < gm.len() && sup.iter().all(|j| gm.contains(j)));
    assert!(c.structure.d() <= 3, "{c:?}");
}
