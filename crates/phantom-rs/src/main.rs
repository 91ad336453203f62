//! `phantom-rs`: set up and run SPH scenes.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use sph_io::Scene;
use std::path::PathBuf;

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
    /// Convert a PHANTOM dump into a phantom-rs HDF5 snapshot (GADGET layout).
    Convert {
        /// The PHANTOM dump.
        input: PathBuf,
        /// The HDF5 snapshot to write.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Run a scene to its end time, writing <name>.ev into the output directory.
    Run {
        /// The scene file.
        scene: PathBuf,
        /// Where output goes.
        #[arg(long, default_value = ".")]
        output_dir: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
}

fn main() -> std::process::ExitCode {
    match real_main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("phantom-rs: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn real_main() -> Result<()> {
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
            Ok(())
        }
        Command::Convert { input, output } => {
            let n = phantom_rs::convert_phantom_dump(&input, &output)?;
            eprintln!("wrote {} ({n} particles)", output.display());
            Ok(())
        }
        Command::Run {
            scene,
            output_dir,
            threads,
        } => {
            let text = std::fs::read_to_string(&scene)
                .with_context(|| format!("reading {}", scene.display()))?;
            let parsed =
                Scene::parse(&text).map_err(|e| anyhow::anyhow!("{}: {e}", scene.display()))?;
            if let Some(n) = threads {
                if n == 0 {
                    bail!("--threads must be at least 1");
                }
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build_global()
                    .context("starting the thread pool")?;
            }
            let options = phantom_rs::RunOptions {
                output_dir,
                progress: true,
            };
            let summary = phantom_rs::run_scene(&parsed, &options)?;
            eprintln!(
                "{}: t = {:.6} after {} steps of {} particles in {:.1} s ({:.3e} particle-steps/s); wrote {}",
                parsed.name,
                summary.time,
                summary.steps,
                summary.particles,
                summary.wall_seconds,
                summary.steps as f64 * summary.particles as f64 / summary.wall_seconds,
                summary.ev_path.display()
            );
            Ok(())
        }
    }
}
