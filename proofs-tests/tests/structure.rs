//! **Structure facts** the theorems rest on:
//! - g^min is ancestrally closed in the summary graph (every latent parent of a g^min latent is
//!   in g^min) and is exactly the set of latents with a directed path to r;
//! - d-separation is a semi-graphoid on random DAGs (symmetry, decomposition, weak union,
//!   contraction — Pearl 1988 §3.1), and, as Pearl shows for d-separation, also satisfies
//!   intersection and composition;
//! - the three d-separation implementations (Bayes ball, moralization, path enumeration) agree,
//!   on random DAGs and on DBNs unrolled from generated masks (with behavior-policy edges), and
//!   every witness is an active path by the definition.
//!
//! The axioms are checked on the answers of Bayes-ball *and* of an oracle that shares no code
//! with it: vanishing partial covariances of a linear SEM over F_p on the same DAG
//! (`adacred_proofs_tests::exact`), which must give the same answer to every query. Coverage
//! counters (asserted at the end of each property): how often each axiom's premise held,
//! separated and connected answers, policy edges.

use adacred_causal::dsep::{Method, check_active_path, d_separated_with};
use adacred_causal::graph::{Dag, Unrolled};
use adacred_causal::{Var, g_min_mask};
use adacred_proofs_tests::coverage::Coverage;
use adacred_proofs_tests::exact::FieldSem;
use adacred_proofs_tests::strategies::{Actions, DagQuery, MaskSpace, config, dag_queries, masks};
use proptest::prelude::*;
use proptest::test_runner::TestRunner;

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

