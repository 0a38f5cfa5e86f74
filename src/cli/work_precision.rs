//! `noneq work-precision SCENE`: run time against error. The scene is run through the one
//! engine (`noneq::shards::run_shard`) once per integrator and step, and once more at a
//! reference (by default RK4 at a quarter of the smallest step). Every run uses the scene's
//! seed, so sample i starts from the same point in every run (common random numbers). The
//! difference of a run's estimate from the reference's, sample by sample, is then the
//! discretisation error of that estimate, with a paired error bar.
//!
//! Quantities, at every output time t (docs/physics.md 3.1-3.3):
//! - <Omega(t)> and S(t) = <int_0^t Omega>: mean of the paired differences d_i, and
//!   se = sd(d) / sqrt(n);
//! - Delta F(t) = -ln <e^{-int_0^t Omega}> (the plain exponential average): the difference of
//!   the two estimates, with the delta-method paired error sd(w_i / <w> - w_i^ref / <w^ref>) /
//!   sqrt(n), w = e^{-int Omega}, compared only at the times where the Hill tail index of both
//!   sets of weights exceeds 2 (a finite variance: elsewhere the error is not valid);
//! - <sigma_xy(t)> (if the scene records `stress_xy`): as <Omega>;
//! - Delta F(T) by BAR with the conjugate companion run (scenes with `analysis.conjugate`),
//!   the other estimator choice: the difference of the two BAR estimates with the unpaired
//!   error sqrt(se^2 + se_ref^2) (BAR is not a per-sample mean, so no paired error);
//! - <sigma_xy(t)> by TTCF (if the scene records `stress_xy_ttcf` or `stress_xy_ttcf_le`, the
//!   per-sample estimates X(t) of Eq. (28), docs/physics.md 3.6): as <Omega>, against the
//!   reference's own TTCF estimate.
//!
//! A row reports, per quantity, the largest |difference| over the output times, with its
//! se and its time. The measured order between consecutive steps of one integrator is
//! ln(e1/e2) / ln(dt1/dt2).
//!
//! DS against TTCF. The direct average of `stress_xy` and the TTCF estimates of <sigma_xy(t)>
//! come from the same paths of the same run, so they cost the same (`stress_xy_ttcf_le` adds
//! its tilted companion path to the run of every estimator). What separates them is
//! the statistical error: per estimator and row the command reports its standard error at
//! the run's sample count (the engine's, over the statistical units), the largest over the
//! output times and at the end of the run, and the variance-time product se^2 x run s of
//! that largest se. The run time needed for a target error eps is that product / eps^2,
//! and the smaller product is the better estimator per CPU second.
//!
//! What is timed. Every run goes on one worker thread, timed in that thread's CPU time
//! (`noneq::cpu_time`: on the shared machine wall time would count other jobs' time slices):
//! `run s` includes the preparation of every start (for the
//! paper's scenes the 4000-sweep Metropolis start, which dominates at coarse steps). The
//! starts are the same in every run (same seed); `start s` is the CPU time of their
//! preparation within the same run, summed over the samples from the engine's per-start
//! clock (`Observers::start_done`: the forward start and, with the conjugate companion run,
//! the reverse one). `dynamics s` = run s - start s is the dynamics and the observables of
//! the paths, which is what distinguishes integrators and steps; the figure plots the
//! errors against it. Repeated timings of the same run differ by a few hundredths of a
//! second (the other core's load), so differences of dynamics s below that are not
//! resolved.
//!
//! Output: DIR/work_precision.json, DIR/work_precision.md (also printed) and the figure
//! DIR/work_precision.svg/png (`figures::work_precision`).

use super::io::{ensure_dir, load_scene, write_text, CliError};
use noneq::cpu_time::thread_cpu_seconds;
use noneq::engine::dispatch::Observers;
use noneq::engine::reducer::ShardSpec;
use noneq::engine::series::Series;
use noneq::observables::Observable;
use noneq::plan::Plan;
use noneq::results::ObservableSeries;
use noneq::scene::{IntegratorKind, Scene};
use noneq::shards::{merge_shards, run_shard};
use noneq::stats::tail::hill_tail_index;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;

