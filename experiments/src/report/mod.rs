//! The report directory of `adacred verify` (default `./adacred-report/`): `report.json`
//! (everything, machine-readable), `report.md` (the checks, findings, figures and every
//! stage's text) and SVG figures ([`figures`]). Every file is written atomically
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

fn write(dir: &Path, name: &str, bytes: &[u8], written: &mut Vec<String>) -> Result<()> {
    crate::atomic_write(&dir.join(name), bytes)?;
    written.push(name.to_string());
    Ok(())
}

/// Writes the report directory `dir` (created if missing): the figures, `report.md`, then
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
    for (method, masks) in &art.recovered {
        let svg = figures::mask_heatmap_svg(method, art.truth.as_ref(), masks)?;
        write(
            dir,
            &format!("masks_{method}.svg"),
            svg.as_bytes(),
            &mut figs,
        )?;
    }
    if let Some(p) = &art.fullci_p_values {
        let svg = figures::p_value_heatmap_svg(p, art.truth.as_ref(), art.fullci_alpha)?;
        write(dir, "fullci_pvalues.svg", svg.as_bytes(), &mut figs)?;
    }
    if !art.credit.is_empty() {
        let svg = figures::credit_bars_svg(&art.credit, art.d, art.g_min.as_deref())?;
        write(dir, "credit.svg", svg.as_bytes(), &mut figs)?;
    }
    if let Some(e1) = &art.e1 {
        write(
            dir,
            "e1_witness.svg",
            figures::witness_svg(e1)?.as_bytes(),
            &mut figs,
        )?;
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
    let md = markdown::render(report, &figs);
    crate::atomic_write(&dir.join("report.md"), md.as_bytes())?;
    let json = report_json(report, &figs)?;
    crate::atomic_write(&dir.join("report.json"), json.as_bytes())?;
    Ok(names)
}
