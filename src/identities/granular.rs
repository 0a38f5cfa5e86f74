//! The granular system's information function for a canonical start, with the exact rate.
//!
//! For rho_0 = e^{-beta H}/Z (paper Eq. (21) \[eq:rho_eq\]) I = beta H, and along the SLLOD
//! flow dI/dt = beta dH/dt = beta (-2R - gdot V sigma_xy) exactly (PHYSICS.md Sec. 2;
//! tests/energy_balance.rs), so Omega = Omega_eq of Eq. (41) without the finite difference
//! the paper uses (dtau = 1e-5).

use super::path::Information;
use crate::granular::options::{Dashpot, Shear};
use crate::granular::{Configuration, Granular};

/// I = beta H for the granular system.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanonicalGranular(pub f64);

impl<D: Dashpot, S: Shear> Information<Granular<D, S>> for CanonicalGranular {
    fn value(&self, model: &Granular<D, S>, s: &Configuration, _t: f64) -> f64 {
        self.0 * model.phase_functions(s).energy()
    }

    /// beta (-2R - gdot V sigma_xy), Eq. (41).
    fn rate(&self, model: &Granular<D, S>, s: &Configuration, _t: f64) -> f64 {
        self.0 * model.phase_functions(s).energy_rate()
    }
}
