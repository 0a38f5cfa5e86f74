//! One trajectory with its dissipation function, and the backward-history test, both run by
//! the crate's one path loop ([`crate::engine::path::run_path`]).

use super::information::{dissipation_function, Information, NoInformation};
use crate::dynamics::Model;
use crate::engine::path::{run_path, FixedSteps, LimitedSteps, PathPoint, Recorder};
use crate::error::SimError;
use crate::integrators::Integrator;
use crate::protocol::{Segment, Stretch};

/// An extra phase function integrated along the path (e.g. a work rate).
pub type Integrand<M> = dyn Fn(&<M as Model>::State, f64) -> f64 + Sync;

/// What [`trajectory`] records at each requested step.
#[derive(Debug, Clone, PartialEq)]
pub struct Path<S> {
    /// Recorded times t_k = t0 + n_k dt.
    pub times: Vec<f64>,
    /// Omega(t_k) = dI/dt - Lambda (Eq. (16)).
    pub omega: Vec<f64>,
    /// int_{t0}^{t_k} Omega from the end points: I(Gamma(t_k), t_k) - I(Gamma(t0), t0) - int Lambda.
    pub integral: Vec<f64>,
    /// int Omega by the trapezoid rule on the step lattice (for comparison; error O(dt^2)).
    pub integral_trapezoid: Vec<f64>,
    /// int Lambda by the trapezoid rule on the step lattice.
    pub contraction_integral: Vec<f64>,
    /// Trapezoid integrals of the extra integrands: `extras[j][k]`.
    pub extras: Vec<Vec<f64>>,
    /// State at the last recorded step.
    pub end: S,
}

/// The recorder behind [`trajectory`]: Omega after every step (for the trapezoid sum and
/// the extra integrands), the end-point integrals at the requested steps.
struct PathRecorder<'a, M: Model, I> {
    info: &'a I,
    extras: &'a [&'a Integrand<M>],
    record_start: bool,
    omega_prev: f64,
    extra_prev: Vec<f64>,
    int_omega: f64,
    int_extra: Vec<f64>,
    path: Path<M::State>,
}

impl<M: Model, I: Information<M>> Recorder<M> for PathRecorder<'_, M, I> {
    const PER_STEP: bool = true;

    fn after_step(
        &mut self,
        model: &M,
        s: &M::State,
        at: &PathPoint,
        dt: f64,
    ) -> Result<(), SimError> {
        let omega = dissipation_function(self.info, model, s, at.t);
        self.int_omega += 0.5 * dt * (self.omega_prev + omega);
        self.omega_prev = omega;
        for (j, f) in self.extras.iter().enumerate() {
            let e = f(s, at.t);
            self.int_extra[j] += 0.5 * dt * (self.extra_prev[j] + e);
            self.extra_prev[j] = e;
        }
        Ok(())
    }

    fn record(&mut self, model: &M, s: &M::State, at: &PathPoint) -> Result<(), SimError> {
        if at.step == 0 {
            self.omega_prev = dissipation_function(self.info, model, s, at.t);
            self.extra_prev = self.extras.iter().map(|f| f(s, at.t)).collect();
            if !self.record_start {
                return Ok(());
            }
        }
        let p = &mut self.path;
        p.times.push(at.t);
        p.omega.push(self.omega_prev);
        p.integral.push(at.int_omega);
        p.integral_trapezoid.push(self.int_omega);
        p.contraction_integral.push(at.int_lambda);
        for (j, v) in self.int_extra.iter().enumerate() {
            p.extras[j].push(*v);
        }
        Ok(())
    }
}

/// One segment of `dt`-steps from `t0` cut at the step counts `record` (sorted, > 0).
fn lattice(t0: f64, dt: f64, record: &[usize]) -> Vec<Segment> {
    let mut from = 0usize;
    let stretches = record
        .iter()
        .filter(|&&n| n > 0)
        .map(|&n| {
            let s = Stretch {
                start: t0 + from as f64 * dt,
                steps: (n - from) as u64,
                dt,
            };
            from = n;
            s
        })
        .collect();
    vec![Segment {
        gdot: f64::NAN,
        stretches,
    }]
}

