//! The engine: one path loop, one ensemble reducer, and the dispatch from a typed plan to
//! monomorphised code.
//!
//! - [`path`]: [`path::run_path`], the only function that steps a model along a path (the
//!   step counter, the finite-value checks, int Lambda and the end-point int Omega, the
//!   recorders).
//! - [`reducer`]: the deterministic chunk tree, bitwise shards, generic over what a sample
//!   returns ([`reducer::Accumulate`]; [`reducer::Collect`] keeps every sample's value).
//! - [`series`]: what a scene's path records and how an ensemble of them accumulates.
//! - [`dispatch`]: [`crate::plan::Plan`] -> the monomorphised ensemble.
//!
//! The scene runner ([`crate::shards`]), the identities API ([`crate::identities`]), the
//! strain free energy and the tests all run through these.

pub mod dispatch;
pub mod path;
pub mod reducer;
pub mod series;
