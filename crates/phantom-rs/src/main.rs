//! `phantom-rs`: set up and run SPH scenes.

use anyhow::{Context, Result, anyhow, bail};
use clap::{Parser, Subcommand};
use phantom_rs::{Format, LogFormat, LogOptions, RunEnd, RunOptions, RunSummary};
use sph_core::Vec3;
use sph_io::Scene;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize};

#[derive(Parser)]
#[command(
    name = "phantom-rs",
    version,
    about = "Smoothed particle (magneto)hydrodynamics for astrophysical fluids"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write a complete, commented scene file for a problem, every default spelled out.
    Setup {
        /// turbulence | turbulence-subsonic | sod | shock-tube | sedov | blast |
        /// kelvin-helmholtz | uniform | brio-wu | alfven-wave | tensile-test |
        /// orszag-tang | mhd-rotor | field-loop | evrard | polytrope |
        /// boss-bodenheimer | magnetised-collapse (the last four
        /// self-gravitating, with a [gravity] section; the last two with
        /// [units] and [sinks])
        problem: String,
        /// Resolution (particles across the left half of a shock tube; about
        /// how many particles for evrard, polytrope and boss-bodenheimer, in
        /// the sphere for magnetised-collapse;
        /// lattice cells otherwise).
        #[arg(long)]
        resolution: Option<usize>,
        /// Scene file to write.
        #[arg(short, long, default_value = "scene.toml")]
        output: PathBuf,
    },
    /// Convert a PHANTOM dump to a phantom-rs HDF5 snapshot, or a snapshot to
    /// a PHANTOM dump that splash and sarracen read (the input format is detected).
    Convert {
        /// The PHANTOM dump or HDF5 snapshot.
        input: PathBuf,
        /// The file to write (default: the input's name with .h5 added, or
        /// removed for --to phantom).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// The output format (default: the one the input is not).
        #[arg(long, value_enum)]
        to: Option<ToFormat>,
    },
    /// Run a scene to its end time, writing <name>.ev, snapshots and restart
    /// files into the output directory. Ctrl-C or SIGTERM: finish the step,
    /// write a restart, exit (a second Ctrl-C exits at once).
    Run {
        /// The scene file.
        scene: PathBuf,
        /// Where output goes.
        #[arg(long, default_value = ".")]
        output_dir: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Continue from this restart file instead of the initial conditions;
        /// the scene must agree with it outside its [run] section.
        #[arg(long)]
        restart: Option<PathBuf>,
        #[command(flatten)]
        log: LogArgs,
    },
    /// Continue a run from a restart file with the scene stored in it.
    Restart {
        /// The restart file (<name>_restart_NNNNN.h5).
        file: PathBuf,
        /// Where output goes.
        #[arg(long, default_value = ".")]
        output_dir: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// A new end time (to extend a finished run).
        #[arg(long)]
        end_time: Option<f64>,
        #[command(flatten)]
        log: LogArgs,
    },
    /// Statistics of snapshots: power spectra, density PDFs, div B errors.
    Analyse {
        #[command(subcommand)]
        what: Analyse,
    },
    /// Draw a map of a snapshot: a column density (projection) or a slice.
    Render {
        /// The snapshot (phantom-rs HDF5 or PHANTOM dump).
        snapshot: PathBuf,
        /// density | speed | vx | vy | vz | b
        #[arg(long, default_value = "density")]
        field: String,
        /// The axis to look along: x | y | z.
        #[arg(long, default_value = "z")]
        project: String,
        /// Slice through this coordinate along the axis instead of projecting.
        #[arg(long)]
        slice: Option<f64>,
        /// Pixels across the map.
        #[arg(long, default_value_t = 512)]
        pixels: usize,
        /// Draw a square window of this side (code units) instead of the
        /// whole domain (needed for an open one).
        #[arg(long)]
        width: Option<f64>,
        /// The window's centre x,y,z (code units); `sink`: the most massive
        /// sink's position (default: the origin).
        #[arg(long)]
        centre: Option<String>,
        /// The PNG to write.
        #[arg(short, long, default_value = "map.png")]
        output: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
}

