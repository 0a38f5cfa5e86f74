//! Scene files: a JSON description of one simulation (system, start, integrator, output).
//! Unknown fields are refused; every value is validated with a message naming its field.

use crate::ensemble::granular::{MetropolisParams, Preparation, RescalingParams};
use crate::ensemble::toy::GaussianStart;
use crate::error::SceneError;
use crate::granular::box_length;
use crate::granular::neighbors::PairSearch;
use crate::observables::Observable;
use crate::plan::Plan;
use crate::protocol::ShearSchedule;
use serde::{Deserialize, Serialize};

/// One simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short name.
    pub name: String,
    /// What the scene is for.
    #[serde(default)]
    pub description: String,
    /// The system simulated.
    pub system: SystemSpec,
    /// The initial ensemble.
    pub start: StartSpec,
    /// Integrator and step.
    pub integrator: IntegratorSpec,
    /// Length of the run after t = 0 (the shear stretch -t0 <= t < 0 comes before).
    pub duration: f64,
    /// What is recorded.
    pub output: OutputSpec,
    /// Number of independent samples.
    #[serde(default = "one")]
    pub samples: u64,
    /// Seed of the run; sample i uses the stream (seed, i).
    #[serde(default)]
    pub seed: u64,
    /// Analyses beyond the observables: the conjugate-dynamics companion run (Crooks/BAR)
    /// and a reference for the exact statement of the IFT.
    #[serde(default, skip_serializing_if = "AnalysisSpec::is_default")]
    pub analysis: AnalysisSpec,
}

/// Analyses of a run beyond its observables.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSpec {
    /// Also run the conjugate dynamics (zeta -> -zeta, gdot -> -gdot, protocol reversed)
    /// from canonical starts at the final strain and protocol, one reverse path per sample,
    /// and report Crooks' theorem and the BAR estimate of Delta F at the last output time
    /// (paper Eq. (22); docs/physics.md 3.4).
    #[serde(default)]
    pub conjugate: bool,
    /// The strain free energy the exact IFT is compared with, where no closed form exists
    /// (sheared granular scenes): ln Z(beta, s)/Z(beta, 0) = c s^2 / 2 near s = 0.
    #[serde(default)]
    pub strain_curvature: Option<CurvatureReference>,
}

impl AnalysisSpec {
    fn is_default(&self) -> bool {
        *self == AnalysisSpec::default()
    }
}

/// A measured curvature c = d^2 ln Z(beta, s)/ds^2 at s = 0, with its standard error and the
/// command that produced it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurvatureReference {
    /// c.
    pub value: f64,
    /// Standard error of c.
    pub std_error: f64,
    /// The largest strain |s| at which the quadratic c s^2/2 was checked against the
    /// thermodynamic-integration profile (beyond it ln Z(s) curves away and the exact
    /// verdicts report no reference).
    pub max_strain: f64,
    /// How it was measured (a command anyone can rerun).
    pub source: String,
}

fn one() -> u64 {
    1
}
fn unit() -> f64 {
    1.0
}

/// The system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SystemSpec {
    /// Sheared spring-dashpot spheres.
    Granular(GranularSpec),
    /// A 1D oscillator.
    Oscillator(OscillatorSpec),
}

/// Granular system parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GranularSpec {
    /// Number of particles.
    pub n: usize,
    /// Volume fraction phi (gives L = (N pi d^3 / 6 phi)^(1/3)); exclusive with `box_length`.
    #[serde(default)]
    pub volume_fraction: Option<f64>,
    /// Cubic cell edge L; exclusive with `volume_fraction`.
    #[serde(default)]
    pub box_length: Option<f64>,
    /// Mass m.
    #[serde(default = "unit")]
    pub mass: f64,
    /// Diameter d.
    #[serde(default = "unit")]
    pub diameter: f64,
    /// Spring constant k (k0 of a ramp).
    #[serde(default = "unit")]
    pub stiffness: f64,
    /// A linear stiffness ramp k0 = `stiffness` -> `k1` over `duration` from t = 0 (a
    /// Jarzynski protocol); absent: constant k.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness_ramp: Option<SpringRampSpec>,
    /// Dashpot zeta (0: elastic).
    #[serde(default)]
    pub zeta: f64,
    /// Shear-rate schedule.
    #[serde(default = "no_shear")]
    pub shear: ShearSchedule,
    /// Pair search; the Verlet list if absent.
    #[serde(default)]
    pub pair_search: Option<PairSearch>,
}

