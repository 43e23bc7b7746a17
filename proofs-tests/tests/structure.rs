//! **Structure facts** the theorems rest on:
//! - g^min is ancestrally closed in the summary graph (every latent parent of a g^min latent is
//!   in g^min) and is exactly the set of latents with a directed path to r;
//! - d-separation is a semi-graphoid on random DAGs (symmetry, decomposition, weak union,
//!   contraction — Pearl 1988 §3.1), and, as Pearl shows for d-separation, also satisfies
//!   intersection and composition;
//! - the three d-separation implementations (Bayes ball, moralization, path enumeration) agree,
//!   on random DAGs and on DBNs unrolled from generated masks, and every witness is an active
//!   path by the definition.

use adacred_causal::dsep::{Method, check_active_path, d_separated_with};
use adacred_causal::graph::{Dag, Unrolled};
use adacred_causal::{Var, g_min_mask};
use adacred_proofs_tests::strategies::{DagQuery, MaskSpace, config, dag_queries, masks};
use proptest::prelude::*;
use proptest::test_runner::TestRunner;

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

#[test]
fn g_min_is_ancestrally_closed_and_is_reachability_to_r() {
    let mut runner = TestRunner::new(config(512));
    runner
        .run(&masks(MaskSpace::default()), |s| {
            let gm = g_min_mask(&s);
            let d = s.d();
            for i in 0..d {
                for j in 0..d {
                    if gm[i] && s.g_to_g(i, j) {
                        prop_assert!(gm[j], "parent g{j} of g{i} ∈ g^min is not in g^min");
                    }
                }
            }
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
}

fn sep(g: &Dag, x: &[usize], y: &[usize], z: &[usize]) -> bool {
    d_separated_with(g, Method::BayesBall, x, y, z)
        .expect("valid query")
        .separated
}

fn union(a: &[usize], b: &[usize]) -> Vec<usize> {
    let mut v = a.to_vec();
    v.extend_from_slice(b);
    v
}

#[test]
fn d_separation_satisfies_the_graphoid_axioms() {
    let mut runner = TestRunner::new(config(1024));
    runner
        .run(&dag_queries(0.35), |q: DagQuery| {
            let DagQuery {
                dag: g, x, y, z, w, ..
            } = &q;
            let yw = union(y, w);
            let zw = union(z, w);
            let zy = union(z, y);
            // symmetry
            prop_assert_eq!(sep(g, x, y, z), sep(g, y, x, z));
            if !w.is_empty() {
                let x_yw = sep(g, x, &yw, z);
                // decomposition and weak union
                if x_yw {
                    prop_assert!(sep(g, x, y, z), "decomposition");
                    prop_assert!(sep(g, x, y, &zw), "weak union");
                }
                // contraction
                if sep(g, x, y, z) && sep(g, x, w, &zy) {
                    prop_assert!(x_yw, "contraction");
                }
                // intersection (d-separation is a graphoid)
                if sep(g, x, y, &zw) && sep(g, x, w, &zy) {
                    prop_assert!(x_yw, "intersection");
                }
                // composition (d-separation is compositional)
                if sep(g, x, y, z) && sep(g, x, w, z) {
                    prop_assert!(x_yw, "composition");
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn three_d_separation_implementations_agree_on_random_dags() {
    let mut runner = TestRunner::new(config(1024));
    runner
        .run(&dag_queries(0.4), |q: DagQuery| {
            let answers: Vec<bool> = Method::ALL
                .iter()
                .map(|&m| d_separated_with(&q.dag, m, &q.x, &q.y, &q.z).map(|r| r.separated))
                .collect::<Result<_, _>>()
                .map_err(fail)?;
            prop_assert!(answers.iter().all(|&a| a == answers[0]), "{answers:?}");
            for m in [Method::BayesBall, Method::Paths] {
                let r = d_separated_with(&q.dag, m, &q.x, &q.y, &q.z).map_err(fail)?;
                if let Some(w) = r.witness {
                    check_active_path(&q.dag, &w, &q.z).map_err(fail)?;
                    prop_assert!(q.x.contains(&w[0]) && q.y.contains(&w[w.len() - 1]));
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn three_d_separation_implementations_agree_on_unrolled_dbns() {
    // small unrolled graphs (path enumeration is exponential): d ≤ 3, m ≤ 1, H = 3
    let space = MaskSpace::default().d(1..=3).m(0..=1);
    let strat = (masks(space), any::<u64>());
    let mut runner = TestRunner::new(config(128));
    runner
        .run(&strat, |(s, pick)| {
            let u = Unrolled::new(&s, 3).map_err(fail)?;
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
            for _ in 0..6 {
                let (a, b) = (next(), next());
                if a == b {
                    continue;
                }
                let z: Vec<Var> = (0..3)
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
                if let Some(w) = u.d_separated(&x, &y, &z).map_err(fail)?.witness {
                    u.check_active_path(&w, &z).map_err(fail)?;
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}
