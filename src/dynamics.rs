//! The model/integrator split.
//!
//! A [`Model`] states *what* is simulated: its phase-space velocity Gamma-dot, its
//! phase-space contraction Lambda(Gamma) = div Gamma-dot (paper, Sec. II) and its energy H(Gamma).
//! A [`Split`] model additionally exposes the position-drift / momentum-kick splitting that
//! the leapfrog integrator uses. Integrators (`crate::integrators`) are separate types and
//! know nothing of the physics.

use crate::error::SimError;

/// A point of phase space that the generic integrators can combine linearly.
pub trait PhasePoint: Clone {
    /// `self += a * x`, coordinate by coordinate (positions unwrapped).
    fn axpy(&mut self, a: f64, x: &Self);
    /// Flattened coordinates (positions first, then momenta, then any extra
    /// degrees of freedom such as the Lees-Edwards strain). Used by finite-difference
    /// Jacobians and by convergence checks.
    fn coordinates(&self) -> Vec<f64>;
    /// Inverse of [`PhasePoint::coordinates`]: overwrite `self` from a flat vector.
    fn set_coordinates(&mut self, x: &[f64]);
}

/// A deterministic dissipative dynamics Gamma-dot = v(Gamma, t).
pub trait Model: Sync {
    /// The phase-space point.
    type State: PhasePoint + Send + Sync;

    /// Phase-space velocity v(Gamma, t), written into `out` (same layout as the state).
    fn velocity(&self, state: &Self::State, t: f64, out: &mut Self::State);

    /// Phase-space contraction Lambda(Gamma, t) = div_Gamma v (paper, Eq. (6) \[eq:17\]):
    /// the log-rate of the flow's Jacobian, |dGamma(t)/dGamma| = exp(int_0^t Lambda).
    fn contraction(&self, state: &Self::State, t: f64) -> f64;

    /// Energy H(Gamma, t) (time-dependent only for protocol models).
    fn energy(&self, state: &Self::State, t: f64) -> f64;

    /// dH/dt along the flow at (Gamma, t). The granular system and the oscillators
    /// override it with the exact balance (dissipated power plus protocol work rate); the
    /// default is the central difference [`derivative_along_flow`] of H.
    fn energy_rate(&self, state: &Self::State, t: f64) -> f64
    where
        Self: Sized,
    {
        derivative_along_flow(self, state, t, |x, t| self.energy(x, t))
    }

    /// H and dH/dt at the same point (the canonical information and its rate at an output
    /// time): by default [`Model::energy`] and [`Model::energy_rate`]; the granular system
    /// takes both from one pass over its contacts (the same numbers, bit for bit).
    fn energy_and_rate(&self, state: &Self::State, t: f64) -> (f64, f64)
    where
        Self: Sized,
    {
        (self.energy(state, t), self.energy_rate(state, t))
    }

    /// The conjugate dynamics (zeta -> -zeta, gdot -> -gdot): the time-reversed image
    /// of a forward path, momenta flipped, is a path of the conjugate dynamics
    /// (docs/physics.md Sec. 3 item 4).
    fn conjugate(&self) -> Self
    where
        Self: Sized;

    /// The momentum-reversal map Gamma -> Gamma^T (positions kept, momenta flipped).
    fn time_reversal(&self, state: &Self::State) -> Self::State;

    /// Map a state back into the primary cell (Lees-Edwards shift). Identity by default.
    fn wrap(&self, _state: &mut Self::State) {}

    /// Check that the state is finite; otherwise name the particle and the cause.
    fn check_finite(&self, state: &Self::State, step: u64, t: f64) -> Result<(), SimError>;

    /// Check that a step `dt` still resolves the dynamics at `state`, naming the particle and
    /// the cause if not. The path loop calls it at every output time (O(N)); the default
    /// accepts every state (a model without a length scale relies on the scene validation's
    /// stability limit).
    fn check_resolution(
        &self,
        _state: &Self::State,
        _dt: f64,
        _step: u64,
        _t: f64,
    ) -> Result<(), SimError> {
        Ok(())
    }
}

/// Step of the central difference [`derivative_along_flow`]. The paper uses dtau = 1e-5.
///
/// `df/dt ~ [f(Gamma + h v, t + h) - f(Gamma - h v, t - h)] / 2h` is exact for f quadratic in
/// Gamma and linear in t, otherwise it has the truncation error h^2 |d^3 f/dt^3| / 6 (~1e-11
/// for O(1) derivatives), plus round-off eps |f| / h (~2e-11 |f|).
pub const FLOW_DIFF_STEP: f64 = 1e-5;

/// The time derivative of `f(Gamma, t)` along the flow of `model` by the central difference
/// with step [`FLOW_DIFF_STEP`] (see there for its error).
pub fn derivative_along_flow<M: Model>(
    model: &M,
    s: &M::State,
    t: f64,
    f: impl Fn(&M::State, f64) -> f64,
) -> f64 {
    let h = FLOW_DIFF_STEP;
    let mut v = s.clone();
    model.velocity(s, t, &mut v);
    let mut a = s.clone();
    a.axpy(h, &v);
    let mut b = s.clone();
    b.axpy(-h, &v);
    (f(&a, t + h) - f(&b, t - h)) / (2.0 * h)
}

