//! Pair search: all pairs for small systems, a Lees-Edwards-aware cell list for large ones.
//! Both visit every pair (i < j) whose minimum-image separation is below the diameter,
//! so the forces agree to round-off (only the summation order differs).

use super::lees_edwards::LeesEdwards;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Number of particles from which the cell list pays for its bookkeeping. Measured with
/// `cargo bench --bench step` (pair_search_100_steps_phi0.6, 2-core machine, medians per
/// step): all pairs 27.8 us vs cell list 44.0 us at N = 100, 162 us vs 132 us at N = 200,
/// 778 us vs 245 us at N = 400.
pub const CELL_LIST_MIN_PARTICLES: usize = 150;

/// Cells per side the Lees-Edwards cell list needs: the offset row spans four x cells,
/// which must be distinct.
pub const CELL_LIST_MIN_CELLS: usize = 4;

/// How candidate pairs are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PairSearch {
    /// Every pair, N(N-1)/2 distance evaluations.
    AllPairs,
    /// Cells of edge >= d; neighbours in the 3 x 3 x 3 block, with the row across the
    /// sheared y boundary shifted by the Lees-Edwards offset (4 x cells there).
    CellList,
}

impl PairSearch {
    /// The cheaper method for `n` particles in a cell of edge `length` and diameter `d`.
    pub fn automatic(n: usize, length: f64, diameter: f64) -> Self {
        let cells = (length / diameter).floor() as usize;
        if n >= CELL_LIST_MIN_PARTICLES && cells >= CELL_LIST_MIN_CELLS {
            PairSearch::CellList
        } else {
            PairSearch::AllPairs
        }
    }

    /// Call `visit(i, j, r_ij)` for every pair i < j with |r_ij| < cutoff.
    pub fn for_each_pair(
        self,
        le: &LeesEdwards,
        r: &[Vector3<f64>],
        cutoff: f64,
        visit: impl FnMut(usize, usize, Vector3<f64>),
    ) {
        let c2 = cutoff * cutoff;
        let enough_cells = (le.length / cutoff).floor() as usize >= CELL_LIST_MIN_CELLS;
        match self {
            // A cell list on fewer than CELL_LIST_MIN_CELLS cells per side would visit some
            // neighbour cells twice; there all pairs is both correct and cheaper.
            PairSearch::CellList if enough_cells => {
                CellList::build(le, r, cutoff).for_each_pair(le, r, c2, visit)
            }
            _ => all_pairs(le, r, c2, visit),
        }
    }
}

/// Partners per block of the all-pairs search.
const PAIR_BLOCK: usize = 32;

/// Every pair i < j with |r_ij|^2 < `c2`, in the order (i, then j) ascending. The
/// separations of i from a block of partners are computed without a branch (the loop
/// vectorises), the touching ones collected by a branch-free compaction and then visited:
/// no mispredicted branch per pair, although about a third of the pairs of a dense packing
/// touch.
fn all_pairs(
    le: &LeesEdwards,
    r: &[Vector3<f64>],
    c2: f64,
    mut visit: impl FnMut(usize, usize, Vector3<f64>),
) {
    let n = r.len();
    let mut sep = [[0.0; PAIR_BLOCK]; 4];
    let mut hit = [0usize; PAIR_BLOCK];
    for (i, ri) in r.iter().enumerate() {
        let mut first = i + 1;
        while first < n {
            let m = (n - first).min(PAIR_BLOCK);
            for (k, rj) in r[first..first + m].iter().enumerate() {
                let d = le.displacement(ri, rj);
                sep[0][k] = d.x;
                sep[1][k] = d.y;
                sep[2][k] = d.z;
                sep[3][k] = d.norm_squared();
            }
            let mut hits = 0;
            for (k, &r2) in sep[3][..m].iter().enumerate() {
                hit[hits] = k;
                hits += usize::from(r2 < c2);
            }
            for &k in &hit[..hits] {
                visit(i, first + k, Vector3::new(sep[0][k], sep[1][k], sep[2][k]));
            }
            first += m;
        }
    }
}

/// A cell list over the primary cell, rebuilt on each call.
struct CellList {
    cells: usize,
    width: f64,
    /// Particle indices sorted by cell, and the start of each cell in that array.
    members: Vec<usize>,
    starts: Vec<usize>,
    home: Vec<[usize; 3]>,
}

impl CellList {
    fn build(le: &LeesEdwards, r: &[Vector3<f64>], cutoff: f64) -> Self {
        let cells = ((le.length / cutoff).floor() as usize).max(1);
        let width = le.length / cells as f64;
        let index = |x: f64| ((x / width) as usize).min(cells - 1);
        let home: Vec<[usize; 3]> = r
            .iter()
            .map(|ri| {
                let mut w = *ri;
                le.shift(&mut w);
                [index(w.x), index(w.y), index(w.z)]
            })
            .collect();
        let flat = |c: &[usize; 3]| (c[0] * cells + c[1]) * cells + c[2];
        let mut counts = vec![0usize; cells * cells * cells + 1];
        for c in &home {
            counts[flat(c) + 1] += 1;
        }
        for k in 1..counts.len() {
            counts[k] += counts[k - 1];
        }
        let starts = counts.clone();
        let mut fill = counts;
        let mut members = vec![0; r.len()];
        for (i, c) in home.iter().enumerate() {
            let f = flat(c);
            members[fill[f]] = i;
            fill[f] += 1;
        }
        CellList {
            cells,
            width,
            members,
            starts,
            home,
        }
    }

    fn for_each_pair(
        &self,
        le: &LeesEdwards,
        r: &[Vector3<f64>],
        c2: f64,
        mut visit: impl FnMut(usize, usize, Vector3<f64>),
    ) {
        let n = self.cells as i64;
        let wrap = |k: i64| k.rem_euclid(n) as usize;
        let offset_cells = le.offset() / self.width;
        let mut xs: Vec<usize> = Vec::with_capacity(4);
        for i in 0..r.len() {
            let [cx, cy, cz] = self.home[i].map(|c| c as i64);
            for dy in -1..=1 {
                let y = cy + dy;
                // Across the bottom boundary the neighbour row is the top row shifted by
                // +offset; across the top, the bottom row shifted by -offset.
                let shift = if y < 0 {
                    offset_cells
                } else if y >= n {
                    -offset_cells
                } else {
                    0.0
                };
                xs.clear();
                let lo = ((cx - 1) as f64 + shift).floor() as i64;
                let hi = if shift == 0.0 { cx + 1 } else { lo + 3 };
                for x in lo..=hi {
                    let w = wrap(x);
                    if !xs.contains(&w) {
                        xs.push(w);
                    }
                }
                for &x in &xs {
                    for dz in -1..=1 {
                        let cell = (x * self.cells + wrap(y)) * self.cells + wrap(cz + dz);
                        for &j in &self.members[self.starts[cell]..self.starts[cell + 1]] {
                            if j <= i {
                                continue;
                            }
                            let rij = le.displacement(&r[i], &r[j]);
                            if rij.norm_squared() < c2 {
                                visit(i, j, rij);
                            }
                        }
                    }
                }
            }
        }
    }
}
