//! The exact joint covariance of (L_{t-1}, slice t) of a stationary linear-Gaussian SEM, and
//! the population quantities read from it: partial correlations of any CI query, the
//! full-conditional partial correlations (FullCI), the partial regression coefficients and the
//! faithfulness margin (docs/THEORY.md).
//!
//! With Σ the stationary covariance of s = (g, r) (Lyapunov), a_{t-1} and a_t exogenous:
//! Cov(s_{t-1}) = Cov(s_t) = Σ, Cov(s_t, s_{t-1}) = AΣ, Cov(s_t, a_{t-1}) = BΣ_a,
//! Cov(a_{t-1}) = Cov(a_t) = Σ_a, and every other cross-block is 0.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

use crate::ci::partial_corr::CovEngine;
use crate::error::{CausalError, Result};
use crate::masks::Masks;
use crate::population::sem::LinearGaussianSem;
use crate::var::{Node, Var};

/// The exact joint covariance of a stationary linear-Gaussian SEM over
/// L_{t-1} = (g_{t-1}, a_{t-1}, r_{t-1}) and slice t = (g_t, r_t, a_t), tagged with [`Var`]
/// (time -1 / 0, the columns of [`crate::LaggedData`]).
///
/// ```
/// use adacred_causal::{LinearGaussianSem, LinearGaussianSemData, Var};
/// let sem = LinearGaussianSem::new(LinearGaussianSemData {
///     g_to_g: vec![vec![0.5, 0.0], vec![0.6, 0.3]], a_to_g: vec![vec![0.0]; 2],
///     r_to_g: vec![0.0, 0.0], g_to_r: vec![0.0, 1.0], a_to_r: vec![0.0],
///     noise_g: vec![1.0, 1.0], noise_r: 1.0, action_cov: None,
/// }).unwrap();
/// let pop = sem.population().unwrap();
/// // Partial regression of g1@0 on L_{t-1} recovers the structural weights (docs/THEORY.md).
/// let beta = pop.regression_coefficients(Var::g(1, 0)).unwrap();
/// assert!((beta[0].1 - 0.6).abs() < 1e-12 && (beta[1].1 - 0.3).abs() < 1e-12);
/// // No edge g1 -> g0: the full-conditional partial correlation is exactly 0.
/// let fc = pop.full_conditional(Var::g(0, 0)).unwrap();
/// assert!(fc[1].1.abs() < 1e-12 && fc[0].1 > 0.1);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PopulationCovariance {
    engine: CovEngine,
    lagged: Vec<Var>,
    targets: Vec<Var>,
    masks: Masks,
}

/// The faithfulness margin: the smallest |full-conditional partial correlation| over the true
/// edges, and the edge attaining it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaithfulnessMargin {
    /// min over edges X → Y of |ρ(Y, X | L_{t-1} \ {X})|.
    pub margin: f64,
    /// The parent X (time -1) of the weakest edge.
    pub parent: Var,
    /// The child Y (time 0) of the weakest edge.
    pub child: Var,
    /// |Z| of the full-conditional tests (|L_{t-1}| − 1).
    pub conditioning_size: usize,
}

