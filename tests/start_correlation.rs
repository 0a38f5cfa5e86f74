//! Claim (docs/physics.md 4, "Starts from shared chains"): with starts drawn from shared
//! Metropolis chains (`start.preparation.metropolis.chain`), the runner's error bars are
//! honest even where consecutive starts of a chain are correlated, because its statistical
//! unit is the chain (`Plan::statistical_unit`): every mean and error is over chain means.
//!
//! 1. Deterministic: the runner's mean of an observable is the mean of every sample (the
//!    chains are equal blocks) and its error is the standard error of the chain means, both
//!    computed here from the per-sample series (UNIT_ROUNDOFF).
//! 2. Statistical: REPLICATES independent runs of the paper's system (thinning
//!    CORRELATED_THINNING = 10 sweeps, half of tau_int(U), where consecutive starts are
//!    strongly correlated) scatter as their reported errors say. Estimator: the variance
//!    ratio r = var_r(m_r) / mean_r(e_r^2) of the replicate means m_r and reported errors e_r
//!    of int_0^t Omega and H at t = 1; error sqrt(2 / (R - 1)) (the chi-square of R - 1
//!    degrees of freedom, dominating the error of the mean e^2); z-gate r = 1 at DEFAULT_ALPHA
//!    (normal approximation of the chi-square). With R = 64 it detects r >= 1.59 at 50 %
//!    power, i.e. errors understated by 1.26x. Negative control: the per-sample errors of the
//!    same samples (as if the starts were independent) are rejected for int Omega, r ~ g ~ 3.
//! 3. The cost of one effectively independent start (the inefficiency g measured by the
//!    same chain means) is printed per thinning: `cargo test --test start_correlation --
//!    --nocapture`.

mod common;

use noneq::engine::series::Series;
use noneq::ensemble::granular::SharedChain;
use noneq::observables::Observable;
use noneq::scene::{PreparationSpec, Scene};
use noneq::stats::gate::Gate;
use noneq::stats::summary::Estimate;
use noneq::stats::tolerances::DEFAULT_ALPHA;

/// Relative round-off allowed between the runner's chain-mean statistics and the same
/// statistics computed here: both sum the same numbers, in other orders (streaming Welford
/// moments against two-pass sums), ~1e-15 relative per operation over ~100 units.
const UNIT_ROUNDOFF: f64 = 1e-10;

/// Sweeps between two starts of a chain in claim 2: half of tau_int(U) = 20 sweeps
/// (tests/ensemble_canonical.rs), so consecutive starts are strongly correlated.
const CORRELATED_THINNING: u64 = 10;

/// Starts per chain and chains per replicate run of claim 2.
const STARTS: u64 = 10;
const CHAINS: u64 = 8;

/// Chains per thinning in claim 3: 64 give g a relative error sqrt(2/63) = 0.18 (and the
/// normal approximation its MIN_N_EFF).
const INEFFICIENCY_CHAINS: u64 = 64;

/// Independent replicate runs of claim 2 (see the module docs for the power).
const REPLICATES: u64 = 64;

/// The paper-fig1 scene, 1 time unit, recording H and int Omega, from shared chains.
fn scene(seed: u64, thinning: u64, chains: u64) -> Scene {
    let mut s = noneq::scenes::load("paper-fig1").expect("built-in");
    s.samples = STARTS * chains;
    s.seed = seed;
    s.duration = 1.0;
    s.output.interval = 0.5;
    s.output.observables = vec![Observable::Energy, Observable::IntOmega];
    if let PreparationSpec::Metropolis(m) = &mut s.start.preparation {
        m.chain = Some(SharedChain {
            starts: STARTS,
            thinning,
            seed: None,
        });
    }
    s
}

/// Observable `k` at output `t` of every sample, chain by chain.
fn chains_of(series: &[Series], k: usize, t: usize) -> Vec<Vec<f64>> {
    series
        .chunks(STARTS as usize)
        .map(|c| c.iter().map(|x| x.values[k][t]).collect())
        .collect()
}

