//! E4: the paper's Theorem 2 conditioning sets (r_{t-1} omitted) add a spurious edge.

use adacred_causal::recover::{Conditioning, FullCiParams, full_ci};
use adacred_causal::structures::SlotKinds;
use adacred_causal::{Correction, DsepOracle, Var};
use serde_json::json;

use super::search::search;
use super::{Erratum, recheck, strings};
use crate::error::{ExperimentsError, Result};

const E4_PAPER: &str = "App. B.2, identifiability of C^{g→g}: \"c^{g→g}_{i,j} = 1 ⟺ g_{i,t} ⟂̸ g_{j,t-1} | g_{\\{i},t-1}, a_{t-1}\" (and C^{a→g}, C^{g→r}, C^{a→r} likewise): the set contains the tested g_{j,t-1}, writes a_t for a_{t-1}, treats c^{a→g} as a d-vector, and omits r_{t-1}.";
const E4_CORRECTED: &str = "FullCI: X → Y iff Y ⟂̸ X | L_{t-1} \\ {X} with L_{t-1} = (g_{t-1}, a_{t-1}, r_{t-1}). With the paper's sets (typos fixed, r_{t-1} omitted) spurious edges into g_i appear only when c_rg[i] = 1, through g_{j,t-2} → r_{t-1} → g_{i,t}.";
const E4_PROPERTY: &str =
    "proofs-tests/tests/e4_paper_sets.rs::spurious_edges_enter_only_latents_with_reward_feedback";

/// E4: the paper's Theorem 2 conditioning sets (r_{t-1} omitted) add a spurious edge; the first
/// structure where FullCI with the d-separation oracle and those sets is not exact.
///
/// # Errors
/// If the search finds nothing or a re-check fails.
pub fn e4() -> Result<Erratum> {
    let kinds = SlotKinds {
        r_to_g: true,
        ..SlotKinds::NONE
    };
    let params = FullCiParams {
        conditioning: Conditioning::PaperForm,
        correction: Correction::None,
        ..Default::default()
    };
    let (masks, (oracle, i, j), searched) =
        search("E4", &[(1, 0), (2, 0), (3, 0)], kinds, true, |ms| {
            let oracle = DsepOracle::new(ms)?;
            let rec = full_ci(&oracle, ms.d(), ms.m(), &params)?;
            for i in 0..ms.d() {
                for j in 0..ms.d() {
                    if rec.masks.g_to_g(i, j) && !ms.g_to_g(i, j) {
                        return Ok(Some((oracle, i, j)));
                    }
                }
            }
            Ok(None)
        })?;
    let d = masks.d();
    let (xl, yl) = (Var::g(j, -1), Var::g(i, 0));
    let given_l: Vec<Var> = (0..d).filter(|&l| l != j).map(|l| Var::g(l, -1)).collect();
    let res = oracle.query(&[xl], &[yl], &given_l)?;
    let path_l = res
        .witness
        .ok_or_else(|| recheck("E4", "the spurious edge has no witness"))?;
    let off = oracle.offset();
    let abs = |v: &[Var]| -> Vec<Var> { v.iter().map(|x| x.shifted(off)).collect() };
    let (path, given) = (abs(&path_l), abs(&given_l));
    let u = oracle.graph();
    u.check_active_path(&path, &given)
        .map_err(|source| ExperimentsError::WitnessNotActive { id: "E4", source })?;
    let mut full = given.clone();
    full.push(Var::r(off - 1));
    let full_sep = u
        .d_separated(&[xl.shifted(off)], &[yl.shifted(off)], &full)?
        .separated;
    if !full_sep {
        return Err(recheck(
            "E4",
            "the corrected FullCI set does not remove the spurious edge",
        ));
    }
    let mut numbers = serde_json::Map::new();
    numbers.insert("spurious_edge".into(), json!(format!("g{j}→g{i}")));
    numbers.insert("corrected_given".into(), json!(strings(&full)));
    numbers.insert("corrected_separated".into(), json!(full_sep));
    numbers.insert("lagged_path".into(), json!(strings(&path_l)));
    Ok(Erratum {
        id: "E4",
        title: "Theorem 2 conditioning sets as printed (r_{t-1} omitted)",
        paper: E4_PAPER,
        corrected: E4_CORRECTED,
        property: E4_PROPERTY,
        explanation: format!(
            "c_rg[{i}] = 1 and r_{{t-1}} is not conditioned on, so g{j}@t-1 reaches g{i}@t through \
             its own past and r_{{t-1}}: the paper's test reports g{j} → g{i}, which is not an edge; \
             adding r@{} (the FullCI set) separates them",
            off - 1
        ),
        horizon: u.horizon(),
        x: vec![xl.shifted(off)],
        y: vec![yl.shifted(off)],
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
