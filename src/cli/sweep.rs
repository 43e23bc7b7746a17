//! `adacred sweep` (run a grid of structure-recovery cells, resumable, shardable) and
//! `adacred sweep merge` (join shard files, checking nothing is missing or duplicated).

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};

use adacred::experiments::sweep::{Grid, Shard, check_grid, merge_shards, run_sweep};

/// Run an experiment sweep: every cell of a grid, in parallel, appended to a JSONL file.
#[derive(Debug, Args)]
#[command(
    args_conflicts_with_subcommands = true,
    after_help = "Grid keys: n, d, mechanism, noise, test, alpha, correction, learner, seeds \
(`--print-example-grid` documents each one).\n\
Examples:\n  adacred sweep --print-example-grid > grid.toml\n  \
adacred sweep --grid grid.toml --out results.jsonl\n  \
adacred sweep --grid grid.toml --out part2.jsonl --shard 2/4\n  \
adacred sweep merge --grid grid.toml --out results.jsonl part*.jsonl"
)]
pub struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// Print a commented example grid (TOML, every key with its allowed values and default)
    /// and exit.
    #[arg(long, conflicts_with_all = ["grid", "out", "shard"])]
    print_example_grid: bool,
    /// Grid file (JSON, or TOML when it ends in .toml).
    #[arg(long)]
    grid: Option<PathBuf>,
    /// Results file (JSONL, one line per cell); an existing file is resumed.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only shard k of N (1-based), e.g. 2/8, for a job array.
    #[arg(long)]
    shard: Option<Shard>,
    /// Hide the progress bar.
    #[arg(long)]
    no_progress: bool,
    /// Sleep this long before each cell (for tests of interruption).
    #[arg(long, hide = true, default_value_t = 0)]
    cell_delay_ms: u64,
}

#[derive(Debug, Subcommand)]
enum SweepCommand {
    /// Merge shard result files into one, checking every cell is present exactly once.
    Merge(MergeArgs),
}

/// `adacred sweep merge` arguments.
#[derive(Debug, Args)]
struct MergeArgs {
    /// The grid the shards ran.
    #[arg(long)]
    grid: PathBuf,
    /// Merged results file.
    #[arg(long)]
    out: PathBuf,
    /// Shard result files.
    #[arg(required = true)]
    files: Vec<PathBuf>,
}

/// Runs `adacred sweep` / `adacred sweep merge`.
pub fn run(args: &SweepArgs) -> Result<()> {
    if let Some(SweepCommand::Merge(m)) = &args.command {
        let grid = Grid::from_file(&m.grid)?;
        let inputs: Vec<&std::path::Path> = m.files.iter().map(PathBuf::as_path).collect();
        let n = merge_shards(&grid, &inputs, &m.out)?;
        eprintln!("merged {n} cells into {}", m.out.display());
        return Ok(());
    }
    if args.print_example_grid {
        print!("{}", adacred::experiments::sweep::EXAMPLE_GRID_TOML);
        return Ok(());
    }
    let (Some(grid_path), Some(out)) = (&args.grid, &args.out) else {
        anyhow::bail!(
            "`adacred sweep` needs --grid FILE and --out FILE (`adacred sweep \
             --print-example-grid > grid.toml` writes a grid to start from)"
        );
    };
    let grid = Grid::from_file(grid_path)?;
    // every cell parsed (and checked) once, before anything runs
    let specs = check_grid(&grid)?;
    let delay = std::time::Duration::from_millis(args.cell_delay_ms);
    let summary = run_sweep(&grid, args.shard, out, !args.no_progress, |cell| {
        if !delay.is_zero() {
            std::thread::sleep(delay);
        }
        specs[cell.index].run()
    })?;
    eprintln!(
        "{} cells{}: {} already done, {} run now → {}",
        summary.cells,
        args.shard
            .map(|s| format!(" in shard {}/{}", s.k, s.n))
            .unwrap_or_default(),
        summary.skipped,
        summary.ran,
        out.display()
    );
    Ok(())
}
