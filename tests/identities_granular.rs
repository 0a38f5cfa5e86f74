//! The identities for the paper's granular system from equilibrium (case (37) with t0 = 0:
//! canonical at 1/beta = 0.004 and strain 0, sheared at gdot1 = 0.2 from t = 0; N = 18,
//! phi = 0.66, zeta = 0.00045, dt = 0.003). docs/physics.md Sec. 3 items 1-4.
//!
//! int_0^t Omega is taken from the end points, beta (H(t) - H(0)) - int Lambda, with int
//! Lambda by the trapezoid rule (the leapfrog map's Jacobian to O(dt^3 Lambda^3) per step,
//! tests/jacobian.rs). Then the IFT is an identity of the discrete map itself:
//! <e^{-int Omega}> = Z(beta, gdot t)/Z(beta, 0), the Lees-Edwards partition function at the
//! strain reached (a Jarzynski equality with the strain as protocol), not 1 as (15) prints.
//! We gate Delta F(t) = -ln <e^{-int Omega}> (units of kT) with `stats::exp_average`'s
//! delta-method error, which is Inconclusive when the weights' tail index is <= 2.
//!
//! Ensembles (fixed seeds): 2000 canonical starts at s = 0 (Metropolis, 2000 sweeps = 50
//! tau_int(U), tests/ensemble_canonical.rs) sheared for t = 0.3; 2000 canonical starts at
//! s = gdot t = 0.06 run with the conjugate dynamics for the Crooks checks. Sample size:
//! Var(int Omega) ~ 0.16 / 0.67 at t = 0.1 / 0.2 gives se(Delta F) ~ sqrt((e^Var - 1)/n) =
//! 0.009 / 0.021 at n = 2000, enough to resolve the measured Delta F = 0.04 / 0.14 from 0.

use noneq::dynamics::Model;
use noneq::ensemble::granular::{prepare, MetropolisParams, Preparation};
use noneq::ensemble::sample_rng;
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{paper, Configuration, Granular};
use noneq::identities::strain_free_energy::{
    curvature, quadratic_ln_z, sample_tilt, tilt_profile, ChainParams, Curvature,
};
use noneq::identities::{
    dissipation_function, entropy, ift, mean_omega, omega_weighted, trajectory, BetaH, ExponentSign,
};
use noneq::integrators::Leapfrog;
use noneq::stats::bar::bar;
use noneq::stats::gate::{min_detectable_violation, Gate, Verdict};
use noneq::stats::histogram::ft_binomial_fit;
use noneq::stats::summary::Estimate;
use noneq::stats::tolerances::{DEFAULT_ALPHA, FT_MIN_BIN_COUNT};
use rayon::prelude::*;
use std::sync::OnceLock;

const BETA: f64 = paper::BETA;
const GDOT: f64 = paper::GDOT1;
const ZETA: f64 = paper::ZETA;
const DT: f64 = paper::DT;
const SAMPLES: usize = 2000;
/// Record at t = 0.099, 0.201, 0.3 (steps of 0.003).
const RECORD: [usize; 3] = [33, 67, 100];
/// Histogram bin of int Omega for the FT fit: ~ sd/6 of the forward int Omega at t = 0.3
/// (sd ~ 1.2), so that ~ 20 bins carry counts >= FT_MIN_BIN_COUNT.
const FT_BIN: f64 = 0.2;

fn paper(zeta: f64, gdot: f64) -> Granular<LinearDashpot, Sheared> {
    paper::system(LinearDashpot { zeta }, Sheared { gdot })
}

/// Canonical starts at `strain`: sample i from the stream (seed, i).
fn canonical_starts(seed: u64, strain: f64) -> Vec<Configuration> {
    let sys = paper(ZETA, GDOT);
    let prep = Preparation::Metropolis(MetropolisParams {
        sweeps: 2000,
        anneal_from_beta: 10.0,
        chain: None,
    });
    (0..SAMPLES)
        .into_par_iter()
        .map(|i| prepare(&sys, &prep, BETA, strain, &mut sample_rng(seed, i as u64)).config)
        .collect()
}

/// Per recorded time k: int Omega (end points), int Omega (trapezoid of Omega), int Lambda,
/// Omega(t_k), each per sample.
struct Paths {
    integral: Vec<Vec<f64>>,
    trapezoid: Vec<Vec<f64>>,
    lambda: Vec<Vec<f64>>,
    omega: Vec<Vec<f64>>,
}

