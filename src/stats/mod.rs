//! Statistics that decide whether a claim is testable.
//!
//! Every statistical check in the project goes through [`gate::Gate`]: an estimator
//! returns an [`Estimate`] (value, standard error, effective sample size, optional
//! caveat) and the gate turns it into a [`gate::Verdict`] that is `Pass`, `Fail` or
//! `Inconclusive`. All named thresholds live in [`tolerances`].
//!
//! * [`summary`]: means, standard errors, blocking, integrated autocorrelation time,
//!   mergeable streaming accumulators.
//! * [`exp_average`]: `<e^{-X}>` with log-sum-exp stability, bias, delta-method and
//!   bootstrap errors, Kish effective sample size, heavy-tail diagnostic, reweighting;
//!   streaming and mergeable ([`exp_average::ExpAccumulator`]).
//! * [`tail`]: bounded top-k lists, the Hill tail index, and a streaming mean whose error
//!   bar is withdrawn when the tail is too heavy ([`tail::TailMoments`]).
//! * [`ratio`]: ratio of means and covariances with delta-method errors.
//! * [`histogram`]: histogram-ratio test of a fluctuation theorem and weighted line fit.
//! * [`bar`]: Bennett acceptance ratio.
//! * [`gate`]: the decision rule, power helpers and calibration bands.

pub mod bar;
pub mod exp_average;
mod float_serde;
pub mod gate;
pub mod histogram;
pub mod ratio;
pub mod summary;
pub mod tail;
pub mod tolerances;

pub use summary::Estimate;
