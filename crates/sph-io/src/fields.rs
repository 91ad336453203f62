//! The field registry: every per-particle quantity that any output format
//! carries, with its name, components, units and owning physics. Writers and
//! readers iterate over [`FIELDS`], so the formats cannot drift apart.

use sph_core::{MagneticVariable, Particles, Vec3};

/// Which part of the physics owns a field (and so whether a run has it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Owner {
    /// Always present.
    Core,
    /// Adiabatic gas: internal energy.
    Thermal,
    /// A viscosity switch: per-particle alpha.
    ViscositySwitch,
    /// MHD: the field, whichever variable is evolved.
    Magnetic,
    /// MHD evolving this variable: its value and rate.
    MagneticVariable(MagneticVariable),
    /// Divergence cleaning: psi/c_h.
    Cleaning,
    /// Fixed boundary particles.
    Boundary,
    /// Euler potentials.
    EulerPotentials,
}

/// Powers of the code units of length, mass and time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dimensions {
    /// Length exponent.
    pub length: i8,
    /// Mass exponent.
    pub mass: i8,
    /// Time exponent.
    pub time: i8,
}

const fn dims(length: i8, mass: i8, time: i8) -> Dimensions {
    Dimensions { length, mass, time }
}

/// How a field is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// 64-bit floats.
    Real,
    /// Unsigned 64-bit integers (particle ids).
    Id,
    /// 8-bit flags.
    Flag,
}

/// One registered field.
#[derive(Debug, Clone, Copy)]
pub struct FieldSpec {
    /// Dataset name (GADGET-HDF5 convention where one exists).
    pub name: &'static str,
    /// Components per particle (1 or 3).
    pub components: usize,
    /// Unit dimensions.
    pub dimensions: Dimensions,
    /// The physics that owns it.
    pub owner: Owner,
    /// One-line description, written as the dataset's `description` attribute.
    pub description: &'static str,
    /// Storage type.
    pub kind: Kind,
    /// Whether, for these particles, it is computed from other fields when
    /// written (as `SmoothingLength` = R h, or B from an evolved B/rho) and
    /// never read back from a phantom-rs file, which holds its sources.
    pub derived: fn(&Particles) -> bool,
    /// How PHANTOM's native dump stores it, if it does.
    pub phantom: Option<PhantomArray>,
    /// Its values as f64, `components` per particle, when the particles
    /// carry it (the second argument is the kernel radius R, for
    /// `SmoothingLength` = R h).
    pub get: fn(&Particles, f64) -> Option<Vec<f64>>,
    /// Store values read back from a file (a derived field stores nothing).
    pub set: fn(&mut Particles, &[f64]),
}

/// PHANTOM's storage of a field: one tagged array per component.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhantomArray {
    /// The array tags, one per component (`x`, `y`, `z`).
    pub tags: &'static [&'static str],
    /// The PHANTOM data type written.
    pub storage: PhantomType,
}

/// The PHANTOM data types phantom-rs writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PhantomType {
    /// `int*1` (particle types).
    Int1,
    /// `int*8` (particle ids).
    Int8,
    /// `real` (8 bytes).
    Real,
    /// `real*4`, as PHANTOM stores h and alpha.
    Real4,
}

const fn phantom(tags: &'static [&'static str], storage: PhantomType) -> Option<PhantomArray> {
    Some(PhantomArray { tags, storage })
}

