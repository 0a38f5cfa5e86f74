//! Phase functions of the granular system (paper Sec. IV A), evaluated in one pass over
//! the contacts. Conventions (docs/physics.md Sec. 2):
//!
//! - H = sum p^2/2m + sum_pairs k (d - r)^2 / 2, with k = k(t) for a spring protocol
//!   ([`super::options::SpringLaw`])
//! - Lambda = -(2 zeta / m) n_c                                   (Eq. (36))
//! - R = (zeta/2) sum_pairs (g . rhat)^2   (the paper's double sum carries 1/4, Eq. (42))
//! - V sigma_xy = sum_i p_x p_y / m + sum_pairs y_ij (F^el_ij,x + F^vis_ij,x)
//!   (Eq. (39) in pair form; the single-sum form with y_i is not periodic)
//! - W = sum_pairs y_ij F^el_ij,x, so that d ln Z(beta, s)/ds = beta `<W>_s`
//! - Omega_eq = beta dH/dt - Lambda = -beta V gdot sigma_xy - 2 beta R - Lambda  (Eq. (41))
//!
//! - P = dH/dt at fixed Gamma = (k'(t)/k(t)) U_el (the work rate of a stiffness protocol;
//!   0 for a constant spring), since U_el is linear in k
//!
//! Exactly along the continuous dynamics, dH/dt = P - 2R - gdot V sigma_xy
//! (tests/energy_balance.rs; with a ramp, tests/identities_jarzynski_granular.rs).

use super::contact::{
    contact_geometry, elastic_force, normal_velocity, pair_energy, viscous_force, ContactGeometry,
};
use super::options::{Dashpot, Shear, SpringLaw};
use super::{Configuration, Contact, Granular};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::any::Any;
use std::cell::RefCell;

/// The phase functions at one phase point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseFunctions {
    /// Kinetic energy sum p^2/2m (peculiar momenta).
    pub kinetic: f64,
    /// Elastic energy sum_pairs k (d - r)^2/2.
    pub potential: f64,
    /// Work rate of the spring protocol, dH/dt at fixed Gamma = (k'/k) U_el (0 if constant).
    pub work_rate: f64,
    /// Number of touching pairs n_c.
    pub contacts: usize,
    /// Phase-space contraction Lambda.
    pub contraction: f64,
    /// Rayleigh dissipation function R.
    pub rayleigh: f64,
    /// Shear stress sigma_xy (pressure-tensor component; negative in steady shear, gdot > 0).
    pub stress_xy: f64,
    /// Tilt derivative W = sum_pairs y_ij F^el_ij,x.
    pub tilt_derivative: f64,
    /// Kinetic temperature 2K / (3N).
    pub kinetic_temperature: f64,
    /// Shear rate gdot of the dynamics the functions were evaluated with.
    pub shear_rate: f64,
    /// Volume V.
    pub volume: f64,
}

impl PhaseFunctions {
    /// H = K + U.
    pub fn energy(&self) -> f64 {
        self.kinetic + self.potential
    }

    /// dH/dt = P - 2R - gdot V sigma_xy along the flow (P = `work_rate`); beta times it,
    /// minus Lambda, is Omega_eq (Eq. (41)), which the crate evaluates only through
    /// [`crate::identities::information::dissipation_function`].
    pub fn energy_rate(&self) -> f64 {
        let dissipative = -2.0 * self.rayleigh - self.shear_rate * self.volume * self.stress_xy;
        // Without a protocol the result is bitwise the constant-spring one (a +0.0 would
        // turn a -0.0 into +0.0 in the outputs).
        if self.work_rate == 0.0 {
            dissipative
        } else {
            self.work_rate + dissipative
        }
    }
}

impl<D: Dashpot, S: Shear> Granular<D, S> {
    /// All phase functions at `s` (constant spring: no time argument needed).
    pub fn phase_functions(&self, s: &Configuration) -> PhaseFunctions {
        self.phase_functions_at(s, 0.0)
    }
}

