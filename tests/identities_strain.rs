//! Claim: the strain free energy ln Z(beta, s)/Z(beta, 0) of the paper's system (N = 18
//! elastic spheres, phi = 0.66, m = d = k = 1, beta = 250) is not zero, and two independent
//! static routes agree on it (docs/physics.md Sec. 3 items 1 and 6;
//! `noneq::identities::strain_free_energy` states the equations):
//!
//! (a) thermodynamic integration ln Z(s)/Z(0) = beta int_0^s <W>_{s'} ds' over a grid of
//!     fixed-tilt canonical ensembles, each of its own independent starts;
//! (b) the Born + fluctuation curvature at s = 0, c = beta^2 Var_0(U') - beta <U''>_0,
//!     ln Z(s)/Z(0) ~= c s^2 / 2.
//!
//! Sampling: every start is an independent Metropolis anneal (the `prepare` Metropolis of
//! [`SWEEPS`] sweeps, stream `sample_rng(seed, grid_stream(node, i))`), continued at beta for
//! [`CHAIN`] measurements [`SPACING`] sweeps apart; one record (chain averages) per start,
//! errors from the spread across starts, which contains the basin-to-basin variance.
//!
//! Sample sizes follow from the measured spreads (at these settings, from 400 starts):
//! one W per start has sd 0.084 (sd(beta W) ~ 21); the chain average over 26 values has
//! sd 0.0185 (sd(beta W) ~ 4.6), 20x less variance for 1.5x the cost (3000 instead of
//! 2000 sweeps), so the chains pay. The curvature has a per-start influence sd ~ 110.
//!
//! Within-chain vs across-start variance of W (s = 0, chains of 1000 sweeps after the
//! anneal, printed by `curvature_and_variance_split`): the variance within a chain and the
//! variance of one value per start agree within their ~10 % sampling error (5.96e-3 vs
//! 5.13e-3 in the 300-start CI ensemble, 5.9e-3 vs 7.0e-3 in a 400-start exploration).
//! The chain means, however, vary by 3.40e-4 (± 8 %; 3.44e-4 in the exploration) against
//! 2.3e-4 (2.5e-4 with the lag-40 correlation) from within-chain noise alone: each start
//! keeps a basin offset of <W> with variance ~ 1e-4, ~ 1.5 % of Var W, that does not
//! average out along its chain. One chain of 26 values thinned would quote an error ~ 14 %
//! too small; a long single chain far worse (at 1000 values the thermal part of the
//! variance of the mean is 6e-6, the basin part still ~ 1e-4: the naive error would be ~ 4x
//! too small). Within-chain thinning is not honest at this state; independent starts are.

use approx::assert_abs_diff_eq;
use noneq::ensemble::granular::{prepare, uniform_positions, MetropolisParams, Preparation};
use noneq::ensemble::sample_rng;
use noneq::granular::options::{Elastic, NoShear};
use noneq::granular::{paper, Configuration, Granular};
use noneq::identities::strain_free_energy::{
    affine_tilt, curvature, grid_stream, integrate_profile, mean_tilt_derivative, quadratic_ln_z,
    sample_start, sample_tilt, tilt_derivatives, tilt_profile, variance_split, ChainParams,
    StartRecord,
};
use noneq::stats::gate::{min_detectable_violation, Gate};
use noneq::stats::tolerances::DEFAULT_ALPHA;
use noneq::stats::Estimate;
use std::sync::OnceLock;
use std::time::Instant;

const N: usize = paper::N;
const BETA: f64 = paper::BETA;
/// Anneal of every start: the sweeps of tests/ensemble_canonical.rs (half the paper
/// scenes' 4000; the ignored reference test uses 4000).
const SWEEPS: u64 = 2000;
/// Sweeps of the paper scenes' starts (scenes/paper-fig1.json).
const SCENE_SWEEPS: u64 = 4000;
/// Measurements of W per start (the first at the prepared configuration).
const CHAIN: u64 = 26;
/// Sweeps between measurements: 2-3 tau_int of sigma_xy (14 sweeps,
/// tests/ensemble_canonical.rs), so the values are nearly independent (rho ~ 0.06).
const SPACING: u64 = 40;
/// Power at which detectable violations are quoted.
const POWER: f64 = 0.9;

