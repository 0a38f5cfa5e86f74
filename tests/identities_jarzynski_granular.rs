//! Claim (paper Eq. (23) [jarzynski], App. B; docs/physics.md 3.5): Jarzynski's equality for the
//! paper's granular system (N = 18, phi = 0.66, m = d = 1, zeta = 0.00045, beta = 250, no
//! shear) with a protocol in I: the spring stiffness ramps linearly, k(t) = k0 -> k1 over
//! [0, tau] (`options::SpringRamp`). With I = beta H(Gamma, k(t)),
//!
//! ```text
//! Omega = beta dH/dt - Lambda,   dH/dt = (k'/k) U_el - 2R,   <e^{-int_0^tau Omega}> = Z(k1)/Z(k0),
//! ```
//!
//! exact with the dashpot because of the Lambda term; the plain work average
//! <e^{-beta W}>, W = int k' U_el / k dt, is not. int Omega is taken from the end points,
//! beta [H(Gamma(tau), k1) - H(Gamma(0), k0)] - int Lambda (trapezoid; the leapfrog's
//! Jacobian to O(dt^3 Lambda^3) per step, tests/jacobian.rs), so the identity holds for the
//! discrete map whatever its trajectory error: each half kick uses k at its own time.
//!
//! Independent route, thermodynamic integration (TI): U_el is linear in k, so
//! d ln Z/dk = -beta <U_el>_k / k and beta Delta F = -ln Z(k1)/Z(k0) = int_{k0}^{k1}
//! beta <U_el>_k / k dk, with <U_el>_k from Metropolis at fixed stiffness k
//! (`Granular::frozen`, `ensemble::granular::metropolis_average`). The integrand is smooth
//! (harmonic solid with a fixed contact network: beta <U>_k / k = beta u0 + (3N - 3)/(2k),
//! u0 = static overlap energy per unit k), so the 2-point Gauss-Legendre rule has error
//! (k1 - k0)^5 f''''/4320 = 1e-5 * 24 * 25.5 / 4320 ~ 1.4e-6, far below the ~6e-3 error.
//!
//! Protocol choice: k0 = 1, k1 = 1.1, tau = 5 (about 2.25 binary contact times
//! pi / sqrt(2k/m) = 2.22; 1667 steps of dt = 0.003). Measured beta Delta F ~ 2.86 (beta <U_el>
//! ~ 30 at k = 1: a thermal part (3N - 3)/2 = 25.5 and a static part ~ 4.5 at phi = 0.66),
//! Var(int Omega) = 0.16 (0.21 at tau = 2, 0.3 for a sudden switch by the harmonic estimate
//! (0.1)^2 Var(beta U)), so 1000 samples give se(-ln<e^{-int Omega}>) ~ 0.013 with Kish n_eff
//! ~ 870 and a Hill tail index ~ 10. The cost per unit of error is the same at tau = 2 and 5.
//!
//! Every gate: `stats::gate::Gate` at alpha = DEFAULT_ALPHA = 1e-3 (two-sided threshold 3.29
//! se; a violation of 4.57 se is detected with probability 0.9, printed as "detectable").
//! Seeds are fixed per ensemble. Runtime: 27 s wall (46 CPU-s) for the non-ignored tests
//! alone on 2 cores, 45 s inside the full suite.
//!
//! Measured (these seeds): TI beta Delta F = 2.8594 ± 0.0060 (nodes k = 1.0211, 1.0789:
//! beta <U_el>/k = 29.389 ± 0.092, 27.799 ± 0.079); Jarzynski at zeta = 0.00045
//! 2.8707 ± 0.0124 (n = 1000, n_eff 867, tail index 9.4), difference 0.011 ± 0.014, z = 0.82;
//! plain work at zeta = 0.00045 2.8675 ± 0.0131 (undetectable: paired gap -0.003); at
//! zeta = 0.01 Jarzynski 2.8531 ± 0.0186 (z = -0.32, n_eff 743, tail 3.9) and plain work
//! 2.7752 ± 0.0128 (z = -5.95, Fails); velocity-rescaled starts (1000 steps) 5.01 ± 0.06
//! (z = 34, Fails); the paper's 4000-step preparation (ignored test) 2.7726 ± 0.0127
//! (z = -6.2, Fails; with the momenta redrawn z = -6.4).

