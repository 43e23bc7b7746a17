//! The linear L1-sparse mask learner (the paper's J_reg of §3.1 in its linear form):
//! per target Y ∈ {g_{i,t}, r_t}, a Lasso of Y on all of L_{t-1} = (g_{t-1}, a_{t-1}, r_{t-1});
//! the support is the estimated parent set, so the masks follow from corrected Theorem 2
//! (in the linear-Gaussian model the population partial-regression coefficients are the
//! structural weights).
//!
//! Pipeline ([`LassoLearner::fit`]):
//! 1. [`Design::from_lagged`] centers the columns (one-hot for discrete actions) and one gemm
//!    gives the covariance of every column; each target's standardized [`GramProblem`] is cut
//!    out of it (see [`design`] for the scaling).
//! 2. [`solve_path`] solves the log-spaced λ path (default 50 values from λ_max to 1e-3·λ_max)
//!    by coordinate descent with warm starts, strong-rule screening + KKT checks and
//!    duality-gap stopping (see [`path`]).
//! 3. λ (or the support) is chosen per target by BIC / EBIC, episode-wise K-fold CV, or
//!    stability selection, optionally after an adaptive or thresholded stage
//!    ([`hyperparams`]).
//!
//! Targets are fitted in parallel with rayon; every target's computation is sequential and
//! results are collected in target order, so the output is bit-identical for any thread count.
//!
//! Coefficients are reported on the original scale with an intercept
//! (β_j = β^std_j / sd(x_j), b₀ = ȳ − Σ β_j x̄_j).
//!
//! ```
//! use adacred_causal::{LaggedData, Var};
//! use adacred_causal::lasso::{LassoLearner, LassoParams};
//! use rand::{SeedableRng, rngs::ChaCha8Rng};
//! use rand_distr::StandardNormal;
//! // g1 → g0 → r, g1 autonomous: g0_t = 0.8·g1_{t-1} + ε, r_t = g0_{t-1} + ε
//! let mut rng = ChaCha8Rng::seed_from_u64(1);
//! let mut e = || -> f64 { rand::RngExt::sample(&mut rng, StandardNormal) };
//! let n = 2000;
//! let (mut g0, mut g1, mut r) = (vec![0.0; n + 1], vec![0.0; n + 1], vec![0.0; n + 1]);
//! for t in 1..=n {
//!     g1[t] = e();
//!     g0[t] = 0.8 * g1[t - 1] + e();
//!     r[t] = g0[t - 1] + e();
//! }
//! let cols = vec![Var::g(0, -1), Var::g(1, -1), Var::r(-1), Var::g(0, 0), Var::g(1, 0), Var::r(0)];
//! let data: Vec<f64> = [&g0[..n], &g1[..n], &r[..n], &g0[1..], &g1[1..], &r[1..]].concat();
//! let lagged = LaggedData::new(cols, data, vec![0; n], 2, 0, None).unwrap();
//! let fit = LassoLearner::new(LassoParams::new().check().unwrap()).fit(&lagged).unwrap();
//! let m = &fit.structure.masks;
//! assert!(m.g_to_g(0, 1) && m.g_to_r(0));
//! assert_eq!(m.n_edges(), 2);
//! ```

pub mod design;
pub mod hyperparams;
pub mod path;
pub mod rule;
pub mod select;
pub mod stability;

pub use design::{CONSTANT_REL_TOL, Design, Feature};
pub use hyperparams::{
    LassoParams, LassoValidParams, Refinement, Selection, StabilityParams, SubsampleUnit,
};
pub use path::{GramProblem, PathSolution, SolverOptions, solve_path};
pub use rule::SelectionRule;
pub use select::episode_folds;

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::learn::{
    FeatureCoef, LearnedStructure, MaskLearner, ScoreKind, StructureBuilder, TargetSummary,
};
use design::{BlockStats, Moments, StdProblem, collinear_pairs};
use select::{argmin, information_criterion, ols, one_se, rss_over_n};

