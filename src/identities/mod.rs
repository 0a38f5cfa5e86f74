//! The nonequilibrium identities as reusable pieces: a trajectory integrator that
//! accumulates the dissipation function, ensemble runners, and estimators of the
//! identities (paper Sec. III; PHYSICS.md Sec. 3).
//!
//! For a start rho_0 = e^{-I}/Z (paper Eq. (14) \[large-deviation\]) the dissipation function is
//! Omega = dI/dt - Lambda (Eq. (16) \[Omega\]); with a protocol, I = I(Gamma, lambda(t)).
//!
//! * [`path`]: [`Information`] (I and dI/dt), [`trajectory`] (one path, int Omega from
//!   the end points, PHYSICS.md 3.7(a)), [`backward_history`] (does a point have a past of
//!   length t? PHYSICS.md 3.5), [`integral_adaptive`] (int Omega with state-limited steps).
//! * [`granular`]: I = beta H of the granular system with its exact rate.
//! * [`ensemble`]: [`run_ensemble`] (independent paths, seeded per sample, in parallel).
//! * [`estimators`]: IFT (15), omega(t) (19) with the corrected and the printed sign,
//!   <Omega(t)> (17), S(t) (18), the decoupling approximation.

pub mod ensemble;
pub mod estimators;
pub mod granular;
pub mod path;
pub mod strain_free_energy;

pub use ensemble::{run_ensemble, Ensemble};
pub use estimators::{
    decoupled_omega, entropy, exp_mean_estimate, ift, mean_omega, omega_weighted, ExponentSign,
};
pub use path::{
    backward_history, integral_adaptive, trajectory, BetaH, History, Information, Integrand, Path,
    INFO_DIFF_STEP,
};
