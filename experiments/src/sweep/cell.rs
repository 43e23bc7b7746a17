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
//! - `alpha` (default 0.05), `correction` (default holm): decision level and multiple-testing correction;
//! - `learner` (default fullci): `fullci` or `lasso` (BIC selection);
//! - `seed` (default 0): seeds the generator and the test (RCIT features).
//!
//! The result holds no timings, so the same cell always gives the same bytes.
//!
//! ```
//! use adacred_experiments::sweep::{Grid, run_cell};
//! let g = Grid::from_json_str(r#"{"n": 1000, "d": 3, "seeds": 1}"#).unwrap();
//! let r = run_cell(&g.cells()[0].params).unwrap();
//! assert_eq!(r["n_transitions"], serde_json::json!(1000));
//! assert!(r["shd"].as_u64().is_some());
//! let bad = Grid::from_json_str(r#"{"nn": 1000}"#).unwrap();
//! assert!(run_cell(&bad.cells()[0].params).unwrap_err().to_string().contains("`nn`"));
//! ```
use anyhow::{Context, Result, bail};
use serde_json::{Map, Value, json};

use adacred_causal::recover::{FullCiParams, compare_masks, full_ci};
use adacred_causal::{Correction, LassoLearner, LassoParams, MaskLearner, Selection, TestKind};
use adacred_synthetic::{Generator, GeneratorConfig};

use super::grid::Grid;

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

/// The parsed, validated settings of one cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSpec {
    /// Requested transitions.
    pub n: usize,
    /// Latents.
    pub d: usize,
    /// `linear` or `nonlinear_additive`.
    pub mechanism: String,
    /// Noise family name.
    pub noise: String,
    /// CI test (FullCI only).
    pub test: TestKind,
    /// Decision level.
    pub alpha: f64,
    /// Multiple-testing correction.
    pub correction: Correction,
    /// `fullci` or `lasso`.
    pub learner: String,
    /// Seed.
    pub seed: u64,
}

fn get_str<'a>(p: &'a Map<String, Value>, key: &str, default: &'a str) -> Result<&'a str> {
    match p.get(key) {
        None => Ok(default),
        Some(Value::String(s)) => Ok(s),
        Some(v) => bail!("grid parameter `{key}` = {v}: expected a string"),
    }
}

fn get_u64(p: &Map<String, Value>, key: &str, default: u64, min: u64) -> Result<u64> {
    match p.get(key) {
        None => Ok(default),
        Some(v) => match v.as_u64() {
            Some(x) if x >= min => Ok(x),
            _ => bail!("grid parameter `{key}` = {v}: expected an integer >= {min}"),
        },
    }
}

fn one_of<'a>(key: &str, value: &'a str, allowed: &[&str]) -> Result<&'a str> {
    if allowed.contains(&value) {
        Ok(value)
    } else {
        bail!(
            "grid parameter `{key}` = \"{value}\": allowed {}",
            allowed.join(", ")
        )
    }
}

impl CellSpec {
    /// Parses a cell's parameters.
    ///
    /// # Errors
    /// An unknown key, or a value of the wrong type or outside the allowed set (both named).
    pub fn from_params(p: &Map<String, Value>) -> Result<CellSpec> {
        if let Some(k) = p.keys().find(|k| !CELL_KEYS.contains(&k.as_str())) {
            bail!(
                "unknown grid parameter `{k}`: allowed {} (and `seeds`)",
                CELL_KEYS.join(", ")
            );
        }
        let alpha = match p.get("alpha") {
            None => 0.05,
            Some(v) => match v.as_f64() {
                Some(a) if a > 0.0 && a < 1.0 => a,
                _ => bail!("grid parameter `alpha` = {v}: expected a number in (0, 1)"),
            },
        };
        let test = get_str(p, "test", "fisher-z")?;
        let test: TestKind = test
            .parse()
            .map_err(anyhow::Error::from)
            .with_context(|| format!("grid parameter `test` = \"{test}\""))?;
        let correction = get_str(p, "correction", "holm")?;
        let correction: Correction = correction
            .parse()
            .map_err(anyhow::Error::from)
            .with_context(|| format!("grid parameter `correction` = \"{correction}\""))?;
        Ok(CellSpec {
            n: get_u64(p, "n", 20_000, 100)? as usize,
            d: get_u64(p, "d", 10, 2)? as usize,
            mechanism: one_of(
                "mechanism",
                get_str(p, "mechanism", "linear")?,
                &["linear", "nonlinear_additive"],
            )?
            .to_string(),
            noise: one_of(
                "noise",
                get_str(p, "noise", "gaussian")?,
                &["gaussian", "laplace", "student_t", "uniform"],
            )?
            .to_string(),
            test,
            alpha,
            correction,
            learner: one_of(
                "learner",
                get_str(p, "learner", "fullci")?,
                &["fullci", "lasso"],
            )?
            .to_string(),
            seed: get_u64(p, "seed", 0, 0)?,
        })
    }

