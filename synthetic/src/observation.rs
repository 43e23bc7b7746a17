//! Observation models o_t = obs(c_go ⊙ g_t, ε^o_t) (docs/THEORY.md, Definitions, §6): identity, patch tokens
//! (one token per rendered latent plus pure-noise distractor tokens), linear mixing.

use adacred_causal::Masks;
use rand::Rng;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::config::ObservationSpec;

/// The fixed parameters of an observation model (part of `weights.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ObservationParams {
    /// o_t = (g_{i,t} : i ∈ rendered).
    Identity {
        /// Rendered latents (c_go = 1), increasing.
        rendered: Vec<usize>,
    },
    /// Token j < #rendered renders latent `rendered[j]`:
    /// `token[j][k] = v[j][k]·tanh(u[j][k]·g_{rendered[j],t} + b[j][k]) + noise_scale·N(0,1)`;
    /// the `distractor_patches` tokens after them are N(0, 1) noise.
    Patches {
        /// Rendered latents, increasing.
        rendered: Vec<usize>,
        /// Token dimension p.
        patch_dim: usize,
        /// Token noise standard deviation.
        noise_scale: f64,
        /// Number of pure-noise tokens appended.
        distractor_patches: usize,
        /// Input slopes, #rendered × p (magnitudes in [0.5, 2], random signs).
        u: Vec<Vec<f64>>,
        /// Offsets, #rendered × p, in [−1, 1].
        b: Vec<Vec<f64>>,
        /// Output scales, #rendered × p (magnitudes in [0.5, 1.5], random signs).
        v: Vec<Vec<f64>>,
    },
    /// o_t = M (g_{i,t})_{i ∈ rendered} + noise_scale·N(0, I).
    LinearMixing {
        /// Rendered latents, increasing.
        rendered: Vec<usize>,
        /// Mixing matrix, dim × #rendered, entries N(0, 1/#rendered).
        matrix: Vec<Vec<f64>>,
        /// Noise standard deviation.
        noise_scale: f64,
    },
}

/// How an observation vector is laid out (what `observations.json` records).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationLayout {
    /// `identity`, `patches` or `linear_mixing`.
    pub kind: String,
    /// Length of one observation vector.
    pub dim: usize,
    /// Token length p (patches), else `dim`.
    pub token_dim: usize,
    /// For each token: the latent it renders, or `None` for a distractor patch (patches); for
    /// the other kinds one entry per output coordinate (`Some(i)` for identity, `None` mixing).
    pub token_latent: Vec<Option<usize>>,
}

fn signed<R: Rng + ?Sized>(rng: &mut R, lo: f64, hi: f64) -> f64 {
    let x = rng.random_range(lo..=hi);
    if rng.random::<bool>() { x } else { -x }
}

impl ObservationParams {
    /// Draws the model's fixed parameters for `spec` and the rendered set of `masks`.
    pub fn sample<R: Rng + ?Sized>(spec: &ObservationSpec, masks: &Masks, rng: &mut R) -> Self {
        let rendered: Vec<usize> = (0..masks.d()).filter(|&i| masks.g_to_o(i)).collect();
        match *spec {
            ObservationSpec::Identity => ObservationParams::Identity { rendered },
            ObservationSpec::Patches {
                patch_dim,
                noise_scale,
                distractor_patches,
            } => {
                let n = rendered.len();
                let mut draw = |lo: f64, hi: f64, sign: bool| -> Vec<Vec<f64>> {
                    (0..n)
                        .map(|_| {
                            (0..patch_dim)
                                .map(|_| {
                                    if sign {
                                        signed(rng, lo, hi)
                                    } else {
                                        rng.random_range(lo..=hi)
                                    }
                                })
                                .collect()
                        })
                        .collect()
                };
                let u = draw(0.5, 2.0, true);
                let b = draw(-1.0, 1.0, false);
                let v = draw(0.5, 1.5, true);
                ObservationParams::Patches {
                    rendered,
                    patch_dim,
                    noise_scale,
                    distractor_patches,
                    u,
                    b,
                    v,
                }
            }
            ObservationSpec::LinearMixing { dim, noise_scale } => {
                let sd = 1.0 / (rendered.len() as f64).sqrt();
                let matrix = (0..dim)
                    .map(|_| {
                        (0..rendered.len())
                            .map(|_| {
                                let z: f64 = StandardNormal.sample(rng);
                                sd * z
                            })
                            .collect()
                    })
                    .collect();
                ObservationParams::LinearMixing {
                    rendered,
                    matrix,
                    noise_scale,
                }
            }
        }
    }

