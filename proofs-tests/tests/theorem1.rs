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

/// The lag bound by brute force on an explicitly unrolled graph (written here from the masks,
/// sharing no code with the checker's 0-1 search over the template): for every node u of slice
/// 0, the first slice k ≥ 1 whose reward a forward search from u reaches; the bound is the
/// largest such k (0 if no node reaches a reward). A shortest lag visits each template node at
/// most once and each edge adds at most one slice, so d + m + 2 slices hold every shortest lag.
fn lag_bound_by_unrolling(s: &adacred_causal::Masks, policy: bool) -> usize {
    let (d, m) = (s.d(), s.m());
    let per = d + m + 1; // g_0..g_{d-1}, a_0..a_{m-1}, r
    let slices = d + m + 3;
    let idx = |v: usize, t: usize| t * per + v;
    // children of each unrolled node
    let mut children = vec![Vec::new(); per * slices];
    for t in 0..slices {
        for v in 0..d {
            if t + 1 < slices {
                for c in 0..d {
                    if s.g_to_g(c, v) {
                        children[idx(v, t)].push(idx(c, t + 1));
                    }
                }
                if s.g_to_r(v) {
                    children[idx(v, t)].push(idx(d + m, t + 1));
                }
            }
            if policy {
                for l in 0..m {
                    if s.policy(l, v) {
                        children[idx(v, t)].push(idx(d + l, t));
                    }
                }
            }
        }
        if t + 1 < slices {
            for k in 0..m {
                for c in 0..d {
                    if s.a_to_g(c, k) {
                        children[idx(d + k, t)].push(idx(c, t + 1));
                    }
                }
                if s.a_to_r(k) {
                    children[idx(d + k, t)].push(idx(d + m, t + 1));
                }
            }
            for c in 0..d {
                if s.r_to_g(c) {
                    children[idx(d + m, t)].push(idx(c, t + 1));
                }
            }
        }
    }
    let mut bound = 0;
    for u in 0..per {
        let mut seen = vec![false; per * slices];
        let mut stack = vec![idx(u, 0)];
        seen[idx(u, 0)] = true;
        while let Some(x) = stack.pop() {
            for &c in &children[x] {
                if !seen[c] {
                    seen[c] = true;
                    stack.push(c);
                }
            }
        }
        if let Some(k) = (1..slices).find(|&k| seen[idx(d + m, k)]) {
            bound = bound.max(k);
        }
    }
    bound
}

/// [`sufficiency_lag_bound`] equals the brute-force bound on the unrolled graph, with and
/// without the behavior policy's edges (`intervened` removes them), over structures with
/// actions, policies reading any latents, and r → g feedback. Counters: a policy that changes
/// the bound, actions that reach the reward, bounds above 1.
#[test]
fn the_lag_bound_is_the_longest_shortest_lag_of_the_unrolled_graph() {
    let cov = Coverage::new("theorem 1, lag bound");
    for space in [
        MaskSpace::default().actions(Actions::ReadsAny),
        MaskSpace::default()
            .actions(Actions::ReadsNonMinimal)
            .feedback(Feedback::IntoGMin),
    ] {
        let mut runner = TestRunner::new(config(300));
        runner
            .run(&masks(space), |s| {
                cov.case();
                let h = default_horizon(&s);
                let observed = sufficiency_lag_bound(&s, &Theorem1Config::new(h));
                let under_do = sufficiency_lag_bound(&s, &Theorem1Config::new(h).intervened());
                prop_assert_eq!(observed, lag_bound_by_unrolling(&s, s.has_policy()));
                prop_assert_eq!(under_do, lag_bound_by_unrolling(&s, false));
                cov.hit_if("the policy changes the bound", observed != under_do);
                cov.hit_if("an action reaches r", (0..s.m()).any(|k| s.a_to_r(k)));
                cov.hit_if("bound > 1", observed > 1);
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{e}"));
    }
    cov.require(&[
        ("the policy changes the bound", 0.02),
        ("an action reaches r", 0.2),
        ("bound > 1", 0.2),
    ]);
}
