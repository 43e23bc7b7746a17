//! Generation and write throughput (docs/BENCHMARKS.md; targets: ≥ 20M latent values/s on one
//! core at d = 50, m = 2, 1M transitions, linear-Gaussian, sparse masks).
//!
//! Run: `cargo bench -p adacred-synthetic --bench generate`. Figures: docs/BENCHMARKS-synth.md.
// Tests start from the default config and change one field at a time, for readability.
#![allow(clippy::field_reassign_with_default)]

use adacred_synthetic::{Generator, GeneratorConfig, StructureSource, StructureSpec};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

/// d = 50, m = 2, sparse (self-loops + ~2 extra g→g parents per latent), 10 000 episodes ×
/// 101 rows = 1 010 000 rows, 1 000 000 transitions. Same model as
/// `adacred generate --d 50 --m 2 --distractors 10 --density-gg 0.04 --seed 1`.
pub fn big_config(n_episodes: usize) -> GeneratorConfig {
    let mut cfg = GeneratorConfig::default();
    cfg.seed = 1;
    cfg.structure = StructureSource::Sampled(StructureSpec {
        d: 50,
        m: 2,
        density_gg: 0.04,
        n_distractors: 10,
        ..Default::default()
    });
    cfg.episodes.n_episodes = n_episodes;
    cfg.episodes.horizon = 101;
    cfg
}

fn bench_generate(c: &mut Criterion) {
    let generator = Generator::new(&big_config(10_000)).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut group = c.benchmark_group("generate");
    group.sample_size(10);
    group.throughput(Throughput::Elements(10_000 * 101 * 50));
    group.bench_function("linear_gaussian_d50_m2_1M_transitions_1thread", |b| {
        b.iter(|| pool.install(|| generator.generate().unwrap()))
    });
    group.finish();
}

fn bench_write(c: &mut Criterion) {
    let ds = Generator::new(&big_config(1_000))
        .unwrap()
        .generate()
        .unwrap();
    let mut csv = Vec::new();
    ds.write_csv_to(&mut csv).unwrap();
    let mut npy = Vec::new();
    ds.write_npy_to(&mut npy).unwrap();
    let mut group = c.benchmark_group("write");
    group.sample_size(10);
    group.throughput(Throughput::Bytes(csv.len() as u64));
    group.bench_function("csv_101k_rows_d50_to_memory", |b| {
        b.iter(|| {
            let mut out = Vec::with_capacity(csv.len());
            ds.write_csv_to(&mut out).unwrap();
            out
        })
    });
    group.throughput(Throughput::Bytes(npy.len() as u64));
    group.bench_function("npy_101k_rows_d50_to_memory", |b| {
        b.iter(|| {
            let mut out = Vec::with_capacity(npy.len());
            ds.write_npy_to(&mut out).unwrap();
            out
        })
    });
    let tmp = tempfile::tempdir().unwrap();
    group.throughput(Throughput::Bytes((csv.len() + npy.len()) as u64));
    group.bench_function("write_dir_101k_rows_d50", |b| {
        b.iter(|| ds.write_dir(tmp.path()).unwrap())
    });
    group.finish();
}

/// `Generator::new` at large d (structure, weights, spectral-radius rescale and stability
/// check): the model of `adacred generate --d D --m 2 --distractors 10 --density-gg 0.01`.
fn bench_setup(c: &mut Criterion) {
    let mut group = c.benchmark_group("setup");
    group.sample_size(10);
    for d in [200, 500, 1000] {
        let mut cfg = GeneratorConfig::default();
        cfg.structure = StructureSource::Sampled(StructureSpec {
            d,
            m: 2,
            density_gg: 0.01,
            n_distractors: 10,
            ..Default::default()
        });
        cfg.episodes.n_episodes = 1;
        group.bench_function(format!("generator_new_d{d}_density0.01"), |b| {
            b.iter(|| Generator::new(&cfg).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench_generate, bench_write, bench_setup);
criterion_main!(benches);
