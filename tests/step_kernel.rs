//! Claim: the shortcuts of the fast step change no value the engine records.
//!
//! (a) Lambda from the step: the path loop takes Lambda after every step from the
//!     integrator (`Integrator::contraction`); the leapfrog answers from the contact list its
//!     implicit kick left (`Split::rate_contraction`) instead of a second pair search. Along
//!     sheared, dissipative trajectories (the paper's N = 18 system with all pairs, and
//!     N = 200 at phi = 0.6 with the cell list and with the Verlet list) it equals `Model::contraction` of the state
//!     the step returned, exactly, at every step (more than half of the steps have
//!     contacts, and with zeta = 0.05 from a random start contacts open and close often, so
//!     a stale contact list, e.g. the one of the step's start, would differ).
//! (b) The Metropolis pair-energy cache: tests/ensemble_canonical.rs (e).
//! (e) The implicit kick's starting guess (the dashpot forces of the last three kicks
//!     extrapolated, `granular::ViscousHistory`) reaches the kick's round-off stopping rule
//!     in fewer dashpot sums than the last value alone (2 per kick at the paper's
//!     parameters: the first change h |dF_vis| ~ h zeta |dg| ~ 1e-10 is above the bound, the
//!     second, q ~ 4e-5 times smaller, below it). With the extrapolation's error
//!     O((omega dt)^3) the first change is already below the bound except where a contact
//!     opens or closes. Gate: at most KICK_SWEEPS_MAX sums per kick along the paper's run;
//!     the fixed point itself is (c)'s. Planted: the guess with the last value alone gives
//!     2.00 and fails. At the paper-scale dt = 0.01 (second case) the extrapolated guess
//!     takes 2.35 sums, and the gate is against a guess without the dashpot's memory (3.00);
//!     there the last value alone would take 2.11 (KICK_SWEEPS_MAX_PAPER_SCALE).
//! (d) The phase functions remembered per thread (`Granular::phase_functions_at`: the path
//!     loop and the recorder ask for the same output point up to three times) are bitwise
//!     those evaluated afresh (`Granular::evaluate_phase_functions`), at every step of a
//!     sheared run, whatever was asked before: the same point again, another model (the
//!     conjugate), another time (with a spring ramp k(t)), or a point that differs from the remembered one in a single
//!     coordinate (one position by 1e-9 d, one momentum scaled by 1.5, the strain by 1e-9).
//!     A memo keyed on less than the whole point would return the stale values there.
//! (f) The phase functions of an output point from the step: at an output time the path loop
//!     lets the integrator hand the model what its last step computed there
//!     (`Integrator::at_output`, `Split::remember_point`); the granular leapfrog keeps the
//!     phase functions summed over the contact list its implicit kick left
//!     (`Granular::phase_functions_of_contacts`), so the observables and I of the point need
//!     no pair search. Along the runs of (a) (all pairs, cell list, Verlet list; the
//!     event-timed tangent leapfrog; a spring ramp k(t)) what `phase_functions_at` then
//!     returns is bitwise `evaluate_phase_functions` at every step, with no pass over the pairs
//!     (`phase_function_pair_passes` unchanged). Control: the contacts of
//!     the step's start (a stale rate) differ at every step (printed: 1000 of 1000 at N = 18).
//!     Planted: the kept values taken at t = 0 instead of the output time (the ramp case
//!     fails); the leapfrog's `at_output` doing nothing (the four leapfrog cases fail on the
//!     pass count). The path loop makes the call: a path tracking I = beta H over 10 output
//!     times runs one pass over the pairs, at its start (planted: without the call, 11).

mod common;

use noneq::dynamics::Model;
use noneq::granular::neighbors::PairSearch;
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{paper, Granular};
use noneq::integrators::{Integrator, Leapfrog};
use rstest::rstest;

