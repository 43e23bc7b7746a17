//! One Bayes-ball reachability sweep from a single source node that answers many targets at
//! once, with Z and An(Z) given as predicates (precomputed once for a family of queries)
//! instead of being marked per query. Shachter (1998) / Koller & Friedman (2009) Alg. 3.1, the
//! same search as [`super::bayes_ball`].
//!
//! **Same witnesses as [`super::bayes_ball::BayesBall::query`].** The sweep visits states in
//! exactly the order of that breadth-first search (seed (x, ↑); FIFO queue; parents in
//! increasing order, then children in increasing order) and records a state's predecessor when
//! the state is first discovered. The single-target search stops at the first discovered state
//! of y; every state discovered before that point is discovered in the same order with the same
//! predecessor by a sweep that does not stop (the order of discovery depends only on the states
//! processed so far, and a target is not treated differently from any other node besides the
//! stop), so the predecessor chain of y's first discovered state — the witness — is the same.
//!
//! **Node limit.** A sweep may skip every node with index ≥ `limit`. On the unrolled DBN
//! (nodes numbered slice by slice, so the limit is "slices above T") this changes nothing for
//! the nodes below it when no node at or above the limit is in Z or An(Z): a ball that enters
//! that region arrives from a parent (↓), and from a ↓ state at a node outside Z ∪ An(Z) it only
//! moves on to children, which are again above; so states above the limit never discover a
//! state below it, and the states below are discovered in the same relative order with the same
//! predecessors.

use crate::graph::Dag;

pub(crate) const NONE: u32 = u32::MAX;

/// Scratch for sweeps; grows to the largest graph it is used on and is cleaned where touched.
#[derive(Debug, Default, Clone)]
pub(crate) struct Sweep {
    visited: Vec<u64>,
    pred: Vec<u32>,
    queue: Vec<u32>,
    source: u32,
}

impl Sweep {
    pub(crate) fn new() -> Self {
        Self::default()
    }

    fn clear(&mut self, n: usize) {
        for &s in &self.queue {
            self.visited[s as usize >> 6] &= !(1u64 << (s & 63));
        }
        self.queue.clear();
        if self.pred.len() < 2 * n {
            self.pred.resize(2 * n, NONE);
            self.visited.resize((2 * n).div_ceil(64), 0);
        }
    }

    /// Number of states the last sweep discovered (its cost).
    pub(crate) fn discovered(&self) -> usize {
        self.queue.len()
    }

    /// Sweeps from `source` (seeded as arrived from a child, like an x ∈ X) over the nodes
    /// below `limit`. `in_z(v)`: v ∈ Z; `anc(v)`: v ∈ An(Z) (Z itself included);
    /// `hit(v, state)` is called on every newly discovered state (2v: ↑, 2v + 1: ↓) and returns
    /// true to stop the sweep.
    pub(crate) fn run<Z, A, H>(
        &mut self,
        dag: &Dag,
        source: usize,
        limit: usize,
        in_z: Z,
        anc: A,
        mut hit: H,
    ) where
        Z: Fn(usize) -> bool,
        A: Fn(usize) -> bool,
        H: FnMut(usize, u32) -> bool,
    {
        self.clear(dag.n());
        let limit = limit.min(dag.n()) as u32;
        let (visited, pred, queue) = (&mut self.visited, &mut self.pred, &mut self.queue);
        let s0 = 2 * source as u32;
        self.source = source as u32;
        visited[s0 as usize >> 6] |= 1u64 << (s0 & 63);
        pred[s0 as usize] = NONE;
        queue.push(s0);
        let mut head = 0;
        'bfs: while head < queue.len() {
            let s = queue[head];
            head += 1;
            let v = (s >> 1) as usize;
            let z = in_z(v);
            let up = s & 1 == 0;
            let follow_parents = if up { !z } else { anc(v) };
            if follow_parents {
                for &p in dag.pa(v) {
                    let t = 2 * p;
                    if visited[t as usize >> 6] & (1u64 << (t & 63)) == 0 {
                        visited[t as usize >> 6] |= 1u64 << (t & 63);
                        pred[t as usize] = s;
                        queue.push(t);
                        if hit(p as usize, t) {
                            break 'bfs;
                        }
                    }
                }
            }
            if !z {
                for &c in dag.ch(v) {
                    if c >= limit {
                        continue;
                    }
                    let t = 2 * c + 1;
                    if visited[t as usize >> 6] & (1u64 << (t & 63)) == 0 {
                        visited[t as usize >> 6] |= 1u64 << (t & 63);
                        pred[t as usize] = s;
                        queue.push(t);
                        if hit(c as usize, t) {
                            break 'bfs;
                        }
                    }
                }
            }
        }
    }

    /// The active path of the last sweep from its source to the node of `state` (a state it
    /// discovered), node by node, cut to start at the source's last occurrence (as
    /// [`super::bayes_ball::BayesBall::query`] trims its witness to the last X node).
    pub(crate) fn path(&self, state: u32) -> Vec<usize> {
        let mut rev: Vec<usize> = Vec::new();
        let mut s = state;
        while s != NONE {
            rev.push((s >> 1) as usize);
            s = self.pred[s as usize];
        }
        let src = self.source as usize;
        if let Some(cut) = rev.iter().position(|&v| v == src) {
            rev.truncate(cut + 1);
        }
        rev.reverse();
        rev
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsep::bayes_ball::BayesBall;

    #[test]
    fn sweep_matches_single_queries_with_witnesses() {
        // 0 -> 1 -> 2 -> 3, 0 -> 4 <- 3, 4 -> 5, 6 -> 1
        let g = Dag::new(7, &[(0, 1), (1, 2), (2, 3), (0, 4), (3, 4), (4, 5), (6, 1)]).unwrap();
        let z = [2usize, 5];
        let an = g.ancestors(&z);
        let mut sw = Sweep::new();
        let mut bb = BayesBall::new();
        for x in [0usize, 1, 3, 6] {
            let mut first = [NONE; 7];
            sw.run(
                &g,
                x,
                7,
                |v| z.contains(&v),
                |v| an[v],
                |v, s| {
                    if first[v] == NONE {
                        first[v] = s;
                    }
                    false
                },
            );
            for y in (0..7).filter(|&y| y != x && !z.contains(&y)) {
                let r = bb.query(&g, &[x], &[y], &z).unwrap();
                let w = (first[y] != NONE).then(|| sw.path(first[y]));
                assert_eq!(r.witness, w, "x = {x}, y = {y}");
            }
        }
    }
}
