//! The multi-horizon direct route's shared pass over the data and its horizon bound: every
//! horizon's fit equals an independent fit on a copy of that horizon's rows (also when
//! episodes of different lengths drop out and the folds are re-dealt), the default bound
//! gives the credit set that more horizons give, and the confirmation's Fisher-z built from
//! the Lasso design's covariance gives the p-values of `FisherZ::new`.

use adacred_causal::credit::horizon_bound;
use adacred_causal::lasso::StabilityParams;
use adacred_causal::{
    CiTest, Correction, CreditAnalysis, FisherZ, HorizonScreen, LaggedData, LassoLearner,
    LassoParams, Selection, SelectionRule, Var, confirm_edges, direct_credit_columns,
    direct_credit_horizons, g_min,
};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

const D: usize = 8;

/// The chain g3 → g2 → g1 → g0 → r (self weights 0.5, chain weights 0.7, one action into g3
/// and g4), g4..g7 autonomous distractors; one episode per entry of `lens` (steps per episode).
/// Columns g@-1, a@-1, r@-1, g@0, r@0.
fn chain(lens: &[usize], seed: u64) -> LaggedData {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut n = || -> f64 { StandardNormal.sample(&mut rng) };
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 2 * D + 3];
    let mut ep = Vec::new();
    for (e, &len) in lens.iter().enumerate() {
        let (mut g, mut a, mut r) = ([0.0f64; D], 0.0, 0.0);
        for t in 0..len {
            let a_new = n();
            let r_new = 0.8 * g[0] + 0.3 * a + 0.5 * n();
            let mut g_new = [0.0; D];
            for i in 0..D {
                let up = if i < 3 { 0.7 * g[i + 1] } else { 0.0 };
                let act = if i == 3 || i == 4 { 0.5 * a } else { 0.0 };
                g_new[i] = 0.5 * g[i] + up + act + n();
            }
            if t > 0 {
                for i in 0..D {
                    cols[i].push(g[i]);
                    cols[D + 2 + i].push(g_new[i]);
                }
                cols[D].push(a);
                cols[D + 1].push(r);
                cols[2 * D + 2].push(r_new);
                ep.push(e as u32);
            }
            g = g_new;
            a = a_new;
            r = r_new;
        }
    }
    let mut vars: Vec<Var> = (0..D).map(|i| Var::g(i, -1)).collect();
    vars.push(Var::a(0, -1));
    vars.push(Var::r(-1));
    vars.extend((0..D).map(|i| Var::g(i, 0)));
    vars.push(Var::r(0));
    LaggedData::new(vars, cols.concat(), ep, D, 1, None).unwrap()
}

