//! The identities of a scene, judged: the estimators the tests use, the [`Gate`] the tests
//! use, against the paper's printed claims and against the exact statements
//! (docs/physics.md Sec. 3). What `noneq reproduce` reports is what these gates decided.
//!
//! At each judged time t (the output times nearest [`crate::plan::VERDICT_TIMES`] and the
//! last one):
//!
//! | claim | estimator | printed (paper) | exact |
//! |---|---|---|---|
//! | IFT (15) | Delta F = -ln `<e^{-int Omega}>` ([`crate::stats::exp_average::ExpAverage`]: delta-method error, no error bar when the tail index <= 2) | Delta F = 0 | Delta F = -ln Z_t/Z_0 ([`FreeEnergyReference`]) |
//! | omega(t) (19) | mean of Omega e^{-int Omega} ([`crate::stats::tail::TailMoments`]) | omega = 0 | omega = -d/dt Z_t/Z_0 |
//! | (17) | `<Omega(t)>` (Moments) | `<Omega> >= 0` | not a theorem: printed only |
//! | (18) | S(t) = `<int_0^t Omega>` (Moments) | S >= 0 | S >= 0 (Jensen), S = D_KL when Z_t = Z_0 |
//!
//! With the conjugate companion run, at the last output time: BAR's Delta F (printed: 0;
//! exact: the reference) and the slope of Crooks' relation ln P_F(A)/P_R(-A) = A - Delta F
//! (exact: 1) from the binomial fit of the paired histograms.

use crate::engine::series::SeriesAccumulator;
use crate::plan::{FreeEnergyReference, Plan};
use crate::scene::StiffnessSpec;
use crate::stats::bar::bar;
use crate::stats::gate::{Gate, Verdict};
use crate::stats::histogram::ft_binomial_fit;
use crate::stats::summary::{variance, Estimate, Moments};
use crate::stats::tolerances::FT_MIN_BIN_COUNT;
use serde::{Deserialize, Serialize};

/// Family-wise false-alarm probability of each claim of a scene over its judged times: each
/// gate runs at `SCENE_ALPHA / (number of judged times)` (Bonferroni), so a correct claim is
/// reported failing at some judged time in at most 1 % of runs. At 8 judged times the
/// two-sided threshold is z = 3.23; a violation of 4.5 standard errors is detected with
/// probability 0.9.
pub const SCENE_ALPHA: f64 = 0.01;

/// Histogram bins per pooled standard deviation of the works in the Crooks fit: 5 bins per
/// sd keeps the bin-width bias of the log ratio (of order (bin/sd)^2/24 = 0.2 %) far below
/// the counting error while leaving several bins with [`FT_MIN_BIN_COUNT`] counts at a few
/// hundred samples.
pub const CROOKS_BINS_PER_SD: f64 = 5.0;

/// An estimate as results.json records it: no error bar (null) where the estimator refuses
/// one, with the reason.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateRecord {
    /// Value.
    pub value: f64,
    /// Standard error, or `None` where the estimator has none.
    pub std_error: Option<f64>,
    /// Effective sample size.
    pub n_eff: f64,
    /// Why there is no error bar (or other caveats).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

impl From<&Estimate> for EstimateRecord {
    fn from(e: &Estimate) -> Self {
        EstimateRecord {
            value: e.value,
            std_error: e.std_error.is_finite().then_some(e.std_error),
            n_eff: e.n_eff,
            note: e.note.clone(),
        }
    }
}

/// Whose claim a verdict judges.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClaimSource {
    /// The paper's formula as printed.
    Paper,
    /// The exact statement the harness derives (docs/physics.md).
    Exact,
}

/// One gate's decision as results.json records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VerdictRecord {
    /// Stable claim identifier, e.g. `ift.paper`.
    pub id: String,
    /// The claim in words.
    pub claim: String,
    /// Paper or exact.
    pub source: ClaimSource,
    /// `pass`, `fail` or `inconclusive`.
    pub verdict: String,
    /// The test statistic (NaN if inconclusive before computing it).
    pub z: f64,
    /// The threshold on z.
    pub threshold: f64,
    /// False-alarm probability of this gate.
    pub alpha: f64,
    /// The gate's reason line.
    pub reason: String,
    /// The gate's printed line (`Verdict`'s Display: verdict, gate name with the claim id
    /// and time, claim, estimate, z, threshold, alpha): what a test prints for this claim.
    #[serde(default)]
    pub line: String,
}

impl VerdictRecord {
    fn new(id: &str, claim: String, source: ClaimSource, v: &Verdict) -> Self {
        let r = v.report();
        let verdict = match v {
            Verdict::Pass(_) => "pass",
            Verdict::Fail(_) => "fail",
            Verdict::Inconclusive(_) => "inconclusive",
        };
        VerdictRecord {
            id: id.to_string(),
            claim,
            source,
            verdict: verdict.to_string(),
            z: r.z,
            threshold: r.threshold,
            alpha: r.alpha,
            reason: r.reason.clone(),
            line: v.to_string(),
        }
    }
}

