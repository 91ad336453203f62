//! The fixed cell grid and its per-cell trial lists.

use crate::{Criterion, Neighbour, NeighbourError, check_radii};
use rayon::prelude::*;
use sph_core::permutation::Cycles;
use sph_core::{Axis, Domain, Vec3};

/// Cells are made this much wider than the search radius, so that a particle
/// binned into a cell by a rounded division can never have a neighbour two
/// cells away.
const CELL_WIDTH_SAFETY: f64 = 1.0 + 1e-10;

/// At most this many cells per particle (plus a floor), so a tiny radius in a
/// large open domain cannot allocate an enormous empty grid. Coarser cells
/// are always correct, only slower.
const MAX_CELLS_PER_PARTICLE: usize = 4;
const MIN_CELL_CAP: usize = 64;

/// Particles binned into a fixed grid of cells, each at least as wide as the
/// search radius the grid was built for (Price 2012, §III.B, design choice 1).
///
/// The grid keeps the particles' positions, wrapped into the periodic box, in
/// cell order, so a cell's particles and their trial candidates are read from
/// contiguous memory.
#[derive(Debug, Clone)]
pub struct NeighbourGrid {
    periodic: [bool; 3],
    box_length: Vec3,
    origin: Vec3,
    inverse_width: Vec3,
    cells: [usize; 3],
    /// Cell edge lengths.
    width: Vec3,
    radius: f64,
    /// `cell_start[c]..cell_start[c + 1]` are the slots of cell `c`.
    cell_start: Vec<u32>,
    /// Original particle index of each slot.
    order: Vec<u32>,
    /// Wrapped position of each slot.
    position: Vec<Vec3>,
    /// Bounding box (lower, upper) of each cell's particles.
    bounds: Vec<[Vec3; 2]>,
}

/// Candidate neighbours shared by all particles of one cell (Price 2012,
/// §III.B, design choice 3): indices and periodic-image positions, stored
/// as separate coordinate arrays so distance tests stream and vectorise.
#[derive(Debug, Clone, Default)]
pub struct TrialList {
    /// Original index of each candidate.
    pub index: Vec<u32>,
    /// x of each candidate's image.
    pub x: Vec<f64>,
    /// y of each candidate's image.
    pub y: Vec<f64>,
    /// z of each candidate's image.
    pub z: Vec<f64>,
}

impl TrialList {
    /// An empty list.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether there are no candidates.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// Remove all candidates, keeping the allocation.
    pub fn clear(&mut self) {
        self.index.clear();
        self.x.clear();
        self.y.clear();
        self.z.clear();
    }

    #[inline]
    fn push(&mut self, index: u32, p: Vec3) {
        self.index.push(index);
        self.x.push(p.x);
        self.y.push(p.y);
        self.z.push(p.z);
    }

    /// Image position of candidate `k`.
    #[inline]
    pub fn position(&self, k: usize) -> Vec3 {
        Vec3::new(self.x[k], self.y[k], self.z[k])
    }

    /// Append to `out` every candidate strictly within `radius` of `x`
    /// (`x` must be the wrapped position of a particle of the cell).
    pub fn neighbours_within(&self, x: Vec3, radius: f64, out: &mut Vec<Neighbour>) {
        let r2_max = radius * radius;
        for k in 0..self.len() {
            let dx = x - self.position(k);
            if dx.length_squared() < r2_max {
                out.push(Neighbour {
                    index: self.index[k],
                    separation: dx,
                });
            }
        }
    }
}

/// Per-particle search radii for the symmetric criterion, with their maximum
/// (computed once, so each trial list knows how far to look).
#[derive(Debug, Clone, Copy)]
pub struct ScatterRadii<'a> {
    radii: &'a [f64],
    max: f64,
    /// The largest radius in each cell of a grid
    /// ([`NeighbourGrid::cell_maxima`]), when given.
    cell_max: Option<&'a [f64]>,
}

impl<'a> ScatterRadii<'a> {
    /// Check the radii (finite, non-negative) and find their maximum.
    pub fn new(radii: &'a [f64]) -> Result<Self, NeighbourError> {
        let max = check_radii(radii, radii.len())?;
        Ok(Self {
            radii,
            max,
            cell_max: None,
        })
    }

    /// With the largest radius of each cell of the grid the trial lists
    /// come from (`grid.cell_maxima(radii)`): a trial list then skips a
    /// whole cell that neither the gather radius nor any of its own
    /// particles' radii can bridge, instead of testing each of its
    /// particles. The list is the same, candidate for candidate.
    pub fn with_cell_maxima(self, cell_max: &'a [f64]) -> Self {
        Self {
            cell_max: Some(cell_max),
            ..self
        }
    }

