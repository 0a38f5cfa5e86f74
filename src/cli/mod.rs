//! The command line's pieces beside the engine: files, checkpoints, per-sample output, the
//! strain free energy command, the work-precision command.

pub mod checkpoint;
pub mod figures;
pub mod io;
pub mod samples;
pub mod strain;
pub mod work_precision;
