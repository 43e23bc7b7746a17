//! The binary causal masks of a latent MDP (docs/THEORY.md, Definitions): row = child, column = parent.
//!
//! | field    | shape | entry `[i][j] = 1` means            |
//! |----------|-------|-------------------------------------|
//! | `g_to_g` | d × d | g_{j,t-1} → g_{i,t}                 |
//! | `a_to_g` | d × m | a_{j,t-1} → g_{i,t}                 |
//! | `r_to_g` | d     | r_{t-1} → g_{i,t}                   |
//! | `g_to_r` | d     | g_{i,t-1} → r_t                     |
//! | `a_to_r` | m     | a_{k,t-1} → r_t                     |
//! | `g_to_o` | d     | g_{i,t} is rendered in o_t          |
//! | `policy` | m × d | g_{j,t} → a_{k,t} (optional, same slice) |

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::{CausalError, Result};

/// Raw, unvalidated mask data in the `masks.json` schema (entries 0/1).
///
/// Build one, then call [`Masks::new`] to validate it.
///
/// Unknown keys are refused (`"polcy"` for `"policy"` is an error naming the key, not a
/// silently absent policy).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MasksData {
    /// c^{g→g}: d × d, row = child latent, column = parent latent.
    pub g_to_g: Vec<Vec<i64>>,
    /// c^{a→g}: d × m.
    pub a_to_g: Vec<Vec<i64>>,
    /// c^{r→g}: d.
    pub r_to_g: Vec<i64>,
    /// c^{g→r}: d.
    pub g_to_r: Vec<i64>,
    /// c^{a→r}: m.
    pub a_to_r: Vec<i64>,
    /// c^{g→o}: d.
    pub g_to_o: Vec<i64>,
    /// Behavior-policy edges, m × d, or absent (exogenous actions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<Vec<Vec<i64>>>,
}

/// Validated binary masks of a latent MDP with `d` latents and `m` action dimensions.
///
/// Construct with [`Masks::new`] (validating) or [`Masks::empty`] and the setters.
/// Serializes to / from the `masks.json` schema; deserialization validates.
///
/// ```
/// use adacred_causal::Masks;
/// let mut m = Masks::empty(2, 1).unwrap();
/// m.set_g_to_r(0, true).unwrap();
/// m.set_g_to_g(1, 0, true).unwrap(); // g0 -> g1
/// assert!(m.g_to_g(1, 0) && !m.g_to_g(0, 1));
/// let json = serde_json::to_string(&m).unwrap();
/// let back: Masks = serde_json::from_str(&json).unwrap();
/// assert_eq!(back, m);
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "MasksData", into = "MasksData")]
pub struct Masks {
    d: usize,
    m: usize,
    gg: Vec<bool>,
    ag: Vec<bool>,
    rg: Vec<bool>,
    gr: Vec<bool>,
    ar: Vec<bool>,
    go: Vec<bool>,
    policy: Option<Vec<bool>>,
}

fn check_vec(field: &'static str, v: &[i64], len: usize, what: &str) -> Result<Vec<bool>> {
    if v.len() != len {
        return Err(CausalError::MaskShape {
            field,
            expected: format!("{len} entries ({what})"),
            found: format!("{} entries", v.len()),
        });
    }
    v.iter()
        .enumerate()
        .map(|(i, &x)| match x {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(CausalError::MaskEntry {
                field,
                index: (i, 0),
                value: x,
            }),
        })
        .collect()
}

fn check_mat(
    field: &'static str,
    v: &[Vec<i64>],
    rows: usize,
    cols: usize,
    what: &str,
) -> Result<Vec<bool>> {
    if v.len() != rows {
        return Err(CausalError::MaskShape {
            field,
            expected: format!("{rows} rows ({what})"),
            found: format!("{} rows", v.len()),
        });
    }
    let mut out = Vec::with_capacity(rows * cols);
    for (i, row) in v.iter().enumerate() {
        if row.len() != cols {
            return Err(CausalError::MaskShape {
                field,
                expected: format!("{cols} columns in every row"),
                found: format!("{} columns in row {i}", row.len()),
            });
        }
        for (j, &x) in row.iter().enumerate() {
            out.push(match x {
                0 => false,
                1 => true,
                _ => {
                    return Err(CausalError::MaskEntry {
                        field,
                        index: (i, j),
                        value: x,
                    });
                }
            });
        }
    }
    Ok(out)
}

