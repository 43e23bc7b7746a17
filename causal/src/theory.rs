//! Set-valued theory functions on the summary graph (docs/THEORY.md): g^min, the compact set, the
//! distractors, and the conditioning set S_t of corrected Theorem 1.
//!
//! The summary graph has nodes g_0..g_{d-1} and r, edges g_j → g_i (`c_gg[i][j]`), g_i → r
//! (`c_gr[i]`) and r → g_i (`c_rg[i]`); action and policy edges are excluded.

use crate::masks::Masks;

/// g^min: the latents with a directed path to the reward in the summary graph
/// (paper §3.1 Theorem 1; docs/THEORY.md — transitive closure, not one hop).
///
/// Computed by reverse breadth-first search from the reward parents along g→g edges.
///
/// # Complexity
/// O(d²).
///
/// ```
/// use adacred_causal::{Masks, g_min};
/// let mut m = Masks::empty(3, 0).unwrap();
/// m.set_g_to_r(0, true).unwrap();
/// m.set_g_to_g(0, 1, true).unwrap(); // g1 -> g0 -> r
/// m.set_g_to_g(2, 0, true).unwrap(); // g0 -> g2 (g2 does not reach r)
/// assert_eq!(g_min(&m), vec![0, 1]);
/// ```
pub fn g_min(masks: &Masks) -> Vec<usize> {
    let d = masks.d();
    let mut in_set = vec![false; d];
    let mut stack: Vec<usize> = (0..d).filter(|&i| masks.g_to_r(i)).collect();
    for &i in &stack {
        in_set[i] = true;
    }
    while let Some(l) = stack.pop() {
        for (j, seen) in in_set.iter_mut().enumerate() {
            if masks.g_to_g(l, j) && !*seen {
                *seen = true;
                stack.push(j);
            }
        }
    }
    (0..d).filter(|&i| in_set[i]).collect()
}

/// Membership vector of [`g_min`].
pub fn g_min_mask(masks: &Masks) -> Vec<bool> {
    let mut v = vec![false; masks.d()];
    for i in g_min(masks) {
        v[i] = true;
    }
    v
}

/// The compact set of paper §3.1 (from AdaRL): i with `c_go[i]` = 1, or `c_gr[i]` = 1, or
/// `c_gg[j][i]` = 1 for some j ≠ i.
///
/// g^min is contained in it (a g^min latent has c_gr = 1 or a latent child on its path to r);
/// the inclusion is strict in general (erratum E5).
pub fn compact_set(masks: &Masks) -> Vec<usize> {
    let d = masks.d();
    (0..d)
        .filter(|&i| {
            masks.g_to_o(i) || masks.g_to_r(i) || (0..d).any(|j| j != i && masks.g_to_g(j, i))
        })
        .collect()
}

/// Latents outside g^min (no directed path to reward): the distractors.
pub fn distractors(masks: &Masks) -> Vec<usize> {
    let gm = g_min_mask(masks);
    (0..masks.d()).filter(|&i| !gm[i]).collect()
}

/// The conditioning set S_t of corrected Theorem 1 (docs/THEORY.md): the g^min latents, and
/// whether r_t belongs to it (true iff some `c_rg[i]` = 1 with i ∈ g^min).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SufficientSet {
    /// Latent indices of g^min_t.
    pub latents: Vec<usize>,
    /// Whether r_t is included.
    pub reward: bool,
}

/// S_t = g^min_t ∪ {r_t if some r→g edge enters g^min} (corrected Theorem 1).
///
/// ```
/// use adacred_causal::{Masks, sufficient_set};
/// // E1's minimal case: g0 -> r, r -> g0, g0 -> g1.
/// let mut m = Masks::empty(2, 0).unwrap();
/// m.set_g_to_r(0, true).unwrap();
/// m.set_r_to_g(0, true).unwrap();
/// m.set_g_to_g(1, 0, true).unwrap();
/// let s = sufficient_set(&m);
/// assert_eq!(s.latents, vec![0]);
/// assert!(s.reward);
/// ```
pub fn sufficient_set(masks: &Masks) -> SufficientSet {
    let latents = g_min(masks);
    let reward = latents.iter().any(|&i| masks.r_to_g(i));
    SufficientSet { latents, reward }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn g_min_is_transitive_and_ancestrally_closed() {
        // chain g3 -> g2 -> g1 -> g0 -> r, plus g4 child of g0 only
        let mut m = Masks::empty(5, 1).unwrap();
        m.set_g_to_r(0, true).unwrap();
        for i in 0..3 {
            m.set_g_to_g(i, i + 1, true).unwrap();
        }
        m.set_g_to_g(4, 0, true).unwrap();
        assert_eq!(g_min(&m), vec![0, 1, 2, 3]);
        assert_eq!(distractors(&m), vec![4]);
        let gm = g_min_mask(&m);
        for i in 0..5 {
            for j in 0..5 {
                if gm[i] && m.g_to_g(i, j) {
                    assert!(gm[j], "parent g{j} of g{i} not in g^min");
                }
            }
        }
    }

    #[test]
    fn compact_strictly_contains_minimal_example() {
        // E5: g1 feeds only g2 (non-reward); g1 compact but not minimal.
        let mut m = Masks::empty(3, 0).unwrap();
        for i in 0..3 {
            m.set_g_to_o(i, false).unwrap();
        }
        m.set_g_to_r(0, true).unwrap();
        m.set_g_to_g(2, 1, true).unwrap();
        assert_eq!(g_min(&m), vec![0]);
        assert_eq!(compact_set(&m), vec![0, 1]);
        assert!(!sufficient_set(&m).reward);
    }
}
