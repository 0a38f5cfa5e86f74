//! The paper's system (Sec. IV A): N identical frictionless spheres in 3D with linear
//! spring-dashpot contacts, sheared by the SLLOD equations (Eq. (29)) with Lees-Edwards
//! boundaries:
//!
//! ```text
//! dr_i/dt = p_i/m + gdot y_i xhat,    dp_i/dt = F_i - gdot p_{y,i} xhat.
//! ```
//!
//! The dashpot (`D`), the shear (`S`) and the spring law (`K`, default the constant
//! [`Material`]) are type parameters ([`options`]): an elastic, unsheared scene with a
//! constant spring compiles to a plain periodic elastic-sphere simulation. With a
//! [`options::SpringRamp`] the elastic force, the potential and H use k(t) at the time of
//! each kick (the leapfrog passes t to the first half kick and t + dt to the implicit one).

pub mod adjoint;
pub mod batch;
pub mod contact;
pub mod lanes;
pub mod lees_edwards;
pub mod neighbors;
pub mod options;
pub mod paper;
pub mod phase_functions;
pub mod tangent;

use crate::dynamics::{Model, PhasePoint, Split};
use crate::error::SimError;
use contact::{contact_geometry, elastic_force, viscous_force, ContactGeometry};
use lanes::{select3, Lanes};
use lees_edwards::LeesEdwards;
use nalgebra::Vector3;
use neighbors::{PairSearch, VerletList};
use options::{Dashpot, Shear, SpringLaw};
use serde::{Deserialize, Serialize};

/// Positions, peculiar momenta and the accumulated Lees-Edwards strain.
#[derive(Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Configuration {
    /// Positions r_i (wrapped into the primary cell after each step).
    pub r: Vec<Vector3<f64>>,
    /// Peculiar momenta p_i.
    pub p: Vec<Vector3<f64>>,
    /// Accumulated strain s = int gdot dt (image offset s L).
    pub strain: f64,
}

impl Clone for Configuration {
    fn clone(&self) -> Self {
        Configuration {
            r: self.r.clone(),
            p: self.p.clone(),
            strain: self.strain,
        }
    }

    /// Field by field into the buffers already held (the derived `clone_from` clones and
    /// drops: four allocations per event-timed tangent step, which keeps the step's start).
    fn clone_from(&mut self, source: &Self) {
        self.r.clone_from(&source.r);
        self.p.clone_from(&source.p);
        self.strain = source.strain;
    }
}

impl PhasePoint for Configuration {
    fn axpy(&mut self, a: f64, o: &Self) {
        for (x, y) in self.r.iter_mut().zip(&o.r) {
            *x += a * y;
        }
        for (x, y) in self.p.iter_mut().zip(&o.p) {
            *x += a * y;
        }
        self.strain += a * o.strain;
    }
    fn coordinates(&self) -> Vec<f64> {
        let mut v: Vec<f64> = self
            .r
            .iter()
            .chain(&self.p)
            .flat_map(|x| x.iter().copied())
            .collect();
        v.push(self.strain);
        v
    }
    fn set_coordinates(&mut self, c: &[f64]) {
        let n = self.r.len();
        for i in 0..n {
            self.r[i] = Vector3::new(c[3 * i], c[3 * i + 1], c[3 * i + 2]);
            let k = 3 * (n + i);
            self.p[i] = Vector3::new(c[k], c[k + 1], c[k + 2]);
        }
        self.strain = c[6 * n];
    }
}

/// Material and cell parameters (units of the paper: m = d = k = 1 by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Particle mass m.
    pub mass: f64,
    /// Diameter d.
    pub diameter: f64,
    /// Spring constant k.
    pub stiffness: f64,
}

/// One touching pair at the current positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// First particle.
    pub i: usize,
    /// Second particle.
    pub j: usize,
    /// Minimum-image separation r_i - r_j.
    pub rij: Vector3<f64>,
    /// Normal and overlap.
    pub geometry: ContactGeometry,
}

/// The sheared granular system with dashpot `D`, shear `S` and spring law `K`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Granular<D, S, K = Material> {
    /// Number of particles.
    pub n: usize,
    /// Cubic cell edge L.
    pub length: f64,
    /// m, d and the spring law k(t): a [`Material`] (constant k) or a protocol
    /// ([`options::SpringLaw`]). In code generic over `K` read m and d from
    /// [`Granular::mass`] and [`Granular::diameter`] and k from [`Granular::stiffness`].
    pub material: K,
    /// The viscous contact law.
    pub dashpot: D,
    /// The imposed shear rate.
    pub shear: S,
    /// Pair search method.
    pub search: PairSearch,
}

/// Momentum-rate buffer of the leapfrog, with the scratch space its implicit kick needs.
#[derive(Debug, Clone, Default)]
pub struct GranularRate {
    /// dp_i/dt.
    pub pdot: Vec<Vector3<f64>>,
    contacts: Vec<Contact>,
    elastic: Vec<Vector3<f64>>,
    start: Vec<Vector3<f64>>,
    coordination: Vec<u32>,
    /// The dashpot forces F_vis of the last rates (the implicit kick's starting guess).
    viscous: ViscousHistory<f64>,
    /// The contraction bound q of the last implicit kick ([`Granular::implicit_contraction`]
    /// of its contacts and half step; the tangent's kick iterates the same dashpot map).
    contraction_bound: f64,
    neighbors: VerletList,
    kicks: u64,
    sweeps: u64,
}

impl GranularRate {
    /// The Verlet list kept between steps (used with [`PairSearch::VerletList`]).
    pub fn neighbors(&self) -> &VerletList {
        &self.neighbors
    }

