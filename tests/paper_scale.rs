//! Claims (docs/scenes.md, "Choosing dt" and "Observables"; `noneq::scenes::paper_scale_of`):
//! what `--scale paper` changes besides the sample count and the shared chains of the starts
//! costs the paper's results nothing above a quarter of their paper-scale standard error.
//!
//! (a) `the_papers_scale_changes_only_what_is_gated`: the paper's four scenes get the
//!     paper's sample counts (Sec. IV) and the step `PAPER_SCALE_DT`; paper-fig2 the
//!     information stride 1 and the output interval `PAPER_SCALE_FIG2_INTERVAL`; every other
//!     setting of every built-in scene is the scene file's.
//! (b) `the_papers_scale_step_is_within_its_bias_budget` (one rstest case per scene, and two
//!     controls): at the
//!     paper's scale, the paper's four scenes run the leapfrog at dt = 0.01 instead of the
//!     paper's 0.003. The scene as `--scale paper` runs it
//!     (`scenes::paper_scale`), cut to SAMPLES samples (paper-fig5-t5: FIG5_T5_SAMPLES), is
//!     run against the same scene at the paper's step with the exact information (stride 1),
//!     with the same seed, hence the same starts (common random numbers). For each gated
//!     quantity q and each output time (after the switch for a prepared start), the paired
//!     differences d of q between the two runs give the bound |mean d| + NOISE_Z se(d) on
//!     the bias. This bound is divided by the
//!     paper-scale standard error sd(q) / sqrt(n_paper) (800,000; fig2 24,000), where sd(q)
//!     is the per-sample spread at the paper's step. The largest such fraction over times
//!     and quantities must stay below BIAS_FRACTION (`common::worst_bias_fraction`).
//!
//!     paper-fig5-t0's `stress_xy_ttcf_le` is compared with both runs' companion paths tilted
//!     by PAIRED_TILT = 1e-3 and again by SLOPE_TILT = 1e-2 instead of the production 1e-6:
//!     at 1e-6 the contact-event noise of its one-sided strain difference, which two steps
//!     meet differently, makes the paired bound 3.3 paper-scale standard errors (noise, not
//!     bias). The mean is linear in the tilt, so the two bounds bound the bias at 1e-6
//!     (`le_bound_at_the_production_tilt`), and that is what is gated.
//!
//!     The gated quantities are those the paper's figures and the report's gates are made of
//!     (src/cli/figures.rs, src/analysis.rs), with the energy and the kinetic temperature:
//!     - paper-fig1 and paper-fig2: Omega (of I, and `omega_eq`), int_0^t Omega,
//!       e^{-int Omega}, Omega e^{-int Omega}, the energy, sigma_xy and the kinetic
//!       temperature;
//!     - paper-fig5-t0: sigma_xy by direct simulation, by TTCF (Eq. (28)) and by the exact
//!       Lees-Edwards response, and Omega;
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
//!     asserted, so a gate that cannot fail would fail this test. paper-fig5-t0 admits no
//!     larger step (its output interval is 0.01); its control,
//!     `paper_fig5_t0_against_another_tilt`, runs the coarse side's companion at SLOPE_TILT
//!     against the fine side's PAIRED_TILT, a difference of truncations eps/2 <d^2 sigma/ds^2>
//!     (13 paper-scale standard errors), which `stress_xy_ttcf_le`'s gate must see.
//! (c) `paper_fig2_at_the_papers_scale_interval_keeps_its_numbers`: paper-fig2 recorded every
//!     0.06 instead of every 0.03 (FIG2_SAMPLES samples, the same seed): at every kept output
//!     time t > 0, every recorded quantity (and Omega and int Omega of the information) within
//!     the same budget of the paper-scale (24,000) standard error. The values are the same
//!     numbers up to the round-off of where the steps between output times end, amplified by
//!     the chaos; the bound is 1.8e-3 of the standard error. Control: the same comparison
//!     one output time off (t against t - 0.03) fails it.
//! (d) `the_companion_tilt_is_a_scene_setting`: `output.strain_response_tilt` reaches the plan
//!     (absent: `STRAIN_RESPONSE_TILT`) and is warned about where nothing records
//!     `stress_xy_ttcf_le`.

mod common;

use common::BIAS_FRACTION;
use noneq::engine::series::Series;
use noneq::observables::Observable;
use rstest::rstest;

