//! Claim: an ensemble run is a deterministic function of (scene, seed, samples) alone:
//! (a) bitwise the same in rayon pools of 1 and 2 threads; (b) three shards, serialized to
//! JSON text and read back, merge to the single run bitwise; also with starts from shared
//! Metropolis chains that cross chunk and shard boundaries. Both compare the serialized
//! results.json text, so every mean, standard error and kept series must agree to the bit.
//! Negative controls: a different seed gives different results (the comparison can see a
//! difference); shards of different scenes, a missing shard and a duplicated shard are
//! refused with a message naming the cause.

use noneq::engine::dispatch::Observers;
use noneq::engine::reducer::{ShardError, ShardSpec};
use noneq::ensemble::granular::SharedChain;
use noneq::scene::{PreparationSpec, Scene};
use noneq::shards::{merge_shards, run_scene, run_shard, ShardResult};
use rstest::rstest;

/// Number of shards of the shard tests: with 200 oscillator samples (25 chunks) the shards
/// own 8, 8 and 9 chunks, so their covers mix tree levels and none is aligned to the root.
const SHARDS: u64 = 3;

/// The small scenes: the damped oscillator (200 samples, 25 chunks, per-sample series
/// dropped) and the paper's granular scene (8 samples, 0.3 time units, series kept; its
/// Metropolis start is the bulk of the cost).
fn small(name: &str) -> Scene {
    let mut s =
        noneq::scenes::load(name.trim_end_matches("-shared-chain")).expect("built-in scene");
    match name {
        "damped-oscillator" => s.samples = 200,
        "paper-fig1" => {
            s.samples = 8;
            s.duration = 0.3;
        }
        // 24 samples (3 chunks, one per shard) from chains of 6 starts (the statistical
        // units): chains cross chunk and shard boundaries, and every shard after the first
        // begins inside a chain.
        "paper-fig1-shared-chain" => {
            let mut s = small("paper-fig1");
            s.samples = 24;
            if let PreparationSpec::Metropolis(m) = &mut s.start.preparation {
                m.chain = Some(SharedChain {
                    starts: 6,
                    thinning: 20,
                    seed: None,
                });
            }
            return s;
        }
        other => panic!("no small version of {other}"),
    }
    s
}

