//! The direct credit route against the population oracle: the closed forms of
//! `population_rtg_coefficients(_feedback)` and `population_horizon_coefficients` are checked
//! against regressions computed from the exact stationary covariance of the linear-Gaussian SEM
//! (Lyapunov solution), an independent route to the same numbers; and the multi-horizon direct
//! route recovers g^min on simulated data of a planted model.

mod common;

use adacred_causal::{
    HorizonScreen, LaggedData, LassoParams, Selection, Var, direct_credit_default,
    direct_credit_horizons, g_min, population_horizon_coefficients, population_rtg_coefficients,
    population_rtg_coefficients_feedback,
};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Cov(s_t, s_{t+k}) = Σ (M^k)ᵀ for s = (g, r), s_{t+1} = M s_t + (future noise, future
/// exogenous actions: independent of s_t).
fn lag_cov(sigma: &DMatrix<f64>, m: &DMatrix<f64>, k: usize) -> DMatrix<f64> {
    sigma * m.pow(k as u32).transpose()
}

/// Population regression coefficients of Σ_k w_k r_{t+1+k} on (g_t, r_t), from covariances.
fn regression_from_covariance(
    sigma: &DMatrix<f64>,
    m: &DMatrix<f64>,
    weights: impl Fn(usize) -> f64,
    terms: usize,
) -> DVector<f64> {
    let p = sigma.nrows();
    let r = p - 1;
    let mut cross = DVector::zeros(p);
    for k in 0..terms {
        // Cov(s_t, r_{t+1+k}) = column r of Cov(s_t, s_{t+1+k})
        cross += lag_cov(sigma, m, k + 1).column(r) * weights(k);
    }
    sigma.clone().cholesky().expect("Σ is PD").solve(&cross)
}

#[test]
fn rtg_coefficients_equal_the_covariance_regression() {
    // 12 random SEMs without r→g feedback, d = 6, m = 2 (actions exogenous, a→r and a→g
    // present): the closed form (I − γA)⁻ᵀ w_gr equals Σ⁻¹ Cov(s_t, R_{t+1}) computed from the
    // Lyapunov covariance; the series is truncated at 400 terms, γ^400·ρ^400 < 1e-40.
    for seed in 0..12 {
        let mut data = common::random_sem(6, 2, 0.4, 100 + seed).to_data();
        data.r_to_g = vec![0.0; 6];
        let sem = adacred_causal::LinearGaussianSem::new(data).unwrap();
        let (a, w) = (sem.g_to_g().clone(), sem.g_to_r().clone());
        let m = sem.augmented().a.clone();
        let sigma = sem.stationary_covariance().clone();
        for gamma in [0.0, 0.5, 0.9] {
            let closed = population_rtg_coefficients(&a, &w, gamma).unwrap();
            let beta = regression_from_covariance(&sigma, &m, |k| gamma.powi(k as i32), 400);
            for i in 0..6 {
                assert!(
                    (beta[i] - closed[i]).abs() < 1e-9 * (1.0 + closed[i].abs()),
                    "seed {seed} γ {gamma} g{i}: covariance {} vs closed form {}",
                    beta[i],
                    closed[i]
                );
            }
            assert!(beta[6].abs() < 1e-9, "r_t coefficient {} ≠ 0", beta[6]);
            // for γ > 0 the support is g^min (exact zeros off it; the random weights are
            // generic); γ = 0 keeps only the direct parents of r
            let gm = g_min(&sem.masks());
            for i in (0..6).filter(|_| gamma > 0.0) {
                assert_eq!(closed[i] != 0.0, gm.contains(&i), "seed {seed} g{i}");
            }
        }
        // horizon coefficients: the regression of the single reward r_{t+1+k}
        let hz = population_horizon_coefficients(&a, &w, 6).unwrap();
        for (k, bk) in hz.iter().enumerate() {
            let beta = regression_from_covariance(&sigma, &m, |j| (j == k) as u8 as f64, k + 1);
            assert!(
                (beta.rows(0, 6) - bk).norm() < 1e-9 * (1.0 + bk.norm()),
                "seed {seed} horizon {k}"
            );
        }
    }
}

#[test]
fn feedback_coefficients_equal_the_covariance_regression() {
    // with r→g feedback the r_t coefficient is generally nonzero; same check on 8 SEMs
    let mut nonzero_r = 0;
    for seed in 0..8 {
        let sem = common::random_sem(5, 1, 0.5, 200 + seed);
        let m = sem.augmented().a.clone();
        let sigma = sem.stationary_covariance().clone();
        let gamma: f64 = 0.7;
        let (g, r) =
            population_rtg_coefficients_feedback(sem.g_to_g(), sem.g_to_r(), sem.r_to_g(), gamma)
                .unwrap();
        let beta = regression_from_covariance(&sigma, &m, |k| gamma.powi(k as i32), 400);
        assert!(
            (beta.rows(0, 5) - &g).norm() < 1e-9 * (1.0 + g.norm()),
            "seed {seed}"
        );
        assert!((beta[5] - r).abs() < 1e-9 * (1.0 + r.abs()), "seed {seed}");
        nonzero_r += (r.abs() > 1e-6) as usize;
    }
    // the check above must exercise the feedback term, not only zeros
    assert!(
        nonzero_r >= 4,
        "only {nonzero_r} SEMs with a nonzero r_t coefficient"
    );
}

/// Simulates the planted chain g3 → g2 → g1 → g0 → r (g4, g5 autonomous distractors, one
/// correlated with g3 through a common action), 150 episodes × 120 steps.
fn chain_data(seed: u64) -> LaggedData {
    let (d, episodes, len) = (6usize, 150usize, 120usize);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut n = || -> f64 { StandardNormal.sample(&mut rng) };
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 2 * d + 3];
    let mut ep = Vec::new();
    for e in 0..episodes {
        let mut g = [0.0f64; 6];
        let (mut a, mut r) = (0.0, 0.0);
        for t in 0..len {
            let a_new = n();
            let r_new = 0.8 * g[0] + 0.3 * a + 0.5 * n();
            let g_new = [
                0.5 * g[0] + 0.7 * g[1] + n(),
                0.5 * g[1] + 0.7 * g[2] + n(),
                0.5 * g[2] + 0.7 * g[3] + n(),
                0.6 * g[3] + 0.5 * a + n(),
                0.7 * g[4] + 0.5 * a + n(),
                0.6 * g[5] + n(),
            ];
            if t > 0 {
                // lagged row: g@-1 (d), a@-1, r@-1, g@0 (d), r@0
                for i in 0..d {
                    cols[i].push(g[i]);
                    cols[d + 2 + i].push(g_new[i]);
                }
                cols[d].push(a);
                cols[d + 1].push(r);
                cols[2 * d + 2].push(r_new);
                ep.push(e as u32);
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
    let raw: Vec<f64> = cols.concat();
    LaggedData::new(vars, raw, ep, d, 1, None).unwrap()
}

#[test]
fn multi_horizon_route_finds_the_far_end_of_a_chain() {
    // g3 is 3 hops from r: its RTG coefficient at γ = 0.5 is 0.8·0.7³·γ³ ≈ 0.034, but its
    // horizon-3 coefficient 0.8·0.7³ ≈ 0.27 stands ≈ 8 clustered standard errors out at
    // n ≈ 18k (residual sd ≈ 2, sd(g3 | rest) ≈ 1, within-episode inflation ≈ 2, 150 episodes): the route must return
    // exactly g^min = {0, 1, 2, 3}, never the distractors g4 (which shares the action with g3)
    // or g5; Holm at 0.05 over 6 × 6 tests bounds that failure's probability by 0.05 per seed,
    // so 3 fixed seeds all pass unless the route is wrong.
    let params = LassoParams::new()
        .selection(Selection::CrossValidation {
            folds: 5,
            seed: 1,
            one_se: false,
        })
        .check()
        .unwrap();
    for seed in 0..3 {
        let data = chain_data(seed);
        let hc = direct_credit_horizons(
            &data,
            6,
            &params,
            HorizonScreen::LassoThenCluster { alpha: 0.05 },
        )
        .unwrap();
        assert_eq!(hc.latents, vec![0, 1, 2, 3], "seed {seed}: {:?}", hc.tests);
        assert_eq!(hc.first_horizon(6)[3], Some(3), "seed {seed}");
        // the default's joint test (one χ²_6 per latent, Holm over the ≤ 6 latents): the same
        // set; its signal is the per-horizon one summed, so it is at least as strong
        let joint = direct_credit_default(&data, seed).unwrap();
        assert_eq!(
            joint.latents,
            vec![0, 1, 2, 3],
            "seed {seed}: {:?}",
            joint.tests
        );
        assert!(joint.tests.iter().all(|t| t.horizon.is_none()));
        // without a test the union of the Lasso supports can only add latents (it is the
        // screen the tests start from): it contains g^min
        let union = direct_credit_horizons(&data, 6, &params, HorizonScreen::None).unwrap();
        assert!(
            [0, 1, 2, 3].iter().all(|i| union.latents.contains(i)),
            "seed {seed}: {:?}",
            union.latents
        );
        assert!(union.tests.is_empty());
    }
}
