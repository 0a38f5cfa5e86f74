//! Claim: the command line works end to end: `noneq scenes` lists the built-in scenes,
//! `noneq run SCENE --out DIR` writes DIR/results.json holding the scene, the seed, the
//! version and the requested series; a bad scene file exits non-zero naming the field.
//! Negative control: a run of a nonexistent scene fails with a message.

use std::process::Command;

fn noneq() -> Command {
    Command::new(env!("CARGO_BIN_EXE_noneq"))
}

#[test]
fn scenes_lists_every_builtin() {
    let out = noneq().arg("scenes").output().expect("runs");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for (name, _) in noneq::scenes::BUILTIN {
        assert!(text.contains(name), "{name} missing from:\n{text}");
    }
}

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
    std::fs::remove_dir_all(&dir).ok();
}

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

#[test]
fn unknown_scene_fails_with_message() {
    let out = noneq()
        .args(["run", "no-such-scene", "--out", "/tmp/never"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("neither a built-in scene"));
}
