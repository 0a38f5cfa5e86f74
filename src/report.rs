//! `noneq reproduce`: run every built-in scene at its default scale and write a report.

use crate::error::RunError;
use crate::run::{run_scene, RunResult, ShardResult};
use crate::scenes;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Write `result` as DIR/results.json (creating DIR).
pub fn write_results(dir: &Path, result: &RunResult) -> Result<PathBuf, RunError> {
    let io = |source| RunError::Io {
        path: dir.display().to_string(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(io)?;
    let path = dir.join("results.json");
    let text = serde_json::to_string_pretty(result).expect("results serialize");
    std::fs::write(&path, text).map_err(io)?;
    Ok(path)
}

/// Write `shard` as DIR/shard-I-of-N.json (creating DIR).
pub fn write_shard(dir: &Path, shard: &ShardResult) -> Result<PathBuf, RunError> {
    let io = |source| RunError::Io {
        path: dir.display().to_string(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(io)?;
    let path = dir.join(format!(
        "shard-{}-of-{}.json",
        shard.shard.index(),
        shard.shard.count()
    ));
    let text = serde_json::to_string(shard).expect("shards serialize");
    std::fs::write(&path, text).map_err(io)?;
    Ok(path)
}

/// Read the shard files at `paths`: a file is read as a shard, a directory contributes
/// every `shard-*.json` in it.
pub fn read_shards(paths: &[PathBuf]) -> Result<Vec<ShardResult>, Box<dyn std::error::Error>> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("shard-") && n.ends_with(".json"))
                })
                .collect();
            if found.is_empty() {
                return Err(
                    format!("{}: no shard-*.json files in this directory", p.display()).into(),
                );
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
            let text = std::fs::read_to_string(f).map_err(|e| format!("{}: {e}", f.display()))?;
            serde_json::from_str(&text)
                .map_err(|e| format!("{}: not a shard file: {e}", f.display()).into())
        })
        .collect()
}

/// Run all built-in scenes into DIR/<scene>/results.json and summarize them in DIR/report.md.
pub fn reproduce(out: &Path, progress: bool) -> Result<(), RunError> {
    let mut md = String::from("# noneq reproduce\n\nProduced by `noneq reproduce`; every number below is in the results.json beside it.\n\n");
    md.push_str("| scene | samples | steps/sample | wall time (s) | observable at the last output time: mean ± standard error |\n|---|---|---|---|---|\n");
    for scene in scenes::builtin() {
        let started = std::time::Instant::now();
        let r = run_scene(&scene, progress)?;
        let secs = started.elapsed().as_secs_f64();
        write_results(&out.join(&scene.name), &r)?;
        let last = r.times.len() - 1;
        let cells: Vec<String> = r
            .observables
            .iter()
            .map(|(name, s)| format!("{name} = {:.4e} ± {:.1e}", s.mean[last], s.std_error[last]))
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.2} | t = {:.2}: {} |",
            scene.name,
            r.samples,
            r.steps_per_sample,
            secs,
            r.times[last],
            cells.join("; ")
        );
        if progress {
            eprintln!("{}: {:.2} s", scene.name, secs);
        }
    }
    let path = out.join("report.md");
    std::fs::write(&path, md).map_err(|source| RunError::Io {
        path: path.display().to_string(),
        source,
    })?;
    eprintln!("report: {}", path.display());
    Ok(())
}
