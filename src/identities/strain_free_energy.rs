//! The strain free energy ln Z(beta, s)/Z(beta, 0) of the Lees-Edwards system by two
//! independent static routes (docs/physics.md Sec. 3 items 1 and 6).
//!
//! Z(beta, s) is the canonical partition function of the periodic cell whose image above is
//! offset in x by s L. The momenta (peculiar) do not depend on s, so only the
//! configurational integral matters. Map the positions of the cell at tilt s onto the cell
//! at tilt 0 by the affine shear q = A(s)^{-1} r, A(s): x -> x + s y (Jacobian 1). Then
//! every minimum-image pair separation is r_ij(s) = A(s) q_ij and
//!
//! ```text
//! Z(beta, s) = int dq exp(-beta U(s; q)),   U(s; q) = sum_pairs u(|A(s) q_ij|),
//! u(r) = k (d - r)^2 / 2  for r < d.
//! ```
//!
//! Along the affine map x_ij -> x_ij + s y_ij:
//!
//! ```text
//! U'  = dU/ds   = sum_pairs u'(r) x y / r                                  = -W,
//! U'' = d2U/ds2 = sum_pairs [ u''(r) x^2 y^2 / r^2 + u'(r) (y^2/r - x^2 y^2 / r^3) ],
//! u'(r) = -k (d - r),  u''(r) = k   (r < d),
//! ```
//!
//! with W = sum_pairs y_ij F^el_ij,x (the tilt derivative of
//! [`crate::granular::phase_functions::PhaseFunctions`]). Hence, exactly,
//!
//! ```text
//! (a) d ln Z / ds       = beta `<W>_s`                                 (first derivative)
//!     ln Z(s)/Z(0)       = beta int_0^s `<W>_{s'}` ds'                  (thermodynamic integration)
//! (b) d2 ln Z / ds2      = beta^2 Var_s(U') - beta <U''>_s            (Born + fluctuation)
//!     ln Z(s)/Z(0)      ~= c s^2 / 2,  c = d2 ln Z/ds2 at s = 0,      G = -c / (beta V),
//! ```
//!
//! the last line because ln Z(s) is even in s (the reflection x -> -x maps tilt s onto -s)
//! so the next term is O(s^4). u' is continuous at r = d, u'' jumps: U' is continuous in s
//! and (b) holds without contact-creation delta terms.
//!
//! Route (a) samples a grid of tilts, each with its own independent canonical starts;
//! route (b) uses one ensemble at s = 0. They share no samples, so their agreement checks
//! the sampler as much as the algebra. If the starts were canonical only within basins
//! alpha, with basin weights p_alpha frozen in at some other temperature, the two routes
//! would differ by terms of the order of beta^2 times the basin-to-basin variance of
//! `<W>_alpha` (measured ~ 1e-4, so ~ 6 in c, below the resolution of the tests). Route (b)
//! with the total variance is what a dynamic IFT from the same s = 0 starts sees at small s
//! whatever the basin weights, as long as each basin is canonical inside and the sheared
//! flow carries each basin into its own tilted continuation (no plastic event):
//! sum_alpha p_alpha exp(beta `<W>_alpha` s + c_alpha s^2/2) = exp(c s^2/2) + O(s^3), with
//! c_alpha the within-basin curvature and c = <c_alpha> + beta^2 Var_alpha(`<W>_alpha`).
//!
//! Sampling. The state at phi = 0.66, beta = 250 is glassy, so every start is an
//! independent Metropolis anneal ([`crate::ensemble::granular::prepare`], stream
//! `sample_rng(seed, index)`); basin-to-basin variance is then part of the spread across
//! starts and of every error bar. A start may be continued at beta for a few more
//! measurements ([`ChainParams`]); each start then contributes one record of chain
//! averages, and the error still comes from the spread across starts, so it stays honest
//! whatever the chain's correlation. [`variance_split`] compares the variance of W within
//! the continued chains with the variance across starts: if within << across the chain is
//! stuck in its basin and thinning one long chain would underestimate the error.

use crate::engine::reducer::collect;
use crate::ensemble::granular::{
    metropolis_sweep, prepare, MetropolisParams, Preparation, Prepared,
};
use crate::ensemble::sample_rng;
use crate::granular::options::{Dashpot, Shear};
use crate::granular::{Configuration, Granular};
use crate::stats::summary::{mean, variance};
use crate::stats::Estimate;
use rand::Rng;

