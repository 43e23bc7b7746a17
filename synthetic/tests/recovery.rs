//! Structural weights are what regression on the full lagged set recovers (docs/THEORY.md,
//! corrected Theorem 2: in the linear-Gaussian model the partial regression coefficient of Y on
//! X given L_{t-1} \ {X} is the structural weight).
//!
//! Tolerance: every coefficient (on and off the masks) must lie within 5 standard errors of its
//! true value (0 off the masks). With ~100 coefficients per test the chance that a correct
//! generator fails is ≈ 100 · 5.7e-7; the seeds are fixed anyway.
// Tests start from the default config and change one field at a time, for readability.
#![allow(clippy::field_reassign_with_default)]

mod common;

use adacred_causal::Var;
use adacred_synthetic::{
    EdgeFn, Generator, GeneratorConfig, InitialState, MechanismKind, StructureSource, StructureSpec,
};
use common::ols;

fn lagged_vars(d: usize, m: usize) -> Vec<Var> {
    (0..d)
        .map(|i| Var::g(i, -1))
        .chain((0..m).map(|k| Var::a(k, -1)))
        .chain(std::iter::once(Var::r(-1)))
        .collect()
}

#[test]
fn regression_on_lagged_set_recovers_weights_and_zeros() {
    let mut cfg = GeneratorConfig::default();
    cfg.seed = 11;
    cfg.structure = StructureSource::Sampled(StructureSpec {
        d: 8,
        m: 2,
        n_distractors: 2,
        n_reward_parents: 2,
        n_r_to_g: 2,
        density_gg: 0.2,
        ..Default::default()
    });
    cfg.mechanism.spectral_radius = Some(0.7);
    cfg.mechanism.weight_range = [0.3, 0.6];
    cfg.reward.weight_range = [0.2, 0.4];
    cfg.episodes.n_episodes = 2000;
    cfg.episodes.horizon = 101; // 200 000 transitions
    let generator = Generator::new(&cfg).unwrap();
    let w = generator.weights().clone();
    let masks = generator.masks().clone();
    assert!(masks.has_reward_feedback());
    let x = generator.generate().unwrap().lagged().unwrap();
    assert_eq!(x.n(), 200_000);
    let (d, m) = (8, 2);
    let xs = lagged_vars(d, m);
    let mut worst: f64 = 0.0;
    let mut on_mask_min_z = f64::INFINITY;
    for i in 0..=d {
        let (y, truth): (Var, Vec<f64>) = if i < d {
            let mut t = w.g_to_g[i].clone();
            t.extend_from_slice(&w.a_to_g[i]);
            t.push(w.r_to_g[i]);
            (Var::g(i, 0), t)
        } else {
            let mut t = w.g_to_r.clone();
            t.extend_from_slice(&w.a_to_r);
            t.push(0.0);
            (Var::r(0), t)
        };
        let (beta, se) = ols(&x, y, &xs);
        for j in 0..xs.len() {
            let z = (beta[j] - truth[j]) / se[j];
            worst = worst.max(z.abs());
            assert!(
                z.abs() < 5.0,
                "{y} on {}: estimate {} ± {}, truth {}",
                xs[j],
                beta[j],
                se[j],
                truth[j]
            );
            if truth[j] != 0.0 {
                on_mask_min_z = on_mask_min_z.min((beta[j] / se[j]).abs());
            }
        }
    }
    // and the true edges are far from zero: recovery from these data is easy
    assert!(on_mask_min_z > 20.0, "weakest edge z = {on_mask_min_z}");
    assert!(worst > 0.0);
}

