//! Claim (docs/physics.md Sec. 3 item 4; paper Sec. III, the conjugate dynamics behind the FT
//! (22)): the time reverse of a forward path, momenta flipped, is a path of the conjugate
//! dynamics (zeta -> -zeta, gdot -> -gdot); without dissipation and shear the dynamics is its
//! own conjugate. The symmetric leapfrog inherits this exactly: with rate^c(r, -p) =
//! rate(r, p) its explicit and implicit half kicks and the exact SLLOD drift invert each
//! other, and the Lees-Edwards wrap maps to an equivalent image. So forward n steps, flip,
//! n conjugate steps, flip returns to the start up to round-off.
//!
//! Tolerance (round-off): each step rounds positions at eps L and momenta at eps |p|; the
//! flow amplifies a perturbation by at most exp(lambda t) with lambda the largest Lyapunov
//! exponent. Over n = 300 steps (t = 0.9) from relaxed phi = 0.66 starts the measured growth
//! of a 1e-10 perturbation is <= 1.39 (printed; asserted < AMPLIFICATION = 2), so the return
//! error is bounded by 2 n eps L AMPLIFICATION = 2 * 300 * 2.2e-16 * 2.43 * 2 = 6.5e-13 for
//! positions (momenta are smaller in scale): RETURN_TOL. Measured: <= 4.4e-16, i.e. the
//! floating-point map is inverted almost bit for bit.
//!
//! Negative control: after the flip, running the forward dynamics again (not the conjugate)
//! does not return: the shear term and the dashpot are not reversed, the error is O(gdot t)
//! in positions and >> RETURN_TOL.
//!
//! Also here: a too-large dt zeta makes the implicit dashpot kick fail with
//! SimError::BlowUp naming the cause, and a NaN is caught by Model::check_finite naming the
//! particle.

mod common;

use noneq::dynamics::{Model, PhasePoint};
use noneq::error::SimError;
use noneq::granular::options::{Dashpot, Elastic, LinearDashpot, NoShear, Shear, Sheared};
use noneq::granular::{Configuration, Granular};
use noneq::integrators::{Integrator, Leapfrog};
use rstest::rstest;

const STEPS: usize = 300;
const DT: f64 = common::DT_PAPER;
/// Bound on the amplification of a perturbation over STEPS steps (measured, file doc).
const AMPLIFICATION: f64 = 2.0;
/// Return tolerance for positions and momenta: 2 n eps L AMPLIFICATION (file doc).
const RETURN_TOL: f64 = 2.0 * STEPS as f64 * f64::EPSILON * 2.4261 * AMPLIFICATION;

fn start<D: Dashpot, S: Shear>(model: &Granular<D, S>, seed: u64) -> Configuration {
    let mut rng = common::rng(seed);
    let s = common::random_configuration(model, common::TEMPERATURE_PAPER, &mut rng);
    common::relax(model, &s, 300, common::TEMPERATURE_PAPER, &mut rng)
}

/// forward n, flip, `back` n, flip.
fn round_trip<D: Dashpot, S: Shear>(
    fwd: &Granular<D, S>,
    back: &Granular<D, S>,
    s0: &Configuration,
) -> Configuration {
    let mut s = s0.clone();
    common::run(fwd, &mut Leapfrog::new(), &mut s, DT, STEPS).unwrap();
    let mut s = fwd.time_reversal(&s);
    common::run(back, &mut Leapfrog::new(), &mut s, DT, STEPS).unwrap();
    fwd.time_reversal(&s)
}

fn check<D: Dashpot, S: Shear>(model: Granular<D, S>, seed: u64) {
    let s0 = start(&model, seed);
    let conj = model.conjugate();
    let (dr, dp) = common::distance(&model, &s0, &round_trip(&model, &conj, &s0));
    // Negative control: the forward dynamics after the flip.
    let (wr, wp) = common::distance(&model, &s0, &round_trip(&model, &model, &s0));
    // Amplification of a 1e-10 perturbation of one coordinate over the forward run.
    let mut a = s0.clone();
    let mut b = s0.clone();
    let mut c = b.coordinates();
    c[0] += 1e-10;
    b.set_coordinates(&c);
    common::run(&model, &mut Leapfrog::new(), &mut a, DT, STEPS).unwrap();
    common::run(&model, &mut Leapfrog::new(), &mut b, DT, STEPS).unwrap();
    let (ar, ap) = common::distance(&model, &a, &b);
    let growth = ar.max(ap) / 1e-10;
    eprintln!(
        "zeta={} gdot={}: return error r {dr:.3e} p {dp:.3e}; amplification {growth:.2}; forward-after-flip r {wr:.3e} p {wp:.3e}",
        model.dashpot.zeta(),
        model.shear.gdot()
    );
    assert!(
        growth < AMPLIFICATION,
        "perturbation growth {growth} exceeds the assumed bound"
    );
    assert!(
        dr < RETURN_TOL && dp < RETURN_TOL,
        "no return: {dr:e} {dp:e}"
    );
    if D::ACTIVE || model.shear.gdot() != 0.0 {
        assert!(
            wr.max(wp) > 1e6 * RETURN_TOL,
            "forward dynamics after the flip returned"
        );
    }
}

