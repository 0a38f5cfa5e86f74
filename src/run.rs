//! Running a scene: an ensemble of independent samples, each integrated through the
//! shear schedule's segments, with the requested observables recorded on the output grid.

use crate::dynamics::Split;
use crate::ensemble::granular::prepare;
use crate::ensemble::sample_rng;
use crate::ensemble::toy::GaussianStart;
use crate::error::{RunError, SimError};
use crate::granular::neighbors::PairSearch;
use crate::granular::options::{Dashpot, Elastic, LinearDashpot, NoShear, Shear, Sheared};
use crate::granular::{Granular, Material};
use crate::integrators::{Integrator, Leapfrog, Rk4};
use crate::observables::{Observable, Observe};
use crate::protocol::{Segment, ShearSchedule};
use crate::scene::{
    FrictionSpec, GranularSpec, IntegratorKind, OscillatorSpec, PreparationSpec, Scene,
    StiffnessSpec, SystemSpec,
};
use crate::toy::{
    ConstantStiffness, CubicFriction, Friction, LinearFriction, NoFriction, Oscillator, Stiffness,
    StiffnessRamp,
};
use indicatif::{ProgressBar, ProgressStyle};
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Ensembles up to this size keep every sample's series in the results.
pub const PER_SAMPLE_LIMIT: u64 = 64;

/// The recorded series of one sample: `values[k][t]` is observable k at `times[t]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Output times.
    pub times: Vec<f64>,
    /// One row per observable.
    pub values: Vec<Vec<f64>>,
}

/// Ensemble statistics of one observable on the output grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservableSeries {
    /// Sample mean at each time.
    pub mean: Vec<f64>,
    /// Standard error of the mean (n - 1 variance; 0 for one sample).
    pub std_error: Vec<f64>,
    /// Every sample's series, for ensembles of at most [`PER_SAMPLE_LIMIT`] samples.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub per_sample: Option<Vec<Vec<f64>>>,
}

/// What `noneq run` writes to results.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// Version of noneq that produced the file.
    pub noneq_version: String,
    /// The scene as run (after command-line overrides).
    pub scene: Scene,
    /// The run's seed.
    pub seed: u64,
    /// Number of samples.
    pub samples: u64,
    /// Total integration steps per sample.
    pub steps_per_sample: u64,
    /// Output times.
    pub times: Vec<f64>,
    /// Observable name -> statistics.
    pub observables: BTreeMap<String, ObservableSeries>,
}

/// Integrate one sample through `segments`, recording `which` every `interval`.
///
/// `model_for(gdot)` builds the autonomous dynamics of a segment; the integrator cache is
/// reset at each segment start. Every step is checked for non-finite values.
pub fn run_trajectory<M, I>(
    segments: &[Segment],
    model_for: impl Fn(f64) -> M,
    integrator: &mut I,
    state: &mut M::State,
    beta: f64,
    which: &[Observable],
    interval: f64,
) -> Result<Series, SimError>
where
    M: Split + Observe,
    I: Integrator<M>,
{
    let mut series = Series {
        times: Vec::new(),
        values: vec![Vec::new(); which.len()],
    };
    let mut row = Vec::with_capacity(which.len());
    let mut record = |model: &M, s: &M::State, t: f64, series: &mut Series| {
        row.clear();
        model.observe(s, t, beta, which, &mut row);
        series.times.push(t);
        for (k, v) in row.iter().enumerate() {
            series.values[k].push(*v);
        }
    };
    let mut global_step = 0u64;
    for (n, seg) in segments.iter().enumerate() {
        let model = model_for(seg.gdot);
        integrator.reset();
        let stride = ((interval / seg.dt).round() as u64).max(1);
        if n == 0 {
            record(&model, state, seg.start, &mut series);
        }
        for k in 1..=seg.steps {
            let t = seg.start + (k - 1) as f64 * seg.dt;
            integrator
                .step(&model, state, t, seg.dt)
                .map_err(|e| e.at_step(global_step + k))?;
            let t_end = seg.start + k as f64 * seg.dt;
            model.check_finite(state, global_step + k, t_end)?;
            if k % stride == 0 || k == seg.steps {
                record(&model, state, t_end, &mut series);
            }
        }
        global_step += seg.steps;
    }
    Ok(series)
}

