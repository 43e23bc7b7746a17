//! Shared helpers of the causal integration tests: random generic SEMs, hand-built lagged data,
//! the contract checkers, the binomial acceptance band of calibration tests, and seeded random
//! structures (DAGs, masks) for the graph tests.
#![allow(dead_code)]

use adacred_causal::ci::checks::{contract_errors, contract_values};
use adacred_causal::graph::Dag;
use adacred_causal::{
    CiTest, LaggedData, LinearGaussianSem, LinearGaussianSemData, Masks, Var, g_min_mask,
};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use statrs::distribution::{Binomial, DiscreteCDF};

/// A random SEM with generic weights: each possible edge present with probability `density`,
/// |weight| ~ U[0.3, 0.9] with a random sign; the transition block A is rescaled (all of its
/// entries by one factor, which keeps the support) to spectral radius ≤ 0.8.
pub fn random_sem(d: usize, m: usize, density: f64, seed: u64) -> LinearGaussianSem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let w = |rng: &mut ChaCha8Rng| -> f64 {
        if rng.random_bool(density) {
            let s = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            s * rng.random_range(0.3..0.9)
        } else {
            0.0
        }
    };
    let mut data = LinearGaussianSemData {
        g_to_g: (0..d)
            .map(|_| (0..d).map(|_| w(&mut rng)).collect())
            .collect(),
        a_to_g: (0..d)
            .map(|_| (0..m).map(|_| w(&mut rng)).collect())
            .collect(),
        r_to_g: (0..d).map(|_| w(&mut rng)).collect(),
        g_to_r: (0..d).map(|_| w(&mut rng)).collect(),
        a_to_r: (0..m).map(|_| w(&mut rng)).collect(),
        noise_g: (0..d).map(|_| rng.random_range(0.5..1.5)).collect(),
        noise_r: rng.random_range(0.5..1.5),
        action_cov: None,
    };
    // Rescale the (g, r) feedback block to spectral radius ≤ 0.8.
    data.rescale_to_spectral_radius(0.8)
        .expect("spectral radius");
    LinearGaussianSem::new(data).unwrap()
}

/// Lagged data from named columns (one episode).
pub fn lagged(cols: Vec<(Var, Vec<f64>)>, d: usize, m: usize) -> LaggedData {
    let n = cols[0].1.len();
    let vars = cols.iter().map(|c| c.0).collect();
    let data = cols.into_iter().flat_map(|c| c.1).collect();
    LaggedData::new(vars, data, vec![0; n], d, m, None).unwrap()
}

/// n standard normals from `rng`.
pub fn normals(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| StandardNormal.sample(rng)).collect()
}

/// Runs both shared checkers and panics with their message.
pub fn assert_contract(test: &dyn CiTest, x: Var, y: Var, z: &[Var], unknown: Var, tol: f64) {
    if let Err(e) = contract_values(test, x, y, z, tol) {
        panic!("{e}");
    }
    if let Err(e) = contract_errors(test, x, y, z, unknown) {
        panic!("{e}");
    }
}

/// The central 99.9% acceptance band [lo, hi] of Binomial(trials, alpha) (statrs quantiles).
pub fn binomial_band(trials: u64, alpha: f64) -> (u64, u64) {
    let b = Binomial::new(alpha, trials).unwrap();
    (b.inverse_cdf(0.0005), b.inverse_cdf(0.9995))
}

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
