//! `adacred recover` / `adacred.recover` (FullCI, corrected Theorem 2, docs/THEORY.md) and
//! `adacred ci-test` / `adacred.ci_test`: the settings, the CI test of a kind on a dataset or on
//! streamed moments, and the objects `--json` prints (the Python `to_dict()` / return value).
//!
//! Reading the data stays with the caller (the CLI draws a progress bar, Python may hold an
//! array): a job runs on a loaded [`Dataset`] or on [`LaggedMoments`] accumulated while a file
//! was read.

use adacred_causal::ci::covariance::Moments;
use adacred_causal::ci::student_t::StudentT;
use adacred_causal::recover::{
    Conditioning, FullCiParams, Pc1Params, Recovery, RecoveryMetrics, compare_masks, full_ci,
};
use adacred_causal::{CiResult, CiTest, Correction, FisherZ, Masks, TestKind, Var, VarNames};
use adacred_synthetic::{Dataset, LaggedMoments};
use serde_json::{Value, json};

use super::ArgStyle;
use crate::error::{ExperimentsError, Result};

/// The conditioning sets named `s`: `full` (corrected Theorem 2) or `paper-form` (erratum E4).
///
/// # Errors
/// [`ExperimentsError::Argument`] naming the argument and the allowed values
/// (``--conditioning `x`: allowed full, paper-form``).
pub fn parse_conditioning(s: &str, style: ArgStyle) -> Result<Conditioning> {
    match s {
        "full" => Ok(Conditioning::Full),
        "paper-form" => Ok(Conditioning::PaperForm),
        other => Err(ExperimentsError::Argument(format!(
            "{} `{other}`: allowed full, paper-form",
            style.name("conditioning")
        ))),
    }
}

/// The FullCI settings of the arguments, validated once ([`FullCiParams::check`]).
///
/// # Errors
/// An unknown correction ([`Correction`]'s parser lists the names) or conditioning
/// ([`parse_conditioning`]); `alpha` or the preselection's `alpha_pc` outside (0, 1).
pub fn fullci_params(
    alpha: f64,
    correction: &str,
    conditioning: &str,
    preselect: Option<f64>,
    style: ArgStyle,
) -> Result<FullCiParams> {
    let correction: Correction = correction.parse()?;
    let conditioning = parse_conditioning(conditioning, style)?;
    let params = FullCiParams {
        alpha,
        correction,
        conditioning,
        preselect: preselect.map(|alpha_pc| Pc1Params {
            alpha_pc,
            max_conds_dim: None,
        }),
    };
    params.check()?;
    Ok(params)
}

/// Refuses `discretize` with any test but G² (the only one that bins).
///
/// # Errors
/// [`ExperimentsError::Argument`]: `--discretize applies to --test g2 only (got --test rcit)`.
pub fn check_discretize(kind: TestKind, bins: Option<usize>, style: ArgStyle) -> Result<()> {
    if bins.is_some() && kind != TestKind::G2 {
        return Err(ExperimentsError::Argument(format!(
            "{} applies to {} only (got {})",
            style.name("discretize"),
            style.set_str("test", "g2"),
            style.set_str("test", kind)
        )));
    }
    Ok(())
}

/// Whether a test of `kind` needs only the lagged covariance (Fisher-z, Student-t), so a
/// canonical file can be streamed through [`LaggedMoments`] instead of loaded.
pub fn streams(kind: TestKind) -> bool {
    matches!(kind, TestKind::FisherZ | TestKind::StudentT)
}

/// The CI test of `kind` on a dataset: Fisher-z on the lagged rows read in place
/// ([`FisherZ::from_source`], bit-identical to Fisher-z on the copied lagged view), the others
/// on the lagged view ([`TestKind::build`], the dataset's masks and linear-Gaussian weights for
/// the oracles, `seed` for RCIT); G² with `bins` bins continuous columns into that many
/// equal-frequency levels first.
///
/// # Errors
/// The dataset has no transitions, an oracle lacks its truth, or the test refuses the data.
pub fn build_test(
    kind: TestKind,
    data: &Dataset,
    seed: u64,
    bins: Option<usize>,
) -> Result<Box<dyn CiTest>> {
    if kind == TestKind::FisherZ {
        return Ok(Box::new(FisherZ::from_source(&data.lagged_rows()?)?));
    }
    let lagged = data.lagged()?;
    if kind == TestKind::StudentT {
        return Ok(Box::new(StudentT::new(&lagged)?));
    }
    let sem = data.weights().and_then(|w| w.to_sem().ok());
    Ok(match bins {
        Some(b) => Box::new(adacred_causal::ci::G2::discretized(&lagged, b)?),
        None => kind.build(&lagged, data.masks(), sem.as_ref(), seed)?,
    })
}

