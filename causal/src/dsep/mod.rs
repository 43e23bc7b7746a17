//! d-separation for node sets X, Y, Z, three independent implementations behind one interface
//! (docs/THEORY.md, Theorem 2: the d-separation oracle).
//!
//! | module | method | cost | witness |
//! |--------|--------|------|---------|
//! | [`bayes_ball`] | reachability over (node, direction) states, Koller & Friedman (2009) Alg. 3.1 | O(n + e) | shortest active path |
//! | [`moral`] | moralized ancestral graph, Lauritzen et al. (1990) | O(n + Σ indeg²) | none |
//! | [`paths`] | enumeration of simple paths, checked against the definition | exponential | first active path |
//!
//! All three take any graph implementing [`DsepGraph`] ([`crate::graph::Dag`] with `usize`
//! nodes, [`crate::graph::Unrolled`] and [`crate::graph::Dbn`] with [`Var`](crate::Var) nodes)
//! and validate the query the same way: X and Y must be non-empty, X, Y and Z pairwise
//! disjoint ([`CausalError::InvalidQuery`] naming a shared node), and every node must exist
//! ([`CausalError::UnknownVariable`] for variables, `InvalidQuery` for numeric nodes).
//! Duplicates inside one set are allowed.
//!
//! Definitions (Pearl 1988): a path is *active* given Z when every collider on it (→ v ←) is in
//! Z or has a descendant in Z, and every other interior node is outside Z. X ⟂ Y | Z iff no
//! active path joins an x ∈ X to a y ∈ Y. [`check_active_path`] checks a witness against this
//! definition directly.

pub mod bayes_ball;
pub mod moral;
pub mod paths;
pub(crate) mod sweep;

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::{CausalError, Result};
use crate::graph::Dag;

/// A graph on which d-separation can be asked: a [`Dag`] plus a naming of its nodes.
///
/// Implemented by [`Dag`] (`Node = usize`) and by the DBN graphs (`Node = Var`).
pub trait DsepGraph {
    /// How callers name nodes.
    type Node: Copy + Eq + fmt::Debug + fmt::Display;
    /// The underlying DAG.
    fn dag(&self) -> &Dag;
    /// The DAG index of a node.
    ///
    /// # Errors
    /// The node does not exist ([`CausalError::UnknownVariable`] for variables).
    fn index(&self, node: Self::Node) -> Result<usize>;
    /// The node at DAG index `i` (`i < dag().n()`).
    fn node(&self, i: usize) -> Self::Node;
}

impl DsepGraph for Dag {
    type Node = usize;
    fn dag(&self) -> &Dag {
        self
    }
    fn index(&self, node: usize) -> Result<usize> {
        if node < self.n() {
            Ok(node)
        } else {
            Err(CausalError::InvalidQuery(format!(
                "node {node} is not in the graph (n = {})",
                self.n()
            )))
        }
    }
    fn node(&self, i: usize) -> usize {
        i
    }
}

/// The answer to "X ⟂ Y | Z?".
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DsepResult<N> {
    /// Whether X and Y are d-separated given Z.
    pub separated: bool,
    /// When d-connected: one active path from an x ∈ X to a y ∈ Y, node by node, whose
    /// interior avoids X and Y (`None` when separated, and always `None` from [`moral`]).
    pub witness: Option<Vec<N>>,
}

impl<N> DsepResult<N> {
    /// Separated, no witness.
    pub fn separated() -> Self {
        DsepResult {
            separated: true,
            witness: None,
        }
    }
}

/// Which d-separation implementation to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Method {
    /// Linear-time reachability ([`bayes_ball`]); the default.
    #[default]
    BayesBall,
    /// Moralized ancestral graph ([`moral`]); no witness.
    Moral,
    /// Brute-force simple-path enumeration ([`paths`]); small graphs only.
    Paths,
}

impl Method {
    /// All methods, for cross-checks.
    pub const ALL: [Method; 3] = [Method::BayesBall, Method::Moral, Method::Paths];
}

