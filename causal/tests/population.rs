//! The population oracle: Lyapunov solution, regression coefficients = structural weights,
//! zeros of the full-conditional partial correlations = zeros of the weights, faithfulness
//! margin, agreement with sampled covariances, and the CI-test contract.

mod common;

use adacred_causal::population::solve_discrete_lyapunov;
use adacred_causal::{
    CausalError, CiTest, LinearGaussianSem, LinearGaussianSemData, Masks, PopulationOracle, Var,
};
use common::{assert_contract, random_sem};
use nalgebra::DMatrix;

/// Random generic SEMs over a range of shapes (with and without r→g edges, m = 0..2).
fn sems() -> Vec<LinearGaussianSem> {
    let mut out = Vec::new();
    for seed in 0..24u64 {
        let d = 1 + (seed as usize % 6);
        let m = seed as usize % 3;
        let density = [0.25, 0.5, 0.8][seed as usize % 3];
        out.push(random_sem(d, m, density, 100 + seed));
    }
    out
}

#[test]
fn regression_coefficients_equal_the_structural_weights_to_1e_9() {
    for sem in sems() {
        let pop = sem.population().unwrap();
        for &y in pop.targets() {
            let beta = pop.regression_coefficients(y).unwrap();
            let w = sem.structural_weights(y).unwrap();
            assert_eq!(beta.len(), w.len());
            for ((vb, b), (vw, ww)) in beta.iter().zip(&w) {
                assert_eq!(vb, vw);
                assert!((b - ww).abs() < 1e-9, "{y} on {vb}: {b} vs weight {ww}");
            }
        }
    }
}

#[test]
fn full_conditional_zeros_coincide_with_the_support_of_the_weights() {
    let mut edges = 0;
    let mut non_edges = 0;
    for sem in sems() {
        let oracle = PopulationOracle::new(&sem).unwrap();
        let pop = oracle.population().unwrap();
        let masks: Masks = sem.masks();
        assert_eq!(pop.masks(), &masks);
        let lag = pop.lagged().to_vec();
        for &y in pop.targets() {
            let rho = pop.full_conditional(y).unwrap();
            let via_trait = oracle.full_conditional(y, &lag).unwrap();
            for ((x, r), res) in rho.iter().zip(&via_trait) {
                let edge = pop.is_edge(*x, y);
                if edge {
                    edges += 1;
                    // Generic weights: far from the threshold.
                    assert!(r.abs() > 1e-4, "edge {x} -> {y} has rho {r}");
                    assert_eq!(res.p_value, 0.0);
                } else {
                    non_edges += 1;
                    assert!(r.abs() < 1e-12, "non-edge {x} -> {y} has rho {r}");
                    assert_eq!(res.p_value, 1.0);
                }
                assert_eq!(res.effect, *r);
            }
        }
    }
    assert!(
        edges > 50 && non_edges > 50,
        "{edges} edges, {non_edges} non-edges"
    );
}

#[test]
fn faithfulness_margin_is_the_weakest_true_edge() {
    for sem in sems() {
        let pop = sem.population().unwrap();
        let margin = pop.faithfulness_margin().unwrap();
        let mut min = f64::INFINITY;
        for &y in pop.targets() {
            for (x, r) in pop.full_conditional(y).unwrap() {
                if pop.is_edge(x, y) {
                    min = min.min(r.abs());
                }
            }
        }
        match margin {
            None => assert_eq!(sem.masks().n_edges(), 0),
            Some(m) => {
                assert_eq!(m.margin, min);
                assert!(pop.is_edge(m.parent, m.child));
                assert_eq!(m.conditioning_size, pop.lagged().len() - 1);
                let n1 = m.fisher_z_sample_size(0.05, 0.8).unwrap();
                let n2 = m.fisher_z_sample_size(0.01, 0.95).unwrap();
                assert!(n2 > n1, "stricter level and higher power need more samples");
            }
        }
    }
}

