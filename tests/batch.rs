//! Claim: an ensemble stepped as a batch (`granular::batch::Batch`, replicas in SIMD lanes)
//! gives every replica exactly the path of the scalar `Granular` + `Leapfrog`, whatever its
//! lane, its lane-mates and the lane width.
//!
//! (a) Lane invariance: replica 0 run in lane 0 of a batch of four, in lane 3 of another
//!     batch (other lane-mates), alone in a partly filled batch, in lane 5 of eight and in
//!     lane 1 of two has the same bits (every position, momentum, strain, and Lambda) after
//!     2000 steps.
//! (b) Agreement with the scalar path: every lane of a batch equals `Granular` + `Leapfrog`
//!     from the same start at every step, bitwise (the batch applies the scalar kernel's
//!     operations in the scalar order in every lane, so no tolerance is needed), with the
//!     all-pairs search and with the default Verlet list (itself bitwise all pairs,
//!     tests/neighbor_list.rs).
//! (c) Negative controls: the same comparison fails for a replica whose Lees-Edwards image
//!     shift is wrong (strain off by 1/2, i.e. the image above displaced by L/2) and for a
//!     start one ulp away (the comparison is exact and the dynamics chaotic, so it can fail).
//! (d) The instruction set (the build's baseline, AVX2, AVX-512 by runtime dispatch) changes no
//!     bit. The baseline is SSE2 in a portable build (`RUSTFLAGS="-C target-cpu=x86-64"`) and
//!     the build host's CPU with the project's .cargo/config.toml; the whole engine's bits
//!     across builds are compared by scripts/instruction-set-check.sh.
//! (e) A non-finite momentum in one replica stops the batch's implicit kick at the sweep that
//!     meets it, as the scalar kick does (tests/stability.rs item 9): the error names that
//!     replica and the particle the scalar step of the same start names, with the scalar
//!     cause ("met a non-finite momentum"), and the replica's state is the scalar step's
//!     last iterate bit for bit. Control: the same batch without the NaN steps. Planted, not
//!     committed: without the stop the batch iterates the NaN lane for all 50 sweeps; it named
//!     the same particle here, but its state after the step differed from the scalar one's,
//!     which fails (e).
//!
//! Two systems: the paper's (N = 18, phi = 0.66, zeta = 0.00045, gdot = 0.2) from canonical
//! starts of their own seeds (`ensemble::granular::prepare`), and a strongly damped
//! (zeta = 0.05) one from hot random starts, where contacts open and close every few steps,
//! particles cross the Lees-Edwards boundaries and the implicit kick of the lanes stops
//! after different numbers of sweeps.
//!
//! Planted bugs, each run once by hand in src/granular/batch.rs (`cargo test --test batch`):
//! - every lane iterating the implicit kick until the slowest converged (no freeze): fails
//!   (a) and (b) in the strongly damped system; the paper's system passes (there the extra
//!   sweeps changed no bit, or the lanes stopped together), which is why the strongly damped
//!   cases exist;
//! - the momenta of a converged lane frozen but not its forces: fails the same two;
//! - lane 0's image offset used for every lane (a lane-mixing bug): fails (a) and (b) in the
//!   strongly damped system (random strains); the canonical starts all have strain 0;
//! - no wrap: fails all three cases of (b), passes (a) (every lane equally wrong);
//! - the dashpot force multiplied by the 0/1 mask instead of selected: passes (a signed zero
//!   never reached a momentum here); the select is kept because only it makes a lane's sums
//!   the scalar sums exactly, not because a test sees the difference.

mod common;

use noneq::granular::batch::{Batch, InstructionSet};
use noneq::granular::lanes::Lanes;
use noneq::granular::neighbors::PairSearch;
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{paper, Configuration, Granular};
use noneq::integrators::{Integrator, Leapfrog};
use rstest::rstest;
use simba::simd::{AutoF64x2, AutoF64x4, AutoF64x8};

type M = Granular<LinearDashpot, Sheared>;

/// Steps of each comparison (t = 6 at the paper's dt).
const STEPS: u64 = 2000;

