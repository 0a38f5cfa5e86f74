//! Claim: without dashpot and shear (zeta = 0, gdot = 0) the dynamics is Hamiltonian and the
//! paper's leapfrog (Sec. IV B) is symplectic and second order: the energy error
//! max_t |H(t) - H(0)| over a fixed time scales as dt^2 and stays bounded (no drift) over
//! long runs.
//!
//! Measurement: N = 18, phi = 0.66 (relaxed random starts, T = 0.004), max |H - H0| over
//! t in [0, 3] for dt = DT0, DT0/2, DT0/4, summed over four seeds; order = log2 of successive
//! ratios.
//!
//! Tolerance: the leapfrog conserves a modified energy H + dt^2 H2 + O(dt^4), so
//! max|H - H0| = dt^2 max|H2 - H2(0)| (1 + O(dt^2)); the O(dt^2) relative correction is
//! ~(w dt)^2 ~ 1e-5 at w ~ 1.4. The contacts' kink at r = d breaks the smoothness the
//! expansion needs: the maximum of |H - H0| is reached at events, and its dt^2 coefficient
//! depends on where the events fall between lattice points. Single seeds give orders from
//! 1.68 to 2.39 per halving; the sum over four seeds averages the phases: measured 2.135 and
//! 1.906 (printed). ORDER_BAND = 0.3 covers that and excludes order 1 by 0.7.
//!
//! Long run: 1e5 steps (t = 300). The kinks also make the modified energy jump by a small
//! random amount at each event (O(dt^3)), so over thousands of events the error performs a
//! slow random walk on top of the bounded O(dt^2) oscillation; what a symplectic,
//! reversible scheme excludes is a secular (linear) drift. For the ratio of the mean
//! |H - H0| over the last tenth to that over the first tenth, a linear drift gives
//! 0.95/0.05 = 19, a diffusive growth sqrt(0.95)/((2/3) sqrt(0.1)) = 4.6, a bounded error
//! O(1). DRIFT_RATIO_MAX = 9.4 (the geometric mean of 4.6 and 19) separates drift from
//! diffusion. Measured ratios for three seeds: 5.0, 0.68, 6.5, with max |H - H0| <= 1.3e-6
//! = 0.03 % of the kinetic energy.
//!
//! Negative control: symplectic Euler, built in tests/common from the same Split drift and
//! kick, has an O(dt) modified energy: its measured order is ~1, outside the band.

mod common;

use noneq::dynamics::Model;
use noneq::granular::options::{Elastic, NoShear};
use noneq::granular::Granular;
use noneq::integrators::{Integrator, Leapfrog};
use rstest::rstest;

/// Coarsest step (the paper's).
const DT0: f64 = common::DT_PAPER;
/// Time over which the energy error is measured.
const T_END: f64 = 3.0;
/// Accepted |order - 2| (file doc).
const ORDER_BAND: f64 = 0.3;
/// Long-run bound on late/early mean |H - H0| (file doc).
const DRIFT_RATIO_MAX: f64 = 9.4;

type ElasticModel = Granular<Elastic, NoShear>;

fn start(seed: u64) -> (ElasticModel, noneq::granular::Configuration) {
    let model = common::paper_model(Elastic, NoShear);
    let mut rng = common::rng(seed);
    let s = common::random_configuration(&model, common::TEMPERATURE_PAPER, &mut rng);
    let s = common::relax(&model, &s, 300, common::TEMPERATURE_PAPER, &mut rng);
    (model, s)
}

/// (max, rms) of H(t) - H(0) over [0, T_END].
fn energy_error<I: Integrator<ElasticModel>>(seed: u64, dt: f64, mut integ: I) -> (f64, f64) {
    let (model, mut s) = start(seed);
    let h0 = model.energy(&s, 0.0);
    let (mut worst, mut sq): (f64, f64) = (0.0, 0.0);
    let steps = (T_END / dt).round() as usize;
    common::run_observed(&model, &mut integ, &mut s, dt, steps, |_, t, st| {
        let e = model.energy(st, t) - h0;
        worst = worst.max(e.abs());
        sq += e * e;
    })
    .unwrap();
    (worst, (sq / (steps + 1) as f64).sqrt())
}

/// Seeds of the relaxed random starts whose errors are summed.
const SEEDS: [u64; 4] = [21, 22, 24, 25];

/// Sum over SEEDS of max |H - H0| for the three steps.
fn summed_errors<I: Integrator<ElasticModel>>(mut make: impl FnMut() -> I) -> Vec<f64> {
    (0..3)
        .map(|j| {
            let dt = DT0 / f64::from(1u32 << j);
            SEEDS
                .iter()
                .map(|&seed| energy_error(seed, dt, make()).0)
                .sum()
        })
        .collect()
}

/// Without dashpot and shear the leapfrog's energy error, the maximum of abs(H(t) - H(0)) over t in
/// [0, 3] summed over four seeds, is second order: each measured order for dt = DT0, DT0/2, DT0/4
/// is within ORDER_BAND = 0.3 of 2. Negative control: symplectic Euler's orders are outside the
/// band.
#[test]
fn leapfrog_energy_error_is_second_order() {
    let lf = summed_errors(Leapfrog::new);
    let eu = summed_errors(|| common::SymplecticEuler);
    let (olf, oeu) = (common::orders(&lf), common::orders(&eu));
    eprintln!(
        "sum over seeds of max|dH|: leapfrog {} orders {olf:.3?}; symplectic Euler {} orders {oeu:.3?}",
        common::sci(&lf),
        common::sci(&eu)
    );
    for q in &olf {
        assert!((q - 2.0).abs() < ORDER_BAND, "leapfrog order {q}");
    }
    // Negative control: the first-order splitting is outside the band.
    for q in &oeu {
        assert!(
            (q - 2.0).abs() > ORDER_BAND,
            "symplectic Euler order {q} looks second order"
        );
    }
}

/// Without dashpot and shear the leapfrog's energy error does not drift over 1e5 steps (t = 300):
/// the mean abs(H - H0) over the last tenth is less than DRIFT_RATIO_MAX = 9.4 times that over the
/// first tenth (a linear drift gives 19, a diffusive growth 4.6).
#[rstest]
#[case(23)]
#[case(26)]
#[case(27)]
fn leapfrog_energy_error_does_not_drift(#[case] seed: u64) {
    let (model, mut s) = start(seed);
    let h0 = model.energy(&s, 0.0);
    let steps = 100_000;
    let tenth = steps / 10;
    let (mut early, mut late, mut worst) = (0.0, 0.0, 0.0f64);
    common::run_observed(
        &model,
        &mut Leapfrog::new(),
        &mut s,
        DT0,
        steps,
        |k, t, st| {
            let e = (model.energy(st, t) - h0).abs();
            worst = worst.max(e);
            if (1..=tenth).contains(&k) {
                early += e;
            } else if k > steps - tenth {
                late += e;
            }
        },
    )
    .unwrap();
    let ratio = late / early;
    eprintln!(
        "long run: max |dH| = {worst:.3e}, mean |dH| early {:.3e} late {:.3e} ratio {ratio:.3}",
        early / tenth as f64,
        late / tenth as f64
    );
    assert!(
        ratio < DRIFT_RATIO_MAX,
        "energy drifts: late/early = {ratio}"
    );
}