/// Seeds, one per ensemble (each grid node uses its own streams within a seed).
const SEED_CURVATURE: u64 = 0x5EED_0001;
const SEED_TI: u64 = 0x5EED_0002;
const SEED_SYMMETRY: u64 = 0x5EED_0003;
const SEED_FD: u64 = 0x5EED_0004;
const SEED_PROFILE: u64 = 0x5EED_0005;
const SEED_REFERENCE: u64 = 0x5EED_0006;

/// Starts of the s = 0 ensemble of route (b). The curvature's per-start influence has sd
/// ~ 110, so 300 starts give se(c) ~ 6.5 (4 % of c ~ -160) and se(c s^2/2) = 0.012 at
/// s = 0.06; <W>_0 then has se 0.0185 / sqrt(300) = 0.0011.
const STARTS_CURVATURE: u64 = 300;
/// TI grid spacing and nodes 0, h, ..., 6h (s up to 0.06).
const TI_H: f64 = 0.01;
const TI_NODES: usize = 7;
/// Starts per TI node: the quadratic (Simpson) weights to s = 0.06 have
/// sqrt(sum a^2) = (h/3) sqrt(58) = 0.0254, so se(ln Z(0.06)) = 0.0254 * 4.6 / sqrt(n)
/// = 0.013 at n = 80 (0.007 at s = 0.02); 80 also clears MIN_N_EFF = 50 of the gate.
const STARTS_TI: u64 = 80;
/// The tilt of the symmetry gates: <W>_s ~ -0.03 there (clearly nonzero), so the control
/// <W>_s - <W>_{-s} ~ -0.06 with se 0.0185 sqrt(2/80) = 0.003 fails by ~ 20 se, while
/// the sums have a detectable violation of 4.6 se = 0.013.
const S_SYM: f64 = 0.05;
/// Starts per tilt of the symmetry gates (s = S_SYM is TI node 5 and reused).
const STARTS_SYM: u64 = 80;
/// Tilts at which the two routes are compared (s = gdot1 t, gdot1 = 0.2, t = 0.1, 0.2, 0.3).
const S_COMPARE: [f64; 3] = [0.02, 0.04, 0.06];

/// Finite-difference step of the deterministic U', U'' check.
const FD_H: f64 = 1e-3;

fn system() -> Granular<Elastic, NoShear> {
    paper::system(Elastic, NoShear)
}

fn chain(sweeps: u64) -> ChainParams {
    ChainParams {
        metropolis: MetropolisParams {
            sweeps,
            anneal_from_beta: 10.0,
            chain: None,
        },
        measurements: CHAIN,
        spacing: SPACING,
    }
}

fn timed<T>(label: &str, f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = f();
    eprintln!("{label}: {:.2} s", t.elapsed().as_secs_f64());
    out
}

/// The s = 0 ensemble of route (b), shared by the tests of this binary.
fn zero_tilt() -> &'static [StartRecord] {
    static SET: OnceLock<Vec<StartRecord>> = OnceLock::new();
    SET.get_or_init(|| {
        timed(&format!("{STARTS_CURVATURE} starts at s = 0"), || {
            sample_tilt(
                &system(),
                &chain(SWEEPS),
                BETA,
                0.0,
                SEED_CURVATURE,
                0,
                STARTS_CURVATURE,
            )
        })
    })
}

/// The TI grid 0, h, ..., 6h (independent of the s = 0 ensemble above: other seed).
fn ti_grid() -> &'static [Vec<StartRecord>] {
    static SET: OnceLock<Vec<Vec<StartRecord>>> = OnceLock::new();
    SET.get_or_init(|| {
        timed(&format!("TI grid, {TI_NODES} x {STARTS_TI} starts"), || {
            (0..TI_NODES)
                .map(|k| {
                    sample_tilt(
                        &system(),
                        &chain(SWEEPS),
                        BETA,
                        k as f64 * TI_H,
                        SEED_TI,
                        k,
                        STARTS_TI,
                    )
                })
                .collect()
        })
    })
}

