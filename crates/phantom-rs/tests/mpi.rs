//! The binary over MPI ranks equals the binary in one process
//! (docs/parallel.md): `mpirun -np 1, 2, 4` on Sod's shock tube and on the
//! driven 32^3 turbulence box, compared particle by particle (by id) with
//! the serial run's last snapshot; repeated runs bit-identical; a restart
//! written by 4 ranks (4 files) continued on 2 and on 1 equal to the
//! uninterrupted run. A distributed run writes one file per rank
//! (`name_NNNNN.R.hdf5`), read here as one snapshot from its file 0.
//!
//! Needs the binary built with the `mpi` feature and `mpirun`:
//! `cargo xtask test` builds it and names it in `PHANTOM_RS_MPI_BINARY`.
//! Without it the tests say they skipped; under CI (`CI=true`) they fail.

use sph_core::Particles;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The MPI build of the binary, or `None` (a skip outside CI).
fn mpi_binary() -> Option<PathBuf> {
    let found = std::env::var_os("PHANTOM_RS_MPI_BINARY")
        .map(PathBuf::from)
        .filter(|p| p.exists());
    let under_ci = std::env::var("CI").is_ok_and(|v| v.eq_ignore_ascii_case("true"));
    if found.is_none() {
        assert!(
            !under_ci,
            "PHANTOM_RS_MPI_BINARY is not set to an MPI build of phantom-rs under CI (CI=true): \
             run the tests through `cargo xtask test`, which builds it"
        );
        eprintln!(
            "skipped: no MPI build of phantom-rs (PHANTOM_RS_MPI_BINARY; cargo xtask test sets it)"
        );
    }
    found
}

