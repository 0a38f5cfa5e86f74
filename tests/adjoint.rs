//! Claim (docs/physics.md 3.7(g)): the gradient of a prepared start's information at
//! Gamma(0), carried forward along the preparation by the transposes of the backward
//! path's event-timed tangent steps (`granular::adjoint::AdjointLeapfrog`), gives the same
//! dI . w as the backward run carrying the tangent (`PreparedStart::information_tangent`),
//! while the preparation's path stays bitwise the leapfrog's.
//!
//! Gates (deterministic: fixed seeds, no randomness after the starts):
//! - one transposed step is the transpose of one tangent step: for random tangents delta
//!   and cotangents lambda, <lambda, B delta> - jump = <B^T lambda, delta> to the linearised
//!   kicks' tolerance, at every step of a path with contact events and face crossings
//!   (STEP_TRANSPOSE_TOL);
//! - along the whole preparation (t0 = 0.3, 1, 5; four starts each) the carried dI . w
//!   equals the backward run's within CARRIED_TOL, and the pointwise Omega(0) the
//!   information returns from the carried gradient equals, to the same tolerance, the one a
//!   thread without it computes by the backward run; the end state is bitwise the leapfrog's;
//! - NEGATIVE CONTROLS: the carried gradient without the jumps of int Lambda (weight 0), and
//!   the backward run's naive tangent (no events), each miss by more than CONTROL_FACTOR
//!   CARRIED_TOL at some start: the gate resolves the event terms.
//!
//! Planted by hand in src/granular/adjoint.rs, each caught by both gates (the step gate's
//! relative miss): the image correction's transpose dropped (0.45), the
//! jump's sign flipped (0.17), the stiffening term dropped (3.3e-3), the drift's shear term
//! dropped (1.2e-3), the transposed implicit kick's shear term dropped (6.8e-4), the
//! transposed kick run with the forward triangle (`triangular_update` untransposed: 6.9e-4,
//! and the whole-path gate 2.8e-2, 8.7e-2, 0.81 at t0 = 0.3, 1, 5); seen only
//! along whole paths: the deferred explicit-kick pass not summed into the next step's (0.11)
//! or not flushed at the switch (3.4e-3). A wrong starting guess of the transposed kick
//! (x 1.5) passes, as it must: it changes only the path to the fixed point.

mod common;

use noneq::dynamics::{LeapfrogTangent, Model, PhasePoint, TangentIntegrator};
use noneq::engine::path::{run_path, FixedSteps, LastPoint};
use noneq::granular::adjoint::{AdjointLeapfrog, AdjointScratch, BackwardPoint, BackwardStep};
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{paper, Configuration, Contact, Granular};
use noneq::identities::information::BetaH;
use noneq::identities::prepared_start::PointwiseRate;
use noneq::identities::{dissipation_function, PreparedStart};
use noneq::integrators::Integrator;
use noneq::protocol::Segment;
use rand::Rng;

type Paper = Granular<LinearDashpot, Sheared>;

/// Relative agreement of <lambda, B delta> - jump with <B^T lambda, delta> for one step.
/// Both sides are sums of ~10^3 products of O(1) terms rounded at eps = 2.2e-16 (a few
/// 1e-14 relative), but the dominant term is the implicit kicks' own: the tangent's and the
/// transposed kick each stop within LINEAR_KICK_TOLERANCE = 1e-9 of their vector's largest
/// component (`noneq::granular::LINEAR_KICK_TOLERANCE`), an error e that enters the inner
/// product as <lambda, e>, at most |lambda|_1 |e|_inf, ~100 |e|_inf with the 108
/// components of the random lambda and delta (O(1) each, scale at least 1). The rule's
/// bound alone, |e|_inf <= 1e-9, would allow 2 x 1e-7 over both sides. A kick's actual
/// error is the next sweep's change, at most q times its last one: q = h (zeta/m) 2 sqrt(3)
/// z_max (1 + h gdot) ~ 2e-5 here (dt = 0.003, the paper's zeta, z_max ~ 8), and the last
/// change after the extrapolated guess at most ~1e-5 of the vector (measured at dt = 0.01,
/// VERIFICATION.md "Speed"), so |e|_inf <~ 2e-10 and the two sides ~4e-8. 1e-7 is 2.5x above
/// that (measured 1.2e-10; 5.0e-15 when both kicks stopped at round-off) and still far
/// below any wrong term: a dropped or mis-signed term
/// changes the product by O(h k) or O(h zeta / m), 6.8e-4 to 0.45 relative in the
/// plants of the file doc.
const STEP_TRANSPOSE_TOL: f64 = 1e-7;

