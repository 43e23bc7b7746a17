//! Criterion benchmark of the multi-horizon direct credit route (`direct_credit_horizons`,
//! λ per horizon by 5-fold CV minimum, joint episode-clustered Wald tests, Holm 0.01) at
//! d = 50, 200, 500 latents.
//!
//! Data: a seeded sparse stable VAR simulated here in episodes (the synthetic crate is
//! downstream of `causal`): every latent has a self weight 0.4 and, with probability 1/2, one
//! parent among the next 8 latents with |w| ∈ [0.3, 0.5] (so ‖A‖_∞ ≤ 0.9 < 1: stable), one
//! action drives every 5th latent, latents 0 and 1 feed r. Chains of g→g edges are short (the
//! density of the project's default datasets), so the route's horizon bound is small; the
//! bench runs H = 8 horizons, the bound's order on such data. 200 episodes × 101 steps
//! (20k transitions) keep one iteration within seconds at d = 500.
//!
//! ```text
//! cargo bench -p adacred-causal --bench credit
//! ```

use std::hint::black_box;

use adacred_causal::lasso::SelectionRule;
use adacred_causal::{HorizonScreen, LaggedData, Var, direct_credit_horizons};
use criterion::Criterion;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

const EPISODES: usize = 200;
const LEN: usize = 101;
const HORIZONS: usize = 8;

/// Lagged data g@-1, a@-1, r@-1, g@0, r@0 of the VAR described in the module docs.
fn episodes(d: usize, seed: u64) -> LaggedData {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let parents: Vec<Option<(usize, f64)>> = (0..d)
        .map(|i| {
            (rng.random_range(0..2) == 0 && i + 1 < d).then(|| {
                let j = (i + 1 + rng.random_range(0..8)).min(d - 1);
                let s = if rng.random_range(0..2) == 0 {
                    -1.0
                } else {
                    1.0
                };
                (j, s * rng.random_range(0.3..0.5))
            })
        })
        .collect();
    let n = EPISODES * (LEN - 1);
    let p = 2 * d + 3;
    let mut cols = vec![0.0; n * p];
    let mut ep = Vec::with_capacity(n);
    let mut row = 0;
    let mut normal = || -> f64 { rng.sample(StandardNormal) };
    for e in 0..EPISODES {
        let (mut g, mut a, mut r) = (vec![0.0; d], 0.0, 0.0);
        for t in 0..LEN {
            let mut g_new: Vec<f64> = (0..d)
                .map(|i| {
                    let from = parents[i].map_or(0.0, |(j, w)| w * g[j]);
                    let act = if i % 5 == 0 { 0.5 * a } else { 0.0 };
                    0.4 * g[i] + from + act
                })
                .collect();
            for v in &mut g_new {
                *v += normal();
            }
            let r_new = 0.8 * g[0] + 0.6 * g[1.min(d - 1)] + 0.5 * normal();
            let a_new = normal();
            if t > 0 {
                for i in 0..d {
                    cols[i * n + row] = g[i];
                    cols[(d + 2 + i) * n + row] = g_new[i];
                }
                cols[d * n + row] = a;
                cols[(d + 1) * n + row] = r;
                cols[(2 * d + 2) * n + row] = r_new;
                ep.push(e as u32);
                row += 1;
            }
            g = g_new;
            a = a_new;
            r = r_new;
        }
    }
    let mut vars: Vec<Var> = (0..d).map(|i| Var::g(i, -1)).collect();
    vars.push(Var::a(0, -1));
    vars.push(Var::r(-1));
    vars.extend((0..d).map(|i| Var::g(i, 0)));
    vars.push(Var::r(0));
    LaggedData::new(vars, cols, ep, d, 1, None).expect("valid lagged data")
}

fn main() {
    let mut c = Criterion::default().sample_size(10).configure_from_args();
    let params = SelectionRule::CvMin.params(0).expect("built-in rule");
    for d in [50, 200, 500] {
        let data = episodes(d, 7);
        c.bench_function(&format!("direct_route_h{HORIZONS}_d{d}_n20k"), |b| {
            b.iter(|| {
                black_box(
                    direct_credit_horizons(
                        &data,
                        HORIZONS,
                        &params,
                        HorizonScreen::JointCluster { alpha: 0.01 },
                    )
                    .expect("route"),
                )
            })
        });
    }
    c.final_summary();
}
