//! Training loop (paper §3.2 "AdaCred training method").
//!
//! [`train`] writes the model side of a run directory ([`RunFile`](crate::RunFile) has the schema):
//! `config.json` ([`RunConfig`]), `data_shape.json` ([`DataShape`]), `checkpoint.safetensors`
//! (parameters + optimizer moments + `meta.step`, rewritten atomically every
//! `checkpoint_every` steps), `metrics.jsonl`, and at the end `model.safetensors` and
//! `summary.json` ([`RunSummary`]). Training resumes from the checkpoint when the directory
//! already has one with the same config.
//!
//! Determinism: every step draws its batch, dropout and Gumbel noise from
//! `ChaCha8Rng::seed_from_u64(step_seed(seed, step))`, so a resumed run replays exactly the
//! steps it would have taken; with a fixed thread count the parameters are bit-identical.

use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::Device;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::adacred::{CreditMode, DataShape, ForwardOut};
use crate::checkpoint::{load_tensors, meta_scalar, meta_tensor, save_tensors, write_json_atomic};
use crate::config::{ModelKind, RunConfig};
use crate::data::{TrajectoryData, WindowBatch};
use crate::error::{ModelError, Result};
use crate::metrics::{MetricsLog, MetricsRecord, Progress};
use crate::model::{CREDIT_PREFIX, Model, losses};
use crate::optim::{AdamW, lr_at};
use crate::params::ParamStore;
use crate::run_dir::RunFile;

/// What a finished [`train`] call reports (also written to `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Steps trained in total (both stages).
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
/// stage 1.
///
/// # Errors
/// [`ModelError::Config`] on an invalid config or a checkpoint of another config;
/// [`ModelError::Data`] if no episode is as long as the context; [`ModelError::NonFinite`] naming
/// the step if the loss or gradient becomes NaN/Inf (the last good checkpoint is kept);
/// [`ModelError::Io`] on file errors.
pub fn train(cfg: &RunConfig, data: &TrajectoryData, out_dir: &Path) -> Result<RunSummary> {
    // the whole loop on a rayon worker: forward, backward and optimizer ops then fork inside
    // the pool instead of handing each parallel loop over from this thread
    adacred_kernels::on_pool(|| train_on_pool(cfg, data, out_dir))
}

fn train_on_pool(cfg: &RunConfig, data: &TrajectoryData, out_dir: &Path) -> Result<RunSummary> {
    cfg.check()?;
    let t0 = Instant::now();
    let device: Device = cfg.train.device.device()?;
    let k = cfg.model.context_len;
    if data.windows(k).is_empty() {
        return Err(ModelError::Data(format!(
            "no episode has length >= context_len {k}"
        )));
    }
    std::fs::create_dir_all(out_dir).map_err(|e| ModelError::io(out_dir, e))?;
    let shape = shape_of(data);
    let cfg_path = RunFile::Config.path(out_dir);
    let ck_path = RunFile::Checkpoint.path(out_dir);
    if ck_path.exists() && cfg_path.exists() {
        let old: RunConfig = serde_json::from_str(
            &std::fs::read_to_string(&cfg_path).map_err(|e| ModelError::io(&cfg_path, e))?,
        )?;
        if old.model != cfg.model || old.train.seed != cfg.train.seed {
            return Err(ModelError::config(
                "out_dir",
                out_dir.display(),
                "a fresh directory, or one whose checkpoint has the same model config and seed",
            ));
        }
    }
    write_json_atomic(&cfg_path, cfg)?;
    write_json_atomic(&RunFile::DataShape.path(out_dir), &shape)?;

    let (model, ps) = Model::build(&cfg.model, shape, cfg.train.seed, &device)?;
    let credit = credit_used(cfg);
    let (s1, s2) = if credit {
        (cfg.train.stage1_steps, cfg.train.stage2_steps)
    } else {
        (cfg.train.stage1_steps + cfg.train.stage2_steps, 0)
    };
    let total = s1 + s2;
    let stage_of = |step: usize| if step < s1 { 1u8 } else { 2u8 };

    let mut start = 0usize;
    let mut resumed_from = None;
    let mut opt_state = None;
    if ck_path.exists() {
        let st = load_tensors(&ck_path, &device)?;
        ps.assign(&st, &ck_path)?;
        start = meta_scalar(&st, "meta.step").unwrap_or(0.0) as usize;
        resumed_from = Some(start);
        opt_state = Some(st);
    }
    let mut stage = stage_of(start.min(total.saturating_sub(1)));
    let mut opt = optimizer(cfg, &ps, stage)?;
    if let Some(st) = &opt_state {
        opt.load_state(st)?;
    }
    let mut log = MetricsLog::open(&RunFile::Metrics.path(out_dir), resumed_from)?;
    let bar = Progress::new(total, start, cfg.train.progress);
    let (mut acc_loss, mut acc_act, mut acc_eff, mut acc_s, mut acc_t, mut acc_g, mut acc_n) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0usize);
    let mut last = (f64::NAN, f64::NAN, 1.0, 1.0);
    let save_ck = |step: usize, opt: &AdamW| -> Result<()> {
        let mut t = ps.tensors();
        t.extend(opt.state()?);
        t.insert("meta.step".into(), meta_tensor(step as f64)?);
        save_tensors(&ck_path, &t)
    };
    let end = if cfg.train.stop_after > 0 {
        cfg.train.stop_after.min(total)
    } else {
        total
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
        let batch = data.batch(&windows, k, cfg.train.gamma, cfg.train.rtg_scale, &device)?;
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
            return Err(ModelError::NonFinite {
                step: step + 1,
                what: "loss".into(),
            });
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
            ModelError::NonFinite { what, .. } => ModelError::NonFinite {
                step: step + 1,
                what,
            },
            e => e,
        })?;
        acc_loss += lv;
        acc_act += l.action.to_scalar::<f32>()? as f64;
        acc_eff += l.eff.to_scalar::<f32>()? as f64;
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
        }
        if (cfg.train.checkpoint_every > 0 && done % cfg.train.checkpoint_every == 0) || done == end
        {
            save_ck(done, &opt)?;
        }
    }
    bar.finish();
    if end == total {
        save_tensors(&RunFile::Model.path(out_dir), &ps.tensors())?;
    }
    let summary = RunSummary {
        steps: end.max(start),
        resumed_from,
        final_loss: last.0,
        final_action_loss: last.1,
        spatial_keep: last.2,
        temporal_keep: last.3,
        n_weights: ps.n_weights(),
        seconds: t0.elapsed().as_secs_f64(),
        out_dir: out_dir.to_path_buf(),
    };
    write_json_atomic(&RunFile::Summary.path(out_dir), &summary)?;
    Ok(summary)
}
