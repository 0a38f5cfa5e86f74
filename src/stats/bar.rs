//! Bennett acceptance ratio (BAR) estimate of `Delta F` (units of kT).
//!
//! Given forward work values `w_F` (n_F of them) and reverse work values `w_R` (n_R),
//! with `M = ln(n_F / n_R)` and the Fermi function `f(x) = 1/(1 + e^x)`, `Delta F` solves
//! Bennett's self-consistent equation
//!
//! `sum_{i in F} f(M + w_F,i - Delta F) = sum_{j in R} f(-M + w_R,j + Delta F)`.
//!
//! In log form `g(Delta F) = LSE_i ln f(M + w_F,i - Delta F) - LSE_j ln f(-M + w_R,j +
//! Delta F) = 0` with `ln f(x) = -softplus(x)` computed stably; `g` is strictly increasing
//! from `-inf` to `+inf`, so bisection on a bracket (grown from the two Jarzynski
//! estimates) converges for any data. Both loops are capped
//! ([`BAR_MAX_BRACKET_STEPS`], [`BAR_MAX_BISECTION_STEPS`]): a residual that cannot be
//! bracketed or does not converge within them (impossible for finite work of magnitude
//! below `2^64` kT and the correct `g`, so a bug or an overflow) gives `delta_f = NaN`,
//! an infinite error and `converged = false`, never a hang. The asymptotic variance is that of Shirts, Bair, Hooker and Pande,
//! Phys. Rev. Lett. 91, 140601 (2003), Eq. (10):
//!
//! `Var(Delta F) = [ sum_{k=1}^{N} 1/(2 + 2 cosh(M + W_k - Delta F)) ]^{-1} - (1/n_F + 1/n_R)`,
//!
//! where `W_k` runs over the forward works and the negated reverse works `-w_R`.

use std::cmp::Ordering;

use super::exp_average::log_sum_exp;
use super::summary::Estimate;
use super::tolerances::{BAR_MAX_BISECTION_STEPS, BAR_MAX_BRACKET_STEPS, BAR_ROOT_TOLERANCE};

/// Note of a BAR result whose residual could not be solved.
pub const BAR_NO_ROOT: &str =
    "BAR: Bennett's equation could not be solved (residual not bracketed or bisection not converged)";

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
    /// False if the root was not found within the step caps; then `delta_f` and `overlap`
    /// are NaN and `std_error` is infinite.
    pub converged: bool,
}

impl Bar {
    /// `Delta F` for the gate with `n_eff` = the overlap count; with the [`BAR_NO_ROOT`]
    /// note (and so `Inconclusive`) if the root was not found.
    pub fn estimate(&self) -> Estimate {
        let est = Estimate::new(self.delta_f, self.std_error, self.overlap);
        if self.converged {
            est
        } else {
            est.with_note(BAR_NO_ROOT)
        }
    }
}

/// Why [`find_root`] found no root.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RootFailure {
    /// No sign change within `max_bracket` doublings (or a NaN residual).
    Unbracketed,
    /// The bracket was still wider than the tolerance after `max_bisect` halvings.
    NotConverged,
}

