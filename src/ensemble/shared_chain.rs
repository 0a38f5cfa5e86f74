//! Starts drawn in sequence from shared Metropolis chains: one anneal serves `starts`
//! consecutive samples, which are the chain's states `thinning` sweeps apart.
//!
//! Sample `i` of a run with seed `seed` takes the positions of state `k = i mod starts` of
//! chain `c = i / starts`; the chain's own stream is `sample_rng(s ^ CHAIN_SEED_SALT, c)`
//! with `s` the chain's own seed ([`SharedChain::seed`]) or else the run's
//! (uniform positions, then the anneal of [`MetropolisChain::anneal`], then `k` times
//! `thinning` sweeps at beta with the frozen step). Its momenta are fresh Maxwell-Boltzmann
//! draws from the sample's own stream `sample_rng(seed, i)`, so they are independent across
//! samples. A start is therefore a function of (seed, i) alone, bitwise, whatever the order
//! in which samples are prepared, the thread count or the shard split.
//!
//! The cost per start is `sweeps / starts + thinning` sweeps instead of `sweeps`: samples
//! prepared in order (the reducer prepares the samples of a chunk in order on one thread)
//! continue the chain held in a small per-thread cache ([`CACHED_CHAINS`] chains, keyed by
//! every parameter that determines the chain); any other order recomputes the chain from its
//! anneal, which costs time but changes no bit.
//!
//! Correlation: two starts of one chain are `thinning` sweeps apart, and the positions'
//! autocorrelation decays with the chain's integrated autocorrelation time tau_int
//! (tests/ensemble_canonical.rs measures it: about 20 sweeps for U, 14 for sigma_xy at the
//! paper's parameters). With `thinning` several tau_int the starts are independent to the
//! resolution of the gates, which tests/ensemble_canonical.rs checks directly: the lag-1
//! correlation of U between consecutive starts and the variance of chain means against the
//! variance of single starts (the statistical inefficiency of a chain).
//!
//! Runs of one process can share starts: with the start store on ([`keep_starts`]; `noneq
//! reproduce` turns it on for its runs), the positions of every state a chain reaches are
//! kept under the chain's whole key and the state's index, and a later run whose chain has
//! the same key (same N, cell, diameter, k(0), beta, strain, anneal, thinning, chain seed
//! and chain index) takes them from the store instead of sweeping again. The store changes
//! no bit: a state is a function of its key and index. Scenes that give their chains the
//! same seed (the paper scale's [`crate::scenes::PAPER_CHAIN`]) thus draw the same positions
//! for sample i, each with its own momenta from its own sample stream; their estimates are
//! correlated across scenes, each scene's own samples stay independent.

use super::metropolis::{MetropolisChain, MetropolisStats};
use super::sample_rng;
use crate::error::SceneError;
use crate::granular::options::{Dashpot, Shear, SpringLaw};
use crate::granular::{Configuration, Granular};
use nalgebra::Vector3;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::Mutex;

/// Salt of the chain streams' seed ("CHAIN" in ASCII), so that no chain shares a stream
/// with a sample of the same run or with its conjugate companion.
pub const CHAIN_SEED_SALT: u64 = 0x4348_4149_4E00_0000;

/// Chains each thread keeps: a forward and a reverse (conjugate companion) start interleave,
/// and two more leave room for a shard or chunk boundary.
pub const CACHED_CHAINS: usize = 4;

/// How consecutive samples share a Metropolis chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SharedChain {
    /// Consecutive samples drawn from one chain (>= 1).
    pub starts: u64,
    /// Sweeps at beta between two starts of a chain (>= 1): a stated multiple of tau_int.
    pub thinning: u64,
    /// The chains' own seed (absent: the run's seed). Runs whose chains have the same seed
    /// and parameters draw the same positions for sample i (module docs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

impl SharedChain {
    /// Checks `starts >= 1` and `thinning >= 1`, naming the scene field under `field`.
    ///
    /// # Errors
    /// The first field that is 0.
    pub fn validate(&self, field: &str) -> Result<(), SceneError> {
        for (name, v) in [("starts", self.starts), ("thinning", self.thinning)] {
            if v == 0 {
                return Err(SceneError::new(format!("{field}.{name}"), "must be >= 1"));
            }
        }
        Ok(())
    }
}

/// Everything that determines a chain, as exact bit patterns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct ChainKey {
    n: usize,
    length: u64,
    diameter: u64,
    stiffness: u64,
    beta: u64,
    strain: u64,
    sweeps: u64,
    anneal_from_beta: u64,
    thinning: u64,
    seed: u64,
    chain: u64,
}

/// A chain after its anneal and `position` thinning intervals.
struct CachedChain {
    key: ChainKey,
    position: u64,
    chain: MetropolisChain,
    rng: Pcg64,
    stats: MetropolisStats,
}

thread_local! {
    /// Most recently used first.
    static CHAINS: RefCell<Vec<CachedChain>> = const { RefCell::new(Vec::new()) };
}

