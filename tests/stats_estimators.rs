//! Estimators of `noneq::stats` checked against exactly known answers.
//!
//! Every statistical check goes through `Gate` at `DEFAULT_ALPHA` (two-sided threshold
//! `z = 3.29`); each doc comment names the estimator, its error estimate and the violation
//! the check detects, and each gate has a negative control on a deliberately wrong variant.

mod stats_support;

use std::f64::consts::TAU;

use approx::{assert_abs_diff_eq, assert_relative_eq};
use noneq::identities::{omega_weighted, ExponentSign};
use noneq::stats::bar::bar;
use noneq::stats::exp_average::{
    bootstrap_free_energy, hill_tail_index, log_sum_exp, ExpAccumulator, ExpAverage, NO_ERROR_BAR,
    REMEDY,
};
use noneq::stats::gate::{min_detectable_violation, Gate};
use noneq::stats::histogram::{ft_binomial_fit, ft_fit, ft_log_ratio, weighted_line_fit};
use noneq::stats::ratio::{correlation_function, covariance, ratio_of_means};
use noneq::stats::summary::{autocorr_time, blocking, mean, variance, Moments};
use noneq::stats::tail::{TailMoments, TopK};
use noneq::stats::tolerances::{
    BAR_MAX_BISECTION_STEPS, BAR_ROOT_TOLERANCE, DEFAULT_ALPHA, FIT_NEWTON_TOLERANCE,
    FT_MIN_BIN_COUNT, SOKAL_WINDOW_C,
};
use noneq::stats::Estimate;
use rstest::rstest;
use stats_support::{bivariate_normal, crooks_gaussian_work, ft_gaussian_samples, normals, rng};

/// Power at which negative controls shift a claim: a correct gate fails such a claim with
/// probability 0.999, so a negative control that passes means the gate is blind.
const CONTROL_POWER: f64 = 0.999;

/// AR(1) series `x_t = phi x_{t-1} + sqrt(1 - phi^2) e_t`, stationary with unit variance,
/// `rho(t) = phi^t`, `tau_int = (1 + phi) / (2 (1 - phi))`.
fn ar1(seed: u64, n: usize, phi: f64) -> Vec<f64> {
    let e = normals(&mut rng(seed), n, 0.0, (1.0 - phi * phi).sqrt());
    let mut x = Vec::with_capacity(n);
    let mut prev = e[0] / (1.0 - phi * phi).sqrt();
    for (t, et) in e.iter().enumerate() {
        if t > 0 {
            prev = phi * prev + et;
        }
        x.push(prev);
    }
    x
}

/// Exact variance of the mean of `n` values of the unit-variance AR(1) series.
fn ar1_var_of_mean(n: usize, phi: f64) -> f64 {
    let nf = n as f64;
    ((1.0 + phi) / (1.0 - phi)
        - 2.0 * phi * (1.0 - phi.powi(n as i32)) / (nf * (1.0 - phi).powi(2)))
        / nf
}

/// Blocking (Flyvbjerg-Petersen, Lee-Needs-Towler level choice) on AR(1) series of length
/// 2^17. Estimator: blocked standard error at the chosen level; its error:
/// `se / sqrt(2 (n_b - 1))`; gate alpha = 1e-3 against the exact standard error of the
/// mean; detects a blocked error off by more than ~4.6 of its own errors (about 20 % at
/// phi = 0.9); likewise `tau_int = (se/se_1)^2/2` (error: twice the relative error of se)
/// against `(1+phi)/(2(1-phi))`, and `estimate()` carries `n_eff = n/(2 tau_int)`.
/// Negative control: the naive `s/sqrt(n)` error of the correlated series.
#[rstest]
#[case::independent(0.0, 101, false)]
#[case::correlated(0.9, 102, true)]
fn blocking_recovers_ar1_standard_error(
    #[case] phi: f64,
    #[case] seed: u64,
    #[case] naive_is_wrong: bool,
) {
    let n = 1 << 17;
    let x = ar1(seed, n, phi);
    let b = blocking(&x);
    assert!(b.converged, "blocking did not converge: {b:?}");
    let exact = ar1_var_of_mean(n, phi).sqrt();
    let chosen = &b.levels[b.chosen];
    let gate = Gate::new(format!("blocked se, AR(1) phi = {phi}"), DEFAULT_ALPHA);
    let blocked = Estimate::new(b.std_error, chosen.std_error_error, chosen.n_blocks as f64);
    println!("{}", gate.check_equal(&blocked, exact));
    println!(
        "tau_int(blocking) = {:.3}, exact {:.3}",
        b.tau_int,
        (1.0 + phi) / (2.0 * (1.0 - phi))
    );
    gate.check_equal(&blocked, exact).assert_pass();
    // tau_int = (se/se_1)^2 / 2 carries twice the relative error of se.
    let tau = Estimate::new(
        b.tau_int,
        2.0 * b.tau_int * chosen.std_error_error / b.std_error,
        chosen.n_blocks as f64,
    );
    let tau_gate = Gate::new(format!("blocked tau_int, AR(1) phi = {phi}"), DEFAULT_ALPHA);
    tau_gate
        .check_equal(&tau, (1.0 + phi) / (2.0 * (1.0 - phi)))
        .assert_pass();
    assert_eq!(
        b.estimate(),
        Estimate::new(b.mean, b.std_error, n as f64 / (2.0 * b.tau_int))
    );
    let naive = Estimate::new(b.levels[0].std_error, b.levels[0].std_error_error, n as f64);
    let v = gate.check_equal(&naive, exact);
    println!("naive: {v}");
    if naive_is_wrong {
        v.assert_fail();
    } else {
        v.assert_pass();
    }
}

/// Blocking on a deterministic Haar series with exactly known level errors: `x_i = c_0
/// h_0(i) + c_5 h_5(i)`, `n = 2^12`, where `h_j(i) = (-1)^{floor(i / 2^j)}` alternates in
/// runs of `2^j`. Averaging pairs removes `h_j` at level `j + 1` and keeps it intact below,
/// so level `L` (block size `B = 2^L`, `n_L = n/B` blocks, mean 0) has
/// `se_L^2 = (sum_{j >= L} c_j^2)/(n_L - 1)`. With `c_0^2 = 19 c_5^2` (`rho = c_5^2 /
/// (c_0^2 + c_5^2) = 1/20`) and `(se_L/se_1)^4 = (rho B (n - 1)/(n - B))^2` for `1 <= L <= 5`,
/// the Lee-Needs-Towler criterion `B^3 > 2 n (se_B/se_1)^4`, i.e. `B > 2 n rho^2 ((n -
/// 1)/(n - B))^2`, first holds at `B = 32` (`2 n rho^2 = 20.5`), which has 128 >= 32 blocks:
/// converged, `tau_int = (se_5/se_1)^2/2 = rho 32 (n - 1)/(n - 32)/2`. A criterion with `n`
/// in place of `2 n` (threshold 10.2) would stop at `B = 16`. Tolerance [`MERGE_ROUNDING`].
#[test]
fn blocking_levels_of_a_haar_series() {
    let n = 1usize << 12;
    let (c0, c5) = (19f64.sqrt(), 1.0);
    let h = |j: u32, i: usize| {
        if (i >> j).is_multiple_of(2) {
            1.0
        } else {
            -1.0
        }
    };
    let x: Vec<f64> = (0..n).map(|i| c0 * h(0, i) + c5 * h(5, i)).collect();
    let b = blocking(&x);
    assert_eq!(b.levels.len(), 12);
    for (level, l) in b.levels.iter().enumerate() {
        let power = if level == 0 {
            c0 * c0 + c5 * c5
        } else if level <= 5 {
            c5 * c5
        } else {
            0.0
        };
        let n_l = (n >> level) as f64;
        assert_eq!((l.block_size, l.n_blocks), (1 << level, n >> level));
        assert_abs_diff_eq!(
            l.std_error,
            (power / (n_l - 1.0)).sqrt(),
            epsilon = MERGE_ROUNDING
        );
    }
    assert_eq!((b.chosen, b.converged), (5, true));
    let nf = n as f64;
    assert_relative_eq!(
        b.tau_int,
        0.5 * 0.05 * 32.0 * (nf - 1.0) / (nf - 32.0),
        max_relative = MERGE_ROUNDING
    );
}

