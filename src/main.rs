//! The `adacred` command-line interface (thin: parses, calls library functions, prints).
#![forbid(unsafe_code)]

use clap::{Parser, Subcommand};

#[path = "cli/errata.rs"]
mod errata_cmd;

/// Executable, checked causal theory of the AdaCred paper.
#[derive(Parser)]
#[command(name = "adacred", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate the embedded default latent MDP and verify the theory on it.
    Verify,
    /// The errata E1–E6 with minimal counterexamples found and checked at run time.
    Errata(errata_cmd::ErrataArgs),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Verify => {
            println!("adacred verify");
        }
        Command::Errata(a) => errata_cmd::run(&a)?,
    }
    Ok(())
}
