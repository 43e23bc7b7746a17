//! Linear-Gaussian structural equations of a latent MDP with exogenous Gaussian actions.
//!
//! ```text
//! g_t = W_gg g_{t-1} + W_ag a_{t-1} + w_rg r_{t-1} + ε^g_t,   ε^g_t ~ N(0, diag(noise_g))
//! r_t = w_grᵀ g_{t-1} + w_arᵀ a_{t-1}              + ε^r_t,   ε^r_t ~ N(0, noise_r)
//! a_t ~ N(0, Σ_a)  i.i.d., independent of everything else (exogenous behavior policy)
//! ```
//!
//! Weight orientation is the masks' (docs/THEORY.md, Definitions): row = child, column = parent, so
//! `g_to_g[i][j]` is the weight of g_{j,t-1} → g_{i,t}. The augmented state s_t = (g_t, r_t)
//! follows s_t = A s_{t-1} + B a_{t-1} + e_t with
//! `A = [[W_gg, w_rg], [w_grᵀ, 0]]`, `B = [[W_ag], [w_arᵀ]]`, `Cov(e) = diag(noise_g, noise_r)`.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::masks::Masks;
use crate::population::joint::PopulationCovariance;
use crate::population::lyapunov::{solve_discrete_lyapunov, spectral_radius};
use crate::population::system::AugmentedSystem;
use crate::var::{Node, Var};

/// Raw, unvalidated SEM parameters in a JSON-friendly form (field names as in `masks.json`,
/// weights instead of 0/1). Validate with [`LinearGaussianSem::new`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearGaussianSemData {
    /// W_gg, d × d: `g_to_g[i][j]` weighs g_{j,t-1} → g_{i,t}.
    pub g_to_g: Vec<Vec<f64>>,
    /// W_ag, d × m: `a_to_g[i][k]` weighs a_{k,t-1} → g_{i,t}.
    pub a_to_g: Vec<Vec<f64>>,
    /// w_rg, d: r_{t-1} → g_{i,t}.
    pub r_to_g: Vec<f64>,
    /// w_gr, d: g_{i,t-1} → r_t.
    pub g_to_r: Vec<f64>,
    /// w_ar, m: a_{k,t-1} → r_t.
    pub a_to_r: Vec<f64>,
    /// Noise variances of the latents, d, each > 0.
    pub noise_g: Vec<f64>,
    /// Noise variance of the reward, > 0.
    pub noise_r: f64,
    /// Covariance of the exogenous actions, m × m, positive definite; absent = identity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action_cov: Option<Vec<Vec<f64>>>,
}

/// A validated, stable linear-Gaussian SEM with exogenous actions, and its exact stationary
/// covariance (see the module docs for the equations).
///
/// ```
/// use adacred_causal::{LinearGaussianSem, LinearGaussianSemData, Var};
/// // d = 1, m = 1: g_t = 0.5 g_{t-1} + 0.8 a_{t-1} + ε, r_t = 1.5 g_{t-1} + ε.
/// let sem = LinearGaussianSem::new(LinearGaussianSemData {
///     g_to_g: vec![vec![0.5]], a_to_g: vec![vec![0.8]], r_to_g: vec![0.0],
///     g_to_r: vec![1.5], a_to_r: vec![0.0], noise_g: vec![1.0], noise_r: 0.5,
///     action_cov: None,
/// }).unwrap();
/// // Var(g) = (0.8² + 1) / (1 − 0.5²).
/// let s = sem.stationary_covariance();
/// assert!((s[(0, 0)] - 1.64 / 0.75).abs() < 1e-12);
/// assert!(sem.masks().g_to_r(0) && !sem.masks().r_to_g(0));
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LinearGaussianSemData", into = "LinearGaussianSemData")]
pub struct LinearGaussianSem {
    d: usize,
    m: usize,
    w_gg: DMatrix<f64>,
    w_ag: DMatrix<f64>,
    w_rg: DVector<f64>,
    w_gr: DVector<f64>,
    w_ar: DVector<f64>,
    noise_g: DVector<f64>,
    noise_r: f64,
    action_cov: DMatrix<f64>,
    system: AugmentedSystem,
    stationary: DMatrix<f64>,
    rho: f64,
}