mod common;

use approx::assert_abs_diff_eq;
use noneq::dynamics::Model;
use noneq::ensemble::granular::{
    maxwell_boltzmann, metropolis, metropolis_average, prepare, uniform_positions,
    MetropolisParams, Preparation, RescalingParams,
};
use noneq::ensemble::sample_rng;
use noneq::granular::options::{LinearDashpot, NoShear, Shear, Sheared, SpringLaw, SpringRamp};
use noneq::granular::phase_functions::PhaseFunctions;
use noneq::granular::{Configuration, Granular};
use noneq::identities::{ift, trajectory, BetaH};
use noneq::integrators::Leapfrog;
use noneq::stats::gate::{min_detectable_violation, Gate, Verdict};
use noneq::stats::summary::{mean, mean_estimate, Estimate};
use noneq::stats::tolerances::DEFAULT_ALPHA;
use rayon::prelude::*;
use std::sync::OnceLock;

/// False-alarm probability of every gate here.
const ALPHA: f64 = DEFAULT_ALPHA;
/// Power at which the detectable violation is quoted.
const POWER: f64 = 0.9;
/// Inverse temperature of the canonical start (paper: 1/beta = 0.004).
const BETA: f64 = 250.0;
/// The paper's dashpot.
const ZETA: f64 = common::ZETA_PAPER;
/// Dashpot of the plain-work control: at the paper's zeta the work average is off by only
/// ~0.003 (below the error, see `plain_work_average_at_the_papers_zeta_is_undetectable`); at
/// 0.01 it is off by ~0.09 while the exact estimator still has a finite-variance weight
/// (tail index ~ 3.9). At 0.02 or 0.05 the int Omega weights turn heavy-tailed (measured tail
/// index 1.9 at zeta = 0.02, tau = 5: Inconclusive), so the exact side would no longer decide.
const ZETA_CONTROL: f64 = 0.01;
/// Initial and final stiffness, ramp duration (file doc).
const K0: f64 = 1.0;
const K1: f64 = 1.1;
const TAU: f64 = 5.0;
/// Leapfrog step (the paper's).
const DT: f64 = common::DT_PAPER;
/// Jarzynski samples (file doc: se ~ 0.013).
const SAMPLES: usize = 1000;
/// Metropolis sweeps per start (1000 annealing from beta = 10, 1000 at beta; 50 tau_int(U),
/// tests/ensemble_canonical.rs).
const SWEEPS: u64 = 2000;
/// TI: independent starts per Gauss-Legendre node, each averaging U_el over TI_SWEEPS further
/// sweeps. Measured per-start sd of beta <U>/k: 1.2 (5.3 for a single configuration), so the
/// TI error is (dk/2) sqrt(2) 1.2 / sqrt(200) ~ 6e-3, half the Jarzynski error.
const TI_STARTS: usize = 200;
const TI_SWEEPS: u64 = 1000;

fn system(zeta: f64) -> Granular<LinearDashpot, NoShear> {
    let mut sys = common::paper_model(LinearDashpot { zeta }, NoShear);
    sys.material.stiffness = K0;
    sys
}

/// The system with the stiffness ramp K0 -> K1 over TAU.
fn ramp(zeta: f64) -> Granular<LinearDashpot, NoShear, SpringRamp> {
    let sys = system(zeta);
    sys.with_spring(SpringRamp::new(sys.material, K1, TAU))
}

fn steps() -> usize {
    (TAU / DT).round() as usize
}

fn metropolis_start() -> Preparation {
    Preparation::Metropolis(MetropolisParams {
        sweeps: SWEEPS,
        anneal_from_beta: 10.0,
        chain: None,
    })
}