/// Arguments of `noneq work-precision`.
#[derive(clap::Args)]
pub struct WorkPrecisionArgs {
    /// Built-in scene name or scene file.
    scene: String,
    /// Steps to measure (comma-separated).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0.01,0.005,0.0025,0.001,0.0005"
    )]
    dt: Vec<f64>,
    /// Integrators to measure (comma-separated: leapfrog, rk4).
    #[arg(long, value_delimiter = ',', default_value = "leapfrog,rk4")]
    integrators: Vec<String>,
    /// Samples per run (the same starts in every run).
    #[arg(long, default_value_t = 64)]
    samples: u64,
    /// The converged reference, INTEGRATOR:DT (default: rk4 at a quarter of the smallest
    /// step).
    #[arg(long)]
    reference: Option<String>,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

/// The error of one estimate against the reference.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ErrorAt {
    /// Largest |estimate - reference| over the output times.
    pub error: f64,
    /// Its paired standard error.
    pub std_error: f64,
    /// The output time where it is largest.
    pub t: f64,
}

/// The statistical error of one estimator of <sigma_xy(t)> in one run.
#[derive(Debug, Clone, Serialize)]
pub struct Statistical {
    /// The observable: `stress_xy` (direct simulation), `stress_xy_ttcf` or
    /// `stress_xy_ttcf_le` (TTCF, Eq. (28)).
    pub observable: String,
    /// The largest standard error of its mean over the output times, at the run's samples.
    pub std_error: f64,
    /// The output time where it is largest.
    pub t: f64,
    /// Its standard error at the end of the run.
    pub std_error_end: f64,
    /// std_error^2 x the run time: the run time needed for a standard error of 1.
    pub variance_time: f64,
}

/// One measured run.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// `leapfrog` or `rk4`.
    pub integrator: String,
    /// Step.
    pub dt: f64,
    /// CPU time of the run on one thread, seconds, the starts included.
    pub cpu_seconds: f64,
    /// CPU time of the preparation of the starts within the run (`Observers::start_done`).
    pub start_seconds: f64,
    /// The run time without the starts, `cpu_seconds` - `start_seconds`.
    pub dynamics_seconds: f64,
    /// Error of <Omega(t)>.
    pub mean_omega: Option<ErrorAt>,
    /// Error of S(t) = <int_0^t Omega>.
    pub entropy: Option<ErrorAt>,
    /// Error of Delta F(t) = -ln <e^{-int_0^t Omega}>.
    pub free_energy: Option<ErrorAt>,
    /// Error of <sigma_xy(t)> by direct simulation.
    pub stress_xy: Option<ErrorAt>,
    /// Error of <sigma_xy(t)> by TTCF (`stress_xy_ttcf`).
    pub stress_xy_ttcf: Option<ErrorAt>,
    /// Error of <sigma_xy(t)> by the Lees-Edwards TTCF (`stress_xy_ttcf_le`).
    pub stress_xy_ttcf_le: Option<ErrorAt>,
    /// Error of BAR's Delta F(T) (scenes with the conjugate companion run).
    pub bar: Option<ErrorAt>,
    /// The statistical errors of the estimators of <sigma_xy(t)> the scene records.
    pub statistical: Vec<Statistical>,
}

impl Row {
    /// The quantities in table order: JSON key, name, error.
    pub fn quantities(&self) -> [(&'static str, &'static str, Option<ErrorAt>); 7] {
        [
            ("mean_omega", "<Omega(t)>", self.mean_omega),
            ("entropy", "S(t)", self.entropy),
            ("free_energy", "Delta F(t)", self.free_energy),
            ("stress_xy", "<sigma_xy(t)>", self.stress_xy),
            (
                "stress_xy_ttcf",
                "<sigma_xy(t)> by TTCF",
                self.stress_xy_ttcf,
            ),
            (
                "stress_xy_ttcf_le",
                "<sigma_xy(t)> by LE TTCF",
                self.stress_xy_ttcf_le,
            ),
            ("bar", "Delta F(T) by BAR", self.bar),
        ]
    }
}

