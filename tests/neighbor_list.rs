//! Claim: the Verlet list (`PairSearch::VerletList`, src/granular/neighbors.rs) changes no
//! force: a sheared leapfrog run with it is bitwise the run with all pairs, rebuilds
//! included, because a current list holds every touching pair and visits the pairs in the
//! all-pairs order.
//!
//! The list is rebuilt when 2 max_i |delta_i| + |s - s_0| d >= skin (delta_i the peculiar
//! displacement since the build, s the Lees-Edwards strain). Two runs of N = 300 at
//! phi = 0.6 exercise both terms: a hot random start (the thermal displacements trigger the
//! rebuilds) and a cold, relaxed start at gdot = 2 (the affine shear and the moving images
//! trigger them; the strain passes three integers, where the list's strain reference
//! shifts). The comparison is exact (bit patterns of every position and momentum after
//! every step), so any missed contact, however brief, fails it.
//!
//! Negative controls: a list that is not updated misses contacts after the thermal run, and
//! under a pure affine shear of a cold state (no peculiar displacement at all, so only the
//! strain term can see it) the stale list misses contacts while `is_current` reports it
//! stale: a criterion without the strain term would keep it. And a head-on approach of two
//! spheres just outside the reach shows the factor 2 of the bound is needed and suffices.
//!
//! Planted bugs, each run once: the criterion without the strain term fails the
//! shear-driven run (step 95) and the affine control; the list not sorted into the
//! all-pairs order fails both runs at step 0; max |delta| instead of 2 max |delta| passes
//! the runs (so the head-on test was added) and fails the head-on test. cargo-mutants on
//! `VerletList::is_current` (56 mutants): the survivors of the first round got the d = 2
//! and the s_0 = 3.4 tests below; left are `<=` for `<` (equal except at the bound itself)
//! and `&&` for `||` in `!built || len != N` (equivalent: an unbuilt list is empty).

mod common;

use nalgebra::Vector3;
use noneq::granular::lees_edwards::LeesEdwards;
use noneq::granular::neighbors::{PairSearch, VerletList};
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{Configuration, Granular};
use noneq::integrators::{Integrator, Leapfrog};
use rstest::rstest;

type M = Granular<LinearDashpot, Sheared>;

const N: usize = 300;
const PHI: f64 = 0.6;
const STEPS: u64 = 600;

/// The run's model and start: hot (random overlaps) or cold (relaxed, T = 1e-6).
fn setup(gdot: f64, cold: bool, seed: u64) -> (M, Configuration) {
    let sys = common::model(
        N,
        PHI,
        LinearDashpot { zeta: 0.05 },
        Sheared { gdot },
        PairSearch::AllPairs,
    );
    let mut rng = common::rng(seed);
    let start = common::random_configuration(&sys, common::TEMPERATURE_PAPER, &mut rng);
    let start = if cold {
        common::relax(&sys, &start, 300, 1e-6, &mut rng)
    } else {
        start
    };
    (sys, start)
}

/// The touching pairs (i, j) at `s`, from all pairs.
fn contact_pairs(sys: &M, s: &Configuration) -> Vec<(usize, usize)> {
    sys.contacts(s).iter().map(|c| (c.i, c.j)).collect()
}

/// The pairs a (possibly stale) list visits as touching at `s`.
fn listed_contacts(list: &VerletList, sys: &M, s: &Configuration) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    list.for_each_pair(&sys.cell(s.strain), &s.r, sys.diameter(), |i, j, _| {
        v.push((i, j))
    });
    v
}

/// A sheared N = 300 leapfrog run with the Verlet list is bitwise the all-pairs run after every
/// step, rebuilds included (a thermally and a shear-driven case).
#[rstest]
#[case::thermal(0.2, false, 5)]
#[case::shear_driven(2.0, true, 5)]
fn verlet_list_run_is_the_all_pairs_run_bitwise(
    #[case] gdot: f64,
    #[case] cold: bool,
    #[case] min_rebuilds: u64,
) {
    let (all, start) = setup(gdot, cold, 31);
    let verlet = all.with_search(PairSearch::VerletList);
    let (mut a, mut b) = (start.clone(), start);
    let (mut la, mut lb) = (Leapfrog::new(), Leapfrog::new());
    let dt = common::DT_PAPER;
    let bits = |c: &Configuration| -> Vec<u64> {
        c.r.iter()
            .chain(&c.p)
            .flat_map(|v| v.iter().map(|x| x.to_bits()))
            .chain([c.strain.to_bits()])
            .collect()
    };
    for k in 0..STEPS {
        let t = k as f64 * dt;
        la.step(&all, &mut a, t, dt).expect("stable");
        lb.step(&verlet, &mut b, t, dt).expect("stable");
        assert!(bits(&a) == bits(&b), "step {k}: the runs differ");
    }
    let list = lb.rate().expect("stepped").neighbors();
    let rebuilds = list.rebuilds();
    eprintln!(
        "gdot {gdot}: {rebuilds} builds in {STEPS} steps, {} listed pairs of {}, {} contacts, strain {:.3}",
        list.len(),
        N * (N - 1) / 2,
        contact_pairs(&all, &a).len(),
        a.strain
    );
    assert!(rebuilds >= min_rebuilds, "the run exercised the rebuild");
    assert!(
        rebuilds < STEPS / 5,
        "the skin keeps the list for many steps"
    );
    assert!(
        list.len() < N * (N - 1) / 20,
        "a neighbour list, not all pairs"
    );
    assert!(!contact_pairs(&all, &a).is_empty());
}

