//! Structure recovery from lagged data (corrected Theorem 2) and its metrics.
//!
//! - [`full_ci`]: FullCI by full lagged conditioning, any [`crate::CiTest`];
//! - [`FullCiLearner`]: FullCI behind the [`crate::MaskLearner`] interface;
//! - [`pc1`]: optional PC1 parent preselection (PCMCI);
//! - [`EdgeMatrix`]: per-edge values in one (targets × candidates) layout shared by all methods;
//! - [`compare_masks`]: metrics against the truth (sets: [`crate::credit::SetMetrics`]).

pub mod edges;
pub mod fullci;
pub mod learner;
pub mod metrics;
pub mod preselect;
pub mod render;

pub use edges::{Block, BlockValues, EdgeMatrix};
pub use fullci::{Conditioning, FullCiParams, Recovery, full_ci};
pub use learner::FullCiLearner;
pub use metrics::{BlockScore, Confusion, RecoveryMetrics, compare_masks};
pub use preselect::{Pc1Params, pc1};
pub use render::{render_comparison, render_comparison_named};
