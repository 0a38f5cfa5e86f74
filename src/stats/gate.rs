//! The one decision rule every statistical test of the project uses.
//!
//! A [`Gate`] with false-alarm probability `alpha` turns an [`Estimate`] and a claim into
//! a [`Verdict`]:
//!
//! * two-sided claim `theta = expected`: `z = (estimate - expected) / std_error`,
//!   `Fail` if `|z| > z_{1-alpha/2}`;
//! * one-sided claim `theta >= bound`: `Fail` if `z = (estimate - bound)/std_error <
//!   -z_{1-alpha}`; `theta <= bound`: `Fail` if `z > z_{1-alpha}`;
//! * `Inconclusive` (before any z is computed) if the estimate or its error is not finite
//!   (e.g. the infinite-variance case of an exponential average) or if
//!   `n_eff < MIN_N_EFF` (the normal approximation behind the threshold does not hold).
//!
//! The Student-t variant [`Gate::check_mean_t`] tests the mean of a small Gaussian sample
//! with threshold `t_{1-alpha/2, n-1}`.
//!
//! Quantiles come from `statrs` (`Normal::inverse_cdf`, `StudentsT::inverse_cdf`).

use std::fmt;

use statrs::distribution::{Beta, ContinuousCDF, Normal, StudentsT};

use super::summary::{mean_estimate, Estimate};
use super::tolerances::{MIN_N_EFF, MIN_STUDENT_DOF};

/// Standard normal quantile `z_p = Phi^{-1}(p)`.
pub fn z_quantile(p: f64) -> f64 {
    Normal::new(0.0, 1.0)
        .expect("standard normal")
        .inverse_cdf(p)
}

/// The claim a gate checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Claim {
    /// `theta = value` (two-sided).
    Equal(f64),
    /// `theta >= value` (one-sided).
    AtLeast(f64),
    /// `theta <= value` (one-sided).
    AtMost(f64),
}

impl fmt::Display for Claim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Claim::Equal(v) => write!(f, "= {v:.6}"),
            Claim::AtLeast(v) => write!(f, ">= {v:.6}"),
            Claim::AtMost(v) => write!(f, "<= {v:.6}"),
        }
    }
}

/// Everything a verdict was based on.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// Name of the gate.
    pub gate: String,
    /// The claim checked.
    pub claim: Claim,
    /// False-alarm probability.
    pub alpha: f64,
    /// Test statistic (NaN when inconclusive before computing it).
    pub z: f64,
    /// Rejection threshold on `|z|` (two-sided) or on the signed `z` (one-sided).
    pub threshold: f64,
    /// Estimate, error and effective sample size.
    pub estimate: Estimate,
    /// Why the verdict is what it is.
    pub reason: String,
}

/// Outcome of a gate.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// The data are compatible with the claim at level `alpha`.
    Pass(Report),
    /// The data reject the claim at level `alpha`.
    Fail(Report),
    /// The data cannot decide.
    Inconclusive(Report),
}

impl Verdict {
    /// The report behind the verdict.
    pub fn report(&self) -> &Report {
        match self {
            Verdict::Pass(r) | Verdict::Fail(r) | Verdict::Inconclusive(r) => r,
        }
    }

    /// True for `Pass`.
    pub fn is_pass(&self) -> bool {
        matches!(self, Verdict::Pass(_))
    }

    /// True for `Fail`.
    pub fn is_fail(&self) -> bool {
        matches!(self, Verdict::Fail(_))
    }

    /// True for `Inconclusive`.
    pub fn is_inconclusive(&self) -> bool {
        matches!(self, Verdict::Inconclusive(_))
    }

    /// Panics with the printout unless the verdict is `Pass`: a gate meant to decide must
    /// decide, so `Inconclusive` panics too.
    pub fn assert_pass(&self) {
        assert!(self.is_pass(), "gate did not pass:\n{self}");
    }

