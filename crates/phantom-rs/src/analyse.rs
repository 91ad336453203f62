//! `phantom-rs analyse` and `phantom-rs render`: snapshots (phantom-rs HDF5
//! or PHANTOM dumps) through `sph-analysis`, to CSV tables, PNG plots and
//! one-line summaries.

use anyhow::{Context, Result, anyhow, bail};
use sph_analysis::grid::{Deposited, GridSpec, Normalisation, ParticleView, deposit};
use sph_analysis::map::{MapSpec, column_density, slice};
use sph_analysis::outflow::{Frame, GasField, OutflowGas};
use sph_analysis::pdf::{self, Bins, Weighting};
use sph_analysis::plot::{LinePlot, MapPlot, Scale, Series, render_lines, render_map};
use sph_analysis::spectrum::{self, Spectrum};
use sph_core::{Boundary, Domain, Particles, Vec3};
use sph_hydro::eos::EquationOfState;
use sph_io::scene::Scene;
use sph_kernels::{KernelChoice, with_kernel};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A snapshot read for analysis.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// The file.
    pub path: PathBuf,
    /// Simulation time.
    pub time: f64,
    /// The domain.
    pub domain: Domain,
    /// The kernel of the run (cubic M4 for PHANTOM dumps).
    pub kernel: KernelChoice,
    /// The particles.
    pub particles: Particles,
    /// The isothermal sound speed, when the run was isothermal.
    pub sound_speed: Option<f64>,
    /// The code units (cgs of one code length, mass, time).
    pub units: sph_core::units::CodeUnits,
    /// The sink particles.
    pub sinks: Vec<sph_core::Sink>,
}

impl Snapshot {
    /// Reads a phantom-rs HDF5 snapshot or a PHANTOM dump.
    pub fn read(path: &Path) -> Result<Self> {
        match crate::detect_format(path)? {
            crate::Format::Hdf5 => {
                let (meta, particles) = sph_io::snapshot::read(path)?;
                let scene = Scene::parse(&meta.scene).ok();
                let kernel = scene
                    .as_ref()
                    .map_or(KernelChoice::CubicM4, |s| s.physics.kernel);
                let sound_speed = scene.and_then(|s| match s.physics.eos {
                    EquationOfState::Isothermal { sound_speed }
                    | EquationOfState::Barotropic { sound_speed, .. } => Some(sound_speed),
                    EquationOfState::Adiabatic { .. } => None,
                });
                Ok(Self {
                    path: path.to_path_buf(),
                    time: meta.time,
                    domain: meta.domain,
                    kernel,
                    particles,
                    sound_speed,
                    units: meta.units,
                    sinks: meta.sinks,
                })
            }
            crate::Format::Phantom => {
                let dump = sph_io::phantom::read(path)?;
                let (domain, particles) = dump
                    .gas_particles()
                    .map_err(|e| anyhow!("{}: {e}", path.display()))?;
                // PHANTOM's isothermal EOS (ieos 1) has c_s^2 = polyk.
                let sound_speed = match dump.header_real("ieos") {
                    Some(1.0) => dump.header_real("polyk").map(f64::sqrt),
                    _ => None,
                };
                let sinks = dump
                    .sinks()
                    .map_err(|e| anyhow!("{}: {e}", path.display()))?;
                Ok(Self {
                    path: path.to_path_buf(),
                    time: dump.header_real("time").unwrap_or(0.0),
                    domain,
                    kernel: KernelChoice::CubicM4,
                    particles,
                    sound_speed,
                    units: dump.units(),
                    sinks,
                })
            }
        }
    }

