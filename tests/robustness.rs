//! Claim: faults do not lose or corrupt a result (issue 11). An interrupted run keeps its
//! finished chunks and `--resume` completes it bitwise equal to an uninterrupted run; a
//! shard file changed after it was written, or one whose accumulators do not have the run's
//! shape, is refused by `merge` with the shard and the field named (never a panic); a run
//! that fails leaves no output folder behind; non-regular files, a UTF-8 byte-order mark and
//! `--samples -1` get clear messages.
//! Negative controls: the untouched shards merge; the uninterrupted run is the reference
//! the resumed one is compared with; the unchanged scene file runs.

mod common;

use noneq::engine::dispatch::Observers;
use noneq::engine::reducer::ShardSpec;
use noneq::scene::Scene;
use noneq::shards::{merge_shards, run_shard, ShardResult};
use rstest::rstest;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn noneq() -> Command {
    Command::new(env!("CARGO_BIN_EXE_noneq"))
}

/// A fresh, empty temporary folder for `tag`.
fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("noneq-robust-{tag}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

/// results.json without the fields that describe the invocation rather than the result.
fn result_of(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("results.json")).expect("results.json");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v.as_object_mut().expect("object").remove("provenance");
    v
}

/// Lines in the checkpoint file (0 if absent).
fn checkpoint_lines(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("checkpoint.jsonl"))
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

