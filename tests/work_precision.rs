//! Claim: `noneq work-precision` measures the discretisation error of the estimates
//! <Omega(t)>, S(t) = <int_0^t Omega> and Delta F(t) = -ln <e^{-int_0^t Omega}> (plain
//! exponential average) against a converged reference, with common random numbers: on a
//! smooth toy (the damped oscillator scene, m = k = 1, gamma = 0.5) the measured order
//! between consecutive steps is the integrator's, 2 for the leapfrog and 4 for RK4.
//!
//! Measurement: `noneq work-precision damped-oscillator --dt 0.01,0.005,0.0025 --samples 50`
//! (reference: RK4 at dt = 0.000625, whose error, ~ 1e-15, is below every measured one). With
//! common random numbers, the mean paired difference is the sample mean of the per-sample
//! errors C_i dt^p (1 + c_i dt + ...). Its ratio between dt and dt/2 is 2^p to leading order
//! whatever the sample: no sampling noise enters the order, only the next term of the
//! expansion.
//!
//! Tolerance: as in tests/oscillator_convergence.rs, the measured order is p + O(c dt /
//! (2 ln 2)). Measured: leapfrog 2.00 at every halving, RK4 3.97-4.19 (printed with
//! --nocapture). The largest deviation, 0.19 for RK4's Delta F at the finest pair, appeared
//! when Delta F was compared only at the times where both sets of weights have a finite
//! variance (Hill tail index > 2): the worst time is then t = 2.01, where the per-sample RK4
//! errors of the weights have both signs, so their mean (5.9e-13 ± 1.2e-13) is a fraction of
//! the typical per-sample error and the next term of the expansion weighs more. It was 0.07
//! (RK4's S(t), the largest error moving to another output time) before. ORDER_BAND = 0.25
//! covers 0.19 with room and still excludes the neighbouring integer orders by 0.75.
//!
//! Negative control: the same RK4 runs against an unconverged reference (the leapfrog at
//! dt = 0.0025, error ~ 4e-7) do not converge. The error tends to the reference's own error
//! and the measured order is ~ 0 (< WRONG_ORDER_MAX).
//!
//! Claim: on the paper's granular system (paper-fig1: N = 18, phi = 0.66, kT = 0.004,
//! gdot1 = 0.2) the leapfrog is second order too: the measured order of the errors of
//! <Omega(t)> and <sigma_xy(t)> is 2 within a band derived from their paired errors.
//!
//! Measurement: `noneq work-precision SCENE --dt 0.005,0.0025,0.00125 --integrators leapfrog
//! --samples 128` (reference: RK4 at dt = 0.0003125), SCENE = paper-fig1 cut to duration
//! 0.6 (written by the test). The largest error sits at the first response peak, t =
//! 0.2-0.35; later the chaotic contact dynamics amplifies the paired differences into
//! noise (over the full t = 5 the worst error at dt = 0.02 is 2.4e-4 ± 1.4e-4 at t = 5), so
//! the shorter run loses nothing and keeps every error 8-13 se above its noise. At dt =
//! 0.01 the leapfrog is not yet asymptotic (order 1.17 from 0.02, 2.02 from 0.01 on), so the
//! steps start at 0.005.
//!
//! Band: with e1, e2 the errors at dt and dt/2 and se1, se2 their paired errors, the order
//! p = ln(e1/e2)/ln 2 has the delta-method error sqrt((se1/e1)^2 + (se2/e2)^2) / ln 2 if
//! the two errors are independent. They come from the same samples and are positively
//! correlated, so this overstates the error (the measured orders scatter by 0.03, the
//! bands are 0.56-0.75): the band is conservative. Four checks (two quantities, two
//! halvings) at a family false-alarm rate alpha = 1e-3, Bonferroni: 2.5e-4 each, two-sided,
//! z = Z_ORDER = 3.66. The test first asserts that every band is below 1, so that orders 1
//! and 3 lie outside it: an order off by more than the band (at most 0.75 here) is detected.
//! Measured: orders 2.03, 1.98 (<Omega>), 2.02, 1.99 (<sigma_xy>), relative paired errors
//! 0.08-0.12.
//!
//! Negative control: the same steps against an unconverged reference, the leapfrog at
//! dt = 0.01. The error becomes |e(dt) - e(0.01)|, which grows as dt falls, and the measured
//! orders are about -0.3 and -0.1: outside the band, the gate fails. Planted once, not
//! committed: a first-order leapfrog (a full kick with the old force, no closing half kick)
//! measures 1.00 at every halving with bands of 0.80 and fails; the toy test fails too.
//!
//! RK4's order on this system is not gated: on t <= 0.6 its errors at dt = 0.02-0.005 (64
//! samples: 1.5e-6 ± 2.2e-6 to 4.2e-7 ± 2.4e-7) are within 1-2 se of the paired noise, so
//! its measured order (0.7-1.1) has no band below 4 at test cost; VERIFICATION.md reports it.
//!
//! Claim: the estimator table and the timing columns report what they say. For a scene that
//! records the TTCF estimates (paper-fig5-t0: `stress_xy`, `stress_xy_ttcf`,
//! `stress_xy_ttcf_le`), each estimator's statistical error is the engine's standard error
//! of `noneq run` on the same scene, samples and seed (the largest over the output times and
//! the one at the end; the reference at the scene's own integrator and step is that run,
//! bitwise), the variance-time product is se^2 x run s, every row carries the TTCF
//! discretisation errors, and dynamics s = run s - start s with 0 < start s < run s (the
//! starts are timed inside the run, by the engine's per-start clock `Observers::start_done`,
//! so they are a part of it). Deterministic: the two runs share engine, seed and samples, so the
//! errors agree to SAME_RUN (the JSON round-trips doubles exactly; 1e-12 relative only
//! guards the arithmetic of se^2 x s). Planted once, not committed: the TTCF's statistical
//! error read from the `stress_xy` column fails (1.57e-2 expected, 1.30e-3 reported at 16
//! samples).