/// The identities at one judged time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentityRow {
    /// Time.
    pub t: f64,
    /// Delta F = -ln <e^{-int_0^t Omega}>.
    pub delta_f: EstimateRecord,
    /// Hill tail index of the weights e^{-int Omega}.
    pub tail_index: f64,
    /// omega(t) = <Omega(t) e^{-int_0^t Omega}>.
    pub omega: EstimateRecord,
    /// <Omega(t)>.
    pub mean_omega: EstimateRecord,
    /// S(t) = <int_0^t Omega>.
    pub entropy: EstimateRecord,
    /// The exact Delta F(t), where known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exact_delta_f: Option<EstimateRecord>,
    /// The gates' decisions.
    pub verdicts: Vec<VerdictRecord>,
}

/// Crooks and BAR from the conjugate companion run at the last output time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrooksRecord {
    /// Time T.
    pub t: f64,
    /// BAR's Delta F (Shirts error; n_eff is the overlap count).
    pub bar: EstimateRecord,
    /// Slope of ln P_F(A)/P_R(-A) against A (binomial fit; exact: 1).
    pub slope: EstimateRecord,
    /// The gates' decisions.
    pub verdicts: Vec<VerdictRecord>,
}

/// The verdict with claim identifier `id` among `verdicts`.
fn find<'a>(verdicts: &'a [VerdictRecord], id: &str) -> Option<&'a VerdictRecord> {
    verdicts.iter().find(|v| v.id == id)
}

impl IdentityRow {
    /// The verdict on claim `id` (e.g. `ift.exact`) at this time, if judged.
    pub fn verdict(&self, id: &str) -> Option<&VerdictRecord> {
        find(&self.verdicts, id)
    }
}

impl CrooksRecord {
    /// The verdict on claim `id` (e.g. `bar.exact`), if judged.
    pub fn verdict(&self, id: &str) -> Option<&VerdictRecord> {
        find(&self.verdicts, id)
    }
}

fn moments_estimate(m: &Moments) -> Estimate {
    if m.count() > 1 {
        m.estimate()
    } else {
        Estimate::new(m.mean(), f64::INFINITY, m.count() as f64)
    }
}

/// The difference a - b of independent estimates.
fn difference(a: &Estimate, b: &Estimate) -> Estimate {
    Estimate::new(
        a.value - b.value,
        a.std_error.hypot(b.std_error),
        a.n_eff.min(b.n_eff),
    )
}

/// The exact Delta F(t) and d/dt (Z_t/Z_0) of `reference`, as estimates (zero error where
/// analytic), or `None` where unknown.
pub fn exact(reference: &FreeEnergyReference, t: f64) -> Option<(Estimate, Estimate)> {
    let exact = |v: f64| Estimate::new(v, 0.0, f64::INFINITY);
    match reference {
        FreeEnergyReference::Zero => Some((exact(0.0), exact(0.0))),
        FreeEnergyReference::StiffnessRatio { stiffness } => {
            let StiffnessSpec::Ramp { k0, k1, duration } = *stiffness else {
                return Some((exact(0.0), exact(0.0)));
            };
            let f = (t / duration).clamp(0.0, 1.0);
            let k = k0 + (k1 - k0) * f;
            let dk = if t < duration {
                (k1 - k0) / duration
            } else {
                0.0
            };
            // Z_t/Z_0 = sqrt(k0/k): Delta F = ln(k/k0)/2, d/dt Z_t/Z_0 = -sqrt(k0) k^{-3/2} k'/2.
            Some((
                exact(0.5 * (k / k0).ln()),
                exact(-0.5 * k0.sqrt() * k.powf(-1.5) * dk),
            ))
        }
        FreeEnergyReference::StrainCurvature { gdot, curvature } => {
            // ln Z(s)/Z(0) = c s^2/2, s = gdot t: Delta F = -c s^2/2,
            // d/dt Z_t/Z_0 = e^{c s^2/2} c s gdot; errors from se(c) alone.
            let (c, se) = (curvature.value, curvature.std_error);
            let s = gdot * t;
            if s.abs() > curvature.max_strain * (1.0 + 1e-9) {
                return None;
            }
            let ratio = (0.5 * c * s * s).exp();
            let rate = ratio * c * s * gdot;
            let d_rate_dc = ratio * s * gdot * (1.0 + 0.5 * c * s * s);
            Some((
                Estimate::new(-0.5 * c * s * s, 0.5 * s * s * se, f64::INFINITY),
                Estimate::new(rate, d_rate_dc.abs() * se, f64::INFINITY),
            ))
        }
        FreeEnergyReference::Unknown(_) => None,
    }
}

