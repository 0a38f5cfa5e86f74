//! Numerical stability, stress-tested (issue 9): where each integrator becomes unstable in
//! dt, large overlaps down to coincident centres, extreme shear rates, the hot
//! interpenetrating regime the paper's run heats into and long backward flows. Every
//! failure must stop the run naming the step, the particle and the cause, never end with
//! exit 0 and garbage. Figures: `cargo test --test stability -- --nocapture`.
//!
//! 1. Linear stability in dt (`linear_stability_threshold_is_the_documented_limit`). The
//!    one-step map of a linear flow is linear; its spectral radius rho(dt), from central
//!    differences of the map (exact up to round-off for an affine map), crosses 1 at the
//!    threshold. Measured by bisection: leapfrog 2/omega, RK4 2 sqrt(2)/omega for the
//!    undamped oscillator (omega^2 = k/m) and the leapfrog 2/omega for a head-on pair of
//!    spheres in contact (omega^2 = 2k/m, the reduced mass m/2): the limits the scene
//!    validation refuses (`noneq::limits`). Tolerance: rho is decided against 1 +
//!    RHO_SLACK. The central-difference round-off is ~ eps |x| / h ~ 1e-10, so rho - 1 =
//!    1e-6 is decided correctly, and near the threshold rho - 1 grows like sqrt(2 delta)
//!    (leapfrog, a double eigenvalue -1 splitting) or 2.5 delta (RK4: |R(iy)|^2 =
//!    1 - y^6/72 + y^8/576 has slope 5 at y = 2 sqrt 2): the threshold is resolved to 4e-7;
//!    THRESHOLD_TOLERANCE = 1e-5. Past the threshold the toy's run ends in a non-finite state
//!    and stops naming the step, particle 0 and the cause; at 0.99 of it 10^5 steps stay
//!    finite with the energy inside the leapfrog's shadow bound H(0) / (1 - (omega dt)^2/4)
//!    (the modified energy p^2/2m + (1 - (omega dt)^2/4) k x^2/2 is conserved exactly at
//!    lattice points). Negative controls: explicit Euler (rho = sqrt(1 + (omega dt)^2) > 1
//!    at every dt) has no threshold; the pair's threshold is not the one of the oscillator's
//!    omega (sqrt(k/m), the wrong reduced mass), 2 vs sqrt 2.
//! 2. The contact network (`contact_network_threshold`). At phi = 0.66 a particle has several
//!    contacts and the stiffest mode is faster than a pair's: omega_max, the square root of
//!    the largest eigenvalue of the mass-weighted Hessian of U at the start, is 2.20 and 2.27
//!    for the two starts against the pair's 1.41, so the linear limit of the network is
//!    2/omega_max = 0.88-0.91 (leapfrog), 1.25-1.28 (RK4), not the 1.41 / 2.0 the scene
//!    validation can know from k and m alone. Measured on the elastic unsheared paper system
//!    over 100 time units, the displacement guard checked every 10 steps (as at a scene's
//!    output times): at <= 0.5 of the network limit the run finishes and the leapfrog's
//!    energy error stays inside the shadow bound of the stiffest mode, (omega dt)^2/4 /
//!    (1 - (omega dt)^2/4) = 1/3 (measured 6-9 %); at >= 1.5 of it every run stops
//!    (`granular::MAX_STEP_DISPLACEMENT`) naming step, particle and cause, with the energy
//!    then >= 10 H(0) (control: what the stop keeps from being written). Between the two,
//!    printed, not gated: the leapfrog's energy error is 46-76 % at 0.75 and the runs stop
//!    from 0.9 of the limit on; RK4 damps the stiff modes numerically (energy -77 % at 0.5,
//!    -91 % to -99 % at 0.75-1.1 of its limit) and finishes without a stop up to 1.1, and
//!    stops from 1.3 on. The damping is an accuracy failure, not an instability; the
//!    work-precision measurement is its measure.
//! 3. Tiny separations (`tiny_separations_have_a_unit_normal`): the contact normal of centres
//!    1e-12 ... 1e-300 apart is their unit direction to 4 eps. A bug found here: below
//!    1.5e-154, r^2 is subnormal, so the normal was off by 3.6e-6 at 1e-160 and was zero below
//!    1.5e-162 (no force where k d is due). It is fixed in `granular::contact`. Coincident
//!    centres get a zero normal, a finite force (zero) and the energy k d^2/2. Control: the
//!    old formula fails the same check at 1e-160 and below. In a run, centres at positions of
//!    order L closer than ulp(L) ~ 4e-16 are coincident in double precision; the subnormal
//!    range is reached only near the cell's corner or through the public pair kernel.
//! 4. Pairs at such separations step finitely (`near_coincident_pairs_step_finitely`), with
//!    the leapfrog and RK4, dashpot on. Coincident centres keep their (unstable) equilibrium.
//!    Centres 1e-12 or 1e-170 apart are pushed out of contact along their own direction (to
//!    1e-9).
//! 5. The energy balance dH/dt = -2R - gdot V sigma_xy (Eq. (41)) under stress
//!    (`energy_balance_holds_under_stress`), as in tests/energy_balance.rs: D(dt) = H(T) - H(0)
//!    minus the trapezoid sum of `energy_rate`, over a window T = 2 from one state, for dt =
//!    0.003 / 2^j, j = 0..5. The states: the paper's run at t = 50 ... 200, heated from H =
//!    0.2 to 1700 (kT 0.07 -> 64, overlaps to 0.77 d); a shear rate 100x the paper's; phi =
//!    1.1 with springs 100x softer (overlaps to 0.88 d); the conjugate (backward) flow at the
//!    end of t0 = `PREPARED_START_T0_LIMIT`. Tolerance: D is the leapfrog's and the trapezoid
//!    rule's error, O(dt^2) on smooth stretches. But each contact event (the dashpot's jump
//!    zeta g_n at entry, the kink at r = d) adds a term O(dt) whose sign depends on where the
//!    event falls between lattice points. In the hot regime these terms dominate: D changes
//!    sign between halvings, and the per-halving order of tests/energy_balance.rs is
//!    meaningless (measured -0.2 ... 6.4). The gate uses the order between the three coarse
//!    and the three fine steps, log2(max|D| coarse / max|D| fine) / 3 (`group_order`). It
//!    must be >= GROUP_ORDER_MIN = 0.5: first order (the event terms) minus 0.5 for the
//!    scatter of the random-phase sums between the groups (a factor 2.8 over three halvings).
//!    Measured: 1.49-3.17. The claimed D at the finest dt is >= 1e3 times below the control's.
//!    Negative control: with the shear term dropped, the order is ~ 0 (< 0.3). Not resolved:
//!    a first-order error in the balance (order 1) would pass this gate.
//! 6. Extreme shear (`extreme_shear_is_stopped_at_the_first_output_time`): at gdot = 2000,
//!    gdot dt = 6, the streaming flow alone carries two touching particles 6 d past each other
//!    per step, while their peculiar speeds stay small at first (7.0, i.e. 0.02 d per step,
//!    at step 10). The displacement guard counted only peculiar motion, so such a run went on
//!    unresolved until the shear had heated it (in the exploration, a peculiar speed of 1000
//!    by t = 6, step 2000). A bug found here: the guard now adds |gdot| d dt / 2, and the run
//!    stops at the first output time (step 10) naming the shear. Control: gdot = 20 (gdot dt =
//!    0.06) runs. The guard is also checked at d = 2 (`the_shear_guard_scales_with_the_diameter`):
//!    at rest it stops exactly when |gdot| dt > 1.
//! 7. A backward flow that blows up (`backward_flow_blow_up_stops_the_run`): a t0 = 4 start at
//!    zeta = 5, whose conjugate (anti-dissipative) flow amplifies round-off by ~ e^{2 zeta z t0
//!    / m}, stops at step 614 (t = -2.16) with the backward flow's own error inside: its step
//!    600 (conjugate time 1.80 of 1.84), particle 2, and the cause (the particle moves 0.60 d
//!    per step, unresolved contacts). The path loop asks the information why I came out
//!    non-finite (`Information::failure`); before, the run stopped naming only `int_omega`.
//!    Control: paper-fig2 runs.
//! 8. A diverging implicit kick names a particle of the diverging contact
//!    (`a_diverging_kick_names_a_touching_particle`): in a dilute cell where only particles
//!    5 and 9 touch, dt zeta / m = 6 stops the step naming 5 or 9 (every other particle's
//!    change is exactly 0 after the first sweep). The kick tracks the particle only in its
//!    last allowed sweep; planted, not committed: tracking it in no sweep names particle 0
//!    and fails.
//! 9. A non-finite momentum stops an implicit kick at once, named as such
//!    (`a_non_finite_momentum_stops_the_implicit_kick`): NaN in p_x of a touching particle
//!    of the paper's state (the state's kick) or of the tangent carried along it (the
//!    tangent's kick) stops the step with "... met a non-finite momentum", naming the
//!    particle or a partner of it (the NaN reaches the partners through the contact forces
//!    before the kick sees it; the tangent's, three pair passes on, may name any particle of
//!    the network), not with "did not converge: dt zeta/m is too large" after
//!    50 sweeps. The adjoint's kick: tests/adjoint.rs. Control: the same step without the
//!    NaN. Planted, not committed: the former error, which did not look at the iterate
//!    ("did not converge in 50 sweeps: dt zeta/m is too large", the particle that changed
//!    most), fails both cases and the adjoint's. The stop at the first NaN change saves the
//!    other 49 sweeps; the state's NaN positions touch nothing, so there it does not change
//!    the particle named (planted: both cases still pass without it), while in the adjoint's
//!    kick, whose contact list is the forward path's, it keeps the NaN from spreading over
//!    the network (tests/adjoint.rs: without it a NaN planted at 2 names 0).

