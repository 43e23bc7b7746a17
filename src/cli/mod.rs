//! Subcommands of the `adacred` CLI. Each file parses its arguments (clap derive) and calls
//! library functions; no algorithm lives here.

pub mod data;
pub mod dsep;
pub mod errata;
pub mod generate;
pub mod learn;
pub mod model;
pub mod plot;
pub mod recover;
pub mod score;
pub mod sweep;
pub mod truth;
pub mod verify;

/// clap value parser for a significance level: a number strictly between 0 and 1, so that a
/// bad `--alpha 5` is reported with the flag's name (not a library field name).
pub fn probability(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if x > 0.0 && x < 1.0 {
        Ok(x)
    } else {
        Err(format!(
            "{x} is outside (0, 1): a significance level, e.g. 0.05"
        ))
    }
}
