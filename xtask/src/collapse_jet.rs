//! `cargo xtask collapse-jet`: the seed's Fig. 1 (Price, Tricco & Bate
//! 2012, MNRAS 423, L45): a magnetised, rotating cloud collapses to the
//! first core and launches a jet. Sets up the `magnetised-collapse`
//! preset, runs it, measures the outflow of every snapshot
//! (`phantom-rs analyse outflow`), draws the last state edge-on and face-on
//! and writes DIR/report.md beside the published values. `--quick` runs a
//! small cloud to the first core and asserts what that can show (part of
//! `cargo xtask test`).

use crate::{
    JobArgs, SceneRun, capture, cargo, deps, ev_columns, ev_last, path_str, recorded_run_seconds,
    root, run, run_scene,
};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The sphere's free-fall time in code units (M = R = G = 1): pi/(2 sqrt 2).
const FREE_FALL: f64 = std::f64::consts::PI / (2.0 * std::f64::consts::SQRT_2);
/// The code units of the preset (1 Msun, 4e16 cm, G = 1): density in g/cm^3.
const DENSITY_UNIT: f64 = 1.988_409_870_698_051e33 / 6.4e49;
/// Its length unit in au.
const LENGTH_UNIT_AU: f64 = 4e16 / 1.495_978_707e13;

/// Its velocity unit in km/s: sqrt(G M / L) for 1 Msun and 4e16 cm
/// (CODATA 2018's G, as `sph_core::units`): 0.576 km/s.
fn velocity_unit_km_s() -> f64 {
    (6.674_30e-8 * 1.988_409_870_698_051e33 / 4e16_f64).sqrt() / 1e5
}

/// PHANTOM's first critical density (isothermal below), g/cm^3.
const FIRST_CRITICAL_DENSITY: f64 = 1e-14;

/// Options of `cargo xtask collapse-jet`.
#[derive(clap::Args)]
pub struct CollapseArgs {
    /// Particles in the sphere (the medium adds ~0.48 as many); default
    /// 30000, with --quick 4000.
    #[arg(long)]
    particles: Option<usize>,
    /// The sphere's mass-to-flux ratio over the critical one (`inf`: no field).
    #[arg(long, default_value_t = 5.0)]
    mu: f64,
    /// How div B is controlled: cleaning (the default) | source-term (the
    /// negative control: Borve's source term alone).
    #[arg(long, default_value = "cleaning")]
    divergence: String,
    /// The timesteps: auto | individual | global (every particle the
    /// smallest step: momentum-conserving pair impulses, several times the
    /// cost; docs/collapse.md). Default: the scene's (the preset's auto,
    /// individual; with --resume the run's own).
    #[arg(long)]
    timesteps: Option<String>,
    /// End time in free-fall times of the sphere (default 1.21, PHANTOM's
    /// t_max; with --quick 1.0, just past the first core).
    #[arg(long)]
    t_end: Option<f64>,
    /// A small cloud to the first core, with its checks (part of `cargo
    /// xtask test`; its output goes to target/collapse-jet-quick).
    #[arg(long)]
    quick: bool,
    /// Continue the run in the output directory from its newest restart
    /// file (written every 30 min of wall time and at the end) to --t-end:
    /// a run past the core in several legs. The scene's choices outside
    /// `[run]` must be the run's own (the restart refuses others).
    #[arg(long, conflicts_with_all = ["quick", "analyse_only"])]
    resume: bool,
    #[command(flatten)]
    job: JobArgs,
}

impl CollapseArgs {
    /// `--quick` with every other option at its default.
    pub fn quick() -> Self {
        Self {
            particles: None,
            mu: 5.0,
            divergence: "cleaning".into(),
            timesteps: None,
            t_end: None,
            quick: true,
            resume: false,
            job: JobArgs {
                output_dir: None,
                threads: None,
                analyse_only: false,
            },
        }
    }
}

/// The run's outputs the report reads.
struct CollapseRun {
    dir: PathBuf,
    particles: usize,
    t_end: f64,
    run_seconds: f64,
    ev: String,
    /// Particle updates over all its legs (`None`: not in the .ev, as with
    /// global steps).
    updates: Option<f64>,
    /// The scene's `[run] timesteps`.
    timesteps: String,
    outflow_csv: String,
    /// `analyse divb --min-density` of the gas above the first critical
    /// density (`None` without a field).
    dense_divergence_csv: Option<String>,
}

/// `cargo xtask collapse-jet`.
pub fn collapse_jet(args: &CollapseArgs) -> Result<()> {
    if !matches!(args.divergence.as_str(), "cleaning" | "source-term") {
        bail!(
            "--divergence {}: expected cleaning or source-term",
            args.divergence
        );
    }
    if let Some(t) = &args.timesteps
        && !matches!(t.as_str(), "auto" | "individual" | "global")
    {
        bail!("--timesteps {t}: expected auto, individual or global");
    }
    if args.mu.is_nan() || args.mu <= 0.0 {
        bail!("--mu {}: must be > 0 (inf: no field)", args.mu);
    }
    let outputs = run_collapse(args)?;
    let checks = quick_checks(&outputs);
    write_report(args, &outputs, &checks)?;
    if args.quick {
        let failed: Vec<&Check> = checks.iter().filter(|c| !c.passed).collect();
        if !failed.is_empty() {
            for c in &failed {
                eprintln!(
                    "xtask: collapse-jet --quick: FAILED {}: {}",
                    c.name, c.measured
                );
            }
            bail!("collapse-jet --quick: {} check(s) failed", failed.len());
        }
        eprintln!("xtask: collapse-jet --quick: every check passed");
    }
    Ok(())
}