/// (a) Lambda taken from the leapfrog's own contact list equals `Model::contraction` of the
/// state the step returned, exactly, at every step of sheared dissipative runs.
#[rstest]
#[case::paper_all_pairs(paper::N, paper::VOLUME_FRACTION, PairSearch::AllPairs, 3000)]
#[case::cell_list(200, 0.6, PairSearch::CellList, 300)]
#[case::verlet_list(200, 0.6, PairSearch::VerletList, 300)]
fn leapfrog_lambda_from_the_step_is_the_models_lambda(
    #[case] n: usize,
    #[case] phi: f64,
    #[case] search: PairSearch,
    #[case] steps: u64,
) {
    // A strong dashpot (zeta = 0.05) so that contacts open and close often.
    let sys = common::model(
        n,
        phi,
        LinearDashpot { zeta: 0.05 },
        Sheared { gdot: 0.2 },
        search,
    );
    let mut c = common::random_configuration(&sys, 0.004, &mut common::rng(11));
    let mut lf = Leapfrog::new();
    let dt = paper::DT;
    let mut touching = 0;
    for k in 0..steps {
        let t = (k + 1) as f64 * dt;
        lf.step(&sys, &mut c, k as f64 * dt, dt).expect("stable");
        let from_step =
            Integrator::<Granular<LinearDashpot, Sheared>>::contraction(&lf, &sys, &c, t);
        let model = sys.contraction(&c, t);
        assert_eq!(
            from_step.to_bits(),
            model.to_bits(),
            "step {k}: {from_step} vs {model}"
        );
        touching += usize::from(model != 0.0);
    }
    assert!(touching as u64 > steps / 2, "the check ran on contacts");
}

/// (f) The phase functions the leapfrog (or its event-timed tangent) keeps at an output point
/// are bitwise the fresh evaluation at every step, and those of the contacts of the step's
/// start are not.
#[rstest]
#[case::paper_all_pairs(paper::N, paper::VOLUME_FRACTION, PairSearch::AllPairs, false, false)]
#[case::paper_verlet_tangent(paper::N, paper::VOLUME_FRACTION, PairSearch::VerletList, true, false)]
#[case::paper_verlet_ramp(paper::N, paper::VOLUME_FRACTION, PairSearch::VerletList, false, true)]
#[case::cell_list(200, 0.6, PairSearch::CellList, false, false)]
#[case::verlet_list(200, 0.6, PairSearch::VerletList, false, false)]
fn output_phase_functions_from_the_step_are_the_fresh_ones(
    #[case] n: usize,
    #[case] phi: f64,
    #[case] search: PairSearch,
    #[case] tangent: bool,
    #[case] ramp: bool,
) {
    use noneq::dynamics::LeapfrogTangent;
    use noneq::granular::options::SpringRamp;
    use noneq::granular::phase_functions::phase_function_pair_passes;
    let sys = common::model(
        n,
        phi,
        LinearDashpot { zeta: 0.05 },
        Sheared { gdot: 0.2 },
        search,
    );
    let mut c = common::random_configuration(&sys, 0.004, &mut common::rng(13));
    // k(t) from 1 to 2 over the run: the kept values must use k at the output time.
    let sys = sys.with_spring(SpringRamp::new(
        sys.material,
        if ramp { 2.0 } else { 1.0 },
        1.0,
    ));
    let steps = if n == paper::N { 1000 } else { 200 };
    let mut lf = Leapfrog::new();
    let mut tl = sys.tangent_leapfrog::<true>(c.clone());
    let dt = paper::DT;
    let bits = |f: noneq::granular::phase_functions::PhaseFunctions| format!("{f:?}");
    let mut stale_differs = 0;
    for k in 0..steps {
        let t = f64::from(k + 1) * dt;
        let before = sys.contacts(&c);
        if tangent {
            tl.step(&sys, &mut c, f64::from(k) * dt, dt)
                .expect("stable");
            tl.at_output(&sys, &c, t);
        } else {
            lf.step(&sys, &mut c, f64::from(k) * dt, dt)
                .expect("stable");
            lf.at_output(&sys, &c, t);
        }
        let fresh = bits(sys.evaluate_phase_functions(&c, t));
        let passes = phase_function_pair_passes();
        assert_eq!(bits(sys.phase_functions_at(&c, t)), fresh, "step {k}");
        assert_eq!(
            phase_function_pair_passes(),
            passes,
            "step {k}: a pair pass at the output point"
        );
        stale_differs +=
            usize::from(bits(sys.phase_functions_of_contacts(&c, t, &before)) != fresh);
    }
    eprintln!("the contacts of the step's start differ at {stale_differs} of {steps} steps");
    assert_eq!(
        stale_differs, steps as usize,
        "a stale contact list went unnoticed"
    );
}