impl FaithfulnessMargin {
    /// The sample size at which a two-sided Fisher-z test at level `alpha` detects a partial
    /// correlation of size `margin` with probability `power`:
    /// n = ⌈((z_{1−α/2} + z_{power}) / atanh(margin))²⌉ + |Z| + 3 (the Fisher-z power formula,
    /// e.g. Cohen 1988 §3.4, with the effective sample size n − |Z| − 3).
    ///
    /// # Errors
    /// `InvalidParam` unless 0 < alpha < 1 and 0 < power < 1; `Numerical` if margin = 0.
    ///
    /// ```
    /// use adacred_causal::{FaithfulnessMargin, Var};
    /// let m = FaithfulnessMargin { margin: 0.05, parent: Var::g(0, -1), child: Var::r(0),
    ///                              conditioning_size: 10 };
    /// // (1.96 + 1.645)² / atanh(0.05)² ≈ 5190, plus 13.
    /// let n = m.fisher_z_sample_size(0.05, 0.95).unwrap();
    /// assert!((5190..5220).contains(&n), "{n}");
    /// ```
    pub fn fisher_z_sample_size(&self, alpha: f64, power: f64) -> Result<usize> {
        for (name, v) in [("alpha", alpha), ("power", power)] {
            if !(v > 0.0 && v < 1.0) {
                return Err(CausalError::InvalidParam {
                    name,
                    value: v.to_string(),
                    allowed: "0 < value < 1".into(),
                });
            }
        }
        let m = self.margin.abs().min(1.0 - f64::EPSILON);
        if m <= 0.0 {
            return Err(CausalError::Numerical(format!(
                "faithfulness margin 0 on edge {} -> {}: no sample size suffices",
                self.parent, self.child
            )));
        }
        let std = Normal::standard();
        let z = std.inverse_cdf(1.0 - alpha / 2.0) + std.inverse_cdf(power);
        let n = (z / m.atanh()).powi(2).ceil();
        Ok(n as usize + self.conditioning_size + 3)
    }
}

impl PopulationCovariance {
    /// Assembles the joint covariance from the SEM's stationary covariance.
    ///
    /// # Errors
    /// Propagates covariance validation (cannot fail for a validated SEM).
    pub fn new(sem: &LinearGaussianSem) -> Result<Self> {
        let (d, m) = (sem.d(), sem.m());
        let ds = d + 1;
        let sys = sem.augmented();
        let s = sem.stationary_covariance();
        let sa = sem.action_cov();
        // Stacked u = (s_{t-1}, a_{t-1}, s_t, a_t).
        let nu = 2 * (ds + m);
        let mut j = DMatrix::zeros(nu, nu);
        let (o_s1, o_a1, o_s0, o_a0) = (0, ds, ds + m, 2 * ds + m);
        j.view_mut((o_s1, o_s1), (ds, ds)).copy_from(s);
        j.view_mut((o_s0, o_s0), (ds, ds)).copy_from(s);
        j.view_mut((o_a1, o_a1), (m, m)).copy_from(sa);
        j.view_mut((o_a0, o_a0), (m, m)).copy_from(sa);
        let as_ = &sys.a * s;
        let bsa = &sys.b * sa;
        j.view_mut((o_s0, o_s1), (ds, ds)).copy_from(&as_);
        j.view_mut((o_s1, o_s0), (ds, ds))
            .copy_from(&as_.transpose());
        j.view_mut((o_s0, o_a1), (ds, m)).copy_from(&bsa);
        j.view_mut((o_a1, o_s0), (m, ds))
            .copy_from(&bsa.transpose());
        let pos = |v: &Var| -> usize {
            let base_s = if v.time == -1 { o_s1 } else { o_s0 };
            let base_a = if v.time == -1 { o_a1 } else { o_a0 };
            match v.node {
                Node::Latent(i) => base_s + i,
                Node::Reward => base_s + d,
                Node::Action(k) => base_a + k,
            }
        };
        let lagged = sem.lagged_variables();
        let targets = sem.target_variables();
        let mut vars = lagged.clone();
        vars.extend(targets.iter().copied());
        vars.extend((0..m).map(|k| Var::a(k, 0)));
        let idx: Vec<usize> = vars.iter().map(pos).collect();
        let mut cov = DMatrix::from_fn(vars.len(), vars.len(), |a, b| j[(idx[a], idx[b])]);
        cov = 0.5 * (&cov + cov.transpose());
        Ok(PopulationCovariance {
            engine: CovEngine::new(vars, cov, None)?,
            lagged,
            targets,
            masks: sem.masks(),
        })
    }

