//! The typed lines of a sweep results file: [`SweepLine`] (one per finished cell) holding the
//! grid parameters as written and a [`CellResult`] (what [`super::run_cell`] measured).
//!
//! The JSON field names and their order are the file format (`docs/figures/*.jsonl`,
//! `adacred plot`): fields are declared in alphabetical order, as the results files have
//! always been written, so a line round-trips byte for byte.
//!
//! ```
//! use adacred_experiments::sweep::{CellResult, SweepLine};
//! let text = r#"{"index":0,"key":"{\"n\":500}","params":{"n":500},"result":{"exact":true,"f1":1.0,"fn":0,"fp":0,"g_min_exact":true,"method":"lasso/bic","n_tests":0,"n_transitions":500,"precision":1.0,"recall":1.0,"shd":0,"tn":16,"tp":7}}"#;
//! let line: SweepLine<CellResult> = serde_json::from_str(text).unwrap();
//! assert_eq!((line.result.tp, line.params["n"].as_u64()), (Some(7), Some(500)));
//! assert_eq!(serde_json::to_string(&line).unwrap(), text);
//! ```

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// The measurements of one structure-recovery cell (the `result` object of a line).
///
/// The confusion counts are pooled over every mask block (candidate edges: true edges found,
/// false edges, true edges missed, non-edges left out); results written before they were
/// recorded lack them (`None`, and they are then not written).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellResult {
    /// Every mask block recovered exactly.
    pub exact: bool,
    /// F1 over all candidate edges.
    pub f1: f64,
    /// True edges missed.
    #[serde(rename = "fn", default, skip_serializing_if = "Option::is_none")]
    pub fn_: Option<u64>,
    /// False edges found.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fp: Option<u64>,
    /// g^min of the estimate equals the true g^min.
    pub g_min_exact: bool,
    /// `fullci/<test>` or `lasso/bic` ([`super::CellSpec::method`]).
    pub method: String,
    /// Tests in FullCI's correction family (0 for the Lasso).
    pub n_tests: u64,
    /// Transitions of the generated dataset.
    pub n_transitions: u64,
    /// Precision over all candidate edges.
    pub precision: f64,
    /// Recall over all candidate edges.
    pub recall: f64,
    /// Structural Hamming distance to the truth (fp + fn).
    pub shd: u64,
    /// Non-edges correctly left out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tn: Option<u64>,
    /// True edges found.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tp: Option<u64>,
}

/// The confusion counts of a [`CellResult`], when it has all four.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Counts {
    /// True edges found.
    pub tp: u64,
    /// False edges found.
    pub fp: u64,
    /// True edges missed.
    pub fn_: u64,
    /// Non-edges left out.
    pub tn: u64,
}

impl CellResult {
    /// The four confusion counts, or the name of the first one missing (`tp`, `fp`, `fn`, `tn`).
    ///
    /// # Errors
    /// The JSON name of the first missing count.
    pub fn counts(&self) -> Result<Counts, &'static str> {
        Ok(Counts {
            tp: self.tp.ok_or("tp")?,
            fp: self.fp.ok_or("fp")?,
            fn_: self.fn_.ok_or("fn")?,
            tn: self.tn.ok_or("tn")?,
        })
    }
}

/// One line of a results file:
/// `{"grid":..,"index":..,"key":..,"params":{..},"result":{..},"shard":..}`.
///
/// `grid` ([`super::Grid::hash`]) and `shard` (`k/N`, absent when unsharded) say which run wrote
/// the line, so that resuming into the file with another grid or shard is refused; files
/// written before they were recorded lack both (`None`, not written).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepLine<R = CellResult> {
    /// The hash of the grid that wrote the line ([`super::Grid::hash`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid: Option<String>,
    /// The cell's position in the grid.
    pub index: usize,
    /// The cell's canonical key ([`super::Cell::key`]).
    pub key: String,
    /// The grid parameters of the cell, as written in the grid (defaults absent).
    pub params: Map<String, Value>,
    /// What the cell measured.
    pub result: R,
    /// The shard `k/N` that wrote the line (absent: the whole grid, or a merged file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
}