impl Masks {
    /// Validates raw mask data: `d` is the length of `g_to_r`, `m` the length of `a_to_r`; every
    /// block must have the shape of the table in the module docs and entries in {0, 1}.
    ///
    /// # Errors
    /// [`CausalError::MaskShape`] naming the field and the expected shape, or
    /// [`CausalError::MaskEntry`] naming the field, index and value; `InvalidParam` if d = 0.
    pub fn new(data: MasksData) -> Result<Self> {
        let d = data.g_to_r.len();
        let m = data.a_to_r.len();
        if d == 0 {
            return Err(CausalError::InvalidParam {
                name: "d",
                value: "0".into(),
                allowed: "at least one latent (g_to_r must have d >= 1 entries)".into(),
            });
        }
        let gr = check_vec("g_to_r", &data.g_to_r, d, "d")?;
        let ar = check_vec("a_to_r", &data.a_to_r, m, "m")?;
        let gg = check_mat("g_to_g", &data.g_to_g, d, d, "d × d, d = len(g_to_r)")?;
        // a_to_g rows of one common width that is not len(a_to_r): either block may be the
        // wrong one, so name both
        if let Some(first) = data.a_to_g.first()
            && first.len() != m
            && data.a_to_g.iter().all(|r| r.len() == first.len())
        {
            return Err(CausalError::MaskShape {
                field: "a_to_r / a_to_g",
                expected: format!("the same number m of actions in both (a_to_r has {m})"),
                found: format!("a_to_g rows of {} entries", first.len()),
            });
        }
        let ag = check_mat("a_to_g", &data.a_to_g, d, m, "d × m, m = len(a_to_r)")?;
        let rg = check_vec("r_to_g", &data.r_to_g, d, "d")?;
        let go = check_vec("g_to_o", &data.g_to_o, d, "d")?;
        let policy = match &data.policy {
            None => None,
            Some(p) => Some(check_mat("policy", p, m, d, "m × d")?),
        };
        Ok(Masks {
            d,
            m,
            gg,
            ag,
            rg,
            gr,
            ar,
            go,
            policy,
        })
    }

    /// All-zero masks (every latent rendered: `g_to_o` = 1), no policy edges.
    ///
    /// # Errors
    /// `InvalidParam` if `d == 0`.
    pub fn empty(d: usize, m: usize) -> Result<Self> {
        if d == 0 {
            return Err(CausalError::InvalidParam {
                name: "d",
                value: "0".into(),
                allowed: ">= 1".into(),
            });
        }
        Ok(Masks {
            d,
            m,
            gg: vec![false; d * d],
            ag: vec![false; d * m],
            rg: vec![false; d],
            gr: vec![false; d],
            ar: vec![false; m],
            go: vec![true; d],
            policy: None,
        })
    }

