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
//!   error sqrt(se^2 + se_ref^2) (BAR is not a per-sample mean, so no paired error).
//!
//! A row reports, per quantity, the largest |difference| over the output times, with its
//! se and its time. The measured order between consecutive steps of one integrator is
//! ln(e1/e2) / ln(dt1/dt2). The run time is the wall time of the run on one worker thread
//! (the CPU time of the run, up to the machine's load). Output: DIR/work_precision.json,
//! DIR/work_precision.md (also printed) and the figure DIR/work_precision.svg/png
//! (`figures::work_precision`).

use super::io::{ensure_dir, load_scene, write_text, CliError};
use noneq::engine::dispatch::Observers;
use noneq::engine::reducer::ShardSpec;
use noneq::engine::series::Series;
use noneq::observables::Observable;
use noneq::plan::Plan;
use noneq::scene::{IntegratorKind, Scene};
use noneq::shards::{merge_shards, run_shard};
use noneq::stats::tail::hill_tail_index;
use serde::Serialize;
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

/// One measured run.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// `leapfrog` or `rk4`.
    pub integrator: String,
    /// Step.
    pub dt: f64,
    /// Run time on one thread, seconds.
    pub cpu_seconds: f64,
    /// Error of <Omega(t)>.
    pub mean_omega: Option<ErrorAt>,
    /// Error of S(t) = <int_0^t Omega>.
    pub entropy: Option<ErrorAt>,
    /// Error of Delta F(t) = -ln <e^{-int_0^t Omega}>.
    pub free_energy: Option<ErrorAt>,
    /// Error of <sigma_xy(t)>.
    pub stress_xy: Option<ErrorAt>,
    /// Error of BAR's Delta F(T) (scenes with the conjugate companion run).
    pub bar: Option<ErrorAt>,
}

