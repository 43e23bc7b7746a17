//! `adacred verify`: the README's main command. It generates the embedded default dataset and
//! runs a fixed sequence of stages on it; each stage prints one section.
//!
//! Stages so far: the true structure, the dataset summary. Later issues append stages
//! (structure recovery, credit masks, learners) to [`STAGES`]; a stage reads the shared
//! [`VerifyContext`] and writes its section, nothing in it is faked.

use std::io::Write;
use std::path::PathBuf;

use adacred_causal::Var;
use adacred_synthetic::{Dataset, Generator, GeneratorConfig, describe_truth, linalg};
use clap::Args;

/// Generate the embedded default latent MDP and verify the theory on it.
#[derive(Debug, Args)]
#[command(after_help = "Example:
  adacred verify                 # default dataset, seed 0
  adacred verify --seed 3 --out data/verify")]
pub struct VerifyArgs {
    /// Seed of the default dataset.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also write the generated dataset directory here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Everything the stages share.
pub struct VerifyContext {
    /// The config used (the embedded default with the chosen seed).
    pub config: GeneratorConfig,
    /// The generator (truth: masks, weights).
    pub generator: Generator,
    /// The generated dataset.
    pub dataset: Dataset,
}

/// A verdict of one claim: its name, whether it holds, and the number behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// What is claimed.
    pub claim: String,
    /// Whether it holds.
    pub passed: bool,
    /// The number(s) behind the verdict.
    pub detail: String,
}

impl Check {
    fn new(claim: impl Into<String>, passed: bool, detail: impl Into<String>) -> Self {
        Check {
            claim: claim.into(),
            passed,
            detail: detail.into(),
        }
    }
}

/// One stage: a title and a function writing its section and returning its checks.
pub type Stage = (
    &'static str,
    fn(&VerifyContext, &mut dyn Write) -> anyhow::Result<Vec<Check>>,
);

/// The stages, in order. Append new stages here.
pub const STAGES: &[Stage] = &[
    ("true structure", stage_truth),
    ("dataset", stage_dataset),
    (
        "structure recovery (FullCI, corrected Theorem 2)",
        stage_recovery,
    ),
    (
        "Lasso masks and credit routes (paper J_reg, Theorem 1)",
        stage_lasso_credit,
    ),
];

/// Builds the context: the embedded default config with `seed`, its generator and dataset.
///
/// # Errors
/// Generator errors (none for the embedded default).
pub fn context(seed: u64) -> anyhow::Result<VerifyContext> {
    let config = GeneratorConfig {
        seed,
        ..GeneratorConfig::default()
    };
    let generator = Generator::new(&config)?;
    let dataset = generator.generate()?;
    Ok(VerifyContext {
        config,
        generator,
        dataset,
    })
}

/// Prints the masks as matrices, g^min, the compact set and the distractors.
///
/// # Errors
/// Write errors.
pub fn stage_truth(ctx: &VerifyContext, out: &mut dyn Write) -> anyhow::Result<Vec<Check>> {
    let masks = ctx.generator.masks();
    write!(out, "{}", describe_truth(masks))?;
    let h = adacred_causal::default_horizon(masks);
    let report = adacred_causal::theorem1(masks, h)?;
    writeln!(
        out,
        "Theorem 1 (corrected) on the DBN unrolled over {h} slices: {} sufficiency queries, {} violations; necessity {}",
        report.sufficiency_tests,
        report.sufficiency_violations.len(),
        if report.necessity_holds() {
            "holds"
        } else {
            "fails"
        }
    )?;
    Ok(vec![Check::new(
        "Theorem 1 (corrected): S_t keeps exactly g^min on the true DBN",
        report.holds(),
        format!(
            "{} violations over {} queries",
            report.sufficiency_violations.len(),
            report.sufficiency_tests
        ),
    )])
}

