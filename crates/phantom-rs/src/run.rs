//! Running a scene: the step loop, the `.ev` file, snapshots, restart files
//! on a wall-clock cadence, and stopping cleanly on a signal.
//!
//! Output order after every step: the `.ev` row; a snapshot when an output
//! time is reached; a restart when the wall-clock cadence is due, when a stop
//! was requested, or at the end. A restart is therefore always written after
//! the snapshot of the time it holds, and a resumed run never repeats or
//! skips one.

use crate::initial_state;
use crate::log::{LogOptions, PhaseTimes, Progress, ProgressLog};
use anyhow::{Context, Result, anyhow, bail};
use sph_core::Particles;
use sph_engine::parallel::Communicator;
use sph_engine::{
    IntegratorState, LoopChoice, ScheduleState, Simulation, TimestepChoice, Timesteps,
};
use sph_io::Scene;
use sph_io::ev::EvWriter;
use sph_io::scene::Problem;
use sph_io::snapshot::{self, SnapshotMeta};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// How to run a scene.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Where the `.ev`, snapshot and restart files go (created if missing).
    pub output_dir: PathBuf,
    /// The progress log on stderr.
    pub log: LogOptions,
    /// A stop request: when it holds a non-zero value (the signal number, as
    /// the `phantom-rs` binary sets it on SIGINT/SIGTERM) the run finishes
    /// the current step, writes a restart and returns [`RunEnd::Stopped`].
    pub stop: Option<Arc<AtomicUsize>>,
    /// The ranks of a distributed run (`None`: this process alone). Every
    /// rank runs the same call; rank 0 writes the files (snapshots and
    /// restarts gathered from every rank) and the log.
    pub ranks: Option<Arc<dyn Communicator>>,
}

impl RunOptions {
    /// Write into `dir`, no log, no stop request, one process.
    pub fn quiet(dir: &Path) -> Self {
        Self {
            output_dir: dir.to_path_buf(),
            log: LogOptions::QUIET,
            stop: None,
            ranks: None,
        }
    }

    /// Whether this process writes the files and reports: the only one, or
    /// rank 0.
    pub fn writes(&self) -> bool {
        self.ranks.as_ref().is_none_or(|c| c.rank() == 0)
    }
}

/// `scene` as a distributed run takes it: its `auto` choices resolved to
/// those that run over ranks (global timesteps, the two-pass loop); an
/// explicit choice that does not is refused by the engine, naming its key.
fn for_ranks(scene: &Scene, ranks: Option<&Arc<dyn Communicator>>) -> Scene {
    let mut scene = scene.clone();
    if ranks.is_some() {
        if scene.run.timesteps == TimestepChoice::Auto {
            scene.run.timesteps = TimestepChoice::Global;
        }
        if scene.physics.loop_form == LoopChoice::Auto {
            scene.physics.loop_form = LoopChoice::TwoPass;
        }
    }
    scene
}

/// This rank's part of `particles` read by every rank: all of them on rank
/// 0, none elsewhere (the engine hands each rank its share).
fn first_rank_keeps(mut particles: Particles, ranks: Option<&Arc<dyn Communicator>>) -> Particles {
    if ranks.is_some_and(|c| c.rank() != 0) {
        particles.retain(&vec![false; particles.len()]);
    }
    particles
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// It reached the scene's end time.
    Finished,
    /// A stop was requested (the value of [`RunOptions::stop`], e.g. the
    /// signal number); the last restart continues it.
    Stopped(usize),
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// The scene's name.
    pub name: String,
    /// How it ended.
    pub end: RunEnd,
    /// Steps taken since the start of the run (restarts included).
    pub steps: u64,
    /// Steps taken by this call.
    pub steps_this_call: u64,
    /// Particles evaluated by this call's steps (N per global step, the
    /// active ones per individual substep).
    pub particle_updates: u64,
    /// Final time.
    pub time: f64,
    /// Wall-clock seconds of this call.
    pub wall_seconds: f64,
    /// Particles.
    pub particles: usize,
    /// The `.ev` file written.
    pub ev_path: PathBuf,
    /// The snapshots written by this call, in order.
    pub snapshots: Vec<PathBuf>,
    /// The restart files that remain (at most two, newest last).
    pub restarts: Vec<PathBuf>,
    /// This call's wall time by phase.
    pub phases: PhaseTimes,
    /// Each rank's share of a distributed run, in rank order (empty
    /// without ranks, and on every rank but 0).
    pub ranks: Vec<RankShare>,
}

