//! d-separation: the three implementations agree, witnesses are genuinely active paths, the
//! local Markov property holds, and bad queries are typed errors.
//!
//! Reference: the definitions of Pearl (1988) §3.3.1, checked directly by
//! `check_active_path`; Koller & Friedman (2009) Alg. 3.1 for the fast path.

mod common;

use adacred_causal::dsep::{self, DsepGraph, Method, bayes_ball::BayesBall, check_active_path};
use adacred_causal::graph::{Dag, Unrolled};
use adacred_causal::{CausalError, Var};
use common::{random_dag, random_masks, rng, take};
use rand::RngExt;

/// Runs all three methods on one query and checks they agree and their witnesses are valid.
fn cross_check<G: DsepGraph>(g: &G, x: &[G::Node], y: &[G::Node], z: &[G::Node]) -> bool {
    let bb = dsep::bayes_ball::d_separated(g, x, y, z).unwrap();
    let mo = dsep::moral::d_separated(g, x, y, z).unwrap();
    let pa = dsep::paths::d_separated(g, x, y, z).unwrap();
    assert_eq!(
        bb.separated, mo.separated,
        "bayes-ball vs moral: {x:?} {y:?} | {z:?}"
    );
    assert_eq!(
        bb.separated, pa.separated,
        "bayes-ball vs paths: {x:?} {y:?} | {z:?}"
    );
    for (name, r) in [("bayes-ball", &bb), ("paths", &pa)] {
        match &r.witness {
            None => assert!(r.separated, "{name}: connected without witness"),
            Some(w) => {
                assert!(!r.separated);
                check_active_path(g, w, z)
                    .unwrap_or_else(|e| panic!("{name} witness {w:?} not active: {e}"));
                assert!(x.contains(&w[0]), "{name}: witness starts outside X: {w:?}");
                assert!(
                    y.contains(w.last().unwrap()),
                    "{name}: ends outside Y: {w:?}"
                );
                // interior avoids X and Y (the path is trimmed / stops at the first y)
                for v in &w[1..w.len() - 1] {
                    assert!(!x.contains(v) && !y.contains(v), "{name}: {w:?}");
                }
            }
        }
    }
    assert!(mo.witness.is_none());
    bb.separated
}

#[test]
fn three_implementations_agree_on_random_dags() {
    let mut r = rng(20260101);
    let (mut sep, mut con) = (0, 0);
    for _ in 0..1000 {
        let n = r.random_range(2..=11);
        let p = r.random_range(0.15..0.6);
        let g = random_dag(&mut r, n, p);
        for _ in 0..5 {
            let mut pool: Vec<usize> = (0..n).collect();
            let nx = r.random_range(1..=2);
            let x = take(&mut r, &mut pool, nx);
            if pool.is_empty() {
                continue;
            }
            let ny = r.random_range(1..=2);
            let y = take(&mut r, &mut pool, ny);
            let nz = r.random_range(0..=4);
            let z = take(&mut r, &mut pool, nz);
            if cross_check(&g, &x, &y, &z) {
                sep += 1;
            } else {
                con += 1;
            }
        }
    }
    // both outcomes must be exercised for the agreement to mean something
    assert!(sep > 700 && con > 700, "separated {sep}, connected {con}");
}

#[test]
fn three_implementations_agree_on_small_unrolled_dbns() {
    let mut r = rng(7);
    let (mut sep, mut con) = (0, 0);
    for case in 0..150 {
        let d = r.random_range(1..=3);
        let m = r.random_range(0..=1);
        let policy = match case % 3 {
            0 => None,
            1 => Some(false),
            _ => Some(true),
        };
        let masks = random_masks(&mut r, d, m, 0.4, policy);
        let h = r.random_range(1..=3);
        let intervened = case % 5 == 4;
        let u = if intervened {
            Unrolled::intervened(&masks, h).unwrap()
        } else {
            Unrolled::new(&masks, h).unwrap()
        };
        let vars: Vec<Var> = u.vars().collect();
        for _ in 0..8 {
            let mut pool = vars.clone();
            let x = take(&mut r, &mut pool, 1);
            let ny = r.random_range(1..=2);
            let y = take(&mut r, &mut pool, ny);
            let nz = r.random_range(0..=4);
            let z = take(&mut r, &mut pool, nz);
            if cross_check(&u, &x, &y, &z) {
                sep += 1;
            } else {
                con += 1;
            }
        }
    }
    assert!(sep > 150 && con > 150, "separated {sep}, connected {con}");
}

