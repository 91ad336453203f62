//! Maps: column densities (the kernel integrated along the line of sight)
//! and slices (the SPH interpolant on a plane), as splash renders them.
//!
//! The column density of a particle is `m F(R/h) / h^2` with the column
//! kernel `F(q) = C int f(sqrt(q^2 + z^2)) dz`, tabulated once per kernel;
//! like [`crate::grid::deposit`], each particle's weights over the pixels
//! are normalised to carry exactly its mass, so the map integrates to the
//! total mass to round-off (the seed's Fig. 1 is such a map).

use crate::AnalysisError;
use crate::grid::{ParticleView, cell_range, slab_lists, slab_width, wrap};
use ndarray::{Array2, Axis};
use rayon::prelude::*;
use sph_kernels::Kernel;

/// A rectangular map of pixels over a region of the plane that excludes the
/// projection axis. Map axes: projecting along z the map is (x, y), along y
/// (x, z), along x (y, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapSpec {
    /// The axis along which the map looks (0, 1, 2 = x, y, z).
    pub axis: usize,
    /// Lower corner of the map in its two axes.
    pub min: [f64; 2],
    /// Size of the map in its two axes.
    pub length: [f64; 2],
    /// Pixels along the map's two axes.
    pub pixels: [usize; 2],
    /// Whether each map axis is periodic (contributions wrap around).
    pub periodic: [bool; 2],
}

impl MapSpec {
    /// The two coordinates of the map, in order.
    pub fn map_axes(&self) -> [usize; 2] {
        match self.axis {
            0 => [1, 2],
            1 => [0, 2],
            _ => [0, 1],
        }
    }

    fn validate(&self) -> Result<(), AnalysisError> {
        if self.axis > 2 {
            return Err(AnalysisError::Parameter(format!(
                "axis {} is not 0, 1 or 2",
                self.axis
            )));
        }
        for d in 0..2 {
            if self.pixels[d] == 0 || self.pixels[d] > 16384 {
                return Err(AnalysisError::Parameter(format!(
                    "{} pixels must be in 1..=16384",
                    self.pixels[d]
                )));
            }
            if !(self.length[d].is_finite() && self.length[d] > 0.0 && self.min[d].is_finite()) {
                return Err(AnalysisError::Parameter(format!(
                    "map extent {} + {} is not finite and positive",
                    self.min[d], self.length[d]
                )));
            }
        }
        Ok(())
    }

    /// The pixel sizes along the two map axes.
    pub fn pixel_size(&self) -> [f64; 2] {
        [
            self.length[0] / self.pixels[0] as f64,
            self.length[1] / self.pixels[1] as f64,
        ]
    }
}

/// The column kernel F(q) of a 3D kernel, tabulated on [0, R].
#[derive(Debug, Clone)]
pub struct ColumnKernel {
    radius: f64,
    table: Vec<f64>,
}

impl ColumnKernel {
    const POINTS: usize = 1024;

    /// Tabulates F(q) = C int f(sqrt(q^2 + z^2)) dz by Simpson's rule.
    pub fn new<K: Kernel>(kernel: K) -> Self {
        let radius = kernel.radius();
        let table = (0..=Self::POINTS)
            .map(|i| {
                let q = radius * i as f64 / Self::POINTS as f64;
                let z_max = (radius * radius - q * q).max(0.0).sqrt();
                let steps = 256;
                let dz = z_max / steps as f64;
                let integral: f64 = (0..=steps)
                    .map(|j| {
                        let z = j as f64 * dz;
                        let weight = if j == 0 || j == steps {
                            1.0
                        } else if j % 2 == 1 {
                            4.0
                        } else {
                            2.0
                        };
                        weight * kernel.shape((q * q + z * z).sqrt())
                    })
                    .sum::<f64>()
                    * dz
                    / 3.0;
                2.0 * K::NORMALISATION * integral
            })
            .collect();
        Self { radius, table }
    }

    /// F(q), linearly interpolated; 0 beyond the support.
    pub fn value(&self, q: f64) -> f64 {
        if q >= self.radius {
            return 0.0;
        }
        let x = q / self.radius * Self::POINTS as f64;
        let i = (x.floor() as usize).min(Self::POINTS - 1);
        let t = x - i as f64;
        self.table[i] * (1.0 - t) + self.table[i + 1] * t
    }
}

/// What a particle puts on the map at in-plane offset (dx, dy).
enum Footprint<'k> {
    /// Column density: m F(r/h)/h^2, normalised to carry m exactly.
    Column(&'k ColumnKernel),
    /// Slice: coefficient x W(sqrt(r^2 + dz^2), h), not normalised.
    Slice,
}

/// A column footprint wider than this many pixels along either axis, on a
/// map open on both axes, is normalised by the kernel's integral (F carries
/// unit weight: m F(r/h)/h^2 integrates to m) instead of by its own pixel
/// sum, and visited only where it covers the map: the two normalisations
/// differ by the midpoint rule's O((pixel/h)^2), below 1e-4 at this width,
/// while the pixel sum of a particle 1e4 pixels across (the free surface
/// of an open cloud seen in a small window) costs 1e8 kernel evaluations.
const EXACT_FOOTPRINT_PIXELS: i64 = 256;