/// Samples per run: two of the paper scale's shared chains (`scenes::PAPER_CHAIN`, 200
/// starts each), the least a chained run takes.
const SAMPLES: u64 = 400;
/// Samples per run of paper-fig5-t5, eight chains. Its TTCF estimate's paired difference
/// has se(d) = 0.082 paper-scale standard errors at 400 samples (measured on the chains of
/// `scenes::PAPER_CHAIN_SEED`), so the noise floor NOISE_Z se(d) = 0.25 alone fills the
/// budget and the gate cannot decide. The floor is at most half the budget from
/// 400 (0.082 NOISE_Z / (BIAS_FRACTION / 2))^2 = 1550 samples on.
const FIG5_T5_SAMPLES: u64 = 1600;

/// Samples per run of (b) for the scene `name`.
fn samples_of(name: &str) -> u64 {
    if name == "paper-fig5-t5" {
        FIG5_T5_SAMPLES
    } else {
        SAMPLES
    }
}
/// The companion tilt of `stress_xy_ttcf_le` (paper-fig5-t0) in both runs of (b), instead of
/// the production `STRAIN_RESPONSE_TILT` = 1e-6. A contact event that happens on one path of
/// the pair (the sample's own and its tilted companion) and not on the other adds jump / eps
/// to the strain term with probability ~eps, and two steps meet different events, so the
/// paired difference carries a variance that grows like 1/eps: at 1e-6 it is 3.3 paper-scale
/// standard errors at 400 samples (undecidable at any affordable count), at 1e-3 a thousand
/// times less in variance.
const PAIRED_TILT: f64 = 1e-3;
/// The second tilt of (b)'s `stress_xy_ttcf_le` bound. X_LE's mean is smooth in the tilt
/// (its truncation eps/2 <d^2 sigma/ds^2> is linear in eps, tests/ttcf.rs), so the step's
/// bias is b(eps) = b0 + eps s. Bounds B1 at PAIRED_TILT and B2 here bound |s| by
/// (B1 + B2) / (SLOPE_TILT - PAIRED_TILT) and so the bias at the production tilt:
/// |b(1e-6)| <= B1 + (B1 + B2) (PAIRED_TILT - 1e-6) / (SLOPE_TILT - PAIRED_TILT)
/// ([`le_bound_at_the_production_tilt`]). A curvature r eps^2 of the bias would shift that
/// extrapolation by PAIRED_TILT SLOPE_TILT r = 1e-5 r: the step's change of a second-order
/// term of a truncation that is itself about 1.6e-4 at 1e-2 (measured 1.6e-6 at 1e-4,
/// tests/ttcf.rs), far below the budget of ~4e-6.
const SLOPE_TILT: f64 = 1e-2;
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

/// The exact Lees-Edwards estimate `stress_xy_ttcf_le`, gated apart from [`gated`]: its bound
/// at the production tilt comes from two tilts ([`le_bound_at_the_production_tilt`]).
fn exact_lees_edwards() -> (&'static str, Pick) {
    ("stress_xy_ttcf_le", |s, w| {
        column(s, w, Observable::StressXyTtcfLe)
    })
}