/// Prints the dataset summary, the stability margin and the weakest true edge.
///
/// # Errors
/// Write or numerical errors.
pub fn stage_dataset(ctx: &VerifyContext, out: &mut dyn Write) -> anyhow::Result<Vec<Check>> {
    let ds = &ctx.dataset;
    write!(out, "{}", ds.summary())?;
    let w = ctx.generator.weights();
    let sys = w.augmented_system()?;
    writeln!(
        out,
        "augmented (g, a, r) system: spectral radius {:.4}",
        linalg::spectral_radius(&sys.a)?
    )?;
    let weakest = w
        .g_to_g
        .iter()
        .flatten()
        .chain(w.a_to_g.iter().flatten())
        .chain(&w.r_to_g)
        .chain(&w.g_to_r)
        .chain(&w.a_to_r)
        .filter(|x| **x != 0.0)
        .fold(f64::INFINITY, |a, &b| a.min(b.abs()));
    writeln!(
        out,
        "{} true edges; weakest |weight| {weakest:.3}",
        ctx.generator.masks().n_edges()
    )?;
    let x = ds.lagged()?;
    writeln!(
        out,
        "lagged view: {} transitions × {} columns ({} lagged: {} …; {} targets)",
        x.n(),
        x.p(),
        x.lagged().len(),
        x.lagged()
            .iter()
            .take(3)
            .map(Var::to_string)
            .collect::<Vec<_>>()
            .join(", "),
        x.targets().len()
    )?;
    Ok(Vec::new())
}

/// FullCI with Fisher-z (default α = 0.05, Holm) on the default dataset: the table true vs
/// recovered, metrics, and verdicts on exact recovery and on g^min.
///
/// # Errors
/// CI-test errors.
pub fn stage_recovery(ctx: &VerifyContext, out: &mut dyn Write) -> anyhow::Result<Vec<Check>> {
    use adacred_causal::recover::{FullCiParams, compare_masks, full_ci, render_comparison};
    let x = ctx.dataset.lagged()?;
    let params = FullCiParams::default();
    let test = adacred_causal::FisherZ::new(&x)?;
    let rec = full_ci(&test, x.d(), x.m(), &params)?;
    let truth = ctx.generator.masks();
    let m = compare_masks(truth, &rec.masks)?;
    writeln!(
        out,
        "test {} on {} transitions, alpha {}, correction {}, {} tests",
        rec.test,
        x.n(),
        params.alpha,
        params.correction,
        rec.n_tests
    )?;
    write!(out, "{}", render_comparison(Some(truth), &rec.masks))?;
    writeln!(
        out,
        "SHD {}  precision {:.3}  recall {:.3}  F1 {:.3}",
        m.shd, m.overall.precision, m.overall.recall, m.overall.f1
    )?;
    Ok(vec![
        Check::new(
            "FullCI recovers every mask block exactly",
            m.exact,
            format!("SHD {}, F1 {:.3}", m.shd, m.overall.f1),
        ),
        Check::new(
            "g^min of the recovered masks equals the true g^min",
            m.g_min_exact,
            format!("estimated {:?}, true {:?}", m.g_min_estimated, m.g_min_true),
        ),
    ])
}

/// Runs `adacred verify`: every stage in order, printed to stdout.
///
/// # Errors
/// Any stage's error.
pub fn run(args: &VerifyArgs) -> anyhow::Result<()> {
    let ctx = context(args.seed)?;
    if let Some(dir) = &args.out {
        ctx.dataset.write_dir(dir)?;
    }
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    writeln!(
        out,
        "adacred verify: embedded default dataset (seed {})",
        ctx.config.seed
    )?;
    let mut checks = Vec::new();
    for (title, stage) in STAGES {
        writeln!(out, "\n== {title} ==")?;
        checks.extend(stage(&ctx, &mut out)?);
    }
    writeln!(out, "\n== verdicts ==")?;
    for c in &checks {
        writeln!(
            out,
            "{} {}  ({})",
            if c.passed { "✓" } else { "✗" },
            c.claim,
            c.detail
        )?;
    }
    let failed = checks.iter().filter(|c| !c.passed).count();
    writeln!(
        out,
        "{} of {} checks hold",
        checks.len() - failed,
        checks.len()
    )?;
    if failed > 0 {
        anyhow::bail!(ChecksFailed(failed));
    }
    Ok(())
}

