//! Conversions between Python objects and the library's types: JSON-shaped values (dicts,
//! lists, numpy arrays and scalars) to `serde_json::Value`, JSON back to Python, masks to and
//! from dicts of numpy arrays, schemas and paths.

use std::path::PathBuf;

use adacred_causal::Masks;
use adacred_synthetic::Schema;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::Value;

use crate::errors::{bad, raise};

/// A Python value of JSON shape as JSON: dict (str keys), list / tuple, str, bool, int, float,
/// None, and numpy arrays and scalars (through `.tolist()`). `at` names the place in errors.
pub fn to_json(obj: &Bound<'_, PyAny>, at: &str) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(v) = obj.extract::<i64>() {
            return Ok(Value::from(v));
        }
        if let Ok(v) = obj.extract::<u64>() {
            return Ok(Value::from(v));
        }
        return Err(bad(format!("{at}: integer {obj} is out of range")));
    }
    if obj.is_instance_of::<PyFloat>() {
        let v: f64 = obj.extract()?;
        return serde_json::Number::from_f64(v)
            .map(Value::Number)
            .ok_or_else(|| bad(format!("{at}: {v} is not a finite number")));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = serde_json::Map::new();
        for (k, v) in d.iter() {
            let Ok(key) = k.cast::<PyString>() else {
                return Err(bad(format!("{at}: key {k:?} is not a string")));
            };
            let key = key.to_cow()?.into_owned();
            let value = to_json(&v, &format!("{at}.{key}"))?;
            map.insert(key, value);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            out.push(to_json(&item?, &format!("{at}[{i}]"))?);
        }
        return Ok(Value::Array(out));
    }
    // numpy arrays and scalars (np.int64, np.bool_, np.float64 …)
    if obj.hasattr("tolist")? && obj.hasattr("dtype")? {
        let plain = obj.call_method0("tolist")?;
        return to_json(&plain, at);
    }
    Err(bad(format!(
        "{at}: a value of type {} cannot be read (expected a dict, list, str, number, bool, \
         None or a numpy array)",
        obj.get_type().name()?
    )))
}

/// JSON as Python objects (dicts, lists, str, int, float, bool, None), through `json.loads`.
pub fn from_json<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(raise)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// `os.fspath(obj)` when `obj` is a str or an `os.PathLike`, else `None`.
pub fn as_path(obj: &Bound<'_, PyAny>) -> PyResult<Option<PathBuf>> {
    if obj.is_instance_of::<PyString>() || obj.hasattr("__fspath__")? {
        let s = obj.py().import("os")?.call_method1("fspath", (obj,))?;
        return Ok(Some(PathBuf::from(s.extract::<String>()?)));
    }
    Ok(None)
}

/// Reads a masks file as the CLI does (`adacred dsep --masks`).
pub fn read_masks_file(path: &std::path::Path) -> anyhow::Result<Masks> {
    use anyhow::Context;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading masks file {}", path.display()))?;
    Masks::from_json(adacred_synthetic::io::strip_bom(&text))
        .with_context(|| format!("masks file {}", path.display()))
}

/// Masks from a dict in the `masks.json` schema (lists or numpy arrays), a path to a masks
/// file, or an object carrying masks (a `Dataset`'s truth, a `Recovery`'s or `LearnResult`'s
/// estimate). Validated by the library (unknown keys refused, shapes and 0/1 entries checked).
pub fn masks_arg(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Masks> {
    if let Ok(ds) = obj.cast::<crate::dataset::Dataset>() {
        return ds.get().inner.masks().cloned().ok_or_else(|| {
            bad(format!(
                "{what}: the dataset carries no true masks (no masks.json)"
            ))
        });
    }
    if let Ok(r) = obj.cast::<crate::recover::Recovery>() {
        return Ok(r.get().masks.clone());
    }
    if let Ok(r) = obj.cast::<crate::learn::LearnResult>() {
        return Ok(r.get().masks.clone());
    }
    if obj.is_instance_of::<PyDict>() {
        let v = to_json(obj, what)?;
        return Masks::from_json(&v.to_string())
            .map_err(|e| raise(anyhow::Error::from(e).context(what.to_string())));
    }
    if let Some(p) = as_path(obj)? {
        return read_masks_file(&p).map_err(raise);
    }
    Err(bad(format!(
        "{what}: expected a dict in the masks.json schema (g_to_g, a_to_g, r_to_g, g_to_r, \
         a_to_r, g_to_o, policy), a masks.json path, or a Dataset with a truth; got {}",
        obj.get_type().name()?
    )))
}

/// A 2-D int64 array (`rows × cols`) of a list of rows.
fn int_matrix<'py>(py: Python<'py>, rows: &[Vec<i64>], cols: usize) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<i64> = rows.iter().flatten().copied().collect();
    let a = Array2::from_shape_vec((rows.len(), cols), flat).map_err(raise)?;
    Ok(a.into_pyarray(py).into_any())
}

