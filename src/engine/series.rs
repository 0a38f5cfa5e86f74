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
//! them all).

use super::path::{PathPoint, Recorder};
use super::reducer::Accumulate;
use crate::dynamics::Model;
use crate::error::SimError;
use crate::identities::information::{dissipation_function, BetaH, Information};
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

/// Records a scene's observables at the output times.
pub struct SeriesRecorder<'a, I> {
    which: &'a [Observable],
    beta: f64,
    info: &'a I,
    tracked: bool,
    row: Vec<f64>,
    /// What was recorded.
    pub series: Series,
}

impl<'a, I> SeriesRecorder<'a, I> {
    /// A recorder of `which`, with Omega_eq at `beta` and the start's information `info`
    /// (evaluated only if `tracked`).
    pub fn new(which: &'a [Observable], beta: f64, info: &'a I, tracked: bool) -> Self {
        SeriesRecorder {
            which,
            beta,
            info,
            tracked,
            row: Vec::with_capacity(which.len()),
            series: Series {
                values: vec![Vec::new(); which.len()],
                ..Series::default()
            },
        }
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
        let omega = if self.tracked {
            dissipation_function(self.info, model, s, at.t)
        } else {
            f64::NAN
        };
        for (k, o) in self.which.iter().enumerate() {
            let v = match o {
                Observable::Contraction => model.contraction(s, at.t),
                Observable::OmegaEq => dissipation_function(&BetaH(self.beta), model, s, at.t),
                Observable::Omega => omega,
                Observable::IntContraction => at.int_lambda,
                Observable::IntOmega => at.int_omega,
                Observable::IftWeight => (-at.int_omega).exp(),
                Observable::OmegaWeighted => omega * (-at.int_omega).exp(),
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
        Ok(())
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

/// One sample of a scene: its series and, with the conjugate companion run, the work
/// int_0^T Omega of its reverse path.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleRecord {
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
        };
        acc.push(ctx, sample);
        acc
    }

    fn push(&mut self, ctx: &SeriesContext, sample: SampleRecord) {
        let s = sample.series;
        for (m, v) in self.moments.iter_mut().zip(&s.values) {
            m.iter_mut().zip(v).for_each(|(m, &x)| m.push(x));
        }
        for (k, (&x, &o)) in s.int_omega.iter().zip(&s.omega).enumerate() {
            self.ift[k].push(x);
            self.omega_weighted[k].push(o * (-x).exp());
            self.omega[k].push(o);
            self.int_omega[k].push(x);
        }
        if let (Some(w), Some(r)) = (self.works.as_mut(), sample.reverse_work) {
            w.forward
                .push(s.int_omega.last().copied().unwrap_or(f64::NAN));
            w.reverse.push(r);
        }
        if ctx.keep_series {
            self.per_sample.push(s.values);
        }
    }

    fn merge(mut self, next: Self) -> Self {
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
}

impl SeriesAccumulator {
    /// Check that this accumulator has `shape` and holds `samples` samples; the error names
    /// the field that differs.
    pub fn check_shape(&self, shape: &AccumulatorShape, samples: u64) -> Result<(), String> {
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
        if let Some(c) = counts.into_iter().find(|&c| c != samples) {
            return Err(format!(
                "an accumulator holds {c} samples, the node covers {samples}"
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
