//! Metropolis Monte Carlo of the granular positions at fixed strain and stiffness k(0):
//! single-particle trial moves accepted with min(1, exp(-beta dU)), with the pair
//! energies u_ij = k (d - r_ij)^2 / 2 (r_ij < d) of the current configuration cached.
//!
//! A trial move of particle i changes only the N - 1 terms u_ij of row i, so
//! dU = sum_j u_ij(trial) - sum_j u_ij (cached): one pass over the partners instead of two,
//! and the row is written back on acceptance. The cached u_ij is bitwise the value a fresh
//! evaluation would give (the minimum-image separation is exactly antisymmetric,
//! [`LeesEdwards::displacement`]), and the sums run in partner order with exact zeros for
//! the non-touching pairs, so the chain is bitwise the chain of the uncached sweep that
//! evaluated both energies against all partners (tests/ensemble_canonical.rs).
//!
//! A cell that holds [`CellGrid::fits`] cells of edge d per side (N >~ 100 at the paper's
//! volume fraction) keeps no N x N cache: both energies of a move are summed over the
//! candidates of a [`CellGrid`], O(1) per move, so a sweep is O(N). The sums then run over
//! fewer exact zeros in another order, so dU agrees with the all-partner sum to round-off,
//! and the chain is the same chain unless a draw falls within round-off of an acceptance
//! threshold (tests/metropolis_cells.rs).

use crate::granular::lees_edwards::LeesEdwards;
use crate::granular::neighbors::CellGrid;
use crate::granular::options::{Dashpot, Shear, SpringLaw};
use crate::granular::{Configuration, Granular};
use nalgebra::Vector3;
use rand::Rng;

/// Acceptance rate the Metropolis step size is tuned to during the anneal.
pub const METROPOLIS_TARGET_ACCEPTANCE: f64 = 0.4;

/// Pair energy k (d - r)^2 / 2 at minimum-image separation `rij` if r < d, else exactly 0;
/// written as a select so the partner loop has no branch.
#[inline(always)]
fn pair_energy_or_zero(rij: &Vector3<f64>, d: f64, k: f64) -> f64 {
    let r2 = rij.norm_squared();
    let overlap = d - r2.sqrt();
    let e = 0.5 * k * overlap * overlap;
    if r2 < d * d {
        e
    } else {
        0.0
    }
}

/// A configuration under Metropolis moves with its pair energies u_ij cached (row-major
/// N x N, zero diagonal), or for a large cell with a [`CellGrid`] of partner candidates.
/// Build it from a configuration, sweep, and take the configuration back with
/// [`MetropolisChain::into_config`] or read it with [`MetropolisChain::config`].
#[derive(Debug, Clone)]
pub struct MetropolisChain {
    config: Configuration,
    le: LeesEdwards,
    diameter: f64,
    stiffness: f64,
    partners: Partners,
}

/// How a move finds the energies of the moved particle.
#[derive(Debug, Clone)]
enum Partners {
    /// Every partner, with the current pair energies cached.
    Cached {
        pair: Vec<f64>,
        trial_row: Vec<f64>,
        /// The positions structure-of-arrays (x, y, z), so the partner loop vectorises.
        columns: [Vec<f64>; 3],
    },
    /// The candidates of a cell grid (no cache).
    Cells(CellGrid),
}

impl MetropolisChain {
    /// The chain of `sys` (diameter, k(0), cell at `config.strain`) from `config`: with a
    /// [`CellGrid`] where it fits, else with the cached pair energies.
    pub fn new<D: Dashpot, S: Shear, K: SpringLaw>(
        sys: &Granular<D, S, K>,
        config: Configuration,
    ) -> Self {
        Self::build(sys, config, true)
    }

