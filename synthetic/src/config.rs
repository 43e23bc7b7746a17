//! The generator configuration: one serde struct, `Default` = the embedded default dataset used
//! by `adacred verify`, validated once at the boundary by [`GeneratorConfig::validate`].
//!
//! | field | default | purpose | allowed |
//! |---|---|---|---|
//! | `seed` | 0 | master seed of every random stream | any u64 |
//! | `structure` | sampled, d = 10, m = 2, 3 distractors | where the masks come from | see [`StructureSpec`] |
//! | `mechanism` | linear, weights ∈ ±[0.5, 1.0], ρ(g→g) = 0.8 | transition functions | see [`MechanismSpec`] |
//! | `noise` | Gaussian, scale 1 (latent), 0.5 (reward) | additive noise | see [`NoiseSpec`] |
//! | `reward` | linear, weights ∈ ±[0.5, 1.0] | reward function | see [`RewardSpec`] |
//! | `actions` | continuous | action space | continuous, or discrete K ≥ 2 with m = 1 |
//! | `policy` | exogenous Gaussian, scale 1 | behavior policy | see [`PolicySpec`] |
//! | `observation` | identity | how o_t renders g_t | see [`ObservationSpec`] |
//! | `episodes` | 200 episodes × 101 steps (20 000 transitions) | sample size | see [`EpisodeSpec`] |
//!
//! ```
//! use adacred_synthetic::GeneratorConfig;
//! let cfg = GeneratorConfig::default();
//! cfg.validate().unwrap();
//! let json = serde_json::to_string_pretty(&cfg).unwrap();
//! let back: GeneratorConfig = serde_json::from_str(&json).unwrap();
//! assert_eq!(back, cfg);
//! let mut bad = cfg.clone();
//! bad.episodes.horizon = 1;
//! assert!(bad.validate().unwrap_err().to_string().contains("episodes.horizon"));
//! ```

use std::path::PathBuf;

use adacred_causal::Masks;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SynthError};
use crate::noise::NoiseFamily;

/// Complete description of a synthetic latent-MDP dataset (see the module table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeneratorConfig {
    /// Master seed of every random stream (structure, weights, embedding, episodes).
    pub seed: u64,
    /// Where the masks come from.
    pub structure: StructureSource,
    /// Transition mechanism of the latents.
    pub mechanism: MechanismSpec,
    /// Additive noise of latents and reward.
    pub noise: NoiseSpec,
    /// Reward family.
    pub reward: RewardSpec,
    /// Action space.
    pub actions: ActionSpec,
    /// Behavior policy.
    pub policy: PolicySpec,
    /// Observation model.
    pub observation: ObservationSpec,
    /// Number and length of episodes, initial state, burn-in, discount.
    pub episodes: EpisodeSpec,
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        GeneratorConfig {
            seed: 0,
            structure: StructureSource::Sampled(StructureSpec::default()),
            mechanism: MechanismSpec::default(),
            noise: NoiseSpec::default(),
            reward: RewardSpec::default(),
            actions: ActionSpec::Continuous,
            policy: PolicySpec::default(),
            observation: ObservationSpec::Identity,
            episodes: EpisodeSpec::default(),
        }
    }
}

/// Where the masks come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StructureSource {
    /// Drawn by the structure sampler (seeded by the config seed).
    Sampled(StructureSpec),
    /// Given explicitly (the `masks.json` schema, validated on load).
    Explicit {
        /// The masks.
        masks: Masks,
    },
    /// Read from a `masks.json` file; a written `config.json` stores the resolved masks
    /// as `explicit`, so a dataset directory never depends on the original file.
    File {
        /// Path of the masks file.
        path: PathBuf,
    },
}

