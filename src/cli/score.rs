//! `adacred score`: grade an estimated lagged structure (masks.json, a Tigramite graph.npy,
//! an edges.csv, or a credit set) against the true masks (thin wrapper over
//! `adacred_experiments::score`).

use std::path::PathBuf;

use adacred_experiments::score::{self, EstimateFormat, ScoreRequest};
use anyhow::Result;
use clap::{Args, ValueEnum};

/// Grade an estimate of the lagged structure against the true masks.
///
/// Reports TP, FP, FN, precision, recall, F1 and SHD over the five lagged blocks (g_to_g,
/// a_to_g, r_to_g, g_to_r, a_to_r), pooled and per block, and the estimate's g^min against
/// the true one. Entries outside the blocks (edges into a_t, r → r, lag 0, lag > 1, marks
/// other than `-->` / `o->`) are listed as `extra` and not counted. Exit code 0 whatever the
/// score (it is a report, not a check), 2 for bad input.
#[derive(Debug, Args)]
#[command(after_help = "Examples:
  adacred generate --seed 1 --out data/ex1
  adacred recover --data data/ex1 --export out/ex1
  adacred score --truth data/ex1 --estimate out/ex1/graph.npy
  adacred score --truth data/ex1/masks.json --estimate out/ex1/edges.csv --json
  adacred score --truth data/ex1 --estimate-credit 0,2,3
  adacred score --truth data/ex1 --estimate pcmci_graph.npy --var-names names.json   # your method's graph

Graph semantics: graph[i, j, 1] = \"-->\" (or \"o->\") means variable i at t-1 → variable j at t;
a numeric (N, N, τ_max + 1) array uses 1 for an edge. Variables are in [g…, a…, r] order unless
--var-names lists the estimate's own order (Tigramite's var_names), names matched against the
truth's (canonical g0…, a0…, r, or those of --truth-names).")]
pub struct ScoreArgs {
    /// The truth: a masks file (masks.json schema) or a dataset directory holding masks.json.
    #[arg(long, value_name = "MASKS_JSON|DATASET_DIR")]
    pub truth: PathBuf,
    /// The estimate file (format detected from its extension and content, or --format).
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present = "estimate_credit",
        conflicts_with = "estimate_credit"
    )]
    pub estimate: Option<PathBuf>,
    /// The estimate's format: masks (masks.json schema), tigramite (graph array, NPY), edges
    /// (CSV source,target,lag[,p,val]), credit (JSON list of latent indices or names).
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub format: Option<FormatArg>,
    /// The estimate's variable names in its array order (JSON list of N names, e.g.
    /// Tigramite's var_names); each is matched against the truth's names, and the report
    /// prints these names.
    #[arg(long, value_name = "FILE")]
    pub var_names: Option<PathBuf>,
    /// The dataset's own names in [g…, a…, r] order (JSON list of N names, e.g. an export's
    /// var_names.json), so that estimates may use them; default the canonical g0…, a0…, r.
    #[arg(long, value_name = "FILE")]
    pub truth_names: Option<PathBuf>,
    /// A credit set to grade against g^min instead of an estimate file: latent indices or
    /// names, comma-separated ("1,3,4"; "" is the empty set).
    #[arg(long, value_name = "LIST")]
    pub estimate_credit: Option<String>,
    /// Print the report as JSON (keys tp, fp, fn, precision, recall, f1, shd, blocks,
    /// g_min_estimate, g_min_true, g_min_exact, extra, …).
    #[arg(long)]
    pub json: bool,
}

/// `--format` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// masks.json schema.
    Masks,
    /// Tigramite graph array (NPY).
    Tigramite,
    /// Edge list CSV.
    Edges,
    /// Credit set (JSON list).
    Credit,
}

impl From<FormatArg> for EstimateFormat {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::Masks => EstimateFormat::Masks,
            FormatArg::Tigramite => EstimateFormat::Tigramite,
            FormatArg::Edges => EstimateFormat::Edges,
            FormatArg::Credit => EstimateFormat::Credit,
        }
    }
}

/// Runs `adacred score`.
pub fn run(args: &ScoreArgs) -> Result<()> {
    let report = score::score(&ScoreRequest {
        truth: Some(&args.truth),
        estimate: args.estimate.as_deref(),
        format: args.format.map(EstimateFormat::from),
        credit: args.estimate_credit.as_deref(),
        var_names: args.var_names.as_deref(),
        truth_names: args.truth_names.as_deref(),
    })?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", score::render_text(&report));
    }
    Ok(())
}
