//! # noneq
//!
//! A literate verification harness for the nonequilibrium identities of dissipative
//! particles (Hayakawa & Otsuki, "Nonequilibrium identities and response theory for
//! dissipative particles"). The crate simulates the paper's sheared granular spheres and
//! analytic toy models; every scientific claim is a statistically toleranced test,
//! documented claim by claim in VERIFICATION.md.
//!
//! - [`dynamics`]: the model/integrator split ([`dynamics::Model`], [`dynamics::Split`]).
//! - [`integrators`]: leapfrog (the paper's) and RK4 (reference).
//! - [`toy`]: 1D oscillators with linear, cubic or no friction and a stiffness protocol.
//! - [`granular`]: spring-dashpot spheres under SLLOD with Lees-Edwards boundaries.
//! - [`protocol`]: shear-rate schedules (gdot0 for t0, then gdot1).
//! - [`scene`], [`run`]: scene files and running them.
//! - [`stats`]: estimators with honest errors and the one statistical gate every test uses.

pub mod dynamics;
pub mod ensemble;
pub mod error;
pub mod granular;
pub mod identities;
pub mod integrators;
pub mod observables;
pub mod protocol;
pub mod report;
pub mod run;
pub mod scene;
pub mod scenes;
pub mod stats;
pub mod toy;
