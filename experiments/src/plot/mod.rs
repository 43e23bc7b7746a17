//! Figures from experiment outputs, drawn with plotters as SVG and as PNG (embedded DejaVu
//! font, no system fonts), chosen by input ([`plot`], `adacred plot`):
//!
//! | kind | input | figure | files |
//! |------|-------|--------|-------|
//! | [`PlotKind::SampleComplexity`] | sweep results JSONL | exact-recovery rate and mean SHD vs n, per method | `sample_complexity.{svg,png,json}` |
//! | [`PlotKind::Type1Power`] | sweep results JSONL with confusion counts | type-I error and power vs n, per method ([`mod@type1_power`]) | `type1_power.{svg,png,json}` |
//! | [`PlotKind::Training`] | `metrics.jsonl` of `adacred train` (or its run directory) | losses and keep rates vs step ([`mod@training`]) | `training.{svg,png}` |
//!
//! Bands are 95%: the Wilson score interval for rates, mean ± 1.96 standard errors for the SHD.
//! Curves are keyed by the result's `method`, plus every other grid parameter that varies in the
//! file (`fullci/fisher-z alpha=0.01`), except `n` (the x axis), `seed` (pooled) and `learner` /
//! `test` (named by the method).
//!
//! Modules: [`input`] (JSONL reading, typed sweep rows), [`stats`] (Wilson intervals, mean
//! bands), [`render`] (panels, fonts, SVG / PNG encoding; shared with the report's figures),
//! one module per figure. [`mod@budget`] (credit AUROC and score vs training steps) is drawn by
//! `examples/credit_study.rs --figure`, not by `adacred plot`.
pub mod budget;
pub mod input;
pub mod render;
pub mod sample_complexity;
pub mod stats;
pub mod training;
pub mod type1_power;

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

pub use budget::{BudgetCurves, BudgetPoint, BudgetRun, budget_curves, write_budget_figure};
pub use input::{Line, PlotError, SweepRow, read_jsonl, sweep_rows};
pub use render::{BandPoint, FIGURE_SIZE, Series, ensure_fonts};
pub use sample_complexity::{
    CurvePoint, Curves, sample_complexity, sample_complexity_lines, sample_complexity_png,
    sample_complexity_rows, sample_complexity_svg,
};
pub use stats::wilson;
pub use training::{TrainingCurves, training_curves};
pub use type1_power::{RatePoint, Type1Power, type1_power};

use crate::error::{ExperimentsError, Result};
use input::{is_sweep_line, is_training_line};
use render::{write_figure, write_json};
use sample_complexity::{SampleComplexityFigure, sample_complexity_table};

/// Reads a results JSONL file, writes `sample_complexity.svg`, `sample_complexity.png` and
/// `sample_complexity.json`
/// (the curve points) into `dir`, atomically. Returns the curves.
///
/// # Errors
/// I/O, malformed lines ([`PlotError`], naming file and line), or drawing errors.
pub fn plot_results(results: &Path, dir: &Path) -> Result<Curves> {
    let lines = read_jsonl(results)?;
    let curves = sample_complexity_lines(results, &lines)?;
    if curves.is_empty() {
        return Err(PlotError::BadInput {
            file: results.into(),
            reason: "no results to plot".into(),
        }
        .into());
    }
    std::fs::create_dir_all(dir).map_err(ExperimentsError::io("creating", dir))?;
    write_figure(&SampleComplexityFigure(&curves), dir, "sample_complexity")?;
    write_json(
        &dir.join("sample_complexity.json"),
        &sample_complexity_table(&curves),
    )?;
    Ok(curves)
}

/// Which figure `adacred plot` draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PlotKind {
    /// Exact-recovery rate and SHD vs n (sweep results).
    SampleComplexity,
    /// Type-I error and power vs n (sweep results with confusion counts).
    Type1Power,
    /// Losses and keep rates vs step (a training metrics log).
    Training,
    /// By input: a metrics log (or a run directory holding `metrics.jsonl`) gives `training`;
    /// sweep results give `sample-complexity`, and `type1-power` too when every line carries
    /// the confusion counts.
    Auto,
}