/// Residual bound of the implicit kick, in units of eps max_i |p'_i|_inf: the stopping rule
/// leaves q/(1-q) |dp| <= 2 eps |p|, the last update p_start + h F rounds each component
/// (<= 1 eps |p| plus h |F| eps), and the residual computed here rounds the same terms
/// again; 8 leaves a factor 2 for the x component's extra shear term.
const KICK_RESIDUAL_EPS: f64 = 8.0;

/// Largest mean number of dashpot sums per implicit kick along the paper's run with the
/// extrapolated guess: measured 1.21 (printed); the last value alone takes 2.00, a guess
/// without the dashpot's memory 3.
const KICK_SWEEPS_MAX: f64 = 1.6;

/// The same at the paper-scale step dt = 0.01 (`noneq::scenes::PAPER_SCALE_DT`): measured
/// 2.35 (printed; 900 kicks). The guess's error grows like dt^3 and the stopping bound
/// 2 eps |p| (1 - q)/q tightens like 1/dt (q ~ h zeta z/m), so at 3.3x the step the first
/// change is ~120x further from the bound and most kicks take a second sum. 2.6 is 0.25
/// above the measured mean, against a spread of 2.28-2.38 per start over 300 steps (eight
/// starts, streams (83, 0..7), measured once; the mean of three then varies by ~0.03), and
/// fails a guess without the dashpot's memory (planted: F_vis guessed 0 with F_el kept,
/// 3.00 here and 2.00 at the paper's dt, where KICK_SWEEPS_MAX's 3 is the guess p_start
/// without F_el either). It does not fail the last value alone, which at this step takes fewer sums than the
/// extrapolation (planted: 2.11; the linear extrapolation 2.19): the three-point
/// extrapolation amplifies the jumps of the dashpot forces at contact events (coefficients
/// 3, -3, 1), and at dt = 0.01 those outweigh the smooth part it gains on (VERIFICATION.md
/// "Speed", fourth round).
const KICK_SWEEPS_MAX_PAPER_SCALE: f64 = 2.6;

/// (e) Along the paper's sheared run (three canonical starts at beta = 250, gdot = 0.2,
/// `steps` steps of `dt` each) the implicit kick needs at most `max` dashpot sums on
/// average, at the paper's dt and at the paper-scale one.
#[rstest]
#[case::paper_dt(paper::DT, 1000, KICK_SWEEPS_MAX)]
#[case::paper_scale_dt(noneq::scenes::PAPER_SCALE_DT, 300, KICK_SWEEPS_MAX_PAPER_SCALE)]
fn the_extrapolated_guess_saves_dashpot_sums(
    #[case] dt: f64,
    #[case] steps: u32,
    #[case] max: f64,
) {
    let sys = paper::system(LinearDashpot { zeta: paper::ZETA }, Sheared { gdot: 0.2 });
    let (mut kicks, mut sweeps) = (0, 0);
    for i in 0..3 {
        let mut c = common::paper_canonical(83, i);
        let mut lf = Leapfrog::new();
        for k in 0..steps {
            lf.step(&sys, &mut c, f64::from(k) * dt, dt)
                .expect("stable");
        }
        let (k, s) = lf.rate().expect("stepped").implicit_sweeps();
        kicks += k;
        sweeps += s;
    }
    let mean = sweeps as f64 / kicks as f64;
    println!("dt = {dt}: {mean:.3} dashpot sums per implicit kick ({kicks} kicks)");
    assert!(mean <= max, "{mean}");
}