/// Lasso (stability selection) masks, the structural credit route (g^min of the learned masks)
/// and the multi-horizon direct route (`direct_credit_default`: per-horizon L1 regressions of
/// r_{t+1+k} on g_t, r_t screened by episode-clustered tests), both checks; the single
/// return-to-go regression (γ = 0.5) is printed as a finding: its coefficients
/// Σ_k γ^k w_grᵀ A^k shrink geometrically along long paths, so at 20k transitions it finds
/// g^min in about half of the seeds (docs/EXPERIMENTS.md).
///
/// # Errors
/// Learner errors.
pub fn stage_lasso_credit(ctx: &VerifyContext, out: &mut dyn Write) -> anyhow::Result<Vec<Check>> {
    use adacred_causal::credit::SetMetrics;
    use adacred_causal::recover::{compare_masks, render_comparison};
    use adacred_causal::{
        LassoLearner, MaskLearner, direct_credit, direct_credit_default, g_min, structural_credit,
    };
    let x = ctx.dataset.lagged()?;
    let params = crate::cli::learn::lasso_params("stability", ctx.config.seed)?.check()?;
    let learned = LassoLearner::new(params.clone()).learn(&x)?;
    let truth = ctx.generator.masks();
    let raw = compare_masks(truth, &learned.masks)?;
    // post-selection confirmation: each selected edge tested given the other learned parents
    let confirmed = adacred_causal::confirm_edges(
        &learned.masks,
        &adacred_causal::FisherZ::new(&x)?,
        0.05,
        adacred_causal::Correction::Holm,
    )?;
    let m = compare_masks(truth, &confirmed.masks)?;
    writeln!(
        out,
        "Lasso, stability selection: SHD {}, F1 {:.3}; after Fisher-z confirmation of its {} edges (Holm α = 0.05): SHD {}, F1 {:.3}",
        raw.shd,
        raw.overall.f1,
        confirmed.tests.len(),
        m.shd,
        m.overall.f1
    )?;
    if !m.exact {
        write!(out, "{}", render_comparison(Some(truth), &confirmed.masks))?;
    }
    let gm = g_min(truth);
    let structural = structural_credit(&confirmed.masks);
    writeln!(
        out,
        "credit, structural route: {structural:?}; true g^min {gm:?}"
    )?;
    let horizons = direct_credit_default(&x, ctx.config.seed)?;
    let first = horizons.first_horizon(x.d());
    let hm = SetMetrics::compare(&horizons.latents, &gm);
    writeln!(
        out,
        "credit, direct route ({} horizons r_(t+1+k) on g_t, r_t; joint clustered Wald, Holm α = 0.01): {:?} (precision {:.2}, recall {:.2})",
        horizons.per_horizon.len(),
        horizons.latents,
        hm.precision,
        hm.recall
    )?;
    let firsts: Vec<String> = first
        .iter()
        .enumerate()
        .filter_map(|(i, f)| f.map(|k| format!("g{i}@k={k}")))
        .collect();
    writeln!(
        out,
        "  first horizon each latent enters: {}",
        firsts.join(" ")
    )?;
    let gamma = 0.5;
    let rtg = ctx.dataset.lagged_returns_to_go(gamma)?;
    let direct = direct_credit(&x, &rtg, &params)?;
    let dm = SetMetrics::compare(&direct.latents, &gm);
    writeln!(
        out,
        "credit, single return-to-go regression (γ = {gamma}): {:?} — finding, not a check: {} (precision {:.2}, recall {:.2}); \
         its coefficients shrink as γ^k along paths of length k (docs/EXPERIMENTS.md)",
        direct.latents,
        if dm.exact { "= g^min" } else { "≠ g^min" },
        dm.precision,
        dm.recall
    )?;
    Ok(vec![
        Check::new(
            "credit mask (structural route, confirmed Lasso masks) = g^min",
            structural == gm,
            format!("{structural:?} vs {gm:?}; Lasso SHD {}", m.shd),
        ),
        Check::new(
            "credit mask (direct route, multi-horizon) = g^min",
            horizons.latents == gm,
            format!(
                "{:?} vs {gm:?}; precision {:.2}, recall {:.2}",
                horizons.latents, hm.precision, hm.recall
            ),
        ),
    ])
}

/// The error `verify` returns when a check fails (the CLI maps it to exit code 1).
#[derive(Debug)]
pub struct ChecksFailed(pub usize);

impl std::fmt::Display for ChecksFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} verify check(s) failed", self.0)
    }
}

impl std::error::Error for ChecksFailed {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_print_the_truth_and_the_summary() {
        let ctx = context(0).unwrap();
        let mut out = Vec::new();
        for (_, stage) in STAGES {
            stage(&ctx, &mut out).unwrap();
        }
        let text = String::from_utf8(out).unwrap();
        let gmin = adacred_causal::g_min(ctx.generator.masks());
        let listed: Vec<String> = gmin.iter().map(|i| format!("g{i}")).collect();
        assert!(text.contains(&format!("g^min       = {{{}}}", listed.join(", "))));
        assert!(text.contains("200 episodes, 20200 rows, 20000 transitions"));
        assert!(text.contains("lagged view: 20000 transitions × 24 columns"));
    }
}
