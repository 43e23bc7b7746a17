//! The simulator for rollouts: the generator's dynamics, reward and observation model as an
//! environment, plus the returns of the random and expert (LQR) policies for normalized scores
//! 100·(R − R_random)/(R_expert − R_random) (D4RL convention, Fu et al. 2020).

use rand::rngs::ChaCha8Rng;

use crate::config::{ActionDistribution, GeneratorConfig};
use crate::error::{Result, SynthError};
use crate::generator::{ActionRule, Generator};
use crate::rng::{SIMULATOR_STREAM, stream_rng};
use crate::weights::PolicyParams;

/// An environment with the dynamics of a [`Generator`].
///
/// An episode has the dataset's horizon T: `reset` gives o_0, and T − 1 calls to `step` give
/// (o_t, r_t) for t = 1..T−1; its return is Σ_{t≥1} r_t, as [`crate::EpisodeRef::total_return`].
///
/// ```
/// use adacred_synthetic::{GeneratorConfig, PolicySpec, RewardFamily, Simulator, normalized_score};
/// let mut cfg = GeneratorConfig::default();
/// cfg.reward.family = RewardFamily::Quadratic;
/// cfg.structure = adacred_synthetic::StructureSource::Sampled(adacred_synthetic::StructureSpec {
///     density_ar: 1.0, ..Default::default() });
/// let mut sim = Simulator::new(&cfg).unwrap();
/// let o0 = sim.reset(7);
/// assert_eq!(o0.len(), 10);
/// let (o1, r1) = sim.step(&[0.0, 0.0]).unwrap();
/// assert!(r1.is_finite() && o1.len() == 10);
/// let random = sim.random_return(20, 1).unwrap();
/// let expert = sim.expert_return(20, 1).unwrap();
/// assert!(expert > random); // LQR beats random actions
/// assert!((normalized_score(expert, random, expert).unwrap() - 100.0).abs() < 1e-9);
/// ```
#[derive(Debug)]
pub struct Simulator {
    generator: Generator,
    g: Vec<f64>,
    next: Vec<f64>,
    r: f64,
    t: usize,
    rng: ChaCha8Rng,
}

impl Simulator {
    /// Builds the generator for `config` and wraps it.
    ///
    /// # Errors
    /// As [`Generator::new`].
    pub fn new(config: &GeneratorConfig) -> Result<Self> {
        Ok(Self::from_generator(Generator::new(config)?))
    }

    /// Wraps an existing generator (same masks and weights as its datasets).
    pub fn from_generator(generator: Generator) -> Self {
        let d = generator.d();
        let mut s = Simulator {
            generator,
            g: vec![0.0; d],
            next: vec![0.0; d],
            r: 0.0,
            t: 0,
            rng: stream_rng(0, SIMULATOR_STREAM),
        };
        s.reset(0);
        s
    }

    /// The underlying generator.
    pub fn generator(&self) -> &Generator {
        &self.generator
    }
    /// Rows per episode T (T − 1 steps).
    pub fn horizon(&self) -> usize {
        self.generator.config().episodes.horizon
    }
    /// Current time index.
    pub fn t(&self) -> usize {
        self.t
    }
    /// The current latent state g_t (for oracle / expert policies).
    pub fn latent(&self) -> &[f64] {
        &self.g
    }
    /// The reward of the last transition (r_t).
    pub fn last_reward(&self) -> f64 {
        self.r
    }
    /// Action dimensions m (1 for discrete).
    pub fn action_dim(&self) -> usize {
        self.generator.m()
    }
    /// `Some(K)` for discrete actions.
    pub fn action_levels(&self) -> Option<usize> {
        self.generator.weights().action_levels
    }
    /// Length of an observation vector.
    pub fn observation_dim(&self) -> usize {
        self.generator.weights().observation.dim()
    }

    fn observe(&mut self) -> Vec<f64> {
        let obs = &self.generator.weights().observation;
        let mut o = vec![0.0; obs.dim()];
        obs.render(&self.g, &mut self.rng, &mut o);
        o
    }

    /// Starts an episode: draws g_0 from the configured initial distribution (no burn-in),
    /// r_0 = 0 for the standard-normal start, from the stream of `seed`; returns o_0.
    pub fn reset(&mut self, seed: u64) -> Vec<f64> {
        self.rng = stream_rng(seed, SIMULATOR_STREAM);
        self.r = self.generator.initial_state(&mut self.rng, &mut self.g);
        self.t = 0;
        self.observe()
    }

