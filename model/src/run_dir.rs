//! The run directory: one schema for every writer (`adacred train`, `verify --with-model`,
//! [`train_on_dataset`]) and every reader (`adacred eval`, `adacred credit`, [`read_run`]).
//!
//! [`train`](crate::train()) sees only [`TrajectoryData`], so it writes the model side;
//! [`write_dataset_files`] writes the dataset side; [`train_on_dataset`] does both, and is what
//! the CLI's `train` and `verify --with-model` call. [`load_run`] needs the model side only,
//! [`read_run`] (eval, credit) a complete run.

use std::fmt;
use std::path::{Path, PathBuf};

use adacred_causal::{Masks, g_min};
use adacred_synthetic::{Dataset, Generator, GeneratorConfig};
use serde::{Deserialize, Serialize};

use crate::adacred::DataShape;
use crate::adapter::patch_latents;
use crate::checkpoint::{load_tensors, write_json_if_changed};
use crate::config::RunConfig;
use crate::data::TrajectoryData;
use crate::error::{ModelError, Result};
use crate::model::Model;
use crate::train::{RunSummary, TrainAction, TrainedRun, preflight, train_with_action};

/// One file of a run directory: the schema every writer and reader of a run shares.
///
/// | file | content | written by |
/// |---|---|---|
/// | `config.json` | [`RunConfig`] | [`train`](crate::train()) (first), [`TrainedRun::save`] |
/// | `data_shape.json` | [`DataShape`] | [`train`](crate::train()), [`TrainedRun::save`] |
/// | `checkpoint.safetensors` | parameters, AdamW moments, `meta.step` | [`train`](crate::train()), every `checkpoint_every` steps and at the end |
/// | `metrics.jsonl` | one [`MetricsRecord`](crate::MetricsRecord) per logged step | [`train`](crate::train()) |
/// | `model.safetensors` | final parameters | [`train`](crate::train()) at the end, [`TrainedRun::save`] |
/// | `summary.json` | [`RunSummary`](crate::RunSummary) | [`train`](crate::train()) at the end |
/// | `run_data.json` | [`RunData`]: where the episodes came from and the truth to read credit against | [`write_dataset_files`] |
/// | `generator_config.json` | the dataset's [`GeneratorConfig`] (the simulator of `eval`) | [`write_dataset_files`] |
///
/// `adacred train`, `verify --with-model` and [`train_on_dataset`] write all eight;
/// [`load_run`] needs the first two and a weights file, [`read_run`] also the last two.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RunFile {
    /// `config.json`: the [`RunConfig`].
    Config,
    /// `data_shape.json`: the [`DataShape`] the model was built for.
    DataShape,
    /// `checkpoint.safetensors`: parameters, optimizer moments and `meta.step`.
    Checkpoint,
    /// `metrics.jsonl`: the training log.
    Metrics,
    /// `model.safetensors`: the final parameters.
    Model,
    /// `summary.json`: the [`RunSummary`].
    Summary,
    /// `run_data.json`: the [`RunData`].
    RunData,
    /// `generator_config.json`: the dataset's [`GeneratorConfig`].
    GeneratorConfig,
}

impl RunFile {
    /// Every file of a finished, complete run, in the order of the module docs.
    pub const ALL: [RunFile; 8] = [
        RunFile::Config,
        RunFile::DataShape,
        RunFile::Checkpoint,
        RunFile::Metrics,
        RunFile::Model,
        RunFile::Summary,
        RunFile::RunData,
        RunFile::GeneratorConfig,
    ];

    /// The file name inside the run directory.
    ///
    /// ```
    /// assert_eq!(adacred_model::RunFile::RunData.name(), "run_data.json");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            RunFile::Config => "config.json",
            RunFile::DataShape => "data_shape.json",
            RunFile::Checkpoint => "checkpoint.safetensors",
            RunFile::Metrics => "metrics.jsonl",
            RunFile::Model => "model.safetensors",
            RunFile::Summary => "summary.json",
            RunFile::RunData => "run_data.json",
            RunFile::GeneratorConfig => "generator_config.json",
        }
    }

    /// The file's path in run directory `dir`.
    pub fn path(self, dir: &Path) -> PathBuf {
        dir.join(self.name())
    }

    /// Who writes the file, in words (for the error on an incomplete run).
    fn writer(self) -> &'static str {
        match self {
            RunFile::RunData | RunFile::GeneratorConfig => {
                "written by `adacred train`, `verify --with-model` or `train_on_dataset`; \
                 `train` on bare trajectories writes the model side only"
            }
            RunFile::Model | RunFile::Checkpoint => {
                "written by `train`: the checkpoint as it goes, the model at the end"
            }
            _ => "written by `train` when it starts",
        }
    }
}

impl fmt::Display for RunFile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The [`ModelError::RunIncomplete`] error unless `file` exists in `dir`.
pub(crate) fn require(dir: &Path, file: RunFile) -> Result<PathBuf> {
    let path = file.path(dir);
    if path.exists() {
        Ok(path)
    } else {
        Err(ModelError::RunIncomplete {
            dir: dir.to_path_buf(),
            file: file.name(),
            why: file.writer(),
        })
    }
}

