//! PHANTOM's own dumps (`../shared/fixtures/phantom/`): the reader recovers
//! their header and arrays, and phantom-rs computes the same smoothing
//! lengths as PHANTOM on PHANTOM's particles.

use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_io::phantom::{self, PhantomError};
use sph_kernels::KernelChoice;
use std::path::PathBuf;

fn fixture(name: &str) -> Option<PathBuf> {
    phantom_rs_validation::shared_fixture(&format!("phantom/{name}"))
}

#[test]
fn reads_the_developed_turbulence_dump() {
    let Some(path) = fixture("turb32_developed.dump") else {
        return;
    };
    let dump = phantom::read(&path).unwrap();
    assert!(dump.file_id.starts_with("FT:Phantom"), "{}", dump.file_id);
    assert_eq!(dump.header_int("nparttot"), Some(32768));
    assert_eq!(dump.header_real("hfact"), Some(1.2));
    assert_eq!(dump.header_real("xmin"), Some(-0.5));
    assert_eq!(dump.header_real("zmax"), Some(0.5));
    assert!((dump.header_real("time").unwrap() - 0.075).abs() < 1e-12);
    for tag in [
        "x", "y", "z", "vx", "vy", "vz", "h", "alpha", "divv", "iorig",
    ] {
        assert_eq!(dump.array(tag).map(|a| a.len()), Some(32768), "{tag}");
    }
    // The README's rms Mach number 7.0 (c_s = 1).
    let v2: f64 = ["vx", "vy", "vz"]
        .iter()
        .map(|t| dump.array(t).unwrap().iter().map(|v| v * v).sum::<f64>())
        .sum();
    let mach = (v2 / 32768.0).sqrt();
    assert!((mach - 7.0).abs() < 0.05, "rms Mach {mach}");
}

/// On PHANTOM's developed Mach-7 state (rho_max/rho0 ~ 40), our h solve from
/// PHANTOM's h reproduces PHANTOM's h: both iterate to tolh = 1e-4, so they
/// agree to 2e-4 (plus the 6e-8 of PHANTOM storing h as real*4).
#[test]
fn densities_match_phantom_on_its_own_particles() {
    let Some(path) = fixture("turb32_developed.dump") else {
        return;
    };
    let dump = phantom::read(&path).unwrap();
    let n = dump.header_int("nparttot").unwrap() as usize;
    let hfact = dump.header_real("hfact").unwrap();
    let h = dump.array("h").unwrap().to_vec();
    let (domain, particles) = dump.gas_particles().unwrap();
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Isothermal { sound_speed: 1.0 },
    );
    physics.hfact = hfact;
    let sim = Simulation::new(domain, particles, physics).unwrap();
    let p = sim.particles();
    let mut worst: f64 = 0.0;
    for i in 0..n {
        let original = p.id[i] as usize;
        worst = worst.max((p.smoothing_length[i] / h[original] - 1.0).abs());
    }
    let rho_max = p.density.iter().copied().fold(0.0, f64::max);
    // How well the fixed grid suits a clustered state: trial candidates per neighbour.
    let radii: Vec<f64> = p.smoothing_length.iter().map(|h| 2.0 * h * 1.05).collect();
    let largest = radii.iter().copied().fold(0.0, f64::max);
    let mut sorted = radii.clone();
    sorted.sort_by(f64::total_cmp);
    for (label, cell) in [
        ("largest-h cells", largest),
        ("median-h cells", sorted[n / 2]),
    ] {
        let grid = sph_neighbours::NeighbourGrid::build_with_cell_size(
            &domain,
            &p.position,
            cell,
            largest,
        )
        .unwrap();
        let counts = grid
            .count_neighbours(&radii, sph_neighbours::Criterion::Gather)
            .unwrap();
        eprintln!(
            "PHANTOM turb32, {label}: {} cells, {:.1} neighbours and {:.1} candidates per particle (ratio {:.1})",
            grid.n_cells(),
            counts.neighbours as f64 / n as f64,
            counts.candidates as f64 / n as f64,
            counts.candidates as f64 / counts.neighbours as f64
        );
    }
    eprintln!("PHANTOM turb32: max |h/h_phantom - 1| = {worst:.2e}, rho_max = {rho_max:.1}");
    assert!(worst < 2e-4, "h differs from PHANTOM's by {worst:e}");
    assert!(rho_max > 20.0, "rho_max {rho_max}: not the developed state");
}

#[test]
fn reads_the_mhd_lattice_dump() {
    let Some(path) = fixture("turb32_mhd_lattice.dump") else {
        return;
    };
    let dump = phantom::read(&path).unwrap();
    let bz = dump.array("Bz").unwrap();
    assert_eq!(bz.len(), 32768);
    assert!(
        bz.iter().all(|&b| (b - 1.4142e-5).abs() < 1e-9),
        "Bz = {}",
        bz[0]
    );
    assert!(dump.array("Bx").unwrap().iter().all(|&b| b == 0.0));
    assert!(dump.array("psi").unwrap().iter().all(|&p| p == 0.0));
}

#[test]
fn truncated_and_foreign_files_are_refused() {
    let Some(path) = fixture("turb32_mhd_lattice.dump") else {
        return;
    };
    let bytes = std::fs::read(&path).unwrap();
    let err = phantom::parse("cut.dump", &bytes[..bytes.len() / 3]).unwrap_err();
    assert!(matches!(err, PhantomError::Corrupt { .. }), "{err}");
    assert!(
        err.to_string().contains("cut.dump") && err.to_string().contains("byte"),
        "{err}"
    );
    let err = phantom::parse("text.dump", b"hello, this is not a dump at all").unwrap_err();
    assert!(err.to_string().contains("text.dump"), "{err}");
    let mut flipped = bytes.clone();
    flipped[4] ^= 0xff; // first magic number
    assert!(matches!(
        phantom::parse("flip.dump", &flipped),
        Err(PhantomError::NotPhantom { .. })
    ));
}