/// U, U' = dU/ds and U'' = d2U/ds2 of one configuration under the affine tilt
/// x_ij -> x_ij + s y_ij, at the configuration's strain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TiltDerivatives {
    /// Elastic energy U = sum_pairs k (d - r)^2 / 2.
    pub energy: f64,
    /// U' = sum_pairs u'(r) x y / r = -W.
    pub first: f64,
    /// U'' = sum_pairs [u'' x^2 y^2 / r^2 + u' (y^2/r - x^2 y^2/r^3)].
    pub second: f64,
    /// Touching pairs.
    pub contacts: usize,
}

/// U, U', U'' at `c` (one pass over the contacts). With n = r_ij / r:
/// x y / r = n_x y = n_x n_y r and y^2/r - x^2 y^2/r^3 = r n_y^2 (1 - n_x^2), so a pair at r = 0
/// (normal set to zero by the contact kernel) contributes 0 instead of NaN.
pub fn tilt_derivatives<D: Dashpot, S: Shear>(
    sys: &Granular<D, S>,
    c: &Configuration,
) -> TiltDerivatives {
    let k = sys.material.stiffness;
    let mut out = TiltDerivatives {
        energy: 0.0,
        first: 0.0,
        second: 0.0,
        contacts: 0,
    };
    for ct in sys.contacts(c) {
        let g = &ct.geometry;
        let n = g.normal;
        let r = sys.material.diameter - g.overlap;
        let du = -k * g.overlap; // u'(r)
        out.energy += 0.5 * k * g.overlap * g.overlap;
        out.first += du * n.x * ct.rij.y;
        out.second += k * (n.x * n.y * r).powi(2) + du * r * n.y * n.y * (1.0 - n.x * n.x);
        out.contacts += 1;
    }
    out
}

/// The configuration mapped affinely to tilt `strain + ds`: x_i -> x_i + ds y_i (positions
/// left unwrapped; the Lees-Edwards displacement accepts them). Every pair separation
/// whose image index does not change becomes x_ij + ds y_ij, which holds for all pairs
/// within contact range when |ds| L << L/2 - d.
pub fn affine_tilt(c: &Configuration, ds: f64) -> Configuration {
    let mut out = c.clone();
    for r in &mut out.r {
        r.x += ds * r.y;
    }
    out.strain += ds;
    out
}

/// How each start is prepared and measured: the Metropolis anneal of
/// [`crate::ensemble::granular::prepare`], then `measurements` values of (W, U'') taken
/// `spacing` sweeps apart at beta with the anneal's final step size (the first at the
/// prepared configuration itself). `measurements = 1` uses the prepared start only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainParams {
    /// The anneal.
    pub metropolis: MetropolisParams,
    /// Values of W per start (>= 1).
    pub measurements: u64,
    /// Metropolis sweeps between measurements.
    pub spacing: u64,
}

/// Per-start chain averages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartRecord {
    /// W at the prepared configuration (one canonical sample per start).
    pub w_first: f64,
    /// Chain average of W = -U'.
    pub w: f64,
    /// Chain average of W^2.
    pub w2: f64,
    /// Chain average of U''.
    pub second: f64,
    /// Chain average of U.
    pub energy: f64,
    /// Within-chain sample variance of W (n - 1 convention; 0 for one measurement).
    pub w_within_variance: f64,
}

/// Prepare start `index` with the crate's one start preparation
/// ([`crate::ensemble::granular::prepare`] with a Metropolis anneal, stream
/// `sample_rng(seed, index)`) and continue its chain to measure it.
pub fn sample_start<D: Dashpot, S: Shear>(
    sys: &Granular<D, S>,
    chain: &ChainParams,
    beta: f64,
    strain: f64,
    seed: u64,
    index: u64,
) -> StartRecord {
    let mut rng = sample_rng(seed, index);
    let Prepared {
        mut config,
        metropolis,
    } = prepare(
        sys,
        &Preparation::Metropolis(chain.metropolis),
        beta,
        strain,
        &mut rng,
    );
    let step = metropolis
        .expect("a Metropolis start has statistics")
        .step_size;
    measure_chain(sys, &mut config, chain, beta, step, &mut rng)
}

