//! The decision rule `Gate`: behaviour, power and calibration.
//!
//! Every check here is on the gate itself: that it passes what it should, fails what it
//! should at the advertised rate (power) and raises false alarms at the advertised rate
//! (calibration), and refuses to decide where it cannot.

mod stats_support;

use approx::assert_abs_diff_eq;
use noneq::stats::bar::bar;
use noneq::stats::exp_average::ExpAverage;
use noneq::stats::gate::{
    clopper_pearson, min_detectable_violation, samples_needed, z_quantile, Gate, Verdict,
};
use noneq::stats::histogram::{ft_binomial_fit, ft_fit, ft_log_ratio};
use noneq::stats::summary::mean_estimate;
use noneq::stats::tolerances::{
    CALIBRATION_ALPHA, CALIBRATION_CONFIDENCE, DEFAULT_ALPHA, FT_MIN_BIN_COUNT, MIN_N_EFF,
};
use noneq::stats::Estimate;
use rstest::rstest;
use stats_support::{crooks_gaussian_work, ft_gaussian_samples, normals, rng};

/// Accuracy required of a quantile or interval the gate computes, against a closed form
/// or the same quantile computed directly. statrs inverts the normal CDF through `erfc_inv`
/// (relative ~1e-15) and the Beta CDF by AS 109 iteration, whose stopping accuracy is
/// `10^(-13 - 5/a^2 - 1/p^0.2)` (<= 1e-13 for the arguments here); 1e-9 is 10^4 times that
/// and 10^3 times below the precision (1e-6) of any value a test quotes.
const QUANTILE_ACCURACY: f64 = 1e-9;

/// A published value quoted to 6 decimals is within 5e-7 of the truth; a sum of two such
/// values is within 1e-6.
const QUOTED_6_DECIMALS: f64 = 1e-6;

/// The Student-t quantile `t_{0.9995, 7} = 5.408` (table value, 4 significant digits) is
/// within half a unit of its last digit.
const QUOTED_T_TABLE: f64 = 5e-4;

/// Mean gate on `N(0.3, 1)`, n = 1000. Estimator: sample mean, error `s/sqrt(n)`,
/// alpha = 1e-3. Must pass at 0.3; negative control: the claim shifted by the violation
/// detectable at power 0.999 (`(z_{0.9995} + z_{0.999}) se = 6.4 se`) must fail.
#[rstest]
#[case::seed_a(1)]
#[case::seed_b(2)]
#[case::seed_c(3)]
fn gate_passes_unbiased_and_fails_shifted(#[case] seed: u64) {
    let x = normals(&mut rng(seed), 1_000, 0.3, 1.0);
    let est = mean_estimate(&x);
    let gate = Gate::new("mean", DEFAULT_ALPHA);
    gate.check_equal(&est, 0.3).assert_pass();
    let shift = min_detectable_violation(est.std_error, DEFAULT_ALPHA, 0.999);
    gate.check_equal(&est, 0.3 + shift).assert_fail();
    gate.check_equal(&est, 0.3 - shift).assert_fail();
}

/// Power: data `N(delta, 1)`, n = 400, with `delta = min_detectable_violation(1/sqrt(n),
/// alpha = 1e-3, power = 0.9)`; the mean gate against 0 over 200 seeds (0..200) must detect
/// the violation at a rate whose 99.9 % Clopper-Pearson interval contains 0.9. Detects a
/// power formula off by more than ~0.1 in rate. The complementary check (no violation ->
/// rate alpha) is the calibration test below.
#[test]
fn detection_rate_matches_requested_power() {
    let n = 400;
    let delta = min_detectable_violation(1.0 / (n as f64).sqrt(), DEFAULT_ALPHA, 0.9);
    let gate = Gate::new("mean, shifted by the 0.9-power violation", DEFAULT_ALPHA);
    let seeds = 200;
    let detected = (0..seeds)
        .filter(|&s| {
            gate.check_equal(&mean_estimate(&normals(&mut rng(s), n, delta, 1.0)), 0.0)
                .is_fail()
        })
        .count() as u64;
    let (lo, hi) = clopper_pearson(detected, seeds, CALIBRATION_CONFIDENCE);
    println!("detected {detected}/{seeds}, 99.9 % CP [{lo:.3}, {hi:.3}] vs power 0.9");
    assert!(
        lo <= 0.9 && 0.9 <= hi,
        "detection rate {detected}/{seeds} incompatible with 0.9"
    );
}

