//! Pair search: all pairs for small systems, a Lees-Edwards-aware cell list for large ones,
//! and a Verlet list with a skin that is rebuilt (from the cell list) only when a particle
//! may have come within reach of a pair it does not list.
//! All visit every pair (i < j) whose minimum-image separation is below the diameter, so
//! the forces agree to round-off (only the summation order differs); the Verlet list
//! visits them in the all-pairs order, so its forces are bitwise those of all pairs.

use super::lees_edwards::{image_index, minimum_image, LeesEdwards};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Cells per side the Lees-Edwards cell list needs: the offset row spans four x cells,
/// which must be distinct.
pub const CELL_LIST_MIN_CELLS: usize = 4;

/// Skin of the Verlet list in diameters: pairs closer than d (1 + skin) are listed (the
/// common choice, LAMMPS's default for reduced units is 0.3 sigma). Reduced to L/2 - d where
/// the cell is smaller, so that a listed separation is always the minimum image.
pub const VERLET_SKIN: f64 = 0.3;

/// How candidate pairs are found. The default is the Verlet list: it visits the pairs in the
/// all-pairs order, so it is bitwise all pairs at any N, and it is the fastest measured at
/// every N (`cargo bench --bench figures`, VERIFICATION.md "Speed": 0.9 of the all-pairs
/// step at N = 18, 1/8 of the cell list's at N = 1000, 1/6 at N = 10,000).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PairSearch {
    /// Every pair, N(N-1)/2 distance evaluations.
    AllPairs,
    /// Cells of edge >= d; neighbours in the 3 x 3 x 3 block, with the row across the
    /// sheared y boundary shifted by the Lees-Edwards offset (4 x cells there).
    CellList,
    /// A Verlet list of the pairs within d (1 + [`VERLET_SKIN`]), kept between steps by the
    /// leapfrog's rate buffer and rebuilt when [`VerletList::update`] finds it may be stale.
    /// A call without a kept list (output-time observables, RK4) visits the same pairs in
    /// the same order without keeping a list.
    #[default]
    VerletList,
}

impl PairSearch {
    /// Call `visit(i, j, r_ij)` for every pair i < j with |r_ij| < cutoff.
    pub fn for_each_pair(
        self,
        le: &LeesEdwards,
        r: &[Vector3<f64>],
        cutoff: f64,
        visit: impl FnMut(usize, usize, Vector3<f64>),
    ) {
        let c2 = cutoff * cutoff;
        match self {
            // A cell list on fewer than CELL_LIST_MIN_CELLS cells per side would visit some
            // neighbour cells twice; there all pairs is both correct and cheaper.
            PairSearch::CellList if CellList::fits(le, cutoff) => {
                let mut cells = CellList::default();
                cells.rebuild(le, r, cutoff);
                cells.for_each_pair(le, r, c2, visit)
            }
            // The all-pairs order from a list with no skin, where a cell list fits.
            PairSearch::VerletList if CellList::fits(le, cutoff) => {
                let mut list = VerletList::default();
                list.rebuild_with_skin(le, r, cutoff, 0.0);
                list.for_each_pair(le, r, cutoff, visit)
            }
            _ => all_pairs(le, r, c2, visit),
        }
    }
}

/// Partners per block of the all-pairs search.
const PAIR_BLOCK: usize = 32;

/// The first `m` separations r_i - r_j in `sep` (rows x, y, z) turned into their minimum
/// images ([`LeesEdwards::displacement`], the same operations), with r^2 in row 3: a loop of
/// arithmetic alone over contiguous rows, which the compiler vectorises (the gathers of the
/// positions stay in the caller's loop). For the Verlet list's gathered pairs; the all-pairs
/// loop, whose partners are contiguous, was slower split this way (1.15 -> 1.42 us per
/// paper step with all pairs, `cargo bench --bench figures`).
#[inline(always)]
fn minimum_images(le: &LeesEdwards, sep: &mut [[f64; PAIR_BLOCK]; 4], m: usize) {
    let [x, y, z, r2] = sep;
    for k in 0..m.min(PAIR_BLOCK) {
        let d = minimum_image(
            Vector3::new(x[k], y[k], z[k]),
            le.length,
            le.inverse_length(),
            le.offset(),
        );
        (x[k], y[k], z[k], r2[k]) = (d.x, d.y, d.z, d.norm_squared());
    }
}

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

/// A cell list over the primary cell; its buffers are kept between rebuilds.
#[derive(Debug, Clone, Default)]
struct CellList {
    cells: usize,
    width: f64,
    /// Particle indices sorted by cell, and the start of each cell in that array.
    members: Vec<usize>,
    starts: Vec<usize>,
    home: Vec<[usize; 3]>,
}

