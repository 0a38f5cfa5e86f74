//! The ensemble reducer: deterministic, streaming, shardable.
//!
//! Sample `i` draws from the stream `(seed, i)` only ([`crate::ensemble::sample_rng`]).
//! Samples are grouped into fixed chunks of [`CHUNK_SAMPLES`] consecutive indices; a chunk's
//! samples are pushed one after the other into an [`Accumulate`] value. Chunk values are
//! combined along a fixed binary tree: chunk `c` is the leaf `(level 0, index c)`, node
//! `(l, j)` is `merge(node(l-1, 2j), node(l-1, 2j+1))` and covers chunks
//! `[j 2^l, (j+1) 2^l)`; nodes starting past the last chunk are empty. The tree's shape
//! depends on the sample count alone, so the result is bitwise identical for any thread
//! count (rayon only decides who computes which node).
//!
//! A shard `i/n` owns the contiguous chunks `[i C / n, (i+1) C / n)` of the `C` chunks and
//! keeps the values of the aligned tree nodes that exactly cover that range (at most
//! `2 log2 C` of them). Each such node is computed exactly as in a single run, so
//! [`merge_nodes`] rebuilds the same root, bit for bit. A single run is the merge of the
//! one shard `0/1`.
//!
//! The accumulator is generic: streaming moments for the scene runner
//! ([`crate::engine::series::SeriesAccumulator`]), or [`Collect`], which keeps every sample's
//! value in sample order for the estimators that need them all (BAR, histograms, the
//! strain free energy).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// Samples per chunk, the unit of parallel work and of sharding. Fixed (not derived from
/// the thread count) so that the accumulation order, hence every bit of the result, is a
/// function of the sample count alone. 8 gives a 64-sample granular run 8 parallel units
/// while keeping the per-chunk bookkeeping (one accumulator) negligible next to 8
/// trajectories.
pub const CHUNK_SAMPLES: u64 = 8;

/// Values that absorb samples one at a time and combine with the value of the samples that
/// follow them. `merge` need not commute; the reducer always merges left (earlier samples)
/// with right.
pub trait Accumulate: Sized + Send {
    /// What one sample yields.
    type Sample;
    /// What every accumulator of a run shares (e.g. the planned sample count).
    type Context: Sync;
    /// The accumulator of one sample.
    fn first(ctx: &Self::Context, sample: Self::Sample) -> Self;
    /// Add the next sample.
    fn push(&mut self, ctx: &Self::Context, sample: Self::Sample);
    /// Combine with the accumulator of the samples that follow.
    fn merge(self, next: Self) -> Self;
}

/// Every sample's value, in sample order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Collect<T>(pub Vec<T>);

impl<T: Send> Accumulate for Collect<T> {
    type Sample = T;
    type Context = ();
    fn first(_: &(), sample: T) -> Self {
        Collect(vec![sample])
    }
    fn push(&mut self, _: &(), sample: T) {
        self.0.push(sample);
    }
    fn merge(mut self, next: Self) -> Self {
        self.0.extend(next.0);
        self
    }
}

/// Number of chunks of a run of `samples` samples.
pub fn chunk_count(samples: u64) -> u64 {
    samples.div_ceil(CHUNK_SAMPLES)
}

/// The samples `[first, last)` of tree node `(level, index)` in a run of `samples`: chunks
/// `[index 2^level, (index + 1) 2^level)`, cut at the run's end (empty past it).
pub fn node_samples(level: u32, index: u64, samples: u64) -> (u64, u64) {
    let at = |chunk: u64| (chunk << level).saturating_mul(CHUNK_SAMPLES).min(samples);
    (at(index), at(index + 1))
}

/// Shard `index` of `count` (`noneq run --shard index/count`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardSpec {
    index: u64,
    count: u64,
}

impl ShardSpec {
    /// The whole run as one shard.
    pub const WHOLE: ShardSpec = ShardSpec { index: 0, count: 1 };

    /// Shard `index` of `count`; needs `count >= 1` and `index < count`.
    pub fn new(index: u64, count: u64) -> Result<Self, ShardError> {
        if count == 0 {
            return Err(ShardError::Spec(format!(
                "--shard {index}/{count}: the shard count n must be >= 1"
            )));
        }
        if index >= count {
            return Err(ShardError::Spec(format!(
                "--shard {index}/{count}: the shard index i must be < n (shards are numbered 0..n)"
            )));
        }
        Ok(ShardSpec { index, count })
    }

    /// Shard index i.
    pub fn index(&self) -> u64 {
        self.index
    }

    /// Shard count n.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The chunk range `[first, last)` of this shard among `chunks` chunks:
    /// `[i C / n, (i + 1) C / n)` (empty when n > C).
    pub fn chunks(&self, chunks: u64) -> (u64, u64) {
        let at = |k: u64| (u128::from(k) * u128::from(chunks) / u128::from(self.count)) as u64;
        (at(self.index), at(self.index + 1))
    }