impl PlotKind {
    /// The CLI name.
    pub const fn name(self) -> &'static str {
        match self {
            PlotKind::SampleComplexity => "sample-complexity",
            PlotKind::Type1Power => "type1-power",
            PlotKind::Training => "training",
            PlotKind::Auto => "auto",
        }
    }
}

impl fmt::Display for PlotKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for PlotKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        [
            PlotKind::SampleComplexity,
            PlotKind::Type1Power,
            PlotKind::Training,
            PlotKind::Auto,
        ]
        .into_iter()
        // any case, `-` or `_` between words (`type1_power`), as every other name
        .find(|k| {
            adacred_causal::suggest::name_key(k.name()) == adacred_causal::suggest::name_key(s)
        })
        .ok_or_else(|| {
            format!(
                "unknown plot kind `{s}`: allowed sample-complexity, type1-power, training, auto"
            )
        })
    }
}

/// What [`plot`] drew.
#[derive(Debug, Clone)]
pub struct PlotReport {
    /// The input file actually read (`metrics.jsonl` inside a run directory).
    pub input: PathBuf,
    /// The figures drawn, in order.
    pub kinds: Vec<PlotKind>,
    /// Every file written.
    pub files: Vec<PathBuf>,
    /// Sample-complexity curves, if drawn.
    pub sample_complexity: Option<Curves>,
    /// Type-I / power curves, if drawn.
    pub type1_power: Option<Type1Power>,
    /// Training curves, if drawn.
    pub training: Option<TrainingCurves>,
    /// Why an auto-selected figure was skipped, and similar.
    pub notes: Vec<String>,
}

