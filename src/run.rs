//! Running a scene: an ensemble of independent samples, each integrated through the
//! shear schedule's segments, with the requested observables recorded on the output grid.
//!
//! # Deterministic, streaming, shardable ensembles
//!
//! Sample `i` draws from the stream `(seed, i)` only ([`sample_rng`]). Samples are grouped
//! into fixed chunks of [`CHUNK_SAMPLES`] consecutive indices; a chunk's samples are pushed
//! one after the other into an [`Accumulator`] (a [`Moments`] per observable per output
//! time; no trajectory is kept unless the run has at most [`PER_SAMPLE_LIMIT`] samples).
//! Chunk accumulators are combined along a fixed binary tree: chunk `c` is the leaf
//! `(level 0, index c)`, node `(l, j)` is `merge(node(l-1, 2j), node(l-1, 2j+1))` and
//! covers chunks `[j 2^l, (j+1) 2^l)`; nodes starting past the last chunk are empty. The
//! tree's shape depends on the sample count alone, so the result is bitwise identical for
//! any thread count (rayon only decides who computes which node).
//!
//! A shard `i/n` owns the contiguous chunks `[i C / n, (i+1) C / n)` of the `C` chunks and
//! stores the values of the aligned tree nodes that exactly cover that range (at most
//! `2 log2 C` of them). Since each such node is computed exactly as in a single run,
//! [`merge_shards`] rebuilds the same root, bit for bit. A single run is the merge of the
//! one shard `0/1`.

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
use crate::stats::summary::Moments;
use crate::toy::{
    ConstantStiffness, CubicFriction, Friction, LinearFriction, NoFriction, Oscillator, Stiffness,
    StiffnessRamp,
};
use indicatif::{ProgressBar, ProgressStyle};
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// Ensembles up to this size keep every sample's series in the results.
pub const PER_SAMPLE_LIMIT: u64 = 64;

/// Samples per chunk, the unit of parallel work and of sharding. Fixed (not derived from
/// the thread count) so that the accumulation order, hence every bit of the result, is a
/// function of the sample count alone. 8 gives a 64-sample granular run 8 parallel units
/// while keeping the per-chunk bookkeeping (one accumulator) negligible next to 8
/// trajectories.
pub const CHUNK_SAMPLES: u64 = 8;

/// Format tag of shard files.
pub const SHARD_FORMAT: &str = "noneq-shard/1";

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

/// Integrate one sample through `segments`, recording `which` at the start and at the end
/// of every stretch (the output grid, see [`ShearSchedule::segments`]).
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
    let paths = which.iter().any(|o| o.is_path_integral());
    // I(Gamma(0)) = beta H at the start and the running int Lambda (trapezoid): kept only
    // when a path-integral observable is requested.
    let mut info0 = f64::NAN;
    let mut int_lambda = 0.0;
    let mut omega = Vec::with_capacity(1);
    let mut record = |model: &M, s: &M::State, t: f64, int_omega: f64, series: &mut Series| {
        row.clear();
        model.observe(s, t, beta, which, &mut row);
        for (k, o) in which.iter().enumerate() {
            match o {
                Observable::IntOmega => row[k] = int_omega,
                Observable::IftWeight => row[k] = (-int_omega).exp(),
                Observable::OmegaWeighted => {
                    omega.clear();
                    model.observe(s, t, beta, &[Observable::OmegaEq], &mut omega);
                    row[k] = omega[0] * (-int_omega).exp();
                }
                _ => {}
            }
        }
        series.times.push(t);
        for (k, v) in row.iter().enumerate() {
            series.values[k].push(*v);
        }
    };
    let mut global_step = 0u64;
    for (n, seg) in segments.iter().enumerate() {
        let model = model_for(seg.gdot);
        integrator.reset();
        if n == 0 {
            let t = seg.stretches[0].start;
            info0 = beta * model.energy(state, t);
            record(&model, state, t, 0.0, &mut series);
        }
        let mut lambda_prev = if paths {
            model.contraction(state, seg.stretches[0].start)
        } else {
            0.0
        };
        for stretch in &seg.stretches {
            for k in 1..=stretch.steps {
                let t = stretch.start + (k - 1) as f64 * stretch.dt;
                let step = global_step + k;
                integrator
                    .step(&model, state, t, stretch.dt)
                    .map_err(|e| e.at_step(step))?;
                model.check_finite(state, step, t + stretch.dt)?;
                if paths {
                    let lambda = model.contraction(state, t + stretch.dt);
                    int_lambda += 0.5 * stretch.dt * (lambda_prev + lambda);
                    lambda_prev = lambda;
                }
            }
            global_step += stretch.steps;
            let end = stretch.start + stretch.steps as f64 * stretch.dt;
            let int_omega = if paths {
                beta * model.energy(state, end) - info0 - int_lambda
            } else {
                f64::NAN
            };
            record(&model, state, end, int_omega, &mut series);
        }
    }
    Ok(series)
}

