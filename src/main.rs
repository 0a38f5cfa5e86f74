//! The `noneq` command line: the library's engine with files and a progress bar around it.

mod cli;

use clap::{Parser, Subcommand};
use cli::checkpoint::Checkpoint;
use cli::io::{
    ensure_dir, load_scene, read_shards, write_results, write_shard, write_text, CliError,
};
use cli::samples::SampleWriter;
use indicatif::{ProgressBar, ProgressStyle};
use noneq::engine::dispatch::Observers;
use noneq::engine::reducer::ShardSpec;
use noneq::ensemble::granular::MetropolisParams;
use noneq::plan::Plan;
use noneq::scene::{PreparationSpec, Scene, SystemSpec};
use noneq::shards::{merge_shards, run_shard};
use noneq::{report, scenes};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "noneq",
    version,
    about = "Verification harness for the nonequilibrium identities of dissipative particles"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the built-in scenes.
    Scenes,
    /// Print a built-in scene's JSON (a starting point for your own scene file).
    Show {
        /// Built-in scene name.
        name: String,
    },
    /// Run a scene (built-in name or JSON file) and write DIR/results.json.
    Run {
        /// Built-in scene name or path to a scene file.
        scene: String,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Override the number of samples (a whole number >= 1).
        #[arg(long, allow_hyphen_values = true, value_parser = parse_samples)]
        samples: Option<u64>,
        /// Override the seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Run only shard i of n (0 <= i < n) and write DIR/shard-i-of-n.json; combine the
        /// shards with `noneq merge`.
        #[arg(long, value_name = "i/n")]
        shard: Option<ShardSpec>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Complete an interrupted run from its checkpoint in DIR (same scene, overrides and
        /// shard), bitwise equal to an uninterrupted run.
        #[arg(long)]
        resume: bool,
        /// `paper`: one of the paper's scenes as `noneq reproduce --scale paper` runs it (the
        /// paper's sample count, the shared Metropolis chains of its starts, and the step,
        /// output interval and information stride of `scenes::paper_scale_of`, each printed
        /// where it changes the scene), before `--samples`, `--seed` and `--dt`; with
        /// `--shard`, a part of the paper's run.
        #[arg(long, value_enum, default_value_t = Scale::Default)]
        scale: Scale,
        /// Override the integrator's step `integrator.dt` (after `--scale`: `--scale paper
        /// --dt 0.003` runs paper-fig1, paper-fig2 or paper-fig5-t5 at the paper's own step).
        #[arg(long, allow_hyphen_values = true)]
        dt: Option<f64>,
    },
    /// Combine the shard files of one run (files, or directories holding shard-*.json)
    /// into DIR/results.json, bitwise equal to the single run.
    Merge {
        /// Shard files or directories.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run every built-in scene at its default scale; write DIR/SCENE/results.json, the
    /// strain free energy and work-precision studies, and DIR/report.md with the gates'
    /// verdicts and every figure.
    Reproduce {
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Complete the scenes an interrupted reproduce left checkpoints for.
        #[arg(long)]
        resume: bool,
        /// `default`: every scene at its file's sample count (seconds); `paper`: the paper's
        /// scenes at the paper's sample counts (hours on two cores: the projected time is
        /// printed first).
        #[arg(long, value_enum, default_value_t = Scale::Default)]
        scale: Scale,
        /// Print the projected time of each scene at `--scale` (from a pilot of at least
        /// a second per scene) and stop.
        #[arg(long)]
        project_only: bool,
    },
    /// The strain free energy ln Z(beta, s)/Z(beta, 0) of a granular scene's system by
    /// thermodynamic integration over fixed-tilt canonical ensembles, and the curvature at
    /// s = 0 by the Born + fluctuation route; writes DIR/strain_free_energy.json.
    StrainFreeEnergy(cli::strain::StrainArgs),
    /// Run time against error: the errors of <Omega(t)>, S(t), Delta F(t) and
    /// <sigma_xy(t)> against a converged reference, with common random numbers, per
    /// integrator and step; writes DIR/work_precision.json, .md and the figure.
    WorkPrecision(cli::work_precision::WorkPrecisionArgs),
}

/// The sample counts `noneq reproduce` runs the built-in scenes at.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Scale {
    /// The scene files' own counts.
    Default,
    /// The paper's counts for the paper's scenes, at the step, output interval and
    /// information stride [`scenes::paper_scale_of`] sets.
    Paper,
}

