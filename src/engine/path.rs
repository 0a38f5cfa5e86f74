//! The path loop: the only code in the crate that steps a model along a path.
//!
//! [`run_path`] integrates one phase point through a schedule of [`Segment`]s (stretches of
//! constant dynamics between output times, see [`crate::protocol::ShearSchedule::segments`]),
//! owns the step counter, checks every step for non-finite values, accumulates the
//! contraction integral int Lambda and the end-point int Omega for an information function
//! I, and feeds a [`Recorder`] at every output time (and, if the recorder asks for it, after
//! every step). The scene runner, the identities API and the tests all run through it.
//!
//! int Omega comes from the end points (docs/physics.md 3.7(a)):
//!
//! ```text
//! int_{t_a}^{t} Omega = I(Gamma(t), t) - I(Gamma(t_a), t_a) - int_{t_a}^{t} Lambda dt,
//! ```
//!
//! with int Lambda by the trapezoid rule on the step lattice. That rule is the one consistent
//! with the leapfrog: one step's Jacobian log-determinant is
//! `ln det(1 + h Lambda_n) - ln det(1 - h Lambda_{n+1}) = h (Lambda_n + Lambda_{n+1}) + O(h^3 Lambda^3)`
//! (h = dt/2; tests/jacobian.rs), so int Omega is exact for the discrete map up to
//! O(t dt^2 Lambda^3), whatever the map's own trajectory error.

use crate::dynamics::Model;
use crate::error::SimError;
use crate::identities::information::Information;
use crate::integrators::Integrator;
use crate::protocol::{Segment, Stretch};

/// Where a path is when a recorder is called.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// Time.
    pub t: f64,
    /// Steps taken since the start of the path.
    pub step: u64,
    /// int Lambda from the start (trapezoid rule on the step lattice; NaN if I is not tracked).
    pub int_lambda: f64,
    /// int Omega from the start, from the end points (NaN if I is not tracked).
    pub int_omega: f64,
    /// dI/dt at this point, evaluated with I itself ([`Information::value_and_rate`]) at an
    /// output time when I is tracked and the recorder asks for it
    /// ([`Recorder::wants_info_rate`]); `None` elsewhere.
    pub info_rate: Option<f64>,
    /// Lambda at this point where the path loop has it: with I tracked, the value the
    /// trapezoid of int Lambda took here ([`Integrator::contraction`], from what the last step
    /// computed); `None` elsewhere (a recorder then asks the model).
    pub contraction: Option<f64>,
}

/// What a path reports to. Hooks a recorder does not need cost nothing: `PER_STEP = false`
/// removes the per-step call at compile time.
pub trait Recorder<M: Model> {
    /// True if [`Recorder::after_step`] is to be called after every step.
    const PER_STEP: bool = false;

    /// After every step (only if `PER_STEP`); `dt` is the step just taken. The point carries
    /// int Lambda but not int Omega (NaN: I is evaluated at output times only). An error stops
    /// the path with that error.
    fn after_step(
        &mut self,
        _model: &M,
        _state: &M::State,
        _at: &PathPoint,
        _dt: f64,
    ) -> Result<(), SimError> {
        Ok(())
    }

    /// At the start of the path and at the end of every stretch (the output grid). An error
    /// (a non-finite observable, say) stops the path with that error.
    fn record(&mut self, model: &M, state: &M::State, at: &PathPoint) -> Result<(), SimError>;

    /// True if the recorder needs dI/dt at the output times: the path loop then evaluates it
    /// together with I ([`PathPoint::info_rate`]), in one backward run for a prepared start
    /// instead of two.
    fn wants_info_rate(&self) -> bool {
        false
    }
}

/// A recorder that records nothing (for paths run for their end state).
impl<M: Model> Recorder<M> for () {
    fn record(&mut self, _model: &M, _state: &M::State, _at: &PathPoint) -> Result<(), SimError> {
        Ok(())
    }
}

/// A recorder that keeps the last path point (for paths run for their end point: the
/// backward flow of a prepared start, the conjugate companion run's work).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LastPoint(pub Option<PathPoint>);

impl<M: Model> Recorder<M> for LastPoint {
    fn record(&mut self, _model: &M, _state: &M::State, at: &PathPoint) -> Result<(), SimError> {
        self.0 = Some(*at);
        Ok(())
    }
}

/// How the steps of a stretch are chosen.
pub trait StepRule<S> {
    /// The next step `(t, h)` of `stretch` after `taken` steps that reached time `t_now`, or
    /// `None` when the stretch is complete. Also returns the time after the step.
    fn next(&self, state: &S, stretch: &Stretch, taken: u64, t_now: f64)
        -> Option<(f64, f64, f64)>;
}

