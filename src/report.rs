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

/// Times (nearest output) at which the identity table is printed.
const IDENTITY_TIMES: [f64; 7] = [0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 5.0];

const IDENTITY_HEADER: &str = "\n## Identities along the run (t0 = 0, I = beta H)\n\n\
The paper's (15) says <e^{-int Omega}> = 1 (Delta F = -ln <e^{-int Omega}> = 0) and (19) \
says omega = 0; with Lees-Edwards the exact value is Delta F(t) = -ln Z(beta, gdot t)/Z(beta, 0) \
and omega(t) = -d/dt e^{-Delta F} (VERIFICATION.md). The error of an exponential average is \
meaningful only while the weights have a finite second moment (for the paper's system at \
2000 samples: t <= 0.2); beyond that read the numbers as lower bounds on Delta F.\n";

/// The identities of a run that recorded the path-integral observables, at `IDENTITY_TIMES`.
fn identity_table(r: &RunResult) -> Option<String> {
    let get = |name: &str| r.observables.get(name);
    let (omega, s, w, ow) = (
        get("omega_eq")?,
        get("int_omega")?,
        get("ift_weight")?,
        get("omega_weighted")?,
    );
    let mut t = String::from("| t | <Omega> | S = <int Omega> | <e^{-int Omega}> | -ln <e^{-int Omega}> | omega(t) |\n|---|---|---|---|---|---|\n");
    for target in IDENTITY_TIMES {
        let Some(k) = r.times.iter().position(|&x| x >= target - 1e-9) else {
            continue;
        };
        let _ = writeln!(
            t,
            "| {:.3} | {:.4} ± {:.4} | {:.4} ± {:.4} | {:.4e} ± {:.1e} | {:.4} ± {:.4} | {:.4} ± {:.4} |",
            r.times[k],
            omega.mean[k],
            omega.std_error[k],
            s.mean[k],
            s.std_error[k],
            w.mean[k],
            w.std_error[k],
            -w.mean[k].ln(),
            w.std_error[k] / w.mean[k],
            ow.mean[k],
            ow.std_error[k]
        );
    }
    Some(t)
}

/// Run all built-in scenes into `DIR/<scene>/results.json` and summarize them in `DIR/report.md`.
pub fn reproduce(out: &Path, progress: bool) -> Result<(), RunError> {
    let mut md = String::from("# noneq reproduce\n\nProduced by `noneq reproduce`; every number below is in the results.json beside it.\n\n");
    let mut identities = String::new();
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
        if let Some(table) = identity_table(&r) {
            let _ = write!(identities, "\n### {}\n\n{table}", scene.name);
        }
        if progress {
            eprintln!("{}: {:.2} s", scene.name, secs);
        }
    }
    if !identities.is_empty() {
        md.push_str(IDENTITY_HEADER);
        md.push_str(&identities);
    }
    let path = out.join("report.md");
    std::fs::write(&path, md).map_err(|source| RunError::Io {
        path: path.display().to_string(),
        source,
    })?;
    eprintln!("report: {}", path.display());
    Ok(())
}