/// Every field, in the order formats write them.
pub const FIELDS: &[FieldSpec] = &[
    FieldSpec {
        name: "Coordinates",
        components: 3,
        dimensions: dims(1, 0, 0),
        owner: Owner::Core,
        description: "particle positions",
        kind: Kind::Real,
        derived: never,
        phantom: phantom(&["x", "y", "z"], PhantomType::Real),
        get: |p, _| Some(flatten(&p.position)),
        set: |p, v| p.position = unflatten(v),
    },
    FieldSpec {
        name: "Velocities",
        components: 3,
        dimensions: dims(1, 0, -1),
        owner: Owner::Core,
        description: "particle velocities",
        kind: Kind::Real,
        derived: never,
        phantom: phantom(&["vx", "vy", "vz"], PhantomType::Real),
        get: |p, _| Some(flatten(&p.velocity)),
        set: |p, v| p.velocity = unflatten(v),
    },
    FieldSpec {
        name: "Masses",
        components: 1,
        dimensions: dims(0, 1, 0),
        owner: Owner::Core,
        description: "particle masses",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: |p, _| Some(p.mass.clone()),
        set: |p, v| p.mass = v.to_vec(),
    },
    FieldSpec {
        name: "ParticleIDs",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::Core,
        description: "persistent particle identifiers",
        kind: Kind::Id,
        derived: never,
        phantom: phantom(&["iorig"], PhantomType::Int8),
        get: |p, _| Some(p.id.iter().map(|&i| i as f64).collect()),
        set: |p, v| p.id = v.iter().map(|&i| i as u64).collect(),
    },
    FieldSpec {
        name: "Density",
        components: 1,
        dimensions: dims(-3, 1, 0),
        owner: Owner::Core,
        description: "SPH density, rho = m (hfact/h)^3",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: |p, _| Some(p.density.clone()),
        set: |p, v| p.density = v.to_vec(),
    },
    FieldSpec {
        name: "SmoothingLength",
        components: 1,
        dimensions: dims(1, 0, 0),
        owner: Owner::Core,
        description: "kernel support radius R h (GADGET/yt convention: W vanishes beyond it)",
        kind: Kind::Real,
        derived: always,
        phantom: None,
        get: |p, radius| Some(p.smoothing_length.iter().map(|h| radius * h).collect()),
        set: |_, _| {},
    },
    FieldSpec {
        name: "SmoothingLengthH",
        components: 1,
        dimensions: dims(1, 0, 0),
        owner: Owner::Core,
        description: "the smoothing length h of h = hfact (m/rho)^(1/3) (PHANTOM's h)",
        kind: Kind::Real,
        derived: never,
        phantom: phantom(&["h"], PhantomType::Real4),
        get: |p, _| Some(p.smoothing_length.clone()),
        set: |p, v| p.smoothing_length = v.to_vec(),
    },
    FieldSpec {
        name: "Accelerations",
        components: 3,
        dimensions: dims(1, 0, -2),
        owner: Owner::Core,
        description: "accelerations from the last force evaluation",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: |p, _| Some(flatten(&p.acceleration)),
        set: |p, v| p.acceleration = unflatten(v),
    },
    FieldSpec {
        name: "InternalEnergy",
        components: 1,
        dimensions: dims(2, 0, -2),
        owner: Owner::Thermal,
        description: "specific internal energy u",
        kind: Kind::Real,
        derived: never,
        phantom: phantom(&["u"], PhantomType::Real),
        get: |p, _| p.thermal().map(|g| g.internal_energy.clone()),
        set: |p, v| {
            if let Some(g) = p.thermal_mut() {
                g.internal_energy = v.to_vec();
            }
        },
    },
    FieldSpec {
        name: "InternalEnergyRate",
        components: 1,
        dimensions: dims(2, 0, -3),
        owner: Owner::Thermal,
        description: "du/dt from the last force evaluation",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: |p, _| p.thermal().map(|g| g.internal_energy_rate.clone()),
        set: |p, v| {
            if let Some(g) = p.thermal_mut() {
                g.internal_energy_rate = v.to_vec();
            }
        },
    },
    FieldSpec {
        name: "ViscosityAlpha",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::ViscositySwitch,
        description: "artificial viscosity alpha",
        kind: Kind::Real,
        derived: never,
        phantom: phantom(&["alpha"], PhantomType::Real4),
        get: |p, _| p.viscosity_switch().map(|g| g.alpha.clone()),
        set: |p, v| {
            if let Some(g) = p.viscosity_switch_mut() {
                g.alpha = v.to_vec();
            }
        },
    },
    FieldSpec {
        name: "MagneticFieldOverDensity",
        components: 3,
        dimensions: dims(2, -1, -1),
        owner: Owner::MagneticVariable(MagneticVariable::BOverRho),
        description: "B/rho in code units (mu0 = 1)",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: |p, _| p.magnetic().map(|g| flatten(&g.evolved)),
        set: |p, v| {
            if let Some(g) = p.magnetic_mut() {
                g.evolved = unflatten(v);
            }
        },
    },
    FieldSpec {
        name: "MagneticFieldOverDensityRate",
        components: 3,
        dimensions: dims(2, -1, -2),
        owner: Owner::MagneticVariable(MagneticVariable::BOverRho),
        description: "d(B/rho)/dt",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: magnetic_rate,
        set: set_magnetic_rate,
    },
    FieldSpec {
        name: "MagneticFieldRate",
        components: 3,
        dimensions: dims(-1, 1, -2),
        owner: Owner::MagneticVariable(MagneticVariable::Field),
        description: "dB/dt",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: magnetic_rate,
        set: set_magnetic_rate,
    },
    FieldSpec {
        name: "MagneticField",
        components: 3,
        dimensions: dims(-1, 1, -1),
        owner: Owner::Magnetic,
        description: "magnetic field B (evolved, or rho (B/rho)), code units with mu0 = 1",
        kind: Kind::Real,
        derived: unless_b_is_evolved,
        phantom: phantom(&["Bx", "By", "Bz"], PhantomType::Real),
        get: magnetic_field,
        set: set_magnetic_field,
    },
    FieldSpec {
        name: "DivB",
        components: 1,
        dimensions: dims(-2, 1, -1),
        owner: Owner::Magnetic,
        description: "div B (difference operator) from the last force evaluation",
        kind: Kind::Real,
        derived: never,
        phantom: phantom(&["divB"], PhantomType::Real4),
        get: |p, _| p.magnetic().map(|g| g.div_b.clone()),
        set: |p, v| {
            if let Some(g) = p.magnetic_mut() {
                g.div_b = v.to_vec();
            }
        },
    },
    FieldSpec {
        name: "CurlB",
        components: 3,
        dimensions: dims(-2, 1, -1),
        owner: Owner::Magnetic,
        description: "curl B (difference operator) from the last force evaluation",
        kind: Kind::Real,
        derived: never,
        phantom: phantom(&["curlBx", "curlBy", "curlBz"], PhantomType::Real4),
        get: |p, _| p.magnetic().map(|g| flatten(&g.curl_b)),
        set: |p, v| {
            if let Some(g) = p.magnetic_mut() {
                g.curl_b = unflatten(v);
            }
        },
    },
    FieldSpec {
        name: "ResistivityAlpha",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::Magnetic,
        description: "artificial resistivity alpha_B for the next evaluation",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: |p, _| p.magnetic().map(|g| g.alpha_b.clone()),
        set: |p, v| {
            if let Some(g) = p.magnetic_mut() {
                g.alpha_b = v.to_vec();
            }
        },
    },
    FieldSpec {
        name: "DivergenceCleaningPsiOverCh",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::Cleaning,
        description: "psi/c_h (Tricco, Price & Bate 2016)",
        kind: Kind::Real,
        derived: never,
        phantom: phantom(&["psi"], PhantomType::Real),
        get: |p, _| p.cleaning().map(|g| g.psi_over_ch.clone()),
        set: |p, v| {
            if let Some(g) = p.cleaning_mut() {
                g.psi_over_ch = v.to_vec();
            }
        },
    },
    FieldSpec {
        name: "DivergenceCleaningPsiOverChRate",
        components: 1,
        dimensions: dims(0, 0, -1),
        owner: Owner::Cleaning,
        description: "d(psi/c_h)/dt",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: |p, _| p.cleaning().map(|g| g.psi_over_ch_rate.clone()),
        set: |p, v| {
            if let Some(g) = p.cleaning_mut() {
                g.psi_over_ch_rate = v.to_vec();
            }
        },
    },
    FieldSpec {
        name: "EulerPotentialAlpha",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::EulerPotentials,
        description: "alpha_E less its background gradient (B = grad alpha_E x grad beta_E)",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: |p, _| p.euler_potentials().map(|g| g.alpha.clone()),
        set: |p, v| {
            if let Some(g) = p.euler_potentials_mut() {
                g.alpha = v.to_vec();
            }
        },
    },
    FieldSpec {
        name: "EulerPotentialBeta",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::EulerPotentials,
        description: "beta_E less its background gradient",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: |p, _| p.euler_potentials().map(|g| g.beta.clone()),
        set: |p, v| {
            if let Some(g) = p.euler_potentials_mut() {
                g.beta = v.to_vec();
            }
        },
    },
    FieldSpec {
        name: "EulerPotentialAlphaRate",
        components: 1,
        dimensions: dims(0, 0, -1),
        owner: Owner::EulerPotentials,
        description: "d alpha_E/dt (dissipation and background advection)",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: |p, _| p.euler_potentials().map(|g| g.alpha_rate.clone()),
        set: |p, v| {
            if let Some(g) = p.euler_potentials_mut() {
                g.alpha_rate = v.to_vec();
            }
        },
    },
    FieldSpec {
        name: "EulerPotentialBetaRate",
        components: 1,
        dimensions: dims(0, 0, -1),
        owner: Owner::EulerPotentials,
        description: "d beta_E/dt",
        kind: Kind::Real,
        derived: never,
        phantom: None,
        get: |p, _| p.euler_potentials().map(|g| g.beta_rate.clone()),
        set: |p, v| {
            if let Some(g) = p.euler_potentials_mut() {
                g.beta_rate = v.to_vec();
            }
        },
    },
    FieldSpec {
        name: "Fixed",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::Boundary,
        description: "1 for a fixed boundary particle",
        kind: Kind::Flag,
        derived: never,
        phantom: None,
        get: |p, _| {
            p.boundary()
                .map(|b| b.fixed.iter().map(|&f| f as u8 as f64).collect())
        },
        set: |p, v| {
            if let Some(b) = p.boundary_mut() {
                b.fixed = v.iter().map(|&x| x != 0.0).collect();
            }
        },
    },
];

