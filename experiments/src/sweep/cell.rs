//! The structure-recovery cell of a sweep: generate a latent MDP with known masks, learn its
//! masks (FullCI, paper Theorem 2 corrected, or the Lasso), and score them against the truth.
//!
//! Parameters (every one optional; defaults in parentheses):
//! - `n` (default 20000): transitions, as ⌈n / 100⌉ episodes of 101 rows (100 transitions each);
//! - `d` (default 10): latents (≥ 2); distractors max(1, round(0.3 d)), reward parents min(2, d − distractors);
//! - `mechanism` (default linear): `linear` or `nonlinear_additive` (the reward family follows:
//!   linear or nonlinear);
//! - `noise` (default gaussian): `gaussian`, `laplace`, `student_t` (ν = 5) or `uniform`;
//! - `test` (default fisher-z): a CI test name (`adacred ci-test --help`), FullCI only;
//!
//! Every name matches in any case and with `-`, `_` or nothing between words, as on the command
//! line: `nonlinear-additive` = `nonlinear_additive`, `student-t` = `student_t`, `fisherz` =
//! `fisher-z`, `fdr_bh` = `bh` (the lookups of [`adacred_causal::suggest`]).
//!
//! - `alpha` (default 0.05), `correction` (default holm): decision level and multiple-testing correction;
//! - `learner` (default fullci): `fullci` or `lasso` (BIC selection);
//! - `seed` (default 0): seeds the generator and the test (RCIT features).
//!
//! The parameters are parsed once into a typed [`CellSpec`]; the result is a [`CellResult`]
//! and holds no timings, so the same cell always gives the same bytes.
//!
//! ```
//! use adacred_experiments::sweep::{CellSpec, Grid, Noise, run_cell};
//! let g = Grid::from_json_str(r#"{"n": 1000, "d": 3, "seeds": 1}"#).unwrap();
//! let spec = CellSpec::from_params(&g.cells()[0].params).unwrap();
//! assert_eq!(spec.noise, Noise::Gaussian);
//! let r = spec.run().unwrap();
//! assert_eq!(r.n_transitions, 1000);
//! assert_eq!(r.counts().unwrap().fp + r.counts().unwrap().fn_, r.shd);
//! let bad = Grid::from_json_str(r#"{"nn": 1000}"#).unwrap();
//! assert!(run_cell(&bad.cells()[0].params).unwrap_err().to_string().contains("`nn`"));
//! ```
use serde_json::{Map, Value};

use adacred_causal::recover::{FullCiParams, compare_masks, full_ci};
use adacred_causal::suggest::{closest, name_key};
use adacred_causal::{Correction, LassoLearner, LassoParams, MaskLearner, Selection, TestKind};
use adacred_synthetic::{
    Generator, GeneratorConfig, MechanismKind, NoiseFamily, RewardFamily, StructureSource,
    StructureSpec,
};

use super::grid::Grid;
use super::result::CellResult;
use crate::error::{ExperimentsError, Result};

/// Every allowed name of the named keys (`mechanism`, `noise`, `learner`), for documentation
/// checks.
pub fn named_values() -> Vec<&'static str> {
    fn names<T: Named>() -> impl Iterator<Item = &'static str> {
        T::ALL.iter().map(|t| t.name())
    }
    names::<Mechanism>()
        .chain(names::<Noise>())
        .chain(names::<Learner>())
        .collect()
}

/// The parameter names a cell understands.
pub const CELL_KEYS: [&str; 9] = [
    "n",
    "d",
    "mechanism",
    "noise",
    "test",
    "alpha",
    "correction",
    "learner",
    "seed",
];

/// Rows per generated episode (100 transitions each).
pub const EPISODE_ROWS: usize = 101;

/// A closed set of named grid values (`mechanism`, `noise`, `learner`).
trait Named: Copy + 'static {
    /// Every value, in the order the error message lists them.
    const ALL: &'static [Self];
    /// The grid name.
    fn name(self) -> &'static str;
}

/// The latent mechanism family of a cell (the reward family follows it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mechanism {
    /// `linear`: linear mechanisms, linear reward.
    Linear,
    /// `nonlinear_additive`: additive nonlinear mechanisms, nonlinear reward.
    NonlinearAdditive,
}

