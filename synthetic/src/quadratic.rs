//! The g_1 = g_0² + ε sample generator of erratum E6 ("the CI test is part of the
//! identifiability claim", docs/THEORY.md): an edge with zero linear projection, which a
//! partial-correlation test cannot see. Used by `adacred verify` / `adacred errata`, the
//! teaching examples and the proofs-tests.

use adacred_causal::{LaggedData, Var};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::{Result, SynthError};

/// Seed of the E6 samples of the errata catalogue.
pub const E6_SEED: u64 = 6;

/// Lagged samples of the E6 model: g_{0,t} ~ N(0, 1) i.i.d., g_{1,t} = g_{0,t-1}² + 0.5 ε,
/// r_t = 0.5 g_{1,t-1} + ε; columns g0, g1, r at -1 and 0 (one trajectory, seed `seed`).
///
/// ```
/// let x = adacred_synthetic::e6_data(100, 6).unwrap();
/// assert_eq!((x.n(), x.p()), (100, 6));
/// assert!(adacred_synthetic::e6_data(0, 6).is_err());
/// ```
///
/// # Errors
/// [`SynthError::InvalidArgument`] for `n = 0`.
pub fn e6_data(n: usize, seed: u64) -> Result<LaggedData> {
    if n == 0 {
        return Err(SynthError::InvalidArgument {
            name: "n",
            value: "0".into(),
            allowed: "≥ 1 (E6 samples)".into(),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut z = move || -> f64 { StandardNormal.sample(&mut rng) };
    let mut s = [z(), z(), z()];
    let mut data = vec![0.0; 6 * n];
    for t in 0..n {
        let next = [z(), s[0] * s[0] + 0.5 * z(), 0.5 * s[1] + z()];
        for c in 0..3 {
            data[c * n + t] = s[c];
            data[(3 + c) * n + t] = next[c];
        }
        s = next;
    }
    let cols = vec![
        Var::g(0, -1),
        Var::g(1, -1),
        Var::r(-1),
        Var::g(0, 0),
        Var::g(1, 0),
        Var::r(0),
    ];
    Ok(LaggedData::new(cols, data, vec![0; n], 2, 0, None)?)
}
