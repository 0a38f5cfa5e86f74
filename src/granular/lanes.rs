//! The lane type of the pair kernel: `f64` for one trajectory, or L replicas side by side
//! (simba's `AutoF64x2`, `AutoF64x4`, `AutoF64x8`: `[f64; L]` with lane-wise IEEE
//! operations that the compiler turns into SSE2/AVX2/AVX-512 instructions). The kernel
//! (contact.rs, the minimum image in lees_edwards.rs, the drift and the implicit kick in
//! mod.rs) is written once over [`Lanes`]; with `f64` it is the scalar path itself. A test
//! such as `r < d` is a lane mask (`T::SimdBool`, `bool` for `f64`), applied by [`select3`]
//! and `SimdValue::select`, so every lane sees exactly the operations of the scalar path and
//! none depends on its lane-mates.

use nalgebra::Vector3;
use simba::simd::SimdRealField;

/// A lane type of the kernel: f64 itself or a SIMD vector of f64 lanes.
pub trait Lanes: SimdRealField<Element = f64> + Copy {}

impl<T: SimdRealField<Element = f64> + Copy> Lanes for T {}

/// Lane-wise `if mask { a } else { b }` of a vector.
#[inline(always)]
pub fn select3<T: Lanes>(mask: T::SimdBool, a: Vector3<T>, b: Vector3<T>) -> Vector3<T> {
    Vector3::new(
        a.x.select(mask, b.x),
        a.y.select(mask, b.y),
        a.z.select(mask, b.z),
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
