//! From a [`Plan`] to monomorphised code: one match over system x physics options x start x
//! integrator x information, ending in one generic `ensemble` function, which runs every sample of a shard
//! through the one path loop and the one reducer. Physics a scene does not use is absent
//! from the compiled step (`Elastic`, `NoShear`, a constant spring, `NoInformation`).

use super::path::{run_path, FixedSteps, LastPoint};
use super::reducer::{reduce_shard, ChunkHooks, Node, ShardSpec};
use super::series::{
    BaseSeries, SampleRecord, Series, SeriesAccumulator, SeriesContext, SeriesRecorder,
    StrainResponse,
};
use crate::cpu_time::thread_cpu_seconds;
use crate::dynamics::{Model, Split};
use crate::ensemble::granular::{prepare_sample, reflected};
use crate::ensemble::sample_rng;
use crate::ensemble::toy::GaussianStart;
use crate::error::{RunError, SimError};
use crate::granular::adjoint::AdjointLeapfrog;
use crate::granular::options::{
    Dashpot, Elastic, LinearDashpot, NoShear, Shear, Sheared, SpringLaw,
};
use crate::granular::Granular;
use crate::identities::information::{AtSwitch, BetaH, Information, NoInformation};
use crate::identities::prepared_start::{PointwiseRate, PreparedStart};
use crate::integrators::{Integrator, Leapfrog, Rk4};
use crate::observables::{Observable, Observe};
use crate::plan::{GranularPlan, OscillatorPlan, OscillatorStart, Plan, SystemPlan};
use crate::protocol::{Reversible, Segment};
use crate::scene::{FrictionSpec, IntegratorKind, StiffnessSpec};
use crate::toy::{
    ConstantStiffness, CubicFriction, Friction, LinearFriction, NoFriction, Oscillator,
    StiffnessRamp, Well,
};

/// Salt of the seed of the conjugate companion run: reverse path i draws from
/// `sample_rng(seed ^ REVERSE_SEED_SALT, i)`, a stream disjoint from every forward one.
pub const REVERSE_SEED_SALT: u64 = 0x5245_5645_5253_4500;

/// What a run reports to while it runs (progress, per-sample output).
#[derive(Clone, Copy)]
pub struct Observers<'a> {
    /// After every finished chunk, with its number of samples.
    pub chunk_done: &'a (dyn Fn(u64) + Sync),
    /// After every sample's forward path, with its index and series (called from the
    /// worker threads, in no particular order).
    pub sample: &'a (dyn Fn(u64, &Series) + Sync),
    /// Where finished chunks are kept and found again (`noneq run --resume`); `None`: not
    /// kept.
    pub store: Option<&'a dyn ChunkStore>,
    /// After every start is prepared (the forward start of sample i, and with the conjugate
    /// companion run its reverse start), with i and the worker thread's CPU seconds the
    /// preparation took (`noneq work-precision` separates the starts from the dynamics);
    /// `None`: the starts are not timed (no clock read).
    pub start_done: Option<&'a (dyn Fn(u64, f64) + Sync)>,
}

/// Keeps the accumulators of finished nodes of the reduction tree so that an interrupted
/// run can be completed (the command line's checkpoint file).
pub trait ChunkStore: Sync {
    /// The value of node `(level, index)` from an earlier run of the same scene and shard,
    /// if kept.
    fn restore(&self, level: u32, index: u64) -> Option<SeriesAccumulator>;
    /// Node `(level, index)` is finished: keep it if the store keeps that level.
    fn save(&self, level: u32, index: u64, acc: &SeriesAccumulator);
}

impl Observers<'_> {
    /// Report nothing.
    pub const NONE: Observers<'static> = Observers {
        chunk_done: &|_| {},
        sample: &|_, _| {},
        store: None,
        start_done: None,
    };
}

/// Run the samples of `shard` of `plan`, reporting to `observers`.
///
/// # Errors
/// The first failing sample (its index, step, particle and cause).
pub fn run_nodes(
    plan: &Plan,
    shard: ShardSpec,
    observers: &Observers,
) -> Result<Vec<Node<SeriesAccumulator>>, RunError> {
    let job = Job {
        plan,
        shard,
        observers: *observers,
    };
    match &plan.system {
        SystemPlan::Granular(g) => match g.spring_ramp {
            None => granular_spring(&job, g, g.system),
            Some(ramp) => granular_spring(&job, g, g.system.with_spring(ramp)),
        },
        SystemPlan::Oscillator(o) => match o.stiffness {
            StiffnessSpec::Constant { k } => oscillator_friction(&job, o, ConstantStiffness(k)),
            StiffnessSpec::Ramp { k0, k1, duration } => {
                oscillator_friction(&job, o, StiffnessRamp { k0, k1, duration })
            }
        },
    }
}

