//! `adacred.score` (`experiments::score`, as `adacred score --json`) and the Tigramite arrays of
//! a recovery (`experiments::export`, as `adacred recover --export` writes them).
//!
//! Both library modules read and write files: the binding hands them files in a private
//! temporary directory (the estimate saved by numpy, the masks as masks.json) and reads the
//! exported NPY files back with numpy, so the parsing, validation and layout are the CLI's,
//! byte for byte.

use std::path::{Path, PathBuf};

use adacred_causal::recover::Recovery as CausalRecovery;
use adacred_causal::{Masks, VarNames};
use adacred_experiments::export::{ExportInput, write_export};
use adacred_experiments::score::{EstimateFormat, ScoreRequest, score as score_request};
use anyhow::Context;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::convert::{as_path, from_json, masks_arg, to_json};
use crate::errors::{bad, detached, guarded, raise};

/// A private temporary directory (removed when dropped).
fn scratch() -> PyResult<tempfile::TempDir> {
    tempfile::Builder::new()
        .prefix("adacred-py-")
        .tempdir()
        .map_err(|e| raise(anyhow::Error::from(e).context("creating a temporary directory")))
}

/// The three Tigramite arrays (graph, p_matrix, val_matrix) of a recovery, from the files
/// `experiments::export::write_export` writes (what `adacred recover --export` writes).
pub fn tigramite_arrays(
    py: Python<'_>,
    names: &VarNames,
    rec: &std::sync::Arc<CausalRecovery>,
) -> PyResult<[Py<PyAny>; 3]> {
    let dir = scratch()?;
    let path = dir.path().to_path_buf();
    let (names, rec) = (names.clone(), rec.clone());
    detached(py, move || {
        write_export(&path, &ExportInput::recovery(&names, &rec))?;
        Ok(())
    })?;
    let np = py.import("numpy")?;
    let load = |name: &str| -> PyResult<Py<PyAny>> {
        let a = np.call_method1("load", (dir.path().join(name),))?;
        a.getattr("flags")?.setattr("writeable", false)?;
        Ok(a.unbind())
    };
    Ok([
        load("graph.npy")?,
        load("p_matrix.npy")?,
        load("val_matrix.npy")?,
    ])
}

/// `EstimateFormat` of a `format=` name.
fn format_arg(name: &str) -> PyResult<EstimateFormat> {
    Ok(match name {
        "masks" => EstimateFormat::Masks,
        "tigramite" => EstimateFormat::Tigramite,
        "edges" => EstimateFormat::Edges,
        "credit" => EstimateFormat::Credit,
        other => {
            return Err(bad(format!(
                "format `{other}`: allowed masks, tigramite, edges, credit"
            )));
        }
    })
}

/// Writes `value` as JSON into `dir/name`.
fn write_json(dir: &Path, name: &str, value: &serde_json::Value) -> PyResult<PathBuf> {
    let p = dir.join(name);
    std::fs::write(&p, value.to_string())
        .map_err(|e| raise(anyhow::Error::from(e).context(format!("writing {}", p.display()))))?;
    Ok(p)
}

/// A list of names (for `var_names=` / `truth_names=`) as a JSON file in `dir`.
fn names_file(dir: &Path, name: &str, list: &Bound<'_, PyAny>, what: &str) -> PyResult<PathBuf> {
    if let Some(p) = as_path(list)? {
        return Ok(p);
    }
    let v = to_json(list, what)?;
    if !v
        .as_array()
        .is_some_and(|a| a.iter().all(|x| x.is_string()))
    {
        return Err(bad(format!(
            "{what}: expected a list of variable names (str) or a JSON file path"
        )));
    }
    write_json(dir, name, &v)
}

