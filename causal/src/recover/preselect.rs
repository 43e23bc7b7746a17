//! Parent preselection: the PC1 step of PCMCI (Runge et al. 2019, Sci. Adv., Alg. S1;
//! Tigramite `run_pc_stable` for one target), for large d or small n.
//!
//! Starting from all candidates, iteration p tests every remaining candidate X against the
//! target given the p strongest other remaining candidates, removes (after the sweep, as in
//! PC-stable) those with p-value > α_pc, re-sorts by the smallest |statistic| seen, and stops
//! when fewer than p + 1 candidates remain.

use serde::{Deserialize, Serialize};

use crate::ci::CiTest;
use crate::error::{CausalError, Result};
use crate::var::Var;

/// Settings of the PC1 preselection.
///
/// | name | default | purpose | range |
/// |---|---|---|---|
/// | `alpha_pc` | 0.2 | removal threshold (liberal, as in PCMCI) | (0, 1] |
/// | `max_conds_dim` | none | largest conditioning set size | ≥ 0 |
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pc1Params {
    /// Removal threshold.
    pub alpha_pc: f64,
    /// Cap on the conditioning-set size (`None` = no cap).
    pub max_conds_dim: Option<usize>,
}

impl Default for Pc1Params {
    fn default() -> Self {
        Pc1Params {
            alpha_pc: 0.2,
            max_conds_dim: None,
        }
    }
}

impl Pc1Params {
    /// Validates the settings.
    ///
    /// # Errors
    /// `InvalidParam` naming `alpha_pc` if it is not in (0, 1].
    pub fn check(&self) -> Result<()> {
        if !(self.alpha_pc > 0.0 && self.alpha_pc <= 1.0) {
            return Err(CausalError::InvalidParam {
                name: "alpha_pc",
                value: self.alpha_pc.to_string(),
                allowed: "0 < alpha_pc <= 1".into(),
            });
        }
        Ok(())
    }
}

/// Runs PC1 for one target; returns the preselected candidates, strongest first.
///
/// # Errors
/// Errors of the CI test, or invalid parameters.
///
/// # Complexity
/// At most |candidates| tests per iteration, at most |candidates| iterations.
pub fn pc1(test: &dyn CiTest, y: Var, candidates: &[Var], params: &Pc1Params) -> Result<Vec<Var>> {
    params.check()?;
    // (variable, smallest |statistic| seen so far)
    let mut parents: Vec<(Var, f64)> = candidates.iter().map(|&v| (v, f64::INFINITY)).collect();
    let mut p = 0usize;
    loop {
        if parents.len() < p + 1 || params.max_conds_dim.is_some_and(|m| p > m) {
            break;
        }
        let mut remove = vec![false; parents.len()];
        let snapshot: Vec<Var> = parents.iter().map(|(v, _)| *v).collect();
        for (idx, x) in snapshot.iter().enumerate() {
            let z: Vec<Var> = snapshot
                .iter()
                .copied()
                .filter(|v| v != x)
                .take(p)
                .collect();
            let res = test.test(*x, y, &z)?;
            let stat = res.statistic.abs();
            if stat < parents[idx].1 {
                parents[idx].1 = stat;
            }
            if res.p_value > params.alpha_pc {
                remove[idx] = true;
            }
        }
        let mut i = 0;
        parents.retain(|_| {
            let keep = !remove[i];
            i += 1;
            keep
        });
        // strongest first; ties broken by variable order for determinism
        parents.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        p += 1;
    }
    Ok(parents.into_iter().map(|(v, _)| v).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ci::CiResult;
    use std::sync::Mutex;

    /// A scripted test over candidates a, b, d of y (statistics 4, 5, 3; c is independent):
    /// a ⟂ y exactly when b is given and d is not, so a is removed at p = 1 (given its
    /// strongest other candidate, b) but conditioning on everything would keep it. Records
    /// the size of every conditioning set asked.
    struct Scripted {
        sizes: Mutex<Vec<usize>>,
    }

    const A: Var = Var::g(0, -1);
    const B: Var = Var::g(1, -1);
    const C: Var = Var::g(2, -1);
    const D: Var = Var::g(3, -1);

    impl CiTest for Scripted {
        fn name(&self) -> &'static str {
            "scripted"
        }
        fn test(&self, x: Var, _y: Var, z: &[Var]) -> Result<CiResult> {
            self.sizes.lock().unwrap().push(z.len());
            let (independent, stat) = match x {
                a if a == A => (z.contains(&B) && !z.contains(&D), 4.0),
                b if b == B => (false, 5.0),
                c if c == C => (true, 0.0),
                _ => (false, 3.0),
            };
            Ok(CiResult {
                statistic: if independent { 0.0 } else { stat },
                p_value: if independent { 1.0 } else { 0.0 },
                effect: 0.0,
                dof: 0.0,
                n: 0,
            })
        }
    }

    /// PC1's rounds by hand: p = 0 removes c; p = 1 tests each survivor given the strongest
    /// other (a | b removes a); two left, so no p = 2 round. Strongest first: b, d.
    #[test]
    fn pc1_removes_in_rounds_of_growing_conditioning_sets() {
        let t = Scripted {
            sizes: Mutex::new(Vec::new()),
        };
        let got = pc1(&t, Var::r(0), &[A, B, C, D], &Pc1Params::default()).unwrap();
        assert_eq!(got, vec![B, D]);
        assert_eq!(*t.sizes.lock().unwrap(), vec![0, 0, 0, 0, 1, 1, 1]);
        // a cap of 0 stops after the marginal round
        let t0 = Scripted {
            sizes: Mutex::new(Vec::new()),
        };
        let capped = Pc1Params {
            max_conds_dim: Some(0),
            ..Pc1Params::default()
        };
        assert_eq!(
            pc1(&t0, Var::r(0), &[A, B, C, D], &capped).unwrap(),
            vec![B, A, D]
        );
    }
}
