//! **Erratum E3 — minimal for reward ≠ read by the optimal policy** (paper §3.1 Theorem 1:
//! g^min is "necessary to maximize the expected future rewards"). On linear-quadratic models
//! without r → g edges — state g, dynamics g' = A g + B a + ε with A = W_gg, B = W_ag, stage cost
//! gᵀQg + aᵀRa with Q supported on the reward latents (c_gr) — the optimal LQR gain K
//! (a = −K g):
//! - reads only g^min: column support of K ⊆ g^min (latents outside g^min never reach a costed
//!   latent, so their rows of the Riccati solution P and their columns of K are 0);
//! - with an additive cost (Q diagonal), never reads a reward latent whose weakly connected
//!   g→g component contains no action-driven latent (an autonomous reward latent): the system
//!   is block diagonal there, so P and K decouple;
//! - so the inclusion is strict on generated cases; the shrunk case is printed.
//!
//! The gain comes from `adacred_synthetic::lq::lqr_gain`, i.e. `adacred_synthetic::solve_dare`
//! (structure-preserving doubling); "reads" means a column above 1e-9 · max |K|. The solution
//! is validated on every generated model by an independent route: the Riccati recursion from
//! P = 0 (finite-horizon dynamic programming, Bertsekas I §4.1) converges to the same P, the
//! residual recomputed here is below the solver's tolerance, P is symmetric positive
//! semi-definite, and the policy cost of K (its own Lyapunov recursion) equals P.
//!
//! **Tabular side** (`adacred_proofs_tests::mdp`): on small factored MDPs with binary latents
//! and actions, solved exactly by value iteration, the optimal policy reads only g^min latents
//! (for every reward), never an autonomous reward latent under an additive reward, and a strict
//! subset of g^min on generated cases — while a non-additive reward can make it read one.

use adacred_causal::{g_min, g_min_mask};
use adacred_proofs_tests::coverage::Coverage;
use adacred_proofs_tests::mdp::TabularMdp;
use adacred_proofs_tests::strategies::{
    Feedback, MaskSpace, SemCase, config, describe, masks, sems,
};
use adacred_synthetic::lq::{LqModel, autonomous, gain_support};
use adacred_synthetic::{RICCATI_TOLERANCE, solve_dare};
use nalgebra::{DMatrix, SymmetricEigen};
use proptest::prelude::*;
use proptest::test_runner::{TestError, TestRunner};

/// Discount of the generated LQR problems (γ < 1 with stable A: the DARE always has a solution).
const DISCOUNT: f64 = 0.95;

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

fn space() -> MaskSpace {
    MaskSpace::default()
        .d(1..=6)
        .m(1..=2)
        .feedback(Feedback::Without)
}

/// (A, B, Q, R): Q = diag(c_gr) + u uᵀ with u = w_gr (cross terms among reward latents) when
/// `cross`, else diag(c_gr); R = I.
fn model(c: &SemCase, cross: bool) -> LqModel {
    let sem = &c.sem;
    let d = sem.d();
    let u = sem.g_to_r();
    let q = DMatrix::from_fn(d, d, |i, j| {
        let diag = if i == j && u[i] != 0.0 { 1.0 } else { 0.0 };
        diag + if cross { u[i] * u[j] } else { 0.0 }
    });
    LqModel {
        a: sem.g_to_g().clone(),
        b: sem.a_to_g().clone(),
        q,
        r: DMatrix::identity(sem.m(), sem.m()),
    }
}

