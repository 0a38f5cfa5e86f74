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
const FIG5_T0: &str = include_str!("../scenes/paper-fig5-t0.json");
const OSC_NONEQ: &str = include_str!("../scenes/damped-oscillator-nonequilibrium.json");
const RAMP: &str = include_str!("../scenes/stiffness-ramp.json");
const RESCALING: &str = include_str!("../scenes/paper-velocity-rescaling.json");
const GRANULAR_RAMP: &str = include_str!("../scenes/granular-stiffness-ramp.json");

/// Replace the first occurrence of `from` in `text` (which must occur).
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "fixture lacks {from}");
    text.replacen(from, to, 1)
}

/// Every built-in scene parses and plans without error (the control of the refusals below).
#[test]
fn every_builtin_scene_is_valid() {
    for (name, text) in BUILTIN {
        Scene::from_json(text).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

/// Each bad edit of a built-in scene is refused with an error that names the edited field in
/// its scene-file spelling, never a panic.
#[rstest]
#[case::negative_dt(PAPER, "\"dt\": 0.003", "\"dt\": -0.003", "integrator.dt")]
#[case::zero_dt(PAPER, "\"dt\": 0.003", "\"dt\": 0.0", "integrator.dt")]
#[case::nan(PAPER, "\"dt\": 0.003", "\"dt\": NaN", "integrator.dt")]
#[case::infinity(
    PAPER,
    "\"zeta\": 0.00045",
    "\"zeta\": Infinity",
    "system.granular.zeta"
)]
#[case::unknown_field(
    PAPER,
    "\"zeta\": 0.00045",
    "\"zeta\": 0.00045, \"friction\": 0.1",
    "system.granular.friction"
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
#[case::path_integral_with_t0_and_rk4(
    FIG2,
    "\"kind\": \"leapfrog\"",
    "\"kind\": \"rk4\"",
    "integrator.kind"
)]
#[case::exact_lees_edwards_response_with_t0(
    FIG2,
    "\"omega_weighted\"]",
    "\"omega_weighted\", \"stress_xy_ttcf_le\"]",
    "output.observables"
)]
#[case::path_integral_with_t0_beyond_the_backward_limit(
    FIG2,
    "\"t0\": 1.0",
    "\"t0\": 50.0",
    "system.granular.shear.t0"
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
#[case::shared_chain_negative_seed(
    PAPER,
    "\"anneal_from_beta\": 10.0",
    "\"anneal_from_beta\": 10.0, \"chain\": { \"starts\": 32, \"thinning\": 100, \"seed\": -1 }",
    "start.preparation.metropolis.chain.seed"
)]
#[case::zero_duration(OSC, "\"duration\": 5.0", "\"duration\": 0.0", "duration")]
#[case::zero_samples(OSC, "\"samples\": 1000", "\"samples\": 0", "samples")]
// The sizes and costs of issue 11 that used to panic, abort on allocation or hang
// (noneq::limits names each limit with its reasoning).
#[case::n_past_usize_capacity(
    PAPER,
    "\"n\": 18",
    "\"n\": 10000000000000000000",
    "system.granular.n"
)]
#[case::n_1e12(PAPER, "\"n\": 18", "\"n\": 1000000000000", "system.granular.n")]
#[case::n_200000(PAPER, "\"n\": 18", "\"n\": 200000", "system.granular.n")]
#[case::n_as_text(PAPER, "\"n\": 18", "\"n\": \"18\"", "system.granular.n")]
#[case::zero_information_stride(
    FIG2,
    "\"information_stride\": 3",
    "\"information_stride\": 0",
    "integrator.information_stride"
)]
#[case::negative_information_stride(
    FIG2,
    "\"information_stride\": 3",
    "\"information_stride\": -3",
    "integrator.information_stride"
)]
#[case::unstable_information_stride(
    FIG2,
    "\"information_stride\": 3",
    "\"information_stride\": 1000",
    "integrator.information_stride"
)]
#[case::negative_strain_response_tilt(
    FIG5_T0,
    "\"interval\": 0.01,",
    "\"interval\": 0.01, \"strain_response_tilt\": -1e-3,",
    "output.strain_response_tilt"
)]
#[case::zero_strain_response_tilt(
    FIG5_T0,
    "\"interval\": 0.01,",
    "\"interval\": 0.01, \"strain_response_tilt\": 0.0,",
    "output.strain_response_tilt"
)]
#[case::strain_response_tilt_past_the_linear_range(
    FIG5_T0,
    "\"interval\": 0.01,",
    "\"interval\": 0.01, \"strain_response_tilt\": 0.05,",
    "output.strain_response_tilt"
)]
#[case::strain_response_tilt_as_text(
    FIG5_T0,
    "\"interval\": 0.01,",
    "\"interval\": 0.01, \"strain_response_tilt\": \"1e-3\",",
    "output.strain_response_tilt"
)]
#[case::t0_1e7(FIG2, "\"t0\": 1.0", "\"t0\": 1e7", "system.granular.shear.t0")]
#[case::interval_1e7_below_dt(PAPER, "\"interval\": 0.03", "\"interval\": 1e-7", "integrator.dt")]
#[case::dt_past_interval(PAPER, "\"dt\": 0.003", "\"dt\": 0.05", "integrator.dt")]
#[case::dt_1e9(PAPER, "\"dt\": 0.003", "\"dt\": 1e-9", "integrator.dt")]
#[case::million_output_times(OSC, "\"duration\": 5.0", "\"duration\": 5000.0", "output.interval")]
#[case::observable_twice(
    PAPER,
    "\"omega_eq\",",
    "\"omega_eq\", \"omega_eq\",",
    "output.observables"
)]
#[case::unknown_observable(PAPER, "\"omega_eq\",", "\"IntOmega\",", "output.observables[0]")]
#[case::unknown_integrator(PAPER, "\"leapfrog\"", "\"verlet\"", "integrator.kind")]
#[case::samples_2_pow_64_minus_1(
    OSC,
    "\"samples\": 1000",
    "\"samples\": 18446744073709551615",
    "samples"
)]
// 10^11 samples pass the sample limit, but the identities' order statistics (2 x 316,228
// values at each of 501 times, 2.5 GB) do not fit one accumulator (limits::MAX_ACCUMULATOR_BYTES).
#[case::accumulator_memory(OSC, "\"samples\": 1000", "\"samples\": 100000000000", "samples")]
#[case::metropolis_1e12_sweeps(
    PAPER,
    "\"sweeps\": 4000",
    "\"sweeps\": 1000000000000",
    "start.preparation.metropolis.sweeps"
)]
#[case::leapfrog_past_stability(OSC, "\"k\": 1.0", "\"k\": 1e7", "integrator.dt")]
// omega dt = 2 exactly (k = 4e6, dt = 0.001 = 2/2000): the leapfrog's marginal mode grows
// linearly, so the limit itself is refused.
#[case::leapfrog_at_stability_limit(OSC, "\"k\": 1.0", "\"k\": 4e6", "integrator.dt")]
#[case::shared_chain_samples_not_whole_chains(
    PAPER,
    "\"anneal_from_beta\": 10.0",
    "\"anneal_from_beta\": 10.0, \"chain\": { \"starts\": 20, \"thinning\": 10 }",
    "samples"
)]
#[case::shared_chain_with_conjugate(
    GRANULAR_RAMP,
    "\"anneal_from_beta\": 10.0",
    "\"anneal_from_beta\": 10.0, \"chain\": { \"starts\": 16, \"thinning\": 10 }",
    "analysis.conjugate"
)]
#[case::kt_1e300(PAPER, "\"beta\": 250.0", "\"beta\": 1e-300", "start.beta")]
#[case::trailing_text(OSC, "\"seed\": 11\n}", "\"seed\": 11\n}}", "(top level)")]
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

