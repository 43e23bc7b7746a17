//! `adacred errata [--json]`: the live errata catalogue (counterexamples searched and checked at
//! run time by [`adacred::experiments::errata::catalogue`]).

use std::io::{ErrorKind, Write};

use clap::Args;

/// Arguments of `adacred errata`.
#[derive(Args, Debug)]
#[command(after_help = "Examples:
  adacred errata
  adacred errata --json > errata.json")]
pub struct ErrataArgs {
    /// Print a JSON array (one object per erratum: id, masks, x, y, given, path, …).
    #[arg(long)]
    pub json: bool,
}

/// Computes the catalogue and prints it (a closed pipe, e.g. `| head`, ends quietly).
pub fn run(args: &ErrataArgs) -> anyhow::Result<()> {
    let errata = adacred::experiments::errata::catalogue()?;
    let text = if args.json {
        serde_json::to_string_pretty(&adacred::experiments::errata::to_json(&errata))? + "\n"
    } else {
        let mut s = String::from(
            "AdaCred errata: minimal counterexamples, searched and re-checked at run time\n\n",
        );
        for e in &errata {
            s.push_str(&format!("{e}\n"));
        }
        s
    };
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}
