//! CI-test benchmarks: Fisher-z FullCI for all targets at d = 50, m = 2, 100k transitions
//! (covariance included; peer: the one-factorization-per-test path), and RCoT throughput.
//!
//! Run: `cargo bench -p adacred-causal --bench ci`. Figures: docs/BENCHMARKS-stats.md.

mod common;

use common::{Densities, sparse_sem};
use std::hint::black_box;

use adacred_causal::ci::covariance::sample_covariance;
use adacred_causal::{CiTest, FisherZ, LaggedData};
use adacred_causal::{Rcit, RcitParams, Var};
use criterion::{Criterion, criterion_group, criterion_main};

fn full_ci(data: &LaggedData) -> usize {
    let fz = FisherZ::new(data).expect("fisher-z");
    let lag = data.lagged();
    let mut rejected = 0;
    for y in data.targets() {
        for r in fz.full_conditional(y, &lag).expect("full conditional") {
            rejected += (r.p_value < 0.01) as usize;
        }
    }
    rejected
}

fn full_ci_per_test(fz: &FisherZ, data: &LaggedData) -> usize {
    let lag = data.lagged();
    let mut rejected = 0;
    for y in data.targets() {
        for &x in &lag {
            let z: Vec<Var> = lag.iter().copied().filter(|&c| c != x).collect();
            rejected += (fz.test(x, y, &z).expect("test").p_value < 0.01) as usize;
        }
    }
    rejected
}

fn bench_fisher_z(c: &mut Criterion) {
    let sem = sparse_sem(50, 2, &Densities::uniform(0.04), 1);
    let data = sem.sample_lagged(100_000, 2).expect("sample");
    let mut g = c.benchmark_group("fisher_z_d50_m2_n100k");
    g.sample_size(10);
    g.bench_function("covariance_blocked_parallel", |b| {
        b.iter(|| black_box(sample_covariance(&data).expect("cov")))
    });
    g.bench_function("full_ci_all_targets_incl_covariance", |b| {
        b.iter(|| black_box(full_ci(&data)))
    });
    let fz = FisherZ::new(&data).expect("fisher-z");
    let lag = data.lagged();
    g.bench_function("full_ci_all_targets_given_covariance", |b| {
        b.iter(|| {
            for y in data.targets() {
                black_box(fz.full_conditional(y, &lag).expect("fc"));
            }
        })
    });
    g.bench_function("peer_one_factorization_per_test_given_covariance", |b| {
        b.iter(|| black_box(full_ci_per_test(&fz, &data)))
    });
    g.finish();
}

fn bench_rcit(c: &mut Criterion) {
    let mut g = c.benchmark_group("rcit_query");
    g.sample_size(10);
    let sem = sparse_sem(6, 1, &Densities::uniform(0.4), 3);
    for n in [1_000usize, 10_000, 100_000] {
        let data = sem.sample_lagged(n, 4).expect("sample");
        let rcit = Rcit::new(&data, RcitParams::default()).expect("rcit");
        for k in [1usize, 7] {
            let lag = data.lagged();
            let z: Vec<Var> = lag
                .iter()
                .copied()
                .filter(|&v| v != Var::g(0, -1))
                .take(k)
                .collect();
            g.bench_function(format!("n{n}_z{k}"), |b| {
                b.iter(|| black_box(rcit.test(Var::g(0, -1), Var::g(1, 0), &z).expect("rcit")))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench_fisher_z, bench_rcit);
criterion_main!(benches);
