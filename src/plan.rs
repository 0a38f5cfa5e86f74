//! The typed plan between a scene file and the engine.
//!
//! A [`crate::scene::Scene`] is what a user writes (JSON, every field named); a [`Plan`] is
//! what the engine runs. [`Plan::from_scene`] validates the scene once and turns it into
//! types in which an impossible pairing cannot be written down: a granular system carries a
//! [`GranularStart`] (Metropolis or velocity rescaling), an oscillator an [`OscillatorStart`]
//! (canonical or Gaussian). The engine ([`crate::engine`]) never sees the scene.

use crate::ensemble::granular::Preparation;
use crate::ensemble::toy::GaussianStart;
use crate::error::SceneError;
use crate::granular::options::SpringRamp;
use crate::granular::{Granular, Material};
use crate::limits::{self, Warning};
use crate::observables::{Observable, SystemKind};
use crate::protocol::{Segment, ShearSchedule};
use crate::scene::{
    finite, positive, CurvatureReference, FrictionSpec, IntegratorKind, PreparationSpec,
    SampleFormat, Scene, StiffnessSpec, SystemSpec,
};

/// Ensembles up to this size keep every sample's series in the results.
pub const PER_SAMPLE_LIMIT: u64 = 64;

/// Times (nearest output time at or after) at which the identities are judged, when the run
/// reaches them; the run's last output time is always judged too.
pub const VERDICT_TIMES: [f64; 7] = [0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 5.0];

/// Relative slack for "this time is on the output grid" (absorbs the round-off of k * interval).
const GRID_SLACK: f64 = 1e-9;

/// A validated run.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Number of samples.
    pub samples: u64,
    /// Seed; sample i uses the stream (seed, i).
    pub seed: u64,
    /// Inverse temperature of the start (and of Omega_eq).
    pub beta: f64,
    /// The schedule of the path: stretches between output times.
    pub segments: Vec<Segment>,
    /// The output times.
    pub times: Vec<f64>,
    /// Which integrator.
    pub integrator: IntegratorKind,
    /// The backward flow of a prepared start's information takes steps this many times the
    /// preparation's from t = 0 on (`integrator.information_stride`; 1: its own lattice, and
    /// always 1 where the scene evaluates no I at the output times).
    pub information_stride: u64,
    /// The recorded observables.
    pub observables: Vec<Observable>,
    /// True if any observable needs the path integrals of the information function (the
    /// path loop then tracks int Lambda and I, and the identities are judged), or the
    /// conjugate companion run is on.
    pub tracks_information: bool,
    /// True if the information is needed only for Omega at the switch (TTCF observables
    /// without path-integral ones; [`crate::identities::information::AtSwitch`]).
    pub omega_at_switch: bool,
    /// Keep every sample's series (at most [`PER_SAMPLE_LIMIT`] samples).
    pub keep_series: bool,
    /// Output-time indices at which the identities are judged.
    pub verdict_times: Vec<usize>,
    /// Per-sample file output.
    pub per_sample: Option<PerSamplePlan>,
    /// The affine tilt of `stress_xy_ttcf_le`'s companion path (`output.strain_response_tilt`,
    /// else [`crate::observables::STRAIN_RESPONSE_TILT`]).
    pub strain_response_tilt: f64,
    /// The system and its start.
    pub system: SystemPlan,
    /// The exact value of Delta F(t) = -ln Z_t/Z_0 the IFT is compared with.
    pub reference: FreeEnergyReference,
    /// The conjugate-dynamics companion run (Crooks/BAR at the last output time).
    pub conjugate: bool,
    /// What to watch for in the results (a run goes ahead; the command line prints them).
    pub warnings: Vec<Warning>,
}

/// Per-sample output: which observables (indices into [`Plan::observables`]) at which
/// output times (indices into [`Plan::times`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PerSamplePlan {
    /// Observable indices.
    pub columns: Vec<usize>,
    /// Output-time indices.
    pub times: Vec<usize>,
    /// File format.
    pub format: SampleFormat,
}

/// The system with its start: only consistent pairings exist.
#[derive(Debug, Clone, PartialEq)]
pub enum SystemPlan {
    /// Granular spheres.
    Granular(GranularPlan),
    /// A 1D oscillator.
    Oscillator(OscillatorPlan),
}