fn json<T: serde::Serialize>(r: &T) -> String {
    serde_json::to_string(r).expect("serializes")
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

fn shards(scene: &Scene) -> Vec<ShardResult> {
    (0..SHARDS)
        .map(|i| {
            let s = run_shard(
                scene,
                ShardSpec::new(i, SHARDS).expect("valid"),
                &Observers::NONE,
            )
            .expect("shard runs");
            // Through JSON text and back, as between `noneq run --shard` and `noneq merge`.
            serde_json::from_str(&json(&s)).expect("shard reads back")
        })
        .collect()
}

/// (a) A run's serialized results.json text is bitwise the same in rayon pools of 1 and 2 threads,
/// for the damped oscillator (200 samples), the paper's granular scene and its starts from shared
/// Metropolis chains.
#[rstest]
#[case::damped_oscillator("damped-oscillator")]
#[case::paper_fig1("paper-fig1")]
#[case::paper_fig1_shared_chain("paper-fig1-shared-chain")]
fn bitwise_identical_for_one_and_two_threads(#[case] name: &str) {
    let scene = small(name);
    let one = in_pool(1, || {
        json(&run_scene(&scene, &Observers::NONE).expect("runs"))
    });
    let two = in_pool(2, || {
        json(&run_scene(&scene, &Observers::NONE).expect("runs"))
    });
    assert!(one == two, "{name}: results differ between 1 and 2 threads");
}

/// (b) Three shards of a run, serialized to JSON text and read back, merge to the single run's
/// results.json text bitwise, also with starts from shared Metropolis chains that cross chunk and
/// shard boundaries.
#[rstest]
#[case::damped_oscillator("damped-oscillator")]
#[case::paper_fig1("paper-fig1")]
#[case::paper_fig1_shared_chain("paper-fig1-shared-chain")]
fn three_shards_merge_to_the_single_run_bitwise(#[case] name: &str) {
    let scene = small(name);
    let single = json(&run_scene(&scene, &Observers::NONE).expect("runs"));
    let merged = json(&merge_shards(&shards(&scene)).expect("merges"));
    assert!(
        single == merged,
        "{name}: merged shards differ from the single run"
    );
}

/// Negative control of the bitwise comparisons: the damped oscillator with another seed gives
/// different energy means (the comparison can see a difference).
#[test]
fn a_different_seed_gives_different_results() {
    let scene = small("damped-oscillator");
    let mut other = scene.clone();
    other.seed += 1;
    let a = run_scene(&scene, &Observers::NONE).expect("runs");
    let b = run_scene(&other, &Observers::NONE).expect("runs");
    assert_ne!(
        a.observables["energy"].mean, b.observables["energy"].mean,
        "seeds {} and {} gave the same energy means",
        scene.seed, other.seed
    );
}

fn refusal(parts: &[ShardResult]) -> String {
    match merge_shards(parts) {
        Err(e @ ShardError::Mismatch(_)) => e.to_string(),
        Err(e) => panic!("wrong kind of error: {e}"),
        Ok(_) => panic!("merge accepted an invalid set of shards"),
    }
}

/// Merging shards of different scenes (one shard of a scene with another name) is refused with a
/// mismatch error whose message names the field `scene.name`.
#[test]
fn merging_shards_of_different_scenes_is_refused() {
    let mut parts = shards(&small("damped-oscillator"));
    let mut other = small("damped-oscillator");
    other.name = "other-oscillator".to_string();
    parts[1] = run_shard(
        &other,
        ShardSpec::new(1, SHARDS).expect("valid"),
        &Observers::NONE,
    )
    .expect("shard runs");
    let msg = refusal(&parts);
    assert!(
        msg.contains("scene.name"),
        "message does not name the field: {msg}"
    );
}

/// Merging with a missing shard is refused naming it ("missing 1 shard(s): 2/3") and merging with a
/// duplicated shard is refused naming the duplicate ("shard 1/3 given twice").
#[test]
fn merging_with_a_missing_or_duplicated_shard_is_refused() {
    let parts = shards(&small("damped-oscillator"));
    let msg = refusal(&parts[..2]);
    assert!(msg.contains("missing 1 shard(s): 2/3"), "{msg}");
    let dup = vec![parts[0].clone(), parts[1].clone(), parts[1].clone()];
    let msg = refusal(&dup);
    assert!(msg.contains("shard 1/3 given twice"), "{msg}");
}

/// A shard argument that is not i/n with n >= 1 and i < n is refused with a message naming the
/// rule: "must be < n" for 3/3, "must be >= 1" for 0/0, "expected i/n" for 2.
#[rstest]
#[case::index_not_below_count("3/3", "must be < n")]
#[case::zero_count("0/0", "must be >= 1")]
#[case::not_a_fraction("2", "expected i/n")]
fn bad_shard_arguments_are_refused(#[case] arg: &str, #[case] says: &str) {
    let e = arg.parse::<ShardSpec>().expect_err("refused");
    assert!(e.to_string().contains(says), "`{arg}`: {e}");
}

/// End to end through the binary: `noneq run --shard i/3` three times, `noneq merge` of the
/// directory, and `noneq run` without shards write byte-identical results.json files.
#[test]
fn cli_shards_and_merge_write_the_single_run_file() {
    let dir = std::env::temp_dir().join(format!("noneq-shards-{}", std::process::id()));
    let noneq = |args: &[&str], out: &std::path::Path| {
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_noneq"))
            .args(["run", "damped-oscillator", "--samples", "100", "--quiet"])
            .args(args)
            .arg("--out")
            .arg(out)
            .status()
            .expect("runs");
        assert!(status.success(), "noneq {args:?} failed");
    };
    for i in 0..SHARDS {
        noneq(&["--shard", &format!("{i}/{SHARDS}")], &dir.join("shards"));
    }
    noneq(&[], &dir.join("single"));
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_noneq"))
        .arg("merge")
        .arg(dir.join("shards"))
        .arg("--out")
        .arg(dir.join("merged"))
        .status()
        .expect("runs");
    assert!(status.success(), "noneq merge failed");
    let read = |d: &str| std::fs::read(dir.join(d).join("results.json")).expect("written");
    assert!(
        read("single") == read("merged"),
        "merged results.json differs"
    );
    std::fs::remove_dir_all(&dir).ok();
}