/// The last phase functions evaluated on this thread and the point they belong to. At an
/// output time the path loop (I and dI/dt) and the recorder (the observables, Omega_eq) ask
/// for the same point up to three times, and one evaluation (all pairs, the contacts'
/// geometry and dashpot) costs about half a leapfrog step at N = 18.
struct LastEvaluation {
    /// The model (a `Granular<D, S, K>`), compared with `==`.
    model: Box<dyn Any>,
    /// The time, by its bits.
    t: u64,
    /// The phase point, compared bit for bit.
    state: Configuration,
    values: PhaseFunctions,
}

thread_local! {
    static LAST_EVALUATION: RefCell<Option<LastEvaluation>> = const { RefCell::new(None) };
    static PAIR_PASSES: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// How many times [`Granular::phase_functions_at`] has run a pass over the pairs on this
/// thread (asked for a point it did not remember): what an output time costs beyond its steps.
pub fn phase_function_pair_passes() -> u64 {
    PAIR_PASSES.get()
}

/// True if `a` and `b` hold the same numbers bit for bit (NaN equals itself, -0 differs
/// from +0): the phase functions of two such points are the same numbers.
fn same_point(a: &Configuration, b: &Configuration) -> bool {
    let same = |x: &[Vector3<f64>], y: &[Vector3<f64>]| {
        x.len() == y.len()
            && x.iter().zip(y).all(|(u, v)| {
                u.iter()
                    .zip(v.iter())
                    .all(|(p, q)| p.to_bits() == q.to_bits())
            })
    };
    a.strain.to_bits() == b.strain.to_bits() && same(&a.r, &b.r) && same(&a.p, &b.p)
}

impl<D: Dashpot, S: Shear, K: SpringLaw> Granular<D, S, K> {
    /// All phase functions at `s` and time `t` (stiffness k(t)) ([`Granular::evaluate_phase_functions`]),
    /// remembered per thread for the last point: asked again for the same model, time and
    /// point (bit for bit), it returns the same numbers without a pass over the pairs.
    pub fn phase_functions_at(&self, s: &Configuration, t: f64) -> PhaseFunctions {
        LAST_EVALUATION.with_borrow_mut(|last| {
            if let Some(l) = last.as_ref() {
                if l.t == t.to_bits()
                    && l.model.downcast_ref::<Self>() == Some(self)
                    && same_point(&l.state, s)
                {
                    return l.values;
                }
            }
            PAIR_PASSES.set(PAIR_PASSES.get() + 1);
            let values = self.evaluate_phase_functions(s, t);
            Self::keep(last, self, s, t, values);
            values
        })
    }

    /// Keep `values`, the phase functions of `s` at `t` computed elsewhere (bitwise
    /// [`Granular::evaluate_phase_functions`]: from a leapfrog step's contact list), as the
    /// thread's last evaluation for [`Granular::phase_functions_at`].
    pub(crate) fn remember_phase_functions(
        &self,
        s: &Configuration,
        t: f64,
        values: PhaseFunctions,
    ) {
        LAST_EVALUATION.with_borrow_mut(|last| Self::keep(last, self, s, t, values));
    }

    /// Store `values` of (`model`, `s`, `t`) in the memo `last`, reusing its buffers.
    fn keep(
        last: &mut Option<LastEvaluation>,
        model: &Self,
        s: &Configuration,
        t: f64,
        values: PhaseFunctions,
    ) {
        match last.as_mut() {
            Some(l) if l.model.is::<Self>() => {
                *l.model.downcast_mut::<Self>().expect("checked") = *model;
                l.t = t.to_bits();
                l.state.clone_from(s);
                l.values = values;
            }
            _ => {
                *last = Some(LastEvaluation {
                    model: Box::new(*model),
                    t: t.to_bits(),
                    state: s.clone(),
                    values,
                })
            }
        }
    }
}

/// The pair sums of the phase functions, accumulated one touching pair at a time
/// ([`PairTerms::add`]) in the pair search's order.
#[derive(Debug, Clone, Copy, Default)]
struct PairTerms {
    contacts: usize,
    potential: f64,
    rayleigh: f64,
    virial_xy: f64,
    tilt: f64,
}

impl PairTerms {
    /// Add touching pair (i, j) at minimum-image separation `rij` with `geometry`: its
    /// energy k (d - r)^2/2, R's (zeta/2) (g . rhat)^2, y_ij (F^el + F^vis)_x and
    /// y_ij F^el_x (the module doc's formulas).
    #[inline(always)]
    fn add<D: Dashpot, S: Shear, K: SpringLaw>(
        &mut self,
        model: &Granular<D, S, K>,
        s: &Configuration,
        k: f64,
        (i, j): (usize, usize),
        rij: &Vector3<f64>,
        geometry: &ContactGeometry,
    ) {
        self.contacts += 1;
        self.potential += pair_energy(geometry, k);
        let f_el = elastic_force(geometry, k);
        self.tilt += rij.y * f_el.x;
        let mut fx = f_el.x;
        if D::ACTIVE {
            let g = model.pair_relative_velocity(&s.p[i], &s.p[j], rij);
            let gn = normal_velocity(geometry, &g);
            self.rayleigh += 0.5 * model.dashpot.zeta() * gn * gn;
            fx += viscous_force(geometry, &g, model.dashpot.zeta()).x;
        }
        self.virial_xy += rij.y * fx;
    }
}

impl<D: Dashpot, S: Shear, K: SpringLaw> Granular<D, S, K> {
    /// All phase functions at `s` and time `t` (stiffness k(t)), in one pass over the pairs
    /// (the formulas of the module doc).
    pub fn evaluate_phase_functions(&self, s: &Configuration, t: f64) -> PhaseFunctions {
        let (d, k) = (self.diameter(), self.stiffness(t));
        let mut terms = PairTerms::default();
        // The touching pairs of `Granular::contacts`, in its order, summed as visited (no list).
        self.search
            .for_each_pair(&self.cell(s.strain), &s.r, d, |i, j, rij| {
                if let Some(geometry) = contact_geometry(&rij, d) {
                    terms.add(self, s, k, (i, j), &rij, &geometry);
                }
            });
        self.phase_functions_of(s, t, &terms)
    }

    /// All phase functions at `s` and time `t` from its touching pairs `contacts`, listed in
    /// the pair search's order (the contacts a leapfrog step left in its rate): the same sums
    /// in the same order as [`Granular::evaluate_phase_functions`], so the same numbers bit
    /// for bit, without the pair search.
    pub fn phase_functions_of_contacts(
        &self,
        s: &Configuration,
        t: f64,
        contacts: &[Contact],
    ) -> PhaseFunctions {
        let k = self.stiffness(t);
        let mut terms = PairTerms::default();
        for c in contacts {
            terms.add(self, s, k, (c.i, c.j), &c.rij, &c.geometry);
        }
        self.phase_functions_of(s, t, &terms)
    }

    /// The phase functions from the pair sums `terms` and the momenta of `s`.
    fn phase_functions_of(&self, s: &Configuration, t: f64, terms: &PairTerms) -> PhaseFunctions {
        let m = self.mass();
        let mut kinetic = 0.0;
        let mut kinetic_xy = 0.0;
        for p in &s.p {
            kinetic += 0.5 * p.norm_squared() / m;
            kinetic_xy += p.x * p.y / m;
        }
        let volume = self.volume();
        let work_rate = if K::RAMPED {
            self.material.stiffness_derivative(t) / self.stiffness(t) * terms.potential
        } else {
            0.0
        };
        PhaseFunctions {
            kinetic,
            potential: terms.potential,
            work_rate,
            contacts: terms.contacts,
            contraction: self.phase_contraction(terms.contacts),
            rayleigh: terms.rayleigh,
            stress_xy: (kinetic_xy + terms.virial_xy) / volume,
            tilt_derivative: terms.tilt,
            kinetic_temperature: 2.0 * kinetic / (3.0 * self.n as f64),
            shear_rate: self.shear.gdot(),
            volume,
        }
    }
}
