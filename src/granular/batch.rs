//! An ensemble stepped as a batch: L replicas of the same [`Granular`] system side by side
//! in the lanes of a [`Lanes`] type (simba's `AutoF64x2`/`x4`/`x8`), stepped by the same
//! leapfrog as [`crate::integrators::Leapfrog`] with [`crate::dynamics::Split`]: the explicit
//! half kick from the cached rate, the exact SLLOD drift, the Lees-Edwards wrap and the
//! implicit dashpot kick at t + dt.
//!
//! The state is structure-of-arrays per batch: particle i's position is one
//! `Vector3<T>`, i.e. its x of all L replicas, then its y, then its z; the strain is one `T`
//! (each replica its own). Every formula is the scalar path's own, instantiated at `T`
//! (contact.rs, `lees_edwards::minimum_image`, `Granular::sllod_drift`,
//! `Granular::triangular_update`, the stopping rule `Granular::implicit_converged`, the
//! bound q): only the control flow differs, and it is lane-wise.
//!
//! - Pairs: all N(N-1)/2 pairs in the all-pairs order (i, then j ascending), the contact
//!   test r^2 < d^2 a lane mask; a force is added to a lane only where it touches
//!   (`select`, not a multiplication by 0, so a lane's sums are bitwise the scalar
//!   contact-list sums). Pairs touching in no lane are dropped from the dashpot sweeps.
//! - Wrap: the in-cell test is a lane mask; a lane whose particle left the cell (rare, one
//!   particle per many steps) is shifted by the scalar [`LeesEdwards::shift`].
//! - Implicit kick: every lane iterates from the same guess; a lane stops by the scalar
//!   stopping rule, and from then on its momenta and forces are frozen (masked update)
//!   while its lane-mates iterate on, so it leaves the kick with exactly the bits the scalar
//!   kick leaves.
//!
//! A replica's bits therefore depend neither on its lane nor on its lane-mates
//! (tests/batch.rs (a)), and they are the bits of `Granular` + `Leapfrog` from the same
//! start with either all-pairs order search (all pairs or the Verlet list), tests/batch.rs (b).

use super::contact::{elastic_force, pair_geometry, touching, viscous_force, ContactGeometry};
use super::lanes::{extract3, replace3, select3, Lanes};
use super::lees_edwards::{minimum_image, LeesEdwards};
use super::options::{Dashpot, Shear, SpringLaw};
use super::{
    Configuration, Granular, PairSums, ViscousHistory, IMPLICIT_MAX_SWEEPS, STATE_KICK_TOLERANCE,
};
use crate::error::SimError;
use nalgebra::Vector3;
use simba::simd::SimdBool;

/// One pair (i < j) in every lane: minimum-image separation, geometry and contact mask.
#[derive(Clone, Copy)]
struct PairLanes<T: Lanes> {
    i: usize,
    j: usize,
    rij: Vector3<T>,
    geometry: ContactGeometry<T>,
    touching: T::SimdBool,
}

/// The momentum rate of a batch and the implicit kick's scratch space (the batch's
/// [`super::GranularRate`]).
#[derive(Clone)]
struct BatchRate<T: Lanes> {
    pdot: Vec<Vector3<T>>,
    elastic: Vec<Vector3<T>>,
    viscous: ViscousHistory<T>,
    start: Vec<Vector3<T>>,
    trial: Vec<Vector3<T>>,
    coordination: Vec<T>,
    /// The pairs touching in at least one lane, in the all-pairs order.
    contacts: Vec<PairLanes<T>>,
    /// Touching pairs n_c per lane.
    contact_count: T,
}

/// L replicas of an N-particle granular system, laid out structure-of-arrays.
#[derive(Clone)]
pub struct Batch<T: Lanes> {
    replicas: usize,
    r: Vec<Vector3<T>>,
    p: Vec<Vector3<T>>,
    strain: T,
    rate: Option<BatchRate<T>>,
}

