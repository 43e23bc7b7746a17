//! Integration tests of the Lasso mask learner and the credit routes.
//!
//! Data: small sparse stable VARs simulated here with a seeded ChaCha8 (the synthetic crate
//! is downstream of `causal`). Every tolerance is derived in a comment next to its assertion.

// Index loops over (λ, feature) grids read more clearly than iterator chains here.
#![allow(clippy::needless_range_loop)]

use adacred_causal::lasso::{
    Design, Feature, GramProblem, LassoParams, LassoValidParams, PathSolution, Refinement,
    Selection, SolverOptions, StabilityParams, SubsampleUnit, episode_folds, lasso_paths,
    solve_path,
};
use adacred_causal::{
    CausalError, LaggedData, LassoLearner, MaskLearner, Masks, SetMetrics, Var, direct_credit,
    g_min, population_rtg_coefficients, returns_to_go, structural_credit,
};
use nalgebra::{DMatrix, DVector};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

/// A linear-Gaussian latent MDP: g_t = A g_{t-1} + B a_{t-1} + c r_{t-1} + ε,
/// r_t = w_grᵀ g_{t-1} + w_arᵀ a_{t-1} + ε, actions i.i.d. (N(0,1) or uniform codes).
struct Var1 {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DVector<f64>,
    w_gr: DVector<f64>,
    w_ar: DVector<f64>,
    /// discrete: per-level offset added to g (d × K) instead of B·a
    levels: Option<DMatrix<f64>>,
    noise: f64,
}

impl Var1 {
    fn d(&self) -> usize {
        self.a.nrows()
    }
    fn m(&self) -> usize {
        if self.levels.is_some() {
            1
        } else {
            self.b.ncols()
        }
    }
    fn masks(&self) -> Masks {
        let (d, m) = (self.d(), self.m());
        let mut k = Masks::empty(d, m).unwrap();
        for i in 0..d {
            for j in 0..d {
                k.set_g_to_g(i, j, self.a[(i, j)] != 0.0).unwrap();
            }
            match &self.levels {
                Some(l) => k
                    .set_a_to_g(i, 0, (0..l.ncols()).any(|q| l[(i, q)] != l[(i, 0)]))
                    .unwrap(),
                None => {
                    for q in 0..m {
                        k.set_a_to_g(i, q, self.b[(i, q)] != 0.0).unwrap();
                    }
                }
            }
            k.set_r_to_g(i, self.c[i] != 0.0).unwrap();
            k.set_g_to_r(i, self.w_gr[i] != 0.0).unwrap();
        }
        for q in 0..m.min(self.w_ar.len()) {
            k.set_a_to_r(q, self.w_ar[q] != 0.0).unwrap();
        }
        k
    }

    /// `episodes` episodes of `len` recorded transitions after a burn-in of 50 steps.
    fn simulate(&self, episodes: usize, len: usize, seed: u64) -> LaggedData {
        let (d, m) = (self.d(), self.m());
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 2 * d + m + 2];
        let mut ep = Vec::new();
        for e in 0..episodes {
            let mut g = DVector::<f64>::zeros(d);
            let mut a = DVector::<f64>::zeros(m);
            let mut r = 0.0;
            for t in 0..len + 50 {
                let eps: DVector<f64> =
                    DVector::from_fn(d, |_, _| rng.sample::<f64, _>(StandardNormal));
                let mut g_new = &self.a * &g + &self.c * r + eps * self.noise;
                match &self.levels {
                    Some(l) => g_new += l.column(a[0] as usize),
                    None => g_new += &self.b * &a,
                }
                let act_part = if self.levels.is_some() {
                    0.0
                } else {
                    self.w_ar.dot(&a)
                };
                let r_new = self.w_gr.dot(&g)
                    + act_part
                    + self.noise * rng.sample::<f64, _>(StandardNormal);
                if t >= 50 {
                    for i in 0..d {
                        cols[i].push(g[i]);
                        cols[d + m + 1 + i].push(g_new[i]);
                    }
                    for q in 0..m {
                        cols[d + q].push(a[q]);
                    }
                    cols[d + m].push(r);
                    cols[2 * d + m + 1].push(r_new);
                    ep.push(e as u32);
                }
                g = g_new;
                r = r_new;
                a = match &self.levels {
                    Some(l) => DVector::from_element(1, rng.random_range(0..l.ncols()) as f64),
                    None => DVector::from_fn(m, |_, _| rng.sample::<f64, _>(StandardNormal)),
                };
            }
        }
        let mut tags: Vec<Var> = (0..d).map(|i| Var::g(i, -1)).collect();
        tags.extend((0..m).map(|q| Var::a(q, -1)));
        tags.push(Var::r(-1));
        tags.extend((0..d).map(|i| Var::g(i, 0)));
        tags.push(Var::r(0));
        let levels = self.levels.as_ref().map(|l| l.ncols());
        LaggedData::new(tags, cols.concat(), ep, d, m, levels).unwrap()
    }
}