/// The binary: the optimised test build for --quick (the tests' own, so
/// `cargo xtask test` builds nothing more), the release build otherwise.
fn binary(quick: bool) -> Result<PathBuf> {
    let profile = if quick { "test" } else { "release" };
    run({
        let mut c = cargo();
        c.args([
            "build",
            "--profile",
            profile,
            "--locked",
            "-p",
            "phantom-rs",
        ]);
        c
    })?;
    let dir = if quick { "debug" } else { "release" };
    Ok(root().join("target").join(dir).join("phantom-rs"))
}

/// Set-up and run (unless --analyse-only), then the outflow table.
fn run_collapse(args: &CollapseArgs) -> Result<CollapseRun> {
    deps()?;
    let binary = binary(args.quick)?;
    let particles = args
        .particles
        .unwrap_or(if args.quick { 4000 } else { 30_000 });
    let t_end = args.t_end.unwrap_or(if args.quick { 1.0 } else { 1.21 });
    let dir = args.job.output_dir.clone().unwrap_or_else(|| {
        root().join("target").join(if args.quick {
            "collapse-jet-quick"
        } else {
            "collapse-jet"
        })
    });
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let scene_path = dir.join("magnetised-collapse.toml");
    let edits = SceneEdits {
        mu: args.mu,
        divergence: &args.divergence,
        timesteps: args.timesteps.as_deref(),
        end_time: t_end * FREE_FALL,
    };
    let run_seconds = if args.job.analyse_only {
        recorded_run_seconds(&dir).unwrap_or(f64::NAN)
    } else {
        let restart = if args.resume {
            let restart = newest_restart(&dir)?;
            eprintln!("xtask: collapse-jet --resume from {}", restart.display());
            Some(restart)
        } else {
            for entry in std::fs::read_dir(&dir)? {
                let path = entry?.path();
                let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
                if name.starts_with("magnetised-collapse") {
                    std::fs::remove_file(&path)
                        .with_context(|| format!("removing {}", path.display()))?;
                }
            }
            run({
                let mut c = Command::new(&binary);
                c.args([
                    "setup",
                    "magnetised-collapse",
                    "--resolution",
                    &particles.to_string(),
                    "-o",
                ])
                .arg(&scene_path);
                c
            })?;
            None
        };
        let scene = std::fs::read_to_string(&scene_path)
            .with_context(|| format!("reading the run's scene {}", scene_path.display()))?;
        std::fs::write(&scene_path, edit_scene(&scene, &edits))?;
        run_scene(&SceneRun {
            binary: &binary,
            scene: &scene_path,
            dir: &dir,
            threads: args.job.threads,
            restart: restart.as_deref(),
        })?
    };
    let RunEv { text: ev, updates } = run_ev(&dir)?;
    let timesteps = std::fs::read_to_string(&scene_path)
        .ok()
        .and_then(|scene| scene_timesteps(&scene))
        .unwrap_or_else(|| "auto".to_string());
    let snapshots = snapshots(&dir)?;
    let Some(last) = snapshots.last() else {
        bail!("no snapshots in {}", dir.display());
    };
    let outflow_path = dir.join("outflow.csv");
    capture({
        let mut c = Command::new(&binary);
        c.args(["analyse", "outflow", "-o", &path_str(&outflow_path)])
            .args(&snapshots);
        c
    })?;
    let outflow_csv = std::fs::read_to_string(&outflow_path)?;
    // The divergence error where the jet is launched: the core and its
    // disc, a few per cent of the gas, whose mean the envelope's would hide.
    let dense_divergence_csv = if args.mu.is_finite() {
        let path = dir.join("divb_dense.csv");
        capture({
            let mut c = Command::new(&binary);
            c.args(["analyse", "divb", "--min-density"])
                .arg(FIRST_CRITICAL_DENSITY.to_string())
                .args(["-o", &path_str(&path)])
                .args(&snapshots);
            c
        })?;
        Some(std::fs::read_to_string(&path)?)
    } else {
        None
    };
    // Edge-on (looking along y) and face-on (along z) on two scales: the
    // cloud (the sphere's diameter) and the core (1000 au, the scale of
    // the seed's Fig. 1).
    let core_width = 1000.0 / LENGTH_UNIT_AU;
    for (name, axis, width) in [
        ("edge_on_core", "y", core_width),
        ("face_on_core", "z", core_width),
        ("edge_on_cloud", "y", 2.0),
    ] {
        capture({
            let mut c = Command::new(&binary);
            c.arg("render")
                .arg(last)
                .args(["--project", axis, "--width", &width.to_string()])
                .args(["--pixels", if args.quick { "200" } else { "512" }])
                .args(["-o", &path_str(&dir.join(format!("{name}.png")))]);
            if name.ends_with("core") && has_sink(&ev) {
                c.args(["--centre", "sink"]);
            }
            c
        })?;
    }
    Ok(CollapseRun {
        dir,
        particles,
        t_end,
        run_seconds,
        ev,
        updates,
        timesteps,
        outflow_csv,
        dense_divergence_csv,
    })
}

