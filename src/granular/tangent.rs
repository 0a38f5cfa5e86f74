//! The tangent of the granular leapfrog: the forward-mode linearisation of each step's map,
//! carried along the same discrete path, with or without the contact on/off events timed
//! (docs/physics.md 3.7(f)).
//!
//! One leapfrog step (kick, drift, wrap, implicit kick; `crate::integrators::Leapfrog`) maps
//! Gamma_n to Gamma_{n+1}; its tangent maps delta_n to delta_{n+1} by
//!
//! ```text
//! dp_{1/2} = dp_n + h J(Gamma_n) delta_n                       (explicit half kick)
//! dr'      = dr + dt (dp_{1/2}/m + gdot (dr_y + dt dp_{1/2,y}/2m) xhat), ds' = ds   (drift)
//! dr'_x   -= n_y L ds   for a particle wrapped n_y cells in y    (the LE offset s L moves)
//! dp'      = dp_{1/2} + h J(Gamma_{n+1}) (dr', dp', ds')          (implicit half kick, by the
//!                                                                 same fixed point)
//! ```
//!
//! with J the Jacobian of the momentum rate F_el + F_vis - gdot p_y xhat (Eqs. (29)-(33)),
//! d r_ij = dr_i - dr_j - n_y L ds xhat for a pair whose minimum image is n_y cells up.
//! Between lattice points Lambda = -(2 zeta/m) n_c (Eq. (36)) is piecewise constant and the
//! dashpot force jumps where a pair's gap g = r_ij - d crosses 0, so the linearised map alone
//! (the naive tangent) has d int Lambda = 0 and misses both. The event-timed tangent
//! interpolates g within each step where a pair's contact status changes, shifts the event by
//! dt_e = -dg / gdot_g, and adds the jump of int Lambda and the dashpot saltation (3.7(f)).

use super::contact::{normal_velocity, viscous_force, ContactGeometry};
use super::lees_edwards::image_index;
use super::options::{Dashpot, Shear, SpringLaw};
use super::{
    inside_cell, Configuration, Contact, Granular, GranularRate, PairSums, ViscousHistory,
    IMPLICIT_MAX_SWEEPS,
};
use crate::dynamics::{LeapfrogTangent, Split, TangentIntegrator};
use crate::error::SimError;
use crate::integrators::Integrator;
use nalgebra::Vector3;

/// The linearisation of a touching pair's spring (Eq. (31)) and dashpot (Eq. (32)) forces
/// along a change `dr` of its separation and `dg` of its relative velocity `g`, in the form
/// A rhat + B dr:
///
/// ```text
/// dF_el  = k [(d - r) drhat - rho rhat],                 rho = rhat . dr,
/// dF_vis = -zeta [(dg . rhat + g . drhat) rhat + (g . rhat) drhat],
/// drhat  = (dr - rho rhat)/r,
/// dF     = A rhat + B dr,   B = (k (d - r) - zeta g_n)/r,   g_n = g . rhat,
///          A = -k d rho / r - zeta (dg . rhat) - zeta (g . dr - 2 rho g_n)/r
/// ```
///
/// (collecting the rhat and dr terms; 1 + (d - r)/r = d/r), the zeta terms only with a
/// `dashpot`. Zero at r = 0 (no normal to turn: the force is zero there,
/// `contact::pair_geometry`).
#[inline(always)]
pub fn linearised_pair_force(
    c: &ContactGeometry,
    diameter: f64,
    stiffness: f64,
    dr: &Vector3<f64>,
    dashpot: Option<LinearisedDashpot>,
) -> Vector3<f64> {
    let r = diameter - c.overlap;
    if r <= 0.0 {
        return Vector3::zeros();
    }
    let inv_r = 1.0 / r;
    let rho = c.normal.dot(dr);
    let elastic = -(stiffness * diameter * rho) * inv_r;
    let (a, b) = match dashpot {
        Some(LinearisedDashpot { zeta, g, dg }) => {
            let gn = normal_velocity(c, g);
            (
                elastic - zeta * (normal_velocity(c, dg) + (g.dot(dr) - 2.0 * rho * gn) * inv_r),
                (stiffness * c.overlap - zeta * gn) * inv_r,
            )
        }
        None => (elastic, stiffness * c.overlap * inv_r),
    };
    c.normal * a + dr * b
}

