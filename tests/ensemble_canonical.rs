//! Claim: the Metropolis start (`Preparation::Metropolis`) of the paper's system (N = 18
//! elastic spheres, phi = 0.66, m = d = k = 1, unsheared) samples the canonical
//! distribution exp(-beta H) at beta = 250:
//!
//! (a) the kinetic energy K = sum p^2 / 2m of independent starts is Gamma(3N/2, scale
//!     1/beta): one-sample Kolmogorov-Smirnov test, p-value from the Kolmogorov
//!     distribution, alpha = [`KS_ALPHA`]. Detects a wrong temperature or a non-Gaussian
//!     momentum law. Negative control: the paper's velocity rescaling without momentum
//!     redraw (K a delta at 3N / 2 beta) fails.
//! (b) equipartition: <p_a^2 / m> = 1/beta per component a = x, y, z; estimator the mean
//!     over particles and starts (independent draws), standard error s / sqrt(n), z-gate at
//!     `DEFAULT_ALPHA`. Negative control: starts at beta = 200 checked against 1/250 fail.
//! (c) configurational canonicity, two-temperature check (Shirts, physical_validation):
//!     P_b(U) ~ Omega(U) exp(-b U), so ln(P1(U) / P2(U)) is linear in U with slope
//!     beta2 - beta1. Estimator: binomial maximum-likelihood fit of the log ratio of the
//!     histograms of U at beta1 = 250 and beta2 = 200 (`ft_binomial_fit`), error from the
//!     inverse Fisher information, z-gate on the slope. Detects a sampler whose
//!     configurational temperature is wrong, or whose U distribution is not Boltzmann
//!     (e.g. a quench stuck in basins). Negative control: the beta = 150 sample labelled
//!     as beta2 = 200 (a sampler running 33 % hot) fails.
//! (d) decorrelation: along one long Metropolis chain at beta = 250 (step size frozen after
//!     the anneal), the integrated autocorrelation times (Sokal window) of U and sigma_xy
//!     are finite and converged, and the production stretch of every start (half of its
//!     sweeps) is many of them long.

use nalgebra::Vector3;
use noneq::ensemble::granular::{
    metropolis, metropolis_sweep, prepare, uniform_positions, MetropolisChain, MetropolisParams,
    Preparation, RescalingParams,
};
use noneq::ensemble::sample_rng;
use noneq::granular::options::{Elastic, NoShear};
use noneq::granular::{paper, Configuration, Granular};
use noneq::stats::gate::Gate;
use noneq::stats::histogram::ft_binomial_fit;
use noneq::stats::summary::{autocorr_time_default, Moments};
use noneq::stats::tolerances::{DEFAULT_ALPHA, FT_MIN_BIN_COUNT};
use rayon::prelude::*;
use statrs::distribution::{ContinuousCDF, Gamma};
use std::sync::OnceLock;

const N: usize = paper::N;
const BETA: f64 = paper::BETA;
/// The second temperature of (c): close enough to BETA that the U histograms overlap over
/// a dozen bins (harmonic estimate: U standard deviation sqrt((3N-3)/2) / beta = 0.020 to
/// 0.025, mean shift (3N-3)/2 (1/200 - 1/250) = 0.026; measured 0.027), far enough that
/// the slope -50 is many standard errors (measured 3.8) from 0.
const BETA2: f64 = 200.0;
/// The hot sampler of the negative control of (c).
const BETA_HOT: f64 = 150.0;
/// False-alarm probability of the KS test: the suite-wide alpha.
const KS_ALPHA: f64 = DEFAULT_ALPHA;
/// Metropolis sweeps per start: half the paper-fig1 scene's 4000 (1000 annealing, 1000 at
/// beta) to keep the test fast; (d) shows 1000 sweeps are ~ 50 tau_int of U and sigma_xy.
const SWEEPS: u64 = 2000;
/// Independent starts per temperature: 400 gives (c) a slope error of ~ 4 (the hot
/// control, slope -100, is then 6.5 errors off) and (a) a KS power near 1 against a 10 %
/// temperature error (it shifts the Gamma CDF by ~ 0.2, the critical D is 0.098).
const STARTS: u64 = 400;
/// Bin width of the U histograms of (c): about a quarter of the U standard deviation.
const U_BIN: f64 = 0.008;
/// Sweeps of the decorrelation chain of (d): thousands of tau for tau of a few sweeps.
const CHAIN_SWEEPS: usize = 20_000;
/// Minimum ratio (production sweeps per start) / tau_int of (d): after 20 tau the memory
/// of the anneal's end is e^-20 of the initial deviation for an exponential decay.
const MIN_SWEEPS_PER_TAU: f64 = 20.0;

