//! Theorem 1 of the paper (§3.1, proof in Appendix B) checked on the unrolled DBN, in its
//! corrected form (docs/THEORY.md) and in the paper's form, with a witness path for every violation.
//!
//! **Corrected statement.** S_t = g^min_t ∪ {r_t if some r→g edge enters g^min}. If actions are
//! exogenous, or the behavior policy reads only g^min, then
//! - *sufficiency*: every j ∉ g^min has g_{j,t} ⟂ r_{t+k} | S_t (∪ actions a_{t..t+k-1}) for
//!   every k ≥ 1;
//! - *necessity*: every i ∈ g^min has some k ≥ 1 with g_{i,t} not ⟂ r_{t+k} | S_t \ {g_{i,t}}.
//!
//! **Paper form.** The same with S_t replaced by g^min_t (no r_t). It fails under reward
//! feedback into g^min (erratum E1): for g0 → r, r → g0, g0 → g1 the path
//! g_{1,t} ← g_{0,t-1} → r_t → g_{0,t+1} → r_{t+2} is open given g_{0,t}.
//!
//! **What the check conditions on.** Sufficiency is tested twice for every (j, k): given
//! S_t alone, and given S_t ∪ {a_{l,s} : all l, t ≤ s ≤ t+k-1}. These are the two extremes of
//! "∪ any actions": with exogenous actions, actions are roots, and conditioning on a root only
//! blocks paths (a root is never a collider nor an ancestor of one), so the first test implies
//! the second and every intermediate subset. When the policy reads only g^min, every path from
//! g_{j,t} to the future must cross slice t through S_t, a non-minimal latent (whose
//! descendants are non-minimal latents, never in An(Z)) or a_t (whose parents are in S_t), so
//! every subset of actions is covered as well. A behavior policy reading a non-minimal latent
//! (erratum E2) opens a directed path g_{j,t} → a_t → … → r without action conditioning, and a
//! collider a_{t+s} ← g_{l,t+s} with it; both variants are reported. Under do(a)
//! ([`Theorem1Config::intervened`]) the policy edges are removed and the statement holds.
//!
//! **Where.** The check runs at one time t (default ⌊H/2⌋, so the past t-1, t-2, … is part of
//! the graph) for lags k = 1..=H-t. Necessity needs H - t ≥ L, the longest shortest directed
//! path (in edges) from a g^min latent to r in the summary graph; a shorter horizon is an
//! error, not a reported violation. [`default_horizon`] gives a horizon long enough for both
//! directions on every structure with d latents.
//!
//! **How (cost).** Every query of the check has one source node at slice t and a conditioning
//! set from a small family, so it is answered by Bayes-ball sweeps ([`crate::dsep`]) that each
//! serve many queries, with Z and An(Z) computed once per check (two passes over the graph):
//! - sufficiency: one forward sweep from g_{j,t} given S_t reaches every r_{t+k} it is
//!   d-connected to (k = 1..=H-t at once); with exogenous actions one more sweep, with every
//!   action at slices ≥ t blocked, answers the variant with actions for every k; only a
//!   behavior policy in the graph needs one sweep per (j, k) for that variant;
//! - necessity: g_{i,t} is d-connected to r_{t+k} given S_t \ {g_{i,t}} iff the sweep from
//!   r_{t+k} given all of S_t reaches g_{i,t}. (⇐: take the first collider c on the swept
//!   trail that is an ancestor of g_{i,t} but of no other node of S_t; the trail up to c
//!   followed by a directed path c → … → g_{i,t} is active given S_t \ {g_{i,t}}, since no
//!   node of that directed path is in S_t. ⇒: an active path from g_{i,t} has no node of S_t
//!   as a non-collider, and An(S_t \ {g_{i,t}}) ⊆ An(S_t).) One reverse sweep per lag
//!   k = 1, 2, … finds the smallest k of every i; the lag needs not exceed L (a directed
//!   path in the future is active). The witness is then the forward search from g_{i,t}
//!   stopped at r_{t+k}. When one timed forward sweep from a g_{i,t} (over lags ≤ L_i; its
//!   tree holds the witness) times the latents left costs less than the reverse sweeps left,
//!   the rest is done by forward sweeps (deep, narrow structures such as chains).
//!
//! A d-connected answer is recorded only with its witness, and the witness is checked to be a
//! path of the graph from the query's source to its target; a sweep that reports a
//! connection without one, or necessity sweeps that disagree on the smallest lag, make the
//! check return [`CausalError::Internal`] instead of a report.
//!
//! Every witness is the one a single [`crate::Unrolled::d_separated`] query returns (same
//! breadth-first order; `tests/theorem1_sweep.rs` checks whole reports against the per-query
//! check). A sweep for a target r_{t+k} skips the slices above t + k: no node there is in Z or
//! An(Z), so a ball that gets there only moves on to later slices.
//!
//! **How long a horizon suffices.** *Future:* the answer for lag k does not depend on the
//! slices after t + k (previous paragraph), so the report for k ≤ K is the same at every
//! H ≥ t + K. Necessity: every i ∈ g^min has a directed path of L_i ≤ L lags to r, whose nodes
//! after g_{i,t} lie after slice t and are not in S_t, so its smallest k is at most L_i and
//! H - t ≥ L decides every necessity entry exactly as any longer horizon does. Sufficiency
//! without actions: the conditioning set lies in slice t, so a collider after slice t is
//! closed and an active path from g_{j,t} to r_{t+k}, read backwards from r_{t+k}, is a
//! directed path u → … → r_{t+k} from a node u of slice t that is not in S_t, followed by a
//! part inside slices ≤ t that does not depend on k; hence some k is violated iff some
//! k ≤ [`sufficiency_lag_bound`] (the longest shortest directed lag from any node of a slice to
//! r) is, and H - t ≥ that bound decides whether sufficiency without actions holds. (With
//! exogenous actions the variant with actions is implied; under a policy it is checked for
//! k ≤ H - t only.) *Past:* a longer past can only add active paths (adding earlier slices
//! changes no descendant set, so every active path stays active), never remove one; but the
//! depth an active path needs into the past is not bounded by the depth of the structure in
//! general (a distractor whose ancestors form a chain of length ℓ back to a g^min latent needs
//! ℓ past slices, whatever L is, and zig-zags through opened colliders can go further), which
//! is why [`default_horizon`] keeps its 2(d + 1) past slices (no shorter past is known to be
//! safe on every structure) rather than shrinking to the depth.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::dsep::sweep::{NONE, Sweep};
use crate::error::{CausalError, Result};
use crate::graph::{Dag, Unrolled};
use crate::masks::Masks;
use crate::theory::{SufficientSet, g_min, g_min_mask, sufficient_set};
use crate::var::Var;

