//! Claim (paper Eq. (6) and (36) [eq:SLLOD-Lambda]): Lambda = div Gamma-dot = -(2 zeta/m) n_c
//! is the log-rate of the flow's Jacobian, |dGamma(t)/dGamma(0)| = exp(int_0^t Lambda).
//!
//! What the discrete map does: a leapfrog step is explicit half kick, exact drift, implicit
//! half kick. With A = dF/dp (the dashpot part plus the shear term, constant in p for fixed
//! positions), the kick (r, p) -> (r, p + h F) has determinant det(I + h A(r_n)); the SLLOD
//! drift is unimodular (the shear part is triangular); the implicit kick p' = p + h F(r, p')
//! has determinant 1/det(I - h A(r_{n+1})). So exactly, over n steps,
//!   log|J| = sum_n [log det(I + h A_n) - log det(I - h A_{n+1})]            (discrete)
//!          = dt * trapezoid sum of Lambda_n + (h^2/2)(tr A_n^2 - tr A_0^2) + sum O(h^3 tr A^3),
//! because each interior A_k appears once in each kind of factor and
//! log det(I + hA) - log det(I - hA) = 2h tr A + (2/3) h^3 tr A^3 + ..., with 2h tr A = dt Lambda.
//! Contact changes between lattice points are accounted for by the trapezoid on lattice
//! values (the discrete map only sees the contact set at lattice points).
//!
//! Measurement: N = 18, phi = 0.66 random (unrelaxed) start, zeta = 0.1 (so that sum Lambda dt ~ -1 is
//! far above the finite-difference error), gdot = 0.2, 40 steps at dt = 0.003. The Jacobian
//! of the map in the 6N coordinates (positions through the Lees-Edwards minimum image,
//! momenta; the strain is a parameter, not perturbed) by central differences with step
//! FD_STEP; log|det| from nalgebra's LU.
//!
//! Tolerances: (1) FD vs the exact discrete log-determinant: the central difference has
//! truncation error ~ FD_STEP^2 |D^3 map| (~1e-12 with O(1) third derivatives) and round-off
//! ~ eps scale / FD_STEP ~ 2e-10 per entry; log|det| changes by tr(J^-1 dJ) <= 6N |J^-1| that,
//! ~ 108 * 2 * 2e-10 ~ 5e-8: FD_TOL = 1e-7. The run is required to keep every pair at least
//! 100 FD_STEP away from contact at every lattice point, so no perturbation crosses r = d.
//! (2) FD vs exp(sum Lambda dt): FD_TOL plus the bound of the h^2 endpoint term and the h^3
//! bulk term, |tr A^2| <= |A|_F^2, |tr A^3| <= |A|_F^3 (evaluated along the run, printed).
//!
//! Negative controls: predicting with Lambda of the wrong sign, or with 1/m instead of 2/m
//! per pair (Lambda / 2), misses by |sum Lambda dt| (resp. half of it), >> the tolerance.

mod common;

use approx::assert_abs_diff_eq;
use nalgebra::{DMatrix, Vector3};
use noneq::dynamics::{Model, PhasePoint, Split};
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{Configuration, Granular};
use noneq::integrators::Leapfrog;
use rstest::rstest;

type M = Granular<LinearDashpot, Sheared>;

const DT: f64 = common::DT_PAPER;
const STEPS: usize = 40;
/// Central-difference step.
const FD_STEP: f64 = 1e-6;
/// Finite-difference error bound on log|det J| (file doc).
const FD_TOL: f64 = 1e-7;

fn flow(model: &M, s0: &Configuration) -> Configuration {
    let mut s = s0.clone();
    common::run(model, &mut Leapfrog::new(), &mut s, DT, STEPS).unwrap();
    s
}

/// Output difference a - b in the 6N coordinates (positions by minimum image).
fn difference(model: &M, a: &Configuration, b: &Configuration) -> Vec<f64> {
    let le = model.cell(a.strain);
    let mut v = Vec::with_capacity(6 * model.n);
    for (x, y) in a.r.iter().zip(&b.r) {
        v.extend(le.displacement(x, y).iter());
    }
    for (x, y) in a.p.iter().zip(&b.p) {
        v.extend((x - y).iter());
    }
    v
}

/// A = d rate / d p at the positions of `s` (exact: the rate is affine in p).
fn dashpot_matrix(model: &M, s: &Configuration) -> DMatrix<f64> {
    let n = model.n;
    let mut rate = model.new_momentum_rate(s);
    model.momentum_rate(s, 0.0, &mut rate);
    let base: Vec<Vector3<f64>> = rate.pdot.clone();
    let mut a = DMatrix::zeros(3 * n, 3 * n);
    for k in 0..3 * n {
        let mut q = s.clone();
        q.p[k / 3][k % 3] += 1.0;
        model.momentum_rate(&q, 0.0, &mut rate);
        for i in 0..n {
            for c in 0..3 {
                a[(3 * i + c, k)] = rate.pdot[i][c] - base[i][c];
            }
        }
    }
    a
}

