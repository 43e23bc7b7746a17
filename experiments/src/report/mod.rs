//! The report directory of `adacred verify` (default `./adacred-report/`): `report.json`
//! (everything, machine-readable), `report.md` (the checks, findings, figures and every
//! stage's text) and the figures ([`figures`]), each as SVG and, next to it, PNG (same stem;
//! a figure over [`crate::plot::render::MAX_PNG_PIXELS`] pixels is SVG only, said in
//! `report.md`). Every file is written atomically
//! ([`crate::atomic_write`]).
//!
//! `report.json` sections, in order: `schema`, `input` (source, seed, generator config),
//! `truth`, `dataset`, `fullci`, `lasso`, `world_model`, `credit`, `errata`, `checks`,
//! `findings`, `summary`, `figures`, `timings`. Everything except `timings` is a function of
//! the input alone: the same seed gives byte-identical files once `timings` is removed.

pub mod figures;
mod markdown;

use std::path::Path;
use std::time::Instant;

use crate::error::{ExperimentsError, Result};
use serde::Serialize;
use serde_json::{Value, json};

use crate::verify::{Check, Finding, REPORT_SCHEMA, Report, Verdict};

/// Section keys of `report.json`, in file order.
pub const REPORT_SECTIONS: &[&str] = &[
    "schema",
    "input",
    "truth",
    "dataset",
    "fullci",
    "lasso",
    "world_model",
    "credit",
    "errata",
    "checks",
    "findings",
    "summary",
    "figures",
    "timings",
];

#[derive(Serialize)]
struct ReportFile<'a> {
    schema: &'static str,
    input: &'a Value,
    truth: &'a Value,
    dataset: &'a Value,
    fullci: &'a Value,
    lasso: &'a Value,
    world_model: &'a Value,
    credit: &'a Value,
    errata: &'a Value,
    checks: &'a [Check],
    findings: &'a [Finding],
    summary: Value,
    figures: &'a [String],
    timings: Value,
}

/// `{passed, failed, skipped, checks, exit_code}` of a report.
pub fn summary(report: &Report) -> Value {
    let failed = report.failed();
    json!({
        "checks": report.checks.len(),
        "passed": report.count(Verdict::Pass),
        "failed": failed,
        "skipped": report.count(Verdict::Skipped),
        "not_computable": report.not_computable(),
        "findings": report.findings.len(),
        "exit_code": report.exit_code(),
    })
}

/// `{stages: [{stage, seconds}], total_seconds}`.
pub fn timings(report: &Report) -> Value {
    let stages: Vec<Value> = report
        .timings
        .iter()
        .map(|(k, s)| json!({"stage": k, "seconds": s}))
        .collect();
    let total: f64 = report.timings.iter().map(|(_, s)| s).sum();
    json!({"stages": stages, "total_seconds": total})
}

/// The `report.json` text of `report` with `figures` listed.
///
/// # Errors
/// Serialization errors (none for finite data; non-finite numbers become `null`).
pub fn report_json(report: &Report, figures: &[String]) -> Result<String> {
    let file = ReportFile {
        schema: REPORT_SCHEMA,
        input: &report.input,
        truth: report.section("truth"),
        dataset: report.section("dataset"),
        fullci: report.section("fullci"),
        lasso: report.section("lasso"),
        world_model: report.section("world_model"),
        credit: report.section("credit"),
        errata: report.section("errata"),
        checks: &report.checks,
        findings: &report.findings,
        summary: summary(report),
        figures,
        timings: timings(report),
    };
    Ok(serde_json::to_string_pretty(&file)? + "\n")
}

/// A report figure written as SVG and PNG ([`crate::plot::render::write_figure_capped`]); an
/// object-safe face of the generic [`crate::plot::render::Figure`].
trait ReportFigure {
    fn write(&self, dir: &Path, stem: &str) -> Result<crate::plot::render::Written>;
}

impl<F: crate::plot::render::Figure> ReportFigure for F {
    fn write(&self, dir: &Path, stem: &str) -> Result<crate::plot::render::Written> {
        crate::plot::render::write_figure_capped(self, dir, stem)
    }
}

fn write(dir: &Path, name: &str, bytes: &[u8], written: &mut Vec<String>) -> Result<()> {
    crate::atomic_write(&dir.join(name), bytes)?;
    written.push(name.to_string());
    Ok(())
}

/// Writes the report directory `dir` (created if missing): the figures (`NAME.svg` and
/// `NAME.png` each, listed in that order), `report.md`, then
/// `report.json`; the time the figures take is appended to `report.timings` as `figures` (so
/// `report.json` holds it too). Returns the files written, relative to `dir`.
///
/// # Errors
/// I/O errors naming the path; drawing errors.
pub fn write_report(report: &mut Report, dir: &Path) -> Result<Vec<String>> {
    let start = Instant::now();
    std::fs::create_dir_all(dir).map_err(ExperimentsError::io("creating", dir))?;
    // temporary files a killed earlier run left here
    adacred_synthetic::io::remove_stale_temps(dir)?;
    let art = &report.artifacts;
    let mut figs = Vec::new();
    let mut notes = Vec::new();
    let mut figure = |fig: &dyn ReportFigure, stem: &str| -> Result<()> {
        let w = fig.write(dir, stem)?;
        figs.push(format!("{stem}.svg"));
        match w.png {
            Ok(_) => figs.push(format!("{stem}.png")),
            Err(why) => notes.push((format!("{stem}.svg"), why)),
        }
        Ok(())
    };
    for (method, masks) in &art.recovered {
        let mut fig = figures::MaskHeatmap::new(method, art.truth.as_ref(), masks)?;
        if let Some(n) = &art.names {
            fig = fig.with_names(n)?;
        }
        figure(&fig, &format!("masks_{method}"))?;
    }
    if let Some(p) = &art.fullci_p_values {
        let mut fig = figures::PValueHeatmap::new(p, art.truth.as_ref(), art.fullci_alpha)?;
        if let Some(n) = &art.names {
            fig = fig.with_names(n)?;
        }
        figure(&fig, "fullci_pvalues")?;
    }
    if !art.credit.is_empty() {
        let mut fig = figures::CreditBars::new(&art.credit, art.d, art.g_min.as_deref())?;
        if let Some(n) = &art.names {
            fig = fig.with_latent_names(n)?;
        }
        figure(&fig, "credit")?;
    }
    if let Some(e1) = &art.e1 {
        figure(&figures::Witness(e1), "e1_witness")?;
        write(
            dir,
            "e1_witness.dot",
            figures::witness_dot(e1).as_bytes(),
            &mut figs,
        )?;
    }
    let mut names = figs.clone();
    names.push("report.md".into());
    names.push("report.json".into());
    report
        .timings
        .push(("figures".into(), start.elapsed().as_secs_f64()));
    let md = markdown::render(report, &figs, &notes);
    crate::atomic_write(&dir.join("report.md"), md.as_bytes())?;
    let json = report_json(report, &figs)?;
    crate::atomic_write(&dir.join("report.json"), json.as_bytes())?;
    Ok(names)
}
