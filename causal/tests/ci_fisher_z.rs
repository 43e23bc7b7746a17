//! Fisher-z and Student-t partial-correlation tests: agreement with an independent
//! least-squares computation, the shared contract, numerics at the edges, calibration under
//! the null, and consistency of FullCI on a generic linear-Gaussian SEM.

mod common;

use adacred_causal::{
    CausalError, CiTest, Correction, FisherZ, LaggedData, StudentT, Var, multitest,
};
use common::{assert_contract, binomial_band, lagged, normals, random_sem};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

/// Residuals of the least-squares fit (with intercept) of `y` on the columns `z`, by SVD.
fn residuals(y: &[f64], z: &[&[f64]]) -> Vec<f64> {
    let n = y.len();
    let x = DMatrix::from_fn(
        n,
        z.len() + 1,
        |i, j| if j == 0 { 1.0 } else { z[j - 1][i] },
    );
    let yv = DVector::from_column_slice(y);
    let beta = x.clone().svd(true, true).solve(&yv, 1e-14).unwrap();
    (yv - x * beta).iter().copied().collect()
}

fn corr(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let sab: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let saa: f64 = a.iter().map(|x| (x - ma) * (x - ma)).sum();
    let sbb: f64 = b.iter().map(|y| (y - mb) * (y - mb)).sum();
    sab / (saa * sbb).sqrt()
}

/// (ρ, z p-value, t p-value) computed independently: two least-squares fits, the correlation
/// of their residuals, then Fisher's z with the statrs normal and t with statrs Student-t.
fn independent(data: &LaggedData, x: Var, y: Var, z: &[Var]) -> (f64, f64, f64) {
    let zc: Vec<&[f64]> = z.iter().map(|&v| data.column(v).unwrap()).collect();
    let rx = residuals(data.column(x).unwrap(), &zc);
    let ry = residuals(data.column(y).unwrap(), &zc);
    let r = corr(&rx, &ry);
    let n = data.n() as f64;
    let k = z.len() as f64;
    let zstat = (n - k - 3.0).sqrt() * r.atanh();
    let pz = 2.0 * Normal::standard().sf(zstat.abs());
    let dof = n - k - 2.0;
    let t = r * (dof / (1.0 - r * r)).sqrt();
    let pt = 2.0 * StudentsT::new(0.0, 1.0, dof).unwrap().sf(t.abs());
    (r, pz, pt)
}