/// A granular system.
#[derive(Debug, Clone, PartialEq)]
pub struct GranularPlan {
    /// N, L, material, pair search (elastic and unsheared: the options come below).
    pub system: Granular<crate::granular::options::Elastic, crate::granular::options::NoShear>,
    /// Dashpot zeta (0: elastic, compiled without the dashpot).
    pub zeta: f64,
    /// Shear schedule (all rates 0: compiled without shear).
    pub shear: ShearSchedule,
    /// A stiffness ramp (absent: constant spring).
    pub spring_ramp: Option<SpringRamp>,
    /// How the start is prepared.
    pub start: GranularStart,
    /// Starts in reflected pairs (`start.reflected_pairs`): sample 2k+1 is the mirror image
    /// of sample 2k's start ([`crate::ensemble::granular::reflected`]).
    pub reflected_pairs: bool,
}

/// A granular start.
pub type GranularStart = Preparation;

/// A 1D oscillator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OscillatorPlan {
    /// Mass.
    pub mass: f64,
    /// Friction law.
    pub friction: FrictionSpec,
    /// Stiffness law.
    pub stiffness: StiffnessSpec,
    /// The start.
    pub start: OscillatorStart,
}

/// An oscillator start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OscillatorStart {
    /// Canonical at the start's beta and the stiffness at t = 0 (I = beta H).
    Canonical,
    /// A Gaussian with its own information function.
    Gaussian(GaussianStart),
}

/// What Delta F(t) = -ln <e^{-int_0^t Omega}> equals exactly (docs/physics.md 3.1, 3.5),
/// in units of kT.
#[derive(Debug, Clone, PartialEq)]
pub enum FreeEnergyReference {
    /// Z_t = Z_0: an autonomous flow that maps phase space onto itself with a
    /// time-independent information (constant-stiffness oscillators with linear or no
    /// friction, unsheared granular spheres with a constant spring).
    Zero,
    /// A harmonic stiffness protocol k(t) with a canonical start: Z(t)/Z(0) = sqrt(k0/k(t)),
    /// Delta F = ln(k(t)/k0)/2 (the 1D configurational integral), whatever the friction as
    /// long as the flow is onto.
    StiffnessRatio {
        /// The stiffness law.
        stiffness: StiffnessSpec,
    },
    /// The strain free energy of a sheared granular cell from a canonical start at s = 0:
    /// Delta F = -c s(t)^2/2 with s = gdot1 t and a measured curvature c, for
    /// |s| <= `curvature.max_strain` (no reference beyond).
    StrainCurvature {
        /// The shear rate from t = 0.
        gdot: f64,
        /// The measured c and its source.
        curvature: CurvatureReference,
    },
    /// No exact value available here, and why.
    Unknown(String),
}

