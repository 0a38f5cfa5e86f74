//! Claim (paper Eq. (29), SLLOD; Newton's third law for the pair forces): the total peculiar
//! momentum P = sum p_i obeys dP_y/dt = dP_z/dt = 0 and dP_x/dt = -gdot P_y, so
//! P_x(t) = P_x(0) - gdot P_y t; without shear P is conserved. The leapfrog preserves this
//! exactly in exact arithmetic (each half kick adds h(sum F - gdot P_y xhat) with sum F = 0,
//! and the implicit kick's shear term is solved exactly), so the check is to round-off.
//!
//! Tolerance (round-off): a step changes each p_i by two half kicks; each update rounds at
//! eps |p_i|, and the pair sums behind F_i round at ~ z eps |f| (z contacts per particle).
//! The total per step is bounded by 2 eps (sum |p_i| + h sum_i sum_pairs |f_ij|) and the drift
//! over n steps by n times that (linear, worst case). `roundoff_bound` evaluates it along
//! the run with a factor 4 for the summation of P itself.
//!
//! Negative control: under shear with P_y != 0 the assertion "P_x constant" fails by
//! gdot |P_y| t, many orders above the round-off bound.

mod common;

use nalgebra::Vector3;
use noneq::dynamics::Split;
use noneq::granular::options::{Dashpot, LinearDashpot, NoShear, Shear, Sheared};
use noneq::granular::{Configuration, Granular};
use noneq::integrators::Leapfrog;
use rstest::rstest;

const STEPS: usize = 2000;
const DT: f64 = common::DT_PAPER;

fn total(p: &[Vector3<f64>]) -> Vector3<f64> {
    p.iter().sum()
}

/// Runs the model; returns (max deviation of P from the SLLOD prediction per component,
/// max deviation of P_x from constancy, round-off bound).
fn measure<D: Dashpot, S: Shear>(model: &Granular<D, S>, seed: u64) -> (Vector3<f64>, f64, f64) {
    let mut rng = common::rng(seed);
    let mut s: Configuration =
        common::random_configuration(model, common::TEMPERATURE_PAPER, &mut rng);
    // Give the system a net momentum so that P_y != 0.
    for p in &mut s.p {
        *p += Vector3::new(0.01, 0.02, -0.015);
    }
    let p0 = total(&s.p);
    let gdot = model.shear.gdot();
    let eps = f64::EPSILON;
    let mut dev = Vector3::zeros();
    let (mut const_dev, mut bound): (f64, f64) = (0.0, 0.0);
    let mut rate = model.new_momentum_rate(&s);
    common::run_observed(
        model,
        &mut Leapfrog::new(),
        &mut s,
        DT,
        STEPS,
        |_, t, st| {
            let p = total(&st.p);
            let predicted = Vector3::new(p0.x - gdot * p0.y * t, p0.y, p0.z);
            dev = dev.sup(&(p - predicted).abs());
            const_dev = const_dev.max((p.x - p0.x).abs());
            // Round-off budget of this step: 2 eps (sum |p| + h sum |F_pairs|), with the pair
            // force magnitudes bounded by the sum of |F_i| + gdot |p_y| (rate magnitudes) times
            // the maximum coordination (<= n - 1).
            model.momentum_rate(st, t, &mut rate);
            let sum_p: f64 = st.p.iter().map(|x| x.abs().sum()).sum();
            let sum_f: f64 =
                rate.pdot.iter().map(|x| x.abs().sum()).sum::<f64>() * (model.n - 1) as f64;
            bound += 4.0 * 2.0 * eps * (sum_p + 0.5 * DT * sum_f);
        },
    )
    .unwrap();
    (dev, const_dev, bound)
}

/// Without shear the total momentum P = sum p_i of a damped granular leapfrog run (2000 steps, zeta
/// = 0.00045 and 0.3) is conserved to the round-off bound accumulated along the run (Newton's third
/// law for the pair forces).
#[rstest]
#[case::unsheared(common::paper_model(LinearDashpot { zeta: common::ZETA_PAPER }, NoShear), 31)]
#[case::unsheared_damped(common::paper_model(LinearDashpot { zeta: 0.3 }, NoShear), 32)]
fn momentum_conserved_without_shear<D: Dashpot, S: Shear>(
    #[case] model: Granular<D, S>,
    #[case] seed: u64,
) {
    let (dev, _, bound) = measure(&model, seed);
    eprintln!(
        "no shear: max |P - P0| = {:.3e} bound {bound:.3e}",
        dev.amax()
    );
    assert!(dev.amax() < bound);
}

/// Under SLLOD shear (the paper's (29)) the total peculiar momentum obeys P_x(t) = P_x(0) - gdot
/// P_y t with P_y and P_z constant, to the round-off bound accumulated along 2000 leapfrog steps,
/// at the paper's gdot (zeta = 0.00045 and 0.3) and at gdot = -0.7. Negative control: "P_x
/// constant" fails by more than 1e6 times the bound.
#[rstest]
#[case::paper(common::paper_model(LinearDashpot { zeta: common::ZETA_PAPER }, Sheared { gdot: common::GDOT_PAPER }), 33)]
#[case::damped(common::paper_model(LinearDashpot { zeta: 0.3 }, Sheared { gdot: common::GDOT_PAPER }), 34)]
#[case::negative_rate(common::paper_model(LinearDashpot { zeta: common::ZETA_PAPER }, Sheared { gdot: -0.7 }), 35)]
fn sllod_momentum_balance<D: Dashpot, S: Shear>(#[case] model: Granular<D, S>, #[case] seed: u64) {
    let (dev, const_dev, bound) = measure(&model, seed);
    eprintln!("gdot {}: max |P - P_pred| = {:.3e} bound {bound:.3e}; negative control max |P_x - P_x(0)| = {const_dev:.3e}", model.shear.gdot(), dev.amax());
    assert!(
        dev.amax() < bound,
        "SLLOD momentum balance violated: {dev:?}"
    );
    // Negative control: "P_x is constant" is false under shear with P_y != 0.
    assert!(const_dev > 1e6 * bound);
}