/// Which samples of which plan.
struct Job<'a> {
    plan: &'a Plan,
    shard: ShardSpec,
    observers: Observers<'a>,
}

/// The reverse run of the conjugate companion: its dynamics per segment and its start.
struct Reverse<'a, M: Model> {
    dynamics: &'a (dyn Fn(f64) -> M + Sync),
    start: &'a (dyn Fn(u64, u64) -> M::State + Sync),
}

fn granular_spring<K>(
    job: &Job,
    g: &GranularPlan,
    base: Granular<Elastic, NoShear, K>,
) -> Result<Vec<Node<SeriesAccumulator>>, RunError>
where
    K: SpringLaw + Reversible,
{
    let zeta = g.zeta;
    match (zeta > 0.0, !g.shear.is_unsheared()) {
        (true, true) => granular_model(job, g, &|gdot| {
            base.with_dashpot(LinearDashpot { zeta })
                .with_shear(Sheared { gdot })
        }),
        (true, false) => granular_model(job, g, &|_| base.with_dashpot(LinearDashpot { zeta })),
        (false, true) => granular_model(job, g, &|gdot| base.with_shear(Sheared { gdot })),
        (false, false) => granular_model(job, g, &|_| base),
    }
}

fn granular_model<D, S, K>(
    job: &Job,
    g: &GranularPlan,
    dynamics: &(dyn Fn(f64) -> Granular<D, S, K> + Sync),
) -> Result<Vec<Node<SeriesAccumulator>>, RunError>
where
    D: Dashpot,
    S: Shear,
    K: SpringLaw + Reversible,
{
    let plan = job.plan;
    let beta = plan.beta;
    let first = dynamics(plan.segments[0].gdot);
    // With reflected pairs, start 2k+1 is the mirror image of start 2k (prepared again from
    // the same stream: a function of (seed, i) alone; with a shared chain the chain cache
    // makes the second preparation free).
    let start = |seed, i: u64| match (g.reflected_pairs, i % 2) {
        (true, 1) => reflected(
            &first,
            &prepare_sample(&first, &g.start, beta, 0.0, seed, i - 1).config,
        ),
        _ => prepare_sample(&first, &g.start, beta, 0.0, seed, i).config,
    };
    // The conjugate: zeta -> -zeta, gdot -> -gdot, the spring law reversed, canonical at the
    // final strain and the final stiffness (k(0) of the reversed law).
    let reverse_dynamics = |gdot: f64| {
        let c = dynamics(-gdot).conjugate();
        c.with_spring(c.material.reversed())
    };
    let final_strain = final_strain(&plan.segments);
    let reverse_first = reverse_dynamics(-plan.segments[0].gdot);
    let reverse_start =
        |seed, i| prepare_sample(&reverse_first, &g.start, beta, final_strain, seed, i).config;
    let reverse = plan.conjugate.then_some(Reverse {
        dynamics: &reverse_dynamics,
        start: &reverse_start,
    });
    match prepared_start(plan, dynamics) {
        // Only Omega(0) of a prepared start: its gradient carried along the preparation
        // instead of a backward run at the switch (docs/physics.md 3.7(g)).
        Some(info) if carries_gradient(plan) => with_information(
            job,
            dynamics,
            &|| AdjointLeapfrog::new(beta, !info.drop_contraction),
            &start,
            reverse,
            &info,
        ),
        Some(info) => with_integrator(job, dynamics, &start, reverse, &info),
        None => with_integrator(job, dynamics, &start, reverse, &BetaH(beta)),
    }
}

/// True if the plan needs the information's rate only at the switch, by the event-timed
/// tangent, with the leapfrog: the preparation then carries the gradient of I forward
/// ([`AdjointLeapfrog`]), one transposed tangent step per preparation step instead of a
/// backward run carrying the tangent. Where I is tracked at every output time the backward
/// runs are needed anyway (the one at t = 0 is one of many), so the plain leapfrog runs.
fn carries_gradient(plan: &Plan) -> bool {
    plan.omega_at_switch && !plan.tracks_information && plan.integrator == IntegratorKind::Leapfrog
}

/// The information (40) of a start prepared by the plan's first segment (shear.t0 > 0:
/// the segment of gdot0 followed by the one of gdot1), or `None` for a canonical start at
/// t = 0.
fn prepared_start<M: Model + Clone>(
    plan: &Plan,
    dynamics: &dyn Fn(f64) -> M,
) -> Option<PreparedStart<M>> {
    let [first, second] = plan.segments.as_slice() else {
        return None;
    };
    Some(PreparedStart {
        beta: plan.beta,
        first: dynamics(first.gdot),
        second: dynamics(second.gdot),
        preparation: first.stretches.clone(),
        backward_stride: plan.information_stride,
        drop_contraction: false,
        // The event-timed tangent: second order in the backward step and ~2 backward runs per
        // evaluation (docs/physics.md 3.7(f)).
        rate: PointwiseRate::EventTangent,
    })
}