/// Runs `method` on `g`.
///
/// # Errors
/// As the chosen implementation (invalid or unknown sets; [`paths`] also when it exceeds its
/// step budget).
pub fn d_separated_with<G: DsepGraph + ?Sized>(
    g: &G,
    method: Method,
    x: &[G::Node],
    y: &[G::Node],
    z: &[G::Node],
) -> Result<DsepResult<G::Node>> {
    match method {
        Method::BayesBall => bayes_ball::d_separated(g, x, y, z),
        Method::Moral => moral::d_separated(g, x, y, z),
        Method::Paths => paths::d_separated(g, x, y, z),
    }
}

pub(crate) const IN_X: u8 = 1;
pub(crate) const IN_Y: u8 = 2;
pub(crate) const IN_Z: u8 = 4;

pub(crate) fn set_name(bit: u8) -> &'static str {
    match bit {
        IN_X => "X",
        IN_Y => "Y",
        _ => "Z",
    }
}

/// Marks the query sets in `marks` (all zero on entry), returning the touched indices
/// (also on error, so the caller can clear them).
///
/// Checks emptiness, existence and pairwise disjointness.
pub(crate) fn mark_query<G: DsepGraph + ?Sized>(
    g: &G,
    x: &[G::Node],
    y: &[G::Node],
    z: &[G::Node],
    marks: &mut [u8],
    touched: &mut Vec<u32>,
) -> Result<()> {
    if x.is_empty() {
        return Err(CausalError::InvalidQuery(
            "X is empty (d-separation needs a non-empty X and Y)".into(),
        ));
    }
    if y.is_empty() {
        return Err(CausalError::InvalidQuery(
            "Y is empty (d-separation needs a non-empty X and Y)".into(),
        ));
    }
    for (set, bit) in [(z, IN_Z), (x, IN_X), (y, IN_Y)] {
        for &v in set {
            let i = g.index(v)?;
            let old = marks[i];
            if old & !bit != 0 {
                // Z is marked first, then X, then Y: a clash is with Z or, failing that, with X
                // (a node repeated inside one set is not a clash).
                let other = if old & IN_Z != 0 { IN_Z } else { IN_X };
                return Err(CausalError::InvalidQuery(format!(
                    "{v} is in both {} and {}: X, Y and Z must be disjoint",
                    set_name(other),
                    set_name(bit)
                )));
            }
            if old == 0 {
                touched.push(i as u32);
            }
            marks[i] = old | bit;
        }
    }
    Ok(())
}

/// The validated query as index sets plus a membership vector (bits `IN_X`, `IN_Y`, `IN_Z`).
pub(crate) struct Query {
    pub x: Vec<usize>,
    pub y: Vec<usize>,
    pub z: Vec<usize>,
    pub marks: Vec<u8>,
}

pub(crate) fn prepare<G: DsepGraph + ?Sized>(
    g: &G,
    x: &[G::Node],
    y: &[G::Node],
    z: &[G::Node],
) -> Result<Query> {
    let n = g.dag().n();
    let mut marks = vec![0u8; n];
    let mut touched = Vec::new();
    mark_query(g, x, y, z, &mut marks, &mut touched)?;
    let pick = |bit: u8| -> Vec<usize> {
        let mut v: Vec<usize> = touched
            .iter()
            .map(|&i| i as usize)
            .filter(|&i| marks[i] & bit != 0)
            .collect();
        v.sort_unstable();
        v
    };
    Ok(Query {
        x: pick(IN_X),
        y: pick(IN_Y),
        z: pick(IN_Z),
        marks,
    })
}

