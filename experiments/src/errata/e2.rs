//! E2: a behavior policy reading a non-minimal latent; repaired under do(a).

use adacred_causal::graph::Unrolled;
use adacred_causal::structures::SlotKinds;
use adacred_causal::{default_horizon, theorem1, theorem1_do};
use serde_json::json;

use super::search::search;
use super::{Erratum, recheck};
use crate::error::{ExperimentsError, Result};

const E2_PAPER: &str = "§3.1 Theorem 1 and App. B.1 (Markov condition \"P(g_{t+k} | g_t, a_t) = …\"; the d-separation claim for g_{i,t} ∉ g^min): the behavior policy is not modelled, so latents outside g^min are claimed independent of future reward whatever generated the actions.";
const E2_CORRECTED: &str = "Theorem 1 holds for exogenous actions, under do(a), or for a behavior policy that reads only S_t. A policy reading a non-minimal latent makes it observationally dependent on future reward (a directed path through the action, or a collider a_{t+s} opened by conditioning on actions).";
const E2_PROPERTY: &str = "proofs-tests/tests/e2_behavior_policy.rs::a_policy_reading_a_non_minimal_latent_breaks_sufficiency_and_do_a_repairs_it";

/// E2: a behavior policy that reads a non-minimal latent breaks observational sufficiency;
/// the same query is d-separated under do(a).
///
/// # Errors
/// If the search finds nothing or a re-check fails.
pub fn e2() -> Result<Erratum> {
    let kinds = SlotKinds {
        r_to_g: true,
        a_to_g: true,
        a_to_r: true,
        policy: true,
    };
    let (masks, (rep, dor), searched) = search("E2", &[(1, 1), (2, 1)], kinds, true, |ms| {
        let h = default_horizon(ms);
        let rep = theorem1(ms, h)?;
        if rep.sufficiency_holds() {
            return Ok(None);
        }
        let dor = theorem1_do(ms, h)?;
        Ok(dor.holds().then_some((rep, dor)))
    })?;
    let v = rep.sufficiency_violations[0].clone();
    let h = rep.horizon;
    Unrolled::new(&masks, h)?
        .check_active_path(&v.witness, &v.given)
        .map_err(|source| ExperimentsError::WitnessNotActive { id: "E2", source })?;
    let do_sep = Unrolled::intervened(&masks, h)?
        .d_separated(&[v.x], &[v.y], &v.given)?
        .separated;
    if !do_sep || !dor.holds() {
        return Err(recheck("E2", "do(a) does not repair the counterexample"));
    }
    let reads: Vec<String> = rep.policy_reads.iter().map(|j| format!("g{j}")).collect();
    let mut numbers = serde_json::Map::new();
    numbers.insert("policy_reads".into(), json!(reads));
    numbers.insert("g_min".into(), json!(rep.g_min));
    numbers.insert("do_separated".into(), json!(do_sep));
    Ok(Erratum {
        id: "E2",
        title: "behavior policy reading a non-minimal latent",
        paper: E2_PAPER,
        corrected: E2_CORRECTED,
        property: E2_PROPERTY,
        explanation: format!(
            "the policy edge {} → {} opens a path from a latent outside g^min (= {}) to future \
             reward; in the mutilated graph do(a) the action has no parents and the same query is \
             d-separated",
            v.witness[0],
            v.witness[1],
            crate::verify::latent_set(&rep.g_min)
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