/// The full-data Lasso path of one target.
#[derive(Debug, Clone)]
pub struct LassoPath {
    /// Target label (`g3@0`, `r@0`, or the label given to [`Design::from_columns`]).
    pub target: String,
    /// All candidate features of the design (coefficient vectors follow this order).
    pub features: Vec<Feature>,
    /// The λ values (units of the target; standardized X).
    pub lambdas: Vec<f64>,
    /// β^std(λ_k) per feature: coefficients on the standardized X (0 for dropped features).
    pub coef_std: Vec<Vec<f64>>,
    /// β(λ_k) per feature on the original scale.
    pub coef: Vec<Vec<f64>>,
    /// Intercept b₀(λ_k) on the original scale.
    pub intercept: Vec<f64>,
    /// The solved Gram problem (standardized; rescaled by the adaptive weights if any) and the
    /// raw solver output on it, for checks such as KKT.
    pub problem: GramProblem,
    /// Design-feature index of each column of `problem`.
    pub problem_features: Vec<usize>,
    /// The raw solver output on `problem` (gaps, sweeps, convergence, KKT re-adds).
    pub solution: PathSolution,
    /// Feature means and population standard deviations (0 for dropped features).
    pub x_mean: Vec<f64>,
    /// Population standard deviation of each feature (0 where dropped as constant).
    pub x_scale: Vec<f64>,
    /// Target mean.
    pub y_mean: f64,
    /// Target population standard deviation.
    pub y_scale: f64,
}

/// The result for one target: path, chosen λ, coefficients, support, scores.
#[derive(Debug, Clone)]
pub struct TargetFit {
    /// Target label.
    pub target: String,
    /// The full-data path (`None` if the target is constant).
    pub path: Option<LassoPath>,
    /// Chosen λ (`None` for stability selection or a constant target).
    pub lambda: Option<f64>,
    /// Index of the chosen λ on the path.
    pub lambda_index: Option<usize>,
    /// Final coefficients per design feature, original scale: the Lasso at the chosen λ
    /// (CV), or the OLS refit on its support (BIC/EBIC with `bic_refit`, the model the
    /// criterion scored: post-Lasso), or the OLS refit on the stable set (stability
    /// selection); then the threshold stage if any.
    pub coef: Vec<f64>,
    /// The same on the standardized X.
    pub coef_std: Vec<f64>,
    /// Intercept, original scale.
    pub intercept: f64,
    /// Selected features (coef ≠ 0, or stable).
    pub selected: Vec<bool>,
    /// Edge score per feature: |β^std_j|/sd(y), or the selection probability (stability).
    pub score: Vec<f64>,
    /// What `score` measures.
    pub score_kind: ScoreKind,
    /// The criterion along the path: BIC/EBIC value or CV mean squared error (empty for
    /// stability selection).
    pub criterion: Vec<f64>,
    /// Standard error of the CV error along the path (CV only).
    pub criterion_se: Vec<f64>,
    /// Handled problems (constant columns, non-convergence, collinearity, fallbacks).
    pub warnings: Vec<String>,
}

impl TargetFit {
    /// The selected features.
    pub fn selected_features(&self, features: &[Feature]) -> Vec<Feature> {
        features
            .iter()
            .zip(&self.selected)
            .filter(|(_, s)| **s)
            .map(|(f, _)| *f)
            .collect()
    }
}

/// The learner's full output: the common [`LearnedStructure`] plus every target's fit.
#[derive(Debug, Clone)]
pub struct LassoFit {
    /// Masks, scores and per-target summaries (the common learner output).
    pub structure: LearnedStructure,
    /// The design features (coefficient order of every [`TargetFit`]).
    pub features: Vec<Feature>,
    /// One fit per target, in the data's target order.
    pub fits: Vec<TargetFit>,
}

/// The Lasso mask learner. Construct with checked [`LassoValidParams`].
#[derive(Debug, Clone, Default)]
pub struct LassoLearner {
    params: LassoValidParams,
}

/// A solved path of one target on some moments (full data, a fold, a subsample).
struct Solved {
    sp: StdProblem,
    /// Positions into `sp.kept` that enter `problem`, and their rescale factors.
    sub: Vec<usize>,
    w: Vec<f64>,
    problem: GramProblem,
    sol: PathSolution,
}

impl Solved {
    /// β^std over `sp.kept` at λ index k.
    fn beta_std(&self, k: usize) -> Vec<f64> {
        let mut b = vec![0.0; self.sp.kept.len()];
        for (a, &pos) in self.sub.iter().enumerate() {
            b[pos] = self.w[a] * self.sol.coefs[k][a];
        }
        b
    }
    /// Original-scale coefficients over `sp.kept` and the intercept for β^std over kept.
    fn to_original(&self, beta_std: &[f64]) -> (Vec<f64>, f64) {
        let coef: Vec<f64> = beta_std
            .iter()
            .zip(&self.sp.scale)
            .map(|(b, s)| b / s)
            .collect();
        let b0 = self.sp.mean_y
            - coef
                .iter()
                .zip(&self.sp.mean_x)
                .map(|(c, m)| c * m)
                .sum::<f64>();
        (coef, b0)
    }
}

