//! The run's log on stderr, for a terminal and for a batch job.
//!
//! On a terminal a progress line is redrawn in place twice a second. When
//! stderr is a file (a batch job, as on every cluster) a full line is
//! printed every [`LogOptions::every_seconds`] instead, so that a long run is
//! never silent; `--log-format json` prints the same records as one JSON
//! object per line for scripts, and `--quiet` prints nothing but errors. At
//! the end of a run the wall time is split by phase with percentages
//! ([`PhaseTimes`]), as PHANTOM prints its timing summary.

use sph_engine::StepTimings;
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// How progress records are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LogFormat {
    /// Lines for people: redrawn in place on a terminal, appended otherwise.
    #[default]
    Human,
    /// One JSON object per line (`{"event": "progress", ...}`), terminal or not.
    Json,
    /// Nothing but errors.
    Quiet,
}

/// The log of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogOptions {
    /// What is written.
    pub format: LogFormat,
    /// Wall-clock seconds between progress lines when stderr is not a
    /// terminal (and between JSON records); `None`: the scene's
    /// `[run] progress_every`.
    pub every_seconds: Option<f64>,
}

impl LogOptions {
    /// No log at all.
    pub const QUIET: Self = Self {
        format: LogFormat::Quiet,
        every_seconds: None,
    };
}

/// One progress record: where the run is and how fast it goes.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Simulation time reached.
    pub time: f64,
    /// The run's end time.
    pub end_time: f64,
    /// Steps taken (since the start of the run, restarts included).
    pub step: u64,
    /// The last timestep.
    pub dt: f64,
    /// Particle updates (every particle per global step, the active ones
    /// per individual substep) per wall-clock second of this call so far
    /// (the JSON record keeps the name `particle_steps_per_second`).
    pub particle_steps_per_second: f64,
    /// Wall-clock seconds of this call so far.
    pub elapsed_seconds: f64,
    /// Wall-clock seconds left at the mean rate in simulation time so far.
    pub eta_seconds: f64,
    /// With individual timesteps: particles per bin (bin 0: the block).
    pub bins: Option<Vec<u64>>,
}

impl Progress {
    /// The record as a line for people.
    pub fn human(&self) -> String {
        let done = 100.0 * self.time / self.end_time;
        format!(
            "t = {:.5e} / {:.3e} ({done:.1}%)  step {}  dt = {:.3e}  {:.3e} particle updates/s  \
             elapsed {:.0} s  ETA {:.0} s",
            self.time,
            self.end_time,
            self.step,
            self.dt,
            self.particle_steps_per_second,
            self.elapsed_seconds,
            self.eta_seconds
        ) + &self
            .bins
            .as_ref()
            .map(|b| format!("  bins {b:?}"))
            .unwrap_or_default()
    }

    /// The record as one JSON object.
    pub fn json(&self) -> String {
        format!(
            "{{\"event\":\"progress\",\"time\":{},\"end_time\":{},\"step\":{},\"dt\":{},\
             \"particle_steps_per_second\":{},\"elapsed_s\":{},\"eta_s\":{}{}}}",
            json_number(self.time),
            json_number(self.end_time),
            self.step,
            json_number(self.dt),
            json_number(self.particle_steps_per_second),
            json_number(self.elapsed_seconds),
            json_number(self.eta_seconds),
            self.bins
                .as_ref()
                .map(|b| format!(",\"bins\":{b:?}"))
                .unwrap_or_default()
        )
    }
}

/// JSON has no NaN or infinity: those become `null`.
fn json_number(x: f64) -> String {
    if x.is_finite() {
        format!("{x:e}")
    } else {
        "null".into()
    }
}

/// Writes the progress records of one run at the log's cadence.
pub(crate) struct ProgressLog {
    format: LogFormat,
    terminal: bool,
    every: Duration,
    last: Option<Instant>,
    drawn: bool,
}

impl ProgressLog {
    /// Redraw interval of the in-place line on a terminal.
    const TERMINAL_REDRAW: Duration = Duration::from_millis(500);

    pub(crate) fn new(options: &LogOptions, scene_every_seconds: f64) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let seconds = options.every_seconds.unwrap_or(scene_every_seconds);
        let every = match (options.format, terminal) {
            (LogFormat::Human, true) => Self::TERMINAL_REDRAW,
            _ => Duration::from_secs_f64(seconds.max(0.0)),
        };
        Self {
            format: options.format,
            terminal,
            every,
            // The first record comes one interval after the start.
            last: Some(Instant::now()),
            drawn: false,
        }
    }

    /// Whether a record is due now (cheap: one clock read).
    pub(crate) fn due(&self) -> bool {
        self.format != LogFormat::Quiet && self.last.is_none_or(|t| t.elapsed() >= self.every)
    }

    /// Write a record (call when [`Self::due`]).
    pub(crate) fn write(&mut self, progress: &Progress) {
        self.last = Some(Instant::now());
        let mut err = std::io::stderr().lock();
        // A log that cannot be written must not stop the run.
        let _ = match (self.format, self.terminal) {
            (LogFormat::Quiet, _) => Ok(()),
            (LogFormat::Json, _) => writeln!(err, "{}", progress.json()),
            (LogFormat::Human, true) => {
                self.drawn = true;
                write!(err, "\r  {}   ", progress.human())
            }
            (LogFormat::Human, false) => writeln!(err, "progress: {}", progress.human()),
        };
    }

    /// End an in-place line, if one was drawn.
    pub(crate) fn finish(&self) {
        if self.drawn {
            eprintln!();
        }
    }
}

