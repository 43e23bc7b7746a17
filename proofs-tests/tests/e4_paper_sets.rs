//! **Erratum E4 — Theorem 2's conditioning sets as printed** (App. B.2:
//! "c^{g→g}_{i,j} = 1 ⟺ g_{i,t} ⟂̸ g_{j,t-1} | g_{\{i},t-1}, a_{t-1}"). With the index typos
//! fixed (condition on g_{t-1} \ {g_{j,t-1}} and a_{t-1}) but r_{t-1} omitted, and the
//! d-separation oracle:
//! - no true edge is lost, and spurious edges appear only into latents g_i with c_rg[i] = 1
//!   (never into r, never on structures without r → g edges);
//! - on the pattern c_rg[i] = 1, c_gr[j] = 1, self-loop on j, no j → i, the spurious edge
//!   j → i always appears (path g_{j,t-1} ← g_{j,t-2} → r_{t-1} → g_{i,t});
//! - every witness of a spurious edge passes r_{t-1}, and on small windows *every* simple
//!   active path does (all paths enumerated by `adacred_proofs_tests::exact`);
//! - the shrunk counterexample of "the paper's sets are exact" is printed with its witness.
//!
//! The other printed defects, as properties:
//! - **X inside Z**: the printed set g_{\{i},t-1} of the g→g (and g→r) rule contains the
//!   tested g_{j,t-1} for every j ≠ i; the CI interface refuses such a query (an error naming
//!   the variable, for the d-separation oracle, the population oracle and Fisher-z alike)
//!   instead of returning a p-value — the printed test is degenerate;
//! - **a_t for a_{t-1}**: the printed rules "g_{i,t} ⟂̸ a_t | g_{t-1}" and "r_t ⟂̸ a_t | g_{t-1}"
//!   with exogenous actions find no edge at all (a_t causes slice t + 1 only), so every true
//!   a→g and a→r edge is lost; with a behavior policy they report the policy's reads instead;
//! - **c^{a→g} as a d-vector**: the joint test of the whole a_{t-1} equals the OR over action
//!   dimensions of the per-dimension FullCI edges, so with m ≥ 2 a d-vector cannot say which
//!   dimension drives g_i (counted: rows with some but not all action edges).

