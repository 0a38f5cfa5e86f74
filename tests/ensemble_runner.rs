//! Claim: the streaming ensemble statistics are the textbook ones and the kept series are
//! the samples themselves: (a) for a run that keeps every sample's series, the streamed
//! mean and standard error equal the two-pass mean and `s / sqrt(n)` (n - 1 variance)
//! computed from those series, to rounding; (b) sample i depends on (seed, i) alone, so
//! the first 8 series of a 20-sample run are bitwise the series of the 8-sample run;
//! (c) a run of more than PER_SAMPLE_LIMIT samples keeps no series.
//! Negative control of (b): the 8-sample run with another seed differs from the prefix.

use noneq::engine::dispatch::Observers;
use noneq::plan::PER_SAMPLE_LIMIT;
use noneq::results::RunResult;
use noneq::scene::Scene;
use noneq::shards::run_scene;
use noneq::stats::summary::{mean, variance};

/// Rounding slack between Welford/Chan streaming and the two-pass formulas, relative to
/// the spread of the data: each accumulates ~ n ulp (n = 64 here, 64 x 1.1e-16 = 7e-15);
/// 1e-12 leaves two decades of headroom yet catches any formula error (an n vs n - 1 in
/// the variance is a 0.8 % change at n = 64).
const ROUNDING_TOLERANCE: f64 = 1e-12;

fn oscillator(samples: u64, seed: u64) -> Scene {
    let mut s = noneq::scenes::load("damped-oscillator").expect("built-in scene");
    s.samples = samples;
    s.seed = seed;
    s
}

fn run(samples: u64, seed: u64) -> RunResult {
    run_scene(&oscillator(samples, seed), &Observers::NONE).expect("runs")
}

/// (a) For a run that keeps every sample's series (PER_SAMPLE_LIMIT samples) the streamed mean and
/// standard error of every observable at every time are the two-pass mean and s / sqrt(n) (n - 1
/// variance) of those series, to ROUNDING_TOLERANCE = 1e-12 of the spread; only `ift_weight` and
/// `omega_weighted` may refuse an error bar.
#[test]
fn streamed_statistics_equal_the_two_pass_ones() {
    let r = run(PER_SAMPLE_LIMIT, 3);
    let n = PER_SAMPLE_LIMIT as f64;
    for (name, o) in &r.observables {
        let series = o.per_sample.as_ref().expect("series kept");
        assert_eq!(series.len() as u64, PER_SAMPLE_LIMIT, "{name}");
        for t in 0..r.times.len() {
            let x: Vec<f64> = series.iter().map(|s| s[t]).collect();
            let (m, se) = (mean(&x), (variance(&x) / n).sqrt());
            let scale = m.abs().max(se * n.sqrt()).max(f64::MIN_POSITIVE);
            assert!(
                (o.mean[t] - m).abs() <= ROUNDING_TOLERANCE * scale,
                "{name} at t = {}: streamed mean {} vs two-pass {m}",
                r.times[t],
                o.mean[t]
            );
            match o.std_error[t] {
                Some(e) => assert!(
                    (e - se).abs() <= ROUNDING_TOLERANCE * scale,
                    "{name} at t = {}: streamed std_error {e} vs two-pass {se}",
                    r.times[t],
                ),
                // Only the tail-checked estimators may refuse an error bar.
                None => assert!(
                    name == "ift_weight" || name == "omega_weighted",
                    "{name} at t = {}: no error bar",
                    r.times[t]
                ),
            }
        }
    }
}

/// (b) Sample i depends on (seed, i) alone: every observable's series of an 8-sample run are
/// bitwise the first 8 series of a 20-sample run with the same seed. Negative control: the 8-sample
/// run with another seed has other energies.
#[test]
fn a_sample_depends_on_seed_and_index_only() {
    let long = run(20, 5);
    let short = run(8, 5);
    let other = run(8, 6);
    for (name, o) in &short.observables {
        let prefix = &long.observables[name].per_sample.as_ref().expect("kept")[..8];
        let own = o.per_sample.as_ref().expect("kept");
        assert!(own.as_slice() == prefix, "{name}: first 8 samples differ");
    }
    // The energy depends on the start (the contraction of linear friction does not).
    let energy = |r: &RunResult| r.observables["energy"].per_sample.clone().expect("kept");
    assert!(
        energy(&other) != energy(&short),
        "seed 6 reproduced the energies of seed 5"
    );
}

/// (c) A run of PER_SAMPLE_LIMIT + 1 samples keeps no per-sample series of any observable.
#[test]
fn large_runs_keep_no_series() {
    let r = run(PER_SAMPLE_LIMIT + 1, 7);
    for (name, o) in &r.observables {
        assert!(o.per_sample.is_none(), "{name} kept its series");
    }
}

/// Leapfrog phase error of the damped oscillator over t = 5 at dt = 1e-3: the energy at
/// a fixed time differs between two step sizes by ~ omega^3 t dt^2 / 24 * H ~ 2e-7 H;
/// 1e-5 of the energy scale is 50x that, and 30x below the change of H over one output
/// interval (gamma p^2 dt_out ~ 5e-3 H), which the negative control below must exceed.
const DT_INDEPENDENCE_TOLERANCE: f64 = 1e-5;

/// Claim: the output grid is k * interval whatever dt is: runs at dt = 1e-3 and at
/// dt = 7e-4 (interval 0.01 is not a multiple of it) record the same times, exactly the
/// grid, and the same energies to integrator accuracy. Negative control: the same
/// comparison against the other run's series shifted by one output time fails.
#[test]
fn output_grid_is_independent_of_dt() {
    let series = |dt: f64| {
        let mut s = oscillator(4, 9);
        s.integrator.dt = dt;
        let r = run_scene(&s, &Observers::NONE).expect("runs");
        let e = r.observables["energy"].per_sample.clone().expect("kept");
        (r.times, e)
    };
    let (ta, ea) = series(1e-3);
    let (tb, eb) = series(7e-4);
    assert_eq!(ta.len(), 501);
    assert_eq!(ta.len(), tb.len());
    for (k, (a, b)) in ta.iter().zip(&tb).enumerate() {
        let grid = k as f64 * 0.01;
        assert!(
            (a - grid).abs() < 1e-12 && (b - grid).abs() < 1e-12,
            "t = {a}, {b} vs {grid}"
        );
    }
    let worst = |shift: usize| {
        ea.iter()
            .zip(&eb)
            .flat_map(|(a, b)| a.iter().zip(&b[shift..]).map(|(x, y)| (x - y).abs()))
            .fold(0.0, f64::max)
    };
    let scale = ea.iter().map(|a| a[0]).fold(0.0, f64::max);
    assert!(
        worst(0) < DT_INDEPENDENCE_TOLERANCE * scale,
        "worst {} vs {}",
        worst(0),
        scale
    );
    assert!(
        worst(1) > DT_INDEPENDENCE_TOLERANCE * scale,
        "control: a one-interval shift must show"
    );
}