fn shape_err(field: &'static str, expected: String, found: String) -> CausalError {
    CausalError::MaskShape {
        field,
        expected,
        found,
    }
}

fn finite_mat(field: &'static str, rows: &[Vec<f64>], r: usize, c: usize) -> Result<DMatrix<f64>> {
    if rows.len() != r {
        return Err(shape_err(
            field,
            format!("{r} rows"),
            format!("{} rows", rows.len()),
        ));
    }
    for (i, row) in rows.iter().enumerate() {
        if row.len() != c {
            return Err(shape_err(
                field,
                format!("{c} columns in row {i}"),
                format!("{} columns", row.len()),
            ));
        }
        if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            return Err(CausalError::InvalidParam {
                name: field,
                value: format!("entry ({i}, {j}) = {}", row[j]),
                allowed: "finite weights".into(),
            });
        }
    }
    Ok(DMatrix::from_fn(r, c, |i, j| rows[i][j]))
}

fn finite_vec(field: &'static str, v: &[f64], len: usize, what: &str) -> Result<DVector<f64>> {
    if v.len() != len {
        return Err(shape_err(
            field,
            format!("{len} entries ({what})"),
            format!("{} entries", v.len()),
        ));
    }
    if let Some(j) = v.iter().position(|x| !x.is_finite()) {
        return Err(CausalError::InvalidParam {
            name: field,
            value: format!("entry {j} = {}", v[j]),
            allowed: "finite values".into(),
        });
    }
    Ok(DVector::from_column_slice(v))
}

impl LinearGaussianSemData {
    /// Rescales the (g, r) feedback block — W_gg, w_rg, w_gr by one common factor, which keeps
    /// every support — so that the spectral radius of A = [[W_gg, w_rg], [w_grᵀ, 0]] is at most
    /// `max_radius`; returns the radius before rescaling. Used to make random generic SEMs
    /// stable (tests, benchmarks, proptest strategies).
    ///
    /// # Errors
    /// `InvalidParam` unless 0 < `max_radius` < 1, or if the blocks are not d × d / d;
    /// `Numerical` if the spectral radius cannot be computed.
    pub fn rescale_to_spectral_radius(&mut self, max_radius: f64) -> Result<f64> {
        if !(max_radius > 0.0 && max_radius < 1.0) {
            return Err(CausalError::InvalidParam {
                name: "max_radius",
                value: max_radius.to_string(),
                allowed: "0 < max_radius < 1".into(),
            });
        }
        let d = self.g_to_r.len();
        if self.g_to_g.len() != d
            || self.g_to_g.iter().any(|r| r.len() != d)
            || self.r_to_g.len() != d
        {
            return Err(CausalError::InvalidParam {
                name: "g_to_g / r_to_g",
                value: "inconsistent shapes".into(),
                allowed: "d × d and d, d = len(g_to_r)".into(),
            });
        }
        let mut a = DMatrix::zeros(d + 1, d + 1);
        for i in 0..d {
            for j in 0..d {
                a[(i, j)] = self.g_to_g[i][j];
            }
            a[(i, d)] = self.r_to_g[i];
            a[(d, i)] = self.g_to_r[i];
        }
        let rho = crate::population::spectral_radius(&a)?;
        if rho > max_radius {
            let c = max_radius / rho;
            self.g_to_g.iter_mut().flatten().for_each(|v| *v *= c);
            self.r_to_g.iter_mut().for_each(|v| *v *= c);
            self.g_to_r.iter_mut().for_each(|v| *v *= c);
        }
        Ok(rho)
    }
}

