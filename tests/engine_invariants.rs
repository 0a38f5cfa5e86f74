//! Claims: the engine's own invariants, each checked exactly (to round-off) on small,
//! seeded inputs, so that a wrong operator in the path loop, the reducer, the recorder, the
//! information functions, the granular phase functions or the scene verdicts shows up here
//! even where the statistical gates of the other test files are too coarse to see it
//! (each targets a kind of mutant those tests cannot see: a wrong factor that
//! m = k = beta = 1 hides, a step rule no scene uses, a value only the per-sample output
//! carries, a reference error below a gate's resolution):
//!
//! (a) the path loop (`engine::path::run_path`) asks the integrator for exactly the steps of
//!     its step rule: `FixedSteps` at `start + k dt` with step `dt`; `LimitedSteps` with
//!     `min(dt, limit(state), end - t)`, landing bitwise on every stretch end; it counts the
//!     steps (the `step` of every path point and the return value), resets the integrator
//!     once per segment, records at the start and at every stretch end, integrates Lambda
//!     by the trapezoid rule on the step lattice (docs/physics.md 3.7(a)) and reports
//!     int Omega = I(t) - I(0) - int Lambda from the end points; untracked paths report NaN;
//! (b) the information functions: dI/dt (`time_derivative`) is the derivative of I
//!     (`value`) along the flow, for beta H with a protocol, for a Gaussian start and for
//!     the trait's default; Omega = dI/dt - Lambda (`dissipation_function`, Eq. (16));
//! (c) the granular phase functions at m != 1, k(t) != 1, zeta > 0, gdot > 0: dH/dt along
//!     the SLLOD flow is `energy_rate` = P - 2R - gdot V sigma_xy (Eq. (41) with the work
//!     rate P = (k'/k) U), W = -dU/ds under the affine shear (docs/physics.md 3.1), and
//!     K, 2K/(3N) are their definitions;
//! (d) the reducer (`engine::reducer`) combines samples along exactly the documented tree
//!     (chunks of 8 in sample order, node (l, j) = merge(node(l-1, 2j), node(l-1, 2j+1)))
//!     whatever the shard count; shards own the chunks [i C/n, (i+1) C/n) and their sample
//!     counts add up;
//! (e) the scene recorder and accumulator (`engine::series`) record, sample by sample, the
//!     closed forms of a toy scene (Lambda, Omega_eq, Omega, int Lambda, int Omega,
//!     e^{-int Omega}, Omega e^{-int Omega}) and accumulate their means;
//! (f) the verdicts (`analysis`): the exact references (`analysis::exact`) are Delta F and
//!     d/dt Z_t/Z_0 of their closed forms; `identity_rows` judges at the Bonferroni alpha
//!     against omega = -d/dt Z_t/Z_0; `crooks` fits the slope at the documented resolution,
//!     reports from two pairs on and refuses non-finite works.
//!
//! Deterministic checks use round-off tolerances derived at their definitions; the two
//! statistical checks of (f) use synthetic samples from fixed seeds and carry negative
//! controls (the wrong sign of the omega reference, a wrong Delta F) that must fail.

mod common;

use approx::assert_relative_eq;
use nalgebra::Vector3;
use noneq::analysis::{crooks, exact, identity_rows, CROOKS_BINS_PER_SD, SCENE_ALPHA};
use noneq::dynamics::{derivative_along_flow, Model};
use noneq::engine::dispatch::Observers;
use noneq::engine::path::{run_path, FixedSteps, LimitedSteps, PathPoint, Recorder};
use noneq::engine::reducer::{
    chunk_count, collect, cover, merge_nodes, reduce_shard, Accumulate, ChunkHooks, Node,
    ShardSpec, CHUNK_SAMPLES,
};
use noneq::engine::series::{SampleRecord, Series, SeriesAccumulator, SeriesContext};
use noneq::ensemble::toy::GaussianStart;
use noneq::error::SimError;
use noneq::granular::neighbors::PairSearch;
use noneq::granular::options::{LinearDashpot, Sheared, SpringRamp};
use noneq::granular::{box_length, Configuration, Granular, Material};
use noneq::identities::information::{dissipation_function, BetaH, Information, NoInformation};
use noneq::identities::trajectory;
use noneq::integrators::{Integrator, Rk4};
use noneq::plan::{FreeEnergyReference, Plan};
use noneq::protocol::{Segment, Stretch};
use noneq::scene::{CurvatureReference, Scene, StiffnessSpec};
use noneq::shards::run_scene;
use noneq::stats::histogram::ft_binomial_fit;
use noneq::stats::summary::variance;
use noneq::stats::tolerances::FT_MIN_BIN_COUNT;
use noneq::toy::{
    ConstantStiffness, CubicFriction, DampedOscillator, LinearFriction, Oscillator, Phase1,
    StiffnessRamp,
};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use std::sync::Mutex;

/// Round-off of the deterministic path and recorder checks, relative: every compared
/// quantity is a sum of at most ~2000 O(1) terms or a closed form of a few operations, so
/// the engine and the test differ by at most ~2000 * 2 eps = 4.4e-13 relative; 1e-11 leaves
/// a decade and a half and is 9 decades below the O(1) change of any wrong operator.
const ROUNDOFF: f64 = 1e-11;

/// Tolerance of the central difference `derivative_along_flow` (step h = FLOW_DIFF_STEP =
/// 1e-5), relative to max(1, |value|): its round-off is eps |f| / h = 2.2e-11 |f|, its
/// truncation h^2 |f'''| / 6 <= 1e-10 for the O(1)-O(10) third derivatives here (zero for
/// a quadratic I along a linear flow); a pair entering or leaving contact inside the
/// window +-h v would add at most k v_n^2 h / 4 ~ 1e-6 of a kink, which the fixed seeds
/// below avoid (the check would fail loudly, not silently). 1e-8 leaves 2 decades above
/// the smooth errors; the smallest change a wrong operator makes here is ~1e-4.
const FLOW_FD: f64 = 1e-8;

/// A guard against a step rule that never ends (a broken loop condition): no path in
/// this file takes more steps.
const MAX_STEPS: u64 = 100_000;

// ---------------------------------------------------------------------------------------
// (a) the path loop
// ---------------------------------------------------------------------------------------

/// An integrator that logs every step it is asked for (t, h and a step limit evaluated at
/// the state before the step) and the resets, then steps with RK4.
struct Logged<F> {
    limit: F,
    steps: Vec<(f64, f64, f64)>,
    resets: usize,
}

impl<F> Logged<F> {
    fn new(limit: F) -> Self {
        Logged {
            limit,
            steps: Vec::new(),
            resets: 0,
        }
    }
}

impl<M: Model, F: Fn(&M::State) -> f64> Integrator<M> for Logged<F> {
    fn step(&mut self, model: &M, state: &mut M::State, t: f64, dt: f64) -> Result<(), SimError> {
        self.steps.push((t, dt, (self.limit)(state)));
        Rk4.step(model, state, t, dt)
    }
    fn reset(&mut self) {
        self.resets += 1;
    }
}

