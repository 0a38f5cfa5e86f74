//! Heavy-tail diagnostics that stream: a bounded list of the largest values, the Hill
//! tail index computed from it, and [`TailMoments`], a mean with its error bar withdrawn
//! when the tail is too heavy for a finite variance.
//!
//! The Hill estimator (Hill 1975) of the tail index of positive weights `w_i = e^{l_i}`
//! over the `k` largest of `n` weights (descending order statistics `l_(0) >= l_(1) >=
//! ...`) is
//!
//! `gamma = (1/k) sum_{i<k} (l_(i) - l_(k))`,  `alpha = 1/gamma`,  `se(alpha) = alpha/sqrt(k)`,
//!
//! with `k = max(HILL_MIN_TAIL, floor(sqrt(n)))`. It needs only the `k + 1` largest
//! log-weights, so a stream keeps a sorted list of at most `k_plan + 1` of them, where
//! `k_plan` is the `k` of the planned total count; since `k` does not decrease with `n`,
//! a stream that ends with fewer samples than planned still holds the `k + 1` it needs.
//! Keeping and merging the list involves no arithmetic, so the streamed estimate equals
//! the batch estimate [`hill_tail_index`] bit for bit, for any chunking and merge order.

use serde::{Deserialize, Serialize};

use super::exp_average::NO_ERROR_BAR;
use super::float_serde;
use super::summary::{Estimate, Moments};
use super::tolerances::{FINITE_VARIANCE_TAIL_INDEX, HILL_MIN_TAIL};

/// Hill estimate of the tail index of positive weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TailIndex {
    /// `alpha_tail = 1 / gamma`, `gamma = (1/k) sum_{i<k} (ln w_(i) - ln w_(k))` over the
    /// `k` largest weights (descending order statistics `w_(0) >= w_(1) >= ...`).
    pub alpha: f64,
    /// Asymptotic standard error `alpha / sqrt(k)`.
    pub std_error: f64,
    /// Number of order statistics used, `max(HILL_MIN_TAIL, floor(sqrt(n)))`.
    pub k: usize,
}

impl TailIndex {
    /// True if `alpha > FINITE_VARIANCE_TAIL_INDEX` (NaN, from too few weights, is false).
    pub fn second_moment_finite(&self) -> bool {
        self.alpha > FINITE_VARIANCE_TAIL_INDEX
    }
}

/// Number of upper order statistics of the Hill estimator for `n` samples:
/// `k = max(HILL_MIN_TAIL, floor(sqrt(n)))`.
pub fn hill_k(n: u64) -> usize {
    HILL_MIN_TAIL.max((n as f64).sqrt() as usize)
}

/// Hill estimator (Hill 1975) of the tail index from log-weights `ln w_i`.
///
/// Uses `k = max(HILL_MIN_TAIL, floor(sqrt(n)))` upper order statistics; NaN if
/// `n <= k`, infinite if the top `k + 1` weights are equal. The same computation as a
/// [`TopK`] sized by [`TopK::for_hill`] that was pushed every value.
pub fn hill_tail_index(log_w: &[f64]) -> TailIndex {
    let mut top = TopK::for_hill(log_w.len() as u64);
    log_w.iter().for_each(|&l| top.push(l));
    top.hill()
}

/// The `capacity` largest of a stream of values, in descending [`f64::total_cmp`] order
/// (NaN above `+inf`, as in a descending `sort_by(total_cmp)`), and the number of values
/// seen.
///
/// Push: insert in order if the list is not full or the value exceeds the smallest kept
/// one (which is then dropped), `O(capacity)` worst case, `O(1)` for a value below the
/// list. Merge: the `capacity` largest of the union of both lists, which is the list of the
/// union of both streams; exact, commutative and associative. Serializes losslessly,
/// including `-inf` (`ln 0`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopK {
    capacity: usize,
    count: u64,
    #[serde(with = "float_serde::vec")]
    values: Vec<f64>,
}

impl TopK {
    /// Empty list that keeps the `capacity` largest values.
    ///
    /// # Panics
    /// If `capacity == 0`.
    pub fn new(capacity: usize) -> Self {
        assert!(capacity > 0, "a top list keeps at least one value");
        Self {
            capacity,
            count: 0,
            values: Vec::with_capacity(capacity),
        }
    }

    /// Empty list for the Hill estimate over up to `n_total` values: capacity
    /// `hill_k(n_total) + 1`.
    pub fn for_hill(n_total: u64) -> Self {
        Self::new(hill_k(n_total) + 1)
    }

    /// Add one value.
    pub fn push(&mut self, v: f64) {
        self.count += 1;
        if self.values.len() == self.capacity {
            match self.values.last() {
                Some(min) if v.total_cmp(min).is_gt() => {
                    self.values.pop();
                }
                _ => return,
            }
        }
        let at = self.values.partition_point(|y| y.total_cmp(&v).is_ge());
        self.values.insert(at, v);
    }