/// A run killed (SIGKILL, as a cluster's time limit or a Ctrl-C would) after some chunks
/// is completed by `--resume`, and the result is bitwise the uninterrupted run's. The
/// scene: the damped oscillator, 0.5 time units, 40,000 samples (5000 chunks, about a
/// second; the checkpoint keeps the 40 tree nodes of 128 chunks), killed once 4 nodes are
/// in the checkpoint.
#[test]
fn a_killed_run_resumes_bitwise_equal() {
    let short = temp("resume-scene");
    std::fs::create_dir_all(&short).expect("dir");
    let scene_file = short.join("short.json");
    let text = include_str!("../scenes/damped-oscillator.json").replacen(
        "\"duration\": 5.0",
        "\"duration\": 0.5",
        1,
    );
    std::fs::write(&scene_file, text).expect("write");
    let seeded = |dir: &Path, seed: &str| {
        let mut c = noneq();
        c.arg("run")
            .arg(&scene_file)
            .args(["--samples", "40000", "--seed", seed, "--quiet", "--out"])
            .arg(dir);
        c
    };
    let with_scene = |dir: &Path| seeded(dir, "5");
    let whole = temp("resume-whole");
    assert!(with_scene(&whole).status().expect("runs").success());
    assert_eq!(
        checkpoint_lines(&whole),
        0,
        "a finished run removes its checkpoint"
    );

    let cut = temp("resume-cut");
    let mut child = with_scene(&cut)
        .stderr(Stdio::null())
        .spawn()
        .expect("spawns");
    let started = std::time::Instant::now();
    while checkpoint_lines(&cut) < 5 {
        assert!(
            child.try_wait().expect("wait").is_none(),
            "the run finished before it could be interrupted: make it longer"
        );
        assert!(started.elapsed().as_secs() < 60, "no checkpoint appeared");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().expect("kill");
    child.wait().expect("reaped");
    assert!(!cut.join("results.json").exists());
    let kept = checkpoint_lines(&cut) - 1;
    assert!((4..40).contains(&kept), "{kept} nodes kept");

    // Without --resume the checkpoint is not thrown away silently.
    let out = with_scene(&cut).output().expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--resume"));
    // A different seed is not this run.
    let out = seeded(&cut, "6").arg("--resume").output().expect("runs");
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("field `scene`"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = with_scene(&cut).arg("--resume").output().expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("resuming with"));
    assert_eq!(checkpoint_lines(&cut), 0);
    assert_eq!(
        result_of(&cut),
        result_of(&whole),
        "resumed != uninterrupted"
    );

    // --resume with nothing to resume says so.
    let out = with_scene(&cut).arg("--resume").output().expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no checkpoint"));
    for d in [short, whole, cut] {
        std::fs::remove_dir_all(d).ok();
    }
}

/// Two shards of a short granular run (16 samples, conjugate companion off).
fn two_shards() -> (Scene, Vec<ShardResult>) {
    let mut scene = noneq::scenes::load("dissipative-spheres").expect("built in");
    scene.samples = 16;
    scene.duration = 0.3;
    let shards = common::shards_of(&scene, 2);
    (scene, shards)
}

/// Serialise, edit the JSON with `change`, and read back (as `noneq merge` would).
fn edited(s: &ShardResult, change: impl Fn(&mut serde_json::Value)) -> ShardResult {
    let mut v = serde_json::to_value(s).expect("json");
    change(&mut v);
    serde_json::from_value(v).expect("still a shard file")
}

fn first_moments(v: &mut serde_json::Value) -> &mut Vec<serde_json::Value> {
    v["nodes"][0]["acc"]["moments"][0]
        .as_array_mut()
        .expect("moments of the first observable")
}

/// How a shard file is spoiled: a value changed (checksum not updated), one output time
/// removed from an accumulator, every node removed (both re-signed: only the shape check can
/// catch them; the last made merge hit an assert before, found by tests/fuzz.rs).
#[derive(Debug, Clone, Copy)]
enum Spoil {
    Value,
    TimeRemoved,
    NodesRemoved,
}

/// A shard file changed after it was written is refused by `merge_shards` naming the shard (0/2)
/// and the cause: a changed value by its checksum, and, even re-signed, an accumulator missing an
/// output time or a shard without nodes by its shape. Control: the untouched shards merge.
#[rstest]
#[case::value_changed(Spoil::Value, "checksum")]
#[case::time_removed_and_resigned(Spoil::TimeRemoved, "output times, expected")]
#[case::nodes_removed_and_resigned(Spoil::NodesRemoved, "field `nodes`")]
fn a_changed_shard_is_refused_by_merge(#[case] spoil: Spoil, #[case] says: &str) {
    let (_, shards) = two_shards();
    assert!(merge_shards(&shards).is_ok(), "control: untouched shards");
    let mut bad = shards.clone();
    let resign = !matches!(spoil, Spoil::Value);
    bad[0] = edited(&shards[0], |v| match spoil {
        Spoil::Value => first_moments(v)[3]["mean"] = serde_json::json!(0.125),
        Spoil::TimeRemoved => {
            first_moments(v).pop();
        }
        Spoil::NodesRemoved => v["nodes"] = serde_json::json!([]),
    });
    if resign {
        bad[0].checksum = bad[0].content_checksum();
    }
    let err = merge_shards(&bad).expect_err("refused").to_string();
    assert!(err.contains(says) && err.contains("shard 0/2"), "{err}");
}

/// A shard count past the limit is refused before the run; a shard
/// claiming a sample count past the limit is refused naming the field, without allocating.
#[test]
fn absurd_shard_counts_are_refused() {
    let mut scene = noneq::scenes::load("damped-oscillator").expect("built in");
    scene.samples = 16;
    let err = run_shard(
        &scene,
        ShardSpec::new(0, 1_000_000_000_000_000_000).expect("spec"),
        &Observers::NONE,
    )
    .expect_err("refused")
    .to_string();
    assert!(err.contains("exceed the limit"), "{err}");
    let (_, shards) = two_shards();
    let mut bad = edited(&shards[0], |v| {
        v["scene"]["samples"] = serde_json::json!(1_000_000_000_000_000_000u64)
    });
    bad.checksum = bad.content_checksum();
    let err = merge_shards(&[bad]).expect_err("refused").to_string();
    assert!(err.contains("samples") && err.contains("limit"), "{err}");
}

/// One sample runs (found by tests/fuzz.rs: the exponential average panicked): the means
/// are the sample's values, every error bar is null with the reason, no identity is judged,
/// and the plan warns.
#[test]
fn one_sample_runs_without_error_bars() {
    let mut scene = noneq::scenes::load("damped-oscillator").expect("built in");
    scene.samples = 1;
    let plan = scene.plan().expect("valid");
    assert!(plan.warnings.iter().any(|w| w.field == "samples"));
    let r = noneq::shards::run_scene(&scene, &Observers::NONE).expect("runs");
    let w = &r.observables["ift_weight"];
    assert!(w.mean.iter().all(|m| m.is_finite()) && w.std_error.iter().all(Option::is_none));
    assert_eq!(w.note.as_deref(), Some("one sample: no error bar"));
    assert!(r.identities.is_empty());
}

/// A failing run leaves no output folder; a pipe, a folder, a BOM and `--samples -1`.
#[test]
fn failures_write_nothing_and_say_what_is_wrong() {
    let dir = temp("nothing");
    let scene_file =
        std::env::temp_dir().join(format!("noneq-unstable-{}.json", std::process::id()));
    let unstable = include_str!("../scenes/paper-fig1.json")
        .replacen("\"dt\": 0.003", "\"dt\": 0.5", 1)
        .replacen("\"interval\": 0.03", "\"interval\": 0.5", 1)
        .replacen("\"duration\": 5.0", "\"duration\": 1000.0", 1);
    std::fs::write(&scene_file, unstable).expect("write");
    let out = noneq()
        .args([
            "run",
            scene_file.to_str().expect("utf8"),
            "--samples",
            "1",
            "--quiet",
            "--out",
        ])
        .arg(&dir)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("diameters"), "{err}");
    assert!(!dir.exists(), "a failed run left {}", dir.display());

    let bom = std::env::temp_dir().join(format!("noneq-bom-{}.json", std::process::id()));
    let text = format!(
        "\u{feff}{}",
        include_str!("../scenes/damped-oscillator.json")
    );
    std::fs::write(&bom, text).expect("write");
    let out = noneq()
        .args([
            "run",
            bom.to_str().expect("utf8"),
            "--samples",
            "8",
            "--quiet",
            "--out",
        ])
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "a BOM is accepted: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = noneq()
        .args(["run", "/dev/null", "--out"])
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a regular file"));
    let out = noneq()
        .args(["run", "damped-oscillator", "--samples", "-1", "--out"])
        .arg(&dir)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("whole number >= 1") && !err.contains("-- -1"),
        "{err}"
    );
    for f in [scene_file, bom] {
        std::fs::remove_file(f).ok();
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Warnings for scenes that run but need care; none for a plain scene (the control).
#[rstest]
#[case::past_random_close_packing("paper-fig1", &[], "system.granular.volume_fraction")]
#[case::zero_sweeps("elastic-spheres", &[("\"sweeps\": 4000", "\"sweeps\": 0")], "start.preparation.metropolis.sweeps")]
#[case::one_sample("damped-oscillator", &[("\"samples\": 1000", "\"samples\": 1")], "samples")]
#[case::information_stride_with_nothing_to_coarsen("paper-fig1", &[("\"dt\": 0.003", "\"dt\": 0.003, \"information_stride\": 3")], "integrator.information_stride")]
#[case::none("damped-oscillator", &[], "")]
fn scenes_that_need_care_warn(
    #[case] name: &str,
    #[case] edits: &[(&str, &str)],
    #[case] field: &str,
) {
    let text =
        serde_json::to_string_pretty(&noneq::scenes::load(name).expect("built in")).expect("json");
    let text = edits.iter().fold(text, |t, (a, b)| {
        assert!(t.contains(a), "fixture lacks {a}");
        t.replacen(a, b, 1)
    });
    let plan = Scene::from_json(&text)
        .expect("valid")
        .plan()
        .expect("valid");
    let fields: Vec<&str> = plan.warnings.iter().map(|w| w.field.as_str()).collect();
    if field.is_empty() {
        assert!(fields.is_empty(), "{fields:?}");
    } else {
        assert!(fields.contains(&field), "{fields:?}");
        let printed = plan
            .warnings
            .iter()
            .map(ToString::to_string)
            .collect::<String>();
        assert!(printed.contains(&format!("field `{field}`")), "{printed}");
    }
}