/// The dashpot's part of [`linearised_pair_force`]: its `zeta`, the pair's relative velocity
/// `g` and its change `dg`.
#[derive(Debug, Clone, Copy)]
pub struct LinearisedDashpot<'a> {
    /// zeta.
    pub zeta: f64,
    /// g_ij.
    pub g: &'a Vector3<f64>,
    /// dg_ij.
    pub dg: &'a Vector3<f64>,
}

impl<D: Dashpot, S: Shear, K: SpringLaw> Granular<D, S, K> {
    /// The change of the separation `rij` = r_i - r_j (minimum image of positions `r`) along
    /// `delta`: dr_i - dr_j - n_y L ds xhat, n_y the pair's image index in y (the image
    /// offset s L moves with the strain).
    #[inline(always)]
    fn pair_separation_tangent(
        &self,
        r: &[Vector3<f64>],
        rij: &Vector3<f64>,
        delta: &Configuration,
        i: usize,
        j: usize,
    ) -> Vector3<f64> {
        // n_y L is r_i.y - r_j.y - rij.y up to round-off, so times 1/L rounds to the same
        // integer as over L.
        let ny = image_index((r[i].y - r[j].y - rij.y) * (1.0 / self.length));
        let mut d = delta.r[i] - delta.r[j];
        d.x -= ny * self.length * delta.strain;
        d
    }

    /// The minimum-image separation r_i - r_j (positions `r`, strain `strain`) and its change
    /// along `delta` ([`Granular::pair_separation_tangent`]).
    fn separation_tangent(
        &self,
        r: &[Vector3<f64>],
        strain: f64,
        delta: &Configuration,
        i: usize,
        j: usize,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let rij = self.cell(strain).displacement(&r[i], &r[j]);
        (rij, self.pair_separation_tangent(r, &rij, delta, i, j))
    }

    /// The contact's part of J(Gamma) delta: the linearised spring (31) and dashpot (32)
    /// forces of pair `c` (momenta `p`, stiffness `k`) along d r_ij = `dr` and dg_ij = `dg`
    /// ([`linearised_pair_force`]; the dashpot's terms only with a dashpot).
    #[inline(always)]
    fn linearised_contact_force(
        &self,
        c: &Contact,
        p: &[Vector3<f64>],
        k: f64,
        dr: &Vector3<f64>,
        dg: &Vector3<f64>,
    ) -> Vector3<f64> {
        let g = self.relative_velocity(c, p);
        let dashpot = D::ACTIVE.then(|| LinearisedDashpot {
            zeta: self.dashpot.zeta(),
            g: &g,
            dg,
        });
        linearised_pair_force(&c.geometry, self.diameter(), k, dr, dashpot)
    }

    /// The tangent of the exact drift over `dt` (`Split::drift`): the drift of the
    /// positions is linear in (r, p), so its tangent is the same map applied to the
    /// tangent (the strain's tangent is not moved).
    fn linearised_drift(&self, delta: &mut Configuration, dt: f64) {
        self.sllod_drift(&mut delta.r, &delta.p, dt);
    }

    /// The tangent of the explicit half kick: dp += h J(Gamma) delta. J(Gamma) delta is the
    /// one the implicit kick of the previous step left in `jv` (at its last iterate, as the
    /// state's rate: h times the difference is at most q |change| <= (1 - q)
    /// LINEAR_KICK_TOLERANCE of the tangent by the kick's stopping rule) unless a contact
    /// event changed delta since (`jv_current` false), when it is summed afresh.
    fn linearised_kick(
        &self,
        s: &Configuration,
        contacts: &[Contact],
        t: f64,
        h: f64,
        delta: &mut Configuration,
        scratch: &mut TangentScratch,
    ) {
        if !scratch.jv_current {
            let jv = &mut scratch.jv;
            jv.clear();
            jv.resize(self.n, Vector3::zeros());
            let (k, gdot, inv_m) = (self.stiffness(t), self.shear.gdot(), 1.0 / self.mass());
            let mut sums = PairSums::new(jv);
            for c in contacts {
                let dr = self.pair_separation_tangent(&s.r, &c.rij, delta, c.i, c.j);
                let mut dg = (delta.p[c.i] - delta.p[c.j]) * inv_m;
                dg.x += gdot * dr.y;
                sums.add(
                    c.i,
                    c.j,
                    self.linearised_contact_force(c, &s.p, k, &dr, &dg),
                );
            }
            drop(sums);
            for (o, dp) in jv.iter_mut().zip(&delta.p) {
                o.x -= gdot * dp.y;
            }
        }
        for (dp, j) in delta.p.iter_mut().zip(&scratch.jv) {
            *dp += h * j;
        }
    }

