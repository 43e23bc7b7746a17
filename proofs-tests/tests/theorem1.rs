//! **Corrected Theorem 1** (paper §3.1 Theorem 1 / App. B.1; docs/THEORY.md), over generated
//! structures, on the DBN unrolled over a generated horizon:
//!
//! S_t = g^min_t ∪ {r_t if some r→g edge enters g^min}. If actions are exogenous, or the
//! behavior policy reads only g^min (so only S_t), then
//! - *sufficiency*: every j ∉ g^min has g_{j,t} ⟂_d r_{t+k} | S_t and
//!   | S_t ∪ {a_t, …, a_{t+k-1}}, for k = 1..=H-t;
//! - *necessity*: every i ∈ g^min has some k ≥ 1 with g_{i,t} not ⟂_d r_{t+k} | S_t \ {g_{i,t}},
//!   and the witness is an active path by the definition (checked independently).

use adacred_causal::graph::Unrolled;
use adacred_causal::{Node, g_min_mask, theorem1};
use adacred_proofs_tests::strategies::{Actions, MaskSpace, config, masks_and_horizon};
use proptest::prelude::*;

fn check(space: MaskSpace, cases: u32) {
    let mut runner = proptest::test_runner::TestRunner::new(config(cases));
    runner
        .run(&masks_and_horizon(space), |(s, h)| {
            let rep = theorem1(&s, h).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert!(rep.assumption_holds, "generated policy reads outside g^min");
            prop_assert!(rep.sufficiency_holds(), "sufficiency fails:\n{rep}");
            prop_assert!(rep.necessity_holds(), "necessity fails:\n{rep}");
            // S_t is exactly g^min_t plus r_t under feedback into g^min
            let gm = g_min_mask(&s);
            let t = rep.t as i64;
            let expect_r = (0..s.d()).any(|i| s.r_to_g(i) && gm[i]);
            prop_assert_eq!(
                rep.conditioning.iter().any(|v| v.node == Node::Reward),
                expect_r
            );
            prop_assert!(rep.conditioning.iter().all(|v| v.time == t));
            // every necessity witness is an active path from g_{i,t} to a future reward
            let u = Unrolled::new(&s, h).map_err(|e| TestCaseError::fail(e.to_string()))?;
            for c in &rep.necessity {
                let w = c.witness.as_ref().expect("necessity holds");
                u.check_active_path(w, &c.given)
                    .map_err(|e| TestCaseError::fail(format!("g{}: {e}", c.latent)))?;
                prop_assert_eq!(w[0], adacred_causal::Var::g(c.latent, t));
                let last = *w.last().expect("non-empty");
                prop_assert!(last.node == Node::Reward && last.time > t);
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn sufficiency_and_necessity_with_exogenous_actions() {
    check(MaskSpace::default(), 1000);
}

#[test]
fn sufficiency_and_necessity_when_the_policy_reads_only_s_t() {
    check(MaskSpace::default().actions(Actions::ReadsGMin), 1000);
}
