//! The phantom-rs driver as a library: turn a [`Scene`] into initial
//! conditions and [`Physics`](sph_engine::Physics) (`Scene::physics`), run
//! it, and write the `.ev` time series.
//! The `phantom-rs` binary is a thin command-line layer over this.
//!
//! ```
//! use sph_io::Scene;
//! let mut scene = Scene::preset("uniform", Some(8)).unwrap();
//! scene.run.end_time = 1e-3;
//! let dir = std::env::temp_dir().join(format!("phantom-rs-doc-{}", std::process::id()));
//! let summary = phantom_rs::run_scene(&scene, &phantom_rs::RunOptions::quiet(&dir)).unwrap();
//! assert!(summary.steps > 0 && summary.ev_path.exists());
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

use anyhow::{Context, Result, anyhow, bail};
use sph_hydro::eos::EquationOfState;
use sph_io::scene::{DivergenceControl, Problem, Scene};
use sph_setup::{InitialConditions, with_planar_potentials};
use std::path::Path;

/// The gas a scene starts from: [`initial_state`] without its sinks.
pub fn initial_conditions(scene: &Scene) -> Result<InitialConditions> {
    initial_state(scene).map(|(ic, _)| ic)
}

/// The initial conditions a scene describes and the sink particles it
/// starts with: the problem's builder (no sinks), or the file it names
/// (with the file's sinks), with the Euler potentials of the problem's
/// planar vector potential when the scene evolves them.
pub fn initial_state(scene: &Scene) -> Result<(InitialConditions, Vec<sph_core::Sink>)> {
    if let Problem::File { path } = &scene.problem {
        return from_file::initial_conditions_from_file(Path::new(path), scene);
    }
    let ic = scene
        .problem
        .build(&scene.setup_physics())
        .with_context(|| format!("setting up problem `{}`", scene.problem.type_name()))?;
    let euler = scene
        .mhd
        .is_some_and(|m| m.divergence == DivergenceControl::EulerPotentials);
    // The scene check has refused the mode for problems without a potential.
    let ic = match scene.problem.planar_potential().filter(|_| euler) {
        Some(potential) => with_planar_potentials(ic, potential.a_z),
        None => ic,
    };
    Ok((ic, Vec::new()))
}

pub mod analyse;
mod from_file;
pub mod log;
mod run;
pub use log::{LogFormat, LogOptions, PhaseTimes};
pub use run::{
    RankShare, RunEnd, RunOptions, RunSummary, fresh_ev_path, restart_path, resume_run, run_scene,
    scene_differences,
};

/// A file format `phantom-rs convert` reads and writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// phantom-rs HDF5 snapshot (GADGET layout).
    Hdf5,
    /// PHANTOM's native dump.
    Phantom,
}

/// The format of an existing file, from its first bytes.
pub fn detect_format(path: &Path) -> Result<Format> {
    use std::io::Read;
    let mut head = [0u8; 8];
    let mut file =
        std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let n = file
        .read(&mut head)
        .with_context(|| format!("reading {}", path.display()))?;
    if n == 8 && head == *b"\x89HDF\r\n\x1a\n" {
        Ok(Format::Hdf5)
    } else if n >= 8 && i32::from_le_bytes([head[4], head[5], head[6], head[7]]) == 60769 {
        Ok(Format::Phantom)
    } else {
        bail!(
            "{}: neither an HDF5 snapshot nor a PHANTOM dump",
            path.display()
        )
    }
}

/// Convert between a PHANTOM dump and a phantom-rs HDF5 snapshot (the input
/// format is detected); returns the number of particles.
///
/// PHANTOM to HDF5: densities follow from h as PHANTOM defines them,
/// rho = m (hfact/h)^3; the units come from udist, umass and utime
/// (`PhantomDump::units`: G = 1 by PHANTOM's G is G = 1 here); the
/// kernel is taken to be PHANTOM's default cubic M4 (the dump does not record
/// it), so `SmoothingLength` is 2h.
///
/// HDF5 to PHANTOM: the equation of state comes from the scene stored in the
/// snapshot (adiabatic gamma = 5/3 when it has none and carries u,
/// isothermal c_s = 1 otherwise); h is stored as `real*4`, as PHANTOM does.
pub fn convert(input: &Path, output: &Path, to: Format) -> Result<usize> {
    match (detect_format(input)?, to) {
        (Format::Phantom, Format::Hdf5) => {
            let dump = sph_io::phantom::read(input)?;
            let (domain, particles) = dump
                .gas_particles()
                .map_err(|e| anyhow!("{}: {e}", input.display()))?;
            let meta = sph_io::snapshot::SnapshotMeta {
                time: dump.header_real("time").unwrap_or(0.0),
                domain,
                kernel_radius: sph_kernels::KernelChoice::CubicM4.radius(),
                hfact: dump.header_real("hfact").unwrap_or(1.2),
                units: dump.units(),
                scene: format!(
                    "# converted from the PHANTOM dump {} ({})\n",
                    input.display(),
                    dump.file_id
                ),
                sinks: dump
                    .sinks()
                    .map_err(|e| anyhow!("{}: {e}", input.display()))?,
            };
            sph_io::snapshot::write(output, &particles, &meta, false)?;
            Ok(particles.len())
        }
        (Format::Hdf5, Format::Phantom) => {
            let (meta, particles) = sph_io::snapshot::read(input)?;
            let scene = Scene::parse(&meta.scene).ok();
            let header = dump_header(&meta, scene.as_ref(), particles.thermal().is_some());
            sph_io::phantom::write(output, &particles, &header)?;
            Ok(particles.len())
        }
        (from, to) => bail!(
            "{} is already in the {from:?} format (asked to convert it to {to:?})",
            input.display()
        ),
    }
}

/// The PHANTOM dump header for a snapshot: the equation of state from the
/// scene when known, else adiabatic gamma = 5/3 with u, isothermal c_s = 1
/// without; the snapshot's sinks, with the scene's sink softening.
pub fn dump_header(
    meta: &sph_io::snapshot::SnapshotMeta,
    scene: Option<&Scene>,
    has_internal_energy: bool,
) -> sph_io::phantom::DumpHeader {
    let (gamma, isothermal_sound_speed) = match scene.map(|s| s.physics.eos) {
        Some(EquationOfState::Adiabatic { gamma }) => (gamma, None),
        Some(EquationOfState::Isothermal { sound_speed }) => (1.0, Some(sound_speed)),
        // PHANTOM's dumps of ieos = 8 carry its low-density sound speed too.
        Some(EquationOfState::Barotropic { sound_speed, .. }) => (1.0, Some(sound_speed)),
        None if has_internal_energy => (5.0 / 3.0, None),
        None => (1.0, Some(1.0)),
    };
    sph_io::phantom::DumpHeader {
        time: meta.time,
        domain: meta.domain,
        hfact: meta.hfact,
        gamma,
        isothermal_sound_speed,
        units: meta.units,
        sinks: meta.sinks.clone(),
        sink_softening: scene
            .and_then(|s| s.sinks)
            .map_or(0.0, |sinks| sinks.softening),
    }
}

/// Write `text` to `path` atomically (temporary file, fsync, rename), so an
/// existing file is never left half-written.
pub fn write_atomically(path: &Path, text: &str) -> Result<()> {
    sph_io::atomic::write_bytes(path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}