/// The paper's velocity-rescaling preparation (4000 steps, scenes/paper-velocity-rescaling.json)
/// or a shorter one, without the momentum redraw unless asked.
fn rescaling(steps: u64, redraw_momenta: bool) -> Preparation {
    Preparation::VelocityRescaling(RescalingParams {
        steps,
        dt: DT,
        zeta: 0.5,
        redraw_momenta,
    })
}

/// `count` starts of the ramp model (at its k(0) = K0) prepared by `prep`, sample i from the
/// stream (seed, i). The starts do not depend on zeta.
fn starts(prep: &Preparation, count: usize, seed: u64) -> Vec<Configuration> {
    let sys = ramp(ZETA);
    (0..count)
        .into_par_iter()
        .map(|i| prepare(&sys, prep, BETA, 0.0, &mut sample_rng(seed, i as u64)).config)
        .collect()
}

/// The canonical starts at K0 shared by the tests.
fn canonical_starts() -> &'static [Configuration] {
    static S: OnceLock<Vec<Configuration>> = OnceLock::new();
    S.get_or_init(|| {
        timed("canonical starts", || {
            starts(&metropolis_start(), SAMPLES, 301)
        })
    })
}

fn timed<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let t = std::time::Instant::now();
    let v = f();
    eprintln!("{what}: {:.2} s", t.elapsed().as_secs_f64());
    v
}

/// Per sample: int_0^tau Omega (end points) and beta W = beta int_0^tau k' U_el / k dt
/// (trapezoid; the slope is taken on the closed interval [0, tau], where the ramp is linear).
struct Paths {
    omega: Vec<f64>,
    work: Vec<f64>,
}

fn run(zeta: f64, starts: &[Configuration]) -> Paths {
    let sys = ramp(zeta);
    let slope = (K1 - K0) / TAU;
    let work = move |s: &Configuration, t: f64| {
        BETA * slope * sys.phase_functions_at(s, t).potential / sys.stiffness(t)
    };
    let paths: Vec<(f64, f64)> = starts
        .par_iter()
        .map(|c| {
            let p = trajectory(
                &sys,
                &BetaH(BETA),
                &mut Leapfrog::new(),
                c,
                0.0,
                DT,
                &[steps()],
                &[&work],
            )
            .expect("the ramp is stable at dt = 0.003");
            (p.integral[0], p.extras[0][0])
        })
        .collect();
    Paths {
        omega: paths.iter().map(|p| p.0).collect(),
        work: paths.iter().map(|p| p.1).collect(),
    }
}

fn paper_paths() -> &'static Paths {
    static P: OnceLock<Paths> = OnceLock::new();
    P.get_or_init(|| timed("paper-zeta paths", || run(ZETA, canonical_starts())))
}

