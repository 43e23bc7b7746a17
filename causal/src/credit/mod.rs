//! Credit masks: which latents a credit-assignment method must keep (paper §3.1, Theorem 1,
//! corrected in docs/THEORY.md), estimated two ways and compared with the true g^min.
//!
//! - **Structural route**: g^min of the learned masks (reachability to r along g→g edges),
//!   [`structural_credit`].
//! - **Direct route**: an L1-sparse regression of the discounted return-to-go
//!   R_{t+1} = Σ_{k≥0} γ^k r_{t+1+k} on (g_t, r_t); the latents in its support form the credit
//!   mask, [`direct_credit`]. In the linear-Gaussian model without r→g feedback and with
//!   exogenous zero-mean actions, E[R_{t+1} | g_t, r_t] = Σ_k γ^k w_grᵀ A^k g_t
//!   = w_grᵀ (I − γA)⁻¹ g_t (r_t has coefficient 0), so the population support is g^min up to
//!   exact cancellations; [`population_rtg_coefficients`] computes it.
//! - **Multi-horizon direct route**: one L1 regression per horizon of r_{t+1+k} on (g_t, r_t),
//!   k < H, screened by episode-clustered (joint) Wald tests with Holm; the credit mask is the
//!   selected latents,
//!   [`direct_credit_horizons`]; all horizons share one pass over the data (nested row sets),
//!   and [`CreditAnalysis`] fits H = [`horizon_bound`] of the learned masks by default. It removes the γ^k shrinkage that makes the RTG regression
//!   miss distant ancestors of r (the default in `verify` and `learn-masks`).
//! - [`SetMetrics`]: exact match, precision, recall of an estimated set against the truth.
//! - [`CreditAnalysis`]: the whole pipeline (Lasso → confirmation → the three routes → metrics
//!   against g^min) with its settings validated once, as `learn-masks`, `verify` and the
//!   examples run it.
//!
//! Files: [`routes`] (structural and direct routes, return-to-go, set metrics), [`horizons`]
//! (multi-horizon route), [`population`] (population coefficients), [`analysis`] (pipeline).
//! The clustered Wald tests live in `stats::cluster` ([`crate::cluster_robust_pvalues`], [`crate::joint_cluster_pvalues`]).

pub mod analysis;
pub mod horizons;
pub mod population;
pub mod routes;

pub use crate::stats::cluster::{cluster_robust_pvalues, joint_cluster_pvalues};
pub use analysis::{
    CreditAnalysis, CreditAnalysisBuilder, CreditAnalysisReport, DirectRoute, ReturnToGoRoute,
    StructuralRoute,
};
pub use horizons::{
    HorizonCredit, HorizonScreen, HorizonTest, default_horizons, direct_credit_default,
    direct_credit_horizons, horizon_bound,
};
pub use population::{
    population_horizon_coefficients, population_rtg_coefficients,
    population_rtg_coefficients_feedback,
};
pub use routes::{
    DirectCredit, SetMetrics, direct_credit, direct_credit_columns, returns_to_go,
    structural_credit,
};