    /// Implicit kicks done with this buffer, and the dashpot sums (fixed-point sweeps) they
    /// took: the cost of the kick's starting guess ([`ViscousHistory`]).
    pub fn implicit_sweeps(&self) -> (u64, u64) {
        (self.kicks, self.sweeps)
    }
}

/// The dashpot forces F_vis = F - F_el per particle of the last three rates, in every lane:
/// the implicit kick's starting guess extrapolates them to the new step,
/// 3 v_n - 3 v_{n-1} + v_{n-2} (error O((omega dt)^3) of F_vis for a contact vibrating at
/// omega, against O(omega dt) for the last value alone), with fewer points after a reset
/// (2 v_n - v_{n-1}, then v_n). The fixed point and the stopping rule are the kick's own:
/// only the number of sweeps to round-off changes (2 -> 1 in most steps at the paper's
/// parameters; a contact that opens or closes makes its particles' guess O(F_vis) wrong,
/// and that step takes the usual sweeps).
#[derive(Debug, Clone, Default)]
pub struct ViscousHistory<T> {
    /// Newest first.
    rates: [Vec<Vector3<T>>; 3],
    kept: usize,
}

impl<T: Lanes> ViscousHistory<T> {
    /// No rate kept yet, for `n` particles.
    pub fn new(n: usize) -> Self {
        let zero = vec![Vector3::repeat(T::zero()); n];
        ViscousHistory {
            rates: [zero.clone(), zero.clone(), zero],
            kept: 0,
        }
    }

    /// The buffer of the next rate of `n` particles (the oldest one's, overwritten by the
    /// caller); it is the newest from then on.
    #[inline(always)]
    fn next(&mut self, n: usize) -> &mut [Vector3<T>] {
        self.rates.rotate_right(1);
        self.kept = (self.kept + 1).min(3);
        self.rates[0].resize(n, Vector3::repeat(T::zero()));
        &mut self.rates[0]
    }

    /// Keep nothing (a reset: the next guess is the fixed part alone).
    #[inline]
    fn forget(&mut self) {
        self.kept = 0;
    }

    /// The extrapolated F_vis of particle `i` at the next kick.
    #[inline(always)]
    fn guess(&self, i: usize) -> Vector3<T> {
        let [v0, v1, v2] = &self.rates;
        match self.kept {
            0 => Vector3::repeat(T::zero()),
            1 => v0[i],
            2 => v0[i] * T::splat(2.0) - v1[i],
            _ => (v0[i] - v1[i]) * T::splat(3.0) + v2[i],
        }
    }
}

/// Fixed-point iterations allowed for the implicit dashpot kick. The iteration contracts
/// by ~ (dt/2) zeta z / m per sweep (z = contacts per particle), 1e-5 at the paper's
/// parameters, so round-off is reached in 3-4 sweeps; 50 sweeps without convergence mean
/// dt zeta / m is far too large.
pub const IMPLICIT_MAX_SWEEPS: usize = 50;

/// Relative error at which the state's implicit kick stops: the a-priori bound
/// q/(1-q) |dp| of the fixed point's error within 2 eps of the largest momentum component,
/// i.e. the fixed point to round-off. The state's path must be the symmetric, reversible
/// map of the leapfrog: the backward runs of I and the conjugate dynamics retrace it to
/// round-off (docs/physics.md 3.4, 3.7; tests/time_reversal.rs).
pub const STATE_KICK_TOLERANCE: f64 = 2.0 * f64::EPSILON;

/// Relative error at which the linearised implicit kicks stop: the tangent's
/// ([`tangent`]) and its transpose, the adjoint's ([`adjoint`]); the a-priori bound
/// q/(1-q) |d delta| within 1e-9 of the largest component of the tangent (cotangent).
///
/// A tangent or cotangent never feeds back into the path: it only gives the derivatives of
/// I (the pointwise Omega of a prepared start, docs/physics.md 3.7(f, g)), so the paths and
/// every result that does not read those derivatives keep their bits. Each kick is linear,
/// so its error is at most a relative 1e-9 of the vector it returns. The errors of a
/// preparation's kicks are carried like the tangent itself, so after n kicks at most
/// n 1e-9 e^{lambda t0} relative in the worst case (2e-5 after the 1667 kicks of t0 = 5 at
/// dt = 0.003); a kick's actual error, the next sweep's change, is q ~ 1e-4 times its last
/// change, and the carried dI . w agrees with the backward run's to 2.5e-11 at t0 = 5
/// (tests/adjoint.rs). The paper-scale results of paper-fig2 and paper-fig5-t5 move by at
/// most 7e-10 relative against kicks stopped at round-off, their standard errors are 1e-3
/// relative and more. `granular::tangent::tests::the_tangent_kick_reaches_its_fixed_point`
/// holds the kick to this tolerance (a looser constant fails it). At round-off (2 eps) the
/// kicks took a second and third sweep in most kicks at the paper-scale dt = 0.01, where
/// the first sweep after the extrapolated guess changes the tangent by 1e-11 to 1e-5 of it
/// and the bound is q times that: the tangent's implicit kick was 31 % of a paper-fig2
/// shard's instructions, and is 25 % with this tolerance (VERIFICATION.md "Speed",
/// 2026-12-25, sixth round).
pub const LINEAR_KICK_TOLERANCE: f64 = 1e-9;

/// Largest distance, in diameters, a particle may move in one step (checked at output
/// times). Two particles approaching at speed v close their gap by 2 v dt per step; past
/// d/2 per particle a pair can go from touching to coincident centres in one step, where
/// the contact force k (d - r) along r/|r| is neither resolved nor defined. The paper's run
/// moves 2e-4 d per step at 1/beta = 0.004 and 0.04 d in the hot regime it heats into by
/// t = 200.
pub const MAX_STEP_DISPLACEMENT: f64 = 0.5;