/// A linear stiffness ramp of the granular spring.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringRampSpec {
    /// Final stiffness k1.
    pub k1: f64,
    /// Ramp duration.
    pub duration: f64,
}

fn no_shear() -> ShearSchedule {
    ShearSchedule::NONE
}

/// Oscillator parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OscillatorSpec {
    /// Mass m.
    #[serde(default = "unit")]
    pub mass: f64,
    /// Friction law.
    pub friction: FrictionSpec,
    /// Stiffness law.
    pub stiffness: StiffnessSpec,
}

/// Friction laws of the oscillator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum FrictionSpec {
    /// f = 0.
    None,
    /// f = -gamma p.
    Linear {
        /// gamma.
        gamma: f64,
    },
    /// f = -gamma p^3.
    Cubic {
        /// gamma.
        gamma: f64,
    },
}

/// Stiffness laws of the oscillator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum StiffnessSpec {
    /// Constant k.
    Constant {
        /// k.
        k: f64,
    },
    /// Linear ramp k0 -> k1 over `duration`.
    Ramp {
        /// Initial k.
        k0: f64,
        /// Final k.
        k1: f64,
        /// Ramp duration.
        duration: f64,
    },
}

/// The initial ensemble.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// Inverse temperature beta of the reference canonical state (also the beta of Omega_eq).
    pub beta: f64,
    /// How samples are drawn.
    pub preparation: PreparationSpec,
    /// Draw the starts in reflected pairs: sample 2k+1 starts at the mirror image
    /// (x -> -x, p_x -> -p_x) of sample 2k's start, so each pair's sigma_xy(0) and the shear
    /// part of Omega(0) cancel exactly (granular, canonical at strain 0; docs/physics.md 3.6,
    /// "Reflected pairs"). Statistics are then over pair means.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub reflected_pairs: bool,
}

/// How samples are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PreparationSpec {
    /// Exact canonical draw (oscillators).
    Canonical,
    /// A Gaussian in (x, p) with the given means and widths (oscillators).
    Gaussian(GaussianStart),
    /// Canonical by Metropolis Monte Carlo (granular).
    Metropolis(MetropolisParams),
    /// The paper's velocity rescaling, non-canonical (granular).
    VelocityRescaling(RescalingParams),
}

impl PreparationSpec {
    /// The granular preparation, if this is one.
    pub fn granular(&self) -> Option<Preparation> {
        match *self {
            PreparationSpec::Metropolis(p) => Some(Preparation::Metropolis(p)),
            PreparationSpec::VelocityRescaling(p) => Some(Preparation::VelocityRescaling(p)),
            _ => None,
        }
    }
}

/// Integrator choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorKind {
    /// The paper's leapfrog (implicit dashpot half kick).
    Leapfrog,
    /// Reference RK4.
    Rk4,
}

/// Integrator and step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorSpec {
    /// Which integrator.
    pub kind: IntegratorKind,
    /// Time step.
    pub dt: f64,
    /// With a prepared start (`system.granular.shear.t0` > 0) whose information I is
    /// evaluated at the output times: the backward flow that evaluates I from t = 0 on takes
    /// steps this many times longer than the preparation's (ceil(n / stride) equal steps over
    /// t0 instead of the preparation's n). Absent or 1: the preparation's own lattice
    /// reversed, the exact inverse of the forward map (docs/physics.md 3.7(c), (h)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub information_stride: Option<u64>,
}

