//! Claim (docs/physics.md 3.7, paper Eq. (40)): for a start prepared by t0 of the first
//! dynamics (gdot0 = 0.1) from a canonical ensemble, the information at t = 0 is
//! I(Gamma) = beta H(Gamma_0(-t0)) + int_{-t0}^0 Lambda, and the backward flow (momenta
//! flipped, conjugate dynamics on the preparation's own lattice, flipped back) evaluates it.
//!
//! Exact check: at the end of the actual preparation, the backward flow of Gamma(0) must
//! give back beta H(Gamma(-t0)) + int Lambda of the forward run (the symmetric leapfrog is
//! inverted by its conjugate up to round-off, tests/time_reversal.rs; the trapezoid sums of
//! Lambda on the mirrored lattice are the same numbers). Tolerance SWITCH_TOL: the return
//! error of positions is <= 1e-12 over t0 = 1 (round-off amplified by at most e^{lambda t0},
//! lambda measured below), and I ~ beta H ~ 60 has |dI/dGamma| ~ beta k d ~ 250, so 1e-9
//! absolute covers it by 4 orders; any wrong term is >= 1e-3 (below). Through the scene runner
//! the path loop's int Omega (referred to beta H at -t0) is then 0 on [-t0, 0].
//!
//! Negative controls (each must miss by far more than SWITCH_TOL):
//! - the int Lambda term dropped from I (misses by |int Lambda| = 2 zeta n_c t0 / m ~ 0.03);
//! - I = beta H at the current point (the printed I for t0 = 0, applied to a t0 > 0 start);
//!
//! Measured also: the backward flow on a uniform lattice of step 0.004 instead of the
//! preparation's (the inverse of another map) misses by the O(dt^2) error of the trajectory.

mod common;

use noneq::dynamics::Model;
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{paper, Configuration, Granular};
use noneq::identities::prepared_start::PointwiseRate;
use noneq::identities::{dissipation_function, BetaH, Information, PreparedStart};
use noneq::integrators::Leapfrog;
use noneq::protocol::{Segment, Stretch};

/// Absolute tolerance of I(Gamma(0)) by the backward flow against the forward value (file doc).
const SWITCH_TOL: f64 = 1e-9;
/// Smallest miss a negative control must show: 1e6 SWITCH_TOL.
const CONTROL_MIN: f64 = 1e-3;

type Paper = Granular<LinearDashpot, Sheared>;

fn dynamics(gdot: f64) -> Paper {
    common::paper_sheared(gdot)
}

fn canonical(seed: u64, i: u64) -> Configuration {
    common::paper_canonical(seed, i)
}

/// The preparation segment of the paper's schedule with t0 (output interval 0.03).
fn preparation(t0: f64) -> Segment {
    preparation_with(t0, paper::DT)
}

/// The same with nominal step `dt`.
fn preparation_with(t0: f64, dt: f64) -> Segment {
    common::paper_preparation(t0, dt, 0.03)
}

/// Gamma(0) and the exact forward I: beta H(Gamma(-t0)) + int Lambda of the preparation.
fn prepared(start: &Configuration, prep: &Segment) -> (Configuration, f64) {
    let (s, int_lambda) = common::run_preparation(start, prep);
    let h0 = paper::BETA * dynamics(0.1).energy(start, 0.0);
    (s, h0 + int_lambda)
}

fn info(prep: &Segment) -> PreparedStart<Paper> {
    PreparedStart {
        beta: paper::BETA,
        first: dynamics(prep.gdot),
        second: dynamics(0.2),
        preparation: prep.stretches.clone(),
        backward_stride: 1,
        drop_contraction: false,
        rate: PointwiseRate::EventTangent,
    }
}

/// The backward flow of the prepared Gamma(0) gives back beta H(Gamma(-t0)) + int Lambda of the
/// forward preparation within SWITCH_TOL; int Lambda dropped and I = beta H at the current
/// point miss by far more.
#[test]
fn the_backward_flow_gives_back_the_preparations_information() {
    let prep = preparation(1.0);
    let mut worst = 0.0f64;
    let (mut dropped, mut current, mut other_lattice) = (f64::MAX, f64::MAX, f64::MAX);
    for i in 0..4 {
        let start = canonical(81, i);
        let (s, exact) = prepared(&start, &prep);
        let good = info(&prep);
        let err = (good.at_switch(&s) - exact).abs();
        worst = worst.max(err);
        let no_lambda = PreparedStart {
            drop_contraction: true,
            ..good.clone()
        };
        dropped = dropped.min((no_lambda.at_switch(&s) - exact).abs());
        let here = BetaH(paper::BETA).value(&dynamics(0.2), &s, 0.0);
        current = current.min((here - exact).abs());
        let steps = 250;
        let uniform = PreparedStart {
            preparation: vec![Stretch {
                start: -1.0,
                steps,
                dt: 1.0 / steps as f64,
            }],
            ..good
        };
        other_lattice = other_lattice.min((uniform.at_switch(&s) - exact).abs());
    }
    println!(
        "|I_backward - I_forward| <= {worst:.2e}; controls (smallest miss): no int Lambda {dropped:.3e}, beta H(Gamma(0)) {current:.3e}, lattice dt = 0.004 {other_lattice:.3e}"
    );
    assert!(worst <= SWITCH_TOL, "backward flow misses by {worst:e}");
    // Another lattice inverts another map: I is then off by the O(dt^2) trajectory error
    // of the preparation (a measurement of I against dt, not a wrong formula).
    assert!(other_lattice > 1e3 * worst.max(f64::EPSILON));
    for (name, miss) in [
        ("no int Lambda", dropped),
        ("beta H at the current point", current),
    ] {
        assert!(
            miss >= CONTROL_MIN,
            "control `{name}` is not caught: {miss:e}"
        );
    }
}

