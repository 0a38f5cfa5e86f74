//! What a scene's path records ([`SeriesRecorder`]) and how an ensemble of them is
//! accumulated ([`SeriesAccumulator`]) by the reducer.
//!
//! The recorder evaluates the observables at the output times: the model's own phase
//! functions through [`Observe`], Lambda through [`Model::contraction`], and everything built
//! on the information function through [`dissipation_function`] and the path loop's
//! end-point int Omega. The accumulator keeps streaming moments of every observable, and for
//! runs that track the information function the streaming estimators the identities are
//! judged with: the exponential average of int Omega ([`ExpAccumulator`], the same estimator
//! as [`crate::stats::exp_average::ExpAverage::from_samples`]), the tail-checked mean of
//! Omega e^{-int Omega} ([`TailMoments`], as [`crate::identities::omega_weighted`]), and for
//! the conjugate companion run the final-time work values of both directions (BAR needs
//! them all). The TTCF observables (Eq. (28), docs/physics.md 3.6) and the Green-Kubo
//! integral (38) are per-sample running integrals kept by the recorder, so their means and
//! errors are ordinary moments.

use super::path::{PathPoint, Recorder};
use super::reducer::Accumulate;
use crate::dynamics::Model;
use crate::error::SimError;
use crate::identities::information::{
    dissipation_from_rate, dissipation_function, BetaH, Information,
};
use crate::observables::{Observable, Observe};
use crate::stats::exp_average::ExpAccumulator;
use crate::stats::summary::Moments;
use crate::stats::tail::TailMoments;
use serde::{Deserialize, Serialize};

/// One sample's recorded series.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Series {
    /// `values[k][t]`: observable k at output time t.
    pub values: Vec<Vec<f64>>,
    /// int_0^t Omega at each output time (empty unless the information is tracked).
    pub int_omega: Vec<f64>,
    /// Omega(t) of the start's information at each output time (likewise).
    pub omega: Vec<f64>,
}

/// Slack below t = 0 within which an output time counts as the switch (absorbs the
/// round-off of the preparation's stretch ends).
const SWITCH_SLACK: f64 = 1e-9;

/// The running per-sample TTCF estimate A(0) + int_0^t [w(0) A + extra] dtau of Eq. (28)
/// (w(0) = Omega(0); extra: the strain-response term of the exact Lees-Edwards form, else 0),
/// and with w(0) = beta V sigma_xy(0) the Green-Kubo integral of Eq. (38), by the trapezoid
/// rule on the output grid (quadrature error O(interval^2 |A''|) per unit time).
#[derive(Debug, Clone, Copy, Default)]
struct Ttcf {
    /// A(0) and w(0) at the switch, once reached.
    origin: Option<(f64, f64)>,
    /// The integral so far.
    integral: f64,
    /// The last (t, integrand).
    last: (f64, f64),
}

impl Ttcf {
    /// The integral int_0^t [w(0) A + extra] at time t with A(t) = a, w(t) = weight and the
    /// extra integrand: `None` before the switch (the response starts at t = 0), 0 at it.
    fn integrate(&mut self, t: f64, a: f64, weight: f64, extra: f64) -> Option<f64> {
        if t < -SWITCH_SLACK {
            return None;
        }
        match self.origin {
            None => {
                self.origin = Some((a, weight));
                self.last = (t, weight * a + extra);
            }
            Some((_, weight0)) => {
                let rate = weight0 * a + extra;
                let (t_last, rate_last) = self.last;
                self.integral += 0.5 * (t - t_last) * (rate_last + rate);
                self.last = (t, rate);
            }
        }
        Some(self.integral)
    }

    /// The TTCF estimate (28) at time t: A itself before the switch, then
    /// A(0) + int_0^t [Omega(0) A + extra] with Omega(t) = omega.
    fn record(&mut self, t: f64, a: f64, omega: f64, extra: f64) -> f64 {
        match self.integrate(t, a, omega, extra) {
            None => a,
            Some(integral) => self.origin.map_or(a, |(a0, _)| a0) + integral,
        }
    }
}

