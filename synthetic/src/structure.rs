//! The structure sampler: random masks that meet exact requests (docs/THEORY.md definitions).
//!
//! Construction, so that |g^min| = d − n_distractors holds by design rather than by luck:
//! 1. choose the distractor set D (n_distractors latents) and put the rest, M, in random order;
//!    the first `n_reward_parents` of M get g→r edges;
//! 2. every later latent j of M gets one edge into a random earlier latent of M, so each has a
//!    directed path to r (a random spanning forest rooted at the reward parents);
//! 3. extra g→g edges with probability `density_gg` on the allowed entries: into M only from M,
//!    into D from anywhere (an edge D → M would give a distractor a path to reward);
//! 4. self-loops, a→g and a→r edges by their densities, exactly `n_r_to_g` r→g edges, exactly
//!    `n_policy_edges` policy edges and `n_unrendered` unrendered latents, uniformly.

use adacred_causal::{Masks, distractors, g_min};
use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use rand::seq::SliceRandom;

use crate::config::StructureSpec;
use crate::error::{Result, SynthError};
use crate::rng::{STRUCTURE_STREAM, stream_rng};

/// Draws masks meeting `spec` exactly (see the module docs), from stream
/// [`STRUCTURE_STREAM`] of `seed`.
///
/// # Errors
/// [`StructureSpec::validate`]'s errors; [`SynthError::ImpossibleStructure`] if the result
/// would violate a request (an internal consistency check).
///
/// ```
/// use adacred_synthetic::{StructureSpec, sample_structure};
/// use adacred_causal::{g_min, distractors};
/// let spec = StructureSpec { d: 8, n_distractors: 3, n_reward_parents: 2, ..Default::default() };
/// let m = sample_structure(&spec, 42).unwrap();
/// assert_eq!(g_min(&m).len(), 5);
/// assert_eq!(distractors(&m).len(), 3);
/// assert_eq!((0..8).filter(|&i| m.g_to_r(i)).count(), 2);
/// let bad = StructureSpec { d: 4, n_distractors: 4, ..Default::default() };
/// assert!(sample_structure(&bad, 0).is_err());
/// ```
pub fn sample_structure(spec: &StructureSpec, seed: u64) -> Result<Masks> {
    spec.validate()?;
    let mut rng = stream_rng(seed, STRUCTURE_STREAM);
    let (d, m) = (spec.d, spec.m);
    let mut masks = Masks::empty(d, m)?;
    let mut order: Vec<usize> = (0..d).collect();
    order.shuffle(&mut rng);
    let (_, minimal) = order.split_at(spec.n_distractors);
    let mut is_min = vec![false; d];
    for &i in minimal {
        is_min[i] = true;
    }
    for &i in &minimal[..spec.n_reward_parents] {
        masks.set_g_to_r(i, true)?;
    }
    for (pos, &j) in minimal.iter().enumerate().skip(spec.n_reward_parents) {
        let target = minimal[rng.random_range(0..pos)];
        masks.set_g_to_g(target, j, true)?;
    }
    for i in 0..d {
        for j in 0..d {
            if i == j {
                continue;
            }
            // allowed: child in D (any parent), or child and parent both in M
            let allowed = !is_min[i] || is_min[j];
            if allowed && !masks.g_to_g(i, j) && bernoulli(&mut rng, spec.density_gg) {
                masks.set_g_to_g(i, j, true)?;
            }
        }
        if spec.self_loops {
            masks.set_g_to_g(i, i, true)?;
        }
        for k in 0..m {
            if bernoulli(&mut rng, spec.density_ag) {
                masks.set_a_to_g(i, k, true)?;
            }
        }
    }
    for k in 0..m {
        if bernoulli(&mut rng, spec.density_ar) {
            masks.set_a_to_r(k, true)?;
        }
    }
    for i in choose(&mut rng, d, spec.n_r_to_g) {
        masks.set_r_to_g(i, true)?;
    }
    for e in choose(&mut rng, m * d, spec.n_policy_edges) {
        masks.set_policy(e / d, e % d, true)?;
    }
    for i in choose(&mut rng, d, spec.n_unrendered) {
        masks.set_g_to_o(i, false)?;
    }
    let gm = g_min(&masks).len();
    if gm != d - spec.n_distractors || distractors(&masks).len() != spec.n_distractors {
        return Err(SynthError::ImpossibleStructure(format!(
            "internal check failed: |g^min| = {gm}, expected {}",
            d - spec.n_distractors
        )));
    }
    Ok(masks)
}

fn bernoulli(rng: &mut ChaCha8Rng, p: f64) -> bool {
    p > 0.0 && rng.random::<f64>() < p
}

/// `k` distinct indices of 0..n, in increasing order.
fn choose(rng: &mut ChaCha8Rng, n: usize, k: usize) -> Vec<usize> {
    let mut all: Vec<usize> = (0..n).collect();
    all.shuffle(rng);
    let mut v = all[..k].to_vec();
    v.sort_unstable();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meets_every_request_across_seeds() {
        let spec = StructureSpec {
            d: 12,
            m: 3,
            n_distractors: 4,
            n_reward_parents: 3,
            n_r_to_g: 2,
            n_policy_edges: 5,
            n_unrendered: 2,
            density_gg: 0.3,
            ..Default::default()
        };
        for seed in 0..30 {
            let m = sample_structure(&spec, seed).unwrap();
            assert_eq!(g_min(&m).len(), 8);
            assert_eq!((0..12).filter(|&i| m.g_to_r(i)).count(), 3);
            assert_eq!((0..12).filter(|&i| m.r_to_g(i)).count(), 2);
            assert_eq!((0..12).filter(|&i| !m.g_to_o(i)).count(), 2);
            let pe = (0..3)
                .flat_map(|k| (0..12).map(move |j| (k, j)))
                .filter(|&(k, j)| m.policy(k, j))
                .count();
            assert_eq!(pe, 5);
            assert!((0..12).all(|i| m.g_to_g(i, i)));
        }
        assert_ne!(
            sample_structure(&spec, 1).unwrap(),
            sample_structure(&spec, 2).unwrap()
        );
    }

    #[test]
    fn impossible_requests_are_typed_errors() {
        for spec in [
            StructureSpec {
                n_distractors: 0,
                ..Default::default()
            },
            StructureSpec {
                d: 5,
                n_distractors: 2,
                n_reward_parents: 4,
                ..Default::default()
            },
            StructureSpec {
                n_reward_parents: 0,
                ..Default::default()
            },
            StructureSpec {
                n_r_to_g: 11,
                ..Default::default()
            },
            StructureSpec {
                n_policy_edges: 21,
                ..Default::default()
            },
            StructureSpec {
                n_unrendered: 10,
                ..Default::default()
            },
        ] {
            assert!(
                matches!(
                    sample_structure(&spec, 0),
                    Err(SynthError::ImpossibleStructure(_))
                ),
                "{spec:?}"
            );
        }
        let bad = StructureSpec {
            density_gg: 1.5,
            ..Default::default()
        };
        match sample_structure(&bad, 0) {
            Err(SynthError::InvalidConfig { field, .. }) => {
                assert_eq!(field, "structure.density_gg")
            }
            e => panic!("{e:?}"),
        }
    }
}
