//! Claim (docs/physics.md 3.7(b), (f)): for a start prepared by t0 of the first dynamics
//! (gdot0 = 0.1), the pointwise Omega along the second dynamics (gdot1 = 0.2) is
//! Omega(Gamma) = Omega_eq(Gamma_0(-t0)) + d/deps I(Gamma + eps w), w = v1 - v0, and the
//! derivative of I along w is the tangent of the backward flow with its contact events
//! timed (`PointwiseRate::EventTangent`, the default).
//!
//! The reference: the event-timed tangent on the backward lattice refined to dt/8
//! (REFERENCE_REFINEMENT). It converges at second order in the backward step (measured:
//! successive differences shrink by 4-16x per halving, `the_event_tangent_converges_
//! at_second_order`), and a smoothed difference of I along w (central, h = 4e-3 and 2e-3,
//! Richardson in h), which averages over the jumps of the discrete-map I, agrees with it.
//!
//! Gates (deterministic: fixed seeds; no randomness after the starts):
//! - the default rate at the paper's dt agrees with the reference within EVENT_TANGENT_TOL;
//! - NEGATIVE CONTROLS: the naive tangent (no events: d int Lambda = 0, no dashpot
//!   saltation, the spring Jacobian switched at the lattice) and the previous default (the
//!   central difference of the discrete-map I along w, `ShearGenerator`) miss the reference
//!   by more than 10 EVENT_TANGENT_TOL;
//! - along w = v0 the event tangent gives the exact iL0 I = beta Hdot_0(Gamma_0(-t0)) +
//!   Lambda(Gamma) - Lambda(Gamma_0(-t0)) (3.7(b)); the naive tangent misses it.
//!
//! Planted bugs (each run once against these tests, all caught): the sign of the int Lambda
//! jump flipped (the iL0 gate misses by 5.4e-3, the smoothed cross-check by 4.8e-3); the
//! saltation's sign flipped (2.1e-2, 4.7e-3); the spring Jacobian's switch within the step
//! dropped (all three gates; the default misses the dt/8 reference by 4.4e-3); the LE strain
//! term of a pair's separation dropped (all three; 9.2 along v0); the strain term of the
//! wrap dropped (the default gate, 1.9e-3; the linearisation gate, 4.0); the drift's shear
//! term dropped (the linearisation, iL0 and convergence gates, 0.16-0.31). The default gate alone shares its code with the
//! reference, so the sign bugs pass it: the cross-checks against independent formulas (iL0 I,
//! the smoothed difference) are what catch them.
//!
//! The accuracy-and-cost table of docs/physics.md 3.7(f) is the ignored test
//! `pointwise_omega_accuracy_and_cost_table`:
//! `cargo test --test pointwise_omega -- --ignored --nocapture --test-threads=1` (alone, so
//! that the wall times are not shared with other tests).

mod common;

use noneq::dynamics::{Model, PhasePoint};
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{paper, Configuration, Granular};
use noneq::identities::prepared_start::PointwiseRate;
use noneq::identities::{dissipation_function, PreparedStart};
use noneq::protocol::{Segment, Stretch};
use std::time::Instant;

type Paper = Granular<LinearDashpot, Sheared>;

/// The refinement of the backward lattice (dt / 8) at which the event-timed tangent is the
/// reference: its successive differences are <= 1e-7 there (measured, t0 <= 1).
const REFERENCE_REFINEMENT: u64 = 8;

/// Tolerance of the default pointwise Omega at the paper's dt against the reference: the
/// event-timed tangent's error is second order in the backward step, measured
/// |E(dt) - E(dt/8)| <= 1.5e-5 (four starts, t0 = 1; Omega ~ 1-6), so 1e-4 leaves a factor
/// ~7; the naive tangent and the difference of the discrete-map I miss by O(dt) per contact
/// event, 4e-4 to 7e-3 at the same starts.
const EVENT_TANGENT_TOL: f64 = 1e-4;

/// A negative control must miss the reference by more than this many EVENT_TANGENT_TOL.
const CONTROL_FACTOR: f64 = 10.0;

fn dynamics(gdot: f64) -> Paper {
    common::paper_sheared(gdot)
}

/// The preparation segment of the paper's schedule with t0 and the paper's dt.
fn preparation(t0: f64) -> Segment {
    common::paper_preparation(t0, paper::DT, 0.03)
}

/// Gamma(0) of the paper's preparation from canonical start (seed, i).
fn prepared(seed: u64, i: u64, prep: &Segment) -> Configuration {
    common::run_preparation(&common::paper_canonical(seed, i), prep).0
}

