//! Integrators: separate types that advance any [`crate::dynamics::Model`].
//!
//! - [`Leapfrog`]: the paper's integrator (Sec. IV B), in kick-drift-kick form, with the
//!   velocity-dependent dashpot treated implicitly so that the map stays symmetric
//!   (time-reversible) and second order.
//! - [`Rk4`]: classical fourth-order Runge-Kutta on the full phase-space velocity; the
//!   reference for convergence checks.

mod leapfrog;
mod rk4;

pub use leapfrog::Leapfrog;
pub use rk4::Rk4;

use crate::dynamics::Model;
use crate::error::SimError;

/// One time step of a model.
pub trait Integrator<M: Model> {
    /// Advance `state` from `t` to `t + dt`.
    fn step(&mut self, model: &M, state: &mut M::State, t: f64, dt: f64) -> Result<(), SimError>;

    /// Lambda(Gamma, t) at the state the last [`Integrator::step`] left (`state`, at its
    /// end time `t`): [`Model::contraction`], or the same value from what the step already
    /// computed there.
    fn contraction(&self, model: &M, state: &M::State, t: f64) -> f64 {
        model.contraction(state, t)
    }

    /// At an output time, the state the last [`Integrator::step`] left (`state`, at its end
    /// time `t`): let the model keep what the step computed there for the observables of
    /// this point ([`crate::dynamics::Split::remember_point`]); nothing by default.
    fn at_output(&self, _model: &M, _state: &M::State, _t: f64) {}

    /// Forget anything cached from the previous step (call after the state or the
    /// dynamics was changed from outside, e.g. at a shear-rate switch).
    fn reset(&mut self) {}
}
