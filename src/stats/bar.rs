//! Bennett acceptance ratio (BAR) estimate of `Delta F` (units of kT).
//!
//! Given forward work values `w_F` (n_F of them) and reverse work values `w_R` (n_R),
//! with `M = ln(n_F / n_R)` and the Fermi function `f(x) = 1/(1 + e^x)`, `Delta F` solves
//! Bennett's self-consistent equation
//!
//! `sum_{i in F} f(M + w_F,i - Delta F) = sum_{j in R} f(-M + w_R,j + Delta F)`.
//!
//! In log form `g(Delta F) = LSE_i ln f(M + w_F,i - Delta F) - LSE_j ln f(-M + w_R,j +
//! Delta F) = 0` with `ln f(x) = -softplus(x)` computed stably; `g` is strictly increasing,
//! so bisection on a bracket (grown from the two Jarzynski estimates) converges for any
//! data. The asymptotic variance is that of Shirts, Bair, Hooker and Pande,
//! Phys. Rev. Lett. 91, 140601 (2003), Eq. (10):
//!
//! `Var(Delta F) = [ sum_{k=1}^{N} 1/(2 + 2 cosh(M + W_k - Delta F)) ]^{-1} - (1/n_F + 1/n_R)`,
//!
//! where `W_k` runs over the forward works and the negated reverse works `-w_R`.

use super::exp_average::log_sum_exp;
use super::summary::Estimate;
use super::tolerances::BAR_ROOT_TOLERANCE;

/// `ln(1 + e^x)` without overflow.
fn softplus(x: f64) -> f64 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// BAR result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bar {
    /// `Delta F` in kT.
    pub delta_f: f64,
    /// Asymptotic standard error (Shirts et al. 2003); 0 if the formula goes negative.
    pub std_error: f64,
    /// Overlap count `4 sum_k f(x_k) f(-x_k)` (each term is at most 1/4): the number of
    /// samples that actually inform the estimate.
    pub overlap: f64,
    /// Bisection steps.
    pub iterations: usize,
}

impl Bar {
    /// `Delta F` for the gate with `n_eff` = the overlap count.
    pub fn estimate(&self) -> Estimate {
        Estimate::new(self.delta_f, self.std_error, self.overlap)
    }
}

fn residual(w_f: &[f64], w_r: &[f64], m: f64, df: f64, buf: &mut Vec<f64>) -> f64 {
    buf.clear();
    buf.extend(w_f.iter().map(|w| -softplus(m + w - df)));
    let lf = log_sum_exp(buf);
    buf.clear();
    buf.extend(w_r.iter().map(|w| -softplus(-m + w + df)));
    lf - log_sum_exp(buf)
}

/// BAR estimate of `Delta F` from forward and reverse work (kT units).
///
/// # Panics
/// If either work sample is empty or contains a non-finite value.
pub fn bar(w_forward: &[f64], w_reverse: &[f64]) -> Bar {
    assert!(
        !w_forward.is_empty() && !w_reverse.is_empty(),
        "need work in both directions"
    );
    assert!(
        w_forward.iter().chain(w_reverse).all(|w| w.is_finite()),
        "work values must be finite"
    );
    let (nf, nr) = (w_forward.len() as f64, w_reverse.len() as f64);
    let m = (nf / nr).ln();
    let neg = |w: &[f64]| w.iter().map(|v| -v).collect::<Vec<f64>>();
    let jarzynski_f = -(log_sum_exp(&neg(w_forward)) - nf.ln());
    let jarzynski_r = log_sum_exp(&neg(w_reverse)) - nr.ln();
    let mut buf = Vec::with_capacity(w_forward.len().max(w_reverse.len()));
    let mut lo = jarzynski_f.min(jarzynski_r) - 1.0;
    let mut hi = jarzynski_f.max(jarzynski_r) + 1.0;
    let mut width = hi - lo;
    while residual(w_forward, w_reverse, m, lo, &mut buf) > 0.0 {
        lo -= width;
        width *= 2.0;
    }
    while residual(w_forward, w_reverse, m, hi, &mut buf) < 0.0 {
        hi += width;
        width *= 2.0;
    }
    let mut iterations = 0;
    while hi - lo > BAR_ROOT_TOLERANCE * (1.0 + lo.abs().max(hi.abs())) {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if residual(w_forward, w_reverse, m, mid, &mut buf) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        iterations += 1;
    }
    let delta_f = 0.5 * (lo + hi);
    // f(x) f(-x) = 1/(2 + 2 cosh x) = exp(-softplus(x) - softplus(-x)).
    let ff: f64 = w_forward
        .iter()
        .map(|w| m + w - delta_f)
        .chain(w_reverse.iter().map(|w| m - w - delta_f))
        .map(|x| (-softplus(x) - softplus(-x)).exp())
        .sum();
    let var = 1.0 / ff - (1.0 / nf + 1.0 / nr);
    Bar {
        delta_f,
        std_error: var.max(0.0).sqrt(),
        overlap: 4.0 * ff,
        iterations,
    }
}