#[test]
fn p_values_match_independent_least_squares_to_1e_10() {
    let sem = random_sem(4, 2, 0.4, 11);
    let data = sem.sample_lagged(400, 5).unwrap();
    let fz = FisherZ::new(&data).unwrap();
    let st = StudentT::new(&data).unwrap();
    let lag = data.lagged();
    let mut checked = 0;
    for &y in &data.targets() {
        for (k, &x) in lag.iter().enumerate() {
            // Z: the full lagged set minus x, and a smaller subset (every other variable).
            let full: Vec<Var> = lag.iter().copied().filter(|&c| c != x).collect();
            let half: Vec<Var> = full.iter().copied().skip(k % 2).step_by(2).collect();
            for z in [full, half, vec![]] {
                let (r, pz, pt) = independent(&data, x, y, &z);
                let a = fz.test(x, y, &z).unwrap();
                let b = st.test(x, y, &z).unwrap();
                assert!((a.effect - r).abs() < 1e-10, "{x} {y}: {} vs {r}", a.effect);
                assert!(
                    (a.p_value - pz).abs() < 1e-10,
                    "{x} {y}: {} vs {pz}",
                    a.p_value
                );
                assert!(
                    (b.p_value - pt).abs() < 1e-10,
                    "{x} {y}: {} vs {pt}",
                    b.p_value
                );
                assert_eq!(a.dof, (400 - z.len() - 3) as f64);
                assert_eq!(b.dof, (400 - z.len() - 2) as f64);
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 5 * 7 * 3);
}

#[test]
fn full_conditional_is_one_factorization_with_the_same_answers() {
    let sem = random_sem(6, 2, 0.3, 3);
    let data = sem.sample_lagged(300, 9).unwrap();
    let fz = FisherZ::new(&data).unwrap();
    let st = StudentT::new(&data).unwrap();
    let lag = data.lagged();
    for test in [&fz as &dyn CiTest, &st] {
        for &y in &data.targets() {
            let fc = test.full_conditional(y, &lag).unwrap();
            for (&x, r) in lag.iter().zip(&fc) {
                let z: Vec<Var> = lag.iter().copied().filter(|&c| c != x).collect();
                let one = test.test(x, y, &z).unwrap();
                assert!((one.effect - r.effect).abs() < 1e-10);
                assert!((one.p_value - r.p_value).abs() < 1e-10);
                assert_eq!(one.dof, r.dof);
            }
        }
    }
}

#[test]
fn contract_holds_for_fisher_z_and_student_t() {
    let sem = random_sem(3, 1, 0.5, 21);
    let data = sem.sample_lagged(200, 1).unwrap();
    let fz = FisherZ::new(&data).unwrap();
    let st = StudentT::new(&data).unwrap();
    let z = [Var::g(1, -1), Var::a(0, -1), Var::r(-1)];
    for t in [&fz as &dyn CiTest, &st] {
        assert_contract(t, Var::g(0, -1), Var::g(2, 0), &z, Var::g(7, -1), 1e-12);
        assert_contract(t, Var::r(0), Var::g(2, -1), &z[..1], Var::a(3, 0), 1e-12);
    }
}

#[test]
fn numerics_at_the_edges_are_typed_or_defined() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let n = 30;
    let x = normals(&mut rng, n);
    let w = normals(&mut rng, n);
    let y: Vec<f64> = x.iter().zip(&w).map(|(a, b)| a + 1e-9 * b).collect(); // |ρ| → 1
    let c = vec![3.5; n]; // constant
    let s: Vec<f64> = x.iter().zip(&w).map(|(a, b)| a - 2.0 * b).collect(); // s = x − 2w
    let data = lagged(
        vec![
            (Var::g(0, -1), x),
            (Var::g(1, -1), w),
            (Var::g(2, -1), s),
            (Var::r(-1), c),
            (Var::g(0, 0), y),
        ],
        3,
        0,
    );
    let fz = FisherZ::new(&data).unwrap();
    let st = StudentT::new(&data).unwrap();
    for t in [&fz as &dyn CiTest, &st] {
        // |ρ| → 1: defined, finite statistic, p = 0 (or tiny).
        let r = t.test(Var::g(0, -1), Var::g(0, 0), &[]).unwrap();
        assert!(r.statistic.is_finite() && r.p_value < 1e-12 && r.effect > 0.999_999);
        // Constant column: Data error naming it.
        match t.test(Var::r(-1), Var::g(0, 0), &[]) {
            Err(CausalError::Data(m)) => assert!(m.contains("r@-1"), "{m}"),
            other => panic!("{other:?}"),
        }
        // Y (nearly) determined by (Z, X): defined, ρ → ±1 (s = x − 2w ≈ y − 2w).
        let r = t
            .test(Var::g(0, 0), Var::g(2, -1), &[Var::g(1, -1)])
            .unwrap();
        assert!(r.statistic.is_finite() && r.effect.abs() > 0.999_999 && r.p_value < 1e-12);
        // Collinear conditioning set {x, w, s}: error naming the dependent member.
        let e = t
            .full_conditional(Var::g(0, 0), &[Var::g(0, -1), Var::g(1, -1), Var::g(2, -1)])
            .unwrap_err();
        assert!(
            matches!(e, CausalError::Numerical(_)) && e.to_string().contains("g2@-1"),
            "{e}"
        );
        // X a linear function of Z: error naming X.
        let e = t
            .test(Var::g(2, -1), Var::g(0, 0), &[Var::g(0, -1), Var::g(1, -1)])
            .unwrap_err();
        assert!(e.to_string().contains("g2@-1"), "{e}");
    }
    // n <= |Z| + 3: a typed error naming the sample size.
    let tiny = lagged(
        vec![
            (Var::g(0, -1), vec![0.1, 0.5, -0.3, 0.9]),
            (Var::g(1, -1), vec![1.0, -0.2, 0.4, 0.0]),
            (Var::g(0, 0), vec![0.3, 0.2, -0.5, 0.7]),
        ],
        2,
        0,
    );
    let fz = FisherZ::new(&tiny).unwrap();
    let e = fz
        .test(Var::g(0, -1), Var::g(0, 0), &[Var::g(1, -1)])
        .unwrap_err();
    assert!(
        matches!(e, CausalError::Data(_)) && e.to_string().contains("n = 4"),
        "{e}"
    );
    // Student-t is defined down to n = |Z| + 3 (one dof).
    let st = StudentT::new(&tiny).unwrap();
    let r = st
        .test(Var::g(0, -1), Var::g(0, 0), &[Var::g(1, -1)])
        .unwrap();
    assert_eq!(r.dof, 1.0);
    assert!((0.0..=1.0).contains(&r.p_value));
}

/// Under H0 (X ⟂ Y | Z, Gaussian) the number of rejections at α = 0.05 in 2000 independent
/// seeded trials is Binomial(2000, 0.05) for an exact test; it must fall in the central 99.9%
/// band (statrs quantiles). Fisher-z is asymptotic: at n = 60, |Z| = 2 its size error is
/// O(1/n) ≈ 0.001, far inside the band's half-width (~0.016).
#[test]
fn null_rejection_rate_is_inside_the_binomial_band() {
    let trials = 2000u64;
    let n = 60;
    let (lo, hi) = binomial_band(trials, 0.05);
    let mut rej_z = 0u64;
    let mut rej_t = 0u64;
    for trial in 0..trials {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + trial);
        let z1 = normals(&mut rng, n);
        let z2 = normals(&mut rng, n);
        let ex = normals(&mut rng, n);
        let ey = normals(&mut rng, n);
        let x: Vec<f64> = (0..n).map(|i| 0.8 * z1[i] - 0.5 * z2[i] + ex[i]).collect();
        let y: Vec<f64> = (0..n).map(|i| -0.7 * z1[i] + 0.9 * z2[i] + ey[i]).collect();
        let data = lagged(
            vec![
                (Var::g(0, -1), x),
                (Var::g(1, -1), z1),
                (Var::g(2, -1), z2),
                (Var::g(0, 0), y),
            ],
            3,
            0,
        );
        let z = [Var::g(1, -1), Var::g(2, -1)];
        let fz = FisherZ::new(&data).unwrap();
        let st = StudentT::new(&data).unwrap();
        rej_z += (fz.test(Var::g(0, -1), Var::g(0, 0), &z).unwrap().p_value <= 0.05) as u64;
        rej_t += (st.test(Var::g(0, -1), Var::g(0, 0), &z).unwrap().p_value <= 0.05) as u64;
    }
    assert!(
        (lo..=hi).contains(&rej_z),
        "fisher-z: {rej_z} not in [{lo}, {hi}]"
    );
    assert!(
        (lo..=hi).contains(&rej_t),
        "student-t: {rej_t} not in [{lo}, {hi}]"
    );
}

