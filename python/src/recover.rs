//! `adacred.recover` (FullCI, corrected Theorem 2) and `adacred.ci_test`: the jobs `adacred
//! recover` and `adacred ci-test` run (`adacred_experiments::jobs::recover`), and the `Recovery`
//! result.

use std::sync::Arc;

use adacred_causal::recover::{BlockValues, Recovery as CausalRecovery};
use adacred_causal::{Masks, VarNames};
use adacred_experiments::jobs::ArgStyle;
use adacred_experiments::jobs::recover::{
    CiTestJob, CiTestSettings, RecoverJob, RecoverSettings, RecoveryOutcome,
};
use adacred_synthetic::{Dataset as SynthDataset, LaggedMoments};
use anyhow::Context;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::Value;

use crate::convert::{as_path, float_matrix, from_json, masks_to_py, var_text};
use crate::dataset::data_arg;
use crate::errors::{detached, guarded};

/// The result of `adacred.recover`: FullCI's estimate of the lagged structure.
///
/// Attributes:
/// - `masks`: the estimated masks (dict of numpy int64 arrays, masks.json names; `g_to_o` is
///   all 1: lagged data do not identify rendering).
/// - `graph`, `p_matrix`, `val_matrix`: Tigramite's layout, numpy arrays of shape (N, N, 2)
///   with N = d + m + 1 variables in `var_names` order: `graph[i, j, 1] == "-->"` when
///   variable i at t-1 is a parent of j at t (dtype `<U3`); the raw p-value / effect (partial
///   correlation) of each tested lag-1 entry (1 / 0 elsewhere); lag 0 empty — as
///   `adacred recover --export` writes them.
/// - `var_names`: the N variable names `[g…, a…, r]`.
/// - `p_values`, `adjusted_p_values`, `effects`: dicts of numpy float64 arrays per block
///   (g_to_g, a_to_g, r_to_g, g_to_r, a_to_r, and r_to_r as a float), row = child.
/// - `metrics`: the comparison with the dataset's true masks (dict: overall / per-block
///   precision, recall, F1, SHD, g^min exact …), or None without truth.
/// - `test`, `alpha`, `correction`, `conditioning`, `n` (transitions), `n_tests`.
///
/// `to_dict()` gives the object `adacred recover --json` prints.
#[pyclass(frozen, module = "adacred")]
pub struct Recovery {
    pub masks: Masks,
    names: VarNames,
    rec: Arc<CausalRecovery>,
    json: Value,
    /// graph, p_matrix, val_matrix, exported once on first use
    tigramite: pyo3::sync::PyOnceLock<[Py<PyAny>; 3]>,
    #[pyo3(get)]
    test: String,
    #[pyo3(get)]
    alpha: f64,
    #[pyo3(get)]
    n: usize,
    #[pyo3(get)]
    n_tests: usize,
}

impl Recovery {
    /// The `Recovery` of a job's outcome, with the JSON of `adacred recover --json`.
    fn of(out: RecoveryOutcome) -> Recovery {
        let json = out.json();
        let rec = out.recovery;
        Recovery {
            masks: rec.masks.clone(),
            names: out.names,
            test: rec.test.to_string(),
            alpha: rec.params.alpha,
            n: out.n,
            n_tests: rec.n_tests,
            rec: Arc::new(rec),
            json,
            tigramite: pyo3::sync::PyOnceLock::new(),
        }
    }

    /// One of the exported Tigramite arrays (read-only numpy), exported on first use.
    fn tigramite_array(&self, py: Python<'_>, k: usize) -> PyResult<Py<PyAny>> {
        guarded(|| {
            let all = self.tigramite.get_or_try_init(py, || {
                crate::score::tigramite_arrays(py, &self.names, &self.rec)
            })?;
            Ok(all[k].clone_ref(py))
        })
    }
}

/// Block values as a dict of numpy arrays (row = child).
fn blocks_to_py<'py>(py: Python<'py>, b: &BlockValues, m: usize) -> PyResult<Bound<'py, PyDict>> {
    let d = b.g_to_r.len();
    let out = PyDict::new(py);
    out.set_item("g_to_g", float_matrix(py, &b.g_to_g, d)?)?;
    out.set_item("a_to_g", float_matrix(py, &b.a_to_g, m)?)?;
    out.set_item("r_to_g", numpy::PyArray1::from_slice(py, &b.r_to_g))?;
    out.set_item("g_to_r", numpy::PyArray1::from_slice(py, &b.g_to_r))?;
    out.set_item("a_to_r", numpy::PyArray1::from_slice(py, &b.a_to_r))?;
    out.set_item("r_to_r", b.r_to_r)?;
    Ok(out)
}

