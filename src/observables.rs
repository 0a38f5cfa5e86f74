//! Observables a scene can request. They are evaluated only at output times and only if
//! requested: the integration loop never computes them.

use crate::dynamics::Model;
use crate::granular::options::{Dashpot, Shear};
use crate::granular::Granular;
use crate::toy::{Friction, Oscillator, Phase1, Stiffness};
use serde::{Deserialize, Serialize};

/// A phase function recorded along a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Observable {
    /// H.
    Energy,
    /// Kinetic energy.
    KineticEnergy,
    /// Potential energy.
    PotentialEnergy,
    /// Lambda.
    Contraction,
    /// Omega_eq = beta dH/dt - Lambda (beta of the start).
    OmegaEq,
    /// Position x (toy models).
    Position,
    /// Momentum p (toy models).
    Momentum,
    /// Rayleigh function R (granular).
    Rayleigh,
    /// sigma_xy (granular, pair form).
    StressXy,
    /// W = sum_pairs y_ij F^el_ij,x (granular).
    TiltDerivative,
    /// 2K/(3N) (granular).
    KineticTemperature,
    /// Number of touching pairs (granular).
    Contacts,
    /// Accumulated strain (granular).
    Strain,
    /// int_0^t Omega = beta (H(t) - H(0)) - int_0^t Lambda dt, from the end points
    /// (PHYSICS.md 3.7(a); int Lambda by the trapezoid rule on the step lattice). Needs
    /// I = beta H: a canonical start and no stretch before t = 0.
    IntOmega,
    /// e^{-int_0^t Omega}: its mean is the IFT / Jarzynski average (paper Eq. (15), (23)).
    IftWeight,
    /// Omega(t) e^{-int_0^t Omega}: its mean is omega(t), Eq. (19) with the corrected sign.
    OmegaWeighted,
}

impl Observable {
    /// True for the observables that integrate the dissipation function along the path
    /// (the runner keeps int Lambda for them; they cost nothing when not requested).
    pub fn is_path_integral(self) -> bool {
        matches!(
            self,
            Observable::IntOmega | Observable::IftWeight | Observable::OmegaWeighted
        )
    }
}

/// Models that can evaluate observables.
pub trait Observe: Model {
    /// True if the model defines `o`.
    fn supports(o: Observable) -> bool;

    /// Append the value of each of `which` at (state, t) to `out`; `beta` is the inverse
    /// temperature of the start (for Omega_eq).
    fn observe(&self, s: &Self::State, t: f64, beta: f64, which: &[Observable], out: &mut Vec<f64>);
}

impl<D: Dashpot, S: Shear> Observe for Granular<D, S> {
    fn supports(o: Observable) -> bool {
        !matches!(o, Observable::Position | Observable::Momentum)
    }

    fn observe(
        &self,
        s: &Self::State,
        _t: f64,
        beta: f64,
        which: &[Observable],
        out: &mut Vec<f64>,
    ) {
        let f = self.phase_functions(s);
        for o in which {
            out.push(match o {
                Observable::Energy => f.energy(),
                Observable::KineticEnergy => f.kinetic,
                Observable::PotentialEnergy => f.potential,
                Observable::Contraction => f.contraction,
                Observable::OmegaEq => f.omega_eq(beta),
                Observable::Rayleigh => f.rayleigh,
                Observable::StressXy => f.stress_xy,
                Observable::TiltDerivative => f.tilt_derivative,
                Observable::KineticTemperature => f.kinetic_temperature,
                Observable::Contacts => f.contacts as f64,
                Observable::Strain => s.strain,
                // Not defined for spheres, or filled in by the runner (path integrals).
                Observable::Position
                | Observable::Momentum
                | Observable::IntOmega
                | Observable::IftWeight
                | Observable::OmegaWeighted => f64::NAN,
            });
        }
    }
}

impl<F: Friction, K: Stiffness> Oscillator<F, K> {
    /// dH/dt = (p/m) f(p) + k'(t) (x - c)^2 / 2 - k (x - c) c'(t): the dissipated power plus
    /// the protocol's work rate (c = 0 unless the well moves).
    pub fn energy_rate(&self, s: &Phase1, t: f64) -> f64 {
        let dx = s.x - self.stiffness.center(t);
        s.p / self.mass * self.friction.force(s.p) + 0.5 * self.stiffness.rate(t) * dx * dx
            - self.stiffness.at(t) * dx * self.stiffness.center_rate(t)
    }

    /// Omega_eq = beta dH/dt - Lambda for a canonical start at beta.
    pub fn omega_eq(&self, s: &Phase1, t: f64, beta: f64) -> f64 {
        beta * self.energy_rate(s, t) - self.contraction(s, t)
    }
}

impl<F: Friction, K: Stiffness> Observe for Oscillator<F, K> {
    fn supports(o: Observable) -> bool {
        matches!(
            o,
            Observable::Energy
                | Observable::KineticEnergy
                | Observable::PotentialEnergy
                | Observable::Contraction
                | Observable::OmegaEq
                | Observable::Position
                | Observable::Momentum
        )
    }

    fn observe(&self, s: &Phase1, t: f64, beta: f64, which: &[Observable], out: &mut Vec<f64>) {
        let kinetic = 0.5 * s.p * s.p / self.mass;
        let dx = s.x - self.stiffness.center(t);
        let potential = 0.5 * self.stiffness.at(t) * dx * dx;
        for o in which {
            out.push(match o {
                Observable::Energy => kinetic + potential,
                Observable::KineticEnergy => kinetic,
                Observable::PotentialEnergy => potential,
                Observable::Contraction => self.contraction(s, t),
                Observable::OmegaEq => self.omega_eq(s, t, beta),
                Observable::Position => s.x,
                Observable::Momentum => s.p,
                _ => f64::NAN,
            });
        }
    }
}
