//! HDF5 snapshots: a write-read round trip of every field group is bit
//! identical, and bad files are refused with the file named.

use sph_core::rng::Xoshiro256StarStar;
use sph_core::units::CodeUnits;
use sph_core::{Domain, FieldGroups, MagneticVariable, Particles, Sink, Vec3};
use sph_io::snapshot::{self, SnapshotMeta, snapshot_path};

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("phantom-rs-snap-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn random_particles(n: usize) -> Particles {
    let groups = FieldGroups::ALL;
    let mut p = Particles::new(n, groups);
    let mut rng = Xoshiro256StarStar::seed_from_u64(5);
    let mut v3 = || Vec3::new(rng.normal(), rng.normal(), rng.normal());
    for i in 0..n {
        p.position[i] = v3();
        p.velocity[i] = v3();
        p.acceleration[i] = v3();
        p.mass[i] = 1.0 + v3().x.abs();
        p.smoothing_length[i] = 0.1 + v3().y.abs();
        p.density[i] = v3().z.abs();
        p.id[i] = (i as u64) * 7 + (1u64 << 40);
    }
    let values: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
    p.thermal_mut().unwrap().internal_energy = values.clone();
    p.thermal_mut().unwrap().internal_energy_rate = values.iter().map(|v| v * 3.0).collect();
    p.viscosity_switch_mut().unwrap().alpha = values.iter().map(|v| v.abs()).collect();
    p.magnetic_mut().unwrap().evolved = values.iter().map(|&v| Vec3::new(v, -v, 2.0 * v)).collect();
    p.magnetic_mut().unwrap().evolved_rate = values.iter().map(|&v| Vec3::splat(v / 3.0)).collect();
    p.cleaning_mut().unwrap().psi_over_ch = values.iter().map(|v| v * v).collect();
    p.cleaning_mut().unwrap().psi_over_ch_rate = values.iter().map(|v| -v).collect();
    p.boundary_mut().unwrap().fixed = (0..n).map(|i| i % 3 == 0).collect();
    let e = p.euler_potentials_mut().unwrap();
    e.alpha = values.iter().map(|v| 2.0 * v).collect();
    e.beta = values.iter().map(|v| v - 1.0).collect();
    e.alpha_rate = values.iter().map(|v| v * 0.5).collect();
    e.beta_rate = values.iter().map(|v| -3.0 * v).collect();
    p
}

fn meta() -> SnapshotMeta {
    SnapshotMeta {
        time: 0.123_456_789,
        domain: Domain::periodic_cube(-0.5, 0.5).unwrap(),
        kernel_radius: 2.0,
        hfact: 1.2,
        units: CodeUnits::default(),
        scene: "name = \"test\"\n[run]\nend_time = 1.0\n".into(),
        sinks: Vec::new(),
    }
}

/// Sinks travel in `/PartType5` (GADGET's sink type, counted in
/// NumPart_ThisFile[5]) and come back bit for bit; a file whose count
/// promises sinks it does not hold is an error naming the group.
#[test]
fn sinks_round_trip_in_part_type_5() {
    let dir = scratch("sinks");
    let particles = random_particles(100);
    let sinks: Vec<Sink> = (0..3)
        .map(|k| {
            let k = k as f64;
            Sink {
                id: 7 + k as u64,
                position: Vec3::new(0.1 * k, -0.2, 0.3 + k / 7.0),
                velocity: Vec3::new(1.0 / 3.0, k, -k / 9.0),
                mass: 0.01 + k / 11.0,
                spin: Vec3::new(1e-7 * k, 2e-9, -k / 13.0),
                accretion_radius: 0.05 / (1.0 + k),
            }
        })
        .collect();
    let with_sinks = SnapshotMeta {
        sinks: sinks.clone(),
        ..meta()
    };
    let path = dir.join("sinks.h5");
    snapshot::write(&path, &particles, &with_sinks, false).unwrap();
    let (read_meta, read) = snapshot::read(&path).unwrap();
    assert_eq!(read, particles);
    assert_eq!(read_meta.sinks, sinks);
    let file = hdf5::File::open(&path).unwrap();
    let counts: Vec<u32> = file
        .group("Header")
        .unwrap()
        .attr("NumPart_ThisFile")
        .unwrap()
        .read_raw()
        .unwrap();
    assert_eq!(counts, [100, 0, 0, 0, 0, 3]);
    drop(file);
    // Without sinks there is no /PartType5 (negative control).
    let path = dir.join("no-sinks.h5");
    snapshot::write(&path, &particles, &meta(), false).unwrap();
    assert!(hdf5::File::open(&path).unwrap().group("PartType5").is_err());
    assert!(snapshot::read(&path).unwrap().0.sinks.is_empty());
    // A count with no group is refused, naming it.
    let file = hdf5::File::open_rw(&path).unwrap();
    file.group("Header")
        .unwrap()
        .attr("NumPart_ThisFile")
        .unwrap()
        .write_raw(&[100u32, 0, 0, 0, 0, 2])
        .unwrap();
    drop(file);
    let err = snapshot::read(&path).unwrap_err().to_string();
    assert!(err.contains("PartType5"), "{err}");
}