/// The run log's options (stderr).
#[derive(clap::Args)]
struct LogArgs {
    /// Print nothing but errors (no progress, no summary).
    #[arg(long, short)]
    quiet: bool,
    /// human: a progress line (redrawn on a terminal, appended in a batch
    /// job) and a timing summary; json: the same records, one JSON object
    /// per line.
    #[arg(long, value_enum, default_value = "human")]
    log_format: LogFormatArg,
    /// Wall-clock seconds between progress lines when stderr is not a
    /// terminal (default: the scene's [run] progress_every, 30 s).
    #[arg(long)]
    progress_every: Option<f64>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum LogFormatArg {
    Human,
    Json,
}

impl LogArgs {
    fn options(&self) -> Result<LogOptions> {
        if let Some(s) = self.progress_every
            && !(s.is_finite() && s > 0.0)
        {
            bail!("--progress-every {s}: must be finite and positive");
        }
        Ok(LogOptions {
            format: match (self.quiet, self.log_format) {
                (true, _) => LogFormat::Quiet,
                (false, LogFormatArg::Human) => LogFormat::Human,
                (false, LogFormatArg::Json) => LogFormat::Json,
            },
            every_seconds: self.progress_every,
        })
    }
}

#[derive(Subcommand)]
enum Analyse {
    /// Shell-averaged power spectra, time-averaged over the snapshots.
    Spectrum {
        /// Snapshots to average.
        #[arg(required = true)]
        snapshots: Vec<PathBuf>,
        /// Grid cells per side (default: N^(1/3)).
        #[arg(long)]
        grid: Option<usize>,
        /// velocity | rho-third-velocity | density
        #[arg(long, default_value = "velocity")]
        field: String,
        /// Compensate the plotted spectrum by k^this (2 for Burgers-like
        /// supersonic turbulence, 1.6667 for Kolmogorov).
        #[arg(long, default_value_t = 2.0)]
        compensate: f64,
        /// Draw a reference power law of this slope (default: -1.95 for
        /// velocity, -5/3 for rho^(1/3) v, none for density).
        #[arg(long)]
        reference: Option<f64>,
        /// CSV table to write.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// PNG plot to write.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Density PDF of s = ln(rho/rho0), time-averaged, with sigma_s and b.
    Pdf {
        /// Snapshots to average.
        #[arg(required = true)]
        snapshots: Vec<PathBuf>,
        /// volume | mass
        #[arg(long, default_value = "volume")]
        weight: String,
        /// Deposit the density on a grid of this many cells per side and take
        /// the PDF of the cells (default: the particles, weighted by m/rho).
        #[arg(long)]
        grid: Option<usize>,
        /// CSV table to write.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// PNG plot to write.
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// The rms Mach number (mass- and volume-weighted) of each snapshot.
    Mach {
        /// Snapshots.
        #[arg(required = true)]
        snapshots: Vec<PathBuf>,
        /// CSV table to write.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// PNG plot of Mach number against time.
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// Plot columns of a .ev time series against time.
    Ev {
        /// The .ev file.
        file: PathBuf,
        /// Comma-separated column names (e.g. ekin,etot or emag,hdivB_mean).
        #[arg(long, default_value = "ekin")]
        columns: String,
        /// Logarithmic vertical axis.
        #[arg(long)]
        log: bool,
        /// PNG plot to write.
        #[arg(long, default_value = "ev.png")]
        plot: PathBuf,
    },
    /// Mean and maximum of h|div B|/|B| per snapshot.
    Divb {
        /// Snapshots.
        #[arg(required = true)]
        snapshots: Vec<PathBuf>,
        /// Count only the gas denser than this (g/cm^3; e.g. a collapse's
        /// first core and disc): a snapshot with none gets NaN and 0.
        #[arg(long)]
        min_density: Option<f64>,
        /// CSV table to write.
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// The bipolar outflow about the first core per snapshot: speeds, mass,
    /// momentum and opening angle above and below the disc (physical units);
    /// with a field, its energy's toroidal share and its energy over the
    /// kinetic (what drives the flow).
    Outflow {
        /// Snapshots (with [units]).
        #[arg(required = true)]
        snapshots: Vec<PathBuf>,
        /// Gas this far off the disc plane (au) ...
        #[arg(long, default_value_t = 20.0)]
        min_height: f64,
        /// ... within this distance of the core (au; the default is about
        /// the magnetised-collapse sphere's radius, 2674 au) ...
        #[arg(long, default_value_t = 2500.0)]
        max_radius: f64,
        /// ... moving away from it faster than this (km/s) is outflow.
        #[arg(long, default_value_t = 0.5)]
        min_speed: f64,
        /// The opening angle holds this fraction of the outflow's mass.
        #[arg(long, default_value_t = 0.9)]
        angle_fraction: f64,
        /// CSV table to write.
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ToFormat {
    /// phantom-rs HDF5 snapshot (GADGET layout).
    Hdf5,
    /// PHANTOM's native dump.
    Phantom,
}

/// SIGINT and SIGTERM set `stop` to the signal number so the run finishes
/// its step and writes a restart; a second SIGINT exits at once.
fn install_signal_handlers() -> Result<Arc<AtomicUsize>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let stop = Arc::new(AtomicUsize::new(0));
    let requested = Arc::new(AtomicBool::new(false));
    for signal in [SIGINT, SIGTERM] {
        // Registered first, so it sees the flag as the previous signal left it.
        signal_hook::flag::register_conditional_shutdown(signal, 130, Arc::clone(&requested))
            .context("installing the signal handler")?;
        signal_hook::flag::register(signal, Arc::clone(&requested))
            .context("installing the signal handler")?;
        signal_hook::flag::register_usize(signal, Arc::clone(&stop), signal as usize)
            .context("installing the signal handler")?;
    }
    Ok(stop)
}

fn thread_pool(threads: Option<usize>) -> Result<()> {
    if let Some(n) = threads {
        if n == 0 {
            bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("starting the thread pool")?;
    }
    Ok(())
}

fn read_scene(path: &Path) -> Result<Scene> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Scene::parse(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Print what the run did; on a stop, how to continue. Returns the exit
/// code: 0 when finished, 128 + signal when stopped (the shell's convention).
/// What this process reports: the log's format, or nothing on a rank of a
/// distributed run other than 0.
fn reporting(options: &RunOptions) -> LogFormat {
    if options.writes() {
        options.log.format
    } else {
        LogFormat::Quiet
    }
}

fn report(summary: &RunSummary, output_dir: &Path, format: LogFormat) -> ExitCode {
    let name = &summary.name;
    // Particle updates per second: N per global step, the active
    // particles per individual substep.
    let rate = summary.particle_updates as f64 / summary.wall_seconds.max(1e-9);
    match format {
        LogFormat::Quiet => {}
        LogFormat::Json => eprintln!("{}", summary.phases.json()),
        LogFormat::Human => eprint!("{}", summary.phases.human()),
    }
    if format == LogFormat::Human {
        eprintln!(
            "{name}: t = {:.6} after {} steps of {} particles ({} in {:.1} s, {rate:.3e} particle updates/s); wrote {}",
            summary.time,
            summary.steps,
            summary.particles,
            summary.steps_this_call,
            summary.wall_seconds,
            summary.ev_path.display()
        );
    }
    if format == LogFormat::Human && !summary.ranks.is_empty() {
        let mean =
            summary.ranks.iter().map(|r| r.work as f64).sum::<f64>() / summary.ranks.len() as f64;
        eprintln!("{name}: rank     own  ghosts  halo   MB/eval  work/mean  pass s");
        for (rank, r) in summary.ranks.iter().enumerate() {
            eprintln!(
                "{name}: {rank:4} {:7} {:7} {:5.2} {:9.3} {:10.3} {:7.2}",
                r.own,
                r.ghosts,
                r.ghosts as f64 / r.own.max(1) as f64,
                r.bytes_per_evaluation / 1e6,
                r.work as f64 / mean.max(1e-300),
                r.pass_seconds
            );
        }
    }
    match (summary.end, summary.restarts.last()) {
        (RunEnd::Stopped(signal), Some(restart)) => {
            eprintln!(
                "{name}: stopped by signal {signal} after the step to t = {:.6}; wrote {}\n\
                 continue with: phantom-rs restart {} --output-dir {}",
                summary.time,
                restart.display(),
                restart.display(),
                output_dir.display()
            );
            ExitCode::from(128u8.saturating_add(signal.min(127) as u8))
        }
        _ => ExitCode::SUCCESS,
    }
}

fn write_png(path: &Path, png: &[u8]) -> Result<()> {
    sph_io::atomic::write_bytes(path, png)
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

fn write_csv(path: &Path, text: &str) -> Result<()> {
    phantom_rs::write_atomically(path, text)?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

fn analyse(what: Analyse) -> Result<ExitCode> {
    use phantom_rs::analyse as a;
    match what {
        Analyse::Spectrum {
            snapshots,
            grid,
            field,
            compensate,
            reference,
            output,
            plot,
            threads,
        } => {
            thread_pool(threads)?;
            let field = match field.as_str() {
                "velocity" => a::SpectrumField::Velocity,
                "rho-third-velocity" => a::SpectrumField::DensityWeightedVelocity,
                "density" => a::SpectrumField::Density,
                other => bail!("--field {other}: expected velocity, rho-third-velocity or density"),
            };
            let snapshots = a::read_all(&snapshots)?;
            let grid = grid.unwrap_or_else(|| a::default_grid(snapshots[0].particles.len()));
            let report = a::spectra(&snapshots, grid, field)?;
            match report.slope {
                Some((slope, lo, hi)) => println!(
                    "spectrum {field:?}: {grid}^3 grid, {} snapshots, slope {slope:.4} over k = {lo}..{hi}{}",
                    report.total.samples,
                    report
                        .compressive_fraction
                        .map_or(String::new(), |f| format!(", compressive fraction {f:.4}"))
                ),
                None => println!(
                    "spectrum {field:?}: {grid}^3 grid, {} snapshots",
                    report.total.samples
                ),
            }
            if let Some(path) = output {
                write_csv(&path, &report.csv())?;
            }
            if let Some(path) = plot {
                let label = reference.map(|r| match r {
                    r if (r + 1.95).abs() < 1e-9 => "k^-1.95 (Price & Federrath 2010)".to_string(),
                    r if (r + 5.0 / 3.0).abs() < 1e-6 => "k^-5/3 (Kolmogorov)".to_string(),
                    r => format!("k^{r}"),
                });
                let reference = match (reference, field) {
                    (Some(r), _) => Some((r, label.as_deref().unwrap_or(""))),
                    (None, a::SpectrumField::Velocity) => {
                        Some((-1.95, "k^-1.95 (Price & Federrath 2010)"))
                    }
                    (None, a::SpectrumField::DensityWeightedVelocity) => {
                        Some((-5.0 / 3.0, "k^-5/3"))
                    }
                    (None, a::SpectrumField::Density) => None,
                };
                write_png(&path, &report.plot(compensate, reference)?)?;
            }
        }
        Analyse::Pdf {
            snapshots,
            weight,
            grid,
            output,
            plot,
        } => {
            let weighting = match weight.as_str() {
                "volume" => sph_analysis::pdf::Weighting::Volume,
                "mass" => sph_analysis::pdf::Weighting::Mass,
                other => bail!("--weight {other}: expected volume or mass"),
            };
            let snapshots = a::read_all(&snapshots)?;
            let source = grid.map_or(a::PdfSource::Particles, a::PdfSource::Grid);
            let report = a::density_pdfs(&snapshots, weighting, Default::default(), source)?;
            println!(
                "pdf ({}-weighted, {:?}): {} snapshots, <s> = {:.4}, sigma_s = {:.4} +- {:.4}, rms Mach = {:.3}, b = {:.4}",
                weighting.name(),
                source,
                report.pdf.samples,
                report.pdf.mean_s,
                report.pdf.sigma,
                report.pdf.sigma_spread,
                report.mach,
                report.b
            );
            if let Some(path) = output {
                write_csv(&path, &report.csv())?;
            }
            if let Some(path) = plot {
                write_png(&path, &report.plot()?)?;
            }
        }
        Analyse::Mach {
            snapshots,
            output,
            plot,
        } => {
            let mut csv = String::from("time,mach_mass_weighted,mach_volume_weighted\n");
            let (mut times, mut mass, mut volume) = (Vec::new(), Vec::new(), Vec::new());
            for path in &snapshots {
                // One at a time: a long run's snapshots need not fit in memory together.
                let s = a::Snapshot::read(path)?;
                let p = &s.particles;
                let weights: Vec<f64> = p.mass.iter().zip(&p.density).map(|(m, r)| m / r).collect();
                let by_volume =
                    sph_analysis::pdf::rms_mach(&p.velocity, &weights, s.mach_sound_speed());
                csv += &format!("{},{:.6},{:.6}\n", s.time, s.rms_mach(), by_volume);
                times.push(s.time);
                mass.push(s.rms_mach());
                volume.push(by_volume);
            }
            let steady = mass.len() / 5;
            let mean = mass[steady..].iter().sum::<f64>() / (mass.len() - steady) as f64;
            println!(
                "mach: {} snapshots, t = {:.4} to {:.4}; mass-weighted rms Mach over the last 80%: {mean:.3}; last {:.3} (volume-weighted {:.3})",
                times.len(),
                times[0],
                times[times.len() - 1],
                mass[mass.len() - 1],
                volume[volume.len() - 1]
            );
            if let Some(path) = output {
                write_csv(&path, &csv)?;
            }
            if let Some(path) = plot {
                use sph_analysis::plot::{LinePlot, Scale, Series, render_lines};
                let png = render_lines(&LinePlot {
                    title: "rms Mach number".into(),
                    x_label: "t".into(),
                    y_label: "M_rms".into(),
                    x_scale: Scale::Linear,
                    y_scale: Scale::Linear,
                    series: vec![
                        Series {
                            label: "mass-weighted".into(),
                            x: times.clone(),
                            y: mass,
                            spread: None,
                            dashed: false,
                        },
                        Series {
                            label: "volume-weighted".into(),
                            x: times,
                            y: volume,
                            spread: None,
                            dashed: false,
                        },
                    ],
                    size: (800, 500),
                })?;
                write_png(&path, &png)?;
            }
        }
        Analyse::Ev {
            file,
            columns,
            log,
            plot,
        } => {
            use sph_analysis::plot::{LinePlot, Scale, Series, render_lines};
            let (names, rows) =
                sph_io::ev::read(&file).with_context(|| format!("reading {}", file.display()))?;
            let column = |name: &str| {
                names.iter().position(|n| n == name).ok_or_else(|| {
                    anyhow::anyhow!(
                        "{}: no column `{name}`; it has: {}",
                        file.display(),
                        names.join(", ")
                    )
                })
            };
            let time = column("time")?;
            let mut series = Vec::new();
            for name in columns.split(',').map(str::trim).filter(|n| !n.is_empty()) {
                let c = column(name)?;
                series.push(Series {
                    label: name.to_string(),
                    x: rows.iter().map(|r| r[time]).collect(),
                    y: rows.iter().map(|r| r[c]).collect(),
                    spread: None,
                    dashed: false,
                });
            }
            let png = render_lines(&LinePlot {
                title: format!("{}", file.display()),
                x_label: "t".into(),
                y_label: columns.clone(),
                x_scale: Scale::Linear,
                y_scale: if log { Scale::Log } else { Scale::Linear },
                series,
                size: (800, 500),
            })?;
            write_png(&plot, &png)?;
        }
        Analyse::Outflow {
            snapshots,
            min_height,
            max_radius,
            min_speed,
            angle_fraction,
            output,
        } => {
            let snapshots = a::read_all(&snapshots)?;
            let criteria = a::OutflowUnits {
                min_height_au: min_height,
                max_radius_au: max_radius,
                min_speed_km_s: min_speed,
                angle_fraction,
            };
            let rows = a::outflows(&snapshots, &criteria)?;
            let mut csv = String::from(
                "time,time_yr,centre_is_sink,above_max_km_s,above_mean_km_s,above_mass_msun,\
                 above_angle_deg,below_max_km_s,below_mean_km_s,below_mass_msun,below_angle_deg,\
                 momentum_msun_km_s,above_toroidal_fraction,above_magnetic_to_kinetic,\
                 below_toroidal_fraction,below_magnetic_to_kinetic\n",
            );
            for (row, snap) in rows.iter().zip(&snapshots) {
                let u = &snap.units;
                let kms = u.velocity_cgs() / 1e5;
                let msun = u.mass_g / sph_core::units::SOLAR_MASS_G;
                let (up, down) = (&row.flow.above, &row.flow.below);
                // In the CSV's column order.
                let values = [
                    row.time,
                    row.time * u.time_s / sph_core::units::YEAR_S,
                    f64::from(u8::from(row.sink)),
                    up.max_speed * kms,
                    up.mean_speed * kms,
                    up.mass * msun,
                    up.opening_angle_degrees,
                    down.max_speed * kms,
                    down.mean_speed * kms,
                    down.mass * msun,
                    down.opening_angle_degrees,
                    row.flow.momentum() * msun * kms,
                    // Ratios: no units (NaN without a field or an outflow).
                    up.field.map_or(f64::NAN, |f| f.toroidal_fraction),
                    up.field.map_or(f64::NAN, |f| f.magnetic_to_kinetic),
                    down.field.map_or(f64::NAN, |f| f.toroidal_fraction),
                    down.field.map_or(f64::NAN, |f| f.magnetic_to_kinetic),
                ];
                let v = |i: usize| values[i];
                println!(
                    "t = {:.5} ({:.0} yr): above {:.2} km/s max, {:.2} mean, {:.2e} Msun, {:.1} deg; \
                     below {:.2} max, {:.2} mean, {:.2e} Msun, {:.1} deg",
                    v(0),
                    v(1),
                    v(3),
                    v(4),
                    v(5),
                    v(6),
                    v(7),
                    v(8),
                    v(9),
                    v(10),
                );
                let fields: Vec<String> = values.iter().map(f64::to_string).collect();
                csv += &(fields.join(",") + "\n");
            }
            if let Some(path) = output {
                write_csv(&path, &csv)?;
            }
        }
        Analyse::Divb {
            snapshots,
            min_density,
            output,
        } => {
            let snapshots = a::read_all(&snapshots)?;
            let selection = match min_density {
                Some(g_cm3) if g_cm3.is_finite() && g_cm3 >= 0.0 => {
                    a::GasSelection::DenserThan { g_cm3 }
                }
                Some(g_cm3) => bail!("--min-density {g_cm3}: must be a density >= 0 in g/cm^3"),
                None => a::GasSelection::All,
            };
            let rows = a::divergence(&snapshots, selection)?;
            let mut csv = String::from("time,mean,max,counted\n");
            for (t, s) in &rows {
                let (mean, max, counted) = s
                    .as_ref()
                    .map_or((f64::NAN, f64::NAN, 0), |s| (s.mean, s.max, s.counted));
                println!(
                    "t = {t:.5}: mean h|div B|/|B| = {mean:.4e}, max = {max:.4e} ({counted} \
                     particles with B)"
                );
                csv += &format!("{t},{mean:.8e},{max:.8e},{counted}\n");
            }
            if let Some(path) = output {
                write_csv(&path, &csv)?;
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The ranks of an MPI run (the `mpi` feature; docs/parallel.md): a run
/// started by `mpirun -np N` with N > 1 is distributed over its N
/// processes; one process alone runs as without MPI.
#[cfg(feature = "mpi")]
mod ranks {
    use sph_engine::parallel::Communicator;
    use std::sync::Arc;

    /// MPI for the process (kept alive for the run).
    pub fn start() -> Option<sph_mpi::Mpi> {
        sph_mpi::Mpi::initialize()
    }

    /// The world's communicator when there is more than one rank.
    pub fn world(mpi: &Option<sph_mpi::Mpi>) -> Option<Arc<dyn Communicator>> {
        let world = mpi.as_ref()?.world();
        (world.size() > 1).then(|| Arc::new(world) as Arc<dyn Communicator>)
    }
}

/// Without the `mpi` feature every run is one process.
#[cfg(not(feature = "mpi"))]
mod ranks {
    use sph_engine::parallel::Communicator;
    use std::sync::Arc;

    pub fn start() -> Option<()> {
        None
    }

    pub fn world(_: &Option<()>) -> Option<Arc<dyn Communicator>> {
        None
    }
}

fn main() -> ExitCode {
    match real_main() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("phantom-rs: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn real_main() -> Result<ExitCode> {
    match Cli::parse().command {
        Command::Setup {
            problem,
            resolution,
            output,
        } => {
            let Some(scene) = Scene::preset(&problem, resolution) else {
                bail!(
                    "unknown problem `{problem}`; expected one of: {}",
                    Scene::PRESETS.join(", ")
                );
            };
            // The preset's values are checked here, where they are chosen,
            // not later by `run`.
            scene.validate().map_err(|(key, why)| {
                let given = resolution.map_or(String::new(), |r| format!(" --resolution {r}"));
                anyhow::anyhow!("setup {problem}{given}: `{key}`: {why}")
            })?;
            phantom_rs::write_atomically(&output, &scene.to_commented_toml())?;
            eprintln!("wrote {}", output.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Convert { input, output, to } => {
            let from = phantom_rs::detect_format(&input)?;
            let to = match (to, from) {
                (Some(ToFormat::Hdf5), _) | (None, Format::Phantom) => Format::Hdf5,
                (Some(ToFormat::Phantom), _) | (None, Format::Hdf5) => Format::Phantom,
            };
            let output = output.unwrap_or_else(|| match to {
                Format::Hdf5 => PathBuf::from(format!("{}.h5", input.display())),
                Format::Phantom => input.with_extension(""),
            });
            let n = phantom_rs::convert(&input, &output, to)?;
            eprintln!("wrote {} ({n} particles)", output.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Run {
            scene,
            output_dir,
            threads,
            restart,
            log,
        } => {
            let parsed = read_scene(&scene)?;
            thread_pool(threads)?;
            let mpi = ranks::start();
            let options = RunOptions {
                output_dir: output_dir.clone(),
                log: log.options()?,
                stop: Some(install_signal_handlers()?),
                ranks: ranks::world(&mpi),
            };
            let summary = match restart {
                Some(file) => phantom_rs::resume_run(&file, Some(&parsed), &options)?,
                None => phantom_rs::run_scene(&parsed, &options)?,
            };
            Ok(report(&summary, &output_dir, reporting(&options)))
        }
        Command::Restart {
            file,
            output_dir,
            threads,
            end_time,
            log,
        } => {
            thread_pool(threads)?;
            let mpi = ranks::start();
            let options = RunOptions {
                output_dir: output_dir.clone(),
                log: log.options()?,
                stop: Some(install_signal_handlers()?),
                ranks: ranks::world(&mpi),
            };
            let scene = match end_time {
                None => None,
                Some(t) => {
                    let (meta, _) = sph_io::snapshot::read(&file)?;
                    let mut scene = Scene::parse(&meta.scene)
                        .map_err(|e| anyhow::anyhow!("{}: stored scene: {e}", file.display()))?;
                    scene.run.end_time = t;
                    scene
                        .validate()
                        .map_err(|(key, why)| anyhow::anyhow!("--end-time ({key}): {why}"))?;
                    Some(scene)
                }
            };
            let summary = phantom_rs::resume_run(&file, scene.as_ref(), &options)?;
            Ok(report(&summary, &output_dir, reporting(&options)))
        }
        Command::Analyse { what } => analyse(what),
        Command::Render {
            snapshot,
            field,
            project,
            slice,
            pixels,
            width,
            centre,
            output,
            threads,
        } => {
            use phantom_rs::analyse::RenderField;
            thread_pool(threads)?;
            let field = match field.as_str() {
                "density" => RenderField::Density,
                "speed" => RenderField::Speed,
                "vx" => RenderField::Velocity(0),
                "vy" => RenderField::Velocity(1),
                "vz" => RenderField::Velocity(2),
                "b" => RenderField::MagneticField,
                other => bail!("--field {other}: expected density, speed, vx, vy, vz or b"),
            };
            let axis = match project.as_str() {
                "x" => 0,
                "y" => 1,
                "z" => 2,
                other => bail!("--project {other}: expected x, y or z"),
            };
            let snap = phantom_rs::analyse::Snapshot::read(&snapshot)?;
            let centre = match centre.as_deref() {
                None => Vec3::ZERO,
                Some("sink") => snap
                    .heaviest_sink()
                    .map(|s| s.position)
                    .ok_or_else(|| anyhow!("--centre sink: {} has no sinks", snapshot.display()))?,
                Some(text) => {
                    let xyz: Vec<f64> = text
                        .split(',')
                        .map(|v| v.trim().parse::<f64>())
                        .collect::<std::result::Result<_, _>>()
                        .map_err(|e| anyhow!("--centre {text}: {e} (expected x,y,z or sink)"))?;
                    match xyz[..] {
                        [x, y, z] => Vec3::new(x, y, z),
                        _ => bail!("--centre {text}: expected three numbers x,y,z or sink"),
                    }
                }
            };
            let request = phantom_rs::analyse::RenderRequest {
                field,
                axis,
                pixels,
                slice_at: slice,
                window: width.map(|w| (centre, w)),
            };
            let png = phantom_rs::analyse::render(&snap, &request)?;
            write_png(&output, &png)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
