//! Sink particles in a snapshot: `/PartType5`, the GADGET-HDF5 type of
//! sinks and stars (what yt and SWIFT read as point masses), one row per
//! sink in its order: `Coordinates`, `Velocities`, `Masses`, `ParticleIDs`,
//! `AccretionRadius`, `Spin` (angular momentum about the sink), each with
//! its description and cgs scaling exponents as the gas's datasets carry.

use crate::snapshot::{SnapshotError, describe, h5err};
use sph_core::{Sink, Vec3};
use std::path::Path;

/// The GADGET particle type of sinks.
pub(crate) const SINK_TYPE: usize = 5;

/// A dataset's name, description and (length, mass, time) exponents.
struct SinkDataset {
    name: &'static str,
    description: &'static str,
    dimensions: [i8; 3],
}

const POSITION: SinkDataset = SinkDataset {
    name: "Coordinates",
    description: "sink position",
    dimensions: [1, 0, 0],
};
const VELOCITY: SinkDataset = SinkDataset {
    name: "Velocities",
    description: "sink velocity",
    dimensions: [1, 0, -1],
};
const MASS: SinkDataset = SinkDataset {
    name: "Masses",
    description: "sink mass (the gas it accreted included)",
    dimensions: [0, 1, 0],
};
const ID: SinkDataset = SinkDataset {
    name: "ParticleIDs",
    description: "sink id (that of the gas particle it formed from)",
    dimensions: [0, 0, 0],
};
const RADIUS: SinkDataset = SinkDataset {
    name: "AccretionRadius",
    description: "accretion radius r_acc (PHANTOM's h_acc)",
    dimensions: [1, 0, 0],
};
const SPIN: SinkDataset = SinkDataset {
    name: "Spin",
    description: "angular momentum about the sink (the accreted gas's orbital part)",
    dimensions: [2, 1, -1],
};

/// Write `sinks` as `/PartType5` (nothing when there are none).
pub(crate) fn write_sinks(
    file: &hdf5::File,
    sinks: &[Sink],
    path: &Path,
) -> Result<(), SnapshotError> {
    if sinks.is_empty() {
        return Ok(());
    }
    let e = h5err(path);
    let group = file.create_group("PartType5").map_err(&e)?;
    let rows = |f: fn(&Sink) -> Vec3| -> ndarray::Array2<f64> {
        ndarray::Array2::from_shape_fn((sinks.len(), 3), |(k, c)| f(&sinks[k]).to_array()[c])
    };
    let scalars = |f: fn(&Sink) -> f64| -> Vec<f64> { sinks.iter().map(f).collect() };
    let ids: Vec<u64> = sinks.iter().map(|s| s.id).collect();
    let builder = || group.new_dataset_builder().fletcher32();
    let written = [
        (
            builder()
                .with_data(&rows(|s| s.position))
                .create(POSITION.name),
            &POSITION,
        ),
        (
            builder()
                .with_data(&rows(|s| s.velocity))
                .create(VELOCITY.name),
            &VELOCITY,
        ),
        (
            builder().with_data(&scalars(|s| s.mass)).create(MASS.name),
            &MASS,
        ),
        (builder().with_data(&ids).create(ID.name), &ID),
        (
            builder()
                .with_data(&scalars(|s| s.accretion_radius))
                .create(RADIUS.name),
            &RADIUS,
        ),
        (
            builder().with_data(&rows(|s| s.spin)).create(SPIN.name),
            &SPIN,
        ),
    ];
    for (dataset, spec) in written {
        describe(
            &dataset.map_err(&e)?,
            spec.description,
            spec.dimensions,
            path,
        )?;
    }
    Ok(())
}

/// Read the `count` sinks of `/PartType5`.
pub(crate) fn read_sinks(
    file: &hdf5::File,
    count: usize,
    path: &Path,
) -> Result<Vec<Sink>, SnapshotError> {
    if count == 0 {
        return Ok(Vec::new());
    }
    let e = h5err(path);
    let invalid = |message: String| SnapshotError::Invalid {
        path: path.display().to_string(),
        message,
    };
    let group = file.group("PartType5").map_err(|_| {
        invalid(format!(
            "NumPart_ThisFile[5] = {count} but there is no /PartType5 group"
        ))
    })?;
    let read = |spec: &SinkDataset, components: usize| -> Result<Vec<f64>, SnapshotError> {
        let values: Vec<f64> = group
            .dataset(spec.name)
            .map_err(|_| invalid(format!("missing dataset /PartType5/{}", spec.name)))?
            .read_raw()
            .map_err(&e)?;
        if values.len() != count * components {
            return Err(invalid(format!(
                "/PartType5/{} has {} values, expected {}",
                spec.name,
                values.len(),
                count * components
            )));
        }
        Ok(values)
    };
    let vec3 =
        |values: &[f64], k: usize| Vec3::new(values[3 * k], values[3 * k + 1], values[3 * k + 2]);
    let (position, velocity, spin) = (read(&POSITION, 3)?, read(&VELOCITY, 3)?, read(&SPIN, 3)?);
    let (mass, radius) = (read(&MASS, 1)?, read(&RADIUS, 1)?);
    let ids: Vec<u64> = group
        .dataset(ID.name)
        .map_err(|_| invalid(format!("missing dataset /PartType5/{}", ID.name)))?
        .read_raw()
        .map_err(&e)?;
    if ids.len() != count {
        return Err(invalid(format!(
            "/PartType5/{} has {} values, expected {count}",
            ID.name,
            ids.len()
        )));
    }
    Ok((0..count)
        .map(|k| Sink {
            id: ids[k],
            position: vec3(&position, k),
            velocity: vec3(&velocity, k),
            mass: mass[k],
            spin: vec3(&spin, k),
            accretion_radius: radius[k],
        })
        .collect())
}
