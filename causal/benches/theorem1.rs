//! The Theorem 1 check ([`theorem1_with`], corrected form, observational graph) at the default
//! horizon 4(d + 1) on chains g_{d-1} → … → g_0 → r with a_0 → g_0 and a policy reading g_0
//! (the structure of `scripts/chain_masks.py`), d = 50, 200, 500; and on a seeded sampler-like
//! structure (self-loops, 10 distractors, a random spanning forest into the reward parents plus
//! sparse extra edges) at d = 50, 200.
//!
//! `cargo bench -p adacred-causal --bench theorem1`.

use std::hint::black_box;

use adacred_causal::{Masks, Theorem1Config, default_horizon, theorem1_with};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

fn chain(d: usize) -> Masks {
    let mut m = Masks::empty(d, 1).unwrap();
    for i in 0..d - 1 {
        m.set_g_to_g(i, i + 1, true).unwrap();
    }
    m.set_g_to_r(0, true).unwrap();
    m.set_a_to_g(0, 0, true).unwrap();
    m.set_policy(0, 0, true).unwrap();
    m
}

/// Self-loops, `distractors` latents without a path to r, every other latent one edge into an
/// earlier one (so it reaches r), extra edges with probability 4/d, two exogenous actions.
fn sampled(d: usize, distractors: usize, seed: u64) -> Masks {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut m = Masks::empty(d, 2).unwrap();
    let minimal = d - distractors;
    m.set_g_to_r(0, true).unwrap();
    m.set_g_to_r(1.min(minimal - 1), true).unwrap();
    for j in 2..minimal {
        m.set_g_to_g(r.random_range(0..j), j, true).unwrap();
    }
    let p = 4.0 / d as f64;
    for i in 0..d {
        m.set_g_to_g(i, i, true).unwrap();
        for j in 0..d {
            // into g^min only from g^min
            if i != j && (i >= minimal || j < minimal) && r.random_bool(p) {
                m.set_g_to_g(i, j, true).unwrap();
            }
        }
        for k in 0..2 {
            m.set_a_to_g(i, k, r.random_bool(0.2)).unwrap();
        }
    }
    m.set_a_to_r(0, true).unwrap();
    m
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("theorem1");
    g.sample_size(10);
    for d in [50, 200, 500] {
        let m = chain(d);
        let cfg = Theorem1Config::new(default_horizon(&m));
        assert!(theorem1_with(&m, &cfg).unwrap().holds());
        g.bench_with_input(BenchmarkId::new("chain", d), &m, |b, m| {
            b.iter(|| black_box(theorem1_with(m, &cfg).unwrap()))
        });
    }
    for d in [50, 200] {
        let m = sampled(d, 10, 7);
        let cfg = Theorem1Config::new(default_horizon(&m));
        assert!(theorem1_with(&m, &cfg).unwrap().holds());
        g.bench_with_input(BenchmarkId::new("sampled", d), &m, |b, m| {
            b.iter(|| black_box(theorem1_with(m, &cfg).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
