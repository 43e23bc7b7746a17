//! Graphs of a latent MDP (docs/THEORY.md): the two-slice DBN template, the DAG unrolled over a
//! horizon, the summary graph over latents and reward, and the compact [`Dag`] that the
//! d-separation routines of [`crate::dsep`] run on.
//!
//! petgraph is the interchange format: every graph converts to a `petgraph::graph::DiGraph`
//! with [`crate::Var`] (or [`crate::Node`]) weights.

pub mod dag;
pub mod dbn;
pub mod summary;
pub mod unrolled;

pub use dag::{Dag, MAX_DAG_NODES};
pub use dbn::Dbn;
pub use summary::summary_graph;
pub use unrolled::{MAX_UNROLLED_NODES, Unrolled};
