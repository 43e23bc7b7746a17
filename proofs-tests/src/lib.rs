//! # adacred-proofs-tests
//!
//! Property tests that state the AdaCred theorems (in their corrected forms, docs/THEORY.md) and the
//! errata E1–E6 as generated counterexamples. One file per theorem / erratum under `tests/`:
//!
//! | file | statement |
//! |---|---|
//! | `theorem1.rs` | corrected Theorem 1: sufficiency and necessity of S_t |
//! | `e1_reward_feedback.rs` | the paper's g^min_t fails exactly under reward feedback (lemma) |
//! | `e2_behavior_policy.rs` | a policy reading a non-minimal latent breaks sufficiency; do(a) repairs it |
//! | `e3_lqr_support.rs` | the LQR gain reads a subset of g^min, strictly on generated cases |
//! | `e5_compact.rs` | g^min ⊆ compact set, strictly on generated cases |
//! | `structure.rs` | g^min ancestrally closed; d-separation axioms; three d-sep implementations agree |
//! | `theorem2.rs` | FullCI with the oracles recovers the masks; partial correlations and weights |
//! | `e4_paper_sets.rs` | the paper's conditioning sets add spurious edges exactly via r_{t-1} |
//! | `e6_test_choice.rs` | Fisher-z misses a quadratic edge, RCIT finds it |
//! | `consistency.rs` | Fisher-z FullCI errors shrink with n and vanish at 200k |
//! | `calibration.rs` | type-I error of every statistical CI test; power → 1 |
//!
//! The live catalogue of `adacred errata` is re-checked in `experiments/tests/errata_catalogue.rs`
//! (this crate depends on `adacred-causal` and `adacred-synthetic` only).
//!
//! The strategies live in [`strategies`]; the case count comes from `PROPTEST_CASES`.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod strategies;