fn measure_chain<D: Dashpot, S: Shear, R: Rng + ?Sized>(
    sys: &Granular<D, S>,
    c: &mut Configuration,
    chain: &ChainParams,
    beta: f64,
    step: f64,
    rng: &mut R,
) -> StartRecord {
    assert!(
        chain.measurements >= 1,
        "at least one measurement per start"
    );
    let m = chain.measurements as usize;
    let mut w = Vec::with_capacity(m);
    let (mut second, mut energy) = (0.0, 0.0);
    for k in 0..m {
        if k > 0 {
            for _ in 0..chain.spacing {
                metropolis_sweep(sys, c, beta, step, rng);
            }
        }
        let t = tilt_derivatives(sys, c);
        w.push(-t.first);
        second += t.second;
        energy += t.energy;
    }
    let mf = m as f64;
    StartRecord {
        w_first: w[0],
        w: mean(&w),
        w2: w.iter().map(|v| v * v).sum::<f64>() / mf,
        second: second / mf,
        energy: energy / mf,
        w_within_variance: if m > 1 { variance(&w) } else { 0.0 },
    }
}

/// Stream index of start `i` of grid point `k`: distinct PCG streams for every start of
/// every grid point, so the grid points are independent samples.
pub fn grid_stream(k: usize, i: u64) -> u64 {
    ((k as u64) << 32) | i
}

/// `count` independent starts at tilt `strain`, start i from stream
/// `sample_rng(seed, grid_stream(grid_index, i))`, through the one ensemble reducer
/// (bitwise independent of the thread count).
pub fn sample_tilt<D: Dashpot, S: Shear>(
    sys: &Granular<D, S>,
    chain: &ChainParams,
    beta: f64,
    strain: f64,
    seed: u64,
    grid_index: usize,
    count: u64,
) -> Vec<StartRecord> {
    collect(count, |i| {
        Ok::<_, std::convert::Infallible>(sample_start(
            sys,
            chain,
            beta,
            strain,
            seed,
            grid_stream(grid_index, i),
        ))
    })
    .unwrap_or_else(|never| match never {})
}

/// `<W>_s`: mean over starts of the per-start chain average, standard error s/sqrt(n) from
/// the spread across starts (independent), n_eff = number of starts.
pub fn mean_tilt_derivative(records: &[StartRecord]) -> Estimate {
    let w: Vec<f64> = records.iter().map(|r| r.w).collect();
    let n = w.len() as f64;
    Estimate::new(mean(&w), (variance(&w) / n).sqrt(), n)
}

/// The pieces of route (b).
#[derive(Debug, Clone, PartialEq)]
pub struct Curvature {
    /// c = d2 ln Z / ds2 = fluctuation + born.
    pub total: Estimate,
    /// beta^2 Var(U') (non-affine relaxation).
    pub fluctuation: Estimate,
    /// -beta <U''> (affine, Born).
    pub born: Estimate,
    /// Static shear modulus G = -c / (beta V).
    pub shear_modulus: Estimate,
}

/// Born + fluctuation curvature from independent start records at one tilt:
///
/// ```text
/// A = mean_i w2_i,  B = mean_i w_i,  C = mean_i U''_i   (chain averages per start)
/// Var(U') = A - B^2 + s_w^2 / n       (the last term removes the O(1/n) bias of B^2)
/// c = beta^2 Var(U') - beta C
/// ```
///
/// Errors by the delta method over starts: the influence of start i on c is
/// l_i = beta^2 (w2_i - A) - 2 beta^2 B (w_i - B) - beta (U''_i - C), and
/// se(c) = sd(l) / sqrt(n); likewise for each piece. n_eff = number of starts.
///
/// # Panics
/// With fewer than 2 records.
pub fn curvature(records: &[StartRecord], beta: f64, volume: f64) -> Curvature {
    assert!(records.len() >= 2, "need at least 2 starts");
    let n = records.len() as f64;
    let w: Vec<f64> = records.iter().map(|r| r.w).collect();
    let w2: Vec<f64> = records.iter().map(|r| r.w2).collect();
    let d2: Vec<f64> = records.iter().map(|r| r.second).collect();
    let (a, b, c2) = (mean(&w2), mean(&w), mean(&d2));
    let var_u1 = a - b * b + variance(&w) / n;
    let fl_val = beta * beta * var_u1;
    let born_val = -beta * c2;
    let se = |l: &[f64]| (variance(l) / n).sqrt();
    let l_fl: Vec<f64> = records
        .iter()
        .map(|r| beta * beta * ((r.w2 - a) - 2.0 * b * (r.w - b)))
        .collect();
    let l_born: Vec<f64> = records.iter().map(|r| -beta * (r.second - c2)).collect();
    let l_tot: Vec<f64> = l_fl.iter().zip(&l_born).map(|(x, y)| x + y).collect();
    let total = Estimate::new(fl_val + born_val, se(&l_tot), n);
    let g_scale = -1.0 / (beta * volume);
    Curvature {
        shear_modulus: Estimate::new(total.value * g_scale, total.std_error * g_scale.abs(), n),
        total,
        fluctuation: Estimate::new(fl_val, se(&l_fl), n),
        born: Estimate::new(born_val, se(&l_born), n),
    }
}

