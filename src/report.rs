//! `noneq reproduce`: run every built-in scene at its default scale and write a report.

use crate::error::RunError;
use crate::run::{run_scene, RunResult};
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
