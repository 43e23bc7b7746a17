//! `adacred.learn_masks`: the sparse mask learners and credit routes, the job `adacred
//! learn-masks --json` runs (`adacred_experiments::jobs::learn`), and the `LearnResult`.

use adacred_causal::Masks;
use adacred_experiments::jobs::ArgStyle;
use adacred_experiments::jobs::learn::{LearnJob, LearnSettings};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::Value;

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
            let job = LearnJob::new(
                &LearnSettings {
                    method: &method,
                    select: &select,
                    gamma,
                    confirm_alpha: confirm.then_some(confirm_alpha),
                    seed,
                    folds,
                    steps,
                },
                ArgStyle::Python,
            )?;
            let out = job.run(&ds)?;
            Ok(LearnResult {
                masks: out.masks().clone(),
                json: out.json(),
                method: out.method().to_string(),
            })
        })
    })
}
