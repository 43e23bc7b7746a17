//! Training loop (paper §3.2 "AdaCred training method").
//!
//! [`train`] writes the model side of a run directory ([`RunFile`](crate::RunFile) has the schema):
//! `config.json` ([`RunConfig`]), `data_shape.json` ([`DataShape`]), `checkpoint.safetensors`
//! (parameters + optimizer moments + `meta.step`, rewritten atomically every
//! `checkpoint_every` steps), `metrics.jsonl`, and at the end `model.safetensors` and
//! `summary.json` ([`RunSummary`]). Training resumes from the checkpoint when the directory
//! already has one with the same config.
//!
//! Crash consistency: the checkpoint, then the model, then the summary are written, each
//! atomically, and the summary names the checkpoint (and model) it describes by SHA-256.
//! [`read_summary`] checks that; a rerun on a directory whose checkpoint is already at the end
//! of the call writes nothing when the summary agrees ([`TrainAction::UpToDate`]) and rewrites
//! the summary from the checkpoint and `metrics.jsonl` when a kill left them disagreeing
//! ([`TrainAction::Repaired`]).
//!
//! Determinism: every step draws its batch, dropout and Gumbel noise from
//! `ChaCha8Rng::seed_from_u64(step_seed(seed, step))`, so a resumed run replays exactly the
//! steps it would have taken; with a fixed thread count the parameters are bit-identical.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{Device, Tensor};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::adacred::{CreditMode, DataShape, ForwardOut};
use crate::checkpoint::{
    file_sha256, load_tensors, meta_scalar, meta_tensor, save_tensors, save_tensors_sha256,
    write_json_atomic,
};
use crate::config::{ModelKind, RunConfig};
use crate::data::{TrajectoryData, WindowBatch};
use crate::error::{ModelError, Result};
use crate::metrics::{MetricsLog, MetricsRecord, Progress};
use crate::model::{CREDIT_PREFIX, Model, losses};
use crate::optim::{AdamW, lr_at};
use crate::params::ParamStore;
use crate::run_dir::{RunFile, read_json, require};

/// What a finished [`train`] call reports (also written to `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSummary {
    /// Steps trained in total (both stages): the step of the checkpoint this summary describes.
    pub steps: usize,
    /// Step this call resumed from (`None`: fresh start).
    pub resumed_from: Option<usize>,
    /// Mean total loss over the last `log_every` steps.
    pub final_loss: f64,
    /// Mean action loss over the last `log_every` steps.
    pub final_action_loss: f64,
    /// Mean spatial keep rate over the last logged steps (1 without crediting).
    pub spatial_keep: f64,
    /// Mean temporal keep rate over the last logged steps (1 without crediting).
    pub temporal_keep: f64,
    /// Number of scalar weights.
    pub n_weights: usize,
    /// Wall-clock seconds of this call.
    pub seconds: f64,
    /// The run directory.
    pub out_dir: PathBuf,
    /// SHA-256 (hex) of the `checkpoint.safetensors` this summary describes (`None`: a summary
    /// of an older adacred, which [`read_summary`] cannot check).
    #[serde(default)]
    pub checkpoint_sha256: Option<String>,
    /// SHA-256 (hex) of `model.safetensors` (`None`: the call stopped before the end of the run,
    /// `train.stop_after`, so there is no final model yet).
    #[serde(default)]
    pub model_sha256: Option<String>,
}

/// What a [`train_with_action`] call did to the run directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TrainAction {
    /// Trained steps `from + 1 ..= to` and wrote the checkpoint, (at the end of the run) the
    /// model, and the summary.
    Trained {
        /// Step of the checkpoint it resumed from (0: a fresh start).
        from: usize,
        /// Step trained to.
        to: usize,
    },
    /// The checkpoint was already at (or past) the last step of this call and the summary
    /// describes it: nothing was written.
    UpToDate {
        /// Step of the checkpoint.
        step: usize,
    },
    /// Nothing to train, but `summary.json` did not describe the checkpoint (a kill between
    /// the two writes, a summary of an older adacred): it (and at the end of the run
    /// `model.safetensors`) was rewritten from the checkpoint and `metrics.jsonl`.
    Repaired {
        /// Step of the checkpoint.
        step: usize,
        /// What was wrong with the summary.
        why: String,
    },
}

/// A trained model loaded from a run directory.
#[derive(Debug)]
pub struct TrainedRun {
    /// The run's config.
    pub config: RunConfig,
    /// The data shape the model was built for.
    pub shape: DataShape,
    /// The model.
    pub model: Model,
    /// Its parameters.
    pub params: ParamStore,
}

