//! One case of the macro benchmark (`cargo xtask bench --macro` runs many,
//! each in its own process so that its peak memory and thread count are its
//! own): build the state, take warm-up steps, then time a fixed number of
//! steps and the writing of one snapshot, and print one line of `key=value`
//! results.
//!
//! ```text
//! macro-bench --state stirred|phantom --cells 32 --physics hydro|mhd|cleaning
//!             --loop auto|two-pass|single-loop --threads 2 --steps 10 [--warmup 2]
//!             [--timesteps global|individual] [--signal auto|own|pair]
//!             [--max-dt DT] [--advance T] [--variable b-over-rho|b|auto]
//! ```
//!
//! `--variable` is the magnetic variable MHD evolves (B/rho by default,
//! PHANTOM's; `b` lets `--loop auto` pick the single loop on global steps).
//!
//! With `--advance T` the timed part is the time to solution: advancing the
//! state by T of simulation time (whatever the steps), as PHANTOM's
//! "time to advance dt = 0.0025" in `../shared/PERFORMANCE_NOTES.md`; the
//! rate is then particle updates per second (N per global step, the active
//! particles per individual substep).

use phantom_rs_benchmarks::{
    phantom_turb32_particles, physics_set, sedov_blast, stirred_box_particles,
};
use sph_core::{Domain, Particles};
use sph_engine::{LoopChoice, LoopForm, MagneticVariableChoice, Simulation, Timesteps};
use sph_hydro::timestep::CourantSignal;
use sph_mhd::MhdParams;
use std::process::ExitCode;
use std::time::Instant;

struct Options {
    state: String,
    cells: usize,
    physics: String,
    loop_form: String,
    threads: usize,
    steps: u64,
    warmup: u64,
    timesteps: Timesteps,
    signal: CourantSignal,
    max_dt: Option<f64>,
    advance: Option<f64>,
    variable: MagneticVariableChoice,
}

fn parse(args: &[String]) -> Result<Options, String> {
    let mut o = Options {
        state: "stirred".into(),
        cells: 32,
        physics: "hydro".into(),
        loop_form: "auto".into(),
        threads: 2,
        steps: 10,
        warmup: 2,
        timesteps: Timesteps::Global,
        signal: CourantSignal::Auto,
        max_dt: None,
        advance: None,
        variable: MagneticVariableChoice::BOverRho,
    };
    let mut i = 0;
    while i < args.len() {
        let value = args
            .get(i + 1)
            .ok_or_else(|| format!("`{}` needs a value", args[i]))?;
        let number = |v: &str| {
            v.parse::<u64>()
                .map_err(|_| format!("`{}`: `{v}` is not a whole number", args[i]))
        };
        let time = |v: &str| match v.parse::<f64>() {
            Ok(t) if t.is_finite() && t > 0.0 => Ok(t),
            _ => Err(format!("`{}`: `{v}` is not a positive time", args[i])),
        };
        match args[i].as_str() {
            "--state" => o.state = value.clone(),
            "--cells" => o.cells = number(value)? as usize,
            "--physics" => o.physics = value.clone(),
            "--loop" => o.loop_form = value.clone(),
            "--threads" => o.threads = number(value)? as usize,
            "--steps" => o.steps = number(value)?,
            "--warmup" => o.warmup = number(value)?,
            "--timesteps" => {
                o.timesteps = match value.as_str() {
                    "global" => Timesteps::Global,
                    "individual" => Timesteps::Individual,
                    other => return Err(format!("`--timesteps {other}`: global or individual")),
                }
            }
            "--signal" => {
                o.signal = match value.as_str() {
                    "auto" => CourantSignal::Auto,
                    "own" => CourantSignal::Own,
                    "pair" => CourantSignal::Pair,
                    other => return Err(format!("`--signal {other}`: auto, own or pair")),
                }
            }
            "--max-dt" => o.max_dt = Some(time(value)?),
            "--advance" => o.advance = Some(time(value)?),
            "--variable" => {
                o.variable = match value.as_str() {
                    "auto" => MagneticVariableChoice::Auto,
                    "b-over-rho" => MagneticVariableChoice::BOverRho,
                    "b" => MagneticVariableChoice::B,
                    other => return Err(format!("`--variable {other}`: b-over-rho, b or auto")),
                }
            }
            other => return Err(format!("unknown option `{other}`")),
        }
        i += 2;
    }
    Ok(o)
}