/// The two systems and their starts: the paper's from canonical starts (streams of seed
/// 90), and a strongly damped one from hot random starts.
fn system(strong: bool, search: PairSearch) -> (M, Vec<Configuration>) {
    if strong {
        let sys = common::model(
            paper::N,
            paper::VOLUME_FRACTION,
            LinearDashpot { zeta: 0.05 },
            Sheared { gdot: 0.2 },
            search,
        );
        let starts = (0..8)
            .map(|i| common::random_configuration(&sys, 0.004, &mut common::rng(300 + i)))
            .collect();
        (sys, starts)
    } else {
        let sys = paper::system(
            LinearDashpot { zeta: paper::ZETA },
            Sheared { gdot: paper::GDOT1 },
        )
        .with_search(search);
        (
            sys,
            (0..8).map(|i| common::paper_canonical(90, i)).collect(),
        )
    }
}

/// Bit patterns of a state's positions and momenta.
fn phase_bits(c: &Configuration) -> Vec<u64> {
    c.r.iter()
        .chain(&c.p)
        .flat_map(|x| x.iter().map(|v| v.to_bits()))
        .collect()
}

/// Bit patterns of a state, strain included.
fn bits(c: &Configuration) -> Vec<u64> {
    let mut b = phase_bits(c);
    b.push(c.strain.to_bits());
    b
}

/// Replica 0's state and Lambda after [`STEPS`] steps in lane `lane` of a batch of width
/// `T::LANES` whose other lanes hold `mates` (as many as fit; fewer leave the batch partly
/// filled).
fn replica_in_lane<T: Lanes>(
    sys: &M,
    starts: &[Configuration],
    lane: usize,
    mates: &[usize],
) -> (Vec<u64>, u64) {
    let mut others = mates.iter().map(|&k| starts[k].clone());
    let filled = (lane + 1).max((mates.len() + 1).min(T::LANES));
    let replicas: Vec<Configuration> = (0..filled)
        .map(|k| {
            if k == lane {
                starts[0].clone()
            } else {
                others.next().expect("enough lane-mates")
            }
        })
        .collect();
    let mut batch = Batch::<T>::load(&replicas);
    for k in 0..STEPS {
        batch
            .step(sys, k as f64 * paper::DT, paper::DT)
            .expect("stable");
    }
    let lambda = batch.contraction(sys, lane).expect("stepped");
    (bits(&batch.replica(lane)), lambda.to_bits())
}

/// (a) Replica 0 has the same bits in any lane of any batch, with any lane-mates.
#[rstest]
#[case::paper(false)]
#[case::strong_dashpot(true)]
fn a_replica_does_not_depend_on_its_lane(#[case] strong: bool) {
    let (sys, starts) = system(strong, PairSearch::AllPairs);
    let reference = replica_in_lane::<AutoF64x4>(&sys, &starts, 0, &[1, 2, 3]);
    let placements = [
        (
            "lane 3 of 4, other mates",
            replica_in_lane::<AutoF64x4>(&sys, &starts, 3, &[4, 5, 6]),
        ),
        (
            "alone in a batch of 4",
            replica_in_lane::<AutoF64x4>(&sys, &starts, 0, &[]),
        ),
        (
            "lane 2 of a partly filled batch of 4",
            replica_in_lane::<AutoF64x4>(&sys, &starts, 2, &[7, 1]),
        ),
        (
            "lane 5 of 8",
            replica_in_lane::<AutoF64x8>(&sys, &starts, 5, &[1, 2, 3, 4, 5, 6, 7]),
        ),
        (
            "lane 1 of 2",
            replica_in_lane::<AutoF64x2>(&sys, &starts, 1, &[6]),
        ),
    ];
    for (name, got) in placements {
        assert!(
            got == reference,
            "replica 0 {name} differs from lane 0 of 4"
        );
    }
}

/// What [`batch_against_scalar`] counts.
struct Disagreement {
    /// Steps at which some lane's positions or momenta differ from its scalar run.
    phase: u64,
    /// Steps at which some lane's strain or Lambda differs.
    strain_or_lambda: u64,
    /// Lees-Edwards crossings of the scalar runs (so the wrap was exercised).
    crossings: usize,
}