/// FullCI with Fisher-z + Holm at a sample size the population oracle's faithfulness margin
/// says is ample (power ≥ 1 − 1e-6 per edge) recovers the masks exactly. The margin's
/// Fisher-z sample-size formula gives n for power 0.999999 at α = 1e-6; we use 4× that.
#[test]
fn full_ci_recovers_the_masks_at_ample_n() {
    let sem = random_sem(5, 1, 0.35, 8);
    let pop = sem.population().unwrap();
    let margin = pop.faithfulness_margin().unwrap().unwrap();
    let n_needed = margin.fisher_z_sample_size(1e-6, 1.0 - 1e-6).unwrap();
    let n = (4 * n_needed).clamp(2_000, 200_000);
    let data = sem.sample_lagged(n, 77).unwrap();
    let fz = FisherZ::new(&data).unwrap();
    let lag = data.lagged();
    let mut p = Vec::new();
    let mut truth = Vec::new();
    for &y in &data.targets() {
        for (x, r) in lag.iter().zip(fz.full_conditional(y, &lag).unwrap()) {
            p.push(r.p_value);
            truth.push(pop.is_edge(*x, y));
        }
    }
    let dec = multitest(&p, Correction::Holm, 0.01).unwrap();
    assert_eq!(dec.rejected, truth, "n = {n}, margin = {margin:?}");
}

