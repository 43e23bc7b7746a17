//! d-separation throughput on the unrolled DBN: d = 20, m = 2, H = 10 (253 nodes),
//! random masks of moderate density (seeded), 1000 fixed random queries x ⟂ y | Z, |Z| = 5.
//!
//! `cargo bench -p adacred-causal --bench dsep`. With `DSEP_BENCH_EXPORT=file.json` the graph,
//! the queries and our answers are written to that file first, for
//! `scripts/networkx_dsep.py` (networkx `is_d_separator` on the same queries).

use std::hint::black_box;

use adacred_causal::dsep::{self, bayes_ball::BayesBall};
use adacred_causal::graph::Unrolled;
use adacred_causal::{Masks, Var};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

const D: usize = 20;
const M: usize = 2;
const H: usize = 10;
const N_QUERIES: usize = 1000;
const Z_SIZE: usize = 5;

type Query = (Vec<Var>, Vec<Var>, Vec<Var>);

fn fixture() -> (Unrolled, Vec<Query>) {
    let mut r = ChaCha8Rng::seed_from_u64(20);
    let mut ms = Masks::empty(D, M).unwrap();
    // about 2 latent parents per latent, a few reward parents, some action and feedback edges
    for i in 0..D {
        for j in 0..D {
            ms.set_g_to_g(i, j, r.random_bool(0.1)).unwrap();
        }
        for k in 0..M {
            ms.set_a_to_g(i, k, r.random_bool(0.15)).unwrap();
        }
        ms.set_r_to_g(i, r.random_bool(0.1)).unwrap();
        ms.set_g_to_r(i, r.random_bool(0.15)).unwrap();
    }
    for k in 0..M {
        ms.set_a_to_r(k, true).unwrap();
        for j in 0..D {
            ms.set_policy(k, j, r.random_bool(0.1)).unwrap();
        }
    }
    let u = Unrolled::new(&ms, H).unwrap();
    let vars: Vec<Var> = u.vars().collect();
    let queries = (0..N_QUERIES)
        .map(|_| {
            let mut pool = vars.clone();
            let mut pick = || pool.swap_remove(r.random_range(0..pool.len()));
            let x = vec![pick()];
            let y = vec![pick()];
            let z: Vec<Var> = (0..Z_SIZE).map(|_| pick()).collect();
            (x, y, z)
        })
        .collect();
    (u, queries)
}

fn export(path: &str, u: &Unrolled, queries: &[Query]) {
    let names = |v: &[Var]| v.iter().map(Var::to_string).collect::<Vec<_>>();
    let answers: Vec<bool> = queries
        .iter()
        .map(|(x, y, z)| u.d_separated(x, y, z).unwrap().separated)
        .collect();
    let json = serde_json::json!({
        "description": format!("unrolled DBN d = {D}, m = {M}, H = {H}; {N_QUERIES} queries, |Z| = {Z_SIZE}"),
        "nodes": names(&u.vars().collect::<Vec<_>>()),
        "edges": u.edges().iter().map(|(a, b)| [a.to_string(), b.to_string()]).collect::<Vec<_>>(),
        "queries": queries.iter().map(|(x, y, z)| serde_json::json!({
            "x": names(x), "y": names(y), "given": names(z)
        })).collect::<Vec<_>>(),
        "separated": answers,
    });
    let tmp = format!("{path}.tmp");
    std::fs::write(&tmp, serde_json::to_string(&json).unwrap()).unwrap();
    std::fs::rename(&tmp, path).unwrap();
    eprintln!(
        "wrote {path}: {} nodes, {} edges, {} queries ({} separated)",
        u.n_nodes(),
        u.dag().n_edges(),
        queries.len(),
        answers.iter().filter(|&&s| s).count()
    );
}

fn bench(c: &mut Criterion) {
    let (u, queries) = fixture();
    if let Ok(path) = std::env::var("DSEP_BENCH_EXPORT") {
        export(&path, &u, &queries);
    }
    let mut g = c.benchmark_group("dsep_unrolled_d20_h10");
    g.throughput(Throughput::Elements(queries.len() as u64));
    g.bench_function("bayes_ball_reused_scratch", |b| {
        let mut bb = BayesBall::new();
        b.iter(|| {
            let mut sep = 0usize;
            for (x, y, z) in &queries {
                sep += bb.query(&u, x, y, z).unwrap().separated as usize;
            }
            black_box(sep)
        })
    });
    g.bench_function("unrolled_d_separated", |b| {
        b.iter(|| {
            let mut sep = 0usize;
            for (x, y, z) in &queries {
                sep += u.d_separated(x, y, z).unwrap().separated as usize;
            }
            black_box(sep)
        })
    });
    g.bench_function("moral_ancestral_graph", |b| {
        b.iter(|| {
            let mut sep = 0usize;
            for (x, y, z) in &queries {
                sep += dsep::moral::d_separated(&u, x, y, z).unwrap().separated as usize;
            }
            black_box(sep)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