/// Run a scene: all samples in parallel, deterministically (sample i uses the stream
/// (seed, i)), with a progress bar if `progress`.
pub fn run_scene(scene: &Scene, progress: bool) -> Result<RunResult, RunError> {
    scene.validate()?;
    let bar = if progress {
        let b = ProgressBar::new(scene.samples);
        b.set_style(
            ProgressStyle::with_template(
                "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} samples (eta {eta})",
            )
            .expect("static template"),
        );
        b.set_message(scene.name.clone());
        b
    } else {
        ProgressBar::hidden()
    };
    let (segments, runs) = match &scene.system {
        SystemSpec::Granular(g) => granular(scene, g, &bar)?,
        SystemSpec::Oscillator(o) => oscillator(scene, o, &bar)?,
    };
    bar.finish_and_clear();
    Ok(summarize(scene, &segments, runs))
}

/// Runs every sample with `one(index, rng)`, in parallel and in sample order.
fn ensemble(
    scene: &Scene,
    bar: &ProgressBar,
    one: impl Fn(&mut Pcg64) -> Result<Series, SimError> + Sync,
) -> Result<Vec<Series>, RunError> {
    (0..scene.samples)
        .into_par_iter()
        .map(|i| {
            let mut rng = sample_rng(scene.seed, i);
            let r = one(&mut rng).map_err(|error| RunError::Sim { sample: i, error });
            bar.inc(1);
            r
        })
        .collect()
}

fn granular(
    scene: &Scene,
    g: &GranularSpec,
    bar: &ProgressBar,
) -> Result<(Vec<Segment>, Vec<Series>), RunError> {
    let segments = g.shear.segments(scene.duration, scene.integrator.dt);
    let length = g.length()?;
    let material = Material {
        mass: g.mass,
        diameter: g.diameter,
        stiffness: g.stiffness,
    };
    let search = g
        .pair_search
        .unwrap_or_else(|| PairSearch::automatic(g.n, length, g.diameter));
    let template = Granular {
        n: g.n,
        length,
        material,
        dashpot: Elastic,
        shear: NoShear,
        search,
    };
    let zeta = g.zeta;
    let sheared = !g.shear.is_unsheared();
    let runs = match (zeta > 0.0, sheared) {
        (true, true) => granular_ensemble(scene, &segments, bar, |gd| {
            with_options(&template, LinearDashpot { zeta }, Sheared { rate: gd })
        }),
        (true, false) => granular_ensemble(scene, &segments, bar, |_| {
            with_options(&template, LinearDashpot { zeta }, NoShear)
        }),
        (false, true) => granular_ensemble(scene, &segments, bar, |gd| {
            with_options(&template, Elastic, Sheared { rate: gd })
        }),
        (false, false) => granular_ensemble(scene, &segments, bar, |_| template),
    }?;
    Ok((segments, runs))
}

/// The same system with another dashpot and shear.
fn with_options<D: Dashpot, S: Shear>(
    t: &Granular<Elastic, NoShear>,
    dashpot: D,
    shear: S,
) -> Granular<D, S> {
    Granular {
        n: t.n,
        length: t.length,
        material: t.material,
        dashpot,
        shear,
        search: t.search,
    }
}

fn granular_ensemble<D: Dashpot, S: Shear>(
    scene: &Scene,
    segments: &[Segment],
    bar: &ProgressBar,
    model_for: impl Fn(f64) -> Granular<D, S> + Sync,
) -> Result<Vec<Series>, RunError> {
    let prep = scene
        .start
        .preparation
        .granular()
        .expect("validated: granular preparation");
    let beta = scene.start.beta;
    let first = model_for(segments[0].gdot);
    ensemble(scene, bar, |rng| {
        let mut state = prepare(&first, &prep, beta, 0.0, rng);
        trajectory(scene, segments, &model_for, &mut state)
    })
}