/// Splats the selected particles onto the map. `coefficient` is m for a
/// column or a density slice, (m/rho) A for a slice of A; `offset` is the
/// distance of the particle from the slice plane (unused for columns).
fn splat<K: Kernel>(
    kernel: K,
    particles: &ParticleView<'_>,
    spec: &MapSpec,
    selected: &[(u32, f64, f64)],
    footprint: Footprint<'_>,
) -> Array2<f64> {
    let [ax, ay] = spec.map_axes();
    let size = spec.pixel_size();
    let area = size[0] * size[1];
    let ranges: Vec<[(i64, i64); 2]> = selected
        .iter()
        .map(|&(a, _, _)| {
            let x = particles.position[a as usize];
            let radius = kernel.support(particles.smoothing_length[a as usize]);
            [
                // Pixel centres inside the support (one sample per pixel).
                cell_range(x[ax], radius, spec.min[0], size[0], 1),
                cell_range(x[ay], radius, spec.min[1], size[1], 1),
            ]
        })
        .collect();
    let x_ranges: Vec<(i64, i64)> = ranges.iter().map(|r| r[0]).collect();
    let width = slab_width(spec.pixels[0]);
    let lists = slab_lists(&x_ranges, spec.pixels[0], width, spec.periodic[0]);
    let mut map = Array2::<f64>::zeros((spec.pixels[0], spec.pixels[1]));
    map.axis_chunks_iter_mut(Axis(0), width)
        .into_par_iter()
        .zip(lists.par_iter())
        .enumerate()
        .for_each(|(slab, (mut block, list))| {
            let first = slab * width;
            let columns = block.shape()[0];
            let mut weights = Vec::new();
            for &s in list {
                let (a, coefficient, offset) = selected[s as usize];
                let a = a as usize;
                let x = particles.position[a];
                let h = particles.smoothing_length[a];
                let [(ilo, ihi), (jlo, jhi)] = ranges[s as usize];
                let wide = (ihi - ilo).max(jhi - jlo) >= EXACT_FOOTPRINT_PIXELS;
                if let (Footprint::Column(column), true, false, false) =
                    (&footprint, wide, spec.periodic[0], spec.periodic[1])
                {
                    let last_column = (first + columns) as i64 - 1;
                    let last_row = spec.pixels[1] as i64 - 1;
                    // m F(r/h)/h^2: the column density (mass per area) directly.
                    let scale = coefficient / (h * h);
                    for i in ilo.max(first as i64)..=ihi.min(last_column) {
                        let px = spec.min[0] + (i as f64 + 0.5) * size[0] - x[ax];
                        for j in jlo.max(0)..=jhi.min(last_row) {
                            let py = spec.min[1] + (j as f64 + 0.5) * size[1] - x[ay];
                            let w = column.value((px * px + py * py).sqrt() / h);
                            block[[i as usize - first, j as usize]] += scale * w;
                        }
                    }
                    continue;
                }
                weights.clear();
                let mut sum = 0.0;
                for i in ilo..=ihi {
                    let px = spec.min[0] + (i as f64 + 0.5) * size[0] - x[ax];
                    for j in jlo..=jhi {
                        let py = spec.min[1] + (j as f64 + 0.5) * size[1] - x[ay];
                        let r2 = px * px + py * py;
                        let w = match footprint {
                            Footprint::Column(column) => column.value(r2.sqrt() / h),
                            Footprint::Slice => kernel.w((r2 + offset * offset).sqrt(), h),
                        };
                        weights.push(w);
                        sum += w;
                    }
                }
                let scale = match footprint {
                    Footprint::Column(_) => {
                        if sum <= 0.0 {
                            // No pixel centre under the particle: its own pixel.
                            let i = ((x[ax] - spec.min[0]) / size[0]).floor() as i64;
                            let j = ((x[ay] - spec.min[1]) / size[1]).floor() as i64;
                            if let (Some(i), Some(j)) = (
                                wrap(i, spec.pixels[0], spec.periodic[0]),
                                wrap(j, spec.pixels[1], spec.periodic[1]),
                            ) && (first..first + columns).contains(&i)
                            {
                                block[[i - first, j]] += coefficient / area;
                            }
                            continue;
                        }
                        coefficient / (sum * area)
                    }
                    Footprint::Slice => coefficient,
                };
                let mut w_index = 0;
                for i in ilo..=ihi {
                    let local = wrap(i, spec.pixels[0], spec.periodic[0])
                        .and_then(|p| p.checked_sub(first))
                        .filter(|&p| p < columns);
                    let Some(local) = local else {
                        w_index += (jhi - jlo + 1) as usize;
                        continue;
                    };
                    for j in jlo..=jhi {
                        let w = weights[w_index];
                        w_index += 1;
                        if let Some(j) = wrap(j, spec.pixels[1], spec.periodic[1])
                            && w != 0.0
                        {
                            block[[local, j]] += scale * w;
                        }
                    }
                }
            }
        });
    map
}