/// Run a scene: all samples in parallel, deterministically (sample i uses the stream
/// (seed, i); the accumulation order is fixed, see the module docs), with a progress bar
/// if `progress`.
pub fn run_scene(scene: &Scene, progress: bool) -> Result<RunResult, RunError> {
    let whole = run_shard(scene, ShardSpec::WHOLE, progress)?;
    Ok(merge_shards(&[whole]).expect("a single whole shard always merges"))
}

/// Run only the samples of `shard` and return its accumulators (see the module docs).
pub fn run_shard(scene: &Scene, shard: ShardSpec, progress: bool) -> Result<ShardResult, RunError> {
    scene.validate()?;
    let (first, last) = shard.chunks(chunk_count(scene.samples));
    let in_shard =
        ((last - first) * CHUNK_SAMPLES).min(scene.samples.saturating_sub(first * CHUNK_SAMPLES));
    let bar = if progress {
        let b = ProgressBar::new(in_shard);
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
    let (segments, nodes) = match &scene.system {
        SystemSpec::Granular(g) => granular(scene, g, &Job { shard, bar: &bar })?,
        SystemSpec::Oscillator(o) => oscillator(scene, o, &Job { shard, bar: &bar })?,
    };
    bar.finish_and_clear();
    Ok(ShardResult {
        format: SHARD_FORMAT.to_string(),
        noneq_version: env!("CARGO_PKG_VERSION").to_string(),
        scene: scene.clone(),
        shard,
        chunk_samples: CHUNK_SAMPLES,
        steps_per_sample: segments.iter().map(Segment::steps).sum(),
        nodes,
    })
}

/// Number of chunks of a run of `samples` samples.
pub fn chunk_count(samples: u64) -> u64 {
    samples.div_ceil(CHUNK_SAMPLES)
}

/// Shard `index` of `count` (`noneq run --shard index/count`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardSpec {
    index: u64,
    count: u64,
}

impl ShardSpec {
    /// The whole run as one shard.
    pub const WHOLE: ShardSpec = ShardSpec { index: 0, count: 1 };

    /// Shard `index` of `count`; needs `count >= 1` and `index < count`.
    pub fn new(index: u64, count: u64) -> Result<Self, ShardError> {
        if count == 0 {
            return Err(ShardError::Spec(format!(
                "--shard {index}/{count}: the shard count n must be >= 1"
            )));
        }
        if index >= count {
            return Err(ShardError::Spec(format!(
                "--shard {index}/{count}: the shard index i must be < n (shards are numbered 0..n)"
            )));
        }
        Ok(ShardSpec { index, count })
    }

    /// Shard index i.
    pub fn index(&self) -> u64 {
        self.index
    }

    /// Shard count n.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The chunk range `[first, last)` of this shard among `chunks` chunks:
    /// `[i C / n, (i + 1) C / n)` (empty when n > C).
    pub fn chunks(&self, chunks: u64) -> (u64, u64) {
        let at = |k: u64| (u128::from(k) * u128::from(chunks) / u128::from(self.count)) as u64;
        (at(self.index), at(self.index + 1))
    }
}

impl fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for ShardSpec {
    type Err = ShardError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || ShardError::Spec(format!("--shard `{s}`: expected i/n, e.g. 0/4"));
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let i = i.trim().parse().map_err(|_| bad())?;
        let n = n.trim().parse().map_err(|_| bad())?;
        ShardSpec::new(i, n)
    }
}

/// Why shards cannot be made or merged.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ShardError {
    /// A bad `--shard i/n`.
    #[error("{0}")]
    Spec(String),
    /// Shards that do not belong to one run, or do not cover it exactly once.
    #[error("cannot merge shards: {0}")]
    Mismatch(String),
}

/// Streaming statistics of a set of samples: `moments[k][t]` of observable k (scene order)
/// at `times[t]`, and, for runs of at most [`PER_SAMPLE_LIMIT`] samples, every sample's
/// series `per_sample[s][k][t]` in sample order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Accumulator {
    /// Output times.
    pub times: Vec<f64>,
    /// One accumulator per observable per time.
    pub moments: Vec<Vec<Moments>>,
    /// Kept series (empty unless the run keeps them).
    pub per_sample: Vec<Vec<Vec<f64>>>,
}

