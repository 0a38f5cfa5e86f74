//! Running a scene, whole or as a shard, and merging shards bitwise.
//!
//! A run is the merge of its shards' reduction-tree nodes ([`crate::engine::reducer`]); a
//! single run is the one shard `0/1`. Shard files carry the scene, the version and the
//! chunk size and a SHA-256 checksum of their content, and [`merge_shards`] refuses a file
//! that was changed after it was written, shards that do not belong to one run or do not
//! cover it exactly once, and accumulators whose shape is not the run's.

use crate::engine::dispatch::{run_nodes, Observers};
use crate::engine::reducer::{
    chunk_count, merge_nodes, node_samples, Node, ShardError, ShardSpec, CHUNK_SAMPLES,
};
use crate::engine::series::SeriesAccumulator;
use crate::error::RunError;
use crate::plan::Plan;
use crate::results::{summarize, RunResult};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// Format tag of shard files (3: with a checksum).
pub const SHARD_FORMAT: &str = "noneq-shard/3";

/// What `noneq run --shard i/n` writes: the accumulators of the shard's samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardResult {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// Version of noneq that produced the file.
    pub noneq_version: String,
    /// The scene as run (after command-line overrides; holds seed and samples).
    pub scene: Scene,
    /// Which shard.
    pub shard: ShardSpec,
    /// [`CHUNK_SAMPLES`] of the producing version.
    pub chunk_samples: u64,
    /// Total integration steps per sample.
    pub steps_per_sample: u64,
    /// The tree nodes covering the shard's chunks, in chunk order.
    pub nodes: Vec<Node<SeriesAccumulator>>,
    /// SHA-256 (hex) of the file's JSON with this field empty ([`ShardResult::content_checksum`]).
    #[serde(default)]
    pub checksum: String,
}

