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

use anyhow::{Context, Result};
use sph_core::Vec3;
use sph_engine::{LoopForm, Physics, Simulation};
use sph_io::ev::EvWriter;
use sph_io::scene::{LatticeChoice, LoopChoice, Problem, Scene};
use sph_setup::{
    FluidState, InitialConditions, KelvinHelmholtz, LatticeKind, Sedov, ShockTube, Uniform,
};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    physics.loop_form = match p.loop_form {
        LoopChoice::Auto => LoopForm::preferred(physics.force.conductivity.is_some()),
        LoopChoice::TwoPass => LoopForm::TwoPass,
        LoopChoice::SingleLoop => LoopForm::SingleLoop,
    };
    physics
}

fn lattice(choice: LatticeChoice) -> LatticeKind {
    match choice {
        LatticeChoice::Cubic => LatticeKind::Cubic,
        LatticeChoice::ClosePacked => LatticeKind::ClosePacked,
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
    };
    let ic = match &scene.problem {
        Problem::Sod {
            resolution,
            transverse_spacings,
            lattice: l,
        } => ShockTube {
            transverse_spacings: *transverse_spacings,
            lattice: lattice(*l),
            hfact: p.hfact(),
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
            ..ShockTube::sod(*resolution, gamma, p.kernel)
        }
        .build(),
        Problem::Sedov {
            cells,
            energy,
            density,
            lattice: l,
        } => Sedov {
            energy: *energy,
            density: *density,
            lattice: lattice(*l),
            hfact: p.hfact(),
            ..Sedov::new(*cells, p.kernel)
        }
        .build(),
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
        Problem::Uniform {
            cells,
            density,
            velocity,
            internal_energy,
            lattice: l,
        } => Uniform {
            cells: *cells,
            lattice: lattice(*l),
            density: *density,
            velocity: Vec3::from_array(*velocity),
            internal_energy: p.eos.evolves_energy().then_some(*internal_energy),
            hfact: p.hfact(),
        }
        .build(),
    };
    ic.with_context(|| format!("setting up problem `{}`", scene.problem.type_name()))
}

/// How to run a scene.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Where the `.ev` file goes (created if missing).
    pub output_dir: PathBuf,
    /// Show a progress line on a terminal.
    pub progress: bool,
}

impl RunOptions {
    /// Write into `dir`, no progress line.
    pub fn quiet(dir: &Path) -> Self {
        Self {
            output_dir: dir.to_path_buf(),
            progress: false,
        }
    }
}

/// What a finished run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Steps taken.
    pub steps: u64,
    /// Final time.
    pub time: f64,
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// Particles.
    pub particles: usize,
    /// The `.ev` file written.
    pub ev_path: PathBuf,
    /// The snapshots written, in order.
    pub snapshots: Vec<PathBuf>,
}

/// A path for `<name>.ev` in `dir` that does not overwrite an earlier run's
/// file: `<name>.ev`, else `<name>_01.ev`, `<name>_02.ev`, ... (as PHANTOM
/// numbers its .ev files).
pub fn fresh_ev_path(dir: &Path, name: &str) -> PathBuf {
    let first = dir.join(format!("{name}.ev"));
    if !first.exists() {
        return first;
    }
    (1..)
        .map(|k| dir.join(format!("{name}_{k:02}.ev")))
        .find(|p| !p.exists())
        .expect("an unused file name")
}

