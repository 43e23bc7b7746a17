//! The `adacred` command-line interface (thin: parses, calls library functions, prints).
//!
//! Exit codes: 0 success, 1 a check failed or was not computable on the data (`verify`), 2 bad
//! input or any other error.
#![forbid(unsafe_code)]

mod cli;

/// mimalloc as this binary's allocator (the `mimalloc` feature, on by default): candle
/// allocates a fresh buffer for every op, and glibc's malloc returns large ones to the OS, so
/// each training step would page-fault and zero them again (≈ 30% of a step, docs/BENCHMARKS.md).
/// The binary alone chooses the allocator; no library sets one (docs/ARCHITECTURE.md).
#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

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
    /// Recover the lagged causal structure of a dataset by FullCI (corrected Theorem 2).
    Recover(cli::recover::RecoverArgs),
    /// Learn the masks by L1-sparse regression and derive the credit masks (both routes).
    LearnMasks(cli::learn::LearnArgs),
    /// Run one conditional-independence test on a dataset's lagged view.
    CiTest(cli::recover::CiTestArgs),
    /// Grade an estimated lagged structure (masks.json, Tigramite graph.npy, edges.csv or a
    /// credit set) against the true masks: TP/FP/FN, precision, recall, F1, SHD, g^min.
    Score(cli::score::ScoreArgs),
    /// d-separation queries on the DBN unrolled from a masks file (witness path when connected).
    Dsep(cli::dsep::DsepArgs),
    /// g^min, compact set, S_t and the Theorem 1 check (corrected and paper form) for a masks file.
    Truth(cli::truth::TruthArgs),
    /// The errata E1–E6 with minimal counterexamples found and checked at run time.
    Errata(cli::errata::ErrataArgs),
    /// Run an experiment sweep over a grid (resumable, shardable); `sweep merge` joins shards.
    Sweep(cli::sweep::SweepArgs),
    /// Draw figures as SVG and PNG: sample-complexity and type-I/power curves from sweep
    /// results, training curves from a metrics log (chosen by input, or `--kind`).
    Plot(cli::plot::PlotArgs),
    /// Train the AdaCred transformer (or a baseline) on a dataset with patch observations.
    Train(cli::model::TrainArgs),
    /// Evaluate a trained run by rollouts in the simulator (normalized score mean ± std).
    Eval(cli::model::EvalArgs),
    /// Spatial/temporal keep rates of a trained run and their AUROC against g^min.
    Credit(cli::model::CreditArgs),
}

/// Whether a panic payload is the "failed printing to stdout: Broken pipe" of `println!`.
fn is_broken_pipe(payload: &(dyn std::any::Any + Send)) -> bool {
    let msg = payload
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| payload.downcast_ref::<&str>().copied())
        .unwrap_or("");
    msg.contains("Broken pipe")
}

fn main() -> std::process::ExitCode {
    // keep mimalloc's freed pages (purge delay −1) unless MIMALLOC_PURGE_DELAY is set
    #[cfg(feature = "mimalloc")]
    adacred_kernels::alloc::keep_freed_pages();
    // `adacred ... | head` closes stdout early: end quietly instead of printing a panic.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !is_broken_pipe(info.payload()) {
            default_hook(info);
        }
    }));
    match std::panic::catch_unwind(run) {
        Ok(code) => code,
        Err(p) if is_broken_pipe(p.as_ref()) => std::process::ExitCode::SUCCESS,
        Err(p) => std::panic::resume_unwind(p),
    }
}

fn run() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Verify(args) => cli::verify::run(&args),
        Command::Generate(args) => cli::generate::run(&args),
        Command::Recover(args) => cli::recover::run_recover(&args),
        Command::LearnMasks(args) => cli::learn::run(&args),
        Command::CiTest(args) => cli::recover::run_ci_test(&args),
        Command::Score(args) => cli::score::run(&args),
        Command::Dsep(args) => cli::dsep::run(&args),
        Command::Truth(args) => cli::truth::run(&args),
        Command::Errata(args) => cli::errata::run(&args),
        Command::Sweep(args) => cli::sweep::run(&args),
        Command::Plot(args) => cli::plot::run(&args),
        Command::Train(args) => cli::model::run_train(&args),
        Command::Eval(args) => cli::model::run_eval(&args),
        Command::Credit(args) => cli::model::run_credit(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<cli::verify::ChecksFailed>().is_some() => {
            eprintln!("{e}");
            std::process::ExitCode::from(1)
        }
        Err(e) => {
            // the typed errors already name field, value and allowed range
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