/// Cell edge L = (N pi d^3 / (6 phi))^(1/3) for volume fraction phi.
pub fn box_length(n: usize, volume_fraction: f64, diameter: f64) -> f64 {
    (n as f64 * std::f64::consts::PI * diameter.powi(3) / (6.0 * volume_fraction)).cbrt()
}

impl Granular<options::Elastic, options::NoShear> {
    /// `n` spheres of `material` in a cubic cell of edge `length`: elastic, unsheared, the
    /// default pair search (the Verlet list, [`PairSearch::default`]). Add the physics with
    /// [`Granular::with_dashpot`], [`Granular::with_shear`], [`Granular::with_spring`] and
    /// [`Granular::with_search`].
    pub fn new(n: usize, length: f64, material: Material) -> Self {
        Granular {
            n,
            length,
            material,
            dashpot: options::Elastic,
            shear: options::NoShear,
            search: PairSearch::default(),
        }
    }
}

impl<D: Dashpot, S: Shear, K: SpringLaw> Granular<D, S, K> {
    /// The same cell and particles with the given options.
    fn with_options<E: Dashpot, T: Shear, L: SpringLaw>(
        &self,
        dashpot: E,
        shear: T,
        material: L,
    ) -> Granular<E, T, L> {
        Granular {
            n: self.n,
            length: self.length,
            material,
            dashpot,
            shear,
            search: self.search,
        }
    }

    /// The same system with another dashpot.
    pub fn with_dashpot<E: Dashpot>(&self, dashpot: E) -> Granular<E, S, K> {
        self.with_options(dashpot, self.shear, self.material)
    }

    /// The same system with another shear.
    pub fn with_shear<T: Shear>(&self, shear: T) -> Granular<D, T, K> {
        self.with_options(self.dashpot, shear, self.material)
    }

    /// The same system with another pair search.
    pub fn with_search(&self, search: PairSearch) -> Self {
        Granular { search, ..*self }
    }

    /// Particle mass m.
    #[inline]
    pub fn mass(&self) -> f64 {
        self.material.material().mass
    }

    /// Diameter d.
    #[inline]
    pub fn diameter(&self) -> f64 {
        self.material.material().diameter
    }

    /// Spring constant k(t).
    #[inline]
    pub fn stiffness(&self, t: f64) -> f64 {
        self.material.stiffness(t)
    }

    /// The same system with the spring frozen at k(t): constant stiffness k(t), for
    /// equilibrium sampling at a fixed protocol parameter (thermodynamic integration).
    pub fn frozen(&self, t: f64) -> Granular<D, S> {
        self.with_spring(Material {
            stiffness: self.stiffness(t),
            ..self.material.material()
        })
    }

    /// The same system with another spring law.
    pub fn with_spring<L: SpringLaw>(&self, spring: L) -> Granular<D, S, L> {
        self.with_options(self.dashpot, self.shear, spring)
    }

    /// The Lees-Edwards cell at strain `strain`.
    #[inline]
    pub fn cell(&self, strain: f64) -> LeesEdwards {
        LeesEdwards::new(self.length, strain)
    }

    /// Volume V = L^3.
    pub fn volume(&self) -> f64 {
        self.length.powi(3)
    }

    /// Relative velocity g_ij = (p_i - p_j)/m + gdot y_ij xhat (Eq. (32)), y_ij minimum image.
    #[inline]
    pub fn relative_velocity(&self, c: &Contact, p: &[Vector3<f64>]) -> Vector3<f64> {
        self.pair_relative_velocity(&p[c.i], &p[c.j], &c.rij)
    }

    /// g_ij = (p_i - p_j)/m + gdot y_ij xhat (Eq. (32)) of a pair at minimum-image
    /// separation `rij`, in every lane.
    #[inline(always)]
    pub fn pair_relative_velocity<T: Lanes>(
        &self,
        pi: &Vector3<T>,
        pj: &Vector3<T>,
        rij: &Vector3<T>,
    ) -> Vector3<T> {
        // Times 1/m (hoisted out of the contact loops): no division per contact.
        let mut g = (pi - pj) * T::splat(1.0 / self.mass());
        g.x += T::splat(self.shear.gdot()) * rij.y;
        g
    }

    /// All touching pairs, appended to `out` (cleared first).
    pub fn contacts_into(&self, s: &Configuration, out: &mut Vec<Contact>) {
        out.clear();
        let d = self.diameter();
        self.search
            .for_each_pair(&self.cell(s.strain), &s.r, d, |i, j, rij| {
                if let Some(geometry) = contact_geometry(&rij, d) {
                    out.push(Contact {
                        i,
                        j,
                        rij,
                        geometry,
                    });
                }
            });
    }

    /// Number of touching pairs n_c (no allocation).
    pub fn contact_count(&self, s: &Configuration) -> usize {
        let d = self.diameter();
        let mut n = 0;
        self.search
            .for_each_pair(&self.cell(s.strain), &s.r, d, |_, _, rij| {
                n += usize::from(contact_geometry(&rij, d).is_some());
            });
        n
    }

    /// The phase-space contraction Lambda = sum_i d/dp_i . F_i^vis = -(2 zeta / m) n_c of a
    /// state with `contacts` touching pairs (Eq. (36)): each contact's dashpot force
    /// -zeta (g . n) n, g = (p_i - p_j)/m + ..., has d/dp_i . F = -zeta/m, and the same for j.
    /// The one formula for Lambda: [`Model::contraction`] and
    /// [`phase_functions::PhaseFunctions::contraction`] both use it.
    #[inline]
    pub fn phase_contraction(&self, contacts: usize) -> f64 {
        -2.0 * self.dashpot.zeta() / self.mass() * contacts as f64
    }

