//! The figures of `noneq reproduce`: each judged claim of a run drawn as the measured curve
//! with its error band, the paper's printed claim and the exact statement the harness
//! tests, on one plot, with the times where the estimator refuses an error bar shaded (the
//! gates are Inconclusive there). SVG and PNG through `plotters`; text is set in the
//! bundled DejaVu Sans (assets/fonts), so no system font library is needed.
//!
//! A figure is data first ([`Figure`]: panels of [`Curve`]s) built from a run's results by
//! one function per kind in [`FIGURES`]; [`draw`] renders any figure. A new figure (e.g.
//! the TTCF response of Fig. 5) is one builder `fn(&RunResult) -> Option<Figure>` and one
//! line in [`FIGURES`].

use noneq::analysis;
use noneq::plan::Plan;
use noneq::results::{ObservableSeries, RunResult};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// One point of a curve: `err` is `None` where the estimator gives no error bar.
#[derive(Debug, Clone, Copy)]
pub struct Point {
    /// Abscissa.
    pub x: f64,
    /// Value.
    pub y: f64,
    /// Standard error, if the estimator gives one.
    pub err: Option<f64>,
}

/// What a curve is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Role {
    /// Measured by the run: line with a one-standard-error band; the abscissae without an
    /// error bar are shaded grey.
    Measured,
    /// The exact statement the harness tests (black, with the band of its own error).
    Exact,
    /// The paper's formula as printed (red, dashed; with a band where it is itself an estimate,
    /// e.g. the Green-Kubo integral (28) measured from the same samples).
    Paper,
    /// Further measured data without a band (a second histogram).
    Companion,
}

/// A labelled curve.
#[derive(Debug, Clone)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// How it is drawn.
    pub role: Role,
    /// The points, in increasing x.
    pub points: Vec<Point>,
}

/// One plot.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title above the plot.
    pub title: String,
    /// Axis labels.
    pub x_label: String,
    /// Axis labels.
    pub y_label: String,
    /// The curves.
    pub curves: Vec<Curve>,
    /// Draw only x <= x_max (a zoom on the times where the estimator has error bars).
    pub x_max: Option<f64>,
}

/// A figure: panels side by side, written as STEM.svg and STEM.png.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File stem.
    pub stem: &'static str,
    /// One-line caption for report.md (what is plotted against which claim).
    pub caption: String,
    /// The panels.
    pub panels: Vec<Panel>,
}

/// Every figure kind, in report order. Each returns `None` for a run without its data.
pub const FIGURES: &[fn(&RunResult) -> Option<Figure>] =
    &[mean_omega, entropy, free_energy, omega_t, crooks, response];

/// The paper's figure a scene's curve reproduces, for the caption.
fn paper_figure(scene: &str, stem: &str) -> &'static str {
    match (scene, stem) {
        ("paper-fig1", "mean_omega") => " (paper Fig. 1)",
        ("paper-fig1", "omega_t") => " (paper Fig. 3)",
        ("paper-fig2", "mean_omega") => " (paper Fig. 2)",
        ("paper-fig2", "omega_t") => " (paper Fig. 4)",
        ("paper-fig5-t0" | "paper-fig5-t5", "response") => " (paper Fig. 5)",
        _ => "",
    }
}

/// Every figure of `run`.
pub fn figures(run: &RunResult) -> Vec<Figure> {
    FIGURES.iter().filter_map(|f| f(run)).collect()
}

fn observable<'a>(run: &'a RunResult, names: &[&str]) -> Option<&'a ObservableSeries> {
    names.iter().find_map(|n| run.observables.get(*n))
}

/// The first output time a path-integral figure shows: the switch t = 0 for a prepared
/// start (t0 > 0, whose output times begin at -t0: the path integrals and the identities
/// refer to the switch), else the first output time.
fn since_switch(run: &RunResult) -> f64 {
    run.times[0].max(0.0)
}

/// `s` at the output times t >= `from`.
fn measured(run: &RunResult, s: &ObservableSeries, label: &str, from: f64) -> Curve {
    series_curve(run, s, label, Role::Measured, from)
}

fn series_curve(
    run: &RunResult,
    s: &ObservableSeries,
    label: &str,
    role: Role,
    from: f64,
) -> Curve {
    Curve {
        label: label.into(),
        role,
        points: run
            .times
            .iter()
            .zip(&s.mean)
            .zip(&s.std_error)
            .filter(|((&x, _), _)| x >= from)
            .map(|((&x, &y), &err)| Point { x, y, err })
            .collect(),
    }
}

