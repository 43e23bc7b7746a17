//! The live errata catalogue (DESIGN §4, E1–E6): for each erratum of the AdaCred paper, a
//! minimal counterexample **found by search over small structures and checked at run time**,
//! with the paper's statement, the corrected statement and the property test that checks it.
//!
//! Every search enumerates structures in a fixed order — d = 1, 2, … latents; within one d,
//! by number of edges, then by the edge pattern read as a binary number (slot order:
//! g→r, r→g, g→g by parent then child, a→g, a→r, policy) — and returns the first structure that shows the
//! erratum. The witness is then re-checked by an independent route (an active path checked
//! against Pearl's definition by [`adacred_causal::check_active_path`], the corrected query
//! answered by d-separation, the gain recomputed, the p-values recomputed).
//!
//! | id | witness | found on |
//! |----|---------|----------|
//! | E1 | open path g_{j,t} … r_{t+k} given g^min_t | masks, m = 0 |
//! | E2 | open path through an action, closed under do(a) | masks, m = 1, policy |
//! | E3 | numeric: LQR gain columns vs g^min | linear-quadratic model, m = 1 |
//! | E4 | open path given the paper's Theorem 2 set (no r_{t-1}) | masks, m = 0 |
//! | E5 | the edge that makes a non-minimal latent compact | masks, m = 0, no observation edges |
//! | E6 | numeric: Fisher-z vs RCIT p-values on g_1 = g_0² + ε | samples of a 2-latent model |
//!
//! Queries and paths use absolute times of the DBN unrolled over slices 0..=`horizon`
//! ([`adacred_causal::Unrolled::new`]), so `adacred dsep` can re-check them.

use std::fmt;

use adacred_causal::graph::Unrolled;
use adacred_causal::recover::{Conditioning, FullCiParams, full_ci};
use adacred_causal::{
    CiTest, Correction, DsepOracle, FisherZ, LaggedData, Masks, Rcit, RcitParams, Var, compact_set,
    default_horizon, g_min, g_min_mask, paper_form_theorem1, sufficient_set, theorem1, theorem1_do,
};
use anyhow::{Context, Result, anyhow, bail};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde_json::{Value, json};

/// One erratum with its live counterexample.
#[derive(Debug, Clone, PartialEq)]
pub struct Erratum {
    /// `E1` … `E6`.
    pub id: &'static str,
    /// Short title.
    pub title: &'static str,
    /// The paper's statement, with section / equation.
    pub paper: &'static str,
    /// The corrected statement (DESIGN §4).
    pub corrected: &'static str,
    /// The property test that checks it (`file::test`).
    pub property: &'static str,
    /// The structure the counterexample was found on.
    pub masks: Masks,
    /// The unrolled graph the query lives in (slices 0..=horizon).
    pub horizon: usize,
    /// Query X.
    pub x: Vec<Var>,
    /// Query Y.
    pub y: Vec<Var>,
    /// Query Z (the conditioning set).
    pub given: Vec<Var>,
    /// Whether X ⟂_d Y | Z in the unrolled graph (false for every active-path witness).
    pub separated: bool,
    /// The witness path, node by node: an active path from X to Y given Z.
    pub path: Vec<Var>,
    /// The path with edge directions (`g1@6 ← g0@5 → r@6`).
    pub path_text: String,
    /// What the witness shows, in one or two sentences.
    pub explanation: String,
    /// Number of structures (or sample sizes, E6) examined before the first hit.
    pub searched: usize,
    /// Every re-check passed (the catalogue is built only if so; kept for the JSON).
    pub checked: bool,
    /// Extra numbers of the witness (gain, p-values, the corrected query, …), by name.
    pub numbers: serde_json::Map<String, Value>,
}

fn strings(v: &[Var]) -> Vec<String> {
    v.iter().map(Var::to_string).collect()
}

fn set_text(v: &[Var]) -> String {
    format!("{{{}}}", strings(v).join(", "))
}

