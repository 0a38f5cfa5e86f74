//! Claim: VERIFICATION.md cannot drift from the tests. It fails when
//!
//! 1. the document names a test file (`tests/NAME.rs`) or a test (`NAME::function`, in
//!    backticks) that does not exist;
//! 2. a test file (a gate test target under tests/) is not named in the document's text;
//! 3. the document counts a file's rstest cases ("(N rstest cases)" after `tests/NAME.rs`)
//!    and the file has another number;
//! 4. a generated block is out of date: the gate-test index (every test function of every
//!    test file, from the sources) or the scene-verdict table (the verdict records the scene
//!    gates write, regenerated here from the same fixed-seed runs);
//! 5. the document names a scene claim id (`ift.exact`, `crooks.exact`, any `x.paper` or
//!    `x.exact`, any backticked `family.kind` of a family the gates use) that no gate emits,
//!    or a gate emits an id the document does not name.
//!
//! Generated blocks sit between `<!-- generated: NAME -->` and `<!-- end: NAME -->`.
//! Regenerate them with `NONEQ_REGENERATE=1 cargo test --test verification_drift` (then
//! review `git diff VERIFICATION.md`). Negative control: each check is run on a planted
//! drift of the real document (a renamed test, a missing file, a wrong case count, a stale
//! table row, an unknown claim id) and must fail there.

use noneq::engine::dispatch::Observers;
use noneq::results::RunResult;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The scenes whose verdicts tests/scene_verdicts.rs gates, at their built-in scale.
const VERDICT_SCENES: &[&str] = &[
    "damped-oscillator",
    "stiffness-ramp",
    "damped-oscillator-nonequilibrium",
    "cubic-friction",
    "paper-fig1",
    "paper-velocity-rescaling",
    "stiffness-ramp-crooks",
];

const DOC: &str = "VERIFICATION.md";

/// A test function of a test file.
#[derive(Debug, Clone, PartialEq)]
struct TestFn {
    name: String,
    cases: usize,
    ignored: bool,
    doc: String,
}

/// Every `#[test]` / `#[rstest]` (also `#[rstest::rstest]`) function of a test file's source, in order.
fn test_functions(source: &str) -> Vec<TestFn> {
    let mut out = Vec::new();
    let (mut pending, mut cases, mut ignored) = (false, 0, false);
    let mut doc: Vec<String> = Vec::new();
    for line in source.lines().map(str::trim) {
        if let Some(d) = line.strip_prefix("///") {
            if !pending {
                doc.push(d.trim().to_string());
            }
        } else if matches!(line, "#[test]" | "#[rstest]" | "#[rstest::rstest]") {
            pending = true;
        } else if pending && line.starts_with("#[case") {
            cases += 1;
        } else if pending && line.starts_with("#[ignore") {
            ignored = true;
        } else if let Some(rest) = line.strip_prefix("fn ").filter(|_| pending) {
            let name = rest
                .split(['(', '<'])
                .next()
                .unwrap_or_default()
                .to_string();
            let first = doc.join(" ");
            let sentence = first.split(". ").next().unwrap_or_default().to_string();
            out.push(TestFn {
                name,
                cases,
                ignored,
                doc: sentence,
            });
            (pending, cases, ignored) = (false, 0, false);
            doc.clear();
        } else if !pending && !line.starts_with("#[") {
            doc.clear();
        }
    }
    out
}

/// tests/NAME.rs -> its test functions, for every test target.
fn test_files(root: &Path) -> BTreeMap<String, Vec<TestFn>> {
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(root.join("tests")).expect("tests/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "rs") {
            let stem = path
                .file_stem()
                .expect("stem")
                .to_string_lossy()
                .to_string();
            let source = std::fs::read_to_string(&path).expect("readable");
            out.insert(stem, test_functions(&source));
        }
    }
    out
}

/// The generated gate-test index.
fn index_block(files: &BTreeMap<String, Vec<TestFn>>) -> String {
    let mut t = String::from("| claim id (`file::test`) | rstest cases | what it claims (its doc comment) |\n|---|---|---|\n");
    for (file, fns) in files {
        for f in fns {
            let cases = if f.cases > 0 {
                f.cases.to_string()
            } else {
                String::new()
            };
            let ignored = if f.ignored { " (ignored: long)" } else { "" };
            t.push_str(&format!(
                "| `{file}::{}`{ignored} | {cases} | {} |\n",
                f.name,
                f.doc.replace('|', "\\|")
            ));
        }
    }
    t
}