#[pymethods]
impl Recovery {
    /// The estimated masks: dict of numpy int64 arrays with the masks.json names.
    #[getter]
    fn masks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guarded(|| masks_to_py(py, &self.masks))
    }

    /// Raw p-values per block (dict of numpy float64; 1 where not tested).
    #[getter]
    fn p_values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guarded(|| blocks_to_py(py, &self.rec.p_values.blocks(), self.masks.m()))
    }

    /// Multiple-testing adjusted p-values per block (dict of numpy float64).
    #[getter]
    fn adjusted_p_values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guarded(|| blocks_to_py(py, &self.rec.adjusted.blocks(), self.masks.m()))
    }

    /// Effect sizes per block (partial correlations for linear tests; 0 where not tested).
    #[getter]
    fn effects<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guarded(|| blocks_to_py(py, &self.rec.effects.blocks(), self.masks.m()))
    }

    /// Tigramite's `graph`: numpy `<U3` of shape (N, N, 2), `"-->"` at `[i, j, 1]` for each
    /// edge i@t-1 -> j@t, `""` elsewhere (the graph.npy of `adacred recover --export`).
    #[getter]
    fn graph(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.tigramite_array(py, 0)
    }

    /// Tigramite's `p_matrix`: numpy float64 (N, N, 2), raw p-value of each tested lag-1 entry,
    /// 1 elsewhere (the p_matrix.npy of `adacred recover --export`).
    #[getter]
    fn p_matrix(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.tigramite_array(py, 1)
    }

    /// Tigramite's `val_matrix`: numpy float64 (N, N, 2), effect (partial correlation) of each
    /// tested lag-1 entry, 0 elsewhere (the val_matrix.npy of `adacred recover --export`).
    #[getter]
    fn val_matrix(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.tigramite_array(py, 2)
    }

    /// The N = d + m + 1 variable names in `[g…, a…, r]` order.
    #[getter]
    fn var_names(&self) -> Vec<String> {
        self.names.all().iter().map(|s| s.to_string()).collect()
    }

    /// The multiple-testing correction (`holm`, …).
    #[getter]
    fn correction(&self) -> String {
        self.json["correction"]
            .as_str()
            .unwrap_or_default()
            .to_string()
    }

    /// The conditioning sets (`full` or `paper-form`).
    #[getter]
    fn conditioning(&self) -> String {
        self.json["conditioning"]
            .as_str()
            .unwrap_or_default()
            .to_string()
    }

    /// The comparison with the true masks (dict), or None without truth.
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| from_json(py, &self.json["metrics"]))
    }

    /// The object `adacred recover --json` prints (var_names, masks, p_values,
    /// adjusted_p_values, effects, test, alpha, correction, conditioning, n, n_tests, metrics).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| from_json(py, &self.json))
    }

    fn __repr__(&self) -> String {
        let edges = self.rec.masks.to_data();
        let count = |v: &[i64]| v.iter().filter(|&&x| x != 0).count();
        let n_edges = edges.g_to_g.iter().map(|r| count(r)).sum::<usize>()
            + edges.a_to_g.iter().map(|r| count(r)).sum::<usize>()
            + count(&edges.r_to_g)
            + count(&edges.g_to_r)
            + count(&edges.a_to_r);
        format!(
            "adacred.Recovery(test={:?}, d={}, m={}, n={}, edges={n_edges}, alpha={})",
            self.test,
            self.masks.d(),
            self.masks.m(),
            self.n,
            self.alpha
        )
    }
}

/// Recovers the lagged causal structure of trajectories by FullCI (corrected Theorem 2): for
/// every target Y in {g_i@t, r@t} and lagged X in L_{t-1} = (g@t-1, a@t-1, r@t-1), the edge
/// X -> Y is kept iff Y and X are dependent given L_{t-1} \ {X}, after the multiple-testing
/// correction — the same library call and the same masks as `adacred recover`.
///
/// - `data`: a `Dataset`, a path (dataset directory or trajectories .csv / .npy), or a 2-D
///   array-like (numpy, pandas) with `columns` — canonical `episode, t, g0…, a0…, r`, or any
///   names mapped by `schema` (`{"episode": COL?, "t": COL?, "g": [COL…], "a": [COL…], "r":
///   COL}`, or a schema JSON path); the user's names become `var_names`. A path (canonical
///   columns, or the user's through `schema`) and a covariance test (fisher-z, student-t) is
///   streamed through the covariance as the CLI streams it (one pass, memory independent of
///   the file's length, the CLI's p-values bit for bit); loaded data give the same masks and
///   p-values equal to rounding.
/// - `test`: fisher-z, student-t, g2, rcit, oracle-dsep (needs the true masks), oracle-pop
///   (needs linear-Gaussian weights).
/// - `alpha`: decision level after correction, in (0, 1).
/// - `correction`: none, bonferroni, holm, bh, by.
/// - `conditioning`: "full" (corrected Theorem 2) or "paper-form" (erratum E4).
/// - `preselect`: run the PC1 parent preselection (PCMCI) first with this alpha_pc.
/// - `discretize`: G² only: bin continuous columns into this many equal-frequency levels.
/// - `seed`: seed of randomized tests (rcit).
///
/// Returns a `Recovery` (masks, graph / p_matrix / val_matrix in Tigramite's layout,
/// var_names, p-values, metrics against the truth when the data carry one).
#[pyfunction]
#[pyo3(signature = (data, columns = None, schema = None, test = "fisher-z", alpha = 0.05,
    correction = "holm", conditioning = "full", preselect = None, discretize = None, seed = 0))]
