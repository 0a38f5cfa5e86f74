//! The pair kernel: linear spring-dashpot normal contact (paper Eqs. (30)-(33)).
//!
//! ```text
//! F_ij^el  = k (d - r) rhat                 for r < d
//! F_ij^vis = -zeta (g_ij . rhat) rhat       for r < d,   g_ij = (p_i - p_j)/m + gdot y_ij xhat
//! ```
//!
//! The kernel is a pure function of one pair's separation and relative velocity with no
//! shared state, generic over the lane type ([`super::lanes::Lanes`]): `f64` for one
//! trajectory, or replicas in SIMD lanes ([`super::batch`]), where the contact test `r < d`
//! is a lane mask ([`touching`]).

use super::lanes::{extract3, replace3, Lanes};
use nalgebra::Vector3;
use simba::simd::SimdBool;

/// Geometry of one touching pair (`T = f64`), or of one pair in each of a batch's lanes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactGeometry<T = f64> {
    /// Unit normal rhat = r_ij / r (the zero vector if r = 0 exactly).
    pub normal: Vector3<T>,
    /// Overlap d - r > 0.
    pub overlap: T,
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
    Some(pair_geometry(rij, r2, diameter))
}

/// The contact test r^2 < d^2 of [`contact_geometry`] as a lane mask (NaN: no contact).
#[inline(always)]
pub fn touching<T: Lanes>(r2: T, diameter: f64) -> T::SimdBool {
    r2.simd_lt(T::splat(diameter * diameter))
}

/// Normal and overlap d - r of a pair at separation `rij` with r^2 = `r2` (computed in
/// every lane; a lane that does not touch is masked by [`touching`]). One division instead
/// of three; lanes with r^2 below the smallest normal float (or NaN) take `tiny_normal`, one
/// lane at a time (rare).
#[inline(always)]
pub fn pair_geometry<T: Lanes>(rij: &Vector3<T>, r2: T, diameter: f64) -> ContactGeometry<T> {
    let r = r2.simd_sqrt();
    let mut normal = rij * (T::one() / r);
    let tiny = !r2.simd_ge(T::splat(f64::MIN_POSITIVE));
    if tiny.bitmask() != 0 {
        for k in 0..T::LANES {
            if tiny.bitmask() & (1 << k) != 0 {
                replace3(&mut normal, k, tiny_normal(&extract3(rij, k)));
            }
        }
    }
    ContactGeometry {
        normal,
        overlap: T::splat(diameter) - r,
    }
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
#[inline(always)]
pub fn elastic_force<T: Lanes>(c: &ContactGeometry<T>, stiffness: f64) -> Vector3<T> {
    c.normal * (T::splat(stiffness) * c.overlap)
}

/// Normal relative velocity g_ij . rhat.
#[inline(always)]
pub fn normal_velocity<T: Lanes>(c: &ContactGeometry<T>, gij: &Vector3<T>) -> T {
    gij.dot(&c.normal)
}

/// Viscous force on i from j: -zeta (g_ij . rhat) rhat (Eq. (32)).
#[inline(always)]
pub fn viscous_force<T: Lanes>(c: &ContactGeometry<T>, gij: &Vector3<T>, zeta: f64) -> Vector3<T> {
    c.normal * (T::splat(-zeta) * normal_velocity(c, gij))
}

/// Pair potential k (d - r)^2 / 2.
#[inline]
pub fn pair_energy(c: &ContactGeometry, stiffness: f64) -> f64 {
    0.5 * stiffness * c.overlap * c.overlap
}
