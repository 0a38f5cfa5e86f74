//! Claim: a bad scene is refused with a message naming the field, never a panic or silent
//! garbage; a run that blows up stops with the step, the particle and the cause.
//! Negative control: the unmodified scene is accepted (so each refusal is caused by the
//! one edit the case makes).

use noneq::engine::dispatch::Observers;
use noneq::error::RunError;
use noneq::scene::Scene;
use noneq::scenes::BUILTIN;
use noneq::shards::run_scene;
use rstest::rstest;

const PAPER: &str = include_str!("../scenes/paper-fig1.json");
const OSC: &str = include_str!("../scenes/damped-oscillator.json");
const FIG2: &str = include_str!("../scenes/paper-fig2.json");
const OSC_NONEQ: &str = include_str!("../scenes/damped-oscillator-nonequilibrium.json");
const RAMP: &str = include_str!("../scenes/stiffness-ramp.json");

/// Replace the first occurrence of `from` in `text` (which must occur).
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "fixture lacks {from}");
    text.replacen(from, to, 1)
}

#[test]
fn every_builtin_scene_is_valid() {
    for (name, text) in BUILTIN {
        Scene::from_json(text).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[rstest]
#[case::negative_dt(PAPER, "\"dt\": 0.003", "\"dt\": -0.003", "integrator.dt")]
#[case::zero_dt(PAPER, "\"dt\": 0.003", "\"dt\": 0.0", "integrator.dt")]
#[case::nan(PAPER, "\"dt\": 0.003", "\"dt\": NaN", "dt")]
#[case::infinity(PAPER, "\"zeta\": 0.00045", "\"zeta\": Infinity", "zeta")]
#[case::unknown_field(
    PAPER,
    "\"zeta\": 0.00045",
    "\"zeta\": 0.00045, \"friction\": 0.1",
    "friction"
)]
#[case::missing_field(PAPER, "\"duration\": 5.0,", "", "duration")]
#[case::box_below_two_diameters(
    PAPER,
    "\"volume_fraction\": 0.66",
    "\"box_length\": 1.9",
    "system.granular.box_length"
)]
#[case::dense_phi_box_too_small(PAPER, "\"n\": 18", "\"n\": 2", "system.granular.box_length")]
#[case::both_box_and_phi(
    PAPER,
    "\"volume_fraction\": 0.66",
    "\"volume_fraction\": 0.66, \"box_length\": 3.0",
    "system.granular.volume_fraction"
)]
#[case::negative_zeta(PAPER, "\"zeta\": 0.00045", "\"zeta\": -0.1", "system.granular.zeta")]
#[case::negative_beta(PAPER, "\"beta\": 250.0", "\"beta\": -1.0", "start.beta")]
#[case::zero_interval(PAPER, "\"interval\": 0.03", "\"interval\": 0.0", "output.interval")]
#[case::toy_observable_on_granular(PAPER, "\"omega_eq\",", "\"position\",", "output.observables")]
#[case::toy_start_on_granular(
    PAPER,
    "\"metropolis\": {\n        \"sweeps\": 4000,\n        \"anneal_from_beta\": 10.0\n      }",
    "\"gaussian\": { \"x_std\": 1.0, \"p_std\": 1.0 }",
    "start.preparation"
)]
#[case::granular_start_on_toy(
    OSC,
    "\"canonical\"",
    "{ \"metropolis\": { \"sweeps\": 10, \"anneal_from_beta\": 1.0 } }",
    "start.preparation"
)]
#[case::negative_gamma(
    OSC,
    "\"gamma\": 0.5",
    "\"gamma\": -0.5",
    "system.oscillator.friction.gamma"
)]
#[case::path_integral_with_t0(
    FIG2,
    "\"strain\"]",
    "\"strain\", \"int_omega\"]",
    "output.observables"
)]
#[case::conjugate_with_gaussian_start(
    OSC_NONEQ,
    "\"samples\": 1000",
    "\"analysis\": { \"conjugate\": true }, \"samples\": 1000",
    "analysis.conjugate"
)]
#[case::conjugate_with_ramp_shorter_than_run(
    RAMP,
    "\"samples\": 1000",
    "\"analysis\": { \"conjugate\": true }, \"samples\": 1000",
    "analysis.conjugate"
)]
#[case::per_sample_time_off_grid(
    OSC,
    "\"interval\": 0.01,",
    "\"interval\": 0.01, \"per_sample\": { \"observables\": [\"energy\"], \"times\": [0.015] },",
    "output.per_sample.times"
)]
#[case::per_sample_observable_not_recorded(
    OSC,
    "\"interval\": 0.01,",
    "\"interval\": 0.01, \"per_sample\": { \"observables\": [\"rayleigh\"] },",
    "output.per_sample.observables"
)]
#[case::shared_chain_zero_thinning(
    PAPER,
    "\"anneal_from_beta\": 10.0",
    "\"anneal_from_beta\": 10.0, \"chain\": { \"starts\": 100, \"thinning\": 0 }",
    "start.preparation.metropolis.chain.thinning"
)]
#[case::shared_chain_zero_starts(
    PAPER,
    "\"anneal_from_beta\": 10.0",
    "\"anneal_from_beta\": 10.0, \"chain\": { \"starts\": 0, \"thinning\": 100 }",
    "start.preparation.metropolis.chain.starts"
)]
#[case::zero_duration(OSC, "\"duration\": 5.0", "\"duration\": 0.0", "duration")]
#[case::zero_samples(OSC, "\"samples\": 1000", "\"samples\": 0", "samples")]
fn bad_scene_is_refused_naming_the_field(
    #[case] base: &str,
    #[case] from: &str,
    #[case] to: &str,
    #[case] field: &str,
) {
    assert!(
        Scene::from_json(base).is_ok(),
        "control: the unedited scene must be valid"
    );
    let err =
        Scene::from_json(&edit(base, from, to)).expect_err("the edited scene must be refused");
    assert_eq!(err.field, field, "message: {err}");
    assert!(err.to_string().contains(field));
}

