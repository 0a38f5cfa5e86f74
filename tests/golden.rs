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
