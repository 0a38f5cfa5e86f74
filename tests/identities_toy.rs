//! Claims (paper Sec. III, App. B, C; docs/physics.md Sec. 3): the nonequilibrium identities on
//! 1D oscillators, where every expectation has a closed form or an independent route.
//!
//! 1. Damped oscillator (m = k = 1, gamma = 0.5) from the canonical start (beta = 1) and from a
//!    non-equilibrium Gaussian (x_std = 2, p_std = 0.5): <Omega(t)> (Eq. (16)) and
//!    S(t) = int <Omega> (Eq. (18)) equal the closed forms of `toy::analytic`, and S = D_KL;
//!    the IFT (15) holds where the weights have a finite variance (t < t*), and beyond t* the
//!    harness says Inconclusive; omega(t) (19) with the corrected sign
//!    <Omega e^{-int Omega}> = 0, the printed sign <Omega e^{+int Omega}> is not 0 (it equals
//!    d/dt <e^{+int Omega}>), and the decoupled form <Omega><e^{-int Omega}> is not 0.
//! 2. The pointwise inequality (17) fails for the non-equilibrium Gaussian start, while
//!    int_0^t <Omega> >= 0 at all t.
//! 3. Cubic friction: <e^{-int Omega}> = P(a rho_0 sample has a past of length t) < 1.
//! 4. Jarzynski (23) / App. B with a stiffness ramp 1 -> 4, gamma = 0 and 0.1.
//! 5. FT (22) with the conjugate dynamics, and Crooks/BAR Delta F = 0.
//! 6. App. C: generalized Jarzynski with measurement and feedback.
//!
//! Every statistical check goes through `stats::gate::Gate` at alpha = DEFAULT_ALPHA = 1e-3
//! (two-sided threshold 3.29 standard errors; a violation of 4.57 se is detected with
//! probability 0.9, printed as "detectable" via `min_detectable_violation`), and each claim
//! has a negative control that must Fail. Seeds are fixed in each case.
//!
//! Integrator bias (tolerance reasoning): the leapfrog at DT = 0.01 is second order; for the
//! damped oscillator its exact propagator (the map is linear; obtained by stepping the basis
//! vectors) gives the bias of <Omega(t)> and S(t) in closed form. It is required to be below
//! BIAS_FRACTION = 0.05 of the statistical error (measured ratio printed; it is ~1e-3).

use approx::assert_abs_diff_eq;
use nalgebra::Matrix2;
use noneq::dynamics::Model;
use noneq::engine::path::run_steps;
use noneq::ensemble::sample_rng;
use noneq::ensemble::toy::GaussianStart;
use noneq::identities::{
    backward_history, decoupled_omega, entropy, exp_mean_estimate, ift, integral_adaptive,
    mean_omega, omega_weighted, run_ensemble, trajectory, BetaH, Ensemble, ExponentSign, History,
};
use noneq::integrators::{Leapfrog, Rk4};
use noneq::stats::bar::bar;
use noneq::stats::exp_average::ExpAverage;
use noneq::stats::gate::{min_detectable_violation, Gate, Verdict};
use noneq::stats::histogram::ft_binomial_fit;
use noneq::stats::summary::{mean_estimate, Estimate};
use noneq::stats::tolerances::{DEFAULT_ALPHA, FT_MIN_BIN_COUNT};
use noneq::toy::analytic::DampedGaussian;
use noneq::toy::{
    CenterRamp, ConstantStiffness, CubicFriction, DampedOscillator, LinearFriction, NoFriction,
    Oscillator, Phase1, StiffnessRamp,
};
use rand_distr::{Cauchy, Distribution, StandardNormal};
use rayon::prelude::*;
use rstest::rstest;

/// False-alarm probability of every gate here.
const ALPHA: f64 = DEFAULT_ALPHA;
/// Power at which the detectable violation is quoted.
const POWER: f64 = 0.9;
/// Leapfrog step of the damped-oscillator runs.
const DT: f64 = 0.01;
/// Integrator bias must stay below this fraction of the statistical error (file doc).
const BIAS_FRACTION: f64 = 0.05;
/// Samples per ensemble of the damped oscillator.
const N_DAMPED: usize = 100_000;
/// Friction of the damped oscillator.
const GAMMA: f64 = 0.5;
/// Inverse temperature of canonical starts.
const BETA: f64 = 1.0;

fn damped() -> DampedOscillator {
    DampedOscillator::damped(1.0, 1.0, GAMMA)
}

fn canonical() -> GaussianStart {
    GaussianStart::canonical(BETA, 1.0, 1.0)
}

fn nonequilibrium() -> GaussianStart {
    GaussianStart {
        x_mean: 0.0,
        p_mean: 0.0,
        x_std: 2.0,
        p_std: 0.5,
    }
}

fn steps(t: f64) -> usize {
    (t / DT).round() as usize
}