/// beta Delta F by TI: 2-point Gauss-Legendre over [K0, K1] of beta <U_el>_k / k. Per node,
/// TI_STARTS independent Metropolis chains at stiffness k (`Granular::frozen` of a ramp
/// passing k at the node time, i.e. a constant-spring model with material.stiffness = k), each
/// contributing its mean over TI_SWEEPS sweeps; error s / sqrt(n) per node, nodes independent.
fn thermodynamic_integration() -> &'static Estimate {
    static TI: OnceLock<Estimate> = OnceLock::new();
    TI.get_or_init(|| {
        timed("thermodynamic integration", || {
            let r = ramp(0.0);
            let half = 0.5 * (K1 - K0);
            let mut value = 0.0;
            let mut var = 0.0;
            for (j, x) in [-1.0 / 3f64.sqrt(), 1.0 / 3f64.sqrt()].iter().enumerate() {
                let k = K0 + half * (1.0 + x);
                let sys = r.frozen(TAU * (k - K0) / (K1 - K0));
                assert_abs_diff_eq!(sys.material.stiffness, k, epsilon = 1e-12);
                let per_start: Vec<f64> = (0..TI_STARTS)
                    .into_par_iter()
                    .map(|i| {
                        let mut rng = sample_rng(311 + j as u64, i as u64);
                        let mut c = Configuration {
                            r: uniform_positions(&mut rng, sys.n, sys.length),
                            p: maxwell_boltzmann(&mut rng, sys.n, sys.material.mass, BETA),
                            strain: 0.0,
                        };
                        let st = metropolis(&sys, &mut c, BETA, SWEEPS, 10.0, &mut rng);
                        let u = metropolis_average(
                            &sys,
                            &mut c,
                            BETA,
                            st.step_size,
                            TI_SWEEPS,
                            &mut rng,
                            |c| sys.phase_functions(c).potential,
                        );
                        BETA * u / k
                    })
                    .collect();
                let f = mean_estimate(&per_start);
                eprintln!(
                    "TI node k = {k:.5}: beta <U_el>/k = {:.4} ± {:.4} (per-start sd {:.3})",
                    f.value,
                    f.std_error,
                    f.std_error * (TI_STARTS as f64).sqrt()
                );
                value += half * f.value;
                var += (half * f.std_error).powi(2);
            }
            let est = Estimate::new(value, var.sqrt(), TI_STARTS as f64);
            eprintln!("TI: beta Delta F = {:.5} ± {:.5}", est.value, est.std_error);
            est
        })
    })
}

/// -ln <e^{-X}> with the delta-method error (infinite, hence Inconclusive, if heavy-tailed).
fn free_energy(x: &[f64]) -> Estimate {
    let a = ift(x);
    eprintln!("    {a}");
    a.free_energy_estimate()
}

/// a - b with the errors added in quadrature (independent samples) and the note kept.
fn difference(a: &Estimate, b: &Estimate) -> Estimate {
    let d = Estimate::new(
        a.value - b.value,
        a.std_error.hypot(b.std_error),
        a.n_eff.min(b.n_eff),
    );
    match a.note.clone().or(b.note.clone()) {
        Some(n) => d.with_note(n),
        None => d,
    }
}

/// Print a verdict with the detectable violation and return it.
fn show(v: Verdict) -> Verdict {
    let se = v.report().estimate.std_error;
    eprintln!(
        "{v}\n    detectable violation (alpha {ALPHA}, power {POWER}): {:.3e}",
        min_detectable_violation(se, ALPHA, POWER)
    );
    v
}

/// Gate -ln<e^{-X}> - beta Delta F_TI = 0 for the samples `x`.
fn jarzynski_gate(name: &str, x: &[f64]) -> Verdict {
    let ti = thermodynamic_integration();
    let f = free_energy(x);
    show(Gate::new(name, ALPHA).check_equal(&difference(&f, ti), 0.0))
}

/// Claim: Jarzynski, -ln <e^{-int_0^tau Omega}> = beta Delta F from TI, at the paper's zeta.
/// Estimator: `ExpAverage` of int Omega over SAMPLES canonical starts (delta-method error
/// ~0.013, Kish n_eff ~ 870 >> 50, tail index ~ 10), minus the TI value (error ~0.006),
/// errors combined in quadrature; detectable violation ~0.065 (2 % of beta Delta F ~ 2.86).
/// Also checks the Kish n_eff >> MIN_N_EFF (at least 10x) so the gate is in its valid regime.
#[test]
fn jarzynski_matches_thermodynamic_integration() {
    let p = paper_paths();
    let v = jarzynski_gate(
        "Jarzynski -ln<e^-int Omega> = beta Delta F_TI (zeta 0.00045)",
        &p.omega,
    );
    v.assert_pass();
    assert!(ift(&p.omega).n_eff > 500.0, "n_eff too small to decide");
}