/// One rank's share of a distributed run, at its end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RankShare {
    /// Its own particles at its last evaluation.
    pub own: u64,
    /// Ghosts received at the last evaluation.
    pub ghosts: u64,
    /// Bytes it sent per evaluation, on average (halo, records, migration).
    pub bytes_per_evaluation: f64,
    /// Its work at the last measurement (`sph_engine::parallel::particle_work`).
    pub work: u64,
    /// Wall seconds in its density and force passes during the run.
    pub pass_seconds: f64,
}

impl RankShare {
    /// Collective: every rank's share, on rank 0 (empty elsewhere).
    fn gather(sim: &Simulation, comm: &dyn Communicator, passes: f64) -> Vec<Self> {
        let Some(stats) = sim.parallel_stats() else {
            return Vec::new();
        };
        let per_evaluation = 8.0 * stats.words_sent as f64 / stats.evaluations.max(1) as f64;
        let local = [
            stats.own,
            stats.ghosts,
            per_evaluation.to_bits(),
            stats.work,
            passes.to_bits(),
        ];
        let all = sph_engine::parallel::all_gather(comm, &local);
        if comm.rank() != 0 {
            return Vec::new();
        }
        all.iter()
            .map(|w| Self {
                own: w[0],
                ghosts: w[1],
                bytes_per_evaluation: f64::from_bits(w[2]),
                work: w[3],
                pass_seconds: f64::from_bits(w[4]),
            })
            .collect()
    }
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

/// `<dir>/<name>_restart_NNNNN.h5`.
pub fn restart_path(dir: &Path, name: &str, index: u64) -> PathBuf {
    dir.join(format!("{name}_restart_{index:05}.h5"))
}

/// The driver's own state, saved in a restart beside the integrator's.
#[derive(Debug, Clone, Copy, Default)]
struct DriverState {
    /// Index of the next snapshot.
    next_snapshot: u64,
    /// Index of the next restart file.
    next_restart: u64,
}

impl DriverState {
    const SNAPSHOT: &'static str = "driver.next_snapshot";
    const RESTART: &'static str = "driver.next_restart";