    /// The tangent of the implicit half kick p' = p + h rate(r', p'): the linear equation
    /// dp' = dp + h J(Gamma') (dr', dp', ds) solved as the state's kick solves its own
    /// ([`Granular::implicit_kick`](crate::dynamics::Split::implicit_kick)): from a guess
    /// of the same kind (the dashpot forces of dp of the last kicks, here extrapolated), by
    /// the same fixed point with the same triangular shear update and stopping rule (the
    /// dashpot part of the two maps is the same linear map, so the same contraction bound q
    /// holds: the state's kick leaves it in `rate`, computed from the same contacts and h).
    /// J is linear in dg, so the
    /// linearised dashpot force (32) splits into the part along dr at fixed momenta
    /// ([`linearised_pair_force`] with dg = gdot dr_y xhat), summed once with the elastic
    /// part in one pass over the contacts ([`Granular::linearised_contact_force`]), and the
    /// dashpot force of dg = (dp_i - dp_j)/m itself
    /// ([`viscous_force`], the contact kernel), the only part iterated. Leaves
    /// J(Gamma') delta' in `jv` for the next step's explicit kick.
    fn linearised_implicit_kick(
        &self,
        s: &Configuration,
        rate: &GranularRate,
        t: f64,
        h: f64,
        delta: &mut Configuration,
        scratch: &mut TangentScratch,
    ) -> Result<(), SimError> {
        scratch.start.clone_from(&delta.p);
        let contacts = &rate.contacts;
        let (k, gdot) = (self.stiffness(t), self.shear.gdot());
        let (inv_m, zeta) = (1.0 / self.mass(), self.dashpot.zeta());
        let fixed = &mut scratch.fixed;
        fixed.clear();
        fixed.resize(self.n, Vector3::zeros());
        let mut sums = PairSums::new(fixed);
        for c in contacts {
            let dr = self.pair_separation_tangent(&s.r, &c.rij, delta, c.i, c.j);
            let streaming = Vector3::new(gdot * dr.y, 0.0, 0.0);
            sums.add(
                c.i,
                c.j,
                self.linearised_contact_force(c, &s.p, k, &dr, &streaming),
            );
        }
        drop(sums);
        let q = rate.contraction_bound;
        let mut forces = std::mem::take(&mut scratch.jv);
        if D::ACTIVE {
            // Start from dp + h (the fixed part + the dashpot forces of dp extrapolated from
            // the last three kicks by `ViscousHistory`, the state's kick's own rule): the
            // dashpot forces are smooth in time
            // between contact events, so the guess is off by O((omega dt)^3) of them and
            // the first sweep's change, ~q times that, is mostly already at round-off (1.27
            // sweeps per kick at the paper's parameters, against 2 from the last kick's
            // forces and 2.6 from dp + h J(Gamma) delta, whose spring part changes by O(dt)).
            // Only the path to the fixed point changes; the stopping rule is the state's, at
            // the linearised kicks' tolerance (`LINEAR_KICK_TOLERANCE`).
            forces.clear();
            let guess = &scratch.viscous;
            forces.extend(
                scratch
                    .fixed
                    .iter()
                    .enumerate()
                    .map(|(i, e)| e + guess.guess(i)),
            );
            self.triangular_update::<_, false, false>(
                &scratch.start,
                &forces,
                h,
                true,
                &mut delta.p,
            );
        }
        let mut previous = f64::INFINITY;
        let mut converged = false;
        let mut worst = 0;
        for sweep in 0..IMPLICIT_MAX_SWEEPS {
            forces.clone_from(&scratch.fixed);
            if D::ACTIVE {
                let mut sums = PairSums::new(&mut forces);
                for c in contacts {
                    let dg = (delta.p[c.i] - delta.p[c.j]) * inv_m;
                    sums.add(c.i, c.j, viscous_force(&c.geometry, &dg, zeta));
                }
            }
            let (change, particle, scale) = self.sweep_update::<_, false>(
                &scratch.start,
                &forces,
                h,
                true,
                &mut delta.p,
                sweep,
            );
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
        if D::ACTIVE {
            let newest = scratch.viscous.next(self.n);
            for ((v, e), f) in newest.iter_mut().zip(&scratch.fixed).zip(&forces) {
                *v = f - e;
            }
        }
        for (f, dp) in forces.iter_mut().zip(&delta.p) {
            f.x -= gdot * dp.y;
        }
        scratch.jv = forces;
        scratch.jv_current = converged;
        if converged {
            Ok(())
        } else {
            Err(self.implicit_kick_diverged(
                t,
                h,
                worst,
                delta.p.iter().copied(),
                "the tangent of the implicit dashpot kick",
            ))
        }
    }

    /// The contact events of one step from `before` to `after` (contacts `now`, tangent
    /// `delta`, step `dt` ending at `t`): for each pair whose status
    /// changed, the event's time shift dt_e = -dg_e / gdot_g (g linear in time within the
    /// step, dg_e interpolated alike), the dashpot saltation added to `delta`'s momenta,
    /// dp_i += -/+ F_vis dt_e for on/off (F_vis at the lattice point in contact), and the jump
    /// of int Lambda returned, -/+ lambda_1 dt_e, lambda_1 = -2 zeta/m the contraction of one
    /// contact ([`Granular::phase_contraction`]) (docs/physics.md 3.7(f)); `None` if no
    /// pair changed (delta untouched).
    fn contact_events(
        &self,
        before: &LatticePoint,
        after: &Configuration,
        now: &[Contact],
        delta: &mut Configuration,
        t: f64,
        dt: f64,
    ) -> Option<f64> {
        let (was, delta_before) = (&before.contacts, &before.delta);
        let before = &before.state;
        let k = self.stiffness(t);
        let (was, now) = changed_windows(was, now)?;
        let lambda_1 = self.phase_contraction(1);
        let (d, zeta) = (self.diameter(), self.dashpot.zeta());
        let mut jump = 0.0;
        // A pair `c` switching on (`sign` +1, in contact at the lattice point `at` = after) or
        // off (-1, at = before).
        let mut event = |c: &Contact, at: &Configuration, sign: f64| {
            let (r0, dr0) =
                self.separation_tangent(&before.r, before.strain, delta_before, c.i, c.j);
            let (r1, dr1) = self.separation_tangent(&after.r, after.strain, delta, c.i, c.j);
            let (g0, g1) = (r0.norm() - d, r1.norm() - d);
            let (dg0, dg1) = (r0.dot(&dr0) / r0.norm(), r1.dot(&dr1) / r1.norm());
            let theta = g0 / (g0 - g1);
            let dg = (1.0 - theta) * dg0 + theta * dg1;
            let rate = (g1 - g0) / dt;
            let shift = -dg / rate;
            let force = viscous_force(&c.geometry, &self.relative_velocity(c, &at.p), zeta);
            // The contact's Jacobian switches at t_e, the lattice's at the half step: the
            // tangent of the force it missed (on) or added (off) over the difference.
            let (dr, dp) = if sign > 0.0 {
                (dr1, delta.p[c.i] - delta.p[c.j])
            } else {
                (dr0, delta_before.p[c.i] - delta_before.p[c.j])
            };
            let mut dg = dp * (1.0 / self.mass());
            dg.x += self.shear.gdot() * dr.y;
            let linearised = self.linearised_contact_force(c, &at.p, k, &dr, &dg);
            let stiffening = linearised * (sign * (0.5 - theta) * dt);
            delta.p[c.i] += stiffening - force * (sign * shift);
            delta.p[c.j] -= stiffening - force * (sign * shift);
            jump -= sign * lambda_1 * shift;
        };
        for_each_event(was, now, |c, sign| {
            event(c, if sign > 0.0 { after } else { before }, sign)
        });
        Some(jump)
    }
}

/// The parts of the contact lists `was` (a step's start) and `now` (its end) that can
/// differ, or `None` if they are the same pairs. Both lists come from the same pair search,
/// so a pair that kept its contact sits at the same place unless contacts before it changed:
/// only the windows between the common head and the common tail can differ (a pair is listed
/// once, so none of the head or tail is in the other list's window).
pub(crate) fn changed_windows<'a>(
    was: &'a [Contact],
    now: &'a [Contact],
) -> Option<(&'a [Contact], &'a [Contact])> {
    let same = |(a, b): &(&Contact, &Contact)| (a.i, a.j) == (b.i, b.j);
    let head = was.iter().zip(now).take_while(same).count();
    if head == was.len() && head == now.len() {
        return None;
    }
    let (was, now) = (&was[head..], &now[head..]);
    let tail = was
        .iter()
        .rev()
        .zip(now.iter().rev())
        .take_while(same)
        .count();
    Some((&was[..was.len() - tail], &now[..now.len() - tail]))
}

