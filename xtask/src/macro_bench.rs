//! `cargo xtask bench --macro`: the macro benchmark. Runs `macro-bench`
//! (benchmarks/src/bin) once per case, each in its own process (so its peak
//! memory and thread count are its own), and writes the table of
//! docs/performance.md to target/bench/macro.md.

use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

/// PHANTOM's particle-steps per second on its developed 32^3 Mach-7 state
/// (the fixture), global timesteps, advanced by dt = 0.0025, measured side
/// by side with phantom-rs on this machine kind (2 vCPU Intel Xeon,
/// AVX-512; `../shared/PERFORMANCE_NOTES.md`, 2026-12-16; issue 18):
/// 1.07e5 on 2 threads (16 steps in 4.75-5.0 s), 5.0-5.8e4 on 1. The
/// earlier 6.9e4 and 3.4-3.8e4 were measured on a 2 vCPU AMD EPYC, where
/// PHANTOM ran about 1.5x slower. Reports give ratios, never absolutes,
/// and a ratio holds only on this machine kind.
const PHANTOM_TWO_THREADS: f64 = 1.07e5;
const PHANTOM_ONE_THREAD: (f64, f64) = (5.0e4, 5.8e4);
/// PHANTOM's peak resident memory per particle at 64^3 (PERFORMANCE_NOTES,
/// the AMD machine; memory does not depend on the CPU).
const PHANTOM_BYTES_HYDRO: f64 = 360.0;
const PHANTOM_BYTES_MHD: f64 = 500.0;
/// PHANTOM's MHD build with cleaning on the same state, 2 threads, global
/// steps (issue 24; the field is zero in its state, and PHANTOM pays ~7%
/// for MHD over hydro).
const PHANTOM_MHD_TWO_THREADS: (f64, f64) = (0.93e5, 0.97e5);

/// One case: the state, its size, the physics set, the loop form and
/// threads, and the steps timed.
#[derive(Debug, Clone)]
struct Case {
    state: &'static str,
    cells: usize,
    physics: &'static str,
    loop_form: &'static str,
    threads: usize,
    steps: u64,
    warmup: u64,
    /// Time to solution instead of a number of steps: advance the state by
    /// [`ADVANCE`] with blocks of it, these timesteps and this Courant
    /// signal speed (`macro-bench --advance`).
    advance: Option<(&'static str, &'static str)>,
}

/// The span the time-to-solution cases advance PHANTOM's state by, as
/// PHANTOM did side by side (`../shared/PERFORMANCE_NOTES.md`).
const ADVANCE: f64 = 0.0025;

/// The Sedov blast's end time and block (PHANTOM's `test_sedov`: dtmax =
/// t_end = 0.1), for its time-to-solution cases.
const SEDOV_END: f64 = 0.1;

/// The span (and block) a time-to-solution case of `state` advances by.
fn span_of(state: &str) -> f64 {
    if state == "sedov" { SEDOV_END } else { ADVANCE }
}

/// PHANTOM's wall time to advance its state by [`ADVANCE`] on 2 threads of
/// this machine kind (PERFORMANCE_NOTES): individual and global timesteps.
const PHANTOM_ADVANCE_SECONDS: (f64, f64) = (2.5, 4.875);

/// One case's results, as `macro-bench` printed them.
struct Measured {
    case: Case,
    values: BTreeMap<String, String>,
}

impl Measured {
    fn get(&self, key: &str) -> f64 {
        self.values
            .get(key)
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN)
    }
    fn seconds_per_step(&self) -> f64 {
        self.get("wall_s") / self.get("steps")
    }
    /// Seconds per particle-step (the scaling measure).
    fn per_particle_step(&self) -> f64 {
        1.0 / self.get("particle_steps_per_s")
    }
    /// The resident peak while stepping, bytes per particle, over the
    /// repeats: "a" or "a-b" (where glibc's heap sits at the peak differs
    /// from run to run of the same state by a few percent).
    fn step_peak_range(&self) -> String {
        let n = self.get("particles");
        let (lo, hi) = (
            (self.get("step_peak_min") / n).round(),
            (self.get("step_peak_max") / n).round(),
        );
        if lo == hi {
            format!("{lo:.0}")
        } else {
            format!("{lo:.0}-{hi:.0}")
        }
    }
}