    fn from_pairs(pairs: &[(String, f64)]) -> Result<Self, String> {
        let get = |name: &str| {
            pairs
                .iter()
                .find(|(k, _)| k == name)
                .map(|(_, v)| *v as u64)
                .ok_or_else(|| format!("the restart has no `{name}`"))
        };
        Ok(Self {
            next_snapshot: get(Self::SNAPSHOT)?,
            next_restart: get(Self::RESTART)?,
        })
    }
}

/// Run a scene from its initial conditions to its end time (or until a stop
/// request). On a NaN or a failed h solve the error names the particle, the
/// step and the quantity, and the `.ev` file holds every step up to it.
pub fn run_scene(scene: &Scene, options: &RunOptions) -> Result<RunSummary> {
    let ranks = options.ranks.as_ref();
    let scene = &for_ranks(scene, ranks);
    let (ic, sinks) = initial_state(scene)?;
    let mut sim = match ranks {
        None => Simulation::with_sinks(ic.domain, ic.particles, scene.physics(), sinks),
        Some(comm) => {
            if !sinks.is_empty() {
                bail!(
                    "sink particles over ranks are not implemented (the file brings {})",
                    sinks.len()
                );
            }
            let particles = first_rank_keeps(ic.particles, ranks);
            Simulation::new_distributed(ic.domain, particles, scene.physics(), Arc::clone(comm))
        }
    }
    .context("building the simulation")?;
    if let Some(dt) = scene.run.max_dt {
        sim.set_max_dt(dt);
    }
    drive(scene, sim, DriverState::default(), options)
}

/// Continue a run from a restart file. With `scene` given (`phantom-rs run
/// SCENE --restart FILE`), it must agree with the restart's own scene in
/// everything but the `[run]` section (end time and output cadence may
/// change); otherwise the restart's scene is used. The run goes on bit for
/// bit as if it had never stopped, with any thread count.
pub fn resume_run(
    restart: &Path,
    scene: Option<&Scene>,
    options: &RunOptions,
) -> Result<RunSummary> {
    // Over ranks each reads its share of the restart's files (file k on
    // rank k mod ranks, whatever the number of ranks that wrote them).
    let contents = match &options.ranks {
        None => snapshot::read_restart(restart)?,
        Some(comm) => {
            let (rank, size) = (comm.rank(), comm.size());
            snapshot::read_restart_parts(restart, |k| k % size == rank)?
        }
    };
    let snapshot::RestartContents {
        meta,
        particles,
        values: pairs,
        arrays,
    } = contents;
    let n = particles.len();
    let stored = Scene::parse(&meta.scene).map_err(|e| {
        anyhow!(
            "{}: the scene stored in /Parameters/scene_toml does not parse: {e}",
            restart.display()
        )
    })?;
    let scene = match scene {
        None => stored,
        Some(given) => {
            let differences = scene_differences(&stored, given);
            if !differences.is_empty() {
                bail!(
                    "{} was written by a different scene; these keys disagree (restart vs given):\n  {}\n\
                     only the [run] section may change on a restart",
                    restart.display(),
                    differences.join("\n  ")
                );
            }
            given.clone()
        }
    };
    let state = IntegratorState::from_pairs(&pairs)
        .and_then(|s| DriverState::from_pairs(&pairs).map(|d| (s, d)));
    let (integrator, driver) = state.map_err(|e| anyhow!("{}: {e}", restart.display()))?;
    let ranks = options.ranks.as_ref();
    let scene = for_ranks(&scene, ranks);
    let mut sim = match ranks {
        None => Simulation::resume(meta.domain, particles, scene.physics(), integrator),
        Some(comm) => Simulation::resume_distributed(
            meta.domain,
            particles,
            scene.physics(),
            integrator,
            Arc::clone(comm),
        ),
    }
    .with_context(|| format!("resuming from {}", restart.display()))?;
    sim.restore_sinks(meta.sinks)
        .with_context(|| format!("resuming from {}", restart.display()))?;
    // The individual timesteps' state, when the restart has it and the run
    // goes on with them (a switch to global steps needs none).
    let schedule = ScheduleState::from_arrays(&arrays, n)
        .map_err(|e| anyhow!("{}: {e}", restart.display()))?;
    if let (Some(state), Timesteps::Individual) = (schedule, sim.timesteps()) {
        sim.restore_schedule(state)
            .with_context(|| format!("resuming from {}", restart.display()))?;
    }
    if let Some(dt) = scene.run.max_dt {
        sim.set_max_dt(dt);
    }
    drive(&scene, sim, driver, options)
}

/// The keys (dotted paths) on which two scenes disagree outside `[run]`,
/// each as `key: a vs b`.
pub fn scene_differences(a: &Scene, b: &Scene) -> Vec<String> {
    fn walk(path: &str, a: Option<&toml::Value>, b: Option<&toml::Value>, out: &mut Vec<String>) {
        match (a, b) {
            (Some(toml::Value::Table(ta)), Some(toml::Value::Table(tb))) => {
                let mut keys: Vec<&String> = ta.keys().chain(tb.keys()).collect();
                keys.sort();
                keys.dedup();
                for key in keys {
                    let sub = if path.is_empty() {
                        key.clone()
                    } else {
                        format!("{path}.{key}")
                    };
                    if sub != "run" {
                        walk(&sub, ta.get(key), tb.get(key), out);
                    }
                }
            }
            (a, b) if a != b => {
                let show = |v: Option<&toml::Value>| v.map_or("(absent)".into(), |v| v.to_string());
                out.push(format!("{path}: {} vs {}", show(a), show(b)));
            }
            _ => {}
        }
    }
    let value = |s: &Scene| toml::Value::try_from(s).ok();
    let mut out = Vec::new();
    walk("", value(a).as_ref(), value(b).as_ref(), &mut out);
    out
}

/// The output times still ahead of `now`: every `snapshot_every`, then the
/// end time (lazily: a tiny cadence costs no memory).
fn output_times(scene: &Scene, now: f64) -> impl Iterator<Item = f64> + use<> {
    let t_end = scene.run.end_time;
    let every = scene.run.snapshot_every;
    let ahead = move |t: f64| now < t * (1.0 - 1e-12);
    (1u64..)
        .map_while(move |k| every.map(|e| k as f64 * e))
        .take_while(move |&t| t < t_end * (1.0 - 1e-12))
        .chain(std::iter::once(t_end))
        .filter(move |&t| ahead(t))
}

struct Outputs<'a> {
    /// The ranks of a distributed run (each writes its file of every
    /// snapshot and restart), or `None`.
    ranks: Option<&'a Arc<dyn Communicator>>,
    scene: &'a Scene,
    scene_text: String,
    dir: &'a Path,
    driver: DriverState,
    snapshots: Vec<PathBuf>,
    /// Wall time spent writing snapshots and restarts.
    busy: Duration,
}

