//! The gradient of the information of a prepared start, carried forward along the
//! preparation itself: the reverse mode of the event-timed tangent of the backward flow
//! (docs/physics.md 3.7(g)).
//!
//! [`crate::identities::prepared_start::PreparedStart`] takes Omega(0) of a start prepared
//! over t0 from d/deps I(Gamma + eps w) = dI . w, by one backward run carrying the tangent
//! T w ([`super::tangent`]): at t0 = 5 that run is about 60 % of a paper-fig5-t5 sample.
//! The same number is <lambda_0, T w> with the cotangent
//!
//! ```text
//! lambda_K = beta dH(x_K),   lambda_k = B_k^T lambda_{k+1} - d jump_k       (k = K-1 .. 0)
//! ```
//!
//! where x_k are the points of the backward (conjugate) path, B_k its step k's event-timed
//! tangent map and jump_k that step's jump of int Lambda^c (so that
//! dI = beta dH . delta_K minus the sum of the jumps). The backward path's step k runs from x_k = T Gamma_{n+1} to
//! x_{k+1} = T Gamma_n (n = K - 1 - k) of the forward preparation, through the forward
//! step's own intermediate points, so lambda runs forward in time with the preparation:
//! each forward step applies the transposes of the backward step's pieces at points the
//! forward step has computed (its contacts at both ends), in reverse order: the contact
//! events, the implicit kick (the transposed linear system, solved by the same fixed point),
//! the image correction, the drift and the explicit kick. No state is stepped twice.

use super::contact::viscous_force;
use super::lees_edwards::image_index;
use super::options::{Dashpot, Shear, SpringLaw};
use super::tangent::{changed_windows, for_each_event};
use super::{Configuration, Contact, Granular, GranularRate, PairSums, IMPLICIT_MAX_SWEEPS};
use crate::dynamics::{Model, PhasePoint, PreparedGradient};
use crate::error::SimError;
use crate::integrators::Integrator;
use crate::integrators::Leapfrog;
use nalgebra::Vector3;
use std::cell::RefCell;

/// A lattice point of the backward path as the adjoint sees it: positions, momenta in the
/// conjugate frame (the forward momenta flipped), strain and touching pairs.
#[derive(Debug, Clone, Copy)]
pub struct BackwardPoint<'a> {
    /// Positions.
    pub r: &'a [Vector3<f64>],
    /// Momenta of the conjugate path (minus the forward ones).
    pub p: &'a [Vector3<f64>],
    /// Strain.
    pub strain: f64,
    /// The touching pairs, in pair-search order.
    pub contacts: &'a [Contact],
    /// The contraction bound q of an implicit kick there, if known (the state's own kick
    /// left it; `Granular::implicit_contraction`); else computed from `contacts`.
    pub contraction_bound: Option<f64>,
}

/// One step of the backward path, from `start` (time `tau`) to `end` (`tau + dt`).
#[derive(Debug, Clone, Copy)]
pub struct BackwardStep<'a> {
    /// The step's start x_k.
    pub start: BackwardPoint<'a>,
    /// Its end x_{k+1}.
    pub end: BackwardPoint<'a>,
    /// The time of its start along the backward path.
    pub tau: f64,
    /// The step.
    pub dt: f64,
}

/// Buffers of the transposed step (kept between steps).
#[derive(Debug, Clone, Default)]
pub struct AdjointScratch {
    /// The cotangent of the step's start, from the event terms.
    before: Configuration,
    /// Transposed Jacobian products.
    acc: Configuration,
    /// The transposed implicit kick's right-hand side.
    rhs: Vec<Vector3<f64>>,
    /// Dashpot sums of the sweeps.
    forces: Vec<Vector3<f64>>,
    /// Contacts per particle (the contraction bound q).
    coordination: Vec<u32>,
    /// The step's contact events (pair and sign), in the order the tangent applies them.
    events: Vec<(Contact, f64)>,
    /// The dashpot sums of the last transposed kicks (their starting guess).
    viscous: super::ViscousHistory<f64>,
    /// The cotangent of the last explicit kick's momenta, whose pair pass is deferred.
    deferred: Vec<Vector3<f64>>,
    /// True while `deferred` waits for its pass.
    has_deferred: bool,
}

