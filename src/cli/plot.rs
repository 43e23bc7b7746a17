//! `adacred plot`: sample-complexity curves from a sweep's results file.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

/// Draw sample-complexity curves (exact-recovery rate and mean SHD vs n, per method) as SVG and PNG.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  adacred sweep --grid examples/sweep_grid.toml --out results.jsonl\n  adacred plot --results results.jsonl --out figures/"
)]
pub struct PlotArgs {
    /// Results file from `adacred sweep` (or `sweep merge`).
    #[arg(long)]
    results: PathBuf,
    /// Output directory (sample_complexity.svg, .png and .json).
    #[arg(long)]
    out: PathBuf,
}

/// Runs `adacred plot`.
pub fn run(args: &PlotArgs) -> Result<()> {
    let curves = adacred::plot::plot_results(&args.results, &args.out)?;
    for (method, pts) in &curves {
        for p in pts {
            println!(
                "{method:<18} n = {:>7}: exact {}/{} = {:.2} [{:.2}, {:.2}], mean SHD {:.2}",
                p.n, p.exact, p.trials, p.rate, p.rate_band.0, p.rate_band.1, p.shd_mean
            );
        }
    }
    println!("wrote {}", args.out.join("sample_complexity.svg").display());
    Ok(())
}