    /// The list of both streams together.
    ///
    /// # Panics
    /// If the capacities differ.
    pub fn merge(&self, other: &TopK) -> TopK {
        assert_eq!(
            self.capacity, other.capacity,
            "top lists of different capacity (planned counts) cannot be merged"
        );
        let (a, b) = (&self.values, &other.values);
        let mut values = Vec::with_capacity(self.capacity);
        let (mut i, mut j) = (0, 0);
        while values.len() < self.capacity && (i < a.len() || j < b.len()) {
            if j == b.len() || (i < a.len() && a[i].total_cmp(&b[j]).is_ge()) {
                values.push(a[i]);
                i += 1;
            } else {
                values.push(b[j]);
                j += 1;
            }
        }
        TopK {
            capacity: self.capacity,
            count: self.count + other.count,
            values,
        }
    }

    /// Maximum number of values kept.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Number of values pushed (into this list and every list merged into it).
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The kept values, largest first: the `min(count, capacity)` largest seen.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Hill estimate over the values seen: `k = hill_k(count)`,
    /// `gamma = (1/k) sum_{i<k} (l_(i) - l_(k))`, `alpha = 1/gamma`, `se = alpha/sqrt(k)`;
    /// NaN if `count <= k`.
    ///
    /// # Panics
    /// If the list is too short for `k = hill_k(count)`, i.e. more values were pushed than
    /// the capacity was planned for (`capacity <= k < count`).
    pub fn hill(&self) -> TailIndex {
        let k = hill_k(self.count);
        if self.count <= k as u64 {
            return TailIndex {
                alpha: f64::NAN,
                std_error: f64::NAN,
                k,
            };
        }
        assert!(
            self.values.len() > k,
            "top list of capacity {} cannot give the Hill estimate over {} values (k = {k}): \
             more values than planned",
            self.capacity,
            self.count
        );
        let v = &self.values;
        let gamma = v[..k].iter().map(|l| l - v[k]).sum::<f64>() / k as f64;
        let alpha = 1.0 / gamma;
        TailIndex {
            alpha,
            std_error: alpha / (k as f64).sqrt(),
            k,
        }
    }
}

/// Streaming mean of `v_i` ([`Moments`]) with the Hill tail index of `|v_i|` (a [`TopK`]
/// of `ln |v_i|`), for a mean whose error bar needs a finite second moment.
///
/// [`TailMoments::estimate`] is `Moments::estimate` (mean, `sqrt(s^2/n)`, `n_eff = n`)
/// when the tail index of `|v|` exceeds [`FINITE_VARIANCE_TAIL_INDEX`], and otherwise the
/// same mean with an infinite error and a [`NO_ERROR_BAR`] note. Merging is that of
/// `Moments` (associative up to rounding, deterministic for a fixed order) and of `TopK`
/// (exact). Created with the planned total count, which sizes the top list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TailMoments {
    planned: u64,
    moments: Moments,
    log_abs: TopK,
}

impl TailMoments {
    /// Empty accumulator for up to `n_total` samples.
    pub fn new(n_total: u64) -> Self {
        Self {
            planned: n_total,
            moments: Moments::new(),
            log_abs: TopK::for_hill(n_total),
        }
    }

    /// Add one sample.
    ///
    /// # Panics
    /// If more than the planned number of samples are pushed.
    pub fn push(&mut self, v: f64) {
        assert!(
            self.moments.count() < self.planned,
            "more samples than the planned {}",
            self.planned
        );
        self.moments.push(v);
        self.log_abs.push(v.abs().ln());
    }