#[test]
fn joint_covariance_satisfies_the_structural_equations() {
    for sem in sems() {
        let pop = sem.population().unwrap();
        let s = sem.stationary_covariance();
        let sys = sem.augmented();
        let res = s - &sys.a * s * sys.a.transpose() - &sys.q;
        assert!(res.amax() < 1e-10 * s.amax().max(1.0));
        // Cov(Y, L) = β Σ_LL for every target, and Var(Y) = βᵀΣ_LLβ + noise.
        let lag = pop.lagged();
        let vars = pop.variables();
        let idx = |v: &Var| vars.iter().position(|c| c == v).unwrap();
        let c = pop.covariance();
        for (t, &y) in pop.targets().iter().enumerate() {
            let w: Vec<f64> = sem
                .structural_weights(y)
                .unwrap()
                .iter()
                .map(|p| p.1)
                .collect();
            let mut var_fit = 0.0;
            for (a, va) in lag.iter().enumerate() {
                let cy: f64 = lag
                    .iter()
                    .zip(&w)
                    .map(|(vb, wb)| wb * c[(idx(va), idx(vb))])
                    .sum();
                assert!((cy - c[(idx(&y), idx(va))]).abs() < 1e-10);
                var_fit += w[a] * cy;
            }
            let noise = if t < sem.d() {
                sem.noise_g()[t]
            } else {
                sem.noise_r()
            };
            assert!((c[(idx(&y), idx(&y))] - var_fit - noise).abs() < 1e-10);
        }
        // The time-0 actions are independent of everything else.
        for k in 0..sem.m() {
            let a0 = Var::a(k, 0);
            for v in vars.iter().filter(|v| **v != a0) {
                assert_eq!(c[(idx(&a0), idx(v))], 0.0);
            }
        }
    }
}

/// Sampled covariances converge to the exact one. Tolerance: each entry's standard error for a
/// stationary Gaussian process is ≤ √(σ_ii σ_jj) · √(τ / n) with τ = (1 + ρ)/(1 − ρ) the
/// integrated autocorrelation time bound of an AR(1) with spectral radius ρ; we allow 6 SE.
#[test]
fn sampled_covariance_converges_to_the_population_covariance() {
    let sem = random_sem(4, 2, 0.5, 5);
    let pop = sem.population().unwrap();
    let n = 100_000;
    let data = sem.sample_lagged(n, 12).unwrap();
    let sample = data.covariance().unwrap();
    let rho = sem.spectral_radius();
    let tau = (1.0 + rho) / (1.0 - rho);
    let vars = pop.variables();
    let c = pop.covariance();
    for (a, &va) in data.columns().iter().enumerate() {
        for (b, &vb) in data.columns().iter().enumerate() {
            let (ia, ib) = (
                vars.iter().position(|&v| v == va).unwrap(),
                vars.iter().position(|&v| v == vb).unwrap(),
            );
            let se = (c[(ia, ia)] * c[(ib, ib)]).sqrt() * (tau / n as f64).sqrt();
            let diff = (sample[(a, b)] - c[(ia, ib)]).abs();
            assert!(
                diff < 6.0 * se,
                "{va},{vb}: sample {} vs exact {}",
                sample[(a, b)],
                c[(ia, ib)]
            );
        }
    }
}

#[test]
fn oracle_obeys_the_ci_contract() {
    let sem = random_sem(3, 1, 0.6, 9);
    let oracle = PopulationOracle::new(&sem).unwrap();
    let z = [Var::g(1, -1), Var::a(0, -1), Var::r(-1)];
    assert_contract(
        &oracle,
        Var::g(0, -1),
        Var::g(2, 0),
        &z,
        Var::g(5, -1),
        1e-12,
    );
    assert_contract(
        &oracle,
        Var::r(0),
        Var::g(0, 0),
        &z[..2],
        Var::a(4, -1),
        1e-12,
    );
    assert!(oracle.clone().with_threshold(1.5).is_err());
    assert_eq!(oracle.name(), "oracle-pop");
}

/// A hand-checked case: the chain g1 → g0 → r (g1 autoregressive) screens g1@-1 off from r@0
/// given g0@-1; g1@0 and r@0 are dependent marginally (both track the correlated pair
/// g1@-1, g0@-1) and independent given the whole lagged slice (siblings of slice t-1).
#[test]
fn chain_screening_off_is_exact() {
    let sem = LinearGaussianSem::new(LinearGaussianSemData {
        g_to_g: vec![vec![0.5, 0.7], vec![0.0, 0.6]],
        a_to_g: vec![vec![], vec![]],
        r_to_g: vec![0.0, 0.0],
        g_to_r: vec![1.0, 0.0],
        a_to_r: vec![],
        noise_g: vec![1.0, 1.0],
        noise_r: 1.0,
        action_cov: None,
    })
    .unwrap();
    let pop = sem.population().unwrap();
    let r0 = Var::r(0);
    assert!(
        pop.partial_correlation(Var::g(1, -1), r0, &[Var::g(0, -1)])
            .unwrap()
            .abs()
            < 1e-14
    );
    assert!(
        pop.partial_correlation(Var::g(1, -1), r0, &[])
            .unwrap()
            .abs()
            > 0.1
    );
    // Marginally open: r@0 ← g0@-1 ← g1@-2 → g1@-1 → g1@0.
    assert!(
        pop.partial_correlation(Var::g(1, 0), r0, &[])
            .unwrap()
            .abs()
            > 0.01
    );
    // ... and closed given the whole lagged slice.
    let lag = pop.lagged().to_vec();
    assert!(
        pop.partial_correlation(Var::g(1, 0), r0, &lag)
            .unwrap()
            .abs()
            < 1e-14
    );
}