    fn view(&self) -> ParticleView<'_> {
        ParticleView {
            position: &self.particles.position,
            mass: &self.particles.mass,
            smoothing_length: &self.particles.smoothing_length,
            density: &self.particles.density,
        }
    }

    /// The periodic cube the spectra need, as (min, side).
    fn periodic_cube(&self) -> Result<(Vec3, f64)> {
        let lengths = self.domain.lengths();
        let periodic = (0..3).all(|d| self.domain.boundaries()[d] == Boundary::Periodic);
        if !periodic
            || (lengths.x - lengths.y).abs() > 1e-12 * lengths.x
            || (lengths.x - lengths.z).abs() > 1e-12 * lengths.x
        {
            bail!(
                "{}: spectra and grid PDFs need a periodic cube (domain {:?} to {:?})",
                self.path.display(),
                self.domain.min(),
                self.domain.max()
            );
        }
        Ok((self.domain.min(), lengths.x))
    }

    /// The mean density, total mass over the box volume.
    fn mean_density(&self) -> f64 {
        let l = self.domain.lengths();
        self.particles.mass.iter().sum::<f64>() / (l.x * l.y * l.z)
    }

    /// The most massive sink (the first core of a collapse), if any.
    pub fn heaviest_sink(&self) -> Option<&sph_core::Sink> {
        self.sinks.iter().max_by(|a, b| a.mass.total_cmp(&b.mass))
    }

    /// The sound speed for Mach numbers: the isothermal one, or 1.
    pub fn mach_sound_speed(&self) -> f64 {
        self.sound_speed.unwrap_or(1.0)
    }

    /// The mass-weighted rms Mach number (PHANTOM's convention).
    pub fn rms_mach(&self) -> f64 {
        pdf::rms_mach(
            &self.particles.velocity,
            &self.particles.mass,
            self.mach_sound_speed(),
        )
    }

    fn deposit(
        &self,
        cells: usize,
        fields: &[&[f64]],
        normalisation: Normalisation,
    ) -> Result<Deposited> {
        let (min, length) = self.periodic_cube()?;
        let grid = GridSpec::periodic_cube(min, length, cells)?;
        let view = self.view();
        Ok(with_kernel!(self.kernel, |kernel| deposit(
            kernel,
            &view,
            &grid,
            fields,
            normalisation
        ))?)
    }
}

/// Reads every snapshot, in the order given.
pub fn read_all(paths: &[PathBuf]) -> Result<Vec<Snapshot>> {
    if paths.is_empty() {
        bail!("no snapshots given");
    }
    paths.iter().map(|p| Snapshot::read(p)).collect()
}

/// The default grid: N^(1/3) cells, at least 8, even.
pub fn default_grid(particles: usize) -> usize {
    let n = (particles as f64).cbrt().round() as usize;
    n.max(8).div_ceil(2) * 2
}

/// Which field's spectrum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpectrumField {
    /// E(k) of v (Shepard-normalised velocity on the grid).
    Velocity,
    /// E(k) of rho^(1/3) v (Kritsuk et al. 2007; k^-5/3 in supersonic turbulence).
    DensityWeightedVelocity,
    /// P(k) of rho.
    Density,
}

/// Time-averaged spectra and their summary.
#[derive(Debug, Clone)]
pub struct SpectrumReport {
    /// The field.
    pub field: SpectrumField,
    /// Grid cells per side.
    pub grid: usize,
    /// Total power, averaged.
    pub total: spectrum::AveragedSpectrum,
    /// Solenoidal and compressive parts (velocity fields only).
    pub parts: Option<(spectrum::AveragedSpectrum, spectrum::AveragedSpectrum)>,
    /// Mean compressive fraction (velocity fields only).
    pub compressive_fraction: Option<f64>,
    /// The fitted slope of the mean spectrum and its shell range.
    pub slope: Option<(f64, usize, usize)>,
    /// Snapshot times.
    pub times: Vec<f64>,
    /// Fourier modes per shell.
    pub modes: Vec<u64>,
}

/// The shells over which slopes are fitted: from 3 (above the driving
/// scales 1-3) to a quarter of the grid, where the kernel and the grid
/// have not yet damped the power.
pub fn slope_range(grid: usize) -> (usize, usize) {
    (3, (grid / 4).max(4))
}

