use super::Integrator;
use crate::dynamics::{Model, PhasePoint};
use crate::error::SimError;

/// Classical fourth-order Runge-Kutta on Gamma-dot = v(Gamma, t).
///
/// Positions are left unwrapped inside the step (minimum-image forces accept any
/// position) and wrapped once at its end. The contact force is only piecewise smooth, so
/// across a contact event the order drops; convergence checks use it on smooth stretches or
/// at step sizes where the event error is below the comparison tolerance.
#[derive(Debug, Clone, Default)]
pub struct Rk4;

impl<M: Model> Integrator<M> for Rk4 {
    fn step(&mut self, model: &M, state: &mut M::State, t: f64, dt: f64) -> Result<(), SimError> {
        let mut k = state.clone();
        let mut stage = state.clone();
        let mut acc = state.clone();
        model.velocity(state, t, &mut k);
        acc.axpy(dt / 6.0, &k);
        stage.axpy(0.5 * dt, &k);
        model.velocity(&stage, t + 0.5 * dt, &mut k);
        acc.axpy(dt / 3.0, &k);
        stage.clone_from(state);
        stage.axpy(0.5 * dt, &k);
        model.velocity(&stage, t + 0.5 * dt, &mut k);
        acc.axpy(dt / 3.0, &k);
        stage.clone_from(state);
        stage.axpy(dt, &k);
        model.velocity(&stage, t + dt, &mut k);
        acc.axpy(dt / 6.0, &k);
        *state = acc;
        model.wrap(state);
        Ok(())
    }
}
