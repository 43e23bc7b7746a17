//! # adacred-proofs-tests
//!
//! Property tests that state the AdaCred theorems (in their corrected forms) and the errata as
//! generated counterexamples. The proptest strategies live in [`strategies`].
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod strategies;
