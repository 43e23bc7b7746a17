//! `adacred verify`, the library side: a fixed sequence of stages on one dataset, each printing a
//! section, recording its data for `report.json` and ending in checks (✓ / ✗ / skipped, each
//! with the number behind it) and findings (measured, reported, never failing the run).
//!
//! Stages ([`STAGES`]): the true structure and corrected Theorem 1 on the unrolled DBN → the
//! dataset → FullCI recovery (corrected Theorem 2) → Lasso masks (stability selection) → masked
//! world-model masks (reduced budget, [`world_model_config`]) → both credit routes → the errata
//! summary. The CLI (`src/cli/verify.rs`) builds the [`Input`], calls [`verify`] and writes the
//! report directory with [`crate::report::write_report`].
//!
//! A check that needs the truth (masks.json) is [`Verdict::Skipped`] when the dataset has none;
//! skipped checks do not fail the run. A stage that cannot be computed on the data (too few
//! episodes for a clustered covariance, a singular design, …) does not abort the run: its checks
//! are [`Verdict::NotComputable`] with the reason and what would fix it, the other stages go
//! on and the report is written; a not-computable check is not a passed one, so the run exits
//! with code 1 ([`Report::exit_code`]).

mod input;
mod model_stage;
mod stages;

pub use input::{Input, Source, read_config};
pub use model_stage::{
    VERIFY_CREDIT_STEPS, VERIFY_MODEL_DATA_SEED, VERIFY_MODEL_EPISODES, credit_run_dir,
    model_credit_run_config, model_dataset_config, model_run_config, verify_model_dataset_config,
};
pub use stages::world_model_config;

use std::io::Write;
use std::time::Instant;

use crate::error::{ExperimentsError, Result};
use adacred_causal::Masks;
use adacred_causal::recover::EdgeMatrix;
use serde::Serialize;
use serde_json::Value;

use crate::errata::Erratum;

/// Version tag of the `report.json` layout.
pub const REPORT_SCHEMA: &str = "adacred-verify/1";

/// The outcome of one check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The claim holds.
    Pass,
    /// The claim fails (the run exits with code 1).
    Fail,
    /// The claim could not be checked (no truth); does not fail the run.
    Skipped,
    /// The stage behind the claim could not be computed on this data (the detail says why and
    /// what would fix it); the claim is not established, so the run exits with code 1.
    NotComputable,
}

impl Verdict {
    /// `✓`, `✗` or `–`.
    pub fn mark(self) -> &'static str {
        match self {
            Verdict::Pass => "✓",
            Verdict::Fail => "✗",
            Verdict::Skipped => "–",
            Verdict::NotComputable => "⊘",
        }
    }

    fn from_bool(ok: bool) -> Self {
        if ok { Verdict::Pass } else { Verdict::Fail }
    }
}

/// A verdict on one claim: what is claimed, the outcome, and the number(s) behind it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// Stable identifier (`theorem1`, `fullci_exact`, `errata_E1`, …).
    pub id: String,
    /// Key of the stage that made it.
    pub stage: &'static str,
    /// What is claimed.
    pub claim: String,
    /// The outcome.
    pub verdict: Verdict,
    /// The number(s) behind the verdict (or why it was skipped).
    pub detail: String,
}

impl Check {
    fn new(
        id: impl Into<String>,
        stage: &'static str,
        claim: impl Into<String>,
        passed: bool,
        detail: impl Into<String>,
    ) -> Self {
        Check {
            id: id.into(),
            stage,
            claim: claim.into(),
            verdict: Verdict::from_bool(passed),
            detail: detail.into(),
        }
    }

    fn skipped(id: impl Into<String>, stage: &'static str, claim: impl Into<String>) -> Self {
        Check {
            id: id.into(),
            stage,
            claim: claim.into(),
            verdict: Verdict::Skipped,
            detail: "skipped: the dataset has no masks.json (no truth)".into(),
        }
    }

    /// `✓ claim  (detail)`.
    pub fn line(&self) -> String {
        format!("{} {}  ({})", self.verdict.mark(), self.claim, self.detail)
    }
}

/// A measured claim that is reported but never fails the run (e.g. a learner that is not exact
/// on every seed of the default).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// Stable identifier.
    pub id: String,
    /// Key of the stage that made it.
    pub stage: &'static str,
    /// What was measured.
    pub claim: String,
    /// Whether it held (`None` without a truth to compare with).
    pub holds: Option<bool>,
    /// The numbers.
    pub detail: String,
}

