//! The command line end to end: setup writes a complete scene, run writes the
//! .ev file, bad scenes are refused with the key and line, and 1 and 2 threads
//! write bit-identical .ev files.

use std::path::{Path, PathBuf};
use std::process::Command;

fn binary() -> Command {
    Command::new(env!("CARGO_BIN_EXE_phantom-rs"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("phantom-rs-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(args: &[&str], dir: &Path) -> std::process::Output {
    binary().args(args).current_dir(dir).output().unwrap()
}

/// `run` of `args` then `extra`, which must succeed (its stderr the message).
fn run_ok(args: &[&str], extra: &[&str], dir: &Path) -> std::process::Output {
    let all: Vec<&str> = args.iter().chain(extra).copied().collect();
    let out = run(&all, dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn setup_then_run_writes_an_ev_file() {
    let dir = scratch("sod");
    let out = run(
        &["setup", "sod", "--resolution", "16", "-o", "sod.toml"],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(dir.join("sod.toml")).unwrap();
    assert!(
        text.contains("resolution = 16") && text.contains("conductivity = 1.0"),
        "{text}"
    );
    let text = text.replace("end_time = 0.2", "end_time = 0.01");
    std::fs::write(dir.join("sod.toml"), text).unwrap();
    let out = run(&["run", "sod.toml", "--output-dir", "out"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ev = std::fs::read_to_string(dir.join("out/sod.ev")).unwrap();
    let header = ev.lines().next().unwrap();
    assert!(
        header.starts_with("#") && header.contains("time") && header.contains("etot"),
        "{header}"
    );
    assert!(ev.lines().count() > 2);
    // A second run does not overwrite the first .ev file.
    let out = run(&["run", "sod.toml", "--output-dir", "out"], &dir);
    assert!(out.status.success());
    assert!(dir.join("out/sod_01.ev").exists());
    // The time series plots; a mistyped column is named with the ones there are.
    let out = run(
        &[
            "analyse",
            "ev",
            "out/sod.ev",
            "--columns",
            "ekin,etherm",
            "--plot",
            "ev.png",
        ],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(png_size(&dir.join("ev.png")), (800, 500));
    let out = run(&["analyse", "ev", "out/sod.ev", "--columns", "ekinn"], &dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("`ekinn`") && stderr.contains("etot"),
        "{stderr}"
    );
}

#[test]
fn bad_input_is_refused_with_the_key_and_line() {
    let dir = scratch("bad");
    let cases = [
        (
            "name = \"x\"\n[problem]\ntype = \"sod\"\nresolution = 16\n[run]\nend_tme = 0.1\n",
            "end_tme",
            "line 6",
        ),
        (
            "name = \"x\"\n[problem]\ntype = \"sod\"\nresolution = 16\n[physics]\nhfact = 9.0\n[run]\nend_time = 0.1\n",
            "physics.hfact",
            "line 6",
        ),
        (
            "name = \"x\"\n[problem]\ntype = \"sod\"\nresolution = 16\n[physics]\neos = { type = \"adiabatic\", gamma = -2.0 }\n[run]\nend_time = 0.1\n",
            "physics.eos.gamma",
            "line 6",
        ),
        (
            "name = \"x\"\n[problem]\ntype = \"uniform\"\ncells = 8\n[physics]\neos = { type = \"isothermal\", sound_speed = 1.0 }\nconductivity = 1.0\n[run]\nend_time = 0.1\n",
            "physics.conductivity",
            "line 7",
        ),
        (
            "name = \"x\"\n[problem]\ntype = \"sod\"\nresolution = 16\n[physics.timestep]\ncourant = 2.0\n[run]\nend_time = 0.1\n",
            "courant",
            "line 6",
        ),
        // Inside the tagged [problem] table: the key, not the table.
        (
            "name = \"x\"\n[problem]\ntype = \"sod\"\nresolution = -1\n[run]\nend_time = 0.1\n",
            "`problem.resolution`",
            "line 4",
        ),
        (
            "name = \"x\"\n[problem]\ntype = \"uniform\"\ncells = 8\nvelocity = [1.0, \"a\", 0.0]\n[run]\nend_time = 0.1\n",
            "`problem.velocity`",
            "line 5",
        ),
    ];
    for (scene, key, line) in cases {
        std::fs::write(dir.join("bad.toml"), scene).unwrap();
        let out = run(&["run", "bad.toml"], &dir);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "accepted:\n{scene}");
        assert!(
            stderr.contains(key) && stderr.contains(line),
            "{key} / {line} not in: {stderr}"
        );
    }
    // A preset's bad value is refused by `setup`, with its key.
    let out = run(&["setup", "sod", "--resolution", "0", "-o", "z.toml"], &dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("problem.resolution"),
        "{stderr}"
    );
    assert!(!dir.join("z.toml").exists());
    let out = run(&["setup", "sodd"], &dir);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("sodd"));
    let out = run(&["run", "missing.toml"], &dir);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("missing.toml"));
}

#[test]
fn one_and_two_threads_write_identical_ev_files() {
    let dir = scratch("threads");
    // The default loop form of each: single loop (isothermal uniform gas in
    // motion) and two-pass (Sod, with conductivity).
    for (problem, end) in [("uniform", "0.1"), ("sod", "0.2")] {
        let out = run(
            &["setup", problem, "--resolution", "12", "-o", "scene.toml"],
            &dir,
        );
        assert!(out.status.success());
        let text = std::fs::read_to_string(dir.join("scene.toml")).unwrap();
        let text = text
            .replace(&format!("end_time = {end}"), "end_time = 0.02")
            .replace("velocity = [0.0, 0.0, 0.0]", "velocity = [0.3, -0.2, 0.1]");
        std::fs::write(dir.join("scene.toml"), text).unwrap();
        let mut files = Vec::new();
        for threads in ["1", "2"] {
            let out_dir = format!("t{threads}-{problem}");
            let out = run(
                &[
                    "run",
                    "scene.toml",
                    "--threads",
                    threads,
                    "--output-dir",
                    &out_dir,
                ],
                &dir,
            );
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            files.push(std::fs::read(dir.join(&out_dir).join(format!("{problem}.ev"))).unwrap());
        }
        assert_eq!(
            files[0], files[1],
            "{problem}: .ev differs between 1 and 2 threads"
        );
    }
}

#[test]
fn snapshots_are_written_on_the_requested_cadence() {
    let dir = scratch("snapshots");
    let out = run(
        &["setup", "uniform", "--resolution", "8", "-o", "u.toml"],
        &dir,
    );
    assert!(out.status.success());
    let text = std::fs::read_to_string(dir.join("u.toml")).unwrap();
    let text = text
        .replace("end_time = 0.1", "end_time = 0.03")
        .replace("# snapshot_every = 0.05", "snapshot_every = 0.01");
    std::fs::write(dir.join("u.toml"), text).unwrap();
    let out = run(&["run", "u.toml", "--output-dir", "out"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // t = 0, 0.01, 0.02 and the end 0.03.
    for (index, time) in [(0, 0.0), (1, 0.01), (2, 0.02), (3, 0.03)] {
        let path = dir.join(format!("out/uniform_{index:05}.h5"));
        let (meta, particles) = sph_io::snapshot::read(&path).unwrap();
        assert!(
            (meta.time - time).abs() < 1e-12,
            "{}: t = {}",
            path.display(),
            meta.time
        );
        assert_eq!(particles.len(), 512);
        assert!(meta.scene.contains("snapshot_every = 0.01"));
    }
    assert!(!dir.join("out/uniform_00004.h5").exists());
}

#[test]
fn converts_a_phantom_dump_to_hdf5() {
    let Some(dump) = phantom_rs_validation::shared_fixture("phantom/turb32_developed.dump") else {
        return;
    };
    let dir = scratch("convert");
    let out = run(&["convert", dump.to_str().unwrap(), "-o", "turb.h5"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (meta, particles) = sph_io::snapshot::read(&dir.join("turb.h5")).unwrap();
    let original = sph_io::phantom::read(&dump).unwrap();
    assert_eq!(particles.len(), 32768);
    assert!((meta.time - 0.075).abs() < 1e-12);
    let x = original.array("x").unwrap();
    let h = original.array("h").unwrap();
    for i in 0..particles.len() {
        assert_eq!(particles.position[i].x, x[i]);
        let rho = particles.mass[i] * (1.2 / h[i]).powi(3);
        assert!((particles.density[i] / rho - 1.0).abs() < 1e-14);
    }
    // And back to PHANTOM's format: the same arrays PHANTOM wrote (h is
    // real*4 in both), ids included.
    let out = run(
        &["convert", "turb.h5", "--to", "phantom", "-o", "turb_again"],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let again = sph_io::phantom::read(&dir.join("turb_again")).unwrap();
    for tag in ["iorig", "x", "y", "z", "vx", "vy", "vz", "h", "alpha"] {
        assert_eq!(again.array(tag), original.array(tag), "{tag}");
    }
    assert_eq!(
        again.header_real("massoftype"),
        original.header_real("massoftype")
    );
    assert_eq!(again.header_real("time"), original.header_real("time"));
    assert_eq!(again.header_int("ieos"), Some(1));
    // Converting a file to its own format is refused.
    let out = run(
        &["convert", "turb.h5", "--to", "hdf5", "-o", "same.h5"],
        &dir,
    );
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("already"));
    let out = run(&["convert", "no-such.dump", "-o", "x.h5"], &dir);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("no-such.dump"));
    assert!(!dir.join("x.h5").exists());
}

/// A Sedov scene of 16^3 particles running to `end_time`, snapshots every 0.5.
/// `setup <problem>` into `dir/file` with its end time cut from 0.1 to
/// 0.02; returns the scene's text.
fn short_scene(dir: &Path, problem: &str, resolution: usize, file: &str) -> String {
    let out = run(
        &[
            "setup",
            problem,
            "--resolution",
            &resolution.to_string(),
            "-o",
            file,
        ],
        dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(dir.join(file))
        .unwrap()
        .replace("end_time = 0.1", "end_time = 0.02");
    std::fs::write(dir.join(file), &text).unwrap();
    text
}

/// Without `snapshot_every` a run still leaves its last state (as PHANTOM
/// dumps it), unless `final_snapshot = false`.
#[test]
fn a_run_writes_its_final_snapshot_unless_told_not_to() {
    let dir = scratch("final-snapshot");
    let text = short_scene(&dir, "uniform", 8, "u.toml");
    assert!(text.contains("final_snapshot = true"), "{text}");
    std::fs::write(
        dir.join("off.toml"),
        text.replace("final_snapshot = true", "final_snapshot = false"),
    )
    .unwrap();
    let out = run(&["run", "u.toml", "--output-dir", "on", "-q"], &dir);
    assert!(out.status.success());
    let (meta, particles) = sph_io::snapshot::read(&dir.join("on/uniform_00000.h5")).unwrap();
    assert!((meta.time - 0.02).abs() < 1e-12, "t = {}", meta.time);
    assert_eq!(particles.len(), 512);
    assert_eq!(snapshots_in(&dir.join("on")), ["uniform_00000.h5"]);
    let out = run(&["run", "off.toml", "--output-dir", "off", "-q"], &dir);
    assert!(out.status.success());
    assert!(snapshots_in(&dir.join("off")).is_empty());
}

/// In a batch job (stderr not a terminal) progress lines come every
/// `--progress-every` seconds with the time, dt, step, rate and ETA, and the
/// run ends with a timing summary by phase; `--log-format json` gives the
/// same records as JSON lines and `--quiet` nothing.
#[test]
fn a_batch_job_logs_progress_lines_and_a_timing_summary() {
    let dir = scratch("batch-log");
    short_scene(&dir, "sedov", 12, "s.toml");
    let log = |extra: &[&str], out_dir: &str| {
        let out = run_ok(&["run", "s.toml", "--output-dir", out_dir], extra, &dir);
        String::from_utf8(out.stderr).unwrap()
    };
    let human = log(&["--progress-every", "1e-3"], "human");
    let progress: Vec<&str> = human
        .lines()
        .filter(|l| l.starts_with("progress: "))
        .collect();
    assert!(progress.len() >= 2, "{human}");
    for key in ["t = ", "dt = ", "step ", "particle updates/s", "ETA "] {
        assert!(progress[0].contains(key), "{key}: {}", progress[0]);
    }
    assert!(!human.contains('\r'), "no in-place redraw in a file");
    assert!(human.contains("timing by phase"), "{human}");
    for phase in ["grid", "density", "force", "integration", "I/O", "other"] {
        assert!(
            human
                .lines()
                .any(|l| l.trim_start().starts_with(phase) && l.ends_with('%')),
            "{phase}: {human}"
        );
    }
    let json = log(
        &["--progress-every", "1e-3", "--log-format", "json"],
        "json",
    );
    let records: Vec<&str> = json.lines().filter(|l| l.starts_with('{')).collect();
    assert!(records.len() >= 3, "{json}");
    assert!(records.iter().all(|l| l.ends_with('}')), "{json}");
    assert!(records[0].starts_with("{\"event\":\"progress\""), "{json}");
    assert!(
        records.last().unwrap().starts_with("{\"event\":\"timing\""),
        "{json}"
    );
    assert_eq!(log(&["--quiet"], "quiet"), "");
}

/// PHANTOM's Sedov blast at 16^3 in `dir/s.toml`, with `timesteps` as
/// `[run] timesteps` (the default, "auto", gives individual ones).
fn sedov_scene(dir: &Path, end_time: f64, restart_minutes: f64, timesteps: &str) {
    let out = run(
        &["setup", "sedov", "--resolution", "16", "-o", "s.toml"],
        dir,
    );
    assert!(out.status.success());
    let text = std::fs::read_to_string(dir.join("s.toml")).unwrap();
    let text = text
        .replace("end_time = 0.1", &format!("end_time = {end_time:?}"))
        .replace("# snapshot_every = 0.05", "snapshot_every = 0.5 #")
        .replace(
            "restart_every_minutes = 30.0",
            &format!("restart_every_minutes = {restart_minutes:?}"),
        )
        .replace(
            "timesteps = \"auto\"",
            &format!("timesteps = \"{timesteps}\""),
        );
    assert!(text.contains("snapshot_every = 0.5"), "{text}");
    assert!(
        text.contains(&format!("timesteps = \"{timesteps}\"")),
        "{text}"
    );
    std::fs::write(dir.join("s.toml"), text).unwrap();
}

fn snapshots_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".h5") && !n.contains("restart"))
        .collect();
    names.sort();
    names
}

/// With global steps the run stops after the step it is in when the
/// signal comes.
#[test]
fn sigterm_leaves_a_restart_that_continues_bit_for_bit() {
    sigterm_and_continue("global");
}

/// With individual steps (the default) it stops where the bins next
/// synchronise (here the next output time), and the restart carries the
/// bins.
#[test]
fn sigterm_with_individual_steps_leaves_a_restart_that_continues_bit_for_bit() {
    sigterm_and_continue("auto");
}

fn sigterm_and_continue(timesteps: &str) {
    let dir = scratch(&format!("sigterm-{timesteps}"));
    sedov_scene(&dir, 2.0, 30.0, timesteps);
    // The reference: straight through.
    let out = run(
        &[
            "run",
            "s.toml",
            "--output-dir",
            "straight",
            "--threads",
            "2",
        ],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Stopped by SIGTERM once it is well under way.
    let child = binary()
        .args(["run", "s.toml", "--output-dir", "stopped", "--threads", "2"])
        .current_dir(&dir)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Well under way: 30 rows of the .ev file (a row per step) with global
    // steps; with individual ones (rows only where the bins synchronise)
    // the first output after t = 0.
    let ev = dir.join("stopped/sedov.ev");
    let first_output = dir.join("stopped/sedov_00001.h5");
    let under_way = || match timesteps {
        "global" => std::fs::read_to_string(&ev).map_or(0, |t| t.lines().count()) >= 30,
        _ => first_output.exists(),
    };
    let started = std::time::Instant::now();
    while !under_way() {
        assert!(started.elapsed().as_secs() < 60, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(128 + 15), "{stderr}");
    let restart = dir.join("stopped/sedov_restart_00000.h5");
    assert!(
        stderr.contains("continue with: phantom-rs restart")
            && stderr.contains("sedov_restart_00000.h5"),
        "{stderr}"
    );
    let (meta, _) = sph_io::snapshot::read(&restart).unwrap();
    assert!(
        meta.time > 0.0 && meta.time < 2.0,
        "stopped at t = {}",
        meta.time
    );
    // Continued on one thread: the same snapshots, bit for bit.
    let out = run(
        &[
            "restart",
            restart.to_str().unwrap(),
            "--output-dir",
            "stopped",
            "--threads",
            "1",
        ],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let names = snapshots_in(&dir.join("straight"));
    assert_eq!(names.len(), 5, "t = 0, 0.5, 1, 1.5, 2: {names:?}");
    assert_eq!(snapshots_in(&dir.join("stopped")), names);
    for name in &names {
        let (ma, a) = sph_io::snapshot::read(&dir.join("straight").join(name)).unwrap();
        let (mb, b) = sph_io::snapshot::read(&dir.join("stopped").join(name)).unwrap();
        assert_eq!(ma.time, mb.time, "{name}");
        assert_eq!(a, b, "{name}: the restarted run differs");
    }
}

#[test]
fn the_last_two_restarts_are_kept() {
    let dir = scratch("keep-two");
    // A restart after every step (1e-6 minutes of wall clock; global steps,
    // as individual ones write restarts only where the bins synchronise).
    sedov_scene(&dir, 0.1, 1e-6, "global");
    let out = run(&["run", "s.toml", "--output-dir", "out"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut restarts: Vec<String> = std::fs::read_dir(dir.join("out"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("restart"))
        .collect();
    restarts.sort();
    assert_eq!(restarts.len(), 2, "{restarts:?}");
    let index = |n: &str| n["sedov_restart_".len()..][..5].parse::<u32>().unwrap();
    assert!(index(&restarts[0]) > 3, "{restarts:?}");
    assert_eq!(index(&restarts[1]), index(&restarts[0]) + 1);
    let (meta, _) = sph_io::snapshot::read(&dir.join("out").join(&restarts[1])).unwrap();
    assert!((meta.time - 0.1).abs() < 1e-12);
}

#[test]
fn a_restart_from_another_scene_or_a_damaged_file_is_refused() {
    let dir = scratch("restart-refused");
    sedov_scene(&dir, 0.05, 30.0, "auto");
    let out = run(&["run", "s.toml", "--output-dir", "out"], &dir);
    assert!(out.status.success());
    let restart = dir.join("out/sedov_restart_00000.h5");
    assert!(restart.exists());
    let before = snapshots_in(&dir.join("out"));
    // Another kernel: refused, naming the key and both values.
    let text = std::fs::read_to_string(dir.join("s.toml")).unwrap();
    std::fs::write(
        dir.join("other.toml"),
        text.replace("kernel = \"cubic\"", "kernel = \"quintic\""),
    )
    .unwrap();
    let out = run(
        &[
            "run",
            "other.toml",
            "--restart",
            restart.to_str().unwrap(),
            "--output-dir",
            "out",
        ],
        &dir,
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("sedov_restart_00000.h5")
            && stderr.contains("physics.kernel")
            && stderr.contains("quintic"),
        "{stderr}"
    );
    // A longer end time is allowed: only [run] changed.
    std::fs::write(
        dir.join("longer.toml"),
        text.replace("end_time = 0.05", "end_time = 0.06"),
    )
    .unwrap();
    let out = run(
        &[
            "run",
            "longer.toml",
            "--restart",
            restart.to_str().unwrap(),
            "--output-dir",
            "longer",
        ],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A plain snapshot, a truncated restart: errors naming the file.
    let snapshot = dir.join("out").join(&before[0]);
    let out = run(&["restart", snapshot.to_str().unwrap()], &dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("not a restart"),
        "{stderr}"
    );
    let bytes = std::fs::read(&restart).unwrap();
    let cut = dir.join("cut_restart.h5");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = run(
        &["restart", cut.to_str().unwrap(), "--output-dir", "out"],
        &dir,
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("cut_restart.h5"),
        "{stderr}"
    );
    // Nothing in the output directory was touched by the refusals.
    assert_eq!(snapshots_in(&dir.join("out")), before);
    assert!(!dir.join("out/sedov_01.ev").exists());
}

#[test]
fn sigkill_during_a_snapshot_write_leaves_every_final_file_readable() {
    let dir = scratch("sigkill");
    // A snapshot after every step (an output time every 1e-3).
    sedov_scene(&dir, 1.0, 30.0, "auto");
    let text = std::fs::read_to_string(dir.join("s.toml"))
        .unwrap()
        .replace("snapshot_every = 0.5", "snapshot_every = 0.001");
    std::fs::write(dir.join("s.toml"), text).unwrap();
    let mut caught_mid_write = 0;
    let mut attempts = 0;
    for attempt in 0..20 {
        attempts += 1;
        let out_dir = dir.join(format!("out{attempt}"));
        std::fs::create_dir_all(&out_dir).unwrap();
        let mut child = binary()
            .args(["run", "s.toml", "--output-dir", out_dir.to_str().unwrap()])
            .current_dir(&dir)
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // Kill as soon as a temporary file shows that a write is under way,
        // after a few snapshots exist.
        let started = std::time::Instant::now();
        let writing = |min_done: usize| {
            let names: Vec<String> = std::fs::read_dir(&out_dir)
                .unwrap()
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect();
            let done = names.iter().filter(|n| n.ends_with(".h5")).count();
            done >= min_done && names.iter().any(|n| n.contains(".h5.tmp"))
        };
        while !writing(3 + attempt) && started.elapsed().as_secs() < 60 {}
        child.kill().unwrap();
        child.wait().unwrap();
        let names: Vec<String> = std::fs::read_dir(&out_dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        if names.iter().any(|n| n.contains(".h5.tmp")) {
            caught_mid_write += 1;
        }
        let finals: Vec<&String> = names.iter().filter(|n| n.ends_with(".h5")).collect();
        assert!(finals.len() >= 3, "{names:?}");
        for name in finals {
            let path = out_dir.join(name);
            let (_, particles) = sph_io::snapshot::read(&path)
                .unwrap_or_else(|e| panic!("attempt {attempt}: {name} is damaged: {e}"));
            assert_eq!(particles.len(), 4096);
        }
        if caught_mid_write >= 3 {
            break;
        }
    }
    eprintln!(
        "SIGKILL landed inside a snapshot write in {caught_mid_write} of {attempts} attempts"
    );
    assert!(
        caught_mid_write >= 1,
        "no kill landed inside a snapshot write in 20 attempts"
    );
}

#[test]
fn snapshots_in_both_formats_and_compressed() {
    let dir = scratch("formats");
    let out = run(
        &["setup", "uniform", "--resolution", "8", "-o", "u.toml"],
        &dir,
    );
    assert!(out.status.success());
    let text = std::fs::read_to_string(dir.join("u.toml"))
        .unwrap()
        .replace("end_time = 0.1", "end_time = 0.02")
        .replace("# snapshot_every = 0.05", "snapshot_every = 0.01 #");
    let both = text.replace("snapshot_format = \"hdf5\"", "snapshot_format = \"both\"");
    assert_ne!(both, text);
    std::fs::write(dir.join("plain.toml"), &both).unwrap();
    std::fs::write(
        dir.join("gzip.toml"),
        both.replace("compress = false", "compress = true"),
    )
    .unwrap();
    for (scene, out_dir) in [("plain.toml", "plain"), ("gzip.toml", "gzip")] {
        let out = run(&["run", scene, "--output-dir", out_dir], &dir);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    for index in 0..3 {
        let h5 = format!("uniform_{index:05}.h5");
        let (_, plain) = sph_io::snapshot::read(&dir.join("plain").join(&h5)).unwrap();
        let (_, gzip) = sph_io::snapshot::read(&dir.join("gzip").join(&h5)).unwrap();
        assert_eq!(plain, gzip, "{h5}: compression changed the data");
        let dump = sph_io::phantom::read(&dir.join("plain").join(&h5[..h5.len() - 3])).unwrap();
        let (_, from_dump) = dump.gas_particles().unwrap();
        assert_eq!(from_dump.position, plain.position);
        assert_eq!(from_dump.id, plain.id);
    }
    let size = |d: &str| {
        std::fs::metadata(dir.join(d).join("uniform_00000.h5"))
            .unwrap()
            .len()
    };
    assert!(
        size("gzip") < size("plain"),
        "gzip {} vs {} bytes",
        size("gzip"),
        size("plain")
    );
}

#[test]
fn an_mhd_scene_runs_and_writes_its_fields() {
    let dir = scratch("mhd");
    let out = run(
        &["setup", "brio-wu", "--resolution", "16", "-o", "bw.toml"],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(dir.join("bw.toml")).unwrap();
    assert!(
        text.contains("[mhd]") && text.contains("tensile = \"phantom\""),
        "{text}"
    );
    let text = text
        .replace("end_time = 0.1", "end_time = 0.01")
        .replace("# snapshot_every = 0.05", "snapshot_every = 0.01 #");
    std::fs::write(dir.join("bw.toml"), &text).unwrap();
    let out = run(&["run", "bw.toml", "--output-dir", "out"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ev = std::fs::read_to_string(dir.join("out/brio-wu.ev")).unwrap();
    let header = ev.lines().next().unwrap();
    // Cleaning is the default divergence control: its energy is logged; and
    // the SPH forces' impulse (with MHD the tensile correction's).
    assert!(header.contains("emag") && header.contains("epsi"), "{ev}");
    assert!(header.contains("dpz_sph"), "{header}");
    assert!(text.contains("divergence = \"cleaning\""));
    let (_, particles) = sph_io::snapshot::read(&dir.join("out/brio-wu_00001.h5")).unwrap();
    assert!(particles.magnetic().is_some() && particles.cleaning().is_some());
    // The divergence error over all the gas or the dense gas only (Brio-Wu's
    // left state, rho = 1 against 0.125; code units are cgs here).
    let counted = |extra: &[&str]| {
        let args = ["analyse", "divb", "out/brio-wu_00001.h5", "-o", "divb.csv"];
        run_ok(&args, extra, &dir);
        let csv = std::fs::read_to_string(dir.join("divb.csv")).unwrap();
        let row: Vec<String> = csv
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .map(String::from)
            .collect();
        (row[1].clone(), row[3].parse::<usize>().unwrap())
    };
    let (_, all) = counted(&[]);
    let (_, every_density) = counted(&["--min-density", "0"]);
    let (_, dense) = counted(&["--min-density", "0.5"]);
    assert_eq!(every_density, all);
    assert!(dense > 0 && dense < all, "{dense} of {all}");
    // None that dense: NaN, not an error (a collapse before its core).
    let (mean, none) = counted(&["--min-density", "1e30"]);
    assert_eq!((mean.as_str(), none), ("NaN", 0));
    let out = run(
        &[
            "analyse",
            "divb",
            "out/brio-wu_00001.h5",
            "--min-density=-1",
        ],
        &dir,
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--min-density -1"));
    // Without [mhd] the field would be dropped silently: refused instead.
    let without = text.split("[mhd]").next().unwrap().to_string();
    std::fs::write(dir.join("hydro.toml"), without).unwrap();
    let out = run(&["run", "hydro.toml"], &dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("[mhd]") && stderr.contains("problem.type"),
        "{stderr}"
    );
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    let word =
        |at: usize| u32::from_be_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    (word(16), word(20))
}

#[test]
fn analyses_and_renders_the_phantom_fixture() {
    let Some(dump) = phantom_rs_validation::shared_fixture("phantom/turb32_developed.dump") else {
        return;
    };
    let dir = scratch("analyse");
    let d = dump.to_str().unwrap();
    let out = run(
        &[
            "analyse", "spectrum", d, "-o", "spec.csv", "--plot", "spec.png",
        ],
        &dir,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("32^3 grid") && stdout.contains("slope"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(dir.join("spec.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('k'))
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 17, "shells 0..=16 of a 32^3 grid");
    // Shell 1 (0.5 <= |k| < 1.5) holds |k| = 1 (6 modes) and sqrt 2 (12).
    assert_eq!(rows[1][1], 18.0);
    assert_eq!(png_size(&dir.join("spec.png")), (800, 600));

    let out = run(
        &["analyse", "pdf", d, "-o", "pdf.csv", "--plot", "pdf.png"],
        &dir,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The developed state was benchmarked at Mach 7 (phantom_fixture.rs).
    assert!(
        stdout.contains("rms Mach = 6.99") || stdout.contains("rms Mach = 7.00"),
        "{stdout}"
    );
    assert_eq!(png_size(&dir.join("pdf.png")), (800, 600));

    let out = run(&["render", d, "--pixels", "256", "-o", "map.png"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(png_size(&dir.join("map.png")), (760, 620));
    let out = run(
        &[
            "render",
            d,
            "--field",
            "vx",
            "--slice",
            "0",
            "--project",
            "x",
            "-o",
            "slice.png",
        ],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // A square window about a point (the way to map an open domain).
    let out = run(
        &[
            "render",
            d,
            "--width",
            "0.5",
            "--centre",
            "0.1,0.2,0.3",
            "--pixels",
            "100",
            "-o",
            "window.png",
        ],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.join("window.png").exists());
    // The outflow table runs on any snapshot (this box has no disc: one row).
    let out = run(&["analyse", "outflow", d, "-o", "outflow.csv"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("outflow.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
    assert!(csv.starts_with("time,time_yr,centre_is_sink,above_max_km_s"));
    let header = csv.lines().next().unwrap();
    assert!(header.ends_with(",below_toroidal_fraction,below_magnetic_to_kinetic"));
    assert_eq!(
        header.split(',').count(),
        csv.lines().nth(1).unwrap().split(',').count()
    );

    // Bad input names the culprit and leaves no file behind.
    for (centre, culprit) in [("1,2", "--centre 1,2"), ("sink", "has no sinks")] {
        let out = run(
            &[
                "render", d, "--width", "0.5", "--centre", centre, "-o", "bad.png",
            ],
            &dir,
        );
        assert!(!out.status.success());
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(culprit),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let out = run(
        &["render", d, "--field", "temperature", "-o", "bad.png"],
        &dir,
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--field temperature"));
    assert!(!dir.join("bad.png").exists());
    let out = run(&["analyse", "pdf", "missing.h5"], &dir);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.h5"));
}