/// Integrate `model` from `start` at time `t0` with steps `dt`, recording at the step
/// counts `record` (sorted, 0 allowed), and accumulate int Omega (paper Eq. (15)-(16)).
///
/// int Omega comes from the end points with int Lambda by the trapezoid rule on the step
/// lattice ([`crate::engine::path`] explains why that is exact for the leapfrog map up to
/// O(t dt^2 Lambda^3): gamma^3 dt^2 t / 12 for linear friction, 5e-7 at gamma = 0.5,
/// dt = 0.01, t = 5). The trapezoid sum of Omega itself (`integral_trapezoid`) has in
/// addition the O(dt^2) quadrature error of I.
///
/// # Errors
/// The integrator's error (a blow-up), or a non-finite state (`Model::check_finite`).
#[allow(clippy::too_many_arguments)]
pub fn trajectory<M, G, I>(
    model: &M,
    info: &I,
    integrator: &mut G,
    start: &M::State,
    t0: f64,
    dt: f64,
    record: &[usize],
    extras: &[&Integrand<M>],
) -> Result<Path<M::State>, SimError>
where
    M: Model + Clone,
    G: Integrator<M>,
    I: Information<M>,
{
    let n = record.len();
    let mut rec = PathRecorder {
        info,
        extras,
        record_start: record.first() == Some(&0),
        omega_prev: f64::NAN,
        extra_prev: Vec::new(),
        int_omega: 0.0,
        int_extra: vec![0.0; extras.len()],
        path: Path {
            times: Vec::with_capacity(n),
            omega: Vec::with_capacity(n),
            integral: Vec::with_capacity(n),
            integral_trapezoid: Vec::with_capacity(n),
            contraction_integral: Vec::with_capacity(n),
            extras: vec![Vec::with_capacity(n); extras.len()],
            end: start.clone(),
        },
    };
    let segments = lattice(t0, dt, record);
    if segments[0].stretches.is_empty() {
        // Only step 0 (or nothing) requested: the start itself, no step taken.
        if rec.record_start {
            let at = PathPoint {
                t: t0,
                step: 0,
                int_lambda: 0.0,
                int_omega: 0.0,
                info_rate: None,
                contraction: None,
            };
            Recorder::<M>::record(&mut rec, model, start, &at)?;
        }
        return Ok(rec.path);
    }
    let mut s = start.clone();
    run_path(
        |_| model.clone(),
        integrator,
        info,
        &FixedSteps,
        &segments,
        &mut s,
        &mut rec,
    )?;
    rec.path.end = s;
    Ok(rec.path)
}

/// Outcome of [`backward_history`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum History {
    /// The backward flow exists over the whole time.
    Exists,
    /// The backward flow escaped (blow-up) at about this backward time.
    EscapedAfter(f64),
}

/// Stops the backward flow once `escaped` says it runs away.
struct EscapeWatch<F>(F);

impl<M: Model, F: Fn(&M::State) -> bool> Recorder<M> for EscapeWatch<F> {
    const PER_STEP: bool = true;

    fn after_step(
        &mut self,
        _model: &M,
        s: &M::State,
        at: &PathPoint,
        _dt: f64,
    ) -> Result<(), SimError> {
        if (self.0)(s) {
            return Err(SimError::BlowUp {
                step: at.step,
                time: at.t,
                particle: 0,
                cause: "escaped: the conjugate flow runs to infinity".to_string(),
            });
        }
        Ok(())
    }

    fn record(&mut self, _model: &M, _s: &M::State, _at: &PathPoint) -> Result<(), SimError> {
        Ok(())
    }
}

