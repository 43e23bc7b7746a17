//! RCoT (random Fourier features): contract, seeding, calibration under the null, and E6 —
//! a quadratic effect that Fisher-z cannot see and the nonlinear test finds.

mod common;

use adacred_causal::{CiTest, FisherZ, Rcit, RcitParams, Var};
use common::{assert_contract, binomial_band, lagged, normals};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

fn chain_data(n: usize, seed: u64) -> adacred_causal::LaggedData {
    // z → x, z → y nonlinearly; w independent noise column.
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let z = normals(&mut rng, n);
    let w = normals(&mut rng, n);
    let ex = normals(&mut rng, n);
    let ey = normals(&mut rng, n);
    let x: Vec<f64> = (0..n).map(|i| z[i].tanh() + 0.5 * ex[i]).collect();
    let y: Vec<f64> = (0..n).map(|i| 0.8 * z[i] + 0.5 * ey[i]).collect();
    lagged(
        vec![
            (Var::g(0, -1), x),
            (Var::g(1, -1), z),
            (Var::r(-1), w),
            (Var::g(0, 0), y),
        ],
        2,
        0,
    )
}

#[test]
fn contract_and_seeding() {
    let data = chain_data(300, 1);
    let rcit = Rcit::new(&data, RcitParams::default()).unwrap();
    let z = [Var::g(1, -1), Var::r(-1)];
    assert_contract(&rcit, Var::g(0, -1), Var::g(0, 0), &z, Var::g(9, 0), 1e-12);
    assert_contract(
        &rcit,
        Var::r(-1),
        Var::g(0, 0),
        &z[..1],
        Var::a(0, -1),
        1e-12,
    );
    // Same seed ⇒ identical; another seed ⇒ other random features, other statistic.
    let again = Rcit::new(&data, RcitParams::default()).unwrap();
    let other = Rcit::new(
        &data,
        RcitParams {
            seed: 99,
            ..Default::default()
        },
    )
    .unwrap();
    let q = |t: &Rcit| t.test(Var::g(0, -1), Var::g(0, 0), &z[..1]).unwrap();
    assert_eq!(q(&rcit), q(&again));
    assert_ne!(q(&rcit).statistic, q(&other).statistic);
    // Too few rows, constant columns: typed errors naming the problem.
    let small = chain_data(8, 2);
    assert!(Rcit::new(&small, RcitParams::default()).is_err());
    let c = lagged(
        vec![
            (Var::g(0, -1), vec![1.0; 20]),
            (Var::g(0, 0), (0..20).map(f64::from).collect()),
        ],
        1,
        0,
    );
    let e = Rcit::new(&c, RcitParams::default())
        .unwrap()
        .test(Var::g(0, -1), Var::g(0, 0), &[])
        .unwrap_err();
    assert!(e.to_string().contains("g0@-1"), "{e}");
}

/// Type-I error at α = 0.05 over 2000 seeded trials of a nonlinear conditional null
/// (x = tanh(z) + e, y = 0.8 z + e', so x ⟂ y | z): the rejection count must lie in the
/// central 99.9% band of Binomial(2000, 0.05) (statrs quantiles). n = 400 with the RCoT
/// defaults (5 features for x and y, 100 for z).
#[test]
fn null_rejection_rate_is_inside_the_binomial_band() {
    let trials = 2000u64;
    let (lo, hi) = binomial_band(trials, 0.05);
    let mut rejections = 0u64;
    for trial in 0..trials {
        let data = chain_data(400, 10_000 + trial);
        let rcit = Rcit::new(
            &data,
            RcitParams {
                seed: trial,
                ..Default::default()
            },
        )
        .unwrap();
        let r = rcit
            .test(Var::g(0, -1), Var::g(0, 0), &[Var::g(1, -1)])
            .unwrap();
        rejections += (r.p_value <= 0.05) as u64;
    }
    assert!(
        (lo..=hi).contains(&rejections),
        "rcit: {rejections} rejections not in [{lo}, {hi}]"
    );
}

/// The E6 sample: g_{1,t} = g_{0,t-1}² + 0.5ε with g_0 ~ N(0, 1), plus an independent g1@-1
/// and r@-1 (the rest of the lagged slice), n rows from `seed`.
fn e6_sample(n: usize, seed: u64) -> adacred_causal::LaggedData {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g0 = normals(&mut rng, n);
    let g1 = normals(&mut rng, n);
    let r = normals(&mut rng, n);
    let e = normals(&mut rng, n);
    let y: Vec<f64> = (0..n).map(|i| g0[i] * g0[i] + 0.5 * e[i]).collect();
    lagged(
        vec![
            (Var::g(0, -1), g0),
            (Var::g(1, -1), g1),
            (Var::r(-1), r),
            (Var::g(1, 0), y),
        ],
        2,
        0,
    )
}