/// The spectra of `field` for each snapshot, averaged.
pub fn spectra(
    snapshots: &[Snapshot],
    grid: usize,
    field: SpectrumField,
) -> Result<SpectrumReport> {
    let mut totals = Vec::new();
    let mut solenoidal = Vec::new();
    let mut compressive = Vec::new();
    let mut fractions = Vec::new();
    for snapshot in snapshots {
        let p = &snapshot.particles;
        match field {
            SpectrumField::Velocity | SpectrumField::DensityWeightedVelocity => {
                let weight: Vec<f64> = match field {
                    SpectrumField::Velocity => vec![1.0; p.len()],
                    _ => p.density.iter().map(|r| r.cbrt()).collect(),
                };
                let components: Vec<Vec<f64>> = (0..3)
                    .map(|d| {
                        p.velocity
                            .iter()
                            .zip(&weight)
                            .map(|(v, w)| v[d] * w)
                            .collect()
                    })
                    .collect();
                let refs: Vec<&[f64]> = components.iter().map(|c| c.as_slice()).collect();
                let out = snapshot.deposit(grid, &refs, Normalisation::Shepard)?;
                let s =
                    spectrum::velocity_spectra([&out.fields[0], &out.fields[1], &out.fields[2]])?;
                fractions.push(s.compressive_fraction());
                let n = grid / 2;
                totals.push(s.total.truncated(n));
                solenoidal.push(s.solenoidal.truncated(n));
                compressive.push(s.compressive.truncated(n));
            }
            SpectrumField::Density => {
                let out = snapshot.deposit(grid, &[], Normalisation::Plain)?;
                totals.push(spectrum::power_spectrum(&[&out.density])?.truncated(grid / 2));
            }
        }
    }
    let total = spectrum::average(&totals)?;
    let (k_min, k_max) = slope_range(grid);
    let mean = Spectrum {
        k: total.k.clone(),
        power: total.mean.clone(),
        modes: totals[0].modes.clone(),
    };
    let slope = mean.slope(k_min, k_max).ok().map(|s| (s, k_min, k_max));
    let parts = if solenoidal.is_empty() {
        None
    } else {
        Some((
            spectrum::average(&solenoidal)?,
            spectrum::average(&compressive)?,
        ))
    };
    Ok(SpectrumReport {
        field,
        grid,
        total,
        parts,
        compressive_fraction: (!fractions.is_empty())
            .then(|| fractions.iter().sum::<f64>() / fractions.len() as f64),
        slope,
        times: snapshots.iter().map(|s| s.time).collect(),
        modes: mean.modes,
    })
}

