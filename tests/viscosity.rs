//! Claim (docs/physics.md 3.6, "The zero-shear viscosity (38)"): for the elastic spheres
//! (zeta = 0) started canonical at s = 0, the linear response of the stress to a small shear
//! rate is exact for a finite periodic cell under Lees-Edwards in the form
//!
//! ```text
//! lim_{gdot -> 0} -<sigma_xy(t)>/gdot = eta_GK(t) + G_N t,
//! eta_GK(t) = beta V int_0^t <sigma_xy(0) sigma_xy(tau)>_eq dtau          (the paper's (38) up to t)
//! G_N t     = -int_0^t dM(tau; s)/ds|_0 dtau                              (the strain term of 3.6)
//! ```
//!
//! with G_N = -c/(beta V) the static shear modulus of the finite cell (3.1). In a fluid G_N is
//! O(kT/V) and vanishes as N -> infinity, and eta_GK(t) reaches a plateau, the zero-shear
//! viscosity (38); in the paper's dense glassy cell G_N is finite (its static shear modulus,
//! 3.1) and the response keeps an elastic drift G_N t.
//!
//! Estimators, all through the scene runner (the one path loop, reducer and sigma_xy):
//! - eta_GK(t): the per-sample observable `green_kubo_viscosity`,
//!   beta V sigma(0) int_0^t sigma(tau) dtau, at gdot = 0 from canonical starts (error over
//!   independent starts, or over whole shared Metropolis chains, `CHAIN_STARTS`).
//! - DS: -sigma_xy(t)/gdot at a small gdot from reflected pairs (`start.reflected_pairs`: the
//!   pair mean is the part of the response odd in gdot, so its noise scales like gdot and
//!   -sigma/gdot has a gdot-independent error), error over pair means.
//! - the strain term per sample: -(X_LE - X_TTCF)/gdot with X_LE = `stress_xy_ttcf_le` and
//!   X_TTCF = `stress_xy_ttcf` from the same samples (their difference is exactly
//!   gdot int_0^t (beta W(0) sigma + d sigma/ds)).
//!
//! Gates (DEFAULT_ALPHA = 1e-3, two-sided 3.29 se, DS and GK from independent runs so their
//! errors add in quadrature; each gate prints its detectable size at power 0.9):
//! 1. Fluid, phi = 0.4 (N = 18, beta = 250): DS - strain term = eta_GK at t = 1 and 2, and
//!    DS = eta_GK (the strain term is below the resolution). Negative controls: the printed eta = +<sigma_xy>/gdot (text after (38)), and the GK
//!    integral without the factor V, both fail.
//! 2. Solid, the paper's phi = 0.66 (zeta = 0): the same exact statement passes at t = 1,
//!    and with the strain term dropped (DS = eta_GK, the N -> infinity fluid statement) it
//!    fails (the strain term is the finite cell's shear modulus times t).
//! 3. Fluidity: at phi = 0.4 the particles leave their cages (mean-square displacement at
//!    t = 20 at least 0.5 d^2, one-sided); the same gate fails at phi = 0.66 (control).
//!
//! The gdot -> 0 extrapolation over gdot = 0.02, 0.01, 0.005 (a linear fit in gdot per
//! pair), the plateau at t = 5 and G_N of the fluid are the ignored test below (command in
//! its doc).

mod common;

use noneq::engine::series::Series;
use noneq::observables::Observable;
use noneq::scene::{PreparationSpec, Scene, SystemSpec};
use noneq::stats::gate::{min_detectable_violation, Gate};
use noneq::stats::summary::Estimate;
use noneq::stats::tolerances::DEFAULT_ALPHA;