/// One-sided claims on the mean of `N(0, 1)`, n = 1000 (se ~ 0.032). `theta >= bound`
/// fails only if `z < -z_{1-alpha}` (3.09 at alpha = 1e-3); `theta <= bound` mirrors it.
/// A bound 10 se on the permissive side must pass, 10 se on the violating side must fail
/// (the negative control of each one-sided form).
#[rstest]
#[case::at_least_holds(true, -10.0, true, 11)]
#[case::at_least_violated(true, 10.0, false, 12)]
#[case::at_most_holds(false, 10.0, true, 13)]
#[case::at_most_violated(false, -10.0, false, 14)]
fn one_sided_claims(
    #[case] at_least: bool,
    #[case] bound_in_se: f64,
    #[case] holds: bool,
    #[case] seed: u64,
) {
    let est = mean_estimate(&normals(&mut rng(seed), 1_000, 0.0, 1.0));
    let gate = Gate::new("one-sided mean", DEFAULT_ALPHA);
    let bound = bound_in_se / (1_000f64).sqrt();
    let v = if at_least {
        gate.check_at_least(&est, bound)
    } else {
        gate.check_at_most(&est, bound)
    };
    println!("{v}");
    assert_abs_diff_eq!(
        v.report().threshold,
        z_quantile(1.0 - DEFAULT_ALPHA),
        epsilon = QUANTILE_ACCURACY
    );
    if holds {
        v.assert_pass();
    } else {
        v.assert_fail();
    }
}

/// The gate refuses to decide: n_eff below MIN_N_EFF (10 samples), or a non-finite error
/// (the infinite-variance exponential average). Both are `Inconclusive` even for a claim
/// the data would clearly reject (estimate 0 vs claim 1000), and the printout says why.
#[rstest]
#[case::tiny_sample(mean_estimate(&[0.1, -0.2, 0.05, 0.3, -0.1, 0.0, 0.2, -0.3, 0.1, 0.15]), "MIN_N_EFF")]
#[case::no_error_bar(
    ExpAverage::from_samples(&normals(&mut rng(21), 10_000, 0.0, 4.0)).free_energy_estimate(),
    "second moment of the weights appears infinite"
)]
fn gate_is_inconclusive_where_data_cannot_decide(#[case] est: Estimate, #[case] reason: &str) {
    let v = Gate::new("refuses", DEFAULT_ALPHA).check_equal(&est, 1000.0);
    println!("{v}");
    assert!(v.is_inconclusive(), "{v}");
    assert!(v.to_string().contains(reason), "{v}");
}

/// `assert_pass` must panic on `Inconclusive`: a gate meant to decide must decide.
#[test]
#[should_panic(expected = "gate did not pass")]
fn assert_pass_panics_on_inconclusive() {
    let est = Estimate::new(0.0, f64::INFINITY, 1e6);
    Gate::new("undecided", DEFAULT_ALPHA)
        .check_equal(&est, 0.0)
        .assert_pass();
}

/// `assert_pass` must panic on `Fail` (estimate 10 se from the claim).
#[test]
#[should_panic(expected = "gate did not pass")]
fn assert_pass_panics_on_fail() {
    let est = Estimate::new(1.0, 0.1, 1e6);
    Gate::new("wrong", DEFAULT_ALPHA)
        .check_equal(&est, 0.0)
        .assert_pass();
}

