//! Training curves from the metrics log of `adacred train` (`metrics.jsonl` in the run
//! directory, one [`MetricsRecord`] per logged step, `adacred_model::metrics`): total loss,
//! action loss and L_eff vs step, and the spatial / temporal keep rates vs step, with the start
//! of stage 2 (crediting) marked.
//!
//! ```
//! use adacred_model::MetricsRecord;
//! let rec = |step: usize, stage: u8, keep: f64| MetricsRecord { step, stage, loss: 1.0 / step as f64,
//!     action_loss: 1.0 / step as f64, eff_loss: 0.0, reward_loss: 0.0, spatial_keep: keep, temporal_keep: keep,
//!     lr: 1e-3, grad_norm: 1.0, elapsed_s: 0.0 };
//! let c = adacred_experiments::plot::training_curves(&[rec(10, 1, 1.0), rec(20, 2, 0.8)]).unwrap();
//! assert_eq!((c.steps.clone(), c.stage2_start), (vec![10, 20], Some(20)));
//! assert!(adacred_experiments::plot::training_curves(&[rec(20, 1, 1.0), rec(10, 1, 1.0)]).is_err());
//! ```
use std::path::Path;

use adacred_model::MetricsRecord;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::input::{Line, PlotError, bad_line};
use super::render::{BandPoint, PanelSpec, Series, axis_range, line_panel};
use crate::error::Result;

/// The curves of one training run, in step order.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingCurves {
    /// Logged steps (strictly increasing).
    pub steps: Vec<usize>,
    /// Stage of each step (1 or 2).
    pub stages: Vec<u8>,
    /// Total loss.
    pub loss: Vec<f64>,
    /// Action loss.
    pub action_loss: Vec<f64>,
    /// Efficiency loss L_eff.
    pub eff_loss: Vec<f64>,
    /// Mean spatial keep rate.
    pub spatial_keep: Vec<f64>,
    /// Mean temporal keep rate.
    pub temporal_keep: Vec<f64>,
    /// First logged step of stage 2 (`None`: stage 1 only).
    pub stage2_start: Option<usize>,
}

/// Checks a sequence of records (`line` gives the number to blame for record i).
fn build(
    file: &Path,
    recs: &[MetricsRecord],
    line: impl Fn(usize) -> usize,
) -> Result<TrainingCurves, PlotError> {
    if recs.is_empty() {
        return Err(PlotError::BadInput {
            file: file.into(),
            reason: "no training records".into(),
        });
    }
    for (i, r) in recs.iter().enumerate() {
        if i > 0 && r.step <= recs[i - 1].step {
            return Err(bad_line(
                file,
                line(i),
                format!(
                    "step {} after step {} (steps must increase)",
                    r.step,
                    recs[i - 1].step
                ),
            ));
        }
        if !(r.stage == 1 || r.stage == 2) {
            return Err(bad_line(
                file,
                line(i),
                format!("stage {} (allowed 1, 2)", r.stage),
            ));
        }
        let values = [
            ("loss", r.loss),
            ("action_loss", r.action_loss),
            ("eff_loss", r.eff_loss),
            ("spatial_keep", r.spatial_keep),
            ("temporal_keep", r.temporal_keep),
        ];
        if let Some((name, v)) = values.iter().find(|(_, v)| !v.is_finite()) {
            return Err(bad_line(
                file,
                line(i),
                format!("`{name}` = {v} is not finite"),
            ));
        }
    }
    let col = |f: fn(&MetricsRecord) -> f64| recs.iter().map(f).collect::<Vec<f64>>();
    Ok(TrainingCurves {
        steps: recs.iter().map(|r| r.step).collect(),
        stages: recs.iter().map(|r| r.stage).collect(),
        loss: col(|r| r.loss),
        action_loss: col(|r| r.action_loss),
        eff_loss: col(|r| r.eff_loss),
        spatial_keep: col(|r| r.spatial_keep),
        temporal_keep: col(|r| r.temporal_keep),
        stage2_start: recs.iter().find(|r| r.stage == 2).map(|r| r.step),
    })
}

/// Training curves from metrics records (errors number the records 1, 2, …).
///
/// # Errors
/// [`PlotError`] for no records, steps that do not increase, a stage other than 1 or 2, or a
/// non-finite value.
pub fn training_curves(records: &[MetricsRecord]) -> Result<TrainingCurves> {
    Ok(build(Path::new("metrics"), records, |i| i + 1)?)
}

/// As [`training_curves`], from numbered JSON lines of `file`.
///
/// # Errors
/// [`PlotError::BadLine`] naming the line whose record is malformed or out of order.
pub fn training_lines(file: &Path, lines: &[Line]) -> Result<TrainingCurves, PlotError> {
    let recs: Vec<MetricsRecord> = lines
        .iter()
        .map(|(n, v)| {
            serde_json::from_value::<MetricsRecord>(v.clone())
                .map_err(|e| bad_line(file, *n, format!("not a training metrics record: {e}")))
        })
        .collect::<Result<_, _>>()?;
    build(file, &recs, |i| lines[i].0)
}

/// Figure size in pixels.
pub const SIZE: (u32, u32) = (1100, 420);

/// The two-panel figure (losses | keep rates vs step).
pub(crate) struct Figure<'a>(pub &'a TrainingCurves);

fn line(steps: &[usize], ys: &[f64]) -> Vec<BandPoint> {
    steps
        .iter()
        .zip(ys)
        .map(|(&s, &y)| BandPoint {
            x: s as f64,
            y,
            band: (y, y),
        })
        .collect()
}

impl super::render::Figure for Figure<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let c = self.0;
        let mut losses = Series::new();
        losses.insert("loss (total)".into(), line(&c.steps, &c.loss));
        losses.insert("action loss".into(), line(&c.steps, &c.action_loss));
        if c.eff_loss.iter().any(|&v| v != 0.0) {
            losses.insert("L_eff".into(), line(&c.steps, &c.eff_loss));
        }
        let mut keep = Series::new();
        keep.insert("spatial keep".into(), line(&c.steps, &c.spatial_keep));
        keep.insert("temporal keep".into(), line(&c.steps, &c.temporal_keep));
        let all = losses.values().flatten().map(|p| p.y);
        let (lo, hi) = all.fold((0.0_f64, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
        // finite, non-empty and not overflowing whatever the losses (±f64::MAX included); 10%
        // headroom above the highest loss (also when it is negative)
        let (lo, hi) = axis_range(lo, hi);
        let hi = hi + 0.1 * (hi - lo);
        let vlines: Vec<(f64, String)> = c
            .stage2_start
            .map(|s| (s as f64, "stage 2".to_string()))
            .into_iter()
            .collect();
        let (left, right) = root.split_horizontally(SIZE.0 / 2);
        line_panel(
            &left,
            &losses,
            &PanelSpec {
                title: "training loss".into(),
                x_desc: "step".into(),
                y_desc: "loss".into(),
                log_x_ticks: None,
                y_range: (lo, hi),
                legend: true,
                hlines: vec![],
                vlines: vlines.clone(),
            },
        )?;
        line_panel(
            &right,
            &keep,
            &PanelSpec {
                title: "keep rate (crediting)".into(),
                x_desc: "step".into(),
                y_desc: "fraction of tokens kept".into(),
                log_x_ticks: None,
                y_range: (0.0, 1.1),
                legend: true,
                hlines: vec![],
                vlines,
            },
        )
    }
}