impl Accumulator {
    fn first(series: Series, keep: bool) -> Self {
        let mut acc = Accumulator {
            times: series.times.clone(),
            moments: vec![vec![Moments::new(); series.times.len()]; series.values.len()],
            per_sample: Vec::new(),
        };
        acc.push(series, keep);
        acc
    }

    fn push(&mut self, series: Series, keep: bool) {
        debug_assert_eq!(series.times, self.times, "one output grid per run");
        for (m, v) in self.moments.iter_mut().zip(&series.values) {
            m.iter_mut().zip(v).for_each(|(m, &x)| m.push(x));
        }
        if keep {
            self.per_sample.push(series.values);
        }
    }

    /// Combine with the accumulator of the samples that follow (order matters bitwise).
    fn merge(mut self, next: Accumulator) -> Accumulator {
        assert_eq!(self.times, next.times, "one output grid per run");
        for (a, b) in self.moments.iter_mut().zip(&next.moments) {
            a.iter_mut().zip(b).for_each(|(a, b)| *a = a.merge(b));
        }
        self.per_sample.extend(next.per_sample);
        self
    }
}

/// A node of the reduction tree: chunks `[index 2^level, (index + 1) 2^level)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// Tree level (0: one chunk).
    pub level: u32,
    /// Index within the level.
    pub index: u64,
    /// The node's statistics.
    pub acc: Accumulator,
}

impl Node {
    fn chunk_range(&self) -> (u64, u64) {
        (self.index << self.level, (self.index + 1) << self.level)
    }
}

/// What `noneq run --shard i/n` writes: the accumulators of the shard's samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardResult {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// Version of noneq that produced the file.
    pub noneq_version: String,
    /// The scene as run (after command-line overrides; holds seed and samples).
    pub scene: Scene,
    /// Which shard.
    pub shard: ShardSpec,
    /// [`CHUNK_SAMPLES`] of the producing version.
    pub chunk_samples: u64,
    /// Total integration steps per sample.
    pub steps_per_sample: u64,
    /// The tree nodes covering the shard's chunks, in chunk order.
    pub nodes: Vec<Node>,
}

/// The aligned tree nodes `(level, index)` that exactly cover chunks `[first, last)`,
/// largest first from the left.
fn cover(mut first: u64, last: u64) -> Vec<(u32, u64)> {
    let mut out = Vec::new();
    while first < last {
        let mut level = 0;
        while first.is_multiple_of(2 << level) && first + (2 << level) <= last {
            level += 1;
        }
        out.push((level, first >> level));
        first += 1 << level;
    }
    out
}

/// Value of tree node `(level, index)` among `chunks` chunks: `known(level, index)` if it
/// is known, else the merge of its children (in parallel); `None` if it starts past the
/// last chunk.
fn tree_node<E: Send>(
    level: u32,
    index: u64,
    chunks: u64,
    known: &(impl Fn(u32, u64) -> Option<Result<Accumulator, E>> + Sync),
) -> Result<Option<Accumulator>, E> {
    if index << level >= chunks {
        return Ok(None);
    }
    if let Some(v) = known(level, index) {
        return v.map(Some);
    }
    assert!(level > 0, "leaf {index} neither known nor computable");
    let (a, b) = rayon::join(
        || tree_node(level - 1, 2 * index, chunks, known),
        || tree_node(level - 1, 2 * index + 1, chunks, known),
    );
    Ok(match (a?, b?) {
        (Some(a), Some(b)) => Some(a.merge(b)),
        (a, None) => a,
        (None, b) => b,
    })
}

/// Which samples to run, and where to report progress.
struct Job<'a> {
    shard: ShardSpec,
    bar: &'a ProgressBar,
}