/// The run's choices applied to the preset scene.
#[derive(Clone, Copy)]
struct SceneEdits<'a> {
    /// The mass-to-flux ratio (infinity: the field and the `[mhd]` tables
    /// go).
    mu: f64,
    /// `[mhd] divergence`.
    divergence: &'a str,
    /// `[run] timesteps` (`None`: the scene's).
    timesteps: Option<&'a str>,
    /// `[run] end_time`, code units.
    end_time: f64,
}

/// The preset scene with the run's choices.
fn edit_scene(scene: &str, edits: &SceneEdits<'_>) -> String {
    let SceneEdits {
        mu,
        divergence,
        timesteps,
        end_time,
    } = *edits;
    let mut out = Vec::new();
    let mut in_mhd = false;
    for line in scene.lines() {
        let trimmed = line.trim_start();
        if trimmed.starts_with('[') {
            in_mhd = trimmed.starts_with("[mhd");
        }
        if in_mhd && mu.is_infinite() {
            continue;
        }
        if trimmed.starts_with("end_time =") {
            out.push(format!("end_time = {end_time}"));
        } else if let Some(timesteps) = timesteps
            && trimmed.starts_with("timesteps =")
        {
            out.push(format!("timesteps = \"{timesteps}\""));
        } else if trimmed.starts_with("mu =") {
            let value = if mu.is_infinite() {
                "inf".to_string()
            } else {
                format!("{mu:?}")
            };
            out.push(format!("mu = {value}"));
        } else if in_mhd && trimmed.starts_with("divergence =") {
            out.push(format!("divergence = \"{divergence}\""));
        } else {
            out.push(line.to_string());
        }
    }
    out.join("\n") + "\n"
}

/// A scene's `[run] timesteps` value (the first `timesteps = "..."` line:
/// the key is the run section's alone).
fn scene_timesteps(scene: &str) -> Option<String> {
    scene.lines().find_map(|line| {
        let value = line.trim_start().strip_prefix("timesteps =")?;
        Some(value.split('"').nth(1)?.to_string())
    })
}

/// The newest restart file in `dir` (the highest number: the run keeps
/// its last two).
fn newest_restart(dir: &Path) -> Result<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            name.starts_with("magnetised-collapse_restart_") && name.ends_with(".h5")
        })
        .collect();
    found.sort();
    found
        .pop()
        .with_context(|| format!("--resume: no restart file in {}", dir.display()))
}

/// A run's .ev over all its legs.
struct RunEv {
    text: String,
    /// The particle updates of all the legs (each leg's `updates` column
    /// counts from its own start); `None` where a leg has no such column
    /// (global steps write none).
    updates: Option<f64>,
}

/// The run's .ev rows over all its legs: `magnetised-collapse.ev`, then
/// the `_01.ev`, `_02.ev`, ... each resumed leg writes (`join_ev`).
fn run_ev(dir: &Path) -> Result<RunEv> {
    let first = dir.join("magnetised-collapse.ev");
    let mut legs = vec![
        std::fs::read_to_string(&first)
            .with_context(|| format!("reading the run's .ev {}", first.display()))?,
    ];
    for k in 1.. {
        let path = dir.join(format!("magnetised-collapse_{k:02}.ev"));
        if !path.exists() {
            break;
        }
        legs.push(std::fs::read_to_string(&path)?);
    }
    Ok(join_ev(&legs))
}

/// The .ev columns that count from the start of a leg (the simulation was
/// resumed there): the particle updates and the SPH forces' net impulse.
/// The join makes them count from the run's start.
const PER_LEG_COLUMNS: [&str; 4] = ["updates", "dpx_sph", "dpy_sph", "dpz_sph"];

