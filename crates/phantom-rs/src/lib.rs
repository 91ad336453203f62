//! The phantom-rs driver as a library: turn a [`Scene`] into initial
//! conditions and [`Physics`], run it, and write the `.ev` time series.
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
use sph_core::Vec3;
use sph_engine::{LoopForm, Physics};
use sph_hydro::eos::EquationOfState;
use sph_io::scene::{LatticeChoice, LoopChoice, Problem, Scene};
use sph_setup::{
    AlfvenWave, Blast, FieldLoop, FluidState, InitialConditions, KelvinHelmholtz, LatticeKind,
    MhdRotor, OrszagTang, Sedov, ShockTube, TensileTest, Uniform, with_planar_potentials,
};
use std::path::Path;

/// The physics a scene names.
pub fn physics_from_scene(scene: &Scene) -> Physics {
    let p = &scene.physics;
    let mut physics = Physics::new(p.kernel, p.eos);
    physics.hfact = p.hfact();
    physics.h_tolerance = p.h_tolerance;
    physics.viscosity = p.viscosity;
    physics.force.beta = p.beta;
    physics.force.signal_speed = p.signal_speed;
    physics.force.conductivity = p.conductivity();
    physics.timestep = p.timestep;
    if let Some(section) = &scene.mhd {
        let (mhd, cleaning) = section.params();
        physics.mhd = Some(mhd);
        physics.cleaning = cleaning;
        // The rotor's uniform B_x is alpha_E = B_x y: a background gradient.
        physics.euler_potentials = section.euler_potentials().map(|mut e| {
            if matches!(scene.problem, Problem::MhdRotor { .. }) {
                e.background[0] = MhdRotor::potential_background();
            }
            e
        });
    }
    physics.driving = scene.driving;
    physics.external = scene.external;
    physics.loop_form = match p.loop_form {
        LoopChoice::Auto => {
            LoopForm::preferred(physics.force.conductivity.is_some() || physics.mhd.is_some())
        }
        LoopChoice::TwoPass => LoopForm::TwoPass,
        LoopChoice::SingleLoop => LoopForm::SingleLoop,
    };
    physics
}

fn lattice(choice: LatticeChoice) -> LatticeKind {
    match choice {
        LatticeChoice::Cubic => LatticeKind::Cubic,
        LatticeChoice::ClosePacked => LatticeKind::ClosePacked,
        LatticeChoice::Hexagonal => LatticeKind::Hexagonal,
    }
}