/// Sokal-window `tau_int` on AR(1). Estimator: `1/2 + sum_{t<=M} rho(t)` with
/// `M >= c tau_int`, c = SOKAL_WINDOW_C; error: Madras-Sokal `tau sqrt(2(2M+1)/n)`;
/// alpha = 1e-3 against the exact `(1+phi)/(2(1-phi))`; detects a relative error in tau of
/// ~4.6 sqrt(2(2M+1)/n) (about 18 % at phi = 0.9, n = 2^17). Negative control: a window
/// constant c = 0.5 truncates the sum and must fail.
#[rstest]
#[case::phi_0_5(0.5, 201)]
#[case::phi_0_9(0.9, 202)]
fn sokal_tau_int_matches_ar1(#[case] phi: f64, #[case] seed: u64) {
    let n = 1 << 17;
    let x = ar1(seed, n, phi);
    let exact = (1.0 + phi) / (2.0 * (1.0 - phi));
    let gate = Gate::new(format!("tau_int, AR(1) phi = {phi}"), DEFAULT_ALPHA);
    let as_estimate = |c: f64| {
        let a = autocorr_time(&x, c);
        assert!(a.converged, "window did not converge: {a:?}");
        let madras_sokal = a.tau_int * (2.0 * (2 * a.window + 1) as f64 / n as f64).sqrt();
        assert_relative_eq!(a.std_error, madras_sokal, max_relative = MERGE_ROUNDING);
        Estimate::new(a.tau_int, a.std_error, n as f64 / (2.0 * a.tau_int))
    };
    let good = gate.check_equal(&as_estimate(SOKAL_WINDOW_C), exact);
    let short = gate.check_equal(&as_estimate(0.5), exact);
    println!("{good}\nwindow c = 0.5: {short}");
    good.assert_pass();
    short.assert_fail();
}

/// Relative tolerance of a Welford/Chan accumulator against the two-pass mean and variance,
/// or against itself merged in another order. Each push or merge rounds the mean and `M2`
/// at relative `eps = 2.2e-16`; the roundings of `n` pushes add like a random walk to
/// `~ sqrt(n) eps`, 4e-14 at `n = 3 10^4` (the worst case `n eps`, 7e-12, needs every
/// rounding in one direction). 1e-12 is 25 times the typical error, while a wrong term in
/// an update or merge (e.g. the between-group term of the merge) shows at >= 1e-3.
const MERGE_ROUNDING: f64 = 1e-12;

/// Numerical (not statistical) check of the Welford/Chan accumulator: agreement with the
/// two-pass mean and variance, associativity of `merge` and bitwise determinism of
/// `from_chunks`, to [`MERGE_ROUNDING`]. Negative control: dropping the
/// between-group term `delta^2 n_a n_b / n` of the merge gives a visibly wrong variance.
#[test]
fn moments_merge_is_exact_up_to_rounding() {
    let x = normals(&mut rng(301), 30_000, 1.0e3, 2.0);
    let push_all = |s: &[f64]| {
        let mut m = Moments::new();
        s.iter().for_each(|&v| m.push(v));
        m
    };
    let (a, b, c) = (
        push_all(&x[..7_000]),
        push_all(&x[7_000..19_000]),
        push_all(&x[19_000..]),
    );
    let left = a.merge(&b).merge(&c);
    let right = a.merge(&b.merge(&c));
    let rel = |p: f64, q: f64| ((p - q) / q).abs();
    assert_relative_eq!(left.mean(), mean(&x), max_relative = MERGE_ROUNDING);
    assert_relative_eq!(left.variance(), variance(&x), max_relative = MERGE_ROUNDING);
    assert_relative_eq!(
        left.variance(),
        right.variance(),
        max_relative = MERGE_ROUNDING
    );
    assert_relative_eq!(left.mean(), right.mean(), max_relative = MERGE_ROUNDING);
    assert_eq!(left.count(), 30_000);
    assert_eq!(a.merge(&Moments::new()), a);
    assert_eq!(Moments::new().merge(&a), a);
    let chunked = Moments::from_chunks(&x, 1_000);
    let sequential = x
        .chunks(1_000)
        .map(push_all)
        .fold(Moments::new(), |acc, m| acc.merge(&m));
    assert_eq!(
        chunked, sequential,
        "from_chunks must not depend on threads"
    );
    let pooled_within =
        (a.variance() * 6_999.0 + b.variance() * 11_999.0 + c.variance() * 10_999.0) / 29_999.0;
    let offsets = normals(&mut rng(302), 3, 0.0, 1.0);
    let shifted: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, v)| v + offsets[usize::from(i >= 7_000) + usize::from(i >= 19_000)])
        .collect();
    let m = Moments::from_chunks(&shifted, 1_000);
    assert_relative_eq!(
        m.variance(),
        variance(&shifted),
        max_relative = MERGE_ROUNDING
    );
    assert!(
        rel(pooled_within, variance(&shifted)) > 1e-3,
        "control: ignoring the between-group term must change the variance"
    );
}

/// Merge accumulators pairwise, level by level (`(0 1) (2 3) ...`, an odd last one carried
/// up): the fixed reduction tree of the ensemble runner.
fn merge_tree<T: Clone>(mut level: Vec<T>, merge: impl Fn(&T, &T) -> T) -> T {
    while level.len() > 1 {
        level = level
            .chunks(2)
            .map(|p| match p {
                [a, b] => merge(a, b),
                [a] => a.clone(),
                _ => unreachable!("chunks of 2"),
            })
            .collect();
    }
    level.pop().expect("at least one accumulator")
}

/// Worst-case relative difference between two evaluations of a sum of `n` positive terms
/// by [`ExpAccumulator`] in different orders (sequential pushes vs chunks merged along a
/// tree). Each evaluation is within `(n - 1) eps` of the exact sum (Higham's bound for
/// recursive summation of positive terms, first order), and each term is within
/// `R eps` of exact, where `R` bounds the rescalings `e^{m_old - m_new}` it passes through
/// (one per new running maximum, about `ln n` for i.i.d. samples, plus one per tree level;
/// `R = 64` is ample for `n <= 10^5`), so the two evaluations differ by at most
/// `2 (n - 1 + R) eps`. Typical differences are `~ sqrt(n) eps`, 100 times smaller.
fn sum_order_tolerance(n: usize) -> f64 {
    const RESCALINGS: f64 = 64.0;
    2.0 * (n as f64 - 1.0 + RESCALINGS) * f64::EPSILON
}

/// Two [`ExpAverage`]s that differ only by the summation order of their sums `s_*`, each
/// relatively within `delta` (see [`sum_order_tolerance`]): `log_mean = ln s_u - ln s_r +
/// shifts` to `2 delta` absolute; `n_eff = s^2/s_2` to `3 delta` relative; a relative
/// variance `v = (n s_2/s^2 - 1) n/(n-1)` to `3 delta n/n_eff` absolute (`n s_2/s^2 <=
/// n/n_eff` for `u` and `r`, and `|1 + c_ur| <= n/n_eff` by Cauchy-Schwarz), so the bias
/// `(v_u - v_r)/2n` to `3 delta/n_eff` and `se = sqrt((v_u + v_r - 2 c_ur)/n)` to
/// `6 delta/(n_eff se^2)` relative; the tail index exactly (no arithmetic on the top list).
fn assert_exp_average_eq(a: &ExpAverage, b: &ExpAverage, delta: f64) {
    assert_eq!(a.n, b.n);
    assert_eq!(a.tail, b.tail, "top-k tail must be exact");
    assert_abs_diff_eq!(a.log_mean, b.log_mean, epsilon = 2.0 * delta);
    assert_abs_diff_eq!(a.free_energy, b.free_energy, epsilon = 2.0 * delta);
    assert_relative_eq!(a.n_eff, b.n_eff, max_relative = 3.0 * delta);
    assert_abs_diff_eq!(a.bias, b.bias, epsilon = 3.0 * delta / b.n_eff);
    let se2 = b.delta_std_error.powi(2);
    assert_relative_eq!(
        a.delta_std_error,
        b.delta_std_error,
        max_relative = 6.0 * delta / (b.n_eff * se2)
    );
}