/// What is recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Time between records: the output times are k * interval, whatever dt is (a step
    /// that would straddle an output time is shortened, see `protocol::ShearSchedule::segments`).
    pub interval: f64,
    /// The observables.
    pub observables: Vec<Observable>,
    /// Every sample's values of chosen observables at chosen times, streamed to a file
    /// (`noneq run` writes DIR/samples.csv or DIR/samples.jsonl).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub per_sample: Option<PerSampleSpec>,
    /// The affine tilt eps of the companion path of `stress_xy_ttcf_le` (its strain term
    /// d sigma/ds is the one-sided difference (sigma_eps - sigma)/eps); absent:
    /// [`crate::observables::STRAIN_RESPONSE_TILT`], whose doc says why 1e-6. A larger tilt
    /// trades a truncation eps/2 <d^2 sigma/ds^2> for less contact-event noise (that noise's
    /// variance goes like 1/eps), which is what a paired comparison of two runs wants
    /// (tests/paper_scale.rs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strain_response_tilt: Option<f64>,
}

/// Per-sample output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerSampleSpec {
    /// Which observables (each must be among `output.observables`).
    pub observables: Vec<Observable>,
    /// At which times (each an output time k * interval, or the run's end); absent: all.
    #[serde(default)]
    pub times: Option<Vec<f64>>,
    /// File format.
    #[serde(default)]
    pub format: SampleFormat,
}

/// Format of the per-sample file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SampleFormat {
    /// One line per sample and time: `sample,t,<observables>`.
    #[default]
    Csv,
    /// One JSON object per sample: `{"sample": i, "t": [...], "<observable>": [...]}`.
    JsonLines,
}

pub(crate) fn positive(field: &str, v: f64) -> Result<(), SceneError> {
    if !v.is_finite() {
        Err(SceneError::new(
            field,
            format!("must be a finite number, got {v}"),
        ))
    } else if v <= 0.0 {
        Err(SceneError::new(field, format!("must be > 0, got {v}")))
    } else {
        Ok(())
    }
}

pub(crate) fn non_negative(field: &str, v: f64) -> Result<(), SceneError> {
    if !v.is_finite() || v < 0.0 {
        Err(SceneError::new(
            field,
            format!("must be a finite number >= 0, got {v}"),
        ))
    } else {
        Ok(())
    }
}

pub(crate) fn finite(field: &str, v: f64) -> Result<(), SceneError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(SceneError::new(
            field,
            format!("must be a finite number, got {v}"),
        ))
    }
}

