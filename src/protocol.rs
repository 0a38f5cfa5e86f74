//! Shear-rate schedules: the paper's case (37), gdot0 for -t0 <= t < 0, then gdot1 for
//! t >= 0. Each stretch of constant rate is an autonomous dynamics (iL0, iL1); a run is a
//! sequence of [`Segment`]s, and the integrator's cache is reset at each switch.

use serde::{Deserialize, Serialize};

/// gdot0 on [-t0, 0), gdot1 on [0, duration].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShearSchedule {
    /// Shear rate before the switch.
    #[serde(default)]
    pub gdot0: f64,
    /// Length t0 of the first stretch (0: start directly with gdot1).
    #[serde(default)]
    pub t0: f64,
    /// Shear rate from t = 0 on.
    #[serde(default)]
    pub gdot1: f64,
}

/// A stretch of constant shear rate, integrated with `steps` steps of `dt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start time.
    pub start: f64,
    /// Number of steps.
    pub steps: u64,
    /// Step size (the scene's dt, or t0 / ceil(t0/dt) before the switch so that the switch
    /// falls on a step boundary).
    pub dt: f64,
    /// Shear rate during the segment.
    pub gdot: f64,
}

impl ShearSchedule {
    /// No shear at all.
    pub const NONE: ShearSchedule = ShearSchedule {
        gdot0: 0.0,
        t0: 0.0,
        gdot1: 0.0,
    };

    /// True if every rate is zero (the scene then runs the unsheared model).
    pub fn is_unsheared(&self) -> bool {
        self.gdot1 == 0.0 && (self.t0 == 0.0 || self.gdot0 == 0.0)
    }

    /// The segments covering [-t0, duration] with nominal step `dt`.
    pub fn segments(&self, duration: f64, dt: f64) -> Vec<Segment> {
        let mut out = Vec::with_capacity(2);
        if self.t0 > 0.0 {
            let steps = (self.t0 / dt).ceil() as u64;
            out.push(Segment {
                start: -self.t0,
                steps,
                dt: self.t0 / steps as f64,
                gdot: self.gdot0,
            });
        }
        out.push(Segment {
            start: 0.0,
            steps: (duration / dt).round() as u64,
            dt,
            gdot: self.gdot1,
        });
        out
    }
}
