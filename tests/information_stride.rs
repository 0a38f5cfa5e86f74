//! Claim (docs/physics.md 3.7(h)): from t = 0 on, the backward flow that evaluates a prepared
//! start's information I may run on a lattice `backward_stride` times coarser than the
//! preparation's (`integrator.information_stride`). I and its pointwise rate then carry the
//! O(dt_b^2) error of the coarser map instead of round-off, second order in the backward
//! step dt_b; paper-fig2 uses stride 3, and its bias there is a small fraction of the
//! paper-scale standard error.
//!
//! (a) `a_coarser_backward_lattice_converges_at_second_order`: four starts prepared over
//!     t0 = 1 and continued 0.3 along the second dynamics; I and Omega at strides 2, 4, 8
//!     against stride 1 (the preparation's own lattice, the exact inverse). With
//!     e(k) = C ((k dt)^2 - dt^2) the measured order log2(e(8)/e(4)) is log2(63/15) = 2.07;
//!     gated within ORDER_BAND for I. A first-order error would give log2(7/3) = 1.22; the
//!     control is the rate itself, whose pointwise order (0.33) the band rejects. Omega
//!     is printed, not gated pointwise: it holds Lambda(Gamma_0(-t0)) = -(2 zeta/m) n_c at
//!     the end of the backward path, which jumps by 2 zeta/m = 9e-4 where a contact there
//!     flips, so its largest change over four starts is one such jump at any stride (its
//!     ensemble bias is gated in (b)).
//! (b) `paper_fig2_at_its_stride_is_within_its_bias_budget`: paper-fig2 through the scene
//!     runner at stride 3 and at stride 1, the same seed (common random numbers), 32
//!     samples: the paired mean difference of Omega(t) and of int_0^t Omega, plus three of
//!     its standard errors, stays below BIAS_FRACTION of the paper-scale standard error
//!     (24,000 samples) at every output time t > 0. Negative control: stride 8 fails it.
//!     int Omega is referred to the coarse map's I at the switch (`rereferences_at`): 0
//!     there exactly, and before it bitwise the stride-1 run's (the preparation's lattice).

mod common;

use common::BIAS_FRACTION;

use noneq::dynamics::Model;
use noneq::engine::series::Series;
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{paper, Granular};
use noneq::identities::prepared_start::PointwiseRate;
use noneq::identities::{Information, PreparedStart};
use noneq::integrators::{Integrator, Leapfrog};
use noneq::protocol::Segment;

type Paper = Granular<LinearDashpot, Sheared>;

/// Band around the second-order value log2(63/15) of (a). The errors are maxima over four
/// starts of a chaotic path, so the ratio of two of them scatters; 0.5 still excludes first
/// order (1.22) by more than the band.
const ORDER_BAND: f64 = 0.5;
/// The paper's sample count at t0 = 1 (Sec. IV), which sets the standard error of (b).
const PAPER_SAMPLES: f64 = 24_000.0;
/// Samples of (b).
const SAMPLES: u64 = 32;

fn dynamics(gdot: f64) -> Paper {
    common::paper_sheared(gdot)
}

fn info(prep: &Segment, backward_stride: u64) -> PreparedStart<Paper> {
    PreparedStart {
        beta: paper::BETA,
        first: dynamics(prep.gdot),
        second: dynamics(paper::GDOT1),
        preparation: prep.stretches.clone(),
        backward_stride,
        drop_contraction: false,
        rate: PointwiseRate::EventTangent,
    }
}

/// (a): I at strides 2, 4, 8 against stride 1, second order in the step (its rate printed).
#[test]
fn a_coarser_backward_lattice_converges_at_second_order() {
    let prep = common::paper_preparation(1.0, paper::DT, 0.03);
    let second = dynamics(paper::GDOT1);
    let strides = [2u64, 4, 8];
    let mut worst = [[0.0f64; 2]; 3];
    for i in 0..4 {
        let (mut s, _) = common::run_preparation(&common::paper_canonical(61, i), &prep);
        let mut lf = Leapfrog::new();
        for k in 0..100 {
            lf.step(&second, &mut s, k as f64 * paper::DT, paper::DT)
                .expect("stable");
        }
        second.wrap(&mut s);
        let t = 100.0 * paper::DT;
        let (i1, r1) = info(&prep, 1).value_and_rate(&second, &s, t);
        for (w, &k) in worst.iter_mut().zip(&strides) {
            let (ik, rk) = info(&prep, k).value_and_rate(&second, &s, t);
            w[0] = w[0].max((ik - i1).abs());
            w[1] = w[1].max((rk - r1).abs());
        }
    }
    let expected = (63.0f64 / 15.0).log2();
    let e: Vec<f64> = worst.iter().map(|w| w[0]).collect();
    let order = (e[2] / e[1]).log2();
    println!(
        "I: errors at strides 2, 4, 8: {:.2e}, {:.2e}, {:.2e}; order {order:.2} (expected {expected:.2}); Omega: {:.2e}, {:.2e}, {:.2e}",
        e[0], e[1], e[2], worst[0][1], worst[1][1], worst[2][1]
    );
    assert!(e.iter().all(|x| *x > 0.0), "a coarser lattice changes I");
    assert!(
        (order - expected).abs() < ORDER_BAND,
        "I: order {order:.2} against {expected:.2} +- {ORDER_BAND}"
    );
    // Control: the same band rejects a quantity that is not second order pointwise, the rate
    // (one jump of Lambda at the backward end at every stride, file doc: order 0.33).
    let rate_order = (worst[2][1] / worst[1][1]).log2();
    assert!(
        (rate_order - expected).abs() >= ORDER_BAND,
        "control: the rate's order {rate_order:.2} passed the band"
    );
}

