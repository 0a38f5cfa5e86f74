//! The information function of a start prepared by a stretch t0 of the first dynamics
//! (paper Eq. (40); docs/physics.md 3.7).
//!
//! The ensemble is canonical at strain 0 at time -t0 and runs the first dynamics (gdot0)
//! until 0. Its density at time 0 is the push-forward, so
//!
//! ```text
//! I(Gamma) = beta H(Gamma_0(-t0)) + int_{-t0}^0 Lambda(Gamma_0(u)) du       (3.7, = (40))
//! ```
//!
//! with Gamma_0(u) the flow of the first dynamics. [`PreparedStart::value`] evaluates it by
//! running the first dynamics backward through the one path loop: flip the momenta, run the
//! conjugate dynamics (zeta -> -zeta, gdot0 -> -gdot0) on the preparation's own step lattice,
//! flip again (docs/physics.md 3.4). Along the conjugate path Gamma*, with I^c = beta H,
//! the path loop's end-point integral is int Omega^c = beta H(Gamma*_end) - beta H(Gamma) -
//! int Lambda^c, and Lambda^c(T Gamma) = -Lambda(Gamma), H(T Gamma) = H(Gamma); hence
//! I(Gamma) = beta H(Gamma) + int Omega^c. The symmetric leapfrog makes the discrete backward
//! map the inverse of the forward one up to round-off, so at the end of the actual
//! preparation I(Gamma(0)) reproduces beta H(Gamma(-t0)) + int Lambda of the forward run.
//!
//! During the preparation (t in [-t0, 0)) the information is that of the evolving ensemble
//! itself, I_t(Gamma) = beta H(Gamma_0(-(t + t0))) + int Lambda over the last t + t0: its
//! Omega vanishes identically (d I_t/dt = Lambda along the flow), so the path loop's int Omega,
//! referred to I = beta H at -t0, is int_0^t Omega from t = 0 on (and 0 before).

use super::information::{BetaH, Information};
use crate::dynamics::{
    derivative_along_flow, LeapfrogTangent, PhasePoint, Split, TangentIntegrator,
};
use crate::engine::path::{run_path, FixedSteps, LastPoint};
use crate::error::SimError;
use crate::integrators::{Integrator, Leapfrog};
use crate::protocol::{Segment, Stretch};

/// Largest Lyapunov exponent (per unit time) assumed for the paper's system along the
/// backward flow: measured 0.34-0.44 forward and backward from canonical starts at
/// beta = 250, gdot0 = 0.1 (tests/backward_stability.rs, Benettin over 30 time units), and
/// 0.40-0.55 from the growth of the error of I between t0 = 40, 60 and 80 (the cell heats).
pub const PREPARED_START_LYAPUNOV: f64 = 0.5;

/// Round-off error of I (units of kT) after a short backward flow: measured <= 5e-14 at
/// t0 <= 5 and 3e-13 at t0 = 10 (tests/backward_stability.rs); I ~ beta H ~ 60.
pub const PREPARED_START_ROUNDOFF: f64 = 1e-13;

/// Accuracy of I (units of kT) required of a prepared start: well below the statistical
/// error of any Delta F the harness can measure (>= 0.005 kT at 10^5 samples, Sec. 4).
pub const PREPARED_START_ACCURACY: f64 = 1e-3;

/// The longest preparation t0 for which I is computable to [`PREPARED_START_ACCURACY`] in
/// double precision: round-off grows like e^{lambda t0}, so
/// t0_max = ln(ACCURACY / ROUNDOFF) / LYAPUNOV = ln(1e10)/0.5 = 46.1. Measured: the error of
/// I is 3.6e-7 at t0 = 40, 1.0e-3 at t0 = 60 and 67 kT at t0 = 80
/// (tests/backward_stability.rs); `plan` refuses longer preparations.
pub const PREPARED_START_T0_LIMIT: f64 = 46.0;