/// Zero `c` for `n` particles, keeping its buffers.
fn zero(c: &mut Configuration, n: usize) {
    c.r.clear();
    c.r.resize(n, Vector3::zeros());
    c.p.clear();
    c.p.resize(n, Vector3::zeros());
    c.strain = 0.0;
}

impl<D: Dashpot, S: Shear, K: SpringLaw> Granular<D, S, K> {
    /// (a_dr, a_dg) with u . dF = a_dr . dr + a_dg . dg, dF the linearised pair force of
    /// contact `c` at momenta `p` and stiffness `k` ([`super::tangent::linearised_pair_force`]):
    /// with rho = rhat . dr, dF = A rhat + B dr,
    /// A = rho (2 zeta g_n - k d)/r - zeta (dg . rhat) - zeta (g . dr)/r, so
    /// a_dr = (u . rhat) [((2 zeta g_n - k d)/r) rhat - zeta g / r] + B u and
    /// a_dg = -zeta (u . rhat) rhat (the zeta terms only with a dashpot).
    #[inline(always)]
    fn pair_force_transpose(
        &self,
        c: &Contact,
        p: &[Vector3<f64>],
        k: f64,
        u: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let (d, n) = (self.diameter(), &c.geometry.normal);
        let r = d - c.geometry.overlap;
        if r <= 0.0 {
            return (Vector3::zeros(), Vector3::zeros());
        }
        let inv_r = 1.0 / r;
        let un = u.dot(n);
        if D::ACTIVE {
            let zeta = self.dashpot.zeta();
            let g = self.relative_velocity(c, p);
            let gn = g.dot(n);
            let b = (k * c.geometry.overlap - zeta * gn) * inv_r;
            let a_dr =
                n * (un * (2.0 * zeta * gn - k * d) * inv_r) - g * (un * zeta * inv_r) + u * b;
            (a_dr, n * (-zeta * un))
        } else {
            let b = k * c.geometry.overlap * inv_r;
            (n * (-un * k * d * inv_r) + u * b, Vector3::zeros())
        }
    }

    /// Adds the transpose of d r_ij = dr_i - dr_j - n_y L ds xhat (pair `c` at positions
    /// `r`, [`Granular::pair_separation_tangent`]) applied to `a_dr` into `lam`.
    #[inline(always)]
    fn add_separation_transpose(
        &self,
        r: &[Vector3<f64>],
        rij: &Vector3<f64>,
        i: usize,
        j: usize,
        a_dr: &Vector3<f64>,
        lam: &mut Configuration,
    ) {
        let ny = image_index((r[i].y - r[j].y - rij.y) * (1.0 / self.length));
        lam.r[i] += a_dr;
        lam.r[j] -= a_dr;
        lam.strain -= ny * self.length * a_dr.x;
    }

    /// Adds the transpose of a contact's linearised force as the kicks sum it, with the
    /// relative velocity's change dg = `dp_weight` (dp_i - dp_j)/m + gdot dr_y xhat, applied
    /// to the cotangent u = `u` of the force on i, into `lam` (positions and strain of the
    /// separation; momenta if `dp_weight` is 1).
    #[inline(always)]
    fn add_contact_transpose(
        &self,
        at: &BackwardPoint,
        c: &Contact,
        k: f64,
        u: &Vector3<f64>,
        with_dp: bool,
        lam: &mut Configuration,
    ) {
        let (mut a_dr, a_dg) = self.pair_force_transpose(c, at.p, k, u);
        a_dr.y += self.shear.gdot() * a_dg.x;
        if with_dp && D::ACTIVE {
            let a_dp = a_dg * (1.0 / self.mass());
            lam.p[c.i] += a_dp;
            lam.p[c.j] -= a_dp;
        }
        self.add_separation_transpose(at.r, &c.rij, c.i, c.j, &a_dr, lam);
    }

