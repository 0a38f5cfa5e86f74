//! Speed of one integration step: the paper's N = 18 system, the damped oscillator, and
//! all pairs against the cell list and the Verlet list at larger N. Run:
//! `cargo bench --bench step`.

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use noneq::dynamics::{Model, Split};
use noneq::ensemble::granular::{maxwell_boltzmann, uniform_positions};
use noneq::ensemble::seeded;
use noneq::granular::neighbors::PairSearch;
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{box_length, Configuration, Granular, Material};
use noneq::integrators::{Integrator, Leapfrog};
use noneq::toy::{DampedOscillator, Phase1};
use std::hint::black_box;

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
criterion_main!(benches);