fn level(run: &RunResult, label: &str, role: Role, y: f64, from: f64) -> Curve {
    let (a, b) = (from, *run.times.last().expect("times"));
    Curve {
        label: label.into(),
        role,
        points: [a, b].map(|x| Point { x, y, err: None }).to_vec(),
    }
}

/// The exact reference at every output time t >= 0 where it is known: Delta F(t) or (with
/// `rate`) -d/dt Z_t/Z_0, from [`analysis::exact`].
fn exact_curve(run: &RunResult, label: &str, rate: bool) -> Option<Curve> {
    let plan = Plan::from_scene(&run.scene).ok()?;
    let points: Vec<Point> = run
        .times
        .iter()
        .filter(|&&t| t >= 0.0)
        .map_while(|&t| {
            let (df, dz) = analysis::exact(&plan.reference, t)?;
            let (y, e) = if rate {
                (-dz.value, dz.std_error)
            } else {
                (df.value, df.std_error)
            };
            Some(Point {
                x: t,
                y,
                err: (e > 0.0).then_some(e),
            })
        })
        .collect();
    (!points.is_empty()).then(|| Curve {
        label: label.into(),
        role: Role::Exact,
        points,
    })
}

fn panel(run: &RunResult, title: &str, y_label: &str, curves: Vec<Curve>) -> Panel {
    Panel {
        title: format!("{}: {title}", run.scene.name),
        x_label: "t (units of sqrt(m/k))".into(),
        y_label: y_label.into(),
        curves,
        x_max: None,
    }
}

/// Output times a zoom must show with error bars before the first time without one.
const ZOOM_MIN_POINTS: usize = 5;

/// The panel and, if the measured curve loses its error bar well before the end (after at
/// least [`ZOOM_MIN_POINTS`] points with one), a zoom on twice the time it keeps it.
fn with_zoom(p: Panel) -> Vec<Panel> {
    let m = p.curves.iter().find(|c| c.role == Role::Measured);
    let last = m.and_then(|c| c.points.last()).map(|q| q.x);
    let first_gap = m.and_then(|c| {
        let k = c.points.iter().skip(1).position(|q| q.err.is_none())? + 1;
        (k >= ZOOM_MIN_POINTS).then(|| c.points[k].x)
    });
    match (first_gap, last) {
        (Some(g), Some(end)) if 2.0 * g < 0.5 * end => {
            let mut zoom = p.clone();
            zoom.title = format!("{} (t <= {:.2})", p.title, 2.0 * g);
            zoom.x_max = Some(2.0 * g);
            vec![p, zoom]
        }
        _ => vec![p],
    }
}

