//! The analysis crate against exact answers: mass conservation, a naive
//! deposition oracle, Parseval, single modes, a synthetic power law, the
//! Helmholtz split, a synthetic lognormal, and the rendered PNG against the
//! map it shows (issue "analysis and pictures", must-show list).

use ndarray::Array3;
use proptest::prelude::*;
use rustfft::num_complex::Complex64;
use sph_analysis::grid::{GridSpec, Normalisation, ParticleView, deposit};
use sph_analysis::map::{MapSpec, column_density};
use sph_analysis::pdf::{Bins, Weighting, fitted_b, particle_pdf, predicted_sigma};
use sph_analysis::plot::{MapPlot, colour, data_pixel, plotted_value, render_map};
use sph_analysis::spectrum::{
    fourier_coefficients, mean_square, power_spectrum, real_field, velocity_spectra, wave_number,
};
use sph_core::Vec3;
use sph_core::rng::Xoshiro256StarStar;
use sph_kernels::{CubicM4, Kernel, QuinticM6};
use std::f64::consts::PI;

struct Owned {
    position: Vec<Vec3>,
    mass: Vec<f64>,
    h: Vec<f64>,
    rho: Vec<f64>,
}

impl Owned {
    fn view(&self) -> ParticleView<'_> {
        ParticleView {
            position: &self.position,
            mass: &self.mass,
            smoothing_length: &self.h,
            density: &self.rho,
        }
    }
}

fn lattice(n: usize, hfact: f64) -> Owned {
    let dx = 1.0 / n as f64;
    let position: Vec<Vec3> = (0..n * n * n)
        .map(|i| {
            Vec3::new(
                (i / (n * n)) as f64 + 0.5,
                ((i / n) % n) as f64 + 0.5,
                (i % n) as f64 + 0.5,
            ) * dx
        })
        .collect();
    let count = position.len();
    Owned {
        position,
        mass: vec![dx.powi(3); count],
        h: vec![hfact * dx; count],
        rho: vec![1.0; count],
    }
}

fn random_particles(count: usize, seed: u64, h_range: (f64, f64)) -> Owned {
    let mut rng = Xoshiro256StarStar::seed_from_u64(seed);
    let position = (0..count)
        .map(|_| Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()))
        .collect();
    Owned {
        position,
        mass: (0..count).map(|_| rng.uniform(0.5, 2.0)).collect(),
        h: (0..count)
            .map(|_| rng.uniform(h_range.0, h_range.1))
            .collect(),
        rho: (0..count).map(|_| rng.uniform(0.1, 10.0)).collect(),
    }
}

/// The naive oracle: every particle against every cell, minimum-image
/// distances, each cell's weight the mean of the kernel over s^3 points
/// spread over the cell with s = ceil(1.2 dx/h) up to 4 (one point, the
/// centre, for h >= 1.2 dx), normalised to the particle's mass.
fn naive_density<K: Kernel>(kernel: K, p: &Owned, grid: &GridSpec) -> Array3<f64> {
    let n = grid.cells;
    let mut out = Array3::zeros((n, n, n));
    for a in 0..p.position.len() {
        let mut weights = Vec::new();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let dx = grid.spacing();
                    let s = ((1.2 * dx / p.h[a]).ceil() as usize).clamp(1, 4);
                    let mut w = 0.0;
                    for sub in 0..s * s * s {
                        let offset = Vec3::new(
                            ((sub / (s * s)) as f64 + 0.5) / s as f64 - 0.5,
                            (((sub / s) % s) as f64 + 0.5) / s as f64 - 0.5,
                            ((sub % s) as f64 + 0.5) / s as f64 - 0.5,
                        ) * dx;
                        let mut d = grid.cell_centre([i, j, k]) + offset - p.position[a];
                        d -= (d / grid.length).round() * grid.length;
                        w += kernel.w(d.length(), p.h[a]);
                    }
                    weights.push(((i, j, k), w));
                }
            }
        }
        let sum: f64 = weights.iter().map(|w| w.1).sum();
        assert!(
            sum > 0.0,
            "the oracle needs h large enough to cover a cell centre"
        );
        for ((i, j, k), w) in weights {
            out[[i, j, k]] += p.mass[a] * w / (sum * grid.cell_volume());
        }
    }
    out
}

