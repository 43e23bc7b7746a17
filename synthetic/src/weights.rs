//! The numeric parameters of a generated latent MDP (`weights.json`): mechanism weights,
//! reward weights, noise, behavior-policy gains, the LQR solution and the observation embedding;
//! and the augmented linear system x_t = A x_{t-1} + u_t used by the population oracle.

use adacred_causal::population::AugmentedSystem;
use adacred_causal::{Masks, Var};
use nalgebra::DMatrix;
use rand::Rng;
use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::config::{
    ActionDistribution, ActionSpec, EdgeFn, GeneratorConfig, MechanismKind, PolicySpec,
    RewardFamily,
};
use crate::error::{Result, SynthError};
use crate::linalg::{component_spectral_radius, spectral_radius};
use crate::lqr::solve_dare;
use crate::noise::NoiseFamily;
use crate::observation::ObservationParams;
use crate::rng::{OBSERVATION_STREAM, WEIGHTS_STREAM, stream_rng};

/// Numeric behavior-policy parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PolicyParams {
    /// Exogenous random actions with standard deviation `scale` (discrete: uniform levels).
    Exogenous {
        /// Gaussian or uniform.
        distribution: ActionDistribution,
        /// Standard deviation.
        scale: f64,
    },
    /// a_t = G g_t + noise_scale·N(0, I); discrete: argmax_l (G g_t)_l + noise_scale·Gumbel.
    LinearFeedback {
        /// G: m × d (continuous) or K × d logits with row 0 = 0 (discrete); nonzero exactly on
        /// the `policy` mask.
        gain: Vec<Vec<f64>>,
        /// Noise standard deviation (Gumbel scale for discrete).
        noise_scale: f64,
    },
    /// a_t = −K g_t + noise_scale·N(0, I) with K = [`Weights::lqr`]`.gain`.
    Lqr {
        /// Noise standard deviation.
        noise_scale: f64,
    },
    /// Episodes of three kinds (see [`crate::EpisodeKind`]).
    Mixture {
        /// Fractions (random, medium, expert).
        fractions: [f64; 3],
        /// Standard deviation of random actions.
        random_scale: f64,
        /// Noise of medium and expert actions.
        noise_scale: f64,
        /// Medium episodes use medium_gain·(−K).
        medium_gain: f64,
    },
}

/// The solved LQR problem of a linear-quadratic model (policy a = −K g).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LqrWeights {
    /// K, m × d (entries below 1e-10·max|K| set to exactly 0, so the support is exact).
    pub gain: Vec<Vec<f64>>,
    /// The value matrix P, d × d.
    pub value: Vec<Vec<f64>>,
    /// Relative Riccati residual reached (< 1e-9).
    pub residual: f64,
    /// Spectral radius of the closed loop A − BK (< 1).
    pub closed_loop_radius: f64,
}