/// The scene runs whose verdicts the table records.
fn verdict_runs() -> Vec<RunResult> {
    VERDICT_SCENES
        .iter()
        .map(|name| {
            let scene = noneq::scenes::load(name).expect("built-in");
            noneq::shards::run_scene(&scene, &Observers::NONE).expect("runs")
        })
        .collect()
}

/// The byte range between the markers of block `name`.
fn block_range(doc: &str, name: &str) -> Option<std::ops::Range<usize>> {
    let start = format!("<!-- generated: {name} -->\n");
    let end = format!("<!-- end: {name} -->");
    let a = doc.find(&start)? + start.len();
    let b = doc[a..].find(&end)? + a;
    Some(a..b)
}

/// The text between the markers of block `name`.
fn block<'a>(doc: &'a str, name: &str) -> Option<&'a str> {
    block_range(doc, name).map(|r| &doc[r])
}

fn replace_block(doc: &str, name: &str, text: &str) -> String {
    let r = block_range(doc, name).unwrap_or_else(|| panic!("{DOC} lacks the block {name}"));
    format!("{}{text}{}", &doc[..r.start], &doc[r.end..])
}

/// The document without its generated blocks (the hand-written text).
fn prose(doc: &str) -> String {
    ["gate-tests", "scene-verdicts"]
        .iter()
        .fold(doc.to_string(), |d, name| match block_range(&d, name) {
            Some(_) => replace_block(&d, name, ""),
            None => d,
        })
}

/// Words of `text` made of `[A-Za-z0-9_./:-]`.
fn tokens(text: &str) -> impl Iterator<Item = &str> {
    text.split(|c: char| !(c.is_ascii_alphanumeric() || "_./:-".contains(c)))
        .filter(|w| !w.is_empty())
}

/// Every problem with `doc` against the test sources and the regenerated blocks.
fn drift(
    doc: &str,
    files: &BTreeMap<String, Vec<TestFn>>,
    index: &str,
    verdicts: &str,
    emitted: &BTreeSet<String>,
) -> Vec<String> {
    let mut problems = Vec::new();
    let text = prose(doc);
    // 1. Named files and tests exist.
    for w in tokens(&text) {
        let w = w.trim_end_matches(['.', ':']);
        if let Some(stem) = w.strip_prefix("tests/").and_then(|f| f.strip_suffix(".rs")) {
            if !files.contains_key(stem) && stem != "common/mod" {
                problems.push(format!("names {w}, which does not exist"));
            }
        }
    }
    for quoted in text.split('`').skip(1).step_by(2) {
        if let Some((file, f)) = quoted.split_once("::") {
            if let Some(fns) = files.get(file) {
                if !fns.iter().any(|x| x.name == f) {
                    problems.push(format!(
                        "names `{quoted}`, which is not a test of tests/{file}.rs"
                    ));
                }
            }
        }
    }
    // 2. Every test file is named.
    for file in files.keys() {
        if !text.contains(&format!("tests/{file}.rs")) {
            problems.push(format!("tests/{file}.rs is not named in the text"));
        }
    }
    // 3. Case counts: "tests/NAME.rs (N rstest cases" counts the file, "tests/NAME.rs
    // (`function`, N rstest cases" that function.
    for (file, fns) in files {
        let needle = format!("tests/{file}.rs (");
        for (k, _) in text.match_indices(&needle) {
            let mut after = &text[k + needle.len()..];
            let mut expected: usize = fns.iter().map(|f| f.cases).sum();
            let mut what = format!("tests/{file}.rs");
            if let Some((f, rest)) = after
                .strip_prefix('`')
                .and_then(|a| a.split_once('`'))
                .and_then(|(f, rest)| rest.strip_prefix(", ").map(|r| (f, r)))
            {
                expected = fns.iter().find(|x| x.name == f).map_or(0, |x| x.cases);
                what = format!("`{file}::{f}`");
                after = rest;
            }
            let n: String = after.chars().take_while(char::is_ascii_digit).collect();
            if after[n.len()..].starts_with(" rstest cases") && n.parse() != Ok(expected) {
                problems.push(format!(
                    "says {what} has {n} rstest cases; it has {expected}"
                ));
            }
        }
    }
    // 4. Generated blocks.
    for (name, fresh) in [("gate-tests", index), ("scene-verdicts", verdicts)] {
        match block(doc, name) {
            None => problems.push(format!("lacks the generated block {name}")),
            Some(b) if b != fresh => problems.push(format!(
                "generated block {name} is out of date (NONEQ_REGENERATE=1 cargo test --test verification_drift)"
            )),
            Some(_) => {}
        }
    }
    // 5. Scene claim ids.
    let named: BTreeSet<String> = tokens(&text)
        .map(|w| w.trim_end_matches(['.', ':']))
        .filter(|w| {
            let mut parts = w.split('.');
            matches!((parts.next(), parts.next(), parts.next()),
                (Some(a), Some("paper" | "exact"), None) if !a.is_empty() && a.chars().all(|c| c.is_ascii_lowercase()))
        })
        .map(str::to_string)
        .collect();
    // A backticked `family.kind` of a claim family the gates use (`ift.approx`) is a claim id too.
    let families: BTreeSet<&str> = emitted
        .iter()
        .filter_map(|id| id.split('.').next())
        .collect();
    let named: BTreeSet<String> = text
        .split('`')
        .skip(1)
        .step_by(2)
        .filter(|q| {
            q.split_once('.').is_some_and(|(a, b)| {
                families.contains(a) && !b.is_empty() && b.chars().all(|c| c.is_ascii_lowercase())
            })
        })
        .map(str::to_string)
        .chain(named)
        .collect();
    for id in named.difference(emitted) {
        problems.push(format!(
            "names the claim id {id}, which no scene gate emits"
        ));
    }
    for id in emitted.difference(&named) {
        problems.push(format!(
            "does not name the claim id {id}, which the scene gates emit"
        ));
    }
    problems
}