/// What a recorder sees: every step's point, step size and Lambda after the step; every
/// record's point, I and Lambda.
struct Trace<'a, I> {
    info: &'a I,
    steps: Vec<(PathPoint, f64, f64)>,
    records: Vec<(PathPoint, f64, f64)>,
}

impl<'a, I> Trace<'a, I> {
    fn new(info: &'a I) -> Self {
        Trace {
            info,
            steps: Vec::new(),
            records: Vec::new(),
        }
    }
}

impl<M: Model, I: Information<M>> Recorder<M> for Trace<'_, I> {
    const PER_STEP: bool = true;

    fn after_step(
        &mut self,
        model: &M,
        s: &M::State,
        at: &PathPoint,
        dt: f64,
    ) -> Result<(), SimError> {
        if at.step > MAX_STEPS {
            return Err(SimError::BlowUp {
                step: at.step,
                time: at.t,
                particle: 0,
                cause: "the step rule does not end".into(),
            });
        }
        self.steps.push((*at, dt, model.contraction(s, at.t)));
        Ok(())
    }

    fn record(&mut self, model: &M, s: &M::State, at: &PathPoint) -> Result<(), SimError> {
        let i = if I::TRACKED {
            self.info.value(model, s, at.t)
        } else {
            f64::NAN
        };
        self.records.push((*at, i, model.contraction(s, at.t)));
        Ok(())
    }
}

/// Two segments of different "shear rate" (here: the friction constant of the toy), four
/// stretches of different steps, starting at a negative time like the paper's t0 stretch.
fn schedule() -> Vec<Segment> {
    let st = |start: f64, steps: u64, dt: f64| Stretch { start, steps, dt };
    vec![
        Segment {
            gdot: 0.1,
            stretches: vec![st(-0.3, 7, 0.15 / 7.0), st(-0.15, 5, 0.03)],
        },
        Segment {
            gdot: 0.2,
            stretches: vec![st(0.0, 4, 0.025), st(0.1, 3, 0.1 / 3.0)],
        },
    ]
}

/// The toy of the path checks: friction -gamma p^3 with gamma = the segment's rate, so
/// Lambda = -3 gamma p^2 depends on the state and on the segment.
fn cubic(gamma: f64) -> Oscillator<CubicFriction, ConstantStiffness> {
    Oscillator {
        mass: 1.3,
        well: ConstantStiffness(2.0),
        friction: CubicFriction(gamma),
    }
}

/// (a) Under `FixedSteps` the path loop asks the integrator for exactly the steps t = start + k dt
/// of step dt, returns and counts the 19 steps, resets the integrator once per segment, records the
/// start and every stretch end, integrates Lambda by the trapezoid rule on the step lattice and
/// reports int Omega = I(t) - I(0) - int Lambda, all to round-off (ROUNDOFF = 1e-11 relative).
#[test]
fn fixed_steps_path_loop_counts_steps_and_integrates_lambda_by_the_trapezoid() {
    let segments = schedule();
    let info = BetaH(1.7);
    let mut integrator = Logged::new(|_: &Phase1| f64::INFINITY);
    let mut rec = Trace::new(&info);
    let mut s = Phase1 { x: 0.8, p: -1.1 };
    let total = run_path(
        cubic,
        &mut integrator,
        &info,
        &FixedSteps,
        &segments,
        &mut s,
        &mut rec,
    )
    .expect("runs");

    // The steps asked for: t = start + k dt, h = dt, in order.
    let expected: Vec<(f64, f64)> = segments
        .iter()
        .flat_map(|g| &g.stretches)
        .flat_map(|x| (0..x.steps).map(move |k| (x.start + k as f64 * x.dt, x.dt)))
        .collect();
    let asked: Vec<(f64, f64)> = integrator.steps.iter().map(|&(t, h, _)| (t, h)).collect();
    assert_eq!(asked, expected, "FixedSteps lattice");
    assert_eq!(total, 19, "run_path returns the steps taken");
    assert_eq!(integrator.resets, 2, "one reset per segment");

    // Path points after each step: step = 1, 2, ..., t = the step's end.
    for (k, ((at, h, _), (t, dt))) in rec.steps.iter().zip(&expected).enumerate() {
        assert_eq!(at.step, k as u64 + 1);
        assert_eq!(*h, *dt);
        assert_relative_eq!(at.t, t + dt, max_relative = ROUNDOFF, epsilon = ROUNDOFF);
        assert!(at.int_omega.is_nan(), "int Omega only at output times");
    }

    // Records: the start (step 0, t = -0.3, both integrals 0), then each stretch end with
    // its cumulative step count, at start + steps * dt exactly.
    let ends: Vec<(u64, f64)> = segments
        .iter()
        .flat_map(|g| &g.stretches)
        .scan(0, |n, x| {
            *n += x.steps;
            Some((*n, x.start + x.steps as f64 * x.dt))
        })
        .collect();
    assert_eq!(rec.records.len(), ends.len() + 1);
    let (p0, i0, lambda0) = rec.records[0];
    assert_eq!(
        (p0.step, p0.t, p0.int_lambda, p0.int_omega),
        (0, -0.3, 0.0, 0.0)
    );
    for ((at, _, _), (n, t)) in rec.records[1..].iter().zip(&ends) {
        assert_eq!((at.step, at.t), (*n, *t), "record at a stretch end");
    }

    // int Lambda: the trapezoid of Lambda over the step lattice, restarted from the new
    // dynamics' Lambda at a segment switch (here both segments share the state, the
    // friction changes: Lambda(0.1) != Lambda(0.2) at the switch).
    let mut lambda_prev = lambda0;
    let mut int_lambda = 0.0;
    let mut k = 0;
    for (n, g) in segments.iter().enumerate() {
        if n > 0 {
            let (_, _, at_switch) = rec.records[2];
            lambda_prev = at_switch * g.gdot / segments[0].gdot;
        }
        for _ in 0..g.steps() {
            let (at, h, lambda) = rec.steps[k];
            int_lambda += 0.5 * h * (lambda_prev + lambda);
            lambda_prev = lambda;
            assert_relative_eq!(
                at.int_lambda,
                int_lambda,
                max_relative = ROUNDOFF,
                epsilon = ROUNDOFF
            );
            k += 1;
        }
    }
    assert!(int_lambda < -0.01, "Lambda is not negligible: {int_lambda}");

    // int Omega = I(t) - I(0) - int Lambda at every record.
    for (at, i, _) in &rec.records[1..] {
        assert_relative_eq!(
            at.int_omega,
            i - i0 - at.int_lambda,
            max_relative = ROUNDOFF,
            epsilon = ROUNDOFF
        );
    }
}

