//! Speed of one integration step: the paper's N = 18 system, the damped oscillator, and
//! all pairs against the cell list and the Verlet list at larger N; then the ensemble
//! stepped as a batch (`granular::batch`) per replica-step for each lane width and
//! instruction set, beside the plain all-pairs step and the scalar step measured in the
//! same run (interleaved rounds, medians). Run: `cargo bench --bench step`.

use criterion::{criterion_group, BatchSize, BenchmarkId, Criterion};
use nalgebra::Vector3;
use noneq::cpu_time::thread_cpu_seconds;
use noneq::dynamics::{Model, Split};
use noneq::ensemble::granular::{maxwell_boltzmann, uniform_positions};
use noneq::ensemble::granular::{prepare, MetropolisParams, Preparation};
use noneq::ensemble::{sample_rng, seeded};
use noneq::granular::batch::{Batch, InstructionSet};
use noneq::granular::lanes::Lanes;
use noneq::granular::neighbors::PairSearch;
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::paper;
use noneq::granular::{box_length, Configuration, Granular, Material};
use noneq::integrators::{Integrator, Leapfrog};
use noneq::toy::{DampedOscillator, Phase1};
use simba::simd::{AutoF64x2, AutoF64x4, AutoF64x8};
use std::hint::black_box;

mod common;
use common::PlainStep;

/// The paper's system (Sec. IV B) with `n` particles at volume fraction `phi`.
fn paper_system(
    n: usize,
    phi: f64,
    search: PairSearch,
) -> (Granular<LinearDashpot, Sheared>, Configuration) {
    let length = box_length(n, phi, 1.0);
    let material = Material {
        mass: 1.0,
        diameter: 1.0,
        stiffness: 1.0,
    };
    let sys = Granular::new(n, length, material)
        .with_search(search)
        .with_dashpot(LinearDashpot { zeta: 0.00045 })
        .with_shear(Sheared { gdot: 0.2 });
    let mut rng = seeded(18);
    let mut c = Configuration {
        r: uniform_positions(&mut rng, n, length),
        p: maxwell_boltzmann(&mut rng, n, 1.0, 250.0),
        strain: 0.0,
    };
    // Relax the random overlaps a little so the contact count is typical.
    let mut lf = Leapfrog::new();
    for k in 0..2000 {
        lf.step(&sys, &mut c, k as f64 * 0.003, 0.003)
            .expect("stable");
    }
    sys.wrap(&mut c);
    (sys, c)
}

/// Steps per measured block. Each block starts from the same state, so the measured
/// system stays the one described (the sheared system heats up and the damped oscillator
/// decays into subnormal floats, which are ~100x slower, if one state is stepped for the
/// millions of iterations criterion runs). Divide the reported time by this.
const BLOCK: usize = 100;

/// `BLOCK` leapfrog steps of `model` from a copy of `start`.
fn block<M: Split>(b: &mut criterion::Bencher, model: &M, start: &M::State, dt: f64)
where
    M::State: Clone,
{
    b.iter_batched(
        || (start.clone(), Leapfrog::new()),
        |(mut s, mut lf)| {
            for k in 0..BLOCK {
                lf.step(model, black_box(&mut s), k as f64 * dt, dt)
                    .expect("stable");
            }
            s
        },
        BatchSize::SmallInput,
    )
}

fn granular_step(c: &mut Criterion) {
    let (sys, start) = paper_system(18, 0.66, PairSearch::VerletList);
    c.bench_function("granular_n18_leapfrog_100_steps", |b| {
        block(b, &sys, &start, 0.003)
    });
}

fn oscillator_step(c: &mut Criterion) {
    let osc = DampedOscillator::damped(1.0, 1.0, 0.5);
    let start = Phase1 { x: 1.0, p: 0.0 };
    c.bench_function("damped_oscillator_leapfrog_100_steps", |b| {
        block(b, &osc, &start, 0.001)
    });
}

fn pair_search(c: &mut Criterion) {
    let mut g = c.benchmark_group("pair_search_100_steps_phi0.6");
    for n in [50usize, 100, 200, 400] {
        for search in [
            PairSearch::AllPairs,
            PairSearch::CellList,
            PairSearch::VerletList,
        ] {
            let (sys, start) = paper_system(n, 0.6, search);
            g.bench_with_input(BenchmarkId::new(format!("{search:?}"), n), &n, |b, _| {
                block(b, &sys, &start, 0.003)
            });
        }
    }
    g.finish();
}

criterion_group!(benches, granular_step, oscillator_step, pair_search);

/// Interleaved rounds of the batch table.
const ROUNDS: usize = 31;
/// Steps per timed block of the batch table (each block from the same starts).
const STEPS: u64 = 200;

/// A timed case of the batch table: one block, and the replica-steps it holds.
struct Case<'a> {
    name: String,
    replica_steps: f64,
    run: Box<dyn FnMut() + 'a>,
    samples: Vec<f64>,
}

