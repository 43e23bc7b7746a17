//! `adacred.truth`, `adacred.dsep`, `adacred.errata`: the theory computed from masks, as
//! `adacred truth`, `adacred dsep` and `adacred errata --json` compute it
//! (`src/cli/truth.rs`, `src/cli/dsep.rs`, `src/cli/errata.rs`).

use adacred_causal::{
    ActionConditioning, CausalError, Form, Masks, THEOREM1_MAX_WORK, THEOREM1_VISITS_PER_SECOND,
    Theorem1Config, Theorem1Report, Unrolled, Var, compact_set, default_horizon, distractors,
    g_min, parse_var_list, sufficient_set, theorem1_with, theorem1_work,
};
use anyhow::Context;
use pyo3::prelude::*;
use serde_json::{Value, json};

use crate::convert::{from_json, masks_arg, var_text};
use crate::errors::{detached, guarded};

fn vars(v: &[Var]) -> Vec<String> {
    v.iter().map(Var::to_string).collect()
}

/// One Theorem 1 report as a dict (variables as `g3@4` strings).
fn report_json(r: &Theorem1Report) -> Value {
    json!({
        "form": match r.form { Form::Corrected => "corrected", Form::Paper => "paper" },
        "intervened": r.intervened,
        "holds": r.holds(),
        "sufficiency_holds": r.sufficiency_holds(),
        "necessity_holds": r.necessity_holds(),
        "assumption_holds": r.assumption_holds,
        "horizon": r.horizon,
        "t": r.t,
        "conditioning": vars(&r.conditioning),
        "policy_reads": r.policy_reads,
        "sufficiency_tests": r.sufficiency_tests,
        "sufficiency_violations": r.sufficiency_violations.iter().map(|v| json!({
            "latent": v.latent,
            "k": v.k,
            "with_actions": v.actions == ActionConditioning::All,
            "x": v.x.to_string(),
            "y": v.y.to_string(),
            "given": vars(&v.given),
            "witness": vars(&v.witness),
            "witness_text": v.witness_text,
        })).collect::<Vec<_>>(),
        "necessity": r.necessity.iter().map(|c| json!({
            "latent": c.latent,
            "given": vars(&c.given),
            "k": c.k,
            "witness": c.witness.as_deref().map(vars),
            "witness_text": c.witness_text,
        })).collect::<Vec<_>>(),
        "text": r.to_string(),
    })
}

/// The truth computed from masks, as `adacred truth --masks FILE` prints it.
fn truth_json(masks: &Masks, horizon: Option<usize>, force: bool) -> anyhow::Result<Value> {
    let h = horizon.unwrap_or_else(|| default_horizon(masks));
    let mut cfgs = vec![
        ("corrected", Theorem1Config::new(h)),
        ("paper", Theorem1Config::new(h).paper_form()),
    ];
    if masks.has_policy() {
        cfgs.push(("do", Theorem1Config::new(h).intervened()));
    }
    let work: u64 = cfgs
        .iter()
        .map(|(_, c)| theorem1_work(masks, c))
        .fold(0, u64::saturating_add);
    if work > THEOREM1_MAX_WORK && !force {
        return Err(CausalError::TooExpensive {
            what: format!(
                "the {} Theorem 1 checks on d = {} latents over horizon {h} (up to ≈ {} s)",
                cfgs.len(),
                masks.d(),
                work / THEOREM1_VISITS_PER_SECOND
            ),
            estimate: work,
            limit: THEOREM1_MAX_WORK,
            hint: "pass a smaller horizon= (the check needs at least twice the longest path \
                   to r), or force=True to run it anyway",
        }
        .into());
    }
    let mut theorem1 = serde_json::Map::new();
    for (name, cfg) in cfgs {
        let report = theorem1_with(masks, &cfg)?;
        theorem1.insert(name.to_string(), report_json(&report));
    }
    let s = sufficient_set(masks);
    Ok(json!({
        "d": masks.d(),
        "m": masks.m(),
        "horizon": h,
        "g_min": g_min(masks),
        "compact": compact_set(masks),
        "distractors": distractors(masks),
        "s_t": {"latents": s.latents, "reward": s.reward},
        "theorem1": theorem1,
    }))
}