/// Agreement of the carried dI . w with the backward run's, relative to max(1, |dI . w|):
/// both are the same linear functional of the same discrete map, taken at points that differ
/// by the backward path's round-off (1e-13 relative after t0 = 5, PREPARED_START_ROUNDOFF),
/// amplified along the tangent like e^{lambda t0} (~12 at t0 = 5), and each side's
/// linearised kicks stop within a relative LINEAR_KICK_TOLERANCE = 1e-9
/// (`noneq::granular::LINEAR_KICK_TOLERANCE`). A kick's actual error is the next sweep's
/// change, q ~ 2e-5 times its last change (STEP_TRANSPOSE_TOL; the last change is 1e-11 to
/// 1e-5 after the guess, mostly small), so about 1e-11 relative per kick at the paper's
/// zeta and dt; over the 1667 kicks of t0 = 5, with signs of
/// either kind, sqrt(1667) 1e-11 e^{lambda t0} ~ 5e-9 on each side. 1e-8 is above that
/// (measured 3.8e-12, 7.5e-12, 2.5e-11 at t0 = 0.3, 1, 5; 4.4e-15 to 6.7e-13 with
/// round-off kicks) and far below the event terms the controls drop (1e-3 to 5e-2 of
/// dI . w).
const CARRIED_TOL: f64 = 1e-8;

/// A negative control must miss by more than this many CARRIED_TOL.
const CONTROL_FACTOR: f64 = 100.0;

fn dynamics(gdot: f64) -> Paper {
    common::paper_sheared(gdot)
}

/// The preparation segment of the paper's schedule with t0 and the paper's dt.
fn preparation(t0: f64) -> Segment {
    common::paper_preparation(t0, paper::DT, 0.1)
}

/// The information of a start prepared by `prep` (the default event-timed rate).
fn info(prep: &Segment, drop_contraction: bool) -> PreparedStart<Paper> {
    PreparedStart {
        beta: paper::BETA,
        first: dynamics(prep.gdot),
        second: dynamics(paper::GDOT1),
        preparation: prep.stretches.clone(),
        backward_stride: 1,
        drop_contraction,
        rate: PointwiseRate::EventTangent,
    }
}

/// Runs the preparation from `start` through the path loop with `integrator`.
fn run<G: Integrator<Paper>>(
    start: &Configuration,
    prep: &Segment,
    integrator: &mut G,
) -> Configuration {
    let mut s = start.clone();
    let mut last = LastPoint(None);
    run_path(
        dynamics,
        integrator,
        &BetaH(paper::BETA),
        &FixedSteps,
        std::slice::from_ref(prep),
        &mut s,
        &mut last,
    )
    .expect("runs");
    s
}

fn dot(a: &Configuration, b: &Configuration) -> f64 {
    a.coordinates()
        .iter()
        .zip(b.coordinates())
        .map(|(x, y)| x * y)
        .sum()
}

/// One step of a backward path from `start` to `end` (each a point and its touching pairs)
/// at time `tau`, the contraction bounds computed from the contacts.
fn backward_step<'a>(
    start: (&'a Configuration, &'a [Contact]),
    end: (&'a Configuration, &'a [Contact]),
    tau: f64,
    dt: f64,
) -> BackwardStep<'a> {
    let point = |(x, contacts): (&'a Configuration, &'a [Contact])| BackwardPoint {
        r: &x.r,
        p: &x.p,
        strain: x.strain,
        contacts,
        contraction_bound: None,
    };
    BackwardStep {
        start: point(start),
        end: point(end),
        tau,
        dt,
    }
}

