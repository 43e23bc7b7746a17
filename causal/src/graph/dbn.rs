//! The two-slice DBN template of a latent MDP (docs/THEORY.md, Definitions): slice t-1 (time -1) and slice t
//! (time 0), the transition, reward and action edges from slice -1 into slice 0, and the
//! behavior-policy edges g_{j,·} → a_{k,·} inside both slices when the masks have them.
//!
//! Its variables are exactly those of the lagged data view ([`crate::LaggedData`]): time -1
//! is L_{t-1}, time 0 the targets. Unroll it with [`Dbn::unroll`].

use petgraph::graph::{DiGraph, NodeIndex};

use crate::dsep::{DsepGraph, DsepResult};
use crate::error::Result;
use crate::graph::{Dag, Unrolled};
use crate::masks::Masks;
use crate::var::Var;

/// Two-slice DBN template built from [`Masks`].
///
/// ```
/// use adacred_causal::{Masks, Var};
/// use adacred_causal::graph::Dbn;
/// let mut m = Masks::empty(2, 1).unwrap();
/// m.set_g_to_g(1, 0, true).unwrap(); // g0 -> g1
/// m.set_policy(0, 1, true).unwrap(); // g1 -> a0 (same slice)
/// let dbn = Dbn::from_masks(&m).unwrap();
/// assert!(dbn.has_edge(Var::g(0, -1), Var::g(1, 0)));
/// assert!(dbn.has_edge(Var::g(1, 0), Var::a(0, 0)));
/// assert!(!dbn.mutilated().unwrap().has_edge(Var::g(1, 0), Var::a(0, 0)));
/// assert_eq!(dbn.graph().node_count(), 2 * (2 + 1 + 1));
/// ```
#[derive(Debug, Clone)]
pub struct Dbn {
    masks: Masks,
    intervened: bool,
    template: Unrolled,
    graph: DiGraph<Var, ()>,
}

impl Dbn {
    /// The observational template (policy edges included when present).
    ///
    /// # Errors
    /// [`crate::CausalError::InvalidParam`] only if 2(d + m + 1) exceeds
    /// [`crate::graph::MAX_UNROLLED_NODES`].
    pub fn from_masks(masks: &Masks) -> Result<Self> {
        Self::make(masks, false)
    }

    /// The template of do(a): policy edges removed, actions exogenous.
    ///
    /// # Errors
    /// As [`Dbn::from_masks`].
    pub fn mutilated(&self) -> Result<Self> {
        Self::make(&self.masks, true)
    }

    fn make(masks: &Masks, intervened: bool) -> Result<Self> {
        let template = Unrolled::with_first_slice(masks, -1, 1, intervened)?;
        let mut graph = DiGraph::with_capacity(template.n_nodes(), template.dag().n_edges());
        for v in template.vars() {
            graph.add_node(v);
        }
        for (u, v) in template.dag().edges() {
            graph.add_edge(NodeIndex::new(u), NodeIndex::new(v), ());
        }
        Ok(Dbn {
            masks: masks.clone(),
            intervened,
            template,
            graph,
        })
    }

    /// The masks it was built from.
    pub fn masks(&self) -> &Masks {
        &self.masks
    }
    /// Whether this is the do(a) template.
    pub fn is_intervened(&self) -> bool {
        self.intervened
    }
    /// The template as a petgraph `DiGraph` (node weights: variables at time -1 and 0).
    pub fn graph(&self) -> &DiGraph<Var, ()> {
        &self.graph
    }
    /// The template as an [`Unrolled`] graph over slices -1..=0 (all graph queries).
    pub fn template(&self) -> &Unrolled {
        &self.template
    }
    /// Edges (parent, child) of the template.
    pub fn edges(&self) -> Vec<(Var, Var)> {
        self.template.edges()
    }
    /// Whether `u → v` is a template edge.
    pub fn has_edge(&self, u: Var, v: Var) -> bool {
        self.template.has_edge(u, v)
    }
    /// Parents of `v` (time 0 or -1).
    ///
    /// # Errors
    /// [`crate::CausalError::UnknownVariable`].
    pub fn parents(&self, v: Var) -> Result<Vec<Var>> {
        self.template.parents(v)
    }
    /// Unrolls over slices `0..=horizon` (observational, or do(a) for a mutilated template).
    ///
    /// # Errors
    /// As [`Unrolled::new`].
    pub fn unroll(&self, horizon: usize) -> Result<Unrolled> {
        if self.intervened {
            Unrolled::intervened(&self.masks, horizon)
        } else {
            Unrolled::new(&self.masks, horizon)
        }
    }
    /// d-separation on the two-slice template ([`Unrolled::d_separated`]).
    ///
    /// # Errors
    /// As [`Unrolled::d_separated`].
    pub fn d_separated(&self, x: &[Var], y: &[Var], z: &[Var]) -> Result<DsepResult<Var>> {
        self.template.d_separated(x, y, z)
    }
}

impl DsepGraph for Dbn {
    type Node = Var;
    fn dag(&self) -> &Dag {
        self.template.dag()
    }
    fn index(&self, node: Var) -> Result<usize> {
        self.template.index_of(node)
    }
    fn node(&self, i: usize) -> Var {
        self.template.var_at(i)
    }
}