/// Reads JSON file `file` of run directory `dir` ([`ModelError::Checkpoint`] naming the file,
/// with serde's message, line and column, if it does not parse).
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(dir: &Path, file: RunFile) -> Result<T> {
    let path = require(dir, file)?;
    let s = std::fs::read_to_string(&path).map_err(|e| ModelError::io(&path, e))?;
    serde_json::from_str(&s).map_err(|e| ModelError::Checkpoint {
        path,
        why: format!("not a valid {file}: {e}"),
    })
}

/// What a run records about its dataset (file `run_data.json`), so that `credit` reads the same
/// held-out episodes the model never trained on, against the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunData {
    /// The dataset directory the run trained on (absolute); `None`: the dataset is regenerated
    /// from `generator_config.json` (it was generated in memory, as by `verify --with-model`).
    pub data: Option<PathBuf>,
    /// Held-out fraction of the episodes (0: none; then `credit` reads every episode).
    pub holdout: f64,
    /// Seed of the episode split (the run's training seed).
    pub split_seed: u64,
    /// Latent of each model patch (`None`: distractor), as [`patch_latents`].
    pub patch_latents: Vec<Option<usize>>,
    /// g^min of the truth, when the dataset carries it.
    pub g_min: Option<Vec<usize>>,
    /// Latents read by the behavior policy (policy mask), when known.
    pub policy_reads: Option<Vec<usize>>,
}

/// Latents j that some action k reads under the policy mask (`None` without one).
fn policy_reads(masks: &Masks) -> Option<Vec<usize>> {
    masks.has_policy().then(|| {
        (0..masks.d())
            .filter(|&j| (0..masks.m()).any(|k| masks.policy(k, j)))
            .collect()
    })
}

impl RunData {
    /// The record of `ds`, loaded from `source` (`None`: regenerated from its config), split
    /// with `holdout` and `split_seed`.
    ///
    /// # Errors
    /// [`ModelError::Config`] unless 0 ≤ `holdout` < 1; [`ModelError::Data`] if `ds` has no
    /// patch observations.
    pub fn from_dataset(
        ds: &Dataset,
        source: Option<PathBuf>,
        holdout: f64,
        split_seed: u64,
    ) -> Result<Self> {
        check_holdout(holdout)?;
        let masks = ds.masks();
        Ok(RunData {
            data: source,
            holdout,
            split_seed,
            patch_latents: patch_latents(ds)?,
            g_min: masks.map(g_min),
            policy_reads: masks.and_then(policy_reads),
        })
    }

    /// The (train, held-out) episode split of the run; held-out is `None` for `holdout == 0`.
    ///
    /// # Errors
    /// [`ModelError::Config`] on a holdout outside [0, 1); [`ModelError::Data`] if the split
    /// leaves a side empty.
    pub fn split(&self, data: TrajectoryData) -> Result<(TrajectoryData, Option<TrajectoryData>)> {
        check_holdout(self.holdout)?;
        if self.holdout == 0.0 {
            return Ok((data, None));
        }
        let (a, b) = data.split(1.0 - self.holdout, self.split_seed)?;
        Ok((a, Some(b)))
    }

    /// The run's dataset again: loaded from [`RunData::data`], or regenerated from `generator`.
    ///
    /// # Errors
    /// [`ModelError::Synthetic`] if the dataset cannot be loaded or generated.
    pub fn dataset(&self, generator: &GeneratorConfig) -> Result<Dataset> {
        Ok(match &self.data {
            Some(dir) => Dataset::load(dir)?,
            None => Generator::new(generator)?.generate()?,
        })
    }
}

fn check_holdout(holdout: f64) -> Result<()> {
    if (0.0..1.0).contains(&holdout) {
        Ok(())
    } else {
        Err(ModelError::config("holdout", holdout, "0 <= holdout < 1"))
    }
}

/// Writes the dataset side of run directory `dir` (created if missing): `run_data.json` and
/// `generator_config.json`, atomically; a file that already has this content is left as it is.
///
/// # Errors
/// [`ModelError::Io`] on file errors.
pub fn write_dataset_files(dir: &Path, data: &RunData, generator: &GeneratorConfig) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| ModelError::io(dir, e))?;
    write_json_if_changed(&RunFile::GeneratorConfig.path(dir), generator)?;
    write_json_if_changed(&RunFile::RunData.path(dir), data)
}

/// What [`train_on_dataset`] returns.
#[derive(Debug, Clone)]
pub struct DatasetRun {
    /// The training summary.
    pub summary: RunSummary,
    /// The dataset record written to `run_data.json`.
    pub run_data: RunData,
    /// The held-out episodes (`None` for `holdout == 0`).
    pub held_out: Option<TrajectoryData>,
    /// What training did ([`TrainAction::UpToDate`]: the run was already trained).
    pub action: TrainAction,
}

