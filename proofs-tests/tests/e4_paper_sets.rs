//! **Erratum E4 — Theorem 2's conditioning sets as printed** (App. B.2:
//! "c^{g→g}_{i,j} = 1 ⟺ g_{i,t} ⟂̸ g_{j,t-1} | g_{\{i},t-1}, a_{t-1}"). With the index typos
//! fixed (condition on g_{t-1} \ {g_{j,t-1}} and a_{t-1}) but r_{t-1} omitted, and the
//! d-separation oracle:
//! - no true edge is lost, and spurious edges appear only into latents g_i with c_rg[i] = 1
//!   (never into r, never on structures without r → g edges);
//! - on the pattern c_rg[i] = 1, c_gr[j] = 1, self-loop on j, no j → i, the spurious edge
//!   j → i always appears (path g_{j,t-1} ← g_{j,t-2} → r_{t-1} → g_{i,t});
//! - the shrunk counterexample of "the paper's sets are exact" is printed with its witness.

use adacred_causal::recover::{Conditioning, FullCiParams, full_ci};
use adacred_causal::{Correction, DsepOracle, Masks, Var};
use adacred_proofs_tests::strategies::{
    Actions, Feedback, MaskSpace, Structure, config, describe, masks,
};
use proptest::prelude::*;
use proptest::test_runner::{TestError, TestRunner};

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

fn paper_params() -> FullCiParams {
    FullCiParams {
        conditioning: Conditioning::PaperForm,
        correction: Correction::None,
        ..Default::default()
    }
}

/// (child i, parent j) of every g→g edge the paper form adds; errors if it loses one or adds
/// one elsewhere.
fn spurious(s: &Masks) -> Result<Vec<(usize, usize)>, TestCaseError> {
    let oracle = DsepOracle::new(s).map_err(fail)?;
    let est = full_ci(&oracle, s.d(), s.m(), &paper_params())
        .map_err(fail)?
        .masks;
    let (d, m) = (s.d(), s.m());
    let mut out = Vec::new();
    for i in 0..d {
        for j in 0..d {
            prop_assert!(!s.g_to_g(i, j) || est.g_to_g(i, j), "lost g{j} → g{i}");
            if est.g_to_g(i, j) && !s.g_to_g(i, j) {
                out.push((i, j));
            }
        }
        for k in 0..m {
            prop_assert!(!s.a_to_g(i, k) || est.a_to_g(i, k), "lost a{k} → g{i}");
            prop_assert!(
                s.a_to_g(i, k) == est.a_to_g(i, k) || s.r_to_g(i),
                "spurious a{k} → g{i} without c_rg[{i}]"
            );
        }
        prop_assert_eq!(est.g_to_r(i), s.g_to_r(i), "g{} → r", i);
    }
    for k in 0..m {
        prop_assert_eq!(est.a_to_r(k), s.a_to_r(k), "a{} → r", k);
    }
    Ok(out)
}

#[test]
fn spurious_edges_enter_only_latents_with_reward_feedback() {
    for space in [
        MaskSpace::default(),
        MaskSpace::default().feedback(Feedback::Without),
        MaskSpace::default().actions(Actions::ReadsAny),
    ] {
        let without = space.feedback == Feedback::Without;
        let mut runner = TestRunner::new(config(128));
        runner
            .run(&masks(space), |s| {
                for (i, j) in spurious(&s)? {
                    prop_assert!(s.r_to_g(i), "spurious g{j} → g{i} with c_rg[{i}] = 0");
                    prop_assert!(!without);
                }
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn the_simple_pattern_always_produces_the_spurious_edge() {
    // any structure with d ≥ 2, then force c_rg[i] = 1, c_gr[j] = 1, j → j, no j → i
    let strat = (masks(MaskSpace::default().d(2..=8)), any::<(u8, u8)>());
    let mut runner = TestRunner::new(config(128));
    runner
        .run(&strat, |(s, (a, b))| {
            let d = s.d();
            let i = a as usize % d;
            let j = (i + 1 + b as usize % (d - 1)) % d;
            let mut m: Masks = s.0.clone();
            m.set_r_to_g(i, true).map_err(fail)?;
            m.set_g_to_r(j, true).map_err(fail)?;
            m.set_g_to_g(j, j, true).map_err(fail)?;
            m.set_g_to_g(i, j, false).map_err(fail)?;
            let sp = spurious(&m)?;
            prop_assert!(
                sp.contains(&(i, j)),
                "{}: no spurious g{j} → g{i}",
                describe(&m)
            );
            // the witness of the printed path is open given the paper's set
            let oracle = DsepOracle::new(&m).map_err(fail)?;
            let given: Vec<Var> = (0..d)
                .filter(|&l| l != j)
                .map(|l| Var::g(l, -1))
                .chain((0..m.m()).map(|k| Var::a(k, -1)))
                .collect();
            let path = [Var::g(j, -1), Var::g(j, -2), Var::r(-1), Var::g(i, 0)];
            let abs: Vec<Var> = path.iter().map(|v| v.shifted(oracle.offset())).collect();
            let g_abs: Vec<Var> = given.iter().map(|v| v.shifted(oracle.offset())).collect();
            oracle
                .graph()
                .check_active_path(&abs, &g_abs)
                .map_err(fail)?;
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn shrunk_witness_of_the_paper_sets() {
    let mut runner = TestRunner::new(config(64));
    let space = MaskSpace::default().m(0..=0).without_observations();
    let result = runner.run(&masks(space), |s: Structure| {
        prop_assert!(spurious(&s)?.is_empty());
        Ok(())
    });
    let s = match result {
        Err(TestError::Fail(_, s)) => s,
        other => panic!("expected a spurious edge: {other:?}"),
    };
    let (i, j) = spurious(&s).unwrap()[0];
    let oracle = DsepOracle::new(&s).unwrap();
    let given: Vec<Var> = (0..s.d())
        .filter(|&l| l != j)
        .map(|l| Var::g(l, -1))
        .collect();
    let w = oracle
        .query(&[Var::g(j, -1)], &[Var::g(i, 0)], &given)
        .unwrap()
        .witness
        .expect("d-connected");
    let text: Vec<String> = w.iter().map(Var::to_string).collect();
    let given_text: Vec<String> = given.iter().map(Var::to_string).collect();
    let abs: Vec<Var> = w.iter().map(|v| v.shifted(oracle.offset())).collect();
    println!(
        "E4 shrunk: {} — spurious g{j} → g{i}; witness {} (lagged: {}) given {{{}}}",
        describe(&s),
        oracle.graph().format_path(&abs),
        text.join(", "),
        given_text.join(", ")
    );
    assert!(s.d() <= 2 && s.n_edges() <= 3, "{s:?}");
    assert!(s.r_to_g(i) && w.contains(&Var::r(-1)));
}