/// Whether `particles` carry the fields of `owner`.
pub fn present(particles: &Particles, owner: Owner) -> bool {
    let g = particles.groups();
    match owner {
        Owner::Core => true,
        Owner::Thermal => g.thermal,
        Owner::ViscositySwitch => g.viscosity_switch,
        Owner::Magnetic => g.magnetic,
        Owner::MagneticVariable(v) => particles.magnetic().is_some_and(|m| m.variable == v),
        Owner::Cleaning => g.cleaning,
        Owner::Boundary => g.boundary,
        Owner::EulerPotentials => g.euler_potentials,
    }
}

fn flatten(v: &[Vec3]) -> Vec<f64> {
    v.iter().flat_map(|x| x.to_array()).collect()
}

fn unflatten(v: &[f64]) -> Vec<Vec3> {
    v.chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect()
}

/// Never derived: always read back.
fn never(_: &Particles) -> bool {
    false
}

/// Always derived: never read back.
fn always(_: &Particles) -> bool {
    true
}

/// B is read back where it is the evolved variable, and derived from B/rho
/// otherwise.
fn unless_b_is_evolved(p: &Particles) -> bool {
    p.magnetic()
        .is_none_or(|m| m.variable != MagneticVariable::Field)
}

/// The rate of the evolved magnetic variable (whichever dataset names it).
fn magnetic_rate(p: &Particles, _radius: f64) -> Option<Vec<f64>> {
    p.magnetic().map(|g| flatten(&g.evolved_rate))
}