    /// Negative control: panics with the printout unless the verdict is `Fail`.
    pub fn assert_fail(&self) {
        assert!(self.is_fail(), "negative control did not fail:\n{self}");
    }
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (tag, r) = match self {
            Verdict::Pass(r) => ("PASS", r),
            Verdict::Fail(r) => ("FAIL", r),
            Verdict::Inconclusive(r) => ("INCONCLUSIVE", r),
        };
        let e = &r.estimate;
        let thr = match r.claim {
            Claim::Equal(_) => format!("|z| > {:.3}", r.threshold),
            Claim::AtLeast(_) => format!("z < -{:.3}", r.threshold),
            Claim::AtMost(_) => format!("z > {:.3}", r.threshold),
        };
        write!(
            f,
            "[{tag}] {}: claim theta {}; estimate {:.6} ± {:.6}; z = {:.3} (fail if {thr}, alpha = {}); n_eff = {:.1}; {}",
            r.gate, r.claim, e.value, e.std_error, r.z, r.alpha, e.n_eff, r.reason
        )?;
        if let Some(note) = &e.note {
            write!(f, "; note: {note}")?;
        }
        Ok(())
    }
}

/// A named decision rule with false-alarm probability `alpha`.
#[derive(Debug, Clone, PartialEq)]
pub struct Gate {
    name: String,
    alpha: f64,
}

impl Gate {
    /// # Panics
    /// If `alpha` is not in `(0, 1)`.
    pub fn new(name: impl Into<String>, alpha: f64) -> Self {
        assert!(alpha > 0.0 && alpha < 1.0, "alpha must be in (0, 1)");
        Self {
            name: name.into(),
            alpha,
        }
    }

    /// False-alarm probability.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Two-sided z-test of `theta = expected`.
    pub fn check_equal(&self, est: &Estimate, expected: f64) -> Verdict {
        self.z_test(est, Claim::Equal(expected))
    }

    /// One-sided z-test of `theta >= bound`.
    pub fn check_at_least(&self, est: &Estimate, bound: f64) -> Verdict {
        self.z_test(est, Claim::AtLeast(bound))
    }

    /// One-sided z-test of `theta <= bound`.
    pub fn check_at_most(&self, est: &Estimate, bound: f64) -> Verdict {
        self.z_test(est, Claim::AtMost(bound))
    }

    /// Student-t test that independent Gaussian samples have mean `expected`:
    /// `t = (xbar - expected) / (s / sqrt(n))`, `Fail` if `|t| > t_{1-alpha/2, n-1}`;
    /// `Inconclusive` if `n - 1 < MIN_STUDENT_DOF`.
    pub fn check_mean_t(&self, samples: &[f64], expected: f64) -> Verdict {
        let claim = Claim::Equal(expected);
        let dof = samples.len() as f64 - 1.0;
        if dof < MIN_STUDENT_DOF {
            let est = Estimate::new(f64::NAN, f64::NAN, samples.len() as f64);
            let reason = format!("{dof} degrees of freedom < MIN_STUDENT_DOF = {MIN_STUDENT_DOF}");
            return Verdict::Inconclusive(self.report(claim, f64::NAN, f64::NAN, est, reason));
        }
        let est = mean_estimate(samples);
        let threshold = StudentsT::new(0.0, 1.0, dof)
            .expect("valid dof")
            .inverse_cdf(1.0 - self.alpha / 2.0);
        let z = (est.value - expected) / est.std_error;
        self.decide(claim, z, threshold, est, &format!("Student t, {dof} dof"))
    }