impl CellList {
    /// True if the cell holds at least [`CELL_LIST_MIN_CELLS`] cells of edge `cutoff` per side.
    fn fits(le: &LeesEdwards, cutoff: f64) -> bool {
        (le.length / cutoff).floor() as usize >= CELL_LIST_MIN_CELLS
    }

    /// Sort the particles into cells of edge >= `cutoff` (no allocation once the buffers
    /// have grown to size).
    fn rebuild(&mut self, le: &LeesEdwards, r: &[Vector3<f64>], cutoff: f64) {
        let cells = ((le.length / cutoff).floor() as usize).max(1);
        let width = le.length / cells as f64;
        let index = |x: f64| ((x / width) as usize).min(cells - 1);
        self.home.clear();
        self.home.extend(r.iter().map(|ri| {
            let mut w = *ri;
            le.shift(&mut w);
            [index(w.x), index(w.y), index(w.z)]
        }));
        let flat = |c: &[usize; 3]| (c[0] * cells + c[1]) * cells + c[2];
        self.starts.clear();
        self.starts.resize(cells * cells * cells + 1, 0);
        for c in &self.home {
            self.starts[flat(c) + 1] += 1;
        }
        for k in 1..self.starts.len() {
            self.starts[k] += self.starts[k - 1];
        }
        self.members.clear();
        self.members.resize(r.len(), 0);
        // Fill each cell from its end backwards, visiting the particles in reverse, so the
        // members stay in ascending order and `starts` ends up at the cell starts.
        for k in 0..self.starts.len() - 1 {
            self.starts[k] = self.starts[k + 1];
        }
        for (i, c) in self.home.iter().enumerate().rev() {
            let f = flat(c);
            self.starts[f] -= 1;
            self.members[self.starts[f]] = i;
        }
        *self.starts.last_mut().expect("non-empty") = r.len();
        self.cells = cells;
        self.width = width;
    }

    fn for_each_pair(
        &self,
        le: &LeesEdwards,
        r: &[Vector3<f64>],
        c2: f64,
        mut visit: impl FnMut(usize, usize, Vector3<f64>),
    ) {
        for i in 0..r.len() {
            neighbour_cells(le, self.cells, self.width, self.home[i], |cell| {
                for &j in &self.members[self.starts[cell]..self.starts[cell + 1]] {
                    if j <= i {
                        continue;
                    }
                    let rij = le.displacement(&r[i], &r[j]);
                    if rij.norm_squared() < c2 {
                        visit(i, j, rij);
                    }
                }
            });
        }
    }
}

/// Call `f(cell)` for each distinct cell (flat index) of a grid of `cells`^3 cells of edge
/// `width` that can hold a partner within one cell edge of a particle in cell `home`: the
/// 3 x 3 x 3 block around it, with the row across the sheared y boundary shifted by the
/// Lees-Edwards offset (4 x cells there).
fn neighbour_cells(
    le: &LeesEdwards,
    cells: usize,
    width: f64,
    home: [usize; 3],
    mut f: impl FnMut(usize),
) {
    let n = cells as i64;
    let wrap = |k: i64| k.rem_euclid(n) as usize;
    let offset_cells = le.offset() / width;
    let [cx, cy, cz] = home.map(|c| c as i64);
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
        let lo = ((cx - 1) as f64 + shift).floor() as i64;
        let hi = if shift == 0.0 { cx + 1 } else { lo + 3 };
        let mut xs = [0usize; 4];
        let mut count = 0;
        for x in lo..=hi {
            let w = wrap(x);
            if !xs[..count].contains(&w) {
                xs[count] = w;
                count += 1;
            }
        }
        for &x in &xs[..count] {
            for dz in -1..=1 {
                f((x * cells + wrap(y)) * cells + wrap(cz + dz));
            }
        }
    }
}

/// Cells of edge >= `cutoff` whose members change one particle at a time: the partner
/// search of single-particle moves (the Metropolis sweep of a large system, O(1) per move
/// instead of O(N)). A particle's partners within `cutoff` are among the members of its
/// neighbour cells (the 3 x 3 x 3 block, the row across the sheared boundary shifted), as for
/// the cell list.
#[derive(Debug, Clone, PartialEq)]
pub struct CellGrid {
    cells: usize,
    width: f64,
    members: Vec<Vec<u32>>,
    home: Vec<usize>,
}

impl CellGrid {
    /// True if the cell holds at least [`CELL_LIST_MIN_CELLS`] cells of edge `cutoff` per
    /// side (else all partners are as cheap and the grid would visit cells twice).
    pub fn fits(le: &LeesEdwards, cutoff: f64) -> bool {
        CellList::fits(le, cutoff)
    }

