//! The `noneq` command line.

use clap::{Parser, Subcommand};
use noneq::run::{merge_shards, run_scene, run_shard, ShardSpec};
use noneq::scenes;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "noneq",
    version,
    about = "Verification harness for the nonequilibrium identities of dissipative particles"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the built-in scenes.
    Scenes,
    /// Print a built-in scene's JSON (a starting point for your own scene file).
    Show {
        /// Built-in scene name.
        name: String,
    },
    /// Run a scene (built-in name or JSON file) and write DIR/results.json.
    Run {
        /// Built-in scene name or path to a scene file.
        scene: String,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Override the number of samples.
        #[arg(long)]
        samples: Option<u64>,
        /// Override the seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Run only shard i of n (0 <= i < n) and write DIR/shard-i-of-n.json; combine the
        /// shards with `noneq merge`.
        #[arg(long, value_name = "i/n")]
        shard: Option<ShardSpec>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Combine the shard files of one run (files, or directories holding shard-*.json)
    /// into DIR/results.json, bitwise equal to the single run.
    Merge {
        /// Shard files or directories.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run every built-in scene at its default scale; write DIR/<scene>/results.json and DIR/report.md.
    Reproduce {
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
}

fn main() -> ExitCode {
    match execute(Cli::parse().command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn execute(command: Command) -> Result<(), Box<dyn std::error::Error>> {
    match command {
        Command::Scenes => {
            for s in scenes::builtin() {
                println!("{:34} {}", s.name, s.description);
            }
        }
        Command::Show { name } => {
            let s = scenes::load(&name)?;
            println!(
                "{}",
                serde_json::to_string_pretty(&s).expect("scene serializes")
            );
        }
        Command::Run {
            scene,
            out,
            samples,
            seed,
            shard,
            quiet,
        } => {
            let mut s = scenes::load(&scene)?;
            if let Some(n) = samples {
                s.samples = n;
            }
            if let Some(seed) = seed {
                s.seed = seed;
            }
            let started = std::time::Instant::now();
            let (path, steps) = match shard {
                Some(shard) => {
                    let r = run_shard(&s, shard, !quiet)?;
                    (noneq::report::write_shard(&out, &r)?, r.steps_per_sample)
                }
                None => {
                    let r = run_scene(&s, !quiet)?;
                    (noneq::report::write_results(&out, &r)?, r.steps_per_sample)
                }
            };
            eprintln!(
                "{}{}: {} samples x {} steps in {:.2} s -> {}",
                s.name,
                shard.map(|x| format!(" shard {x}")).unwrap_or_default(),
                s.samples,
                steps,
                started.elapsed().as_secs_f64(),
                path.display()
            );
        }
        Command::Merge { shards, out } => {
            let parts = noneq::report::read_shards(&shards)?;
            let r = merge_shards(&parts)?;
            let path = noneq::report::write_results(&out, &r)?;
            eprintln!(
                "{}: {} shards -> {}",
                r.scene.name,
                parts.len(),
                path.display()
            );
        }
        Command::Reproduce { out, quiet } => noneq::report::reproduce(&out, !quiet)?,
    }
    Ok(())
}
