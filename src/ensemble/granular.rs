//! Starts for the granular system.

pub use super::metropolis::{
    metropolis, metropolis_average, metropolis_sweep, MetropolisChain, MetropolisStats,
    METROPOLIS_TARGET_ACCEPTANCE,
};
pub use super::shared_chain::SharedChain;
use super::shared_chain::{shared_chain_positions, ChainSpec};
use crate::dynamics::Model;
use crate::engine::path::run_steps;
use crate::granular::options::{Dashpot, LinearDashpot, Shear, SpringLaw};
use crate::granular::{Configuration, Granular};
use crate::integrators::{Integrator, Leapfrog};
use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Metropolis Monte Carlo parameters of a canonical start: a geometric anneal from
/// `anneal_from_beta` to beta during the first half of `sweeps` (step size tuned to
/// ~40% acceptance), then the second half at beta with the step size frozen, where
/// detailed balance holds. Momenta are fresh Maxwell-Boltzmann draws. Without `chain`
/// every sample runs its own anneal; with it consecutive samples are thinned states of a
/// shared chain ([`super::shared_chain`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetropolisParams {
    /// Monte Carlo sweeps (N trial moves each).
    pub sweeps: u64,
    /// Inverse temperature the anneal starts from.
    pub anneal_from_beta: f64,
    /// Share one anneal among consecutive samples (absent: one chain per sample).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chain: Option<SharedChain>,
}

impl MetropolisParams {
    /// Checks the values a scene can get wrong, naming the field under `field` (e.g.
    /// `start.preparation.metropolis`).
    ///
    /// # Errors
    /// `anneal_from_beta` not finite and positive, or a shared chain with a zero count.
    pub fn validate(&self, field: &str) -> Result<(), crate::error::SceneError> {
        crate::scene::positive(&format!("{field}.anneal_from_beta"), self.anneal_from_beta)?;
        match &self.chain {
            Some(chain) => chain.validate(&format!("{field}.chain")),
            None => Ok(()),
        }
    }
}

/// The paper's preparation (Sec. IV A): random positions relaxed by damped dynamics whose
/// kinetic energy is rescaled to 3N/(2 beta) every step. Not canonical: with
/// `redraw_momenta = false` the kinetic energy is fixed exactly, which breaks every
/// identity with I = beta H (docs/physics.md Sec. 4). Kept as a negative control.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RescalingParams {
    /// Relaxation steps of size `dt`.
    pub steps: u64,
    /// Step size of the relaxation.
    pub dt: f64,
    /// Dashpot used during relaxation.
    pub zeta: f64,
    /// Redraw Maxwell-Boltzmann momenta at the end.
    pub redraw_momenta: bool,
}

/// How the positions of a granular start are prepared.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preparation {
    /// Canonical, by Metropolis Monte Carlo.
    Metropolis(MetropolisParams),
    /// The paper's velocity rescaling (non-canonical).
    VelocityRescaling(RescalingParams),
}

/// Maxwell-Boltzmann momenta: each component N(0, m/beta).
pub fn maxwell_boltzmann<R: Rng + ?Sized>(
    rng: &mut R,
    n: usize,
    mass: f64,
    beta: f64,
) -> Vec<Vector3<f64>> {
    let normal = Normal::new(0.0, (mass / beta).sqrt()).expect("validated: m/beta > 0");
    (0..n)
        .map(|_| Vector3::new(normal.sample(rng), normal.sample(rng), normal.sample(rng)))
        .collect()
}

/// Uniform positions in [0, L)^3.
pub fn uniform_positions<R: Rng + ?Sized>(rng: &mut R, n: usize, length: f64) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|_| {
            Vector3::new(
                rng.random::<f64>() * length,
                rng.random::<f64>() * length,
                rng.random::<f64>() * length,
            )
        })
        .collect()
}

/// The paper's relaxation step: a leapfrog step of the damped dynamics, then every momentum
/// rescaled so that the kinetic energy is `kinetic` (3N/2beta), and the leapfrog's force
/// cache dropped since the momenta changed outside it.
struct RescalingStep {
    leapfrog: Leapfrog<crate::granular::GranularRate>,
    kinetic: f64,
}

impl<D: Dashpot, S: Shear, K: SpringLaw> Integrator<Granular<D, S, K>> for RescalingStep {
    fn step(
        &mut self,
        model: &Granular<D, S, K>,
        c: &mut Configuration,
        t: f64,
        dt: f64,
    ) -> Result<(), crate::error::SimError> {
        self.leapfrog.step(model, c, t, dt)?;
        let m = model.mass();
        let kinetic: f64 = c.p.iter().map(|p| 0.5 * p.norm_squared() / m).sum();
        if kinetic > 0.0 {
            let f = (self.kinetic / kinetic).sqrt();
            c.p.iter_mut().for_each(|p| *p *= f);
        }
        Integrator::<Granular<D, S, K>>::reset(&mut self.leapfrog);
        Ok(())
    }
}