/// The information of a start prepared by leapfrog steps of `first` on the lattice
/// `preparation` (the stretches from -t0 to 0) from a canonical ensemble at `beta`
/// (Eq. (40)), for the run that continues with `second` from t = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedStart<M> {
    /// Inverse temperature of the canonical ensemble at -t0.
    pub beta: f64,
    /// The first dynamics (gdot0), run backward.
    pub first: M,
    /// The second dynamics (gdot1): Omega from t = 0 on is its rate of I.
    pub second: M,
    /// The preparation's stretches, in forward order from -t0 to 0: the backward flow runs
    /// them in reverse, so that the discrete backward map inverts the forward one.
    pub preparation: Vec<Stretch>,
    /// From t = 0 on, the backward flow takes ceil(n / `backward_stride`) equal steps over
    /// t0 instead of the preparation's n (docs/physics.md 3.7(h)): I and its rate then carry
    /// the O(dt^2) error of the coarser map (second order in its step), and int Omega at t = 0
    /// is that error instead of round-off. 1: the preparation's own lattice, the exact
    /// inverse. Before t = 0 the preparation's own lattice always.
    pub backward_stride: u64,
    /// Drop the int Lambda term of I (a deliberately wrong information: negative control).
    pub drop_contraction: bool,
    /// How the pointwise Omega is taken from t = 0 on.
    pub rate: PointwiseRate,
}

/// How dI/dt along the second dynamics is evaluated for t >= 0 (docs/physics.md 3.7(b), (e),
/// (f)). All but `PaperDifference` use the exact iL1 I = iL0 I + (iL1 - iL0) I with
/// iL0 I(Gamma) = beta Hdot_0(Gamma_0(-t0)) + Lambda(Gamma) - Lambda(Gamma_0(-t0)), so
/// Omega = Omega_eq(Gamma_0(-t0)) + d/deps I(Gamma + eps w), w = v1 - v0 ((gdot1 - gdot0) G);
/// they differ in how that last derivative is taken (none at all when gdot1 = gdot0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointwiseRate {
    /// The paper's finite difference (Sec. IV B) of I along the second dynamics, dtau = 1e-5.
    /// I of the discrete map is only piecewise smooth (the spring force's kink at r = d is
    /// sampled at the step lattice of the backward path), so this misses the continuous rate
    /// by O(dt) per contact event, erratically in dtau (tests/prepared_start.rs).
    PaperDifference,
    /// d/deps I(Gamma + eps w) by the central difference with step
    /// [`crate::dynamics::FLOW_DIFF_STEP`] of the discrete-map I (three backward runs).
    ShearGenerator,
    /// d/deps I(Gamma + eps w) by the naive tangent of the backward flow (the linearised
    /// step maps, no events): d int Lambda = 0 and no dashpot saltation, so it misses the
    /// contact on/off events (a negative control, tests/pointwise_omega.rs).
    NaiveTangent,
    /// d/deps I(Gamma + eps w) by the event-timed tangent of the backward flow (3.7(f)):
    /// one backward run with its tangent. The default: it converges to the continuous rate
    /// with the step of the backward path, while the differences of the discrete-map I do not
    /// (measured in docs/physics.md 3.7(f), tests/pointwise_omega.rs).
    EventTangent,
}

/// The dot product of two phase points, coordinate by coordinate.
fn dot<S: PhasePoint>(a: &S, b: &S) -> f64 {
    a.coordinates()
        .iter()
        .zip(b.coordinates())
        .map(|(x, y)| x * y)
        .sum()
}

/// Slack for "this stretch ends at or before t" (absorbs the round-off of stretch ends).
const LATTICE_SLACK: f64 = 1e-9;

impl<M: Split + Clone> PreparedStart<M> {
    /// t0, the length of the preparation.
    pub fn t0(&self) -> f64 {
        self.preparation.iter().map(|s| s.steps as f64 * s.dt).sum()
    }

    /// The stretches of the backward flow whose information holds at time t, in the order
    /// they are run (the preparation's stretches that end by t, reversed, from time 0): all
    /// of them from t = 0 on.
    fn backward_lattice(&self, t: f64) -> Vec<Stretch> {
        if t >= 0.0 && self.backward_stride > 1 {
            let steps: u64 = self.preparation.iter().map(|s| s.steps).sum();
            let coarse = steps.div_ceil(self.backward_stride);
            return vec![Stretch {
                start: 0.0,
                steps: coarse,
                dt: self.t0() / coarse as f64,
            }];
        }
        let mut from = 0.0;
        self.preparation
            .iter()
            .filter(|s| t >= 0.0 || s.start + s.steps as f64 * s.dt <= t + LATTICE_SLACK)
            .rev()
            .map(|s| {
                let b = Stretch { start: from, ..*s };
                from += s.steps as f64 * s.dt;
                b
            })
            .collect()
    }

