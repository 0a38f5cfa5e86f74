//! Claim (docs/physics.md 3.6, paper Eqs. (26)-(28)): the generalized Green-Kubo (transient
//! time correlation) formula with the corrected integrand,
//!
//! ```text
//! <A(t)> = <A>_start + int_0^t <A(tau) Omega(0)> dtau,
//! ```
//!
//! is exact for an autonomous flow on a fixed phase space, and under Lees-Edwards its initial
//! slope misses the direct simulation (DS) by the strain response of the equilibrium ensemble,
//! d<A>/dt|0 = <A Omega_eq> + gdot1 d<A>_{eq,s}/ds|0 (= -gdot1 G for A = sigma_xy).
//!
//! The TTCF estimate is recorded per sample by the scene runner (`energy_ttcf`,
//! `stress_xy_ttcf`: A(0) + Omega(0) int_0^t A, trapezoid on the output grid) beside the DS
//! observable, from the same samples; its mean and Moments error are the TTCF estimate and its
//! error, and the per-sample difference TTCF - DS has a paired error.
//!
//! 1. Toy, exact: the damped oscillator (m = k = 1, gamma = 0.5) started canonical at beta = 1
//!    (the friction is switched on at t = 0: a sudden change of an autonomous flow). Closed
//!    form <H(t)> = (k Sigma_xx(t) + Sigma_pp(t)/m)/2 with Sigma(t) = M Sigma0 M^T. Gates
//!    (DEFAULT_ALPHA, Moments error): TTCF = closed form and DS = closed form at t = 0.5, 1, 2.
//!    Negative control: the printed (28) integrand <A(t) Omega(0)> inside the tau integral,
//!    H(0) + t Omega(0) H(t) per sample, fails.
//! 2. Granular (paper-fig1, t0 = 0, Lees-Edwards): the initial slope. Estimator per sample:
//!    D = (sigma(h) - sigma(0))/h - sigma(0) Omega_eq(0), extrapolated h -> 0 from h = 0.003,
//!    0.006 (2 D(h) - D(2h), error O(h^2)). Exact: <D> = -gdot1 G with G the static shear
//!    modulus of the scene's strain curvature (G = -c/(beta V)); the printed GK (<D> = 0) is
//!    the claim rejected. Gate DEFAULT_ALPHA with the errors of D and of c combined.
//! 3. Granular, exact: the dashpot switched on at t = 0 in a periodic box without shear
//!    (gdot = 0, so the flow after the switch is autonomous on a fixed phase space). The
//!    canonical start of the elastic Hamiltonian at beta = 250 cools; (28) with
//!    Omega(0) = Omega_eq = -2 beta R - Lambda is exact for <H(t)>. Gate (DEFAULT_ALPHA,
//!    paired per-sample TTCF - DS). Negative controls: Omega(0) with the wrong sign, and
//!    Omega(0) without Lambda (beta dH/dt alone), both fail.
//! 4. Under Lees-Edwards the exact response (TTCF plus the strain-response term,
//!    `stress_xy_ttcf_le`) reproduces DS, and its one-sided strain difference biases it by at
//!    most 5 % of its paper-scale error (the tests' own docs give the gates).

mod common;

use noneq::engine::series::Series;
use noneq::ensemble::toy::GaussianStart;
use noneq::observables::Observable;
use noneq::scene::Scene;
use noneq::stats::gate::Gate;
use noneq::stats::summary::Estimate;
use noneq::stats::tolerances::DEFAULT_ALPHA;
use noneq::toy::analytic::DampedGaussian;
use noneq::toy::DampedOscillator;

fn index(times: &[f64], t: f64) -> usize {
    times
        .iter()
        .position(|&x| (x - t).abs() < 1e-9)
        .expect("on the grid")
}

/// paper-fig1 cut for a response test: `samples` canonical starts (1000 Metropolis sweeps
/// each), the run to `duration` recorded every `interval`, only `observables`.
fn fig1_response(samples: u64, duration: f64, interval: f64, observables: &[Observable]) -> Scene {
    let mut s = noneq::scenes::load("paper-fig1").expect("built-in");
    s.samples = samples;
    s.duration = duration;
    s.output.interval = interval;
    s.output.observables = observables.to_vec();
    if let noneq::scene::PreparationSpec::Metropolis(m) = &mut s.start.preparation {
        m.sweeps = 1000;
    }
    s
}

fn mean(x: &[f64]) -> Estimate {
    common::mean_estimate(x)
}

