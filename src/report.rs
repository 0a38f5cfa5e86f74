//! The text of report.md: what the runs measured and what the gates decided. Pure
//! rendering; the command line writes the file.

use crate::analysis::{EstimateRecord, VerdictRecord};
use crate::results::RunResult;
use std::fmt::Write as _;

/// `value ± error` with a precision that shows the error, scientific notation for values
/// fixed notation would print as 0; "no error bar" where the estimator refuses one.
pub fn format_estimate(value: f64, std_error: Option<f64>) -> String {
    let sci = value != 0.0 && (value.abs() < 1e-3 || value.abs() >= 1e5);
    let v = if sci {
        format!("{value:.4e}")
    } else {
        format!("{value:.4}")
    };
    match std_error {
        Some(0.0) => format!("{v} ± 0"),
        Some(e) if sci || e < 1e-4 => format!("{v} ± {e:.1e}"),
        Some(e) => format!("{v} ± {e:.4}"),
        None => format!("{v} (no error bar)"),
    }
}

fn est(e: &EstimateRecord) -> String {
    format_estimate(e.value, e.std_error)
}

fn verdicts(v: &[VerdictRecord]) -> String {
    v.iter()
        .map(|r| format!("{}: **{}**", r.id, r.verdict))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A figure drawn beside a run's results: paths relative to report.md.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureLink {
    /// The PNG (shown in the report).
    pub png: String,
    /// The SVG of the same figure.
    pub svg: String,
    /// What it shows.
    pub caption: String,
}

/// One run as the report shows it.
#[derive(Debug, Clone)]
pub struct ReportedRun<'a> {
    /// The results.
    pub result: &'a RunResult,
    /// Wall time of the run (s).
    pub seconds: f64,
    /// Its figures.
    pub figures: Vec<FigureLink>,
}

/// A study `noneq reproduce` runs beside the scenes (the strain free energy, work-precision):
/// the command that reproduces it, its wall time, its figures and its table.
#[derive(Debug, Clone)]
pub struct Study {
    /// Section title.
    pub title: String,
    /// The `noneq` command line that produced it.
    pub command: String,
    /// Wall time (s).
    pub seconds: f64,
    /// Its figures.
    pub figures: Vec<FigureLink>,
    /// A markdown table the command wrote, shown as is.
    pub table: Option<String>,
}

/// One scene's summary row: samples, step, steps, wall time and the tally of its verdicts.
fn summary_row(r: &RunResult, seconds: f64) -> String {
    let all: Vec<&VerdictRecord> = r
        .identities
        .iter()
        .flat_map(|row| &row.verdicts)
        .chain(r.crooks.iter().flat_map(|c| &c.verdicts))
        .collect();
    let count = |v: &str| all.iter().filter(|x| x.verdict == v).count();
    let tally = if all.is_empty() {
        "no identity judged".to_string()
    } else {
        format!(
            "{} pass, {} fail, {} inconclusive",
            count("pass"),
            count("fail"),
            count("inconclusive")
        )
    };
    format!(
        "| [{0}](#{0}) | {1} | {2} | {3} | {seconds:.2} | {tally} |\n",
        r.scene.name, r.samples, r.scene.integrator.dt, r.steps_per_sample
    )
}