/// A tick label on an axis spanning `span`: 0 for float noise (|v| < 1e-9 span), scientific
/// notation on axes spanning less than 1e-3, else at most six decimals with trailing zeros
/// dropped.
fn tick(v: f64, span: f64) -> String {
    if v.abs() < 1e-9 * span {
        return "0".into();
    }
    if span < 1e-3 {
        return format!("{v:.2e}");
    }
    let s = format!("{v:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Fig. 1: <Omega(t)> against (17) as printed, <Omega(t)> >= 0 (not a theorem).
fn mean_omega(run: &RunResult) -> Option<Figure> {
    // Omega = dI/dt - Lambda where recorded; otherwise Omega_eq = beta dH/dt - Lambda, which
    // is Omega only for a canonical start at t = 0 (t0 = 0): for t0 > 0 it is not the
    // paper's Omega (docs/physics.md 3.7) and the figure does not claim the paper's.
    let (s, what, tag) = match run.observables.get("omega") {
        Some(s) => (s, "<Omega(t)>", paper_figure(&run.scene.name, "mean_omega")),
        None => {
            let s = run.observables.get("omega_eq")?;
            let t0 = match &run.scene.system {
                noneq::scene::SystemSpec::Granular(g) => g.shear.t0,
                noneq::scene::SystemSpec::Oscillator(_) => 0.0,
            };
            let tag = if t0 == 0.0 {
                paper_figure(&run.scene.name, "mean_omega")
            } else {
                ""
            };
            (s, "<Omega_eq(t)> = beta <dH/dt> - <Lambda>", tag)
        }
    };
    let curves = vec![
        measured(run, s, &format!("{what} measured ± 1 se"), run.times[0]),
        level(
            run,
            "(17) as printed: <Omega(t)> >= 0",
            Role::Paper,
            0.0,
            run.times[0],
        ),
    ];
    Some(Figure {
        stem: "mean_omega",
        caption: format!(
            "{what}{tag}; the printed bound (17) <Omega> >= 0 is not a theorem (docs/physics.md 3.3)"
        ),
        panels: vec![panel(run, &format!("{what}{tag}"), what, curves)],
    })
}

/// (18): S(t) = <int_0^t Omega> >= 0; exact: S(t) >= Delta F(t) (Jensen with Z_t != Z_0).
fn entropy(run: &RunResult) -> Option<Figure> {
    let s = observable(run, &["int_omega"])?;
    let from = since_switch(run);
    let mut curves = vec![
        measured(run, s, "S(t) = <int Omega> measured ± 1 se", from),
        level(run, "(18) as printed: S(t) >= 0", Role::Paper, 0.0, from),
    ];
    curves.extend(exact_curve(
        run,
        "exact: S(t) >= Delta F(t) = -ln Z_t/Z_0",
        false,
    ));
    Some(Figure {
        stem: "entropy",
        caption: "S(t) = <int_0^t Omega>: (18) S >= 0 and the exact bound S >= Delta F".into(),
        panels: vec![panel(run, "S(t)", "S(t)", curves)],
    })
}

/// (15): Delta F(t) = -ln <e^{-int Omega}> against 0 (printed) and -ln Z_t/Z_0 (exact).
fn free_energy(run: &RunResult) -> Option<Figure> {
    let s = observable(run, &["ift_weight"])?;
    let from = since_switch(run);
    let points = run
        .times
        .iter()
        .zip(&s.mean)
        .zip(&s.std_error)
        .filter(|((&x, &m), _)| x >= from && m > 0.0 && m.is_finite())
        .map(|((&x, &m), &e)| Point {
            x,
            y: -m.ln(),
            err: e.map(|e| e / m),
        })
        .collect();
    let mut curves = vec![
        Curve {
            label: "Delta F = -ln <e^{-int Omega}> measured ± 1 se".into(),
            role: Role::Measured,
            points,
        },
        level(run, "(15) as printed: Delta F = 0", Role::Paper, 0.0, from),
    ];
    curves.extend(exact_curve(run, "exact: Delta F = -ln Z_t/Z_0", false));
    Some(Figure {
        stem: "free_energy",
        caption: "IFT (15): Delta F(t) = -ln <e^{-int_0^t Omega}>; grey: no error bar (Hill tail index <= 2), a lower bound only".into(),
        panels: with_zoom(panel(run, "IFT (15)", "Delta F(t)", curves)),
    })
}

/// (19) with the corrected sign: omega(t) = <Omega(t) e^{-int Omega}> against 0 (printed)
/// and -d/dt Z_t/Z_0 (exact).
fn omega_t(run: &RunResult) -> Option<Figure> {
    let s = observable(run, &["omega_weighted"])?;
    let from = since_switch(run);
    let mut curves = vec![
        measured(
            run,
            s,
            "omega(t) = <Omega e^{-int Omega}> measured ± 1 se",
            from,
        ),
        level(run, "(19) as printed: omega(t) = 0", Role::Paper, 0.0, from),
    ];
    curves.extend(exact_curve(run, "exact: omega(t) = -d/dt Z_t/Z_0", true));
    Some(Figure {
        stem: "omega_t",
        caption: format!(
            "omega(t){}; grey: no error bar (heavy-tailed weights)",
            paper_figure(&run.scene.name, "omega_t")
        ),
        panels: with_zoom(panel(
            run,
            &format!("omega(t), (19){}", paper_figure(&run.scene.name, "omega_t")),
            "omega(t)",
            curves,
        )),
    })
}

/// Fig. 5: <sigma_xy(t)> by direct simulation (DS), by the generalized Green-Kubo/TTCF formula
/// (28) (the paper claims the two agree) and, where recorded, by the exact Lees-Edwards
/// response (docs/physics.md 3.6), all from the same starts; from the switch on.
fn response(run: &RunResult) -> Option<Figure> {
    let ds = run.observables.get("stress_xy")?;
    let gk = run.observables.get("stress_xy_ttcf")?;
    let from = since_switch(run);
    let tag = paper_figure(&run.scene.name, "response");
    let mut curves = vec![
        measured(run, ds, "<sigma_xy(t)> direct simulation (DS) ± 1 se", from),
        series_curve(
            run,
            gk,
            "(28) generalized Green-Kubo ± 1 se; the paper: = DS",
            Role::Paper,
            from,
        ),
    ];
    if let Some(le) = run.observables.get("stress_xy_ttcf_le") {
        curves.push(series_curve(
            run,
            le,
            "exact: Lees-Edwards response (28) + strain term ± 1 se",
            Role::Exact,
            from,
        ));
    }
    Some(Figure {
        stem: "response",
        caption: format!(
            "<sigma_xy(t)>{tag}: direct simulation against (28) from the same starts; the paired difference is gated in tests/ttcf.rs (bands here are each estimate's own error)"
        ),
        panels: vec![panel(run, &format!("<sigma_xy(t)>{tag}"), "<sigma_xy(t)>", curves)],
    })
}

/// Crooks: the histograms of A and -A_r, and ln P_F(A)/P_R(-A) against A - Delta F.
fn crooks(run: &RunResult) -> Option<Figure> {
    let h = run.crooks_histogram.as_ref()?;
    let c = run.crooks.as_ref()?;
    let (nf, nr) = (h.forward_total as f64, h.reverse_total as f64);
    let density = |n: u64, total: f64| n as f64 / (total * h.bin_width);
    let hist = |label: &str, role: Role, total: f64, pick: fn(&(f64, u64, u64)) -> u64| Curve {
        label: label.into(),
        role,
        points: h
            .bins
            .iter()
            .map(|b| Point {
                x: b.0,
                y: density(pick(b), total),
                err: (role == Role::Measured)
                    .then(|| (pick(b) as f64).sqrt() / (total * h.bin_width)),
            })
            .collect(),
    };
    let ratio: Vec<Point> = h
        .bins
        .iter()
        .filter(|b| b.1 > 0 && b.2 > 0)
        .map(|&(a, f, r)| Point {
            x: a,
            y: (f as f64 / nf).ln() - (r as f64 / nr).ln(),
            err: Some((1.0 / f as f64 + 1.0 / r as f64).sqrt()),
        })
        .collect();
    let (lo, hi) = (ratio.first()?.x, ratio.last()?.x);
    let line = |label: String, role: Role, df: f64| Curve {
        label,
        role,
        points: [lo, hi]
            .map(|a| Point {
                x: a,
                y: a - df,
                err: None,
            })
            .to_vec(),
    };
    let mut right = vec![
        Curve {
            label: "ln P_F(A)/P_R(-A) measured ± 1 se".into(),
            role: Role::Measured,
            points: ratio,
        },
        line("as printed (Delta F = 0): A".into(), Role::Paper, 0.0),
    ];
    let plan = Plan::from_scene(&run.scene).ok();
    if let Some((df, _)) = plan.and_then(|p| analysis::exact(&p.reference, c.t)) {
        right.push(line(
            format!("exact: A - Delta F, Delta F = {:.4}", df.value),
            Role::Exact,
            df.value,
        ));
    }
    let title = |what: &str| format!("{}: {what} at T = {:.2}", run.scene.name, c.t);
    Some(Figure {
        stem: "crooks",
        caption: "Crooks with the conjugate companion run: the work histograms and their log ratio against A - Delta F".into(),
        panels: vec![
            Panel {
                title: title("work histograms"),
                x_label: "A = int_0^T Omega".into(),
                y_label: "probability density".into(),
                curves: vec![
                    hist("P_F(A) forward ± 1 se", Role::Measured, nf, |b| b.1),
                    hist("P_R(-A) conjugate", Role::Companion, nr, |b| b.2),
                ],
                x_max: None,
            },
            Panel {
                title: title("Crooks' relation"),
                x_label: "A".into(),
                y_label: "ln P_F(A)/P_R(-A)".into(),
                curves: right,
                x_max: None,
            },
        ],
    })
}

/// The strain free energy ln Z(beta, s)/Z(beta, 0) of `scene` (docs/physics.md 3.1):
/// thermodynamic integration `(s, value, se)` against the curvature route c s^2/2 and the
/// paper's Z_t = Z_0.
pub fn strain_free_energy(scene: &str, profile: &[(f64, f64, f64)], c: (f64, f64)) -> Figure {
    let ti = Curve {
        label: "thermodynamic integration of beta <W>_s ± 1 se".into(),
        role: Role::Measured,
        points: profile
            .iter()
            .map(|&(x, y, e)| Point { x, y, err: Some(e) })
            .collect(),
    };
    let s_max = profile.last().map_or(0.0, |p| p.0);
    let quadratic = Curve {
        label: format!("curvature route c s^2/2, c = {:.1} ± {:.1}", c.0, c.1),
        role: Role::Exact,
        points: (0..=40)
            .map(|k| {
                let x = s_max * k as f64 / 40.0;
                Point {
                    x,
                    y: 0.5 * c.0 * x * x,
                    err: Some(0.5 * c.1 * x * x).filter(|e| *e > 0.0),
                }
            })
            .collect(),
    };
    let paper = Curve {
        label: "the paper's Z_t = Z_0: ln Z(s)/Z(0) = 0".into(),
        role: Role::Paper,
        points: [0.0, s_max]
            .map(|x| Point {
                x,
                y: 0.0,
                err: None,
            })
            .to_vec(),
    };
    Figure {
        stem: "strain_free_energy",
        caption: "ln Z(beta, s)/Z(beta, 0): the right side of the exact IFT under Lees-Edwards"
            .into(),
        panels: vec![Panel {
            title: format!("{scene}: strain free energy"),
            x_label: "strain s".into(),
            y_label: "ln Z(s)/Z(0)".into(),
            curves: vec![ti, quadratic, paper],
            x_max: None,
        }],
    }
}

/// The work-precision figure of `noneq work-precision`: per quantity, log10 |error against
/// the reference| against log10 run time without the starts (`Row::dynamics_seconds`: the
/// dynamics and observables, what the integrators and steps differ in; a row whose dynamics
/// time is not resolved, <= 0 after the subtraction, is left out), one curve per
/// integrator through its steps. The
/// axes are logarithmic by plotting the logarithms (a band of one paired standard error,
/// se / (|error| ln 10) in log10, where it is below the error itself).
pub fn work_precision(scene: &str, rows: &[super::work_precision::Row]) -> Figure {
    let mut integrators: Vec<&str> = rows.iter().map(|r| r.integrator.as_str()).collect();
    integrators.dedup();
    let names = rows.first().map(|r| r.quantities().map(|q| q.1));
    let panels = names
        .iter()
        .flatten()
        .enumerate()
        .filter_map(|(q, name)| {
            let curves: Vec<Curve> = integrators
                .iter()
                .map(|&integ| Curve {
                    label: integ.to_string(),
                    role: if integ == "rk4" {
                        Role::Exact
                    } else {
                        Role::Measured
                    },
                    points: rows
                        .iter()
                        .filter(|r| r.integrator == integ)
                        .filter_map(|r| r.quantities()[q].2.map(|e| (r.dynamics_seconds, e)))
                        .filter(|(c, e)| *c > 0.0 && e.error > 0.0)
                        .map(|(c, e)| Point {
                            x: c.log10(),
                            y: e.error.log10(),
                            err: Some(e.std_error / (e.error * std::f64::consts::LN_10))
                                .filter(|d| *d < 1.0),
                        })
                        .collect(),
                })
                .filter(|c| c.points.len() >= 2)
                .collect();
            (!curves.is_empty()).then(|| Panel {
                title: format!("{scene}: error of {name}"),
                x_label: "log10 run time without the starts [s]".into(),
                y_label: format!("log10 |{name} - reference|"),
                curves,
                x_max: None,
            })
        })
        .collect();
    Figure {
        stem: "work_precision",
        caption: "error against a converged reference (common random numbers) against run time"
            .into(),
        panels,
    }
}

static FONT: Once = Once::new();

/// The bundled font under the name plotters asks for.
fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_err() {
            panic!("the bundled font is a valid TrueType file");
        }
    });
}