/// Negative control at the paper's zeta, stated: the plain work average -ln <e^{-beta W}> is
/// not exact with damping, but over tau = 5 the gap to the exact estimator (same paths) is
/// only ~0.003 (measured), 20x below the detectable violation ~0.065 at this sample size: the
/// gate cannot tell the two apart (about 5e5 samples would be needed). This test asserts that
/// honestly: the work gate does not Fail here, and the paired gap is below a tenth of the
/// detectable violation. The detectable control is `plain_work_average_fails_with_damping`.
#[test]
fn plain_work_average_at_the_papers_zeta_is_undetectable() {
    let p = paper_paths();
    let v = jarzynski_gate(
        "plain work -ln<e^-beta W> = beta Delta F_TI (zeta 0.00045)",
        &p.work,
    );
    assert!(
        !v.is_fail(),
        "expected undetectable at the paper's zeta:\n{v}"
    );
    let gap = ift(&p.work).free_energy - ift(&p.omega).free_energy;
    let detectable = min_detectable_violation(v.report().estimate.std_error, ALPHA, POWER);
    eprintln!(
        "paired gap -ln<e^-beta W> - (-ln<e^-int Omega>) = {gap:.5}, detectable {detectable:.4}"
    );
    assert!(gap.abs() < 0.1 * detectable, "gap {gap} is not small");
}

/// Negative control (detectable): at zeta = ZETA_CONTROL = 0.01 (restitution 0.978) the same
/// canonical starts give -ln <e^{-beta W}> ~ 2.77 ± 0.012 against beta Delta F ~ 2.86 (Fails,
/// z ~ -6), while the exact estimator on the same paths still Passes (error ~0.017, tail
/// index ~ 3.9, n_eff ~ 770): the Lambda term (and the dissipated heat 2 beta int R in
/// beta dH/dt) is what makes Jarzynski exact with damping. Delta F does not depend on zeta.
#[test]
fn plain_work_average_fails_with_damping() {
    let p = timed("zeta-control paths", || {
        run(ZETA_CONTROL, canonical_starts())
    });
    jarzynski_gate(
        "Jarzynski -ln<e^-int Omega> = beta Delta F_TI (zeta 0.01)",
        &p.omega,
    )
    .assert_pass();
    jarzynski_gate(
        "plain work -ln<e^-beta W> = beta Delta F_TI (zeta 0.01)",
        &p.work,
    )
    .assert_fail();
}

/// Velocity-rescaled starts of the control below: 1000 relaxation steps instead of the
/// paper's 4000 keep the run short and leave the configurations far from equilibrium
/// (measured beta <U_el> ~ 83 against ~30 canonical), so the gap is large:
/// -ln<e^-int Omega> ~ 5.0 against 2.86. The int Omega weights are then broad (Var ~ 1.6,
/// Hill tail index 2.9 ± 0.6 at 400 samples; at 150 samples it was 1.65, Inconclusive), so
/// 400 samples are used.
const RESCALING_STEPS_FAST: u64 = 1000;
const RESCALING_SAMPLES_FAST: usize = 400;

