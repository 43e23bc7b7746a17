//! A compact, immutable DAG over nodes `0..n` (compressed parent and child lists).
//!
//! Every d-separation routine of [`crate::dsep`] runs on this representation: parents and
//! children of a node are contiguous `u32` slices, so a reachability pass touches no hash map
//! and allocates nothing per visited node. Build one from an edge list ([`Dag::new`]) or from
//! any petgraph directed graph ([`Dag::from_petgraph`]); export with [`Dag::to_petgraph`].

use petgraph::graph::{DiGraph, NodeIndex};
use petgraph::visit::EdgeRef;

use crate::error::{CausalError, Result};

/// Largest node count a [`Dag`] accepts (states of the reachability search are indexed by
/// `2 · node` in a `u32`).
pub const MAX_DAG_NODES: usize = 1 << 30;

/// An immutable directed acyclic graph over nodes `0..n`, stored as compressed adjacency.
///
/// ```
/// use adacred_causal::graph::Dag;
/// // 0 -> 2 <- 1, 2 -> 3
/// let g = Dag::new(4, &[(0, 2), (1, 2), (2, 3)]).unwrap();
/// assert_eq!(g.parents(2).collect::<Vec<_>>(), vec![0, 1]);
/// assert_eq!(g.children(2).collect::<Vec<_>>(), vec![3]);
/// assert!(Dag::new(2, &[(0, 1), (1, 0)]).is_err()); // a cycle
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Dag {
    n: usize,
    par_off: Vec<u32>,
    par: Vec<u32>,
    ch_off: Vec<u32>,
    ch: Vec<u32>,
}

/// Compressed child lists from `(owner, neighbour)` pairs: a counting sort by owner, then each
/// (short) list sorted and deduplicated in place. O(n + e + Σ deg log deg).
fn csr(n: usize, pairs: Vec<(u32, u32)>) -> (Vec<u32>, Vec<u32>) {
    let mut off = vec![0u32; n + 1];
    for &(o, _) in &pairs {
        off[o as usize + 1] += 1;
    }
    for i in 0..n {
        off[i + 1] += off[i];
    }
    let mut next = off[..n].to_vec();
    let mut nb = vec![0u32; pairs.len()];
    for &(o, v) in &pairs {
        nb[next[o as usize] as usize] = v;
        next[o as usize] += 1;
    }
    drop(pairs);
    // sort and deduplicate each list, compacting towards the front
    let mut write = 0usize;
    let mut start = 0usize;
    for i in 0..n {
        let end = off[i + 1] as usize;
        nb[start..end].sort_unstable();
        off[i] = write as u32;
        let mut last = None;
        for r in start..end {
            let v = nb[r];
            if last != Some(v) {
                nb[write] = v;
                write += 1;
                last = Some(v);
            }
        }
        start = end;
    }
    off[n] = write as u32;
    nb.truncate(write);
    (off, nb)
}

/// The parent lists from the child lists (counting sort by child: each parent list comes out
/// in increasing order because owners are visited in increasing order). O(n + e), no pairs.
fn transpose(n: usize, ch_off: &[u32], ch: &[u32]) -> (Vec<u32>, Vec<u32>) {
    let mut off = vec![0u32; n + 1];
    for &c in ch {
        off[c as usize + 1] += 1;
    }
    for i in 0..n {
        off[i + 1] += off[i];
    }
    let mut next = off[..n].to_vec();
    let mut par = vec![0u32; ch.len()];
    for u in 0..n {
        for &c in &ch[ch_off[u] as usize..ch_off[u + 1] as usize] {
            par[next[c as usize] as usize] = u as u32;
            next[c as usize] += 1;
        }
    }
    (off, par)
}

