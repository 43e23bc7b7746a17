//! E5: the compact set strictly contains g^min.

use adacred_causal::graph::Unrolled;
use adacred_causal::structures::SlotKinds;
use adacred_causal::{Var, compact_set, default_horizon, g_min, g_min_mask, sufficient_set};
use serde_json::json;

use super::search::search;
use super::{Erratum, recheck, strings};
use crate::error::Result;

const E5_PAPER: &str = "§3.1 \"Causal Graph Pruning\", compact state representation g^c_t: g_{i,t} is compact if c^{g→o} = 1 or c^{g→r} = 1 or c^{g→g_j} = 1 for some j ≠ i (\"the core of the latent state space that is essential for policy learning and prediction of future rewards\").";
const E5_CORRECTED: &str = "g^min ⊆ compact set always (observation edges aside); the inclusion is strict in general: a latent that feeds only a non-reward latent is compact but d-separated from all future reward given S_t.";
const E5_PROPERTY: &str = "proofs-tests/tests/e5_compact.rs::g_min_is_inside_the_compact_set";

/// E5: compact ≠ minimal; the first structure (without observation edges, with a reward parent)
/// whose compact set strictly contains g^min.
///
/// # Errors
/// If the search finds nothing or a re-check fails.
pub fn e5() -> Result<Erratum> {
    let kinds = SlotKinds::NONE;
    let (masks, j, searched) = search("E5", &[(1, 0), (2, 0), (3, 0)], kinds, false, |ms| {
        if !(0..ms.d()).any(|i| ms.g_to_r(i)) {
            return Ok(None);
        }
        let gm = g_min_mask(ms);
        Ok(compact_set(ms).into_iter().find(|&j| !gm[j]))
    })?;
    let d = masks.d();
    let i = (0..d)
        .find(|&i| i != j && masks.g_to_g(i, j))
        .ok_or_else(|| recheck("E5", "compact latent without a child"))?;
    let h = default_horizon(&masks);
    let t = (h / 2) as i64;
    let u = Unrolled::new(&masks, h)?;
    let (x, y) = (Var::g(j, t), Var::g(i, t + 1));
    let path = u
        .d_separated(&[x], &[y], &[])?
        .witness
        .ok_or_else(|| recheck("E5", "no edge"))?;
    u.check_active_path(&path, &[])?;
    // the compact latent is irrelevant for reward: ⟂ every future reward given S_t
    let ss = sufficient_set(&masks);
    let mut s_t: Vec<Var> = ss.latents.iter().map(|&l| Var::g(l, t)).collect();
    if ss.reward {
        s_t.push(Var::r(t));
    }
    let future: Vec<Var> = (t + 1..=h as i64).map(Var::r).collect();
    let reward_sep = u.d_separated(&[x], &future, &s_t)?.separated;
    if !reward_sep {
        return Err(recheck(
            "E5",
            "the compact latent is not separated from future reward",
        ));
    }
    let mut numbers = serde_json::Map::new();
    numbers.insert("g_min".into(), json!(g_min(&masks)));
    numbers.insert("compact".into(), json!(compact_set(&masks)));
    numbers.insert("reward_query_given".into(), json!(strings(&s_t)));
    numbers.insert("reward_separated".into(), json!(reward_sep));
    Ok(Erratum {
        id: "E5",
        title: "compact set ≠ minimal set",
        paper: E5_PAPER,
        corrected: E5_CORRECTED,
        property: E5_PROPERTY,
        explanation: format!(
            "g{j} is compact because of the edge g{j} → g{i} (the witness), yet g{j}@{t} is \
             d-separated from every r@{}..r@{h} given S_t, so it is not needed for reward",
            t + 1
        ),
        horizon: h,
        x: vec![x],
        y: vec![y],
        given: vec![],
        separated: false,
        path_text: u.format_path(&path),
        path,
        searched,
        checked: true,
        numbers,
        masks,
    })
}
