//! Training telemetry: a JSONL metrics log and an optional indicatif progress bar.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use crate::checkpoint::write_atomic;
use crate::error::{ModelError, Result};

/// One line of `metrics.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsRecord {
    /// Optimizer step (1-based, counted over both stages).
    pub step: usize,
    /// Training stage (1: action loss only; 2: with crediting and L_eff).
    pub stage: u8,
    /// Total loss.
    pub loss: f64,
    /// Action loss (MSE or cross-entropy).
    pub action_loss: f64,
    /// Efficiency loss L_eff (0 in stage 1).
    pub eff_loss: f64,
    /// Reward heads' loss (0 without reward heads; absent from older logs).
    #[serde(default)]
    pub reward_loss: f64,
    /// Mean spatial keep rate over blocks (1 without crediting).
    pub spatial_keep: f64,
    /// Mean temporal keep rate over blocks (1 without crediting).
    pub temporal_keep: f64,
    /// Learning rate of the step.
    pub lr: f64,
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    /// Wall-clock seconds since this process started training (not deterministic).
    pub elapsed_s: f64,
}

/// Appends [`MetricsRecord`]s to a JSONL file, one line per record.
#[derive(Debug)]
pub struct MetricsLog {
    file: File,
    path: PathBuf,
}

impl MetricsLog {
    /// Opens `path` for appending. If `resume_step` is `Some(s)`, first drops (atomically) the
    /// lines with `step > s`, so a resumed run continues a consistent log; otherwise the log is
    /// truncated.
    ///
    /// # Errors
    /// [`ModelError::Io`].
    pub fn open(path: &Path, resume_step: Option<usize>) -> Result<Self> {
        match resume_step {
            Some(s) if path.exists() => {
                let f = File::open(path).map_err(|e| ModelError::io(path, e))?;
                let mut kept = String::new();
                for line in BufReader::new(f).lines() {
                    let line = line.map_err(|e| ModelError::io(path, e))?;
                    if let Ok(r) = serde_json::from_str::<MetricsRecord>(&line)
                        && r.step <= s
                    {
                        kept.push_str(&line);
                        kept.push('\n');
                    }
                }
                write_atomic(path, kept.as_bytes())?;
            }
            _ => write_atomic(path, b"")?,
        }
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| ModelError::io(path, e))?;
        Ok(MetricsLog {
            file,
            path: path.into(),
        })
    }

    /// Appends one record.
    ///
    /// # Errors
    /// [`ModelError::Io`] or [`ModelError::Json`].
    pub fn write(&mut self, r: &MetricsRecord) -> Result<()> {
        let mut line = serde_json::to_string(r)?;
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .map_err(|e| ModelError::io(&self.path, e))
    }

    /// Reads every record of a metrics file.
    ///
    /// # Errors
    /// [`ModelError::Io`] or [`ModelError::Json`] on a malformed line.
    pub fn read(path: &Path) -> Result<Vec<MetricsRecord>> {
        let f = File::open(path).map_err(|e| ModelError::io(path, e))?;
        let mut out = Vec::new();
        for line in BufReader::new(f).lines() {
            let line = line.map_err(|e| ModelError::io(path, e))?;
            if !line.trim().is_empty() {
                out.push(serde_json::from_str(&line)?);
            }
        }
        Ok(out)
    }
}

/// A progress bar showing loss, keep rates and steps/s; hidden when disabled.
#[derive(Debug)]
pub(crate) struct Progress {
    bar: ProgressBar,
}

impl Progress {
    /// A bar over `total` steps starting at `start`; `enabled = false` gives a hidden bar.
    pub fn new(total: usize, start: usize, enabled: bool) -> Self {
        let bar = if enabled {
            let b = ProgressBar::new(total as u64);
            if let Ok(style) = ProgressStyle::with_template(
                "{bar:30} {pos}/{len} [{elapsed_precise}<{eta_precise}] {per_sec} {msg}",
            ) {
                b.set_style(style);
            }
            b
        } else {
            ProgressBar::hidden()
        };
        bar.set_position(start as u64);
        Progress { bar }
    }

    /// Advances to `r.step` and shows its loss and keep rates.
    pub fn update(&self, r: &MetricsRecord) {
        self.bar.set_position(r.step as u64);
        self.bar.set_message(format!(
            "stage {} loss {:.4} keep S {:.2} T {:.2}",
            r.stage, r.loss, r.spatial_keep, r.temporal_keep
        ));
    }

    /// Closes the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