    /// The grid of the positions `r` (wrapped into the primary cell).
    pub fn new(le: &LeesEdwards, r: &[Vector3<f64>], cutoff: f64) -> Self {
        let cells = ((le.length / cutoff).floor() as usize).max(1);
        let mut grid = CellGrid {
            cells,
            width: le.length / cells as f64,
            members: vec![Vec::new(); cells * cells * cells],
            home: Vec::with_capacity(r.len()),
        };
        for (i, ri) in r.iter().enumerate() {
            let c = grid.flat(grid.cell_of(ri));
            grid.members[c].push(i as u32);
            grid.home.push(c);
        }
        grid
    }

    fn cell_of(&self, p: &Vector3<f64>) -> [usize; 3] {
        p.map(|x| ((x / self.width) as usize).min(self.cells - 1))
            .into()
    }

    fn flat(&self, c: [usize; 3]) -> usize {
        (c[0] * self.cells + c[1]) * self.cells + c[2]
    }

    /// Call `f(j)` for every particle j that may lie within the cutoff of the position `p`
    /// (wrapped into the primary cell), p's own particle included.
    #[inline]
    pub fn for_each_candidate(&self, le: &LeesEdwards, p: &Vector3<f64>, mut f: impl FnMut(usize)) {
        neighbour_cells(le, self.cells, self.width, self.cell_of(p), |cell| {
            self.members[cell].iter().for_each(|&j| f(j as usize));
        });
    }

    /// Particle `i` moved to `p` (wrapped into the primary cell).
    pub fn moved(&mut self, i: usize, p: &Vector3<f64>) {
        let to = self.flat(self.cell_of(p));
        let from = self.home[i];
        if to != from {
            let at = self.members[from]
                .iter()
                .position(|&j| j as usize == i)
                .expect("a particle is a member of its home cell");
            self.members[from].swap_remove(at);
            self.members[to].push(i as u32);
            self.home[i] = to;
        }
    }
}

/// A Verlet (neighbour) list: the pairs i < j whose minimum-image separation was below
/// `cutoff + skin` when it was built, sorted as all pairs visits them, with the positions
/// of that moment.
///
/// When it must be rebuilt, under Lees-Edwards: in the sheared coordinates
/// xi = (x - sigma y, y, z), sigma = s - round(s_0) (s the strain, s_0 the strain at the build),
/// the images of a particle form the fixed lattice L Z^3 and the real separation of an
/// image pair is r = A(sigma) xi_ij with A(sigma) = [[1, sigma, 0], [0, 1, 0], [0, 0, 1]].
/// So r = r_0 + A(sigma_0) (dxi_i - dxi_j) + (sigma - sigma_0) y_ij xhat, where dxi_i is
/// particle i's displacement in xi since the build (reduced to the nearest lattice image):
/// the peculiar displacement delta_i = A(sigma_0) dxi_i (the real one minus the affine
/// streaming) and the moving images (the strain term). A pair can touch only with
/// |y_ij| < cutoff, so |r| >= |r_0| - 2 max_i |delta_i| - |s - s_0| cutoff, and a pair not
/// listed (|r_0| >= cutoff + skin) cannot touch while
///
/// ```text
/// 2 max_i |delta_i| + |s - s_0| cutoff < skin.
/// ```
///
/// The list is rebuilt as soon as that fails. With cutoff + skin <= L/2 a separation within
/// reach is the minimum image, so listing pairs (not images) suffices.
#[derive(Debug, Clone, Default)]
pub struct VerletList {
    /// First and second particle of each listed pair.
    first: Vec<u32>,
    second: Vec<u32>,
    /// Sheared coordinates xi of the particles at the build.
    reference: Vec<Vector3<f64>>,
    /// Strain at the build, and the integer subtracted from it in xi.
    built_strain: f64,
    strain_shift: f64,
    /// Cutoff and cell edge the list was built for.
    cutoff: f64,
    length: f64,
    /// The skin in use: d [`VERLET_SKIN`], at most L/2 - cutoff.
    skin: f64,
    /// The list holds every pair (the cell is too small for a skin): never stale.
    every_pair: bool,
    built: bool,
    rebuilds: u64,
    cells: CellList,
    pairs: Vec<(u32, u32)>,
}

/// Skins below this fraction of the cutoff list every pair instead (a list rebuilt nearly
/// every step would cost more than the pairs it saves).
const MIN_SKIN_FRACTION: f64 = 0.05;

impl VerletList {
    /// How often the list has been built.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    /// The number of listed pairs.
    pub fn len(&self) -> usize {
        self.first.len()
    }

    /// True if no pair is listed.
    pub fn is_empty(&self) -> bool {
        self.first.is_empty()
    }