/// The measured order between two rows of one integrator, per quantity (keyed as in
/// [`Row::quantities`]).
#[derive(Debug, Clone, Serialize)]
struct Order {
    integrator: String,
    dt: (f64, f64),
    #[serde(flatten)]
    by_quantity: BTreeMap<&'static str, Option<f64>>,
}

#[derive(Serialize)]
struct Output {
    scene: String,
    samples: u64,
    seed: u64,
    reference: Row,
    rows: Vec<Row>,
    orders: Vec<Order>,
    command: String,
}

fn kind(name: &str) -> Result<IntegratorKind, CliError> {
    match name {
        "leapfrog" => Ok(IntegratorKind::Leapfrog),
        "rk4" => Ok(IntegratorKind::Rk4),
        _ => Err(format!("--integrators: `{name}` is not an integrator (leapfrog, rk4)").into()),
    }
}

/// One run: every sample's series, the engine's statistics per observable, BAR's Delta F
/// (value, se) if the scene has the conjugate companion run, the time taken and the part
/// of it that prepared the starts.
struct Measured {
    series: Vec<Series>,
    observables: BTreeMap<String, ObservableSeries>,
    bar: Option<(f64, f64)>,
    seconds: f64,
    start_seconds: f64,
}

/// Run `scene` at `integrator`, `dt`, on one thread.
fn run(scene: &Scene, integrator: IntegratorKind, dt: f64) -> Result<Measured, CliError> {
    let mut s = scene.clone();
    s.integrator.kind = integrator;
    s.integrator.dt = dt;
    Plan::from_scene(&s)?;
    let kept: Mutex<Vec<Option<Series>>> = Mutex::new(vec![None; s.samples as usize]);
    let keep = |i: u64, series: &Series| {
        kept.lock().expect("no panics while holding it")[i as usize] = Some(series.clone());
    };
    let start_seconds = Mutex::new(0.0);
    let started = |_: u64, seconds: f64| {
        *start_seconds.lock().expect("no panics while holding it") += seconds;
    };
    let observers = Observers {
        sample: &keep,
        start_done: Some(&started),
        ..Observers::NONE
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    // The pool's one worker runs every sample: its CPU time is the run's.
    let (shard, seconds) = pool.install(|| {
        let started = thread_cpu_seconds();
        let shard = run_shard(&s, ShardSpec::WHOLE, &observers);
        (shard, thread_cpu_seconds() - started)
    });
    let shard = shard?;
    let merged = merge_shards(&[shard])?;
    let bar = merged
        .crooks
        .and_then(|c| Some((c.bar.value, c.bar.std_error?)));
    let series = kept
        .into_inner()
        .expect("no panics while holding it")
        .into_iter()
        .map(|x| x.expect("every sample reported"))
        .collect();
    Ok(Measured {
        series,
        observables: merged.observables,
        bar,
        seconds,
        start_seconds: start_seconds
            .into_inner()
            .expect("no panics while holding it"),
    })
}

/// Mean and standard error of `d`.
fn mean_se(d: &[f64]) -> (f64, f64) {
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (mean, (var / n).sqrt())
}

/// The largest |difference| over the output times; `diff(k)` is the difference and its se
/// at output time k.
fn worst(times: &[f64], diff: impl Fn(usize) -> (f64, f64)) -> Option<ErrorAt> {
    times
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let (error, std_error) = diff(k);
            ErrorAt {
                error: error.abs(),
                std_error,
                t,
            }
        })
        .filter(|e| e.error.is_finite())
        .max_by(|a, b| a.error.total_cmp(&b.error))
}

