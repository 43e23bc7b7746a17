//! `adacred learn-masks` / `adacred.learn_masks`: the sparse mask learners (the paper's J_reg,
//! §3.1: the Lasso, or the masked nonlinear world model), their resampling units and the credit
//! routes derived from the learned masks, with the object `--json` prints (the Python
//! `to_dict()`).

use adacred_causal::credit::SetMetrics;
use adacred_causal::recover::{RecoveryMetrics, compare_masks};
use adacred_causal::{
    CausalError, Confirmation, CreditAnalysis, CreditAnalysisReport, LaggedData, LearnedStructure,
    MaskLearner, Masks, VarNames, g_min, structural_credit,
};
use adacred_model::{MaskedWorldModel, WorldModelConfig};
use adacred_synthetic::Dataset;
use serde_json::{Value, json};

use super::ArgStyle;
use crate::error::{ExperimentsError, Result};

/// The learners `method` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// `lasso`: linear, Gram coordinate descent, with the Fisher-z confirmation and the credit
    /// routes of [`CreditAnalysis`].
    Lasso,
    /// `masked-mlp`: the masked nonlinear world model ([`MaskedWorldModel`]: per-target MLPs
    /// with gated inputs, candle).
    MaskedMlp,
}

impl Method {
    /// The learner named `name`.
    ///
    /// # Errors
    /// [`ExperimentsError::Argument`]: ``--method `svm`: allowed lasso, masked-mlp``.
    pub fn parse(name: &str, style: ArgStyle) -> Result<Self> {
        match name {
            "lasso" => Ok(Method::Lasso),
            "masked-mlp" => Ok(Method::MaskedMlp),
            other => Err(ExperimentsError::Argument(format!(
                "{} `{other}`: allowed lasso, masked-mlp",
                style.name("method")
            ))),
        }
    }

    /// The name the user types (`lasso`, `masked-mlp`).
    pub fn name(self) -> &'static str {
        match self {
            Method::Lasso => "lasso",
            Method::MaskedMlp => "masked-mlp",
        }
    }
}

/// The fewest resampling units (episodes, or `folds` blocks) the Lasso run needs: 5 CV folds
/// that never split a unit (`select = cv`, and the λ of every horizon of the direct credit
/// route), and more units than the d horizons of the direct route's joint clustered test (its
/// d × d clustered covariance is singular otherwise).
///
/// ```
/// use adacred_experiments::jobs::learn::units_needed;
/// assert_eq!(units_needed(2), 5);
/// assert_eq!(units_needed(9), 10);
/// ```
pub fn units_needed(d: usize) -> usize {
    (d + 1).max(5)
}

/// Applies `folds` (N contiguous blocks of rows as the resampling unit), or, without it,
/// refuses a Lasso run on fewer episodes than [`units_needed`], naming the argument that helps
/// and suggesting an N.
///
/// # Errors
/// [`ExperimentsError::Argument`] naming `folds` (`--folds 1: …` / `folds=1: …`) when N is
/// outside 2..=n, or the too-few-episodes refusal.
pub fn resampling_units(
    lagged: LaggedData,
    folds: Option<usize>,
    method: Method,
    style: ArgStyle,
) -> Result<LaggedData> {
    if let Some(n) = folds {
        return lagged
            .with_contiguous_blocks(n)
            .map_err(|e| ExperimentsError::Argument(format!("{}: {e}", style.set("folds", n))));
    }
    let have = lagged.n_episodes();
    let need = units_needed(lagged.d());
    if method == Method::Lasso && have < need {
        let suggest = (4 * lagged.d()).max(20).min(lagged.n() / 2).max(need);
        return Err(ExperimentsError::Argument(format!(
            "the data hold {have} episode(s) ({} transitions), and {} resamples whole \
             episodes (CV folds, stability subsamples, the clustered tests of the direct credit \
             route), needing at least {need} for d = {}: pass {} to split the rows into N \
             contiguous blocks used as the resampling units instead, e.g. {}",
            lagged.n(),
            style.command("learn-masks"),
            lagged.d(),
            style.set("folds", "N"),
            style.set("folds", suggest)
        )));
    }
    Ok(lagged)
}

/// The masked world model's config: its defaults with `seed` and, if given, `steps`.
///
/// # Errors
/// [`ExperimentsError::Argument`] naming `steps` when the config is refused (`--steps: …`).
pub fn world_model_config(
    seed: u64,
    steps: Option<usize>,
    style: ArgStyle,
) -> Result<WorldModelConfig> {
    let defaults = WorldModelConfig::default();
    let config = WorldModelConfig {
        seed,
        steps: steps.unwrap_or(defaults.steps),
        ..defaults
    };
    config
        .check()
        .map_err(|e| ExperimentsError::Argument(format!("{}: {e}", style.name("steps"))))?;
    Ok(config)
}

