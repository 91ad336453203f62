//! `phantom-rs`: set up and run SPH scenes.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use phantom_rs::{Format, RunEnd, RunOptions, RunSummary};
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
        /// sod | shock-tube | sedov | kelvin-helmholtz | uniform
        problem: String,
        /// Resolution (particles across the left half of a shock tube; lattice cells otherwise).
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
fn report(summary: &RunSummary, output_dir: &Path) -> ExitCode {
    let name = &summary.name;
    let rate =
        summary.steps_this_call as f64 * summary.particles as f64 / summary.wall_seconds.max(1e-9);
    eprintln!(
        "{name}: t = {:.6} after {} steps of {} particles ({} in {:.1} s, {rate:.3e} particle-steps/s); wrote {}",
        summary.time,
        summary.steps,
        summary.particles,
        summary.steps_this_call,
        summary.wall_seconds,
        summary.ev_path.display()
    );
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
        } => {
            let parsed = read_scene(&scene)?;
            thread_pool(threads)?;
            let options = RunOptions {
                output_dir: output_dir.clone(),
                progress: true,
                stop: Some(install_signal_handlers()?),
            };
            let summary = match restart {
                Some(file) => phantom_rs::resume_run(&file, Some(&parsed), &options)?,
                None => phantom_rs::run_scene(&parsed, &options)?,
            };
            Ok(report(&summary, &output_dir))
        }
        Command::Restart {
            file,
            output_dir,
            threads,
            end_time,
        } => {
            thread_pool(threads)?;
            let options = RunOptions {
                output_dir: output_dir.clone(),
                progress: true,
                stop: Some(install_signal_handlers()?),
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
            Ok(report(&summary, &output_dir))
        }
    }
}