    /// Length of one observation vector.
    pub fn dim(&self) -> usize {
        match self {
            ObservationParams::Identity { rendered } => rendered.len(),
            ObservationParams::Patches {
                rendered,
                patch_dim,
                distractor_patches,
                ..
            } => (rendered.len() + distractor_patches) * patch_dim,
            ObservationParams::LinearMixing { matrix, .. } => matrix.len(),
        }
    }

    /// Whether observations are stored and written (`false` for identity: they equal g).
    pub fn is_stored(&self) -> bool {
        !matches!(self, ObservationParams::Identity { .. })
    }

    /// The layout of an observation vector.
    pub fn layout(&self) -> ObservationLayout {
        match self {
            ObservationParams::Identity { rendered } => ObservationLayout {
                kind: "identity".into(),
                dim: rendered.len(),
                token_dim: rendered.len(),
                token_latent: rendered.iter().map(|&i| Some(i)).collect(),
            },
            ObservationParams::Patches {
                rendered,
                patch_dim,
                distractor_patches,
                ..
            } => ObservationLayout {
                kind: "patches".into(),
                dim: self.dim(),
                token_dim: *patch_dim,
                token_latent: rendered
                    .iter()
                    .map(|&i| Some(i))
                    .chain(std::iter::repeat_n(None, *distractor_patches))
                    .collect(),
            },
            ObservationParams::LinearMixing { matrix, .. } => ObservationLayout {
                kind: "linear_mixing".into(),
                dim: matrix.len(),
                token_dim: matrix.len(),
                token_latent: vec![None; matrix.len()],
            },
        }
    }

    /// Renders o_t from the latent vector `g` into `out` (length [`Self::dim`]), drawing the
    /// observation noise from `rng`.
    pub fn render<R: Rng + ?Sized>(&self, g: &[f64], rng: &mut R, out: &mut [f64]) {
        match self {
            ObservationParams::Identity { rendered } => {
                for (o, &i) in out.iter_mut().zip(rendered) {
                    *o = g[i];
                }
            }
            ObservationParams::Patches {
                rendered,
                patch_dim,
                noise_scale,
                u,
                b,
                v,
                ..
            } => {
                let p = *patch_dim;
                for (j, &i) in rendered.iter().enumerate() {
                    let x = g[i];
                    for k in 0..p {
                        let z: f64 = StandardNormal.sample(rng);
                        out[j * p + k] = v[j][k] * (u[j][k] * x + b[j][k]).tanh() + noise_scale * z;
                    }
                }
                for o in &mut out[rendered.len() * p..] {
                    *o = StandardNormal.sample(rng);
                }
            }
            ObservationParams::LinearMixing {
                rendered,
                matrix,
                noise_scale,
            } => {
                for (o, row) in out.iter_mut().zip(matrix) {
                    let z: f64 = StandardNormal.sample(rng);
                    *o = row
                        .iter()
                        .zip(rendered)
                        .map(|(w, &i)| w * g[i])
                        .sum::<f64>()
                        + noise_scale * z;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream_rng;

    #[test]
    fn patches_render_only_rendered_latents() {
        let mut masks = Masks::empty(3, 1).unwrap();
        masks.set_g_to_o(1, false).unwrap();
        let spec = ObservationSpec::Patches {
            patch_dim: 4,
            noise_scale: 0.0,
            distractor_patches: 2,
        };
        let params = ObservationParams::sample(&spec, &masks, &mut stream_rng(1, 0));
        assert_eq!(params.dim(), (2 + 2) * 4);
        let lay = params.layout();
        assert_eq!(lay.token_latent, vec![Some(0), Some(2), None, None]);
        let mut rng = stream_rng(2, 0);
        let mut o1 = vec![0.0; params.dim()];
        let mut o2 = vec![0.0; params.dim()];
        params.render(&[0.3, -1.0, 0.7], &mut rng, &mut o1);
        params.render(&[0.3, 5.0, 0.7], &mut rng, &mut o2);
        // no noise: the rendered tokens ignore g1 entirely
        assert_eq!(o1[..8], o2[..8]);
        // but they do depend on the rendered latent
        let mut o3 = vec![0.0; params.dim()];
        params.render(&[0.9, -1.0, 0.7], &mut rng, &mut o3);
        assert_ne!(o1[..4], o3[..4]);
    }
}