impl Plan {
    /// Validate `scene` and turn it into a plan; the error names the first offending field.
    pub fn from_scene(scene: &Scene) -> Result<Plan, SceneError> {
        if scene.name.trim().is_empty() {
            return Err(SceneError::new("name", "must not be empty"));
        }
        positive("integrator.dt", scene.integrator.dt)?;
        positive("duration", scene.duration)?;
        positive("start.beta", scene.start.beta)?;
        if scene.samples == 0 {
            return Err(SceneError::new("samples", "need at least one sample"));
        }
        positive("output.interval", scene.output.interval)?;
        limits::at_most(
            "samples",
            "the sample count",
            scene.samples as f64,
            limits::MAX_SAMPLES as f64,
        )?;
        if scene.integrator.dt > scene.output.interval {
            return Err(SceneError::new(
                "integrator.dt",
                format!(
                    "dt = {} is larger than output.interval = {}: steps end at every output time, so no step could be longer than the interval; set dt <= interval",
                    scene.integrator.dt, scene.output.interval
                ),
            ));
        }
        let (system, kind, shear) = system_plan(scene)?;
        let observables = scene.output.observables.clone();
        for (i, o) in observables.iter().enumerate() {
            if !o.defined_for(kind) {
                return Err(SceneError::new(
                    "output.observables",
                    format!("`{}` is not defined for this system", o.name()),
                ));
            }
            if observables[..i].contains(o) {
                return Err(SceneError::new(
                    "output.observables",
                    format!("`{}` is listed twice", o.name()),
                ));
            }
        }
        let mut warnings = costs(scene, &system, &shear)?;
        let tracks_information =
            observables.iter().any(|o| o.needs_path_integrals()) || scene.analysis.conjugate;
        let omega_at_switch =
            !tracks_information && observables.iter().any(|o| o.ttcf_of().is_some());
        if shear.t0 > 0.0 {
            prepared_start_check(
                scene,
                &system,
                shear.t0,
                tracks_information || omega_at_switch,
            )?;
        }
        warnings.extend(information_stride_check(
            scene,
            shear.t0,
            tracks_information,
        )?);
        warnings.extend(strain_response_tilt_check(scene, &observables)?);
        let segments = shear.segments(scene.duration, scene.integrator.dt, scene.output.interval);
        let times = output_times(&segments);
        let per_sample = per_sample_plan(scene, &times)?;
        let reference = reference(scene, &system, &shear)?;
        let conjugate = scene.analysis.conjugate;
        if conjugate {
            conjugate_check(scene, &system)?;
        }
        if scene.start.reflected_pairs {
            reflected_pairs_check(scene, &system)?;
        }
        shared_chain_check(scene, &system)?;
        let verdict_times = verdict_times(&times, tracks_information);
        Ok(Plan {
            samples: scene.samples,
            seed: scene.seed,
            beta: scene.start.beta,
            segments,
            times,
            integrator: scene.integrator.kind,
            // Inert (and warned about) without a prepared start's I at the output times.
            information_stride: match scene.integrator.information_stride {
                Some(k) if shear.t0 > 0.0 && tracks_information => k,
                _ => 1,
            },
            observables,
            tracks_information,
            omega_at_switch,
            keep_series: scene.samples <= PER_SAMPLE_LIMIT,
            verdict_times,
            per_sample,
            strain_response_tilt: scene
                .output
                .strain_response_tilt
                .unwrap_or(crate::observables::STRAIN_RESPONSE_TILT),
            system,
            reference,
            conjugate,
            warnings,
        })
    }

    /// What every accumulator of this run looks like (shard files are checked against it).
    pub fn accumulator_shape(&self) -> crate::engine::series::AccumulatorShape {
        crate::engine::series::AccumulatorShape {
            observables: self.observables.len(),
            times: self.times.len(),
            tracked: self.tracks_information,
            conjugate: self.conjugate,
            keep_series: self.keep_series,
            unit: self.statistical_unit(),
        }
    }

    /// True if the starts come in reflected pairs: the accumulators then hold pair means.
    pub fn reflected_pairs(&self) -> bool {
        matches!(&self.system, SystemPlan::Granular(g) if g.reflected_pairs)
    }

    /// Samples per statistical unit, the blocks of consecutive samples whose means the
    /// accumulators hold: 2 with reflected pairs (a pair is one draw of the symmetrised
    /// start), the starts of one shared chain (consecutive starts of a chain are correlated,
    /// chains are independent, so the errors are taken across chains; docs/physics.md 4),
    /// their least common multiple with both, else 1.
    pub fn statistical_unit(&self) -> u64 {
        statistical_unit(&self.system)
    }

    /// Total integration steps of one path.
    pub fn steps_per_sample(&self) -> u64 {
        self.segments.iter().map(Segment::steps).sum()
    }
}

/// The output times of `segments`: the start, then every stretch end.
fn output_times(segments: &[Segment]) -> Vec<f64> {
    let mut times = Vec::new();
    if let Some(first) = segments.first().and_then(|s| s.stretches.first()) {
        times.push(first.start);
    }
    for s in segments.iter().flat_map(|s| &s.stretches) {
        times.push(s.start + s.steps as f64 * s.dt);
    }
    times
}

