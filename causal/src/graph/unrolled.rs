//! The DBN unrolled over slices `0..=H`: one node per [`Var`] at absolute time.
//!
//! Edges (docs/THEORY.md, Definitions), for every slice t ≥ 1 and the masks' entries:
//! g_{j,t-1} → g_{i,t} (`g_to_g[i][j]`), a_{k,t-1} → g_{i,t} (`a_to_g[i][k]`),
//! r_{t-1} → g_{i,t} (`r_to_g[i]`), g_{i,t-1} → r_t (`g_to_r[i]`), a_{k,t-1} → r_t
//! (`a_to_r[k]`); and in every slice t ≥ 0 the behavior-policy edges g_{j,t} → a_{k,t}
//! (`policy[k][j]`), unless the graph is the mutilated do(a) graph. Without policy edges the
//! actions are exogenous roots.
//!
//! **Slice 0** is the initial condition: its latents, actions and r_0 have no parents (except
//! policy edges inside slice 0). **r_0 is kept as a root** with its template out-edges
//! r_0 → g_{i,1}, so every slice t ≥ 1 has the same parents as in the stationary template. In
//! generated data r_0 is the constant 0, so those edges carry no dependence: the graph is then
//! a valid independence map of the data with extra edges at slice 1 (every d-separation it
//! reports holds in the data; near slice 0 it may report a connection through a fork
//! g_{i,1} ← r_0 → g_{l,1} that the data lack). Only paths that reach r_0 are affected; the
//! Theorem 1 check ([`crate::theorem1()`]) and the d-separation oracle place their queries
//! far from slice 0. Condition on r_0 to remove its forks.
//!
//! Node numbering: `(t - first) · (d + m + 1) + local`, with local = i for g_i, d + k for a_k
//! and d + m for r.

use petgraph::graph::{DiGraph, NodeIndex};

use crate::dsep::{self, DsepGraph, DsepResult, Method};
use crate::error::{CausalError, Result};
use crate::graph::Dag;
use crate::masks::Masks;
use crate::var::{Node, Var};

/// Largest number of nodes an unrolled graph may have.
pub const MAX_UNROLLED_NODES: usize = 1 << 26;

/// The edges of the two-slice template: (parent, child) with the parent at relative time -1
/// or 0 and the child at 0. Policy edges only when `with_policy`.
pub(crate) fn template_edges(masks: &Masks, with_policy: bool) -> Vec<(Var, Var)> {
    let (d, m) = (masks.d(), masks.m());
    let mut e = Vec::new();
    for i in 0..d {
        for j in 0..d {
            if masks.g_to_g(i, j) {
                e.push((Var::g(j, -1), Var::g(i, 0)));
            }
        }
        for k in 0..m {
            if masks.a_to_g(i, k) {
                e.push((Var::a(k, -1), Var::g(i, 0)));
            }
        }
        if masks.r_to_g(i) {
            e.push((Var::r(-1), Var::g(i, 0)));
        }
        if masks.g_to_r(i) {
            e.push((Var::g(i, -1), Var::r(0)));
        }
    }
    for k in 0..m {
        if masks.a_to_r(k) {
            e.push((Var::a(k, -1), Var::r(0)));
        }
    }
    if with_policy {
        for k in 0..m {
            for j in 0..d {
                if masks.policy(k, j) {
                    e.push((Var::g(j, 0), Var::a(k, 0)));
                }
            }
        }
    }
    e
}

/// The DAG of a latent MDP unrolled over the slices `first..=last`, nodes named by [`Var`].
///
/// ```
/// use adacred_causal::{Masks, Var};
/// use adacred_causal::graph::Unrolled;
/// // E1's minimal case: g0 -> r, r -> g0, g0 -> g1
/// let mut m = Masks::empty(2, 0).unwrap();
/// m.set_g_to_r(0, true).unwrap();
/// m.set_r_to_g(0, true).unwrap();
/// m.set_g_to_g(1, 0, true).unwrap();
/// let u = Unrolled::new(&m, 6).unwrap();
/// // g^min_3 = {g0@3} alone leaves g1@3 connected to r@5 ...
/// let r = u.d_separated(&[Var::g(1, 3)], &[Var::r(5)], &[Var::g(0, 3)]).unwrap();
/// assert!(!r.separated);
/// assert_eq!(u.format_path(&r.witness.unwrap()), "g1@3 ← g0@2 → r@3 → g0@4 → r@5");
/// // ... and adding r_3 (S_t of corrected Theorem 1) blocks it
/// let s = u.d_separated(&[Var::g(1, 3)], &[Var::r(5)], &[Var::g(0, 3), Var::r(3)]).unwrap();
/// assert!(s.separated);
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unrolled {
    d: usize,
    m: usize,
    first: i64,
    last: i64,
    intervened: bool,
    dag: Dag,
}

