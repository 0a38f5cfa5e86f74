//! Regression snapshot (insta, stored in golden/) of a short deterministic granular run:
//! the paper's N = 18 system at phi = 0.66, zeta = 0.00045, gdot = 0.2, dt = 0.003, from a
//! fixed-seed start, 600 steps.
//!
//! Float-tolerance policy: integer counters (contacts, steps) are snapshotted exactly;
//! floats are snapshotted at 5 significant digits. A harmless last-digit change (a
//! summation-order change, ~1e-15 relative, amplified by the chaotic dynamics to ~1e-12
//! over 600 steps) flips a 5-digit rounding with probability ~1e-7 per value, while any
//! physics change above 1e-5 relative shows. Snapshots never hold raw f64 text.
//! To accept an intended change: `INSTA_UPDATE=always cargo test --test golden`, then review
//! `git diff golden/`.
//! Negative control: the same run with the shear rate's sign flipped produces a different
//! snapshot (asserted below, so the snapshot is sensitive to the physics).
//!
//! `scene_run` snapshots whole short scene runs through the engine the CLI runs
//! (`shards::run_scene`: Metropolis or toy start, path loop, reducer): every sample's series
//! of every observable the scene records, at 5 significant digits, and the contact counts as
//! integers. Cases: the paper's N = 18 sheared with dashpot, sheared without dashpot, without
//! shear with dashpot (zeta = 0.05), without both; N = 100 sheared with dashpot; one toy per
//! model (linear friction, cubic friction, stiffness ramp). Runs are 0.6 time units (200
//! granular steps) so that chaotic growth of a last-digit change (Lyapunov time ~0.1 for the
//! spheres: 1e-16 -> ~1e-13 over 0.6) stays eight digits below the rounding: a snapshot
//! value flips with probability ~1e-8, so a faster step that reorders sums does not touch
//! the files, while a physics change of 1e-5 relative does. Accept an intended change with
//! `INSTA_UPDATE=always cargo test --test golden`, review `git diff golden/`, and commit it
//! with a message that says why it changed.

use noneq::dynamics::Model;
use noneq::engine::path::run_steps;
use noneq::ensemble::granular::{maxwell_boltzmann, uniform_positions};
use noneq::ensemble::seeded;
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{paper, Configuration, Granular};
use noneq::integrators::Leapfrog;
use serde::Serialize;

/// Significant digits kept for floats in snapshots (see the policy above).
const SNAPSHOT_DIGITS: usize = 5;

fn round(x: f64) -> String {
    format!("{:.*e}", SNAPSHOT_DIGITS - 1, x)
}

#[derive(Serialize)]
struct Record {
    step: u64,
    contacts: usize,
    energy: String,
    stress_xy: String,
    strain: String,
}

fn system(gdot: f64) -> Granular<LinearDashpot, Sheared> {
    paper::system(LinearDashpot { zeta: paper::ZETA }, Sheared { gdot })
}

fn run(gdot: f64) -> Vec<Record> {
    let sys = system(gdot);
    let mut rng = seeded(2024);
    let mut c = Configuration {
        r: uniform_positions(&mut rng, sys.n, sys.length),
        p: maxwell_boltzmann(&mut rng, sys.n, 1.0, 250.0),
        strain: 0.0,
    };
    sys.wrap(&mut c);
    let mut out = Vec::new();
    run_steps(
        &sys,
        &mut Leapfrog::new(),
        &mut c,
        0.0,
        0.003,
        600,
        |step, _, c| {
            if step % 100 == 0 {
                let f = sys.phase_functions(c);
                out.push(Record {
                    step,
                    contacts: f.contacts,
                    energy: round(f.energy()),
                    stress_xy: round(f.stress_xy),
                    strain: round(c.strain),
                });
            }
        },
    )
    .expect("stable");
    out
}

/// 600 leapfrog steps of the paper's sheared N = 18 system (zeta = 0.00045, gdot = 0.2, dt = 0.003)
/// from a fixed-seed start match the insta snapshot in golden/ (contacts exactly; energy, stress_xy
/// and strain at 5 significant digits; every 100 steps). Negative control: the same run at gdot =
/// -0.2 gives another snapshot.
#[test]
fn short_sheared_granular_run() {
    let records = run(0.2);
    let mut settings = insta::Settings::clone_current();
    settings.set_snapshot_path("../golden");
    settings.bind(|| insta::assert_json_snapshot!("short_sheared_granular_run", records));
    let flipped = serde_json::to_string(&run(-0.2)).expect("json");
    assert_ne!(
        serde_json::to_string(&records).expect("json"),
        flipped,
        "negative control: the snapshot must see the shear"
    );
}