    /// beta dH(x) as a cotangent: the transpose of
    /// [`crate::dynamics::LeapfrogTangent::energy_derivative`] at `x` (stiffness at `t`),
    /// sum_i p_i . dp_i / m - sum_pairs F_el,ij . dr_ij, times `beta`, into `lam`.
    pub fn energy_gradient(&self, x: &Configuration, t: f64, beta: f64, lam: &mut Configuration) {
        zero(lam, self.n);
        let k = self.stiffness(t);
        for (l, p) in lam.p.iter_mut().zip(&x.p) {
            *l = p * (beta / self.mass());
        }
        for c in self.contacts(x) {
            let a_dr = super::contact::elastic_force(&c.geometry, k) * -beta;
            self.add_separation_transpose(&x.r, &c.rij, c.i, c.j, &a_dr, lam);
        }
    }

    /// The transpose of one step of the event-timed tangent leapfrog of this (conjugate)
    /// model, `step`, applied to the cotangent `lam` of the step's end, in place: `lam`
    /// becomes the cotangent of its start. The step's jump of int Lambda enters the
    /// functional with weight `jump_weight` (-1 for dI, where int Lambda = -int Lambda^c; 0
    /// for an information without it).
    ///
    /// [`Granular::transposed_step_deferred`] followed by [`Granular::flush_deferred`]: what
    /// [`AdjointLeapfrog`] does over a whole path, one step at a time.
    ///
    /// # Errors
    /// The transposed implicit kick's fixed point did not converge.
    pub fn transposed_tangent_step(
        &self,
        step: &BackwardStep,
        jump_weight: f64,
        lam: &mut Configuration,
        scratch: &mut AdjointScratch,
    ) -> Result<(), SimError> {
        self.transposed_step_deferred(step, jump_weight, lam, scratch)?;
        self.flush_deferred(step, lam, scratch);
        Ok(())
    }

    /// [`Granular::transposed_tangent_step`] but for the explicit half kick's pass over the
    /// pair Jacobians at the step's start, whose part in the positions and strain is left in
    /// `scratch` (the cotangent u of that kick's momenta): the next step's transposed implicit
    /// kick is at the same point with the same contacts, and the pair part of both is linear
    /// in u, so one pass serves both (u summed). Its part in the momenta (the dashpot's
    /// dg = dp/m and the shear term) is applied here. [`Granular::flush_deferred`] does the
    /// pass alone.
    ///
    /// The pieces of [`super::tangent::TangentLeapfrog`]'s step in reverse: contact events
    /// (in the reverse of their order), implicit half kick at the end, image correction,
    /// drift, explicit half kick at the start.
    ///
    /// # Errors
    /// The transposed implicit kick's fixed point did not converge.
    pub fn transposed_step_deferred(
        &self,
        step: &BackwardStep,
        jump_weight: f64,
        lam: &mut Configuration,
        scratch: &mut AdjointScratch,
    ) -> Result<(), SimError> {
        let (start, end, dt) = (&step.start, &step.end, step.dt);
        let h = 0.5 * dt;
        let events = self.transposed_events(step, jump_weight, lam, scratch);
        self.transposed_implicit_kick(end, step.tau + dt, h, lam, scratch)?;
        // The image correction dr_x -= n_y L ds of a particle wrapped n_y cells in y.
        let inv_length = 1.0 / self.length;
        for (l, (a, b)) in lam.r.iter().zip(start.r.iter().zip(end.r)) {
            let ny = image_index((a.y - b.y) * inv_length);
            lam.strain -= ny * self.length * l.x;
        }
        // The drift: x += dt (p_x/m + gdot (y + dt p_y/2m)), y += dt p_y/m, z += dt p_z/m.
        let (gdot, dt_m) = (self.shear.gdot(), dt / self.mass());
        for (lr, lp) in lam.r.iter_mut().zip(lam.p.iter_mut()) {
            lp.x += dt_m * lr.x;
            lp.y += dt_m * lr.y + gdot * h * dt_m * lr.x;
            lp.z += dt_m * lr.z;
            lr.y += dt * gdot * lr.x;
        }
        // The explicit half kick dp += h J(start) delta: its momentum part now, the pair
        // part deferred.
        let deferred = &mut scratch.deferred;
        deferred.clone_from(&lam.p);
        let (inv_m, zeta) = (1.0 / self.mass(), self.dashpot.zeta());
        if D::ACTIVE {
            let mut sums = PairSums::new(&mut lam.p);
            for c in start.contacts {
                let u = deferred[c.i] - deferred[c.j];
                sums.add(c.i, c.j, viscous_force(&c.geometry, &u, zeta) * (h * inv_m));
            }
        }
        for (l, u) in lam.p.iter_mut().zip(deferred.iter()) {
            l.y -= h * gdot * u.x;
        }
        scratch.has_deferred = true;
        if events {
            lam.axpy(1.0, &scratch.before);
        }
        Ok(())
    }