/// The covariance test of `kind` (Fisher-z or Student-t) from streamed moments: the same test,
/// bit for bit, as on the loaded file's lagged rows.
///
/// # Errors
/// [`ExperimentsError::Argument`] when `kind` is not a covariance test ([`streams`]); the
/// moments do not match their columns or n < 2.
pub fn moments_test(
    kind: TestKind,
    columns: Vec<Var>,
    moments: Moments,
) -> Result<Box<dyn CiTest>> {
    Ok(match kind {
        TestKind::FisherZ => Box::new(FisherZ::from_moments(columns, moments)?),
        TestKind::StudentT => Box::new(StudentT::from_moments(columns, moments)?),
        other => {
            return Err(ExperimentsError::Argument(format!(
                "test {other} needs the data, not only their covariance"
            )));
        }
    })
}

/// The arguments of a recovery, as the user gave them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoverSettings<'a> {
    /// CI test name (fisher-z, student-t, g2, rcit, oracle-dsep, oracle-pop, or an alias).
    pub test: &'a str,
    /// Decision level after correction.
    pub alpha: f64,
    /// Multiple-testing correction name.
    pub correction: &'a str,
    /// `full` or `paper-form`.
    pub conditioning: &'a str,
    /// The PC1 preselection's alpha_pc, if any.
    pub preselect: Option<f64>,
    /// G² only: equal-frequency bins of continuous columns.
    pub discretize: Option<usize>,
    /// Seed of randomized tests (RCIT).
    pub seed: u64,
}

/// A validated FullCI recovery, ready to run on data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoverJob {
    /// The CI test.
    pub kind: TestKind,
    /// The FullCI settings.
    pub params: FullCiParams,
    /// G² bins.
    pub bins: Option<usize>,
    /// Seed of randomized tests.
    pub seed: u64,
}

impl RecoverJob {
    /// Validates the settings once, before any data are read: the test name, then the FullCI
    /// settings ([`fullci_params`]), then `discretize` ([`check_discretize`]).
    ///
    /// # Errors
    /// The first invalid setting, named as `style` spells it.
    pub fn new(settings: &RecoverSettings<'_>, style: ArgStyle) -> Result<Self> {
        let kind: TestKind = settings.test.parse()?;
        let params = fullci_params(
            settings.alpha,
            settings.correction,
            settings.conditioning,
            settings.preselect,
            style,
        )?;
        check_discretize(kind, settings.discretize, style)?;
        Ok(RecoverJob {
            kind,
            params,
            bins: settings.discretize,
            seed: settings.seed,
        })
    }

    /// Whether the test needs only the covariance ([`streams`]).
    pub fn streams(&self) -> bool {
        streams(self.kind)
    }

    /// FullCI on moments streamed from a file (its names: canonical, or the user's through a
    /// schema; the truth from the directory's `masks.json`, if any).
    ///
    /// # Errors
    /// As [`moments_test`] and [`full_ci`]; a truth of another shape than the estimate.
    pub fn on_moments(&self, lm: LaggedMoments) -> Result<RecoveryOutcome> {
        let n = lm.n();
        let test = moments_test(self.kind, lm.columns, lm.moments)?;
        self.finish(test.as_ref(), lm.names, n, lm.masks.as_ref())
    }

    /// FullCI on a loaded dataset (its names; its masks as the truth, if any).
    ///
    /// # Errors
    /// As [`build_test`] and [`full_ci`].
    pub fn on_dataset(&self, data: &Dataset) -> Result<RecoveryOutcome> {
        let test = build_test(self.kind, data, self.seed, self.bins)?;
        self.finish(
            test.as_ref(),
            data.var_names().clone(),
            data.n_transitions(),
            data.masks(),
        )
    }

