//! The `adacred` command-line interface (thin: parses, calls library functions, prints).
#![forbid(unsafe_code)]

use clap::{Parser, Subcommand};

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
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Verify => {
            println!("adacred verify");
        }
    }
    Ok(())
}