/// Negative controls: a list that is never rebuilt misses contacts after a thermal run, and
/// under a pure affine shear only the strain term of the criterion reports it stale.
#[test]
fn stale_verlet_list_misses_contacts() {
    // Thermal motion: a list kept from the start misses contacts after the run.
    let (sys, start) = setup(0.2, false, 32);
    let d = sys.diameter();
    let mut list = VerletList::default();
    list.update(&sys.cell(start.strain), &start.r, d);
    let mut s = start;
    let mut lf = Leapfrog::new();
    for k in 0..STEPS {
        let dt = common::DT_PAPER;
        lf.step(&sys, &mut s, k as f64 * dt, dt).expect("stable");
    }
    let (truth, stale) = (contact_pairs(&sys, &s), listed_contacts(&list, &sys, &s));
    eprintln!(
        "thermal: {} contacts, the stale list finds {}",
        truth.len(),
        stale.len()
    );
    assert!(!list.is_current(&sys.cell(s.strain), &s.r, d));
    assert!(stale.len() < truth.len(), "the stale list misses contacts");

    // Pure affine shear of a cold state: x -> x + ds y, strain + ds. No particle moves in
    // the sheared frame (delta_i = 0 up to round-off), so only the strain term sees it.
    let (sys, cold) = setup(0.2, true, 33);
    let mut list = VerletList::default();
    list.update(&sys.cell(cold.strain), &cold.r, d);
    let ds = 2.0;
    let sheared = Configuration {
        r: cold
            .r
            .iter()
            .map(|r| Vector3::new(r.x + ds * r.y, r.y, r.z))
            .collect(),
        p: cold.p.clone(),
        strain: cold.strain + ds,
    };
    let le: LeesEdwards = sys.cell(sheared.strain);
    let (truth, stale) = (
        contact_pairs(&sys, &sheared),
        listed_contacts(&list, &sys, &sheared),
    );
    eprintln!(
        "affine shear {ds}: {} contacts (before: {}), the stale list finds {}",
        truth.len(),
        contact_pairs(&sys, &cold).len(),
        stale.len()
    );
    assert!(stale.len() < truth.len(), "the stale list misses contacts");
    assert!(
        !list.is_current(&le, &sheared.r, d),
        "the strain term sees it"
    );
    // Small affine strains keep the list (the criterion is not trivially `rebuild`).
    let small = Configuration {
        r: cold
            .r
            .iter()
            .map(|r| Vector3::new(r.x + 0.01 * r.y, r.y, r.z))
            .collect(),
        p: cold.p,
        strain: cold.strain + 0.01,
    };
    assert!(list.is_current(&sys.cell(small.strain), &small.r, d));
}

/// The criterion is the worst case and no looser: two spheres just outside the list's
/// reach, d + skin + 0.01 d apart, approach head-on. Each moving 0.6 skin brings them into
/// contact, and the list must call itself stale (2 x 0.6 skin >= skin); each moving 0.4 skin
/// leaves them apart, and the list stays current. (Planted: the criterion with
/// max |delta| instead of 2 max |delta| keeps the list at 0.6 skin and misses the contact;
/// the sheared runs above do not catch that bug, because two particles rarely both move
/// the maximal distance straight at each other.)
#[test]
fn verlet_criterion_is_the_worst_case_head_on_approach() {
    use noneq::granular::neighbors::VERLET_SKIN;
    let (d, l) = (1.0, 10.0);
    let skin = VERLET_SKIN * d;
    let le = LeesEdwards::new(l, 0.3);
    let gap = d + skin + 0.01 * d;
    let at = |moved: f64| {
        vec![
            Vector3::new(5.0 - 0.5 * gap + moved, 5.0, 5.0),
            Vector3::new(5.0 + 0.5 * gap - moved, 5.0, 5.0),
        ]
    };
    let mut list = VerletList::default();
    list.update(&le, &at(0.0), d);
    assert!(list.is_empty(), "the pair starts outside the reach");
    let touching = at(0.6 * skin);
    assert!(le.displacement(&touching[0], &touching[1]).norm() < d);
    assert!(!list.is_current(&le, &touching, d), "0.6 skin each: stale");
    let apart = at(0.4 * skin);
    assert!(le.displacement(&apart[0], &apart[1]).norm() > d);
    assert!(list.is_current(&le, &apart, d), "0.4 skin each: current");
}

