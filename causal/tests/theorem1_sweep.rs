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
    Theorem1Config, Theorem1Report, Var, g_min, g_min_mask, reward_path_depth,
    sufficiency_lag_bound, sufficient_set, theorem1_queries, theorem1_with, theorem1_with_progress,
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
    // dense and larger structures (d up to 10, edge probability up to 0.6), where An(Z) holds
    // more than Z and paths through its colliders decide paper-form verdicts
    let mut dense = rng(777);
    for case in 0..1500 {
        let d = dense.random_range(1..=10);
        let m = dense.random_range(0..=2);
        let policy = [None, Some(false), Some(true)][case % 3];
        let p = dense.random_range(0.1..0.6);
        let masks = random_masks(&mut dense, d, m, p, policy);
        let h = (2 * reward_path_depth(&masks)).max(2) + dense.random_range(0..=6);
        let cfg = Theorem1Config::new(h);
        for c in [cfg, cfg.paper_form(), cfg.intervened()] {
            assert_eq!(
                theorem1_with(&masks, &c).unwrap(),
                reference(&masks, &c),
                "dense {case}: {c:?}\n{masks}"
            );
            compared += 1;
        }
    }
    // the deep structures, where necessity switches to forward sweeps per latent
    for masks in deep_structures() {
        let c = Theorem1Config::new(2 * reward_path_depth(&masks) + 2);
        assert_eq!(
            theorem1_with(&masks, &c).unwrap(),
            reference(&masks, &c),
            "{masks}"
        );
        compared += 1;
    }
    // the comparison covers failing checks, including violations that need the action sweep
    assert_eq!(compared, 1200 + 4500 + deep_structures().len());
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

/// Future bound (module docs of `theorem1`): at a fixed t, a horizon with H - t ≥
/// max(L, [`sufficiency_lag_bound`]) gives the same necessity entries (lags and witnesses) and
/// the same sufficiency verdict without actions as a longer horizon, and its violations are
/// exactly the longer horizon's violations at lags ≤ H - t.
#[test]
fn the_future_bound_decides_what_a_longer_horizon_decides() {
    let mut r = rng(9090);
    let (mut plain_failures, mut compared) = (0, 0);
    for case in 0..300 {
        let d = r.random_range(1..=6);
        let m = r.random_range(0..=2);
        let policy = [None, Some(false), Some(true)][case % 3];
        let p = r.random_range(0.1..0.5);
        let masks = random_masks(&mut r, d, m, p, policy);
        let t = r.random_range(1..=8);
        for form in [Form::Corrected, Form::Paper] {
            for intervened in [false, true] {
                let mut base = Theorem1Config::new(0).at(t);
                base.form = form;
                base.intervened = intervened;
                let f = reward_path_depth(&masks)
                    .max(sufficiency_lag_bound(&masks, &base))
                    .max(1);
                let at = |h: usize| {
                    let mut c = base;
                    c.horizon = h;
                    theorem1_with(&masks, &c).unwrap()
                };
                let (short, long) = (at(t + f), at(t + f + 6));
                assert_eq!(short.necessity, long.necessity, "case {case}\n{masks}");
                let within: Vec<_> = long
                    .sufficiency_violations
                    .iter()
                    .filter(|v| v.k <= f)
                    .cloned()
                    .collect();
                assert_eq!(short.sufficiency_violations, within, "case {case}\n{masks}");
                let plain = |rep: &Theorem1Report| {
                    rep.sufficiency_violations
                        .iter()
                        .any(|v| v.actions == ActionConditioning::None)
                };
                assert_eq!(plain(&short), plain(&long), "case {case}\n{masks}\n{long}");
                plain_failures += usize::from(plain(&long));
                compared += 1;
            }
        }
    }
    assert_eq!(compared, 1200);
    assert!(plain_failures > 50, "{plain_failures}");
}

/// Past: a longer past only adds active paths (every violation found with a shorter past is
/// found again, necessity lags can only shrink) — and how much past a violation needs is not
/// bounded by the depth L: the paper form on g0 ⇄ r with a distractor chain
/// g0 → g_l → … → g1 (L = 1) fails only once the past reaches back l slices.
#[test]
fn a_longer_past_only_adds_paths_and_the_past_needed_is_not_the_depth() {
    let mut r = rng(5151);
    for case in 0..200 {
        let d = r.random_range(1..=6);
        let m = r.random_range(0..=2);
        let policy = [None, Some(false), Some(true)][case % 3];
        let p = r.random_range(0.1..0.5);
        let masks = random_masks(&mut r, d, m, p, policy);
        let f = reward_path_depth(&masks).max(1) + 2;
        let (t1, t2) = (r.random_range(1..=4), r.random_range(5..=9));
        for paper in [false, true] {
            let cfg = |t: usize| {
                let c = Theorem1Config::new(t + f).at(t);
                if paper { c.paper_form() } else { c }
            };
            let (a, b) = (
                theorem1_with(&masks, &cfg(t1)).unwrap(),
                theorem1_with(&masks, &cfg(t2)).unwrap(),
            );
            for v in &a.sufficiency_violations {
                assert!(
                    b.sufficiency_violations
                        .iter()
                        .any(|w| (w.latent, w.k, w.actions) == (v.latent, v.k, v.actions)),
                    "case {case}: {v:?} lost with a longer past\n{masks}"
                );
            }
            for (x, y) in a.necessity.iter().zip(&b.necessity) {
                assert!(y.k.unwrap() <= x.k.unwrap(), "case {case}\n{masks}");
            }
        }
    }
    let l = 6;
    let mut m = Masks::empty(l + 1, 0).unwrap();
    m.set_g_to_r(0, true).unwrap();
    m.set_r_to_g(0, true).unwrap();
    m.set_g_to_g(0, 0, true).unwrap();
    m.set_g_to_g(l, 0, true).unwrap();
    for s in 1..l {
        m.set_g_to_g(s, s + 1, true).unwrap();
    }
    assert_eq!(reward_path_depth(&m), 1);
    let paper_at = |t: usize| {
        theorem1_with(&m, &Theorem1Config::new(t + 4).at(t).paper_form())
            .unwrap()
            .sufficiency_violations
            .iter()
            .any(|v| v.latent == 1)
    };
    assert!(!paper_at(l - 1));
    assert!(paper_at(l));
    assert!(paper_at(l + 3));
}

