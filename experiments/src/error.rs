//! The crate's one error type.
//!
//! Variants carry what the message needs (file, line, field, value, allowed values); errors of
//! the library crates pass through unchanged ([`ExperimentsError::Causal`],
//! [`ExperimentsError::Synth`], [`ExperimentsError::Model`]). Wrapping variants
//! ([`ExperimentsError::GridFile`], [`ExperimentsError::Cell`], …) name the place and keep the
//! cause as their `source`, so `{:#}` (anyhow) prints `grid file g.toml: grid parameter …`.

use std::path::PathBuf;

use adacred_causal::CausalError;
use adacred_model::ModelError;
use adacred_synthetic::SynthError;

use crate::plot::PlotError;

/// Every fallible operation of `adacred-experiments` returns this error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExperimentsError {
    /// An error of the causal crate.
    #[error(transparent)]
    Causal(#[from] CausalError),
    /// An error of the synthetic crate.
    #[error(transparent)]
    Synth(#[from] SynthError),
    /// An error of the model crate.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Bad plot input (file and line named).
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A file or directory operation failed.
    #[error("{action} {}", path.display())]
    Io {
        /// What was done (`reading`, `creating`, `opening`, …).
        action: &'static str,
        /// The path.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// Writing the printed output (stdout, a report stream) failed.
    #[error("writing output: {0}")]
    Output(#[from] std::io::Error),
    /// Printed output captured in memory is not UTF-8.
    #[error("output is not UTF-8: {0}")]
    Utf8(#[from] std::string::FromUtf8Error),
    /// JSON (de)serialization failed.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// Text that should be JSON or TOML is not (`what`: `grid JSON`, `config file x: TOML syntax`).
    #[error("{what}")]
    Syntax {
        /// What was parsed.
        what: String,
        /// The parser's message.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// Generating the dataset of a config file failed.
    #[error("generating from config file {}", file.display())]
    Generating {
        /// The config file.
        file: PathBuf,
        /// The generator's error.
        #[source]
        source: Box<ExperimentsError>,
    },
    /// A dataset directory (or file) cannot be read; `culprit` is the file that disagrees with
    /// the trajectories, where the reader's cross-file check names only the argument.
    #[error("reading dataset {}{}", path.display(),
        culprit.as_ref().map(|c| format!(": {} disagrees with the trajectories", c.display())).unwrap_or_default())]
    Dataset {
        /// The dataset path given.
        path: PathBuf,
        /// The file in it that disagrees with the trajectories, if known.
        culprit: Option<PathBuf>,
        /// The reader's error.
        #[source]
        source: Box<SynthError>,
    },
    /// A grid file is invalid; the source names the parameter.
    #[error("grid file {}", file.display())]
    GridFile {
        /// The grid file.
        file: PathBuf,
        /// What is wrong.
        #[source]
        source: Box<ExperimentsError>,
    },
    /// The grid as a whole is malformed (not an object, an empty list, a bad `seeds`, …).
    #[error("{reason}")]
    InvalidGrid {
        /// What is wrong.
        reason: String,
    },
    /// A grid parameter the cells do not know.
    #[error("unknown grid parameter `{key}`: allowed {} (and `seeds`)", allowed.join(", "))]
    UnknownGridKey {
        /// The key as written.
        key: String,
        /// The keys a cell understands.
        allowed: &'static [&'static str],
    },
    /// A grid parameter with a value of the wrong type or outside its allowed set.
    #[error("grid parameter `{key}` = {value}: {expected}")]
    GridValue {
        /// The parameter.
        key: &'static str,
        /// The value as written (JSON).
        value: String,
        /// What is allowed, in words (`allowed linear, nonlinear_additive`).
        expected: String,
    },
    /// A grid parameter whose string value the library parser refuses (test, correction).
    #[error("grid parameter `{key}` = \"{value}\"")]
    GridParse {
        /// The parameter.
        key: &'static str,
        /// The value as written.
        value: String,
        /// The parser's error (lists the allowed names).
        #[source]
        source: CausalError,
    },
    /// A `--shard k/N` argument is malformed.
    #[error("--shard `{value}`: {reason}")]
    Shard {
        /// The argument.
        value: String,
        /// What is wrong.
        reason: String,
    },
    /// One cell of a sweep failed.
    #[error("cell {index} {key}")]
    Cell {
        /// The cell's index in the grid.
        index: usize,
        /// The cell's key.
        key: String,
        /// The cell's error.
        #[source]
        source: Box<ExperimentsError>,
    },
    /// A results file has a malformed line (not the torn last one).
    #[error("{}: line {line} {reason}", file.display())]
    ResultsLine {
        /// The results file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong (`is not valid JSON: …`, `has no "key"`).
        reason: String,
    },
    /// Resuming a results file that another grid or shard wrote (mixing them would give
    /// duplicate cell indices and mixed cells).
    #[error(
        "cannot resume {}: {what} ({recorded}; this run: {current}); rerun with the grid and \
         --shard that wrote it, or write this run to another --out",
        file.display()
    )]
    ResumeMismatch {
        /// The results file.
        file: PathBuf,
        /// What differs (`it was written by another grid`, `… another shard`).
        what: String,
        /// What the file records (`grid 1f…`, `shard 2/4`).
        recorded: String,
        /// What this run has.
        current: String,
    },
    /// Merging shard files failed (a cell not in the grid, duplicated or missing).
    #[error("{reason}")]
    Merge {
        /// What is wrong, naming the cell and file.
        reason: String,
    },
    /// A figure cannot be drawn from its input (sizes disagree, nothing to draw, …).
    #[error("{0}")]
    Figure(String),
    /// The drawing backend failed.
    #[error("plot: {0}")]
    Draw(String),
    /// PNG encoding failed.
    #[error("{stage}")]
    Png {
        /// `PNG header`, `PNG data`, `PNG end`.
        stage: &'static str,
        /// The encoder's error.
        #[source]
        source: png::EncodingError,
    },
    /// An errata search found nothing in its search space.
    #[error("{id}: no counterexample in the search space (examined {examined} structures)")]
    NoCounterexample {
        /// `E1` … `E6`.
        id: &'static str,
        /// Structures (or sizes) examined.
        examined: usize,
    },
    /// An erratum's re-check failed (a bug: the catalogue is built only from checked witnesses).
    #[error("{id}: {reason}")]
    Recheck {
        /// `E1` … `E6`.
        id: &'static str,
        /// What failed.
        reason: String,
    },
    /// An erratum's witness is not an active path.
    #[error("{id} witness is not an active path")]
    WitnessNotActive {
        /// `E1` … `E6`.
        id: &'static str,
        /// The checker's error.
        #[source]
        source: CausalError,
    },
    /// An input of `score` or `export` that cannot be used: `what` names it (the file, or the
    /// flag such as `--estimate-credit`), `reason` says what is wrong and what is expected.
    #[error("{what}: {reason}")]
    Input {
        /// The file (its path) or the flag.
        what: String,
        /// What is wrong, with the expected value.
        reason: String,
    },
    /// An argument of a job ([`crate::jobs`]) that cannot be used: the message names it as the
    /// caller spells it (`--folds 1` on the command line, `folds=1` in Python, by
    /// [`crate::jobs::ArgStyle`]) and says what is allowed.
    #[error("{0}")]
    Argument(String),
    /// A step of a job failed: `what` names the argument or the step (`--x`, `fisher-z test of
    /// g1@t-1 vs g0@t`), the cause is the `source`.
    #[error("{what}")]
    Job {
        /// The argument or step, as the caller spells it.
        what: String,
        /// Why it failed.
        #[source]
        source: Box<ExperimentsError>,
    },
    /// A verify stage name that does not exist.
    #[error("unknown verify stage `{0}`")]
    UnknownStage(String),
    /// A verify stage could not be computed on its input (the reason says why).
    #[error("{stage} stage: {reason}")]
    Stage {
        /// The stage.
        stage: &'static str,
        /// Why it could not be computed.
        reason: String,
    },
}

impl ExperimentsError {
    /// An [`ExperimentsError::Io`] builder for `map_err`: `.map_err(ExperimentsError::io("reading", p))`.
    pub fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
    ) -> impl FnOnce(std::io::Error) -> ExperimentsError {
        let path = path.into();
        move |source| ExperimentsError::Io {
            action,
            path,
            source,
        }
    }

    /// The message with every `source` appended (`grid file g.json: grid parameter …: …`), as
    /// anyhow's `{:#}` prints it.
    pub fn chain(&self) -> String {
        let mut s = self.to_string();
        let mut cur = std::error::Error::source(self);
        while let Some(e) = cur {
            s.push_str(": ");
            s.push_str(&e.to_string());
            cur = e.source();
        }
        s
    }

    /// An [`ExperimentsError::Draw`] from any drawing-backend error.
    pub fn draw(e: impl std::fmt::Display) -> ExperimentsError {
        ExperimentsError::Draw(e.to_string())
    }
}

/// Convenience alias (the error type defaults to [`ExperimentsError`]).
pub type Result<T, E = ExperimentsError> = std::result::Result<T, E>;