#[test]
fn deposition_matches_the_naive_oracle() {
    // h from 0.6 to 2.5 cells: supports of 2-10 cells, all kept below half
    // the box so the oracle's minimum image is the only image.
    let p = random_particles(300, 7, (0.08, 0.2));
    let grid = GridSpec::periodic_cube(Vec3::ZERO, 1.0, 12).unwrap();
    let fast = deposit(CubicM4, &p.view(), &grid, &[], Normalisation::Plain).unwrap();
    let slow = naive_density(CubicM4, &p, &grid);
    let scale = slow.iter().cloned().fold(0.0, f64::max);
    let worst = fast
        .density
        .iter()
        .zip(slow.iter())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "deposition vs naive oracle: max difference {:.2e} of max {scale:.3}",
        worst
    );
    assert!(worst < 1e-12 * scale);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    /// Mass is conserved to round-off for any h, from far below a cell to
    /// many cells, and any grid.
    #[test]
    fn deposition_conserves_mass(seed in 0u64..1000, cells in 3usize..24, h_max in 0.001f64..0.4) {
        let p = random_particles(200, seed, (h_max / 10.0, h_max));
        let grid = GridSpec::periodic_cube(Vec3::ZERO, 1.0, cells).unwrap();
        let out = deposit(QuinticM6, &p.view(), &grid, &[], Normalisation::Plain).unwrap();
        let total: f64 = p.mass.iter().sum();
        let deposited = out.density.sum() * grid.cell_volume();
        prop_assert!(((deposited - total) / total).abs() < 1e-12, "{deposited} vs {total}");
    }
}

#[test]
fn a_uniform_lattice_deposits_to_a_uniform_grid() {
    let p = lattice(32, 1.2);
    for cells in [16, 24, 32] {
        let grid = GridSpec::periodic_cube(Vec3::ZERO, 1.0, cells).unwrap();
        let ones = vec![1.0; p.position.len()];
        let out = deposit(CubicM4, &p.view(), &grid, &[&ones], Normalisation::Plain).unwrap();
        let deviation = out
            .density
            .iter()
            .map(|r| (r - 1.0).abs())
            .fold(0.0, f64::max);
        let interpolant = out.fields[0]
            .iter()
            .map(|r| (r - 1.0).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "32^3 lattice on {cells}^3: max |rho - 1| = {deviation:.2e}, max |sum (m/rho) W - 1| = {interpolant:.2e}"
        );
        assert!(deviation < 1e-3 && interpolant < 1e-3);
    }
}

#[test]
fn deposition_is_bit_identical_on_one_and_two_threads() {
    let p = random_particles(2000, 3, (0.02, 0.1));
    let grid = GridSpec::periodic_cube(Vec3::ZERO, 1.0, 20).unwrap();
    let field: Vec<f64> = p.position.iter().map(|x| x.x - x.y).collect();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                deposit(CubicM4, &p.view(), &grid, &[&field], Normalisation::Shepard).unwrap()
            })
    };
    assert_eq!(run(1), run(2));
}

/// A random real field on n^3 points.
fn noise(n: usize, seed: u64) -> Array3<f64> {
    let mut rng = Xoshiro256StarStar::seed_from_u64(seed);
    Array3::from_shape_simple_fn((n, n, n), || rng.normal())
}

#[test]
fn parseval_holds() {
    let fields = [noise(24, 1), noise(24, 2), noise(24, 3)];
    let refs: Vec<&Array3<f64>> = fields.iter().collect();
    let spectrum = power_spectrum(&refs).unwrap();
    let relative = (spectrum.total() - mean_square(&refs)) / mean_square(&refs);
    let velocity = velocity_spectra([&fields[0], &fields[1], &fields[2]]).unwrap();
    let kinetic = 0.5 * mean_square(&refs);
    let velocity_relative = (velocity.total.total() - kinetic) / kinetic;
    let split =
        (velocity.solenoidal.total() + velocity.compressive.total() + velocity.total.power[0]
            - velocity.total.total())
            / kinetic;
    eprintln!("Parseval: {relative:.1e}; kinetic {velocity_relative:.1e}; split sum {split:.1e}");
    assert!(relative.abs() < 1e-10 && velocity_relative.abs() < 1e-10 && split.abs() < 1e-10);
}

#[test]
fn a_single_mode_lands_in_its_shell() {
    let n = 32;
    for k0 in [1usize, 3, 7] {
        let field = Array3::from_shape_fn((n, n, n), |(i, j, _)| {
            let (x, y) = (i as f64 / n as f64, j as f64 / n as f64);
            (2.0 * PI * k0 as f64 * x).cos() + (2.0 * PI * k0 as f64 * y).sin()
        });
        let spectrum = power_spectrum(&[&field]).unwrap();
        let fraction = spectrum.power[k0] / spectrum.total();
        eprintln!("single mode k0 = {k0}: {fraction:.12} of the power in shell {k0}");
        assert!(fraction > 0.99);
    }
}

