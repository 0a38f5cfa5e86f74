//! Means, standard errors, correlated-series errors and mergeable accumulators.
//!
//! Conventions: the sample variance uses `n - 1`,
//! `s^2 = sum (x_i - xbar)^2 / (n - 1)`, and the standard error of the mean is
//! `s / sqrt(n)`. For a time-correlated stationary series the variance of the mean is
//! `Var(xbar) = 2 tau_int s^2 / n` with `tau_int = 1/2 + sum_{t >= 1} rho(t)` (Sokal's
//! convention: `tau_int = 1/2` for independent samples), and the effective sample size
//! is `n_eff = n / (2 tau_int)`.

use rayon::prelude::*;

use super::tolerances::{BLOCKING_MIN_BLOCKS, SOKAL_WINDOW_C};

/// An estimate with its standard error and the effective sample size behind it.
///
/// `std_error` is `f64::INFINITY` when no error bar can be given; `note` then says why
/// (the gate prints it).
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Point estimate.
    pub value: f64,
    /// One-standard-deviation error of `value`.
    pub std_error: f64,
    /// Effective number of independent samples behind `value`.
    pub n_eff: f64,
    /// Caveat carried to the gate's report (e.g. why there is no error bar).
    pub note: Option<String>,
}

impl Estimate {
    /// An estimate without caveat.
    pub fn new(value: f64, std_error: f64, n_eff: f64) -> Self {
        Self {
            value,
            std_error,
            n_eff,
            note: None,
        }
    }

    /// The same estimate with a caveat attached.
    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.note = Some(note.into());
        self
    }
}

/// Arithmetic mean `xbar = (1/n) sum x_i` (NaN for an empty slice).
pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Unbiased sample variance `s^2 = sum (x_i - xbar)^2 / (n - 1)` (two-pass).
pub fn variance(x: &[f64]) -> f64 {
    let m = mean(x);
    x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() as f64 - 1.0)
}

/// Mean of independent samples with standard error `s / sqrt(n)`, `n_eff = n`.
pub fn mean_estimate(x: &[f64]) -> Estimate {
    let n = x.len() as f64;
    Estimate::new(mean(x), (variance(x) / n).sqrt(), n)
}

/// One level of a blocking analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockLevel {
    /// Number of original samples per block, `2^level`.
    pub block_size: usize,
    /// Number of blocks at this level.
    pub n_blocks: usize,
    /// Standard error of the mean from the block means,
    /// `sqrt( sum_b (y_b - ybar)^2 / (n_b (n_b - 1)) )`.
    pub std_error: f64,
    /// Error of `std_error` for independent blocks, `std_error / sqrt(2 (n_b - 1))`.
    pub std_error_error: f64,
}

/// Result of a Flyvbjerg-Petersen blocking analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct Blocking {
    /// Mean of the series.
    pub mean: f64,
    /// Blocked standard error of the mean at the chosen level.
    pub std_error: f64,
    /// `tau_int = (std_error / naive std_error)^2 / 2`.
    pub tau_int: f64,
    /// Index into `levels` of the chosen level.
    pub chosen: usize,
    /// True when the chosen level satisfies the plateau criterion with at least
    /// [`BLOCKING_MIN_BLOCKS`] blocks.
    pub converged: bool,
    /// All levels, block size 1, 2, 4, ...
    pub levels: Vec<BlockLevel>,
}

impl Blocking {
    /// Mean with blocked standard error and `n_eff = n / (2 tau_int)`; the note flags an
    /// unconverged analysis.
    pub fn estimate(&self) -> Estimate {
        let n = self.levels[0].n_blocks as f64;
        let est = Estimate::new(self.mean, self.std_error, n / (2.0 * self.tau_int));
        if self.converged {
            est
        } else {
            est.with_note(
                "blocking did not reach a plateau: series too short for its correlation time",
            )
        }
    }
}

/// Flyvbjerg-Petersen blocking (J. Chem. Phys. 91, 461 (1989)).
///
/// Level `k` replaces pairs of consecutive values by their mean `2^k` times; the standard
/// error estimated from the level-`k` block means grows with `k` until the blocks are
/// longer than the correlation time, then stays on a plateau. The level is chosen by the
/// criterion of Lee, Needs and Towler (Phys. Rev. E 83, 066706 (2011)): the smallest block
/// size `B` with `B^3 > 2 n (se_B / se_1)^4`. The analysis counts as converged if that
/// level exists and has at least [`BLOCKING_MIN_BLOCKS`] blocks; otherwise the largest
/// level with at least [`BLOCKING_MIN_BLOCKS`] blocks is reported with `converged = false`
/// (its error is a lower bound).
///
/// # Panics
/// If `x` has fewer than 4 values.
pub fn blocking(x: &[f64]) -> Blocking {
    assert!(x.len() >= 4, "blocking needs at least 4 values");
    let mut levels = Vec::new();
    let mut y = x.to_vec();
    let mut block_size = 1;
    while y.len() >= 2 {
        let nb = y.len() as f64;
        let m = mean(&y);
        let c0 = y.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / nb;
        let se = (c0 / (nb - 1.0)).sqrt();
        levels.push(BlockLevel {
            block_size,
            n_blocks: y.len(),
            std_error: se,
            std_error_error: se / (2.0 * (nb - 1.0)).sqrt(),
        });
        y = y.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect();
        block_size *= 2;
    }
    let n = x.len() as f64;
    let se0 = levels[0].std_error;
    let criterion = levels.iter().position(|l| {
        let b = l.block_size as f64;
        b.powi(3) > 2.0 * n * (l.std_error / se0).powi(4)
    });
    let last_reliable = levels
        .iter()
        .rposition(|l| l.n_blocks >= BLOCKING_MIN_BLOCKS)
        .unwrap_or(0);
    let (chosen, converged) = match criterion {
        Some(k) if levels[k].n_blocks >= BLOCKING_MIN_BLOCKS => (k, true),
        _ => (last_reliable, false),
    };
    let std_error = levels[chosen].std_error;
    Blocking {
        mean: mean(x),
        std_error,
        tau_int: 0.5 * (std_error / se0).powi(2),
        chosen,
        converged,
        levels,
    }
}