/// The arguments of a mask-learning run, as the user gave them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnSettings<'a> {
    /// `lasso` or `masked-mlp`.
    pub method: &'a str,
    /// λ selection of the Lasso (bic, ebic, cv, stability), as typed (it is echoed in the JSON).
    pub select: &'a str,
    /// Discount of the single return-to-go regression.
    pub gamma: f64,
    /// Holm level of the Fisher-z confirmation of every Lasso edge; `None`: raw Lasso masks.
    pub confirm_alpha: Option<f64>,
    /// Seed of CV folds / stability subsamples (and of the world model).
    pub seed: u64,
    /// Resample by N contiguous blocks of rows instead of by episode.
    pub folds: Option<usize>,
    /// `masked-mlp`: optimizer steps of the world model.
    pub steps: Option<usize>,
}

/// A validated mask-learning run, ready to run on data.
#[derive(Debug, Clone)]
pub struct LearnJob {
    method: Method,
    select: String,
    analysis: CreditAnalysis,
    world_model: Option<WorldModelConfig>,
    folds: Option<usize>,
    style: ArgStyle,
}

impl LearnJob {
    /// Validates the settings once, before any data are read: the credit analysis (`select`,
    /// `gamma`, `confirm_alpha`), the method, `steps` (masked-mlp only) and the world model's
    /// config.
    ///
    /// # Errors
    /// The first invalid setting, named as `style` spells it (`--steps applies to --method
    /// masked-mlp only …` / `steps applies to method="masked-mlp" only …`).
    pub fn new(settings: &LearnSettings<'_>, style: ArgStyle) -> Result<Self> {
        let analysis = CreditAnalysis::builder()
            .selection(settings.select.parse()?)
            .gamma(settings.gamma)
            .confirm_alpha(settings.confirm_alpha)
            .seed(settings.seed)
            .build()?;
        let method = Method::parse(settings.method, style)?;
        if settings.steps.is_some() && method != Method::MaskedMlp {
            return Err(ExperimentsError::Argument(format!(
                "{} applies to {} only (the Lasso has no steps)",
                style.name("steps"),
                style.set_str("method", "masked-mlp")
            )));
        }
        let world_model = match method {
            Method::MaskedMlp => Some(world_model_config(analysis.seed(), settings.steps, style)?),
            Method::Lasso => None,
        };
        Ok(LearnJob {
            method,
            select: settings.select.to_string(),
            analysis,
            world_model,
            folds: settings.folds,
            style,
        })
    }

    /// The learner.
    pub fn method(&self) -> Method {
        self.method
    }

    /// Learns the masks of `data` (its lagged view, resampled by [`resampling_units`]) and
    /// compares them with its true masks, if any. The Lasso and its confirmation's Fisher-z share
    /// one pass over the data ([`CreditAnalysis::run`]).
    ///
    /// # Errors
    /// As [`resampling_units`], the learner and [`compare_masks`].
    pub fn run(&self, data: &Dataset) -> Result<LearnOutcome> {
        let lagged = resampling_units(data.lagged()?, self.folds, self.method, self.style)?;
        let truth = data.masks();
        let learner = match &self.world_model {
            Some(config) => {
                let learned = MaskedWorldModel::new(config.clone()).learn(&lagged)?;
                let structural = structural_credit(&learned.masks);
                Learner::MaskedMlp {
                    learned,
                    structural,
                    true_g_min: truth.map(g_min),
                }
            }
            None => {
                let mut report = self.analysis.run(&lagged, truth)?;
                let learned = report.learned.take().ok_or_else(|| {
                    CausalError::Internal("the credit analysis lost the learned structure".into())
                })?;
                Learner::Lasso {
                    select: self.select.clone(),
                    confirm_alpha: self.analysis.confirm_alpha(),
                    learned,
                    report: Box::new(report),
                }
            }
        };
        let mut out = LearnOutcome {
            names: data.var_names().clone(),
            n: lagged.n(),
            d: lagged.d(),
            m: lagged.m(),
            metrics: None,
            learner,
        };
        out.metrics = truth.map(|t| compare_masks(t, out.masks())).transpose()?;
        Ok(out)
    }
}

