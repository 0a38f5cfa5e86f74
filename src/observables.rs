//! Observables a scene can request. They are evaluated only at output times and only if
//! requested: the path loop never computes them.
//!
//! The phase functions of a state come from the model ([`Observe`]); the ones built on the
//! information function (Omega, the path integrals) come from the path loop and
//! [`crate::identities::information::dissipation_function`], the crate's one formula for
//! Omega ([`crate::engine::series::SeriesRecorder`]).

use crate::granular::options::{Dashpot, Shear, SpringLaw};
use crate::granular::Granular;
use crate::toy::{Friction, Oscillator, Phase1, Well};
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
    /// Omega_eq = beta dH/dt - Lambda (beta of the start), paper Eq. (41).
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
    /// Accumulated strain s = int gdot dt over the whole schedule (granular).
    Strain,
    /// Omega = dI/dt - Lambda of the start's information I (paper Eq. (16)): Omega_eq for a
    /// canonical start, the Gaussian's own Omega for a Gaussian toy start.
    Omega,
    /// int_0^t Lambda dt (trapezoid rule on the step lattice).
    IntContraction,
    /// int_0^t Omega = I(Gamma(t), t) - I(Gamma(0), 0) - int_0^t Lambda dt, from the end points
    /// (docs/physics.md 3.7(a)).
    IntOmega,
    /// e^{-int_0^t Omega}: its mean is the IFT / Jarzynski average (paper Eq. (15), (23)),
    /// reported with the exponential-average estimator ([`crate::stats::exp_average::ExpAverage`]).
    IftWeight,
    /// Omega(t) e^{-int_0^t Omega}: its mean is omega(t), Eq. (19) with the corrected sign.
    OmegaWeighted,
    /// The transient-time-correlation (generalized Green-Kubo) estimate of <sigma_xy(t)>,
    /// Eq. (28) with the corrected integrand: per sample
    /// sigma_xy(0) + Omega(0) int_0^t sigma_xy(tau) dtau, whose mean is
    /// <sigma_xy>_start + int_0^t <sigma_xy(tau) Omega(0)> dtau (docs/physics.md 3.6).
    StressXyTtcf,
    /// The same TTCF estimate of <H(t)>.
    EnergyTtcf,
    /// The exact response of <sigma_xy(t)> under Lees-Edwards from a canonical start at
    /// s = 0 (docs/physics.md 3.6): per sample sigma_xy(0) + int_0^t [Omega(0) sigma_xy(tau) +
    /// gdot1 (beta W(0) sigma_xy(tau) + d sigma_xy(tau)/ds)] dtau, the last term from one
    /// companion path whose start is tilted affinely by [`STRAIN_RESPONSE_TILT`].
    StressXyTtcfLe,
    /// The Green-Kubo integral of the stress autocorrelation (paper Eq. (38) up to t,
    /// docs/physics.md 3.6, "The zero-shear viscosity (38)"): per sample
    /// beta V sigma_xy(0) int_0^t sigma_xy(tau) dtau (trapezoid on the output grid, 0 before
    /// and at t = 0), whose mean is eta_GK(t) = beta V int_0^t <sigma_xy(0) sigma_xy(tau)> dtau
    /// for the scene's dynamics; with gdot = 0 and a canonical start, the equilibrium one.
    GreenKuboViscosity,
}

/// The affine tilt eps of the companion path of [`Observable::StressXyTtcfLe`]: d sigma/ds is
/// the one-sided difference (sigma_eps - sigma)/eps of the companion path and the sample's own
/// path (which is the companion at eps = 0), one extra path per sample instead of the two of
/// a central difference. Its truncation, eps/2 <d^2 sigma/ds^2>, was measured at eps = 1e-5
/// as the paired difference to the central difference of the same samples (4000 canonical
/// starts of paper-fig5-t0): 1.6e-6 +- 0.6e-6 at t = 0.5 and 2.4e-6 +- 0.8e-6 at t = 1 in
/// X_LE, 0.19 and 0.15 of X_LE's standard error at the paper's 800,000 samples (8.4e-6,
/// 1.7e-5). At eps = 1e-6 it is ten times smaller (2 % of that error). A smaller eps buys
/// nothing more: the variance a contact event between the two paths adds grows like 1/eps
/// (per-sample spread of the difference to the central one 5e-5 at eps = 1e-5, 2.5e-4 at
/// 1e-6, against X_LE's own 1.5e-2 at t = 1: 3e-4 of its variance), and round-off,
/// eps_mach |sigma| / eps ~ 1e-12, stays far below both. Measured with `noneq run
/// paper-fig5-t0 --samples 4000` (per-sample X_LE at t = 0.5, 1) of both estimators, the
/// central one before this change; gated at eps = 1e-6 by
/// `ttcf::the_one_sided_strain_difference_is_within_its_truncation_bound` (measured there
/// 4.6e-8 +- 6.3e-8 against the bound 8.3e-7, 5 % of the paper-scale error).
pub const STRAIN_RESPONSE_TILT: f64 = 1e-6;