    fn build<D: Dashpot, S: Shear, K: SpringLaw>(
        sys: &Granular<D, S, K>,
        config: Configuration,
        grid: bool,
    ) -> Self {
        let n = config.r.len();
        let le = sys.cell(config.strain);
        let (d, k) = (sys.diameter(), sys.stiffness(0.0));
        let partners = if grid && CellGrid::fits(&le, d) {
            let mut wrapped = config.r.clone();
            wrapped.iter_mut().for_each(|r| le.shift(r));
            Partners::Cells(CellGrid::new(&le, &wrapped, d))
        } else {
            let mut pair = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    if i != j {
                        pair[i * n + j] =
                            pair_energy_or_zero(&le.displacement(&config.r[i], &config.r[j]), d, k);
                    }
                }
            }
            Partners::Cached {
                pair,
                trial_row: vec![0.0; n],
                columns: [0, 1, 2].map(|a| config.r.iter().map(|r| r[a]).collect()),
            }
        };
        MetropolisChain {
            config,
            le,
            diameter: d,
            stiffness: k,
            partners,
        }
    }

    /// The chain of [`MetropolisChain::new`] with the cached all-partner energies whatever
    /// the cell size: the O(N^2)-per-sweep reference of the grid's O(N) sweep.
    pub fn with_all_partners<D: Dashpot, S: Shear, K: SpringLaw>(
        sys: &Granular<D, S, K>,
        config: Configuration,
    ) -> Self {
        Self::build(sys, config, false)
    }

    /// The current configuration.
    pub fn config(&self) -> &Configuration {
        &self.config
    }

    /// The current configuration, by value.
    pub fn into_config(self) -> Configuration {
        self.config
    }

    /// Replace the momenta (positions, hence the cache, unchanged).
    pub fn set_momenta(&mut self, p: Vec<Vector3<f64>>) {
        self.config.p = p;
    }

    /// U = sum_{i<j} u_ij (from the cache, or summed over the grid's candidates).
    pub fn potential(&self) -> f64 {
        let n = self.config.r.len();
        match &self.partners {
            Partners::Cached { pair, .. } => (0..n)
                .map(|i| pair[i * n + i + 1..(i + 1) * n].iter().sum::<f64>())
                .sum(),
            Partners::Cells(_) => (0..n)
                .map(|i| self.energy_with_candidates(i, &self.config.r[i], |j| j > i))
                .sum(),
        }
    }

    /// sum_j u_ij over the grid candidates j of position `at` that pass `keep` (j != i).
    #[inline]
    fn energy_with_candidates(
        &self,
        i: usize,
        at: &Vector3<f64>,
        keep: impl Fn(usize) -> bool,
    ) -> f64 {
        let Partners::Cells(grid) = &self.partners else {
            unreachable!("only the grid has candidates")
        };
        let (d, k, le) = (self.diameter, self.stiffness, &self.le);
        let mut e = 0.0;
        grid.for_each_candidate(le, at, |j| {
            if j != i && keep(j) {
                e += pair_energy_or_zero(&le.displacement(at, &self.config.r[j]), d, k);
            }
        });
        e
    }

    /// dU of moving particle i to `trial`. With the cache, u_ij(trial) for all j (0 at
    /// j = i) is left in the scratch row, both sums in partner order, interleaved so their
    /// latency chains overlap.
    #[inline]
    fn energy_change(&mut self, i: usize, trial: &Vector3<f64>) -> f64 {
        let n = self.config.r.len();
        let (d, k, le) = (self.diameter, self.stiffness, &self.le);
        match &mut self.partners {
            Partners::Cached {
                pair,
                trial_row,
                columns: [x, y, z],
            } => {
                let partners = x.iter().zip(y.iter()).zip(z.iter());
                for (j, (e, ((&xj, &yj), &zj))) in trial_row.iter_mut().zip(partners).enumerate() {
                    let u = pair_energy_or_zero(
                        &le.displacement(trial, &Vector3::new(xj, yj, zj)),
                        d,
                        k,
                    );
                    *e = if j == i { 0.0 } else { u };
                }
                let (e_old, e_new) = pair[i * n..(i + 1) * n]
                    .iter()
                    .zip(trial_row.iter())
                    .fold((0.0, 0.0), |(a, b), (u, v)| (a + u, b + v));
                e_new - e_old
            }
            Partners::Cells(_) => {
                let old = self.config.r[i];
                self.energy_with_candidates(i, trial, |_| true)
                    - self.energy_with_candidates(i, &old, |_| true)
            }
        }
    }

    /// Accept the move of particle i to `trial`: its position, and the cached row and
    /// column or its grid cell.
    fn accept(&mut self, i: usize, trial: Vector3<f64>) {
        let n = self.config.r.len();
        self.config.r[i] = trial;
        match &mut self.partners {
            Partners::Cached {
                pair,
                trial_row,
                columns,
            } => {
                for (column, &t) in columns.iter_mut().zip(trial.iter()) {
                    column[i] = t;
                }
                pair[i * n..(i + 1) * n].copy_from_slice(trial_row);
                for (j, &u) in trial_row.iter().enumerate() {
                    pair[j * n + i] = u;
                }
            }
            Partners::Cells(grid) => grid.moved(i, &trial),
        }
    }

    /// One sweep: N trial moves of a uniformly chosen particle, uniform in the cube of
    /// half-edge `step`, accepted with min(1, exp(-beta dU)). Random draws per move, in
    /// order: the particle, the three displacement components, and (only if dU > 0) the
    /// acceptance uniform. Returns the number of accepted moves.
    pub fn sweep<R: Rng + ?Sized>(&mut self, beta: f64, step: f64, rng: &mut R) -> u64 {
        let n = self.config.r.len();
        let mut accepted = 0;
        for _ in 0..n {
            let i = rng.random_range(0..n);
            let mut trial = self.config.r[i]
                + Vector3::new(
                    step * (2.0 * rng.random::<f64>() - 1.0),
                    step * (2.0 * rng.random::<f64>() - 1.0),
                    step * (2.0 * rng.random::<f64>() - 1.0),
                );
            self.le.shift(&mut trial);
            let du = self.energy_change(i, &trial);
            if du <= 0.0 || rng.random::<f64>() < (-beta * du).exp() {
                self.accept(i, trial);
                accepted += 1;
            }
        }
        accepted
    }

    /// `sweeps` sweeps: a geometric anneal from `anneal_from_beta` to `beta` during the
    /// first half, the step size (starting at d/10) multiplied by 1.05 after a sweep
    /// accepting more than [`METROPOLIS_TARGET_ACCEPTANCE`] and by 0.95 otherwise (clamped
    /// to [1e-4 d, L/2]); then the second half at `beta` with the step frozen, where detailed
    /// balance holds.
    pub fn anneal<R: Rng + ?Sized>(
        &mut self,
        beta: f64,
        sweeps: u64,
        anneal_from_beta: f64,
        rng: &mut R,
    ) -> MetropolisStats {
        let n = self.config.r.len();
        let length = self.le.length;
        let mut step = 0.1 * self.diameter;
        let anneal = sweeps / 2;
        let (mut accepted, mut tried) = (0u64, 0u64);
        for sweep in 0..sweeps {
            let annealing = sweep < anneal;
            let b = if annealing {
                let f = sweep as f64 / anneal.max(1) as f64;
                anneal_from_beta * (beta / anneal_from_beta).powf(f)
            } else {
                beta
            };
            let acc_sweep = self.sweep(b, step, rng);
            if annealing {
                let rate = acc_sweep as f64 / n as f64;
                step *= if rate > METROPOLIS_TARGET_ACCEPTANCE {
                    1.05
                } else {
                    0.95
                };
                step = step.clamp(1e-4 * self.diameter, 0.5 * length);
            } else {
                accepted += acc_sweep;
                tried += n as u64;
            }
        }
        MetropolisStats {
            acceptance: accepted as f64 / tried.max(1) as f64,
            step_size: step,
        }
    }
}