/// (a) Under `LimitedSteps` every step starts where the last one ended with h = min(dt,
/// limit(state), end - t), the clipped step lands bitwise on every stretch end, and each stretch
/// end is recorded there with the cumulative step count (exact comparisons; the limit forces at
/// least 4 steps per stretch).
#[test]
fn limited_steps_clip_to_the_limit_and_land_on_every_stretch_end() {
    // Ten stretches of 0.1 (one nominal step each) with a state-dependent limit
    // 0.03 / (1 + p^2) < 0.03: several steps per stretch, the last one clipped.
    let limit = |s: &Phase1| 0.03 / (1.0 + s.p * s.p);
    let segments = vec![Segment {
        gdot: 0.5,
        stretches: (0..10)
            .map(|k| Stretch {
                start: f64::from(k) * 0.1,
                steps: 1,
                dt: 0.1,
            })
            .collect(),
    }];
    let info = BetaH(1.0);
    let mut integrator = Logged::new(limit);
    let mut rec = Trace::new(&info);
    let mut s = Phase1 { x: 1.0, p: 0.7 };
    let total = run_path(
        cubic,
        &mut integrator,
        &info,
        &LimitedSteps(limit),
        &segments,
        &mut s,
        &mut rec,
    )
    .expect("runs");
    assert_eq!(total as usize, integrator.steps.len());
    let stretches = &segments[0].stretches;
    let mut j = 0;
    let mut t_now = stretches[0].start;
    let mut in_stretch = 0;
    for (k, &(t, h, lim)) in integrator.steps.iter().enumerate() {
        let x = stretches.get(j).expect("no step after the last stretch");
        let end = x.start + x.steps as f64 * x.dt;
        assert_eq!(t, t_now, "step {k} starts where the last one ended");
        assert_eq!(h, x.dt.min(lim).min(end - t), "h = min(dt, limit, end - t)");
        let after = rec.steps[k].0.t;
        let expected = if end - t - h <= 0.0 { end } else { t + h };
        assert_eq!(after, expected, "the clipped step lands on the end");
        t_now = after;
        in_stretch += 1;
        if after == end {
            assert!(in_stretch >= 4, "stretch {j}: the limit shortens the steps");
            let (at, _, _) = rec.records[j + 1];
            assert_eq!(
                (at.t, at.step),
                (end, k as u64 + 1),
                "record of stretch {j}"
            );
            j += 1;
            in_stretch = 0;
            t_now = stretches.get(j).map_or(f64::NAN, |x| x.start);
        }
    }
    assert_eq!(j, stretches.len(), "every stretch completed");
}

/// (a) A path without information (`NoInformation`) reports NaN for int Lambda and int Omega at
/// every step and record, and the identities API (`trajectory`) reports Omega = NaN, not -Lambda.
#[test]
fn untracked_paths_report_nan_integrals_and_nan_omega() {
    let segments = schedule();
    let mut rec = Trace::new(&NoInformation);
    let mut s = Phase1 { x: 0.8, p: -1.1 };
    run_path(
        cubic,
        &mut Rk4,
        &NoInformation,
        &FixedSteps,
        &segments,
        &mut s,
        &mut rec,
    )
    .expect("runs");
    for (at, _, _) in rec.records.iter().chain(&rec.steps) {
        assert!(at.int_lambda.is_nan() && at.int_omega.is_nan(), "{at:?}");
    }
    // The identities API with no information: Omega = dI/dt - Lambda is NaN, not -Lambda.
    let path = trajectory(
        &cubic(0.2),
        &NoInformation,
        &mut Rk4,
        &Phase1 { x: 0.8, p: -1.1 },
        0.0,
        0.01,
        &[0, 5, 10],
        &[],
    )
    .expect("runs");
    assert!(path.omega.iter().all(|o| o.is_nan()), "{:?}", path.omega);
}

// ---------------------------------------------------------------------------------------
// (b) the information functions
// ---------------------------------------------------------------------------------------

/// A user-defined information with the trait's default dI/dt (central difference):
/// I = 0.7 x^2 + 0.2 x p + 1.1 p^2.
struct Quadratic;

impl<M: Model<State = Phase1>> Information<M> for Quadratic {
    fn value(&self, _model: &M, s: &Phase1, _t: f64) -> f64 {
        0.7 * s.x * s.x + 0.2 * s.x * s.p + 1.1 * s.p * s.p
    }
}

/// Phase points of the toy checks.
fn toy_points() -> Vec<Phase1> {
    [(0.8, -1.1), (-1.7, 0.4), (0.3, 2.2), (2.5, 1.3)]
        .iter()
        .map(|&(x, p)| Phase1 { x, p })
        .collect()
}

/// dI/dt from `time_derivative` against the central difference of `value` along the flow,
/// and Omega = dI/dt - Lambda.
fn check_rate<M: Model, I: Information<M>>(what: &str, model: &M, info: &I, s: &M::State, t: f64) {
    let fd = derivative_along_flow(model, s, t, |x, t| info.value(model, x, t));
    let rate = info.time_derivative(model, s, t);
    let scale = 1f64.max(info.value(model, s, t).abs()).max(fd.abs());
    assert!(
        (rate - fd).abs() <= FLOW_FD * scale,
        "{what} at t = {t}: dI/dt = {rate}, along the flow {fd}"
    );
    let omega = dissipation_function(info, model, s, t);
    let expected = fd - model.contraction(s, t);
    assert!(
        (omega - expected).abs() <= FLOW_FD * scale.max(expected.abs()),
        "{what} at t = {t}: Omega = {omega}, dI/dt - Lambda = {expected}"
    );
}

/// (b) dI/dt from `time_derivative` is the derivative of I along the flow (central difference, to
/// FLOW_FD = 1e-8 relative) and `dissipation_function` is Omega = dI/dt - Lambda (the paper's
/// (16)), for beta H with a stiffness ramp and with cubic friction, a Gaussian start and the
/// trait's default, at m, k, beta and gamma all different from 1.
#[test]
fn information_rates_are_the_derivatives_of_the_information_along_the_flow() {
    // m = 2, k: 1.5 -> 3 over t = 1, gamma = 0.3 (Lambda = -0.3), beta = 2.5: none of
    // them 1, so a factor of m, k, beta or k' in the wrong place shows.
    let ramp = Oscillator {
        mass: 2.0,
        well: StiffnessRamp {
            k0: 1.5,
            k1: 3.0,
            duration: 1.0,
        },
        friction: LinearFriction(0.3),
    };
    let cubic = Oscillator {
        mass: 2.0,
        well: ConstantStiffness(3.0),
        friction: CubicFriction(0.4),
    };
    let damped = DampedOscillator::damped(2.0, 3.0, 0.4);
    let gaussian = GaussianStart {
        x_mean: 0.3,
        p_mean: -0.2,
        x_std: 1.7,
        p_std: 0.6,
    };
    for s in toy_points() {
        for t in [0.4, 0.75, 1.6] {
            check_rate("beta H, stiffness ramp", &ramp, &BetaH(2.5), &s, t);
            check_rate("Gaussian start, ramp", &ramp, &gaussian, &s, t);
        }
        check_rate("beta H, cubic friction", &cubic, &BetaH(2.5), &s, 0.0);
        check_rate("Gaussian start, cubic", &cubic, &gaussian, &s, 0.0);
        check_rate("default dI/dt", &damped, &Quadratic, &s, 0.0);
        // The default is the derivative itself: d/dt of the quadratic along the flow.
        let mut v = s;
        damped.velocity(&s, 0.0, &mut v);
        let exact = 1.4 * s.x * v.x + 0.2 * (v.x * s.p + s.x * v.p) + 2.2 * s.p * v.p;
        let rate = Information::<DampedOscillator>::time_derivative(&Quadratic, &damped, &s, 0.0);
        assert!((rate - exact).abs() <= FLOW_FD * exact.abs().max(1.0));
    }
}

