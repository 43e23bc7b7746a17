//! G² on discrete data: a hand-computed table, the per-stratum dof adjustment, the contract,
//! calibration under the null, discretization and the errors for non-discrete columns.

mod common;

use adacred_causal::{CausalError, CiTest, G2, LaggedData, Var};
use common::{assert_contract, binomial_band, normals};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Rows with the given (x, y, z) triple repeated `count` times.
fn table(cells: &[((u32, u32, u32), usize)]) -> LaggedData {
    let (mut x, mut y, mut z) = (Vec::new(), Vec::new(), Vec::new());
    for &((a, b, c), k) in cells {
        for _ in 0..k {
            x.push(a as f64);
            y.push(b as f64);
            z.push(c as f64);
        }
    }
    let n = x.len();
    LaggedData::new(
        vec![Var::a(0, -1), Var::g(0, 0), Var::g(0, -1)],
        [x, y, z].concat(),
        vec![0; n],
        1,
        1,
        Some(2),
    )
    .unwrap()
}

#[test]
fn hand_computed_table_and_dof_adjustment() {
    // Stratum z = 0: [[10, 20], [30, 40]] (rows x, columns y); n = 100, margins 30/70, 40/60,
    // expected [[12, 18], [28, 42]]:
    // G² = 2 (10 ln(10/12) + 20 ln(20/18) + 30 ln(30/28) + 40 ln(40/42)) = 0.804349...
    let want = 2.0
        * (10.0 * (10.0f64 / 12.0).ln()
            + 20.0 * (20.0f64 / 18.0).ln()
            + 30.0 * (30.0f64 / 28.0).ln()
            + 40.0 * (40.0f64 / 42.0).ln());
    assert!((want - 0.804349).abs() < 1e-6);
    let s0 = [
        ((0, 0, 0), 10),
        ((0, 1, 0), 20),
        ((1, 0, 0), 30),
        ((1, 1, 0), 40),
    ];
    let data = table(&s0);
    let g2 = G2::new(&data).unwrap();
    let r = g2.test(Var::a(0, -1), Var::g(0, 0), &[]).unwrap();
    assert!((r.statistic - want).abs() < 1e-12);
    assert_eq!(r.dof, 1.0);
    let p = ChiSquared::new(1.0).unwrap().sf(want);
    assert!((r.p_value - p).abs() < 1e-14 && (r.effect - want / 200.0).abs() < 1e-15);

    // Add stratum z = 1 where x is always 0: its table has a zero row margin, so it adds
    // (1 − 1)(2 − 1) = 0 dof and G² = 0; unadjusted dof would be 2.
    let mut cells = s0.to_vec();
    cells.extend([((0, 0, 1), 15), ((0, 1, 1), 25)]);
    let data = table(&cells);
    let g2 = G2::new(&data).unwrap();
    let r = g2
        .test(Var::a(0, -1), Var::g(0, 0), &[Var::g(0, -1)])
        .unwrap();
    assert!((r.statistic - want).abs() < 1e-12);
    assert_eq!(r.dof, 1.0);
    // A single level everywhere: dof 0, p = 1 (defined).
    let data = table(&[((0, 0, 0), 5), ((0, 1, 0), 7)]);
    let r = G2::new(&data)
        .unwrap()
        .test(Var::a(0, -1), Var::g(0, 0), &[])
        .unwrap();
    assert_eq!((r.dof, r.p_value, r.statistic), (0.0, 1.0, 0.0));
}

fn discrete_null(n: usize, seed: u64) -> LaggedData {
    // z ∈ {0,1}; x ∈ {0,1,2} and y ∈ {0,1,2} each depend on z only.
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cols: Vec<Vec<f64>> = (0..4).map(|_| Vec::with_capacity(n)).collect();
    for _ in 0..n {
        let z = rng.random_range(0..2u32);
        let x = if rng.random_bool(0.3 + 0.4 * z as f64) {
            2
        } else {
            rng.random_range(0..2u32)
        };
        let y = if rng.random_bool(0.6 - 0.3 * z as f64) {
            0
        } else {
            rng.random_range(1..3u32)
        };
        let w = rng.random_range(0..3u32);
        for (c, v) in cols.iter_mut().zip([x, y, z, w]) {
            c.push(v as f64);
        }
    }
    LaggedData::new(
        vec![Var::a(0, -1), Var::g(0, 0), Var::g(0, -1), Var::g(1, -1)],
        cols.concat(),
        vec![0; n],
        2,
        1,
        Some(3),
    )
    .unwrap()
}

#[test]
fn contract_holds() {
    let data = discrete_null(500, 1);
    let g2 = G2::new(&data).unwrap();
    let z = [Var::g(0, -1), Var::g(1, -1)];
    assert_contract(&g2, Var::a(0, -1), Var::g(0, 0), &z, Var::r(0), 1e-12);
    assert_contract(
        &g2,
        Var::g(1, -1),
        Var::g(0, 0),
        &z[..1],
        Var::a(2, -1),
        1e-12,
    );
}

/// 2000 seeded null trials (x ⟂ y | z, n = 600, 3×3 tables in 2 strata, ≥ 30 expected per
/// cell so the χ² approximation holds): rejections at α = 0.05 inside the central 99.9% band
/// of Binomial(2000, 0.05).
#[test]
fn null_rejection_rate_is_inside_the_binomial_band() {
    let trials = 2000u64;
    let (lo, hi) = binomial_band(trials, 0.05);
    let mut rej = 0u64;
    for t in 0..trials {
        let data = discrete_null(600, 500 + t);
        let r = G2::new(&data)
            .unwrap()
            .test(Var::a(0, -1), Var::g(0, 0), &[Var::g(0, -1)])
            .unwrap();
        rej += (r.p_value <= 0.05) as u64;
    }
    assert!((lo..=hi).contains(&rej), "g2: {rej} not in [{lo}, {hi}]");
}

#[test]
fn continuous_columns_need_discretization() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let n = 400;
    let x = normals(&mut rng, n);
    let e = normals(&mut rng, n);
    let y: Vec<f64> = x.iter().zip(&e).map(|(a, b)| a + 0.5 * b).collect();
    let data = LaggedData::new(
        vec![Var::g(0, -1), Var::g(0, 0)],
        [x, y].concat(),
        vec![0; n],
        1,
        0,
        None,
    )
    .unwrap();
    match G2::new(&data)
        .unwrap()
        .test(Var::g(0, -1), Var::g(0, 0), &[])
    {
        // the message names the column and what a CLI user can do (a flag), not a Rust API
        Err(CausalError::Data(m)) => assert!(
            m.contains("g0@-1") && m.contains("--test fisher-z") && !m.contains("::"),
            "{m}"
        ),
        other => panic!("{other:?}"),
    }
    let g2 = G2::discretized(&data, 4).unwrap();
    assert_eq!(g2.levels(Var::g(0, 0)).unwrap(), 4);
    let r = g2.test(Var::g(0, -1), Var::g(0, 0), &[]).unwrap();
    assert_eq!(r.dof, 9.0);
    assert!(r.p_value < 1e-20, "{r:?}");
    assert!(G2::discretized(&data, 1).is_err());
}
