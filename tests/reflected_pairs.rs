//! Claim (docs/physics.md 3.6, "Reflected pairs"): starts drawn in reflected pairs
//! (`start.reflected_pairs`: sample 2k+1 starts at the mirror image x -> -x, p_x -> -p_x of
//! sample 2k's start) are an exact variance reduction for sheared responses.
//!
//! 1. Deterministic: the image is exactly the mirror image (x' = -x wrapped, p'_x = -p_x,
//!    every other coordinate bitwise equal), H is invariant and sigma_xy and Omega_eq(0)
//!    (elastic SLLOD at gdot1 = 0.2, where Omega_eq = -beta V gdot1 sigma_xy) change sign,
//!    so a pair's Omega(0) sums to 0 to round-off (PAIR_ROUNDOFF). Through the scene runner
//!    the same holds for the recorded sigma_xy(0) and Omega(0) of every pair. Negative
//!    control: a mirror of the positions alone (p_x kept) leaves the kinetic stress, and the
//!    pair's Omega(0) does not cancel.
//! 2. Statistical: with the paper's dashpot at gdot1 = 0.02, 1000 samples (500 pairs), the
//!    runner's errors are those of the pair means (compared with the per-sample series to
//!    1e-12 relative; its IFT average is the mean of every sample's weight), far below the error the same samples would have as independent
//!    draws, and the estimates are unbiased: the exact Lees-Edwards response
//!    `stress_xy_ttcf_le` agrees with the direct simulation (paired, DEFAULT_ALPHA), and
//!    the DS of the pairs agrees with the DS of independent starts (DEFAULT_ALPHA).
//!    Negative control: the plain GK (28) (`stress_xy_ttcf`) against DS fails.

mod common;

use noneq::engine::series::Series;
use noneq::ensemble::granular::{prepare_sample, reflected, MetropolisParams, Preparation};
use noneq::granular::options::{Elastic, Sheared};
use noneq::granular::paper;
use noneq::identities::information::{dissipation_function, BetaH};
use noneq::observables::{Observable, Observe};
use noneq::scene::{PreparationSpec, Scene, SystemSpec};
use noneq::stats::gate::Gate;
use noneq::stats::tolerances::DEFAULT_ALPHA;

/// Round-off of a pair's cancellation, relative to the size of the terms: sigma_xy is a sum
/// of ~50 pair terms of size ~1e-2 each, so the image's sum differs from minus the
/// original's by the reordering-free but wrap-rounded x (one ulp of L ~ 2.4 in each
/// coordinate, ~5e-16), i.e. ~1e-13 relative after the force; 1e-10 is far from both that
/// and the control's O(1) miss.
const PAIR_ROUNDOFF: f64 = 1e-10;

fn paper_start(seed: u64, i: u64) -> noneq::granular::Configuration {
    let sys = paper::system(Elastic, Sheared { gdot: 0.2 });
    let prep = Preparation::Metropolis(MetropolisParams {
        sweeps: 1000,
        anneal_from_beta: 10.0,
        chain: None,
    });
    prepare_sample(&sys, &prep, paper::BETA, 0.0, seed, i).config
}