impl SpectrumReport {
    /// The CSV table: k, modes, mean, spread (and parts), k^2 and k^(5/3)
    /// compensated means.
    pub fn csv(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# {:?} spectrum on a {}^3 grid, averaged over {} snapshots (t = {:.4} to {:.4}); sum over k is the mean power (E(k): <|v|^2>/2)",
            self.field,
            self.grid,
            self.total.samples,
            self.times.first().copied().unwrap_or(0.0),
            self.times.last().copied().unwrap_or(0.0)
        );
        if let Some((slope, lo, hi)) = self.slope {
            let _ = writeln!(out, "# fitted slope over k = {lo}..{hi}: {slope:.4}");
        }
        if let Some(f) = self.compressive_fraction {
            let _ = writeln!(out, "# compressive fraction of the velocity power: {f:.4}");
        }
        out.push_str("k,modes,power,spread,k2_power,k53_power");
        if self.parts.is_some() {
            out.push_str(",solenoidal,compressive");
        }
        out.push('\n');
        for (i, k) in self.total.k.iter().enumerate() {
            let p = self.total.mean[i];
            let _ = write!(
                out,
                "{k},{},{p:.8e},{:.8e},{:.8e},{:.8e}",
                self.modes[i],
                self.total.spread[i],
                p * k * k,
                p * k.powf(5.0 / 3.0)
            );
            if let Some((s, c)) = &self.parts {
                let _ = write!(out, ",{:.8e},{:.8e}", s.mean[i], c.mean[i]);
            }
            out.push('\n');
        }
        out
    }

    /// The plot: the spectrum compensated by k^`compensation`, with error
    /// bars, the parts, and a reference slope.
    pub fn plot(&self, compensation: f64, reference: Option<(f64, &str)>) -> Result<Vec<u8>> {
        let ks: Vec<f64> = self.total.k[1..].to_vec();
        let comp = |values: &[f64]| -> Vec<f64> {
            ks.iter()
                .zip(&values[1..])
                .map(|(k, p)| p * k.powf(compensation))
                .collect()
        };
        let label = match self.field {
            SpectrumField::Velocity => "E(k) of v",
            SpectrumField::DensityWeightedVelocity => "E(k) of rho^1/3 v",
            SpectrumField::Density => "P(k) of rho",
        };
        let mut series = vec![Series {
            label: format!("{label} ({} snapshots)", self.total.samples),
            x: ks.clone(),
            y: comp(&self.total.mean),
            spread: Some(comp(&self.total.spread)),
            dashed: false,
        }];
        if let Some((s, c)) = &self.parts {
            series.push(Series {
                label: "solenoidal".into(),
                x: ks.clone(),
                y: comp(&s.mean),
                spread: None,
                dashed: false,
            });
            series.push(Series {
                label: "compressive".into(),
                x: ks.clone(),
                y: comp(&c.mean),
                spread: None,
                dashed: false,
            });
        }
        if let Some((slope, name)) = reference {
            // Through the mean spectrum at the first fitted shell.
            let k0 = self.slope.map_or(3, |s| s.1).min(ks.len());
            let anchor = self.total.mean[k0] * (k0 as f64).powf(compensation);
            series.push(Series {
                label: name.to_string(),
                x: ks.clone(),
                y: ks
                    .iter()
                    .map(|k| anchor * (k / k0 as f64).powf(slope + compensation))
                    .collect(),
                spread: None,
                dashed: true,
            });
        }
        let exponent = if compensation == 0.0 {
            String::new()
        } else {
            format!("k^{} ", trim(compensation))
        };
        Ok(render_lines(&LinePlot {
            title: format!(
                "{label}, {}^3 grid{}",
                self.grid,
                self.slope.map_or(String::new(), |(s, lo, hi)| format!(
                    ", slope {s:.2} (k = {lo}-{hi})"
                ))
            ),
            x_label: "k L / 2 pi".into(),
            y_label: format!(
                "{exponent}{}",
                if self.field == SpectrumField::Density {
                    "P(k)"
                } else {
                    "E(k)"
                }
            ),
            x_scale: Scale::Log,
            y_scale: Scale::Log,
            series,
            size: (800, 600),
        })?)
    }
}

fn trim(x: f64) -> String {
    if (x - 5.0 / 3.0).abs() < 1e-9 {
        "5/3".into()
    } else {
        format!("{x}")
    }
}

/// Time-averaged density PDF with the Mach numbers of the same snapshots.
#[derive(Debug, Clone)]
pub struct PdfReport {
    /// The averaged PDF.
    pub pdf: pdf::AveragedPdf,
    /// Mean over snapshots of the mass-weighted rms Mach number.
    pub mach: f64,
    /// b from sigma_s^2 = ln(1 + b^2 M^2), with the mean sigma_s and M.
    pub b: f64,
    /// Snapshot times.
    pub times: Vec<f64>,
    /// Particles or a grid.
    pub source: PdfSource,
}

/// Where the densities of a PDF come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PdfSource {
    /// The particles, weighted by m/rho (volume) or m (mass).
    Particles,
    /// The density deposited on a grid of this many cells per side (every
    /// cell the same volume).
    Grid(usize),
}

impl PdfSource {
    fn describe(self) -> String {
        match self {
            Self::Particles => "particles".into(),
            Self::Grid(n) => format!("{n}^3 grid"),
        }
    }
}