impl Unrolled {
    /// The observational graph over slices `0..=horizon` (policy edges included when the
    /// masks have them).
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] (`horizon`) if the graph would exceed
    /// [`MAX_UNROLLED_NODES`] nodes.
    pub fn new(masks: &Masks, horizon: usize) -> Result<Self> {
        Self::build(masks, 0, horizon, false)
    }

    /// The mutilated graph of do(a) over slices `0..=horizon`: every policy edge removed, so
    /// every action is an exogenous root (erratum E2).
    ///
    /// # Errors
    /// As [`Unrolled::new`].
    pub fn intervened(masks: &Masks, horizon: usize) -> Result<Self> {
        Self::build(masks, 0, horizon, true)
    }

    /// The graph over slices `first..=first + horizon` (e.g. `first = -1, horizon = 1` is the
    /// two-slice template); `intervened` removes the policy edges.
    ///
    /// # Errors
    /// As [`Unrolled::new`].
    pub fn with_first_slice(
        masks: &Masks,
        first: i64,
        horizon: usize,
        intervened: bool,
    ) -> Result<Self> {
        Self::build(masks, first, horizon, intervened)
    }

    fn build(masks: &Masks, first: i64, horizon: usize, intervened: bool) -> Result<Self> {
        let (d, m) = (masks.d(), masks.m());
        let w = d + m + 1;
        let too_big = || CausalError::InvalidParam {
            name: "horizon",
            value: horizon.to_string(),
            allowed: format!(
                "(horizon + 1) · (d + m + 1) ≤ {MAX_UNROLLED_NODES} nodes (d + m + 1 = {w})"
            ),
        };
        let slices = horizon.checked_add(1).ok_or_else(too_big)?;
        let n = slices.checked_mul(w).ok_or_else(too_big)?;
        if n > MAX_UNROLLED_NODES {
            return Err(too_big());
        }
        let last = first + horizon as i64;
        let local = |v: Node| match v {
            Node::Latent(i) => i,
            Node::Action(k) => d + k,
            Node::Reward => d + m,
        };
        let tmpl = template_edges(masks, masks.has_policy() && !intervened);
        let mut edges = Vec::with_capacity(tmpl.len() * slices);
        for s in 0..slices {
            for &(p, c) in &tmpl {
                // p.time is -1 or 0 relative to the child's slice s
                let ps = s as i64 + p.time;
                if ps < 0 {
                    continue;
                }
                edges.push((
                    (ps as usize * w + local(p.node)) as u32,
                    (s * w + local(c.node)) as u32,
                ));
            }
        }
        // n ≤ MAX_UNROLLED_NODES < MAX_DAG_NODES fits u32; template edges join distinct nodes
        let dag = Dag::from_pairs(n, edges)?;
        Ok(Unrolled {
            d,
            m,
            first,
            last,
            intervened,
            dag,
        })
    }

    /// Number of latents d.
    pub fn d(&self) -> usize {
        self.d
    }
    /// Number of action dimensions m.
    pub fn m(&self) -> usize {
        self.m
    }
    /// Time of the first slice (0 for [`Unrolled::new`]).
    pub fn first_time(&self) -> i64 {
        self.first
    }
    /// Time of the last slice (H for [`Unrolled::new`]).
    pub fn last_time(&self) -> i64 {
        self.last
    }
    /// The horizon H: number of slices minus one.
    pub fn horizon(&self) -> usize {
        (self.last - self.first) as usize
    }
    /// Whether this is the mutilated do(a) graph (no policy edges).
    pub fn is_intervened(&self) -> bool {
        self.intervened
    }
    /// Number of nodes, (H + 1)(d + m + 1).
    pub fn n_nodes(&self) -> usize {
        self.dag.n()
    }
    /// The underlying compact DAG (node numbering in the module docs).
    pub fn dag(&self) -> &Dag {
        &self.dag
    }

    fn width(&self) -> usize {
        self.d + self.m + 1
    }

    /// Whether `v` is a node of this graph.
    pub fn contains(&self, v: Var) -> bool {
        self.index_of(v).is_ok()
    }

    /// DAG index of `v`.
    ///
    /// # Errors
    /// [`CausalError::UnknownVariable`] naming `v` and why (index ≥ d or m, time outside the
    /// slices).
    pub fn index_of(&self, v: Var) -> Result<usize> {
        let local = match v.node {
            Node::Latent(i) if i < self.d => i,
            Node::Latent(i) => {
                return Err(CausalError::UnknownVariable {
                    var: v,
                    why: format!("latent index {i} >= d = {}", self.d),
                });
            }
            Node::Action(k) if k < self.m => self.d + k,
            Node::Action(k) => {
                return Err(CausalError::UnknownVariable {
                    var: v,
                    why: format!("action index {k} >= m = {}", self.m),
                });
            }
            Node::Reward => self.d + self.m,
        };
        if v.time < self.first || v.time > self.last {
            return Err(CausalError::UnknownVariable {
                var: v,
                why: format!(
                    "time {} is outside the unrolled slices {}..={}",
                    v.time, self.first, self.last
                ),
            });
        }
        Ok((v.time - self.first) as usize * self.width() + local)
    }

    /// The variable at DAG index `i` (for `i < n_nodes()`).
    pub fn var_at(&self, i: usize) -> Var {
        let w = self.width();
        let time = self.first + (i / w) as i64;
        let l = i % w;
        let node = if l < self.d {
            Node::Latent(l)
        } else if l < self.d + self.m {
            Node::Action(l - self.d)
        } else {
            Node::Reward
        };
        Var { node, time }
    }

    /// All variables, slice by slice (g_0..g_{d-1}, a_0..a_{m-1}, r in each slice).
    pub fn vars(&self) -> impl Iterator<Item = Var> + '_ {
        (0..self.n_nodes()).map(|i| self.var_at(i))
    }

    /// The variables of slice `t` (empty if `t` is outside the graph).
    pub fn slice(&self, t: i64) -> Vec<Var> {
        if t < self.first || t > self.last {
            return Vec::new();
        }
        let mut v: Vec<Var> = (0..self.d).map(|i| Var::g(i, t)).collect();
        v.extend((0..self.m).map(|k| Var::a(k, t)));
        v.push(Var::r(t));
        v
    }

    /// All edges (parent, child), sorted by node index.
    pub fn edges(&self) -> Vec<(Var, Var)> {
        self.dag
            .edges()
            .map(|(u, v)| (self.var_at(u), self.var_at(v)))
            .collect()
    }

    /// Whether `u → v` is an edge (false for unknown variables).
    pub fn has_edge(&self, u: Var, v: Var) -> bool {
        match (self.index_of(u), self.index_of(v)) {
            (Ok(a), Ok(b)) => self.dag.has_edge(a, b),
            _ => false,
        }
    }

    /// Parents of `v`.
    ///
    /// # Errors
    /// [`CausalError::UnknownVariable`].
    pub fn parents(&self, v: Var) -> Result<Vec<Var>> {
        let i = self.index_of(v)?;
        Ok(self.dag.parents(i).map(|p| self.var_at(p)).collect())
    }

    /// Children of `v`.
    ///
    /// # Errors
    /// [`CausalError::UnknownVariable`].
    pub fn children(&self, v: Var) -> Result<Vec<Var>> {
        let i = self.index_of(v)?;
        Ok(self.dag.children(i).map(|c| self.var_at(c)).collect())
    }

    /// The graph as a petgraph `DiGraph` with [`Var`] node weights (node index = DAG index).
    pub fn to_petgraph(&self) -> DiGraph<Var, ()> {
        let mut g = DiGraph::with_capacity(self.n_nodes(), self.dag.n_edges());
        for v in self.vars() {
            g.add_node(v);
        }
        for (u, v) in self.dag.edges() {
            g.add_edge(NodeIndex::new(u), NodeIndex::new(v), ());
        }
        g
    }

    /// X ⟂ Y | Z by the linear-time Bayes ball, with a witness active path when d-connected.
    ///
    /// # Errors
    /// [`CausalError::UnknownVariable`] for a variable not in the graph;
    /// [`CausalError::InvalidQuery`] for an empty X or Y or overlapping sets.
    pub fn d_separated(&self, x: &[Var], y: &[Var], z: &[Var]) -> Result<DsepResult<Var>> {
        dsep::bayes_ball::d_separated(self, x, y, z)
    }

    /// X ⟂ Y | Z by the chosen implementation (for cross-checks).
    ///
    /// # Errors
    /// As [`Unrolled::d_separated`]; [`Method::Paths`] also fails on its step budget.
    pub fn d_separated_with(
        &self,
        method: Method,
        x: &[Var],
        y: &[Var],
        z: &[Var],
    ) -> Result<DsepResult<Var>> {
        dsep::d_separated_with(self, method, x, y, z)
    }

    /// Checks that `path` is an active path given `z` ([`dsep::check_active_path`]).
    ///
    /// # Errors
    /// [`CausalError::InvalidQuery`] naming the first defect.
    pub fn check_active_path(&self, path: &[Var], z: &[Var]) -> Result<()> {
        dsep::check_active_path(self, path, z)
    }

    /// Formats a path with its edge directions: `g1@3 ← g0@2 → r@3`
    /// (`-` between non-adjacent nodes).
    pub fn format_path(&self, path: &[Var]) -> String {
        let mut s = String::new();
        for (p, v) in path.iter().enumerate() {
            if p > 0 {
                let u = path[p - 1];
                let arrow = if self.has_edge(u, *v) {
                    " → "
                } else if self.has_edge(*v, u) {
                    " ← "
                } else {
                    " - "
                };
                s.push_str(arrow);
            }
            s.push_str(&v.to_string());
        }
        s
    }
}

