//! `adacred recover` and `adacred ci-test`: structure recovery and single CI tests on a dataset.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use adacred_causal::ci::student_t::StudentT;
use adacred_causal::recover::{
    Conditioning, FullCiParams, Pc1Params, compare_masks, full_ci, render_comparison_named,
};
use adacred_causal::{CiTest, Correction, FisherZ, TestKind, VarNames};

use adacred_experiments::export::{ExportInput, write_export};
use adacred_synthetic::{Dataset, LaggedMoments};

/// The population oracle's SEM when the dataset's weights are linear-Gaussian with exogenous
/// actions (None otherwise: `oracle-pop` then reports what is missing).
fn sem_of(data: &Dataset) -> Option<adacred_causal::LinearGaussianSem> {
    data.weights().and_then(|w| w.to_sem().ok())
}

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

/// Parses the FullCI settings of the CLI flags (validated once here).
pub fn fullci_params(
    alpha: f64,
    correction: &str,
    conditioning: &str,
    preselect: Option<f64>,
) -> Result<FullCiParams> {
    let correction: Correction = correction.parse().map_err(anyhow::Error::from)?;
    let conditioning = match conditioning {
        "full" => Conditioning::Full,
        "paper-form" => Conditioning::PaperForm,
        other => anyhow::bail!("--conditioning `{other}`: allowed full, paper-form"),
    };
    let params = FullCiParams {
        alpha,
        correction,
        conditioning,
        preselect: preselect.map(|alpha_pc| Pc1Params {
            alpha_pc,
            max_conds_dim: None,
        }),
    };
    params.check()?;
    Ok(params)
}

/// `--discretize` belongs to G² only.
fn check_discretize(kind: TestKind, bins: Option<usize>) -> Result<()> {
    if bins.is_some() && kind != TestKind::G2 {
        anyhow::bail!("--discretize applies to --test g2 only (got --test {kind})");
    }
    Ok(())
}

/// The CI test of `kind` on the lagged view; G² with `--discretize` bins continuous columns.
fn build_test(
    kind: TestKind,
    lagged: &adacred_causal::LaggedData,
    data: &Dataset,
    sem: Option<&adacred_causal::LinearGaussianSem>,
    seed: u64,
    bins: Option<usize>,
) -> Result<Box<dyn CiTest>> {
    Ok(match bins {
        Some(b) => Box::new(adacred_causal::ci::G2::discretized(lagged, b)?),
        None => kind.build(lagged, data.masks(), sem, seed)?,
    })
}

/// Runs `adacred recover`.
pub fn run_recover(args: &RecoverArgs) -> Result<()> {
    let kind: TestKind = args.test.parse()?;
    let params = fullci_params(
        args.alpha,
        &args.correction,
        &args.conditioning,
        args.preselect,
    )?;
    check_discretize(kind, args.discretize)?;
    let schema = args.own.schema()?;
    if schema.is_none() && matches!(kind, TestKind::FisherZ | TestKind::StudentT) {
        // a covariance test needs only the lagged covariance: stream the file through it
        // (constant memory, one pass, data larger than RAM) instead of loading the dataset
        let bar = read_progress(&args.data);
        let lm = LaggedMoments::read_with_progress(&args.data, &|rows, total| {
            if let Some(t) = total {
                bar.set_length(t);
            }
            bar.set_position(rows);
        });
        bar.finish_and_clear();
        let lm = lm?;
        return (|| -> Result<()> {
            let n = lm.n();
            let test: Box<dyn CiTest> = if kind == TestKind::FisherZ {
                Box::new(FisherZ::from_moments(
                    lm.columns.clone(),
                    lm.moments.clone(),
                )?)
            } else {
                Box::new(StudentT::from_moments(
                    lm.columns.clone(),
                    lm.moments.clone(),
                )?)
            };
            report_recovery(
                args,
                &params,
                test.as_ref(),
                &VarNames::canonical(lm.d, lm.m),
                n,
                lm.masks.as_ref(),
            )
        })()
        .with_context(|| format!("data {}", args.data.display()));
    }
    let data = match &schema {
        Some(s) => args.own.load_with(&args.data, s)?,
        None => Dataset::load(&args.data)?,
    };
    (|| -> Result<()> {
        let sem = sem_of(&data);
        let lagged = data.lagged()?;
        let test = build_test(
            kind,
            &lagged,
            &data,
            sem.as_ref(),
            args.seed,
            args.discretize,
        )?;
        report_recovery(
            args,
            &params,
            test.as_ref(),
            data.var_names(),
            lagged.n(),
            data.masks(),
        )
    })()
    .with_context(|| format!("data {}", args.data.display()))
}