    /// The largest radius.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// The largest radius in `cell` (the largest of all without the
    /// per-cell maxima).
    fn max_in(&self, cell: usize) -> f64 {
        self.cell_max.map_or(self.max, |m| m[cell])
    }
}

/// Counts from a search, for benchmarks and diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SearchCounts {
    /// Neighbour pairs found (each ordered pair a->b once, self included).
    pub neighbours: u64,
    /// Candidate distances tested.
    pub candidates: u64,
}

/// The checks every build makes before touching the positions.
fn check_inputs(
    domain: &Domain,
    positions: &[Vec3],
    cell_size: f64,
    radius: f64,
) -> Result<(), NeighbourError> {
    let n = positions.len();
    if n >= u32::MAX as usize {
        return Err(NeighbourError::TooManyParticles { count: n });
    }
    if !(radius.is_finite() && radius > 0.0) {
        return Err(NeighbourError::InvalidGridRadius { radius });
    }
    if !(cell_size.is_finite() && cell_size > 0.0) {
        return Err(NeighbourError::InvalidGridRadius { radius: cell_size });
    }
    check_box(domain, radius)?;
    match positions.iter().position(|x| !x.is_finite()) {
        Some(index) => {
            let x = positions[index];
            Err(NeighbourError::NonFinitePosition {
                index,
                x: x.x,
                y: x.y,
                z: x.z,
            })
        }
        None => Ok(()),
    }
}

impl NeighbourGrid {
    /// Bin `positions` into cells at least `radius` wide: every neighbour
    /// within `radius` lies in the 27 cells around a particle's own (the
    /// seed paper's fixed grid).
    ///
    /// Every later query must use search radii no larger than `radius`. On a
    /// periodic axis `radius` must be below half the box length.
    pub fn build(domain: &Domain, positions: &[Vec3], radius: f64) -> Result<Self, NeighbourError> {
        Self::build_with_cell_size(domain, positions, radius, radius)
    }

    /// Bin `positions` into cells at least `cell_size` wide, for queries up to
    /// `radius`. A query of reach r scans the ceil(r / width) cells on each
    /// side, so cells sized for the typical particle keep trial lists short in
    /// clustered flows (turbulence) where a few particles in voids have a
    /// much larger h; with `cell_size = radius` this is [`NeighbourGrid::build`].
    pub fn build_with_cell_size(
        domain: &Domain,
        positions: &[Vec3],
        cell_size: f64,
        radius: f64,
    ) -> Result<Self, NeighbourError> {
        check_inputs(domain, positions, cell_size, radius)?;
        let wrapped = positions.iter().map(|&x| domain.wrap(x)).collect();
        Ok(Self::from_wrapped(domain, wrapped, cell_size, radius))
    }

    /// [`NeighbourGrid::build_with_cell_size`] that takes the positions
    /// instead of copying them, so only one copy exists while the grid is
    /// queried: on success `positions` is left empty and the grid holds them
    /// (wrapped, in cell order) until [`NeighbourGrid::into_positions`]; on
    /// failure it is untouched. For a caller that renumbers its particles
    /// into cell order ([`NeighbourGrid::renumber_to_cell_order`]), what
    /// comes back is its positions in the new order.
    pub fn build_taking_positions(
        domain: &Domain,
        positions: &mut Vec<Vec3>,
        cell_size: f64,
        radius: f64,
    ) -> Result<Self, NeighbourError> {
        check_inputs(domain, positions, cell_size, radius)?;
        let mut wrapped = std::mem::take(positions);
        for x in &mut wrapped {
            *x = domain.wrap(*x);
        }
        Ok(Self::from_wrapped(domain, wrapped, cell_size, radius))
    }

    /// The wrapped positions in slot (cell) order, giving up the grid.
    pub fn into_positions(self) -> Vec<Vec3> {
        self.position
    }

