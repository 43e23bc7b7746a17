//! Per-edge values of the lagged structure: one matrix with rows = targets (g_t, r_t) and
//! columns = lagged candidates L_{t-1} = (g_{t-1}, a_{t-1}, r_{t-1}).
//!
//! Every recovery method (FullCI, Lasso, masked world model) reports p-values, effects or scores
//! in this one layout, so results can be put side by side and mapped onto [`Masks`] blocks.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{CausalError, Result};
use crate::masks::Masks;
use crate::var::{Node, Var};

/// A block of the masks, as named in `masks.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Block {
    /// g_{t-1} → g_t (d × d).
    GToG,
    /// a_{t-1} → g_t (d × m).
    AToG,
    /// r_{t-1} → g_t (d).
    RToG,
    /// g_{t-1} → r_t (d).
    GToR,
    /// a_{t-1} → r_t (m).
    AToR,
}

impl Block {
    /// All blocks, in `masks.json` order.
    pub const ALL: [Block; 5] = [
        Block::GToG,
        Block::AToG,
        Block::RToG,
        Block::GToR,
        Block::AToR,
    ];

    /// The JSON field name.
    pub fn name(self) -> &'static str {
        match self {
            Block::GToG => "g_to_g",
            Block::AToG => "a_to_g",
            Block::RToG => "r_to_g",
            Block::GToR => "g_to_r",
            Block::AToR => "a_to_r",
        }
    }

    /// Which block the edge `parent@-1 → child@0` belongs to (`None` for r → r, which no mask
    /// block holds).
    pub fn of(child: Node, parent: Node) -> Option<Block> {
        match (child, parent) {
            (Node::Latent(_), Node::Latent(_)) => Some(Block::GToG),
            (Node::Latent(_), Node::Action(_)) => Some(Block::AToG),
            (Node::Latent(_), Node::Reward) => Some(Block::RToG),
            (Node::Reward, Node::Latent(_)) => Some(Block::GToR),
            (Node::Reward, Node::Action(_)) => Some(Block::AToR),
            _ => None,
        }
    }
}

/// Values per (target, candidate): rows `[g_0@0 .. g_{d-1}@0, r@0]`, columns
/// `[g_0@-1 .. g_{d-1}@-1, a_0@-1 .. a_{m-1}@-1, r@-1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeMatrix {
    d: usize,
    m: usize,
    values: DMatrix<f64>,
}

/// Block-wise values in the `masks.json` layout (row = child), e.g. p-values for `--json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockValues {
    /// g_{t-1} → g_t, d × d.
    pub g_to_g: Vec<Vec<f64>>,
    /// a_{t-1} → g_t, d × m.
    pub a_to_g: Vec<Vec<f64>>,
    /// r_{t-1} → g_t, d.
    pub r_to_g: Vec<f64>,
    /// g_{t-1} → r_t, d.
    pub g_to_r: Vec<f64>,
    /// a_{t-1} → r_t, m.
    pub a_to_r: Vec<f64>,
    /// r_{t-1} → r_t (no mask block; reported for completeness).
    pub r_to_r: f64,
}

impl EdgeMatrix {
    /// A (d+1) × (d+m+1) matrix filled with `fill`.
    pub fn filled(d: usize, m: usize, fill: f64) -> Self {
        EdgeMatrix {
            d,
            m,
            values: DMatrix::from_element(d + 1, d + m + 1, fill),
        }
    }

    /// The 0/1 matrix of the true edges of `masks`.
    pub fn from_masks(masks: &Masks) -> Self {
        let (d, m) = (masks.d(), masks.m());
        let mut e = EdgeMatrix::filled(d, m, 0.0);
        let b = |x: bool| x as u8 as f64;
        for i in 0..d {
            for j in 0..d {
                e.values[(i, j)] = b(masks.g_to_g(i, j));
            }
            for k in 0..m {
                e.values[(i, d + k)] = b(masks.a_to_g(i, k));
            }
            e.values[(i, d + m)] = b(masks.r_to_g(i));
            e.values[(d, i)] = b(masks.g_to_r(i));
        }
        for k in 0..m {
            e.values[(d, d + k)] = b(masks.a_to_r(k));
        }
        e
    }