fn cases(large: bool, phantom: bool) -> Vec<Case> {
    let case = |state, cells, physics, loop_form, threads, steps, warmup| Case {
        state,
        cells,
        physics,
        loop_form,
        threads,
        steps,
        warmup,
        advance: None,
    };
    let mut out = Vec::new();
    if phantom {
        for threads in [2, 1] {
            out.push(case("phantom", 32, "hydro", "single-loop", threads, 10, 2));
        }
        // Time to solution with PHANTOM's timestep limits (the pair
        // Courant signal speed): individual and global steps; and the
        // global single loop with its own limits.
        for (form, timesteps, signal) in [
            ("two-pass", "individual", "auto"),
            ("two-pass", "global", "pair"),
            ("single-loop", "global", "own"),
        ] {
            out.push(Case {
                advance: Some((timesteps, signal)),
                ..case("phantom", 32, "hydro", form, 2, 0, 0)
            });
        }
        // Sedov at 32^3 to t = 0.1 (issue 20 asks 5x in wall time from
        // individual steps): global steps with each signal speed, and
        // individual ones.
        for (timesteps, signal) in [
            ("global", "own"),
            ("global", "pair"),
            ("individual", "auto"),
        ] {
            out.push(Case {
                advance: Some((timesteps, signal)),
                ..case("sedov", 32, "hydro", "two-pass", 2, 0, 0)
            });
        }
        out.push(case("phantom", 32, "hydro", "two-pass", 2, 10, 2));
        for form in ["single-loop", "two-pass"] {
            out.push(case("phantom", 32, "mhd", form, 2, 10, 2));
            out.push(case("phantom", 32, "cleaning", form, 2, 10, 2));
        }
    }
    let mut sizes = vec![(32, 10, 2), (64, 4, 1)];
    if large {
        sizes.push((128, 2, 1));
    }
    for (cells, steps, warmup) in sizes {
        for (physics, form) in PHYSICS_AND_FORMS {
            out.push(case("stirred", cells, physics, form, 2, steps, warmup));
            // One thread too at 32^3, for the parallel efficiency (not for the
            // two-pass hydro row, which the single loop represents).
            if cells == 32 && (form != "two-pass" || physics != "hydro") {
                out.push(case("stirred", cells, physics, form, 1, steps, warmup));
            }
        }
    }
    out
}

/// Every physics set with every loop form it runs in: MHD on the single
/// loop evolves B (`macro-bench --variable b`), on two passes B/rho.
const PHYSICS_AND_FORMS: [(&str, &str); 6] = [
    ("hydro", "single-loop"),
    ("hydro", "two-pass"),
    ("mhd", "single-loop"),
    ("mhd", "two-pass"),
    ("cleaning", "single-loop"),
    ("cleaning", "two-pass"),
];

/// The magnetic variable a case evolves: B on the single loop (the only
/// one it can), B/rho (PHANTOM's) on two passes.
fn variable_of(case: &Case) -> &'static str {
    if case.physics != "hydro" && case.loop_form == "single-loop" {
        "b"
    } else {
        "b-over-rho"
    }
}

/// Each case runs this many times, in its own process each time; the table
/// keeps the run of median wall time (the machine is shared: one run can be
/// slowed by a neighbour, the median of three rarely is).
const REPEATS: usize = 3;

/// Every case [`REPEATS`] times, round-robin (case 1, 2, ..., then again):
/// a slow stretch of the shared machine then falls on all cases alike
/// rather than on every repeat of one, so the ratios between cases (the
/// scaling from 32^3 to 128^3, the cost of each physics set) are measured
/// over the same stretch of time.
fn run_all(binary: &Path, cases: &[Case]) -> Result<Vec<Measured>> {
    let mut runs: Vec<Vec<Measured>> = cases.iter().map(|_| Vec::new()).collect();
    for _ in 0..REPEATS {
        for (case, out) in cases.iter().zip(&mut runs) {
            out.push(run_case(binary, case)?);
        }
    }
    cases
        .iter()
        .zip(runs)
        .map(|(case, runs)| median_of(case, runs))
        .collect()
}