impl Named for Mechanism {
    const ALL: &'static [Self] = &[Mechanism::Linear, Mechanism::NonlinearAdditive];
    fn name(self) -> &'static str {
        match self {
            Mechanism::Linear => "linear",
            Mechanism::NonlinearAdditive => "nonlinear_additive",
        }
    }
}

/// The noise family of a cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Noise {
    /// `gaussian`.
    Gaussian,
    /// `laplace`.
    Laplace,
    /// `student_t`, ν = 5.
    StudentT,
    /// `uniform`.
    Uniform,
}

impl Named for Noise {
    const ALL: &'static [Self] = &[
        Noise::Gaussian,
        Noise::Laplace,
        Noise::StudentT,
        Noise::Uniform,
    ];
    fn name(self) -> &'static str {
        match self {
            Noise::Gaussian => "gaussian",
            Noise::Laplace => "laplace",
            Noise::StudentT => "student_t",
            Noise::Uniform => "uniform",
        }
    }
}

/// The mask learner of a cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Learner {
    /// `fullci`: FullCI with the cell's test, level and correction.
    FullCi,
    /// `lasso`: the Lasso learner with BIC selection.
    Lasso,
}

impl Named for Learner {
    const ALL: &'static [Self] = &[Learner::FullCi, Learner::Lasso];
    fn name(self) -> &'static str {
        match self {
            Learner::FullCi => "fullci",
            Learner::Lasso => "lasso",
        }
    }
}

/// The parsed, validated settings of one cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSpec {
    /// Requested transitions (≥ 100).
    pub n: usize,
    /// Latents (≥ 2).
    pub d: usize,
    /// Mechanism family.
    pub mechanism: Mechanism,
    /// Noise family.
    pub noise: Noise,
    /// CI test (FullCI only).
    pub test: TestKind,
    /// Decision level, in (0, 1).
    pub alpha: f64,
    /// Multiple-testing correction.
    pub correction: Correction,
    /// Mask learner.
    pub learner: Learner,
    /// Seed.
    pub seed: u64,
}

fn bad_value(key: &'static str, v: &Value, expected: String) -> ExperimentsError {
    ExperimentsError::GridValue {
        key,
        value: v.to_string(),
        expected,
    }
}

fn get_str<'a>(p: &'a Map<String, Value>, key: &'static str, default: &'a str) -> Result<&'a str> {
    match p.get(key) {
        None => Ok(default),
        Some(Value::String(s)) => Ok(s),
        Some(v) => Err(bad_value(key, v, "expected a string".into())),
    }
}

fn get_u64(p: &Map<String, Value>, key: &'static str, default: u64, min: u64) -> Result<u64> {
    match p.get(key) {
        None => Ok(default),
        Some(v) => match v.as_u64() {
            Some(x) if x >= min => Ok(x),
            _ => Err(bad_value(key, v, format!("expected an integer >= {min}"))),
        },
    }
}

/// The named value of `key`, matched case- and separator-insensitively (`nonlinear-additive`,
/// `nonlinear_additive` and `NonlinearAdditive` are one value, as `adacred generate
/// --mechanism` spells it and as the config JSON does); a miss names the allowed values and the
/// closest one.
fn one_of<T: Named>(p: &Map<String, Value>, key: &'static str, default: T) -> Result<T> {
    let value = get_str(p, key, default.name())?;
    let k = name_key(value);
    T::ALL
        .iter()
        .copied()
        .find(|t| name_key(t.name()) == k)
        .ok_or_else(|| {
            let allowed: Vec<&str> = T::ALL.iter().map(|t| t.name()).collect();
            let hint = closest(value, allowed.iter().copied())
                .map(|c| format!("; did you mean {c}?"))
                .unwrap_or_default();
            bad_value(
                key,
                &Value::from(value),
                format!("allowed {}{hint}", allowed.join(", ")),
            )
        })
}

fn parsed<T: std::str::FromStr<Err = adacred_causal::CausalError>>(
    p: &Map<String, Value>,
    key: &'static str,
    default: &str,
) -> Result<T> {
    let value = get_str(p, key, default)?;
    value.parse().map_err(|source| ExperimentsError::GridParse {
        key,
        value: value.to_string(),
        source,
    })
}

