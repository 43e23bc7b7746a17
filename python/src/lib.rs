//! The Python package `adacred`: a thin binding (PyO3 + numpy) over the library crates
//! `adacred-causal`, `adacred-synthetic`, `adacred-model` and `adacred-experiments`.
//!
//! Every function parses its Python arguments, calls the same library functions the `adacred`
//! CLI calls (`src/cli/*.rs`), and converts the result: numpy arrays for tables and masks,
//! dicts / lists shaped as the CLI's `--json` output for reports. No algorithm lives here.
//!
//! - Errors are `adacred.AdacredError` (a `ValueError` subclass) carrying the Rust message;
//!   a panic is caught and raised as `AdacredError` too, never as PyO3's `PanicException`.
//! - Calls that compute (generate, load, recover, learn_masks, ci_test, truth, errata, score)
//!   release the GIL while the library works ([`errors::detached`]).

#![forbid(unsafe_code)]

mod convert;
mod dataset;
mod errors;
mod learn;
mod recover;
mod score;
mod theory;

use pyo3::prelude::*;

/// mimalloc as the extension module's allocator (for the Rust code in it; Python and numpy keep
/// theirs), as the `adacred` binary chooses it: the streamed covariance and candle allocate a
/// large buffer per block or op, which glibc's malloc maps, page-faults, zeroes and unmaps
/// every time. Freed pages go back to the OS after mimalloc's purge delay (1 s), so a
/// long-lived Python process does not keep a large call's memory.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// adacred: the causal theory of AdaCred as checked code.
///
/// A synthetic latent-MDP generator with known masks (`generate`, `load`, `Dataset`), the theory
/// computed from masks (`truth`: g^min, compact set, S_t, Theorem 1; `dsep`: d-separation on the
/// unrolled DBN), structure recovery by full lagged conditioning (`recover`, `ci_test`), sparse
/// mask learners and credit routes (`learn_masks`), grading against a truth (`score`) and the
/// live errata catalogue (`errata`). Arrays are numpy; errors are `AdacredError`.
///
/// Mask orientation is row = child, column = parent: `masks["g_to_g"][i, j] == 1` means
/// g_j at t-1 -> g_i at t. Variables are named `g3@4` (latent 3 at absolute time 4 of an
/// unrolled graph, for `dsep`) or `g3@-1` (relative lag of the lagged view, for `ci_test`).
#[pymodule(name = "adacred")]
mod adacred_module {
    #[pymodule_export]
    use crate::errors::AdacredError;

    #[pymodule_export]
    use crate::dataset::{Dataset, default_config, generate, load};

    #[pymodule_export]
    use crate::theory::{dsep, errata, truth};

    #[pymodule_export]
    use crate::recover::{Recovery, ci_test, recover};

    #[pymodule_export]
    use crate::learn::{LearnResult, learn_masks};

    #[pymodule_export]
    use crate::score::score;

    /// The package version (the workspace's version).
    #[allow(non_upper_case_globals)]
    #[pymodule_export]
    const __version__: &str = env!("CARGO_PKG_VERSION");
}
