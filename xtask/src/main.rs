//! Project automation for phantom-rs, run as `cargo xtask <command>`.
//!
//! * `test`        — install/check system libraries, then build and run every
//!   test (unit, integration, doc, and each criterion bench once) with the
//!   optimised test profile. This is the README's one test command.
//! * `bench`       — run the criterion benchmarks and print a table.
//! * `deps`        — check (and as root on Debian, install) system libraries.
//! * `interop`     — real clients (yt, h5py, sarracen, scikit-learn, splash)
//!   open our files (`test` runs it too, when Python is present);
//!   `interop-setup` makes their venv and installs splash.
//! * `turb-mach10` — the headline job (arrives with the turbulence issue).

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (command, rest) = match args.split_first() {
        Some((c, rest)) => (c.as_str(), rest),
        None => ("help", &[][..]),
    };
    let result = match command {
        "test" => test(rest),
        "bench" => bench(rest),
        "deps" => deps().map(|_| ()),
        "interop" => interop(std::env::var("PHANTOM_RS_INTEROP").is_ok_and(|v| v == "required")),
        "interop-setup" => interop_setup(),
        "turb-mach10" => turb_mach10(),
        "help" | "-h" | "--help" => {
            print_help();
            Ok(())
        }
        other => {
            print_help();
            Err(anyhow::anyhow!("unknown xtask command `{other}`"))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn print_help() {
    eprintln!(
        "usage: cargo xtask <command>\n\n\
         commands:\n  \
         test          check system libraries, then run every test (optimised test profile)\n  \
         bench [--quick] [FILTER]  run the criterion benchmarks and print a table\n  \
         deps          check (as root on Debian: install) the system libraries\n  \
         interop       check that yt, h5py, sarracen, scikit-learn and splash read our files\n  \
         interop-setup make target/interop-venv with those Python packages; install splash (root)\n  \
         turb-mach10   driven Mach-10 isothermal turbulence, end to end (coming with issue #8)"
    );
}

/// The workspace root (the parent of this crate's directory).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives one level below the workspace root")
        .to_path_buf()
}

fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(root());
    c
}

fn run(mut command: Command) -> Result<()> {
    eprintln!("xtask: running {command:?}");
    let status = command
        .status()
        .with_context(|| format!("could not start {command:?}"))?;
    if !status.success() {
        bail!("{command:?} failed with {status}");
    }
    Ok(())
}

fn test(extra: &[String]) -> Result<()> {
    deps()?;
    // Each criterion benchmark once, so the benches keep compiling and running.
    let mut benches = cargo();
    benches.args(["test", "--workspace", "--locked", "--benches"]);
    run(benches)?;
    // Unit, integration and doc tests.
    let mut all = cargo();
    all.args(["test", "--workspace", "--locked"]).args(extra);
    run(all)?;
    // Real clients (yt, h5py, sarracen, scikit-learn, splash) when present;
    // required when PHANTOM_RS_INTEROP=required (as .ci/run sets it).
    let required = std::env::var("PHANTOM_RS_INTEROP").is_ok_and(|v| v == "required");
    interop(required)
}

/// The Python that runs the interop checks: $PHANTOM_RS_PYTHON, else the venv
/// `cargo xtask interop-setup` makes, else `python3`.
fn interop_python() -> PathBuf {
    if let Ok(p) = std::env::var("PHANTOM_RS_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = root().join("target/interop-venv/bin/python");
    if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    }
}

/// The Python packages and Debian packages the interop checks use.
const INTEROP_PIP: &[&str] = &["yt", "h5py", "sarracen", "scikit-learn"];

