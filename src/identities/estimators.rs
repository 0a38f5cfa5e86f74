//! Ensemble estimators of the identities. All statistics come from [`crate::stats`].

use crate::stats::exp_average::ExpAverage;
use crate::stats::summary::{mean_estimate, Estimate};
use crate::stats::tail::TailMoments;

/// IFT / Jarzynski, paper Eq. (15) \[IFT\] and (23) \[jarzynski\]:
/// `<e^{-int_0^t Omega}> = Z_t / Z_0` (1 with Z conserved) from per-sample int Omega.
/// The [`ExpAverage`] carries `-ln <e^{-int Omega}>` (gate it against `-ln(Z_t/Z_0)`, i.e.
/// `Delta F` in units of kT, with `free_energy_estimate()`), its delta-method error, the
/// Kish n_eff and the heavy-tail diagnostic (no error bar when the second moment of the
/// weights looks infinite).
pub fn ift(integral: &[f64]) -> ExpAverage {
    ExpAverage::from_samples(integral)
}

/// `<e^{-X}>` itself with the delta-method error `theta * se(-ln theta)` (first order), or an
/// infinite error (with the [`NO_ERROR_BAR`](crate::stats::exp_average::NO_ERROR_BAR) note)
/// when the second moment looks infinite.
pub fn exp_mean_estimate(avg: &ExpAverage) -> Estimate {
    let v = avg.value();
    let f = avg.free_energy_estimate();
    let est = Estimate::new(v, v * f.std_error, avg.n_eff);
    match f.note {
        Some(n) => est.with_note(n),
        None => est,
    }
}

/// Sign of the exponent in Eq. (19) \[omega(t)\].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExponentSign {
    /// `<Omega(t) e^{-int_0^t Omega}> = -d/dt <e^{-int Omega}> = 0`: the time derivative of (15).
    Minus,
    /// `<Omega(t) e^{+int_0^t Omega}>`: Eq. (19) as printed (not zero in general).
    Plus,
}

/// omega(t) of Eq. (19) from per-sample Omega(t) and int_0^t Omega: the mean of
/// `v = Omega(t) e^{-+int Omega}` with the standard error of that mean, n_eff = n, streamed
/// through a [`TailMoments`] (`Moments` of `v` and the top `k + 1` of `ln |v|`).
/// The error needs a finite second moment of the product; if the Hill tail index of
/// |Omega e^{-+int Omega}| is <= 2 ([`crate::stats::tolerances::FINITE_VARIANCE_TAIL_INDEX`])
/// the error is infinite (the gate says Inconclusive) and the note says why.
///
/// # Panics
/// If the slices differ in length.
pub fn omega_weighted(omega: &[f64], integral: &[f64], sign: ExponentSign) -> Estimate {
    assert_eq!(omega.len(), integral.len(), "one Omega per int Omega");
    let s = match sign {
        ExponentSign::Minus => -1.0,
        ExponentSign::Plus => 1.0,
    };
    let mut acc = TailMoments::new(omega.len() as u64);
    for (o, x) in omega.iter().zip(integral) {
        acc.push(o * (s * x).exp());
    }
    acc.estimate_named("|Omega e^(-+int Omega)|")
}

/// `<Omega(t)>` (the pointwise inequality (17) \[inequality\] claims it is >= 0).
pub fn mean_omega(omega: &[f64]) -> Estimate {
    mean_estimate(omega)
}

/// `S(t) = int_0^t <Omega> = <int_0^t Omega>` (Eq. (18) \[entropy\]) from per-sample
/// int Omega (the average commutes with the time integral).
pub fn entropy(integral: &[f64]) -> Estimate {
    mean_estimate(integral)
}

/// The decoupling approximation of omega(t) in the corrected form (docs/physics.md 3.3),
/// `<Omega(t)> <e^{-int_0^t Omega}>`, with a conservative error: for a product of two
/// estimates from the same samples, `|d(ab)| <= |b| |da| + |a| |db|` (Cauchy-Schwarz bound on the
/// unknown covariance term), so the error is `|b| se_a + |a| se_b`. n_eff is the smaller one.
///
/// # Panics
/// If the slices differ in length or have fewer than 2 samples.
pub fn decoupled_omega(omega: &[f64], integral: &[f64]) -> Estimate {
    let a = mean_omega(omega);
    let b = exp_mean_estimate(&ift(integral));
    Estimate::new(
        a.value * b.value,
        b.value.abs() * a.std_error + a.value.abs() * b.std_error,
        a.n_eff.min(b.n_eff),
    )
}