/// The strain term scales with the diameter: d = 2 (skin 0.6), a pair at y_ij = 0.9 d just
/// outside the reach is sheared affinely (no peculiar displacement) into contact at
/// ds = 0.6 (|s - s_0| d = 1.2 >= skin: stale) and stays apart at ds = 0.2 (0.4 < skin:
/// current). (cargo-mutants: `|s - s_0| / d` for `|s - s_0| d` survived every test with
/// d = 1; it fails here.)
#[test]
fn verlet_strain_term_scales_with_the_diameter() {
    use noneq::granular::neighbors::VERLET_SKIN;
    let (d, l) = (2.0, 20.0);
    let skin = VERLET_SKIN * d;
    let (y_ij, reach) = (0.9 * d, d + skin + 0.005 * d);
    let x_ij = -(reach * reach - y_ij * y_ij).sqrt();
    let start = vec![
        Vector3::new(10.0 + x_ij, 9.0 + y_ij, 10.0),
        Vector3::new(10.0, 9.0, 10.0),
    ];
    let s0 = 0.1;
    let mut list = VerletList::default();
    list.update(&LeesEdwards::new(l, s0), &start, d);
    assert!(list.is_empty(), "the pair starts outside the reach");
    let sheared = |ds: f64| -> Vec<Vector3<f64>> {
        start
            .iter()
            .map(|r| Vector3::new(r.x + ds * r.y, r.y, r.z))
            .collect()
    };
    for (ds, touches) in [(0.6, true), (0.2, false)] {
        let (le, r) = (LeesEdwards::new(l, s0 + ds), sheared(ds));
        assert_eq!(le.displacement(&r[0], &r[1]).norm() < d, touches, "ds {ds}");
        assert_eq!(list.is_current(&le, &r, d), !touches, "ds {ds}");
    }
}

/// The displacement the criterion measures is the peculiar one, delta = A(sigma_0) dxi, at
/// any strain: a list built at s_0 = 3.4 (sigma_0 = 0.4 after subtracting round(s_0) = 3), the
/// strain unchanged, one particle moved by (dx, dy, 0) is stale exactly when
/// 2 |(dx, dy)| >= skin = 0.3: (0.16, 0.1) and (-0.3, 0.05) are stale, (0.1, 0.05) and
/// (0, 0.12) are current; the same distances along z alike. A list is also stale for
/// another cutoff or cell. (cargo-mutants: `s_0 + round(s_0)` for sigma_0, `- sigma_0 dy`
/// for `+ sigma_0 dy`, the z term of |delta|^2 changed, and the guard `&&` for `||`
/// survived the tests above; each fails here.)
#[test]
fn verlet_displacement_is_the_peculiar_one_at_any_strain() {
    let (d, l, s0) = (1.0, 10.0, 3.4);
    let le = LeesEdwards::new(l, s0);
    let start = vec![Vector3::new(3.0, 4.0, 5.0), Vector3::new(7.0, 6.0, 5.0)];
    let mut list = VerletList::default();
    list.update(&le, &start, d);
    for (dx, dy, stale) in [
        (0.16, 0.1, true),
        (-0.3, 0.05, true),
        (0.1, 0.05, false),
        (0.0, 0.12, false),
    ] {
        let mut r = start.clone();
        r[0] += Vector3::new(dx, dy, 0.0);
        assert_eq!(list.is_current(&le, &r, d), !stale, "moved ({dx}, {dy})");
        // The same distance along z.
        let mut r = start.clone();
        r[0].z += (dx * dx + dy * dy).sqrt();
        assert_eq!(list.is_current(&le, &r, d), !stale, "moved along z");
    }
    assert!(list.is_current(&le, &start, d));
    assert!(!list.is_current(&le, &start, 1.5 * d), "another cutoff");
    assert!(
        !list.is_current(&LeesEdwards::new(12.0, s0), &start, d),
        "another cell"
    );
}