#[test]
fn round_trip_is_bit_identical() {
    let dir = scratch("roundtrip");
    let particles = random_particles(1000);
    for gzip in [false, true] {
        let path = snapshot_path(&dir, "test", gzip as usize);
        snapshot::write(&path, &particles, &meta(), gzip).unwrap();
        let (read_meta, read) = snapshot::read(&path).unwrap();
        assert_eq!(read, particles, "gzip {gzip}");
        assert_eq!(read_meta, meta());
        // No temporary file is left behind.
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().contains("tmp"))
            .collect();
        assert!(leftovers.is_empty());
    }
    // Evolving B itself, the file holds B (`MagneticField`, read back
    // exactly) and dB/dt, and no B/rho.
    let mut evolving_b = particles.clone();
    evolving_b.magnetic_mut().unwrap().variable = MagneticVariable::Field;
    let path = dir.join("evolving-b.h5");
    snapshot::write(&path, &evolving_b, &meta(), false).unwrap();
    let (_, read) = snapshot::read(&path).unwrap();
    assert_eq!(read, evolving_b);
    let file = hdf5::File::open(&path).unwrap();
    let group = file.group("PartType0").unwrap();
    assert!(group.dataset("MagneticFieldRate").is_ok());
    assert!(group.dataset("MagneticFieldOverDensity").is_err());
    // Evolving B/rho, no dB/dt is written.
    let path = dir.join("evolving-b-over-rho.h5");
    snapshot::write(&path, &particles, &meta(), false).unwrap();
    let file = hdf5::File::open(&path).unwrap();
    assert!(
        file.group("PartType0")
            .unwrap()
            .dataset("MagneticFieldRate")
            .is_err()
    );
    assert!(snapshot_path(&dir, "run", 7).ends_with("run_00007.h5"));
    // Only the groups a run has are written.
    let hydro = Particles::new(10, FieldGroups::default());
    let path = dir.join("hydro.h5");
    snapshot::write(&path, &hydro, &meta(), false).unwrap();
    let (_, back) = snapshot::read(&path).unwrap();
    assert_eq!(back.groups(), FieldGroups::default());
}

#[test]
fn bad_files_name_the_file() {
    let dir = scratch("bad");
    let missing = dir.join("missing.h5");
    let err = snapshot::read(&missing).unwrap_err().to_string();
    assert!(err.contains("missing.h5"), "{err}");
    let path = dir.join("good.h5");
    snapshot::write(&path, &random_particles(50), &meta(), false).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.h5");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let err = snapshot::read(&cut).unwrap_err().to_string();
    assert!(err.contains("cut.h5"), "{err}");
    let text = dir.join("text.h5");
    std::fs::write(&text, "not hdf5").unwrap();
    assert!(
        snapshot::read(&text)
            .unwrap_err()
            .to_string()
            .contains("text.h5")
    );
}