/// The output indices nearest at or after each of [`VERDICT_TIMES`] (from t = 0), and the
/// last one; none if the run does not track the information function.
fn verdict_times(times: &[f64], tracked: bool) -> Vec<usize> {
    if !tracked || times.len() < 2 {
        return Vec::new();
    }
    let mut out: Vec<usize> = VERDICT_TIMES
        .iter()
        .filter_map(|&target| times.iter().position(|&t| t >= target * (1.0 - GRID_SLACK)))
        .collect();
    out.push(times.len() - 1);
    out.sort_unstable();
    out.dedup();
    out
}

fn system_plan(scene: &Scene) -> Result<(SystemPlan, SystemKind, ShearSchedule), SceneError> {
    match (&scene.system, scene.start.preparation) {
        (SystemSpec::Granular(g), prep) => {
            g.validate()?;
            let start = match prep {
                PreparationSpec::Metropolis(m) => {
                    m.validate("start.preparation.metropolis")?;
                    Preparation::Metropolis(m)
                }
                PreparationSpec::VelocityRescaling(r) => {
                    positive("start.preparation.velocity_rescaling.dt", r.dt)?;
                    crate::scene::non_negative(
                        "start.preparation.velocity_rescaling.zeta",
                        r.zeta,
                    )?;
                    Preparation::VelocityRescaling(r)
                }
                _ => {
                    return Err(SceneError::new(
                        "start.preparation",
                        "a granular start is `metropolis` (canonical) or `velocity_rescaling`",
                    ))
                }
            };
            let length = g.length()?;
            let material = Material {
                mass: g.mass,
                diameter: g.diameter,
                stiffness: g.stiffness,
            };
            let search = g.pair_search.unwrap_or_default();
            let plan = GranularPlan {
                system: Granular::new(g.n, length, material).with_search(search),
                zeta: g.zeta,
                shear: g.shear,
                spring_ramp: g
                    .stiffness_ramp
                    .map(|r| SpringRamp::new(material, r.k1, r.duration)),
                start,
                reflected_pairs: scene.start.reflected_pairs,
            };
            Ok((SystemPlan::Granular(plan), SystemKind::Granular, g.shear))
        }
        (SystemSpec::Oscillator(o), prep) => {
            o.validate()?;
            let start = match prep {
                PreparationSpec::Canonical => OscillatorStart::Canonical,
                PreparationSpec::Gaussian(g) => {
                    finite("start.preparation.gaussian.x_mean", g.x_mean)?;
                    finite("start.preparation.gaussian.p_mean", g.p_mean)?;
                    positive("start.preparation.gaussian.x_std", g.x_std)?;
                    positive("start.preparation.gaussian.p_std", g.p_std)?;
                    OscillatorStart::Gaussian(g)
                }
                _ => {
                    return Err(SceneError::new(
                        "start.preparation",
                        "an oscillator start is `canonical` or `gaussian`",
                    ))
                }
            };
            let plan = OscillatorPlan {
                mass: o.mass,
                friction: o.friction,
                stiffness: o.stiffness,
                start,
            };
            Ok((
                SystemPlan::Oscillator(plan),
                SystemKind::Oscillator,
                ShearSchedule::NONE,
            ))
        }
    }
}