/// Peak resident memory of this process in bytes (Linux `VmHWM`) since it
/// started or since the last [`reset_peak_memory`].
fn peak_memory() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Restart the `VmHWM` count at the present resident size (Linux: writing
/// 5 to `/proc/self/clear_refs`), so the stepping's peak is measured apart
/// from the set-up's. Returns false where the kernel refuses.
fn reset_peak_memory() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// FNV-1a over the bits of every position and velocity, in id order: equal
/// checksums mean bit-identical states (for determinism checks across
/// thread counts and before/after an optimisation).
fn state_checksum(particles: &Particles) -> u64 {
    let mut order: Vec<usize> = (0..particles.len()).collect();
    order.sort_by_key(|&i| particles.id[i]);
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for i in order {
        let (x, v) = (particles.position[i], particles.velocity[i]);
        for value in [x.x, x.y, x.z, v.x, v.y, v.z] {
            for byte in value.to_bits().to_le_bytes() {
                hash = (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    hash
}

/// Write one HDF5 snapshot of the state (the engine's output path: every
/// field of the registry the run has, uncompressed, written to a temporary
/// name and renamed) into the system's temporary directory, and return its
/// wall time and size; the file is removed afterwards. The I/O a run pays
/// per step is this time over its steps between snapshots.
fn time_snapshot(sim: &Simulation, kernel_radius: f64, hfact: f64) -> Result<(f64, u64), String> {
    let dir = std::env::temp_dir().join(format!("macro-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let path = sph_io::snapshot::snapshot_path(&dir, "bench", 0);
    let meta = sph_io::snapshot::SnapshotMeta {
        time: sim.time(),
        domain: *sim.domain(),
        kernel_radius,
        hfact,
        units: sph_core::units::CodeUnits::default(),
        scene: String::new(),
        sinks: sim.sinks().to_vec(),
    };
    let started = Instant::now();
    let written = sph_io::snapshot::write(&path, sim.particles(), &meta, false);
    let seconds = started.elapsed().as_secs_f64();
    let bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
    let _ = std::fs::remove_dir_all(&dir);
    written.map_err(|e| e.to_string())?;
    Ok((seconds, bytes))
}

fn run(o: &Options) -> Result<String, String> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(o.threads)
        .build_global()
        .map_err(|e| e.to_string())?;
    // The Sedov blast brings its own physics (adiabatic, conductivity on:
    // the two-pass form); the turbulence states take `--physics`.
    let (domain, particles, sedov_physics): (Domain, Particles, Option<_>) = match o.state.as_str()
    {
        "stirred" => {
            let (d, p) = stirred_box_particles(o.cells, 3.0);
            (d, p, None)
        }
        "phantom" => {
            let (d, p) = phantom_turb32_particles()
                    .ok_or("the PHANTOM fixture ../shared/fixtures/phantom/turb32_developed.dump is not beside the checkout")?;
            (d, p, None)
        }
        "sedov" => {
            if o.physics != "hydro" || o.loop_form == "single-loop" {
                return Err("the sedov state is hydro with the two-pass form".into());
            }
            let (d, p, physics) = sedov_blast(o.cells)?;
            (d, p, Some(physics))
        }
        other => return Err(format!("unknown state `{other}` (stirred, phantom, sedov)")),
    };
    let n = particles.len();
    let (mut physics, particles) = match sedov_physics {
        Some(physics) => (physics, particles),
        None => physics_set(&o.physics, &o.loop_form, particles)?,
    };
    physics.timestep.signal = o.signal;
    // Before the simulation is built, so that its first evaluation (the
    // first block's limits) already uses the signal speed `auto` picks
    // for these timesteps.
    physics.timesteps = o.timesteps;
    let loop_choice = match o.loop_form.as_str() {
        "two-pass" => LoopChoice::TwoPass,
        "single-loop" => LoopChoice::SingleLoop,
        _ => LoopChoice::Auto,
    };
    if let Some(mhd) = physics.mhd {
        let variable = physics.magnetic_variable_for(o.variable, loop_choice);
        physics.mhd = Some(MhdParams { variable, ..mhd });
    }
    // `auto` resolved again by the engine's own rule, now that it knows
    // the timesteps (individual ones need the two-pass form) and the
    // magnetic variable.
    if o.loop_form == "auto" {
        physics.loop_form = physics.loop_form_for(LoopChoice::Auto);
    }
    let form = physics.loop_form;
    let variable = physics.mhd.map_or("none", |m| m.variable.name());
    let (physics_kernel_radius, hfact) = (physics.kernel.radius(), physics.hfact);
    let built = Instant::now();
    let mut sim = Simulation::new(domain, particles, physics).map_err(|e| e.to_string())?;
    if let Some(dt) = o.max_dt {
        sim.set_max_dt(dt);
    }
    let setup_seconds = built.elapsed().as_secs_f64();
    // The set-up (building or reading the state, the first evaluation) has
    // its own peak; the stepping's is what a long run holds.
    let setup_peak = peak_memory().unwrap_or(0);
    let step_peak_measured = reset_peak_memory();
    for _ in 0..o.warmup {
        sim.step().map_err(|e| e.to_string())?;
    }
    while !sim.synchronised() {
        sim.step().map_err(|e| e.to_string())?;
    }
    sim.reset_timings();
    let (steps_before, updates_before, time_before) =
        (sim.steps(), sim.particle_updates(), sim.time());
    let started = Instant::now();
    let mut neighbours = 0.0;
    match o.advance {
        Some(span) => {
            let t_end = time_before + span;
            while !sim.reached(t_end) {
                neighbours = sim
                    .step_towards(t_end)
                    .map_err(|e| e.to_string())?
                    .neighbours_mean;
            }
        }
        None => {
            for _ in 0..o.steps {
                neighbours = sim.step().map_err(|e| e.to_string())?.neighbours_mean;
            }
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let steps = sim.steps() - steps_before;
    let updates = sim.particle_updates() - updates_before;
    let t = sim.timings();
    let per_step = |d: std::time::Duration| d.as_secs_f64() / steps.max(1) as f64;
    let step_peak = if step_peak_measured {
        peak_memory().unwrap_or(0)
    } else {
        0
    };
    let peak = setup_peak.max(peak_memory().unwrap_or(0));
    let checksum = state_checksum(sim.particles());
    let (io_seconds, snapshot_bytes) = time_snapshot(&sim, physics_kernel_radius, hfact)?;
    Ok(format!(
        "particles={n} threads={} steps={steps} loop={} variable={} timesteps={:?} advanced={:.6e} \
         updates={updates} wall_s={wall:.6} particle_steps_per_s={:.6e} \
         neighbours_s={:.6} density_s={:.6} force_s={:.6} single_loop_s={:.6} driving_s={:.6} \
         integration_s={:.6} neighbours_per_particle={neighbours:.2} peak_bytes={peak} \
         setup_peak_bytes={setup_peak} step_peak_bytes={step_peak} \
         particle_bytes={} setup_s={setup_seconds:.3} io_s={io_seconds:.6} \
         snapshot_bytes={snapshot_bytes} checksum={checksum:016x}",
        o.threads,
        match form {
            LoopForm::TwoPass => "two-pass",
            LoopForm::SingleLoop => "single-loop",
        },
        variable,
        o.timesteps,
        sim.time() - time_before,
        updates as f64 / wall,
        per_step(t.neighbours),
        per_step(t.density),
        per_step(t.force),
        per_step(t.single_loop),
        per_step(t.body_forces), // the driving is its only body force
        per_step(t.integration),
        sim.particles().heap_bytes(),
    ))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match parse(&args).and_then(|o| run(&o)) {
        Ok(line) => {
            println!("{line}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("macro-bench: {e}");
            ExitCode::FAILURE
        }
    }
}