/// `start.reflected_pairs` (docs/scenes.md) is refused where the mirror image is not a
/// symmetry of the start or the pairs cannot be the statistical units; the edits first turn
/// the pairs on (the first edit alone is accepted for the granular metropolis scenes, which
/// is the control).
#[rstest]
#[case::reflected_pairs_on_an_oscillator(OSC, &[("\"beta\": 1.0,", "\"beta\": 1.0, \"reflected_pairs\": true,")], "start.reflected_pairs")]
#[case::reflected_pairs_with_velocity_rescaling(RESCALING, &[("\"beta\": 250.0,", "\"beta\": 250.0, \"reflected_pairs\": true,")], "start.reflected_pairs")]
#[case::reflected_pairs_odd_samples(PAPER, &[("\"beta\": 250.0,", "\"beta\": 250.0, \"reflected_pairs\": true,"), ("\"samples\": 64", "\"samples\": 63")], "samples")]
#[case::reflected_pairs_one_pair(PAPER, &[("\"beta\": 250.0,", "\"beta\": 250.0, \"reflected_pairs\": true,"), ("\"samples\": 64", "\"samples\": 2")], "samples")]
#[case::reflected_pairs_with_conjugate(GRANULAR_RAMP, &[("\"beta\": 250.0,", "\"beta\": 250.0, \"reflected_pairs\": true,")], "analysis.conjugate")]
fn reflected_pairs_are_refused_naming_the_field(
    #[case] base: &str,
    #[case] edits: &[(&str, &str)],
    #[case] field: &str,
) {
    let paired = edit(base, edits[0].0, edits[0].1);
    if base == PAPER {
        assert!(
            Scene::from_json(&paired).is_ok(),
            "control: reflected pairs on the paper's scene are valid"
        );
    }
    let edited = edits[1..]
        .iter()
        .fold(paired, |text, (from, to)| edit(&text, from, to));
    let err = Scene::from_json(&edited).expect_err("the edited scene must be refused");
    assert_eq!(err.field, field, "message: {err}");
    assert!(err.to_string().contains(field));
}

