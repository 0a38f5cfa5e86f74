//! Claim: the shortcuts of the fast step change no value the engine records.
//!
//! (a) Lambda from the step: the path loop takes Lambda after every step from the
//!     integrator (`Integrator::contraction`); the leapfrog answers from the contact list its
//!     implicit kick left (`Split::rate_contraction`) instead of a second pair search. Along
//!     sheared, dissipative trajectories (the paper's N = 18 system with all pairs, and
//!     N = 200 at phi = 0.6 with the cell list) it equals `Model::contraction` of the state
//!     the step returned, exactly, at every step (more than half of the steps have
//!     contacts, and with zeta = 0.05 from a random start contacts open and close often, so
//!     a stale contact list, e.g. the one of the step's start, would differ).
//! (b) The Metropolis pair-energy cache: tests/ensemble_canonical.rs (e).

mod common;

use noneq::dynamics::Model;
use noneq::granular::neighbors::PairSearch;
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{paper, Granular};
use noneq::integrators::{Integrator, Leapfrog};
use rstest::rstest;

#[rstest]
#[case::paper_all_pairs(paper::N, paper::VOLUME_FRACTION, PairSearch::AllPairs, 3000)]
#[case::cell_list(200, 0.6, PairSearch::CellList, 300)]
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