/// What each learner produced.
#[derive(Debug, Clone)]
pub enum Learner {
    /// The Lasso with the credit analysis.
    Lasso {
        /// The λ selection, as typed.
        select: String,
        /// The confirmation level, if confirmed.
        confirm_alpha: Option<f64>,
        /// The raw Lasso structure (moved out of `report.learned`, which is `None`).
        learned: LearnedStructure,
        /// The confirmed masks and the three credit routes.
        report: Box<CreditAnalysisReport>,
    },
    /// The masked world model.
    MaskedMlp {
        /// Its masks (edges σ(ℓ) > 0.5), targets and gate probabilities (`details`).
        learned: LearnedStructure,
        /// The structural credit route: g^min of the learned masks.
        structural: Vec<usize>,
        /// g^min of the true masks, if known.
        true_g_min: Option<Vec<usize>>,
    },
}

/// What a mask-learning run found.
#[derive(Debug, Clone)]
pub struct LearnOutcome {
    /// The variables' names.
    pub names: VarNames,
    /// Transitions of the lagged view.
    pub n: usize,
    /// Latents.
    pub d: usize,
    /// Action dimensions.
    pub m: usize,
    /// The comparison of [`LearnOutcome::masks`] with the true masks, when known.
    pub metrics: Option<RecoveryMetrics>,
    /// The learner's own output.
    pub learner: Learner,
}

impl LearnOutcome {
    /// The learned masks: for the Lasso the confirmed ones (raw without confirmation).
    pub fn masks(&self) -> &Masks {
        match &self.learner {
            Learner::Lasso { report, .. } => &report.masks,
            Learner::MaskedMlp { learned, .. } => &learned.masks,
        }
    }

    /// The Lasso's Fisher-z confirmation (edge tests with their p-values), if run.
    pub fn confirmation(&self) -> Option<&Confirmation> {
        match &self.learner {
            Learner::Lasso { report, .. } => report.confirmation.as_ref(),
            Learner::MaskedMlp { .. } => None,
        }
    }

    /// The learner's name as the JSON reports it (`method`).
    pub fn method(&self) -> &str {
        match &self.learner {
            Learner::Lasso { learned, .. } => &learned.method,
            Learner::MaskedMlp { .. } => Method::MaskedMlp.name(),
        }
    }