/// `doc` with the first stated rstest case count raised by one.
fn miscount(doc: &str) -> String {
    let k = doc
        .match_indices(" rstest cases")
        .map(|(k, _)| k)
        .find(|&k| doc[..k].ends_with(|c: char| c.is_ascii_digit()))
        .expect("a stated case count");
    let start = doc[..k]
        .rfind(|c: char| !c.is_ascii_digit())
        .map_or(0, |i| i + 1);
    let n: usize = doc[start..k]
        .parse()
        .expect("a number before \" rstest cases\"");
    format!("{}{}{}", &doc[..start], n + 1, &doc[k..])
}

/// VERIFICATION.md does not drift from the tests: the files and tests it names exist, it names
/// every test file and counts its rstest cases right, its generated gate-test index and
/// scene-verdict table are current, and it names exactly the scene claim ids the gates emit.
/// Negative control: each check fails on a planted drift of the real document.
#[test]
fn verification_md_matches_the_tests_and_the_gates() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = root.join(DOC);
    let mut doc = std::fs::read_to_string(&path).expect("VERIFICATION.md");
    let files = test_files(root);
    let index = index_block(&files);
    let runs = verdict_runs();
    let verdicts = noneq::report::verification_table(&runs);
    let emitted: BTreeSet<String> = runs
        .iter()
        .flat_map(|r| {
            r.identities
                .iter()
                .flat_map(|row| &row.verdicts)
                .chain(r.crooks.iter().flat_map(|c| &c.verdicts))
        })
        .map(|v| v.id.clone())
        .collect();
    if std::env::var_os("NONEQ_REGENERATE").is_some() {
        doc = replace_block(&doc, "gate-tests", &index);
        doc = replace_block(&doc, "scene-verdicts", &verdicts);
        std::fs::write(&path, &doc).expect("writable");
        eprintln!("regenerated the blocks of {}", path.display());
    }
    let problems = drift(&doc, &files, &index, &verdicts, &emitted);
    assert!(
        problems.is_empty(),
        "{DOC} drifted:\n{}",
        problems.join("\n")
    );

    // Negative controls: planted drifts of the real document.
    let any_test = files
        .iter()
        .find_map(|(f, fns)| fns.first().map(|t| format!("{f}::{}", t.name)));
    let any_test = any_test.expect("some test");
    let planted = [
        (
            format!("{doc}\nSee `{any_test}_renamed`.\n"),
            "not a test of",
        ),
        (
            format!("{doc}\nSee tests/no_such_file.rs.\n"),
            "does not exist",
        ),
        (
            doc.replace("tests/golden.rs", "tests/gold.rs"),
            "tests/golden.rs is not named",
        ),
        (miscount(&doc), "rstest cases; it has"),
        (
            replace_block(
                &doc,
                "scene-verdicts",
                &format!("{verdicts}| stale | row |\n"),
            ),
            "out of date",
        ),
        (
            format!("{doc}\nThe gate `drift.exact`.\n"),
            "names the claim id drift.exact",
        ),
        (
            format!("{doc}\nThe gate `ift.approx`.\n"),
            "names the claim id ift.approx",
        ),
        (
            doc.replace("crooks.exact", "crooks.exakt"),
            "does not name the claim id crooks.exact",
        ),
    ];
    for (bad, says) in planted {
        let p = drift(&bad, &files, &index, &verdicts, &emitted);
        assert!(
            p.iter().any(|x| x.contains(says)),
            "planted drift ({says}) not caught: {p:?}"
        );
    }
}
