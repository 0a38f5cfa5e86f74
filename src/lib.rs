//! noneq: a literate verification harness for the nonequilibrium identities of dissipative particles.
pub mod stats;