impl LinearGaussianSem {
    /// Validates the parameters and solves for the stationary covariance.
    ///
    /// d = `g_to_g.len()` ≥ 1, m = `a_to_r.len()` (may be 0).
    ///
    /// # Errors
    /// [`CausalError::MaskShape`] naming the field with the wrong shape; `InvalidParam` for a
    /// non-finite weight, a noise variance ≤ 0 (named with its index), an action covariance
    /// that is not symmetric positive definite, or an unstable system (spectral radius of A
    /// ≥ 1, value given); `Numerical` if the Lyapunov solve fails its residual check.
    pub fn new(p: LinearGaussianSemData) -> Result<Self> {
        let d = p.g_to_g.len();
        if d == 0 {
            return Err(CausalError::InvalidParam {
                name: "g_to_g",
                value: "0 rows".into(),
                allowed: "d >= 1 latents".into(),
            });
        }
        let m = p.a_to_r.len();
        let w_gg = finite_mat("g_to_g", &p.g_to_g, d, d)?;
        let w_ag = finite_mat("a_to_g", &p.a_to_g, d, m)?;
        let w_rg = finite_vec("r_to_g", &p.r_to_g, d, "d")?;
        let w_gr = finite_vec("g_to_r", &p.g_to_r, d, "d")?;
        let w_ar = finite_vec("a_to_r", &p.a_to_r, m, "m")?;
        let noise_g = finite_vec("noise_g", &p.noise_g, d, "d")?;
        if let Some(i) = noise_g.iter().position(|&v| v <= 0.0) {
            return Err(CausalError::InvalidParam {
                name: "noise_g",
                value: format!("entry {i} = {}", noise_g[i]),
                allowed: "variances > 0".into(),
            });
        }
        if !(p.noise_r > 0.0 && p.noise_r.is_finite()) {
            return Err(CausalError::InvalidParam {
                name: "noise_r",
                value: p.noise_r.to_string(),
                allowed: "a finite variance > 0".into(),
            });
        }
        let action_cov = match &p.action_cov {
            None => DMatrix::identity(m, m),
            Some(rows) => finite_mat("action_cov", rows, m, m)?,
        };
        if (&action_cov - action_cov.transpose()).amax() > 1e-12 * (1.0 + action_cov.amax())
            || (m > 0 && action_cov.clone().cholesky().is_none())
        {
            return Err(CausalError::InvalidParam {
                name: "action_cov",
                value: format!("{action_cov}"),
                allowed: "a symmetric positive-definite m × m matrix".into(),
            });
        }
        let mut a = DMatrix::zeros(d + 1, d + 1);
        a.view_mut((0, 0), (d, d)).copy_from(&w_gg);
        a.view_mut((0, d), (d, 1)).copy_from(&w_rg);
        a.view_mut((d, 0), (1, d)).copy_from(&w_gr.transpose());
        let mut b = DMatrix::zeros(d + 1, m);
        b.view_mut((0, 0), (d, m)).copy_from(&w_ag);
        b.view_mut((d, 0), (1, m)).copy_from(&w_ar.transpose());
        let mut noise = DMatrix::zeros(d + 1, d + 1);
        for i in 0..d {
            noise[(i, i)] = noise_g[i];
        }
        noise[(d, d)] = p.noise_r;
        let mut q = &b * &action_cov * b.transpose() + &noise;
        q = 0.5 * (&q + q.transpose());
        let rho = spectral_radius(&a)?;
        let stationary = solve_discrete_lyapunov(&a, &q)?;
        Ok(LinearGaussianSem {
            d,
            m,
            w_gg,
            w_ag,
            w_rg,
            w_gr,
            w_ar,
            noise_g,
            noise_r: p.noise_r,
            action_cov,
            system: AugmentedSystem {
                a,
                b,
                noise,
                q,
                variables: (0..d)
                    .map(|i| Var::g(i, 0))
                    .chain(std::iter::once(Var::r(0)))
                    .collect(),
            },
            stationary,
            rho,
        })
    }

