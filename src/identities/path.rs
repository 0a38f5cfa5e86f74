//! One trajectory with its dissipation function, and the backward-history test.

use crate::dynamics::{Model, PhasePoint};
use crate::ensemble::toy::GaussianStart;
use crate::error::SimError;
use crate::integrators::Integrator;
use crate::toy::Phase1;

/// Step of the central difference of the default [`Information::rate`]:
/// `dI/dt ~ [I(Gamma + h v, t + h) - I(Gamma - h v, t - h)] / 2h`, exact for I quadratic in
/// Gamma and linear in t, otherwise with truncation error h^2 |d^3 I/dt^3| / 6 (~1e-11 for
/// O(1) derivatives), plus round-off eps |I| / h (~2e-11 |I|). The paper uses dtau = 1e-5.
pub const INFO_DIFF_STEP: f64 = 1e-5;

/// The information I(Gamma, t) = -ln rho_0 (+ const) of a start (paper Eq. (14)); for a
/// protocol, I(Gamma, lambda(t)).
pub trait Information<M: Model>: Sync {
    /// I(Gamma, t).
    fn value(&self, model: &M, s: &M::State, t: f64) -> f64;

    /// dI/dt along the flow of `model` at (Gamma, t): by default the central difference
    /// along the velocity with step [`INFO_DIFF_STEP`] (see there for its error).
    fn rate(&self, model: &M, s: &M::State, t: f64) -> f64 {
        let h = INFO_DIFF_STEP;
        let mut v = s.clone();
        model.velocity(s, t, &mut v);
        let mut a = s.clone();
        a.axpy(h, &v);
        let mut b = s.clone();
        b.axpy(-h, &v);
        (self.value(model, &a, t + h) - self.value(model, &b, t - h)) / (2.0 * h)
    }
}

/// I = beta H(Gamma, t): a canonical start, and with a protocol in H the Jarzynski
/// information I(Gamma, lambda(t)) = beta H(Gamma, lambda(t)) (paper Eq. (23), App. B).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BetaH(pub f64);

impl<M: Model> Information<M> for BetaH {
    fn value(&self, model: &M, s: &M::State, t: f64) -> f64 {
        self.0 * model.energy(s, t)
    }
}

/// The information of a Gaussian start (fixed in time), with the exact rate
/// dI/dt = (x - x_mean) xdot / x_std^2 + (p - p_mean) pdot / p_std^2.
impl<M: Model<State = Phase1>> Information<M> for GaussianStart {
    fn value(&self, _model: &M, s: &Phase1, _t: f64) -> f64 {
        self.information(s)
    }
    fn rate(&self, model: &M, s: &Phase1, t: f64) -> f64 {
        let mut v = *s;
        model.velocity(s, t, &mut v);
        (s.x - self.x_mean) * v.x / (self.x_std * self.x_std)
            + (s.p - self.p_mean) * v.p / (self.p_std * self.p_std)
    }
}

/// An extra phase function integrated along the path (e.g. a work rate).
pub type Integrand<M> = dyn Fn(&<M as Model>::State, f64) -> f64 + Sync;

/// What [`trajectory`] records at each requested step.
#[derive(Debug, Clone, PartialEq)]
pub struct Path<S> {
    /// Recorded times t_k = t0 + n_k dt.
    pub times: Vec<f64>,
    /// Omega(t_k) = dI/dt - Lambda (Eq. (16)).
    pub omega: Vec<f64>,
    /// int_{t0}^{t_k} Omega from the end points: I(Gamma(t_k), t_k) - I(Gamma(t0), t0) - int Lambda.
    pub integral: Vec<f64>,
    /// int Omega by the trapezoid rule on the step lattice (for comparison; error O(dt^2)).
    pub integral_trapezoid: Vec<f64>,
    /// int Lambda by the trapezoid rule on the step lattice.
    pub contraction_integral: Vec<f64>,
    /// Trapezoid integrals of the extra integrands: `extras[j][k]`.
    pub extras: Vec<Vec<f64>>,
    /// State at the last recorded step.
    pub end: S,
}

