//! LQR: Riccati residual, closed-loop stability, optimality; behavior-policy edges appear
//! exactly where `Masks::policy` says; mixtures; the simulator's normalized scores.
// Tests start from the default config and change one field at a time, for readability.
#![allow(clippy::field_reassign_with_default)]

mod common;

use adacred_causal::Var;
use adacred_synthetic::{
    EpisodeKind, Generator, GeneratorConfig, PolicySpec, RICCATI_TOLERANCE, RewardFamily,
    Simulator, StructureSource, StructureSpec, linalg, normalized_score,
};
use common::ols;
use nalgebra::{DMatrix, DVector};

fn lq_config() -> GeneratorConfig {
    let mut cfg = GeneratorConfig::default();
    cfg.seed = 21;
    cfg.structure = StructureSource::Sampled(StructureSpec {
        d: 6,
        m: 2,
        n_distractors: 2,
        density_ar: 1.0,
        density_ag: 0.5,
        ..Default::default()
    });
    cfg.reward.family = RewardFamily::Quadratic;
    cfg.policy = PolicySpec::Lqr { noise_scale: 0.1 };
    cfg.episodes.discount = 0.95;
    cfg
}

/// Discounted cost of the linear policy a = −K g from g_0 ~ N(0, I):
/// tr(P_K) with P_K = Q + KᵀRK + γ (A − BK)ᵀ P_K (A − BK) (policy evaluation).
fn policy_cost(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    k: &DMatrix<f64>,
    gamma: f64,
) -> f64 {
    let acl = (a - b * k) * gamma.sqrt();
    let stage = q + k.transpose() * r * k;
    // Σ = Aclᵀ Σ Acl + stage  ⇔ Lyapunov with A := Aclᵀ
    linalg::lyapunov(&acl.transpose(), &stage).unwrap().trace()
}

#[test]
fn lqr_gain_solves_the_riccati_equation_and_is_optimal() {
    let cfg = lq_config();
    let generator = Generator::new(&cfg).unwrap();
    let w = generator.weights();
    let lqr = w.lqr.as_ref().unwrap();
    let (d, m) = (w.d, w.m);
    let a = w.g_to_g_matrix();
    let b = w.a_to_g_matrix();
    let q = DMatrix::from_diagonal(&DVector::from_vec(w.g_to_r.clone()));
    let r = DMatrix::from_diagonal(&DVector::from_vec(w.a_to_r.clone()));
    let p = DMatrix::from_fn(d, d, |i, j| lqr.value[i][j]);
    let k = DMatrix::from_fn(m, d, |i, j| lqr.gain[i][j]);
    let gamma = cfg.episodes.discount;
    // recompute the residual independently of the solver
    let s = &r + (b.transpose() * &p * &b) * gamma;
    let k_from_p = s.clone().try_inverse().unwrap() * b.transpose() * &p * &a * gamma;
    let ric = &q + a.transpose() * &p * &a * gamma
        - a.transpose()
            * &p
            * &b
            * s.try_inverse().unwrap()
            * b.transpose()
            * &p
            * &a
            * gamma
            * gamma;
    let residual = (&ric - &p).amax() / p.amax().max(1.0);
    assert!(residual < RICCATI_TOLERANCE, "residual {residual}");
    assert!((&k_from_p - &k).amax() < 1e-8 * k.amax().max(1.0));
    // closed loop is stable
    let rho = linalg::spectral_radius(&(&a - &b * &k)).unwrap();
    assert!(rho < 1.0 && (rho - lqr.closed_loop_radius).abs() < 1e-12);
    // optimality: tr(P) is the cost of K*, and every perturbation costs more
    let best = policy_cost(&a, &b, &q, &r, &k, gamma);
    assert!((best - p.trace()).abs() < 1e-7 * best);
    for (idx, eps) in [(0usize, 0.05), (1, -0.05), (d + 1, 0.1), (2 * d - 1, -0.1)] {
        let mut kp = k.clone();
        kp[(idx % m, idx / m)] += eps;
        assert!(policy_cost(&a, &b, &q, &r, &kp, gamma) > best);
    }
    // LQR policy edges are the gain support
    let masks = generator.masks();
    for kk in 0..m {
        for j in 0..d {
            assert_eq!(masks.policy(kk, j), k[(kk, j)] != 0.0, "policy[{kk}][{j}]");
        }
    }
    // latents outside g^min never enter the optimal gain
    for j in adacred_causal::distractors(masks) {
        assert!(
            (0..m).all(|kk| k[(kk, j)] == 0.0),
            "distractor g{j} in the LQR gain"
        );
    }
}