fn show(e: &Estimate) -> String {
    format!("{:.5} +- {:.5}", e.value, e.std_error)
}

/// Claim 1 of the file doc: for the damped oscillator with the friction switched on at t = 0,
/// the TTCF estimate and DS of <H(t)> equal the closed form at t = 0.5, 1, 2 (DEFAULT_ALPHA,
/// Moments error); the printed (28) integrand H(0) + t Omega(0) H(t) fails.
#[test]
fn ttcf_is_exact_for_the_damped_oscillator_after_a_sudden_change() {
    let mut s = noneq::scenes::load("damped-oscillator").expect("built-in");
    s.samples = 20_000;
    s.duration = 2.0;
    s.output.observables = vec![
        Observable::Energy,
        Observable::EnergyTtcf,
        Observable::Omega,
    ];
    let (times, series) = common::sample_series(&s);
    let model = DampedOscillator::damped(1.0, 1.0, 0.5);
    let exact = DampedGaussian::new(&model, &GaussianStart::canonical(1.0, 1.0, 1.0));
    let column =
        |c: usize, k: usize| -> Vec<f64> { series.iter().map(|x| x.values[c][k]).collect() };
    for t in [0.5, 1.0, 2.0] {
        let k = index(&times, t);
        let (_, sigma) = exact.moments(t);
        let h = 0.5 * (sigma[(0, 0)] + sigma[(1, 1)]);
        let ds = mean(&column(0, k));
        let ttcf = mean(&column(1, k));
        let printed: Vec<f64> = series
            .iter()
            .map(|x| x.values[0][0] + t * x.values[2][0] * x.values[0][k])
            .collect();
        let printed = mean(&printed);
        println!(
            "t = {t}: <H> exact {h:.5}, DS {}, TTCF {}, printed (28) {}",
            show(&ds),
            show(&ttcf),
            show(&printed)
        );
        let gate = |what: &str| Gate::new(format!("{what} at t = {t}"), DEFAULT_ALPHA);
        gate("TTCF = <H(t)>").check_equal(&ttcf, h).assert_pass();
        gate("DS = <H(t)>").check_equal(&ds, h).assert_pass();
        gate("printed (28) = <H(t)>")
            .check_equal(&printed, h)
            .assert_fail();
    }
}

/// Claim 2 of the file doc: under Lees-Edwards the initial slope of <sigma_xy> minus
/// <sigma_xy Omega_eq> is -gdot1 G (DEFAULT_ALPHA, errors of D and of c combined); the printed
/// GK slope 0 fails.
#[test]
fn the_initial_slope_under_lees_edwards_has_the_strain_response_term() {
    let s = fig1_response(
        2000,
        0.006,
        0.003,
        &[
            Observable::StressXy,
            Observable::StressXyTtcf,
            Observable::Omega,
        ],
    );
    let (times, series) = common::sample_series(&s);
    let curvature = s
        .analysis
        .strain_curvature
        .clone()
        .expect("paper-fig1 has c");
    let plan = noneq::plan::Plan::from_scene(&s).expect("valid");
    let volume = match &plan.system {
        noneq::plan::SystemPlan::Granular(g) => g.system.volume(),
        noneq::plan::SystemPlan::Oscillator(_) => unreachable!("granular scene"),
    };
    let gdot1 = 0.2;
    // -gdot1 G = gdot1 c / (beta V).
    let scale = gdot1 / (plan.beta * volume);
    let expected = Estimate::new(
        scale * curvature.value,
        scale * curvature.std_error,
        f64::INFINITY,
    );
    let d = |h: f64| -> Vec<f64> {
        let k = index(&times, h);
        series
            .iter()
            .map(|x| (x.values[0][k] - x.values[0][0]) / h - x.values[0][0] * x.values[2][0])
            .collect()
    };
    let (d1, d2) = (d(0.003), d(0.006));
    let extrapolated: Vec<f64> = d1.iter().zip(&d2).map(|(a, b)| 2.0 * a - b).collect();
    let slope = mean(&extrapolated);
    let ttcf_slope = mean(
        &series
            .iter()
            .map(|x| (x.values[1][1] - x.values[1][0]) / 0.003 - x.values[0][0] * x.values[2][0])
            .collect::<Vec<f64>>(),
    );
    println!(
        "d<sigma>/dt|0 - <sigma Omega_eq>: h = 0.003 {}, 0.006 {}, extrapolated {}; exact -gdot1 G = {}; TTCF's own slope minus <sigma Omega>: {}",
        show(&mean(&d1)),
        show(&mean(&d2)),
        show(&slope),
        show(&expected),
        show(&ttcf_slope)
    );
    let diff = Estimate::new(
        slope.value - expected.value,
        slope.std_error.hypot(expected.std_error),
        slope.n_eff,
    );
    let gate = Gate::new("initial slope: DS - GK = -gdot1 G", DEFAULT_ALPHA);
    gate.check_equal(&diff, 0.0).assert_pass();
    Gate::new("initial slope as printed: DS - GK = 0", DEFAULT_ALPHA)
        .check_equal(&slope, 0.0)
        .assert_fail();
}

