//! Structure-recovery benchmark: FullCI with Fisher-z at d = 50, m = 2, 100 000
//! transitions, **covariance included** — one iteration = `FisherZ::new(&data)` (the O(n p²)
//! covariance) + `recover::full_ci` with the default settings (α = 0.05, Holm over all
//! (d + 1)(d + m + 1) = 2 703 tests), i.e. exactly the library work of `adacred recover` after
//! loading. Target: ≤ 0.2 s on the 2-core CI machine.
//!
//! Data: `LinearGaussianSem::sample_lagged` of a sparse stable random SEM built here (causal
//! cannot depend on the generator). With `FULLCI_BENCH_CSV=DIR/trajectories.csv` the same
//! measurement also runs on a dataset exported by `adacred generate` (the CSV is parsed here into
//! the lagged view of `Dataset::lagged`: g@-1, a@-1, r@-1, g@0, r@0, transitions within episodes;
//! a `masks.json` next to it is used to print F1 once before timing).
//!
//! A second group measures the cost growth in d (d = 50, 200, 500; m = 2; 20 000 transitions
//! so one iteration stays short): the covariance alone (`moments_of`, faer syrk blocks), FullCI
//! given the covariance (one factorization of the lagged set for every target), and, at
//! d ≤ 200, one factorization per target (the path it replaces). A third group is the
//! measurement behind the choice of faer: one block's Gram XᵀX (8192 rows × p) by faer's
//! lower-triangular matmul against nalgebra's gemm (matrixmultiply), p = 104, 404, 1004.
//!
//! Run: `cargo bench -p adacred-causal --bench fullci`. Figures: docs/BENCHMARKS.md.

mod common;

use common::{Densities, sparse_sem};
use std::hint::black_box;

use adacred_causal::ci::covariance::moments_of;
use adacred_causal::recover::{FullCiParams, Recovery, compare_masks, full_ci};
use adacred_causal::{CiTest, FisherZ, LaggedData, Masks, Var};
use criterion::{Criterion, criterion_group, criterion_main};

const D: usize = 50;
const M: usize = 2;
const N: usize = 100_000;

/// What `adacred recover --test fisher-z` runs after loading: covariance + FullCI + Holm.
fn recover(data: &LaggedData) -> Recovery {
    let fz = FisherZ::new(data).expect("fisher-z");
    full_ci(&fz, data.d(), data.m(), &FullCiParams::default()).expect("full_ci")
}

/// Parses an exported `trajectories.csv` (header `episode,t,g0..,a0..,r`) into the lagged view
/// of `Dataset::lagged` (one row per within-episode transition).
fn lagged_from_csv(path: &str) -> LaggedData {
    let text = std::fs::read_to_string(path).expect("read FULLCI_BENCH_CSV");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let d = header[2..]
        .iter()
        .take_while(|h| h.starts_with('g'))
        .count();
    let m = header.len() - 3 - d;
    let rows: Vec<Vec<f64>> = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|f| f.trim().parse().expect("number"))
                .collect()
        })
        .collect();
    let mut columns: Vec<Var> = (0..d).map(|i| Var::g(i, -1)).collect();
    columns.extend((0..m).map(|k| Var::a(k, -1)));
    columns.push(Var::r(-1));
    columns.extend((0..d).map(|i| Var::g(i, 0)));
    columns.push(Var::r(0));
    let pairs: Vec<usize> = (1..rows.len())
        .filter(|&t| rows[t][0] == rows[t - 1][0])
        .collect();
    let n = pairs.len();
    let mut data = vec![0.0; n * columns.len()];
    for (row, &t) in pairs.iter().enumerate() {
        let (prev, cur) = (&rows[t - 1], &rows[t]);
        let lagged = prev[2..2 + d + m + 1].iter();
        let current = cur[2..2 + d].iter().chain(std::iter::once(&cur[2 + d + m]));
        for (j, &v) in lagged.chain(current).enumerate() {
            data[j * n + row] = v;
        }
    }
    let episode = pairs.iter().map(|&t| rows[t][0] as u32).collect();
    LaggedData::new(columns, data, episode, d, m, None).expect("lagged view")
}

fn report(label: &str, data: &LaggedData, truth: Option<&Masks>) {
    let rec = recover(data);
    let edges = rec.masks.to_data().g_to_g.iter().flatten().sum::<i64>();
    match truth.map(|t| compare_masks(t, &rec.masks).expect("metrics")) {
        Some(mt) => eprintln!(
            "[{label}] n = {}, p = {}, {} tests, {edges} g→g edges found; F1 {:.4} (precision {:.4}, recall {:.4}), SHD {}",
            data.n(),
            data.p(),
            rec.n_tests,
            mt.overall.f1,
            mt.overall.precision,
            mt.overall.recall,
            mt.shd
        ),
        None => eprintln!(
            "[{label}] n = {}, p = {}, {} tests, {edges} g→g edges found",
            data.n(),
            data.p(),
            rec.n_tests
        ),
    }
}