/// The information of the prepared start with the backward lattice refined `refine` times
/// (each stretch: steps x refine, dt / refine) and the given rate.
fn info(prep: &Segment, refine: u64, rate: PointwiseRate) -> PreparedStart<Paper> {
    PreparedStart {
        beta: paper::BETA,
        first: dynamics(prep.gdot),
        second: dynamics(paper::GDOT1),
        preparation: prep
            .stretches
            .iter()
            .map(|s| Stretch {
                steps: s.steps * refine,
                dt: s.dt / refine as f64,
                ..*s
            })
            .collect(),
        backward_stride: 1,
        drop_contraction: false,
        rate,
    }
}

/// The pointwise Omega of `info` at Gamma (t = 0, the second dynamics).
fn omega(info: &PreparedStart<Paper>, s: &Configuration) -> f64 {
    dissipation_function(info, &info.second, s, 0.0)
}

/// d/deps I(Gamma + eps w) by the event-timed tangent on the lattice refined `refine` times.
fn event_tangent(prep: &Segment, refine: u64, s: &Configuration) -> f64 {
    let info = info(prep, refine, PointwiseRate::EventTangent);
    let w = info.shear_direction(s).expect("gdot1 != gdot0");
    info.information_tangent::<true>(s, &w).expect("runs").2
}

/// The smoothed difference of I along w on the lattice refined `refine` times: central
/// differences with h and h/2 (h well above the jump scale of the discrete-map I), combined
/// by Richardson, (4 D(h/2) - D(h)) / 3.
fn smoothed_difference(prep: &Segment, refine: u64, s: &Configuration, h: f64) -> f64 {
    let info = info(prep, refine, PointwiseRate::EventTangent);
    let w = info.shear_direction(s).expect("gdot1 != gdot0");
    let d = |h: f64| {
        let (mut a, mut b) = (s.clone(), s.clone());
        a.axpy(h, &w);
        b.axpy(-h, &w);
        (info.at_switch(&a) - info.at_switch(&b)) / (2.0 * h)
    };
    (4.0 * d(0.5 * h) - d(h)) / 3.0
}

/// The reference pointwise Omega: Omega_eq at the end of the backward path on the refined
/// lattice plus the event-timed tangent there.
fn reference_omega(prep: &Segment, s: &Configuration) -> f64 {
    let fine = info(prep, REFERENCE_REFINEMENT, PointwiseRate::EventTangent);
    omega(&fine, s)
}

/// The event-timed tangent at dt, dt/2, dt/4 and dt/8 of the backward lattice converges:
/// the largest error over three starts against dt/16 falls by at least 2 per halving down to
/// dt/4 (order >= 1; measured order ~2-3), and is below EVENT_TANGENT_TOL / 10 at the
/// reference's dt/8; the smoothed difference of I at dt/8 agrees with it within SMOOTHED_TOL.
#[test]
fn the_event_tangent_converges_at_second_order() {
    /// Agreement of the smoothed difference with the tangent: the Richardson truncation
    /// error at h = 4e-3 plus the jumps of the discrete-map I (h_step 2 zeta/m ~ 1.7e-7 each
    /// at dt/8) over 2h; measured <= 2e-4 here, so 1e-3.
    const SMOOTHED_TOL: f64 = 1e-3;
    let prep = preparation(1.0);
    let refinements = [1, 2, 4, 8];
    let mut worst = [0.0f64; 4];
    let mut smoothed_miss = 0.0f64;
    for i in 0..3 {
        let s = prepared(85, i, &prep);
        let finest = event_tangent(&prep, 16, &s);
        let e: Vec<f64> = refinements
            .iter()
            .map(|&k| event_tangent(&prep, k, &s))
            .collect();
        for (w, e) in worst.iter_mut().zip(&e) {
            *w = w.max((e - finest).abs());
        }
        let smoothed = smoothed_difference(&prep, REFERENCE_REFINEMENT, &s, 4e-3);
        smoothed_miss = smoothed_miss.max((smoothed - e[3]).abs());
        println!("start {i}: E(dt/k), k = {refinements:?}: {e:?}; dt/16: {finest}; smoothed difference at dt/8: {smoothed}");
    }
    let orders: Vec<f64> = worst.windows(2).map(|p| (p[0] / p[1]).log2()).collect();
    let worst_text: Vec<String> = worst.iter().map(|w| format!("{w:.2e}")).collect();
    println!(
        "max |E(dt/k) - E(dt/16)| = {worst_text:?}, orders {orders:.2?}; |smoothed - E(dt/8)| <= {smoothed_miss:.2e}"
    );
    assert!(
        orders[..2].iter().all(|&p| p >= 1.0),
        "not converging: {orders:?}"
    );
    assert!(worst[3] <= 0.1 * EVENT_TANGENT_TOL, "{:e}", worst[3]);
    assert!(smoothed_miss <= SMOOTHED_TOL, "{smoothed_miss:e}");
}