/// Run `phantom-rs args` on `ranks` MPI ranks of one thread each (`None`:
/// without mpirun), in `dir`.
fn phantom(binary: &Path, ranks: Option<usize>, dir: &Path, args: &[&str]) {
    let mut command = match ranks {
        None => Command::new(binary),
        Some(n) => {
            let mut c = Command::new("mpirun");
            c.args(["--oversubscribe", "-np", &n.to_string()]);
            if is_root() {
                c.arg("--allow-run-as-root");
            }
            c.arg(binary);
            c
        }
    };
    command.args(args).current_dir(dir);
    if matches!(args.first(), Some(&"run") | Some(&"restart")) {
        command.args(["--threads", "1"]);
    }
    let out = command.output().expect("mpirun or the binary runs");
    assert!(
        out.status.success(),
        "{ranks:?} ranks, {args:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// The particles of snapshot `name` in `dir`, in id order: its one file,
/// or every file of a distributed run's (`name.R.hdf5`, read from file 0),
/// which must then hold `ranks` files.
fn by_id(dir: &Path, name: &str, ranks: Option<usize>) -> Particles {
    let single = dir.join(format!("{name}.h5"));
    let path = match ranks.filter(|&n| n > 1) {
        None => single,
        Some(n) => {
            for k in 0..n {
                let part = sph_io::snapshot::part_path(&single, k);
                assert!(part.exists(), "{} is missing", part.display());
            }
            assert!(
                !sph_io::snapshot::part_path(&single, n).exists(),
                "{n} files only"
            );
            sph_io::snapshot::part_path(&single, 0)
        }
    };
    let (_, mut p) = sph_io::snapshot::read(&path).unwrap();
    let mut order: Vec<u32> = (0..p.len() as u32).collect();
    order.sort_by_key(|&i| p.id[i as usize]);
    p.permute(&order);
    p
}

/// The largest difference of each field, relative to its largest value.
fn differences(a: &Particles, b: &Particles) -> Vec<(&'static str, f64)> {
    assert_eq!(a.id, b.id, "the same particles");
    let rel = |x: &[f64], y: &[f64]| {
        let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        x.iter()
            .zip(y)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
            / scale
    };
    let component = |v: &[sph_core::Vec3], k: usize| v.iter().map(|x| x[k]).collect::<Vec<_>>();
    let mut out = Vec::new();
    for k in 0..3 {
        out.push((
            "position",
            rel(&component(&a.position, k), &component(&b.position, k)),
        ));
        out.push((
            "velocity",
            rel(&component(&a.velocity, k), &component(&b.velocity, k)),
        ));
    }
    out.push(("h", rel(&a.smoothing_length, &b.smoothing_length)));
    out.push(("density", rel(&a.density, &b.density)));
    if let (Some(x), Some(y)) = (a.thermal(), b.thermal()) {
        out.push(("u", rel(&x.internal_energy, &y.internal_energy)));
    }
    if let (Some(x), Some(y)) = (a.viscosity_switch(), b.viscosity_switch()) {
        out.push(("alpha", rel(&x.alpha, &y.alpha)));
    }
    out
}

/// Write preset `problem` at `resolution` to `dir/name.toml` with global
/// steps, the two-pass loop, `end_time`, and snapshots every
/// `snapshot_every` (or one at the end).
fn scene(
    binary: &Path,
    dir: &Path,
    problem: &str,
    resolution: &str,
    (end_time, snapshot_every): (f64, Option<f64>),
) -> String {
    let file = format!("{problem}.toml");
    phantom(
        binary,
        None,
        dir,
        &[
            "setup",
            problem,
            "--resolution",
            resolution,
            "--output",
            &file,
        ],
    );
    let path = dir.join(&file);
    let mut scene = sph_io::Scene::parse(&std::fs::read_to_string(&path).unwrap()).unwrap();
    scene.run.timesteps = sph_engine::TimestepChoice::Global;
    scene.physics.loop_form = sph_engine::LoopChoice::TwoPass;
    scene.run.end_time = end_time;
    scene.run.snapshot_every = snapshot_every;
    scene.run.final_snapshot = true;
    std::fs::write(&path, scene.to_commented_toml()).unwrap();
    file
}

/// `problem` on 1, 2 and 4 ranks against one process, within `round_off`
/// in every field; 2 ranks twice, bit-identical.
fn ranks_equal_serial(problem: &str, resolution: &str, end_time: f64, round_off: f64) {
    let Some(binary) = mpi_binary() else { return };
    let dir = tempdir(problem);
    let file = scene(&binary, &dir, problem, resolution, (end_time, None));
    let run = |ranks: Option<usize>, out: &str| {
        phantom(&binary, ranks, &dir, &["run", &file, "--output-dir", out]);
        by_id(&dir.join(out), &format!("{problem}_00000"), ranks)
    };
    let serial = run(None, "serial");
    for ranks in [1, 2, 4] {
        let state = run(Some(ranks), &format!("np{ranks}"));
        let worst = differences(&serial, &state);
        println!(
            "{problem}: {ranks} ranks vs one process: {}",
            worst
                .iter()
                .map(|(f, d)| format!("{f} {d:.1e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        for (field, d) in worst {
            assert!(
                d <= round_off,
                "{problem}, {ranks} ranks: {field} differs by {d:e}"
            );
        }
        if ranks == 2 {
            assert_eq!(
                run(Some(2), "np2-again"),
                state,
                "2 ranks twice: bit-identical"
            );
        }
    }
}

fn tempdir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("phantom-rs-mpi-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Sod's shock tube (17150 particles at resolution 32): about 50 steps.
#[test]
fn sod_over_mpi_ranks_equals_one_process() {
    ranks_equal_serial("sod", "32", 0.1, 1e-10);
}

/// The driven turbulence box at 32^3 (isothermal, Cullen-Dehnen, driven):
/// about 50 steps.
#[test]
fn driven_turbulence_over_mpi_ranks_equals_one_process() {
    ranks_equal_serial("turbulence", "32", 0.02, 1e-10);
}

/// A restart written by 4 ranks at t = 0.05, continued to 0.1 on 2 ranks
/// and on one process: both equal the uninterrupted 4-rank run to
/// round-off (which also stops at 0.05, an output time of both).
#[test]
fn a_restart_from_four_ranks_continues_on_two_and_on_one() {
    let Some(binary) = mpi_binary() else { return };
    let dir = tempdir("restart");
    let file = scene(&binary, &dir, "sod", "32", (0.1, Some(0.05)));
    phantom(
        &binary,
        Some(4),
        &dir,
        &["run", &file, "--output-dir", "whole"],
    );
    let whole = by_id(&dir.join("whole"), "sod_00002", Some(4));
    // The first half on 4 ranks: its restart at t = 0.05.
    let half = scene(&binary, &dir, "sod", "32", (0.05, Some(0.05)));
    phantom(
        &binary,
        Some(4),
        &dir,
        &["run", &half, "--output-dir", "half"],
    );
    let restart = sph_io::snapshot::part_path(&dir.join("half/sod_restart_00000.h5"), 0);
    let restart = restart.to_str().unwrap();
    for (ranks, out) in [(Some(2), "on2"), (None, "on1")] {
        phantom(
            &binary,
            ranks,
            &dir,
            &["restart", restart, "--end-time", "0.1", "--output-dir", out],
        );
        let continued = by_id(&dir.join(out), "sod_00002", ranks);
        let worst = differences(&whole, &continued);
        println!(
            "restart from 4 ranks on {ranks:?}: {}",
            worst
                .iter()
                .map(|(f, d)| format!("{f} {d:.1e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        for (field, d) in worst {
            assert!(
                d <= 1e-10,
                "continued on {ranks:?}: {field} differs by {d:e}"
            );
        }
    }
}
