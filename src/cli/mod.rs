//! Subcommands of the `adacred` CLI. Each file parses its arguments (clap derive) and calls
//! library functions; no algorithm lives here.

pub mod dsep;
pub mod errata;
pub mod generate;
pub mod learn;
pub mod model;
pub mod plot;
pub mod recover;
pub mod sweep;
pub mod truth;
pub mod verify;