/// Which conditioning set the check uses at slice t.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Form {
    /// S_t = g^min_t ∪ {r_t if reward feedback into g^min} (docs/THEORY.md).
    #[default]
    Corrected,
    /// g^min_t alone, as printed in the paper.
    Paper,
}

/// Which actions are added to the conditioning set of a sufficiency test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ActionConditioning {
    /// No actions.
    None,
    /// Every action dimension at times t..=t+k-1.
    All,
}

/// Parameters of a Theorem 1 check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Theorem1Config {
    /// Horizon H: the graph has slices 0..=H.
    pub horizon: usize,
    /// The time t of the check; `None` = ⌊H/2⌋. Must satisfy 1 ≤ t ≤ H - 1.
    pub t: Option<usize>,
    /// Conditioning set: corrected S_t or the paper's g^min_t.
    pub form: Form,
    /// Check on the mutilated graph do(a) (policy edges removed).
    pub intervened: bool,
}

impl Theorem1Config {
    /// Corrected form, observational graph, t = ⌊H/2⌋.
    pub fn new(horizon: usize) -> Self {
        Theorem1Config {
            horizon,
            t: None,
            form: Form::Corrected,
            intervened: false,
        }
    }
    /// The paper's form (condition on g^min_t only).
    pub fn paper_form(mut self) -> Self {
        self.form = Form::Paper;
        self
    }
    /// On the mutilated graph do(a).
    pub fn intervened(mut self) -> Self {
        self.intervened = true;
        self
    }
    /// At time `t` instead of ⌊H/2⌋.
    pub fn at(mut self, t: usize) -> Self {
        self.t = Some(t);
        self
    }
}

/// A non-minimal latent d-connected to a future reward given the conditioning set.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SufficiencyViolation {
    /// The latent index j ∉ g^min.
    pub latent: usize,
    /// The lag k (the reward is r_{t+k}).
    pub k: usize,
    /// Whether actions a_{t..t+k-1} were conditioned on.
    pub actions: ActionConditioning,
    /// g_{j,t}.
    pub x: Var,
    /// r_{t+k}.
    pub y: Var,
    /// The full conditioning set.
    pub given: Vec<Var>,
    /// An active path from `x` to `y` given `given`, node by node.
    pub witness: Vec<Var>,
    /// The witness with edge directions (`g1@3 ← g0@2 → r@3`).
    pub witness_text: String,
}

/// The necessity test of one latent i ∈ g^min.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NecessityCheck {
    /// The latent index i ∈ g^min.
    pub latent: usize,
    /// The conditioning set S_t \ {g_{i,t}} (or g^min_t \ {g_{i,t}} in the paper form).
    pub given: Vec<Var>,
    /// The smallest k with g_{i,t} not ⟂ r_{t+k}, or `None` (a violation) if there is none in
    /// 1..=H-t.
    pub k: Option<usize>,
    /// The active path to r_{t+k} for that k.
    pub witness: Option<Vec<Var>>,
    /// The witness with edge directions.
    pub witness_text: Option<String>,
}

/// The outcome of a Theorem 1 check on the unrolled graph.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Theorem1Report {
    /// Conditioning form checked.
    pub form: Form,
    /// Whether the graph was the mutilated do(a) graph.
    pub intervened: bool,
    /// Horizon H.
    pub horizon: usize,
    /// Time t of the check.
    pub t: usize,
    /// g^min.
    pub g_min: Vec<usize>,
    /// S_t of corrected Theorem 1 (also reported for the paper form).
    pub sufficient_set: SufficientSet,
    /// The conditioning set used at slice t (S_t, or g^min_t in the paper form).
    pub conditioning: Vec<Var>,
    /// Latents read by the behavior policy in the checked graph (empty if exogenous or do(a)).
    pub policy_reads: Vec<usize>,
    /// Whether the theorem's assumption holds: exogenous actions (or do(a)), or a policy that
    /// reads only g^min.
    pub assumption_holds: bool,
    /// Number of d-separation queries of the sufficiency part.
    pub sufficiency_tests: usize,
    /// Every sufficiency violation, with its witness.
    pub sufficiency_violations: Vec<SufficiencyViolation>,
    /// One entry per i ∈ g^min.
    pub necessity: Vec<NecessityCheck>,
}