/// Calls `f(contact, sign)` for each contact event between the windows `was` and `now` of
/// [`changed_windows`], in the order the tangent applies them: the pairs that switched on
/// (sign +1, in `now` order), then those that switched off (-1, in `was` order).
pub(crate) fn for_each_event(was: &[Contact], now: &[Contact], mut f: impl FnMut(&Contact, f64)) {
    let key = |c: &Contact| (c.i, c.j);
    for c in now {
        if !was.iter().any(|b| key(b) == key(c)) {
            f(c, 1.0);
        }
    }
    for c in was {
        if !now.iter().any(|b| key(b) == key(c)) {
            f(c, -1.0);
        }
    }
}

/// The leapfrog of `crate::integrators::Leapfrog`, step for step the same operations on the
/// state (so the same path, bit for bit), carrying a tangent: naive (`EVENTS = false`, the
/// linearised step maps only) or event-timed (`EVENTS = true`).
#[derive(Debug, Clone)]
pub struct TangentLeapfrog<const EVENTS: bool> {
    cached: Option<GranularRate>,
    delta: Configuration,
    d_int_lambda: f64,
    scratch: TangentScratch,
}

/// A lattice point of the path: the state, its touching pairs and the tangent there.
#[derive(Debug, Clone, Default)]
struct LatticePoint {
    state: Configuration,
    contacts: Vec<Contact>,
    delta: Configuration,
}

