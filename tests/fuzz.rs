//! Claim: no malformed scene or shard file makes noneq panic, abort or write garbage. A
//! seeded generator mutates the built-in scenes (a value replaced by an extreme number, a
//! wrong type or null; a key deleted or invented; an array element repeated; the text
//! truncated, given a byte-order mark or a NaN) and a valid pair of shard files (values
//! changed, entries removed, with and without a re-computed checksum). Every scene is
//! either refused with a named field or accepted; accepted scenes that are cheap are run
//! and must finish or stop with a run error, never a panic, and a finished run has finite
//! means; every shard set is merged or refused without a panic. A sample of the refused
//! scenes goes through the binary: non-zero exit, the field named, no output folder.
//! Negative control: the unmutated scenes and shards are accepted (counted below).
//!
//! Cases that found bugs are kept as named cases in tests/scene_validation.rs and
//! tests/robustness.rs.

mod common;

use noneq::engine::dispatch::Observers;
use noneq::scene::Scene;
use noneq::shards::{merge_shards, run_scene, ShardResult};
use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde_json::{json, Value};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Mutated scenes generated (a few milliseconds each to parse and validate).
const SCENE_CASES: usize = 600;
/// Mutated shard sets generated.
const SHARD_CASES: usize = 200;
/// Refused scenes also run through the binary.
const BINARY_CASES: usize = 25;
/// Largest particle-steps x samples of an accepted scene that is also run.
const RUN_BUDGET: f64 = 2e6;

fn replacement(rng: &mut Pcg64) -> Value {
    let choices = [
        json!(-1),
        json!(0),
        json!(0.0),
        json!(1e300),
        json!(-1e300),
        json!(1e-300),
        json!(10_000_000_000_000_000_000u64),
        json!(18_446_744_073_709_551_615u64),
        json!(1e7),
        json!(1e-9),
        json!("text"),
        json!(null),
        json!([]),
        json!({}),
        json!(true),
        json!([1, 2, 3]),
        json!("leapfrog"),
    ];
    choices.choose(rng).expect("non-empty").clone()
}

/// A random node of `v` (its path from the root, as keys and indices).
fn random_path(v: &Value, rng: &mut Pcg64) -> Vec<Value> {
    let mut path = Vec::new();
    let mut at = v;
    loop {
        let next = match at {
            Value::Object(m) if !m.is_empty() && rng.random_bool(0.85) => {
                let k = m.keys().nth(rng.random_range(0..m.len())).expect("key");
                path.push(json!(k));
                &m[k]
            }
            Value::Array(a) if !a.is_empty() && rng.random_bool(0.85) => {
                let i = rng.random_range(0..a.len());
                path.push(json!(i));
                &a[i]
            }
            _ => return path,
        };
        at = next;
    }
}

fn at_path<'a>(v: &'a mut Value, path: &[Value]) -> &'a mut Value {
    path.iter().fold(v, |v, k| match k {
        Value::String(k) => &mut v[k.as_str()],
        Value::Number(i) => &mut v[i.as_u64().expect("index") as usize],
        _ => unreachable!("paths hold keys and indices"),
    })
}

/// One structural mutation of `v`: delete a node, invent a key, repeat an array element or
/// replace a node by [`replacement`]; `numeric` keeps the types (numbers are replaced by
/// numbers, arrays lose or repeat elements), which gets past the file parser of a shard.
fn mutate(v: &mut Value, rng: &mut Pcg64, numeric: bool) {
    let path = random_path(v, rng);
    if numeric {
        match at_path(v, &path) {
            Value::Number(_) => {
                let n = *[-1.0, 0.0, 0.5, 1e300, -1e300, 1e-300, 3.0e18, 12345.0]
                    .choose(rng)
                    .expect("non-empty");
                *at_path(v, &path) = json!(n);
            }
            Value::Array(a) if !a.is_empty() => {
                if rng.random_bool(0.5) {
                    a.pop();
                } else {
                    let first = a[0].clone();
                    a.push(first);
                }
            }
            _ => {}
        }
        return;
    }
    let op = rng.random_range(0..5);
    if op == 0 && !path.is_empty() {
        // Delete the node from its parent.
        let (last, parent) = path.split_last().expect("non-empty");
        match (at_path(v, parent), last) {
            (Value::Object(m), Value::String(k)) => {
                m.remove(k);
            }
            (Value::Array(a), Value::Number(i)) => {
                a.remove(i.as_u64().expect("index") as usize);
            }
            _ => {}
        }
        return;
    }
    let node = at_path(v, &path);
    match (op, node) {
        (1, Value::Object(m)) => {
            m.insert("bogus_field".into(), json!(1));
        }
        (2, Value::Array(a)) if !a.is_empty() => {
            let first = a[0].clone();
            a.push(first);
        }
        (_, node) => *node = replacement(rng),
    }
}

/// One text-level mutation (after the structural ones), sometimes.
fn mutate_text(text: String, rng: &mut Pcg64) -> String {
    match rng.random_range(0..12) {
        0 => text[..rng.random_range(0..text.len())].to_string(),
        1 => format!("\u{feff}{text}"),
        2 => text.replacen("0.0", "NaN", 1),
        3 => text.replacen(':', "", 1),
        _ => text,
    }
}

/// The particle-steps x samples of a valid scene.
fn cost(scene: &Scene) -> f64 {
    let plan = scene.plan().expect("valid");
    let n = match &plan.system {
        noneq::plan::SystemPlan::Granular(g) => g.system.n as f64,
        noneq::plan::SystemPlan::Oscillator(_) => 1.0,
    };
    plan.samples as f64 * plan.steps_per_sample() as f64 * n
}