/// Requests to the structure sampler ([`crate::sample_structure`]).
///
/// The sampler guarantees exactly `n_distractors` latents without a path to reward
/// (so |g^min| = d − n_distractors, 1 ≤ |g^min| < d), exactly `n_reward_parents` latents with
/// g→r edges, exactly `n_r_to_g` reward→latent edges, `n_policy_edges` policy edges and
/// `n_unrendered` latents with `g_to_o = 0`; densities are per-entry edge probabilities of the
/// remaining allowed entries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StructureSpec {
    /// Number of latents d (2..=10000).
    pub d: usize,
    /// Number of action dimensions m (1..=1000; discrete actions need m = 1).
    pub m: usize,
    /// Every latent has its own autoregressive edge g_{i,t-1} → g_{i,t}.
    pub self_loops: bool,
    /// Probability of each additional allowed off-diagonal g→g edge, in [0, 1].
    pub density_gg: f64,
    /// Probability of each a→g edge, in [0, 1].
    pub density_ag: f64,
    /// Probability of each a→r edge, in [0, 1].
    pub density_ar: f64,
    /// Exact number of latents with a g→r edge (1 ≤ n ≤ d − n_distractors).
    pub n_reward_parents: usize,
    /// Exact number of distractor latents (no path to reward; 1 ≤ n ≤ d − 1).
    pub n_distractors: usize,
    /// Exact number of r→g edges (0 ≤ n ≤ d).
    pub n_r_to_g: usize,
    /// Exact number of behavior-policy edges g_{j,t} → a_{k,t} (0 ≤ n ≤ m·d); > 0 needs the
    /// `linear_feedback` policy.
    pub n_policy_edges: usize,
    /// Exact number of latents not rendered in the observation (`g_to_o = 0`; 0 ≤ n < d).
    pub n_unrendered: usize,
}

impl Default for StructureSpec {
    fn default() -> Self {
        StructureSpec {
            d: 10,
            m: 2,
            self_loops: true,
            density_gg: 0.15,
            density_ag: 0.2,
            density_ar: 0.5,
            n_reward_parents: 2,
            n_distractors: 3,
            n_r_to_g: 0,
            n_policy_edges: 0,
            n_unrendered: 0,
        }
    }
}

/// Transition mechanism family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MechanismKind {
    /// g_t = W g_{t-1} + B a_{t-1} + w_rg r_{t-1} + ε.
    Linear,
    /// g_{i,t} = Σ_j W_ij f_ij(g_{j,t-1}) + B a_{t-1} + w_rg r_{t-1} + ε, f_ij per edge.
    NonlinearAdditive,
}

/// A per-edge function of the nonlinear additive mechanism. All are 1-Lipschitz with f(0) = 0,
/// which is what makes the stability check on |W| sufficient.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeFn {
    /// x.
    Linear,
    /// tanh x.
    Tanh,
    /// sin x.
    Sin,
    /// x²/(1+|x|): even (zero linear projection on a symmetric parent), ≈ x² near 0, grows
    /// like |x| so the dynamics stay stable (erratum E6's "g_i = g_j² + ε" made stable).
    Even,
}

impl EdgeFn {
    /// Evaluates the function.
    #[inline]
    pub fn eval(self, x: f64) -> f64 {
        match self {
            EdgeFn::Linear => x,
            EdgeFn::Tanh => x.tanh(),
            EdgeFn::Sin => x.sin(),
            EdgeFn::Even => x * x / (1.0 + x.abs()),
        }
    }
}

/// Mechanism parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MechanismSpec {
    /// Linear or nonlinear additive.
    pub kind: MechanismKind,
    /// Weight magnitudes are uniform in `[lo, hi]` (0 < lo ≤ hi ≤ 10), signs random, for the
    /// g→g, a→g and r→g blocks.
    pub weight_range: [f64; 2],
    /// `Some(ρ)`: the g→g block (|W| for nonlinear) is rescaled to spectral radius ρ ∈ (0, 1);
    /// `None`: kept as drawn (must still be stable).
    pub spectral_radius: Option<f64>,
    /// Functions drawn uniformly per edge (nonlinear only; non-empty).
    pub functions: Vec<EdgeFn>,
    /// Self-loops g_i → g_i stay linear in the nonlinear mechanism (so an autonomous latent
    /// stays symmetric and an `even` edge out of it has zero linear projection).
    pub linear_self_loops: bool,
}

