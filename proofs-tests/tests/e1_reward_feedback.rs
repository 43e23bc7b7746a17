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
//! The witness claim is checked for **every simple active path**, not only the breadth-first
//! witness the checker returns: on small windows every active path is enumerated by an own
//! search (`adacred_proofs_tests::exact`, sharing no code with the crate's d-separation), and
//! the set of queries with some active path must equal the report's violations.
//!
//! *Why (proof sketch, checked below).* ⇐: extend the open path at r_t by
//! r_t → g_{l,t+1} → … → r_{t+k} along a directed path of g^min latents after slice t (none is
//! conditioned on). ⇒: corrected Theorem 1 gives g_{j,t} ⟂ r_{t+k} | g^min_t ∪ {r_t}; if also
//! g_{j,t} ⟂ r_t | g^min_t, contraction would give g_{j,t} ⟂ r_{t+k} | g^min_t. So an open path
//! given g^min_t is blocked by adding r_t, i.e. r_t is a non-collider on it; the step after r_t
//! must go forward into g^min (its only other children are non-minimal latents, which never
//! reach a reward).

use adacred_causal::graph::Unrolled;
use adacred_causal::{ActionConditioning, Theorem1Config, theorem1_with};
use adacred_causal::{
    Node, Var, default_horizon, g_min, g_min_mask, paper_form_theorem1, theorem1,
};
use adacred_proofs_tests::coverage::Coverage;
use adacred_proofs_tests::exact::WindowGraph;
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

fn no_feedback_into_g_min(space: MaskSpace, cov: &Coverage) {
    let mut runner = TestRunner::new(config(192));
    runner
        .run(&masks(space), |s| {
            cov.case();
            let h = default_horizon(&s);
            let paper = paper_form_theorem1(&s, h).map_err(fail)?;
            if !feedback_into_g_min(&s) {
                cov.hit("no feedback into g^min");
                let gm = g_min_mask(&s);
                cov.hit_if(
                    "feedback into a non-minimal latent only",
                    (0..s.d()).any(|i| s.r_to_g(i) && !gm[i]),
                );
                cov.hit_if("non-minimal latent present", gm.iter().any(|&b| !b));
                prop_assert!(paper.holds(), "paper form fails without feedback:\n{paper}");
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn paper_form_never_fails_without_feedback_into_g_min() {
    // r→g edges into non-minimal latents are allowed (Feedback::Any); none at all (Without)
    let cov = Coverage::new("E1, paper form without feedback into g^min");
    no_feedback_into_g_min(MaskSpace::default(), &cov);
    no_feedback_into_g_min(MaskSpace::default().feedback(Feedback::Without), &cov);
    no_feedback_into_g_min(MaskSpace::default().actions(Actions::ReadsGMin), &cov);
    cov.require(&[
        ("no feedback into g^min", 0.4),
        ("feedback into a non-minimal latent only", 0.02),
        ("non-minimal latent present", 0.2),
    ]);
}

fn lemma(space: MaskSpace, cases: u32, cov: &Coverage) {
    let mut runner = TestRunner::new(config(cases));
    runner
        .run(&masks(space), |s| {
            cov.case();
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
            cov.hit(if paper.holds() {
                "paper form holds"
            } else {
                "paper form fails"
            });
            cov.add(
                "witnesses checked",
                paper.sufficiency_violations.len() as u64,
            );
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn lemma_paper_form_fails_iff_a_non_minimal_latent_reaches_r_t() {
    let space = MaskSpace::default().feedback(Feedback::IntoGMin);
    let cov = Coverage::new("E1 lemma");
    lemma(space.clone(), 1000, &cov);
    lemma(space.actions(Actions::ReadsGMin), 1000, &cov);
    // both sides of the equivalence were exercised
    cov.require(&[
        ("paper form holds", 0.1),
        ("paper form fails", 0.1),
        ("witnesses checked", 0.5),
    ]);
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

/// Largest number of path prefixes one enumeration may explore (the windows below need a few
/// thousand at most; exceeding it fails the case rather than skipping it).
const PATH_BUDGET: usize = 2_000_000;

#[test]
fn every_active_path_runs_through_r_t_into_g_min() {
    let cov = Coverage::new("E1, every active path");
    // short windows (the lemma holds at every horizon; enumerating all simple paths is
    // exponential in the window): d ≤ 3 over slices 0..=5 at t = 2, d = 2 over 0..=8 at t = 4
    for (d, h, t, actions) in [
        (2..=3, 5usize, 2usize, Actions::Exogenous),
        (2..=3, 5, 2, Actions::ReadsGMin),
        (2..=2, 8, 4, Actions::Exogenous),
        (2..=2, 8, 4, Actions::ReadsGMin),
    ] {
        let space = MaskSpace::default()
            .d(d)
            .m(0..=1)
            .feedback(Feedback::IntoGMin)
            .actions(actions);
        let mut runner = TestRunner::new(config(128));
        runner
            .run(&masks(space), |s| {
                cov.case();
                let paper =
                    theorem1_with(&s, &Theorem1Config::new(h).at(t).paper_form()).map_err(fail)?;
                let g = WindowGraph::new(&s, h, true);
                let gmm = g_min_mask(&s);
                let ti = t as i64;
                let z = g.indices(&paper.conditioning);
                let r_t = g.indices(&[Var::r(ti)])[0];
                for j in (0..s.d()).filter(|&j| !gmm[j]) {
                    for k in 1..=h - t {
                        let x = g.indices(&[Var::g(j, ti)])[0];
                        let y = g.indices(&[Var::r(ti + k as i64)])[0];
                        let paths = g
                            .active_paths(x, y, &z, PATH_BUDGET)
                            .map_err(|_| fail("path enumeration over budget"))?;
                        let reported = paper.sufficiency_violations.iter().any(|v| {
                            v.latent == j && v.k == k && v.actions == ActionConditioning::None
                        });
                        prop_assert_eq!(
                            reported,
                            !paths.is_empty(),
                            "g{}@{} vs r@{}: report vs enumeration",
                            j,
                            t,
                            t + k
                        );
                        cov.add("paths", paths.len() as u64);
                        cov.hit_if("queries with several paths", paths.len() > 1);
                        for p in &paths {
                            g.is_active_path(p, &z).map_err(fail)?;
                            cov.hit_if("paths longer than 5 nodes", p.len() > 5);
                            let through = p.windows(2).any(|e| {
                                let (a, b) = (e[0], e[1]);
                                let into_g_min = |r: usize, l: usize| {
                                    r == r_t
                                        && g.has_edge(r, l)
                                        && matches!(g.var(l).node, Node::Latent(i) if gmm[i])
                                };
                                into_g_min(a, b) || into_g_min(b, a)
                            });
                            let text: Vec<String> =
                                p.iter().map(|&v| g.var(v).to_string()).collect();
                            prop_assert!(
                                through,
                                "active path avoids r_t → g^min: {}",
                                text.join(" – ")
                            );
                        }
                    }
                }
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{e}"));
    }
    cov.require(&[
        ("paths", 1.0),
        ("queries with several paths", 0.1),
        ("paths longer than 5 nodes", 0.2),
    ]);
}
