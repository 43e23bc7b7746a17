//! Criterion benchmark of the Lasso mask learner (target: the full path, 50 λ, all 51
//! targets, at d = 50, m = 2, 100k transitions ≤ 0.3 s, Gram included).
//!
//! Data: a seeded sparse stable VAR generated here (the synthetic crate is downstream of
//! `causal`): every latent has a self weight 0.3 and two random parents with |w| ∈ [0.1, 0.3]
//! (so ‖A‖_∞ ≤ 0.9 < 1: stable), 10 latents are driven by an action, 5 latents feed r.
//!
//! Also the export helper for the scikit-learn comparison (`scripts/sklearn_lasso.py`):
//!
//! ```text
//! ADACRED_LASSO_EXPORT=/tmp/lasso_cmp cargo bench -p adacred-causal --bench lasso
//! ```
//!
//! writes the standardized design, the centered targets, every target's λ grid, the solutions
//! at tol = 1e-12 and this process's timings as NPY/JSON files into that folder, then exits.

use std::hint::black_box;
use std::io::Write;
use std::time::Instant;

use adacred_causal::lasso::{Design, LassoParams, lasso_paths};
use adacred_causal::{LaggedData, LassoLearner, Var};
use criterion::Criterion;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

const D: usize = 50;
const M: usize = 2;
const EPISODES: usize = 200;
const LEN: usize = 500;

fn sparse_var(seed: u64) -> LaggedData {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // parents[i] = (j, w)
    let mut parents: Vec<Vec<(usize, f64)>> = Vec::with_capacity(D);
    for i in 0..D {
        let mut p = vec![(i, 0.3)];
        while p.len() < 3 {
            let j = rng.random_range(0..D);
            if p.iter().all(|&(k, _)| k != j) {
                let w: f64 = rng.random_range(0.1..0.3);
                let s = if rng.random_range(0..2) == 0 {
                    -1.0
                } else {
                    1.0
                };
                p.push((j, s * w));
            }
        }
        parents.push(p);
    }
    let act: Vec<(usize, usize, f64)> = (0..10).map(|i| (i * 5, i % M, 0.5)).collect();
    let w_gr: Vec<(usize, f64)> = (0..5).map(|i| (i * 7, 0.4)).collect();
    let n = EPISODES * LEN;
    let p = 2 * D + M + 2;
    let mut cols = vec![0.0; n * p];
    let mut ep = Vec::with_capacity(n);
    let mut row = 0;
    for e in 0..EPISODES {
        let mut g = vec![0.0; D];
        let mut a = [0.0; M];
        let mut r = 0.0;
        for t in 0..LEN + 20 {
            let mut gn: Vec<f64> = (0..D)
                .map(|_| rng.sample::<f64, _>(StandardNormal))
                .collect();
            for (i, ps) in parents.iter().enumerate() {
                gn[i] += ps.iter().map(|&(j, w)| w * g[j]).sum::<f64>();
            }
            for &(i, k, w) in &act {
                gn[i] += w * a[k];
            }
            let rn = w_gr.iter().map(|&(j, w)| w * g[j]).sum::<f64>()
                + 0.3 * a[0]
                + rng.sample::<f64, _>(StandardNormal);
            if t >= 20 {
                for i in 0..D {
                    cols[i * n + row] = g[i];
                    cols[(D + M + 1 + i) * n + row] = gn[i];
                }
                for k in 0..M {
                    cols[(D + k) * n + row] = a[k];
                }
                cols[(D + M) * n + row] = r;
                cols[(2 * D + M + 1) * n + row] = rn;
                ep.push(e as u32);
                row += 1;
            }
            g = gn;
            r = rn;
            for x in &mut a {
                *x = rng.sample(StandardNormal);
            }
        }
    }
    let mut tags: Vec<Var> = (0..D).map(|i| Var::g(i, -1)).collect();
    tags.extend((0..M).map(|k| Var::a(k, -1)));
    tags.push(Var::r(-1));
    tags.extend((0..D).map(|i| Var::g(i, 0)));
    tags.push(Var::r(0));
    LaggedData::new(tags, cols, ep, D, M, None).expect("valid benchmark data")
}

