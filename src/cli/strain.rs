//! `noneq strain-free-energy`: ln Z(beta, s)/Z(beta, 0) of a granular scene's system by
//! thermodynamic integration (route (a) of [`noneq::identities::strain_free_energy`]) and
//! the curvature c = d^2 ln Z/ds^2 at s = 0 by the Born + fluctuation route (b), from the
//! s = 0 node's starts. The curvature is printed as the scene's `analysis.strain_curvature`
//! block, the reference the exact IFT verdicts of a sheared scene use.

use super::io::{ensure_dir, load_scene, write_text, CliError};
use noneq::ensemble::granular::Preparation;
use noneq::identities::strain_free_energy::{curvature, tilt_profile, ChainParams};
use noneq::plan::{Plan, SystemPlan};
use noneq::scene::CurvatureReference;
use serde::Serialize;
use std::path::PathBuf;

/// Arguments of `noneq strain-free-energy`.
#[derive(clap::Args)]
pub struct StrainArgs {
    /// Built-in granular scene or scene file (its system, beta and Metropolis start are used;
    /// the dashpot and the shear play no part in Z).
    scene: String,
    /// Uniform grid of tilts, starting at 0 (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "0,0.02,0.04,0.06")]
    strains: Vec<f64>,
    /// Independent canonical starts per tilt.
    #[arg(long, default_value_t = 100)]
    starts: u64,
    /// Measurements of W per start (the first at the prepared configuration).
    #[arg(long, default_value_t = 26)]
    measurements: u64,
    /// Metropolis sweeps between measurements.
    #[arg(long, default_value_t = 40)]
    spacing: u64,
    /// Seed (start i of tilt k uses stream (seed, k 2^32 + i)).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Serialize)]
struct Node {
    strain: f64,
    mean_w: (f64, f64),
    ln_z: (f64, f64),
}

#[derive(Serialize)]
struct Output {
    scene: String,
    beta: f64,
    starts_per_tilt: u64,
    profile: Vec<Node>,
    curvature: (f64, f64),
    born: (f64, f64),
    fluctuation: (f64, f64),
    shear_modulus: (f64, f64),
    strain_curvature: CurvatureReference,
}

/// Run the command.
pub fn run(a: &StrainArgs) -> Result<(), CliError> {
    let scene = load_scene(&a.scene)?;
    let plan = Plan::from_scene(&scene)?;
    let SystemPlan::Granular(g) = &plan.system else {
        return Err(format!(
            "scene `{}`: the strain free energy needs a granular system",
            scene.name
        )
        .into());
    };
    let Preparation::Metropolis(metropolis) = g.start else {
        return Err(format!(
            "scene `{}`: the strain free energy needs a `metropolis` start",
            scene.name
        )
        .into());
    };
    let grid_ok = a.strains.len() >= 2
        && a.strains[0] == 0.0
        && a.strains.iter().all(|s| s.is_finite())
        && a.strains.windows(2).all(|w| {
            ((w[1] - w[0]) - (a.strains[1] - a.strains[0])).abs() <= 1e-9 * a.strains[1].abs()
                && w[1] > w[0]
        });
    if !grid_ok {
        return Err("--strains: need a uniform increasing grid of at least 2 tilts starting at 0, e.g. 0,0.02,0.04".into());
    }
    if a.starts < 2 || a.measurements < 1 {
        return Err("--starts must be >= 2 and --measurements >= 1".into());
    }
    let chain = ChainParams {
        metropolis,
        measurements: a.measurements,
        spacing: a.spacing,
    };
    let started = std::time::Instant::now();
    let (profile, records) =
        tilt_profile(&g.system, &chain, plan.beta, &a.strains, a.seed, a.starts);
    let c = curvature(&records[0], plan.beta, g.system.volume());
    let pair = |e: &noneq::stats::Estimate| (e.value, e.std_error);
    let command = format!(
        "noneq strain-free-energy {} --strains {} --starts {} --measurements {} --spacing {} --seed {}",
        a.scene,
        a.strains.iter().map(f64::to_string).collect::<Vec<_>>().join(","),
        a.starts,
        a.measurements,
        a.spacing,
        a.seed
    );
    let out = Output {
        scene: scene.name.clone(),
        beta: plan.beta,
        starts_per_tilt: a.starts,
        profile: profile
            .iter()
            .map(|n| Node {
                strain: n.strain,
                mean_w: pair(&n.mean_w),
                ln_z: pair(&n.ln_z()),
            })
            .collect(),
        curvature: pair(&c.total),
        born: pair(&c.born),
        fluctuation: pair(&c.fluctuation),
        shear_modulus: pair(&c.shear_modulus),
        strain_curvature: CurvatureReference {
            value: c.total.value,
            std_error: c.total.std_error,
            max_strain: *a.strains.last().expect("at least 2 tilts"),
            source: command,
        },
    };
    println!("| s | <W>_s | ln Z(s)/Z(0) (TI) | c s^2/2 (curvature) |\n|---|---|---|---|");
    for n in &out.profile {
        println!(
            "| {:.4} | {:.5} ± {:.5} | {:.4} ± {:.4} | {:.4} ± {:.4} |",
            n.strain,
            n.mean_w.0,
            n.mean_w.1,
            n.ln_z.0,
            n.ln_z.1,
            0.5 * c.total.value * n.strain * n.strain,
            0.5 * c.total.std_error * n.strain * n.strain
        );
    }
    println!(
        "curvature c = {:.2} ± {:.2} (Born {:.2}, fluctuation {:.2}); shear modulus G = {:.4} ± {:.4}",
        c.total.value, c.total.std_error, c.born.value, c.fluctuation.value, c.shear_modulus.value, c.shear_modulus.std_error
    );
    println!(
        "scene block: \"analysis\": {{ \"strain_curvature\": {} }}",
        serde_json::to_string(&out.strain_curvature)?
    );
    ensure_dir(&a.out)?;
    let path = a.out.join("strain_free_energy.json");
    write_text(&path, &serde_json::to_string_pretty(&out)?)?;
    let profile: Vec<(f64, f64, f64)> = out
        .profile
        .iter()
        .map(|n| (n.strain, n.ln_z.0, n.ln_z.1))
        .collect();
    super::figures::draw(
        &a.out,
        &super::figures::strain_free_energy(&out.scene, &profile, out.curvature),
    )?;
    eprintln!(
        "{:.1} s -> {}",
        started.elapsed().as_secs_f64(),
        path.display()
    );
    Ok(())
}