/// A fluid volume fraction of the N = 18 soft spheres at beta = 250: below hard-sphere
/// freezing (0.494); the stress autocorrelation decays within t ~ 2 (C(2)/C(0) ~ 0.15,
/// C(5)/C(0) ~ 0.03).
const PHI_FLUID: f64 = 0.4;
/// The paper's volume fraction, above random close packing: a glassy cell with the static
/// shear modulus G = 0.047 (3.1), whose particles still creep (MSD ~0.2 d^2 by t = 20).
const PHI_SOLID: f64 = 0.66;
/// The small shear rate of the CI gates: heating eta gdot^2 t V ~ 1e-4 of H over t = 2.
const GDOT_SMALL: f64 = 0.01;
/// Time step: the leapfrog error of sigma_xy at dt = 0.01 is ~1e-4 of its statistical error
/// here (docs/scenes.md, "Choosing dt"; 220 steps per contact).
const DT: f64 = 0.01;
/// Power of the detectable sizes printed beside the gates.
const POWER: f64 = 0.9;
/// Consecutive samples drawn from one shared Metropolis chain in the fluid's CI runs
/// (`metropolis.chain` {starts, thinning 100}: 150 sweeps per start instead of 1000). The
/// chain's states are 100 sweeps apart, several times its autocorrelation time
/// (src/ensemble/shared_chain.rs), but no independence is assumed: every error of a chained
/// run is over the means of whole chains, which are independent.
const CHAIN_STARTS: usize = 20;

/// How the starts are prepared: `Independent` (1000 Metropolis sweeps each) or `Chained`
/// (CHAIN_STARTS consecutive starts from one shared chain).
#[derive(Clone, Copy)]
enum Starts {
    Independent,
    Chained,
}

impl Starts {
    /// Samples per independent block.
    fn block(self) -> usize {
        match self {
            Starts::Independent => 1,
            Starts::Chained => CHAIN_STARTS,
        }
    }
}

/// The mean of `x` with its error over the means of consecutive blocks of `block` values
/// (the independent units; `block` divides the length).
fn blocked(x: &[f64], block: usize) -> Estimate {
    let means: Vec<f64> = x
        .chunks(block)
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .collect();
    common::mean_estimate(&means)
}

/// The elastic spheres (N = 18, beta = 250, zeta = 0) at `phi`, sheared at `gdot1` from a
/// canonical start at s = 0 (1000 Metropolis sweeps, or a shared chain), recorded every step.
fn spheres(
    phi: f64,
    gdot1: f64,
    pairs: bool,
    starts: Starts,
    samples: u64,
    seed: u64,
    duration: f64,
) -> Scene {
    let mut s = noneq::scenes::load("elastic-spheres").expect("built-in");
    if let SystemSpec::Granular(g) = &mut s.system {
        g.volume_fraction = Some(phi);
        g.zeta = 0.0;
        g.shear.gdot1 = gdot1;
    }
    if let PreparationSpec::Metropolis(m) = &mut s.start.preparation {
        m.sweeps = 1000;
        if let Starts::Chained = starts {
            m.chain = Some(noneq::ensemble::granular::SharedChain {
                starts: CHAIN_STARTS as u64,
                thinning: 100,
                seed: None,
            });
        }
    }
    s.start.reflected_pairs = pairs;
    s.integrator.dt = DT;
    s.output.interval = DT;
    s.output.observables = if gdot1 == 0.0 {
        vec![Observable::StressXy, Observable::GreenKuboViscosity]
    } else {
        vec![
            Observable::StressXy,
            Observable::StressXyTtcf,
            Observable::StressXyTtcfLe,
        ]
    };
    s.samples = samples;
    s.seed = seed;
    s.duration = duration;
    s
}

fn index(times: &[f64], t: f64) -> usize {
    times
        .iter()
        .position(|&x| (x - t).abs() < 1e-9)
        .expect("on the grid")
}

fn show(e: &Estimate) -> String {
    format!("{:.5} +- {:.5}", e.value, e.std_error)
}

/// a - b of independent estimates.
fn difference(a: &Estimate, b: &Estimate) -> Estimate {
    Estimate::new(
        a.value - b.value,
        a.std_error.hypot(b.std_error),
        a.n_eff.min(b.n_eff),
    )
}

/// The equilibrium run: eta_GK(t) per sample and C(t)/C(0) from the same samples.
struct GreenKubo {
    times: Vec<f64>,
    series: Vec<Series>,
    volume: f64,
    block: usize,
}

