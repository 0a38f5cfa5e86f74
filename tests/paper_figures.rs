//! The paper's Figs 1 and 3 (t0 = 0) through the scene runner: the built-in `paper-fig1`
//! scene (N = 18, phi = 0.66, zeta = 0.00045, canonical at 1/beta = 0.004, gdot1 = 0.2,
//! dt = 0.003, outputs every 0.03 up to t = 5) at a reduced sample count.
//!
//! Fig 1 claims <Omega(t)> >= 0 (17) and an entropy S(t) = int_0^t <Omega> (18) that grows.
//! Fig 3 plots omega(t) (19); with the corrected sign, omega(t) = <Omega e^{-int Omega}> =
//! -d/dt <e^{-int Omega}> path by path, which the runner's two observables must satisfy.

use noneq::engine::dispatch::Observers;
use noneq::results::RunResult;
use noneq::scenes;
use noneq::shards::run_scene;
use noneq::stats::gate::Gate;
use noneq::stats::summary::Estimate;
use noneq::stats::tolerances::DEFAULT_ALPHA;

/// Samples for the Fig 1 gates: <Omega(t)> has a standard error ~ 0.5 sqrt(64/n) near t = 0
/// (measured: 0.47 at n = 64) and grows to ~ 20 by t ~ 1, so n = 256 resolves the sign at
/// every t beyond the first few outputs, where <Omega> -> 0 and the one-sided gate passes.
const FIG1_SAMPLES: u64 = 256;

fn run(samples: u64, seed: u64, duration: f64, interval: f64) -> RunResult {
    let mut s = scenes::load("paper-fig1").expect("built-in scene");
    s.samples = samples;
    s.seed = seed;
    s.duration = duration;
    s.output.interval = interval;
    run_scene(&s, &Observers::NONE).expect("the paper's scene runs")
}

/// Claims (17) and (18) on the whole grid, t in [0, 5] (167 times): <Omega(t)> >= 0 and
/// S(t) = <int_0^t Omega> >= 0. Estimator: ensemble mean, s/sqrt(n) error; one-sided gates
/// with a Bonferroni alpha = 1e-3 / 167 per time so the family false-alarm rate is 1e-3.
/// With Z(s) changing, S(t) >= 0 still holds (S >= Delta F >= 0, tests/identities_granular.rs).
/// Negative control: the same gates on a sign-flipped Omega (the wrong sign of beta dH/dt and
/// Lambda) fail once <Omega> is resolved.
#[test]
fn fig1_omega_and_entropy_are_nonnegative() {
    let r = run(FIG1_SAMPLES, 101, 5.0, 0.03);
    let times = r.times.len();
    let gate = Gate::new("Fig 1", DEFAULT_ALPHA / (2 * times) as f64);
    let series = |name: &str, k: usize| {
        let o = &r.observables[name];
        Estimate::new(
            o.mean[k],
            o.std_error[k].unwrap_or(f64::INFINITY),
            r.samples as f64,
        )
    };
    let mut flipped_failures = 0;
    for k in 1..times {
        let omega = series("omega_eq", k);
        gate.check_at_least(&omega, 0.0).assert_pass();
        gate.check_at_least(&series("int_omega", k), 0.0)
            .assert_pass();
        let flipped = Estimate::new(-omega.value, omega.std_error, omega.n_eff);
        if gate.check_at_least(&flipped, 0.0).is_fail() {
            flipped_failures += 1;
        }
    }
    let last = times - 1;
    println!(
        "t = {:.2}: <Omega> = {:.3} ± {:.3}, S = {:.2} ± {:.2}; sign-flipped Omega rejected at {flipped_failures}/{} times",
        r.times[last],
        r.observables["omega_eq"].mean[last],
        r.observables["omega_eq"].std_error[last].unwrap_or(f64::NAN),
        r.observables["int_omega"].mean[last],
        r.observables["int_omega"].std_error[last].unwrap_or(f64::NAN),
        times - 1
    );
    assert!(
        flipped_failures > times / 2,
        "negative control: the gate must see a wrong sign"
    );
}

/// Band for the measured convergence order of the check below: both error sources (the
/// trapezoid rule for int f over one step, and the leapfrog's O(dt^2) energy oscillation
/// that makes beta dH/dt along the discrete path differ from beta (-2R - gdot V sigma_xy)
/// at the discrete points) are second order; contact events and the finite sample of
/// paths scatter the ratio, so 2 ± 0.5.
const FIG3_ORDER_BAND: f64 = 0.5;

/// RMS over paths and steps of dw/dt + s f, where w = e^{-int Omega} (the runner's
/// `ift_weight`), f = Omega e^{-int Omega} (`omega_weighted`) trapezoid-averaged over the
/// step, and s = +1 for the corrected sign of (19), -1 for the printed one.
fn fig3_residual(dt: f64, sign: f64) -> f64 {
    let mut s = scenes::load("paper-fig1").expect("built-in scene");
    s.samples = 16;
    s.seed = 103;
    s.duration = 0.3;
    s.integrator.dt = dt;
    s.output.interval = dt;
    let r = run_scene(&s, &Observers::NONE).expect("runs");
    let w = r.observables["ift_weight"]
        .per_sample
        .as_ref()
        .expect("kept");
    let om = r.observables["omega_weighted"]
        .per_sample
        .as_ref()
        .expect("kept");
    let (mut sum, mut n) = (0.0, 0.0);
    for (wi, f) in w.iter().zip(om) {
        for k in 0..r.times.len() - 1 {
            let h = r.times[k + 1] - r.times[k];
            let residual = (wi[k + 1] - wi[k]) / h + sign * 0.5 * (f[k] + f[k + 1]);
            sum += residual * residual;
            n += 1.0;
        }
    }
    (sum / n).sqrt()
}

/// Claim: omega(t) of Fig 3, computed as Omega(t) e^{-int Omega} (corrected sign of (19)),
/// is -d/dt of e^{-int Omega} along every path: the step-by-step rate of the runner's
/// `ift_weight` equals minus the step-averaged `omega_weighted`, up to an O(dt^2) residual
/// (measured order from dt = 0.003 and 0.0015, 16 paths to t = 0.3, the same starts).
/// Deterministic. This is also why a pointwise Omega (the paper's finite-difference dI/dt)
/// and the end-point int Omega agree only to O(dt^2 omega_max^2) (~ 0.3% at dt = 0.003).
/// Negative control: the printed sign (19), +Omega e^{-int Omega}, leaves a residual that
/// does not shrink with dt.
#[test]
fn fig3_omega_is_minus_the_rate_of_the_ift_weight() {
    let (coarse, fine) = (fig3_residual(0.003, 1.0), fig3_residual(0.0015, 1.0));
    let order = (coarse / fine).log2();
    let (wrong_coarse, wrong_fine) = (fig3_residual(0.003, -1.0), fig3_residual(0.0015, -1.0));
    let wrong_order = (wrong_coarse / wrong_fine).log2();
    println!(
        "rms residual {coarse:.3e} (dt = 0.003), {fine:.3e} (dt = 0.0015): order {order:.2}; printed sign: {wrong_coarse:.3e}, {wrong_fine:.3e}, order {wrong_order:.2}"
    );
    assert!((order - 2.0).abs() < FIG3_ORDER_BAND, "order {order}");
    assert!(
        wrong_order.abs() < FIG3_ORDER_BAND && wrong_coarse > 100.0 * coarse,
        "negative control"
    );
}