    /// Applies a_t and returns (o_{t+1}, r_{t+1}).
    ///
    /// # Errors
    /// [`SynthError::InvalidArgument`] if the action has the wrong length, is not finite, or is
    /// not a level code in 0..K for discrete actions.
    pub fn step(&mut self, action: &[f64]) -> Result<(Vec<f64>, f64)> {
        let m = self.action_dim();
        if action.len() != m {
            return Err(SynthError::InvalidArgument {
                name: "action",
                value: format!("{} values", action.len()),
                allowed: format!("{m} values"),
            });
        }
        if let Some(x) = action.iter().find(|x| !x.is_finite()) {
            return Err(SynthError::InvalidArgument {
                name: "action",
                value: x.to_string(),
                allowed: "finite values".into(),
            });
        }
        if let Some(k) = self.action_levels() {
            let x = action[0];
            if !(x >= 0.0 && x < k as f64 && x.fract() == 0.0) {
                return Err(SynthError::InvalidArgument {
                    name: "action",
                    value: x.to_string(),
                    allowed: format!("a level code in 0..{k}"),
                });
            }
        }
        let c = self.generator.compiled();
        self.r = c.transition(&self.g, action, self.r, &mut self.next, &mut self.rng);
        std::mem::swap(&mut self.g, &mut self.next);
        self.t += 1;
        Ok((self.observe(), self.r))
    }

    /// The noise-free LQR action −K g_t at the current state.
    ///
    /// # Errors
    /// [`SynthError::NotApplicable`] unless the model is linear-quadratic with continuous
    /// actions (see [`crate::PolicySpec::Lqr`]).
    pub fn expert_action(&self) -> Result<Vec<f64>> {
        let k = self.generator.weights().lqr_gain().ok_or_else(|| {
            SynthError::NotApplicable(
                "the expert (LQR) policy needs a linear mechanism, quadratic reward, continuous \
                 actions, a→r edges on every action dimension and no r→g edges"
                    .into(),
            )
        })?;
        let g = nalgebra::DVector::from_column_slice(&self.g);
        Ok((-(k * g)).iter().copied().collect())
    }

    /// Mean return of `policy(observation, latent) -> action` over `n_episodes` episodes reset
    /// with seeds `seed, seed+1, …` (common random numbers across policies).
    ///
    /// # Errors
    /// `InvalidArgument` if `n_episodes == 0` or the policy returns an invalid action.
    pub fn evaluate<P>(&mut self, n_episodes: usize, seed: u64, mut policy: P) -> Result<f64>
    where
        P: FnMut(&[f64], &[f64]) -> Vec<f64>,
    {
        if n_episodes == 0 {
            return Err(SynthError::InvalidArgument {
                name: "n_episodes",
                value: "0".into(),
                allowed: ">= 1".into(),
            });
        }
        let mut total = 0.0;
        for i in 0..n_episodes {
            let mut o = self.reset(seed.wrapping_add(i as u64));
            for _ in 1..self.horizon() {
                let a = policy(&o, &self.g);
                let (o2, r) = self.step(&a)?;
                total += r;
                o = o2;
            }
        }
        Ok(total / n_episodes as f64)
    }

    /// Mean return of the random policy (the exogenous distribution of the config; Gaussian
    /// with the mixture's `random_scale` or scale 1 otherwise; uniform levels if discrete),
    /// its actions drawn from a stream separate from the environment's.
    ///
    /// # Errors
    /// As [`Simulator::evaluate`].
    pub fn random_return(&mut self, n_episodes: usize, seed: u64) -> Result<f64> {
        let rule = match &self.generator.weights().policy {
            PolicyParams::Exogenous {
                distribution,
                scale,
            } => ActionRule::Random {
                gaussian: *distribution == ActionDistribution::Gaussian,
                scale: *scale,
            },
            PolicyParams::Mixture { random_scale, .. } => ActionRule::Random {
                gaussian: true,
                scale: *random_scale,
            },
            _ => ActionRule::Random {
                gaussian: true,
                scale: 1.0,
            },
        };
        let generator = self.generator.clone();
        let mut arng = stream_rng(seed, SIMULATOR_STREAM + 1);
        let m = self.action_dim();
        self.evaluate(n_episodes, seed, move |_, g| {
            let mut a = vec![0.0; m];
            generator.compiled().act(&rule, g, &mut arng, &mut a);
            a
        })
    }

    /// Mean return of the noise-free LQR policy a = −K g.
    ///
    /// # Errors
    /// As [`Simulator::expert_action`] and [`Simulator::evaluate`].
    pub fn expert_return(&mut self, n_episodes: usize, seed: u64) -> Result<f64> {
        let k = self.generator.weights().lqr_gain();
        if k.is_none() {
            self.expert_action()?;
        }
        let k = k.expect("checked");
        self.evaluate(n_episodes, seed, move |_, g| {
            let g = nalgebra::DVector::from_column_slice(g);
            (-(&k * g)).iter().copied().collect()
        })
    }
}

/// The D4RL normalized score 100·(R − R_random)/(R_expert − R_random).
///
/// # Errors
/// `InvalidArgument` if R_expert = R_random or any input is not finite.
pub fn normalized_score(r: f64, r_random: f64, r_expert: f64) -> Result<f64> {
    if !(r.is_finite() && r_random.is_finite() && r_expert.is_finite()) || r_expert == r_random {
        return Err(SynthError::InvalidArgument {
            name: "returns",
            value: format!("R = {r}, R_random = {r_random}, R_expert = {r_expert}"),
            allowed: "finite returns with R_expert != R_random".into(),
        });
    }
    Ok(100.0 * (r - r_random) / (r_expert - r_random))
}