/// A 2-D float64 array (`rows × cols`) of a list of rows.
pub fn float_matrix<'py>(
    py: Python<'py>,
    rows: &[Vec<f64>],
    cols: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    let a = Array2::from_shape_vec((rows.len(), cols), flat).map_err(raise)?;
    Ok(a.into_pyarray(py).into_any())
}

/// Masks as a dict of int64 numpy arrays with the `masks.json` names: `g_to_g` (d, d),
/// `a_to_g` (d, m), `r_to_g` (d,), `g_to_r` (d,), `a_to_r` (m,), `g_to_o` (d,), and `policy`
/// (m, d) when the masks have a behavior policy.
pub fn masks_to_py<'py>(py: Python<'py>, masks: &Masks) -> PyResult<Bound<'py, PyDict>> {
    let (d, m) = (masks.d(), masks.m());
    let data = masks.to_data();
    let out = PyDict::new(py);
    out.set_item("g_to_g", int_matrix(py, &data.g_to_g, d)?)?;
    out.set_item("a_to_g", int_matrix(py, &data.a_to_g, m)?)?;
    out.set_item("r_to_g", PyArray1::from_vec(py, data.r_to_g))?;
    out.set_item("g_to_r", PyArray1::from_vec(py, data.g_to_r))?;
    out.set_item("a_to_r", PyArray1::from_vec(py, data.a_to_r))?;
    out.set_item("g_to_o", PyArray1::from_vec(py, data.g_to_o))?;
    if let Some(p) = &data.policy {
        out.set_item("policy", int_matrix(py, p, d)?)?;
    }
    Ok(out)
}

/// A schema from a dict `{"episode": COL?, "t": COL?, "g": [COL…], "a": [COL…], "r": COL}`
/// (unknown keys refused) or a schema JSON file.
pub fn schema_arg(obj: &Bound<'_, PyAny>) -> PyResult<Schema> {
    if obj.is_instance_of::<PyDict>() {
        let v = to_json(obj, "schema")?;
        return serde_json::from_value::<Schema>(v)
            .map_err(|e| bad(format!("schema: {e} (keys: episode, t, g, a, r)")));
    }
    if let Some(p) = as_path(obj)? {
        return Schema::read(&p).map_err(raise);
    }
    Err(bad(format!(
        "schema: expected a dict {{\"episode\": COL?, \"t\": COL?, \"g\": [COL…], \"a\": \
         [COL…], \"r\": COL}} or a schema JSON path; got {}",
        obj.get_type().name()?
    )))
}

/// A variable list: a str (comma-separated, as the CLI's `--x`) or a sequence of str.
pub fn var_text(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<String> {
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(s.to_cow()?.into_owned());
    }
    let mut out = Vec::new();
    for item in obj.try_iter().map_err(|_| {
        bad(format!(
            "{what}: expected a str like \"g3@4\" or a list of them"
        ))
    })? {
        let item = item?;
        let Ok(s) = item.cast::<PyString>() else {
            return Err(bad(format!(
                "{what}: {item:?} is not a variable name (a str like \"g3@4\")"
            )));
        };
        let s = s.to_cow()?.into_owned();
        if s.contains(',') {
            return Err(bad(format!(
                "{what}: `{s}` holds a comma: give one variable per item"
            )));
        }
        out.push(s.to_string());
    }
    Ok(out.join(","))
}
