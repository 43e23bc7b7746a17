//! Linear-time d-separation by reachability over (node, direction) states: the Bayes ball
//! (Shachter 1998), in the form of Koller & Friedman (2009), *Probabilistic Graphical Models*,
//! Algorithm 3.1 ("Reachable").
//!
//! Phase 1 marks the ancestors of Z (a collider is open iff it is in that set). Phase 2 is a
//! breadth-first search over states (v, ↑) "arrived from a child" and (v, ↓) "arrived from a
//! parent", starting from (x, ↑) for every x ∈ X:
//!
//! - (v, ↑), v ∉ Z: continue to every parent (↑) and every child (↓);
//! - (v, ↓): if v ∉ Z continue to every child (↓); if v ∈ An(Z) continue to every parent (↑).
//!
//! Y is d-connected to X iff some state of a y is reached. The breadth-first tree gives the
//! witness: a shortest state walk never repeats a node (a repeat (v,↑) … (v,↓) can be cut
//! short at the first visit, and a repeat (v,↓) … (v,↑) is impossible because a ball moving
//! down from v ∉ An(Z) only ever moves down), so it is an active *path*; it is trimmed to
//! start at its last node in X.
//!
//! Cost per query: O(|visited states| + their edges) ≤ O(n + e). The scratch buffers
//! ([`BayesBall`]) are reused between queries and reset only where they were touched, so a
//! query allocates nothing but the witness it returns.

use std::cell::RefCell;

use crate::dsep::{DsepGraph, DsepResult, IN_X, IN_Y, IN_Z, mark_query};
use crate::error::Result;

const ANC: u8 = 8;
const NONE: u32 = u32::MAX;
/// Graphs larger than this use a fresh scratch instead of the cached thread-local one, so a
/// thread does not keep huge buffers alive.
const CACHE_LIMIT: usize = 4_194_304; // 2^22 nodes

/// Reusable scratch space for Bayes-ball queries on graphs of any size.
///
/// Use one per thread when answering many queries; [`d_separated`] does this for you with a
/// thread-local scratch.
///
/// ```
/// use adacred_causal::graph::Dag;
/// use adacred_causal::dsep::bayes_ball::BayesBall;
/// // chain 0 -> 1 -> 2 and collider 0 -> 3 <- 2
/// let g = Dag::new(4, &[(0, 1), (1, 2), (0, 3), (2, 3)]).unwrap();
/// let mut bb = BayesBall::new();
/// assert!(bb.query(&g, &[0], &[2], &[1]).unwrap().separated);
/// let r = bb.query(&g, &[0], &[2], &[1, 3]).unwrap();
/// assert!(!r.separated);
/// assert_eq!(r.witness, Some(vec![0, 3, 2])); // through the opened collider
/// ```
#[derive(Debug, Default, Clone)]
pub struct BayesBall {
    marks: Vec<u8>,
    touched: Vec<u32>,
    visited: Vec<u64>,
    pred: Vec<u32>,
    queue: Vec<u32>,
}

impl BayesBall {
    /// Empty scratch; grows to the largest graph it is used on.
    pub fn new() -> Self {
        Self::default()
    }

    fn ensure(&mut self, n: usize) {
        // Grow only: a smaller graph reuses the larger buffers (resize to the same length is free).
        let n = n.max(self.marks.len());
        self.marks.resize(n, 0);
        self.pred.resize(2 * n, NONE);
        self.visited.resize((2 * n).div_ceil(64), 0);
    }

    /// Answers X ⟂ Y | Z on `g`, with a witness active path when d-connected.
    ///
    /// # Errors
    /// Empty X or Y, overlapping sets ([`crate::CausalError::InvalidQuery`] naming the node),
    /// unknown nodes (as [`DsepGraph::index`]).
    pub fn query<G: DsepGraph + ?Sized>(
        &mut self,
        g: &G,
        x: &[G::Node],
        y: &[G::Node],
        z: &[G::Node],
    ) -> Result<DsepResult<G::Node>> {
        self.ensure(g.dag().n());
        let out = self.run(g, x, y, z);
        self.reset();
        out
    }

    fn reset(&mut self) {
        for &v in &self.touched {
            self.marks[v as usize] = 0;
        }
        self.touched.clear();
        for &s in &self.queue {
            self.visited[s as usize >> 6] &= !(1u64 << (s & 63));
        }
        self.queue.clear();
    }

