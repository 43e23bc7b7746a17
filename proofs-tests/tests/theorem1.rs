//! **Corrected Theorem 1** (paper §3.1 Theorem 1 / App. B.1; docs/THEORY.md), over generated
//! structures, on the DBN unrolled over a horizon H:
//!
//! S_t = g^min_t ∪ {r_t if some r→g edge enters g^min}. If actions are exogenous, or the
//! behavior policy reads only g^min (so only S_t), then
//! - *sufficiency*: every j ∉ g^min has g_{j,t} ⟂_d r_{t+k} | S_t and
//!   | S_t ∪ {a_t, …, a_{t+k-1}}, for k = 1..=H-t;
//! - *necessity*: every i ∈ g^min has some k ≥ 1 with g_{i,t} not ⟂_d r_{t+k} | S_t \ {g_{i,t}},
//!   and the witness is an active path by the definition (checked independently).
//!
//! The statement is checked at the default horizon H = 4(d + 1), t = H/2 (2(d + 1) past and
//! future slices); the entry-by-entry check against an oracle that shares no code with the
//! checker is `population_dsep.rs`. Here, in addition:
//! - **horizon invariance**: the report at (H, t) equals the report at (2H, t) on every lag
//!   k ≤ H − t (the future bound of the checker's module docs), and the verdicts — which
//!   (latent, lag, action variant) queries are violated, every necessity lag — are the same at
//!   (H + s, t + s) for s = 1, 3 and at (2H, H): the default past of 2(d + 1) slices already
//!   finds every violation a longer past finds (in the paper's form, where violations exist);
//! - **short horizons**: at a generated H ∈ [max(2, 2·depth), 4(d + 1)] every violation of the
//!   paper's form is one of the default horizon's (a shorter past only removes paths).
//!
//! Coverage counters (asserted): non-minimal latents, r_t ∈ S_t, policy edges, actions,
//! necessity lags k > 1, paper-form violations, short horizons.

use adacred_causal::graph::Unrolled;
use adacred_causal::{
    ActionConditioning, Node, Theorem1Config, Theorem1Report, default_horizon, g_min_mask,
    sufficiency_lag_bound, theorem1, theorem1_with,
};
use adacred_proofs_tests::coverage::Coverage;
use adacred_proofs_tests::strategies::{
    Actions, Feedback, MaskSpace, Structure, config, masks, masks_and_horizon,
};
use proptest::prelude::*;
use proptest::test_runner::TestRunner;

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

