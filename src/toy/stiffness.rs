use serde::{Deserialize, Serialize};

/// A stiffness k(t) of a harmonic well: the protocol parameter of the Jarzynski equality.
pub trait Stiffness: Copy + Send + Sync {
    /// k at time t.
    fn at(&self, t: f64) -> f64;
    /// dk/dt at time t (enters dH/dt as the work rate k'(t) x^2 / 2).
    fn rate(&self, t: f64) -> f64;
}

/// A constant stiffness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConstantStiffness(pub f64);

impl Stiffness for ConstantStiffness {
    fn at(&self, _t: f64) -> f64 {
        self.0
    }
    fn rate(&self, _t: f64) -> f64 {
        0.0
    }
}

/// k(t) = k0 + (k1 - k0) min(t / duration, 1) for t >= 0 (k0 before): a linear ramp.
/// For a canonical start at k0, Delta F = (1/2beta) ln(k1/k0) (Jarzynski; paper Eq. (23)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StiffnessRamp {
    /// Initial stiffness.
    pub k0: f64,
    /// Final stiffness.
    pub k1: f64,
    /// Ramp duration.
    pub duration: f64,
}

impl Stiffness for StiffnessRamp {
    fn at(&self, t: f64) -> f64 {
        let s = (t / self.duration).clamp(0.0, 1.0);
        self.k0 + (self.k1 - self.k0) * s
    }
    fn rate(&self, t: f64) -> f64 {
        if (0.0..self.duration).contains(&t) {
            (self.k1 - self.k0) / self.duration
        } else {
            0.0
        }
    }
}
