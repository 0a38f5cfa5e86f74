use serde::{Deserialize, Serialize};

/// A stiffness k(t) of a harmonic well: the protocol parameter of the Jarzynski equality.
pub trait Stiffness: Copy + Send + Sync {
    /// k at time t.
    fn at(&self, t: f64) -> f64;
    /// dk/dt at time t (enters dH/dt as the work rate k'(t) (x - c)^2 / 2).
    fn rate(&self, t: f64) -> f64;
    /// Centre c(t) of the well, H = p^2/2m + k (x - c)^2 / 2 (0 unless the trap moves).
    fn center(&self, _t: f64) -> f64 {
        0.0
    }
    /// dc/dt (enters dH/dt as the work rate -k (x - c) c').
    fn center_rate(&self, _t: f64) -> f64 {
        0.0
    }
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

/// A trap of constant stiffness k whose centre moves linearly from `from` to `to` over
/// `duration` (c = from before t = 0, c = to after): the feedback protocol of the
/// measurement test (paper App. C). Translating the well leaves the partition function
/// unchanged, so Delta F = 0 for any centre path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CenterRamp {
    /// Stiffness.
    pub k: f64,
    /// Initial centre.
    pub from: f64,
    /// Final centre.
    pub to: f64,
    /// Duration of the move (> 0).
    pub duration: f64,
}

impl Stiffness for CenterRamp {
    fn at(&self, _t: f64) -> f64 {
        self.k
    }
    fn rate(&self, _t: f64) -> f64 {
        0.0
    }
    fn center(&self, t: f64) -> f64 {
        let s = (t / self.duration).clamp(0.0, 1.0);
        self.from + (self.to - self.from) * s
    }
    fn center_rate(&self, t: f64) -> f64 {
        if (0.0..self.duration).contains(&t) {
            (self.to - self.from) / self.duration
        } else {
            0.0
        }
    }
}