fn system() -> Granular<Elastic, NoShear> {
    paper::system(Elastic, NoShear)
}

fn metropolis_start() -> Preparation {
    Preparation::Metropolis(MetropolisParams {
        sweeps: SWEEPS,
        anneal_from_beta: 10.0,
    })
}

/// The Metropolis starts at `beta` shared by the tests (computed once per process): STARTS
/// independent starts with seed `seed` (sample i uses the stream (seed, i)).
fn canonical(beta: f64) -> &'static [Configuration] {
    static SETS: [OnceLock<Vec<Configuration>>; 3] = [const { OnceLock::new() }; 3];
    let (set, seed) = match beta {
        BETA => (&SETS[0], 101),
        BETA2 => (&SETS[1], 102),
        BETA_HOT => (&SETS[2], 103),
        other => panic!("no start set at beta = {other}"),
    };
    set.get_or_init(|| {
        let t = std::time::Instant::now();
        let c = starts(&metropolis_start(), beta, STARTS, seed);
        eprintln!(
            "{STARTS} starts of {SWEEPS} sweeps at beta = {beta}: {:.2} s",
            t.elapsed().as_secs_f64()
        );
        c
    })
}

/// `count` independent starts (sample i uses the stream (seed, i)).
fn starts(prep: &Preparation, beta: f64, count: u64, seed: u64) -> Vec<Configuration> {
    let sys = system();
    (0..count)
        .into_par_iter()
        .map(|i| prepare(&sys, prep, beta, 0.0, &mut sample_rng(seed, i)).config)
        .collect()
}

fn kinetic(c: &Configuration) -> f64 {
    c.p.iter().map(|p| 0.5 * p.norm_squared()).sum()
}

fn potential(c: &Configuration) -> f64 {
    system().phase_functions(c).potential
}

/// Kolmogorov-Smirnov statistic D = sup |F_n - F| and its asymptotic p-value
/// Q_KS((sqrt(n) + 0.12 + 0.11 / sqrt(n)) D) (Stephens' small-n correction),
/// Q_KS(l) = 2 sum_k (-1)^(k-1) exp(-2 k^2 l^2).
fn ks_test(x: &[f64], cdf: impl Fn(f64) -> f64) -> (f64, f64) {
    let mut x = x.to_vec();
    x.sort_by(f64::total_cmp);
    let n = x.len() as f64;
    let d = x
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let f = cdf(v);
            (f - i as f64 / n).max((i + 1) as f64 / n - f)
        })
        .fold(0.0, f64::max);
    let l = (n.sqrt() + 0.12 + 0.11 / n.sqrt()) * d;
    let p = if l < 0.2 {
        1.0
    } else {
        (1..=100)
            .map(|k| {
                let k = k as f64;
                let sign = if k as u64 % 2 == 1 { 1.0 } else { -1.0 };
                2.0 * sign * (-2.0 * k * k * l * l).exp()
            })
            .sum::<f64>()
            .clamp(0.0, 1.0)
    };
    (d, p)
}

fn gamma_ks(configs: &[Configuration]) -> (f64, f64) {
    let law = Gamma::new(1.5 * N as f64, BETA).expect("shape, rate > 0");
    let k: Vec<f64> = configs.iter().map(kinetic).collect();
    ks_test(&k, |v| law.cdf(v))
}

