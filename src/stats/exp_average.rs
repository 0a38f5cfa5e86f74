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

use std::fmt;

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use super::summary::Estimate;
use super::tolerances::{FINITE_VARIANCE_TAIL_INDEX, HILL_MIN_TAIL};

/// Message of an exponential average whose weights have no finite second moment.
pub const NO_ERROR_BAR: &str = "no error bar: second moment of the weights appears infinite";

/// What to do about it.
pub const REMEDY: &str = "remedy: importance sampling from a tilted initial ensemble, \
reweighted (sample X from q ~ p e^{-lambda X} or a broadened p, pass log(p/q) to ExpAverage::reweighted)";

/// Hill estimate of the tail index of positive weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TailIndex {
    /// `alpha_tail = 1 / gamma`, `gamma = (1/k) sum_{i<k} (ln w_(i) - ln w_(k))` over the
    /// `k` largest weights (descending order statistics `w_(0) >= w_(1) >= ...`).
    pub alpha: f64,
    /// Asymptotic standard error `alpha / sqrt(k)`.
    pub std_error: f64,
    /// Number of order statistics used, `max(HILL_MIN_TAIL, floor(sqrt(n)))`.
    pub k: usize,
}

impl TailIndex {
    /// True if `alpha > FINITE_VARIANCE_TAIL_INDEX` (NaN, from too few weights, is false).
    pub fn second_moment_finite(&self) -> bool {
        self.alpha > FINITE_VARIANCE_TAIL_INDEX
    }
}

/// Hill estimator (Hill 1975) of the tail index from log-weights `ln w_i`.
///
/// Uses `k = max(HILL_MIN_TAIL, floor(sqrt(n)))` upper order statistics; NaN if
/// `n <= k`, infinite if the top `k + 1` weights are equal.
pub fn hill_tail_index(log_w: &[f64]) -> TailIndex {
    let n = log_w.len();
    let k = HILL_MIN_TAIL.max((n as f64).sqrt() as usize);
    if n <= k {
        return TailIndex {
            alpha: f64::NAN,
            std_error: f64::NAN,
            k,
        };
    }
    let mut sorted = log_w.to_vec();
    sorted.sort_unstable_by(|a, b| b.total_cmp(a));
    let gamma = sorted[..k].iter().map(|l| l - sorted[k]).sum::<f64>() / k as f64;
    let alpha = 1.0 / gamma;
    TailIndex {
        alpha,
        std_error: alpha / (k as f64).sqrt(),
        k,
    }
}

/// `ln sum_i e^{l_i}` (log-sum-exp with the maximum factored out).
pub fn log_sum_exp(l: &[f64]) -> f64 {
    let max = l.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return max;
    }
    max + l.iter().map(|v| (v - max).exp()).sum::<f64>().ln()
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
    /// Plain estimator from samples `X_i` of `p`.
    pub fn from_samples(x: &[f64]) -> Self {
        Self::reweighted(x, &vec![0.0; x.len()])
    }

    /// Self-normalised importance-sampling estimator of `<e^{-X}>_p` from samples `X_i` of
    /// `q` with `log_p_over_q[i] = ln p(Gamma_i)/q(Gamma_i)` (known up to a constant).
    ///
    /// # Panics
    /// If the slices differ in length or have fewer than 2 samples.
    pub fn reweighted(x: &[f64], log_p_over_q: &[f64]) -> Self {
        assert_eq!(x.len(), log_p_over_q.len(), "one log-weight per sample");
        assert!(x.len() >= 2, "need at least 2 samples");
        let n = x.len();
        let nf = n as f64;
        let log_u: Vec<f64> = x.iter().zip(log_p_over_q).map(|(xi, lr)| lr - xi).collect();
        let log_mean = log_sum_exp(&log_u) - log_sum_exp(log_p_over_q);
        // Scaled weights: u_i / max u and r_i / max r; relative moments are scale free.
        let scaled = |l: &[f64]| -> Vec<f64> {
            let m = l.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            l.iter().map(|v| (v - m).exp()).collect()
        };
        let u = scaled(&log_u);
        let r = scaled(log_p_over_q);
        let (ubar, rbar) = (u.iter().sum::<f64>() / nf, r.iter().sum::<f64>() / nf);
        let (mut vu, mut vr, mut cur) = (0.0, 0.0, 0.0);
        for (a, b) in u.iter().zip(&r) {
            let (da, db) = (a / ubar - 1.0, b / rbar - 1.0);
            vu += da * da;
            vr += db * db;
            cur += da * db;
        }
        let (vu, vr, cur) = (vu / (nf - 1.0), vr / (nf - 1.0), cur / (nf - 1.0));
        let kish = |w: &[f64]| {
            let s1: f64 = w.iter().sum();
            s1 * s1 / w.iter().map(|v| v * v).sum::<f64>()
        };
        let tu = hill_tail_index(&log_u);
        let tr = hill_tail_index(log_p_over_q);
        // An all-equal r (plain sampling) has an infinite tail index: take the heavier.
        let tail = if tr.alpha < tu.alpha { tr } else { tu };
        ExpAverage {
            n,
            log_mean,
            free_energy: -log_mean,
            bias: (vu - vr) / (2.0 * nf),
            delta_std_error: ((vu + vr - 2.0 * cur).max(0.0) / nf).sqrt(),
            n_eff: kish(&u).min(kish(&r)),
            tail,
        }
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
