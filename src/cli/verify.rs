//! `adacred verify`: the README's main command. Thin: builds the input (embedded default,
//! `--config FILE` or `--data DIR`), runs [`adacred::experiments::verify::verify`] (every stage, printed as
//! it finishes) and writes the report directory with [`adacred::experiments::report::write_report`].
//!
//! Exit codes (mapped in `main.rs`): 0 every check holds (skipped checks do not count), 1 a
//! check fails or a stage cannot be computed on the data (too few episodes, a singular
//! covariance: the report is still written, the stage marked "not computable" with the reason
//! and what would fix it) ([`ChecksFailed`]), 2 bad input (the message names the file and
//! field).

use std::path::PathBuf;
use std::time::Instant;

use adacred::experiments::verify::{Input, Options, verify_with};
use clap::Args;

/// Generate the embedded default latent MDP (or use --config / --data) and verify the theory
/// on it; writes a report directory.
#[derive(Debug, Args)]
#[command(after_help = "Examples:
  adacred verify                                   # embedded default, seed 0, report in ./adacred-report/
  adacred verify --seed 3 --out reports/s3 --save-data data/s3
  adacred verify --data data/ex1                   # a directory written by `adacred generate`
  adacred verify --data shop.csv --schema shop.json  # own columns (no truth: those checks are skipped)
  adacred verify --config my.json                  # a config like `adacred generate --print-default-config`
  adacred verify --with-model                      # + a short AdaCred training and its credit")]
pub struct VerifyArgs {
    /// Seed: of the generated dataset (default 0; overrides a --config file's seed) and of the
    /// randomized learners (with --data: default the seed of its config.json).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Verify on this dataset directory (as written by `adacred generate`); the truth is its
    /// masks.json / weights.json when present, else checks that need it are skipped.
    #[arg(long, value_name = "DIR|FILE", conflicts_with = "config")]
    pub data: Option<PathBuf>,
    /// Generate from this generator config (JSON, or TOML for `.toml`; the schema of
    /// `adacred generate --print-default-config`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Report directory: report.json, report.md and SVG figures.
    #[arg(long, value_name = "DIR", default_value = "adacred-report")]
    pub out: PathBuf,
    /// Also write the dataset directory (trajectories, masks, config) here.
    #[arg(long, value_name = "DIR")]
    pub save_data: Option<PathBuf>,
    /// The user's own columns (with --data FILE: a trajectories CSV / NPY with any columns).
    #[command(flatten)]
    pub own: super::data::SchemaArgs,
    /// Add a short AdaCred training (about 50 s on a 2-core VM), its rollout score and its
    /// credit vs g^min; the run is kept in `<out>/model-run` for `adacred eval` / `credit`.
    #[arg(long)]
    pub with_model: bool,
}

/// Runs `adacred verify`.
///
/// # Errors
/// Bad input (named file / field), I/O errors, and [`ChecksFailed`] after the report is written
/// when a check fails or is not computable.
pub fn run(args: &VerifyArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    if args.data.is_none() && args.own.schema()?.is_some() {
        anyhow::bail!("--schema / --g / --r … describe the columns of --data FILE: give --data");
    }
    let input = match (&args.data, &args.config) {
        (Some(dir), _) => match args.own.schema()? {
            Some(schema) => Input::from_data_with_schema(dir, &schema, args.seed)?,
            None => Input::from_data(dir, args.seed)?,
        },
        (None, Some(file)) => Input::from_config_file(file, args.seed)?,
        (None, None) => Input::default_with_seed(args.seed.unwrap_or(0))?,
    };
    let input_seconds = start.elapsed().as_secs_f64();
    if let Some(dir) = &args.save_data {
        input.dataset.write_dir(dir)?;
    }
    let mut report = {
        let stdout = std::io::stdout();
        let mut out = stdout.lock();
        let opts = Options {
            model_dir: args.with_model.then(|| args.out.join("model-run")),
            model_run: None,
            credit_run: None,
        };
        verify_with(&input, &opts, input_seconds, &mut out)?
    };
    let files = adacred::experiments::report::write_report(&mut report, &args.out)?;
    let total: f64 = report.timings.iter().map(|(_, s)| s).sum();
    println!(
        "report: {} ({} files: {}); {total:.2} s in all",
        args.out.display(),
        files.len(),
        files.join(", ")
    );
    if report.exit_code() != 0 {
        anyhow::bail!(ChecksFailed {
            failed: report.failed(),
            not_computable: report.not_computable(),
        });
    }
    Ok(())
}

/// The error `verify` returns when a check fails or could not be computed on the data (the
/// CLI maps it to exit code 1).
#[derive(Debug)]
pub struct ChecksFailed {
    /// Checks that failed.
    pub failed: usize,
    /// Checks whose stage could not be computed on the data.
    pub not_computable: usize,
}

impl std::fmt::Display for ChecksFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.failed, self.not_computable) {
            (n, 0) => write!(f, "{n} verify check(s) failed"),
            (0, k) => write!(
                f,
                "{k} verify check(s) not computable on this data (see the report)"
            ),
            (n, k) => write!(
                f,
                "{n} verify check(s) failed, {k} not computable on this data (see the report)"
            ),
        }
    }
}

impl std::error::Error for ChecksFailed {}
