//! The `noneq` command line.

use clap::{Parser, Subcommand};
use noneq::run::run_scene;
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
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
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
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Scenes => {
            for s in scenes::builtin() {
                println!("{:34} {}", s.name, s.description);
            }
            Ok(())
        }
        Command::Show { name } => scenes::load(&name).map(|s| {
            println!(
                "{}",
                serde_json::to_string_pretty(&s).expect("scene serializes")
            )
        }),
        Command::Run {
            scene,
            out,
            samples,
            seed,
            quiet,
        } => scenes::load(&scene).and_then(|mut s| {
            if let Some(n) = samples {
                s.samples = n;
            }
            if let Some(seed) = seed {
                s.seed = seed;
            }
            let started = std::time::Instant::now();
            let r = run_scene(&s, !quiet)?;
            let path = noneq::report::write_results(&out, &r)?;
            eprintln!(
                "{}: {} samples x {} steps in {:.2} s -> {}",
                s.name,
                r.samples,
                r.steps_per_sample,
                started.elapsed().as_secs_f64(),
                path.display()
            );
            Ok(())
        }),
        Command::Reproduce { out, quiet } => noneq::report::reproduce(&out, !quiet),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