// ---------------------------------------------------------------------------------------
// (c) the granular phase functions
// ---------------------------------------------------------------------------------------

/// m = 2, k: 1.5 -> 3 over t = 2, zeta = 0.3, gdot = 0.5, N = 18 at phi = 0.66 (all pairs).
const GRANULAR_MATERIAL: Material = Material {
    mass: 2.0,
    diameter: 1.0,
    stiffness: 1.5,
};

/// A relaxed, overlapping configuration with momenta at temperature 0.02 (seeded).
fn granular_start(seed: u64) -> Configuration {
    let base = Granular::new(18, box_length(18, 0.66, 1.0), GRANULAR_MATERIAL)
        .with_search(PairSearch::AllPairs);
    let mut rng = common::rng(seed);
    let c = common::random_configuration(&base, 0.02, &mut rng);
    common::relax(&base, &c, 300, 0.02, &mut rng)
}

/// (c) For spheres with m = 2, a spring ramp, zeta = 0.3 and gdot = 0.5, `energy_rate` = P - 2R -
/// gdot V sigma_xy (the paper's (41) with the work rate P = (k'/k) U) is dH/dt along the SLLOD flow
/// (central difference, to FLOW_FD = 1e-8 relative), with and without the ramp, and the contraction
/// is Lambda = -(2 zeta/m) n_c exactly.
#[test]
fn granular_energy_rate_is_dh_dt_along_the_sllod_flow() {
    let base = Granular::new(18, box_length(18, 0.66, 1.0), GRANULAR_MATERIAL)
        .with_search(PairSearch::AllPairs)
        .with_dashpot(LinearDashpot { zeta: 0.3 })
        .with_shear(Sheared { gdot: 0.5 });
    let ramped = base.with_spring(SpringRamp::new(GRANULAR_MATERIAL, 3.0, 2.0));
    for seed in [21, 22, 23] {
        let s = granular_start(seed);
        for t in [0.7, 1.3] {
            let fd = derivative_along_flow(&ramped, &s, t, |x, t| ramped.energy(x, t));
            let f = ramped.phase_functions_at(&s, t);
            let scale = 1f64.max(f.energy().abs()).max(fd.abs());
            println!(
                "seed {seed} t = {t}: dH/dt = {fd:.9}, energy_rate = {:.9} (P = {:.3e}, -2R = {:.3e}, -gdot V sigma = {:.3e}), n_c = {}",
                f.energy_rate(),
                f.work_rate,
                -2.0 * f.rayleigh,
                -f.shear_rate * f.volume * f.stress_xy,
                f.contacts
            );
            assert!(f.contacts > 10 && f.work_rate != 0.0 && f.rayleigh > 0.0);
            assert!(
                (f.energy_rate() - fd).abs() <= FLOW_FD * scale,
                "ramped: energy_rate {} vs dH/dt {fd}",
                f.energy_rate()
            );
            assert_eq!(ramped.energy_rate(&s, t), f.energy_rate());
            // beta H's Omega is beta dH/dt - Lambda, Lambda = -(2 zeta/m) n_c.
            assert_eq!(f.contraction, -2.0 * 0.3 / 2.0 * f.contacts as f64);
            assert_eq!(ramped.contraction(&s, t), f.contraction);
            check_rate("granular beta H", &ramped, &BetaH(250.0), &s, t);
            // The constant spring (no work rate) at the same point.
            let fd = derivative_along_flow(&base, &s, t, |x, t| base.energy(x, t));
            let rate = base.phase_functions(&s).energy_rate();
            assert!((rate - fd).abs() <= FLOW_FD * scale, "constant spring");
        }
    }
}

/// (c) The granular tilt derivative W is -dU/ds under the affine shear x -> x + ds y, s -> s + ds
/// (docs/physics.md 3.1; central difference, to 1e-6 of max(1, abs(W))), and K and the kinetic
/// temperature 2K/(3N) are their definitions at m = 2, to round-off.
#[test]
fn granular_tilt_derivative_is_minus_du_ds_and_kinetic_terms_are_their_definitions() {
    // Central difference of U under the affine shear x -> x + ds y, s -> s + ds (every
    // image separation moves by ds y_ij xhat, docs/physics.md 3.1). Step 1e-6: truncation
    // ds^2 |U'''| / 6 ~ 1e-12 |U'''|, round-off eps |U| / ds = 2.2e-10 |U|; TILT_FD = 1e-6
    // of max(1, |W|) is 3 decades above both.
    const DS: f64 = 1e-6;
    const TILT_FD: f64 = 1e-6;
    let model = Granular::new(18, box_length(18, 0.66, 1.0), GRANULAR_MATERIAL)
        .with_search(PairSearch::AllPairs)
        .with_dashpot(LinearDashpot { zeta: 0.3 })
        .with_shear(Sheared { gdot: 0.5 })
        .with_spring(SpringRamp::new(GRANULAR_MATERIAL, 3.0, 2.0));
    let t = 0.7;
    for seed in [31, 32, 33] {
        let s = granular_start(seed);
        let sheared = |ds: f64| {
            let mut c = s.clone();
            for r in &mut c.r {
                r.x += ds * r.y;
            }
            c.strain += ds;
            model.phase_functions_at(&c, t).potential
        };
        let du_ds = (sheared(DS) - sheared(-DS)) / (2.0 * DS);
        let f = model.phase_functions_at(&s, t);
        println!(
            "seed {seed}: W = {:.9}, -dU/ds = {:.9}",
            f.tilt_derivative, -du_ds
        );
        assert!(f.tilt_derivative.abs() > 1e-3, "W is not negligible");
        assert!(
            (f.tilt_derivative + du_ds).abs() <= TILT_FD * f.tilt_derivative.abs().max(1.0),
            "W = {} vs -dU/ds = {}",
            f.tilt_derivative,
            -du_ds
        );
        let kinetic: f64 = s.p.iter().map(|p| p.norm_squared() / (2.0 * 2.0)).sum();
        assert_relative_eq!(f.kinetic, kinetic, max_relative = ROUNDOFF);
        assert_relative_eq!(
            f.kinetic_temperature,
            2.0 * kinetic / (3.0 * 18.0),
            max_relative = ROUNDOFF
        );
    }
    // Equal momenta (a, b, c): K = N |p|^2 / 2m, T_kin = |p|^2 / (3m).
    let mut s = granular_start(31);
    s.p = vec![Vector3::new(0.3, -0.2, 0.1); 18];
    let f = model.phase_functions_at(&s, t);
    assert_relative_eq!(f.kinetic, 18.0 * 0.14 / 4.0, max_relative = ROUNDOFF);
    assert_relative_eq!(f.kinetic_temperature, 0.14 / 6.0, max_relative = ROUNDOFF);
}

// ---------------------------------------------------------------------------------------
// (d) the reducer
// ---------------------------------------------------------------------------------------

/// An accumulator that writes down how it was built: samples pushed in a chunk are
/// listed, merges are parenthesised. Neither commutative nor associative, so any other
/// order or tree shows.
#[derive(Debug, Clone, PartialEq)]
struct Shape(String);