#[test]
fn a_synthetic_power_law_recovers_its_slope() {
    let n = 64;
    for slope in [-5.0 / 3.0, -2.0] {
        // White noise filtered to |f_k|^2 ~ |k|^(slope - 2): a shell holds
        // ~4 pi k^2 modes, so P(k) ~ k^slope.
        let mut coefficients = fourier_coefficients(&noise(n, 11)).unwrap();
        coefficients.indexed_iter_mut().for_each(|((i, j, l), c)| {
            let k2 = [i, j, l]
                .iter()
                .map(|&m| (wave_number(m, n) as f64).powi(2))
                .sum::<f64>();
            *c *= if k2 > 0.0 {
                k2.powf(0.25 * (slope - 2.0))
            } else {
                0.0
            };
        });
        let field = real_field(coefficients);
        let measured = power_spectrum(&[&field]).unwrap().slope(4, 24).unwrap();
        eprintln!("power law {slope:.4}: measured {measured:.4}");
        assert!((measured - slope).abs() < 0.05);
    }
}

#[test]
fn gradients_are_compressive_and_curls_solenoidal() {
    let n = 32;
    let phi =
        |x: f64, y: f64, z: f64| (2.0 * PI * x).sin() * (4.0 * PI * y).cos() + (6.0 * PI * z).sin();
    let grad = |i: usize, j: usize, l: usize| {
        let (x, y, z) = (
            i as f64 / n as f64,
            j as f64 / n as f64,
            l as f64 / n as f64,
        );
        [
            2.0 * PI * (2.0 * PI * x).cos() * (4.0 * PI * y).cos(),
            -4.0 * PI * (2.0 * PI * x).sin() * (4.0 * PI * y).sin(),
            6.0 * PI * (6.0 * PI * z).cos(),
        ]
    };
    let _ = phi;
    let g: Vec<Array3<f64>> = (0..3)
        .map(|c| Array3::from_shape_fn((n, n, n), |(i, j, l)| grad(i, j, l)[c]))
        .collect();
    let spectra = velocity_spectra([&g[0], &g[1], &g[2]]).unwrap();
    eprintln!(
        "gradient field: compressive fraction {:.15}",
        spectra.compressive_fraction()
    );
    assert!((spectra.compressive_fraction() - 1.0).abs() < 1e-12);
    // A curl: v = curl (A_x, A_y, A_z) of a sinusoidal potential.
    let curl = |i: usize, j: usize, l: usize| {
        let (x, y, z) = (
            i as f64 / n as f64,
            j as f64 / n as f64,
            l as f64 / n as f64,
        );
        // A = (sin 2pi y, sin 4pi z, cos 2pi x)
        [
            -4.0 * PI * (4.0 * PI * z).cos(),
            2.0 * PI * (2.0 * PI * x).sin(),
            -2.0 * PI * (2.0 * PI * y).cos(),
        ]
    };
    let c: Vec<Array3<f64>> = (0..3)
        .map(|k| Array3::from_shape_fn((n, n, n), |(i, j, l)| curl(i, j, l)[k]))
        .collect();
    let spectra = velocity_spectra([&c[0], &c[1], &c[2]]).unwrap();
    eprintln!(
        "curl field: compressive fraction {:.3e}",
        spectra.compressive_fraction()
    );
    assert!(spectra.compressive_fraction() < 1e-12);
}

#[test]
fn a_synthetic_lognormal_recovers_sigma_and_the_weighting_shift() {
    // Equal-mass particles sample the mass-weighted PDF, a normal in s with
    // mean +sigma^2/2; weighting them by m/rho gives the volume-weighted one
    // with mean -sigma^2/2 (PHYSICS_REFERENCE §9).
    let sigma = predicted_sigma(1.0 / 3.0, 10.0);
    let mut rng = Xoshiro256StarStar::seed_from_u64(5);
    let count = 400_000;
    let density: Vec<f64> = (0..count)
        .map(|_| (0.5 * sigma * sigma + sigma * rng.normal()).exp())
        .collect();
    let mass = vec![1.0; count];
    let by_mass = particle_pdf(&density, &mass, 1.0, Weighting::Mass, Bins::default()).unwrap();
    let by_volume = particle_pdf(&density, &mass, 1.0, Weighting::Volume, Bins::default()).unwrap();
    let shift = by_mass.mean - by_volume.mean;
    eprintln!(
        "lognormal sigma_s = {sigma:.4}: mass-weighted sigma {:.4}, volume-weighted sigma {:.4}, <s>_M - <s>_V = {shift:.4} (sigma^2 = {:.4}); b = {:.4}",
        by_mass.sigma,
        by_volume.sigma,
        sigma * sigma,
        fitted_b(by_volume.sigma, 10.0)
    );
    assert!((by_mass.sigma / sigma - 1.0).abs() < 0.01);
    assert!((by_volume.sigma / sigma - 1.0).abs() < 0.01);
    assert!((shift / (sigma * sigma) - 1.0).abs() < 0.02);
    // The histogram integrates to the weight inside the bins.
    let integral: f64 = by_volume.pdf.iter().sum::<f64>() * by_volume.bins.width();
    assert!((integral + by_volume.outside - 1.0).abs() < 1e-12);
}