impl CellSpec {
    /// Parses a cell's parameters.
    ///
    /// # Errors
    /// [`ExperimentsError::UnknownGridKey`] for an unknown key; [`ExperimentsError::GridValue`]
    /// or [`ExperimentsError::GridParse`] for a value of the wrong type or outside the allowed
    /// set (the key and the allowed values named).
    pub fn from_params(p: &Map<String, Value>) -> Result<CellSpec> {
        if let Some(k) = p.keys().find(|k| !CELL_KEYS.contains(&k.as_str())) {
            return Err(ExperimentsError::UnknownGridKey {
                key: k.clone(),
                allowed: &CELL_KEYS,
            });
        }
        let alpha = match p.get("alpha") {
            None => 0.05,
            Some(v) => match v.as_f64() {
                Some(a) if a > 0.0 && a < 1.0 => a,
                _ => return Err(bad_value("alpha", v, "expected a number in (0, 1)".into())),
            },
        };
        Ok(CellSpec {
            n: get_u64(p, "n", 20_000, 100)? as usize,
            d: get_u64(p, "d", 10, 2)? as usize,
            mechanism: one_of(p, "mechanism", Mechanism::Linear)?,
            noise: one_of(p, "noise", Noise::Gaussian)?,
            test: parsed(p, "test", "fisher-z")?,
            alpha,
            correction: parsed(p, "correction", "holm")?,
            learner: one_of(p, "learner", Learner::FullCi)?,
            seed: get_u64(p, "seed", 0, 0)?,
        })
    }

    /// The generator configuration: the embedded default with this cell's seed, structure size,
    /// mechanism (and the matching reward family), noise and number of episodes.
    pub fn generator_config(&self) -> GeneratorConfig {
        let d = self.d;
        let distractors = ((0.3 * d as f64).round() as usize).clamp(1, d - 1);
        let mut c = GeneratorConfig {
            seed: self.seed,
            structure: StructureSource::Sampled(StructureSpec {
                d,
                n_distractors: distractors,
                n_reward_parents: 2.min(d - distractors),
                ..StructureSpec::default()
            }),
            ..GeneratorConfig::default()
        };
        (c.mechanism.kind, c.reward.family) = match self.mechanism {
            Mechanism::Linear => (MechanismKind::Linear, RewardFamily::Linear),
            Mechanism::NonlinearAdditive => {
                (MechanismKind::NonlinearAdditive, RewardFamily::Nonlinear)
            }
        };
        c.noise.family = match self.noise {
            Noise::Gaussian => NoiseFamily::Gaussian,
            Noise::Laplace => NoiseFamily::Laplace,
            Noise::StudentT => NoiseFamily::StudentT { dof: 5.0 },
            Noise::Uniform => NoiseFamily::Uniform,
        };
        c.episodes.horizon = EPISODE_ROWS;
        c.episodes.n_episodes = self.n.div_ceil(EPISODE_ROWS - 1);
        c
    }

    /// The method label used by plots: `fullci/<test>` or `lasso/bic`.
    pub fn method(&self) -> String {
        match self.learner {
            Learner::Lasso => "lasso/bic".to_string(),
            Learner::FullCi => format!("fullci/{}", self.test.name()),
        }
    }

    /// Runs the cell: generate → learn → compare with the true masks.
    ///
    /// # Errors
    /// The generator's or the learner's error.
    pub fn run(&self) -> Result<CellResult> {
        let generator = Generator::new(&self.generator_config())?;
        let dataset = generator.generate()?;
        let lagged = dataset.lagged()?;
        let truth = generator.masks();
        let (masks, n_tests) = match self.learner {
            Learner::Lasso => {
                let lp = LassoParams::new().selection(Selection::Bic).check()?;
                (LassoLearner::new(lp).learn(&lagged)?.masks, 0)
            }
            Learner::FullCi => {
                let sem = dataset.weights().and_then(|w| w.to_sem().ok());
                let test = self
                    .test
                    .build(&lagged, Some(truth), sem.as_ref(), self.seed)?;
                let fp = FullCiParams {
                    alpha: self.alpha,
                    correction: self.correction,
                    ..FullCiParams::default()
                };
                fp.check()?;
                let rec = full_ci(test.as_ref(), lagged.d(), lagged.m(), &fp)?;
                (rec.masks, rec.n_tests)
            }
        };
        let m = compare_masks(truth, &masks)?;
        let c = m.overall.confusion;
        Ok(CellResult {
            exact: m.exact,
            f1: m.overall.f1,
            fn_: Some(c.fn_ as u64),
            fp: Some(c.fp as u64),
            g_min_exact: m.g_min_exact,
            method: self.method(),
            n_tests: n_tests as u64,
            n_transitions: lagged.n() as u64,
            precision: m.overall.precision,
            recall: m.overall.recall,
            shd: m.shd as u64,
            tn: Some(c.tn as u64),
            tp: Some(c.tp as u64),
        })
    }
}

