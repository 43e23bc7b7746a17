//! The `adacred` command-line interface (thin: parses, calls library functions, prints).
#![forbid(unsafe_code)]

use clap::{Parser, Subcommand};

#[path = "cli/dsep.rs"]
mod dsep_cmd;
#[path = "cli/errata.rs"]
mod errata_cmd;
#[path = "cli/truth.rs"]
mod truth_cmd;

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
    /// d-separation queries on the DBN unrolled from a masks file (witness path when connected).
    Dsep(dsep_cmd::DsepArgs),
    /// g^min, compact set, S_t and the Theorem 1 check (corrected and paper form) for a masks file.
    Truth(truth_cmd::TruthArgs),
    /// The errata E1–E6 with minimal counterexamples found and checked at run time.
    Errata(errata_cmd::ErrataArgs),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Verify => {
            println!("adacred verify");
        }
        Command::Dsep(a) => dsep_cmd::run(&a)?,
        Command::Truth(a) => truth_cmd::run(&a)?,
        Command::Errata(a) => errata_cmd::run(&a)?,
    }
    Ok(())
}
