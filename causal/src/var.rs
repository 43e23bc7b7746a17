//! Variable identities: latent i, action k or reward, at a time index.
//!
//! One type names a variable everywhere: in CI queries, p-value matrices, the lagged data view
//! and the unrolled DBN. In the lagged view, `time = -1` is the lagged slice L_{t-1} and
//! `time = 0` the target slice t; in an unrolled graph `time` is absolute (0..=H).
//! The text form is `g3@4`, `a0@-1`, `r@6` (the `dsep` CLI notation).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::CausalError;

/// Which variable of a time slice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Node {
    /// Latent g_i.
    Latent(usize),
    /// Action dimension a_k (for discrete actions, k = 0 is the action itself).
    Action(usize),
    /// The scalar reward r.
    Reward,
}

/// A variable at a time index: latent / action / reward with its slice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Var {
    /// Which variable.
    pub node: Node,
    /// Time index (relative lag in the lagged view, absolute in an unrolled graph).
    pub time: i64,
}

impl Var {
    /// Latent g_i at `time`.
    pub const fn g(i: usize, time: i64) -> Self {
        Var {
            node: Node::Latent(i),
            time,
        }
    }
    /// Action a_k at `time`.
    pub const fn a(k: usize, time: i64) -> Self {
        Var {
            node: Node::Action(k),
            time,
        }
    }
    /// Reward r at `time`.
    pub const fn r(time: i64) -> Self {
        Var {
            node: Node::Reward,
            time,
        }
    }
    /// The same variable shifted by `dt` slices.
    pub const fn shifted(self, dt: i64) -> Self {
        Var {
            node: self.node,
            time: self.time + dt,
        }
    }
    /// Whether this is a latent.
    pub const fn is_latent(&self) -> bool {
        matches!(self.node, Node::Latent(_))
    }
}

impl fmt::Display for Node {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Node::Latent(i) => write!(f, "g{i}"),
            Node::Action(k) => write!(f, "a{k}"),
            Node::Reward => write!(f, "r"),
        }
    }
}

impl fmt::Display for Var {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}", self.node, self.time)
    }
}

impl FromStr for Node {
    type Err = CausalError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        let bad = || {
            CausalError::Parse(format!(
                "`{s}` is not a variable name (expected g<i>, a<k> or r)"
            ))
        };
        if s == "r" {
            return Ok(Node::Reward);
        }
        let (head, idx) = s.split_at(s.find(|c: char| c.is_ascii_digit()).ok_or_else(bad)?);
        let idx: usize = idx.parse().map_err(|_| bad())?;
        match head {
            "g" => Ok(Node::Latent(idx)),
            "a" => Ok(Node::Action(idx)),
            _ => Err(bad()),
        }
    }
}

impl FromStr for Var {
    type Err = CausalError;
    /// Parses `g3@4`, `a0@-1`, `r@6`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        let (node, time) = s.split_once('@').ok_or_else(|| {
            CausalError::Parse(format!("`{s}`: expected <var>@<time>, e.g. g3@4 or r@6"))
        })?;
        let time: i64 = time
            .parse()
            .map_err(|_| CausalError::Parse(format!("`{s}`: time `{time}` is not an integer")))?;
        Ok(Var {
            node: node.parse()?,
            time,
        })
    }
}

/// Parses a comma-separated list of variables (`g0@1,r@3`); the empty string is the empty set.
///
/// # Errors
/// [`CausalError::Parse`] naming the first bad item.
pub fn parse_var_list(s: &str) -> Result<Vec<Var>, CausalError> {
    s.split(',')
        .map(str::trim)
        .filter(|x| !x.is_empty())
        .map(str::parse)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_parse_round_trip() {
        for v in [Var::g(3, 4), Var::a(0, -1), Var::r(6)] {
            let s = v.to_string();
            assert_eq!(s.parse::<Var>().unwrap(), v, "{s}");
        }
        assert_eq!(Var::g(3, 4).to_string(), "g3@4");
        assert!("x3@1".parse::<Var>().is_err());
        assert!("g3".parse::<Var>().is_err());
        assert!("g@1".parse::<Var>().is_err());
        assert_eq!(
            parse_var_list("g0@1, r@2").unwrap(),
            vec![Var::g(0, 1), Var::r(2)]
        );
        assert!(parse_var_list("").unwrap().is_empty());
    }
}