type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

const PANEL_SIZE: (u32, u32) = (760, 520);
/// Fraction of a panel's height the data use (the legend takes the rest, above them).
const LEGEND_FREE: f64 = 0.68;
const GAP: RGBAColor = RGBAColor(150, 150, 150, 0.25);

fn style(role: Role) -> (RGBColor, u32) {
    match role {
        Role::Measured => (RGBColor(31, 94, 180), 2),
        Role::Exact => (BLACK, 2),
        Role::Paper => (RGBColor(200, 30, 30), 2),
        Role::Companion => (RGBColor(230, 130, 20), 2),
    }
}

/// The x and y ranges holding every visible point and band, with room for the legend.
fn ranges(p: &Panel) -> (f64, f64, f64, f64) {
    let xs = p.curves.iter().flat_map(|c| c.points.iter().map(|q| q.x));
    let (x0, mut x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if let Some(m) = p.x_max {
        x1 = x1.min(m);
    }
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for q in p.curves.iter().flat_map(|c| &c.points) {
        if q.x < x0 || q.x > x1 || !q.y.is_finite() {
            continue;
        }
        let e = q.err.filter(|e| e.is_finite()).unwrap_or(0.0);
        y0 = y0.min(q.y - e);
        y1 = y1.max(q.y + e);
    }
    if y1 <= y0 {
        (y0, y1) = (y0.min(0.0) - 1.0, y1.max(0.0) + 1.0);
    }
    // The data fill the lower LEGEND_FREE of the height; the legend sits above them.
    let pad = 0.04 * (y1 - y0);
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    (x0, x1, y0 - pad, y0 + (y1 - y0) / LEGEND_FREE + pad)
}

/// The x intervals (midpoint to midpoint) of the measured points without an error bar.
fn gaps(points: &[Point]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (k, q) in points.iter().enumerate() {
        if q.err.is_some() {
            continue;
        }
        let left = k.checked_sub(1).map_or(q.x, |j| 0.5 * (points[j].x + q.x));
        let right = points.get(k + 1).map_or(q.x, |n| 0.5 * (n.x + q.x));
        match out.last_mut() {
            Some(last) if last.1 >= left => last.1 = right,
            _ => out.push((left, right)),
        }
    }
    out
}

/// The finite points with x <= x1, and the point where the segment crossing x1 meets it.
fn clip(points: &[Point], x1: f64) -> Vec<Point> {
    let finite: Vec<Point> = points.iter().filter(|q| q.y.is_finite()).copied().collect();
    let mut out: Vec<Point> = finite.iter().take_while(|q| q.x <= x1).copied().collect();
    if let (Some(a), Some(b)) = (out.last(), finite.get(out.len())) {
        let f = (x1 - a.x) / (b.x - a.x);
        let err = a.err.zip(b.err).map(|(ea, eb)| ea + f * (eb - ea));
        out.push(Point {
            x: x1,
            y: a.y + f * (b.y - a.y),
            err,
        });
    }
    out
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let (x0, x1, y0, y1) = ranges(p);
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_label_formatter(&|v| tick(*v, x1 - x0))
        .y_label_formatter(&|v| tick(*v, y1 - y0))
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    // Paper claims last, so that their dashes stay visible over an exact curve.
    let mut ordered: Vec<&Curve> = p.curves.iter().collect();
    ordered.sort_by_key(|c| c.role == Role::Paper);
    for c in ordered {
        let (color, width) = style(c.role);
        let visible = clip(&c.points, x1);
        if c.role == Role::Measured {
            let shaded = gaps(&visible);
            let label = "no error bar: Inconclusive";
            let s = chart.draw_series(
                shaded
                    .iter()
                    .map(|&(a, b)| Rectangle::new([(a, y0), (b, y1)], GAP.filled())),
            )?;
            if !shaded.is_empty() {
                s.label(label)
                    .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], GAP.filled()));
            }
        }
        if matches!(c.role, Role::Measured | Role::Exact | Role::Paper) {
            // The band: upper edge forward, lower edge back, over each run of points
            // with an error bar.
            for run in visible.split(|q| q.err.is_none()) {
                if run.len() < 2 {
                    continue;
                }
                let band: Vec<(f64, f64)> = run
                    .iter()
                    .map(|q| (q.x, q.y + q.err.unwrap_or(0.0)))
                    .chain(run.iter().rev().map(|q| (q.x, q.y - q.err.unwrap_or(0.0))))
                    .collect();
                chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.22))))?;
            }
            for q in visible.iter().filter(|q| q.err.is_some()) {
                if c.role == Role::Measured && visible.len() < 40 {
                    let e = q.err.unwrap_or(0.0);
                    chart.draw_series(std::iter::once(PathElement::new(
                        vec![(q.x, q.y - e), (q.x, q.y + e)],
                        color.stroke_width(1),
                    )))?;
                }
            }
        }
        let xy: Vec<(f64, f64)> = visible.iter().map(|q| (q.x, q.y)).collect();
        let line = color.stroke_width(width);
        let s = if c.role == Role::Paper {
            chart.draw_series(DashedLineSeries::new(xy, 9, 6, line))?
        } else {
            chart.draw_series(LineSeries::new(xy, line))?
        };
        s.label(c.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], line));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()?;
    Ok(())
}

