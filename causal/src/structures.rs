//! Deterministic enumeration of small structures, fewest edges first: the search space of the
//! errata catalogue (docs/THEORY.md, "each with a minimal generated counterexample") and of anyone
//! who wants the smallest structure with some property.
//!
//! For each (d, m) in the order given, the enumerated edges ("slots") are, in this order:
//! g→r (by latent), r→g (by latent), g→g (by parent, then child), a→g (by child, then action),
//! a→r (by action), policy g→a (by action, then latent) — each kind only if selected by
//! [`SlotKinds`]; g→r and g→g are always enumerated. A structure is a bit pattern over the
//! slots; patterns come by number of edges, then by value read as a binary number (slot b is
//! bit b). So the first structure with a property is a minimal one (fewest edges) and the
//! answer is the same on every machine.
//!
//! ```
//! use adacred_causal::structures::{SlotKinds, enumerate};
//! // d = 2, m = 0, with r→g: 2 + 2 + 4 = 8 slots, 2^8 structures, the empty one first
//! let all: Vec<_> = enumerate(&[(2, 0)], SlotKinds { r_to_g: true, ..SlotKinds::NONE }, true)
//!     .unwrap()
//!     .collect();
//! assert_eq!(all.len(), 256);
//! assert_eq!(all[0].n_edges(), 0);
//! assert!(all[1].g_to_r(0)); // then one edge, in slot order
//! ```
//!
//! # Complexity
//! 2^slots structures per (d, m), produced lazily (Gosper's next-combination step), O(slots)
//! each.

use crate::error::{CausalError, Result};
use crate::masks::Masks;

/// The largest number of slots one (d, m) may have (2^20 ≈ 10⁶ structures).
pub const MAX_SLOTS: usize = 20;

/// One edge slot of the enumeration (one bit of a pattern).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// g_i → r.
    GToR(usize),
    /// r → g_i.
    RToG(usize),
    /// g_j → g_i, as (child i, parent j).
    GToG(usize, usize),
    /// a_k → g_i, as (child i, action k).
    AToG(usize, usize),
    /// a_k → r.
    AToR(usize),
    /// Policy edge g_j → a_k (same slice), as (action k, latent j).
    Policy(usize, usize),
}

/// Which optional slot kinds an enumeration varies (g→r and g→g always are).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SlotKinds {
    /// Reward → latent edges.
    pub r_to_g: bool,
    /// Action → latent edges.
    pub a_to_g: bool,
    /// Action → reward edges.
    pub a_to_r: bool,
    /// Behavior-policy edges latent → action.
    pub policy: bool,
}

impl SlotKinds {
    /// No optional kind: g→r and g→g only.
    pub const NONE: SlotKinds = SlotKinds {
        r_to_g: false,
        a_to_g: false,
        a_to_r: false,
        policy: false,
    };
}

/// The slots of a (d, m) search, in bit order (module docs).
pub fn slots(d: usize, m: usize, kinds: SlotKinds) -> Vec<Slot> {
    let mut s: Vec<Slot> = (0..d).map(Slot::GToR).collect();
    if kinds.r_to_g {
        s.extend((0..d).map(Slot::RToG));
    }
    for j in 0..d {
        s.extend((0..d).map(|i| Slot::GToG(i, j)));
    }
    if kinds.a_to_g {
        for i in 0..d {
            s.extend((0..m).map(|a| Slot::AToG(i, a)));
        }
    }
    if kinds.a_to_r {
        s.extend((0..m).map(Slot::AToR));
    }
    if kinds.policy {
        for a in 0..m {
            s.extend((0..d).map(|j| Slot::Policy(a, j)));
        }
    }
    s
}

/// The masks of pattern `bits` over `slots` (every g→o edge set to `observed`).
///
/// # Errors
/// [`CausalError::InvalidParam`] for d = 0 or a slot index out of range for (d, m).
pub fn build(d: usize, m: usize, slots: &[Slot], bits: u64, observed: bool) -> Result<Masks> {
    let mut ms = Masks::empty(d, m)?;
    for i in 0..d {
        ms.set_g_to_o(i, observed)?;
    }
    for (b, s) in slots.iter().enumerate() {
        if bits >> b & 1 == 0 {
            continue;
        }
        match *s {
            Slot::GToR(i) => ms.set_g_to_r(i, true)?,
            Slot::RToG(i) => ms.set_r_to_g(i, true)?,
            Slot::GToG(i, j) => ms.set_g_to_g(i, j, true)?,
            Slot::AToG(i, a) => ms.set_a_to_g(i, a, true)?,
            Slot::AToR(a) => ms.set_a_to_r(a, true)?,
            Slot::Policy(a, j) => ms.set_policy(a, j, true)?,
        }
    }
    Ok(ms)
}

/// The next larger number with the same number of ones (Gosper's hack), if it fits `n` bits.
fn next_same_popcount(p: u64, n: usize) -> Option<u64> {
    if p == 0 {
        return None;
    }
    let c = p & p.wrapping_neg();
    let r = p + c;
    let next = (((r ^ p) >> 2) / c) | r;
    (next < 1u64 << n).then_some(next)
}