/// All numeric parameters of a generated model (`weights.json`). Matrices are row = child.
///
/// Equations (docs/THEORY.md, Definitions), with f ≡ identity for the linear mechanism:
///
/// ```text
/// g_{i,t} = Σ_j g_to_g[i][j]·f_ij(g_{j,t-1}) + Σ_k a_to_g[i][k]·a_{k,t-1}
///           + r_to_g[i]·r_{t-1} + latent_noise_scale·ε
/// linear    r_t =   Σ_i g_to_r[i]·g_{i,t-1}    + Σ_k a_to_r[k]·a_{k,t-1}   + reward_noise_scale·ε
/// quadratic r_t = −(Σ_i g_to_r[i]·g_{i,t-1}²   + Σ_k a_to_r[k]·a_{k,t-1}²) + …   (costs > 0)
/// nonlinear r_t =   Σ_i g_to_r[i]·φ_i(g_{i,t-1}) + Σ_k a_to_r[k]·a_{k,t-1} + …
/// ```
///
/// For discrete actions the action terms are tables indexed by the level a_{t-1} (level 0 = 0):
/// `a_to_g[i][a]` in the latent equation and `a_to_r[a]` added to the reward in every family.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Weights {
    /// Number of latents.
    pub d: usize,
    /// Number of action dimensions (1 for discrete).
    pub m: usize,
    /// `Some(K)` for discrete actions.
    pub action_levels: Option<usize>,
    /// Mechanism family.
    pub mechanism: MechanismKind,
    /// d × d, zero off the c_gg mask.
    pub g_to_g: Vec<Vec<f64>>,
    /// Per-edge functions (nonlinear mechanism only), d × d (`linear` off the mask).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub g_to_g_fn: Option<Vec<Vec<EdgeFn>>>,
    /// d × m (continuous) or d × K level table (discrete), zero off the c_ag mask.
    pub a_to_g: Vec<Vec<f64>>,
    /// d, zero off the c_rg mask.
    pub r_to_g: Vec<f64>,
    /// Reward family.
    pub reward: RewardFamily,
    /// d: linear coefficients, quadratic costs, or nonlinear weights; zero off c_gr.
    pub g_to_r: Vec<f64>,
    /// Reward functions φ_i (nonlinear reward only), d.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub g_to_r_fn: Option<Vec<EdgeFn>>,
    /// m (coefficients / costs) or K (discrete table); zero off c_ar.
    pub a_to_r: Vec<f64>,
    /// Noise family of latents and reward.
    pub noise: NoiseFamily,
    /// Latent noise standard deviation.
    pub latent_noise_scale: f64,
    /// Reward noise standard deviation.
    pub reward_noise_scale: f64,
    /// Behavior policy.
    pub policy: PolicyParams,
    /// The LQR solution, when the model is linear-quadratic with continuous actions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lqr: Option<LqrWeights>,
    /// Observation embedding.
    pub observation: ObservationParams,
}

fn to_dm(rows: &[Vec<f64>], nrows: usize, ncols: usize) -> DMatrix<f64> {
    DMatrix::from_fn(nrows, ncols, |i, j| rows[i][j])
}

fn to_rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

fn signed<R: Rng + ?Sized>(rng: &mut R, [lo, hi]: [f64; 2]) -> f64 {
    let x = if lo == hi {
        lo
    } else {
        rng.random_range(lo..=hi)
    };
    if rng.random::<bool>() { x } else { -x }
}

fn magnitude<R: Rng + ?Sized>(rng: &mut R, [lo, hi]: [f64; 2]) -> f64 {
    if lo == hi {
        lo
    } else {
        rng.random_range(lo..=hi)
    }
}

impl Weights {
    /// W = g_to_g as a matrix.
    pub fn g_to_g_matrix(&self) -> DMatrix<f64> {
        to_dm(&self.g_to_g, self.d, self.d)
    }
    /// B = a_to_g as a matrix (d × m, or d × K for discrete).
    pub fn a_to_g_matrix(&self) -> DMatrix<f64> {
        let cols = self.a_to_g.first().map_or(0, Vec::len);
        to_dm(&self.a_to_g, self.d, cols)
    }
    /// The behavior-policy gain G acting on g_t (m × d), when the policy is linear in g
    /// (exogenous → 0, linear feedback, LQR → −K); `None` for discrete actions or mixtures.
    pub fn policy_gain(&self) -> Option<DMatrix<f64>> {
        if self.action_levels.is_some() {
            return None;
        }
        match &self.policy {
            PolicyParams::Exogenous { .. } => Some(DMatrix::zeros(self.m, self.d)),
            PolicyParams::LinearFeedback { gain, .. } => Some(to_dm(gain, self.m, self.d)),
            PolicyParams::Lqr { .. } => self.lqr_gain().map(|k| -k),
            PolicyParams::Mixture { .. } => None,
        }
    }
    /// The LQR gain K (a = −K g), if solved.
    pub fn lqr_gain(&self) -> Option<DMatrix<f64>> {
        self.lqr.as_ref().map(|l| to_dm(&l.gain, self.m, self.d))
    }