/// One .ev from the legs of a run in order: the last leg's header, and
/// each leg's rows from its first time on replacing the earlier legs'
/// (a leg resumed from a restart older than the last rows written before
/// it repeats their times). A leg's [`PER_LEG_COLUMNS`] get the earlier
/// legs' values at its start added (their last row at or before it), so
/// they count from the run's start; a leg written by a build with other
/// columns has its rows laid out by column name (NaN where it has none).
/// Rows needing neither are kept as written.
fn join_ev(legs: &[String]) -> RunEv {
    let is_row = |l: &&str| !l.starts_with('#') && !l.trim().is_empty();
    let header_of = |leg: &str| leg.lines().next().unwrap_or("").to_string();
    let header = legs.last().map(|l| header_of(l)).unwrap_or_default();
    let names = ev_columns(&header);
    let counted: Vec<usize> = PER_LEG_COLUMNS
        .iter()
        .filter_map(|c| names.iter().position(|n| n == c))
        .collect();
    // A row's time (NaN where the header names none: such rows are dropped
    // by any later leg, never a panic).
    let time_column = names.iter().position(|n| *n == "time");
    let time = |v: &[f64]| {
        time_column
            .and_then(|i| v.get(i))
            .copied()
            .unwrap_or(f64::NAN)
    };
    // Each row: its values laid out under `header`, and its text where it
    // is kept as written.
    let mut rows: Vec<(Vec<f64>, Option<&str>)> = Vec::new();
    for leg in legs {
        let leg_header = header_of(leg);
        let leg_names = ev_columns(&leg_header);
        let leg_rows: Vec<(Vec<f64>, &str)> = leg
            .lines()
            .filter(is_row)
            .map(|line| {
                let values: Vec<f64> = line
                    .split_whitespace()
                    .map(|v| v.parse().unwrap_or(f64::NAN))
                    .collect();
                let laid_out = names
                    .iter()
                    .map(|name| {
                        leg_names
                            .iter()
                            .position(|n| n == name)
                            .and_then(|i| values.get(i).copied())
                            .unwrap_or(f64::NAN)
                    })
                    .collect();
                (laid_out, line)
            })
            .collect();
        let Some(start) = leg_rows.first().map(|(v, _)| time(v)) else {
            continue;
        };
        let before = rows.iter().rev().find(|(v, _)| time(v) <= start);
        let offsets: Vec<f64> = counted
            .iter()
            .map(|&c| before.map_or(0.0, |(v, _)| v[c]))
            .collect();
        rows.retain(|(v, _)| time(v) < start);
        let verbatim = leg_header == header && offsets.iter().all(|&o| o == 0.0);
        for (mut values, line) in leg_rows {
            for (&c, offset) in counted.iter().zip(&offsets) {
                values[c] += offset;
            }
            rows.push((values, verbatim.then_some(line)));
        }
    }
    let mut text = header.clone();
    text.push('\n');
    for (values, line) in &rows {
        match line {
            Some(line) => text.push_str(line),
            None => {
                let cells: Vec<String> = values.iter().map(|v| format!("{v:18.10E}")).collect();
                text.push(' ');
                text.push_str(&cells.join(" "));
            }
        }
        text.push('\n');
    }
    let updates = names
        .iter()
        .position(|n| *n == "updates")
        .and_then(|c| rows.last().map(|(v, _)| v[c]))
        .filter(|u| u.is_finite());
    RunEv { text, updates }
}

/// The run's snapshots in order (restarts left out).
fn snapshots(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            name.starts_with("magnetised-collapse_")
                && name.ends_with(".h5")
                && !name.contains("restart")
        })
        .collect();
    found.sort();
    Ok(found)
}

/// Whether a sink has formed by the end.
fn has_sink(ev: &str) -> bool {
    ev_last(ev, "nsink").is_some_and(|n| n > 0.0)
}

/// Every row of an .ev column as (time, value).
fn ev_series(ev: &str, column: &str) -> Vec<(f64, f64)> {
    let names = ev_columns(ev);
    let (Some(index), Some(time)) = (
        names.iter().position(|n| *n == column),
        names.iter().position(|n| *n == "time"),
    ) else {
        return Vec::new();
    };
    ev.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .filter_map(|l| {
            let v: Vec<&str> = l.split_whitespace().collect();
            Some((v.get(time)?.parse().ok()?, v.get(index)?.parse().ok()?))
        })
        .collect()
}

/// The length of the vector of three `.ev` columns, as (time, length);
/// empty without them.
fn ev_length_series(ev: &str, columns: [&str; 3]) -> Vec<(f64, f64)> {
    let [x, y, z] = columns.map(|c| ev_series(ev, c));
    x.iter()
        .zip(&y)
        .zip(&z)
        .map(|((x, y), z)| (x.0, (x.1 * x.1 + y.1 * y.1 + z.1 * z.1).sqrt()))
        .collect()
}

/// One check of the quick run.
struct Check {
    name: &'static str,
    measured: String,
    passed: bool,
}

/// What a run to the first core can show (the issue's `--quick` checks):
/// the collapse reaches PHANTOM's first critical density on the free-fall
/// time (within 10%: the thermal and rotational support, alpha = 0.36 and
/// beta = 0.005, delay a uniform sphere's collapse by a few per cent), a
/// sink forms, every .ev value is finite, and mean h|div B|/|B| stays
/// under a stability guard. The guard is not PTB12's 1e-2, which the 4000
/// particles of --quick do not reach (docs/collapse.md: 0.082 measured by
/// 1.0 t_ff, falling with resolution): it is the measured 0.082 with a 20%
/// margin, so that a change which lets the error grow fails; the report
/// states the published criterion beside it.
const DIVERGENCE_GUARD: f64 = 0.1;

/// PTB12's bound on the mean h|div B|/|B| (reported, not asserted here).
const PUBLISHED_DIVERGENCE: f64 = 1e-2;

