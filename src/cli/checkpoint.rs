//! The checkpoint of a run: DIR/checkpoint.jsonl (a shard's: checkpoint-shard-I-of-N.jsonl)
//! keeps the accumulators of the finished nodes of one level of the reduction tree, so an
//! interrupted run (Ctrl-C, a killed job, a full disk) loses at most the nodes in flight,
//! and `noneq run --resume` completes it bitwise equal to an uninterrupted run (the reducer
//! merges restored and computed nodes along the same tree).
//!
//! The level is the lowest at which the run has at most [`CHECKPOINT_NODES`] nodes: an
//! accumulator's size grows with its samples only up to the identities' order statistics
//! (2 sqrt(samples) values per output time), so the file stays within about
//! [`CHECKPOINT_NODES`] times the size of the final accumulator (paper-fig1 at 800,000
//! samples: 49 nodes of 16,384 samples, each with 2 x 895 order statistics at each of 167
//! times, about 0.3 GB in all), where one line per chunk of 8 samples would be 20 GB. An
//! interruption loses at most the nodes in flight, one per worker thread, each at most
//! 1/49 of such a run.
//!
//! Line 1 is a header (format, version, the scene as run, the shard); every further line is
//! one node `{"level": l, "index": j, "acc": ...}`, written whole and flushed when the node
//! finishes. A run killed mid-write leaves an incomplete last line, which a resume ignores.

use super::io::CliError;
use noneq::engine::dispatch::ChunkStore;
use noneq::engine::reducer::ShardSpec;
use noneq::engine::reducer::{chunk_count, cover, node_samples};
use noneq::engine::series::SeriesAccumulator;
use noneq::plan::Plan;
use noneq::scene::Scene;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Format tag of the checkpoint's header.
const FORMAT: &str = "noneq-checkpoint/1";

/// Most nodes a checkpoint keeps (module docs).
pub const CHECKPOINT_NODES: u64 = 64;

#[derive(Serialize, Deserialize, PartialEq)]
struct Header {
    format: String,
    noneq_version: String,
    scene: Scene,
    shard: ShardSpec,
}

#[derive(Serialize, Deserialize)]
struct Entry {
    level: u32,
    index: u64,
    acc: SeriesAccumulator,
}

/// The checkpoint file of a run in `dir` (one per shard).
pub fn path(dir: &Path, shard: Option<ShardSpec>) -> PathBuf {
    dir.join(match shard {
        Some(s) => format!("checkpoint-shard-{}-of-{}.jsonl", s.index(), s.count()),
        None => "checkpoint.jsonl".to_string(),
    })
}

/// A run's checkpoint: the chunks restored from an earlier run, and the file new chunks
/// are appended to.
pub struct Checkpoint {
    path: PathBuf,
    /// The tree level kept, and the shard's own top nodes below it.
    level: u32,
    tops: Vec<(u32, u64)>,
    restored: HashMap<(u32, u64), SeriesAccumulator>,
    file: Mutex<File>,
    failed: Mutex<Option<String>>,
}

impl Checkpoint {
    /// Start the checkpoint of `scene`'s `shard` in `dir`. Without `resume` an existing
    /// checkpoint is refused (it holds an interrupted run's work); with `resume` it must
    /// exist and belong to this scene and shard, and its chunks are restored.
    pub fn open(
        dir: &Path,
        scene: &Scene,
        plan: &Plan,
        shard: Option<ShardSpec>,
        resume: bool,
    ) -> Result<Checkpoint, CliError> {
        let path = path(dir, shard);
        let header = Header {
            format: FORMAT.to_string(),
            noneq_version: env!("CARGO_PKG_VERSION").to_string(),
            scene: scene.clone(),
            shard: shard.unwrap_or(ShardSpec::WHOLE),
        };
        let exists = path.exists();
        let restored = match (exists, resume) {
            (true, false) => {
                return Err(format!(
                    "{}: an interrupted run's checkpoint is here; pass --resume to complete it, or delete the file to start over",
                    path.display()
                )
                .into())
            }
            (false, true) => {
                return Err(format!(
                    "--resume: no checkpoint {} to resume (the run finished, or never started in this folder)",
                    path.display()
                )
                .into())
            }
            (true, true) => restore(&path, &header, plan)?,
            (false, false) => HashMap::new(),
        };
        // Rewrite the file with the header and the restored chunks only (drops an incomplete
        // last line), atomically, then append to it.
        let mut text = serde_json::to_string(&header)? + "\n";
        let mut nodes: Vec<_> = restored.iter().collect();
        nodes.sort_by_key(|(k, _)| **k);
        for (&(level, index), acc) in nodes {
            text += &serde_json::to_string(&EntryRef { level, index, acc })?;
            text.push('\n');
        }
        super::io::write_text(&path, &text)?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let chunks = chunk_count(plan.samples);
        let level = (u64::BITS - (chunks.saturating_sub(1) / CHECKPOINT_NODES).leading_zeros())
            .min(u64::BITS - 1);
        let (first, last) = header.shard.chunks(chunks);
        Ok(Checkpoint {
            path,
            level,
            tops: cover(first, last),
            restored,
            file: Mutex::new(file),
            failed: Mutex::new(None),
        })
    }

