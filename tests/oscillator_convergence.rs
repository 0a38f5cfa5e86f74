//! Claim: the paper's leapfrog (Sec. IV B; kick-drift-kick with the friction kick implicit)
//! converges to the exact flow of the damped oscillator dx/dt = p/m, dp/dt = -k x - gamma p
//! at order 2; the RK4 reference converges at order 4.
//!
//! Measurement: global error |Gamma_num(T) - exp(A T) Gamma(0)| at T = 5 for dt = 0.1 / 2^j,
//! j = 0..3; the order is log2(e(dt)/e(dt/2)).
//!
//! Tolerance: for a smooth flow e(dt) = C dt^p (1 + c dt + ...), so the measured order is
//! p + log2((1 + c dt)/(1 + c dt/2)) ~ p + c dt / (2 ln 2). Measured at the coarsest pair
//! (dt = 0.1 -> 0.05): leapfrog 2.0015, RK4 4.0185 (gamma = 0.5; printed with --nocapture),
//! halving towards p with dt as predicted; the band ORDER_BAND = 0.1 is five times the largest
//! measured deviation and excludes the neighbouring integer orders. The smallest error
//! (RK4, 3.7e-10) is far above the round-off floor ~ steps * eps ~ 1e-13.
//!
//! Negative control: the same error against the exact flow of a wrong gamma (+10 %) does not
//! converge: the error tends to the constant |exp(A' T) - exp(A T)| Gamma(0) and the measured
//! order is ~0 (< WRONG_ORDER_MAX).

mod common;

use noneq::dynamics::{ExactFlow, Model};
use noneq::integrators::{Integrator, Leapfrog, Rk4};
use noneq::toy::{DampedOscillator, Phase1};
use rstest::rstest;

/// Half-width of the accepted band around the nominal order (derivation in the file doc).
const ORDER_BAND: f64 = 0.1;
/// A non-converging comparison has an order near 0; anything below 0.5 is clearly not
/// order 1, 2 or 4.
const WRONG_ORDER_MAX: f64 = 0.5;
/// Integration time.
const T_END: f64 = 5.0;
/// Coarsest step; halved three times.
const DT0: f64 = 0.1;

fn oscillator(gamma: f64) -> DampedOscillator {
    DampedOscillator::damped(1.0, 1.0, gamma)
}

const START: Phase1 = Phase1 { x: 1.0, p: 0.3 };

/// Global errors at T_END against the exact flow of `reference`, for the four steps.
fn errors<I: Integrator<DampedOscillator>>(
    model: &DampedOscillator,
    reference: &DampedOscillator,
    mut make: impl FnMut() -> I,
) -> Vec<f64> {
    let exact = reference.exact_flow(&START, 0.0, T_END);
    (0..4)
        .map(|j| {
            let dt = DT0 / f64::from(1u32 << j);
            let steps = (T_END / dt).round() as usize;
            let mut s = START;
            let mut integ = make();
            common::run(model, &mut integ, &mut s, dt, steps).unwrap();
            ((s.x - exact.x).powi(2) + (s.p - exact.p).powi(2)).sqrt()
        })
        .collect()
}

/// The paper's leapfrog converges to the exact flow of the damped oscillator at order 2 and RK4 at
/// order 4: each measured order of the global error at T = 5 for dt = 0.1 / 2^j, j = 0..3, is
/// within ORDER_BAND = 0.1 of the nominal one, for gamma = 0.05 and 0.5. Negative control: against
/// the exact flow of a 10 % larger gamma the last order is below 0.5.
#[rstest]
#[case::leapfrog_light("leapfrog", 0.05, 2.0)]
#[case::leapfrog_heavy("leapfrog", 0.5, 2.0)]
#[case::rk4_light("rk4", 0.05, 4.0)]
#[case::rk4_heavy("rk4", 0.5, 4.0)]
fn converges_at_nominal_order(#[case] integrator: &str, #[case] gamma: f64, #[case] order: f64) {
    let m = oscillator(gamma);
    let e = match integrator {
        "leapfrog" => errors(&m, &m, Leapfrog::<f64>::new),
        _ => errors(&m, &m, || Rk4),
    };
    let p = common::orders(&e);
    eprintln!(
        "{integrator} gamma={gamma}: errors {} orders {p:.4?}",
        common::sci(&e)
    );
    for q in &p {
        assert!(
            (q - order).abs() < ORDER_BAND,
            "{integrator}: order {q} not within {ORDER_BAND} of {order}"
        );
    }
    // Negative control: the wrong gamma's exact flow is not the limit.
    let wrong = oscillator(1.1 * gamma);
    let ew = match integrator {
        "leapfrog" => errors(&m, &wrong, Leapfrog::<f64>::new),
        _ => errors(&m, &wrong, || Rk4),
    };
    let pw = common::orders(&ew);
    eprintln!(
        "{integrator} gamma={gamma} vs wrong gamma: errors {} orders {pw:.4?}",
        common::sci(&ew)
    );
    let last = *pw.last().unwrap();
    assert!(
        last < WRONG_ORDER_MAX,
        "wrong-gamma comparison converges (order {last})"
    );
    assert!((last - order).abs() >= ORDER_BAND);
}

/// The energy decays: a sanity link between the model's energy and its friction sign.
#[test]
fn conjugate_oscillator_gains_energy() {
    let m = oscillator(0.3);
    let c = m.conjugate();
    let e0 = m.energy(&START, 0.0);
    let mut a = START;
    let mut b = START;
    common::run(&m, &mut Leapfrog::<f64>::new(), &mut a, 0.01, 500).unwrap();
    common::run(&c, &mut Leapfrog::<f64>::new(), &mut b, 0.01, 500).unwrap();
    assert!(m.energy(&a, 5.0) < e0 && c.energy(&b, 5.0) > e0);
}
