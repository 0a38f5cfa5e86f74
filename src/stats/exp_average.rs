//! Exponential averages `<e^{-X}>` and the "free energy" `-ln <e^{-X}>`.
//!
//! With weights `w_i = e^{-X_i}` (plain sampling) or `u_i = r_i e^{-X_i}`, `r_i = p/q`
//! (sampling from a tilted ensemble `q`, self-normalised), the estimator is
//!
//! `theta_hat = sum u_i / sum r_i`,  `F_hat = -ln theta_hat`,
//!
//! computed by log-sum-exp so that no weight over- or underflows. Plain sampling is the
//! case `r_i = 1`. The delta method gives, to leading order in `1/n`,
//!
//! `Var(F_hat) = (1/n) [ Var(u)/ubar^2 + Var(r)/rbar^2 - 2 Cov(u, r)/(ubar rbar) ]`,
//! `Bias(F_hat) = E[F_hat] + ln theta = (1/2n) [ Var(u)/ubar^2 - Var(r)/rbar^2 ]`,
//!
//! i.e. for plain sampling `Var(w)/(n wbar^2)` and `Var(w)/(2 n wbar^2)`: `-ln` of a mean
//! is biased high, the mean itself is typically (in the median) low. The Kish effective
//! sample size is `n_eff = (sum u)^2 / sum u^2` (for reweighting the smaller of the Kish
//! sizes of `u` and of `r`).
//!
//! These formulas need a finite second moment of the weights. When `Var X` is a few
//! units the weights have a tail the sample does not resolve; the Hill estimate of the
//! tail index then drops to 2 or below and the result carries no error bar (see
//! [`NO_ERROR_BAR`] and [`REMEDY`]).
//!
//! There is one implementation, the streaming [`ExpAccumulator`]; the slice constructors
//! [`ExpAverage::from_samples`] and [`ExpAverage::reweighted`] push every sample into one
//! and finish it. Its state is the count, the running maxima `m_u = max ln u_i`,
//! `m_r = max ln r_i`, the shifted sums (`u'_i = e^{ln u_i - m_u}`, `r'_i = e^{ln r_i - m_r}`)
//!
//! `s_u = sum u'`, `s_uu = sum u'^2`, `s_r = sum r'`, `s_rr = sum r'^2`, `s_ur = sum u' r'`,
//!
//! and the top lists of `ln u` and `ln r` for the Hill index ([`super::tail`]). Then
//!
//! `ln theta_hat = (m_u + ln s_u) - (m_r + ln s_r)`,
//! `Var(u)/ubar^2 = (n s_uu / s_u^2 - 1) n/(n - 1)`, `Var(r)/rbar^2 = (n s_rr / s_r^2 - 1) n/(n - 1)`,
//! `Cov(u, r)/(ubar rbar) = (n s_ur / (s_u s_r) - 1) n/(n - 1)`,
//! `n_eff = min(s_u^2 / s_uu, s_r^2 / s_rr)`,
//!
//! which are the sample (`n - 1`) relative variances and covariance of the module formulas
//! rewritten in sums (the shifts cancel in every ratio). For plain sampling `r' = 1`
//! exactly, so the `r` terms vanish exactly. The one-pass form loses relative accuracy of
//! about `eps (1 + v)/v` in a relative variance `v`, negligible unless `v` is below
//! `~1e-8` (weights equal to 4 digits), where the error bar is far below anything a gate
//! resolves.

use std::fmt;

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use serde::{Deserialize, Serialize};

use super::float_serde;
use super::summary::Estimate;
use super::tail::TopK;
pub use super::tail::{hill_tail_index, TailIndex};

/// Message of an exponential average whose weights have no finite second moment.
pub const NO_ERROR_BAR: &str = "no error bar: second moment of the weights appears infinite";

/// What to do about it.
pub const REMEDY: &str = "remedy: importance sampling from a tilted initial ensemble, \
reweighted (sample X from q ~ p e^{-lambda X} or a broadened p, pass log(p/q) to ExpAverage::reweighted)";

/// `ln sum_i e^{l_i}` (log-sum-exp with the maximum factored out).
pub fn log_sum_exp(l: &[f64]) -> f64 {
    let max = l.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return max;
    }
    max + l.iter().map(|v| (v - max).exp()).sum::<f64>().ln()
}

