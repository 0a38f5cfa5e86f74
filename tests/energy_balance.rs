//! Claim (docs/physics.md Sec. 2; paper Eq. (41) with (36), (39), (42)): along the continuous
//! SLLOD dynamics dH/dt = -2R - gdot V sigma_xy (`PhaseFunctions::energy_rate`).
//!
//! Measurement: on a leapfrog trajectory of the N = 18, phi = 0.66 system, the discrepancy
//! D(dt) = H(T) - H(0) - trapezoid sum of energy_rate over the lattice points, for
//! dt = DT0, DT0/2, DT0/4 over the same time T. If the identity holds, D is the sum of the
//! leapfrog's and the trapezoid rule's errors, both O(dt^2); a wrong energy_rate leaves an
//! O(1) remainder int (true - claimed) dt that does not shrink with dt.
//!
//! Tolerance: the nominal order is 2. Contact events inside [0, T] (tens at phi = 0.66) make
//! the dt^2 coefficient depend on where each event falls between lattice points (the force
//! has a kink at r = d and, with a dashpot, a jump zeta g_n that adds an O(zeta g_n dt^2)
//! per-event term to the trapezoid), so the measured order at one halving is
//! 2 + log2(c(dt)/c(dt/2)) with c phase-dependent. Measured over the four cases: 1.76 to
//! 2.13. ORDER_BAND = 0.4 around 2 covers that spread with margin and still excludes order 1
//! (a dropped O(dt) term) and 0 (a wrong identity) by >= 0.6. The round-off floor,
//! ~ sqrt(steps) eps H ~ 1e-16, is 8 decades below the smallest D (~1.6e-8).
//!
//! Negative control: the same discrepancy with the shear term dropped (or the factor 2 on R
//! dropped) tends to a nonzero constant: its measured order is ~0.

mod common;

use noneq::dynamics::Model;
use noneq::granular::options::{Dashpot, Elastic, LinearDashpot, NoShear, Shear, Sheared};
use noneq::granular::phase_functions::PhaseFunctions;
use noneq::granular::Granular;
use noneq::integrators::Leapfrog;
use rstest::rstest;

/// Coarsest step (the paper's).
const DT0: f64 = common::DT_PAPER;
/// Accepted |order - 2| (derivation in the file doc).
const ORDER_BAND: f64 = 0.4;
/// A non-converging discrepancy has order ~0; below this it is clearly not converging.
const WRONG_ORDER_MAX: f64 = 0.3;
/// Interval length.
const T_END: f64 = 0.6;

#[derive(Clone, Copy, Debug)]
enum Variant {
    Claimed,
    NoShearTerm,
    NoFactorTwo,
}

fn rate(f: &PhaseFunctions, v: Variant) -> f64 {
    match v {
        Variant::Claimed => f.energy_rate(),
        Variant::NoShearTerm => -2.0 * f.rayleigh,
        Variant::NoFactorTwo => -f.rayleigh - f.shear_rate * f.volume * f.stress_xy,
    }
}

/// D(dt) for the three variants.
fn discrepancy<D: Dashpot, S: Shear>(model: &Granular<D, S>, seed: u64, dt: f64) -> [f64; 3] {
    let mut rng = common::rng(seed);
    let start = common::random_configuration(model, common::TEMPERATURE_PAPER, &mut rng);
    let start = common::relax(model, &start, 300, common::TEMPERATURE_PAPER, &mut rng);
    let steps = (T_END / dt).round() as usize;
    let variants = [Variant::Claimed, Variant::NoShearTerm, Variant::NoFactorTwo];
    let mut integral = [0.0; 3];
    let mut prev: Option<PhaseFunctions> = None;
    let mut s = start.clone();
    common::run_observed(
        model,
        &mut Leapfrog::new(),
        &mut s,
        dt,
        steps,
        |_, _, st| {
            let f = model.phase_functions(st);
            if let Some(p) = prev {
                for (i, v) in variants.iter().enumerate() {
                    integral[i] += 0.5 * dt * (rate(&p, *v) + rate(&f, *v));
                }
            }
            prev = Some(f);
        },
    )
    .unwrap();
    let dh = model.energy(&s, T_END) - model.energy(&start, 0.0);
    integral.map(|i| dh - i)
}

/// Check the claimed identity converges at order 2, and that the listed wrong variants
/// (controls) do not converge. A variant equal to the claim in this case (no R without a
/// dashpot, no shear term without shear) is not a control and is skipped.
fn check<D: Dashpot, S: Shear>(model: Granular<D, S>, seed: u64) {
    let d: Vec<[f64; 3]> = (0..3)
        .map(|j| discrepancy(&model, seed, DT0 / f64::from(1u32 << j)))
        .collect();
    let series = |k: usize| -> Vec<f64> { d.iter().map(|x| x[k]).collect() };
    let claimed = series(0);
    let orders = common::orders(&claimed);
    eprintln!(
        "{:?} zeta={} gdot={}: D {} orders {orders:.3?}",
        D::ACTIVE,
        model.dashpot.zeta(),
        model.shear.gdot(),
        common::sci(&claimed)
    );
    for q in &orders {
        assert!((q - 2.0).abs() < ORDER_BAND, "order {q} not ~2");
    }
    let controls = [
        (1, "no shear term", model.shear.gdot() != 0.0),
        (2, "no factor 2 on R", D::ACTIVE),
    ];
    for (k, name, applies) in controls {
        if !applies {
            continue;
        }
        let e = series(k);
        let o = common::orders(&e);
        eprintln!("  control {name}: D {} orders {o:.3?}", common::sci(&e));
        for q in &o {
            assert!(q.abs() < WRONG_ORDER_MAX, "{name}: converges (order {q})");
        }
        assert!(
            e[2].abs() > 100.0 * claimed[2].abs(),
            "{name}: not separated from the claim"
        );
    }
}

/// Along SLLOD dH/dt = -2R - gdot V sigma_xy (the paper's (41) with (36), (39), (42)): D(dt) = H(T)
/// - H(0) - trapezoid sum of `energy_rate` on a leapfrog run over T = 0.6 converges at order 2
/// (within ORDER_BAND = 0.4, dt = DT0, DT0/2, DT0/4; elastic sheared, damped with and without
/// shear). Negative control: without the shear term or the factor 2 on R, D does not converge.
#[rstest]
#[case::elastic_sheared(common::paper_model(Elastic, Sheared { gdot: common::GDOT_PAPER }), 11)]
#[case::paper(common::paper_model(LinearDashpot { zeta: common::ZETA_PAPER }, Sheared { gdot: common::GDOT_PAPER }), 12)]
#[case::damped_sheared(common::paper_model(LinearDashpot { zeta: 0.05 }, Sheared { gdot: common::GDOT_PAPER }), 13)]
#[case::damped_unsheared(common::paper_model(LinearDashpot { zeta: 0.05 }, NoShear), 14)]
fn energy_balance<D: Dashpot, S: Shear>(#[case] model: Granular<D, S>, #[case] seed: u64) {
    check(model, seed);
}