/// The run of median wall time among the repeats of `case`, with the range
/// of the stepping peak over all of them (`step_peak_min`,
/// `step_peak_max`); the checksum of every run must agree with it (the state
/// does not depend on the machine's load), else the case fails.
fn median_of(case: &Case, mut runs: Vec<Measured>) -> Result<Measured> {
    let checksums: Vec<_> = runs
        .iter()
        .map(|m| m.values.get("checksum").cloned())
        .collect();
    if checksums.windows(2).any(|w| w[0] != w[1]) {
        bail!("macro-bench {case:?}: repeated runs gave different states {checksums:?}");
    }
    let peaks: Vec<f64> = runs.iter().map(|m| m.get("step_peak_bytes")).collect();
    let (lo, hi) = peaks.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &p| {
        (lo.min(p), hi.max(p))
    });
    runs.sort_by(|a, b| a.get("wall_s").total_cmp(&b.get("wall_s")));
    let mut median = runs.swap_remove(REPEATS / 2);
    median.values.insert("step_peak_min".into(), lo.to_string());
    median.values.insert("step_peak_max".into(), hi.to_string());
    Ok(median)
}

fn run_case(binary: &Path, case: &Case) -> Result<Measured> {
    eprintln!(
        "xtask: macro-bench {} {}^3 {} {} on {} thread(s), {} steps",
        case.state, case.cells, case.physics, case.loop_form, case.threads, case.steps
    );
    let out = Command::new(binary)
        .args(["--state", case.state])
        .args(["--cells", &case.cells.to_string()])
        .args(["--physics", case.physics])
        .args(["--loop", case.loop_form])
        .args(["--threads", &case.threads.to_string()])
        .args(["--steps", &case.steps.to_string()])
        .args(["--warmup", &case.warmup.to_string()])
        .args(["--variable", variable_of(case)])
        .args(case.advance.map_or_else(Vec::new, |(timesteps, signal)| {
            let span = span_of(case.state).to_string();
            [
                "--timesteps",
                timesteps,
                "--signal",
                signal,
                "--max-dt",
                &span,
                "--advance",
                &span,
            ]
            .map(String::from)
            .to_vec()
        }))
        .stderr(std::process::Stdio::inherit())
        .output()
        .with_context(|| format!("could not start {}", binary.display()))?;
    if !out.status.success() {
        bail!("macro-bench failed for {case:?}");
    }
    let line = String::from_utf8_lossy(&out.stdout);
    let values = line
        .split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    Ok(Measured {
        case: case.clone(),
        values,
    })
}

fn find<'a>(
    rows: &'a [Measured],
    state: &str,
    cells: usize,
    physics: &str,
    loop_form: &str,
    threads: usize,
) -> Option<&'a Measured> {
    rows.iter().find(|m| {
        let c = &m.case;
        c.advance.is_none()
            && c.state == state
            && c.cells == cells
            && c.physics == physics
            && c.loop_form == loop_form
            && c.threads == threads
    })
}

fn table(rows: &[Measured]) -> String {
    let mut s = String::new();
    s += "| state | N | physics | loop | threads | particle-steps/s | per core | s/step | neighbours | density | force | single loop | driving | integration | I/O: one snapshot | neighbours/particle | peak MiB | peak B/particle | stepping peak B/particle (range over the repeats) | particle arrays B/particle | state checksum |\n";
    s += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for m in rows {
        let c = &m.case;
        let n = m.get("particles");
        let ms = |key: &str| {
            let v = m.get(key);
            if v > 0.0 {
                format!("{:.1} ms", 1e3 * v)
            } else {
                "-".into()
            }
        };
        let _ = writeln!(
            s,
            "| {} | {}^3 ({:.0}) | {} | {} | {} | {:.3e} | {:.3e} | {:.3} | {} | {} | {} | {} | {} | {} | {} ({:.1} MiB) | {:.1} | {:.0} | {:.0} | {} | {:.0} | `{}` |",
            c.state,
            c.cells,
            n,
            c.physics,
            m.values.get("loop").map_or("?", |v| v.as_str()),
            c.threads,
            m.get("particle_steps_per_s"),
            m.get("particle_steps_per_s") / c.threads as f64,
            m.seconds_per_step(),
            ms("neighbours_s"),
            ms("density_s"),
            ms("force_s"),
            ms("single_loop_s"),
            ms("driving_s"),
            ms("integration_s"),
            ms("io_s"),
            m.get("snapshot_bytes") / (1024.0 * 1024.0),
            m.get("neighbours_per_particle"),
            m.get("peak_bytes") / (1024.0 * 1024.0),
            m.get("peak_bytes") / n,
            m.step_peak_range(),
            m.get("particle_bytes") / n,
            m.values.get("checksum").map_or("?", |v| v.as_str()),
        );
    }
    s
}