fn oscillator_friction<K: Well + Reversible>(
    job: &Job,
    o: &OscillatorPlan,
    well: K,
) -> Result<Vec<Node<SeriesAccumulator>>, RunError> {
    match o.friction {
        FrictionSpec::None => oscillator_model(
            job,
            o,
            Oscillator {
                mass: o.mass,
                well,
                friction: NoFriction,
            },
        ),
        FrictionSpec::Linear { gamma } => oscillator_model(
            job,
            o,
            Oscillator {
                mass: o.mass,
                well,
                friction: LinearFriction(gamma),
            },
        ),
        FrictionSpec::Cubic { gamma } => oscillator_model(
            job,
            o,
            Oscillator {
                mass: o.mass,
                well,
                friction: CubicFriction(gamma),
            },
        ),
    }
}

fn oscillator_model<F: Friction, K: Well + Reversible>(
    job: &Job,
    o: &OscillatorPlan,
    model: Oscillator<F, K>,
) -> Result<Vec<Node<SeriesAccumulator>>, RunError> {
    let beta = job.plan.beta;
    let dynamics = move |_: f64| model;
    let conj = model.conjugate();
    let reverse_model = Oscillator {
        well: conj.well.reversed(),
        ..conj
    };
    let reverse_dynamics = move |_: f64| reverse_model;
    let canonical =
        |m: &Oscillator<F, K>| GaussianStart::canonical(beta, m.mass, m.well.stiffness(0.0));
    let (forward_start, reverse_start) = (canonical(&model), canonical(&reverse_model));
    let reverse_sample = move |seed, i| reverse_start.sample(&mut sample_rng(seed, i));
    let reverse = job.plan.conjugate.then_some(Reverse {
        dynamics: &reverse_dynamics,
        start: &reverse_sample,
    });
    match o.start {
        OscillatorStart::Canonical => with_integrator(
            job,
            &dynamics,
            &move |seed, i| forward_start.sample(&mut sample_rng(seed, i)),
            reverse,
            &BetaH(beta),
        ),
        OscillatorStart::Gaussian(g) => with_integrator(
            job,
            &dynamics,
            &move |seed, i| g.sample(&mut sample_rng(seed, i)),
            reverse,
            &g,
        ),
    }
}

/// The strain accumulated over the whole schedule, sum of gdot times segment length.
fn final_strain(segments: &[Segment]) -> f64 {
    segments
        .iter()
        .flat_map(|s| {
            s.stretches
                .iter()
                .map(move |x| s.gdot * x.steps as f64 * x.dt)
        })
        .sum()
}

fn with_integrator<M, I>(
    job: &Job,
    dynamics: &(dyn Fn(f64) -> M + Sync),
    start: &(dyn Fn(u64, u64) -> M::State + Sync),
    reverse: Option<Reverse<M>>,
    info: &I,
) -> Result<Vec<Node<SeriesAccumulator>>, RunError>
where
    M: Split + Observe<Point = <M as Model>::State>,
    I: Information<M>,
{
    match job.plan.integrator {
        IntegratorKind::Leapfrog => {
            with_information(job, dynamics, &Leapfrog::new, start, reverse, info)
        }
        IntegratorKind::Rk4 => with_information(job, dynamics, &|| Rk4, start, reverse, info),
    }
}

/// The start's information if the plan tracks it, [`AtSwitch`] of it if only Omega at the
/// switch is needed, else [`NoInformation`] (no int Lambda, no I in the path loop).
fn with_information<M, G, I>(
    job: &Job,
    dynamics: &(dyn Fn(f64) -> M + Sync),
    new_integrator: &(dyn Fn() -> G + Sync),
    start: &(dyn Fn(u64, u64) -> M::State + Sync),
    reverse: Option<Reverse<M>>,
    info: &I,
) -> Result<Vec<Node<SeriesAccumulator>>, RunError>
where
    M: Model + Observe<Point = <M as Model>::State>,
    G: Integrator<M>,
    I: Information<M>,
{
    if job.plan.tracks_information {
        ensemble(job, dynamics, new_integrator, start, reverse, info)
    } else if job.plan.omega_at_switch {
        ensemble(
            job,
            dynamics,
            new_integrator,
            start,
            reverse,
            &AtSwitch(info),
        )
    } else {
        ensemble(
            job,
            dynamics,
            new_integrator,
            start,
            reverse,
            &NoInformation,
        )
    }
}

