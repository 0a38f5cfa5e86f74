//! Claims (docs/scenes.md, "Choosing dt" and "Observables"; `noneq::scenes::paper_scale_of`):
//! what `--scale paper` changes besides the sample count and the shared chains of the starts
//! costs the paper's results nothing above a quarter of their paper-scale standard error.
//!
//! (a) `the_papers_scale_changes_only_what_is_gated`: the paper's four scenes get the
//!     paper's sample counts (Sec. IV); paper-fig1, paper-fig2 and paper-fig5-t5 the step
//!     `PAPER_SCALE_DT`; paper-fig2 the information stride 1 and the output interval
//!     `PAPER_SCALE_FIG2_INTERVAL`; every other setting of every built-in scene is the
//!     scene file's.
//! (b) `the_papers_scale_step_is_within_its_bias_budget` (one rstest case per scene): at the
//!     paper's scale, paper-fig1, paper-fig2 and paper-fig5-t5 run the leapfrog at dt = 0.01
//!     instead of the paper's 0.003. The scene as `--scale paper` runs it
//!     (`scenes::paper_scale`), cut to SAMPLES samples, is run against the same scene at the
//!     paper's step with the exact information (stride 1), with the same seed, hence the same
//!     starts (common random numbers). For each gated quantity q and each output time (after
//!     the switch for a prepared start), the paired differences d of q between the two runs
//!     give the bound |mean d| + NOISE_Z se(d) on the bias. This bound is divided by the
//!     paper-scale standard error sd(q) / sqrt(n_paper) (800,000; fig2 24,000), where sd(q)
//!     is the per-sample spread at the paper's step. The largest such fraction over times
//!     and quantities must stay below BIAS_FRACTION (`common::worst_bias_fraction`).
//!
//!     The gated quantities are those the paper's figures and the report's gates are made of
//!     (src/cli/figures.rs, src/analysis.rs), with the energy and the kinetic temperature:
//!     - paper-fig1 and paper-fig2: Omega (of I, and `omega_eq`), int_0^t Omega,
//!       e^{-int Omega}, Omega e^{-int Omega}, the energy, sigma_xy and the kinetic
//!       temperature;
//!     - paper-fig5-t5: sigma_xy by direct simulation and by TTCF (Eq. (28)), and the energy.
//!
//!     The other recorded observables are discontinuous in the phase point and read by no
//!     figure or gate: the contact count, Lambda = -(2 zeta/m) n_c (`contraction`) and the
//!     Rayleigh function (the dashpot's force jumps at contact entry). They jump where one
//!     pair's contact flips at one step and not at the other. Their paired differences are
//!     single jumps, so a bound on their bias is noise-limited at any affordable sample count
//!     (1-4.7 paper-scale standard errors at 400 samples). Their fractions are printed, not
//!     gated.
//!
//!     Negative control, the case `paper_fig1_at_3x_the_step`: dt = 0.03, three times the
//!     chosen step (nine times its O(dt^2) bias), fails the same budget. The case is
//!     asserted, so a gate that cannot fail would fail this test.
//! (c) `paper_fig2_at_the_papers_scale_interval_keeps_its_numbers`: paper-fig2 recorded every
//!     0.06 instead of every 0.03 (FIG2_SAMPLES samples, the same seed): at every kept output
//!     time t > 0, every recorded quantity (and Omega and int Omega of the information) within
//!     the same budget of the paper-scale (24,000) standard error. The values are the same
//!     numbers up to the round-off of where the steps between output times end, amplified by
//!     the chaos; the bound is 1.8e-3 of the standard error. Control: the same comparison
//!     one output time off (t against t - 0.03) fails it.

mod common;

use common::BIAS_FRACTION;
use noneq::engine::series::Series;
use noneq::observables::Observable;
use rstest::rstest;

/// Samples per run: two of the paper scale's shared chains (`scenes::PAPER_CHAIN`, 200
/// starts each), the least a chained run takes.
const SAMPLES: u64 = 400;
/// The paper's sample count of paper-fig2 (Sec. IV), which sets the standard error of (c).
const FIG2_PAPER_SAMPLES: f64 = 24_000.0;
/// Samples of (c): the scene file's own starts (a full anneal each), 16 of them.
const FIG2_SAMPLES: u64 = 16;

/// One gated quantity of a recorded series.
type Pick = fn(&Series, &[Observable]) -> Vec<f64>;

/// The column of observable `o` (empty if the scene does not record it).
fn column(s: &Series, which: &[Observable], o: Observable) -> Vec<f64> {
    which
        .iter()
        .position(|w| *w == o)
        .map(|k| s.values[k].clone())
        .unwrap_or_default()
}

/// The quantities the figures and gates read, by name.
fn gated() -> Vec<(&'static str, Pick)> {
    vec![
        ("Omega of I", |s, _| s.omega.clone()),
        ("omega_eq", |s, w| column(s, w, Observable::OmegaEq)),
        ("int_omega", |s, w| column(s, w, Observable::IntOmega)),
        ("ift_weight", |s, w| column(s, w, Observable::IftWeight)),
        ("energy", |s, w| column(s, w, Observable::Energy)),
        ("omega_weighted", |s, w| {
            column(s, w, Observable::OmegaWeighted)
        }),
        ("stress_xy", |s, w| column(s, w, Observable::StressXy)),
        ("kinetic_temperature", |s, w| {
            column(s, w, Observable::KineticTemperature)
        }),
        ("stress_xy_ttcf", |s, w| {
            column(s, w, Observable::StressXyTtcf)
        }),
    ]
}