#[test]
fn lqr_gain_reads_only_g_min() {
    let cov = Coverage::new("E3, LQR support ⊆ g^min");
    let mut runner = TestRunner::new(config(192));
    runner
        .run(&sems(space()), |c| {
            cov.case();
            let k = model(&c, true).gain(DISCOUNT).map_err(fail)?;
            let gm = g_min(&c.structure);
            let sup = gain_support(&k);
            for &j in &sup {
                prop_assert!(gm.contains(&j), "K reads g{j} ∉ g^min {gm:?}: K = {k}");
            }
            // K = 0 passes trivially: count the cases that say something
            cov.hit_if("K ≠ 0", !sup.is_empty());
            cov.hit_if("latents outside g^min", gm.len() < c.structure.d());
            cov.hit_if(
                "K ≠ 0 with latents outside g^min",
                !sup.is_empty() && gm.len() < c.structure.d(),
            );
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[
        ("K ≠ 0", 0.2),
        ("latents outside g^min", 0.2),
        ("K ≠ 0 with latents outside g^min", 0.1),
    ]);
}

/// The structure with latent `i` made an autonomous reward latent (its g→g edges to and from
/// other latents removed, no a→g edge into it, c_gr[i] = 1) and latent `j` ≠ i driven by
/// action 0 and costed, so the gain is nonzero and the regime of the claim occurs in every
/// case. `None` when d < 2.
fn with_autonomous_reward_latent(
    s: &adacred_causal::Masks,
    pick: u64,
) -> Option<adacred_causal::Masks> {
    let d = s.d();
    if d < 2 || s.m() == 0 {
        return None;
    }
    let i = (pick % d as u64) as usize;
    let j = (i + 1 + (pick / 8 % (d as u64 - 1)) as usize) % d;
    let mut m = s.clone();
    for l in (0..d).filter(|&l| l != i) {
        m.set_g_to_g(i, l, false).ok()?;
        m.set_g_to_g(l, i, false).ok()?;
    }
    for k in 0..m.m() {
        m.set_a_to_g(i, k, false).ok()?;
    }
    m.set_g_to_r(i, true).ok()?;
    m.set_a_to_g(j, 0, true).ok()?;
    m.set_g_to_r(j, true).ok()?;
    Some(m)
}

#[test]
fn autonomous_reward_latents_are_not_read_under_additive_cost() {
    let cov = Coverage::new("E3, autonomous reward latents");
    let mut runner = TestRunner::new(config(192));
    let strat =
        (sems(space().d(2..=6)), any::<u64>(), any::<bool>()).prop_map(|(c, pick, force)| {
            if !force {
                return c;
            }
            let m = with_autonomous_reward_latent(&c.structure, pick).expect("d ≥ 2, m ≥ 1");
            let d = c.sem.to_data();
            let mags: Vec<f64> = d
                .g_to_g
                .iter()
                .flatten()
                .chain(d.a_to_g.iter().flatten())
                .map(|w| w.abs().max(0.5))
                .collect();
            let sem = adacred_proofs_tests::strategies::sem_on(&m, &mags, &[true, false, true])
                .expect("a stable system");
            SemCase {
                structure: adacred_proofs_tests::strategies::Structure(m),
                sem,
            }
        });
    runner
        .run(&strat, |c| {
            cov.case();
            let k = model(&c, false).gain(DISCOUNT).map_err(fail)?;
            let sup = gain_support(&k);
            for (i, auto) in autonomous(&c.structure).into_iter().enumerate() {
                if auto {
                    prop_assert!(!sup.contains(&i), "autonomous g{i} read: K = {k}");
                    if c.structure.g_to_r(i) && !sup.is_empty() {
                        cov.hit("autonomous reward latent unread with K ≠ 0");
                    }
                }
            }
            cov.hit_if("K ≠ 0", !sup.is_empty());
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[
        ("K ≠ 0", 0.4),
        ("autonomous reward latent unread with K ≠ 0", 0.25),
    ]);
}

/// Sup norm of a matrix.
fn sup(m: &DMatrix<f64>) -> f64 {
    m.amax()
}

#[test]
fn the_riccati_solution_is_validated_on_every_generated_model() {
    let cov = Coverage::new("E3, Riccati validation");
    let mut runner = TestRunner::new(config(128));
    runner
        .run(&(sems(space()), any::<bool>()), |(c, cross)| {
            cov.case();
            let lq = model(&c, cross);
            let (a, b, q, r) = (&lq.a, &lq.b, &lq.q, &lq.r);
            let g = DISCOUNT;
            let sol = solve_dare(a, b, q, r, g).map_err(fail)?;
            let p = &sol.p;
            let scale = sup(p).max(1.0);
            // the residual of P = Q + γAᵀPA − γ²AᵀPB (R + γBᵀPB)⁻¹ BᵀPA, recomputed here
            let ric = |p: &DMatrix<f64>| -> (DMatrix<f64>, DMatrix<f64>) {
                let s = r + b.transpose() * p * b * g;
                let sinv = s.try_inverse().expect("R + γBᵀPB is positive definite");
                let k = &sinv * b.transpose() * p * a * g;
                let next = q + a.transpose() * p * a * g - a.transpose() * p * b * &k * g;
                (next, k)
            };
            let (rp, k) = ric(p);
            prop_assert!(
                sup(&(&rp - p)) / scale < 10.0 * RICCATI_TOLERANCE,
                "residual {}",
                sup(&(&rp - p)) / scale
            );
            prop_assert!(
                sup(&(&k - &sol.gain)) <= 1e-7 * sup(&k).max(1.0),
                "K differs"
            );
            // symmetric positive semi-definite
            prop_assert!(sup(&(p - p.transpose())) <= 1e-9 * scale);
            let eig = SymmetricEigen::new(p.clone()).eigenvalues;
            prop_assert!(eig.min() >= -1e-9 * scale, "P has eigenvalue {}", eig.min());
            // dynamic programming from P = 0 reaches the same fixed point (γ‖A‖ < 1: the
            // recursion contracts; 2000 steps of factor ≤ (0.95 · 0.9)² leave < 1e-12)
            let mut pk = DMatrix::zeros(a.nrows(), a.ncols());
            for _ in 0..2000 {
                let (n, _) = ric(&pk);
                let done = sup(&(&n - &pk)) <= 1e-13 * scale;
                pk = n;
                if done {
                    break;
                }
            }
            prop_assert!(
                sup(&(&pk - p)) <= 1e-8 * scale,
                "value iteration {} vs doubling {}",
                pk,
                p
            );
            // the cost of the policy a = −K g: P_K = Q + KᵀRK + γ(A − BK)ᵀ P_K (A − BK)
            let acl = a - b * &k;
            let base = q + k.transpose() * r * &k;
            let mut pc = DMatrix::zeros(a.nrows(), a.ncols());
            for _ in 0..2000 {
                let n = &base + acl.transpose() * &pc * &acl * g;
                let done = sup(&(&n - &pc)) <= 1e-13 * scale;
                pc = n;
                if done {
                    break;
                }
            }
            prop_assert!(
                sup(&(&pc - p)) <= 1e-8 * scale,
                "policy cost {} vs P {}",
                pc,
                p
            );
            cov.hit_if("K ≠ 0", sup(&k) > 1e-9);
            cov.hit_if("cross cost terms", cross && c.structure.d() > 1);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[("K ≠ 0", 0.2), ("cross cost terms", 0.2)]);
}

#[test]
fn strict_inclusion_on_a_generated_case() {
    // search "a nonzero gain reads all of g^min" and shrink the first failure
    let mut runner = TestRunner::new(config(64));
    let result = runner.run(&sems(space()), |c| {
        let k = model(&c, false).gain(DISCOUNT).map_err(fail)?;
        let sup = gain_support(&k);
        if !sup.is_empty() {
            prop_assert_eq!(sup, g_min(&c.structure));
        }
        Ok(())
    });
    let c = match result {
        Err(TestError::Fail(_, c)) => c,
        other => panic!("expected a strict case: {other:?}"),
    };
    let k = model(&c, false).gain(DISCOUNT).unwrap();
    let sup = gain_support(&k);
    let gm = g_min(&c.structure);
    println!(
        "E3 shrunk: {} — g^min {gm:?}, gain support {sup:?}, K = {k}",
        describe(&c.structure)
    );
    assert!(sup.len() < gm.len() && sup.iter().all(|j| gm.contains(j)));
    assert!(c.structure.d() <= 3, "{c:?}");
}

/// Discount of the tabular problems.
const TABULAR_DISCOUNT: f64 = 0.9;

#[test]
fn the_tabular_optimal_policy_reads_only_g_min_and_skips_autonomous_reward_latents() {
    let cov = Coverage::new("E3, tabular value iteration");
    let space = MaskSpace::default()
        .d(1..=4)
        .m(1..=2)
        .feedback(Feedback::Without)
        .without_observations();
    let strat = (masks(space), any::<u64>(), any::<u64>());
    let mut runner = TestRunner::new(config(160));
    runner
        .run(&strat, |(s, seed, pick)| {
            cov.case();
            // every other case has an autonomous reward latent and a driven, costed one
            let s = match with_autonomous_reward_latent(&s, pick) {
                Some(m) if pick % 2 == 0 => m,
                _ => s.0.clone(),
            };
            let gm = g_min_mask(&s);
            let auto = autonomous(&s);
            for additive in [false, true] {
                let mdp = TabularMdp::new(&s, additive, seed);
                let (q, _) = mdp.q_star(TABULAR_DISCOUNT);
                let reads = mdp.policy_reads(&q);
                for &j in &reads {
                    prop_assert!(gm[j], "the optimal policy reads g{j} ∉ g^min ({additive})");
                }
                let n_min = gm.iter().filter(|&&b| b).count();
                cov.hit_if("policy reads something", !reads.is_empty());
                cov.hit_if(
                    "strict: reads ⊊ g^min, non-empty",
                    !reads.is_empty() && reads.len() < n_min,
                );
                for i in (0..s.d()).filter(|&i| auto[i] && s.g_to_r(i)) {
                    if additive {
                        prop_assert!(
                            !reads.contains(&i),
                            "autonomous reward latent g{i} read under an additive reward"
                        );
                        cov.hit_if("autonomous reward latent, additive", !reads.is_empty());
                    } else if reads.contains(&i) {
                        // an interaction with the action (or another latent) in the reward
                        // makes the policy read it: additivity is part of the claim
                        cov.hit("autonomous reward latent read, non-additive");
                    }
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[
        ("policy reads something", 0.3),
        ("strict: reads ⊊ g^min, non-empty", 0.05),
        ("autonomous reward latent, additive", 0.1),
        ("autonomous reward latent read, non-additive", 0.0),
    ]);
}