/// Numerical check of the streaming exponential average on weights `e^{-X}` with `X`
/// near -800 (each weight overflows f64), n = 10^4: plain (`X ~ N(-800, 1)`), reweighted
/// with `ln r ~ N(17, 0.5^2)` independent of `X ~ N(-800, 0.5^2)` (the `u` weights are the
/// heavier), and with `ln r ~ N(17, 1)`, `X = -800 + 0.8 (ln r - 17) + 0.3 Z` (so `ln u =
/// ln r - X` has variance 0.13 and the `r` weights are the heavier: their Kish size and
/// tail index are the ones reported). Chunks of 937 samples pushed, then merged along the pairwise tree, equal the
/// sequential [`ExpAverage::from_samples`] / [`ExpAverage::reweighted`] within the
/// summation-order tolerance (`assert_exp_average_eq`), and the tail exactly equals
/// [`hill_tail_index`] of the full sample (of `u`, or of `r` if heavier); merging is
/// bitwise reproducible and commutative; the finished values equal the two-pass formulas of
/// the module doc to the same tolerance. Negative control: the naive
/// `ln(mean(exp(-X)))` overflows.
#[rstest]
#[case::plain(None, 401)]
#[case::reweighted(Some((0.5, 0.0)), 402)]
#[case::r_heavier(Some((1.0, 0.8)), 407)]
fn exp_accumulator_streams_like_from_samples(#[case] tilt: Option<(f64, f64)>, #[case] seed: u64) {
    let n = 10_000;
    let mut g = rng(seed);
    let z = normals(&mut g, n, 0.0, 1.0);
    let reweight = tilt.is_some();
    let (log_r, x): (Vec<f64>, Vec<f64>) = match tilt {
        None => (vec![0.0; n], z.iter().map(|z| -800.0 + z).collect()),
        Some((sd, c)) => {
            let lr = normals(&mut g, n, 17.0, sd);
            let noise = (1.0 - c * c).sqrt() * 0.5;
            let x = lr
                .iter()
                .zip(&z)
                .map(|(l, z)| -800.0 + c * (l - 17.0) + noise * z)
                .collect();
            (lr, x)
        }
    };
    let batch = if reweight {
        ExpAverage::reweighted(&x, &log_r)
    } else {
        ExpAverage::from_samples(&x)
    };
    let leaves: Vec<ExpAccumulator> = x
        .chunks(937)
        .zip(log_r.chunks(937))
        .map(|(xc, rc)| {
            let mut acc = ExpAccumulator::new(n as u64);
            for (&xi, &ri) in xc.iter().zip(rc) {
                if reweight {
                    acc.push_reweighted(xi, ri);
                } else {
                    acc.push(xi);
                }
            }
            acc
        })
        .collect();
    let tree = merge_tree(leaves.clone(), ExpAccumulator::merge);
    assert_eq!(tree.count(), n as u64);
    assert_eq!(
        tree,
        merge_tree(leaves.clone(), ExpAccumulator::merge),
        "merge must be deterministic"
    );
    assert_eq!(leaves[0].merge(&leaves[1]), leaves[1].merge(&leaves[0]));
    let empty = ExpAccumulator::new(n as u64);
    assert_eq!(leaves[0].merge(&empty), leaves[0]);
    assert_eq!(empty.merge(&leaves[0]), leaves[0]);
    let streamed = tree.finish();
    let delta = sum_order_tolerance(n);
    println!("streamed {streamed}\nbatch    {batch}\ntolerance delta = {delta:.2e}");
    assert_exp_average_eq(&streamed, &batch, delta);

    let log_u: Vec<f64> = x.iter().zip(&log_r).map(|(xi, ri)| ri - xi).collect();
    let (tu, tr) = (hill_tail_index(&log_u), hill_tail_index(&log_r));
    assert_eq!(streamed.tail, if tr.alpha < tu.alpha { tr } else { tu });
    assert_eq!(streamed.tail.k, 100);

    // Two-pass formulas of the module doc, from scaled weights.
    let scaled = |l: &[f64]| -> Vec<f64> {
        let m = l.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        l.iter().map(|v| (v - m).exp()).collect()
    };
    let (u, r) = (scaled(&log_u), scaled(&log_r));
    let (ubar, rbar) = (mean(&u), mean(&r));
    let nf = n as f64;
    let rel = |a: &[f64], am: f64, b: &[f64], bm: f64| {
        a.iter()
            .zip(b)
            .map(|(p, q)| (p / am - 1.0) * (q / bm - 1.0))
            .sum::<f64>()
            / (nf - 1.0)
    };
    let (vu, vr, cur) = (
        rel(&u, ubar, &u, ubar),
        rel(&r, rbar, &r, rbar),
        rel(&u, ubar, &r, rbar),
    );
    let kish = |w: &[f64]| w.iter().sum::<f64>().powi(2) / w.iter().map(|v| v * v).sum::<f64>();
    assert_eq!(
        tilt.is_some_and(|(_, c)| c > 0.0),
        kish(&r) < kish(&u),
        "the r_heavier case (only) must have the smaller Kish size in r"
    );
    let two_pass = ExpAverage {
        n,
        log_mean: log_sum_exp(&log_u) - log_sum_exp(&log_r),
        free_energy: -(log_sum_exp(&log_u) - log_sum_exp(&log_r)),
        bias: (vu - vr) / (2.0 * nf),
        delta_std_error: ((vu + vr - 2.0 * cur) / nf).sqrt(),
        n_eff: kish(&u).min(kish(&r)),
        tail: streamed.tail,
    };
    assert_exp_average_eq(&batch, &two_pass, delta);

    let naive = (x.iter().map(|v| (-v).exp()).sum::<f64>() / nf).ln();
    assert!(
        !naive.is_finite(),
        "control: the naive sum must overflow, got {naive}"
    );
}

/// Constant samples `X_i = 0.7`, where every statistic is known exactly: `<e^{-X}> =
/// e^{-0.7}`, `F = 0.7`, zero bias and error, `n_eff = n`, and an infinite tail index
/// (the `k + 1` largest weights are equal); reweighting by a constant `ln p/q` changes
/// nothing. Tolerance: `log_mean = (m_u + ln s_u) - (m_r + ln s_r)` with `s_u = s_r = n`
/// exactly (sums of ones) rounds twice at magnitude `<= |m| + ln n` (`eps/2` relative
/// each) and once in `ln n`, so it is within `2 eps (|m| + 1 + ln n)` of `-0.7`; the
/// relative error of `value()` is that plus `exp`'s own ulp.
#[test]
fn exp_average_of_constant_samples_is_exact() {
    let x = vec![0.7; 500];
    let tolerance = 2.0 * f64::EPSILON * (3.7 + 1.0 + 500f64.ln());
    for ea in [
        ExpAverage::from_samples(&x),
        ExpAverage::reweighted(&x, &vec![-3.0; 500]),
    ] {
        assert_eq!(ea.n, 500);
        assert_abs_diff_eq!(ea.log_mean, -0.7, epsilon = tolerance);
        assert_eq!(ea.free_energy, -ea.log_mean);
        assert_relative_eq!(
            ea.value(),
            (-0.7f64).exp(),
            max_relative = tolerance + f64::EPSILON
        );
        assert_eq!((ea.bias, ea.delta_std_error, ea.n_eff), (0.0, 0.0, 500.0));
        assert_eq!(ea.tail.alpha, f64::INFINITY);
        assert_eq!(ea.std_error(), Some(0.0));
    }
}

/// A stream that ends short of its plan (2500 of 10^4 samples) takes the Hill `k` from its
/// actual count (50, not the planned 100; the top list holds 101 >= 51 values) and equals
/// the batch estimator of those samples bitwise (same pushes; only the list capacity
/// differs). Pushing more than planned is refused.
#[test]
fn exp_accumulator_short_of_plan_recomputes_k() {
    let x = normals(&mut rng(403), 2_500, 0.0, 1.0);
    let mut acc = ExpAccumulator::new(10_000);
    x.iter().for_each(|&v| acc.push(v));
    assert_eq!((acc.count(), acc.planned()), (2_500, 10_000));
    let short = acc.finish();
    assert_eq!(short, ExpAverage::from_samples(&x));
    assert_eq!(short.tail.k, 50);
    let neg: Vec<f64> = x.iter().map(|v| -v).collect();
    assert_eq!(short.tail, hill_tail_index(&neg));
    let overfull = std::panic::catch_unwind(|| {
        let mut a = ExpAccumulator::new(3);
        (0..4).for_each(|i| a.push(f64::from(i)));
    });
    assert!(overfull.is_err(), "a push past the plan must panic");
}

/// The bounded top list behind the Hill index: capacity `hill_k(n) + 1` (101 at n = 10^4,
/// `floor(sqrt(n)) = 100`; `HILL_MIN_TAIL + 1 = 11` below n = 121), and after pushes and
/// merges it holds the largest values of the whole stream, in descending order, bit for bit.
#[test]
fn top_k_holds_the_largest_values() {
    assert_eq!(TopK::for_hill(10_000).capacity(), 101);
    assert_eq!(TopK::for_hill(100).capacity(), 11);
    let x = normals(&mut rng(408), 10_000, 0.0, 1.0);
    let push = |s: &[f64]| {
        let mut t = TopK::for_hill(10_000);
        s.iter().for_each(|&v| t.push(v));
        t
    };
    let top = push(&x[..4_000]).merge(&push(&x[4_000..]));
    let mut sorted = x.clone();
    sorted.sort_unstable_by(|a, b| b.total_cmp(a));
    assert_eq!(top.values(), &sorted[..101]);
    assert_eq!(top.count(), 10_000);
    assert_eq!(top.hill(), hill_tail_index(&x));
}