/// Mergeable streaming state of [`ExpAverage`] (module doc for the formulas).
///
/// Created with the planned total number of samples `n_total`, which fixes the Hill
/// `k_plan = max(HILL_MIN_TAIL, floor(sqrt(n_total)))` and so the size `k_plan + 1` of the
/// two top lists; a stream that ends short of the plan uses `k` of its actual count (never
/// larger). Push: move the running maximum up if needed, rescaling the sums by
/// `e^{m_old - m_new}` (their squares and products by the product of the factors), then add
/// the new terms. Merge: rescale both sides to the larger maxima and add; merge the top
/// lists (exact). Merging is associative up to rounding (relative `~ n eps` for sums of `n`
/// positive terms in another order) and bitwise commutative; every result is a
/// deterministic function of the pushed and merged sequence. A weight `e^{-inf} = 0` is
/// counted and adds nothing. Serializes losslessly (non-finite values as strings in JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExpAccumulator {
    planned: u64,
    #[serde(with = "float_serde")]
    shift_u: f64,
    #[serde(with = "float_serde")]
    shift_r: f64,
    #[serde(with = "float_serde")]
    s_u: f64,
    #[serde(with = "float_serde")]
    s_uu: f64,
    #[serde(with = "float_serde")]
    s_r: f64,
    #[serde(with = "float_serde")]
    s_rr: f64,
    #[serde(with = "float_serde")]
    s_ur: f64,
    top_u: TopK,
    top_r: TopK,
}

/// `e^{from - to}` for `from <= to`, the factor that moves a sum from shift `from` to
/// shift `to`; 1 if they are equal (including both `-inf`, an empty or all-zero side).
fn rescale(from: f64, to: f64) -> f64 {
    if from == to {
        1.0
    } else {
        (from - to).exp()
    }
}

impl ExpAccumulator {
    /// Empty accumulator for up to `n_total` samples.
    pub fn new(n_total: u64) -> Self {
        Self {
            planned: n_total,
            shift_u: f64::NEG_INFINITY,
            shift_r: f64::NEG_INFINITY,
            s_u: 0.0,
            s_uu: 0.0,
            s_r: 0.0,
            s_rr: 0.0,
            s_ur: 0.0,
            top_u: TopK::for_hill(n_total),
            top_r: TopK::for_hill(n_total),
        }
    }

    /// Add a sample `X` of `p` (plain sampling): `push_reweighted(x, 0)`.
    ///
    /// # Panics
    /// If more than the planned number of samples are pushed.
    pub fn push(&mut self, x: f64) {
        self.push_reweighted(x, 0.0);
    }

    /// Add a sample `X` of `q` with `log_p_over_q = ln p/q` at it: `ln u = ln r - X`,
    /// `ln r = log_p_over_q`.
    ///
    /// # Panics
    /// If more than the planned number of samples are pushed.
    pub fn push_reweighted(&mut self, x: f64, log_p_over_q: f64) {
        assert!(
            self.count() < self.planned,
            "more samples than the planned {}",
            self.planned
        );
        let (log_u, log_r) = (log_p_over_q - x, log_p_over_q);
        let new_u = if log_u > self.shift_u {
            log_u
        } else {
            self.shift_u
        };
        let new_r = if log_r > self.shift_r {
            log_r
        } else {
            self.shift_r
        };
        let (au, ar) = (rescale(self.shift_u, new_u), rescale(self.shift_r, new_r));
        let (eu, er) = (rescale(log_u, new_u), rescale(log_r, new_r));
        self.s_u = self.s_u * au + eu;
        self.s_uu = self.s_uu * (au * au) + eu * eu;
        self.s_r = self.s_r * ar + er;
        self.s_rr = self.s_rr * (ar * ar) + er * er;
        self.s_ur = self.s_ur * (au * ar) + eu * er;
        (self.shift_u, self.shift_r) = (new_u, new_r);
        self.top_u.push(log_u);
        self.top_r.push(log_r);
    }