    /// Parses and validates `masks.json` text.
    ///
    /// # Errors
    /// [`CausalError::Parse`] with serde's message (which includes the validation error).
    pub fn from_json(s: &str) -> Result<Self> {
        let de = &mut serde_json::Deserializer::from_str(s);
        let masks: Masks = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            CausalError::Parse(if path == "." {
                format!("masks JSON: {inner}")
            } else {
                format!("masks JSON: field `{path}`: {inner}")
            })
        })?;
        de.end()
            .map_err(|e| CausalError::Parse(format!("masks JSON: {e}")))?;
        Ok(masks)
    }

    /// The raw data form (for editing or serialization).
    pub fn to_data(&self) -> MasksData {
        let v = |x: &[bool]| x.iter().map(|&b| b as i64).collect::<Vec<_>>();
        // Called only with cols >= 1 (d >= 1; the m = 0 case of a_to_g is handled below).
        let mat = |x: &[bool], cols: usize| -> Vec<Vec<i64>> { x.chunks(cols).map(v).collect() };
        MasksData {
            g_to_g: mat(&self.gg, self.d),
            a_to_g: if self.m == 0 {
                vec![Vec::new(); self.d]
            } else {
                mat(&self.ag, self.m)
            },
            r_to_g: v(&self.rg),
            g_to_r: v(&self.gr),
            a_to_r: v(&self.ar),
            g_to_o: v(&self.go),
            policy: self.policy.as_ref().map(|p| mat(p, self.d)),
        }
    }

    /// Number of latents d.
    pub fn d(&self) -> usize {
        self.d
    }
    /// Number of action dimensions m.
    pub fn m(&self) -> usize {
        self.m
    }
    /// g_{j,t-1} → g_{i,t}.
    pub fn g_to_g(&self, i: usize, j: usize) -> bool {
        self.gg[i * self.d + j]
    }
    /// a_{k,t-1} → g_{i,t}.
    pub fn a_to_g(&self, i: usize, k: usize) -> bool {
        self.ag[i * self.m + k]
    }
    /// r_{t-1} → g_{i,t}.
    pub fn r_to_g(&self, i: usize) -> bool {
        self.rg[i]
    }
    /// g_{i,t-1} → r_t.
    pub fn g_to_r(&self, i: usize) -> bool {
        self.gr[i]
    }
    /// a_{k,t-1} → r_t.
    pub fn a_to_r(&self, k: usize) -> bool {
        self.ar[k]
    }
    /// g_{i,t} rendered in o_t.
    pub fn g_to_o(&self, i: usize) -> bool {
        self.go[i]
    }
    /// Whether policy edges are present at all.
    pub fn has_policy(&self) -> bool {
        self.policy.is_some()
    }
    /// g_{j,t} → a_{k,t} (false when there is no policy block).
    pub fn policy(&self, k: usize, j: usize) -> bool {
        self.policy.as_ref().is_some_and(|p| p[k * self.d + j])
    }
    /// Whether any r → g edge exists.
    pub fn has_reward_feedback(&self) -> bool {
        self.rg.iter().any(|&b| b)
    }

    fn check_index(
        &self,
        field: &'static str,
        i: usize,
        bound: usize,
        j: usize,
        jbound: usize,
    ) -> Result<()> {
        if i >= bound || j >= jbound {
            return Err(CausalError::InvalidParam {
                name: field,
                value: format!("index ({i}, {j})"),
                allowed: format!("row < {bound}, column < {jbound}"),
            });
        }
        Ok(())
    }

    /// Sets g_{j,t-1} → g_{i,t}. # Errors: index out of range.
    pub fn set_g_to_g(&mut self, i: usize, j: usize, v: bool) -> Result<()> {
        self.check_index("g_to_g", i, self.d, j, self.d)?;
        self.gg[i * self.d + j] = v;
        Ok(())
    }
    /// Sets a_{k,t-1} → g_{i,t}. # Errors: index out of range.
    pub fn set_a_to_g(&mut self, i: usize, k: usize, v: bool) -> Result<()> {
        self.check_index("a_to_g", i, self.d, k, self.m)?;
        self.ag[i * self.m + k] = v;
        Ok(())
    }
    /// Sets r_{t-1} → g_{i,t}. # Errors: index out of range.
    pub fn set_r_to_g(&mut self, i: usize, v: bool) -> Result<()> {
        self.check_index("r_to_g", i, self.d, 0, 1)?;
        self.rg[i] = v;
        Ok(())
    }
    /// Sets g_{i,t-1} → r_t. # Errors: index out of range.
    pub fn set_g_to_r(&mut self, i: usize, v: bool) -> Result<()> {
        self.check_index("g_to_r", i, self.d, 0, 1)?;
        self.gr[i] = v;
        Ok(())
    }
    /// Sets a_{k,t-1} → r_t. # Errors: index out of range.
    pub fn set_a_to_r(&mut self, k: usize, v: bool) -> Result<()> {
        self.check_index("a_to_r", k, self.m, 0, 1)?;
        self.ar[k] = v;
        Ok(())
    }
    /// Sets whether g_i is rendered. # Errors: index out of range.
    pub fn set_g_to_o(&mut self, i: usize, v: bool) -> Result<()> {
        self.check_index("g_to_o", i, self.d, 0, 1)?;
        self.go[i] = v;
        Ok(())
    }
    /// Sets g_{j,t} → a_{k,t}, creating the policy block if needed. # Errors: index out of range.
    pub fn set_policy(&mut self, k: usize, j: usize, v: bool) -> Result<()> {
        self.check_index("policy", k, self.m, j, self.d)?;
        let d = self.d;
        let p = self.policy.get_or_insert_with(|| vec![false; self.m * d]);
        p[k * d + j] = v;
        Ok(())
    }
    /// Removes all policy edges (exogenous actions).
    pub fn clear_policy(&mut self) {
        self.policy = None;
    }

    /// Total number of edges in the transition/reward blocks (c_gg, c_ag, c_rg, c_gr, c_ar).
    pub fn n_edges(&self) -> usize {
        [&self.gg, &self.ag, &self.rg, &self.gr, &self.ar]
            .iter()
            .map(|b| b.iter().filter(|&&x| x).count())
            .sum()
    }
}

