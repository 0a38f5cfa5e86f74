//! Claim (docs/physics.md 3.1 and 3.7; paper Eqs. (15), (40)): from a start prepared by
//! t0 = 1 of the first dynamics (gdot0 = 0.1) out of a canonical ensemble at strain 0, with
//! the information (40) by the backward flow,
//!
//! ```text
//! <e^{-int_0^t Omega}>_NE = Z(beta, gdot1 t) / Z(beta, 0),   i.e.  Delta F_NE(t) = Delta F_eq(t)
//! ```
//!
//! the same strain free energy as from an equilibrium start at the same t (paper-fig1), and
//! the static one, -c (gdot1 t)^2 / 2 with the curvature c of the paper-fig1 scene. The
//! printed "= 1" (Delta F = 0) is the claim this rejects where the data decide.
//!
//! Estimator: Delta F = -ln <e^{-int Omega}> through the scene runner and `analysis`
//! (`stats::exp_average`, delta-method error, Inconclusive where the weights' tail index is
//! <= 2). Gates at DEFAULT_ALPHA = 1e-3 (|z| > 3.29): (i) Delta F_NE - Delta F_eq = 0 with the
//! two independent errors combined; (ii) the scene's own `ift.exact` verdict (against the
//! static curvature, SCENE_ALPHA); (iii) `ift.paper` fails at t = 0.2. Samples: SAMPLES per
//! ensemble (env NONEQ_PREPARED_SAMPLES overrides), se(Delta F) ~ 0.01 / 0.02 at t = 0.1 /
//! 0.2, so (i) detects (power 0.9) a difference of ~0.06 kT at t = 0.2 and (iii) rejects
//! Delta F = 0 at z ~ 5.
//!
//! Negative control: the same NE starts with I = beta H at the current point (the t0 = 0
//! information applied to a t0 > 0 start: `shear.t0` kept, the preparation folded into the
//! start) fail (i): the prepared ensemble is not canonical, so beta H is not its information.

use noneq::analysis::identity_rows;
use noneq::engine::dispatch::{run_nodes, Observers};
use noneq::engine::reducer::{merge_nodes, ShardSpec};
use noneq::engine::series::Series;
use noneq::engine::series::SeriesAccumulator;
use noneq::observables::Observable;
use noneq::plan::Plan;
use noneq::scene::{PreparationSpec, Scene};
use noneq::stats::exp_average::ExpAverage;
use noneq::stats::gate::Gate;
use noneq::stats::summary::Estimate;
use noneq::stats::tolerances::DEFAULT_ALPHA;
use std::sync::Mutex;

const SAMPLES: u64 = 2000;