    /// All touching pairs.
    pub fn contacts(&self, s: &Configuration) -> Vec<Contact> {
        let mut v = Vec::new();
        self.contacts_into(s, &mut v);
        v
    }

    /// Forces F_i = sum_j (F_ij^el + F_ij^vis) at momenta `p` over the given contacts,
    /// written into `out`; the elastic part is taken from `elastic`.
    fn total_forces(
        &self,
        contacts: &[Contact],
        elastic: &[Vector3<f64>],
        p: &[Vector3<f64>],
        out: &mut [Vector3<f64>],
    ) {
        out.copy_from_slice(elastic);
        if D::ACTIVE {
            let zeta = self.dashpot.zeta();
            let mut sums = PairSums::new(out);
            for c in contacts {
                let f = viscous_force(&c.geometry, &self.relative_velocity(c, p), zeta);
                sums.add(c.i, c.j, f);
            }
        }
    }

    /// All touching pairs into `contacts` (cleared first) and their elastic forces at time
    /// `t` (stiffness k(t)) into `elastic`, in one pass over the pairs; each force is summed
    /// in contact order. With [`PairSearch::VerletList`] and a kept `list`, the pairs come
    /// from it (updated first).
    fn contacts_and_elastic(
        &self,
        s: &Configuration,
        t: f64,
        contacts: &mut Vec<Contact>,
        elastic: &mut Vec<Vector3<f64>>,
        list: Option<&mut VerletList>,
    ) {
        contacts.clear();
        elastic.clear();
        elastic.resize(self.n, Vector3::zeros());
        let (d, k) = (self.diameter(), self.stiffness(t));
        let mut visit = |i, j, rij| {
            if let Some(geometry) = contact_geometry(&rij, d) {
                let f = elastic_force(&geometry, k);
                elastic[i] += f;
                elastic[j] -= f;
                contacts.push(Contact {
                    i,
                    j,
                    rij,
                    geometry,
                });
            }
        };
        let le = self.cell(s.strain);
        match (self.search, list) {
            (PairSearch::VerletList, Some(list)) => {
                list.update(&le, &s.r, d);
                list.for_each_pair(&le, &s.r, d, &mut visit);
            }
            _ => self.search.for_each_pair(&le, &s.r, d, &mut visit),
        }
    }

    /// Lipschitz constant q (max norm) of the implicit-kick map p -> p_start + h F(p):
    /// a contact changes g . rhat by at most 2 sqrt(3) |dp|_inf / m, a particle has z_i
    /// contacts, and the triangular shear update multiplies by at most (1 + h |gdot|), so
    /// q = h (|zeta|/m) 2 sqrt(3) z_max (1 + h |gdot|). About 4e-5 at the paper's parameters.
    fn implicit_contraction(
        &self,
        contacts: &[Contact],
        h: f64,
        per_particle: &mut Vec<u32>,
    ) -> f64 {
        if !D::ACTIVE {
            return 0.0;
        }
        per_particle.clear();
        per_particle.resize(self.n, 0);
        for c in contacts {
            per_particle[c.i] += 1;
            per_particle[c.j] += 1;
        }
        let z_max = per_particle.iter().copied().max().unwrap_or(0) as f64;
        self.implicit_contraction_bound(z_max, h)
    }

    /// q = h (|zeta|/m) 2 sqrt(3) z_max (1 + h |gdot|) of [`Granular::implicit_contraction`]
    /// from the largest coordination `z_max`, in every lane.
    #[inline(always)]
    fn implicit_contraction_bound<T: Lanes>(&self, z_max: T, h: f64) -> T {
        T::splat(h * (self.dashpot.zeta().abs() / self.mass()) * 2.0 * 3f64.sqrt())
            * z_max
            * T::splat(1.0 + h * self.shear.gdot().abs())
    }

    /// The implicit kick's stopping rule after sweep `sweep` with largest change `change`
    /// (the previous sweep's `previous`) and largest momentum component `scale`: the
    /// a-priori error bound q/(1-q) * change of a contraction with constant q is within
    /// `tolerance` of `scale` ([`STATE_KICK_TOLERANCE`], [`LINEAR_KICK_TOLERANCE`]); or the
    /// change itself is at round-off; or it stalled there. Per lane.
    #[inline(always)]
    fn implicit_converged<T: Lanes>(
        q: T,
        change: T,
        previous: T,
        scale: T,
        sweep: usize,
        tolerance: f64,
    ) -> T::SimdBool {
        let eps = T::splat(f64::EPSILON);
        let bound = q.simd_lt(T::splat(0.5))
            & (change * q / (T::one() - q)).simd_le(T::splat(tolerance) * scale);
        let at_round_off = change.simd_le(T::splat(4.0) * eps * scale);
        let stalled = T::splat(sweep as f64).simd_ge(T::splat(2.0))
            & change.simd_ge(previous)
            & change.simd_lt(T::splat(1e-9) * scale);
        bound | at_round_off | stalled
    }

    /// The stopping rule of the linearised kicks (the tangent's and the adjoint's,
    /// [`LINEAR_KICK_TOLERANCE`]); without a dashpot a kick is explicit, done in one sweep.
    #[inline(always)]
    fn linear_kick_converged(q: f64, change: f64, previous: f64, scale: f64, sweep: usize) -> bool {
        !D::ACTIVE
            || Self::implicit_converged(q, change, previous, scale, sweep, LINEAR_KICK_TOLERANCE)
    }

