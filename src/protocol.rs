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

/// A stretch of constant shear rate: an autonomous dynamics, integrated stretch by stretch
/// between consecutive output times.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Shear rate during the segment.
    pub gdot: f64,
    /// The pieces between output times; each ends on an output time.
    pub stretches: Vec<Stretch>,
}

/// `steps` steps of `dt` from `start`; its end is an output time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stretch {
    /// Start time.
    pub start: f64,
    /// Number of steps.
    pub steps: u64,
    /// Step size: the stretch length over ceil(length / nominal dt), so never above the
    /// nominal dt and equal to it when the length is a multiple of it.
    pub dt: f64,
}

/// Relative slack below which a stretch length counts as a whole number of nominal steps
/// (absorbs the round-off of k * interval).
const WHOLE_STEPS_SLACK: f64 = 1e-9;

impl Segment {
    /// Total steps of the segment.
    pub fn steps(&self) -> u64 {
        self.stretches.iter().map(|s| s.steps).sum()
    }
}

/// The output grid: the times k * interval (k integer) inside (start, end), then end.
/// Grid times within `WHOLE_STEPS_SLACK` of a step of `dt` from `start`, or of `end`, are
/// taken as those.
fn stretches(start: f64, end: f64, dt: f64, interval: f64) -> Vec<Stretch> {
    let mut cuts = Vec::new();
    let first = (start / interval).floor() as i64 + 1;
    let mut k = first;
    loop {
        let t = k as f64 * interval;
        if t >= end - WHOLE_STEPS_SLACK * interval {
            break;
        }
        if t > start + WHOLE_STEPS_SLACK * interval {
            cuts.push(t);
        }
        k += 1;
    }
    cuts.push(end);
    let mut from = start;
    cuts.into_iter()
        .map(|to| {
            let len = to - from;
            let steps = ((len / dt) * (1.0 - WHOLE_STEPS_SLACK)).ceil().max(1.0) as u64;
            let s = Stretch {
                start: from,
                steps,
                dt: len / steps as f64,
            };
            from = to;
            s
        })
        .collect()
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

    /// The segments covering [-t0, duration] with nominal step `dt`, cut at the output
    /// times k * `interval`: the output grid does not depend on dt, and a step never
    /// straddles the switch at t = 0 or an output time.
    pub fn segments(&self, duration: f64, dt: f64, interval: f64) -> Vec<Segment> {
        let mut out = Vec::with_capacity(2);
        if self.t0 > 0.0 {
            out.push(Segment {
                gdot: self.gdot0,
                stretches: stretches(-self.t0, 0.0, dt, interval),
            });
        }
        if duration > 0.0 {
            out.push(Segment {
                gdot: self.gdot1,
                stretches: stretches(0.0, duration, dt, interval),
            });
        }
        out
    }
}

/// A protocol that can be run backwards: the time reverse of a path under the protocol
/// lambda(t), t in [0, T], is a path of the conjugate dynamics under lambda(T - t)
/// (docs/physics.md 3.4). Constant laws are their own reverse.
pub trait Reversible: Sized {
    /// The law lambda'(t) = lambda(T - t) for a run of length T. Only laws whose reverse is
    /// again a law of the same kind are reversible: a ramp reverses to the ramp back over the
    /// same duration, which is lambda(T - t) when the ramp lasts the whole run (the scene
    /// validation requires that).
    fn reversed(&self) -> Self;
}

impl Reversible for crate::granular::Material {
    fn reversed(&self) -> Self {
        *self
    }
}

/// k1 -> k0 over the same duration.
impl Reversible for crate::granular::options::SpringRamp {
    fn reversed(&self) -> Self {
        use crate::granular::options::SpringLaw;
        let end = crate::granular::Material {
            stiffness: self.k1,
            ..self.material()
        };
        crate::granular::options::SpringRamp::new(end, self.k0(), self.duration)
    }
}

impl Reversible for crate::toy::ConstantStiffness {
    fn reversed(&self) -> Self {
        *self
    }
}

/// k1 -> k0 over the same duration.
impl Reversible for crate::toy::StiffnessRamp {
    fn reversed(&self) -> Self {
        crate::toy::StiffnessRamp {
            k0: self.k1,
            k1: self.k0,
            duration: self.duration,
        }
    }
}
