//! **Calibration of the statistical CI tests** (docs/THEORY.md, Theorem 2, oracle 3). Under corrected
//! Theorem 2 every FullCI non-edge is a true null (Y ⟂ X | L_{t-1} \ {X}). Over 2000 seeded null
//! trials — each a fresh generated structure and sample, testing one of its FullCI non-edges —
//! the number of rejections of Fisher-z, Student-t, G² and RCIT at α ∈ {0.01, 0.05} lies in the
//! central 99.9% band of Binomial(2000, α) (exact quantiles). On a fixed edge the rejection rate
//! rises with n and reaches ≥ 0.99 at n = 3200 (power → 1).

use adacred_causal::{
    CiTest, FisherZ, G2, LaggedData, LinearGaussianSem, LinearGaussianSemData, Masks,
    PopulationCovariance, Rcit, RcitParams, StudentT, Var,
};
use adacred_proofs_tests::strategies::sem_on;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use statrs::distribution::{Binomial, DiscreteCDF};

const TRIALS: u64 = 2000;
const LEVELS: [f64; 2] = [0.01, 0.05];

/// Central 99.9% band of Binomial(trials, p): [q(0.0005), q(0.9995)].
fn band(trials: u64, p: f64) -> (u64, u64) {
    let b = Binomial::new(p, trials).unwrap();
    let q = |x: f64| (0..=trials).find(|&k| b.cdf(k) >= x).unwrap();
    (q(0.0005), q(0.9995))
}

/// A seeded random linear-Gaussian structure with d ∈ 2..=3, m ∈ 0..=1, and one FullCI non-edge
/// (x, y, z = L \ {x}) of it, with `n` samples.
fn linear_null(trial: u64, n: usize) -> (LaggedData, Var, Var, Vec<Var>) {
    let mut rng = ChaCha8Rng::seed_from_u64(trial);
    loop {
        let d = rng.random_range(2..=3usize);
        let m = rng.random_range(0..=1usize);
        let mut ms = Masks::empty(d, m).unwrap();
        for i in 0..d {
            for j in 0..d {
                ms.set_g_to_g(i, j, rng.random_bool(0.4)).unwrap();
            }
            for k in 0..m {
                ms.set_a_to_g(i, k, rng.random_bool(0.4)).unwrap();
            }
            ms.set_r_to_g(i, rng.random_bool(0.3)).unwrap();
            ms.set_g_to_r(i, rng.random_bool(0.5)).unwrap();
        }
        for k in 0..m {
            ms.set_a_to_r(k, rng.random_bool(0.5)).unwrap();
        }
        let mags: Vec<f64> = (0..64).map(|_| rng.random_range(0.5..1.0)).collect();
        let signs: Vec<bool> = (0..64).map(|_| rng.random_bool(0.5)).collect();
        let Ok(sem) = sem_on(&ms, &mags, &signs) else {
            continue;
        };
        let pop = PopulationCovariance::new(&sem).unwrap();
        let lagged = sem.lagged_variables();
        let nulls: Vec<(Var, Var)> = sem
            .target_variables()
            .into_iter()
            .flat_map(|y| lagged.iter().map(move |&x| (x, y)))
            .filter(|&(x, y)| !pop.is_edge(x, y))
            .collect();
        if nulls.is_empty() {
            continue;
        }
        let (x, y) = nulls[rng.random_range(0..nulls.len())];
        let z: Vec<Var> = lagged.iter().copied().filter(|&v| v != x).collect();
        let data = sem.sample_lagged(n, trial.wrapping_mul(7919)).unwrap();
        return (data, x, y, z);
    }
}

/// A seeded discrete lagged null for G²: g0, g1 ∈ {0, 1, 2} Markov chains, g1 driven by
/// g0_{t-1}, g0 by itself only; test g1@-1 ⟂ g0@0 | g0@-1 (a FullCI non-edge).
fn discrete_null(trial: u64, n: usize) -> (LaggedData, Var, Var, Vec<Var>) {
    let mut rng = ChaCha8Rng::seed_from_u64(trial);
    let stay = rng.random_range(0.4..0.8);
    let copy = rng.random_range(0.4..0.8);
    let mut s = [rng.random_range(0..3u32), rng.random_range(0..3u32)];
    let mut cols: Vec<Vec<f64>> = (0..4).map(|_| Vec::with_capacity(n)).collect();
    for _ in 0..n {
        let g0 = if rng.random_bool(stay) {
            s[0]
        } else {
            rng.random_range(0..3)
        };
        let g1 = if rng.random_bool(copy) {
            s[0]
        } else {
            rng.random_range(0..3)
        };
        let next = [g0, g1];
        for c in 0..2 {
            cols[c].push(s[c] as f64);
            cols[2 + c].push(next[c] as f64);
        }
        s = next;
    }
    let vars = vec![Var::g(0, -1), Var::g(1, -1), Var::g(0, 0), Var::g(1, 0)];
    let data = LaggedData::new(vars, cols.concat(), vec![0; n], 2, 0, None).unwrap();
    (data, Var::g(1, -1), Var::g(0, 0), vec![Var::g(0, -1)])
}