fn ti_strains() -> Vec<f64> {
    (0..TI_NODES).map(|k| k as f64 * TI_H).collect()
}

fn sum(a: &Estimate, b: &Estimate, sign: f64) -> Estimate {
    Estimate::new(
        a.value + sign * b.value,
        a.std_error.hypot(b.std_error),
        a.n_eff.min(b.n_eff),
    )
}

fn report(label: &str, e: &Estimate) {
    eprintln!(
        "{label}: {:.5} ± {:.5} (detectable violation at alpha = {DEFAULT_ALPHA}, power {POWER}: {:.5})",
        e.value,
        e.std_error,
        min_detectable_violation(e.std_error, DEFAULT_ALPHA, POWER)
    );
}

/// `sample_start` reproduces `prepare` draw for draw: its first measurement is W of the
/// configuration `prepare` returns for the same (seed, index), bit for bit.
#[test]
fn sample_start_matches_prepare() {
    let sys = system();
    let ch = chain(200);
    let s = 0.3;
    let rec = sample_start(&sys, &ch, BETA, s, SEED_FD, 7);
    let c = prepare(
        &sys,
        &Preparation::Metropolis(ch.metropolis),
        BETA,
        s,
        &mut sample_rng(SEED_FD, 7),
    )
    .config;
    assert_eq!(
        rec.w_first.to_bits(),
        sys.phase_functions(&c).tilt_derivative.to_bits()
    );
}

