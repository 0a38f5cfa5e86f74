//! # noneq
//!
//! A literate verification harness for the nonequilibrium identities of dissipative
//! particles (Hayakawa & Otsuki, "Nonequilibrium identities and response theory for
//! dissipative particles"). The crate simulates the paper's sheared granular spheres and
//! analytic toy models; every scientific claim is a statistically toleranced test,
//! documented claim by claim in VERIFICATION.md; the physics is derived in docs/physics.md.
//!
//! - [`dynamics`]: the model/integrator split ([`dynamics::Model`], [`dynamics::Split`]).
//! - [`integrators`]: leapfrog (the paper's) and RK4 (reference).
//! - [`toy`]: 1D oscillators with linear, cubic or no friction in a harmonic well.
//! - [`granular`]: spring-dashpot spheres under SLLOD with Lees-Edwards boundaries.
//! - [`protocol`]: shear-rate schedules (gdot0 for t0, then gdot1) and reversible protocols.
//! - [`ensemble`]: the starts (canonical Metropolis, velocity rescaling, Gaussians).
//! - [`engine`]: the one path loop, the one ensemble reducer, the dispatch.
//! - [`identities`]: the information function, Omega, trajectories, estimators, the strain
//!   free energy.
//! - [`scene`] (input), [`plan`] (validated, typed), [`shards`] (running and merging),
//!   [`results`] and [`analysis`] (what a run reports, judged by the gates), [`report`]
//!   (report.md text).
//! - [`limits`]: the size, cost and stability limits a scene is checked against.
//! - [`stats`]: estimators with honest errors and the one statistical gate every test uses.
//! - [`cpu_time`]: the CPU time of a thread (work-precision and the benchmarks time with it).

pub mod analysis;
pub mod cpu_time;
pub mod dynamics;
pub mod engine;
pub mod ensemble;
pub mod error;
pub mod granular;
pub mod identities;
pub mod integrators;
pub mod limits;
pub mod observables;
pub mod plan;
pub mod protocol;
pub mod report;
pub mod results;
pub mod scene;
pub mod scenes;
pub mod shards;
pub mod stats;
pub mod toy;

/// The README's library example, compiled and run by `cargo test` (doctest).
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
