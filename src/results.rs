//! What a run reports (results.json): per-observable statistics on the output grid, the
//! identities judged at chosen times, and Crooks/BAR from the conjugate companion run.

use crate::analysis::{self, CrooksRecord, IdentityRow};
use crate::engine::series::SeriesAccumulator;
use crate::identities::exp_mean_estimate;
use crate::observables::Observable;
use crate::plan::Plan;
use crate::scene::Scene;
use crate::stats::summary::Moments;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Ensemble statistics of one observable on the output grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservableSeries {
    /// The ensemble mean at each time (for `ift_weight` the exponential-average estimate
    /// of <e^{-int Omega}>, for `omega_weighted` the tail-checked mean).
    pub mean: Vec<f64>,
    /// Standard error of the mean (n - 1 variance), `None` where the estimator gives no
    /// error bar (one sample; weights whose second moment appears infinite).
    pub std_error: Vec<Option<f64>>,
    /// Why some error bars are missing (the first reason met along the grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// Every sample's series, for ensembles of at most [`crate::plan::PER_SAMPLE_LIMIT`]
    /// samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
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
    /// The identities judged at the plan's judged times (runs that track the information).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub identities: Vec<IdentityRow>,
    /// Crooks/BAR (runs with the conjugate companion run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crooks: Option<CrooksRecord>,
    /// The paired work histograms behind `crooks` (for the Crooks figure).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crooks_histogram: Option<WorkHistogram>,
}

/// The histograms of the forward works A = int_0^T Omega and of the negated conjugate works
/// -A_r on one grid (the bins of the Crooks fit, [`analysis::CROOKS_BINS_PER_SD`] per pooled
/// standard deviation): Crooks' relation reads ln P_F(A)/P_R(-A) = A - Delta F
/// (docs/physics.md 3.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorkHistogram {
    /// Bin width h (bins are [k h, (k + 1) h)).
    pub bin_width: f64,
    /// Forward works in all.
    pub forward_total: u64,
    /// Conjugate works in all.
    pub reverse_total: u64,
    /// (bin centre, forward count, reverse count) of every non-empty bin, in order.
    pub bins: Vec<(f64, u64, u64)>,
}

impl WorkHistogram {
    /// The histograms of `works`, or `None` without a spread (or with a non-finite work).
    pub fn new(works: &crate::engine::series::Works) -> Option<Self> {
        let all = || works.forward.iter().chain(&works.reverse);
        if works.forward.len() < 2 || works.reverse.is_empty() || all().any(|x| !x.is_finite()) {
            return None;
        }
        let pooled: Vec<f64> = works
            .forward
            .iter()
            .copied()
            .chain(works.reverse.iter().map(|x| -x))
            .collect();
        let sd = crate::stats::summary::variance(&pooled).sqrt();
        if sd <= 0.0 {
            return None;
        }
        let bin_width = sd / analysis::CROOKS_BINS_PER_SD;
        let bins =
            crate::stats::histogram::ft_log_ratio(&works.forward, &works.reverse, bin_width, 0)
                .into_iter()
                .map(|b| (b.centre, b.n_forward, b.n_reverse))
                .collect();
        Some(WorkHistogram {
            bin_width,
            forward_total: works.forward.len() as u64,
            reverse_total: works.reverse.len() as u64,
            bins,
        })
    }
}

/// One value with an optional error and the reason it may be missing.
type Point = (f64, Option<f64>, Option<String>);

fn series(
    points: impl Iterator<Item = Point>,
    per_sample: Option<Vec<Vec<f64>>>,
) -> ObservableSeries {
    let (mut mean, mut std_error, mut note) = (Vec::new(), Vec::new(), None);
    for (m, e, n) in points {
        mean.push(m);
        std_error.push(e);
        if note.is_none() {
            note = n;
        }
    }
    ObservableSeries {
        mean,
        std_error,
        note,
        per_sample,
    }
}

fn moments_point(m: &Moments) -> Point {
    if m.count() > 1 {
        (m.mean(), Some(m.estimate().std_error), None)
    } else {
        (m.mean(), None, Some("one sample: no error bar".to_string()))
    }
}

fn estimate_point(e: &crate::stats::Estimate) -> Point {
    let finite = e.std_error.is_finite();
    (
        e.value,
        finite.then_some(e.std_error),
        (!finite).then(|| e.note.clone().unwrap_or_else(|| "no error bar".into())),
    )
}

/// The results of a run of `plan` (from `scene`) whose samples were reduced to `acc`.
pub fn summarize(scene: &Scene, plan: &Plan, acc: &SeriesAccumulator) -> RunResult {
    let mut observables = BTreeMap::new();
    for (k, o) in plan.observables.iter().enumerate() {
        let per_sample = plan
            .keep_series
            .then(|| acc.per_sample.iter().map(|v| v[k].clone()).collect());
        let s = match o {
            // One sample: the exponential average has no error (nor a tail index); its
            // value is the one weight, the plain mean.
            _ if plan.samples < 2 => series(acc.moments[k].iter().map(moments_point), per_sample),
            Observable::IftWeight => series(
                acc.ift
                    .iter()
                    .map(|a| estimate_point(&exp_mean_estimate(&a.finish()))),
                per_sample,
            ),
            Observable::OmegaWeighted => series(
                acc.omega_weighted
                    .iter()
                    .map(|a| estimate_point(&a.estimate_named("Omega e^(-int Omega)"))),
                per_sample,
            ),
            _ => series(acc.moments[k].iter().map(moments_point), per_sample),
        };
        observables.insert(o.name(), s);
    }
    RunResult {
        noneq_version: env!("CARGO_PKG_VERSION").to_string(),
        scene: scene.clone(),
        seed: plan.seed,
        samples: plan.samples,
        steps_per_sample: plan.steps_per_sample(),
        times: plan.times.clone(),
        observables,
        identities: analysis::identity_rows(plan, acc),
        crooks: analysis::crooks(plan, acc),
        crooks_histogram: acc.works.as_ref().and_then(WorkHistogram::new),
    }
}

/// Who ran what, when and how fast: written by the command line beside results.json as
/// provenance.json (results.json itself stays a deterministic function of the scene and
/// the seed, compared byte for byte across thread counts and shards).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// Version of noneq.
    pub noneq_version: String,
    /// `git rev-parse HEAD` of the working directory, when it is a git checkout.
    pub git_commit: Option<String>,
    /// The command line.
    pub command_line: Vec<String>,
    /// Start of the run, UTC (ISO 8601).
    pub date_utc: String,
    /// Worker threads (rayon).
    pub threads: usize,
    /// Wall-clock time of the run (s).
    pub wall_seconds: f64,
    /// CPU time of the process (user + system, s), where the platform reports it.
    pub cpu_seconds: Option<f64>,
}