/// Deterministic: U' and U'' of `tilt_derivatives` against central differences of U along
/// the affine tilt x_i -> x_i + h y_i (strain + h), at h = [`FD_H`]:
/// FD1 = (U(h) - U(-h)) / 2h, FD2 = (U(h) - 2 U(0) + U(-h)) / h^2.
///
/// Tolerance, derived. Per contact u = k (d - r)^2 / 2 and r(s)^2 is quadratic in s
/// (r^2 = (x + s y)^2 + y^2 + z^2), so u''' = -k d r''' and u'''' = -k d r''''. From
/// r r'' + r'^2 = y^2: |r'| <= |y|, 0 <= r'' <= y^2/r, r''' = -3 r' r''/r,
/// |r'''| <= 3 |y|^3 / r^2 <= 3 d, |r''''| <= 15 |y| <= 15 d (|y| <= r < d). Hence with n_c
/// contacts (a contact set constant on [-h, h], asserted: |r_ij - d| > h |y_ij| for every
/// pair) the truncation errors are <= h^2/6 * 3 k d^2 n_c and <= h^2/12 * 15 k d^2 n_c.
/// Round-off: each pair energy carries <= 32 eps k d max(L, d) (positions of size L
/// rounded, subtractions, the square), so |dU| <= n_c 32 eps k d L, which enters FD1 as
/// dU / h and FD2 as 4 dU / h^2. Also checked: U = phase_functions().potential and
/// U' = -W exactly up to rounding.
#[test]
fn tilt_derivatives_match_finite_differences() {
    let sys = system();
    let (k, d, l) = (sys.material.stiffness, sys.material.diameter, sys.length);
    let mut configs: Vec<(String, Configuration)> = [0.0, 0.3, 0.77]
        .iter()
        .enumerate()
        .map(|(i, &s)| {
            let c = prepare(
                &sys,
                &Preparation::Metropolis(MetropolisParams {
                    sweeps: 400,
                    anneal_from_beta: 10.0,
                    chain: None,
                }),
                BETA,
                s,
                &mut sample_rng(SEED_FD, i as u64),
            )
            .config;
            (format!("Metropolis start at s = {s}"), c)
        })
        .collect();
    // Uniform random positions: overlaps up to ~d, far from the canonical state.
    let mut rng = sample_rng(SEED_FD, 100);
    configs.push((
        "uniform random positions at s = 0.41".into(),
        Configuration {
            r: uniform_positions(&mut rng, N, l),
            p: vec![Default::default(); N],
            strain: 0.41,
        },
    ));
    let h = FD_H;
    for (label, c) in &configs {
        let le = sys.cell(c.strain);
        for i in 0..N {
            for j in 0..i {
                let rij = le.displacement(&c.r[i], &c.r[j]);
                assert!(
                    (rij.norm() - d).abs() > h * rij.y.abs(),
                    "{label}: pair ({i},{j}) may cross r = d within |ds| <= h; pick another seed"
                );
            }
        }
        let t = tilt_derivatives(&sys, c);
        let pf = sys.phase_functions(c);
        let u = |ds: f64| sys.phase_functions(&affine_tilt(c, ds)).potential;
        let (um, u0, up) = (u(-h), u(0.0), u(h));
        let nc = t.contacts as f64;
        let du = nc * 32.0 * f64::EPSILON * k * d * l.max(d);
        let tol1 = h * h / 6.0 * 3.0 * k * d * d * nc + du / h;
        let tol2 = h * h / 12.0 * 15.0 * k * d * d * nc + 4.0 * du / (h * h);
        let fd1 = (up - um) / (2.0 * h);
        let fd2 = (up - 2.0 * u0 + um) / (h * h);
        eprintln!(
            "{label}: n_c = {}, U' = {:.10} (FD {:.10}, |diff| {:.2e} <= {tol1:.2e}), U'' = {:.8} (FD {:.8}, |diff| {:.2e} <= {tol2:.2e})",
            t.contacts,
            t.first,
            fd1,
            (t.first - fd1).abs(),
            t.second,
            fd2,
            (t.second - fd2).abs()
        );
        assert!((t.energy - pf.potential).abs() <= du, "{label}: U");
        assert!(
            (t.first + pf.tilt_derivative).abs() <= du,
            "{label}: U' != -W"
        );
        assert!((t.first - fd1).abs() <= tol1, "{label}: U' vs FD");
        assert!((t.second - fd2).abs() <= tol2, "{label}: U'' vs FD");
    }
    // Negative control: the Born term without the r^2 of (x y / r)^2 = (n_x n_y r)^2 (the
    // first draft of tilt_derivatives) is off by far more than the tolerance.
    let c = &configs[0].1;
    let t = tilt_derivatives(&sys, c);
    let wrong: f64 = sys
        .contacts(c)
        .iter()
        .map(|ct| {
            let n = ct.geometry.normal;
            let r = d - ct.geometry.overlap;
            k * (n.x * n.y).powi(2) - k * ct.geometry.overlap * r * n.y * n.y * (1.0 - n.x * n.x)
        })
        .sum();
    let fd2 = (sys.phase_functions(&affine_tilt(c, h)).potential - 2.0 * t.energy
        + sys.phase_functions(&affine_tilt(c, -h)).potential)
        / (h * h);
    let tol2 = h * h / 12.0 * 15.0 * k * d * d * t.contacts as f64
        + 4.0 * t.contacts as f64 * 32.0 * f64::EPSILON * k * d * l / (h * h);
    eprintln!(
        "negative control: U'' without r^2 = {wrong:.6}, FD {fd2:.6}, |diff| {:.3e} > {tol2:.2e}",
        (wrong - fd2).abs()
    );
    assert!((wrong - fd2).abs() > tol2, "negative control passed");
}

