//! Compile-time physics options of the granular model: the dashpot and the shear.
//! A scene without a dashpot or without shear is compiled with [`Elastic`] or
//! [`NoShear`], whose constants fold away in the hot loop.

use serde::{Deserialize, Serialize};

/// The viscous part of the contact law.
pub trait Dashpot: Copy + Send + Sync + std::fmt::Debug {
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
pub trait Shear: Copy + Send + Sync + std::fmt::Debug {
    /// The shear rate gdot.
    fn rate(&self) -> f64;
    /// The conjugate shear, gdot -> -gdot.
    fn conjugate(&self) -> Self;
}

/// No shear: plain periodic box, gdot = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoShear;

impl Shear for NoShear {
    #[inline]
    fn rate(&self) -> f64 {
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
    pub rate: f64,
}

impl Shear for Sheared {
    #[inline]
    fn rate(&self) -> f64 {
        self.rate
    }
    fn conjugate(&self) -> Self {
        Sheared { rate: -self.rate }
    }
}
