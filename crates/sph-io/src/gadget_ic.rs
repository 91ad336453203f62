//! Initial-condition files in the GADGET-HDF5 layout that other codes'
//! set-up tools write (SWIFT, GIZMO, GADGET-4): `/Header` with `BoxSize`
//! (and `MassTable` when the masses are not per particle), `/PartType0/`
//! with `Coordinates` and `Velocities`, and where present `Masses`,
//! `ParticleIDs`, `InternalEnergy`, `Density`, `SmoothingLength` and the
//! field (`MagneticFluxDensities`, SWIFT; `MagneticField`, GIZMO/GADGET).
//!
//! The box is periodic, [0, BoxSize] on each axis, as these codes define
//! it. h is only a starting guess (the engine solves h and rho together
//! for the scene's hfact): hfact (m/rho)^(1/3) with rho from `Density`,
//! else half of `SmoothingLength` (the cubic kernel's support in GADGET's
//! convention), else hfact times the mean spacing. B/rho is set from the
//! same density estimate, and the engine re-derives it from its own
//! density so that B is the file's.

use crate::snapshot::SnapshotError;
use sph_core::{Domain, FieldGroups, Particles, Vec3};
use std::path::Path;

/// The hfact of the starting guess for h (the engine's solve replaces it).
const GUESS_HFACT: f64 = 1.2;

/// Whether `path` is an HDF5 file in the GADGET layout not written by
/// phantom-rs (no `/Header/PhantomRsFormatVersion`).
pub fn is_foreign(path: &Path) -> bool {
    hdf5::File::open(path)
        .and_then(|f| f.group("Header"))
        .is_ok_and(|h| h.attr("PhantomRsFormatVersion").is_err())
}

/// The gas particles and the periodic domain of an initial-condition file.
pub fn read(path: &Path) -> Result<(Domain, Particles), SnapshotError> {
    let invalid = |message: String| SnapshotError::Invalid {
        path: path.display().to_string(),
        message,
    };
    let file = hdf5::File::open(path).map_err(|e| SnapshotError::Hdf5 {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let header = file
        .group("Header")
        .map_err(|_| invalid("no /Header group".into()))?;
    let box_size: Vec<f64> = header
        .attr("BoxSize")
        .and_then(|a| a.read_raw())
        .map_err(|_| invalid("/Header has no BoxSize (the periodic box)".into()))?;
    let lengths = match box_size[..] {
        [l] => Vec3::splat(l),
        [x, y, z] => Vec3::new(x, y, z),
        _ => {
            return Err(invalid(format!(
                "/Header/BoxSize has {} entries",
                box_size.len()
            )));
        }
    };
    let domain =
        Domain::periodic(Vec3::ZERO, lengths).map_err(|e| invalid(format!("BoxSize: {e}")))?;
    let gas = file
        .group("PartType0")
        .map_err(|_| invalid("no /PartType0 group (gas particles)".into()))?;
    let read = |name: &str| -> Option<Result<Vec<f64>, SnapshotError>> {
        let dataset = gas.dataset(name).ok()?;
        Some(
            dataset
                .read_raw::<f64>()
                .map_err(|e| invalid(format!("/PartType0/{name}: {e}"))),
        )
    };
    let required = |name: &str| {
        read(name).unwrap_or_else(|| Err(invalid(format!("missing dataset /PartType0/{name}"))))
    };
    let coordinates = required("Coordinates")?;
    let n = coordinates.len() / 3;
    let sized = |name: &str, values: Vec<f64>, components: usize| {
        if values.len() == n * components {
            Ok(values)
        } else {
            Err(invalid(format!(
                "/PartType0/{name} has {} values for {n} particles",
                values.len()
            )))
        }
    };
    let coordinates = sized("Coordinates", coordinates, 3)?;
    let velocities = sized("Velocities", required("Velocities")?, 3)?;
    let masses = match read("Masses") {
        Some(values) => sized("Masses", values?, 1)?,
        None => {
            let table: Vec<f64> = header
                .attr("MassTable")
                .and_then(|a| a.read_raw())
                .map_err(|_| invalid("neither /PartType0/Masses nor /Header/MassTable".into()))?;
            match table.first() {
                Some(&m) if m > 0.0 => vec![m; n],
                _ => {
                    return Err(invalid(
                        "/Header/MassTable[0] is not a positive gas mass".into(),
                    ));
                }
            }
        }
    };
    let optional = |name: &str, components: usize| -> Result<Option<Vec<f64>>, SnapshotError> {
        read(name).map(|v| sized(name, v?, components)).transpose()
    };
    let internal_energy = optional("InternalEnergy", 1)?;
    let density = optional("Density", 1)?;
    let smoothing_length = optional("SmoothingLength", 1)?;
    let field = match optional("MagneticFluxDensities", 3)? {
        Some(b) => Some(b),
        None => optional("MagneticField", 3)?,
    };
    let ids: Option<Vec<u64>> = gas
        .dataset("ParticleIDs")
        .ok()
        .map(|d| d.read_raw::<u64>())
        .transpose()
        .map_err(|e| invalid(format!("/PartType0/ParticleIDs: {e}")))?;

    let groups = FieldGroups {
        thermal: internal_energy.is_some(),
        magnetic: field.is_some(),
        ..FieldGroups::default()
    };
    let mut particles = Particles::new(n, groups);
    let vec3 = |v: &[f64], i: usize| Vec3::new(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
    let mean_density = masses.iter().sum::<f64>() / domain.volume();
    for i in 0..n {
        particles.position[i] = vec3(&coordinates, i);
        particles.velocity[i] = vec3(&velocities, i);
        particles.mass[i] = masses[i];
        let rho = density.as_ref().map_or(mean_density, |d| d[i]);
        particles.density[i] = rho;
        particles.smoothing_length[i] = match (&density, &smoothing_length) {
            (Some(_), _) | (None, None) => GUESS_HFACT * (masses[i] / rho).cbrt(),
            (None, Some(support)) => 0.5 * support[i],
        };
    }
    if let Some(ids) = ids {
        if ids.len() != n {
            return Err(invalid(format!(
                "/PartType0/ParticleIDs has {} values for {n} particles",
                ids.len()
            )));
        }
        particles.id = ids;
    }
    if let (Some(t), Some(u)) = (particles.thermal_mut(), internal_energy) {
        t.internal_energy = u;
    }
    let densities = particles.density.clone();
    if let (Some(m), Some(b)) = (particles.magnetic_mut(), field) {
        m.set_b_over_rho((0..n).map(|i| vec3(&b, i) / densities[i]).collect());
    }
    particles
        .validate()
        .map_err(|err| invalid(err.to_string()))?;
    Ok((domain, particles))
}
