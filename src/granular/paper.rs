//! The paper's numerical setup (Sec. IV B; docs/physics.md Sec. 1), named once.

use super::neighbors::PairSearch;
use super::options::{Dashpot, Shear};
use super::{box_length, Granular, Material};

/// Number of particles N.
pub const N: usize = 18;
/// Volume fraction phi.
pub const VOLUME_FRACTION: f64 = 0.66;
/// m = d = k = 1.
pub const MATERIAL: Material = Material {
    mass: 1.0,
    diameter: 1.0,
    stiffness: 1.0,
};
/// The dashpot zeta = 0.00045 sqrt(m k) (head-on restitution e = 0.999001).
pub const ZETA: f64 = 0.00045;
/// Inverse temperature of the canonical start, 1/beta = 0.004 k d^2.
pub const BETA: f64 = 250.0;
/// Shear rate before the switch.
pub const GDOT0: f64 = 0.1;
/// Shear rate from t = 0 on.
pub const GDOT1: f64 = 0.2;
/// Leapfrog step.
pub const DT: f64 = 0.003;

/// The paper's N = 18 spheres at phi = 0.66 (L = 2.42610) with the given contact law and
/// shear, with the Verlet list (bitwise the all-pairs forces, and the faster search at this
/// N: benches/figures.rs).
pub fn system<D: Dashpot, S: Shear>(dashpot: D, shear: S) -> Granular<D, S> {
    Granular::new(
        N,
        box_length(N, VOLUME_FRACTION, MATERIAL.diameter),
        MATERIAL,
    )
    .with_search(PairSearch::VerletList)
    .with_dashpot(dashpot)
    .with_shear(shear)
}
