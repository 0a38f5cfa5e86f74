//! Shared setup of the deterministic physics checks: the paper's parameters (Sec. IV,
//! docs/physics.md Sec. 1), seeded random granular configurations, and small run helpers.
//!
//! Every random draw goes through `rand_pcg::Pcg64::seed_from_u64(seed)` with the seed
//! written in the calling test, so every check is deterministic.
#![allow(dead_code)]

use nalgebra::Vector3;
use noneq::dynamics::{Model, Split};
use noneq::engine::path::run_steps;
use noneq::error::SimError;
use noneq::granular::neighbors::PairSearch;
use noneq::granular::options::{Dashpot, LinearDashpot, Shear};
use noneq::granular::paper;
use noneq::granular::{box_length, Configuration, Granular, Material};
use noneq::integrators::{Integrator, Leapfrog};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64;

/// The paper's units: m = d = k = 1 (the library's single definition).
pub const MATERIAL: Material = paper::MATERIAL;
/// Number of spheres (Sec. IV).
pub const N_PAPER: usize = paper::N;
/// Volume fraction phi (Sec. IV).
pub const PHI_PAPER: f64 = paper::VOLUME_FRACTION;
/// Dashpot constant zeta = 0.00045 sqrt(m k) (Sec. IV; restitution 0.999001).
pub const ZETA_PAPER: f64 = paper::ZETA;
/// Leapfrog step (Sec. IV B).
pub const DT_PAPER: f64 = paper::DT;
/// Shear rate gdot1 (Sec. IV).
pub const GDOT_PAPER: f64 = paper::GDOT1;
/// Initial temperature beta^-1 = 0.004 k d^2 (Sec. IV).
pub const TEMPERATURE_PAPER: f64 = 1.0 / paper::BETA;

/// A seeded generator.
pub fn rng(seed: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed)
}

/// A granular model of `n` spheres at volume fraction `phi` with the paper's material.
pub fn model<D: Dashpot, S: Shear>(
    n: usize,
    phi: f64,
    dashpot: D,
    shear: S,
    search: PairSearch,
) -> Granular<D, S> {
    Granular::new(n, box_length(n, phi, MATERIAL.diameter), MATERIAL)
        .with_search(search)
        .with_dashpot(dashpot)
        .with_shear(shear)
}

/// The paper's N = 18, phi = 0.66 system with the given contact law and shear (all pairs).
pub fn paper_model<D: Dashpot, S: Shear>(dashpot: D, shear: S) -> Granular<D, S> {
    paper::system(dashpot, shear)
}

/// The paper's system with its dashpot, sheared at `gdot` (the dynamics of a prepared
/// start's tests).
pub fn paper_sheared(gdot: f64) -> Granular<LinearDashpot, noneq::granular::options::Sheared> {
    paper::system(
        LinearDashpot { zeta: paper::ZETA },
        noneq::granular::options::Sheared { gdot },
    )
}

/// The preparation segment of the paper's shear schedule (gdot0 = 0.1 for `t0`, then
/// gdot1 = 0.2) with nominal step `dt` and output interval `interval`.
pub fn paper_preparation(t0: f64, dt: f64, interval: f64) -> noneq::protocol::Segment {
    let schedule = noneq::protocol::ShearSchedule {
        gdot0: paper::GDOT0,
        t0,
        gdot1: paper::GDOT1,
    };
    schedule.segments(0.0, dt, interval).remove(0)
}

/// Gamma(0) of the paper's preparation `prep` (one segment of the shear schedule) run by
/// the leapfrog from `start`, and int Lambda along it.
pub fn run_preparation(
    start: &Configuration,
    prep: &noneq::protocol::Segment,
) -> (Configuration, f64) {
    use noneq::engine::path::{run_path, FixedSteps, LastPoint};
    let mut s = start.clone();
    let mut last = LastPoint(None);
    run_path(
        paper_sheared,
        &mut Leapfrog::new(),
        &noneq::identities::information::BetaH(paper::BETA),
        &FixedSteps,
        std::slice::from_ref(prep),
        &mut s,
        &mut last,
    )
    .expect("runs");
    (s, last.0.expect("recorded").int_lambda)
}

