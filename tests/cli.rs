//! Claim: the command line works end to end: `noneq scenes` lists the built-in scenes,
//! `noneq run SCENE --out DIR` writes DIR/results.json holding the scene, the seed, the
//! version and the requested series; a bad scene file exits non-zero naming the field.
//! Negative control: a run of a nonexistent scene fails with a message.

use std::process::Command;

fn noneq() -> Command {
    Command::new(env!("CARGO_BIN_EXE_noneq"))
}

/// `noneq scenes` succeeds and lists the name of every built-in scene (`noneq::scenes::BUILTIN`).
#[test]
fn scenes_lists_every_builtin() {
    let out = noneq().arg("scenes").output().expect("runs");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for (name, _) in noneq::scenes::BUILTIN {
        assert!(text.contains(name), "{name} missing from:\n{text}");
    }
}

/// `noneq run damped-oscillator --samples 8 --seed 7 --out DIR` writes DIR/results.json holding the
/// seed, the sample count, the scene, the version, the 501 output times and the 8 per-sample energy
/// series, and DIR/provenance.json with the version, the command line, a UTC date, the thread count
/// and the wall time.
#[test]
fn run_writes_results_json() {
    let dir = std::env::temp_dir().join(format!("noneq-cli-{}", std::process::id()));
    let status = noneq()
        .args([
            "run",
            "damped-oscillator",
            "--samples",
            "8",
            "--seed",
            "7",
            "--quiet",
            "--out",
        ])
        .arg(&dir)
        .status()
        .expect("runs");
    assert!(status.success());
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).expect("written"))
            .expect("json");
    assert_eq!(r["seed"], 7);
    assert_eq!(r["samples"], 8);
    assert_eq!(r["scene"]["name"], "damped-oscillator");
    assert_eq!(r["noneq_version"], env!("CARGO_PKG_VERSION"));
    let times = r["times"].as_array().expect("times").len();
    assert_eq!(times, 501, "5.0 / 0.01 + 1 output times");
    assert_eq!(
        r["observables"]["energy"]["per_sample"]
            .as_array()
            .expect("per-sample")
            .len(),
        8
    );
    // The run's record beside it: version, command line, date, threads, times.
    let p: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("provenance.json")).expect("provenance.json"),
    )
    .expect("json");
    assert_eq!(p["noneq_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(p["command_line"][1], "run");
    assert!(p["date_utc"].as_str().expect("date").ends_with('Z'));
    assert!(p["threads"].as_u64().expect("threads") >= 1);
    assert!(p["wall_seconds"].as_f64().expect("wall") >= 0.0);
    std::fs::remove_dir_all(&dir).ok();
}

/// A scene file with a bad value (dt = -0.001) makes `noneq run` exit non-zero with a message
/// naming the field `integrator.dt`.
#[test]
fn bad_scene_file_exits_nonzero_naming_the_field() {
    let path = std::env::temp_dir().join(format!("noneq-bad-{}.json", std::process::id()));
    let text = include_str!("../scenes/damped-oscillator.json").replacen(
        "\"dt\": 0.001",
        "\"dt\": -0.001",
        1,
    );
    std::fs::write(&path, text).expect("write");
    let out = noneq()
        .args(["run", path.to_str().expect("utf8"), "--out", "/tmp/never"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("integrator.dt"));
    std::fs::remove_file(&path).ok();
}

/// Negative control: `noneq run` of a nonexistent scene exits non-zero with the message that it is
/// neither a built-in scene nor a file.
#[test]
fn unknown_scene_fails_with_message() {
    let out = noneq()
        .args(["run", "no-such-scene", "--out", "/tmp/never"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("neither a built-in scene"));
}

fn temp(tag: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("noneq-{tag}-{}", std::process::id()))
}

/// `output.per_sample` streams every sample's chosen values to DIR/samples.csv in sample
/// order: the file is the same for 1 and 2 worker threads, has one line per sample and
/// chosen time, holds the values results.json keeps per sample, and two shards' files
/// concatenate to it. Negative control: a
/// per-sample time off the output grid is refused naming the field.
#[test]
fn per_sample_file_is_deterministic_and_matches_the_results() {
    let scene = include_str!("../scenes/damped-oscillator.json").replacen(
        "\"interval\": 0.01,",
        "\"interval\": 0.01, \"per_sample\": { \"observables\": [\"energy\", \"int_omega\"], \"times\": [0.0, 1.0, 5.0] },",
        1,
    );
    let path = temp("per-sample-scene.json");
    std::fs::write(&path, &scene).expect("write");
    let run = |threads: &str, dir: &std::path::Path| {
        let ok = noneq()
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "run",
                path.to_str().expect("utf8"),
                "--samples",
                "40",
                "--quiet",
                "--out",
            ])
            .arg(dir)
            .status()
            .expect("runs")
            .success();
        assert!(ok);
        std::fs::read_to_string(dir.join("samples.csv")).expect("samples.csv")
    };
    let (d1, d2) = (temp("per-sample-1"), temp("per-sample-2"));
    let one = run("1", &d1);
    assert_eq!(
        one,
        run("2", &d2),
        "thread count changed the per-sample file"
    );
    let lines: Vec<&str> = one.lines().collect();
    assert_eq!(lines[0], "sample,t,energy,int_omega");
    assert_eq!(lines.len(), 1 + 40 * 3);
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d1.join("results.json")).expect("written"))
            .expect("json");
    let kept = &r["observables"]["energy"]["per_sample"];
    for (line, (sample, k)) in lines[1..]
        .iter()
        .zip((0..40).flat_map(|i| [(i, 0), (i, 100), (i, 500)]))
    {
        let cols: Vec<&str> = line.split(',').collect();
        assert_eq!(cols[0], sample.to_string());
        let energy: f64 = cols[2].parse().expect("number");
        assert_eq!(
            energy,
            kept[sample][k].as_f64().expect("kept value"),
            "{line}"
        );
    }
    // Two shards' files, headers dropped after the first, are the single run's file.
    let ds = temp("per-sample-shards");
    let mut joined = String::new();
    for i in 0..2 {
        let ok = noneq()
            .args([
                "run",
                path.to_str().expect("utf8"),
                "--samples",
                "40",
                "--quiet",
            ])
            .args(["--shard", &format!("{i}/2"), "--out"])
            .arg(&ds)
            .status()
            .expect("runs")
            .success();
        assert!(ok);
        let text =
            std::fs::read_to_string(ds.join(format!("samples-{i}-of-2.csv"))).expect("shard file");
        let skip = if i == 0 { 0 } else { 1 };
        for line in text.lines().skip(skip) {
            joined.push_str(line);
            joined.push('\n');
        }
    }
    assert_eq!(
        joined, one,
        "shard files do not concatenate to the single run's file"
    );
    std::fs::remove_dir_all(&ds).ok();
    let bad = scene.replacen("[0.0, 1.0, 5.0]", "[0.015]", 1);
    std::fs::write(&path, bad).expect("write");
    let out = noneq()
        .args(["run", path.to_str().expect("utf8"), "--out"])
        .arg(temp("never"))
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("output.per_sample.times"));
    for d in [&d1, &d2] {
        std::fs::remove_dir_all(d).ok();
    }
    std::fs::remove_file(&path).ok();
}