/// Trains `cfg` on the patch dataset `ds` and writes a complete run to `out_dir`: the dataset
/// side ([`write_dataset_files`], with `source` as [`RunData::data`]) and then
/// [`train`](crate::train()) on the episodes left after holding out `holdout` of them (split
/// seed: the training seed).
///
/// # Errors
/// [`ModelError::Data`] if `ds` has no generator config or no patch observations;
/// [`ModelError::Config`] on a holdout outside [0, 1), an invalid `cfg`, or an `out_dir`
/// holding a run on other data or another split; the errors of [`train`](crate::train()).
pub fn train_on_dataset(
    cfg: &RunConfig,
    ds: &Dataset,
    source: Option<PathBuf>,
    holdout: f64,
    out_dir: &Path,
) -> Result<DatasetRun> {
    cfg.check()?;
    let generator = ds.config().ok_or_else(|| {
        ModelError::Data(
            "the dataset has no generator config (config.json): `eval` needs it to build the \
             simulator"
                .into(),
        )
    })?;
    let run_data = RunData::from_dataset(ds, source, holdout, cfg.train.seed)?;
    let (train_data, held_out) = run_data.split(TrajectoryData::from_dataset(ds)?)?;
    let rd_path = RunFile::RunData.path(out_dir);
    if RunFile::Checkpoint.path(out_dir).exists() && rd_path.exists() {
        // a run in progress (or finished) trained on the split that run_data.json records
        let old: RunData = read_json(out_dir, RunFile::RunData)?;
        if old != run_data {
            return Err(ModelError::config(
                "out_dir",
                out_dir.display(),
                format!(
                    "a fresh directory, or one whose run trained on the same data and split \
                     ({} records data {}, holdout {}, split seed {}; this call: data {}, \
                     holdout {}, split seed {})",
                    rd_path.display(),
                    old.data
                        .as_ref()
                        .map_or("(regenerated)".into(), |p| p.display().to_string()),
                    old.holdout,
                    old.split_seed,
                    run_data
                        .data
                        .as_ref()
                        .map_or("(regenerated)".into(), |p| p.display().to_string()),
                    run_data.holdout,
                    run_data.split_seed
                ),
            ));
        }
    }
    // the checks of `train` (sizes, memory) come before any file is written
    preflight(cfg, &train_data)?;
    write_dataset_files(out_dir, &run_data, generator)?;
    let (summary, action) = train_with_action(cfg, &train_data, out_dir)?;
    Ok(DatasetRun {
        summary,
        run_data,
        held_out,
        action,
    })
}

/// Loads the model of a run directory (`config.json`, `data_shape.json` and
/// `model.safetensors`, or the checkpoint if the run did not finish) onto the config's device.
///
/// # Errors
/// [`ModelError::RunIncomplete`] naming the first missing file; [`ModelError::Checkpoint`] /
/// [`ModelError::Io`] if a file is unreadable or does not match; [`ModelError::InFile`] if
/// `config.json` or `data_shape.json` has a value out of range.
pub fn load_run(dir: &Path) -> Result<TrainedRun> {
    let config: RunConfig = read_json(dir, RunFile::Config)?;
    config
        .check()
        .map_err(|e| e.in_file(RunFile::Config.path(dir)))?;
    let shape: DataShape = read_json(dir, RunFile::DataShape)?;
    shape
        .check()
        .map_err(|e| e.in_file(RunFile::DataShape.path(dir)))?;
    let path = require(dir, RunFile::Model)
        .or_else(|e| require(dir, RunFile::Checkpoint).map_err(|_| e))?;
    let device = config.train.device.device()?;
    let (model, params) = Model::build(&config.model, shape, config.train.seed, &device)?;
    params.assign(&load_tensors(&path, &device)?, &path)?;
    Ok(TrainedRun {
        config,
        shape,
        model,
        params,
    })
}

/// A complete run read back by [`read_run`].
#[derive(Debug)]
pub struct SavedRun {
    /// The trained model.
    pub model: TrainedRun,
    /// The dataset record.
    pub data: RunData,
    /// The dataset's generator config (the simulator of the rollouts).
    pub generator: GeneratorConfig,
}

impl SavedRun {
    /// The episodes `credit` reads: the run's held-out episodes, or all of them if it held none
    /// out (the dataset is reloaded or regenerated, [`RunData::dataset`]).
    ///
    /// # Errors
    /// The errors of [`RunData::dataset`] and [`RunData::split`].
    pub fn analysis_data(&self) -> Result<TrajectoryData> {
        let ds = self.data.dataset(&self.generator)?;
        let (train_part, held) = self.data.split(TrajectoryData::from_dataset(&ds)?)?;
        Ok(held.unwrap_or(train_part))
    }
}

/// Reads a complete run directory for `eval` and `credit`: the model ([`load_run`]),
/// `run_data.json` and `generator_config.json`.
///
/// # Errors
/// [`ModelError::RunIncomplete`] naming the first missing file; the errors of [`load_run`].
pub fn read_run(dir: &Path) -> Result<SavedRun> {
    // the cheap dataset-side files first: a run without them fails before the model loads
    let data = read_json(dir, RunFile::RunData)?;
    let generator = read_json(dir, RunFile::GeneratorConfig)?;
    Ok(SavedRun {
        model: load_run(dir)?,
        data,
        generator,
    })
}