/// Maxwell-Boltzmann momenta at `temperature` (std sqrt(m T) per component), total
/// momentum removed.
pub fn maxwell_momenta(
    n: usize,
    mass: f64,
    temperature: f64,
    rng: &mut Pcg64,
) -> Vec<Vector3<f64>> {
    let sigma = (mass * temperature).sqrt();
    let mut p: Vec<Vector3<f64>> = (0..n)
        .map(|_| {
            let mut g = || -> f64 { StandardNormal.sample(rng) };
            Vector3::new(sigma * g(), sigma * g(), sigma * g())
        })
        .collect();
    let mean = p.iter().sum::<Vector3<f64>>() / n as f64;
    for pi in &mut p {
        *pi -= mean;
    }
    p
}

/// Uniformly random positions in the primary cell, Maxwell momenta at `temperature`
/// and a uniformly random strain in [0, 1). At phi = 0.66 overlaps reach ~d; the forces
/// stay finite, which is all the deterministic checks need.
pub fn random_configuration<D: Dashpot, S: Shear>(
    model: &Granular<D, S>,
    temperature: f64,
    rng: &mut Pcg64,
) -> Configuration {
    let l = model.length;
    let r = (0..model.n)
        .map(|_| {
            Vector3::new(
                l * rng.random::<f64>(),
                l * rng.random::<f64>(),
                l * rng.random::<f64>(),
            )
        })
        .collect();
    let p = maxwell_momenta(model.n, model.material.mass, temperature, rng);
    let strain = rng.random::<f64>();
    Configuration { r, p, strain }
}

/// Zeta of the relaxation run: heavily damped (restitution ~ 0.3), so a few hundred steps
/// remove most of the elastic energy of random overlaps.
pub const RELAX_ZETA: f64 = 0.5;

/// Relax `config` with `steps` damped leapfrog steps (zeta = [`RELAX_ZETA`], no shear,
/// dt = [`DT_RELAX`]), then redraw Maxwell momenta at `temperature`. The strain is kept.
pub const DT_RELAX: f64 = 0.02;

/// See [`DT_RELAX`].
pub fn relax<D: Dashpot, S: Shear>(
    model: &Granular<D, S>,
    config: &Configuration,
    steps: usize,
    temperature: f64,
    rng: &mut Pcg64,
) -> Configuration {
    let damped = Granular::new(model.n, model.length, model.material)
        .with_search(model.search)
        .with_dashpot(LinearDashpot { zeta: RELAX_ZETA });
    let mut s = config.clone();
    run_steps(
        &damped,
        &mut Leapfrog::new(),
        &mut s,
        0.0,
        DT_RELAX,
        steps as u64,
        |_, _, _| {},
    )
    .expect("relaxation step");
    s.p = maxwell_momenta(model.n, model.material.mass, temperature, rng);
    s
}

/// Run `steps` steps of `integrator` from time 0, calling `observe(step, t, state)` at every
/// lattice point (step 0 included): the engine's [`run_steps`].
pub fn run_observed<M: Model + Clone, I: Integrator<M>>(
    model: &M,
    integrator: &mut I,
    state: &mut M::State,
    dt: f64,
    steps: usize,
    mut observe: impl FnMut(usize, f64, &M::State),
) -> Result<(), SimError> {
    run_steps(
        model,
        integrator,
        state,
        0.0,
        dt,
        steps as u64,
        |k, t, s| observe(k as usize, t, s),
    )
    .map(|_| ())
}

/// Run `steps` steps of `integrator` from time 0.
pub fn run<M: Model + Clone, I: Integrator<M>>(
    model: &M,
    integrator: &mut I,
    state: &mut M::State,
    dt: f64,
    steps: usize,
) -> Result<(), SimError> {
    run_observed(model, integrator, state, dt, steps, |_, _, _| {})
}

/// Symplectic Euler built from the [`Split`] pieces: full kick with the rate at (r_n, p_n),
/// then a full drift. First order; the deliberately wrong integrator of the negative
/// controls.
#[derive(Debug, Default)]
pub struct SymplecticEuler;

impl<M: Split> Integrator<M> for SymplecticEuler {
    fn step(&mut self, model: &M, state: &mut M::State, t: f64, dt: f64) -> Result<(), SimError> {
        let mut rate = model.new_momentum_rate(state);
        model.momentum_rate(state, t, &mut rate);
        model.kick(state, &rate, dt);
        model.drift(state, t, dt);
        model.wrap(state);
        Ok(())
    }
}