/// Draws the figure(s) of `kind` from `input` into `dir` (created if missing), atomically.
///
/// `input` is a sweep results JSONL file (`adacred sweep`), a training metrics log
/// (`metrics.jsonl` of `adacred train`), or a run directory holding one.
///
/// # Errors
/// [`PlotError`] naming the file (and line) for unreadable, empty, malformed or mismatched
/// input (e.g. `training` asked of a sweep file); drawing or I/O errors otherwise.
pub fn plot(input: &Path, dir: &Path, kind: PlotKind) -> Result<PlotReport> {
    let file = if input.is_dir() {
        let f = input.join("metrics.jsonl");
        if !f.exists() {
            return Err(PlotError::BadInput {
                file: input.into(),
                reason: "a directory, but without a metrics.jsonl (not a run directory)".into(),
            }
            .into());
        }
        f
    } else {
        input.to_path_buf()
    };
    let lines = read_jsonl(&file)?;
    let Some(first) = lines.first() else {
        return Err(PlotError::BadInput {
            file,
            reason: "no records".into(),
        }
        .into());
    };
    let looks_training = is_training_line(&first.1);
    let looks_sweep = is_sweep_line(&first.1);
    if !looks_training && !looks_sweep {
        return Err(PlotError::BadLine {
            file,
            line: first.0,
            reason: "neither a sweep result (`params`, `result`) nor a training metrics record \
                     (`step`, `loss`)"
                .into(),
        }
        .into());
    }
    let mut notes = Vec::new();
    let mut rows = None;
    let kinds = match kind {
        PlotKind::Auto if looks_training => vec![PlotKind::Training],
        PlotKind::Auto => {
            let r = sweep_rows(&file, &lines)?;
            let counts = r.iter().all(|r| r.result.counts().is_ok());
            rows = Some(r);
            if !counts {
                notes.push(
                    "type1-power skipped: some lines lack the confusion counts result.tp/fp/fn/tn \
                     (results from before they were recorded; re-run the sweep)"
                        .into(),
                );
            }
            let mut k = vec![PlotKind::SampleComplexity];
            if counts {
                k.push(PlotKind::Type1Power);
            }
            k
        }
        k => {
            let wants_training = k == PlotKind::Training;
            if wants_training != looks_training {
                return Err(PlotError::BadInput {
                    file,
                    reason: format!(
                        "`--kind {k}` needs {}, but line {} is {}",
                        if wants_training {
                            "a training metrics log"
                        } else {
                            "sweep results"
                        },
                        first.0,
                        if looks_training {
                            "a training metrics record"
                        } else {
                            "a sweep result"
                        }
                    ),
                }
                .into());
            }
            vec![k]
        }
    };
    let rows = match rows {
        Some(r) => r,
        None if kinds.contains(&PlotKind::Training) => Vec::new(),
        None => sweep_rows(&file, &lines)?,
    };
    std::fs::create_dir_all(dir).map_err(ExperimentsError::io("creating", dir))?;
    let mut report = PlotReport {
        input: file.clone(),
        kinds: kinds.clone(),
        files: Vec::new(),
        sample_complexity: None,
        type1_power: None,
        training: None,
        notes,
    };
    for k in kinds {
        match k {
            PlotKind::SampleComplexity => {
                let curves = sample_complexity_rows(&rows);
                report.files.extend(write_figure(
                    &SampleComplexityFigure(&curves),
                    dir,
                    "sample_complexity",
                )?);
                report.files.push(write_json(
                    &dir.join("sample_complexity.json"),
                    &sample_complexity_table(&curves),
                )?);
                report.sample_complexity = Some(curves);
            }
            PlotKind::Type1Power => {
                let t = type1_power::type1_power_rows(&file, &rows)?;
                report
                    .files
                    .extend(write_figure(&type1_power::Figure(&t), dir, "type1_power")?);
                report
                    .files
                    .push(write_json(&dir.join("type1_power.json"), &t.to_json())?);
                report.type1_power = Some(t);
            }
            PlotKind::Training => {
                let t = training::training_lines(&file, &lines)?;
                report
                    .files
                    .extend(write_figure(&training::Figure(&t), dir, "training")?);
                report.training = Some(t);
            }
            PlotKind::Auto => {} // resolved into concrete kinds above
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{Value, json};

    /// A sweep line as `adacred sweep` writes it (the counts only where given).
    pub(crate) fn sweep_line(
        params: Value,
        method: &str,
        exact: bool,
        shd: u64,
        counts: Option<[u64; 4]>,
    ) -> Value {
        let mut result = json!({"method": method, "exact": exact, "shd": shd, "f1": 1.0,
            "precision": 1.0, "recall": 1.0, "g_min_exact": exact, "n_tests": 0,
            "n_transitions": params["n"].as_u64().unwrap_or(0)});
        if let Some([tp, fp, fn_, tn]) = counts {
            for (k, v) in [("tp", tp), ("fp", fp), ("fn", fn_), ("tn", tn)] {
                result[k] = v.into();
            }
        }
        json!({"index": 0, "key": "k", "params": params, "result": result})
    }

    #[test]
    fn curves_group_by_method_and_n() {
        let line = |n: u64, m: &str, exact: bool, shd: u64| {
            sweep_line(json!({"n": n}), m, exact, shd, None)
        };
        let lines = vec![
            line(2000, "a", false, 4),
            line(2000, "a", true, 0),
            line(500, "a", false, 6),
            line(2000, "b", true, 0),
        ];
        let c = sample_complexity(&lines).unwrap();
        assert_eq!(c.len(), 2);
        let a = &c["a"];
        assert_eq!(a.iter().map(|p| p.n).collect::<Vec<_>>(), vec![500, 2000]);
        assert_eq!((a[1].trials, a[1].exact, a[1].shd_mean), (2, 1, 2.0));
        let svg = sample_complexity_svg(&c).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("exact recovery"));
        let png = sample_complexity_png(&c).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(sample_complexity(&[json!({"params": {}})]).is_err());
        let no_n = sweep_line(json!({"d": 3}), "a", true, 0, None);
        let e = sample_complexity(&[no_n]).unwrap_err();
        assert!(
            e.to_string().contains("results line 1: no `params.n`"),
            "{e}"
        );
    }

    #[test]
    fn varying_parameters_split_the_curves() {
        let line = |alpha: f64, seed: u64| {
            let p = json!({"n": 100, "alpha": alpha, "seed": seed});
            sweep_line(p, "fullci/fisher-z", true, 0, None)
        };
        let c = sample_complexity(&[line(0.01, 0), line(0.05, 0), line(0.05, 1)]).unwrap();
        let keys: Vec<&String> = c.keys().collect();
        assert_eq!(
            keys,
            ["fullci/fisher-z alpha=0.01", "fullci/fisher-z alpha=0.05"]
        );
        assert_eq!(c["fullci/fisher-z alpha=0.05"][0].trials, 2); // seeds pooled
    }

    /// A sweep file as `adacred sweep` writes it: two methods, two sizes, three seeds, with
    /// confusion counts over 23 candidate edges (d = 3, m = 2) of which 7 are true.
    fn sweep_file(dir: &Path, counts: bool) -> PathBuf {
        let mut text = String::new();
        let mut index = 0;
        for method in ["fullci/fisher-z", "lasso/bic"] {
            for n in [500u64, 5000] {
                for seed in 0..3u64 {
                    let found = if n == 500 { 4 + seed } else { 7 };
                    let fp = u64::from(method == "lasso/bic" && seed == 0);
                    let learner = method.split('/').next().unwrap();
                    let params = json!({"n": n, "learner": learner, "seed": seed});
                    let c = counts.then_some([found, fp, 7 - found, 16 - fp]);
                    let mut line =
                        sweep_line(params, method, found == 7 && fp == 0, 7 - found + fp, c);
                    line["index"] = index.into();
                    line["key"] = format!("k{index}").into();
                    text.push_str(&serde_json::to_string(&line).unwrap());
                    text.push('\n');
                    index += 1;
                }
            }
        }
        let p = dir.join("results.jsonl");
        std::fs::write(&p, text).unwrap();
        p
    }

    fn metrics_file(dir: &Path) -> PathBuf {
        let mut text = String::new();
        for step in (10..=200).step_by(10) {
            let stage2 = step > 100;
            let keep = if stage2 {
                0.75 + 25.0 / step as f64
            } else {
                1.0
            };
            let r = adacred_model::MetricsRecord {
                step,
                stage: if stage2 { 2 } else { 1 },
                loss: 2.0 / step as f64 + if stage2 { 0.1 } else { 0.0 },
                action_loss: 2.0 / step as f64,
                eff_loss: if stage2 { 0.1 } else { 0.0 },
                reward_loss: 0.0,
                spatial_keep: keep,
                temporal_keep: keep,
                lr: 1e-3,
                grad_norm: 1.0,
                elapsed_s: step as f64 * 0.01,
            };
            text.push_str(&serde_json::to_string(&r).unwrap());
            text.push('\n');
        }
        let p = dir.join("metrics.jsonl");
        std::fs::write(&p, text).unwrap();
        p
    }

    /// The written SVG is a complete document with the labels, the PNG decodes at the figure
    /// size.
    fn check_files(dir: &Path, stem: &str, labels: &[&str]) {
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{stem}"
        );
        for l in labels {
            assert!(svg.contains(l), "{stem}.svg lacks {l:?}");
        }
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(png));
        let reader = decoder.read_info().unwrap();
        assert_eq!((reader.info().width, reader.info().height), FIGURE_SIZE);
    }

    #[test]
    fn auto_on_sweep_results_draws_sample_complexity_and_type1_power() {
        let dir = tempfile::tempdir().unwrap();
        let input = sweep_file(dir.path(), true);
        let out = dir.path().join("figs");
        let r = plot(&input, &out, PlotKind::Auto).unwrap();
        assert_eq!(r.kinds, [PlotKind::SampleComplexity, PlotKind::Type1Power]);
        assert_eq!(r.files.len(), 6);
        check_files(
            &out,
            "sample_complexity",
            &["exact recovery rate", "lasso/bic"],
        );
        check_files(
            &out,
            "type1_power",
            &[
                "type-I error",
                "power",
                "fullci/fisher-z",
                "lasso/bic",
                "α = 0.05",
            ],
        );
        let t = r.type1_power.unwrap();
        // n = 500, Fisher-z: found 4 + 5 + 6 of 3 × 7 true edges, no false edge among 3 × 16
        let (a, b) = (
            &t.type1["fullci/fisher-z"][0],
            &t.power["fullci/fisher-z"][0],
        );
        assert_eq!(
            (a.successes, a.trials, b.successes, b.trials),
            (0, 48, 15, 21)
        );
        assert!(a.band.0 == 0.0 && a.band.1 > 0.0 && a.band.1 < 0.1);
        // the Lasso's one false edge per size
        assert_eq!(t.type1["lasso/bic"][1].successes, 1);
        let json: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("type1_power.json")).unwrap())
                .unwrap();
        assert_eq!(json["power"]["fullci/fisher-z"][1]["rate"], json!(1.0));
        // without the counts, auto draws sample complexity only and says why
        let old = tempfile::tempdir().unwrap();
        let input = sweep_file(old.path(), false);
        let r = plot(&input, &old.path().join("f"), PlotKind::Auto).unwrap();
        assert_eq!(r.kinds, [PlotKind::SampleComplexity]);
        assert!(r.notes[0].contains("type1-power skipped"));
        // asking for it explicitly is an error naming the file, line and field
        let e = plot(&input, &old.path().join("f"), PlotKind::Type1Power).unwrap_err();
        let ExperimentsError::Plot(pe) = &e else {
            panic!("untyped error {e}")
        };
        assert!(matches!(pe, PlotError::BadLine { line: 1, .. }), "{pe}");
        assert!(
            pe.to_string()
                .contains("results.jsonl line 1: no `result.tp`"),
            "{pe}"
        );
    }

    #[test]
    fn training_curves_from_a_log_or_its_run_directory() {
        let dir = tempfile::tempdir().unwrap();
        metrics_file(dir.path());
        let out = dir.path().join("figs");
        // the run directory is enough
        let r = plot(dir.path(), &out, PlotKind::Auto).unwrap();
        assert_eq!(r.kinds, [PlotKind::Training]);
        check_files(
            &out,
            "training",
            &[
                "training loss",
                "action loss",
                "L_eff",
                "spatial keep",
                "stage 2",
            ],
        );
        let c = r.training.unwrap();
        assert_eq!((c.steps.len(), c.stage2_start), (20, Some(110)));
        // a sweep kind asked of a metrics log is refused, naming the file
        let e = plot(dir.path(), &out, PlotKind::SampleComplexity).unwrap_err();
        let msg = match &e {
            ExperimentsError::Plot(pe) => pe.to_string(),
            other => panic!("untyped error {other}"),
        };
        assert!(
            msg.contains("metrics.jsonl") && msg.contains("sweep results"),
            "{msg}"
        );
    }

    #[test]
    fn bad_input_is_a_typed_error_naming_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("figs");
        let write = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let good = r#"{"step":1,"stage":1,"loss":1.0,"action_loss":1.0,"eff_loss":0.0,"spatial_keep":1.0,"temporal_keep":1.0,"lr":0.001,"grad_norm":1.0,"elapsed_s":0.1}"#;
        let cases = [
            // not JSON in the middle
            (
                write("a.jsonl", &format!("{good}\nnot json\n{good}\n")),
                "a.jsonl line 2",
            ),
            // steps out of order
            (
                write(
                    "b.jsonl",
                    &format!("{good}\n{}\n", good.replace("\"step\":1", "\"step\":0")),
                ),
                "b.jsonl line 2",
            ),
            // a record with a field missing
            (
                write(
                    "c.jsonl",
                    &format!("{good}\n{}\n", good.replace(",\"lr\":0.001", "")),
                ),
                "c.jsonl line 2",
            ),
            // neither format
            (write("d.jsonl", "{\"x\": 1}\n"), "d.jsonl line 1"),
            // empty
            (write("e.jsonl", "\n"), "e.jsonl: no records"),
        ];
        for (path, needle) in cases {
            let e = plot(&path, &out, PlotKind::Auto).unwrap_err();
            let ExperimentsError::Plot(pe) = &e else {
                panic!("untyped error {e}")
            };
            assert!(pe.to_string().contains(needle), "{pe} lacks {needle:?}");
        }
        // a missing file and a directory without a log
        let e = plot(&dir.path().join("none.jsonl"), &out, PlotKind::Auto).unwrap_err();
        assert!(matches!(e, ExperimentsError::Plot(PlotError::Io { .. })));
        let empty = tempfile::tempdir().unwrap();
        let e = plot(empty.path(), &out, PlotKind::Auto).unwrap_err();
        assert!(e.to_string().contains("without a metrics.jsonl"), "{e}");
        // a torn last line (interrupted sweep) is skipped, not an error
        let torn = write("t.jsonl", &format!("{good}\n{{\"step\":2,\"sta"));
        assert_eq!(read_jsonl(&torn).unwrap().len(), 1);
        assert_eq!("type1-power".parse::<PlotKind>(), Ok(PlotKind::Type1Power));
        assert!(
            "heatmap"
                .parse::<PlotKind>()
                .unwrap_err()
                .contains("allowed")
        );
    }
}