impl GranularSpec {
    /// The cell edge L from `box_length` or `volume_fraction`.
    pub fn length(&self) -> Result<f64, SceneError> {
        match (self.box_length, self.volume_fraction) {
            (Some(l), None) => {
                positive("system.granular.box_length", l)?;
                Ok(l)
            }
            (None, Some(phi)) => {
                positive("system.granular.volume_fraction", phi)?;
                Ok(box_length(self.n, phi, self.diameter))
            }
            _ => Err(SceneError::new(
                "system.granular.volume_fraction",
                "give exactly one of `volume_fraction` and `box_length`",
            )),
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SceneError> {
        if self.n < 2 {
            return Err(SceneError::new(
                "system.granular.n",
                format!("need at least 2 particles, got {}", self.n),
            ));
        }
        crate::limits::at_most(
            "system.granular.n",
            "the particle number",
            self.n as f64,
            crate::limits::MAX_PARTICLES as f64,
        )?;
        positive("system.granular.mass", self.mass)?;
        positive("system.granular.diameter", self.diameter)?;
        positive("system.granular.stiffness", self.stiffness)?;
        non_negative("system.granular.zeta", self.zeta)?;
        let l = self.length()?;
        if l < 2.0 * self.diameter {
            return Err(SceneError::new(
                "system.granular.box_length",
                format!(
                    "the cell edge L = {l} is smaller than 2 diameters ({}): the minimum image would miss contacts",
                    2.0 * self.diameter
                ),
            ));
        }
        if let Some(r) = self.stiffness_ramp {
            positive("system.granular.stiffness_ramp.k1", r.k1)?;
            positive("system.granular.stiffness_ramp.duration", r.duration)?;
        }
        let s = &self.shear;
        finite("system.granular.shear.gdot0", s.gdot0)?;
        finite("system.granular.shear.gdot1", s.gdot1)?;
        non_negative("system.granular.shear.t0", s.t0)?;
        if self.pair_search == Some(PairSearch::CellList) && (l / self.diameter).floor() < 4.0 {
            return Err(SceneError::new(
                "system.granular.pair_search",
                format!(
                    "the cell list needs L >= 4 d, got L/d = {}",
                    l / self.diameter
                ),
            ));
        }
        Ok(())
    }
}

impl OscillatorSpec {
    pub(crate) fn validate(&self) -> Result<(), SceneError> {
        positive("system.oscillator.mass", self.mass)?;
        match self.friction {
            FrictionSpec::None => {}
            FrictionSpec::Linear { gamma } | FrictionSpec::Cubic { gamma } => {
                non_negative("system.oscillator.friction.gamma", gamma)?
            }
        }
        match self.stiffness {
            StiffnessSpec::Constant { k } => positive("system.oscillator.stiffness.k", k)?,
            StiffnessSpec::Ramp { k0, k1, duration } => {
                positive("system.oscillator.stiffness.k0", k0)?;
                positive("system.oscillator.stiffness.k1", k1)?;
                positive("system.oscillator.stiffness.duration", duration)?;
            }
        }
        Ok(())
    }
}

impl Scene {
    /// Parse and validate a scene from JSON text.
    pub fn from_json(text: &str) -> Result<Scene, SceneError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut de = serde_json::Deserializer::from_str(text);
        let scene: Scene = serde_path_to_error::deserialize(&mut de)
            .map_err(|e| json_error(text, &e.path().to_string(), e.inner()))?;
        de.end().map_err(|e| json_error(text, "", &e))?;
        scene.validate()?;
        Ok(scene)
    }

    /// Check every value by turning the scene into its [`Plan`]; the error names the
    /// first offending field.
    pub fn validate(&self) -> Result<(), SceneError> {
        Plan::from_scene(self).map(|_| ())
    }

    /// The typed plan the engine runs ([`Plan::from_scene`]).
    pub fn plan(&self) -> Result<Plan, SceneError> {
        Plan::from_scene(self)
    }
}

/// Turn a parse error into one that names the field by its dotted path in the scene file
/// (`system.granular.zeta`, `output.observables[3]`); for a syntax error (NaN and Infinity
/// are not JSON) the path is where the parser stopped, and the line and column are given.
fn json_error(text: &str, path: &str, inner: &serde_json::Error) -> SceneError {
    let line = text
        .lines()
        .nth(inner.line().saturating_sub(1))
        .unwrap_or("");
    let hint = if line.contains("NaN") || line.contains("Infinity") || line.contains("inf") {
        " (NaN and Infinity are not numbers in JSON)"
    } else {
        ""
    };
    let msg = inner.to_string();
    let top = path == "." || path.is_empty();
    // serde names a missing field in its message, the path ends at the struct that lacks it.
    let missing = msg
        .strip_prefix("missing field `")
        .and_then(|r| r.split('`').next());
    let field = match (top, missing) {
        (true, Some(m)) => m.to_string(),
        (false, Some(m)) => format!("{path}.{m}"),
        (true, None) => "(top level)".to_string(),
        (false, None) => path.to_string(),
    };
    SceneError::new(
        field,
        format!(
            "{} (line {}, column {}){hint}",
            plain_types(strip_position(&msg)),
            inner.line(),
            inner.column()
        ),
    )
}

/// serde's Rust type names in words a scene author reads.
fn plain_types(msg: &str) -> String {
    [
        ("expected usize", "expected a whole number >= 0"),
        ("expected u64", "expected a whole number >= 0"),
        ("expected f64", "expected a number"),
        ("expected a boolean", "expected true or false"),
    ]
    .iter()
    .fold(msg.to_string(), |m, (from, to)| m.replace(from, to))
}

/// serde_json's message without its trailing " at line L column C".
fn strip_position(msg: &str) -> &str {
    msg.rsplit_once(" at line ").map_or(msg, |(m, _)| m)
}