/// The planted model: d = 5, m = 1. g1 → g0 → r, g0 self, g1 self, r → g1 (feedback into
/// g^min), g3 → g2 (distractors), a → g4, a → r. g^min = {0, 1}.
fn planted() -> Var1 {
    let mut a = DMatrix::zeros(5, 5);
    a[(0, 0)] = 0.4;
    a[(0, 1)] = 0.5;
    a[(1, 1)] = 0.5;
    a[(2, 3)] = 0.6;
    a[(3, 3)] = 0.3;
    let mut b = DMatrix::zeros(5, 1);
    b[(4, 0)] = 0.7;
    let mut c = DVector::zeros(5);
    c[1] = 0.3;
    let mut w_gr = DVector::zeros(5);
    w_gr[0] = 0.8;
    Var1 {
        a,
        b,
        c,
        w_gr,
        w_ar: DVector::from_element(1, 0.5),
        levels: None,
        noise: 1.0,
    }
}

fn params(sel: Selection) -> LassoValidParams {
    LassoParams::new().selection(sel).check().unwrap()
}

#[test]
fn kkt_conditions_hold_at_every_returned_solution() {
    let data = planted().simulate(6, 300, 1);
    for tol in [1e-8, 1e-12] {
        let p = LassoParams::new().tol(tol).check().unwrap();
        let design = Design::from_lagged(&data).unwrap();
        for path in lasso_paths(&design, &p).unwrap().into_iter().flatten() {
            let prob = &path.problem;
            for (k, &lam) in path.lambdas.iter().enumerate() {
                let beta = &path.solution.coefs[k];
                let gap = prob.duality_gap(beta, lam);
                assert!(path.solution.converged[k], "{} λ#{k}", path.target);
                assert!(gap <= tol * prob.yty() * (1.0 + 1e-9), "gap {gap}");
                // ½‖β−β*‖²_G ≤ gap and G_jj = 1 give |h_j − h*_j| ≤ √(2·gap); at β* the KKT
                // conditions are exact, so the violation is ≤ √(2·gap) (+ rounding 1e-12).
                let bound = (2.0 * gap).sqrt() + 1e-12 * prob.yty().sqrt();
                let v = prob.kkt_violation(beta, lam);
                assert!(
                    v <= bound,
                    "{} λ#{k}: KKT violation {v} > {bound}",
                    path.target
                );
            }
        }
    }
}

/// The path with the strong rule and KKT re-adds, and without screening (every feature swept),
/// both to duality gap ≤ tol·yy.
fn screened_and_plain(prob: &GramProblem, lams: &[f64], tol: f64) -> (PathSolution, PathSolution) {
    let solve = |screening| {
        solve_path(
            prob,
            lams,
            &SolverOptions::new(tol, 100_000, screening).unwrap(),
        )
        .unwrap()
    };
    (solve(true), solve(false))
}

/// Naive cyclic coordinate descent on the data (residual updates, no Gram, no screening).
fn naive_cd(x: &[f64], n: usize, p: usize, y: &[f64], lambdas: &[f64]) -> Vec<Vec<f64>> {
    let mut beta = vec![0.0; p];
    let mut r = y.to_vec();
    let nf = n as f64;
    let norms: Vec<f64> = (0..p)
        .map(|j| x[j * n..(j + 1) * n].iter().map(|v| v * v).sum::<f64>() / nf)
        .collect();
    let mut out = Vec::new();
    for &lam in lambdas {
        for _ in 0..100_000 {
            let mut max_change = 0.0f64;
            for j in 0..p {
                let col = &x[j * n..(j + 1) * n];
                let rho =
                    col.iter().zip(&r).map(|(a, b)| a * b).sum::<f64>() / nf + norms[j] * beta[j];
                let nb = rho.signum() * (rho.abs() - lam).max(0.0) / norms[j];
                let delta = nb - beta[j];
                if delta != 0.0 {
                    for (ri, xi) in r.iter_mut().zip(col) {
                        *ri -= delta * xi;
                    }
                    beta[j] = nb;
                    max_change = max_change.max(delta.abs());
                }
            }
            if max_change < 1e-15 {
                break;
            }
        }
        out.push(beta.clone());
    }
    out
}

