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
//! (e) the pair-energy cache of the sweep changes no bit of the chain.
//!
//! (a)-(c) run twice: on independent starts (one anneal each) and on starts from shared
//! chains (`MetropolisParams::chain`: one anneal per 50 starts, thinned by 5 tau_int);
//! (f) checks that shared-chain starts are uncorrelated at that thinning, (g) that they are
//! a function of (seed, index) alone.

use nalgebra::Vector3;
use noneq::ensemble::granular::{
    metropolis, metropolis_sweep, prepare_sample, uniform_positions, MetropolisChain,
    MetropolisParams, Preparation, RescalingParams, SharedChain,
};
use noneq::ensemble::sample_rng;
use noneq::granular::options::{Elastic, NoShear};
use noneq::granular::{paper, Configuration, Granular};
use noneq::stats::gate::Gate;
use noneq::stats::histogram::ft_binomial_fit;
use noneq::stats::summary::{autocorr_time_default, variance, Estimate, Moments};
use noneq::stats::tolerances::{DEFAULT_ALPHA, FT_MIN_BIN_COUNT};
use rayon::prelude::*;
use rstest::rstest;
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

/// Starts per chain of the shared-chain sampler: STARTS = 400 starts from 8 chains.
const SHARED_STARTS: u64 = 50;
/// Sweeps between two starts of a shared chain: 5 tau_int(U) (tau_int(U) = 20 sweeps by
/// (d)), so consecutive starts correlate by ~ e^-5 for an exponential decay; (f) checks
/// that the correlation and the chain-mean variance are those of independent starts.
const SHARED_THINNING: u64 = 100;

/// How the starts of a test set are drawn.
#[derive(Debug, Clone, Copy)]
enum Sampler {
    /// One anneal of SWEEPS sweeps per start.
    Independent,
    /// Shared chains: one anneal of SWEEPS sweeps per SHARED_STARTS starts, thinned by
    /// SHARED_THINNING sweeps.
    Shared,
}

fn metropolis_start(sampler: Sampler) -> Preparation {
    Preparation::Metropolis(MetropolisParams {
        sweeps: SWEEPS,
        anneal_from_beta: 10.0,
        chain: match sampler {
            Sampler::Independent => None,
            Sampler::Shared => Some(SharedChain {
                starts: SHARED_STARTS,
                thinning: SHARED_THINNING,
                seed: None,
            }),
        },
    })
}

/// The Metropolis starts at `beta` shared by the tests (computed once per process): STARTS
/// starts with seed `seed` (sample i is `prepare_sample(seed, i)`).
fn canonical(sampler: Sampler, beta: f64) -> &'static [Configuration] {
    static SETS: [OnceLock<Vec<Configuration>>; 6] = [const { OnceLock::new() }; 6];
    let (k, seed) = match beta {
        BETA => (0, 101),
        BETA2 => (1, 102),
        BETA_HOT => (2, 103),
        other => panic!("no start set at beta = {other}"),
    };
    let k = k + 3 * usize::from(matches!(sampler, Sampler::Shared));
    SETS[k].get_or_init(|| {
        let t = std::time::Instant::now();
        let c = starts(&metropolis_start(sampler), beta, STARTS, seed);
        eprintln!(
            "{STARTS} {sampler:?} starts at beta = {beta}: {:.2} s",
            t.elapsed().as_secs_f64()
        );
        c
    })
}

