use serde::{Deserialize, Serialize};

/// A harmonic well U(x, t) = k(t) (x - c(t))^2 / 2 with stiffness k(t) and centre c(t): the
/// protocol of the Jarzynski equality (a stiffness ramp) or of a feedback move (a moving
/// centre).
pub trait Well: Copy + Send + Sync {
    /// Stiffness k at time t.
    fn stiffness(&self, t: f64) -> f64;
    /// dk/dt at time t.
    fn stiffness_derivative(&self, t: f64) -> f64;
    /// Centre c(t) of the well (0 unless the trap moves).
    fn center(&self, _t: f64) -> f64 {
        0.0
    }
    /// dc/dt.
    fn center_velocity(&self, _t: f64) -> f64 {
        0.0
    }

    /// U(x, t) = k (x - c)^2 / 2.
    #[inline]
    fn energy(&self, x: f64, t: f64) -> f64 {
        let dx = x - self.center(t);
        0.5 * self.stiffness(t) * dx * dx
    }

    /// -dU/dx = -k (x - c).
    #[inline]
    fn force(&self, x: f64, t: f64) -> f64 {
        -self.stiffness(t) * (x - self.center(t))
    }

    /// dU/dt at fixed x, the protocol's work rate: k'(t) (x - c)^2 / 2 - k (x - c) c'(t).
    #[inline]
    fn work_rate(&self, x: f64, t: f64) -> f64 {
        let dx = x - self.center(t);
        0.5 * self.stiffness_derivative(t) * dx * dx
            - self.stiffness(t) * dx * self.center_velocity(t)
    }
}

/// A constant stiffness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConstantStiffness(pub f64);

impl Well for ConstantStiffness {
    fn stiffness(&self, _t: f64) -> f64 {
        self.0
    }
    fn stiffness_derivative(&self, _t: f64) -> f64 {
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

impl Well for StiffnessRamp {
    fn stiffness(&self, t: f64) -> f64 {
        let s = (t / self.duration).clamp(0.0, 1.0);
        self.k0 + (self.k1 - self.k0) * s
    }
    fn stiffness_derivative(&self, t: f64) -> f64 {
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

impl Well for CenterRamp {
    fn stiffness(&self, _t: f64) -> f64 {
        self.k
    }
    fn stiffness_derivative(&self, _t: f64) -> f64 {
        0.0
    }
    fn center(&self, t: f64) -> f64 {
        let s = (t / self.duration).clamp(0.0, 1.0);
        self.from + (self.to - self.from) * s
    }
    fn center_velocity(&self, t: f64) -> f64 {
        if (0.0..self.duration).contains(&t) {
            (self.to - self.from) / self.duration
        } else {
            0.0
        }
    }
}