/// (c) The implicit dashpot kick converges to its fixed point: along the leapfrog's own run
/// (the kick started from the guess the step leaves, p_start + h (F_el + F_vis of the last
/// kick)), p' satisfies p' = p_start + h [F(r', p') - gdot p'_y xhat] to round-off at every
/// step. Negative control: the explicit update p_start + h [F(r', p_start) - ...] (one
/// sweep from p_start, the guess without the dashpot's memory) misses it by orders of
/// magnitude at the same steps.
#[test]
fn implicit_kick_reaches_its_fixed_point() {
    use noneq::dynamics::Split;
    let sys = common::model(
        paper::N,
        paper::VOLUME_FRACTION,
        LinearDashpot { zeta: 0.05 },
        Sheared { gdot: 0.2 },
        PairSearch::AllPairs,
    );
    let mut c = common::random_configuration(&sys, 0.004, &mut common::rng(12));
    let mut lf = Leapfrog::new();
    let (dt, h) = (paper::DT, 0.5 * paper::DT);
    let mut v = c.clone();
    let (mut worst, mut explicit_best) = (0.0f64, f64::INFINITY);
    for k in 0..2000u64 {
        let t = k as f64 * dt;
        lf.step(&sys, &mut c, t, dt).expect("stable");
        // Replay the next step's first half kick and drift, then its implicit kick.
        let mut rate = lf.rate().expect("stepped").clone();
        let mut s = c.clone();
        sys.kick(&mut s, &rate, h);
        sys.drift(&mut s, t + dt, dt);
        sys.wrap(&mut s);
        let start = s.p.clone();
        sys.implicit_kick(&mut s, t + 2.0 * dt, h, &mut rate)
            .expect("converges");
        let residual = |p: &[nalgebra::Vector3<f64>], v: &mut noneq::granular::Configuration| {
            let mut at = s.clone();
            at.p = p.to_vec();
            sys.velocity(&at, t + 2.0 * dt, v);
            let scale = p.iter().map(|x| x.amax()).fold(f64::MIN_POSITIVE, f64::max);
            let r = p
                .iter()
                .zip(&start)
                .zip(&v.p)
                .map(|((p, p0), f)| (p - p0 - h * f).amax())
                .fold(0.0, f64::max);
            r / (f64::EPSILON * scale)
        };
        worst = worst.max(residual(&s.p, &mut v));
        let mut explicit = s.clone();
        explicit.p = start.clone();
        sys.velocity(&explicit, t + 2.0 * dt, &mut v);
        let once: Vec<_> = start.iter().zip(&v.p).map(|(p0, f)| p0 + h * f).collect();
        if !sys.contacts(&s).is_empty() {
            explicit_best = explicit_best.min(residual(&once, &mut v));
        }
    }
    eprintln!(
        "implicit kick residual: at most {worst:.2} eps |p|; one explicit sweep: at least {explicit_best:.3e} eps |p|"
    );
    assert!(worst <= KICK_RESIDUAL_EPS, "residual {worst} eps");
    assert!(
        explicit_best > 100.0 * KICK_RESIDUAL_EPS,
        "the control misses"
    );
}