/// The strain-response term of [`Observable::StressXyTtcfLe`] (docs/physics.md 3.6):
/// gdot1 (beta W(0) A(tau) + dA(tau)/ds), dA/ds the one-sided difference of the companion
/// path tilted by eps and the sample's own path (the companion at eps = 0).
#[derive(Debug, Clone, PartialEq)]
pub struct StrainResponse {
    /// gdot1 beta W(0) of the sample.
    pub gdot_beta_w0: f64,
    /// gdot1.
    pub gdot1: f64,
    /// The tilt eps.
    pub eps: f64,
    /// A at the output times along the path tilted by eps.
    pub tilted: Vec<f64>,
}

impl StrainResponse {
    /// The extra integrand at output index k with A = a (the sample's own path):
    /// gdot1 beta W(0) a + gdot1 (A_eps - a)/eps ([`crate::observables::STRAIN_RESPONSE_TILT`]
    /// gives the truncation of the one-sided difference).
    fn extra(&self, k: usize, a: f64) -> f64 {
        self.gdot_beta_w0 * a + self.gdot1 * (self.tilted[k] - a) / self.eps
    }
}

/// Records one observable at the output times (the companion paths of
/// [`StrainResponse`]).
pub struct BaseSeries {
    /// The observable.
    pub base: Observable,
    /// Its values.
    pub values: Vec<f64>,
}

impl<M> Recorder<M> for BaseSeries
where
    M: Model + Observe<Point = <M as Model>::State>,
{
    fn record(&mut self, model: &M, s: &M::State, at: &PathPoint) -> Result<(), SimError> {
        let mut v = Vec::with_capacity(1);
        model.observe(s, at.t, &[self.base], &mut v);
        self.values.push(v[0]);
        Ok(())
    }
}

/// Records a scene's observables at the output times.
pub struct SeriesRecorder<'a, I> {
    which: &'a [Observable],
    beta: f64,
    info: &'a I,
    tracked: bool,
    row: Vec<f64>,
    ttcf: Vec<Ttcf>,
    /// A TTCF observable still waits for Omega(0) (cleared at the switch).
    awaits_switch: bool,
    strain_response: Option<StrainResponse>,
    records: usize,
    /// What was recorded.
    pub series: Series,
}

impl<'a, I> SeriesRecorder<'a, I> {
    /// A recorder of `which`, with Omega_eq at `beta` and the start's information `info`
    /// (Omega evaluated at every output time if `tracked`, else only at the switch for the
    /// TTCF observables).
    pub fn new(which: &'a [Observable], beta: f64, info: &'a I, tracked: bool) -> Self {
        SeriesRecorder {
            which,
            beta,
            info,
            tracked,
            row: Vec::with_capacity(which.len()),
            ttcf: vec![Ttcf::default(); which.len()],
            awaits_switch: which.iter().any(|o| o.ttcf_of().is_some()),
            strain_response: None,
            records: 0,
            series: Series {
                values: vec![Vec::new(); which.len()],
                ..Series::default()
            },
        }
    }
}

impl<I> SeriesRecorder<'_, I> {
    /// With the strain-response term of [`Observable::StressXyTtcfLe`].
    pub fn with_strain_response(mut self, response: StrainResponse) -> Self {
        self.strain_response = Some(response);
        self
    }
}