impl Row {
    /// The quantities in table order, with their names.
    pub fn quantities(&self) -> [(&'static str, Option<ErrorAt>); 5] {
        [
            ("<Omega(t)>", self.mean_omega),
            ("S(t)", self.entropy),
            ("Delta F(t)", self.free_energy),
            ("<sigma_xy(t)>", self.stress_xy),
            ("Delta F(T) by BAR", self.bar),
        ]
    }
}

/// The measured order between two rows of one integrator.
#[derive(Debug, Clone, Serialize)]
struct Order {
    integrator: String,
    dt: (f64, f64),
    mean_omega: Option<f64>,
    entropy: Option<f64>,
    free_energy: Option<f64>,
    stress_xy: Option<f64>,
    bar: Option<f64>,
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

/// One run: every sample's series, BAR's Delta F (value, se) if the scene has the conjugate
/// companion run, and the time taken.
struct Measured {
    series: Vec<Series>,
    bar: Option<(f64, f64)>,
    seconds: f64,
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
    let observers = Observers {
        sample: &keep,
        ..Observers::NONE
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let started = std::time::Instant::now();
    let shard = pool.install(|| run_shard(&s, ShardSpec::WHOLE, &observers))?;
    let seconds = started.elapsed().as_secs_f64();
    let bar = merge_shards(&[shard])?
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
        bar,
        seconds,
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

/// The errors of `runs` against `reference`, at the output times `times`.
fn compare(
    runs: &[Series],
    reference: &[Series],
    times: &[f64],
    stress: Option<usize>,
) -> [Option<ErrorAt>; 4] {
    let paired = |get: &dyn Fn(&Series, usize) -> f64, k: usize| {
        let d: Vec<f64> = runs
            .iter()
            .zip(reference)
            .map(|(a, b)| get(a, k) - get(b, k))
            .collect();
        mean_se(&d)
    };
    let tracked = runs.first().is_some_and(|s| !s.int_omega.is_empty());
    let mean_omega = tracked
        .then(|| worst(times, |k| paired(&|s, k| s.omega[k], k)))
        .flatten();
    let entropy = tracked
        .then(|| worst(times, |k| paired(&|s, k| s.int_omega[k], k)))
        .flatten();
    let free_energy = tracked
        .then(|| {
            worst(times, |k| {
                let w = |s: &[Series]| -> Vec<f64> {
                    s.iter().map(|x| (-x.int_omega[k]).exp()).collect()
                };
                let finite_variance = |s: &[Series]| {
                    let log_w: Vec<f64> = s.iter().map(|x| -x.int_omega[k]).collect();
                    hill_tail_index(&log_w).second_moment_finite()
                };
                if !(finite_variance(runs) && finite_variance(reference)) {
                    // Heavy-tailed weights: the delta-method error is not valid (the gates
                    // are Inconclusive there), so this time is not compared.
                    return (f64::NAN, f64::NAN);
                }
                let (a, b) = (w(runs), w(reference));
                let (ma, mb) = (mean_se(&a).0, mean_se(&b).0);
                let delta: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x / ma - y / mb).collect();
                (-ma.ln() + mb.ln(), mean_se(&delta).1)
            })
        })
        .flatten();
    let stress_xy = stress.and_then(|j| worst(times, |k| paired(&|s, k| s.values[j][k], k)));
    [mean_omega, entropy, free_energy, stress_xy]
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

/// The markdown table of the rows and orders.
fn table(out: &Output) -> String {
    let mut s = format!(
        "work-precision of `{}`: {} samples, seed {}, reference {} dt = {} ({:.2} s)\n\n`{}`\n\n",
        out.scene,
        out.samples,
        out.seed,
        out.reference.integrator,
        out.reference.dt,
        out.reference.cpu_seconds,
        out.command
    );
    s += "| integrator | dt | CPU s | <Omega(t)> | S(t) | Delta F(t) | <sigma_xy(t)> | Delta F(T) by BAR |\n|---|---|---|---|---|---|---|---|\n";
    for r in &out.rows {
        let cells: Vec<String> = r.quantities().iter().map(|q| cell(q.1)).collect();
        s += &format!(
            "| {} | {} | {:.3} | {} |\n",
            r.integrator,
            r.dt,
            r.cpu_seconds,
            cells.join(" | ")
        );
    }
    s += "\nmeasured order ln(e1/e2)/ln(dt1/dt2):\n\n| integrator | dt1 -> dt2 | <Omega(t)> | S(t) | Delta F(t) | <sigma_xy(t)> | Delta F(T) by BAR |\n|---|---|---|---|---|---|---|\n";
    let f = |x: Option<f64>| x.map_or("-".into(), |v| format!("{v:.2}"));
    for o in &out.orders {
        s += &format!(
            "| {} | {} -> {} | {} | {} | {} | {} | {} |\n",
            o.integrator,
            o.dt.0,
            o.dt.1,
            f(o.mean_omega),
            f(o.entropy),
            f(o.free_energy),
            f(o.stress_xy),
            f(o.bar)
        );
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
    let stress = scene
        .output
        .observables
        .iter()
        .position(|o| *o == Observable::StressXy);
    let plan = Plan::from_scene(&scene)?;
    let times = plan.times;
    let reference = run(&scene, kind(&ref_name)?, ref_dt)?;
    let end = times.last().copied().unwrap_or(0.0);
    let mut rows = Vec::new();
    for (name, k) in &kinds {
        for &dt in &a.dt {
            let m = run(&scene, *k, dt)?;
            let [mean_omega, entropy, free_energy, stress_xy] =
                compare(&m.series, &reference.series, &times, stress);
            let bar = m.bar.zip(reference.bar).map(|(b, r)| ErrorAt {
                error: (b.0 - r.0).abs(),
                std_error: b.1.hypot(r.1),
                t: end,
            });
            eprintln!("{name} dt = {dt}: {:.3} s", m.seconds);
            rows.push(Row {
                integrator: name.clone(),
                dt,
                cpu_seconds: m.seconds,
                mean_omega,
                entropy,
                free_energy,
                stress_xy,
                bar,
            });
        }
    }
    let orders = rows
        .windows(2)
        .filter(|w| w[0].integrator == w[1].integrator)
        .map(|w| {
            let dt = (w[0].dt, w[1].dt);
            Order {
                integrator: w[0].integrator.clone(),
                dt,
                mean_omega: order(w[0].mean_omega, w[1].mean_omega, dt),
                entropy: order(w[0].entropy, w[1].entropy, dt),
                free_energy: order(w[0].free_energy, w[1].free_energy, dt),
                stress_xy: order(w[0].stress_xy, w[1].stress_xy, dt),
                bar: order(w[0].bar, w[1].bar, dt),
            }
        })
        .collect();
    let list = |v: &[String]| v.join(",");
    let out = Output {
        scene: scene.name.clone(),
        samples: scene.samples,
        seed: scene.seed,
        reference: Row {
            integrator: ref_name.clone(),
            dt: ref_dt,
            cpu_seconds: reference.seconds,
            mean_omega: None,
            entropy: None,
            free_energy: None,
            stress_xy: None,
            bar: None,
        },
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
    super::figures::draw(
        &a.out,
        &super::figures::work_precision(&out.scene, &out.rows),
    )?;
    Ok(())
}
