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

/// E6 (docs/THEORY.md): g_{1,t} = g_{0,t-1}² + ε with g_0 ~ N(0, 1). The linear projection of g_0²
/// on g_0 is zero (E[g³] = 0), so Fisher-z's population partial correlation is 0 and it misses
/// the edge (at this seed p > 0.05; at any seed with probability 0.95); RCoT finds it.
/// n = 1000, seed 6, conditioning on the rest of the lagged slice {g1@-1, r@-1}.
#[test]
fn e6_quadratic_effect_missed_by_fisher_z_found_by_rcit() {
    let n = 1000;
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let g0 = normals(&mut rng, n);
    let g1 = normals(&mut rng, n);
    let r = normals(&mut rng, n);
    let e = normals(&mut rng, n);
    let y: Vec<f64> = (0..n).map(|i| g0[i] * g0[i] + 0.5 * e[i]).collect();
    let data = lagged(
        vec![
            (Var::g(0, -1), g0),
            (Var::g(1, -1), g1),
            (Var::r(-1), r),
            (Var::g(1, 0), y),
        ],
        2,
        0,
    );
    let z = [Var::g(1, -1), Var::r(-1)];
    let fz = FisherZ::new(&data)
        .unwrap()
        .test(Var::g(0, -1), Var::g(1, 0), &z)
        .unwrap();
    let rc = Rcit::new(&data, RcitParams::default())
        .unwrap()
        .test(Var::g(0, -1), Var::g(1, 0), &z)
        .unwrap();
    assert!(fz.p_value > 0.05, "fisher-z p = {}", fz.p_value);
    assert!(rc.p_value < 1e-6, "rcit p = {}", rc.p_value);
    // And RCoT does not flag the true non-edge g1@-1 -> g1@0 at this seed.
    let rc0 = Rcit::new(&data, RcitParams::default())
        .unwrap()
        .test(Var::g(1, -1), Var::g(1, 0), &[Var::g(0, -1), Var::r(-1)])
        .unwrap();
    assert!(rc0.p_value > 0.01, "rcit non-edge p = {}", rc0.p_value);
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
