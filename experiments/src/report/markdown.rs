//! `report.md`: the human-readable verify report (checks, findings, figures, stage texts,
//! timings).

use crate::verify::{MODEL_STAGE, Report, STAGES, Verdict};

fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

fn figure_caption(name: &str) -> String {
    match name {
        "fullci_pvalues.svg" => "FullCI: −log10 p-value of every test (true edges outlined)".into(),
        "credit.svg" => "credit routes per latent (g^min shaded)".into(),
        "e1_witness.svg" => "E1 witness on the unrolled DBN".into(),
        "e1_witness.dot" => "E1 witness as Graphviz DOT".into(),
        n => match n
            .strip_prefix("masks_")
            .and_then(|m| m.strip_suffix(".svg"))
        {
            Some(m) => format!("masks, {m}: true vs recovered per block"),
            None => n.into(),
        },
    }
}

/// Renders `report.md` (figure links relative to the report directory; each SVG shown, its PNG
/// twin linked below it; `notes` say why an SVG has no PNG).
pub(super) fn render(report: &Report, figures: &[String], notes: &[(String, String)]) -> String {
    let mut s = String::from("# adacred verify report\n\n");
    let description = report.input["description"].as_str().unwrap_or("?");
    let failed = report.failed();
    let skipped = report.count(Verdict::Skipped);
    s.push_str(&format!(
        "Input: {description}.\n\n**{} of {} checks hold**{}{} — exit code {}.\n\n",
        report.count(Verdict::Pass),
        report.checks.len() - skipped,
        if skipped > 0 {
            format!(", {skipped} skipped (no truth)")
        } else {
            String::new()
        },
        match (failed, report.not_computable()) {
            (0, 0) => String::new(),
            (f, 0) => format!(", **{f} failed**"),
            (0, nc) => format!(", **{nc} not computable on this data**"),
            (f, nc) => format!(", **{f} failed**, **{nc} not computable on this data**"),
        },
        report.exit_code()
    ));
    s.push_str("## Checks\n\n| | claim | the number behind it |\n|---|---|---|\n");
    for c in &report.checks {
        s.push_str(&format!(
            "| {} | {} | {} |\n",
            c.verdict.mark(),
            cell(&c.claim),
            cell(&c.detail)
        ));
    }
    if !report.findings.is_empty() {
        s.push_str(
            "\n## Findings (measured and reported; they never fail the run)\n\n| | finding | numbers |\n|---|---|---|\n",
        );
        for f in &report.findings {
            let mark = match f.holds {
                Some(true) => "✓",
                Some(false) => "✗",
                None => "–",
            };
            s.push_str(&format!(
                "| {mark} | {} | {} |\n",
                cell(&f.claim),
                cell(&f.detail)
            ));
        }
    }
    if !figures.is_empty() {
        s.push_str("\n## Figures\n\n");
        for f in figures {
            if let Some(stem) = f.strip_suffix(".png")
                && figures.contains(&format!("{stem}.svg"))
            {
                // linked under its SVG
                continue;
            }
            let caption = figure_caption(f);
            if let Some(stem) = f.strip_suffix(".svg") {
                s.push_str(&format!("### {caption}\n\n![{caption}]({f})\n\n"));
                let png = format!("{stem}.png");
                if figures.contains(&png) {
                    s.push_str(&format!("PNG: [{png}]({png})\n\n"));
                } else if let Some((_, why)) = notes.iter().find(|(n, _)| n == f) {
                    s.push_str(&format!("({why})\n\n"));
                }
            } else {
                s.push_str(&format!("- [{caption}]({f})\n\n"));
            }
        }
    }
    s.push_str("## Stages\n");
    let stages = STAGES.iter().chain(std::iter::once(&MODEL_STAGE));
    for (key, title) in stages.filter(|(k, _)| report.text.iter().any(|(t, _)| t == k)) {
        let secs = report
            .timings
            .iter()
            .find(|(k, _)| k == key)
            .map_or(0.0, |(_, t)| *t);
        let text = report
            .text
            .iter()
            .find(|(k, _)| k == key)
            .map_or("", |(_, t)| t.as_str());
        s.push_str(&format!(
            "\n### {title} ({secs:.3} s)\n\n```text\n{}```\n",
            text
        ));
    }
    s.push_str("\n## Timings (wall clock, this run)\n\n| stage | seconds |\n|---|---|\n");
    for (k, t) in &report.timings {
        s.push_str(&format!("| {k} | {t:.3} |\n"));
    }
    let total: f64 = report.timings.iter().map(|(_, t)| t).sum();
    s.push_str(&format!("| total | {total:.3} |\n\n"));
    s.push_str("Machine-readable: [`report.json`](report.json).\n");
    s
}