/// The paired difference of `get` between `runs` and `reference`: mean and se of the
/// per-sample differences.
fn paired(runs: &[Series], reference: &[Series], get: impl Fn(&Series) -> f64) -> (f64, f64) {
    let d: Vec<f64> = runs
        .iter()
        .zip(reference)
        .map(|(a, b)| get(a) - get(b))
        .collect();
    mean_se(&d)
}

/// The errors of <Omega(t)>, S(t) and Delta F(t) of `runs` against `reference`, at the
/// output times `times` (`None` for scenes that do not track the information).
fn compare(runs: &[Series], reference: &[Series], times: &[f64]) -> [Option<ErrorAt>; 3] {
    if runs.first().is_none_or(|s| s.int_omega.is_empty()) {
        return [None; 3];
    }
    let mean_omega = worst(times, |k| paired(runs, reference, |s| s.omega[k]));
    let entropy = worst(times, |k| paired(runs, reference, |s| s.int_omega[k]));
    let free_energy = worst(times, |k| {
        let w = |s: &[Series]| -> Vec<f64> { s.iter().map(|x| (-x.int_omega[k]).exp()).collect() };
        let finite_variance = |s: &[Series]| {
            let log_w: Vec<f64> = s.iter().map(|x| -x.int_omega[k]).collect();
            hill_tail_index(&log_w).second_moment_finite()
        };
        if !(finite_variance(runs) && finite_variance(reference)) {
            // Heavy-tailed weights: the delta-method error is not valid (the gates are
            // Inconclusive there), so this time is not compared.
            return (f64::NAN, f64::NAN);
        }
        let (a, b) = (w(runs), w(reference));
        let (ma, mb) = (mean_se(&a).0, mean_se(&b).0);
        let delta: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x / ma - y / mb).collect();
        (-ma.ln() + mb.ln(), mean_se(&delta).1)
    });
    [mean_omega, entropy, free_energy]
}

/// The estimators of <sigma_xy(t)> the scene records: direct simulation and the TTCF
/// estimates, with their columns in the series.
fn stress_estimators(scene: &Scene) -> Vec<(Observable, usize)> {
    scene
        .output
        .observables
        .iter()
        .enumerate()
        .filter(|(_, o)| **o == Observable::StressXy || o.ttcf_of() == Some(Observable::StressXy))
        .map(|(j, o)| (*o, j))
        .collect()
}