/// The quadrature weights: the trapezoid rule is exact for linear <W>, the piecewise
/// quadratic rule for quadratic <W> at every node and for cubic <W> at even nodes
/// (Simpson); errors propagate as beta sqrt(sum a_j^2 se_j^2). Deterministic, tolerance
/// 1e-12 (round-off of sums of ~10 terms of size 1).
#[test]
fn quadrature_rules_are_exact_where_they_should_be() {
    let h = 0.1;
    let s: Vec<f64> = (0..8).map(|k| k as f64 * h).collect();
    let est = |f: &dyn Fn(f64) -> f64| -> Vec<Estimate> {
        s.iter().map(|&x| Estimate::new(f(x), 0.0, 100.0)).collect()
    };
    let tol = 1e-12;
    let lin = integrate_profile(&s, &est(&|x| 2.0 - 3.0 * x), 1.0);
    let quad = integrate_profile(&s, &est(&|x| 1.0 + x - 2.0 * x * x), 1.0);
    let cub = integrate_profile(&s, &est(&|x| x * x * x), 1.0);
    for (k, &x) in s.iter().enumerate() {
        assert_abs_diff_eq!(
            lin[k].trapezoid.value,
            (2.0 * x - 1.5 * x * x),
            epsilon = tol
        );
        assert_abs_diff_eq!(
            lin[k].quadratic.value,
            (2.0 * x - 1.5 * x * x),
            epsilon = tol
        );
        let exact = x + x * x / 2.0 - 2.0 * x * x * x / 3.0;
        assert!((quad[k].quadratic.value - exact).abs() < tol, "node {k}");
        if k % 2 == 0 {
            assert!(
                (cub[k].quadratic.value - x.powi(4) / 4.0).abs() < tol,
                "node {k}"
            );
        }
    }
    // Error propagation: se_j = 1 at every node, beta = 2: the trapezoid to node 2 has
    // weights (h/2, h, h/2), error 2 h sqrt(1/4 + 1 + 1/4).
    let ones: Vec<Estimate> = s.iter().map(|_| Estimate::new(0.0, 1.0, 100.0)).collect();
    let p = integrate_profile(&s, &ones, 2.0);
    assert_abs_diff_eq!(
        p[2].trapezoid.std_error,
        2.0 * h * 1.5f64.sqrt(),
        epsilon = tol
    );
    // Simpson to node 2: (h/3)(1, 4, 1).
    assert_abs_diff_eq!(
        p[2].quadratic.std_error,
        2.0 * h / 3.0 * 18f64.sqrt(),
        epsilon = tol
    );
}

/// Symmetries of <W>_s (estimator: mean over independent starts of the per-start chain
/// average; se = sd / sqrt(n) across starts; z-gates at alpha = DEFAULT_ALPHA):
///
/// - <W>_0 = 0 (reflection x -> -x maps tilt 0 onto itself and W onto -W); n = 300,
///   se ~ 0.0011, detectable violation ~ 0.005 (a sixth of <W>_{0.05}).
/// - <W>_{-s} + <W>_s = 0 (reflection maps s onto -s) and <W>_{1-s} + <W>_s = 0
///   (reflection and periodicity s ~ s + 1), at s = [`S_SYM`], n = 80 per tilt,
///   se of the sum ~ 0.003, detectable violation ~ 0.013.
/// - Negative control: <W>_s - <W>_{-s} = 0 (W even in s) must fail: <W>_{0.05} ~ -0.03,
///   the difference ~ -0.06 is ~ 20 se.
#[test]
fn tilt_derivative_symmetries() {
    let sys = system();
    let w0 = mean_tilt_derivative(zero_tilt());
    report("<W>_0", &w0);
    Gate::new("<W>_0 = 0", DEFAULT_ALPHA)
        .check_equal(&w0, 0.0)
        .assert_pass();
    let plus = mean_tilt_derivative(&ti_grid()[5]);
    assert!((5.0 * TI_H - S_SYM).abs() < 1e-12, "TI node 5 is S_SYM");
    let (minus, mirror) = timed(&format!("2 x {STARTS_SYM} starts at -s, 1 - s"), || {
        let f = |s: f64, k: usize| {
            mean_tilt_derivative(&sample_tilt(
                &sys,
                &chain(SWEEPS),
                BETA,
                s,
                SEED_SYMMETRY,
                k,
                STARTS_SYM,
            ))
        };
        (f(-S_SYM, 0), f(1.0 - S_SYM, 1))
    });
    report(&format!("<W>_{S_SYM}"), &plus);
    report(&format!("<W>_{}", -S_SYM), &minus);
    report(&format!("<W>_{}", 1.0 - S_SYM), &mirror);
    let anti = sum(&plus, &minus, 1.0);
    let periodic = sum(&plus, &mirror, 1.0);
    let even = sum(&plus, &minus, -1.0);
    for (name, e, pass) in [
        ("<W>_s + <W>_{-s} = 0", &anti, true),
        ("<W>_s + <W>_{1-s} = 0", &periodic, true),
        ("negative control: <W>_s - <W>_{-s} = 0", &even, false),
    ] {
        let v = Gate::new(name, DEFAULT_ALPHA).check_equal(e, 0.0);
        eprintln!("{v}");
        if pass {
            v.assert_pass();
        } else {
            v.assert_fail();
        }
    }
}