/// Where the λ values come from.
#[derive(Clone, Copy)]
enum Lambdas<'a> {
    Ratios(&'a [f64]),
    Absolute(&'a [f64]),
}

/// Solves the path of `target` on `mom` over the candidate features with weight > 0
/// (`weights[j]` is the adaptive rescale factor of design feature j; `None` = all 1).
fn solve_on(
    mom: &Moments,
    nf: usize,
    target: usize,
    weights: Option<&[f64]>,
    lambdas: Lambdas<'_>,
    opts: &SolverOptions,
) -> Result<Option<Solved>> {
    let cand: Vec<usize> = match weights {
        None => (0..nf).collect(),
        Some(w) => (0..nf).filter(|&j| w[j] > 0.0).collect(),
    };
    let Some(sp) = mom.standardized(nf, target, &cand)? else {
        return Ok(None);
    };
    let sub: Vec<usize> = (0..sp.kept.len()).collect();
    let w: Vec<f64> = match weights {
        None => vec![1.0; sub.len()],
        Some(wt) => sp.kept.iter().map(|&j| wt[j]).collect(),
    };
    let problem = if weights.is_none() {
        sp.problem.clone()
    } else {
        let p = sub.len();
        let g0 = sp.problem.gram();
        let g = DMatrix::from_fn(p, p, |a, b| w[a] * w[b] * g0[(a, b)]);
        let c = sp
            .problem
            .xty()
            .iter()
            .zip(&w)
            .map(|(c, w)| c * w)
            .collect();
        GramProblem::new(g, c, sp.problem.yty())?
    };
    let lams: Vec<f64> = match lambdas {
        Lambdas::Absolute(l) => l.to_vec(),
        Lambdas::Ratios(r) => {
            let lmax = problem.lambda_max();
            if lmax <= 0.0 {
                // y uncorrelated with every feature: the path is identically zero.
                vec![f64::MIN_POSITIVE; r.len()]
            } else {
                r.iter().map(|x| x * lmax).collect()
            }
        }
    };
    let sol = solve_path(&problem, &lams, opts)?;
    Ok(Some(Solved {
        sp,
        sub,
        w,
        problem,
        sol,
    }))
}

/// Selected design features of a subsample fit at λ index k.
fn support_at(s: &Solved, k: usize) -> Vec<usize> {
    s.sub
        .iter()
        .enumerate()
        .filter(|(a, _)| s.sol.coefs[k][*a] != 0.0)
        .map(|(_, &pos)| s.sp.kept[pos])
        .collect()
}

fn zero_fit(target: &str, nf: usize, mean: f64, kind: ScoreKind) -> TargetFit {
    TargetFit {
        target: target.to_string(),
        path: None,
        lambda: None,
        lambda_index: None,
        coef: vec![0.0; nf],
        coef_std: vec![0.0; nf],
        intercept: mean,
        selected: vec![false; nf],
        score: vec![0.0; nf],
        score_kind: kind,
        criterion: Vec::new(),
        criterion_se: Vec::new(),
        warnings: vec![format!(
            "target {target} is constant: no parents, intercept = its mean"
        )],
    }
}

/// Precomputed sufficient statistics for the selection rule.
pub(crate) struct Prepared {
    pub(crate) full: Moments,
    /// CV: (train moments, test block) per fold.
    pub(crate) cv: Vec<(Moments, BlockStats)>,
    /// Stability: moments of each half-sample.
    pub(crate) halves: Vec<Moments>,
}

/// How the selection rule cuts the rows into blocks: CV folds by episode, stability
/// subsampling blocks, or one block (BIC / EBIC).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct BlockPlan {
    /// Block of every row.
    pub(crate) row_block: Vec<usize>,
    /// Number of blocks.
    pub(crate) n_blocks: usize,
    /// Stability: the blocks of each half-sample.
    halves: Vec<Vec<usize>>,
}

/// What a target fit reads besides the moments: feature and target names and the centering
/// shift of every column (features then targets) the block statistics were taken around.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FitContext<'a> {
    pub(crate) features: &'a [Feature],
    pub(crate) targets: &'a [String],
    pub(crate) shift: &'a [f64],
}

impl<'a> FitContext<'a> {
    fn of(design: &'a Design<'_>) -> Self {
        FitContext {
            features: design.features(),
            targets: design.targets(),
            shift: design.shift(),
        }
    }
}

impl LassoLearner {
    /// A learner with the given checked parameters.
    pub fn new(params: LassoValidParams) -> Self {
        LassoLearner { params }
    }

    /// The parameters.
    pub fn params(&self) -> &LassoValidParams {
        &self.params
    }