mod common;

use nalgebra::{DMatrix, Matrix3, Vector3};
use noneq::dynamics::{LeapfrogTangent, Model, PhasePoint};
use noneq::engine::dispatch::Observers;
use noneq::engine::path::{run_path, run_steps, EveryStep, FixedSteps};
use noneq::error::{RunError, SimError};
use noneq::granular::contact::{contact_geometry, elastic_force, pair_energy};
use noneq::granular::options::{Dashpot, Elastic, LinearDashpot, NoShear, Shear, Sheared};
use noneq::granular::phase_functions::PhaseFunctions;
use noneq::granular::{box_length, paper, Configuration, Granular, Material};
use noneq::identities::information::NoInformation;
use noneq::identities::prepared_start::PREPARED_START_T0_LIMIT;
use noneq::integrators::{Integrator, Leapfrog, Rk4};
use noneq::limits::{LEAPFROG_STABILITY, RK4_STABILITY};
use noneq::protocol::{Segment, Stretch};
use noneq::scene::Scene;
use noneq::shards::run_scene;
use noneq::toy::{DampedOscillator, Phase1};
use rstest::rstest;

/// rho(dt) > 1 + RHO_SLACK counts as unstable (derivation in the file doc, item 1).
const RHO_SLACK: f64 = 1e-6;
/// Accepted relative distance of the measured threshold from the documented limit.
const THRESHOLD_TOLERANCE: f64 = 1e-5;
/// Relative step of the central differences of the one-step map.
const FD_STEP: f64 = 1e-6;
/// A non-converging discrepancy has order ~ 0 (tests/energy_balance.rs).
const WRONG_ORDER_MAX: f64 = 0.3;
/// Smallest accepted order of the energy-balance discrepancy between the coarse and the fine
/// group of step sizes (`group_order`; derivation in the file doc, item 5).
const GROUP_ORDER_MIN: f64 = 0.5;
/// Length of the energy-balance window.
const WINDOW: f64 = 2.0;