    /// The explicit half kick's pair pass at the start of `step` that
    /// [`Granular::transposed_step_deferred`] left, applied to `lam` alone.
    pub fn flush_deferred(
        &self,
        step: &BackwardStep,
        lam: &mut Configuration,
        scratch: &mut AdjointScratch,
    ) {
        if !std::mem::replace(&mut scratch.has_deferred, false) {
            return;
        }
        let (k, h) = (self.stiffness(step.tau), 0.5 * step.dt);
        let u = &scratch.deferred;
        for c in step.start.contacts {
            self.add_pair_transpose(&step.start, c, k, &((u[c.i] - u[c.j]) * h), lam);
        }
    }

    /// Adds the transpose of the pair part of a kick's linearised contact force (the spring
    /// and the dashpot along dr, with dg = gdot dr_y xhat) applied to the cotangent `u` of
    /// the force on i (h already in it), into `lam`'s positions and strain.
    #[inline(always)]
    fn add_pair_transpose(
        &self,
        at: &BackwardPoint,
        c: &Contact,
        k: f64,
        u: &Vector3<f64>,
        lam: &mut Configuration,
    ) {
        self.add_contact_transpose(at, c, k, u, false, lam);
    }

    /// The transpose of the implicit half kick's tangent at `end` (stiffness at `t`):
    /// dp' = (1 - h M)^{-1} (dp + h F_fixed(dr, ds)), M dp = F_vis(dp) - gdot dp_y xhat.
    /// y = (1 - h M^T)^{-1} lam_p by the fixed point y = lam_p + h M^T y (F_vis is
    /// symmetric, the shear term's transpose moves y_x into the y component, so x first),
    /// from a guess extrapolated from the dashpot sums of the last steps (as the kicks'
    /// guess, [`super::ViscousHistory`]), stopped by the kicks' rule at
    /// [`super::LINEAR_KICK_TOLERANCE`]; then lam_p = y and
    /// lam_(r, s) += h F_fixed^T y, in one pass with the previous step's deferred explicit
    /// kick at the same point (u = h (y + deferred)).
    fn transposed_implicit_kick(
        &self,
        end: &BackwardPoint,
        t: f64,
        h: f64,
        lam: &mut Configuration,
        scratch: &mut AdjointScratch,
    ) -> Result<(), SimError> {
        let (inv_m, zeta) = (1.0 / self.mass(), self.dashpot.zeta());
        let q = end.contraction_bound.unwrap_or_else(|| {
            self.implicit_contraction(end.contacts, h, &mut scratch.coordination)
        });
        std::mem::swap(&mut scratch.rhs, &mut lam.p);
        let y = &mut lam.p;
        let f = &mut scratch.forces;
        y.clone_from(&scratch.rhs);
        if D::ACTIVE {
            f.clear();
            f.extend((0..self.n).map(|i| scratch.viscous.guess(i)));
            self.triangular_update::<_, false, true>(&scratch.rhs, f, h, true, y);
        }
        let mut previous = f64::INFINITY;
        let mut converged = false;
        let mut worst = 0;
        for sweep in 0..IMPLICIT_MAX_SWEEPS {
            f.clear();
            f.resize(self.n, Vector3::zeros());
            if D::ACTIVE {
                let mut sums = PairSums::new(f);
                for c in end.contacts {
                    let v = viscous_force(&c.geometry, &((y[c.i] - y[c.j]) * inv_m), zeta);
                    sums.add(c.i, c.j, v);
                }
            }
            let (change, particle, scale) =
                self.sweep_update::<_, true>(&scratch.rhs, f, h, true, y, sweep);
            worst = particle as usize;
            if Self::linear_kick_converged(q, change, previous, scale, sweep) {
                converged = true;
                break;
            }
            if change.is_nan() {
                // A non-finite input: stop before it spreads along further contacts.
                break;
            }
            previous = change;
        }
        if !converged {
            return Err(self.implicit_kick_diverged(
                t,
                h,
                worst,
                y.iter().copied(),
                "the adjoint of the implicit dashpot kick",
            ));
        }
        if D::ACTIVE {
            scratch.viscous.next(self.n).copy_from_slice(f);
        }
        let k = self.stiffness(t);
        let deferred = std::mem::replace(&mut scratch.has_deferred, false);
        let y = &lam.p;
        let pending = &scratch.deferred;
        let mut acc = std::mem::take(&mut scratch.acc);
        zero(&mut acc, self.n);
        for c in end.contacts {
            let mut u = y[c.i] - y[c.j];
            if deferred {
                u += pending[c.i] - pending[c.j];
            }
            self.add_pair_transpose(end, c, k, &(u * h), &mut acc);
        }
        lam.r.iter_mut().zip(&acc.r).for_each(|(l, a)| *l += a);
        lam.strain += acc.strain;
        scratch.acc = acc;
        Ok(())
    }

