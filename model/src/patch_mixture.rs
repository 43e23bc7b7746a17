//! The latent MDPs the model is exercised on: linear-quadratic (so the expert LQR policy is the
//! exact optimum, docs/THEORY.md, Theorem 2), rendered as one patch per latent plus pure-noise patches, with a
//! random / medium / expert episode mixture (the paper's D4RL-style mixtures, §4).

use adacred_synthetic::{
    GeneratorConfig, ObservationSpec, PolicySpec, RewardFamily, StructureSource, StructureSpec,
};

/// The few knobs of a patch-observation mixture dataset; [`PatchMixture::config`] turns them
/// into a full generator config (every other field at its default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatchMixture {
    /// Generator seed.
    pub seed: u64,
    /// Latents d.
    pub d: usize,
    /// Latents without a path to the reward.
    pub n_distractors: usize,
    /// Values per patch.
    pub patch_dim: usize,
    /// Pure-noise patches.
    pub distractor_patches: usize,
    /// Episodes.
    pub episodes: usize,
    /// Rows per episode.
    pub horizon: usize,
    /// Fractions of random, medium (damped LQR gain) and expert (LQR) episodes.
    pub mix: [f64; 3],
}

impl PatchMixture {
    /// The companion latent MDP of the model experiments (the ablations; `verify --with-model`
    /// trains on its seed-4 instance at 300 episodes): d = 6 (2 distractors), 4-dim patches + 2
    /// noise patches, 120 × 40 rows, 30% / 30% / 40% random / medium / expert.
    pub fn companion(seed: u64) -> Self {
        PatchMixture {
            seed,
            d: 6,
            n_distractors: 2,
            patch_dim: 4,
            distractor_patches: 2,
            episodes: 120,
            horizon: 40,
            mix: [0.3, 0.3, 0.4],
        }
    }

    /// The generator config: m = 2 actions, every latent rendered, a→r edges dense, a→g at
    /// density 0.5, quadratic reward, medium gain 0.5, action noise 0.1. The generator
    /// validates it (bad sizes are its typed errors).
    pub fn config(&self) -> GeneratorConfig {
        let [random, medium, expert] = self.mix;
        let mut g = GeneratorConfig {
            seed: self.seed,
            structure: StructureSource::Sampled(StructureSpec {
                d: self.d,
                m: 2,
                n_distractors: self.n_distractors,
                density_ar: 1.0,
                density_ag: 0.5,
                ..Default::default()
            }),
            policy: PolicySpec::Mixture {
                random,
                medium,
                expert,
                random_scale: 1.0,
                noise_scale: 0.1,
                medium_gain: 0.5,
            },
            observation: ObservationSpec::Patches {
                patch_dim: self.patch_dim,
                noise_scale: 0.1,
                distractor_patches: self.distractor_patches,
            },
            ..Default::default()
        };
        g.reward.family = RewardFamily::Quadratic;
        g.episodes.n_episodes = self.episodes;
        g.episodes.horizon = self.horizon;
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn companion_config_generates_the_stated_shapes() {
        let g = PatchMixture::companion(0).config();
        let ds = adacred_synthetic::Generator::new(&g)
            .unwrap()
            .generate()
            .unwrap();
        assert_eq!((ds.d(), ds.m(), ds.n_episodes()), (6, 2, 120));
        assert_eq!(crate::patch_latents(&ds).unwrap().len(), 6 + 2);
    }
}