impl DsepGraph for Unrolled {
    type Node = Var;
    fn dag(&self) -> &Dag {
        &self.dag
    }
    fn index(&self, node: Var) -> Result<usize> {
        self.index_of(node)
    }
    fn node(&self, i: usize) -> Var {
        self.var_at(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn masks() -> Masks {
        let mut m = Masks::empty(2, 1).unwrap();
        m.set_g_to_g(0, 0, true).unwrap();
        m.set_g_to_g(1, 0, true).unwrap();
        m.set_a_to_g(1, 0, true).unwrap();
        m.set_r_to_g(0, true).unwrap();
        m.set_g_to_r(0, true).unwrap();
        m.set_a_to_r(0, true).unwrap();
        m.set_policy(0, 1, true).unwrap();
        m
    }

    #[test]
    fn edges_follow_the_masks_and_slice_zero_is_a_root_slice() {
        let m = masks();
        let u = Unrolled::new(&m, 3).unwrap();
        assert_eq!(u.n_nodes(), 4 * 4);
        for t in 1..=3 {
            let mut pa = u.parents(Var::g(1, t)).unwrap();
            pa.sort();
            assert_eq!(pa, vec![Var::g(0, t - 1), Var::a(0, t - 1)]);
            let mut pa = u.parents(Var::r(t)).unwrap();
            pa.sort();
            assert_eq!(pa, vec![Var::g(0, t - 1), Var::a(0, t - 1)]);
            assert!(u.has_edge(Var::r(t - 1), Var::g(0, t)));
        }
        for t in 0..=3 {
            assert_eq!(u.parents(Var::a(0, t)).unwrap(), vec![Var::g(1, t)]);
        }
        for v in u.slice(0) {
            if !matches!(v.node, Node::Action(_)) {
                assert!(u.parents(v).unwrap().is_empty(), "{v}");
            }
        }
        assert!(u.children(Var::r(0)).unwrap().contains(&Var::g(0, 1)));
        // do(a): actions are roots
        let i = Unrolled::intervened(&m, 3).unwrap();
        assert!(i.is_intervened());
        for t in 0..=3 {
            assert!(i.parents(Var::a(0, t)).unwrap().is_empty());
        }
        assert_eq!(i.dag().n_edges() + 4, u.dag().n_edges());
        // petgraph export keeps the nodes and edges
        let pg = u.to_petgraph();
        assert_eq!(pg.node_count(), u.n_nodes());
        assert_eq!(pg.edge_count(), u.dag().n_edges());
        assert_eq!(Dag::from_petgraph(&pg).unwrap(), *u.dag());
    }

    #[test]
    fn index_round_trip_and_unknown_variables() {
        let u = Unrolled::new(&masks(), 2).unwrap();
        for (i, v) in u.vars().enumerate() {
            assert_eq!(u.index_of(v).unwrap(), i);
        }
        for (v, why) in [
            (Var::g(2, 0), "latent index 2 >= d = 2"),
            (Var::a(1, 0), "action index 1 >= m = 1"),
            (Var::r(3), "outside the unrolled slices 0..=2"),
            (Var::g(0, -1), "time -1"),
        ] {
            let e = u.index_of(v).unwrap_err();
            assert!(
                matches!(e, CausalError::UnknownVariable { var, .. } if var == v),
                "{e}"
            );
            assert!(e.to_string().contains(why), "{e}");
        }
        let e = u
            .d_separated(&[Var::g(0, 1)], &[Var::g(5, 1)], &[])
            .unwrap_err();
        assert!(e.to_string().contains("g5@1"), "{e}");
        let e = u
            .d_separated(&[Var::g(0, 1)], &[Var::r(2)], &[Var::g(0, 1)])
            .unwrap_err();
        assert!(
            matches!(&e, CausalError::InvalidQuery(s) if s.contains("g0@1")),
            "{e}"
        );
    }

    #[test]
    fn template_window_and_size_limit() {
        let t = Unrolled::with_first_slice(&masks(), -1, 1, false).unwrap();
        assert_eq!((t.first_time(), t.last_time(), t.horizon()), (-1, 0, 1));
        assert!(t.has_edge(Var::g(0, -1), Var::r(0)));
        assert!(t.has_edge(Var::g(1, -1), Var::a(0, -1)));
        let e = Unrolled::new(&masks(), usize::MAX).unwrap_err();
        assert!(e.to_string().contains("horizon"), "{e}");
        let e = Unrolled::new(&masks(), MAX_UNROLLED_NODES).unwrap_err();
        assert!(e.to_string().contains("horizon"), "{e}");
    }
}