#[test]
fn path_agrees_with_naive_coordinate_descent() {
    // n = 150, p = 6 correlated standardized features (x_j = z_j + 0.6 z_{j-1}).
    let (n, p) = (150, 6);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let z: Vec<f64> = (0..n * (p + 1))
        .map(|_| rng.sample::<f64, _>(StandardNormal))
        .collect();
    let mut x = vec![0.0; n * p];
    for j in 0..p {
        for i in 0..n {
            x[j * n + i] = z[(j + 1) * n + i] + 0.6 * z[j * n + i];
        }
    }
    for j in 0..p {
        let col = &mut x[j * n..(j + 1) * n];
        let mu = col.iter().sum::<f64>() / n as f64;
        let sd = (col.iter().map(|v| (v - mu).powi(2)).sum::<f64>() / n as f64).sqrt();
        col.iter_mut().for_each(|v| *v = (*v - mu) / sd);
    }
    let truth = [1.0, 0.0, -0.5, 0.0, 0.0, 0.25];
    let mut y: Vec<f64> = (0..n)
        .map(|i| {
            (0..p).map(|j| truth[j] * x[j * n + i]).sum::<f64>()
                + rng.sample::<f64, _>(StandardNormal)
        })
        .collect();
    let my = y.iter().sum::<f64>() / n as f64;
    y.iter_mut().for_each(|v| *v -= my);
    let prob = GramProblem::from_data(&x, n, p, &y).unwrap();
    let lmax = prob.lambda_max();
    let lambdas: Vec<f64> = (0..30)
        .map(|k| lmax * 0.001f64.powf(k as f64 / 29.0))
        .collect();
    let tol = 1e-14;
    let (fast, plain) = screened_and_plain(&prob, &lambdas, tol);
    let naive = naive_cd(&x, n, p, &y, &lambdas);
    let mu = prob.gram().clone().symmetric_eigenvalues().min();
    for k in 0..lambdas.len() {
        // ‖δ‖²_G ≤ 2·gap for each solver ⇒ ‖δ‖₂ ≤ √(2·gap/μ_min); gap ≤ tol·yy; the naive
        // solver stops at a max coordinate change < 1e-15 (≈ the same accuracy): bound both.
        let bound = 2.0 * (2.0 * tol * prob.yty() / mu).sqrt() + 1e-12;
        for j in 0..p {
            assert!(
                (fast.coefs[k][j] - naive[k][j]).abs() <= bound,
                "λ#{k} j{j}"
            );
            assert!((fast.coefs[k][j] - plain.coefs[k][j]).abs() <= bound);
            // supports agree wherever the naive coefficient is clearly away from zero
            if naive[k][j].abs() > 10.0 * bound {
                assert!(fast.coefs[k][j] != 0.0);
            }
        }
    }
}

#[test]
fn planted_sparse_model_is_recovered_by_every_selection_rule() {
    let model = planted();
    let truth = model.masks();
    // 20 episodes × 400 = 8000 transitions; weakest edge 0.3 at unit noise: its t-statistic is
    // ≈ 0.3·√8000·sd(x)/σ ≳ 25, far above any selection threshold, so exact recovery is the
    // expected outcome for every rule (a miss would be a bug, not bad luck).
    let data = model.simulate(20, 400, 2);
    let rules = vec![
        Selection::Bic,
        Selection::Ebic { gamma: 0.5 },
        Selection::CrossValidation {
            folds: 5,
            seed: 3,
            one_se: true,
        },
        Selection::Stability(StabilityParams {
            pairs: 10,
            seed: 4,
            ..Default::default()
        }),
    ];
    for rule in rules {
        let fit = LassoLearner::new(params(rule.clone())).fit(&data).unwrap();
        let m = fit.structure.edge_metrics(&truth).unwrap();
        assert!(m.exact, "{rule:?}: {m:?}\n{}", fit.structure.masks);
        assert_eq!(g_min(&fit.structure.masks), vec![0, 1]);
        for f in &fit.fits {
            assert!(f.coef.iter().chain(&f.score).all(|v| v.is_finite()));
        }
    }
    // adaptive Lasso with BIC (selection-consistent, Zou 2006); thresholded Lasso after the
    // prediction-optimal CV λ (which alone over-selects: the threshold removes the small ones)
    let cv = Selection::CrossValidation {
        folds: 4,
        seed: 1,
        one_se: false,
    };
    for (sel, refinement) in [
        (Selection::Bic, Refinement::Adaptive { gamma: 1.0 }),
        (cv, Refinement::Threshold { tau: 0.05 }),
    ] {
        let p = LassoParams::new()
            .selection(sel)
            .refinement(refinement)
            .check()
            .unwrap();
        let s = LassoLearner::new(p).learn(&data).unwrap();
        assert!(
            s.edge_metrics(&truth).unwrap().exact,
            "{refinement:?}\n{}",
            s.masks
        );
    }
    // coefficients on the original scale: the fitted g0 ← g1 weight is near 0.5 (its standard
    // error is ≈ σ/(√n·sd(g1)) ≈ 0.01; Lasso shrinkage at the BIC λ is of the same order).
    let fit = LassoLearner::new(params(Selection::Bic))
        .fit(&data)
        .unwrap();
    let j = fit
        .features
        .iter()
        .position(|f| f.var == Var::g(1, -1))
        .unwrap();
    assert!(
        (fit.fits[0].coef[j] - 0.5).abs() < 0.06,
        "{:?} {:?} {:?}",
        fit.fits[0].coef,
        fit.fits[0].coef_std,
        fit.fits[0].path.as_ref().unwrap().x_scale
    );
    assert!(fit.structure.targets.iter().all(|t| t.lambda.is_some()));
}