#[test]
fn a_missing_dataset_or_a_flipped_bit_is_an_error_naming_it() {
    let dir = scratch("damaged");
    let path = dir.join("good.h5");
    let particles = random_particles(200);
    snapshot::write(&path, &particles, &meta(), false).unwrap();
    // A dataset removed after the fact.
    let holed = dir.join("holed.h5");
    std::fs::copy(&path, &holed).unwrap();
    hdf5::File::open_rw(&holed)
        .unwrap()
        .unlink("PartType0/Velocities")
        .unwrap();
    let err = snapshot::read(&holed).unwrap_err().to_string();
    assert!(
        err.contains("holed.h5") && err.contains("/PartType0/Velocities"),
        "{err}"
    );
    // One bit flipped inside the particle masses: the Fletcher-32 checksum
    // turns it into an error instead of a wrong mass.
    let mut bytes = std::fs::read(&path).unwrap();
    let needle = particles.mass[17].to_le_bytes();
    let at = bytes
        .windows(8)
        .position(|w| w == needle)
        .expect("the mass is stored verbatim");
    bytes[at + 3] ^= 0x10;
    let flipped = dir.join("flipped.h5");
    std::fs::write(&flipped, &bytes).unwrap();
    let err = snapshot::read(&flipped).unwrap_err().to_string();
    assert!(err.contains("flipped.h5"), "{err}");
}

#[test]
fn phantom_dump_round_trip_keeps_every_field_it_stores() {
    use sph_io::phantom::{self, DumpHeader};
    let dir = scratch("phantom");
    let mut p = random_particles(300);
    // PHANTOM stores one mass per type: gas 1.5, boundary (fixed) 2.5;
    // densities consistent with h, as PHANTOM derives them.
    let fixed = p.boundary().unwrap().fixed.clone();
    for i in 0..p.len() {
        p.mass[i] = if fixed[i] { 2.5 } else { 1.5 };
        p.density[i] = p.mass[i] * (1.2 / p.smoothing_length[i]).powi(3);
    }
    let header = DumpHeader {
        time: 0.75,
        // The particles are normal deviates: a box that holds them.
        domain: Domain::periodic_cube(-10.0, 10.0).unwrap(),
        hfact: 1.2,
        gamma: 5.0 / 3.0,
        isothermal_sound_speed: None,
        units: CodeUnits::default(),
        sinks: vec![
            Sink {
                id: 7,
                position: Vec3::new(0.1, -0.2, 0.3),
                velocity: Vec3::new(-1.0, 2.0, 0.5),
                mass: 0.25,
                spin: Vec3::new(1e-3, -2e-3, 3e-3),
                accretion_radius: 0.05,
            },
            Sink {
                id: 9,
                position: Vec3::new(-0.3, 0.0, 0.1),
                velocity: Vec3::ZERO,
                mass: 0.5,
                spin: Vec3::ZERO,
                accretion_radius: 0.02,
            },
        ],
        sink_softening: 0.01,
    };
    let path = dir.join("dump_00001");
    phantom::write(&path, &p, &header).unwrap();
    let dump = phantom::read(&path).unwrap();
    assert_eq!(dump.header_real("time"), Some(0.75));
    // The sinks in block 2, as real*8: bit for bit, but for their ids
    // (PHANTOM has none: they follow the gas's, max iorig + k).
    assert_eq!(dump.header_int("nptmass"), Some(2));
    assert_eq!(dump.sink_array("hsoft"), Some(&[0.01, 0.01][..]));
    let sinks = dump.sinks().unwrap();
    let first_id = p.id.iter().max().unwrap() + 1;
    for (k, (back, sent)) in sinks.iter().zip(&header.sinks).enumerate() {
        assert_eq!(back.id, first_id + k as u64);
        assert_eq!(
            Sink {
                id: sent.id,
                ..*back
            },
            *sent
        );
    }
    assert_eq!(sinks.len(), 2);
    assert_eq!(dump.header_int("ieos"), Some(2));
    assert_eq!(dump.array("h").map(<[f64]>::len), Some(300));
    let (domain, back) = dump.gas_particles().unwrap();
    assert_eq!(domain, header.domain);
    // A box that some particle lies outside cannot have been periodic: open.
    let small = DumpHeader {
        domain: Domain::periodic_cube(-0.5, 0.5).unwrap(),
        ..header.clone()
    };
    let outside = dir.join("dump_outside");
    phantom::write(&outside, &p, &small).unwrap();
    let (domain, _) = phantom::read(&outside).unwrap().gas_particles().unwrap();
    assert_eq!(domain, Domain::open());
    assert_eq!(back.len(), p.len());
    assert_eq!(back.position, p.position);
    assert_eq!(back.velocity, p.velocity);
    assert_eq!(back.id, p.id);
    assert_eq!(back.mass, p.mass);
    assert_eq!(back.boundary().unwrap().fixed, fixed);
    assert_eq!(
        back.thermal().unwrap().internal_energy,
        p.thermal().unwrap().internal_energy
    );
    assert_eq!(
        back.cleaning().unwrap().psi_over_ch,
        p.cleaning().unwrap().psi_over_ch
    );
    // h and alpha are real*4 in PHANTOM's dumps; B/rho goes through B = rho
    // (B/rho) and back with the density of the real*4 h.
    for i in 0..p.len() {
        let rel = |a: f64, b: f64| ((a - b) / b).abs();
        assert!(rel(back.smoothing_length[i], p.smoothing_length[i]) < 6e-8);
        let alpha = p.viscosity_switch().unwrap().alpha[i];
        assert!((back.viscosity_switch().unwrap().alpha[i] - alpha).abs() <= 6e-8 * alpha);
        assert!(rel(back.density[i], p.density[i]) < 2e-7);
        let (a, b) = (
            back.magnetic().unwrap().evolved[i],
            p.magnetic().unwrap().evolved[i],
        );
        assert!((a - b).length() <= 2e-7 * b.length(), "{a} vs {b}");
    }
    // Masses that differ within one type cannot be written, and nothing is.
    p.mass[2] *= 1.01;
    let refused = dir.join("refused");
    let err = phantom::write(&refused, &p, &header)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("refused") && err.contains("particle 2"),
        "{err}"
    );
    assert!(!refused.exists());
}