impl ShardResult {
    /// SHA-256 of the compact JSON of this shard with an empty `checksum` field: what
    /// [`run_shard`] stores and [`merge_shards`] verifies (a changed value, a truncated and
    /// repaired file, a shard edited by hand). serde_json writes floats in their shortest
    /// round-trip form, so a file read back serialises to the same bytes.
    pub fn content_checksum(&self) -> String {
        let mut unsigned = self.clone();
        unsigned.checksum.clear();
        let json = serde_json::to_vec(&unsigned).expect("a shard serialises");
        Sha256::digest(json)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

/// Run a scene: all samples in parallel, deterministically (sample i uses the stream
/// (seed, i); the accumulation order is fixed), reporting to `observers`.
///
/// # Errors
/// An invalid scene (naming the field) or a sample that blew up.
pub fn run_scene(scene: &Scene, observers: &Observers) -> Result<RunResult, RunError> {
    let whole = run_shard(scene, ShardSpec::WHOLE, observers)?;
    Ok(merge_shards(&[whole]).expect("a single whole shard always merges"))
}

/// Run only the samples of `shard` and return its accumulators.
///
/// # Errors
/// As [`run_scene`].
pub fn run_shard(
    scene: &Scene,
    shard: ShardSpec,
    observers: &Observers,
) -> Result<ShardResult, RunError> {
    let plan = Plan::from_scene(scene)?;
    check_shard_count(shard)?;
    let nodes = run_nodes(&plan, shard, observers)?;
    let mut result = ShardResult {
        format: SHARD_FORMAT.to_string(),
        noneq_version: env!("CARGO_PKG_VERSION").to_string(),
        scene: scene.clone(),
        shard,
        chunk_samples: CHUNK_SAMPLES,
        steps_per_sample: plan.steps_per_sample(),
        nodes,
        checksum: String::new(),
    };
    result.checksum = result.content_checksum();
    Ok(result)
}

/// At most [`crate::limits::MAX_SHARDS`] shards (a shard past the run's chunks is empty,
/// which is allowed: a job array need not know the sample count).
///
/// # Errors
/// A shard count past the limit.
pub fn check_shard_count(shard: ShardSpec) -> Result<(), ShardError> {
    if shard.count() > crate::limits::MAX_SHARDS {
        return Err(ShardError::Spec(format!(
            "--shard {shard}: {} shards exceed the limit {:.0e} (noneq::limits)",
            shard.count(),
            crate::limits::MAX_SHARDS as f64
        )));
    }
    Ok(())
}

/// Combine the shards of one run into its results, bitwise equal to the single run.
///
/// Refuses shards of different scenes (including seed and sample count), versions, chunk
/// sizes or shard counts, duplicate shards, and a set that misses a shard.
///
/// # Errors
/// Which field differs, or which shard is missing or given twice.
pub fn merge_shards(shards: &[ShardResult]) -> Result<RunResult, ShardError> {
    let mismatch = |m: String| Err(ShardError::Mismatch(m));
    let Some(head) = shards.first() else {
        return mismatch("no shard files given".to_string());
    };
    for s in shards {
        if s.format != SHARD_FORMAT {
            return mismatch(format!(
                "shard {}: field `format` is `{}`, expected `{SHARD_FORMAT}`",
                s.shard, s.format
            ));
        }
        if s.checksum != s.content_checksum() {
            return mismatch(format!(
                "shard {} of scene `{}`: field `checksum` does not match the content: the file was changed after noneq wrote it",
                s.shard, s.scene.name
            ));
        }
        ShardSpec::new(s.shard.index(), s.shard.count())
            .map_err(|e| ShardError::Mismatch(format!("field `shard`: {e}")))?;
        let differs = [
            ("noneq_version", s.noneq_version != head.noneq_version),
            ("chunk_samples", s.chunk_samples != head.chunk_samples),
            ("shard.count", s.shard.count() != head.shard.count()),
            ("scene.name", s.scene.name != head.scene.name),
            ("scene.seed", s.scene.seed != head.scene.seed),
            ("scene.samples", s.scene.samples != head.scene.samples),
            ("scene", s.scene != head.scene),
            (
                "steps_per_sample",
                s.steps_per_sample != head.steps_per_sample,
            ),
        ];
        if let Some((field, _)) = differs.iter().find(|(_, d)| *d) {
            return mismatch(format!(
                "field `{field}` differs between shard {} (scene `{}`, seed {}, {} samples) and shard {} (scene `{}`, seed {}, {} samples): shards of different runs",
                head.shard, head.scene.name, head.scene.seed, head.scene.samples,
                s.shard, s.scene.name, s.scene.seed, s.scene.samples
            ));
        }
    }
    if head.chunk_samples != CHUNK_SAMPLES {
        return mismatch(format!(
            "field `chunk_samples` is {}, this version uses {CHUNK_SAMPLES}",
            head.chunk_samples
        ));
    }
    let plan = Plan::from_scene(&head.scene)
        .map_err(|e| ShardError::Mismatch(format!("field `scene`: {e}")))?;
    if plan.steps_per_sample() != head.steps_per_sample {
        return mismatch(format!(
            "field `steps_per_sample` is {}, the scene has {}",
            head.steps_per_sample,
            plan.steps_per_sample()
        ));
    }
    check_shard_count(head.shard)
        .map_err(|e| ShardError::Mismatch(format!("field `shard`: {e}")))?;
    coverage(shards, head.shard.count())?;
    let shape = plan.accumulator_shape();
    let chunks = chunk_count(plan.samples);
    for s in shards {
        let (first, last) = s.shard.chunks(chunks);
        if s.nodes.is_empty() && first < last {
            return mismatch(format!(
                "shard {}: field `nodes` is empty, but the shard covers chunks {first}..{last}",
                s.shard
            ));
        }
        for n in &s.nodes {
            let height = u64::BITS - chunks.leading_zeros();
            if n.level > height || u128::from(n.index) << n.level >= u128::from(chunks) {
                return mismatch(format!(
                    "shard {}: field `nodes`: node ({}, {}) lies outside the run's {chunks} chunks",
                    s.shard, n.level, n.index
                ));
            }
            let (first, last) = node_samples(n.level, n.index, plan.samples);
            n.acc.check_shape(&shape, first, last).map_err(|e| {
                ShardError::Mismatch(format!(
                    "shard {}: node ({}, {}): {e}",
                    s.shard, n.level, n.index
                ))
            })?;
        }
    }
    let nodes = shards
        .iter()
        .flat_map(|s| s.nodes.iter().map(move |n| (n, s.shard)));
    let root = merge_nodes(head.scene.samples, nodes)?.ok_or_else(|| {
        ShardError::Mismatch("field `scene.samples`: a run has at least one sample".to_string())
    })?;
    let mut result = summarize(&head.scene, &plan, &root);
    result.noneq_version.clone_from(&head.noneq_version);
    Ok(result)
}

/// Every shard `0..count` given exactly once (without allocating per shard of the count).
fn coverage(shards: &[ShardResult], count: u64) -> Result<(), ShardError> {
    let mut given: Vec<u64> = shards.iter().map(|s| s.shard.index()).collect();
    given.sort_unstable();
    if let Some(w) = given.windows(2).find(|w| w[0] == w[1]) {
        return Err(ShardError::Mismatch(format!(
            "shard {}/{count} given twice",
            w[0]
        )));
    }
    let missing = count - given.len() as u64;
    if missing == 0 {
        return Ok(());
    }
    const LISTED: usize = 8;
    let mut next = 0;
    let mut listed = Vec::new();
    for i in (0..count).filter(|i| {
        let found = given.get(next) == Some(i);
        next += usize::from(found);
        !found
    }) {
        listed.push(format!("{i}/{count}"));
        if listed.len() == LISTED {
            break;
        }
    }
    Err(ShardError::Mismatch(format!(
        "missing {missing} shard(s): {}{}",
        listed.join(", "),
        if missing > LISTED as u64 { ", ..." } else { "" }
    )))
}
