//! Claim: a scene whose only information observables are TTCF estimates (Eq. (28)) needs
//! Omega at the switch alone, and the engine evaluates it there only
//! (`identities::information::AtSwitch`): for the t0 = 5 prepared start of paper Fig. 5,
//! where each evaluation of I is a backward flow over t0 (docs/physics.md 3.7), the run
//! judges no identities and is faster, and its series are those of the same samples
//! recorded with the path integrals (which evaluate Omega at every output time): the direct
//! series bitwise (the same paths), the TTCF series within TTCF_CARRIED_TOL, since the
//! TTCF-only run takes Omega(0) from the gradient carried along the preparation
//! (`granular::adjoint`, docs/physics.md 3.7(g)) and the tracked run from the backward run
//! at the switch (tests/adjoint.rs: the two agree to 1e-11 relative per sample at t0 = 5).
//!
//! Negative control (planted by hand): the recorder never evaluating Omega at the switch
//! makes the TTCF value NaN and the run stops naming `stress_xy_ttcf`.

use noneq::engine::dispatch::Observers;
use noneq::observables::Observable;
use noneq::plan::Plan;
use noneq::shards::run_scene;

/// Relative agreement of the TTCF series of the two runs: each sample's Omega(0) agrees to
/// tests/adjoint.rs's CARRIED_TOL = 1e-8 (measured 1.0e-11), and the TTCF mean is a sum of
/// Omega(0) sigma(s) over samples and times, so the same relative bound holds for it.
const TTCF_CARRIED_TOL: f64 = 1e-8;

/// The TTCF series of a TTCF-only scene is that of the tracked run of the same samples
/// (within TTCF_CARRIED_TOL; the direct series bitwise), without identity rows, and the
/// tracked run is slower (wall-clock ratio printed).
#[test]
fn a_ttcf_only_scene_evaluates_omega_at_the_switch_only() {
    let mut scene = noneq::scenes::load("paper-fig5-t5").expect("built-in");
    scene.samples = 8;
    scene.duration = 0.3;
    let plan = Plan::from_scene(&scene).expect("valid");
    assert!(plan.omega_at_switch && !plan.tracks_information);
    let clock = std::time::Instant::now();
    let only = run_scene(&scene, &Observers::NONE).expect("runs");
    let fast = clock.elapsed().as_secs_f64();

    let mut tracked = scene.clone();
    tracked.output.observables.push(Observable::IntOmega);
    let plan = Plan::from_scene(&tracked).expect("valid");
    assert!(plan.tracks_information && !plan.omega_at_switch);
    let clock = std::time::Instant::now();
    let full = run_scene(&tracked, &Observers::NONE).expect("runs");
    let slow = clock.elapsed().as_secs_f64();

    assert_eq!(
        only.observables["stress_xy"], full.observables["stress_xy"],
        "stress_xy: the same samples give the same series"
    );
    let (a, b) = (
        &only.observables["stress_xy_ttcf"],
        &full.observables["stress_xy_ttcf"],
    );
    let scale = b.mean.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let worst = a
        .mean
        .iter()
        .zip(&b.mean)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    println!("TTCF series, carried gradient against backward runs: max |difference| {worst:.2e} (scale {scale:.2e})");
    assert!(worst <= TTCF_CARRIED_TOL * scale, "{worst:e}");
    assert_ne!(
        a.mean, b.mean,
        "the two runs take Omega(0) by different routes"
    );
    assert!(
        only.identities.is_empty(),
        "no path integrals, no identities"
    );
    assert!(!full.identities.is_empty(), "the tracked run judges them");
    println!(
        "TTCF only {fast:.3} s, with the path integrals {slow:.3} s: ratio {:.1}",
        slow / fast
    );
}
