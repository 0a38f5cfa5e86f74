//! The command line's pieces beside the engine: files, checkpoints, per-sample output, the
//! strain free energy command.

pub mod checkpoint;
pub mod figures;
pub mod io;
pub mod samples;
pub mod strain;