/// (d) The per-thread memo of the phase functions returns exactly the fresh evaluation at
/// every step of a sheared run, also right after another model, another time or a point one
/// coordinate away was evaluated.
#[test]
fn remembered_phase_functions_are_the_fresh_ones() {
    let sys = common::model(
        paper::N,
        paper::VOLUME_FRACTION,
        LinearDashpot { zeta: 0.05 },
        Sheared { gdot: 0.2 },
        PairSearch::VerletList,
    );
    let conjugate = sys.conjugate();
    // k(t) from 1 to 2 over one time unit: its phase functions depend on the time.
    let ramped = sys.with_spring(noneq::granular::options::SpringRamp::new(
        sys.material,
        2.0,
        1.0,
    ));
    let mut c = common::random_configuration(&sys, 0.004, &mut common::rng(12));
    let mut lf = Leapfrog::new();
    let dt = paper::DT;
    let bits = |f: noneq::granular::phase_functions::PhaseFunctions| format!("{f:?}");
    for k in 0..300u32 {
        let t = f64::from(k + 1) * dt;
        lf.step(&sys, &mut c, f64::from(k) * dt, dt)
            .expect("stable");
        let fresh = bits(sys.evaluate_phase_functions(&c, t));
        let mut neighbours = Vec::new();
        let mut moved = c.clone();
        moved.r[(k as usize) % paper::N].y += 1e-9;
        neighbours.push(moved);
        let mut faster = c.clone();
        faster.p[(k as usize) % paper::N].x *= 1.5;
        neighbours.push(faster);
        let mut strained = c.clone();
        strained.strain += 1e-9;
        neighbours.push(strained);
        for other in &neighbours {
            assert_eq!(
                bits(sys.phase_functions_at(other, t)),
                bits(sys.evaluate_phase_functions(other, t))
            );
            assert_eq!(
                bits(sys.phase_functions_at(&c, t)),
                fresh,
                "step {k}: stale after a neighbour point"
            );
        }
        assert_eq!(
            bits(sys.phase_functions_at(&c, t)),
            fresh,
            "step {k}: asked twice"
        );
        assert_eq!(
            bits(conjugate.phase_functions_at(&c, t)),
            bits(conjugate.evaluate_phase_functions(&c, t)),
            "step {k}: the conjugate at the same point"
        );
        assert_eq!(
            bits(sys.phase_functions_at(&c, t)),
            fresh,
            "step {k}: after the conjugate"
        );
        assert_eq!(
            bits(sys.phase_functions_at(&c, t + dt)),
            bits(sys.evaluate_phase_functions(&c, t + dt))
        );
        assert_eq!(
            bits(sys.phase_functions_at(&c, t)),
            fresh,
            "step {k}: after another time"
        );
        for time in [t, t + dt] {
            assert_eq!(
                bits(ramped.phase_functions_at(&c, time)),
                bits(ramped.evaluate_phase_functions(&c, time)),
                "step {k}: a ramped spring at another time"
            );
        }
        assert_ne!(
            bits(sys.phase_functions_at(&neighbours[1], t)),
            fresh,
            "the scaled momentum changes the phase functions"
        );
    }
}

/// (f) The path loop hands each output point to the integrator (`Integrator::at_output`): a
/// paper-system path tracking I = beta H (the loop evaluates I at every stretch end) over 10
/// output times runs one pass over the pairs, at the start, where no step has run yet.
/// Planted: the path loop without the call runs 11.
#[test]
fn the_path_loop_takes_output_points_from_the_step() {
    use noneq::engine::path::{run_path, FixedSteps, LastPoint};
    use noneq::granular::phase_functions::phase_function_pair_passes;
    use noneq::identities::BetaH;
    use noneq::protocol::{Segment, Stretch};
    let sys = paper::system(LinearDashpot { zeta: paper::ZETA }, Sheared { gdot: 0.2 });
    let mut c = common::paper_canonical(84, 0);
    let stretches = (0..10)
        .map(|k| Stretch {
            start: f64::from(k) * 10.0 * paper::DT,
            steps: 10,
            dt: paper::DT,
        })
        .collect();
    let segments = [Segment {
        gdot: 0.2,
        stretches,
    }];
    let passes = phase_function_pair_passes();
    run_path(
        |_| sys,
        &mut Leapfrog::new(),
        &BetaH(paper::BETA),
        &FixedSteps,
        &segments,
        &mut c,
        &mut LastPoint(None),
    )
    .expect("stable");
    assert_eq!(phase_function_pair_passes() - passes, 1);
}
