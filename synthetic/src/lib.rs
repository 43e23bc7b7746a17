//! # adacred-synthetic
//!
//! Synthetic latent MDPs with known causal masks (docs/THEORY.md, Definitions): structure sampler, mechanisms,
//! reward families, behavior policies (including LQR), observations, episodes, dataset I/O and a
//! simulator for rollouts.
//!
//! ```
//! use adacred_synthetic::{Generator, GeneratorConfig};
//! use adacred_causal::g_min;
//! let generator = Generator::new(&GeneratorConfig::default()).unwrap();
//! assert_eq!(g_min(generator.masks()).len(), 7);        // d = 10, 3 distractors
//! let ds = generator.generate().unwrap();
//! assert_eq!(ds.n_transitions(), 20_000);
//! let x = ds.lagged().unwrap();                     // the view `adacred-causal` consumes
//! assert_eq!(x.p(), 10 + 2 + 1 + 10 + 1);
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod config;
mod dataset;
mod error;
mod generator;
pub mod io;
mod lagged;
pub mod linalg;
pub mod lq;
mod lqr;
mod noise;
mod observation;
pub mod quadratic;
mod radius;
pub mod rng;
mod sem;
mod simulator;
mod stream;
mod structure;
mod weights;

pub use adacred_causal as causal;
pub use adacred_causal::population::AugmentedSystem;
pub use config::{
    ActionDistribution, ActionSpec, EdgeFn, EpisodeSpec, GeneratorConfig, InitialState,
    MechanismKind, MechanismSpec, NoiseSpec, ObservationSpec, PolicySpec, RewardFamily, RewardSpec,
    StructureSource, StructureSpec,
};
pub use dataset::{Dataset, DatasetSummary, EpisodeInfo, EpisodeRef, Observations, describe_truth};
pub use error::{Result, SynthError};
pub use generator::{EpisodeKind, Generator};
pub use io::dir::{TrajectoryFormat, TrajectoryWriter};
pub use io::schema::{Schema, SchemaLoad};
pub use lagged::{LaggedMoments, LaggedRows};
pub use lq::{E3_DISCOUNT, LqModel, autonomous, e3_model, gain_support, lqr_gain};
pub use lqr::{LqrSolution, RICCATI_TOLERANCE, solve_dare};
pub use noise::NoiseFamily;
pub use observation::{ObservationLayout, ObservationParams};
pub use quadratic::{E6_SEED, e6_data};
pub use simulator::{Simulator, normalized_score};
pub use structure::sample_structure;
pub use weights::{LqrWeights, PolicyParams, Weights};