/// Route (b) at tilt s: ln Z(s)/Z(0) ~= c s^2 / 2 with error se(c) s^2 / 2 (the O(s^4)
/// remainder is not included: compare with route (a) to see it).
pub fn quadratic_ln_z(c: &Estimate, s: f64) -> Estimate {
    let f = 0.5 * s * s;
    Estimate::new(c.value * f, c.std_error * f, c.n_eff)
}

/// One node of a thermodynamic-integration profile.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileNode {
    /// Tilt s_k.
    pub strain: f64,
    /// `<W>_{s_k}` with its error.
    pub mean_w: Estimate,
    /// ln Z(s_k)/Z(s_0) by the cumulative trapezoid rule (statistical error only).
    pub trapezoid: Estimate,
    /// ln Z(s_k)/Z(s_0) by the piecewise-quadratic rule, equal to Simpson's rule at even k
    /// (statistical error only).
    pub quadratic: Estimate,
    /// Quadrature-error estimate |quadratic - trapezoid| (includes their statistical
    /// difference, so it is conservative).
    pub quadrature_error: f64,
}

impl ProfileNode {
    /// The profile value with its error band: the quadratic rule, std_error =
    /// sqrt(statistical^2 + quadrature_error^2).
    pub fn ln_z(&self) -> Estimate {
        let q = &self.quadratic;
        Estimate::new(q.value, q.std_error.hypot(self.quadrature_error), q.n_eff)
    }
}

/// Weights a_j of the cumulative integrals int_{s_0}^{s_k} f = sum_j a_kj f_j on a uniform
/// grid with spacing h: trapezoid (h/2, h, ..., h, h/2) and piecewise quadratic, where the
/// interval [k, k+1] uses the parabola through nodes (k, k+1, k+2) for even k,
/// h/12 (5 f_k + 8 f_{k+1} - f_{k+2}), and through (k-1, k, k+1) for odd k (or for the last
/// interval when k + 2 is beyond the grid), h/12 (-f_{k-1} + 8 f_k + 5 f_{k+1}). Two
/// consecutive intervals starting at even k sum to Simpson's h/3 (f_k + 4 f_{k+1} + f_{k+2}).
fn cumulative_weights(n: usize, h: f64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let mut trap = vec![vec![0.0; n]; n];
    let mut quad = vec![vec![0.0; n]; n];
    for k in 1..n {
        trap[k] = trap[k - 1].clone();
        trap[k][k - 1] += 0.5 * h;
        trap[k][k] += 0.5 * h;
        quad[k] = quad[k - 1].clone();
        let i = k - 1; // interval [i, i+1]
        if n < 3 {
            quad[k][i] += 0.5 * h;
            quad[k][i + 1] += 0.5 * h;
        } else if i % 2 == 0 && i + 2 < n {
            quad[k][i] += 5.0 * h / 12.0;
            quad[k][i + 1] += 8.0 * h / 12.0;
            quad[k][i + 2] -= h / 12.0;
        } else {
            quad[k][i - 1] -= h / 12.0;
            quad[k][i] += 8.0 * h / 12.0;
            quad[k][i + 1] += 5.0 * h / 12.0;
        }
    }
    (trap, quad)
}