/// A batch loaded with `batch_starts` against the scalar leapfrog runs of `starts`, lane by
/// lane, at each of [`STEPS`] steps.
fn batch_against_scalar<T: Lanes>(
    sys: &M,
    starts: &[Configuration],
    batch_starts: &[Configuration],
) -> Disagreement {
    let mut batch = Batch::<T>::load(batch_starts);
    let mut scalar: Vec<(Configuration, Leapfrog<_>)> = starts
        .iter()
        .map(|c| (c.clone(), Leapfrog::new()))
        .collect();
    let mut d = Disagreement {
        phase: 0,
        strain_or_lambda: 0,
        crossings: 0,
    };
    for k in 0..STEPS {
        let t = k as f64 * paper::DT;
        batch.step(sys, t, paper::DT).expect("stable");
        let (mut same, mut same_rest) = (true, true);
        for (lane, (c, lf)) in scalar.iter_mut().enumerate() {
            let before = c.r.clone();
            lf.step(sys, c, t, paper::DT).expect("stable");
            d.crossings += before
                .iter()
                .zip(&c.r)
                .filter(|(a, b)| (*a - *b).amax() > 0.5 * sys.length)
                .count();
            let lambda = Integrator::<M>::contraction(lf, sys, c, t + paper::DT);
            let b = batch.replica(lane);
            same &= phase_bits(&b) == phase_bits(c);
            same_rest &= b.strain.to_bits() == c.strain.to_bits()
                && batch.contraction(sys, lane).map(f64::to_bits) == Some(lambda.to_bits());
        }
        d.phase += u64::from(!same);
        d.strain_or_lambda += u64::from(!same_rest);
    }
    d
}

/// (b) Every lane is the scalar path, bitwise, at every step: both systems, all pairs and
/// the Verlet list, lane widths 2, 4 and 8 (a partly filled batch of 8).
#[rstest]
#[case::paper_all_pairs(false, PairSearch::AllPairs)]
#[case::paper_verlet_list(false, PairSearch::VerletList)]
#[case::strong_dashpot_all_pairs(true, PairSearch::AllPairs)]
fn b_every_lane_is_the_scalar_path(#[case] strong: bool, #[case] search: PairSearch) {
    let (sys, starts) = system(strong, search);
    for (width, d) in [
        (
            2,
            batch_against_scalar::<AutoF64x2>(&sys, &starts[..2], &starts[..2]),
        ),
        (
            4,
            batch_against_scalar::<AutoF64x4>(&sys, &starts[2..6], &starts[2..6]),
        ),
        (
            8,
            batch_against_scalar::<AutoF64x8>(&sys, &starts[..7], &starts[..7]),
        ),
    ] {
        assert_eq!(
            d.phase, 0,
            "width {width}: {} of {STEPS} steps differ",
            d.phase
        );
        assert_eq!(
            d.strain_or_lambda, 0,
            "width {width}: strain or Lambda differ"
        );
        if strong {
            assert!(
                d.crossings > 0,
                "width {width}: no boundary crossing exercised"
            );
        }
    }
}

/// (c) The comparison of (b) fails for a wrong image shift (one lane's strain off by 1/2,
/// the image above displaced by L/2; the strongly damped system, whose particles cross the
/// boundaries) and for a start one ulp away in one momentum (the paper's weakly damped,
/// chaotic system: the difference grows; in the strongly damped one it is absorbed by
/// round-off within 4 steps).
#[rstest]
#[case::wrong_image_shift(false)]
#[case::one_ulp(true)]
fn c_the_comparison_fails_for_a_wrong_batch(#[case] ulp: bool) {
    let (sys, starts) = system(!ulp, PairSearch::AllPairs);
    let starts = &starts[..4];
    let mut wrong = starts.to_vec();
    if ulp {
        wrong[1].p[0].x = f64::from_bits(wrong[1].p[0].x.to_bits() + 1);
    } else {
        wrong[1].strain += 0.5;
    }
    let d = batch_against_scalar::<AutoF64x4>(&sys, starts, &wrong);
    eprintln!("{} of {STEPS} steps differ", d.phase);
    assert!(
        d.phase > STEPS / 2,
        "only {} of {STEPS} steps differ",
        d.phase
    );
}

