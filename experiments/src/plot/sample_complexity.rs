//! Sample-complexity curves from sweep results: per curve label (method and the other varying
//! grid parameters) and per n, the exact-recovery rate with its Wilson 95% band and the mean
//! SHD ± 1.96 standard errors, over the cells (seeds) of that point.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::Value;

use super::input::{Line, PlotError, SweepRow, curve_labels, numbered, sweep_rows};
use super::render::{
    BandPoint, FIGURE_SIZE, Figure, PanelSpec, Series, distinct_x, line_panel, render_png,
    render_svg, series_of,
};
use super::stats::{Z95, mean_band, wilson};
use crate::error::{ExperimentsError, Result};

/// One point of a curve: all cells of one method at one n.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    /// Transitions.
    pub n: u64,
    /// Cells (seeds) at this point.
    pub trials: usize,
    /// Cells with exactly recovered masks.
    pub exact: usize,
    /// Exact-recovery rate.
    pub rate: f64,
    /// Wilson 95% band of the rate.
    pub rate_band: (f64, f64),
    /// Mean SHD.
    pub shd_mean: f64,
    /// Mean SHD ± 1.96 standard errors (clamped at 0).
    pub shd_band: (f64, f64),
}

/// Sample-complexity curves: label → points sorted by n.
pub type Curves = BTreeMap<String, Vec<CurvePoint>>;

/// Groups sweep result lines (as written by `adacred sweep`) into curves: label → points
/// sorted by n. The label is the result's `method` (`learner/test`) plus the other varying
/// parameters (module docs of [`super`]); n is the cell's `n`. Lines are numbered 1, 2, … in
/// errors.
///
/// # Errors
/// [`PlotError::BadLine`] for a line that is not a sweep result line or has no `params.n`.
pub fn sample_complexity(lines: &[Value]) -> Result<Curves> {
    Ok(sample_complexity_lines(
        Path::new("results"),
        &numbered(lines),
    )?)
}

/// As [`sample_complexity`], on numbered lines of `file` (errors name the file and line).
///
/// # Errors
/// As [`sample_complexity`].
pub fn sample_complexity_lines(file: &Path, lines: &[Line]) -> Result<Curves, PlotError> {
    Ok(sample_complexity_rows(&sweep_rows(file, lines)?))
}

/// As [`sample_complexity`], on typed rows.
pub fn sample_complexity_rows(rows: &[SweepRow]) -> Curves {
    // label → n → (exact count, shds)
    let mut acc: BTreeMap<String, BTreeMap<u64, (usize, Vec<f64>)>> = BTreeMap::new();
    for (r, label) in rows.iter().zip(curve_labels(rows)) {
        let e = acc.entry(label).or_default().entry(r.n).or_default();
        e.0 += usize::from(r.result.exact);
        e.1.push(r.result.shd as f64);
    }
    acc.into_iter()
        .map(|(m, by_n)| {
            let pts = by_n
                .into_iter()
                .map(|(n, (exact, shds))| {
                    let k = shds.len();
                    let (shd_mean, shd_band) = mean_band(&shds);
                    CurvePoint {
                        n,
                        trials: k,
                        exact,
                        rate: exact as f64 / k as f64,
                        rate_band: wilson(exact, k, Z95),
                        shd_mean,
                        shd_band,
                    }
                })
                .collect();
            (m, pts)
        })
        .collect()
}

/// The two-panel figure (exact-recovery rate | mean SHD vs n).
pub(crate) struct SampleComplexityFigure<'a>(pub &'a Curves);

impl Figure for SampleComplexityFigure<'_> {
    fn size(&self) -> (u32, u32) {
        FIGURE_SIZE
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let curves = self.0;
        if curves.values().all(Vec::is_empty) {
            return Err(ExperimentsError::Figure("no results to plot".into()));
        }
        let to_series = |value: fn(&CurvePoint) -> (f64, (f64, f64))| -> Series {
            series_of(curves, |p| {
                let (y, band) = value(p);
                Some(BandPoint {
                    x: p.n as f64,
                    y,
                    band,
                })
            })
        };
        let rate = to_series(|p| (p.rate, p.rate_band));
        let shd = to_series(|p| (p.shd_mean, p.shd_band));
        let ticks = distinct_x(&rate);
        let shd_max = curves
            .values()
            .flatten()
            .map(|p| p.shd_band.1)
            .fold(1.0_f64, f64::max);
        let (left, right) = root.split_horizontally(FIGURE_SIZE.0 / 2);
        let spec = |title: &str, y_desc: &str, y_max: f64, legend: bool| PanelSpec {
            title: title.into(),
            x_desc: "n (transitions, log scale)".into(),
            y_desc: y_desc.into(),
            log_x_ticks: Some(ticks.clone()),
            y_range: (0.0, y_max),
            legend,
            hlines: vec![],
            vlines: vec![],
        };
        line_panel(
            &left,
            &rate,
            &spec("exact recovery rate (Wilson 95%)", "rate", 1.05, false),
        )?;
        line_panel(
            &right,
            &shd,
            &spec("mean SHD (± 1.96 s.e.)", "SHD", shd_max * 1.1, true),
        )
    }
}

/// Renders the two-panel sample-complexity figure (exact-recovery rate | mean SHD vs n) as SVG.
///
/// # Errors
/// No curves, or a plotters drawing error.
pub fn sample_complexity_svg(curves: &Curves) -> Result<String> {
    render_svg(&SampleComplexityFigure(curves))
}

/// Renders the same figure as PNG bytes (RGB, 8 bit), with the embedded font.
///
/// # Errors
/// No curves, a plotters drawing error, or a PNG encoding error.
pub fn sample_complexity_png(curves: &Curves) -> Result<Vec<u8>> {
    render_png(&SampleComplexityFigure(curves))
}

/// The curve points as JSON: label → rows (`n`, `trials`, `exact`, `rate`, `rate_band`,
/// `shd_mean`, `shd_band`).
pub(crate) fn sample_complexity_table(curves: &Curves) -> Value {
    let table: BTreeMap<&String, Vec<Value>> = curves
        .iter()
        .map(|(m, pts)| {
            let rows = pts
                .iter()
                .map(|p| {
                    serde_json::json!({"n": p.n, "trials": p.trials, "exact": p.exact,
                        "rate": p.rate, "rate_band": [p.rate_band.0, p.rate_band.1],
                        "shd_mean": p.shd_mean, "shd_band": [p.shd_band.0, p.shd_band.1]})
                })
                .collect();
            (m, rows)
        })
        .collect();
    serde_json::json!(table)
}