/// Integrated autocorrelation time with Sokal's automatic window.
#[derive(Debug, Clone, PartialEq)]
pub struct AutocorrTime {
    /// `tau_int(M) = 1/2 + sum_{t=1}^{M} rho(t)`.
    pub tau_int: f64,
    /// Window `M`: the smallest lag with `M >= c tau_int(M)`.
    pub window: usize,
    /// Madras-Sokal error `tau_int sqrt(2 (2M + 1) / n)`.
    pub std_error: f64,
    /// False if no lag below `n / 2` satisfied the window condition.
    pub converged: bool,
}

/// `tau_int` with Sokal's window (A. Sokal, "Monte Carlo methods in statistical
/// mechanics", 1996; Madras & Sokal, J. Stat. Phys. 50, 109 (1988)).
///
/// `rho(t) = C(t)/C(0)`, `C(t) = (1/n) sum_{i < n-t} (x_i - xbar)(x_{i+t} - xbar)`;
/// `tau_int(M) = 1/2 + sum_{t=1}^{M} rho(t)`; `M` is the smallest lag with
/// `M >= c tau_int(M)` (use [`SOKAL_WINDOW_C`] for `c`). The neglected tail is
/// `~ e^{-c}` for an exponential autocorrelation. Cost `O(n M)`.
///
/// # Panics
/// If `x` has fewer than 4 values or `c <= 0`.
pub fn autocorr_time(x: &[f64], c: f64) -> AutocorrTime {
    assert!(x.len() >= 4, "autocorr_time needs at least 4 values");
    assert!(c > 0.0, "window constant must be positive");
    let n = x.len();
    let m = mean(x);
    let d: Vec<f64> = x.iter().map(|v| v - m).collect();
    let c0 = d.iter().map(|v| v * v).sum::<f64>() / n as f64;
    let mut tau = 0.5;
    let mut window = 0;
    let mut converged = false;
    for t in 1..n / 2 {
        let ct = d[..n - t]
            .iter()
            .zip(&d[t..])
            .map(|(a, b)| a * b)
            .sum::<f64>()
            / n as f64;
        tau += ct / c0;
        window = t;
        if t as f64 >= c * tau {
            converged = true;
            break;
        }
    }
    AutocorrTime {
        tau_int: tau,
        window,
        std_error: tau * (2.0 * (2 * window + 1) as f64 / n as f64).sqrt(),
        converged,
    }
}

/// `tau_int` with the default window constant [`SOKAL_WINDOW_C`].
pub fn autocorr_time_default(x: &[f64]) -> AutocorrTime {
    autocorr_time(x, SOKAL_WINDOW_C)
}

/// Streaming mean and variance (Welford update, Chan et al. merge).
///
/// State: `count n`, `mean`, `M2 = sum (x_i - mean)^2`. Push:
/// `delta = x - mean; mean += delta / n; M2 += delta (x - mean)`. Merge of `a` and `b`:
/// `n = n_a + n_b`, `delta = mean_b - mean_a`, `mean = mean_a + delta n_b / n`,
/// `M2 = M2_a + M2_b + delta^2 n_a n_b / n`. Merging is associative in exact arithmetic
/// and up to rounding (relative 1e-15 per operation) in floating point; it is
/// deterministic for a fixed merge order, which [`Moments::from_chunks`] fixes
/// independently of the number of threads. Serializes its state losslessly (with
/// serde_json's `float_roundtrip`), so shards of a run can be merged in another process.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Moments {
    count: u64,
    mean: f64,
    m2: f64,
}

impl Moments {
    /// Empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add one sample.
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        let delta = x - self.mean;
        self.mean += delta / self.count as f64;
        self.m2 += delta * (x - self.mean);
    }

    /// Combine with another accumulator (Chan et al. 1979).
    pub fn merge(&self, other: &Moments) -> Moments {
        if other.count == 0 {
            return *self;
        }
        if self.count == 0 {
            return *other;
        }
        let count = self.count + other.count;
        let (na, nb, n) = (self.count as f64, other.count as f64, count as f64);
        let delta = other.mean - self.mean;
        Moments {
            count,
            mean: self.mean + delta * nb / n,
            m2: self.m2 + other.m2 + delta * delta * na * nb / n,
        }
    }

    /// Accumulate a slice in parallel: chunks of `chunk` values are pushed, then the chunk
    /// accumulators are merged left to right, so the result does not depend on the thread
    /// count.
    ///
    /// # Panics
    /// If `chunk == 0`.
    pub fn from_chunks(x: &[f64], chunk: usize) -> Moments {
        let parts: Vec<Moments> = x
            .par_chunks(chunk)
            .map(|c| {
                let mut m = Moments::new();
                c.iter().for_each(|&v| m.push(v));
                m
            })
            .collect();
        parts.iter().fold(Moments::new(), |acc, m| acc.merge(m))
    }

    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Sample mean.
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Unbiased variance `M2 / (n - 1)`.
    pub fn variance(&self) -> f64 {
        self.m2 / (self.count as f64 - 1.0)
    }

    /// Mean with standard error `sqrt(variance / n)` for independent samples.
    pub fn estimate(&self) -> Estimate {
        let n = self.count as f64;
        Estimate::new(self.mean, (self.variance() / n).sqrt(), n)
    }
}