    /// Number of samples of this shard in a run of `samples`.
    pub fn samples(&self, samples: u64) -> u64 {
        let (first, last) = self.chunks(chunk_count(samples));
        ((last - first) * CHUNK_SAMPLES).min(samples.saturating_sub(first * CHUNK_SAMPLES))
    }
}

impl fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for ShardSpec {
    type Err = ShardError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || ShardError::Spec(format!("--shard `{s}`: expected i/n, e.g. 0/4"));
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let i = i.trim().parse().map_err(|_| bad())?;
        let n = n.trim().parse().map_err(|_| bad())?;
        ShardSpec::new(i, n)
    }
}

/// Why shards cannot be made or merged.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ShardError {
    /// A bad `--shard i/n`.
    #[error("{0}")]
    Spec(String),
    /// Shards that do not belong to one run, or do not cover it exactly once.
    #[error("cannot merge shards: {0}")]
    Mismatch(String),
}

/// A node of the reduction tree: chunks `[index 2^level, (index + 1) 2^level)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Node<A> {
    /// Tree level (0: one chunk).
    pub level: u32,
    /// Index within the level.
    pub index: u64,
    /// The node's accumulated value.
    pub acc: A,
}

impl<A> Node<A> {
    /// The chunks `[first, last)` the node covers.
    pub fn chunk_range(&self) -> (u64, u64) {
        (self.index << self.level, (self.index + 1) << self.level)
    }
}

/// The aligned tree nodes `(level, index)` that exactly cover chunks `[first, last)`,
/// largest first from the left.
pub fn cover(mut first: u64, last: u64) -> Vec<(u32, u64)> {
    let mut out = Vec::new();
    while first < last {
        let mut level = 0;
        while first.is_multiple_of(2 << level) && first + (2 << level) <= last {
            level += 1;
        }
        out.push((level, first >> level));
        first += 1 << level;
    }
    out
}

/// Value of tree node `(level, index)` among `chunks` chunks: `known(level, index)` if it
/// is known, else the merge of its children (in parallel); `None` if it starts past the
/// last chunk.
fn tree_node<A: Accumulate, E: Send>(
    level: u32,
    index: u64,
    chunks: u64,
    known: &(impl Fn(u32, u64) -> Option<Result<A, E>> + Sync),
    merged: &(impl Fn(u32, u64, &A) + Sync + ?Sized),
) -> Result<Option<A>, E> {
    if index << level >= chunks {
        return Ok(None);
    }
    if let Some(v) = known(level, index) {
        return v.map(Some);
    }
    assert!(level > 0, "leaf {index} neither known nor computable");
    let (a, b) = rayon::join(
        || tree_node(level - 1, 2 * index, chunks, known, merged),
        || tree_node(level - 1, 2 * index + 1, chunks, known, merged),
    );
    let node = match (a?, b?) {
        (Some(a), Some(b)) => Some(a.merge(b)),
        (a, None) => a,
        (None, b) => b,
    };
    if let Some(v) = &node {
        merged(level, index, v);
    }
    Ok(node)
}

/// What the reducer tells, and asks, about the tree's nodes while it runs.
pub struct ChunkHooks<'a, A> {
    /// After `k` samples are done, computed (a chunk) or restored (a node) (progress).
    pub done: &'a (dyn Fn(u64) + Sync),
    /// The value of tree node `(level, index)` from an earlier, interrupted run (`None`:
    /// compute it). A restored value must be the one the node computes (the same scene, bit
    /// for bit), which makes a resumed run bitwise equal to an uninterrupted one.
    pub restore: &'a (dyn Fn(u32, u64) -> Option<A> + Sync),
    /// After tree node `(level, index)` was computed, with its value (to keep it for a
    /// resume; the hook chooses which levels it keeps).
    pub save: &'a (dyn Fn(u32, u64, &A) + Sync),
}

impl<'a, A: 'a> ChunkHooks<'a, A> {
    /// Progress only: nothing restored or saved.
    pub fn reporting(done: &'a (dyn Fn(u64) + Sync)) -> Self {
        ChunkHooks {
            done,
            restore: &|_, _| None,
            save: &|_, _, _| {},
        }
    }
}