impl TrainedRun {
    /// Inference forward pass: crediting runs with the top-⌈ρN⌉ rule and dropped tokens are
    /// removed (`drop = true`) or masked; without crediting every token is used.
    ///
    /// # Errors
    /// On a batch that does not match the model.
    pub fn predict(&self, batch: &WindowBatch, drop: bool) -> Result<ForwardOut> {
        self.model.forward(batch, self.inference_mode(drop), None)
    }

    /// Writes `config.json`, `data_shape.json` and `model.safetensors` to `dir` (atomically),
    /// so [`load_run`](crate::load_run) restores this exact model.
    ///
    /// # Errors
    /// [`ModelError::Io`] on file errors.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| ModelError::io(dir, e))?;
        write_json_atomic(&RunFile::Config.path(dir), &self.config)?;
        write_json_atomic(&RunFile::DataShape.path(dir), &self.shape)?;
        save_tensors(&RunFile::Model.path(dir), &self.params.tensors())
    }

    /// The credit mode used at inference by this run.
    pub fn inference_mode(&self, drop: bool) -> CreditMode {
        if self.config.model.credit.enabled && self.model.has_credit() {
            CreditMode::TopK { drop }
        } else {
            CreditMode::Off
        }
    }
}

/// The per-step seed: SplitMix64 of (seed, step), so steps are independent and replayable.
pub(crate) fn step_seed(seed: u64, step: usize) -> u64 {
    let mut z = seed ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xADAC_0000;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn shape_of(data: &TrajectoryData) -> DataShape {
    DataShape {
        n_patches: data.n_patches(),
        patch_dim: data.patch_dim(),
        action_space: data.action_space(),
    }
}

/// The checks before anything is allocated or written: the config's ranges, the data's sizes,
/// and the memory estimate against the memory available. Returns the data's shape.
pub(crate) fn preflight(cfg: &RunConfig, data: &TrajectoryData) -> Result<DataShape> {
    cfg.check()?;
    let shape = shape_of(data);
    shape.check()?;
    cfg.check_memory(&shape, "the run config")?;
    Ok(shape)
}

fn credit_used(cfg: &RunConfig) -> bool {
    cfg.model.credit.enabled && cfg.model.kind == ModelKind::AdaCred
}

fn optimizer(cfg: &RunConfig, ps: &ParamStore, stage: u8) -> Result<AdamW> {
    let frozen: &[&str] = if stage == 1 { &[CREDIT_PREFIX] } else { &[] };
    AdamW::new(ps.trainable(frozen), cfg.train.optim.clone())
}

fn mean_keep(ts: &[candle_core::Tensor]) -> Result<f64> {
    if ts.is_empty() {
        return Ok(1.0);
    }
    let mut s = 0.0;
    for t in ts {
        s += t.mean_all()?.to_scalar::<f32>()? as f64;
    }
    Ok(s / ts.len() as f64)
}

/// Trains `cfg` on `data`, writing the run to `out_dir` (created if missing), resuming from its
/// checkpoint if one exists. Stage 1: action loss with every token (crediting parameters
/// frozen); stage 2: Gumbel-sigmoid crediting and L_action + α·L_eff, each stage with its own
/// warm-up + cosine schedule. With crediting disabled (or for the DT baseline) all steps are
/// stage 1. On a directory whose checkpoint is already at the end of this call the summary on
/// disk is returned and nothing is written ([`train_with_action`] says which happened).
///
/// # Errors
/// [`ModelError::Config`] on an invalid config or a checkpoint of another config or data shape;
/// [`ModelError::OutOfMemory`] if the run would not fit in the memory available;
/// [`ModelError::Data`] if no episode is as long as the context; [`ModelError::Diverged`] naming
/// the step if the loss or gradient becomes NaN/Inf, and the checkpoint kept on disk (if any);
/// [`ModelError::Io`] on file errors.
pub fn train(cfg: &RunConfig, data: &TrajectoryData, out_dir: &Path) -> Result<RunSummary> {
    Ok(train_with_action(cfg, data, out_dir)?.0)
}

/// As [`train`], also saying what the call did ([`TrainAction`]).
///
/// # Errors
/// Those of [`train`].
pub fn train_with_action(
    cfg: &RunConfig,
    data: &TrajectoryData,
    out_dir: &Path,
) -> Result<(RunSummary, TrainAction)> {
    // the whole loop on a rayon worker: forward, backward and optimizer ops then fork inside
    // the pool instead of handing each parallel loop over from this thread
    adacred_kernels::on_pool(|| train_on_pool(cfg, data, out_dir))
}

/// Reads `summary.json` of run directory `dir` and checks that it describes the files next to
/// it: the SHA-256 it records of `checkpoint.safetensors` (and of `model.safetensors`, when it
/// records one) must be theirs.
///
/// # Errors
/// [`ModelError::RunIncomplete`] if the summary or the checkpoint is missing;
/// [`ModelError::Checkpoint`] naming `summary.json` if it is malformed, records no checkpoint
/// hash, or describes other files (rerunning `adacred train` with the same config on the
/// directory rewrites it).
pub fn read_summary(dir: &Path) -> Result<RunSummary> {
    let summary: RunSummary = read_json(dir, RunFile::Summary)?;
    let path = RunFile::Summary.path(dir);
    let stale = |why: String| ModelError::Checkpoint {
        path: path.clone(),
        why: format!(
            "{why}; rerun `adacred train` with the run's config on {} to rewrite it",
            dir.display()
        ),
    };
    let Some(want) = &summary.checkpoint_sha256 else {
        return Err(stale(
            "records no checkpoint_sha256 (written by an older adacred), so it cannot be \
             checked against checkpoint.safetensors"
                .into(),
        ));
    };
    let ck = require(dir, RunFile::Checkpoint)?;
    let have = file_sha256(&ck)?;
    if &have != want {
        return Err(stale(format!(
            "describes the checkpoint of step {} with SHA-256 {}…, but checkpoint.safetensors \
             has SHA-256 {}… (a kill between writing the checkpoint and the summary, or a \
             replaced checkpoint)",
            summary.steps,
            &want[..want.len().min(12)],
            &have[..12]
        )));
    }
    if let Some(want) = &summary.model_sha256 {
        let model = require(dir, RunFile::Model)?;
        let have = file_sha256(&model)?;
        if &have != want {
            return Err(stale(format!(
                "records model.safetensors with SHA-256 {}…, but the file has {}…",
                &want[..want.len().min(12)],
                &have[..12]
            )));
        }
    }
    Ok(summary)
}

/// The step stored in a checkpoint.
fn checkpoint_step(st: &BTreeMap<String, Tensor>) -> usize {
    meta_scalar(st, "meta.step").unwrap_or(0.0) as usize
}

/// A directory whose checkpoint (at `step`, loaded as `st`) is at or past the end of this call:
/// the summary on disk if it describes the checkpoint, else a summary (and, at the end of the
/// run, a model) rewritten from the checkpoint and the metrics log.
#[allow(clippy::too_many_arguments)]
fn nothing_to_train(
    cfg: &RunConfig,
    shape: DataShape,
    out_dir: &Path,
    st: &BTreeMap<String, Tensor>,
    step: usize,
    total: usize,
    device: &Device,
    t0: Instant,
) -> Result<(RunSummary, TrainAction)> {
    let why = match read_summary(out_dir) {
        Ok(s) if s.steps == step && (step < total || s.model_sha256.is_some()) => {
            return Ok((s, TrainAction::UpToDate { step }));
        }
        Ok(s) => format!(
            "summary.json records step {} and {} model (checkpoint: step {step} of {total})",
            s.steps,
            if s.model_sha256.is_some() { "a" } else { "no" }
        ),
        Err(e) => e.to_string(),
    };
    let ck_path = RunFile::Checkpoint.path(out_dir);
    let metrics = RunFile::Metrics.path(out_dir);
    let rec = if metrics.exists() {
        MetricsLog::read(&metrics)?
            .into_iter()
            .find(|r| r.step == step)
    } else {
        None
    };
    let Some(rec) = rec else {
        return Err(ModelError::Checkpoint {
            path: RunFile::Summary.path(out_dir),
            why: format!(
                "{why}; it cannot be rewritten: {} has no record of step {step}, the \
                 checkpoint's (train into a fresh directory)",
                metrics.display()
            ),
        });
    };
    let (_model, ps) = Model::build(&cfg.model, shape, cfg.train.seed, device)?;
    ps.assign(st, &ck_path)?;
    for (file, write) in [(RunFile::Config, true), (RunFile::DataShape, false)] {
        if !file.path(out_dir).exists() {
            if write {
                write_json_atomic(&file.path(out_dir), cfg)?;
            } else {
                write_json_atomic(&file.path(out_dir), &shape)?;
            }
        }
    }
    let model_sha256 = if step >= total {
        // the final parameters are the checkpoint's (written from the same tensors)
        Some(save_tensors_sha256(
            &RunFile::Model.path(out_dir),
            &ps.tensors(),
        )?)
    } else {
        None
    };
    let summary = RunSummary {
        steps: step,
        resumed_from: Some(step),
        final_loss: rec.loss,
        final_action_loss: rec.action_loss,
        spatial_keep: rec.spatial_keep,
        temporal_keep: rec.temporal_keep,
        n_weights: ps.n_weights(),
        seconds: t0.elapsed().as_secs_f64(),
        out_dir: out_dir.to_path_buf(),
        checkpoint_sha256: Some(file_sha256(&ck_path)?),
        model_sha256,
    };
    write_json_atomic(&RunFile::Summary.path(out_dir), &summary)?;
    Ok((summary, TrainAction::Repaired { step, why }))
}

fn train_on_pool(
    cfg: &RunConfig,
    data: &TrajectoryData,
    out_dir: &Path,
) -> Result<(RunSummary, TrainAction)> {
    let shape = preflight(cfg, data)?;
    let t0 = Instant::now();
    let device: Device = cfg.train.device.device()?;
    let k = cfg.model.context_len;
    if data.windows(k).is_empty() {
        return Err(ModelError::Data(format!(
            "no episode has length >= context_len {k}"
        )));
    }
    std::fs::create_dir_all(out_dir).map_err(|e| ModelError::io(out_dir, e))?;
    let cfg_path = RunFile::Config.path(out_dir);
    let ck_path = RunFile::Checkpoint.path(out_dir);
    if ck_path.exists() && cfg_path.exists() {
        let old: RunConfig = read_json(out_dir, RunFile::Config)?;
        if old.model != cfg.model || old.train.seed != cfg.train.seed {
            return Err(ModelError::config(
                "out_dir",
                out_dir.display(),
                "a fresh directory, or one whose checkpoint has the same model config and seed",
            ));
        }
        if RunFile::DataShape.path(out_dir).exists() {
            let old: DataShape = read_json(out_dir, RunFile::DataShape)?;
            if old != shape {
                return Err(ModelError::config(
                    "out_dir",
                    out_dir.display(),
                    format!(
                        "a fresh directory, or one whose checkpoint was trained on data of the \
                         same shape (data_shape.json: {old:?}; this data: {shape:?})"
                    ),
                ));
            }
        }
    }
    let credit = credit_used(cfg);
    let (s1, s2) = if credit {
        (cfg.train.stage1_steps, cfg.train.stage2_steps)
    } else {
        (cfg.train.stage1_steps + cfg.train.stage2_steps, 0)
    };
    let total = s1 + s2;
    let stage_of = |step: usize| if step < s1 { 1u8 } else { 2u8 };
    let end = if cfg.train.stop_after > 0 {
        cfg.train.stop_after.min(total)
    } else {
        total
    };

    let mut start = 0usize;
    let mut resumed_from = None;
    let mut opt_state = None;
    if ck_path.exists() {
        let st = load_tensors(&ck_path, &device)?;
        start = checkpoint_step(&st);
        if start >= end {
            return nothing_to_train(cfg, shape, out_dir, &st, start, total, &device, t0);
        }
        resumed_from = Some(start);
        opt_state = Some(st);
    }
    write_json_atomic(&cfg_path, cfg)?;
    write_json_atomic(&RunFile::DataShape.path(out_dir), &shape)?;
    // a final model of an earlier (shorter, or other) training of this directory is stale now
    let model_path = RunFile::Model.path(out_dir);
    match std::fs::remove_file(&model_path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(ModelError::io(&model_path, e));
        }
        _ => {}
    }

    let (model, ps) = Model::build(&cfg.model, shape, cfg.train.seed, &device)?;
    if let Some(st) = &opt_state {
        ps.assign(st, &ck_path)?;
    }
    let mut stage = stage_of(start.min(total.saturating_sub(1)));
    let mut opt = optimizer(cfg, &ps, stage)?;
    if let Some(st) = &opt_state {
        opt.load_state(st)?;
    }
    let mut log = MetricsLog::open(&RunFile::Metrics.path(out_dir), resumed_from)?;
    let bar = Progress::new(total, start, cfg.train.progress);
    let reward_h = match cfg.model.kind {
        crate::config::ModelKind::AdaCred => cfg.model.credit.reward_horizons,
        crate::config::ModelKind::DecisionTransformer => 0,
    };
    let reward_scale = data.reward_scale();
    let (mut acc_loss, mut acc_act, mut acc_eff, mut acc_s, mut acc_t, mut acc_g, mut acc_n) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0usize);
    let mut acc_rew = 0.0;
    let mut last = (f64::NAN, f64::NAN, 1.0, 1.0);
    let save_ck = |step: usize, opt: &AdamW| -> Result<String> {
        let mut t = ps.tensors();
        t.extend(opt.state()?);
        t.insert("meta.step".into(), meta_tensor(step as f64)?);
        save_tensors_sha256(&ck_path, &t)
    };
    // the checkpoint on disk: (step, SHA-256)
    let mut saved: Option<(usize, String)> = None;
    let diverged =
        |step: usize, what: String, saved: &Option<(usize, String)>| ModelError::Diverged {
            step,
            what,
            checkpoint: ck_path.clone(),
            kept: saved.as_ref().map(|s| s.0).or(resumed_from),
        };
    for step in start..end {
        let st = stage_of(step);
        if st != stage {
            // stage 2 trains the crediting functions too: new optimizer, moments carried over
            let state = opt.state()?;
            opt = optimizer(cfg, &ps, st)?;
            opt.load_state(&state)?;
            stage = st;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(step_seed(cfg.train.seed, step));
        let windows = data.sample_windows(cfg.train.batch_size, k, &mut rng)?;
        let mut batch = data.batch(&windows, k, cfg.train.gamma, cfg.train.rtg_scale, &device)?;
        if reward_h > 0 {
            batch.future =
                Some(data.future_rewards(&windows, k, reward_h, reward_scale, &device)?);
        }
        let mode = if stage == 2 {
            CreditMode::Gumbel {
                tau: cfg.model.credit.tau,
            }
        } else {
            CreditMode::Off
        };
        let out = model.forward(&batch, mode, Some(&mut rng))?;
        let l = losses(&out, &batch, &cfg.model)?;
        let lv = l.total.to_scalar::<f32>()? as f64;
        if !lv.is_finite() {
            return Err(diverged(step + 1, "loss".into(), &saved));
        }
        let (stage_start, stage_len) = if stage == 1 { (0, s1) } else { (s1, s2) };
        let lr = lr_at(
            step - stage_start,
            cfg.train.optim.lr,
            cfg.train.warmup_steps.min(stage_len / 2).max(1),
            stage_len,
            cfg.train.min_lr_frac,
        );
        let grads = l.total.backward()?;
        let info = opt.step(&grads, lr).map_err(|e| match e {
            ModelError::NonFinite { what, .. } => diverged(step + 1, what, &saved),
            e => e,
        })?;
        acc_loss += lv;
        acc_act += l.action.to_scalar::<f32>()? as f64;
        acc_eff += l.eff.to_scalar::<f32>()? as f64;
        acc_rew += l.reward.to_scalar::<f32>()? as f64;
        acc_s += mean_keep(&out.spatial_keep)?;
        acc_t += mean_keep(&out.temporal_keep)?;
        acc_g += info.grad_norm;
        acc_n += 1;
        let done = step + 1;
        if done % cfg.train.log_every == 0 || done == end {
            let n = acc_n as f64;
            let rec = MetricsRecord {
                step: done,
                stage,
                loss: acc_loss / n,
                action_loss: acc_act / n,
                eff_loss: acc_eff / n,
                reward_loss: acc_rew / n,
                spatial_keep: acc_s / n,
                temporal_keep: acc_t / n,
                lr,
                grad_norm: acc_g / n,
                elapsed_s: t0.elapsed().as_secs_f64(),
            };
            log.write(&rec)?;
            bar.update(&rec);
            last = (
                rec.loss,
                rec.action_loss,
                rec.spatial_keep,
                rec.temporal_keep,
            );
            (acc_loss, acc_act, acc_eff, acc_s, acc_t, acc_g, acc_n) =
                (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0);
            acc_rew = 0.0;
        }
        if (cfg.train.checkpoint_every > 0 && done % cfg.train.checkpoint_every == 0) || done == end
        {
            saved = Some((done, save_ck(done, &opt)?));
        }
    }
    bar.finish();
    // the loop ran (start < end) and saved at `end`; then the model, then the summary naming both
    let checkpoint_sha256 = saved.map(|(_, sha)| sha);
    let model_sha256 = if end == total {
        Some(save_tensors_sha256(&model_path, &ps.tensors())?)
    } else {
        None
    };
    let summary = RunSummary {
        steps: end,
        resumed_from,
        final_loss: last.0,
        final_action_loss: last.1,
        spatial_keep: last.2,
        temporal_keep: last.3,
        n_weights: ps.n_weights(),
        seconds: t0.elapsed().as_secs_f64(),
        out_dir: out_dir.to_path_buf(),
        checkpoint_sha256,
        model_sha256,
    };
    write_json_atomic(&RunFile::Summary.path(out_dir), &summary)?;
    Ok((
        summary,
        TrainAction::Trained {
            from: start,
            to: end,
        },
    ))
}
