//! Credit against training budget (docs/EXPERIMENTS.md, "Credit and g^min"): per curve (an
//! architecture, keep ratio and dataset size) and per step count, the mean AUROC of the
//! spatial keep probability for g^min and the mean normalized score over the seeds, each with
//! ± 1.96 standard errors.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::render::{
    BandPoint, FIGURE_SIZE, Figure, PanelSpec, Series, distinct_x, line_panel, render_png,
    render_svg, series_of, write_figure,
};
use super::stats::mean_band;
use crate::error::{ExperimentsError, Result};

/// One finished training run of a budget study.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetRun {
    /// The curve it belongs to (everything but the step count and the seed).
    pub label: String,
    /// Training steps per stage.
    pub steps: u64,
    /// AUROC of the held-out keep probability for g^min against the other latents (`None`
    /// when g^min or its complement has no patch).
    pub auroc: Option<f64>,
    /// Normalized rollout score.
    pub score: f64,
}

/// One point of a curve: every seed of one label at one step count.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetPoint {
    /// Training steps per stage.
    pub steps: u64,
    /// Runs at this point.
    pub runs: usize,
    /// Mean AUROC and its ± 1.96 s.e. band, over the runs with an AUROC (`None`: none has).
    pub auroc: Option<MeanBand>,
    /// Mean normalized score and its ± 1.96 s.e. band.
    pub score: MeanBand,
}

/// A mean and its ± 1.96 s.e. band (lower end clamped at 0, as [`mean_band`] gives it).
pub type MeanBand = (f64, (f64, f64));

/// Budget curves: label → points sorted by steps.
pub type BudgetCurves = BTreeMap<String, Vec<BudgetPoint>>;

/// Groups runs into curves (label → points sorted by steps).
pub fn budget_curves(runs: &[BudgetRun]) -> BudgetCurves {
    let mut acc: BTreeMap<&str, BTreeMap<u64, Vec<&BudgetRun>>> = BTreeMap::new();
    for r in runs {
        acc.entry(&r.label)
            .or_default()
            .entry(r.steps)
            .or_default()
            .push(r);
    }
    acc.into_iter()
        .map(|(label, by_steps)| {
            let pts = by_steps
                .into_iter()
                .map(|(steps, rs)| {
                    let au: Vec<f64> = rs.iter().filter_map(|r| r.auroc).collect();
                    let sc: Vec<f64> = rs.iter().map(|r| r.score).collect();
                    BudgetPoint {
                        steps,
                        runs: rs.len(),
                        auroc: (!au.is_empty()).then(|| mean_band(&au)),
                        score: mean_band(&sc),
                    }
                })
                .collect();
            (label.to_string(), pts)
        })
        .collect()
}

/// The two-panel figure (AUROC g^min | normalized score vs steps).
struct BudgetFigure<'a>(&'a BudgetCurves);

impl Figure for BudgetFigure<'_> {
    fn size(&self) -> (u32, u32) {
        FIGURE_SIZE
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let curves = self.0;
        if curves.values().all(Vec::is_empty) {
            return Err(ExperimentsError::Figure("no budget runs to plot".into()));
        }
        let to_series = |value: &dyn Fn(&BudgetPoint) -> Option<MeanBand>| -> Series {
            series_of(curves, |p| {
                value(p).map(|(y, band)| BandPoint {
                    x: p.steps as f64,
                    y,
                    band,
                })
            })
        };
        let auroc = to_series(&|p| p.auroc);
        let score = to_series(&|p| Some(p.score));
        // the score axis from 0 (or the lowest band, if below) to a little over 100
        let lo = score
            .values()
            .flatten()
            .map(|p| p.band.0)
            .fold(0.0_f64, f64::min);
        let hi = score
            .values()
            .flatten()
            .map(|p| p.band.1)
            .fold(100.0_f64, f64::max);
        let ticks = distinct_x(&score);
        let (left, right) = root.split_horizontally(FIGURE_SIZE.0 / 2);
        let spec = |title: &str, y_desc: &str, y_range, legend, hlines| PanelSpec {
            title: title.into(),
            x_desc: "steps per stage (log scale)".into(),
            y_desc: y_desc.into(),
            log_x_ticks: Some(ticks.clone()),
            y_range,
            legend,
            hlines,
            vlines: vec![],
        };
        line_panel(
            &left,
            &auroc,
            &spec(
                "AUROC g^min (mean ± 1.96 s.e.)",
                "AUROC",
                (0.0, 1.05),
                false,
                vec![(0.5, "chance".into())],
            ),
        )?;
        line_panel(
            &right,
            &score,
            &spec(
                "normalized score (mean ± 1.96 s.e.)",
                "score",
                (lo, hi * 1.05),
                true,
                vec![],
            ),
        )
    }
}

/// Renders the budget figure as SVG.
///
/// # Errors
/// No points, or a plotters drawing error.
pub fn budget_svg(curves: &BudgetCurves) -> Result<String> {
    render_svg(&BudgetFigure(curves))
}

/// Renders the budget figure as PNG bytes (RGB, 8 bit).
///
/// # Errors
/// No points, a plotters drawing error, or a PNG encoding error.
pub fn budget_png(curves: &BudgetCurves) -> Result<Vec<u8>> {
    render_png(&BudgetFigure(curves))
}

/// Writes `{stem}.svg` and `{stem}.png` of the budget figure into `dir`, atomically; returns
/// both paths.
///
/// # Errors
/// As [`budget_png`], or an I/O error naming the file.
pub fn write_budget_figure(curves: &BudgetCurves, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    write_figure(&BudgetFigure(curves), dir, stem)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(label: &str, steps: u64, auroc: Option<f64>, score: f64) -> BudgetRun {
        BudgetRun {
            label: label.into(),
            steps,
            auroc,
            score,
        }
    }

    #[test]
    fn curves_group_by_label_and_steps_and_skip_missing_aurocs() {
        let runs = [
            run("paper 75/75", 3200, Some(0.5), 90.0),
            run("paper 75/75", 800, Some(0.25), 80.0),
            run("paper 75/75", 800, Some(0.75), 84.0),
            run("paper 50/100", 800, None, 70.0),
        ];
        let c = budget_curves(&runs);
        assert_eq!(c.len(), 2);
        let p = &c["paper 75/75"];
        assert_eq!(p.iter().map(|q| q.steps).collect::<Vec<_>>(), [800, 3200]);
        assert_eq!(p[0].runs, 2);
        let (m, (lo, hi)) = p[0].auroc.unwrap();
        // mean 0.5, sd 0.3536, s.e. 0.25: band 0.5 ± 1.96·0.25
        assert!((m - 0.5).abs() < 1e-12 && (hi - 0.99).abs() < 1e-12 && (lo - 0.01).abs() < 1e-12);
        assert_eq!(p[0].score.0, 82.0);
        assert_eq!(c["paper 50/100"][0].auroc, None);
    }

    #[test]
    fn figure_carries_its_labels_and_refuses_no_points() {
        let runs = [
            run("paper 75/75, 120 ep", 800, Some(0.5), 90.0),
            run("paper 75/75, 120 ep", 3200, Some(0.7), 95.0),
        ];
        let svg = budget_svg(&budget_curves(&runs)).unwrap();
        for label in [
            "AUROC g^min",
            "normalized score",
            "paper 75/75, 120 ep",
            "chance",
        ] {
            assert!(svg.contains(label), "{label}");
        }
        assert!(budget_svg(&BudgetCurves::new()).is_err());
        assert!(
            budget_png(&budget_curves(&runs))
                .unwrap()
                .starts_with(b"\x89PNG")
        );
    }
}
