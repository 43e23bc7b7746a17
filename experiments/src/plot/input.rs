//! Plot input: JSONL files (sweep results or training metrics logs), read line by line, and
//! sweep lines parsed into typed rows ([`SweepRow`]: the grid parameters and the
//! [`CellResult`] that `adacred sweep` wrote). Every error names the file and the line.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::sweep::{CellResult, SweepLine};

/// Bad plot input, naming the file and (where there is one) the line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// The file could not be read. (The OS error is in the display and is not a `source()`:
    /// `adacred plot` prints the error chain, and would print it twice.)
    #[error("{}: {error}", file.display())]
    Io {
        /// The input file.
        file: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
    /// One line is malformed (not JSON, a missing or mistyped field).
    #[error("{} line {line}: {reason}", file.display())]
    BadLine {
        /// The input file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The file as a whole does not fit the requested figure (empty, unknown format, …).
    #[error("{}: {reason}", file.display())]
    BadInput {
        /// The input file.
        file: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// A [`PlotError::BadLine`].
pub(crate) fn bad_line(file: &Path, line: usize, reason: String) -> PlotError {
    PlotError::BadLine {
        file: file.into(),
        line,
        reason,
    }
}

/// One parsed line of a JSONL input: its 1-based line number and value.
pub type Line = (usize, Value);

/// Reads a JSONL file: every non-empty line must be JSON, except a torn last line (no
/// trailing newline and not valid JSON, as an interrupted sweep leaves it), which is skipped.
///
/// # Errors
/// [`PlotError::Io`], [`PlotError::BadLine`] naming the first bad line.
pub fn read_jsonl(path: &Path) -> Result<Vec<Line>, PlotError> {
    let text = std::fs::read_to_string(path).map_err(|error| PlotError::Io {
        file: path.into(),
        error,
    })?;
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Value>(line) {
            Ok(v) => out.push((i + 1, v)),
            Err(_) if i + 1 == lines.len() && !complete => {} // torn tail
            Err(e) => return Err(bad_line(path, i + 1, format!("not valid JSON: {e}"))),
        }
    }
    Ok(out)
}

/// Whether a line looks like a training metrics record (`step`, `loss`).
pub(crate) fn is_training_line(v: &Value) -> bool {
    v.get("step").is_some() && v.get("loss").is_some()
}

/// Whether a line looks like a sweep result (`params`, `result`).
pub(crate) fn is_sweep_line(v: &Value) -> bool {
    v.get("params").is_some() && v.get("result").is_some()
}

/// One sweep result line, typed.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// 1-based line number in the input.
    pub line: usize,
    /// The cell's `n` (the x axis of every sweep figure).
    pub n: u64,
    /// The grid parameters as written (defaults absent).
    pub params: Map<String, Value>,
    /// What the cell measured.
    pub result: CellResult,
}

impl SweepRow {
    /// The cell's level `alpha` (the cell default 0.05 when absent).
    pub fn alpha(&self) -> f64 {
        self.params
            .get("alpha")
            .and_then(Value::as_f64)
            .unwrap_or(0.05)
    }
}

/// Parses numbered lines as [`SweepLine`]s of [`CellResult`]s.
///
/// # Errors
/// [`PlotError::BadLine`] for a line that is not a sweep result (a missing, unknown or mistyped
/// field named) or without `params.n`.
pub fn sweep_rows(file: &Path, lines: &[Line]) -> Result<Vec<SweepRow>, PlotError> {
    lines
        .iter()
        .map(|(line, v)| {
            let l: SweepLine<CellResult> = serde_json::from_value(v.clone())
                .map_err(|e| bad_line(file, *line, format!("not a sweep result: {e}")))?;
            let n = match l.params.get("n") {
                None => return Err(bad_line(file, *line, "no `params.n`".into())),
                Some(x) => x.as_u64().ok_or_else(|| {
                    bad_line(
                        file,
                        *line,
                        "`params.n` is not a non-negative integer".into(),
                    )
                })?,
            };
            Ok(SweepRow {
                line: *line,
                n,
                params: l.params,
                result: l.result,
            })
        })
        .collect()
}

/// Numbers values 1, 2, … as lines of a file named `results` (the slice entry points).
pub(crate) fn numbered(lines: &[Value]) -> Vec<Line> {
    lines
        .iter()
        .cloned()
        .enumerate()
        .map(|(i, v)| (i + 1, v))
        .collect()
}

/// The curve label of each row: `result.method`, plus `key=value` for every parameter that
/// takes more than one value in `rows` (except `n`, `seed`, and `learner` / `test`, which the
/// method already names; a parameter absent from a row is `(default)` there).
pub(crate) fn curve_labels(rows: &[SweepRow]) -> Vec<String> {
    let text = |x: Option<&Value>| match x {
        Some(Value::String(s)) => s.clone(),
        Some(x) => x.to_string(),
        None => "(default)".into(),
    };
    let mut values: BTreeMap<&String, BTreeSet<String>> = BTreeMap::new();
    for r in rows {
        for (k, x) in &r.params {
            values.entry(k).or_default().insert(x.to_string());
        }
    }
    // a key absent from some rows also varies
    for r in rows {
        for (k, set) in values.iter_mut() {
            if !r.params.contains_key(*k) {
                set.insert("(default)".into());
            }
        }
    }
    let varying: Vec<&String> = values
        .iter()
        .filter(|(k, set)| set.len() > 1 && !["n", "seed", "learner", "test"].contains(&k.as_str()))
        .map(|(k, _)| *k)
        .collect();
    rows.iter()
        .map(|r| {
            let mut label = r.result.method.clone();
            for k in &varying {
                label.push_str(&format!(" {k}={}", text(r.params.get(*k))));
            }
            label
        })
        .collect()
}