/// (d) The instruction set does not change a bit: the batch run compiled for AVX2 and for
/// AVX-512 (runtime dispatch, `Batch::run`) equals the build's baseline run, every lane, at
/// widths 4 and 8. Where the CPU lacks a set, `Batch::run` falls back to the baseline and
/// the case compares the baseline with itself (the test prints which sets ran).
#[test]
fn d_the_instruction_set_does_not_change_a_bit() {
    let (sys, starts) = system(true, PairSearch::AllPairs);
    fn lanes_after<T: Lanes>(
        sys: &M,
        starts: &[Configuration],
        isa: InstructionSet,
    ) -> Vec<Vec<u64>> {
        let mut batch = Batch::<T>::load(&starts[..T::LANES]);
        batch.run(sys, 0.0, paper::DT, STEPS, isa).expect("stable");
        (0..T::LANES).map(|k| bits(&batch.replica(k))).collect()
    }
    for isa in [InstructionSet::Avx2, InstructionSet::Avx512] {
        eprintln!("{isa:?} available: {}", isa.available());
        assert!(
            lanes_after::<AutoF64x4>(&sys, &starts, isa)
                == lanes_after::<AutoF64x4>(&sys, &starts, InstructionSet::Baseline),
            "{isa:?}, 4 lanes"
        );
        assert!(
            lanes_after::<AutoF64x8>(&sys, &starts, isa)
                == lanes_after::<AutoF64x8>(&sys, &starts, InstructionSet::Baseline),
            "{isa:?}, 8 lanes"
        );
    }
}

/// (e) A NaN in p_x of one particle of replica 2 of a batch of four stops the step in its
/// implicit kick, naming replica 2 and the particle the scalar step names. The particle is
/// the last one that touches (at the step's start or end) with no partner below it: the
/// scalar kick stops when the NaN has reached its partners only, so it names that particle.
/// Here that is particle 1, so a kick that went on could name only particle 0 instead, and
/// the batch without the stop named 1 too: the comparison of the states after the failed
/// step (bit for bit, NaN included) is what tells a kick that went on.
#[test]
fn e_a_non_finite_momentum_stops_the_batch_naming_its_replica() {
    let (sys, starts) = system(false, PairSearch::AllPairs);
    let mut replicas = starts[..4].to_vec();
    let mut control = Batch::<AutoF64x4>::load(&replicas);
    control
        .step(&sys, 0.0, paper::DT)
        .expect("the control steps");
    let pairs = common::touching_pairs(&sys, &replicas[2], &control.replica(2));
    let planted = common::last_without_lower_partner(&pairs);
    replicas[2].p[planted].x = f64::NAN;
    let mut alone = replicas[2].clone();
    let scalar = Leapfrog::new()
        .step(&sys, &mut alone, 0.0, paper::DT)
        .expect_err("NaN stops the scalar step");
    let mut batch = Batch::<AutoF64x4>::load(&replicas);
    let batched = batch
        .step(&sys, 0.0, paper::DT)
        .expect_err("NaN stops the batch step");
    eprintln!("NaN planted at particle {planted}\nscalar: {scalar}\nbatch: {batched}");
    let (
        noneq::error::SimError::BlowUp {
            particle: scalar_particle,
            ..
        },
        noneq::error::SimError::BlowUp {
            particle, cause, ..
        },
    ) = (&scalar, &batched)
    else {
        panic!("two blow-ups, got {scalar} and {batched}")
    };
    assert_eq!(*scalar_particle, planted, "{scalar}");
    assert!(cause.contains("batch replica 2"), "{batched}");
    assert!(cause.contains("met a non-finite momentum"), "{batched}");
    assert_eq!(particle, scalar_particle, "{batched} against {scalar}");
    // Stopped at the same sweep: the replica's momenta, NaN where the scalar's are, are the
    // scalar kick's last iterate bit for bit (a kick that went on would spread the NaN).
    let nan_at = |c: &Configuration| -> Vec<usize> {
        (0..c.p.len()).filter(|&i| c.p[i].x.is_nan()).collect()
    };
    eprintln!(
        "NaN momenta: scalar {:?}, batch {:?}",
        nan_at(&alone),
        nan_at(&batch.replica(2))
    );
    assert_eq!(bits(&batch.replica(2)), bits(&alone));
}
