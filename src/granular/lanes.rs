//! The lane type of the pair kernel: `f64` for one trajectory, or L replicas side by side
//! (simba's `AutoF64x2`, `AutoF64x4`, `AutoF64x8`: `[f64; L]` with lane-wise IEEE
//! operations that the compiler turns into SSE2/AVX2/AVX-512 instructions). The kernel
//! (contact.rs, the minimum image in lees_edwards.rs, the drift and the implicit kick in
//! mod.rs) is written once over [`Lanes`]; with `f64` it is the scalar path itself. A test
//! such as `r < d` is a lane mask (`T::SimdBool`, `bool` for `f64`), applied by
//! [`Lanes::blend`] and [`select3`], so every lane sees exactly the operations of the scalar path and
//! none depends on its lane-mates.

use nalgebra::Vector3;
use simba::simd::{AutoSimd, SimdRealField};

/// A lane type of the kernel: f64 itself or a SIMD vector of f64 lanes.
pub trait Lanes: SimdRealField<Element = f64> + Copy {
    /// Lane-wise `if mask { a } else { b }`, without a branch per lane (simba's `select`
    /// on `AutoSimd` is a branch per lane, where the measured batch step spent a fifth of
    /// its time).
    fn blend(mask: Self::SimdBool, a: Self, b: Self) -> Self;
}

impl Lanes for f64 {
    #[inline(always)]
    fn blend(mask: bool, a: f64, b: f64) -> f64 {
        if mask {
            a
        } else {
            b
        }
    }
}

/// [`Lanes`] for `AutoSimd<[f64; L]>`: the blend by bit masks (all ones where the lane's
/// mask is true), which compiles to vector and/andnot/or or a blend instruction.
macro_rules! auto_lanes {
    ($($lanes:literal),*) => {$(
        impl Lanes for AutoSimd<[f64; $lanes]> {
            #[inline(always)]
            fn blend(mask: AutoSimd<[bool; $lanes]>, a: Self, b: Self) -> Self {
                AutoSimd(std::array::from_fn(|k| {
                    let m = u64::from(mask.0[k]).wrapping_neg();
                    f64::from_bits((a.0[k].to_bits() & m) | (b.0[k].to_bits() & !m))
                }))
            }
        }
    )*};
}

auto_lanes!(2, 4, 8);

/// Lane-wise `if mask { a } else { b }` of a vector.
#[inline(always)]
pub fn select3<T: Lanes>(mask: T::SimdBool, a: Vector3<T>, b: Vector3<T>) -> Vector3<T> {
    Vector3::new(
        T::blend(mask, a.x, b.x),
        T::blend(mask, a.y, b.y),
        T::blend(mask, a.z, b.z),
    )
}

/// Lane `k` of a vector of lanes.
#[inline(always)]
pub fn extract3<T: Lanes>(v: &Vector3<T>, k: usize) -> Vector3<f64> {
    Vector3::new(v.x.extract(k), v.y.extract(k), v.z.extract(k))
}

/// Overwrite lane `k` of a vector of lanes.
#[inline(always)]
pub fn replace3<T: Lanes>(v: &mut Vector3<T>, k: usize, x: Vector3<f64>) {
    v.x.replace(k, x.x);
    v.y.replace(k, x.y);
    v.z.replace(k, x.z);
}
