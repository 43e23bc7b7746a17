//! d-separation by brute force: enumerate the simple paths of the skeleton from every x ∈ X
//! and test each against the definition (Pearl 1988, *Probabilistic Reasoning in Intelligent
//! Systems*, §3.3.1): every collider in Z or with a descendant in Z, every other interior node
//! outside Z.
//!
//! The test of an interior node is applied as soon as both of its path neighbours are known
//! (a blocked prefix cannot be part of an active path), and a path stops at its first node in
//! Y. Descendant checks use their own depth-first search, not the ancestor marking of the
//! other two implementations. Cost is exponential in general: for small graphs and tests only;
//! the search gives up with an error after a step budget.

use crate::dsep::{DsepGraph, DsepResult, IN_X, IN_Y, IN_Z, prepare};
use crate::error::{CausalError, Result};
use crate::graph::Dag;

/// Default step budget of [`d_separated`] (path extensions tried).
pub const DEFAULT_MAX_STEPS: u64 = 20_000_000;

/// X ⟂ Y | Z by path enumeration with the default step budget.
///
/// # Errors
/// As [`crate::dsep::bayes_ball::d_separated`]; [`CausalError::InvalidParam`] (`max_steps`)
/// when the enumeration exceeds [`DEFAULT_MAX_STEPS`].
///
/// ```
/// use adacred_causal::graph::Dag;
/// use adacred_causal::dsep::paths::d_separated;
/// let g = Dag::new(3, &[(1, 0), (1, 2)]).unwrap(); // fork 0 <- 1 -> 2
/// let r = d_separated(&g, &[0], &[2], &[]).unwrap();
/// assert_eq!(r.witness, Some(vec![0, 1, 2]));
/// assert!(d_separated(&g, &[0], &[2], &[1]).unwrap().separated);
/// ```
pub fn d_separated<G: DsepGraph + ?Sized>(
    g: &G,
    x: &[G::Node],
    y: &[G::Node],
    z: &[G::Node],
) -> Result<DsepResult<G::Node>> {
    d_separated_with_budget(g, x, y, z, DEFAULT_MAX_STEPS)
}

/// As [`d_separated`] with an explicit step budget.
///
/// # Errors
/// As [`d_separated`], with `max_steps` in place of the default budget.
pub fn d_separated_with_budget<G: DsepGraph + ?Sized>(
    g: &G,
    x: &[G::Node],
    y: &[G::Node],
    z: &[G::Node],
    max_steps: u64,
) -> Result<DsepResult<G::Node>> {
    let dag = g.dag();
    let q = prepare(g, x, y, z)?;
    let mut s = Search {
        dag,
        marks: &q.marks,
        z: &q.z,
        open: vec![None; dag.n()],
        on_path: vec![false; dag.n()],
        path: Vec::new(),
        steps: 0,
        max_steps,
    };
    for &x0 in &q.x {
        s.path.clear();
        s.path.push(x0);
        s.on_path[x0] = true;
        let found = s.extend()?;
        s.on_path[x0] = false;
        if found {
            // start at the last X node on the path, so the interior avoids X
            let start = s
                .path
                .iter()
                .rposition(|&i| q.marks[i] & IN_X != 0)
                .unwrap_or(0);
            return Ok(DsepResult {
                separated: false,
                witness: Some(s.path[start..].iter().map(|&i| g.node(i)).collect()),
            });
        }
    }
    Ok(DsepResult::separated())
}

struct Search<'a> {
    dag: &'a Dag,
    marks: &'a [u8],
    z: &'a [usize],
    /// memo: collider v is open (v ∈ Z or a descendant of v in Z)
    open: Vec<Option<bool>>,
    on_path: Vec<bool>,
    path: Vec<usize>,
    steps: u64,
    max_steps: u64,
}

impl Search<'_> {
    fn collider_open(&mut self, v: usize) -> bool {
        if let Some(b) = self.open[v] {
            return b;
        }
        let desc = self.dag.descendants(&[v]);
        let b = self.z.iter().any(|&zz| desc[zz]);
        self.open[v] = Some(b);
        b
    }

    /// Depth-first extension of `self.path`; true when it ends in Y (the path is kept).
    fn extend(&mut self) -> Result<bool> {
        let v = *self.path.last().unwrap_or(&0);
        let prev = if self.path.len() >= 2 {
            Some(self.path[self.path.len() - 2])
        } else {
            None
        };
        let parents: Vec<usize> = self.dag.parents(v).collect();
        let children: Vec<usize> = self.dag.children(v).collect();
        for (w, w_is_parent) in parents
            .into_iter()
            .map(|w| (w, true))
            .chain(children.into_iter().map(|w| (w, false)))
        {
            if self.on_path[w] {
                continue;
            }
            self.steps += 1;
            if self.steps > self.max_steps {
                return Err(CausalError::InvalidParam {
                    name: "max_steps",
                    value: self.max_steps.to_string(),
                    allowed: "enough steps for this graph; path enumeration is exponential, \
                              use dsep::bayes_ball for large graphs"
                        .into(),
                });
            }
            if let Some(u) = prev {
                let collider = self.dag.has_edge(u, v) && w_is_parent;
                if collider {
                    if !self.collider_open(v) {
                        continue;
                    }
                } else if self.marks[v] & IN_Z != 0 {
                    continue;
                }
            }
            self.path.push(w);
            if self.marks[w] & IN_Y != 0 {
                return Ok(true);
            }
            self.on_path[w] = true;
            let found = self.extend()?;
            if found {
                return Ok(true);
            }
            self.on_path[w] = false;
            self.path.pop();
        }
        Ok(false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budget_is_a_typed_error() {
        // complete DAG: the second extension (0 -> 1 -> 2) already exceeds a budget of one step
        let n = 14;
        let edges: Vec<(usize, usize)> = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .collect();
        let g = Dag::new(n, &edges).unwrap();
        let e = d_separated_with_budget(&g, &[0], &[n - 1], &[], 1).unwrap_err();
        assert!(e.to_string().contains("max_steps"), "{e}");
    }

    #[test]
    fn a_budget_of_exactly_the_steps_taken_is_enough() {
        // chain 0 -> 1 -> 2: the search tries 0 -> 1, then 1 -> 2 (the way back to 0 is on
        // the path and not counted): two steps
        let g = Dag::new(3, &[(0, 1), (1, 2)]).unwrap();
        let r = d_separated_with_budget(&g, &[0], &[2], &[], 2).unwrap();
        assert_eq!(r.witness, Some(vec![0, 1, 2]));
        assert!(d_separated_with_budget(&g, &[0], &[2], &[], 1).is_err());
    }
}