impl Finding {
    /// `✓ claim — finding, not a check  (detail)`.
    pub fn line(&self) -> String {
        let mark = match self.holds {
            Some(true) => "✓",
            Some(false) => "✗",
            None => "–",
        };
        format!(
            "{mark} {} — finding, not a check  ({})",
            self.claim, self.detail
        )
    }
}

/// One credit route's result, per latent, for the credit figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CreditRoute {
    /// Route name (`structural (Lasso)`, `direct (multi-horizon)`, …).
    pub name: String,
    /// Whether it is a check (true) or a finding (false).
    pub checked: bool,
    /// The credit mask: selected latents.
    pub latents: Vec<usize>,
    /// A score per latent in [0, 1] where the route has one (selection probability,
    /// 1 − smallest adjusted p-value, …); `None` for pure selections.
    pub scores: Option<Vec<f64>>,
    /// What the score is.
    pub score_kind: String,
    /// The route's decision threshold on its score (`None` for pure selections).
    pub threshold: Option<ScoreThreshold>,
}

/// A credit route's decision threshold: latents whose score is at least `value` are selected
/// (drawn as a labelled line in `credit.svg`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScoreThreshold {
    /// The score at and above which a latent is selected, in [0, 1].
    pub value: f64,
    /// The decision rule it stands for, in words (`Holm-adjusted p ≤ 0.01`).
    pub rule: String,
}

/// A set of latents as text: `{g0, g2}` (`{}` when empty), the one notation of g^min and of
/// every credit mask in `verify`'s text, report and figures (as `adacred truth` prints them).
///
/// ```
/// assert_eq!(adacred_experiments::verify::latent_set(&[0, 2]), "{g0, g2}");
/// assert_eq!(adacred_experiments::verify::latent_set(&[]), "{}");
/// ```
pub fn latent_set(latents: &[usize]) -> String {
    let names: Vec<String> = latents.iter().map(|i| format!("g{i}")).collect();
    format!("{{{}}}", names.join(", "))
}

/// Typed results the figures are drawn from (the same numbers are in [`Report::sections`]).
#[derive(Debug, Clone, Default)]
pub struct Artifacts {
    /// Latents d.
    pub d: usize,
    /// Action dimensions m.
    pub m: usize,
    /// The true masks, if known.
    pub truth: Option<Masks>,
    /// The true g^min, if known.
    pub g_min: Option<Vec<usize>>,
    /// Recovered masks per method (`fullci`, `lasso`, `world_model`), in stage order.
    pub recovered: Vec<(String, Masks)>,
    /// FullCI raw p-values (rows = targets g_0..g_{d-1}, r; columns = L_{t-1}).
    pub fullci_p_values: Option<EdgeMatrix>,
    /// FullCI decision level α.
    pub fullci_alpha: f64,
    /// Every credit route.
    pub credit: Vec<CreditRoute>,
    /// The E1 witness (reward feedback), if its demonstration holds.
    pub e1: Option<Erratum>,
    /// The dataset's own variable names (read through a schema) for the figures; `None`:
    /// canonical.
    pub names: Option<adacred_causal::VarNames>,
}

/// Stage keys and titles, in order.
pub const STAGES: &[(&str, &str)] = &[
    ("truth", "true structure and corrected Theorem 1"),
    ("dataset", "dataset"),
    ("fullci", "structure recovery (FullCI, corrected Theorem 2)"),
    ("lasso", "Lasso masks (paper J_reg, stability selection)"),
    (
        "world_model",
        "masked world-model masks (paper J_reg, nonlinear, reduced budget)",
    ),
    ("credit", "credit routes (Theorem 1)"),
    ("errata", "errata E1–E6 (live counterexamples)"),
];

/// The optional stage of `verify --with-model` (inserted before the errata).
pub const MODEL_STAGE: (&str, &str) = (
    "model",
    "AdaCred transformer: short training, rollouts, credit vs g^min (--with-model)",
);

/// Options of [`verify_with`].
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Run [`MODEL_STAGE`], writing the trained run to this directory.
    pub model_dir: Option<std::path::PathBuf>,
    /// The model stage's run config (`None`: [`model_run_config`] with the input's seed).
    pub model_run: Option<adacred_model::RunConfig>,
    /// The model stage's credit-preset run config (`None`: [`model_credit_run_config`] with the
    /// input's seed).
    pub credit_run: Option<adacred_model::RunConfig>,
}

