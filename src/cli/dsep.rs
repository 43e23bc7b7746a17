//! `adacred dsep`: d-separation queries on the DBN unrolled from a masks file (thin wrapper
//! over `adacred_causal::Unrolled::d_separated`).

use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use adacred_causal::{Masks, Unrolled, Var, parse_var_list};
use anyhow::{Context, Result, bail};
use clap::Args;
use serde::{Deserialize, Serialize};

/// Arguments of `adacred dsep`.
#[derive(Args, Debug)]
pub struct DsepArgs {
    /// Masks file (masks.json schema).
    #[arg(long)]
    pub masks: PathBuf,
    /// Horizon H: the graph has slices 0..=H; variables carry absolute times (g3@4, a0@3, r@6).
    #[arg(long)]
    pub horizon: usize,
    /// X: comma-separated variables, e.g. `g1@4`.
    #[arg(long, default_value = "", required_unless_present = "queries")]
    pub x: String,
    /// Y: comma-separated variables, e.g. `r@6`.
    #[arg(long, default_value = "", required_unless_present = "queries")]
    pub y: String,
    /// Z: comma-separated conditioning variables (may be empty).
    #[arg(long, default_value = "")]
    pub given: String,
    /// Batch mode: a JSONL file with one {"x":[..],"y":[..],"given":[..]} per line; prints one
    /// {"separated":bool,"path":[..]|null} per line, in order.
    #[arg(long, conflicts_with_all = ["x", "y", "given"])]
    pub queries: Option<PathBuf>,
    /// Query the mutilated graph do(a) (policy edges removed).
    #[arg(long = "do-actions")]
    pub do_actions: bool,
}

/// One batch answer, fields in the documented order.
#[derive(Serialize)]
struct Answer {
    separated: bool,
    path: Option<Vec<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct QueryLine {
    x: Vec<String>,
    y: Vec<String>,
    #[serde(default)]
    given: Vec<String>,
}

/// Reads and validates a masks file.
pub fn load_masks(path: &Path) -> Result<Masks> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading masks file {}", path.display()))?;
    Masks::from_json(&text).with_context(|| format!("masks file {}", path.display()))
}

fn parse_vars(items: &[String]) -> Result<Vec<Var>> {
    items
        .iter()
        .map(|s| s.parse::<Var>().map_err(anyhow::Error::from))
        .collect()
}

/// Runs `adacred dsep`.
pub fn run(args: &DsepArgs) -> Result<()> {
    let masks = load_masks(&args.masks)?;
    let g = if args.do_actions {
        Unrolled::intervened(&masks, args.horizon)?
    } else {
        Unrolled::new(&masks, args.horizon)?
    };
    match &args.queries {
        Some(file) => batch(&g, file),
        None => {
            let x = parse_var_list(&args.x).context("--x")?;
            let y = parse_var_list(&args.y).context("--y")?;
            let z = parse_var_list(&args.given).context("--given")?;
            let r = g.d_separated(&x, &y, &z)?;
            let set = |v: &[Var]| v.iter().map(Var::to_string).collect::<Vec<_>>().join(", ");
            let head = format!("{{{}}} ⟂ {{{}}} | {{{}}}", set(&x), set(&y), set(&z));
            match r.witness {
                None => println!("{head}: separated"),
                Some(w) => {
                    println!("{head}: connected");
                    println!("active path: {}", g.format_path(&w));
                }
            }
            Ok(())
        }
    }
}

fn batch(g: &Unrolled, file: &Path) -> Result<()> {
    let f = std::fs::File::open(file)
        .with_context(|| format!("opening queries file {}", file.display()))?;
    let out = std::io::stdout();
    let mut out = BufWriter::new(out.lock());
    for (n, line) in BufReader::new(f).lines().enumerate() {
        let lineno = n + 1;
        let line = line.with_context(|| format!("{}: line {lineno}", file.display()))?;
        let res = (|| -> Result<String> {
            if line.trim().is_empty() {
                bail!("empty line (expected one JSON query per line)");
            }
            let q: QueryLine = serde_json::from_str(&line)?;
            let r = g.d_separated(
                &parse_vars(&q.x)?,
                &parse_vars(&q.y)?,
                &parse_vars(&q.given)?,
            )?;
            let path = r
                .witness
                .map(|w| w.iter().map(Var::to_string).collect::<Vec<_>>());
            Ok(serde_json::to_string(&Answer {
                separated: r.separated,
                path,
            })?)
        })()
        .with_context(|| format!("{}: line {lineno}", file.display()))?;
        writeln!(out, "{res}")?;
    }
    out.flush()?;
    Ok(())
}
