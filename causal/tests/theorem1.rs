//! Theorem 1 on the unrolled DBN: the corrected form holds on random masks; the paper form
//! fails on the E1 minimal case with the path of docs/THEORY.md; a behavior policy reading a
//! non-minimal latent breaks sufficiency observationally and not under do(a) (E2).

mod common;

use adacred_causal::graph::{Unrolled, summary_graph};
use adacred_causal::{ActionConditioning, Form, Theorem1Config};
use adacred_causal::{
    Masks, Var, default_horizon, g_min, paper_form_theorem1, reward_path_depth, theorem1,
    theorem1_do, theorem1_with,
};
use common::{random_masks, rng};
use petgraph::algo::has_path_connecting;
use petgraph::graph::NodeIndex;
use rand::RngExt;

fn e1() -> Masks {
    let mut m = Masks::empty(2, 0).unwrap();
    m.set_g_to_r(0, true).unwrap();
    m.set_r_to_g(0, true).unwrap();
    m.set_g_to_g(1, 0, true).unwrap();
    m
}

#[test]
fn e1_paper_form_fails_with_the_design_witness_and_s_t_fixes_it() {
    let m = e1();
    let h = 8;
    let paper = paper_form_theorem1(&m, h).unwrap();
    let t = paper.t as i64;
    assert_eq!(paper.form, Form::Paper);
    assert_eq!(paper.conditioning, vec![Var::g(0, t)]);
    assert!(!paper.sufficiency_holds() && paper.necessity_holds());
    let first = &paper.sufficiency_violations[0];
    assert_eq!((first.latent, first.k), (1, 2)); // k = 1 is blocked by g_{0,t}
    assert_eq!(
        first.witness,
        vec![
            Var::g(1, t),
            Var::g(0, t - 1),
            Var::r(t),
            Var::g(0, t + 1),
            Var::r(t + 2)
        ]
    );
    assert_eq!(
        first.witness_text,
        format!("g1@{t} ← g0@{} → r@{t} → g0@{} → r@{}", t - 1, t + 1, t + 2)
    );
    let u = Unrolled::new(&m, h).unwrap();
    for v in &paper.sufficiency_violations {
        u.check_active_path(&v.witness, &v.given).unwrap();
        assert!(v.k >= 2);
    }
    // The only chain alternates g0 -> r -> g0 -> ..., so r_{t+k} descends from g_{0,t}
    // (blocked) for odd k and from r_t (open in the paper form) for even k.
    let ks: Vec<usize> = paper.sufficiency_violations.iter().map(|v| v.k).collect();
    let even: Vec<usize> = (2..=h - paper.t).filter(|k| k % 2 == 0).collect();
    assert_eq!(ks, even);

    let fixed = theorem1(&m, h).unwrap();
    assert_eq!(fixed.conditioning, vec![Var::g(0, t), Var::r(t)]);
    assert!(fixed.holds(), "{fixed}");
    assert!(fixed.sufficiency_tests >= h - fixed.t);
    // the printed report names the witness, the conditioning sets and each violation's set
    let printed = paper.to_string();
    assert!(printed.contains(&first.witness_text));
    assert!(
        printed.contains(&format!("conditioning set at t: {{g0@{t}}}")),
        "{printed}"
    );
    assert!(
        printed.contains(&format!("g1@{t} not ⟂ r@{} | {{g0@{t}}}", t + 2)),
        "{printed}"
    );
    assert!(
        fixed
            .to_string()
            .contains(&format!("conditioning set at t: {{g0@{t}, r@{t}}}")),
        "{fixed}"
    );
    // each necessity entry prints its lag and witness
    for c in &fixed.necessity {
        let (k, w) = (c.k.unwrap(), c.witness_text.as_ref().unwrap());
        let line = format!("g{} reaches r at k = {k}: {w}", c.latent);
        assert!(fixed.to_string().contains(&line), "{line}\n{fixed}");
    }
}

/// d = 2, m = 1: g0 -> r, g1 -> g1, a0 -> r, policy g1 -> a0 (and optionally g0 -> a0).
fn e2(policy_reads_g0_too: bool) -> Masks {
    let mut m = Masks::empty(2, 1).unwrap();
    m.set_g_to_r(0, true).unwrap();
    m.set_g_to_g(0, 0, true).unwrap();
    m.set_g_to_g(1, 1, true).unwrap();
    m.set_a_to_r(0, true).unwrap();
    m.set_policy(0, 1, true).unwrap();
    if policy_reads_g0_too {
        m.set_policy(0, 0, true).unwrap();
    }
    m
}