#[derive(Debug, Default)]
struct Counts {
    refused: usize,
    accepted: usize,
    ran: usize,
    run_errors: usize,
}

/// None of 600 seeded mutants of the built-in scenes makes noneq panic: each is refused naming a
/// field and a reason or accepted, an accepted cheap one runs to finite means or stops with a run
/// error, and 25 refused ones make the binary exit with code 1 naming the field and writing no
/// output folder (more than half are refused and some run).
#[test]
fn malformed_scenes_are_refused_naming_the_field_or_run_cleanly() {
    let mut rng = Pcg64::seed_from_u64(0x0F_2022);
    let bases: Vec<Value> = noneq::scenes::BUILTIN
        .iter()
        .map(|(_, t)| serde_json::from_str(t).expect("json"))
        .collect();
    let mut counts = Counts::default();
    let mut refused_texts = Vec::new();
    for case in 0..SCENE_CASES {
        let mut v = bases.choose(&mut rng).expect("scenes").clone();
        for _ in 0..rng.random_range(1..=3) {
            mutate(&mut v, &mut rng, false);
        }
        let text = mutate_text(serde_json::to_string_pretty(&v).expect("json"), &mut rng);
        let parsed = catch_unwind(|| Scene::from_json(&text))
            .unwrap_or_else(|_| panic!("case {case}: parsing panicked on\n{text}"));
        match parsed {
            Err(e) => {
                assert!(
                    !e.field.is_empty() && !e.reason.is_empty(),
                    "case {case}: {e}"
                );
                counts.refused += 1;
                refused_texts.push(text);
            }
            Ok(mut scene) => {
                counts.accepted += 1;
                scene.samples = scene.samples.min(16);
                if scene.validate().is_err() || cost(&scene) > RUN_BUDGET {
                    continue;
                }
                counts.ran += 1;
                let run = catch_unwind(AssertUnwindSafe(|| run_scene(&scene, &Observers::NONE)))
                    .unwrap_or_else(|_| panic!("case {case}: the run panicked on\n{text}"));
                match run {
                    Err(_) => counts.run_errors += 1,
                    Ok(r) => {
                        for (name, o) in &r.observables {
                            assert!(
                                o.mean.iter().all(|m| m.is_finite()),
                                "case {case}: `{name}` has a non-finite mean"
                            );
                        }
                    }
                }
            }
        }
    }
    eprintln!("{counts:?}");
    assert!(counts.refused > SCENE_CASES / 2, "{counts:?}");
    assert!(
        counts.ran > 0,
        "some mutants are cheap valid scenes: {counts:?}"
    );

    // Through the binary: non-zero exit, the field named, nothing written.
    let dir = std::env::temp_dir().join(format!("noneq-fuzz-{}", std::process::id()));
    for (k, text) in refused_texts.iter().take(BINARY_CASES).enumerate() {
        let file = dir.with_extension(format!("{k}.json"));
        std::fs::write(&file, text).expect("write");
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_noneq"))
            .args(["run", file.to_str().expect("utf8"), "--quiet", "--out"])
            .arg(&dir)
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.code() == Some(1) && err.contains("field `"),
            "binary case {k}: exit {:?}, {err}",
            out.status
        );
        assert!(!dir.exists(), "binary case {k} wrote {}", dir.display());
        std::fs::remove_file(&file).ok();
    }
}

/// None of 200 seeded mutants of a valid shard file (values changed, entries removed, the checksum
/// re-computed or not) makes `merge_shards` panic: each is unreadable, refused with a message or,
/// only if re-signed, merged. Control: the untouched pair merges.
#[test]
fn malformed_shard_files_never_panic_the_merge() {
    let mut scene = noneq::scenes::load("damped-oscillator").expect("built in");
    scene.samples = 24;
    scene.duration = 0.2;
    let shards = common::shards_of(&scene, 2);
    assert!(merge_shards(&shards).is_ok(), "control: the untouched pair");
    let base = serde_json::to_value(&shards[0]).expect("json");
    let base_text = serde_json::to_string(&shards[0]).expect("json");
    let mut rng = Pcg64::seed_from_u64(0x5_4A2D);
    let (mut unchanged, mut unreadable, mut refused, mut merged_resigned) = (0, 0, 0, 0);
    for case in 0..SHARD_CASES {
        let mut v = base.clone();
        for _ in 0..rng.random_range(1..=2) {
            let numeric = rng.random_bool(0.8);
            mutate(&mut v, &mut rng, numeric);
        }
        let Ok(mut bad) = serde_json::from_value::<ShardResult>(v) else {
            unreadable += 1;
            continue;
        };
        if serde_json::to_string(&bad).expect("json") == base_text {
            unchanged += 1;
            continue;
        }
        let resigned = rng.random_bool(0.5);
        if resigned {
            bad.checksum = bad.content_checksum();
        }
        let pair = [bad, shards[1].clone()];
        let result = catch_unwind(AssertUnwindSafe(|| merge_shards(&pair))).unwrap_or_else(|_| {
            let nodes: Vec<_> = pair[0].nodes.iter().map(|n| (n.level, n.index)).collect();
            panic!(
                "case {case}: merge panicked on shard {} with nodes {nodes:?}",
                pair[0].shard
            )
        });
        match (result, resigned) {
            (Err(e), _) => {
                assert!(!e.to_string().is_empty());
                refused += 1;
            }
            (Ok(_), true) => merged_resigned += 1,
            (Ok(_), false) => panic!("case {case}: a changed, unsigned shard merged"),
        }
    }
    eprintln!(
        "shards: {unchanged} mutations without effect, {unreadable} unreadable, {refused} refused, {merged_resigned} re-signed value changes merged"
    );
    assert!(refused > 0 && unreadable > 0);
}