/// Samples of the first pilot run a projection is timed on: two reducer chunks, so both
/// cores work.
const PILOT_SAMPLES: u64 = 2 * noneq::engine::reducer::CHUNK_SAMPLES;

fn main() -> ExitCode {
    match execute(Cli::parse().command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `--samples`: a whole number >= 1, with a message that says so (clap would otherwise
/// read `-1` as a flag).
fn parse_samples(s: &str) -> Result<u64, String> {
    let bad = || format!("`{s}` is not a sample count: give a whole number >= 1");
    let n: u64 = s.trim().parse().map_err(|_| bad())?;
    if n == 0 {
        return Err(bad());
    }
    Ok(n)
}

/// A progress bar over `len` samples (hidden if `quiet`).
fn progress(len: u64, name: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template(
            "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} samples (eta {eta})",
        )
        .expect("static template"),
    );
    b.set_message(name.to_string());
    b
}

/// UTC date and time of `t` (ISO 8601), by the civil-from-days algorithm.
fn iso_date(t: std::time::SystemTime) -> String {
    let secs = t
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// User + system CPU seconds of this process (Linux /proc/self/stat, in clock ticks of
/// USER_HZ = 100, the value Linux exports on every common platform; `None` elsewhere).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// The record of this run, written as DIR/provenance.json (a shard's as
/// DIR/provenance-I-of-N.json).
fn provenance(started: std::time::SystemTime, wall: f64) -> noneq::results::Provenance {
    let git = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    noneq::results::Provenance {
        noneq_version: env!("CARGO_PKG_VERSION").to_string(),
        git_commit: git,
        command_line: std::env::args().collect(),
        date_utc: iso_date(started),
        threads: rayon::current_num_threads(),
        wall_seconds: wall,
        cpu_seconds: cpu_seconds(),
    }
}

/// Run `scene` (its `shard`) into `out`: results.json (or the shard file) and the
/// per-sample file if the scene asks for one, with a checkpoint of the finished chunks
/// while it runs (completed by `resume`). Returns the file written and the results. The
/// scene and the output folder are checked before any computation; a folder this call
/// created is removed again if the run fails before writing anything.
fn run_into(
    scene: &Scene,
    shard: Option<ShardSpec>,
    out: &Path,
    quiet: bool,
    resume: bool,
) -> Result<(PathBuf, Option<noneq::results::RunResult>), CliError> {
    let plan = Plan::from_scene(scene).map_err(|e| format!("scene `{}`: {e}", scene.name))?;
    for w in &plan.warnings {
        eprintln!("warning: scene `{}`: {w}", scene.name);
    }
    if let Some(s) = shard {
        noneq::shards::check_shard_count(s)?;
    }
    if resume && plan.per_sample.is_some() {
        return Err(format!(
            "scene `{}`: --resume cannot complete output.per_sample (the finished chunks' samples are not in the checkpoint); rerun without --resume",
            scene.name
        )
        .into());
    }
    let created = !out.exists();
    ensure_dir(out)?;
    let result = run_checked(scene, &plan, shard, out, quiet, resume);
    if result.is_err() && created {
        // Only removes an empty folder: nothing of the failed run is left behind.
        let _ = std::fs::remove_dir(out);
    }
    result.map_err(|e| format!("scene `{}`: {e}", scene.name).into())
}

fn run_checked(
    scene: &Scene,
    plan: &Plan,
    shard: Option<ShardSpec>,
    out: &Path,
    quiet: bool,
    resume: bool,
) -> Result<(PathBuf, Option<noneq::results::RunResult>), CliError> {
    let checkpoint = Checkpoint::open(out, scene, plan, shard, resume)?;
    let restored = checkpoint.restored(plan.samples);
    if resume {
        eprintln!(
            "{}: resuming with {restored} of {} samples done",
            scene.name,
            shard.unwrap_or(ShardSpec::WHOLE).samples(plan.samples)
        );
    }
    let result = run_observed(scene, plan, shard, out, quiet, &checkpoint);
    match &result {
        Ok(_) => checkpoint.finish()?,
        Err(e) if e.downcast_ref::<noneq::error::RunError>().is_some() => checkpoint.discard(),
        Err(_) => {} // an I/O failure: the finished work stays resumable
    }
    result
}

fn run_observed(
    scene: &Scene,
    plan: &Plan,
    shard: Option<ShardSpec>,
    out: &Path,
    quiet: bool,
    checkpoint: &Checkpoint,
) -> Result<(PathBuf, Option<noneq::results::RunResult>), CliError> {
    let spec = shard.unwrap_or(ShardSpec::WHOLE);
    let (first, _) = spec.chunks(noneq::engine::reducer::chunk_count(plan.samples));
    let first = first * noneq::engine::reducer::CHUNK_SAMPLES;
    let tag = shard.map(|s| format!("{}-of-{}", s.index(), s.count()));
    let writer = SampleWriter::create(plan, out, first, tag)
        .map_err(|e| format!("{}: {e}", out.display()))?;
    let bar = progress(spec.samples(plan.samples), &scene.name, quiet);
    let sample = |i: u64, s: &noneq::engine::series::Series| {
        if let Some(w) = &writer {
            w.push(i, s);
        }
    };
    let observers = Observers {
        chunk_done: &|k| bar.inc(k),
        sample: &sample,
        store: Some(checkpoint),
        start_done: None,
    };
    let (date, clock) = (std::time::SystemTime::now(), std::time::Instant::now());
    let r = run_shard(scene, spec, &observers)?;
    bar.finish_and_clear();
    let record = provenance(date, clock.elapsed().as_secs_f64());
    write_text(
        &out.join(match shard {
            Some(s) => format!("provenance-{}-of-{}.json", s.index(), s.count()),
            None => "provenance.json".into(),
        }),
        &serde_json::to_string_pretty(&record)?,
    )?;
    if let Some(w) = writer {
        eprintln!("per-sample values: {}", w.finish()?.display());
    }
    Ok(match shard {
        Some(_) => (write_shard(out, &r)?, None),
        None => {
            let result = merge_shards(&[r]).expect("a single whole shard always merges");
            (write_results(out, &result)?, Some(result))
        }
    })
}

/// The built-in scenes at `scale`; at the paper's, each change besides the samples and the
/// chains is printed (`--scale paper: SCENE: FIELD OLD -> NEW`).
fn scaled_scenes(scale: Scale) -> Vec<Scene> {
    let mut all = scenes::builtin();
    if scale == Scale::Paper {
        for s in &mut all {
            let file = s.clone();
            scenes::paper_scale(s);
            for (field, change) in paper_scale_changes(&file, s) {
                eprintln!("--scale paper: {}: {field} {change}", s.name);
            }
        }
    }
    all
}

/// Room of the start store `noneq reproduce` keeps its scenes' starts in: the paper
/// scale's 800,000 starts of 18 particles count 0.45 GB (0.35 GB of positions, 0.11 GB of
/// keys and statistics; the map's own nodes come on top).
const START_STORE_BYTES: usize = 1 << 30;

/// Wall seconds a projection's pilot runs at least: it doubles its samples (from
/// [`PILOT_SAMPLES`]) until it has run this long or has run the scene's count. At 16 samples
/// the pilot of paper-fig1 took 0.02 s and its projections scattered by 2x between runs; a
/// second of samples averages over ~1000 paths.
const PILOT_SECONDS: f64 = 1.0;

/// The projected wall time of `scene`: the wall time per sample of a pilot ([`pilot`]),
/// doubled in samples until it runs [`PILOT_SECONDS`], times its sample count; and the
/// pilot's samples. With `shared` (an earlier run of the reproduce computes the scene's
/// starts and keeps them, [`shared_starts`]) the pilot's starts are taken out.
fn projected_seconds(scene: &Scene, shared: bool) -> Result<(f64, u64), CliError> {
    let mut samples = PILOT_SAMPLES.min(scene.samples);
    loop {
        let Pilot {
            per_sample,
            start_per_sample,
        } = pilot(scene, samples)?;
        if per_sample * samples as f64 >= PILOT_SECONDS || samples == scene.samples {
            let per_sample = if shared {
                per_sample - start_per_sample
            } else {
                per_sample
            };
            return Ok((per_sample * scene.samples as f64, samples));
        }
        samples = (2 * samples).min(scene.samples);
    }
}

/// Wall seconds per sample of a pilot at the scene's scale.
struct Pilot {
    /// Everything.
    per_sample: f64,
    /// Its forward start from a shared chain at the scene's scale: one thinning (the
    /// median start) plus the anneal's share `sweeps / starts` (0 without a shared chain).
    start_per_sample: f64,
}

/// The wall seconds per sample of a pilot of `samples` samples of `scene` (same seed, all
/// threads); assumes the cost per sample does not depend on the count (the reducer is
/// O(samples)). With starts from shared chains, the pilot (fewer samples than the scene)
/// draws them from two chains of half the pilot each (the statistical units) and so pays
/// each anneal over `samples / 2` starts instead of the scene's `starts`: that difference,
/// `sweeps (1 / (samples / 2) - 1 / starts)` sweeps per sample, is taken out at the cost of
/// a sweep measured in the pilot itself (the median start costs `thinning` sweeps; the
/// starts are timed by `Observers::start_done`, in CPU seconds, shared by the threads).
fn pilot(scene: &Scene, samples: u64) -> Result<Pilot, CliError> {
    let mut pilot = scene.clone();
    pilot.samples = samples;
    let mut chain = None;
    if let PreparationSpec::Metropolis(MetropolisParams {
        chain: Some(c),
        sweeps,
        ..
    }) = &mut pilot.start.preparation
    {
        // Sweeps of a start at the scene's scale, in thinnings (before the pilot's chains).
        let at_scale = 1.0 + *sweeps as f64 / (c.starts as f64 * c.thinning as f64);
        let excess = if samples < scene.samples {
            let excess = *sweeps as f64 * (2.0 / samples as f64 - 1.0 / c.starts as f64);
            c.starts = samples / 2;
            excess
        } else {
            0.0
        };
        chain = Some((excess / c.thinning as f64, at_scale));
    }
    let starts = std::sync::Mutex::new(Vec::new());
    let timed = |_: u64, seconds: f64| starts.lock().expect("no panic holding it").push(seconds);
    let observers = Observers {
        start_done: chain
            .is_some()
            .then_some(&timed as &(dyn Fn(u64, f64) + Sync)),
        ..Observers::NONE
    };
    let clock = std::time::Instant::now();
    noneq::shards::run_scene(&pilot, &observers)
        .map_err(|e| format!("scene `{}` (pilot): {e}", scene.name))?;
    let mut per_sample = clock.elapsed().as_secs_f64() / samples as f64;
    let mut start_per_sample = 0.0;
    if let Some((starts_of_excess, at_scale)) = chain {
        let mut starts = starts.into_inner().expect("no panic holding it");
        starts.sort_by(f64::total_cmp);
        // The median start is one `thinning` (the anneal's starts are the two slowest).
        let median = starts.get(starts.len() / 2).copied().unwrap_or(0.0);
        // A conjugate companion run draws a second start per sample, from its own chains.
        let starts_per_sample = starts.len() as f64 / samples as f64;
        let threads = rayon::current_num_threads() as f64;
        per_sample -= starts_of_excess * starts_per_sample * median / threads;
        start_per_sample = at_scale * median / threads;
    }
    Ok(Pilot {
        per_sample,
        start_per_sample,
    })
}

/// What determines the forward starts of `scene` if they come from shared chains with a
/// seed of their own (`chain.seed`): the start and the granular system without what the
/// start does not depend on (dashpot, shear, pair search). Two scenes with the same value
/// draw the same positions for sample i, which `noneq reproduce` computes once
/// (`noneq::ensemble::shared_chain::keep_starts`).
fn shared_starts(scene: &Scene) -> Option<String> {
    let PreparationSpec::Metropolis(MetropolisParams {
        chain: Some(chain), ..
    }) = &scene.start.preparation
    else {
        return None;
    };
    chain.seed?;
    let SystemSpec::Granular(g) = &scene.system else {
        return None;
    };
    let mut g = g.clone();
    g.zeta = 0.0;
    g.shear = noneq::protocol::ShearSchedule {
        gdot0: 0.0,
        t0: 0.0,
        gdot1: 0.0,
    };
    g.pair_search = None;
    serde_json::to_string(&(g, &scene.start)).ok()
}

/// Print the projected time of every scene and of the whole reproduce; returns the scenes'.
fn project(scenes: &[Scene]) -> Result<Vec<f64>, CliError> {
    eprintln!(
        "projected wall time on {} threads (each from a pilot of at least {PILOT_SECONDS} s or the whole scene):",
        rayon::current_num_threads()
    );
    let mut each = Vec::with_capacity(scenes.len());
    // The starts earlier runs keep: their key, how many, and the first scene that ran them.
    let mut kept: Vec<(String, u64, &str)> = Vec::new();
    for s in scenes {
        let key = shared_starts(s);
        let from = key.as_ref().and_then(|k| {
            kept.iter()
                .find(|(j, n, _)| j == k && *n >= s.samples)
                .map(|&(_, _, name)| name)
        });
        let (secs, pilot) = projected_seconds(s, from.is_some())?;
        each.push(secs);
        eprintln!(
            "  {:34} {:>9} samples {:>12}   (pilot {pilot}){}",
            s.name,
            s.samples,
            duration(secs),
            from.map(|f| format!(" starts kept from {f}"))
                .unwrap_or_default()
        );
        if let Some(k) = key {
            match kept.iter_mut().find(|(j, _, _)| *j == k) {
                Some((_, n, _)) => *n = (*n).max(s.samples),
                None => kept.push((k, s.samples, &s.name)),
            }
        }
    }
    let total: f64 = each.iter().sum();
    eprintln!("  {:34} {:>9}         {:>12}", "total", "", duration(total));
    Ok(each)
}

/// `secs` as seconds, minutes or hours.
fn duration(secs: f64) -> String {
    match secs {
        s if s < 120.0 => format!("{s:.1} s"),
        s if s < 7200.0 => format!("{:.1} min", s / 60.0),
        s => format!("{:.2} h", s / 3600.0),
    }
}

/// A study `noneq reproduce` runs after the scenes: (title, folder under OUT, the `noneq`
/// arguments before `--out`, the figure's stem, the markdown table it writes).
type StudySpec = (
    &'static str,
    &'static str,
    &'static [&'static str],
    &'static str,
    Option<&'static str>,
);

/// The studies of `noneq reproduce`, run through the command line's own parser and
/// commands: the strain free energy of the paper's system (the right side of the exact
/// IFT under Lees-Edwards) and run time against error on a toy and on the paper's system.
const STUDIES: &[StudySpec] = &[
    (
        "strain free energy ln Z(beta, s)/Z(beta, 0) of the paper's system",
        "strain-free-energy",
        &["strain-free-energy", "paper-fig1"],
        "strain_free_energy",
        None,
    ),
    (
        "run time against error: damped oscillator",
        "work-precision/damped-oscillator",
        &["work-precision", "damped-oscillator", "--samples", "200"],
        "work_precision",
        Some("work_precision.md"),
    ),
    (
        "run time against error: the paper's system",
        "work-precision/paper-fig1",
        &[
            "work-precision",
            "paper-fig1",
            "--dt",
            "0.01,0.005,0.0025",
            "--samples",
            "16",
        ],
        "work_precision",
        Some("work_precision.md"),
    ),
];

/// Run one study into OUT/FOLDER and describe it for report.md.
fn study(out: &Path, spec: &StudySpec, quiet: bool) -> Result<report::Study, CliError> {
    let (title, folder, args, stem, table) = *spec;
    let dir = out.join(folder);
    let mut line: Vec<String> = std::iter::once("noneq")
        .chain(args.iter().copied())
        .map(String::from)
        .collect();
    line.extend(["--out".to_string(), dir.display().to_string()]);
    let command = Cli::try_parse_from(&line)?.command;
    let clock = std::time::Instant::now();
    execute(command)?;
    let seconds = clock.elapsed().as_secs_f64();
    if !quiet {
        eprintln!("{title}: {}", duration(seconds));
    }
    let shown = |ext: &str| format!("{folder}/{stem}.{ext}");
    let table = match table {
        Some(name) => Some(
            std::fs::read_to_string(dir.join(name))
                .map_err(|e| format!("{}: {e}", dir.join(name).display()))?,
        ),
        None => None,
    };
    line.truncate(line.len() - 1);
    line.push("DIR".into());
    Ok(report::Study {
        title: title.into(),
        command: line.join(" "),
        seconds,
        figures: vec![report::FigureLink {
            png: shown("png"),
            svg: shown("svg"),
            caption: title.into(),
        }],
        table,
    })
}

/// What `--scale paper` changed in a scene besides the samples and the starts' chains
/// (`scenes::paper_scale_of`), one (field, "old -> new") per field, so that a scene file named
/// like a built-in paper scene does not have its step replaced unannounced.
fn paper_scale_changes(file: &Scene, scaled: &Scene) -> Vec<(&'static str, String)> {
    let mut notes = Vec::new();
    let (a, b) = (&file.integrator, &scaled.integrator);
    if a.dt != b.dt {
        notes.push(("integrator.dt", format!("{} -> {}", a.dt, b.dt)));
    }
    if a.information_stride != b.information_stride {
        notes.push((
            "integrator.information_stride",
            format!(
                "{} -> {}",
                a.information_stride.unwrap_or(1),
                b.information_stride.unwrap_or(1)
            ),
        ));
    }
    if file.output.interval != scaled.output.interval {
        notes.push((
            "output.interval",
            format!("{} -> {}", file.output.interval, scaled.output.interval),
        ));
    }
    notes
}

/// `noneq reproduce`: every built-in scene (at `scale`) into OUT/SCENE/results.json, its
/// figures (cli::figures) beside it, the [`STUDIES`], and OUT/report.md. At the paper's
/// scale the projected time is printed before the runs and the measured time after.
fn reproduce(
    out: &Path,
    quiet: bool,
    resume: bool,
    scale: Scale,
    project_only: bool,
) -> Result<(), CliError> {
    let all = scaled_scenes(scale);
    let projected = if scale == Scale::Paper || project_only {
        Some(project(&all)?)
    } else {
        None
    };
    if project_only {
        return Ok(());
    }
    // Scenes with the same canonical starts (the paper scale's, `scenes::PAPER_CHAIN`)
    // compute them once.
    noneq::ensemble::shared_chain::keep_starts(START_STORE_BYTES);
    ensure_dir(out)?;
    let whole = std::time::Instant::now();
    let mut runs = Vec::new();
    for (k, scene) in all.into_iter().enumerate() {
        let started = std::time::Instant::now();
        let dir = out.join(&scene.name);
        let pending = resume && cli::checkpoint::path(&dir, None).exists();
        let (_, r) = run_into(&scene, None, &dir, quiet, pending)?;
        let secs = started.elapsed().as_secs_f64();
        let r = r.expect("a whole run has results");
        let mut links = Vec::new();
        for f in cli::figures::figures(&r) {
            cli::figures::draw(&dir, &f)?;
            links.push(report::FigureLink {
                png: format!("{}/{}.png", scene.name, f.stem),
                svg: format!("{}/{}.svg", scene.name, f.stem),
                caption: f.caption,
            });
        }
        if !quiet {
            let expected = projected
                .as_ref()
                .map(|p| format!(" (projected {})", duration(p[k])));
            eprintln!(
                "{}: {}{}, {} figures",
                scene.name,
                duration(secs),
                expected.unwrap_or_default(),
                links.len()
            );
        }
        runs.push((r, secs, links));
    }
    let reported: Vec<report::ReportedRun> = runs
        .iter()
        .map(|(r, seconds, figures)| report::ReportedRun {
            result: r,
            seconds: *seconds,
            figures: figures.clone(),
        })
        .collect();
    let studies = STUDIES
        .iter()
        .map(|st| study(out, st, quiet))
        .collect::<Result<Vec<_>, _>>()?;
    let path = out.join("report.md");
    write_text(&path, &report::render(&reported, &studies))?;
    eprintln!("report: {}", path.display());
    if let Some(p) = projected {
        eprintln!(
            "measured wall time {} (projected {})",
            duration(whole.elapsed().as_secs_f64()),
            duration(p.iter().sum())
        );
    }
    Ok(())
}

fn execute(command: Command) -> Result<(), CliError> {
    match command {
        Command::Scenes => {
            for s in scenes::builtin() {
                println!("{:34} {}", s.name, s.description);
            }
        }
        Command::Show { name } => {
            let s = load_scene(&name)?;
            println!("{}", serde_json::to_string_pretty(&s)?);
        }
        Command::Run {
            scene,
            out,
            samples,
            seed,
            shard,
            quiet,
            resume,
            scale,
            dt,
        } => {
            let mut s = load_scene(&scene)?;
            if scale == Scale::Paper {
                if scenes::paper_samples(&s.name).is_none() {
                    let papers: Vec<String> = scenes::builtin()
                        .into_iter()
                        .map(|b| b.name)
                        .filter(|n| scenes::paper_samples(n).is_some())
                        .collect();
                    return Err(format!(
                        "--scale paper: scene `{}` is not one of the paper's ({})",
                        s.name,
                        papers.join(", ")
                    )
                    .into());
                }
                let file = s.clone();
                scenes::paper_scale(&mut s);
                for (field, change) in paper_scale_changes(&file, &s) {
                    let hint = if field == "integrator.dt" {
                        " (--dt overrides it)"
                    } else {
                        ""
                    };
                    eprintln!("--scale paper: {field} {change}{hint}");
                }
            }
            if let Some(n) = samples {
                s.samples = n;
            }
            if let Some(seed) = seed {
                s.seed = seed;
            }
            if let Some(dt) = dt {
                s.integrator.dt = dt;
            }
            let started = std::time::Instant::now();
            let (path, _) = run_into(&s, shard, &out, quiet, resume)?;
            eprintln!(
                "{}{}: {} samples in {:.2} s -> {}",
                s.name,
                shard.map(|x| format!(" shard {x}")).unwrap_or_default(),
                s.samples,
                started.elapsed().as_secs_f64(),
                path.display()
            );
        }
        Command::Merge { shards, out } => {
            let parts = read_shards(&shards)?;
            let r = merge_shards(&parts)?;
            let path = write_results(&out, &r)?;
            eprintln!(
                "{}: {} shards -> {}",
                r.scene.name,
                parts.len(),
                path.display()
            );
        }
        Command::Reproduce {
            out,
            quiet,
            resume,
            scale,
            project_only,
        } => reproduce(&out, quiet, resume, scale, project_only)?,
        Command::StrainFreeEnergy(args) => cli::strain::run(&args)?,
        Command::WorkPrecision(args) => cli::work_precision::run_command(&args)?,
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, UNIX_EPOCH};

    /// The civil-from-days date: the epoch, a leap day, the end of a century year.
    #[test]
    fn iso_dates() {
        let at = |s: u64| super::iso_date(UNIX_EPOCH + Duration::from_secs(s));
        assert_eq!(at(0), "1970-01-01T00:00:00Z");
        assert_eq!(at(951_782_400 + 3_723), "2000-02-29T01:02:03Z");
        assert_eq!(at(4_102_444_799), "2099-12-31T23:59:59Z");
    }
}