/// The scene `name` shortened to a golden run: `duration`, output every `interval`, two
/// samples, and the JSON `edits` (pointer, value) applied.
fn golden_scene(
    name: &str,
    duration: f64,
    interval: f64,
    edits: &[(&str, serde_json::Value)],
) -> noneq::scene::Scene {
    let scene = noneq::scenes::load(name).expect("built-in");
    let mut v = serde_json::to_value(&scene).expect("json");
    v["duration"] = duration.into();
    v["output"]["interval"] = interval.into();
    v["samples"] = 2.into();
    for (pointer, value) in edits {
        *v.pointer_mut(pointer)
            .unwrap_or_else(|| panic!("{name} has {pointer}")) = value.clone();
    }
    noneq::scene::Scene::from_json(&v.to_string()).expect("valid golden scene")
}

/// A series as the snapshot holds it: counters as integers, floats at SNAPSHOT_DIGITS.
fn snapshot_series(name: &str, values: &[f64]) -> serde_json::Value {
    if name == "contacts" {
        values.iter().map(|&x| x as u64).collect::<Vec<_>>().into()
    } else {
        values.iter().map(|&x| round(x)).collect::<Vec<_>>().into()
    }
}

/// Short runs of built-in scenes through `shards::run_scene` (the paper's N = 18 with and without
/// dashpot and shear, N = 100 sheared, one toy per model) match their insta snapshots in golden/:
/// every sample's series of every observable at 5 significant digits, contacts as integers, the
/// times and the steps per sample.
#[rstest::rstest]
#[case::n18_sheared_dashpot("paper-fig1", 0.6, 0.06, &[])]
#[case::n18_sheared_elastic("paper-fig1", 0.6, 0.06, &[("/system/granular/zeta", 0.0.into())])]
#[case::n18_dashpot_no_shear("dissipative-spheres", 0.6, 0.06, &[])]
#[case::n18_elastic_no_shear("elastic-spheres", 0.6, 0.06, &[])]
#[case::n100_sheared_dashpot("paper-fig1", 0.3, 0.06, &[
    ("/system/granular/n", 100.into()),
    ("/start/preparation/metropolis/sweeps", 300.into()),
])]
#[case::toy_linear_friction("damped-oscillator", 3.0, 0.5, &[])]
#[case::toy_cubic_friction("cubic-friction", 3.0, 0.5, &[])]
#[case::toy_stiffness_ramp("stiffness-ramp", 3.0, 0.5, &[])]
fn scene_run(
    #[case] name: &str,
    #[case] duration: f64,
    #[case] interval: f64,
    #[case] edits: &[(&str, serde_json::Value)],
) {
    let scene = golden_scene(name, duration, interval, edits);
    let r =
        noneq::shards::run_scene(&scene, &noneq::engine::dispatch::Observers::NONE).expect("runs");
    let mut observables = serde_json::Map::new();
    for (obs, s) in &r.observables {
        let per_sample = s
            .per_sample
            .as_ref()
            .expect("two samples keep their series");
        let samples: Vec<serde_json::Value> =
            per_sample.iter().map(|v| snapshot_series(obs, v)).collect();
        observables.insert(obs.clone(), samples.into());
    }
    let snapshot = serde_json::json!({
        "scene": name,
        "steps_per_sample": r.steps_per_sample,
        "times": r.times.iter().map(|&t| round(t)).collect::<Vec<_>>(),
        "per_sample": observables,
    });
    let case = std::thread::current()
        .name()
        .and_then(|n| n.rsplit("::").next().map(str::to_string))
        .expect("named test thread");
    let mut settings = insta::Settings::clone_current();
    settings.set_snapshot_path("../golden");
    settings.set_prepend_module_to_snapshot(false);
    settings.bind(|| insta::assert_json_snapshot!(format!("scene_run__{case}"), snapshot));
}