/// The default pointwise Omega at the paper's dt agrees with the reference within
/// EVENT_TANGENT_TOL; the naive tangent and the previous default (difference of the
/// discrete-map I along w) miss it by more than CONTROL_FACTOR times that.
#[test]
fn the_default_rate_agrees_with_the_reference_and_the_naive_tangent_does_not() {
    let prep = preparation(1.0);
    let default = info(&prep, 1, PointwiseRate::EventTangent);
    assert_eq!(
        noneq::identities::prepared_start::PointwiseRate::EventTangent,
        default.rate
    );
    let (mut worst, mut naive_miss, mut difference_miss) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..4 {
        let s = prepared(86, i, &prep);
        let reference = reference_omega(&prep, &s);
        worst = worst.max((omega(&default, &s) - reference).abs());
        let naive = info(&prep, 1, PointwiseRate::NaiveTangent);
        naive_miss = naive_miss.max((omega(&naive, &s) - reference).abs());
        let difference = info(&prep, 1, PointwiseRate::ShearGenerator);
        difference_miss = difference_miss.max((omega(&difference, &s) - reference).abs());
    }
    println!(
        "|default - reference| <= {worst:.2e}; naive tangent misses by up to {naive_miss:.2e}, difference of the discrete-map I by {difference_miss:.2e}"
    );
    assert!(worst <= EVENT_TANGENT_TOL, "default misses by {worst:e}");
    for (name, miss) in [
        ("naive tangent", naive_miss),
        ("difference along w", difference_miss),
    ] {
        assert!(
            miss > CONTROL_FACTOR * EVENT_TANGENT_TOL,
            "control `{name}` is not caught: {miss:e}"
        );
    }
}

/// Along w = v0 (the first dynamics' own velocity) the derivative of I is exact:
/// iL0 I(Gamma) = beta Hdot_0(Gamma_0(-t0)) + Lambda(Gamma) - Lambda(Gamma_0(-t0)) (3.7(b)),
/// up to the O(dt^2) difference of the leapfrog map from the flow (1.4e-4 at dt, 6e-6 at
/// dt/8: measured). On the reference lattice (dt/8) the event-timed tangent gives it within
/// EVENT_TANGENT_TOL; the naive tangent misses the contact changes (at least one start by
/// more than CONTROL_FACTOR EVENT_TANGENT_TOL).
#[test]
fn the_event_tangent_along_the_first_dynamics_is_the_il0_identity() {
    let prep = preparation(1.0);
    let info = info(&prep, REFERENCE_REFINEMENT, PointwiseRate::EventTangent);
    let first = &info.first;
    let (mut worst, mut naive_miss) = (0.0f64, 0.0f64);
    for i in 0..4 {
        let s = prepared(87, i, &prep);
        let mut v0 = s.clone();
        first.velocity(&s, 0.0, &mut v0);
        let (past, _) = info.past(&s).expect("runs");
        let exact = paper::BETA * first.energy_rate(&past, -1.0) - first.contraction(&past, -1.0)
            + first.contraction(&s, 0.0);
        let event = info.information_tangent::<true>(&s, &v0).expect("runs").2;
        let naive = info.information_tangent::<false>(&s, &v0).expect("runs").2;
        println!("start {i}: iL0 I = {exact:.7}, event tangent {event:.7}, naive {naive:.7}");
        worst = worst.max((event - exact).abs());
        naive_miss = naive_miss.max((naive - exact).abs());
    }
    println!("|event - iL0 I| <= {worst:.2e}; naive misses by up to {naive_miss:.2e}");
    assert!(worst <= EVENT_TANGENT_TOL, "{worst:e}");
    assert!(
        naive_miss > CONTROL_FACTOR * EVENT_TANGENT_TOL,
        "naive tangent not caught: {naive_miss:e}"
    );
}