    /// p' from p_start and forces F: p'_y = p_y + h F_y, then p'_x = p_x + h (F_x - gdot p'_y),
    /// p'_z = p_z + h F_z. Exact for the shear term, which is triangular in (p_x, p_y). With
    /// `TRANSPOSED` the transpose of that triangle, x first: p'_x = p_x + h F_x, then
    /// p'_y = p_y + h (F_y - gdot p'_x) (the adjoint's kick, `super::adjoint`).
    /// Returns the largest change of any component (NaN if a change is NaN), the particle it
    /// belongs to if `NAME_WORST` (else 0: only a kick's last allowed sweep names it, for its
    /// error), and the largest component of p' (at least the smallest normal float), per
    /// lane; lanes outside `active` keep their p (a converged replica of a batch does not
    /// move while its lane-mates iterate on).
    ///
    /// The largest change and component are running maxima, exact and independent of the
    /// order, so the same numbers as a comparison particle by particle; tracking the particle
    /// in every sweep made the comparison, its blend and the next particle's comparison one
    /// serial chain, about a tenth of the paper's step (0.90 of it without, 2026-12-24;
    /// VERIFICATION.md "Speed").
    #[inline(always)]
    fn triangular_update<T: Lanes, const NAME_WORST: bool, const TRANSPOSED: bool>(
        &self,
        start: &[Vector3<T>],
        f: &[Vector3<T>],
        h: f64,
        active: T::SimdBool,
        p: &mut [Vector3<T>],
    ) -> (T, T, T) {
        let (gdot, h) = (T::splat(self.shear.gdot()), T::splat(h));
        let (mut change, mut worst) = (T::zero(), T::zero());
        let mut not_a_number = T::zero().simd_ne(T::zero());
        let mut scale = T::splat(f64::MIN_POSITIVE);
        for (i, ((pi, s), fi)) in p.iter_mut().zip(start).zip(f).enumerate() {
            let new = if TRANSPOSED {
                let x = s.x + h * fi.x;
                Vector3::new(x, s.y + h * (fi.y - gdot * x), s.z + h * fi.z)
            } else {
                let y = s.y + h * fi.y;
                Vector3::new(s.x + h * (fi.x - gdot * y), y, s.z + h * fi.z)
            };
            let c = (new - *pi).amax();
            if NAME_WORST {
                let worse = c.simd_gt(change) | c.simd_ne(c);
                worst = T::blend(worse, T::splat(i as f64), worst);
            }
            not_a_number = not_a_number | c.simd_ne(c);
            change = change.simd_max(c);
            scale = scale.simd_max(new.amax());
            *pi = select3(active, new, *pi);
        }
        let change = T::blend(not_a_number, T::splat(f64::NAN), change);
        (change, worst, scale)
    }

    /// [`Granular::triangular_update`] as sweep `sweep` of an implicit kick runs it, naming
    /// the particle that changed most only in the last allowed sweep (the one a kick that
    /// does not converge reports).
    #[inline(always)]
    fn sweep_update<T: Lanes, const TRANSPOSED: bool>(
        &self,
        start: &[Vector3<T>],
        f: &[Vector3<T>],
        h: f64,
        active: T::SimdBool,
        p: &mut [Vector3<T>],
        sweep: usize,
    ) -> (T, T, T) {
        if sweep + 1 == IMPLICIT_MAX_SWEEPS {
            self.triangular_update::<T, true, TRANSPOSED>(start, f, h, active, p)
        } else {
            self.triangular_update::<T, false, TRANSPOSED>(start, f, h, active, p)
        }
    }

    /// Keep the dashpot part F - F_el of the forces `forces` as the newest rate of `viscous`
    /// (the next implicit kicks' starting guess) and turn `forces` into the momentum rate
    /// F - gdot p_y xhat.
    #[inline(always)]
    fn keep_viscous<T: Lanes>(
        &self,
        forces: &mut [Vector3<T>],
        viscous: &mut ViscousHistory<T>,
        elastic: &[Vector3<T>],
        p: &[Vector3<T>],
    ) {
        if D::ACTIVE {
            for ((v, f), e) in viscous
                .next(forces.len())
                .iter_mut()
                .zip(forces.iter())
                .zip(elastic)
            {
                *v = *f - e;
            }
        }
        let gdot = T::splat(self.shear.gdot());
        for (f, p) in forces.iter_mut().zip(p) {
            f.x -= gdot * p.y;
        }
    }
}

impl<D: Dashpot, S: Shear, K: SpringLaw> Granular<D, S, K> {
    /// The error of an implicit kick (`what`, e.g. of one batch replica) whose fixed point
    /// did not converge at time `t` with half step `h`, from the last iterate `p` (of that
    /// replica): if a component of `p` is not finite (the scalar kicks stop at the first
    /// sweep whose change is NaN, the batch after [`IMPLICIT_MAX_SWEEPS`]), the first
    /// particle whose momentum is not (a non-finite input spreads along the contacts in the
    /// sweeps: after one sweep it is the particle that carried it or a partner); else, after
    /// [`IMPLICIT_MAX_SWEEPS`] sweeps, `particle`, the one that changed most in the last
    /// sweep, and dt zeta / m.
    pub(crate) fn implicit_kick_diverged(
        &self,
        t: f64,
        h: f64,
        particle: usize,
        p: impl IntoIterator<Item = Vector3<f64>>,
        what: &str,
    ) -> SimError {
        let non_finite = p
            .into_iter()
            .enumerate()
            .find(|(_, p)| !p.iter().all(|x| x.is_finite()));
        let dt_zeta_m = 2.0 * h * self.dashpot.zeta().abs() / self.mass();
        let (particle, cause) = match non_finite {
            Some((i, p)) => (
                i,
                format!(
                    "{what} met a non-finite momentum {p:?}: a non-finite input, or dt zeta/m = {dt_zeta_m} so large that the iteration overflowed"
                ),
            ),
            None => (
                particle,
                format!(
                    "{what} did not converge in {IMPLICIT_MAX_SWEEPS} sweeps: dt zeta/m = {dt_zeta_m} is too large"
                ),
            ),
        };
        SimError::BlowUp {
            step: 0,
            time: t,
            particle,
            cause,
        }
    }

