//! Lees-Edwards boundary conditions as a displacement function plus a shift function
//! (the jax-md split).
//!
//! The cubic cell [0, L)^3 is periodic in x and z; the image of the cell above (y + L) is
//! displaced in x by the offset delta = s L, where s is the accumulated strain
//! (s(t) = int gdot dt, periodic with period 1). The peculiar momentum is continuous across
//! the boundary, so the shift changes positions only.

use super::lanes::Lanes;
use nalgebra::Vector3;

/// The Lees-Edwards cell: edge length and current strain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeesEdwards {
    /// Edge length L of the cubic cell.
    pub length: f64,
    /// Accumulated strain s; the image offset is s L (only s mod 1 matters).
    pub strain: f64,
    /// s L reduced to [0, L), computed once.
    offset: f64,
    /// 1 / L, computed once.
    inverse_length: f64,
}

/// 1.5 * 2^52: for |y| < 2^51, (y + ROUND_MAGIC) - ROUND_MAGIC is y rounded to the nearest
/// integer, ties to even (the sum lands on the grid of spacing 1, and ROUND_MAGIC is even).
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// Image index of a separation component x in units of the edge, `x_over_l` = x / L: the
/// nearest integer, ties to even, without a branch or a libm call (x86-64 without SSE4.1
/// has no rounding instruction; a `round` call would also stop the partner loops from
/// vectorising). Exactly odd (index(-y) = -index(y)), so the minimum-image separation is
/// exactly antisymmetric. A tie (|x| = L/2) picks either image at distance L/2 from the
/// other, which is never a contact for L >= 2d. Exact for |y| < 2^51, i.e. for positions
/// unwrapped by fewer than ~10^15 cells; NaN stays NaN.
#[inline(always)]
pub(crate) fn image_index<T: Lanes>(x_over_l: T) -> T {
    let magic = T::splat(ROUND_MAGIC);
    (x_over_l + magic) - magic
}

/// The minimum image of a separation `d` = r_i - r_j in a cell of edge `length`
/// (`inverse_length` = 1/L) whose image above is displaced by `offset` in x, in every lane
/// (each lane its own offset, i.e. its own strain): first the y image (which carries the
/// x offset), then x and z. The one formula of [`LeesEdwards::displacement`] and of the
/// batch ([`super::batch`]).
#[inline(always)]
pub fn minimum_image<T: Lanes>(
    mut d: Vector3<T>,
    length: f64,
    inverse_length: f64,
    offset: T,
) -> Vector3<T> {
    let (l, inv) = (T::splat(length), T::splat(inverse_length));
    let ny = image_index(d.y * inv);
    d.y -= ny * l;
    d.x -= ny * offset;
    let nx = image_index(d.x * inv);
    d.x -= nx * l;
    let nz = image_index(d.z * inv);
    d.z -= nz * l;
    d
}

impl LeesEdwards {
    /// The cell of edge `length` at accumulated strain `strain`.
    pub fn new(length: f64, strain: f64) -> Self {
        LeesEdwards {
            length,
            strain,
            offset: strain.rem_euclid(1.0) * length,
            inverse_length: 1.0 / length,
        }
    }

    /// Minimum-image separation r_i - r_j: first the y image (which carries the x offset),
    /// then x and z. Valid for any (unwrapped) positions; the result lies in
    /// [-L/2, L/2]^3, so with L >= 2d at most one image of a pair is within contact.
    #[inline]
    pub fn displacement(&self, ri: &Vector3<f64>, rj: &Vector3<f64>) -> Vector3<f64> {
        minimum_image(ri - rj, self.length, self.inverse_length, self.offset)
    }

    /// 1 / L.
    #[inline]
    pub fn inverse_length(&self) -> f64 {
        self.inverse_length
    }

    /// x offset of the image of the cell above: s L reduced to [0, L).
    #[inline]
    pub fn offset(&self) -> f64 {
        self.offset
    }

    /// Bring a position back into the primary cell: crossing y = L moves x by -offset,
    /// crossing y = 0 moves it by +offset; then x and z wrap periodically.
    #[inline]
    pub fn shift(&self, r: &mut Vector3<f64>) {
        let l = self.length;
        if !(0.0..l).contains(&r.y) {
            let ny = (r.y / l).floor();
            r.y -= ny * l;
            r.x -= ny * self.offset;
        }
        for c in r.iter_mut() {
            if !(0.0..l).contains(c) {
                *c = c.rem_euclid(l);
                // rem_euclid can return l itself for tiny negative inputs; keep the
                // half-open cell.
                if *c >= l {
                    *c -= l;
                }
            }
        }
    }
}