impl Erratum {
    /// The JSON object: `id`, `masks` (masks.json schema), `x`, `y`, `given`, `path` as lists of
    /// variables in the dsep notation (`g0@2`, `r@3`), and every other field.
    pub fn to_json(&self) -> Value {
        let mut o = json!({
            "id": self.id,
            "title": self.title,
            "paper": self.paper,
            "corrected": self.corrected,
            "property": self.property,
            "masks": self.masks,
            "horizon": self.horizon,
            "x": strings(&self.x),
            "y": strings(&self.y),
            "given": strings(&self.given),
            "separated": self.separated,
            "path": strings(&self.path),
            "path_text": self.path_text,
            "explanation": self.explanation,
            "searched": self.searched,
            "checked": self.checked,
        });
        if let Value::Object(m) = &mut o {
            for (k, v) in &self.numbers {
                m.insert(k.clone(), v.clone());
            }
        }
        o
    }
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) if n.is_f64() => format!("{x:.4e}"),
            _ => n.to_string(),
        },
        Value::String(s) => s.clone(),
        Value::Array(a) => format!(
            "[{}]",
            a.iter().map(value_text).collect::<Vec<_>>().join(", ")
        ),
        other => other.to_string(),
    }
}

impl fmt::Display for Erratum {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{} — {}", self.id, self.title)?;
        writeln!(f, "  paper:     {}", self.paper)?;
        writeln!(f, "  corrected: {}", self.corrected)?;
        writeln!(f, "  property:  {}", self.property)?;
        writeln!(
            f,
            "  found on:  {} (search examined {}; re-checked: {})",
            crate::errata::describe(&self.masks),
            self.searched,
            if self.checked { "yes" } else { "NO" }
        )?;
        writeln!(
            f,
            "  query:     {} {} {} | {}   (slices 0..={})",
            set_text(&self.x),
            if self.separated { "⟂" } else { "not ⟂" },
            set_text(&self.y),
            set_text(&self.given),
            self.horizon
        )?;
        writeln!(f, "  witness:   {}", self.path_text)?;
        for (k, v) in &self.numbers {
            writeln!(f, "  {k}: {}", value_text(v))?;
        }
        writeln!(f, "  why:       {}", self.explanation)
    }
}

/// One line per structure: `d=2 m=0: g0→g1, g0→r, r→g0 | policy g1→a0`.
pub fn describe(m: &Masks) -> String {
    let (d, mm) = (m.d(), m.m());
    let mut e = Vec::new();
    for i in 0..d {
        for j in 0..d {
            if m.g_to_g(i, j) {
                e.push(format!("g{j}→g{i}"));
            }
        }
        for k in 0..mm {
            if m.a_to_g(i, k) {
                e.push(format!("a{k}→g{i}"));
            }
        }
    }
    e.extend((0..d).filter(|&i| m.g_to_r(i)).map(|i| format!("g{i}→r")));
    e.extend((0..mm).filter(|&k| m.a_to_r(k)).map(|k| format!("a{k}→r")));
    e.extend((0..d).filter(|&i| m.r_to_g(i)).map(|i| format!("r→g{i}")));
    let mut s = format!("d={d} m={mm}: {}", e.join(", "));
    if m.has_policy() {
        let p: Vec<String> = (0..mm)
            .flat_map(|k| (0..d).filter(move |&j| m.policy(k, j)).map(move |j| (j, k)))
            .map(|(j, k)| format!("g{j}→a{k}"))
            .collect();
        s.push_str(&format!(" | policy {}", p.join(", ")));
    }
    s
}

/// An edge slot of the search (one bit of the enumerated pattern).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Gr(usize),
    Rg(usize),
    Gg(usize, usize),
    Ag(usize, usize),
    Ar(usize),
    Pol(usize, usize),
}

/// Which slot kinds a search enumerates.
#[derive(Debug, Clone, Copy)]
struct Kinds {
    rg: bool,
    ag: bool,
    ar: bool,
    policy: bool,
}

fn slots(d: usize, m: usize, k: Kinds) -> Vec<Slot> {
    let mut s: Vec<Slot> = (0..d).map(Slot::Gr).collect();
    if k.rg {
        s.extend((0..d).map(Slot::Rg));
    }
    for j in 0..d {
        s.extend((0..d).map(|i| Slot::Gg(i, j)));
    }
    if k.ag {
        for i in 0..d {
            s.extend((0..m).map(|a| Slot::Ag(i, a)));
        }
    }
    if k.ar {
        s.extend((0..m).map(Slot::Ar));
    }
    if k.policy {
        for a in 0..m {
            s.extend((0..d).map(|j| Slot::Pol(a, j)));
        }
    }
    s
}