/// Serialization round trip (serde_json, as shards are written): an empty accumulator
/// (running maxima `-inf`), one holding a zero weight (`X = +inf`, `ln u = -inf` in the top
/// list) and one mid-stream come back equal, finish to the same bits and keep merging.
/// Negative control: plain serde_json writes `-inf` as `null` and cannot read it back.
#[test]
fn exp_accumulator_and_tail_moments_serialize_losslessly() {
    let x = normals(&mut rng(404), 1_000, 0.3, 1.0);
    let mut mid = ExpAccumulator::new(2_000);
    x.iter().for_each(|&v| mid.push_reweighted(v, 0.1 * v));
    let mut zero = ExpAccumulator::new(2_000);
    zero.push(f64::INFINITY);
    for acc in [ExpAccumulator::new(2_000), zero, mid.clone()] {
        let text = serde_json::to_string(&acc).expect("serialize");
        let back: ExpAccumulator = serde_json::from_str(&text).expect("deserialize");
        assert_eq!(back, acc, "{text}");
        assert_eq!(back.merge(&mid), acc.merge(&mid));
    }
    let back: ExpAccumulator =
        serde_json::from_str(&serde_json::to_string(&mid).expect("serialize")).expect("read");
    assert_eq!(back.finish(), mid.finish());

    let mut tm = TailMoments::new(2_000);
    tm.push(0.0);
    x.iter().for_each(|&v| tm.push(v));
    let back: TailMoments =
        serde_json::from_str(&serde_json::to_string(&tm).expect("serialize")).expect("read");
    assert_eq!(back, tm);
    assert_eq!(back.estimate(), tm.estimate());

    let plain = serde_json::to_string(&[f64::NEG_INFINITY]).expect("serialize");
    assert_eq!(plain, "[null]");
    assert!(
        serde_json::from_str::<Vec<f64>>(&plain).is_err(),
        "control: -inf does not survive plain serde_json"
    );
}

/// The streaming omega-weighted estimator: `v = Omega e^{-int Omega}` with `Omega ~
/// N(0.5, 1)` and `int Omega ~ N(0, s^2)`. [`TailMoments`] over chunks of 611 merged along
/// the tree equals [`omega_weighted`] (sequential): the tail of `ln |v|` exactly (equal to
/// [`hill_tail_index`] of all of them), mean and error within the Chan-merge rounding
/// (tolerance `MERGE_ROUNDING`, as in `moments_merge_is_exact_up_to_rounding`). At s = 0.3
/// the second moment is finite (tail index printed) and the error finite; at s = 3 the
/// weights `e^{-int Omega}` are log-normal with `Var = 9` and the Hill index falls below
/// 2: infinite error with the NO_ERROR_BAR note, the gate Inconclusive.
#[rstest]
#[case::light(0.3, 405, true)]
#[case::heavy(3.0, 406, false)]
fn tail_moments_stream_like_omega_weighted(
    #[case] s: f64,
    #[case] seed: u64,
    #[case] finite: bool,
) {
    let n = 10_000;
    let mut g = rng(seed);
    let omega = normals(&mut g, n, 0.5, 1.0);
    let integral = normals(&mut g, n, 0.0, s);
    let v: Vec<f64> = omega
        .iter()
        .zip(&integral)
        .map(|(o, x)| o * (-x).exp())
        .collect();
    let batch = omega_weighted(&omega, &integral, ExponentSign::Minus);
    let leaves: Vec<TailMoments> = v
        .chunks(611)
        .map(|c| {
            let mut t = TailMoments::new(n as u64);
            c.iter().for_each(|&vi| t.push(vi));
            t
        })
        .collect();
    let tree = merge_tree(leaves, TailMoments::merge);
    assert_eq!((tree.count(), tree.planned()), (n as u64, n as u64));
    assert_eq!(tree.moments().count(), n as u64);
    assert_relative_eq!(
        tree.moments().mean(),
        mean(&v),
        max_relative = MERGE_ROUNDING
    );
    let log_abs: Vec<f64> = v.iter().map(|vi| vi.abs().ln()).collect();
    assert_eq!(tree.tail(), hill_tail_index(&log_abs));
    let est = tree.estimate_named("|Omega e^(-+int Omega)|");
    println!(
        "s = {s}: tail {:?}
  streamed {est:?}
  batch {batch:?}",
        tree.tail()
    );
    assert_relative_eq!(est.value, batch.value, max_relative = MERGE_ROUNDING);
    assert_eq!(est.n_eff, batch.n_eff);
    assert_eq!(est.note, batch.note);
    assert_eq!(tree.tail().second_moment_finite(), finite);
    let verdict = Gate::new(format!("omega weighted, s = {s}"), DEFAULT_ALPHA)
        .check_equal(&batch, batch.value);
    if finite {
        assert_relative_eq!(
            est.std_error,
            batch.std_error,
            max_relative = MERGE_ROUNDING
        );
        verdict.assert_pass();
    } else {
        assert!(est.std_error.is_infinite() && batch.std_error.is_infinite());
        assert!(batch
            .note
            .as_deref()
            .is_some_and(|t| t.contains(NO_ERROR_BAR)));
        assert!(verdict.is_inconclusive(), "{verdict}");
    }
}

/// Expected behaviour of the exponential average at one sigma.
#[derive(Debug, Clone, Copy)]
enum ExpCase {
    /// Finite second moment in the sampled range: the gate must pass at the truth.
    Decides,
    /// Weights too heavy for the sample: the result must carry no error bar.
    NoErrorBar,
}

/// `<e^{-X}>` for `X ~ N(1, sigma^2)`, n = 10^4: exactly `-ln<e^{-X}> = 1 - sigma^2/2`.
/// Estimator: `-ln mean(e^{-X})` (log-sum-exp); error: delta method
/// `sqrt(Var(w)/(n wbar^2))` when the Hill tail index of `w` exceeds 2; alpha = 1e-3.
/// Where it decides (sigma <= 1) it must pass at the truth and fail the wrong claim
/// `F = <X>` (no fluctuation correction, a violation of sigma^2/2 >= 24 se); the
/// bootstrap (400 resamples, explicit seed) must agree with the delta method and its
/// 99.9 % percentile interval must contain the truth; Kish `n_eff/n` must be near its
/// limit `e^{-sigma^2}`. Where it does not (sigma >= 2) it must say so (no error bar,
/// remedy text, gate Inconclusive) rather than claim a tight bar; the printed bias shows
/// why.
#[rstest]
#[case::sigma_0_5(0.5, 501, ExpCase::Decides)]
#[case::sigma_1(1.0, 502, ExpCase::Decides)]
#[case::sigma_2(2.0, 503, ExpCase::NoErrorBar)]
#[case::sigma_3(3.0, 504, ExpCase::NoErrorBar)]
#[case::sigma_4(4.0, 505, ExpCase::NoErrorBar)]
fn exp_average_of_gaussian(#[case] sigma: f64, #[case] seed: u64, #[case] expect: ExpCase) {
    /// Relative agreement required between bootstrap and delta-method errors and between
    /// Kish n_eff/n and e^{-sigma^2}: both sides estimate the same quantity, each with a
    /// sampling error of a few percent at n = 10^4 (sigma <= 1); 25 % is far outside that.
    const AGREEMENT: f64 = 0.25;
    let (mu, n) = (1.0, 10_000);
    let truth = mu - 0.5 * sigma * sigma;
    let x = normals(&mut rng(seed), n, mu, sigma);
    let ea = ExpAverage::from_samples(&x);
    let gate = Gate::new(format!("-ln<e^-X>, sigma = {sigma}"), DEFAULT_ALPHA);
    let verdict = gate.check_equal(&ea.free_energy_estimate(), truth);
    println!(
        "sigma {sigma}: F_hat - truth = {:+.4}, naive delta se {:.4}, bias estimate {:+.2e}, n_eff/n {:.2e} (limit {:.2e})\n  {ea}\n  {verdict}",
        ea.free_energy - truth,
        ea.delta_std_error,
        ea.bias,
        ea.n_eff / n as f64,
        (-sigma * sigma).exp()
    );
    match expect {
        ExpCase::Decides => {
            verdict.assert_pass();
            let text = ea.to_string();
            for part in [
                format!("-ln<e^-X> = {:.6}", ea.free_energy),
                format!("n = {n}, n_eff = {:.1}", ea.n_eff),
                format!("(k = {})", ea.tail.k),
                format!("std error {:.6}", ea.delta_std_error),
            ] {
                assert!(text.contains(&part), "missing {part:?} in {text}");
            }
            gate.check_equal(&ea.free_energy_estimate(), mu)
                .assert_fail();
            let boot = bootstrap_free_energy(&x, 400, 0.999, seed);
            assert_eq!(
                boot,
                bootstrap_free_energy(&x, 400, 0.999, seed),
                "bootstrap must be deterministic"
            );
            assert!(
                (boot.std_error / ea.delta_std_error - 1.0).abs() < AGREEMENT,
                "bootstrap {boot:?} vs delta {}",
                ea.delta_std_error
            );
            assert!(
                boot.lower < truth && truth < boot.upper,
                "{boot:?} excludes {truth}"
            );
            let kish_ratio = ea.n_eff / n as f64 / (-sigma * sigma).exp();
            assert!(
                (kish_ratio - 1.0).abs() < AGREEMENT,
                "n_eff/n off its limit by {kish_ratio}"
            );
        }
        ExpCase::NoErrorBar => {
            assert!(verdict.is_inconclusive(), "{verdict}");
            assert_eq!(ea.std_error(), None);
            let text = ea.to_string();
            assert!(
                text.contains(NO_ERROR_BAR) && text.contains(REMEDY) && !text.contains("std error"),
                "{text}"
            );
        }
    }
}

