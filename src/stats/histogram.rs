//! Histogram-ratio test of a fluctuation theorem.
//!
//! For a time average `A` of the dissipation over a time `t` the (transient / Crooks)
//! fluctuation theorem reads `ln P_f(A) / P_r(-A) = t A + b`, where `P_r` is the
//! distribution of the same observable in the conjugate (time-reversed) process and
//! `b = ln Z_t/Z_0` (0 when the partition function is conserved). The test bins the
//! forward samples `A` and the negated reverse samples `-A_r` on one grid
//! `[k h, (k+1) h)`, and for every bin where both counts reach `min_count`
//!
//! `y_k = ln( (n_f,k + 1/2) / N_f ) - ln( (n_r,k + 1/2) / N_r )`,
//! `sigma_k^2 = 1/n_f,k + 1/n_r,k`
//!
//! (Poisson counts; the `+ 1/2` removes the `-1/(2n)` bias of `ln n`; bins are treated as
//! independent, neglecting the `O(1/N)` multinomial covariances). A weighted least-squares
//! line `y = slope a + intercept` through the bin centres ([`ft_fit`]) gives slope `= t`
//! and intercept `= b`. That fit is biased where counts are small: keeping only bins with
//! both counts `>= min_count` selects upward fluctuations at the edges of the overlap, and
//! the calibration test shows it (false-alarm rate 0.5 instead of 0.05 with 5000 samples
//! per side). The gate therefore uses [`ft_binomial_fit`]: given the bin total
//! `N_k = n_f,k + n_r,k`, the FT makes `n_f,k ~ Binomial(N_k, pi_k)` with
//! `logit pi_k = ln(N_f/N_r) + slope a_k + intercept` exactly, and selecting bins on `N_k`
//! alone does not bias this conditional likelihood. Binning biases either slope by about
//! `-t h^2 / (12 Var A)` for Gaussian `A`; choose `h` so that this is far below the error.

use std::collections::BTreeMap;

use super::summary::Estimate;
use super::tolerances::{FIT_NEWTON_TOLERANCE, MIN_FIT_POINTS};

/// Log ratio in one common bin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BinRatio {
    /// Bin centre `(k + 1/2) h`.
    pub centre: f64,
    /// `ln P_f(A) / P_r(-A)` estimated from the counts.
    pub log_ratio: f64,
    /// `sqrt(1/n_f + 1/n_r)`.
    pub std_error: f64,
    /// Forward count in the bin.
    pub n_forward: u64,
    /// Reverse count in the bin (of `-A_r`).
    pub n_reverse: u64,
}

/// Counts `(n_f, n_r)` of `A_f` and `-A_r` per bin index `floor(a / h)`.
fn bin_counts(forward: &[f64], reverse: &[f64], bin_width: f64) -> BTreeMap<i64, (u64, u64)> {
    assert!(bin_width > 0.0, "bin width must be positive");
    assert!(
        !forward.is_empty() && !reverse.is_empty(),
        "need samples in both directions"
    );
    let mut bins: BTreeMap<i64, (u64, u64)> = BTreeMap::new();
    for a in forward {
        bins.entry((a / bin_width).floor() as i64).or_default().0 += 1;
    }
    for a in reverse {
        bins.entry((-a / bin_width).floor() as i64).or_default().1 += 1;
    }
    bins
}

/// Log ratio `ln P_f(A)/P_r(-A)` per common bin of width `bin_width` with both counts
/// `>= min_count` (use [`crate::stats::tolerances::FT_MIN_BIN_COUNT`]); `reverse` holds
/// samples of the reverse process as measured (they are negated here).
///
/// # Panics
/// If `bin_width <= 0` or either sample is empty.
pub fn ft_log_ratio(
    forward: &[f64],
    reverse: &[f64],
    bin_width: f64,
    min_count: u64,
) -> Vec<BinRatio> {
    let bins = bin_counts(forward, reverse, bin_width);
    let (nf, nr) = (forward.len() as f64, reverse.len() as f64);
    bins.into_iter()
        .filter(|(_, (f, r))| *f >= min_count && *r >= min_count)
        .map(|(k, (f, r))| BinRatio {
            centre: (k as f64 + 0.5) * bin_width,
            log_ratio: ((f as f64 + 0.5) / nf).ln() - ((r as f64 + 0.5) / nr).ln(),
            std_error: (1.0 / f as f64 + 1.0 / r as f64).sqrt(),
            n_forward: f,
            n_reverse: r,
        })
        .collect()
}