/// The density PDFs of the snapshots, averaged.
pub fn density_pdfs(
    snapshots: &[Snapshot],
    weighting: Weighting,
    bins: Bins,
    source: PdfSource,
) -> Result<PdfReport> {
    let (empty_cells, all_cells) = (std::cell::Cell::new(0usize), std::cell::Cell::new(0usize));
    let pdfs: Vec<pdf::DensityPdf> = snapshots
        .iter()
        .map(|s| {
            let rho0 = s.mean_density();
            match source {
                PdfSource::Particles => pdf::particle_pdf(
                    &s.particles.density,
                    &s.particles.mass,
                    rho0,
                    weighting,
                    bins,
                )
                .map_err(anyhow::Error::from),
                PdfSource::Grid(cells) => {
                    let grid = s.deposit(cells, &[], Normalisation::Plain)?;
                    empty_cells.set(
                        empty_cells.get() + grid.density.iter().filter(|&&r| r == 0.0).count(),
                    );
                    all_cells.set(all_cells.get() + grid.density.len());
                    pdf::grid_pdf(&grid.density, rho0, weighting, bins).map_err(anyhow::Error::from)
                }
            }
            .with_context(|| s.path.display().to_string())
        })
        .collect::<Result<_>>()?;
    if empty_cells.get() > 0 {
        // Voids deeper than the kernels of the particles around them.
        eprintln!(
            "{} of {} grid cells over the snapshots are empty (no kernel reaches them): counted at s = -inf, outside the bins",
            empty_cells.get(),
            all_cells.get()
        );
    }
    let averaged = pdf::average(&pdfs)?;
    let mach = snapshots.iter().map(Snapshot::rms_mach).sum::<f64>() / snapshots.len() as f64;
    Ok(PdfReport {
        b: pdf::fitted_b(averaged.sigma, mach),
        pdf: averaged,
        mach,
        times: snapshots.iter().map(|s| s.time).collect(),
        source,
    })
}

impl PdfReport {
    /// The CSV table: s, mean PDF, spread, the lognormal of the measured
    /// sigma_s and the one predicted with b = 1/3 at the measured Mach number.
    pub fn csv(&self) -> String {
        let predicted = pdf::predicted_sigma(1.0 / 3.0, self.mach);
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# {}-weighted PDF of s = ln(rho/rho0) from the {} over {} snapshots: <s> = {:.4}, sigma_s = {:.4} +- {:.4}, rms Mach (mass-weighted) = {:.3}, b = {:.4}; b = 1/3 predicts sigma_s = {predicted:.4}",
            self.pdf.weighting.name(),
            self.source.describe(),
            self.pdf.samples,
            self.pdf.mean_s,
            self.pdf.sigma,
            self.pdf.sigma_spread,
            self.mach,
            self.b
        );
        out.push_str("s,pdf,spread,lognormal_measured,lognormal_b_one_third\n");
        for (i, s) in self.pdf.bins.centres().iter().enumerate() {
            let _ = writeln!(
                out,
                "{s:.4},{:.8e},{:.8e},{:.8e},{:.8e}",
                self.pdf.mean[i],
                self.pdf.spread[i],
                pdf::lognormal(*s, self.pdf.sigma, self.pdf.weighting),
                pdf::lognormal(*s, predicted, self.pdf.weighting)
            );
        }
        out
    }

    /// The plot: the PDF with error bars and the two lognormals.
    pub fn plot(&self) -> Result<Vec<u8>> {
        let s = self.pdf.bins.centres();
        let predicted = pdf::predicted_sigma(1.0 / 3.0, self.mach);
        let lognormal = |sigma: f64| -> Vec<f64> {
            s.iter()
                .map(|&x| pdf::lognormal(x, sigma, self.pdf.weighting))
                .collect()
        };
        Ok(render_lines(&LinePlot {
            title: format!(
                "{}-weighted density PDF ({}): sigma_s = {:.3}, M = {:.2}, b = {:.3}",
                self.pdf.weighting.name(),
                self.source.describe(),
                self.pdf.sigma,
                self.mach,
                self.b
            ),
            x_label: "s = ln(rho / rho0)".into(),
            y_label: "p(s)".into(),
            x_scale: Scale::Linear,
            y_scale: Scale::Log,
            series: vec![
                Series {
                    label: format!("measured ({} snapshots)", self.pdf.samples),
                    x: s.clone(),
                    y: self.pdf.mean.clone(),
                    spread: Some(self.pdf.spread.clone()),
                    dashed: false,
                },
                Series {
                    label: format!("lognormal, measured sigma_s = {:.3}", self.pdf.sigma),
                    x: s.clone(),
                    y: lognormal(self.pdf.sigma),
                    spread: None,
                    dashed: true,
                },
                Series {
                    label: format!(
                        "lognormal, b = 1/3 at M = {:.2}: sigma_s = {predicted:.3}",
                        self.mach
                    ),
                    x: s.clone(),
                    y: lognormal(predicted),
                    spread: None,
                    dashed: true,
                },
            ],
            size: (800, 600),
        })?)
    }
}