/// Forward 300 leapfrog steps, a momentum flip, 300 conjugate steps (zeta -> -zeta, gdot -> -gdot)
/// and a flip return to the start to RETURN_TOL = 2 n eps L AMPLIFICATION ~ 6.5e-13, elastic with
/// and without shear and damped with shear (paper Sec III, the conjugate dynamics of the FT (22)).
/// Negative control: with a dashpot or shear, forward steps after the flip do not return.
#[rstest]
#[case::elastic_unsheared(common::paper_model(Elastic, NoShear), 41)]
#[case::elastic_sheared(common::paper_model(Elastic, Sheared { gdot: common::GDOT_PAPER }), 42)]
#[case::paper(common::paper_model(LinearDashpot { zeta: common::ZETA_PAPER }, Sheared { gdot: common::GDOT_PAPER }), 43)]
#[case::strongly_damped(common::paper_model(LinearDashpot { zeta: 0.2 }, Sheared { gdot: common::GDOT_PAPER }), 44)]
fn conjugate_dynamics_retraces<D: Dashpot, S: Shear>(
    #[case] model: Granular<D, S>,
    #[case] seed: u64,
) {
    check(model, seed);
}

/// A too-large dt zeta (zeta = 2000 at dt = 0.003) makes the leapfrog's implicit dashpot kick fail
/// with SimError::BlowUp naming the cause (did not converge, dt zeta too large). Control: the
/// paper's zeta steps fine from the same state.
#[test]
fn too_large_dt_zeta_is_a_blow_up() {
    // dt zeta / m = 0.003 * 2000 = 6: the fixed-point sweep of the implicit kick expands by
    // ~ (dt/2) zeta z / m >> 1 per sweep and cannot converge.
    let model = common::paper_model(LinearDashpot { zeta: 2000.0 }, NoShear);
    let s0 = common::random_configuration(&model, common::TEMPERATURE_PAPER, &mut common::rng(45));
    assert!(!model.contacts(&s0).is_empty());
    let mut s = s0.clone();
    let err = Leapfrog::new().step(&model, &mut s, 0.0, DT).unwrap_err();
    let SimError::BlowUp { cause, .. } = &err else {
        panic!("a blow-up, got {err}")
    };
    eprintln!("{err}");
    assert!(
        cause.contains("implicit dashpot kick did not converge") && cause.contains("too large"),
        "{err}"
    );
    // Control: the paper's zeta at the same dt steps fine from the same state.
    let ok = common::paper_model(
        LinearDashpot {
            zeta: common::ZETA_PAPER,
        },
        NoShear,
    );
    let mut s = s0;
    assert!(Leapfrog::new().step(&ok, &mut s, 0.0, DT).is_ok());
}

/// Which coordinate a non-finite value is planted in.
#[derive(Debug, Clone, Copy)]
enum Planted {
    Position,
    Momentum,
}

/// `Model::check_finite` catches a non-finite coordinate (NaN, +inf, -inf, in a position or a
/// momentum, in any component) with SimError::BlowUp naming the particle (7), the step (12)
/// and the cause (position or momentum), and a NaN position carried through a leapfrog step.
/// The check first sums x - x over all coordinates (NaN exactly when one is not finite) and
/// only then looks for the particle, so each kind of value and place is a case.
#[rstest]
#[case::nan_momentum(Planted::Momentum, 1, f64::NAN)]
#[case::inf_momentum(Planted::Momentum, 2, f64::INFINITY)]
#[case::minus_inf_position(Planted::Position, 0, f64::NEG_INFINITY)]
#[case::nan_position(Planted::Position, 2, f64::NAN)]
fn a_non_finite_coordinate_is_caught_naming_the_particle(
    #[case] place: Planted,
    #[case] component: usize,
    #[case] value: f64,
) {
    let model = common::paper_model(
        LinearDashpot {
            zeta: common::ZETA_PAPER,
        },
        Sheared {
            gdot: common::GDOT_PAPER,
        },
    );
    let mut s =
        common::random_configuration(&model, common::TEMPERATURE_PAPER, &mut common::rng(46));
    assert!(model.check_finite(&s, 0, 0.0).is_ok());
    // The largest finite values pass.
    let mut big = s.clone();
    big.r[5].x = f64::MAX;
    big.p[6].z = -f64::MAX;
    assert!(model.check_finite(&big, 0, 0.0).is_ok());
    let (vectors, what) = match place {
        Planted::Position => (&mut s.r, "position"),
        Planted::Momentum => (&mut s.p, "momentum"),
    };
    vectors[7][component] = value;
    let err = model.check_finite(&s, 12, 0.036).unwrap_err();
    eprintln!("{err}");
    let SimError::BlowUp {
        particle,
        step,
        cause,
        ..
    } = &err
    else {
        panic!("a blow-up, got {err}")
    };
    assert_eq!((*particle, *step), (7, 12));
    assert!(cause.contains(what) && err.to_string().contains("particle 7"));
    // A NaN propagated by a step is caught too.
    let mut s =
        common::random_configuration(&model, common::TEMPERATURE_PAPER, &mut common::rng(47));
    s.r[3].x = f64::NAN;
    let _ = Leapfrog::new().step(&model, &mut s, 0.0, DT);
    assert!(model.check_finite(&s, 1, DT).is_err());
}