/// E6: an `even` edge out of a symmetric parent has zero linear projection (the regression
/// coefficient is within 5 SE of 0) although the child depends on the parent strongly through
/// x²/(1+|x|).
#[test]
fn even_edge_has_zero_linear_projection() {
    let masks = adacred_causal::Masks::from_json(
        r#"{"g_to_g":[[1,0],[1,0]],"a_to_g":[[0],[0]],"r_to_g":[0,0],
            "g_to_r":[0,1],"a_to_r":[0],"g_to_o":[1,1]}"#,
    )
    .unwrap();
    let mut cfg = GeneratorConfig::default();
    cfg.structure = StructureSource::Explicit { masks };
    cfg.mechanism.kind = MechanismKind::NonlinearAdditive;
    cfg.mechanism.functions = vec![EdgeFn::Even];
    cfg.mechanism.weight_range = [0.8, 0.8];
    cfg.mechanism.spectral_radius = None;
    cfg.episodes.n_episodes = 500;
    cfg.episodes.initial = InitialState::StandardNormal;
    cfg.episodes.burn_in = 50;
    let ds = Generator::new(&cfg).unwrap().generate().unwrap();
    let x = ds.lagged().unwrap();
    let (beta, se) = ols(&x, Var::g(1, 0), &lagged_vars(2, 1));
    assert!(
        (beta[0] / se[0]).abs() < 5.0,
        "linear coefficient {} ± {}",
        beta[0],
        se[0]
    );
    // the dependence is there: correlate with the even transform of the parent
    let p = x.column(Var::g(0, -1)).unwrap();
    let c = x.column(Var::g(1, 0)).unwrap();
    let f: Vec<f64> = p.iter().map(|&v| v * v / (1.0 + v.abs())).collect();
    let n = f.len() as f64;
    let (mf, mc) = (f.iter().sum::<f64>() / n, c.iter().sum::<f64>() / n);
    let cov: f64 = f
        .iter()
        .zip(c)
        .map(|(a, b)| (a - mf) * (b - mc))
        .sum::<f64>()
        / n;
    let vf: f64 = f.iter().map(|a| (a - mf).powi(2)).sum::<f64>() / n;
    let vc: f64 = c.iter().map(|b| (b - mc).powi(2)).sum::<f64>() / n;
    let corr = cov / (vf * vc).sqrt();
    // SE of a correlation near 0 is 1/√n ≈ 0.002; here it is ≈ ±0.5 (the weight has a random sign)
    assert!(corr.abs() > 0.2, "corr with x²/(1+|x|) = {corr}");
}

/// The augmented system's lagged covariance [[Σ, ΣAᵀ], [AΣ, Σ]] matches the sample covariance
/// of data started at the stationary distribution. Tolerance 0.05·√(Σ_ii Σ_jj): the standard
/// error of a covariance entry is ≈ √(2·τ/n)·√(Σ_ii Σ_jj) with integrated autocorrelation
/// τ ≤ (1+ρ²)/(1−ρ²) ≈ 2 for ρ = 0.6, n = 100 000, i.e. ≈ 0.0063, so 0.05 is ~8 SE.
#[test]
fn augmented_system_matches_sample_covariance() {
    let mut cfg = GeneratorConfig::default();
    cfg.seed = 5;
    cfg.structure = StructureSource::Sampled(StructureSpec {
        d: 5,
        m: 1,
        n_distractors: 1,
        n_reward_parents: 2,
        n_r_to_g: 1,
        ..Default::default()
    });
    cfg.mechanism.spectral_radius = Some(0.6);
    cfg.mechanism.weight_range = [0.2, 0.4];
    cfg.episodes.initial = InitialState::Stationary;
    cfg.episodes.n_episodes = 10_000;
    cfg.episodes.horizon = 11;
    let generator = Generator::new(&cfg).unwrap();
    let sys = generator.weights().augmented_system().unwrap();
    let (vars, pop) = sys.lagged_covariance().unwrap();
    let x = generator.generate().unwrap().lagged().unwrap();
    let c = x.covariance().unwrap();
    for (a, va) in vars.iter().enumerate() {
        for (b, vb) in vars.iter().enumerate() {
            // a_t@0 is not a lagged-view column
            let (Some(ia), Some(ib)) = (x.index_of(*va), x.index_of(*vb)) else {
                continue;
            };
            let scale = (pop[(a, a)] * pop[(b, b)]).sqrt();
            assert!(
                (c[(ia, ib)] - pop[(a, b)]).abs() < 0.05 * scale,
                "cov({va}, {vb}): sample {} population {}",
                c[(ia, ib)],
                pop[(a, b)]
            );
        }
    }
}
