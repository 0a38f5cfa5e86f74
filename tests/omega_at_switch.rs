//! Claim: a scene whose only information observables are TTCF estimates (Eq. (28)) needs
//! Omega at the switch alone, and the engine evaluates it there only
//! (`identities::information::AtSwitch`): for the t0 = 5 prepared start of paper Fig. 5,
//! where each evaluation of I is a backward flow over t0 (docs/physics.md 3.7), the TTCF
//! series is bitwise the one of the same samples recorded with the path integrals (which
//! evaluate Omega at every output time), the run judges no identities, and it is faster.
//!
//! Negative control (planted by hand): the recorder never evaluating Omega at the switch
//! makes the TTCF value NaN and the run stops naming `stress_xy_ttcf`.

use noneq::engine::dispatch::Observers;
use noneq::observables::Observable;
use noneq::plan::Plan;
use noneq::shards::run_scene;

/// The TTCF series of a TTCF-only scene is bitwise that of the tracked run of the same
/// samples, without identity rows, and the tracked run is slower (wall-clock ratio printed).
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

    for name in ["stress_xy", "stress_xy_ttcf"] {
        assert_eq!(
            only.observables[name], full.observables[name],
            "{name}: the same samples give the same series"
        );
    }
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