/// Make `target/interop-venv` with the Python clients, and install splash
/// (as root on Debian).
fn interop_setup() -> Result<()> {
    let venv = root().join("target/interop-venv");
    if !venv.join("bin/python").exists() {
        let make = || {
            let mut make = Command::new("python3");
            make.args(["-m", "venv"]).arg(&venv);
            make
        };
        if run(make()).is_err() {
            // Debian's python3 keeps venv in a separate package.
            if !(is_root() && Path::new("/usr/bin/apt-get").exists()) {
                bail!("python3 -m venv failed; install python3-venv (Debian) and retry");
            }
            let mut apt = Command::new("sh");
            apt.args([
                "-c",
                "apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends python3-venv python3-pip",
            ]);
            run(apt)?;
            run(make())?;
        }
    }
    let mut pip = Command::new(venv.join("bin/python"));
    pip.args([
        "-m",
        "pip",
        "install",
        "--quiet",
        "--disable-pip-version-check",
    ])
    .args(INTEROP_PIP);
    run(pip)?;
    let has_splash = Command::new("sh")
        .args(["-c", "command -v splash"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_splash {
        if is_root() && Path::new("/usr/bin/apt-get").exists() {
            let mut apt = Command::new("sh");
            apt.args([
                "-c",
                "apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends splash",
            ]);
            run(apt)?;
        } else {
            eprintln!("xtask: splash is missing; install it with: apt-get install splash");
        }
    }
    Ok(())
}

/// Run tests/interop/check_clients.py against the phantom-rs binary.
fn interop(required: bool) -> Result<()> {
    let python = interop_python();
    let works = Command::new(&python)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !works {
        if required {
            bail!(
                "interop checks required but {} does not run",
                python.display()
            );
        }
        eprintln!(
            "xtask: interop checks skipped: no {} (`cargo xtask interop-setup` makes a venv)",
            python.display()
        );
        return Ok(());
    }
    let mut build = cargo();
    // The test profile, so the dependencies the tests built are reused.
    build.args(["build", "--locked", "--profile", "test", "-p", "phantom-rs"]);
    run(build)?;
    let target = root().join("target");
    let mut check = Command::new(&python);
    check
        .arg(root().join("tests/interop/check_clients.py"))
        .arg("--phantom-rs")
        .arg(target.join("debug/phantom-rs"))
        .arg("--workdir")
        .arg(target.join("interop"));
    if required {
        check.arg("--require-all");
    }
    run(check)
}

/// A system library that some crate of the workspace links, and how to get it.
struct SystemLibrary {
    name: &'static str,
    needed_by: &'static str,
    /// Whether a workspace crate links it today (a missing one is then an error).
    required_now: bool,
    debian_packages: &'static [&'static str],
    present: fn() -> bool,
}

fn hdf5_present() -> bool {
    let pkg_config = Command::new("pkg-config")
        .args(["--exists", "hdf5"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    pkg_config
        || Path::new("/usr/include/hdf5/serial/hdf5.h").exists()
        || Path::new("/usr/include/hdf5.h").exists()
}

const SYSTEM_LIBRARIES: &[SystemLibrary] = &[SystemLibrary {
    name: "HDF5",
    needed_by: "sph-io (HDF5 snapshots)",
    required_now: true,
    debian_packages: &["libhdf5-dev", "pkg-config"],
    present: hdf5_present,
}];

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

/// Check the system libraries; as root on Debian, install the missing ones.
/// Returns the names still missing (only those not yet required).
fn deps() -> Result<Vec<&'static str>> {
    let missing: Vec<&SystemLibrary> = SYSTEM_LIBRARIES.iter().filter(|l| !(l.present)()).collect();
    if missing.is_empty() {
        return Ok(Vec::new());
    }
    let packages: Vec<&str> = missing
        .iter()
        .flat_map(|l| l.debian_packages.iter().copied())
        .collect();
    let install = format!(
        "apt-get update && apt-get install -y --no-install-recommends {}",
        packages.join(" ")
    );
    let debian = Path::new("/usr/bin/apt-get").exists();
    if debian && is_root() {
        eprintln!("xtask: installing {}", packages.join(" "));
        let mut update = Command::new("apt-get");
        update
            .arg("update")
            .env("DEBIAN_FRONTEND", "noninteractive");
        run(update)?;
        let mut apt = Command::new("apt-get");
        apt.args(["install", "-y", "--no-install-recommends"])
            .args(&packages)
            .env("DEBIAN_FRONTEND", "noninteractive");
        run(apt)?;
    }
    let mut still_missing = Vec::new();
    for lib in SYSTEM_LIBRARIES.iter().filter(|l| !(l.present)()) {
        let how = if debian {
            format!("run as root: {install}")
        } else {
            format!(
                "install the {} development files with your package manager",
                lib.name
            )
        };
        if lib.required_now {
            bail!(
                "{} is missing (needed by {}); {how}",
                lib.name,
                lib.needed_by
            );
        }
        eprintln!(
            "xtask: note: {} is not installed; {} will need it ({how})",
            lib.name, lib.needed_by
        );
        still_missing.push(lib.name);
    }
    Ok(still_missing)
}

fn bench(args: &[String]) -> Result<()> {
    let quick = args.iter().any(|a| a == "--quick");
    let filters: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let mut command = cargo();
    command.args([
        "bench",
        "--locked",
        "-p",
        "phantom-rs-benchmarks",
        "--benches",
        "--",
    ]);
    if quick {
        command.args([
            "--warm-up-time",
            "0.5",
            "--measurement-time",
            "1",
            "--sample-size",
            "10",
        ]);
    }
    command.args(filters);
    run(command)?;
    print_criterion_table(&root().join("target").join("criterion"))
}

/// Print one row per criterion benchmark: mean time and throughput.
fn print_criterion_table(dir: &Path) -> Result<()> {
    let mut rows = Vec::new();
    collect_estimates(dir, &mut rows)?;
    rows.sort_by(|a, b| a.0.cmp(&b.0));
    println!("\n| benchmark | mean time | throughput |");
    println!("|---|---|---|");
    for (id, mean_ns, throughput) in rows {
        println!("| {id} | {} | {throughput} |", format_time(mean_ns));
    }
    Ok(())
}

fn collect_estimates(dir: &Path, rows: &mut Vec<(String, f64, String)>) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.file_name().is_some_and(|n| n == "new") {
            let estimates: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(path.join("estimates.json"))?)?;
            let benchmark: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(path.join("benchmark.json"))?)?;
            let mean_ns = estimates["mean"]["point_estimate"]
                .as_f64()
                .unwrap_or(f64::NAN);
            let id = benchmark["full_id"].as_str().unwrap_or("?").to_string();
            let throughput = match &benchmark["throughput"] {
                serde_json::Value::Object(t) => t
                    .iter()
                    .next()
                    .and_then(|(kind, n)| n.as_f64().map(|n| (kind.clone(), n)))
                    .map(|(kind, n)| {
                        let per_second = n / (mean_ns * 1e-9);
                        format!(
                            "{:.3e} {}/s ({:.2} ns each)",
                            per_second,
                            kind.to_lowercase(),
                            mean_ns / n
                        )
                    })
                    .unwrap_or_default(),
                _ => String::new(),
            };
            rows.push((id, mean_ns, throughput));
        } else if path.is_dir() {
            collect_estimates(&path, rows)?;
        }
    }
    Ok(())
}

fn format_time(ns: f64) -> String {
    if ns < 1e3 {
        format!("{ns:.2} ns")
    } else if ns < 1e6 {
        format!("{:.2} us", ns / 1e3)
    } else if ns < 1e9 {
        format!("{:.2} ms", ns / 1e6)
    } else {
        format!("{:.2} s", ns / 1e9)
    }
}

fn turb_mach10() -> Result<()> {
    bail!(
        "`cargo xtask turb-mach10` (driven Mach-10 isothermal turbulence with time-averaged \
         density PDFs and power spectra) is coming: it lands with the turbulence issue (#8), \
         after the hydrodynamics engine (#3), snapshots (#4) and analysis (#7). \
         Nothing was run. Until then, `cargo xtask test` runs the test suite."
    )
}