/// `count` starts (sample i is `prepare_sample(seed, i)`, for independent starts the
/// stream (seed, i) alone).
fn starts(prep: &Preparation, beta: f64, count: u64, seed: u64) -> Vec<Configuration> {
    let sys = system();
    (0..count)
        .into_par_iter()
        .map(|i| prepare_sample(&sys, prep, beta, 0.0, seed, i).config)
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

/// (a) The kinetic energy K of 400 Metropolis starts at beta = 250 is Gamma(3N/2, scale 1/beta):
/// the one-sample Kolmogorov-Smirnov test does not reject at KS_ALPHA = DEFAULT_ALPHA, for
/// independent and for shared-chain starts.
#[rstest]
#[case::independent(Sampler::Independent)]
#[case::shared_chain(Sampler::Shared)]
fn kinetic_energy_of_metropolis_starts_is_gamma(#[case] sampler: Sampler) {
    let (d, p) = gamma_ks(canonical(sampler, BETA));
    eprintln!("KS of K vs Gamma(3N/2, 1/beta): D = {d:.4}, p = {p:.4}");
    assert!(p > KS_ALPHA, "KS rejects: D = {d}, p = {p}");
}

/// (a) Negative control: 100 starts from the paper's velocity rescaling without momentum redraw
/// (100 steps, zeta = 0.5) fail the Kolmogorov-Smirnov test of K against Gamma(3N/2, scale 1/beta)
/// at KS_ALPHA.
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

/// (b) Equipartition of the Metropolis starts: <p_a^2 / m> = 1/beta for each component a = x, y, z
/// (mean over particles and starts, z-gate at DEFAULT_ALPHA), for independent and shared-chain
/// starts. Negative control: starts at beta = 200 checked against 1/250 fail.
#[rstest]
#[case::independent(Sampler::Independent)]
#[case::shared_chain(Sampler::Shared)]
fn equipartition_per_component(#[case] sampler: Sampler) {
    let gate = Gate::new("equipartition <p_a^2/m> = 1/beta", DEFAULT_ALPHA);
    let right = equipartition(canonical(sampler, BETA));
    for (a, m) in right.iter().enumerate() {
        let v = gate.check_equal(&m.estimate(), 1.0 / BETA);
        eprintln!("component {a}: {v}");
        v.assert_pass();
    }
    let hot = equipartition(canonical(sampler, BETA2));
    let v = gate.check_equal(&hot[0].estimate(), 1.0 / BETA);
    eprintln!("negative control (beta = {BETA2} vs 1/{BETA}): {v}");
    v.assert_fail();
}

/// (c) Configurational canonicity: the binomial maximum-likelihood slope of ln(P1(U)/P2(U)) from
/// the U histograms at beta1 = 250 and beta2 = 200 is beta2 - beta1 = -50 (z-gate at
/// DEFAULT_ALPHA), for independent and shared-chain starts. Negative control: the beta = 150 sample
/// labelled as beta2 = 200 fails.
#[rstest]
#[case::independent(Sampler::Independent)]
#[case::shared_chain(Sampler::Shared)]
fn potential_energy_histograms_at_two_temperatures_have_the_boltzmann_ratio(
    #[case] sampler: Sampler,
) {
    // ft_binomial_fit compares P_f(A) with P_r(-A): the second sample goes in negated.
    let u = |beta: f64, sign: f64| -> Vec<f64> {
        canonical(sampler, beta)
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

/// (d) Along one 20000-sweep Metropolis chain at beta = 250 (step size frozen after the anneal) the
/// integrated autocorrelation times (Sokal window) of U and sigma_xy are finite and converged, and
/// a start's production stretch (SWEEPS / 2 = 1000 sweeps) is at least 20 of them long.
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

/// Chains and starts per chain of (f): 64 chains give the chain-mean variance ratio a
/// relative error sqrt(2/63) = 0.18, so a statistical inefficiency of 1.6 or more (starts
/// that are effectively 1.6 times fewer) fails at alpha = 1e-3; 1216 consecutive pairs give
/// the lag-1 correlation an error 0.029 (a correlation of 0.095 fails).
const CORRELATION_CHAINS: u64 = 64;
const CORRELATION_STARTS: u64 = 20;

/// The potential energy and the shear stress of the starts of `chains` shared chains with
/// `thinning`, chain by chain.
fn chain_series(thinning: u64, seed: u64) -> Vec<Vec<(f64, f64)>> {
    let sys = system();
    let prep = Preparation::Metropolis(MetropolisParams {
        sweeps: SWEEPS,
        anneal_from_beta: 10.0,
        chain: Some(SharedChain {
            starts: CORRELATION_STARTS,
            thinning,
            seed: None,
        }),
    });
    (0..CORRELATION_CHAINS)
        .into_par_iter()
        .map(|c| {
            (0..CORRELATION_STARTS)
                .map(|k| {
                    let i = c * CORRELATION_STARTS + k;
                    let f = sys
                        .phase_functions(&prepare_sample(&sys, &prep, BETA, 0.0, seed, i).config);
                    (f.potential, f.stress_xy)
                })
                .collect()
        })
        .collect()
}

/// Pooled lag-1 autocorrelation of consecutive starts within chains, rho = sum (x_k - xbar)
/// (x_{k+1} - xbar) / sum (x - xbar)^2 (xbar over all starts), error 1/sqrt(pairs) under
/// independence.
fn lag1(chains: &[Vec<f64>]) -> Estimate {
    let all: Vec<f64> = chains.iter().flatten().copied().collect();
    let m = all.iter().sum::<f64>() / all.len() as f64;
    let c0: f64 = all.iter().map(|x| (x - m) * (x - m)).sum();
    let (mut c1, mut pairs) = (0.0, 0usize);
    for ch in chains {
        for w in ch.windows(2) {
            c1 += (w[0] - m) * (w[1] - m);
            pairs += 1;
        }
    }
    Estimate::new(
        c1 / c0 * all.len() as f64 / pairs as f64,
        1.0 / (pairs as f64).sqrt(),
        pairs as f64,
    )
}

/// Statistical inefficiency of a chain of B starts: g = B var(chain means) / var(starts),
/// 1 for independent starts; error g sqrt(2 / (C - 1)) (chi-square of C - 1 dof).
fn chain_inefficiency(chains: &[Vec<f64>]) -> Estimate {
    let means: Vec<f64> = chains
        .iter()
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .collect();
    let all: Vec<f64> = chains.iter().flatten().copied().collect();
    let b = chains[0].len() as f64;
    let g = b * variance(&means) / variance(&all);
    let c = chains.len() as f64;
    Estimate::new(g, g * (2.0 / (c - 1.0)).sqrt(), c)
}

/// (f) Starts of one shared chain, SHARED_THINNING sweeps apart, are independent to the
/// gates' resolution: the lag-1 correlation of U and of sigma_xy between consecutive starts
/// is 0 and the variance of chain means is var(U) / B (inefficiency 1), z-gates at
/// DEFAULT_ALPHA (their power in the constants above). So the ordinary error s / sqrt(n)
/// of any run is honest for shared-chain starts. Negative control: thinning by 2 sweeps
/// (0.1 tau_int) fails both.
#[test]
fn shared_chain_starts_are_uncorrelated_at_the_thinning() {
    let split = |s: &[Vec<(f64, f64)>]| -> [Vec<Vec<f64>>; 2] {
        [
            s.iter().map(|c| c.iter().map(|x| x.0).collect()).collect(),
            s.iter().map(|c| c.iter().map(|x| x.1).collect()).collect(),
        ]
    };
    let lag_gate = Gate::new("lag-1 correlation of consecutive starts = 0", DEFAULT_ALPHA);
    let g_gate = Gate::new("chain statistical inefficiency = 1", DEFAULT_ALPHA);
    let [u, sxy] = split(&chain_series(SHARED_THINNING, 404));
    for (name, x) in [("U", &u), ("sigma_xy", &sxy)] {
        let v = lag_gate.check_equal(&lag1(x), 0.0);
        eprintln!("{name}, thinning {SHARED_THINNING}: {v}");
        v.assert_pass();
    }
    let v = g_gate.check_equal(&chain_inefficiency(&u), 1.0);
    eprintln!("U, thinning {SHARED_THINNING}: {v}");
    v.assert_pass();
    let [u, _] = split(&chain_series(2, 405));
    let v = lag_gate.check_equal(&lag1(&u), 0.0);
    eprintln!("negative control, thinning 2: {v}");
    v.assert_fail();
    let v = g_gate.check_equal(&chain_inefficiency(&u), 1.0);
    eprintln!("negative control, thinning 2: {v}");
    v.assert_fail();
}

/// (g) A shared-chain start is a function of (seed, index) alone, bitwise: prepared in
/// order, in reverse order (every start recomputes its chain from the anneal) and each on a
/// fresh thread (empty chain cache) the starts agree; consecutive starts of a chain differ
/// (the chain moved) and so do the first starts of two chains.
#[test]
fn shared_chain_starts_depend_on_seed_and_index_only() {
    let sys = system();
    let prep = Preparation::Metropolis(MetropolisParams {
        sweeps: 40,
        anneal_from_beta: 10.0,
        chain: Some(SharedChain {
            starts: 5,
            thinning: 3,
            seed: None,
        }),
    });
    let one = |i: u64| prepare_sample(&sys, &prep, BETA, 0.1, 7, i).config;
    let in_order: Vec<Configuration> = (0..12).map(one).collect();
    let reversed: Vec<Configuration> = (0..12).rev().map(one).collect();
    let fresh: Vec<Configuration> = (0..12)
        .map(|i| std::thread::scope(|s| s.spawn(|| one(i)).join().expect("thread")))
        .collect();
    for i in 0..12 {
        assert_eq!(in_order[i], reversed[11 - i], "start {i}, reversed order");
        assert_eq!(in_order[i], fresh[i], "start {i}, fresh thread");
    }
    assert_ne!(in_order[0].r, in_order[1].r);
    assert_ne!(in_order[0].r, in_order[5].r);
    assert_ne!(in_order[0].p, in_order[1].p);
}