    /// The exact SLLOD drift of the positions with frozen momenta over `dt`, in every lane:
    /// y += dt p_y/m, z += dt p_z/m, x += dt (p_x/m + gdot (y + dt p_y / 2m)).
    #[inline(always)]
    fn sllod_drift<T: Lanes>(&self, r: &mut [Vector3<T>], p: &[Vector3<T>], dt: f64) {
        let gdot = T::splat(self.shear.gdot());
        let inv_m = T::splat(1.0 / self.mass());
        let (dt, half_dt) = (T::splat(dt), T::splat(0.5 * dt));
        for (r, p) in r.iter_mut().zip(p) {
            let (vy, y) = (p.y * inv_m, r.y);
            r.x += dt * (p.x * inv_m + gdot * (y + half_dt * vy));
            r.y += dt * vy;
            r.z += dt * p.z * inv_m;
        }
    }
}

/// True if every position of `r` lies in the primary cell [0, L)^3 (false for NaN), tested
/// without a branch per particle.
#[inline]
pub(crate) fn inside_cell(r: &[Vector3<f64>], length: f64) -> bool {
    let mut inside = true;
    for x in r {
        inside &= (x.x >= 0.0) & (x.x < length);
        inside &= (x.y >= 0.0) & (x.y < length);
        inside &= (x.z >= 0.0) & (x.z < length);
    }
    inside
}

/// True if every component of `v` is finite: x - x is +0 for a finite x and NaN for an
/// infinite or NaN one, so a sum of them is NaN exactly when some x is not finite. The
/// three sums are lane-wise and need no early exit, so the loop vectorises (the per-component
/// test with its branches was 1.5-2 % of a paper step; `Model::check_finite` names the
/// particle only when this fails).
#[inline]
fn all_finite(v: &[Vector3<f64>]) -> bool {
    let mut sum = Vector3::zeros();
    for x in v {
        #[allow(clippy::eq_op, reason = "x - x is NaN exactly when x is not finite")]
        let zero_or_nan = x - x;
        sum += zero_or_nan;
    }
    sum.iter().all(|s| !s.is_nan())
}

/// Pair forces summed into per-particle totals, `out[i] += f` and `out[j] -= f` pair by pair
/// in the order given: the same additions in the same order (bit for bit), with the total
/// of the current pair's first particle held in a register while consecutive pairs share it
/// (the pair searches list the pairs of one i together). No pair of such a run touches
/// `out[i]` otherwise (j != i), so only the load and store through memory change: summed
/// in memory, the pairs of one i formed one store-to-load chain.
pub(crate) struct PairSums<'a, T: Lanes = f64> {
    out: &'a mut [Vector3<T>],
    first: usize,
    total: Vector3<T>,
}

impl<'a, T: Lanes> PairSums<'a, T> {
    /// Sums into `out` (its current values are the start of every sum).
    #[inline(always)]
    pub(crate) fn new(out: &'a mut [Vector3<T>]) -> Self {
        let total = out.first().copied().unwrap_or(Vector3::repeat(T::zero()));
        PairSums {
            out,
            first: 0,
            total,
        }
    }

    /// out[i] += f, out[j] -= f.
    #[inline(always)]
    pub(crate) fn add(&mut self, i: usize, j: usize, f: Vector3<T>) {
        self.hold(i);
        self.total += f;
        self.out[j] -= f;
    }

    /// out[i] += f, out[j] -= f in the lanes where `mask` holds (a batch's pair that touches
    /// in some lanes only).
    #[inline(always)]
    pub(crate) fn add_where(&mut self, mask: T::SimdBool, i: usize, j: usize, f: Vector3<T>) {
        self.hold(i);
        self.total = select3(mask, self.total + f, self.total);
        self.out[j] = select3(mask, self.out[j] - f, self.out[j]);
    }

    /// Keep out[i]'s total in the register (storing the one held before).
    #[inline(always)]
    fn hold(&mut self, i: usize) {
        if i != self.first {
            self.out[self.first] = self.total;
            self.first = i;
            self.total = self.out[i];
        }
    }
}

impl<T: Lanes> Drop for PairSums<'_, T> {
    #[inline(always)]
    fn drop(&mut self) {
        if let Some(o) = self.out.get_mut(self.first) {
            *o = self.total;
        }
    }
}

impl<D: Dashpot, S: Shear, K: SpringLaw> Model for Granular<D, S, K> {
    type State = Configuration;

    fn velocity(&self, s: &Configuration, t: f64, out: &mut Configuration) {
        let gdot = self.shear.gdot();
        let (mut contacts, mut elastic) = (Vec::new(), Vec::new());
        self.contacts_and_elastic(s, t, &mut contacts, &mut elastic, None);
        self.total_forces(&contacts, &elastic, &s.p, &mut out.p);
        for i in 0..self.n {
            out.r[i] = s.p[i] / self.mass();
            out.r[i].x += gdot * s.r[i].y;
            out.p[i].x -= gdot * s.p[i].y;
        }
        out.strain = gdot;
    }

