//! Helpers shared by the model's integration tests: the in-crate toy data, its shape, and a
//! tiny AdaCred / DT config.

use adacred_model::toy::toy_trajectories;
use adacred_model::{DataShape, ModelConfig, ModelKind, TrajectoryData};

/// The toy trajectories: 4 latents, 2 actions, 4-value patches, 2 noise patches, 24 rows per
/// episode, seed 11.
pub fn toy(discrete: bool, episodes: usize) -> TrajectoryData {
    toy_trajectories(4, 2, 4, 2, discrete, episodes, 24, 11).unwrap()
}

/// The shape a model is built for from `d`.
pub fn shape(d: &TrajectoryData) -> DataShape {
    DataShape {
        n_patches: d.n_patches(),
        patch_dim: d.patch_dim(),
        action_space: d.action_space(),
    }
}

/// A tiny model: width 16, 2 heads, 2 layers, context 4, keep 50% / 50%.
pub fn tiny(kind: ModelKind) -> ModelConfig {
    let mut c = ModelConfig {
        kind,
        spatial_dim: 16,
        temporal_dim: 16,
        spatial_heads: 2,
        temporal_heads: 2,
        layers: 2,
        mlp_ratio: 2,
        context_len: 4,
        ..ModelConfig::default()
    };
    c.credit.spatial_keep = 0.5;
    c.credit.temporal_keep = 0.5;
    c
}