/// `assert_fail` (negative controls) must panic unless the verdict is `Fail`: on `Pass`
/// and on `Inconclusive` alike.
#[rstest]
#[case::on_pass(Estimate::new(0.0, 0.1, 1e6))]
#[case::on_inconclusive(Estimate::new(1.0, 0.1, MIN_N_EFF - 1.0))]
#[should_panic(expected = "negative control did not fail")]
fn assert_fail_panics_unless_fail(#[case] est: Estimate) {
    Gate::new("control", DEFAULT_ALPHA)
        .check_equal(&est, 0.0)
        .assert_fail();
}

/// Student-t gate on 8 samples of `N(0.3, 1)`: `t = (xbar - mu)/(s/sqrt(8))` against
/// `t_{0.9995, 7} = 5.41`. Passes at 0.3 where the z-gate is Inconclusive (n_eff = 8 <
/// MIN_N_EFF); negative control: the claim 0.3 + 4 (11 standard errors) fails; 4 samples
/// (3 dof < MIN_STUDENT_DOF) are Inconclusive.
#[rstest]
#[case::seed(31)]
fn student_t_gate_for_small_samples(#[case] seed: u64) {
    let x = normals(&mut rng(seed), 8, 0.3, 1.0);
    let gate = Gate::new("small-sample mean", DEFAULT_ALPHA);
    let t = gate.check_mean_t(&x, 0.3);
    println!("{t}");
    t.assert_pass();
    assert_abs_diff_eq!(t.report().threshold, 5.408, epsilon = QUOTED_T_TABLE);
    assert!(gate.check_equal(&mean_estimate(&x), 0.3).is_inconclusive());
    gate.check_mean_t(&x, 4.3).assert_fail();
    assert!(gate.check_mean_t(&x[..4], 0.3).is_inconclusive());
}

/// The printout carries z, the threshold, estimate ± error, the claim, n_eff and a reason.
#[test]
fn verdict_display_states_everything() {
    let v = Gate::new("display", DEFAULT_ALPHA).check_equal(&Estimate::new(1.2, 0.1, 500.0), 1.0);
    let s = v.to_string();
    println!("{s}");
    for part in [
        "[PASS] display",
        "z = 2.000",
        "|z| > 3.291",
        "1.200000 ± 0.100000",
        "= 1.000000",
        "n_eff = 500.0",
        "compatible",
    ] {
        assert!(s.contains(part), "missing {part:?} in {s}");
    }
}

/// Power helpers are inverse to each other: `samples_needed(sd, v)` is the smallest n with
/// `min_detectable_violation(sd/sqrt(n)) <= v`; and the known value
/// `z_{0.9995} + z_{0.9} = 3.290527 + 1.281552` (to [`QUOTED_6_DECIMALS`]); the inverse
/// relation to a relative [`QUANTILE_ACCURACY`].
#[rstest]
#[case(1.0, 0.1, 0.9)]
#[case(2.5, 0.03, 0.99)]
fn power_helpers_are_consistent(#[case] sd: f64, #[case] violation: f64, #[case] power: f64) {
    assert_abs_diff_eq!(
        min_detectable_violation(1.0, DEFAULT_ALPHA, 0.9),
        3.290527 + 1.281552,
        epsilon = QUOTED_6_DECIMALS
    );
    let n = samples_needed(sd, violation, DEFAULT_ALPHA, power) as f64;
    assert!(
        min_detectable_violation(sd / n.sqrt(), DEFAULT_ALPHA, power)
            <= violation * (1.0 + QUANTILE_ACCURACY)
    );
    assert!(min_detectable_violation(sd / (n - 1.0).sqrt(), DEFAULT_ALPHA, power) > violation);
}