/// The bound on the bias of `stress_xy_ttcf_le` at the production tilt from the bounds
/// `at_paired` (PAIRED_TILT) and `at_slope` (SLOPE_TILT) of its linear dependence on the tilt.
fn le_bound_at_the_production_tilt(at_paired: f64, at_slope: f64) -> f64 {
    let production = noneq::observables::STRAIN_RESPONSE_TILT;
    at_paired + (at_paired + at_slope) * (PAIRED_TILT - production) / (SLOPE_TILT - PAIRED_TILT)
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

/// `name` as the paper scale runs it, cut to [`samples_of`], with `edit` applied to the scene.
fn paper_scale_run(name: &str, edit: impl Fn(&mut noneq::scene::Scene)) -> Run {
    let mut scene = noneq::scenes::load(name).expect("built-in");
    noneq::scenes::paper_scale(&mut scene);
    let paper_samples = scene.samples as f64;
    scene.samples = samples_of(name);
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

/// (a): the step on the paper's four scenes, fig2's stride and output interval, and nothing
/// else besides the samples and the chains; the scaled scenes are valid.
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
            "paper-fig1" | "paper-fig5-t0" | "paper-fig5-t5" => {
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
#[case::paper_fig1("paper-fig1", None, PAIRED_TILT, true)]
#[case::paper_fig2("paper-fig2", None, PAIRED_TILT, true)]
#[case::paper_fig5_t0("paper-fig5-t0", None, PAIRED_TILT, true)]
#[case::paper_fig5_t5("paper-fig5-t5", None, PAIRED_TILT, true)]
#[case::paper_fig1_at_3x_the_step("paper-fig1", Some(3.0 * noneq::scenes::PAPER_SCALE_DT), PAIRED_TILT, false)]
#[case::paper_fig5_t0_against_another_tilt("paper-fig5-t0", None, SLOPE_TILT, false)]
fn the_papers_scale_step_is_within_its_bias_budget(
    #[case] name: &str,
    #[case] dt: Option<f64>,
    #[case] tilt: f64,
    #[case] within: bool,
) {
    let paper_dt = noneq::scenes::load(name).expect("built-in").integrator.dt;
    assert_eq!(paper_dt, noneq::granular::paper::DT);
    // The scene at the paper's scale (with `dt` and the companion `tilt`) against the paper's
    // step with I of the preparation's own lattice (the exact inverse) at `fine_tilt`.
    let pair = |tilt: f64, fine_tilt: f64| {
        let coarse = paper_scale_run(name, |s| {
            with_tilt(s, tilt);
            if let Some(dt) = dt {
                s.integrator.dt = dt;
            }
        });
        let fine = paper_scale_run(name, |s| {
            with_tilt(s, fine_tilt);
            s.integrator.dt = paper_dt;
            s.integrator.information_stride = Some(1);
        });
        assert_eq!(coarse.series.len(), fine.series.len());
        (coarse, fine)
    };
    let (coarse, fine) = pair(tilt, PAIRED_TILT);
    let records_le = coarse.which.contains(&Observable::StressXyTtcfLe);
    let tilts = if records_le {
        format!(", companion tilt {tilt:e} against {PAIRED_TILT:e}")
    } else {
        String::new()
    };
    println!(
        "{name} at dt = {dt:?} (paper scale's if None) against dt = {paper_dt}{tilts}, gated:"
    );
    let mut worst = fraction_of(&coarse, &fine, &gated());
    if records_le {
        let at_paired = fraction_of(&coarse, &fine, &[exact_lees_edwards()]);
        // The control's mismatched tilts are decided by their own difference.
        let bound = if within {
            let (coarse, fine) = pair(SLOPE_TILT, SLOPE_TILT);
            println!(" at the tilt {SLOPE_TILT:e}:");
            let at_slope = fraction_of(&coarse, &fine, &[exact_lees_edwards()]);
            let production = le_bound_at_the_production_tilt(at_paired, at_slope);
            println!(" stress_xy_ttcf_le at the production tilt: at most {production:.3}");
            production
        } else {
            at_paired
        };
        worst = worst.max(bound);
    }
    println!(" printed only:");
    fraction_of(&coarse, &fine, &printed());
    if within {
        assert!(worst < BIAS_FRACTION, "{name}: {worst:.3}");
    } else {
        assert!(worst > BIAS_FRACTION, "control {name}: {worst:.3}");
    }
}

/// Sets the companion tilt of a scene that records `stress_xy_ttcf_le`.
fn with_tilt(scene: &mut noneq::scene::Scene, tilt: f64) {
    if scene
        .output
        .observables
        .contains(&Observable::StressXyTtcfLe)
    {
        scene.output.strain_response_tilt = Some(tilt);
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

/// (d): the companion tilt of `stress_xy_ttcf_le` is a scene setting: absent, the production
/// `STRAIN_RESPONSE_TILT`; set, the plan's; set where nothing records `stress_xy_ttcf_le`, a
/// warning (it has no companion path to tilt). That (b) runs at the tilt it sets is its
/// control `paper_fig5_t0_against_another_tilt`.
#[test]
fn the_companion_tilt_is_a_scene_setting() {
    let mut t0 = noneq::scenes::load("paper-fig5-t0").expect("built-in");
    let field = "output.strain_response_tilt";
    let plan = t0.plan().expect("valid");
    assert_eq!(
        plan.strain_response_tilt,
        noneq::observables::STRAIN_RESPONSE_TILT
    );
    t0.output.strain_response_tilt = Some(PAIRED_TILT);
    let plan = t0.plan().expect("valid");
    assert_eq!(plan.strain_response_tilt, PAIRED_TILT);
    assert!(plan.warnings.iter().all(|w| w.field != field));
    let mut fig1 = noneq::scenes::load("paper-fig1").expect("built-in");
    fig1.output.strain_response_tilt = Some(PAIRED_TILT);
    let plan = fig1.plan().expect("valid");
    assert!(plan.warnings.iter().any(|w| w.field == field));
}