/// A random phase-space vector shaped like `like` (components uniform in [-1, 1]).
fn random_like(like: &Configuration, rng: &mut impl Rng) -> Configuration {
    let mut c = like.clone();
    let coords: Vec<f64> = like
        .coordinates()
        .iter()
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    c.set_coordinates(&coords);
    c
}

/// One transposed step is the transpose of one event-timed tangent step, at every step of a
/// conjugate path (the backward flow of a preparation) with contact events and face
/// crossings: <lambda, delta'> - jump = <B^T lambda, delta> within STEP_TRANSPOSE_TOL of
/// the larger side's scale. Four paths from the paper's state: as it is, and shifted in y
/// (every particle, wrapped) so that the particle with the k-th largest |p_y| (k = 1, 2, 3)
/// is two steps from the face it moves towards (the caged particles of the dense packing
/// rarely cross a face by themselves).
#[test]
fn one_transposed_step_is_the_transpose_of_one_tangent_step() {
    /// Steps of each conjugate path checked.
    const STEPS: u64 = 250;
    let prep = preparation(1.0);
    let first = dynamics(prep.gdot);
    let conj = first.conjugate();
    let gamma0 = run(
        &common::paper_canonical(91, 0),
        &prep,
        &mut noneq::integrators::Leapfrog::new(),
    );
    let mut rng = noneq::ensemble::seeded(92);
    let dt = paper::DT;
    let mut scratch = AdjointScratch::default();
    let (mut worst, mut events, mut crossings) = (0.0f64, 0, 0);
    let x0 = first.time_reversal(&gamma0);
    let mut by_speed: Vec<usize> = (0..x0.p.len()).collect();
    by_speed.sort_by(|&a, &b| x0.p[b].y.abs().total_cmp(&x0.p[a].y.abs()));
    let length = conj.length;
    let shifts = by_speed[..3].iter().map(|&i| {
        let step = x0.p[i].y / conj.mass() * dt;
        let target = if step > 0.0 {
            length - 2.0 * step
        } else {
            -2.0 * step
        };
        target - x0.r[i].y
    });
    for shift in std::iter::once(0.0).chain(shifts) {
        let mut x = x0.clone();
        for r in &mut x.r {
            r.y = (r.y + shift).rem_euclid(length);
        }
        for k in 0..STEPS {
            let tau = k as f64 * dt;
            let delta = random_like(&x, &mut rng);
            let lambda_end = random_like(&x, &mut rng);
            let mut tangent = conj.tangent_leapfrog::<true>(delta.clone());
            let mut next = x.clone();
            tangent.step(&conj, &mut next, tau, dt).expect("stable");
            let jump = TangentIntegrator::<Paper>::contraction_derivative(&tangent);
            let delta_end = TangentIntegrator::<Paper>::tangent(&tangent).clone();
            let (c_start, c_end) = (conj.contacts(&x), conj.contacts(&next));
            events += usize::from(
                c_start
                    .iter()
                    .map(|c| (c.i, c.j))
                    .ne(c_end.iter().map(|c| (c.i, c.j))),
            );
            crossings += usize::from(
                x.r.iter()
                    .zip(&next.r)
                    .any(|(a, b)| (a.y - b.y).abs() > 0.5 * conj.length),
            );
            let mut lambda = lambda_end.clone();
            let step = backward_step((&x, &c_start), (&next, &c_end), tau, dt);
            conj.transposed_tangent_step(&step, -1.0, &mut lambda, &mut scratch)
                .expect("converges");
            let forward = dot(&lambda_end, &delta_end) - jump;
            let backward = dot(&lambda, &delta);
            let scale = forward.abs().max(backward.abs()).max(1.0);
            worst = worst.max((forward - backward).abs() / scale);
            x = next;
        }
    }
    println!(
        "4 x {STEPS} steps ({events} with contact events, {crossings} crossing a face in y): max relative |<lambda, B delta> - jump - <B^T lambda, delta>| = {worst:.2e}"
    );
    assert!(
        events >= 20 && crossings >= 3,
        "{events} events, {crossings} crossings"
    );
    assert!(worst <= STEP_TRANSPOSE_TOL, "{worst:e}");
}