/// Weighted least-squares straight line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    /// Slope.
    pub slope: f64,
    /// Intercept.
    pub intercept: f64,
    /// Standard error of the slope, `sqrt(S / Delta)`.
    pub slope_std_error: f64,
    /// Standard error of the intercept, `sqrt(Sxx / Delta)`.
    pub intercept_std_error: f64,
    /// Covariance of slope and intercept, `-Sx / Delta`.
    pub covariance: f64,
    /// `chi^2 = sum ((y - slope x - intercept)/sigma)^2`.
    pub chi2: f64,
    /// Degrees of freedom, `points - 2`.
    pub dof: usize,
    /// Effective sample size assigned to both parameters (see [`ft_fit`]; number of points
    /// for a plain [`weighted_line_fit`]).
    pub n_eff: f64,
}

impl LineFit {
    /// Slope for the gate (infinite error if fewer than `MIN_FIT_POINTS` points).
    pub fn slope_estimate(&self) -> Estimate {
        Estimate::new(self.slope, self.slope_std_error, self.n_eff)
    }

    /// Intercept for the gate.
    pub fn intercept_estimate(&self) -> Estimate {
        Estimate::new(self.intercept, self.intercept_std_error, self.n_eff)
    }
}

/// Weighted least squares `y = slope x + intercept` with known errors `sigma_i`
/// (weights `1/sigma_i^2`): with `S = sum w`, `Sx = sum w x`, `Sy = sum w y`,
/// `Sxx = sum w x^2`, `Sxy = sum w x y`, `Delta = S Sxx - Sx^2`:
/// `slope = (S Sxy - Sx Sy)/Delta`, `intercept = (Sxx Sy - Sx Sxy)/Delta`,
/// `Var(slope) = S/Delta`, `Var(intercept) = Sxx/Delta` (errors not rescaled by chi^2;
/// check `chi2 / dof` instead). With fewer than `MIN_FIT_POINTS` points every error is
/// infinite.
///
/// # Panics
/// If the slices differ in length.
pub fn weighted_line_fit(x: &[f64], y: &[f64], sigma: &[f64]) -> LineFit {
    assert!(
        x.len() == y.len() && y.len() == sigma.len(),
        "equal lengths"
    );
    let (mut s, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for ((xi, yi), si) in x.iter().zip(y).zip(sigma) {
        let w = 1.0 / (si * si);
        s += w;
        sx += w * xi;
        sy += w * yi;
        sxx += w * xi * xi;
        sxy += w * xi * yi;
    }
    let delta = s * sxx - sx * sx;
    let slope = (s * sxy - sx * sy) / delta;
    let intercept = (sxx * sy - sx * sxy) / delta;
    let chi2 = x
        .iter()
        .zip(y)
        .zip(sigma)
        .map(|((xi, yi), si)| ((yi - slope * xi - intercept) / si).powi(2))
        .sum();
    let enough = x.len() >= MIN_FIT_POINTS;
    let err = |v: f64| if enough { v.sqrt() } else { f64::INFINITY };
    LineFit {
        slope,
        intercept,
        slope_std_error: err(s / delta),
        intercept_std_error: err(sxx / delta),
        covariance: -sx / delta,
        chi2,
        dof: x.len().saturating_sub(2),
        n_eff: x.len() as f64,
    }
}

/// Fit of the FT line through [`ft_log_ratio`] points (for display and large counts; the
/// gate should use [`ft_binomial_fit`]). `n_eff` is the smaller of the
/// forward and reverse counts in the used bins: the normal approximation behind the fit
/// rests on the counts, not on the number of bins.
pub fn ft_fit(points: &[BinRatio]) -> LineFit {
    let x: Vec<f64> = points.iter().map(|p| p.centre).collect();
    let y: Vec<f64> = points.iter().map(|p| p.log_ratio).collect();
    let s: Vec<f64> = points.iter().map(|p| p.std_error).collect();
    let nf: u64 = points.iter().map(|p| p.n_forward).sum();
    let nr: u64 = points.iter().map(|p| p.n_reverse).sum();
    LineFit {
        n_eff: nf.min(nr) as f64,
        ..weighted_line_fit(&x, &y, &s)
    }
}

/// Maximum-likelihood FT line from binned counts, conditional on bin totals.
///
/// For every bin with `N_k = n_f,k + n_r,k >= min_total`: `n_f,k ~ Binomial(N_k, pi_k)`,
/// `logit pi_k = M + slope a_k + intercept`, `M = ln(N_f / N_r)`. Newton-Raphson on the
/// log-likelihood (score `sum (n_f - N pi)(1, a)`, information
/// `sum N pi (1 - pi) (1, a)(1, a)^T`); standard errors from the inverse information;
/// `chi2` is the deviance `2 sum [n_f ln(n_f / N pi) + n_r ln(n_r / N (1 - pi))]` with
/// `points - 2` dof; `n_eff` is the smaller of the forward and reverse counts in the used
/// bins. Fewer than `MIN_FIT_POINTS` bins give infinite errors.
///
/// # Panics
/// If `bin_width <= 0` or either sample is empty.
pub fn ft_binomial_fit(
    forward: &[f64],
    reverse: &[f64],
    bin_width: f64,
    min_total: u64,
) -> LineFit {
    let bins: Vec<(f64, f64, f64)> = bin_counts(forward, reverse, bin_width)
        .into_iter()
        .filter(|(_, (f, r))| f + r >= min_total)
        .map(|(k, (f, r))| ((k as f64 + 0.5) * bin_width, f as f64, r as f64))
        .collect();
    let m = (forward.len() as f64 / reverse.len() as f64).ln();
    let logistic =
        |a: f64, slope: f64, intercept: f64| 1.0 / (1.0 + (-(m + slope * a + intercept)).exp());
    let (mut slope, mut intercept) = (0.0, 0.0);
    let mut info = [0.0; 3];
    for _ in 0..100 {
        let (mut g0, mut g1) = (0.0, 0.0);
        info = [0.0; 3];
        for &(a, f, r) in &bins {
            let pi = logistic(a, slope, intercept);
            let resid = f - (f + r) * pi;
            let w = (f + r) * pi * (1.0 - pi);
            g0 += resid;
            g1 += resid * a;
            info[0] += w;
            info[1] += w * a;
            info[2] += w * a * a;
        }
        let det = info[0] * info[2] - info[1] * info[1];
        let d_int = (info[2] * g0 - info[1] * g1) / det;
        let d_slope = (info[0] * g1 - info[1] * g0) / det;
        slope += d_slope;
        intercept += d_int;
        let step = d_slope.abs() + d_int.abs();
        if step.is_nan() || step <= FIT_NEWTON_TOLERANCE * (1.0 + slope.abs() + intercept.abs()) {
            break;
        }
    }
    let det = info[0] * info[2] - info[1] * info[1];
    let xlogy = |x: f64, y: f64| if x > 0.0 { x * (x / y).ln() } else { 0.0 };
    let chi2 = bins
        .iter()
        .map(|&(a, f, r)| {
            let pi = logistic(a, slope, intercept);
            2.0 * (xlogy(f, (f + r) * pi) + xlogy(r, (f + r) * (1.0 - pi)))
        })
        .sum();
    let enough = bins.len() >= MIN_FIT_POINTS;
    let err = |v: f64| if enough { v.sqrt() } else { f64::INFINITY };
    let nf: f64 = bins.iter().map(|b| b.1).sum();
    let nr: f64 = bins.iter().map(|b| b.2).sum();
    LineFit {
        slope,
        intercept,
        slope_std_error: err(info[0] / det),
        intercept_std_error: err(info[2] / det),
        covariance: -info[1] / det,
        chi2,
        dof: bins.len().saturating_sub(2),
        n_eff: nf.min(nr),
    }
}