    /// The transpose of [`Granular::contact_events`] over `step` (stiffness at its end):
    /// each event adds to dp_i (and minus to dp_j) the saltation
    /// -sign F_vis shift and the stiffening sign (1/2 - theta) dt dF_c(dr, dg), and
    /// -sign lambda_1 shift to the jump, with shift = -((1 - theta) dg_0 + theta dg_1) / gdot_g
    /// linear in the tangent at the step's start (dg_0) and end (dg_1). Applied in the
    /// reverse of the tangent's order; the end's part stays in `lam`, the start's goes to
    /// `scratch.before` (zeroed first); false if no pair changed (nothing done).
    fn transposed_events(
        &self,
        step: &BackwardStep,
        jump_weight: f64,
        lam: &mut Configuration,
        scratch: &mut AdjointScratch,
    ) -> bool {
        let (start, end, dt) = (&step.start, &step.end, step.dt);
        let t = step.tau + dt;
        let Some((was, now)) = changed_windows(start.contacts, end.contacts) else {
            return false;
        };
        zero(&mut scratch.before, self.n);
        let events = &mut scratch.events;
        events.clear();
        for_each_event(was, now, |c, sign| events.push((*c, sign)));
        let k = self.stiffness(t);
        let lambda_1 = self.phase_contraction(1);
        let (d, zeta) = (self.diameter(), self.dashpot.zeta());
        let before = &mut scratch.before;
        for (c, sign) in events.iter().rev() {
            let (i, j, sign) = (c.i, c.j, *sign);
            let r0 = self
                .cell(start.strain)
                .displacement(&start.r[i], &start.r[j]);
            let r1 = self.cell(end.strain).displacement(&end.r[i], &end.r[j]);
            let (n0, n1) = (r0.norm(), r1.norm());
            let (g0, g1) = (n0 - d, n1 - d);
            let theta = g0 / (g0 - g1);
            let rate = (g1 - g0) / dt;
            let at = if sign > 0.0 { end } else { start };
            let force = viscous_force(&c.geometry, &self.relative_velocity(c, at.p), zeta);
            let v = lam.p[i] - lam.p[j];
            // d/d(shift) of v . (-sign F shift) + jump_weight (-sign lambda_1 shift).
            let c_shift = -sign * v.dot(&force) - jump_weight * sign * lambda_1;
            let a0 = r0 * (-c_shift * (1.0 - theta) / rate / n0);
            let a1 = r1 * (-c_shift * theta / rate / n1);
            let u = v * (sign * (0.5 - theta) * dt);
            if sign > 0.0 {
                self.add_contact_transpose(end, c, k, &u, true, lam);
            } else {
                self.add_contact_transpose(start, c, k, &u, true, before);
            }
            self.add_separation_transpose(start.r, &r0, i, j, &a0, before);
            self.add_separation_transpose(end.r, &r1, i, j, &a1, lam);
        }
        true
    }
}