impl Accumulate for Shape {
    type Sample = u64;
    type Context = ();
    fn first(_: &(), i: u64) -> Self {
        Shape(i.to_string())
    }
    fn push(&mut self, _: &(), i: u64) {
        self.0 = format!("{} {i}", self.0);
    }
    fn merge(self, next: Self) -> Self {
        Shape(format!("({} | {})", self.0, next.0))
    }
}

/// The documented tree, written independently: chunk c holds samples [8c, 8c + 8) in
/// order; node (l, j) merges (l-1, 2j) and (l-1, 2j+1); nodes past the last chunk are
/// empty; the root is the lowest level whose node 0 covers every chunk.
fn documented_tree(samples: u64) -> Option<String> {
    let chunks = samples.div_ceil(8);
    fn node(l: u32, j: u64, chunks: u64, samples: u64) -> Option<String> {
        if j * (1u64 << l) >= chunks {
            return None;
        }
        if l == 0 {
            let v: Vec<String> = (8 * j..(8 * j + 8).min(samples))
                .map(|i| i.to_string())
                .collect();
            return Some(v.join(" "));
        }
        match (
            node(l - 1, 2 * j, chunks, samples),
            node(l - 1, 2 * j + 1, chunks, samples),
        ) {
            (Some(a), Some(b)) => Some(format!("({a} | {b})")),
            (a, None) => a,
            (None, b) => b,
        }
    }
    let mut root = 0;
    while (1u64 << root) < chunks {
        root += 1;
    }
    node(root, 0, chunks, samples)
}

/// The documented cover of chunks [first, last): greedily from the left, the largest
/// aligned block (a power of two at a multiple of its size) that fits.
fn documented_cover(mut first: u64, last: u64) -> Vec<(u32, u64)> {
    let mut out = Vec::new();
    while first < last {
        let mut level = 0;
        loop {
            let size = 1u64 << (level + 1);
            if first.is_multiple_of(size) && first + size <= last {
                level += 1;
            } else {
                break;
            }
        }
        out.push((level, first >> level));
        first += 1 << level;
    }
    out
}

/// (d) For 1 to 203 samples in 1 to 7 shards the reducer combines samples along exactly the
/// documented tree (chunks of 8 in sample order, node (l, j) = merge(node(l-1, 2j), node(l-1,
/// 2j+1))), shard i of n owns the chunks [i C/n, (i+1) C/n) through the documented cover, and the
/// shards' sample counts and progress add up to the samples.
#[test]
fn the_reducer_builds_the_documented_tree_for_every_shard_split() {
    assert_eq!(CHUNK_SAMPLES, 8);
    for samples in [1u64, 5, 8, 9, 16, 17, 40, 63, 64, 65, 130, 200, 203] {
        let chunks = chunk_count(samples);
        assert_eq!(chunks, samples.div_ceil(8));
        let expected = documented_tree(samples);
        for count in 1..=7u64 {
            let mut nodes: Vec<(Node<Shape>, ShardSpec)> = Vec::new();
            let mut next_chunk = 0;
            let mut held = 0;
            for index in 0..count {
                let shard = ShardSpec::new(index, count).expect("valid");
                assert_eq!((shard.index(), shard.count()), (index, count));
                let (first, last) = shard.chunks(chunks);
                assert_eq!(
                    (first, last),
                    (index * chunks / count, (index + 1) * chunks / count),
                    "shard {shard} of {chunks} chunks"
                );
                assert_eq!(first, next_chunk, "shards are contiguous");
                next_chunk = last;
                assert_eq!(cover(first, last), documented_cover(first, last));
                let done = Mutex::new(0u64);
                let mine = reduce_shard::<Shape, ()>(
                    samples,
                    shard,
                    &(),
                    Ok::<u64, ()>,
                    &ChunkHooks::reporting(&|k| *done.lock().expect("lock") += k),
                )
                .expect("runs");
                let ranges: Vec<(u64, u64)> = mine.iter().map(Node::chunk_range).collect();
                let covered: Vec<(u64, u64)> = documented_cover(first, last)
                    .into_iter()
                    .map(|(l, i)| (i * (1u64 << l), (i + 1) * (1u64 << l)))
                    .collect();
                assert_eq!(ranges, covered, "shard {shard}: nodes in chunk order");
                let in_shard = (first * 8..(last * 8).min(samples)).count() as u64;
                assert_eq!(shard.samples(samples), in_shard, "shard {shard}");
                assert_eq!(*done.lock().expect("lock"), in_shard, "progress of {shard}");
                held += in_shard;
                nodes.extend(mine.into_iter().map(|n| (n, shard)));
            }
            assert_eq!(next_chunk, chunks, "the shards cover every chunk");
            assert_eq!(held, samples, "sample counts add up");
            let merged = merge_nodes(samples, nodes.iter().map(|(n, s)| (n, *s)))
                .expect("merges")
                .map(|s| s.0);
            assert_eq!(merged, expected, "{samples} samples in {count} shards");
        }
        let all: Vec<u64> = collect::<u64, ()>(samples, Ok::<u64, ()>).expect("runs");
        assert_eq!(
            all,
            (0..samples).collect::<Vec<u64>>(),
            "collect keeps sample order"
        );
    }
    assert_eq!(documented_tree(0), None);
    assert!(collect::<u64, ()>(0, Ok::<u64, ()>)
        .expect("runs")
        .is_empty());
}

/// (d) Merging the nodes of a shard with one node missing (shard 2/3 of 200 samples without its
/// first node) is refused with an error, not merged into a partial result.
#[test]
fn a_shard_missing_a_node_is_refused() {
    let shard = ShardSpec::new(2, 3).expect("valid");
    let nodes = reduce_shard::<Shape, ()>(
        200,
        shard,
        &(),
        Ok::<u64, ()>,
        &ChunkHooks::reporting(&|_| {}),
    )
    .expect("runs");
    assert!(nodes.len() > 1);
    let partial = merge_nodes(200, nodes[1..].iter().map(|n| (n, shard)));
    assert!(partial.is_err(), "{partial:?}");
}

// ---------------------------------------------------------------------------------------
// (e) the scene recorder and accumulator
// ---------------------------------------------------------------------------------------

/// A toy scene with m = 2, a stiffness ramp 1.5 -> 3 over t = 1.01 (off the output grid,
/// so that no output time sits on the kink of k), gamma = 0.3, beta = 2.5
/// (or the Gaussian start `gaussian`), every oscillator observable, 24 samples (series
/// kept).
fn toy_scene(preparation: &str) -> Scene {
    let json = format!(
        r#"{{
          "name": "engine-invariants-toy",
          "system": {{ "oscillator": {{ "mass": 2.0, "friction": {{ "linear": {{ "gamma": 0.3 }} }},
                       "stiffness": {{ "ramp": {{ "k0": 1.5, "k1": 3.0, "duration": 1.01 }} }} }} }},
          "start": {{ "beta": 2.5, "preparation": {preparation} }},
          "integrator": {{ "kind": "leapfrog", "dt": 0.002 }},
          "duration": 1.5,
          "output": {{ "interval": 0.05, "observables": ["omega_eq", "energy", "kinetic_energy",
            "potential_energy", "contraction", "position", "momentum", "omega",
            "int_contraction", "int_omega", "ift_weight", "omega_weighted"] }},
          "samples": 24,
          "seed": 3
        }}"#
    );
    serde_json::from_str(&json).expect("a valid scene")
}