/// Does Gamma have a past of length `t` under `model` (docs/physics.md Sec. 3 item 5)? The
/// backward flow is `time_reversal o (conjugate flow for t) o time_reversal` (the time
/// reverse of a path, momenta flipped, is a path of the conjugate dynamics), integrated
/// with `integrator` at step `min(dt, step_limit(state))` so that the steps shrink as the
/// conjugate (anti-dissipative) flow accelerates. The point has no history of length t
/// (the forward map of duration t does not reach it) if the integrator fails, the state
/// becomes non-finite, or `escaped(state)` says so (a bound beyond which the conjugate
/// flow provably runs to infinity in the remaining time; the caller states it).
/// The model is taken autonomous (the conjugate flow is started at time 0).
pub fn backward_history<M, G>(
    model: &M,
    integrator: &mut G,
    start: &M::State,
    t: f64,
    dt: f64,
    step_limit: impl Fn(&M::State) -> f64,
    escaped: impl Fn(&M::State) -> bool,
) -> History
where
    M: Model + Clone,
    G: Integrator<M>,
{
    let conj = model.conjugate();
    let mut s = model.time_reversal(start);
    let segments = one_stretch(t, dt);
    match run_path(
        |_| conj.clone(),
        integrator,
        &NoInformation,
        &LimitedSteps(step_limit),
        &segments,
        &mut s,
        &mut EscapeWatch(escaped),
    ) {
        Ok(_) => History::Exists,
        Err(SimError::BlowUp { time, .. } | SimError::NonFinite { time, .. }) => {
            History::EscapedAfter(time)
        }
    }
}

/// The interval [0, t] as one stretch of nominal step `dt` (for [`LimitedSteps`], which
/// clips its last step to land on t).
fn one_stretch(t: f64, dt: f64) -> Vec<Segment> {
    let steps = (t / dt).ceil().max(1.0) as u64;
    vec![Segment {
        gdot: f64::NAN,
        stretches: vec![Stretch {
            start: 0.0,
            steps,
            dt: t / steps as f64,
        }],
    }]
}

/// Collects int Omega at the stretch ends.
struct IntegralAt(Vec<f64>);

impl<M: Model> Recorder<M> for IntegralAt {
    fn record(&mut self, _model: &M, _s: &M::State, at: &PathPoint) -> Result<(), SimError> {
        if at.step > 0 {
            self.0.push(at.int_omega);
        }
        Ok(())
    }
}

/// int_0^{t_k} Omega at the times `times` (sorted, > 0) along a path integrated with
/// adaptive steps `min(dt, step_limit(state))`, clipped to land on each t_k: for flows
/// whose stiffness grows with the state (e.g. friction -gamma p^3 from a large p, where a
/// fixed step would be unstable). int Omega from the end points as in [`trajectory`], with
/// int Lambda by the trapezoid rule on the variable lattice (error O(h^2 Lambda'') per unit
/// time; no exact-Jacobian property is claimed, so use a high-order integrator such as RK4 and
/// a step small against 1/|Lambda|).
///
/// # Errors
/// The integrator's error, or a non-finite state.
pub fn integral_adaptive<M, G, I>(
    model: &M,
    info: &I,
    integrator: &mut G,
    start: &M::State,
    times: &[f64],
    dt: f64,
    step_limit: impl Fn(&M::State) -> f64,
) -> Result<Vec<f64>, SimError>
where
    M: Model + Clone,
    G: Integrator<M>,
    I: Information<M>,
{
    let mut from = 0.0;
    let stretches = times
        .iter()
        .map(|&to| {
            let steps = ((to - from) / dt).ceil().max(1.0) as u64;
            let s = Stretch {
                start: from,
                steps,
                dt: (to - from) / steps as f64,
            };
            from = to;
            s
        })
        .collect();
    let segments = [Segment {
        gdot: f64::NAN,
        stretches,
    }];
    let mut s = start.clone();
    let mut rec = IntegralAt(Vec::with_capacity(times.len()));
    run_path(
        |_| model.clone(),
        integrator,
        info,
        &LimitedSteps(|x: &M::State| dt.min(step_limit(x))),
        &segments,
        &mut s,
        &mut rec,
    )?;
    Ok(rec.0)
}
