//! # adacred-model
//!
//! Candle models for adacred: the AdaCred transformer (spatial + temporal causal transformer with
//! Gumbel-sigmoid token crediting, paper §3.2), a Decision Transformer baseline, and a masked
//! nonlinear world model.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub use candle_core;