/// (e) The scene recorder writes, sample by sample, the closed forms of a toy ramp scene (Omega_eq,
/// H, K, U, Lambda, Omega, int Lambda, int Omega, e^{-int Omega}, Omega e^{-int Omega}) for a
/// canonical and a Gaussian start, and the accumulator's means of e^{-int Omega} and Omega e^{-int
/// Omega} are their sample means, to round-off (ROUNDOFF = 1e-11 relative).
#[test]
fn the_recorder_writes_the_closed_forms_and_the_accumulator_their_means() {
    let (m, gamma, beta) = (2.0, 0.3, 2.5);
    let k = |t: f64| 1.5 + 1.5 * (t / 1.01).clamp(0.0, 1.0);
    let dk = |t: f64| {
        if (0.0..1.01).contains(&t) {
            1.5 / 1.01
        } else {
            0.0
        }
    };
    let h = |x: f64, p: f64, t: f64| p * p / (2.0 * m) + 0.5 * k(t) * x * x;
    let beta_h_rate = |x: f64, p: f64, t: f64| beta * (-gamma * p * p / m + 0.5 * dk(t) * x * x);
    let gaussian = GaussianStart {
        x_mean: 0.4,
        p_mean: -0.3,
        x_std: 1.2,
        p_std: 0.8,
    };
    let gaussian_rate = |x: f64, p: f64, t: f64| {
        let (xdot, pdot) = (p / m, -k(t) * x - gamma * p);
        (x - 0.4) * xdot / (1.2 * 1.2) + (p + 0.3) * pdot / (0.8 * 0.8)
    };
    let gaussian_info = |x: f64, p: f64| gaussian.information(&Phase1 { x, p });
    for canonical in [true, false] {
        let s = toy_scene(
            if canonical {
                "\"canonical\"".into()
            } else {
                format!(
                    "{{ \"gaussian\": {} }}",
                    serde_json::to_string(&gaussian).expect("json")
                )
            }
            .as_str(),
        );
        let r = run_scene(&s, &Observers::NONE).expect("runs");
        let col = |name: &str| r.observables[name].per_sample.clone().expect("kept");
        let (x, p) = (col("position"), col("momentum"));
        let checks: Vec<(&str, Vec<Vec<f64>>)> = [
            "omega_eq",
            "energy",
            "kinetic_energy",
            "potential_energy",
            "contraction",
            "omega",
            "int_contraction",
            "int_omega",
            "ift_weight",
            "omega_weighted",
        ]
        .iter()
        .map(|&n| (n, col(n)))
        .collect();
        let mut weighted_mean = vec![0.0; r.times.len()];
        let mut weight_mean = vec![0.0; r.times.len()];
        for i in 0..x.len() {
            for (j, &t) in r.times.iter().enumerate() {
                let (xi, pi) = (x[i][j], p[i][j]);
                let (x0, p0) = (x[i][0], p[i][0]);
                let omega_eq = beta_h_rate(xi, pi, t) + gamma;
                let (omega, int_omega) = if canonical {
                    (omega_eq, beta * (h(xi, pi, t) - h(x0, p0, 0.0)) + gamma * t)
                } else {
                    (
                        gaussian_rate(xi, pi, t) + gamma,
                        gaussian_info(xi, pi) - gaussian_info(x0, p0) + gamma * t,
                    )
                };
                let closed = |name: &str| match name {
                    "omega_eq" => omega_eq,
                    "energy" => h(xi, pi, t),
                    "kinetic_energy" => pi * pi / (2.0 * m),
                    "potential_energy" => 0.5 * k(t) * xi * xi,
                    "contraction" => -gamma,
                    "omega" => omega,
                    "int_contraction" => -gamma * t,
                    "int_omega" => int_omega,
                    "ift_weight" => (-int_omega).exp(),
                    "omega_weighted" => omega * (-int_omega).exp(),
                    other => panic!("{other}"),
                };
                for (name, v) in &checks {
                    let want = closed(name);
                    assert!(
                        (v[i][j] - want).abs() <= ROUNDOFF * want.abs().max(1.0),
                        "{name}, sample {i}, t = {t}: recorded {} vs {want} (canonical: {canonical})",
                        v[i][j]
                    );
                }
                weighted_mean[j] += omega * (-int_omega).exp() / x.len() as f64;
                weight_mean[j] += (-int_omega).exp() / x.len() as f64;
            }
        }
        for j in 0..r.times.len() {
            let acc_weighted = r.observables["omega_weighted"].mean[j];
            let acc_weight = r.observables["ift_weight"].mean[j];
            assert!(
                (acc_weighted - weighted_mean[j]).abs()
                    <= ROUNDOFF * weighted_mean[j].abs().max(1.0),
                "mean Omega e^(-int Omega) at t = {}: {acc_weighted} vs {}",
                r.times[j],
                weighted_mean[j]
            );
            assert_relative_eq!(acc_weight, weight_mean[j], max_relative = ROUNDOFF);
        }
    }
}

// ---------------------------------------------------------------------------------------
// (f) the verdicts
// ---------------------------------------------------------------------------------------

/// Relative tolerance of the central differences of the closed forms in `exact`
/// (step 1e-5 in t or c: truncation h^2 |f'''| / 6 ~ 1e-10, round-off eps / h ~ 2e-11).
const CLOSED_FORM_FD: f64 = 1e-7;

fn central(f: impl Fn(f64) -> f64, x: f64) -> f64 {
    let h = 1e-5;
    (f(x + h) - f(x - h)) / (2.0 * h)
}