fn run(
    sys: &Granular<LinearDashpot, Sheared>,
    starts: &[Configuration],
    dt: f64,
    record: &[usize],
) -> Paths {
    let paths: Vec<_> = starts
        .par_iter()
        .map(|c| {
            trajectory(
                sys,
                &BetaH(BETA),
                &mut Leapfrog::new(),
                c,
                0.0,
                dt,
                record,
                &[],
            )
            .expect("the paper's system is stable at this dt")
        })
        .collect();
    let col = |f: &dyn Fn(&noneq::identities::Path<Configuration>, usize) -> f64| {
        (0..record.len())
            .map(|k| paths.iter().map(|p| f(p, k)).collect())
            .collect()
    };
    Paths {
        integral: col(&|p, k| p.integral[k]),
        trapezoid: col(&|p, k| p.integral_trapezoid[k]),
        lambda: col(&|p, k| p.contraction_integral[k]),
        omega: col(&|p, k| p.omega[k]),
    }
}

fn forward_starts() -> &'static [Configuration] {
    static S: OnceLock<Vec<Configuration>> = OnceLock::new();
    S.get_or_init(|| canonical_starts(41, 0.0))
}

fn forward() -> &'static Paths {
    static P: OnceLock<Paths> = OnceLock::new();
    P.get_or_init(|| run(&paper(ZETA, GDOT), forward_starts(), DT, &RECORD))
}

/// Canonical starts at the final strain s_t = gdot t (t = 0.3) for the conjugate runs.
fn reverse_starts() -> &'static [Configuration] {
    static S: OnceLock<Vec<Configuration>> = OnceLock::new();
    S.get_or_init(|| canonical_starts(43, GDOT * RECORD[2] as f64 * DT))
}

/// The conjugate dynamics (zeta -> -zeta, gdot -> -gdot) from `reverse_starts` for t = 0.3.
fn conjugate() -> &'static Paths {
    static P: OnceLock<Paths> = OnceLock::new();
    P.get_or_init(|| {
        run(
            &paper(ZETA, GDOT).conjugate(),
            reverse_starts(),
            DT,
            &RECORD[2..],
        )
    })
}

fn gate(name: &str) -> Gate {
    Gate::new(name, DEFAULT_ALPHA)
}

/// The two-sided gate `est = expected` at alpha = 1e-3, printed.
fn decide(name: &str, est: &Estimate, expected: f64) -> Verdict {
    let v = gate(name).check_equal(est, expected);
    println!("{v}");
    v
}

/// Delta F = -ln <e^{-X}> with its error (infinite when the weights look heavy-tailed).
fn delta_f(x: &[f64]) -> Estimate {
    ift(x).free_energy_estimate()
}

/// Difference of two estimates with errors added in quadrature (conservative when the two
/// come from the same starts and are positively correlated).
fn difference(a: &Estimate, b: &Estimate) -> Estimate {
    Estimate::new(
        a.value - b.value,
        a.std_error.hypot(b.std_error),
        a.n_eff.min(b.n_eff),
    )
}

/// Claim (15) as printed: <e^{-int Omega}> = 1, i.e. Delta F(t) = 0. Estimator: -ln of the
/// sample mean of e^{-int Omega}, delta-method error (0.009, 0.021 at t = 0.1, 0.2), alpha =
/// 1e-3: detects |Delta F| >= (z_{1-alpha/2} + z_0.9) se = 4.6 se (0.04, 0.10). The data
/// reject it: this test asserts the gate FAILS (the strain changes Z). At t = 0.3 the weights'
/// tail index falls to ~2 and the estimator must say Inconclusive rather than pass or fail.
/// Control: the same gate at the true value (Delta F from BAR, test below) passes.
#[test]
fn ift_as_printed_is_rejected_by_the_data() {
    let f = forward();
    for (integral, steps) in f.integral.iter().zip(RECORD).take(2) {
        let est = delta_f(integral);
        let v = gate(&format!(
            "(15) <e^-intOmega> = 1 at t = {}",
            steps as f64 * DT
        ))
        .check_equal(&est, 0.0);
        println!("{v}");
        println!(
            "   detectable |Delta F| at power 0.9: {:.3}",
            min_detectable_violation(est.std_error, DEFAULT_ALPHA, 0.9)
        );
        v.assert_fail();
    }
    let heavy = gate("(15) at t = 0.3").check_equal(&delta_f(&f.integral[2]), 0.0);
    println!("{heavy}");
    assert!(
        heavy.is_inconclusive(),
        "heavy-tailed weights must not decide: {heavy}"
    );
}

