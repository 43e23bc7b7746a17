//! The d-separation oracle as a CI test: FullCI (corrected Theorem 2) with it recovers the
//! masks exactly, and its answers do not change when the unrolled past is made longer.

mod common;

use adacred_causal::{CiTest, DsepOracle, Masks, Var};
use common::{random_masks, rng, take};
use rand::RngExt;

fn lagged(d: usize, m: usize, t: i64) -> Vec<Var> {
    let mut v: Vec<Var> = (0..d).map(|i| Var::g(i, t)).collect();
    v.extend((0..m).map(|k| Var::a(k, t)));
    v.push(Var::r(t));
    v
}

#[test]
fn full_ci_with_the_oracle_recovers_every_block() {
    let mut r = rng(31337);
    for case in 0..40 {
        let d = r.random_range(1..=6);
        let m = r.random_range(0..=2);
        let policy = [None, Some(false), Some(true)][case % 3];
        let masks = random_masks(&mut r, d, m, 0.35, policy);
        let o = DsepOracle::new(&masks).unwrap();
        let cand = lagged(d, m, -1);
        let mut est = Masks::empty(d, m).unwrap();
        let mut targets: Vec<Var> = (0..d).map(|i| Var::g(i, 0)).collect();
        targets.push(Var::r(0));
        for &y in &targets {
            let res = o.full_conditional(y, &cand).unwrap();
            for (x, c) in cand.iter().zip(&res) {
                assert!(c.p_value == 0.0 || c.p_value == 1.0);
                let edge = c.p_value == 0.0;
                use adacred_causal::Node::*;
                match (y.node, x.node) {
                    (Latent(i), Latent(j)) => est.set_g_to_g(i, j, edge).unwrap(),
                    (Latent(i), Action(k)) => est.set_a_to_g(i, k, edge).unwrap(),
                    (Latent(i), Reward) => est.set_r_to_g(i, edge).unwrap(),
                    (Reward, Latent(j)) => est.set_g_to_r(j, edge).unwrap(),
                    (Reward, Action(k)) => est.set_a_to_r(k, edge).unwrap(),
                    (Reward, Reward) => assert!(!edge, "r -> r is not in the model"),
                    _ => unreachable!(),
                }
            }
        }
        for i in 0..d {
            est.set_g_to_o(i, masks.g_to_o(i)).unwrap();
        }
        let mut truth = masks.clone();
        truth.clear_policy();
        assert_eq!(est, truth, "case {case}:\n{masks}");
    }
}

#[test]
fn answers_are_stable_in_the_length_of_the_past() {
    // Connections can only appear as the past grows; none appears between the default past
    // and three times it, on random structures and queries over lags -3..0.
    let mut r = rng(8);
    let (mut sep, mut con) = (0, 0);
    for case in 0..40 {
        let d = r.random_range(1..=4);
        let m = r.random_range(0..=1);
        let policy = [None, Some(true)][case % 2];
        let masks = random_masks(&mut r, d, m, 0.3, policy);
        let p = DsepOracle::default_past(&masks);
        let short = DsepOracle::new(&masks).unwrap();
        let long = DsepOracle::with_past(&masks, 3 * p, false).unwrap();
        let vars: Vec<Var> = (-3..=0).flat_map(|t| lagged(d, m, t)).collect();
        for _ in 0..40 {
            let mut pool = vars.clone();
            let x = take(&mut r, &mut pool, 1)[0];
            let y = take(&mut r, &mut pool, 1)[0];
            let nz = r.random_range(0..=5);
            let z = take(&mut r, &mut pool, nz);
            let a = short.test(x, y, &z).unwrap();
            let b = long.test(x, y, &z).unwrap();
            assert_eq!(a, b, "{masks}\n{x} vs {y} | {z:?}");
            if a.p_value == 1.0 {
                sep += 1;
            } else {
                con += 1;
            }
        }
    }
    assert!(sep > 100 && con > 100, "{sep} {con}");
}