impl Case<'_> {
    fn median(&self) -> f64 {
        let mut s = self.samples.clone();
        s.sort_by(f64::total_cmp);
        s[s.len() / 2]
    }
}

/// A block of [`STEPS`] batch steps of `L` replicas from `starts` with `isa`.
fn batch_case<'a, T: Lanes>(
    sys: &'a Granular<LinearDashpot, Sheared>,
    starts: &[Configuration],
    isa: InstructionSet,
) -> Case<'a> {
    let start = Batch::<T>::load(&starts[..T::LANES]);
    Case {
        name: format!("batch {} lanes, {isa:?}", T::LANES),
        replica_steps: (STEPS as usize * T::LANES) as f64,
        run: Box::new(move || {
            let mut b = start.clone();
            b.run(sys, 0.0, paper::DT, STEPS, isa).expect("stable");
            black_box(&b);
        }),
        samples: Vec::new(),
    }
}

/// A block of [`STEPS`] scalar leapfrog steps from each of `starts`.
fn scalar_case<'a>(
    name: &str,
    sys: &'a Granular<LinearDashpot, Sheared>,
    starts: &[Configuration],
) -> Case<'a> {
    let starts = starts.to_vec();
    Case {
        name: name.into(),
        replica_steps: (STEPS as usize * starts.len()) as f64,
        run: Box::new(move || {
            for start in &starts {
                let (mut c, mut lf) = (start.clone(), Leapfrog::new());
                for k in 0..STEPS {
                    lf.step(sys, black_box(&mut c), k as f64 * paper::DT, paper::DT)
                        .expect("stable");
                }
                black_box(&c);
            }
        }),
        samples: Vec::new(),
    }
}

/// Canonical starts of the paper's system (1000 Metropolis sweeps annealed from beta = 10,
/// streams (90, i): the starts of tests/batch.rs).
fn canonical_starts(sys: &Granular<LinearDashpot, Sheared>, count: u64) -> Vec<Configuration> {
    let prep = Preparation::Metropolis(MetropolisParams {
        sweeps: 1000,
        anneal_from_beta: 10.0,
        chain: None,
    });
    (0..count)
        .map(|i| prepare(sys, &prep, paper::BETA, 0.0, &mut sample_rng(90, i)).config)
        .collect()
}

/// The batch per replica-step against the plain all-pairs step and the scalar leapfrog
/// (all pairs and the default Verlet list) of the paper's system, same run.
fn batch_table() {
    let sys = paper::system(
        LinearDashpot { zeta: paper::ZETA },
        Sheared { gdot: paper::GDOT1 },
    );
    let starts = canonical_starts(&sys, 8);
    let verlet = sys.with_search(PairSearch::VerletList);
    let mut plain = PlainStep {
        length: sys.length,
        force: vec![Vector3::zeros(); paper::N],
    };
    let plain_start = starts[0].clone();
    let mut cases = vec![
        Case {
            name: "plain all-pairs step (yardstick)".into(),
            replica_steps: STEPS as f64,
            run: Box::new(move || {
                let mut c = plain_start.clone();
                plain.forces(&c.r, &c.p);
                for _ in 0..STEPS {
                    plain.step(black_box(&mut c), paper::DT);
                }
                black_box(&c);
            }),
            samples: Vec::new(),
        },
        scalar_case("scalar leapfrog, all pairs", &sys, &starts),
        scalar_case("scalar leapfrog, Verlet list", &verlet, &starts),
    ];
    for isa in [
        InstructionSet::Baseline,
        InstructionSet::Avx2,
        InstructionSet::Avx512,
    ] {
        if !isa.available() {
            continue;
        }
        cases.push(batch_case::<AutoF64x2>(&sys, &starts, isa));
        cases.push(batch_case::<AutoF64x4>(&sys, &starts, isa));
        cases.push(batch_case::<AutoF64x8>(&sys, &starts, isa));
    }
    for _ in 0..ROUNDS {
        for case in cases.iter_mut() {
            let t = thread_cpu_seconds();
            (case.run)();
            case.samples
                .push((thread_cpu_seconds() - t) / case.replica_steps);
        }
    }
    let (plain, scalar) = (cases[0].median(), cases[1].median());
    println!(
        "\nN = 18, phi = 0.66, paper's contact law and shear, 8 canonical starts; medians of {ROUNDS} interleaved rounds of {STEPS} steps, thread CPU time"
    );
    println!(
        "{:<36} {:>16} {:>14} {:>16}",
        "case", "per replica-step", "/ plain step", "/ scalar (all p.)"
    );
    for c in &cases {
        let m = c.median();
        println!(
            "{:<36} {:>13.1} ns {:>14.3} {:>16.3}",
            c.name,
            m * 1e9,
            m / plain,
            m / scalar
        );
    }
}

fn main() {
    benches();
    // `cargo test --benches` runs this binary without `--bench`: no table there.
    if std::env::args().any(|a| a == "--bench") {
        batch_table();
    }
    Criterion::default().configure_from_args().final_summary();
}