/// The output indices nearest at or after each of [`crate::plan::VERDICT_TIMES`] and the
/// last one.
fn chosen_times(times: &[f64]) -> Vec<usize> {
    let mut out: Vec<usize> = crate::plan::VERDICT_TIMES
        .iter()
        .filter_map(|&t| times.iter().position(|&x| x >= t - 1e-9))
        .chain(times.len().checked_sub(1))
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

/// Every observable of a run at a few chosen times.
fn observable_table(r: &RunResult) -> String {
    let names: Vec<&String> = r.observables.keys().collect();
    let mut t = format!(
        "\nObservables at chosen times (mean ± standard error):\n\n| t | {} |\n|---|{}\n",
        names
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(names.len())
    );
    for k in chosen_times(&r.times) {
        let cells: Vec<String> = r
            .observables
            .values()
            .map(|s| format_estimate(s.mean[k], s.std_error[k]))
            .collect();
        let _ = writeln!(t, "| {:.3} | {} |", r.times[k], cells.join(" | "));
    }
    t
}

fn figure_block(figures: &[FigureLink]) -> String {
    figures
        .iter()
        .map(|f| {
            format!(
                "\n![{0}]({1})\n\n*{0}* ([SVG]({2}))\n",
                f.caption, f.png, f.svg
            )
        })
        .collect()
}

/// The judged identities of one run, a row per judged time.
fn identity_table(r: &RunResult) -> String {
    if r.identities.is_empty() {
        return String::new();
    }
    let mut t = String::from("\nIdentities judged:\n\n");
    t.push_str("| t | <Omega> | S = <int Omega> | Delta F = -ln <e^{-int Omega}> | exact Delta F | tail index | omega(t) | verdicts |\n|---|---|---|---|---|---|---|---|\n");
    for row in &r.identities {
        let _ = writeln!(
            t,
            "| {:.3} | {} | {} | {} | {} | {:.2} | {} | {} |",
            row.t,
            est(&row.mean_omega),
            est(&row.entropy),
            est(&row.delta_f),
            row.exact_delta_f.as_ref().map_or("unknown".into(), est),
            row.tail_index,
            est(&row.omega),
            verdicts(&row.verdicts)
        );
    }
    if let Some(c) = &r.crooks {
        let _ = writeln!(
            t,
            "\nConjugate companion run at t = {:.3}: Delta F_BAR = {}, Crooks slope = {}; {}",
            c.t,
            est(&c.bar),
            est(&c.slope),
            verdicts(&c.verdicts)
        );
    }
    t
}

const IDENTITY_HEADER: &str = "\n## The scenes, their figures and their verdicts\n\n\
Each row is decided by the same gate the tests use (alpha per gate = 0.01 / number of judged \
times). `*.paper` judges the paper's formula as printed, `*.exact` the exact statement: under \
Lees-Edwards <e^{-int Omega}> = Z(beta, gdot t)/Z(beta, 0) and omega(t) = -d/dt Z_t/Z_0 \
(docs/physics.md 3.1-3.2). An exponential average has an error bar only while the Hill tail \
index of its weights exceeds 2; beyond that the gate is inconclusive and the value a lower \
bound on Delta F.\n";

/// report.md for `runs`: a summary table, then each scene with its figures, its judged
/// identities and its observables at chosen times; then the `studies`.
pub fn render(runs: &[ReportedRun], studies: &[Study]) -> String {
    let mut md = String::from("# noneq reproduce\n\nProduced by `noneq reproduce`; every number below is in the results.json beside it, every figure is drawn from it (PNG shown, SVG linked).\n\n");
    md.push_str(
        "| scene | samples | dt | steps/sample | wall time (s) | verdicts |\n|---|---|---|---|---|---|\n",
    );
    for run in runs {
        md.push_str(&summary_row(run.result, run.seconds));
    }
    md.push_str(IDENTITY_HEADER);
    for run in runs {
        let r = run.result;
        let _ = write!(md, "\n### {}\n\n{}\n", r.scene.name, r.scene.description);
        md.push_str(&figure_block(&run.figures));
        md.push_str(&identity_table(r));
        md.push_str(&observable_table(r));
    }
    if !studies.is_empty() {
        md.push_str("\n## Studies\n");
    }
    for st in studies {
        let _ = write!(
            md,
            "\n### {}\n\n`{}` ({:.1} s)\n\n",
            st.title, st.command, st.seconds
        );
        md.push_str(&figure_block(&st.figures));
        if let Some(t) = &st.table {
            md.push('\n');
            md.push_str(t);
            md.push('\n');
        }
    }
    md
}

/// One claim of one scene over its judged times: `(t, verdict record)`.
type ClaimHistory<'a> = Vec<(f64, &'a VerdictRecord)>;

/// Every verdict of `r`, grouped by claim id in the order first judged.
fn claims(r: &RunResult) -> Vec<(&str, ClaimHistory<'_>)> {
    let mut out: Vec<(&str, ClaimHistory)> = Vec::new();
    let judged = r
        .identities
        .iter()
        .flat_map(|row| row.verdicts.iter().map(move |v| (row.t, v)))
        .chain(
            r.crooks
                .iter()
                .flat_map(|c| c.verdicts.iter().map(move |v| (c.t, v))),
        );
    for (t, v) in judged {
        match out.iter_mut().find(|(id, _)| *id == v.id) {
            Some((_, h)) => h.push((t, v)),
            None => out.push((&v.id, vec![(t, v)])),
        }
    }
    out
}