    /// True if every pair that touches at positions `r` in cell `le` is listed (the
    /// criterion in the type's documentation).
    pub fn is_current(&self, le: &LeesEdwards, r: &[Vector3<f64>], cutoff: f64) -> bool {
        if !self.built
            || self.reference.len() != r.len()
            || self.cutoff != cutoff
            || self.length != le.length
        {
            return false;
        }
        if self.every_pair {
            return true;
        }
        let (l, inv) = (le.length, 1.0 / le.length);
        let reduce = |x: f64| x - image_index(x * inv) * l;
        let sigma = le.strain - self.strain_shift;
        let sigma0 = self.built_strain - self.strain_shift;
        let mut largest = 0.0f64;
        for (ri, xi0) in r.iter().zip(&self.reference) {
            let dy = reduce(ri.y - xi0.y);
            let dx = reduce(ri.x - sigma * ri.y - xi0.x) + sigma0 * dy;
            let dz = reduce(ri.z - xi0.z);
            largest = largest.max(dx * dx + dy * dy + dz * dz);
        }
        // Written so that NaN rebuilds.
        2.0 * largest.sqrt() + (le.strain - self.built_strain).abs() * cutoff < self.skin
    }

    /// Rebuild the list if it may miss a pair within `cutoff` at positions `r`; returns true
    /// if it rebuilt. No allocation once the buffers have grown to size.
    pub fn update(&mut self, le: &LeesEdwards, r: &[Vector3<f64>], cutoff: f64) -> bool {
        if self.is_current(le, r, cutoff) {
            return false;
        }
        self.rebuild(le, r, cutoff);
        true
    }

    fn rebuild(&mut self, le: &LeesEdwards, r: &[Vector3<f64>], cutoff: f64) {
        let skin = (VERLET_SKIN * cutoff).min(0.5 * le.length - cutoff);
        self.every_pair = skin < MIN_SKIN_FRACTION * cutoff;
        self.rebuild_with_skin(le, r, cutoff, skin);
    }

    /// Build the list of the pairs within `cutoff + skin` (every pair if `every_pair`).
    fn rebuild_with_skin(&mut self, le: &LeesEdwards, r: &[Vector3<f64>], cutoff: f64, skin: f64) {
        self.built = true;
        self.rebuilds += 1;
        self.cutoff = cutoff;
        self.length = le.length;
        self.skin = skin;
        self.built_strain = le.strain;
        self.strain_shift = le.strain.round();
        let sigma0 = le.strain - self.strain_shift;
        self.reference.clear();
        self.reference.extend(
            r.iter()
                .map(|ri| Vector3::new(ri.x - sigma0 * ri.y, ri.y, ri.z)),
        );
        self.first.clear();
        self.second.clear();
        if self.every_pair {
            return;
        }
        let reach = cutoff + self.skin;
        self.pairs.clear();
        let pairs = &mut self.pairs;
        let collect = |i: usize, j: usize, _| pairs.push((i as u32, j as u32));
        if CellList::fits(le, reach) {
            self.cells.rebuild(le, r, reach);
            self.cells.for_each_pair(le, r, reach * reach, collect);
            // The all-pairs order, so the contacts (and every force sum) are those of all
            // pairs bit for bit.
            self.pairs.sort_unstable();
        } else {
            all_pairs(le, r, reach * reach, collect);
        }
        self.first.extend(self.pairs.iter().map(|p| p.0));
        self.second.extend(self.pairs.iter().map(|p| p.1));
    }

    /// Call `visit(i, j, r_ij)` for every listed pair with |r_ij| < `cutoff`, in the order
    /// (i, then j) ascending: the pairs and separations of [`PairSearch::AllPairs`], bit for
    /// bit, while the list is current ([`VerletList::update`] first).
    pub fn for_each_pair(
        &self,
        le: &LeesEdwards,
        r: &[Vector3<f64>],
        cutoff: f64,
        mut visit: impl FnMut(usize, usize, Vector3<f64>),
    ) {
        let c2 = cutoff * cutoff;
        if self.every_pair {
            return all_pairs(le, r, c2, visit);
        }
        let mut sep = [[0.0; PAIR_BLOCK]; 4];
        let mut hit = [0usize; PAIR_BLOCK];
        for (is, js) in self
            .first
            .chunks(PAIR_BLOCK)
            .zip(self.second.chunks(PAIR_BLOCK))
        {
            for (k, (&i, &j)) in is.iter().zip(js).enumerate() {
                let d = r[i as usize] - r[j as usize];
                sep[0][k] = d.x;
                sep[1][k] = d.y;
                sep[2][k] = d.z;
            }
            minimum_images(le, &mut sep, is.len());
            let mut hits = 0;
            for (k, &r2) in sep[3][..is.len()].iter().enumerate() {
                hit[hits] = k;
                hits += usize::from(r2 < c2);
            }
            for &k in &hit[..hits] {
                visit(
                    is[k] as usize,
                    js[k] as usize,
                    Vector3::new(sep[0][k], sep[1][k], sep[2][k]),
                );
            }
        }
    }
}
