//! The information function I(Gamma, t) = -ln rho_0 of a start and the dissipation function
//! built from it (paper Eqs. (14) and (16); docs/physics.md Sec. 3).
//!
//! [`dissipation_function`] is the one formula for Omega in the crate: the path loop, the
//! scene observables (`omega`, `omega_eq`, `omega_weighted`) and the identity estimators
//! all evaluate Omega through it.

use crate::dynamics::{derivative_along_flow, Model};
use crate::ensemble::toy::GaussianStart;
use crate::error::SimError;
use crate::toy::Phase1;

/// The information I(Gamma, t) = -ln rho_0 (+ const) of a start (paper Eq. (14)); for a
/// protocol, I(Gamma, lambda(t)).
pub trait Information<M: Model>: Sync {
    /// False only for [`NoInformation`]: the path loop then skips int Lambda and int Omega
    /// (a run without path-integral observables pays nothing for them).
    const TRACKED: bool = true;

    /// I(Gamma, t).
    fn value(&self, model: &M, s: &M::State, t: f64) -> f64;

    /// dI/dt along the flow of `model` at (Gamma, t): by default the central difference
    /// [`derivative_along_flow`] (see there for its error).
    fn time_derivative(&self, model: &M, s: &M::State, t: f64) -> f64 {
        derivative_along_flow(model, s, t, |x, t| self.value(model, x, t))
    }

    /// I(Gamma, t) and dI/dt at the same point, for an output time that needs both (int Omega
    /// and the pointwise Omega): by default [`Information::value`] and
    /// [`Information::time_derivative`]; a prepared start takes both from one backward run
    /// (the same numbers, bit for bit).
    fn value_and_rate(&self, model: &M, s: &M::State, t: f64) -> (f64, f64) {
        (self.value(model, s, t), self.time_derivative(model, s, t))
    }

    /// Why I could not be evaluated at (Gamma, t), where [`Information::value`] or its rate
    /// came out non-finite at a finite phase point: the path loop asks this once, on that
    /// rare path, and stops naming the cause (a prepared start's backward flow names its own
    /// step, particle and cause). `None` by default, and where the evaluation did not fail;
    /// the non-finite int Omega is then named by the observable check.
    fn failure(&self, _model: &M, _s: &M::State, _t: f64) -> Option<SimError> {
        None
    }

    /// True if int Omega is referred anew to I at the output time t: the information in
    /// use from t on is then another function than the one whose integral ended there (a
    /// prepared start's coarser backward lattice from t = 0 on, docs/physics.md 3.7(h)), so
    /// int_t^u Omega = I(Gamma(u)) - I(Gamma(t)) - int_t^u Lambda with the new one. Never, by
    /// default.
    fn rereferences_at(&self, _t: f64) -> bool {
        false
    }
}

/// Omega(Gamma, t) = dI/dt - Lambda (paper Eq. (16)): the dissipation function of the start
/// whose information is `info`, along the flow of `model`. For I = beta H it is
/// Omega_eq = beta dH/dt - Lambda (Eq. (41) for the granular system).
#[inline]
pub fn dissipation_function<M: Model, I: Information<M>>(
    info: &I,
    model: &M,
    s: &M::State,
    t: f64,
) -> f64 {
    dissipation_from_rate(info.time_derivative(model, s, t), model.contraction(s, t))
}

/// Omega = dI/dt - Lambda (Eq. (16)) from `info_rate` = dI/dt and `contraction` = Lambda
/// already evaluated at the same (Gamma, t) (at an output time the path loop's
/// [`crate::engine::path::PathPoint::info_rate`], and one Lambda for every observable that
/// needs it): the one formula behind [`dissipation_function`].
#[inline]
pub fn dissipation_from_rate(info_rate: f64, contraction: f64) -> f64 {
    info_rate - contraction
}

/// I = beta H(Gamma, t): a canonical start, and with a protocol in H the Jarzynski
/// information I(Gamma, lambda(t)) = beta H(Gamma, lambda(t)) (paper Eq. (23), App. B).
/// Its rate is beta [`Model::energy_rate`] (exact where the model supplies it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BetaH(pub f64);

impl<M: Model> Information<M> for BetaH {
    fn value(&self, model: &M, s: &M::State, t: f64) -> f64 {
        self.0 * model.energy(s, t)
    }

    fn time_derivative(&self, model: &M, s: &M::State, t: f64) -> f64 {
        self.0 * model.energy_rate(s, t)
    }

    /// beta H and beta dH/dt from [`Model::energy_and_rate`].
    fn value_and_rate(&self, model: &M, s: &M::State, t: f64) -> (f64, f64) {
        let (energy, rate) = model.energy_and_rate(s, t);
        (self.0 * energy, self.0 * rate)
    }
}

/// The start's information used only for Omega at the switch t = 0 (the TTCF estimates of
/// Eq. (28) need Omega(0) alone): the path loop skips I, int Lambda and int Omega as for
/// [`NoInformation`] (for a prepared start each evaluation of I is a backward flow over t0),
/// and the recorder evaluates [`dissipation_function`] of the inner information once, at
/// the first output time at or after the switch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtSwitch<'a, I>(pub &'a I);

impl<M: Model, I: Information<M>> Information<M> for AtSwitch<'_, I> {
    const TRACKED: bool = false;

    fn value(&self, model: &M, s: &M::State, t: f64) -> f64 {
        self.0.value(model, s, t)
    }

    fn time_derivative(&self, model: &M, s: &M::State, t: f64) -> f64 {
        self.0.time_derivative(model, s, t)
    }
}

/// No information function: a path without int Omega (the path loop skips the
/// contraction and the end-point integral at compile time).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NoInformation;

impl<M: Model> Information<M> for NoInformation {
    const TRACKED: bool = false;

    fn value(&self, _model: &M, _s: &M::State, _t: f64) -> f64 {
        f64::NAN
    }

    fn time_derivative(&self, _model: &M, _s: &M::State, _t: f64) -> f64 {
        f64::NAN
    }
}

/// The information of a Gaussian start (fixed in time), with the exact rate
/// dI/dt = (x - x_mean) xdot / x_std^2 + (p - p_mean) pdot / p_std^2.
impl<M: Model<State = Phase1>> Information<M> for GaussianStart {
    fn value(&self, _model: &M, s: &Phase1, _t: f64) -> f64 {
        self.information(s)
    }
    fn time_derivative(&self, model: &M, s: &Phase1, t: f64) -> f64 {
        let mut v = *s;
        model.velocity(s, t, &mut v);
        (s.x - self.x_mean) * v.x / (self.x_std * self.x_std)
            + (s.p - self.p_mean) * v.p / (self.p_std * self.p_std)
    }
}
