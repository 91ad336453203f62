//! The field registry: every per-particle quantity that any output format
//! carries, with its name, components, units and owning physics. Writers and
//! readers iterate over [`FIELDS`], so the formats cannot drift apart.

use sph_core::{Particles, Vec3};

/// Which part of the physics owns a field (and so whether a run has it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Owner {
    /// Always present.
    Core,
    /// Adiabatic gas: internal energy.
    Thermal,
    /// A viscosity switch: per-particle alpha.
    ViscositySwitch,
    /// MHD: B/rho.
    Magnetic,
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
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// Computed from other fields when written (as `SmoothingLength` = R h);
    /// never read back from a phantom-rs file, which holds its sources.
    pub derived: bool,
    /// How PHANTOM's native dump stores it, if it does.
    pub phantom: Option<PhantomArray>,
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
        derived: false,
        phantom: phantom(&["x", "y", "z"], PhantomType::Real),
    },
    FieldSpec {
        name: "Velocities",
        components: 3,
        dimensions: dims(1, 0, -1),
        owner: Owner::Core,
        description: "particle velocities",
        kind: Kind::Real,
        derived: false,
        phantom: phantom(&["vx", "vy", "vz"], PhantomType::Real),
    },
    FieldSpec {
        name: "Masses",
        components: 1,
        dimensions: dims(0, 1, 0),
        owner: Owner::Core,
        description: "particle masses",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "ParticleIDs",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::Core,
        description: "persistent particle identifiers",
        kind: Kind::Id,
        derived: false,
        phantom: phantom(&["iorig"], PhantomType::Int8),
    },
    FieldSpec {
        name: "Density",
        components: 1,
        dimensions: dims(-3, 1, 0),
        owner: Owner::Core,
        description: "SPH density, rho = m (hfact/h)^3",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "SmoothingLength",
        components: 1,
        dimensions: dims(1, 0, 0),
        owner: Owner::Core,
        description: "kernel support radius R h (GADGET/yt convention: W vanishes beyond it)",
        kind: Kind::Real,
        derived: true,
        phantom: None,
    },
    FieldSpec {
        name: "SmoothingLengthH",
        components: 1,
        dimensions: dims(1, 0, 0),
        owner: Owner::Core,
        description: "the smoothing length h of h = hfact (m/rho)^(1/3) (PHANTOM's h)",
        kind: Kind::Real,
        derived: false,
        phantom: phantom(&["h"], PhantomType::Real4),
    },
    FieldSpec {
        name: "Accelerations",
        components: 3,
        dimensions: dims(1, 0, -2),
        owner: Owner::Core,
        description: "accelerations from the last force evaluation",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "InternalEnergy",
        components: 1,
        dimensions: dims(2, 0, -2),
        owner: Owner::Thermal,
        description: "specific internal energy u",
        kind: Kind::Real,
        derived: false,
        phantom: phantom(&["u"], PhantomType::Real),
    },
    FieldSpec {
        name: "InternalEnergyRate",
        components: 1,
        dimensions: dims(2, 0, -3),
        owner: Owner::Thermal,
        description: "du/dt from the last force evaluation",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "ViscosityAlpha",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::ViscositySwitch,
        description: "artificial viscosity alpha",
        kind: Kind::Real,
        derived: false,
        phantom: phantom(&["alpha"], PhantomType::Real4),
    },
    FieldSpec {
        name: "MagneticFieldOverDensity",
        components: 3,
        dimensions: dims(2, -1, -1),
        owner: Owner::Magnetic,
        description: "B/rho in code units (mu0 = 1)",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "MagneticFieldOverDensityRate",
        components: 3,
        dimensions: dims(2, -1, -2),
        owner: Owner::Magnetic,
        description: "d(B/rho)/dt",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "MagneticField",
        components: 3,
        dimensions: dims(-1, 1, -1),
        owner: Owner::Magnetic,
        description: "magnetic field B = rho (B/rho), code units with mu0 = 1",
        kind: Kind::Real,
        derived: true,
        phantom: phantom(&["Bx", "By", "Bz"], PhantomType::Real),
    },
    FieldSpec {
        name: "DivB",
        components: 1,
        dimensions: dims(-2, 1, -1),
        owner: Owner::Magnetic,
        description: "div B (difference operator) from the last force evaluation",
        kind: Kind::Real,
        derived: false,
        phantom: phantom(&["divB"], PhantomType::Real4),
    },
    FieldSpec {
        name: "CurlB",
        components: 3,
        dimensions: dims(-2, 1, -1),
        owner: Owner::Magnetic,
        description: "curl B (difference operator) from the last force evaluation",
        kind: Kind::Real,
        derived: false,
        phantom: phantom(&["curlBx", "curlBy", "curlBz"], PhantomType::Real4),
    },
    FieldSpec {
        name: "ResistivityAlpha",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::Magnetic,
        description: "artificial resistivity alpha_B for the next evaluation",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "DivergenceCleaningPsiOverCh",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::Cleaning,
        description: "psi/c_h (Tricco, Price & Bate 2016)",
        kind: Kind::Real,
        derived: false,
        phantom: phantom(&["psi"], PhantomType::Real),
    },
    FieldSpec {
        name: "DivergenceCleaningPsiOverChRate",
        components: 1,
        dimensions: dims(0, 0, -1),
        owner: Owner::Cleaning,
        description: "d(psi/c_h)/dt",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "EulerPotentialAlpha",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::EulerPotentials,
        description: "alpha_E less its background gradient (B = grad alpha_E x grad beta_E)",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "EulerPotentialBeta",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::EulerPotentials,
        description: "beta_E less its background gradient",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "EulerPotentialAlphaRate",
        components: 1,
        dimensions: dims(0, 0, -1),
        owner: Owner::EulerPotentials,
        description: "d alpha_E/dt (dissipation and background advection)",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "EulerPotentialBetaRate",
        components: 1,
        dimensions: dims(0, 0, -1),
        owner: Owner::EulerPotentials,
        description: "d beta_E/dt",
        kind: Kind::Real,
        derived: false,
        phantom: None,
    },
    FieldSpec {
        name: "Fixed",
        components: 1,
        dimensions: dims(0, 0, 0),
        owner: Owner::Boundary,
        description: "1 for a fixed boundary particle",
        kind: Kind::Flag,
        derived: false,
        phantom: None,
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

/// The values of a field as f64, `components` per particle (ids exactly,
/// below 2^53; `SmoothingLength` is R h with the kernel radius `radius`).
pub fn extract(spec: &FieldSpec, p: &Particles, radius: f64) -> Option<Vec<f64>> {
    if !present(p, spec.owner) {
        return None;
    }
    Some(match spec.name {
        "Coordinates" => flatten(&p.position),
        "Velocities" => flatten(&p.velocity),
        "Masses" => p.mass.clone(),
        "ParticleIDs" => p.id.iter().map(|&i| i as f64).collect(),
        "Density" => p.density.clone(),
        "SmoothingLength" => p.smoothing_length.iter().map(|h| radius * h).collect(),
        "SmoothingLengthH" => p.smoothing_length.clone(),
        "Accelerations" => flatten(&p.acceleration),
        "InternalEnergy" => p.thermal()?.internal_energy.clone(),
        "InternalEnergyRate" => p.thermal()?.internal_energy_rate.clone(),
        "ViscosityAlpha" => p.viscosity_switch()?.alpha.clone(),
        "MagneticFieldOverDensity" => flatten(&p.magnetic()?.b_over_rho),
        "MagneticFieldOverDensityRate" => flatten(&p.magnetic()?.b_over_rho_rate),
        "MagneticField" => {
            let m = p.magnetic()?;
            flatten(
                &m.b_over_rho
                    .iter()
                    .zip(&p.density)
                    .map(|(b, rho)| *b * *rho)
                    .collect::<Vec<_>>(),
            )
        }
        "DivB" => p.magnetic()?.div_b.clone(),
        "CurlB" => flatten(&p.magnetic()?.curl_b),
        "ResistivityAlpha" => p.magnetic()?.alpha_b.clone(),
        "DivergenceCleaningPsiOverCh" => p.cleaning()?.psi_over_ch.clone(),
        "DivergenceCleaningPsiOverChRate" => p.cleaning()?.psi_over_ch_rate.clone(),
        "EulerPotentialAlpha" => p.euler_potentials()?.alpha.clone(),
        "EulerPotentialBeta" => p.euler_potentials()?.beta.clone(),
        "EulerPotentialAlphaRate" => p.euler_potentials()?.alpha_rate.clone(),
        "EulerPotentialBetaRate" => p.euler_potentials()?.beta_rate.clone(),
        "Fixed" => p
            .boundary()?
            .fixed
            .iter()
            .map(|&f| f as u8 as f64)
            .collect(),
        _ => return None,
    })
}

/// Store a field read back from a file into `p` (whose groups must already
/// include the field's owner). `SmoothingLength` (R h) is not read back:
/// `SmoothingLengthH` is the evolved quantity. `MagneticField` (B, as
/// PHANTOM stores it) becomes B/rho with the density already in `p`.
pub fn inject(spec: &FieldSpec, p: &mut Particles, values: &[f64]) {
    match spec.name {
        "Coordinates" => p.position = unflatten(values),
        "Velocities" => p.velocity = unflatten(values),
        "Masses" => p.mass = values.to_vec(),
        "ParticleIDs" => p.id = values.iter().map(|&v| v as u64).collect(),
        "Density" => p.density = values.to_vec(),
        "SmoothingLengthH" => p.smoothing_length = values.to_vec(),
        "Accelerations" => p.acceleration = unflatten(values),
        "InternalEnergy" => {
            if let Some(t) = p.thermal_mut() {
                t.internal_energy = values.to_vec();
            }
        }
        "InternalEnergyRate" => {
            if let Some(t) = p.thermal_mut() {
                t.internal_energy_rate = values.to_vec();
            }
        }
        "ViscosityAlpha" => {
            if let Some(v) = p.viscosity_switch_mut() {
                v.alpha = values.to_vec();
            }
        }
        "MagneticFieldOverDensity" => {
            if let Some(m) = p.magnetic_mut() {
                m.b_over_rho = unflatten(values);
            }
        }
        "MagneticFieldOverDensityRate" => {
            if let Some(m) = p.magnetic_mut() {
                m.b_over_rho_rate = unflatten(values);
            }
        }
        // B itself (PHANTOM's Bx, By, Bz): needs the density set first.
        "MagneticField" => {
            let density = p.density.clone();
            if let Some(m) = p.magnetic_mut() {
                m.b_over_rho = unflatten(values)
                    .into_iter()
                    .zip(density)
                    .map(|(b, rho)| b / rho)
                    .collect();
            }
        }
        "DivB" => {
            if let Some(m) = p.magnetic_mut() {
                m.div_b = values.to_vec();
            }
        }
        "CurlB" => {
            if let Some(m) = p.magnetic_mut() {
                m.curl_b = unflatten(values);
            }
        }
        "ResistivityAlpha" => {
            if let Some(m) = p.magnetic_mut() {
                m.alpha_b = values.to_vec();
            }
        }
        "DivergenceCleaningPsiOverCh" => {
            if let Some(c) = p.cleaning_mut() {
                c.psi_over_ch = values.to_vec();
            }
        }
        "DivergenceCleaningPsiOverChRate" => {
            if let Some(c) = p.cleaning_mut() {
                c.psi_over_ch_rate = values.to_vec();
            }
        }
        "EulerPotentialAlpha" => {
            if let Some(e) = p.euler_potentials_mut() {
                e.alpha = values.to_vec();
            }
        }
        "EulerPotentialBeta" => {
            if let Some(e) = p.euler_potentials_mut() {
                e.beta = values.to_vec();
            }
        }
        "EulerPotentialAlphaRate" => {
            if let Some(e) = p.euler_potentials_mut() {
                e.alpha_rate = values.to_vec();
            }
        }
        "EulerPotentialBetaRate" => {
            if let Some(e) = p.euler_potentials_mut() {
                e.beta_rate = values.to_vec();
            }
        }
        "Fixed" => {
            if let Some(b) = p.boundary_mut() {
                b.fixed = values.iter().map(|&v| v != 0.0).collect();
            }
        }
        _ => {}
    }
}
