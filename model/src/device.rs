//! Compute-device selection as a config / CLI-friendly enum (`cpu` | `cuda`).

use std::fmt;
use std::str::FromStr;

use candle_core::Device;
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result};

/// Which device a model trains and runs on. Serialized as `"cpu"` / `"cuda"`.
///
/// `Cuda` needs the crate's `cuda` cargo feature (off by default); without it,
/// [`DeviceKind::device`] returns [`ModelError::Device`]. Tests never need it.
///
/// ```
/// use adacred_model::DeviceKind;
/// let d: DeviceKind = "cpu".parse().unwrap();
/// assert_eq!(d, DeviceKind::Cpu);
/// assert!(d.device().unwrap().is_cpu());
/// assert!("tpu".parse::<DeviceKind>().is_err());
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeviceKind {
    /// The CPU backend (threads: `RAYON_NUM_THREADS`, read once per process).
    #[default]
    Cpu,
    /// The first CUDA GPU (ordinal 0); needs the `cuda` feature.
    Cuda,
}

impl DeviceKind {
    /// Opens the candle device.
    ///
    /// # Errors
    /// [`ModelError::Device`] if CUDA is requested but unavailable (feature off, no GPU).
    pub fn device(self) -> Result<Device> {
        match self {
            DeviceKind::Cpu => Ok(Device::Cpu),
            DeviceKind::Cuda => Device::new_cuda(0).map_err(|e| ModelError::Device {
                device: "cuda".into(),
                why: format!("{e} (build with `--features cuda` on a machine with a GPU)"),
            }),
        }
    }
}

impl fmt::Display for DeviceKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DeviceKind::Cpu => "cpu",
            DeviceKind::Cuda => "cuda",
        })
    }
}

impl FromStr for DeviceKind {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "cpu" => Ok(DeviceKind::Cpu),
            "cuda" | "gpu" => Ok(DeviceKind::Cuda),
            _ => Err(ModelError::config("device", s, "cpu | cuda")),
        }
    }
}