    fn finish(
        &self,
        test: &dyn CiTest,
        names: VarNames,
        n: usize,
        truth: Option<&Masks>,
    ) -> Result<RecoveryOutcome> {
        let recovery = full_ci(test, names.d(), names.m(), &self.params)?;
        let metrics = truth
            .map(|t| compare_masks(t, &recovery.masks))
            .transpose()?;
        Ok(RecoveryOutcome {
            recovery,
            metrics,
            truth: truth.cloned(),
            names,
            n,
        })
    }
}

/// What a recovery found.
#[derive(Debug, Clone, PartialEq)]
pub struct RecoveryOutcome {
    /// FullCI's estimate (masks, p-values, effects, the settings used).
    pub recovery: Recovery,
    /// The comparison with the true masks, when the data carry them.
    pub metrics: Option<RecoveryMetrics>,
    /// The true masks, when the data carry them.
    pub truth: Option<Masks>,
    /// The variables' names.
    pub names: VarNames,
    /// Transitions in the data.
    pub n: usize,
}

impl RecoveryOutcome {
    /// The object `adacred recover --json` prints and `Recovery.to_dict()` returns:
    /// var_names, masks, p_values, adjusted_p_values, effects, test, alpha, correction,
    /// conditioning, n, n_tests, metrics.
    pub fn json(&self) -> Value {
        let (rec, params) = (&self.recovery, &self.recovery.params);
        json!({
            "var_names": self.names.all(),
            "masks": rec.masks,
            "p_values": rec.p_values.blocks(),
            "adjusted_p_values": rec.adjusted.blocks(),
            "effects": rec.effects.blocks(),
            "test": rec.test,
            "alpha": params.alpha,
            "correction": params.correction,
            "conditioning": params.conditioning,
            "n": self.n,
            "n_tests": rec.n_tests,
            "metrics": self.metrics,
        })
    }
}

/// The arguments of one CI test, as the user gave them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CiTestSettings<'a> {
    /// CI test name.
    pub test: &'a str,
    /// X: one variable with a relative lag (`g1@-1`).
    pub x: &'a str,
    /// Y: one variable with a relative lag (`g0@0`).
    pub y: &'a str,
    /// The conditioning set, comma-separated (may be empty).
    pub given: &'a str,
    /// Level of the reported decision.
    pub alpha: f64,
    /// G² only: equal-frequency bins of continuous columns.
    pub discretize: Option<usize>,
    /// Seed of randomized tests (RCIT).
    pub seed: u64,
}

/// A validated CI test, ready to run on data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CiTestJob<'a> {
    settings: CiTestSettings<'a>,
    kind: TestKind,
    style: ArgStyle,
}

impl<'a> CiTestJob<'a> {
    /// Validates the test name and `discretize` before any data are read.
    ///
    /// # Errors
    /// An unknown test; `discretize` with a test other than G².
    pub fn new(settings: CiTestSettings<'a>, style: ArgStyle) -> Result<Self> {
        let kind: TestKind = settings.test.parse()?;
        check_discretize(kind, settings.discretize, style)?;
        Ok(CiTestJob {
            settings,
            kind,
            style,
        })
    }

    /// Runs the test on the dataset's lagged view (variables by the dataset's names).
    ///
    /// # Errors
    /// [`ExperimentsError::Job`] naming `x`, `y` or `given` when a variable does not parse;
    /// [`ExperimentsError::Argument`] when `x` or `y` is not one variable; as [`build_test`];
    /// [`ExperimentsError::Job`] naming the test and the variables when the test fails.
    pub fn run(&self, data: &Dataset) -> Result<CiTestOutcome> {
        let (s, style) = (&self.settings, self.style);
        let names = data.var_names();
        let parse = |arg: &str, text: &str| {
            names
                .parse_var_list(text)
                .map_err(|e| ExperimentsError::Job {
                    what: style.name(arg),
                    source: Box::new(e.into()),
                })
        };
        let (x, y) = (parse("x", s.x)?, parse("y", s.y)?);
        let (&[x], &[y]) = (x.as_slice(), y.as_slice()) else {
            return Err(ExperimentsError::Argument(format!(
                "{} and {} take exactly one variable each",
                style.name("x"),
                style.name("y")
            )));
        };
        let z = parse("given", s.given)?;
        let test = build_test(self.kind, data, s.seed, s.discretize)?;
        let (xl, yl) = (names.label(x), names.label(y));
        let result = test.test(x, y, &z).map_err(|e| ExperimentsError::Job {
            what: format!("{} test of {xl} vs {yl}", self.kind),
            source: Box::new(e.into()),
        })?;
        Ok(CiTestOutcome {
            kind: self.kind,
            dependent: result.p_value < s.alpha,
            given: z.iter().map(|v| names.label(*v)).collect(),
            x: xl,
            y: yl,
            result,
            alpha: s.alpha,
        })
    }
}