/// Route (b) alone: the curvature, its pieces, G, and the within-chain vs across-start
/// variance split (printed; see the module doc). Gate: the system has a static shear
/// modulus, c < 0 (one-sided claim c >= 0 must fail); c ~ -160 with se ~ 6.5 is ~ 25 se
/// from 0.
#[test]
fn curvature_and_variance_split() {
    let sys = system();
    let recs = zero_tilt();
    let c = curvature(recs, BETA, sys.volume());
    report("c = d2 ln Z/ds2 at 0", &c.total);
    report("  fluctuation beta^2 Var(U')", &c.fluctuation);
    report("  Born -beta <U''>", &c.born);
    report("G = -c/(beta V)", &c.shear_modulus);
    for s in S_COMPARE {
        report(&format!("c s^2/2 at s = {s}"), &quadratic_ln_z(&c.total, s));
    }
    let v = variance_split(recs);
    eprintln!(
        "Var W across starts (one value each) {:.3e}, within chains of {} sweeps {:.3e} (ratio {:.3}), of the chain means {:.3e} (within / {CHAIN} = {:.3e})",
        v.across_starts,
        (CHAIN - 1) * SPACING,
        v.within_chain,
        v.ratio(),
        v.of_chain_means,
        v.within_chain / CHAIN as f64
    );
    let verdict =
        Gate::new("no shear modulus: c >= 0", DEFAULT_ALPHA).check_at_least(&c.total, 0.0);
    eprintln!("{verdict}");
    verdict.assert_fail();
}

/// Route (a) against route (b) at s = 0.02, 0.04, 0.06.
///
/// Estimator: D(s) = TI(s) - c s^2/2, TI the piecewise-quadratic (Simpson at even nodes)
/// integral over the 7-node grid (h = 0.01, 80 starts per node, statistical error
/// propagated, quadrature error |Simpson - trapezoid| added in quadrature), c from the
/// independent s = 0 ensemble (300 starts). se(D) ~ 0.008, 0.012, 0.018 at the three
/// tilts; detectable violations 4.6 se ~ 0.04, 0.06, 0.08. Gate: D = 0 at alpha =
/// DEFAULT_ALPHA. The quadratic form neglects O(s^4): route (b) applied at each TI node
/// (column c(s) of the printout) drifts from -150 ± 13 at s = 0 to -100 ± 15 at s = 0.06,
/// i.e. c(s) ~ c + c4 s^2/2 with c4 ~ 3e4, so ln Z has a quartic term c4 s^4/24 ~ +0.016 at
/// s = 0.06 (~ 0.8 se; 0.003 at 0.04): a bias below the resolution of this gate, visible
/// as the positive D at the largest s. Negative controls that must fail: (i) Born only, c_B s^2/2 with c_B = -beta<U''>
/// ~ -540 instead of -160 (the non-affine relaxation is 70 % of the Born term), off by
/// 0.08, 0.30, 0.68 (~10-40 se); (ii) the paper's assumption Z_t = Z_0, ln Z(0.06)/Z(0) = 0,
/// off by ~ 0.29 ~ 20 se.
#[test]
fn thermodynamic_integration_matches_curvature() {
    let sys = system();
    let c = curvature(zero_tilt(), BETA, sys.volume());
    let w: Vec<Estimate> = ti_grid().iter().map(|r| mean_tilt_derivative(r)).collect();
    let profile = integrate_profile(&ti_strains(), &w, BETA);
    eprintln!(
        "   s      <W>_s              TI trapezoid        TI quadratic       quad.err   c s^2/2            c(s) (route b at s)"
    );
    for (p, recs) in profile.iter().zip(ti_grid()) {
        let q = quadratic_ln_z(&c.total, p.strain);
        let cs = curvature(recs, BETA, sys.volume()).total;
        eprintln!(
            "  {:.2}  {:+.5} ± {:.5}  {:+.4} ± {:.4}  {:+.4} ± {:.4}  {:.4}  {:+.4} ± {:.4}  {:+.1} ± {:.1}",
            p.strain,
            p.mean_w.value,
            p.mean_w.std_error,
            p.trapezoid.value,
            p.trapezoid.std_error,
            p.quadratic.value,
            p.quadratic.std_error,
            p.quadrature_error,
            q.value,
            q.std_error,
            cs.value,
            cs.std_error
        );
    }
    let mut verdicts = Vec::new();
    for s in S_COMPARE {
        let k = (s / TI_H).round() as usize;
        assert!((profile[k].strain - s).abs() < 1e-12);
        let ti = profile[k].ln_z();
        let d = sum(&ti, &quadratic_ln_z(&c.total, s), -1.0);
        let born = sum(&ti, &quadratic_ln_z(&c.born, s), -1.0);
        verdicts.push((
            Gate::new(format!("TI - c s^2/2 = 0 at s = {s}"), DEFAULT_ALPHA).check_equal(&d, 0.0),
            true,
        ));
        verdicts.push((
            Gate::new(
                format!("negative control, Born only: TI - c_B s^2/2 = 0 at s = {s}"),
                DEFAULT_ALPHA,
            )
            .check_equal(&born, 0.0),
            false,
        ));
    }
    let last = profile[TI_NODES - 1].ln_z();
    verdicts.push((
        Gate::new(
            "negative control, Z_t = Z_0: ln Z(0.06)/Z(0) = 0",
            DEFAULT_ALPHA,
        )
        .check_equal(&last, 0.0),
        false,
    ));
    for (v, _) in &verdicts {
        eprintln!("{v}");
    }
    for (v, pass) in &verdicts {
        if *pass {
            v.assert_pass();
        } else {
            v.assert_fail();
        }
    }
}