/// Claim 1, directly: four canonical starts and their images, coordinate by coordinate, H,
/// sigma_xy and Omega_eq(0) at gdot1 = 0.2 (elastic); control: the positions-only mirror.
#[test]
fn the_reflected_start_is_the_mirror_image_and_cancels_the_shear_part_of_omega() {
    let sys = paper::system(Elastic, Sheared { gdot: 0.2 });
    let observe = |c: &noneq::granular::Configuration| -> (f64, f64, f64) {
        let mut v = Vec::new();
        sys.observe(c, 0.0, &[Observable::Energy, Observable::StressXy], &mut v);
        let omega = dissipation_function(&BetaH(paper::BETA), &sys, c, 0.0);
        (v[0], v[1], omega)
    };
    for i in 0..4 {
        let c = paper_start(3, i);
        let image = reflected(&sys, &c);
        for (a, b) in c.r.iter().zip(&image.r) {
            let mut x = -a.x;
            if x < 0.0 {
                x += sys.length;
            }
            assert_eq!(b.x, x, "x' = -x wrapped");
            assert_eq!((a.y, a.z), (b.y, b.z), "y, z kept");
        }
        for (a, b) in c.p.iter().zip(&image.p) {
            assert_eq!(
                (-a.x, a.y, a.z),
                (b.x, b.y, b.z),
                "p_x flipped, p_y, p_z kept"
            );
        }
        assert_eq!(image.strain, c.strain);
        let (h, sigma, omega) = observe(&c);
        let (h_image, sigma_image, omega_image) = observe(&image);
        let mut positions_only = c.clone();
        positions_only.r = image.r.clone();
        let (_, _, omega_positions_only) = observe(&positions_only);
        println!(
            "start {i}: H {h:.6} / {h_image:.6}, sigma_xy {sigma:.3e} / {sigma_image:.3e}, Omega(0) {omega:.4} / {omega_image:.4} (pair sum {:.1e}); positions-only mirror: pair sum {:.3}",
            omega + omega_image,
            omega + omega_positions_only
        );
        assert!((h - h_image).abs() <= PAIR_ROUNDOFF * h, "H is invariant");
        assert!(
            (sigma + sigma_image).abs() <= PAIR_ROUNDOFF * sigma.abs().max(1e-3),
            "sigma_xy flips"
        );
        assert!(
            (omega + omega_image).abs() <= PAIR_ROUNDOFF * omega.abs().max(1.0),
            "Omega(0) of a pair cancels"
        );
        assert!(
            (omega + omega_positions_only).abs() > 1e3 * PAIR_ROUNDOFF * omega.abs().max(1.0),
            "control: the positions-only mirror does not cancel Omega(0)"
        );
    }
}

/// The paper-fig1 scene cut to `duration` at `gdot1` with the given pairing.
fn fig5(gdot1: f64, pairs: bool, samples: u64, seed: u64, duration: f64) -> Scene {
    let mut s = noneq::scenes::load("paper-fig1").expect("built-in");
    s.samples = samples;
    s.seed = seed;
    s.duration = duration;
    s.output.interval = 0.003;
    s.output.observables = vec![
        Observable::StressXy,
        Observable::StressXyTtcf,
        Observable::StressXyTtcfLe,
        Observable::Omega,
        Observable::IftWeight,
    ];
    s.start.reflected_pairs = pairs;
    if let SystemSpec::Granular(g) = &mut s.system {
        g.shear.gdot1 = gdot1;
    }
    if let PreparationSpec::Metropolis(m) = &mut s.start.preparation {
        m.sweeps = 1000;
        // Two starts per chain: with reflected pairs the statistical unit is then the pair
        // (Plan::statistical_unit, lcm(2, starts)), whose errors the tests below check.
        m.chain = Some(noneq::ensemble::granular::SharedChain {
            starts: 2,
            thinning: 100,
            seed: None,
        });
    }
    s
}

/// Claim 1 through the scene runner: every recorded pair's sigma_xy(0) and Omega(0) cancel
/// (elastic, gdot1 = 0.2, 8 samples); control: the same run without pairs does not cancel.
#[test]
fn the_scene_runner_pairs_the_starts_exactly() {
    let mut s = fig5(0.2, true, 8, 4, 0.003);
    if let SystemSpec::Granular(g) = &mut s.system {
        g.zeta = 0.0;
    }
    let (_, series) = common::sample_series(&s);
    for pair in series.chunks(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let (sigma, omega) = (a.values[0][0], a.values[3][0]);
        assert!((sigma + b.values[0][0]).abs() <= PAIR_ROUNDOFF * sigma.abs().max(1e-3));
        assert!((omega + b.values[3][0]).abs() <= PAIR_ROUNDOFF * omega.abs().max(1.0));
    }
    let (_, unpaired) = common::sample_series(&fig5(0.2, false, 8, 4, 0.003));
    let largest = unpaired
        .chunks(2)
        .map(|p| (p[0].values[3][0] + p[1].values[3][0]).abs())
        .fold(0.0, f64::max);
    assert!(largest > 0.1, "control: unpaired starts do not cancel");
}