/// The theory of a latent MDP from its masks, as `adacred truth` computes it.
///
/// `masks`: a dict in the masks.json schema (lists or numpy arrays), a masks.json path, or a
/// Dataset (its true masks). `horizon`: slices of the unrolled DBN (default 4(d + 1); the check
/// runs at t = H // 2). `force`: run Theorem 1 checks whose estimated work is over the limit.
///
/// Returns a dict: `g_min` (latents with a directed path to r), `compact` (the paper's compact
/// set), `distractors`, `s_t` ({"latents", "reward"}: S_t of corrected Theorem 1), `horizon`,
/// and `theorem1` with one report per form — `corrected` (conditioning on S_t), `paper`
/// (g^min_t only, as printed) and, with a behavior policy, `do` (the mutilated graph) — each
/// with `holds`, `sufficiency_holds`, `necessity_holds`, `assumption_holds`, `conditioning`,
/// `sufficiency_violations` (with witness paths), `necessity` and the CLI's `text`.
#[pyfunction]
#[pyo3(signature = (masks, horizon = None, force = false))]
pub fn truth<'py>(
    py: Python<'py>,
    masks: &Bound<'py, PyAny>,
    horizon: Option<usize>,
    force: bool,
) -> PyResult<Bound<'py, PyAny>> {
    guarded(|| {
        let masks = masks_arg(masks, "masks")?;
        let v = detached(py, move || truth_json(&masks, horizon, force))?;
        from_json(py, &v)
    })
}

/// d-separation on the DBN unrolled from masks over slices 0..=horizon, as `adacred dsep`.
///
/// `x`, `y`, `given`: variables with ABSOLUTE times, as a str (`"g1@4"`, comma lists allowed)
/// or a sequence of str (`["g0@4", "r@4"]`). `do_actions=True` queries the mutilated graph
/// do(a) (policy edges removed).
///
/// Returns `(separated, path)`: `path` is None when separated, else an active path from X to
/// Y given Z, node by node (`["g1@4", "g0@3", "r@4", "g0@5", "r@6"]`).
#[pyfunction]
#[pyo3(signature = (masks, horizon, x, y, given = None, do_actions = false))]
pub fn dsep(
    py: Python<'_>,
    masks: &Bound<'_, PyAny>,
    horizon: usize,
    x: &Bound<'_, PyAny>,
    y: &Bound<'_, PyAny>,
    given: Option<&Bound<'_, PyAny>>,
    do_actions: bool,
) -> PyResult<(bool, Option<Vec<String>>)> {
    guarded(|| {
        let masks = masks_arg(masks, "masks")?;
        let (x, y) = (var_text(x, "x")?, var_text(y, "y")?);
        let z = match given {
            Some(g) => var_text(g, "given")?,
            None => String::new(),
        };
        detached(py, move || {
            let g = if do_actions {
                Unrolled::intervened(&masks, horizon)?
            } else {
                Unrolled::new(&masks, horizon)?
            };
            let x = parse_var_list(&x).context("x")?;
            let y = parse_var_list(&y).context("y")?;
            let z = parse_var_list(&z).context("given")?;
            let r = g.d_separated(&x, &y, &z)?;
            Ok((r.separated, r.witness.as_deref().map(vars)))
        })
    })
}

/// The live errata catalogue, as `adacred errata --json`: one dict per erratum (E1–E6) of the
/// paper's theory, each with its minimal counterexample searched and re-checked at call time
/// (id, title, masks, the query and its witness path, …).
#[pyfunction]
pub fn errata(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    guarded(|| {
        let v = detached(py, || {
            let errata = adacred_experiments::errata::catalogue()?;
            Ok(adacred_experiments::errata::to_json(&errata))
        })?;
        from_json(py, &v)
    })
}
