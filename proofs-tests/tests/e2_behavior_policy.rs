//! **Erratum E2 — behavior policy** (paper §3.1 Theorem 1, App. B.1, where the policy is not
//! modelled). A behavior policy that reads a non-minimal latent g_j makes it observationally
//! dependent on future reward: whenever the action it drives reaches the reward (a_k → r, or
//! a_k → g_l with l ∈ g^min), sufficiency of S_t fails, with a witness through the action. Every
//! witness owes its openness to the policy (without policy edges the theorem holds): it runs
//! through an action, or — when actions are conditioned on — one of its colliders g_{l,s} is
//! read by the policy, so its child a_s ∈ Z opens it. The mutilated graph do(a) satisfies
//! corrected Theorem 1 on every structure.

use adacred_causal::ActionConditioning;
use adacred_causal::graph::Unrolled;
use adacred_causal::{Node, default_horizon, g_min_mask, theorem1, theorem1_do};
use adacred_proofs_tests::coverage::Coverage;
use adacred_proofs_tests::strategies::{Actions, MaskSpace, config, masks};
use proptest::prelude::*;
use proptest::test_runner::TestRunner;

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

#[test]
fn a_policy_reading_a_non_minimal_latent_breaks_sufficiency_and_do_a_repairs_it() {
    let cov = Coverage::new("E2");
    let mut runner = TestRunner::new(config(1000));
    let space = MaskSpace::default().actions(Actions::ReadsNonMinimal);
    runner
        .run(&masks(space), |s| {
            cov.case();
            let h = default_horizon(&s);
            let obs = theorem1(&s, h).map_err(fail)?;
            prop_assert!(!obs.assumption_holds);
            let gm = g_min_mask(&s);
            let action_matters =
                |k: usize| s.a_to_r(k) || (0..s.d()).any(|l| gm[l] && s.a_to_g(l, k));
            let forced = (0..s.m())
                .any(|k| action_matters(k) && (0..s.d()).any(|j| !gm[j] && s.policy(k, j)));
            if forced {
                cov.hit("forced");
                prop_assert!(!obs.sufficiency_holds(), "expected a violation:\n{obs}");
            }
            let u = Unrolled::new(&s, h).map_err(fail)?;
            for v in &obs.sufficiency_violations {
                u.check_active_path(&v.witness, &v.given).map_err(fail)?;
                // the policy edges are what opens it: the path runs through an action, or
                // (when actions are conditioned on) one of its colliders is an ancestor of Z
                // only through an action (g_{l,s} → … → a_s ∈ Z via a policy edge)
                let through_action = v.witness.iter().any(|w| matches!(w.node, Node::Action(_)));
                let non_actions: Vec<usize> = v
                    .given
                    .iter()
                    .filter(|w| !matches!(w.node, Node::Action(_)))
                    .map(|&w| u.index_of(w))
                    .collect::<Result<_, _>>()
                    .map_err(fail)?;
                let an = u.dag().ancestors(&non_actions);
                let opened_by_action = v.actions == ActionConditioning::All
                    && v.witness.windows(3).any(|w| {
                        let collider = u.has_edge(w[0], w[1]) && u.has_edge(w[2], w[1]);
                        collider && u.index_of(w[1]).is_ok_and(|i| !an[i])
                    });
                cov.hit_if("witness through an action", through_action);
                cov.hit_if(
                    "witness opened by a conditioned action only",
                    opened_by_action && !through_action,
                );
                cov.hit_if(
                    "violation with actions conditioned",
                    v.actions == ActionConditioning::All,
                );
                prop_assert!(
                    through_action || opened_by_action,
                    "witness neither through an action nor opened by one: {}",
                    v.witness_text
                );
                // under do(a) the same query is d-separated
                let ui = Unrolled::intervened(&s, h).map_err(fail)?;
                let r = ui.d_separated(&[v.x], &[v.y], &v.given).map_err(fail)?;
                prop_assert!(r.separated, "do(a) leaves {} open", v.witness_text);
            }
            cov.hit_if("sufficiency fails", !obs.sufficiency_holds());
            cov.hit_if("not forced and holds", !forced && obs.sufficiency_holds());
            let dor = theorem1_do(&s, h).map_err(fail)?;
            prop_assert!(dor.holds(), "do(a):\n{dor}");
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    // fractions: about half of the default seed's rates
    cov.require(&[
        ("forced", 0.1),
        ("sufficiency fails", 0.1),
        ("not forced and holds", 0.05),
        ("witness through an action", 0.1),
        ("witness opened by a conditioned action only", 0.01),
        ("violation with actions conditioned", 0.1),
    ]);
}

#[test]
fn do_a_satisfies_theorem1_for_every_policy() {
    let cov = Coverage::new("E2, do(a)");
    let mut runner = TestRunner::new(config(192));
    runner
        .run(
            &masks(MaskSpace::default().actions(Actions::ReadsAny)),
            |s| {
                cov.case();
                let h = default_horizon(&s);
                let rep = theorem1_do(&s, h).map_err(fail)?;
                prop_assert!(rep.holds(), "{rep}");
                // the observational graph of the same structure fails where the policy reads
                // outside g^min and its action matters: do(a) is what repairs it
                let obs = theorem1(&s, h).map_err(fail)?;
                cov.hit_if("observational graph fails", !obs.sufficiency_holds());
                cov.hit_if("policy reads outside g^min", !obs.assumption_holds);
                Ok(())
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[
        ("observational graph fails", 0.1),
        ("policy reads outside g^min", 0.2),
    ]);
}