    /// Gamma_0(-tau) and int_{-tau}^0 Lambda(Gamma_0(u)) du of the backward flow of the first
    /// dynamics from `s` over the stretches `lattice` (tau their total length), or `None` if
    /// the conjugate flow failed (a blow-up).
    pub fn backward(&self, s: &M::State, lattice: Vec<Stretch>) -> Option<(M::State, f64)> {
        let (x, int_lambda) = self.conjugate_path(s, lattice, &mut Leapfrog::new()).ok()?;
        Some((self.first.time_reversal(&x), int_lambda))
    }

    /// The end of the conjugate path from the time-reversed `s` over `lattice` (still time
    /// reversed) run by `integrator`, and int_{-tau}^0 Lambda of the backward flow.
    ///
    /// # Errors
    /// The conjugate path's own error (its step counted from the start of the backward flow,
    /// its particle and cause).
    fn conjugate_path<G: Integrator<M>>(
        &self,
        s: &M::State,
        lattice: Vec<Stretch>,
        integrator: &mut G,
    ) -> Result<(M::State, f64), SimError> {
        let mut x = self.first.time_reversal(s);
        if lattice.is_empty() {
            return Ok((x, 0.0));
        }
        let conj = self.first.conjugate();
        let segments = [Segment {
            gdot: f64::NAN,
            stretches: lattice,
        }];
        let mut last = LastPoint(None);
        run_path(
            |_| conj.clone(),
            integrator,
            &BetaH(self.beta),
            &FixedSteps,
            &segments,
            &mut x,
            &mut last,
        )?;
        // int Lambda^c along the conjugate path is minus int Lambda along the backward flow
        // (run_path records at least the end of its last stretch).
        let end = last.0.expect("run_path records the end of every stretch");
        Ok((x, -end.int_lambda))
    }

    /// Gamma_0(-t0) and int_{-t0}^0 Lambda of the full backward flow from `s`.
    pub fn past(&self, s: &M::State) -> Option<(M::State, f64)> {
        self.backward(s, self.backward_lattice(0.0))
    }

    /// I(Gamma) of Eq. (40) at t = 0: the full backward flow over t0.
    pub fn at_switch(&self, s: &M::State) -> f64 {
        self.information(&self.first, s, 0.0)
    }

    /// I_t(Gamma): beta H at the end of the backward flow plus int Lambda over it (NaN if the
    /// backward flow blows up).
    pub fn information(&self, model: &M, s: &M::State, t: f64) -> f64 {
        let lattice = self.backward_lattice(t);
        self.information_of(model, self.backward(s, lattice).as_ref(), t)
    }

    /// beta H(Gamma_0(-tau)) + int Lambda from the end of a backward flow `past` (its state
    /// and int_{-tau}^0 Lambda), NaN if it failed.
    fn information_of(&self, model: &M, past: Option<&(M::State, f64)>, t: f64) -> f64 {
        match past {
            Some((past, int_lambda)) => {
                let lambda = if self.drop_contraction {
                    0.0
                } else {
                    *int_lambda
                };
                self.beta * model.energy(past, t) + lambda
            }
            None => f64::NAN,
        }
    }
}

impl<M: LeapfrogTangent + Clone> Information<M> for PreparedStart<M> {
    /// I_t(Gamma) ([`PreparedStart::information`]).
    fn value(&self, model: &M, s: &M::State, t: f64) -> f64 {
        self.information(model, s, t)
    }