/// What the estimate argument is, prepared as `adacred score` reads it.
enum Estimate {
    /// A file of the user's (format detected or given).
    File(PathBuf),
    /// A file written here from a Python object, with how to name it in the report.
    Written(PathBuf, EstimateFormat, &'static str),
    /// A credit set, as `--estimate-credit` takes it.
    Credit(String),
}

fn estimate_arg(py: Python<'_>, dir: &Path, est: &Bound<'_, PyAny>) -> PyResult<Estimate> {
    if let Ok(r) = est.cast::<crate::recover::Recovery>() {
        let v = serde_json::to_value(&r.get().masks).map_err(raise)?;
        let p = write_json(dir, "estimate.json", &v)?;
        return Ok(Estimate::Written(
            p,
            EstimateFormat::Masks,
            "(Recovery masks)",
        ));
    }
    if let Ok(r) = est.cast::<crate::learn::LearnResult>() {
        let v = serde_json::to_value(&r.get().masks).map_err(raise)?;
        let p = write_json(dir, "estimate.json", &v)?;
        return Ok(Estimate::Written(
            p,
            EstimateFormat::Masks,
            "(LearnResult masks)",
        ));
    }
    if est.is_instance_of::<PyDict>() {
        let v = to_json(est, "estimate")?;
        let p = write_json(dir, "estimate.json", &v)?;
        return Ok(Estimate::Written(p, EstimateFormat::Masks, "(masks dict)"));
    }
    if let Some(p) = as_path(est)? {
        return Ok(Estimate::File(p));
    }
    let np = py.import("numpy")?;
    let is_array = est.is_instance(&np.getattr("ndarray")?)?;
    if !(is_array || est.is_instance_of::<PyList>() || est.is_instance_of::<PyTuple>()) {
        return Err(bad(format!(
            "estimate: expected a masks dict, a Tigramite graph array (N, N, tau_max + 1), a \
             credit list of latents, a Recovery, or a file path; got {}",
            est.get_type().name()?
        )));
    }
    let arr = np.call_method1("asarray", (est,))?;
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    if ndim == 1 {
        // a credit set: latent indices or names
        let v = to_json(est, "estimate")?;
        let items = v.as_array().cloned().unwrap_or_default();
        let mut out = Vec::with_capacity(items.len());
        for x in items {
            match x {
                serde_json::Value::String(s) => out.push(s),
                serde_json::Value::Number(n) => out.push(n.to_string()),
                other => {
                    return Err(bad(format!(
                        "estimate: a credit list holds latent indices or names, not {other}"
                    )));
                }
            }
        }
        return Ok(Estimate::Credit(out.join(",")));
    }
    // a graph array: saved as numpy saves it, read by the library's NPY reader
    let p = dir.join("graph.npy");
    np.call_method1("save", (p.clone(), arr))?;
    Ok(Estimate::Written(
        p,
        EstimateFormat::Tigramite,
        "(graph array)",
    ))
}

/// Grades an estimate of the lagged structure against the true masks, as `adacred score
/// --json`: TP, FP, FN, precision, recall, F1 and SHD over the five lagged blocks (pooled and
/// in `blocks`), the estimate's g^min against the true one, and the entries outside the blocks
/// (`extra`: edges into a_t, r -> r, lag 0, lag > 1, marks other than `-->` / `o->`).
///
/// - `truth`: the true masks (a dict in the masks.json schema, a Dataset, a masks.json path or
///   a dataset directory).
/// - `estimate`: a masks dict (or a `Recovery` / `LearnResult`); a Tigramite graph array
///   (N, N, tau_max + 1) — strings `"-->"` / `"o->"` / `""` as `results["graph"]`, or 0/1
///   numbers — with variables in `[g…, a…, r]` order unless `var_names` gives the array's
///   order; a credit list (latent indices or names), graded against g^min; or a file path
///   (masks.json, graph.npy, edges.csv, credit JSON; `format` to override the detection).
/// - `var_names`: the estimate's variable names in its array order (Tigramite's
///   `var_names`), each matched against the truth's names.
/// - `truth_names`: the dataset's own names in `[g…, a…, r]` order (e.g. `Recovery.var_names`
///   of data read through a schema), so that estimates may use them.
///
/// Returns the dict of `score --json` (keys tp, fp, fn, precision, recall, f1, shd, blocks,
/// g_min_estimate, g_min_true, g_min_exact, extra, missing, added, …).
#[pyfunction]
#[pyo3(signature = (truth, estimate = None, *, credit = None, var_names = None,
    truth_names = None, format = None))]
pub fn score<'py>(
    py: Python<'py>,
    truth: &Bound<'py, PyAny>,
    estimate: Option<&Bound<'py, PyAny>>,
    credit: Option<&Bound<'py, PyAny>>,
    var_names: Option<&Bound<'py, PyAny>>,
    truth_names: Option<&Bound<'py, PyAny>>,
    format: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    guarded(|| {
        let dir = scratch()?;
        let format = format.map(format_arg).transpose()?;
        // the truth: a path as the CLI takes it, anything else written as masks.json
        let (truth_path, truth_label) = match as_path(truth)? {
            Some(p) => (p.clone(), p.display().to_string()),
            None => {
                let masks: Masks = masks_arg(truth, "truth")?;
                let v = serde_json::to_value(&masks).map_err(raise)?;
                (
                    write_json(dir.path(), "truth.json", &v)?,
                    "(masks)".to_string(),
                )
            }
        };
        let est = match (estimate, credit) {
            (Some(_), Some(_)) => {
                return Err(bad("give either estimate= or credit=, not both"));
            }
            (Some(e), None) => estimate_arg(py, dir.path(), e)?,
            (None, Some(c)) => match estimate_arg(py, dir.path(), c)? {
                Estimate::Credit(s) => Estimate::Credit(s),
                _ => return Err(bad("credit: expected a list of latent indices or names")),
            },
            (None, None) => return Err(bad("score: an estimate (or credit=[...]) is needed")),
        };
        let var_names = var_names
            .map(|v| names_file(dir.path(), "var_names.json", v, "var_names"))
            .transpose()?;
        let truth_names = truth_names
            .map(|v| names_file(dir.path(), "truth_names.json", v, "truth_names"))
            .transpose()?;
        let scratch_dir = dir.path().display().to_string();
        let report = detached(py, move || {
            let (estimate, credit, format, label) = match &est {
                Estimate::File(p) => (Some(p.as_path()), None, format, None),
                Estimate::Written(p, f, label) => (
                    Some(p.as_path()),
                    None,
                    Some(format.unwrap_or(*f)),
                    Some(*label),
                ),
                Estimate::Credit(s) => (None, Some(s.as_str()), format, Some("(credit list)")),
            };
            let mut report = score_request(&ScoreRequest {
                truth: Some(&truth_path),
                estimate,
                format,
                credit,
                var_names: var_names.as_deref(),
                truth_names: truth_names.as_deref(),
            })
            .map_err(|e| {
                // files written here are named by their role, not their temporary path
                let msg = e
                    .to_string()
                    .replace(
                        &format!("{scratch_dir}/graph.npy"),
                        "estimate (graph array)",
                    )
                    .replace(&format!("{scratch_dir}/estimate.json"), "estimate (masks)")
                    .replace(&format!("{scratch_dir}/truth.json"), "truth (masks)")
                    .replace(&format!("{scratch_dir}/var_names.json"), "var_names")
                    .replace(&format!("{scratch_dir}/truth_names.json"), "truth_names");
                anyhow::anyhow!(msg)
            })
            .context("score")?;
            report.truth = truth_label;
            if let Some(l) = label {
                report.estimate = l.to_string();
            }
            Ok(serde_json::to_value(&report)?)
        })?;
        drop(dir);
        from_json(py, &report)
    })
}
