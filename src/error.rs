//! Errors a simulation or a scene can raise. Every variant names where it happened.

use thiserror::Error;

/// A simulation that left the physical domain: the step, the particle and the cause.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// A coordinate or momentum became NaN or infinite.
    #[error("blow-up at step {step} (t = {time}): particle {particle}: {cause}")]
    BlowUp {
        /// Integration step (counted from the start of the run) at which it was detected.
        step: u64,
        /// Simulation time at detection.
        time: f64,
        /// Index of the offending particle (0 for single-particle toy models).
        particle: usize,
        /// What went wrong, in words.
        cause: String,
    },
    /// A recorded observable became NaN or infinite although the phase point is finite.
    #[error(
        "non-finite observable at step {step} (t = {time}): `{observable}` = {value}: {cause}"
    )]
    NonFinite {
        /// Integration step (counted from the start of the run).
        step: u64,
        /// Simulation time.
        time: f64,
        /// The observable's scene-file name.
        observable: String,
        /// Its value (NaN or +-inf).
        value: f64,
        /// What it means, in words.
        cause: String,
    },
}

/// A scene file that cannot describe a simulation; the message names the field.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("invalid scene: field `{field}`: {reason}")]
pub struct SceneError {
    /// Dotted path of the offending field, e.g. `system.dt`.
    pub field: String,
    /// Why the value is refused.
    pub reason: String,
}

impl SceneError {
    /// Build an error for `field` with a reason.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Why a run did not complete.
#[derive(Debug, Error)]
pub enum RunError {
    /// The scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The shard cannot be run.
    #[error(transparent)]
    Shard(#[from] crate::engine::reducer::ShardError),
    /// A sample blew up.
    #[error("sample {sample}: {error}")]
    Sim {
        /// Index of the sample.
        sample: u64,
        /// What happened.
        error: SimError,
    },
}

impl SimError {
    /// The same error with the step counter set (integrators do not know the step).
    pub fn at_step(self, n: u64) -> Self {
        match self {
            SimError::BlowUp {
                time,
                particle,
                cause,
                ..
            } => SimError::BlowUp {
                step: n,
                time,
                particle,
                cause,
            },
            SimError::NonFinite { .. } => self,
        }
    }
}
