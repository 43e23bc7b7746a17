//! proptest strategies for structures (masks), generic weights (linear-Gaussian SEMs), random
//! DAGs with disjoint query sets, and horizons — with named size constants.
//!
//! **Shrinking.** Every strategy draws its bits from fixed-size pools (`MAX_D × MAX_D` for
//! `g_to_g`, and so on) and *then* cuts out the top-left d × d (d × m, …) corner. So shrinking
//! lowers d and m without re-drawing the pattern, and turns single edges off (a `true` bit
//! shrinks to `false`): a failing case shrinks to few latents and few edges, which
//! [`describe`] prints as an edge list (`d=2 m=0: g0→g1, g0→r, r→g0`). Weights shrink toward
//! the smallest allowed magnitude, never toward 0.
//!
//! **Case counts.** [`config`] reads `PROPTEST_CASES` (default per call site) and fixes the
//! RNG seed ([`DEFAULT_SEED`], or `PROPTEST_RNG_SEED` when set), so CI runs are reproducible.
//!
//! **No silent drops.** [`sems`] never drops a case: a generated system that
//! `LinearGaussianSem::new` refuses fails the property. The only rejections are the filters
//! that keep a structure inside its requested space ([`masks`]: feedback into g^min, a policy
//! reading a non-minimal latent) and the empty-X/Y filter of [`dag_queries`]; proptest counts
//! them and fails the run when they exceed the configuration's `max_global_rejects` (1024), so
//! they are bounded. Every property also asserts the regimes it met
//! ([`crate::coverage::Coverage`]).

use std::fmt;
use std::ops::RangeInclusive;

use adacred_causal::graph::Dag;
use adacred_causal::{
    LinearGaussianSem, LinearGaussianSemData, Masks, MasksData, default_horizon, g_min_mask,
    reward_path_depth,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

/// Largest number of latents generated.
pub const MAX_D: usize = 8;
/// Largest number of action dimensions generated.
pub const MAX_M: usize = 2;
/// Probability that a possible edge is present (before cutting to d, m).
pub const EDGE_PROB: f64 = 0.3;
/// Probability that a latent is rendered in the observation (`g_to_o`).
pub const OBS_PROB: f64 = 0.5;
/// Smallest drawn weight magnitude (before the stability scaling).
pub const W_MIN: f64 = 0.5;
/// Largest drawn weight magnitude.
pub const W_MAX: f64 = 1.0;
/// Every row of the augmented transition matrix A = [[W_gg, w_rg], [w_grᵀ, 0]] is scaled to an
/// absolute row sum ≤ this, so ‖A‖_∞ < 1 and the dynamics are stable (ρ(A) ≤ ‖A‖_∞).
pub const ROW_SUM: f64 = 0.9;
/// Weights are bounded away from 0: |w| ≥ `W_MIN · ROW_SUM / (MAX_D + 1)` = 0.05 after scaling
/// (a row has at most d + 1 ≤ 9 parents).
pub const WEIGHT_FLOOR: f64 = W_MIN * ROW_SUM / (MAX_D as f64 + 1.0);
/// Fixed proptest RNG seed used when `PROPTEST_RNG_SEED` is not set (reproducible CI).
pub const DEFAULT_SEED: u64 = 0x00AD_ACED;

/// Number of cases: `PROPTEST_CASES` when set (and a positive integer), else `default`.
pub fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.trim().parse::<u32>().ok())
        .filter(|&c| c > 0)
        .unwrap_or(default)
}

/// A proptest configuration with [`cases`]`(default_cases)`, a fixed seed and no regression
/// files (every failure is printed with its shrunk input instead).
pub fn config(default_cases: u32) -> Config {
    let base = Config::default();
    let rng_seed = match base.rng_seed {
        RngSeed::Random => RngSeed::Fixed(DEFAULT_SEED),
        s => s,
    };
    Config {
        cases: cases(default_cases),
        failure_persistence: None,
        rng_seed,
        ..base
    }
}

/// Whether r → g edges are generated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feedback {
    /// No r → g edge at all.
    Without,
    /// Random r → g edges.
    Any,
    /// At least one r → g edge into g^min (the case of erratum E1).
    IntoGMin,
}

/// How actions are generated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Actions {
    /// Exogenous actions: no policy block.
    Exogenous,
    /// A behavior policy that reads only g^min latents (the assumption of Theorem 1: it reads
    /// only S_t).
    ReadsGMin,
    /// A behavior policy reading any latents.
    ReadsAny,
    /// A behavior policy reading at least one non-minimal latent (erratum E2).
    ReadsNonMinimal,
}

