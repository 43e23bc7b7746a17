//! The stages of [`super::verify`]: each prints its section, returns its `report.json` data,
//! its checks and its findings, and fills the typed [`Artifacts`] the figures are drawn from.

use std::io::Write;

use crate::error::{ExperimentsError, Result};
use adacred_causal::credit::SetMetrics;
use adacred_causal::recover::{FullCiParams, compare_masks, full_ci, render_comparison_named};
use adacred_causal::{
    Correction, CreditAnalysis, FisherZ, LaggedData, LassoLearner, LassoValidParams, MaskLearner,
    Masks, SelectionRule, Var, compact_set, confirm_edges, default_horizon, distractors, g_min,
    structural_credit, sufficient_set, theorem1,
};
use adacred_model::{WorldModelConfig, fit_masked_world_model};
use adacred_synthetic::{describe_truth, linalg};
use serde_json::{Value, json};

use super::{Artifacts, Check, CreditRoute, Finding, Input};

/// What one stage returns.
pub(super) struct StageOut {
    pub data: Value,
    pub checks: Vec<Check>,
    pub findings: Vec<Finding>,
}

impl StageOut {
    fn data(data: Value) -> Self {
        StageOut {
            data,
            checks: Vec::new(),
            findings: Vec::new(),
        }
    }
}

/// The reduced-budget masked world model `verify` fits: 1500 Adam steps of 256 rows, 16 hidden
/// units per target, 4 gate samples per step (the defaults of
/// [`WorldModelConfig`] are 2000 × 1024, 32, 8). Measured on seeds 0–11 of the embedded
/// default (release, 2 cores, loaded machine): 1.4–2.4 s per fit, exact masks on 11 of 12 seeds
/// (SHD 1 on seed 8), exact g^min on 12 of 12 — so its masks are a finding, not a check.
pub fn world_model_config(seed: u64) -> WorldModelConfig {
    WorldModelConfig {
        steps: 1500,
        batch_size: 256,
        hidden: 16,
        gate_samples: 4,
        seed,
        ..WorldModelConfig::default()
    }
}

/// The Lasso settings of `adacred learn-masks --select stability` (best exact-g^min rate over
/// 100 seeds of the default dataset, docs/EXPERIMENTS.md).
fn lasso_params(seed: u64) -> Result<LassoValidParams> {
    Ok(SelectionRule::Stability.params(seed)?)
}

fn strings(v: &[Var]) -> Vec<String> {
    v.iter().map(Var::to_string).collect()
}

/// State shared by the stages: the input, its lagged view and what earlier stages learned.
pub(super) struct State<'a> {
    input: &'a Input,
    x: LaggedData,
    /// One Fisher-z engine (one covariance of the lagged view) for FullCI and the Lasso
    /// confirmation, or why it cannot be built on this data (those stages are then not
    /// computable).
    fisher: std::result::Result<FisherZ, adacred_causal::CausalError>,
    lasso: Option<Masks>,
    world_model: Option<Masks>,
}

impl<'a> State<'a> {
    pub fn new(input: &'a Input, x: LaggedData) -> Result<Self> {
        let fisher = FisherZ::new(&x);
        Ok(State {
            input,
            x,
            fisher,
            lasso: None,
            world_model: None,
        })
    }

    /// Runs the stage `key` (one of [`super::STAGES`]).
    pub fn run(&mut self, key: &str, out: &mut dyn Write, art: &mut Artifacts) -> Result<StageOut> {
        match key {
            "truth" => self.truth(out),
            "dataset" => self.dataset(out),
            "fullci" => self.fullci(out, art),
            "lasso" => self.lasso(out, art),
            "world_model" => self.world_model(out, art),
            "credit" => self.credit(out, art),
            "errata" => errata(out, art),
            other => Err(ExperimentsError::UnknownStage(other.to_string())),
        }
    }

    fn fisher(&self) -> Result<&FisherZ> {
        self.fisher.as_ref().map_err(|e| e.clone().into())
    }

