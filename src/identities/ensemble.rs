//! Independent trajectories from an initial ensemble, in parallel and reproducible.

use super::information::Information;
use super::path::{trajectory, Integrand};
use crate::dynamics::Model;
use crate::engine::reducer::collect;
use crate::ensemble::sample_rng;
use crate::error::SimError;
use crate::integrators::Integrator;
use rand_pcg::Pcg64;

/// Per-time columns of an ensemble of paths: `omega[k][i]` is Omega(t_k) of sample i.
#[derive(Debug, Clone, PartialEq)]
pub struct Ensemble {
    /// Recorded times.
    pub times: Vec<f64>,
    /// Omega(t_k) per sample.
    pub omega: Vec<Vec<f64>>,
    /// int_0^{t_k} Omega from the end points per sample.
    pub integral: Vec<Vec<f64>>,
    /// int_0^{t_k} Omega by the trapezoid rule per sample.
    pub integral_trapezoid: Vec<Vec<f64>>,
    /// `extras[j][k][i]`: the j-th extra integrand integrated to t_k, sample i.
    pub extras: Vec<Vec<Vec<f64>>>,
}

/// `n` paths of `model` from starts drawn by `sampler(&mut sample_rng(seed, i))`, each with a
/// fresh integrator, recorded at the step counts `record` (see [`trajectory`]), through the
/// crate's one ensemble reducer ([`collect`]). Sample i depends only on (seed, i): the result
/// is identical for any thread count.
///
/// # Errors
/// The first error of any path (in sample order).
#[allow(clippy::too_many_arguments)]
pub fn run_ensemble<M, G, I>(
    model: &M,
    info: &I,
    new_integrator: impl Fn() -> G + Sync,
    sampler: impl Fn(&mut Pcg64) -> M::State + Sync,
    seed: u64,
    n: usize,
    dt: f64,
    record: &[usize],
    extras: &[&Integrand<M>],
) -> Result<Ensemble, SimError>
where
    M: Model + Clone,
    M::State: Sync,
    G: Integrator<M>,
    I: Information<M>,
{
    let paths = collect(n as u64, |i| {
        let start = sampler(&mut sample_rng(seed, i));
        trajectory(
            model,
            info,
            &mut new_integrator(),
            &start,
            0.0,
            dt,
            record,
            extras,
        )
    })?;
    let column = |f: &dyn Fn(usize) -> Vec<f64>| (0..record.len()).map(f).collect::<Vec<_>>();
    Ok(Ensemble {
        times: paths.first().map(|p| p.times.clone()).unwrap_or_default(),
        omega: column(&|k| paths.iter().map(|p| p.omega[k]).collect()),
        integral: column(&|k| paths.iter().map(|p| p.integral[k]).collect()),
        integral_trapezoid: column(&|k| paths.iter().map(|p| p.integral_trapezoid[k]).collect()),
        extras: (0..extras.len())
            .map(|j| column(&|k| paths.iter().map(|p| p.extras[j][k]).collect()))
            .collect(),
    })
}