/// The space of generated structures.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MaskSpace {
    /// Range of d (within 1..=`MAX_D`).
    pub d: RangeInclusive<usize>,
    /// Range of m (within 0..=`MAX_M`).
    pub m: RangeInclusive<usize>,
    /// r → g edges.
    pub feedback: Feedback,
    /// Actions.
    pub actions: Actions,
    /// Whether `g_to_o` is random (`true`) or all 0 (`false`: "observation edges aside").
    pub observations: bool,
}

impl Default for MaskSpace {
    /// d ∈ 1..=8, m ∈ 0..=2, random r → g edges, exogenous actions, random observation edges.
    fn default() -> Self {
        MaskSpace {
            d: 1..=MAX_D,
            m: 0..=MAX_M,
            feedback: Feedback::Any,
            actions: Actions::Exogenous,
            observations: true,
        }
    }
}

impl MaskSpace {
    /// Sets the range of d.
    pub fn d(mut self, d: RangeInclusive<usize>) -> Self {
        self.d = d;
        self
    }
    /// Sets the range of m.
    pub fn m(mut self, m: RangeInclusive<usize>) -> Self {
        self.m = m;
        self
    }
    /// Sets the r → g mode.
    pub fn feedback(mut self, f: Feedback) -> Self {
        self.feedback = f;
        self
    }
    /// Sets the action mode (policy modes force m ≥ 1).
    pub fn actions(mut self, a: Actions) -> Self {
        self.actions = a;
        if a != Actions::Exogenous && *self.m.start() == 0 {
            self.m = 1..=(*self.m.end()).max(1);
        }
        self
    }
    /// No observation edges (`g_to_o` = 0).
    pub fn without_observations(mut self) -> Self {
        self.observations = false;
        self
    }
}

/// Generated masks; `Debug` prints [`describe`] so shrunk failures are readable.
#[derive(Clone, PartialEq, Eq)]
pub struct Structure(pub Masks);

impl fmt::Debug for Structure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&describe(&self.0))
    }
}

impl std::ops::Deref for Structure {
    type Target = Masks;
    fn deref(&self) -> &Masks {
        &self.0
    }
}

/// One line per structure: `d=2 m=1: g0→g1, a0→g1, g0→r, r→g0 | policy g1→a0 | obs g0`.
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
    for i in 0..d {
        if m.g_to_r(i) {
            e.push(format!("g{i}→r"));
        }
    }
    for k in 0..mm {
        if m.a_to_r(k) {
            e.push(format!("a{k}→r"));
        }
    }
    for i in 0..d {
        if m.r_to_g(i) {
            e.push(format!("r→g{i}"));
        }
    }
    let mut s = format!(
        "d={d} m={mm}: {}",
        if e.is_empty() {
            "no edges".to_string()
        } else {
            e.join(", ")
        }
    );
    if m.has_policy() {
        let p: Vec<String> = (0..mm)
            .flat_map(|k| (0..d).filter(move |&j| m.policy(k, j)).map(move |j| (j, k)))
            .map(|(j, k)| format!("g{j}→a{k}"))
            .collect();
        s.push_str(&format!(
            " | policy {}",
            if p.is_empty() {
                "reads nothing".into()
            } else {
                p.join(", ")
            }
        ));
    }
    let o: Vec<String> = (0..d)
        .filter(|&i| m.g_to_o(i))
        .map(|i| format!("g{i}"))
        .collect();
    if !o.is_empty() {
        s.push_str(&format!(" | obs {}", o.join(",")));
    }
    s
}

fn bits(n: usize, p: f64) -> impl Strategy<Value = Vec<bool>> {
    proptest::collection::vec(proptest::bool::weighted(p), n)
}

/// Raw bit pools of the largest size; cut to (d, m) by [`build`].
type Pools = (
    (usize, usize),
    (Vec<bool>, Vec<bool>, Vec<bool>),
    (Vec<bool>, Vec<bool>, Vec<bool>, Vec<bool>),
);

fn build(space: &MaskSpace, pools: &Pools) -> Masks {
    let ((d, m), (gg, ag, rg), (gr, ar, go, pol)) = pools;
    let (d, m) = (*d, *m);
    let row = |v: &[bool], i: usize, cols: usize| -> Vec<i64> {
        (0..cols)
            .map(|j| v[i * MAX_D.max(MAX_M) + j] as i64)
            .collect()
    };
    let data = MasksData {
        g_to_g: (0..d).map(|i| row(gg, i, d)).collect(),
        a_to_g: (0..d).map(|i| row(ag, i, m)).collect(),
        r_to_g: (0..d)
            .map(|i| (space.feedback != Feedback::Without && rg[i]) as i64)
            .collect(),
        g_to_r: (0..d).map(|i| gr[i] as i64).collect(),
        a_to_r: (0..m).map(|k| ar[k] as i64).collect(),
        g_to_o: (0..d)
            .map(|i| (space.observations && go[i]) as i64)
            .collect(),
        policy: None,
    };
    let mut masks = Masks::new(data).expect("shapes are consistent by construction");
    if space.actions != Actions::Exogenous && m > 0 {
        let gm = g_min_mask(&masks);
        for k in 0..m {
            for j in 0..d {
                let on = pol[k * MAX_D + j] && (space.actions != Actions::ReadsGMin || gm[j]);
                masks
                    .set_policy(k, j, on)
                    .expect("indices are in range by construction");
            }
        }
    }
    masks
}