/// Through the scene runner: paper-fig2 (t0 = 1) records int Omega = 0 on [-t0, 0] (the
/// ensemble's own information) and finite values after.
#[test]
fn the_scene_runner_refers_int_omega_to_the_switch() {
    let mut scene = noneq::scenes::load("paper-fig2").expect("built-in");
    // The preparation's own lattice (the scene's stride 3 is tests/information_stride.rs's).
    scene.integrator.information_stride = None;
    scene.samples = 4;
    scene.duration = 0.2;
    scene.output.interval = 0.1;
    scene.output.observables = vec![
        noneq::observables::Observable::IntOmega,
        noneq::observables::Observable::Omega,
    ];
    let (r, seen) = common::scene_series(&scene);
    let mut worst = 0.0f64;
    let mut after = Vec::new();
    for (_, x) in seen {
        for (k, t) in r.times.iter().enumerate() {
            if *t <= 1e-12 {
                worst = worst.max(x.values[0][k].abs());
                if *t < -1e-12 {
                    assert_eq!(x.values[1][k], 0.0, "Omega = 0 during the preparation");
                }
            } else {
                after.push(x.values[0][k]);
            }
        }
    }
    println!("|int Omega| on [-1, 0] <= {worst:.2e}; int_0^t Omega after: {after:?}");
    assert!(worst <= SWITCH_TOL);
    assert!(after.iter().all(|v| v.is_finite() && v.abs() > CONTROL_MIN));
}

/// Absolute tolerance of the pointwise Omega against Omega_eq(Gamma_0(-t0)) when the two
/// dynamics agree: the default rate (`EventTangent`) then has no difference at all, only the same
/// phase functions at the same backward end point, so round-off (1e-12 of Omega ~ 2).
const POINTWISE_TOL: f64 = 1e-10;

/// docs/physics.md 3.7(b) with gdot1 = gdot0: the rate of I along the first dynamics minus
/// Lambda is Omega_eq (41) at gdot0 evaluated where the backward path ends,
/// iL0 I(Gamma) - Lambda(Gamma) = Omega_eq(Gamma_0(-t0)). The default rate (`EventTangent`)
/// must give it; the paper's difference of the discrete-map I (dtau = 1e-5) is measured
/// against it and misses (I of the discrete backward map is only piecewise smooth), and
/// Omega_eq at the current point (the t0 = 0 formula) misses by O(1).
#[rstest::rstest]
#[case(0.003)]
#[case(0.0015)]
#[case(0.00075)]
fn the_pointwise_omega_along_the_first_dynamics_is_omega_eq_at_the_start_of_the_past(
    #[case] dt: f64,
) {
    let prep = preparation_with(1.0, dt);
    let along_first = PreparedStart {
        second: dynamics(prep.gdot),
        ..info(&prep)
    };
    let paper_difference = PreparedStart {
        rate: PointwiseRate::PaperDifference,
        ..along_first.clone()
    };
    let first = dynamics(prep.gdot);
    let (mut worst, mut paper_miss, mut control) = (0.0f64, 0.0f64, f64::MAX);
    for i in 0..4 {
        let (s, _) = prepared(&canonical(82, i), &prep);
        let omega = dissipation_function(&along_first, &first, &s, 0.0);
        let fd = dissipation_function(&paper_difference, &first, &s, 0.0);
        let (past, _) = along_first.past(&s).expect("backward flow");
        let exact = dissipation_function(&BetaH(paper::BETA), &first, &past, -1.0);
        let here = dissipation_function(&BetaH(paper::BETA), &first, &s, 0.0);
        worst = worst.max((omega - exact).abs());
        paper_miss = paper_miss.max((fd - exact).abs());
        control = control.min((here - exact).abs());
    }
    println!(
        "dt = {dt}: |Omega - Omega_eq(Gamma_0(-t0))| <= {worst:.2e}; the paper's difference misses by up to {paper_miss:.3e}; Omega_eq(Gamma) by >= {control:.3}"
    );
    assert!(worst <= POINTWISE_TOL, "{worst:e}");
    assert!(
        paper_miss > 1e3 * POINTWISE_TOL,
        "the paper's difference is exact here?"
    );
    assert!(control >= CONTROL_MIN, "control not caught: {control:e}");
}