/// Slack for "this step ends at the switch" (absorbs the round-off of stretch ends).
const SWITCH_SLACK: f64 = 1e-9;

/// The cotangent at the switch, kept by the thread that ran the preparation for the
/// information's rate at t = 0 ([`published_gradient`]).
#[derive(Debug, Clone)]
struct Published {
    /// The model, beta and jump weight it was carried with (`Debug` of the model).
    key: (String, f64, f64),
    /// The state at the switch it belongs to (compared bit for bit).
    switch: Configuration,
    /// What the information needs of it.
    gradient: PreparedGradient<Configuration>,
}

thread_local! {
    static PUBLISHED: RefCell<Option<Published>> = const { RefCell::new(None) };
}

/// The gradient of a prepared start's information at `s`, if this thread's last
/// preparation run by [`AdjointLeapfrog`] with the first dynamics `first`, `beta` and
/// `jump_weight` ended exactly at `s` (bit for bit); else `None`.
pub fn published_gradient<D: Dashpot, S: Shear, K: SpringLaw>(
    first: &Granular<D, S, K>,
    s: &Configuration,
    beta: f64,
    jump_weight: f64,
) -> Option<PreparedGradient<Configuration>> {
    PUBLISHED.with_borrow(|p| {
        let p = p.as_ref()?;
        (p.switch == *s && p.key == (format!("{first:?}"), beta, jump_weight))
            .then(|| p.gradient.clone())
    })
}

/// What the preparation carried to its end: the point it started from, int Lambda along it
/// and the cotangent.
#[derive(Debug, Clone)]
struct Carry {
    lambda: Configuration,
    past: Configuration,
    int_lambda: f64,
    lambda_prev: f64,
    /// Steps carried.
    steps: u64,
    /// The step's start and its contacts.
    start: Configuration,
    start_contacts: Vec<Contact>,
    /// The momenta of the backward path (the forward ones flipped) at the step's two ends.
    p_start: Vec<Vector3<f64>>,
    p_end: Vec<Vector3<f64>>,
}

/// The leapfrog of `crate::integrators::Leapfrog` (its own step, so the same path bit for
/// bit) that, over the steps that end by t = 0 (a prepared start's preparation), carries the
/// cotangent of the start's information (module docs) and at t = 0 leaves dI(Gamma(0)) for
/// [`published_gradient`]. Steps after t = 0 are the plain leapfrog's.
#[derive(Debug, Clone)]
pub struct AdjointLeapfrog {
    leapfrog: Leapfrog<GranularRate>,
    beta: f64,
    jump_weight: f64,
    carry: Option<Carry>,
    scratch: AdjointScratch,
}