/// Fig 5 (t0 = 0) at the paper's parameters: the DS and the GK/TTCF estimate of
/// <sigma_xy(0.5)> from the same 1000 canonical starts differ (paired per-sample difference,
/// DEFAULT_ALPHA). The paper's claim that the two agree is rejected; the gap has the sign and
/// roughly the size of the strain-response term, -gdot1 G t ~ -0.004 at t = 0.5 (3.6).
/// The toy test above is the control: there the same estimator agrees with DS.
#[test]
fn fig5_direct_simulation_and_green_kubo_differ_under_lees_edwards() {
    let mut s = fig1_response(
        1000,
        0.5,
        0.01,
        &[Observable::StressXy, Observable::StressXyTtcf],
    );
    s.seed = 5;
    let (times, series) = common::sample_series(&s);
    let k = index(&times, 0.5);
    let column = |c: usize| -> Vec<f64> { series.iter().map(|x| x.values[c][k]).collect() };
    let (ds, gk) = (mean(&column(0)), mean(&column(1)));
    let gap: Vec<f64> = series
        .iter()
        .map(|x| x.values[1][k] - x.values[0][k])
        .collect();
    let gap = mean(&gap);
    println!(
        "t = 0.5: DS {}, GK {}, GK - DS {}",
        show(&ds),
        show(&gk),
        show(&gap)
    );
    Gate::new("Fig 5: GK - DS = 0 at t = 0.5", DEFAULT_ALPHA)
        .check_equal(&gap, 0.0)
        .assert_fail();
    assert!(gap.value > 0.0, "GK misses the negative strain response");
}

/// The exact response under Lees-Edwards (docs/physics.md 3.6, "an exact replacement"):
///
/// ```text
/// <A(t)> = <A> + int_0^t [ <Omega(0) A(tau)> + gdot1 dM(tau; s)/ds|_0 ] dtau,
/// dM/ds|_0 = beta <(W(0) - <W>) A(tau)> + < d A(tau) / ds >_pathwise
/// ```
///
/// with M(tau; s) the mean of A(tau) from canonical starts at strain s: in the affine
/// coordinates of 3.1 the start density at tilt s has d ln rho/ds = beta (W - <W>_s), and
/// the pathwise derivative follows the same start tilted affinely (x_i -> x_i + eps y_i, the
/// image lattice at eps, momenta kept) by the one-sided difference of the tilted companion
/// path and the sample's own path (`STRAIN_RESPONSE_TILT`, whose doc gives its truncation).
/// <W>_0 = 0 (ln Z is even in s). The scene runner records it per sample as
/// `stress_xy_ttcf_le` beside `stress_xy` (DS) and `stress_xy_ttcf` (GK), from the same 1000
/// canonical starts (output every step, so the trapezoid is the step lattice's).
/// Gate (DEFAULT_ALPHA, paired): LE - DS = 0 at t = 0.501 and 0.999. Negative control: the
/// plain TTCF (the strain term dropped) fails at t = 0.501.
/// The violation of LE = DS that the gate of
/// [`an_exact_response_formula_under_lees_edwards_reproduces_the_direct_simulation`] must
/// detect at DEFAULT_ALPHA with power 0.9, at t = 0.501 and 0.999: 1.25 times what its paired
/// errors give (0.00017 and 0.00045, i.e. 0.00078 and 0.0021), a margin well above the
/// sampling error of an error bar from 1000 samples. A per-sample term broken into noise
/// (e.g. gdot1 beta W(0) + A for gdot1 beta W(0) A, found by cargo-mutants) leaves the mean
/// gate passing with a huge error bar; this bound makes such a gate fail as undecided.
const LE_GATE_RESOLUTION: [(f64, f64); 2] = [(0.501, 0.001), (0.999, 0.0026)];