/// The identity rows of a run at the plan's judged times.
pub fn identity_rows(plan: &Plan, acc: &SeriesAccumulator) -> Vec<IdentityRow> {
    // One sample judges nothing (the plan warns about it).
    if acc.ift.is_empty() || plan.samples < 2 {
        return Vec::new();
    }
    let alpha = SCENE_ALPHA / plan.verdict_times.len().max(1) as f64;
    plan.verdict_times
        .iter()
        .map(|&k| {
            let t = plan.times[k];
            let avg = acc.ift[k].finish();
            let df = avg.free_energy_estimate();
            let omega = acc.omega_weighted[k].estimate_named("Omega e^(-int Omega)");
            let mean_omega = moments_estimate(&acc.omega[k]);
            let entropy = moments_estimate(&acc.int_omega[k]);
            let gate = |id: &str| Gate::new(format!("{id} at t = {t:.4}"), alpha);
            let mut verdicts = vec![
                VerdictRecord::new(
                    "ift.paper",
                    "(15) as printed: <e^{-int Omega}> = 1, i.e. Delta F = 0".into(),
                    ClaimSource::Paper,
                    &gate("ift.paper").check_equal(&df, 0.0),
                ),
                VerdictRecord::new(
                    "omega.paper",
                    "(19): omega(t) = 0".into(),
                    ClaimSource::Paper,
                    &gate("omega.paper").check_equal(&omega, 0.0),
                ),
                VerdictRecord::new(
                    "inequality.paper",
                    "(17): <Omega(t)> >= 0".into(),
                    ClaimSource::Paper,
                    &gate("inequality.paper").check_at_least(&mean_omega, 0.0),
                ),
                VerdictRecord::new(
                    "entropy.paper",
                    "(18): S(t) = int_0^t <Omega> >= 0".into(),
                    ClaimSource::Paper,
                    &gate("entropy.paper").check_at_least(&entropy, 0.0),
                ),
            ];
            let reference = exact(&plan.reference, t);
            if let Some((exact_df, exact_rate)) = &reference {
                verdicts.push(VerdictRecord::new(
                    "ift.exact",
                    format!(
                        "<e^{{-int Omega}}> = Z_t/Z_0: Delta F = {:.6}",
                        exact_df.value
                    ),
                    ClaimSource::Exact,
                    &gate("ift.exact").check_equal(&difference(&df, exact_df), 0.0),
                ));
                let minus_rate =
                    Estimate::new(-exact_rate.value, exact_rate.std_error, f64::INFINITY);
                verdicts.push(VerdictRecord::new(
                    "omega.exact",
                    format!("omega(t) = -d/dt Z_t/Z_0 = {:.6}", minus_rate.value),
                    ClaimSource::Exact,
                    &gate("omega.exact").check_equal(&difference(&omega, &minus_rate), 0.0),
                ));
            }
            IdentityRow {
                t,
                delta_f: (&df).into(),
                tail_index: avg.tail.alpha,
                omega: (&omega).into(),
                mean_omega: (&mean_omega).into(),
                entropy: (&entropy).into(),
                exact_delta_f: reference.as_ref().map(|(d, _)| d.into()),
                verdicts,
            }
        })
        .collect()
}

/// Crooks and BAR from the works of the conjugate companion run.
pub fn crooks(plan: &Plan, acc: &SeriesAccumulator) -> Option<CrooksRecord> {
    let w = acc.works.as_ref()?;
    let t = *plan.times.last()?;
    if w.forward.len() < 2 || w.forward.iter().chain(&w.reverse).any(|x| !x.is_finite()) {
        return None;
    }
    let b = bar(&w.forward, &w.reverse);
    let bar_est = b.estimate();
    let pooled: Vec<f64> = w
        .forward
        .iter()
        .copied()
        .chain(w.reverse.iter().map(|x| -x))
        .collect();
    let sd = variance(&pooled).sqrt();
    let slope = if sd > 0.0 {
        ft_binomial_fit(
            &w.forward,
            &w.reverse,
            sd / CROOKS_BINS_PER_SD,
            FT_MIN_BIN_COUNT,
        )
        .slope_estimate()
    } else {
        Estimate::new(f64::NAN, f64::INFINITY, 0.0)
    };
    let gate = |id: &str| Gate::new(format!("{id} at t = {t:.4}"), SCENE_ALPHA);
    let mut verdicts = vec![
        VerdictRecord::new(
            "bar.paper",
            "(15)/(22) as printed: Delta F = 0 (BAR)".into(),
            ClaimSource::Paper,
            &gate("bar.paper").check_equal(&bar_est, 0.0),
        ),
        VerdictRecord::new(
            "crooks.exact",
            "Crooks with the conjugate dynamics: slope of ln P_F(A)/P_R(-A) = 1".into(),
            ClaimSource::Exact,
            &gate("crooks.exact").check_equal(&slope, 1.0),
        ),
    ];
    if let Some((exact_df, _)) = exact(&plan.reference, t) {
        verdicts.push(VerdictRecord::new(
            "bar.exact",
            format!("Delta F_BAR = -ln Z_T/Z_0 = {:.6}", exact_df.value),
            ClaimSource::Exact,
            &gate("bar.exact").check_equal(&difference(&bar_est, &exact_df), 0.0),
        ));
    }
    Some(CrooksRecord {
        t,
        bar: (&bar_est).into(),
        slope: (&slope).into(),
        verdicts,
    })
}
