//! Closed forms for the damped oscillator (linear friction, constant stiffness) started from
//! any Gaussian ensemble.
//!
//! The flow is linear, d Gamma/dt = A Gamma with A = [[0, 1/m], [-k, -gamma]], so a Gaussian
//! stays Gaussian:
//!
//! ```text
//! mu(t) = M(t) mu0,   Sigma(t) = M(t) Sigma0 M(t)^T,   M(t) = exp(A t)
//! ```
//!
//! (det M = exp(t tr A) = e^{-gamma t}). With I(Gamma) = (Gamma - mu0)^T P0 (Gamma - mu0) / 2,
//! P0 = Sigma0^{-1} (the information of the start, paper Eq. (14) \[large-deviation\]) and
//! Lambda = -gamma:
//!
//! * dI/dt = (Gamma - mu0)^T P0 A Gamma, so
//!   `<Omega(t)> = tr(P0 A Sigma(t)) + (mu(t) - mu0)^T P0 A mu(t) + gamma` (Eq. (16) \[Omega\]);
//! * `S(t) = int_0^t <Omega> = <I(Gamma(t))> - <I(Gamma(0))> - int Lambda`
//!   `= [tr(P0 Sigma(t)) + (mu(t) - mu0)^T P0 (mu(t) - mu0) - 2] / 2 + gamma t` (Eq. (18) \[entropy\]);
//! * `D_KL(rho_t || rho_0) = [tr(P0 Sigma(t)) + (mu(t)-mu0)^T P0 (mu(t)-mu0) - 2 + ln det Sigma0/det Sigma(t)] / 2`,
//!   equal to S(t) because ln det Sigma0 / det Sigma(t) = 2 gamma t (docs/physics.md Sec. 3 item 3);
//!   [`DampedGaussian::kl_divergence`] evaluates the log-determinants numerically, so
//!   `S = D_KL` is a check, not a tautology;
//! * along the exact flow with Z conserved, e^{-int_0^t Omega} = rho_0(Gamma(t)) / rho_t(Gamma(t)),
//!   hence `<e^{-s int Omega}> = int rho_0^s rho_t^{1-s} dGamma`, a Gaussian integral that is
//!   finite iff `s P0 + (1 - s) P(t)` is positive definite ([`DampedGaussian::log_exp_moment`]).
//!   s = 1 is the IFT (Eq. (15)); s = 2 is the second moment of the IFT weights, infinite from
//!   the time t* on where `2 P0 - P(t)` stops being positive definite
//!   ([`DampedGaussian::infinite_variance_time`]); s = -1 gives <e^{+int Omega}>, whose time
//!   derivative is the printed form of Eq. (19).

use crate::ensemble::toy::GaussianStart;
use crate::toy::DampedOscillator;
use nalgebra::{Matrix2, Vector2};
use std::f64::consts::PI;

/// Relative step of the central difference used for time derivatives of closed forms
/// (truncation ~ h^2 |g'''| / 6, round-off ~ eps |g| / h: ~1e-9 at h = 1e-4 for O(1) g).
pub const CLOSED_FORM_DIFF_STEP: f64 = 1e-4;

/// Time resolution of the scan for t* (the bracket is then bisected to round-off).
pub const T_STAR_SCAN_STEP: f64 = 1e-3;

/// `ln int prod_i N(mu_i, Sigma_i)(Gamma)^{c_i} dGamma` for 2D Gaussians and real powers c_i:
/// with P = sum c_i Sigma_i^{-1}, h = sum c_i Sigma_i^{-1} mu_i, C = sum c_i mu_i^T Sigma_i^{-1} mu_i,
/// the integral is `prod (2 pi)^{-c_i} det(Sigma_i)^{-c_i/2} * 2 pi det(P)^{-1/2} exp((h^T P^{-1} h - C)/2)`.
/// `+inf` if P is not positive definite (the integral diverges).
pub fn log_gaussian_power_integral(terms: &[(f64, Vector2<f64>, Matrix2<f64>)]) -> f64 {
    let mut p = Matrix2::zeros();
    let mut h = Vector2::zeros();
    let mut c = 0.0;
    let mut log_norm = 0.0;
    for (ci, mu, sigma) in terms {
        let prec = sigma.try_inverse().expect("covariance must be invertible");
        p += *ci * prec;
        h += *ci * (prec * mu);
        c += *ci * mu.dot(&(prec * mu));
        log_norm -= ci * ((2.0 * PI).ln() + 0.5 * sigma.determinant().ln());
    }
    if !is_positive_definite(&p) {
        return f64::INFINITY;
    }
    let pinv = p.try_inverse().expect("positive definite");
    log_norm + (2.0 * PI).ln() - 0.5 * p.determinant().ln() + 0.5 * (h.dot(&(pinv * h)) - c)
}