use adacred_causal::graph::Unrolled;
use adacred_causal::recover::{Conditioning, FullCiParams, full_ci};
use adacred_causal::{
    CausalError, CiTest, Correction, DsepOracle, FisherZ, Masks, PopulationOracle, Var,
    default_horizon,
};
use adacred_proofs_tests::coverage::Coverage;
use adacred_proofs_tests::exact::{FieldSem, WindowGraph};
use adacred_proofs_tests::strategies::{
    Actions, Feedback, MaskSpace, SemCase, Structure, config, describe, masks, sems,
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

/// The paper's set for target g_i, tested g_j (typos fixed: g_{t-1} \ {g_j}, a_{t-1}; r_{t-1}
/// omitted), in lagged time.
fn paper_set(s: &Masks, j: usize) -> Vec<Var> {
    (0..s.d())
        .filter(|&l| l != j)
        .map(|l| Var::g(l, -1))
        .chain((0..s.m()).map(|k| Var::a(k, -1)))
        .collect()
}

#[test]
fn spurious_edges_enter_only_latents_with_reward_feedback() {
    let cov = Coverage::new("E4, spurious edges");
    for space in [
        MaskSpace::default(),
        MaskSpace::default().feedback(Feedback::Without),
        MaskSpace::default().actions(Actions::ReadsAny),
    ] {
        let without = space.feedback == Feedback::Without;
        let mut runner = TestRunner::new(config(128));
        runner
            .run(&masks(space), |s| {
                cov.case();
                let sp = spurious(&s)?;
                let oracle = DsepOracle::new(&s).map_err(fail)?;
                for &(i, j) in &sp {
                    prop_assert!(s.r_to_g(i), "spurious g{j} → g{i} with c_rg[{i}] = 0");
                    prop_assert!(!without);
                    // the witness of the spurious dependence passes r_{t-1}
                    let w = oracle
                        .query(&[Var::g(j, -1)], &[Var::g(i, 0)], &paper_set(&s, j))
                        .map_err(fail)?
                        .witness
                        .ok_or_else(|| fail("a spurious edge without a witness"))?;
                    prop_assert!(w.contains(&Var::r(-1)), "witness avoids r_t-1: {w:?}");
                    cov.hit("spurious edge, witness through r_t-1");
                }
                cov.hit_if("structure with a spurious edge", !sp.is_empty());
                cov.hit_if(
                    "feedback but no spurious edge",
                    sp.is_empty() && s.has_reward_feedback(),
                );
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{e}"));
    }
    cov.require(&[
        ("structure with a spurious edge", 0.1),
        ("feedback but no spurious edge", 0.05),
    ]);
}

/// Prefix budget of one path enumeration (exceeding it fails the case).
const PATH_BUDGET: usize = 2_000_000;

#[test]
fn every_active_path_of_a_spurious_edge_passes_r_t_minus_1() {
    let cov = Coverage::new("E4, every active path");
    let space = MaskSpace::default()
        .d(2..=3)
        .m(0..=1)
        .feedback(Feedback::IntoGMin)
        .without_observations();
    let mut runner = TestRunner::new(config(192));
    runner
        .run(&masks(space), |s| {
            cov.case();
            // a window over slices 0..=4 with slice t = 4 and L_{t-1} at 3: three past slices
            // (the pattern g_{j,t-1} ← g_{j,t-2} → r_{t-1} → g_{i,t} needs one); all simple
            // paths in a longer past are too many to enumerate
            let (h, t) = (4usize, 4i64);
            let g = WindowGraph::new(&s, h, true);
            // the same question on the crate's graph, for the comparison of answers
            let u = Unrolled::new(&s, h).map_err(fail)?;
            for i in 0..s.d() {
                for j in (0..s.d()).filter(|&j| !s.g_to_g(i, j)) {
                    let given: Vec<Var> =
                        paper_set(&s, j).into_iter().map(|v| v.shifted(t)).collect();
                    let (x, y) = (Var::g(j, t - 1), Var::g(i, t));
                    let paths = g
                        .active_paths(
                            g.indices(&[x])[0],
                            g.indices(&[y])[0],
                            &g.indices(&given),
                            PATH_BUDGET,
                        )
                        .map_err(|_| fail("path enumeration over budget"))?;
                    let sep = u.d_separated(&[x], &[y], &given).map_err(fail)?.separated;
                    prop_assert_eq!(sep, paths.is_empty(), "{} vs {} | {:?}", x, y, given);
                    let r = g.indices(&[Var::r(t - 1)])[0];
                    for p in &paths {
                        cov.hit("paths");
                        prop_assert!(s.r_to_g(i), "a spurious g{j} → g{i} with c_rg = 0");
                        let text: Vec<String> = p.iter().map(|&v| g.var(v).to_string()).collect();
                        prop_assert!(
                            p.contains(&r),
                            "active path avoids r_t-1: {}",
                            text.join(" – ")
                        );
                    }
                    cov.hit_if("non-edges with several paths", paths.len() > 1);
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[("paths", 0.5), ("non-edges with several paths", 0.05)]);
}

#[test]
fn the_printed_set_contains_the_tested_variable_and_every_test_refuses_it() {
    let cov = Coverage::new("E4, X inside Z");
    let strat = sems(MaskSpace::default().d(2..=5));
    let mut runner = TestRunner::new(config(64));
    runner
        .run(&strat, |c: SemCase| {
            cov.case();
            let s = &c.structure;
            let (d, m) = (s.d(), s.m());
            let dsep = DsepOracle::new(s).map_err(fail)?;
            let pop = PopulationOracle::new(&c.sem).map_err(fail)?;
            let data = c.sem.sample_lagged(200, 7).map_err(fail)?;
            let fz = FisherZ::new(&data).map_err(fail)?;
            let tests: [&dyn CiTest; 3] = [&dsep, &pop, &fz];
            for i in 0..d {
                // printed: g_{\{i},t-1}, a_{t-1} — every latent but i, the tested one included
                let printed: Vec<Var> = (0..d)
                    .filter(|&l| l != i)
                    .map(|l| Var::g(l, -1))
                    .chain((0..m).map(|k| Var::a(k, -1)))
                    .collect();
                for j in (0..d).filter(|&j| j != i) {
                    let x = Var::g(j, -1);
                    prop_assert!(printed.contains(&x));
                    for y in [Var::g(i, 0), Var::r(0)] {
                        for t in tests {
                            let e = t.test(x, y, &printed);
                            prop_assert!(
                                matches!(&e, Err(CausalError::InvalidQuery(msg)) if msg.contains(&x.to_string())),
                                "{} accepted {} ⟂ {} | {:?}: {:?}",
                                t.name(),
                                x,
                                y,
                                printed,
                                e
                            );
                        }
                    }
                    cov.hit_if("a true off-diagonal edge the printed rule cannot test", s.g_to_g(i, j));
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[("a true off-diagonal edge the printed rule cannot test", 0.3)]);
}

#[test]
fn the_printed_action_rules_test_a_t_and_lose_every_action_edge() {
    let cov = Coverage::new("E4, a_t for a_t-1");
    for actions in [Actions::Exogenous, Actions::ReadsAny] {
        let space = MaskSpace::default().m(1..=2).actions(actions);
        let mut runner = TestRunner::new(config(128));
        runner
            .run(&masks(space), |s| {
                cov.case();
                let h = default_horizon(&s);
                let t = (h / 2) as i64;
                let u = Unrolled::new(&s, h).map_err(fail)?;
                // the same answers from the field oracle (no code shared with the d-separation)
                let field = FieldSem::new(WindowGraph::new(&s, h, true), h as u64);
                let g_prev: Vec<Var> = (0..s.d()).map(|l| Var::g(l, t - 1)).collect();
                for k in 0..s.m() {
                    let a_t = Var::a(k, t);
                    for (target, true_edge) in (0..s.d())
                        .map(|i| (Var::g(i, t), s.a_to_g(i, k)))
                        .chain(std::iter::once((Var::r(t), s.a_to_r(k))))
                    {
                        // printed: target_t ⟂̸ a_t | g_{t-1}
                        let found = !u
                            .d_separated(&[target], &[a_t], &g_prev)
                            .map_err(fail)?
                            .separated;
                        prop_assert_eq!(found, !field.vanishes_vars(target, a_t, &g_prev));
                        if actions == Actions::Exogenous {
                            prop_assert!(
                                !found,
                                "{} ⟂̸ {} | g_t-1 with exogenous actions",
                                target,
                                a_t
                            );
                            cov.hit_if("true action edge lost", true_edge);
                        } else {
                            // a policy edge g_{i,t} → a_{k,t} makes the printed rule fire
                            if let adacred_causal::Node::Latent(i) = target.node
                                && s.policy(k, i)
                            {
                                prop_assert!(found, "policy edge g{i} → a{k} not seen");
                            }
                            cov.hit_if("printed rule reports a non-edge", found && !true_edge);
                        }
                    }
                }
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{e}"));
    }
    cov.require(&[
        ("true action edge lost", 0.3),
        ("printed rule reports a non-edge", 0.1),
    ]);
}

#[test]
fn a_d_vector_of_action_edges_is_the_or_over_action_dimensions() {
    let cov = Coverage::new("E4, c^{a→g} as a d-vector");
    let space = MaskSpace::default().m(2..=2);
    let mut runner = TestRunner::new(config(128));
    runner
        .run(&masks(space), |s| {
            cov.case();
            let oracle = DsepOracle::new(&s).map_err(fail)?;
            let fullci = full_ci(
                &oracle,
                s.d(),
                s.m(),
                &FullCiParams {
                    correction: Correction::None,
                    ..Default::default()
                },
            )
            .map_err(fail)?
            .masks;
            let actions: Vec<Var> = (0..s.m()).map(|k| Var::a(k, -1)).collect();
            for i in 0..s.d() {
                // the joint test of the whole a_{t-1} given the rest of L_{t-1}
                let rest: Vec<Var> = (0..s.d())
                    .map(|l| Var::g(l, -1))
                    .chain(std::iter::once(Var::r(-1)))
                    .collect();
                let joint = !oracle
                    .query(&[Var::g(i, 0)], &actions, &rest)
                    .map_err(fail)?
                    .separated;
                let per_dim: Vec<bool> = (0..s.m()).map(|k| fullci.a_to_g(i, k)).collect();
                prop_assert_eq!(joint, per_dim.iter().any(|&b| b), "row g{}", i);
                let n = per_dim.iter().filter(|&&b| b).count();
                cov.hit_if("row with some but not all action edges", n > 0 && n < s.m());
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[("row with some but not all action edges", 0.3)]);
}

#[test]
fn the_simple_pattern_always_produces_the_spurious_edge() {
    // any structure with d ≥ 2, then force c_rg[i] = 1, c_gr[j] = 1, j → j, no j → i
    let strat = (masks(MaskSpace::default().d(2..=8)), any::<(u8, u8)>());
    let mut runner = TestRunner::new(config(128));
    let cov = Coverage::new("E4, simple pattern");
    runner
        .run(&strat, |(s, (a, b))| {
            cov.case();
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
            cov.hit_if("actions present", m.m() > 0);
            cov.hit_if("other spurious edges too", sp.len() > 1);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[("actions present", 0.3), ("other spurious edges too", 0.1)]);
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