impl GreenKubo {
    fn run(phi: f64, starts: Starts, samples: u64, seed: u64, duration: f64) -> Self {
        let scene = spheres(phi, 0.0, false, starts, samples, seed, duration);
        let plan = noneq::plan::Plan::from_scene(&scene).expect("valid");
        let volume = match &plan.system {
            noneq::plan::SystemPlan::Granular(g) => g.system.volume(),
            noneq::plan::SystemPlan::Oscillator(_) => unreachable!("granular scene"),
        };
        let (times, series) = common::sample_series(&scene);
        GreenKubo {
            times,
            series,
            volume,
            block: starts.block(),
        }
    }

    /// eta_GK(t), the mean of `green_kubo_viscosity`, with its error over blocks.
    fn eta(&self, t: f64) -> Estimate {
        blocked(&self.values(t), self.block)
    }

    /// The statistical inefficiency of the blocks, (se over blocks / se over samples)^2:
    /// about 1 when the samples within a block are independent.
    fn inefficiency(&self, t: f64) -> f64 {
        let v = self.values(t);
        (blocked(&v, self.block).std_error / common::mean_estimate(&v).std_error).powi(2)
    }

    fn values(&self, t: f64) -> Vec<f64> {
        let k = index(&self.times, t);
        self.series.iter().map(|x| x.values[1][k]).collect()
    }

    /// C(t)/C(0), per-sample sigma(0) sigma(t) over sigma(0)^2.
    fn decay(&self, t: f64) -> f64 {
        let k = index(&self.times, t);
        let c = |k: usize| -> f64 {
            self.series
                .iter()
                .map(|x| x.values[0][0] * x.values[0][k])
                .sum::<f64>()
        };
        c(k) / c(0)
    }
}

/// The sheared run from reflected pairs: per pair DS = -sigma/gdot and the strain term
/// -(X_LE - X_TTCF)/gdot.
struct DirectSimulation {
    times: Vec<f64>,
    series: Vec<Series>,
    gdot: f64,
    block: usize,
}

impl DirectSimulation {
    fn run(phi: f64, gdot: f64, starts: Starts, samples: u64, seed: u64, duration: f64) -> Self {
        let scene = spheres(phi, gdot, true, starts, samples, seed, duration);
        let (times, series) = common::sample_series(&scene);
        DirectSimulation {
            times,
            series,
            gdot,
            block: starts.block(),
        }
    }

    /// The mean of per-pair values with its error over independent blocks (whole chains).
    fn estimate(&self, pairs: &[f64]) -> Estimate {
        blocked(pairs, self.block.div_ceil(2))
    }

    /// Pair means of f(sample, output index) at t.
    fn pairs(&self, t: f64, f: &dyn Fn(&Series, usize) -> f64) -> Vec<f64> {
        let k = index(&self.times, t);
        self.series
            .chunks(2)
            .map(|p| 0.5 * (f(&p[0], k) + f(&p[1], k)))
            .collect()
    }

    /// -sigma_xy(t)/gdot per pair (the DS viscosity, eta = -<sigma_xy>/gdot).
    fn eta(&self, t: f64) -> Vec<f64> {
        let g = self.gdot;
        self.pairs(t, &|x, k| -x.values[0][k] / g)
    }

    /// G_N t per pair: -(X_LE - X_TTCF)/gdot.
    fn strain_term(&self, t: f64) -> Vec<f64> {
        let g = self.gdot;
        self.pairs(t, &|x, k| -(x.values[2][k] - x.values[1][k]) / g)
    }

    /// DS minus the strain term per pair: the estimate of eta_GK(t).
    fn eta_without_strain_term(&self, t: f64) -> Vec<f64> {
        let (a, b) = (self.eta(t), self.strain_term(t));
        a.iter().zip(&b).map(|(a, b)| a - b).collect()
    }
}