/// Positive definiteness of a symmetric 2x2 matrix (Sylvester's criterion).
pub fn is_positive_definite(m: &Matrix2<f64>) -> bool {
    m[(0, 0)] > 0.0 && m.determinant() > 0.0
}

/// The damped oscillator started from a Gaussian: means and covariances in closed form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampedGaussian {
    /// Generator A = [[0, 1/m], [-k, -gamma]].
    pub generator: Matrix2<f64>,
    /// Friction coefficient gamma (Lambda = -gamma).
    pub gamma: f64,
    /// Mean of the start.
    pub mean0: Vector2<f64>,
    /// Covariance of the start.
    pub cov0: Matrix2<f64>,
}

impl DampedGaussian {
    /// From a damped oscillator and an (independent-components) Gaussian start.
    pub fn new(model: &DampedOscillator, start: &GaussianStart) -> Self {
        DampedGaussian {
            generator: Matrix2::new(0.0, 1.0 / model.mass, -model.well.0, -model.friction.0),
            gamma: model.friction.0,
            mean0: Vector2::new(start.x_mean, start.p_mean),
            cov0: Matrix2::new(start.x_std.powi(2), 0.0, 0.0, start.p_std.powi(2)),
        }
    }

    /// The conjugate dynamics (gamma -> -gamma) from the same start.
    pub fn conjugate(&self) -> Self {
        let mut c = *self;
        c.generator[(1, 1)] = -c.generator[(1, 1)];
        c.gamma = -c.gamma;
        c
    }

    /// M(t) = exp(A t).
    pub fn propagator(&self, t: f64) -> Matrix2<f64> {
        (self.generator * t).exp()
    }

    /// (mu(t), Sigma(t)) for a given propagator M: (M mu0, M Sigma0 M^T).
    pub fn moments_with(&self, m: &Matrix2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        (m * self.mean0, m * self.cov0 * m.transpose())
    }

    /// (mu(t), Sigma(t)) of the exact flow.
    pub fn moments(&self, t: f64) -> (Vector2<f64>, Matrix2<f64>) {
        self.moments_with(&self.propagator(t))
    }

    fn precision0(&self) -> Matrix2<f64> {
        self.cov0
            .try_inverse()
            .expect("start covariance invertible")
    }

    /// `<Omega(t)> = tr(P0 A Sigma) + (mu - mu0)^T P0 A mu + gamma` for the ensemble
    /// propagated by M (Eq. (16) averaged; Omega is evaluated with the continuous-time
    /// rate dI/dt = (Gamma - mu0)^T P0 A Gamma).
    pub fn mean_omega_with(&self, m: &Matrix2<f64>) -> f64 {
        let (mu, sigma) = self.moments_with(m);
        let pa = self.precision0() * self.generator;
        (pa * sigma).trace() + (mu - self.mean0).dot(&(pa * mu)) + self.gamma
    }

    /// `<Omega(t)>` of the exact flow.
    pub fn mean_omega(&self, t: f64) -> f64 {
        self.mean_omega_with(&self.propagator(t))
    }

    /// `S(t) = int_0^t <Omega> = <I(Gamma(t))> - <I(Gamma(0))> + gamma t` (Eq. (18), with
    /// the end-point form of int Omega, docs/physics.md 3.7(a)).
    pub fn entropy(&self, t: f64) -> f64 {
        self.entropy_with(&self.propagator(t), t)
    }

    /// `<int_0^t Omega>` for the ensemble propagated by M (e.g. a leapfrog's matrix), int Omega
    /// from the end points with int Lambda = -gamma t.
    pub fn entropy_with(&self, m: &Matrix2<f64>, t: f64) -> f64 {
        let (mu, sigma) = self.moments_with(m);
        let p0 = self.precision0();
        let d = mu - self.mean0;
        0.5 * ((p0 * sigma).trace() + d.dot(&(p0 * d)) - 2.0) + self.gamma * t
    }

    /// `D_KL(rho_t || rho_0)` for the two Gaussians, log-determinants evaluated numerically.
    pub fn kl_divergence(&self, t: f64) -> f64 {
        let (mu, sigma) = self.moments(t);
        let p0 = self.precision0();
        let d = mu - self.mean0;
        0.5 * ((p0 * sigma).trace() + d.dot(&(p0 * d)) - 2.0 + self.cov0.determinant().ln()
            - sigma.determinant().ln())
    }