    /// The object `adacred learn-masks --json` prints and `LearnResult.to_dict()` returns.
    /// Lasso: var_names, method, select, masks, raw_lasso_masks, confirmation, scores,
    /// score_kind, targets, warnings, metrics, credit (structural, direct, return_to_go,
    /// true_g_min). Masked world model: var_names, method, masks, inputs, targets,
    /// gate_probabilities, metrics, credit (structural, true_g_min).
    pub fn json(&self) -> Value {
        let (names, metrics) = (&self.names, &self.metrics);
        match &self.learner {
            Learner::Lasso {
                select,
                confirm_alpha,
                learned,
                report,
            } => {
                let (structural, direct, rtg) =
                    (&report.structural, &report.direct, &report.return_to_go);
                json!({
                    "var_names": names.all(),
                    "method": learned.method,
                    "select": select,
                    "masks": report.masks,
                    "raw_lasso_masks": learned.masks,
                    "confirmation": report.confirmation.as_ref().map(|c| json!({"alpha": confirm_alpha, "correction": "holm", "tests": c.tests})),
                    "scores": learned.scores,
                    "score_kind": learned.score_kind,
                    "targets": learned.targets,
                    "warnings": learned.warnings,
                    "metrics": metrics,
                    "credit": {
                        "structural": {"latents": structural.latents, "vs_g_min": structural.vs_g_min},
                        "direct": {"method": "multi-horizon: L1 (CV min) of r_(t+1+k) on g_t, r_t per k < H (H = min(d, L+2), L the longest shortest g->r path of the masks), joint episode-clustered Wald test per latent, Holm 0.01",
                                   "horizons": direct.horizons,
                                   "latents": direct.credit.latents, "first_horizon": direct.first_horizon,
                                   "tests": direct.credit.tests, "vs_g_min": direct.vs_g_min},
                        "return_to_go": {"gamma": rtg.gamma, "latents": rtg.credit.latents, "reward": rtg.credit.reward,
                                   "coef_g": rtg.credit.coef_g, "lambda": rtg.credit.lambda, "vs_g_min": rtg.vs_g_min},
                        "true_g_min": report.true_g_min,
                    },
                })
            }
            Learner::MaskedMlp {
                learned,
                structural,
                true_g_min,
            } => json!({
                "var_names": names.all(),
                "method": Method::MaskedMlp.name(),
                "masks": learned.masks,
                "inputs": learned.details["inputs"],
                "targets": learned.details["targets"],
                "gate_probabilities": learned.details["gate_probabilities"],
                "metrics": metrics,
                "credit": {"structural": {"latents": structural, "vs_g_min": true_g_min.as_ref().map(|t| SetMetrics::compare(structural, t))},
                           "true_g_min": true_g_min},
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One episode of 30 transitions: d = 2 latents, m = 0, canonical names.
    fn one_episode() -> LaggedData {
        let n = 30;
        let col = |k: usize| -> Vec<f64> { (0..n).map(|i| ((i * (k + 3)) % 7) as f64).collect() };
        let vars = vec![
            adacred_causal::Var::g(0, -1),
            adacred_causal::Var::g(1, -1),
            adacred_causal::Var::r(-1),
            adacred_causal::Var::g(0, 0),
            adacred_causal::Var::g(1, 0),
            adacred_causal::Var::r(0),
        ];
        let values: Vec<f64> = (0..vars.len()).flat_map(col).collect();
        LaggedData::new(vars, values, vec![0; n], 2, 0, None).unwrap()
    }

    #[test]
    fn too_few_episodes_names_folds_in_the_callers_spelling() {
        let cli = resampling_units(one_episode(), None, Method::Lasso, ArgStyle::Cli)
            .unwrap_err()
            .to_string();
        assert!(cli.starts_with("the data hold 1 episode(s) (30 transitions), and learn-masks"));
        assert!(cli.contains("pass --folds N to split") && cli.ends_with("e.g. --folds 15"));
        let py = resampling_units(one_episode(), None, Method::Lasso, ArgStyle::Python)
            .unwrap_err()
            .to_string();
        assert!(py.contains("and learn_masks resamples"));
        assert!(py.contains("pass folds=N to split") && py.ends_with("e.g. folds=15"));
        assert!(!py.contains("--"));
        // the world model does not resample: one episode is enough
        assert!(resampling_units(one_episode(), None, Method::MaskedMlp, ArgStyle::Cli).is_ok());
    }

    #[test]
    fn a_bad_folds_names_the_value() {
        let e = resampling_units(one_episode(), Some(1), Method::Lasso, ArgStyle::Cli)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--folds 1: ") && e.contains("2 ..="), "{e}");
        let e = resampling_units(one_episode(), Some(1), Method::Lasso, ArgStyle::Python)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("folds=1: "), "{e}");
        let ok = resampling_units(one_episode(), Some(5), Method::Lasso, ArgStyle::Cli).unwrap();
        assert_eq!(ok.n_episodes(), 5);
    }

    #[test]
    fn method_and_steps_are_refused_in_the_callers_spelling() {
        let s = LearnSettings {
            method: "svm",
            select: "bic",
            gamma: 0.5,
            confirm_alpha: Some(0.05),
            seed: 0,
            folds: None,
            steps: None,
        };
        let lasso_steps = LearnSettings {
            method: "lasso",
            steps: Some(30),
            ..s
        };
        let refusal = |settings: &LearnSettings<'_>, style| {
            LearnJob::new(settings, style).unwrap_err().to_string()
        };
        for (settings, style, want) in [
            (
                &s,
                ArgStyle::Cli,
                "--method `svm`: allowed lasso, masked-mlp",
            ),
            (
                &s,
                ArgStyle::Python,
                "method `svm`: allowed lasso, masked-mlp",
            ),
            (
                &lasso_steps,
                ArgStyle::Cli,
                "--steps applies to --method masked-mlp only (the Lasso has no steps)",
            ),
            (
                &lasso_steps,
                ArgStyle::Python,
                "steps applies to method=\"masked-mlp\" only (the Lasso has no steps)",
            ),
        ] {
            assert_eq!(refusal(settings, style), want);
        }
        let zero_steps = LearnSettings {
            method: "masked-mlp",
            steps: Some(0),
            ..s
        };
        let e = refusal(&zero_steps, ArgStyle::Cli);
        assert!(e.starts_with("--steps: ") && e.contains("= 0"), "{e}");
        assert!(refusal(&zero_steps, ArgStyle::Python).starts_with("steps: "));
        let mlp = LearnJob::new(
            &LearnSettings {
                steps: Some(3),
                ..zero_steps
            },
            ArgStyle::Python,
        )
        .unwrap();
        assert_eq!(mlp.method(), Method::MaskedMlp);
    }
}