/// The iterator of [`enumerate`]: masks by (d, m), then edges, then pattern value.
#[derive(Debug, Clone)]
pub struct Structures {
    dims: Vec<(usize, usize)>,
    kinds: SlotKinds,
    observed: bool,
    /// Index into `dims` of the current space.
    space: usize,
    slots: Vec<Slot>,
    /// Current number of edges and the next pattern with that many (`None`: advance k).
    edges: usize,
    next: Option<u64>,
}

impl Structures {
    fn start_space(&mut self) {
        if let Some(&(d, m)) = self.dims.get(self.space) {
            self.slots = slots(d, m, self.kinds);
            self.edges = 0;
            self.next = Some(0);
        }
    }
}

impl Iterator for Structures {
    type Item = Masks;

    fn next(&mut self) -> Option<Masks> {
        loop {
            let &(d, m) = self.dims.get(self.space)?;
            let n = self.slots.len();
            if let Some(p) = self.next {
                self.next = next_same_popcount(p, n);
                // d ≥ 1 and the slots were checked by `enumerate`
                return Some(
                    build(d, m, &self.slots, p, self.observed).expect("validated by enumerate"),
                );
            }
            if self.edges < n {
                self.edges += 1;
                self.next = Some((1u64 << self.edges) - 1);
            } else {
                self.space += 1;
                self.start_space();
            }
        }
    }
}

/// Every structure over `dims` (pairs (d, m), in order), varying the slots of `kinds`, with
/// every latent observed (`g_to_o = 1`) or none: see the module docs for the order.
///
/// # Errors
/// [`CausalError::InvalidParam`] for d = 0, or more than [`MAX_SLOTS`] slots in one (d, m).
pub fn enumerate(dims: &[(usize, usize)], kinds: SlotKinds, observed: bool) -> Result<Structures> {
    for &(d, m) in dims {
        Masks::empty(d, m)?;
        let n = slots(d, m, kinds).len();
        if n > MAX_SLOTS {
            return Err(CausalError::InvalidParam {
                name: "slots",
                value: format!("{n} (d = {d}, m = {m})"),
                allowed: format!("<= {MAX_SLOTS} (search space too large)"),
            });
        }
    }
    let mut s = Structures {
        dims: dims.to_vec(),
        kinds,
        observed,
        space: 0,
        slots: Vec::new(),
        edges: 0,
        next: None,
    };
    s.start_space();
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_for_one_and_two_latents() {
        let count =
            |dims: &[(usize, usize)], k: SlotKinds| enumerate(dims, k, true).unwrap().count();
        // d = 1: g→r, g→g: 4; d = 2: 2 + 4 slots: 64
        assert_eq!(count(&[(1, 0)], SlotKinds::NONE), 4);
        assert_eq!(count(&[(2, 0)], SlotKinds::NONE), 64);
        assert_eq!(count(&[(1, 0), (2, 0)], SlotKinds::NONE), 68);
        let all = SlotKinds {
            r_to_g: true,
            a_to_g: true,
            a_to_r: true,
            policy: true,
        };
        // d = 1, m = 1: g→r, r→g, g→g, a→g, a→r, policy = 6 slots
        assert_eq!(count(&[(1, 1)], all), 64);
        // d = 2, m = 1: 2 + 2 + 4 + 2 + 1 + 2 = 13 slots
        assert_eq!(count(&[(2, 1)], all), 1 << 13);
        assert!(enumerate(&[(0, 0)], SlotKinds::NONE, true).is_err());
        assert!(enumerate(&[(4, 1)], all, true).is_err());
    }

    #[test]
    fn order_is_by_edges_then_value_and_every_structure_is_distinct() {
        let v: Vec<Masks> = enumerate(&[(2, 0)], SlotKinds::NONE, false)
            .unwrap()
            .collect();
        let edges: Vec<usize> = v.iter().map(Masks::n_edges).collect();
        assert!(edges.windows(2).all(|w| w[0] <= w[1]));
        for i in 0..v.len() {
            assert!(!v[i].g_to_o(0));
            for j in 0..i {
                assert_ne!(v[i], v[j]);
            }
        }
        // the one-edge structures follow the slot order
        assert!(v[1].g_to_r(0) && v[2].g_to_r(1) && v[3].g_to_g(0, 0) && v[4].g_to_g(1, 0));
        // same order as sorting all patterns by (ones, value)
        let sl = slots(2, 0, SlotKinds::NONE);
        let mut p: Vec<u64> = (0..1u64 << sl.len()).collect();
        p.sort_by_key(|&p| (p.count_ones(), p));
        let by_sort: Vec<Masks> = p
            .iter()
            .map(|&b| build(2, 0, &sl, b, false).unwrap())
            .collect();
        assert_eq!(v, by_sort);
    }
}