impl<M, I> Recorder<M> for SeriesRecorder<'_, I>
where
    M: Model + Observe<Point = <M as Model>::State>,
    I: Information<M>,
{
    fn record(&mut self, model: &M, s: &M::State, at: &PathPoint) -> Result<(), SimError> {
        self.row.clear();
        model.observe(s, at.t, self.which, &mut self.row);
        let at_switch = self.awaits_switch && at.t >= -SWITCH_SLACK;
        // Lambda once per record, for Omega, Omega_eq and the contraction itself: the path
        // loop's where it has it (the value int Lambda took here), else the model's.
        let lambda = std::cell::OnceCell::new();
        let contraction =
            || *lambda.get_or_init(|| at.contraction.unwrap_or_else(|| model.contraction(s, at.t)));
        let omega = match at.info_rate {
            Some(rate) if self.tracked => dissipation_from_rate(rate, contraction()),
            _ if self.tracked || at_switch => dissipation_function(self.info, model, s, at.t),
            _ => f64::NAN,
        };
        self.awaits_switch &= !at_switch;
        for (k, o) in self.which.iter().enumerate() {
            let v = match o {
                Observable::Contraction => contraction(),
                Observable::OmegaEq => dissipation_from_rate(
                    BetaH(self.beta).time_derivative(model, s, at.t),
                    contraction(),
                ),
                Observable::Omega => omega,
                Observable::IntContraction => at.int_lambda,
                Observable::IntOmega => at.int_omega,
                Observable::IftWeight => (-at.int_omega).exp(),
                Observable::OmegaWeighted => omega * (-at.int_omega).exp(),
                Observable::StressXyTtcf | Observable::EnergyTtcf | Observable::StressXyTtcfLe => {
                    let mut a = Vec::with_capacity(1);
                    let base = o.ttcf_of().expect("a TTCF observable");
                    model.observe(s, at.t, &[base], &mut a);
                    let extra = match (&self.strain_response, o.needs_strain_response()) {
                        (Some(r), true) => r.extra(self.records, a[0]),
                        (None, true) => f64::NAN,
                        (_, false) => 0.0,
                    };
                    self.ttcf[k].record(at.t, a[0], omega, extra)
                }
                Observable::GreenKuboViscosity => {
                    let mut sigma = Vec::with_capacity(1);
                    model.observe(s, at.t, &[Observable::StressXy], &mut sigma);
                    let beta_v = self.beta * model.volume().unwrap_or(f64::NAN);
                    self.ttcf[k]
                        .integrate(at.t, sigma[0], beta_v * sigma[0], 0.0)
                        .unwrap_or(0.0)
                }
                _ => self.row[k],
            };
            if !v.is_finite() {
                return Err(non_finite(*o, v, at));
            }
            self.series.values[k].push(v);
        }
        if self.tracked {
            self.series.int_omega.push(at.int_omega);
            self.series.omega.push(omega);
        }
        self.records += 1;
        Ok(())
    }

    /// Omega at every output time when I is tracked.
    fn wants_info_rate(&self) -> bool {
        self.tracked
    }
}

/// The error of a non-finite observable at a finite phase point (the path loop checks the
/// point every step), with what it most likely means.
fn non_finite(o: Observable, value: f64, at: &PathPoint) -> SimError {
    let cause = match o {
        Observable::IftWeight | Observable::OmegaWeighted if at.int_omega.is_finite() => format!(
            "e^{{-int Omega}} overflows double precision at int Omega = {:.4e}; record `int_omega` instead",
            at.int_omega
        ),
        _ if o.needs_information() && !at.int_omega.is_finite() => "int Omega is not finite at a finite phase point: the information I(Gamma) could not be evaluated (for a start prepared over t0 > 0: its backward flow over t0, the conjugate anti-dissipative dynamics, blew up; reduce t0, zeta or dt)".to_string(),
        _ => "the phase point is finite, so the observable overflowed: a parameter (zeta, beta, k, the shear rate) many orders of magnitude from the others".to_string(),
    };
    SimError::NonFinite {
        step: at.step,
        time: at.t,
        observable: o.name(),
        value,
        cause,
    }
}

/// One sample of a scene: its index, its series and, with the conjugate companion run, the
/// work int_0^T Omega of its reverse path.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleRecord {
    /// The sample's index in the run (which statistical unit it belongs to).
    pub index: u64,
    /// The forward path's series.
    pub series: Series,
    /// int_0^T Omega of the conjugate path started canonical at the final strain/protocol.
    pub reverse_work: Option<f64>,
}

/// What every accumulator of a run shares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeriesContext {
    /// Samples planned for the whole run (the streaming tail estimators size their
    /// order-statistics buffers from it).
    pub samples: u64,
    /// Keep every sample's series.
    pub keep_series: bool,
    /// Samples per statistical unit ([`crate::plan::Plan::statistical_unit`]): 1 for
    /// independent starts; 2 for reflected pairs; the starts of a shared chain (with pairs,
    /// the least common multiple), whose consecutive starts are correlated. Samples
    /// `[k u, (k + 1) u)` form unit k, and every statistic is over the unit means, so the
    /// error bars are those of independent units.
    pub unit: u64,
}