impl Theorem1Report {
    /// Sufficiency holds (no violation).
    pub fn sufficiency_holds(&self) -> bool {
        self.sufficiency_violations.is_empty()
    }
    /// Necessity holds (every g^min latent reaches some future reward).
    pub fn necessity_holds(&self) -> bool {
        self.necessity.iter().all(|c| c.k.is_some())
    }
    /// Both parts hold.
    pub fn holds(&self) -> bool {
        self.sufficiency_holds() && self.necessity_holds()
    }
    /// The necessity checks that failed.
    pub fn necessity_violations(&self) -> impl Iterator<Item = &NecessityCheck> {
        self.necessity.iter().filter(|c| c.k.is_none())
    }
}

fn fmt_set(v: &[Var]) -> String {
    let s: Vec<String> = v.iter().map(Var::to_string).collect();
    format!("{{{}}}", s.join(", "))
}

fn fmt_idx(v: &[usize]) -> String {
    let s: Vec<String> = v.iter().map(|i| format!("g{i}")).collect();
    format!("{{{}}}", s.join(", "))
}

impl fmt::Display for Theorem1Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let form = match self.form {
            Form::Corrected => "corrected form, conditioning on S_t",
            Form::Paper => "paper form, conditioning on g^min_t only",
        };
        let graph = if self.intervened {
            "do(a) graph"
        } else {
            "observational graph"
        };
        writeln!(
            f,
            "Theorem 1 ({form}; {graph}; slices 0..={}, t = {}): {}",
            self.horizon,
            self.t,
            if self.holds() { "HOLDS" } else { "FAILS" }
        )?;
        writeln!(
            f,
            "  conditioning set at t: {}",
            fmt_set(&self.conditioning)
        )?;
        if self.policy_reads.is_empty() {
            writeln!(f, "  actions: exogenous roots")?;
        } else {
            writeln!(
                f,
                "  behavior policy reads {}{}",
                fmt_idx(&self.policy_reads),
                if self.assumption_holds {
                    " (within g^min: assumption holds)"
                } else {
                    " (outside g^min: assumption of Theorem 1 violated, erratum E2)"
                }
            )?;
        }
        writeln!(
            f,
            "  sufficiency ({} queries: non-minimal g_j,t vs r_t+k, k = 1..={}, without and with actions a_t..a_t+k-1): {}",
            self.sufficiency_tests,
            self.horizon - self.t,
            if self.sufficiency_holds() {
                "holds".to_string()
            } else {
                format!("{} violations", self.sufficiency_violations.len())
            }
        )?;
        for v in &self.sufficiency_violations {
            let a = match v.actions {
                ActionConditioning::None => "",
                ActionConditioning::All => " (with actions)",
            };
            writeln!(
                f,
                "    {} not ⟂ {} | {}{a}: {}",
                v.x,
                v.y,
                fmt_set(&v.given),
                v.witness_text
            )?;
        }
        writeln!(
            f,
            "  necessity (g_i,t vs some r_t+k given the set without g_i,t): {}",
            if self.necessity_holds() {
                "holds"
            } else {
                "FAILS"
            }
        )?;
        for c in &self.necessity {
            match (&c.k, &c.witness_text) {
                (Some(k), Some(w)) => writeln!(f, "    g{} reaches r at k = {k}: {w}", c.latent)?,
                _ => writeln!(
                    f,
                    "    g{}@{} is d-separated from every r_t+k, k = 1..={}, given {}",
                    c.latent,
                    self.t,
                    self.horizon - self.t,
                    fmt_set(&c.given)
                )?,
            }
        }
        Ok(())
    }
}

/// The longest shortest directed path (in edges) from a g^min latent to r in the summary graph
/// (0 when g^min is empty). Necessity at time t needs H - t ≥ this.
pub fn reward_path_depth(masks: &Masks) -> usize {
    reward_distances(masks)
        .into_iter()
        .filter(|&x| x != usize::MAX)
        .max()
        .unwrap_or(0)
}

/// For every latent, the shortest directed path (in edges) to r in the summary graph
/// (`usize::MAX` outside g^min). Breadth-first from the reward parents, O(d²).
fn reward_distances(masks: &Masks) -> Vec<usize> {
    let d = masks.d();
    let mut dist = vec![usize::MAX; d];
    let mut queue: Vec<usize> = (0..d).filter(|&i| masks.g_to_r(i)).collect();
    for &i in &queue {
        dist[i] = 1;
    }
    let mut head = 0;
    while head < queue.len() {
        let l = queue[head];
        head += 1;
        for j in 0..d {
            if masks.g_to_g(l, j) && dist[j] == usize::MAX {
                dist[j] = dist[l] + 1;
                queue.push(j);
            }
        }
    }
    dist
}