/// PHANTOM runs a self-gravitating dump only if G = 1 by its own G
/// (6.672041e-8, 2.9e-4 below CODATA's) and otherwise resets the units to
/// au and Msun: G = 1 units are written with PHANTOM's G and read back as
/// phantom-rs's G = 1 units; other units pass through as they are.
#[test]
fn phantom_dumps_keep_unit_gravity_in_phantoms_constant() {
    use sph_io::phantom::{self, DumpHeader};
    let dir = scratch("phantom-units");
    let mut p = random_particles(20);
    for i in 0..p.len() {
        p.mass[i] = 1.0;
    }
    let gravitating = CodeUnits::with_unit_gravity(5e16, 1.988_409_870_698_051e33);
    for (units, unit_gravity) in [(gravitating, true), (CodeUnits::default(), false)] {
        let header = DumpHeader {
            time: 0.0,
            domain: Domain::open(),
            hfact: 1.2,
            gamma: 1.0,
            isothermal_sound_speed: Some(1.0),
            units,
            sinks: Vec::new(),
            sink_softening: 0.0,
        };
        let path = dir.join("units_dump");
        phantom::write(&path, &p, &header).unwrap();
        let dump = phantom::read(&path).unwrap();
        let (udist, umass, utime) = (
            dump.header_real("udist").unwrap(),
            dump.header_real("umass").unwrap(),
            dump.header_real("utime").unwrap(),
        );
        let phantom_g = 6.672041e-8 * umass * utime * utime / udist.powi(3);
        assert_eq!(
            (phantom_g - 1.0).abs() < 1e-14,
            unit_gravity,
            "G = {phantom_g}"
        );
        assert_eq!(dump.units(), units);
    }
}

