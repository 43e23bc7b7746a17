//! **Erratum E1 — reward feedback** (paper §3.1 Theorem 1, App. B.1: "g_{i,t} ⟂ r_{t+k} |
//! g^min_t, R_{t+1}"). Conditioning on g^min_t alone (the paper's form) fails only on
//! structures where some r → g edge enters g^min, and then exactly when the lemma's condition
//! holds:
//!
//! **Lemma.** On a structure with an r → g edge into g^min (exogenous actions, or a policy
//! reading only g^min), the paper's form fails ⟺ some non-minimal g_{j,t} is d-connected to
//! r_t given g^min_t; and every open path runs through r_t → g_{l,t+1} with c_rg[l] = 1,
//! l ∈ g^min.
//!
//! *Why (proof sketch, checked below).* ⇐: extend the open path at r_t by
//! r_t → g_{l,t+1} → … → r_{t+k} along a directed path of g^min latents after slice t (none is
//! conditioned on). ⇒: corrected Theorem 1 gives g_{j,t} ⟂ r_{t+k} | g^min_t ∪ {r_t}; if also
//! g_{j,t} ⟂ r_t | g^min_t, contraction would give g_{j,t} ⟂ r_{t+k} | g^min_t. So an open path
//! given g^min_t is blocked by adding r_t, i.e. r_t is a non-collider on it; the step after r_t
//! must go forward into g^min (its only other children are non-minimal latents, which never
//! reach a reward).

use std::sync::atomic::{AtomicUsize, Ordering};

use adacred_causal::graph::Unrolled;
use adacred_causal::{
    Node, Var, default_horizon, g_min, g_min_mask, paper_form_theorem1, theorem1,
};
use adacred_proofs_tests::strategies::{
    Actions, Feedback, MaskSpace, Structure, config, describe, masks,
};
use proptest::prelude::*;
use proptest::test_runner::{TestError, TestRunner};

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

fn feedback_into_g_min(s: &Structure) -> bool {
    let gm = g_min_mask(s);
    (0..s.d()).any(|i| s.r_to_g(i) && gm[i])
}

fn no_feedback_into_g_min(space: MaskSpace) {
    let mut runner = TestRunner::new(config(192));
    runner
        .run(&masks(space), |s| {
            let h = default_horizon(&s);
            let paper = paper_form_theorem1(&s, h).map_err(fail)?;
            if !feedback_into_g_min(&s) {
                prop_assert!(paper.holds(), "paper form fails without feedback:\n{paper}");
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn paper_form_never_fails_without_feedback_into_g_min() {
    // r→g edges into non-minimal latents are allowed (Feedback::Any); none at all (Without)
    no_feedback_into_g_min(MaskSpace::default());
    no_feedback_into_g_min(MaskSpace::default().feedback(Feedback::Without));
    no_feedback_into_g_min(MaskSpace::default().actions(Actions::ReadsGMin));
}

static HOLDS: AtomicUsize = AtomicUsize::new(0);
static FAILS: AtomicUsize = AtomicUsize::new(0);

fn lemma(space: MaskSpace, cases: u32) {
    let mut runner = TestRunner::new(config(cases));
    runner
        .run(&masks(space), |s| {
            let h = default_horizon(&s);
            let paper = paper_form_theorem1(&s, h).map_err(fail)?;
            let t = paper.t as i64;
            let gm = g_min(&s);
            let gmm = g_min_mask(&s);
            let given: Vec<Var> = gm.iter().map(|&i| Var::g(i, t)).collect();
            let u = Unrolled::new(&s, h).map_err(fail)?;
            let mut reaches_r_t = false;
            for j in (0..s.d()).filter(|&j| !gmm[j]) {
                let r = u
                    .d_separated(&[Var::g(j, t)], &[Var::r(t)], &given)
                    .map_err(fail)?;
                reaches_r_t |= !r.separated;
            }
            prop_assert_eq!(
                !paper.holds(),
                reaches_r_t,
                "lemma: paper form fails = {}, some non-minimal latent reaches r_t = {}\n{}",
                !paper.holds(),
                reaches_r_t,
                paper
            );
            prop_assert!(paper.necessity_holds());
            // every witness runs through r_t → g_{l,t+1}, c_rg[l] = 1, l ∈ g^min
            for v in &paper.sufficiency_violations {
                u.check_active_path(&v.witness, &v.given).map_err(fail)?;
                let through = v.witness.windows(2).any(|w| {
                    w[0] == Var::r(t)
                        && w[1].time == t + 1
                        && matches!(w[1].node, Node::Latent(l) if s.r_to_g(l) && gmm[l])
                });
                prop_assert!(
                    through,
                    "witness avoids r_t → g^min_t+1: {}",
                    v.witness_text
                );
            }
            // and adding r_t (corrected S_t) repairs every case
            let fixed = theorem1(&s, h).map_err(fail)?;
            prop_assert!(fixed.holds(), "{fixed}");
            if paper.holds() {
                HOLDS.fetch_add(1, Ordering::Relaxed);
            } else {
                FAILS.fetch_add(1, Ordering::Relaxed);
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn lemma_paper_form_fails_iff_a_non_minimal_latent_reaches_r_t() {
    let space = MaskSpace::default().feedback(Feedback::IntoGMin);
    lemma(space.clone(), 1000);
    lemma(space.actions(Actions::ReadsGMin), 1000);
    let (h, f) = (HOLDS.load(Ordering::Relaxed), FAILS.load(Ordering::Relaxed));
    println!("E1 lemma held on every case: paper form held on {h}, failed on {f}");
    // both sides of the equivalence were exercised
    assert!(h > 0 && f > 0, "holds {h}, fails {f}");
}

#[test]
fn shrunk_counterexample_is_the_two_latent_case() {
    // Search: "the paper's form holds" over structures with feedback into g^min; proptest
    // shrinks the first failure to a minimal one.
    let mut runner = TestRunner::new(config(64));
    let space = MaskSpace::default()
        .feedback(Feedback::IntoGMin)
        .m(0..=0)
        .without_observations();
    let result = runner.run(&masks(space), |s| {
        let rep = paper_form_theorem1(&s, default_horizon(&s)).map_err(fail)?;
        prop_assert!(rep.holds());
        Ok(())
    });
    let s = match result {
        Err(TestError::Fail(_, s)) => s,
        other => panic!("the paper's form should fail on some structure: {other:?}"),
    };
    let h = default_horizon(&s);
    let rep = paper_form_theorem1(&s, h).unwrap();
    let v = &rep.sufficiency_violations[0];
    println!("E1 shrunk counterexample: {}\n{rep}", describe(&s));
    // docs/THEORY.md: d = 2, three edges (g0→r, r→g0, g0→g1 up to relabelling)
    assert_eq!(s.d(), 2, "{s:?}");
    assert_eq!(s.n_edges(), 3, "{s:?}");
    Unrolled::new(&s, h)
        .unwrap()
        .check_active_path(&v.witness, &v.given)
        .unwrap();
    assert_eq!(v.witness.len(), 5, "{}", v.witness_text);
    assert!(v.witness.contains(&Var::r(rep.t as i64)));
}