/// Full profile: <W>_s sampled independently on the whole period s in [0, 1] (h = 0.025,
/// 41 nodes, 200 starts each; the half [1/2, 1] is sampled, not filled in by the
/// antisymmetry, because with the antisymmetry imposed int_0^1 <W> = 0 holds by
/// construction). Gates: int_0^1 <W> ds = 0 (periodicity of Z; estimator the quadratic
/// rule over the 41 nodes with propagated error, se ~ 0.05 in ln Z units) and
/// <W>_{1/2} = 0 (the fixed point of s -> 1 - s). Prints the antisymmetrized profile
/// ln Z(s)/Z(0) on [0, 1/2] (<W>_s averaged with -<W>_{1-s}).
///
/// Measured (seed SEED_PROFILE, 102 s): beta int_0^1 <W> ds = -0.12 ± 0.10 (z = -1.2),
/// <W>_{1/2} = 0.0012 ± 0.0028. The profile is not small: ln Z(s)/Z(0) falls to a minimum
/// -1.08 ± 0.04 near s = 0.175, crosses 0 near s = 0.29 and reaches +0.98 ± 0.05 at
/// s = 1/2 (the tilted cell suits 18 spheres better than the cubic one).
#[test]
#[ignore = "full strain profile s in [0, 1]; ~2 minutes on 2 cores; run with: cargo test --release --test identities_strain -- --ignored"]
fn full_strain_profile() {
    const H: f64 = 0.025;
    const NODES: usize = 41;
    const STARTS: u64 = 200;
    let sys = system();
    let strains: Vec<f64> = (0..NODES).map(|k| k as f64 * H).collect();
    let (profile, _) = timed("full profile", || {
        tilt_profile(&sys, &chain(SWEEPS), BETA, &strains, SEED_PROFILE, STARTS)
    });
    let half = NODES / 2;
    let anti: Vec<Estimate> = (0..=half)
        .map(|k| {
            let a = &profile[k].mean_w;
            let b = &profile[NODES - 1 - k].mean_w;
            let m = sum(a, b, -1.0);
            Estimate::new(0.5 * m.value, 0.5 * m.std_error, m.n_eff)
        })
        .collect();
    let anti_profile = integrate_profile(&strains[..=half], &anti, BETA);
    eprintln!("   s     <W>_s (sampled)      -<W>_(1-s)          ln Z(s)/Z(0) (antisymmetrized, quadratic rule)");
    for k in 0..=half {
        let b = &profile[NODES - 1 - k].mean_w;
        let p = anti_profile[k].ln_z();
        eprintln!(
            "  {:.3}  {:+.5} ± {:.5}  {:+.5} ± {:.5}  {:+.4} ± {:.4}",
            strains[k],
            profile[k].mean_w.value,
            profile[k].mean_w.std_error,
            -b.value,
            b.std_error,
            p.value,
            p.std_error
        );
    }
    let total = profile[NODES - 1].ln_z();
    report("beta int_0^1 <W> ds", &total);
    let mid = &profile[half].mean_w;
    report("<W>_{1/2}", mid);
    let v1 =
        Gate::new("periodicity: beta int_0^1 <W> ds = 0", DEFAULT_ALPHA).check_equal(&total, 0.0);
    let v2 = Gate::new("<W>_{1/2} = 0", DEFAULT_ALPHA).check_equal(mid, 0.0);
    eprintln!("{v1}\n{v2}");
    v1.assert_pass();
    v2.assert_pass();
}