/// Importance sampling at sigma = 3, where the plain estimator has no error bar. Samples
/// from the tilted, broadened ensemble `q = N(mu - sigma^2/2, (1.5 sigma)^2)` reweighted
/// by `ln p/q` (given up to an arbitrary constant, here +17). Estimator: self-normalised
/// `-ln( sum r e^{-X} / sum r )`; error: delta method for the ratio (asymptotic relative
/// variance 4.3 per sample, vs 8100 for plain sampling); alpha = 1e-3 against
/// `mu - sigma^2/2`. Negative control: log-weights of a mis-specified tilt (mean shift
/// 0.4 sigma^2 instead of 0.5 sigma^2) reweight to a different target, off by 0.4.
#[rstest]
#[case::sigma_3(3.0, 601)]
fn importance_sampling_recovers_gaussian_answer(#[case] sigma: f64, #[case] seed: u64) {
    let (mu, n) = (1.0, 10_000);
    let truth = mu - 0.5 * sigma * sigma;
    let (c, tau) = (mu - 0.5 * sigma * sigma, 1.5 * sigma);
    let log_normal = |x: f64, m: f64, s: f64| -(x - m).powi(2) / (2.0 * s * s) - s.ln();
    let x = normals(&mut rng(seed), n, c, tau);
    let log_w = |shift: f64| -> Vec<f64> {
        x.iter()
            .map(|&xi| {
                log_normal(xi, mu, sigma) - log_normal(xi, mu - shift * sigma * sigma, tau) + 17.0
            })
            .collect()
    };
    let gate = Gate::new(
        format!("reweighted -ln<e^-X>, sigma = {sigma}"),
        DEFAULT_ALPHA,
    );
    let is = ExpAverage::reweighted(&x, &log_w(0.5));
    let good = gate.check_equal(&is.free_energy_estimate(), truth);
    let plain = ExpAverage::from_samples(&normals(&mut rng(seed + 1), n, mu, sigma));
    let plain_v = gate.check_equal(&plain.free_energy_estimate(), truth);
    let wrong = gate.check_equal(
        &ExpAverage::reweighted(&x, &log_w(0.4)).free_energy_estimate(),
        truth,
    );
    println!("IS: {is}\n  {good}\nplain: {plain}\n  {plain_v}\nmis-specified tilt: {wrong}");
    good.assert_pass();
    assert!(plain_v.is_inconclusive(), "{plain_v}");
    wrong.assert_fail();
}

/// Bivariate normal `(A, B)` with means (2, 4), sds (1, 1), correlation rho. Estimator:
/// `Abar/Bbar` with the delta-method error including `Cov(A, B)`; checked (i) on one
/// sample of 10^5 pairs against 1/2 and (ii) as an error model: over 400 replicates of 500
/// pairs the mean of `z^2 = ((R - 1/2)/se)^2` must be 1 (error from the replicate spread);
/// alpha = 1e-3; (ii) detects an error bar off by ~15 % in variance. Negative control: the
/// variant without the covariance term (a factor 2.8 in variance at rho = 0.8, 1.6 at
/// rho = -0.8) fails (ii); at rho = 0 it is the same formula and passes.
#[rstest]
#[case::anti(-0.8, 701, true)]
#[case::uncorrelated(0.0, 702, false)]
#[case::correlated(0.8, 703, true)]
fn ratio_of_means_bivariate_normal(
    #[case] rho: f64,
    #[case] seed: u64,
    #[case] covariance_matters: bool,
) {
    let mut g = rng(seed);
    let mut pairs = |n: usize| bivariate_normal(&mut g, n, rho, (2.0, 4.0, 1.0));
    let gate = Gate::new(format!("ratio of means, rho = {rho}"), DEFAULT_ALPHA);
    let (a, b) = pairs(100_000);
    gate.check_equal(&ratio_of_means(&a, &b), 0.5).assert_pass();
    let (mut z2_delta, mut z2_no_cov) = (Moments::new(), Moments::new());
    for _ in 0..400 {
        let (a, b) = pairs(500);
        let r = ratio_of_means(&a, &b);
        let (ma, mb) = (mean(&a), mean(&b));
        let se_no_cov = (r.value.powi(2) * (variance(&a) / (ma * ma) + variance(&b) / (mb * mb))
            / 500.0)
            .sqrt();
        z2_delta.push(((r.value - 0.5) / r.std_error).powi(2));
        z2_no_cov.push(((r.value - 0.5) / se_no_cov).powi(2));
    }
    let good = gate.check_equal(&z2_delta.estimate(), 1.0);
    let control = gate.check_equal(&z2_no_cov.estimate(), 1.0);
    println!("mean z^2 (delta):  {good}\nmean z^2 (no cov): {control}");
    good.assert_pass();
    if covariance_matters {
        control.assert_fail();
    } else {
        control.assert_pass();
    }
}

/// Covariance / correlation function on Gaussian data with known answers. (i) Bivariate
/// normal, sds (1, 2), means (2, 4): estimator `sum (A-Abar)(B-Bbar)/(n-1)`, error = se of
/// the mean of the centred products (must also be within 10 % of the normal-theory value
/// `sqrt((s_A^2 s_B^2 + C^2)/n)`, whose estimate has a ~2 % sampling error at n = 2e4);
/// alpha = 1e-3 against `2 rho`. (ii) `correlation_function` for `A(t_k) = rho_k B(0) +
/// sqrt(1 - rho_k^2) e_k`, `rho_k = e^{-k/3}`: each lag against rho_k. Negative control: the
/// uncentred `<A B>` (means not subtracted) against the covariance fails (off by 8).
#[rstest]
#[case::anti(-0.6, 801)]
#[case::uncorrelated(0.0, 802)]
#[case::correlated(0.6, 803)]
fn covariance_bivariate_normal(#[case] rho: f64, #[case] seed: u64) {
    let n = 20_000;
    let mut g = rng(seed);
    let (a, b) = bivariate_normal(&mut g, n, rho, (2.0, 4.0, 2.0));
    let gate = Gate::new(format!("covariance, rho = {rho}"), DEFAULT_ALPHA);
    let c = covariance(&a, &b);
    let exact = 2.0 * rho;
    let theory_se = ((4.0 + exact * exact) / n as f64).sqrt();
    println!("{}", gate.check_equal(&c, exact));
    gate.check_equal(&c, exact).assert_pass();
    assert!(
        (c.std_error / theory_se - 1.0).abs() < 0.1,
        "se {} vs normal theory {theory_se}",
        c.std_error
    );
    let raw: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x * y).collect();
    let uncentred = Estimate::new(mean(&raw), (variance(&raw) / n as f64).sqrt(), n as f64);
    gate.check_equal(&uncentred, exact).assert_fail();

    let lags = 6;
    let b0 = normals(&mut g, 5_000, 0.0, 1.0);
    let paths: Vec<Vec<f64>> = b0
        .iter()
        .map(|&b| {
            let e = normals(&mut g, lags, 0.0, 1.0);
            (0..lags)
                .map(|k| {
                    let r = (-(k as f64) / 3.0).exp();
                    r * b + (1.0 - r * r).sqrt() * e[k]
                })
                .collect()
        })
        .collect();
    for (k, est) in correlation_function(&paths, &b0).iter().enumerate() {
        gate.check_equal(est, (-(k as f64) / 3.0).exp())
            .assert_pass();
    }
}

