//! The performance figures of issue 9 against their targets, each with its ratio to a plain
//! all-pairs step of the same system measured in the same run (the yardstick that makes
//! numbers from a shared, noisy machine comparable). Run: `cargo bench --bench figures`.
//!
//! Timing: every case is timed in blocks, the cases interleaved round by round
//! ([`ROUNDS`] rounds), and the median block time is reported, so a load burst on the
//! machine hits all cases alike.

use nalgebra::Vector3;
use noneq::dynamics::Model;
use noneq::ensemble::granular::{
    maxwell_boltzmann, prepare, prepare_sample, uniform_positions, MetropolisChain,
    MetropolisParams, Preparation, SharedChain,
};
use noneq::ensemble::{sample_rng, seeded};
use noneq::granular::options::{
    Dashpot, Elastic, LinearDashpot, NoShear, Shear, Sheared, SpringLaw, SpringRamp,
};
use noneq::granular::{paper, Configuration, Granular};
use noneq::integrators::{Integrator, Leapfrog};
use noneq::stats::summary::autocorr_time_default;
use std::hint::black_box;
use std::time::Instant;

/// Interleaved rounds per case.
const ROUNDS: usize = 31;
/// Thinning of the shared-chain start: 5 tau_int(U) (tests/ensemble_canonical.rs (f)).
const SHARED_THINNING: u64 = 100;
/// Leapfrog steps per timed block (each block from the same start, so the sheared system
/// does not heat up under the benchmark).
const STEPS: usize = 200;

/// A relaxed, typical state of the paper's system (2000 steps from a random start).
fn paper_start() -> Configuration {
    let sys = paper::system(
        LinearDashpot { zeta: paper::ZETA },
        Sheared { gdot: paper::GDOT1 },
    );
    let mut rng = seeded(18);
    let mut c = Configuration {
        r: uniform_positions(&mut rng, sys.n, sys.length),
        p: maxwell_boltzmann(&mut rng, sys.n, 1.0, paper::BETA),
        strain: 0.0,
    };
    let mut lf = Leapfrog::new();
    for k in 0..2000 {
        lf.step(&sys, &mut c, k as f64 * paper::DT, paper::DT)
            .expect("stable");
    }
    sys.wrap(&mut c);
    c
}

/// The yardstick: the plainest correct step of the same system, written out here. Velocity
/// Verlet of N spheres with spring-dashpot forces over all pairs (the dashpot at the
/// half-step momenta, explicit), minimum image by `round`, no shear, no bookkeeping.
struct PlainStep {
    length: f64,
    force: Vec<Vector3<f64>>,
}

impl PlainStep {
    fn forces(&mut self, r: &[Vector3<f64>], p: &[Vector3<f64>]) {
        let l = self.length;
        self.force.iter_mut().for_each(|f| *f = Vector3::zeros());
        for i in 0..r.len() {
            for j in i + 1..r.len() {
                let mut d = r[i] - r[j];
                d.iter_mut().for_each(|x| *x -= (*x / l).round() * l);
                let r2 = d.norm_squared();
                if r2 < 1.0 {
                    let dist = r2.sqrt();
                    let n = d / dist;
                    let g = (p[i] - p[j]).dot(&n);
                    let f = n * ((1.0 - dist) - paper::ZETA * g);
                    self.force[i] += f;
                    self.force[j] -= f;
                }
            }
        }
    }

    fn step(&mut self, c: &mut Configuration, dt: f64) {
        let h = 0.5 * dt;
        for (p, f) in c.p.iter_mut().zip(&self.force) {
            *p += h * f;
        }
        for (r, p) in c.r.iter_mut().zip(&c.p) {
            *r += dt * p;
            r.iter_mut()
                .for_each(|x| *x -= (*x / self.length).floor() * self.length);
        }
        self.forces(&c.r, &c.p);
        for (p, f) in c.p.iter_mut().zip(&self.force) {
            *p += h * f;
        }
    }
}

/// A timed case: a closure running one block, and how many units a block holds.
struct Case<'a> {
    name: &'static str,
    units: f64,
    target: Option<f64>,
    run: Box<dyn FnMut() + 'a>,
    samples: Vec<f64>,
}

impl<'a> Case<'a> {
    fn new(name: &'static str, units: f64, target: Option<f64>, run: impl FnMut() + 'a) -> Self {
        Case {
            name,
            units,
            target,
            run: Box::new(run),
            samples: Vec::new(),
        }
    }

    fn median(&self) -> f64 {
        let mut s = self.samples.clone();
        s.sort_by(f64::total_cmp);
        s[s.len() / 2]
    }
}

/// `STEPS` leapfrog steps of `sys` from a copy of `start`, plus Lambda after every step if
/// `contraction` (what the path loop adds when it tracks I, through the integrator).
fn leapfrog_block<'a, D: Dashpot, S: Shear, K: SpringLaw>(
    sys: &'a Granular<D, S, K>,
    start: &Configuration,
    contraction: bool,
) -> impl FnMut() + 'a {
    let start = start.clone();
    move || {
        let mut c = start.clone();
        let mut lf = Leapfrog::new();
        let mut lambda = 0.0;
        for k in 0..STEPS {
            let t = k as f64 * paper::DT;
            lf.step(sys, black_box(&mut c), t, paper::DT)
                .expect("stable");
            if contraction {
                lambda += Integrator::<Granular<D, S, K>>::contraction(&lf, sys, &c, t);
            }
        }
        black_box((c, lambda));
    }
}

fn time_all(cases: &mut [Case]) {
    for _ in 0..ROUNDS {
        for case in cases.iter_mut() {
            let t = Instant::now();
            (case.run)();
            case.samples.push(t.elapsed().as_secs_f64() / case.units);
        }
    }
}