#[test]
fn an_exact_response_formula_under_lees_edwards_reproduces_the_direct_simulation() {
    let mut s = fig1_response(
        1000,
        0.999,
        0.003,
        &[
            Observable::StressXy,
            Observable::StressXyTtcf,
            Observable::StressXyTtcfLe,
        ],
    );
    s.seed = 7;
    let (times, series) = common::sample_series(&s);
    for (t, resolution) in LE_GATE_RESOLUTION {
        let k = index(&times, t);
        let at = |f: &dyn Fn(&Series) -> f64| -> Estimate {
            mean(&series.iter().map(f).collect::<Vec<f64>>())
        };
        let ds = at(&|x| x.values[0][k]);
        let (gk, le) = (at(&|x| x.values[1][k]), at(&|x| x.values[2][k]));
        let gap_gk = at(&|x| x.values[1][k] - x.values[0][k]);
        let gap_le = at(&|x| x.values[2][k] - x.values[0][k]);
        println!(
            "t = {t}: DS {}, GK {}, LE {}; GK - DS {}, LE - DS {}",
            show(&ds),
            show(&gk),
            show(&le),
            show(&gap_gk),
            show(&gap_le)
        );
        Gate::new(format!("LE response = DS at t = {t}"), DEFAULT_ALPHA)
            .check_equal(&gap_le, 0.0)
            .assert_pass();
        let detects =
            noneq::stats::gate::min_detectable_violation(gap_le.std_error, DEFAULT_ALPHA, 0.9);
        assert!(
            detects <= resolution,
            "the LE = DS gate at t = {t} detects only {detects:.5} (designed: {resolution}): too noisy to decide what it claims"
        );
        if t < 0.6 {
            Gate::new("control: GK = DS at t = 0.501", DEFAULT_ALPHA)
                .check_equal(&gap_gk, 0.0)
                .assert_fail();
        }
    }
}

/// Claim 3 of the file doc: the granular response to a sudden switch-on of the dashpot
/// (zeta = 0.2, gdot = 0, the paper's N = 18, phi = 0.66, beta = 250; docs/physics.md 3.6,
/// "a sudden change of zeta"). 3000 canonical starts, per sample the recorded
/// X(t) = H(0) + Omega(0) int_0^t H (`energy_ttcf`) beside H(t) (`energy`, DS).
///
/// Variance: <Omega(0)> = 0 exactly at a canonical start (it is -d/dt of nothing: the mean
/// of Omega_eq over rho_0 is the divergence of rho_0 Gammadot), so X(t) - c Omega(0) t has
/// the same mean for any c that is independent of the sample; with c the mean of H(0) over
/// the other samples (leave-one-out, so exactly unbiased) the Omega(0) <H> t part of the
/// noise, which dominates, is gone (error at t = 0.6 from 0.015 to 0.0025 per 500 samples).
///
/// Gate (DEFAULT_ALPHA = 1e-3): paired TTCF - DS = 0 at t = 0.3 and 0.6; at 3000 samples it
/// detects (power 0.9) a violation of about 25 % of the response <H(t)> - <H(0)>.
/// Negative controls from the same samples, with int_0^t H = (X - H(0))/Omega(0): Omega(0)
/// with the wrong sign, and Omega(0) with Lambda dropped (beta dH/dt alone), both fail.
/// The printed integrand (t Omega(0) H(t)) is printed, not gated: <Omega(0) H(tau)> is
/// nearly flat in tau over 0.6, so it differs from (28) by less than the error here (the
/// toy test above rejects it). sigma_xy is not gated: without shear x -> -x maps the start
/// onto itself and sigma_xy onto -sigma_xy with Omega unchanged, so DS and every variant of
/// the TTCF have mean 0 and no control could fail.
#[test]
fn ttcf_is_exact_for_granular_cooling_after_a_sudden_switch_of_zeta() {
    let mut s = noneq::scenes::load("dissipative-spheres").expect("built-in");
    s.samples = 3000;
    s.seed = 11;
    s.duration = 0.6;
    s.output.interval = 0.03;
    s.output.observables = vec![
        Observable::Energy,
        Observable::EnergyTtcf,
        Observable::Omega,
        Observable::Contraction,
    ];
    match &mut s.system {
        noneq::scene::SystemSpec::Granular(g) => g.zeta = 0.2,
        noneq::scene::SystemSpec::Oscillator(_) => unreachable!("granular scene"),
    }
    if let noneq::scene::PreparationSpec::Metropolis(m) = &mut s.start.preparation {
        m.sweeps = 1000;
    }
    let (times, series) = common::sample_series(&s);
    let n = series.len() as f64;
    let h0: Vec<f64> = series.iter().map(|x| x.values[0][0]).collect();
    let total: f64 = h0.iter().sum();
    let omega0: Vec<f64> = series.iter().map(|x| x.values[2][0]).collect();
    let lambda0: Vec<f64> = series.iter().map(|x| x.values[3][0]).collect();
    for t in [0.3, 0.6] {
        let k = index(&times, t);
        let ds: Vec<f64> = series.iter().map(|x| x.values[0][k]).collect();
        // int_0^t (H - c) per sample, c = <H(0)> of the other samples.
        let shifted: Vec<f64> = (0..series.len())
            .map(|i| {
                let c = (total - h0[i]) / (n - 1.0);
                (series[i].values[1][k] - h0[i]) / omega0[i] - c * t
            })
            .collect();
        let with_rate = |rate: &dyn Fn(usize) -> f64| -> Estimate {
            mean(
                &(0..series.len())
                    .map(|i| h0[i] + rate(i) * shifted[i] - ds[i])
                    .collect::<Vec<f64>>(),
            )
        };
        let gap = with_rate(&|i| omega0[i]);
        let wrong_sign = with_rate(&|i| -omega0[i]);
        let no_lambda = with_rate(&|i| omega0[i] + lambda0[i]);
        let printed = mean(
            &(0..series.len())
                .map(|i| h0[i] + t * omega0[i] * (ds[i] - total / n) - ds[i])
                .collect::<Vec<f64>>(),
        );
        println!(
            "t = {t}: DS <H> {}, response {:.5}; TTCF - DS {}; controls: -Omega(0) {}, Lambda dropped {}, printed integrand {}",
            show(&mean(&ds)),
            mean(&ds).value - total / n,
            show(&gap),
            show(&wrong_sign),
            show(&no_lambda),
            show(&printed)
        );
        let gate = |what: &str| Gate::new(format!("{what} at t = {t}"), DEFAULT_ALPHA);
        gate("zeta switch: TTCF = DS")
            .check_equal(&gap, 0.0)
            .assert_pass();
        gate("control: TTCF with -Omega(0) = DS")
            .check_equal(&wrong_sign, 0.0)
            .assert_fail();
        gate("control: TTCF with Lambda dropped = DS")
            .check_equal(&no_lambda, 0.0)
            .assert_fail();
    }
}