/// Everything a verify run found.
#[derive(Debug, Clone)]
pub struct Report {
    /// What it ran on.
    pub input: Value,
    /// Each stage's data for `report.json`, keyed as in [`STAGES`].
    pub sections: Vec<(&'static str, Value)>,
    /// Every check, in stage order.
    pub checks: Vec<Check>,
    /// Every finding, in stage order.
    pub findings: Vec<Finding>,
    /// Wall time per stage in seconds (`input` = generating or loading; `figures` = drawing
    /// and writing the figures, added by [`crate::report::write_report`]).
    pub timings: Vec<(String, f64)>,
    /// Typed data of the figures.
    pub artifacts: Artifacts,
    /// The printed text of every stage, by key.
    pub text: Vec<(&'static str, String)>,
}

impl Report {
    /// Number of failed checks.
    pub fn failed(&self) -> usize {
        self.count(Verdict::Fail)
    }

    /// Number of checks whose stage could not be computed on the data.
    pub fn not_computable(&self) -> usize {
        self.count(Verdict::NotComputable)
    }

    /// The exit code of the run: 0 when every check holds (skipped checks do not count), 1 when
    /// a check fails or could not be computed on the data.
    pub fn exit_code(&self) -> u8 {
        u8::from(self.failed() > 0 || self.not_computable() > 0)
    }

    /// Number of checks with `verdict`.
    pub fn count(&self, verdict: Verdict) -> usize {
        self.checks.iter().filter(|c| c.verdict == verdict).count()
    }

    /// The section of `key` (`Value::Null` if absent).
    pub fn section(&self, key: &str) -> &Value {
        self.sections
            .iter()
            .find(|(k, _)| *k == key)
            .map_or(&Value::Null, |(_, v)| v)
    }

    /// The verdict lines as printed at the end of the run.
    pub fn verdict_text(&self) -> String {
        let mut s = String::new();
        for c in &self.checks {
            s.push_str(&c.line());
            s.push('\n');
        }
        let skipped = self.count(Verdict::Skipped);
        let nc = self.not_computable();
        let mut notes = Vec::new();
        if skipped > 0 {
            notes.push(format!("{skipped} skipped: no truth"));
        }
        if nc > 0 {
            notes.push(format!("{nc} not computable on this data"));
        }
        s.push_str(&format!(
            "{} of {} checks hold{}\n",
            self.count(Verdict::Pass),
            self.checks.len() - skipped,
            if notes.is_empty() {
                String::new()
            } else {
                format!(" ({})", notes.join("; "))
            }
        ));
        s
    }

    /// The findings lines.
    pub fn findings_text(&self) -> String {
        self.findings.iter().map(|f| f.line() + "\n").collect()
    }
}

/// Runs every stage on `input`, printing each section to `out` as it finishes.
/// `input_seconds` is the time it took to build the input (recorded as the `input` timing).
///
/// # Errors
/// Write errors and errors building the lagged view. A failing *claim* is a [`Verdict::Fail`],
/// and a stage the library cannot compute on the data (numerical failure, too little data) is
/// [`Verdict::NotComputable`], not an error.
pub fn verify(input: &Input, input_seconds: f64, out: &mut dyn Write) -> Result<Report> {
    verify_with(input, &Options::default(), input_seconds, out)
}

/// [`verify`] with [`Options`] (`--with-model`).
///
/// # Errors
/// As [`verify`]; training, rollout and I/O errors of the model stage.
pub fn verify_with(
    input: &Input,
    opts: &Options,
    input_seconds: f64,
    out: &mut dyn Write,
) -> Result<Report> {
    let lagged = input.dataset.lagged()?;
    let mut state = stages::State::new(input, lagged)?;
    let mut report = Report {
        input: serde_json::json!({
            "source": input.source,
            "description": input.describe(),
            "seed": input.seed,
            "config": input.config,
            "var_names": input.dataset.var_names().all(),
        }),
        sections: Vec::new(),
        checks: Vec::new(),
        findings: Vec::new(),
        timings: vec![("input".into(), input_seconds)],
        artifacts: Artifacts {
            d: input.dataset.d(),
            m: input.dataset.m(),
            truth: input.masks.clone(),
            g_min: input.masks.as_ref().map(adacred_causal::g_min),
            names: Some(input.dataset.var_names())
                .filter(|n| !n.is_canonical())
                .cloned(),
            ..Artifacts::default()
        },
        text: Vec::new(),
    };
    writeln!(out, "adacred verify: {}", input.describe())?;
    let mut stages: Vec<(&str, &str)> = STAGES.to_vec();
    if opts.model_dir.is_some() {
        let at = stages.len() - 1; // before the errata
        stages.insert(at, MODEL_STAGE);
    }
    for (key, title) in stages {
        writeln!(out, "\n== {title} ==")?;
        let start = Instant::now();
        let mut text = Vec::new();
        let stage_out = match (key, &opts.model_dir) {
            ("model", Some(dir)) => {
                let rc = opts
                    .model_run
                    .clone()
                    .unwrap_or_else(|| model_run_config(input.seed));
                let crc = opts
                    .credit_run
                    .clone()
                    .unwrap_or_else(|| model_credit_run_config(input.seed));
                model_stage::model_stage(input.config.as_ref(), &rc, &crc, dir, &mut text)
            }
            _ => state.run(key, &mut text, &mut report.artifacts),
        };
        let stage_out = match stage_out {
            Ok(o) => o,
            Err(e) if !is_output_error(&e) => {
                let reason = not_computable_reason(&e, &input.dataset);
                writeln!(text, "⊘ not computable on this data: {reason}")?;
                not_computable(key, title, reason)
            }
            Err(e) => return Err(e),
        };
        report
            .timings
            .push(((*key).to_string(), start.elapsed().as_secs_f64()));
        out.write_all(&text)?;
        report.text.push((key, String::from_utf8(text)?));
        report.sections.push((key, stage_out.data));
        report.checks.extend(stage_out.checks);
        report.findings.extend(stage_out.findings);
    }
    if !report.findings.is_empty() {
        writeln!(out, "\n== findings (reported, never failing the run) ==")?;
        write!(out, "{}", report.findings_text())?;
    }
    writeln!(out, "\n== verdicts ==")?;
    write!(out, "{}", report.verdict_text())?;
    Ok(report)
}

/// Errors that end the run (the output or a file cannot be written) rather than mark a stage
/// not computable.
fn is_output_error(e: &ExperimentsError) -> bool {
    matches!(
        e,
        ExperimentsError::Output(_) | ExperimentsError::Io { .. } | ExperimentsError::Utf8(_)
    )
}

/// The reason a stage could not be computed, with what would fix it when the data are the
/// cause (a numerical failure or a data requirement of the library).
fn not_computable_reason(e: &ExperimentsError, ds: &adacred_synthetic::Dataset) -> String {
    use adacred_causal::CausalError;
    let s = ds.summary();
    let data_cause = matches!(
        e,
        ExperimentsError::Causal(
            CausalError::Numerical(_) | CausalError::Data(_) | CausalError::InvalidParam { .. }
        ) | ExperimentsError::Model(_)
    );
    if data_cause {
        format!(
            "{}; the data ({} episodes, {} transitions) are too few for it: more episodes \
             (e.g. `adacred generate --episodes 200`) or longer ones would fix it",
            e.chain(),
            s.n_episodes,
            s.n_transitions
        )
    } else {
        e.chain()
    }
}

/// The [`stages::StageOut`] of a stage that could not be computed: its checks (one
/// `<stage>_computable` check for stages that have none of their own) marked
/// [`Verdict::NotComputable`].
fn not_computable(key: &'static str, title: &str, reason: String) -> stages::StageOut {
    let own: &[(&str, &str)] = match key {
        "truth" => &[(
            "theorem1",
            "Theorem 1 (corrected): S_t keeps exactly g^min on the true DBN",
        )],
        "fullci" => &[
            ("fullci_exact", "FullCI recovers every mask block exactly"),
            (
                "fullci_g_min",
                "g^min of the recovered masks equals the true g^min",
            ),
        ],
        "credit" => &[
            (
                "credit_structural_lasso",
                "credit mask (structural route, confirmed Lasso masks) = g^min",
            ),
            (
                "credit_direct",
                "credit mask (direct route, multi-horizon) = g^min",
            ),
        ],
        _ => &[],
    };
    let generic = [(
        format!("{key}_computable"),
        format!("the stage \"{title}\" can be computed on this data"),
    )];
    let checks: Vec<Check> = if own.is_empty() {
        generic
            .into_iter()
            .map(|(id, claim)| Check {
                id,
                stage: key,
                claim,
                verdict: Verdict::NotComputable,
                detail: format!("not computable: {reason}"),
            })
            .collect()
    } else {
        own.iter()
            .map(|(id, claim)| Check {
                id: (*id).into(),
                stage: key,
                claim: (*claim).into(),
                verdict: Verdict::NotComputable,
                detail: format!("not computable: {reason}"),
            })
            .collect()
    };
    stages::StageOut {
        data: serde_json::json!({"not_computable": reason}),
        checks,
        findings: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_print_the_truth_and_the_summary_and_record_every_stage() {
        let input = Input::default_with_seed(0).unwrap();
        let mut out = Vec::new();
        let report = verify(&input, 0.0, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let gmin = adacred_causal::g_min(input.masks.as_ref().unwrap());
        let listed: Vec<String> = gmin.iter().map(|i| format!("g{i}")).collect();
        assert!(text.contains(&format!("g^min       = {{{}}}", listed.join(", "))));
        assert!(text.contains("200 episodes, 20200 rows, 20000 transitions"));
        assert!(text.contains("lagged view: 20000 transitions × 24 columns"));
        // one section, one text and one timing per stage, in order
        let keys: Vec<&str> = report.sections.iter().map(|(k, _)| *k).collect();
        let stages: Vec<&str> = STAGES.iter().map(|(k, _)| *k).collect();
        assert_eq!(keys, stages);
        assert_eq!(report.text.len(), STAGES.len());
        assert_eq!(report.timings.len(), STAGES.len() + 1);
        // every check's line is in the printed verdicts
        for c in &report.checks {
            assert!(text.contains(&c.line()), "{}", c.line());
        }
        assert_eq!(report.section("truth")["g_min"], serde_json::json!(gmin));
        assert_eq!(report.artifacts.recovered.len(), 3);
        assert!(report.artifacts.e1.is_some());
    }

    #[test]
    fn with_model_adds_the_model_stage_before_the_errata() {
        // a 10 + 10 step run: the stage's plumbing, not the credit quality (docs/EXPERIMENTS.md)
        let input = Input::default_with_seed(0).unwrap();
        let dir = std::env::temp_dir().join(format!("adacred-verify-model-{}", std::process::id()));
        let mut rc = model_run_config(0);
        rc.train.stage1_steps = 10;
        rc.train.stage2_steps = 10;
        rc.train.warmup_steps = 2;
        rc.train.log_every = 5;
        let mut crc = model_credit_run_config(0);
        crc.train.stage1_steps = 10;
        crc.train.stage2_steps = 10;
        crc.train.warmup_steps = 2;
        crc.train.log_every = 5;
        let opts = Options {
            model_dir: Some(dir.clone()),
            model_run: Some(rc),
            credit_run: Some(crc),
        };
        let mut out = Vec::new();
        let report = verify_with(&input, &opts, 0.0, &mut out).unwrap();
        let keys: Vec<&str> = report.sections.iter().map(|(k, _)| *k).collect();
        let n = keys.len();
        assert_eq!(&keys[n - 2..], &["model", "errata"]);
        let m = report.section("model");
        let patches = m["patch_latents"].as_array().unwrap().len();
        assert_eq!(
            m["credit"]["spatial_keep_rate"].as_array().unwrap().len(),
            patches
        );
        assert_eq!(m["train"]["steps"], 20);
        assert_eq!(m["credit_preset"]["train"]["steps"], 20);
        assert!(
            model_stage::credit_run_dir(&dir)
                .join("model.safetensors")
                .exists()
        );
        // on the companion instance the credit preset's mask is a check (a 20-step run fails
        // it or passes it, either way it is counted), the paper preset's credit a finding
        let credit_id = "model_credit_preset_keeps_g_min";
        for id in ["model_trains", "model_beats_random", credit_id] {
            assert!(report.checks.iter().any(|c| c.id == id), "{id}");
        }
        assert!(!report.findings.iter().any(|f| f.id == credit_id));
        assert!(report.findings.iter().any(|f| f.id == "model_credit_auroc"));
        assert!(dir.join("config.json").exists());

        // the user's own patch data with a behavior policy (here another companion instance,
        // from a config file): the model trains on it, and the same mask is a finding
        let own = dir.with_extension("own.json");
        std::fs::write(
            &own,
            serde_json::to_string(&model_dataset_config(1)).unwrap(),
        )
        .unwrap();
        let input = Input::from_config_file(&own, None).unwrap();
        let report = verify_with(&input, &opts, 0.0, &mut Vec::new()).unwrap();
        let m = report.section("model");
        assert_eq!(m["dataset_config"]["seed"], 1);
        assert!(!report.checks.iter().any(|c| c.id == credit_id));
        assert!(report.findings.iter().any(|f| f.id == credit_id));
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_file(&own);
    }
}