#[test]
fn discrete_actions_enter_one_hot() {
    let mut model = planted();
    // K = 3 levels shift g4 by (0, 0, 1.5) and nothing else depends on the action.
    let mut l = DMatrix::zeros(5, 3);
    l[(4, 2)] = 1.5;
    model.levels = Some(l);
    model.w_ar = DVector::zeros(1);
    let data = model.simulate(10, 400, 7);
    let fit = LassoLearner::new(params(Selection::Bic))
        .fit(&data)
        .unwrap();
    let dummies: Vec<String> = fit
        .features
        .iter()
        .filter(|f| f.level.is_some())
        .map(|f| f.to_string())
        .collect();
    assert_eq!(dummies, vec!["a0@-1==1", "a0@-1==2"]);
    let truth = model.masks();
    assert!(truth.a_to_g(4, 0) && !truth.a_to_r(0));
    let m = fit.structure.edge_metrics(&truth).unwrap();
    assert!(m.exact, "{m:?}\n{}", fit.structure.masks);
    // bad codes are a typed error naming the row
    let mut raw = data.raw().to_vec();
    let n = data.n();
    raw[5 * n + 3] = 1.5; // column 5 = a0@-1
    let bad = LaggedData::new(
        data.columns().to_vec(),
        raw,
        data.episodes().to_vec(),
        5,
        1,
        Some(3),
    )
    .unwrap();
    let e = LassoLearner::default().fit(&bad).unwrap_err().to_string();
    assert!(e.contains("row 3") && e.contains("a0@-1"), "{e}");
}

#[test]
fn constant_column_is_dropped_with_a_warning_never_nan() {
    let mut model = planted();
    model.b = DMatrix::zeros(5, 1);
    model.w_ar = DVector::zeros(1);
    let data = model.simulate(4, 200, 8);
    // replace the action column by a constant
    let n = data.n();
    let mut raw = data.raw().to_vec();
    raw[5 * n..6 * n].iter_mut().for_each(|v| *v = 3.0);
    let data = LaggedData::new(
        data.columns().to_vec(),
        raw,
        data.episodes().to_vec(),
        5,
        1,
        None,
    )
    .unwrap();
    for rule in [
        Selection::Bic,
        Selection::CrossValidation {
            folds: 2,
            seed: 0,
            one_se: false,
        },
    ] {
        let fit = LassoLearner::new(params(rule)).fit(&data).unwrap();
        assert!(
            fit.structure
                .warnings
                .iter()
                .any(|w| w.contains("a0@-1 is constant"))
        );
        let j = fit
            .features
            .iter()
            .position(|f| f.var == Var::a(0, -1))
            .unwrap();
        for f in &fit.fits {
            assert_eq!(f.coef[j], 0.0);
            assert!(!f.selected[j]);
            assert!(f.coef.iter().all(|v| v.is_finite()) && f.intercept.is_finite());
        }
        assert!((0..5).all(|i| !fit.structure.masks.a_to_g(i, 0)));
    }
}

