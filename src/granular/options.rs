//! Compile-time physics options of the granular model: the dashpot, the shear and the
//! spring law. A scene without a dashpot, without shear or with a constant spring is
//! compiled with [`Elastic`], [`NoShear`] or [`Material`] itself, whose constants fold away
//! in the hot loop.

use super::Material;
use serde::{Deserialize, Serialize};

/// The viscous part of the contact law.
pub trait Dashpot: Copy + Send + Sync + std::fmt::Debug + PartialEq + 'static {
    /// True if the contact force depends on the relative velocity.
    const ACTIVE: bool;
    /// The dashpot constant zeta (0 when inactive).
    fn zeta(&self) -> f64;
    /// The conjugate dashpot, zeta -> -zeta.
    fn conjugate(&self) -> Self;
}

/// No dashpot: elastic contacts, Lambda = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Elastic;

impl Dashpot for Elastic {
    const ACTIVE: bool = false;
    #[inline]
    fn zeta(&self) -> f64 {
        0.0
    }
    fn conjugate(&self) -> Self {
        Elastic
    }
}

/// Linear dashpot with constant zeta (Eq. (33)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearDashpot {
    /// The viscous constant zeta.
    pub zeta: f64,
}

impl Dashpot for LinearDashpot {
    const ACTIVE: bool = true;
    #[inline]
    fn zeta(&self) -> f64 {
        self.zeta
    }
    fn conjugate(&self) -> Self {
        LinearDashpot { zeta: -self.zeta }
    }
}

/// The imposed shear: a constant rate gdot in the SLLOD equations (Eq. (29)). A schedule of
/// rates (gdot0 then gdot1) is a sequence of such autonomous dynamics, see
/// [`crate::protocol::ShearSchedule`].
pub trait Shear: Copy + Send + Sync + std::fmt::Debug + PartialEq + 'static {
    /// The shear rate gdot.
    fn gdot(&self) -> f64;
    /// The conjugate shear, gdot -> -gdot.
    fn conjugate(&self) -> Self;
}

/// No shear: plain periodic box, gdot = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoShear;

impl Shear for NoShear {
    #[inline]
    fn gdot(&self) -> f64 {
        0.0
    }
    fn conjugate(&self) -> Self {
        NoShear
    }
}

/// Constant shear rate gdot with Lees-Edwards boundaries.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sheared {
    /// The shear rate gdot.
    pub gdot: f64,
}

impl Shear for Sheared {
    #[inline]
    fn gdot(&self) -> f64 {
        self.gdot
    }
    fn conjugate(&self) -> Self {
        Sheared { gdot: -self.gdot }
    }
}

/// The spring constant k(t) of the contact law F_el = k(t) (d - r) rhat: a protocol
/// parameter of H(Gamma, k(t)) = K + k(t) sum_pairs (d - r)^2 / 2 (docs/physics.md 3.5: a stiffness
/// ramp is a Jarzynski protocol). The law occupies the `material` slot of
/// [`super::Granular`]: it carries the mass and the diameter, and [`Material`] itself is the
/// constant law (k = `stiffness`), so `Granular<D, S>` is the unramped model.
pub trait SpringLaw: Copy + Send + Sync + std::fmt::Debug + PartialEq + 'static {
    /// False for a constant stiffness: the work rate (k'/k) U_el is then 0 without a sum.
    const RAMPED: bool;
    /// Mass, diameter and the stiffness at t = 0 (the stiffness a canonical start uses).
    fn material(&self) -> Material;
    /// k(t).
    fn stiffness(&self, t: f64) -> f64;
    /// dk/dt at t (for a piecewise-linear law, the slope of the piece starting at t).
    fn stiffness_derivative(&self, t: f64) -> f64;
}

/// The constant spring law: k = `stiffness` at all times (zero cost: `Granular<D, S>`).
impl SpringLaw for Material {
    const RAMPED: bool = false;
    #[inline]
    fn material(&self) -> Material {
        *self
    }
    #[inline]
    fn stiffness(&self, _t: f64) -> f64 {
        self.stiffness
    }
    #[inline]
    fn stiffness_derivative(&self, _t: f64) -> f64 {
        0.0
    }
}

/// The constant spring law by its protocol name: the material itself.
pub type ConstantSpring = Material;

/// Linear stiffness ramp k(t) = k0 + (k1 - k0) min(max(t, 0) / duration, 1), with
/// k0 = `material.stiffness`: k0 before t = 0, k1 after `duration`, slope
/// (k1 - k0)/duration on [0, duration) and 0 elsewhere.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpringRamp {
    /// Mass, diameter and the initial stiffness k0.
    pub material: Material,
    /// Final stiffness k1.
    pub k1: f64,
    /// Ramp duration tau > 0.
    pub duration: f64,
}

impl SpringRamp {
    /// The ramp k0 = `material.stiffness` -> `k1` over `duration`.
    ///
    /// # Panics
    /// If `duration <= 0` or a stiffness is not positive.
    pub fn new(material: Material, k1: f64, duration: f64) -> Self {
        assert!(duration > 0.0, "ramp duration must be positive");
        assert!(
            material.stiffness > 0.0 && k1 > 0.0,
            "stiffnesses must be positive"
        );
        Self {
            material,
            k1,
            duration,
        }
    }

    /// Initial stiffness k0.
    pub fn k0(&self) -> f64 {
        self.material.stiffness
    }
}

impl SpringLaw for SpringRamp {
    const RAMPED: bool = true;
    #[inline]
    fn material(&self) -> Material {
        self.material
    }
    #[inline]
    fn stiffness(&self, t: f64) -> f64 {
        let f = (t / self.duration).clamp(0.0, 1.0);
        self.k0() + (self.k1 - self.k0()) * f
    }
    #[inline]
    fn stiffness_derivative(&self, t: f64) -> f64 {
        if (0.0..self.duration).contains(&t) {
            (self.k1 - self.k0()) / self.duration
        } else {
            0.0
        }
    }
}
