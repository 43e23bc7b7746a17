//! Display names of a dataset's variables: the user's column names (from a `--schema`) or the
//! canonical `g0…`, `a0…`, `r`, carried from the loader into every output.
//!
//! The lag notation is one everywhere: `NAME@t-1` / `NAME@t` in tables, figures and exports
//! (a lagged-view column), `NAME@-1` / `NAME@0` when a user types a lagged-view variable
//! (`ci-test`), and `NAME@4` for an absolute time in an unrolled graph (`dsep`).

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::error::{CausalError, Result};
use crate::var::{Node, Var};

/// Names of the d latents, the m action dimensions and the reward, in Tigramite's variable
/// order `[g…, a…, r]`.
///
/// ```
/// use adacred_causal::{Node, Var, VarNames};
/// let n = VarNames::new(vec!["price".into(), "stock".into()], vec!["order".into()], "profit".into()).unwrap();
/// assert_eq!(n.node(Node::Latent(1)), "stock");
/// assert_eq!(n.lagged_label(Var::g(0, -1)), "price@t-1");
/// assert_eq!(n.parse_var("order@-1").unwrap(), Var::a(0, -1));
/// assert_eq!(n.parse_var("g1@0").unwrap(), Var::g(1, 0)); // canonical names still work
/// assert_eq!(n.all(), ["price", "stock", "order", "profit"]);
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VarNames {
    /// Latent names, g0 … g{d-1}.
    pub g: Vec<String>,
    /// Action names, a0 … a{m-1} (may be empty).
    pub a: Vec<String>,
    /// Reward name.
    pub r: String,
}

/// Whether `s` can be a variable name: non-empty, without `@`, `,`, quotes or surrounding
/// whitespace (those would make the `NAME@lag` notation and the CSV exports ambiguous).
fn check_name(s: &str) -> Result<()> {
    let bad = |why: &str| {
        Err(CausalError::InvalidParam {
            name: "variable name",
            value: format!("`{s}`"),
            allowed: why.to_string(),
        })
    };
    if s.is_empty() {
        return bad("a non-empty name");
    }
    if s.trim() != s {
        return bad("a name without leading or trailing whitespace");
    }
    if s.contains(['@', ',', '"', '\'', '\n', '\r', '<', '>', '&']) {
        return bad("a name without @ , quotes, < > & or line breaks");
    }
    Ok(())
}

impl VarNames {
    /// The canonical names `g0…g{d-1}`, `a0…a{m-1}`, `r`.
    pub fn canonical(d: usize, m: usize) -> Self {
        VarNames {
            g: (0..d).map(|i| format!("g{i}")).collect(),
            a: (0..m).map(|k| format!("a{k}")).collect(),
            r: "r".into(),
        }
    }