#[test]
fn kinetic_energy_of_metropolis_starts_is_gamma() {
    let (d, p) = gamma_ks(canonical(BETA));
    eprintln!("KS of K vs Gamma(3N/2, 1/beta): D = {d:.4}, p = {p:.4}");
    assert!(p > KS_ALPHA, "KS rejects: D = {d}, p = {p}");
}

#[test]
fn velocity_rescaling_without_redraw_fails_the_gamma_test() {
    let prep = Preparation::VelocityRescaling(RescalingParams {
        steps: 100,
        dt: 0.003,
        zeta: 0.5,
        redraw_momenta: false,
    });
    let (d, p) = gamma_ks(&starts(&prep, BETA, 100, 201));
    eprintln!("negative control, velocity rescaling: D = {d:.4}, p = {p:.3e}");
    assert!(p < KS_ALPHA, "negative control passed: D = {d}, p = {p}");
}

/// <p_a^2 / m> per component over all particles of all starts.
fn equipartition(configs: &[Configuration]) -> [Moments; 3] {
    let mut m = [Moments::new(); 3];
    for p in configs.iter().flat_map(|c| &c.p) {
        for (a, m) in m.iter_mut().enumerate() {
            m.push(p[a] * p[a]);
        }
    }
    m
}

#[test]
fn equipartition_per_component() {
    let gate = Gate::new("equipartition <p_a^2/m> = 1/beta", DEFAULT_ALPHA);
    let right = equipartition(canonical(BETA));
    for (a, m) in right.iter().enumerate() {
        let v = gate.check_equal(&m.estimate(), 1.0 / BETA);
        eprintln!("component {a}: {v}");
        v.assert_pass();
    }
    let hot = equipartition(canonical(BETA2));
    let v = gate.check_equal(&hot[0].estimate(), 1.0 / BETA);
    eprintln!("negative control (beta = {BETA2} vs 1/{BETA}): {v}");
    v.assert_fail();
}

#[test]
fn potential_energy_histograms_at_two_temperatures_have_the_boltzmann_ratio() {
    // ft_binomial_fit compares P_f(A) with P_r(-A): the second sample goes in negated.
    let u = |beta: f64, sign: f64| -> Vec<f64> {
        canonical(beta)
            .iter()
            .map(|c| sign * potential(c))
            .collect()
    };
    let (u1, u2, hot) = (u(BETA, 1.0), u(BETA2, -1.0), u(BETA_HOT, -1.0));
    let gate = Gate::new("ln P1(U)/P2(U) slope = beta2 - beta1", DEFAULT_ALPHA);
    let fit = ft_binomial_fit(&u1, &u2, U_BIN, FT_MIN_BIN_COUNT);
    let v = gate.check_equal(&fit.slope_estimate(), BETA2 - BETA);
    eprintln!(
        "U means {:.4} / {:.4}; fit chi2/dof = {:.1}/{}: {v}",
        Moments::from_chunks(&u1, 64).mean(),
        -Moments::from_chunks(&u2, 64).mean(),
        fit.chi2,
        fit.dof
    );
    v.assert_pass();
    let wrong = ft_binomial_fit(&u1, &hot, U_BIN, FT_MIN_BIN_COUNT);
    let v = gate.check_equal(&wrong.slope_estimate(), BETA2 - BETA);
    eprintln!("negative control (beta {BETA_HOT} labelled {BETA2}): {v}");
    v.assert_fail();
}