fn accepts(space: &MaskSpace, m: &Masks) -> bool {
    let gm = g_min_mask(m);
    let feedback_ok = match space.feedback {
        Feedback::IntoGMin => (0..m.d()).any(|i| m.r_to_g(i) && gm[i]),
        _ => true,
    };
    let actions_ok = match space.actions {
        Actions::ReadsNonMinimal => {
            (0..m.m()).any(|k| (0..m.d()).any(|j| m.policy(k, j) && !gm[j]))
        }
        _ => true,
    };
    feedback_ok && actions_ok
}

/// Masks from `space` (see the module docs for shrinking).
pub fn masks(space: MaskSpace) -> impl Strategy<Value = Structure> {
    let w = MAX_D.max(MAX_M);
    let pools = (
        (space.d.clone(), space.m.clone()),
        (
            bits(MAX_D * w, EDGE_PROB),
            bits(MAX_D * w, EDGE_PROB),
            bits(MAX_D, EDGE_PROB),
        ),
        (
            bits(MAX_D, EDGE_PROB + 0.1),
            bits(MAX_M, 0.5),
            bits(MAX_D, OBS_PROB),
            bits(MAX_M * MAX_D, 0.4),
        ),
    );
    let sp = space.clone();
    pools
        .prop_map(move |p| build(&sp, &p))
        .prop_filter("structure outside the requested space", move |m| {
            accepts(&space, m)
        })
        .prop_map(Structure)
}

/// Masks with a horizon H ∈ [max(2, 2·depth), [`default_horizon`]]: t = ⌊H/2⌋ leaves the
/// `reward_path_depth` future slices necessity needs; shrinks toward the shortest.
pub fn masks_and_horizon(space: MaskSpace) -> impl Strategy<Value = (Structure, usize)> {
    masks(space).prop_flat_map(|s| {
        let lo = (2 * reward_path_depth(&s)).max(2);
        let hi = default_horizon(&s).max(lo);
        (Just(s), lo..=hi)
    })
}

/// A generic stable linear-Gaussian SEM on generated masks.
#[derive(Clone)]
pub struct SemCase {
    /// The structure (support of the weights).
    pub structure: Structure,
    /// The SEM.
    pub sem: LinearGaussianSem,
}

impl fmt::Debug for SemCase {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.sem.to_data();
        write!(
            f,
            "{:?}\n  g_to_g {:?}\n  a_to_g {:?}\n  r_to_g {:?}\n  g_to_r {:?}\n  a_to_r {:?}",
            self.structure, p.g_to_g, p.a_to_g, p.r_to_g, p.g_to_r, p.a_to_r
        )
    }
}

/// Weights on `masks`: magnitude from the pool in [`W_MIN`, `W_MAX`], sign from the pool; then
/// every row of the augmented A scaled to absolute sum ≤ [`ROW_SUM`]. Noise variances 1,
/// identity action covariance. The policy block is ignored (the SEM's actions are exogenous).
///
/// # Errors
/// ‖A‖_∞ ≤ 0.9 makes every system stable, so an error is a numerical failure of
/// [`LinearGaussianSem::new`] (its spectral radius falls back to Gelfand's formula where the
/// Schur iteration stalls, e.g. on a nilpotent A such as g0 → g1 → r, so none is expected);
/// [`sems_with`] fails the test on one.
pub fn sem_on(
    masks: &Masks,
    mags: &[f64],
    signs: &[bool],
) -> Result<LinearGaussianSem, adacred_causal::CausalError> {
    let (d, m) = (masks.d(), masks.m());
    let mut next = 0usize;
    let mut w = |on: bool| -> f64 {
        let v = if on {
            let s = if signs[next % signs.len()] { 1.0 } else { -1.0 };
            s * mags[next % mags.len()]
        } else {
            0.0
        };
        next += 1;
        v
    };
    let mut g_to_g: Vec<Vec<f64>> = (0..d)
        .map(|i| (0..d).map(|j| w(masks.g_to_g(i, j))).collect())
        .collect();
    let a_to_g: Vec<Vec<f64>> = (0..d)
        .map(|i| (0..m).map(|k| w(masks.a_to_g(i, k))).collect())
        .collect();
    let mut r_to_g: Vec<f64> = (0..d).map(|i| w(masks.r_to_g(i))).collect();
    let mut g_to_r: Vec<f64> = (0..d).map(|i| w(masks.g_to_r(i))).collect();
    let a_to_r: Vec<f64> = (0..m).map(|k| w(masks.a_to_r(k))).collect();
    for (row, rg) in g_to_g.iter_mut().zip(r_to_g.iter_mut()) {
        let s: f64 = row.iter().map(|x| x.abs()).sum::<f64>() + rg.abs();
        if s > ROW_SUM {
            row.iter_mut().for_each(|x| *x *= ROW_SUM / s);
            *rg *= ROW_SUM / s;
        }
    }
    let s: f64 = g_to_r.iter().map(|x| x.abs()).sum();
    if s > ROW_SUM {
        g_to_r.iter_mut().for_each(|x| *x *= ROW_SUM / s);
    }
    let data = LinearGaussianSemData {
        g_to_g,
        a_to_g,
        r_to_g,
        g_to_r,
        a_to_r,
        noise_g: vec![1.0; d],
        noise_r: 1.0,
        action_cov: None,
    };
    LinearGaussianSem::new(data)
}