/// Claim (exact, docs/physics.md 3.4): the conjugate dynamics (zeta -> -zeta, gdot -> -gdot)
/// started canonical at the final strain s_t = 0.06 gives Crooks' theorem
/// ln P_fwd(int Omega = A) / P_conj(int Omega = -A) = A - Delta F. Estimators: the binomial ML
/// fit of the paired histograms (slope 1, intercept -Delta F: the crossing point), BAR
/// (Shirts error) for Delta F, and the forward and the reverse Jarzynski averages where they
/// have error bars. Gates at alpha = 1e-3: slope = 1; intercept = -Delta F_BAR; reverse
/// Jarzynski = -Delta F_BAR; the paper's Delta F = 0 FAILS against BAR. Negative control:
/// using the forward dynamics (not the conjugate) from the final strain breaks the slope.
#[test]
fn crooks_with_the_conjugate_dynamics_at_the_final_strain() {
    let f = forward();
    let conj = conjugate();
    let (wf, wr) = (&f.integral[2], &conj.integral[0]);
    let b = bar(wf, wr);
    let bar_est = b.estimate();
    println!(
        "BAR Delta F(t = 0.3) = {:.4} ± {:.4} (overlap {:.0})",
        b.delta_f, b.std_error, b.overlap
    );
    gate("paper: Delta F = 0 (BAR)")
        .check_equal(&bar_est, 0.0)
        .assert_fail();
    let fit = ft_binomial_fit(wf, wr, FT_BIN, FT_MIN_BIN_COUNT);
    decide("Crooks slope = 1", &fit.slope_estimate(), 1.0).assert_pass();
    decide(
        "Crooks intercept = -Delta F_BAR",
        &difference(
            &fit.intercept_estimate(),
            &Estimate::new(-b.delta_f, b.std_error, bar_est.n_eff),
        ),
        0.0,
    )
    .assert_pass();
    let reverse = delta_f(wr);
    decide(
        "reverse Jarzynski = -Delta F_BAR",
        &difference(
            &reverse,
            &Estimate::new(-b.delta_f, b.std_error, bar_est.n_eff),
        ),
        0.0,
    )
    .assert_pass();
    // Negative control: forward (not conjugate) dynamics from the final strain.
    let wrong = run(&paper(ZETA, GDOT), reverse_starts(), DT, &RECORD[2..]);
    decide(
        "Crooks slope with the forward dynamics as 'reverse'",
        &ft_binomial_fit(wf, &wrong.integral[0], FT_BIN, FT_MIN_BIN_COUNT).slope_estimate(),
        1.0,
    )
    .assert_fail();
}

/// Claim: omega(t) = <Omega(t) e^{-int_0^t Omega}> = -d/dt (Z_t/Z_0) (corrected sign of
/// (19)); with Z changing it is NOT 0. Estimator: sample mean of the product, Moments error,
/// Inconclusive if its tail index <= 2. Exact right side from the static route: with
/// ln Z(s)/Z(0) = c s^2/2 at small s (s = gdot t), -d/dt (Z_t/Z_0) = -e^{c s^2/2} c s gdot
/// (the quartic term changes it by ~ 1% at s = 0.02); its error from se(c) alone (5%). Gates
/// at alpha = 1e-3 on the difference. The paper's omega = 0 fails; the printed plus sign of
/// (19) is reported.
#[test]
fn omega_with_the_corrected_sign_is_minus_the_rate_of_the_partition_function_ratio() {
    let f = forward();
    let w = omega_weighted(&f.omega[0], &f.integral[0], ExponentSign::Minus);
    decide("omega(0.1) = 0 (paper)", &w, 0.0).assert_fail();
    let c = &static_curvature().total;
    let s = GDOT * RECORD[0] as f64 * DT;
    let rate = |c: f64| -(0.5 * c * s * s).exp() * c * s * GDOT;
    let exact = Estimate::new(
        rate(c.value),
        (rate(c.value + c.std_error) - rate(c.value - c.std_error)).abs() / 2.0,
        c.n_eff,
    );
    let g = gate("omega(0.1) = -d/dt Z_t/Z_0 (static curvature)")
        .check_equal(&difference(&w, &exact), 0.0);
    println!(
        "omega(0.1) = {:.3} ± {:.3}, exact {:.3} ± {:.3}: {g}",
        w.value, w.std_error, exact.value, exact.std_error
    );
    g.assert_pass();
    let plus = omega_weighted(&f.omega[0], &f.integral[0], ExponentSign::Plus);
    println!(
        "printed (19) with e^{{+int Omega}}: {:.4} ± {:.4}",
        plus.value, plus.std_error
    );
}