fn log_abs_det(m: DMatrix<f64>) -> f64 {
    m.lu().u().diagonal().iter().map(|x| x.abs().ln()).sum()
}

/// The log-determinant of the Jacobian of 40 leapfrog steps (central differences in the 6N
/// coordinates) is the discrete map's exact one to FD_TOL = 1e-7 and the trapezoid sum of Lambda
/// dt, Lambda = -(2 zeta/m) n_c, to FD_TOL plus the h^2, h^3 bound (the paper's (6), (36)), at zeta
/// = 0.1, 0.3. Negative control: Lambda with the wrong sign or halved misses by 100x the tolerance.
#[rstest]
#[case(51, 0.1)]
#[case(52, 0.3)]
fn log_det_is_integrated_contraction(#[case] seed: u64, #[case] zeta: f64) {
    let model: M = common::paper_model(
        LinearDashpot { zeta },
        Sheared {
            gdot: common::GDOT_PAPER,
        },
    );
    let mut rng = common::rng(seed);
    // Unrelaxed: a relaxed jammed packing has many pairs at r = d within round-off, where
    // a finite difference would cross the contact; random overlaps spread the distances.
    let s0 = common::random_configuration(&model, common::TEMPERATURE_PAPER, &mut rng);
    let h = 0.5 * DT;
    let dim = 3 * model.n;

    // Along the unperturbed run: Lambda, A, and the distance of every pair from contact.
    let (mut lambdas, mut mats) = (Vec::new(), Vec::new());
    let mut closest: f64 = f64::INFINITY;
    let mut contact_sets = Vec::new();
    let mut s = s0.clone();
    common::run_observed(
        &model,
        &mut Leapfrog::new(),
        &mut s,
        DT,
        STEPS,
        |_, t, st| {
            lambdas.push(model.contraction(st, t));
            mats.push(dashpot_matrix(&model, st));
            let le = model.cell(st.strain);
            for i in 0..model.n {
                for j in i + 1..model.n {
                    closest = closest.min((le.displacement(&st.r[i], &st.r[j]).norm() - 1.0).abs());
                }
            }
            contact_sets.push(
                model
                    .contacts(st)
                    .iter()
                    .map(|c| (c.i, c.j))
                    .collect::<Vec<_>>(),
            );
        },
    )
    .unwrap();
    let changes = contact_sets.windows(2).filter(|w| w[0] != w[1]).count();
    assert!(
        closest > 1e2 * FD_STEP,
        "a pair is within {closest:e} of contact"
    );

    // Finite-difference Jacobian of the 40-step map.
    let x0 = s0.coordinates();
    let mut jac = DMatrix::zeros(2 * dim, 2 * dim);
    for k in 0..2 * dim {
        let mut plus = s0.clone();
        let mut minus = s0.clone();
        let mut x = x0.clone();
        x[k] += FD_STEP;
        plus.set_coordinates(&x);
        x[k] -= 2.0 * FD_STEP;
        minus.set_coordinates(&x);
        let col = difference(&model, &flow(&model, &plus), &flow(&model, &minus));
        for (i, v) in col.iter().enumerate() {
            jac[(i, k)] = v / (2.0 * FD_STEP);
        }
    }
    let log_det = log_abs_det(jac);

    let eye = DMatrix::<f64>::identity(dim, dim);
    let discrete: f64 = mats
        .windows(2)
        .map(|w| log_abs_det(&eye + &w[0] * h) - log_abs_det(&eye - &w[1] * h))
        .sum();
    let trapezoid: f64 = lambdas.windows(2).map(|w| 0.5 * DT * (w[0] + w[1])).sum();
    let fro: Vec<f64> = mats.iter().map(|a| a.norm()).collect();
    let expansion_bound = 0.5 * h * h * (fro[0].powi(2) + fro[STEPS].powi(2))
        + (2.0 / 3.0) * h.powi(3) * 2.0 * fro.iter().map(|f| f.powi(3)).sum::<f64>();
    let tol = FD_TOL + expansion_bound;
    eprintln!(
        "seed {seed} zeta {zeta}: n_c {}..{} ({changes} contact-set changes), log|J| FD {log_det:.10} discrete {discrete:.10} (diff {:.2e}, tol {FD_TOL:.0e}); sum Lambda dt {trapezoid:.10} (diff {:.2e}, tol {tol:.2e}); wrong sign diff {:.2e}, 1/m diff {:.2e}",
        contact_sets[0].len(),
        contact_sets[STEPS].len(),
        log_det - discrete,
        log_det - trapezoid,
        log_det + trapezoid,
        log_det - 0.5 * trapezoid
    );
    // FD vs the discrete map's determinant, then log|J| vs sum Lambda dt.
    assert_abs_diff_eq!(log_det, discrete, epsilon = FD_TOL);
    assert_abs_diff_eq!(log_det, trapezoid, epsilon = tol);
    // Negative controls.
    assert!(
        (log_det + trapezoid).abs() > 100.0 * tol,
        "wrong-sign Lambda not detected"
    );
    assert!(
        (log_det - 0.5 * trapezoid).abs() > 100.0 * tol,
        "1/m per pair not detected"
    );
}