/// Negative control: starts from velocity rescaling without momentum redraw (not canonical)
/// fail the Jarzynski gate (measured -ln<e^-int Omega> - beta Delta F_TI = 2.15 ± 0.06,
/// z ~ 34). Honest scope: with RESCALING_STEPS_FAST relaxation steps the failure is
/// configurational (the positions are far from equilibrium; with the momenta redrawn it fails
/// as much, measured 5.31 vs 4.98 at n = 1000), not the fixed kinetic energy. Measured
/// separately (exploration, not a test): canonical Metropolis positions with the momenta
/// rescaled to K = 3N/(2 beta) exactly shift -ln<e^{-int Omega}> by only ~ +0.02 (1000
/// samples, error 0.010: not detectable); 2000 relaxation steps give beta <U_el> = 27.5 and
/// +0.047 ± 0.023 at 400 samples (Passes: not detectable); the paper's 4000 steps give
/// beta <U_el> = 25.1 and -0.08 ± 0.03 at 200 samples, gated at 1000 samples in the ignored
/// test below.
#[test]
fn velocity_rescaled_start_fails_jarzynski() {
    let s = timed("velocity-rescaled starts", || {
        starts(
            &rescaling(RESCALING_STEPS_FAST, false),
            RESCALING_SAMPLES_FAST,
            321,
        )
    });
    let sys = ramp(ZETA);
    let u: Vec<f64> = s
        .iter()
        .map(|c| BETA * sys.phase_functions_at(c, 0.0).potential)
        .collect();
    let k: Vec<f64> = s
        .iter()
        .map(|c| BETA * sys.phase_functions_at(c, 0.0).kinetic)
        .collect();
    eprintln!(
        "rescaled starts: beta <U_el> = {:.2} (canonical ~30), beta K = {:.3} .. {:.3} (fixed at 3N/2 = 27)",
        mean(&u),
        k.iter().copied().fold(f64::INFINITY, f64::min),
        k.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    );
    let p = run(ZETA, &s);
    jarzynski_gate(
        "Jarzynski from velocity-rescaled starts (1000 steps)",
        &p.omega,
    )
    .assert_fail();
}

/// The same control with the paper's preparation (4000 relaxation steps, zeta = 0.5,
/// momenta not redrawn), 1000 samples. Measured: -ln<e^-int Omega> = 2.7726 ± 0.0127
/// (n_eff 862, tail index 8.7) against beta Delta F_TI = 2.8594 ± 0.0060: -0.087 ± 0.014,
/// z = -6.2, Fails. The rescaled starts have beta <U_el> = 25.1 against ~30 canonical (the
/// heavily damped, rescaled relaxation leaves the configurations colder than canonical), so
/// the failure is again configurational: the same positions with the momenta redrawn from
/// Maxwell-Boltzmann are gated too and printed, not asserted (measured -0.099 ± 0.015,
/// z = -6.4: still Fails).
#[test]
#[ignore = "~26 s on 2 free cores (4000 relaxation steps per start, twice); cargo test --test identities_jarzynski_granular -- --ignored"]
fn paper_velocity_rescaled_start_fails_jarzynski() {
    let s = timed("paper velocity-rescaled starts", || {
        starts(&rescaling(4000, false), SAMPLES, 322)
    });
    let p = run(ZETA, &s);
    jarzynski_gate(
        "Jarzynski from the paper's velocity-rescaled starts",
        &p.omega,
    )
    .assert_fail();
    let s = timed("paper velocity-rescaled starts, momenta redrawn", || {
        starts(&rescaling(4000, true), SAMPLES, 322)
    });
    let p = run(ZETA, &s);
    let v = jarzynski_gate(
        "Jarzynski from the paper's velocity-rescaled starts, momenta redrawn",
        &p.omega,
    );
    eprintln!(
        "with the momentum redraw: {}",
        if v.is_fail() {
            "still fails (configurational)"
        } else {
            "no longer fails"
        }
    );
}

/// A candidate dH/dt from the phase functions and k'(t).
type RateVariant = fn(&PhaseFunctions, f64) -> f64;

/// The claimed dH/dt and the two controls of `energy_rate_along_a_ramp`.
const RATE_VARIANTS: [(&str, RateVariant); 3] = [
    ("claimed", |f, _| f.energy_rate()),
    ("no work term", |f, _| f.energy_rate() - f.work_rate),
    ("k' U without 1/k", |f, kdot| {
        f.energy_rate() - f.work_rate + kdot * f.potential
    }),
];