impl TryFrom<MasksData> for Masks {
    type Error = CausalError;
    fn try_from(d: MasksData) -> Result<Self> {
        Masks::new(d)
    }
}

impl From<Masks> for MasksData {
    fn from(m: Masks) -> Self {
        m.to_data()
    }
}

impl fmt::Display for Masks {
    /// Prints every block as a 0/1 matrix with row/column labels (row = child).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (d, m) = (self.d, self.m);
        let bit = |b: bool| if b { '1' } else { '.' };
        writeln!(f, "g_to_g (row = child g_i,t; column = parent g_j,t-1):")?;
        write!(f, "      ")?;
        for j in 0..d {
            write!(f, "{:>4}", format!("g{j}"))?;
        }
        writeln!(f)?;
        for i in 0..d {
            write!(f, "{:>6}", format!("g{i}"))?;
            for j in 0..d {
                write!(f, "{:>4}", bit(self.g_to_g(i, j)))?;
            }
            writeln!(f)?;
        }
        if m > 0 {
            writeln!(f, "a_to_g (row = child g_i,t; column = parent a_k,t-1):")?;
            for i in 0..d {
                write!(f, "{:>6}", format!("g{i}"))?;
                for k in 0..m {
                    write!(f, "{:>4}", bit(self.a_to_g(i, k)))?;
                }
                writeln!(f)?;
            }
        }
        let vecline =
            |f: &mut fmt::Formatter<'_>, name: &str, v: &[bool], p: char| -> fmt::Result {
                write!(f, "{name:<7}")?;
                for (i, &b) in v.iter().enumerate() {
                    write!(f, " {p}{i}:{}", bit(b))?;
                }
                writeln!(f)
            };
        vecline(f, "r_to_g", &self.rg, 'g')?;
        vecline(f, "g_to_r", &self.gr, 'g')?;
        vecline(f, "a_to_r", &self.ar, 'a')?;
        vecline(f, "g_to_o", &self.go, 'g')?;
        match &self.policy {
            None => writeln!(f, "policy  none (exogenous actions)"),
            Some(_) => {
                writeln!(f, "policy (row = action a_k,t; column = latent g_j,t):")?;
                for k in 0..m {
                    write!(f, "{:>6}", format!("a{k}"))?;
                    for j in 0..d {
                        write!(f, "{:>4}", bit(self.policy(k, j)))?;
                    }
                    writeln!(f)?;
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data() -> MasksData {
        MasksData {
            g_to_g: vec![vec![1, 0], vec![1, 1]],
            a_to_g: vec![vec![1], vec![0]],
            r_to_g: vec![0, 1],
            g_to_r: vec![1, 0],
            a_to_r: vec![1],
            g_to_o: vec![1, 1],
            policy: None,
        }
    }

    #[test]
    fn a_policy_block_is_reported_only_when_present() {
        let m = Masks::new(data()).unwrap();
        assert!(!m.has_policy() && !m.policy(0, 1));
        let mut with = data();
        // an all-zero policy block is still a policy block
        with.policy = Some(vec![vec![0, 0]]);
        let m = Masks::new(with).unwrap();
        assert!(m.has_policy() && !m.policy(0, 1));
        let mut with = data();
        with.policy = Some(vec![vec![0, 1]]);
        let m = Masks::new(with).unwrap();
        assert!(m.has_policy() && m.policy(0, 1) && !m.policy(0, 0));
        // two actions reading different latents: rows are actions, columns latents
        let two = MasksData {
            a_to_g: vec![vec![1, 0], vec![0, 1]],
            a_to_r: vec![1, 0],
            policy: Some(vec![vec![0, 1], vec![1, 0]]),
            ..data()
        };
        let m = Masks::new(two).unwrap();
        let read: Vec<(usize, usize)> = (0..2)
            .flat_map(|k| (0..2).map(move |j| (k, j)))
            .filter(|&(k, j)| m.policy(k, j))
            .collect();
        assert_eq!(read, vec![(0, 1), (1, 0)]);
    }

    #[test]
    fn json_errors_name_the_field_only_below_the_root() {
        let good = serde_json::to_string(&data()).unwrap();
        // an error inside a field names it
        let bad = good.replacen("\"g_to_r\":[1,0]", "\"g_to_r\":[1,\"x\"]", 1);
        assert_ne!(bad, good);
        let e = Masks::from_json(&bad).unwrap_err().to_string();
        assert!(e.contains("field `g_to_r"), "{e}");
        // an error of the whole document (here: not an object) does not pretend to be in a
        // field called `.`
        let e = Masks::from_json("[]").unwrap_err().to_string();
        assert!(e.contains("masks JSON: "), "{e}");
        assert!(!e.contains("field `"), "{e}");
    }

    #[test]
    fn validates_shapes_and_entries() {
        let m = Masks::new(data()).unwrap();
        assert_eq!((m.d(), m.m()), (2, 1));
        assert!(m.g_to_g(1, 0) && !m.g_to_g(0, 1) && m.r_to_g(1));
        assert_eq!(m.to_data(), data());

        let mut bad = data();
        bad.g_to_g[1] = vec![1];
        match Masks::new(bad) {
            Err(CausalError::MaskShape {
                field: "g_to_g", ..
            }) => {}
            e => panic!("{e:?}"),
        }
        let mut bad = data();
        bad.a_to_g[0][0] = 2;
        assert_eq!(
            Masks::new(bad),
            Err(CausalError::MaskEntry {
                field: "a_to_g",
                index: (0, 0),
                value: 2
            })
        );
        let mut bad = data();
        bad.policy = Some(vec![vec![0, 1, 0]]);
        assert!(matches!(
            Masks::new(bad),
            Err(CausalError::MaskShape {
                field: "policy",
                ..
            })
        ));
        let mut bad = data();
        bad.r_to_g = vec![0];
        assert!(matches!(
            Masks::new(bad),
            Err(CausalError::MaskShape {
                field: "r_to_g",
                ..
            })
        ));
        assert!(
            Masks::new(MasksData {
                g_to_r: vec![],
                ..data()
            })
            .is_err()
        );
    }

    #[test]
    fn json_round_trip_and_validation_on_deserialize() {
        let mut m = Masks::new(data()).unwrap();
        m.set_policy(0, 1, true).unwrap();
        let s = serde_json::to_string_pretty(&m).unwrap();
        assert!(s.contains("\"g_to_g\"") && s.contains("\"policy\""));
        assert_eq!(Masks::from_json(&s).unwrap(), m);
        let e = Masks::from_json(&s.replacen("1", "3", 1)).unwrap_err();
        assert!(e.to_string().contains("0 or 1"), "{e}");
        assert!(m.set_g_to_g(2, 0, true).is_err());
    }

    #[test]
    fn unknown_keys_are_refused_naming_the_key() {
        let mut m = Masks::new(data()).unwrap();
        m.set_policy(0, 1, true).unwrap();
        let s = serde_json::to_string(&m).unwrap();
        // a typo of `policy` must not read as "no policy"
        let e = Masks::from_json(&s.replace("\"policy\"", "\"polcy\"")).unwrap_err();
        assert!(e.to_string().contains("unknown field `polcy`"), "{e}");
        let e = Masks::from_json(&s.replacen('{', "{\"comment\": 1, ", 1)).unwrap_err();
        assert!(e.to_string().contains("`comment`"), "{e}");
    }

    #[test]
    fn zero_action_dims_round_trip() {
        let m = Masks::empty(3, 0).unwrap();
        let back = Masks::from_json(&serde_json::to_string(&m).unwrap()).unwrap();
        assert_eq!(back, m);
        assert!(m.to_string().contains("g_to_g"));
        // no action block is printed without actions, and one is with them
        assert!(!m.to_string().contains("a_to_g"));
        assert!(Masks::empty(3, 1).unwrap().to_string().contains("a_to_g"));
    }

    #[test]
    fn set_policy_writes_the_entry_of_its_action() {
        let mut m = Masks::empty(2, 2).unwrap();
        m.set_policy(1, 0, true).unwrap();
        m.set_policy(0, 1, true).unwrap();
        let read: Vec<(usize, usize)> = (0..2)
            .flat_map(|k| (0..2).map(move |j| (k, j)))
            .filter(|&(k, j)| m.policy(k, j))
            .collect();
        assert_eq!(read, vec![(0, 1), (1, 0)]);
        assert!(m.set_policy(2, 0, true).is_err());
    }
}