    fn truth_masks(&self) -> Option<&'a Masks> {
        self.input.masks.as_ref()
    }

    /// The masks as matrices, g^min, the compact set, the distractors and corrected Theorem 1
    /// on the DBN unrolled over [`default_horizon`] slices.
    fn truth(&self, out: &mut dyn Write) -> Result<StageOut> {
        const CLAIM: &str = "Theorem 1 (corrected): S_t keeps exactly g^min on the true DBN";
        let Some(masks) = self.truth_masks() else {
            writeln!(
                out,
                "no masks.json next to the data: no truth; the checks that need it are skipped"
            )?;
            return Ok(StageOut {
                data: Value::Null,
                checks: vec![Check::skipped("theorem1", "truth", CLAIM)],
                findings: Vec::new(),
            });
        };
        write!(out, "{}", describe_truth(masks))?;
        let h = default_horizon(masks);
        let report = theorem1(masks, h)?;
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
        let s = sufficient_set(masks);
        let data = json!({
            "masks": masks,
            "weights": self.input.weights,
            "g_min": g_min(masks),
            "compact_set": compact_set(masks),
            "distractors": distractors(masks),
            "sufficient_set": {"latents": s.latents, "reward": s.reward},
            "theorem1": {
                "horizon": h,
                "t": report.t,
                "conditioning": strings(&report.conditioning),
                "assumption_holds": report.assumption_holds,
                "sufficiency_tests": report.sufficiency_tests,
                "sufficiency_violations": report.sufficiency_violations,
                "necessity": report.necessity,
                "holds": report.holds(),
            },
        });
        Ok(StageOut {
            data,
            checks: vec![Check::new(
                "theorem1",
                "truth",
                CLAIM,
                report.holds(),
                format!(
                    "{} violations over {} queries",
                    report.sufficiency_violations.len(),
                    report.sufficiency_tests
                ),
            )],
            findings: Vec::new(),
        })
    }

    /// The dataset summary, the stability margin and the weakest true edge.
    fn dataset(&self, out: &mut dyn Write) -> Result<StageOut> {
        let ds = &self.input.dataset;
        let summary = ds.summary();
        write!(out, "{summary}")?;
        let mut radius = None;
        let mut weakest = None;
        if let Some(w) = &self.input.weights {
            match w.augmented_system() {
                Ok(sys) => {
                    let rho = linalg::spectral_radius(&sys.a)?;
                    writeln!(out, "augmented (g, a, r) system: spectral radius {rho:.4}")?;
                    radius = Some(rho);
                }
                Err(e) => writeln!(out, "augmented (g, a, r) system: {e}")?,
            }
            let min = w
                .g_to_g
                .iter()
                .flatten()
                .chain(w.a_to_g.iter().flatten())
                .chain(&w.r_to_g)
                .chain(&w.g_to_r)
                .chain(&w.a_to_r)
                .filter(|x| **x != 0.0)
                .fold(f64::INFINITY, |a, &b| a.min(b.abs()));
            if min.is_finite() {
                weakest = Some(min);
            }
        }
        if let Some(m) = self.truth_masks() {
            match weakest {
                Some(wk) => writeln!(out, "{} true edges; weakest |weight| {wk:.3}", m.n_edges())?,
                None => writeln!(out, "{} true edges", m.n_edges())?,
            }
        }
        let x = &self.x;
        writeln!(
            out,
            "lagged view: {} transitions × {} columns ({} lagged: {} …; {} targets)",
            x.n(),
            x.p(),
            x.lagged().len(),
            x.lagged()
                .iter()
                .take(3)
                .map(|v| self.input.dataset.var_names().lagged_label(*v))
                .collect::<Vec<_>>()
                .join(", "),
            x.targets().len()
        )?;
        Ok(StageOut::data(json!({
            "d": summary.d,
            "m": summary.m,
            "action_levels": summary.action_levels,
            "n_episodes": summary.n_episodes,
            "n_rows": summary.n_rows,
            "n_transitions": summary.n_transitions,
            "latent_mean_sd": summary.latent,
            "action_mean_sd": summary.action,
            "reward_mean_sd": summary.reward,
            "mean_return": summary.mean_return,
            "spectral_radius": radius,
            "true_edges": self.truth_masks().map(Masks::n_edges),
            "weakest_weight": weakest,
            "lagged_columns": x.p(),
        })))
    }

    /// FullCI with Fisher-z (α = 0.05, Holm): the table true vs recovered, metrics, and checks
    /// on exact recovery and on g^min.
    fn fullci(&self, out: &mut dyn Write, art: &mut Artifacts) -> Result<StageOut> {
        const EXACT: &str = "FullCI recovers every mask block exactly";
        const GMIN: &str = "g^min of the recovered masks equals the true g^min";
        let x = &self.x;
        let params = FullCiParams::default();
        let rec = full_ci(self.fisher()?, x.d(), x.m(), &params)?;
        let truth = self.truth_masks();
        let m = truth.map(|t| compare_masks(t, &rec.masks)).transpose()?;
        writeln!(
            out,
            "test {} on {} transitions, alpha {}, correction {}, {} tests",
            rec.test,
            x.n(),
            params.alpha,
            params.correction,
            rec.n_tests
        )?;
        write!(
            out,
            "{}",
            render_comparison_named(truth, &rec.masks, self.input.dataset.var_names())
        )?;
        let checks = match &m {
            Some(m) => {
                writeln!(
                    out,
                    "SHD {}  precision {:.3}  recall {:.3}  F1 {:.3}",
                    m.shd, m.overall.precision, m.overall.recall, m.overall.f1
                )?;
                vec![
                    Check::new(
                        "fullci_exact",
                        "fullci",
                        EXACT,
                        m.exact,
                        format!("SHD {}, F1 {:.3}", m.shd, m.overall.f1),
                    ),
                    Check::new(
                        "fullci_g_min",
                        "fullci",
                        GMIN,
                        m.g_min_exact,
                        format!("estimated {:?}, true {:?}", m.g_min_estimated, m.g_min_true),
                    ),
                ]
            }
            None => vec![
                Check::skipped("fullci_exact", "fullci", EXACT),
                Check::skipped("fullci_g_min", "fullci", GMIN),
            ],
        };
        let data = json!({
            "test": rec.test,
            "alpha": params.alpha,
            "correction": params.correction,
            "conditioning": params.conditioning,
            "n": x.n(),
            "n_tests": rec.n_tests,
            "masks": rec.masks,
            "g_min": g_min(&rec.masks),
            "p_values": rec.p_values.blocks(),
            "adjusted_p_values": rec.adjusted.blocks(),
            "effects": rec.effects.blocks(),
            "metrics": m,
        });
        art.recovered.push(("fullci".into(), rec.masks.clone()));
        art.fullci_p_values = Some(rec.p_values.clone());
        art.fullci_alpha = params.alpha;
        Ok(StageOut {
            data,
            checks,
            findings: Vec::new(),
        })
    }

    /// Lasso with stability selection, then the Fisher-z confirmation of each selected edge
    /// given the target's other learned parents (Holm α = 0.05, `confirm_edges`): raw and
    /// confirmed masks and their metrics. The confirmed masks' exactness is a finding (the
    /// Lasso's exact *mask* rate trails FullCI, docs/EXPERIMENTS.md); the credit stage checks
    /// their g^min.
    fn lasso(&mut self, out: &mut dyn Write, art: &mut Artifacts) -> Result<StageOut> {
        const CONFIRM_ALPHA: f64 = 0.05;
        let params = lasso_params(self.input.seed)?;
        let learned = LassoLearner::new(params).learn(&self.x)?;
        let truth = self.truth_masks();
        let raw = truth
            .map(|t| compare_masks(t, &learned.masks))
            .transpose()?;
        // post-selection confirmation: each selected edge tested given the other learned parents
        let confirmed = confirm_edges(
            &learned.masks,
            self.fisher()?,
            CONFIRM_ALPHA,
            Correction::Holm,
        )?;
        let m = truth
            .map(|t| compare_masks(t, &confirmed.masks))
            .transpose()?;
        let kept = confirmed.tests.iter().filter(|t| t.kept).count();
        match &raw {
            Some(raw) => writeln!(
                out,
                "Lasso, stability selection: SHD {}, F1 {:.3}; after Fisher-z confirmation of its {} edges (Holm α = {CONFIRM_ALPHA}, {kept} kept):",
                raw.shd,
                raw.overall.f1,
                confirmed.tests.len()
            )?,
            None => writeln!(
                out,
                "Lasso, stability selection; after Fisher-z confirmation of its {} edges (Holm α = {CONFIRM_ALPHA}, {kept} kept):",
                confirmed.tests.len()
            )?,
        }
        let finding = learner_finding(
            "lasso",
            "Lasso (stability selection, confirmed)",
            m.as_ref(),
            out,
        )?;
        if m.as_ref().is_none_or(|m| !m.exact) {
            write!(
                out,
                "{}",
                render_comparison_named(truth, &confirmed.masks, self.input.dataset.var_names())
            )?;
        }
        for w in &learned.warnings {
            writeln!(out, "warning: {w}")?;
        }
        let data = json!({
            "method": learned.method,
            "selection": "stability",
            "seed": self.input.seed,
            "masks": confirmed.masks,
            "raw_lasso_masks": learned.masks,
            "confirmation": {"test": "fisher-z", "alpha": CONFIRM_ALPHA, "correction": "holm", "tests": confirmed.tests},
            "g_min": g_min(&confirmed.masks),
            "scores": learned.scores,
            "score_kind": learned.score_kind,
            "warnings": learned.warnings,
            "raw_metrics": raw,
            "metrics": m,
        });
        art.recovered
            .push(("lasso".into(), confirmed.masks.clone()));
        self.lasso = Some(confirmed.masks);
        Ok(StageOut {
            data,
            checks: Vec::new(),
            findings: vec![finding],
        })
    }

    /// The masked nonlinear world model at the reduced budget of [`world_model_config`]: its
    /// masks and metrics (a finding).
    fn world_model(&mut self, out: &mut dyn Write, art: &mut Artifacts) -> Result<StageOut> {
        let x = &self.x;
        let cfg = world_model_config(self.input.seed);
        writeln!(
            out,
            "per-target MLPs with gated inputs on {} transitions: {} steps × {} rows, {} hidden, {} gate samples, λ_mask {}",
            x.n(),
            cfg.steps,
            cfg.batch_size,
            cfg.hidden,
            cfg.gate_samples,
            cfg.lambda_mask
        )?;
        let fit = fit_masked_world_model(x, &cfg)?;
        let masks = fit.to_masks(x.d(), x.m())?;
        let truth = self.truth_masks();
        let m = truth.map(|t| compare_masks(t, &masks)).transpose()?;
        let finding = learner_finding(
            "world_model",
            "masked world model (reduced budget)",
            m.as_ref(),
            out,
        )?;
        if m.as_ref().is_none_or(|m| !m.exact) {
            write!(
                out,
                "{}",
                render_comparison_named(truth, &masks, self.input.dataset.var_names())
            )?;
        }
        let data = json!({
            "config": cfg,
            "masks": masks,
            "g_min": g_min(&masks),
            "inputs": strings(&fit.inputs),
            "targets": strings(&fit.targets),
            "gate_probabilities": fit.scores,
            "mse": fit.mse,
            "steps": fit.steps,
            "metrics": m,
        });
        art.recovered.push(("world_model".into(), masks.clone()));
        self.world_model = Some(masks);
        Ok(StageOut {
            data,
            checks: Vec::new(),
            findings: vec![finding],
        })
    }

    /// The structural credit route (g^min of the confirmed Lasso masks; of the world-model masks as a
    /// finding) and the multi-horizon direct route (`direct_credit_default`: per-horizon L1
    /// regressions of r_{t+1+k} on g_t, r_t screened by episode-clustered tests), both checks;
    /// the single return-to-go regression (γ = 0.5) is printed as a finding: its coefficients
    /// Σ_k γ^k w_grᵀ A^k shrink geometrically along long paths, so at 20k transitions it finds
    /// g^min in about half of the seeds (docs/EXPERIMENTS.md).
    fn credit(&self, out: &mut dyn Write, art: &mut Artifacts) -> Result<StageOut> {
        const STRUCTURAL: &str = "credit mask (structural route, confirmed Lasso masks) = g^min";
        const DIRECT: &str = "credit mask (direct route, multi-horizon) = g^min";
        let x = &self.x;
        let seed = self.input.seed;
        let lasso = self.lasso.as_ref().ok_or_else(|| ExperimentsError::Stage {
            stage: "credit",
            reason: "the structural route needs the Lasso masks, and the Lasso stage did not \
                     compute them (see its section)"
                .into(),
        })?;
        let analysis = CreditAnalysis::builder()
            .selection(SelectionRule::Stability)
            .gamma(0.5)
            .seed(seed)
            .build()?;
        let report = analysis.routes(x, lasso, self.truth_masks())?;
        let gm = &report.true_g_min;
        let cmp = |est: &[usize]| gm.as_ref().map(|t| SetMetrics::compare(est, t));
        let structural = report.structural.latents.clone();
        let wm_structural = self.world_model.as_ref().map(structural_credit);
        match gm {
            Some(gm) => writeln!(
                out,
                "credit, structural route: {structural:?}; true g^min {gm:?}"
            )?,
            None => writeln!(out, "credit, structural route: {structural:?}")?,
        }
        if let Some(w) = &wm_structural {
            writeln!(
                out,
                "credit, structural route on the world-model masks: {w:?}"
            )?;
        }
        let horizons = &report.direct.credit;
        let first = &report.direct.first_horizon;
        let hm = report.direct.vs_g_min;
        let pr = |m: &Option<SetMetrics>| match m {
            Some(m) => format!(" (precision {:.2}, recall {:.2})", m.precision, m.recall),
            None => String::new(),
        };
        writeln!(
            out,
            "credit, direct route ({} horizons r_(t+1+k) on g_t, r_t; joint clustered Wald, Holm α = 0.01): {:?}{}",
            horizons.per_horizon.len(),
            horizons.latents,
            pr(&hm)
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
        let pr_detail = |m: &Option<SetMetrics>| match m {
            Some(m) => format!(" precision {:.2}, recall {:.2}", m.precision, m.recall),
            None => String::new(),
        };
        let gamma = analysis.gamma();
        let direct = &report.return_to_go.credit;
        let dm = report.return_to_go.vs_g_min;
        writeln!(
            out,
            "credit, single return-to-go regression (γ = {gamma}): {:?} — finding, not a check{}{}; \
             its coefficients shrink as γ^k along paths of length k (docs/EXPERIMENTS.md)",
            direct.latents,
            match &dm {
                Some(m) if m.exact => ": = g^min",
                Some(_) => ": ≠ g^min",
                None => "",
            },
            pr(&dm)
        )?;
        let direct_scores = report.direct.scores.clone();
        art.credit = vec![
            CreditRoute {
                name: "structural (confirmed Lasso masks)".into(),
                checked: true,
                latents: structural.clone(),
                scores: None,
                score_kind: "selection".into(),
            },
            CreditRoute {
                name: "structural (world-model masks)".into(),
                checked: false,
                latents: wm_structural.clone().unwrap_or_default(),
                scores: None,
                score_kind: "selection".into(),
            },
            CreditRoute {
                name: "direct (multi-horizon)".into(),
                checked: true,
                latents: horizons.latents.clone(),
                scores: Some(direct_scores.clone()),
                score_kind: "1 − Holm-adjusted p of the joint clustered Wald test".into(),
            },
            CreditRoute {
                name: format!("return-to-go (γ = {gamma})"),
                checked: false,
                latents: direct.latents.clone(),
                scores: Some(direct.score_g.clone()),
                score_kind: "stability selection probability".into(),
            },
        ];
        let (mut checks, mut findings) = (Vec::new(), Vec::new());
        let lasso_shd = self
            .truth_masks()
            .and_then(|t| compare_masks(t, lasso).ok());
        match &gm {
            Some(gm) => {
                checks.push(Check::new(
                    "credit_structural_lasso",
                    "credit",
                    STRUCTURAL,
                    structural == *gm,
                    format!(
                        "{structural:?} vs {gm:?}; Lasso SHD {}",
                        lasso_shd.map_or(0, |m| m.shd)
                    ),
                ));
                checks.push(Check::new(
                    "credit_direct",
                    "credit",
                    DIRECT,
                    horizons.latents == *gm,
                    format!("{:?} vs {gm:?};{}", horizons.latents, pr_detail(&hm)),
                ));
            }
            None => {
                checks.push(Check::skipped(
                    "credit_structural_lasso",
                    "credit",
                    STRUCTURAL,
                ));
                checks.push(Check::skipped("credit_direct", "credit", DIRECT));
            }
        }
        if let Some(w) = &wm_structural {
            findings.push(Finding {
                id: "credit_structural_world_model".into(),
                stage: "credit",
                claim: "credit mask (structural route, world-model masks) = g^min".into(),
                holds: gm.as_ref().map(|g| w == g),
                detail: match &gm {
                    Some(g) => format!("{w:?} vs {g:?}"),
                    None => format!("{w:?}"),
                },
            });
        }
        findings.push(Finding {
            id: "credit_return_to_go".into(),
            stage: "credit",
            claim: format!("credit mask (single return-to-go regression, γ = {gamma}) = g^min"),
            holds: dm.map(|m| m.exact),
            detail: match &gm {
                Some(g) => format!("{:?} vs {g:?};{}", direct.latents, pr_detail(&dm)),
                None => format!("{:?}", direct.latents),
            },
        });
        let data = json!({
            "true_g_min": gm,
            "structural_lasso": {"latents": structural, "vs_g_min": cmp(&structural)},
            "structural_world_model": wm_structural.as_ref().map(|w| json!({"latents": w, "vs_g_min": cmp(w)})),
            "direct": {
                "method": "multi-horizon: L1 (CV min) of r_(t+1+k) on g_t, r_t per k < d, one joint episode-clustered Wald test per latent across horizons, Holm 0.01",
                "latents": horizons.latents,
                "horizons": horizons.per_horizon.len(),
                "first_horizon": first,
                "tests": horizons.tests,
                "scores": direct_scores,
                "warnings": horizons.warnings,
                "vs_g_min": hm,
            },
            "return_to_go": {
                "gamma": gamma,
                "latents": direct.latents,
                "reward": direct.reward,
                "coef_g": direct.coef_g,
                "score_g": direct.score_g,
                "lambda": direct.lambda,
                "vs_g_min": dm,
            },
        });
        Ok(StageOut {
            data,
            checks,
            findings,
        })
    }
}

