//! The start store (`noneq::ensemble::shared_chain::keep_starts`; docs/physics.md 4, "One
//! ensemble of starts for several scenes"): runs
//! of one process whose shared chains have the same key take the chain states from the store
//! instead of sweeping again, and nothing changes a bit.
//!
//! (a) A run with the store on gives the checksum of the same run with the store off, and a
//!     second run takes every start from the store. Runs whose chains differ in one field of
//!     the key (k(0), cell, thinning, chain seed, beta, anneal sweeps) take none and keep their own
//!     checksums; a run that differs only in its scene seed takes them all (its momenta are
//!     its own). Negative control: the chains that differ give other checksums, so the
//!     comparison sees a wrong start. A store without room keeps nothing.
//! (b) Sample i's positions are state i mod B of chain i / B (B starts per chain), that chain
//!     run by hand on the stream of the chain seed. `chain.seed` fixes the positions of
//!     sample i whatever the scene's seed; the momenta stay the sample's own. Without it the
//!     positions follow the scene's seed.
//! (c) (ignored, timing) The paper scale's scenes after paper-fig1 take its starts: shards of
//!     fig1, fig5-t0 and fig5-t5 with the store off and on, interleaved.
//!
//! The store and its counts are process-wide and the harness runs a binary's tests on
//! parallel threads, so each test holds [`SERIAL`] (a test of (b) drawing starts while (a)
//! counts would add to (a)'s count).

use noneq::engine::dispatch::Observers;
use noneq::engine::reducer::ShardSpec;
use noneq::ensemble::granular::{
    prepare_sample, uniform_positions, MetropolisChain, MetropolisParams, Preparation, SharedChain,
};
use noneq::ensemble::shared_chain::{keep_starts, start_store_counts, CHAIN_SEED_SALT};
use noneq::scene::{PreparationSpec, Scene};
use noneq::shards::run_shard;

/// Held by each test: one at a time in this binary (module docs).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Room for every state of (a) (16 samples of 18 particles, well under 1 MB).
const ROOM: usize = 1 << 24;
/// Samples of (a)'s runs: two chains of 8.
const SAMPLES: u64 = 16;

/// paper-fig1 cut to SAMPLES samples over 0.05 time units, its starts from chains of 8
/// starts, 5 sweeps apart after a 100-sweep anneal, seeded 7, with `edit` applied.
fn small(edit: impl Fn(&mut Scene, &mut MetropolisParams)) -> Scene {
    let mut s = noneq::scenes::load("paper-fig1").expect("built-in");
    s.samples = SAMPLES;
    s.duration = 0.05;
    let PreparationSpec::Metropolis(mut m) = s.start.preparation else {
        panic!("paper-fig1 starts by Metropolis");
    };
    m.sweeps = 100;
    m.chain = Some(SharedChain {
        starts: 8,
        thinning: 5,
        seed: Some(7),
    });
    edit(&mut s, &mut m);
    s.start.preparation = PreparationSpec::Metropolis(m);
    s
}

fn checksum(s: &Scene) -> String {
    run_shard(s, ShardSpec::WHOLE, &Observers::NONE)
        .expect("runs")
        .checksum
}

/// Starts taken from the store by `f`.
fn hits_of(f: impl FnOnce() -> String) -> (String, u64) {
    let before = start_store_counts().0;
    let c = f();
    (c, start_store_counts().0 - before)
}

fn granular(s: &mut Scene) -> &mut noneq::scene::GranularSpec {
    match &mut s.system {
        noneq::scene::SystemSpec::Granular(g) => g,
        noneq::scene::SystemSpec::Oscillator(_) => panic!("paper-fig1 is granular"),
    }
}

fn chain_of(m: &mut MetropolisParams) -> &mut SharedChain {
    m.chain.as_mut().expect("chained")
}

/// (a) The store changes no bit, a second run takes every start from it, and chains that
/// differ in one field of the key (k(0), cell, thinning, chain seed, beta, anneal sweeps)
/// share nothing,
/// while a run differing only in its scene seed shares all its positions.
#[test]
fn the_start_store_changes_no_bit_and_shares_only_equal_chains() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let a = small(|_, _| {});
    keep_starts(0);
    let off = checksum(&a);
    keep_starts(ROOM);
    let (first, taken) = hits_of(|| checksum(&a));
    assert_eq!(first, off, "the store on");
    assert_eq!(taken, 0, "a run draws each start once");
    assert_eq!(start_store_counts().1, SAMPLES as usize, "every state kept");
    let (again, taken) = hits_of(|| checksum(&a));
    assert_eq!(again, off);
    assert_eq!(taken, SAMPLES, "the second run sweeps nothing");

    let variants: [(&str, Scene, u64); 7] = [
        ("k(0)", small(|s, _| granular(s).stiffness *= 1.1), 0),
        (
            "cell",
            small(|s, _| granular(s).volume_fraction = Some(0.6)),
            0,
        ),
        ("thinning", small(|_, m| chain_of(m).thinning = 6), 0),
        ("chain seed", small(|_, m| chain_of(m).seed = Some(8)), 0),
        ("beta", small(|s, _| s.start.beta = 200.0), 0),
        ("anneal sweeps", small(|_, m| m.sweeps = 120), 0),
        ("scene seed", small(|s, _| s.seed = 99), SAMPLES),
    ];
    for (what, b, shared) in variants {
        let (with_store, taken) = hits_of(|| checksum(&b));
        keep_starts(0);
        let alone = checksum(&b);
        keep_starts(ROOM);
        // Refill what the reset emptied.
        checksum(&a);
        assert_eq!(with_store, alone, "{what}: the store changed a bit");
        assert_eq!(taken, shared, "{what}: starts taken from the store");
        // Negative control: another chain, or other momenta, show in the checksum.
        assert_ne!(alone, off, "{what}: the checksum does not see the start");
    }
    keep_starts(0);
    assert_eq!(start_store_counts().1, 0, "turned off, emptied");
    // A store without room for one state keeps nothing and changes nothing.
    keep_starts(1);
    let (full, taken) = hits_of(|| checksum(&a));
    assert_eq!(
        (full, taken, start_store_counts().1),
        (off, 0, 0),
        "no room"
    );
    keep_starts(0);
}