/// The carried gradient at the end of the preparation gives the backward run's dI . w
/// (t0 = 0.3, 1, 5; four starts each) within CARRIED_TOL, and the information's Omega(0)
/// from it equals the backward run's (a thread without the carried gradient); the end state
/// is bitwise the leapfrog's. Controls: no jumps of int Lambda in the carried gradient, and
/// the naive tangent's backward run, miss by more than CONTROL_FACTOR CARRIED_TOL.
#[rstest::rstest]
#[case::t0_0_3(0.3, 93)]
#[case::t0_1(1.0, 94)]
#[case::t0_5(5.0, 95)]
fn the_carried_gradient_is_the_backward_runs(#[case] t0: f64, #[case] seed: u64) {
    let prep = preparation(t0);
    let info = info(&prep, false);
    let (mut worst, mut omega_worst, mut no_jumps, mut naive) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 0..4 {
        let start = common::paper_canonical(seed, i);
        let plain = run(&start, &prep, &mut noneq::integrators::Leapfrog::new());
        let carried_without = {
            let mut a = AdjointLeapfrog::new(paper::BETA, false);
            run(&start, &prep, &mut a);
            let g = info
                .first
                .prepared_gradient(&plain, paper::BETA, 0.0)
                .expect("published");
            g.gradient
        };
        let s = run(&start, &prep, &mut AdjointLeapfrog::new(paper::BETA, true));
        assert_eq!(
            s, plain,
            "the adjoint leapfrog steps the state as the leapfrog"
        );
        let g = info
            .first
            .prepared_gradient(&s, paper::BETA, -1.0)
            .expect("published");
        assert_eq!(g.past, start, "the preparation's start");
        let w = info.shear_direction(&s).expect("gdot1 != gdot0");
        let backward = info.information_tangent::<true>(&s, &w).expect("runs").2;
        let scale = backward.abs().max(1.0);
        let carried = dot(&g.gradient, &w);
        worst = worst.max((carried - backward).abs() / scale);
        no_jumps = no_jumps.max((dot(&carried_without, &w) - backward).abs() / scale);
        let naive_tangent = info.information_tangent::<false>(&s, &w).expect("runs").2;
        naive = naive.max((naive_tangent - backward).abs() / scale);
        // Omega(0) through the information: here from the carried gradient, on a fresh
        // thread (nothing carried there) by the backward run.
        let here = dissipation_function(&info, &info.second, &s, 0.0);
        let there = std::thread::scope(|scope| {
            scope
                .spawn(|| dissipation_function(&info, &info.second, &s, 0.0))
                .join()
                .expect("runs")
        });
        omega_worst = omega_worst.max((here - there).abs() / there.abs().max(1.0));
        println!("t0 = {t0}, start {i}: dI.w carried {carried:.12}, backward {backward:.12}; Omega(0) {here:.12} / {there:.12}");
    }
    println!(
        "t0 = {t0}: max relative |carried - backward| = {worst:.2e}, Omega(0) {omega_worst:.2e}; controls: no int Lambda jumps {no_jumps:.2e}, naive tangent {naive:.2e}"
    );
    assert!(worst <= CARRIED_TOL, "{worst:e}");
    assert!(omega_worst <= CARRIED_TOL, "{omega_worst:e}");
    for (name, miss) in [("no int Lambda jumps", no_jumps), ("naive tangent", naive)] {
        assert!(
            miss > CONTROL_FACTOR * CARRIED_TOL,
            "control `{name}` not caught: {miss:e}"
        );
    }
}