/// Run a scene to its end time, writing `<name>.ev` as it goes. On a NaN or a
/// failed h solve the error names the particle, the step and the quantity,
/// and the `.ev` file holds every step up to it.
pub fn run_scene(scene: &Scene, options: &RunOptions) -> Result<RunSummary> {
    std::fs::create_dir_all(&options.output_dir)
        .with_context(|| format!("creating output directory {}", options.output_dir.display()))?;
    let ic = initial_conditions(scene)?;
    let physics = physics_from_scene(scene);
    let start = Instant::now();
    let mut sim =
        Simulation::new(ic.domain, ic.particles, physics).context("building the simulation")?;
    if let Some(dt) = scene.run.max_dt {
        sim.set_max_dt(dt);
    }
    let ev_path = fresh_ev_path(&options.output_dir, &scene.name);
    let mut ev = EvWriter::create(&ev_path, &sph_engine::Diagnostics::COLUMN_NAMES)
        .with_context(|| format!("creating {}", ev_path.display()))?;
    ev.write_row(&sim.diagnostics().columns())?;
    let t_end = scene.run.end_time;
    let show = options.progress && std::io::stderr().is_terminal();
    let mut last_shown = Instant::now();
    let mut io_error = None;
    // Output times: every snapshot_every, then the end time.
    let mut stops = Vec::new();
    if let Some(every) = scene.run.snapshot_every {
        let mut k = 1.0;
        while k * every < t_end * (1.0 - 1e-12) {
            stops.push(k * every);
            k += 1.0;
        }
    }
    stops.push(t_end);
    let scene_text = scene.to_commented_toml();
    let kernel_radius = scene.physics.kernel.radius();
    let mut snapshots = Vec::new();
    let mut write_snapshot = |sim: &Simulation| -> Result<()> {
        let path =
            sph_io::snapshot::snapshot_path(&options.output_dir, &scene.name, snapshots.len());
        let meta = sph_io::snapshot::SnapshotMeta {
            time: sim.time(),
            domain: *sim.domain(),
            kernel_radius,
            units: sph_core::units::CodeUnits::default(),
            scene: scene_text.clone(),
        };
        sph_io::snapshot::write(&path, sim.particles(), &meta, false)
            .with_context(|| format!("writing snapshot {}", path.display()))?;
        snapshots.push(path);
        Ok(())
    };
    let snapshotting = scene.run.snapshot_every.is_some();
    if snapshotting {
        write_snapshot(&sim)?;
    }
    let mut last = sim.diagnostics();
    for stop in stops {
        let result = sim.advance_to(stop, |d| {
            if d.step % scene.run.ev_every == 0
                && let Err(e) = ev.write_row(&d.columns())
            {
                io_error.get_or_insert(e);
            }
            if show && last_shown.elapsed().as_secs_f64() > 0.5 {
                last_shown = Instant::now();
                let elapsed = start.elapsed().as_secs_f64();
                let eta = if d.time > 0.0 {
                    elapsed * (t_end - d.time) / d.time
                } else {
                    f64::NAN
                };
                eprint!(
                    "\r  t = {:.5e} / {t_end:.3e}  step {:>7}  dt = {:.3e}  ETA {eta:>7.1} s   ",
                    d.time, d.step, d.dt
                );
            }
        });
        if let Some(e) = io_error.take() {
            return Err(e).with_context(|| format!("writing {}", ev_path.display()));
        }
        last = result.with_context(|| {
            format!(
                "run `{}` stopped; {} holds every step before the failure",
                scene.name,
                ev_path.display()
            )
        })?;
        if snapshotting {
            write_snapshot(&sim)?;
        }
    }
    if show {
        eprintln!();
    }
    if last.step % scene.run.ev_every != 0 {
        ev.write_row(&last.columns())?;
    }
    Ok(RunSummary {
        steps: sim.steps(),
        time: sim.time(),
        wall_seconds: start.elapsed().as_secs_f64(),
        particles: sim.particles().len(),
        ev_path,
        snapshots,
    })
}

/// Convert a PHANTOM dump to a phantom-rs HDF5 snapshot; returns the number
/// of particles. Densities follow from h as PHANTOM defines them,
/// rho = m (hfact/h)^3; the units come from the dump's udist, umass and
/// utime; the kernel is taken to be PHANTOM's default cubic M4 (the dump does
/// not record it), so `SmoothingLength` is 2h.
pub fn convert_phantom_dump(input: &Path, output: &Path) -> Result<usize> {
    let dump = sph_io::phantom::read(input)?;
    let (domain, mut particles) = dump
        .gas_particles()
        .map_err(|e| anyhow::anyhow!("{}: {e}", input.display()))?;
    let hfact = dump.header_real("hfact").unwrap_or(1.2);
    for i in 0..particles.len() {
        particles.density[i] = sph_hydro::density::density_from_h(
            particles.mass[i],
            particles.smoothing_length[i],
            hfact,
        );
    }
    let units = sph_core::units::CodeUnits {
        length_cm: dump.header_real("udist").unwrap_or(1.0),
        mass_g: dump.header_real("umass").unwrap_or(1.0),
        time_s: dump.header_real("utime").unwrap_or(1.0),
    };
    let meta = sph_io::snapshot::SnapshotMeta {
        time: dump.header_real("time").unwrap_or(0.0),
        domain,
        kernel_radius: sph_kernels::KernelChoice::CubicM4.radius(),
        units,
        scene: format!(
            "# converted from the PHANTOM dump {} ({})\n",
            input.display(),
            dump.file_id
        ),
    };
    sph_io::snapshot::write(output, &particles, &meta, false)?;
    Ok(particles.len())
}

/// Write `text` to `path` atomically: a temporary file in the same directory,
/// then a rename, so an existing file is never left half-written.
pub fn write_atomically(path: &Path, text: &str) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("out"),
        std::process::id()
    ));
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}