    /// Number of latents.
    pub fn d(&self) -> usize {
        self.d
    }
    /// Number of action dimensions.
    pub fn m(&self) -> usize {
        self.m
    }
    /// The raw matrix.
    pub fn values(&self) -> &DMatrix<f64> {
        &self.values
    }
    /// Target variables (rows), time 0.
    pub fn targets(&self) -> Vec<Var> {
        (0..self.d)
            .map(|i| Var::g(i, 0))
            .chain(std::iter::once(Var::r(0)))
            .collect()
    }
    /// Candidate variables (columns), time -1.
    pub fn candidates(&self) -> Vec<Var> {
        (0..self.d)
            .map(|j| Var::g(j, -1))
            .chain((0..self.m).map(|k| Var::a(k, -1)))
            .chain(std::iter::once(Var::r(-1)))
            .collect()
    }
    /// Row of a target variable (`g_i@0` or `r@0`).
    pub fn row_of(&self, v: Var) -> Result<usize> {
        let bad = |why: &str| CausalError::UnknownVariable {
            var: v,
            why: why.into(),
        };
        if v.time != 0 {
            return Err(bad("targets are at time 0"));
        }
        match v.node {
            Node::Latent(i) if i < self.d => Ok(i),
            Node::Reward => Ok(self.d),
            _ => Err(bad("targets are g_i@0 (i < d) or r@0")),
        }
    }
    /// Column of a candidate variable (`g_j@-1`, `a_k@-1`, `r@-1`).
    pub fn col_of(&self, v: Var) -> Result<usize> {
        let bad = |why: &str| CausalError::UnknownVariable {
            var: v,
            why: why.into(),
        };
        if v.time != -1 {
            return Err(bad("candidates are at time -1"));
        }
        match v.node {
            Node::Latent(j) if j < self.d => Ok(j),
            Node::Action(k) if k < self.m => Ok(self.d + k),
            Node::Reward => Ok(self.d + self.m),
            _ => Err(bad("candidate index out of range")),
        }
    }
    /// Value of the edge `candidate → target`.
    ///
    /// # Errors
    /// [`CausalError::UnknownVariable`] for variables outside the layout.
    pub fn get(&self, target: Var, candidate: Var) -> Result<f64> {
        Ok(self.values[(self.row_of(target)?, self.col_of(candidate)?)])
    }
    /// Sets the value of the edge `candidate → target`.
    ///
    /// # Errors
    /// [`CausalError::UnknownVariable`] for variables outside the layout.
    pub fn set(&mut self, target: Var, candidate: Var, value: f64) -> Result<()> {
        let (r, c) = (self.row_of(target)?, self.col_of(candidate)?);
        self.values[(r, c)] = value;
        Ok(())
    }

    /// Masks whose edges are the entries where `selected(value)` holds; `g_to_o` is set to 1
    /// for every latent (lagged data say nothing about rendering), no policy block.
    pub fn to_masks(&self, selected: impl Fn(f64) -> bool) -> Masks {
        let (d, m) = (self.d, self.m);
        let mut out = Masks::empty(d, m).expect("d >= 1 by construction");
        for i in 0..d {
            for j in 0..d {
                out.set_g_to_g(i, j, selected(self.values[(i, j)]))
                    .expect("in range");
            }
            for k in 0..m {
                out.set_a_to_g(i, k, selected(self.values[(i, d + k)]))
                    .expect("in range");
            }
            out.set_r_to_g(i, selected(self.values[(i, d + m)]))
                .expect("in range");
            out.set_g_to_r(i, selected(self.values[(d, i)]))
                .expect("in range");
        }
        for k in 0..m {
            out.set_a_to_r(k, selected(self.values[(d, d + k)]))
                .expect("in range");
        }
        out
    }