/// Claim 1 of the file doc (fluid, phi = 0.4): DS at gdot = 0.01 (2000 samples in reflected
/// pairs) minus the strain term equals the equilibrium Green-Kubo integral eta_GK(t) (4000
/// starts) at t = 1, 2 (DEFAULT_ALPHA, independent errors in quadrature, each over whole
/// shared chains of CHAIN_STARTS starts), and so does DS alone (the fluid's strain term G_N t
/// is below the resolution). Controls: the printed
/// eta = +<sigma_xy>/gdot and eta_GK without the factor V fail.
#[test]
fn the_small_shear_rate_response_of_a_fluid_is_the_green_kubo_integral() {
    let gk = GreenKubo::run(PHI_FLUID, Starts::Chained, 4000, 21, 2.0);
    let ds = DirectSimulation::run(PHI_FLUID, GDOT_SMALL, Starts::Chained, 2000, 22, 2.0);
    for t in [1.0, 2.0] {
        let eta_gk = gk.eta(t);
        let eta_ds = ds.estimate(&ds.eta(t));
        let strain = ds.estimate(&ds.strain_term(t));
        let exact = ds.estimate(&ds.eta_without_strain_term(t));
        let gap = difference(&exact, &eta_gk);
        let printed = Estimate::new(-eta_ds.value, eta_ds.std_error, eta_ds.n_eff);
        let no_volume = Estimate::new(
            eta_gk.value / gk.volume,
            eta_gk.std_error / gk.volume,
            eta_gk.n_eff,
        );
        println!(
            "phi = {PHI_FLUID}, t = {t}: eta_GK {}, DS -<sigma>/gdot {}, strain term G_N t {}, DS - strain {}; DS - strain - eta_GK {} (detects {:.5}); C(t)/C(0) = {:.3}; chain inefficiency of eta_GK {:.2}",
            show(&eta_gk),
            show(&eta_ds),
            show(&strain),
            show(&exact),
            show(&gap),
            min_detectable_violation(gap.std_error, DEFAULT_ALPHA, POWER),
            gk.decay(t),
            gk.inefficiency(t)
        );
        let gate = |what: &str| Gate::new(format!("fluid, t = {t}: {what}"), DEFAULT_ALPHA);
        gate("DS - strain term = eta_GK")
            .check_equal(&gap, 0.0)
            .assert_pass();
        gate("strain term below resolution: DS = eta_GK")
            .check_equal(&difference(&eta_ds, &eta_gk), 0.0)
            .assert_pass();
        gate("control: printed +<sigma>/gdot = eta_GK")
            .check_equal(&difference(&printed, &eta_gk), 0.0)
            .assert_fail();
        gate("control: eta_GK without V = DS - strain term")
            .check_equal(&difference(&exact, &no_volume), 0.0)
            .assert_fail();
    }
    assert!(gk.decay(2.0) < 0.3, "the fluid's stress correlation decays");
}

/// Claim 2 of the file doc (solid, phi = 0.66, zeta = 0): DS - strain term = eta_GK at t = 1
/// (800 samples each way, DEFAULT_ALPHA); with the strain term dropped (DS = eta_GK, the
/// N -> infinity fluid statement) it fails: the strain term is G_N t with G_N ~ G = 0.047 of
/// 3.1.
#[test]
fn in_the_solid_the_strain_term_is_needed() {
    let gk = GreenKubo::run(PHI_SOLID, Starts::Independent, 800, 31, 2.0);
    let ds = DirectSimulation::run(PHI_SOLID, GDOT_SMALL, Starts::Independent, 800, 32, 1.0);
    let t = 1.0;
    let eta_gk = gk.eta(t);
    let eta_ds = ds.estimate(&ds.eta(t));
    let strain = ds.estimate(&ds.strain_term(t));
    let exact = ds.estimate(&ds.eta_without_strain_term(t));
    let gap = difference(&exact, &eta_gk);
    let dropped = difference(&eta_ds, &eta_gk);
    let growth = difference(&gk.eta(2.0), &eta_gk);
    println!(
        "phi = {PHI_SOLID}, t = {t}: eta_GK {}, DS {}, strain term G_N t {}; DS - strain - eta_GK {} (detects {:.5}); strain term dropped: DS - eta_GK {}; eta_GK(2) - eta_GK(1) {} (overlapping samples); C(1)/C(0) = {:.3}, C(2)/C(0) = {:.3}",
        show(&eta_gk),
        show(&eta_ds),
        show(&strain),
        show(&gap),
        min_detectable_violation(gap.std_error, DEFAULT_ALPHA, POWER),
        show(&dropped),
        show(&growth),
        gk.decay(1.0),
        gk.decay(2.0)
    );
    let gate = |what: &str| Gate::new(format!("solid, t = {t}: {what}"), DEFAULT_ALPHA);
    gate("DS - strain term = eta_GK")
        .check_equal(&gap, 0.0)
        .assert_pass();
    gate("control: strain term dropped, DS = eta_GK")
        .check_equal(&dropped, 0.0)
        .assert_fail();
}

