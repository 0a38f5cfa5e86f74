//! The nonequilibrium identities as reusable pieces: a trajectory integrator that
//! accumulates the dissipation function, ensemble runners, and estimators of the
//! identities (paper Sec. III; docs/physics.md Sec. 3).
//!
//! For a start rho_0 = e^{-I}/Z (paper Eq. (14) \[large-deviation\]) the dissipation function is
//! Omega = dI/dt - Lambda (Eq. (16) \[Omega\]); with a protocol, I = I(Gamma, lambda(t)).
//!
//! * [`information`]: [`Information`] (I and dI/dt), [`BetaH`] (canonical and Jarzynski
//!   starts), [`NoInformation`], and [`dissipation_function`], the crate's one formula for
//!   Omega.
//! * [`path`]: [`trajectory`] (one path, int Omega from the end points, docs/physics.md 3.7(a)),
//!   [`backward_history`] (does a point have a past of length t? docs/physics.md 3.5),
//!   [`integral_adaptive`] (int Omega with state-limited steps); all run by the one path
//!   loop [`crate::engine::path::run_path`].
//! * [`prepared_start`]: [`PreparedStart`], the information of a start prepared by a
//!   stretch t0 of the first dynamics (Eq. (40)), by the backward flow (docs/physics.md 3.7).
//! * [`ensemble`]: [`run_ensemble`] (independent paths, seeded per sample, through the one
//!   ensemble reducer).
//! * [`strain_free_energy`]: ln Z(beta, s)/Z(beta, 0) by thermodynamic integration and by
//!   the Born + fluctuation curvature.
//! * [`estimators`]: IFT (15), omega(t) (19) with the corrected and the printed sign,
//!   <Omega(t)> (17), S(t) (18), the decoupling approximation.

pub mod ensemble;
pub mod estimators;
pub mod information;
pub mod path;
pub mod prepared_start;
pub mod strain_free_energy;

pub use ensemble::{run_ensemble, Ensemble};
pub use estimators::{
    decoupled_omega, entropy, exp_mean_estimate, ift, mean_omega, omega_weighted, ExponentSign,
};
pub use information::{dissipation_function, BetaH, Information, NoInformation};
pub use path::{backward_history, integral_adaptive, trajectory, History, Integrand, Path};
pub use prepared_start::PreparedStart;
