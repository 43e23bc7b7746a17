//! Helpers shared by the end-to-end tests that run the built binary.

use std::process::{Command, Output};

/// The `adacred` binary cargo built for these tests.
pub const BIN: &str = env!("CARGO_BIN_EXE_adacred");

/// Runs `adacred ARGS…` and waits for it.
pub fn adacred(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

/// Stdout then stderr, for assertions and failure messages.
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}
