//! What `adacred verify` runs on: the embedded default, a generator config file, or a dataset
//! directory written by `adacred generate` (with or without its truth).

use std::path::{Path, PathBuf};

use crate::error::{ExperimentsError, Result};
use adacred_causal::Masks;
use adacred_synthetic::{Dataset, Generator, GeneratorConfig, Weights};
use serde::Serialize;

/// Where the dataset came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Source {
    /// The embedded default config (`adacred generate --print-default-config`) with a seed.
    Default,
    /// A generator config file (JSON, or TOML by the `.toml` extension).
    Config {
        /// The file.
        path: PathBuf,
    },
    /// A dataset directory (or trajectories file) as written by `adacred generate`.
    Data {
        /// The directory.
        path: PathBuf,
    },
}

/// The dataset, its truth where known, and the seed of every randomized learner.
#[derive(Debug, Clone)]
pub struct Input {
    /// Where it came from.
    pub source: Source,
    /// The generator config (absent for a dataset directory without `config.json`).
    pub config: Option<GeneratorConfig>,
    /// The trajectories.
    pub dataset: Dataset,
    /// The true masks (absent for a dataset directory without `masks.json`: checks that need
    /// the truth are then reported as skipped).
    pub masks: Option<Masks>,
    /// The true weights (absent without `weights.json`).
    pub weights: Option<Weights>,
    /// Seed of stability subsamples, CV folds and the world model's initialization.
    pub seed: u64,
}

impl Input {
    fn generated(source: Source, config: GeneratorConfig) -> Result<Input> {
        let generator = Generator::new(&config)?;
        let dataset = generator.generate()?;
        Ok(Input {
            source,
            seed: config.seed,
            masks: Some(generator.masks().clone()),
            weights: Some(generator.weights().clone()),
            config: Some(config),
            dataset,
        })
    }

    /// The embedded default config with `seed`, generated.
    ///
    /// ```
    /// let input = adacred_experiments::verify::Input::default_with_seed(0).unwrap();
    /// assert_eq!((input.dataset.d(), input.seed), (10, 0));
    /// assert!(input.masks.is_some());
    /// ```
    ///
    /// # Errors
    /// Generator errors (none for the embedded default).
    pub fn default_with_seed(seed: u64) -> Result<Input> {
        Input::generated(
            Source::Default,
            GeneratorConfig {
                seed,
                ..GeneratorConfig::default()
            },
        )
    }

    /// A generator config file (`.toml` is TOML, anything else JSON; the schema of
    /// `adacred generate --print-default-config`), generated; `seed` overrides its `seed`.
    ///
    /// # Errors
    /// Unreadable file, syntax errors, unknown fields or out-of-range values — the message names
    /// the file and the field.
    pub fn from_config_file(path: &Path, seed: Option<u64>) -> Result<Input> {
        let mut config = read_config(path)?;
        if let Some(s) = seed {
            config.seed = s;
        }
        Input::generated(
            Source::Config {
                path: path.to_path_buf(),
            },
            config,
        )
        .map_err(|e| ExperimentsError::Generating {
            file: path.to_path_buf(),
            source: Box::new(e),
        })
    }

    /// A dataset directory written by `adacred generate` (or a bare trajectories CSV / NPY).
    /// The truth is its `masks.json` / `weights.json` when present. The learners' seed is
    /// `seed`, else the seed of its `config.json`, else 0 — so the directory of a generated
    /// default reproduces the default's run.
    ///
    /// # Errors
    /// Every reading / validation error, naming the offending file.
    pub fn from_data(path: &Path, seed: Option<u64>) -> Result<Input> {
        if path.is_dir() {
            // validate the config here so that its errors name the file (the reader's
            // validation error names only the field)
            let cfg = path.join(adacred_synthetic::io::dir::names::CONFIG);
            if cfg.exists() {
                read_config(&cfg)?;
            }
        }
        let dataset = Dataset::load(path).map_err(|e| {
            use adacred_synthetic::SynthError;
            use adacred_synthetic::io::dir::names;
            let names_a_file = e.to_string().contains(&path.display().to_string());
            // the cross-file checks of the reader name the argument, not the file
            let culprit = match &e {
                SynthError::InvalidArgument { name, .. } if !names_a_file => match *name {
                    "masks" => Some(names::MASKS),
                    "weights" => Some(names::WEIGHTS),
                    "observations" => Some(names::OBS_NPY),
                    _ => None,
                },
                _ => None,
            };
            ExperimentsError::Dataset {
                path: path.to_path_buf(),
                culprit: culprit.map(|file| path.join(file)),
                source: Box::new(e),
            }
        })?;
        let config = dataset.config().cloned();
        Ok(Input {
            source: Source::Data {
                path: path.to_path_buf(),
            },
            seed: seed.or(config.as_ref().map(|c| c.seed)).unwrap_or(0),
            masks: dataset.masks().cloned(),
            weights: dataset.weights().cloned(),
            config,
            dataset,
        })
    }

    /// The user's own trajectories file read through `schema` (columns in any order, the
    /// user's names in every output); there is no truth, so checks that need one are skipped.
    /// The learners' seed is `seed`, else 0.
    ///
    /// # Errors
    /// Every reading / validation error, naming the file, line and column.
    pub fn from_data_with_schema(
        path: &Path,
        schema: &adacred_synthetic::Schema,
        seed: Option<u64>,
    ) -> Result<Input> {
        let load =
            Dataset::load_with_schema(path, schema).map_err(|e| ExperimentsError::Dataset {
                path: path.to_path_buf(),
                culprit: None,
                source: Box::new(e),
            })?;
        if !load.ignored.is_empty() {
            eprintln!(
                "note: {} column(s) not named by the schema, ignored: {}",
                load.ignored.len(),
                load.ignored.join(", ")
            );
        }
        Ok(Input {
            source: Source::Data {
                path: path.to_path_buf(),
            },
            seed: seed.unwrap_or(0),
            masks: None,
            weights: None,
            config: None,
            dataset: load.dataset,
        })
    }

    /// One line: what the run is on.
    pub fn describe(&self) -> String {
        match &self.source {
            Source::Default => format!("embedded default dataset (seed {})", self.seed),
            Source::Config { path } => {
                format!("config {} (seed {})", path.display(), self.seed)
            }
            Source::Data { path } => format!(
                "dataset {} ({}; learner seed {})",
                path.display(),
                if self.masks.is_some() {
                    "truth from its masks.json"
                } else {
                    "no masks.json: checks that need the truth are skipped"
                },
                self.seed
            ),
        }
    }
}

/// Reads and validates a generator config file (JSON, or TOML for `.toml`), through
/// [`GeneratorConfig::from_file`]: errors name the file and the line in it.
///
/// # Errors
/// I/O, syntax, unknown fields, out-of-range values; the message names the file and the field.
pub fn read_config(path: &Path) -> Result<GeneratorConfig> {
    Ok(GeneratorConfig::from_file(path)?)
}