/// Which kind of system a scene simulates (for [`Observable::defined_for`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SystemKind {
    /// Granular spheres.
    Granular,
    /// A 1D oscillator.
    Oscillator,
}

impl Observable {
    /// True for the observables built on the start's information function (the path
    /// integrals and the TTCF estimates, which need Omega at the switch).
    pub fn needs_information(self) -> bool {
        self.needs_path_integrals() || self.ttcf_of().is_some()
    }

    /// True for the observables that need I along the whole path: the path loop then tracks
    /// I, int Lambda and Omega at every output time, and the identities are judged. A scene
    /// whose only information observables are TTCF estimates needs Omega at the switch only
    /// ([`crate::identities::information::AtSwitch`]); none costs nothing.
    pub fn needs_path_integrals(self) -> bool {
        matches!(
            self,
            Observable::Omega
                | Observable::IntContraction
                | Observable::IntOmega
                | Observable::IftWeight
                | Observable::OmegaWeighted
        )
    }

    /// True if the observable needs the tilted companion paths.
    pub fn needs_strain_response(self) -> bool {
        self == Observable::StressXyTtcfLe
    }

    /// For a TTCF estimate (Eq. (28)), the observable it estimates the mean of.
    pub fn ttcf_of(self) -> Option<Observable> {
        match self {
            Observable::StressXyTtcf | Observable::StressXyTtcfLe => Some(Observable::StressXy),
            Observable::EnergyTtcf => Some(Observable::Energy),
            _ => None,
        }
    }

    /// True if the observable is defined for systems of `kind`.
    pub fn defined_for(self, kind: SystemKind) -> bool {
        match self {
            Observable::Position | Observable::Momentum => kind == SystemKind::Oscillator,
            Observable::Rayleigh
            | Observable::StressXy
            | Observable::TiltDerivative
            | Observable::KineticTemperature
            | Observable::Contacts
            | Observable::Strain
            | Observable::GreenKuboViscosity => kind == SystemKind::Granular,
            _ => self.ttcf_of().is_none_or(|a| a.defined_for(kind)),
        }
    }

    /// The name used in scene files and results.
    pub fn name(self) -> String {
        serde_json::to_value(self)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_else(|| format!("{self:?}"))
    }
}

/// Models that evaluate the phase functions a scene can request.
pub trait Observe {
    /// The state.
    type Point;

    /// The value of `o` at (state, t), for the phase functions of the state itself; NaN for
    /// the observables of the information function (the recorder fills those).
    /// `out` receives one value per entry of `which`.
    fn observe(&self, s: &Self::Point, t: f64, which: &[Observable], out: &mut Vec<f64>);

    /// The point tilted affinely by the strain eps (x_i -> x_i + eps y_i, the image lattice
    /// at s + eps, momenta kept: the affine coordinates of docs/physics.md 3.1), or `None` for
    /// a model without a strain.
    fn tilted(&self, _s: &Self::Point, _eps: f64) -> Option<Self::Point> {
        None
    }

    /// The volume V of the cell (the factor beta V of the Green-Kubo integral (38)), or
    /// `None` for a model without one.
    fn volume(&self) -> Option<f64> {
        None
    }
}

impl<D: Dashpot, S: Shear, K: SpringLaw> Observe for Granular<D, S, K> {
    type Point = crate::granular::Configuration;

    fn observe(&self, s: &Self::Point, t: f64, which: &[Observable], out: &mut Vec<f64>) {
        let f = self.phase_functions_at(s, t);
        for o in which {
            out.push(match o {
                Observable::Energy => f.energy(),
                Observable::KineticEnergy => f.kinetic,
                Observable::PotentialEnergy => f.potential,
                Observable::Contraction => f.contraction,
                Observable::Rayleigh => f.rayleigh,
                Observable::StressXy => f.stress_xy,
                Observable::TiltDerivative => f.tilt_derivative,
                Observable::KineticTemperature => f.kinetic_temperature,
                Observable::Contacts => f.contacts as f64,
                Observable::Strain => s.strain,
                _ => f64::NAN,
            });
        }
    }

    fn tilted(&self, s: &Self::Point, eps: f64) -> Option<Self::Point> {
        use crate::dynamics::Model;
        let mut c = s.clone();
        for r in &mut c.r {
            r.x += eps * r.y;
        }
        c.strain += eps;
        self.wrap(&mut c);
        Some(c)
    }

    fn volume(&self) -> Option<f64> {
        Some(Granular::volume(self))
    }
}

impl<F: Friction, K: Well> Observe for Oscillator<F, K> {
    type Point = Phase1;

    fn observe(&self, s: &Phase1, t: f64, which: &[Observable], out: &mut Vec<f64>) {
        let kinetic = 0.5 * s.p * s.p / self.mass;
        let potential = self.well.energy(s.x, t);
        for o in which {
            out.push(match o {
                Observable::Energy => kinetic + potential,
                Observable::KineticEnergy => kinetic,
                Observable::PotentialEnergy => potential,
                Observable::Contraction => self.friction.derivative(s.p),
                Observable::Position => s.x,
                Observable::Momentum => s.p,
                _ => f64::NAN,
            });
        }
    }
}