/// Claims: <Omega(0)> = 0 for a canonical start (the shear-stress term averages to 0 at
/// s = 0 and -2 beta <R> = <Lambda> by equipartition); S(t) = <int Omega> >= Delta F(t) >= 0
/// (second law with a changing Z: S = D_KL(rho_t || e^{-beta H}/Z_t) minus ln(Z_t/Z_0),
/// docs/physics.md 3.3). Gates at alpha = 1e-3 (one-sided for the inequality); S - Delta F uses
/// errors in quadrature. <Omega(0)> has se ~ 0.09 (detectable 0.4): the R and Lambda terms
/// (~ 0.04 each) are below it, so the gate checks the stress term. Negative controls: starts
/// canonical at the wrong strain (s = 0.06, where beta gdot <W> ~ 1) fail <Omega(0)> = 0; a
/// sign-flipped int Omega fails S - Delta F >= 0.
#[test]
fn entropy_production_exceeds_the_free_energy_change() {
    let f = forward();
    let sys = paper(ZETA, GDOT);
    let omega0 = |starts: &[Configuration]| {
        let o: Vec<f64> = starts
            .iter()
            .map(|c| dissipation_function(&BetaH(BETA), &sys, c, 0.0))
            .collect();
        mean_omega(&o)
    };
    decide("<Omega(0)> = 0", &omega0(forward_starts()), 0.0).assert_pass();
    decide(
        "control: <Omega(0)> = 0 from starts canonical at s = 0.06",
        &omega0(reverse_starts()),
        0.0,
    )
    .assert_fail();
    for (integral, steps) in f.integral.iter().zip(RECORD).take(2) {
        let s = entropy(integral);
        let excess = difference(&s, &delta_f(integral));
        let g = gate(&format!("S - Delta F >= 0 at t = {}", steps as f64 * DT))
            .check_at_least(&excess, 0.0);
        println!("S = {:.4} ± {:.4}; {g}", s.value, s.std_error);
        g.assert_pass();
        let flipped: Vec<f64> = integral.iter().map(|x| -x).collect();
        let wrong = difference(&entropy(&flipped), &delta_f(integral));
        let c = gate("control: S - Delta F >= 0 with int Omega sign-flipped")
            .check_at_least(&wrong, 0.0);
        println!("{c}");
        c.assert_fail();
    }
}

/// Claim: Delta F(t) is a static property (a ratio of partition functions), independent of
/// zeta and of dt: with zeta = 0.05 (100x) and with dt = 0.1 (33x the paper's) it agrees with
/// the paper's run from the same starts. Negative control: dropping int Lambda at zeta = 0.05
/// shifts -ln <e^{-int Omega}> by 2 zeta n_c t / m ~ 0.43 and fails. At the paper's zeta the
/// dropped Lambda shifts it by only ~0.004 at t = 0.1, below the detectable 0.04: that
/// control is undetectable at the paper's parameters (reported, not asserted).
#[test]
fn free_energy_change_is_independent_of_zeta_and_dt() {
    let f = forward();
    let paper_df = delta_f(&f.integral[0]);
    let dissipative = run(&paper(0.05, GDOT), forward_starts(), DT, &RECORD[..1]);
    decide(
        "Delta F(0.1): zeta = 0.05 vs 0.00045",
        &difference(&delta_f(&dissipative.integral[0]), &paper_df),
        0.0,
    )
    .assert_pass();
    let dropped: Vec<f64> = dissipative.integral[0]
        .iter()
        .zip(&dissipative.lambda[0])
        .map(|(x, l)| x + l)
        .collect();
    decide(
        "zeta = 0.05 without Lambda",
        &difference(&delta_f(&dropped), &paper_df),
        0.0,
    )
    .assert_fail();
    let paper_dropped: Vec<f64> = f.integral[0]
        .iter()
        .zip(&f.lambda[0])
        .map(|(x, l)| x + l)
        .collect();
    println!(
        "paper zeta, Lambda dropped: shift {:.4} vs detectable {:.3}",
        delta_f(&paper_dropped).value - paper_df.value,
        min_detectable_violation(paper_df.std_error, DEFAULT_ALPHA, 0.9)
    );
    let coarse = run(&paper(ZETA, GDOT), forward_starts(), 0.1, &[2]);
    decide(
        "Delta F(0.2): dt = 0.1 vs 0.003",
        &difference(&delta_f(&coarse.integral[0]), &delta_f(&f.integral[1])),
        0.0,
    )
    .assert_pass();
    let quad: f64 = f.integral[1]
        .iter()
        .zip(&f.trapezoid[1])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!("end-point vs trapezoid int Omega at t = 0.2, dt = 0.003: max difference {quad:.2e}");
}

