//! `adacred errata [--json]`: the live errata catalogue (counterexamples searched and checked at
//! run time by [`adacred::errata::catalogue`]).

use clap::Args;

/// Arguments of `adacred errata`.
#[derive(Args, Debug)]
pub struct ErrataArgs {
    /// Print a JSON array (one object per erratum: id, masks, x, y, given, path, …).
    #[arg(long)]
    pub json: bool,
}

/// Computes the catalogue and prints it.
pub fn run(args: &ErrataArgs) -> anyhow::Result<()> {
    let errata = adacred::errata::catalogue()?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&adacred::errata::to_json(&errata))?
        );
    } else {
        println!("AdaCred errata: minimal counterexamples, searched and re-checked at run time\n");
        for e in &errata {
            println!("{e}");
        }
    }
    Ok(())
}
