//! Shared row validation of CSV and NPY readers: integral episode ids and times, consecutive t
//! within contiguous episodes, finite values, valid discrete action codes.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use crate::dataset::{EpisodeInfo, column_names};
use crate::error::{Result, SynthError};
use crate::generator::EpisodeKind;

/// Parses the trajectory header `episode,t,g0..g{d-1},a0..a{m-1},r` into (d, m).
pub(crate) fn parse_header(file: &Path, names: &[String]) -> Result<(usize, usize)> {
    let err = |col: usize, msg: String| SynthError::Format {
        file: file.to_path_buf(),
        line: 1,
        column: format!("#{col}"),
        message: msg,
    };
    if names.len() < 4 {
        return Err(err(
            0,
            format!(
                "header has {} columns; expected episode,t,g0..,a0..,r (at least 4)",
                names.len()
            ),
        ));
    }
    let last = names.len() - 1;
    if names[last] != "r" {
        return Err(err(
            last,
            format!(
                "expected `r` as the last column, found `{}` (header must be \
                 episode,t,g0..,a0..,r; drop or move an extra column)",
                names[last]
            ),
        ));
    }
    // the last column is r: count g columns among the ones before it
    let d = names[2..names.len() - 1]
        .iter()
        .take_while(|n| n.starts_with('g'))
        .count();
    let m = names.len() - 3 - d;
    if d == 0 {
        return Err(err(2, format!("expected `g0`, found `{}`", names[2])));
    }
    let expected = column_names(d, m);
    for (j, (got, want)) in names.iter().zip(&expected).enumerate() {
        if got != want {
            return Err(err(
                j,
                format!("expected `{want}`, found `{got}` (header must be episode,t,g0..,a0..,r)"),
            ));
        }
    }
    Ok((d, m))
}

/// The largest |value| a trajectory file may hold: sums of squares of up to 2^36 rows of it
/// stay finite (√(f64::MAX / 2^36) ≈ 5e148, rounded down to a power of ten).
pub const MAX_MAGNITUDE: f64 = 1e148;

pub(crate) struct Assembler {
    file: PathBuf,
    names: Vec<String>,
    /// Column labels of errors when the file's columns are not the canonical ones (a schema).
    labels: Option<Vec<String>>,
    d: usize,
    m: usize,
    levels: Option<usize>,
    pub g: Vec<f64>,
    pub a: Vec<f64>,
    pub r: Vec<f64>,
    pub episodes: Vec<EpisodeInfo>,
    seen: HashSet<u32>,
    last_t: i64,
    /// Whether rows are kept (`g`, `a`, `r`) or only validated (streaming readers).
    store: bool,
    rows: usize,
}

impl Assembler {
    pub(crate) fn new(file: &Path, d: usize, m: usize, levels: Option<usize>) -> Self {
        Assembler {
            file: file.to_path_buf(),
            names: column_names(d, m),
            labels: None,
            d,
            m,
            levels,
            g: vec![],
            a: vec![],
            r: vec![],
            episodes: vec![],
            seen: HashSet::new(),
            last_t: 0,
            store: true,
            rows: 0,
        }
    }

    /// An assembler that validates rows and tracks episodes but keeps no values (for readers
    /// that stream the rows elsewhere).
    pub(crate) fn validating(file: &Path, d: usize, m: usize, levels: Option<usize>) -> Self {
        let mut a = Assembler::new(file, d, m, levels);
        a.store = false;
        a
    }

    /// Errors name column j by `labels[j]` instead of the canonical name (`labels` in the
    /// canonical order episode, t, g…, a…, r).
    pub(crate) fn with_labels(mut self, labels: Vec<String>) -> Self {
        self.labels = Some(labels);
        self
    }

    /// Rows pushed so far.
    pub(crate) fn rows(&self) -> usize {
        self.rows
    }

    pub(crate) fn reserve(&mut self, rows: usize) {
        self.g.reserve_exact(rows * self.d);
        self.a.reserve_exact(rows * self.m);
        self.r.reserve_exact(rows);
    }