#[test]
fn e2_policy_on_non_minimal_latent_fails_observationally_and_holds_under_do() {
    for both in [false, true] {
        let m = e2(both);
        assert_eq!(g_min(&m), vec![0]);
        let h = 8;
        let obs = theorem1(&m, h).unwrap();
        assert!(!obs.assumption_holds);
        assert_eq!(obs.policy_reads, if both { vec![0, 1] } else { vec![1] });
        assert!(!obs.sufficiency_holds(), "{obs}");
        let t = obs.t as i64;
        let u = Unrolled::new(&m, h).unwrap();
        for v in &obs.sufficiency_violations {
            u.check_active_path(&v.witness, &v.given).unwrap();
        }
        // without action conditioning: the directed path through the action
        let direct = obs
            .sufficiency_violations
            .iter()
            .find(|v| v.actions == ActionConditioning::None && v.k == 1)
            .expect("k = 1 violation without actions");
        assert_eq!(
            direct.witness,
            vec![Var::g(1, t), Var::a(0, t), Var::r(t + 1)]
        );
        // with action conditioning: open only when the policy also reads g0, through the
        // collider a_{t+1} <- g_{0,t+1}
        let with_actions: Vec<_> = obs
            .sufficiency_violations
            .iter()
            .filter(|v| v.actions == ActionConditioning::All)
            .collect();
        if both {
            let v = with_actions.first().expect("collider violation");
            assert_eq!(v.k, 2);
            assert_eq!(
                v.witness,
                vec![
                    Var::g(1, t),
                    Var::g(1, t + 1),
                    Var::a(0, t + 1),
                    Var::g(0, t + 1),
                    Var::r(t + 2)
                ]
            );
        } else {
            assert!(with_actions.is_empty(), "{obs}");
        }
        let intervened = theorem1_do(&m, h).unwrap();
        assert!(intervened.intervened && intervened.policy_reads.is_empty());
        assert!(intervened.holds(), "{intervened}");
    }
}

#[test]
fn corrected_theorem1_holds_on_random_masks() {
    // exogenous actions, and behavior policies reading only g^min
    let mut r = rng(2026);
    let mut violations_of_paper_form = 0;
    for case in 0..120 {
        let d = r.random_range(1..=6);
        let m = r.random_range(0..=2);
        let policy = if case % 2 == 0 { None } else { Some(false) };
        let p = r.random_range(0.1..0.5);
        let masks = random_masks(&mut r, d, m, p, policy);
        let h = default_horizon(&masks);
        let rep = theorem1(&masks, h).unwrap();
        assert!(rep.assumption_holds);
        assert!(rep.holds(), "case {case}:\n{masks}\n{rep}");
        // necessity witnesses are genuine active paths
        let u = Unrolled::new(&masks, h).unwrap();
        for c in &rep.necessity {
            u.check_active_path(c.witness.as_ref().unwrap(), &c.given)
                .unwrap();
        }
        let paper = paper_form_theorem1(&masks, h).unwrap();
        if !paper.holds() {
            violations_of_paper_form += 1;
            // the paper form can only fail when reward feeds back into g^min
            assert!(rep.sufficient_set.reward, "{masks}\n{paper}");
        }
        if !rep.sufficient_set.reward {
            assert_eq!(paper.conditioning, rep.conditioning);
        }
    }
    assert!(violations_of_paper_form > 0);
}

#[test]
fn arbitrary_policies_break_only_through_non_minimal_reads_and_do_repairs() {
    let mut r = rng(77);
    let mut broken = 0;
    for _ in 0..60 {
        let d = r.random_range(2..=5);
        let masks = random_masks(&mut r, d, 1, 0.35, Some(true));
        let h = default_horizon(&masks);
        let obs = theorem1(&masks, h).unwrap();
        if obs.assumption_holds {
            assert!(obs.holds(), "{masks}\n{obs}");
        } else if !obs.sufficiency_holds() {
            broken += 1;
        }
        let dor = theorem1_do(&masks, h).unwrap();
        assert!(dor.holds(), "{masks}\n{dor}");
    }
    assert!(broken > 5, "{broken}");
}

#[test]
fn configuration_errors_and_options() {
    let m = e1();
    assert!(theorem1(&m, 1).is_err());
    let e = theorem1_with(&m, &Theorem1Config::new(8).at(0)).unwrap_err();
    assert!(e.to_string().contains("`t`"), "{e}");
    assert!(theorem1_with(&m, &Theorem1Config::new(8).at(8)).is_err());
    // a chain g3 -> g2 -> g1 -> g0 -> r needs 4 future slices for necessity
    let mut chain = Masks::empty(4, 0).unwrap();
    chain.set_g_to_r(0, true).unwrap();
    for i in 0..3 {
        chain.set_g_to_g(i, i + 1, true).unwrap();
    }
    assert_eq!(reward_path_depth(&chain), 4);
    let e = theorem1(&chain, 6).unwrap_err();
    assert!(e.to_string().contains("horizon"), "{e}");
    let rep = theorem1(&chain, 8).unwrap();
    assert!(rep.holds());
    let g3 = rep.necessity.iter().find(|c| c.latent == 3).unwrap();
    assert_eq!(g3.k, Some(4));
    let rep = theorem1_with(&chain, &Theorem1Config::new(10).at(3)).unwrap();
    assert_eq!(rep.t, 3);
}

#[test]
fn summary_graph_reachability_is_g_min() {
    let mut r = rng(5);
    for _ in 0..100 {
        let d = r.random_range(1..=7);
        let p = r.random_range(0.05..0.5);
        let masks = random_masks(&mut r, d, 1, p, None);
        let g = summary_graph(&masks);
        assert_eq!(g.node_count(), d + 1);
        let reward = NodeIndex::new(d);
        // paths through r itself (r -> g_i -> ... -> r) do not count: remove r's out-edges
        let mut no_feedback = g.clone();
        no_feedback.retain_edges(|gr, e| gr.edge_endpoints(e).unwrap().0 != reward);
        let reach: Vec<usize> = (0..d)
            .filter(|&i| has_path_connecting(&no_feedback, NodeIndex::new(i), reward, None))
            .collect();
        assert_eq!(reach, g_min(&masks));
    }
}