/// A model whose flow splits into a position drift (momenta frozen) and a momentum kick
/// (positions frozen), as the leapfrog of the paper (Sec. IV B) needs.
pub trait Split: Model {
    /// Buffer for the momentum rate dp/dt(r, p, t); kept by the integrator between steps.
    type MomentumRate: Clone + Send;

    /// A zeroed rate buffer shaped like `state`.
    fn new_momentum_rate(&self, state: &Self::State) -> Self::MomentumRate;

    /// Exact flow of the drift part over `dt` starting at time `t`
    /// (momenta fixed; for SLLOD including the affine shear term and the Lees-Edwards offset).
    fn drift(&self, state: &mut Self::State, t: f64, dt: f64);

    /// The momentum rate dp/dt at (r, p, t).
    fn momentum_rate(&self, state: &Self::State, t: f64, out: &mut Self::MomentumRate);

    /// Lambda(Gamma, t) from a rate buffer computed at Gamma (e.g. from its contact list),
    /// bitwise [`Model::contraction`] at that point; `None` if the rate does not carry it.
    fn rate_contraction(&self, _rate: &Self::MomentumRate, _t: f64) -> Option<f64> {
        None
    }

    /// At an output time: keep what the observables of (Gamma, t) will ask for from a rate
    /// buffer computed at Gamma, bitwise what they would compute themselves (the granular
    /// system's phase functions from the rate's contact list, without a second pair search);
    /// nothing by default.
    fn remember_point(&self, _rate: &Self::MomentumRate, _state: &Self::State, _t: f64) {}

    /// Explicit kick p <- p + h * rate.
    fn kick(&self, state: &mut Self::State, rate: &Self::MomentumRate, h: f64);

    /// Implicit kick: solve p' = p + h * rate(r, p', t) for p' and leave in `rate` the rate
    /// at the new point (so the next step's explicit kick reuses it).
    /// For velocity-independent forces this is one evaluation.
    fn implicit_kick(
        &self,
        state: &mut Self::State,
        t: f64,
        h: f64,
        rate: &mut Self::MomentumRate,
    ) -> Result<(), SimError>;
}

/// Models whose flow map is known in closed form (used to measure integrator error).
pub trait ExactFlow: Model {
    /// Gamma(t0 + dt) from Gamma(t0), exactly.
    fn exact_flow(&self, state: &Self::State, t0: f64, dt: f64) -> Self::State;
}

/// A split model whose leapfrog path can carry a tangent vector delta Gamma: the
/// forward-mode linearisation of each step's map, with (`EVENTS = true`) or without the
/// contact on/off events of the path timed (docs/physics.md 3.7(f)).
pub trait LeapfrogTangent: Split + Sized {
    /// The leapfrog that steps the state as [`crate::integrators::Leapfrog`] does, bit for
    /// bit, and carries the tangent along.
    type Tangent<const EVENTS: bool>: TangentIntegrator<Self>;

    /// A tangent leapfrog whose tangent starts at `delta`.
    fn tangent_leapfrog<const EVENTS: bool>(&self, delta: Self::State) -> Self::Tangent<EVENTS>;

    /// dH(Gamma, t) . delta, the derivative of [`Model::energy`] along `delta`.
    fn energy_derivative(&self, s: &Self::State, delta: &Self::State, t: f64) -> f64;

    /// The gradient of the information of a start prepared by this (first) dynamics from a
    /// canonical ensemble at `beta`, at the end `s` of a preparation whose integrator carried
    /// it forward (`crate::granular::adjoint`), with the jump of int Lambda weighted by
    /// `jump_weight`; `None` if no such preparation ended at `s` on this thread (the
    /// information then runs the backward flow with its tangent).
    fn prepared_gradient(
        &self,
        _s: &Self::State,
        _beta: f64,
        _jump_weight: f64,
    ) -> Option<PreparedGradient<Self::State>> {
        None
    }
}

/// What a preparation carried forward to its end Gamma(0): the point Gamma(-t0) it
/// started from, int Lambda along it and the gradient of I at Gamma(0), so that
/// I = beta H(Gamma(-t0)) + int Lambda and dI . w = <gradient, w> (docs/physics.md 3.7(g)).
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedGradient<S> {
    /// Gamma(-t0).
    pub past: S,
    /// int_{-t0}^0 Lambda along the preparation (the path loop's trapezoid).
    pub int_lambda: f64,
    /// dI at Gamma(0), as a vector of the phase space (<gradient, w> = dI . w).
    pub gradient: S,
}

/// An integrator that carries a tangent vector along the path it steps.
pub trait TangentIntegrator<M: Model>: crate::integrators::Integrator<M> {
    /// The tangent at the current point of the path.
    fn tangent(&self) -> &M::State;

    /// d/deps of int Lambda along the path so far (the path loop's trapezoid sum): 0 without
    /// events, since Lambda is piecewise constant in Gamma.
    fn contraction_derivative(&self) -> f64;
}