/// The longest, over the nodes u of a slice (latents, actions, r) that have a directed path to
/// a later reward, of the smallest lag k ≥ 1 with a directed path u_t → … → r_{t+k} in the
/// checked graph (policy edges g_{j,t} → a_{l,t} count as lag 0; none under do(a)); 0 if no
/// node has one. Sufficiency without actions fails for some k ≥ 1 iff it fails for some
/// k ≤ this bound (module docs), so H - t ≥ it decides that verdict.
///
/// # Complexity
/// O((d + m)²) (a 0-1 breadth-first search over the template).
pub fn sufficiency_lag_bound(masks: &Masks, cfg: &Theorem1Config) -> usize {
    let (d, m) = (masks.d(), masks.m());
    let policy = !cfg.intervened && masks.has_policy();
    // e[v]: smallest lag from node v (g_i = i, a_k = d + k, r = d + m) to some r, r itself 0
    let r = d + m;
    let mut e = vec![usize::MAX; d + m + 1];
    e[r] = 0;
    // parents of v in the template: (parent, lag)
    let parents = |v: usize| -> Vec<(usize, usize)> {
        let mut p = Vec::new();
        if v == r {
            p.extend((0..d).filter(|&i| masks.g_to_r(i)).map(|i| (i, 1)));
            p.extend((0..m).filter(|&k| masks.a_to_r(k)).map(|k| (d + k, 1)));
        } else if v < d {
            p.extend((0..d).filter(|&j| masks.g_to_g(v, j)).map(|j| (j, 1)));
            p.extend((0..m).filter(|&k| masks.a_to_g(v, k)).map(|k| (d + k, 1)));
            if masks.r_to_g(v) {
                p.push((r, 1));
            }
        } else if policy {
            p.extend((0..d).filter(|&j| masks.policy(v - d, j)).map(|j| (j, 0)));
        }
        p
    };
    let mut deque = std::collections::VecDeque::from([r]);
    while let Some(v) = deque.pop_front() {
        for (p, lag) in parents(v) {
            if p == r {
                continue;
            }
            if e[v] + lag < e[p] {
                e[p] = e[v] + lag;
                if lag == 0 {
                    deque.push_front(p);
                } else {
                    deque.push_back(p);
                }
            }
        }
    }
    // r itself: one lag to a latent it feeds, then that latent's lag
    let from_r = (0..d)
        .filter(|&i| masks.r_to_g(i) && e[i] != usize::MAX)
        .map(|i| e[i] + 1)
        .min()
        .unwrap_or(usize::MAX);
    e[r] = from_r;
    e.into_iter()
        .filter(|&x| x != usize::MAX)
        .max()
        .unwrap_or(0)
}

/// A horizon long enough for every check on structures with `masks.d()` latents: H = 4(d+1),
/// so t = 2(d+1) has 2(d+1) past and future slices (open paths found by the check have length
/// at most about 2d + 1 in each direction).
pub fn default_horizon(masks: &Masks) -> usize {
    4 * (masks.d() + 1)
}

/// Corrected Theorem 1 on the observational graph at t = ⌊H/2⌋.
///
/// # Errors
/// As [`theorem1_with`].
///
/// ```
/// use adacred_causal::{Masks, theorem1, paper_form_theorem1};
/// // E1: g0 -> r, r -> g0, g0 -> g1
/// let mut m = Masks::empty(2, 0).unwrap();
/// m.set_g_to_r(0, true).unwrap();
/// m.set_r_to_g(0, true).unwrap();
/// m.set_g_to_g(1, 0, true).unwrap();
/// assert!(theorem1(&m, 8).unwrap().holds());
/// let paper = paper_form_theorem1(&m, 8).unwrap();
/// assert!(!paper.holds());
/// assert_eq!(paper.sufficiency_violations[0].witness_text, "g1@4 ← g0@3 → r@4 → g0@5 → r@6");
/// ```
pub fn theorem1(masks: &Masks, horizon: usize) -> Result<Theorem1Report> {
    theorem1_with(masks, &Theorem1Config::new(horizon))
}

/// The paper's form of Theorem 1 (conditioning on g^min_t alone) on the observational graph.
///
/// # Errors
/// As [`theorem1_with`].
pub fn paper_form_theorem1(masks: &Masks, horizon: usize) -> Result<Theorem1Report> {
    theorem1_with(masks, &Theorem1Config::new(horizon).paper_form())
}

/// Corrected Theorem 1 on the mutilated graph do(a) (erratum E2 says it holds there).
///
/// # Errors
/// As [`theorem1_with`].
pub fn theorem1_do(masks: &Masks, horizon: usize) -> Result<Theorem1Report> {
    theorem1_with(masks, &Theorem1Config::new(horizon).intervened())
}

/// Checks Theorem 1 as configured (module docs say exactly what is tested).
///
/// # Errors
/// [`CausalError::InvalidParam`] (`t`) unless 1 ≤ t ≤ H - 1; (`horizon`) if H - t is smaller
/// than [`reward_path_depth`] (necessity could not be decided) or the graph is too large;
/// [`CausalError::Internal`] if a sweep reports a d-connection without a witness path (a bug:
/// such an answer is never counted as "holds" nor as a violation).
pub fn theorem1_with(masks: &Masks, cfg: &Theorem1Config) -> Result<Theorem1Report> {
    theorem1_with_progress(masks, cfg, &mut |_, _| {})
}

/// The d-separation queries [`theorem1_with`] decides for `cfg`: every (non-g^min latent,
/// lag, action variant) sufficiency query plus every (g^min latent, lag) necessity query (the
/// sweeps answer many at once; this is the unit of its progress).
pub fn theorem1_queries(masks: &Masks, cfg: &Theorem1Config) -> u64 {
    let h = cfg.horizon as u64;
    let t = cfg.t.map_or(h / 2, |t| t as u64);
    let kmax = h.saturating_sub(t);
    let gm = g_min(masks).len() as u64;
    let d = masks.d() as u64;
    let variants = if masks.m() == 0 { 1 } else { 2 };
    (d - gm) * kmax * variants + gm * kmax
}