/// Buffers of the tangent step (kept between steps: no allocation per step).
#[derive(Debug, Clone, Default)]
struct TangentScratch {
    /// J(Gamma) delta.
    jv: Vec<Vector3<f64>>,
    /// Its part at the implicit kick that does not depend on dp' (spring and the dashpot
    /// along dr at fixed momenta).
    fixed: Vec<Vector3<f64>>,
    /// dp after the explicit half kick and the drift.
    start: Vec<Vector3<f64>>,
    /// The dashpot forces of dp at the last three implicit kicks (the next one's starting
    /// guess, extrapolated as the state's kick extrapolates its own).
    viscous: ViscousHistory<f64>,
    /// y before the wrap.
    y_before: Vec<f64>,
    /// `jv` holds J delta at the current lattice point (false after a contact event changed
    /// delta, and before the first step).
    jv_current: bool,
    /// The lattice point the step starts from (events only).
    before: LatticePoint,
}

impl<D: Dashpot, S: Shear, K: SpringLaw, const EVENTS: bool> Integrator<Granular<D, S, K>>
    for TangentLeapfrog<EVENTS>
{
    fn step(
        &mut self,
        model: &Granular<D, S, K>,
        state: &mut Configuration,
        t: f64,
        dt: f64,
    ) -> Result<(), SimError> {
        let h = 0.5 * dt;
        let rate = self.cached.get_or_insert_with(|| {
            let mut r = model.new_momentum_rate(state);
            model.momentum_rate(state, t, &mut r);
            r
        });
        if EVENTS {
            let before = &mut self.scratch.before;
            before.state.clone_from(state);
            before.delta.clone_from(&self.delta);
        }
        model.linearised_kick(
            state,
            &rate.contacts,
            t,
            h,
            &mut self.delta,
            &mut self.scratch,
        );
        if EVENTS {
            // The implicit kick refills the contacts: keep those of the step's start.
            std::mem::swap(&mut self.scratch.before.contacts, &mut rate.contacts);
        }
        model.kick(state, rate, h);
        model.drift(state, t, dt);
        model.linearised_drift(&mut self.delta, dt);
        // In most steps no particle leaves the cell: the wrap is then the identity, and every
        // n_y below would be 0.
        if !inside_cell(&state.r, model.length) {
            let y_before = &mut self.scratch.y_before;
            y_before.clear();
            y_before.extend(state.r.iter().map(|r| r.y));
            crate::dynamics::Model::wrap(model, state);
            let inv_length = 1.0 / model.length;
            for ((dr, r), y) in self
                .delta
                .r
                .iter_mut()
                .zip(&state.r)
                .zip(&self.scratch.y_before)
            {
                // y - r.y is n_y L up to round-off: times 1/L rounds to n_y as over L does.
                let ny = image_index((y - r.y) * inv_length);
                dr.x -= ny * model.length * self.delta.strain;
            }
        }
        model.implicit_kick(state, t + dt, h, rate)?;
        model.linearised_implicit_kick(
            state,
            rate,
            t + dt,
            h,
            &mut self.delta,
            &mut self.scratch,
        )?;
        if EVENTS {
            if let Some(jump) = model.contact_events(
                &self.scratch.before,
                state,
                &rate.contacts,
                &mut self.delta,
                t + dt,
                dt,
            ) {
                self.d_int_lambda += jump;
                self.scratch.jv_current = false;
            }
        }
        Ok(())
    }

    fn contraction(&self, model: &Granular<D, S, K>, state: &Configuration, t: f64) -> f64 {
        self.cached
            .as_ref()
            .and_then(|r| model.rate_contraction(r, t))
            .unwrap_or_else(|| crate::dynamics::Model::contraction(model, state, t))
    }

    /// [`Split::remember_point`] with the rate the step left at `state`.
    fn at_output(&self, model: &Granular<D, S, K>, state: &Configuration, t: f64) {
        if let Some(rate) = &self.cached {
            model.remember_point(rate, state, t);
        }
    }

    fn reset(&mut self) {
        self.cached = None;
        self.scratch.jv_current = false;
        self.scratch.viscous.forget();
    }
}

