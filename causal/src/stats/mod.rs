//! General statistical inference used by the credit routes and the structure learners.
//!
//! - [`cluster`]: episode-clustered Wald tests of OLS coefficients (Liang & Zeger 1986).

pub mod cluster;

pub use cluster::joint_cluster_pvalues;
