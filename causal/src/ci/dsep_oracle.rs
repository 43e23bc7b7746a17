//! The graphical CI oracle (docs/THEORY.md, Theorem 2: the d-separation oracle): "X ⟂ Y | Z?" answered by d-separation on the
//! DBN unrolled from the true masks, behind the [`CiTest`] interface, so the recovery pipeline
//! can run on the truth. p-value 1 when d-separated, 0 when d-connected.
//!
//! **Placement of the lagged view.** Lagged-view variables carry relative times (-1 = L_{t-1},
//! 0 = slice t; older lags -2, -3, … are accepted too). The oracle unrolls slices 0..=P+1 and
//! maps relative time τ to absolute time P + 1 + τ, so slice t is the last slice and P slices
//! of past lie before L_{t-1}. Why the past matters and how much:
//! - d-separation does not depend on *where* a query sits in a stationary unrolled DBN except
//!   through the boundary at slice 0, which deletes every path that would dip below it.
//!   Adding past slices only adds nodes and ancestors, so the set of d-connected queries grows
//!   monotonically with P and becomes constant once no shorter past cuts an active path.
//! - Queries conditioning on all of L_{t-1} except the candidate (FullCI, corrected
//!   Theorem 2) never depend on P: every path from the past into slice t enters through a
//!   node of slice t-1, which is conditioned on and a non-collider there.
//! - Other queries (e.g. the paper's conditioning sets of erratum E4, which omit r_{t-1}) can
//!   use paths into the past. The default P = 2(d + m + 1) + 2 covers paths that visit each
//!   variable type of the template twice, which is what the tests observe (answers at P and
//!   3P agree on random structures); structures whose only open path needs longer detours
//!   (cycles of coprime lengths reaching a common ancestor) exist in principle, so
//!   [`DsepOracle::with_past`] takes a longer past when wanted.

use crate::ci::{CiResult, CiTest};
use crate::dsep::DsepResult;
use crate::error::{CausalError, Result};
use crate::graph::Unrolled;
use crate::masks::Masks;
use crate::var::Var;

/// d-separation oracle over the lagged view of a latent MDP.
///
/// ```
/// use adacred_causal::{CiTest, DsepOracle, Masks, Var};
/// let mut m = Masks::empty(2, 0).unwrap();
/// m.set_g_to_g(1, 0, true).unwrap(); // g0 -> g1
/// let o = DsepOracle::new(&m).unwrap();
/// // FullCI for target g1@0: the edge g0@-1 -> g1@0 is found, the non-edge g1@-1 is not
/// let l = [Var::g(0, -1), Var::g(1, -1), Var::r(-1)];
/// let res = o.full_conditional(Var::g(1, 0), &l).unwrap();
/// assert_eq!(res.iter().map(|r| r.p_value).collect::<Vec<_>>(), vec![0.0, 1.0, 1.0]);
/// ```
#[derive(Debug, Clone)]
pub struct DsepOracle {
    graph: Unrolled,
    offset: i64,
}

impl DsepOracle {
    /// The observational oracle with the default past P = 2(d + m + 1) + 2 slices.
    ///
    /// # Errors
    /// As [`Unrolled::new`].
    pub fn new(masks: &Masks) -> Result<Self> {
        Self::with_past(masks, Self::default_past(masks), false)
    }

    /// The default number of past slices before L_{t-1}.
    pub fn default_past(masks: &Masks) -> usize {
        2 * (masks.d() + masks.m() + 1) + 2
    }

    /// An oracle with `past` slices before L_{t-1}; `intervened` uses the do(a) graph.
    ///
    /// # Errors
    /// As [`Unrolled::new`].
    pub fn with_past(masks: &Masks, past: usize, intervened: bool) -> Result<Self> {
        let horizon = past.checked_add(1).ok_or(CausalError::InvalidParam {
            name: "past",
            value: past.to_string(),
            allowed: "a number of slices that fits in memory".into(),
        })?;
        let graph = if intervened {
            Unrolled::intervened(masks, horizon)?
        } else {
            Unrolled::new(masks, horizon)?
        };
        Ok(DsepOracle {
            graph,
            offset: horizon as i64,
        })
    }

    /// The unrolled graph the oracle queries.
    pub fn graph(&self) -> &Unrolled {
        &self.graph
    }

    /// Absolute time of relative time 0 (slice t) in [`DsepOracle::graph`].
    pub fn offset(&self) -> i64 {
        self.offset
    }