/// Route (a): ln Z(s_k)/Z(s_0) = beta int_{s_0}^{s_k} `<W>` ds on a uniform grid `strains`
/// (s_0 first) from independent estimates `mean_w` of `<W>` at each node. Each integral is a
/// linear combination sum_j a_j `<W>_j`, so its statistical error is
/// beta sqrt(sum_j a_j^2 se_j^2) (independent nodes); n_eff is the smallest node n_eff.
///
/// # Panics
/// If the lengths differ, there are fewer than 2 nodes, or the grid is not uniform to
/// 1e-9 relative.
pub fn integrate_profile(strains: &[f64], mean_w: &[Estimate], beta: f64) -> Vec<ProfileNode> {
    let n = strains.len();
    assert_eq!(n, mean_w.len(), "one <W> per grid node");
    assert!(n >= 2, "need at least 2 grid nodes");
    let h = strains[1] - strains[0];
    for win in strains.windows(2) {
        assert!(
            ((win[1] - win[0]) - h).abs() <= 1e-9 * h.abs(),
            "the grid must be uniform"
        );
    }
    let (trap, quad) = cumulative_weights(n, h);
    let n_eff = mean_w.iter().map(|e| e.n_eff).fold(f64::INFINITY, f64::min);
    let combine = |a: &[f64]| {
        let v: f64 = a.iter().zip(mean_w).map(|(a, e)| a * e.value).sum();
        let var: f64 = a
            .iter()
            .zip(mean_w)
            .map(|(a, e)| (a * e.std_error).powi(2))
            .sum();
        Estimate::new(beta * v, beta * var.sqrt(), n_eff)
    };
    (0..n)
        .map(|k| {
            let t = combine(&trap[k]);
            let q = combine(&quad[k]);
            ProfileNode {
                strain: strains[k],
                mean_w: mean_w[k].clone(),
                quadrature_error: (q.value - t.value).abs(),
                trapezoid: t,
                quadratic: q,
            }
        })
        .collect()
}

/// Route (a) end to end: `count` independent starts at every node of `strains` (node k
/// from streams `grid_stream(k, i)` of `seed`), `<W>` per node, and the integrated profile.
/// Returns the profile and the per-node records.
pub fn tilt_profile<D: Dashpot, S: Shear>(
    sys: &Granular<D, S>,
    chain: &ChainParams,
    beta: f64,
    strains: &[f64],
    seed: u64,
    count: u64,
) -> (Vec<ProfileNode>, Vec<Vec<StartRecord>>) {
    let records: Vec<Vec<StartRecord>> = strains
        .iter()
        .enumerate()
        .map(|(k, &s)| sample_tilt(sys, chain, beta, s, seed, k, count))
        .collect();
    let w: Vec<Estimate> = records.iter().map(|r| mean_tilt_derivative(r)).collect();
    (integrate_profile(strains, &w, beta), records)
}

/// Variance of W within the continued chains against the variance across starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VarianceSplit {
    /// Variance across starts of W at the prepared configuration (one canonical sample
    /// per start: within-basin plus basin-to-basin variance).
    pub across_starts: f64,
    /// Mean over starts of the within-chain sample variance of W.
    pub within_chain: f64,
    /// Variance across starts of the per-start chain averages of W.
    pub of_chain_means: f64,
}

impl VarianceSplit {
    /// within_chain / across_starts: near 1 if a chain visits the basins of the ensemble
    /// (thinning one chain would be honest), << 1 if it stays in its basin.
    pub fn ratio(&self) -> f64 {
        self.within_chain / self.across_starts
    }
}

/// [`VarianceSplit`] of a set of start records (needs `measurements >= 2`).
///
/// # Panics
/// With fewer than 2 records.
pub fn variance_split(records: &[StartRecord]) -> VarianceSplit {
    assert!(records.len() >= 2, "need at least 2 starts");
    let first: Vec<f64> = records.iter().map(|r| r.w_first).collect();
    let means: Vec<f64> = records.iter().map(|r| r.w).collect();
    VarianceSplit {
        across_starts: variance(&first),
        within_chain: records.iter().map(|r| r.w_within_variance).sum::<f64>()
            / records.len() as f64,
        of_chain_means: variance(&means),
    }
}