impl<T: Lanes> std::fmt::Debug for Batch<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Batch")
            .field("lanes", &T::LANES)
            .field("replicas", &self.replicas)
            .field("particles", &self.r.len())
            .field("rate_cached", &self.rate.is_some())
            .finish()
    }
}

impl<T: Lanes> Batch<T> {
    /// The lanes of the batch, L.
    pub const LANES: usize = T::LANES;

    /// A batch of the given replicas (1 to L, all with the same N) in lanes 0, 1, ...; the
    /// lanes beyond them are filled with copies of the last replica (stepped, never read).
    ///
    /// # Panics
    /// If there are no replicas, more than L, or their particle numbers differ.
    pub fn load(replicas: &[Configuration]) -> Self {
        assert!(
            !replicas.is_empty() && replicas.len() <= T::LANES,
            "a batch holds 1 to {} replicas, not {}",
            T::LANES,
            replicas.len()
        );
        let n = replicas[0].r.len();
        assert!(
            replicas.iter().all(|c| c.r.len() == n && c.p.len() == n),
            "the replicas of a batch have the same number of particles"
        );
        let lane = |k: usize| &replicas[k.min(replicas.len() - 1)];
        let gather = |field: fn(&Configuration) -> &[Vector3<f64>], i: usize| {
            let mut v = Vector3::repeat(T::zero());
            for k in 0..T::LANES {
                replace3(&mut v, k, field(lane(k))[i]);
            }
            v
        };
        let mut strain = T::zero();
        for k in 0..T::LANES {
            strain.replace(k, lane(k).strain);
        }
        Batch {
            replicas: replicas.len(),
            r: (0..n).map(|i| gather(|c| &c.r, i)).collect(),
            p: (0..n).map(|i| gather(|c| &c.p, i)).collect(),
            strain,
            rate: None,
        }
    }

    /// The number of replicas loaded (lanes beyond it are padding).
    pub fn replicas(&self) -> usize {
        self.replicas
    }

    /// Replica `k`'s current state.
    ///
    /// # Panics
    /// If `k` is not a loaded replica.
    pub fn replica(&self, k: usize) -> Configuration {
        assert!(k < self.replicas, "replica {k} of {}", self.replicas);
        Configuration {
            r: self.r.iter().map(|x| extract3(x, k)).collect(),
            p: self.p.iter().map(|x| extract3(x, k)).collect(),
            strain: self.strain.extract(k),
        }
    }

    /// Lambda = -(2 zeta / m) n_c of replica `k` at the state the last step left
    /// ([`Granular::phase_contraction`], Eq. (36)), from that step's contacts; `None`
    /// before the first step.
    pub fn contraction<D: Dashpot, S: Shear, K: SpringLaw>(
        &self,
        sys: &Granular<D, S, K>,
        k: usize,
    ) -> Option<f64> {
        assert!(k < self.replicas, "replica {k} of {}", self.replicas);
        let rate = self.rate.as_ref()?;
        Some(if D::ACTIVE {
            sys.phase_contraction(rate.contact_count.extract(k) as usize)
        } else {
            0.0
        })
    }

    /// Forget the cached rate (after the state or the dynamics changed from outside).
    pub fn reset(&mut self) {
        self.rate = None;
    }

    /// One leapfrog step of every lane from `t` to `t + dt`: bitwise
    /// [`crate::integrators::Integrator::step`] of [`crate::integrators::Leapfrog`] for each
    /// replica.
    ///
    /// # Errors
    /// [`SimError::BlowUp`] if a replica's implicit kick does not converge (naming it).
    #[inline(always)]
    pub fn step<D: Dashpot, S: Shear, K: SpringLaw>(
        &mut self,
        sys: &Granular<D, S, K>,
        t: f64,
        dt: f64,
    ) -> Result<(), SimError> {
        let h = 0.5 * dt;
        let mut rate = match self.rate.take() {
            Some(rate) => rate,
            None => self.momentum_rate(sys, t),
        };
        // Explicit half kick p += h pdot.
        for (p, f) in self.p.iter_mut().zip(&rate.pdot) {
            *p += f * T::splat(h);
        }
        sys.sllod_drift(&mut self.r, &self.p, dt);
        self.strain += T::splat(sys.shear.gdot() * dt);
        self.wrap(sys);
        let kicked = self.implicit_kick(sys, t + dt, h, &mut rate);
        self.rate = Some(rate);
        kicked
    }

