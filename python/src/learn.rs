//! `adacred.learn_masks`: the sparse mask learners and credit routes, as `adacred learn-masks
//! --json` runs them (`src/cli/learn.rs`), and the `LearnResult`.

use adacred_causal::credit::SetMetrics;
use adacred_causal::recover::compare_masks;
use adacred_causal::{CreditAnalysis, LaggedData, MaskLearner, Masks, g_min, structural_credit};
use adacred_model::{MaskedWorldModel, WorldModelConfig};
use anyhow::Result;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::{Value, json};

use crate::convert::{from_json, masks_to_py};
use crate::dataset::data_arg;
use crate::errors::{detached, guarded};

/// The result of `adacred.learn_masks`.
///
/// Attributes: `masks` (the learned masks, dict of numpy int64 arrays; for the Lasso the
/// Fisher-z-confirmed masks unless `confirm=False`), `credit` (dict: the credit routes —
/// `structural` (g^min of the learned masks), and for the Lasso `direct` (multi-horizon
/// regressions) and `return_to_go`, each with `latents` and `vs_g_min` when a truth is
/// known — and `true_g_min`), `method`, `metrics` (against the truth, or None).
/// `to_dict()` gives the object `adacred learn-masks --json` prints.
#[pyclass(frozen, module = "adacred")]
pub struct LearnResult {
    pub masks: Masks,
    json: Value,
    #[pyo3(get)]
    method: String,
}

#[pymethods]
impl LearnResult {
    /// The learned masks: dict of numpy int64 arrays with the masks.json names.
    #[getter]
    fn masks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guarded(|| masks_to_py(py, &self.masks))
    }

    /// The credit routes (dict), as the `credit` object of `learn-masks --json`.
    #[getter]
    fn credit<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| from_json(py, &self.json["credit"]))
    }

    /// The comparison with the true masks (dict), or None without truth.
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| from_json(py, &self.json["metrics"]))
    }

    /// The object `adacred learn-masks --json` prints.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| from_json(py, &self.json))
    }

    fn __repr__(&self) -> String {
        format!(
            "adacred.LearnResult(method={:?}, d={}, m={})",
            self.method,
            self.masks.d(),
            self.masks.m()
        )
    }
}

/// The fewest resampling units the Lasso run needs (`units_needed` of `learn-masks`).
fn units_needed(d: usize) -> usize {
    (d + 1).max(5)
}

/// `folds` (contiguous blocks as the resampling unit), or a refusal of data with too few
/// episodes, naming the argument that helps (as `learn-masks`).
fn resampling_units(lagged: LaggedData, folds: Option<usize>, lasso: bool) -> Result<LaggedData> {
    if let Some(n) = folds {
        return lagged
            .with_contiguous_blocks(n)
            .map_err(|e| anyhow::anyhow!("folds={n}: {e}"));
    }
    let have = lagged.n_episodes();
    let need = units_needed(lagged.d());
    if lasso && have < need {
        let suggest = (4 * lagged.d()).max(20).min(lagged.n() / 2).max(need);
        anyhow::bail!(
            "the data hold {have} episode(s) ({} transitions), and learn_masks resamples whole \
             episodes (CV folds, stability subsamples, the clustered tests of the direct credit \
             route), needing at least {need} for d = {}: pass folds=N to split the rows into N \
             contiguous blocks used as the resampling units instead, e.g. folds={suggest}",
            lagged.n(),
            lagged.d()
        );
    }
    Ok(lagged)
}

/// Learns the transition / reward masks by L1-sparse regression (the paper's J_reg, §3.1) or
/// by the masked nonlinear world model, and the credit routes derived from them — the library
/// calls and the JSON of `adacred learn-masks --json`.
///
/// - `data`, `columns`, `schema`: as `recover`.
/// - `method`: "lasso" (linear, Gram coordinate descent) or "masked-mlp" (per-target MLPs with
///   gated inputs, candle).
/// - `select`: λ selection of the Lasso: bic, ebic, cv (5-fold by episode, one-SE rule),
///   stability (the default).
/// - `gamma`: discount of the single return-to-go regression.
/// - `confirm_alpha`: Holm level of the Fisher-z confirmation of every Lasso edge;
///   `confirm=False` keeps the raw Lasso masks.
/// - `seed`: seed of CV folds / stability subsamples (and the world model).
/// - `folds`: resample by N contiguous blocks of rows instead of by episode (one long episode).
/// - `steps`: optimizer steps of the masked world model (default 2000).
///
/// Returns a `LearnResult` (`.masks`, `.credit`, `.metrics`, `.to_dict()`).
#[pyfunction]
#[pyo3(signature = (data, method = "lasso", select = "stability", gamma = 0.5,
    confirm_alpha = 0.05, confirm = true, seed = 0, folds = None, steps = None, columns = None,
    schema = None))]