    /// dI/dt: during the preparation Lambda (Omega = 0, the ensemble's own information);
    /// from t = 0 on the rate along the second dynamics by [`PreparedStart::rate`] (also at
    /// t = 0, where the path loop records with the first dynamics).
    fn time_derivative(&self, model: &M, s: &M::State, t: f64) -> f64 {
        if t < 0.0 {
            return model.contraction(s, t);
        }
        let value = |x: &M::State| self.value(&self.second, x, 0.0);
        match self.rate {
            PointwiseRate::PaperDifference => {
                derivative_along_flow(&self.second, s, t, |x, _| value(x))
            }
            PointwiseRate::ShearGenerator => {
                let shear = match self.shear_direction(s) {
                    Some(w) => self.central_difference(s, &w, value),
                    None => 0.0,
                };
                self.along_first(s, self.past(s).as_ref()) + shear
            }
            PointwiseRate::NaiveTangent => self.tangent_rate::<false>(&self.second, s, 0.0).1,
            PointwiseRate::EventTangent => self.tangent_rate::<true>(&self.second, s, 0.0).1,
        }
    }

    /// I and dI/dt: with a tangent rate from t = 0 on, both from its one backward run (the
    /// tangent integrator steps the state exactly as the leapfrog, so I is bitwise
    /// [`PreparedStart::information`]); else [`Information::value`] and
    /// [`Information::time_derivative`].
    fn value_and_rate(&self, model: &M, s: &M::State, t: f64) -> (f64, f64) {
        match self.rate {
            PointwiseRate::NaiveTangent if t >= 0.0 => self.tangent_rate::<false>(model, s, t),
            PointwiseRate::EventTangent if t >= 0.0 => self.tangent_rate::<true>(model, s, t),
            _ => (self.value(model, s, t), self.time_derivative(model, s, t)),
        }
    }

    /// At the switch t = 0 with a coarser backward lattice: I from then on is the coarse
    /// map's, whose value at Gamma(0) differs from the preparation's beta H(Gamma(-t0)) +
    /// int Lambda by its O(dt_b^2) error, so int_0^t Omega is referred to it
    /// (docs/physics.md 3.7(h)). With the preparation's own lattice the two agree to
    /// round-off and nothing is re-referred.
    fn rereferences_at(&self, t: f64) -> bool {
        self.backward_stride > 1 && t.abs() <= LATTICE_SLACK
    }

    /// The error that stopped the backward flow of I_t(Gamma) (rerun without a tangent),
    /// with its step counted from the start of the backward flow; `None` if it runs.
    fn failure(&self, _model: &M, s: &M::State, t: f64) -> Option<SimError> {
        let lattice = self.backward_lattice(t);
        let tau: f64 = lattice.iter().map(|b| b.steps as f64 * b.dt).sum();
        let error = self
            .conjugate_path(s, lattice, &mut Leapfrog::new())
            .err()?;
        let SimError::BlowUp {
            step,
            time,
            particle,
            cause,
        } = error
        else {
            return Some(error);
        };
        Some(SimError::BlowUp {
            step,
            time,
            particle,
            cause: format!(
                "in the backward flow over {tau} time units that evaluates I (the conjugate, anti-dissipative first dynamics; step and t counted along it): {cause}"
            ),
        })
    }
}

impl<M: LeapfrogTangent + Clone> PreparedStart<M> {
    /// iL0 I(Gamma) = beta Hdot_0(Gamma_0(-t0)) - Lambda(Gamma_0(-t0)) + Lambda(Gamma)
    /// (3.7(b)) from the backward flow's end `past` (NaN if it failed).
    fn along_first(&self, s: &M::State, past: Option<&(M::State, f64)>) -> f64 {
        let Some((past, _)) = past else {
            return f64::NAN;
        };
        let t0 = self.t0();
        self.beta * self.first.energy_rate(past, -t0) - self.first.contraction(past, -t0)
            + self.first.contraction(s, 0.0)
    }