#[test]
fn column_density_conserves_mass_and_a_lattice_gives_rho_l() {
    let spec = MapSpec {
        axis: 2,
        min: [0.0, 0.0],
        length: [1.0, 1.0],
        pixels: [64, 48],
        periodic: [true, true],
    };
    let pixel = spec.pixel_size();
    // The SPH interpolant of a constant on a cubic lattice is itself off by
    // the kernel's lattice error (1e-3 for M4 at hfact 1.2, far less for
    // M6): the map must add nothing to it, and M6 shows the map is flat.
    for (name, map, bound) in [
        (
            "M4, hfact 1.2",
            column_density(CubicM4, &lattice(24, 1.2).view(), &spec).unwrap(),
            1.5e-3,
        ),
        (
            "M6, hfact 1.0",
            column_density(QuinticM6, &lattice(24, 1.0).view(), &spec).unwrap(),
            1e-4,
        ),
    ] {
        let mass = map.sum() * pixel[0] * pixel[1];
        let deviation = map.iter().map(|s| (s - 1.0).abs()).fold(0.0, f64::max);
        eprintln!(
            "column density of a 24^3 lattice, {name}: mass {mass:.15}, max |Sigma - rho L| = {deviation:.2e}"
        );
        assert!((mass - 1.0).abs() < 1e-12);
        assert!(deviation < bound);
    }
}

#[test]
fn the_rendered_map_shows_the_column_density() {
    // A clumpy set of particles, so the map has structure.
    let p = random_particles(3000, 9, (0.03, 0.08));
    let spec = MapSpec {
        axis: 2,
        min: [0.0, 0.0],
        length: [1.0, 1.0],
        pixels: [128, 128],
        periodic: [true, true],
    };
    let map = column_density(CubicM4, &p.view(), &spec).unwrap();
    let plot = MapPlot {
        title: "column density, t = 0".into(),
        colour_label: "log10 column density".into(),
        axis_labels: ["x".into(), "y".into()],
        extent: [0.0, 1.0, 0.0, 1.0],
        log: true,
        range: None,
        size: (640, 520),
    };
    let image = render_map(&map, &plot).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(&image.png));
    let mut reader = decoder.read_info().unwrap();
    let mut pixels = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut pixels).unwrap();
    assert_eq!((info.width, info.height), (640, 520));
    // Every picture pixel of the map area is the colour of its data pixel.
    let mut checked = 0;
    let mut mean_plotted = 0.0;
    for row in image.rows.clone() {
        for column in image.columns.clone() {
            let [i, j] = data_pixel(column, row, &image.columns, &image.rows, spec.pixels);
            let expected = colour(plotted_value(map[[i, j]], true), image.range);
            let at = ((row as u32 * info.width + column as u32) * 3) as usize;
            assert_eq!(
                (pixels[at], pixels[at + 1], pixels[at + 2]),
                (expected.0, expected.1, expected.2),
                "picture pixel ({column}, {row})"
            );
            mean_plotted += plotted_value(map[[i, j]], true);
            checked += 1;
        }
    }
    let area = (image.columns.len() * image.rows.len()) as f64;
    eprintln!(
        "render: {checked} map pixels match their column densities; map area {:.0}% of the picture; mean log10 Sigma {:.3}",
        100.0 * area / (640.0 * 520.0),
        mean_plotted / checked as f64
    );
    assert!(area > 0.4 * 640.0 * 520.0);
    // The colour bar and the axes are drawn outside the map: not all white.
    let outside_non_white = (0..info.width as usize * info.height as usize)
        .filter(|&k| {
            let (x, y) = (
                (k % info.width as usize) as i32,
                (k / info.width as usize) as i32,
            );
            !(image.columns.contains(&x) && image.rows.contains(&y))
                && pixels[3 * k..3 * k + 3] != [255, 255, 255]
        })
        .count();
    assert!(outside_non_white > 5000, "{outside_non_white}");
}

#[test]
fn bad_inputs_are_refused_with_the_culprit() {
    let mut p = lattice(4, 1.2);
    p.rho[5] = 0.0;
    let grid = GridSpec::periodic_cube(Vec3::ZERO, 1.0, 4).unwrap();
    let err = deposit(CubicM4, &p.view(), &grid, &[], Normalisation::Plain).unwrap_err();
    assert!(
        err.to_string().contains("particle 5") && err.to_string().contains("density"),
        "{err}"
    );
    let p = lattice(4, 1.2);
    let err = deposit(CubicM4, &p.view(), &grid, &[&[1.0]], Normalisation::Plain).unwrap_err();
    assert!(err.to_string().contains("field 0"), "{err}");
    let err = power_spectrum(&[&Array3::zeros((4, 4, 5))]).unwrap_err();
    assert!(err.to_string().contains("cubic"), "{err}");
    let _ = Complex64::new(0.0, 0.0);
}
