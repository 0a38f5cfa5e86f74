//! Claim (src/ensemble/metropolis.rs): in a cell that holds a [`CellGrid`] (N >~ 100 at the
//! paper's volume fraction) the Metropolis sweep sums each move's energies over the grid's
//! candidates, O(1) per move, and it is the same chain as the sweep over all partners with
//! the cached pair energies: the candidates contain every touching partner (also across the
//! sheared boundary), so dU differs only by round-off and no acceptance decision changes.
//!
//! Deterministic: from the same configuration and random stream, 300 sweeps (with the
//! anneal's step adaptation, at strain 0 and at strain 0.37 where the Lees-Edwards offset
//! shifts the boundary row) give bitwise the same positions and acceptance counts, and U
//! agrees to POTENTIAL_ROUNDOFF. Negative control: the all-partner chain of the same start
//! in the cell at another strain (a wrong image offset) does not stay the same chain. The
//! cost per sweep against N is measured by `cargo bench --bench figures`.

use noneq::ensemble::granular::{uniform_positions, MetropolisChain};
use noneq::ensemble::sample_rng;
use noneq::granular::options::{Elastic, NoShear};
use noneq::granular::{box_length, paper, Configuration, Granular};
use rstest::rstest;

/// Relative agreement of U summed over the grid's candidates and from the cache: the same
/// ~N z / 2 terms (z ~ 4 contacts) in another order, ~1e-16 relative each.
const POTENTIAL_ROUNDOFF: f64 = 1e-12;

/// N = 150 at phi = 0.66: L = 4.92 d, 4 cells of edge >= d per side.
const N: usize = 150;

fn system() -> Granular<Elastic, NoShear> {
    Granular::new(
        N,
        box_length(N, paper::VOLUME_FRACTION, paper::MATERIAL.diameter),
        paper::MATERIAL,
    )
}

fn start(strain: f64) -> Configuration {
    let sys = system();
    let mut rng = sample_rng(5, 0);
    Configuration {
        r: uniform_positions(&mut rng, N, sys.length),
        p: Vec::new(),
        strain,
    }
}

#[rstest]
#[case::no_strain(0.0)]
#[case::sheared_boundary(0.37)]
fn the_grid_sweep_is_the_all_partner_chain(#[case] strain: f64) {
    let sys = system();
    let mut grid = MetropolisChain::new(&sys, start(strain));
    let mut cached = MetropolisChain::with_all_partners(&sys, start(strain));
    let (mut a, mut b) = (sample_rng(6, 0), sample_rng(6, 0));
    let sa = grid.anneal(paper::BETA, 300, 10.0, &mut a);
    let sb = cached.anneal(paper::BETA, 300, 10.0, &mut b);
    assert_eq!(sa, sb, "the same acceptance and step size");
    assert_eq!(grid.config(), cached.config(), "bitwise the same positions");
    let (u, v) = (grid.potential(), cached.potential());
    println!(
        "strain {strain}: U = {u:.12} (grid), {v:.12} (cache), acceptance {}",
        sa.acceptance
    );
    assert!((u - v).abs() <= POTENTIAL_ROUNDOFF * v.abs());
    assert!(v > 0.0, "the anneal left overlaps to compare");
    // Negative control: a wrong image offset (the cell at strain + 0.25) is another chain.
    let mut wrong = MetropolisChain::with_all_partners(&sys, start(strain + 0.25));
    let mut c = sample_rng(6, 0);
    wrong.anneal(paper::BETA, 300, 10.0, &mut c);
    assert_ne!(
        wrong.config().r,
        grid.config().r,
        "control: a wrong offset changes the chain"
    );
}