fn p_value(test: &str, data: &LaggedData, x: Var, y: Var, z: &[Var], seed: u64) -> f64 {
    let r = match test {
        "fisher-z" => FisherZ::new(data).unwrap().test(x, y, z),
        "student-t" => StudentT::new(data).unwrap().test(x, y, z),
        "g2" => G2::new(data).unwrap().test(x, y, z),
        "rcit" => Rcit::new(
            data,
            RcitParams {
                seed,
                ..Default::default()
            },
        )
        .unwrap()
        .test(x, y, z),
        _ => unreachable!("known test names"),
    };
    r.unwrap().p_value
}

fn null_trial(test: &str, trial: u64) -> f64 {
    let (data, x, y, z) = match test {
        // G² is a large-sample χ² approximation: at n = 600 (27 cells, ~20 rows each) it
        // rejected 141/2000 at α = 0.05 (above the band); at n = 2000 it is inside.
        "g2" => discrete_null(trial, 2000),
        // RCoT's null approximation needs the Z-regression on 100 random features to absorb
        // the (linear, |Z| ≤ 4) dependence on Z: at n = 400 it rejected 41/2000 at α = 0.01
        // and ~7.6% at α = 0.05 (anti-conservative); at n = 2000 it is inside the band.
        "rcit" => linear_null(trial, 2000),
        // Fisher-z is asymptotic: at n = 200 and |Z| ≤ 4 its size error is O(1/n), far inside
        // the band's half-width (≈ 0.016 at α = 0.05); Student-t is exact.
        _ => linear_null(trial, 200),
    };
    p_value(test, &data, x, y, &z, trial)
}

fn check_size(test: &str) {
    let p: Vec<f64> = (0..TRIALS).map(|t| null_trial(test, 50_000 + t)).collect();
    for alpha in LEVELS {
        let (lo, hi) = band(TRIALS, alpha);
        let k = p.iter().filter(|&&v| v <= alpha).count() as u64;
        println!("{test}: {k} rejections at α = {alpha} (band [{lo}, {hi}])");
        assert!(
            (lo..=hi).contains(&k),
            "{test} at α = {alpha}: {k} ∉ [{lo}, {hi}]"
        );
    }
}

#[test]
fn fisher_z_type_one_error_is_inside_the_band() {
    check_size("fisher-z");
}

#[test]
fn student_t_type_one_error_is_inside_the_band() {
    check_size("student-t");
}

#[test]
fn g2_type_one_error_is_inside_the_band() {
    check_size("g2");
}

#[test]
fn rcit_type_one_error_is_inside_the_band() {
    check_size("rcit");
}

/// Fixed edge g0@-1 → g1@0 of weight 0.3 (continuous tests), or g1 copying g0 with probability
/// 0.15 (G²); rejection rate at α = 0.05 over 100 trials per n.
fn power(test: &str, n: usize) -> f64 {
    let trials = 100;
    let mut k = 0;
    for t in 0..trials {
        let (data, x, y, z) = if test == "g2" {
            let mut rng = ChaCha8Rng::seed_from_u64(t);
            let mut s = [0u32, 0u32];
            let mut cols: Vec<Vec<f64>> = (0..4).map(|_| Vec::with_capacity(n)).collect();
            for _ in 0..n {
                let g0 = rng.random_range(0..3u32);
                let g1 = if rng.random_bool(0.15) {
                    s[0]
                } else {
                    rng.random_range(0..3)
                };
                let next = [g0, g1];
                for c in 0..2 {
                    cols[c].push(s[c] as f64);
                    cols[2 + c].push(next[c] as f64);
                }
                s = next;
            }
            let vars = vec![Var::g(0, -1), Var::g(1, -1), Var::g(0, 0), Var::g(1, 0)];
            let data = LaggedData::new(vars, cols.concat(), vec![0; n], 2, 0, None).unwrap();
            (data, Var::g(0, -1), Var::g(1, 0), vec![Var::g(1, -1)])
        } else {
            let sem = LinearGaussianSem::new(LinearGaussianSemData {
                g_to_g: vec![vec![0.5, 0.0], vec![0.3, 0.0]],
                a_to_g: vec![vec![]; 2],
                r_to_g: vec![0.0; 2],
                g_to_r: vec![0.0; 2],
                a_to_r: vec![],
                noise_g: vec![1.0; 2],
                noise_r: 1.0,
                action_cov: None,
            })
            .unwrap();
            let data = sem.sample_lagged(n, 900 + t).unwrap();
            (
                data,
                Var::g(0, -1),
                Var::g(1, 0),
                vec![Var::g(1, -1), Var::r(-1)],
            )
        };
        k += (p_value(test, &data, x, y, &z, t) <= 0.05) as u32;
    }
    k as f64 / trials as f64
}

#[test]
fn power_goes_to_one_on_a_fixed_edge() {
    for test in ["fisher-z", "student-t", "g2", "rcit"] {
        let sizes = [50, 200, 800, 3200];
        let rates: Vec<f64> = sizes.iter().map(|&n| power(test, n)).collect();
        println!("{test}: power {rates:?} at n = {sizes:?}");
        // non-decreasing up to binomial noise (sd ≤ 0.05 at 100 trials; slack 0.1 = 2 sd)
        for w in rates.windows(2) {
            assert!(w[1] + 0.1 >= w[0], "{test}: {rates:?}");
        }
        assert!(
            rates[3] >= 0.99,
            "{test}: power at n = 3200 is {}",
            rates[3]
        );
    }
}