    /// Learns the masks of a lagged view: every target (g_{i,0}, r_0) on all lagged columns.
    ///
    /// `g_to_o` of the result is 1 for every latent (not learnable from lagged data; see
    /// [`crate::MaskLearner`]).
    ///
    /// # Errors
    /// As [`Design::from_lagged`] and [`LassoLearner::fit_design`].
    pub fn fit(&self, data: &LaggedData) -> Result<LassoFit> {
        Ok(self.fit_moments(data)?.0)
    }

    /// As [`LassoLearner::fit`], plus a Fisher-z test built from the same pass over the data
    /// ([`crate::FisherZ::from_covariance`] on the design's covariance of the lagged features
    /// with every column), so a confirmation of the learned edges needs no second covariance.
    /// `None` when an action is discrete (the design holds its dummies, not the column): then
    /// build [`crate::FisherZ::new`] on the data.
    ///
    /// The covariance has divisor n (the Fisher-z engine's own has n − 1); partial correlations
    /// do not depend on it. Entries between two time-0 targets are not computed (0): no
    /// confirmation query reads them (the child is the only time-0 variable of a test).
    ///
    /// # Errors
    /// As [`LassoLearner::fit`] and [`crate::FisherZ::from_covariance`].
    pub fn fit_with_fisher_z(
        &self,
        data: &LaggedData,
    ) -> Result<(LassoFit, Option<crate::ci::FisherZ>)> {
        let (fit, full) = self.fit_moments(data)?;
        if fit.features.iter().any(|f| f.level.is_some()) {
            return Ok((fit, None));
        }
        let vars: Vec<crate::var::Var> = fit
            .features
            .iter()
            .map(|f| f.var)
            .chain(data.targets())
            .collect();
        let fz = crate::ci::FisherZ::from_covariance(vars, full.cov, data.n())?;
        Ok((fit, Some(fz)))
    }

    /// [`LassoLearner::fit`] and the full-data moments of its design.
    fn fit_moments(&self, data: &LaggedData) -> Result<(LassoFit, Moments)> {
        let design = Design::from_lagged(data)?;
        let (fits, full) = self.fit_design_moments(&design)?;
        let kind = fits
            .first()
            .map_or(ScoreKind::CoefficientMagnitude, |f| f.score_kind);
        let mut b = StructureBuilder::new(data.d(), data.m(), kind)?;
        let targets = data.targets();
        for (fit, &tv) in fits.iter().zip(&targets) {
            for (j, f) in design.features().iter().enumerate() {
                b.edge(f.var, tv, fit.selected[j], fit.score[j])?;
            }
            for w in &fit.warnings {
                b.warn(w.clone());
            }
            b.target(TargetSummary {
                target: tv,
                lambda: fit.lambda,
                intercept: Some(fit.intercept),
                coefficients: design
                    .features()
                    .iter()
                    .zip(&fit.coef)
                    .filter(|(_, c)| **c != 0.0)
                    .map(|(f, &c)| FeatureCoef {
                        feature: f.to_string(),
                        coef: c,
                    })
                    .collect(),
                n_selected: fit.selected.iter().filter(|&&s| s).count(),
            });
        }
        let structure = b.finish(self.name());
        Ok((
            LassoFit {
                structure,
                features: design.features().to_vec(),
                fits,
            },
            full,
        ))
    }

    /// The row blocks the selection rule needs on data with these episode ids (one per row).
    ///
    /// # Errors
    /// As [`select::blocks_by_episode`] and [`stability::plan`] (too few episodes).
    pub(crate) fn block_plan(&self, episodes: &[u32]) -> Result<BlockPlan> {
        match self.params.selection() {
            Selection::CrossValidation { folds, seed, .. } => Ok(BlockPlan {
                row_block: select::blocks_by_episode(episodes, *folds, *seed, "cv.folds")?,
                n_blocks: *folds,
                halves: Vec::new(),
            }),
            Selection::Stability(sp) => {
                let plan = stability::plan(episodes, sp)?;
                Ok(BlockPlan {
                    row_block: plan.row_block,
                    n_blocks: plan.n_blocks,
                    halves: plan.halves,
                })
            }
            _ => Ok(BlockPlan {
                row_block: vec![0; episodes.len()],
                n_blocks: 1,
                halves: Vec::new(),
            }),
        }
    }