/// The production tilt times this is where [`one_sided_truncation`] measures: at the
/// production tilt the truncation (~2e-7 in X_LE(1)) is below the noise of a test-sized
/// sample, and both its terms are linear in eps (the Taylor term eps/2 sigma'' and the contact
/// events met by one path of the pair and not the other, probability ~eps), so the measured
/// truncation divided by this factor is the production one.
const TRUNCATION_TILT_FACTOR: f64 = 10.0;

/// Per-sample standard deviation of X_LE(1) on paper-fig5-t0 (`noneq run paper-fig5-t0
/// --samples 4000`, per-sample CSV at t = 1: 1.487e-2).
const LE_PER_SAMPLE_SD: f64 = 1.49e-2;

/// The largest bias of X_LE(1) from the one-sided difference allowed, as a fraction of
/// X_LE's standard error at the paper's 800,000 samples (1.7e-5): a bias of 0.05 se shifts a
/// two-sided z-gate at alpha = 1e-3 (z = 3.29) by 0.05, which changes its false-alarm rate by
/// about 1 % (e^{+-0.05 x 3.29} on the two tails).
const LE_TRUNCATION_FRACTION: f64 = 0.05;

/// Per-start truncation of the one-sided difference in X_LE(t = 0.999) at tilt `eps`:
/// gdot1 int_0^t (A_eps - 2 A_0 + A_-eps)/(2 eps) dtau, the one-sided strain term minus the
/// central one, A = sigma_xy along the paths of the paper's system (gdot1 = 0.2, dt = 0.003,
/// 333 steps, trapezoid on the step lattice) from the tilted starts of `paper_canonical`
/// (seed 61, starts `0..starts`).
fn one_sided_truncation(starts: u64, eps: f64) -> Vec<f64> {
    use noneq::granular::options::{LinearDashpot, Sheared};
    use noneq::granular::paper;
    use noneq::integrators::Leapfrog;
    use noneq::observables::Observe;
    use rayon::prelude::*;
    const STEPS: usize = 333;
    let model = paper::system(
        LinearDashpot { zeta: paper::ZETA },
        Sheared { gdot: paper::GDOT1 },
    );
    let stress = |s: &noneq::granular::Configuration| -> Vec<f64> {
        let mut x = s.clone();
        let mut a = Vec::with_capacity(STEPS + 1);
        common::run_observed(
            &model,
            &mut Leapfrog::new(),
            &mut x,
            paper::DT,
            STEPS,
            |_, t, y| {
                let mut v = Vec::with_capacity(1);
                model.observe(y, t, &[Observable::StressXy], &mut v);
                a.push(v[0]);
            },
        )
        .expect("the paper's system runs");
        a
    };
    (0..starts)
        .into_par_iter()
        .map(|i| {
            let s = common::paper_canonical(61, i);
            let tilt = |e: f64| stress(&model.tilted(&s, e).expect("a sheared cell"));
            let (plus, zero, minus) = (tilt(eps), stress(&s), tilt(-eps));
            let d: Vec<f64> = (0..=STEPS)
                .map(|k| (plus[k] - 2.0 * zero[k] + minus[k]) / (2.0 * eps))
                .collect();
            let integral: f64 = d.windows(2).map(|w| 0.5 * paper::DT * (w[0] + w[1])).sum();
            paper::GDOT1 * integral
        })
        .collect()
}