/// Largest minimum-image distance between the positions of two configurations (at the
/// strain of `a`) and largest momentum difference.
pub fn distance<D: Dashpot, S: Shear>(
    model: &Granular<D, S>,
    a: &Configuration,
    b: &Configuration,
) -> (f64, f64) {
    let le = model.cell(a.strain);
    let dr =
        a.r.iter()
            .zip(&b.r)
            .map(|(x, y)| le.displacement(x, y).amax())
            .fold(0.0, f64::max);
    let dp =
        a.p.iter()
            .zip(&b.p)
            .map(|(x, y)| (x - y).amax())
            .fold(0.0, f64::max);
    (dr, dp)
}

/// The pairs (i, j), i < j, that touch in `a` or in `b` (a step's start and end), sorted and
/// without repeats.
pub fn touching_pairs<D: Dashpot, S: Shear>(
    model: &Granular<D, S>,
    a: &Configuration,
    b: &Configuration,
) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(usize, usize)> = model
        .contacts(a)
        .iter()
        .chain(&model.contacts(b))
        .map(|c| (c.i, c.j))
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    pairs
}

/// The partners of particle `k` among `pairs`.
pub fn partners(pairs: &[(usize, usize)], k: usize) -> Vec<usize> {
    pairs
        .iter()
        .filter(|&&(i, j)| i == k || j == k)
        .map(|&(i, j)| i + j - k)
        .collect()
}

/// The last particle that touches with no partner below it among `pairs`: a NaN planted in
/// its momentum that has reached its partners only is named by that particle (a kick names
/// the first non-finite one); one that spread further can be named by a lower particle.
pub fn last_without_lower_partner(pairs: &[(usize, usize)]) -> usize {
    let last = pairs
        .iter()
        .map(|&(_, j)| j)
        .max()
        .expect("a touching pair");
    (1..=last)
        .rev()
        .find(|&k| {
            let p = partners(pairs, k);
            !p.is_empty() && p.iter().all(|&j| j > k)
        })
        .expect("such a particle")
}

/// Least-squares slope of y against x.
pub fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

/// Order estimate log2(e(h) / e(h/2)) for a sequence of errors at halved steps.
pub fn orders(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

/// Format a slice in scientific notation for the measurement reports.
pub fn sci(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.3e}")).collect();
    format!("[{}]", parts.join(", "))
}

/// The `n` shards of `scene`, each run through the library's `run_shard`.
pub fn shards_of(scene: &noneq::scene::Scene, n: u64) -> Vec<noneq::shards::ShardResult> {
    (0..n)
        .map(|i| {
            let spec = noneq::engine::reducer::ShardSpec::new(i, n).expect("spec");
            noneq::shards::run_shard(scene, spec, &noneq::engine::dispatch::Observers::NONE)
                .expect("runs")
        })
        .collect()
}

/// A canonical start of the paper's sheared system from the stream (seed, i): 1000
/// Metropolis sweeps annealed from beta = 10 to the paper's beta, prepared with the first
/// dynamics (gdot0 = 0.1) of the t0 > 0 schedule.
pub fn paper_canonical(seed: u64, i: u64) -> Configuration {
    use noneq::ensemble::granular::{prepare, MetropolisParams, Preparation};
    use noneq::granular::options::Sheared;
    let prep = Preparation::Metropolis(MetropolisParams {
        sweeps: 1000,
        anneal_from_beta: 10.0,
        chain: None,
    });
    let first = paper::system(LinearDashpot { zeta: paper::ZETA }, Sheared { gdot: 0.1 });
    prepare(
        &first,
        &prep,
        paper::BETA,
        0.0,
        &mut noneq::ensemble::sample_rng(seed, i),
    )
    .config
}

/// Every sample's series of `scene` through the scene runner, in sample order, and the
/// output times.
pub fn sample_series(
    scene: &noneq::scene::Scene,
) -> (Vec<f64>, Vec<noneq::engine::series::Series>) {
    let (r, series) = run_with_series(scene);
    (r.times, series)
}