impl Default for MechanismSpec {
    fn default() -> Self {
        MechanismSpec {
            kind: MechanismKind::Linear,
            weight_range: [0.5, 1.0],
            spectral_radius: Some(0.8),
            functions: vec![EdgeFn::Tanh, EdgeFn::Sin, EdgeFn::Even],
            linear_self_loops: true,
        }
    }
}

/// Additive noise: family and standard deviations (see `NoiseFamily`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseSpec {
    /// Family of the latent and reward noise.
    pub family: NoiseFamily,
    /// Standard deviation of each latent's noise (> 0).
    pub latent_scale: f64,
    /// Standard deviation of the reward noise (≥ 0).
    pub reward_scale: f64,
}

impl Default for NoiseSpec {
    fn default() -> Self {
        NoiseSpec {
            family: NoiseFamily::Gaussian,
            latent_scale: 1.0,
            reward_scale: 0.5,
        }
    }
}

/// Reward family (the reward of the transition t-1 → t, on the c_gr / c_ar supports).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardFamily {
    /// r_t = Σ w_i g_{i,t-1} + Σ w_k a_{k,t-1} + ε.
    Linear,
    /// LQR-style: r_t = −(Σ q_i g_{i,t-1}² + Σ ρ_k a_{k,t-1}²) + ε with q, ρ > 0.
    Quadratic,
    /// r_t = Σ w_i f_i(g_{i,t-1}) + Σ w_k a_{k,t-1} + ε, f_i drawn from `functions`.
    Nonlinear,
}

/// Reward parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardSpec {
    /// Linear, quadratic or nonlinear.
    pub family: RewardFamily,
    /// Magnitudes uniform in `[lo, hi]` (0 < lo ≤ hi ≤ 10); linear/nonlinear weights get a random
    /// sign, quadratic costs are positive.
    pub weight_range: [f64; 2],
    /// Functions drawn per reward parent for the nonlinear family (non-empty).
    pub functions: Vec<EdgeFn>,
}

impl Default for RewardSpec {
    fn default() -> Self {
        RewardSpec {
            family: RewardFamily::Linear,
            weight_range: [0.5, 1.0],
            functions: vec![EdgeFn::Tanh, EdgeFn::Sin, EdgeFn::Even],
        }
    }
}

/// Action space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionSpec {
    /// a_t ∈ R^m.
    Continuous,
    /// a_t ∈ {0, …, levels−1} (needs m = 1); effects are per-level tables with level 0 = 0.
    Discrete {
        /// Number of levels K (2..=64).
        levels: usize,
    },
}

/// Distribution of exogenous random actions (continuous; discrete actions are uniform).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionDistribution {
    /// N(0, scale²) per dimension.
    Gaussian,
    /// U(−√3·scale, √3·scale) per dimension (standard deviation `scale`).
    Uniform,
}

/// Behavior policy that produced the data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PolicySpec {
    /// Actions independent of everything (no policy edges).
    Exogenous {
        /// Gaussian or uniform.
        distribution: ActionDistribution,
        /// Standard deviation (> 0).
        scale: f64,
    },
    /// a_t = G g_t + noise with G nonzero exactly on the `policy` mask; for discrete actions
    /// a_t = argmax_l (logit_l + Gumbel·noise_scale), logit_l = Σ_j G_lj g_j (logit_0 = 0).
    LinearFeedback {
        /// Gain magnitudes uniform in `[lo, hi]`, random signs (0 < lo ≤ hi ≤ 10).
        gain_range: [f64; 2],
        /// Standard deviation of the Gaussian action noise (≥ 0).
        noise_scale: f64,
    },
    /// The LQR-optimal policy a_t = −K g_t of the linear-quadratic model, plus Gaussian noise.
    /// Needs linear mechanism, quadratic reward, continuous actions and a_to_r = 1 everywhere.
    Lqr {
        /// Standard deviation of the Gaussian action noise (≥ 0).
        noise_scale: f64,
    },
    /// D4RL-style mixture: fractions of random, medium and expert episodes (sum to 1).
    /// Random = exogenous Gaussian (`random_scale`), expert = LQR + noise, medium =
    /// `medium_gain`·(−K) g_t + noise. Same requirements as `lqr`.
    Mixture {
        /// Fraction of random episodes.
        random: f64,
        /// Fraction of medium episodes.
        medium: f64,
        /// Fraction of expert episodes.
        expert: f64,
        /// Standard deviation of random actions (> 0).
        random_scale: f64,
        /// Noise of medium and expert actions (≥ 0).
        noise_scale: f64,
        /// Multiplier of the LQR gain in medium episodes, in [0, 1].
        medium_gain: f64,
    },
}