    /// Combine with the accumulator of other samples of the same plan.
    ///
    /// # Panics
    /// If the planned counts differ or the merged count exceeds them.
    pub fn merge(&self, other: &ExpAccumulator) -> ExpAccumulator {
        assert_eq!(
            self.planned, other.planned,
            "accumulators of different plans"
        );
        assert!(
            self.count() + other.count() <= self.planned,
            "more samples than the planned {}",
            self.planned
        );
        let shift_u = self.shift_u.max(other.shift_u);
        let shift_r = self.shift_r.max(other.shift_r);
        let (au, bu) = (
            rescale(self.shift_u, shift_u),
            rescale(other.shift_u, shift_u),
        );
        let (ar, br) = (
            rescale(self.shift_r, shift_r),
            rescale(other.shift_r, shift_r),
        );
        ExpAccumulator {
            planned: self.planned,
            shift_u,
            shift_r,
            s_u: self.s_u * au + other.s_u * bu,
            s_uu: self.s_uu * (au * au) + other.s_uu * (bu * bu),
            s_r: self.s_r * ar + other.s_r * br,
            s_rr: self.s_rr * (ar * ar) + other.s_rr * (br * br),
            s_ur: self.s_ur * (au * ar) + other.s_ur * (bu * br),
            top_u: self.top_u.merge(&other.top_u),
            top_r: self.top_r.merge(&other.top_r),
        }
    }

    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.top_u.count()
    }

    /// Planned total number of samples.
    pub fn planned(&self) -> u64 {
        self.planned
    }

    /// The estimate (module doc): `ln theta_hat = (m_u + ln s_u) - (m_r + ln s_r)`,
    /// `bias = (v_u - v_r)/(2n)`, `delta_std_error = sqrt(max(v_u + v_r - 2 c_ur, 0)/n)`
    /// with `v_u = (n s_uu/s_u^2 - 1) n/(n-1)`, `v_r = (n s_rr/s_r^2 - 1) n/(n-1)`,
    /// `c_ur = (n s_ur/(s_u s_r) - 1) n/(n-1)`; `n_eff = min(s_u^2/s_uu, s_r^2/s_rr)`; tail:
    /// the Hill index (with `k` of the actual count) of `u` or of `r`, whichever is smaller.
    ///
    /// # Panics
    /// If fewer than 2 samples were pushed.
    pub fn finish(&self) -> ExpAverage {
        let n = self.count();
        assert!(n >= 2, "need at least 2 samples");
        let nf = n as f64;
        let rel_cov =
            |s_ab: f64, s_a: f64, s_b: f64| (nf * s_ab / (s_a * s_b) - 1.0) * nf / (nf - 1.0);
        let vu = rel_cov(self.s_uu, self.s_u, self.s_u);
        let vr = rel_cov(self.s_rr, self.s_r, self.s_r);
        let cur = rel_cov(self.s_ur, self.s_u, self.s_r);
        let log_mean = (self.shift_u + self.s_u.ln()) - (self.shift_r + self.s_r.ln());
        let tu = self.top_u.hill();
        let tr = self.top_r.hill();
        // An all-equal r (plain sampling) has an infinite tail index: take the heavier.
        let tail = if tr.alpha < tu.alpha { tr } else { tu };
        ExpAverage {
            n: n as usize,
            log_mean,
            free_energy: -log_mean,
            bias: (vu - vr) / (2.0 * nf),
            delta_std_error: ((vu + vr - 2.0 * cur).max(0.0) / nf).sqrt(),
            n_eff: (self.s_u * self.s_u / self.s_uu).min(self.s_r * self.s_r / self.s_rr),
            tail,
        }
    }
}

/// Estimate of `<e^{-X}>` and `-ln <e^{-X}>` with its diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpAverage {
    /// Number of samples.
    pub n: usize,
    /// `ln theta_hat`.
    pub log_mean: f64,
    /// `F_hat = -ln theta_hat`.
    pub free_energy: f64,
    /// Leading-order bias of `F_hat` (see module doc); `F_hat - bias` is bias-corrected.
    pub bias: f64,
    /// Delta-method standard error of `F_hat`, valid only if the second moment is finite.
    pub delta_std_error: f64,
    /// Kish effective sample size.
    pub n_eff: f64,
    /// Tail index of the weights (for reweighting, the heavier of `u` and `r`).
    pub tail: TailIndex,
}

impl ExpAverage {
    /// Plain estimator from samples `X_i` of `p`: [`ExpAccumulator`] with every
    /// `X_i` pushed, finished.
    ///
    /// # Panics
    /// If there are fewer than 2 samples.
    pub fn from_samples(x: &[f64]) -> Self {
        let mut acc = ExpAccumulator::new(x.len() as u64);
        x.iter().for_each(|&xi| acc.push(xi));
        acc.finish()
    }