/// Checks that `path` is an active path given `z` (Pearl's definition, checked directly):
/// at least two nodes, no repeated node, consecutive nodes adjacent, endpoints outside Z,
/// every collider in Z or with a descendant in Z, every other interior node outside Z.
///
/// # Errors
/// [`CausalError::InvalidQuery`] saying which condition fails at which node; unknown nodes as
/// [`DsepGraph::index`].
///
/// ```
/// use adacred_causal::graph::Dag;
/// use adacred_causal::dsep::check_active_path;
/// let g = Dag::new(4, &[(0, 2), (1, 2), (2, 3)]).unwrap(); // 0 -> 2 <- 1, 2 -> 3
/// assert!(check_active_path(&g, &[0, 2, 1], &[3]).is_ok()); // collider 2 has descendant 3 in Z
/// assert!(check_active_path(&g, &[0, 2, 1], &[]).is_err()); // closed collider
/// ```
pub fn check_active_path<G: DsepGraph + ?Sized>(
    g: &G,
    path: &[G::Node],
    z: &[G::Node],
) -> Result<()> {
    let dag = g.dag();
    let bad = |msg: String| Err(CausalError::InvalidQuery(msg));
    if path.len() < 2 {
        return bad(format!(
            "a path needs at least two nodes, got {}",
            path.len()
        ));
    }
    let idx: Vec<usize> = path.iter().map(|&v| g.index(v)).collect::<Result<_>>()?;
    let zi: Vec<usize> = z.iter().map(|&v| g.index(v)).collect::<Result<_>>()?;
    let mut in_z = vec![false; dag.n()];
    for &i in &zi {
        in_z[i] = true;
    }
    let an_z = dag.ancestors(&zi);
    let mut seen = vec![false; dag.n()];
    for (p, &i) in idx.iter().enumerate() {
        if seen[i] {
            return bad(format!("node {} repeats on the path", path[p]));
        }
        seen[i] = true;
    }
    for w in 0..path.len() - 1 {
        if !dag.adjacent(idx[w], idx[w + 1]) {
            return bad(format!(
                "{} and {} are consecutive on the path but not adjacent",
                path[w],
                path[w + 1]
            ));
        }
    }
    for p in [0, path.len() - 1] {
        if in_z[idx[p]] {
            return bad(format!("endpoint {} is in Z", path[p]));
        }
    }
    for p in 1..path.len() - 1 {
        let v = idx[p];
        let collider = dag.has_edge(idx[p - 1], v) && dag.has_edge(idx[p + 1], v);
        if collider && !an_z[v] {
            return bad(format!(
                "collider {} is not in Z and has no descendant in Z",
                path[p]
            ));
        }
        if !collider && in_z[v] {
            return bad(format!("non-collider {} is in Z", path[p]));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn query_validation_names_the_node() {
        let g = Dag::new(3, &[(0, 1), (1, 2)]).unwrap();
        for m in Method::ALL {
            let e = d_separated_with(&g, m, &[0], &[1], &[1]).unwrap_err();
            assert!(e.to_string().contains("1 is in both Z and Y"), "{m:?}: {e}");
            let e = d_separated_with(&g, m, &[0], &[0], &[]).unwrap_err();
            assert!(e.to_string().contains("0 is in both X and Y"), "{m:?}: {e}");
            let e = d_separated_with(&g, m, &[], &[2], &[]).unwrap_err();
            assert!(e.to_string().contains("X is empty"), "{m:?}: {e}");
            let e = d_separated_with(&g, m, &[0], &[], &[]).unwrap_err();
            assert!(e.to_string().contains("Y is empty"), "{m:?}: {e}");
            let e = d_separated_with(&g, m, &[0], &[7], &[]).unwrap_err();
            assert!(e.to_string().contains("node 7"), "{m:?}: {e}");
            // duplicates inside one set are fine
            let r = d_separated_with(&g, m, &[0, 0], &[2], &[1, 1]).unwrap();
            assert!(r.separated);
        }
    }

    #[test]
    fn path_checker_rejects_each_defect() {
        // 0 -> 1 -> 2, 3 -> 1
        let g = Dag::new(4, &[(0, 1), (1, 2), (3, 1)]).unwrap();
        assert!(check_active_path(&g, &[0, 1, 2], &[]).is_ok());
        let e = check_active_path(&g, &[0, 1, 2], &[1]).unwrap_err();
        assert!(e.to_string().contains("non-collider 1"), "{e}");
        let e = check_active_path(&g, &[0, 2], &[]).unwrap_err();
        assert!(e.to_string().contains("not adjacent"), "{e}");
        let e = check_active_path(&g, &[0, 1, 0], &[]).unwrap_err();
        assert!(e.to_string().contains("repeats"), "{e}");
        let e = check_active_path(&g, &[0, 1, 3], &[]).unwrap_err();
        assert!(e.to_string().contains("collider 1"), "{e}");
        assert!(check_active_path(&g, &[0, 1, 3], &[2]).is_ok());
        let e = check_active_path(&g, &[0, 1], &[0]).unwrap_err();
        assert!(e.to_string().contains("endpoint 0"), "{e}");
        assert!(check_active_path(&g, &[0], &[]).is_err());
    }
}