/// Runs FullCI with `test` and prints the estimate (text or JSON) against the truth, if any.
fn report_recovery(
    args: &RecoverArgs,
    params: &FullCiParams,
    test: &dyn CiTest,
    names: &VarNames,
    n: usize,
    truth: Option<&adacred_causal::Masks>,
) -> Result<()> {
    let data = &args.data;
    let (d, m) = (names.d(), names.m());
    let rec = full_ci(test, d, m, params)?;
    let metrics = truth.map(|t| compare_masks(t, &rec.masks)).transpose()?;
    if let Some(dir) = &args.export {
        let files = write_export(dir, &ExportInput::recovery(names, &rec))
            .with_context(|| format!("--export {}", dir.display()))?;
        eprintln!("exported {} files to {}", files.len(), dir.display());
    }
    if args.json {
        let out = json!({
            "var_names": names.all(),
            "masks": rec.masks,
            "p_values": rec.p_values.blocks(),
            "adjusted_p_values": rec.adjusted.blocks(),
            "effects": rec.effects.blocks(),
            "test": rec.test,
            "alpha": params.alpha,
            "correction": params.correction,
            "conditioning": params.conditioning,
            "n": n,
            "n_tests": rec.n_tests,
            "metrics": metrics,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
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
    print!("{}", render_comparison_named(truth, &rec.masks, names));
    if let Some(m) = metrics {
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
    let kind: TestKind = args.test.parse()?;
    check_discretize(kind, args.discretize)?;
    let data = args.own.load(&args.data)?;
    (|| -> Result<()> {
        let names = data.var_names();
        let x = names.parse_var_list(&args.x).context("--x")?;
        let y = names.parse_var_list(&args.y).context("--y")?;
        let (&[x], &[y]) = (x.as_slice(), y.as_slice()) else {
            anyhow::bail!("--x and --y take exactly one variable each");
        };
        let z = names.parse_var_list(&args.given).context("--given")?;
        let lagged = data.lagged()?;
        let sem = sem_of(&data);
        let test = build_test(
            kind,
            &lagged,
            &data,
            sem.as_ref(),
            args.seed,
            args.discretize,
        )?;
        let (xl, yl) = (names.label(x), names.label(y));
        let r = test
            .test(x, y, &z)
            .with_context(|| format!("{kind} test of {xl} vs {yl}"))?;
        let dependent = r.p_value < args.alpha;
        let decision = if dependent { "dependent" } else { "independent" };
        let zs: Vec<String> = z.iter().map(|v| names.label(*v)).collect();
        if args.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&json!({
                    "test": kind, "x": xl, "y": yl, "given": zs, "result": r,
                    "alpha": args.alpha, "decision": decision, "dependent": dependent,
                }))?
            );
        } else {
            println!(
                "{kind}: {xl} vs {yl} given {{{}}}: statistic {:.4}, p-value {:.4e}, effect {:.4}, dof {}, n {}",
                zs.join(", "),
                r.statistic,
                r.p_value,
                r.effect,
                r.dof,
                r.n
            );
            println!(
                "decision at alpha = {}: {} (p {} alpha{})",
                args.alpha,
                decision,
                if dependent { "<" } else { ">=" },
                if dependent {
                    format!(": {xl} and {yl} are dependent given the set")
                } else {
                    format!(": {xl} ⟂ {yl} | the set is not rejected")
                }
            );
        }
        Ok(())
    })()
    .with_context(|| format!("data {}", args.data.display()))
}
