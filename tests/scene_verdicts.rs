//! Claim: the built-in toy scenes report, through the gates, what the identities say
//! (docs/physics.md 3.1-3.5), and `noneq reproduce` prints exactly these verdicts:
//!
//! - damped oscillator, canonical (Z_t = Z_0): `ift.exact` and `omega.exact` never fail;
//! - stiffness ramp 1 -> 4 (Jarzynski, Delta F = ln(k/k0)/2 = ln 2 at the end):
//!   `ift.exact` never fails and passes at the end; `ift.paper` (Delta F = 0) fails;
//! - non-equilibrium Gaussian start: `ift.exact` (Z_t = Z_0 for the onto linear flow) never
//!   fails; the pointwise inequality (17) `inequality.paper` fails at a judged time;
//! - cubic friction (not onto): `ift.paper` fails, there is no exact reference;
//! - the paper's system from canonical starts (64 samples): `ift.exact` and `omega.exact`
//!   (against the measured strain curvature, up to s = 0.06) never fail, the printed
//!   omega = 0 fails; negative control: the paper's velocity-rescaled (non-canonical) start
//!   fails `omega.exact` (2.06 ± 0.20 against 0.58 at t = 0.21, `noneq reproduce`);
//! - Crooks/BAR with the conjugate companion run: `crooks.exact` and `bar.exact` pass,
//!   `bar.paper` fails.
//!
//! Gates: [`noneq::analysis::SCENE_ALPHA`] = 0.01 family-wise per claim over the judged
//! times (Bonferroni: 7-8 judged times, |z| > 3.2 per gate); the estimators are the ones
//! `noneq reproduce` reports (delta-method error of the exponential average, Moments error
//! of omega(t) with the tail check, Shirts error of BAR, Fisher error of the Crooks slope).
//! "Never fails" allows Inconclusive where the weights' tail index says no error bar exists.
//! What they detect (power 0.9, about 4.5 standard errors per judged time; 3.9 for the
//! single-time Crooks gates at alpha = 0.01), from the errors `noneq reproduce` prints: a
//! Delta F off by 0.06 kT for the stiffness ramp (se 0.013 at t = 3), 0.03 kT for BAR
//! (se 0.008) and 0.28 in the Crooks slope (se 0.071); for the paper's system at 64 samples
//! only gross violations (Delta F off by ~0.3 at t = 0.12, omega(t) off by ~1.8 at t = 0.21);
//! the velocity-rescaled start is one: its omega(0.21) is off by 1.5 with an error of 0.20.
//! Negative controls: the same accumulated samples judged against a
//! wrong exact reference (the ramp's Delta F doubled: k1 = 16) fail `ift.exact` and
//! `bar.exact`; the reverse works doubled (beta applied twice) fail `crooks.exact`.

use noneq::analysis::{crooks, identity_rows, VerdictRecord};
use noneq::engine::dispatch::{run_nodes, Observers};
use noneq::engine::reducer::{merge_nodes, ShardSpec};
use noneq::engine::series::SeriesAccumulator;
use noneq::plan::{FreeEnergyReference, Plan};
use noneq::scene::StiffnessSpec;
use rstest::rstest;

/// The plan and the accumulated samples of a built-in scene.
fn run(name: &str) -> (Plan, SeriesAccumulator) {
    let scene = noneq::scenes::load(name).expect("built-in");
    let plan = Plan::from_scene(&scene).expect("valid");
    let nodes = run_nodes(&plan, ShardSpec::WHOLE, &Observers::NONE).expect("runs");
    let acc = merge_nodes(plan.samples, nodes.iter().map(|n| (n, ShardSpec::WHOLE)))
        .expect("merges")
        .expect("samples");
    (plan, acc)
}

fn verdicts<'a>(rows: impl Iterator<Item = &'a VerdictRecord>, id: &str) -> Vec<&'a VerdictRecord> {
    rows.filter(|v| v.id == id).collect()
}

/// Every verdict of a run's identity rows, each printed as the gate's line (which names the
/// claim id, e.g. `[PASS] ift.exact at t = 0.5000: ...`).
fn all(plan: &Plan, acc: &SeriesAccumulator) -> Vec<VerdictRecord> {
    let v: Vec<VerdictRecord> = identity_rows(plan, acc)
        .into_iter()
        .flat_map(|r| r.verdicts)
        .collect();
    for r in &v {
        assert!(
            r.line.contains(&r.id),
            "the printed line names the claim id"
        );
        println!("{}", r.line);
    }
    v
}