/// Print a verdict with the detectable violation and return it.
fn show(v: Verdict) -> Verdict {
    let se = v.report().estimate.std_error;
    eprintln!(
        "{v}\n    detectable violation (alpha {ALPHA}, power {POWER}): {:.3e}",
        min_detectable_violation(se, ALPHA, POWER)
    );
    v
}

/// The leapfrog's propagator over `n` steps of DT (the map is linear for linear friction).
fn leapfrog_propagator(model: &DampedOscillator, n: usize) -> Matrix2<f64> {
    let col = |x: f64, p: f64| {
        let mut s = Phase1 { x, p };
        run_steps(
            model,
            &mut Leapfrog::new(),
            &mut s,
            0.0,
            DT,
            n as u64,
            |_, _, _| {},
        )
        .expect("stable");
        s
    };
    let (a, b) = (col(1.0, 0.0), col(0.0, 1.0));
    Matrix2::new(a.x, b.x, a.p, b.p)
}

/// Damped-oscillator ensemble from `start` (I = information of the start).
fn damped_ensemble(start: GaussianStart, seed: u64, times: &[f64]) -> Ensemble {
    let record: Vec<usize> = times.iter().map(|t| steps(*t)).collect();
    run_ensemble(
        &damped(),
        &start,
        Leapfrog::new,
        |r| start.sample(r),
        seed,
        N_DAMPED,
        DT,
        &record,
        &[],
    )
    .unwrap()
}