/// (f) `analysis::exact` returns Delta F = -ln(Z_t/Z_0) and d/dt Z_t/Z_0 of the closed forms: for
/// the stiffness ratio (Z_t/Z_0 = sqrt(k0/k(t)), rate 0 after the ramp, zero error) and for the
/// strain curvature (Z_t/Z_0 = e^{c s^2/2}, errors propagated from se(c)), to round-off and to 1e-7
/// for the derivatives; no reference for Unknown or beyond max_strain.
#[test]
fn exact_references_are_the_closed_forms_and_their_derivatives() {
    // Stiffness ratio, k0 = 2 -> k1 = 5 over 3: Z_t/Z_0 = sqrt(k0/k(t)).
    let (k0, k1, duration) = (2.0, 5.0, 3.0);
    let ramp = FreeEnergyReference::StiffnessRatio {
        stiffness: StiffnessSpec::Ramp { k0, k1, duration },
    };
    let k = |t: f64| k0 + (k1 - k0) * (t / duration).clamp(0.0, 1.0);
    let ratio = |t: f64| (k0 / k(t)).sqrt();
    for t in [0.4, 1.2, 2.5, 3.0, 4.5] {
        let (df, rate) = exact(&ramp, t).expect("known");
        assert_relative_eq!(df.value, -ratio(t).ln(), max_relative = ROUNDOFF);
        assert_relative_eq!(df.value, 0.5 * (k(t) / k0).ln(), max_relative = ROUNDOFF);
        // At and after the end of the ramp k is constant (the rate of [0, duration)).
        let want = if t < duration { central(ratio, t) } else { 0.0 };
        assert!(
            (rate.value - want).abs() <= CLOSED_FORM_FD * want.abs().max(1e-3),
            "t = {t}: d/dt Z_t/Z_0 = {} vs {want}",
            rate.value
        );
        assert_eq!((df.std_error, rate.std_error), (0.0, 0.0));
    }
    let constant = FreeEnergyReference::StiffnessRatio {
        stiffness: StiffnessSpec::Constant { k: 3.0 },
    };
    for reference in [constant, FreeEnergyReference::Zero] {
        let (df, rate) = exact(&reference, 1.0).expect("known");
        assert_eq!((df.value, rate.value), (0.0, 0.0));
    }
    assert!(exact(&FreeEnergyReference::Unknown("no closed form".into()), 1.0).is_none());

    // Strain curvature: Z_t/Z_0 = e^{c s^2/2}, s = gdot t; errors from se(c) alone.
    let (gdot, c, se) = (0.2, -150.0, 5.0);
    let curvature = |c: f64| FreeEnergyReference::StrainCurvature {
        gdot,
        curvature: CurvatureReference {
            value: c,
            std_error: se,
            max_strain: 0.1,
            source: "engine_invariants".into(),
        },
    };
    for t in [0.1, 0.3, 0.5] {
        let s = gdot * t;
        let (df, rate) = exact(&curvature(c), t).expect("known");
        assert_relative_eq!(df.value, -0.5 * c * s * s, max_relative = ROUNDOFF);
        assert_relative_eq!(df.std_error, 0.5 * s * s * se, max_relative = ROUNDOFF);
        let z = |t: f64| (0.5 * c * (gdot * t).powi(2)).exp();
        assert_relative_eq!(rate.value, central(z, t), max_relative = CLOSED_FORM_FD);
        let rate_of_c = |c: f64| exact(&curvature(c), t).expect("known").1.value;
        assert_relative_eq!(
            rate.std_error,
            central(rate_of_c, c).abs() * se,
            max_relative = CLOSED_FORM_FD
        );
    }
    // Beyond max_strain (s = 0.12 > 0.1) the quadratic is not a reference.
    assert!(exact(&curvature(c), 0.6).is_none());
}

/// Synthetic samples per judged claim: with sd 0.05 per sample the errors are 0.0025, so
/// the references' O(0.1-1) values are >= 40 standard errors away from a wrong sign.
const SYNTHETIC_SAMPLES: u64 = 400;
/// Spread of the synthetic int Omega and Omega e^{-int Omega}.
const SYNTHETIC_SD: f64 = 0.05;

/// The stiffness-ramp plan with an accumulator of synthetic samples that satisfy the exact
/// statements: -ln <e^{-int Omega}> = Delta F(t) and <Omega e^{-int Omega}> =
/// `sign` * (-d/dt Z_t/Z_0), with Gaussian scatter (seed 5).
fn synthetic(sign: f64) -> (Plan, SeriesAccumulator) {
    let plan =
        Plan::from_scene(&noneq::scenes::load("stiffness-ramp").expect("built-in")).expect("valid");
    let ctx = SeriesContext {
        samples: SYNTHETIC_SAMPLES,
        keep_series: false,
        unit: 1,
    };
    let noise = Normal::new(0.0, SYNTHETIC_SD).expect("sd > 0");
    let mut rng = Pcg64::seed_from_u64(5);
    let mut acc: Option<SeriesAccumulator> = None;
    for index in 0..SYNTHETIC_SAMPLES {
        let mut series = Series {
            values: vec![vec![0.0; plan.times.len()]; plan.observables.len()],
            ..Series::default()
        };
        for &t in &plan.times {
            let (df, rate) = exact(&plan.reference, t).expect("closed form");
            // -ln <e^{-(Delta F + sd^2/2 + N(0, sd^2))}> = Delta F.
            let x = df.value + 0.5 * SYNTHETIC_SD * SYNTHETIC_SD + noise.sample(&mut rng);
            let weighted = -sign * rate.value + noise.sample(&mut rng);
            series.int_omega.push(x);
            series.omega.push(weighted * x.exp());
        }
        let sample = SampleRecord {
            index,
            series,
            reverse_work: None,
        };
        match acc.as_mut() {
            None => acc = Some(SeriesAccumulator::first(&ctx, sample)),
            Some(a) => a.push(&ctx, sample),
        }
    }
    (plan, acc.expect("samples"))
}

/// (f) `identity_rows` judges every verdict time at the Bonferroni alpha SCENE_ALPHA / (judged
/// times) and passes `ift.exact` and `omega.exact` (omega = -d/dt Z_t/Z_0) on synthetic samples
/// that satisfy them, while `ift.paper` fails wherever Delta F > 0.1. Negative control: the samples
/// built with the wrong sign of the omega reference fail `omega.exact` at >= 3 times.
#[test]
fn identity_rows_judge_the_exact_statements_at_the_bonferroni_alpha() {
    let (plan, acc) = synthetic(1.0);
    let rows = identity_rows(&plan, &acc);
    assert_eq!(rows.len(), plan.verdict_times.len());
    let alpha = SCENE_ALPHA / plan.verdict_times.len() as f64;
    let mut rate_seen = false;
    for (row, &k) in rows.iter().zip(&plan.verdict_times) {
        let t = plan.times[k];
        assert_eq!(row.t, t);
        let (df, rate) = exact(&plan.reference, t).expect("closed form");
        assert_eq!(row.exact_delta_f.as_ref().map(|e| e.value), Some(df.value));
        rate_seen |= rate.value.abs() > 0.05;
        for v in &row.verdicts {
            assert_eq!(v.alpha, alpha, "{}: Bonferroni over the judged times", v.id);
        }
        for id in ["ift.exact", "omega.exact"] {
            let v = row.verdict(id).unwrap_or_else(|| panic!("{id}"));
            assert_eq!(v.verdict, "pass", "t = {t}: {v:?}");
        }
        // S(t) is the mean int Omega, <Omega> the mean Omega.
        assert!((row.entropy.value - df.value).abs() < 5.0 * SYNTHETIC_SD);
        if df.value > 0.1 {
            assert_eq!(
                row.verdict("ift.paper").expect("judged").verdict,
                "fail",
                "t = {t}"
            );
        }
    }
    assert!(rate_seen, "some judged time has a nonzero d/dt Z_t/Z_0");
    // Negative control: Omega e^{-int Omega} built with the wrong sign fails omega.exact
    // wherever the rate is not small.
    let (plan, wrong) = synthetic(-1.0);
    let failed = identity_rows(&plan, &wrong)
        .iter()
        .flat_map(|r| r.verdicts.iter())
        .filter(|v| v.id == "omega.exact" && v.verdict == "fail")
        .count();
    assert!(
        failed >= 3,
        "the wrong sign failed at {failed} judged times"
    );
}

/// Pairs of the synthetic Crooks check.
const CROOKS_PAIRS: u64 = 2000;