fn per_sample_plan(scene: &Scene, times: &[f64]) -> Result<Option<PerSamplePlan>, SceneError> {
    let Some(spec) = &scene.output.per_sample else {
        return Ok(None);
    };
    let columns = spec
        .observables
        .iter()
        .map(|o| {
            scene
                .output
                .observables
                .iter()
                .position(|x| x == o)
                .ok_or_else(|| {
                    SceneError::new(
                        "output.per_sample.observables",
                        format!("`{}` is not among output.observables", o.name()),
                    )
                })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let times = match &spec.times {
        None => (0..times.len()).collect(),
        Some(wanted) => wanted
            .iter()
            .map(|&w| {
                finite("output.per_sample.times", w)?;
                times
                    .iter()
                    .position(|&t| (t - w).abs() <= GRID_SLACK * scene.output.interval.max(t.abs()))
                    .ok_or_else(|| {
                        SceneError::new(
                            "output.per_sample.times",
                            format!("{w} is not an output time (k * output.interval or the end of the run)"),
                        )
                    })
            })
            .collect::<Result<Vec<_>, _>>()?,
    };
    Ok(Some(PerSamplePlan {
        columns,
        times,
        format: spec.format,
    }))
}

fn reference(
    scene: &Scene,
    system: &SystemPlan,
    shear: &ShearSchedule,
) -> Result<FreeEnergyReference, SceneError> {
    use FreeEnergyReference::*;
    let curvature = scene.analysis.strain_curvature.clone();
    if let Some(c) = &curvature {
        finite("analysis.strain_curvature.value", c.value)?;
        positive("analysis.strain_curvature.std_error", c.std_error)?;
        positive("analysis.strain_curvature.max_strain", c.max_strain)?;
    }
    Ok(match system {
        SystemPlan::Oscillator(o) => match (o.friction, o.stiffness, o.start) {
            (FrictionSpec::Cubic { gamma }, _, _) if gamma > 0.0 => Unknown(
                "friction -gamma p^3 is not onto: <e^{-int Omega}> is the probability of a past of length t, below 1 (docs/physics.md 3.5)".into(),
            ),
            (_, StiffnessSpec::Constant { .. }, _) => Zero,
            (_, StiffnessSpec::Ramp { .. }, OscillatorStart::Canonical) => StiffnessRatio {
                stiffness: o.stiffness,
            },
            (_, StiffnessSpec::Ramp { .. }, OscillatorStart::Gaussian(_)) => Unknown(
                "a Gaussian start's information does not follow the protocol".into(),
            ),
        },
        SystemPlan::Granular(g) => {
            let sheared = !shear.is_unsheared();
            match (sheared, g.spring_ramp.is_some(), curvature) {
                (false, false, _) => Zero,
                (true, false, Some(c)) => StrainCurvature {
                    gdot: shear.gdot1,
                    curvature: c,
                },
                (true, false, None) => Unknown(
                    "ln Z(beta, s)/Z(beta, 0) has no closed form: measure it with `noneq strain-free-energy` and give it as analysis.strain_curvature".into(),
                ),
                (_, true, _) => Unknown(
                    "the granular stiffness ramp's Delta F comes from thermodynamic integration (tests/identities_jarzynski_granular.rs)".into(),
                ),
            }
        }
    })
}

/// The conjugate companion run needs I = beta H (a canonical start) and a protocol whose
/// time reverse is again a protocol of the model (a ramp that ends with the run).
fn conjugate_check(scene: &Scene, system: &SystemPlan) -> Result<(), SceneError> {
    let field = "analysis.conjugate";
    let ramp_ends_with_run = |d: f64| (d - scene.duration).abs() <= GRID_SLACK * d;
    match system {
        SystemPlan::Oscillator(o) => {
            if !matches!(o.start, OscillatorStart::Canonical) {
                return Err(SceneError::new(
                    field,
                    "Crooks/BAR needs a canonical start (I = beta H)",
                ));
            }
            if let StiffnessSpec::Ramp { duration, .. } = o.stiffness {
                if !ramp_ends_with_run(duration) {
                    return Err(SceneError::new(
                        field,
                        format!("the reversed ramp is a protocol of the model only if the ramp lasts the whole run: stiffness.duration = {duration}, duration = {}", scene.duration),
                    ));
                }
            }
        }
        SystemPlan::Granular(g) => {
            if !matches!(g.start, Preparation::Metropolis(_)) {
                return Err(SceneError::new(
                    field,
                    "Crooks/BAR needs a canonical (metropolis) start",
                ));
            }
            if let Some(r) = g.spring_ramp {
                if !ramp_ends_with_run(r.duration) {
                    return Err(SceneError::new(
                        field,
                        format!("the reversed ramp is a protocol of the model only if the ramp lasts the whole run: stiffness_ramp.duration = {}, duration = {}", r.duration, scene.duration),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The scene's size, cost and stability against [`crate::limits`], before anything is
/// allocated; returns the warnings of a scene that passes.
fn costs(
    scene: &Scene,
    system: &SystemPlan,
    shear: &ShearSchedule,
) -> Result<Vec<Warning>, SceneError> {
    let span = shear.t0 + scene.duration;
    let (dt, interval) = (scene.integrator.dt, scene.output.interval);
    let times = span / interval + 1.0;
    // A run dominated by its shear stretch before t = 0 is too long because of t0.
    let field = |own: &'static str| {
        if shear.t0 > scene.duration {
            "system.granular.shear.t0"
        } else {
            own
        }
    };
    limits::at_most(
        field("output.interval"),
        "the number of output times (t0 + duration) / interval",
        times,
        limits::MAX_OUTPUT_TIMES,
    )?;
    let (particles, omega) = match system {
        SystemPlan::Granular(g) => {
            let m = g.system.material;
            let k = g.spring_ramp.map_or(m.stiffness, |r| r.k1.max(m.stiffness));
            (g.system.n as f64, (2.0 * k / m.mass).sqrt())
        }
        SystemPlan::Oscillator(o) => {
            let k = match o.stiffness {
                StiffnessSpec::Constant { k } => k,
                StiffnessSpec::Ramp { k0, k1, .. } => k0.max(k1),
            };
            (1.0, (k / o.mass).sqrt())
        }
    };
    limits::at_most(
        field("integrator.dt"),
        "the particle-steps per sample N (t0 + duration) / dt",
        particles * span / dt,
        limits::MAX_PARTICLE_STEPS_PER_SAMPLE,
    )?;
    let (name, stability) = match scene.integrator.kind {
        IntegratorKind::Leapfrog => ("leapfrog", limits::LEAPFROG_STABILITY),
        IntegratorKind::Rk4 => ("RK4", limits::RK4_STABILITY),
    };
    limits::stable_step("integrator.dt", dt, omega, stability, name)?;
    if let Some(stride) = scene.integrator.information_stride {
        let field = "integrator.information_stride";
        limits::stable_step(field, dt * stride as f64, omega, stability, name).map_err(|e| {
            SceneError::new(
                field,
                format!("the backward step {stride} x integrator.dt: {}", e.reason),
            )
        })?;
    }
    let tracked = scene
        .output
        .observables
        .iter()
        .any(|o| o.needs_path_integrals())
        || scene.analysis.conjugate;
    let per_time = scene.output.observables.len() as f64 * MOMENT_BYTES
        + if tracked {
            2.0 * 8.0 * (crate::stats::tail::hill_k(scene.samples) as f64 + 1.0)
        } else {
            0.0
        };
    limits::at_most(
        "samples",
        "the memory of one accumulator in bytes, output times x (observables x 24 + 16 (sqrt(samples) + 1) for the identities)",
        times * per_time,
        limits::MAX_ACCUMULATOR_BYTES,
    )?;
    let mut warnings = Vec::new();
    if scene.samples == 1 {
        warnings.push(Warning {
            field: "samples".into(),
            message: "one sample: every error bar is missing (null) and no gate can decide".into(),
        });
    }
    if let (SystemPlan::Granular(g), SystemSpec::Granular(spec)) = (system, &scene.system) {
        match g.start {
            Preparation::Metropolis(m) => {
                let n = particles;
                limits::at_most(
                    "start.preparation.metropolis.sweeps",
                    "the Metropolis pair energies per start sweeps x N x N",
                    m.sweeps as f64 * n * n,
                    limits::MAX_START_PAIR_ENERGIES,
                )?;
                if m.sweeps == 0 {
                    warnings.push(Warning {
                        field: "start.preparation.metropolis.sweeps".into(),
                        message: "0 sweeps: the start is the initial lattice with Maxwell-Boltzmann momenta, not a canonical state".into(),
                    });
                }
            }
            Preparation::VelocityRescaling(r) => limits::stable_step(
                "start.preparation.velocity_rescaling.dt",
                r.dt,
                omega,
                limits::LEAPFROG_STABILITY,
                "leapfrog",
            )?,
        }
        let thermal_step = (1.0 / (scene.start.beta * spec.mass)).sqrt() * dt;
        if thermal_step > spec.diameter {
            return Err(SceneError::new(
                "start.beta",
                format!(
                    "at 1/beta = {:.3e} a thermal particle moves sqrt(kT/m) dt = {thermal_step:.3e} per step, more than a diameter ({}): no contact can be resolved",
                    1.0 / scene.start.beta,
                    spec.diameter
                ),
            ));
        }
        let phi = particles * std::f64::consts::PI * spec.diameter.powi(3)
            / (6.0 * g.system.length.powi(3));
        if phi > limits::RANDOM_CLOSE_PACKING {
            warnings.push(Warning {
                field: "system.granular.volume_fraction".into(),
                message: format!(
                    "phi = {phi:.3} is past random close packing ({}): every configuration overlaps (the paper's 0.66 is too)",
                    limits::RANDOM_CLOSE_PACKING
                ),
            });
        }
    }
    Ok(warnings)
}

/// Bytes of one observable's streaming moments at one output time (count, mean, M2).
const MOMENT_BYTES: f64 = 24.0;

/// A start prepared by t0 of the first dynamics: the path integrals use the information
/// (40) by the backward flow of that dynamics (docs/physics.md 3.7), which needs the
/// time-reversible leapfrog and a constant spring; the conjugate companion run needs a
/// canonical start at t = 0.
fn prepared_start_check(
    scene: &Scene,
    system: &SystemPlan,
    t0: f64,
    tracks_information: bool,
) -> Result<(), SceneError> {
    use crate::identities::prepared_start::{PREPARED_START_ACCURACY, PREPARED_START_T0_LIMIT};
    if scene.analysis.conjugate {
        return Err(SceneError::new(
            "analysis.conjugate",
            "Crooks/BAR needs a canonical start at t = 0, i.e. shear.t0 = 0",
        ));
    }
    if !tracks_information {
        return Ok(());
    }
    if let Some(o) = scene
        .output
        .observables
        .iter()
        .find(|o| o.needs_strain_response())
    {
        return Err(SceneError::new(
            "output.observables",
            format!(
                "`{}` is the exact response from a canonical start at strain 0, i.e. shear.t0 = 0",
                o.name()
            ),
        ));
    }
    if t0 > PREPARED_START_T0_LIMIT {
        return Err(SceneError::new(
            "system.granular.shear.t0",
            format!("t0 = {t0}: beyond t0 = {PREPARED_START_T0_LIMIT} the backward flow of the information (40) amplifies round-off past {PREPARED_START_ACCURACY} kT in double precision (Lyapunov growth, tests/backward_stability.rs)"),
        ));
    }
    if !matches!(scene.integrator.kind, IntegratorKind::Leapfrog) {
        return Err(SceneError::new(
            "integrator.kind",
            "with shear.t0 > 0 the information (40) runs the first dynamics backward, which only the time-reversible leapfrog inverts",
        ));
    }
    if let SystemPlan::Granular(g) = system {
        if g.spring_ramp.is_some() {
            return Err(SceneError::new(
                "system.granular.stiffness_ramp",
                "a stiffness ramp with shear.t0 > 0 is not supported (the backward flow would have to run the ramp back)",
            ));
        }
    }
    Ok(())
}

/// `integrator.information_stride`: at least 1; above 1 without a prepared start's
/// information evaluated at the output times it has nothing to coarsen, which is a warning
/// (a scene derived from paper-fig2 with other observables still runs). Its stability is
/// checked with the step's in [`costs`].
fn information_stride_check(
    scene: &Scene,
    t0: f64,
    tracks_information: bool,
) -> Result<Option<Warning>, SceneError> {
    let field = "integrator.information_stride";
    match scene.integrator.information_stride {
        None | Some(1) => Ok(None),
        Some(0) => Err(SceneError::new(field, "must be at least 1 (1: the preparation's own lattice)")),
        Some(_) if t0 <= 0.0 || !tracks_information => Ok(Some(Warning {
            field: field.into(),
            message: "no effect: only a prepared start (system.granular.shear.t0 > 0) whose information is evaluated at the output times (path-integral observables) has a backward flow to coarsen".into(),
        })),
        Some(_) => Ok(None),
    }
}

/// `output.strain_response_tilt`: a finite tilt in (0, [`limits::MAX_STRAIN_RESPONSE_TILT`]]; without
/// `stress_xy_ttcf_le` it has no companion path to tilt, which is a warning.
fn strain_response_tilt_check(
    scene: &Scene,
    observables: &[Observable],
) -> Result<Option<Warning>, SceneError> {
    let field = "output.strain_response_tilt";
    let Some(eps) = scene.output.strain_response_tilt else {
        return Ok(None);
    };
    crate::scene::positive(field, eps)?;
    if eps > limits::MAX_STRAIN_RESPONSE_TILT {
        return Err(SceneError::new(
            field,
            format!("must be at most {} (a larger tilt is no longer a strain derivative of the start), got {eps}", limits::MAX_STRAIN_RESPONSE_TILT),
        ));
    }
    Ok(
        (!observables.iter().any(|o| o.needs_strain_response())).then(|| Warning {
            field: field.into(),
            message: "no effect: only `stress_xy_ttcf_le` has a companion path to tilt".into(),
        }),
    )
}

/// Reflected pairs (`start.reflected_pairs`) need a granular canonical start at strain 0
/// (the mirror image x -> -x, p_x -> -p_x maps that ensemble onto itself, and maps strain s
/// to -s), an even sample count of at least 4 (pairs are the statistical units), and no conjugate
/// companion (its works are per sample).
fn reflected_pairs_check(scene: &Scene, system: &SystemPlan) -> Result<(), SceneError> {
    let field = "start.reflected_pairs";
    match system {
        SystemPlan::Oscillator(_) => Err(SceneError::new(
            field,
            "reflected pairs are the mirror image x -> -x of a granular start",
        )),
        SystemPlan::Granular(g) if !matches!(g.start, Preparation::Metropolis(_)) => Err(
            SceneError::new(field, "reflected pairs need a canonical (metropolis) start"),
        ),
        _ if scene.samples % 2 == 1 || scene.samples < 4 => Err(SceneError::new(
            "samples",
            format!(
                "{} samples with start.reflected_pairs: the pairs are the statistical units, so the count must be even and at least 4 (two pairs, for an error bar)",
                scene.samples
            ),
        )),
        _ if scene.analysis.conjugate => Err(SceneError::new(
            "analysis.conjugate",
            "Crooks/BAR uses every sample's work, not pair means: not with start.reflected_pairs",
        )),
        _ => Ok(()),
    }
}

/// [`Plan::statistical_unit`] of a system.
fn statistical_unit(system: &SystemPlan) -> u64 {
    let SystemPlan::Granular(g) = system else {
        return 1;
    };
    let pairs = if g.reflected_pairs { 2 } else { 1 };
    let chain = match &g.start {
        Preparation::Metropolis(m) => m.chain.map_or(1, |c| c.starts),
        _ => 1,
    };
    lcm(pairs, chain)
}

/// Starts from shared chains (`start.preparation.metropolis.chain`): the statistical units
/// are whole chains ([`Plan::statistical_unit`]), so `samples` must be a multiple of the
/// unit with at least two units (an error bar), and Crooks/BAR, which uses every sample's
/// work as an independent draw, is refused.
fn shared_chain_check(scene: &Scene, system: &SystemPlan) -> Result<(), SceneError> {
    let SystemPlan::Granular(g) = system else {
        return Ok(());
    };
    if !matches!(&g.start, Preparation::Metropolis(m) if m.chain.is_some()) {
        return Ok(());
    }
    let unit = statistical_unit(system);
    if !scene.samples.is_multiple_of(unit) || scene.samples < 2 * unit {
        return Err(SceneError::new(
            "samples",
            format!(
                "{} samples from shared chains: the chains ({unit} samples each{}) are the statistical units, so the count must be a multiple of {unit} and at least {}",
                scene.samples,
                if g.reflected_pairs { ", whole reflected pairs" } else { "" },
                2 * unit
            ),
        ));
    }
    if scene.analysis.conjugate {
        return Err(SceneError::new(
            "analysis.conjugate",
            "Crooks/BAR uses every sample's work as an independent draw: not with starts from a shared chain (start.preparation.metropolis.chain)",
        ));
    }
    Ok(())
}

/// Least common multiple of two positive integers.
fn lcm(a: u64, b: u64) -> u64 {
    let (mut x, mut y) = (a, b);
    while y != 0 {
        (x, y) = (y, x % y);
    }
    a / x * b
}