    /// The grid of checked, wrapped positions.
    fn from_wrapped(domain: &Domain, wrapped: Vec<Vec3>, cell_size: f64, radius: f64) -> Self {
        let n = wrapped.len();
        let mut lo = Vec3::splat(f64::INFINITY);
        let mut hi = Vec3::splat(f64::NEG_INFINITY);
        for &w in &wrapped {
            lo = lo.min(w);
            hi = hi.max(w);
        }

        let periodic = Axis::ALL.map(|a| domain.is_periodic(a));
        let mut origin = Vec3::ZERO;
        let mut extent = Vec3::ZERO;
        for i in 0..3 {
            if periodic[i] {
                origin[i] = domain.min()[i];
                extent[i] = domain.lengths()[i];
            } else if n > 0 {
                origin[i] = lo[i];
                extent[i] = hi[i] - lo[i];
            }
        }
        let min_width = cell_size * CELL_WIDTH_SAFETY;
        let mut cells = [0usize; 3];
        for i in 0..3 {
            // floor keeps every cell at least min_width wide.
            cells[i] = ((extent[i] / min_width).floor() as usize).max(1);
        }
        let cap = (MAX_CELLS_PER_PARTICLE * n).max(MIN_CELL_CAP);
        while cells.iter().product::<usize>() > cap {
            let largest = (0..3).max_by_key(|&i| cells[i]).unwrap_or(0);
            cells[largest] = cells[largest].div_ceil(2);
        }
        let inverse_width = Vec3::from_array(std::array::from_fn(|i| {
            if extent[i] > 0.0 {
                cells[i] as f64 / extent[i]
            } else {
                0.0
            }
        }));

        let width = Vec3::from_array(std::array::from_fn(|i| {
            if extent[i] > 0.0 {
                extent[i] / cells[i] as f64
            } else {
                f64::INFINITY
            }
        }));
        let mut grid = Self {
            periodic,
            box_length: domain.lengths(),
            origin,
            inverse_width,
            cells,
            width,
            radius,
            cell_start: Vec::new(),
            order: Vec::new(),
            position: Vec::new(),
            bounds: Vec::new(),
        };
        grid.bin(wrapped);
        grid
    }

    /// Counting sort of the particles into cells (stable, so deterministic).
    fn bin(&mut self, mut wrapped: Vec<Vec3>) {
        let n_cells = self.n_cells();
        let cell_of: Vec<u32> = wrapped.iter().map(|&x| self.cell_of(x) as u32).collect();
        let mut count = vec![0u32; n_cells + 1];
        for &c in &cell_of {
            count[c as usize + 1] += 1;
        }
        for c in 0..n_cells {
            count[c + 1] += count[c];
        }
        self.cell_start = count.clone();
        let mut next = count;
        self.order = vec![0; wrapped.len()];
        for (index, &c) in cell_of.iter().enumerate() {
            let slot = next[c as usize] as usize;
            next[c as usize] += 1;
            self.order[slot] = index as u32;
        }
        drop(cell_of);
        // Sorted in place (a sorted copy beside the unsorted one was the
        // largest transient of the step).
        Cycles::of(&self.order).apply(&mut wrapped, &self.order);
        self.position = wrapped;
        self.bounds = (0..n_cells)
            .map(|c| {
                let slots = self.slots(c);
                let mut lo = Vec3::splat(f64::INFINITY);
                let mut hi = Vec3::splat(f64::NEG_INFINITY);
                for p in &self.position[slots] {
                    lo = lo.min(*p);
                    hi = hi.max(*p);
                }
                [lo, hi]
            })
            .collect();
    }

    #[inline]
    fn cell_of(&self, x: Vec3) -> usize {
        let mut c = [0usize; 3];
        for i in 0..3 {
            let f = ((x[i] - self.origin[i]) * self.inverse_width[i]).floor();
            // Clamp: positions on the upper face (open axes) or rounding at a face.
            c[i] = if f > 0.0 {
                (f as usize).min(self.cells[i] - 1)
            } else {
                0
            };
        }
        c[0] + self.cells[0] * (c[1] + self.cells[1] * c[2])
    }

    #[inline]
    fn slots(&self, cell: usize) -> std::ops::Range<usize> {
        self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize
    }

    /// Renumber the particles in cell order: returns `order` such that the
    /// particle now at index `k` is the one that was at `order[k]`, and from
    /// then on the grid names particles by their new indices (cell `c` holds
    /// exactly the indices [`NeighbourGrid::cell_range`]`(c)`). The caller
    /// must permute its own arrays with the same `order` (e.g. with
    /// `sph_core::Particles::permute`).
    pub fn renumber_to_cell_order(&mut self) -> Vec<u32> {
        let identity: Vec<u32> = (0..self.order.len() as u32).collect();
        std::mem::replace(&mut self.order, identity)
    }