    /// I(Gamma) (energy of `model` at `t`) and iL0 I + d/deps I(Gamma + eps w), both from one
    /// backward run carrying the tangent along w (or without one when w = 0).
    ///
    /// With the event-timed tangent and the preparation's own lattice, a gradient the
    /// preparation carried forward to `s` ([`LeapfrogTangent::prepared_gradient`],
    /// docs/physics.md 3.7(g)) replaces the backward run: dI . w = <gradient, w>,
    /// I = beta H(Gamma(-t0)) + int Lambda of the preparation.
    fn tangent_rate<const EVENTS: bool>(&self, model: &M, s: &M::State, t: f64) -> (f64, f64) {
        let carried = (EVENTS && self.backward_stride == 1)
            .then(|| {
                self.first
                    .prepared_gradient(s, self.beta, self.jump_weight())
            })
            .flatten();
        if let Some(g) = carried {
            let past = Some((g.past, g.int_lambda));
            let value = self.information_of(model, past.as_ref(), t);
            let d_info = match self.shear_direction(s) {
                Some(w) => dot(&g.gradient, &w),
                None => 0.0,
            };
            return (value, self.along_first(s, past.as_ref()) + d_info);
        }
        match self.shear_direction(s) {
            Some(w) => match self.information_tangent::<EVENTS>(s, &w) {
                Some((past, int_lambda, d_info)) => {
                    let past = Some((past, int_lambda));
                    let value = self.information_of(model, past.as_ref(), t);
                    (value, self.along_first(s, past.as_ref()) + d_info)
                }
                None => (f64::NAN, f64::NAN),
            },
            None => {
                let past = self.past(s);
                let value = self.information_of(model, past.as_ref(), t);
                (value, self.along_first(s, past.as_ref()))
            }
        }
    }

    /// Gamma_0(-t0), int_{-t0}^0 Lambda and d/deps I(Gamma + eps delta) by the tangent of the
    /// full backward flow (naive or event-timed, docs/physics.md 3.7(f)):
    /// dI = beta dH(Gamma_0(-t0)) . delta_past + d int Lambda, along the same discrete path as
    /// [`PreparedStart::backward`] (`None` if it failed).
    pub fn information_tangent<const EVENTS: bool>(
        &self,
        s: &M::State,
        delta: &M::State,
    ) -> Option<(M::State, f64, f64)> {
        let conj = self.first.conjugate();
        let mut tangent = conj.tangent_leapfrog::<EVENTS>(self.first.time_reversal(delta));
        let (x, int_lambda) = self
            .conjugate_path(s, self.backward_lattice(0.0), &mut tangent)
            .ok()?;
        // H is even in the momenta: dH(T x) . T delta = dH(x) . delta, so the conjugate frame
        // serves; int Lambda = -int Lambda^c.
        let d_int_lambda = self.jump_weight() * tangent.contraction_derivative();
        let d_info =
            self.beta * self.first.energy_derivative(&x, tangent.tangent(), 0.0) + d_int_lambda;
        Some((self.first.time_reversal(&x), int_lambda, d_info))
    }
}

impl<M: Split + Clone> PreparedStart<M> {
    /// The weight of int Lambda^c's derivative in dI: -1 (int Lambda = -int Lambda^c), 0
    /// with the contraction dropped.
    pub fn jump_weight(&self) -> f64 {
        if self.drop_contraction {
            0.0
        } else {
            -1.0
        }
    }

    /// w = v1(Gamma) - v0(Gamma), the difference of the phase-space velocities of the two
    /// dynamics ((gdot1 - gdot0) times the shear generator G of docs/physics.md 3.7(b)), or
    /// `None` when the rates agree (w = 0 exactly).
    pub fn shear_direction(&self, s: &M::State) -> Option<M::State> {
        let (mut v1, mut v0) = (s.clone(), s.clone());
        self.second.velocity(s, 0.0, &mut v1);
        self.first.velocity(s, 0.0, &mut v0);
        let mut w = v1;
        w.axpy(-1.0, &v0);
        (!w.coordinates().iter().all(|&x| x == 0.0)).then_some(w)
    }

    /// The central difference of `value` along `w` with step
    /// [`crate::dynamics::FLOW_DIFF_STEP`].
    fn central_difference(
        &self,
        s: &M::State,
        w: &M::State,
        value: impl Fn(&M::State) -> f64,
    ) -> f64 {
        let h = crate::dynamics::FLOW_DIFF_STEP;
        let (mut a, mut b) = (s.clone(), s.clone());
        a.axpy(h, w);
        b.axpy(-h, w);
        (value(&a) - value(&b)) / (2.0 * h)
    }
}
