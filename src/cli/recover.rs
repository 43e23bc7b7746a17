//! `adacred recover` and `adacred ci-test`: structure recovery and single CI tests on a dataset.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use adacred_causal::recover::render_comparison_named;

use adacred_experiments::export::{ExportInput, write_export};
use adacred_experiments::jobs::ArgStyle;
use adacred_experiments::jobs::recover::{
    CiTestJob, CiTestSettings, RecoverJob, RecoverSettings, RecoveryOutcome,
};
use adacred_synthetic::{Dataset, LaggedMoments};

/// Recover the lagged causal structure of a dataset by FullCI (corrected Theorem 2).
#[derive(Debug, Args)]
#[command(
    after_help = "Examples:\n  adacred generate --seed 1 --out data/ex1\n  adacred recover --data data/ex1 --test fisher-z --alpha 0.05 --correction holm\n  \
adacred recover --data shop.csv --g price,stock --a order --r profit --episode store --t day   # own columns"
)]
pub struct RecoverArgs {
    /// Dataset directory (from `adacred generate`) or a trajectories CSV / NPY file (canonical
    /// columns episode,t,g0..,a0..,r, or any columns with --schema / --g --r …).
    #[arg(long)]
    pub data: PathBuf,
    /// The user's own columns.
    #[command(flatten)]
    pub own: super::data::SchemaArgs,
    /// CI test: fisher-z, student-t, g2, rcit, oracle-dsep, oracle-pop.
    #[arg(long, default_value = "fisher-z")]
    pub test: String,
    /// Decision level after correction.
    #[arg(long, value_parser = super::probability, default_value_t = 0.05)]
    pub alpha: f64,
    /// Multiple-testing correction: none, bonferroni, holm, bh, by.
    #[arg(long, default_value = "holm")]
    pub correction: String,
    /// Conditioning sets: full (corrected Theorem 2) or paper-form (erratum E4).
    #[arg(long, default_value = "full")]
    pub conditioning: String,
    /// Run the PC1 parent preselection (PCMCI) first, with this alpha_pc.
    #[arg(long, value_parser = super::probability)]
    pub preselect: Option<f64>,
    /// G²: bin every continuous column into BINS equal-frequency levels (by rank) first.
    #[arg(long, value_name = "BINS")]
    pub discretize: Option<usize>,
    /// Seed of randomized tests (rcit).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print the estimate as JSON (masks.json schema + p-values + metrics).
    #[arg(long)]
    pub json: bool,
    /// Also write the estimate to DIR in the formats other tools read: graph.npy, p_matrix.npy,
    /// val_matrix.npy (Tigramite's (N, N, 2) layout), var_names.json, edges.csv, graph.dot,
    /// graph.graphml (networkx.read_graphml).
    #[arg(long, value_name = "DIR")]
    pub export: Option<PathBuf>,
}

/// A progress bar on stderr for the streamed covariance of a large file (over 64 MB; hidden
/// for smaller files and when stderr is not a terminal, so it never changes the output).
fn read_progress(data: &std::path::Path) -> indicatif::ProgressBar {
    let size = |p: &std::path::Path| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
    let (bytes, npy) = if data.is_dir() {
        let npy = size(&data.join("trajectories.npy"));
        (npy.max(size(&data.join("trajectories.csv"))), npy > 0)
    } else {
        (size(data), data.extension().is_some_and(|e| e == "npy"))
    };
    if bytes < 64 << 20 {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(0);
    // the row count of a CSV is not known before the end: a counter, not a bar
    let template = if npy {
        "{msg}: {human_pos}/{human_len} rows [{elapsed_precise}, eta {eta}]"
    } else {
        "{msg}: {human_pos} rows [{elapsed_precise}]"
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message("covariance of the lagged rows");
    bar
}

/// Runs `adacred recover`.
pub fn run_recover(args: &RecoverArgs) -> Result<()> {
    let job = RecoverJob::new(
        &RecoverSettings {
            test: &args.test,
            alpha: args.alpha,
            correction: &args.correction,
            conditioning: &args.conditioning,
            preselect: args.preselect,
            discretize: args.discretize,
            seed: args.seed,
        },
        ArgStyle::Cli,
    )?;
    let schema = args.own.schema()?;
    if job.streams() {
        // a covariance test needs only the lagged covariance: stream the file through it
        // (constant memory, one pass, data larger than RAM) instead of loading the dataset
        let bar = read_progress(&args.data);
        let progress = |rows, total: Option<u64>| {
            if let Some(t) = total {
                bar.set_length(t);
            }
            bar.set_position(rows);
        };
        let lm = match &schema {
            None => LaggedMoments::read_with_progress(&args.data, &progress).map_err(Into::into),
            Some(s) => args.own.stream_with(&args.data, s, &progress),
        };
        bar.finish_and_clear();
        let lm = lm?;
        return (|| -> Result<()> { report_recovery(args, &job.on_moments(lm)?) })()
            .with_context(|| format!("data {}", args.data.display()));
    }
    let data = match &schema {
        Some(s) => args.own.load_with(&args.data, s)?,
        None => Dataset::load(&args.data)?,
    };
    (|| -> Result<()> { report_recovery(args, &job.on_dataset(&data)?) })()
        .with_context(|| format!("data {}", args.data.display()))
}

/// Prints a recovery's estimate (text or JSON) against the truth, if any, and writes
/// `--export`.
fn report_recovery(args: &RecoverArgs, out: &RecoveryOutcome) -> Result<()> {
    let data = &args.data;
    let (rec, params, names, n) = (&out.recovery, &out.recovery.params, &out.names, out.n);
    let (d, m) = (names.d(), names.m());
    if let Some(dir) = &args.export {
        let files = write_export(dir, &ExportInput::recovery(names, rec))
            .with_context(|| format!("--export {}", dir.display()))?;
        eprintln!("exported {} files to {}", files.len(), dir.display());
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out.json())?);
        return Ok(());
    }
    println!(
        "FullCI on {} ({} transitions, d = {}, m = {}): test {}, alpha {}, correction {}, {} tests",
        data.display(),
        n,
        d,
        m,
        rec.test,
        params.alpha,
        params.correction,
        rec.n_tests
    );
    print!(
        "{}",
        render_comparison_named(out.truth.as_ref(), &rec.masks, names)
    );
    if let Some(m) = &out.metrics {
        println!(
            "SHD {}  F1 {:.3}  precision {:.3}  recall {:.3}  exact {}  g^min {} vs true {} ({})",
            m.shd,
            m.overall.f1,
            m.overall.precision,
            m.overall.recall,
            if m.exact { "✓" } else { "✗" },
            names.latent_set(&m.g_min_estimated),
            names.latent_set(&m.g_min_true),
            if m.g_min_exact { "✓" } else { "✗" }
        );
    } else {
        println!(
            "g^min of the estimate: {}",
            names.latent_set(&adacred_causal::g_min(&rec.masks))
        );
        println!("(no masks.json next to the data: no truth to compare with)");
    }
    Ok(())
}