/// Root of an increasing `g` by bisection. The bracket `[lo, hi]` is first grown: while
/// `g(lo) <= 0` fails, `lo -= width`; while `g(hi) >= 0` fails, `hi += width`; `width`
/// (initially `hi - lo`) doubles after every step, at most `max_bracket` steps in all.
/// Then `max_bisect` halvings at most, keeping `g(lo) < 0 <= g(hi)`, until
/// `hi - lo <= BAR_ROOT_TOLERANCE (1 + max(|lo|, |hi|))` or the midpoint is no longer
/// representable between them. Returns the midpoint and the number of halvings.
fn find_root(
    mut g: impl FnMut(f64) -> f64,
    (mut lo, mut hi): (f64, f64),
    max_bracket: usize,
    max_bisect: usize,
) -> Result<(f64, usize), RootFailure> {
    let mut width = hi - lo;
    let mut grown = 0;
    // `!(g <= 0)` rather than `g > 0`: a NaN residual must not count as bracketed.
    while !matches!(
        g(lo).partial_cmp(&0.0),
        Some(Ordering::Less | Ordering::Equal)
    ) {
        if grown == max_bracket {
            return Err(RootFailure::Unbracketed);
        }
        lo -= width;
        width *= 2.0;
        grown += 1;
    }
    while !matches!(
        g(hi).partial_cmp(&0.0),
        Some(Ordering::Greater | Ordering::Equal)
    ) {
        if grown == max_bracket {
            return Err(RootFailure::Unbracketed);
        }
        hi += width;
        width *= 2.0;
        grown += 1;
    }
    let mut iterations = 0;
    while hi - lo > BAR_ROOT_TOLERANCE * (1.0 + lo.abs().max(hi.abs())) {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if iterations == max_bisect {
            return Err(RootFailure::NotConverged);
        }
        if g(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        iterations += 1;
    }
    Ok((0.5 * (lo + hi), iterations))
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
    let bracket = (
        jarzynski_f.min(jarzynski_r) - 1.0,
        jarzynski_f.max(jarzynski_r) + 1.0,
    );
    let root = find_root(
        |df| residual(w_forward, w_reverse, m, df, &mut buf),
        bracket,
        BAR_MAX_BRACKET_STEPS,
        BAR_MAX_BISECTION_STEPS,
    );
    let (delta_f, iterations) = match root {
        Ok(r) => r,
        Err(failure) => {
            return Bar {
                delta_f: f64::NAN,
                std_error: f64::INFINITY,
                overlap: f64::NAN,
                iterations: match failure {
                    RootFailure::Unbracketed => 0,
                    RootFailure::NotConverged => BAR_MAX_BISECTION_STEPS,
                },
                converged: false,
            }
        }
    };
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
        converged: true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn find_root_solves_an_increasing_function() {
        let (root, steps) = find_root(|x| x - 3.7, (-1.0, 1.0), 64, 256).expect("root");
        assert!((root - 3.7).abs() <= BAR_ROOT_TOLERANCE * 5.0, "{root}");
        assert!(steps > 0 && steps < 60, "{steps}");
        let (root, _) = find_root(|x| x + 1.0e6, (-1.0, 1.0), 64, 256).expect("root");
        assert!((root + 1.0e6).abs() <= BAR_ROOT_TOLERANCE * 2.0e6, "{root}");
    }

    #[test]
    fn find_root_gives_up_on_a_residual_without_sign_change() {
        let mut calls = 0;
        let r = find_root(
            |_| {
                calls += 1;
                1.0
            },
            (-1.0, 1.0),
            BAR_MAX_BRACKET_STEPS,
            BAR_MAX_BISECTION_STEPS,
        );
        assert_eq!(r, Err(RootFailure::Unbracketed));
        assert_eq!(calls, BAR_MAX_BRACKET_STEPS + 1);
        assert_eq!(
            find_root(|_| -1.0, (-1.0, 1.0), 5, 256),
            Err(RootFailure::Unbracketed)
        );
        assert_eq!(
            find_root(|_| f64::NAN, (-1.0, 1.0), 5, 256),
            Err(RootFailure::Unbracketed),
            "a NaN residual is not a bracket"
        );
    }

    #[test]
    fn find_root_gives_up_when_bisection_is_capped() {
        assert_eq!(
            find_root(|x| x - 0.3, (-1.0, 1.0), 64, 10),
            Err(RootFailure::NotConverged)
        );
    }

    #[test]
    fn estimate_of_a_failed_bar_is_inconclusive_material() {
        let failed = Bar {
            delta_f: f64::NAN,
            std_error: f64::INFINITY,
            overlap: f64::NAN,
            iterations: 0,
            converged: false,
        };
        let est = failed.estimate();
        assert!(est.std_error.is_infinite() && est.value.is_nan());
        assert_eq!(est.note.as_deref(), Some(BAR_NO_ROOT));
    }
}
