//! Claim: the command line, the scene runner and the identities API are one engine: the
//! same path loop, reducer, start preparation and formulas, so
//! (a) a scene run through the binary and through the library gives the same results.json,
//!     byte for byte;
//! (b) the scene runner's per-sample int Omega equals the identities API's `run_ensemble` on
//!     the same starts, to round-off (the two cut the same time lattice differently:
//!     k * interval / steps against k * dt);
//! (c) the scene runner's verdicts see Lambda: at zeta = 0.05 without shear (Z_t = Z_0, so
//!     Delta F = 0 exactly) the `ift.exact` gate passes, and the same samples with int Lambda
//!     dropped (int Omega + int Lambda = beta Delta H) fail it: a planted "Lambda dropped"
//!     anywhere in the runner's Omega is caught here;
//! (d) the `strain` observable is the accumulated strain gdot0 t0 + gdot1 t of the whole
//!     schedule, not gdot1 t (negative control: the latter differs by gdot0 t0 = 0.1);
//! (e) per-sample output streams every sample in sample order, whatever the thread count,
//!     with the values the runner accumulated.

mod common;

use approx::assert_relative_eq;
use noneq::engine::dispatch::Observers;
use noneq::identities::{run_ensemble, BetaH};
use noneq::integrators::Leapfrog;
use noneq::scene::Scene;
use noneq::shards::run_scene;
use noneq::stats::exp_average::ExpAverage;
use noneq::stats::gate::Gate;
use noneq::stats::tolerances::DEFAULT_ALPHA;
use noneq::toy::DampedOscillator;
use std::process::Command;

/// Relative round-off tolerance between two cuts of one time lattice: the step sizes differ
/// by a few ulps (len/steps against dt), which perturbs each of ~5000 steps by ~1e-16
/// relative; the errors add at most linearly: 5000 * 4 eps ~ 4.4e-12. Taken as 1e-10.
const LATTICE_ROUNDING: f64 = 1e-10;

fn scene(name: &str) -> Scene {
    noneq::scenes::load(name).expect("built-in scene")
}

/// Index of the observable `name` among the scene's recorded observables.
fn column_of(s: &Scene, name: &str) -> usize {
    s.output
        .observables
        .iter()
        .position(|o| o.name() == name)
        .unwrap_or_else(|| panic!("{name} is recorded"))
}

fn json<T: serde::Serialize>(r: &T) -> String {
    serde_json::to_string_pretty(r).expect("serializes")
}