/// A snapshot in three files (a distributed run's layout, `name.R.hdf5`):
/// read from any of its files it is the three parts in file order, bit for
/// bit, with NumFilesPerSnapshot and NumPart_Total as GADGET's; a restart
/// read file by file gives each file's share; a missing file, or a file
/// from another snapshot, is an error naming the file.
#[test]
fn a_snapshot_in_files_reads_back_whole_from_any_file() {
    let dir = scratch("parts");
    let all = random_particles(30);
    let shares = [0..7, 7..19, 19..30];
    let path = snapshot_path(&dir, "parts", 4);
    let mut meta = meta();
    meta.sinks = vec![Sink {
        id: 99,
        position: Vec3::splat(0.1),
        velocity: Vec3::ZERO,
        mass: 0.5,
        spin: Vec3::ZERO,
        accretion_radius: 0.01,
    }];
    let values = [("time", 0.25)];
    let state = snapshot::RestartState {
        values: &values,
        arrays: &[],
    };
    for (index, share) in shares.iter().enumerate() {
        let mut mine = all.clone();
        let keep: Vec<bool> = (0..all.len()).map(|i| share.contains(&i)).collect();
        mine.retain(&keep);
        let part = snapshot::FilePart {
            index,
            files: 3,
            total_particles: 30,
        };
        let file = snapshot::part_path(&path, index);
        snapshot::write_part(&file, &mine, &meta, false, part).unwrap();
        let restart = snapshot::part_path(&dir.join("parts_restart.h5"), index);
        snapshot::write_restart_part(&restart, &mine, &meta, &state, part).unwrap();
    }
    assert!(snapshot::part_path(&path, 0).ends_with("parts_00004.0.hdf5"));
    for index in 0..3 {
        let (read_meta, particles) = snapshot::read(&snapshot::part_path(&path, index)).unwrap();
        assert_eq!(particles, all, "read from file {index}");
        assert_eq!(read_meta.sinks, meta.sinks, "the sinks, from file 0");
    }
    let file0 = hdf5::File::open(snapshot::part_path(&path, 0)).unwrap();
    let header = file0.group("Header").unwrap();
    let files: i32 = header
        .attr("NumFilesPerSnapshot")
        .unwrap()
        .read_scalar()
        .unwrap();
    let this: Vec<u32> = header.attr("NumPart_ThisFile").unwrap().read_raw().unwrap();
    let total: Vec<u32> = header.attr("NumPart_Total").unwrap().read_raw().unwrap();
    assert_eq!((files, this[0], total[0]), (3, 7, 30));
    // A restart by file: files 0 and 2 on one rank of two, 1 on the other.
    let restart = snapshot::part_path(&dir.join("parts_restart.h5"), 0);
    let even = snapshot::read_restart_parts(&restart, |k| k % 2 == 0).unwrap();
    let odd = snapshot::read_restart_parts(&restart, |k| k % 2 == 1).unwrap();
    assert_eq!(even.particles.len() + odd.particles.len(), 30);
    assert_eq!(odd.particles.id, all.id[7..19].to_vec());
    assert_eq!(even.values, vec![("time".to_string(), 0.25)]);
    let none = snapshot::read_restart_parts(&restart, |_| false).unwrap();
    assert!(none.particles.is_empty() && none.values == even.values);
    // File 1 of another snapshot in its place: the count is wrong.
    let other = random_particles(3);
    let part = snapshot::FilePart {
        index: 1,
        files: 3,
        total_particles: 3,
    };
    snapshot::write_part(&snapshot::part_path(&path, 1), &other, &meta, false, part).unwrap();
    let err = snapshot::read(&snapshot::part_path(&path, 0))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("parts_00004.0.hdf5") && err.contains("NumPart_Total"),
        "{err}"
    );
    std::fs::remove_file(snapshot::part_path(&path, 2)).unwrap();
    let err = snapshot::read(&snapshot::part_path(&path, 0))
        .unwrap_err()
        .to_string();
    assert!(err.contains("parts_00004.2.hdf5"), "{err}");
}