    /// The raw parameter form.
    pub fn to_data(&self) -> LinearGaussianSemData {
        let mat = |x: &DMatrix<f64>| -> Vec<Vec<f64>> {
            (0..x.nrows())
                .map(|i| (0..x.ncols()).map(|j| x[(i, j)]).collect())
                .collect()
        };
        LinearGaussianSemData {
            g_to_g: mat(&self.w_gg),
            a_to_g: mat(&self.w_ag),
            r_to_g: self.w_rg.iter().copied().collect(),
            g_to_r: self.w_gr.iter().copied().collect(),
            a_to_r: self.w_ar.iter().copied().collect(),
            noise_g: self.noise_g.iter().copied().collect(),
            noise_r: self.noise_r,
            action_cov: if self.action_cov == DMatrix::identity(self.m, self.m) {
                None
            } else {
                Some(mat(&self.action_cov))
            },
        }
    }

    /// Number of latents.
    pub fn d(&self) -> usize {
        self.d
    }
    /// Number of action dimensions.
    pub fn m(&self) -> usize {
        self.m
    }
    /// W_gg (d × d, row = child).
    pub fn g_to_g(&self) -> &DMatrix<f64> {
        &self.w_gg
    }
    /// W_ag (d × m).
    pub fn a_to_g(&self) -> &DMatrix<f64> {
        &self.w_ag
    }
    /// w_rg (d).
    pub fn r_to_g(&self) -> &DVector<f64> {
        &self.w_rg
    }
    /// w_gr (d).
    pub fn g_to_r(&self) -> &DVector<f64> {
        &self.w_gr
    }
    /// w_ar (m).
    pub fn a_to_r(&self) -> &DVector<f64> {
        &self.w_ar
    }
    /// Latent noise variances (d).
    pub fn noise_g(&self) -> &DVector<f64> {
        &self.noise_g
    }
    /// Reward noise variance.
    pub fn noise_r(&self) -> f64 {
        self.noise_r
    }
    /// Σ_a, the action covariance (m × m).
    pub fn action_cov(&self) -> &DMatrix<f64> {
        &self.action_cov
    }
    /// The augmented system (A, B, noise, Q) of s_t = (g_t, r_t).
    pub fn augmented(&self) -> &AugmentedSystem {
        &self.system
    }
    /// Spectral radius of A (< 1).
    pub fn spectral_radius(&self) -> f64 {
        self.rho
    }
    /// Exact stationary covariance of s_t = (g_t, r_t): the solution of Σ = AΣAᵀ + Q.
    pub fn stationary_covariance(&self) -> &DMatrix<f64> {
        &self.stationary
    }

    /// The support of the weights (entry ≠ 0) as [`Masks`]; every latent rendered
    /// (`g_to_o` = 1), no policy block (actions are exogenous).
    pub fn masks(&self) -> Masks {
        let (d, m) = (self.d, self.m);
        // Indices are in range by construction, so the setters cannot fail.
        let mut out = Masks::empty(d, m).unwrap_or_else(|_| unreachable!("d >= 1 is validated"));
        for i in 0..d {
            for j in 0..d {
                let _ = out.set_g_to_g(i, j, self.w_gg[(i, j)] != 0.0);
            }
            for k in 0..m {
                let _ = out.set_a_to_g(i, k, self.w_ag[(i, k)] != 0.0);
            }
            let _ = out.set_r_to_g(i, self.w_rg[i] != 0.0);
            let _ = out.set_g_to_r(i, self.w_gr[i] != 0.0);
        }
        for k in 0..m {
            let _ = out.set_a_to_r(k, self.w_ar[k] != 0.0);
        }
        out
    }

    /// L_{t-1} in canonical order: g_0..g_{d-1}, a_0..a_{m-1}, r (all at time -1).
    pub fn lagged_variables(&self) -> Vec<Var> {
        let mut v: Vec<Var> = (0..self.d).map(|i| Var::g(i, -1)).collect();
        v.extend((0..self.m).map(|k| Var::a(k, -1)));
        v.push(Var::r(-1));
        v
    }

    /// The targets of slice t: g_0..g_{d-1}, r (time 0).
    pub fn target_variables(&self) -> Vec<Var> {
        let mut v: Vec<Var> = (0..self.d).map(|i| Var::g(i, 0)).collect();
        v.push(Var::r(0));
        v
    }