/// Forward and reverse works at the last output time, in sample order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Works {
    /// int_0^T Omega of each forward path.
    pub forward: Vec<f64>,
    /// int_0^T Omega of each conjugate path.
    pub reverse: Vec<f64>,
}

/// Streaming statistics of a set of samples (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeriesAccumulator {
    /// `moments[k][t]` of observable k at output time t.
    pub moments: Vec<Vec<Moments>>,
    /// Every sample's `values` (empty unless kept).
    pub per_sample: Vec<Vec<Vec<f64>>>,
    /// `<e^{-int_0^t Omega}>` per output time (empty unless tracked).
    pub ift: Vec<ExpAccumulator>,
    /// `<Omega(t) e^{-int_0^t Omega}>` per output time (empty unless tracked).
    pub omega_weighted: Vec<TailMoments>,
    /// `<Omega(t)>` per output time (empty unless tracked).
    pub omega: Vec<Moments>,
    /// `<int_0^t Omega>` per output time (empty unless tracked).
    pub int_omega: Vec<Moments>,
    /// The works of the conjugate companion run.
    pub works: Option<Works>,
    /// The statistical units this accumulator's samples only partly cover, in sample order:
    /// at most the one it began inside of and the one it ends inside of. A merge completes
    /// the unit where two accumulators meet.
    #[serde(default)]
    open: Vec<OpenUnit>,
}

/// The running sums of a statistical unit's samples so far: every field the streaming
/// estimators take, summed in sample order, and for the IFT weight e^{-int Omega} the sum
/// sum e^{-(x - low)} below the smallest exponent `low` (no overflow).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct OpenUnit {
    /// Unit index (sample index / unit size).
    unit: u64,
    /// Samples per unit.
    size: u64,
    /// Samples of the unit summed so far.
    count: u64,
    values: Vec<Vec<f64>>,
    int_omega: Vec<f64>,
    omega: Vec<f64>,
    omega_weighted: Vec<f64>,
    ift_low: Vec<f64>,
    ift_sum: Vec<f64>,
}

/// A closed statistical unit: the means of its samples, and the exponent x of the IFT
/// weight e^{-x}, -ln of the unit's mean weight (so the IFT accumulator averages the units'
/// mean weights; for one sample x = int Omega itself).
struct UnitMean {
    values: Vec<Vec<f64>>,
    int_omega: Vec<f64>,
    omega: Vec<f64>,
    ift_exponent: Vec<f64>,
    omega_weighted: Vec<f64>,
}

impl OpenUnit {
    /// Sample `index` as the first sample so far of its unit of `size`.
    fn of(index: u64, size: u64, s: &Series) -> Self {
        OpenUnit {
            unit: index / size,
            size,
            count: 1,
            values: s.values.clone(),
            int_omega: s.int_omega.clone(),
            omega: s.omega.clone(),
            omega_weighted: s
                .omega
                .iter()
                .zip(&s.int_omega)
                .map(|(o, x)| o * (-x).exp())
                .collect(),
            ift_low: s.int_omega.clone(),
            ift_sum: vec![1.0; s.int_omega.len()],
        }
    }

    /// Add the sums of the next samples of the same unit.
    fn absorb(&mut self, next: OpenUnit) {
        debug_assert_eq!(self.unit, next.unit);
        let add = |a: &mut Vec<f64>, b: &[f64]| a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
        for (a, b) in self.values.iter_mut().zip(&next.values) {
            add(a, b);
        }
        add(&mut self.int_omega, &next.int_omega);
        add(&mut self.omega, &next.omega);
        add(&mut self.omega_weighted, &next.omega_weighted);
        for k in 0..self.ift_low.len() {
            let (low, sum) = (next.ift_low[k], next.ift_sum[k]);
            if low < self.ift_low[k] {
                self.ift_sum[k] = self.ift_sum[k] * (-(self.ift_low[k] - low)).exp() + sum;
                self.ift_low[k] = low;
            } else {
                self.ift_sum[k] += sum * (-(low - self.ift_low[k])).exp();
            }
        }
        self.count += next.count;
    }