/// `noneq strain-free-energy` writes the profile and the curvature with its scene block;
/// a grid that does not start at 0 is refused naming `--strains`.
#[test]
fn strain_free_energy_command() {
    let dir = temp("strain");
    let out = noneq()
        .args([
            "strain-free-energy",
            "paper-fig1",
            "--strains",
            "0,0.02",
            "--starts",
            "4",
            "--measurements",
            "2",
            "--spacing",
            "2",
            "--out",
        ])
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("\"strain_curvature\""));
    let r: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("strain_free_energy.json")).expect("written"),
    )
    .expect("json");
    assert_eq!(r["profile"].as_array().expect("profile").len(), 2);
    assert!(r["curvature"][0].as_f64().expect("c").is_finite());
    let bad = noneq()
        .args([
            "strain-free-energy",
            "paper-fig1",
            "--strains",
            "0.01,0.02",
            "--out",
        ])
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--strains"));
    std::fs::remove_dir_all(&dir).ok();
}

/// `noneq reproduce` writes report.md with the gates' verdicts: the stiffness ramp's exact
/// Jarzynski statement passes and the printed "= 1" fails, as tests/scene_verdicts.rs gates;
/// no exponential average is printed with an error bar the estimator refuses; the figures
/// (Figs 1-5, the toys, Crooks, the strain free energy, work-precision) are drawn and shown.
#[test]
fn reproduce_reports_the_verdicts() {
    let dir = temp("reproduce");
    let ok = noneq()
        .args(["reproduce", "--quiet", "--out"])
        .arg(&dir)
        .status()
        .expect("runs")
        .success();
    assert!(ok);
    let md = std::fs::read_to_string(dir.join("report.md")).expect("report.md");
    let ramp = md
        .split("### ")
        .find(|s| s.starts_with("stiffness-ramp\n"))
        .expect("stiffness-ramp table");
    assert!(ramp.contains("ift.exact: **pass**"));
    assert!(ramp.contains("ift.paper: **fail**"));
    assert!(
        md.contains("(no error bar)"),
        "late-time exponential averages carry no error bar"
    );
    for (name, _) in noneq::scenes::BUILTIN {
        assert!(dir.join(name).join("results.json").exists(), "{name}");
    }
    // The figures: Figs 1 and 3, S(t), the IFT and the Crooks histograms, as PNG and SVG,
    // shown in report.md.
    let figures = [
        ("paper-fig1", "mean_omega"),
        ("paper-fig1", "omega_t"),
        ("paper-fig1", "free_energy"),
        ("paper-fig1", "entropy"),
        ("stiffness-ramp-crooks", "crooks"),
        // Figs 2 and 4 (t0 = 1), Fig 5 (t0 = 0 and 5), and the studies.
        ("paper-fig2", "mean_omega"),
        ("paper-fig2", "omega_t"),
        ("paper-fig5-t0", "response"),
        ("paper-fig5-t5", "response"),
        ("strain-free-energy", "strain_free_energy"),
        ("work-precision/damped-oscillator", "work_precision"),
        ("work-precision/paper-fig1", "work_precision"),
    ];
    assert!(
        md.contains("## Studies") && md.contains("`noneq work-precision paper-fig1"),
        "the studies are reported with their commands"
    );
    for (scene, fig) in figures {
        let png = std::fs::read(dir.join(scene).join(format!("{fig}.png"))).expect("png");
        assert_eq!(
            &png[..8],
            b"\x89PNG\r\n\x1a\n",
            "{scene}/{fig}.png is a PNG"
        );
        let svg = std::fs::read_to_string(dir.join(scene).join(format!("{fig}.svg"))).expect("svg");
        assert!(svg.contains("<svg"), "{scene}/{fig}.svg");
        assert!(
            md.contains(&format!("({scene}/{fig}.png)")),
            "report shows {scene}/{fig}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `noneq reproduce --scale paper --project-only` prints the projected wall time of every
/// scene at the paper's sample counts (800,000 for Figs 1, 3, 5; 24,000 for Figs 2, 4) from a
/// pilot run (its sample count printed), and each setting it changes besides the samples and
/// the chains, and writes nothing. Negative control: an unknown scale is refused naming the
/// values it accepts.
#[test]
fn reproduce_projects_the_papers_scale() {
    let dir = temp("project");
    let out = noneq()
        .args(["reproduce", "--scale", "paper", "--project-only", "--out"])
        .arg(&dir)
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}");
    // The scenes after paper-fig1 take its starts (`scenes::PAPER_CHAIN` has one seed).
    for (scene, samples, starts) in [
        ("paper-fig1", "800000", ""),
        ("paper-fig2", "24000", " starts kept from paper-fig1"),
        ("paper-fig5-t0", "800000", " starts kept from paper-fig1"),
        ("paper-fig5-t5", "800000", " starts kept from paper-fig1"),
    ] {
        let line = text.lines().find(|l| l.trim_start().starts_with(scene));
        let line = line.unwrap_or_else(|| panic!("{scene} missing:\n{text}"));
        assert!(line.contains(samples), "{line}");
        let (time, pilot) = line.split_once("(pilot ").expect("the pilot is named");
        let time = time.trim_end();
        assert!(time.ends_with(" h") || time.ends_with(" min"), "{line}");
        let (pilot, rest) = pilot.split_once(')').expect("closed");
        assert!(pilot.parse::<u64>().is_ok(), "{line}");
        assert_eq!(rest, starts, "{line}");
    }
    assert!(text.contains("total"), "{text}");
    // Each change besides the samples and the chains, per scene (`scenes::paper_scale_of`).
    for change in [
        "paper-fig1: integrator.dt 0.003 -> 0.01",
        "paper-fig2: integrator.dt 0.003 -> 0.01",
        "paper-fig2: integrator.information_stride 3 -> 1",
        "paper-fig2: output.interval 0.03 -> 0.06",
        "paper-fig5-t0: integrator.dt 0.003 -> 0.01",
        "paper-fig5-t5: integrator.dt 0.003 -> 0.01",
    ] {
        assert!(
            text.contains(&format!("--scale paper: {change}\n")),
            "{change}:\n{text}"
        );
    }
    assert!(!dir.exists(), "a projection writes nothing");
    let bad = noneq()
        .args(["reproduce", "--scale", "huge", "--project-only"])
        .output()
        .expect("runs");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("paper"));
}

/// `noneq run SCENE --scale paper` runs the scene as `noneq reproduce --scale paper` does:
/// the shard file's scene has the paper's count, the starts from `scenes::PAPER_CHAIN`
/// (shard 0 of 2000: 400 of its samples, two chains) and the step `scenes::paper_scale_of`;
/// `--dt` overrides that step after the scale (the paper's own 0.003), and a negative one
/// is refused naming `integrator.dt`; what the scale changed in the scene is printed.
/// Negative control: a scene that is not one of the paper's is refused, named, with the
/// scenes that are.
#[test]
fn run_at_the_papers_scale() {
    // Shard 0 of 2000 of paper-fig1 at the paper's scale with `extra` arguments: the run's
    // output and, where it succeeded, the shard file's scene.
    let shard = |tag: &str, extra: &[&str]| {
        let dir = temp(tag);
        let out = noneq()
            .args(["run", "paper-fig1", "--scale", "paper", "--shard", "0/2000"])
            .args(extra)
            .args(["--quiet", "--out"])
            .arg(&dir)
            .output()
            .expect("runs");
        let scene = std::fs::read_to_string(dir.join("shard-0-of-2000.json"))
            .ok()
            .map(|text| {
                let shard: serde_json::Value = serde_json::from_str(&text).expect("json");
                shard["scene"].clone()
            });
        std::fs::remove_dir_all(&dir).ok();
        (out, scene)
    };
    let (out, scene) = shard("paper-scale-run", &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let scene = scene.expect("shard file");
    assert_eq!(scene["samples"], 800_000);
    let chain = &scene["start"]["preparation"]["metropolis"]["chain"];
    let paper = noneq::scenes::PAPER_CHAIN;
    assert_eq!(chain["starts"], paper.starts, "{chain}");
    assert_eq!(chain["thinning"], paper.thinning, "{chain}");
    assert_eq!(scene["integrator"]["dt"], noneq::scenes::PAPER_SCALE_DT);
    assert!(stderr.contains("800000 samples"), "{stderr}");
    // What the paper scale changed in the scene file is said, field by field.
    assert!(
        stderr.contains("--scale paper: integrator.dt 0.003 -> 0.01"),
        "{stderr}"
    );
    assert!(!stderr.contains("output.interval"), "{stderr}");
    let (own, scene) = shard("paper-scale-run-at-the-papers-step", &["--dt", "0.003"]);
    assert!(
        own.status.success(),
        "{}",
        String::from_utf8_lossy(&own.stderr)
    );
    let scene = scene.expect("shard file");
    assert_eq!(scene["integrator"]["dt"], noneq::granular::paper::DT);
    assert_eq!(scene["samples"], 800_000);
    let (negative, _) = shard("paper-scale-negative-step", &["--dt", "-0.003"]);
    assert!(!negative.status.success());
    let msg = String::from_utf8_lossy(&negative.stderr);
    assert!(msg.contains("integrator.dt"), "{msg}");
    let bad = noneq()
        .args(["run", "damped-oscillator", "--scale", "paper", "--out"])
        .arg(temp("paper-scale-refused"))
        .output()
        .expect("runs");
    assert!(!bad.status.success());
    let msg = String::from_utf8_lossy(&bad.stderr);
    assert!(
        msg.contains("--scale paper")
            && msg.contains("damped-oscillator")
            && msg.contains("paper-fig2"),
        "{msg}"
    );
}