/// Which gas `divergence` counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GasSelection {
    /// Every gas particle (the `.ev`'s `hdivB_mean`).
    All,
    /// The gas denser than this, in g/cm^3 (a snapshot with none gives no
    /// statistics): in a collapse the first core and its disc, where the
    /// mean over all the gas, most of it the quiet envelope, says little.
    DenserThan {
        /// The density, g/cm^3 (by the snapshot's units).
        g_cm3: f64,
    },
}

/// h|div B|/|B| per snapshot over the `selection`: (time, statistics, or
/// `None` where no particle is selected). The field floor (1e-3 of the
/// largest |B|, `sph_core::divergence`) is taken among the selected
/// particles.
pub fn divergence(
    snapshots: &[Snapshot],
    selection: GasSelection,
) -> Result<Vec<(f64, Option<sph_analysis::divergence::DivergenceStatistics>)>> {
    snapshots
        .iter()
        .map(|s| {
            let magnetic = s
                .particles
                .magnetic()
                .ok_or_else(|| anyhow!("{}: no magnetic field", s.path.display()))?;
            let density = &s.particles.density;
            let threshold = match selection {
                GasSelection::All => f64::NEG_INFINITY,
                GasSelection::DenserThan { g_cm3 } => g_cm3 / s.units.density_cgs(),
            };
            let chosen: Vec<usize> = (0..density.len())
                .filter(|&i| density[i] > threshold)
                .collect();
            if chosen.is_empty() && selection != GasSelection::All {
                return Ok((s.time, None));
            }
            let pick = |values: &[f64]| chosen.iter().map(|&i| values[i]).collect::<Vec<_>>();
            let b: Vec<Vec3> = chosen
                .iter()
                .map(|&i| magnetic.field(i, density[i]))
                .collect();
            let stats = sph_analysis::divergence::divergence_statistics(
                &pick(&s.particles.smoothing_length),
                &pick(&magnetic.div_b),
                &b,
            )
            .with_context(|| s.path.display().to_string())?;
            Ok((s.time, Some(stats)))
        })
        .collect()
}

/// What `render` draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RenderField {
    /// Density: a column density when projecting, rho on a slice.
    Density,
    /// |v|.
    Speed,
    /// One velocity component (0, 1, 2).
    Velocity(usize),
    /// |B|.
    MagneticField,
}

/// What `render` draws, and where.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderRequest {
    /// The field.
    pub field: RenderField,
    /// The axis looked along (0, 1, 2).
    pub axis: usize,
    /// Pixels across the map.
    pub pixels: usize,
    /// Slice at this coordinate along the axis instead of projecting.
    pub slice_at: Option<f64>,
    /// A square window of this side about this centre (code units);
    /// `None`: the whole (bounded) domain.
    pub window: Option<(Vec3, f64)>,
}