impl<D: Dashpot, S: Shear, K: SpringLaw, const EVENTS: bool> TangentIntegrator<Granular<D, S, K>>
    for TangentLeapfrog<EVENTS>
{
    fn tangent(&self) -> &Configuration {
        &self.delta
    }

    fn contraction_derivative(&self) -> f64 {
        self.d_int_lambda
    }
}

impl<D: Dashpot, S: Shear, K: SpringLaw> LeapfrogTangent for Granular<D, S, K> {
    type Tangent<const EVENTS: bool> = TangentLeapfrog<EVENTS>;

    fn tangent_leapfrog<const EVENTS: bool>(
        &self,
        delta: Configuration,
    ) -> TangentLeapfrog<EVENTS> {
        TangentLeapfrog {
            cached: None,
            delta,
            d_int_lambda: 0.0,
            scratch: TangentScratch::default(),
        }
    }

    /// The gradient an [`super::adjoint::AdjointLeapfrog`] preparation left at `s`.
    fn prepared_gradient(
        &self,
        s: &Configuration,
        beta: f64,
        jump_weight: f64,
    ) -> Option<crate::dynamics::PreparedGradient<Configuration>> {
        super::adjoint::published_gradient(self, s, beta, jump_weight)
    }

    /// dH . delta = sum_i p_i . dp_i / m - sum_pairs F_el,ij . dr_ij (H = K + U, U = sum k (d - r)^2 / 2).
    fn energy_derivative(&self, s: &Configuration, delta: &Configuration, t: f64) -> f64 {
        let k = self.stiffness(t);
        let kinetic: f64 =
            s.p.iter()
                .zip(&delta.p)
                .map(|(p, dp)| p.dot(dp))
                .sum::<f64>()
                / self.mass();
        let potential: f64 = self
            .contacts(s)
            .iter()
            .map(|c| {
                let (_, dr) = self.separation_tangent(&s.r, s.strain, delta, c.i, c.j);
                -super::contact::elastic_force(&c.geometry, k).dot(&dr)
            })
            .sum();
        kinetic + potential
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::Model;
    use crate::ensemble::granular::{prepare, MetropolisParams, Preparation};
    use crate::granular::options::{LinearDashpot, Sheared};
    use crate::granular::paper;

    /// Relative error allowed of [`linearised_pair_force`] against the central difference of
    /// the pair force with step h = 1e-6: truncation O(h^2) times the third derivative, ~1e-12,
    /// and round-off eps |F| / h ~ 1e-10 of |dF| ~ 1, so 1e-7 is far above both and far below
    /// any wrong term (each term of A and B is O(1) at these parameters).
    const PAIR_JACOBIAN_TOL: f64 = 1e-7;

    /// The pair's Jacobian A rhat + B dr is the derivative of the spring (31) plus dashpot (32)
    /// force, with and without the dashpot, at 200 random touching geometries (r from 0.5 d
    /// to 0.99 d; zeta = 0.5 so that the dashpot's terms are as large as the spring's), by
    /// the central difference along random (dr, dg): worst 2.2e-10. Planted: `2 rho g_n` as
    /// `rho g_n` (0.79) and -k rho for -k d rho / r (0.80); each fails.
    #[test]
    fn the_pair_jacobian_is_the_derivative_of_the_pair_force() {
        use crate::granular::contact::{contact_geometry, elastic_force};
        use rand::Rng;
        let (d, k, zeta, h) = (1.0, 1.0, 0.5, 1e-6);
        let mut rng = crate::ensemble::seeded(41);
        let unit = |rng: &mut rand_pcg::Pcg64| {
            Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
        };
        let force = |rij: &Vector3<f64>, g: &Vector3<f64>, with_dashpot: bool| {
            let c = contact_geometry(rij, d).expect("touching");
            let mut f = elastic_force(&c, k);
            if with_dashpot {
                f += viscous_force(&c, g, zeta);
            }
            f
        };
        let mut worst = 0.0f64;
        for _ in 0..200 {
            let r = rng.random_range(0.5..0.99) * d;
            let rij = unit(&mut rng).normalize() * r;
            let (g, dr, dg) = (unit(&mut rng), unit(&mut rng), unit(&mut rng));
            let c = contact_geometry(&rij, d).expect("touching");
            for with_dashpot in [false, true] {
                let dashpot = with_dashpot.then_some(LinearisedDashpot {
                    zeta,
                    g: &g,
                    dg: &dg,
                });
                let exact = linearised_pair_force(&c, d, k, &dr, dashpot);
                let difference = (force(&(rij + dr * h), &(g + dg * h), with_dashpot)
                    - force(&(rij - dr * h), &(g - dg * h), with_dashpot))
                    / (2.0 * h);
                worst = worst.max((exact - difference).norm() / difference.norm().max(1.0));
            }
        }
        eprintln!("pair Jacobian against the central difference: worst {worst:.2e}");
        assert!(worst < PAIR_JACOBIAN_TOL, "worst relative error {worst:e}");
    }

    /// The residual allowed, in eps |dp'|. The stopping rule leaves the fixed point's error
    /// e within q/(1-q) |change| <= LINEAR_KICK_TOLERANCE |dp'| (a relative 1e-9, not the
    /// state's round-off: [`super::LINEAR_KICK_TOLERANCE`]), and the residual of dp' is
    /// e - h M e, at most (1 + q) |e| with q < 1/2 (the rule's own condition). On top of that
    /// the rounding of the state's kick (tests/step_kernel.rs KICK_RESIDUAL_EPS): the last
    /// update rounds each component (<= 1 eps |dp'| plus h |F| eps) and the residual computed
    /// here rounds the same terms again, 8 eps with a factor 2 for the x component's shear
    /// term. 1.5 LINEAR_KICK_TOLERANCE / eps + 8 = 6.8e6. The tolerance is written here as
    /// the number its doc promises, 1e-9, not read from the constant, so that a looser
    /// constant fails this test (planted: the constant at 1e-8, 1e-7 and 1e-3 gives
    /// residuals of 7.4e6, 6.6e7 and 3.5e8 eps, each caught).
    const RESIDUAL_EPS: f64 = 1.5 * 1e-9 / f64::EPSILON + 8.0;

    /// The tangent's implicit kick reaches its fixed point: along an event-timed tangent run
    /// (the paper's cell at zeta = 0.05, gdot = 0.2, so that the dashpot matters; 1000 steps
    /// from a canonical start, delta the phase-space velocity), after every step without a
    /// contact event dp' satisfies dp' = dp_start + h [F_fixed + F_vis(dp') - gdot dp'_y xhat]
    /// (F_fixed the kick's own spring and streaming part, F_vis of dg = (dp_i - dp_j)/m)
    /// within RESIDUAL_EPS, whatever the extrapolated guess (measured 3.95e5 eps, 8.8e-11
    /// relative, at LINEAR_KICK_TOLERANCE = 1e-9; 0.48 eps when the kick stopped at
    /// round-off). Negative control: one sweep from dp_start (no guess) misses it by more
    /// than 100 RESIDUAL_EPS at the same steps (at least 2.2e9 eps). Planted once: the
    /// state's kick leaving q = 0 in the rate (the tangent's kick then stops after one sweep
    /// from its guess) gives a residual of 3.5e8 eps, caught; the gates of
    /// tests/pointwise_omega.rs and tests/prepared_start.rs all pass with it.
    #[test]
    fn the_tangent_kick_reaches_its_fixed_point() {
        let sys = paper::system(LinearDashpot { zeta: 0.05 }, Sheared { gdot: 0.2 });
        let prep = Preparation::Metropolis(MetropolisParams {
            sweeps: 200,
            anneal_from_beta: 10.0,
            chain: None,
        });
        let mut s = prepare(
            &sys,
            &prep,
            paper::BETA,
            0.0,
            &mut crate::ensemble::sample_rng(3, 0),
        )
        .config;
        let mut delta = s.clone();
        sys.velocity(&s, 0.0, &mut delta);
        let mut tangent = sys.tangent_leapfrog::<true>(delta);
        let (dt, h, gdot) = (paper::DT, 0.5 * paper::DT, 0.2);
        let (inv_m, zeta) = (1.0 / sys.mass(), 0.05);
        // max |dp' - dp_start - h F(dp')| / (eps max |dp'|), F with the kick's fixed part.
        let residual = |tangent: &TangentLeapfrog<true>, dp: &[Vector3<f64>]| {
            let scratch = &tangent.scratch;
            let mut f = scratch.fixed.clone();
            for c in &tangent.cached.as_ref().expect("stepped").contacts {
                let v = viscous_force(&c.geometry, &((dp[c.i] - dp[c.j]) * inv_m), zeta);
                f[c.i] += v;
                f[c.j] -= v;
            }
            let scale = dp
                .iter()
                .map(|x| x.amax())
                .fold(f64::MIN_POSITIVE, f64::max);
            let worst = dp
                .iter()
                .zip(&scratch.start)
                .zip(&f)
                .map(|((p, p0), f)| {
                    let mut r = p - p0 - f * h;
                    r.x += h * gdot * p.y;
                    r.amax()
                })
                .fold(0.0, f64::max);
            worst / (f64::EPSILON * scale)
        };
        let (mut worst, mut once_best, mut checked) = (0.0f64, f64::INFINITY, 0);
        for k in 0..1000u64 {
            tangent
                .step(&sys, &mut s, k as f64 * dt, dt)
                .expect("stable");
            if !tangent.scratch.jv_current {
                continue; // a contact event moved dp' after the kick
            }
            checked += 1;
            worst = worst.max(residual(&tangent, &tangent.delta.p));
            let scratch = &tangent.scratch;
            let mut once = scratch.start.clone();
            for c in &tangent.cached.as_ref().expect("stepped").contacts {
                let dg = (scratch.start[c.i] - scratch.start[c.j]) * inv_m;
                let v = viscous_force(&c.geometry, &dg, zeta);
                once[c.i] += v * h;
                once[c.j] -= v * h;
            }
            for (o, e) in once.iter_mut().zip(&scratch.fixed) {
                *o += e * h;
                o.x -= h * gdot * o.y;
            }
            once_best = once_best.min(residual(&tangent, &once));
        }
        eprintln!("tangent kick residual at {checked} steps: at most {worst:.2} eps |dp|; one sweep from dp_start: at least {once_best:.3e} eps |dp|");
        assert!(checked > 500, "{checked} steps without events");
        assert!(worst <= RESIDUAL_EPS, "residual {worst} eps");
        assert!(
            once_best > 100.0 * RESIDUAL_EPS,
            "the control misses: {once_best}"
        );
    }
}
