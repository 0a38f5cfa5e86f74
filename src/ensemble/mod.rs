//! Initial ensembles: where each sample of a run starts.
//!
//! Every sample's random stream derives from (seed, sample index) alone ([`sample_rng`]),
//! so an ensemble is bitwise identical for any thread count and any split into shards.
//!
//! - [`granular`]: canonical starts by Metropolis Monte Carlo at any beta and any
//!   Lees-Edwards tilt, and the paper's velocity-rescaling preparation (not canonical: kept
//!   as a negative control).
//! - [`toy`]: exact Gaussian draws for the oscillators (canonical, or a non-equilibrium
//!   Gaussian with chosen widths).

pub mod granular;
pub mod metropolis;
pub mod shared_chain;
pub mod toy;

use rand::SeedableRng;
use rand_pcg::Pcg64;

/// The random stream of sample `index` of a run with `seed`: PCG-64 (portable, value-stable
/// across platforms and rand versions of the same major) with the seed as state and the
/// index as stream selector, so streams of different samples never overlap.
pub fn sample_rng(seed: u64, index: u64) -> Pcg64 {
    // SplitMix-style mixing of the seed into the 128-bit state; the stream is the index.
    let state = (u128::from(seed) << 64) ^ u128::from(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let mut rng = Pcg64::new(state, u128::from(index));
    // Discard the first output: PCG's first draw after seeding is weakly mixed.
    let _ = rand::Rng::random::<u64>(&mut rng);
    rng
}

/// A generator for a test or a tool that needs one stream only.
pub fn seeded(seed: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed)
}