    /// The slots of `cell`: after [`NeighbourGrid::renumber_to_cell_order`],
    /// these are the indices of its particles.
    pub fn cell_range(&self, cell: usize) -> std::ops::Range<usize> {
        self.slots(cell)
    }

    /// The largest search radius this grid supports.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Number of cells along each axis.
    pub fn cells_per_axis(&self) -> [usize; 3] {
        self.cells
    }

    /// Total number of cells.
    pub fn n_cells(&self) -> usize {
        self.cells.iter().product()
    }

    /// Number of particles binned.
    pub fn n_particles(&self) -> usize {
        self.order.len()
    }

    /// Indices of the cells that hold at least one particle, in cell order.
    pub fn occupied_cells(&self) -> Vec<usize> {
        (0..self.n_cells())
            .filter(|&c| self.cell_start[c] < self.cell_start[c + 1])
            .collect()
    }

    /// Original indices of the particles in `cell`.
    pub fn cell_particles(&self, cell: usize) -> &[u32] {
        &self.order[self.slots(cell)]
    }

    /// Wrapped positions of the particles in `cell`, in the order of
    /// [`NeighbourGrid::cell_particles`].
    pub fn cell_positions(&self, cell: usize) -> &[Vec3] {
        &self.position[self.slots(cell)]
    }

    /// The largest of `radii` (indexed by particle) in each cell, for
    /// [`ScatterRadii::with_cell_maxima`]; 0 in an empty cell.
    pub fn cell_maxima(&self, radii: &[f64]) -> Result<Vec<f64>, NeighbourError> {
        if radii.len() != self.n_particles() {
            return Err(NeighbourError::LengthMismatch {
                what: "scatter radii",
                expected: self.n_particles(),
                found: radii.len(),
            });
        }
        Ok((0..self.n_cells())
            .map(|c| {
                self.slots(c)
                    .map(|slot| radii[self.order[slot] as usize])
                    .fold(0.0, f64::max)
            })
            .collect())
    }

    /// Fill `out` with the trial neighbours of `cell`: every particle image
    /// within `gather_radius` of the bounding box of the cell's particles,
    /// and, when `scatter` is given, every image within its own radius of that
    /// box (what the symmetric force sum needs).
    ///
    /// Each candidate is tested once against the box, so the per-particle
    /// distance loops that follow see only nearby images.
    pub fn trial_list(
        &self,
        cell: usize,
        gather_radius: f64,
        scatter: Option<&ScatterRadii<'_>>,
        out: &mut TrialList,
    ) -> Result<(), NeighbourError> {
        out.clear();
        if !(gather_radius.is_finite() && gather_radius >= 0.0) {
            return Err(NeighbourError::InvalidGridRadius {
                radius: gather_radius,
            });
        }
        let reach_max = gather_radius.max(scatter.map_or(0.0, |s| s.max));
        if reach_max > self.radius {
            return Err(NeighbourError::RadiusExceedsGrid {
                radius: reach_max,
                grid_radius: self.radius,
            });
        }
        if let Some(s) = scatter
            && s.radii.len() != self.n_particles()
        {
            return Err(NeighbourError::LengthMismatch {
                what: "scatter radii",
                expected: self.n_particles(),
                found: s.radii.len(),
            });
        }
        let slots = self.slots(cell);
        if slots.is_empty() {
            return Ok(());
        }
        let [lo, hi] = self.bounds[cell];
        self.scan_cells(cell, reach_max, |other, shift| {
            // The whole cell first: no particle in it is nearer the box than
            // its bounding box is (rounding is monotone, so this holds for
            // the computed gaps too), nor has a larger radius than its
            // largest. An empty cell's box is inverted: an infinite gap.
            let reach = match scatter {
                Some(s) => gather_radius.max(s.max_in(other)),
                None => gather_radius,
            };
            let [other_lo, other_hi] = self.bounds[other];
            let gap = (lo - (other_hi + shift))
                .max((other_lo + shift) - hi)
                .max(Vec3::ZERO);
            if gap.length_squared() >= reach * reach {
                return;
            }
            for slot in self.slots(other) {
                let y = self.position[slot] + shift;
                let gap = (lo - y).max(y - hi).max(Vec3::ZERO);
                let b = self.order[slot];
                let reach = match scatter {
                    Some(s) => gather_radius.max(s.radii[b as usize]),
                    None => gather_radius,
                };
                if gap.length_squared() < reach * reach {
                    out.push(b, y);
                }
            }
        });
        Ok(())
    }

