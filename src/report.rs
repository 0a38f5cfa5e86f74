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

/// One scene's summary row: samples, steps, wall time and every observable at the last
/// output time.
fn summary_row(r: &RunResult, seconds: f64) -> String {
    let last = r.times.len() - 1;
    let cells: Vec<String> = r
        .observables
        .iter()
        .map(|(name, s)| {
            format!(
                "{name} = {}",
                format_estimate(s.mean[last], s.std_error[last])
            )
        })
        .collect();
    format!(
        "| {} | {} | {} | {seconds:.2} | t = {:.2}: {} |\n",
        r.scene.name,
        r.samples,
        r.steps_per_sample,
        r.times[last],
        cells.join("; ")
    )
}

/// The judged identities of one run, a row per judged time.
fn identity_table(r: &RunResult) -> String {
    let mut t = format!("\n### {}\n\n", r.scene.name);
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

const IDENTITY_HEADER: &str = "\n## Identities, judged\n\n\
Each row is decided by the same gate the tests use (alpha per gate = 0.01 / number of judged \
times). `*.paper` judges the paper's formula as printed, `*.exact` the exact statement: under \
Lees-Edwards <e^{-int Omega}> = Z(beta, gdot t)/Z(beta, 0) and omega(t) = -d/dt Z_t/Z_0 \
(docs/physics.md 3.1-3.2). An exponential average has an error bar only while the Hill tail \
index of its weights exceeds 2; beyond that the gate is inconclusive and the value a lower \
bound on Delta F.\n";

/// report.md for the runs `(result, wall seconds)`.
pub fn render(runs: &[(RunResult, f64)]) -> String {
    let mut md = String::from("# noneq reproduce\n\nProduced by `noneq reproduce`; every number below is in the results.json beside it.\n\n");
    md.push_str("| scene | samples | steps/sample | wall time (s) | observable at the last output time: mean ± standard error |\n|---|---|---|---|---|\n");
    let mut identities = String::new();
    for (r, secs) in runs {
        md.push_str(&summary_row(r, *secs));
        if !r.identities.is_empty() {
            identities.push_str(&identity_table(r));
        }
    }
    if !identities.is_empty() {
        md.push_str(IDENTITY_HEADER);
        md.push_str(&identities);
    }
    md
}

#[cfg(test)]
mod tests {
    use super::format_estimate;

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