/// Deep structures, where the necessity sweeps switch from reverse sweeps per lag to forward
/// sweeps per latent once those are cheaper: chains g_{d−1} → … → g0 → r, and chains with a
/// fan of extra reward parents (many latents resolved at k = 1, a long tail left).
fn deep_structures() -> Vec<Masks> {
    let mut out = Vec::new();
    for d in [12, 24, 40] {
        for fan in [0, d / 2] {
            let mut ms = Masks::empty(d, 1).unwrap();
            ms.set_g_to_r(0, true).unwrap();
            for i in 1..d - fan {
                ms.set_g_to_g(i - 1, i, true).unwrap();
            }
            for i in d - fan..d {
                ms.set_g_to_r(i, true).unwrap();
                ms.set_g_to_g(i, i, true).unwrap();
            }
            ms.set_a_to_g(0, 0, true).unwrap();
            out.push(ms);
        }
    }
    out
}

/// Progress only moves forward and ends at the number of queries the check decides.
#[test]
fn progress_is_monotone_and_ends_at_the_total() {
    let mut r = rng(31);
    let deep = deep_structures();
    for case in 0..60 + deep.len() {
        let masks = if case < 60 {
            let d = r.random_range(1..=6);
            let m = r.random_range(0..=2);
            let policy = [None, Some(false), Some(true)][case % 3];
            random_masks(&mut r, d, m, 0.3, policy)
        } else {
            deep[case - 60].clone()
        };
        let cfg = Theorem1Config::new((2 * reward_path_depth(&masks)).max(2) + 4);
        let mut seen: Vec<(u64, u64)> = Vec::new();
        let rep = theorem1_with_progress(&masks, &cfg, &mut |a, b| seen.push((a, b))).unwrap();
        assert_eq!(rep, theorem1_with(&masks, &cfg).unwrap());
        let total = theorem1_queries(&masks, &cfg);
        assert!(
            seen.windows(2).all(|w| w[0].0 <= w[1].0),
            "case {case}: {seen:?}"
        );
        assert!(
            seen.iter().all(|&(a, b)| b == total && a <= total),
            "case {case}"
        );
        if total > 0 {
            assert_eq!(
                seen.last().map(|p| p.0),
                Some(total),
                "case {case}\n{masks}"
            );
        }
    }
}

/// [`adacred_causal::theorem1_work`] on two structures counted by hand (S: nodes and edges of
/// one slice; n = (H + 1)·S; limited(k) = Σ_{j=1..=k} (t + j + 1)·S; the witness term
/// Σ_i min(4·L_i + 1, H + 1)·S over g^min latents at distance L_i).
#[test]
fn the_work_estimate_matches_hand_counts() {
    use adacred_causal::theorem1_work;
    // A: d = 3, m = 1; g0 → g1 → r, g2 → g2 (outside g^min), a0 → g0, policy g2 → a0.
    // L = (2, 1); S = 5 nodes + 4 edges + 1 policy edge = 10; H = 8, t = 4, n = 90.
    let mut a = Masks::empty(3, 1).unwrap();
    a.set_g_to_g(1, 0, true).unwrap();
    a.set_g_to_g(2, 2, true).unwrap();
    a.set_g_to_r(1, true).unwrap();
    a.set_a_to_g(0, 0, true).unwrap();
    a.set_policy(0, 2, true).unwrap();
    let cfg = Theorem1Config::new(8).at(4);
    // 2n + [n + limited(4) = 90 + 300] + limited(2) = 130 + witnesses (9 + 5)·10 = 140
    assert_eq!(theorem1_work(&a, &cfg), 180 + 390 + 130 + 140);
    // under do(a) the policy edge is out of the graph: the non-minimal latent costs 2n
    assert_eq!(theorem1_work(&a, &cfg.intervened()), 180 + 180 + 130 + 140);
    // B: d = 3, m = 0; g0 → r, g1 → r, g2 → g2. L = (1, 1); S = 3 + 3 = 7; H = 10 and the
    // default t = 5, n = 77: 2n + n + limited(1) = 49 + witnesses 2·5·7 = 70
    let mut b = Masks::empty(3, 0).unwrap();
    b.set_g_to_r(0, true).unwrap();
    b.set_g_to_r(1, true).unwrap();
    b.set_g_to_g(2, 2, true).unwrap();
    assert_eq!(
        theorem1_work(&b, &Theorem1Config::new(10)),
        154 + 77 + 49 + 70
    );
}