#[test]
fn duplicated_column_is_handled_as_documented() {
    // y = 1.0·x0 − 0.5·x1 + ε; design (x0, x1, x0 copy): the copy makes x0 and x2 collinear.
    let n = 500;
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let x0: Vec<f64> = (0..n).map(|_| rng.sample(StandardNormal)).collect();
    let x1: Vec<f64> = (0..n).map(|_| rng.sample(StandardNormal)).collect();
    let y: Vec<f64> = (0..n)
        .map(|i| x0[i] - 0.5 * x1[i] + 0.5 * rng.sample::<f64, _>(StandardNormal))
        .collect();
    let ep: Vec<u32> = (0..n as u32).map(|i| i / 50).collect();
    let f = |i| Feature {
        var: Var::g(i, -1),
        level: None,
    };
    let p = LassoParams::new().tol(1e-13).check().unwrap();
    let x_dup = [x0.clone(), x1.clone(), x0.clone()].concat();
    let x_single = [x0, x1].concat();
    let dup = Design::from_columns(
        vec![f(0), f(1), f(2)],
        &x_dup,
        vec!["y".into()],
        &y,
        ep.clone(),
    )
    .unwrap();
    let single =
        Design::from_columns(vec![f(0), f(1)], &x_single, vec!["y".into()], &y, ep).unwrap();
    let learner = LassoLearner::new(p.clone());
    let a = learner.fit_design(&dup).unwrap().remove(0);
    let b = learner.fit_design(&single).unwrap().remove(0);
    assert!(
        a.warnings.iter().any(|w| w.contains("collinear")),
        "{:?}",
        a.warnings
    );
    let pa = a.path.as_ref().unwrap();
    let pb = b.path.as_ref().unwrap();
    for k in 0..pa.lambdas.len() {
        // ‖β‖₁ makes only the sum of the two copies identifiable; the sum equals the single-
        // copy solution. Both solved to gap ≤ 1e-13·yy: the coefficient error is below
        // √(2·gap/μ) on the identifiable part (μ ≈ 1 − |corr(x0,x1)| ≈ 0.9) ⇒ < 1e-5.
        let s = pa.coef_std[k][0] + pa.coef_std[k][2];
        assert!(
            (s - pb.coef_std[k][0]).abs() < 1e-5,
            "λ#{k}: {s} vs {}",
            pb.coef_std[k][0]
        );
        assert!((pa.coef_std[k][1] - pb.coef_std[k][1]).abs() < 1e-5);
        // the split between the copies is arbitrary but never of opposite signs (that would
        // cost ‖β‖₁ without changing the fit)
        assert!(pa.coef_std[k][0] * pa.coef_std[k][2] >= 0.0);
        assert!(pa.coef[k].iter().all(|v| v.is_finite()));
    }
}

#[test]
fn stability_selection_is_seeded_and_deterministic() {
    let data = planted().simulate(12, 150, 10);
    let sp = |seed, unit| {
        params(Selection::Stability(StabilityParams {
            pairs: 8,
            seed,
            unit,
            blocks: 12,
            ..Default::default()
        }))
    };
    for unit in [SubsampleUnit::Episodes, SubsampleUnit::Rows] {
        let a = LassoLearner::new(sp(1, unit)).fit(&data).unwrap();
        let b = LassoLearner::new(sp(1, unit)).fit(&data).unwrap();
        // same thread pool, same seed: identical
        assert_eq!(a.structure, b.structure);
        // one thread vs two: identical (targets are independent, results collected in order)
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let c = one.install(|| LassoLearner::new(sp(1, unit)).fit(&data).unwrap());
        assert_eq!(a.structure, c.structure);
        for f in &a.fits {
            assert!(f.score.iter().all(|&p| (0.0..=1.0).contains(&p)));
            // probabilities are multiples of 1/16 (16 half-samples)
            assert!(
                f.score
                    .iter()
                    .all(|&p| (p * 16.0 - (p * 16.0).round()).abs() < 1e-12)
            );
        }
        // another seed gives another subsampling (probabilities differ somewhere)
        let d = LassoLearner::new(sp(2, unit)).fit(&data).unwrap();
        let differs = a.fits.iter().zip(&d.fits).any(|(x, y)| x.score != y.score);
        assert!(differs, "{unit:?}: seed had no effect");
    }
}

#[test]
fn cv_folds_never_split_an_episode() {
    // irregular episode lengths, non-contiguous ids
    let mut ep = Vec::new();
    for (id, len) in [
        (7u32, 3usize),
        (2, 10),
        (9, 1),
        (4, 6),
        (11, 4),
        (5, 8),
        (30, 2),
    ] {
        ep.extend(std::iter::repeat_n(id, len));
    }
    for k in [2, 3, 7] {
        let f = episode_folds(&ep, k, 42).unwrap();
        assert_eq!(f, episode_folds(&ep, k, 42).unwrap());
        for r in 0..ep.len() {
            for s in 0..ep.len() {
                if ep[r] == ep[s] {
                    assert_eq!(f[r], f[s], "episode {} split", ep[r]);
                }
            }
        }
        for fold in 0..k {
            let ids: std::collections::BTreeSet<u32> = (0..ep.len())
                .filter(|&r| f[r] == fold)
                .map(|r| ep[r])
                .collect();
            // 7 episodes dealt round-robin: each fold holds ⌊7/k⌋ or ⌈7/k⌉ episodes
            assert!(ids.len() == 7 / k || ids.len() == 7usize.div_ceil(k));
        }
    }
    let e = episode_folds(&ep, 8, 0).unwrap_err();
    assert!(
        matches!(
            e,
            CausalError::InvalidParam {
                name: "cv.folds",
                ..
            }
        ),
        "{e}"
    );
    // the learner reports the same error
    let data = planted().simulate(3, 50, 0);
    let p = params(Selection::CrossValidation {
        folds: 4,
        seed: 0,
        one_se: false,
    });
    assert!(
        LassoLearner::new(p)
            .fit(&data)
            .unwrap_err()
            .to_string()
            .contains("cv.folds")
    );
}