/// Runs the samples of `job.shard` with `one(rng)`: chunk by chunk, each chunk sequentially,
/// chunks reduced along the fixed tree (module docs).
fn ensemble(
    scene: &Scene,
    job: &Job,
    one: impl Fn(&mut Pcg64) -> Result<Series, SimError> + Sync,
) -> Result<Vec<Node>, RunError> {
    let chunks = chunk_count(scene.samples);
    let keep = scene.samples <= PER_SAMPLE_LIMIT;
    let leaf = |level: u32, c: u64| -> Option<Result<Accumulator, RunError>> {
        (level == 0).then(|| {
            let end = ((c + 1) * CHUNK_SAMPLES).min(scene.samples);
            let mut acc: Option<Accumulator> = None;
            for i in c * CHUNK_SAMPLES..end {
                let mut rng = sample_rng(scene.seed, i);
                let s = one(&mut rng).map_err(|error| RunError::Sim { sample: i, error })?;
                match acc.as_mut() {
                    Some(a) => a.push(s, keep),
                    None => acc = Some(Accumulator::first(s, keep)),
                }
                job.bar.inc(1);
            }
            Ok(acc.expect("a chunk below the last holds at least one sample"))
        })
    };
    let (first, last) = job.shard.chunks(chunks);
    let parts: Vec<Result<Node, RunError>> = cover(first, last)
        .into_par_iter()
        .map(|(level, index)| {
            let acc = tree_node(level, index, chunks, &leaf)?.expect("node inside the run");
            Ok(Node { level, index, acc })
        })
        .collect();
    parts.into_iter().collect()
}

/// Combine the shards of one run into its results, bitwise equal to the single run.
///
/// Refuses shards of different scenes (including seed and sample count), versions, chunk
/// sizes or shard counts, duplicate shards, and a set that misses a shard.
pub fn merge_shards(shards: &[ShardResult]) -> Result<RunResult, ShardError> {
    let mismatch = |m: String| Err(ShardError::Mismatch(m));
    let Some(head) = shards.first() else {
        return mismatch("no shard files given".to_string());
    };
    for s in shards {
        if s.format != SHARD_FORMAT {
            return mismatch(format!(
                "shard {}: field `format` is `{}`, expected `{SHARD_FORMAT}`",
                s.shard, s.format
            ));
        }
        ShardSpec::new(s.shard.index, s.shard.count)
            .map_err(|e| ShardError::Mismatch(format!("field `shard`: {e}")))?;
        let differs = [
            ("noneq_version", s.noneq_version != head.noneq_version),
            ("chunk_samples", s.chunk_samples != head.chunk_samples),
            ("shard.count", s.shard.count != head.shard.count),
            ("scene.name", s.scene.name != head.scene.name),
            ("scene.seed", s.scene.seed != head.scene.seed),
            ("scene.samples", s.scene.samples != head.scene.samples),
            ("scene", s.scene != head.scene),
            (
                "steps_per_sample",
                s.steps_per_sample != head.steps_per_sample,
            ),
        ];
        if let Some((field, _)) = differs.iter().find(|(_, d)| *d) {
            return mismatch(format!(
                "field `{field}` differs between shard {} (scene `{}`, seed {}, {} samples) and shard {} (scene `{}`, seed {}, {} samples): shards of different runs",
                head.shard, head.scene.name, head.scene.seed, head.scene.samples,
                s.shard, s.scene.name, s.scene.seed, s.scene.samples
            ));
        }
    }
    if head.chunk_samples != CHUNK_SAMPLES {
        return mismatch(format!(
            "field `chunk_samples` is {}, this version uses {CHUNK_SAMPLES}",
            head.chunk_samples
        ));
    }
    let count = head.shard.count;
    let mut seen = vec![false; count as usize];
    for s in shards {
        if std::mem::replace(&mut seen[s.shard.index as usize], true) {
            return mismatch(format!("shard {} given twice", s.shard));
        }
    }
    let missing: Vec<String> = (0..count)
        .filter(|&i| !seen[i as usize])
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return mismatch(format!("missing shard(s) {}", missing.join(", ")));
    }
    let chunks = chunk_count(head.scene.samples);
    let mut known = HashMap::new();
    for s in shards {
        let (first, last) = s.shard.chunks(chunks);
        let ranges: Vec<(u64, u64)> = s.nodes.iter().map(Node::chunk_range).collect();
        let expected: Vec<(u64, u64)> = cover(first, last)
            .into_iter()
            .map(|(l, i)| (i << l, (i + 1) << l))
            .collect();
        if ranges != expected {
            return mismatch(format!(
                "shard {}: field `nodes` covers chunks {ranges:?}, expected {expected:?}",
                s.shard
            ));
        }
        for n in &s.nodes {
            known.insert((n.level, n.index), &n.acc);
        }
    }
    let levels = u64::BITS - chunks.saturating_sub(1).leading_zeros();
    let lookup = |level: u32, index: u64| -> Option<Result<Accumulator, ShardError>> {
        known.get(&(level, index)).map(|a| Ok((*a).clone()))
    };
    let root = tree_node(levels, 0, chunks, &lookup)?.ok_or_else(|| {
        ShardError::Mismatch("field `scene.samples`: a run has at least one sample".to_string())
    })?;
    Ok(summarize(head, root))
}