fn print(cases: &[Case], yardstick: f64) {
    println!(
        "{:<52} {:>12} {:>10} {:>12}",
        "figure", "median", "target", "/ plain step"
    );
    for c in cases {
        let m = c.median();
        let target = c
            .target
            .map_or("-".into(), |t| format!("{:.3} us", t * 1e6));
        println!(
            "{:<52} {:>9.3} us {:>10} {:>12.2}",
            c.name,
            m * 1e6,
            target,
            m / yardstick
        );
    }
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` runs this too: keep it short
    // there.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let full = paper::system(
        LinearDashpot { zeta: paper::ZETA },
        Sheared { gdot: paper::GDOT1 },
    );
    let start = paper_start();
    let no_shear = full.with_shear(NoShear);
    let no_dashpot = full.with_dashpot(Elastic);
    let bare = full.with_dashpot(Elastic).with_shear(NoShear);
    // A stiffness ramp k: 1 -> 1.01 over a time far beyond the benchmark (the work rate and
    // k(t) are evaluated; the trajectory stays that of the paper's system).
    let ramped = full.with_spring(SpringRamp::new(paper::MATERIAL, 1.01, 1e6));

    // tau_int of U along the production chain at beta (what one effectively independent
    // start from a shared chain costs: 2 tau_int sweeps).
    let elastic = paper::system(Elastic, NoShear);
    let mut rng = sample_rng(1, 0);
    let mut chain = MetropolisChain::new(
        &elastic,
        Configuration {
            r: uniform_positions(&mut rng, paper::N, elastic.length),
            p: vec![Vector3::zeros(); paper::N],
            strain: 0.0,
        },
    );
    let stats = chain.anneal(paper::BETA, 4000, 10.0, &mut rng);
    let u: Vec<f64> = (0..20_000)
        .map(|_| {
            chain.sweep(paper::BETA, stats.step_size, &mut rng);
            chain.potential()
        })
        .collect();
    let tau = autocorr_time_default(&u).tau_int;

    let mut plain = PlainStep {
        length: full.length,
        force: vec![Vector3::zeros(); paper::N],
    };
    let plain_start = start.clone();
    let fig1_start = Preparation::Metropolis(MetropolisParams {
        sweeps: 4000,
        anneal_from_beta: 10.0,
        chain: None,
    });
    let shared = Preparation::Metropolis(MetropolisParams {
        sweeps: 4000,
        anneal_from_beta: 10.0,
        chain: Some(SharedChain {
            starts: 1000,
            thinning: SHARED_THINNING,
        }),
    });
    let mut sweep_rng = sample_rng(2, 0);
    let mut cases = vec![
        Case::new("plain all-pairs step (yardstick)", STEPS as f64, None, {
            move || {
                let mut c = plain_start.clone();
                plain.forces(&c.r, &c.p);
                for _ in 0..STEPS {
                    plain.step(black_box(&mut c), paper::DT);
                }
                black_box(c);
            }
        }),
        Case::new(
            "step, paper system (N = 18, dashpot, shear)",
            STEPS as f64,
            Some(0.4e-6),
            leapfrog_block(&full, &start, false),
        ),
        Case::new(
            "step + Lambda (path-integral observables)",
            STEPS as f64,
            None,
            leapfrog_block(&full, &start, true),
        ),
        Case::new(
            "with a stiffness ramp k(t) (SpringRamp)",
            STEPS as f64,
            None,
            leapfrog_block(&ramped, &start, false),
        ),
        Case::new(
            "skip: step without shear",
            STEPS as f64,
            None,
            leapfrog_block(&no_shear, &start, false),
        ),
        Case::new(
            "skip: step without dashpot",
            STEPS as f64,
            None,
            leapfrog_block(&no_dashpot, &start, false),
        ),
        Case::new(
            "skip: step without shear and dashpot",
            STEPS as f64,
            None,
            leapfrog_block(&bare, &start, false),
        ),
        Case::new("Metropolis sweep (N = 18 moves)", 200.0, None, {
            let mut c = chain.clone();
            move || {
                for _ in 0..200 {
                    black_box(c.sweep(paper::BETA, stats.step_size, &mut sweep_rng));
                }
            }
        }),
        Case::new(
            "start from a shared chain (thinning 100, 1000/chain)",
            100.0,
            Some(100e-6),
            {
                let mut i = 0;
                move || {
                    for _ in 0..100 {
                        i += 1;
                        black_box(prepare_sample(&elastic, &shared, paper::BETA, 0.0, 4, i));
                    }
                }
            },
        ),
        Case::new("paper-fig1 start (4000-sweep anneal)", 1.0, None, {
            let mut i = 0;
            move || {
                i += 1;
                black_box(prepare(
                    &elastic,
                    &fig1_start,
                    paper::BETA,
                    0.0,
                    &mut sample_rng(3, i),
                ));
            }
        }),
    ];
    time_all(&mut cases);
    let yardstick = cases[0].median();
    print(&cases, yardstick);
    // A sweep inside the shared-chain start (thinning sweeps plus the anneal's share), and
    // the cost of one effectively independent start: 2 tau_int(U) such sweeps.
    let sweep = cases[8].median() / (SHARED_THINNING as f64 + 4000.0 / 1000.0);
    let per_start = 2.0 * tau * sweep;
    println!(
        "{:<52} {:>9.3} us {:>10} {:>12.2}",
        format!("2 tau_int(U) = {:.1} shared-chain sweeps", 2.0 * tau),
        per_start * 1e6,
        "100.000 us",
        per_start / yardstick
    );
    let f = cases[1].median();
    println!("skip-cost ratios to the full step (same run):");
    for c in &cases[2..7] {
        println!("  {:<50} {:.3}", c.name, c.median() / f);
    }
}
