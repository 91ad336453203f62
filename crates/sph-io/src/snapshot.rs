//! HDF5 snapshots in the GADGET-HDF5 layout, so `yt.load()` opens them
//! unchanged: `/Header` (BoxSize, NumPart_ThisFile, NumPart_Total, MassTable,
//! Time, Redshift, NumFilesPerSnapshot, ...), `/PartType0/<field>` for every
//! field of the registry ([`crate::fields::FIELDS`]) whose physics the run
//! has, `/PartType5` for sink particles (`crate::sink_datasets`), `/Units`
//! (cgs conversions), `/Parameters` (the scene, verbatim).
//!
//! Files are written atomically: to a temporary name in the same directory,
//! flushed and synced, then renamed, so a run killed at any moment never
//! leaves a half-written file under a final name.

use crate::fields::{FIELDS, Kind, extract, inject, present};
use crate::sink_datasets::{SINK_TYPE, read_sinks, write_sinks};
use hdf5::types::FixedAscii;
use sph_core::units::CodeUnits;
use sph_core::{Boundary, Domain, FieldGroups, Particles, Sink, Vec3};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The layout version written to `/Header/PhantomRsFormatVersion`.
pub const FORMAT_VERSION: u32 = 1;

/// Why a snapshot could not be written or read; names the file.
#[derive(Debug, Error)]
pub enum SnapshotError {
    /// The HDF5 library reported an error.
    #[error("{path}: {message}")]
    Hdf5 {
        /// File.
        path: String,
        /// What failed.
        message: String,
    },
    /// The file is readable but not a phantom-rs snapshot, or misses data.
    #[error("{path}: {message}")]
    Invalid {
        /// File.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// What a snapshot holds besides the particle fields.
#[derive(Debug, Clone, PartialEq)]
pub struct SnapshotMeta {
    /// Simulation time.
    pub time: f64,
    /// The domain.
    pub domain: Domain,
    /// Kernel support radius in units of h (SmoothingLength = radius x h).
    pub kernel_radius: f64,
    /// The smoothing-length factor of h = hfact (m/rho)^(1/3).
    pub hfact: f64,
    /// Physical size of the code units.
    pub units: CodeUnits,
    /// The scene that produced the run (TOML text).
    pub scene: String,
    /// The sink particles (`/PartType5`; empty without sinks).
    pub sinks: Vec<Sink>,
}

/// `<dir>/<name>_NNNNN.h5`.
pub fn snapshot_path(dir: &Path, name: &str, index: usize) -> PathBuf {
    dir.join(format!("{name}_{index:05}.h5"))
}

/// Which file of a snapshot a file is: a distributed run writes one per
/// rank, in GADGET's multi-file layout (`name_NNNNN.R.hdf5` beside each
/// other, `/Header/NumFilesPerSnapshot` the number of files,
/// `NumPart_ThisFile` this file's particles and `NumPart_Total` all of
/// them), which yt opens as one snapshot from its file 0 and [`read`]
/// reads whole from any of its files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FilePart {
    /// This file's number, in `0..files`.
    pub index: usize,
    /// The files of the snapshot.
    pub files: usize,
    /// The gas particles over every file.
    pub total_particles: u64,
}

impl FilePart {
    /// The one file of a snapshot of `particles` particles.
    pub fn whole(particles: usize) -> Self {
        Self {
            index: 0,
            files: 1,
            total_particles: particles as u64,
        }
    }
}

/// The path of file `index` of the snapshot written at `path` (as
/// [`snapshot_path`] names it): `name_NNNNN.h5` -> `name_NNNNN.R.hdf5`.
/// The `.hdf5` of GADGET's and SWIFT's multi-file snapshots, which yt's
/// GADGET frontend requires to find the other files from file 0.
pub fn part_path(path: &Path, index: usize) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!("{stem}.{index}.hdf5"))
}