    /// Lambda = -(2 zeta / m) n_c ([`Granular::phase_contraction`], Eq. (36)).
    fn contraction(&self, s: &Configuration, _t: f64) -> f64 {
        if D::ACTIVE {
            self.phase_contraction(self.contact_count(s))
        } else {
            0.0
        }
    }

    /// H(Gamma, k(t)).
    fn energy(&self, s: &Configuration, t: f64) -> f64 {
        self.phase_functions_at(s, t).energy()
    }

    /// dH/dt = P - 2R - gdot V sigma_xy, exact along the flow
    /// ([`phase_functions::PhaseFunctions::energy_rate`]).
    fn energy_rate(&self, s: &Configuration, t: f64) -> f64 {
        self.phase_functions_at(s, t).energy_rate()
    }

    /// H and dH/dt from one [`Granular::phase_functions_at`].
    fn energy_and_rate(&self, s: &Configuration, t: f64) -> (f64, f64) {
        let f = self.phase_functions_at(s, t);
        (f.energy(), f.energy_rate())
    }

    /// zeta -> -zeta, gdot -> -gdot; the spring law is kept (the time reverse of a ramp
    /// k(t) is the model with the reversed law k(tau - t), a different protocol).
    fn conjugate(&self) -> Self {
        Granular {
            dashpot: self.dashpot.conjugate(),
            shear: self.shear.conjugate(),
            ..*self
        }
    }

    fn time_reversal(&self, s: &Configuration) -> Configuration {
        Configuration {
            r: s.r.clone(),
            p: s.p.iter().map(|p| -p).collect(),
            strain: s.strain,
        }
    }

    fn wrap(&self, s: &mut Configuration) {
        // The shift is the identity in the primary cell, where nearly every particle is after
        // a step: one branch-free test of all of them first (the per-particle tests with
        // their branches, and the cell's offset, were 1.5-2 % of a paper step).
        if inside_cell(&s.r, self.length) {
            return;
        }
        let le = self.cell(s.strain);
        for r in &mut s.r {
            le.shift(r);
        }
    }

    fn check_finite(&self, s: &Configuration, step: u64, time: f64) -> Result<(), SimError> {
        if all_finite(&s.r) && all_finite(&s.p) {
            return Ok(());
        }
        for (i, (r, p)) in s.r.iter().zip(&s.p).enumerate() {
            let cause = if !r.iter().all(|x| x.is_finite()) {
                format!("non-finite position {r:?}")
            } else if !p.iter().all(|x| x.is_finite()) {
                format!("non-finite momentum {p:?}")
            } else {
                continue;
            };
            return Err(SimError::BlowUp {
                step,
                time,
                particle: i,
                cause: format!("{cause}; the step dt is likely too large for k/m and zeta/m"),
            });
        }
        Ok(())
    }

    /// Refuses a step in which the fastest particle moves more than
    /// [`MAX_STEP_DISPLACEMENT`] diameters relative to the flow around it: its peculiar
    /// displacement |p|/m dt plus half the streaming displacement |gdot| d dt of a touching
    /// partner (|y_ij| <= d). Two touching particles then close their gap by at most
    /// 2 MAX_STEP_DISPLACEMENT d = d per step (|p_i - p_j|/m dt + |gdot| |y_ij| dt), the
    /// criterion's reason; the shear term stops a run at an extreme shear rate whose peculiar
    /// velocities stay small (tests/stability.rs).
    fn check_resolution(
        &self,
        s: &Configuration,
        dt: f64,
        step: u64,
        time: f64,
    ) -> Result<(), SimError> {
        let (fastest, p2) =
            s.p.iter()
                .map(|p| p.norm_squared())
                .enumerate()
                .fold(
                    (0, 0.0),
                    |best, (i, p2)| if p2 > best.1 { (i, p2) } else { best },
                );
        let speed = p2.sqrt() / self.mass();
        let streaming = 0.5 * self.shear.gdot().abs() * self.diameter() * dt;
        let moved = speed * dt + streaming;
        if moved <= MAX_STEP_DISPLACEMENT * self.diameter() {
            return Ok(());
        }
        Err(SimError::BlowUp {
            step,
            time,
            particle: fastest,
            cause: format!(
                "it moves {moved:.3e} per step relative to its touching partners (speed {speed:.3e} x dt {dt:.4e}, plus {streaming:.3e} from the shear |gdot| d dt / 2), more than {MAX_STEP_DISPLACEMENT} diameters: a pair can pass from touching to coincident centres within one step, so the contacts are no longer resolved (the system heated up, the shear rate is too high for dt, or the integration is unstable; reduce dt)"
            ),
        })
    }
}

impl<D: Dashpot, S: Shear, K: SpringLaw> Split for Granular<D, S, K> {
    type MomentumRate = GranularRate;

    fn new_momentum_rate(&self, _s: &Configuration) -> GranularRate {
        GranularRate {
            pdot: vec![Vector3::zeros(); self.n],
            contacts: Vec::new(),
            elastic: vec![Vector3::zeros(); self.n],
            start: vec![Vector3::zeros(); self.n],
            coordination: vec![0; self.n],
            viscous: ViscousHistory::new(self.n),
            contraction_bound: 0.0,
            neighbors: VerletList::default(),
            kicks: 0,
            sweeps: 0,
        }
    }

    /// Exact drift with frozen momenta: y += dt p_y/m, z += dt p_z/m,
    /// x += dt (p_x/m + gdot (y + dt p_y / 2m)), strain += gdot dt.
    fn drift(&self, s: &mut Configuration, _t: f64, dt: f64) {
        self.sllod_drift(&mut s.r, &s.p, dt);
        s.strain += self.shear.gdot() * dt;
    }