/// Renders a map of a snapshot: projected along the request's axis
/// (column density; other fields are density-weighted along the line of
/// sight) or sliced along it, over the domain or a window of it.
pub fn render(snapshot: &Snapshot, request: &RenderRequest) -> Result<Vec<u8>> {
    let &RenderRequest {
        field,
        axis,
        pixels,
        slice_at,
        window,
    } = request;
    let domain = &snapshot.domain;
    let spec_axes = match axis {
        0 => [1, 2],
        1 => [0, 2],
        _ => [0, 1],
    };
    let [h_axis, v_axis] = spec_axes;
    let (min, max, periodic) = match window {
        Some((centre, side)) => {
            if !(side.is_finite() && side > 0.0 && centre.is_finite()) {
                bail!("the window's side {side} must be finite and > 0, its centre finite");
            }
            let half = Vec3::splat(0.5 * side);
            (centre - half, centre + half, [false, false])
        }
        None => (
            domain.min(),
            domain.max(),
            [
                domain.boundaries()[h_axis] == Boundary::Periodic,
                domain.boundaries()[v_axis] == Boundary::Periodic,
            ],
        ),
    };
    let lengths = max - min;
    if !(lengths[h_axis].is_finite() && lengths[v_axis].is_finite()) {
        bail!(
            "{}: the domain is unbounded: give a window (--width, --centre)",
            snapshot.path.display()
        );
    }
    let aspect = lengths[v_axis] / lengths[h_axis];
    let spec = MapSpec {
        axis,
        min: [min[h_axis], min[v_axis]],
        length: [lengths[h_axis], lengths[v_axis]],
        pixels: [pixels, ((pixels as f64 * aspect).round() as usize).max(1)],
        periodic,
    };
    let p = &snapshot.particles;
    let values: Option<Vec<f64>> = match field {
        RenderField::Density => None,
        RenderField::Speed => Some(p.velocity.iter().map(|v| v.length()).collect()),
        RenderField::Velocity(d) => Some(p.velocity.iter().map(|v| v[d]).collect()),
        RenderField::MagneticField => {
            let m = p
                .magnetic()
                .ok_or_else(|| anyhow!("{}: no magnetic field", snapshot.path.display()))?;
            Some(
                (0..p.len())
                    .map(|i| m.field(i, p.density[i]).length())
                    .collect(),
            )
        }
    };
    let view = snapshot.view();
    let axis_name = ["x", "y", "z"];
    let field_name = match field {
        RenderField::Density => "density".to_string(),
        RenderField::Speed => "|v|".to_string(),
        RenderField::Velocity(d) => format!("v{}", axis_name[d]),
        RenderField::MagneticField => "|B|".to_string(),
    };
    let period =
        (domain.boundaries()[axis] == Boundary::Periodic).then_some(domain.lengths()[axis]);
    let inputs = MapInputs {
        view,
        values: values.as_deref(),
        spec,
        slice_at,
        period,
        field_name: &field_name,
    };
    let (map, label, log) = with_kernel!(snapshot.kernel, |kernel| map_data(kernel, &inputs))?;
    let title = match slice_at {
        None => format!(
            "{field_name} projected along {}, t = {:.4}",
            axis_name[axis], snapshot.time
        ),
        Some(at) => format!(
            "{field_name}, slice {} = {at}, t = {:.4}",
            axis_name[axis], snapshot.time
        ),
    };
    let image = render_map(
        &map,
        &MapPlot {
            title,
            colour_label: label,
            axis_labels: [axis_name[h_axis].to_string(), axis_name[v_axis].to_string()],
            extent: [min[h_axis], max[h_axis], min[v_axis], max[v_axis]],
            log,
            range: None,
            size: (760, (620.0 * aspect.clamp(0.5, 2.0)) as u32),
        },
    )?;
    Ok(image.png)
}

struct MapInputs<'a> {
    view: ParticleView<'a>,
    values: Option<&'a [f64]>,
    spec: MapSpec,
    slice_at: Option<f64>,
    period: Option<f64>,
    field_name: &'a str,
}

/// The map, its colour-bar label and whether it is drawn in log10.
fn map_data<K: sph_kernels::Kernel>(
    kernel: K,
    m: &MapInputs<'_>,
) -> Result<(ndarray::Array2<f64>, String, bool)> {
    let (view, spec) = (&m.view, &m.spec);
    Ok(match (m.slice_at, m.values) {
        (None, None) => (
            column_density(kernel, view, spec)?,
            "log10 column density".to_string(),
            true,
        ),
        (None, Some(values)) => {
            // Density-weighted projection: int rho A dz / int rho dz.
            let weighted: Vec<f64> = values.iter().zip(view.mass).map(|(v, m)| v * m).collect();
            let top = column_density_signed(kernel, view, &weighted, spec)?;
            let bottom = column_density(kernel, view, spec)?;
            (
                top / bottom,
                format!("density-weighted {}", m.field_name),
                false,
            )
        }
        (Some(at), None) => (
            slice(kernel, view, None, spec, at, m.period)?,
            "log10 density".to_string(),
            true,
        ),
        (Some(at), Some(values)) => (
            slice(kernel, view, Some(values), spec, at, m.period)?,
            m.field_name.to_string(),
            false,
        ),
    })
}

