use super::Integrator;
use crate::dynamics::Split;
use crate::error::SimError;

/// Leapfrog (velocity-Verlet / kick-drift-kick form):
///
/// ```text
/// p_{n+1/2} = p_n + (dt/2) pdot(r_n, p_n)                 explicit half kick
/// r_{n+1}   = exact drift of r with p_{n+1/2} over dt     (SLLOD: incl. gdot y and the LE offset)
/// p_{n+1}   = p_{n+1/2} + (dt/2) pdot(r_{n+1}, p_{n+1})   implicit half kick
/// ```
///
/// The dashpot makes pdot depend on p, so the last half kick is implicit; the model solves
/// it (in closed form, by Newton, or by fixed-point iteration to round-off). The explicit and
/// implicit half kicks are each other's inverses under dt -> -dt, so the whole map is
/// symmetric: its inverse is the same map with -dt. That makes it second order, exactly
/// time-reversible without dissipation, and lets the conjugate dynamics retrace a
/// dissipative path (tests/time_reversal.rs). With a velocity-independent force the scheme
/// is the ordinary leapfrog.
///
/// The rate at the end of a step is cached and reused as the next step's first half kick,
/// so a step costs one force evaluation.
#[derive(Debug, Clone)]
pub struct Leapfrog<R> {
    cached: Option<R>,
}

impl<R> Default for Leapfrog<R> {
    fn default() -> Self {
        Self { cached: None }
    }
}

impl<R> Leapfrog<R> {
    /// A leapfrog with an empty force cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// The rate buffer kept from the last step (`None` before the first step or after a
    /// reset), e.g. to inspect a model's neighbour list.
    pub fn rate(&self) -> Option<&R> {
        self.cached.as_ref()
    }
}

impl<R> Leapfrog<R> {
    /// [`Integrator::step`], calling `between(rate)` after the drift and the wrap, just
    /// before the implicit kick refills the rate: the rate then still holds what was computed
    /// at the step's start (its contacts), for a caller that needs both ends of the step.
    ///
    /// # Errors
    /// The implicit kick's.
    pub fn step_with<M: Split<MomentumRate = R>>(
        &mut self,
        model: &M,
        state: &mut M::State,
        t: f64,
        dt: f64,
        between: impl FnOnce(&mut R),
    ) -> Result<(), SimError> {
        let h = 0.5 * dt;
        let rate = self.cached.get_or_insert_with(|| {
            let mut r = model.new_momentum_rate(state);
            model.momentum_rate(state, t, &mut r);
            r
        });
        model.kick(state, rate, h);
        model.drift(state, t, dt);
        // Wrapped before the implicit kick, so the rate it leaves (and its contacts) belong
        // to the state the step returns.
        model.wrap(state);
        between(rate);
        model.implicit_kick(state, t + dt, h, rate)
    }
}

impl<M: Split> Integrator<M> for Leapfrog<M::MomentumRate> {
    fn step(&mut self, model: &M, state: &mut M::State, t: f64, dt: f64) -> Result<(), SimError> {
        self.step_with(model, state, t, dt, |_| {})
    }

    /// From the rate the step left at `state` ([`Split::rate_contraction`]) if the model
    /// provides it, else [`crate::dynamics::Model::contraction`].
    fn contraction(&self, model: &M, state: &M::State, t: f64) -> f64 {
        self.cached
            .as_ref()
            .and_then(|r| model.rate_contraction(r, t))
            .unwrap_or_else(|| model.contraction(state, t))
    }

    /// [`Split::remember_point`] with the rate the step left at `state`.
    fn at_output(&self, model: &M, state: &M::State, t: f64) {
        if let Some(rate) = &self.cached {
            model.remember_point(rate, state, t);
        }
    }

    fn reset(&mut self) {
        self.cached = None;
    }
}