#[test]
fn same_config_gives_bit_identical_output() {
    let data = planted().simulate(5, 200, 11);
    let p = params(Selection::CrossValidation {
        folds: 5,
        seed: 2,
        one_se: false,
    });
    let a = LassoLearner::new(p.clone()).fit(&data).unwrap();
    let b = LassoLearner::new(p).fit(&data).unwrap();
    for (x, y) in a.fits.iter().zip(&b.fits) {
        assert_eq!(x.coef, y.coef);
        assert_eq!(x.criterion, y.criterion);
    }
    let json = serde_json::to_string(&a.structure).unwrap();
    assert!(json.contains("\"g_to_g\"") && json.contains("\"lambda\""));
}

#[test]
fn returns_to_go_matches_brute_force() {
    let r = [0.5, -1.0, 2.0, 0.25, 3.0, 1.0, -2.0];
    let ep = [1, 1, 1, 1, 2, 2, 2];
    let g = 0.9;
    let rtg = returns_to_go(&r, &ep, g).unwrap();
    for i in 0..r.len() {
        let mut want = 0.0;
        let mut k = 0;
        while i + 1 + k < r.len() && ep[i + 1 + k] == ep[i] {
            want += g.powi(k as i32) * r[i + 1 + k];
            k += 1;
        }
        assert!((rtg[i] - want).abs() < 1e-12);
    }
}

#[test]
fn population_rtg_coefficients_match_monte_carlo() {
    // g0 ← 0.5 g0 + 0.4 g1, g1 ← 0.6 g1, r_t = 1.0·g0_{t-1}; γ = 0.8. One long chain.
    let a = DMatrix::from_row_slice(2, 2, &[0.5, 0.4, 0.0, 0.6]);
    let w = DVector::from_vec(vec![1.0, 0.0]);
    let gamma = 0.8;
    let pop = population_rtg_coefficients(&a, &w, gamma).unwrap();
    let n = 200_000;
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (mut g, mut r) = (vec![[0.0; 2]; n], vec![0.0; n]);
    for t in 1..n {
        let e0: f64 = rng.sample(StandardNormal);
        let e1: f64 = rng.sample(StandardNormal);
        let er: f64 = rng.sample(StandardNormal);
        g[t] = [
            0.5 * g[t - 1][0] + 0.4 * g[t - 1][1] + e0,
            0.6 * g[t - 1][1] + e1,
        ];
        r[t] = g[t - 1][0] + er;
    }
    // R_{t+1} truncated at 200 terms (0.8^200 ≈ 4e-20)
    let h = 200;
    let m = n - h - 1;
    let rtg: Vec<f64> = (0..m)
        .map(|t| (0..h).map(|k| gamma.powi(k as i32) * r[t + 1 + k]).sum())
        .collect();
    // OLS of R on (1, g0, g1, r) in 40 consecutive batches; batch-means standard error
    let ols = |lo: usize, hi: usize| -> DVector<f64> {
        let x = DMatrix::from_fn(hi - lo, 4, |i, j| match j {
            0 => 1.0,
            1 => g[lo + i][0],
            2 => g[lo + i][1],
            _ => r[lo + i],
        });
        let y = DVector::from_iterator(hi - lo, rtg[lo..hi].iter().copied());
        (x.transpose() * &x)
            .cholesky()
            .unwrap()
            .solve(&(x.transpose() * y))
    };
    let full = ols(0, m);
    let nb = 40;
    let bs = m / nb;
    let batches: Vec<DVector<f64>> = (0..nb).map(|b| ols(b * bs, (b + 1) * bs)).collect();
    for (j, want) in [(1, pop[0]), (2, pop[1]), (3, 0.0)] {
        let mean = batches.iter().map(|v| v[j]).sum::<f64>() / nb as f64;
        let sd =
            (batches.iter().map(|v| (v[j] - mean).powi(2)).sum::<f64>() / (nb - 1) as f64).sqrt();
        let se = sd / (nb as f64).sqrt();
        // batch means make the error ≈ N(0, se²) despite the strongly autocorrelated RTG
        // residuals; 4.5 se leaves a false-failure rate below 1e-5 per coefficient.
        assert!(
            (full[j] - want).abs() < 4.5 * se,
            "coef {j}: MC {} vs closed form {want} (se {se})",
            full[j]
        );
        assert!(se < 0.05, "se {se} too large for a meaningful check");
    }
}

