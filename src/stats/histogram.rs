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
//! line `y = slope a + intercept` through the bin centres then gives slope `= t` and
//! intercept `= b` to be gated. Binning also biases the slope, by about
//! `-t h^2 / (12 Var A)` for Gaussian `A`; choose `h` so that this is far below the error.

use std::collections::BTreeMap;

use super::summary::Estimate;
use super::tolerances::MIN_FIT_POINTS;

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

/// Fit of the FT line through [`ft_log_ratio`] points. `n_eff` is the smaller of the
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
