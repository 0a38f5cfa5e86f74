//! The pair kernel: linear spring-dashpot normal contact (paper Eqs. (30)-(33)).
//!
//! ```text
//! F_ij^el  = k (d - r) rhat                 for r < d
//! F_ij^vis = -zeta (g_ij . rhat) rhat       for r < d,   g_ij = (p_i - p_j)/m + gdot y_ij xhat
//! ```
//!
//! The kernel is a pure function of one pair's separation and relative velocity with no
//! shared state, so an ensemble can later evaluate it with replicas in SIMD lanes (the
//! contact test `r < d` becomes a lane mask) without touching the physics.

use nalgebra::Vector3;

/// Geometry of one touching pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactGeometry {
    /// Unit normal rhat = r_ij / r (the zero vector if r = 0 exactly).
    pub normal: Vector3<f64>,
    /// Overlap d - r > 0.
    pub overlap: f64,
}

/// The contact geometry of a pair at minimum-image separation `rij`, or `None` if the
/// spheres do not touch (r >= d). At r = 0 the normal is undefined; it is set to zero, so
/// the force stays finite (zero, the average over directions) instead of NaN. Centres
/// closer than 1.5e-154, where r^2 is subnormal or underflows to 0, still get the unit
/// normal of their direction (`tiny_normal`; tests/stability.rs).
#[inline]
pub fn contact_geometry(rij: &Vector3<f64>, diameter: f64) -> Option<ContactGeometry> {
    let r2 = rij.norm_squared();
    if r2 >= diameter * diameter {
        return None;
    }
    let r = r2.sqrt();
    // One division instead of three.
    let normal = if r2 >= f64::MIN_POSITIVE {
        rij * (1.0 / r)
    } else {
        tiny_normal(rij)
    };
    Some(ContactGeometry {
        normal,
        overlap: diameter - r,
    })
}

/// The unit normal of a separation too small for r^2: below 1.5e-154 r^2 is subnormal or 0
/// and loses the digits of the direction (about 1e-4 relative at 1e-160; below 1.5e-162 a
/// zero normal, i.e. no force where k d is due). Rescaled by 2^600 first (exact, a power of
/// two); zero only for coincident centres.
#[cold]
fn tiny_normal(rij: &Vector3<f64>) -> Vector3<f64> {
    let scaled = rij * 2f64.powi(600);
    let r = scaled.norm();
    if r > 0.0 {
        scaled * (1.0 / r)
    } else {
        Vector3::zeros()
    }
}

/// Elastic force on i from j: k (d - r) rhat (Eq. (31) with f(x) = k x).
#[inline]
pub fn elastic_force(c: &ContactGeometry, stiffness: f64) -> Vector3<f64> {
    c.normal * (stiffness * c.overlap)
}

/// Normal relative velocity g_ij . rhat.
#[inline]
pub fn normal_velocity(c: &ContactGeometry, gij: &Vector3<f64>) -> f64 {
    gij.dot(&c.normal)
}

/// Viscous force on i from j: -zeta (g_ij . rhat) rhat (Eq. (32)).
#[inline]
pub fn viscous_force(c: &ContactGeometry, gij: &Vector3<f64>, zeta: f64) -> Vector3<f64> {
    c.normal * (-zeta * normal_velocity(c, gij))
}

/// Pair potential k (d - r)^2 / 2.
#[inline]
pub fn pair_energy(c: &ContactGeometry, stiffness: f64) -> f64 {
    0.5 * stiffness * c.overlap * c.overlap
}