impl Dag {
    /// Builds the DAG on nodes `0..n` with directed edges `(parent, child)`.
    ///
    /// Duplicate edges are merged.
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] if `n > MAX_DAG_NODES`, an endpoint is `>= n`, an edge is a
    /// self-loop, or the edges contain a directed cycle (naming a node on it).
    ///
    /// # Complexity
    /// O(n + e log e).
    pub fn new(n: usize, edges: &[(usize, usize)]) -> Result<Self> {
        if n > MAX_DAG_NODES {
            return Err(CausalError::InvalidParam {
                name: "n",
                value: n.to_string(),
                allowed: format!("at most {MAX_DAG_NODES} nodes"),
            });
        }
        let mut e: Vec<(u32, u32)> = Vec::with_capacity(edges.len());
        for &(u, v) in edges {
            if u >= n || v >= n {
                return Err(CausalError::InvalidParam {
                    name: "edges",
                    value: format!("({u}, {v})"),
                    allowed: format!("endpoints < n = {n}"),
                });
            }
            if u == v {
                return Err(CausalError::InvalidParam {
                    name: "edges",
                    value: format!("({u}, {v})"),
                    allowed: "no self-loops (a DAG)".into(),
                });
            }
            e.push((u as u32, v as u32));
        }
        Self::from_pairs(n, e)
    }

    /// [`Dag::new`] from `(parent, child)` pairs already checked to be `< n ≤ MAX_DAG_NODES`
    /// and free of self-loops (the unrolled DBN builds these directly, at 8 bytes an edge).
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] if the edges contain a directed cycle.
    pub(crate) fn from_pairs(n: usize, e: Vec<(u32, u32)>) -> Result<Self> {
        let (ch_off, ch) = csr(n, e);
        let (par_off, par) = transpose(n, &ch_off, &ch);
        let dag = Dag {
            n,
            par_off,
            par,
            ch_off,
            ch,
        };
        if let Some(v) = dag.find_cycle_node() {
            return Err(CausalError::InvalidParam {
                name: "edges",
                value: format!("a directed cycle through node {v}"),
                allowed: "an acyclic edge set".into(),
            });
        }
        Ok(dag)
    }

    /// Builds the DAG of a petgraph directed graph: node `i` is `NodeIndex::new(i)`.
    ///
    /// # Errors
    /// As [`Dag::new`] (self-loops and cycles are rejected).
    pub fn from_petgraph<N, E>(g: &DiGraph<N, E>) -> Result<Self> {
        let edges: Vec<(usize, usize)> = g
            .edge_references()
            .map(|e| (e.source().index(), e.target().index()))
            .collect();
        Dag::new(g.node_count(), &edges)
    }

    /// The same graph as a petgraph `DiGraph` whose node weights are the node numbers.
    pub fn to_petgraph(&self) -> DiGraph<usize, ()> {
        let mut g = DiGraph::with_capacity(self.n, self.ch.len());
        for i in 0..self.n {
            g.add_node(i);
        }
        for (u, v) in self.edges() {
            g.add_edge(NodeIndex::new(u), NodeIndex::new(v), ());
        }
        g
    }

    /// Kahn's algorithm; returns a node left on a cycle, if any.
    fn find_cycle_node(&self) -> Option<usize> {
        let mut indeg: Vec<u32> = (0..self.n)
            .map(|v| self.par_off[v + 1] - self.par_off[v])
            .collect();
        let mut stack: Vec<u32> = (0..self.n as u32)
            .filter(|&v| indeg[v as usize] == 0)
            .collect();
        let mut seen = 0usize;
        while let Some(v) = stack.pop() {
            seen += 1;
            for &c in self.ch(v as usize) {
                indeg[c as usize] -= 1;
                if indeg[c as usize] == 0 {
                    stack.push(c);
                }
            }
        }
        if seen == self.n {
            None
        } else {
            indeg.iter().position(|&k| k > 0)
        }
    }

    /// Number of nodes.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of (distinct) edges.
    pub fn n_edges(&self) -> usize {
        self.ch.len()
    }

    #[inline]
    pub(crate) fn pa(&self, v: usize) -> &[u32] {
        &self.par[self.par_off[v] as usize..self.par_off[v + 1] as usize]
    }

    #[inline]
    pub(crate) fn ch(&self, v: usize) -> &[u32] {
        &self.ch[self.ch_off[v] as usize..self.ch_off[v + 1] as usize]
    }

    /// Parents of `v` in increasing order (empty if `v >= n`).
    pub fn parents(&self, v: usize) -> impl Iterator<Item = usize> + '_ {
        let s: &[u32] = if v < self.n { self.pa(v) } else { &[] };
        s.iter().map(|&p| p as usize)
    }

    /// Children of `v` in increasing order (empty if `v >= n`).
    pub fn children(&self, v: usize) -> impl Iterator<Item = usize> + '_ {
        let s: &[u32] = if v < self.n { self.ch(v) } else { &[] };
        s.iter().map(|&c| c as usize)
    }

    /// Whether `u → v` is an edge.
    pub fn has_edge(&self, u: usize, v: usize) -> bool {
        u < self.n && v < self.n && self.ch(u).binary_search(&(v as u32)).is_ok()
    }

    /// Whether `u` and `v` are adjacent (an edge in either direction).
    pub fn adjacent(&self, u: usize, v: usize) -> bool {
        self.has_edge(u, v) || self.has_edge(v, u)
    }

    /// All edges `(parent, child)`, sorted.
    pub fn edges(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.n).flat_map(move |u| self.children(u).map(move |v| (u, v)))
    }

    /// Membership vector of the ancestors of `set`, the set itself included.
    /// Indices `>= n` are ignored.
    ///
    /// # Complexity
    /// O(n + e).
    pub fn ancestors(&self, set: &[usize]) -> Vec<bool> {
        self.closure(set, true)
    }

    /// Membership vector of the descendants of `set`, the set itself included.
    /// Indices `>= n` are ignored.
    pub fn descendants(&self, set: &[usize]) -> Vec<bool> {
        self.closure(set, false)
    }

    fn closure(&self, set: &[usize], up: bool) -> Vec<bool> {
        let mut mark = vec![false; self.n];
        let mut stack: Vec<u32> = Vec::new();
        for &v in set {
            if v < self.n && !mark[v] {
                mark[v] = true;
                stack.push(v as u32);
            }
        }
        while let Some(v) = stack.pop() {
            let next = if up {
                self.pa(v as usize)
            } else {
                self.ch(v as usize)
            };
            for &w in next {
                if !mark[w as usize] {
                    mark[w as usize] = true;
                    stack.push(w);
                }
            }
        }
        mark
    }

    /// A topological order (parents before children), deterministic.
    pub fn topological_order(&self) -> Vec<usize> {
        let mut indeg: Vec<u32> = (0..self.n)
            .map(|v| self.par_off[v + 1] - self.par_off[v])
            .collect();
        let mut queue: Vec<usize> = (0..self.n).filter(|&v| indeg[v] == 0).collect();
        let mut head = 0;
        while head < queue.len() {
            let v = queue[head];
            head += 1;
            for &c in self.ch(v) {
                indeg[c as usize] -= 1;
                if indeg[c as usize] == 0 {
                    queue.push(c as usize);
                }
            }
        }
        queue
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builds_dedups_and_rejects_bad_edges() {
        let g = Dag::new(4, &[(0, 2), (1, 2), (2, 3), (0, 2)]).unwrap();
        assert_eq!(g.n_edges(), 3);
        assert!(g.has_edge(0, 2) && !g.has_edge(2, 0) && g.adjacent(2, 0));
        assert_eq!(g.edges().collect::<Vec<_>>(), vec![(0, 2), (1, 2), (2, 3)]);
        let an = g.ancestors(&[2]);
        assert_eq!(an, vec![true, true, true, false]);
        let de = g.descendants(&[1]);
        assert_eq!(de, vec![false, true, true, true]);
        let order = g.topological_order();
        let pos = |v| order.iter().position(|&x| x == v).unwrap();
        for (u, v) in g.edges() {
            assert!(pos(u) < pos(v));
        }
        assert!(Dag::new(2, &[(0, 2)]).is_err());
        assert!(Dag::new(2, &[(1, 1)]).is_err());
        let e = Dag::new(3, &[(0, 1), (1, 2), (2, 1)]).unwrap_err();
        assert!(e.to_string().contains("cycle"), "{e}");
    }

    #[test]
    fn petgraph_round_trip() {
        let g = Dag::new(5, &[(0, 1), (1, 4), (3, 4), (2, 3)]).unwrap();
        let p = g.to_petgraph();
        assert_eq!(Dag::from_petgraph(&p).unwrap(), g);
    }
}
