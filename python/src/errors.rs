//! `adacred.AdacredError` and the two wrappers every Python entry point goes through: one that
//! turns a Rust error or panic into `AdacredError`, one that also releases the GIL.

use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

pyo3::create_exception!(
    adacred,
    AdacredError,
    PyValueError,
    "An error reported by adacred: bad input (a masks dict, a config, a column, a variable \
     name, a parameter outside its range) or a computation that cannot be done on the data. The \
     message is the Rust library's, naming the field, file, row or value. A subclass of \
     ValueError."
);

/// The binding's result type: library errors with context, as in the CLI.
pub type Res<T> = anyhow::Result<T>;

/// The message of an error with its context chain (`outer: inner`), as the CLI prints it.
fn message(e: &anyhow::Error) -> String {
    format!("{e:#}")
}

/// The message of a caught panic: a bug of adacred, never a user's error.
fn panic_message(payload: Box<dyn std::any::Any + Send>) -> String {
    let what = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    format!(
        "internal error in adacred (a bug; please report it with the call that raised it): {what}"
    )
}

/// Runs `f` with the GIL held, turning a Rust error or a panic into `AdacredError`.
pub fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => Err(AdacredError::new_err(panic_message(payload))),
    }
}

/// Runs the library call `f` with the GIL released (other Python threads run meanwhile),
/// turning its error or a panic into `AdacredError`. `f` must own what it reads (no Python
/// object crosses into it).
pub fn detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> Res<T> + Send) -> PyResult<T> {
    let out: Result<T, String> = py.detach(move || match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(|e| message(&e)),
        Err(payload) => Err(panic_message(payload)),
    });
    out.map_err(AdacredError::new_err)
}

/// A library error raised as `AdacredError` (for calls made with the GIL held).
pub fn raise(e: impl Into<anyhow::Error>) -> PyErr {
    AdacredError::new_err(message(&e.into()))
}

/// `AdacredError(text)`.
pub fn bad(text: impl Into<String>) -> PyErr {
    AdacredError::new_err(text.into())
}