#[test]
fn shared_pass_equals_an_independent_fit_per_horizon() {
    // 60 episodes of 3 lengths: at horizons 20 and 40 whole episodes drop out, the CV folds and
    // stability blocks are re-dealt and the shared statistics are rebuilt; in between they are
    // updated by the added rows. The reference copies each horizon's rows and fits them with
    // `direct_credit_columns` (the route's definition before the shared pass).
    let lens: Vec<usize> = (0..60).map(|e| [25, 45, 80][e % 3]).collect();
    let data = chain(&lens, 3);
    let rules = [
        LassoParams::new().selection(Selection::CrossValidation {
            folds: 5,
            seed: 1,
            one_se: false,
        }),
        LassoParams::new().selection(Selection::Bic),
        LassoParams::new().selection(Selection::Stability(StabilityParams {
            pairs: 5,
            blocks: 8,
            seed: 2,
            ..StabilityParams::default()
        })),
    ];
    let (n, ep) = (data.n(), data.episodes());
    let mut tags: Vec<Var> = (0..D).map(|i| Var::g(i, 0)).collect();
    tags.push(Var::r(0));
    let r0 = data.column(Var::r(0)).unwrap();
    for params in rules {
        let params = params.check().unwrap();
        let hc = direct_credit_horizons(&data, 80, &params, HorizonScreen::None).unwrap();
        // horizons 0..=77 have >= 2 usable rows (the 80-step episodes have 79 lagged rows);
        // 78 and 79 are skipped with a warning each
        assert_eq!(hc.per_horizon.len(), 78);
        assert_eq!(hc.warnings.len(), 2);
        for (k, fit) in &hc.per_horizon {
            let k = *k;
            let rows: Vec<usize> = (0..n)
                .filter(|&i| i + 1 + k < n && ep[i + 1 + k] == ep[i])
                .collect();
            let mut x = Vec::new();
            for t in &tags {
                let c = data.column(*t).unwrap();
                x.extend(rows.iter().map(|&i| c[i]));
            }
            let y: Vec<f64> = rows.iter().map(|&i| r0[i + 1 + k]).collect();
            let e: Vec<u32> = rows.iter().map(|&i| ep[i]).collect();
            let want = direct_credit_columns(&x, &tags, &e, &y, D, &params).unwrap();
            assert_eq!(fit.latents, want.latents, "horizon {k}");
            assert_eq!(fit.fit.selected, want.fit.selected, "horizon {k}");
            assert_eq!(fit.fit.lambda_index, want.fit.lambda_index, "horizon {k}");
            // same moments up to summation order (relative ~1e-15), the same λ grid and the
            // same warm-started descent: the solutions agree far inside the solver's own
            // accuracy (duality gap 1e-8·yy, i.e. coefficient error up to ~1e-4)
            for (a, b) in fit.fit.coef.iter().zip(&want.fit.coef) {
                assert!(
                    (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
                    "horizon {k}: {a} vs {b}"
                );
            }
            assert_eq!(fit.fit.score_kind, want.fit.score_kind);
        }
    }
}

#[test]
fn the_horizon_bound_gives_the_credit_of_more_horizons() {
    // g3 is 3 hops from r: the learned masks give L̂ = 3, H = 5 < d = 8. 200 episodes × 100
    // steps: every chain weight stands tens of standard errors out, so the learned structure
    // is the truth and both runs return g^min = {0, 1, 2, 3} (Holm at 0.01 bounds a false
    // positive by 0.01 per run; the seeds are fixed).
    for seed in [1, 2] {
        let data = chain(&[100; 200], seed);
        let bounded = CreditAnalysis::builder()
            .selection(SelectionRule::Bic)
            .build()
            .unwrap()
            .run(&data, None)
            .unwrap();
        let h = horizon_bound(&bounded.masks);
        assert_eq!(h, 5, "seed {seed}");
        assert_eq!(bounded.direct.horizons, h);
        assert_eq!(bounded.direct.credit.per_horizon.len(), h);
        let all = CreditAnalysis::builder()
            .selection(SelectionRule::Bic)
            .horizons(Some(D))
            .build()
            .unwrap()
            .run(&data, None)
            .unwrap();
        assert_eq!(all.direct.credit.per_horizon.len(), D);
        assert_eq!(
            bounded.direct.credit.latents,
            vec![0, 1, 2, 3],
            "seed {seed}"
        );
        assert_eq!(
            bounded.direct.credit.latents, all.direct.credit.latents,
            "seed {seed}"
        );
        assert_eq!(bounded.structural.latents, g_min(&bounded.masks));
        // the horizons both fit have the same Lasso supports
        for ((ka, a), (kb, b)) in bounded
            .direct
            .credit
            .per_horizon
            .iter()
            .zip(&all.direct.credit.per_horizon)
        {
            assert_eq!(ka, kb);
            assert_eq!(a.fit.selected, b.fit.selected, "seed {seed} horizon {ka}");
        }
    }
}

#[test]
fn fisher_z_from_the_lasso_moments_matches_a_new_fisher_z() {
    // the same data and estimator up to the divisor (n vs n − 1, which partial correlations do
    // not see) and summation order: p-values agree to ~1e-12 relative; the kept edges agree
    let data = chain(&[60; 50], 4);
    let learner = LassoLearner::new(LassoParams::new().check().unwrap());
    let (fit, fz) = learner.fit_with_fisher_z(&data).unwrap();
    let fz = fz.expect("continuous actions");
    let reference = FisherZ::new(&data).unwrap();
    let masks = &fit.structure.masks;
    let a = confirm_edges(masks, &fz, 0.05, Correction::Holm).unwrap();
    let b = confirm_edges(masks, &reference, 0.05, Correction::Holm).unwrap();
    assert!(!a.tests.is_empty());
    assert_eq!(a.masks, b.masks);
    for (x, y) in a.tests.iter().zip(&b.tests) {
        assert_eq!((x.parent, x.child, x.kept), (y.parent, y.child, y.kept));
        assert!(
            (x.p - y.p).abs() <= 1e-9 * y.p.max(1e-300) + 1e-300,
            "{x:?} vs {y:?}"
        );
    }
    let r = fz
        .test(Var::g(1, -1), Var::g(0, 0), &[Var::g(0, -1)])
        .unwrap();
    let s = reference
        .test(Var::g(1, -1), Var::g(0, 0), &[Var::g(0, -1)])
        .unwrap();
    assert!((r.effect - s.effect).abs() < 1e-12, "{r:?} vs {s:?}");
}