/// Per-sample series of paper-fig2 (SAMPLES, seed 7) at `stride`, and the index of the
/// switch t = 0 among the output times.
fn fig2(stride: u64) -> (Vec<Series>, usize) {
    let mut scene = noneq::scenes::load("paper-fig2").expect("built-in");
    scene.samples = SAMPLES;
    scene.seed = 7;
    scene.integrator.information_stride = Some(stride);
    let (r, seen) = common::scene_series(&scene);
    let switch = r
        .times
        .iter()
        .position(|t| t.abs() < 1e-9)
        .expect("t = 0 recorded");
    (seen.into_iter().map(|(_, x)| x).collect(), switch)
}

/// The largest bias fraction ([`common::worst_bias_fraction`]) over the output times t > 0
/// (index >= `first`) of `pick` between `coarse` and `exact`.
fn worst_bias(
    coarse: &[Series],
    exact: &[Series],
    first: usize,
    pick: impl Fn(&Series) -> &[f64],
) -> f64 {
    let after =
        |s: &[Series]| -> Vec<Vec<f64>> { s.iter().map(|x| pick(x)[first..].to_vec()).collect() };
    common::worst_bias_fraction(&after(coarse), &after(exact), PAPER_SAMPLES)
}

/// (b): paper-fig2's stride 3 against stride 1 within the bias budget; stride 8 outside it.
#[test]
fn paper_fig2_at_its_stride_is_within_its_bias_budget() {
    // Where it has a backward flow to coarsen, the stride is not the inert-setting warning
    // of tests/robustness.rs.
    let plan = noneq::scenes::load("paper-fig2")
        .expect("built-in")
        .plan()
        .expect("valid");
    assert_eq!(plan.information_stride, 3);
    assert!(plan
        .warnings
        .iter()
        .all(|w| w.field != "integrator.information_stride"));
    // A TTCF-only prepared start (paper-fig5-t5) evaluates I at the switch alone, from the
    // carried gradient: there the stride is inert, warned about and not applied.
    let mut ttcf = noneq::scenes::load("paper-fig5-t5").expect("built-in");
    ttcf.integrator.information_stride = Some(3);
    let plan = ttcf.plan().expect("valid");
    assert_eq!(plan.information_stride, 1);
    assert!(plan
        .warnings
        .iter()
        .any(|w| w.field == "integrator.information_stride"));
    let (exact, switch) = fig2(1);
    let mut fractions = Vec::new();
    for stride in [3u64, 8] {
        let (coarse, _) = fig2(stride);
        let omega = worst_bias(&coarse, &exact, switch + 1, |s| &s.omega);
        let int_omega = worst_bias(&coarse, &exact, switch + 1, |s| &s.int_omega);
        println!(
            "stride {stride}: bias / paper-scale se at most {omega:.3} (Omega), {int_omega:.3} (int Omega)"
        );
        fractions.push(omega.max(int_omega));
        // int Omega is referred to the coarse I at the switch; before it, the preparation's
        // own lattice runs, so the same numbers as at stride 1, bit for bit.
        assert!(coarse.iter().all(|s| s.int_omega[switch] == 0.0));
        for (c, e) in coarse.iter().zip(&exact) {
            assert_eq!(c.int_omega[..switch], e.int_omega[..switch]);
        }
    }
    assert!(
        fractions[0] < BIAS_FRACTION,
        "stride 3: {:.3}",
        fractions[0]
    );
    assert!(
        fractions[1] > BIAS_FRACTION,
        "control, stride 8: {:.3}",
        fractions[1]
    );
}