    /// The absolute variable of a lagged-view variable.
    ///
    /// # Errors
    /// [`CausalError::UnknownVariable`] naming the lagged variable (time > 0, older than the
    /// past, or an index outside d / m).
    pub fn absolute(&self, v: Var) -> Result<Var> {
        let a = v.shifted(self.offset);
        match self.graph.index_of(a) {
            Ok(_) => Ok(a),
            Err(CausalError::UnknownVariable { why, .. }) => {
                let why = if v.time > 0 || v.time < -self.offset {
                    format!(
                        "lagged time {} is outside -{}..=0 (0 = slice t, -1 = L_t-1)",
                        v.time, self.offset
                    )
                } else {
                    why
                };
                Err(CausalError::UnknownVariable { var: v, why })
            }
            Err(e) => Err(e),
        }
    }

    /// d-separation of lagged-view sets, with the witness path in lagged times.
    ///
    /// # Errors
    /// Unknown variables (named in lagged time), empty or overlapping sets.
    pub fn query(&self, x: &[Var], y: &[Var], z: &[Var]) -> Result<DsepResult<Var>> {
        let map = |s: &[Var]| {
            s.iter()
                .map(|&v| self.absolute(v))
                .collect::<Result<Vec<_>>>()
        };
        let (xa, ya, za) = (map(x)?, map(y)?, map(z)?);
        let r = self.graph.d_separated(&xa, &ya, &za).map_err(|e| match e {
            // name the lagged variable in overlap messages too
            CausalError::InvalidQuery(s) => {
                CausalError::InvalidQuery(self.relabel(&s, x.iter().chain(y).chain(z)))
            }
            e => e,
        })?;
        Ok(DsepResult {
            separated: r.separated,
            witness: r
                .witness
                .map(|w| w.into_iter().map(|v| v.shifted(-self.offset)).collect()),
        })
    }

    fn relabel<'a>(&self, msg: &str, vars: impl Iterator<Item = &'a Var>) -> String {
        let mut s = msg.to_string();
        for v in vars {
            let abs = v.shifted(self.offset).to_string();
            if s.contains(&abs) {
                s = s.replace(&abs, &format!("{v} (absolute {abs})"));
                break;
            }
        }
        s
    }
}

impl CiTest for DsepOracle {
    fn name(&self) -> &'static str {
        "oracle-dsep"
    }

    /// d-separation of `x` and `y` given `z` (lagged times). Separated: statistic 0,
    /// p-value 1, effect 0; connected: statistic 1, p-value 0, effect 1; dof 0, n 0.
    fn test(&self, x: Var, y: Var, z: &[Var]) -> Result<CiResult> {
        let r = self.query(&[x], &[y], z)?;
        let dep = if r.separated { 0.0 } else { 1.0 };
        Ok(CiResult {
            statistic: dep,
            p_value: 1.0 - dep,
            effect: dep,
            dof: 0.0,
            n: 0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_lagged_variable() {
        let m = Masks::empty(2, 1).unwrap();
        let o = DsepOracle::with_past(&m, 3, false).unwrap();
        assert_eq!(o.offset(), 4);
        let e = o.test(Var::g(0, 1), Var::g(1, 0), &[]).unwrap_err();
        assert!(e.to_string().contains("g0@1"), "{e}");
        assert!(e.to_string().contains("outside -4..=0"), "{e}");
        let e = o.test(Var::g(0, -1), Var::g(2, 0), &[]).unwrap_err();
        assert!(
            e.to_string().contains("g2@0") && e.to_string().contains("d = 2"),
            "{e}"
        );
        let e = o.test(Var::g(0, -1), Var::g(0, -1), &[]).unwrap_err();
        assert!(e.to_string().contains("g0@-1"), "{e}");
        let e = o.test(Var::g(0, -1), Var::r(0), &[Var::r(0)]).unwrap_err();
        assert!(e.to_string().contains("r@0"), "{e}");
        assert_eq!(o.name(), "oracle-dsep");
    }

    #[test]
    fn witness_is_in_lagged_time() {
        let mut m = Masks::empty(2, 0).unwrap();
        m.set_g_to_r(0, true).unwrap();
        m.set_g_to_g(0, 0, true).unwrap();
        let o = DsepOracle::new(&m).unwrap();
        let r = o.query(&[Var::g(0, -2)], &[Var::r(0)], &[]).unwrap();
        assert_eq!(
            r.witness,
            Some(vec![Var::g(0, -2), Var::g(0, -1), Var::r(0)])
        );
        let c = o.test(Var::g(0, -2), Var::r(0), &[Var::g(0, -1)]).unwrap();
        assert_eq!((c.p_value, c.effect), (1.0, 0.0));
    }
}
