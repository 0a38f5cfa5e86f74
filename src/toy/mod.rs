//! One-dimensional toy models with analytic answers: a particle of mass m in a harmonic
//! well with stiffness k(t) and a friction force f(p),
//!
//! ```text
//! dx/dt = p/m,   dp/dt = -k(t) x + f(p),   Lambda = d f/d p,   H = p^2/2m + k(t) x^2/2.
//! ```
//!
//! The friction and the stiffness are type parameters, so each combination is compiled
//! on its own and carries no branch for physics it does not have:
//! - [`LinearFriction`] f = -gamma p (Lambda = -gamma): the damped oscillator, with its exact
//!   flow map ([`ExactFlow`]);
//! - [`CubicFriction`] f = -gamma p^3 (Lambda = -3 gamma p^2): a state-dependent contraction
//!   whose backward flow blows up in finite time (docs/physics.md Sec. 3 item 5);
//! - [`StiffnessRamp`] k(t) ramps linearly from k0 to k1: a protocol lambda(t) in H, for
//!   the Jarzynski equality;
//! - [`CenterRamp`] the well's centre c(t) moves linearly (H = p^2/2m + k (x - c)^2/2): a
//!   feedback protocol after a measurement (paper App. C).
//! - [`analytic`]: closed forms for the damped oscillator from a Gaussian start.

pub mod analytic;
mod friction;
mod well;

pub use friction::{CubicFriction, Friction, LinearFriction, NoFriction};
pub use well::{CenterRamp, ConstantStiffness, StiffnessRamp, Well};

use crate::dynamics::{ExactFlow, Model, PhasePoint, Split};
use crate::error::SimError;
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

/// Phase point of a 1D particle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Phase1 {
    /// Position.
    pub x: f64,
    /// Momentum.
    pub p: f64,
}

impl PhasePoint for Phase1 {
    fn axpy(&mut self, a: f64, o: &Self) {
        self.x += a * o.x;
        self.p += a * o.p;
    }
    fn coordinates(&self) -> Vec<f64> {
        vec![self.x, self.p]
    }
    fn set_coordinates(&mut self, c: &[f64]) {
        self.x = c[0];
        self.p = c[1];
    }
}

/// A 1D oscillator with friction `F` and stiffness law `K`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Oscillator<F, K> {
    /// Mass m.
    pub mass: f64,
    /// The harmonic well k(t) (x - c(t))^2 / 2.
    pub well: K,
    /// Friction force f(p).
    pub friction: F,
}

/// The damped harmonic oscillator, f = -gamma p, constant k.
pub type DampedOscillator = Oscillator<LinearFriction, ConstantStiffness>;

impl DampedOscillator {
    /// m, k, gamma.
    pub fn damped(mass: f64, k: f64, gamma: f64) -> Self {
        Oscillator {
            mass,
            well: ConstantStiffness(k),
            friction: LinearFriction(gamma),
        }
    }
}

impl<F: Friction, K: Well> Model for Oscillator<F, K> {
    type State = Phase1;

    fn velocity(&self, s: &Phase1, t: f64, out: &mut Phase1) {
        out.x = s.p / self.mass;
        out.p = self.well.force(s.x, t) + self.friction.force(s.p);
    }

    fn contraction(&self, s: &Phase1, _t: f64) -> f64 {
        self.friction.derivative(s.p)
    }

    fn energy(&self, s: &Phase1, t: f64) -> f64 {
        0.5 * s.p * s.p / self.mass + self.well.energy(s.x, t)
    }

    /// dH/dt = (p/m) f(p) + dU/dt|_x: the dissipated power plus the protocol's work rate.
    fn energy_rate(&self, s: &Phase1, t: f64) -> f64 {
        s.p / self.mass * self.friction.force(s.p) + self.well.work_rate(s.x, t)
    }

    fn conjugate(&self) -> Self {
        Oscillator {
            mass: self.mass,
            well: self.well,
            friction: self.friction.conjugate(),
        }
    }

    fn time_reversal(&self, s: &Phase1) -> Phase1 {
        Phase1 { x: s.x, p: -s.p }
    }

    fn check_finite(&self, s: &Phase1, step: u64, time: f64) -> Result<(), SimError> {
        if s.x.is_finite() && s.p.is_finite() {
            Ok(())
        } else {
            Err(SimError::BlowUp {
                step,
                time,
                particle: 0,
                cause: format!("non-finite phase point x = {}, p = {}", s.x, s.p),
            })
        }
    }
}

impl<F: Friction, K: Well> Split for Oscillator<F, K> {
    type MomentumRate = f64;

    fn new_momentum_rate(&self, _s: &Phase1) -> f64 {
        0.0
    }

    fn drift(&self, s: &mut Phase1, _t: f64, dt: f64) {
        s.x += dt * s.p / self.mass;
    }

    fn momentum_rate(&self, s: &Phase1, t: f64, out: &mut f64) {
        *out = self.well.force(s.x, t) + self.friction.force(s.p);
    }

    fn kick(&self, s: &mut Phase1, rate: &f64, h: f64) {
        s.p += h * rate;
    }

    fn implicit_kick(
        &self,
        s: &mut Phase1,
        t: f64,
        h: f64,
        rate: &mut f64,
    ) -> Result<(), SimError> {
        let c = s.p + h * self.well.force(s.x, t);
        s.p = self
            .friction
            .solve_implicit(c, h)
            .ok_or_else(|| SimError::BlowUp {
                step: 0,
                time: t,
                particle: 0,
                cause: format!("implicit friction kick p' = {c} + {h} f(p') has no root near p"),
            })?;
        self.momentum_rate(s, t, rate);
        Ok(())
    }
}

impl<K: Well> Oscillator<LinearFriction, K> {
    /// Generator matrix A of the linear flow d(x,p)/dt = A (x,p) at time t.
    fn generator(&self, t: f64) -> Matrix2<f64> {
        Matrix2::new(
            0.0,
            1.0 / self.mass,
            -self.well.stiffness(t),
            -self.friction.0,
        )
    }
}

impl ExactFlow for DampedOscillator {
    /// Gamma(t0 + dt) = exp(A dt) Gamma(t0) with A = [[0, 1/m], [-k, -gamma]] (matrix
    /// exponential from nalgebra).
    fn exact_flow(&self, s: &Phase1, t0: f64, dt: f64) -> Phase1 {
        let v = (self.generator(t0) * dt).exp() * Vector2::new(s.x, s.p);
        Phase1 { x: v[0], p: v[1] }
    }
}