/// Seeds of the E6 rate test.
const E6_TRIALS: u64 = 100;

/// E6 (docs/THEORY.md): g_{1,t} = g_{0,t-1}² + 0.5ε with g_0 ~ N(0, 1). The linear projection of
/// g_0² on g_0 is zero (E[g³] = 0), so Fisher-z's population partial correlation is 0 and it is
/// not consistent for the edge: √n·r̂ → N(0, τ²) with τ² = E[x²(y − 1)²] / Var(y) =
/// (15 − 6 + 1 + 0.25) / 2.25 = 4.556, so at α = 0.05 it rejects with probability
/// P(|N(0, 1)| > 1.96/τ) = 0.359 at every n, and misses with probability 0.641 — a single
/// seed's miss says little, so the test asserts the *rate* over 100 seeds: inside the 99.9%
/// band of Binomial(100, p) for p in 0.359 ± 0.03 (the finite-n error of the limit at n = 1000;
/// proofs-tests/tests/e6_test_choice.rs measures it at n = 500 and 4000). RCoT finds the edge in
/// at least 97 of the 100 (a miss rate ≥ 3% would be a failure of consistency at this n).
/// Conditioning on the rest of the lagged slice {g1@-1, r@-1}.
#[test]
fn e6_quadratic_effect_missed_by_fisher_z_found_by_rcit() {
    let n = 1000;
    let (x, y) = (Var::g(0, -1), Var::g(1, 0));
    let z = [Var::g(1, -1), Var::r(-1)];
    let (mut fz_rej, mut rc_rej, mut null_rej) = (0u64, 0u64, 0u64);
    for seed in 0..E6_TRIALS {
        let data = e6_sample(n, 600 + seed);
        let fz = FisherZ::new(&data).unwrap().test(x, y, &z).unwrap();
        let params = RcitParams {
            seed,
            ..Default::default()
        };
        let rcit = Rcit::new(&data, params).unwrap();
        fz_rej += (fz.p_value <= 0.05) as u64;
        rc_rej += (rcit.test(x, y, &z).unwrap().p_value <= 0.05) as u64;
        // the true non-edge g1@-1 → g1@0 given {g0@-1, r@-1}
        let p0 = rcit
            .test(Var::g(1, -1), y, &[Var::g(0, -1), Var::r(-1)])
            .unwrap()
            .p_value;
        null_rej += (p0 <= 0.05) as u64;
    }
    let tau = (10.25f64 / 2.25).sqrt();
    let limit = 2.0
        * (1.0
            - statrs::distribution::ContinuousCDF::cdf(
                &statrs::distribution::Normal::standard(),
                1.959964 / tau,
            ));
    assert!((limit - 0.359).abs() < 0.001, "{limit}");
    let (lo, _) = binomial_band(E6_TRIALS, limit - 0.03);
    let (_, hi) = binomial_band(E6_TRIALS, limit + 0.03);
    println!(
        "E6 at n = {n}: Fisher-z rejects {fz_rej}/100 (band [{lo}, {hi}]), RCIT {rc_rej}/100, RCIT on the non-edge {null_rej}/100"
    );
    assert!(
        (lo..=hi).contains(&fz_rej),
        "Fisher-z: {fz_rej} ∉ [{lo}, {hi}]"
    );
    assert!(rc_rej >= 97, "RCIT found the edge in {rc_rej}/100");
    // the non-edge is a null: RCoT's rejections stay in the band of its level
    let (nlo, nhi) = binomial_band(E6_TRIALS, 0.05);
    assert!(
        (nlo..=nhi).contains(&null_rej),
        "RCIT on the non-edge: {null_rej} ∉ [{nlo}, {nhi}]"
    );
}

/// Power grows with n on a fixed nonlinear edge (x → y through sin), seeds fixed.
#[test]
fn power_grows_with_n() {
    let mut p_values = Vec::new();
    for n in [50, 200, 2000] {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let x = normals(&mut rng, n);
        let e = normals(&mut rng, n);
        let y: Vec<f64> = (0..n).map(|i| (2.0 * x[i]).sin() + e[i]).collect();
        let data = lagged(vec![(Var::g(0, -1), x), (Var::g(0, 0), y)], 1, 0);
        let r = Rcit::new(&data, RcitParams::default())
            .unwrap()
            .test(Var::g(0, -1), Var::g(0, 0), &[])
            .unwrap();
        p_values.push(r.p_value);
    }
    assert!(p_values[2] < 1e-10, "{p_values:?}");
    assert!(
        p_values[2] <= p_values[1] && p_values[1] <= p_values[0],
        "{p_values:?}"
    );
}