/// Claim: the one-sided difference of `stress_xy_ttcf_le` (one tilted companion path and the
/// sample's own path, tilt `STRAIN_RESPONSE_TILT` = 1e-6) biases X_LE(1) by at most
/// LE_TRUNCATION_FRACTION of its standard error at the paper's 800,000 samples
/// (LE_PER_SAMPLE_SD / sqrt(800,000) = 1.7e-5, so 8.3e-7). Estimator: the per-start one-sided
/// minus central strain term of X_LE(0.999) at TRUNCATION_TILT_FACTOR times the production
/// tilt (2000 canonical starts), divided by that factor; error: its standard error over the
/// independent starts, likewise divided. Gate: |truncation| <= bound by two one-sided
/// z-tests (`check_at_most` bound, `check_at_least` -bound) at DEFAULT_ALPHA / 2 each; it
/// detects a truncation of bound + min_detectable_violation beyond either side (printed).
/// Measured: 4.6e-8 +- 6.3e-8 (detects 3.0e-7 beyond the bound; through the scene runner,
/// 4000 other starts of paper-fig5-t0 gave 2.4e-7 +- 0.8e-7, `STRAIN_RESPONSE_TILT`'s doc).
/// Negative controls: a production tilt of 1e-4 (measured at 1e-3, 500 starts): 1.6e-6 +-
/// 0.1e-6, fails the upper side; the same with its sign flipped fails the lower side.
#[test]
fn the_one_sided_strain_difference_is_within_its_truncation_bound() {
    let eps = noneq::observables::STRAIN_RESPONSE_TILT;
    let bound = LE_TRUNCATION_FRACTION * LE_PER_SAMPLE_SD / 800_000f64.sqrt();
    // |truncation| <= bound: two one-sided z-tests at DEFAULT_ALPHA / 2 each.
    let gate = Gate::new("one-sided strain truncation", DEFAULT_ALPHA / 2.0);
    let within = |e: &Estimate| [gate.check_at_most(e, bound), gate.check_at_least(e, -bound)];
    let measured = |starts: u64, production_tilt: f64| {
        let t = one_sided_truncation(starts, TRUNCATION_TILT_FACTOR * production_tilt);
        let e = mean(&t);
        Estimate::new(
            e.value / TRUNCATION_TILT_FACTOR,
            e.std_error / TRUNCATION_TILT_FACTOR,
            e.n_eff,
        )
    };
    let production = measured(2000, eps);
    eprintln!(
        "one-sided truncation of X_LE(1) at eps = {eps:e}: {:.2e} +- {:.2e} against the bound +-{bound:.2e} (detects {:.2e} beyond it)",
        production.value,
        production.std_error,
        noneq::stats::gate::min_detectable_violation(production.std_error, DEFAULT_ALPHA / 2.0, 0.9)
    );
    within(&production).iter().for_each(|v| v.assert_pass());
    let too_large = measured(500, 1e-4);
    eprintln!(
        "control, eps = 1e-4: {:.2e} +- {:.2e}",
        too_large.value, too_large.std_error
    );
    within(&too_large)[0].assert_fail();
    // The lower side can fail too: the same control with its sign flipped.
    let flipped = Estimate::new(-too_large.value, too_large.std_error, too_large.n_eff);
    within(&flipped)[1].assert_fail();
}
