//! Shared pieces of the causal benchmarks (each bench includes this module).
#![allow(dead_code)]

use adacred_causal::{LinearGaussianSem, LinearGaussianSemData};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

/// Edge probabilities of [`sparse_sem`]'s blocks.
pub struct Densities {
    /// g→g, r→g and g→r entries.
    pub state: f64,
    /// a→g entries.
    pub a_to_g: f64,
    /// a→r entries.
    pub a_to_r: f64,
}

impl Densities {
    /// The same probability for every block.
    pub fn uniform(p: f64) -> Self {
        Densities {
            state: p,
            a_to_g: p,
            a_to_r: p,
        }
    }
}

/// A sparse generic SEM: each entry an edge with its block's probability, |w| ∈ [0.3, 0.9] with
/// a random sign, unit noises; the transition block (g, r) rescaled to spectral radius ≤ 0.8
/// so the chain is stable.
pub fn sparse_sem(d: usize, m: usize, p: &Densities, seed: u64) -> LinearGaussianSem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let w = |rng: &mut ChaCha8Rng, p: f64| -> f64 {
        if rng.random_bool(p) {
            let s = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            s * rng.random_range(0.3..0.9)
        } else {
            0.0
        }
    };
    let mut data = LinearGaussianSemData {
        g_to_g: (0..d)
            .map(|_| (0..d).map(|_| w(&mut rng, p.state)).collect())
            .collect(),
        a_to_g: (0..d)
            .map(|_| (0..m).map(|_| w(&mut rng, p.a_to_g)).collect())
            .collect(),
        r_to_g: (0..d).map(|_| w(&mut rng, p.state)).collect(),
        g_to_r: (0..d).map(|_| w(&mut rng, p.state)).collect(),
        a_to_r: (0..m).map(|_| w(&mut rng, p.a_to_r)).collect(),
        noise_g: vec![1.0; d],
        noise_r: 1.0,
        action_cov: None,
    };
    data.rescale_to_spectral_radius(0.8)
        .expect("spectral radius");
    LinearGaussianSem::new(data).expect("stable SEM")
}