    /// The selection rule's moments from the statistics of every block of `plan` (columns
    /// shifted by `shift`): the full moments, and the CV train/test splits or the stability
    /// half-samples.
    pub(crate) fn prepared_from_blocks(
        &self,
        shift: &[f64],
        stats: &[BlockStats],
        plan: &BlockPlan,
    ) -> Prepared {
        let all: Vec<&BlockStats> = stats.iter().collect();
        let full = design::moments_of_blocks(shift, &all);
        let mut prep = Prepared {
            full,
            cv: Vec::new(),
            halves: Vec::new(),
        };
        match self.params.selection() {
            Selection::CrossValidation { folds, .. } => {
                prep.cv = (0..*folds)
                    .map(|k| {
                        let train: Vec<&BlockStats> = stats
                            .iter()
                            .enumerate()
                            .filter(|(i, _)| *i != k)
                            .map(|(_, b)| b)
                            .collect();
                        (design::moments_of_blocks(shift, &train), stats[k].clone())
                    })
                    .collect();
            }
            Selection::Stability(_) => {
                prep.halves = plan
                    .halves
                    .par_iter()
                    .map(|h| {
                        let bs: Vec<&BlockStats> = h.iter().map(|&b| &stats[b]).collect();
                        design::moments_of_blocks(shift, &bs)
                    })
                    .collect();
            }
            _ => {}
        }
        prep
    }

    fn prepare(&self, design: &Design) -> Result<Prepared> {
        match self.params.selection() {
            Selection::CrossValidation { .. } | Selection::Stability(_) => {
                let plan = self.block_plan(design.episodes())?;
                let stats = design.block_stats(&plan.row_block, plan.n_blocks);
                Ok(self.prepared_from_blocks(design.shift(), &stats, &plan))
            }
            _ => Ok(Prepared {
                full: design.full_moments(),
                cv: Vec::new(),
                halves: Vec::new(),
            }),
        }
    }

    /// The warnings [`LassoLearner::fit_design`] puts on its first target: collinear feature
    /// pairs of the full moments (a property of the features, reported once).
    pub(crate) fn collinearity_warnings(
        &self,
        features: &[Feature],
        full: &Moments,
    ) -> Result<Vec<String>> {
        let nf = features.len();
        let mut common = Vec::new();
        let all: Vec<usize> = (0..nf).collect();
        if let Some(sp) = full.standardized(nf, 0, &all)? {
            for (a, b) in collinear_pairs(sp.problem.gram()) {
                common.push(format!(
                    "features {} and {} are collinear (|corr| > 1 - 1e-10): the Lasso solution \
                     is not unique (only the sum of their coefficients is); coordinate descent \
                     returns a deterministic split",
                    features[sp.kept[a]], features[sp.kept[b]]
                ));
            }
        }
        Ok(common)
    }

