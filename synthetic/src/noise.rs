//! Noise families with a common scale convention: the noise has mean 0 and standard deviation
//! `scale` in every family, so changing the family changes the shape, not the variance.
//!
//! | family | draw (with s = scale) |
//! |---|---|
//! | `gaussian` | s · N(0, 1) |
//! | `laplace` | Laplace with b = s / √2 (sign · Exp(1) · b) |
//! | `student_t` | s · √((ν−2)/ν) · t_ν, ν > 2 |
//! | `uniform` | U(−√3 s, √3 s) |

use rand::Rng;
use rand::RngExt;
use rand_distr::{Distribution, Exp1, StandardNormal, StudentT};
use serde::{Deserialize, Serialize};

use crate::error::{Result, SynthError};

/// Shape of an additive noise term (all families have variance `scale²`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseFamily {
    /// Normal.
    Gaussian,
    /// Laplace (double exponential), heavier tails than Gaussian.
    Laplace,
    /// Student-t with `dof` > 2 degrees of freedom, rescaled to unit variance.
    #[serde(alias = "student-t")]
    StudentT {
        /// Degrees of freedom ν (> 2, so the variance exists).
        dof: f64,
    },
    /// Uniform, lighter tails than Gaussian.
    Uniform,
}

impl NoiseFamily {
    /// Validates the family's own parameter (`dof` > 2 for Student-t). `field` names it.
    ///
    /// # Errors
    /// [`SynthError::InvalidConfig`] naming `field`.
    pub fn validate(&self, field: &str) -> Result<()> {
        if let NoiseFamily::StudentT { dof } = *self
            && !(dof > 2.0 && dof.is_finite())
        {
            return Err(SynthError::config(
                format!("{field}.student_t.dof"),
                dof,
                "a finite number > 2 (the variance must exist)",
            ));
        }
        Ok(())
    }

    /// A sampler of this family with standard deviation `scale` (must be ≥ 0 and finite).
    pub fn sampler(&self, scale: f64) -> NoiseSampler {
        match *self {
            NoiseFamily::Gaussian => NoiseSampler::Gaussian(scale),
            NoiseFamily::Laplace => NoiseSampler::Laplace(scale / std::f64::consts::SQRT_2),
            NoiseFamily::StudentT { dof } => NoiseSampler::StudentT(
                StudentT::new(dof).expect("dof validated > 2"),
                scale * ((dof - 2.0) / dof).sqrt(),
            ),
            NoiseFamily::Uniform => NoiseSampler::Uniform(scale * 3f64.sqrt()),
        }
    }
}

/// A ready-to-draw noise distribution (see [`NoiseFamily::sampler`]).
#[derive(Debug, Clone, Copy)]
pub enum NoiseSampler {
    /// s · N(0,1).
    Gaussian(f64),
    /// Laplace with scale b.
    Laplace(f64),
    /// c · t_ν.
    StudentT(StudentT<f64>, f64),
    /// U(−h, h).
    Uniform(f64),
}

impl NoiseSampler {
    /// One draw.
    #[inline]
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        match *self {
            NoiseSampler::Gaussian(s) => {
                let z: f64 = StandardNormal.sample(rng);
                s * z
            }
            NoiseSampler::Laplace(b) => {
                let e: f64 = Exp1.sample(rng);
                if rng.random::<bool>() { b * e } else { -b * e }
            }
            NoiseSampler::StudentT(t, c) => c * t.sample(rng),
            NoiseSampler::Uniform(h) => {
                if h == 0.0 {
                    0.0
                } else {
                    rng.random_range(-h..h)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream_rng;

    /// Every family has mean 0 and variance scale². With n = 200k draws the standard error of
    /// the relative variance estimate is sd(x²)/(s²√n) = √(κ−1)/√n: at most 0.005 here (the
    /// Student-t ν = 8 has κ = 4.5, Laplace κ = 6), so the 0.06 bound is ≥ 10 standard
    /// errors; the mean's standard error is s/√n = 0.0022·s, the bound 0.03·s is 13 of them.
    #[test]
    fn families_have_the_stated_variance() {
        let n = 200_000;
        for fam in [
            NoiseFamily::Gaussian,
            NoiseFamily::Laplace,
            NoiseFamily::StudentT { dof: 8.0 },
            NoiseFamily::Uniform,
        ] {
            let s = 2.0;
            let sm = fam.sampler(s);
            let mut rng = stream_rng(3, 0);
            let xs: Vec<f64> = (0..n).map(|_| sm.draw(&mut rng)).collect();
            let mean = xs.iter().sum::<f64>() / n as f64;
            let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
            assert!(mean.abs() < 0.03 * s, "{fam:?} mean {mean}");
            assert!((var / (s * s) - 1.0).abs() < 0.06, "{fam:?} var {var}");
        }
        assert!(
            NoiseFamily::StudentT { dof: 2.0 }
                .validate("noise")
                .is_err()
        );
    }
}