/// The discontinuous observables, printed only.
fn printed() -> Vec<(&'static str, Pick)> {
    vec![
        ("contraction", |s, w| column(s, w, Observable::Contraction)),
        ("contacts", |s, w| column(s, w, Observable::Contacts)),
        ("rayleigh", |s, w| column(s, w, Observable::Rayleigh)),
    ]
}

/// A run of (b): per-sample series, the observables recorded, the index of the first gated
/// output time and the paper's count. The figures draw a prepared start from the switch on;
/// at the switch itself its int Omega and e^{-int Omega} are 0 and 1 by construction (to
/// round-off, with a round-off spread: tests/prepared_start.rs gates that), so a prepared
/// start (t0 > 0) is gated from the first output time after the switch, a canonical one
/// from t = 0.
struct Run {
    series: Vec<Series>,
    which: Vec<Observable>,
    first: usize,
    paper_samples: f64,
}

/// `name` as the paper scale runs it, cut to SAMPLES, with `edit` applied to the scene.
fn paper_scale_run(name: &str, edit: impl Fn(&mut noneq::scene::Scene)) -> Run {
    let mut scene = noneq::scenes::load(name).expect("built-in");
    noneq::scenes::paper_scale(&mut scene);
    let paper_samples = scene.samples as f64;
    scene.samples = SAMPLES;
    edit(&mut scene);
    let which = scene.output.observables.clone();
    let prepared = match &scene.system {
        noneq::scene::SystemSpec::Granular(g) => g.shear.t0 > 0.0,
        noneq::scene::SystemSpec::Oscillator(_) => false,
    };
    let (r, seen) = common::scene_series(&scene);
    let from = if prepared { 1e-9 } else { -1e-9 };
    let first = r
        .times
        .iter()
        .position(|t| *t > from)
        .expect("t >= 0 recorded");
    Run {
        series: seen.into_iter().map(|(_, x)| x).collect(),
        which,
        first,
        paper_samples,
    }
}

/// The largest fraction over `quantities` (printing each) at the output times t >= 0 of
/// `coarse` against `fine`.
fn fraction_of(coarse: &Run, fine: &Run, quantities: &[(&str, Pick)]) -> f64 {
    let mut worst = 0.0f64;
    for (name, pick) in quantities {
        let columns = |r: &Run| -> Vec<Vec<f64>> {
            r.series
                .iter()
                .map(|s| {
                    pick(s, &r.which)
                        .get(r.first..)
                        .unwrap_or_default()
                        .to_vec()
                })
                .collect()
        };
        let (c, f) = (columns(coarse), columns(fine));
        if f[0].is_empty() {
            continue;
        }
        let w = common::worst_bias_fraction(&c, &f, fine.paper_samples);
        println!("  {name}: bias bound / paper-scale se at most {w:.3}");
        worst = worst.max(w);
    }
    worst
}

/// (a): the step on paper-fig1, paper-fig2 and paper-fig5-t5, fig2's stride and output
/// interval, and nothing else besides the samples and the chains; the scaled scenes are valid.
#[test]
fn the_papers_scale_changes_only_what_is_gated() {
    for mut scene in noneq::scenes::builtin() {
        let mut expected = scene.clone();
        noneq::scenes::paper_scale(&mut scene);
        // Sec. IV: 800,000 paths from equilibrium (Figs 1, 3, 5 at t0 = 0) and from t0 = 5
        // (Fig 5), 24,000 from t0 = 1 (Figs 2, 4); no other scene is the paper's.
        let papers = match scene.name.as_str() {
            "paper-fig1" | "paper-fig5-t0" | "paper-fig5-t5" => Some(800_000),
            "paper-fig2" => Some(24_000),
            _ => None,
        };
        assert_eq!(noneq::scenes::paper_samples(&scene.name), papers);
        if let Some(samples) = papers {
            expected.samples = samples;
            expected.start = scene.start;
        }
        match scene.name.as_str() {
            "paper-fig1" | "paper-fig5-t5" => {
                expected.integrator.dt = noneq::scenes::PAPER_SCALE_DT;
            }
            "paper-fig2" => {
                expected.integrator.dt = noneq::scenes::PAPER_SCALE_DT;
                expected.integrator.information_stride = Some(1);
                expected.output.interval = noneq::scenes::PAPER_SCALE_FIG2_INTERVAL;
            }
            _ => {}
        }
        assert_eq!(scene, expected, "{}", scene.name);
        scene
            .plan()
            .unwrap_or_else(|e| panic!("{}: {e}", scene.name));
    }
}