/// Along a path of the second dynamics (gdot1 = 0.2, t in [0, 0.3], 100 steps) from four
/// prepared starts: the trapezoid sum of the pointwise Omega against the end-point int Omega
/// (exact for the discrete map, 3.7(a)), for the three rates. Measured, and bounded for the
/// default (`EventTangent`): PATH_TOL. Negative controls: the difference of the discrete-map I
/// along w (`ShearGenerator`, the previous default) exceeds PATH_TOL; the trapezoid of Omega_eq
/// at the current point (the t0 = 0 formula) misses the same end-point integral by O(1).
#[test]
fn the_pointwise_omega_integrates_to_the_end_point_int_omega() {
    let prep = preparation(1.0);
    let second = dynamics(0.2);
    let omega_eq =
        move |s: &Configuration, t: f64| dissipation_function(&BetaH(paper::BETA), &second, s, t);
    let mut control = f64::MAX;
    let mut rows = Vec::new();
    for rate in [
        PointwiseRate::EventTangent,
        PointwiseRate::ShearGenerator,
        PointwiseRate::PaperDifference,
    ] {
        let info = PreparedStart {
            rate,
            ..info(&prep)
        };
        let mut worst = 0.0f64;
        for i in 0..4 {
            let (s, _) = prepared(&canonical(83, i), &prep);
            let path = noneq::identities::trajectory(
                &dynamics(0.2),
                &info,
                &mut Leapfrog::new(),
                &s,
                0.0,
                paper::DT,
                &[100],
                &[&omega_eq],
            )
            .expect("runs");
            worst = worst.max((path.integral_trapezoid[0] - path.integral[0]).abs());
            control = control.min((path.extras[0][0] - path.integral[0]).abs());
        }
        println!("{rate:?}: |trapezoid of Omega - end-point int Omega| <= {worst:.3e}");
        rows.push(worst);
    }
    println!("control, Omega_eq(Gamma): misses by >= {control:.3}");
    assert!(rows[0] <= PATH_TOL, "{}", rows[0]);
    assert!(
        rows[1] > PATH_TOL,
        "the difference along w is not caught: {}",
        rows[1]
    );
    assert!(control > 10.0 * PATH_TOL, "control not caught: {control}");
}

/// Bound on |trapezoid of the default pointwise Omega - end-point int Omega| over t = 0.3:
/// measured 7.9e-5 at four starts with the event-timed tangent (the trapezoid's O(dt^2) error
/// is ~1e-6; the rest is the discrete-map I's jumps at the end points against the continuous
/// rate), times ~4. The previous default, the difference of the discrete-map I along w,
/// misses by 3.1e-3 and must fail it (docs/physics.md 3.7(f)).
const PATH_TOL: f64 = 3e-4;

/// At an output time the path loop takes I and dI/dt from one call
/// (`Information::value_and_rate`): for the tangent rates one backward run carrying the
/// tangent instead of a plain backward run for I plus the tangent run for the rate. Both
/// numbers must be bitwise those of `value` and `time_derivative` (the tangent integrator
/// steps the state exactly as the leapfrog), for both tangents and for w = 0 (gdot1 = gdot0,
/// no tangent at all). A planted difference (I from the tangent run without int Lambda, or
/// Omega_eq's past taken from another lattice) breaks the equality.
#[rstest::rstest]
#[case::event_tangent(PointwiseRate::EventTangent, 0.2)]
#[case::naive_tangent(PointwiseRate::NaiveTangent, 0.2)]
#[case::without_shear_change(PointwiseRate::EventTangent, 0.1)]
#[case::paper_difference(PointwiseRate::PaperDifference, 0.2)]
fn one_backward_run_gives_i_and_its_rate_bitwise(#[case] rate: PointwiseRate, #[case] gdot1: f64) {
    let prep = preparation(1.0);
    let prepared_start = PreparedStart {
        rate,
        second: dynamics(gdot1),
        ..info(&prep)
    };
    let second = dynamics(gdot1);
    for i in 0..3 {
        let (s, _) = prepared(&canonical(84, i), &prep);
        for t in [0.0, 0.3] {
            let (value, rate_of_i) = prepared_start.value_and_rate(&second, &s, t);
            let separate = (
                prepared_start.value(&second, &s, t),
                prepared_start.time_derivative(&second, &s, t),
            );
            assert!(value.is_finite() && rate_of_i.is_finite());
            assert_eq!(
                (value.to_bits(), rate_of_i.to_bits()),
                (separate.0.to_bits(), separate.1.to_bits()),
                "start {i}, t = {t}: {:?} vs {separate:?}",
                (value, rate_of_i)
            );
        }
    }
}