/// (b) Sample i's positions are state i mod B of chain i / B, run by hand from the chain
/// seed's stream; a chain seed gives sample i the same positions under scene seeds 1 and 2,
/// and other momenta; without one the positions follow the scene's seed.
#[test]
fn a_chain_seed_fixes_the_positions_whatever_the_scenes_seed() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let sys = noneq::granular::paper::system(
        noneq::granular::options::LinearDashpot {
            zeta: noneq::granular::paper::ZETA,
        },
        noneq::granular::options::NoShear,
    );
    let prep = |seed| {
        Preparation::Metropolis(MetropolisParams {
            sweeps: 100,
            anneal_from_beta: 10.0,
            chain: Some(SharedChain {
                starts: 4,
                thinning: 5,
                seed,
            }),
        })
    };
    let beta = noneq::granular::paper::BETA;
    // Sample i takes state i mod 4 of chain i / 4, the chain on its own stream from the
    // chain seed: uniform positions, the anneal, then 5 sweeps per state.
    for index in [0, 1, 3, 4, 6] {
        let mut rng = noneq::ensemble::sample_rng(7 ^ CHAIN_SEED_SALT, index / 4);
        let config = noneq::granular::Configuration {
            r: uniform_positions(&mut rng, sys.n, sys.length),
            p: Vec::new(),
            strain: 0.0,
        };
        let mut chain = MetropolisChain::new(&sys, config);
        let stats = chain.anneal(beta, 100, 10.0, &mut rng);
        for _ in 0..(index % 4) * 5 {
            chain.sweep(beta, stats.step_size, &mut rng);
        }
        let start = prepare_sample(&sys, &prep(Some(7)), beta, 0.0, 1, index).config;
        assert_eq!(start.r, chain.config().r, "sample {index}: its chain state");
    }
    for index in [0, 3, 5] {
        let start = |chain_seed, seed| {
            prepare_sample(&sys, &prep(chain_seed), beta, 0.0, seed, index).config
        };
        let (one, other) = (start(Some(7), 1), start(Some(7), 2));
        assert_eq!(
            one.r, other.r,
            "sample {index}: positions from the chain seed"
        );
        assert_ne!(
            one.p, other.p,
            "sample {index}: momenta from the sample's stream"
        );
        let (one, other) = (start(None, 1), start(None, 2));
        assert_ne!(
            one.r, other.r,
            "sample {index}: without a chain seed, the scene's"
        );
        assert_eq!(
            one.r,
            start(Some(1), 1).r,
            "no chain seed is the scene's seed"
        );
    }
}

/// (c) Interleaved rounds of one shard each of paper-fig1, paper-fig5-t0 and paper-fig5-t5
/// at the paper's scale (the same samples: 2000 of 800,000), with the store off and on.
/// Prints the wall times; asserts the checksums equal and that the second and third scene
/// take all their starts from the store.
#[test]
#[ignore = "timing (about 30 s): cargo test --test start_store -- --ignored --nocapture"]
fn the_paper_scenes_after_fig1_take_its_starts() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let scenes: Vec<Scene> = ["paper-fig1", "paper-fig5-t0", "paper-fig5-t5"]
        .iter()
        .map(|name| {
            let mut s = noneq::scenes::load(name).expect("built-in");
            noneq::scenes::paper_scale(&mut s);
            s
        })
        .collect();
    let shard = ShardSpec::new(0, 400).expect("valid");
    let per_shard = 800_000 / 400;
    let mut reference: Option<Vec<String>> = None;
    for round in 0..3 {
        for on in [false, true] {
            keep_starts(0);
            if on {
                keep_starts(1 << 30);
            }
            let mut line = format!("round {round}, store {}:", if on { "on " } else { "off" });
            let mut sums = Vec::new();
            let before = start_store_counts().0;
            for s in &scenes {
                let clock = std::time::Instant::now();
                sums.push(
                    run_shard(s, shard, &Observers::NONE)
                        .expect("runs")
                        .checksum,
                );
                line += &format!(" {} {:.2} s", s.name, clock.elapsed().as_secs_f64());
            }
            println!("{line}");
            let taken = start_store_counts().0 - before;
            assert_eq!(taken, if on { 2 * per_shard } else { 0 });
            match &reference {
                Some(r) => assert_eq!(r, &sums, "the store changed a bit"),
                None => reference = Some(sums),
            }
        }
    }
    keep_starts(0);
}
