//! Deposition of particle quantities onto a uniform grid with the SPH kernel.
//!
//! Each particle spreads its mass over the cells whose centres lie inside its
//! kernel support with weights `W(|x_cell - x_a|, h_a)` normalised to sum to
//! one over those cells, so the deposited mass equals the particle mass to
//! round-off whatever h is compared with the cell size (a particle whose
//! support holds no cell centre goes to the cell that contains it). This is
//! the conservative form of the SPH interpolation
//! `A(x) = sum_b (m_b/rho_b) A_b W(x - x_b, h_b)` (Price 2012 Eq. 1 applied
//! at grid points; `../shared/PHYSICS_REFERENCE.md` §9, "deposition").
//!
//! Parallel over slabs of the grid: each slab sums its particles in particle
//! order, so every cell's value is the same sum in the same order whatever
//! the number of threads (bit-identical results), with no atomics and no
//! per-thread grids. Work is O(N n_support + cells).

use crate::AnalysisError;
use ndarray::{Array3, Array4, Axis};
use rayon::prelude::*;
use sph_core::Vec3;
use sph_kernels::Kernel;

/// A uniform grid of `cells`^3 cubic cells over the cube
/// `[min, min + length)^3`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    /// Lower corner of the grid.
    pub min: Vec3,
    /// Side of the cube.
    pub length: f64,
    /// Cells along each axis.
    pub cells: usize,
    /// Whether kernel contributions that leave the cube come back on the
    /// other side (a periodic box) or are dropped.
    pub periodic: bool,
}

impl GridSpec {
    /// A periodic grid over `[min, min + length)^3`.
    pub fn periodic_cube(min: Vec3, length: f64, cells: usize) -> Result<Self, AnalysisError> {
        let spec = Self {
            min,
            length,
            cells,
            periodic: true,
        };
        spec.validate()?;
        Ok(spec)
    }

    fn validate(&self) -> Result<(), AnalysisError> {
        if self.cells == 0 || self.cells > 4096 {
            return Err(AnalysisError::Parameter(format!(
                "grid cells = {} must be in 1..=4096",
                self.cells
            )));
        }
        if !(self.length.is_finite() && self.length > 0.0 && self.min.is_finite()) {
            return Err(AnalysisError::Parameter(format!(
                "grid of side {} at {} is not a finite cube",
                self.length, self.min
            )));
        }
        Ok(())
    }

    /// The side of one cell.
    pub fn spacing(&self) -> f64 {
        self.length / self.cells as f64
    }

    /// The volume of one cell.
    pub fn cell_volume(&self) -> f64 {
        self.spacing().powi(3)
    }

    /// The centre of cell (i, j, k).
    pub fn cell_centre(&self, index: [usize; 3]) -> Vec3 {
        let dx = self.spacing();
        self.min
            + Vec3::new(
                index[0] as f64 + 0.5,
                index[1] as f64 + 0.5,
                index[2] as f64 + 0.5,
            ) * dx
    }
}

/// The particle data that deposition, projection and statistics read.
#[derive(Debug, Clone, Copy)]
pub struct ParticleView<'a> {
    /// Positions.
    pub position: &'a [Vec3],
    /// Masses.
    pub mass: &'a [f64],
    /// Smoothing lengths h (the support is the kernel's radius times h).
    pub smoothing_length: &'a [f64],
    /// SPH densities.
    pub density: &'a [f64],
}

impl ParticleView<'_> {
    /// The number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Checks lengths and values; the error names the first bad particle.
    pub fn validate(&self) -> Result<(), AnalysisError> {
        let n = self.position.len();
        for (name, len) in [
            ("mass", self.mass.len()),
            ("smoothing_length", self.smoothing_length.len()),
            ("density", self.density.len()),
        ] {
            if len != n {
                return Err(AnalysisError::Parameter(format!(
                    "{name} has {len} values for {n} positions"
                )));
            }
        }
        for a in 0..n {
            let bad = |what: &str, value: String| {
                Err(AnalysisError::Particle {
                    index: a,
                    message: format!("{what} = {value}"),
                })
            };
            if !self.position[a].is_finite() {
                return bad("position", self.position[a].to_string());
            }
            if !(self.mass[a].is_finite() && self.mass[a] >= 0.0) {
                return bad("mass", self.mass[a].to_string());
            }
            if !(self.smoothing_length[a].is_finite() && self.smoothing_length[a] > 0.0) {
                return bad("smoothing length", self.smoothing_length[a].to_string());
            }
            if !(self.density[a].is_finite() && self.density[a] > 0.0) {
                return bad("density", self.density[a].to_string());
            }
        }
        Ok(())
    }
}

