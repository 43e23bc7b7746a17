//! # adacred
//!
//! Facade of the adacred workspace: re-exports the member crates; the `adacred` binary is the
//! CLI over them.
//!
//! - [`causal`]: vocabulary (variables, masks, lagged data), graphs, d-separation, oracles,
//!   CI tests, structure recovery, sparse learners;
//! - [`synthetic`]: the latent-MDP generator with known masks;
//! - [`model`]: the AdaCred transformer and baselines (candle);
//! - [`experiments`]: `verify`, sweeps, reports, figures and the errata catalogue.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub use adacred_causal as causal;
pub use adacred_experiments as experiments;
pub use adacred_model as model;
pub use adacred_synthetic as synthetic;