/// A prepared start and what its preparation did.
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    /// The start.
    pub config: Configuration,
    /// The Metropolis statistics (acceptance, final step size) of a Metropolis start; `None`
    /// for velocity rescaling.
    pub metropolis: Option<MetropolisStats>,
}

/// A start prepared by `prep` at inverse temperature `beta`, strain `strain` and the
/// stiffness k(0) of the model's spring law: for a protocol model, the canonical start
/// e^{-beta H(Gamma, k(0))} of the Jarzynski equality. Draws, in this order: uniform
/// positions, Maxwell-Boltzmann momenta, then the preparation's own draws. With one stream
/// and no place in a run, a Metropolis start with a shared `chain` is the first start of its
/// own chain (the anneal's end); [`prepare_sample`] shares the chain among samples. The
/// start preparation of the crate: [`prepare_sample`], the identity tests and the strain
/// free energy call it.
pub fn prepare<D: Dashpot, S: Shear, K: SpringLaw, R: Rng + ?Sized>(
    sys: &Granular<D, S, K>,
    prep: &Preparation,
    beta: f64,
    strain: f64,
    rng: &mut R,
) -> Prepared {
    let m = sys.mass();
    let mut c = Configuration {
        r: uniform_positions(rng, sys.n, sys.length),
        p: maxwell_boltzmann(rng, sys.n, m, beta),
        strain,
    };
    let metropolis_stats = match *prep {
        Preparation::Metropolis(MetropolisParams {
            sweeps,
            anneal_from_beta,
            ..
        }) => Some(metropolis(sys, &mut c, beta, sweeps, anneal_from_beta, rng)),
        Preparation::VelocityRescaling(RescalingParams {
            steps,
            dt,
            zeta,
            redraw_momenta,
        }) => {
            // Constant spring at k(0): the relaxation runs from t = 0 for `steps` steps and
            // must not run a protocol.
            let relax = Granular::new(sys.n, sys.length, sys.material.material())
                .with_search(sys.search)
                .with_dashpot(LinearDashpot { zeta });
            let mut step = RescalingStep {
                leapfrog: Leapfrog::new(),
                kinetic: 1.5 * sys.n as f64 / beta,
            };
            // A relaxation with a dashpot this large cannot blow up for the step sizes the
            // scene validation admits; an error here would be a bug, so stop loudly.
            run_steps(&relax, &mut step, &mut c, 0.0, dt, steps, |_, _, _| {})
                .expect("velocity-rescaling relaxation is stable");
            relax.wrap(&mut c);
            if redraw_momenta {
                c.p = maxwell_boltzmann(rng, sys.n, m, beta);
            }
            None
        }
    };
    Prepared {
        config: c,
        metropolis: metropolis_stats,
    }
}

/// Start `index` of the run with `seed`: the start of [`prepare`] on the sample's stream
/// `sample_rng(seed, index)`, except that a Metropolis start with a shared `chain` takes
/// its positions from the shared chain ([`super::shared_chain`]: chain `index / starts`,
/// state `index mod starts`) and draws only its momenta from the sample's stream. A
/// function of (seed, index) alone, bitwise. The scene runner prepares every start here.
pub fn prepare_sample<D: Dashpot, S: Shear, K: SpringLaw>(
    sys: &Granular<D, S, K>,
    prep: &Preparation,
    beta: f64,
    strain: f64,
    seed: u64,
    index: u64,
) -> Prepared {
    let mut rng = super::sample_rng(seed, index);
    match *prep {
        Preparation::Metropolis(MetropolisParams {
            sweeps,
            anneal_from_beta,
            chain: Some(chain),
        }) => {
            let spec = ChainSpec {
                sweeps,
                anneal_from_beta,
                chain,
            };
            let (r, stats) = shared_chain_positions(sys, spec, beta, strain, seed, index);
            Prepared {
                config: Configuration {
                    r,
                    p: maxwell_boltzmann(&mut rng, sys.n, sys.mass(), beta),
                    strain,
                },
                metropolis: Some(stats),
            }
        }
        _ => prepare(sys, prep, beta, strain, &mut rng),
    }
}

/// The mirror image of a start in the plane x = 0: x_i -> -x_i (wrapped back into the cell),
/// p_x -> -p_x, every other coordinate and the strain kept. At strain 0 it maps the canonical
/// ensemble onto itself (H is invariant, the cell is its own image) and sigma_xy, W and the
/// shear part -beta V gdot sigma_xy of Omega_eq (41) onto their negatives, while R and
/// Lambda are unchanged (docs/physics.md 3.6, "Reflected pairs"). At strain s the image
/// would be at -s, so it is only used for starts at strain 0.
pub fn reflected<D: Dashpot, S: Shear, K: SpringLaw>(
    sys: &Granular<D, S, K>,
    c: &Configuration,
) -> Configuration {
    let mut image = c.clone();
    image.r.iter_mut().for_each(|r| r.x = -r.x);
    image.p.iter_mut().for_each(|p| p.x = -p.x);
    sys.wrap(&mut image);
    image
}