/// How deposited fields are normalised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Normalisation {
    /// The SPH interpolant sum (m/rho) A w / V_cell: right for densities of
    /// extensive quantities (momentum density when A = rho v).
    #[default]
    Plain,
    /// Divided by the interpolant of 1, sum (m/rho) w / V_cell (Shepard):
    /// right for intensive quantities such as velocity, exact for a
    /// constant field even where the particles are sparse.
    Shepard,
}

/// Grids made by [`deposit`].
#[derive(Debug, Clone, PartialEq)]
pub struct Deposited {
    /// Mass per unit volume; sum(density) V_cell = total mass.
    pub density: Array3<f64>,
    /// One grid per requested field, in the order given.
    pub fields: Vec<Array3<f64>>,
}

/// Kernel samples per cell and axis, ceil(1.2 dx/h) up to 4: the cell
/// centre when h >= 1.2 dx (the lattice spacing of N^3 particles on an N^3
/// grid), else the mean of s^3 points spread over the cell, so that a
/// particle of h below the cell size still spreads its mass smoothly (the
/// centre-only weights alias: a 1% density ripple for a 32^3 lattice on a
/// 24^3 grid, 9.5e-4 with 2^3 sub-samples).
fn sub_samples(h: f64, dx: f64) -> usize {
    ((1.2 * dx / h).ceil() as usize).clamp(1, 4)
}

/// The cells (unwrapped indices, may be negative or beyond `cells` in a
/// periodic grid) holding sample points within `radius` of `x` along one
/// axis: centres for one sample per cell, else any cell the support reaches.
pub(crate) fn cell_range(x: f64, radius: f64, min: f64, dx: f64, samples: usize) -> (i64, i64) {
    let inset = if samples == 1 { 0.5 } else { 0.0 };
    let lo = ((x - radius - min) / dx - inset).ceil() as i64 - i64::from(samples > 1);
    let hi = ((x + radius - min) / dx - inset).floor() as i64;
    if hi < lo {
        let nearest = ((x - min) / dx).floor() as i64;
        (nearest, nearest)
    } else {
        (lo, hi)
    }
}

/// Wraps an unwrapped cell index into the grid, or `None` outside a
/// non-periodic grid.
#[inline]
pub(crate) fn wrap(index: i64, cells: usize, periodic: bool) -> Option<usize> {
    let n = cells as i64;
    if periodic {
        Some(index.rem_euclid(n) as usize)
    } else if (0..n).contains(&index) {
        Some(index as usize)
    } else {
        None
    }
}

/// For each slab of `slab_width` planes along an axis of `cells` planes, the
/// particles (in increasing order) whose unwrapped plane range touches it.
pub(crate) fn slab_lists(
    ranges: &[(i64, i64)],
    cells: usize,
    slab_width: usize,
    periodic: bool,
) -> Vec<Vec<u32>> {
    let slabs = cells.div_ceil(slab_width);
    let mut lists = vec![Vec::new(); slabs];
    let mut touched = vec![usize::MAX; slabs];
    for (a, &(lo, hi)) in ranges.iter().enumerate() {
        if hi - lo + 1 >= cells as i64 && periodic {
            for list in &mut lists {
                list.push(a as u32);
            }
            continue;
        }
        for index in lo..=hi {
            if let Some(plane) = wrap(index, cells, periodic) {
                let slab = plane / slab_width;
                if touched[slab] != a {
                    touched[slab] = a;
                    lists[slab].push(a as u32);
                }
            }
        }
    }
    lists
}

/// The slab width that gives a few slabs per thread (more than the threads,
/// for balance; the result does not depend on it).
pub(crate) fn slab_width(cells: usize) -> usize {
    let slabs = (4 * rayon::current_num_threads()).clamp(1, cells.max(1));
    cells.div_ceil(slabs)
}