fn samples() -> u64 {
    std::env::var("NONEQ_PREPARED_SAMPLES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(SAMPLES)
}

/// `name` cut to t = 0.2, output every 0.1, recording the IFT weight only.
fn scene(name: &str, seed: u64) -> Scene {
    let mut s = noneq::scenes::load(name).expect("built-in");
    s.samples = samples();
    s.seed = seed;
    s.duration = 0.2;
    s.output.interval = 0.1;
    s.output.observables = vec![
        Observable::IntOmega,
        Observable::IftWeight,
        Observable::Energy,
        Observable::IntContraction,
    ];
    if let PreparationSpec::Metropolis(m) = &mut s.start.preparation {
        m.sweeps = 1000;
    }
    s
}

/// The plan, the accumulated samples and every sample's series.
fn run(scene: &Scene) -> (Plan, SeriesAccumulator, Vec<Series>) {
    let plan = Plan::from_scene(scene).expect("valid");
    let seen = Mutex::new(Vec::<(u64, Series)>::new());
    let sample = |i: u64, x: &Series| seen.lock().expect("lock").push((i, x.clone()));
    let observers = Observers {
        sample: &sample,
        ..Observers::NONE
    };
    let nodes = run_nodes(&plan, ShardSpec::WHOLE, &observers).expect("runs");
    let mut series = seen.into_inner().expect("lock");
    series.sort_by_key(|(i, _)| *i);
    let acc = merge_nodes(plan.samples, nodes.iter().map(|n| (n, ShardSpec::WHOLE)))
        .expect("merges")
        .expect("samples");
    (plan, acc, series.into_iter().map(|(_, x)| x).collect())
}

fn index(plan: &Plan, t: f64) -> usize {
    plan.times
        .iter()
        .position(|&x| (x - t).abs() < 1e-9)
        .expect("on the grid")
}

/// Delta F at the output index nearest t.
fn delta_f(plan: &Plan, acc: &SeriesAccumulator, t: f64) -> Estimate {
    acc.ift[index(plan, t)].finish().free_energy_estimate()
}

fn show(e: &Estimate) -> String {
    format!(
        "{:.4} +- {:.4} (n_eff {:.0})",
        e.value, e.std_error, e.n_eff
    )
}

/// Delta F(t) from a t0 = 1 prepared start with the information (40) equals the
/// equilibrium-start Delta F(t) and the static -c (gdot1 t)^2/2 (DEFAULT_ALPHA, delta-method
/// errors); the printed Delta F = 0 fails at t = 0.2, and I = beta H at the current point fails.
#[test]
fn delta_f_from_a_prepared_start_is_the_equilibrium_strain_free_energy() {
    let fig1 = scene("paper-fig1", 11);
    let mut fig2 = scene("paper-fig2", 12);
    fig2.analysis.strain_curvature = fig1.analysis.strain_curvature.clone();
    let (plan_ne, acc_ne, series_ne) = run(&fig2);
    let (plan_eq, acc_eq, _) = run(&fig1);
    let difference = |a: &Estimate, b: &Estimate| {
        Estimate::new(
            a.value - b.value,
            a.std_error.hypot(b.std_error),
            a.n_eff.min(b.n_eff),
        )
    };
    let (zero, energy, lambda) = (index(&plan_ne, 0.0), 2, 3);
    for t in [0.1, 0.2] {
        let ne = delta_f(&plan_ne, &acc_ne, t);
        let eq = delta_f(&plan_eq, &acc_eq, t);
        println!(
            "t = {t}: Delta F_NE = {}, Delta F_eq = {}",
            show(&ne),
            show(&eq)
        );
        let gate = Gate::new(format!("Delta F_NE - Delta F_eq at t = {t}"), DEFAULT_ALPHA);
        let v = gate.check_equal(&difference(&ne, &eq), 0.0);
        println!("{v}");
        v.assert_pass();
        // Control: int_0^t Omega_eq = beta (H(t) - H(0)) - int_0^t Lambda, I = beta H now.
        let k = index(&plan_ne, t);
        let works: Vec<f64> = series_ne
            .iter()
            .map(|x| {
                plan_ne.beta * (x.values[energy][k] - x.values[energy][zero])
                    - (x.values[lambda][k] - x.values[lambda][zero])
            })
            .collect();
        let wrong = ExpAverage::from_samples(&works).free_energy_estimate();
        println!("control, I = beta H(Gamma): Delta F = {}", show(&wrong));
        let c = gate.check_equal(&difference(&wrong, &eq), 0.0);
        println!("control: {c}");
        c.assert_fail();
    }
    let rows = identity_rows(&plan_ne, &acc_ne);
    for r in &rows {
        for v in &r.verdicts {
            println!("t = {:.3}: {} {:?}", r.t, v.id, v.verdict);
        }
    }
    let at = |t: f64, id: &str| {
        rows.iter()
            .find(|r| (r.t - t).abs() < 1e-9)
            .and_then(|r| r.verdict(id))
            .unwrap_or_else(|| panic!("{id} judged at {t}"))
            .clone()
    };
    for t in [0.1, 0.2] {
        assert!(at(t, "ift.exact").verdict != "fail", "ift.exact at {t}");
    }
    assert!(
        at(0.2, "ift.paper").verdict == "fail",
        "the printed = 1 must be rejected at t = 0.2"
    );
}