/// The scene runner's result of `scene` and every sample's series, in sample order.
pub fn run_with_series(
    scene: &noneq::scene::Scene,
) -> (
    noneq::results::RunResult,
    Vec<noneq::engine::series::Series>,
) {
    use noneq::engine::series::Series;
    let seen = std::sync::Mutex::new(Vec::<(u64, Series)>::new());
    let sample = |i: u64, x: &Series| seen.lock().expect("lock").push((i, x.clone()));
    let r = noneq::shards::run_scene(
        scene,
        &noneq::engine::dispatch::Observers {
            sample: &sample,
            ..noneq::engine::dispatch::Observers::NONE
        },
    )
    .expect("runs");
    let mut v = seen.into_inner().expect("lock");
    v.sort_by_key(|(i, _)| *i);
    (r, v.into_iter().map(|(_, x)| x).collect())
}

/// The mean of independent values with its standard error (n - 1 variance).
pub fn mean_estimate(x: &[f64]) -> noneq::stats::summary::Estimate {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
    noneq::stats::summary::Estimate::new(m, (var / n).sqrt(), n)
}

/// Runs `scene` through the scene runner and collects every sample's series through the
/// observers, in sample order.
pub fn scene_series(
    scene: &noneq::scene::Scene,
) -> (
    noneq::results::RunResult,
    Vec<(u64, noneq::engine::series::Series)>,
) {
    use noneq::engine::dispatch::Observers;
    use noneq::engine::series::Series;
    let seen = std::sync::Mutex::new(Vec::new());
    let sample = |i: u64, x: &Series| seen.lock().expect("lock").push((i, x.clone()));
    let r = noneq::shards::run_scene(
        scene,
        &Observers {
            sample: &sample,
            ..Observers::NONE
        },
    )
    .expect("runs");
    let mut v = seen.into_inner().expect("lock");
    v.sort_by_key(|(i, _)| *i);
    (r, v)
}

/// Largest bias a run-time-saving numerical choice may add (a coarser backward lattice for
/// I, tests/information_stride.rs; the paper scale's step and output interval,
/// tests/paper_scale.rs), as a fraction of the paper-scale standard error s of the same
/// quantity at the same time: a bias b = s/4 widens the root-mean-square error by
/// sqrt(1 + (b/s)^2) - 1 = 3 %, and raises the false-alarm rate of a two-sided z-gate at
/// alpha = 1e-3 (z = 3.29) to 1.5e-3 at most.
pub const BIAS_FRACTION: f64 = 0.25;

/// z of the bias's own noise in the gates of [`BIAS_FRACTION`]: the paired mean difference
/// plus 3 of its standard errors is what must fit the budget, an upper confidence bound on
/// the bias. A bias at the budget passes only if the noise pulls the mean below it by more
/// than 3 standard errors: probability 1.3e-3 per time and quantity (the miss rate the gates
/// are built on). The other side, a harmless bias failing, needs the whole bound above the
/// budget.
pub const NOISE_Z: f64 = 3.0;

/// The largest bias bound over the output times, as a fraction of the paper-scale standard
/// error: per time k, (|mean d| + NOISE_Z se(d)) / (sd(x) / sqrt(paper_samples)), with d the
/// paired differences `coarse[i][k] - fine[i][k]` over the samples i and x the values
/// `fine[i][k]`. A time where d vanishes in every sample bounds nothing and is skipped; one
/// where d does not vanish but x has no spread gives infinity (fails any budget).
pub fn worst_bias_fraction(coarse: &[Vec<f64>], fine: &[Vec<f64>], paper_samples: f64) -> f64 {
    let n = fine.len() as f64;
    let mut worst = 0.0f64;
    for k in 0..fine[0].len() {
        let x: Vec<f64> = fine.iter().map(|s| s[k]).collect();
        let d: Vec<f64> = coarse.iter().zip(fine).map(|(c, f)| c[k] - f[k]).collect();
        let d = mean_estimate(&d);
        let bias = d.value.abs() + NOISE_Z * d.std_error;
        if bias == 0.0 {
            continue;
        }
        let se_paper = mean_estimate(&x).std_error * (n / paper_samples).sqrt();
        worst = worst.max(bias / se_paper);
    }
    worst
}
