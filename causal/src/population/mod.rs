//! The population oracle of linear-Gaussian mechanisms (docs/THEORY.md, Theorem 2: the population oracle).
//!
//! [`LinearGaussianSem`] holds the structural weights (row = child, column = parent), the noise
//! variances and the exogenous action covariance; it solves the discrete Lyapunov equation for
//! the exact stationary covariance of s_t = (g_t, r_t). [`PopulationCovariance`] is the joint
//! covariance of (L_{t-1}, slice t) tagged like [`crate::LaggedData`] columns, from which exact
//! partial correlations, partial regression coefficients (= structural weights) and the
//! faithfulness margin are read. [`WindowCovariance`] spans slices 0..=H with absolute times
//! (the unrolled DBN's names) for query-by-query comparison with d-separation.
//! [`crate::PopulationOracle`] wraps either as a [`crate::CiTest`].

mod joint;
mod lyapunov;
mod sem;
mod system;
mod window;

pub use joint::{FaithfulnessMargin, PopulationCovariance};
pub use lyapunov::{LYAPUNOV_RESIDUAL_TOL, solve_discrete_lyapunov, spectral_radius};
pub use sem::{LinearGaussianSem, LinearGaussianSemData};
pub use system::AugmentedSystem;
pub use window::{MAX_WINDOW_HORIZON, WindowCovariance, WindowStart};