/// Integrate `model` from `start` at time `t0` with steps `dt`, recording at the step
/// counts `record` (sorted, 0 allowed), and accumulate int Omega (paper Eq. (15)-(16)).
///
/// int Omega is computed exactly from the end points (PHYSICS.md 3.7(a)),
/// `int_{t0}^{t} Omega = I(Gamma(t), t) - I(Gamma(t0), t0) - int_{t0}^{t} Lambda`, with
/// int Lambda by the trapezoid rule on the step lattice. That is the rule consistent with
/// the leapfrog: one step's Jacobian log-determinant is
/// `ln det(1 + h Lambda_n) - ln det(1 - h Lambda_{n+1}) = h (Lambda_n + Lambda_{n+1}) + O(h^3 Lambda^3)`
/// (h = dt/2; tests/jacobian.rs), so the discretization error of int Lambda against the map's
/// exact Jacobian is O(dt^3 Lambda^3) per step, O(t dt^2 Lambda^3) in all (gamma^3 dt^2 t / 12
/// for linear friction, 5e-7 at gamma = 0.5, dt = 0.01, t = 5). With it the IFT holds for the
/// discrete map up to that error, whatever the map's own trajectory error. The trapezoid sum
/// of Omega itself (`integral_trapezoid`) has in addition the O(dt^2) quadrature error of I.
///
/// # Errors
/// The integrator's error (a blow-up), or a non-finite state (`Model::check_finite`).
#[allow(clippy::too_many_arguments)]
pub fn trajectory<M, G, I>(
    model: &M,
    info: &I,
    integrator: &mut G,
    start: &M::State,
    t0: f64,
    dt: f64,
    record: &[usize],
    extras: &[&Integrand<M>],
) -> Result<Path<M::State>, SimError>
where
    M: Model,
    G: Integrator<M>,
    I: Information<M>,
{
    let omega_at = |s: &M::State, t: f64| info.rate(model, s, t) - model.contraction(s, t);
    let i0 = info.value(model, start, t0);
    let mut s = start.clone();
    let mut t = t0;
    let mut lambda_prev = model.contraction(&s, t);
    let mut omega_prev = omega_at(&s, t);
    let mut extra_prev: Vec<f64> = extras.iter().map(|f| f(&s, t)).collect();
    let mut int_lambda = 0.0;
    let mut int_omega = 0.0;
    let mut int_extra = vec![0.0; extras.len()];
    let mut path = Path {
        times: Vec::with_capacity(record.len()),
        omega: Vec::with_capacity(record.len()),
        integral: Vec::with_capacity(record.len()),
        integral_trapezoid: Vec::with_capacity(record.len()),
        contraction_integral: Vec::with_capacity(record.len()),
        extras: vec![Vec::with_capacity(record.len()); extras.len()],
        end: s.clone(),
    };
    let mut step = 0usize;
    for &target in record {
        while step < target {
            integrator.step(model, &mut s, t, dt)?;
            step += 1;
            t = t0 + step as f64 * dt;
            model.check_finite(&s, step as u64, t)?;
            let lambda = model.contraction(&s, t);
            let omega = omega_at(&s, t);
            int_lambda += 0.5 * dt * (lambda_prev + lambda);
            int_omega += 0.5 * dt * (omega_prev + omega);
            for (j, f) in extras.iter().enumerate() {
                let e = f(&s, t);
                int_extra[j] += 0.5 * dt * (extra_prev[j] + e);
                extra_prev[j] = e;
            }
            lambda_prev = lambda;
            omega_prev = omega;
        }
        path.times.push(t);
        path.omega.push(omega_prev);
        path.integral
            .push(info.value(model, &s, t) - i0 - int_lambda);
        path.integral_trapezoid.push(int_omega);
        path.contraction_integral.push(int_lambda);
        for (j, v) in int_extra.iter().enumerate() {
            path.extras[j].push(*v);
        }
    }
    path.end = s;
    Ok(path)
}