/// The carried gradient belongs to the preparation's own lattice: an information on a
/// coarser backward lattice (`backward_stride` 3, tests/information_stride.rs) does not take
/// it, and gives on the thread that carried it the bits of a fresh thread, which runs the
/// coarse backward flow. Control: at stride 1 the same thread takes the carried gradient,
/// whose Omega(0) differs from the fresh thread's backward run in the last bits.
#[test]
fn a_coarser_backward_lattice_does_not_take_the_carried_gradient() {
    let prep = preparation(1.0);
    let exact = info(&prep, false);
    let coarse = PreparedStart {
        backward_stride: 3,
        ..exact.clone()
    };
    let start = common::paper_canonical(23, 0);
    let s = run(&start, &prep, &mut AdjointLeapfrog::new(paper::BETA, true));
    let omega = |i: &PreparedStart<Paper>| dissipation_function(i, &i.second, &s, 0.0);
    let (coarse_here, exact_here) = (omega(&coarse), omega(&exact));
    let (coarse_there, exact_there) = std::thread::scope(|scope| {
        scope
            .spawn(|| (omega(&coarse), omega(&exact)))
            .join()
            .expect("runs")
    });
    println!("Omega(0): stride 3 {coarse_here:.15} / {coarse_there:.15}; stride 1 {exact_here:.15} / {exact_there:.15}");
    assert_eq!(coarse_here.to_bits(), coarse_there.to_bits());
    assert_ne!(exact_here.to_bits(), exact_there.to_bits(), "control");
}

/// A non-finite cotangent stops the transposed step with `SimError::BlowUp` naming the
/// transposed implicit kick and a non-finite momentum, whichever particle carries it: the
/// kick's largest change is NaN as soon as one component is (`Granular::triangular_update`),
/// so it cannot pass the stopping rule, and the kick stops at that sweep. NaN is planted in
/// p_x of each particle in turn at one step of a backward path; after one sweep it has
/// spread to the particle's contacts, so the particle named (the first non-finite one) is
/// the planted one or a partner of it at the step's end. Control: the same cotangent without
/// the NaN steps fine. Caught (planted by hand): the transposed kick's former update, which
/// took the largest change with `f64::max` and so dropped a NaN met before the last
/// particle, returned Ok with NaN in the cotangent (NaN planted at particle 0); iterating on
/// to the sweep limit instead of stopping at the NaN lets it spread over the contact
/// network, and the particle named is then the network's first (NaN planted at particle 2,
/// particle 0 named); the former error, which did not look at the iterate ("did not
/// converge in 50 sweeps: dt zeta/m is too large"), fails on the cause.
#[test]
fn a_non_finite_cotangent_is_a_blow_up_of_the_transposed_kick() {
    let prep = preparation(0.3);
    let first = dynamics(prep.gdot);
    let conj = first.conjugate();
    let gamma0 = run(
        &common::paper_canonical(96, 0),
        &prep,
        &mut noneq::integrators::Leapfrog::new(),
    );
    let x = first.time_reversal(&gamma0);
    let dt = paper::DT;
    let mut next = x.clone();
    noneq::integrators::Leapfrog::new()
        .step(&conj, &mut next, 0.0, dt)
        .expect("stable");
    let (c_start, c_end) = (conj.contacts(&x), conj.contacts(&next));
    let step = backward_step((&x, &c_start), (&next, &c_end), 0.0, dt);
    let lambda_end = random_like(&x, &mut noneq::ensemble::seeded(97));
    let mut scratch = AdjointScratch::default();
    let mut control = lambda_end.clone();
    conj.transposed_tangent_step(&step, -1.0, &mut control, &mut scratch)
        .expect("a finite cotangent steps");
    assert!(control.coordinates().iter().all(|v| v.is_finite()));
    for k in 0..x.p.len() {
        let mut lambda = lambda_end.clone();
        lambda.p[k].x = f64::NAN;
        let mut scratch = AdjointScratch::default();
        let err = conj
            .transposed_tangent_step(&step, -1.0, &mut lambda, &mut scratch)
            .expect_err("NaN in the cotangent must stop the step");
        let noneq::error::SimError::BlowUp {
            particle, cause, ..
        } = &err
        else {
            panic!("a blow-up, got {err}")
        };
        assert!(
            cause.contains("the adjoint of the implicit dashpot kick met a non-finite momentum"),
            "{err}"
        );
        let partners = c_end
            .iter()
            .filter(|c| c.i == k || c.j == k)
            .flat_map(|c| [c.i, c.j]);
        assert!(
            *particle == k || partners.into_iter().any(|p| p == *particle),
            "NaN planted at {k}, named {particle}: {err}"
        );
    }
}