/// The generated table of VERIFICATION.md (section "Scene verdicts"): for every scene and
/// claim id, the verdict at each judged time (P pass, F fail, I inconclusive) and the
/// largest |z| among the decided gates, exactly as the gates recorded them.
pub fn verification_table(runs: &[RunResult]) -> String {
    let mut t = String::from(
        "| scene | samples | claim id | verdict at the judged times t: P pass, F fail, I inconclusive | max \\|z\\| decided |\n|---|---|---|---|---|\n",
    );
    for r in runs {
        for (id, history) in claims(r) {
            let seq: Vec<String> = history
                .iter()
                .map(|(t, v)| {
                    let mark = match v.verdict.as_str() {
                        "pass" => "P",
                        "fail" => "F",
                        _ => "I",
                    };
                    format!("{t:.2} {mark}")
                })
                .collect();
            let zmax = history
                .iter()
                .filter(|(_, v)| v.verdict != "inconclusive" && v.z.is_finite())
                .map(|(_, v)| v.z.abs())
                .fold(None, |m: Option<f64>, z| Some(m.map_or(z, |m| m.max(z))));
            let _ = writeln!(
                t,
                "| {} | {} | `{id}` | {} | {} |",
                r.scene.name,
                r.samples,
                seq.join(", "),
                zmax.map_or("—".into(), |z| format!("{z:.2}"))
            );
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A short stiffness-ramp run (its `ift.paper` fails, `ift.exact` passes).
    fn ramp() -> RunResult {
        let mut scene = crate::scenes::load("stiffness-ramp").expect("built-in");
        scene.samples = 200;
        crate::shards::run_scene(&scene, &crate::engine::dispatch::Observers::NONE).expect("runs")
    }

    /// The summary tallies the verdict records; each scene shows its figures, its verdicts
    /// and its observables at the chosen times (t ~ 0.1, 0.2, 0.3, 0.5, 1, 2 and the end).
    #[test]
    fn report_tallies_and_shows_each_scene() {
        let r = ramp();
        let count = |v: &str| {
            r.identities
                .iter()
                .flat_map(|row| &row.verdicts)
                .filter(|x| x.verdict == v)
                .count()
        };
        let figure = FigureLink {
            png: "stiffness-ramp/free_energy.png".into(),
            svg: "stiffness-ramp/free_energy.svg".into(),
            caption: "IFT".into(),
        };
        let study = Study {
            title: "work-precision".into(),
            command: "noneq work-precision damped-oscillator --out DIR".into(),
            seconds: 0.5,
            figures: vec![FigureLink {
                png: "wp/work_precision.png".into(),
                svg: "wp/work_precision.svg".into(),
                caption: "error against run time".into(),
            }],
            table: Some("| a | b |\n|---|---|\n".into()),
        };
        let md = render(
            &[ReportedRun {
                result: &r,
                seconds: 1.0,
                figures: vec![figure],
            }],
            &[study],
        );
        assert!(md.contains("## Studies\n\n### work-precision\n\n`noneq work-precision damped-oscillator --out DIR` (0.5 s)"));
        assert!(
            md.contains("![error against run time](wp/work_precision.png)"),
            "{md}"
        );
        assert!(md.contains("| a | b |"));
        let tally = format!(
            "{} pass, {} fail, {} inconclusive",
            count("pass"),
            count("fail"),
            count("inconclusive")
        );
        assert!(count("fail") > 0 && md.contains(&tally), "{tally}\n{md}");
        assert!(md.contains("![IFT](stiffness-ramp/free_energy.png)"));
        assert!(md.contains("ift.paper: **fail**") && md.contains("ift.exact: **pass**"));
        let observables = md
            .split("Observables at chosen times")
            .nth(1)
            .expect("table");
        let rows: Vec<&str> = observables
            .lines()
            .filter(|l| {
                l.starts_with("| 0.")
                    || l.starts_with("| 1.")
                    || l.starts_with("| 2.")
                    || l.starts_with("| 3.")
            })
            .collect();
        let times: Vec<&str> = rows
            .iter()
            .map(|l| l.split(" | ").next().unwrap_or(""))
            .collect();
        assert_eq!(
            times,
            ["| 0.100", "| 0.200", "| 0.300", "| 0.500", "| 1.000", "| 2.000", "| 3.000"]
        );
    }

    /// The generated VERIFICATION table: one row per claim id with the verdict at every
    /// judged time, as the gates recorded it.
    #[test]
    fn verification_table_records_every_claim() {
        let r = ramp();
        let t = verification_table(std::slice::from_ref(&r));
        let row = t
            .lines()
            .find(|l| l.contains("`ift.paper`"))
            .expect("ift.paper row");
        let marks: Vec<&str> = r
            .identities
            .iter()
            .map(
                |x| match x.verdict("ift.paper").expect("judged").verdict.as_str() {
                    "pass" => "P",
                    "fail" => "F",
                    _ => "I",
                },
            )
            .collect();
        for (row_t, mark) in r.identities.iter().zip(&marks) {
            assert!(row.contains(&format!("{:.2} {mark}", row_t.t)), "{row}");
        }
        assert!(
            marks.contains(&"F"),
            "the ramp's printed IFT fails somewhere"
        );
        assert_eq!(t.lines().count(), 2 + 6, "header + one row per claim id");
    }

    /// Values fixed notation would print as 0 come out in scientific notation; an error the
    /// estimator refuses is said, never printed as a number.
    #[test]
    fn estimates_print_their_significant_digits() {
        assert_eq!(format_estimate(0.0442, Some(0.0119)), "0.0442 ± 0.0119");
        assert_eq!(
            format_estimate(1.9655e-4, Some(7.4e-6)),
            "1.9655e-4 ± 7.4e-6"
        );
        assert_eq!(
            format_estimate(3.5274e-23, None),
            "3.5274e-23 (no error bar)"
        );
        assert_eq!(format_estimate(0.5, Some(0.0)), "0.5000 ± 0");
        assert_eq!(format_estimate(2.5, Some(5e-5)), "2.5000 ± 5.0e-5");
    }
}