/// The path of file `index` of the multi-file snapshot one of whose files
/// is `path` (`name_NNNNN.R.hdf5`).
fn sibling(path: &Path, index: usize) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let base = match stem.rsplit_once('.') {
        Some((base, number)) if number.parse::<usize>().is_ok() => base.to_string(),
        _ => stem,
    };
    path.with_file_name(format!("{base}.{index}.hdf5"))
}

pub(crate) fn h5err(path: &Path) -> impl Fn(hdf5::Error) -> SnapshotError + '_ {
    move |e| SnapshotError::Hdf5 {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn ascii<const N: usize>(text: &str) -> FixedAscii<N> {
    let bytes: Vec<u8> = text.bytes().filter(u8::is_ascii).take(N).collect();
    FixedAscii::from_ascii(&bytes).unwrap_or_default()
}

/// Write a snapshot atomically (temporary file, fsync, rename).
pub fn write(
    path: &Path,
    particles: &Particles,
    meta: &SnapshotMeta,
    gzip: bool,
) -> Result<(), SnapshotError> {
    let part = FilePart::whole(particles.len());
    write_with_state(path, particles, meta, gzip, &RestartState::default(), part)
}

/// Write file `part` of a multi-file snapshot (its particles, at `path`,
/// which [`part_path`] names) atomically. The sinks are written to file 0.
pub fn write_part(
    path: &Path,
    particles: &Particles,
    meta: &SnapshotMeta,
    gzip: bool,
    part: FilePart,
) -> Result<(), SnapshotError> {
    write_with_state(path, particles, meta, gzip, &RestartState::default(), part)
}

/// What a restart stores beside the particles, in `/Restart`: named
/// integrator values (attributes) and named per-particle arrays (datasets,
/// in the particles' order; the individual timesteps' state).
#[derive(Debug, Clone, Copy, Default)]
pub struct RestartState<'a> {
    /// Named values.
    pub values: &'a [(&'a str, f64)],
    /// Named per-particle arrays.
    pub arrays: &'a [(&'a str, Vec<f64>)],
}

/// Write a restart: a snapshot with every evolved field at full precision
/// plus the named integrator values and per-particle arrays in `/Restart`
/// (self-describing, so a restart continues with any thread count).
pub fn write_restart(
    path: &Path,
    particles: &Particles,
    meta: &SnapshotMeta,
    state: &RestartState<'_>,
) -> Result<(), SnapshotError> {
    write_with_state(
        path,
        particles,
        meta,
        false,
        state,
        FilePart::whole(particles.len()),
    )
}

/// Write file `part` of a multi-file restart (as [`write_part`]; every
/// file holds the same `/Restart` values, and its own particles' arrays).
pub fn write_restart_part(
    path: &Path,
    particles: &Particles,
    meta: &SnapshotMeta,
    state: &RestartState<'_>,
    part: FilePart,
) -> Result<(), SnapshotError> {
    write_with_state(path, particles, meta, false, state, part)
}

/// What a restart file holds: metadata, particles, and the named values
/// and per-particle arrays of `/Restart`.
#[derive(Debug, Clone)]
pub struct RestartContents {
    /// The snapshot's metadata.
    pub meta: SnapshotMeta,
    /// The particles.
    pub particles: Particles,
    /// The named integrator values.
    pub values: Vec<(String, f64)>,
    /// The named per-particle arrays (none with global timesteps).
    pub arrays: Vec<(String, Vec<f64>)>,
}

/// Read a restart: metadata, particles and the `/Restart` values and
/// arrays (every file of a multi-file restart, in file order).
pub fn read_restart(path: &Path) -> Result<RestartContents, SnapshotError> {
    read_restart_parts(path, |_| true)
}