    /// Combine with the accumulator of other samples of the same plan.
    ///
    /// # Panics
    /// If the planned counts differ or the merged count exceeds them.
    pub fn merge(&self, other: &TailMoments) -> TailMoments {
        assert_eq!(
            self.planned, other.planned,
            "accumulators of different plans"
        );
        let moments = self.moments.merge(&other.moments);
        assert!(
            moments.count() <= self.planned,
            "more samples than the planned {}",
            self.planned
        );
        TailMoments {
            planned: self.planned,
            moments,
            log_abs: self.log_abs.merge(&other.log_abs),
        }
    }

    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.moments.count()
    }

    /// Planned total number of samples.
    pub fn planned(&self) -> u64 {
        self.planned
    }

    /// Mean and variance of the samples.
    pub fn moments(&self) -> &Moments {
        &self.moments
    }

    /// Hill tail index of `|v|` (with `k` from the actual count).
    pub fn tail(&self) -> TailIndex {
        self.log_abs.hill()
    }

    /// [`TailMoments::estimate_named`] with `what = "|v|"`.
    pub fn estimate(&self) -> Estimate {
        self.estimate_named("|v|")
    }

    /// Mean with standard error `sqrt(s^2/n)`, `n_eff = n`, if the Hill tail index of `|v|`
    /// exceeds [`FINITE_VARIANCE_TAIL_INDEX`]; else the mean with an infinite error and
    /// the note `"{NO_ERROR_BAR} (Hill tail index of {what} {alpha:.2})"`.
    pub fn estimate_named(&self, what: &str) -> Estimate {
        let est = self.moments.estimate();
        let tail = self.tail();
        if tail.second_moment_finite() {
            est
        } else {
            Estimate::new(est.value, f64::INFINITY, est.n_eff).with_note(format!(
                "{NO_ERROR_BAR} (Hill tail index of {what} {:.2})",
                tail.alpha
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    /// Values with ties, `-inf` (ln 0) and a NaN, in random order.
    fn awkward(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut v: Vec<f64> = (0..n)
            .map(|_| f64::from(rng.random_range(-50..50_i32)) / 8.0)
            .collect();
        v[3] = f64::NEG_INFINITY;
        v[n / 2] = f64::NAN;
        v
    }

    fn sorted_desc(v: &[f64]) -> Vec<f64> {
        let mut s = v.to_vec();
        s.sort_unstable_by(|a, b| b.total_cmp(a));
        s
    }

    #[test]
    fn top_list_is_the_head_of_the_descending_sort() {
        let v = awkward(1_000, 1);
        for cap in [1, 7, 32, 1_000, 2_000] {
            let mut top = TopK::new(cap);
            v.iter().for_each(|&x| top.push(x));
            let want = sorted_desc(&v);
            let want = &want[..cap.min(v.len())];
            assert_eq!(top.values().len(), want.len());
            assert!(top
                .values()
                .iter()
                .zip(want)
                .all(|(a, b)| a.to_bits() == b.to_bits()));
            assert_eq!(top.count(), 1_000);
        }
    }

    #[test]
    fn merged_lists_equal_the_list_of_the_union() {
        let v = awkward(3_000, 2);
        let push = |s: &[f64]| {
            let mut t = TopK::for_hill(3_000);
            s.iter().for_each(|&x| t.push(x));
            t
        };
        let whole = push(&v);
        let (a, b, c) = (push(&v[..5]), push(&v[5..1_700]), push(&v[1_700..]));
        let left = a.merge(&b).merge(&c);
        let right = a.merge(&b.merge(&c));
        let bits = |t: &TopK| t.values().iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&left), bits(&whole));
        assert_eq!(bits(&right), bits(&whole));
        assert_eq!(bits(&c.merge(&a).merge(&b)), bits(&whole));
        assert_eq!(left.count(), 3_000);
        let empty = TopK::for_hill(3_000);
        assert_eq!(bits(&a.merge(&empty)), bits(&a));
    }

    #[test]
    fn hill_of_top_list_matches_closed_form() {
        // l_(i) = -i/2 for i = 0..=k: gamma = (1/k) sum_{i<k} (k - i)/2 = (k + 1)/4.
        let n = 400;
        let k = hill_k(n);
        assert_eq!(k, 20);
        let mut top = TopK::for_hill(n);
        (0..n).for_each(|i| top.push(-(i as f64) / 2.0));
        let t = top.hill();
        assert_eq!(t.k, k);
        assert_eq!(t.alpha, 4.0 / (k as f64 + 1.0));
        assert_eq!(t.std_error, t.alpha / (k as f64).sqrt());
        let mut few = TopK::for_hill(n);
        (0..HILL_MIN_TAIL).for_each(|i| few.push(i as f64));
        assert!(few.hill().alpha.is_nan(), "n <= k gives NaN");
        few.push(0.0);
        assert!(few.hill().alpha.is_finite(), "n = k + 1 suffices");
    }

    #[test]
    #[should_panic(expected = "more values than planned")]
    fn hill_refuses_an_overfull_list() {
        let mut top = TopK::for_hill(100);
        (0..200).for_each(|i| top.push(f64::from(i)));
        top.hill();
    }

    #[test]
    fn non_finite_values_survive_json() {
        let mut top = TopK::new(4);
        for x in [f64::NEG_INFINITY, 1.5, f64::INFINITY, -2.0e-300] {
            top.push(x);
        }
        let text = serde_json::to_string(&top).expect("serialize");
        assert!(
            text.contains("\"-inf\"") && text.contains("\"inf\""),
            "{text}"
        );
        let back: TopK = serde_json::from_str(&text).expect("deserialize");
        assert_eq!(back, top);
        let mut nan = TopK::new(1);
        nan.push(f64::NAN);
        let text = serde_json::to_string(&nan).expect("serialize");
        let back: TopK = serde_json::from_str(&text).expect("deserialize");
        assert!(
            back.values()[0].is_nan() && text.contains("\"NaN\""),
            "{text}"
        );
        assert!(
            serde_json::from_str::<TopK>(r#"{"capacity":1,"count":1,"values":["x"]}"#).is_err()
        );
    }
}