/// A chain state's key in the store: the chain's key and the state's index.
type StateKey = (ChainKey, u64);
/// A kept chain state: its positions and the chain's anneal statistics.
type KeptState = (Vec<Vector3<f64>>, MetropolisStats);

/// The states of chains kept for later runs of the process ([`keep_starts`]).
struct StartStore {
    /// Bytes it may hold ([`StartStore::bytes`] per state; 0: off).
    capacity: usize,
    /// Bytes held.
    held: usize,
    /// Starts taken from it.
    hits: u64,
    states: BTreeMap<StateKey, KeptState>,
}

impl StartStore {
    /// The bytes a state of `n` particles counts for: its positions, key and statistics.
    fn bytes(n: usize) -> usize {
        n * std::mem::size_of::<Vector3<f64>>() + std::mem::size_of::<(StateKey, KeptState)>()
    }

    /// Keep state `position` of the chain `key` unless the store is full or off.
    fn keep(&mut self, key: ChainKey, position: u64, state: (&[Vector3<f64>], MetropolisStats)) {
        let bytes = Self::bytes(state.0.len());
        if self.held + bytes <= self.capacity {
            let entry = self.states.entry((key, position));
            if let std::collections::btree_map::Entry::Vacant(v) = entry {
                v.insert((state.0.to_vec(), state.1));
                self.held += bytes;
            }
        }
    }
}

static STORE: Mutex<StartStore> = Mutex::new(StartStore {
    capacity: 0,
    held: 0,
    hits: 0,
    states: BTreeMap::new(),
});

/// Turn the start store on with room for `bytes` (positions, key and statistics of each
/// state; 0 turns it off and empties it): every chain state reached from then on is kept
/// while there is room, for later runs of this process (module docs). At the paper's scale,
/// 800,000 starts of 18 particles take 0.35 GB of positions and 0.45 GB in all.
pub fn keep_starts(bytes: usize) {
    let mut store = STORE.lock().expect("no panic holding it");
    store.capacity = bytes;
    if bytes == 0 {
        store.states.clear();
        store.held = 0;
    }
}

/// Starts taken from the store since the process began, and the states it holds.
pub fn start_store_counts() -> (u64, usize) {
    let store = STORE.lock().expect("no panic holding it");
    (store.hits, store.states.len())
}

/// Parameters of the anneal and the thinning of a shared chain.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChainSpec {
    pub sweeps: u64,
    pub anneal_from_beta: f64,
    pub chain: SharedChain,
}

/// The positions of sample `index` of the run with `seed` (module docs), and the
/// statistics of its chain's anneal.
pub(crate) fn shared_chain_positions<D: Dashpot, S: Shear, K: SpringLaw>(
    sys: &Granular<D, S, K>,
    spec: ChainSpec,
    beta: f64,
    strain: f64,
    seed: u64,
    index: u64,
) -> (Vec<Vector3<f64>>, MetropolisStats) {
    let key = ChainKey {
        n: sys.n,
        length: sys.length.to_bits(),
        diameter: sys.diameter().to_bits(),
        stiffness: sys.stiffness(0.0).to_bits(),
        beta: beta.to_bits(),
        strain: strain.to_bits(),
        sweeps: spec.sweeps,
        anneal_from_beta: spec.anneal_from_beta.to_bits(),
        thinning: spec.chain.thinning,
        seed: spec.chain.seed.unwrap_or(seed),
        chain: index / spec.chain.starts,
    };
    let position = index % spec.chain.starts;
    {
        let mut store = STORE.lock().expect("no panic holding it");
        if store.capacity > 0 {
            if let Some((r, stats)) = store.states.get(&(key, position)) {
                let found = (r.clone(), *stats);
                store.hits += 1;
                return found;
            }
        }
    }
    let out = CHAINS.with_borrow_mut(|cache| {
        let found = cache
            .iter()
            .position(|c| c.key == key && c.position <= position);
        let mut entry = match found {
            Some(at) => cache.remove(at),
            None => {
                let mut rng = sample_rng(key.seed ^ CHAIN_SEED_SALT, key.chain);
                let config = Configuration {
                    r: super::granular::uniform_positions(&mut rng, sys.n, sys.length),
                    p: Vec::new(),
                    strain,
                };
                let mut chain = MetropolisChain::new(sys, config);
                let stats = chain.anneal(beta, spec.sweeps, spec.anneal_from_beta, &mut rng);
                CachedChain {
                    key,
                    position: 0,
                    chain,
                    rng,
                    stats,
                }
            }
        };
        while entry.position < position {
            for _ in 0..spec.chain.thinning {
                entry
                    .chain
                    .sweep(beta, entry.stats.step_size, &mut entry.rng);
            }
            entry.position += 1;
        }
        let out = (entry.chain.config().r.clone(), entry.stats);
        cache.insert(0, entry);
        cache.truncate(CACHED_CHAINS);
        out
    });
    let mut store = STORE.lock().expect("no panic holding it");
    if store.capacity > 0 {
        store.keep(key, position, (&out.0, out.1));
    }
    out
}