/// The estimated work of [`theorem1_with`] for `cfg`, in node-and-edge visits, following how
/// the check runs (module docs, "How"): with S = (d + m + 1) + (template edges) the size of one
/// slice and n = (H + 1)·S the size of the graph, two passes of n for Z and An(Z); per
/// non-g^min latent one forward sweep of n (two with exogenous actions, and with a policy in
/// the graph one more per lag k, limited to (t + k + 1)·S); for necessity the smaller of one
/// reverse sweep per lag k = 1..=min(L, H - t) limited to (t + k + 1)·S and one forward sweep
/// per g^min latent i limited to (t + L_i + 1)·S (L_i: its shortest path to r; the first is
/// never larger, so it is the one counted); and per
/// g^min latent a witness search that stops at its witness, estimated at the slices within
/// 4·L_i + 1 of t. Every term but the last is an upper bound, and sweeps usually visit far
/// less (a chain's sweeps follow a few diagonals): measured (release, 2-core EPYC shared with
/// other builds) a d = 1000 sampled structure, 3·10⁹ by this estimate, ran in ≈ 40 s, and a
/// d = 1000 chain, 1.6·10¹⁰, in a few seconds.
pub fn theorem1_work(masks: &Masks, cfg: &Theorem1Config) -> u64 {
    let h = cfg.horizon as u64;
    let t = cfg.t.map_or(h / 2, |t| t as u64).min(h);
    let kmax = h - t;
    let (d, m) = (masks.d(), masks.m());
    let policy_edges = (0..m)
        .flat_map(|k| (0..d).map(move |j| (k, j)))
        .filter(|&(k, j)| masks.policy(k, j))
        .count() as u64;
    let slice = (d + m + 1) as u64 + masks.n_edges() as u64 + policy_edges;
    let graph = (h + 1).saturating_mul(slice);
    // Σ_{k=1..=kk} (t + k + 1)·S: sweeps limited to the slices up to t + k
    let limited = |kk: u64| (kk * (t + 1) + kk * (kk + 1) / 2).saturating_mul(slice);
    let dist = reward_distances(masks);
    let gm: Vec<u64> = dist
        .iter()
        .filter(|&&x| x != usize::MAX)
        .map(|&x| x as u64)
        .collect();
    let nonmin = (d - gm.len()) as u64;
    let policy_in_graph = !cfg.intervened && policy_edges > 0;
    let per_nonmin = match (m, policy_in_graph) {
        (0, _) => graph,
        (_, false) => graph.saturating_mul(2),
        (_, true) => graph.saturating_add(limited(kmax)),
    };
    let depth = gm.iter().copied().max().unwrap_or(0).min(kmax);
    let witnesses = gm
        .iter()
        .map(|&l| (4 * l + 1).min(h + 1).saturating_mul(slice))
        .fold(0u64, u64::saturating_add);
    // necessity: the reverse sweeps, or (when a timed forward sweep says they are cheaper)
    // one forward sweep per latent over the slices up to t + L_i. The reverse sweeps' bound
    // is never the larger: g^min is ancestrally closed, so every distance 1..=max L_i is some
    // latent's, and Σ_i min(t + L_i + 1, H + 1) ≥ Σ_{k=1..=depth} (t + k + 1).
    graph
        .saturating_mul(2)
        .saturating_add(nonmin.saturating_mul(per_nonmin))
        .saturating_add(limited(depth))
        .saturating_add(witnesses)
}

/// The work ([`theorem1_work`], summed over the forms checked) above which `adacred truth`
/// refuses to run without `--force`: 3·10¹⁰ visits, up to about 5 minutes at the slowest
/// measured rate (a d = 1000 chain or sampled structure at the default horizon is below it).
pub const THEOREM1_MAX_WORK: u64 = 30_000_000_000;

/// The slowest rate measured for [`theorem1_work`] visits (release, a d = 1000 sampled
/// structure whose sweeps cross a 2 GB graph, on a loaded 2-core EPYC), used to turn the
/// estimate into an upper bound in seconds.
pub const THEOREM1_VISITS_PER_SECOND: u64 = 100_000_000;

