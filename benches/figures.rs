//! The performance figures of issue 9 against their targets, each with its ratio to a plain
//! all-pairs step of the same system measured in the same run (the yardstick that makes
//! numbers from a shared, noisy machine comparable). Run: `cargo bench --bench figures`.
//!
//! Timing: every case is timed in blocks, the cases interleaved round by round
//! ([`ROUNDS`] rounds), and the median block time is reported, so a load burst on the
//! machine hits all cases alike.

use nalgebra::Vector3;
use noneq::dynamics::{LeapfrogTangent, Model};
use noneq::ensemble::granular::{
    maxwell_boltzmann, prepare, prepare_sample, uniform_positions, MetropolisChain,
    MetropolisParams, Preparation, SharedChain,
};
use noneq::ensemble::{sample_rng, seeded};
use noneq::granular::adjoint::AdjointLeapfrog;
use noneq::granular::neighbors::PairSearch;
use noneq::granular::options::{
    Dashpot, Elastic, LinearDashpot, NoShear, Shear, Sheared, SpringLaw, SpringRamp,
};
use noneq::granular::{box_length, paper, Configuration, Granular};
use noneq::identities::prepared_start::{PointwiseRate, PreparedStart};
use noneq::integrators::{Integrator, Leapfrog};
use noneq::protocol::Stretch;
use noneq::stats::summary::autocorr_time_default;
use std::hint::black_box;
use std::time::Instant;

mod common;
use common::PlainStep;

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

/// The paper's system (contact law, shear, temperature) scaled to `n` particles at the
/// paper's volume fraction, with pair search `search`, and a state `relax` steps after a
/// random start (the random overlaps heat it: a hot, dense granular gas).
fn large_system(
    n: usize,
    search: PairSearch,
    relax: usize,
) -> (Granular<LinearDashpot, Sheared>, Configuration) {
    let length = box_length(n, paper::VOLUME_FRACTION, paper::MATERIAL.diameter);
    let sys = Granular::new(n, length, paper::MATERIAL)
        .with_search(search)
        .with_dashpot(LinearDashpot { zeta: paper::ZETA })
        .with_shear(Sheared { gdot: paper::GDOT1 });
    let mut rng = seeded(n as u64);
    let mut c = Configuration {
        r: uniform_positions(&mut rng, n, length),
        p: maxwell_boltzmann(&mut rng, n, 1.0, paper::BETA),
        strain: 0.0,
    };
    let mut lf = Leapfrog::new();
    let relaxing = sys.with_search(PairSearch::VerletList);
    for k in 0..relax {
        lf.step(&relaxing, &mut c, k as f64 * paper::DT, paper::DT)
            .expect("stable");
    }
    (sys, c)
}

/// A timed case stepping one trajectory of `sys` from `start` on, `steps` leapfrog steps
/// per block, continued from block to block (so a Verlet list lives as it does in a run);
/// leaves the number of Verlet-list builds so far in `rebuilds`.
fn continued_block<'a>(
    sys: &'a Granular<LinearDashpot, Sheared>,
    start: &Configuration,
    steps: usize,
    rebuilds: &'a std::cell::Cell<u64>,
) -> impl FnMut() + 'a {
    let mut c = start.clone();
    let mut lf = Leapfrog::new();
    let mut k = 0u64;
    move || {
        for _ in 0..steps {
            lf.step(sys, black_box(&mut c), k as f64 * paper::DT, paper::DT)
                .expect("stable");
            k += 1;
        }
        rebuilds.set(lf.rate().map_or(0, |r| r.neighbors().rebuilds()));
        black_box(&c);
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

/// `STEPS` steps of the event-timed tangent leapfrog (`noneq::granular::tangent`) of the
/// conjugate of `sys` (the backward flow of a prepared start) from a copy of `start`,
/// carrying the tangent along the shear generator `delta`, plus Lambda after every step (the
/// work of one backward run that gives I and dI/dt, Eq. (40), per step).
fn backward_tangent_block<'a>(
    sys: &'a Granular<LinearDashpot, Sheared>,
    start: &Configuration,
    delta: &Configuration,
) -> impl FnMut() + 'a {
    let (start, delta) = (start.clone(), delta.clone());
    move || {
        let mut c = start.clone();
        let mut tangent = sys.tangent_leapfrog::<true>(delta.clone());
        let mut lambda = 0.0;
        for k in 0..STEPS {
            let t = k as f64 * paper::DT;
            tangent
                .step(sys, black_box(&mut c), t, paper::DT)
                .expect("stable");
            lambda +=
                Integrator::<Granular<LinearDashpot, Sheared>>::contraction(&tangent, sys, &c, t);
        }
        black_box((c, lambda));
    }
}