fn summary(rows: &[Measured], large: bool) -> String {
    let mut s = String::new();
    for m in rows {
        let (Some((timesteps, signal)), c) = (m.case.advance, &m.case) else {
            continue;
        };
        if c.state == "sedov" {
            let _ = writeln!(
                s,
                "- **Sedov {}^3 to t = {SEDOV_END}** (PHANTOM's `test_sedov` set-up, blocks of {SEDOV_END}), {} {timesteps} timesteps, Courant signal {signal}, {} threads: {:.3} s in {} steps, {:.3e} particle updates.",
                c.cells,
                c.loop_form,
                c.threads,
                m.get("wall_s"),
                m.get("steps"),
                m.get("updates"),
            );
            continue;
        }
        let phantom = if timesteps == "individual" {
            PHANTOM_ADVANCE_SECONDS.0
        } else {
            PHANTOM_ADVANCE_SECONDS.1
        };
        let _ = writeln!(
            s,
            "- **Time to solution**, PHANTOM's state advanced by {ADVANCE} (blocks of it), {} {timesteps} timesteps, Courant signal {signal}, {} threads: {:.3} s in {} steps, {:.3e} particle updates ({:.2}x PHANTOM's {phantom} s with {timesteps} timesteps).",
            c.loop_form,
            c.threads,
            m.get("wall_s"),
            m.get("steps"),
            m.get("updates"),
            phantom / m.get("wall_s"),
        );
    }
    let sedov_wall = |form: &str, signal: &str| {
        rows.iter()
            .find(|m| m.case.state == "sedov" && m.case.advance == Some((form, signal)))
            .map(|m| m.get("wall_s"))
    };
    if let (Some(individual), Some(own), Some(pair)) = (
        sedov_wall("individual", "auto"),
        sedov_wall("global", "own"),
        sedov_wall("global", "pair"),
    ) {
        let _ = writeln!(
            s,
            "- Sedov with individual timesteps: {:.2}x faster than global steps with the own signal speed, {:.2}x than with pair (issue 20 asks 5x; docs/performance.md says why the limiter bounds it).",
            own / individual,
            pair / individual,
        );
    }
    if let Some(two) = find(rows, "phantom", 32, "hydro", "single-loop", 2) {
        let rate = two.get("particle_steps_per_s");
        let _ = writeln!(
            s,
            "- **Anchor** (PHANTOM's developed 32^3 Mach-7 state, hydro, driving on, 2 threads): {rate:.3e} particle-steps/s = **{:.2}x** PHANTOM's {PHANTOM_TWO_THREADS:.2e} (side by side on this machine kind).",
            rate / PHANTOM_TWO_THREADS
        );
        if let Some(one) = find(rows, "phantom", 32, "hydro", "single-loop", 1) {
            let r1 = one.get("particle_steps_per_s");
            let _ = writeln!(
                s,
                "- 1 thread: {r1:.3e} particle-steps/s ({:.2}-{:.2}x PHANTOM's {:.1e}-{:.1e}); parallel efficiency on 2 threads {:.0}%.",
                r1 / PHANTOM_ONE_THREAD.1,
                r1 / PHANTOM_ONE_THREAD.0,
                PHANTOM_ONE_THREAD.0,
                PHANTOM_ONE_THREAD.1,
                100.0 * rate / (2.0 * r1)
            );
        }
        if let Some(tp) = find(rows, "phantom", 32, "hydro", "two-pass", 2) {
            let _ = writeln!(
                s,
                "- Gather (two-pass) vs single loop on that state: {:.3} vs {:.3} s/step ({:.2}x).",
                tp.seconds_per_step(),
                two.seconds_per_step(),
                tp.seconds_per_step() / two.seconds_per_step()
            );
        }
    }
    if let Some(hydro) = find(rows, "phantom", 32, "hydro", "single-loop", 2) {
        for physics in ["mhd", "cleaning"] {
            for form in ["single-loop", "two-pass"] {
                let Some(m) = find(rows, "phantom", 32, physics, form, 2) else {
                    continue;
                };
                let rate = m.get("particle_steps_per_s");
                let _ = writeln!(
                    s,
                    "- **MHD anchor**, {physics} {form} (evolving {}; uniform B_x, beta 2) on PHANTOM's state, 2 threads: {rate:.3e} particle-steps/s = **{:.2}-{:.2}x** PHANTOM's MHD build ({:.2e}-{:.2e}); {:.2}x hydro single-loop's time per particle-step (issue 24: at least 3x, at most 1.3x).",
                    if form == "single-loop" { "B" } else { "B/rho" },
                    rate / PHANTOM_MHD_TWO_THREADS.1,
                    rate / PHANTOM_MHD_TWO_THREADS.0,
                    PHANTOM_MHD_TWO_THREADS.0,
                    PHANTOM_MHD_TWO_THREADS.1,
                    hydro.get("particle_steps_per_s") / rate,
                );
            }
        }
    }
    // PHANTOM's memory figures are for 64^3, where the process's fixed few
    // MiB are a small part.
    let memory: Vec<String> = PHYSICS_AND_FORMS
        .iter()
        .map(|&(physics, form)| {
            let phantom = if physics == "hydro" {
                PHANTOM_BYTES_HYDRO
            } else {
                PHANTOM_BYTES_MHD
            };
            (physics, form, phantom)
        })
        .filter_map(|(physics, form, phantom)| {
            let m = find(rows, "stirred", 64, physics, form, 2)?;
            let n = m.get("particles");
            Some(format!(
                "{physics} {form} {} while stepping, {:.0} with the set-up (PHANTOM ~{phantom:.0})",
                m.step_peak_range(),
                m.get("peak_bytes") / n,
            ))
        })
        .collect();
    if !memory.is_empty() {
        let _ = writeln!(
            s,
            "- Peak resident memory at 64^3, bytes/particle: {}.",
            memory.join("; ")
        );
    }
    // Same state, same steps, 1 and 2 threads: the checksums must agree.
    let mut pairs = 0;
    let mut differing = Vec::new();
    for one in rows.iter().filter(|m| m.case.threads == 1) {
        let c = &one.case;
        if let Some(two) = find(rows, c.state, c.cells, c.physics, c.loop_form, 2)
            && two.case.steps == c.steps
            && two.case.warmup == c.warmup
        {
            pairs += 1;
            if one.values.get("checksum") != two.values.get("checksum") {
                differing.push(format!(
                    "{} {}^3 {} {}",
                    c.state, c.cells, c.physics, c.loop_form
                ));
            }
        }
    }
    if pairs > 0 {
        let _ = writeln!(
            s,
            "- Determinism: {} of {pairs} cases give bit-identical states on 1 and 2 threads{}.",
            pairs - differing.len(),
            if differing.is_empty() {
                String::new()
            } else {
                format!(" (differing: {})", differing.join(", "))
            }
        );
    }
    for cells in [32, 64, 128] {
        let (Some(hydro), Some(hydro2)) = (
            find(rows, "stirred", cells, "hydro", "single-loop", 2),
            find(rows, "stirred", cells, "hydro", "two-pass", 2),
        ) else {
            continue;
        };
        let mut line = format!(
            "- Cost of physics, stirred {cells}^3, 2 threads (s/step): hydro {:.3} single-loop, {:.3} two-pass",
            hydro.seconds_per_step(),
            hydro2.seconds_per_step()
        );
        for (physics, form) in PHYSICS_AND_FORMS.into_iter().filter(|(p, _)| *p != "hydro") {
            if let Some(m) = find(rows, "stirred", cells, physics, form, 2) {
                let _ = write!(
                    line,
                    "; {physics} {form} {:.3} ({:.2}x hydro single-loop, {:.2}x hydro two-pass; {:.0} B/particle arrays, stepping peak {})",
                    m.seconds_per_step(),
                    m.seconds_per_step() / hydro.seconds_per_step(),
                    m.seconds_per_step() / hydro2.seconds_per_step(),
                    m.get("particle_bytes") / m.get("particles"),
                    m.step_peak_range(),
                );
            }
        }
        s += &line;
        s += ".\n";
    }
    for cells in [32, 64, 128] {
        let mut parts = Vec::new();
        for (physics, form) in [
            ("hydro", "single-loop"),
            ("mhd", "single-loop"),
            ("cleaning", "single-loop"),
            ("mhd", "two-pass"),
            ("cleaning", "two-pass"),
        ] {
            if let Some(m) = find(rows, "stirred", cells, physics, form, 2) {
                parts.push(format!(
                    "{physics} {form} {:.3} s for {:.0} MiB ({:.0} bytes per particle, {:.2} steps' time)",
                    m.get("io_s"),
                    m.get("snapshot_bytes") / (1024.0 * 1024.0),
                    m.get("snapshot_bytes") / m.get("particles"),
                    m.get("io_s") / m.seconds_per_step(),
                ));
            }
        }
        if !parts.is_empty() {
            let _ = writeln!(
                s,
                "- I/O, stirred {cells}^3: one HDF5 snapshot (every field the physics has, uncompressed, written atomically) takes {}.",
                parts.join("; ")
            );
        }
    }
    for (physics, form) in PHYSICS_AND_FORMS {
        if let (Some(two), Some(one)) = (
            find(rows, "stirred", 32, physics, form, 2),
            find(rows, "stirred", 32, physics, form, 1),
        ) {
            let _ = writeln!(
                s,
                "- Parallel efficiency, stirred 32^3 {physics} {form}: {:.0}% on 2 threads.",
                100.0 * two.get("particle_steps_per_s") / (2.0 * one.get("particle_steps_per_s"))
            );
        }
    }
    let largest = if large { 128 } else { 64 };
    for (physics, form) in PHYSICS_AND_FORMS {
        if let (Some(small), Some(big)) = (
            find(rows, "stirred", 32, physics, form, 2),
            find(rows, "stirred", largest, physics, form, 2),
        ) {
            let ratio = big.per_particle_step() / small.per_particle_step();
            // The states differ with N (the stirred box at each size is its
            // own run), and so do the neighbour counts: the work per pair is
            // what an N log N or N^2 term would show in.
            let neighbours = [small, big].map(|m| m.get("neighbours_per_particle"));
            let per_neighbour = ratio * neighbours[0] / neighbours[1];
            let _ = writeln!(
                s,
                "- Scaling, {physics} {form}: time per particle-step at {largest}^3 is {ratio:.2}x that at 32^3 ({}; the target is flat within 20%); per neighbour ({:.1} vs {:.1} per particle) {per_neighbour:.2}x.",
                if (ratio - 1.0).abs() <= 0.2 {
                    "within"
                } else {
                    "outside"
                },
                neighbours[1],
                neighbours[0],
            );
        }
    }
    s
}

