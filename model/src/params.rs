//! Named trainable parameters with seeded initialization and two optimizer groups.
//!
//! candle's CPU RNG cannot be seeded (docs/EXPERIMENTS.md), so every initial weight is drawn here from a
//! [`ChaCha8Rng`] seeded by the config: same seed ⇒ bit-identical initial weights. Parameters are
//! kept in a `BTreeMap` by dotted name (`spatial.0.attn.qkv.w`), so iteration order — and with it
//! optimizer updates and checkpoint keys — is deterministic.

use std::collections::BTreeMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::error::{ModelError, Result};

/// Optimizer group of a parameter (minGPT): weight decay applies to `Decay` only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ParamGroup {
    /// Matrices of linear layers: decayed.
    Decay,
    /// Biases, norm gains/offsets, embeddings, mask logits: never decayed.
    NoDecay,
}

/// One named parameter.
#[derive(Debug, Clone)]
pub struct Param {
    /// The trainable variable.
    pub var: Var,
    /// Its optimizer group.
    pub group: ParamGroup,
}

/// The parameters of one model, by name, plus the seeded RNG that initializes them.
///
/// ```
/// use adacred_model::{ParamStore, ParamGroup};
/// let dev = candle_core::Device::Cpu;
/// let mut a = ParamStore::new(7, &dev);
/// let mut b = ParamStore::new(7, &dev);
/// let wa = a.normal("w", &[3, 4], 0.02, ParamGroup::Decay).unwrap();
/// let wb = b.normal("w", &[3, 4], 0.02, ParamGroup::Decay).unwrap();
/// assert_eq!(wa.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
///            wb.flatten_all().unwrap().to_vec1::<f32>().unwrap());
/// assert!(a.normal("w", &[1], 0.02, ParamGroup::Decay).is_err()); // duplicate name
/// ```
#[derive(Debug)]
pub struct ParamStore {
    params: BTreeMap<String, Param>,
    rng: ChaCha8Rng,
    device: Device,
}

impl ParamStore {
    /// An empty store whose initializations draw from `ChaCha8Rng::seed_from_u64(seed)`.
    pub fn new(seed: u64, device: &Device) -> Self {
        ParamStore {
            params: BTreeMap::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            device: device.clone(),
        }
    }

    /// The device parameters live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    fn insert(&mut self, name: &str, t: Tensor, group: ParamGroup) -> Result<Tensor> {
        if self.params.contains_key(name) {
            return Err(ModelError::Checkpoint {
                path: name.into(),
                why: "parameter name registered twice".into(),
            });
        }
        let var = Var::from_tensor(&t)?;
        let out = var.as_tensor().clone();
        self.params.insert(name.to_string(), Param { var, group });
        Ok(out)
    }

    /// A parameter with entries ~ N(0, std²) drawn from the seeded RNG.
    ///
    /// # Errors
    /// If the name is already registered or `std` is not finite and ≥ 0.
    pub fn normal(
        &mut self,
        name: &str,
        shape: &[usize],
        std: f64,
        group: ParamGroup,
    ) -> Result<Tensor> {
        let dist = Normal::new(0.0f64, std)
            .map_err(|_| ModelError::config("init std", std, "finite, >= 0"))?;
        let n: usize = shape.iter().product();
        let v: Vec<f32> = (0..n).map(|_| dist.sample(&mut self.rng) as f32).collect();
        let t = Tensor::from_vec(v, shape, &self.device)?;
        self.insert(name, t, group)
    }

    /// A parameter filled with `value`.
    ///
    /// # Errors
    /// If the name is already registered.
    pub fn constant(
        &mut self,
        name: &str,
        shape: &[usize],
        value: f64,
        group: ParamGroup,
    ) -> Result<Tensor> {
        let t = (Tensor::ones(shape, DType::F32, &self.device)? * value)?;
        self.insert(name, t, group)
    }

    /// Number of parameters (tensors).
    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// True if no parameter is registered.
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// Total number of scalar weights.
    pub fn n_weights(&self) -> usize {
        self.params.values().map(|p| p.var.elem_count()).sum()
    }

    /// All parameters by name, in name order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Param)> {
        self.params.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// The parameter called `name`.
    pub fn get(&self, name: &str) -> Option<&Param> {
        self.params.get(name)
    }

    /// The parameters whose names do not start with any of `frozen_prefixes`.
    pub fn trainable(&self, frozen_prefixes: &[&str]) -> Vec<(String, Param)> {
        self.params
            .iter()
            .filter(|(k, _)| !frozen_prefixes.iter().any(|p| k.starts_with(p)))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    }

    /// The current values by name (detached copies share storage; cheap).
    pub fn tensors(&self) -> BTreeMap<String, Tensor> {
        self.params
            .iter()
            .map(|(k, v)| (k.clone(), v.var.as_detached_tensor()))
            .collect()
    }

    /// Overwrites every parameter from `values` (e.g. a loaded checkpoint).
    ///
    /// # Errors
    /// [`ModelError::Checkpoint`] naming `origin` if a parameter is missing or has another shape.
    pub fn assign(&self, values: &BTreeMap<String, Tensor>, origin: &Path) -> Result<()> {
        for (name, p) in &self.params {
            let t = values.get(name).ok_or_else(|| ModelError::Checkpoint {
                path: origin.into(),
                why: format!("missing parameter `{name}`"),
            })?;
            if t.dims() != p.var.dims() {
                return Err(ModelError::Checkpoint {
                    path: origin.into(),
                    why: format!(
                        "parameter `{name}` has shape {:?}, model expects {:?}",
                        t.dims(),
                        p.var.dims()
                    ),
                });
            }
            p.var
                .set(&t.to_dtype(DType::F32)?.to_device(&self.device)?)?;
        }
        Ok(())
    }
}
