//! `adacred.score` and the Tigramite arrays of a recovery (`graph`, `p_matrix`, `val_matrix`).

use adacred_causal::recover::Recovery as CausalRecovery;
use adacred_causal::{Node, VarNames};
use numpy::IntoPyArray;
use numpy::ndarray::Array3;
use pyo3::prelude::*;

use crate::errors::{bad, guarded, raise};

// INTERIM (until `experiments::export` is in the workspace): the lag-1 layer of Tigramite's
// arrays read off the recovery's EdgeMatrix fields (rows = targets g…@0, r@0; columns =
// candidates g…@-1, a…@-1, r@-1). Variable i of the arrays is `names.all()[i]`.
fn target_row(names: &VarNames, j: usize) -> Option<usize> {
    match names.node_at(j)? {
        Node::Latent(i) => Some(i),
        Node::Action(_) => None,
        Node::Reward => Some(names.d()),
    }
}

/// `graph` (N, N, 2) `<U3`: `"-->"` at `[i, j, 1]` for each estimated edge i@t-1 → j@t.
pub fn tigramite_graph<'py>(
    py: Python<'py>,
    names: &VarNames,
    rec: &CausalRecovery,
) -> PyResult<Bound<'py, PyAny>> {
    let n = names.len();
    let edges = adacred_causal::recover::EdgeMatrix::from_masks(&rec.masks);
    let mut marks = vec![""; n * n * 2];
    for j in 0..n {
        let Some(row) = target_row(names, j) else {
            continue;
        };
        for i in 0..n {
            if edges.values()[(row, i)] > 0.5 {
                marks[(i * n + j) * 2 + 1] = "-->";
            }
        }
    }
    let np = py.import("numpy")?;
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("dtype", "<U3")?;
    np.call_method("array", (marks,), Some(&kwargs))?
        .call_method1("reshape", ((n, n, 2),))
}

/// `p_matrix` (`p = true`: raw p-values, 1 where untested) or `val_matrix` (effects, 0 where
/// untested), float64 (N, N, 2), lag 0 at the defaults.
pub fn tigramite_values<'py>(
    py: Python<'py>,
    names: &VarNames,
    rec: &CausalRecovery,
    p: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let n = names.len();
    let (src, default) = if p {
        (&rec.p_values, 1.0)
    } else {
        (&rec.effects, 0.0)
    };
    let mut out = Array3::<f64>::from_elem((n, n, 2), default);
    for j in 0..n {
        let Some(row) = target_row(names, j) else {
            continue;
        };
        for i in 0..n {
            if rec.tested.values()[(row, i)] > 0.5 {
                out[(i, j, 1)] = src.values()[(row, i)];
            }
        }
    }
    Ok(out.into_pyarray(py).into_any())
}

/// Grades an estimate against the true masks, as `adacred score --json`.
#[pyfunction]
#[pyo3(signature = (truth, estimate))]
pub fn score<'py>(
    truth: &Bound<'py, PyAny>,
    estimate: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    guarded(|| {
        let _ = (truth, estimate, raise as fn(anyhow::Error) -> PyErr);
        Err(bad("score: not available yet"))
    })
}