/// The initial conditions a scene describes.
pub fn initial_conditions(scene: &Scene) -> Result<InitialConditions> {
    let p = &scene.physics;
    let gamma = match p.eos {
        sph_hydro::eos::EquationOfState::Adiabatic { gamma } => gamma,
        sph_hydro::eos::EquationOfState::Isothermal { .. } => 1.0,
    };
    let side = |s: &sph_io::scene::SideState| FluidState {
        density: s.density,
        pressure: s.pressure,
        velocity: Vec3::from_array(s.velocity),
        magnetic_field: Vec3::from_array(s.magnetic_field),
    };
    // A zero field means no field: the arrays exist only with [mhd].
    let field = |b: &[f64; 3]| (*b != [0.0; 3]).then(|| Vec3::from_array(*b));
    let ic = match &scene.problem {
        Problem::Sod {
            resolution,
            transverse_spacings,
            lattice: l,
        } => ShockTube {
            transverse_spacings: *transverse_spacings,
            lattice: lattice(*l),
            hfact: p.hfact(),
            duration: scene.run.end_time,
            ..ShockTube::sod(*resolution, gamma, p.kernel)
        }
        .build(),
        Problem::ShockTube {
            resolution,
            left,
            right,
            transverse_spacings,
            lattice: l,
        } => ShockTube {
            left: side(left),
            right: side(right),
            transverse_spacings: *transverse_spacings,
            lattice: lattice(*l),
            hfact: p.hfact(),
            duration: scene.run.end_time,
            ..ShockTube::sod(*resolution, gamma, p.kernel)
        }
        .build(),
        Problem::Sedov {
            cells,
            energy,
            density,
            lattice: l,
            magnetic_field,
        } => Sedov {
            energy: *energy,
            density: *density,
            lattice: lattice(*l),
            hfact: p.hfact(),
            magnetic_field: field(magnetic_field),
            ..Sedov::new(*cells, p.kernel)
        }
        .build(),
        Problem::Blast {
            cells,
            density,
            pressure,
            blast_pressure,
            radius,
            magnetic_field,
            lattice: l,
        } => Blast {
            cells: *cells,
            lattice: lattice(*l),
            density: *density,
            pressure: *pressure,
            blast_pressure: *blast_pressure,
            radius: *radius,
            magnetic_field: field(magnetic_field),
            gamma,
            hfact: p.hfact(),
        }
        .build(),
        Problem::File { path } => {
            return from_file::initial_conditions_from_file(Path::new(path), scene);
        }
        Problem::KelvinHelmholtz {
            cells,
            thickness_cells,
            perturbation,
        } => KelvinHelmholtz {
            thickness_cells: *thickness_cells,
            perturbation: *perturbation,
            gamma,
            hfact: p.hfact(),
            ..KelvinHelmholtz::new(*cells, p.kernel)
        }
        .build(),
        Problem::BrioWu {
            resolution,
            transverse_spacings,
            lattice: l,
            smoothing,
        } => ShockTube {
            transverse_spacings: *transverse_spacings,
            lattice: lattice(*l),
            hfact: p.hfact(),
            smoothing: *smoothing,
            gamma,
            ..ShockTube::brio_wu(*resolution, p.kernel)
        }
        .build(),
        Problem::AlfvenWave {
            cells_per_wavelength,
            transverse_cells,
            amplitude,
            pressure,
        } => AlfvenWave {
            transverse_cells: *transverse_cells,
            amplitude: *amplitude,
            pressure: *pressure,
            gamma,
            ..AlfvenWave::new(*cells_per_wavelength, p.hfact())
        }
        .build(),
        Problem::TensileTest {
            cells,
            beta,
            jitter,
            seed,
        } => TensileTest {
            beta: *beta,
            jitter: *jitter,
            seed: *seed,
            gamma,
            ..TensileTest::new(*cells, p.hfact())
        }
        .build(),
        Problem::OrszagTang { cells, layers } => OrszagTang {
            cells: *cells,
            layers: *layers,
            gamma,
            hfact: p.hfact(),
        }
        .build(),
        Problem::MhdRotor { cells, layers } => MhdRotor {
            cells: *cells,
            layers: *layers,
            gamma,
            hfact: p.hfact(),
        }
        .build(),
        Problem::FieldLoop {
            cells,
            layers,
            jitter,
        } => FieldLoop {
            cells: *cells,
            layers: *layers,
            jitter: *jitter,
            hfact: p.hfact(),
            gamma,
        }
        .build(),
        Problem::Uniform {
            cells,
            density,
            velocity,
            internal_energy,
            lattice: l,
            magnetic_field,
        } => Uniform {
            cells: *cells,
            lattice: lattice(*l),
            density: *density,
            velocity: Vec3::from_array(*velocity),
            internal_energy: p.eos.evolves_energy().then_some(*internal_energy),
            hfact: p.hfact(),
            magnetic_field: field(magnetic_field),
        }
        .build(),
    };
    let ic = ic.with_context(|| format!("setting up problem `{}`", scene.problem.type_name()))?;
    // Euler potentials from the problem's planar vector potential (the scene
    // check has refused the mode for problems without one).
    let euler = scene
        .mhd
        .is_some_and(|m| m.divergence == sph_io::scene::DivergenceControl::EulerPotentials);
    Ok(match (&scene.problem, euler) {
        (Problem::OrszagTang { .. }, true) => {
            with_planar_potentials(ic, OrszagTang::vector_potential)
        }
        (Problem::FieldLoop { .. }, true) => {
            with_planar_potentials(ic, FieldLoop::vector_potential)
        }
        (Problem::MhdRotor { .. }, true) => with_planar_potentials(ic, |_| 0.0),
        _ => ic,
    })
}

pub mod analyse;
mod from_file;
pub mod log;
mod run;
pub use log::{LogFormat, LogOptions, PhaseTimes};
pub use run::{
    RunEnd, RunOptions, RunSummary, fresh_ev_path, restart_path, resume_run, run_scene,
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
/// rho = m (hfact/h)^3; the units come from udist, umass and utime; the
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
                units: sph_core::units::CodeUnits {
                    length_cm: dump.header_real("udist").unwrap_or(1.0),
                    mass_g: dump.header_real("umass").unwrap_or(1.0),
                    time_s: dump.header_real("utime").unwrap_or(1.0),
                },
                scene: format!(
                    "# converted from the PHANTOM dump {} ({})\n",
                    input.display(),
                    dump.file_id
                ),
            };
            sph_io::snapshot::write(output, &particles, &meta, false)?;
            Ok(particles.len())
        }
        (Format::Hdf5, Format::Phantom) => {
            let (meta, particles) = sph_io::snapshot::read(input)?;
            let eos = Scene::parse(&meta.scene).ok().map(|s| s.physics.eos);
            let header = dump_header(&meta, eos, particles.thermal().is_some());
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
/// without.
pub fn dump_header(
    meta: &sph_io::snapshot::SnapshotMeta,
    eos: Option<EquationOfState>,
    has_internal_energy: bool,
) -> sph_io::phantom::DumpHeader {
    let (gamma, isothermal_sound_speed) = match eos {
        Some(EquationOfState::Adiabatic { gamma }) => (gamma, None),
        Some(EquationOfState::Isothermal { sound_speed }) => (1.0, Some(sound_speed)),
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
    }
}

/// Write `text` to `path` atomically (temporary file, fsync, rename), so an
/// existing file is never left half-written.
pub fn write_atomically(path: &Path, text: &str) -> Result<()> {
    sph_io::atomic::write_bytes(path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}