    /// The augmented linear system (A, Q) of a linear-Gaussian model (no exogenous inputs: the
    /// actions are part of the state).
    ///
    /// State x_t = (g_{0,t}, …, g_{d-1,t}, a_{0,t}, …, a_{m-1,t}, r_t) — the CSV column order —
    /// with x_t = A x_{t-1} + u_t, Cov(u_t) = Q, u_t independent over t. The blocks are
    /// A = [[W, B, w_rg], [G W, G B, G w_rg], [w_grᵀ, w_arᵀ, 0]] where W = g_to_g, B = a_to_g,
    /// G = the policy gain (0 for exogenous actions), and
    /// Q = [[σ_g² I, σ_g² Gᵀ, 0], [σ_g² G, σ_g² G Gᵀ + σ_a² I, 0], [0, 0, σ_r²]].
    /// Then the stationary Σ solves Σ = A Σ Aᵀ + Q and Cov(x_t, x_{t-1}) = A Σ, so the
    /// covariance of the lagged sample (L_{t-1}, targets) is read off [[Σ, Σ Aᵀ], [A Σ, Σ]]
    /// ([`AugmentedSystem::lagged_covariance`]).
    ///
    /// # Errors
    /// [`SynthError::NotApplicable`] unless the mechanism and reward are linear, actions are
    /// continuous and the policy is exogenous, linear feedback or LQR (one linear policy).
    ///
    /// ```
    /// use adacred_synthetic::{Generator, GeneratorConfig};
    /// let g = Generator::new(&GeneratorConfig::default()).unwrap();
    /// let sys = g.weights().augmented_system().unwrap();
    /// assert_eq!(sys.a.nrows(), 10 + 2 + 1);
    /// let s = sys.stationary_covariance().unwrap();
    /// // Σ = A Σ Aᵀ + Q
    /// assert!((&sys.a * &s * sys.a.transpose() + &sys.q - &s).amax() < 1e-9);
    /// ```
    pub fn augmented_system(&self) -> Result<AugmentedSystem> {
        if self.mechanism != MechanismKind::Linear || self.reward != RewardFamily::Linear {
            return Err(SynthError::NotApplicable(
                "the augmented linear system needs a linear mechanism and a linear reward".into(),
            ));
        }
        if self.action_levels.is_some() {
            return Err(SynthError::NotApplicable(
                "the augmented linear system needs continuous actions".into(),
            ));
        }
        let gain = self.policy_gain().ok_or_else(|| {
            SynthError::NotApplicable(
                "the augmented linear system needs one linear behavior policy (not a mixture)"
                    .into(),
            )
        })?;
        let sa = match &self.policy {
            PolicyParams::Exogenous { scale, .. } => *scale,
            PolicyParams::LinearFeedback { noise_scale, .. } => *noise_scale,
            PolicyParams::Lqr { noise_scale } => *noise_scale,
            PolicyParams::Mixture { .. } => unreachable!("excluded above"),
        };
        let (d, m) = (self.d, self.m);
        let n = d + m + 1;
        let w = self.g_to_g_matrix();
        let b = self.a_to_g_matrix();
        let mut a = DMatrix::zeros(n, n);
        a.view_mut((0, 0), (d, d)).copy_from(&w);
        a.view_mut((0, d), (d, m)).copy_from(&b);
        for i in 0..d {
            a[(i, d + m)] = self.r_to_g[i];
        }
        let gw = &gain * &w;
        let gb = &gain * &b;
        let grg = &gain * DMatrix::from_column_slice(d, 1, &self.r_to_g);
        a.view_mut((d, 0), (m, d)).copy_from(&gw);
        a.view_mut((d, d), (m, m)).copy_from(&gb);
        a.view_mut((d, d + m), (m, 1)).copy_from(&grg);
        for i in 0..d {
            a[(d + m, i)] = self.g_to_r[i];
        }
        for k in 0..m {
            a[(d + m, d + k)] = self.a_to_r[k];
        }
        let sg2 = self.latent_noise_scale.powi(2);
        let mut q = DMatrix::zeros(n, n);
        for i in 0..d {
            q[(i, i)] = sg2;
        }
        let gt = gain.transpose() * sg2;
        q.view_mut((0, d), (d, m)).copy_from(&gt);
        q.view_mut((d, 0), (m, d)).copy_from(&gt.transpose());
        let mut aa = &gain * gain.transpose() * sg2;
        for k in 0..m {
            aa[(k, k)] += sa * sa;
        }
        q.view_mut((d, d), (m, m)).copy_from(&aa);
        q[(d + m, d + m)] = self.reward_noise_scale.powi(2);
        let variables = (0..d)
            .map(|i| Var::g(i, 0))
            .chain((0..m).map(|k| Var::a(k, 0)))
            .chain(std::iter::once(Var::r(0)))
            .collect();
        Ok(AugmentedSystem::autonomous(a, q, variables))
    }