fn granular(
    scene: &Scene,
    g: &GranularSpec,
    job: &Job,
) -> Result<(Vec<Segment>, Vec<Node>), RunError> {
    let segments = g
        .shear
        .segments(scene.duration, scene.integrator.dt, scene.output.interval);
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
        (true, true) => granular_ensemble(scene, &segments, job, |gd| {
            with_options(&template, LinearDashpot { zeta }, Sheared { rate: gd })
        }),
        (true, false) => granular_ensemble(scene, &segments, job, |_| {
            with_options(&template, LinearDashpot { zeta }, NoShear)
        }),
        (false, true) => granular_ensemble(scene, &segments, job, |gd| {
            with_options(&template, Elastic, Sheared { rate: gd })
        }),
        (false, false) => granular_ensemble(scene, &segments, job, |_| template),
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
    job: &Job,
    model_for: impl Fn(f64) -> Granular<D, S> + Sync,
) -> Result<Vec<Node>, RunError> {
    let prep = scene
        .start
        .preparation
        .granular()
        .expect("validated: granular preparation");
    let beta = scene.start.beta;
    let first = model_for(segments[0].gdot);
    ensemble(scene, job, |rng| {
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
    let (beta, which) = (scene.start.beta, &scene.output.observables);
    match scene.integrator.kind {
        IntegratorKind::Leapfrog => run_trajectory(
            segments,
            model_for,
            &mut Leapfrog::new(),
            state,
            beta,
            which,
        ),
        IntegratorKind::Rk4 => run_trajectory(segments, model_for, &mut Rk4, state, beta, which),
    }
}

fn oscillator(
    scene: &Scene,
    o: &OscillatorSpec,
    job: &Job,
) -> Result<(Vec<Segment>, Vec<Node>), RunError> {
    let segments =
        ShearSchedule::NONE.segments(scene.duration, scene.integrator.dt, scene.output.interval);
    let runs = match o.stiffness {
        StiffnessSpec::Constant { k } => {
            with_friction(scene, o, ConstantStiffness(k), &segments, job)
        }
        StiffnessSpec::Ramp { k0, k1, duration } => {
            with_friction(scene, o, StiffnessRamp { k0, k1, duration }, &segments, job)
        }
    }?;
    Ok((segments, runs))
}

fn with_friction<K: Stiffness>(
    scene: &Scene,
    o: &OscillatorSpec,
    k: K,
    segments: &[Segment],
    job: &Job,
) -> Result<Vec<Node>, RunError> {
    match o.friction {
        FrictionSpec::None => oscillator_ensemble(scene, o.mass, NoFriction, k, segments, job),
        FrictionSpec::Linear { gamma } => {
            oscillator_ensemble(scene, o.mass, LinearFriction(gamma), k, segments, job)
        }
        FrictionSpec::Cubic { gamma } => {
            oscillator_ensemble(scene, o.mass, CubicFriction(gamma), k, segments, job)
        }
    }
}

fn oscillator_ensemble<F: Friction, K: Stiffness>(
    scene: &Scene,
    mass: f64,
    friction: F,
    stiffness: K,
    segments: &[Segment],
    job: &Job,
) -> Result<Vec<Node>, RunError> {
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
    ensemble(scene, job, |rng| {
        let mut state = start.sample(rng);
        trajectory(scene, segments, &|_| model, &mut state)
    })
}

fn summarize(shard: &ShardResult, acc: Accumulator) -> RunResult {
    let scene = &shard.scene;
    let keep = scene.samples <= PER_SAMPLE_LIMIT;
    let mut observables = BTreeMap::new();
    for (k, o) in scene.output.observables.iter().enumerate() {
        let moments = &acc.moments[k];
        let mean = moments.iter().map(Moments::mean).collect();
        let std_error = moments
            .iter()
            .map(|m| {
                if m.count() > 1 {
                    m.estimate().std_error
                } else {
                    0.0
                }
            })
            .collect();
        let per_sample = keep.then(|| acc.per_sample.iter().map(|v| v[k].clone()).collect());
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
        noneq_version: shard.noneq_version.clone(),
        scene: scene.clone(),
        seed: scene.seed,
        samples: scene.samples,
        steps_per_sample: shard.steps_per_sample,
        times: acc.times,
        observables,
    }
}