use rstest::rstest;
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

/// Accepted |measured order - nominal order| (derivation in the file doc).
const ORDER_BAND: f64 = 0.25;
/// An unconverged comparison has an order near 0.
const WRONG_ORDER_MAX: f64 = 0.5;

/// Relative agreement of two reports of the same deterministic run (file doc).
const SAME_RUN: f64 = 1e-12;
/// Steps of the estimator test: fine enough that their dynamics time (0.1-0.2 s) is above
/// the timing noise of the starts, so the figure has its points.
const ESTIMATOR_STEPS: &str = "0.001,0.0005";
/// Per-check false-alarm quantile of the granular order gate (derivation in the file doc).
const Z_ORDER: f64 = 3.66;
/// The duration of the granular runs (file doc: the largest error is at t = 0.2-0.35).
const GRANULAR_DURATION: f64 = 0.6;
/// The granular steps: asymptotic from 0.005 on (file doc).
const GRANULAR_STEPS: &str = "0.005,0.0025,0.00125";
/// Samples of the granular runs: relative paired errors 0.08-0.12, bands below 1.
const GRANULAR_SAMPLES: &str = "128";

/// Run `noneq work-precision SCENE --dt DT --samples SAMPLES EXTRA` into a fresh folder
/// and read its JSON.
fn work_precision(tag: &str, scene: &str, dt: &str, samples: &str, extra: &[&str]) -> Value {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("work-precision-{tag}"));
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(env!("CARGO_BIN_EXE_noneq"))
        .args([
            "work-precision",
            scene,
            "--dt",
            dt,
            "--samples",
            samples,
            "--out",
        ])
        .arg(&out)
        .args(extra)
        .output()
        .expect("runs");
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    for f in [
        "work_precision.md",
        "work_precision.svg",
        "work_precision.png",
    ] {
        assert!(out.join(f).is_file(), "{f} not written");
    }
    let text = std::fs::read_to_string(out.join("work_precision.json")).expect("written");
    serde_json::from_str(&text).expect("JSON")
}