/// Statistics of a Metropolis run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetropolisStats {
    /// Accepted fraction during the fixed-step (production) half.
    pub acceptance: f64,
    /// Final trial step size.
    pub step_size: f64,
}

/// One Metropolis sweep ([`MetropolisChain::sweep`]) of the positions of `c` at inverse
/// temperature `beta`, fixed strain and the stiffness k(0) of the model's spring law (for
/// sampling at another stiffness k pass [`Granular::frozen`] or a model with
/// `material.stiffness = k`); returns the number of accepted moves. Builds the pair-energy
/// cache each call: a loop of sweeps is cheaper on one [`MetropolisChain`].
pub fn metropolis_sweep<D: Dashpot, S: Shear, K: SpringLaw, R: Rng + ?Sized>(
    sys: &Granular<D, S, K>,
    c: &mut Configuration,
    beta: f64,
    step: f64,
    rng: &mut R,
) -> u64 {
    let mut chain = MetropolisChain::new(sys, std::mem::take(c));
    let accepted = chain.sweep(beta, step, rng);
    *c = chain.into_config();
    accepted
}

/// Metropolis Monte Carlo of the positions at inverse temperature `beta`, fixed strain and
/// stiffness k(0), from the configuration `c` (its positions are replaced in place): the
/// anneal of [`MetropolisChain::anneal`].
pub fn metropolis<D: Dashpot, S: Shear, K: SpringLaw, R: Rng + ?Sized>(
    sys: &Granular<D, S, K>,
    c: &mut Configuration,
    beta: f64,
    sweeps: u64,
    anneal_from_beta: f64,
    rng: &mut R,
) -> MetropolisStats {
    let mut chain = MetropolisChain::new(sys, std::mem::take(c));
    let stats = chain.anneal(beta, sweeps, anneal_from_beta, rng);
    *c = chain.into_config();
    stats
}

/// Canonical average of a configurational observable at fixed stiffness, for
/// thermodynamic integration over a protocol parameter (e.g. d ln Z/dk = -beta <U_el>_k / k):
/// continue the Metropolis chain from `c` (already equilibrated at `beta`, e.g. by
/// [`metropolis`]) for `sweeps` sweeps at the frozen trial step `step` (detailed balance
/// holds), evaluating `f` after each sweep. Sampled at stiffness k(0) of the model, so pass
/// [`Granular::frozen`] for another k. Returns the mean of `f` over the sweeps (a correlated
/// series: its error needs the integrated autocorrelation time or independent chains) and
/// leaves `c` at the last state.
pub fn metropolis_average<D: Dashpot, S: Shear, K: SpringLaw, R: Rng + ?Sized>(
    sys: &Granular<D, S, K>,
    c: &mut Configuration,
    beta: f64,
    step: f64,
    sweeps: u64,
    rng: &mut R,
    f: impl Fn(&Configuration) -> f64,
) -> f64 {
    let mut chain = MetropolisChain::new(sys, std::mem::take(c));
    let mut sum = 0.0;
    for _ in 0..sweeps {
        chain.sweep(beta, step, rng);
        sum += f(chain.config());
    }
    *c = chain.into_config();
    sum / sweeps.max(1) as f64
}