    /// The unit's means.
    fn close(self) -> UnitMean {
        let n = self.count as f64;
        let mean = |x: Vec<f64>| -> Vec<f64> { x.into_iter().map(|x| x / n).collect() };
        UnitMean {
            values: self.values.into_iter().map(mean).collect(),
            int_omega: mean(self.int_omega),
            omega: mean(self.omega),
            ift_exponent: self
                .ift_low
                .iter()
                .zip(&self.ift_sum)
                .map(|(low, sum)| low - (sum / n).ln())
                .collect(),
            omega_weighted: mean(self.omega_weighted),
        }
    }
}

impl SeriesAccumulator {
    /// Push a closed unit into the streaming statistics.
    fn push_unit(&mut self, unit: UnitMean) {
        for (m, v) in self.moments.iter_mut().zip(&unit.values) {
            m.iter_mut().zip(v).for_each(|(m, &x)| m.push(x));
        }
        for k in 0..unit.int_omega.len() {
            self.ift[k].push(unit.ift_exponent[k]);
            self.omega_weighted[k].push(unit.omega_weighted[k]);
            self.omega[k].push(unit.omega[k]);
            self.int_omega[k].push(unit.int_omega[k]);
        }
    }

    /// Append `next` (the samples that follow) to the last open unit if it is the same
    /// unit, else open it; close the last unit once it holds all its samples.
    fn extend_open(&mut self, next: OpenUnit) {
        match self.open.last_mut() {
            Some(last) if last.unit == next.unit => last.absorb(next),
            _ => self.open.push(next),
        }
        if self.open.last().is_some_and(|u| u.count == u.size) {
            let done = self.open.pop().expect("an open unit").close();
            self.push_unit(done);
        }
    }

    /// The statistical units this accumulator leaves open (for shape checks).
    pub fn open_units(&self) -> usize {
        self.open.len()
    }
}

impl Accumulate for SeriesAccumulator {
    type Sample = SampleRecord;
    type Context = SeriesContext;

    fn first(ctx: &SeriesContext, sample: SampleRecord) -> Self {
        let s = &sample.series;
        let times = s.values.first().map_or(s.int_omega.len(), Vec::len);
        let tracked = !s.int_omega.is_empty();
        let per_time = |n: usize| if tracked { n } else { 0 };
        let mut acc = SeriesAccumulator {
            moments: vec![vec![Moments::new(); times]; s.values.len()],
            per_sample: Vec::new(),
            ift: vec![ExpAccumulator::new(ctx.samples); per_time(times)],
            omega_weighted: vec![TailMoments::new(ctx.samples); per_time(times)],
            omega: vec![Moments::new(); per_time(times)],
            int_omega: vec![Moments::new(); per_time(times)],
            works: sample.reverse_work.map(|_| Works::default()),
            open: Vec::new(),
        };
        acc.push(ctx, sample);
        acc
    }

    fn push(&mut self, ctx: &SeriesContext, sample: SampleRecord) {
        if ctx.keep_series {
            self.per_sample.push(sample.series.values.clone());
        }
        if let (Some(w), Some(r)) = (self.works.as_mut(), sample.reverse_work) {
            w.forward
                .push(sample.series.int_omega.last().copied().unwrap_or(f64::NAN));
            w.reverse.push(r);
        }
        self.extend_open(OpenUnit::of(sample.index, ctx.unit, &sample.series));
    }

    fn merge(mut self, next: Self) -> Self {
        let mut rest = next.open.into_iter();
        // The unit where the two meet is completed first: its samples precede every unit
        // `next` closed.
        if let Some(first) = rest.next() {
            self.extend_open(first);
        }
        for (a, b) in self.moments.iter_mut().zip(&next.moments) {
            a.iter_mut().zip(b).for_each(|(a, b)| *a = a.merge(b));
        }
        let merge_all = |a: &mut Vec<Moments>, b: &[Moments]| {
            a.iter_mut().zip(b).for_each(|(a, b)| *a = a.merge(b));
        };
        merge_all(&mut self.omega, &next.omega);
        merge_all(&mut self.int_omega, &next.int_omega);
        for (a, b) in self.ift.iter_mut().zip(&next.ift) {
            *a = a.merge(b);
        }
        for (a, b) in self.omega_weighted.iter_mut().zip(&next.omega_weighted) {
            *a = a.merge(b);
        }
        if let (Some(a), Some(b)) = (self.works.as_mut(), next.works) {
            a.forward.extend(b.forward);
            a.reverse.extend(b.reverse);
        }
        self.per_sample.extend(next.per_sample);
        self.open.extend(rest);
        self
    }
}