fn check(space: MaskSpace, cases: u32, cov: &Coverage) {
    let mut runner = TestRunner::new(config(cases));
    runner
        .run(&masks(space), |s| {
            cov.case();
            let h = default_horizon(&s);
            let rep = theorem1(&s, h).map_err(fail)?;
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
            cov.hit_if("non-minimal latent present", gm.iter().any(|&b| !b));
            cov.hit_if("r_t in S_t", expect_r);
            cov.hit_if("actions", s.m() > 0);
            cov.hit_if("policy edges", !rep.policy_reads.is_empty());
            // the queries were asked: (non-minimal latents) × lags × variants
            let nonmin = gm.iter().filter(|&&b| !b).count();
            let variants = if s.m() == 0 { 1 } else { 2 };
            prop_assert_eq!(rep.sufficiency_tests, nonmin * (h - rep.t) * variants);
            // every necessity witness is an active path from g_{i,t} to a future reward
            let u = Unrolled::new(&s, h).map_err(fail)?;
            for c in &rep.necessity {
                let w = c.witness.as_ref().expect("necessity holds");
                u.check_active_path(w, &c.given)
                    .map_err(|e| fail(format!("g{}: {e}", c.latent)))?;
                prop_assert_eq!(w[0], adacred_causal::Var::g(c.latent, t));
                let last = *w.last().expect("non-empty");
                prop_assert!(last.node == Node::Reward && last.time == t + c.k.unwrap() as i64);
                cov.hit_if("necessity k > 1", c.k.unwrap() > 1);
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn sufficiency_and_necessity_with_exogenous_actions() {
    let cov = Coverage::new("theorem 1, exogenous");
    check(MaskSpace::default(), 700, &cov);
    check(MaskSpace::default().feedback(Feedback::IntoGMin), 300, &cov);
    // fractions: about half of the default seed's rates
    cov.require(&[
        ("non-minimal latent present", 0.25),
        ("r_t in S_t", 0.25),
        ("actions", 0.3),
        ("necessity k > 1", 0.2),
    ]);
}

#[test]
fn sufficiency_and_necessity_when_the_policy_reads_only_s_t() {
    let cov = Coverage::new("theorem 1, policy reads g^min");
    check(MaskSpace::default().actions(Actions::ReadsGMin), 700, &cov);
    check(
        MaskSpace::default()
            .actions(Actions::ReadsGMin)
            .feedback(Feedback::IntoGMin),
        300,
        &cov,
    );
    cov.require(&[
        ("non-minimal latent present", 0.25),
        ("r_t in S_t", 0.25),
        ("policy edges", 0.25),
        ("necessity k > 1", 0.2),
    ]);
}

/// The verdicts of a report: the violated (latent, lag, variant) queries and the necessity lags.
type Verdicts = (Vec<(usize, usize, ActionConditioning)>, Vec<Option<usize>>);

fn verdicts(rep: &Theorem1Report, kmax: usize) -> Verdicts {
    (
        rep.sufficiency_violations
            .iter()
            .filter(|v| v.k <= kmax)
            .map(|v| (v.latent, v.k, v.actions))
            .collect(),
        rep.necessity.iter().map(|c| c.k).collect(),
    )
}

fn invariance(s: &Structure, paper: bool, cov: &Coverage) -> Result<(), TestCaseError> {
    let h = default_horizon(s);
    let t = h / 2;
    let cfg = |h: usize, t: usize| {
        let c = Theorem1Config::new(h).at(t);
        if paper { c.paper_form() } else { c }
    };
    let base = theorem1_with(s, &cfg(h, t)).map_err(fail)?;
    // the default future decides the verdict without actions (H − t ≥ the lag bound)
    prop_assert!(h - t >= sufficiency_lag_bound(s, &cfg(h, t)));
    // future: same t, twice the horizon — identical on every lag ≤ H − t, witnesses included
    let long = theorem1_with(s, &cfg(2 * h, t)).map_err(fail)?;
    prop_assert_eq!(&base.necessity, &long.necessity);
    let within: Vec<_> = long
        .sufficiency_violations
        .iter()
        .filter(|v| v.k <= h - t)
        .cloned()
        .collect();
    prop_assert_eq!(&base.sufficiency_violations, &within);
    prop_assert_eq!(base.sufficiency_holds(), long.sufficiency_holds());
    // past: t shifted (one and three more past slices) and both doubled (t = H of 2H)
    let want = verdicts(&base, h - t);
    for (hh, tt) in [(h + 1, t + 1), (h + 3, t + 3), (2 * h, h)] {
        let other = theorem1_with(s, &cfg(hh, tt)).map_err(fail)?;
        prop_assert_eq!(
            &verdicts(&other, h - t),
            &want,
            "(H, t) = ({}, {}) vs ({}, {})\n{}",
            hh,
            tt,
            h,
            t,
            other
        );
        let u = Unrolled::new(s, hh).map_err(fail)?;
        for v in &other.sufficiency_violations {
            u.check_active_path(&v.witness, &v.given).map_err(fail)?;
        }
    }
    cov.hit_if("violations compared", !base.sufficiency_holds());
    cov.hit_if(
        "violations beyond H - t in 2H",
        long.sufficiency_violations.len() > within.len(),
    );
    Ok(())
}

#[test]
fn the_report_is_invariant_under_doubling_the_horizon_and_shifting_t() {
    let cov = Coverage::new("theorem 1, horizon invariance");
    for (space, cases) in [
        (MaskSpace::default(), 96),
        (MaskSpace::default().feedback(Feedback::IntoGMin), 96),
        (MaskSpace::default().actions(Actions::ReadsAny), 64),
    ] {
        let mut runner = TestRunner::new(config(cases));
        runner
            .run(&masks(space), |s| {
                cov.case();
                invariance(&s, false, &cov)?;
                invariance(&s, true, &cov)?;
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{e}"));
    }
    cov.require(&[
        ("violations compared", 0.15),
        ("violations beyond H - t in 2H", 0.1),
    ]);
}

#[test]
fn a_short_horizon_only_loses_violations() {
    let cov = Coverage::new("theorem 1, short horizons");
    let space = MaskSpace::default().feedback(Feedback::IntoGMin);
    let mut runner = TestRunner::new(config(256));
    runner
        .run(&masks_and_horizon(space), |(s, h)| {
            cov.case();
            let full = default_horizon(&s);
            cov.hit_if("shorter than the default", h < full);
            let short = theorem1_with(&s, &Theorem1Config::new(h).paper_form()).map_err(fail)?;
            let long = theorem1_with(&s, &Theorem1Config::new(full).paper_form()).map_err(fail)?;
            let kmax = h - short.t;
            let (sv, _) = verdicts(&short, kmax);
            let (lv, _) = verdicts(&long, kmax);
            for v in &sv {
                prop_assert!(lv.contains(v), "{v:?} at H = {h} but not at H = {full}");
            }
            cov.hit_if("violations at the short horizon", !sv.is_empty());
            cov.hit_if("fewer violations at the short horizon", sv.len() < lv.len());
            // and the corrected form holds at every generated horizon
            prop_assert!(theorem1(&s, h).map_err(fail)?.holds());
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    // a short past rarely loses a violation (1 of the default seed's 256 cases): at least one
    // case shows the inclusion is strict
    cov.require(&[
        ("shorter than the default", 0.5),
        ("violations at the short horizon", 0.15),
        ("fewer violations at the short horizon", 0.0),
    ]);
}