#[allow(clippy::too_many_arguments)]
pub fn recover(
    py: Python<'_>,
    data: &Bound<'_, PyAny>,
    columns: Option<Vec<String>>,
    schema: Option<&Bound<'_, PyAny>>,
    test: &str,
    alpha: f64,
    correction: &str,
    conditioning: &str,
    preselect: Option<f64>,
    discretize: Option<usize>,
    seed: u64,
) -> PyResult<Recovery> {
    guarded(|| {
        // a file (canonical, or the user's through a schema) and a covariance test: the CLI's
        // streamed path (one pass over the file, memory independent of its length, the CLI's
        // numbers bit for bit)
        let streamed = match (as_path(data)?, columns.is_none()) {
            (Some(p), true) if !data.is_instance_of::<crate::dataset::Dataset>() => {
                Some((p, schema.map(crate::convert::schema_arg).transpose()?))
            }
            _ => None,
        };
        let ds = match &streamed {
            Some(_) => None,
            None => Some(data_arg(py, data, columns, schema)?),
        };
        let (test, correction, conditioning) = (
            test.to_string(),
            correction.to_string(),
            conditioning.to_string(),
        );
        detached(py, move || {
            let job = RecoverJob::new(
                &RecoverSettings {
                    test: &test,
                    alpha,
                    correction: &correction,
                    conditioning: &conditioning,
                    preselect,
                    discretize,
                    seed,
                },
                ArgStyle::Python,
            )?;
            let ds = match (ds, streamed) {
                (Some(ds), _) => ds,
                (None, Some((path, schema))) if job.streams() => {
                    // the loaded path's wording (`load_through_schema`), so that an error
                    // reads the same whichever route the call takes
                    let lm = match &schema {
                        None => LaggedMoments::read(&path)
                            .with_context(|| format!("data {}", path.display()))?,
                        Some(s) => LaggedMoments::read_with_schema(&path, s, &|_, _| {})
                            .with_context(|| {
                                format!("data {} read through a schema", path.display())
                            })?,
                    };
                    return Ok(Recovery::of(
                        job.on_moments(lm)
                            .with_context(|| format!("data {}", path.display()))?,
                    ));
                }
                (None, Some((path, schema))) => Arc::new(match schema {
                    None => SynthDataset::load(&path)
                        .with_context(|| format!("data {}", path.display()))?,
                    Some(s) => crate::dataset::load_through_schema(&path, &s)?,
                }),
                (None, None) => unreachable!("a dataset or a path"),
            };
            Ok(Recovery::of(job.on_dataset(&ds)?))
        })
    })
}

/// One conditional-independence test on the lagged view of trajectories, as `adacred ci-test
/// --json`.
///
/// `x`, `y`: one variable each with a RELATIVE lag (`"g1@-1"` = g1 at t-1, `"g0@0"` = g0 at t;
/// the user's column names with a schema); `given`: a str (comma list) or a sequence of them.
/// `data`, `columns`, `schema`, `test`, `discretize`, `seed`: as `recover`. `alpha`: level of
/// the reported decision.
///
/// Returns a dict: test, x, y, given, result {statistic, p_value, effect, dof, n}, alpha,
/// decision ("dependent" / "independent"), dependent.
#[pyfunction]
#[pyo3(signature = (data, x, y, given = None, test = "fisher-z", alpha = 0.05, columns = None,
    schema = None, discretize = None, seed = 0))]
#[allow(clippy::too_many_arguments)]
pub fn ci_test<'py>(
    py: Python<'py>,
    data: &Bound<'py, PyAny>,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    given: Option<&Bound<'py, PyAny>>,
    test: &str,
    alpha: f64,
    columns: Option<Vec<String>>,
    schema: Option<&Bound<'py, PyAny>>,
    discretize: Option<usize>,
    seed: u64,
) -> PyResult<Bound<'py, PyAny>> {
    guarded(|| {
        let (x, y) = (var_text(x, "x")?, var_text(y, "y")?);
        let z = match given {
            Some(g) => var_text(g, "given")?,
            None => String::new(),
        };
        let ds = data_arg(py, data, columns, schema)?;
        let test = test.to_string();
        let v = detached(py, move || {
            if !(alpha > 0.0 && alpha < 1.0) {
                anyhow::bail!("alpha = {alpha}: a significance level strictly between 0 and 1");
            }
            let job = CiTestJob::new(
                CiTestSettings {
                    test: &test,
                    x: &x,
                    y: &y,
                    given: &z,
                    alpha,
                    discretize,
                    seed,
                },
                ArgStyle::Python,
            )?;
            Ok(job.run(&ds)?.json())
        })?;
        from_json(py, &v)
    })
}