impl AdjointLeapfrog {
    /// For a start canonical at `beta` at the preparation's start; `with_contraction`
    /// false drops int Lambda from I (the negative control of
    /// [`crate::identities::prepared_start::PreparedStart::drop_contraction`]).
    pub fn new(beta: f64, with_contraction: bool) -> Self {
        AdjointLeapfrog {
            leapfrog: Leapfrog::new(),
            beta,
            jump_weight: if with_contraction { -1.0 } else { 0.0 },
            carry: None,
            scratch: AdjointScratch::default(),
        }
    }
}

impl<D: Dashpot, S: Shear, K: SpringLaw> Integrator<Granular<D, S, K>> for AdjointLeapfrog {
    fn step(
        &mut self,
        model: &Granular<D, S, K>,
        state: &mut Configuration,
        t: f64,
        dt: f64,
    ) -> Result<(), SimError> {
        if t + dt > SWITCH_SLACK {
            return self.leapfrog.step(model, state, t, dt);
        }
        let (beta, jump_weight) = (self.beta, self.jump_weight);
        let carry = self.carry.get_or_insert_with(|| {
            let mut lambda = Configuration::default();
            model.energy_gradient(&model.time_reversal(state), 0.0, beta, &mut lambda);
            Carry {
                lambda,
                past: state.clone(),
                int_lambda: 0.0,
                lambda_prev: model.contraction(state, t),
                steps: 0,
                start: Configuration::default(),
                start_contacts: Vec::new(),
                p_start: Vec::new(),
                p_end: Vec::new(),
            }
        });
        carry.start.clone_from(state);
        // q of the kick that reached this step's start (|zeta| and |gdot| are the
        // conjugate's; the half step is this one's unless a stretch of another dt ended
        // there, when the stopping rule's bound is off by that ratio): none in a fresh rate.
        let start_bound = self
            .leapfrog
            .rate()
            .filter(|_| carry.steps > 0)
            .map(|r| r.contraction_bound);
        carry.steps += 1;
        // The implicit kick refills the contacts: keep those of the step's start.
        let kept = &mut carry.start_contacts;
        self.leapfrog.step_with(model, state, t, dt, |rate| {
            std::mem::swap(kept, &mut rate.contacts)
        })?;
        let rate = self.leapfrog.rate().expect("stepped");
        let flip = |out: &mut Vec<Vector3<f64>>, p: &[Vector3<f64>]| {
            out.clear();
            out.extend(p.iter().map(|p| -p));
        };
        flip(&mut carry.p_end, &state.p);
        flip(&mut carry.p_start, &carry.start.p);
        // The backward step runs from T Gamma_{n+1} (this step's end) to T Gamma_n.
        let step = BackwardStep {
            start: BackwardPoint {
                r: &state.r,
                p: &carry.p_end,
                strain: state.strain,
                contacts: &rate.contacts,
                contraction_bound: None,
            },
            end: BackwardPoint {
                r: &carry.start.r,
                p: &carry.p_start,
                strain: carry.start.strain,
                contacts: &carry.start_contacts,
                contraction_bound: start_bound,
            },
            tau: -(t + dt),
            dt,
        };
        let conj = model.conjugate();
        conj.transposed_step_deferred(&step, jump_weight, &mut carry.lambda, &mut self.scratch)?;
        let at_switch = t + dt >= -SWITCH_SLACK;
        if at_switch {
            conj.flush_deferred(&step, &mut carry.lambda, &mut self.scratch);
        }
        let lambda = self.leapfrog.contraction(model, state, t + dt);
        carry.int_lambda += 0.5 * dt * (carry.lambda_prev + lambda);
        carry.lambda_prev = lambda;
        if at_switch {
            // <lambda_0, T w> = <T lambda_0, w>.
            let gradient = model.time_reversal(&carry.lambda);
            let published = Published {
                key: (format!("{model:?}"), beta, jump_weight),
                switch: state.clone(),
                gradient: PreparedGradient {
                    past: carry.past.clone(),
                    int_lambda: carry.int_lambda,
                    gradient,
                },
            };
            PUBLISHED.set(Some(published));
        }
        Ok(())
    }