/// Clopper-Pearson against closed forms: `k = 0`: upper `1 - (a/2)^{1/n}`; `k = n`: lower
/// `(a/2)^{1/n}`; symmetric for `k = n/2`, lower bound 0.187086 (quoted to 6 decimals).
/// Tolerance [`QUANTILE_ACCURACY`], [`QUOTED_6_DECIMALS`] for the quoted value.
#[test]
fn clopper_pearson_closed_forms() {
    let (lo, hi) = clopper_pearson(0, 10, 0.95);
    assert_eq!(lo, 0.0);
    assert_abs_diff_eq!(hi, 1.0 - 0.025f64.powf(0.1), epsilon = QUANTILE_ACCURACY);
    let (lo, hi) = clopper_pearson(10, 10, 0.95);
    assert_eq!(hi, 1.0);
    assert_abs_diff_eq!(lo, 0.025f64.powf(0.1), epsilon = QUANTILE_ACCURACY);
    let (lo, hi) = clopper_pearson(5, 10, 0.95);
    assert_abs_diff_eq!(lo + hi, 1.0, epsilon = QUANTILE_ACCURACY);
    assert_abs_diff_eq!(lo, 0.187_086, epsilon = QUOTED_6_DECIMALS);
}

/// One gate run at `alpha` on data where the claim is exactly true.
type GateRun = fn(u64, f64) -> Verdict;

/// Mean of 100 draws of N(0, 1) against 0 (z-test, se `s/sqrt(n)`).
fn mean_gate(seed: u64, alpha: f64) -> Verdict {
    let x = normals(&mut rng(seed), 100, 0.0, 1.0);
    Gate::new("mean", alpha).check_equal(&mean_estimate(&x), 0.0)
}

/// `-ln<e^{-X}>` of 1000 draws of N(1, 0.5^2) against `1 - 0.125` (delta-method se).
fn exp_average_gate(seed: u64, alpha: f64) -> Verdict {
    let x = normals(&mut rng(seed), 1_000, 1.0, 0.5);
    Gate::new("exp average", alpha)
        .check_equal(&ExpAverage::from_samples(&x).free_energy_estimate(), 0.875)
}

/// FT slope (binomial fit) from 5000 + 5000 Gaussian samples (t = 2, b = 0.3, bin 0.05)
/// against t.
fn ft_slope_gate(seed: u64, alpha: f64) -> Verdict {
    let (f, r) = ft_gaussian_samples(&mut rng(seed), 5_000, 1.0, 2.0, 0.3);
    let fit = ft_binomial_fit(&f, &r, 0.05, FT_MIN_BIN_COUNT);
    Gate::new("FT slope", alpha).check_equal(&fit.slope_estimate(), 2.0)
}

/// The same FT slope by WLS on log counts: biased at these counts (bins selected on both
/// counts >= FT_MIN_BIN_COUNT), the negative control of the calibration.
fn ft_wls_slope_gate(seed: u64, alpha: f64) -> Verdict {
    let (f, r) = ft_gaussian_samples(&mut rng(seed), 5_000, 1.0, 2.0, 0.3);
    let fit = ft_fit(&ft_log_ratio(&f, &r, 0.05, FT_MIN_BIN_COUNT));
    Gate::new("FT slope (WLS)", alpha).check_equal(&fit.slope_estimate(), 2.0)
}

/// BAR from 500 + 500 Gaussian Crooks work values (dF = 1.5, s = 2) against dF.
fn bar_gate(seed: u64, alpha: f64) -> Verdict {
    let (wf, wr) = crooks_gaussian_work(&mut rng(seed), 500, 500, 1.5, 2.0);
    Gate::new("BAR", alpha).check_equal(&bar(&wf, &wr).estimate(), 1.5)
}

const GATES: [(&str, GateRun); 4] = [
    ("mean", mean_gate),
    ("exp average (sigma 0.5)", exp_average_gate),
    ("FT slope", ft_slope_gate),
    ("BAR", bar_gate),
];