/// Run one conditional-independence test on a dataset's lagged view.
#[derive(Debug, Args)]
#[command(
    after_help = "Variables are lagged-view columns NAME@LAG with a RELATIVE lag: @-1 is the lagged slice t-1, \
@0 the current slice t (tables print them as g1@t-1, g0@t). `adacred dsep` instead takes ABSOLUTE times \
of the unrolled graph (g3@4 = g3 at time 4). NAME is g<i>, a<k>, r or the user's column name (with --schema / --g …).\n\
Examples:\n  adacred generate --seed 1 --out data/ex1\n  adacred ci-test --data data/ex1 --x g1@-1 --y g0@0 --given g0@-1,a0@-1 --test fisher-z\n  \
adacred ci-test --data shop.csv --g price,stock --r profit --x price@-1 --y profit@0 --given stock@-1"
)]
pub struct CiTestArgs {
    /// Dataset directory or trajectories CSV / NPY file.
    #[arg(long)]
    pub data: PathBuf,
    /// The user's own columns.
    #[command(flatten)]
    pub own: super::data::SchemaArgs,
    /// X (one variable, relative lag: e.g. g1@-1 for g1 at t-1).
    #[arg(long)]
    pub x: String,
    /// Y (one variable, relative lag: e.g. g0@0 for g0 at t).
    #[arg(long)]
    pub y: String,
    /// Significance level of the printed decision (dependent when p < alpha).
    #[arg(long, value_parser = super::probability, default_value_t = 0.05)]
    pub alpha: f64,
    /// Conditioning set, comma-separated (may be empty).
    #[arg(long, default_value = "")]
    pub given: String,
    /// CI test: fisher-z, student-t, g2, rcit, oracle-dsep, oracle-pop.
    #[arg(long, default_value = "fisher-z")]
    pub test: String,
    /// G²: bin every continuous column into BINS equal-frequency levels (by rank) first.
    #[arg(long, value_name = "BINS")]
    pub discretize: Option<usize>,
    /// Seed of randomized tests (rcit).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `adacred ci-test`.
pub fn run_ci_test(args: &CiTestArgs) -> Result<()> {
    let job = CiTestJob::new(
        CiTestSettings {
            test: &args.test,
            x: &args.x,
            y: &args.y,
            given: &args.given,
            alpha: args.alpha,
            discretize: args.discretize,
            seed: args.seed,
        },
        ArgStyle::Cli,
    )?;
    let data = args.own.load(&args.data)?;
    (|| -> Result<()> {
        let out = job.run(&data)?;
        if args.json {
            println!("{}", serde_json::to_string_pretty(&out.json())?);
            return Ok(());
        }
        let (r, xl, yl, dependent) = (&out.result, &out.x, &out.y, out.dependent);
        println!(
            "{}: {xl} vs {yl} given {{{}}}: statistic {:.4}, p-value {:.4e}, effect {:.4}, dof {}, n {}",
            out.kind,
            out.given.join(", "),
            r.statistic,
            r.p_value,
            r.effect,
            r.dof,
            r.n
        );
        println!(
            "decision at alpha = {}: {} (p {} alpha{})",
            args.alpha,
            out.decision(),
            if dependent { "<" } else { ">=" },
            if dependent {
                format!(": {xl} and {yl} are dependent given the set")
            } else {
                format!(": {xl} ⟂ {yl} | the set is not rejected")
            }
        );
        Ok(())
    })()
    .with_context(|| format!("data {}", args.data.display()))
}