    /// A fresh rate buffer with the momentum rate at the current state and time `t`
    /// ([`crate::dynamics::Split::momentum_rate`]).
    #[inline(always)]
    fn momentum_rate<D: Dashpot, S: Shear, K: SpringLaw>(
        &self,
        sys: &Granular<D, S, K>,
        t: f64,
    ) -> BatchRate<T> {
        let zero = vec![Vector3::repeat(T::zero()); self.r.len()];
        let mut rate = BatchRate {
            pdot: zero.clone(),
            elastic: zero.clone(),
            viscous: ViscousHistory::new(self.r.len()),
            start: zero.clone(),
            trial: zero,
            coordination: vec![T::zero(); self.r.len()],
            contacts: Vec::new(),
            contact_count: T::zero(),
        };
        self.contacts_and_elastic(sys, t, &mut rate);
        total_forces(sys, &rate.contacts, &rate.elastic, &self.p, &mut rate.pdot);
        sys.keep_viscous(&mut rate.pdot, &mut rate.viscous, &rate.elastic, &self.p);
        rate
    }

    /// The Lees-Edwards cell of lane `k`.
    fn cell<D: Dashpot, S: Shear, K: SpringLaw>(
        &self,
        sys: &Granular<D, S, K>,
        k: usize,
    ) -> LeesEdwards {
        sys.cell(self.strain.extract(k))
    }

    /// Every particle back into the primary cell of its lane ([`LeesEdwards::shift`]).
    #[inline(always)]
    fn wrap<D: Dashpot, S: Shear, K: SpringLaw>(&mut self, sys: &Granular<D, S, K>) {
        let (zero, l) = (T::zero(), T::splat(sys.length));
        let inside = |x: T| x.simd_ge(zero) & x.simd_lt(l);
        for i in 0..self.r.len() {
            let r = self.r[i];
            let home = inside(r.x) & inside(r.y) & inside(r.z);
            if home.bitmask() == (1 << T::LANES) - 1 {
                continue;
            }
            for k in 0..T::LANES {
                if home.bitmask() & (1 << k) == 0 {
                    let mut x = extract3(&r, k);
                    self.cell(sys, k).shift(&mut x);
                    replace3(&mut self.r[i], k, x);
                }
            }
        }
    }

    /// The pairs touching in any lane into `rate.contacts`, their elastic forces at time
    /// `t` into `rate.elastic` (each summed in the all-pairs order, lane-masked), the
    /// coordination per particle and the contact count per lane.
    #[inline(always)]
    fn contacts_and_elastic<D: Dashpot, S: Shear, K: SpringLaw>(
        &self,
        sys: &Granular<D, S, K>,
        t: f64,
        rate: &mut BatchRate<T>,
    ) {
        let (d, k) = (sys.diameter(), sys.stiffness(t));
        let mut offset = T::zero();
        for lane in 0..T::LANES {
            offset.replace(lane, self.cell(sys, lane).offset());
        }
        let inverse_length = 1.0 / sys.length;
        let (zero, one) = (T::zero(), T::one());
        rate.contacts.clear();
        rate.elastic.fill(Vector3::repeat(zero));
        rate.coordination.fill(zero);
        let mut count = zero;
        let n = self.r.len();
        for i in 0..n {
            for j in i + 1..n {
                let rij = minimum_image(self.r[i] - self.r[j], sys.length, inverse_length, offset);
                let r2 = rij.norm_squared();
                let touching = touching(r2, d);
                // bitmask, not any(): an or of the lanes without a branch per lane.
                if touching.bitmask() == 0 {
                    continue;
                }
                let geometry = pair_geometry(&rij, r2, d);
                let f = elastic_force(&geometry, k);
                let e = &mut rate.elastic;
                e[i] = select3(touching, e[i] + f, e[i]);
                e[j] = select3(touching, e[j] - f, e[j]);
                let z = T::blend(touching, one, zero);
                rate.coordination[i] += z;
                rate.coordination[j] += z;
                count += z;
                rate.contacts.push(PairLanes {
                    i,
                    j,
                    rij,
                    geometry,
                    touching,
                });
            }
        }
        rate.contact_count = count;
    }

