//! Atomic file writes (temp file + rename) for safetensors checkpoints and JSON documents.
//!
//! A checkpoint is one safetensors file holding the parameters (their own names), the optimizer
//! moments (`optim.*`) and the training position (`meta.step`, `meta.stage`), so the file alone
//! says where training resumes. Every file goes through the workspace's one atomic writer
//! ([`adacred_synthetic::io::write_atomic`]: temp file in the same directory, fsync, rename,
//! fsync of the directory), so a crash never leaves a half-written file, and files get the
//! permissions of any other file the process creates (0666 minus the umask).

use std::collections::BTreeMap;
use std::path::Path;

use candle_core::{Device, Tensor};
use serde::Serialize;

use adacred_synthetic::SynthError;
use adacred_synthetic::io::FileDigest;

use crate::error::{ModelError, Result};

/// Writes `bytes` to `path` atomically: [`adacred_synthetic::io::write_atomic`] (temp file in
/// the same directory, fsync, rename, fsync of the directory) with its error as this crate's.
///
/// # Errors
/// [`ModelError::Io`] naming the path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    adacred_synthetic::io::write_atomic(path, bytes).map_err(from_synth)
}

/// A synthetic-crate I/O error as this crate's [`ModelError::Io`] (others wrapped).
fn from_synth(e: SynthError) -> ModelError {
    match e {
        SynthError::Io { path, message } => ModelError::Io {
            path,
            error: std::io::Error::other(message),
        },
        other => ModelError::Synthetic(other),
    }
}

/// Serializes `value` as pretty JSON to `path`, atomically.
///
/// # Errors
/// [`ModelError::Json`] or [`ModelError::Io`].
pub fn write_json_atomic<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut s = serde_json::to_string_pretty(value)?;
    s.push('\n');
    write_atomic(path, s.as_bytes())
}

/// Writes `value` as pretty JSON to `path` atomically (the workspace's one atomic writer,
/// [`adacred_synthetic::io::write_atomic`]), but leaves the file alone if it already holds
/// exactly these bytes (so rerunning a finished run rewrites nothing).
///
/// # Errors
/// [`ModelError::Json`] or [`ModelError::Io`].
pub fn write_json_if_changed<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut s = serde_json::to_string_pretty(value)?;
    s.push('\n');
    if std::fs::read(path).is_ok_and(|old| old == s.as_bytes()) {
        return Ok(());
    }
    write_atomic(path, s.as_bytes())
}

/// Saves named tensors as safetensors, atomically ([`adacred_synthetic::io::write_atomic`]:
/// permissions of any new file, fsync of the file and of its directory).
///
/// # Errors
/// [`ModelError::Candle`] or [`ModelError::Io`].
pub fn save_tensors(path: &Path, tensors: &BTreeMap<String, Tensor>) -> Result<()> {
    save_tensors_sha256(path, tensors).map(|_| ())
}

/// As [`save_tensors`], returning the SHA-256 (lower-case hex) of the bytes written, the
/// identity that `summary.json` records of its checkpoint ([`file_sha256`] reads it back).
///
/// # Errors
/// [`ModelError::Candle`] or [`ModelError::Io`].
pub(crate) fn save_tensors_sha256(
    path: &Path,
    tensors: &BTreeMap<String, Tensor>,
) -> Result<String> {
    let cpu: Vec<(String, Tensor)> = tensors
        .iter()
        .map(|(k, v)| Ok((k.clone(), v.to_device(&Device::Cpu)?.contiguous()?)))
        .collect::<Result<_>>()?;
    // candle's `Tensor` is a safetensors `View`; the same call `candle_core::safetensors::save`
    // makes, but to bytes, so the file is written by the atomic writer
    let bytes = safetensors::tensor::serialize(cpu, None).map_err(|e| ModelError::Checkpoint {
        path: path.into(),
        why: format!("serializing: {e}"),
    })?;
    write_atomic(path, &bytes)?;
    Ok(FileDigest::of(&bytes).sha256)
}

/// SHA-256 (lower-case hex) of the file at `path` (the dataset manifest's digest).
///
/// # Errors
/// [`ModelError::Io`] naming the path.
pub(crate) fn file_sha256(path: &Path) -> Result<String> {
    Ok(FileDigest::of_file(path).map_err(from_synth)?.sha256)
}

/// Loads a safetensors file onto `device`.
///
/// # Errors
/// [`ModelError::Checkpoint`] naming the path if it is missing or unreadable.
pub fn load_tensors(path: &Path, device: &Device) -> Result<BTreeMap<String, Tensor>> {
    if !path.exists() {
        return Err(ModelError::Checkpoint {
            path: path.into(),
            why: "file not found".into(),
        });
    }
    let map = candle_core::safetensors::load(path, device).map_err(|e| ModelError::Checkpoint {
        path: path.into(),
        why: e.to_string(),
    })?;
    Ok(map.into_iter().collect())
}

/// Reads a scalar `meta.*` entry written as a one-element f32 tensor.
pub fn meta_scalar(tensors: &BTreeMap<String, Tensor>, key: &str) -> Option<f64> {
    tensors
        .get(key)
        .and_then(|t| t.flatten_all().ok())
        .and_then(|t| t.to_vec1::<f32>().ok())
        .and_then(|v| v.first().copied())
        .map(f64::from)
}

/// A one-element f32 tensor for a `meta.*` entry.
///
/// # Errors
/// On a tensor error.
pub fn meta_tensor(value: f64) -> Result<Tensor> {
    Ok(Tensor::new(&[value as f32], &Device::Cpu)?)
}