/// A run that blows up stops with the step, the particle and the cause. A step past the
/// leapfrog's pair-contact limit is refused before the run (above); below it, a dense
/// packing's stiffer collective modes can still be unstable, and a run that heats up
/// (physically or not) outgrows its step: the path loop stops it once a particle moves more
/// than half a diameter per step (`granular::MAX_STEP_DISPLACEMENT`; dt = 0.5 reaches it at
/// t = 44.5 where the energy grew from 0.2 to ~20). A dashpot with dt zeta / m >> 1 makes the
/// implicit kick's fixed-point iteration diverge.
#[rstest]
#[case::step_unresolved(PAPER, &[("\"dt\": 0.003", "\"dt\": 0.5"), ("\"interval\": 0.03", "\"interval\": 0.5"), ("\"duration\": 5.0", "\"duration\": 1000.0")], "diameters")]
// kT = 1e-300: the phase point stays finite, e^{-int Omega} overflows at int Omega ~ -1e296.
#[case::weight_overflows(PAPER, &[("\"beta\": 250.0", "\"beta\": 1e300")], "ift_weight")]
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
            assert!(msg.contains("step") && msg.contains(cause), "{msg}");
            match error {
                noneq::error::SimError::BlowUp { step, .. } => {
                    assert!(step > 0 && msg.contains("particle"), "{msg}")
                }
                noneq::error::SimError::NonFinite {
                    step, observable, ..
                } => assert!(
                    step > 0 && msg.contains(&format!("`{observable}`")),
                    "{msg}"
                ),
            }
        }
        Err(other) => panic!("expected a blow-up, got {other}"),
        Ok(r) => panic!(
            "expected a blow-up, the run finished ({} steps)",
            r.steps_per_sample
        ),
    }
}
