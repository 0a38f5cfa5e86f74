//! Running a scene, whole or as a shard, and merging shards bitwise.
//!
//! A run is the merge of its shards' reduction-tree nodes ([`crate::engine::reducer`]); a
//! single run is the one shard `0/1`. Shard files carry the scene, the version and the
//! chunk size, and [`merge_shards`] refuses shards that do not belong to one run or do not
//! cover it exactly once.

use crate::engine::dispatch::{run_nodes, Observers};
use crate::engine::reducer::{merge_nodes, Node, ShardError, ShardSpec, CHUNK_SAMPLES};
use crate::engine::series::SeriesAccumulator;
use crate::error::RunError;
use crate::plan::Plan;
use crate::results::{summarize, RunResult};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};

/// Format tag of shard files.
pub const SHARD_FORMAT: &str = "noneq-shard/2";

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
    let nodes = run_nodes(&plan, shard, observers)?;
    Ok(ShardResult {
        format: SHARD_FORMAT.to_string(),
        noneq_version: env!("CARGO_PKG_VERSION").to_string(),
        scene: scene.clone(),
        shard,
        chunk_samples: CHUNK_SAMPLES,
        steps_per_sample: plan.steps_per_sample(),
        nodes,
    })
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
    let count = head.shard.count();
    let mut seen = vec![false; count as usize];
    for s in shards {
        if std::mem::replace(&mut seen[s.shard.index() as usize], true) {
            return mismatch(format!("shard {} given twice", s.shard));
        }
    }
    let missing: Vec<String> = (0..count)
        .filter(|&i| !seen[i as usize])
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return mismatch(format!("missing shard(s) {}", missing.join(", ")));
    }
    let plan = Plan::from_scene(&head.scene)
        .map_err(|e| ShardError::Mismatch(format!("field `scene`: {e}")))?;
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
