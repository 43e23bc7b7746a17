//! The bridge from generated weights to the population oracle of `adacred-causal`.

use adacred_causal::{LinearGaussianSem, LinearGaussianSemData};

use crate::config::{MechanismKind, RewardFamily};
use crate::error::{Result, SynthError};
use crate::weights::{PolicyParams, Weights};

impl Weights {
    /// The linear-Gaussian SEM of these weights, for the population oracle (docs/THEORY.md, Theorem 2):
    /// linear mechanism, linear reward, continuous exogenous actions with covariance scale²·I.
    ///
    /// The oracle's partial correlations depend only on second moments, so any noise family
    /// with the same scale gives the same population answers.
    ///
    /// # Errors
    /// [`SynthError::NotApplicable`] for nonlinear mechanisms or rewards, discrete actions or a
    /// behavior policy other than exogenous; the SEM's own validation errors otherwise.
    pub fn to_sem(&self) -> Result<LinearGaussianSem> {
        if self.mechanism != MechanismKind::Linear || self.reward != RewardFamily::Linear {
            return Err(SynthError::NotApplicable(
                "the population oracle needs a linear mechanism and a linear reward".into(),
            ));
        }
        if self.action_levels.is_some() {
            return Err(SynthError::NotApplicable(
                "the population oracle needs continuous actions".into(),
            ));
        }
        let scale = match &self.policy {
            PolicyParams::Exogenous { scale, .. } => *scale,
            _ => {
                return Err(SynthError::NotApplicable(
                    "the population oracle needs exogenous actions (the behavior policy reads latents)".into(),
                ));
            }
        };
        let m = self.m;
        let action_cov = (0..m)
            .map(|k| {
                (0..m)
                    .map(|l| if k == l { scale * scale } else { 0.0 })
                    .collect()
            })
            .collect();
        let sem = LinearGaussianSem::new(LinearGaussianSemData {
            g_to_g: self.g_to_g.clone(),
            a_to_g: self.a_to_g.clone(),
            r_to_g: self.r_to_g.clone(),
            g_to_r: self.g_to_r.clone(),
            a_to_r: self.a_to_r.clone(),
            noise_g: vec![self.latent_noise_scale.powi(2); self.d],
            noise_r: self.reward_noise_scale.powi(2),
            action_cov: if m == 0 { None } else { Some(action_cov) },
        })?;
        Ok(sem)
    }
}
