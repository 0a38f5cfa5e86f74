//! Every named threshold of the statistics layer, with the reason for its value.
//!
//! Tests and estimators refer to these constants by name; no threshold is repeated
//! as a literal elsewhere.

/// Default false-alarm probability of a two-sided gate.
///
/// A project suite runs of the order of 50 gates; at `alpha = 1e-3` the chance that a
/// fresh choice of seeds raises at least one false alarm is about 5 %. The two-sided
/// threshold is `z_{1-alpha/2} = 3.29`, so a violation of `4.57` standard errors is
/// detected with probability 0.9 (see [`crate::stats::gate::min_detectable_violation`]).
pub const DEFAULT_ALPHA: f64 = 1e-3;

/// Minimum effective sample size for a z-gate to decide.
///
/// The z-gate treats `(estimate - expected) / std_error` as standard normal. That needs
/// (i) the standard error to be known to better than ~10 % (its relative error is about
/// `1/sqrt(2 n_eff)`, 10 % at `n_eff = 50`), which moves the effective threshold by
/// the same fraction, and (ii) the skewness correction to the normal tail,
/// of order `skew / sqrt(n_eff)`, to be small. The delta method for exponential
/// averages and ratios is accurate only in this regime; the textbook range is
/// 30-100. Below 50 the gate returns `Inconclusive` (use the Student-t gate for
/// small Gaussian samples).
pub const MIN_N_EFF: f64 = 50.0;

/// Minimum degrees of freedom of the Student-t gate.
///
/// The t-test is exact for Gaussian data at any dof >= 1, but its two-sided threshold at
/// `alpha = 1e-3` is 636.6 standard errors at dof = 1 and 31.6 at dof = 2, which detects
/// nothing; at dof = 4 it is 8.61. Below 4 the gate cannot decide.
pub const MIN_STUDENT_DOF: f64 = 4.0;

/// Tail index at or below which the second moment of the weights is taken as infinite.
///
/// A Pareto-type tail `P(w > u) ~ u^{-alpha}` has a finite variance only if `alpha > 2`.
/// For a light but long tail (a log-normal weight) the Hill estimate measures the local
/// index in the sampled range; an index <= 2 there means the sample variance is carried by
/// a handful of points and the delta-method error bar cannot be trusted.
pub const FINITE_VARIANCE_TAIL_INDEX: f64 = 2.0;

/// Minimum number of upper order statistics in the Hill estimator.
///
/// The Hill estimate has relative standard error `1/sqrt(k)`; with `k >= 10` it is at
/// most 32 %. The number used is `max(HILL_MIN_TAIL, floor(sqrt(n)))`, the usual
/// compromise between bias (large `k` reaches into the bulk) and variance.
pub const HILL_MIN_TAIL: usize = 10;

/// Window constant `c` of Sokal's automatic window for `tau_int`.
///
/// The window `M` is the smallest lag with `M >= c tau_int(M)`. For an exponential
/// autocorrelation the neglected tail is `~ e^{-c}`, 0.7 % at `c = 5`, while the variance
/// of the estimate grows like `(2M + 1)/n`; Sokal recommends `c` between 4 and 10.
pub const SOKAL_WINDOW_C: f64 = 5.0;

/// Minimum number of blocks for a blocking level to count as converged.
///
/// The relative error of the blocked standard error is `1/sqrt(2 (n_b - 1))`, 12.7 % at
/// 32 blocks; fewer blocks give an error bar on the error bar too large to decide with.
pub const BLOCKING_MIN_BLOCKS: usize = 32;

/// Minimum count per histogram bin in the fluctuation-theorem tests: of each direction for
/// the log-ratio display ([`crate::stats::histogram::ft_log_ratio`]), of the bin total for
/// the binomial fit the gate uses ([`crate::stats::histogram::ft_binomial_fit`]).
///
/// The log of a Poisson count `n` has standard deviation `1/sqrt(n)` and, after the
/// `ln(n + 1/2)` correction, a bias `O(1/n^2)`; its distribution is near normal for
/// `n >= 10` (sd 0.32, skewness of `ln n` about `-1/sqrt(n)`).
pub const FT_MIN_BIN_COUNT: u64 = 10;

/// Minimum number of points of a weighted line fit (two parameters and at least one
/// degree of freedom for the chi-square check).
pub const MIN_FIT_POINTS: usize = 3;

/// Relative bracket width at which the BAR bisection stops (far below any statistical error).
pub const BAR_ROOT_TOLERANCE: f64 = 1e-12;

/// Maximum number of bracket-growth steps of the BAR root search.
///
/// The bracket starts at the two Jarzynski estimates `+- 1` (width `w_0 >= 2`) and grows by
/// the current width, which doubles each step, so after `j` steps it reaches `w_0 2^j`
/// beyond its start. The residual `g(Delta F)` is increasing from `-inf` to `+inf`, and
/// once `|Delta F|` exceeds `max |w| + |M| + O(1)` its sign is that of `Delta F`, so a
/// correct `g` is bracketed after `log2(max |w|)` steps, at most 64 for any `|w| < 2^64`
/// kT (beyond which the work's resolution, its ulp, exceeds 4000 kT and BAR is
/// meaningless). Hitting the cap means a broken residual (e.g. a sign error inside the
/// Fermi function makes `g` tend to the same sign at both ends) or an overflow; `bar`
/// then returns NaN with an infinite error instead of looping forever.
pub const BAR_MAX_BRACKET_STEPS: usize = 64;

/// Maximum number of BAR bisection steps.
///
/// Each step halves the bracket, which is at most `w_0 2^65` wide after the growth, with
/// `w_0 <= 2 max |w| + 2 < 2^66` kT for `|w| < 2^64` ([`BAR_MAX_BRACKET_STEPS`]); the stop
/// width is at least [`BAR_ROOT_TOLERANCE`] (absolute, `1e-12 ~ 2^-40`), so
/// `66 + 65 + 40 = 171` halvings always suffice, and a well-scaled problem takes about 40
/// (printed by the BAR tests). 256 leaves a margin; reaching it means the loop is not
/// shrinking the bracket, and `bar` returns NaN with an infinite error.
pub const BAR_MAX_BISECTION_STEPS: usize = 256;

/// Relative Newton step at which the binomial FT fit stops (far below any statistical error).
pub const FIT_NEWTON_TOLERANCE: f64 = 1e-13;

/// Confidence of the Clopper-Pearson band used by the calibration tests.
///
/// A calibration test asks whether the observed false-alarm count is compatible with
/// `alpha`; with 99.9 % confidence a correct gate fails this check once in a thousand
/// seed choices, while a standard error off by 20 % (at alpha = 0.05 the false-alarm rate
/// becomes 0.117 if it is 20 % too small, 0.019 if 20 % too large) falls outside the
/// band of 2000 seeds (about 0.036-0.069).
pub const CALIBRATION_CONFIDENCE: f64 = 0.999;

/// Alpha at which calibration tests run the gates.
///
/// The gate's threshold machinery is the same at every alpha; at 0.05 a run of 400 seeds
/// expects 20 false alarms, enough to see a miscalibrated error bar, whereas at
/// [`DEFAULT_ALPHA`] it would expect 0.4.
pub const CALIBRATION_ALPHA: f64 = 0.05;
