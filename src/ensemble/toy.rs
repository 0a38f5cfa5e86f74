//! Exact Gaussian starts for the 1D oscillators.

use crate::toy::Phase1;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// A Gaussian distribution of (x, p) with independent components.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianStart {
    /// Mean position.
    #[serde(default)]
    pub x_mean: f64,
    /// Mean momentum.
    #[serde(default)]
    pub p_mean: f64,
    /// Standard deviation of x.
    pub x_std: f64,
    /// Standard deviation of p.
    pub p_std: f64,
}

impl GaussianStart {
    /// The canonical distribution exp(-beta (p^2/2m + k x^2/2)) / Z:
    /// x_std = 1/sqrt(beta k), p_std = sqrt(m/beta).
    pub fn canonical(beta: f64, mass: f64, k: f64) -> Self {
        GaussianStart {
            x_mean: 0.0,
            p_mean: 0.0,
            x_std: (1.0 / (beta * k)).sqrt(),
            p_std: (mass / beta).sqrt(),
        }
    }

    /// One draw.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Phase1 {
        let x = Normal::new(self.x_mean, self.x_std).expect("validated: x_std > 0");
        let p = Normal::new(self.p_mean, self.p_std).expect("validated: p_std > 0");
        Phase1 {
            x: x.sample(rng),
            p: p.sample(rng),
        }
    }

    /// -ln rho(x, p) up to the constant: the I(Gamma) of this start,
    /// (x - x_mean)^2 / 2 x_std^2 + (p - p_mean)^2 / 2 p_std^2.
    pub fn information(&self, s: &Phase1) -> f64 {
        let dx = (s.x - self.x_mean) / self.x_std;
        let dp = (s.p - self.p_mean) / self.p_std;
        0.5 * (dx * dx + dp * dp)
    }
}
