//! `adacred plot`: figures from a sweep's results file or a training run's metrics log (thin
//! wrapper over `adacred::experiments::plot::plot`).

use std::path::PathBuf;

use adacred::experiments::plot::{PlotKind, PlotReport};
use anyhow::Result;
use clap::Args;

/// Draw figures as SVG and PNG: sample-complexity and type-I/power curves from sweep results,
/// training curves from a metrics log.
#[derive(Debug, Args)]
#[command(after_help = "Kinds (default auto: chosen from the input):
  sample-complexity  exact-recovery rate and mean SHD vs n, per method (sweep results)
  type1-power        type-I error and power vs n, per method (sweep results with tp/fp/fn/tn)
  training           losses and keep rates vs step (metrics.jsonl of `adacred train`)

Examples:
  adacred sweep --print-example-grid > grid.toml
  adacred sweep --grid grid.toml --out results.jsonl
  adacred plot --results results.jsonl --out figures/
  adacred generate --reward quadratic --policy mixture --observation patches --seed 1 --out data/mix
  adacred train --data data/mix --out runs/r1
  adacred plot --results runs/r1 --out figures/ --kind training")]
pub struct PlotArgs {
    /// Results file from `adacred sweep` (or `sweep merge`), a `metrics.jsonl` training log,
    /// or a run directory holding one.
    #[arg(long)]
    results: PathBuf,
    /// Output directory (`<kind>.svg`, `.png`, and a `.json` of the curve points for sweeps).
    #[arg(long)]
    out: PathBuf,
    /// Which figure: sample-complexity, type1-power, training, or auto.
    #[arg(long, default_value = "auto")]
    kind: PlotKind,
}

/// A loss to 4 decimals, or in scientific notation where that would print hundreds of digits.
fn loss(v: f64) -> String {
    if v.abs() >= 1e9 {
        format!("{v:.4e}")
    } else {
        format!("{v:.4}")
    }
}

fn print_report(r: &PlotReport) {
    if let Some(curves) = &r.sample_complexity {
        println!("sample complexity:");
        for (method, pts) in curves {
            for p in pts {
                println!(
                    "  {method:<18} n = {:>7}: exact {}/{} = {:.2} [{:.2}, {:.2}], mean SHD {:.2}",
                    p.n, p.exact, p.trials, p.rate, p.rate_band.0, p.rate_band.1, p.shd_mean
                );
            }
        }
    }
    if let Some(t) = &r.type1_power {
        println!("type-I error and power (edges pooled over cells):");
        for (method, pts) in &t.type1 {
            for (a, b) in pts.iter().zip(&t.power[method]) {
                println!(
                    "  {method:<18} n = {:>7}: type-I {}/{} = {:.4} [{:.4}, {:.4}], power {}/{} = {:.3} [{:.3}, {:.3}]",
                    a.n,
                    a.successes,
                    a.trials,
                    a.rate,
                    a.band.0,
                    a.band.1,
                    b.successes,
                    b.trials,
                    b.rate,
                    b.band.0,
                    b.band.1
                );
            }
        }
    }
    if let Some(c) = &r.training {
        let last = c.steps.len() - 1;
        println!(
            "training: {} records, steps {}..{}, loss {} → {}, keep S {:.2} / T {:.2} at the end{}",
            c.steps.len(),
            c.steps[0],
            c.steps[last],
            loss(c.loss[0]),
            loss(c.loss[last]),
            c.spatial_keep[last],
            c.temporal_keep[last],
            c.stage2_start
                .map_or(String::new(), |s| format!("; stage 2 from step {s}"))
        );
    }
    for n in &r.notes {
        println!("note: {n}");
    }
    for f in &r.files {
        println!("wrote {}", f.display());
    }
}

/// Runs `adacred plot`.
pub fn run(args: &PlotArgs) -> Result<()> {
    let report = adacred::experiments::plot::plot(&args.results, &args.out, args.kind)?;
    print_report(&report);
    Ok(())
}