#[test]
fn local_markov_property() {
    // every node is d-separated from its non-descendants given its parents
    let mut r = rng(99);
    let mut checked = 0;
    let check = |g: &Dag, checked: &mut usize| {
        for v in 0..g.n() {
            let desc = g.descendants(&[v]);
            let pa: Vec<usize> = g.parents(v).collect();
            let nd: Vec<usize> = (0..g.n())
                .filter(|&w| !desc[w] && !pa.contains(&w))
                .collect();
            if nd.is_empty() {
                continue;
            }
            for m in Method::ALL {
                let res = dsep::d_separated_with(g, m, &[v], &nd, &pa).unwrap();
                assert!(res.separated, "{m:?}: node {v} vs {nd:?} | {pa:?}");
            }
            // and separately for each non-descendant, via the fast path only
            for &w in &nd {
                assert!(
                    dsep::bayes_ball::d_separated(g, &[v], &[w], &pa)
                        .unwrap()
                        .separated
                );
            }
            *checked += 1;
        }
    };
    for _ in 0..60 {
        let n = r.random_range(2..=10);
        let p = r.random_range(0.2..0.6);
        let g = random_dag(&mut r, n, p);
        check(&g, &mut checked);
    }
    for case in 0..10 {
        let masks = random_masks(
            &mut r,
            3,
            1,
            0.4,
            if case % 2 == 0 { None } else { Some(true) },
        );
        let u = Unrolled::new(&masks, 2).unwrap();
        check(u.dag(), &mut checked);
    }
    assert!(checked > 300, "{checked}");
}

#[test]
fn d_connected_nodes_get_shortest_simple_witnesses_on_larger_graphs() {
    // too large for path enumeration: check the fast path against moralization and the
    // witness against the definition
    let mut r = rng(4242);
    let masks = random_masks(&mut r, 12, 2, 0.15, Some(true));
    let u = Unrolled::new(&masks, 12).unwrap();
    let vars: Vec<Var> = u.vars().collect();
    let mut bb = BayesBall::new();
    let mut con = 0;
    for _ in 0..300 {
        let mut pool = vars.clone();
        let x = take(&mut r, &mut pool, 1);
        let y = take(&mut r, &mut pool, 1);
        let z = take(&mut r, &mut pool, 6);
        let a = bb.query(&u, &x, &y, &z).unwrap();
        let b = dsep::moral::d_separated(&u, &x, &y, &z).unwrap();
        assert_eq!(a.separated, b.separated, "{x:?} {y:?} | {z:?}");
        if let Some(w) = a.witness {
            con += 1;
            u.check_active_path(&w, &z).unwrap();
            assert_eq!((w[0], *w.last().unwrap()), (x[0], y[0]));
        }
    }
    assert!(con > 30, "{con}");
}

#[test]
fn bad_queries_are_typed_errors() {
    let mut r = rng(1);
    let masks = random_masks(&mut r, 3, 1, 0.3, None);
    let u = Unrolled::new(&masks, 4).unwrap();
    for m in Method::ALL {
        let e = u
            .d_separated_with(m, &[Var::g(0, 1)], &[Var::g(0, 1)], &[])
            .unwrap_err();
        assert!(
            matches!(&e, CausalError::InvalidQuery(s) if s.contains("g0@1") && s.contains("X and Y")),
            "{m:?}: {e}"
        );
        let e = u
            .d_separated_with(m, &[Var::g(0, 1)], &[Var::r(3)], &[Var::r(3)])
            .unwrap_err();
        assert!(
            matches!(&e, CausalError::InvalidQuery(s) if s.contains("r@3")),
            "{m:?}: {e}"
        );
        let e = u
            .d_separated_with(m, &[Var::g(0, 1)], &[Var::r(3)], &[Var::g(0, 1)])
            .unwrap_err();
        assert!(
            matches!(&e, CausalError::InvalidQuery(s) if s.contains("g0@1")),
            "{m:?}: {e}"
        );
        for bad in [Var::g(3, 1), Var::a(1, 0), Var::r(5), Var::g(0, -1)] {
            let e = u
                .d_separated_with(m, &[Var::g(0, 1)], &[Var::r(3)], &[bad])
                .unwrap_err();
            assert!(
                matches!(e, CausalError::UnknownVariable { var, .. } if var == bad),
                "{m:?}: {e}"
            );
        }
        let e = u.d_separated_with(m, &[], &[Var::r(3)], &[]).unwrap_err();
        assert!(matches!(e, CausalError::InvalidQuery(_)), "{m:?}: {e}");
        let e = u.d_separated_with(m, &[Var::r(3)], &[], &[]).unwrap_err();
        assert!(matches!(e, CausalError::InvalidQuery(_)), "{m:?}: {e}");
    }
}

/// A numeric node equal to `n` (one past the last) is refused by every method, as is any larger
/// one; `n - 1` is a valid node.
#[test]
fn numeric_nodes_past_the_end_are_refused() {
    let g = Dag::new(3, &[(0, 1), (1, 2)]).unwrap();
    for m in Method::ALL {
        for bad in [3usize, 4, 100] {
            let e = dsep::d_separated_with(&g, m, &[0], &[bad], &[]).unwrap_err();
            assert!(
                matches!(&e, CausalError::InvalidQuery(s) if s.contains(&format!("node {bad} "))),
                "{m:?}: {e}"
            );
            let e = dsep::d_separated_with(&g, m, &[0], &[2], &[bad]).unwrap_err();
            assert!(matches!(e, CausalError::InvalidQuery(_)), "{m:?}: {e}");
        }
        assert!(
            !dsep::d_separated_with(&g, m, &[0], &[2], &[])
                .unwrap()
                .separated
        );
        assert!(
            dsep::d_separated_with(&g, m, &[0], &[2], &[1])
                .unwrap()
                .separated
        );
    }
}