    fn momentum_rate(&self, s: &Configuration, t: f64, out: &mut GranularRate) {
        self.contacts_and_elastic(
            s,
            t,
            &mut out.contacts,
            &mut out.elastic,
            Some(&mut out.neighbors),
        );
        self.total_forces(&out.contacts, &out.elastic, &s.p, &mut out.pdot);
        self.keep_viscous(&mut out.pdot, &mut out.viscous, &out.elastic, &s.p);
    }

    /// Lambda = -(2 zeta / m) n_c with the contacts the rate was computed from: after a
    /// leapfrog step those of the state it reached, so no second pair search.
    fn rate_contraction(&self, rate: &GranularRate, _t: f64) -> Option<f64> {
        Some(if D::ACTIVE {
            self.phase_contraction(rate.contacts.len())
        } else {
            0.0
        })
    }

    /// The phase functions of `s` from the rate's contacts (those of `s` after a leapfrog
    /// step; [`Granular::phase_functions_of_contacts`], bitwise the pair search's), kept as
    /// the thread's last evaluation: the observables and I of this output time then need no
    /// pair search.
    fn remember_point(&self, rate: &GranularRate, s: &Configuration, t: f64) {
        self.remember_phase_functions(s, t, self.phase_functions_of_contacts(s, t, &rate.contacts));
    }

    fn kick(&self, s: &mut Configuration, rate: &GranularRate, h: f64) {
        for (p, f) in s.p.iter_mut().zip(&rate.pdot) {
            *p += h * f;
        }
    }

    /// Solves p' = p + h [F(r, p') - gdot p'_y xhat]: the geometry is fixed, so only the
    /// dashpot sum is iterated (fixed point, to round-off); the shear term is solved exactly.
    fn implicit_kick(
        &self,
        s: &mut Configuration,
        t: f64,
        h: f64,
        rate: &mut GranularRate,
    ) -> Result<(), SimError> {
        self.contacts_and_elastic(
            s,
            t,
            &mut rate.contacts,
            &mut rate.elastic,
            Some(&mut rate.neighbors),
        );
        rate.start.clone_from(&s.p);
        let mut forces = std::mem::take(&mut rate.pdot);
        let q = self.implicit_contraction(&rate.contacts, h, &mut rate.coordination);
        rate.contraction_bound = q;
        if D::ACTIVE {
            // Start the iteration from p_start + h (F_el(r') + F_vis extrapolated from the
            // last three kicks, `ViscousHistory`): the dashpot force is smooth between
            // contact events, so the first sweep's change is already at round-off in most
            // steps (1.21 dashpot sums per kick at the paper's parameters, against 2.00 from
            // the last kick's F_vis and 3 from p_start; tests/step_kernel.rs (e); at the
            // paper-scale dt = 0.01 2.35, where the last F_vis alone would take 2.11). The
            // fixed point is the same; only the path to it changes.
            for (i, (f, e)) in forces.iter_mut().zip(&rate.elastic).enumerate() {
                *f = e + rate.viscous.guess(i);
            }
            self.triangular_update::<_, false, false>(&rate.start, &forces, h, true, &mut s.p);
        }
        let mut previous = f64::INFINITY;
        let mut converged = false;
        let mut worst = 0;
        rate.kicks += 1;
        for sweep in 0..IMPLICIT_MAX_SWEEPS {
            rate.sweeps += 1;
            self.total_forces(&rate.contacts, &rate.elastic, &s.p, &mut forces);
            let (change, particle, scale) =
                self.sweep_update::<_, false>(&rate.start, &forces, h, true, &mut s.p, sweep);
            worst = particle as usize;
            if !D::ACTIVE {
                converged = true;
                break;
            }
            if Self::implicit_converged(q, change, previous, scale, sweep, STATE_KICK_TOLERANCE) {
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
                s.p.iter().copied(),
                "implicit dashpot kick",
            ));
        }
        // The rate at the new point, minus the shear term. `forces` holds F(r', p) at the
        // last iterate before p'; it differs from F(r', p') by at most (q/h) |p' - p|, i.e.
        // a kick error q |p' - p| below round-off by the stopping rule, so no extra sum.
        self.keep_viscous(&mut forces, &mut rate.viscous, &rate.elastic, &s.p);
        rate.pdot = forces;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::PairSums;
    use nalgebra::Vector3;

    /// The register sums are the memory sums bit for bit, for pairs grouped by i and for
    /// pairs in any order (a run of i broken by other pairs, i appearing as a j in between).
    #[test]
    fn pair_sums_are_the_pair_by_pair_sums() {
        let pairs = [
            (0, 1),
            (0, 3),
            (1, 2),
            (0, 2),
            (2, 3),
            (1, 3),
            (3, 0),
            (1, 0),
        ];
        let force = |k: usize| Vector3::new(0.1 * k as f64 + 1e-17, -0.3 / (k + 1) as f64, 0.7);
        let start: Vec<Vector3<f64>> = (0..4).map(|i| Vector3::repeat(i as f64 / 3.0)).collect();
        let mut expected = start.clone();
        for (k, &(i, j)) in pairs.iter().enumerate() {
            expected[i] += force(k);
            expected[j] -= force(k);
        }
        let mut out = start;
        let mut sums = PairSums::new(&mut out);
        for (k, &(i, j)) in pairs.iter().enumerate() {
            sums.add(i, j, force(k));
        }
        drop(sums);
        assert_eq!(out, expected);
    }
}
