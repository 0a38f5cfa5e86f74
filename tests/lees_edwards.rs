//! Claims (docs/physics.md Sec. 2; paper Sec. IV A, Lees-Edwards boundaries with SLLOD (29)):
//! 1. the momentum rate (Split::rate: contact forces incl. the dashpot with the minimum-image
//!    g_ij, and the SLLOD term) is invariant under moving any particle to an equivalent
//!    image: r + L xhat, r + L zhat, r + L yhat + s L xhat (the cell above is displaced by the
//!    offset), and their inverses, for any strain s;
//! 2. the Lees-Edwards cell list and all pairs find the same contact set and the same forces
//!    to round-off;
//! 3. under steady shear the peculiar-momentum profile <p_x>(y) is flat; the lab-frame
//!    velocity profile p_x/m + gdot y is linear with slope gdot;
//! 4. every step leaves every position in the primary cell [0, L)^3 (exact, at every step of
//!    a hot sheared cell whose particles cross all six faces).
//!
//! Tolerances: (1) moving a particle by L rounds its coordinates at eps L; the separation, and
//! so the overlap and the elastic force, change by <= 4 eps L k per pair; the normal changes
//! by <= 4 eps L / r, so the dashpot by zeta |g| 4 eps L / r. Summed over at most n - 1 pairs:
//! IMAGE_TOL = 4 eps L (k + zeta g_max / r_min) (n - 1), evaluated per configuration.
//! (2) the contact sets are compared exactly (both call the same displacement for the pair
//! (i, j), i < j); the force sums differ only in order: <= n_pairs(i) eps max|f|, bounded by
//! SUM_TOL = (n - 1) eps f_max with f_max = k d + zeta g_max.
//! (3) the slope of p_x against y is estimated by pooled least squares in each of BLOCKS
//! time blocks (each 20 time units, several collision times at the sheared temperature); the
//! blocks are treated as independent and the mean slope must be within Z_MAX = 4 standard
//! errors of 0 (a 6e-5 two-sided false-alarm rate for a Gaussian estimator).
//!
//! Negative controls: (1) the wrong image, r + L yhat - s L xhat (offset of strain -s), lies
//! 2 s L (mod L) from a right one and must change the forces by > 0.1 k times that distance
//! (capped at d): O(k d) for generic strains, ~k 5e-6 at s = 0.999999; at s = 0, 1/2 it is a
//! right image; (3) the same estimator applied to the
//! lab-frame velocity finds the slope gdot, many standard errors from 0 (the test has power).

mod common;

use nalgebra::Vector3;
use noneq::dynamics::Split;
use noneq::engine::path::run_steps;
use noneq::granular::neighbors::PairSearch;
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{Configuration, Granular};
use noneq::integrators::Leapfrog;
use rstest::rstest;

const EPS: f64 = f64::EPSILON;
type M = Granular<LinearDashpot, Sheared>;

fn rates(model: &M, s: &Configuration) -> Vec<Vector3<f64>> {
    let mut r = model.new_momentum_rate(s);
    model.momentum_rate(s, 0.0, &mut r);
    r.pdot
}

fn max_diff(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).amax())
        .fold(0.0, f64::max)
}

/// Largest |g| over the contacts and smallest contact separation.
fn g_max_r_min(model: &M, s: &Configuration) -> (f64, f64) {
    let cs = model.contacts(s);
    let g = cs
        .iter()
        .map(|c| model.relative_velocity(c, &s.p).norm())
        .fold(0.0, f64::max);
    let r = cs
        .iter()
        .map(|c| c.rij.norm())
        .fold(f64::INFINITY, f64::min);
    (g, r)
}