/// Histogram-ratio FT test on Gaussians obeying `ln P_f(A)/P_r(-A) = t A + b` exactly
/// (`P_f = N(m - b/t, 2m/t)`, `P_r = N(m + b/t, 2m/t)`, m = 1), 10^5 samples each, bin width
/// 0.05 (binning bias of the slope `t h^2/(12 Var A)` <= 4e-4, far below its error).
/// Estimator: binomial maximum-likelihood line (`n_f | N_k ~ Bin(N_k, logistic(ln(N_f/N_r)
/// + slope a + intercept))`, bins with N_k >= FT_MIN_BIN_COUNT); errors: inverse Fisher
/// information; alpha = 1e-3 for slope = t and intercept = b; detects a slope off by 4.6
/// slope errors (printed). The WLS line through the Poisson log ratios is printed for
/// comparison. Negative control: reverse samples not negated (comparing P_f(A) with
/// P_r(A)) must fail the slope gate.
#[rstest]
#[case::t2_b0(2.0, 0.0, 901)]
#[case::t2_b03(2.0, 0.3, 902)]
#[case::t1_bm05(1.0, -0.5, 903)]
fn ft_histogram_ratio_slope_and_intercept(#[case] t: f64, #[case] b: f64, #[case] seed: u64) {
    let (f, r) = ft_gaussian_samples(&mut rng(seed), 100_000, 1.0, t, b);
    let fit = ft_binomial_fit(&f, &r, 0.05, FT_MIN_BIN_COUNT);
    let wls = ft_fit(&ft_log_ratio(&f, &r, 0.05, FT_MIN_BIN_COUNT));
    let slope_gate = Gate::new(format!("FT slope, t = {t}"), DEFAULT_ALPHA);
    let icpt_gate = Gate::new(format!("FT intercept, b = {b}"), DEFAULT_ALPHA);
    let slope = slope_gate.check_equal(&fit.slope_estimate(), t);
    let icpt = icpt_gate.check_equal(&fit.intercept_estimate(), b);
    println!(
        "{slope}\n{icpt}\ndeviance/dof = {:.1}/{}; WLS slope {:.4} ± {:.4}, intercept {:.4} ± {:.4}; detectable slope violation at power 0.9: {:.4}",
        fit.chi2,
        fit.dof,
        wls.slope,
        wls.slope_std_error,
        wls.intercept,
        wls.intercept_std_error,
        min_detectable_violation(fit.slope_std_error, DEFAULT_ALPHA, 0.9)
    );
    slope.assert_pass();
    icpt.assert_pass();
    let neg_r: Vec<f64> = r.iter().map(|v| -v).collect();
    let wrong = ft_binomial_fit(&f, &neg_r, 0.05, FT_MIN_BIN_COUNT);
    slope_gate
        .check_equal(&wrong.slope_estimate(), t)
        .assert_fail();
}

/// Rounding tolerance of the deterministic checks of the fits below (relative): each
/// quantity is a sum of at most a few hundred terms, each rounded at `eps = 2.2e-16`, or a
/// ratio of two such sums, and the sums here are of positive terms or cancel by at most a
/// factor 100; `2 10^2 * 10^2 * eps ~ 5e-12`, so 1e-10 leaves a margin of 20 while a wrong
/// term or index changes the result at >= 1e-3.
const FIT_ROUNDING: f64 = 1e-10;

/// Weighted least squares on three points with exactly known answers: `x = (0, 1, 3)`,
/// `sigma = (1, 1/2, 2)` (weights 1, 4, 1/4), `y = 2x + 1 + r` with residuals `r = (1/2,
/// -3/16, 1)` weighted-orthogonal to `1` and `x`, so the fit is slope 2, intercept 1 with
/// `chi^2 = sum w r^2 = 41/64`. With `S = 21/4`, `Sx = 19/4`, `Sxx = 25/4`, `Delta = S Sxx -
/// Sx^2 = 41/4`: `Var(slope) = S/Delta = 21/41`, `Var(intercept) = Sxx/Delta = 25/41`,
/// `Cov = -Sx/Delta = -19/41`. Every input is a short dyadic fraction, so the only error
/// is the rounding of the sums ([`FIT_ROUNDING`]). Two points give infinite errors
/// (fewer than MIN_FIT_POINTS).
#[test]
fn weighted_line_fit_known_answer() {
    let x = [0.0, 1.0, 3.0];
    let sigma = [1.0, 0.5, 2.0];
    let r = [0.5, -0.1875, 1.0];
    let y: Vec<f64> = x.iter().zip(&r).map(|(x, r)| 2.0 * x + 1.0 + r).collect();
    let fit = weighted_line_fit(&x, &y, &sigma);
    assert_relative_eq!(fit.slope, 2.0, max_relative = FIT_ROUNDING);
    assert_relative_eq!(fit.intercept, 1.0, max_relative = FIT_ROUNDING);
    assert_relative_eq!(fit.chi2, 41.0 / 64.0, max_relative = FIT_ROUNDING);
    assert_relative_eq!(
        fit.slope_std_error,
        (21.0f64 / 41.0).sqrt(),
        max_relative = FIT_ROUNDING
    );
    assert_relative_eq!(
        fit.intercept_std_error,
        (25.0f64 / 41.0).sqrt(),
        max_relative = FIT_ROUNDING
    );
    assert_relative_eq!(fit.covariance, -19.0 / 41.0, max_relative = FIT_ROUNDING);
    assert_eq!((fit.dof, fit.n_eff), (1, 3.0));
    let two = weighted_line_fit(&x[..2], &y[..2], &sigma[..2]);
    assert!(two.slope_std_error.is_infinite() && two.intercept_std_error.is_infinite());
    assert_eq!(two.dof, 0);
}

/// Histogram ratio on hand-made samples (bin width 0.05, no sample near a bin edge):
/// forward `(0.01, 0.02, 0.07, 0.12)` fills bins 0, 0, 1, 2; reverse `(-0.03, -0.06,
/// -0.11, -0.13, 0.5)`, negated, fills 0, 1, 2, 2 and -10. With `min_count = 1` the common
/// bins are 0, 1, 2 with counts (2, 1), (1, 1), (1, 2), centres 0.025, 0.075, 0.125,
/// `log_ratio = ln((n_f + 1/2)/4) - ln((n_r + 1/2)/5)`, `std_error = sqrt(1/n_f + 1/n_r)`;
/// `min_count = 2` keeps none. `ft_fit` of the points uses `n_eff = min(4, 4)`.
#[test]
fn ft_log_ratio_known_counts() {
    let forward = [0.01, 0.02, 0.07, 0.12];
    let reverse = [-0.03, -0.06, -0.11, -0.13, 0.5];
    let points = ft_log_ratio(&forward, &reverse, 0.05, 1);
    let want = [(0.025, 2.0, 1.0), (0.075, 1.0, 1.0), (0.125, 1.0, 2.0)];
    assert_eq!(points.len(), want.len());
    for (p, &(centre, f, r)) in points.iter().zip(&want) {
        assert_relative_eq!(p.centre, centre, max_relative = FIT_ROUNDING);
        let log_ratio = ((f + 0.5) / 4.0f64).ln() - ((r + 0.5) / 5.0f64).ln();
        assert_relative_eq!(p.log_ratio, log_ratio, max_relative = FIT_ROUNDING);
        assert_relative_eq!(
            p.std_error,
            (1.0 / f + 1.0 / r).sqrt(),
            max_relative = FIT_ROUNDING
        );
        assert_eq!((p.n_forward as f64, p.n_reverse as f64), (f, r));
    }
    assert!(ft_log_ratio(&forward, &reverse, 0.05, 2).is_empty());
    assert_eq!(ft_fit(&points).n_eff, 4.0);
}