/// Least-squares intercept weights at x = 0 for a line through the points `x`.
fn intercept_weights(x: &[f64]) -> Vec<f64> {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    x.iter().map(|a| 1.0 / n - mx * (a - mx) / sxx).collect()
}

/// Paper-scale measurement of the zero-shear viscosity (38) of the fluid (phi = 0.4):
/// eta_GK(t) from 8000 equilibrium starts at t = 1, 2, 5; DS at gdot = 0.02, 0.01, 0.005 from
/// the same 4000 starts in reflected pairs (same seed: common random numbers), extrapolated
/// to gdot = 0 per pair by a linear fit in gdot (the slope must vanish: the response is odd
/// in gdot, so -sigma/gdot is even), compared with eta_GK (DEFAULT_ALPHA); the strain term
/// G_N t measured at gdot = 0.005. Run:
/// `cargo test --test viscosity -- --ignored --nocapture` (about 3 min on 2 cores).
#[test]
#[ignore = "paper-scale: 8000 + 3 x 4000 samples to t = 5, about 3 min"]
fn the_zero_shear_viscosity_of_the_fluid_extrapolated_to_zero_shear_rate() {
    let gk = GreenKubo::run(PHI_FLUID, Starts::Independent, 8000, 41, 5.0);
    let rates = [0.02, 0.01, 0.005];
    let runs: Vec<DirectSimulation> = rates
        .iter()
        .map(|&g| DirectSimulation::run(PHI_FLUID, g, Starts::Independent, 4000, 42, 5.0))
        .collect();
    let w = intercept_weights(&rates);
    for t in [1.0, 2.0, 5.0] {
        let eta_gk = gk.eta(t);
        let per_rate: Vec<Vec<f64>> = runs.iter().map(|r| r.eta(t)).collect();
        let fit = |weights: &[f64]| -> Estimate {
            let v: Vec<f64> = (0..per_rate[0].len())
                .map(|i| weights.iter().zip(&per_rate).map(|(w, y)| w * y[i]).sum())
                .collect();
            common::mean_estimate(&v)
        };
        let intercept = fit(&w);
        let mx = rates.iter().sum::<f64>() / 3.0;
        let sxx: f64 = rates.iter().map(|a| (a - mx).powi(2)).sum();
        let slope = fit(&rates.iter().map(|a| (a - mx) / sxx).collect::<Vec<_>>());
        let strain = common::mean_estimate(&runs[2].strain_term(t));
        let gap = difference(&intercept, &eta_gk);
        let each: Vec<String> = per_rate
            .iter()
            .zip(&rates)
            .map(|(v, g)| format!("gdot {g}: {}", show(&common::mean_estimate(v))))
            .collect();
        println!(
            "t = {t}: eta_GK {} (C(t)/C(0) = {:.3}); DS {}; extrapolated to gdot = 0: {} (slope {}); strain term G_N t at gdot = 0.005: {}; DS(0) - eta_GK {} (detects {:.5})",
            show(&eta_gk),
            gk.decay(t),
            each.join(", "),
            show(&intercept),
            show(&slope),
            show(&strain),
            show(&gap),
            min_detectable_violation(gap.std_error, DEFAULT_ALPHA, POWER)
        );
        Gate::new(
            format!("fluid, t = {t}: DS extrapolated to gdot = 0 = eta_GK"),
            DEFAULT_ALPHA,
        )
        .check_equal(&gap, 0.0)
        .assert_pass();
    }
}

