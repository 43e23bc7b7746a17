//! E3: the optimal LQR policy reads a strict subset of g^min (the LQ helpers live in
//! [`adacred_synthetic::lq`]).

use adacred_causal::graph::Unrolled;
use adacred_causal::structures::SlotKinds;
use adacred_causal::{Var, default_horizon, g_min, sufficient_set};
use adacred_synthetic::lq::{E3_DISCOUNT, autonomous, e3_model, gain_support};
use serde_json::json;

use super::search::search;
use super::{Erratum, recheck};
use crate::error::Result;

const E3_PAPER: &str = "§3.1 Theorem 1 (\"only these latent state components are necessary to maximize the expected future rewards\") and App. B.1 \"Minimality and Sufficiency\" (g^min \"guarantees that the agent can make optimal decisions\").";
const E3_CORRECTED: &str = "g^min is minimal for predicting future reward, not for acting: on linear-quadratic models without r→g edges the optimal (LQR) gain reads only g^min latents (column support ⊆ g^min), and can read a strict subset — e.g. an autonomous reward latent whose additive cost no action can change.";
const E3_PROPERTY: &str = "proofs-tests/tests/e3_lqr_support.rs::lqr_gain_reads_only_g_min";

/// E3: the optimal LQR policy reads a strict subset of g^min; the first structure (with a
/// nonzero gain) where an autonomous reward latent is left unread.
///
/// # Errors
/// If the search finds nothing or a re-check fails.
pub fn e3() -> Result<Erratum> {
    let kinds = SlotKinds {
        a_to_g: true,
        ..SlotKinds::NONE
    };
    let (masks, (k, unread), searched) =
        search("E3", &[(1, 1), (2, 1), (3, 1)], kinds, true, |ms0| {
            let mut ms = ms0.clone();
            ms.set_a_to_r(0, true)?; // R = I: every action is costed
            let k = e3_model(&ms)?.gain(E3_DISCOUNT)?;
            let support = gain_support(&k);
            if support.is_empty() {
                return Ok(None);
            }
            let auto = autonomous(&ms);
            let gm = g_min(&ms);
            let unread: Vec<usize> = gm
                .iter()
                .copied()
                .filter(|i| !support.contains(i))
                .collect();
            Ok(unread.iter().find(|&&i| auto[i]).map(|&i| (k.clone(), i)))
        })?;
    let mut masks = masks;
    masks.set_a_to_r(0, true)?;
    // re-check: recompute, and check the inclusion support ⊆ g^min on this model
    let k2 = e3_model(&masks)?.gain(E3_DISCOUNT)?;
    let support = gain_support(&k2);
    let gm = g_min(&masks);
    if k2 != k || !support.iter().all(|j| gm.contains(j)) || support.contains(&unread) {
        return Err(recheck("E3", "re-check failed"));
    }
    // the unread latent is needed to *predict* reward: its direct edge to r is active given
    // the rest of S_t
    let h = default_horizon(&masks);
    let t = (h / 2) as i64;
    let u = Unrolled::new(&masks, h)?;
    let ss = sufficient_set(&masks);
    let given: Vec<Var> = ss
        .latents
        .iter()
        .filter(|&&i| i != unread)
        .map(|&i| Var::g(i, t))
        .collect();
    let (x, y) = (Var::g(unread, t), Var::r(t + 1));
    let res = u.d_separated(&[x], &[y], &given)?;
    let path = res
        .witness
        .ok_or_else(|| recheck("E3", "the unread latent does not predict reward"))?;
    u.check_active_path(&path, &given)?;
    let mut numbers = serde_json::Map::new();
    let rows: Vec<Vec<f64>> = (0..k2.nrows())
        .map(|i| k2.row(i).iter().copied().collect())
        .collect();
    numbers.insert("gain".into(), json!(rows));
    numbers.insert("gain_support".into(), json!(support));
    numbers.insert("g_min".into(), json!(gm));
    numbers.insert("unread_latent".into(), json!(unread));
    numbers.insert("discount".into(), json!(E3_DISCOUNT));
    Ok(Erratum {
        id: "E3",
        title: "minimal for reward prediction ≠ read by the optimal policy",
        paper: E3_PAPER,
        corrected: E3_CORRECTED,
        property: E3_PROPERTY,
        explanation: format!(
            "g{unread} ∈ g^min predicts r (the path above is active given the rest of S_t), but it is \
             autonomous (its g→g component has no action input) and its cost is additive, so the LQR gain a = −K g has a zero \
             column for it (model: self-loops 0.5, other g→g 0.4, a→g 1, Q = diag(c_gr), R = I, \
             γ = {E3_DISCOUNT})"
        ),
        horizon: h,
        x: vec![x],
        y: vec![y],
        given,
        separated: false,
        path_text: u.format_path(&path),
        path,
        searched,
        checked: true,
        numbers,
        masks,
    })
}