fn quick_checks(run: &CollapseRun) -> Vec<Check> {
    let mut checks = Vec::new();
    let rho_max = ev_series(&run.ev, "rhomax");
    let threshold = FIRST_CRITICAL_DENSITY / DENSITY_UNIT;
    let crossing = rho_max
        .iter()
        .find(|(_, rho)| *rho >= threshold)
        .map(|(t, _)| *t);
    checks.push(Check {
        name: "the first critical density is reached within 10% of t_ff",
        measured: match crossing {
            Some(t) => format!("at {:.4} t_ff", t / FREE_FALL),
            None => format!(
                "not reached by {:.4} t_ff (max {:.3e} g/cm^3)",
                run.t_end,
                rho_max.iter().map(|r| r.1).fold(0.0, f64::max) * DENSITY_UNIT
            ),
        },
        passed: crossing.is_some_and(|t| (t / FREE_FALL - 1.0).abs() < 0.1),
    });
    let sinks = ev_last(&run.ev, "nsink").unwrap_or(0.0);
    checks.push(Check {
        name: "a sink forms in the first core",
        measured: format!("{sinks} at the end"),
        passed: sinks >= 1.0,
    });
    let div_b = ev_series(&run.ev, "hdivB_mean");
    if !div_b.is_empty() {
        let worst = div_b.iter().map(|d| d.1).fold(0.0, f64::max);
        checks.push(Check {
            name: "mean h|div B|/|B| stays under the stability guard 0.1",
            measured: format!(
                "at most {worst:.3e} (PTB12's {PUBLISHED_DIVERGENCE:e}: {})",
                if worst < PUBLISHED_DIVERGENCE {
                    "met"
                } else {
                    "not met at this resolution"
                }
            ),
            passed: worst < DIVERGENCE_GUARD,
        });
    }
    let finite = run
        .ev
        .lines()
        .filter(|l| !l.starts_with('#'))
        .flat_map(|l| l.split_whitespace())
        .all(|v| v.parse::<f64>().is_ok_and(f64::is_finite));
    checks.push(Check {
        name: "every .ev value is finite",
        measured: if finite {
            "yes".into()
        } else {
            "no: NaN or inf".into()
        },
        passed: finite,
    });
    checks
}

/// A CSV table's rows (`analyse outflow`'s, `analyse divb`'s) as
/// (column name -> value) maps in order.
fn csv_rows(csv: &str) -> Vec<Vec<(String, f64)>> {
    let mut lines = csv.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(str::to_string)
        .collect();
    lines
        .map(|l| {
            names
                .iter()
                .cloned()
                .zip(l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)))
                .collect()
        })
        .collect()
}

fn value(row: &[(String, f64)], name: &str) -> f64 {
    row.iter()
        .find(|(n, _)| n == name)
        .map_or(f64::NAN, |(_, v)| *v)
}

/// The momentum's change over the run split into the SPH forces' net
/// impulse (the `.ev`'s `dpx_sph` ..., with either steps) and the rest
/// (gravity: the tree's non-pairwise forces and the sinks'); empty
/// without those columns.
fn momentum_budget(ev: &str) -> String {
    let last = |c: &str| ev_last(ev, c).unwrap_or(f64::NAN);
    let first = |c: &str| ev_series(ev, c).first().map_or(f64::NAN, |s| s.1);
    if !ev_columns(ev).contains(&"dpx_sph") {
        return String::new();
    }
    let change: Vec<f64> = ["px", "py", "pz"].map(|c| last(c) - first(c)).to_vec();
    let sph: Vec<f64> = ["dpx_sph", "dpy_sph", "dpz_sph"].map(last).to_vec();
    let length = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let rest: Vec<f64> = change.iter().zip(&sph).map(|(c, s)| c - s).collect();
    if sph.iter().all(|v| v.is_finite()) {
        format!(
            " Of the momentum's change over the run (|p - p(0)| = {:.2e} code units) the SPH \
             forces' net impulse is {:.2e} (the pairs' halves taken at different times with \
             individual steps, and the tensile correction) and the rest {:.2e} (gravity: the \
             tree's non-pairwise forces, the sinks').",
            length(&change),
            length(&sph),
            length(&rest)
        )
    } else {
        " The SPH forces' share of the momentum's change is unknown (a leg written without the \
         `dpx_sph` columns)."
            .to_string()
    }
}