/// The stretch's own lattice: `stretch.steps` steps of `stretch.dt`, at times
/// `start + k dt` (no accumulated round-off).
#[derive(Debug, Clone, Copy, Default)]
pub struct FixedSteps;

impl<S> StepRule<S> for FixedSteps {
    #[inline]
    fn next(&self, _s: &S, stretch: &Stretch, taken: u64, _t: f64) -> Option<(f64, f64, f64)> {
        (taken < stretch.steps).then(|| {
            let t = stretch.start + taken as f64 * stretch.dt;
            (
                t,
                stretch.dt,
                stretch.start + (taken + 1) as f64 * stretch.dt,
            )
        })
    }
}

/// Steps `min(stretch.dt, limit(state))`, the last one clipped to land on the stretch's end:
/// for flows whose stiffness grows with the state (friction -gamma p^3 from a large p, the
/// anti-dissipative conjugate flow), where a fixed step would be unstable.
#[derive(Debug, Clone, Copy)]
pub struct LimitedSteps<F>(pub F);

impl<S, F: Fn(&S) -> f64> StepRule<S> for LimitedSteps<F> {
    fn next(&self, s: &S, stretch: &Stretch, _taken: u64, t: f64) -> Option<(f64, f64, f64)> {
        let end = stretch.start + stretch.steps as f64 * stretch.dt;
        (t < end).then(|| {
            let h = stretch.dt.min((self.0)(s)).min(end - t);
            let after = if end - t - h <= 0.0 { end } else { t + h };
            (t, h, after)
        })
    }
}

/// Integrate `state` through `segments` with `integrator` and the step rule `rule`, feeding
/// `recorder`; returns the number of steps taken.
///
/// `dynamics(gdot)` builds the autonomous dynamics of a segment of shear rate gdot (toy
/// models ignore it); the integrator's cache is reset at each segment start. I(Gamma) at the
/// start of the first non-empty segment is the reference of int Omega (and that start is the
/// first record); with `I::TRACKED = false`
/// neither Lambda nor I is evaluated. Every step is checked with [`Model::check_finite`],
/// every output time with [`Model::check_resolution`].
///
/// # Errors
/// The integrator's error (with the step number), a non-finite or unresolved state, a step rule that
/// does not advance the time (h <= 0, e.g. a state-limited step that collapsed), or the
/// recorder's error from [`Recorder::after_step`].
pub fn run_path<M, G, I, R, Rule>(
    dynamics: impl Fn(f64) -> M,
    integrator: &mut G,
    info: &I,
    rule: &Rule,
    segments: &[Segment],
    state: &mut M::State,
    recorder: &mut R,
) -> Result<u64, SimError>
where
    M: Model,
    G: Integrator<M>,
    I: Information<M>,
    R: Recorder<M>,
    Rule: StepRule<M::State>,
{
    let mut step = 0u64;
    let mut info0 = 0.0;
    let mut int_lambda = 0.0;
    let untracked = f64::NAN;
    let mut started = false;
    for seg in segments {
        let model = dynamics(seg.gdot);
        integrator.reset();
        let Some(first) = seg.stretches.first() else {
            continue;
        };
        let mut lambda_prev = if I::TRACKED {
            model.contraction(state, first.start)
        } else {
            0.0
        };
        if !std::mem::replace(&mut started, true) {
            let t = first.start;
            let (l, o) = if I::TRACKED {
                info0 = info.value(&model, state, t);
                if !info0.is_finite() {
                    information_failed(&model, info, state, t, step)?;
                }
                (0.0, 0.0)
            } else {
                (untracked, untracked)
            };
            let at = PathPoint {
                t,
                step,
                int_lambda: l,
                int_omega: o,
                info_rate: None,
                contraction: I::TRACKED.then_some(lambda_prev),
            };
            recorder.record(&model, state, &at)?;
        }
        for stretch in &seg.stretches {
            let mut taken = 0;
            let mut t_now = stretch.start;
            while let Some((t, h, after)) = rule.next(state, stretch, taken, t_now) {
                step += 1;
                if !(h > 0.0 && after > t) {
                    return Err(SimError::BlowUp {
                        step,
                        time: t,
                        particle: 0,
                        cause: format!(
                            "the step rule asked for a step h = {h:e} that does not advance the time from t = {t}"
                        ),
                    });
                }
                integrator
                    .step(&model, state, t, h)
                    .map_err(|e| e.at_step(step))?;
                model.check_finite(state, step, after)?;
                taken += 1;
                t_now = after;
                if I::TRACKED {
                    let lambda = integrator.contraction(&model, state, after);
                    int_lambda += 0.5 * h * (lambda_prev + lambda);
                    lambda_prev = lambda;
                }
                if R::PER_STEP {
                    let at = PathPoint {
                        t: after,
                        step,
                        int_lambda: if I::TRACKED { int_lambda } else { untracked },
                        int_omega: untracked,
                        info_rate: None,
                        contraction: I::TRACKED.then_some(lambda_prev),
                    };
                    recorder.after_step(&model, state, &at, h)?;
                }
            }
            model.check_resolution(state, stretch.dt, step, t_now)?;
            // What the last step computed at this point serves its observables and I.
            integrator.at_output(&model, state, t_now);
            let with_rate = recorder.wants_info_rate();
            let mut at = point(
                &model, info, state, t_now, step, info0, int_lambda, with_rate,
            )?;
            at.contraction = I::TRACKED.then_some(lambda_prev);
            if I::TRACKED && info.rereferences_at(t_now) {
                // int Omega from here on: I(Gamma(u)) - (I(Gamma(t)) - int Lambda(t)) - int Lambda(u).
                info0 += at.int_omega;
                at.int_omega = 0.0;
            }
            recorder.record(&model, state, &at)?;
        }
    }
    Ok(step)
}