    /// Self-normalised importance-sampling estimator of `<e^{-X}>_p` from samples `X_i` of
    /// `q` with `log_p_over_q[i] = ln p(Gamma_i)/q(Gamma_i)` (known up to a constant):
    /// [`ExpAccumulator`] with every pair pushed, finished.
    ///
    /// # Panics
    /// If the slices differ in length or have fewer than 2 samples.
    pub fn reweighted(x: &[f64], log_p_over_q: &[f64]) -> Self {
        assert_eq!(x.len(), log_p_over_q.len(), "one log-weight per sample");
        let mut acc = ExpAccumulator::new(x.len() as u64);
        x.iter()
            .zip(log_p_over_q)
            .for_each(|(&xi, &lr)| acc.push_reweighted(xi, lr));
        acc.finish()
    }

    /// `theta_hat = e^{log_mean}` (may underflow; prefer `log_mean`).
    pub fn value(&self) -> f64 {
        self.log_mean.exp()
    }

    /// Whether the weights plausibly have a finite second moment.
    pub fn second_moment_finite(&self) -> bool {
        self.tail.second_moment_finite()
    }

    /// Delta-method standard error of `F_hat`, or `None` if the second moment of the
    /// weights appears infinite.
    pub fn std_error(&self) -> Option<f64> {
        self.second_moment_finite().then_some(self.delta_std_error)
    }

    /// `F_hat` for the gate: standard error infinite (so the gate is `Inconclusive`) and a
    /// note with [`NO_ERROR_BAR`] and [`REMEDY`] when the second moment appears infinite.
    pub fn free_energy_estimate(&self) -> Estimate {
        match self.std_error() {
            Some(se) => Estimate::new(self.free_energy, se, self.n_eff),
            None => Estimate::new(self.free_energy, f64::INFINITY, self.n_eff).with_note(format!(
                "{NO_ERROR_BAR} (Hill tail index {:.2}); {REMEDY}",
                self.tail.alpha
            )),
        }
    }
}

impl fmt::Display for ExpAverage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "-ln<e^-X> = {:.6} (bias {:+.2e}); n = {}, n_eff = {:.1}, tail index {:.2} ± {:.2} (k = {}); ",
            self.free_energy, self.bias, self.n, self.n_eff, self.tail.alpha, self.tail.std_error, self.tail.k
        )?;
        match self.std_error() {
            Some(se) => write!(f, "std error {se:.6}"),
            None => write!(f, "{NO_ERROR_BAR}; {REMEDY}"),
        }
    }
}

/// Bootstrap of `F_hat = -ln mean(e^{-X})`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bootstrap {
    /// Standard deviation of the resampled `F_hat` (with `B - 1`).
    pub std_error: f64,
    /// Lower percentile bound, the `(1 - confidence)/2` quantile of the resamples.
    pub lower: f64,
    /// Upper percentile bound, the `(1 + confidence)/2` quantile.
    pub upper: f64,
}

/// Nonparametric bootstrap of `-ln mean(e^{-X_i})`: `n_resamples` resamples of size `n`
/// with replacement drawn by `Pcg64::seed_from_u64(seed)`; standard error = sd of the
/// replicates, percentile interval at `confidence`. Deterministic for a given seed. Like
/// the delta method it cannot see tail mass the sample never reached.
///
/// # Panics
/// If `x` is empty, `n_resamples < 2` or `confidence` is not in `(0, 1)`.
pub fn bootstrap_free_energy(
    x: &[f64],
    n_resamples: usize,
    confidence: f64,
    seed: u64,
) -> Bootstrap {
    assert!(
        !x.is_empty() && n_resamples >= 2,
        "need samples and >= 2 resamples"
    );
    assert!(confidence > 0.0 && confidence < 1.0, "confidence in (0, 1)");
    let mut rng = Pcg64::seed_from_u64(seed);
    let n = x.len();
    let mut l = vec![0.0; n];
    let mut reps: Vec<f64> = (0..n_resamples)
        .map(|_| {
            l.iter_mut().for_each(|v| *v = -x[rng.random_range(0..n)]);
            -(log_sum_exp(&l) - (n as f64).ln())
        })
        .collect();
    reps.sort_unstable_by(f64::total_cmp);
    let b = n_resamples as f64;
    let m = reps.iter().sum::<f64>() / b;
    let sd = (reps.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (b - 1.0)).sqrt();
    let q = |p: f64| reps[((p * b).floor() as usize).min(n_resamples - 1)];
    Bootstrap {
        std_error: sd,
        lower: q((1.0 - confidence) / 2.0),
        upper: q((1.0 + confidence) / 2.0),
    }
}
