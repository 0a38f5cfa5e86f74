use serde::{Deserialize, Serialize};

/// A friction force f(p) of a 1D particle.
pub trait Friction: Copy + Send + Sync {
    /// The force f(p).
    fn force(&self, p: f64) -> f64;
    /// df/dp, which is the phase-space contraction Lambda of the toy model.
    fn derivative(&self, p: f64) -> f64;
    /// The root p' of p' = c + h f(p') continuously connected to p' = c as h -> 0, or `None`
    /// if there is none (a conjugate friction with too large a step).
    fn solve_implicit(&self, c: f64, h: f64) -> Option<f64>;
    /// The conjugate friction (gamma -> -gamma).
    fn conjugate(&self) -> Self;
}

/// No friction: f = 0, Lambda = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoFriction;

impl Friction for NoFriction {
    fn force(&self, _p: f64) -> f64 {
        0.0
    }
    fn derivative(&self, _p: f64) -> f64 {
        0.0
    }
    fn solve_implicit(&self, c: f64, _h: f64) -> Option<f64> {
        Some(c)
    }
    fn conjugate(&self) -> Self {
        NoFriction
    }
}

/// Linear friction f = -gamma p (Lambda = -gamma).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearFriction(pub f64);

impl Friction for LinearFriction {
    fn force(&self, p: f64) -> f64 {
        -self.0 * p
    }
    fn derivative(&self, _p: f64) -> f64 {
        -self.0
    }
    /// p' = c / (1 + h gamma).
    fn solve_implicit(&self, c: f64, h: f64) -> Option<f64> {
        let denom = 1.0 + h * self.0;
        (denom > 0.0).then(|| c / denom)
    }
    fn conjugate(&self) -> Self {
        LinearFriction(-self.0)
    }
}

/// Cubic friction f = -gamma p^3 (Lambda = -3 gamma p^2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CubicFriction(pub f64);

/// Newton iterations allowed for the cubic implicit kick; quadratic convergence from
/// p' = c reaches round-off in < 10 steps whenever 3 h gamma p^2 = O(1).
const CUBIC_NEWTON_MAX_ITER: usize = 60;

impl Friction for CubicFriction {
    fn force(&self, p: f64) -> f64 {
        -self.0 * p * p * p
    }
    fn derivative(&self, p: f64) -> f64 {
        -3.0 * self.0 * p * p
    }
    /// Newton on g(p') = p' + h gamma p'^3 - c, started at p' = c.
    fn solve_implicit(&self, c: f64, h: f64) -> Option<f64> {
        let a = h * self.0;
        let mut p = c;
        for _ in 0..CUBIC_NEWTON_MAX_ITER {
            let g = p + a * p * p * p - c;
            let dg = 1.0 + 3.0 * a * p * p;
            if dg <= 0.0 {
                return None;
            }
            let next = p - g / dg;
            if next == p || (next - p).abs() <= 4.0 * f64::EPSILON * next.abs() {
                return Some(next);
            }
            p = next;
        }
        None
    }
    fn conjugate(&self) -> Self {
        CubicFriction(-self.0)
    }
}