#[test]
fn expert_beats_random_and_scores_normalize() {
    let cfg = lq_config();
    let mut sim = Simulator::new(&cfg).unwrap();
    let random = sim.random_return(30, 100).unwrap();
    let expert = sim.expert_return(30, 100).unwrap();
    let zero = sim.evaluate(30, 100, |_, _| vec![0.0, 0.0]).unwrap();
    assert!(expert > zero && zero > random, "{expert} {zero} {random}");
    let s = normalized_score(zero, random, expert).unwrap();
    assert!(s > 0.0 && s < 100.0, "{s}");
    // reset is deterministic in its seed
    let o1 = sim.reset(3);
    let (_, r1) = sim.step(&[0.5, -0.5]).unwrap();
    let o2 = sim.reset(3);
    let (_, r2) = sim.step(&[0.5, -0.5]).unwrap();
    assert_eq!((o1, r1), (o2, r2));
}

/// Linear feedback: regressing a_t on (g_t, L_{t-1}) gives the true gain within 5 SE on the
/// policy mask and 0 within 5 SE off it, and the on-mask entries are far from 0 (z > 20).
#[test]
fn policy_edges_appear_exactly_where_the_mask_says() {
    let mut cfg = GeneratorConfig::default();
    cfg.seed = 8;
    cfg.structure = StructureSource::Sampled(StructureSpec {
        d: 6,
        m: 2,
        n_distractors: 2,
        n_policy_edges: 3,
        ..Default::default()
    });
    cfg.policy = PolicySpec::LinearFeedback {
        gain_range: [0.2, 0.4],
        noise_scale: 1.0,
    };
    cfg.mechanism.spectral_radius = Some(0.5);
    cfg.episodes.n_episodes = 1000;
    let generator = Generator::new(&cfg).unwrap();
    let masks = generator.masks().clone();
    let gain = match &generator.weights().policy {
        adacred_synthetic::PolicyParams::LinearFeedback { gain, .. } => gain.clone(),
        p => panic!("{p:?}"),
    };
    let x = generator.generate().unwrap().lagged_with_actions().unwrap();
    let regressors: Vec<Var> = (0..6).map(|j| Var::g(j, 0)).collect();
    let mut n_edges = 0;
    for (k, row) in gain.iter().enumerate() {
        let (beta, se) = ols(&x, Var::a(k, 0), &regressors);
        for (j, &truth) in row.iter().enumerate() {
            assert_eq!(masks.policy(k, j), truth != 0.0);
            let z = (beta[j] - truth) / se[j];
            assert!(
                z.abs() < 5.0,
                "a{k} on g{j}: {} ± {} vs {truth}",
                beta[j],
                se[j]
            );
            if truth != 0.0 {
                n_edges += 1;
                assert!((beta[j] / se[j]).abs() > 20.0);
            }
        }
    }
    assert_eq!(n_edges, 3);
}

#[test]
fn mixture_has_exact_fractions_and_kind_specific_actions() {
    let mut cfg = lq_config();
    cfg.policy = PolicySpec::Mixture {
        random: 0.5,
        medium: 0.3,
        expert: 0.2,
        random_scale: 1.0,
        noise_scale: 0.0,
        medium_gain: 0.5,
    };
    cfg.episodes.n_episodes = 10;
    cfg.episodes.horizon = 20;
    let generator = Generator::new(&cfg).unwrap();
    let ds = generator.generate().unwrap();
    let count = |k| ds.episodes().iter().filter(|e| e.kind == k).count();
    assert_eq!(
        (
            count(EpisodeKind::Random),
            count(EpisodeKind::Medium),
            count(EpisodeKind::Expert)
        ),
        (5, 3, 2)
    );
    let k = generator.weights().lqr_gain().unwrap();
    for e in ds.iter_episodes() {
        let g = DVector::from_column_slice(e.g(4));
        let a = DVector::from_column_slice(e.a(4));
        let expert = -(&k * &g);
        match e.info.kind {
            EpisodeKind::Expert => assert!((a - expert).amax() < 1e-12),
            EpisodeKind::Medium => assert!((a - expert * 0.5).amax() < 1e-12),
            EpisodeKind::Random => assert!((a - expert).amax() > 1e-6),
            k => panic!("{k:?}"),
        }
    }
}