/// Explicit Euler from the model's phase-space velocity: unstable for an undamped mode at
/// every dt (negative control of item 1).
struct ExplicitEuler;

impl<M: Model> Integrator<M> for ExplicitEuler {
    fn step(&mut self, model: &M, state: &mut M::State, t: f64, dt: f64) -> Result<(), SimError> {
        let mut v = state.clone();
        model.velocity(state, t, &mut v);
        state.axpy(dt, &v);
        model.wrap(state);
        Ok(())
    }
}

/// A direction in the flat coordinates (`PhasePoint::coordinates`): (index, weight) pairs.
type Direction = &'static [(usize, f64)];

/// Spectral radius of the one-step map `step` at `base` on the subspace spanned by
/// `directions` (invariant under the map), read back through `projections` (the dual
/// basis), by central differences.
fn spectral_radius<P: PhasePoint>(
    base: &P,
    directions: &[Direction],
    projections: &[Direction],
    step: impl Fn(&mut P),
) -> f64 {
    let x0 = base.coordinates();
    let n = directions.len();
    let mut jac = DMatrix::<f64>::zeros(n, n);
    for (col, dir) in directions.iter().enumerate() {
        let h = FD_STEP * dir.iter().map(|&(c, _)| x0[c].abs()).fold(1.0, f64::max);
        let image = |sign: f64| {
            let mut x = x0.clone();
            for &(c, w) in dir.iter() {
                x[c] += sign * h * w;
            }
            let mut s = base.clone();
            s.set_coordinates(&x);
            step(&mut s);
            s.coordinates()
        };
        let (plus, minus) = (image(1.0), image(-1.0));
        for (row, proj) in projections.iter().enumerate() {
            let dot = |y: &[f64]| proj.iter().map(|&(c, w)| w * y[c]).sum::<f64>();
            jac[(row, col)] = (dot(&plus) - dot(&minus)) / (2.0 * h);
        }
    }
    jac.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// The undamped oscillator, omega = 1.
fn oscillator() -> DampedOscillator {
    DampedOscillator::damped(1.0, 1.0, 0.0)
}

/// Two elastic spheres in contact head-on along x (r = 0.7 d), with the momenta that the
/// leapfrog's first half kick at step `dt` cancels, so the step's drift is zero and both of
/// its force evaluations lie inside the contact, where the map is affine.
fn head_on_pair(dt: f64) -> (Granular<Elastic, NoShear>, Configuration) {
    let model = Granular::new(2, 3.0, paper::MATERIAL);
    let overlap = 0.3;
    let kick = 0.5 * dt * paper::MATERIAL.stiffness * overlap;
    let s = Configuration {
        r: vec![Vector3::new(1.15, 1.5, 1.5), Vector3::new(1.85, 1.5, 1.5)],
        p: vec![Vector3::new(kick, 0.0, 0.0), Vector3::new(-kick, 0.0, 0.0)],
        strain: 0.0,
    };
    (model, s)
}

/// rho of one step of `kind` at dt for the named system.
fn rho(system: &str, kind: &str, dt: f64) -> f64 {
    match system {
        "oscillator" => {
            let m = oscillator();
            let base = Phase1 { x: 0.3, p: -0.2 };
            let step = |s: &mut Phase1| match kind {
                "leapfrog" => Leapfrog::<f64>::new().step(&m, s, 0.0, dt).unwrap(),
                "rk4" => Rk4.step(&m, s, 0.0, dt).unwrap(),
                _ => ExplicitEuler.step(&m, s, 0.0, dt).unwrap(),
            };
            let axes: [Direction; 2] = [&[(0, 1.0)], &[(1, 1.0)]];
            spectral_radius(&base, &axes, &axes, step)
        }
        _ => {
            let (m, base) = head_on_pair(dt);
            // The head-on relative motion (flat coordinates: x_0 = 0, x_1 = 3, p_x0 = 6,
            // p_x1 = 9): u = x_0 - x_1 and q = (p_x0 - p_x1)/2, an invariant subspace without
            // the free centre-of-mass drift (a Jordan block, whose eigenvalue 1 the
            // round-off would split by sqrt(eps / h)).
            let directions: [Direction; 2] = [&[(0, 0.5), (3, -0.5)], &[(6, 1.0), (9, -1.0)]];
            let projections: [Direction; 2] = [&[(0, 1.0), (3, -1.0)], &[(6, 0.5), (9, -0.5)]];
            spectral_radius(&base, &directions, &projections, |s: &mut Configuration| {
                Leapfrog::new().step(&m, s, 0.0, dt).unwrap()
            })
        }
    }
}

/// Smallest dt in [lo, hi] with rho > 1 + RHO_SLACK, by bisection, if rho(lo) is stable
/// and rho(hi) is not.
fn threshold(system: &str, kind: &str, lo: f64, hi: f64) -> Option<f64> {
    let unstable = |dt: f64| rho(system, kind, dt) > 1.0 + RHO_SLACK;
    if unstable(lo) || !unstable(hi) {
        return None;
    }
    let (mut a, mut b) = (lo, hi);
    while b - a > 1e-9 * b {
        let mid = 0.5 * (a + b);
        if unstable(mid) {
            b = mid;
        } else {
            a = mid;
        }
    }
    Some(b)
}

/// The one-step map's spectral radius crosses 1 at the documented linear stability limit
/// (leapfrog omega dt = 2, RK4 2 sqrt 2, a pair contact omega^2 = 2k/m); past it the run stops
/// naming the step, the particle and the cause (item 1).
#[rstest]
#[case::leapfrog_oscillator("oscillator", "leapfrog", LEAPFROG_STABILITY, 1.0)]
#[case::rk4_oscillator("oscillator", "rk4", RK4_STABILITY, 1.0)]
#[case::leapfrog_pair("pair", "leapfrog", LEAPFROG_STABILITY, 2.0f64.sqrt())]
fn linear_stability_threshold_is_the_documented_limit(
    #[case] system: &str,
    #[case] kind: &str,
    #[case] stability: f64,
    #[case] omega: f64,
) {
    let limit = stability / omega;
    // Stable on a grid below the limit, unstable above it (no second crossing).
    for f in [0.05, 0.2, 0.4, 0.6, 0.8, 0.95, 0.999] {
        let r = rho(system, kind, f * limit);
        assert!(
            r <= 1.0 + RHO_SLACK,
            "{kind} {system}: rho({f} limit) = {r}"
        );
    }
    for f in [1.001, 1.05, 1.2, 1.5, 2.0] {
        let r = rho(system, kind, f * limit);
        assert!(r > 1.0 + RHO_SLACK, "{kind} {system}: rho({f} limit) = {r}");
    }
    let measured = threshold(system, kind, 0.5 * limit, 2.0 * limit).expect("a threshold");
    eprintln!(
        "{kind} {system}: measured threshold omega dt = {:.9} (documented {stability:.9})",
        measured * omega
    );
    assert!((measured / limit - 1.0).abs() < THRESHOLD_TOLERANCE);
    if system == "pair" {
        // Control: the oscillator's omega^2 = k/m (reduced mass m instead of m/2).
        let wrong = stability / 1.0;
        assert!((measured / wrong - 1.0).abs() > 100.0 * THRESHOLD_TOLERANCE);
        return;
    }
    // Control: explicit Euler is unstable at every step.
    let euler = rho(system, "euler", 0.01 * limit);
    assert!(euler > 1.0 + RHO_SLACK, "explicit Euler rho = {euler}");
    assert!(threshold(system, "euler", 0.01 * limit, 2.0 * limit).is_none());
    // Past the limit the run ends in a non-finite state and stops naming it; below it stays
    // inside the shadow-energy bound.
    let m = oscillator();
    let start = Phase1 { x: 1.0, p: 0.3 };
    let run = |dt: f64| {
        let mut s = start;
        let mut high: f64 = 0.0;
        let r = match kind {
            "leapfrog" => run_steps(
                &m,
                &mut Leapfrog::<f64>::new(),
                &mut s,
                0.0,
                dt,
                100_000,
                |_, t, x| high = high.max(m.energy(x, t)),
            ),
            _ => run_steps(&m, &mut Rk4, &mut s, 0.0, dt, 100_000, |_, t, x| {
                high = high.max(m.energy(x, t))
            }),
        };
        (r, high)
    };
    match run(1.01 * limit).0 {
        Err(SimError::BlowUp {
            step,
            particle,
            cause,
            ..
        }) => {
            eprintln!(
                "  at 1.01 x the limit: stopped at step {step}, particle {particle}: {cause}"
            );
            assert!(step > 0 && particle == 0 && cause.contains("non-finite"));
        }
        other => panic!("{kind}: past the limit the run ended with {other:?}"),
    }
    let dt = 0.99 * limit;
    let (r, high) = run(dt);
    let w = omega * dt;
    let c = 1.0 - w * w / 4.0;
    let bound = match kind {
        "leapfrog" => (0.5 * start.p * start.p + c * 0.5 * start.x * start.x) / c,
        _ => m.energy(&start, 0.0),
    };
    eprintln!("  at 0.99 x the limit: {r:?}, highest energy {high:.4} (bound {bound:.4})");
    assert!(r.is_ok() && high <= bound * (1.0 + 1e-9));
}

/// omega_max: the square root of the largest eigenvalue of the mass-weighted Hessian of U
/// at `s` (a contact's block k [n n^T - ((d - r)/r) (1 - n n^T)]).
fn omega_max<D: Dashpot, S: Shear>(model: &Granular<D, S>, s: &Configuration) -> f64 {
    let n = model.n;
    let (k, d) = (model.stiffness(0.0), model.diameter());
    let mut h = DMatrix::<f64>::zeros(3 * n, 3 * n);
    for c in model.contacts(s) {
        let nn = c.geometry.normal * c.geometry.normal.transpose();
        let r = d - c.geometry.overlap;
        let block: Matrix3<f64> = k * (nn - (d - r) / r * (Matrix3::identity() - nn));
        for (a, b, sign) in [
            (c.i, c.i, 1.0),
            (c.j, c.j, 1.0),
            (c.i, c.j, -1.0),
            (c.j, c.i, -1.0),
        ] {
            for x in 0..3 {
                for y in 0..3 {
                    h[(3 * a + x, 3 * b + y)] += sign * block[(x, y)];
                }
            }
        }
    }
    let top = nalgebra::SymmetricEigen::new(h / model.mass())
        .eigenvalues
        .max();
    top.sqrt()
}

/// Run `model` from `start` for `t_end` in stretches of `every` steps (the displacement guard
/// runs at each stretch end, as at a scene's output times); returns the outcome and the
/// largest |H - H(0)| / H(0) seen.
fn run_checked<M: Model + Clone, I: Integrator<M>>(
    model: &M,
    integrator: &mut I,
    start: &M::State,
    dt: f64,
    t_end: f64,
    every: u64,
) -> (Result<u64, SimError>, f64) {
    let stretches = ((t_end / dt) as u64 / every) as usize;
    let segments = [Segment {
        gdot: f64::NAN,
        stretches: (0..stretches)
            .map(|i| Stretch {
                start: (i as u64 * every) as f64 * dt,
                steps: every,
                dt,
            })
            .collect(),
    }];
    let h0 = model.energy(start, 0.0);
    let mut worst: f64 = 0.0;
    let mut s = start.clone();
    let r = run_path(
        |_| model.clone(),
        integrator,
        &NoInformation,
        &FixedSteps,
        &segments,
        &mut s,
        &mut EveryStep(|_, t, x: &M::State| {
            worst = worst.max(((model.energy(x, t) - h0) / h0).abs())
        }),
    );
    (r, worst)
}

/// The paper's contact network becomes unstable near 2/omega_max of its Hessian, below the pair
/// limit; below half of it runs finish inside the shadow-energy bound, past 1.5 times it every
/// run stops naming step, particle and cause (item 2).
#[rstest]
#[case::leapfrog("leapfrog", LEAPFROG_STABILITY)]
#[case::rk4("rk4", RK4_STABILITY)]
fn contact_network_threshold(#[case] kind: &str, #[case] stability: f64) {
    let model = paper::system(Elastic, NoShear);
    for seed in 0..2 {
        let start = common::paper_canonical(7, seed);
        let w = omega_max(&model, &start);
        let limit = stability / w;
        eprintln!(
            "{kind} start {seed}: omega_max = {w:.4} (pair: {:.4}); network limit dt = {limit:.4}",
            2f64.sqrt()
        );
        for f in [0.25, 0.5, 0.75, 0.9, 1.0, 1.1, 1.3, 1.5, 2.0] {
            let dt = f * limit;
            let (r, worst) = match kind {
                "leapfrog" => run_checked(&model, &mut Leapfrog::new(), &start, dt, 100.0, 10),
                _ => run_checked(&model, &mut Rk4, &start, dt, 100.0, 10),
            };
            let outcome = match &r {
                Ok(_) => "finished".to_string(),
                Err(e) => e.to_string(),
            };
            eprintln!("  {f:.2} x limit (dt = {dt:.4}): max |dH|/H0 = {worst:.3e}; {outcome}");
            if f <= 0.5 {
                let x = w * dt;
                let shadow = (x * x / 4.0) / (1.0 - x * x / 4.0);
                assert!(r.is_ok(), "{kind}: stopped below the limit: {outcome}");
                if kind == "leapfrog" {
                    assert!(
                        worst <= shadow,
                        "energy error {worst} > shadow bound {shadow}"
                    );
                }
            }
            if f >= 1.5 {
                match r {
                    Err(SimError::BlowUp { step, cause, .. }) => {
                        assert!(step > 0 && cause.contains("diameters"), "{cause}");
                        assert!(worst >= 9.0, "stopped at a healthy state: dH/H0 = {worst}");
                    }
                    other => panic!("{kind}: {f} x the network limit ended with {other:?}"),
                }
            }
        }
    }
}

/// The unit direction of the tiny-separation cases.
const DIRECTION: Vector3<f64> = Vector3::new(0.48, 0.6, 0.64);

/// The contact normal of centres 1e-12 ... 1e-300 apart is their unit direction and the force k
/// (d - r) along it; coincident centres get a zero normal and finite force and energy (item 3).
#[rstest]
#[case::picometre(1e-12)]
#[case::e100(1e-100)]
#[case::e154(1e-154)]
#[case::subnormal_square(1e-160)]
#[case::square_underflows(1e-170)]
#[case::e250(1e-250)]
#[case::e300(1e-300)]
#[case::coincident(0.0)]
fn tiny_separations_have_a_unit_normal(#[case] separation: f64) {
    let d = paper::MATERIAL.diameter;
    let k = paper::MATERIAL.stiffness;
    let rij = DIRECTION * separation;
    let c = contact_geometry(&rij, d).expect("in contact");
    let f = elastic_force(&c, k);
    let energy = 0.5 * k * (d - separation).powi(2);
    assert!(f.iter().all(|x| x.is_finite()));
    assert!((pair_energy(&c, k) - energy).abs() <= 4.0 * f64::EPSILON);
    if separation == 0.0 {
        assert_eq!(c.normal, Vector3::zeros());
        return;
    }
    let off = (c.normal - DIRECTION).amax();
    assert!(
        off <= 4.0 * f64::EPSILON,
        "normal off by {off} at {separation:e}"
    );
    assert!((f - k * (d - separation) * DIRECTION).amax() <= 8.0 * f64::EPSILON);
    // Control: the formula before the fix, rij / sqrt(r^2) with a zero normal at r^2 = 0.
    let r2 = rij.norm_squared();
    let old = if r2 > 0.0 {
        rij * (1.0 / r2.sqrt())
    } else {
        Vector3::zeros()
    };
    let old_off = (old - DIRECTION).amax();
    eprintln!("separation {separation:e}: normal off by {off:.1e} (old formula {old_off:.1e})");
    if separation <= 1e-160 {
        assert!(
            old_off > 1e3 * 4.0 * f64::EPSILON,
            "the control does not fail"
        );
    }
}

/// Pairs at separations 0, 1e-170 and 1e-12 step finitely with both integrators and separate
/// along their own direction (item 4).
#[rstest]
#[case::coincident(0.0)]
#[case::square_underflows(1e-170)]
#[case::picometre(1e-12)]
fn near_coincident_pairs_step_finitely(#[case] separation: f64) {
    // At the corner of the cell, where positions resolve such separations (near r ~ L two
    // centres closer than ulp(L) ~ 4e-16 are coincident in double precision). Unsheared, so
    // that the pair separates along its own direction.
    let model =
        Granular::new(2, 4.0, paper::MATERIAL).with_dashpot(LinearDashpot { zeta: paper::ZETA });
    let start = Configuration {
        r: vec![DIRECTION * separation, Vector3::zeros()],
        p: vec![Vector3::zeros(), Vector3::zeros()],
        strain: 0.0,
    };
    for kind in ["leapfrog", "rk4"] {
        let mut s = start.clone();
        let r = match kind {
            "leapfrog" => run_steps(
                &model,
                &mut Leapfrog::new(),
                &mut s,
                0.0,
                0.003,
                450,
                |_, _, _| {},
            ),
            _ => run_steps(&model, &mut Rk4, &mut s, 0.0, 0.003, 450, |_, _, _| {}),
        };
        assert!(r.is_ok(), "{kind} at {separation:e}: {r:?}");
        let sep = model.cell(s.strain).displacement(&s.r[0], &s.r[1]);
        let off = (sep.normalize() - DIRECTION).amax();
        eprintln!(
            "{kind} at {separation:e}: after 1.35 time units r = {:.4}, direction off by {off:.1e}",
            sep.norm()
        );
        if separation == 0.0 {
            // Zero normal, no force: the (unstable) coincident equilibrium is kept.
            assert_eq!(sep.norm(), 0.0);
        } else {
            // Pushed apart along their direction by k d (out of contact in ~ pi/2 omega).
            assert!(
                sep.norm() >= paper::MATERIAL.diameter,
                "{kind}: r = {}",
                sep.norm()
            );
            assert!(off < 1e-9, "{kind}: direction off by {off}");
        }
    }
}

/// D(dt) = H(T) - H(0) - trapezoid sum of the claimed rate, and the same with the shear
/// term dropped, over a window `window` from `start`.
fn balance<D: Dashpot, S: Shear>(
    model: &Granular<D, S>,
    start: &Configuration,
    window: f64,
    dt: f64,
) -> [f64; 2] {
    let rates = |f: &PhaseFunctions| [f.energy_rate(), -2.0 * f.rayleigh];
    let mut integral = [0.0; 2];
    let mut prev: Option<[f64; 2]> = None;
    let mut s = start.clone();
    let steps = (window / dt).round() as u64;
    run_steps(
        model,
        &mut Leapfrog::new(),
        &mut s,
        0.0,
        dt,
        steps,
        |_, _, x| {
            let now = rates(&model.phase_functions(x));
            if let Some(p) = prev {
                for k in 0..2 {
                    integral[k] += 0.5 * dt * (p[k] + now[k]);
                }
            }
            prev = Some(now);
        },
    )
    .expect("a resolved window");
    let dh = model.energy(&s, 0.0) - model.energy(start, 0.0);
    integral.map(|i| dh - i)
}

/// `s` advanced by `model` over `t` at the paper's dt with the leapfrog.
fn advance(model: &Granular<LinearDashpot, Sheared>, s: &mut Configuration, t: f64) {
    let steps = (t / paper::DT).round() as u64;
    run_steps(
        model,
        &mut Leapfrog::new(),
        s,
        0.0,
        paper::DT,
        steps,
        |_, _, _| {},
    )
    .expect("the run is resolved");
}

/// The paper's sheared system run from a canonical start to `t` at the paper's dt.
fn paper_hot_state(t: f64) -> Configuration {
    let model = paper::system(
        LinearDashpot { zeta: paper::ZETA },
        Sheared { gdot: paper::GDOT1 },
    );
    let mut s = common::paper_canonical(7, 0);
    advance(&model, &mut s, t);
    s
}

/// A stressed state and the dynamics to check the balance with.
fn stressed(case: &str) -> (Granular<LinearDashpot, Sheared>, Configuration) {
    let paper_model = |gdot| paper::system(LinearDashpot { zeta: paper::ZETA }, Sheared { gdot });
    match case {
        "hot50" => (paper_model(paper::GDOT1), paper_hot_state(50.0)),
        "hot100" => (paper_model(paper::GDOT1), paper_hot_state(100.0)),
        "hot150" => (paper_model(paper::GDOT1), paper_hot_state(150.0)),
        "hot200" => (paper_model(paper::GDOT1), paper_hot_state(200.0)),
        "shear100x" => (
            paper_model(100.0 * paper::GDOT1),
            common::paper_canonical(7, 1),
        ),
        "soft_dense" => {
            let material = Material {
                stiffness: 0.01,
                ..paper::MATERIAL
            };
            let model = Granular::new(18, box_length(18, 1.1, 1.0), material)
                .with_dashpot(LinearDashpot { zeta: paper::ZETA })
                .with_shear(Sheared { gdot: paper::GDOT1 });
            let mut rng = common::rng(5);
            let s = common::random_configuration(&model, common::TEMPERATURE_PAPER, &mut rng);
            (model, s)
        }
        _ => {
            // The backward flow of a t0 > 0 start: the conjugate of the first dynamics from
            // the flipped state, run over the longest t0 the scenes accept.
            let conj = paper_model(paper::GDOT0).conjugate();
            let mut s = conj.time_reversal(&common::paper_canonical(7, 2));
            advance(&conj, &mut s, PREPARED_START_T0_LIMIT);
            (conj, s)
        }
    }
}

/// dH/dt = -2R - gdot V sigma_xy (Eq. (41)) holds in the hot interpenetrating regime, at 100x
/// the paper's shear rate, at phi = 1.1 with soft springs and at the end of a backward flow
/// over t0 = 46: the discrepancy converges with dt (item 5).
#[rstest]
#[case::hot_t50("hot50")]
#[case::hot_t100("hot100")]
#[case::hot_t150("hot150")]
#[case::hot_t200("hot200")]
#[case::shear_100x("shear100x")]
#[case::soft_dense("soft_dense")]
#[case::backward_at_t0_limit("backward")]
fn energy_balance_holds_under_stress(#[case] case: &str) {
    let (model, start) = stressed(case);
    let pf = model.phase_functions(&start);
    let deepest = model
        .contacts(&start)
        .iter()
        .map(|c| c.geometry.overlap)
        .fold(0.0, f64::max);
    let d: Vec<[f64; 2]> = (0..6)
        .map(|j| balance(&model, &start, WINDOW, paper::DT / f64::from(1u32 << j)))
        .collect();
    let claimed: Vec<f64> = d.iter().map(|x| x[0]).collect();
    let dropped: Vec<f64> = d.iter().map(|x| x[1]).collect();
    let (p, pd) = (group_order(&claimed), group_order(&dropped));
    eprintln!(
        "{case}: H = {:.4e}, kT = {:.3e}, deepest overlap {deepest:.3} d; D {} group order {p:.3}; shear term dropped: D {} group order {pd:.3}",
        pf.energy(),
        pf.kinetic_temperature,
        common::sci(&claimed),
        common::sci(&dropped)
    );
    assert!(
        p >= GROUP_ORDER_MIN,
        "{case}: D does not converge (order {p})"
    );
    assert!(
        pd.abs() < WRONG_ORDER_MAX,
        "{case}: the wrong balance converges ({pd})"
    );
    assert!(
        dropped[5].abs() > 1e3 * claimed[5].abs(),
        "{case}: the control is not separated from the claim"
    );
}

/// The order of convergence between the three coarsest and the three finest of six
/// halvings: log2(max |D| over dt_0..dt_2 / max |D| over dt_3..dt_5) / 3.
fn group_order(d: &[f64]) -> f64 {
    let max = |x: &[f64]| x.iter().map(|v| v.abs()).fold(0.0, f64::max);
    (max(&d[..3]) / max(&d[3..])).log2() / 3.0
}

const FIG1: &str = include_str!("../scenes/paper-fig1.json");
const FIG2: &str = include_str!("../scenes/paper-fig2.json");

/// The scene `base` with the text edits applied, one sample.
fn edited(base: &str, edits: &[(&str, &str)]) -> Scene {
    let text = edits.iter().fold(base.to_string(), |t, (from, to)| {
        assert!(t.contains(from), "fixture lacks {from}");
        t.replacen(from, to, 1)
    });
    let mut scene = Scene::from_json(&text).expect("valid scene");
    scene.samples = 1;
    scene
}

/// At gdot dt = 6 the run stops at the first output time naming the shear; 100x the paper's
/// rate runs (item 6).
#[test]
fn extreme_shear_is_stopped_at_the_first_output_time() {
    let scene = edited(FIG1, &[("\"gdot1\": 0.2", "\"gdot1\": 2000.0")]);
    match run_scene(&scene, &Observers::NONE) {
        Err(RunError::Sim {
            error: SimError::BlowUp { step, cause, .. },
            ..
        }) => {
            eprintln!("gdot = 2000: stopped at step {step}: {cause}");
            assert!(step == 10 && cause.contains("shear"), "{cause}");
        }
        Err(e) => panic!("expected a blow-up, got {e}"),
        Ok(_) => panic!("gdot = 2000 (gdot dt = 6) ran to the end"),
    }
    // Control: 100x the paper's rate is resolved and runs.
    let scene = edited(FIG1, &[("\"gdot1\": 0.2", "\"gdot1\": 20.0")]);
    run_scene(&scene, &Observers::NONE).expect("gdot = 20 runs");
}

/// A t0 > 0 start whose backward flow blows up stops the run naming the path's step and the
/// backward flow's own step, particle and cause (item 7).
#[test]
fn backward_flow_blow_up_stops_the_run() {
    let short = [("\"duration\": 5.0", "\"duration\": 0.3")];
    let scene = edited(
        FIG2,
        &[
            short[0],
            ("\"zeta\": 0.00045", "\"zeta\": 5.0"),
            ("\"t0\": 1.0", "\"t0\": 4.0"),
        ],
    );
    match run_scene(&scene, &Observers::NONE) {
        Err(RunError::Sim {
            error: SimError::BlowUp { cause, .. },
            ..
        }) => {
            eprintln!("backward flow over t0 = 4 at zeta = 5: {cause}");
            // The inner error is the backward flow's: its step, its particle, its cause.
            let inner = cause
                .split_once("could not be evaluated here: blow-up at step ")
                .map(|(_, inner)| inner)
                .unwrap_or_else(|| panic!("no backward step named: {cause}"));
            assert!(
                inner.contains("particle") && inner.contains("in the backward flow over"),
                "{cause}"
            );
        }
        Err(e) => panic!("expected a run error, got {e}"),
        Ok(_) => panic!("the run finished"),
    }
    // Control: the paper's t0 = 1 start runs.
    run_scene(&edited(FIG2, &short), &Observers::NONE).expect("paper-fig2 runs");
}

/// Measurement, not a gate (the trajectories at different dt decorrelate over 200 time
/// units, Lyapunov exponent ~ 0.4): |H(t) - H(0) - int_0^t (-2R - gdot V sigma_xy)| along the
/// paper's run from a canonical start to t = 200, at dt = 0.003, 0.0015, 0.00075.
#[test]
#[ignore = "measurement for VERIFICATION.md, ~2 s"]
fn hot_run_cumulative_balance() {
    let model = paper::system(
        LinearDashpot { zeta: paper::ZETA },
        Sheared { gdot: paper::GDOT1 },
    );
    for dt in [0.003f64, 0.0015, 0.00075] {
        let start = common::paper_canonical(7, 0);
        let h0 = model.energy(&start, 0.0);
        let (mut integral, mut worst, mut prev) = (0.0, 0.0f64, None);
        let mut s = start.clone();
        let steps = (200.0 / dt).round() as u64;
        run_steps(
            &model,
            &mut Leapfrog::new(),
            &mut s,
            0.0,
            dt,
            steps,
            |_, t, x| {
                let f = model.phase_functions(x).energy_rate();
                if let Some(p) = prev {
                    integral += 0.5 * dt * (p + f);
                }
                prev = Some(f);
                worst = worst.max((model.energy(x, t) - h0 - integral).abs());
            },
        )
        .expect("the paper's run is resolved");
        eprintln!(
            "dt {dt}: H(200) = {:.4e}, max |H(t) - H(0) - int rate| = {worst:.2e}",
            model.energy(&s, 200.0)
        );
    }
}

/// The shear part of the displacement guard is |gdot| d dt / 2 against MAX_STEP_DISPLACEMENT
/// d, so at rest it stops a step exactly when |gdot| dt > 1, whatever the diameter: with d = 2
/// (a mutant dividing by d instead survived the unit-diameter tests) at gdot dt = 2 it stops,
/// and at 0.5 it does not (control).
#[rstest]
#[case::stops(2.0, true)]
#[case::resolved(0.5, false)]
fn the_shear_guard_scales_with_the_diameter(#[case] gdot_dt: f64, #[case] stops: bool) {
    let material = Material {
        diameter: 2.0,
        ..paper::MATERIAL
    };
    let dt = 0.01;
    let model = Granular::new(2, 10.0, material).with_shear(Sheared { gdot: gdot_dt / dt });
    let at_rest = Configuration {
        r: vec![Vector3::new(1.0, 1.0, 1.0), Vector3::new(6.0, 6.0, 6.0)],
        p: vec![Vector3::zeros(); 2],
        strain: 0.0,
    };
    let r = model.check_resolution(&at_rest, dt, 1, dt);
    assert_eq!(r.is_err(), stops, "gdot dt = {gdot_dt}: {r:?}");
}

/// A diverging implicit kick names a particle of the diverging contact (item 8).
#[test]
fn a_diverging_kick_names_a_touching_particle() {
    let n = 18;
    let length = box_length(n, 0.05, 1.0);
    let material = Material {
        mass: 1.0,
        diameter: 1.0,
        stiffness: 1.0,
    };
    let sys = Granular::new(n, length, material).with_dashpot(LinearDashpot { zeta: 2000.0 });
    // A 3 x 3 x 2 lattice of spacing L/3 = 1.9 d (no contacts), particles at rest; then 9
    // moved to 0.8 d from 5, the two approaching.
    let a = length / 3.0;
    let mut r: Vec<Vector3<f64>> = (0..n)
        .map(|k| Vector3::new((k % 3) as f64, ((k / 3) % 3) as f64, (k / 9) as f64 * 1.5) * a)
        .collect();
    r[9] = r[5] + Vector3::new(0.8, 0.0, 0.0);
    let mut p = vec![Vector3::zeros(); n];
    p[5].x = 1.0;
    p[9].x = -1.0;
    let mut s = Configuration { r, p, strain: 0.0 };
    let pairs: Vec<(usize, usize)> = sys.contacts(&s).iter().map(|c| (c.i, c.j)).collect();
    assert_eq!(pairs, vec![(5, 9)], "only 5 and 9 touch");
    match Leapfrog::new().step(&sys, &mut s, 0.0, 0.003) {
        Err(SimError::BlowUp {
            particle, cause, ..
        }) => {
            assert!(cause.contains("did not converge"), "{cause}");
            assert!(
                particle == 5 || particle == 9,
                "names particle {particle}: {cause}"
            );
        }
        other => panic!("the kick diverges, got {other:?}"),
    }
}

/// Item 9: a non-finite momentum (of the state, or of the tangent carried along it) stops the
/// implicit kick at once, named as such, with a particle within `hops` contacts of the
/// planted one: the state's NaN reaches the partners through the start's dashpot forces
/// (the explicit half kick) and no further (the drifted NaN positions touch nothing); the
/// tangent's passes three pair passes before the kick's first change (the explicit kick's
/// dashpot Jacobian, the implicit kick's linearised forces of the drifted tangent, its
/// first sweep), which at phi = 0.66 covers the network, so that case checks the cause. The
/// planted particle is the last one that touches with no partner below it, so a particle
/// named from further away than its partners would be a lower one.
#[rstest]
#[case::state(false, 1, "implicit dashpot kick met a non-finite momentum")]
#[case::tangent(
    true,
    3,
    "the tangent of the implicit dashpot kick met a non-finite momentum"
)]
fn a_non_finite_momentum_stops_the_implicit_kick(
    #[case] in_tangent: bool,
    #[case] hops: usize,
    #[case] cause: &str,
) {
    let model = common::paper_model(
        LinearDashpot {
            zeta: common::ZETA_PAPER,
        },
        Sheared {
            gdot: common::GDOT_PAPER,
        },
    );
    let s0 = common::random_configuration(&model, common::TEMPERATURE_PAPER, &mut common::rng(48));
    let step = |planted: Option<usize>| {
        let mut s = s0.clone();
        let mut delta = s0.clone();
        if let Some(k) = planted {
            if in_tangent {
                delta.p[k].x = f64::NAN;
            } else {
                s.p[k].x = f64::NAN;
            }
        }
        let result = if in_tangent {
            model
                .tangent_leapfrog::<true>(delta)
                .step(&model, &mut s, 0.0, paper::DT)
        } else {
            Leapfrog::new().step(&model, &mut s, 0.0, paper::DT)
        };
        result.map(|()| s)
    };
    let end = step(None).expect("the control steps");
    // The pairs that touch at the step's start or end.
    let pairs = common::touching_pairs(&model, &s0, &end);
    let partners_of = |k: usize| common::partners(&pairs, k);
    let k = common::last_without_lower_partner(&pairs);
    let mut near = vec![k];
    for _ in 0..hops {
        let next: Vec<usize> = near.iter().flat_map(|&i| partners_of(i)).collect();
        near.extend(next);
        near.sort_unstable();
        near.dedup();
    }
    let err = step(Some(k)).expect_err("NaN must stop the step");
    eprintln!("NaN planted at particle {k}, within {hops} contacts {near:?}: {err}");
    let SimError::BlowUp {
        particle,
        cause: what,
        ..
    } = &err
    else {
        panic!("a blow-up, got {err}")
    };
    assert!(what.contains(cause), "{err}");
    assert!(
        near.contains(particle),
        "NaN planted at {k} (within {hops} contacts: {near:?}), named {particle}: {err}"
    );
}