fn chain_means(chains: &[Vec<f64>]) -> Vec<f64> {
    chains
        .iter()
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .collect()
}

/// Claim 1: the runner's statistics are those of the chain means.
#[test]
fn the_runners_errors_are_those_of_the_chain_means() {
    let (result, series) = common::run_with_series(&scene(31, CORRELATED_THINNING, 12));
    let last = result.times.len() - 1;
    for (k, name) in ["energy", "int_omega"].into_iter().enumerate() {
        let units = common::mean_estimate(&chain_means(&chains_of(&series, k, last)));
        let samples: Vec<f64> = series.iter().map(|x| x.values[k][last]).collect();
        let every = common::mean_estimate(&samples);
        let reported = &result.observables[name];
        let error = reported.std_error[last].expect("an error bar");
        println!(
            "{name}: runner {:.8} +- {:.8}; chain means {:.8} +- {:.8}; as independent samples +- {:.8}",
            reported.mean[last], error, units.value, units.std_error, every.std_error
        );
        assert!((reported.mean[last] - every.value).abs() <= UNIT_ROUNDOFF * every.value.abs());
        assert!((error - units.std_error).abs() <= UNIT_ROUNDOFF * units.std_error);
    }
}

/// Claim 2: replicate runs scatter as the chain-mean errors say; control: the per-sample
/// errors of the same samples understate the scatter.
#[test]
fn chain_mean_errors_predict_the_scatter_of_replicate_runs() {
    let runs: Vec<(noneq::results::RunResult, Vec<Series>)> = (0..REPLICATES)
        .map(|r| common::run_with_series(&scene(1000 + r, CORRELATED_THINNING, CHAINS)))
        .collect();
    let last = runs[0].0.times.len() - 1;
    let ratio = |means: &[f64], errors: &[f64]| -> Estimate {
        let n = means.len() as f64;
        let m = means.iter().sum::<f64>() / n;
        let spread = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
        let e2 = errors.iter().map(|e| e * e).sum::<f64>() / n;
        Estimate::new(spread / e2, (2.0 / (n - 1.0)).sqrt(), n)
    };
    let gate = Gate::new(
        "replicate scatter / reported error^2 = 1 (shared chains, thinning 10)",
        DEFAULT_ALPHA,
    );
    let control = Gate::new(
        "control: replicate scatter / per-sample error^2 = 1",
        DEFAULT_ALPHA,
    );
    for (k, name) in ["energy", "int_omega"].into_iter().enumerate() {
        let means: Vec<f64> = runs
            .iter()
            .map(|r| r.0.observables[name].mean[last])
            .collect();
        let reported: Vec<f64> = runs
            .iter()
            .map(|r| r.0.observables[name].std_error[last].expect("an error bar"))
            .collect();
        let per_sample: Vec<f64> = runs
            .iter()
            .map(|r| {
                let x: Vec<f64> = r.1.iter().map(|s| s.values[k][last]).collect();
                common::mean_estimate(&x).std_error
            })
            .collect();
        let v = gate.check_equal(&ratio(&means, &reported), 1.0);
        println!("{name} at t = 1: {v}");
        v.assert_pass();
        // Asserted for int Omega, whose starts are the more correlated (g ~ 3, z ~ 11);
        // for H (g ~ 1.6-2.4) the control is printed only, its z ~ 3.4 is at the threshold.
        let v = control.check_equal(&ratio(&means, &per_sample), 1.0);
        println!("{name} at t = 1: {v}");
        if name == "int_omega" {
            v.assert_fail();
        }
    }
}