#[allow(clippy::too_many_arguments)]
pub fn learn_masks(
    py: Python<'_>,
    data: &Bound<'_, PyAny>,
    method: &str,
    select: &str,
    gamma: f64,
    confirm_alpha: f64,
    confirm: bool,
    seed: u64,
    folds: Option<usize>,
    steps: Option<usize>,
    columns: Option<Vec<String>>,
    schema: Option<&Bound<'_, PyAny>>,
) -> PyResult<LearnResult> {
    guarded(|| {
        let ds = data_arg(py, data, columns, schema)?;
        let (method, select) = (method.to_string(), select.to_string());
        detached(py, move || {
            if !(confirm_alpha > 0.0 && confirm_alpha < 1.0) {
                anyhow::bail!(
                    "confirm_alpha = {confirm_alpha}: a significance level strictly between 0 and 1"
                );
            }
            let analysis = CreditAnalysis::builder()
                .selection(select.parse()?)
                .gamma(gamma)
                .confirm_alpha(confirm.then_some(confirm_alpha))
                .seed(seed)
                .build()?;
            let lasso = match method.as_str() {
                "lasso" => true,
                "masked-mlp" => false,
                other => anyhow::bail!("method `{other}`: allowed lasso, masked-mlp"),
            };
            if steps.is_some() && lasso {
                anyhow::bail!(
                    "steps applies to method=\"masked-mlp\" only (the Lasso has no steps)"
                );
            }
            let names = ds.var_names();
            let lagged = resampling_units(ds.lagged()?, folds, lasso)?;
            let truth = ds.masks();
            if !lasso {
                let defaults = WorldModelConfig::default();
                let config = WorldModelConfig {
                    seed: analysis.seed(),
                    steps: steps.unwrap_or(defaults.steps),
                    ..defaults
                };
                config.check().map_err(|e| anyhow::anyhow!("steps: {e}"))?;
                let learned = MaskedWorldModel::new(config).learn(&lagged)?;
                let masks = learned.masks.clone();
                let metrics = truth.map(|t| compare_masks(t, &masks)).transpose()?;
                let structural = structural_credit(&masks);
                let true_gmin = truth.map(g_min);
                let json = json!({
                    "var_names": names.all(),
                    "method": "masked-mlp",
                    "masks": masks,
                    "inputs": learned.details["inputs"],
                    "targets": learned.details["targets"],
                    "gate_probabilities": learned.details["gate_probabilities"],
                    "metrics": metrics,
                    "credit": {"structural": {"latents": structural, "vs_g_min": true_gmin.as_ref().map(|t| SetMetrics::compare(&structural, t))},
                               "true_g_min": true_gmin},
                });
                return Ok(LearnResult {
                    masks,
                    json,
                    method: "masked-mlp".into(),
                });
            }
            // the Lasso and the confirmation's Fisher-z share one pass over the data
            let report = analysis.run(&lagged, truth)?;
            let learned = report
                .learned
                .as_ref()
                .ok_or_else(|| anyhow::anyhow!("the credit analysis lost the learned structure"))?;
            let confirmation = report.confirmation.as_ref();
            let masks = report.masks.clone();
            let metrics = truth.map(|t| compare_masks(t, &masks)).transpose()?;
            let (structural, direct, rtg) =
                (&report.structural, &report.direct, &report.return_to_go);
            let json = json!({
                "var_names": names.all(),
                "method": learned.method,
                "select": select,
                "masks": masks,
                "raw_lasso_masks": learned.masks,
                "confirmation": confirmation.map(|c| json!({"alpha": confirm_alpha, "correction": "holm", "tests": c.tests})),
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
            });
            Ok(LearnResult {
                masks,
                json,
                method: learned.method.to_string(),
            })
        })
    })
}