/// (1) The SLLOD (29) momentum rate (contact forces with the dashpot, shear term) is invariant to
/// IMAGE_TOL = 4 eps L (k + zeta g_max / r_min) (n - 1) when a particle moves to an equivalent
/// Lees-Edwards image (r +- L xhat, r +- L zhat, r +- (L yhat + s L xhat)) at strains 0 to 3.37.
/// Negative control: the image of strain -s moves the forces by > 0.1 k times its offset.
#[rstest]
#[case(0.0)]
#[case(0.25)]
#[case(0.5)]
#[case(0.1234567)]
#[case(0.871)]
#[case(0.999999)]
#[case(3.37)]
fn forces_invariant_under_reimaging(#[case] strain: f64) {
    let model: M = common::paper_model(
        LinearDashpot { zeta: 0.1 },
        Sheared {
            gdot: common::GDOT_PAPER,
        },
    );
    let mut s = common::random_configuration(&model, 0.1, &mut common::rng(61));
    s.strain = strain;
    let base = rates(&model, &s);
    let l = model.length;
    let off = model.cell(strain).offset();
    let (g_max, r_min) = g_max_r_min(&model, &s);
    let tol =
        4.0 * EPS * l * (model.material.stiffness + 0.1 * g_max / r_min) * (model.n - 1) as f64;
    let images = [
        Vector3::new(l, 0.0, 0.0),
        Vector3::new(-l, 0.0, 0.0),
        Vector3::new(0.0, 0.0, l),
        Vector3::new(0.0, 0.0, -l),
        Vector3::new(off, l, 0.0),
        Vector3::new(-off, -l, 0.0),
        Vector3::new(off + l, l, -l),
    ];
    let (mut worst, mut wrong_min): (f64, f64) = (0.0, f64::INFINITY);
    let mut wrong_max: f64 = 0.0;
    for i in 0..model.n {
        for shift in &images {
            let mut t = s.clone();
            t.r[i] += shift;
            worst = worst.max(max_diff(&base, &rates(&model, &t)));
        }
        // Negative control: the image of strain -s.
        let mut t = s.clone();
        t.r[i] += Vector3::new(-off, l, 0.0);
        let d = max_diff(&base, &rates(&model, &t));
        wrong_min = wrong_min.min(d);
        wrong_max = wrong_max.max(d);
    }
    eprintln!("strain {strain}: max re-imaging change {worst:.3e} (tol {tol:.3e}); wrong image: max change {wrong_max:.3e}");
    assert!(worst < tol, "forces change under re-imaging: {worst:e}");
    // The wrong image sits 2 s L (mod L) away from a right one; the forces must change by at
    // least a tenth of k times that distance (the overlap of a touching pair changes by it).
    let frac = (2.0 * strain).rem_euclid(1.0);
    let dist = (frac.min(1.0 - frac) * l).min(model.material.diameter);
    if dist * model.material.stiffness < tol {
        // s = 0 or 1/2: -s L = s L (mod L), the wrong image is a right one.
        assert!(wrong_max < tol);
    } else {
        assert!(
            wrong_max > 0.1 * model.material.stiffness * dist,
            "wrong image offset not detected: {wrong_max:e}"
        );
    }
}

/// (2) The Lees-Edwards cell list and all pairs find the same contact set exactly and the same
/// forces to SUM_TOL = (n - 1) eps f_max, for N = 500 and N = 60 (four cells) at seven strains from
/// 0 to 7.77.
#[rstest]
#[case::large(500, 0.3)]
#[case::four_cells(60, 0.35)]
fn cell_list_matches_all_pairs(#[case] n: usize, #[case] phi: f64) {
    let all: M = common::model(
        n,
        phi,
        LinearDashpot { zeta: 0.1 },
        Sheared {
            gdot: common::GDOT_PAPER,
        },
        PairSearch::AllPairs,
    );
    let cells = all.with_search(PairSearch::CellList);
    assert!(all.length / all.material.diameter >= 4.0);
    let mut rng = common::rng(62);
    for strain in [0.0, 0.25, 0.5, 0.1234567, 0.6180339, 0.999999, 7.77] {
        let mut s = common::random_configuration(&all, 0.1, &mut rng);
        s.strain = strain;
        let key = |m: &M| {
            let mut v: Vec<(usize, usize)> = m.contacts(&s).iter().map(|c| (c.i, c.j)).collect();
            v.sort();
            v
        };
        let (ka, kc) = (key(&all), key(&cells));
        let (fa, fc) = (rates(&all, &s), rates(&cells, &s));
        let (g_max, _) = g_max_r_min(&all, &s);
        let tol =
            (n - 1) as f64 * EPS * (all.material.stiffness * all.material.diameter + 0.1 * g_max);
        let d = max_diff(&fa, &fc);
        eprintln!("n {n} L {:.3} strain {strain}: {} contacts, max force difference {d:.3e} (tol {tol:.3e})", all.length, ka.len());
        assert!(!ka.is_empty());
        assert_eq!(ka, kc, "contact sets differ at strain {strain}");
        assert!(d < tol, "forces differ by {d:e}");
    }
}

