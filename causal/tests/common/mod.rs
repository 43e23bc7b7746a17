//! Seeded random structures shared by the graph tests.
#![allow(dead_code)]

use adacred_causal::graph::Dag;
use adacred_causal::{Masks, g_min_mask};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

/// Seeded RNG.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random DAG on `n` nodes: a random order, each forward pair an edge with probability `p`.
pub fn random_dag(rng: &mut ChaCha8Rng, n: usize, p: f64) -> Dag {
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = rng.random_range(0..=i);
        order.swap(i, j);
    }
    let mut edges = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            if rng.random_bool(p) {
                edges.push((order[a], order[b]));
            }
        }
    }
    Dag::new(n, &edges).unwrap()
}

/// Random masks with edge probability `p`; `policy`: None = exogenous, Some(false) = policy
/// reading only g^min latents, Some(true) = policy reading any latent.
pub fn random_masks(
    rng: &mut ChaCha8Rng,
    d: usize,
    m: usize,
    p: f64,
    policy: Option<bool>,
) -> Masks {
    let mut ms = Masks::empty(d, m).unwrap();
    for i in 0..d {
        for j in 0..d {
            ms.set_g_to_g(i, j, rng.random_bool(p)).unwrap();
        }
        for k in 0..m {
            ms.set_a_to_g(i, k, rng.random_bool(p)).unwrap();
        }
        ms.set_r_to_g(i, rng.random_bool(p)).unwrap();
        ms.set_g_to_r(i, rng.random_bool(p)).unwrap();
        ms.set_g_to_o(i, rng.random_bool(0.5)).unwrap();
    }
    for k in 0..m {
        ms.set_a_to_r(k, rng.random_bool(p)).unwrap();
    }
    if let Some(any) = policy {
        let gm = g_min_mask(&ms);
        for k in 0..m {
            for (j, &in_gm) in gm.iter().enumerate() {
                let allowed = any || in_gm;
                ms.set_policy(k, j, allowed && rng.random_bool(p)).unwrap();
            }
        }
    }
    ms
}

/// `count` distinct random elements of `pool`, removed from it.
pub fn take<T: Copy>(rng: &mut ChaCha8Rng, pool: &mut Vec<T>, count: usize) -> Vec<T> {
    let mut out = Vec::new();
    for _ in 0..count.min(pool.len()) {
        let i = rng.random_range(0..pool.len());
        out.push(pool.swap_remove(i));
    }
    out
}