/// The path point at time t: int Omega = I(Gamma(t), t) - I_0 - int Lambda if tracked, and
/// dI/dt there if `with_rate`.
///
/// # Errors
/// Where I or its rate is not finite and the information names why
/// ([`Information::failure`]).
#[inline]
#[allow(clippy::too_many_arguments)]
fn point<M: Model, I: Information<M>>(
    model: &M,
    info: &I,
    state: &M::State,
    t: f64,
    step: u64,
    info0: f64,
    int_lambda: f64,
    with_rate: bool,
) -> Result<PathPoint, SimError> {
    if I::TRACKED {
        let (value, info_rate) = if with_rate {
            let (value, rate) = info.value_and_rate(model, state, t);
            (value, Some(rate))
        } else {
            (info.value(model, state, t), None)
        };
        if !(value.is_finite() && info_rate.is_none_or(f64::is_finite)) {
            information_failed(model, info, state, t, step)?;
        }
        Ok(PathPoint {
            t,
            step,
            int_lambda,
            int_omega: value - info0 - int_lambda,
            info_rate,
            contraction: None,
        })
    } else {
        Ok(PathPoint {
            t,
            step,
            int_lambda: f64::NAN,
            int_omega: f64::NAN,
            info_rate: None,
            contraction: None,
        })
    }
}

/// I (or its rate) came out non-finite at the path's step `step` (time `t`): the error
/// [`Information::failure`] names, placed at this step, or `Ok` if it names none.
#[cold]
fn information_failed<M: Model, I: Information<M>>(
    model: &M,
    info: &I,
    state: &M::State,
    t: f64,
    step: u64,
) -> Result<(), SimError> {
    match info.failure(model, state, t) {
        None => Ok(()),
        Some(inner) => {
            let particle = match &inner {
                SimError::BlowUp { particle, .. } => *particle,
                SimError::NonFinite { .. } => 0,
            };
            Err(SimError::BlowUp {
                step,
                time: t,
                particle,
                cause: format!("the information I(Gamma) could not be evaluated here: {inner}"),
            })
        }
    }
}

/// Calls `f(step, t, state)` at the start and after every step: the recorder of
/// [`run_steps`].
pub struct EveryStep<F>(pub F);

impl<M: Model, F: FnMut(u64, f64, &M::State)> Recorder<M> for EveryStep<F> {
    const PER_STEP: bool = true;

    fn after_step(
        &mut self,
        _model: &M,
        s: &M::State,
        at: &PathPoint,
        _dt: f64,
    ) -> Result<(), SimError> {
        (self.0)(at.step, at.t, s);
        Ok(())
    }

    fn record(&mut self, _model: &M, s: &M::State, at: &PathPoint) -> Result<(), SimError> {
        if at.step == 0 {
            (self.0)(0, at.t, s);
        }
        Ok(())
    }
}

/// `steps` steps of `dt` of one autonomous model from time `t0` through [`run_path`]
/// (no information tracked), calling `observe(step, t, state)` at every lattice point, step 0
/// included: the plain trajectory the deterministic checks and the preparations need.
///
/// # Errors
/// As [`run_path`].
pub fn run_steps<M, G>(
    model: &M,
    integrator: &mut G,
    state: &mut M::State,
    t0: f64,
    dt: f64,
    steps: u64,
    observe: impl FnMut(u64, f64, &M::State),
) -> Result<u64, SimError>
where
    M: Model + Clone,
    G: Integrator<M>,
{
    let segments = [Segment {
        gdot: f64::NAN,
        stretches: vec![Stretch {
            start: t0,
            steps,
            dt,
        }],
    }];
    run_path(
        |_| model.clone(),
        integrator,
        &crate::identities::information::NoInformation,
        &FixedSteps,
        &segments,
        state,
        &mut EveryStep(observe),
    )
}