impl Outputs<'_> {
    fn meta(&self, sim: &Simulation) -> SnapshotMeta {
        SnapshotMeta {
            time: sim.time(),
            domain: *sim.domain(),
            kernel_radius: self.scene.physics.kernel.radius(),
            hfact: self.scene.physics.hfact(),
            units: self.scene.code_units(),
            scene: self.scene_text.clone(),
            sinks: sim.sinks().to_vec(),
        }
    }

    /// Write snapshot number `next_snapshot` in the scene's format(s).
    fn snapshot(&mut self, sim: &Simulation) -> Result<()> {
        let started = Instant::now();
        let run = &self.scene.run;
        let path = snapshot::snapshot_path(
            self.dir,
            &self.scene.name,
            self.driver.next_snapshot as usize,
        );
        let meta = self.meta(sim);
        if run.snapshot_format.hdf5() {
            match self.part(sim) {
                None => snapshot::write(&path, sim.particles(), &meta, run.compress)
                    .with_context(|| format!("writing snapshot {}", path.display()))?,
                Some(part) => {
                    let mine = snapshot::part_path(&path, part.index);
                    snapshot::write_part(&mine, sim.particles(), &meta, run.compress, part)
                        .with_context(|| format!("writing snapshot {}", mine.display()))?;
                }
            }
            self.snapshots.push(self.first_file(&path));
        }
        // A PHANTOM dump is one file: over ranks, gathered on rank 0.
        let gathered = match run.snapshot_format.phantom() {
            true => gather(sim)?,
            false => None,
        };
        if let Some(particles) = gathered.as_ref().map(|g| g.as_ref()) {
            // PHANTOM names its dumps <name>_NNNNN, without an extension.
            let dump = path.with_extension("");
            let header = crate::dump_header(&meta, Some(self.scene), particles.thermal().is_some());
            sph_io::phantom::write(&dump, particles, &header)
                .with_context(|| format!("writing PHANTOM dump {}", dump.display()))?;
            self.snapshots.push(dump);
        }
        self.driver.next_snapshot += 1;
        self.busy += started.elapsed();
        Ok(())
    }

    /// Write the next restart file, then remove the one two before it, so
    /// the last two are kept (the older is a fallback should the newer be
    /// damaged after the fact).
    fn restart(&mut self, sim: &Simulation) -> Result<PathBuf> {
        let started = Instant::now();
        let index = self.driver.next_restart;
        let path = restart_path(self.dir, &self.scene.name, index);
        let after = DriverState {
            next_restart: index + 1,
            ..self.driver
        };
        let mut pairs = sim.integrator_state().to_pairs();
        pairs.push((DriverState::SNAPSHOT, after.next_snapshot as f64));
        pairs.push((DriverState::RESTART, after.next_restart as f64));
        let arrays = sim
            .schedule_state()
            .map(|s| s.to_arrays())
            .unwrap_or_default();
        let state = snapshot::RestartState {
            values: &pairs,
            arrays: &arrays,
        };
        let meta = self.meta(sim);
        match self.part(sim) {
            None => snapshot::write_restart(&path, sim.particles(), &meta, &state)
                .with_context(|| format!("writing restart {}", path.display()))?,
            Some(part) => {
                let mine = snapshot::part_path(&path, part.index);
                snapshot::write_restart_part(&mine, sim.particles(), &meta, &state, part)
                    .with_context(|| format!("writing restart {}", mine.display()))?;
            }
        }
        self.driver = after;
        if let Some(old) = index.checked_sub(2) {
            let old = restart_path(self.dir, &self.scene.name, old);
            for file in self.own_files(&old) {
                if file.exists() {
                    std::fs::remove_file(&file)
                        .with_context(|| format!("removing the old restart {}", file.display()))?;
                }
            }
        }
        self.busy += started.elapsed();
        Ok(self.first_file(&path))
    }

    fn kept_restarts(&self) -> Vec<PathBuf> {
        let next = self.driver.next_restart;
        (next.saturating_sub(2)..next)
            .map(|k| self.first_file(&restart_path(self.dir, &self.scene.name, k)))
            .filter(|p| p.exists())
            .collect()
    }

    /// This rank's file of a snapshot over ranks (collective: the total
    /// count); `None` without ranks.
    fn part(&self, sim: &Simulation) -> Option<snapshot::FilePart> {
        let comm = self.ranks?;
        Some(snapshot::FilePart {
            index: comm.rank(),
            files: comm.size(),
            total_particles: sim.total_particles(),
        })
    }

    /// The file that names a snapshot written at `path`: itself, or file 0
    /// of a multi-file one (what yt and `phantom-rs restart` open).
    fn first_file(&self, path: &Path) -> PathBuf {
        match self.ranks {
            None => path.to_path_buf(),
            Some(_) => snapshot::part_path(path, 0),
        }
    }

    /// The files of the restart at `path` this process removes: the one
    /// file; over ranks, this rank's (rank, rank + ranks, ...: a restart
    /// written by more ranks leaves none behind).
    fn own_files(&self, path: &Path) -> Vec<PathBuf> {
        match self.ranks {
            None => vec![path.to_path_buf()],
            Some(comm) => {
                let (rank, size) = (comm.rank(), comm.size());
                (0..)
                    .map(|k| rank + k * size)
                    .map(|index| snapshot::part_path(path, index))
                    .take_while(|p| p.exists())
                    .collect()
            }
        }
    }
}