/// One trajectory with the scene's integrator.
fn trajectory<M: Split + Observe>(
    scene: &Scene,
    segments: &[Segment],
    model_for: &impl Fn(f64) -> M,
    state: &mut M::State,
) -> Result<Series, SimError> {
    let (beta, which, interval) = (
        scene.start.beta,
        &scene.output.observables,
        scene.output.interval,
    );
    match scene.integrator.kind {
        IntegratorKind::Leapfrog => run_trajectory(
            segments,
            model_for,
            &mut Leapfrog::new(),
            state,
            beta,
            which,
            interval,
        ),
        IntegratorKind::Rk4 => {
            run_trajectory(segments, model_for, &mut Rk4, state, beta, which, interval)
        }
    }
}

fn oscillator(
    scene: &Scene,
    o: &OscillatorSpec,
    bar: &ProgressBar,
) -> Result<(Vec<Segment>, Vec<Series>), RunError> {
    let segments = ShearSchedule::NONE.segments(scene.duration, scene.integrator.dt);
    let runs = match o.stiffness {
        StiffnessSpec::Constant { k } => {
            with_friction(scene, o, ConstantStiffness(k), &segments, bar)
        }
        StiffnessSpec::Ramp { k0, k1, duration } => {
            with_friction(scene, o, StiffnessRamp { k0, k1, duration }, &segments, bar)
        }
    }?;
    Ok((segments, runs))
}

fn with_friction<K: Stiffness>(
    scene: &Scene,
    o: &OscillatorSpec,
    k: K,
    segments: &[Segment],
    bar: &ProgressBar,
) -> Result<Vec<Series>, RunError> {
    match o.friction {
        FrictionSpec::None => oscillator_ensemble(scene, o.mass, NoFriction, k, segments, bar),
        FrictionSpec::Linear { gamma } => {
            oscillator_ensemble(scene, o.mass, LinearFriction(gamma), k, segments, bar)
        }
        FrictionSpec::Cubic { gamma } => {
            oscillator_ensemble(scene, o.mass, CubicFriction(gamma), k, segments, bar)
        }
    }
}

fn oscillator_ensemble<F: Friction, K: Stiffness>(
    scene: &Scene,
    mass: f64,
    friction: F,
    stiffness: K,
    segments: &[Segment],
    bar: &ProgressBar,
) -> Result<Vec<Series>, RunError> {
    let model = Oscillator {
        mass,
        stiffness,
        friction,
    };
    let start = match scene.start.preparation {
        PreparationSpec::Canonical => {
            GaussianStart::canonical(scene.start.beta, mass, stiffness.at(0.0))
        }
        PreparationSpec::Gaussian(g) => g,
        _ => unreachable!("validated: oscillator preparation"),
    };
    ensemble(scene, bar, |rng| {
        let mut state = start.sample(rng);
        trajectory(scene, segments, &|_| model, &mut state)
    })
}

fn summarize(scene: &Scene, segments: &[Segment], runs: Vec<Series>) -> RunResult {
    let n = runs.len();
    let times = runs[0].times.clone();
    let mut observables = BTreeMap::new();
    for (k, o) in scene.output.observables.iter().enumerate() {
        let len = times.len();
        let mut mean = vec![0.0; len];
        let mut std_error = vec![0.0; len];
        for t in 0..len {
            let xs = runs.iter().map(|r| r.values[k][t]);
            let m = xs.clone().sum::<f64>() / n as f64;
            mean[t] = m;
            if n > 1 {
                let var = xs.map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1) as f64;
                std_error[t] = (var / n as f64).sqrt();
            }
        }
        let per_sample = (scene.samples <= PER_SAMPLE_LIMIT)
            .then(|| runs.iter().map(|r| r.values[k].clone()).collect());
        let name = serde_json::to_value(o)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_else(|| format!("{o:?}"));
        observables.insert(
            name,
            ObservableSeries {
                mean,
                std_error,
                per_sample,
            },
        );
    }
    RunResult {
        noneq_version: env!("CARGO_PKG_VERSION").to_string(),
        scene: scene.clone(),
        seed: scene.seed,
        samples: scene.samples,
        steps_per_sample: segments.iter().map(|s| s.steps).sum(),
        times,
        observables,
    }
}