/// Build `macro-bench` in release mode into `target_dir` with `rustflags`
/// (none: the default build); returns the binary.
fn build(root: &Path, target_dir: &Path, rustflags: Option<&str>) -> Result<std::path::PathBuf> {
    let mut command = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    command
        .current_dir(root)
        .env("CARGO_TARGET_DIR", target_dir)
        .args([
            "build",
            "--locked",
            "--release",
            "-p",
            "phantom-rs-benchmarks",
            "--bin",
            "macro-bench",
        ]);
    if let Some(flags) = rustflags {
        command.env("RUSTFLAGS", flags);
    }
    let status = command.status().context("could not run cargo build")?;
    if !status.success() {
        bail!("building macro-bench failed");
    }
    Ok(target_dir.join("release").join("macro-bench"))
}

/// `cargo xtask bench --macro --native`: the anchor case (PHANTOM's
/// developed 32^3 state, hydro, single loop, 2 threads) with the default
/// build and with `-C target-cpu=native` (built into target/native),
/// alternating the two builds run by run so both see the same machine
/// load; prints the median of each and their ratio.
pub fn native(root: &Path) -> Result<()> {
    if !root
        .join("../shared/fixtures/phantom/turb32_developed.dump")
        .exists()
    {
        bail!("the PHANTOM fixture is not beside the checkout: no anchor case to run");
    }
    let default = build(root, &root.join("target"), None)?;
    let native = build(
        root,
        &root.join("target").join("native"),
        Some("-C target-cpu=native"),
    )?;
    let case = Case {
        state: "phantom",
        cells: 32,
        physics: "hydro",
        loop_form: "single-loop",
        threads: 2,
        steps: 10,
        warmup: 2,
        advance: None,
    };
    let (mut plain, mut tuned) = (Vec::new(), Vec::new());
    for _ in 0..REPEATS {
        plain.push(run_case(&default, &case)?.get("particle_steps_per_s"));
        tuned.push(run_case(&native, &case)?.get("particle_steps_per_s"));
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (p, t) = (median(&mut plain), median(&mut tuned));
    println!(
        "Anchor case (PHANTOM's developed 32^3 state, hydro, single loop, 2 threads), median of {REPEATS} alternating runs: default build {p:.3e} particle-steps/s ({:.2}x PHANTOM's {PHANTOM_TWO_THREADS:.1e}); target-cpu=native {t:.3e} ({:.2}x PHANTOM's); native / default = {:.3}.",
        p / PHANTOM_TWO_THREADS,
        t / PHANTOM_TWO_THREADS,
        t / p
    );
    Ok(())
}

/// Run the macro benchmark; write target/bench/macro.md.
pub fn run(root: &Path, large: bool) -> Result<()> {
    let binary = build(root, &root.join("target"), None)?;
    let phantom = root
        .join("../shared/fixtures/phantom/turb32_developed.dump")
        .exists();
    if !phantom {
        eprintln!(
            "xtask: the PHANTOM fixture is not beside the checkout: the anchor rows are skipped"
        );
    }
    let rows = run_all(&binary, &cases(large, phantom))?;
    let threads = std::thread::available_parallelism().map_or(0, |n| n.get());
    let mut out = format!(
        "Made by `cargo xtask bench --macro{}` ({threads} hardware threads; stirred = the glass-like \
         box with random velocities of rms Mach 3 and the Mach-10 driving on; phantom = PHANTOM's \
         developed state; MHD: uniform B_x = 1, beta = 2; cleaning: + constrained cleaning). \
         Times are per step, averaged over the timed steps after warm-up; each case ran {REPEATS} \
         times, round-robin over the cases, and the run of median wall time is shown.\n\n",
        if large { " --large" } else { "" }
    );
    out += &table(&rows);
    out += "\n";
    out += &summary(&rows, large);
    let dir = root.join("target").join("bench");
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("macro.md");
    std::fs::write(&path, &out)?;
    println!("{out}");
    eprintln!("xtask: wrote {}", path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Sedov rows' summary states each run and the speed-up of the
    /// individual form over both global ones.
    #[test]
    fn the_sedov_rows_report_the_individual_speed_up() {
        let row = |timesteps, signal, wall: &str| Measured {
            case: Case {
                advance: Some((timesteps, signal)),
                ..Case {
                    state: "sedov",
                    cells: 32,
                    physics: "hydro",
                    loop_form: "two-pass",
                    threads: 2,
                    steps: 0,
                    warmup: 0,
                    advance: None,
                }
            },
            values: [("wall_s", wall), ("steps", "10"), ("updates", "1e6")]
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .into_iter()
                .collect(),
        };
        let rows = [
            row("global", "own", "10.0"),
            row("global", "pair", "12.0"),
            row("individual", "auto", "4.0"),
        ];
        let text = summary(&rows, false);
        assert_eq!(
            text.matches("**Sedov 32^3 to t = 0.1**").count(),
            3,
            "{text}"
        );
        assert!(
            text.contains(
                "2.50x faster than global steps with the own signal speed, 3.00x than with pair"
            ),
            "{text}"
        );
        // Without the individual row there is no ratio to state.
        let text = summary(&rows[..2], false);
        assert!(!text.contains("faster than global"), "{text}");
    }
}
