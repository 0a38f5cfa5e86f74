//! Lees-Edwards boundary conditions as a displacement function plus a shift function
//! (the jax-md split).
//!
//! The cubic cell [0, L)^3 is periodic in x and z; the image of the cell above (y + L) is
//! displaced in x by the offset delta = s L, where s is the accumulated strain
//! (s(t) = int gdot dt, periodic with period 1). The peculiar momentum is continuous across
//! the boundary, so the shift changes positions only.

use nalgebra::Vector3;

/// The Lees-Edwards cell: edge length and current strain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeesEdwards {
    /// Edge length L of the cubic cell.
    pub length: f64,
    /// Accumulated strain s; the image offset is s L (only s mod 1 matters).
    pub strain: f64,
}

impl LeesEdwards {
    /// Minimum-image separation r_i - r_j: first the y image (which carries the x offset),
    /// then x and z. Valid for any (unwrapped) positions; the result lies in
    /// [-L/2, L/2]^3, so with L >= 2d at most one image of a pair is within contact.
    #[inline]
    pub fn displacement(&self, ri: &Vector3<f64>, rj: &Vector3<f64>) -> Vector3<f64> {
        let l = self.length;
        let mut d = ri - rj;
        let ny = (d.y / l).round();
        d.y -= ny * l;
        d.x -= ny * self.offset();
        d.x -= (d.x / l).round() * l;
        d.z -= (d.z / l).round() * l;
        d
    }

    /// x offset of the image of the cell above: s L reduced to [0, L).
    #[inline]
    pub fn offset(&self) -> f64 {
        self.strain.rem_euclid(1.0) * self.length
    }

    /// Bring a position back into the primary cell: crossing y = L moves x by -offset,
    /// crossing y = 0 moves it by +offset; then x and z wrap periodically.
    #[inline]
    pub fn shift(&self, r: &mut Vector3<f64>) {
        let l = self.length;
        let ny = (r.y / l).floor();
        r.y -= ny * l;
        r.x -= ny * self.offset();
        r.x = r.x.rem_euclid(l);
        r.z = r.z.rem_euclid(l);
        // rem_euclid can return l itself for tiny negative inputs; keep the half-open cell.
        for c in r.iter_mut() {
            if *c >= l {
                *c -= l;
            }
        }
    }
}