    /// The slots (after [`NeighbourGrid::renumber_to_cell_order`]: the
    /// particle indices) that a query of `reach` (at most
    /// [`NeighbourGrid::radius`]) from any particle of the cells
    /// `first_cell..=last_cell` can find, as a circular run `(start, len)`:
    /// cells are numbered with z slowest, so the run is the whole z-layers
    /// from the first cell's layer minus the layers a query scans below it to
    /// the last cell's layer plus those above (wrapping on a periodic axis).
    /// `None` when the run would be every particle. Lets a caller size
    /// per-range buffers (the single loop's reaction buffers) to what a run
    /// of cells can touch.
    pub fn reachable_slots(
        &self,
        first_cell: usize,
        last_cell: usize,
        reach: f64,
    ) -> Option<(usize, usize)> {
        let n = self.n_particles();
        let layer = self.cells[0] * self.cells[1];
        let nz = self.cells[2];
        if first_cell > last_cell || last_cell >= self.n_cells() || !self.width[2].is_finite() {
            return None;
        }
        let reach = reach.min(self.radius);
        let span = ((reach / self.width[2]).ceil() as usize).max(1);
        let (k_first, k_last) = (first_cell / layer, last_cell / layer);
        let layer_start = |k: usize| self.cell_start[k * layer] as usize;
        if !self.periodic[2] {
            let lo = k_first.saturating_sub(span);
            let hi = (k_last + span).min(nz - 1);
            let (start, end) = (layer_start(lo), layer_start(hi + 1));
            return (end - start < n).then_some((start, end - start));
        }
        if k_last - k_first + 1 + 2 * span >= nz {
            return None;
        }
        let lo = (k_first + nz - span) % nz;
        let hi = (k_last + span) % nz;
        let (start, end) = (layer_start(lo), layer_start(hi + 1));
        // Whether the run wraps is a question about layers, not slots: a
        // wrapped run whose excluded layers are all empty has end == start
        // and holds every particle, not none.
        let len = if lo <= hi {
            end - start
        } else {
            n - start + end
        };
        (len < n).then_some((start, len))
    }

    /// Visit each cell (and the periodic shift of its image) that covers
    /// `reach` around the particles of `cell`: ceil(reach / width) cells on
    /// each side (at least one) along each axis.
    fn scan_cells(&self, cell: usize, reach: f64, mut visit: impl FnMut(usize, Vec3)) {
        let centre = [
            cell % self.cells[0],
            (cell / self.cells[0]) % self.cells[1],
            cell / (self.cells[0] * self.cells[1]),
        ];
        let span: [i64; 3] = std::array::from_fn(|i| {
            if self.width[i].is_finite() {
                let span = ((reach / self.width[i]).ceil() as i64).max(1);
                // On an open axis no cell lies more than cells - 1 away, and
                // one much thinner than the reach (its particles a hair
                // apart: a single cell of that width) would otherwise step
                // through ceil(reach / width) empty positions past its edge,
                // up to ~1e15 of them. (Periodic axes need every image; there
                // the cell cap keeps reach / width below cells / 2.)
                if self.periodic[i] {
                    span
                } else {
                    span.min(self.cells[i] as i64 - 1).max(0)
                }
            } else {
                0
            }
        });
        for dk in -span[2]..=span[2] {
            let Some((k, shift_z)) = self.neighbour_coordinate(2, centre[2], dk) else {
                continue;
            };
            for dj in -span[1]..=span[1] {
                let Some((j, shift_y)) = self.neighbour_coordinate(1, centre[1], dj) else {
                    continue;
                };
                for di in -span[0]..=span[0] {
                    let Some((i, shift_x)) = self.neighbour_coordinate(0, centre[0], di) else {
                        continue;
                    };
                    let other = i + self.cells[0] * (j + self.cells[1] * k);
                    visit(other, Vec3::new(shift_x, shift_y, shift_z));
                }
            }
        }
    }

    /// Coordinate of the neighbouring cell `centre + delta` along `axis` and
    /// the periodic shift to add to its particles' positions; `None` past an
    /// open edge.
    #[inline]
    fn neighbour_coordinate(&self, axis: usize, centre: usize, delta: i64) -> Option<(usize, f64)> {
        let n = self.cells[axis] as i64;
        let c = centre as i64 + delta;
        if self.periodic[axis] {
            let wraps = c.div_euclid(n);
            Some((
                (c - wraps * n) as usize,
                wraps as f64 * self.box_length[axis],
            ))
        } else if (0..n).contains(&c) {
            Some((c as usize, 0.0))
        } else {
            None
        }
    }