/// Wall time of one run call split by phase.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhaseTimes {
    /// The engine's phases (grid, density, force, single loop, body forces,
    /// integration) over this call's steps.
    pub steps: StepTimings,
    /// Writing the `.ev` rows, snapshots and restart files.
    pub output: Duration,
    /// The run loop's wall time, from the first output to the last
    /// restart (building the initial conditions and the first evaluation
    /// come before it and are not counted).
    pub wall: Duration,
}

impl PhaseTimes {
    /// `(phase, seconds)` in PHANTOM's order; the last is what no phase
    /// holds (diagnostics, the log, the driver's own work).
    pub fn rows(&self) -> Vec<(&'static str, f64)> {
        let s = &self.steps;
        let mut rows = vec![("grid", s.neighbours)];
        if s.single_loop > Duration::ZERO {
            rows.push(("density + force (single loop)", s.single_loop));
        }
        if s.density > Duration::ZERO || s.single_loop == Duration::ZERO {
            rows.push(("density", s.density));
            rows.push(("force", s.force));
        }
        if s.body_forces > Duration::ZERO {
            rows.push(("body forces", s.body_forces));
        }
        if s.gravity > Duration::ZERO {
            rows.push(("self-gravity", s.gravity));
        }
        rows.push(("integration", s.integration));
        rows.push(("I/O", self.output));
        let timed: Duration = rows.iter().map(|(_, d)| *d).sum();
        rows.push(("other", self.wall.saturating_sub(timed)));
        rows.into_iter()
            .map(|(name, d)| (name, d.as_secs_f64()))
            .collect()
    }

    /// The summary as lines for people.
    pub fn human(&self) -> String {
        let wall = self.wall.as_secs_f64().max(1e-12);
        let mut text = format!(
            "timing by phase ({} steps, {:.2} s wall):\n",
            self.steps.steps,
            self.wall.as_secs_f64()
        );
        for (name, seconds) in self.rows() {
            text += &format!(
                "  {name:<30} {seconds:>10.3} s  {:>5.1}%\n",
                100.0 * seconds / wall
            );
        }
        text
    }

    /// The summary as one JSON object.
    pub fn json(&self) -> String {
        let phases: Vec<String> = self
            .rows()
            .iter()
            .map(|(name, s)| format!("\"{name}\":{}", json_number(*s)))
            .collect();
        format!(
            "{{\"event\":\"timing\",\"steps\":{},\"wall_s\":{},\"phases_s\":{{{}}}}}",
            self.steps.steps,
            json_number(self.wall.as_secs_f64()),
            phases.join(",")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_add_up_to_the_wall_time() {
        let times = PhaseTimes {
            steps: StepTimings {
                steps: 3,
                neighbours: Duration::from_millis(100),
                density: Duration::from_millis(300),
                force: Duration::from_millis(500),
                integration: Duration::from_millis(50),
                ..StepTimings::default()
            },
            output: Duration::from_millis(25),
            wall: Duration::from_millis(1000),
        };
        let rows = times.rows();
        let total: f64 = rows.iter().map(|(_, s)| s).sum();
        assert!((total - 1.0).abs() < 1e-12, "{rows:?}");
        assert_eq!(rows.last().unwrap().0, "other");
        assert!((rows.last().unwrap().1 - 0.025).abs() < 1e-12);
        assert!(!rows.iter().any(|(n, _)| n.contains("single")));
        let human = times.human();
        assert!(
            human.contains("force") && human.contains("50.0%"),
            "{human}"
        );
    }

    #[test]
    fn json_records_are_single_lines_without_nan() {
        let p = Progress {
            time: 0.5,
            end_time: 1.0,
            step: 7,
            dt: 1e-3,
            particle_steps_per_second: 1.5e5,
            elapsed_seconds: 2.0,
            eta_seconds: f64::INFINITY,
            bins: None,
        };
        let json = p.json();
        assert!(!json.contains('\n'));
        assert!(json.starts_with("{\"event\":\"progress\""), "{json}");
        assert!(json.contains("\"eta_s\":null"), "{json}");
        assert!(p.human().contains("(50.0%)"), "{}", p.human());
        let binned = Progress {
            bins: Some(vec![90, 8, 2]),
            ..p.clone()
        };
        assert!(
            binned.json().ends_with(",\"bins\":[90, 8, 2]}"),
            "{}",
            binned.json()
        );
        assert!(
            binned.human().ends_with("bins [90, 8, 2]"),
            "{}",
            binned.human()
        );
        let timing = PhaseTimes::default().json();
        assert!(timing.contains("\"phases_s\":{\"grid\":0e0"), "{timing}");
    }
}