    /// Fits every target of a design (the data-source-agnostic entry point; the direct credit
    /// route uses it with (g_t, r_t) features and a return-to-go target).
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] for CV/stability settings the data cannot support (e.g.
    /// more folds than episodes); [`CausalError::Numerical`] if a solver quantity is not finite.
    pub fn fit_design(&self, design: &Design) -> Result<Vec<TargetFit>> {
        Ok(self.fit_design_moments(design)?.0)
    }

    /// [`LassoLearner::fit_design`] and the full-data moments it fitted on.
    fn fit_design_moments(&self, design: &Design) -> Result<(Vec<TargetFit>, Moments)> {
        let prep = self.prepare(design)?;
        let common = self.collinearity_warnings(design.features(), &prep.full)?;
        let ctx = FitContext::of(design);
        let fits: Vec<Result<TargetFit>> = (0..design.targets().len())
            .into_par_iter()
            .map(|t| self.fit_target(&ctx, &prep, t))
            .collect();
        let mut out = Vec::with_capacity(fits.len());
        for (i, f) in fits.into_iter().enumerate() {
            let mut f = f?;
            if i == 0 {
                f.warnings.splice(0..0, common.iter().cloned());
            }
            out.push(f);
        }
        Ok((out, prep.full))
    }

    fn adaptive_weights(
        &self,
        mom: &Moments,
        nf: usize,
        target: usize,
        gamma: f64,
        warnings: &mut Vec<String>,
        label: &str,
    ) -> Result<Option<Vec<f64>>> {
        let all: Vec<usize> = (0..nf).collect();
        let Some(sp) = mom.standardized(nf, target, &all)? else {
            return Ok(None);
        };
        let idx: Vec<usize> = (0..sp.kept.len()).collect();
        let b = match ols(sp.problem.gram(), sp.problem.xty(), &idx) {
            Some(b) => b,
            None => {
                warnings.push(format!(
                    "target {label}: standardized design singular; adaptive weights from a ridge \
                     fit with penalty 1e-8"
                ));
                let p = idx.len();
                let g = sp.problem.gram() + DMatrix::identity(p, p) * 1e-8;
                ols(&g, sp.problem.xty(), &idx).ok_or_else(|| {
                    CausalError::Numerical(format!(
                        "target {label}: ridge initial fit of the adaptive Lasso failed"
                    ))
                })?
            }
        };
        let mut w = vec![0.0; nf];
        for (a, &j) in sp.kept.iter().enumerate() {
            let v = b[a].abs().powf(gamma);
            w[j] = if v.is_finite() && v > 1e-300 { v } else { 0.0 };
        }
        Ok(Some(w))
    }

    /// Fits target `t` of `ctx` on prepared moments (the common core of
    /// [`LassoLearner::fit_design`] and the multi-horizon credit route).
    pub(crate) fn fit_target(
        &self,
        ctx: &FitContext<'_>,
        prep: &Prepared,
        t: usize,
    ) -> Result<TargetFit> {
        let params = &self.params;
        let opts = SolverOptions::from(params);
        let nf = ctx.features.len();
        let label = ctx.targets[t].clone();
        let stability = matches!(params.selection(), Selection::Stability(_));
        let kind = if stability {
            ScoreKind::SelectionProbability
        } else {
            ScoreKind::CoefficientMagnitude
        };
        let mut warnings = Vec::new();
        let weights = match params.refinement() {
            Refinement::Adaptive { gamma } => {
                self.adaptive_weights(&prep.full, nf, t, gamma, &mut warnings, &label)?
            }
            _ => None,
        };
        let ratios = params.ratios();
        let Some(full) = solve_on(
            &prep.full,
            nf,
            t,
            weights.as_deref(),
            Lambdas::Ratios(&ratios),
            &opts,
        )?
        else {
            return Ok(zero_fit(&label, nf, prep.full.mean[nf + t], kind));
        };
        for &j in &full.sp.dropped {
            warnings.push(format!(
                "target {label}: feature {} is constant, dropped (coefficient 0)",
                ctx.features[j]
            ));
        }
        let n_bad = full.sol.converged.iter().filter(|c| !**c).count();
        if n_bad > 0 {
            let worst = full.sol.gaps.iter().fold(0.0f64, |a, &b| a.max(b));
            warnings.push(format!(
                "target {label}: duality gap above tol·yy at {n_bad} of {} λ values (largest gap \
                 {worst:.3e}); raise max_sweeps",
                full.sol.lambdas.len()
            ));
        }
        let lambdas = full.sol.lambdas.clone();
        let kpath = lambdas.len();
        let n = prep.full.n;
        let yy = full.sp.problem.yty();
        let p_cand = full.sub.len();

        // Selection.
        let mut criterion = Vec::new();
        let mut criterion_se = Vec::new();
        let mut chosen: Option<usize> = None;
        let mut stable: Option<(Vec<f64>, f64)> = None;
        match params.selection() {
            Selection::Bic | Selection::Ebic { .. } => {
                let gamma = match params.selection() {
                    Selection::Ebic { gamma } => *gamma,
                    _ => 0.0,
                };
                let g = full.sp.problem.gram();
                let c = full.sp.problem.xty();
                let mut last: Option<(Vec<usize>, f64)> = None;
                let mut refit_failed = false;
                for k in 0..kpath {
                    let beta = full.beta_std(k);
                    let supp: Vec<usize> = (0..beta.len()).filter(|&a| beta[a] != 0.0).collect();
                    let rss = if params.bic_refit() {
                        match &last {
                            Some((s, r)) if *s == supp => *r,
                            _ => {
                                let r = match ols(g, c, &supp) {
                                    Some(b) => {
                                        let bc: f64 =
                                            supp.iter().zip(&b).map(|(&j, v)| v * c[j]).sum();
                                        (yy - bc).max(0.0)
                                    }
                                    None => {
                                        refit_failed = true;
                                        rss_over_n(g, c, yy, &beta)
                                    }
                                };
                                last = Some((supp.clone(), r));
                                r
                            }
                        }
                    } else {
                        rss_over_n(g, c, yy, &beta)
                    };
                    criterion.push(information_criterion(n, rss, yy, supp.len(), p_cand, gamma));
                }
                if refit_failed {
                    warnings.push(format!(
                        "target {label}: OLS refit singular on some supports (collinear \
                         features); BIC used the Lasso residuals there"
                    ));
                }
                chosen = Some(argmin(&criterion));
            }
            Selection::CrossValidation {
                folds,
                one_se: use_1se,
                ..
            } => {
                // folds in parallel, collected in fold order (bit-identical for any thread count)
                let per_fold: Vec<Result<(usize, Vec<f64>)>> = prep
                    .cv
                    .par_iter()
                    .map(|(train, test)| {
                        let s = solve_on(
                            train,
                            nf,
                            t,
                            weights.as_deref(),
                            Lambdas::Absolute(&lambdas),
                            &opts,
                        )?;
                        let sse = (0..kpath)
                            .map(|k| match &s {
                                None => design::block_sse(
                                    ctx.shift,
                                    nf,
                                    test,
                                    t,
                                    &[],
                                    &[],
                                    train.mean[nf + t],
                                ),
                                Some(s) => {
                                    let (coef, b0) = s.to_original(&s.beta_std(k));
                                    design::block_sse(ctx.shift, nf, test, t, &s.sp.kept, &coef, b0)
                                }
                            })
                            .collect();
                        Ok((test.n, sse))
                    })
                    .collect();
                let mut sse = Vec::with_capacity(*folds);
                let mut nte = Vec::with_capacity(*folds);
                for r in per_fold {
                    let (nt, e) = r?;
                    nte.push(nt);
                    sse.push(e);
                }
                let ntot: usize = nte.iter().sum();
                for k in 0..kpath {
                    let tot: f64 = sse.iter().map(|s| s[k]).sum();
                    criterion.push(tot / ntot as f64);
                    let mses: Vec<f64> = (0..*folds)
                        .map(|f| sse[f][k] / nte[f].max(1) as f64)
                        .collect();
                    let mean = mses.iter().sum::<f64>() / *folds as f64;
                    let var = mses.iter().map(|m| (m - mean).powi(2)).sum::<f64>()
                        / (*folds as f64 - 1.0);
                    criterion_se.push((var / *folds as f64).sqrt());
                }
                chosen = Some(if *use_1se {
                    one_se(&criterion, &criterion_se)
                } else {
                    argmin(&criterion)
                });
            }
            Selection::Stability(sp) => {
                let lmax = lambdas[0].max(full.problem.lambda_max());
                let kmax = lambdas
                    .iter()
                    .take_while(|&&l| l >= sp.min_lambda_ratio * lmax * (1.0 - 1e-12))
                    .count()
                    .max(1);
                let sub_l = &lambdas[..kmax];
                // half-samples in parallel; supports collected in order, counts summed after
                let supports: Vec<Result<Option<Vec<Vec<usize>>>>> = prep
                    .halves
                    .par_iter()
                    .map(|half| {
                        Ok(solve_on(
                            half,
                            nf,
                            t,
                            weights.as_deref(),
                            Lambdas::Absolute(sub_l),
                            &opts,
                        )?
                        .map(|s| (0..kmax).map(|k| support_at(&s, k)).collect()))
                    })
                    .collect();
                let mut counts = vec![vec![0u32; nf]; kmax];
                for sup in supports {
                    if let Some(sup) = sup? {
                        for (ck, sk) in counts.iter_mut().zip(sup) {
                            for j in sk {
                                ck[j] += 1;
                            }
                        }
                    }
                }
                stable = Some((
                    stability::max_probability(&counts, nf, prep.halves.len()),
                    sp.threshold,
                ));
            }
        }

        // Final coefficients.
        let mut coef_std_kept;
        match (&stable, chosen) {
            (Some((prob, thr)), _) => {
                let thr = *thr;
                let sel: Vec<usize> = (0..full.sp.kept.len())
                    .filter(|&a| prob[full.sp.kept[a]] >= thr)
                    .collect();
                coef_std_kept = vec![0.0; full.sp.kept.len()];
                match ols(full.sp.problem.gram(), full.sp.problem.xty(), &sel) {
                    Some(b) => {
                        for (&a, v) in sel.iter().zip(b) {
                            coef_std_kept[a] = v;
                        }
                    }
                    None => {
                        warnings.push(format!(
                            "target {label}: OLS refit on the stable set is singular; \
                             coefficients reported as 0 (support still from the probabilities)"
                        ));
                        for &a in &sel {
                            coef_std_kept[a] = f64::MIN_POSITIVE;
                        }
                    }
                }
            }
            (None, Some(k)) => {
                coef_std_kept = full.beta_std(k);
                let bic = matches!(params.selection(), Selection::Bic | Selection::Ebic { .. });
                if bic && params.bic_refit() {
                    // post-Lasso: report the OLS refit the criterion scored
                    let supp: Vec<usize> = (0..coef_std_kept.len())
                        .filter(|&a| coef_std_kept[a] != 0.0)
                        .collect();
                    if let Some(b) = ols(full.sp.problem.gram(), full.sp.problem.xty(), &supp) {
                        for (&a, v) in supp.iter().zip(b) {
                            // an OLS coefficient of exactly 0 keeps the edge selected
                            coef_std_kept[a] = if v == 0.0 { f64::MIN_POSITIVE } else { v };
                        }
                    }
                }
            }
            (None, None) => {
                return Err(CausalError::Numerical(format!(
                    "target {label}: the selection rule chose nothing"
                )));
            }
        }
        if let Refinement::Threshold { tau } = params.refinement() {
            let sd_y = full.sp.sd_y;
            for b in &mut coef_std_kept {
                if b.abs() / sd_y < tau {
                    *b = 0.0;
                }
            }
        }
        let (coef_kept, intercept) = full.to_original(&coef_std_kept);
        let mut coef = vec![0.0; nf];
        let mut coef_std = vec![0.0; nf];
        let mut selected = vec![false; nf];
        let mut score = vec![0.0; nf];
        for (a, &j) in full.sp.kept.iter().enumerate() {
            let tiny = coef_std_kept[a] == f64::MIN_POSITIVE;
            coef_std[j] = if tiny { 0.0 } else { coef_std_kept[a] };
            coef[j] = if tiny { 0.0 } else { coef_kept[a] };
            selected[j] = coef_std_kept[a] != 0.0;
            score[j] = coef_std[j].abs() / full.sp.sd_y;
        }
        if let Some((prob, _)) = &stable {
            score.clone_from(prob);
        }
        let path = self.make_path(ctx, &prep.full.mean, t, &full);
        Ok(TargetFit {
            target: label,
            lambda: chosen.map(|k| lambdas[k]),
            lambda_index: chosen,
            coef,
            coef_std,
            intercept,
            selected,
            score,
            score_kind: kind,
            criterion,
            criterion_se,
            warnings,
            path: Some(path),
        })
    }

    fn make_path(&self, ctx: &FitContext<'_>, mean: &[f64], t: usize, s: &Solved) -> LassoPath {
        let nf = ctx.features.len();
        let k = s.sol.lambdas.len();
        let mut coef_std = Vec::with_capacity(k);
        let mut coef = Vec::with_capacity(k);
        let mut intercept = Vec::with_capacity(k);
        for kk in 0..k {
            let b = s.beta_std(kk);
            let (o, b0) = s.to_original(&b);
            let mut cs = vec![0.0; nf];
            let mut co = vec![0.0; nf];
            for (a, &j) in s.sp.kept.iter().enumerate() {
                cs[j] = b[a];
                co[j] = o[a];
            }
            coef_std.push(cs);
            coef.push(co);
            intercept.push(b0);
        }
        let mut x_mean = mean[..nf].to_vec();
        let mut x_scale = vec![0.0; nf];
        for (a, &j) in s.sp.kept.iter().enumerate() {
            x_mean[j] = s.sp.mean_x[a];
            x_scale[j] = s.sp.scale[a];
        }
        LassoPath {
            target: ctx.targets[t].clone(),
            features: ctx.features.to_vec(),
            lambdas: s.sol.lambdas.clone(),
            coef_std,
            coef,
            intercept,
            problem: s.problem.clone(),
            problem_features: s.sub.iter().map(|&pos| s.sp.kept[pos]).collect(),
            solution: s.sol.clone(),
            x_mean,
            x_scale,
            y_mean: s.sp.mean_y,
            y_scale: s.sp.sd_y,
        }
    }
}

impl MaskLearner for LassoLearner {
    fn name(&self) -> &'static str {
        "lasso"
    }
    fn learn(&self, data: &LaggedData) -> Result<LearnedStructure> {
        Ok(self.fit(data)?.structure)
    }
}

/// The full-data Lasso path of every target of `design` (one Gram for all; targets in
/// parallel). Constant targets are skipped (`None`). λ selection is not run.
///
/// # Errors
/// As [`solve_path`].
pub fn lasso_paths(design: &Design, params: &LassoValidParams) -> Result<Vec<Option<LassoPath>>> {
    let learner = LassoLearner::new(params.clone());
    let full = design.full_moments();
    let nf = design.features().len();
    let ratios = params.ratios();
    let opts = SolverOptions::from(params);
    let ctx = FitContext::of(design);
    (0..design.targets().len())
        .into_par_iter()
        .map(|t| {
            Ok(
                solve_on(&full, nf, t, None, Lambdas::Ratios(&ratios), &opts)?
                    .map(|s| learner.make_path(&ctx, &full.mean, t, &s)),
            )
        })
        .collect()
}