    /// All variables: L_{t-1} (g@-1, a@-1, r@-1), then g@0, r@0, a@0.
    pub fn variables(&self) -> &[Var] {
        self.engine.vars()
    }
    /// The joint covariance, in [`Self::variables`] order.
    pub fn covariance(&self) -> &DMatrix<f64> {
        self.engine.cov()
    }
    /// L_{t-1}, in canonical order.
    pub fn lagged(&self) -> &[Var] {
        &self.lagged
    }
    /// The targets g_0..g_{d-1}@0, r@0.
    pub fn targets(&self) -> &[Var] {
        &self.targets
    }
    /// The true masks (support of the weights).
    pub fn masks(&self) -> &Masks {
        &self.masks
    }

    /// The exact partial correlation ρ(X, Y | Z) over [`Self::variables`].
    ///
    /// # Errors
    /// `UnknownVariable` for a variable outside the joint; `InvalidQuery` for overlapping sets.
    pub fn partial_correlation(&self, x: Var, y: Var, z: &[Var]) -> Result<f64> {
        self.engine.partial_corr(x, y, z)
    }

    /// ρ(Y, X | L_{t-1} \ {X}) for every lagged X (in [`Self::lagged`] order), from one
    /// factorization: the population version of FullCI (corrected Theorem 2).
    ///
    /// # Errors
    /// `UnknownVariable` if `target` is not a variable at time 0.
    pub fn full_conditional(&self, target: Var) -> Result<Vec<(Var, f64)>> {
        self.check_target(target)?;
        let r = self.engine.full_conditional(target, &self.lagged)?;
        Ok(self.lagged.iter().copied().zip(r).collect())
    }

    /// The partial regression coefficients of `target` on all of L_{t-1} (Σ_LL⁻¹ Σ_LY), in
    /// [`Self::lagged`] order; they equal the structural weights (docs/THEORY.md).
    ///
    /// # Errors
    /// `UnknownVariable` if `target` is not a variable at time 0.
    pub fn regression_coefficients(&self, target: Var) -> Result<Vec<(Var, f64)>> {
        self.check_target(target)?;
        let b = self.engine.regression(target, &self.lagged)?;
        Ok(self.lagged.iter().copied().zip(b).collect())
    }

    /// The faithfulness margin over the true edges (`None` when the masks have no edge).
    ///
    /// # Errors
    /// Propagates [`Self::full_conditional`] (cannot fail for a validated SEM).
    pub fn faithfulness_margin(&self) -> Result<Option<FaithfulnessMargin>> {
        let mut best: Option<FaithfulnessMargin> = None;
        for &y in &self.targets {
            for (x, r) in self.full_conditional(y)? {
                if !self.is_edge(x, y) {
                    continue;
                }
                if best.is_none_or(|b| r.abs() < b.margin) {
                    best = Some(FaithfulnessMargin {
                        margin: r.abs(),
                        parent: x,
                        child: y,
                        conditioning_size: self.lagged.len() - 1,
                    });
                }
            }
        }
        Ok(best)
    }

    /// Whether lagged `x` → target `y` is an edge of the true masks.
    pub fn is_edge(&self, x: Var, y: Var) -> bool {
        let m = &self.masks;
        if x.time != -1 || y.time != 0 {
            return false;
        }
        match (y.node, x.node) {
            (Node::Latent(i), Node::Latent(j)) => i < m.d() && j < m.d() && m.g_to_g(i, j),
            (Node::Latent(i), Node::Action(k)) => i < m.d() && k < m.m() && m.a_to_g(i, k),
            (Node::Latent(i), Node::Reward) => i < m.d() && m.r_to_g(i),
            (Node::Reward, Node::Latent(j)) => j < m.d() && m.g_to_r(j),
            (Node::Reward, Node::Action(k)) => k < m.m() && m.a_to_r(k),
            _ => false,
        }
    }

    pub(crate) fn engine(&self) -> &CovEngine {
        &self.engine
    }

    fn check_target(&self, target: Var) -> Result<()> {
        if self.targets.contains(&target) {
            Ok(())
        } else {
            Err(CausalError::UnknownVariable {
                var: target,
                why: "full-conditional targets are the latents and the reward at time 0".into(),
            })
        }
    }
}