/// D(dt) = H(T) - H(0) - trapezoid of each variant, at dt = DT, DT/2, DT/4 (T = 0.6) along
/// a ramp k 1 -> 1.5 over 1 from a relaxed random configuration of the paper's system.
fn ramp_discrepancies<S: Shear>(zeta: f64, shear: S, seed: u64) -> Vec<[f64; 3]> {
    const T_END: f64 = 0.6;
    let base = common::paper_model(LinearDashpot { zeta }, shear);
    let sys = base.with_spring(SpringRamp::new(base.material, 1.5, 1.0));
    let mut rng = common::rng(seed);
    let start = common::random_configuration(&base, common::TEMPERATURE_PAPER, &mut rng);
    let start = common::relax(&base, &start, 300, common::TEMPERATURE_PAPER, &mut rng);
    (0..3)
        .map(|j| {
            let dt = DT / f64::from(1u32 << j);
            let n = (T_END / dt).round() as usize;
            let mut integral = [0.0; 3];
            let mut prev: Option<[f64; 3]> = None;
            let mut s = start.clone();
            common::run_observed(&sys, &mut Leapfrog::new(), &mut s, dt, n, |_, t, st| {
                let f = sys.phase_functions_at(st, t);
                let kdot = sys.material.stiffness_derivative(t);
                let r = RATE_VARIANTS.map(|(_, v)| v(&f, kdot));
                if let Some(p) = prev {
                    for i in 0..3 {
                        integral[i] += 0.5 * dt * (p[i] + r[i]);
                    }
                }
                prev = Some(r);
            })
            .expect("stable");
            let dh = sys.energy(&s, T_END) - sys.energy(&start, 0.0);
            integral.map(|i| dh - i)
        })
        .collect()
}

/// Deterministic: along a leapfrog trajectory with a stiffness ramp,
/// dH/dt = (k'/k) U_el - 2R - gdot V sigma_xy (`PhaseFunctions::energy_rate` with the
/// `work_rate` term), as in
/// tests/energy_balance.rs: D(dt) = H(Gamma(T), k(T)) - H(Gamma(0), k(0)) - trapezoid sum of
/// energy_rate over the lattice, for dt = 0.003, 0.0015, 0.00075 over T = 0.6 inside a ramp
/// k 1 -> 1.5 over 1 (all lattice points in [0, tau), where the ramp is linear). Cases: the
/// paper's zeta and zeta = 0.05 unsheared, and zeta = 0.05 sheared at gdot = 0.2 (the ramp
/// composes with the shear). The claimed rate gives D = O(dt^2) (order band 2 ± 0.4, reasoning
/// in tests/energy_balance.rs); the controls (work term dropped; work term k' U_el without
/// the 1/k) leave an O(1) remainder (order ~0) at least 100x the claimed D.
#[test]
fn energy_rate_along_a_ramp() {
    const ORDER_BAND: f64 = 0.4;
    const WRONG_ORDER_MAX: f64 = 0.3;
    let cases = [
        (
            "zeta 0.00045, unsheared",
            ramp_discrepancies(ZETA, NoShear, 31),
        ),
        (
            "zeta 0.05, unsheared",
            ramp_discrepancies(0.05, NoShear, 32),
        ),
        (
            "zeta 0.05, gdot 0.2",
            ramp_discrepancies(
                0.05,
                Sheared {
                    gdot: common::GDOT_PAPER,
                },
                33,
            ),
        ),
    ];
    for (case, d) in cases {
        let series = |k: usize| -> Vec<f64> { d.iter().map(|x| x[k]).collect() };
        let claimed = series(0);
        let orders = common::orders(&claimed);
        eprintln!("{case}: D {} orders {orders:.3?}", common::sci(&claimed));
        for q in &orders {
            assert!((q - 2.0).abs() < ORDER_BAND, "{case}: order {q} not ~2");
        }
        for (k, (name, _)) in RATE_VARIANTS.iter().enumerate().skip(1) {
            let e = series(k);
            let o = common::orders(&e);
            eprintln!("  control {name}: D {} orders {o:.3?}", common::sci(&e));
            for q in &o {
                assert!(
                    q.abs() < WRONG_ORDER_MAX,
                    "{case}, {name}: converges (order {q})"
                );
            }
            assert!(
                e[2].abs() > 100.0 * claimed[2].abs(),
                "{case}, {name}: not separated"
            );
        }
    }
}