/// What one CI test found.
#[derive(Debug, Clone, PartialEq)]
pub struct CiTestOutcome {
    /// The test.
    pub kind: TestKind,
    /// X's label (`g1@t-1`).
    pub x: String,
    /// Y's label.
    pub y: String,
    /// The conditioning set's labels.
    pub given: Vec<String>,
    /// Statistic, p-value, effect, dof, n.
    pub result: CiResult,
    /// The decision level.
    pub alpha: f64,
    /// p < alpha.
    pub dependent: bool,
}

impl CiTestOutcome {
    /// `dependent` or `independent`.
    pub fn decision(&self) -> &'static str {
        if self.dependent {
            "dependent"
        } else {
            "independent"
        }
    }

    /// The object `adacred ci-test --json` prints and `adacred.ci_test` returns: test, x, y,
    /// given, result, alpha, decision, dependent.
    pub fn json(&self) -> Value {
        json!({
            "test": self.kind, "x": self.x, "y": self.y, "given": self.given,
            "result": self.result, "alpha": self.alpha, "decision": self.decision(),
            "dependent": self.dependent,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_conditioning_is_refused_naming_the_allowed_values() {
        let cli = parse_conditioning("bogus", ArgStyle::Cli).unwrap_err();
        assert_eq!(
            cli.to_string(),
            "--conditioning `bogus`: allowed full, paper-form"
        );
        let py = parse_conditioning("bogus", ArgStyle::Python).unwrap_err();
        assert_eq!(
            py.to_string(),
            "conditioning `bogus`: allowed full, paper-form"
        );
        assert_eq!(
            parse_conditioning("paper-form", ArgStyle::Cli).unwrap(),
            Conditioning::PaperForm
        );
    }

    #[test]
    fn discretize_is_refused_outside_g2_in_either_spelling() {
        let e = check_discretize(TestKind::Rcit, Some(4), ArgStyle::Cli).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--discretize applies to --test g2 only (got --test rcit)"
        );
        let e = check_discretize(TestKind::FisherZ, Some(4), ArgStyle::Python).unwrap_err();
        assert_eq!(
            e.to_string(),
            "discretize applies to test=\"g2\" only (got test=\"fisher-z\")"
        );
        assert!(check_discretize(TestKind::G2, Some(4), ArgStyle::Cli).is_ok());
        assert!(check_discretize(TestKind::Rcit, None, ArgStyle::Python).is_ok());
    }

    #[test]
    fn settings_are_checked_before_data() {
        let s = RecoverSettings {
            test: "fisher-z",
            alpha: 0.05,
            correction: "holm",
            conditioning: "full",
            preselect: None,
            discretize: None,
            seed: 0,
        };
        let job = RecoverJob::new(&s, ArgStyle::Cli).unwrap();
        assert!(job.streams() && job.params.correction == Correction::Holm);
        let bad_alpha = RecoverSettings { alpha: 1.5, ..s };
        assert!(
            RecoverJob::new(&bad_alpha, ArgStyle::Cli)
                .unwrap_err()
                .to_string()
                .contains("alpha")
        );
        let g2 = RecoverSettings {
            test: "g2",
            discretize: Some(3),
            ..s
        };
        assert!(!RecoverJob::new(&g2, ArgStyle::Python).unwrap().streams());
    }
}
