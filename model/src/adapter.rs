//! Adapter from the synthetic generator's datasets to [`TrajectoryData`] (docs/EXPERIMENTS.md: one patch
//! token per rendered latent, then the distractor patches).
//!
//! Row t of a synthetic episode holds (g_t, a_t, r_t) with r_t earned by a_{t−1} (docs/THEORY.md, Definitions),
//! which is exactly the [`crate::data`] convention, so rows map to steps one to one. Patches are
//! reordered (stably) so that latent patches come first in increasing latent order and the
//! distractor patches follow in their stored order; [`patch_latents`] gives the latent of each
//! patch in that order.

use adacred_synthetic::{Dataset, ObservationLayout};

use crate::data::{ActionSpace, Episode, TrajectoryData};
use crate::error::{ModelError, Result};

/// The patch permutation: position j of the model's patches reads stored token `order[j]`.
fn patch_order(layout: &ObservationLayout) -> Vec<usize> {
    let mut order: Vec<usize> = (0..layout.token_latent.len()).collect();
    // latent patches (Some) first by latent index, then distractors (None) in stored order
    order.sort_by_key(|&j| match layout.token_latent[j] {
        Some(i) => (0, i),
        None => (1, j),
    });
    order
}

fn patch_layout(ds: &Dataset) -> Result<&ObservationLayout> {
    let obs = ds.observations().ok_or_else(|| {
        ModelError::Data(
            "dataset has no stored observations: the model needs patch observations \
             (generator config `observation: {\"kind\": \"patches\", ..}`)"
                .into(),
        )
    })?;
    if obs.layout.kind != "patches" {
        return Err(ModelError::Data(format!(
            "dataset observations are `{}`; the model needs `patches` (generator config \
             `observation.kind = \"patches\"`)",
            obs.layout.kind
        )));
    }
    Ok(&obs.layout)
}

/// The latent rendered by each model patch (latent patches first in latent order, then `None`
/// for each distractor patch), i.e. the patch order of [`TrajectoryData::from_dataset`].
///
/// # Errors
/// [`ModelError::Data`] if the dataset has no patch observations.
pub fn patch_latents(ds: &Dataset) -> Result<Vec<Option<usize>>> {
    let layout = patch_layout(ds)?;
    Ok(patch_order(layout)
        .into_iter()
        .map(|j| layout.token_latent[j])
        .collect())
}

/// Reorders one stored observation row (tokens in `layout` order) into model patch order.
pub(crate) fn reorder_row(order: &[usize], p: usize, row: &[f64], out: &mut Vec<f32>) {
    for &j in order {
        out.extend(row[j * p..(j + 1) * p].iter().map(|&x| x as f32));
    }
}

/// The patch permutation of an observation layout (public to the rollout module).
pub(crate) fn layout_order(layout: &ObservationLayout) -> Vec<usize> {
    patch_order(layout)
}

impl TrajectoryData {
    /// Converts a synthetic [`Dataset`] with patch observations: one [`Episode`] per dataset
    /// episode, observations `[T, n_patches, patch_dim]` with latent patches first (latent
    /// order) then distractors, actions as stored (discrete: level codes), rewards r_t.
    ///
    /// ```
    /// use adacred_model::TrajectoryData;
    /// use adacred_synthetic::{Generator, GeneratorConfig, ObservationSpec};
    /// let mut cfg = GeneratorConfig::default();
    /// cfg.episodes.n_episodes = 2;
    /// cfg.episodes.horizon = 6;
    /// cfg.observation = ObservationSpec::Patches { patch_dim: 3, noise_scale: 0.1, distractor_patches: 2 };
    /// let ds = Generator::new(&cfg).unwrap().generate().unwrap();
    /// let data = TrajectoryData::from_dataset(&ds).unwrap();
    /// assert_eq!(data.patch_dim(), 3);
    /// assert_eq!(data.episodes().len(), 2);
    /// assert_eq!(data.n_steps(), 12);
    /// ```
    ///
    /// # Errors
    /// [`ModelError::Data`] if the dataset has no patch observations (the message names the
    /// config field to set), or as [`TrajectoryData::new`].
    pub fn from_dataset(ds: &Dataset) -> Result<TrajectoryData> {
        let layout = patch_layout(ds)?;
        let p = layout.token_dim;
        let n = layout.token_latent.len();
        let order = patch_order(layout);
        let action_space = match ds.action_levels() {
            Some(k) => ActionSpace::Discrete { n: k },
            None => ActionSpace::Continuous { dim: ds.m() },
        };
        let mut episodes = Vec::with_capacity(ds.n_episodes());
        for ep in ds.iter_episodes() {
            let t = ep.len();
            let raw = ep.observations().ok_or_else(|| {
                ModelError::Data(format!("episode {} has no observations", ep.info.id))
            })?;
            let mut observations = Vec::with_capacity(t * n * p);
            for row in raw.chunks_exact(n * p) {
                reorder_row(&order, p, row, &mut observations);
            }
            episodes.push(Episode {
                observations,
                actions: ep.actions().iter().map(|&a| a as f32).collect(),
                rewards: ep.rewards().iter().map(|&r| r as f32).collect(),
            });
        }
        TrajectoryData::new(n, p, action_space, episodes)
    }
}