/// [`theorem1_with`], calling `progress(done, total)` as its queries are decided: `total` is
/// [`theorem1_queries`] (every (latent, lag, variant) query), `done` counts the queries the
/// sweeps so far have answered (a necessity latent's lags after its smallest k count as
/// answered), and reaches `total` at the end.
///
/// # Errors
/// As [`theorem1_with`].
pub fn theorem1_with_progress(
    masks: &Masks,
    cfg: &Theorem1Config,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Theorem1Report> {
    let total = theorem1_queries(masks, cfg);
    let mut done = 0u64;
    let h = cfg.horizon;
    let t = cfg.t.unwrap_or(h / 2);
    if h < 2 || t < 1 || t >= h {
        return Err(CausalError::InvalidParam {
            name: "t",
            value: format!("{t} (horizon {h})"),
            allowed: "1 ≤ t ≤ horizon - 1 (so the check has a past slice and a future reward)"
                .into(),
        });
    }
    let depth = reward_path_depth(masks);
    if h - t < depth {
        return Err(CausalError::InvalidParam {
            name: "horizon",
            value: h.to_string(),
            allowed: format!(
                "horizon - t ≥ {depth} (a g^min latent needs {depth} steps to reach r; \
                 with t = ⌊H/2⌋ use horizon ≥ {})",
                2 * depth
            ),
        });
    }
    let u = if cfg.intervened {
        Unrolled::intervened(masks, h)?
    } else {
        Unrolled::new(masks, h)?
    };
    let ti = t as i64;
    let gm = g_min(masks);
    let gm_mask = g_min_mask(masks);
    let ss = sufficient_set(masks);
    let mut cond: Vec<Var> = gm.iter().map(|&i| Var::g(i, ti)).collect();
    if cfg.form == Form::Corrected && ss.reward {
        cond.push(Var::r(ti));
    }
    let policy_reads: Vec<usize> = if cfg.intervened || !masks.has_policy() {
        Vec::new()
    } else {
        (0..masks.d())
            .filter(|&j| (0..masks.m()).any(|k| masks.policy(k, j)))
            .collect()
    };
    let assumption_holds = policy_reads.iter().all(|&j| gm_mask[j]);

    let kmax = h - t;
    let (d, m) = (masks.d(), masks.m());
    let w = d + m + 1;
    let dag = u.dag();
    let n = dag.n();
    // node numbering of `Unrolled` (first slice 0): slice s, local l -> s·w + l
    let r_at = |s: usize| s * w + d + m;
    let is_action = |v: usize| (d..d + m).contains(&(v % w));
    let mut in_cond = vec![false; n];
    for &v in &cond {
        in_cond[u.index_of(v)?] = true;
    }
    let (reach1, reach2) = cond_reach(dag, &in_cond);
    // no policy edge in the checked graph: actions are roots
    let exogenous = policy_reads.is_empty();
    let mut min_act: Option<Vec<u32>> = None;
    let mut sweep = Sweep::new();
    // every d-connected answer must come with its witness: a path of the graph from the source
    // to the target (a connection without one is an error, never a pass)
    let path_vars = |p: Vec<usize>, from: usize, to: usize| -> Result<Vec<Var>> {
        witness_path(dag, &p, from, to)?;
        Ok(p.into_iter().map(|i| u.var_at(i)).collect())
    };

    let mut tests = 0;
    let mut violations = Vec::new();
    for j in (0..d).filter(|&j| !gm_mask[j]) {
        let x = Var::g(j, ti);
        let xi = u.index_of(x)?;
        // one sweep given S_t answers every r_{t+k} of the variant without actions
        let plain = rewards_reached(
            &mut sweep,
            dag,
            xi,
            t,
            kmax,
            w,
            r_at(0),
            |v| in_cond[v],
            |v| reach1[v] != NONE,
        );
        // With exogenous actions (roots) the variant with actions a_t..a_{t+k-1} is, for
        // every k at once, the sweep that also blocks every action at slices ≥ t: a root in Z
        // only blocks (it is never a collider and An(Z ∪ {a}) = An(Z) ∪ {a}), and the actions
        // at slices ≥ t + k are never reached on the way to r_{t+k} (their children lie above
        // it, see the node limit of `dsep::sweep`). It is only needed when some r_{t+k} is
        // reached without them (a separation without them is one with them).
        let with_actions = if m > 0 && exogenous && plain.iter().any(Option::is_some) {
            rewards_reached(
                &mut sweep,
                dag,
                xi,
                t,
                kmax,
                w,
                r_at(0),
                |v| in_cond[v] || (is_action(v) && v / w >= t),
                |v| reach1[v] != NONE,
            )
        } else {
            vec![None; kmax]
        };
        for k in 1..=kmax {
            let y = Var::r(ti + k as i64);
            tests += 1;
            done += 1;
            progress(done, total);
            if let Some(p) = &plain[k - 1] {
                let w = path_vars(p.clone(), xi, r_at(t + k))?;
                violations.push(SufficiencyViolation {
                    latent: j,
                    k,
                    actions: ActionConditioning::None,
                    x,
                    y,
                    witness_text: u.format_path(&w),
                    witness: w,
                    given: cond.clone(),
                });
            }
            // with m = 0 both variants are the same query
            if m == 0 {
                continue;
            }
            let mut given = cond.clone();
            for s in ti..ti + k as i64 {
                given.extend((0..m).map(|l| Var::a(l, s)));
            }
            tests += 1;
            done += 1;
            progress(done, total);
            if exogenous {
                if let Some(p) = &with_actions[k - 1] {
                    let w = path_vars(p.clone(), xi, r_at(t + k))?;
                    violations.push(SufficiencyViolation {
                        latent: j,
                        k,
                        actions: ActionConditioning::All,
                        x,
                        y,
                        witness_text: u.format_path(&w),
                        witness: w,
                        given,
                    });
                }
                continue;
            }
            // a policy makes the actions children of latents: An(Z) grows with k, one sweep
            // per lag, limited to the slices up to t + k
            let ma = min_act.get_or_insert_with(|| min_action_slice(dag, w, d, m, t));
            let hi = t + k - 1;
            let target = r_at(t + k);
            let mut found = NONE;
            sweep.run(
                dag,
                xi,
                (t + k + 1) * w,
                |v| in_cond[v] || (is_action(v) && (t..=hi).contains(&(v / w))),
                |v| reach1[v] != NONE || (ma[v] as usize) <= hi,
                |v, s| {
                    if v == target {
                        found = s;
                        return true;
                    }
                    false
                },
            );
            if found != NONE {
                let w = path_vars(sweep.path(found), xi, target)?;
                violations.push(SufficiencyViolation {
                    latent: j,
                    k,
                    actions: ActionConditioning::All,
                    x,
                    y,
                    witness_text: u.format_path(&w),
                    witness: w,
                    given,
                });
            }
        }
    }

    // Necessity. g_{i,t} is d-connected to y = r_{t+k} given S_t \ {g_{i,t}} iff the sweep
    // from y given all of S_t reaches g_{i,t} (module docs), so one reverse sweep per lag
    // serves every i; the lag needs not exceed L_i (a directed path). A forward sweep from
    // g_{i,t} over the lags ≤ L_i serves one i (and its pred tree is the witness). Reverse
    // sweeps are cheap when the past is wide and the depth small (sampled structures), forward
    // ones when the depth is large and each i reaches little (chains): after the first reverse
    // sweep one forward sweep is timed (in states) and the rest is switched to forward sweeps
    // when their estimate is below the reverse sweeps still to come.
    let dist = reward_distances(masks);
    let anc_without = |x: usize| {
        let (reach1, reach2) = (&reach1, &reach2);
        move |v: usize| reach1[v] != NONE && (reach1[v] != x as u32 || reach2[v] != NONE)
    };
    let mut smallest = vec![0usize; d];
    let mut forward_witness: Vec<Option<Vec<usize>>> = vec![None; d];
    let forward = |sweep: &mut Sweep, i: usize| -> (Option<(usize, Vec<usize>)>, usize) {
        let xi = t * w + i;
        let (k, state) = smallest_reward_lag(
            sweep,
            dag,
            xi,
            t,
            dist[i],
            w,
            r_at(0),
            |v| in_cond[v] && v != xi,
            anc_without(xi),
        );
        let found = (state != NONE).then(|| (k, sweep.path(state)));
        (found, sweep.discovered())
    };
    let mut unresolved: Vec<usize> = gm.clone();
    let mut forward_cost: Option<usize> = None;
    let mut use_forward = false;
    let mut k = 1;
    while !unresolved.is_empty() && k <= kmax && !use_forward {
        sweep.run(
            dag,
            r_at(t + k),
            (t + k + 1) * w,
            |v| in_cond[v],
            |v| reach1[v] != NONE,
            |v, _| {
                if v / w == t && v % w < d && in_cond[v] && smallest[v % w] == 0 {
                    smallest[v % w] = k;
                }
                false
            },
        );
        let reverse_cost = sweep.discovered();
        // progress: lag k is decided for every latent still open, and a latent that reached
        // r_{t+k} needs no later lag
        done += unresolved.len() as u64;
        done += (unresolved.iter().filter(|&&i| smallest[i] != 0).count() * (kmax - k)) as u64;
        progress(done, total);
        unresolved.retain(|&i| smallest[i] == 0);
        if unresolved.is_empty() {
            break;
        }
        if forward_cost.is_none() {
            let i = unresolved[unresolved.len() - 1];
            let (found, c) = forward(&mut sweep, i);
            if let Some((ki, p)) = found {
                smallest[i] = ki;
                forward_witness[i] = Some(p);
                unresolved.pop();
                done += (kmax - k) as u64;
                progress(done, total);
            }
            forward_cost = Some(c);
        }
        let still = unresolved.iter().map(|&i| dist[i]).max().unwrap_or(k);
        let reverse_left = reverse_cost.saturating_mul(still.saturating_sub(k));
        use_forward = forward_cost
            .unwrap_or(usize::MAX)
            .saturating_mul(unresolved.len())
            < reverse_left;
        k += 1;
    }
    if use_forward {
        for &i in &unresolved {
            if let (Some((ki, p)), _) = forward(&mut sweep, i) {
                smallest[i] = ki;
                forward_witness[i] = Some(p);
            }
            done += (kmax + 1 - k) as u64;
            progress(done, total);
        }
    }
    let mut necessity = Vec::new();
    for &i in &gm {
        let x = Var::g(i, ti);
        let xi = u.index_of(x)?;
        let given: Vec<Var> = cond.iter().copied().filter(|&v| v != x).collect();
        let mut check = NecessityCheck {
            latent: i,
            given,
            k: None,
            witness: None,
            witness_text: None,
        };
        let from = if smallest[i] == 0 {
            kmax + 1
        } else {
            smallest[i]
        };
        if let Some(p) = forward_witness[i].take() {
            let w = path_vars(p, xi, r_at(t + from))?;
            check.k = Some(from);
            check.witness_text = Some(u.format_path(&w));
            check.witness = Some(w);
            necessity.push(check);
            continue;
        }
        for k in from..=kmax {
            let target = r_at(t + k);
            let mut found = NONE;
            sweep.run(
                dag,
                xi,
                (t + k + 1) * w,
                |v| in_cond[v] && v != xi,
                anc_without(xi),
                |v, s| {
                    if v == target {
                        found = s;
                        return true;
                    }
                    false
                },
            );
            if found != NONE {
                let w = path_vars(sweep.path(found), xi, target)?;
                check.k = Some(k);
                check.witness_text = Some(u.format_path(&w));
                check.witness = Some(w);
                break;
            }
        }
        // the reverse sweeps found g_{i,t} d-connected to r_{t+smallest}: the forward search
        // must find a witness at exactly that lag
        if smallest[i] != 0 && check.k != Some(smallest[i]) {
            return Err(CausalError::Internal(format!(
                "Theorem 1 necessity: g{i}@{t} is d-connected to r@{} given {} by the reverse \
                 sweep, but the witness search found {}",
                t + smallest[i],
                fmt_set(&check.given),
                check
                    .k
                    .map_or("no active path".to_string(), |k| format!("lag {k}"))
            )));
        }
        necessity.push(check);
    }
    Ok(Theorem1Report {
        form: cfg.form,
        intervened: cfg.intervened,
        horizon: h,
        t,
        g_min: gm,
        sufficient_set: ss,
        conditioning: cond,
        policy_reads,
        assumption_holds,
        sufficiency_tests: tests,
        sufficiency_violations: violations,
        necessity,
    })
}

/// Checks that `p` is a witness from `from` to `to`: non-empty, starting at `from`, ending at
/// `to`, consecutive nodes adjacent in `dag`. O(|p| · degree).
fn witness_path(dag: &Dag, p: &[usize], from: usize, to: usize) -> Result<()> {
    let ok = p.first() == Some(&from)
        && p.last() == Some(&to)
        && p.windows(2).all(|e| {
            dag.ch(e[0]).binary_search(&(e[1] as u32)).is_ok()
                || dag.ch(e[1]).binary_search(&(e[0] as u32)).is_ok()
        });
    if ok {
        Ok(())
    } else {
        Err(CausalError::Internal(format!(
            "Theorem 1: a d-connected answer from node {from} to node {to} came without a \
             witness path (got {p:?})"
        )))
    }
}

/// For every node v of the unrolled DAG, up to two distinct conditioning-set nodes among v and
/// its descendants (`NONE` where there are fewer): v ∈ An(S) iff the first is set, and
/// v ∈ An(S \ {x}) iff the first is set and is not x, or the second is set. Node order is
/// topological (slices in order; inside a slice only g → a edges, g numbered first), so one
/// pass in reverse order sees every child before its parents. O(n + e).
fn cond_reach(dag: &Dag, in_cond: &[bool]) -> (Vec<u32>, Vec<u32>) {
    let n = dag.n();
    let (mut r1, mut r2) = (vec![NONE; n], vec![NONE; n]);
    for v in (0..n).rev() {
        let (mut a, mut b) = if in_cond[v] {
            (v as u32, NONE)
        } else {
            (NONE, NONE)
        };
        for &c in dag.ch(v) {
            for e in [r1[c as usize], r2[c as usize]] {
                if b != NONE {
                    break;
                }
                if e == NONE || e == a {
                    continue;
                }
                if a == NONE {
                    a = e;
                } else {
                    b = e;
                }
            }
            if b != NONE {
                break;
            }
        }
        r1[v] = a;
        r2[v] = b;
    }
    (r1, r2)
}

/// For every node v, the earliest slice s ≥ t of an action a_{l,s} among v and its
/// descendants (`NONE` if none): v ∈ An({a_{l,s} : t ≤ s ≤ t + k - 1}) iff it is ≤ t + k - 1.
/// Same reverse topological pass as [`cond_reach`].
fn min_action_slice(dag: &Dag, w: usize, d: usize, m: usize, t: usize) -> Vec<u32> {
    let n = dag.n();
    let mut out = vec![NONE; n];
    for v in (0..n).rev() {
        let mut b = if (d..d + m).contains(&(v % w)) && v / w >= t {
            (v / w) as u32
        } else {
            NONE
        };
        for &c in dag.ch(v) {
            b = b.min(out[c as usize]);
        }
        out[v] = b;
    }
    out
}

/// One forward sweep from `xi` (a latent at slice t) given Z = `in_z` and An(Z) = `anc`,
/// returning for k = 1..=kmax the witness to r_{t+k} when it is reached (`r0` is the index of
/// r_0; slice s is `w` nodes further).
#[allow(clippy::too_many_arguments)]
fn rewards_reached(
    sweep: &mut Sweep,
    dag: &Dag,
    xi: usize,
    t: usize,
    kmax: usize,
    w: usize,
    r0: usize,
    in_z: impl Fn(usize) -> bool,
    anc: impl Fn(usize) -> bool,
) -> Vec<Option<Vec<usize>>> {
    let mut first = vec![NONE; kmax + 1];
    let mut left = kmax;
    sweep.run(dag, xi, dag.n(), in_z, anc, |v, s| {
        if v % w == r0 && v / w > t && first[v / w - t] == NONE {
            first[v / w - t] = s;
            left -= 1;
            return left == 0;
        }
        false
    });
    (1..=kmax)
        .map(|k| (first[k] != NONE).then(|| sweep.path(first[k])))
        .collect()
}

/// One forward sweep from `xi` (a latent at slice t) over the slices up to t + `kk`, given Z =
/// `in_z` and An(Z) = `anc`: the smallest lag k ≤ `kk` with r_{t+k} reached and the state it
/// was first reached in. The caller knows that r_{t+kk} is reached (a directed path); the sweep
/// stops as soon as r_{t+1} is.
#[allow(clippy::too_many_arguments)]
fn smallest_reward_lag(
    sweep: &mut Sweep,
    dag: &Dag,
    xi: usize,
    t: usize,
    kk: usize,
    w: usize,
    r0: usize,
    in_z: impl Fn(usize) -> bool,
    anc: impl Fn(usize) -> bool,
) -> (usize, u32) {
    let mut best = (usize::MAX, NONE);
    sweep.run(dag, xi, (t + kk + 1) * w, in_z, anc, |v, s| {
        if v % w == r0 && v / w > t && v / w - t < best.0 {
            best = (v / w - t, s);
            return best.0 == 1;
        }
        false
    });
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_connection_without_a_witness_path_is_an_error() {
        // 0 → 1 → 2, 3 → 2
        let dag = Dag::new(4, &[(0, 1), (1, 2), (3, 2)]).unwrap();
        assert!(witness_path(&dag, &[0, 1, 2], 0, 2).is_ok());
        assert!(witness_path(&dag, &[2, 1, 0], 2, 0).is_ok());
        assert!(witness_path(&dag, &[0, 1, 2, 3], 0, 3).is_ok());
        for (p, from, to) in [
            (&[][..], 0, 2),        // no witness at all
            (&[0, 2][..], 0, 2),    // 0 and 2 are not adjacent
            (&[1, 2][..], 0, 2),    // does not start at the source
            (&[0, 1][..], 0, 2),    // does not end at the target
            (&[0, 1, 3][..], 0, 3), // 1 and 3 are not adjacent
        ] {
            let e = witness_path(&dag, p, from, to).unwrap_err();
            assert!(
                matches!(e, CausalError::Internal(ref s) if s.contains("without a witness")),
                "{e}"
            );
        }
    }
}
