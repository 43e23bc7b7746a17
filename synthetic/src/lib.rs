//! # adacred-synthetic
//!
//! Synthetic latent MDPs with known causal masks (DESIGN §3): structure sampler, mechanisms,
//! reward families, behavior policies (including LQR), observations, episodes, dataset I/O and a
//! simulator for rollouts.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub use adacred_causal as causal;