    /// The implicit half kick p' = p + h [F(r, p') - gdot p'_y xhat] at time `t`
    /// ([`crate::dynamics::Split::implicit_kick`] of [`Granular`]), lane by lane to the
    /// scalar stopping rule; a lane that stopped is frozen. A NaN change in any lane stops
    /// the kick at that sweep, as in the scalar kick, and the error names that lane.
    #[inline(always)]
    fn implicit_kick<D: Dashpot, S: Shear, K: SpringLaw>(
        &mut self,
        sys: &Granular<D, S, K>,
        t: f64,
        h: f64,
        rate: &mut BatchRate<T>,
    ) -> Result<(), SimError> {
        self.contacts_and_elastic(sys, t, rate);
        rate.start.copy_from_slice(&self.p);
        let z_max = rate
            .coordination
            .iter()
            .fold(T::zero(), |a, &z| T::blend(z.simd_gt(a), z, a));
        let q = sys.implicit_contraction_bound(z_max, h);
        let all = T::zero().simd_eq(T::zero());
        let mut forces = std::mem::take(&mut rate.pdot);
        if D::ACTIVE {
            // The scalar kick's starting guess p_start + h (F_el(r') + F_vis extrapolated).
            for (i, (f, e)) in forces.iter_mut().zip(&rate.elastic).enumerate() {
                *f = e + rate.viscous.guess(i);
            }
            sys.triangular_update::<_, false, false>(&rate.start, &forces, h, all, &mut self.p);
        }
        let mut previous = T::splat(f64::INFINITY);
        let mut active = all;
        let mut non_finite = !all;
        let mut worst = T::zero();
        for sweep in 0..IMPLICIT_MAX_SWEEPS {
            total_forces(sys, &rate.contacts, &rate.elastic, &self.p, &mut rate.trial);
            for (f, x) in forces.iter_mut().zip(&rate.trial) {
                *f = select3(active, *x, *f);
            }
            let (change, particle, scale) =
                sys.sweep_update::<_, false>(&rate.start, &forces, h, active, &mut self.p, sweep);
            worst = T::blend(active, particle, worst);
            if !D::ACTIVE {
                active = !all;
                break;
            }
            let converged = Granular::<D, S, K>::implicit_converged(
                q,
                change,
                previous,
                scale,
                sweep,
                STATE_KICK_TOLERANCE,
            );
            active = active & !converged;
            // A lane whose change is NaN met a non-finite input: stop before it spreads along
            // further contacts, as the scalar kick does (its error names the lane).
            non_finite = active & change.simd_ne(change);
            if !active.any() || non_finite.any() {
                break;
            }
            previous = change;
        }
        let failed = if non_finite.any() { non_finite } else { active };
        if let Some(lane) = (0..self.replicas).find(|&k| failed.bitmask() & (1 << k) != 0) {
            return Err(sys.implicit_kick_diverged(
                t,
                h,
                worst.extract(lane) as usize,
                self.p.iter().map(|p| extract3(p, lane)),
                &format!("implicit dashpot kick of batch replica {lane}"),
            ));
        }
        sys.keep_viscous(&mut forces, &mut rate.viscous, &rate.elastic, &self.p);
        rate.pdot = forces;
        Ok(())
    }
}