    /// `ln <e^{-s int_0^t Omega}> = ln int rho_0^s rho_t^{1-s}` (`+inf` when it diverges).
    /// s = 1 gives 0 (the IFT, Eq. (15)).
    pub fn log_exp_moment(&self, t: f64, s: f64) -> f64 {
        let (mu, sigma) = self.moments(t);
        log_gaussian_power_integral(&[(s, self.mean0, self.cov0), (1.0 - s, mu, sigma)])
    }

    /// Tail index of the IFT weights w = e^{-int_0^t Omega} under rho_0:
    /// `alpha(t) = sup { s >= 1 : s P0 + (1 - s) P(t) positive definite }` (moments
    /// `<w^s>` exist for s < alpha; `+inf` if all do). The second moment is finite iff alpha > 2.
    pub fn tail_index(&self, t: f64) -> f64 {
        let (_, sigma) = self.moments(t);
        let pt = sigma.try_inverse().expect("invertible");
        let d = self.precision0() - pt;
        // det(Pt + s D) = det Pt + s (tr(adj(Pt) D)) + s^2 det D.
        let adj = Matrix2::new(pt[(1, 1)], -pt[(0, 1)], -pt[(1, 0)], pt[(0, 0)]);
        let (a, b, c) = (d.determinant(), (adj * d).trace(), pt.determinant());
        let roots: Vec<f64> = if a.abs() < 1e-300 {
            vec![-c / b]
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc < 0.0 {
                vec![]
            } else {
                let q = -0.5 * (b + b.signum() * disc.sqrt());
                vec![q / a, c / q]
            }
        };
        roots
            .into_iter()
            .filter(|r| r.is_finite() && *r > 1.0)
            .fold(f64::INFINITY, f64::min)
    }

    /// t*: the first time in (0, t_max] at which the second moment `<e^{-2 int Omega}>`
    /// becomes infinite (2 P0 - P(t) stops being positive definite, i.e. alpha(t) = 2), by a
    /// scan with step [`T_STAR_SCAN_STEP`] and bisection. `None` if it stays finite.
    pub fn infinite_variance_time(&self, t_max: f64) -> Option<f64> {
        let finite = |t: f64| self.log_exp_moment(t, 2.0).is_finite();
        let mut t = 0.0;
        while t < t_max {
            let next = (t + T_STAR_SCAN_STEP).min(t_max);
            if !finite(next) {
                let (mut lo, mut hi) = (t, next);
                while hi - lo > 1e-12 {
                    let mid = 0.5 * (lo + hi);
                    if finite(mid) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                return Some(hi);
            }
            t = next;
        }
        None
    }

    /// `<e^{+int_0^t Omega}> = int rho_t^2 / rho_0` (`+inf` when it diverges).
    pub fn plus_exp_average(&self, t: f64) -> f64 {
        self.log_exp_moment(t, -1.0).exp()
    }

    /// The printed form of Eq. (19), `<Omega(t) e^{+int_0^t Omega}> = d/dt <e^{+int Omega}>`,
    /// by a central difference of the closed form (step [`CLOSED_FORM_DIFF_STEP`]).
    pub fn printed_omega(&self, t: f64) -> f64 {
        let h = CLOSED_FORM_DIFF_STEP;
        (self.plus_exp_average(t + h) - self.plus_exp_average(t - h)) / (2.0 * h)
    }

    /// The corrected form of Eq. (19), `<Omega(t) e^{-int_0^t Omega}> = -d/dt <e^{-int Omega}>`,
    /// by the same central difference (zero up to the difference error).
    pub fn corrected_omega(&self, t: f64) -> f64 {
        let h = CLOSED_FORM_DIFF_STEP;
        let g = |t: f64| self.log_exp_moment(t, 1.0).exp();
        -(g(t + h) - g(t - h)) / (2.0 * h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ift_moment_is_one_and_entropy_is_kl() {
        let model = DampedOscillator::damped(1.0, 1.0, 0.5);
        let start = GaussianStart {
            x_mean: 0.3,
            p_mean: -0.2,
            x_std: 2.0,
            p_std: 0.5,
        };
        let g = DampedGaussian::new(&model, &start);
        for t in [0.1, 1.0, 3.7] {
            assert!(g.log_exp_moment(t, 1.0).abs() < 1e-12);
            assert!((g.entropy(t) - g.kl_divergence(t)).abs() < 1e-12);
        }
    }
}