/// A column of a signed per-particle weight (the mass-validation of
/// `column_density` refuses negative masses): the positive and negative
/// parts separately.
fn column_density_signed<K: sph_kernels::Kernel>(
    kernel: K,
    view: &ParticleView<'_>,
    weighted: &[f64],
    spec: &MapSpec,
) -> std::result::Result<ndarray::Array2<f64>, sph_analysis::AnalysisError> {
    let positive: Vec<f64> = weighted.iter().map(|w| w.max(0.0)).collect();
    let negative: Vec<f64> = weighted.iter().map(|w| (-w).max(0.0)).collect();
    let plus = column_density(
        kernel,
        &ParticleView {
            mass: &positive,
            ..*view
        },
        spec,
    )?;
    let minus = column_density(
        kernel,
        &ParticleView {
            mass: &negative,
            ..*view
        },
        spec,
    )?;
    Ok(plus - minus)
}

/// The outflow of one snapshot about its first core (`analyse outflow`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutflowRow {
    /// Simulation time (code units).
    pub time: f64,
    /// The centre: the most massive sink's position, else the densest particle's.
    pub centre: Vec3,
    /// Whether the centre is a sink.
    pub sink: bool,
    /// The outflow, in code units.
    pub flow: sph_analysis::outflow::Outflow,
}

/// The outflow criteria in physical units (`analyse outflow`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutflowUnits {
    /// Gas above this height off the disc, in au ...
    pub min_height_au: f64,
    /// ... and within this distance of the core, in au ...
    pub max_radius_au: f64,
    /// Moving away from it faster than this, in km/s.
    pub min_speed_km_s: f64,
    /// The opening angle's mass fraction.
    pub angle_fraction: f64,
}

/// The outflow of each snapshot (`sph_analysis::outflow`) about its first
/// core: the most massive sink (its velocity the frame), or without one
/// the densest particle, in the frame of the gas's centre of mass.
pub fn outflows(snapshots: &[Snapshot], criteria: &OutflowUnits) -> Result<Vec<OutflowRow>> {
    snapshots
        .iter()
        .map(|s| {
            let units = &s.units;
            let code = sph_analysis::outflow::OutflowCriteria {
                min_height: criteria.min_height_au * sph_core::units::AU_CM / units.length_cm,
                max_radius: criteria.max_radius_au * sph_core::units::AU_CM / units.length_cm,
                min_speed: criteria.min_speed_km_s * 1e5 / units.velocity_cgs(),
                angle_fraction: criteria.angle_fraction,
            };
            let p = &s.particles;
            if p.is_empty() {
                bail!("{}: no gas particles", s.path.display());
            }
            let (centre, frame, sink) = match s.heaviest_sink() {
                Some(sink) => (sink.position, sink.velocity, true),
                None => {
                    let densest = (0..p.len())
                        .max_by(|&a, &b| p.density[a].total_cmp(&p.density[b]))
                        .expect("not empty");
                    let mass: f64 = p.mass.iter().sum();
                    let momentum =
                        (0..p.len()).fold(Vec3::ZERO, |acc, i| acc + p.velocity[i] * p.mass[i]);
                    (p.position[densest], momentum / mass, false)
                }
            };
            let field: Option<Vec<Vec3>> = p
                .magnetic()
                .map(|m| (0..p.len()).map(|i| m.field(i, p.density[i])).collect());
            let gas = OutflowGas {
                position: &p.position,
                velocity: &p.velocity,
                mass: &p.mass,
                field: field.as_deref().map(|field| GasField {
                    field,
                    density: &p.density,
                }),
            };
            let flow = sph_analysis::outflow::measure_outflow(
                &gas,
                &Frame {
                    centre,
                    velocity: frame,
                },
                &code,
            );
            Ok(OutflowRow {
                time: s.time,
                centre,
                sink,
                flow,
            })
        })
        .collect()
}