fn build(d: usize, m: usize, slots: &[Slot], bits: u64, observed: bool) -> Result<Masks> {
    let mut ms = Masks::empty(d, m)?;
    for i in 0..d {
        ms.set_g_to_o(i, observed)?;
    }
    for (b, s) in slots.iter().enumerate() {
        if bits >> b & 1 == 0 {
            continue;
        }
        match *s {
            Slot::Gr(i) => ms.set_g_to_r(i, true)?,
            Slot::Rg(i) => ms.set_r_to_g(i, true)?,
            Slot::Gg(i, j) => ms.set_g_to_g(i, j, true)?,
            Slot::Ag(i, a) => ms.set_a_to_g(i, a, true)?,
            Slot::Ar(a) => ms.set_a_to_r(a, true)?,
            Slot::Pol(a, j) => ms.set_policy(a, j, true)?,
        }
    }
    Ok(ms)
}

/// Enumerates patterns over `slots` by (number of edges, value) and returns the first masks
/// (and the number examined) for which `hit` returns `Some`.
fn search<T>(
    dims: &[(usize, usize)],
    kinds: Kinds,
    observed: bool,
    mut hit: impl FnMut(&Masks) -> Result<Option<T>>,
) -> Result<(Masks, T, usize)> {
    let mut examined = 0;
    for &(d, m) in dims {
        let sl = slots(d, m, kinds);
        let n = sl.len();
        if n > 20 {
            bail!("search space too large: {n} slots");
        }
        let mut patterns: Vec<u64> = (0..1u64 << n).collect();
        patterns.sort_by_key(|&p| (p.count_ones(), p));
        for p in patterns {
            let ms = build(d, m, &sl, p, observed)?;
            examined += 1;
            if let Some(t) = hit(&ms)? {
                return Ok((ms, t, examined));
            }
        }
    }
    bail!("no counterexample in the search space (examined {examined} structures)")
}

const E1_PAPER: &str = "§3.1 Theorem 1 and App. B.1 (display \"g_{i,t} ⟂ r_{t+k} | g^min_t, R_{t+1} for all k > 0\"): every latent outside g^min is independent of future reward given g^min_t.";
const E1_CORRECTED: &str = "Condition on S_t = g^min_t ∪ {r_t if some r→g edge enters g^min}: then g_{j,t} ⟂_d r_{t+k} | S_t for all j ∉ g^min, k ≥ 1. The paper's g^min_t alone fails exactly when some non-minimal g_{j,t} is d-connected to r_t given g^min_t.";
const E1_PROPERTY: &str = "proofs-tests/tests/e1_reward_feedback.rs::lemma_paper_form_fails_iff_a_non_minimal_latent_reaches_r_t";

