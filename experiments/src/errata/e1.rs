//! E1: reward feedback — the paper's form of Theorem 1 (g^min_t alone) fails.

use adacred_causal::graph::Unrolled;
use adacred_causal::structures::SlotKinds;
use adacred_causal::{Var, default_horizon, paper_form_theorem1, theorem1};
use serde_json::json;

use super::search::search;
use super::{Erratum, recheck, strings};
use crate::error::{ExperimentsError, Result};

const E1_PAPER: &str = "§3.1 Theorem 1 and App. B.1 (display \"g_{i,t} ⟂ r_{t+k} | g^min_t, R_{t+1} for all k > 0\"): every latent outside g^min is independent of future reward given g^min_t.";
const E1_CORRECTED: &str = "Condition on S_t = g^min_t ∪ {r_t if some r→g edge enters g^min}: then g_{j,t} ⟂_d r_{t+k} | S_t for all j ∉ g^min, k ≥ 1. The paper's g^min_t alone fails exactly when some non-minimal g_{j,t} is d-connected to r_t given g^min_t.";
const E1_PROPERTY: &str = "proofs-tests/tests/e1_reward_feedback.rs::lemma_paper_form_fails_iff_a_non_minimal_latent_reaches_r_t";

/// E1: the paper's form of Theorem 1 (conditioning on g^min_t only) fails under reward
/// feedback into g^min; the first such structure and its witness.
///
/// # Errors
/// If the search finds nothing or a re-check fails (both would be bugs).
pub fn e1() -> Result<Erratum> {
    let kinds = SlotKinds {
        r_to_g: true,
        ..SlotKinds::NONE
    };
    let (masks, rep, searched) = search("E1", &[(1, 0), (2, 0), (3, 0)], kinds, true, |ms| {
        let rep = paper_form_theorem1(ms, default_horizon(ms))?;
        Ok((!rep.sufficiency_holds()).then_some(rep))
    })?;
    let v = rep
        .sufficiency_violations
        .first()
        .ok_or_else(|| recheck("E1", "no violation"))?
        .clone();
    let h = rep.horizon;
    let u = Unrolled::new(&masks, h)?;
    u.check_active_path(&v.witness, &v.given)
        .map_err(|source| ExperimentsError::WitnessNotActive { id: "E1", source })?;
    let t = rep.t as i64;
    let mut fixed = v.given.clone();
    fixed.push(Var::r(t));
    let fixed_sep = u.d_separated(&[v.x], &[v.y], &fixed)?.separated;
    let corrected = theorem1(&masks, h)?;
    if !fixed_sep || !corrected.holds() {
        return Err(recheck(
            "E1",
            "the corrected conditioning set does not repair the counterexample",
        ));
    }
    let mut numbers = serde_json::Map::new();
    numbers.insert("corrected_given".into(), json!(strings(&fixed)));
    numbers.insert("corrected_separated".into(), json!(fixed_sep));
    numbers.insert("t".into(), json!(rep.t));
    numbers.insert("k".into(), json!(v.k));
    Ok(Erratum {
        id: "E1",
        title: "reward feedback: g^min_t alone does not screen off future reward",
        paper: E1_PAPER,
        corrected: E1_CORRECTED,
        property: E1_PROPERTY,
        explanation: format!(
            "the path runs through r_{t} as a non-collider (r_t → g_l,t+1 with c_rg[l] = 1, l ∈ g^min); \
             g^min_t does not contain r_t, so it stays open; adding r@{t} (S_t) blocks it"
        ),
        horizon: h,
        x: vec![v.x],
        y: vec![v.y],
        given: v.given,
        separated: false,
        path_text: v.witness_text,
        path: v.witness,
        searched,
        checked: true,
        numbers,
        masks,
    })
}