/// The column density (mass per unit area) seen along `spec.axis`, indexed
/// [horizontal pixel, vertical pixel].
pub fn column_density<K: Kernel>(
    kernel: K,
    particles: &ParticleView<'_>,
    spec: &MapSpec,
) -> Result<Array2<f64>, AnalysisError> {
    spec.validate()?;
    particles.validate()?;
    let column = ColumnKernel::new(kernel);
    let selected: Vec<(u32, f64, f64)> = (0..particles.len())
        .map(|a| (a as u32, particles.mass[a], 0.0))
        .collect();
    Ok(splat(
        kernel,
        particles,
        spec,
        &selected,
        Footprint::Column(&column),
    ))
}

/// A slice through the plane `coordinate` along `spec.axis`: the density
/// (`field = None`) or the SPH interpolant of a field,
/// sum (m/rho) A W(|x - x_b|, h_b). `period` is the box length along the
/// axis when it is periodic, so particles on the far side count.
pub fn slice<K: Kernel>(
    kernel: K,
    particles: &ParticleView<'_>,
    field: Option<&[f64]>,
    spec: &MapSpec,
    coordinate: f64,
    period: Option<f64>,
) -> Result<Array2<f64>, AnalysisError> {
    spec.validate()?;
    particles.validate()?;
    if let Some(field) = field
        && field.len() != particles.len()
    {
        return Err(AnalysisError::Parameter(format!(
            "field has {} values for {} particles",
            field.len(),
            particles.len()
        )));
    }
    let selected: Vec<(u32, f64, f64)> = (0..particles.len())
        .filter_map(|a| {
            let mut dz = coordinate - particles.position[a][spec.axis];
            if let Some(period) = period {
                dz -= period * (dz / period).round();
            }
            (dz.abs() < kernel.support(particles.smoothing_length[a])).then(|| {
                let coefficient = match field {
                    None => particles.mass[a],
                    Some(field) => particles.mass[a] / particles.density[a] * field[a],
                };
                (a as u32, coefficient, dz)
            })
        })
        .collect();
    Ok(splat(kernel, particles, spec, &selected, Footprint::Slice))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_kernels::{CubicM4, QuinticM6, WendlandC4};

    #[test]
    fn the_column_kernel_integrates_to_one_in_2d() {
        fn check<K: Kernel>(kernel: K) {
            let column = ColumnKernel::new(kernel);
            let steps = 20000;
            let dq = kernel.radius() / steps as f64;
            let integral: f64 = (0..steps)
                .map(|i| {
                    let q = (i as f64 + 0.5) * dq;
                    2.0 * std::f64::consts::PI * q * column.value(q) * dq
                })
                .sum();
            assert!((integral - 1.0).abs() < 1e-5, "{}: {integral}", K::NAME);
        }
        check(CubicM4);
        check(QuinticM6);
        check(WendlandC4);
    }

    /// A footprint wider than `EXACT_FOOTPRINT_PIXELS` takes the kernel's
    /// own normalisation: wholly on the map it still carries its mass (to
    /// the midpoint rule's O((pixel/h)^2): 1e-4 bound), a window over a
    /// corner of it holds the whole map's values there, and a narrow
    /// footprint (the pixel-sum path) carries its mass to round-off.
    #[test]
    fn a_wide_footprint_carries_its_mass_and_is_cut_by_a_window() {
        let map_of = |h: f64, min: [f64; 2], length: f64, pixels: usize| {
            let position = [sph_core::Vec3::new(0.1, -0.2, 0.0)];
            let view = ParticleView {
                position: &position,
                mass: &[2.0],
                smoothing_length: &[h],
                density: &[1.0],
            };
            let spec = MapSpec {
                axis: 2,
                min,
                length: [length, length],
                pixels: [pixels, pixels],
                periodic: [false, false],
            };
            let area = spec.pixel_size()[0] * spec.pixel_size()[1];
            (column_density(CubicM4, &view, &spec).unwrap(), area)
        };
        // Support 2h = 0.4: 800 pixels across.
        let (whole, area) = map_of(0.2, [-0.5, -0.6], 1.0, 1000);
        let carried = whole.sum() * area / 2.0;
        assert!((carried - 1.0).abs() < 1e-4, "carried {carried}");
        let (window, _) = map_of(0.2, [0.0, -0.3], 0.1, 100);
        for (i, j) in [(0, 0), (50, 70), (99, 99)] {
            let expected = whole[[500 + i, 300 + j]];
            assert!(expected > 0.0);
            assert!(
                (window[[i, j]] / expected - 1.0).abs() < 1e-12,
                "pixel {i}, {j}"
            );
        }
        let (narrow, area) = map_of(0.02, [-0.5, -0.6], 1.0, 1000);
        assert!((narrow.sum() * area / 2.0 - 1.0).abs() < 1e-12);
    }
}