#[test]
fn g_min_is_ancestrally_closed_and_is_reachability_to_r() {
    let cov = Coverage::new("g^min closure");
    let mut runner = TestRunner::new(config(512));
    runner
        .run(&masks(MaskSpace::default()), |s| {
            cov.case();
            let gm = g_min_mask(&s);
            let d = s.d();
            for i in 0..d {
                for j in 0..d {
                    if gm[i] && s.g_to_g(i, j) {
                        prop_assert!(gm[j], "parent g{j} of g{i} ∈ g^min is not in g^min");
                        if i != j && !s.g_to_r(j) {
                            cov.hit("g^min latent reached only through another latent");
                        }
                    }
                }
            }
            cov.hit_if("g^min non-empty", gm.iter().any(|&b| b));
            cov.hit_if("latent outside g^min", gm.iter().any(|&b| !b));
            // reachability by iterated one-step closure, independent of g_min's search
            let mut reach: Vec<bool> = (0..d).map(|i| s.g_to_r(i)).collect();
            for _ in 0..d {
                for j in 0..d {
                    if (0..d).any(|i| reach[i] && s.g_to_g(i, j)) {
                        reach[j] = true;
                    }
                }
            }
            prop_assert_eq!(reach, gm);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[
        ("g^min non-empty", 0.4),
        ("latent outside g^min", 0.3),
        ("g^min latent reached only through another latent", 0.2),
    ]);
}

/// Bayes-ball's answer to X ⟂ Y | Z, which must equal the field oracle's (vanishing partial
/// covariances on the same DAG); panics (failing the case) on a disagreement.
fn sep(g: &Dag, field: &FieldSem, x: &[usize], y: &[usize], z: &[usize]) -> bool {
    let bb = d_separated_with(g, Method::BayesBall, x, y, z)
        .expect("valid query")
        .separated;
    assert_eq!(
        bb,
        field.vanishes_sets(x, y, z),
        "Bayes-ball vs the field oracle on {x:?} ⟂ {y:?} | {z:?}"
    );
    bb
}

fn union(a: &[usize], b: &[usize]) -> Vec<usize> {
    let mut v = a.to_vec();
    v.extend_from_slice(b);
    v
}

#[test]
fn d_separation_satisfies_the_graphoid_axioms() {
    let cov = Coverage::new("graphoid axioms");
    let strat = (dag_queries(0.35), any::<u64>());
    let mut runner = TestRunner::new(config(1024));
    runner
        .run(&strat, |(q, seed): (DagQuery, u64)| {
            cov.case();
            let DagQuery {
                dag: g,
                edges,
                x,
                y,
                z,
                w,
            } = &q;
            let field = FieldSem::on_dag(g.n(), edges, seed);
            let sep = |a: &[usize], b: &[usize], c: &[usize]| sep(g, &field, a, b, c);
            let yw = union(y, w);
            let zw = union(z, w);
            let zy = union(z, y);
            // symmetry
            let xy = sep(x, y, z);
            prop_assert_eq!(xy, sep(y, x, z));
            cov.hit(if xy { "separated" } else { "connected" });
            if !w.is_empty() {
                let x_yw = sep(x, &yw, z);
                // decomposition and weak union
                if x_yw {
                    cov.hit("decomposition / weak union premise");
                    prop_assert!(sep(x, y, z), "decomposition");
                    prop_assert!(sep(x, y, &zw), "weak union");
                }
                // contraction
                if xy && sep(x, w, &zy) {
                    cov.hit("contraction premise");
                    prop_assert!(x_yw, "contraction");
                }
                // intersection (d-separation is a graphoid)
                if sep(x, y, &zw) && sep(x, w, &zy) {
                    cov.hit("intersection premise");
                    prop_assert!(x_yw, "intersection");
                }
                // composition (d-separation is compositional)
                if xy && sep(x, w, z) {
                    cov.hit("composition premise");
                    prop_assert!(x_yw, "composition");
                }
                // the premises are not always met: some conclusion is false
                cov.hit_if("X not ⟂ Y ∪ W", !x_yw);
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    // fractions: about half of the default seed's rates
    cov.require(&[
        ("separated", 0.15),
        ("connected", 0.15),
        ("decomposition / weak union premise", 0.05),
        ("contraction premise", 0.05),
        ("intersection premise", 0.05),
        ("composition premise", 0.05),
        ("X not ⟂ Y ∪ W", 0.15),
    ]);
}

#[test]
fn three_d_separation_implementations_agree_on_random_dags() {
    let cov = Coverage::new("three implementations, random DAGs");
    let mut runner = TestRunner::new(config(1024));
    runner
        .run(&dag_queries(0.4), |q: DagQuery| {
            cov.case();
            let answers: Vec<bool> = Method::ALL
                .iter()
                .map(|&m| d_separated_with(&q.dag, m, &q.x, &q.y, &q.z).map(|r| r.separated))
                .collect::<Result<_, _>>()
                .map_err(fail)?;
            prop_assert!(answers.iter().all(|&a| a == answers[0]), "{answers:?}");
            cov.hit(if answers[0] { "separated" } else { "connected" });
            for m in [Method::BayesBall, Method::Paths] {
                let r = d_separated_with(&q.dag, m, &q.x, &q.y, &q.z).map_err(fail)?;
                prop_assert_eq!(
                    r.witness.is_some(),
                    !r.separated,
                    "{:?}: witness iff connected",
                    m
                );
                if let Some(w) = r.witness {
                    check_active_path(&q.dag, &w, &q.z).map_err(fail)?;
                    prop_assert!(q.x.contains(&w[0]) && q.y.contains(&w[w.len() - 1]));
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[("separated", 0.15), ("connected", 0.15)]);
}

#[test]
fn three_d_separation_implementations_agree_on_unrolled_dbns() {
    // small unrolled graphs (path enumeration is exponential): d ≤ 4, m ≤ 2, H ∈ 3..=5, with
    // and without behavior-policy edges
    let cov = Coverage::new("three implementations, unrolled DBNs");
    for actions in [Actions::Exogenous, Actions::ReadsAny] {
        let space = MaskSpace::default().d(1..=4).m(0..=2).actions(actions);
        let strat = (masks(space), 3usize..=5, any::<u64>());
        let mut runner = TestRunner::new(config(128));
        runner
            .run(&strat, |(s, h, pick)| {
                cov.case();
                cov.hit_if(
                    "policy edges",
                    (0..s.m()).any(|k| (0..s.d()).any(|j| s.policy(k, j))),
                );
                let u = Unrolled::new(&s, h).map_err(fail)?;
                let vars: Vec<Var> = u.vars().collect();
                let n = vars.len();
                // a deterministic family of queries drawn from `pick`
                let mut state = pick | 1;
                let mut next = || {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    (state % n as u64) as usize
                };
                for _ in 0..8 {
                    let (a, b) = (next(), next());
                    if a == b {
                        continue;
                    }
                    let z: Vec<Var> = (0..4)
                        .map(|_| next())
                        .filter(|&c| c != a && c != b)
                        .map(|c| vars[c])
                        .collect();
                    let (x, y) = ([vars[a]], [vars[b]]);
                    let answers: Vec<bool> = Method::ALL
                        .iter()
                        .map(|&m| u.d_separated_with(m, &x, &y, &z).map(|r| r.separated))
                        .collect::<Result<_, _>>()
                        .map_err(fail)?;
                    prop_assert!(
                        answers.iter().all(|&v| v == answers[0]),
                        "{x:?} {y:?} | {z:?}: {answers:?}"
                    );
                    cov.hit(if answers[0] { "separated" } else { "connected" });
                    for m in [Method::BayesBall, Method::Paths] {
                        let r = u.d_separated_with(m, &x, &y, &z).map_err(fail)?;
                        prop_assert_eq!(r.witness.is_some(), !r.separated);
                        if let Some(w) = r.witness {
                            u.check_active_path(&w, &z).map_err(fail)?;
                        }
                    }
                }
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{e}"));
    }
    cov.require(&[
        ("policy edges", 0.2),
        ("separated", 1.0),
        ("connected", 1.0),
    ]);
}