#[rstest]
#[case::paper_fig1("paper-fig1", None, true)]
#[case::paper_fig2("paper-fig2", None, true)]
#[case::paper_fig5_t5("paper-fig5-t5", None, true)]
#[case::paper_fig1_at_3x_the_step("paper-fig1", Some(3.0 * noneq::scenes::PAPER_SCALE_DT), false)]
fn the_papers_scale_step_is_within_its_bias_budget(
    #[case] name: &str,
    #[case] dt: Option<f64>,
    #[case] within: bool,
) {
    let paper_dt = noneq::scenes::load(name).expect("built-in").integrator.dt;
    assert_eq!(paper_dt, noneq::granular::paper::DT);
    let coarse = paper_scale_run(name, |s| {
        if let Some(dt) = dt {
            s.integrator.dt = dt;
        }
    });
    // The paper's step, and I of the preparation's own lattice (the exact inverse).
    let fine = paper_scale_run(name, |s| {
        s.integrator.dt = paper_dt;
        s.integrator.information_stride = Some(1);
    });
    assert_eq!(coarse.series.len(), fine.series.len());
    println!("{name} at dt = {dt:?} (paper scale's if None) against dt = {paper_dt}, gated:");
    let worst = fraction_of(&coarse, &fine, &gated());
    println!(" printed only:");
    fraction_of(&coarse, &fine, &printed());
    if within {
        assert!(worst < BIAS_FRACTION, "{name}: {worst:.3}");
    } else {
        assert!(worst > BIAS_FRACTION, "control {name}: {worst:.3}");
    }
}

/// Per-sample series of paper-fig2 (the scene file's starts, FIG2_SAMPLES, seed 11) recorded
/// every `interval`, with the output times.
fn fig2_every(interval: f64) -> (Vec<Series>, Vec<f64>) {
    let mut scene = noneq::scenes::load("paper-fig2").expect("built-in");
    scene.samples = FIG2_SAMPLES;
    scene.seed = 11;
    scene.output.interval = interval;
    let (r, seen) = common::scene_series(&scene);
    (seen.into_iter().map(|(_, x)| x).collect(), r.times)
}

/// The largest fraction over every recorded quantity of `coarse` at its times t > 0 against
/// `fine` at the output `offset` places after the same time. The strain gdot t is the same
/// in every sample (no spread to divide by) and is left out.
fn fig2_fraction(
    coarse: &(Vec<Series>, Vec<f64>),
    fine: &(Vec<Series>, Vec<f64>),
    which: &[Observable],
    offset: usize,
) -> f64 {
    let kept: Vec<(usize, usize)> = coarse
        .1
        .iter()
        .enumerate()
        .filter(|(_, t)| **t > 1e-9)
        .map(|(k, t)| {
            let at = fine
                .1
                .iter()
                .position(|u| (u - t).abs() < 1e-9)
                .expect("every kept time is recorded every 0.03");
            (k, at + offset)
        })
        .filter(|(_, j)| *j < fine.1.len())
        .collect();
    let pick = |s: &Series, fine_side: bool| -> Vec<Vec<f64>> {
        let mut columns: Vec<&[f64]> = s
            .values
            .iter()
            .zip(which)
            .filter(|(_, o)| **o != Observable::Strain)
            .map(|(v, _)| v.as_slice())
            .collect();
        columns.push(&s.omega);
        columns.push(&s.int_omega);
        columns
            .iter()
            .map(|c| {
                kept.iter()
                    .map(|&(k, j)| if fine_side { c[j] } else { c[k] })
                    .collect()
            })
            .collect()
    };
    let c: Vec<Vec<Vec<f64>>> = coarse.0.iter().map(|s| pick(s, false)).collect();
    let f: Vec<Vec<Vec<f64>>> = fine.0.iter().map(|s| pick(s, true)).collect();
    let mut worst = 0.0f64;
    for q in 0..f[0].len() {
        let cq: Vec<Vec<f64>> = c.iter().map(|s| s[q].clone()).collect();
        let fq: Vec<Vec<f64>> = f.iter().map(|s| s[q].clone()).collect();
        worst = worst.max(common::worst_bias_fraction(&cq, &fq, FIG2_PAPER_SAMPLES));
    }
    worst
}

/// (c): paper-fig2 every 0.06 keeps the numbers of every 0.03 at the kept times.
#[test]
fn paper_fig2_at_the_papers_scale_interval_keeps_its_numbers() {
    let file = noneq::scenes::load("paper-fig2")
        .expect("built-in")
        .output
        .interval;
    let which = noneq::scenes::load("paper-fig2")
        .expect("built-in")
        .output
        .observables;
    let coarse = fig2_every(noneq::scenes::PAPER_SCALE_FIG2_INTERVAL);
    let fine = fig2_every(file);
    assert!(coarse.1.len() < fine.1.len());
    let same = fig2_fraction(&coarse, &fine, &which, 0);
    let off = fig2_fraction(&coarse, &fine, &which, 1);
    println!("paper-fig2 every 0.06 against every 0.03: bias bound / paper-scale se at most {same:.2e}; one output off: {off:.3}");
    assert!(same < BIAS_FRACTION, "{same:.3}");
    assert!(off > BIAS_FRACTION, "control, one output off: {off:.3}");
}