/// Reference values for the dynamic IFT gate, with starts as in the paper scenes
/// ([`SCENE_SWEEPS`] sweeps): both routes at s = 0.02, 0.04, 0.06 with ~2x smaller errors
/// than the CI test (1000 starts at s = 0; 300 per TI node). Gate as in
/// `thermodynamic_integration_matches_curvature`.
///
/// Measured (seed SEED_REFERENCE, 79 s): c = -166.2 ± 3.7 (fluctuation 373.0 ± 3.5, Born
/// -539.2 ± 0.9), G = 0.0466 ± 0.0010; ln Z(s)/Z(0) by TI -0.0374 ± 0.0042, -0.1321 ±
/// 0.0058, -0.2814 ± 0.0073 and by c s^2/2 -0.0332 ± 0.0007, -0.1330 ± 0.0029,
/// -0.2992 ± 0.0066 at s = 0.02, 0.04, 0.06 (z = -1.0, 0.1, 1.8).
#[test]
#[ignore = "reference ln Z(s)/Z(0) at 4000-sweep starts; ~1.5 minutes on 2 cores; run with: cargo test --release --test identities_strain -- --ignored"]
fn reference_values_for_scene_starts() {
    let sys = system();
    let ch = chain(SCENE_SWEEPS);
    let zero = timed("1000 starts at s = 0", || {
        sample_tilt(&sys, &ch, BETA, 0.0, SEED_REFERENCE, 1000, 1000)
    });
    let c = curvature(&zero, BETA, sys.volume());
    report("c", &c.total);
    report("  fluctuation", &c.fluctuation);
    report("  Born", &c.born);
    report("G", &c.shear_modulus);
    let v = variance_split(&zero);
    eprintln!(
        "variance split: across {:.3e}, within {:.3e}, ratio {:.3}, of chain means {:.3e}",
        v.across_starts,
        v.within_chain,
        v.ratio(),
        v.of_chain_means
    );
    let (profile, _) = timed("TI grid, 7 x 300 starts", || {
        tilt_profile(&sys, &ch, BETA, &ti_strains(), SEED_REFERENCE, 300)
    });
    let mut verdicts = Vec::new();
    for s in S_COMPARE {
        let k = (s / TI_H).round() as usize;
        let ti = profile[k].ln_z();
        let q = quadratic_ln_z(&c.total, s);
        report(&format!("TI ln Z({s})/Z(0)"), &ti);
        report(&format!("c s^2/2 at {s}"), &q);
        verdicts.push(
            Gate::new(format!("TI - c s^2/2 = 0 at s = {s}"), DEFAULT_ALPHA)
                .check_equal(&sum(&ti, &q, -1.0), 0.0),
        );
    }
    for v in &verdicts {
        eprintln!("{v}");
    }
    // Reuse of the stream layout: node k of the profile uses grid_stream(k, i), the s = 0
    // ensemble grid_stream(1000, i): disjoint.
    assert_ne!(grid_stream(0, 0), grid_stream(1000, 0));
    verdicts.iter().for_each(|v| v.assert_pass());
}
