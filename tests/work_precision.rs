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

use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

/// Accepted |measured order - nominal order| (derivation in the file doc).
const ORDER_BAND: f64 = 0.25;
/// An unconverged comparison has an order near 0.
const WRONG_ORDER_MAX: f64 = 0.5;

/// Run the command into a fresh folder and read its JSON.
fn work_precision(tag: &str, extra: &[&str]) -> Value {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("work-precision-{tag}"));
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(env!("CARGO_BIN_EXE_noneq"))
        .args([
            "work-precision",
            "damped-oscillator",
            "--dt",
            "0.01,0.005,0.0025",
            "--samples",
            "50",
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
    let v = work_precision("converged", &[]);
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
    let w = work_precision(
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