/// The damped oscillator at the toy's steps and samples.
fn toy(tag: &str, extra: &[&str]) -> Value {
    work_precision(tag, "damped-oscillator", "0.01,0.005,0.0025", "50", extra)
}

/// The measured orders of `integrator` for each quantity, over its halvings.
fn orders(v: &Value, integrator: &str) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    for o in v["orders"].as_array().expect("orders") {
        if o["integrator"] != integrator {
            continue;
        }
        for q in ["mean_omega", "entropy", "free_energy"] {
            out.push((q.to_string(), o[q].as_f64().expect("an order")));
        }
    }
    out
}

/// The measured orders of `noneq work-precision` on the damped oscillator are the integrators'
/// (leapfrog 2, RK4 4); against an unconverged reference they are 0.
#[test]
fn measured_orders_are_the_integrators_on_a_smooth_toy() {
    let v = toy("converged", &[]);
    for (integrator, nominal) in [("leapfrog", 2.0), ("rk4", 4.0)] {
        let o = orders(&v, integrator);
        eprintln!("{integrator}: {o:.3?}");
        assert_eq!(o.len(), 6);
        for (q, p) in &o {
            assert!(
                (p - nominal).abs() < ORDER_BAND,
                "{integrator} {q}: order {p}, nominal {nominal}"
            );
        }
    }
    // Negative control: an unconverged reference.
    let w = toy(
        "unconverged",
        &["--integrators", "rk4", "--reference", "leapfrog:0.0025"],
    );
    let o = orders(&w, "rk4");
    eprintln!("rk4 against the leapfrog at dt = 0.0025: {o:.3?}");
    for (q, p) in &o {
        assert!(
            p.abs() < WRONG_ORDER_MAX,
            "{q}: order {p} against an unconverged reference"
        );
    }
}

/// paper-fig1 cut to [`GRANULAR_DURATION`], written to a file of its own for `tag` (the
/// cases run in parallel); its path.
fn short_paper_scene(tag: &str) -> String {
    let mut scene: Value =
        serde_json::from_str(include_str!("../scenes/paper-fig1.json")).expect("scene JSON");
    scene["duration"] = GRANULAR_DURATION.into();
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{tag}-paper-fig1.json"));
    std::fs::write(&path, scene.to_string()).expect("written");
    path.to_str().expect("a UTF-8 path").to_string()
}

/// Per quantity and halving of the leapfrog: (quantity, measured order, band), the band
/// Z_ORDER sqrt((se1/e1)^2 + (se2/e2)^2) / ln(dt1/dt2) of the file doc.
fn granular_orders(v: &Value) -> Vec<(String, f64, f64)> {
    let rows = v["rows"].as_array().expect("rows");
    let mut out = Vec::new();
    for w in rows.windows(2) {
        let ratio = w[0]["dt"].as_f64().expect("dt") / w[1]["dt"].as_f64().expect("dt");
        for q in ["mean_omega", "stress_xy"] {
            let rel = |r: &Value| {
                r[q]["std_error"].as_f64().expect("se") / r[q]["error"].as_f64().expect("error")
            };
            let e = |r: &Value| r[q]["error"].as_f64().expect("error");
            let order = (e(&w[0]) / e(&w[1])).ln() / ratio.ln();
            let band = Z_ORDER * rel(&w[0]).hypot(rel(&w[1])) / ratio.ln();
            out.push((
                format!("{q} at dt = {} -> {}", w[0]["dt"], w[1]["dt"]),
                order,
                band,
            ));
        }
    }
    out
}