    /// Validated names: each one non-empty and free of `@`, `,`, quotes, `< > &` and line
    /// breaks, all distinct.
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] naming the offending name.
    pub fn new(g: Vec<String>, a: Vec<String>, r: String) -> Result<Self> {
        let n = VarNames { g, a, r };
        n.check()?;
        Ok(n)
    }

    /// Checks the rules of [`VarNames::new`] (for names deserialized from a file).
    ///
    /// # Errors
    /// As [`VarNames::new`].
    pub fn check(&self) -> Result<()> {
        if self.g.is_empty() {
            return Err(CausalError::InvalidParam {
                name: "g",
                value: "[]".into(),
                allowed: "at least one latent".into(),
            });
        }
        let mut seen = HashMap::new();
        for (k, s) in self.all().into_iter().enumerate() {
            check_name(s)?;
            if let Some(prev) = seen.insert(s, k) {
                return Err(CausalError::InvalidParam {
                    name: "variable name",
                    value: format!("`{s}` (variables #{prev} and #{k})"),
                    allowed: "distinct names".into(),
                });
            }
        }
        Ok(())
    }

    /// Number of latents.
    pub fn d(&self) -> usize {
        self.g.len()
    }

    /// Number of action dimensions.
    pub fn m(&self) -> usize {
        self.a.len()
    }

    /// N = d + m + 1, the number of variables of a time slice.
    pub fn len(&self) -> usize {
        self.g.len() + self.a.len() + 1
    }

    /// Never true: a slice always has the reward.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Whether these are the canonical names of [`VarNames::canonical`].
    pub fn is_canonical(&self) -> bool {
        *self == VarNames::canonical(self.d(), self.m())
    }

    /// All names in Tigramite's order `[g…, a…, r]`.
    pub fn all(&self) -> Vec<&str> {
        self.g
            .iter()
            .chain(&self.a)
            .map(String::as_str)
            .chain(std::iter::once(self.r.as_str()))
            .collect()
    }

    /// The position of `node` in [`VarNames::all`]: g_i → i, a_k → d + k, r → d + m.
    pub fn index(&self, node: Node) -> usize {
        match node {
            Node::Latent(i) => i,
            Node::Action(k) => self.d() + k,
            Node::Reward => self.d() + self.m(),
        }
    }

    /// The node at position `i` of [`VarNames::all`] (`None` past N).
    pub fn node_at(&self, i: usize) -> Option<Node> {
        let (d, m) = (self.d(), self.m());
        match i {
            i if i < d => Some(Node::Latent(i)),
            i if i < d + m => Some(Node::Action(i - d)),
            i if i == d + m => Some(Node::Reward),
            _ => None,
        }
    }

    /// The name of `node` (its canonical name when out of range, so that printing never
    /// panics).
    pub fn node(&self, node: Node) -> &str {
        let s = match node {
            Node::Latent(i) => self.g.get(i),
            Node::Action(k) => self.a.get(k),
            Node::Reward => Some(&self.r),
        };
        match s {
            Some(s) => s,
            None => "?",
        }
    }

    /// A lagged-view column as `NAME@t-1` (time −1), `NAME@t` (time 0), `NAME@t+k`.
    pub fn lagged_label(&self, v: Var) -> String {
        let name = self.node(v.node);
        match v.time {
            0 => format!("{name}@t"),
            t if t < 0 => format!("{name}@t{t}"),
            t => format!("{name}@t+{t}"),
        }
    }

    /// A variable as typed on the command line, `NAME@time` (time as given: relative in the
    /// lagged view, absolute in an unrolled graph).
    pub fn label(&self, v: Var) -> String {
        format!("{}@{}", self.node(v.node), v.time)
    }

    /// The node called `s`: a name of these, or a canonical `g<i>` / `a<k>` / `r` in range.
    ///
    /// # Errors
    /// [`CausalError::Parse`] listing the known names when `s` is neither.
    pub fn parse_node(&self, s: &str) -> Result<Node> {
        let s = s.trim();
        if let Some(i) = self.all().iter().position(|n| *n == s) {
            return Ok(self.node_at(i).expect("position within N"));
        }
        if let Ok(node) = s.parse::<Node>() {
            let ok = match node {
                Node::Latent(i) => i < self.d(),
                Node::Action(k) => k < self.m(),
                Node::Reward => true,
            };
            if ok {
                return Ok(node);
            }
        }
        let known = self.all().join(", ");
        Err(CausalError::Parse(format!(
            "`{s}` is not a variable of this dataset (known: {known})"
        )))
    }

    /// `NAME@time` → the variable (the `@time` part as in [`Var`]'s text form).
    ///
    /// # Errors
    /// [`CausalError::Parse`] naming the item.
    pub fn parse_var(&self, s: &str) -> Result<Var> {
        let s = s.trim();
        let (name, time) = s.rsplit_once('@').ok_or_else(|| {
            CausalError::Parse(format!(
                "`{s}`: expected <name>@<time>, e.g. {}@-1",
                self.node(Node::Latent(0))
            ))
        })?;
        let time: i64 = time
            .trim()
            .parse()
            .map_err(|_| CausalError::Parse(format!("`{s}`: time `{time}` is not an integer")))?;
        Ok(Var {
            node: self.parse_node(name)?,
            time,
        })
    }

    /// A comma-separated list of [`VarNames::parse_var`] items; empty → the empty set.
    ///
    /// # Errors
    /// [`CausalError::Parse`] naming the first bad item.
    pub fn parse_var_list(&self, s: &str) -> Result<Vec<Var>> {
        s.split(',')
            .map(str::trim)
            .filter(|x| !x.is_empty())
            .map(|x| self.parse_var(x))
            .collect()
    }

    /// A list of latent indices printed with these names: `{price, stock}`.
    pub fn latent_set(&self, latents: &[usize]) -> String {
        let names: Vec<&str> = latents
            .iter()
            .map(|&i| self.node(Node::Latent(i)))
            .collect();
        format!("{{{}}}", names.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_names_are_refused_naming_them() {
        let e = VarNames::new(vec!["x".into(), "x".into()], vec![], "r".into()).unwrap_err();
        assert!(e.to_string().contains("`x`"), "{e}");
        let e = VarNames::new(vec!["a@b".into()], vec![], "r".into()).unwrap_err();
        assert!(e.to_string().contains("a@b"), "{e}");
        assert!(VarNames::new(vec![], vec![], "r".into()).is_err());
        assert!(VarNames::new(vec![" x".into()], vec![], "r".into()).is_err());
    }

    #[test]
    fn canonical_names_round_trip_and_index() {
        let n = VarNames::canonical(3, 2);
        assert!(n.is_canonical());
        assert_eq!(n.len(), 6);
        for i in 0..n.len() {
            let node = n.node_at(i).unwrap();
            assert_eq!(n.index(node), i);
            assert_eq!(n.parse_node(n.node(node)).unwrap(), node);
        }
        assert!(n.node_at(6).is_none());
        assert!(n.parse_node("g3").is_err(), "out of range");
        assert_eq!(n.lagged_label(Var::r(-1)), "r@t-1");
        assert_eq!(n.lagged_label(Var::a(1, 2)), "a1@t+2");
    }

    #[test]
    fn unknown_names_list_the_known_ones() {
        let n = VarNames::new(vec!["x".into()], vec![], "y".into()).unwrap();
        let e = n.parse_var("z@-1").unwrap_err().to_string();
        assert!(e.contains("`z`") && e.contains("x, y"), "{e}");
        assert!(n.parse_var("x").is_err());
        assert!(n.parse_var("x@t").is_err());
    }
}