/// Static sampling for the exact right side: 2000-sweep anneals, then 26 values of W 40
/// sweeps apart (2-3 tau_int of sigma_xy), one chain-averaged record per start (errors
/// from the spread across independent starts, which holds the basin-to-basin variance;
/// tests/identities_strain.rs).
fn chain() -> ChainParams {
    ChainParams {
        metropolis: MetropolisParams {
            sweeps: 2000,
            anneal_from_beta: 10.0,
            chain: None,
        },
        measurements: 26,
        spacing: 40,
    }
}

/// Starts for the curvature: its per-start influence sd ~ 110 (tests/identities_strain.rs)
/// gives se(c) ~ 110/sqrt(280) = 6.6, i.e. se(Delta F) = se(c) s^2/2 = 0.005 at s = 0.04,
/// a quarter of the dynamic error there.
const CURVATURE_STARTS: u64 = 280;
/// Starts per TI node (s = 0, 0.02, 0.04, 0.06): sd(beta <W>) per chain-averaged start
/// ~ 4.6, so se(ln Z(0.06)) ~ 0.06 * 4.6 / sqrt(140) ~ 0.02, the size of the BAR error.
const TI_STARTS: u64 = 140;

/// The curvature c = d^2 ln Z/ds^2 at s = 0 from independent static starts (seed 61).
fn static_curvature() -> &'static Curvature {
    static C: OnceLock<Curvature> = OnceLock::new();
    C.get_or_init(|| {
        let sys = paper(ZETA, GDOT);
        curvature(
            &sample_tilt(&sys, &chain(), BETA, 0.0, 61, 0, CURVATURE_STARTS),
            BETA,
            sys.volume(),
        )
    })
}

/// Claim (docs/physics.md 3.1, exact): <e^{-int_0^t Omega}> = Z(beta, gdot t)/Z(beta, 0). The
/// right side comes from independent static sampling: at s = gdot t = 0.0198 and 0.0402 from
/// the curvature at s = 0 (Born + fluctuation formula, ln Z ~ c s^2/2; the quartic term is
/// ~ 0.003 at s = 0.04, 0.1 se), and at s = 0.06 (where the plain IFT has no error bar) BAR
/// of the Crooks runs against thermodynamic integration of beta <W>_s on s = 0, 0.02, 0.04,
/// 0.06 (trapezoid/Simpson, quadrature error added). Gates at alpha = 1e-3 on the differences
/// (errors in quadrature). Negative control: the paper's Z_t = Z_0 against the static route
/// fails (tests/identities_strain.rs asserts it too).
#[test]
fn ift_equals_the_strain_partition_function_ratio() {
    let f = forward();
    let sys = paper(ZETA, GDOT);
    let c = static_curvature();
    println!(
        "curvature c = {:.1} ± {:.1} (G = {:.4} ± {:.4})",
        c.total.value, c.total.std_error, c.shear_modulus.value, c.shear_modulus.std_error
    );
    for (integral, steps) in f.integral.iter().zip(RECORD).take(2) {
        let s = GDOT * steps as f64 * DT;
        let mut stat = quadratic_ln_z(&c.total, s);
        stat.value = -stat.value;
        let dynamic = delta_f(integral);
        let g = gate(&format!(
            "Delta F(t = {:.3}) = -ln Z({s:.4})/Z(0)",
            steps as f64 * DT
        ))
        .check_equal(&difference(&dynamic, &stat), 0.0);
        println!(
            "dynamic {:.4} ± {:.4}, static {:.4} ± {:.4}: {g}",
            dynamic.value, dynamic.std_error, stat.value, stat.std_error
        );
        g.assert_pass();
    }
    let strains = [0.0, 0.02, 0.04, 0.06];
    let (profile, _) = tilt_profile(&sys, &chain(), BETA, &strains, 63, TI_STARTS);
    let ln_z = profile.last().expect("nodes").ln_z();
    let static_df = Estimate::new(-ln_z.value, ln_z.std_error, ln_z.n_eff);
    let conj = conjugate();
    let b = bar(&f.integral[2], &conj.integral[0]).estimate();
    let g = gate("Delta F_BAR(0.3) = -ln Z(0.06)/Z(0) (TI)")
        .check_equal(&difference(&b, &static_df), 0.0);
    println!(
        "BAR {:.4} ± {:.4}, TI {:.4} ± {:.4}: {g}",
        b.value, b.std_error, static_df.value, static_df.std_error
    );
    g.assert_pass();
    gate("paper: Z(0.06) = Z(0)")
        .check_equal(&static_df, 0.0)
        .assert_fail();
}