    fn run<G: DsepGraph + ?Sized>(
        &mut self,
        g: &G,
        x: &[G::Node],
        y: &[G::Node],
        z: &[G::Node],
    ) -> Result<DsepResult<G::Node>> {
        let dag = g.dag();
        mark_query(g, x, y, z, &mut self.marks, &mut self.touched)?;
        let marks = &mut self.marks;
        let touched = &mut self.touched;
        let queue = &mut self.queue;

        // Phase 1: An(Z), using the queue as a DFS stack.
        for &v in touched.iter() {
            let v = v as usize;
            if marks[v] & IN_Z != 0 {
                marks[v] |= ANC;
                queue.push(v as u32);
            }
        }
        while let Some(v) = queue.pop() {
            for &p in dag.pa(v as usize) {
                let mp = &mut marks[p as usize];
                if *mp & ANC == 0 {
                    if *mp == 0 {
                        touched.push(p);
                    }
                    *mp |= ANC;
                    queue.push(p);
                }
            }
        }

        // Phase 2: breadth-first search over states 2v (↑) and 2v + 1 (↓).
        let visited = &mut self.visited;
        let pred = &mut self.pred;
        for &v in touched.iter() {
            if marks[v as usize] & IN_X != 0 {
                let s = 2 * v;
                visited[s as usize >> 6] |= 1u64 << (s & 63);
                pred[s as usize] = NONE;
                queue.push(s);
            }
        }
        let mut found = NONE;
        let mut head = 0;
        'bfs: while head < queue.len() {
            let s = queue[head];
            head += 1;
            let v = (s >> 1) as usize;
            let mv = marks[v];
            let in_z = mv & IN_Z != 0;
            let up = s & 1 == 0;
            // (next state, whether to follow parents) in the two passes below
            let follow_children = !in_z;
            let follow_parents = if up { !in_z } else { mv & ANC != 0 };
            if follow_parents {
                for &p in dag.pa(v) {
                    let t = 2 * p;
                    if visited[t as usize >> 6] & (1u64 << (t & 63)) == 0 {
                        visited[t as usize >> 6] |= 1u64 << (t & 63);
                        pred[t as usize] = s;
                        queue.push(t);
                        if marks[p as usize] & IN_Y != 0 {
                            found = t;
                            break 'bfs;
                        }
                    }
                }
            }
            if follow_children {
                for &c in dag.ch(v) {
                    let t = 2 * c + 1;
                    if visited[t as usize >> 6] & (1u64 << (t & 63)) == 0 {
                        visited[t as usize >> 6] |= 1u64 << (t & 63);
                        pred[t as usize] = s;
                        queue.push(t);
                        if marks[c as usize] & IN_Y != 0 {
                            found = t;
                            break 'bfs;
                        }
                    }
                }
            }
        }
        if found == NONE {
            return Ok(DsepResult::separated());
        }
        let mut rev: Vec<usize> = Vec::new();
        let mut s = found;
        while s != NONE {
            rev.push((s >> 1) as usize);
            s = pred[s as usize];
        }
        // rev runs y … x; keep up to the first X node seen from the y end.
        let cut = rev
            .iter()
            .position(|&v| marks[v] & IN_X != 0)
            .unwrap_or(rev.len() - 1);
        rev.truncate(cut + 1);
        rev.reverse();
        Ok(DsepResult {
            separated: false,
            witness: Some(rev.into_iter().map(|i| g.node(i)).collect()),
        })
    }
}

thread_local! {
    static SCRATCH: RefCell<BayesBall> = RefCell::new(BayesBall::new());
}

/// X ⟂ Y | Z by the Bayes ball, with a thread-local [`BayesBall`] scratch (no allocation per
/// query beyond the witness once warm).
///
/// # Errors
/// As [`BayesBall::query`].
///
/// # Complexity
/// O(n + e) per query.
///
/// ```
/// use adacred_causal::graph::Dag;
/// use adacred_causal::dsep::bayes_ball::d_separated;
/// let g = Dag::new(3, &[(0, 1), (2, 1)]).unwrap(); // collider 0 -> 1 <- 2
/// assert!(d_separated(&g, &[0], &[2], &[]).unwrap().separated);
/// assert!(!d_separated(&g, &[0], &[2], &[1]).unwrap().separated);
/// ```
pub fn d_separated<G: DsepGraph + ?Sized>(
    g: &G,
    x: &[G::Node],
    y: &[G::Node],
    z: &[G::Node],
) -> Result<DsepResult<G::Node>> {
    if g.dag().n() > CACHE_LIMIT {
        return BayesBall::new().query(g, x, y, z);
    }
    SCRATCH.with(|cell| match cell.try_borrow_mut() {
        Ok(mut bb) => bb.query(g, x, y, z),
        Err(_) => BayesBall::new().query(g, x, y, z),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsep::check_active_path;
    use crate::graph::Dag;

    #[test]
    fn textbook_cases() {
        // Koller & Friedman Fig. 3.5-style: D -> G <- I, G -> L, I -> S
        // indices: D0 I1 G2 L3 S4
        let g = Dag::new(5, &[(0, 2), (1, 2), (2, 3), (1, 4)]).unwrap();
        let mut bb = BayesBall::new();
        let sep = |bb: &mut BayesBall, x: usize, y: usize, z: &[usize]| {
            bb.query(&g, &[x], &[y], z).unwrap().separated
        };
        assert!(sep(&mut bb, 0, 1, &[])); // D ⟂ I
        assert!(!sep(&mut bb, 0, 1, &[2])); // collider G observed
        assert!(!sep(&mut bb, 0, 1, &[3])); // descendant L observed
        assert!(sep(&mut bb, 0, 4, &[])); // D ⟂ S
        assert!(!sep(&mut bb, 0, 4, &[3])); // D - G - I - S opened by L
        assert!(sep(&mut bb, 0, 4, &[3, 1])); // ... and closed again by I
        assert!(!sep(&mut bb, 3, 4, &[])); // L <- G <- I -> S
        assert!(sep(&mut bb, 3, 4, &[2])); // blocked by G
        let r = bb.query(&g, &[0], &[4], &[3]).unwrap();
        let w = r.witness.unwrap();
        assert_eq!(w, vec![0, 2, 1, 4]);
        check_active_path(&g, &w, &[3]).unwrap();
    }

    #[test]
    fn scratch_is_clean_after_errors_and_hits() {
        let g = Dag::new(4, &[(0, 1), (1, 2), (2, 3)]).unwrap();
        let mut bb = BayesBall::new();
        assert!(bb.query(&g, &[0], &[3], &[3]).is_err());
        assert!(!bb.query(&g, &[0], &[3], &[]).unwrap().separated);
        assert!(bb.query(&g, &[0], &[3], &[2]).unwrap().separated);
        assert!(bb.marks.iter().all(|&m| m == 0));
        assert!(bb.visited.iter().all(|&w| w == 0));
        // witness starts at the last X node on the way
        let r = bb.query(&g, &[0, 1], &[3], &[]).unwrap();
        assert_eq!(r.witness, Some(vec![1, 2, 3]));
    }
}