/// Prints `name: SHD …, F1 …` and returns the exact-masks finding of stage `stage` (its id is
/// `<stage>_exact`).
fn learner_finding(
    stage: &'static str,
    name: &str,
    m: Option<&adacred_causal::recover::RecoveryMetrics>,
    out: &mut dyn Write,
) -> Result<Finding> {
    let (holds, detail) = match m {
        Some(m) => {
            writeln!(
                out,
                "{name}: SHD {}, F1 {:.3}; g^min {:?} ({})",
                m.shd,
                m.overall.f1,
                m.g_min_estimated,
                if m.g_min_exact {
                    "= true g^min"
                } else {
                    "≠ true g^min"
                }
            )?;
            let detail = format!(
                "SHD {}, F1 {:.3}, g^min {}",
                m.shd,
                m.overall.f1,
                if m.g_min_exact { "exact" } else { "not exact" }
            );
            (Some(m.exact), detail)
        }
        None => {
            writeln!(out, "{name}: no truth to compare with")?;
            (None, "no truth".to_string())
        }
    };
    Ok(Finding {
        id: format!("{stage}_exact"),
        stage,
        claim: format!("{name} recovers every mask block exactly"),
        holds,
        detail,
    })
}

/// One line per erratum: ✓ when its counterexample is found and every re-check passes.
fn errata(out: &mut dyn Write, art: &mut Artifacts) -> Result<StageOut> {
    use crate::errata::{self as er, Erratum};
    type Finder = fn() -> Result<Erratum>;
    let all: [(&str, Finder); 6] = [
        ("E1", er::e1),
        ("E2", er::e2),
        ("E3", er::e3),
        ("E4", er::e4),
        ("E5", er::e5),
        ("E6", er::e6),
    ];
    let mut checks = Vec::new();
    let mut data = Vec::new();
    for (id, find) in all {
        let check = match find() {
            Ok(e) => {
                // the numbers that carry the numeric errata (E3 gain support, E6 p-values)
                let mut numbers: Vec<String> =
                    ["g_min", "compact", "gain_support", "fisher_z_p", "rcit_p"]
                        .iter()
                        .filter_map(|k| e.numbers.get(*k).map(|v| (k, v)))
                        .map(|(k, v)| match v.as_f64() {
                            Some(x) if v.is_f64() => format!("{k} {x:.3e}"),
                            _ => format!("{k} {v}"),
                        })
                        .collect();
                numbers.insert(0, format!("witness {}", e.path_text));
                let c = Check::new(
                    format!("errata_{id}"),
                    "errata",
                    format!("{id} demonstrated — {}", e.title),
                    e.checked && !e.separated,
                    format!(
                        "{}; searched {}; {}",
                        er::describe(&e.masks),
                        e.searched,
                        numbers.join(", ")
                    ),
                );
                data.push(e.to_json());
                if id == "E1" {
                    art.e1 = Some(e);
                }
                c
            }
            Err(err) => {
                data.push(json!({"id": id, "error": err.chain()}));
                Check::new(
                    format!("errata_{id}"),
                    "errata",
                    format!("{id} demonstrated"),
                    false,
                    err.chain(),
                )
            }
        };
        writeln!(out, "{}", check.line())?;
        checks.push(check);
    }
    Ok(StageOut {
        data: Value::Array(data),
        checks,
        findings: Vec::new(),
    })
}