/// Starts of the mean-square displacement check (MIN_N_EFF = 50 for the gate's normal
/// approximation).
const STARTS: u64 = 64;

/// A particle that has moved half a diameter (MSD 0.5 d^2) has left its first shell of
/// neighbours: the cage size of a dense packing is ~0.1 d (MSD ~0.01 d^2).
const LEFT_CAGE_MSD: f64 = 0.5;

/// The mean-square displacement per particle at t = 5 and 20 (centre-of-mass motion
/// removed; mean and error over STARTS canonical starts at `phi` without shear).
fn msd(phi: f64) -> (Estimate, Estimate) {
    use noneq::ensemble::granular::{prepare_sample, MetropolisParams, Preparation};
    use noneq::granular::neighbors::PairSearch;
    use noneq::granular::options::{Elastic, NoShear};
    use noneq::integrators::Leapfrog;
    let sys = common::model(18, phi, Elastic, NoShear, PairSearch::AllPairs);
    let prep = Preparation::Metropolis(MetropolisParams {
        sweeps: 1000,
        anneal_from_beta: 10.0,
        chain: None,
    });
    let le = sys.cell(0.0);
    let (steps_5, steps_20) = (500, 2000);
    let (mut at_5, mut at_20) = (Vec::new(), Vec::new());
    for i in 0..STARTS {
        let mut state = prepare_sample(&sys, &prep, 250.0, 0.0, 51, i).config;
        let mut last = state.r.clone();
        let mut moved = vec![nalgebra::Vector3::zeros(); 18];
        common::run_observed(
            &sys,
            &mut Leapfrog::new(),
            &mut state,
            DT,
            steps_20,
            |k, _, s| {
                for ((m, r), r0) in moved.iter_mut().zip(&s.r).zip(&mut last) {
                    *m += le.displacement(r, r0);
                    *r0 = *r;
                }
                if k == steps_5 || k == steps_20 {
                    let centre = moved.iter().sum::<nalgebra::Vector3<f64>>() / 18.0;
                    let v = moved
                        .iter()
                        .map(|m| (m - centre).norm_squared())
                        .sum::<f64>()
                        / 18.0;
                    if k == steps_5 {
                        at_5.push(v)
                    } else {
                        at_20.push(v)
                    }
                }
            },
        )
        .expect("runs");
    }
    (common::mean_estimate(&at_5), common::mean_estimate(&at_20))
}

/// The fluid's particles leave their cages (64 canonical starts each, no shear, centre of
/// mass removed): at phi = 0.4 the mean-square displacement at t = 20 is at least
/// LEFT_CAGE_MSD = 0.5 d^2 (DEFAULT_ALPHA, one-sided, error over starts). Control: the
/// paper's phi = 0.66, whose particles move far less by t = 20, fails the same gate.
#[test]
fn the_fluid_particles_leave_their_cages() {
    let (fluid_5, fluid_20) = msd(PHI_FLUID);
    let (dense_5, dense_20) = msd(PHI_SOLID);
    println!(
        "MSD per particle (d^2) at t = 5, 20: phi = {PHI_FLUID}: {}, {}; phi = {PHI_SOLID}: {}, {}",
        show(&fluid_5),
        show(&fluid_20),
        show(&dense_5),
        show(&dense_20)
    );
    Gate::new("fluid: MSD(20) >= 0.5 d^2", DEFAULT_ALPHA)
        .check_at_least(&fluid_20, LEFT_CAGE_MSD)
        .assert_pass();
    Gate::new("control: phi = 0.66, MSD(20) >= 0.5 d^2", DEFAULT_ALPHA)
        .check_at_least(&dense_20, LEFT_CAGE_MSD)
        .assert_fail();
}