/// Claim 1 (deterministic): the closed-form S(t) (Eq. (18), end-point form) equals
/// D_KL(rho_t || rho_0) with the log-determinants evaluated numerically, and equals the
/// Simpson quadrature of the closed-form <Omega> (docs/physics.md 3.3). Tolerance: Simpson with
/// h = 1e-3 has error h^4 t max|<Omega>''''| / 180 < 1e-12 here; QUAD_TOL = 1e-9 leaves room for
/// round-off of the matrix exponentials. Negative control: the quadrature of <Omega> without
/// the -Lambda = +gamma term misses S by gamma t.
#[rstest]
#[case::canonical(canonical())]
#[case::nonequilibrium(nonequilibrium())]
fn entropy_closed_form_is_kl_divergence(#[case] start: GaussianStart) {
    const QUAD_TOL: f64 = 1e-9;
    let g = DampedGaussian::new(&damped(), &start);
    for t in [0.5_f64, 1.0, 2.0, 5.0] {
        let n = (t / 1e-3).round() as usize;
        let h = t / n as f64;
        let simpson: f64 = (0..=n)
            .map(|i| {
                let w = if i == 0 || i == n {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                w * g.mean_omega(i as f64 * h)
            })
            .sum::<f64>()
            * h
            / 3.0;
        let (s, kl) = (g.entropy(t), g.kl_divergence(t));
        eprintln!("t = {t}: S = {s:.12}, D_KL = {kl:.12}, int <Omega> = {simpson:.12}");
        assert_abs_diff_eq!(s, kl, epsilon = QUAD_TOL);
        assert_abs_diff_eq!(s, simpson, epsilon = QUAD_TOL);
        // Negative control: dropping the Lambda term.
        assert!((s - (simpson - GAMMA * t)).abs() > 1e3 * QUAD_TOL);
    }
}

/// Claim 1: MC <Omega(t)> and S(t) = <int_0^t Omega> against the closed forms.
///
/// Estimator: sample means over N_DAMPED = 1e5 independent leapfrog paths (DT = 0.01), error
/// s / sqrt(n) (`stats::summary::mean_estimate`); gate two-sided at ALPHA. Detectable violation
/// printed per time (~5e-3 for <Omega> from canonical, up to ~0.05 from the wide start).
/// Integrator bias from the leapfrog's exact propagator: required < BIAS_FRACTION se.
/// Negative control: the closed form of <beta dH/dt> alone (dropping -Lambda = +gamma) is
/// rejected at every time.
#[rstest]
#[case::canonical(canonical(), 11)]
#[case::nonequilibrium(nonequilibrium(), 12)]
fn mean_omega_and_entropy_match_closed_form(#[case] start: GaussianStart, #[case] seed: u64) {
    let times = [0.1, 0.5, 1.0, 2.0, 3.0, 5.0];
    let ens = damped_ensemble(start, seed, &times);
    let g = DampedGaussian::new(&damped(), &start);
    let gate = Gate::new("MC vs closed form", ALPHA);
    for (k, &t) in times.iter().enumerate() {
        let m_lf = leapfrog_propagator(&damped(), steps(t));
        let om = mean_omega(&ens.omega[k]);
        let s = entropy(&ens.integral[k]);
        let bias_om = g.mean_omega_with(&m_lf) - g.mean_omega(t);
        let bias_s = g.entropy_with(&m_lf, t) - g.entropy(t);
        eprintln!(
            "t = {t}: <Omega> closed form {:.5}, S closed form {:.5}; leapfrog bias / se: {:.1e}, {:.1e}",
            g.mean_omega(t),
            g.entropy(t),
            bias_om.abs() / om.std_error,
            bias_s.abs() / s.std_error
        );
        assert!(bias_om.abs() < BIAS_FRACTION * om.std_error);
        assert!(bias_s.abs() < BIAS_FRACTION * s.std_error);
        show(gate.check_equal(&om, g.mean_omega(t))).assert_pass();
        show(gate.check_equal(&s, g.entropy(t))).assert_pass();
        // Negative control: without the Lambda term.
        show(gate.check_equal(&om, g.mean_omega(t) - GAMMA)).assert_fail();
    }
}

/// Claim 1: IFT <e^{-int_0^t Omega}> = 1 (Eq. (15)), gated as -ln<e^{-int Omega}> = 0 with the
/// delta-method error of `ExpAverage` (no error bar, hence Inconclusive, when the Hill tail index
/// of the weights is <= 2). The closed form gives the tail index alpha(t) of the weights and
/// t* (alpha(t*) = 2): canonical t* = 0.7235, non-equilibrium t* = 0.1647. Gated (must Pass)
/// at times with alpha(t) >= 2.5; at times with alpha(t) <= 1.35 the harness must say
/// Inconclusive (not Pass). Negative control: the same weights without the Lambda term
/// (int Omega + int Lambda = I(t) - I(0), i.e. weights e^{-Delta I}) are rejected at the
/// first pass time.
#[rstest]
#[case::canonical(canonical(), 21, &[0.1, 0.25, 0.5], &[2.0, 3.0], 0.7235)]
#[case::nonequilibrium(nonequilibrium(), 22, &[0.05, 0.1], &[1.0, 2.0], 0.1647)]
fn ift_gated_below_t_star_inconclusive_beyond(
    #[case] start: GaussianStart,
    #[case] seed: u64,
    #[case] pass_times: &[f64],
    #[case] inconclusive_times: &[f64],
    #[case] t_star_expected: f64,
) {
    let g = DampedGaussian::new(&damped(), &start);
    let t_star = g.infinite_variance_time(20.0).unwrap();
    eprintln!("t* = {t_star:.6}");
    assert!((t_star - t_star_expected).abs() < 1e-4);
    let times: Vec<f64> = pass_times
        .iter()
        .chain(inconclusive_times)
        .copied()
        .collect();
    let ens = damped_ensemble(start, seed, &times);
    let gate = Gate::new("IFT -ln<e^{-int Omega}> = 0", ALPHA);
    for (k, &t) in times.iter().enumerate() {
        let avg = ift(&ens.integral[k]);
        eprintln!(
            "t = {t}: closed-form tail index {:.3}; {avg}",
            g.tail_index(t)
        );
        let v = show(gate.check_equal(&avg.free_energy_estimate(), 0.0));
        if pass_times.contains(&t) {
            assert!(t < t_star && g.tail_index(t) >= 2.5);
            v.assert_pass();
        } else {
            assert!(t > t_star && g.tail_index(t) <= 1.35);
            assert!(v.is_inconclusive(), "beyond t* must be Inconclusive:\n{v}");
        }
    }
    // Negative control: drop the Lambda term (weights e^{-(int Omega + int Lambda)}).
    let t = pass_times[0];
    let wrong: Vec<f64> = ens.integral[0].iter().map(|x| x - GAMMA * t).collect();
    show(gate.check_equal(&ift(&wrong).free_energy_estimate(), 0.0)).assert_fail();
}

/// Claim 1: omega(t) = <Omega(t) e^{-int_0^t Omega}> = 0 (the time derivative of (15); the
/// corrected sign of Eq. (19)), from the canonical start at t = 0.1, 0.25 (t* = 0.72; at
/// t = 0.5, closed-form tail index 2.58, the Hill index of the products is measured 1.93 and
/// the gate is Inconclusive, so the check stays at shorter times). Estimator: mean of the
/// products with the standard error of that mean (`stats::summary::Moments`); Inconclusive
/// when the Hill index of the products is <= 2. Negative controls: (a) the printed form
/// <Omega e^{+int Omega}> is rejected as 0 (it equals d/dt <e^{+int Omega}> of the closed form,
/// which is gated and passes); (b) the decoupled form <Omega><e^{-int Omega}> (the corrected
/// text after (19); conservative error bound) is rejected as 0.
#[rstest]
#[case::canonical(31)]
fn omega_corrected_sign_is_zero_printed_sign_is_not(#[case] seed: u64) {
    let times = [0.1, 0.25];
    let ens = damped_ensemble(canonical(), seed, &times);
    let g = DampedGaussian::new(&damped(), &canonical());
    let gate = Gate::new("omega(t)", ALPHA);
    for (k, &t) in times.iter().enumerate() {
        let minus = omega_weighted(&ens.omega[k], &ens.integral[k], ExponentSign::Minus);
        let plus = omega_weighted(&ens.omega[k], &ens.integral[k], ExponentSign::Plus);
        let dec = decoupled_omega(&ens.omega[k], &ens.integral[k]);
        eprintln!(
            "t = {t}: closed forms: corrected {:.2e}, printed {:.5}, decoupled {:.5}",
            g.corrected_omega(t),
            g.printed_omega(t),
            g.mean_omega(t)
        );
        show(gate.check_equal(&minus, 0.0)).assert_pass();
        show(gate.check_equal(&plus, g.printed_omega(t))).assert_pass();
        show(gate.check_equal(&plus, 0.0)).assert_fail();
        show(gate.check_equal(&dec, 0.0)).assert_fail();
    }
}

/// Claim 2: the pointwise inequality (17) <Omega(t)> >= 0 is not a theorem. The closed form
/// for the x_std = 2, p_std = 0.5 start has <Omega(t)> < 0 on the intervals found and printed
/// here (scan 1e-3 plus bisection over t in [0, 8]: (1.40, 3.13) and (5.00, 5.80)); at t = 2 the
/// MC one-sided gate of the claim ">= 0" Fails (the harness detects <Omega> < 0), while the
/// claim "<= 0" passes. The integrated form S(t) = int_0^t <Omega> >= 0 (Jensen; = D_KL) holds:
/// closed form >= 0 on the whole grid, and the one-sided MC gate S >= 0 passes at every
/// recorded time, including those inside the negative intervals.
#[rstest]
#[case::nonequilibrium(nonequilibrium(), 41)]
fn pointwise_inequality_fails_integral_holds(#[case] start: GaussianStart, #[case] seed: u64) {
    let g = DampedGaussian::new(&damped(), &start);
    let mut intervals = Vec::new();
    let mut t = 0.001;
    let mut inside: Option<f64> = None;
    let mut min_s = f64::INFINITY;
    while t <= 8.0 {
        let neg = g.mean_omega(t) < 0.0;
        min_s = min_s.min(g.entropy(t));
        match (inside, neg) {
            (None, true) => inside = Some(t),
            (Some(a), false) => {
                intervals.push((a, t));
                inside = None;
            }
            _ => {}
        }
        t += 0.001;
    }
    eprintln!("<Omega(t)> < 0 on {intervals:.3?}; min over t of S(t) = {min_s:.3e}");
    assert!(!intervals.is_empty());
    assert!(min_s >= 0.0);
    let times = [1.0, 2.0, 2.5, 5.4];
    let ens = damped_ensemble(start, seed, &times);
    let gate = Gate::new("(17) <Omega(t)> >= 0", ALPHA);
    for (k, &t) in times.iter().enumerate() {
        let om = mean_omega(&ens.omega[k]);
        let s = entropy(&ens.integral[k]);
        eprintln!(
            "t = {t}: <Omega> closed form {:.4}, S closed form {:.4}",
            g.mean_omega(t),
            g.entropy(t)
        );
        show(gate.check_at_least(&s, 0.0)).assert_pass();
        if t == 2.0 {
            show(gate.check_at_least(&om, 0.0)).assert_fail();
            show(gate.check_at_most(&om, 0.0)).assert_pass();
        }
    }
}

/// Leapfrog step of the cubic-friction runs (forward).
const DT_CUBIC: f64 = 0.002;
/// Backward (conjugate) RK4 step cap, and the fraction of the local anti-friction time
/// 1/(3 gamma p^2) a step may take (RK4 local error ~ fraction^5 relative).
const DT_BACK: f64 = 0.002;
const BACK_STEP_FRACTION: f64 = 0.01;
/// Escape bound on |p| for the conjugate flow pdot = -x + gamma p^3 (see `has_past`).
const P_ESCAPE: f64 = 1e3;
/// Samples per side of the cubic-friction comparison.
const N_CUBIC: usize = 100_000;

type Cubic = Oscillator<CubicFriction, ConstantStiffness>;

fn cubic() -> Cubic {
    Oscillator {
        mass: 1.0,
        well: ConstantStiffness(1.0),
        friction: CubicFriction(GAMMA),
    }
}

/// Does `s` have a past of length t under the cubic-friction flow? Backward flow =
/// time reversal o conjugate (pdot = -x + gamma p^3) o time reversal, RK4 with steps
/// min(DT_BACK, BACK_STEP_FRACTION / (3 gamma p^2)). Escape detection: once |p| >= B = bound
/// with |x| < gamma B^3 / 2, d|p|/dt >= gamma |p|^3 / 2 as long as |x| stays there, which blows
/// up within 1/(gamma B^2) (4e-6 at B = 1e3) while x moves by at most ~ 2/(gamma B) (4e-3): the
/// flow provably reaches infinity almost at once.
fn has_past(s: &Phase1, t: f64, bound: f64) -> bool {
    let m = cubic();
    matches!(
        backward_history(
            &m,
            &mut Rk4,
            s,
            t,
            DT_BACK,
            |s| BACK_STEP_FRACTION / (3.0 * GAMMA * s.p * s.p),
            |s| s.p.abs() >= bound && s.x.abs() < 0.5 * GAMMA * bound.powi(3),
        ),
        History::Exists
    )
}

/// Claim 3 (docs/physics.md 3.5): with friction -gamma p^3 the forward map is not onto, and
/// <e^{-int_0^t Omega}> (canonical beta = 1, I = beta H) = Z_t/Z_0 = P(a rho_0 sample has a
/// backward history of length t) < 1.
///
/// Left side, forward. The plain estimator cannot decide: e^{-int Omega} = rho_0(Gamma_t) /
/// rho_t(Gamma_t) diverges at the edge of the image, whose points come from |p_0| -> infinity;
/// with e^{-int Lambda} ~ (2 gamma p_0^2 t)^{3/2} the tail is P(w > u) ~ 1/(u ln^{3/2} u), tail
/// index 1 at every t > 0, so its second moment is infinite and the harness must say
/// Inconclusive (asserted; Hill index printed). The gated estimator samples p_0 from a Cauchy
/// law (x_0 canonical) and reweights with ln(rho_0/q) (`ExpAverage::reweighted`): the pushed
/// forward proposal then dominates near the edge (q_t ~ p_0 there) and the weights are bounded
/// there. Forward flow: RK4 with steps min(DT_BACK, BACK_STEP_FRACTION / (3 gamma p^2))
/// (`integral_adaptive`), since a fixed step is unstable from a large p_0.
/// Right side, backward: fraction of independent rho_0 samples whose backward flow survives
/// (`has_past`; binomial error via `mean_estimate` of the 0/1 indicators). Robustness: the
/// survival verdicts with B = 1e4 and 1e5 equal those with 1e3 (first 2000 samples). (With
/// B = 1e2 they do not: a point whose conjugate flow passes |p| = 1e2 less than 1/(gamma B^2) =
/// 2e-4 before the end does have a past; at B = 1e3 that window is 2e-6, i.e. ~1e-6 of the
/// samples, far below the binomial error.)
/// Gate: difference = 0, errors added in quadrature (independent seeds). Negative control: the
/// claim "= 1" (Z conserved) fails at t = 1.
#[rstest]
#[case::cubic(51, 52)]
fn cubic_friction_ift_is_backward_survival(#[case] seed_fwd: u64, #[case] seed_back: u64) {
    let times = [0.25, 0.5, 1.0];
    let start = canonical();
    let record: Vec<usize> = times
        .iter()
        .map(|t| (t / DT_CUBIC).round() as usize)
        .collect();
    let plain = run_ensemble(
        &cubic(),
        &BetaH(BETA),
        Leapfrog::new,
        |r| start.sample(r),
        seed_fwd,
        N_CUBIC,
        DT_CUBIC,
        &record,
        &[],
    )
    .unwrap();
    let cauchy = Cauchy::new(0.0, 1.0).unwrap();
    let proposal: Vec<(Vec<f64>, f64)> = (0..N_CUBIC as u64)
        .into_par_iter()
        .map(|i| {
            let mut rng = sample_rng(seed_fwd + 1000, i);
            let x: f64 = StandardNormal.sample(&mut rng);
            let p: f64 = cauchy.sample(&mut rng);
            let log_p_over_q = -0.5 * p * p - 0.5 * (2.0 * std::f64::consts::PI).ln()
                + (std::f64::consts::PI * (1.0 + p * p)).ln();
            let w = integral_adaptive(
                &cubic(),
                &BetaH(BETA),
                &mut Rk4,
                &Phase1 { x, p },
                &times,
                DT_BACK,
                |s| BACK_STEP_FRACTION / (3.0 * GAMMA * s.p * s.p),
            )
            .unwrap();
            (w, log_p_over_q)
        })
        .collect();
    let log_r: Vec<f64> = proposal.iter().map(|(_, l)| *l).collect();
    let gate = Gate::new("<e^{-int Omega}> = P(past of length t)", ALPHA);
    for (k, &t) in times.iter().enumerate() {
        let plain_avg = ift(&plain.integral[k]);
        eprintln!("t = {t}: plain forward: {plain_avg}");
        let v = show(gate.check_equal(&exp_mean_estimate(&plain_avg), 1.0));
        assert!(
            v.is_inconclusive(),
            "plain estimator must be Inconclusive:\n{v}"
        );
        let x: Vec<f64> = proposal.iter().map(|(w, _)| w[k]).collect();
        let is_avg = ExpAverage::reweighted(&x, &log_r);
        eprintln!("    reweighted forward: {is_avg}");
        let left = exp_mean_estimate(&is_avg);
        let survive: Vec<f64> = (0..N_CUBIC as u64)
            .into_par_iter()
            .map(|i| {
                let s = start.sample(&mut sample_rng(seed_back, i));
                f64::from(u8::from(has_past(&s, t, P_ESCAPE)))
            })
            .collect();
        let right = mean_estimate(&survive);
        for bound in [1e4, 1e5] {
            let same = (0..2000u64).into_par_iter().all(|i| {
                let s = start.sample(&mut sample_rng(seed_back, i));
                has_past(&s, t, bound) == (survive[i as usize] == 1.0)
            });
            assert!(same, "survival depends on the escape bound {bound}");
        }
        eprintln!(
            "    forward <e^-int Omega> = {:.5} ± {:.5} (n_eff {:.0}); P(past) = {:.5} ± {:.5}",
            left.value, left.std_error, left.n_eff, right.value, right.std_error
        );
        let diff = Estimate::new(
            left.value - right.value,
            left.std_error.hypot(right.std_error),
            left.n_eff.min(right.n_eff),
        );
        show(gate.check_equal(&diff, 0.0)).assert_pass();
        if t == 1.0 {
            show(Gate::new("Z conserved: <e^{-int Omega}> = 1", ALPHA).check_equal(&left, 1.0))
                .assert_fail();
        }
    }
}

/// Ramp parameters of claim 4.
const K0: f64 = 1.0;
const K1: f64 = 4.0;
const RAMP: f64 = 2.0;
/// Step and samples of the Jarzynski runs.
const DT_RAMP: f64 = 0.005;
const N_RAMP: usize = 200_000;

fn ramp() -> StiffnessRamp {
    StiffnessRamp {
        k0: K0,
        k1: K1,
        duration: RAMP,
    }
}

/// Jarzynski ensemble: I = beta H(Gamma, k(t)); extra integrand: the work rate k'(t) x^2/2
/// (left and right limits of k' at the ramp ends included, so the trapezoid sees the step
/// function exactly on lattice points).
fn jarzynski_run<F: noneq::toy::Friction>(friction: F, seed: u64, t: f64) -> (Vec<f64>, Vec<f64>) {
    let model = Oscillator {
        mass: 1.0,
        well: ramp(),
        friction,
    };
    let start = GaussianStart::canonical(BETA, 1.0, K0);
    let rate = (K1 - K0) / RAMP;
    let work = move |s: &Phase1, t: f64| {
        if (0.0..=RAMP).contains(&t) {
            0.5 * rate * s.x * s.x
        } else {
            0.0
        }
    };
    let ens = run_ensemble(
        &model,
        &BetaH(BETA),
        Leapfrog::new,
        |r| start.sample(r),
        seed,
        N_RAMP,
        DT_RAMP,
        &[(t / DT_RAMP).round() as usize],
        &[&work],
    )
    .unwrap();
    let w: Vec<f64> = ens.extras[0][0].iter().map(|w| BETA * w).collect();
    (ens.integral[0].clone(), w)
}

/// Claim 4: Jarzynski (Eq. (23), App. B) for a stiffness ramp k 1 -> 4 over t = 2 from the
/// canonical start at k0 (beta = 1), I = beta H(Gamma, k(t)):
/// -ln <e^{-int Omega}> = beta Delta F = ln(k1/k0)/2 = ln 2, with int Omega =
/// beta [H(Gamma(t), k1) - H(Gamma(0), k0)] - int Lambda (dH/dt contains the work rate and the
/// dissipated power). Estimator: `ExpAverage` (delta-method error, Kish n_eff), 2e5 samples,
/// leapfrog DT_RAMP = 0.005 (bias O(dt^2) ~ 1e-5, far below the ~3e-3 error). Gated at t = 2
/// and t = 3 (after the ramp Z is constant). Plain work W = int k'(t) x^2/2: with gamma = 0,
/// -ln<e^{-beta W}> = ln 2 too (passes); with gamma = 0.1 it is not (negative control, Fails);
/// dropping the Lambda term (weights e^{-beta Delta H}) Fails whenever gamma > 0.
#[rstest]
#[case::hamiltonian(0.0, 61)]
#[case::damped(0.1, 62)]
fn jarzynski_stiffness_ramp(#[case] gamma: f64, #[case] seed: u64) {
    let delta_f = 0.5 * (K1 / K0).ln() / BETA;
    let gate = Gate::new("Jarzynski -ln<e^{-int Omega}> = beta Delta F", ALPHA);
    for t in [RAMP, 1.5 * RAMP] {
        let (omega, work) = if gamma == 0.0 {
            jarzynski_run(NoFriction, seed, t)
        } else {
            jarzynski_run(LinearFriction(gamma), seed, t)
        };
        let a = ift(&omega);
        let w = ift(&work);
        eprintln!("t = {t}, gamma = {gamma}: Omega: {a}\n    work: {w}");
        show(gate.check_equal(&a.free_energy_estimate(), delta_f)).assert_pass();
        let work_verdict = show(gate.check_equal(&w.free_energy_estimate(), delta_f));
        if gamma == 0.0 {
            work_verdict.assert_pass();
        } else {
            work_verdict.assert_fail();
            // Dropping the Lambda term: int Omega + int Lambda = beta Delta H.
            let dh: Vec<f64> = omega.iter().map(|x| x - gamma * t).collect();
            show(gate.check_equal(&ift(&dh).free_energy_estimate(), delta_f)).assert_fail();
        }
    }
}

/// Samples per side of the FT / BAR runs.
const N_FT: usize = 200_000;
/// Bin width of Omegabar_t in the FT histogram.
const FT_BIN: f64 = 0.02;

/// t Omegabar_t = int_0^t Omega_eq (I = beta H) from the canonical start, for `model`.
fn dissipation(model: &DampedOscillator, seed: u64, t: f64) -> Vec<f64> {
    let start = canonical();
    run_ensemble(
        model,
        &BetaH(BETA),
        Leapfrog::new,
        |r| start.sample(r),
        seed,
        N_FT,
        DT,
        &[steps(t)],
        &[],
    )
    .unwrap()
    .integral
    .swap_remove(0)
}

/// Claim 5: FT (Eq. (22) [conventional_FT], docs/physics.md 3.4) with the conjugate dynamics
/// (gamma -> -gamma) started canonical: ln P_fwd(Omegabar_t = A) / P_conj(Omegabar_t = -A) =
/// A t (Z conserved, intercept 0). Estimator: `ft_binomial_fit` (conditional binomial ML fit;
/// it negates the reverse samples itself, so the conjugate's Omegabar goes in as measured),
/// bins of FT_BIN with totals >= FT_MIN_BIN_COUNT; slope gated = t, intercept gated = 0.
/// Crooks/BAR: with forward work t Omegabar_fwd and reverse work t Omegabar_conj,
/// `stats::bar` gives Delta F = 0 (gated). Negative controls: the forward dynamics' own
/// histogram in place of the conjugate one (an independent forward run) gives a slope != t
/// (Fails; measured ~2.07 at t = 1, ~4.13 at t = 2); BAR with the Lambda term dropped from the
/// work (beta Delta H) gives Delta F = -gamma t != 0 (Fails). (BAR on forward vs forward is
/// no control: it returns 0 by symmetry.)
#[rstest]
#[case::t1(1.0, 71, 72, 73)]
#[case::t2(2.0, 74, 75, 76)]
fn fluctuation_theorem_with_conjugate_dynamics(
    #[case] t: f64,
    #[case] seed_fwd: u64,
    #[case] seed_conj: u64,
    #[case] seed_wrong: u64,
) {
    let model = damped();
    let fwd = dissipation(&model, seed_fwd, t);
    let conj = dissipation(&model.conjugate(), seed_conj, t);
    let fwd2 = dissipation(&model, seed_wrong, t);
    let mean = |v: &[f64]| v.iter().map(|x| x / t).collect::<Vec<f64>>();
    let (a_f, a_c, a_w) = (mean(&fwd), mean(&conj), mean(&fwd2));
    let fit = ft_binomial_fit(&a_f, &a_c, FT_BIN, FT_MIN_BIN_COUNT);
    eprintln!(
        "t = {t}: fit slope {:.4} ± {:.4}, intercept {:.4} ± {:.4}, chi2/dof {:.1}/{}",
        fit.slope, fit.slope_std_error, fit.intercept, fit.intercept_std_error, fit.chi2, fit.dof
    );
    let gate = Gate::new("FT", ALPHA);
    show(gate.check_equal(&fit.slope_estimate(), t)).assert_pass();
    show(gate.check_equal(&fit.intercept_estimate(), 0.0)).assert_pass();
    let b = bar(&fwd, &conj);
    eprintln!("BAR: {b:?}");
    show(Gate::new("BAR Delta F = 0", ALPHA).check_equal(&b.estimate(), 0.0)).assert_pass();
    // Negative controls: the forward process' own histogram.
    let wrong = ft_binomial_fit(&a_f, &a_w, FT_BIN, FT_MIN_BIN_COUNT);
    eprintln!(
        "forward vs forward: slope {:.4} ± {:.4}, intercept {:.4} ± {:.4}",
        wrong.slope, wrong.slope_std_error, wrong.intercept, wrong.intercept_std_error
    );
    show(gate.check_equal(&wrong.slope_estimate(), t)).assert_fail();
    // BAR with the plain energy change beta Delta H = int Omega + int Lambda as work (the
    // Lambda term dropped): Lambda = -gamma forward, +gamma conjugate, so the Crooks line
    // shifts and BAR returns -gamma t instead of 0.
    let dh_f: Vec<f64> = fwd.iter().map(|w| w - GAMMA * t).collect();
    let dh_c: Vec<f64> = conj.iter().map(|w| w + GAMMA * t).collect();
    let bw = bar(&dh_f, &dh_c);
    eprintln!("BAR without the Lambda term: {bw:?}");
    show(Gate::new("BAR Delta F = 0", ALPHA).check_equal(&bw.estimate(), 0.0)).assert_fail();
}

/// Measurement error and feedback protocol of claim 6.
const SIGMA_M: f64 = 3.0;
/// Feedback gain: the trap goes to the posterior mean E[x | y] = GAIN y,
/// GAIN = var x / (var x + SIGMA_M^2) (var x = 1/(beta k) = 1).
const GAIN: f64 = 1.0 / (1.0 + SIGMA_M * SIGMA_M);
const MOVE: f64 = 0.5;
const T_FEEDBACK: f64 = 1.0;
const GAMMA_FEEDBACK: f64 = 0.1;
const N_FEEDBACK: usize = 200_000;

/// ln N(v; mean, sd^2).
fn log_normal_pdf(v: f64, mean: f64, sd: f64) -> f64 {
    let z = (v - mean) / sd;
    -0.5 * z * z - sd.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
}

/// Claim 6 (paper App. C, Eq. [g-Jarzynski]): measurement and feedback. A damped trap
/// (m = k = 1, gamma = 0.1) starts canonical (beta = 1, x ~ N(0, 1)); at t = 0 the position is
/// measured, y = x + N(0, SIGMA_M^2), SIGMA_M = 3; the feedback moves the trap centre linearly
/// from 0 to the best estimate of the position, E[x | y] = GAIN y (GAIN = 0.1), over MOVE = 0.5
/// (`toy::CenterRamp`), and holds it until T_FEEDBACK = 1: the trap follows
/// the particle, so the work is negative on average (energy is extracted with the
/// information). Variance: for a sudden move the weights are e^{g x y - g^2 y^2/2} (times
/// e^{-mutual information}); their second moment is a Gaussian integral, finite only if a 2x2
/// form is negative definite. Moving the trap all the way to y (g = 1) makes it infinite for
/// every SIGMA_M, and so did SIGMA_M = 1-2 with g = 1 here (Hill index 1.2-1.3, gate
/// Inconclusive); with the posterior-mean gain and SIGMA_M = 3 both the weights with and
/// without the information term have a finite second moment (Hill index printed). Translating the well leaves Z unchanged: Delta F(y) = 0 for every y, the
/// e^{Delta F} factor is 1. I = beta H(Gamma, c(t)); the mutual information is
/// ln P(y|x)/P(y) = ln N(y; x, SIGMA_M^2) - ln N(y; 0, 1 + SIGMA_M^2) (Eq. [mutual]).
/// Claim: <<e^{-int Omega} e^{-mutual information}>> = 1, gated as -ln<...> = 0 with
/// `ExpAverage` (2e5 samples, leapfrog DT). Negative control: without the mutual-information
/// term, -ln<e^{-int Omega}> = 0 is rejected (feedback beats the plain IFT).
#[rstest]
#[case::feedback(81)]
fn generalized_jarzynski_with_feedback(#[case] seed: u64) {
    let start = canonical();
    let sd_y = (1.0 / BETA + SIGMA_M * SIGMA_M).sqrt();
    let n_steps = steps(T_FEEDBACK);
    let samples: Vec<(f64, f64)> = (0..N_FEEDBACK as u64)
        .into_par_iter()
        .map(|i| {
            let mut rng = sample_rng(seed, i);
            let s0 = start.sample(&mut rng);
            let noise: f64 = StandardNormal.sample(&mut rng);
            let y = s0.x + SIGMA_M * noise;
            let model = Oscillator {
                mass: 1.0,
                well: CenterRamp {
                    k: 1.0,
                    from: 0.0,
                    to: GAIN * y,
                    duration: MOVE,
                },
                friction: LinearFriction(GAMMA_FEEDBACK),
            };
            let path = trajectory(
                &model,
                &BetaH(BETA),
                &mut Leapfrog::new(),
                &s0,
                0.0,
                DT,
                &[n_steps],
                &[],
            )
            .unwrap();
            let info = log_normal_pdf(y, s0.x, SIGMA_M) - log_normal_pdf(y, 0.0, sd_y);
            (path.integral[0], info)
        })
        .collect();
    let with_info: Vec<f64> = samples.iter().map(|(w, i)| w + i).collect();
    let without: Vec<f64> = samples.iter().map(|(w, _)| *w).collect();
    let mean_info = samples.iter().map(|(_, i)| i).sum::<f64>() / samples.len() as f64;
    let (a, b) = (ift(&with_info), ift(&without));
    eprintln!(
        "<mutual information> = {mean_info:.4} (closed form {:.4})\n  with: {a}\n  without: {b}",
        0.5 * (1.0 + 1.0 / (BETA * SIGMA_M * SIGMA_M)).ln()
    );
    let gate = Gate::new("generalized Jarzynski", ALPHA);
    show(gate.check_equal(&a.free_energy_estimate(), 0.0)).assert_pass();
    show(gate.check_equal(&b.free_energy_estimate(), 0.0)).assert_fail();
}