/// DIR/report.md.
fn write_report(args: &CollapseArgs, run: &CollapseRun, checks: &[Check]) -> Result<()> {
    let rows = csv_rows(&run.outflow_csv);
    let mut table = format!(
        "| t (t_ff) | t (yr) | rho_max (g/cm^3) | mean h\\|div B\\|/\\|B\\| | the same above {FIRST_CRITICAL_DENSITY:e} g/cm^3 | \\|p\\| (code) | the SPH forces' share \\|dp_sph\\| | \
         v_max above / below (km/s) | mass-weighted v above / below (km/s) | outflow mass (Msun) | \
         opening angle above / below (deg) | \\|p\\| / outflow momentum |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let rho = ev_series(&run.ev, "rhomax");
    let div_b = ev_series(&run.ev, "hdivB_mean");
    let dense_div_b: Vec<(f64, f64)> = run
        .dense_divergence_csv
        .as_deref()
        .map(csv_rows)
        .unwrap_or_default()
        .iter()
        .map(|r| (value(r, "time"), value(r, "mean")))
        .collect();
    let momentum = ev_length_series(&run.ev, ["px", "py", "pz"]);
    let sph_impulse = ev_length_series(&run.ev, ["dpx_sph", "dpy_sph", "dpz_sph"]);
    // The .ev row nearest a snapshot's time.
    let at = |series: &[(f64, f64)], t: f64| {
        series
            .iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .map_or(f64::NAN, |s| s.1)
    };
    let mut peak_speed = 0.0f64;
    // The issue's momentum criterion at the last snapshot with an outflow,
    // and what its field holds there.
    let mut last_ratio = None;
    let mut last_field = None;
    for row in &rows {
        let t = value(row, "time");
        let outflow_momentum = value(row, "momentum_msun_km_s");
        let ratio = at(&momentum, t) * velocity_unit_km_s() / outflow_momentum;
        // Before the first core the centre is the densest particle of a
        // nearly uniform sphere, anywhere in it: what moves away from it is
        // the cloud's own flow, not an outflow (0.52 km/s at 0.08 t_ff in
        // the no-field run at 30000), so it is not counted.
        let has_core = value(row, "centre_is_sink") > 0.0
            || at(&rho, t) * DENSITY_UNIT >= FIRST_CRITICAL_DENSITY;
        let ratio_cell = if has_core && outflow_momentum > 0.0 {
            last_ratio = Some((t, ratio));
            last_field = Some(
                [
                    "above_toroidal_fraction",
                    "below_toroidal_fraction",
                    "above_magnetic_to_kinetic",
                    "below_magnetic_to_kinetic",
                ]
                .map(|c| value(row, c)),
            );
            format!("{:.1}%", 100.0 * ratio)
        } else {
            "-".to_string()
        };
        let outflow_cells = if has_core {
            peak_speed =
                peak_speed.max(value(row, "above_max_km_s").max(value(row, "below_max_km_s")));
            format!(
                "{:.2} / {:.2} | {:.2} / {:.2} | {:.2e} | {:.1} / {:.1}",
                value(row, "above_max_km_s"),
                value(row, "below_max_km_s"),
                value(row, "above_mean_km_s"),
                value(row, "below_mean_km_s"),
                value(row, "above_mass_msun") + value(row, "below_mass_msun"),
                value(row, "above_angle_deg"),
                value(row, "below_angle_deg"),
            )
        } else {
            "- | - | - | -".to_string()
        };
        // NaN ("-"): no such column (without a field, mu = inf, no
        // divergence; a leg written before dp*_sph) or no gas that dense yet.
        let cell = |value: f64| {
            if value.is_finite() {
                format!("{value:.2e}")
            } else {
                "-".to_string()
            }
        };
        let (div_b_cell, dense_cell, sph_cell) = (
            cell(at(&div_b, t)),
            cell(at(&dense_div_b, t)),
            cell(at(&sph_impulse, t)),
        );
        table += &format!(
            "| {:.3} | {:.0} | {:.2e} | {} | {} | {:.2e} | {} | {} | {} |\n",
            t / FREE_FALL,
            value(row, "time_yr"),
            at(&rho, t) * DENSITY_UNIT,
            div_b_cell,
            dense_cell,
            at(&momentum, t),
            sph_cell,
            outflow_cells,
            ratio_cell,
        );
    }
    let momentum_line = match last_ratio {
        Some((t, ratio)) => format!(
            "Total momentum against the outflow's at {:.3} t_ff: {:.1}% (PTB12's \
             criterion, PHYSICS_REFERENCE.md §11: well below 1%).",
            t / FREE_FALL,
            100.0 * ratio
        ),
        None => "No outflow, so no momentum criterion to judge.".to_string(),
    };
    let budget_line = momentum_budget(&run.ev);
    let field_line = match last_field {
        Some([up, down, up_ratio, down_ratio]) if up.is_finite() || down.is_finite() => format!(
            " Its field there: the toroidal share of its magnetic energy {up:.2} above, \
             {down:.2} below; magnetic over kinetic energy {up_ratio:.2} / {down_ratio:.2} \
             (PTB12's jet is driven by the wound-up, toroidal field)."
        ),
        _ => String::new(),
    };
    let cost = match run.updates {
        Some(updates) if !run.run_seconds.is_finite() => format!(
            "{updates:.3e} particle updates; the wall time is unknown (a leg was stopped \
             before its end and wrote none)."
        ),
        Some(updates) => format!(
            "{:.0} s of wall time for {updates:.3e} particle updates: {:.3e} updates per second.",
            run.run_seconds,
            updates / run.run_seconds
        ),
        None => format!(
            "{:.0} s of wall time (the .ev of global steps counts no particle updates).",
            run.run_seconds
        ),
    };
    let check_lines: String = checks
        .iter()
        .map(|c| {
            format!(
                "- {} {}: {}\n",
                if c.passed { "PASS" } else { "FAIL" },
                c.name,
                c.measured
            )
        })
        .collect();
    let mu = if args.mu.is_infinite() {
        "inf (no field)".to_string()
    } else {
        format!("{}", args.mu)
    };
    let report = format!(
        r#"# Magnetised collapse to the first core (the seed's Fig. 1): phantom-rs report

Made by `cargo xtask collapse-jet --particles {n} --mu {mu_arg} --divergence {div} --timesteps {timesteps} --t-end {t_end}{quick}`
(this page, `outflow.csv`, the maps, the run's `magnetised-collapse.ev`, its
scene `magnetised-collapse.toml` and snapshots `magnetised-collapse_NNNNN.h5`).

Price, Tricco & Bate (2012, MNRAS 423, L45): a 1 Msun sphere of radius 4e16 cm
in solid-body rotation (1.77e-13 rad/s) threaded by a uniform field along the
axis (mass-to-flux ratio mu = {mu}), c_s = 2.19e4 cm/s, in a medium 30 times
less dense; PHANTOM's barotropic EOS, self-gravity, sinks above 1e-10 g/cm^3,
{div}. {n} particles in the sphere (PTB12: about 1e6, {gap:.0} times more).
t_ff = 2.44e4 yr; run to {t_end} t_ff.

Published (PTB12; PHYSICS_REFERENCE.md §11): a bipolar, collimated jet of 2-7
km/s, opening angle <= 10 degrees, at 1.1-1.3 t_ff; mean h|div B|/|B| <= 1e-2.

## Time series (one row per snapshot)

Outflow: gas within 2500 au of the first core (the most massive sink, else
the densest particle) and more than 20 au off its disc plane, moving away
from it faster than 0.5 km/s in the core's frame; the opening angle holds 90% of its mass;
none is counted before the first core (no sink, rho_max below {critical:e} g/cm^3: "-")
(`phantom-rs analyse outflow`, `sph_analysis::outflow`). |p| is the total
momentum of gas and sinks (zero at t = 0 to round-off), code units
({velocity_unit:.3} km/s each, against the outflow's momentum in the last column);
|dp_sph| the net impulse the SPH forces' kicks gave since t = 0 (the `.ev`'s
`dp*_sph`: the tensile correction's, and with individual steps the pairs'
halves taken at different times; the rest of |p| is gravity's).
The divergence error is the mean over all the gas (the `.ev`'s) and over the
gas above the first critical density, {critical:e} g/cm^3 (the first core and its
disc, where the outflow is launched; `phantom-rs analyse divb
--min-density`, `divb_dense.csv`).

{table}
Largest outflow speed seen: {peak_speed:.2} km/s. {momentum_line}{budget_line}{field_line}

## Maps of the last snapshot

Edge-on (along y) and face-on (along z), 1000 au across about the core:
![edge-on](edge_on_core.png) ![face-on](face_on_core.png)

The cloud, edge-on, 2 R across: ![cloud](edge_on_cloud.png)

## Cost

{cost}

## Checks (`--quick` asserts them)

{check_lines}"#,
        n = run.particles,
        mu_arg = args.mu,
        div = args.divergence,
        timesteps = run.timesteps,
        velocity_unit = velocity_unit_km_s(),
        t_end = run.t_end,
        quick = if args.quick { " --quick" } else { "" },
        gap = 1e6 / run.particles as f64,
        critical = FIRST_CRITICAL_DENSITY,
    );
    let path = run.dir.join("report.md");
    std::fs::write(&path, report)?;
    eprintln!("xtask: wrote {}", path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The report's momentum ratio converts code momentum with this unit:
    /// sqrt(G Msun / 4e16 cm) = 5.760e4 cm/s (by hand, CODATA 2018's G).
    #[test]
    fn the_velocity_unit_is_the_presets() {
        let v = velocity_unit_km_s();
        assert!((v / 0.57600 - 1.0).abs() < 1e-4, "{v} km/s");
    }

    /// The rows of an .ev text as numbers (NaN compared as equal).
    fn rows_of(text: &str) -> Vec<Vec<String>> {
        text.lines()
            .skip(1)
            .map(|l| {
                l.split_whitespace()
                    .map(|v| format!("{:e}", v.parse::<f64>().unwrap()))
                    .collect()
            })
            .collect()
    }

    fn rows(table: &[&[f64]]) -> Vec<Vec<String>> {
        table
            .iter()
            .map(|r| r.iter().map(|v| format!("{v:e}")).collect())
            .collect()
    }

    /// A resumed leg's rows replace the earlier legs' from its first time
    /// on; its per-leg counts continue the earlier legs' (their last row at
    /// or before its start); the header is the last leg's.
    #[test]
    fn the_legs_of_a_run_join_into_one_ev() {
        let first = "#[01 time] [02 updates]\n0.0E0 0.0E0\n1.0E0 1.0E1\n2.0E0 2.0E1\n".to_string();
        let second = "#[01 time] [02 updates]\n1.5E0 0.0E0\n3.0E0 3.0E1\n".to_string();
        let joined = join_ev(&[first.clone(), second]);
        assert!(joined.text.starts_with("#[01 time] [02 updates]\n"));
        // The first leg's updates up to the second's start (10; its row
        // at 2.0 was replaced), then the second's own on top.
        assert_eq!(
            rows_of(&joined.text),
            rows(&[&[0.0, 0.0], &[1.0, 10.0], &[1.5, 10.0], &[3.0, 40.0]])
        );
        assert_eq!(joined.updates, Some(40.0));
        // One leg: kept as written.
        let alone = join_ev(std::slice::from_ref(&first));
        assert_eq!((alone.text, alone.updates), (first.clone(), Some(20.0)));
        let global = "#[01 time] [02 step]\n0.0E0 0.0E0\n".to_string();
        assert_eq!(join_ev(&[global]).updates, None);
        // Resumed from a restart at a row's time (as a run's restarts are):
        // that row's count is the offset.
        let at_row = "#[01 time] [02 updates]\n1.0E0 0.0E0\n3.0E0 5.0E0\n".to_string();
        let joined = join_ev(&[first.clone(), at_row]);
        assert_eq!(
            rows_of(&joined.text),
            rows(&[&[0.0, 0.0], &[1.0, 10.0], &[3.0, 15.0]])
        );
        // A leg from a build with columns more (the SPH impulse): the
        // earlier rows are laid out by name under its header, NaN where
        // they have no value, and the run's impulse is unknown (NaN).
        let newer = "#[01 time] [02 dpx_sph] [03 updates]\n2.5E0 7.0E0 5.0E0\n".to_string();
        let joined = join_ev(&[first, newer]);
        assert!(
            joined
                .text
                .starts_with("#[01 time] [02 dpx_sph] [03 updates]\n")
        );
        let nan = f64::NAN;
        assert_eq!(
            rows_of(&joined.text),
            rows(&[
                &[0.0, nan, 0.0],
                &[1.0, nan, 10.0],
                &[2.0, nan, 20.0],
                &[2.5, nan, 25.0]
            ])
        );
        assert_eq!(joined.updates, Some(25.0));
        // A leg with no header (a truncated file): no panic.
        let headless = join_ev(&["".to_string(), "1.0E0 2.0E0\n".to_string()]);
        assert_eq!(headless.updates, None);
    }

    /// The report's momentum budget: the change of p against the SPH
    /// impulse, the rest as the difference; nothing for global steps; an
    /// unknown share where a leg lacked the columns.
    #[test]
    fn the_momentum_budget_splits_the_change_of_p() {
        let ev = "#[01 time] [02 px] [03 py] [04 pz] [05 dpx_sph] [06 dpy_sph] [07 dpz_sph]\n\
                  0.0E0 1.0E0 0.0E0 0.0E0 0.0E0 0.0E0 0.0E0\n\
                  1.0E0 4.0E0 4.0E0 0.0E0 3.0E0 0.0E0 0.0E0\n";
        let line = momentum_budget(ev);
        // |dp| = |(3, 4, 0)| = 5; the SPH forces' 3; the rest |(0, 4, 0)| = 4.
        assert!(line.contains("= 5.00e0 code units"), "{line}");
        assert!(line.contains("impulse is 3.00e0"), "{line}");
        assert!(line.contains("rest 4.00e0"), "{line}");
        assert_eq!(momentum_budget("#[01 time] [02 px]\n0.0E0 0.0E0\n"), "");
        let unknown = ev.replace("3.0E0 0.0E0 0.0E0\n", "NaN 0.0E0 0.0E0\n");
        assert!(momentum_budget(&unknown).contains("unknown"));
    }

    #[test]
    fn the_scene_edits_keep_the_rest() {
        let scene = "name = \"x\"\n[problem]\ntype = \"magnetised-collapse\"\nmu = 5.0\n\
                     [run]\nend_time = 1.0\ntimesteps = \"auto\"\n[mhd]\ndivergence = \"cleaning\"\n[mhd.cleaning]\nsigma = 1.0\n\
                     [gravity]\ntheta = 0.5\n";
        let edits = SceneEdits {
            mu: 10.0,
            divergence: "source-term",
            timesteps: Some("global"),
            end_time: 2.0,
        };
        let edited = edit_scene(scene, &edits);
        assert!(edited.contains("mu = 10.0\n"));
        assert!(edited.contains("end_time = 2\n"));
        assert!(edited.contains("timesteps = \"global\"\n"));
        assert_eq!(scene_timesteps(&edited).as_deref(), Some("global"));
        let kept = edit_scene(
            scene,
            &SceneEdits {
                timesteps: None,
                ..edits
            },
        );
        assert_eq!(scene_timesteps(&kept).as_deref(), Some("auto"));
        assert!(edited.contains("divergence = \"source-term\"\n"));
        let without = edit_scene(
            scene,
            &SceneEdits {
                mu: f64::INFINITY,
                ..edits
            },
        );
        assert!(without.contains("mu = inf\n"));
        assert!(!without.contains("[mhd") && !without.contains("sigma"));
        assert!(without.contains("[gravity]\ntheta = 0.5\n"));
    }
}