/// Number of weights a structure can need at most (pool size for [`sems`]).
pub const WEIGHT_POOL: usize = MAX_D * MAX_D + 2 * MAX_D * MAX_M + 2 * MAX_D + MAX_M;

/// Generic stable linear-Gaussian SEMs on masks from `space` (exogenous actions: the policy
/// block of `space` is dropped), magnitudes in [`W_MIN`, `W_MAX`].
///
/// # Panics
/// (Failing the property that draws it) if [`LinearGaussianSem::new`] refuses a generated
/// system: every generated system is stable, so no case is ever dropped.
pub fn sems(space: MaskSpace) -> impl Strategy<Value = SemCase> {
    sems_with(space, W_MIN, W_MAX)
}

/// As [`sems`] with magnitudes drawn from [lo, hi] (weak edges: small faithfulness margins).
///
/// # Panics
/// If not 0 < lo ≤ hi.
pub fn sems_with(space: MaskSpace, lo: f64, hi: f64) -> impl Strategy<Value = SemCase> {
    assert!(
        lo > 0.0 && lo <= hi,
        "weight range must satisfy 0 < lo <= hi"
    );
    (
        masks(space),
        proptest::collection::vec(lo..=hi, WEIGHT_POOL),
        proptest::collection::vec(any::<bool>(), WEIGHT_POOL),
    )
        .prop_map(|(s, mags, signs)| {
            let mut m = s.0.clone();
            m.clear_policy();
            // no silent drop: a stable system that does not build is a bug of the SEM code
            let sem = sem_on(&m, &mags, &signs).unwrap_or_else(|e| {
                panic!(
                    "LinearGaussianSem::new failed on a stable generated system ({}): {e}",
                    describe(&m)
                )
            });
            SemCase {
                structure: Structure(m),
                sem,
            }
        })
}

/// Largest DAG generated by [`dag_queries`].
pub const MAX_DAG_N: usize = 8;

/// A random DAG with four disjoint node sets X, Y (non-empty), Z, W for axiom checks.
#[derive(Clone)]
pub struct DagQuery {
    /// The DAG (edges i → j only for i < j: index order is a topological order).
    pub dag: Dag,
    /// Edge list.
    pub edges: Vec<(usize, usize)>,
    /// X.
    pub x: Vec<usize>,
    /// Y.
    pub y: Vec<usize>,
    /// Z.
    pub z: Vec<usize>,
    /// W.
    pub w: Vec<usize>,
}

impl fmt::Debug for DagQuery {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "n={} edges {:?}; X {:?} Y {:?} Z {:?} W {:?}",
            self.dag.n(),
            self.edges,
            self.x,
            self.y,
            self.z,
            self.w
        )
    }
}

/// DAGs on 2..=[`MAX_DAG_N`] nodes (edge probability `p` per forward pair) with each node
/// labelled X, Y, Z, W or none.
pub fn dag_queries(p: f64) -> impl Strategy<Value = DagQuery> {
    (
        2..=MAX_DAG_N,
        bits(MAX_DAG_N * MAX_DAG_N, p),
        proptest::collection::vec(0u8..5, MAX_DAG_N),
    )
        .prop_filter_map("X and Y must be non-empty", |(n, e, labels)| {
            let edges: Vec<(usize, usize)> = (0..n)
                .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
                .filter(|&(i, j)| e[i * MAX_DAG_N + j])
                .collect();
            let set = |l: u8| -> Vec<usize> { (0..n).filter(|&i| labels[i] == l).collect() };
            let (x, y, z, w) = (set(1), set(2), set(3), set(4));
            if x.is_empty() || y.is_empty() {
                return None;
            }
            // edges i → j with i < j only: acyclic by construction
            let dag = Dag::new(n, &edges).expect("forward edges form a DAG");
            Some(DagQuery {
                dag,
                edges,
                x,
                y,
                z,
                w,
            })
        })
}