/// Read the files of a restart that `wanted` selects by number (a
/// single-file restart is file 0; the metadata and values always come
/// back): a rank of a distributed run reads its share of the files.
pub fn read_restart_parts(
    path: &Path,
    wanted: impl Fn(usize) -> bool,
) -> Result<RestartContents, SnapshotError> {
    let files = file_count(path)?;
    let mut whole: Option<RestartContents> = None;
    for index in (0..files).filter(|&k| wanted(k)) {
        let file = if files == 1 {
            path.to_path_buf()
        } else {
            sibling(path, index)
        };
        let part = read_restart_file(&file)?;
        match &mut whole {
            None => whole = Some(part),
            Some(w) => {
                append_particles(&mut w.particles, &part.particles, &file)?;
                for ((_, values), (_, more)) in w.arrays.iter_mut().zip(part.arrays) {
                    values.extend(more);
                }
            }
        }
    }
    match whole {
        Some(w) => {
            if files > 1 && (0..files).all(&wanted) {
                check_total(&sibling(path, 0), w.particles.len())?;
            }
            Ok(w)
        }
        None => {
            // No file wanted: the metadata and values, no particles.
            let first = if files == 1 {
                path.to_path_buf()
            } else {
                sibling(path, 0)
            };
            let mut w = read_restart_file(&first)?;
            let none = vec![false; w.particles.len()];
            w.particles.retain(&none);
            for (_, values) in &mut w.arrays {
                values.clear();
            }
            Ok(w)
        }
    }
}

/// `/Header/NumFilesPerSnapshot` of the snapshot at `path` (1 when absent).
fn file_count(path: &Path) -> Result<usize, SnapshotError> {
    let e = h5err(path);
    let file = hdf5::File::open(path).map_err(&e)?;
    let files = file
        .group("Header")
        .and_then(|h| h.attr("NumFilesPerSnapshot"))
        .and_then(|a| a.read_scalar::<i32>())
        .unwrap_or(1);
    Ok(files.max(1) as usize)
}

/// Append `more` (read from `path`) to `all`: the same field groups.
fn append_particles(
    all: &mut Particles,
    more: &Particles,
    path: &Path,
) -> Result<(), SnapshotError> {
    let mut words = Vec::new();
    let indices: Vec<usize> = (0..more.len()).collect();
    more.pack(&indices, &mut words);
    if more.groups() != all.groups() {
        return Err(SnapshotError::Invalid {
            path: path.display().to_string(),
            message: "its fields differ from the snapshot's other files".into(),
        });
    }
    all.append_packed(&words, more.len())
        .map(|_| ())
        .map_err(|err| SnapshotError::Invalid {
            path: path.display().to_string(),
            message: err.to_string(),
        })
}

/// One file of a restart.
fn read_restart_file(path: &Path) -> Result<RestartContents, SnapshotError> {
    let (meta, particles) = read_file(path)?;
    let e = h5err(path);
    let file = hdf5::File::open(path).map_err(&e)?;
    let group = file.group("Restart").map_err(|_| SnapshotError::Invalid {
        path: path.display().to_string(),
        message: "a snapshot, not a restart (no /Restart group)".into(),
    })?;
    let mut state = Vec::new();
    for name in group.attr_names().map_err(&e)? {
        let value = group
            .attr(&name)
            .and_then(|a| a.read_scalar::<f64>())
            .map_err(&e)?;
        state.push((name, value));
    }
    let mut arrays = Vec::new();
    for name in group.member_names().map_err(&e)? {
        let values = group
            .dataset(&name)
            .and_then(|d| d.read_raw::<f64>())
            .map_err(&e)?;
        if values.len() != particles.len() {
            return Err(SnapshotError::Invalid {
                path: path.display().to_string(),
                message: format!(
                    "/Restart/{name} has {} values for {} particles",
                    values.len(),
                    particles.len()
                ),
            });
        }
        arrays.push((name, values));
    }
    Ok(RestartContents {
        meta,
        particles,
        values: state,
        arrays,
    })
}

fn write_with_state(
    path: &Path,
    particles: &Particles,
    meta: &SnapshotMeta,
    gzip: bool,
    state: &RestartState<'_>,
    part: FilePart,
) -> Result<(), SnapshotError> {
    crate::atomic::replace_with(
        path,
        |tmp| write_file(tmp, particles, meta, gzip, state, part),
        |p, e| SnapshotError::Hdf5 {
            path: p.display().to_string(),
            message: e.to_string(),
        },
    )
}