#[test]
fn both_credit_routes_find_g_min_on_the_planted_model() {
    // Without r→g feedback the direct route's population coefficients are w_grᵀ(I − γA)⁻¹:
    // nonzero exactly on g^min = {0, 1} here (g1 → g0 → r).
    let mut model = planted();
    model.c = DVector::zeros(5);
    let truth = model.masks();
    let data = model.simulate(20, 400, 13);
    let learned = LassoLearner::new(params(Selection::Bic))
        .learn(&data)
        .unwrap();
    let s = structural_credit(&learned.masks);
    let gm = g_min(&truth);
    assert_eq!(gm, vec![0, 1]);
    assert!(SetMetrics::compare(&s, &gm).exact);
    let gamma = 0.7;
    let r0 = data.column(Var::r(0)).unwrap();
    let rtg = returns_to_go(r0, data.episodes(), gamma).unwrap();
    // drop the last 40 steps of every episode (0.7^40 ≈ 6e-7) so truncation is negligible
    let keep: Vec<usize> = (0..data.n()).filter(|&r| r % 400 < 360).collect();
    let sub = data.select_rows(&keep).unwrap();
    let rtg_sub: Vec<f64> = keep.iter().map(|&r| rtg[r]).collect();
    let dc = direct_credit(
        &sub,
        &rtg_sub,
        &params(Selection::CrossValidation {
            folds: 5,
            seed: 1,
            one_se: true,
        }),
    )
    .unwrap();
    let met = dc.metrics(&truth);
    assert!(met.exact, "{:?} {met:?} coef {:?}", dc.latents, dc.coef_g);
    // fitted coefficients near the population ones (SE ≈ 0.03 with autocorrelated residuals)
    let pop = population_rtg_coefficients(&model.a, &model.w_gr, gamma).unwrap();
    assert!(
        (dc.coef_g[0] - pop[0]).abs() < 0.15,
        "{} vs {}",
        dc.coef_g[0],
        pop[0]
    );
    assert!(!dc.reward || dc.coef_r.abs() < 0.1);
    assert!(direct_credit(&sub, &rtg_sub[1..], &params(Selection::Bic)).is_err());
}

#[test]
fn strong_rule_violation_is_caught_by_the_kkt_check() {
    // Correlated active pair of opposite signs: along the path the inactive feature's gradient
    // moves with slope G_3A G_AA⁻¹ s_A = (0.3 + 0.3)/(1 − 0.8) = 3 > 1, so the sequential strong
    // rule (which assumes slope ≤ 1) screens it out at λ = 0.35 although it is active there.
    let g = DMatrix::from_row_slice(3, 3, &[1.0, 0.8, 0.3, 0.8, 1.0, -0.3, 0.3, -0.3, 1.0]);
    let prob = GramProblem::new(g, vec![0.5, -0.5, 0.0], 10.0).unwrap();
    let lams = [0.5, 0.35];
    let tol = 1e-14;
    let (with, without) = screened_and_plain(&prob, &lams, tol);
    assert!(
        with.kkt_readds[1] >= 1,
        "expected a strong-rule miss: {:?}",
        with.kkt_readds
    );
    assert!(with.coefs[1][2] != 0.0);
    for k in 0..2 {
        // ½‖δ‖²_G ≤ gap for both; μ_min(G) ≈ 0.0169 > 0.01 ⇒ ‖δ‖ ≤ 2√(2·tol·yy/0.01)
        let bound = 2.0 * (2.0 * tol * 10.0 / 0.01f64).sqrt();
        for j in 0..3 {
            assert!((with.coefs[k][j] - without.coefs[k][j]).abs() < bound);
        }
        let v = prob.kkt_violation(&with.coefs[k], lams[k]);
        assert!(v <= (2.0 * with.gaps[k]).sqrt() + 1e-12, "KKT {v}");
    }
}