    /// The structural weights of `target` (g_i@0 or r@0) on every lagged variable, in
    /// [`Self::lagged_variables`] order (0 where there is no edge).
    ///
    /// # Errors
    /// [`CausalError::UnknownVariable`] if `target` is not a latent < d or the reward at time 0.
    pub fn structural_weights(&self, target: Var) -> Result<Vec<(Var, f64)>> {
        let lagged = self.lagged_variables();
        let w = |v: &Var| -> f64 {
            match (target.node, v.node) {
                (Node::Latent(i), Node::Latent(j)) => self.w_gg[(i, j)],
                (Node::Latent(i), Node::Action(k)) => self.w_ag[(i, k)],
                (Node::Latent(i), Node::Reward) => self.w_rg[i],
                (Node::Reward, Node::Latent(j)) => self.w_gr[j],
                (Node::Reward, Node::Action(k)) => self.w_ar[k],
                _ => 0.0,
            }
        };
        let ok = target.time == 0
            && match target.node {
                Node::Latent(i) => i < self.d,
                Node::Reward => true,
                Node::Action(_) => false,
            };
        if !ok {
            return Err(CausalError::UnknownVariable {
                var: target,
                why: format!(
                    "targets are g0@0..g{}@0 and r@0 (actions are exogenous)",
                    self.d - 1
                ),
            });
        }
        Ok(lagged.iter().map(|v| (*v, w(v))).collect())
    }

    /// The exact joint covariance of (L_{t-1}, slice t) with its [`Var`] tags.
    ///
    /// # Errors
    /// Never for a validated SEM in practice; propagates internal validation.
    pub fn population(&self) -> Result<PopulationCovariance> {
        PopulationCovariance::new(self)
    }

    /// Simulates one stationary trajectory of `n` transitions as [`LaggedData`] (episode 0).
    ///
    /// s_0 is drawn from the stationary law N(0, Σ) (so no burn-in is needed), then each step
    /// draws a_{t-1} = chol(Σ_a)·ξ (m standard normals) and the noise (d + 1 standard
    /// normals, latents first), all from `ChaCha8Rng::seed_from_u64(seed)` with
    /// `rand_distr::StandardNormal`: same (SEM, n, seed) ⇒ bit-identical data.
    /// Columns: g_0..g_{d-1}@-1, a_0..a_{m-1}@-1, r@-1, g_0..g_{d-1}@0, r@0.
    ///
    /// # Errors
    /// `InvalidParam` if n = 0.
    ///
    /// # Complexity
    /// O(n (d + 1)(d + 1 + m)).
    pub fn sample_lagged(&self, n: usize, seed: u64) -> Result<LaggedData> {
        if n == 0 {
            return Err(CausalError::InvalidParam {
                name: "n",
                value: "0".into(),
                allowed: ">= 1 transitions".into(),
            });
        }
        let (d, m) = (self.d, self.m);
        let ds = d + 1;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut normal = move || -> f64 { StandardNormal.sample(&mut rng) };
        let chol = |s: &DMatrix<f64>| -> Result<DMatrix<f64>> {
            s.clone().cholesky().map(|c| c.l()).ok_or_else(|| {
                CausalError::Numerical("stationary covariance is not positive definite".into())
            })
        };
        let ls = chol(&self.stationary)?;
        let la = if m > 0 {
            chol(&self.action_cov)?
        } else {
            DMatrix::zeros(0, 0)
        };
        let sd_noise: Vec<f64> = (0..ds).map(|i| self.system.noise[(i, i)].sqrt()).collect();
        let xi = DVector::from_fn(ds, |_, _| normal());
        let mut s = &ls * xi;
        let p = ds + m + ds;
        let mut data = vec![0.0; n * p];
        let (a, b) = (&self.system.a, &self.system.b);
        let mut act = DVector::zeros(m);
        let mut next = DVector::zeros(ds);
        for t in 0..n {
            let xa = DVector::from_fn(m, |_, _| normal());
            act.copy_from(&(&la * xa));
            next.gemv(1.0, a, &s, 0.0);
            next.gemv(1.0, b, &act, 1.0);
            for (i, sdi) in sd_noise.iter().enumerate() {
                next[i] += sdi * normal();
            }
            for i in 0..d {
                data[i * n + t] = s[i];
                data[(ds + m + i) * n + t] = next[i];
            }
            for k in 0..m {
                data[(d + k) * n + t] = act[k];
            }
            data[(d + m) * n + t] = s[d];
            data[(p - 1) * n + t] = next[d];
            std::mem::swap(&mut s, &mut next);
        }
        let mut cols = self.lagged_variables();
        cols.extend(self.target_variables());
        LaggedData::new(cols, data, vec![0; n], d, m, None)
    }
}