fn write_file(
    path: &Path,
    p: &Particles,
    meta: &SnapshotMeta,
    gzip: bool,
    state: &RestartState<'_>,
    part: FilePart,
) -> Result<(), SnapshotError> {
    let e = h5err(path);
    let file = hdf5::File::create(path).map_err(&e)?;
    if !state.values.is_empty() {
        let restart = file.create_group("Restart").map_err(&e)?;
        for (name, value) in state.values {
            restart
                .new_attr::<f64>()
                .create(*name)
                .map_err(&e)?
                .write_scalar(value)
                .map_err(&e)?;
        }
        for (name, values) in state.arrays {
            restart
                .new_dataset_builder()
                .fletcher32()
                .with_data(values)
                .create(*name)
                .map_err(&e)?;
        }
    }
    let n = p.len();
    let header = file.create_group("Header").map_err(&e)?;
    let lengths = meta.domain.lengths();
    let cubic = lengths.x == lengths.y && lengths.y == lengths.z && lengths.is_finite();
    let open = !lengths.x.is_finite() && !lengths.y.is_finite() && !lengths.z.is_finite();
    if cubic || open {
        // GADGET's BoxSize is one number, 0 for an open domain (yt then
        // takes the extent from a bounding_box); an array only for a box
        // whose sides differ.
        let size = if open { 0.0 } else { lengths.x };
        header
            .new_attr::<f64>()
            .create("BoxSize")
            .map_err(&e)?
            .write_scalar(&size)
            .map_err(&e)?;
    } else {
        let finite: Vec<f64> = lengths
            .to_array()
            .iter()
            .map(|l| if l.is_finite() { *l } else { 0.0 })
            .collect();
        header
            .new_attr_builder()
            .with_data(&finite)
            .create("BoxSize")
            .map_err(&e)?;
    }
    // The sinks are file 0's.
    let sinks: &[Sink] = if part.index == 0 { &meta.sinks } else { &[] };
    let mut counts: [u32; 6] = [n as u32, 0, 0, 0, 0, 0];
    counts[SINK_TYPE] = sinks.len() as u32;
    let total = part.total_particles;
    let mut totals: [u32; 6] = [total as u32, 0, 0, 0, 0, 0];
    totals[SINK_TYPE] = meta.sinks.len() as u32;
    let high: [u32; 6] = [(total >> 32) as u32, 0, 0, 0, 0, 0];
    header
        .new_attr_builder()
        .with_data(&counts)
        .create("NumPart_ThisFile")
        .map_err(&e)?;
    header
        .new_attr_builder()
        .with_data(&totals)
        .create("NumPart_Total")
        .map_err(&e)?;
    header
        .new_attr_builder()
        .with_data(&high)
        .create("NumPart_Total_HighWord")
        .map_err(&e)?;
    header
        .new_attr_builder()
        .with_data(&[0.0f64; 6])
        .create("MassTable")
        .map_err(&e)?;
    for (name, value) in [
        ("Time", meta.time),
        ("Redshift", 0.0),
        ("HubbleParam", 1.0),
        ("Omega0", 0.0),
        ("OmegaLambda", 0.0),
    ] {
        header
            .new_attr::<f64>()
            .create(name)
            .map_err(&e)?
            .write_scalar(&value)
            .map_err(&e)?;
    }
    header
        .new_attr::<i32>()
        .create("NumFilesPerSnapshot")
        .map_err(&e)?
        .write_scalar(&(part.files as i32))
        .map_err(&e)?;
    header
        .new_attr::<i32>()
        .create("Flag_DoublePrecision")
        .map_err(&e)?
        .write_scalar(&1)
        .map_err(&e)?;
    header
        .new_attr::<u32>()
        .create("PhantomRsFormatVersion")
        .map_err(&e)?
        .write_scalar(&FORMAT_VERSION)
        .map_err(&e)?;
    header
        .new_attr::<FixedAscii<16>>()
        .create("Code")
        .map_err(&e)?
        .write_scalar(&ascii::<16>("phantom-rs"))
        .map_err(&e)?;
    header
        .new_attr::<f64>()
        .create("KernelRadius")
        .map_err(&e)?
        .write_scalar(&meta.kernel_radius)
        .map_err(&e)?;
    header
        .new_attr::<f64>()
        .create("HFact")
        .map_err(&e)?
        .write_scalar(&meta.hfact)
        .map_err(&e)?;
    let min = meta.domain.min().to_array();
    let max = meta.domain.max().to_array();
    header
        .new_attr_builder()
        .with_data(&min)
        .create("DomainMin")
        .map_err(&e)?;
    header
        .new_attr_builder()
        .with_data(&max)
        .create("DomainMax")
        .map_err(&e)?;
    let periodic: Vec<u8> = meta
        .domain
        .boundaries()
        .iter()
        .map(|b| (*b == Boundary::Periodic) as u8)
        .collect();
    header
        .new_attr_builder()
        .with_data(&periodic)
        .create("Periodic")
        .map_err(&e)?;

    let units = file.create_group("Units").map_err(&e)?;
    let u = &meta.units;
    for (name, value) in [
        ("UnitLength_in_cm", u.length_cm),
        ("UnitMass_in_g", u.mass_g),
        ("UnitTime_in_s", u.time_s),
        ("UnitVelocity_in_cm_per_s", u.velocity_cgs()),
        ("UnitMagneticField_in_gauss", u.magnetic_field_gauss()),
    ] {
        units
            .new_attr::<f64>()
            .create(name)
            .map_err(&e)?
            .write_scalar(&value)
            .map_err(&e)?;
    }
    let parameters = file.create_group("Parameters").map_err(&e)?;
    parameters
        .new_dataset_builder()
        .with_data(meta.scene.as_bytes())
        .create("scene_toml")
        .map_err(&e)?;

    let group = file.create_group("PartType0").map_err(&e)?;
    for spec in FIELDS.iter().filter(|s| present(p, s.owner)) {
        let values = extract(spec, p, meta.kernel_radius).unwrap_or_default();
        // Fletcher-32 checksums on every dataset: a flipped bit on disk is a
        // read error naming the dataset, not a silently wrong value.
        let builder = group.new_dataset_builder().fletcher32();
        let builder = if gzip { builder.deflate(4) } else { builder };
        let dataset = match (spec.kind, spec.components) {
            (Kind::Id, _) => builder.with_data(&p.id).create(spec.name),
            (Kind::Flag, _) => {
                let flags: Vec<u8> = values.iter().map(|&v| v as u8).collect();
                builder.with_data(&flags).create(spec.name)
            }
            (Kind::Real, 1) => builder.with_data(&values).create(spec.name),
            (Kind::Real, c) => {
                let array = ndarray::Array2::from_shape_vec((n, c), values).map_err(|err| {
                    SnapshotError::Invalid {
                        path: path.display().to_string(),
                        message: format!("{}: {err}", spec.name),
                    }
                })?;
                builder.with_data(&array).create(spec.name)
            }
        }
        .map_err(&e)?;
        let d = spec.dimensions;
        describe(&dataset, spec.description, [d.length, d.mass, d.time], path)?;
    }
    write_sinks(&file, sinks, path)?;
    file.flush().map_err(&e)?;
    Ok(())
}