/// The naive tangent is the exact derivative of the discrete-map I wherever that has one: it
/// agrees with the central difference of I along w with h = 1e-6 (no contact change at a
/// lattice point within +-h at these starts; difference error: truncation ~h^2 d^3 I and
/// round-off eps |I| / h ~ 1e-8) within LINEARISATION_TOL. This checks the linearised step
/// maps (kicks, drift, LE offset and wrap, implicit kick) against the map itself. The
/// event-timed tangent is not that derivative: it differs from the difference by more than
/// CONTROL_FACTOR EVENT_TANGENT_TOL at some start.
#[test]
fn the_naive_tangent_is_the_derivative_of_the_discrete_map() {
    /// Measured 2.0e-7 (2026-12-25; four starts, t0 = 1; h = 1e-5 and 1e-7 differ by 1e-6),
    /// times ~50.
    const LINEARISATION_TOL: f64 = 1e-5;
    let prep = preparation(1.0);
    let info = info(&prep, 1, PointwiseRate::NaiveTangent);
    let (mut worst, mut event_gap) = (0.0f64, 0.0f64);
    for i in 0..4 {
        let s = prepared(89, i, &prep);
        let w = info.shear_direction(&s).expect("gdot1 != gdot0");
        let h = 1e-6;
        let (mut a, mut b) = (s.clone(), s.clone());
        a.axpy(h, &w);
        b.axpy(-h, &w);
        let difference = (info.at_switch(&a) - info.at_switch(&b)) / (2.0 * h);
        let naive = info.information_tangent::<false>(&s, &w).expect("runs").2;
        let event = info.information_tangent::<true>(&s, &w).expect("runs").2;
        println!("start {i}: difference {difference:.9}, naive {naive:.9}, event {event:.9}");
        worst = worst.max((naive - difference).abs());
        event_gap = event_gap.max((event - difference).abs());
    }
    println!("|naive - difference| <= {worst:.2e}; the event-timed tangent differs by up to {event_gap:.2e}");
    assert!(worst <= LINEARISATION_TOL, "{worst:e}");
    assert!(
        event_gap > CONTROL_FACTOR * EVENT_TANGENT_TOL,
        "the event terms vanish? {event_gap:e}"
    );
}

/// Median wall time of `f` over `n` calls, and its last value.
fn timed(n: usize, mut f: impl FnMut() -> f64) -> (f64, f64) {
    let mut times = Vec::with_capacity(n);
    let mut v = f64::NAN;
    for _ in 0..n {
        let t = Instant::now();
        v = f();
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    (times[n / 2], v)
}

/// The accuracy-and-cost table of docs/physics.md 3.7(f): each rate's |Omega - reference| at
/// the paper's dt (four starts per t0) and its median wall time per evaluation over that of
/// one backward run, in the same run.
#[test]
#[ignore = "measurement for docs/physics.md 3.7(f) (~5 s; wall-time ratios need a quiet machine)"]
fn pointwise_omega_accuracy_and_cost_table() {
    let rates = [
        PointwiseRate::PaperDifference,
        PointwiseRate::ShearGenerator,
        PointwiseRate::NaiveTangent,
        PointwiseRate::EventTangent,
    ];
    println!("| t0 | rate | max abs error | median abs error | cost / backward run |");
    println!("|---|---|---|---|---|");
    for t0 in [0.3, 1.0, 5.0] {
        let prep = preparation(t0);
        let starts: Vec<Configuration> = (0..4).map(|i| prepared(88, i, &prep)).collect();
        let references: Vec<f64> = starts.iter().map(|s| reference_omega(&prep, s)).collect();
        let smoothed: Vec<f64> = starts
            .iter()
            .map(|s| {
                let fine = info(&prep, REFERENCE_REFINEMENT, PointwiseRate::EventTangent);
                let (past, _) = fine.past(s).expect("runs");
                let first = &fine.first;
                let along_first = paper::BETA * first.energy_rate(&past, -t0)
                    - first.contraction(&past, -t0)
                    + first.contraction(s, 0.0);
                along_first - first.contraction(s, 0.0)
                    + smoothed_difference(&prep, REFERENCE_REFINEMENT, s, 4e-3)
            })
            .collect();
        let base = info(&prep, 1, PointwiseRate::EventTangent);
        let misses: Vec<f64> = smoothed
            .iter()
            .zip(&references)
            .map(|(a, b)| (a - b).abs())
            .collect();
        println!(
            "| {t0} | smoothed difference at dt/8 (cross-check) | {:.1e} | - | - |",
            misses.iter().copied().fold(0.0, f64::max)
        );
        let own = starts
            .iter()
            .map(|s| {
                (event_tangent(&prep, 16, s) - event_tangent(&prep, REFERENCE_REFINEMENT, s)).abs()
            })
            .fold(0.0, f64::max);
        println!("| {t0} | reference's own change dt/8 -> dt/16 | {own:.1e} | - | - |");
        for rate in rates {
            let inf = info(&prep, 1, rate);
            let mut errors = Vec::new();
            let mut cost = Vec::new();
            for (s, r) in starts.iter().zip(&references) {
                let (backward, _) = timed(5, || base.past(s).expect("runs").1);
                let (wall, v) = timed(5, || omega(&inf, s));
                errors.push((v - r).abs());
                cost.push(wall / backward);
            }
            let max = errors.iter().copied().fold(0.0, f64::max);
            errors.sort_by(f64::total_cmp);
            cost.sort_by(f64::total_cmp);
            println!(
                "| {t0} | {rate:?} | {max:.1e} | {:.1e} | {:.2} |",
                0.5 * (errors[1] + errors[2]),
                0.5 * (cost[1] + cost[2])
            );
        }
    }
}