/// F_i = F_i^el + sum_j F_ij^vis at momenta `p` over the pairs `contacts`, lane-masked, in
/// their order ([`Granular`]'s `total_forces` with lanes).
#[inline(always)]
fn total_forces<T: Lanes, D: Dashpot, S: Shear, K: SpringLaw>(
    sys: &Granular<D, S, K>,
    contacts: &[PairLanes<T>],
    elastic: &[Vector3<T>],
    p: &[Vector3<T>],
    out: &mut [Vector3<T>],
) {
    out.copy_from_slice(elastic);
    if D::ACTIVE {
        let zeta = sys.dashpot.zeta();
        let mut sums = PairSums::new(out);
        for c in contacts {
            let g = sys.pair_relative_velocity(&p[c.i], &p[c.j], &c.rij);
            sums.add_where(c.touching, c.i, c.j, viscous_force(&c.geometry, &g, zeta));
        }
    }
}

/// The instruction set a batch's steps run with ([`Batch::run`]). The project's builds target
/// the CPU they are built on (.cargo/config.toml); a portable build targets baseline x86-64
/// (SSE2: two f64 lanes per instruction). The wider sets are chosen at run time where the
/// CPU has them. The operations are the same IEEE additions, multiplications,
/// divisions and square roots in every set (Rust never fuses a multiply-add on its own, and
/// the kernel asks for none), so the bits do not depend on it (tests/batch.rs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InstructionSet {
    /// What the build targets (the build host's CPU with the project's .cargo/config.toml;
    /// SSE2 for a portable x86-64 build).
    Baseline,
    /// AVX2: four f64 lanes per instruction.
    Avx2,
    /// AVX-512F: eight f64 lanes per instruction.
    Avx512,
}

impl InstructionSet {
    /// The widest set this CPU has.
    pub fn detected() -> Self {
        [Self::Avx512, Self::Avx2]
            .into_iter()
            .find(|s| s.available())
            .unwrap_or(Self::Baseline)
    }

    /// Whether this CPU can run the set.
    pub fn available(self) -> bool {
        match self {
            Self::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => std::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => std::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }
}

/// `$name`: `steps` steps of `batch` from `t0`, compiled with the target features
/// `$features` (the whole step, `#[inline(always)]`, is inlined into it).
macro_rules! run_steps_with {
    ($name:ident $(, $features:literal)?) => {
        $(#[cfg(target_arch = "x86_64")] #[target_feature(enable = $features)])?
        fn $name<T: Lanes, D: Dashpot, S: Shear, K: SpringLaw>(
            batch: &mut Batch<T>,
            sys: &Granular<D, S, K>,
            t0: f64,
            dt: f64,
            steps: u64,
        ) -> Result<(), SimError> {
            for k in 0..steps {
                batch.step(sys, t0 + k as f64 * dt, dt)?;
            }
            Ok(())
        }
    };
}

run_steps_with!(run_steps);
run_steps_with!(run_steps_avx2, "avx2");
run_steps_with!(run_steps_avx512, "avx512f");

impl<T: Lanes> Batch<T> {
    /// `steps` steps of dt from time `t0` with the instruction set `isa` (falls back to the
    /// baseline where the CPU lacks it); the same bits with every set.
    ///
    /// # Errors
    /// As [`Batch::step`].
    pub fn run<D: Dashpot, S: Shear, K: SpringLaw>(
        &mut self,
        sys: &Granular<D, S, K>,
        t0: f64,
        dt: f64,
        steps: u64,
        isa: InstructionSet,
    ) -> Result<(), SimError> {
        match isa {
            // SAFETY: the CPU has the feature (`available` checked it at run time).
            #[cfg(target_arch = "x86_64")]
            InstructionSet::Avx2 if isa.available() => unsafe {
                run_steps_avx2(self, sys, t0, dt, steps)
            },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            InstructionSet::Avx512 if isa.available() => unsafe {
                run_steps_avx512(self, sys, t0, dt, steps)
            },
            _ => run_steps(self, sys, t0, dt, steps),
        }
    }
}