/// A dataset's `description` and its cgs scaling exponents
/// (`length_scaling`, `mass_scaling`, `time_scaling`), as yt's GADGET
/// frontend and SWIFT's files carry them.
pub(crate) fn describe(
    dataset: &hdf5::Dataset,
    description: &str,
    [length, mass, time]: [i8; 3],
    path: &Path,
) -> Result<(), SnapshotError> {
    let e = h5err(path);
    dataset
        .new_attr::<FixedAscii<128>>()
        .create("description")
        .map_err(&e)?
        .write_scalar(&ascii::<128>(description))
        .map_err(&e)?;
    for (name, value) in [
        ("length_scaling", length),
        ("mass_scaling", mass),
        ("time_scaling", time),
    ] {
        dataset
            .new_attr::<i8>()
            .create(name)
            .map_err(&e)?
            .write_scalar(&value)
            .map_err(&e)?;
    }
    Ok(())
}

/// Read a snapshot written by [`write()`] (or every file of one written by
/// [`write_part`], from any of its files): its metadata and particles.
pub fn read(path: &Path) -> Result<(SnapshotMeta, Particles), SnapshotError> {
    let files = file_count(path)?;
    if files == 1 {
        return read_file(path);
    }
    let first = sibling(path, 0);
    let (meta, mut particles) = read_file(&first)?;
    for index in 1..files {
        let file = sibling(path, index);
        let (_, more) = read_file(&file)?;
        append_particles(&mut particles, &more, &file)?;
    }
    check_total(&first, particles.len())?;
    Ok((meta, particles))
}

