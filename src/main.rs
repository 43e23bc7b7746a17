//! The `adacred` command-line interface (thin: parses, calls library functions, prints).
#![forbid(unsafe_code)]

mod cli;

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
    Verify(cli::verify::VerifyArgs),
    /// Generate a synthetic dataset directory with known masks.
    Generate(Box<cli::generate::GenerateArgs>),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Verify(args) => cli::verify::run(&args),
        Command::Generate(args) => cli::generate::run(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // the typed errors already name field, value and allowed range
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