/// On the paper's granular system the leapfrog's measured order is 2 within the band
/// derived from the paired errors; against an unconverged reference it is not.
#[rstest]
#[case::converged_reference(&[], true)]
#[case::unconverged_reference(&["--reference", "leapfrog:0.01"], false)]
fn leapfrog_is_second_order_on_the_papers_system(
    #[case] extra: &[&str],
    #[case] second_order: bool,
) {
    let tag = if second_order {
        "granular"
    } else {
        "granular-unconverged"
    };
    let mut args = vec!["--integrators", "leapfrog"];
    args.extend_from_slice(extra);
    let v = work_precision(
        tag,
        &short_paper_scene(tag),
        GRANULAR_STEPS,
        GRANULAR_SAMPLES,
        &args,
    );
    let orders = granular_orders(&v);
    eprintln!("leapfrog on paper-fig1 (quantity, order, band): {orders:.3?}");
    assert_eq!(orders.len(), 4);
    let within = |(_, p, band): &(String, f64, f64)| (p - 2.0).abs() < *band;
    if second_order {
        for o in &orders {
            assert!(
                o.2 < 1.0,
                "{}: band {} does not exclude orders 1 and 3",
                o.0,
                o.2
            );
            assert!(within(o), "{}: order {}, 2 +- {}", o.0, o.1, o.2);
        }
    } else {
        assert!(
            !orders.iter().all(within),
            "an unconverged reference passes the gate: {orders:?}"
        );
    }
}

/// Each estimator's statistical error is the engine's (`noneq run`), the TTCF rows are
/// there, and the run time splits into the starts and the dynamics.
#[test]
fn the_estimator_table_and_the_timing_are_the_engines() {
    let v = work_precision(
        "estimators",
        "paper-fig5-t0",
        ESTIMATOR_STEPS,
        "16",
        &["--integrators", "leapfrog", "--reference", "leapfrog:0.003"],
    );
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("work-precision-estimators-run");
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(env!("CARGO_BIN_EXE_noneq"))
        .args([
            "run",
            "paper-fig5-t0",
            "--samples",
            "16",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(status.status.success());
    let run: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).expect("written"))
            .expect("JSON");
    let close = |a: f64, b: f64| (a - b).abs() <= SAME_RUN * b.abs();
    let reference = &v["reference"];
    let statistical = reference["statistical"].as_array().expect("statistical");
    let names: Vec<&str> = statistical
        .iter()
        .map(|s| s["observable"].as_str().expect("a name"))
        .collect();
    assert_eq!(names, ["stress_xy", "stress_xy_ttcf", "stress_xy_ttcf_le"]);
    for s in statistical {
        let name = s["observable"].as_str().expect("a name");
        let se: Vec<f64> = run["observables"][name]["std_error"]
            .as_array()
            .expect("std_error")
            .iter()
            .map(|x| x.as_f64().expect("an error bar"))
            .collect();
        let largest = se.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (got, end) = (
            s["std_error"].as_f64().expect("se"),
            s["std_error_end"].as_f64().expect("se"),
        );
        eprintln!("{name}: se {got:.3e} (noneq run: {largest:.3e}), at the end {end:.3e}");
        assert!(close(got, largest), "{name}: se {got}, noneq run {largest}");
        assert!(close(end, se[se.len() - 1]), "{name}: se at the end {end}");
        let product = got.powi(2) * reference["cpu_seconds"].as_f64().expect("run s");
        assert!(close(
            s["variance_time"].as_f64().expect("product"),
            product
        ));
    }
    for r in v["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .chain([reference])
    {
        let (run_s, start_s, dynamics_s) = (
            r["cpu_seconds"].as_f64().expect("run s"),
            r["start_seconds"].as_f64().expect("start s"),
            r["dynamics_seconds"].as_f64().expect("dynamics s"),
        );
        assert!(
            start_s > 0.0 && start_s < run_s,
            "start s {start_s} of {run_s}"
        );
        assert!(close(dynamics_s, run_s - start_s));
    }
    let row = &v["rows"][0];
    for q in ["stress_xy", "stress_xy_ttcf", "stress_xy_ttcf_le"] {
        assert!(row[q]["error"].as_f64().is_some(), "{q}: no error");
    }
}