/// Run the samples of `shard` of a `samples`-sample ensemble: sample `i` is `one(i)`; each
/// chunk sequentially (or restored by `hooks.restore`), chunks reduced along the fixed tree
/// (module docs), `hooks` told of every chunk. Returns the tree nodes covering the shard,
/// in chunk order.
///
/// # Errors
/// The error of the first failing sample of a chunk (`E` names the sample).
pub fn reduce_shard<A, E>(
    samples: u64,
    shard: ShardSpec,
    ctx: &A::Context,
    one: impl Fn(u64) -> Result<A::Sample, E> + Sync,
    hooks: &ChunkHooks<A>,
) -> Result<Vec<Node<A>>, E>
where
    A: Accumulate,
    E: Send,
{
    let chunks = chunk_count(samples);
    let samples_of = |level: u32, index: u64| {
        let (first, last) = node_samples(level, index, samples);
        last - first
    };
    let leaf = |level: u32, c: u64| -> Option<Result<A, E>> {
        if let Some(acc) = (hooks.restore)(level, c) {
            (hooks.done)(samples_of(level, c));
            return Some(Ok(acc));
        }
        (level == 0).then(|| {
            let start = c * CHUNK_SAMPLES;
            let end = (start + CHUNK_SAMPLES).min(samples);
            let mut acc = A::first(ctx, one(start)?);
            for i in start + 1..end {
                acc.push(ctx, one(i)?);
            }
            (hooks.save)(0, c, &acc);
            (hooks.done)(end - start);
            Ok(acc)
        })
    };
    let (first, last) = shard.chunks(chunks);
    let parts: Vec<Result<Node<A>, E>> = cover(first, last)
        .into_par_iter()
        .map(|(level, index)| {
            let acc =
                tree_node(level, index, chunks, &leaf, hooks.save)?.expect("node inside the run");
            Ok(Node { level, index, acc })
        })
        .collect();
    parts.into_iter().collect()
}

/// The whole ensemble of `samples` samples reduced to one value (the merge of the single
/// shard `0/1`); `None` for zero samples.
///
/// # Errors
/// As [`reduce_shard`].
pub fn reduce<A, E>(
    samples: u64,
    ctx: &A::Context,
    one: impl Fn(u64) -> Result<A::Sample, E> + Sync,
) -> Result<Option<A>, E>
where
    A: Accumulate + Clone + Sync,
    E: Send,
{
    let nodes = reduce_shard(
        samples,
        ShardSpec::WHOLE,
        ctx,
        one,
        &ChunkHooks::reporting(&|_| {}),
    )?;
    Ok(
        merge_nodes(samples, nodes.iter().map(|n| (n, ShardSpec::WHOLE)))
            .expect("the nodes of one whole shard merge"),
    )
}

/// Every sample's value in sample order, computed in parallel (bitwise independent of the
/// thread count).
///
/// # Errors
/// As [`reduce_shard`].
pub fn collect<T: Send + Sync + Clone, E: Send>(
    samples: u64,
    one: impl Fn(u64) -> Result<T, E> + Sync,
) -> Result<Vec<T>, E> {
    Ok(reduce::<Collect<T>, E>(samples, &(), one)?
        .map(|c| c.0)
        .unwrap_or_default())
}

/// Rebuild the root of a `samples`-sample run from the nodes of its shards (each with the
/// shard it came from, for the messages); checks that every shard holds exactly the nodes
/// that cover its chunks. `Ok(None)` for zero samples.
///
/// # Errors
/// A shard whose nodes do not cover its chunk range.
pub fn merge_nodes<'a, A>(
    samples: u64,
    nodes: impl Iterator<Item = (&'a Node<A>, ShardSpec)>,
) -> Result<Option<A>, ShardError>
where
    A: Accumulate + Clone + Sync + 'a,
{
    let chunks = chunk_count(samples);
    let mut by_shard: Vec<(ShardSpec, Vec<&Node<A>>)> = Vec::new();
    for (n, s) in nodes {
        match by_shard.iter_mut().find(|(x, _)| *x == s) {
            Some((_, v)) => v.push(n),
            None => by_shard.push((s, vec![n])),
        }
    }
    let mut known = HashMap::new();
    for (shard, nodes) in &by_shard {
        let (first, last) = shard.chunks(chunks);
        let ranges: Vec<(u64, u64)> = nodes.iter().map(|n| n.chunk_range()).collect();
        let expected: Vec<(u64, u64)> = cover(first, last)
            .into_iter()
            .map(|(l, i)| (i << l, (i + 1) << l))
            .collect();
        if ranges != expected {
            return Err(ShardError::Mismatch(format!(
                "shard {shard}: field `nodes` covers chunks {ranges:?}, expected {expected:?}"
            )));
        }
        for n in nodes {
            known.insert((n.level, n.index), &n.acc);
        }
    }
    let levels = u64::BITS - chunks.saturating_sub(1).leading_zeros();
    let lookup = |level: u32, index: u64| -> Option<Result<A, ShardError>> {
        match known.get(&(level, index)) {
            Some(a) => Some(Ok((*a).clone())),
            None if level == 0 => Some(Err(ShardError::Mismatch(format!(
                "chunk {index} is in no shard's `nodes` (a shard file without its nodes?)"
            )))),
            None => None,
        }
    };
    tree_node(levels, 0, chunks, &lookup, &|_, _, _| {})
}