/// The files of a multi-file snapshot must hold the `NumPart_Total` its
/// file 0 announces (a file left over from another run would not).
fn check_total(first: &Path, found: usize) -> Result<(), SnapshotError> {
    let e = h5err(first);
    let header = hdf5::File::open(first)
        .map_err(&e)?
        .group("Header")
        .map_err(&e)?;
    let low: Vec<u32> = header
        .attr("NumPart_Total")
        .and_then(|a| a.read_raw())
        .map_err(&e)?;
    let high: Vec<u32> = header
        .attr("NumPart_Total_HighWord")
        .and_then(|a| a.read_raw())
        .unwrap_or_default();
    let total = u64::from(low.first().copied().unwrap_or(0))
        | (u64::from(high.first().copied().unwrap_or(0)) << 32);
    if total != found as u64 {
        return Err(SnapshotError::Invalid {
            path: first.display().to_string(),
            message: format!(
                "NumPart_Total announces {total} gas particles but the snapshot's files hold {found}"
            ),
        });
    }
    Ok(())
}

/// One file of a snapshot.
fn read_file(path: &Path) -> Result<(SnapshotMeta, Particles), SnapshotError> {
    let e = h5err(path);
    let invalid = |message: String| SnapshotError::Invalid {
        path: path.display().to_string(),
        message,
    };
    let file = hdf5::File::open(path).map_err(&e)?;
    let header = file
        .group("Header")
        .map_err(|_| invalid("no /Header group".into()))?;
    let attr_f64 = |name: &str| -> Result<f64, SnapshotError> {
        header
            .attr(name)
            .and_then(|a| a.read_scalar::<f64>())
            .map_err(|_| invalid(format!("/Header has no {name}")))
    };
    let version = header
        .attr("PhantomRsFormatVersion")
        .and_then(|a| a.read_scalar::<u32>())
        .map_err(|_| {
            invalid("not a phantom-rs snapshot (no /Header/PhantomRsFormatVersion)".into())
        })?;
    if version > FORMAT_VERSION {
        return Err(invalid(format!(
            "format version {version} is newer than this build reads ({FORMAT_VERSION})"
        )));
    }
    let counts: Vec<u32> = header
        .attr("NumPart_ThisFile")
        .and_then(|a| a.read_raw())
        .map_err(&e)?;
    let n = *counts
        .first()
        .ok_or_else(|| invalid("empty NumPart_ThisFile".into()))? as usize;
    let vec3 = |name: &str| -> Result<Vec3, SnapshotError> {
        let v: Vec<f64> = header
            .attr(name)
            .and_then(|a| a.read_raw())
            .map_err(|_| invalid(format!("/Header has no {name}")))?;
        (v.len() == 3)
            .then(|| Vec3::new(v[0], v[1], v[2]))
            .ok_or_else(|| invalid(format!("{name} has {} entries", v.len())))
    };
    let periodic: Vec<u8> = header
        .attr("Periodic")
        .and_then(|a| a.read_raw())
        .map_err(&e)?;
    let boundaries: [Boundary; 3] = std::array::from_fn(|i| {
        if periodic.get(i) == Some(&1) {
            Boundary::Periodic
        } else {
            Boundary::Open
        }
    });
    let domain = Domain::new(vec3("DomainMin")?, vec3("DomainMax")?, boundaries)
        .map_err(|err| invalid(err.to_string()))?;
    let units_group = file
        .group("Units")
        .map_err(|_| invalid("no /Units group".into()))?;
    let unit = |name: &str| {
        units_group
            .attr(name)
            .and_then(|a| a.read_scalar::<f64>())
            .map_err(|_| invalid(format!("/Units has no {name}")))
    };
    let units = CodeUnits {
        length_cm: unit("UnitLength_in_cm")?,
        mass_g: unit("UnitMass_in_g")?,
        time_s: unit("UnitTime_in_s")?,
    };
    let scene_bytes: Vec<u8> = file
        .dataset("Parameters/scene_toml")
        .and_then(|d| d.read_raw())
        .map_err(&e)?;
    let meta = SnapshotMeta {
        time: attr_f64("Time")?,
        domain,
        kernel_radius: attr_f64("KernelRadius")?,
        hfact: attr_f64("HFact")?,
        units,
        scene: String::from_utf8_lossy(&scene_bytes).into_owned(),
        sinks: read_sinks(
            &file,
            counts.get(SINK_TYPE).map_or(0, |&c| c as usize),
            path,
        )?,
    };
    let group = file
        .group("PartType0")
        .map_err(|_| invalid("no /PartType0 group".into()))?;
    let has = |name: &str| group.dataset(name).is_ok();
    let groups = FieldGroups {
        thermal: has("InternalEnergy"),
        viscosity_switch: has("ViscosityAlpha"),
        magnetic: has("MagneticFieldOverDensity") || has("MagneticFieldRate"),
        cleaning: has("DivergenceCleaningPsiOverCh"),
        boundary: has("Fixed"),
        euler_potentials: has("EulerPotentialAlpha"),
    };
    let mut particles = Particles::new(n, groups);
    // The file holds the variable its run evolved (and that variable's
    // datasets): B with its rate, or B/rho with its own.
    if let Some(m) = particles.magnetic_mut()
        && has("MagneticFieldRate")
    {
        m.variable = sph_core::MagneticVariable::Field;
    }
    let wanted: Vec<_> = FIELDS
        .iter()
        .filter(|s| present(&particles, s.owner))
        .collect();
    for spec in wanted {
        if (spec.derived)(&particles) {
            continue;
        }
        let dataset = group
            .dataset(spec.name)
            .map_err(|_| invalid(format!("missing dataset /PartType0/{}", spec.name)))?;
        let values: Vec<f64> = match spec.kind {
            Kind::Id => dataset
                .read_raw::<u64>()
                .map_err(&e)?
                .into_iter()
                .map(|v| v as f64)
                .collect(),
            Kind::Flag => dataset
                .read_raw::<u8>()
                .map_err(&e)?
                .into_iter()
                .map(f64::from)
                .collect(),
            Kind::Real => dataset.read_raw::<f64>().map_err(&e)?,
        };
        if values.len() != n * spec.components {
            return Err(invalid(format!(
                "/PartType0/{} has {} values, expected {}",
                spec.name,
                values.len(),
                n * spec.components
            )));
        }
        if spec.kind == Kind::Id {
            particles.id = dataset.read_raw::<u64>().map_err(&e)?;
        } else {
            inject(spec, &mut particles, &values);
        }
    }
    particles
        .validate()
        .map_err(|err| invalid(err.to_string()))?;
    Ok((meta, particles))
}