/// The binomial FT fit is the maximum-likelihood estimate with the stated errors and
/// deviance, checked with the likelihood written out here on 2 x 20000 Gaussian FT samples
/// (t = 2, b = 0.3, bin 0.05, bins with `N_k >= FT_MIN_BIN_COUNT`): (i) the Newton step
/// `I^{-1} U` from the returned estimate (score `U = sum (n_f - N pi)(1, a)`, information
/// `I = sum N pi (1 - pi) (1, a)(1, a)^T`) is below `10 FIT_NEWTON_TOLERANCE (1 + |slope| +
/// |intercept|)`: the fit stopped when its step was below one such unit, Newton converges
/// quadratically, and the rounding of `U` moves the step by ~1e-15; (ii) the squared
/// errors and the covariance are the elements of `I^{-1}` and (iii) `chi2` is the deviance
/// `2 sum [n_f ln(n_f / N pi) + n_r ln(n_r / N (1 - pi))]`, both to [`FIT_ROUNDING`].
/// The mirrored case (b = 0, reverse samples = the forward samples, so the histograms are
/// mirror images and the intercept's Newton steps vanish up to rounding) catches a stopping
/// rule that needs only one of the two steps to be small.
#[rstest]
#[case::shifted(0.3, 904, false)]
#[case::mirrored(0.0, 905, true)]
fn ft_binomial_fit_is_the_maximum_likelihood_estimate(
    #[case] b: f64,
    #[case] seed: u64,
    #[case] mirrored: bool,
) {
    let (h, n) = (0.05, 20_000);
    let (f, r) = ft_gaussian_samples(&mut rng(seed), n, 1.0, 2.0, b);
    let r = if mirrored { f.clone() } else { r };
    let fit = ft_binomial_fit(&f, &r, h, FT_MIN_BIN_COUNT);
    let mut counts: std::collections::BTreeMap<i64, (f64, f64)> = Default::default();
    f.iter()
        .for_each(|a| counts.entry((a / h).floor() as i64).or_default().0 += 1.0);
    r.iter()
        .for_each(|a| counts.entry((-a / h).floor() as i64).or_default().1 += 1.0);
    let bins: Vec<(f64, f64, f64)> = counts
        .into_iter()
        .filter(|(_, (nf, nr))| nf + nr >= FT_MIN_BIN_COUNT as f64)
        .map(|(k, (nf, nr))| ((k as f64 + 0.5) * h, nf, nr))
        .collect();
    let pi = |a: f64| 1.0 / (1.0 + (-(fit.slope * a + fit.intercept)).exp());
    let (mut u, mut info) = ([0.0; 2], [0.0; 3]);
    let mut deviance = 0.0;
    let xlogy = |x: f64, y: f64| if x > 0.0 { x * (x / y).ln() } else { 0.0 };
    for &(a, nf, nr) in &bins {
        let (p, total) = (pi(a), nf + nr);
        u[0] += nf - total * p;
        u[1] += (nf - total * p) * a;
        let w = total * p * (1.0 - p);
        info[0] += w;
        info[1] += w * a;
        info[2] += w * a * a;
        deviance += 2.0 * (xlogy(nf, total * p) + xlogy(nr, total * (1.0 - p)));
    }
    let det = info[0] * info[2] - info[1] * info[1];
    let step_intercept = (info[2] * u[0] - info[1] * u[1]) / det;
    let step_slope = (info[0] * u[1] - info[1] * u[0]) / det;
    let converged = 10.0 * FIT_NEWTON_TOLERANCE * (1.0 + fit.slope.abs() + fit.intercept.abs());
    println!(
        "{fit:?}\n  Newton step from the estimate: ({step_slope:.1e}, {step_intercept:.1e}), bound {converged:.1e}"
    );
    assert!(step_slope.abs() + step_intercept.abs() <= converged);
    assert_relative_eq!(
        fit.slope_std_error,
        (info[0] / det).sqrt(),
        max_relative = FIT_ROUNDING
    );
    assert_relative_eq!(
        fit.intercept_std_error,
        (info[2] / det).sqrt(),
        max_relative = FIT_ROUNDING
    );
    assert_relative_eq!(fit.covariance, -info[1] / det, max_relative = FIT_ROUNDING);
    assert_relative_eq!(fit.chi2, deviance, max_relative = FIT_ROUNDING);
    assert_eq!(fit.dof, bins.len() - 2);
    let (nf, nr): (f64, f64) = bins.iter().fold((0.0, 0.0), |(x, y), b| (x + b.1, y + b.2));
    assert_eq!(fit.n_eff, nf.min(nr));
}

/// Ratio of means and covariance on four hand-made pairs `A = (1, 2, 3, 6)`, `B = (2, 3,
/// 5, 6)` with exactly known sample moments (`n - 1 = 3`): `Abar = 3`, `Bbar = 4`,
/// `s_A^2 = 14/3`, `s_B^2 = 10/3`, `s_AB = 11/3`. Ratio `3/4` with `Var = (R^2/n) (s_A^2/9 +
/// s_B^2/16 - 2 s_AB/12)`; covariance `11/3` with the standard error of the mean of the
/// centred products `z = (4, 1, 0, 6)`, `sqrt(s_z^2/n)`, `s_z^2 = 91/12`. Tolerance
/// [`FIT_ROUNDING`]. Detects a wrong `n - 1` (1/3 relative at n = 4), which the
/// statistical tests cannot see at `n >= 500`.
#[test]
fn ratio_and_covariance_known_answers() {
    let (a, b) = ([1.0, 2.0, 3.0, 6.0], [2.0, 3.0, 5.0, 6.0]);
    let r = ratio_of_means(&a, &b);
    let var_r = 0.75f64.powi(2) / 4.0 * (14.0 / 27.0 + 10.0 / 48.0 - 22.0 / 36.0);
    assert_relative_eq!(r.value, 0.75, max_relative = FIT_ROUNDING);
    assert_relative_eq!(r.std_error, var_r.sqrt(), max_relative = FIT_ROUNDING);
    assert_eq!(r.n_eff, 4.0);
    let c = covariance(&a, &b);
    assert_relative_eq!(c.value, 11.0 / 3.0, max_relative = FIT_ROUNDING);
    assert_relative_eq!(
        c.std_error,
        (91.0f64 / 12.0 / 4.0).sqrt(),
        max_relative = FIT_ROUNDING
    );
}

/// BAR on Gaussian work obeying Crooks (`w_F ~ N(dF + s^2/2, s^2)`,
/// `w_R ~ N(-dF + s^2/2, s^2)`). Estimator: root of Bennett's equation by bisection;
/// error: Shirts et al. (2003) asymptotic variance; n_eff = overlap count; alpha = 1e-3
/// against dF; detects a violation of 4.6 standard errors (printed). Negative controls:
/// reverse work given with the wrong sign convention (`-w_R`) and a claim shifted by the
/// violation detectable at power 0.999 must fail.
#[rstest]
#[case::narrow(1.5, 1.0, 1_000, 1_000, 1001)]
#[case::wide(1.5, 2.0, 1_000, 1_000, 1002)]
#[case::unbalanced(-0.7, 2.0, 2_000, 500, 1003)]
fn bar_recovers_delta_f(
    #[case] df: f64,
    #[case] s: f64,
    #[case] n_f: usize,
    #[case] n_r: usize,
    #[case] seed: u64,
) {
    let (wf, wr) = crooks_gaussian_work(&mut rng(seed), n_f, n_r, df, s);
    let res = bar(&wf, &wr);
    let gate = Gate::new(format!("BAR dF, s = {s}"), DEFAULT_ALPHA);
    let v = gate.check_equal(&res.estimate(), df);
    let shift = min_detectable_violation(res.std_error, DEFAULT_ALPHA, CONTROL_POWER);
    println!(
        "{v}\n  {} bisection steps, detectable violation at power 0.9: {:.4}",
        res.iterations,
        min_detectable_violation(res.std_error, DEFAULT_ALPHA, 0.9)
    );
    v.assert_pass();
    gate.check_equal(&res.estimate(), df + shift).assert_fail();
    let wr_wrong: Vec<f64> = wr.iter().map(|w| -w).collect();
    gate.check_equal(&bar(&wf, &wr_wrong).estimate(), df)
        .assert_fail();
}

/// `f(x) f(-x) = 1/(2 + 2 cosh x)` for the Fermi function `f(x) = 1/(1 + e^x)`: the
/// summand of the BAR variance and overlap, written here independently of `stats::bar`.
fn fermi_product(x: f64) -> f64 {
    1.0 / (2.0 + 2.0 * x.cosh())
}