fn draw_on<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &Figure) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    for (area, p) in root.split_evenly((1, f.panels.len())).iter().zip(&f.panels) {
        draw_panel(area, p)?;
    }
    root.present()?;
    Ok(())
}

/// Write `figure` as DIR/STEM.svg and DIR/STEM.png.
///
/// # Errors
/// A file that cannot be written, named.
pub fn draw(dir: &Path, figure: &Figure) -> DrawResult<()> {
    register_font();
    let size = (PANEL_SIZE.0 * figure.panels.len() as u32, PANEL_SIZE.1);
    let named = |e: Box<dyn std::error::Error>, ext: &str| -> Box<dyn std::error::Error> {
        format!(
            "{}: {e}",
            dir.join(format!("{}.{ext}", figure.stem)).display()
        )
        .into()
    };
    let svg = dir.join(format!("{}.svg", figure.stem));
    draw_on(SVGBackend::new(&svg, size).into_drawing_area(), figure)
        .map_err(|e| named(e, "svg"))?;
    let png = dir.join(format!("{}.png", figure.stem));
    draw_on(BitMapBackend::new(&png, size).into_drawing_area(), figure)
        .map_err(|e| named(e, "png"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(x: f64, y: f64, err: Option<f64>) -> Point {
        Point { x, y, err }
    }

    /// Tick labels: no "-0", no trailing zeros, no float noise; tiny axes in scientific.
    #[test]
    fn ticks_read_cleanly() {
        assert_eq!(tick(-0.0, 1.0), "0");
        assert_eq!(tick(-1e-17, 1.0), "0");
        assert_eq!(tick(0.30000000000000004, 1.0), "0.3");
        assert_eq!(tick(2.0, 10.0), "2");
        assert_eq!(tick(-0.05, 0.2), "-0.05");
        assert_eq!(tick(1.5e-7, 4e-7), "1.50e-7");
    }

    /// Points without an error bar are shaded midpoint to midpoint, neighbours merged.
    #[test]
    fn gaps_cover_the_points_without_error_bars() {
        let p = [
            pt(0.0, 0.0, Some(1.0)),
            pt(1.0, 0.0, None),
            pt(2.0, 0.0, None),
            pt(3.0, 0.0, Some(1.0)),
            pt(4.0, 0.0, None),
        ];
        assert_eq!(gaps(&p), vec![(0.5, 2.5), (3.5, 4.0)]);
        assert!(gaps(&p[..1]).is_empty());
    }

    /// A curve is cut at x1 with the crossing point interpolated (value and error).
    #[test]
    fn clip_interpolates_at_the_edge() {
        let p = [
            pt(0.0, 0.0, Some(0.0)),
            pt(1.0, 2.0, Some(2.0)),
            pt(2.0, f64::NAN, None),
        ];
        let c = clip(&p, 0.25);
        assert_eq!(c.len(), 2);
        assert_eq!((c[1].x, c[1].y, c[1].err), (0.25, 0.5, Some(0.5)));
        assert_eq!(clip(&p, 5.0).len(), 2, "non-finite values are dropped");
    }

    /// The y range holds every band and leaves the top for the legend.
    #[test]
    fn ranges_hold_the_bands_and_the_legend() {
        let panel = Panel {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            curves: vec![Curve {
                label: String::new(),
                role: Role::Measured,
                points: vec![pt(0.0, 0.0, Some(1.0)), pt(1.0, 2.0, None)],
            }],
            x_max: None,
        };
        let (x0, x1, y0, y1) = ranges(&panel);
        assert_eq!((x0, x1), (0.0, 1.0));
        assert!(y0 < -1.0, "the band below 0 is inside: {y0}");
        assert!(y1 > 2.0 + (2.0 - y0) * 0.4, "room above the data: {y1}");
    }

    /// A toy scene with the path integrals gets the four identity figures, each with its
    /// measured curve and the paper's claim; only a conjugate run gets Crooks.
    #[test]
    fn a_toy_run_gets_its_figures() {
        let mut scene = noneq::scenes::load("damped-oscillator").expect("built-in");
        scene.samples = 16;
        let r = noneq::shards::run_scene(&scene, &noneq::engine::dispatch::Observers::NONE)
            .expect("runs");
        let figs = figures(&r);
        let stems: Vec<&str> = figs.iter().map(|f| f.stem).collect();
        assert_eq!(stems, ["mean_omega", "entropy", "free_energy", "omega_t"]);
        for f in &figs {
            let roles: Vec<Role> = f.panels[0].curves.iter().map(|c| c.role).collect();
            assert!(
                roles.contains(&Role::Measured) && roles.contains(&Role::Paper),
                "{}",
                f.stem
            );
        }
        let exact = |stem: &str| {
            figs.iter().find(|f| f.stem == stem).expect("drawn").panels[0]
                .curves
                .iter()
                .any(|c| c.role == Role::Exact)
        };
        assert!(
            exact("free_energy") && exact("omega_t"),
            "Z_t = Z_0 is drawn"
        );
    }

    /// Fig. 5: the response figure draws DS (measured), (28) (the paper's, with its band) and
    /// the exact Lees-Edwards response, which all start at sigma_xy(0) of the same samples
    /// (the TTCF estimates equal A(0) at the switch, bitwise).
    #[test]
    fn fig5_draws_direct_simulation_green_kubo_and_the_exact_response() {
        let mut scene = noneq::scenes::load("paper-fig5-t0").expect("built-in");
        scene.samples = 16;
        scene.output.per_sample = None;
        let r = noneq::shards::run_scene(&scene, &noneq::engine::dispatch::Observers::NONE)
            .expect("runs");
        let f = figures(&r).into_iter().find(|f| f.stem == "response");
        let f = f.expect("a response figure");
        assert!(f.caption.contains("paper Fig. 5"), "{}", f.caption);
        let curves = &f.panels[0].curves;
        let roles: Vec<Role> = curves.iter().map(|c| c.role).collect();
        assert_eq!(roles, [Role::Measured, Role::Paper, Role::Exact]);
        let first: Vec<f64> = curves.iter().map(|c| c.points[0].y).collect();
        assert!(first.iter().all(|&y| y == first[0]), "{first:?}");
        assert!(
            curves[1].points.iter().skip(1).all(|q| q.err.is_some()),
            "the (28) estimate carries its band"
        );
    }

    /// A prepared start (t0 = 1, paper Figs 2 and 4): the path-integral figures begin at the
    /// switch t = 0 (the output times begin at -t0), the exact curve is drawn from t = 0,
    /// and <Omega(t)> is the paper's Omega (recorded `omega`), tagged as Fig. 2.
    #[test]
    fn a_prepared_start_is_drawn_from_the_switch() {
        let mut scene = noneq::scenes::load("paper-fig2").expect("built-in");
        scene.samples = 8;
        scene.duration = 0.3;
        let r = noneq::shards::run_scene(&scene, &noneq::engine::dispatch::Observers::NONE)
            .expect("runs");
        assert!(r.times[0] < -0.99, "output times begin at -t0");
        let figs = figures(&r);
        for stem in ["entropy", "free_energy", "omega_t"] {
            let f = figs.iter().find(|f| f.stem == stem).expect("drawn");
            for c in &f.panels[0].curves {
                assert_eq!(c.points[0].x, 0.0, "{stem}: {}", c.label);
            }
            if stem != "entropy" {
                assert!(
                    f.panels[0].curves.iter().any(|c| c.role == Role::Exact),
                    "{stem}: the exact curve"
                );
            }
        }
        let m = figs.iter().find(|f| f.stem == "mean_omega").expect("drawn");
        assert!(
            m.caption.starts_with("<Omega(t)> (paper Fig. 2)"),
            "{}",
            m.caption
        );
        assert!(
            m.panels[0].curves[0].points[0].x < -0.99,
            "the preparation is shown"
        );
    }

    /// The drawn curves are the physics: for the stiffness ramp 1 -> 4 (Delta F = ln 2 at
    /// the end) the measured Delta F(t) and omega(t) curves lie within 4.5 standard errors
    /// of the drawn exact curves at every judged time, and the exact Delta F ends at ln 2.
    /// The curves and bands are the values and errors of the verdict table. (Planted: a
    /// flipped sign of -ln or of -d/dt Z_t/Z_0, se * m for se / m: each fails.)
    #[test]
    fn drawn_curves_agree_with_the_exact_statement() {
        let scene = noneq::scenes::load("stiffness-ramp").expect("built-in");
        let r = noneq::shards::run_scene(&scene, &noneq::engine::dispatch::Observers::NONE)
            .expect("runs");
        let figs = figures(&r);
        let curve = |stem: &str, role: Role| -> Vec<Point> {
            let f = figs.iter().find(|f| f.stem == stem).expect("drawn");
            let c = f.panels[0].curves.iter().find(|c| c.role == role);
            c.expect("curve").points.clone()
        };
        for stem in ["free_energy", "omega_t"] {
            let (m, e) = (curve(stem, Role::Measured), curve(stem, Role::Exact));
            for row in &r.identities {
                let at = |c: &[Point]| *c.iter().find(|q| q.x == row.t).expect("judged time");
                let (m, e) = (at(&m), at(&e));
                let se = m.err.expect("error bar for the ramp");
                assert!(
                    (m.y - e.y).abs() < 4.5 * se,
                    "{stem} at {}: {m:?} vs {e:?}",
                    row.t
                );
                // The band is the error the verdict table prints.
                let (value, table) = match stem {
                    "free_energy" => (row.delta_f.value, row.delta_f.std_error),
                    _ => (row.omega.value, row.omega.std_error),
                };
                let table = table.expect("table error");
                assert!(
                    (m.y - value).abs() <= 1e-9 * (1.0 + value.abs()),
                    "{stem} value"
                );
                assert!(
                    (se - table).abs() <= 1e-9 * table,
                    "{stem} band {se} vs {table}"
                );
            }
        }
        let end = curve("free_energy", Role::Exact).last().expect("points").y;
        assert!((end - std::f64::consts::LN_2).abs() < 1e-12, "{end}");
    }
}