/// Claim 2: errors over pair means, the IFT average, and unbiasedness (LE = DS, pairs' DS =
/// independent starts' DS) at gdot1 = 0.02; control: GK (28) = DS fails.
#[test]
fn reflected_pairs_are_unbiased_and_their_errors_come_from_pair_means() {
    let scene = fig5(0.02, true, 1000, 9, 0.501);
    let (times, series) = common::sample_series(&scene);
    let result =
        noneq::shards::run_scene(&scene, &noneq::engine::dispatch::Observers::NONE).expect("runs");
    let k = times.len() - 1;
    let pair_means = |f: &dyn Fn(&Series) -> f64| -> Vec<f64> {
        series
            .chunks(2)
            .map(|p| 0.5 * (f(&p[0]) + f(&p[1])))
            .collect()
    };
    let ds_pairs = common::mean_estimate(&pair_means(&|x| x.values[0][k]));
    let ds_independent =
        common::mean_estimate(&series.iter().map(|x| x.values[0][k]).collect::<Vec<f64>>());
    let reported = &result.observables["stress_xy"];
    let reported_error = reported.std_error[k].expect("an error bar");
    println!(
        "t = {:.3}: DS {:.7} +- {:.7} (runner: {:.7} +- {:.7}); as independent samples +- {:.7}",
        times[k],
        ds_pairs.value,
        ds_pairs.std_error,
        reported.mean[k],
        reported_error,
        ds_independent.std_error
    );
    assert!((reported.mean[k] - ds_pairs.value).abs() <= 1e-12 * ds_pairs.value.abs());
    assert!((reported_error - ds_pairs.std_error).abs() <= 1e-9 * ds_pairs.std_error);
    // The IFT average over pairs is the pair's mean weight, so the total is the plain mean
    // of every sample's e^{-int Omega}.
    let weights: Vec<f64> = series.iter().map(|x| (-x.int_omega[k]).exp()).collect();
    let ift = common::mean_estimate(&weights).value;
    let reported_ift = result.observables["ift_weight"].mean[k];
    println!("<e^(-int Omega)> {ift:.12} (runner {reported_ift:.12})");
    assert!((reported_ift - ift).abs() <= 1e-12 * ift);
    assert!(
        ds_independent.std_error > 3.0 * ds_pairs.std_error,
        "the pairs' gain is real: their halves are strongly anticorrelated"
    );
    let le_gap = common::mean_estimate(&pair_means(&|x| x.values[2][k] - x.values[0][k]));
    let gk_gap = common::mean_estimate(&pair_means(&|x| x.values[1][k] - x.values[0][k]));
    let (_, plain) = common::sample_series(&fig5(0.02, false, 1000, 10, 0.501));
    let ds_plain =
        common::mean_estimate(&plain.iter().map(|x| x.values[0][k]).collect::<Vec<f64>>());
    let pairs_vs_plain = noneq::stats::summary::Estimate::new(
        ds_pairs.value - ds_plain.value,
        ds_pairs.std_error.hypot(ds_plain.std_error),
        ds_plain.n_eff,
    );
    println!(
        "LE - DS {:.7} +- {:.7}; GK - DS {:.7} +- {:.7}; DS pairs - DS independent starts {:.7} +- {:.7}",
        le_gap.value,
        le_gap.std_error,
        gk_gap.value,
        gk_gap.std_error,
        pairs_vs_plain.value,
        pairs_vs_plain.std_error
    );
    Gate::new(
        "reflected pairs: LE response = DS at t = 0.501",
        DEFAULT_ALPHA,
    )
    .check_equal(&le_gap, 0.0)
    .assert_pass();
    Gate::new(
        "reflected pairs: DS = DS of independent starts",
        DEFAULT_ALPHA,
    )
    .check_equal(&pairs_vs_plain, 0.0)
    .assert_pass();
    Gate::new(
        "control: reflected pairs, GK = DS at t = 0.501",
        DEFAULT_ALPHA,
    )
    .check_equal(&gk_gap, 0.0)
    .assert_fail();
}