    fn z_test(&self, est: &Estimate, claim: Claim) -> Verdict {
        let threshold = match claim {
            Claim::Equal(_) => z_quantile(1.0 - self.alpha / 2.0),
            Claim::AtLeast(_) | Claim::AtMost(_) => z_quantile(1.0 - self.alpha),
        };
        let est = est.clone();
        if !(est.value.is_finite() && est.std_error.is_finite() && est.std_error >= 0.0) {
            let reason = "no finite error estimate: the data cannot decide".to_string();
            return Verdict::Inconclusive(self.report(claim, f64::NAN, threshold, est, reason));
        }
        if est.n_eff.is_nan() || est.n_eff < MIN_N_EFF {
            let reason = format!(
                "n_eff = {:.1} < MIN_N_EFF = {MIN_N_EFF}: the normal approximation does not hold",
                est.n_eff
            );
            return Verdict::Inconclusive(self.report(claim, f64::NAN, threshold, est, reason));
        }
        let target = match claim {
            Claim::Equal(v) | Claim::AtLeast(v) | Claim::AtMost(v) => v,
        };
        let diff = est.value - target;
        let z = if diff == 0.0 {
            0.0
        } else {
            diff / est.std_error
        };
        self.decide(claim, z, threshold, est, "normal z-test")
    }

    fn decide(&self, claim: Claim, z: f64, threshold: f64, est: Estimate, test: &str) -> Verdict {
        let rejected = match claim {
            Claim::Equal(_) => z.abs() > threshold,
            Claim::AtLeast(_) => z < -threshold,
            Claim::AtMost(_) => z > threshold,
        };
        if rejected {
            let reason = format!("{test}: the claim is rejected");
            Verdict::Fail(self.report(claim, z, threshold, est, reason))
        } else {
            let reason = format!("{test}: compatible with the claim");
            Verdict::Pass(self.report(claim, z, threshold, est, reason))
        }
    }

    fn report(
        &self,
        claim: Claim,
        z: f64,
        threshold: f64,
        estimate: Estimate,
        reason: String,
    ) -> Report {
        Report {
            gate: self.name.clone(),
            claim,
            alpha: self.alpha,
            z,
            threshold,
            estimate,
            reason,
        }
    }
}

/// Smallest true violation `|theta - expected|` that a two-sided gate detects with
/// probability `power`: `(z_{1-alpha/2} + z_power) * std_error` (neglecting the far tail).
pub fn min_detectable_violation(std_error: f64, alpha: f64, power: f64) -> f64 {
    (z_quantile(1.0 - alpha / 2.0) + z_quantile(power)) * std_error
}

/// Inverse of [`min_detectable_violation`] for a mean of independent samples with
/// per-sample standard deviation `sd`: the smallest `n` with
/// `(z_{1-alpha/2} + z_power) sd / sqrt(n) <= violation`,
/// i.e. `n = ceil( ((z_{1-alpha/2} + z_power) sd / violation)^2 )`.
pub fn samples_needed(sd: f64, violation: f64, alpha: f64, power: f64) -> u64 {
    let k = (z_quantile(1.0 - alpha / 2.0) + z_quantile(power)) * sd / violation;
    (k * k).ceil() as u64
}

/// Clopper-Pearson interval for a binomial probability from `k` successes in `n` trials
/// at confidence `confidence`: `[B^{-1}(a/2; k, n-k+1), B^{-1}(1-a/2; k+1, n-k)]` with
/// `a = 1 - confidence` (0 and 1 at the ends).
///
/// # Panics
/// If `k > n` or `n == 0`.
pub fn clopper_pearson(k: u64, n: u64, confidence: f64) -> (f64, f64) {
    assert!(n > 0 && k <= n, "need 0 <= k <= n, n > 0");
    let a = 1.0 - confidence;
    let (kf, nf) = (k as f64, n as f64);
    let lo = if k == 0 {
        0.0
    } else {
        Beta::new(kf, nf - kf + 1.0)
            .expect("beta")
            .inverse_cdf(a / 2.0)
    };
    let hi = if k == n {
        1.0
    } else {
        Beta::new(kf + 1.0, nf - kf)
            .expect("beta")
            .inverse_cdf(1.0 - a / 2.0)
    };
    (lo, hi)
}