fn set_magnetic_rate(p: &mut Particles, values: &[f64]) {
    if let Some(g) = p.magnetic_mut() {
        g.evolved_rate = unflatten(values);
    }
}

/// B, as PHANTOM stores it: the evolved B, or rho (B/rho).
fn magnetic_field(p: &Particles, _radius: f64) -> Option<Vec<f64>> {
    let m = p.magnetic()?;
    let field: Vec<Vec3> = (0..p.len()).map(|i| m.field(i, p.density[i])).collect();
    Some(flatten(&field))
}

/// B (PHANTOM's Bx, By, Bz) into the evolved variable: B/rho needs the
/// density set first.
fn set_magnetic_field(p: &mut Particles, values: &[f64]) {
    let density = p.density.clone();
    if let Some(m) = p.magnetic_mut() {
        let variable = m.variable;
        m.evolved = unflatten(values)
            .into_iter()
            .zip(density)
            .map(|(b, rho)| variable.evolved(b, rho))
            .collect();
    }
}

/// The values of a field as f64, `components` per particle (ids exactly,
/// below 2^53; `SmoothingLength` is R h with the kernel radius `radius`),
/// when the particles carry it: the field's own accessor.
pub fn extract(spec: &FieldSpec, p: &Particles, radius: f64) -> Option<Vec<f64>> {
    if !present(p, spec.owner) {
        return None;
    }
    (spec.get)(p, radius)
}