/// `E[h(Z)]` for `Z ~ N(mu, s^2)` by composite Simpson on `mu +- 12 s` with 4000
/// intervals. For the smooth, bounded `h` used here (scale 1, `s <= 2`) the error is
/// `~ (24 s / 4000)^4 max|h''''| < 1e-8`, and the truncated tails weigh `< 1e-32`; both
/// far below the statistical errors (>= 1e-4 relative) they are compared with.
fn gaussian_expectation(mu: f64, s: f64, h: impl Fn(f64) -> f64) -> f64 {
    let (intervals, half_range) = (4_000, 12.0 * s);
    let dz = 2.0 * half_range / intervals as f64;
    let density = |z: f64| (-(z - mu).powi(2) / (2.0 * s * s)).exp() / (s * TAU.sqrt());
    (0..=intervals)
        .map(|i| {
            let z = mu - half_range + i as f64 * dz;
            let weight = if i == 0 || i == intervals {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            weight * h(z) * density(z)
        })
        .sum::<f64>()
        * dz
        / 3.0
}

/// Population value of the BAR sum `S(D) = sum_k f(x_k) f(-x_k)` at trial `D`, with
/// `x = M + w_F - D` for forward and `x = M - w_R - D` for reverse work, for the Gaussian
/// Crooks pair `w_F ~ N(dF + s^2/2, s^2)`, `w_R ~ N(-dF + s^2/2, s^2)`: `(E S, sd S)` with
/// `E S = n_F E_F[phi] + n_R E_R[phi]` and `Var S = n_F Var_F(phi) + n_R Var_R(phi)`,
/// `phi = f(x) f(-x)`, by [`gaussian_expectation`].
fn bar_sum_population(df: f64, s: f64, n_f: usize, n_r: usize, d: f64) -> (f64, f64) {
    let m = (n_f as f64 / n_r as f64).ln();
    let moments = |mu: f64| {
        let e1 = gaussian_expectation(mu, s, fermi_product);
        let e2 = gaussian_expectation(mu, s, |x| fermi_product(x).powi(2));
        (e1, e2 - e1 * e1)
    };
    let (ef, vf) = moments(m + df + 0.5 * s * s - d);
    let (er, vr) = moments(m + df - 0.5 * s * s - d);
    let (nf, nr) = (n_f as f64, n_r as f64);
    (nf * ef + nr * er, (nf * vf + nr * vr).sqrt())
}

/// BAR's overlap count and standard error against their population values for Gaussian
/// Crooks work (n = 10^5 in all, balanced and 4:1). Known values: `overlap = 4 S`,
/// `Var(dF_hat) = 1/S - 1/n_F - 1/n_R` (Shirts et al. 2003, Eq. (10)) with the population
/// `S` of [`bar_sum_population`], evaluated at the estimated root (conditioning on it
/// leaves only the sampling error of `S`, up to a product of two `O(n^{-1/2})`
/// fluctuations). Errors: `se(overlap) = 4 sd(S)`, and by the delta method `se(se_hat) =
/// sd(S) / (2 se S^2)`; alpha = 1e-3; they detect a relative error of ~1 % in the overlap
/// and ~1 % in the standard error (printed z). Negative control: the uncorrected
/// `sqrt(1/S)` (dropping `1/n_F + 1/n_R`) must fail.
#[rstest]
#[case::narrow(1.5, 1.0, 50_000, 50_000, 1101)]
#[case::wide(1.5, 2.0, 50_000, 50_000, 1102)]
#[case::unbalanced(-0.7, 2.0, 80_000, 20_000, 1103)]
fn bar_overlap_and_error_match_gaussian_population(
    #[case] df: f64,
    #[case] s: f64,
    #[case] n_f: usize,
    #[case] n_r: usize,
    #[case] seed: u64,
) {
    let (wf, wr) = crooks_gaussian_work(&mut rng(seed), n_f, n_r, df, s);
    let res = bar(&wf, &wr);
    assert!(res.converged, "{res:?}");
    let (sum, sum_sd) = bar_sum_population(df, s, n_f, n_r, res.delta_f);
    let n = (n_f + n_r) as f64;
    let correction = 1.0 / n_f as f64 + 1.0 / n_r as f64;
    let se_pop = (1.0 / sum - correction).sqrt();
    let overlap_gate = Gate::new(format!("BAR overlap, s = {s}"), DEFAULT_ALPHA);
    let se_gate = Gate::new(format!("BAR std error, s = {s}"), DEFAULT_ALPHA);
    let overlap = overlap_gate.check_equal(&Estimate::new(res.overlap, 4.0 * sum_sd, n), 4.0 * sum);
    let se_of_se = sum_sd / (2.0 * se_pop * sum * sum);
    let se = se_gate.check_equal(&Estimate::new(res.std_error, se_of_se, n), se_pop);
    let s_hat = res.overlap / 4.0;
    let uncorrected =
        se_gate.check_equal(&Estimate::new((1.0 / s_hat).sqrt(), se_of_se, n), se_pop);
    println!("{res:?}\n  {overlap}\n  {se}\n  uncorrected: {uncorrected}");
    overlap.assert_pass();
    se.assert_pass();
    uncorrected.assert_fail();
}

/// BAR's standard error as an error model: over 400 seeded repetitions of Gaussian
/// Crooks work (n_F = 600, n_R = 300, dF = -0.7, s = 1.5) the mean of
/// `z^2 = ((dF_hat - dF)/se_hat)^2` must be 1 (error from the spread of the 400 values);
/// alpha = 1e-3; detects an error bar off by ~16 % (variance off by ~33 %: the mean of
/// `z^2` has a standard error `sqrt(2/400) = 0.07`). The balanced case is covered by the
/// calibration test of stats_gate. Negative control: the uncorrected `sqrt(1/S)`
/// (variance 2.7 times too large here) must fail.
#[test]
fn bar_error_matches_spread_over_repetitions() {
    let (df, s, n_f, n_r) = (-0.7, 1.5, 600, 300);
    let correction = 1.0 / n_f as f64 + 1.0 / n_r as f64;
    let mut g = rng(1201);
    let (mut z2, mut z2_uncorrected) = (Moments::new(), Moments::new());
    for _ in 0..400 {
        let (wf, wr) = crooks_gaussian_work(&mut g, n_f, n_r, df, s);
        let res = bar(&wf, &wr);
        let e2 = (res.delta_f - df).powi(2);
        z2.push(e2 / res.std_error.powi(2));
        z2_uncorrected.push(e2 / (res.std_error.powi(2) + correction));
    }
    let gate = Gate::new("BAR mean z^2 over repetitions", DEFAULT_ALPHA);
    let good = gate.check_equal(&z2.estimate(), 1.0);
    let control = gate.check_equal(&z2_uncorrected.estimate(), 1.0);
    println!("{good}\nuncorrected: {control}");
    good.assert_pass();
    control.assert_fail();
}

/// The BAR root solves Bennett's equation `sum_F f(M + w_F - D) = sum_R f(-M + w_R + D)`,
/// checked with the Fermi function written out here (a sign error in either argument
/// inside `stats::bar`, e.g. `f(M + w_F + D)`, moves or destroys the root). Tolerance: the
/// log residual `g(D)` has slope in `[0, 2]` (each log-sum moves by a weighted mean of
/// `1 - f` in `[0, 1]`), the returned midpoint is within half the final bracket width
/// `BAR_ROOT_TOLERANCE (1 + |D|)` of the root, and the two evaluations of each log-sum (in
/// `stats::bar` and here) differ by rounding, at most `n eps` each: so
/// `|g(D)| <= BAR_ROOT_TOLERANCE (1 + |D|) + 4 n eps`. Includes a wide case (s = 4,
/// overlap count 6 % of the samples) and one with |w| ~ 10^6.
#[rstest]
#[case::narrow(1.5, 1.0, 1_000, 1_000, 1001)]
#[case::unbalanced(-0.7, 2.0, 2_000, 500, 1003)]
#[case::wide(0.3, 4.0, 1_000, 3_000, 1004)]
#[case::far(1.0e6, 1.0, 1_000, 1_000, 1005)]
fn bar_root_solves_bennett_equation(
    #[case] df: f64,
    #[case] s: f64,
    #[case] n_f: usize,
    #[case] n_r: usize,
    #[case] seed: u64,
) {
    let (wf, wr) = crooks_gaussian_work(&mut rng(seed), n_f, n_r, df, s);
    assert_solves_bennett_equation(&wf, &wr);
}

/// Runs `bar` and checks its root against Bennett's equation (see
/// [`bar_root_solves_bennett_equation`] for the tolerance).
fn assert_solves_bennett_equation(wf: &[f64], wr: &[f64]) -> f64 {
    let res = bar(wf, wr);
    println!("{res:?}");
    assert!(res.converged, "{res:?}");
    assert!(res.iterations <= BAR_MAX_BISECTION_STEPS);
    let m = (wf.len() as f64 / wr.len() as f64).ln();
    let fermi = |x: f64| 1.0 / (1.0 + x.exp());
    let d = res.delta_f;
    let lhs: f64 = wf.iter().map(|w| fermi(m + w - d)).sum();
    let rhs: f64 = wr.iter().map(|w| fermi(-m + w + d)).sum();
    let n = wf.len().max(wr.len()) as f64;
    let tolerance = BAR_ROOT_TOLERANCE * (1.0 + d.abs()) + 4.0 * n * f64::EPSILON;
    assert_abs_diff_eq!(lhs.ln(), rhs.ln(), epsilon = tolerance);
    d
}

/// The BAR root can lie outside the initial bracket `[min(J_F, J_R) - 1, max(J_F, J_R) +
/// 1]` spanned by the two Jarzynski estimates: for these small samples (found by a seeded
/// search over uniform work values) it lies 1.24 below it (`lo` must grow) and 1.20 above
/// it (`hi` must grow). The root must still solve Bennett's equation.
#[rstest]
#[case::below(
    &[2.650057544011928, 2.572628460251325, 4.226509944956858, 3.0065713517611203],
    &[2.371824310703501, 9.24365752170953, 2.2882436707770304, -6.011425353191447, 8.57937743408171],
    false
)]
#[case::above(
    &[6.2204547385352775, -8.580014895633143, 2.5364352944347957, 5.995278372064803, 1.1402221604847296],
    &[6.847203306291412, 5.723810273546295, 6.087912975755366],
    true
)]
fn bar_root_outside_the_jarzynski_bracket(
    #[case] wf: &[f64],
    #[case] wr: &[f64],
    #[case] above: bool,
) {
    let jf = -(log_sum_exp(&wf.iter().map(|w| -w).collect::<Vec<_>>()) - (wf.len() as f64).ln());
    let jr = log_sum_exp(&wr.iter().map(|w| -w).collect::<Vec<_>>()) - (wr.len() as f64).ln();
    let d = assert_solves_bennett_equation(wf, wr);
    println!("J_F = {jf:.4}, J_R = {jr:.4}, BAR = {d:.4}");
    if above {
        assert!(d > jf.max(jr) + 1.0);
    } else {
        assert!(d < jf.min(jr) - 1.0);
    }
}