/// The particles to write: this process's own (no copy) without ranks;
/// over ranks every rank's, gathered on rank 0 in id order (`None` on the
/// other ranks). Collective over ranks.
fn gather(sim: &Simulation) -> Result<Option<std::borrow::Cow<'_, Particles>>> {
    if sim.parallel_stats().is_none() {
        return Ok(Some(std::borrow::Cow::Borrowed(sim.particles())));
    }
    let gathered = sim.gather_particles().context("gathering the particles")?;
    Ok(gathered.map(std::borrow::Cow::Owned))
}

/// Collective over ranks: whether any rank says `flag` (a stop signal or a
/// due restart seen by one rank is acted on by all, at the same step).
fn any_rank(options: &RunOptions, flag: usize) -> usize {
    match &options.ranks {
        None => flag,
        Some(comm) => {
            let mut value = [flag as f64];
            sph_engine::parallel::max_over_ranks(&**comm, &mut value);
            value[0] as usize
        }
    }
}

fn drive(
    scene: &Scene,
    mut sim: Simulation,
    driver: DriverState,
    options: &RunOptions,
) -> Result<RunSummary> {
    let dir = options.output_dir.as_path();
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating output directory {}", dir.display()))?;
    let start = Instant::now();
    let fresh = sim.steps() == 0 && driver.next_snapshot == 0 && driver.next_restart == 0;
    let writes = options.writes();
    let ev_path = fresh_ev_path(dir, &scene.name);
    let columns = sim.diagnostics().column_names();
    let mut ev = EvFile(
        writes
            .then(|| EvWriter::create(&ev_path, &columns))
            .transpose()
            .with_context(|| format!("creating {}", ev_path.display()))?,
    );
    let ev_context = || format!("writing {}", ev_path.display());
    if fresh {
        ev.write_row(&sim.diagnostics().columns())
            .with_context(ev_context)?;
    }
    let mut out = Outputs {
        ranks: options.ranks.as_ref(),
        scene,
        scene_text: scene.to_commented_toml(),
        dir,
        driver,
        snapshots: Vec::new(),
        busy: Duration::ZERO,
    };
    let snapshotting = scene.run.snapshot_every.is_some();
    if snapshotting && fresh {
        out.snapshot(&sim)?;
    }
    let t_start = sim.time();
    let t_end = scene.run.end_time;
    let steps_before = sim.steps();
    let restart_every = scene.run.restart_every_minutes * 60.0;
    let quiet = LogOptions::QUIET;
    let mut log = ProgressLog::new(
        if writes { &options.log } else { &quiet },
        scene.run.progress_every,
    );
    let mut ev_time = Duration::ZERO;
    let timings_before = sim.timings();
    let mut last_restart = Instant::now();
    let mut last = sim.diagnostics();
    let stop_requested = || {
        options
            .stop
            .as_ref()
            .map_or(0, |s| s.load(Ordering::SeqCst))
    };
    let mut end = RunEnd::Finished;
    let updates_before = sim.particle_updates();
    // With individual timesteps the state is consistent (every particle at
    // the same time) only where the bins synchronise: the .ev rows, the
    // restarts and a stop on a signal wait for those points.
    let mut steps_since_row = 0u64;
    'outputs: for stop in output_times(scene, sim.time()) {
        while !sim.reached(stop) {
            last = sim.step_towards(stop).map_err(|e| {
                let remedy = remedy(&scene.problem, &e)
                    .map(|r| format!(" ({r})"))
                    .unwrap_or_default();
                anyhow::Error::new(e).context(format!(
                    "run `{}` stopped{remedy}; {} holds every step before the failure",
                    scene.name,
                    ev_path.display()
                ))
            })?;
            steps_since_row += 1;
            let synchronised = sim.synchronised();
            let row_due = match sim.timesteps() {
                Timesteps::Global => last.step.is_multiple_of(scene.run.ev_every),
                Timesteps::Individual => synchronised && steps_since_row >= scene.run.ev_every,
            };
            if row_due {
                let started = Instant::now();
                ev.write_row(&last.columns()).with_context(ev_context)?;
                ev_time += started.elapsed();
                steps_since_row = 0;
            }
            if sim.reached(stop) && snapshotting {
                out.snapshot(&sim)?;
            }
            let signal = any_rank(options, stop_requested());
            if signal != 0 && synchronised {
                end = RunEnd::Stopped(signal);
                break 'outputs;
            }
            let restart_due = any_rank(
                options,
                usize::from(last_restart.elapsed().as_secs_f64() >= restart_every),
            );
            if synchronised && restart_due != 0 && !sim.reached(t_end) {
                out.restart(&sim)?;
                last_restart = Instant::now();
            }
            if log.due() {
                let elapsed = start.elapsed().as_secs_f64();
                let done = (last.time - t_start) / (t_end - t_start);
                log.write(&Progress {
                    time: last.time,
                    end_time: t_end,
                    step: last.step,
                    dt: last.dt,
                    particle_steps_per_second: (sim.particle_updates() - updates_before) as f64
                        / elapsed.max(1e-9),
                    bins: sim.bin_occupancy().map(|(bins, _)| bins),
                    elapsed_seconds: elapsed,
                    eta_seconds: elapsed * (1.0 - done) / done.max(1e-300),
                });
            }
        }
    }
    log.finish();
    if steps_since_row > 0 {
        ev.write_row(&last.columns()).with_context(ev_context)?;
    }
    // PHANTOM always dumps its last state; with a cadence the end time is
    // already one of the output times.
    if end == RunEnd::Finished && scene.run.final_snapshot && !snapshotting {
        out.snapshot(&sim)?;
    }
    out.restart(&sim)?;
    let steps = sim.timings().since(&timings_before);
    let ranks = match &options.ranks {
        None => Vec::new(),
        Some(comm) => {
            let passes = (steps.density + steps.force).as_secs_f64();
            RankShare::gather(&sim, &**comm, passes)
        }
    };
    Ok(RunSummary {
        ranks,
        name: scene.name.clone(),
        end,
        steps: sim.steps(),
        steps_this_call: sim.steps() - steps_before,
        particle_updates: sim.particle_updates() - updates_before,
        time: sim.time(),
        wall_seconds: start.elapsed().as_secs_f64(),
        particles: sim.total_particles() as usize,
        ev_path,
        restarts: out.kept_restarts(),
        phases: PhaseTimes {
            steps,
            output: ev_time + out.busy,
            wall: start.elapsed(),
        },
        snapshots: out.snapshots,
    })
}

/// The `.ev` file, on the process that writes it (`None` elsewhere).
struct EvFile(Option<EvWriter>);

impl EvFile {
    fn write_row(&mut self, values: &[f64]) -> std::io::Result<()> {
        match &mut self.0 {
            Some(ev) => ev.write_row(values),
            None => Ok(()),
        }
    }
}

/// What the user can change in the scene when the engine stops for a reason
/// that a set-up key controls.
fn remedy(problem: &Problem, error: &sph_engine::EngineError) -> Option<String> {
    let sph_engine::EngineError::BoxTooSmall { axis, .. } = error else {
        return None;
    };
    Some(match problem.transverse_spacings() {
        Some(spacings) => {
            format!("raise `transverse_spacings` in [problem] above {spacings} for a thicker slab")
        }
        None => format!("the problem's box must be larger along {axis}, or its resolution finer"),
    })
}