/// Run every gate over seeds `0..n_seeds` where its claim is true, print the table of
/// false-alarm rates and check each against `alpha`. Returns `(gate, fails, inconclusive)`.
fn calibrate(
    gates: &[(&'static str, GateRun)],
    n_seeds: u64,
    alpha: f64,
) -> Vec<(&'static str, u64, u64)> {
    println!(
        "{:<26} {:>6} {:>8} {:>10} {:>20} {:>6}",
        "gate", "seeds", "alarms", "rate", "99.9% CP band", "alpha"
    );
    gates
        .iter()
        .map(|(name, run)| {
            let verdicts: Vec<Verdict> = (0..n_seeds).map(|s| run(s, alpha)).collect();
            let fails = verdicts.iter().filter(|v| v.is_fail()).count() as u64;
            let inconclusive = verdicts.iter().filter(|v| v.is_inconclusive()).count() as u64;
            let (lo, hi) = clopper_pearson(fails, n_seeds, CALIBRATION_CONFIDENCE);
            println!(
                "{name:<26} {n_seeds:>6} {fails:>8} {:>10.4} {:>20} {alpha:>6.4} (inconclusive {inconclusive})",
                fails as f64 / n_seeds as f64,
                format!("[{lo:.4}, {hi:.4}]")
            );
            (*name, fails, inconclusive)
        })
        .collect()
}

/// Assert the calibration: alpha inside the 99.9 % Clopper-Pearson interval of the observed
/// false-alarm count (a too-small error bar raises the rate, a too-large one lowers it), and
/// at most 1 % of runs inconclusive (the gates are meant to decide on these samples).
fn assert_calibrated(n_seeds: u64, alpha: f64) {
    for (name, fails, inconclusive) in calibrate(&GATES, n_seeds, alpha) {
        let (lo, hi) = clopper_pearson(fails, n_seeds, CALIBRATION_CONFIDENCE);
        assert!(
            lo <= alpha && alpha <= hi,
            "{name}: {fails}/{n_seeds} false alarms at alpha {alpha}"
        );
        assert!(
            inconclusive * 100 <= n_seeds,
            "{name}: {inconclusive}/{n_seeds} inconclusive"
        );
    }
}

/// Fast calibration: each gate (mean, exp average at sigma = 0.5, FT slope, BAR) over 400
/// seeds at alpha = CALIBRATION_ALPHA = 0.05 (20 expected false alarms); the 99.9 %
/// Clopper-Pearson band of the count must contain alpha. Detects an error bar off by
/// ~30 % (rate 0.05 -> 0.12 or 0.01). Negative controls: the same gates with the error
/// bar halved (a deliberately overconfident variant), and the FT slope by WLS on log counts
/// (biased at these counts), must be caught by the same band.
#[test]
fn calibration_fast() {
    assert_calibrated(400, CALIBRATION_ALPHA);
    // Halving se is the same as doubling z: a gate at alpha' with z_{1-alpha'/2} = z/2.
    let overconfident =
        2.0 * (1.0 - statrs_normal_cdf(0.5 * z_quantile(1.0 - CALIBRATION_ALPHA / 2.0)));
    let mut controls = calibrate(&GATES, 400, overconfident);
    controls.extend(calibrate(
        &[("FT slope (WLS)", ft_wls_slope_gate)],
        400,
        CALIBRATION_ALPHA,
    ));
    for (name, fails, _) in controls {
        let (lo, _) = clopper_pearson(fails, 400, CALIBRATION_CONFIDENCE);
        assert!(
            lo > CALIBRATION_ALPHA,
            "control: halved error bar of {name} not caught ({fails}/400)"
        );
    }
}

fn statrs_normal_cdf(z: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    Normal::new(0.0, 1.0).expect("standard normal").cdf(z)
}

/// Full calibration over 2000 seeds (band about 0.036-0.069 at alpha = 0.05): detects an
/// error bar off by ~15 %.
#[test]
#[ignore = "calibration: runs each gate over 2000 seeds; run with cargo test --release -- --ignored calibration"]
fn calibration_full() {
    assert_calibrated(2_000, CALIBRATION_ALPHA);
}