    /// The values split into `masks.json` blocks.
    pub fn blocks(&self) -> BlockValues {
        let (d, m) = (self.d, self.m);
        let v = &self.values;
        BlockValues {
            g_to_g: (0..d)
                .map(|i| (0..d).map(|j| v[(i, j)]).collect())
                .collect(),
            a_to_g: (0..d)
                .map(|i| (0..m).map(|k| v[(i, d + k)]).collect())
                .collect(),
            r_to_g: (0..d).map(|i| v[(i, d + m)]).collect(),
            g_to_r: (0..d).map(|j| v[(d, j)]).collect(),
            a_to_r: (0..m).map(|k| v[(d, d + k)]).collect(),
            r_to_r: v[(d, d + m)],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masks_round_trip_through_edge_matrix() {
        let mut m = Masks::empty(3, 2).unwrap();
        m.set_g_to_g(0, 2, true).unwrap();
        m.set_a_to_g(1, 1, true).unwrap();
        m.set_r_to_g(2, true).unwrap();
        m.set_g_to_r(1, true).unwrap();
        m.set_a_to_r(0, true).unwrap();
        // a second action dimension: its a→r column is d + 1 (d + 0 = d − 0 hides an offset
        // sign for the first)
        m.set_a_to_r(1, true).unwrap();
        let e = EdgeMatrix::from_masks(&m);
        assert_eq!(e.to_masks(|x| x > 0.5), m);
        assert_eq!(e.get(Var::g(1, 0), Var::a(1, -1)).unwrap(), 1.0);
        assert_eq!(e.get(Var::r(0), Var::g(1, -1)).unwrap(), 1.0);
        assert_eq!(e.get(Var::r(0), Var::g(0, -1)).unwrap(), 0.0);
        assert!(e.get(Var::g(3, 0), Var::g(0, -1)).is_err());
        assert!(e.get(Var::g(0, -1), Var::g(0, -1)).is_err());
        let b = e.blocks();
        assert_eq!(b.a_to_g[1], vec![0.0, 1.0]);
        assert_eq!(b.r_to_g, vec![0.0, 0.0, 1.0]);
        assert_eq!(Block::of(Node::Reward, Node::Reward), None);
    }

    /// Every cell distinct (value = 10·row + column), so each block entry names its cell: the
    /// blocks read the right row and column for every latent, action and r, and the indices
    /// just past each range are refused.
    #[test]
    fn blocks_and_indices_address_every_cell() {
        let (d, m) = (3, 2);
        let mut e = EdgeMatrix::filled(d, m, 0.0);
        assert_eq!((e.d(), e.m()), (d, m));
        for (i, t) in e.targets().into_iter().enumerate() {
            for (j, c) in e.candidates().into_iter().enumerate() {
                e.set(t, c, (10 * i + j) as f64).unwrap();
            }
        }
        let cell = |i: usize, j: usize| (10 * i + j) as f64;
        let b = e.blocks();
        for i in 0..d {
            for j in 0..d {
                assert_eq!(b.g_to_g[i][j], cell(i, j));
            }
            for k in 0..m {
                assert_eq!(b.a_to_g[i][k], cell(i, d + k));
            }
            assert_eq!(b.r_to_g[i], cell(i, d + m));
            assert_eq!(b.g_to_r[i], cell(d, i));
        }
        for k in 0..m {
            assert_eq!(b.a_to_r[k], cell(d, d + k));
        }
        assert_eq!(b.r_to_r, cell(d, d + m));
        assert_eq!(e.col_of(Var::a(m - 1, -1)).unwrap(), d + m - 1);
        assert_eq!(e.col_of(Var::r(-1)).unwrap(), d + m);
        for bad in [Var::a(m, -1), Var::g(d, -1), Var::g(0, 0)] {
            assert!(e.col_of(bad).is_err(), "{bad:?}");
        }
        assert!(e.row_of(Var::g(d, 0)).is_err());
    }
}