/// Outcome of [`backward_history`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum History {
    /// The backward flow exists over the whole time; the point it reaches.
    Exists,
    /// The backward flow escaped (blow-up) after this backward time.
    EscapedAfter(f64),
}

/// Does Gamma have a past of length `t` under `model` (PHYSICS.md Sec. 3 item 5)? The
/// backward flow is `time_reversal o (conjugate flow for t) o time_reversal` (the time
/// reverse of a path, momenta flipped, is a path of the conjugate dynamics), integrated
/// with `integrator` at step `min(dt, step_limit(state))` so that the steps shrink as the
/// conjugate (anti-dissipative) flow accelerates. The point has no history of length t
/// (the forward map of duration t does not reach it) if the integrator fails, the state
/// becomes non-finite, or `escaped(state)` says so (a bound beyond which the conjugate
/// flow provably runs to infinity in the remaining time; the caller states it).
/// The model is taken autonomous (the conjugate flow is started at time 0).
pub fn backward_history<M, G>(
    model: &M,
    integrator: &mut G,
    start: &M::State,
    t: f64,
    dt: f64,
    step_limit: impl Fn(&M::State) -> f64,
    escaped: impl Fn(&M::State) -> bool,
) -> History
where
    M: Model,
    G: Integrator<M>,
{
    let conj = model.conjugate();
    let mut s = model.time_reversal(start);
    let mut tau = 0.0;
    let mut step = 0u64;
    while tau < t {
        let h = dt.min(step_limit(&s)).min(t - tau);
        if integrator.step(&conj, &mut s, tau, h).is_err() {
            return History::EscapedAfter(tau);
        }
        tau += h;
        step += 1;
        if conj.check_finite(&s, step, tau).is_err() || escaped(&s) {
            return History::EscapedAfter(tau);
        }
    }
    History::Exists
}

/// int_0^{t_k} Omega at the times `times` (sorted, > 0) along a path integrated with
/// adaptive steps `min(dt, step_limit(state))`, clipped to land on each t_k: for flows
/// whose stiffness grows with the state (e.g. friction -gamma p^3 from a large p, where a
/// fixed step would be unstable). int Omega from the end points as in [`trajectory`], with
/// int Lambda by the trapezoid rule on the variable lattice (error O(h^2 Lambda'') per unit
/// time; no exact-Jacobian property is claimed, so use a high-order integrator such as RK4 and
/// a step small against 1/|Lambda|).
///
/// # Errors
/// The integrator's error, or a non-finite state.
pub fn integral_adaptive<M, G, I>(
    model: &M,
    info: &I,
    integrator: &mut G,
    start: &M::State,
    times: &[f64],
    dt: f64,
    step_limit: impl Fn(&M::State) -> f64,
) -> Result<Vec<f64>, SimError>
where
    M: Model,
    G: Integrator<M>,
    I: Information<M>,
{
    let i0 = info.value(model, start, 0.0);
    let mut s = start.clone();
    let mut t = 0.0;
    let mut lambda_prev = model.contraction(&s, t);
    let mut int_lambda = 0.0;
    let mut out = Vec::with_capacity(times.len());
    let mut step = 0u64;
    for &target in times {
        while t < target {
            let h = dt.min(step_limit(&s)).min(target - t);
            integrator.step(model, &mut s, t, h)?;
            t = if target - t - h <= 0.0 { target } else { t + h };
            step += 1;
            model.check_finite(&s, step, t)?;
            let lambda = model.contraction(&s, t);
            int_lambda += 0.5 * h * (lambda_prev + lambda);
            lambda_prev = lambda;
        }
        out.push(info.value(model, &s, t) - i0 - int_lambda);
    }
    Ok(out)
}