fn never_fails(v: &[VerdictRecord], id: &str) {
    let found = verdicts(v.iter(), id);
    assert!(!found.is_empty(), "{id} judged");
    for r in &found {
        assert_ne!(r.verdict, "fail", "{id}: {r:?}");
    }
    assert!(
        found.iter().any(|r| r.verdict == "pass"),
        "{id} never decided"
    );
}

fn fails_somewhere(v: &[VerdictRecord], id: &str) {
    assert!(
        verdicts(v.iter(), id).iter().any(|r| r.verdict == "fail"),
        "{id} never failed: {v:#?}"
    );
}

/// The built-in toy scenes and the paper's system report through the gates (SCENE_ALPHA = 0.01,
/// Bonferroni over the judged times) what the identities say (docs/physics.md 3.1-3.5): each
/// case's exact statements never fail and pass somewhere, its printed ones (`ift.paper`,
/// `inequality.paper`, `omega.paper`) fail at a judged time, and so does the velocity-rescaled
/// start's `omega.exact`.
#[rstest]
#[case::canonical_oscillator("damped-oscillator", &["ift.exact", "omega.exact"], &[])]
#[case::stiffness_ramp("stiffness-ramp", &["ift.exact", "omega.exact"], &["ift.paper"])]
#[case::nonequilibrium_gaussian("damped-oscillator-nonequilibrium", &["ift.exact"], &["inequality.paper"])]
#[case::cubic_friction("cubic-friction", &[], &["ift.paper"])]
#[case::paper_fig1("paper-fig1", &["ift.exact", "omega.exact"], &["omega.paper"])]
#[case::velocity_rescaled_start("paper-velocity-rescaling", &[], &["omega.exact"])]
fn builtin_scene_verdicts(#[case] name: &str, #[case] hold: &[&str], #[case] fail: &[&str]) {
    let (plan, acc) = run(name);
    let v = all(&plan, &acc);
    for id in hold {
        never_fails(&v, id);
    }
    for id in fail {
        fails_somewhere(&v, id);
    }
}

/// Negative control: the stiffness ramp's samples judged against a wrong exact reference (Delta F
/// doubled, k1 = 16) fail `ift.exact` at some judged time.
#[test]
fn a_wrong_exact_reference_fails() {
    let (mut plan, acc) = run("stiffness-ramp");
    plan.reference = FreeEnergyReference::StiffnessRatio {
        stiffness: StiffnessSpec::Ramp {
            k0: 1.0,
            k1: 16.0,
            duration: 2.0,
        },
    };
    fails_somewhere(&all(&plan, &acc), "ift.exact");
}

/// With the conjugate companion run of the stiffness ramp (Delta F = ln 2) `crooks.exact` and
/// `bar.exact` pass and the printed Delta F = 0 (`bar.paper`) fails. Negative controls: the wrong
/// reference k1 = 16 fails `bar.exact`, the reverse works doubled fail `crooks.exact`.
#[test]
fn crooks_and_bar_with_the_conjugate_companion_run() {
    let (mut plan, mut acc) = run("stiffness-ramp-crooks");
    let c = crooks(&plan, &acc).expect("companion run");
    println!("{c:#?}");
    let get = |c: &noneq::analysis::CrooksRecord, id: &str| {
        c.verdict(id)
            .unwrap_or_else(|| panic!("{id}"))
            .verdict
            .clone()
    };
    assert_eq!(get(&c, "crooks.exact"), "pass");
    assert_eq!(get(&c, "bar.exact"), "pass");
    assert_eq!(get(&c, "bar.paper"), "fail");
    // Negative controls.
    plan.reference = FreeEnergyReference::StiffnessRatio {
        stiffness: StiffnessSpec::Ramp {
            k0: 1.0,
            k1: 16.0,
            duration: 2.0,
        },
    };
    assert_eq!(
        get(&crooks(&plan, &acc).expect("runs"), "bar.exact"),
        "fail"
    );
    let works = acc.works.as_mut().expect("works");
    works.reverse.iter_mut().for_each(|w| *w *= 2.0);
    let wrong = crooks(&plan, &acc).expect("runs");
    println!("reverse works doubled: slope {:?}", wrong.slope);
    assert_eq!(get(&wrong, "crooks.exact"), "fail");
}