/// A run that blows up stops with the step, the particle and the cause. Two ways to blow
/// up: the damped oscillator's leapfrog is unstable for dt > 2/omega (here dt = 3, omega = 1),
/// so the amplitude grows geometrically to overflow; a dashpot with dt zeta / m >> 1 makes
/// the implicit kick's fixed-point iteration diverge. (Granular spheres with a sane dashpot
/// do not overflow at large dt: the linear spring force is bounded by k d.)
#[rstest]
#[case::unstable_leapfrog(OSC, &[("\"dt\": 0.001", "\"dt\": 3.0"), ("\"interval\": 0.01", "\"interval\": 3.0"), ("\"duration\": 5.0", "\"duration\": 30000.0")], "non-finite")]
#[case::divergent_dashpot(PAPER, &[("\"zeta\": 0.00045", "\"zeta\": 1000.0")], "did not converge")]
fn blow_up_names_step_particle_and_cause(
    #[case] base: &str,
    #[case] edits: &[(&str, &str)],
    #[case] cause: &str,
) {
    let text = edits
        .iter()
        .fold(base.to_string(), |t, (from, to)| edit(&t, from, to));
    let mut scene = Scene::from_json(&text).expect("valid scene");
    scene.samples = 1;
    match run_scene(&scene, &Observers::NONE) {
        Err(RunError::Sim { sample, error }) => {
            let msg = error.to_string();
            assert_eq!(sample, 0);
            assert!(
                msg.contains("step") && msg.contains("particle") && msg.contains(cause),
                "{msg}"
            );
            let noneq::error::SimError::BlowUp { step, .. } = error;
            assert!(step > 0, "{msg}");
        }
        Err(other) => panic!("expected a blow-up, got {other}"),
        Ok(r) => panic!(
            "expected a blow-up, the run finished ({} steps)",
            r.steps_per_sample
        ),
    }
}
