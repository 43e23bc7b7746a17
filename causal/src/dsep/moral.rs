//! d-separation by the moralized ancestral graph (Lauritzen, Dawid, Larsen & Leimer 1990,
//! Networks 20; Lauritzen 1996, *Graphical Models*, Prop. 3.25): X ⟂ Y | Z in a DAG iff X and
//! Y are separated by Z in the moral graph of An(X ∪ Y ∪ Z).
//!
//! Steps: (1) restrict to the ancestral set A = An(X ∪ Y ∪ Z); (2) moralize — join every pair
//! of parents of a common child, drop directions; (3) delete Z; (4) search for a path from X
//! to Y (breadth-first search on a petgraph `UnGraph`).
//!
//! It shares no code with [`crate::dsep::bayes_ball`] beyond query validation, which makes it
//! a useful cross-check. It returns no witness: a moral-graph path is not a path of the DAG.

use petgraph::graph::{NodeIndex, UnGraph};
use petgraph::visit::Bfs;

use crate::dsep::{DsepGraph, DsepResult, IN_Y, IN_Z, prepare};
use crate::error::Result;

/// X ⟂ Y | Z by moralization of the ancestral graph.
///
/// # Errors
/// As [`crate::dsep::bayes_ball::d_separated`] (the same validation).
///
/// # Complexity
/// O(n + e + Σ_v |pa(v)|²).
///
/// ```
/// use adacred_causal::graph::Dag;
/// use adacred_causal::dsep::moral::d_separated;
/// let g = Dag::new(4, &[(0, 2), (1, 2), (2, 3)]).unwrap(); // 0 -> 2 <- 1, 2 -> 3
/// assert!(d_separated(&g, &[0], &[1], &[]).unwrap().separated);
/// assert!(!d_separated(&g, &[0], &[1], &[3]).unwrap().separated);
/// ```
pub fn d_separated<G: DsepGraph + ?Sized>(
    g: &G,
    x: &[G::Node],
    y: &[G::Node],
    z: &[G::Node],
) -> Result<DsepResult<G::Node>> {
    let dag = g.dag();
    let q = prepare(g, x, y, z)?;
    let seeds: Vec<usize> = q.x.iter().chain(&q.y).chain(&q.z).copied().collect();
    let anc = dag.ancestors(&seeds);

    // Moral graph of the ancestral set, Z deleted; node k of `ug` is DAG node `ids[k]`.
    let mut local = vec![usize::MAX; dag.n()];
    let mut ug: UnGraph<usize, ()> = UnGraph::new_undirected();
    let mut ids = Vec::new();
    for v in 0..dag.n() {
        if anc[v] && q.marks[v] & IN_Z == 0 {
            local[v] = ug.add_node(v).index();
            ids.push(v);
        }
    }
    let keep = |v: usize| local[v] != usize::MAX;
    for &v in &ids {
        let pa: Vec<usize> = dag.parents(v).collect();
        for (a, &p) in pa.iter().enumerate() {
            if keep(p) {
                ug.add_edge(NodeIndex::new(local[p]), NodeIndex::new(local[v]), ());
            }
            for &p2 in &pa[a + 1..] {
                if keep(p) && keep(p2) {
                    ug.add_edge(NodeIndex::new(local[p]), NodeIndex::new(local[p2]), ());
                }
            }
        }
    }
    // Parents that are in Z were dropped, but two parents of a Z child are still married.
    for v in q.z.iter().copied() {
        if anc[v] {
            let pa: Vec<usize> = dag.parents(v).filter(|&p| keep(p)).collect();
            for (a, &p) in pa.iter().enumerate() {
                for &p2 in &pa[a + 1..] {
                    ug.add_edge(NodeIndex::new(local[p]), NodeIndex::new(local[p2]), ());
                }
            }
        }
    }
    for &x0 in &q.x {
        let mut bfs = Bfs::new(&ug, NodeIndex::new(local[x0]));
        while let Some(u) = bfs.next(&ug) {
            if q.marks[ids[u.index()]] & IN_Y != 0 {
                return Ok(DsepResult {
                    separated: false,
                    witness: None,
                });
            }
        }
    }
    Ok(DsepResult::separated())
}
