//! Seeded, portable random streams (docs/THEORY.md, Definitions "Randomness").
//!
//! Every draw comes from `ChaCha8Rng::seed_from_u64(seed)` on a fixed stream number, so each
//! part of the generator (structure, weights, observation embedding, each episode, each
//! simulator reset) has its own independent, reproducible stream. Episode `e` uses stream
//! [`EPISODE_STREAM_BASE`] + e, which is what makes parallel and streaming generation
//! bit-identical to sequential generation.

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

/// Stream of the structure sampler.
pub const STRUCTURE_STREAM: u64 = 1;
/// Stream of the mechanism / reward / policy weights.
pub const WEIGHTS_STREAM: u64 = 2;
/// Stream of the observation embedding.
pub const OBSERVATION_STREAM: u64 = 3;
/// Stream of the assignment of episode kinds in mixture datasets.
pub const MIXTURE_STREAM: u64 = 4;
/// Base stream of simulator resets (`reset(seed)` uses the reset seed on this stream).
pub const SIMULATOR_STREAM: u64 = 5;
/// Episode `e` draws from stream `EPISODE_STREAM_BASE + e`.
pub const EPISODE_STREAM_BASE: u64 = 1 << 32;

/// The ChaCha8 generator for (`seed`, `stream`).
pub fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}