    /// Draws every weight for `config` and the (resolved) `masks`, solves the LQR problem when
    /// the model is linear-quadratic, and checks stability.
    ///
    /// Returns the weights and the masks with the policy block completed (for LQR and mixture
    /// policies the policy edges are the support of the LQR gain).
    ///
    /// # Errors
    /// [`SynthError::InvalidConfig`] for contradictions between masks and config (policy edges
    /// with an exogenous policy, discrete actions with m ≠ 1, …), [`SynthError::NotApplicable`]
    /// for an LQR policy outside the linear-quadratic model, [`SynthError::Riccati`] if the DARE
    /// fails, [`SynthError::Unstable`] for unstable dynamics.
    pub fn sample(config: &GeneratorConfig, masks: &Masks) -> Result<(Weights, Masks)> {
        let mut rng = stream_rng(config.seed, WEIGHTS_STREAM);
        let (d, m) = (masks.d(), masks.m());
        let levels = match config.actions {
            ActionSpec::Continuous => None,
            ActionSpec::Discrete { levels } => {
                if m != 1 {
                    return Err(SynthError::config(
                        "actions.discrete",
                        format!("m = {m}"),
                        "discrete actions need exactly one action dimension (m = 1)",
                    ));
                }
                Some(levels)
            }
        };
        let mech = &config.mechanism;
        let nonlinear = mech.kind == MechanismKind::NonlinearAdditive;
        // g → g
        let mut w = DMatrix::<f64>::zeros(d, d);
        let mut fns = vec![vec![EdgeFn::Linear; d]; d];
        for i in 0..d {
            for j in 0..d {
                if masks.g_to_g(i, j) {
                    w[(i, j)] = signed(&mut rng, mech.weight_range);
                    if nonlinear && !(i == j && mech.linear_self_loops) {
                        fns[i][j] = mech.functions[rng.random_range(0..mech.functions.len())];
                    }
                }
            }
        }
        // ρ of W (|W| for nonlinear mechanisms) after the rescale, for the stability check
        let mut scaled_radius = None;
        if let Some(target) = mech.spectral_radius {
            let rho = if nonlinear {
                component_spectral_radius(&w.abs())?
            } else {
                component_spectral_radius(&w)?
            };
            if rho > 0.0 {
                let f = target / rho;
                w *= f;
                scaled_radius = Some(rho * f);
            } else {
                scaled_radius = Some(0.0);
            }
        }
        // a → g
        let acols = levels.unwrap_or(m);
        let mut ag = vec![vec![0.0; acols]; d];
        for (i, row) in ag.iter_mut().enumerate() {
            if masks.a_to_g(i, 0) || (levels.is_none() && (0..m).any(|k| masks.a_to_g(i, k))) {
                for (k, x) in row.iter_mut().enumerate() {
                    let on = match levels {
                        None => masks.a_to_g(i, k),
                        Some(_) => k > 0 && masks.a_to_g(i, 0),
                    };
                    if on {
                        *x = signed(&mut rng, mech.weight_range);
                    }
                }
            }
        }
        let rg: Vec<f64> = (0..d)
            .map(|i| {
                if masks.r_to_g(i) {
                    signed(&mut rng, mech.weight_range)
                } else {
                    0.0
                }
            })
            .collect();
        // reward
        let rs = &config.reward;
        let quadratic = rs.family == RewardFamily::Quadratic;
        let gr: Vec<f64> = (0..d)
            .map(|i| match (masks.g_to_r(i), quadratic) {
                (false, _) => 0.0,
                (true, true) => magnitude(&mut rng, rs.weight_range),
                (true, false) => signed(&mut rng, rs.weight_range),
            })
            .collect();
        let gr_fn = (rs.family == RewardFamily::Nonlinear).then(|| {
            (0..d)
                .map(|i| {
                    if masks.g_to_r(i) {
                        rs.functions[rng.random_range(0..rs.functions.len())]
                    } else {
                        EdgeFn::Linear
                    }
                })
                .collect::<Vec<_>>()
        });
        let ar: Vec<f64> = match levels {
            None => (0..m)
                .map(|k| match (masks.a_to_r(k), quadratic) {
                    (false, _) => 0.0,
                    (true, true) => magnitude(&mut rng, rs.weight_range),
                    (true, false) => signed(&mut rng, rs.weight_range),
                })
                .collect(),
            Some(kl) => (0..kl)
                .map(|l| {
                    if l == 0 || !masks.a_to_r(0) {
                        0.0
                    } else if quadratic {
                        -magnitude(&mut rng, rs.weight_range)
                    } else {
                        signed(&mut rng, rs.weight_range)
                    }
                })
                .collect(),
        };
        // LQR, when the model is linear-quadratic with continuous actions
        let needs_lqr = matches!(
            config.policy,
            PolicySpec::Lqr { .. } | PolicySpec::Mixture { .. }
        );
        let lqr_why_not = if mech.kind != MechanismKind::Linear {
            Some("the mechanism is not linear".to_string())
        } else if !quadratic {
            Some("the reward is not quadratic (reward.family = quadratic)".to_string())
        } else if levels.is_some() {
            Some("actions are discrete".to_string())
        } else if let Some(k) = (0..m).find(|&k| !masks.a_to_r(k)) {
            Some(format!(
                "a_to_r[{k}] = 0: the control cost R must be positive definite, so every action \
                 dimension needs an a→r edge"
            ))
        } else if masks.has_reward_feedback() {
            Some("r→g edges make the reward part of the state".to_string())
        } else {
            None
        };
        let bmat = to_dm(&ag, d, acols);
        let lqr = match (&lqr_why_not, needs_lqr) {
            (Some(why), true) => {
                return Err(SynthError::NotApplicable(format!(
                    "policy `{}` needs the LQR solution, but {why}",
                    policy_name(&config.policy)
                )));
            }
            (Some(_), false) => None,
            (None, _) => {
                let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(gr.clone()));
                let r = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(ar.clone()));
                match solve_dare(&w, &bmat, &q, &r, config.episodes.discount) {
                    Ok(sol) => {
                        let mut k = sol.gain.clone();
                        let tol = 1e-10 * k.amax().max(1e-300);
                        k.iter_mut().for_each(|x| {
                            if x.abs() <= tol {
                                *x = 0.0
                            }
                        });
                        Some(LqrWeights {
                            gain: to_rows(&k),
                            value: to_rows(&sol.p),
                            residual: sol.residual,
                            closed_loop_radius: spectral_radius(&(&w - &bmat * &k))?,
                        })
                    }
                    Err(e) if needs_lqr => return Err(e),
                    Err(_) => None,
                }
            }
        };
        // policy
        let mut masks = masks.clone();
        let policy = match &config.policy {
            PolicySpec::Exogenous {
                distribution,
                scale,
            } => {
                if masks.has_policy() && policy_edges(&masks) > 0 {
                    return Err(SynthError::config(
                        "policy.kind",
                        "exogenous",
                        "linear_feedback when the masks have policy edges \
                         (or remove the policy edges)",
                    ));
                }
                masks.clear_policy();
                PolicyParams::Exogenous {
                    distribution: *distribution,
                    scale: *scale,
                }
            }
            PolicySpec::LinearFeedback {
                gain_range,
                noise_scale,
            } => {
                if policy_edges(&masks) == 0 {
                    return Err(SynthError::config(
                        "policy.kind",
                        "linear_feedback",
                        "a structure with policy edges (structure.n_policy_edges >= 1 or an \
                         explicit masks.policy block)",
                    ));
                }
                let rows = levels.unwrap_or(m);
                let gain = (0..rows)
                    .map(|k| {
                        (0..d)
                            .map(|j| {
                                let on = match levels {
                                    None => masks.policy(k, j),
                                    Some(_) => k > 0 && masks.policy(0, j),
                                };
                                if on {
                                    signed(&mut rng, *gain_range)
                                } else {
                                    0.0
                                }
                            })
                            .collect()
                    })
                    .collect();
                PolicyParams::LinearFeedback {
                    gain,
                    noise_scale: *noise_scale,
                }
            }
            PolicySpec::Lqr { .. } | PolicySpec::Mixture { .. } => {
                if policy_edges(&masks) > 0 {
                    return Err(SynthError::config(
                        "structure policy edges",
                        policy_edges(&masks),
                        "0 with the lqr / mixture policy: its policy edges are the support of \
                         the LQR gain",
                    ));
                }
                let k = &lqr.as_ref().expect("LQR solved when needed").gain;
                masks.clear_policy();
                for (kk, row) in k.iter().enumerate() {
                    for (j, &x) in row.iter().enumerate() {
                        if x != 0.0 {
                            masks.set_policy(kk, j, true)?;
                        }
                    }
                }
                match &config.policy {
                    PolicySpec::Lqr { noise_scale } => PolicyParams::Lqr {
                        noise_scale: *noise_scale,
                    },
                    PolicySpec::Mixture {
                        random,
                        medium,
                        expert,
                        random_scale,
                        noise_scale,
                        medium_gain,
                    } => PolicyParams::Mixture {
                        fractions: [*random, *medium, *expert],
                        random_scale: *random_scale,
                        noise_scale: *noise_scale,
                        medium_gain: *medium_gain,
                    },
                    _ => unreachable!("outer match"),
                }
            }
        };
        let mut orng = stream_rng(config.seed, OBSERVATION_STREAM);
        let observation = ObservationParams::sample(&config.observation, &masks, &mut orng);
        let weights = Weights {
            d,
            m,
            action_levels: levels,
            mechanism: mech.kind,
            g_to_g: to_rows(&w),
            g_to_g_fn: nonlinear.then_some(fns),
            a_to_g: ag,
            r_to_g: rg,
            reward: rs.family,
            g_to_r: gr,
            g_to_r_fn: gr_fn,
            a_to_r: ar,
            noise: config.noise.family,
            latent_noise_scale: config.noise.latent_scale,
            reward_noise_scale: config.noise.reward_scale,
            policy,
            lqr,
            observation,
        };
        weights.check_stability_known(scaled_radius)?;
        Ok((weights, masks))
    }

    /// Stability of the dynamics under the behavior policy: the spectral radius of the
    /// (g, r) transition matrix — exact for linear models, of the entry-wise |·| bound for
    /// nonlinear ones (all edge functions are 1-Lipschitz, so ρ(|A|) < 1 is sufficient).
    ///
    /// # Errors
    /// [`SynthError::Unstable`] naming the matrix and what to change;
    /// [`SynthError::NotApplicable`] for quadratic reward with r→g edges (no global bound).
    pub fn check_stability(&self) -> Result<()> {
        self.check_stability_known(None)
    }

    /// [`Weights::check_stability`], given `w_radius` = ρ(W) (ρ(|W|) for a nonlinear
    /// mechanism) when the caller already computed it (the spectral-radius rescale). Then the
    /// matrices that equal W (or |W|) — no r→g edges and a zero policy gain, i.e. exogenous or
    /// discrete actions and the random episodes of a mixture — are not decomposed again.
    ///
    /// The rescale computed ρ(W₀) for the drawn W₀ and set W = fl(f·W₀) with f = target / ρ(W₀);
    /// the radius passed is fl(ρ(W₀)·f). Each entry of W is f·W₀ up to a relative rounding of
    /// one unit in the last place, far below the backward error (≈ d·ε·‖W‖) of any eigenvalue
    /// computation of W itself, so it is as exact as a second decomposition would be. A value
    /// within 1e-9 of 1 is still checked by a decomposition.
    fn check_stability_known(&self, w_radius: Option<f64>) -> Result<()> {
        let d = self.d;
        let feedback = self.r_to_g.iter().any(|&x| x != 0.0);
        if feedback && self.reward == RewardFamily::Quadratic {
            return Err(SynthError::NotApplicable(
                "quadratic reward with r→g edges: r grows like g², so the feedback r→g has no \
                 stability guarantee; use a linear or nonlinear reward, or remove the r→g edges"
                    .into(),
            ));
        }
        // exact for linear dynamics (discrete actions are a bounded input and do not matter);
        // nonlinear edge functions or a nonlinear reward inside the r→g loop need the bound
        let exact = self.mechanism == MechanismKind::Linear
            && !(feedback && self.reward == RewardFamily::Nonlinear);
        let w = self.g_to_g_matrix();
        let b = self.a_to_g_matrix();
        let mut gains: Vec<DMatrix<f64>> = Vec::new();
        if self.action_levels.is_none() {
            match &self.policy {
                PolicyParams::Mixture { medium_gain, .. } => {
                    let k = self.lqr_gain().expect("mixture has LQR");
                    gains.push(DMatrix::zeros(self.m, d));
                    gains.push(-&k * *medium_gain);
                    gains.push(-k);
                }
                _ => gains.push(self.policy_gain().expect("continuous, not mixture")),
            }
        } else {
            gains.push(DMatrix::zeros(self.m, d)); // bounded discrete input: no feedback term
        }
        for g in gains {
            let (mat, what) = if feedback {
                let mut a = DMatrix::zeros(d + 1, d + 1);
                let top = if self.action_levels.is_none() {
                    &w + &b * &g
                } else {
                    w.clone()
                };
                a.view_mut((0, 0), (d, d)).copy_from(&top);
                for i in 0..d {
                    a[(i, d)] = self.r_to_g[i];
                    let via_a: f64 = if self.action_levels.is_none() {
                        (0..self.m).map(|k| self.a_to_r[k] * g[(k, i)]).sum()
                    } else {
                        0.0
                    };
                    a[(d, i)] = self.g_to_r[i] + via_a;
                }
                (
                    a,
                    "the augmented (g, r) transition matrix (r→g edges present)",
                )
            } else if self.action_levels.is_none() {
                (
                    &w + &b * &g,
                    "the g→g transition matrix W + B·G under the policy",
                )
            } else {
                (w.clone(), "the g→g transition matrix W")
            };
            let (mat, what) = if exact {
                (mat, what.to_string())
            } else {
                (mat.abs(), format!("the Lipschitz bound |·| of {what}"))
            };
            let reuse = w_radius.filter(|&r| {
                !feedback && r < 1.0 - 1e-9 && (g.is_empty() || g.iter().all(|&x| x == 0.0))
            });
            let rho = match reuse {
                Some(r) => r,
                None => component_spectral_radius(&mat)?,
            };
            if rho.is_nan() || rho >= 1.0 {
                return Err(SynthError::Unstable {
                    what,
                    radius: rho,
                    hint: "lower mechanism.spectral_radius, mechanism.weight_range (r→g and a→g \
                           weights), reward.weight_range or the policy gain"
                        .into(),
                });
            }
        }
        Ok(())
    }
}

fn policy_edges(m: &Masks) -> usize {
    (0..m.m())
        .flat_map(|k| (0..m.d()).map(move |j| (k, j)))
        .filter(|&(k, j)| m.policy(k, j))
        .count()
}

fn policy_name(p: &PolicySpec) -> &'static str {
    match p {
        PolicySpec::Exogenous { .. } => "exogenous",
        PolicySpec::LinearFeedback { .. } => "linear_feedback",
        PolicySpec::Lqr { .. } => "lqr",
        PolicySpec::Mixture { .. } => "mixture",
    }
}