/// Store a field read back from a file into `p` (whose groups must already
/// include the field's owner), by the field's own accessor.
/// `SmoothingLength` (R h) is not read back: `SmoothingLengthH` is the
/// evolved quantity. `MagneticField` (B, as PHANTOM stores it) becomes the
/// evolved variable (B/rho with the density already in `p`).
pub fn inject(spec: &FieldSpec, p: &mut Particles, values: &[f64]) {
    (spec.set)(p, values);
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_core::FieldGroups;

    /// Particles with every group and distinct values in every array.
    fn every_group() -> Particles {
        let groups = FieldGroups::ALL;
        let n = 5;
        let mut p = Particles::new(n, groups);
        let value = |i: usize, k: f64| 1.0 + k + 0.1 * i as f64;
        let vector = |i: usize, k: f64| Vec3::new(value(i, k), -value(i, k), 2.0 * value(i, k));
        for i in 0..n {
            p.position[i] = vector(i, 0.0);
            p.velocity[i] = vector(i, 1.0);
            p.acceleration[i] = vector(i, 2.0);
            p.mass[i] = value(i, 3.0);
            p.density[i] = value(i, 4.0);
            p.smoothing_length[i] = value(i, 5.0);
            p.id[i] = 7 + i as u64;
        }
        let t = p.thermal_mut().unwrap();
        t.internal_energy = (0..n).map(|i| value(i, 6.0)).collect();
        t.internal_energy_rate = (0..n).map(|i| value(i, 7.0)).collect();
        p.viscosity_switch_mut().unwrap().alpha = (0..n).map(|i| value(i, 8.0)).collect();
        let m = p.magnetic_mut().unwrap();
        m.evolved = (0..n).map(|i| vector(i, 9.0)).collect();
        m.evolved_rate = (0..n).map(|i| vector(i, 10.0)).collect();
        m.div_b = (0..n).map(|i| value(i, 11.0)).collect();
        m.curl_b = (0..n).map(|i| vector(i, 12.0)).collect();
        m.alpha_b = (0..n).map(|i| value(i, 13.0)).collect();
        let c = p.cleaning_mut().unwrap();
        c.psi_over_ch = (0..n).map(|i| value(i, 14.0)).collect();
        c.psi_over_ch_rate = (0..n).map(|i| value(i, 15.0)).collect();
        let e = p.euler_potentials_mut().unwrap();
        e.alpha = (0..n).map(|i| value(i, 16.0)).collect();
        e.beta = (0..n).map(|i| value(i, 17.0)).collect();
        e.alpha_rate = (0..n).map(|i| value(i, 18.0)).collect();
        e.beta_rate = (0..n).map(|i| value(i, 19.0)).collect();
        p.boundary_mut().unwrap().fixed = vec![true, false, true, false, false];
        p
    }

    /// Each field's accessors are a pair: what `get` reads, `set` stores
    /// back (into particles that differ everywhere), field by field, so
    /// every format that goes through the registry round-trips; each field
    /// is read with `components` values per particle; names are unique.
    #[test]
    fn every_field_reads_and_stores_its_own_array() {
        let mut exercised = std::collections::BTreeSet::new();
        for variable in [MagneticVariable::BOverRho, MagneticVariable::Field] {
            let mut source = every_group();
            source.magnetic_mut().unwrap().variable = variable;
            let mut blank = Particles::new(source.len(), source.groups());
            blank.magnetic_mut().unwrap().variable = variable;
            exercised.extend(fields_read_and_store_their_own_arrays(&source, &blank));
        }
        assert_eq!(exercised.len(), FIELDS.len(), "a field no particles carry");
    }

    /// Every field of `source`'s groups (its magnetic variable's among them)
    /// through `get` and `set` into a copy of `blank`; the names of those
    /// exercised.
    fn fields_read_and_store_their_own_arrays(
        source: &Particles,
        blank: &Particles,
    ) -> Vec<&'static str> {
        let mut names = Vec::new();
        for spec in FIELDS.iter().filter(|s| present(source, s.owner)) {
            names.push(spec.name);
            let values = extract(spec, source, 2.0).unwrap_or_else(|| panic!("{}", spec.name));
            assert_eq!(
                values.len(),
                spec.components * source.len(),
                "{}",
                spec.name
            );
            assert_eq!(
                FIELDS.iter().filter(|s| s.name == spec.name).count(),
                1,
                "{} is declared twice",
                spec.name
            );
            if (spec.derived)(source) {
                continue;
            }
            let mut target = blank.clone();
            // B evolving B/rho is stored as B/rho: the density must be in
            // place first.
            target.density = source.density.clone();
            inject(spec, &mut target, &values);
            assert_eq!(
                extract(spec, &target, 2.0).unwrap(),
                values,
                "{}",
                spec.name
            );
            assert_ne!(
                extract(spec, blank, 2.0).unwrap(),
                values,
                "{}: the blank particles already held these values",
                spec.name
            );
        }
        names
    }
}