impl Default for PolicySpec {
    fn default() -> Self {
        PolicySpec::Exogenous {
            distribution: ActionDistribution::Gaussian,
            scale: 1.0,
        }
    }
}

/// Observation model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ObservationSpec {
    /// o_t = the rendered latents (c_go = 1) of g_t; nothing extra is written.
    Identity,
    /// One `patch_dim`-dim token per rendered latent: token_i = φ_i(g_{i,t}) + noise with a fixed
    /// random embedding φ_i(x)_k = v_ik·tanh(u_ik·x + b_ik); then `distractor_patches` pure-noise
    /// tokens (docs/EXPERIMENTS.md).
    Patches {
        /// Token dimension p (1..=1024).
        patch_dim: usize,
        /// Standard deviation of the Gaussian token noise (≥ 0).
        noise_scale: f64,
        /// Number of extra pure-noise tokens (0..=1024).
        distractor_patches: usize,
    },
    /// o_t = M g_t^{rendered} + noise with a fixed Gaussian matrix M (`dim` × #rendered, entries
    /// N(0, 1/#rendered)).
    LinearMixing {
        /// Observation dimension (1..=100000).
        dim: usize,
        /// Standard deviation of the Gaussian observation noise (≥ 0).
        noise_scale: f64,
    },
}

/// Initial-state distribution of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialState {
    /// g_0 ~ N(0, I), r_0 := 0.
    StandardNormal,
    /// (g_0, r_0) drawn from the Gaussian with the stationary covariance of the augmented
    /// linear system (exact for linear-Gaussian models; needs [`crate::Weights::augmented_system`]).
    Stationary,
}

/// Episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EpisodeSpec {
    /// Number of episodes N (1..=2^31).
    pub n_episodes: usize,
    /// Rows per episode T (2..=10^8); an episode holds T − 1 transitions.
    pub horizon: usize,
    /// Initial-state distribution.
    pub initial: InitialState,
    /// Steps simulated and discarded before row 0 (0..=10^6); with burn-in, r_0 is the reward of
    /// the last discarded transition instead of 0.
    pub burn_in: usize,
    /// Discount γ ∈ (0, 1] of the returns-to-go and of the LQR objective.
    pub discount: f64,
}

impl Default for EpisodeSpec {
    fn default() -> Self {
        EpisodeSpec {
            n_episodes: 200,
            horizon: 101,
            initial: InitialState::StandardNormal,
            burn_in: 0,
            discount: 0.99,
        }
    }
}

fn check_range(field: &str, r: [f64; 2]) -> Result<()> {
    let [lo, hi] = r;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= 10.0) {
        return Err(SynthError::config(
            field,
            format!("[{lo}, {hi}]"),
            "[lo, hi] with 0 < lo <= hi <= 10",
        ));
    }
    Ok(())
}

fn check_unit(field: &str, x: f64) -> Result<()> {
    if !(0.0..=1.0).contains(&x) {
        return Err(SynthError::config(field, x, "a number in [0, 1]"));
    }
    Ok(())
}

fn check_scale(field: &str, x: f64, positive: bool) -> Result<()> {
    let ok = x.is_finite() && if positive { x > 0.0 } else { x >= 0.0 } && x <= 1e6;
    if !ok {
        let allowed = if positive {
            "a finite number in (0, 1e6]"
        } else {
            "a finite number in [0, 1e6]"
        };
        return Err(SynthError::config(field, x, allowed));
    }
    Ok(())
}

