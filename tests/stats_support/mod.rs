//! Sample generators shared by the `stats_*` integration tests.

// Each test crate compiles this module and uses a subset of it.
#![allow(dead_code)]

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64;

/// The one random number generator of the tests.
pub fn rng(seed: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed)
}

/// `n` draws of `N(mean, sd^2)`.
pub fn normals(rng: &mut Pcg64, n: usize, mean: f64, sd: f64) -> Vec<f64> {
    (0..n)
        .map(|_| {
            let z: f64 = StandardNormal.sample(rng);
            mean + sd * z
        })
        .collect()
}

/// Forward and reverse samples of a time-averaged dissipation `A` over time `t` obeying
/// `ln P_f(A)/P_r(-A) = t A + b` exactly: `P_f = N(m - b/t, 2m/t)`, `P_r = N(m + b/t, 2m/t)`
/// (reverse samples as measured in the reverse process).
/// n draws of a bivariate normal: A ~ N(mean_a, 1), B ~ N(mean_b, sd_b^2) with
/// correlation rho.
pub fn bivariate_normal(
    rng: &mut Pcg64,
    n: usize,
    rho: f64,
    (mean_a, mean_b, sd_b): (f64, f64, f64),
) -> (Vec<f64>, Vec<f64>) {
    let z1 = normals(rng, n, 0.0, 1.0);
    let z2 = normals(rng, n, 0.0, 1.0);
    let a = z1.iter().map(|z| mean_a + z).collect();
    let b = z1
        .iter()
        .zip(&z2)
        .map(|(u, v)| mean_b + sd_b * (rho * u + (1.0 - rho * rho).sqrt() * v))
        .collect();
    (a, b)
}

pub fn ft_gaussian_samples(
    rng: &mut Pcg64,
    n: usize,
    m: f64,
    t: f64,
    b: f64,
) -> (Vec<f64>, Vec<f64>) {
    let sd = (2.0 * m / t).sqrt();
    let f = normals(rng, n, m - b / t, sd);
    let r = normals(rng, n, m + b / t, sd);
    (f, r)
}

/// Work samples obeying Crooks' theorem `P_F(w)/P_R(-w) = e^{w - dF}`:
/// `w_F ~ N(dF + s^2/2, s^2)`, `w_R ~ N(-dF + s^2/2, s^2)`.
pub fn crooks_gaussian_work(
    rng: &mut Pcg64,
    n_f: usize,
    n_r: usize,
    df: f64,
    s: f64,
) -> (Vec<f64>, Vec<f64>) {
    let wf = normals(rng, n_f, df + 0.5 * s * s, s);
    let wr = normals(rng, n_r, -df + 0.5 * s * s, s);
    (wf, wr)
}
