//! The summary graph over latents and reward (docs/THEORY.md): nodes g_0..g_{d-1} and r, edges
//! g_j → g_i (`g_to_g[i][j]`, self-loops included), g_i → r (`g_to_r[i]`) and r → g_i
//! (`r_to_g[i]`). Action and policy edges are excluded. It may contain cycles.

use petgraph::graph::{DiGraph, NodeIndex};

use crate::masks::Masks;
use crate::var::Node;

/// The summary graph as a petgraph `DiGraph`: node index i is g_i (weight `Node::Latent(i)`),
/// node index d is r (`Node::Reward`).
///
/// g^min ([`crate::g_min`]) is the set of latents with a directed path to r in this graph:
///
/// ```
/// use adacred_causal::{Masks, g_min};
/// use adacred_causal::graph::summary_graph;
/// use petgraph::algo::has_path_connecting;
/// use petgraph::graph::NodeIndex;
/// let mut m = Masks::empty(3, 0).unwrap();
/// m.set_g_to_r(0, true).unwrap();
/// m.set_g_to_g(0, 1, true).unwrap(); // g1 -> g0
/// m.set_g_to_g(2, 0, true).unwrap(); // g0 -> g2
/// let g = summary_graph(&m);
/// let r = NodeIndex::new(3);
/// let reach: Vec<usize> =
///     (0..3).filter(|&i| has_path_connecting(&g, NodeIndex::new(i), r, None)).collect();
/// assert_eq!(reach, g_min(&m));
/// ```
pub fn summary_graph(masks: &Masks) -> DiGraph<Node, ()> {
    let d = masks.d();
    let mut g = DiGraph::new();
    for i in 0..d {
        g.add_node(Node::Latent(i));
    }
    let r = g.add_node(Node::Reward);
    for i in 0..d {
        for j in 0..d {
            if masks.g_to_g(i, j) {
                g.add_edge(NodeIndex::new(j), NodeIndex::new(i), ());
            }
        }
        if masks.g_to_r(i) {
            g.add_edge(NodeIndex::new(i), r, ());
        }
        if masks.r_to_g(i) {
            g.add_edge(r, NodeIndex::new(i), ());
        }
    }
    g
}