    pub(crate) fn error(&self, line: usize, col: Option<usize>, message: String) -> SynthError {
        SynthError::Format {
            file: self.file.clone(),
            line,
            column: match (col, &self.labels) {
                (Some(j), Some(l)) => l[j].clone(),
                (Some(j), None) => format!("{} (#{j})", self.names[j]),
                (None, _) => "-".into(),
            },
            message,
        }
    }

    /// One row: `values` holds all d + m + 3 columns in header order.
    pub(crate) fn push(&mut self, line: usize, values: &[f64]) -> Result<()> {
        let (d, m) = (self.d, self.m);
        for (j, &v) in values.iter().enumerate() {
            if !v.is_finite() {
                return Err(self.error(line, Some(j), format!("non-finite value {v}")));
            }
            if v.abs() > MAX_MAGNITUDE {
                return Err(self.error(
                    line,
                    Some(j),
                    format!(
                        "value {v:e} is too large: second moments (covariances, Gram \
                         matrices) of it overflow f64; |x| must be at most {MAX_MAGNITUDE:e}, \
                         so rescale the column"
                    ),
                ));
            }
        }
        let ep = values[0];
        if !(ep >= 0.0 && ep <= u32::MAX as f64 && ep.fract() == 0.0) {
            return Err(self.error(
                line,
                Some(0),
                format!("episode id {ep} is not an integer in [0, 2^32)"),
            ));
        }
        let t = values[1];
        if !(t.fract() == 0.0 && t.abs() < 9.0e15) {
            return Err(self.error(line, Some(1), format!("t = {t} is not an integer")));
        }
        let (id, t) = (ep as u32, t as i64);
        if let Some(k) = self.levels {
            for kk in 0..m {
                let x = values[2 + d + kk];
                if !(x >= 0.0 && x < k as f64 && x.fract() == 0.0) {
                    return Err(self.error(
                        line,
                        Some(2 + d + kk),
                        format!("discrete action {x} is not a level code in 0..{k}"),
                    ));
                }
            }
        }
        match self.episodes.last_mut() {
            Some(e) if e.id == id => {
                if t != self.last_t + 1 {
                    return Err(self.error(
                        line,
                        Some(1),
                        format!(
                            "t = {t} follows t = {} in episode {id}: t must increase by 1 \
                             within an episode",
                            self.last_t
                        ),
                    ));
                }
                e.len += 1;
            }
            _ => {
                if !self.seen.insert(id) {
                    return Err(self.error(
                        line,
                        Some(0),
                        format!("episode {id} appears again: an episode's rows must be contiguous"),
                    ));
                }
                self.episodes.push(EpisodeInfo {
                    id,
                    start: self.rows,
                    len: 1,
                    t0: t,
                    kind: EpisodeKind::Unknown,
                });
            }
        }
        self.last_t = t;
        self.rows += 1;
        if self.store {
            self.g.extend_from_slice(&values[2..2 + d]);
            self.a.extend_from_slice(&values[2 + d..2 + d + m]);
            self.r.push(values[2 + d + m]);
        }
        Ok(())
    }

    /// The dataset of the stored rows (no truth attached).
    pub(crate) fn into_dataset(mut self, action_levels: Option<usize>) -> Result<crate::Dataset> {
        self.g.shrink_to_fit();
        self.a.shrink_to_fit();
        self.r.shrink_to_fit();
        crate::Dataset::from_parts(
            self.d,
            self.m,
            action_levels,
            self.g,
            self.a,
            self.r,
            self.episodes,
            None,
            None,
            None,
            None,
        )
    }

    /// Number of latents and action columns of the header.
    pub(crate) fn dims(&self) -> (usize, usize) {
        (self.d, self.m)
    }

    /// Episodes seen so far.
    pub(crate) fn episodes(&self) -> &[EpisodeInfo] {
        &self.episodes
    }
}