    /// The neighbour list of every particle (self included), indexed like the
    /// input; within each list the order is the grid's (deterministic).
    /// `radii[a]` is particle a's search radius (e.g. R h_a); all must be at
    /// most [`NeighbourGrid::radius`].
    pub fn neighbour_lists(
        &self,
        radii: &[f64],
        criterion: Criterion,
    ) -> Result<Vec<Vec<Neighbour>>, NeighbourError> {
        let per_cell = self.map_cells(
            radii,
            criterion,
            |trial, x, ra, out: &mut Vec<Neighbour>| {
                for k in 0..trial.len() {
                    let dx = x - trial.position(k);
                    let b = trial.index[k];
                    if criterion.includes(dx.length_squared(), ra, radii[b as usize]) {
                        out.push(Neighbour {
                            index: b,
                            separation: dx,
                        });
                    }
                }
            },
        )?;
        let mut lists = vec![Vec::new(); self.n_particles()];
        for (cell, cell_lists) in per_cell {
            for (&a, list) in self.cell_particles(cell).iter().zip(cell_lists) {
                lists[a as usize] = list;
            }
        }
        Ok(lists)
    }

    /// Count neighbours and candidate tests without storing lists (the cost of
    /// the search itself, for benchmarks).
    pub fn count_neighbours(
        &self,
        radii: &[f64],
        criterion: Criterion,
    ) -> Result<SearchCounts, NeighbourError> {
        let per_cell =
            self.map_cells(radii, criterion, |trial, x, ra, out: &mut SearchCounts| {
                out.candidates += trial.len() as u64;
                for k in 0..trial.len() {
                    let dx = x - trial.position(k);
                    let b = trial.index[k];
                    if criterion.includes(dx.length_squared(), ra, radii[b as usize]) {
                        out.neighbours += 1;
                    }
                }
            })?;
        Ok(per_cell.into_iter().flat_map(|(_, counts)| counts).fold(
            SearchCounts::default(),
            |acc, c| SearchCounts {
                neighbours: acc.neighbours + c.neighbours,
                candidates: acc.candidates + c.candidates,
            },
        ))
    }

    /// Run `visit` for every particle of every occupied cell (cells in
    /// parallel) with the cell's trial list; returns one `T` per particle,
    /// grouped by cell.
    fn map_cells<T, F>(
        &self,
        radii: &[f64],
        criterion: Criterion,
        visit: F,
    ) -> Result<Vec<(usize, Vec<T>)>, NeighbourError>
    where
        T: Default + Send,
        F: Fn(&TrialList, Vec3, f64, &mut T) + Sync,
    {
        let largest = check_radii(radii, self.n_particles())?;
        if largest > self.radius {
            return Err(NeighbourError::RadiusExceedsGrid {
                radius: largest,
                grid_radius: self.radius,
            });
        }
        // The per-cell maxima prune whole cells; the oracle tests compare
        // these lists with the brute-force ones, so they check the pruning.
        let cell_maxima = match criterion {
            Criterion::Symmetric => self.cell_maxima(radii)?,
            Criterion::Gather => Vec::new(),
        };
        let scatter = (criterion == Criterion::Symmetric).then_some(ScatterRadii {
            radii,
            max: largest,
            cell_max: Some(&cell_maxima),
        });
        self.occupied_cells()
            .into_par_iter()
            .map_init(TrialList::new, |trial, cell| {
                let members = self.cell_particles(cell);
                let gather = members
                    .iter()
                    .map(|&a| radii[a as usize])
                    .fold(0.0, f64::max);
                self.trial_list(cell, gather, scatter.as_ref(), trial)?;
                let results = members
                    .iter()
                    .zip(self.cell_positions(cell))
                    .map(|(&a, &x)| {
                        let mut out = T::default();
                        visit(trial, x, radii[a as usize], &mut out);
                        out
                    })
                    .collect();
                Ok((cell, results))
            })
            .collect()
    }
}

/// A radius of half a periodic box or more is refused.
pub(crate) fn check_box(domain: &Domain, radius: f64) -> Result<(), NeighbourError> {
    for axis in Axis::ALL {
        if domain.is_periodic(axis) {
            let half_length = 0.5 * domain.lengths()[axis.index()];
            if radius >= half_length {
                return Err(NeighbourError::RadiusTooLargeForBox {
                    radius,
                    axis: axis.name(),
                    half_length,
                });
            }
        }
    }
    Ok(())
}
