//! Atomic file writes (temp file + rename) for safetensors checkpoints and JSON documents.
//!
//! A checkpoint is one safetensors file holding the parameters (their own names), the optimizer
//! moments (`optim.*`) and the training position (`meta.step`, `meta.stage`), so the file alone
//! says where training resumes; it is written next to its final name and renamed, so a crash
//! never leaves a half-written checkpoint.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use serde::Serialize;

use adacred_synthetic::SynthError;

use crate::error::{ModelError, Result};

fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(|s| s.to_os_string())
        .unwrap_or_default();
    name.push(format!(".tmp{}", std::process::id()));
    path.with_file_name(name)
}

/// Writes `bytes` to `path` atomically: [`adacred_synthetic::io::write_atomic`] (temp file in
/// the same directory, fsync, rename, fsync of the directory) with its error as this crate's.
///
/// # Errors
/// [`ModelError::Io`] naming the path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    adacred_synthetic::io::write_atomic(path, bytes).map_err(|e| match e {
        SynthError::Io { path, message } => ModelError::Io {
            path,
            source: std::io::Error::other(message),
        },
        other => ModelError::Synthetic(other),
    })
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

/// Saves named tensors as safetensors, atomically.
///
/// # Errors
/// [`ModelError::Candle`] or [`ModelError::Io`].
pub fn save_tensors(path: &Path, tensors: &BTreeMap<String, Tensor>) -> Result<()> {
    let tmp = tmp_path(path);
    let map: HashMap<String, Tensor> = tensors
        .iter()
        .map(|(k, v)| Ok((k.clone(), v.to_device(&Device::Cpu)?.contiguous()?)))
        .collect::<Result<_>>()?;
    candle_core::safetensors::save(&map, &tmp)?;
    std::fs::rename(&tmp, path).map_err(|e| ModelError::io(path, e))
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