/// Writes a little-endian f64 NPY file atomically (temp file + rename).
fn write_npy(path: &std::path::Path, shape: &[usize], fortran: bool, data: &[f64]) {
    let shape_s = match shape.len() {
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header = format!(
        "{{'descr': '<f8', 'fortran_order': {}, 'shape': {}, }}",
        if fortran { "True" } else { "False" },
        shape_s
    );
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let tmp = path.with_extension("npy.tmp");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp).expect("create"));
    f.write_all(b"\x93NUMPY\x01\x00").unwrap();
    f.write_all(&(header.len() as u16).to_le_bytes()).unwrap();
    f.write_all(header.as_bytes()).unwrap();
    for v in data {
        f.write_all(&v.to_le_bytes()).unwrap();
    }
    f.into_inner().unwrap().sync_all().unwrap();
    std::fs::rename(&tmp, path).expect("rename");
}

fn export(dir: &str) {
    let dir = std::path::Path::new(dir);
    std::fs::create_dir_all(dir).expect("export dir");
    let data = sparse_var(1);
    let default = LassoParams::new().check().unwrap();
    // timings of the benchmarked operation in this process (11 runs; median and min reported)
    let mut times = Vec::new();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    for _ in 0..11 {
        let t0 = Instant::now();
        let design = Design::from_lagged(&data).unwrap();
        black_box(lasso_paths(&design, &default).unwrap());
        times.push(t0.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    let tight = LassoParams::new().tol(1e-12).check().unwrap();
    let design = Design::from_lagged(&data).unwrap();
    let t0 = Instant::now();
    let paths: Vec<_> = lasso_paths(&design, &tight)
        .unwrap()
        .into_iter()
        .map(|p| p.expect("no constant target"))
        .collect();
    let t_tight = t0.elapsed().as_secs_f64();
    let n = data.n();
    let nf = design.features().len();
    let (mu, sd) = (&paths[0].x_mean, &paths[0].x_scale);
    let mut x = Vec::with_capacity(n * nf);
    for (j, f) in design.features().iter().enumerate() {
        x.extend(
            data.column(f.var)
                .unwrap()
                .iter()
                .map(|v| (v - mu[j]) / sd[j]),
        );
    }
    let nt = paths.len();
    let mut y = Vec::with_capacity(n * nt);
    for p in &paths {
        let v: Var = p.target.parse().unwrap();
        y.extend(data.column(v).unwrap().iter().map(|c| c - p.y_mean));
    }
    let k = paths[0].lambdas.len();
    let lambdas: Vec<f64> = paths.iter().flat_map(|p| p.lambdas.clone()).collect();
    let coefs: Vec<f64> = paths
        .iter()
        .flat_map(|p| p.coef_std.iter().flatten().copied().collect::<Vec<_>>())
        .collect();
    write_npy(&dir.join("x_std.npy"), &[n, nf], true, &x);
    write_npy(&dir.join("y_centered.npy"), &[n, nt], true, &y);
    write_npy(&dir.join("lambdas.npy"), &[nt, k], false, &lambdas);
    write_npy(&dir.join("coef_rust.npy"), &[nt, k, nf], false, &coefs);
    let json = format!(
        "{{\"n\": {n}, \"features\": {nf}, \"targets\": {nt}, \"n_lambdas\": {k}, \
         \"rust_path_all_targets_median_s\": {}, \"rust_path_all_targets_runs_s\": {:?}, \
         \"rust_tight_tol_1e-12_s\": {t_tight}, \"rayon_threads\": {}, \"loadavg_before\": {:?}}}\n",
        times[times.len() / 2],
        times,
        rayon::current_num_threads(),
        load.trim()
    );
    let tmp = dir.join("rust_timing.json.tmp");
    std::fs::write(&tmp, json).unwrap();
    std::fs::rename(&tmp, dir.join("rust_timing.json")).unwrap();
    println!("exported to {}", dir.display());
}

fn bench(c: &mut Criterion) {
    let data = sparse_var(1);
    let params = LassoParams::new().check().unwrap();
    let mut group = c.benchmark_group("lasso_d50_m2_n100k");
    group.sample_size(10);
    group.bench_function("path_50_lambdas_all_targets_gram_included", |b| {
        b.iter(|| {
            let design = Design::from_lagged(black_box(&data)).unwrap();
            black_box(lasso_paths(&design, &params).unwrap())
        })
    });
    // peer: the vocabulary's full covariance of all 103 columns (the blocked two-pass estimator)
    group.bench_function("peer_laggeddata_covariance", |b| {
        b.iter(|| black_box(black_box(&data).covariance().unwrap()))
    });
    group.bench_function("learner_bic_refit", |b| {
        let l = LassoLearner::new(params.clone());
        b.iter(|| black_box(l.fit(black_box(&data)).unwrap()))
    });
    group.finish();
}

fn main() {
    if let Ok(dir) = std::env::var("ADACRED_LASSO_EXPORT") {
        export(&dir);
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    bench(&mut c);
    c.final_summary();
}