fn bench_fullci(c: &mut Criterion) {
    let sem = sparse_sem(
        D,
        M,
        &Densities {
            state: 0.06,
            a_to_g: 0.2,
            a_to_r: 0.5,
        },
        7,
    );
    let data = sem.sample_lagged(N, 11).expect("sample");
    report("sem", &data, Some(&sem.masks()));
    let mut g = c.benchmark_group("fullci_fisher_z_d50_m2_n100k");
    g.sample_size(20);
    g.bench_function("sem_covariance_plus_full_ci_holm", |b| {
        b.iter(|| black_box(recover(&data)))
    });
    if let Ok(path) = std::env::var("FULLCI_BENCH_CSV") {
        let gen_data = lagged_from_csv(&path);
        // the truth next to the CSV, when it is a dataset directory
        let truth: Option<Masks> = std::path::Path::new(&path)
            .parent()
            .map(|dir| dir.join("masks.json"))
            .and_then(|p| std::fs::read_to_string(p).ok())
            .map(|s| serde_json::from_str(&s).expect("masks.json"));
        report("generator csv", &gen_data, truth.as_ref());
        g.bench_function("generator_csv_covariance_plus_full_ci_holm", |b| {
            b.iter(|| black_box(recover(&gen_data)))
        });
    }
    g.finish();
}

/// Lagged set and targets of a lagged table of d latents and m actions.
fn lagged_and_targets(d: usize, m: usize) -> (Vec<Var>, Vec<Var>) {
    let mut l: Vec<Var> = (0..d).map(|j| Var::g(j, -1)).collect();
    l.extend((0..m).map(|k| Var::a(k, -1)));
    l.push(Var::r(-1));
    let mut t: Vec<Var> = (0..d).map(|i| Var::g(i, 0)).collect();
    t.push(Var::r(0));
    (l, t)
}

fn bench_growth(c: &mut Criterion) {
    let mut g = c.benchmark_group("fullci_growth_m2_n20k");
    g.sample_size(10);
    for d in [50, 200, 500] {
        let sem = sparse_sem(
            d,
            M,
            &Densities {
                state: 3.0 / d as f64,
                a_to_g: 0.2,
                a_to_r: 0.5,
            },
            7,
        );
        let data = sem.sample_lagged(20_000, 11).expect("sample");
        g.bench_function(format!("covariance_d{d}"), |b| {
            b.iter(|| black_box(moments_of(&data).expect("moments")))
        });
        let m = moments_of(&data).expect("moments");
        let fz = FisherZ::from_moments(data.columns().to_vec(), m).expect("fisher-z");
        g.bench_function(format!("full_ci_one_factorization_d{d}"), |b| {
            b.iter(|| black_box(full_ci(&fz, d, M, &FullCiParams::default()).expect("full_ci")))
        });
        if d <= 200 {
            let (l, t) = lagged_and_targets(d, M);
            g.bench_function(format!("full_conditional_per_target_d{d}"), |b| {
                b.iter(|| {
                    for &y in &t {
                        black_box(fz.full_conditional(y, &l).expect("per target"));
                    }
                })
            });
        }
    }
    g.finish();
}

fn bench_gram(c: &mut Criterion) {
    use faer::linalg::matmul::triangular::{BlockStructure, matmul};
    let mut g = c.benchmark_group("block_gram_8192_rows");
    g.sample_size(10);
    for p in [104, 404, 1004] {
        let n = 8192;
        let x: Vec<f64> = (0..n * p)
            .map(|i| ((i as u64).wrapping_mul(2_654_435_761) % 1000) as f64 / 1000.0 - 0.5)
            .collect();
        g.bench_function(format!("nalgebra_gemm_p{p}"), |b| {
            b.iter(|| black_box(adacred_causal::gram(&x, n, p)))
        });
        let xm = faer::MatRef::from_column_major_slice(&x, n, p);
        let mut out = faer::Mat::<f64>::zeros(p, p);
        g.bench_function(format!("faer_syrk_p{p}"), |b| {
            b.iter(|| {
                matmul(
                    out.as_mut(),
                    BlockStructure::TriangularLower,
                    faer::Accum::Replace,
                    xm.transpose(),
                    BlockStructure::Rectangular,
                    xm,
                    BlockStructure::Rectangular,
                    1.0,
                    faer::Par::Seq,
                );
                black_box(out[(1, 0)])
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_fullci, bench_growth, bench_gram);
criterion_main!(benches);