/// Parses every cell of a grid before anything runs (so a typo fails at once); the specs are
/// in cell order (`specs[cell.index]`).
///
/// # Errors
/// The first cell whose parameters [`CellSpec::from_params`] rejects, wrapped in
/// [`ExperimentsError::GridFile`] when the grid was read from a file.
pub fn check_grid(grid: &Grid) -> Result<Vec<CellSpec>> {
    let cells = grid.cells();
    cells
        .iter()
        .map(|cell| CellSpec::from_params(&cell.params))
        .collect::<Result<Vec<_>>>()
        .and_then(|specs| {
            // two spellings of one value (`nonlinear-additive`, `nonlinear_additive`) on one
            // axis would run the same cell twice
            let mut seen = std::collections::HashMap::new();
            for (i, s) in specs.iter().enumerate() {
                if let Some(j) = seen.insert(format!("{s:?}"), i) {
                    return Err(ExperimentsError::InvalidGrid {
                        reason: format!(
                            "cells {j} ({}) and {i} ({}) are the same cell: an axis lists one \
                             value twice in two spellings (names match in any case, with `-`, \
                             `_` or nothing between words)",
                            cells[j].key(),
                            cells[i].key()
                        ),
                    });
                }
            }
            Ok(specs)
        })
        .map_err(|e| match grid.file() {
            Some(file) => ExperimentsError::GridFile {
                file: file.to_path_buf(),
                source: Box::new(e),
            },
            None => e,
        })
}

