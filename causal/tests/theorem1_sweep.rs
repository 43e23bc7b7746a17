//! The sweep-based Theorem 1 check (one reachability sweep per source set, reverse sweeps for
//! necessity, node limits above the last slice a query needs) returns exactly the report of the
//! per-query check it replaced — verdicts, lags, conditioning sets and witness paths — on
//! random structures with and without behavior policies, in both forms, under do(a), at
//! several horizons and times t. The reference below is that per-query check, written against
//! the public single-query API ([`Unrolled::d_separated`]).

mod common;

use adacred_causal::graph::Unrolled;
use adacred_causal::{
    ActionConditioning, DsepResult, Form, Masks, NecessityCheck, SufficiencyViolation,
    Theorem1Config, Theorem1Report, Var, g_min, g_min_mask, reward_path_depth, sufficient_set,
    theorem1_with,
};
use common::{random_masks, rng};
use rand::RngExt;

/// The per-query check: one Bayes-ball query per (latent, lag, action variant).
fn reference(masks: &Masks, cfg: &Theorem1Config) -> Theorem1Report {
    let h = cfg.horizon;
    let t = cfg.t.unwrap_or(h / 2);
    let u = if cfg.intervened {
        Unrolled::intervened(masks, h).unwrap()
    } else {
        Unrolled::new(masks, h).unwrap()
    };
    let ti = t as i64;
    let gm = g_min(masks);
    let gm_mask = g_min_mask(masks);
    let ss = sufficient_set(masks);
    let mut cond: Vec<Var> = gm.iter().map(|&i| Var::g(i, ti)).collect();
    if cfg.form == Form::Corrected && ss.reward {
        cond.push(Var::r(ti));
    }
    let policy_reads: Vec<usize> = if cfg.intervened || !masks.has_policy() {
        Vec::new()
    } else {
        (0..masks.d())
            .filter(|&j| (0..masks.m()).any(|k| masks.policy(k, j)))
            .collect()
    };
    let assumption_holds = policy_reads.iter().all(|&j| gm_mask[j]);
    let kmax = h - t;
    let mut tests = 0;
    let mut violations = Vec::new();
    for j in (0..masks.d()).filter(|&j| !gm_mask[j]) {
        let x = Var::g(j, ti);
        for k in 1..=kmax {
            let y = Var::r(ti + k as i64);
            let variants: &[ActionConditioning] = if masks.m() == 0 {
                &[ActionConditioning::None]
            } else {
                &[ActionConditioning::None, ActionConditioning::All]
            };
            for &actions in variants {
                let mut given = cond.clone();
                if actions == ActionConditioning::All {
                    for s in ti..ti + k as i64 {
                        given.extend((0..masks.m()).map(|l| Var::a(l, s)));
                    }
                }
                tests += 1;
                if let DsepResult {
                    separated: false,
                    witness: Some(w),
                } = u.d_separated(&[x], &[y], &given).unwrap()
                {
                    violations.push(SufficiencyViolation {
                        latent: j,
                        k,
                        actions,
                        x,
                        y,
                        witness_text: u.format_path(&w),
                        witness: w,
                        given,
                    });
                }
            }
        }
    }
    let mut necessity = Vec::new();
    for &i in &gm {
        let x = Var::g(i, ti);
        let given: Vec<Var> = cond.iter().copied().filter(|&v| v != x).collect();
        let mut check = NecessityCheck {
            latent: i,
            given,
            k: None,
            witness: None,
            witness_text: None,
        };
        for k in 1..=kmax {
            let r = u
                .d_separated(&[x], &[Var::r(ti + k as i64)], &check.given)
                .unwrap();
            if let Some(w) = r.witness {
                check.k = Some(k);
                check.witness_text = Some(u.format_path(&w));
                check.witness = Some(w);
                break;
            }
        }
        necessity.push(check);
    }
    Theorem1Report {
        form: cfg.form,
        intervened: cfg.intervened,
        horizon: h,
        t,
        g_min: gm,
        sufficient_set: ss,
        conditioning: cond,
        policy_reads,
        assumption_holds,
        sufficiency_tests: tests,
        sufficiency_violations: violations,
        necessity,
    }
}

#[test]
fn sweeps_return_the_per_query_report_on_random_structures() {
    let mut r = rng(4242);
    let (mut compared, mut with_violations, mut with_all_violations) = (0, 0, 0);
    for case in 0..400 {
        let d = r.random_range(1..=7);
        let m = r.random_range(0..=2);
        let policy = match case % 3 {
            0 => None,
            1 => Some(false),
            _ => Some(true),
        };
        let p = r.random_range(0.1..0.5);
        let masks = random_masks(&mut r, d, m, p, policy);
        let depth = reward_path_depth(&masks);
        // a horizon long enough for necessity at ⌊H/2⌋, sometimes an explicit early or late t
        let h = r.random_range((2 * depth).max(2)..=(2 * depth).max(2) + 8);
        let mut cfg = Theorem1Config::new(h);
        if case % 5 == 0 && h - depth >= 1 {
            cfg = cfg.at(r.random_range(1..=h - depth.max(1)));
        }
        for c in [cfg, cfg.paper_form(), cfg.intervened()] {
            let want = reference(&masks, &c);
            let got = theorem1_with(&masks, &c).unwrap();
            assert_eq!(got, want, "case {case}: {c:?}\n{masks}");
            compared += 1;
            with_violations += usize::from(!got.sufficiency_holds());
            with_all_violations += usize::from(
                got.sufficiency_violations
                    .iter()
                    .any(|v| v.actions == ActionConditioning::All),
            );
        }
    }
    // the comparison covers failing checks, including violations that need the action sweep
    assert_eq!(compared, 1200);
    assert!(with_violations > 20, "{with_violations}");
    assert!(with_all_violations > 10, "{with_all_violations}");
}

#[test]
fn a_chain_with_a_policy_matches_the_per_query_report() {
    // g_{d-1} -> ... -> g0 -> r, a0 -> g0, the policy reads g0 (the `truth` scaling chain)
    let d = 12;
    let mut m = Masks::empty(d, 1).unwrap();
    for i in 0..d - 1 {
        m.set_g_to_g(i, i + 1, true).unwrap();
    }
    m.set_g_to_r(0, true).unwrap();
    m.set_a_to_g(0, 0, true).unwrap();
    m.set_policy(0, 0, true).unwrap();
    let h = 4 * (d + 1);
    for c in [
        Theorem1Config::new(h),
        Theorem1Config::new(h).paper_form(),
        Theorem1Config::new(h).intervened(),
    ] {
        let got = theorem1_with(&m, &c).unwrap();
        assert_eq!(got, reference(&m, &c));
        assert!(got.holds());
        assert_eq!(got.necessity[d - 1].k, Some(d));
    }
}