/// The blocked, parallel covariance behind FisherZ (and `LaggedData::covariance`) equals a
/// naive two-pass estimator (same formula, different summation order: agreement to 1e-12
/// relative), on a sample spanning several 8192-row blocks with large means (the two-pass
/// centering must survive an offset of 1e3).
#[test]
fn blocked_covariance_equals_the_reference() {
    let sem = random_sem(3, 1, 0.5, 4);
    let data = sem.sample_lagged(20_000, 3).unwrap();
    let shifted: Vec<f64> = data.raw().iter().map(|v| v + 1e3).collect();
    let data = LaggedData::new(
        data.columns().to_vec(),
        shifted,
        data.episodes().to_vec(),
        3,
        1,
        None,
    )
    .unwrap();
    let a = adacred_causal::ci::covariance::sample_covariance(&data).unwrap();
    assert_eq!(a, data.covariance().unwrap());
    let (n, p) = (data.n(), data.p());
    let col = |j: usize| &data.raw()[j * n..(j + 1) * n];
    let mean: Vec<f64> = (0..p)
        .map(|j| col(j).iter().sum::<f64>() / n as f64)
        .collect();
    let b = DMatrix::from_fn(p, p, |i, j| {
        let (ci, cj) = (col(i), col(j));
        (0..n)
            .map(|r| (ci[r] - mean[i]) * (cj[r] - mean[j]))
            .sum::<f64>()
            / (n - 1) as f64
    });
    assert!((&a - &b).amax() < 1e-12 * b.amax(), "{}", (&a - &b).amax());
    // Deterministic: the same call gives bit-identical output.
    assert_eq!(
        a,
        adacred_causal::ci::covariance::sample_covariance(&data).unwrap()
    );
}

/// Student-t is exact at any n ≥ |Z| + 3 under Gaussian H0: at n = 9 with |Z| = 4 (3 dof) the
/// rejection count over 2000 seeded trials is Binomial(2000, 0.05), inside the 99.9% band.
#[test]
fn student_t_is_calibrated_at_tiny_n() {
    let trials = 2000u64;
    let n = 9;
    let (lo, hi) = binomial_band(trials, 0.05);
    let mut rej = 0u64;
    for trial in 0..trials {
        let mut rng = ChaCha8Rng::seed_from_u64(7_000 + trial);
        let zs: Vec<Vec<f64>> = (0..4).map(|_| normals(&mut rng, n)).collect();
        let ex = normals(&mut rng, n);
        let ey = normals(&mut rng, n);
        let x: Vec<f64> = (0..n).map(|i| zs[0][i] - 0.5 * zs[3][i] + ex[i]).collect();
        let y: Vec<f64> = (0..n).map(|i| 0.7 * zs[1][i] + zs[2][i] + ey[i]).collect();
        let mut cols = vec![(Var::g(0, -1), x), (Var::g(0, 0), y)];
        for (k, z) in zs.into_iter().enumerate() {
            cols.push((Var::g(k + 1, -1), z));
        }
        let data = lagged(cols, 5, 0);
        let z: Vec<Var> = (1..5).map(|k| Var::g(k, -1)).collect();
        let r = StudentT::new(&data)
            .unwrap()
            .test(Var::g(0, -1), Var::g(0, 0), &z)
            .unwrap();
        assert_eq!(r.dof, 3.0);
        rej += (r.p_value <= 0.05) as u64;
    }
    assert!(
        (lo..=hi).contains(&rej),
        "student-t: {rej} not in [{lo}, {hi}]"
    );
}