    /// Samples restored from the earlier run.
    pub fn restored(&self, samples: u64) -> u64 {
        self.restored
            .keys()
            .map(|&(l, i)| {
                let (first, last) = node_samples(l, i, samples);
                last - first
            })
            .sum()
    }

    /// The run failed in a way a resume would repeat (a blow-up, an invalid shard): remove
    /// the checkpoint so that the corrected scene can start afresh.
    pub fn discard(self) {
        let _ = std::fs::remove_file(&self.path);
    }

    /// The run finished and its results are written: remove the checkpoint. A failure to
    /// append a chunk during the run is reported here (the run itself is complete).
    pub fn finish(self) -> Result<(), CliError> {
        if let Some(e) = self.failed.into_inner().unwrap_or_else(|e| e.into_inner()) {
            eprintln!("warning: the checkpoint could not be kept up to date: {e}");
        }
        std::fs::remove_file(&self.path).map_err(|e| format!("{}: {e}", self.path.display()))?;
        Ok(())
    }
}

#[derive(Serialize)]
struct EntryRef<'a> {
    level: u32,
    index: u64,
    acc: &'a SeriesAccumulator,
}

/// The chunks of the checkpoint at `path`, after checking that it belongs to `header`'s run.
fn restore(
    path: &Path,
    header: &Header,
    plan: &Plan,
) -> Result<HashMap<(u32, u64), SeriesAccumulator>, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.split_inclusive('\n');
    let first = lines.next().unwrap_or("");
    let found: Header = serde_json::from_str(first.trim_end())
        .map_err(|e| format!("{}: line 1 is not a checkpoint header: {e}", path.display()))?;
    let differs = [
        ("format", found.format != header.format),
        ("noneq_version", found.noneq_version != header.noneq_version),
        ("shard", found.shard != header.shard),
        ("scene", found.scene != header.scene),
    ];
    if let Some((field, _)) = differs.iter().find(|(_, d)| *d) {
        return Err(format!(
            "{}: field `{field}` differs from this run's (scene `{}`, seed {}, {} samples, shard {}): --resume completes only the same scene, overrides and shard",
            path.display(),
            header.scene.name,
            header.scene.seed,
            header.scene.samples,
            header.shard
        )
        .into());
    }
    let mut nodes = HashMap::new();
    let chunks = chunk_count(plan.samples);
    let height = u64::BITS - chunks.leading_zeros();
    for (k, line) in lines.enumerate() {
        if !line.ends_with('\n') {
            eprintln!(
                "checkpoint: ignored the incomplete last entry of {} (the run was killed while writing it)",
                path.display()
            );
            break;
        }
        let e: Entry = serde_json::from_str(line.trim_end()).map_err(|e| {
            format!(
                "{}: line {} is not a chunk entry: {e}",
                path.display(),
                k + 2
            )
        })?;
        if e.level > height || u128::from(e.index) << e.level >= u128::from(chunks) {
            return Err(format!(
                "{}: line {}: node ({}, {}) is outside the run's {chunks} chunks",
                path.display(),
                k + 2,
                e.level,
                e.index
            )
            .into());
        }
        let (first, last) = node_samples(e.level, e.index, plan.samples);
        e.acc
            .check_shape(&plan.accumulator_shape(), first, last)
            .map_err(|m| format!("{}: line {}: {m}", path.display(), k + 2))?;
        nodes.insert((e.level, e.index), e.acc);
    }
    Ok(nodes)
}

impl ChunkStore for Checkpoint {
    fn restore(&self, level: u32, index: u64) -> Option<SeriesAccumulator> {
        self.restored.get(&(level, index)).cloned()
    }

    fn save(&self, level: u32, index: u64, acc: &SeriesAccumulator) {
        let kept =
            level == self.level || (level < self.level && self.tops.contains(&(level, index)));
        if !kept {
            return;
        }
        let line = match serde_json::to_string(&EntryRef { level, index, acc }) {
            Ok(l) => l + "\n",
            Err(e) => return self.fail(e.to_string()),
        };
        let mut file = self.file.lock().unwrap_or_else(|e| e.into_inner());
        if let Err(e) = file.write_all(line.as_bytes()).and_then(|()| file.flush()) {
            self.fail(format!("{}: {e}", self.path.display()));
        }
    }
}

impl Checkpoint {
    fn fail(&self, e: String) {
        let mut f = self.failed.lock().unwrap_or_else(|e| e.into_inner());
        f.get_or_insert(e);
    }
}