#[test]
fn lyapunov_matches_kronecker_solution_for_the_augmented_system() {
    let sem = random_sem(3, 1, 0.7, 2);
    let sys = sem.augmented();
    let p = sys.a.nrows();
    let lhs = DMatrix::<f64>::identity(p * p, p * p) - sys.a.kronecker(&sys.a);
    let v = lhs
        .lu()
        .solve(&DMatrix::from_column_slice(p * p, 1, sys.q.as_slice()))
        .unwrap();
    let s = solve_discrete_lyapunov(&sys.a, &sys.q).unwrap();
    for (x, y) in s.iter().zip(v.iter()) {
        assert!((x - y).abs() < 1e-10);
    }
    assert_eq!(&s, sem.stationary_covariance());
}

#[test]
fn unknown_targets_are_named() {
    let sem = random_sem(2, 1, 0.5, 1);
    let pop = sem.population().unwrap();
    match pop.full_conditional(Var::g(0, -1)) {
        Err(CausalError::UnknownVariable { var, .. }) => assert_eq!(var, Var::g(0, -1)),
        other => panic!("{other:?}"),
    }
    assert!(pop.regression_coefficients(Var::g(4, 0)).is_err());
    assert!(sem.structural_weights(Var::a(0, 0)).is_err());
    let e = pop
        .partial_correlation(Var::g(9, 0), Var::r(0), &[])
        .unwrap_err();
    assert!(e.to_string().contains("g9@0"));
}

/// A stationary window of two slices is the two-slice joint with times shifted by one.
#[test]
fn stationary_window_agrees_with_the_two_slice_joint() {
    use adacred_causal::{WindowCovariance, WindowStart};
    for sem in sems().into_iter().take(8) {
        let pop = sem.population().unwrap();
        let w = WindowCovariance::new(&sem, 1, WindowStart::Stationary).unwrap();
        let (pv, wv) = (pop.variables(), w.variables());
        for (a, va) in pv.iter().enumerate() {
            for (b, vb) in pv.iter().enumerate() {
                let ia = wv.iter().position(|v| *v == va.shifted(1)).unwrap();
                let ib = wv.iter().position(|v| *v == vb.shifted(1)).unwrap();
                let (x, y) = (pop.covariance()[(a, b)], w.covariance()[(ia, ib)]);
                assert!(
                    (x - y).abs() < 1e-12 * (1.0 + x.abs()),
                    "{va},{vb}: {x} vs {y}"
                );
            }
        }
    }
}

/// On the window from independent roots (the unrolled DAG from time 0): the Markov property
/// (slice t ⟂ slices < t-1 | slice t-1, exactly) and FullCI support = weights at every t ≥ 1.
#[test]
fn root_window_is_markov_and_edges_match_the_weights() {
    use adacred_causal::{WindowCovariance, WindowStart};
    for sem in sems().into_iter().take(12) {
        let h = 3i64;
        let w = WindowCovariance::new(&sem, h as usize, WindowStart::Roots).unwrap();
        let pop = sem.population().unwrap();
        for t in 1..=h {
            let prev: Vec<Var> = pop.lagged().iter().map(|v| v.shifted(t)).collect();
            for &y0 in pop.targets() {
                let y = y0.shifted(t);
                for &x in &prev {
                    let z: Vec<Var> = prev.iter().copied().filter(|&c| c != x).collect();
                    let r = w.partial_correlation(x, y, &z).unwrap();
                    let edge = pop.is_edge(x.shifted(-t), y0);
                    assert_eq!(r.abs() > 1e-9, edge, "t={t} {x} -> {y}: rho {r}");
                }
                for u in 0..t - 1 {
                    for x in pop.lagged().iter().map(|v| v.shifted(u + 1)) {
                        let r = w.partial_correlation(x, y, &prev).unwrap();
                        assert!(
                            r.abs() < 1e-12,
                            "Markov: {x} vs {y} given slice {}: {r}",
                            t - 1
                        );
                    }
                }
            }
        }
        let oracle = PopulationOracle::from_window(&w);
        assert!(oracle.population().is_none());
        let z = [Var::g(0, 1), Var::r(1)];
        assert_contract(&oracle, Var::g(0, 2), Var::r(3), &z, Var::g(0, 9), 1e-12);
    }
}