    fn contraction(&self, model: &Granular<D, S, K>, state: &Configuration, t: f64) -> f64 {
        self.leapfrog.contraction(model, state, t)
    }

    fn at_output(&self, model: &Granular<D, S, K>, state: &Configuration, t: f64) {
        self.leapfrog.at_output(model, state, t);
    }

    fn reset(&mut self) {
        Integrator::<Granular<D, S, K>>::reset(&mut self.leapfrog);
        self.carry = None;
        self.scratch.viscous.forget();
        self.scratch.has_deferred = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::granular::contact::contact_geometry;
    use crate::granular::options::{LinearDashpot, Sheared};
    use crate::granular::tangent::{linearised_pair_force, LinearisedDashpot};
    use crate::granular::Material;
    use rand::Rng;

    /// Relative agreement of u . dF with a_dr . dr + a_dg . dg: the same O(1) terms summed
    /// in another order, so a few eps; 1e-12 is far below any wrong term.
    const PAIR_TRANSPOSE_TOL: f64 = 1e-12;

    /// The pair Jacobian's transpose is its transpose: u . dF(dr, dg) = a_dr . dr + a_dg . dg
    /// for random u, dr, dg at 200 touching geometries (r from 0.5 d to 0.99 d), with and
    /// without the dashpot, away from the paper's units (d = 1.3, k = 0.7, m = 2,
    /// zeta = 0.5, gdot = 0.3), where a d or m in the wrong place shows (at d = m = 1 the
    /// tests along paths cannot see `k d` written `k / d`: a cargo-mutants survivor).
    #[test]
    fn the_pair_jacobians_transpose_is_its_transpose() {
        let material = Material {
            mass: 2.0,
            diameter: 1.3,
            stiffness: 0.7,
        };
        let (zeta, gdot) = (0.5, 0.3);
        let elastic = Granular::new(2, 5.0, material).with_shear(Sheared { gdot });
        let damped = elastic.with_dashpot(LinearDashpot { zeta });
        let mut rng = crate::ensemble::seeded(43);
        let v = |rng: &mut rand_pcg::Pcg64| {
            Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
        };
        let d = material.diameter;
        let mut worst = 0.0f64;
        for _ in 0..200 {
            let r = rng.random_range(0.5..0.99) * d;
            let rij = v(&mut rng).normalize() * r;
            let c = Contact {
                i: 0,
                j: 1,
                rij,
                geometry: contact_geometry(&rij, d).expect("touching"),
            };
            let p = [v(&mut rng), v(&mut rng)];
            let (u, dr, dg) = (v(&mut rng), v(&mut rng), v(&mut rng));
            let g = damped.relative_velocity(&c, &p);
            let dashpot = LinearisedDashpot {
                zeta,
                g: &g,
                dg: &dg,
            };
            for (with_dashpot, (a_dr, a_dg)) in [
                (
                    false,
                    elastic.pair_force_transpose(&c, &p, material.stiffness, &u),
                ),
                (
                    true,
                    damped.pair_force_transpose(&c, &p, material.stiffness, &u),
                ),
            ] {
                let df = linearised_pair_force(
                    &c.geometry,
                    d,
                    material.stiffness,
                    &dr,
                    with_dashpot.then_some(dashpot),
                );
                let (left, right) = (u.dot(&df), a_dr.dot(&dr) + a_dg.dot(&dg));
                worst = worst.max((left - right).abs() / left.abs().max(1.0));
            }
        }
        eprintln!("pair Jacobian transpose: worst relative {worst:.2e}");
        assert!(worst <= PAIR_TRANSPOSE_TOL, "{worst:e}");
    }
}
