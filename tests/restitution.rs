//! Claim (docs/physics.md Sec. 1 table; paper Sec. IV A, Eqs. (30)-(33)): a binary head-on
//! collision of two spheres with the linear spring-dashpot contact has the restitution
//! coefficient e = exp(-pi g / w), g = zeta/m, w = sqrt(2k/m - g^2) (reduced mass m/2:
//! x'' + 2 g x' + (2k/m) x = 0 for the overlap x; the contact lasts half a damped period
//! pi / w and ends at zero overlap). At the paper's zeta = 0.00045, e = 0.999001.
//!
//! Measurement: N = 2, L = 10, no shear, approach speed v0 along x; e = -(g_n after)/(g_n
//! before) with the relative normal velocity g_n read off the free flight after separation
//! (constant there). The leapfrog is run at DT = 1e-4 (and at 10 DT to show the scaling);
//! three approach speeds put the contact entry at different phases of the step lattice.
//!
//! Tolerance, derived: the dashpot force jumps by zeta g_n at r = d. The leapfrog half kicks
//! sample the force at lattice points, so the entry step carries an impulse error of at most
//! (dt/2) zeta |g_n| on each sphere, i.e. a relative-velocity error <= (zeta/m) dt |g_n|; the
//! exit step likewise with |g_n| -> e |g_n|. Hence |e_num - e| <= (zeta/m) dt (1 + e) at first
//! order; the smooth contact phase (a damped harmonic oscillator of frequency w) adds the
//! leapfrog's second-order error, bounded by 2 (w dt)^2. E_TOL(zeta, dt) is the sum.
//! Measured (printed with --nocapture): the error varies in sign and size with the entry
//! phase, as the first-order term predicts (RK4 shows the same errors, so they are the
//! force-sampling error, not the integrator's); it reaches 94 % of the bound when the entry
//! falls just after a lattice point (v0 = 0.05, zeta = 0.01: 1.90e-6 vs 2.02e-6 at DT), the
//! worst phase of the derivation. At DT = 1e-4: <= 6.4e-6 for zeta = 0.5 and <= 5.3e-8 at
//! the paper's zeta (bound 1.3e-7).
//!
//! Negative control: with the dashpot doubled (zeta -> 2 zeta) the measured e is compared with
//! the same e_exact(zeta): the difference is ~ pi g / w e (9.97e-4 at zeta = 0.00045), > 100
//! times E_TOL.

mod common;

use nalgebra::Vector3;
use noneq::granular::neighbors::PairSearch;
use noneq::granular::options::LinearDashpot;
use noneq::granular::{Configuration, Granular};
use noneq::integrators::{Integrator, Leapfrog};
use rstest::rstest;

/// Leapfrog step of the measurement.
const DT: f64 = 1e-4;

/// Accepted |e - e_exact| at step `dt` (derivation in the file doc): first-order entry/exit
/// impulse error plus a bound on the smooth second-order part.
fn e_tol(zeta: f64, dt: f64) -> f64 {
    let m = common::MATERIAL.mass;
    let g = zeta / m;
    let w = (2.0 * common::MATERIAL.stiffness / m - g * g).sqrt();
    g * dt * (1.0 + analytic(zeta)) + 2.0 * (w * dt).powi(2)
}
/// Box edge: large enough that the pair meets only once.
const L: f64 = 10.0;

fn analytic(zeta: f64) -> f64 {
    let m = common::MATERIAL.mass;
    let k = common::MATERIAL.stiffness;
    let g = zeta / m;
    let w = (2.0 * k / m - g * g).sqrt();
    (-std::f64::consts::PI * g / w).exp()
}

/// Measured restitution of a head-on collision with approach speed `v0`.
fn measured(zeta: f64, v0: f64, dt: f64) -> f64 {
    let m = common::MATERIAL.mass;
    let d = common::MATERIAL.diameter;
    let model = Granular::new(2, L, common::MATERIAL)
        .with_search(PairSearch::AllPairs)
        .with_dashpot(LinearDashpot { zeta });
    // Start 0.1 d apart, moving towards each other along x.
    let gap = 0.1 * d;
    let mut s = Configuration {
        r: vec![
            Vector3::new(0.5 * L - 0.5 * (d + gap), 0.5 * L, 0.5 * L),
            Vector3::new(0.5 * L + 0.5 * (d + gap), 0.5 * L, 0.5 * L),
        ],
        p: vec![
            Vector3::new(0.5 * m * v0, 0.0, 0.0),
            Vector3::new(-0.5 * m * v0, 0.0, 0.0),
        ],
        strain: 0.0,
    };
    let gn = |s: &Configuration| {
        let n = model.cell(0.0).displacement(&s.r[0], &s.r[1]).normalize();
        ((s.p[0] - s.p[1]) / m).dot(&n)
    };
    let before = gn(&s);
    let mut lf = Leapfrog::new();
    let mut touched = false;
    let mut t = 0.0;
    loop {
        lf.step(&model, &mut s, t, dt).unwrap();
        t += dt;
        let r = model.cell(0.0).displacement(&s.r[0], &s.r[1]).norm();
        if r < d {
            touched = true;
        } else if touched {
            break;
        }
        assert!(t < 100.0, "no separation");
    }
    -gn(&s) / before
}

/// A head-on collision of two spheres with the linear spring-dashpot contact has the restitution
/// coefficient e = exp(-pi g / w), g = zeta/m, w = sqrt(2k/m - g^2) (the paper's (30)-(33)), within
/// E_TOL(zeta, dt) for three approach speeds at dt = 1e-4 and 1e-3 and zeta = 0.00045 (e =
/// 0.999001) to 0.5. Negative control: the doubled dashpot misses e by more than 100 E_TOL.
#[rstest]
#[case::paper(common::ZETA_PAPER, 0.999001)]
#[case::weak(0.01, analytic(0.01))]
#[case::moderate(0.1, analytic(0.1))]
#[case::strong(0.5, analytic(0.5))]
fn head_on_restitution(#[case] zeta: f64, #[case] expected: f64) {
    let exact = analytic(zeta);
    // The table value of docs/physics.md Sec. 1, to its printed 6 digits.
    assert!((exact - expected).abs() < 5e-7);
    for v0 in [0.05, 0.1234, 0.2] {
        for dt in [10.0 * DT, DT] {
            let tol = e_tol(zeta, dt);
            let e = measured(zeta, v0, dt);
            let doubled = measured(2.0 * zeta, v0, dt);
            eprintln!(
                "zeta={zeta} v0={v0} dt={dt:e}: e_exact={exact:.7} e-e_exact={:+.3e} tol={tol:.3e} doubled-e_exact={:+.3e}",
                e - exact,
                doubled - exact
            );
            assert!((e - exact).abs() < tol, "e = {e}, exact {exact}, tol {tol}");
            // Negative control: the doubled dashpot is far out of tolerance.
            assert!(
                (doubled - exact).abs() > 100.0 * tol,
                "doubled dashpot not detected"
            );
        }
    }
}