/// Claim 3 (a measurement): the statistical inefficiency g = B var(chain means) / var(starts)
/// of H(1) and int_0^1 Omega per thinning, and the start's cost per effectively independent
/// start, g * thinning sweeps. Asserts only that correlated starts are detected at thinning
/// 10 (the claim g <= 1 of independent starts is rejected for both), the fact claim 2's
/// control relies on.
#[test]
fn the_inefficiency_of_chain_starts_per_thinning() {
    for thinning in [CORRELATED_THINNING, 100] {
        let (result, series) = common::run_with_series(&scene(77, thinning, INEFFICIENCY_CHAINS));
        let last = result.times.len() - 1;
        for (k, name) in ["energy", "int_omega"].into_iter().enumerate() {
            let chains = chains_of(&series, k, last);
            let all: Vec<f64> = chains.iter().flatten().copied().collect();
            let var = |x: &[f64]| {
                let e = common::mean_estimate(x);
                e.std_error * e.std_error * x.len() as f64
            };
            let g = STARTS as f64 * var(&chain_means(&chains)) / var(&all);
            let error = g * (2.0 / (chains.len() as f64 - 1.0)).sqrt();
            println!(
                "thinning {thinning:>3}: {name:<9} g = {g:.2} +- {error:.2}, {:.0} sweeps per effectively independent start",
                g * thinning as f64
            );
            if thinning == CORRELATED_THINNING {
                Gate::new(
                    "starts 10 sweeps apart are independent: g <= 1",
                    DEFAULT_ALPHA,
                )
                .check_at_most(&Estimate::new(g, error, chains.len() as f64), 1.0)
                .assert_fail();
            }
        }
    }
}

/// The paper-scale runs (`noneq reproduce --scale paper`) plan with their starts from
/// `scenes::PAPER_CHAIN`: each paper scene's sample count is whole chains, and the chain is
/// its statistical unit; a scene that is not the paper's keeps its own starts (unit 1 or 2).
#[test]
fn the_paper_scale_runs_take_chains_as_their_units() {
    for mut s in noneq::scenes::builtin() {
        let paper = noneq::scenes::paper_samples(&s.name).is_some();
        noneq::scenes::paper_scale(&mut s);
        let plan = noneq::plan::Plan::from_scene(&s).unwrap_or_else(|e| panic!("{}: {e}", s.name));
        if paper {
            assert_eq!(
                plan.statistical_unit(),
                noneq::scenes::PAPER_CHAIN.starts,
                "{}",
                s.name
            );
        } else {
            assert!(plan.statistical_unit() <= 2, "{}", s.name);
        }
    }
}

/// The IFT average over units: a unit's weight is the mean of its samples' e^{-int Omega},
/// summed below the unit's smallest exponent, so exponents 1000 apart (e^{1000} overflows)
/// give -ln <e^{-int Omega}> = ln 2 exactly whichever sample comes first, within one
/// accumulator or joined across a merge of two (two such units). A sum pivoted at the larger
/// exponent, e^{1000} + 1, overflows: the cargo-mutants variants that pick the wrong pivot
/// in `OpenUnit::absorb` fail here.
#[test]
fn unit_weights_far_apart_neither_overflow_nor_depend_on_order() {
    use noneq::engine::reducer::Accumulate;
    use noneq::engine::series::{SampleRecord, SeriesAccumulator, SeriesContext};
    let ctx = SeriesContext {
        samples: 4,
        keep_series: false,
        unit: 2,
    };
    let sample = |index: u64, x: f64| SampleRecord {
        index,
        series: Series {
            values: vec![vec![0.0]],
            int_omega: vec![x],
            omega: vec![0.0],
        },
        reverse_work: None,
    };
    let unit = |first: u64, a: f64, b: f64, joined: bool| {
        if joined {
            SeriesAccumulator::first(&ctx, sample(first, a))
                .merge(SeriesAccumulator::first(&ctx, sample(first + 1, b)))
        } else {
            let mut acc = SeriesAccumulator::first(&ctx, sample(first, a));
            acc.push(&ctx, sample(first + 1, b));
            acc
        }
    };
    let ln2 = std::f64::consts::LN_2;
    for (a, b) in [(1000.0, 0.0), (0.0, 1000.0)] {
        for joined in [false, true] {
            let acc = unit(0, a, b, joined).merge(unit(2, a, b, joined));
            assert_eq!(acc.open_units(), 0, "both units are closed");
            let df = acc.ift[0].finish().free_energy_estimate().value;
            assert!((df - ln2).abs() < 1e-12, "({a}, {b}): Delta F = {df}");
        }
    }
}