/// `STEPS` steps of the first dynamics `sys` along a preparation ending at t = 0 from a copy
/// of `start`, carrying the gradient of the prepared start's information
/// (`noneq::granular::adjoint::AdjointLeapfrog`): what a TTCF-only scene of a t0 > 0 start
/// pays per preparation step instead of the backward tangent run at the switch.
fn adjoint_block<'a>(
    sys: &'a Granular<LinearDashpot, Sheared>,
    start: &Configuration,
) -> impl FnMut() + 'a {
    let start = start.clone();
    move || {
        let mut c = start.clone();
        let mut adjoint = AdjointLeapfrog::new(paper::BETA, true);
        for k in 0..STEPS {
            let t = -((STEPS - k) as f64) * paper::DT;
            adjoint
                .step(sys, black_box(&mut c), t, paper::DT)
                .expect("stable");
        }
        black_box(c);
    }
}

/// The case whose name starts with `prefix`.
fn named<'c, 'a>(cases: &'c [Case<'a>], prefix: &str) -> &'c Case<'a> {
    cases
        .iter()
        .find(|c| c.name.starts_with(prefix))
        .unwrap_or_else(|| panic!("no case {prefix}"))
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
    // Large N, the paper's system scaled up: the cell list rebuilt every step against the
    // Verlet list, each on its own continued trajectory from the same relaxed state.
    let large: Vec<(usize, usize, usize)> = vec![(1000, 1000, 20), (10_000, 300, 4)];
    let mut large_systems = Vec::new();
    for &(n, relax, steps) in &large {
        let (cells, state) = large_system(n, PairSearch::CellList, relax);
        let verlet = cells.with_search(PairSearch::VerletList);
        large_systems.push((n, steps, cells, verlet, state));
    }
    let counters: Vec<std::cell::Cell<u64>> =
        (0..2 * large.len()).map(|_| Default::default()).collect();
    let full_all_pairs = full.with_search(PairSearch::AllPairs);
    // The backward flow of the paper's t0 > 0 starts: the conjugate first dynamics (gdot0,
    // zeta -> -zeta) from the time-reversed state, the tangent along the shear generator
    // w = v1 - v0 (what PreparedStart's default rate carries).
    let first = full.with_shear(Sheared { gdot: paper::GDOT0 });
    let backward = first.conjugate();
    let backward_start = first.time_reversal(&start);
    let prepared = PreparedStart {
        beta: paper::BETA,
        first,
        second: full,
        preparation: vec![Stretch {
            start: -1.0,
            steps: 333,
            dt: paper::DT,
        }],
        backward_stride: 1,
        drop_contraction: false,
        rate: PointwiseRate::EventTangent,
    };
    let shear_generator =
        first.time_reversal(&prepared.shear_direction(&start).expect("gdot1 != gdot0"));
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
            seed: None,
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
            "step, paper system (N = 18, dashpot, shear, Verlet)",
            STEPS as f64,
            Some(0.4e-6),
            leapfrog_block(&full, &start, false),
        ),
        Case::new(
            "step, paper system, all pairs (bitwise the same)",
            STEPS as f64,
            None,
            leapfrog_block(&full_all_pairs, &start, false),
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
        Case::new(
            "backward tangent step (I and dI/dt, t0 > 0)",
            STEPS as f64,
            None,
            backward_tangent_block(&backward, &backward_start, &shear_generator),
        ),
        Case::new(
            "preparation step carrying dI (t0 > 0, TTCF only)",
            STEPS as f64,
            None,
            adjoint_block(&first, &start),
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
    let first_large = cases.len();
    for (k, (n, steps, cells, verlet, state)) in large_systems.iter().enumerate() {
        let name_cells: &'static str = Box::leak(format!("N = {n}: step, cell list").into());
        let name_verlet: &'static str = Box::leak(format!("N = {n}: step, Verlet list").into());
        cases.push(Case::new(
            name_cells,
            *steps as f64,
            None,
            continued_block(cells, state, *steps, &counters[2 * k]),
        ));
        cases.push(Case::new(
            name_verlet,
            *steps as f64,
            None,
            continued_block(verlet, state, *steps, &counters[2 * k + 1]),
        ));
    }
    // The Metropolis sweep at large N (one sweep per block, per move): the cell grid's
    // O(1) move against the cached all-partner move (O(N), and an N x N cache) at N = 1000.
    let first_sweep = cases.len();
    let mut sweep_cases: Vec<(usize, &'static str, MetropolisChain)> = Vec::new();
    for (n, _, cells, _, state) in &large_systems {
        let name: &'static str = Box::leak(format!("N = {n}: Metropolis move, cell grid").into());
        sweep_cases.push((*n, name, MetropolisChain::new(cells, state.clone())));
        if *n == 1000 {
            let name: &'static str =
                Box::leak(format!("N = {n}: Metropolis move, all partners (cached)").into());
            sweep_cases.push((
                *n,
                name,
                MetropolisChain::with_all_partners(cells, state.clone()),
            ));
        }
    }
    for (k, (n, name, mut chain)) in sweep_cases.into_iter().enumerate() {
        let mut rng = sample_rng(7, k as u64);
        cases.push(Case::new(name, n as f64, None, move || {
            black_box(chain.sweep(paper::BETA, 0.02, &mut rng));
        }));
    }
    time_all(&mut cases);
    let yardstick = cases[0].median();
    print(&cases, yardstick);
    // A sweep inside the shared-chain start (thinning sweeps plus the anneal's share), and
    // the cost of one effectively independent start: 2 tau_int(U) such sweeps.
    let shared_start = named(&cases, "start from a shared chain");
    let sweep = shared_start.median() / (SHARED_THINNING as f64 + 4000.0 / 1000.0);
    let per_start = 2.0 * tau * sweep;
    println!(
        "{:<52} {:>9.3} us {:>10} {:>12.2}",
        format!("2 tau_int(U) = {:.1} shared-chain sweeps", 2.0 * tau),
        per_start * 1e6,
        "100.000 us",
        per_start / yardstick
    );
    println!("large N (particle-steps per second; per particle-step / plain step per particle):");
    for (k, &(n, _, steps)) in large.iter().enumerate() {
        for c in &cases[first_large + 2 * k..first_large + 2 * k + 2] {
            let m = c.median();
            println!(
                "  {:<50} {:>9.3} ms {:>10.3e} /s {:>8.2}",
                c.name,
                m * 1e3,
                n as f64 / m,
                (m / n as f64) / (yardstick / paper::N as f64)
            );
        }
        let builds = counters[2 * k + 1].get().max(1);
        println!(
            "  N = {n}: Verlet list built {builds} times in {} steps",
            steps * ROUNDS
        );
    }
    println!("large N Metropolis (per trial move; a sweep is N moves):");
    for c in &cases[first_sweep..] {
        println!("  {:<50} {:>9.3} us", c.name, c.median() * 1e6);
    }
    // How long the paper system's Verlet list lives along a continued run.
    let mut c = start.clone();
    let mut lf = Leapfrog::new();
    let paper_steps = 20_000;
    for k in 0..paper_steps {
        lf.step(&full, &mut c, k as f64 * paper::DT, paper::DT)
            .expect("stable");
    }
    let list = lf.rate().expect("stepped").neighbors();
    println!(
        "N = 18: Verlet list built {} times in {paper_steps} steps, {} of {} pairs listed",
        list.rebuilds(),
        list.len(),
        paper::N * (paper::N - 1) / 2
    );
    let f = cases[1].median();
    println!("skip-cost ratios to the full step (same run):");
    for c in &cases[3..8] {
        println!("  {:<50} {:.3}", c.name, c.median() / f);
    }
    // fig2 and fig5-t5 spend most of their time here (I and dI/dt of a prepared start).
    println!(
        "the backward tangent step / the full step (same run): {:.3}",
        named(&cases, "backward tangent step").median() / f
    );
    // fig5-t5: a preparation step carrying the gradient of I, against a plain step plus a
    // backward tangent step (what the backward run at the switch cost per preparation step).
    println!(
        "the preparation step carrying dI / the full step (same run): {:.3}",
        named(&cases, "preparation step carrying dI").median() / f
    );
}
