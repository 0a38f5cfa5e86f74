//! The command line's files: results.json, shard files, report.md, per-sample files.

use noneq::results::RunResult;
use noneq::scene::Scene;
use noneq::shards::ShardResult;
use std::path::{Path, PathBuf};

/// A boxed error with the file named.
pub type CliError = Box<dyn std::error::Error>;

fn io_error(path: &Path, e: impl std::fmt::Display) -> CliError {
    format!("{}: {e}", path.display()).into()
}

/// A built-in scene by name, or a scene file by path.
pub fn load_scene(name_or_path: &str) -> Result<Scene, CliError> {
    if noneq::scenes::BUILTIN
        .iter()
        .any(|(n, _)| *n == name_or_path)
    {
        return Ok(noneq::scenes::load(name_or_path)?);
    }
    let path = Path::new(name_or_path);
    if !path.exists() {
        return Err(noneq::scenes::load(name_or_path)
            .expect_err("not built in")
            .into());
    }
    let text = read_regular(path, MAX_SCENE_BYTES)?;
    Scene::from_json(&text).map_err(|e| io_error(path, e))
}

/// Largest scene file: a scene is a few kilobytes; 1 MiB leaves room for long per-sample
/// time lists and refuses a wrong file (a results.json, a data dump) at once.
const MAX_SCENE_BYTES: u64 = 1 << 20;

/// Largest shard file: the accumulators of 10^5 output times x 18 observables with the
/// identities' order statistics are a few hundred MB (see `noneq::limits`).
const MAX_SHARD_BYTES: u64 = 4 << 30;

/// The text of the regular file `path` of at most `limit` bytes. Pipes, devices and
/// folders are refused before they are read (a named pipe would block forever).
fn read_regular(path: &Path, limit: u64) -> Result<String, CliError> {
    let meta = std::fs::metadata(path).map_err(|e| io_error(path, e))?;
    if !meta.is_file() {
        return Err(io_error(
            path,
            "not a regular file (a folder, a pipe or a device): give a file",
        ));
    }
    if meta.len() > limit {
        return Err(io_error(
            path,
            format!(
                "{} bytes is more than the {limit} a file of this kind can have",
                meta.len()
            ),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| io_error(path, e))?;
    String::from_utf8(bytes).map_err(|e| io_error(path, format!("not UTF-8 text: {e}")))
}

/// Create `dir` (and its parents).
pub fn ensure_dir(dir: &Path) -> Result<(), CliError> {
    std::fs::create_dir_all(dir).map_err(|e| io_error(dir, e))
}

/// Write `text` to `path` atomically: into a temporary file in the same folder, then
/// renamed over `path`, so a failed write (disk full, a size limit) never leaves a
/// truncated file where a complete one was.
pub fn write_text(path: &Path, text: &str) -> Result<(), CliError> {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let result = std::fs::write(&tmp, text).and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|e| io_error(path, e))
}

/// Write `result` as DIR/results.json.
pub fn write_results(dir: &Path, result: &RunResult) -> Result<PathBuf, CliError> {
    ensure_dir(dir)?;
    let path = dir.join("results.json");
    write_text(&path, &serde_json::to_string_pretty(result)?)?;
    Ok(path)
}

/// Write `shard` as DIR/shard-I-of-N.json.
pub fn write_shard(dir: &Path, shard: &ShardResult) -> Result<PathBuf, CliError> {
    ensure_dir(dir)?;
    let path = dir.join(format!(
        "shard-{}-of-{}.json",
        shard.shard.index(),
        shard.shard.count()
    ));
    write_text(&path, &serde_json::to_string(shard)?)?;
    Ok(path)
}

/// Read the shard files at `paths`: a file is read as a shard, a directory contributes
/// every `shard-*.json` in it.
pub fn read_shards(paths: &[PathBuf]) -> Result<Vec<ShardResult>, CliError> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| io_error(p, e))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("shard-") && n.ends_with(".json"))
                })
                .collect();
            if found.is_empty() {
                return Err(io_error(p, "no shard-*.json files in this directory"));
            }
            found.sort();
            files.extend(found);
        } else {
            files.push(p.clone());
        }
    }
    files
        .iter()
        .map(|f| {
            let text = read_regular(f, MAX_SHARD_BYTES)?;
            serde_json::from_str(&text).map_err(|e| io_error(f, format!("not a shard file: {e}")))
        })
        .collect()
}