/// The strain-response term of the exact Lees-Edwards TTCF for the start `state` (canonical
/// at s = 0, a single segment): W(0) and the stress along the companion path tilted by the
/// plan's `strain_response_tilt` (docs/physics.md 3.6), through the one path loop.
fn strain_response<M, G>(
    plan: &Plan,
    dynamics: &(dyn Fn(f64) -> M + Sync),
    new_integrator: &(dyn Fn() -> G + Sync),
    state: &M::State,
) -> Result<StrainResponse, SimError>
where
    M: Model + Observe<Point = <M as Model>::State>,
    G: Integrator<M>,
{
    let gdot1 = plan.segments.last().map_or(0.0, |s| s.gdot);
    let first = dynamics(plan.segments.first().map_or(0.0, |s| s.gdot));
    let t_start = plan.times.first().copied().unwrap_or(0.0);
    let mut w0 = Vec::with_capacity(1);
    first.observe(state, t_start, &[Observable::TiltDerivative], &mut w0);
    let eps = plan.strain_response_tilt;
    let mut x = first
        .tilted(state, eps)
        .expect("the plan admits the strain response only for sheared cells");
    let mut rec = BaseSeries {
        base: Observable::StressXy,
        values: Vec::with_capacity(plan.times.len()),
    };
    run_path(
        dynamics,
        &mut new_integrator(),
        &NoInformation,
        &FixedSteps,
        &plan.segments,
        &mut x,
        &mut rec,
    )?;
    Ok(StrainResponse {
        gdot_beta_w0: gdot1 * plan.beta * w0[0],
        gdot1,
        eps,
        tilted: rec.values,
    })
}

/// Every sample of the job's shard: start i is `start(seed, i)` (the stream `sample_rng(seed, i)`,
/// or a shared Metropolis chain), one forward path (and with the companion run one reverse path
/// from `start(seed ^ REVERSE_SEED_SALT, i)`),
/// accumulated along the reducer's fixed tree.
fn ensemble<M, G, I>(
    job: &Job,
    dynamics: &(dyn Fn(f64) -> M + Sync),
    new_integrator: &(dyn Fn() -> G + Sync),
    start: &(dyn Fn(u64, u64) -> M::State + Sync),
    reverse: Option<Reverse<M>>,
    info: &I,
) -> Result<Vec<Node<SeriesAccumulator>>, RunError>
where
    M: Model + Observe<Point = <M as Model>::State>,
    G: Integrator<M>,
    I: Information<M>,
{
    let plan = job.plan;
    let reverse_segments: Vec<Segment> = plan
        .segments
        .iter()
        .map(|s| Segment {
            gdot: -s.gdot,
            stretches: s.stretches.clone(),
        })
        .collect();
    let ctx = SeriesContext {
        samples: plan.samples,
        keep_series: plan.keep_series,
        unit: plan.statistical_unit(),
    };
    let sim = |sample: u64| move |error: SimError| RunError::Sim { sample, error };
    let timed = |prepare: &(dyn Fn(u64, u64) -> M::State + Sync), seed: u64, i: u64| {
        let Some(done) = job.observers.start_done else {
            return prepare(seed, i);
        };
        let started = thread_cpu_seconds();
        let state = prepare(seed, i);
        done(i, thread_cpu_seconds() - started);
        state
    };
    reduce_shard(
        plan.samples,
        job.shard,
        &ctx,
        |i| {
            let mut state = timed(start, plan.seed, i);
            let mut rec = SeriesRecorder::new(&plan.observables, plan.beta, info, I::TRACKED);
            if plan.observables.iter().any(|o| o.needs_strain_response()) {
                let response =
                    strain_response(plan, dynamics, new_integrator, &state).map_err(sim(i))?;
                rec = rec.with_strain_response(response);
            }
            run_path(
                dynamics,
                &mut new_integrator(),
                info,
                &FixedSteps,
                &plan.segments,
                &mut state,
                &mut rec,
            )
            .map_err(sim(i))?;
            let reverse_work = match &reverse {
                None => None,
                Some(r) => {
                    let mut state = timed(r.start, plan.seed ^ REVERSE_SEED_SALT, i);
                    let mut last = LastPoint(None);
                    run_path(
                        r.dynamics,
                        &mut new_integrator(),
                        info,
                        &FixedSteps,
                        &reverse_segments,
                        &mut state,
                        &mut last,
                    )
                    .map_err(sim(i))?;
                    Some(last.0.map_or(f64::NAN, |p| p.int_omega))
                }
            };
            (job.observers.sample)(i, &rec.series);
            Ok(SampleRecord {
                index: i,
                series: rec.series,
                reverse_work,
            })
        },
        &ChunkHooks {
            done: job.observers.chunk_done,
            restore: &|level, index| job.observers.store.and_then(|s| s.restore(level, index)),
            save: &|level, index, acc| {
                if let Some(s) = job.observers.store {
                    s.save(level, index, acc);
                }
            },
        },
    )
}