/// The stiffness-ramp plan with works that satisfy Crooks exactly: W_F ~ N(dF + v/2, v),
/// W_R ~ N(-dF + v/2, v) (Gaussian works with P_F(W)/P_R(-W) = e^{W - dF}), v = 1.
fn crooks_synthetic(delta_f: f64, seed: u64) -> (Plan, SeriesAccumulator) {
    let plan =
        Plan::from_scene(&noneq::scenes::load("stiffness-ramp").expect("built-in")).expect("valid");
    let ctx = SeriesContext {
        samples: CROOKS_PAIRS,
        keep_series: false,
        unit: 1,
    };
    let mut rng = Pcg64::seed_from_u64(seed);
    let f = Normal::new(delta_f + 0.5, 1.0).expect("sd > 0");
    let r = Normal::new(-delta_f + 0.5, 1.0).expect("sd > 0");
    let mut acc: Option<SeriesAccumulator> = None;
    for index in 0..CROOKS_PAIRS {
        let mut int_omega = vec![0.0; plan.times.len()];
        *int_omega.last_mut().expect("times") = f.sample(&mut rng);
        let sample = SampleRecord {
            index,
            series: Series {
                values: vec![vec![0.0; plan.times.len()]; plan.observables.len()],
                omega: vec![0.0; plan.times.len()],
                int_omega,
            },
            reverse_work: Some(r.sample(&mut rng)),
        };
        match acc.as_mut() {
            None => acc = Some(SeriesAccumulator::first(&ctx, sample)),
            Some(a) => a.push(&ctx, sample),
        }
    }
    (plan, acc.expect("pairs"))
}

/// (f) `crooks` passes `crooks.exact` and `bar.exact` and fails `bar.paper` on 2000 synthetic
/// Gaussian work pairs that satisfy Crooks with Delta F = ln 2, its slope is the binomial fit at
/// CROOKS_BINS_PER_SD bins per pooled sd, it reports from two pairs on and refuses a non-finite
/// work. Negative control: works of Delta F = 0 judged against ln 2 fail `bar.exact`.
#[test]
fn crooks_fits_at_the_documented_resolution_and_judges_bar() {
    let ln2 = std::f64::consts::LN_2;
    let (plan, acc) = crooks_synthetic(ln2, 7);
    let c = crooks(&plan, &acc).expect("works present");
    let get = |id: &str| {
        c.verdict(id)
            .unwrap_or_else(|| panic!("{id}"))
            .verdict
            .clone()
    };
    println!("{c:#?}");
    assert_eq!(c.t, *plan.times.last().expect("times"));
    assert_eq!(get("crooks.exact"), "pass");
    assert_eq!(get("bar.exact"), "pass");
    assert_eq!(get("bar.paper"), "fail");
    // The slope is the binomial fit at CROOKS_BINS_PER_SD bins per pooled sd of W_F, -W_R.
    let w = acc.works.as_ref().expect("works");
    let pooled: Vec<f64> = w
        .forward
        .iter()
        .copied()
        .chain(w.reverse.iter().map(|x| -x))
        .collect();
    let fit = ft_binomial_fit(
        &w.forward,
        &w.reverse,
        variance(&pooled).sqrt() / CROOKS_BINS_PER_SD,
        FT_MIN_BIN_COUNT,
    )
    .slope_estimate();
    assert_eq!(c.slope.value, fit.value);
    // Negative control: works of Delta F = 0 judged against ln 2 fail bar.exact.
    let (_, zero) = crooks_synthetic(0.0, 8);
    let wrong = crooks(&plan, &zero).expect("works present");
    let v = wrong.verdict("bar.exact").expect("bar.exact");
    assert_eq!(v.verdict, "fail", "{v:?}");
    // Two pairs are enough to report; a non-finite work is not judged.
    let mut few = acc.clone();
    if let Some(w) = few.works.as_mut() {
        w.forward.truncate(2);
        w.reverse.truncate(2);
    }
    assert!(crooks(&plan, &few).is_some());
    if let Some(w) = few.works.as_mut() {
        w.reverse[1] = f64::NAN;
    }
    assert!(crooks(&plan, &few).is_none());
}

/// The path loop refuses a step that does not advance the time (a state-limited step that
/// collapsed to 0) with an error naming the step, instead of looping forever; the same
/// schedule with a positive limit runs (control).
#[test]
fn a_step_that_does_not_advance_the_time_is_an_error() {
    let model = DampedOscillator::damped(1.0, 1.0, 0.5);
    let segments = vec![Segment {
        gdot: f64::NAN,
        stretches: vec![Stretch {
            start: 0.0,
            steps: 10,
            dt: 0.1,
        }],
    }];
    let run = |limit: f64| {
        let mut s = Phase1 { x: 1.0, p: 0.0 };
        run_path(
            |_| model,
            &mut Rk4,
            &NoInformation,
            &LimitedSteps(move |_: &Phase1| limit),
            &segments,
            &mut s,
            &mut (),
        )
    };
    match run(0.0) {
        Err(SimError::BlowUp { step, cause, .. }) => {
            assert_eq!(step, 1);
            assert!(cause.contains("does not advance"), "{cause}");
        }
        other => panic!("a zero step must be refused, got {other:?}"),
    }
    assert_eq!(run(0.05).expect("runs"), 20);
}

/// `trajectory` recording only step 0 returns the start itself (int Omega = 0, Omega(0)),
/// and a schedule whose first segment is empty still takes I at the first recorded start
/// as the reference of int Omega (control: the same path without the empty segment).
#[test]
fn the_start_is_recorded_whatever_the_schedule_begins_with() {
    let model = DampedOscillator::damped(1.0, 1.0, 0.5);
    let info = BetaH(2.5);
    let start = Phase1 { x: 0.3, p: -0.4 };
    let only_start =
        trajectory(&model, &info, &mut Rk4, &start, 0.0, 0.01, &[0], &[]).expect("runs");
    assert_eq!(only_start.times, vec![0.0]);
    assert_eq!(only_start.integral, vec![0.0]);
    assert_eq!(
        only_start.omega,
        vec![dissipation_function(&info, &model, &start, 0.0)]
    );
    let stretch = Stretch {
        start: 0.0,
        steps: 50,
        dt: 0.01,
    };
    let with_empty = vec![
        Segment {
            gdot: f64::NAN,
            stretches: vec![],
        },
        Segment {
            gdot: f64::NAN,
            stretches: vec![stretch],
        },
    ];
    let last = |segments: &[Segment]| {
        let mut s = start;
        let mut out = Vec::new();
        struct Last<'a>(&'a mut Vec<PathPoint>);
        impl<M: Model> Recorder<M> for Last<'_> {
            fn record(&mut self, _m: &M, _s: &M::State, at: &PathPoint) -> Result<(), SimError> {
                self.0.push(*at);
                Ok(())
            }
        }
        run_path(
            |_| model,
            &mut Rk4,
            &info,
            &FixedSteps,
            segments,
            &mut s,
            &mut Last(&mut out),
        )
        .expect("runs");
        out
    };
    let a = last(&with_empty);
    let b = last(&with_empty[1..]);
    assert_eq!(a, b);
    assert_eq!(a[0].int_omega, 0.0);
}
