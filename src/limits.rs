//! Size, cost and stability limits a scene is checked against before anything is allocated.
//!
//! Every limit is named once here with its reasoning; [`crate::plan::Plan::from_scene`]
//! refuses a scene past one with the field, the value and the limit, so a typo in a scene
//! file (an `n` with three zeros too many, `dt = 1e-9`) ends in a message within
//! milliseconds instead of an allocation abort or a run that never finishes. Warnings
//! ([`Warning`]) flag scenes that run but whose results need care.

use crate::error::SceneError;

/// Largest particle number. The largest system measured is N = 10^4 (cell list,
/// 1.3e6 particle-steps/s); 10^5 leaves a factor 10 of head room while keeping the per-sample
/// state (a few arrays of N 3-vectors) far below a gigabyte.
pub const MAX_PARTICLES: usize = 100_000;

/// Largest sample count, 10^12: six orders of magnitude past the paper's 1.6 million, and
/// small enough that chunk and sample indices (u64) cannot overflow in any shard arithmetic.
pub const MAX_SAMPLES: u64 = 1_000_000_000_000;

/// Largest shard count of `--shard i/n`, 10^6: a cluster job array is at most a few
/// thousand jobs (Slurm's default MaxArraySize is 1001), every shard file carries the scene,
/// and merging checks every shard; a count past a million is a typo.
pub const MAX_SHARDS: u64 = 1_000_000;

/// Largest number of particle-steps in one sample, N (t0 + duration) / dt. 10^10 is about
/// two hours of one core at the measured 1.3e6 particle-steps/s: a sample is the unit of
/// progress, of checkpointing and of failure, so one that cannot finish in an afternoon
/// is a mistake in `dt` or `duration` (the paper's sample is 18 x 1667 = 3e4).
pub const MAX_PARTICLE_STEPS_PER_SAMPLE: f64 = 1e10;

/// Largest number of output times, (t0 + duration) / interval. Every output time costs a
/// column in every accumulator and about 60 bytes per observable in results.json; 10^5
/// times keep a results file of the 16 observables near 100 MB (the paper's run has 167).
pub const MAX_OUTPUT_TIMES: f64 = 1e5;

/// Largest memory of one accumulator of the reducer (the root holds every output time's
/// moments and, for the identities, the order statistics of the tail estimators, 2 x
/// (sqrt(samples) + 1) values per time). The reducer keeps about one accumulator per tree
/// level and thread alive, so 1 GiB per accumulator stays inside the 24 GiB machines.
pub const MAX_ACCUMULATOR_BYTES: f64 = 1024.0 * 1024.0 * 1024.0;

/// Largest Metropolis work of one granular start, sweeps x N x N pair energies (the sweep
/// evaluates every partner of the moved particle). 10^11 is about half an hour per start at
/// the measured 5e7 pair energies per second (the paper's start, 4000 x 18 x 18 = 1.3e6,
/// takes 26 ms).
pub const MAX_START_PAIR_ENERGIES: f64 = 1e11;

/// Linear stability of the leapfrog for a harmonic mode of angular frequency omega:
/// stable if and only if omega dt < 2.
pub const LEAPFROG_STABILITY: f64 = 2.0;

/// Linear stability of the classical RK4 on the imaginary axis (an undamped harmonic mode):
/// stable if and only if omega dt < 2 sqrt(2).
pub const RK4_STABILITY: f64 = 2.0 * std::f64::consts::SQRT_2;

/// Random close packing of monodisperse spheres: past it every configuration of the soft
/// spheres overlaps (the paper's phi = 0.66 is past it; the warning says so).
pub const RANDOM_CLOSE_PACKING: f64 = 0.64;

/// The largest `output.strain_response_tilt`: inside the strain range where the start's strain
/// free energy is quadratic (paper-fig5-t0's `strain_curvature` holds up to s = 0.06; the
/// truncation eps/2 <d^2 sigma/ds^2> of the one-sided difference, linear in eps, is then
/// about 1.6e-4, from 1.6e-6 measured at 1e-4, tests/ttcf.rs), with a factor 6 to spare, so the difference
/// quotient is still the start's linear strain response.
pub const MAX_STRAIN_RESPONSE_TILT: f64 = 0.01;

/// A finite cost against its limit: the error names the field, the value and the limit.
pub fn at_most(field: &str, what: &str, value: f64, limit: f64) -> Result<(), SceneError> {
    if value.is_finite() && value <= limit {
        Ok(())
    } else {
        Err(SceneError::new(
            field,
            format!("{what} = {value:.3e} exceeds the limit {limit:.0e} (noneq::limits)"),
        ))
    }
}

/// The step `dt` against the linear stability limit `stability / omega` of the stiffest
/// harmonic mode of frequency `omega` (a pair contact of reduced mass m/2: omega^2 = 2k/m;
/// an oscillator: omega^2 = k/m). Only a necessary condition: denser contact networks are
/// stiffer, and the run's energy guard ([`crate::engine::path`]) catches what passes here.
pub fn stable_step(
    field: &str,
    dt: f64,
    omega: f64,
    stability: f64,
    integrator: &str,
) -> Result<(), SceneError> {
    let limit = stability / omega;
    if dt < limit {
        Ok(())
    } else {
        Err(SceneError::new(
            field,
            format!(
                "dt = {dt} is past the {integrator}'s stability limit {stability:.3}/omega = {limit:.4} for the stiffest mode (omega = {omega:.4}); the integration would blow up"
            ),
        ))
    }
}

/// A scene that runs but whose results need care; printed as a `warning:` line.
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    /// The field the warning is about.
    pub field: String,
    /// What to watch for.
    pub message: String,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.message)
    }
}