/// (a) A scene run through the binary (`noneq run stiffness-ramp --samples 40 --seed 9`) and
/// through the library gives the same results.json, byte for byte. Negative control: another seed
/// changes the library's results.
#[test]
fn the_binary_and_the_library_write_the_same_results() {
    let dir = std::env::temp_dir().join(format!("noneq-one-engine-{}", std::process::id()));
    let status = Command::new(env!("CARGO_BIN_EXE_noneq"))
        .args([
            "run",
            "stiffness-ramp",
            "--samples",
            "40",
            "--seed",
            "9",
            "--quiet",
            "--out",
        ])
        .arg(&dir)
        .status()
        .expect("runs");
    assert!(status.success());
    let cli = std::fs::read_to_string(dir.join("results.json")).expect("results.json");
    let mut s = scene("stiffness-ramp");
    s.samples = 40;
    s.seed = 9;
    let lib = json(&run_scene(&s, &Observers::NONE).expect("runs"));
    assert!(cli == lib, "CLI and library results differ");
    let mut other = s.clone();
    other.seed = 10;
    let control = json(&run_scene(&other, &Observers::NONE).expect("runs"));
    assert!(
        control != lib,
        "control: another seed must change the results"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// (b) The scene runner's per-sample int Omega of the damped oscillator equals the identities API's
/// `run_ensemble` on the same starts at every output time, to round-off (LATTICE_ROUNDING = 1e-10,
/// relative and absolute).
#[test]
fn the_scene_runner_and_the_identities_api_agree_sample_by_sample() {
    // damped-oscillator: m = k = 1, gamma = 0.5, canonical at beta = 1, dt = 0.001,
    // interval 0.01, duration 5.
    let mut s = scene("damped-oscillator");
    s.samples = 16;
    let r = run_scene(&s, &Observers::NONE).expect("runs");
    let runner = r.observables["int_omega"]
        .per_sample
        .as_ref()
        .expect("kept");
    let model = DampedOscillator::damped(1.0, 1.0, 0.5);
    let start = noneq::ensemble::toy::GaussianStart::canonical(1.0, 1.0, 1.0);
    let record: Vec<usize> = (0..r.times.len()).map(|k| 10 * k).collect();
    let api = run_ensemble(
        &model,
        &BetaH(1.0),
        Leapfrog::new,
        |rng| start.sample(rng),
        s.seed,
        16,
        0.001,
        &record,
        &[],
    )
    .expect("runs");
    for (i, series) in runner.iter().enumerate() {
        for (k, &x) in series.iter().enumerate() {
            assert_relative_eq!(
                x,
                api.integral[k][i],
                epsilon = LATTICE_ROUNDING,
                max_relative = LATTICE_ROUNDING
            );
        }
    }
}

/// Samples of the Lambda gate: int Lambda at zeta = 0.05 is -0.43 at t = 0.1 (n_c ~ 43
/// contacts); at 200 samples the error of Delta F(0.1) is 0.009 (measured), so the dropped
/// Lambda is 46 standard errors off (detectable violation at alpha = 1e-3, power 0.9: 0.04).
const LAMBDA_GATE_SAMPLES: u64 = 200;

/// (c) The scene runner's verdicts see Lambda: for the spheres at zeta = 0.05 without shear at t =
/// 0.1 (Delta F = 0 exactly) `ift.exact` passes, `omega.exact` never fails and <Omega(0)> = 0
/// passes a t-gate at DEFAULT_ALPHA. Negative control: the same samples with int Lambda (resp.
/// Lambda(0)) dropped fail the Delta F = 0 gate (resp. the <Omega(0)> = 0 gate).
#[test]
fn the_runners_verdicts_see_lambda() {
    let mut s = scene("dissipative-spheres");
    s.samples = LAMBDA_GATE_SAMPLES;
    s.duration = 0.1;
    let (r, samples) = common::scene_series(&s);
    let row = r.identities.last().expect("judged at the last time");
    let exact = row.verdict("ift.exact").expect("ift.exact judged");
    println!("t = {}: Delta F = {:?}; {exact:?}", row.t, row.delta_f);
    assert_eq!(exact.verdict, "pass");
    let k_int = column_of(&s, "int_omega");
    let k_lambda = column_of(&s, "int_contraction");
    let last = r.times.len() - 1;
    let dropped: Vec<f64> = samples
        .iter()
        .map(|(_, x)| x.values[k_int][last] + x.values[k_lambda][last])
        .collect();
    let control = Gate::new("control: Lambda dropped, Delta F = 0", DEFAULT_ALPHA).check_equal(
        &ExpAverage::from_samples(&dropped).free_energy_estimate(),
        0.0,
    );
    println!("{control}");
    control.assert_fail();
    // The pointwise Omega: omega(t) = -d/dt Z_t/Z_0 = 0 is judged by the runner, and from a
    // canonical start <Omega(0)> = -2 beta <R> - <Lambda> = 0 exactly (each contact's
    // <(g . n)^2> = 2/(beta m)); without Lambda it would be 2 zeta <n_c>/m ~ 4.4 off.
    for v in r.identities.iter().flat_map(|row| &row.verdicts) {
        if v.id == "omega.exact" {
            assert_ne!(v.verdict, "fail", "{v:?}");
        }
    }
    let column = |name: &str| {
        let k = column_of(&s, name);
        samples
            .iter()
            .map(|(_, x)| x.values[k][0])
            .collect::<Vec<f64>>()
    };
    let (omega0, lambda0) = (column("omega"), column("contraction"));
    let gate = Gate::new("<Omega(0)> = 0", DEFAULT_ALPHA);
    let pass = gate.check_mean_t(&omega0, 0.0);
    println!("{pass}");
    pass.assert_pass();
    let dropped0: Vec<f64> = omega0.iter().zip(&lambda0).map(|(o, l)| o + l).collect();
    let control0 = gate.check_mean_t(&dropped0, 0.0);
    println!("control: {control0}");
    control0.assert_fail();
}

/// (d) The `strain` observable of paper-fig2 is the accumulated strain of the whole schedule, gdot0
/// (t + t0) before 0 and gdot0 t0 + gdot1 t after, to 1e-12. Negative control: gdot1 t alone misses
/// it by gdot0 t0 = 0.1 at every t >= 0.
#[test]
fn the_strain_observable_is_the_accumulated_strain() {
    // paper-fig2: gdot0 = 0.1 for t0 = 1, then gdot1 = 0.2.
    let mut s = scene("paper-fig2");
    s.samples = 1;
    s.duration = 0.3;
    s.output.observables = vec![noneq::observables::Observable::Strain];
    let r = run_scene(&s, &Observers::NONE).expect("runs");
    let strain = &r.observables["strain"].mean;
    let mut wrong_everywhere = true;
    for (t, v) in r.times.iter().zip(strain) {
        let accumulated = if *t < 0.0 {
            0.1 * (t + 1.0)
        } else {
            0.1 + 0.2 * t
        };
        assert_relative_eq!(*v, accumulated, epsilon = 1e-12);
        if *t >= 0.0 {
            wrong_everywhere &= (*v - 0.2 * t).abs() > 0.09;
        }
    }
    assert!(
        wrong_everywhere,
        "control: gdot1 t alone must miss by gdot0 t0 = 0.1"
    );
}

/// (e) The per-sample observer receives every sample index of a 20-sample run exactly once, each
/// with the values the run accumulated: its energy series is the run's kept per-sample series.
#[test]
fn per_sample_output_is_in_sample_order_with_the_runs_values() {
    let mut s = scene("damped-oscillator");
    s.samples = 20;
    let (r, samples) = common::scene_series(&s);
    let indices: Vec<u64> = samples.iter().map(|(i, _)| *i).collect();
    assert_eq!(indices, (0..20).collect::<Vec<u64>>());
    let kept = r.observables["energy"].per_sample.as_ref().expect("kept");
    let k = column_of(&s, "energy");
    for ((_, x), series) in samples.iter().zip(kept) {
        assert_eq!(&x.values[k], series);
    }
}