/// (3) Under steady shear (N = 200, phi = 0.2, zeta = 0.1, gdot = 0.2) the peculiar profile p_x/m
/// against y is flat (the mean slope of 10 time blocks within Z_MAX = 4 standard errors of 0) and
/// the lab-frame profile p_x/m + gdot y has slope gdot within 4 standard errors. Negative control:
/// the lab-frame slope is more than 40 standard errors from 0.
#[test]
fn steady_shear_profile_is_flat_in_peculiar_momenta() {
    const N: usize = 200;
    const PHI: f64 = 0.2;
    const ZETA: f64 = 0.1;
    const GDOT: f64 = 0.2;
    const DT: f64 = 0.01;
    const WARMUP: usize = 5_000;
    const BLOCKS: usize = 10;
    const BLOCK_STEPS: usize = 2_000;
    const SAMPLE_EVERY: usize = 10;
    const Z_MAX: f64 = 4.0;
    let model: M = common::model(
        N,
        PHI,
        LinearDashpot { zeta: ZETA },
        Sheared { gdot: GDOT },
        PairSearch::CellList,
    );
    let mut rng = common::rng(63);
    let mut s = common::random_configuration(&model, common::TEMPERATURE_PAPER, &mut rng);
    s = common::relax(&model, &s, 200, common::TEMPERATURE_PAPER, &mut rng);
    let mut lf = Leapfrog::new();
    let mut t = WARMUP as f64 * DT;
    run_steps(
        &model,
        &mut lf,
        &mut s,
        0.0,
        DT,
        WARMUP as u64,
        |_, _, _| {},
    )
    .unwrap();
    let m = model.material.mass;
    let (mut pec, mut lab) = (Vec::new(), Vec::new());
    for _ in 0..BLOCKS {
        let (mut ys, mut px, mut vx) = (Vec::new(), Vec::new(), Vec::new());
        run_steps(
            &model,
            &mut lf,
            &mut s,
            t,
            DT,
            BLOCK_STEPS as u64,
            |k, _, s| {
                if k > 0 && (k - 1) % SAMPLE_EVERY as u64 == 0 {
                    for (r, p) in s.r.iter().zip(&s.p) {
                        ys.push(r.y);
                        px.push(p.x / m);
                        vx.push(p.x / m + GDOT * r.y);
                    }
                }
            },
        )
        .unwrap();
        t += BLOCK_STEPS as f64 * DT;
        pec.push(common::slope(&ys, &px));
        lab.push(common::slope(&ys, &vx));
    }
    let stats = |v: &[f64]| {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, (var / n).sqrt())
    };
    let (mp, sp) = stats(&pec);
    let (ml, sl) = stats(&lab);
    let temp = model.phase_functions(&s).kinetic_temperature;
    eprintln!("steady shear (T_kin = {temp:.3e}): peculiar slope {mp:.3e} +- {sp:.2e} (z = {:.2}); lab slope {ml:.4e} +- {sl:.2e} (gdot = {GDOT})", mp / sp);
    assert!((mp / sp).abs() < Z_MAX, "peculiar profile has a gradient");
    assert!(
        ((ml - GDOT) / sl).abs() < Z_MAX,
        "lab profile slope is not gdot"
    );
    // Negative control: the estimator sees the lab-frame gradient.
    assert!((ml / sl).abs() > 10.0 * Z_MAX);
}

/// Claim 4: every step leaves every position in the primary cell [0, L)^3 (`Model::wrap`,
/// whose fast path skips the shift when a branch-free test finds all particles inside).
/// The paper's sheared cell (N = 18, phi = 0.66, gdot = 0.1) from a hot start (kT = 0.05,
/// 12 times the paper's temperature, so that particles cross every face often) for 2000
/// steps of dt = 0.003; exact check at every step. The test can fail on each axis: it also
/// requires that particles crossed the faces normal to x, y and z (a crossing is a jump of
/// more than L/2 in that coordinate within one step), counted and printed.
#[test]
fn every_step_leaves_the_positions_in_the_primary_cell() {
    const STEPS: u64 = 2000;
    const HOT: f64 = 0.05;
    let model = common::paper_sheared(0.1);
    let l = model.length;
    let mut s = common::random_configuration(&model, HOT, &mut common::rng(64));
    let mut previous = s.r.clone();
    let mut crossings = [0u64; 3];
    let mut outside = Vec::new();
    run_steps(
        &model,
        &mut Leapfrog::new(),
        &mut s,
        0.0,
        0.003,
        STEPS,
        |step, _, x: &Configuration| {
            for (i, (r, r0)) in x.r.iter().zip(&previous).enumerate() {
                for a in 0..3 {
                    if !(0.0..l).contains(&r[a]) {
                        outside.push((step, i, a, r[a]));
                    }
                    crossings[a] += u64::from((r[a] - r0[a]).abs() > 0.5 * l);
                }
            }
            previous.clone_from(&x.r);
        },
    )
    .expect("the hot cell runs");
    eprintln!("face crossings in x, y, z over {STEPS} steps: {crossings:?}");
    assert!(
        outside.is_empty(),
        "outside the cell: {:?}",
        &outside[..outside.len().min(5)]
    );
    assert!(
        crossings.iter().all(|&c| c > 0),
        "no crossing on some axis: {crossings:?}"
    );
}