    /// The generator configuration: the embedded default edited for this cell.
    ///
    /// # Errors
    /// A configuration the generator rejects (named by the generator).
    pub fn generator_config(&self) -> Result<GeneratorConfig> {
        let mut v = serde_json::to_value(GeneratorConfig::default())?;
        let d = self.d;
        let distractors = ((0.3 * d as f64).round() as usize).clamp(1, d - 1);
        v["seed"] = self.seed.into();
        v["structure"]["d"] = d.into();
        v["structure"]["n_distractors"] = distractors.into();
        v["structure"]["n_reward_parents"] = 2.min(d - distractors).into();
        v["mechanism"]["kind"] = self.mechanism.as_str().into();
        v["reward"]["family"] = if self.mechanism == "linear" {
            "linear"
        } else {
            "nonlinear"
        }
        .into();
        v["noise"]["family"] = if self.noise == "student_t" {
            json!({"student_t": {"dof": 5.0}})
        } else {
            self.noise.as_str().into()
        };
        v["episodes"]["horizon"] = EPISODE_ROWS.into();
        v["episodes"]["n_episodes"] = self.n.div_ceil(EPISODE_ROWS - 1).into();
        serde_json::from_value(v).context("generator configuration for the cell")
    }

    /// The method label used by plots: `fullci/<test>` or `lasso/bic`.
    pub fn method(&self) -> String {
        match self.learner.as_str() {
            "lasso" => "lasso/bic".to_string(),
            _ => format!("fullci/{}", self.test.name()),
        }
    }
}

/// Checks every cell of a grid before anything runs (so a typo fails at once).
///
/// # Errors
/// The first cell whose parameters [`CellSpec::from_params`] rejects.
pub fn check_grid(grid: &Grid) -> Result<()> {
    for cell in grid.cells() {
        CellSpec::from_params(&cell.params)?;
    }
    Ok(())
}

/// Runs one cell: generate → learn → compare with the true masks.
///
/// Result keys: `method`, `n_transitions`, `exact`, `shd`, `f1`, `precision`, `recall`,
/// `g_min_exact`, `n_tests` (FullCI's correction family; 0 for the Lasso), and the pooled
/// confusion counts over every mask block `tp`, `fp`, `fn`, `tn` (candidate edges: true edges
/// found, false edges, true edges missed, non-edges left out), from which `adacred plot` draws
/// type-I error (fp / (fp + tn)) and power (tp / (tp + fn)) curves.
///
/// # Errors
/// Bad parameters (named), or the generator's / learner's error.
pub fn run_cell(params: &Map<String, Value>) -> Result<Value> {
    let spec = CellSpec::from_params(params)?;
    let generator = Generator::new(&spec.generator_config()?)?;
    let dataset = generator.generate()?;
    let lagged = dataset.lagged()?;
    let truth = generator.masks();
    let (masks, n_tests) = if spec.learner == "lasso" {
        let lp = LassoParams::new().selection(Selection::Bic).check()?;
        (LassoLearner::new(lp).learn(&lagged)?.masks, 0)
    } else {
        let sem = dataset.weights().and_then(|w| w.to_sem().ok());
        let test = spec
            .test
            .build(&lagged, Some(truth), sem.as_ref(), spec.seed)?;
        let fp = FullCiParams {
            alpha: spec.alpha,
            correction: spec.correction,
            ..FullCiParams::default()
        };
        fp.check()?;
        let rec = full_ci(test.as_ref(), lagged.d(), lagged.m(), &fp)?;
        (rec.masks, rec.n_tests)
    };
    let m = compare_masks(truth, &masks)?;
    Ok(json!({
        "method": spec.method(),
        "n_transitions": lagged.n(),
        "exact": m.exact,
        "shd": m.shd,
        "f1": m.overall.f1,
        "precision": m.overall.precision,
        "recall": m.overall.recall,
        "g_min_exact": m.g_min_exact,
        "n_tests": n_tests,
        "tp": m.overall.confusion.tp,
        "fp": m.overall.confusion.fp,
        "fn": m.overall.confusion.fn_,
        "tn": m.overall.confusion.tn,
    }))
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
        // the confusion counts cover every candidate edge of the mask blocks:
        // g_to_g d², a_to_g d·m, r_to_g d, g_to_r d, a_to_r m (d = 3, m = 2 here)
        let count = |k: &str| r[k].as_u64().unwrap();
        let (d, m) = (3, 2);
        assert_eq!(
            count("tp") + count("fp") + count("fn") + count("tn"),
            d * d + d * m + 2 * d + m
        );
        assert_eq!(count("fp") + count("fn"), r["shd"].as_u64().unwrap());
        let e = run_cell(&params(r#"{"noise": "cauchy"}"#)).unwrap_err();
        assert!(e.to_string().contains("`noise`"), "{e}");
        let e = run_cell(&params(r#"{"alpha": 2}"#)).unwrap_err();
        assert!(e.to_string().contains("`alpha`"), "{e}");
        let e = run_cell(&params(r#"{"test": "nope"}"#)).unwrap_err();
        assert!(format!("{e:#}").contains("`test`"), "{e:#}");
    }

    #[test]
    fn every_noise_and_mechanism_builds_a_valid_generator() {
        for noise in ["gaussian", "laplace", "student_t", "uniform"] {
            for mech in ["linear", "nonlinear_additive"] {
                for d in [2, 3, 10] {
                    let s =
                        format!(r#"{{"noise":"{noise}","mechanism":"{mech}","d":{d},"n":1000}}"#);
                    let spec = CellSpec::from_params(&params(&s)).unwrap();
                    let g = Generator::new(&spec.generator_config().unwrap()).unwrap();
                    assert_eq!(g.d(), d);
                }
            }
        }
    }
}