#[test]
fn metropolis_decorrelates_within_the_production_sweeps() {
    let sys = system();
    let mut rng = sample_rng(202, 0);
    let mut c = Configuration {
        r: uniform_positions(&mut rng, N, sys.length),
        p: vec![Vector3::zeros(); N],
        strain: 0.0,
    };
    let stats = metropolis(&sys, &mut c, BETA, SWEEPS, 10.0, &mut rng);
    let (mut u, mut sxy) = (Vec::new(), Vec::new());
    for _ in 0..CHAIN_SWEEPS {
        metropolis_sweep(&sys, &mut c, BETA, stats.step_size, &mut rng);
        let f = sys.phase_functions(&c);
        u.push(f.potential);
        sxy.push(f.stress_xy);
    }
    for (name, x) in [("U", &u), ("sigma_xy", &sxy)] {
        let tau = autocorr_time_default(x);
        let ratio = (SWEEPS / 2) as f64 / tau.tau_int;
        eprintln!(
            "tau_int({name}) = {:.2} ± {:.2} sweeps (window {}, converged {}); production sweeps / tau = {ratio:.0}",
            tau.tau_int, tau.std_error, tau.window, tau.converged
        );
        assert!(tau.converged && tau.tau_int.is_finite(), "{name}: {tau:?}");
        assert!(
            ratio >= MIN_SWEEPS_PER_TAU,
            "{name}: only {ratio} tau per start"
        );
    }
}

/// The uncached sweep the cached one replaced: both the old and the trial energy of the
/// moved particle summed over all partners, contacts only, in partner order. The reference
/// of (e).
fn uncached_sweep(
    sys: &Granular<Elastic, NoShear>,
    c: &mut Configuration,
    beta: f64,
    step: f64,
    rng: &mut impl rand::Rng,
) -> u64 {
    use noneq::granular::contact::{contact_geometry, pair_energy};
    let le = sys.cell(c.strain);
    let (d, k) = (sys.diameter(), sys.stiffness(0.0));
    let mut accepted = 0;
    for _ in 0..sys.n {
        let i = rng.random_range(0..sys.n);
        let mut trial = c.r[i]
            + Vector3::new(
                step * (2.0 * rng.random::<f64>() - 1.0),
                step * (2.0 * rng.random::<f64>() - 1.0),
                step * (2.0 * rng.random::<f64>() - 1.0),
            );
        le.shift(&mut trial);
        let energy = |at: &Vector3<f64>| -> f64 {
            (0..sys.n)
                .filter(|&j| j != i)
                .filter_map(|j| contact_geometry(&le.displacement(at, &c.r[j]), d))
                .fold(0.0, |e, g| e + pair_energy(&g, k))
        };
        let du = energy(&trial) - energy(&c.r[i]);
        if du <= 0.0 || rng.random::<f64>() < (-beta * du).exp() {
            c.r[i] = trial;
            accepted += 1;
        }
    }
    accepted
}

/// (e) The pair-energy cache changes no bit: the cached chain (`MetropolisChain`, anneal
/// included) and the uncached reference sweep, from the same state and stream, agree in
/// every position and every acceptance count over 600 sweeps (300 of them annealing from
/// beta = 10, where most moves are accepted and the cache is rewritten constantly).
/// Planted bug it catches: not writing back the column u_ji on acceptance (the chain
/// diverges within a sweep).
#[test]
fn cached_metropolis_chain_is_bitwise_the_uncached_chain() {
    let sys = system();
    let mut rng = sample_rng(303, 0);
    let start = Configuration {
        r: uniform_positions(&mut rng, N, sys.length),
        p: vec![Vector3::zeros(); N],
        strain: 0.0,
    };
    let mut cached = MetropolisChain::new(&sys, start.clone());
    let mut reference = start;
    let (mut rng_a, mut rng_b) = (sample_rng(304, 0), sample_rng(304, 0));
    for sweep in 0..600 {
        let (beta, step) = if sweep < 300 {
            (10.0, 0.1)
        } else {
            (BETA, 0.02)
        };
        let a = cached.sweep(beta, step, &mut rng_a);
        let b = uncached_sweep(&sys, &mut reference, beta, step, &mut rng_b);
        assert_eq!(a, b, "acceptances differ at sweep {sweep}");
        assert_eq!(
            cached.config().r,
            reference.r,
            "positions differ at sweep {sweep}"
        );
    }
    let u = sys.phase_functions(&reference).potential;
    assert!(
        ((cached.potential() - u) / u).abs() < 1e-12,
        "cached U {} vs {u}",
        cached.potential()
    );
}