fn check_count(field: &str, x: usize, lo: usize, hi: usize) -> Result<()> {
    if x < lo || x > hi {
        return Err(SynthError::config(
            field,
            x,
            format!("an integer in [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

impl StructureSpec {
    /// Checks every field and that the requests can be met together.
    ///
    /// # Errors
    /// [`SynthError::InvalidConfig`] for a field out of range, [`SynthError::ImpossibleStructure`]
    /// when the counts contradict each other (e.g. more reward parents than non-distractors).
    pub fn validate(&self) -> Result<()> {
        check_count("structure.d", self.d, 2, 10_000)?;
        check_count("structure.m", self.m, 1, 1000)?;
        check_unit("structure.density_gg", self.density_gg)?;
        check_unit("structure.density_ag", self.density_ag)?;
        check_unit("structure.density_ar", self.density_ar)?;
        let d = self.d;
        if self.n_distractors == 0 || self.n_distractors >= d {
            return Err(SynthError::ImpossibleStructure(format!(
                "n_distractors = {} with d = {d}: need 1 <= n_distractors <= d - 1 so that \
                 1 <= |g^min| < d",
                self.n_distractors
            )));
        }
        let minimal = d - self.n_distractors;
        if self.n_reward_parents == 0 || self.n_reward_parents > minimal {
            return Err(SynthError::ImpossibleStructure(format!(
                "n_reward_parents = {} with d - n_distractors = {minimal}: reward parents are in \
                 g^min, so need 1 <= n_reward_parents <= {minimal}",
                self.n_reward_parents
            )));
        }
        if self.n_r_to_g > d {
            return Err(SynthError::ImpossibleStructure(format!(
                "n_r_to_g = {} > d = {d}: at most one r→g edge per latent",
                self.n_r_to_g
            )));
        }
        if self.n_policy_edges > self.m * d {
            return Err(SynthError::ImpossibleStructure(format!(
                "n_policy_edges = {} > m·d = {}",
                self.n_policy_edges,
                self.m * d
            )));
        }
        if self.n_unrendered >= d {
            return Err(SynthError::ImpossibleStructure(format!(
                "n_unrendered = {} with d = {d}: at least one latent must be rendered",
                self.n_unrendered
            )));
        }
        Ok(())
    }
}

impl GeneratorConfig {
    /// Validates every field once (ranges and cross-field consistency that needs no masks);
    /// the stability and LQR checks run when the generator is built
    /// ([`crate::Generator::new`]).
    ///
    /// # Errors
    /// [`SynthError::InvalidConfig`] naming the dotted field, the value and the allowed range;
    /// [`SynthError::ImpossibleStructure`] for contradictory sampler requests.
    pub fn validate(&self) -> Result<()> {
        match &self.structure {
            StructureSource::Sampled(s) => s.validate()?,
            StructureSource::Explicit { masks } => {
                if masks.m() == 0 {
                    return Err(SynthError::config(
                        "structure.masks.a_to_r",
                        "0 entries",
                        "m >= 1 action dimensions",
                    ));
                }
            }
            StructureSource::File { .. } => {}
        }
        let mech = &self.mechanism;
        check_range("mechanism.weight_range", mech.weight_range)?;
        if let Some(rho) = mech.spectral_radius
            && !(rho > 0.0 && rho < 1.0)
        {
            return Err(SynthError::config(
                "mechanism.spectral_radius",
                rho,
                "a number in (0, 1), or null to keep the drawn weights",
            ));
        }
        if mech.kind == MechanismKind::NonlinearAdditive && mech.functions.is_empty() {
            return Err(SynthError::config(
                "mechanism.functions",
                "[]",
                "a non-empty list of linear / tanh / sin / even",
            ));
        }
        self.noise.family.validate("noise.family")?;
        check_scale("noise.latent_scale", self.noise.latent_scale, true)?;
        check_scale("noise.reward_scale", self.noise.reward_scale, false)?;
        check_range("reward.weight_range", self.reward.weight_range)?;
        if self.reward.family == RewardFamily::Nonlinear && self.reward.functions.is_empty() {
            return Err(SynthError::config(
                "reward.functions",
                "[]",
                "a non-empty list of linear / tanh / sin / even",
            ));
        }
        if let ActionSpec::Discrete { levels } = self.actions {
            check_count("actions.discrete.levels", levels, 2, 64)?;
        }
        match &self.policy {
            PolicySpec::Exogenous { scale, .. } => check_scale("policy.scale", *scale, true)?,
            PolicySpec::LinearFeedback {
                gain_range,
                noise_scale,
            } => {
                check_range("policy.gain_range", *gain_range)?;
                check_scale("policy.noise_scale", *noise_scale, false)?;
            }
            PolicySpec::Lqr { noise_scale } => {
                check_scale("policy.noise_scale", *noise_scale, false)?
            }
            PolicySpec::Mixture {
                random,
                medium,
                expert,
                random_scale,
                noise_scale,
                medium_gain,
            } => {
                check_unit("policy.random", *random)?;
                check_unit("policy.medium", *medium)?;
                check_unit("policy.expert", *expert)?;
                let sum = random + medium + expert;
                if (sum - 1.0).abs() > 1e-9 {
                    return Err(SynthError::config(
                        "policy.random + policy.medium + policy.expert",
                        sum,
                        "fractions that sum to 1",
                    ));
                }
                check_scale("policy.random_scale", *random_scale, true)?;
                check_scale("policy.noise_scale", *noise_scale, false)?;
                check_unit("policy.medium_gain", *medium_gain)?;
            }
        }
        match &self.observation {
            ObservationSpec::Identity => {}
            ObservationSpec::Patches {
                patch_dim,
                noise_scale,
                distractor_patches,
            } => {
                check_count("observation.patch_dim", *patch_dim, 1, 1024)?;
                check_scale("observation.noise_scale", *noise_scale, false)?;
                check_count(
                    "observation.distractor_patches",
                    *distractor_patches,
                    0,
                    1024,
                )?;
            }
            ObservationSpec::LinearMixing { dim, noise_scale } => {
                check_count("observation.dim", *dim, 1, 100_000)?;
                check_scale("observation.noise_scale", *noise_scale, false)?;
            }
        }
        let ep = &self.episodes;
        check_count("episodes.n_episodes", ep.n_episodes, 1, 1 << 31)?;
        check_count("episodes.horizon", ep.horizon, 2, 100_000_000)?;
        check_count("episodes.burn_in", ep.burn_in, 0, 1_000_000)?;
        if !(ep.discount > 0.0 && ep.discount <= 1.0) {
            return Err(SynthError::config(
                "episodes.discount",
                ep.discount,
                "a number in (0, 1]",
            ));
        }
        let rows = ep.n_episodes as u128 * ep.horizon as u128;
        if rows > u32::MAX as u128 * 16 {
            return Err(SynthError::config(
                "episodes.n_episodes × episodes.horizon",
                rows,
                "at most 2^36 rows",
            ));
        }
        Ok(())
    }

    /// (d, m) the config describes, when it fixes them without reading a file: the sampler's
    /// request or the explicit masks (`None` for a masks-file source).
    pub fn dims(&self) -> Option<(usize, usize)> {
        match &self.structure {
            StructureSource::Sampled(s) => Some((s.d, s.m)),
            StructureSource::Explicit { masks } => Some((masks.d(), masks.m())),
            StructureSource::File { .. } => None,
        }
    }

    /// Floating-point work of the dense linear algebra [`crate::Generator::new`] does before
    /// the first row, an upper bound (the setup cost model of `adacred generate`):
    ///
    /// * the spectral radius of the transition matrix, for the rescale to
    ///   `mechanism.spectral_radius` and for the stability check. Above
    ///   [`crate::linalg::DENSE_SCHUR_MAX`] it is computed per strongly connected component
    ///   ([`crate::linalg::component_spectral_radius`]) with an eigenvalues-only Hessenberg QR
    ///   of ≈ 10·c³ flops on a component of c latents (Golub & Van Loan §7.5); the largest
    ///   component is not known before the masks are drawn, so c = d + 1 is counted. Up to
    ///   that size the real Schur form with vectors, ≈ 25·d³. One such computation for the
    ///   rescale, none more for the check when it checks W itself (exogenous or discrete
    ///   actions, no r→g edges; it reuses the rescale's radius), one per policy gain otherwise;
    /// * the LQR Riccati iteration when the model is linear-quadratic with continuous actions
    ///   (it is solved then, whatever the policy), counted as ten Schur forms, and the
    ///   stationary initial state (Lyapunov equation and a symmetric square root), counted as
    ///   two.
    ///
    /// `None` for a masks-file source (d unknown until the file is read). The rows themselves
    /// cost O(rows · edges).
    ///
    /// ```
    /// use adacred_synthetic::{GeneratorConfig, StructureSource, StructureSpec};
    /// let mut cfg = GeneratorConfig::default();
    /// cfg.structure = StructureSource::Sampled(StructureSpec { d: 1000, ..Default::default() });
    /// // one eigenvalues-only QR of the 1001 × 1001 matrix: ≈ 1e10 flops
    /// assert!((cfg.dense_flops().unwrap() / 1e10 - 1.003).abs() < 0.01);
    /// ```
    pub fn dense_flops(&self) -> Option<f64> {
        let (d, _) = self.dims()?;
        let n = d as f64 + 1.0;
        let radius = if d > crate::linalg::DENSE_SCHUR_MAX {
            10.0 * n * n * n
        } else {
            25.0 * n * n * n
        };
        let schur = 25.0 * n * n * n;
        let feedback = match &self.structure {
            StructureSource::Sampled(s) => s.n_r_to_g > 0,
            StructureSource::Explicit { masks } => masks.has_reward_feedback(),
            StructureSource::File { .. } => true,
        };
        let rescale = self.mechanism.spectral_radius.is_some();
        // the policy gains the stability check looks at, and how many of them are zero
        let (gains, zero) = match (&self.actions, &self.policy) {
            (ActionSpec::Discrete { .. }, _) => (1.0, 1.0),
            (_, PolicySpec::Exogenous { .. }) => (1.0, 1.0),
            (_, PolicySpec::Mixture { .. }) => (3.0, 1.0),
            _ => (1.0, 0.0),
        };
        let checks = if rescale && !feedback {
            gains - zero
        } else {
            gains
        };
        let lqr = self.mechanism.kind == MechanismKind::Linear
            && self.reward.family == RewardFamily::Quadratic
            && matches!(self.actions, ActionSpec::Continuous);
        let mut flops = (f64::from(u8::from(rescale)) + checks) * radius;
        if lqr {
            flops += 10.0 * schur;
        }
        if self.episodes.initial == InitialState::Stationary {
            flops += 2.0 * schur;
        }
        Some(flops)
    }

    /// Total rows N·T.
    pub fn n_rows(&self) -> usize {
        self.episodes.n_episodes * self.episodes.horizon
    }

    /// Parses and validates JSON text (unknown fields are rejected).
    ///
    /// # Errors
    /// [`SynthError::InvalidConfig`] with serde's message (field `config.json`), or any
    /// [`GeneratorConfig::validate`] error.
    pub fn from_json(s: &str) -> Result<Self> {
        let cfg: GeneratorConfig = serde_json::from_str(s)
            .map_err(|e| SynthError::config("config.json", e, "the GeneratorConfig schema"))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and validates a config file: TOML when the name ends in `.toml`, JSON otherwise
    /// (a UTF-8 byte-order mark is accepted). Unknown keys are refused.
    ///
    /// # Errors
    /// [`SynthError::Io`]; [`SynthError::Format`] with the file and the line / column in the
    /// file itself for syntax, schema and unknown-key errors; [`SynthError::InFile`] wrapping
    /// the [`GeneratorConfig::validate`] error.
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let raw = std::fs::read_to_string(path).map_err(|e| SynthError::io(path, e))?;
        let cfg: GeneratorConfig = if path.extension().is_some_and(|e| e == "toml") {
            crate::io::parse_toml(path, &raw)?
        } else {
            crate::io::parse_json(path, &raw)?
        };
        cfg.validate().map_err(|e| SynthError::InFile {
            file: path.to_path_buf(),
            error: Box::new(e),
        })?;
        Ok(cfg)
    }

    /// Pretty JSON (what `adacred generate --print-default-config` prints).
    pub fn to_json_pretty(&self) -> String {
        serde_json::to_string_pretty(self).expect("config serializes")
    }
}