/// Parses and runs one cell ([`CellSpec::from_params`], then [`CellSpec::run`]).
///
/// The result's confusion counts `tp`, `fp`, `fn`, `tn` are pooled over every mask block, from
/// which `adacred plot` draws type-I error (fp / (fp + tn)) and power (tp / (tp + fn)) curves.
///
/// # Errors
/// Bad parameters (named), or the generator's / learner's error.
pub fn run_cell(params: &Map<String, Value>) -> Result<CellResult> {
    CellSpec::from_params(params)?.run()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(s: &str) -> Map<String, Value> {
        Grid::from_json_str(s).unwrap().cells()[0].params.clone()
    }

    #[test]
    fn same_cell_same_bytes_and_errors_name_the_key() {
        let p = params(r#"{"n": 800, "d": 3, "seeds": [4], "learner": "lasso"}"#);
        let r = run_cell(&p).unwrap();
        let a = serde_json::to_string(&r).unwrap();
        let b = serde_json::to_string(&run_cell(&p).unwrap()).unwrap();
        assert_eq!(a, b);
        // the JSON object as the results files have it: keys sorted
        let v: Value = serde_json::from_str(&a).unwrap();
        assert_eq!(serde_json::to_string(&v).unwrap(), a);
        // the confusion counts cover every candidate edge of the mask blocks:
        // g_to_g d², a_to_g d·m, r_to_g d, g_to_r d, a_to_r m (d = 3, m = 2 here)
        let c = r.counts().unwrap();
        let (d, m) = (3, 2);
        assert_eq!(c.tp + c.fp + c.fn_ + c.tn, d * d + d * m + 2 * d + m);
        assert_eq!(c.fp + c.fn_, r.shd);
        let e = run_cell(&params(r#"{"noise": "cauchy"}"#)).unwrap_err();
        assert!(e.to_string().contains("`noise`"), "{e}");
        assert!(
            e.to_string()
                .contains("allowed gaussian, laplace, student_t, uniform"),
            "{e}"
        );
        let e = run_cell(&params(r#"{"alpha": 2}"#)).unwrap_err();
        assert!(e.to_string().contains("`alpha`"), "{e}");
        let e = run_cell(&params(r#"{"test": "nope"}"#)).unwrap_err();
        assert!(e.to_string().contains("`test`"), "{e}");
        assert!(std::error::Error::source(&e).is_some());
    }

    #[test]
    fn multi_word_values_take_either_separator_as_on_the_command_line() {
        let spec = |s: &str| CellSpec::from_params(&params(s)).unwrap();
        for m in [
            "nonlinear_additive",
            "nonlinear-additive",
            "Nonlinear-Additive",
        ] {
            let s = spec(&format!(r#"{{"mechanism": "{m}"}}"#));
            assert_eq!(s.mechanism, Mechanism::NonlinearAdditive, "{m}");
        }
        for n in ["student_t", "student-t", "studentt"] {
            assert_eq!(
                spec(&format!(r#"{{"noise": "{n}"}}"#)).noise,
                Noise::StudentT
            );
        }
        for l in ["fullci", "full-ci", "full_ci"] {
            assert_eq!(
                spec(&format!(r#"{{"learner": "{l}"}}"#)).learner,
                Learner::FullCi
            );
        }
        let s = spec(r#"{"test": "fisher_z", "correction": "fdr_bh"}"#);
        assert_eq!((s.test, s.correction), (TestKind::FisherZ, Correction::Bh));
        assert_eq!(spec(r#"{"test": "student_t"}"#).test, TestKind::StudentT);
        // two spellings of one value on one axis are one cell twice: refused
        let g =
            Grid::from_json_str(r#"{"mechanism": ["nonlinear-additive", "nonlinear_additive"]}"#)
                .unwrap();
        let e = check_grid(&g).unwrap_err().to_string();
        assert!(e.contains("cells 0") && e.contains("same cell"), "{e}");
        // a typo names the closest value
        let e = run_cell(&params(r#"{"mechanism": "nonlinear-additiv"}"#)).unwrap_err();
        assert!(
            e.to_string().contains("did you mean nonlinear_additive?"),
            "{e}"
        );
        let e = run_cell(&params(r#"{"test": "kci"}"#)).unwrap_err();
        let chain = format!("{e} {}", std::error::Error::source(&e).unwrap());
        assert!(chain.contains("did you mean rcit"), "{chain}");
    }

    #[test]
    fn every_noise_and_mechanism_builds_a_valid_generator() {
        for noise in Noise::ALL {
            for mech in Mechanism::ALL {
                for d in [2, 3, 10] {
                    let s = format!(
                        r#"{{"noise":"{}","mechanism":"{}","d":{d},"n":1000}}"#,
                        noise.name(),
                        mech.name()
                    );
                    let spec = CellSpec::from_params(&params(&s)).unwrap();
                    let g = Generator::new(&spec.generator_config()).unwrap();
                    assert_eq!(g.d(), d);
                }
            }
        }
    }

    #[test]
    fn the_typed_config_equals_the_edited_default() {
        // the configuration the cells had when they edited the default's JSON
        let spec = CellSpec::from_params(&params(
            r#"{"noise":"student_t","mechanism":"nonlinear_additive","d":7,"n":1234,"seed":9}"#,
        ))
        .unwrap();
        let mut v = serde_json::to_value(GeneratorConfig::default()).unwrap();
        v["seed"] = 9.into();
        v["structure"]["d"] = 7.into();
        v["structure"]["n_distractors"] = 2.into();
        v["structure"]["n_reward_parents"] = 2.into();
        v["mechanism"]["kind"] = "nonlinear_additive".into();
        v["reward"]["family"] = "nonlinear".into();
        v["noise"]["family"] = serde_json::json!({"student_t": {"dof": 5.0}});
        v["episodes"]["horizon"] = 101.into();
        v["episodes"]["n_episodes"] = 13.into();
        let old: GeneratorConfig = serde_json::from_value(v).unwrap();
        assert_eq!(spec.generator_config(), old);
    }
}