/// The statistical error of estimator `o` in run `m` (the engine's standard error).
fn statistical(o: Observable, m: &Measured, times: &[f64]) -> Option<Statistical> {
    let se = &m.observables.get(&o.name())?.std_error;
    let (t, std_error) = times
        .iter()
        .zip(se)
        .filter_map(|(t, e)| Some((*t, (*e)?)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    Some(Statistical {
        observable: o.name(),
        std_error,
        t,
        std_error_end: se.last().copied().flatten()?,
        variance_time: std_error.powi(2) * m.seconds,
    })
}

/// ln(e1/e2) / ln(dt1/dt2) where both errors exist.
fn order(a: Option<ErrorAt>, b: Option<ErrorAt>, dt: (f64, f64)) -> Option<f64> {
    let (a, b) = (a?, b?);
    Some((a.error / b.error).ln() / (dt.0 / dt.1).ln())
}

fn cell(e: Option<ErrorAt>) -> String {
    e.map_or("-".into(), |e| {
        format!("{:.2e} ± {:.1e} (t = {:.2})", e.error, e.std_error, e.t)
    })
}

/// The markdown tables of the rows, orders and estimators. A quantity no row has is left
/// out.
fn table(out: &Output) -> String {
    let mut s = format!(
        "work-precision of `{}`: {} samples, seed {}, reference {} dt = {} ({:.2} s); CPU seconds on one thread, start s = the preparation of the starts within the run\n\n`{}`\n\n",
        out.scene,
        out.samples,
        out.seed,
        out.reference.integrator,
        out.reference.dt,
        out.reference.cpu_seconds,
        out.command
    );
    let shown: Vec<usize> = (0..7)
        .filter(|&q| out.rows.iter().any(|r| r.quantities()[q].2.is_some()))
        .collect();
    let names = |r: &Row| -> Vec<String> {
        shown
            .iter()
            .map(|&q| r.quantities()[q].1.to_string())
            .collect()
    };
    let header = out.rows.first().map(names).unwrap_or_default();
    let rule = |n: usize| vec!["---"; n].join("|");
    s += &format!(
        "| integrator | dt | run s | start s | dynamics s | {} |\n|{}|\n",
        header.join(" | "),
        rule(5 + header.len())
    );
    for r in &out.rows {
        let q = r.quantities();
        let cells: Vec<String> = shown.iter().map(|&k| cell(q[k].2)).collect();
        s += &format!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {} |\n",
            r.integrator,
            r.dt,
            r.cpu_seconds,
            r.start_seconds,
            r.dynamics_seconds,
            cells.join(" | ")
        );
    }
    s += &format!(
        "\nmeasured order ln(e1/e2)/ln(dt1/dt2):\n\n| integrator | dt1 -> dt2 | {} |\n|{}|\n",
        header.join(" | "),
        rule(2 + header.len())
    );
    let keys: Vec<&str> = out
        .rows
        .first()
        .map(|r| shown.iter().map(|&q| r.quantities()[q].0).collect())
        .unwrap_or_default();
    for o in &out.orders {
        let cells: Vec<String> = keys
            .iter()
            .map(|k| o.by_quantity[k].map_or("-".into(), |v| format!("{v:.2}")))
            .collect();
        s += &format!(
            "| {} | {} -> {} | {} |\n",
            o.integrator,
            o.dt.0,
            o.dt.1,
            cells.join(" | ")
        );
    }
    if out.rows.iter().any(|r| !r.statistical.is_empty()) {
        s += "\nestimators of <sigma_xy(t)>, all from the same paths of each run (same cost): discretisation error against the reference's same estimator (largest over t), statistical se at the run's samples (largest over t, and at the end), se^2 x run s:\n\n| integrator | dt | run s | estimator | discretisation error | statistical se | se at the end | se^2 x run s |\n|---|---|---|---|---|---|---|---|\n";
        for r in &out.rows {
            for st in &r.statistical {
                let error = r
                    .quantities()
                    .iter()
                    .find(|q| q.0 == st.observable)
                    .and_then(|q| q.2);
                s += &format!(
                    "| {} | {} | {:.3} | {} | {} | {:.2e} (t = {:.2}) | {:.2e} | {:.2e} |\n",
                    r.integrator,
                    r.dt,
                    r.cpu_seconds,
                    st.observable,
                    cell(error),
                    st.std_error,
                    st.t,
                    st.std_error_end,
                    st.variance_time
                );
            }
        }
    }
    s
}

/// Run the command.
pub fn run_command(a: &WorkPrecisionArgs) -> Result<(), CliError> {
    let mut scene = load_scene(&a.scene)?;
    if a.samples < 2 {
        return Err("--samples: need >= 2 for a paired error bar".into());
    }
    scene.samples = a.samples;
    if a.dt.is_empty() || a.dt.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
        return Err("--dt: need positive steps, e.g. 0.01,0.005".into());
    }
    let kinds = a
        .integrators
        .iter()
        .map(|n| kind(n).map(|k| (n.clone(), k)))
        .collect::<Result<Vec<_>, _>>()?;
    let smallest = a.dt.iter().copied().fold(f64::INFINITY, f64::min);
    let (ref_name, ref_dt) = match &a.reference {
        None => ("rk4".to_string(), smallest / 4.0),
        Some(r) => {
            let bad = || format!("--reference: `{r}` is not INTEGRATOR:DT, e.g. rk4:0.0001");
            let (n, d) = r.split_once(':').ok_or_else(bad)?;
            let d: f64 = d.parse().map_err(|_| bad())?;
            (n.to_string(), d)
        }
    };
    ensure_dir(&a.out)?;
    let stress = stress_estimators(&scene);
    let plan = Plan::from_scene(&scene)?;
    let times = plan.times;
    let reference = run(&scene, kind(&ref_name)?, ref_dt)?;
    let end = times.last().copied().unwrap_or(0.0);
    let row = |name: &str, dt: f64, m: &Measured, against: Option<&Measured>| {
        let [mean_omega, entropy, free_energy] =
            against.map_or([None; 3], |r| compare(&m.series, &r.series, &times));
        let sigma = |o: Observable| {
            let (_, j) = stress.iter().find(|e| e.0 == o)?;
            let r = against?;
            worst(&times, |k| {
                paired(&m.series, &r.series, |s| s.values[*j][k])
            })
        };
        let bar = against
            .and_then(|r| m.bar.zip(r.bar))
            .map(|(b, r)| ErrorAt {
                error: (b.0 - r.0).abs(),
                std_error: b.1.hypot(r.1),
                t: end,
            });
        Row {
            integrator: name.to_string(),
            dt,
            cpu_seconds: m.seconds,
            start_seconds: m.start_seconds,
            dynamics_seconds: m.seconds - m.start_seconds,
            mean_omega,
            entropy,
            free_energy,
            stress_xy: sigma(Observable::StressXy),
            stress_xy_ttcf: sigma(Observable::StressXyTtcf),
            stress_xy_ttcf_le: sigma(Observable::StressXyTtcfLe),
            bar,
            statistical: stress
                .iter()
                .filter_map(|(o, _)| statistical(*o, m, &times))
                .collect(),
        }
    };
    let mut rows = Vec::new();
    for (name, k) in &kinds {
        for &dt in &a.dt {
            let m = run(&scene, *k, dt)?;
            eprintln!(
                "{name} dt = {dt}: {:.3} s, the starts {:.3} s",
                m.seconds, m.start_seconds
            );
            rows.push(row(name, dt, &m, Some(&reference)));
        }
    }
    let orders = rows
        .windows(2)
        .filter(|w| w[0].integrator == w[1].integrator)
        .map(|w| {
            let dt = (w[0].dt, w[1].dt);
            let (q0, q1) = (w[0].quantities(), w[1].quantities());
            Order {
                integrator: w[0].integrator.clone(),
                dt,
                by_quantity: q0
                    .iter()
                    .zip(&q1)
                    .map(|(a, b)| (a.0, order(a.2, b.2, dt)))
                    .collect(),
            }
        })
        .collect();
    let list = |v: &[String]| v.join(",");
    let out = Output {
        scene: scene.name.clone(),
        samples: scene.samples,
        seed: scene.seed,
        reference: row(&ref_name, ref_dt, &reference, None),
        rows,
        orders,
        command: format!(
            "noneq work-precision {} --dt {} --integrators {} --samples {} --reference {ref_name}:{ref_dt}",
            a.scene,
            list(&a.dt.iter().map(f64::to_string).collect::<Vec<_>>()),
            list(&a.integrators),
            a.samples
        ),
    };
    let md = table(&out);
    print!("{md}");
    write_text(&a.out.join("work_precision.md"), &md)?;
    write_text(
        &a.out.join("work_precision.json"),
        &serde_json::to_string_pretty(&out)?,
    )?;
    let figure = super::figures::work_precision(&out.scene, &out.rows);
    if figure.panels.is_empty() {
        // One step per integrator: no curve to draw (an empty figure is not an image).
        eprintln!("no figure: a curve needs two steps of one integrator");
    } else {
        super::figures::draw(&a.out, &figure)?;
    }
    Ok(())
}