#[test]
fn strong_rule_miss_is_caught_when_the_sweeps_update_only_the_strong_set() {
    // Features 0 and 1 orthogonal (so coordinate descent solves their subproblem in one sweep,
    // before any active-set step refreshes the whole gradient), feature 2 correlated with both,
    // padded with 37 orthogonal features of zero correlation with y. Along the path
    // β_A = ±(0.5 − λ), so h_2 = −1.2·(0.5 − λ): slope 1.2 > 1, which the strong rule does not
    // expect. At λ = 0.26 (threshold 2·0.26 − 0.5 = 0.02 > |h_2(β = 0)| = 0) feature 2 is
    // screened out, yet |h_2| = 0.288 > λ at the strong set's solution. The strong set {0, 1}
    // is far below half of p = 40, so the sweeps keep only its gradient entries current and
    // feature 2 is seen only through the sync before the KKT check; without it h_2 stays 0
    // and feature 2 stays out of the solution.
    let p = 40;
    let mut g = DMatrix::identity(p, p);
    let head = [1.0, 0.0, 0.6, 0.0, 1.0, -0.6, 0.6, -0.6, 1.0];
    for i in 0..3 {
        for j in 0..3 {
            g[(i, j)] = head[3 * i + j];
        }
    }
    let mut c = vec![0.0; p];
    c[0] = 0.5;
    c[1] = -0.5;
    let prob = GramProblem::new(g, c, 10.0).unwrap();
    let lams = [0.5, 0.26, 0.1];
    let tol = 1e-14;
    let (with, without) = screened_and_plain(&prob, &lams, tol);
    assert!(with.kkt_readds[1] >= 1, "{:?}", with.kkt_readds);
    assert!(with.coefs[1][2] != 0.0);
    for k in 0..lams.len() {
        // ½‖δ‖²_G ≤ gap for both; the head's eigenvalues are 1 and 1 ± 0.6·√2, so
        // μ_min(G) ≈ 0.15 > 0.1 ⇒ ‖δ‖ ≤ 2√(2·tol·yy/0.1)
        let bound = 2.0 * (2.0 * tol * 10.0 / 0.1f64).sqrt();
        for j in 0..p {
            assert!((with.coefs[k][j] - without.coefs[k][j]).abs() < bound);
        }
        // the padding never enters: its gradient is c_j − G_jA β_A = 0
        assert!(with.coefs[k][3..].iter().all(|&b| b == 0.0));
        let v = prob.kkt_violation(&with.coefs[k], lams[k]);
        assert!(v <= (2.0 * with.gaps[k]).sqrt() + 1e-12, "KKT {v}");
    }
}

#[test]
fn active_set_solve_lands_on_the_exact_solution_of_an_ill_conditioned_path() {
    // AR(1) correlation G_ij = 0.95^|i−j| (condition number ≈ (1+ρ)/(1−ρ) = 39, where cyclic
    // coordinate descent needs many sweeps), c = Gβ* with a dense β* of alternating signs,
    // |β*_j| ≥ 0.5. At λ ≤ 1e-4·λ_max every feature is active with the signs of β*, so the
    // Lasso solution is known in closed form: β = G⁻¹(c − λ·sign(β*)).
    let p = 40;
    let g = DMatrix::from_fn(p, p, |i, j| 0.95f64.powi((i as i32 - j as i32).abs()));
    let bstar: Vec<f64> = (0..p)
        .map(|j| (0.5 + 0.5 * (j % 3) as f64 / 2.0) * if j % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    let c: Vec<f64> = (0..p)
        .map(|i| (0..p).map(|j| g[(i, j)] * bstar[j]).sum())
        .collect();
    let yy = 50.0;
    let prob = GramProblem::new(g.clone(), c.clone(), yy).unwrap();
    let lmax = prob.lambda_max();
    let lams: Vec<f64> = (0..30)
        .map(|k| lmax * 10f64.powf(-4.0 * k as f64 / 29.0))
        .collect();
    let tol = 1e-12;
    let sol = solve_path(
        &prob,
        &lams,
        &SolverOptions::new(tol, 100_000, true).unwrap(),
    )
    .unwrap();
    for k in 0..lams.len() {
        assert!(sol.converged[k], "λ#{k} not converged");
        // KKT holds to √(2·gap) at any point with that duality gap (module docs)
        let v = prob.kkt_violation(&sol.coefs[k], lams[k]);
        assert!(v <= (2.0 * sol.gaps[k]).sqrt() + 1e-12, "λ#{k}: KKT {v}");
    }
    let last = lams.len() - 1;
    let rhs = DVector::from_iterator(p, (0..p).map(|j| c[j] - lams[last] * bstar[j].signum()));
    let exact = g.cholesky().unwrap().solve(&rhs);
    for j in 0..p {
        // the active-set step solves this very system (a Cholesky of the well-scaled G with
        // condition number 39: relative error ~1e-14); 1e-9 leaves room for the last sweep
        assert!(
            (sol.coefs[last][j] - exact[j]).abs() < 1e-9,
            "β_{j}: {} vs {}",
            sol.coefs[last][j],
            exact[j]
        );
    }
    // the face solve ends the low-λ end in a handful of sweeps (one try after 4 sweeps, the
    // confirming sweep, a second try after 16 if the first face was wrong)
    assert!(sol.sweeps[last] <= 17, "sweeps {:?}", sol.sweeps);
}