/// What an accumulator of a run must look like: read from a shard file, it is checked
/// against this before it is merged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccumulatorShape {
    /// Recorded observables.
    pub observables: usize,
    /// Output times.
    pub times: usize,
    /// The information function is tracked (the identity estimators are present).
    pub tracked: bool,
    /// The conjugate companion run's works are present.
    pub conjugate: bool,
    /// Every sample's series is kept.
    pub keep_series: bool,
    /// Samples per statistical unit ([`SeriesContext::unit`]).
    pub unit: u64,
}

impl SeriesAccumulator {
    /// Check that this accumulator has `shape` and holds the samples `[first, last)`: the
    /// statistical units wholly inside the range closed, the one or two it cuts open. The
    /// error names the field that differs.
    pub fn check_shape(
        &self,
        shape: &AccumulatorShape,
        first: u64,
        last: u64,
    ) -> Result<(), String> {
        let samples = last - first;
        let per_time = if shape.tracked { shape.times } else { 0 };
        let lengths = [
            ("moments", self.moments.len(), shape.observables),
            ("ift", self.ift.len(), per_time),
            ("omega_weighted", self.omega_weighted.len(), per_time),
            ("omega", self.omega.len(), per_time),
            ("int_omega", self.int_omega.len(), per_time),
            (
                "per_sample",
                self.per_sample.len(),
                if shape.keep_series {
                    samples as usize
                } else {
                    0
                },
            ),
        ];
        for (field, got, want) in lengths {
            if got != want {
                return Err(format!(
                    "field `{field}` has {got} entries, expected {want}"
                ));
            }
        }
        let u = shape.unit;
        let (lo, hi) = (first.div_ceil(u), last / u);
        let units = hi.saturating_sub(lo);
        let open = if hi < lo {
            1
        } else {
            usize::from(!first.is_multiple_of(u)) + usize::from(!last.is_multiple_of(u))
        };
        if self.open.len() != open {
            return Err(format!(
                "field `open` has {} partly covered units, the samples {first}..{last} cut {open}",
                self.open.len()
            ));
        }
        let counts = self
            .moments
            .iter()
            .flatten()
            .chain(&self.omega)
            .chain(&self.int_omega)
            .map(Moments::count)
            .chain(self.ift.iter().map(ExpAccumulator::count))
            .chain(self.omega_weighted.iter().map(TailMoments::count));
        for (k, m) in self.moments.iter().enumerate() {
            if m.len() != shape.times {
                return Err(format!(
                    "field `moments[{k}]` has {} output times, expected {}",
                    m.len(),
                    shape.times
                ));
            }
        }
        if let Some(c) = counts.into_iter().find(|&c| c != units) {
            return Err(format!(
                "an accumulator holds {c} statistical units, the node covers {units}"
            ));
        }
        if let Some((k, s)) =
            self.per_sample.iter().enumerate().find(|(_, s)| {
                s.len() != shape.observables || s.iter().any(|v| v.len() != shape.times)
            })
        {
            return Err(format!(
                "field `per_sample[{k}]` does not have {} observables x {} times ({} rows)",
                shape.observables,
                shape.times,
                s.len()
            ));
        }
        match (&self.works, shape.conjugate) {
            (None, false) => Ok(()),
            (Some(w), true)
                if w.forward.len() == samples as usize && w.reverse.len() == samples as usize =>
            {
                Ok(())
            }
            _ => Err(format!(
                "field `works` does not hold {samples} forward and reverse works{}",
                if shape.conjugate {
                    ""
                } else {
                    " (none expected)"
                }
            )),
        }
    }
}