impl TryFrom<LinearGaussianSemData> for LinearGaussianSem {
    type Error = CausalError;
    fn try_from(p: LinearGaussianSemData) -> Result<Self> {
        LinearGaussianSem::new(p)
    }
}

impl From<LinearGaussianSem> for LinearGaussianSemData {
    fn from(s: LinearGaussianSem) -> Self {
        s.to_data()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data() -> LinearGaussianSemData {
        LinearGaussianSemData {
            g_to_g: vec![vec![0.5, 0.0], vec![0.3, -0.4]],
            a_to_g: vec![vec![0.7], vec![0.0]],
            r_to_g: vec![0.0, 0.2],
            g_to_r: vec![1.0, 0.0],
            a_to_r: vec![0.5],
            noise_g: vec![1.0, 0.5],
            noise_r: 0.3,
            action_cov: None,
        }
    }

    #[test]
    fn validates_and_round_trips() {
        let sem = LinearGaussianSem::new(data()).unwrap();
        assert_eq!((sem.d(), sem.m()), (2, 1));
        let json = serde_json::to_string(&sem).unwrap();
        let back: LinearGaussianSem = serde_json::from_str(&json).unwrap();
        assert_eq!(back, sem);
        let s = sem.stationary_covariance();
        let sys = sem.augmented();
        let res = s - &sys.a * s * sys.a.transpose() - &sys.q;
        assert!(res.amax() < 1e-12);
        let m = sem.masks();
        assert!(m.g_to_g(1, 0) && !m.g_to_g(0, 1) && m.r_to_g(1) && m.a_to_r(0));
        assert_eq!(m.n_edges(), 7);

        let mut bad = data();
        bad.noise_g[1] = 0.0;
        assert!(
            LinearGaussianSem::new(bad)
                .unwrap_err()
                .to_string()
                .contains("noise_g")
        );
        let mut bad = data();
        bad.a_to_g[1] = vec![];
        assert!(matches!(
            LinearGaussianSem::new(bad),
            Err(CausalError::MaskShape {
                field: "a_to_g",
                ..
            })
        ));
        let mut bad = data();
        bad.g_to_g[0][0] = 1.2;
        assert!(
            LinearGaussianSem::new(bad)
                .unwrap_err()
                .to_string()
                .contains("spectral radius")
        );
        let mut bad = data();
        bad.action_cov = Some(vec![vec![-1.0]]);
        assert!(
            LinearGaussianSem::new(bad)
                .unwrap_err()
                .to_string()
                .contains("action_cov")
        );
        let mut bad = data();
        bad.g_to_r[0] = f64::NAN;
        assert!(LinearGaussianSem::new(bad).is_err());
    }

    #[test]
    fn sampling_is_seeded_and_tagged() {
        let sem = LinearGaussianSem::new(data()).unwrap();
        let a = sem.sample_lagged(50, 3).unwrap();
        let b = sem.sample_lagged(50, 3).unwrap();
        let c = sem.sample_lagged(50, 4).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.raw(), c.raw());
        assert_eq!(a.lagged(), sem.lagged_variables());
        assert_eq!(a.targets(), sem.target_variables());
        // Consecutive rows chain: the target of row t is the lagged slice of row t+1.
        let (g0l, g0) = (
            a.column(Var::g(0, -1)).unwrap(),
            a.column(Var::g(0, 0)).unwrap(),
        );
        assert!((1..50).all(|t| g0l[t] == g0[t - 1]));
        assert!(sem.sample_lagged(0, 1).is_err());
    }
}
