//! Ratios of means and covariances of paired samples, with delta-method errors.
//!
//! For independent pairs `(A_i, B_i)`, `i = 1..n`:
//!
//! * ratio `R = Abar / Bbar`, with
//!   `Var(R) = (R^2 / n) [ s_A^2/Abar^2 + s_B^2/Bbar^2 - 2 s_AB/(Abar Bbar) ]`
//!   (first-order delta method; the covariance term is what makes it right for
//!   correlated numerator and denominator);
//! * covariance `C = sum (A_i - Abar)(B_i - Bbar) / (n - 1)`, an estimate of
//!   `<A B> - <A><B>`, e.g. of a correlation function `<A(t) B(0)>` of a process with
//!   `<B(0)> = 0` (one pair per independent trajectory). Its standard error is the
//!   standard error of the mean of `z_i = (A_i - Abar)(B_i - Bbar)`, `s_z / sqrt(n)`
//!   (influence function; for a bivariate normal `Var(C) -> (s_A^2 s_B^2 + C^2)/n`).

use super::summary::{mean, Estimate};

fn check_pairs(a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "paired samples must have equal length");
    assert!(a.len() >= 2, "need at least 2 pairs");
}

/// Sample covariance with `n - 1`.
fn cov(a: &[f64], b: &[f64]) -> f64 {
    let (ma, mb) = (mean(a), mean(b));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - ma) * (y - mb))
        .sum::<f64>()
        / (a.len() as f64 - 1.0)
}

/// Ratio of means `Abar / Bbar` with the delta-method error including `Cov(A, B)`;
/// `n_eff = n`.
///
/// # Panics
/// If the slices differ in length or have fewer than 2 pairs.
pub fn ratio_of_means(a: &[f64], b: &[f64]) -> Estimate {
    check_pairs(a, b);
    let n = a.len() as f64;
    let (ma, mb) = (mean(a), mean(b));
    let r = ma / mb;
    let rel = cov(a, a) / (ma * ma) + cov(b, b) / (mb * mb) - 2.0 * cov(a, b) / (ma * mb);
    Estimate::new(r, (r * r * rel.max(0.0) / n).sqrt(), n)
}

/// Covariance `<A B> - <A><B>` with the standard error of the mean of
/// `(A_i - Abar)(B_i - Bbar)`; `n_eff = n`.
///
/// # Panics
/// If the slices differ in length or have fewer than 2 pairs.
pub fn covariance(a: &[f64], b: &[f64]) -> Estimate {
    check_pairs(a, b);
    let n = a.len() as f64;
    let (ma, mb) = (mean(a), mean(b));
    let z: Vec<f64> = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).collect();
    let c = z.iter().sum::<f64>() / (n - 1.0);
    let mz = mean(&z);
    let vz = z.iter().map(|v| (v - mz) * (v - mz)).sum::<f64>() / (n - 1.0);
    Estimate::new(c, (vz / n).sqrt(), n)
}

/// Correlation function `C(t_k) = <A(t_k) B(0)> - <A(t_k)><B(0)>` from one row per
/// trajectory: `a_paths[i][k] = A(t_k)` of trajectory `i`, `b0[i] = B(0)` of it.
/// Each lag is a [`covariance`] estimate (lags are correlated with each other).
///
/// # Panics
/// If rows have unequal length or there are fewer than 2 trajectories.
pub fn correlation_function(a_paths: &[Vec<f64>], b0: &[f64]) -> Vec<Estimate> {
    assert_eq!(a_paths.len(), b0.len(), "one B(0) per trajectory");
    let lags = a_paths.first().map_or(0, Vec::len);
    assert!(
        a_paths.iter().all(|p| p.len() == lags),
        "rows of equal length"
    );
    (0..lags)
        .map(|k| {
            let a: Vec<f64> = a_paths.iter().map(|p| p[k]).collect();
            covariance(&a, b0)
        })
        .collect()
}