/// Deposits the particles' density, and each of `fields` (one value per
/// particle), onto `grid` with `kernel`.
///
/// ```
/// use sph_analysis::grid::{deposit, GridSpec, Normalisation, ParticleView};
/// use sph_core::Vec3;
/// use sph_kernels::CubicM4;
/// let position = vec![Vec3::splat(0.5)];
/// let (mass, h, rho) = (vec![2.0], vec![0.1], vec![1.0]);
/// let particles = ParticleView { position: &position, mass: &mass, smoothing_length: &h, density: &rho };
/// let grid = GridSpec::periodic_cube(Vec3::ZERO, 1.0, 16).unwrap();
/// let out = deposit(CubicM4, &particles, &grid, &[], Normalisation::Plain).unwrap();
/// let total: f64 = out.density.sum() * grid.cell_volume();
/// assert!((total - 2.0).abs() < 1e-12);
/// ```
pub fn deposit<K: Kernel>(
    kernel: K,
    particles: &ParticleView<'_>,
    grid: &GridSpec,
    fields: &[&[f64]],
    normalisation: Normalisation,
) -> Result<Deposited, AnalysisError> {
    grid.validate()?;
    particles.validate()?;
    for (f, field) in fields.iter().enumerate() {
        if field.len() != particles.len() {
            return Err(AnalysisError::Parameter(format!(
                "field {f} has {} values for {} particles",
                field.len(),
                particles.len()
            )));
        }
        if let Some(a) = field.iter().position(|v| !v.is_finite()) {
            return Err(AnalysisError::Particle {
                index: a,
                message: format!("field {f} = {}", field[a]),
            });
        }
    }
    let n = grid.cells;
    let dx = grid.spacing();
    let volume = grid.cell_volume();
    let shepard = normalisation == Normalisation::Shepard && !fields.is_empty();
    // Components per cell: density, the fields, and the Shepard weight.
    let components = 1 + fields.len() + usize::from(shepard);
    let ranges: Vec<[(i64, i64); 3]> = (0..particles.len())
        .map(|a| {
            let x = particles.position[a];
            let h = particles.smoothing_length[a];
            let radius = kernel.support(h);
            let samples = sub_samples(h, dx);
            [
                cell_range(x.x, radius, grid.min.x, dx, samples),
                cell_range(x.y, radius, grid.min.y, dx, samples),
                cell_range(x.z, radius, grid.min.z, dx, samples),
            ]
        })
        .collect();
    let x_ranges: Vec<(i64, i64)> = ranges.iter().map(|r| r[0]).collect();
    let width = slab_width(n);
    let lists = slab_lists(&x_ranges, n, width, grid.periodic);
    let mut accumulated = Array4::<f64>::zeros((n, n, n, components));
    accumulated
        .axis_chunks_iter_mut(Axis(0), width)
        .into_par_iter()
        .zip(lists.par_iter())
        .enumerate()
        .for_each(|(slab, (mut block, list))| {
            let first_plane = slab * width;
            let planes = block.shape()[0];
            let mut weights: Vec<f64> = Vec::new();
            for &a in list {
                let a = a as usize;
                let x = particles.position[a];
                let h = particles.smoothing_length[a];
                let [(ilo, ihi), (jlo, jhi), (klo, khi)] = ranges[a];
                let samples = sub_samples(h, dx);
                let step = 1.0 / samples as f64;
                let support2 = kernel.support(h).powi(2);
                // Kernel weights over the whole support (for the normalisation).
                weights.clear();
                let mut sum = 0.0;
                for i in ilo..=ihi {
                    for j in jlo..=jhi {
                        for k in klo..=khi {
                            let corner = grid.min + Vec3::new(i as f64, j as f64, k as f64) * dx;
                            let mut w = 0.0;
                            for si in 0..samples {
                                for sj in 0..samples {
                                    for sk in 0..samples {
                                        let offset = Vec3::new(
                                            (si as f64 + 0.5) * step,
                                            (sj as f64 + 0.5) * step,
                                            (sk as f64 + 0.5) * step,
                                        );
                                        let r2 = (corner + offset * dx).distance_squared(x);
                                        if r2 < support2 {
                                            w += kernel.w(r2.sqrt(), h);
                                        }
                                    }
                                }
                            }
                            weights.push(w);
                            sum += w;
                        }
                    }
                }
                if sum <= 0.0 {
                    // No cell centre inside the support: the containing cell.
                    let nearest = |c: f64, lo: f64| ((c - lo) / dx).floor() as i64;
                    let cell = [
                        nearest(x.x, grid.min.x),
                        nearest(x.y, grid.min.y),
                        nearest(x.z, grid.min.z),
                    ];
                    weights.clear();
                    let span = |lo: i64, hi: i64| (hi - lo + 1) as usize;
                    weights.resize(span(ilo, ihi) * span(jlo, jhi) * span(klo, khi), 0.0);
                    let inside = |c: i64, lo: i64, hi: i64| (lo..=hi).contains(&c);
                    if inside(cell[0], ilo, ihi)
                        && inside(cell[1], jlo, jhi)
                        && inside(cell[2], klo, khi)
                    {
                        let offset = (((cell[0] - ilo) as usize * span(jlo, jhi)
                            + (cell[1] - jlo) as usize)
                            * span(klo, khi))
                            + (cell[2] - klo) as usize;
                        weights[offset] = 1.0;
                        sum = 1.0;
                    } else {
                        continue;
                    }
                }
                let mass = particles.mass[a];
                let volume_weight = mass / particles.density[a];
                let mut w_index = 0;
                for i in ilo..=ihi {
                    let plane = wrap(i, n, grid.periodic);
                    let local = plane
                        .and_then(|p| p.checked_sub(first_plane))
                        .filter(|&p| p < planes);
                    let Some(local) = local else {
                        w_index += ((jhi - jlo + 1) * (khi - klo + 1)) as usize;
                        continue;
                    };
                    for j in jlo..=jhi {
                        let jw = wrap(j, n, grid.periodic);
                        for k in klo..=khi {
                            let w = weights[w_index] / (sum * volume);
                            w_index += 1;
                            let (Some(jw), Some(kw)) = (jw, wrap(k, n, grid.periodic)) else {
                                continue;
                            };
                            if w == 0.0 {
                                continue;
                            }
                            block[[local, jw, kw, 0]] += mass * w;
                            for (f, field) in fields.iter().enumerate() {
                                block[[local, jw, kw, 1 + f]] += volume_weight * field[a] * w;
                            }
                            if shepard {
                                block[[local, jw, kw, components - 1]] += volume_weight * w;
                            }
                        }
                    }
                }
            }
        });
    let density = accumulated.index_axis(Axis(3), 0).to_owned();
    let mut out_fields: Vec<Array3<f64>> = (0..fields.len())
        .map(|f| accumulated.index_axis(Axis(3), 1 + f).to_owned())
        .collect();
    if shepard {
        let weight = accumulated.index_axis(Axis(3), components - 1);
        for field in &mut out_fields {
            ndarray::Zip::from(field)
                .and(&weight)
                .for_each(|value, &w| {
                    *value = if w > 0.0 { *value / w } else { 0.0 };
                });
        }
    }
    Ok(Deposited {
        density,
        fields: out_fields,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_kernels::{CubicM4, QuinticM6};

    #[test]
    fn slab_lists_cover_each_touched_slab_once_in_order() {
        let ranges = [(-1, 1), (3, 3), (0, 9), (7, 8)];
        let lists = slab_lists(&ranges, 8, 2, true);
        assert_eq!(lists.len(), 4);
        assert_eq!(lists[0], vec![0, 2, 3]); // plane 0 (7,8 -> 7,0)
        assert_eq!(lists[1], vec![1, 2]);
        assert_eq!(lists[2], vec![2]);
        assert_eq!(lists[3], vec![0, 2, 3]);
        let open = slab_lists(&ranges, 8, 2, false);
        assert_eq!(open[0], vec![0, 2]);
        assert_eq!(open[3], vec![2, 3]);
    }

    #[test]
    fn a_small_particle_goes_to_its_cell() {
        let position = vec![Vec3::new(0.26, 0.74, 0.51)];
        let (mass, h, rho) = (vec![1.5], vec![1e-4], vec![1.0]);
        let particles = ParticleView {
            position: &position,
            mass: &mass,
            smoothing_length: &h,
            density: &rho,
        };
        let grid = GridSpec::periodic_cube(Vec3::ZERO, 1.0, 4).unwrap();
        let out = deposit(
            QuinticM6,
            &particles,
            &grid,
            &[&[3.0]],
            Normalisation::Shepard,
        )
        .unwrap();
        assert_eq!(out.density[[1, 2, 2]] * grid.cell_volume(), 1.5);
        assert_eq!(out.fields[0][[1, 2, 2]], 3.0);
        assert_eq!(out.density.sum() * grid.cell_volume(), 1.5);
    }

    #[test]
    fn bad_particles_are_named() {
        let position = vec![Vec3::ZERO, Vec3::splat(0.5)];
        let (mass, h, rho) = (vec![1.0, 1.0], vec![0.1, f64::NAN], vec![1.0, 1.0]);
        let particles = ParticleView {
            position: &position,
            mass: &mass,
            smoothing_length: &h,
            density: &rho,
        };
        let grid = GridSpec::periodic_cube(Vec3::ZERO, 1.0, 4).unwrap();
        let err = deposit(CubicM4, &particles, &grid, &[], Normalisation::Plain).unwrap_err();
        assert!(err.to_string().contains("particle 1"), "{err}");
        assert!(GridSpec::periodic_cube(Vec3::ZERO, 1.0, 0).is_err());
    }
}