/// E1: the paper's form of Theorem 1 (conditioning on g^min_t only) fails under reward
/// feedback into g^min; the first such structure and its witness.
///
/// # Errors
/// If the search finds nothing or a re-check fails (both would be bugs).
pub fn e1() -> Result<Erratum> {
    let kinds = Kinds {
        rg: true,
        ag: false,
        ar: false,
        policy: false,
    };
    let (masks, rep, searched) = search(&[(1, 0), (2, 0), (3, 0)], kinds, true, |ms| {
        let rep = paper_form_theorem1(ms, default_horizon(ms))?;
        Ok((!rep.sufficiency_holds()).then_some(rep))
    })?;
    let v = rep
        .sufficiency_violations
        .first()
        .ok_or_else(|| anyhow!("E1: no violation"))?
        .clone();
    let h = rep.horizon;
    let u = Unrolled::new(&masks, h)?;
    u.check_active_path(&v.witness, &v.given)
        .context("E1 witness is not an active path")?;
    let t = rep.t as i64;
    let mut fixed = v.given.clone();
    fixed.push(Var::r(t));
    let fixed_sep = u.d_separated(&[v.x], &[v.y], &fixed)?.separated;
    let corrected = theorem1(&masks, h)?;
    if !fixed_sep || !corrected.holds() {
        bail!("E1: the corrected conditioning set does not repair the counterexample");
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

const E2_PAPER: &str = "§3.1 Theorem 1 and App. B.1 (Markov condition \"P(g_{t+k} | g_t, a_t) = …\"; the d-separation claim for g_{i,t} ∉ g^min): the behavior policy is not modelled, so latents outside g^min are claimed independent of future reward whatever generated the actions.";
const E2_CORRECTED: &str = "Theorem 1 holds for exogenous actions, under do(a), or for a behavior policy that reads only S_t. A policy reading a non-minimal latent makes it observationally dependent on future reward (a directed path through the action, or a collider a_{t+s} opened by conditioning on actions).";
const E2_PROPERTY: &str = "proofs-tests/tests/e2_behavior_policy.rs::a_policy_reading_a_non_minimal_latent_breaks_sufficiency_and_do_a_repairs_it";

/// E2: a behavior policy that reads a non-minimal latent breaks observational sufficiency;
/// the same query is d-separated under do(a).
///
/// # Errors
/// If the search finds nothing or a re-check fails.
pub fn e2() -> Result<Erratum> {
    let kinds = Kinds {
        rg: true,
        ag: true,
        ar: true,
        policy: true,
    };
    let (masks, (rep, dor), searched) = search(&[(1, 1), (2, 1)], kinds, true, |ms| {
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
        .context("E2 witness is not an active path")?;
    let do_sep = Unrolled::intervened(&masks, h)?
        .d_separated(&[v.x], &[v.y], &v.given)?
        .separated;
    if !do_sep || !dor.holds() {
        bail!("E2: do(a) does not repair the counterexample");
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
            "the policy edge {} → {} opens a path from a latent outside g^min (= {:?}) to future \
             reward; in the mutilated graph do(a) the action has no parents and the same query is \
             d-separated",
            v.witness[0], v.witness[1], rep.g_min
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

/// Discount of the E3 LQR problems.
pub const E3_DISCOUNT: f64 = 0.95;

/// The optimal gain K (m × d, a = −K g) of the discounted LQR problem
/// g_{t+1} = A g_t + B a_t + ε, stage cost gᵀQg + aᵀRa, discount γ (Bertsekas, *Dynamic
/// Programming and Optimal Control* I, §4.1), from the synthetic crate's DARE solver
/// ([`adacred_synthetic::solve_dare`]: structure-preserving doubling, residual < 1e-9).
///
/// If a latent cannot reach a costed latent, its column of K is 0 up to rounding
/// ([`gain_support`] thresholds relative to max |K|).
///
/// ```
/// use nalgebra::DMatrix;
/// // g0 is costed and driven by the action; g1 is neither: K reads g0 alone
/// let a = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, 0.5]);
/// let b = DMatrix::from_row_slice(2, 1, &[1.0, 0.0]);
/// let q = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
/// let k = adacred_experiments::errata::lqr_gain(&a, &b, &q, &DMatrix::identity(1, 1), 0.95).unwrap();
/// assert_eq!(adacred_experiments::errata::gain_support(&k), vec![0]);
/// ```
///
/// # Errors
/// As [`adacred_synthetic::solve_dare`]: inconsistent shapes, m = 0, non-finite entries, a
/// discount outside (0, 1], R not positive definite, or no convergence.
pub fn lqr_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    discount: f64,
) -> Result<DMatrix<f64>> {
    Ok(adacred_synthetic::solve_dare(a, b, q, r, discount)?.gain)
}

/// The latents the gain reads: columns j with `max_k |K[k][j]| > 1e-9 · max(1, max |K|)`.
pub fn gain_support(k: &DMatrix<f64>) -> Vec<usize> {
    let scale = k.amax().max(1.0);
    (0..k.ncols())
        .filter(|&j| k.column(j).amax() > 1e-9 * scale)
        .collect()
}

/// A linear-quadratic problem g' = A g + B a + ε, stage cost gᵀQg + aᵀRa.
#[derive(Debug, Clone, PartialEq)]
pub struct LqModel {
    /// A (d × d).
    pub a: DMatrix<f64>,
    /// B (d × m).
    pub b: DMatrix<f64>,
    /// Q (d × d, PSD).
    pub q: DMatrix<f64>,
    /// R (m × m, PD).
    pub r: DMatrix<f64>,
}

impl LqModel {
    /// The optimal gain at `discount` ([`lqr_gain`]).
    ///
    /// # Errors
    /// As [`lqr_gain`].
    pub fn gain(&self, discount: f64) -> Result<DMatrix<f64>> {
        lqr_gain(&self.a, &self.b, &self.q, &self.r, discount)
    }
}

/// The linear-quadratic model of a structure without r→g edges, as E3 uses it: A = W_gg with
/// weight 0.5 on self-loops and 0.4 elsewhere (rows scaled to absolute sum ≤ 0.9), B = W_ag
/// with weight 1, Q = diag(c_gr) (additive cost of the reward latents), R = I.
///
/// # Errors
/// If the masks have r→g edges or no action.
pub fn e3_model(masks: &Masks) -> Result<LqModel> {
    let (d, m) = (masks.d(), masks.m());
    if masks.has_reward_feedback() || m == 0 {
        bail!("E3 models have no r→g edges and at least one action");
    }
    let mut a = DMatrix::from_fn(d, d, |i, j| match (masks.g_to_g(i, j), i == j) {
        (false, _) => 0.0,
        (true, true) => 0.5,
        (true, false) => 0.4,
    });
    for i in 0..d {
        let s: f64 = a.row(i).iter().map(|x: &f64| x.abs()).sum();
        if s > 0.9 {
            a.row_mut(i).scale_mut(0.9 / s);
        }
    }
    let b = DMatrix::from_fn(d, m, |i, k| if masks.a_to_g(i, k) { 1.0 } else { 0.0 });
    let q = DMatrix::from_fn(
        d,
        d,
        |i, j| {
            if i == j && masks.g_to_r(i) { 1.0 } else { 0.0 }
        },
    );
    Ok(LqModel {
        a,
        b,
        q,
        r: DMatrix::identity(m, m),
    })
}

/// Autonomous latents: their weakly connected component of the g→g graph has no a→g edge, so
/// their dynamics are untouched by actions and do not feed any action-driven latent.
pub fn autonomous(masks: &Masks) -> Vec<bool> {
    let d = masks.d();
    let mut comp: Vec<usize> = (0..d).collect();
    fn find(c: &mut [usize], i: usize) -> usize {
        if c[i] != i {
            let r = find(c, c[i]);
            c[i] = r;
        }
        c[i]
    }
    for i in 0..d {
        for j in 0..d {
            if masks.g_to_g(i, j) {
                let (a, b) = (find(&mut comp, i), find(&mut comp, j));
                comp[a] = b;
            }
        }
    }
    let driven: Vec<usize> = (0..d)
        .filter(|&i| (0..masks.m()).any(|k| masks.a_to_g(i, k)))
        .map(|i| find(&mut comp, i))
        .collect();
    (0..d)
        .map(|i| !driven.contains(&find(&mut comp, i)))
        .collect()
}

const E3_PAPER: &str = "§3.1 Theorem 1 (\"only these latent state components are necessary to maximize the expected future rewards\") and App. B.1 \"Minimality and Sufficiency\" (g^min \"guarantees that the agent can make optimal decisions\").";
const E3_CORRECTED: &str = "g^min is minimal for predicting future reward, not for acting: on linear-quadratic models without r→g edges the optimal (LQR) gain reads only g^min latents (column support ⊆ g^min), and can read a strict subset — e.g. an autonomous reward latent whose additive cost no action can change.";
const E3_PROPERTY: &str = "proofs-tests/tests/e3_lqr_support.rs::lqr_gain_reads_only_g_min";

/// E3: the optimal LQR policy reads a strict subset of g^min; the first structure (with a
/// nonzero gain) where an autonomous reward latent is left unread.
///
/// # Errors
/// If the search finds nothing or a re-check fails.
pub fn e3() -> Result<Erratum> {
    let kinds = Kinds {
        rg: false,
        ag: true,
        ar: false,
        policy: false,
    };
    let (masks, (k, unread), searched) = search(&[(1, 1), (2, 1), (3, 1)], kinds, true, |ms0| {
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
        bail!("E3: re-check failed");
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
        .ok_or_else(|| anyhow!("E3: the unread latent does not predict reward"))?;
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
    let kinds = Kinds {
        rg: true,
        ag: false,
        ar: false,
        policy: false,
    };
    let params = FullCiParams {
        conditioning: Conditioning::PaperForm,
        correction: Correction::None,
        ..Default::default()
    };
    let (masks, (oracle, i, j), searched) = search(&[(1, 0), (2, 0), (3, 0)], kinds, true, |ms| {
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
        .ok_or_else(|| anyhow!("E4: the spurious edge has no witness"))?;
    let off = oracle.offset();
    let abs = |v: &[Var]| -> Vec<Var> { v.iter().map(|x| x.shifted(off)).collect() };
    let (path, given) = (abs(&path_l), abs(&given_l));
    let u = oracle.graph();
    u.check_active_path(&path, &given)
        .context("E4 witness is not an active path")?;
    let mut full = given.clone();
    full.push(Var::r(off - 1));
    let full_sep = u
        .d_separated(&[xl.shifted(off)], &[yl.shifted(off)], &full)?
        .separated;
    if !full_sep {
        bail!("E4: the corrected FullCI set does not remove the spurious edge");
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

const E5_PAPER: &str = "§3.1 \"Causal Graph Pruning\", compact state representation g^c_t: g_{i,t} is compact if c^{g→o} = 1 or c^{g→r} = 1 or c^{g→g_j} = 1 for some j ≠ i (\"the core of the latent state space that is essential for policy learning and prediction of future rewards\").";
const E5_CORRECTED: &str = "g^min ⊆ compact set always (observation edges aside); the inclusion is strict in general: a latent that feeds only a non-reward latent is compact but d-separated from all future reward given S_t.";
const E5_PROPERTY: &str = "proofs-tests/tests/e5_compact.rs::g_min_is_inside_the_compact_set";

/// E5: compact ≠ minimal; the first structure (without observation edges, with a reward parent)
/// whose compact set strictly contains g^min.
///
/// # Errors
/// If the search finds nothing or a re-check fails.
pub fn e5() -> Result<Erratum> {
    let kinds = Kinds {
        rg: false,
        ag: false,
        ar: false,
        policy: false,
    };
    let (masks, j, searched) = search(&[(1, 0), (2, 0), (3, 0)], kinds, false, |ms| {
        if !(0..ms.d()).any(|i| ms.g_to_r(i)) {
            return Ok(None);
        }
        let gm = g_min_mask(ms);
        Ok(compact_set(ms).into_iter().find(|&j| !gm[j]))
    })?;
    let d = masks.d();
    let i = (0..d)
        .find(|&i| i != j && masks.g_to_g(i, j))
        .ok_or_else(|| anyhow!("E5: compact latent without a child"))?;
    let h = default_horizon(&masks);
    let t = (h / 2) as i64;
    let u = Unrolled::new(&masks, h)?;
    let (x, y) = (Var::g(j, t), Var::g(i, t + 1));
    let path = u
        .d_separated(&[x], &[y], &[])?
        .witness
        .ok_or_else(|| anyhow!("E5: no edge"))?;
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
        bail!("E5: the compact latent is not separated from future reward");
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

/// Seed of the E6 samples.
pub const E6_SEED: u64 = 6;
/// Level at which E6 calls an edge found / missed.
pub const E6_ALPHA: f64 = 0.01;
/// Sample sizes the E6 search tries, smallest first.
pub const E6_SIZES: [usize; 5] = [250, 500, 1000, 2000, 4000];

/// Lagged samples of the E6 model: g_{0,t} ~ N(0, 1) i.i.d., g_{1,t} = g_{0,t-1}² + 0.5 ε,
/// r_t = 0.5 g_{1,t-1} + ε; columns g0, g1, r at -1 and 0 (one trajectory, seed `seed`).
///
/// # Errors
/// `n = 0`.
pub fn e6_data(n: usize, seed: u64) -> Result<LaggedData> {
    if n == 0 {
        bail!("E6: n must be ≥ 1");
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut z = move || -> f64 { StandardNormal.sample(&mut rng) };
    let mut s = [z(), z(), z()];
    let mut data = vec![0.0; 6 * n];
    for t in 0..n {
        let next = [z(), s[0] * s[0] + 0.5 * z(), 0.5 * s[1] + z()];
        for c in 0..3 {
            data[c * n + t] = s[c];
            data[(3 + c) * n + t] = next[c];
        }
        s = next;
    }
    let cols = vec![
        Var::g(0, -1),
        Var::g(1, -1),
        Var::r(-1),
        Var::g(0, 0),
        Var::g(1, 0),
        Var::r(0),
    ];
    Ok(LaggedData::new(cols, data, vec![0; n], 2, 0, None)?)
}

const E6_PAPER: &str = "App. B.2 (\"identifiable by observing conditional dependencies in the data\"): identifiability is stated without saying which conditional-independence test realizes it.";
const E6_CORRECTED: &str = "Identifiability is a population statement about conditional independence; a linear test (Fisher-z) only sees partial correlation and misses effects with zero linear projection (g_i = g_j² + ε); a nonlinear CI test (RCIT/KCI-style) finds them. The test is part of the claim.";
const E6_PROPERTY: &str =
    "proofs-tests/tests/e6_test_choice.rs::fisher_z_misses_the_quadratic_edge_and_rcit_finds_it";

/// E6: Fisher-z misses the quadratic edge g0 → g1 of [`e6_data`] and RCIT finds it, at the
/// smallest size in [`E6_SIZES`] where that happens.
///
/// # Errors
/// If no size shows it or a re-check fails.
pub fn e6() -> Result<Erratum> {
    let mut masks = Masks::empty(2, 0)?;
    masks.set_g_to_g(1, 0, true)?;
    masks.set_g_to_r(1, true)?;
    let (x, y) = (Var::g(0, -1), Var::g(1, 0));
    let given = vec![Var::g(1, -1), Var::r(-1)];
    let run = |n: usize| -> Result<(f64, f64, f64)> {
        let data = e6_data(n, E6_SEED)?;
        let fz = FisherZ::new(&data)?.test(x, y, &given)?;
        let rc = Rcit::new(&data, RcitParams::default())?.test(x, y, &given)?;
        Ok((fz.p_value, fz.effect, rc.p_value))
    };
    let mut searched = 0;
    let mut found = None;
    for n in E6_SIZES {
        searched += 1;
        let (pf, rho, pr) = run(n)?;
        if pf > E6_ALPHA && pr < E6_ALPHA {
            found = Some((n, pf, rho, pr));
            break;
        }
    }
    let (n, pf, rho, pr) = found.ok_or_else(|| anyhow!("E6: no sample size shows the miss"))?;
    if run(n)? != (pf, rho, pr) {
        bail!("E6: p-values are not reproducible");
    }
    // the edge is real in the graph: adjacent in the unrolled DBN
    let oracle = DsepOracle::new(&masks)?;
    let off = oracle.offset();
    let u = oracle.graph();
    let abs = |v: &[Var]| -> Vec<Var> { v.iter().map(|w| w.shifted(off)).collect() };
    let path = abs(&[x, y]);
    let given_abs = abs(&given);
    u.check_active_path(&path, &given_abs)?;
    let mut numbers = serde_json::Map::new();
    numbers.insert("n".into(), json!(n));
    numbers.insert("seed".into(), json!(E6_SEED));
    numbers.insert("alpha".into(), json!(E6_ALPHA));
    numbers.insert("fisher_z_p".into(), json!(pf));
    numbers.insert("fisher_z_partial_correlation".into(), json!(rho));
    numbers.insert("rcit_p".into(), json!(pr));
    numbers.insert("lagged_query".into(), json!([x.to_string(), y.to_string()]));
    Ok(Erratum {
        id: "E6",
        title: "the CI test is part of the identifiability claim",
        paper: E6_PAPER,
        corrected: E6_CORRECTED,
        property: E6_PROPERTY,
        explanation: format!(
            "g1_t = g0_(t-1)² + 0.5ε: E[g0³] = 0, so the partial correlation is 0 in the population; \
             at n = {n} (seed {E6_SEED}) Fisher-z gives p = {pf:.3} > {E6_ALPHA} (edge missed) while \
             RCIT gives p = {pr:.2e} < {E6_ALPHA} (edge found); the d-separation oracle has the edge"
        ),
        horizon: u.horizon(),
        x: vec![path[0]],
        y: vec![path[1]],
        given: given_abs,
        separated: false,
        path_text: u.format_path(&path),
        path,
        searched,
        checked: true,
        numbers,
        masks,
    })
}

/// All six errata, computed live, in order E1..E6.
///
/// ```
/// let c = adacred_experiments::errata::catalogue().unwrap();
/// assert_eq!(c.len(), 6);
/// // E1 is the two-latent case of DESIGN §4, with the path open given g^min_t
/// assert_eq!(adacred_experiments::errata::describe(&c[0].masks), "d=2 m=0: g0→g1, g0→r, r→g0");
/// assert_eq!(c[0].path_text, "g1@6 ← g0@5 → r@6 → g0@7 → r@8");
/// assert!(c.iter().all(|e| e.checked && !e.separated));
/// ```
///
/// # Errors
/// The first erratum whose search or re-check fails.
pub fn catalogue() -> Result<Vec<Erratum>> {
    Ok(vec![e1()?, e2()?, e3()?, e4()?, e5()?, e6()?])
}

/// The catalogue as a JSON array ([`Erratum::to_json`] per entry).
pub fn to_json(errata: &[Erratum]) -> Value {
    Value::Array(errata.iter().map(Erratum::to_json).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalogue_is_live_and_minimal() {
        let c = catalogue().unwrap();
        let ids: Vec<&str> = c.iter().map(|e| e.id).collect();
        assert_eq!(ids, ["E1", "E2", "E3", "E4", "E5", "E6"]);
        // E1 is DESIGN §4's minimal case
        let e1 = &c[0];
        assert_eq!(describe(&e1.masks), "d=2 m=0: g0→g1, g0→r, r→g0");
        let t = e1.x[0].time;
        assert_eq!(
            e1.path,
            vec![
                Var::g(1, t),
                Var::g(0, t - 1),
                Var::r(t),
                Var::g(0, t + 1),
                Var::r(t + 2)
            ]
        );
        for e in &c {
            assert!(e.checked && !e.separated && e.path.len() >= 2, "{e}");
            let j = e.to_json();
            assert_eq!(j["id"], e.id);
            assert!(j["masks"]["g_to_g"].is_array());
            let back: Masks = serde_json::from_value(j["masks"].clone()).unwrap();
            assert_eq!(back, e.masks);
            let path: Vec<Var> = j["path"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| s.as_str().unwrap().parse().unwrap())
                .collect();
            assert_eq!(path, e.path);
        }
        assert!(c[5].numbers["fisher_z_p"].as_f64().unwrap() > E6_ALPHA);
        assert!(c[5].numbers["rcit_p"].as_f64().unwrap() < E6_ALPHA);
    }

    #[test]
    fn lqr_gain_matches_the_scalar_riccati_solution_and_rejects_bad_shapes() {
        // scalar: g' = 0.9 g + a, cost g² + a², γ = 1: P = 1 + 0.81P − 0.81P²/(1 + P)
        let one = |x: f64| DMatrix::from_element(1, 1, x);
        let k = lqr_gain(&one(0.9), &one(1.0), &one(1.0), &one(1.0), 1.0).unwrap();
        // closed form: P² − 0.81 P − 1 = 0 ⇒ P = (0.81 + √(0.81² + 4))/2, K = 0.9P/(1 + P)
        let p = (0.81 + (0.81f64 * 0.81 + 4.0).sqrt()) / 2.0;
        assert!((k[(0, 0)] - 0.9 * p / (1.0 + p)).abs() < 1e-10, "{k}");
        assert!(lqr_gain(&one(0.9), &DMatrix::zeros(2, 1), &one(1.0), &one(1.0), 1.0).is_err());
        assert!(lqr_gain(&one(0.9), &one(1.0), &one(1.0), &one(1.0), 0.0).is_err());
        assert_eq!(
            gain_support(&DMatrix::from_row_slice(1, 2, &[0.3, 0.0])),
            vec![0]
        );
    }
}
