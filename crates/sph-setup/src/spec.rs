//! The problems as a scene names them: [`Problem`] deserialises a scene's
//! `[problem]` table (the variant from its `type`, each key with its
//! default), checks it with the builders' own rules and builds it. The
//! physics a set-up needs from the rest of the scene (kernel, hfact, gamma,
//! the end time) comes in as [`SetupPhysics`], so a rule on a problem
//! parameter is written once, in its builder's `validate`.

use crate::mhd::{AlfvenWave, FieldLoop, MhdRotor, OrszagTang, TensileTest};
use crate::problems::{
    Blast, FluidState, InitialConditions, KelvinHelmholtz, Sedov, ShockTube, Uniform, invalid,
};
use crate::{LatticeKind, MagnetisedCollapse, RotatingCloud, SetupError, Sphere};
use serde::{Deserialize, Serialize};
use sph_core::Vec3;
use sph_kernels::KernelChoice;

/// What a problem's set-up takes from the scene's physics and run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetupPhysics {
    /// The kernel (the shock tubes' walls, Sedov's deposition).
    pub kernel: KernelChoice,
    /// h = hfact x spacing.
    pub hfact: f64,
    /// The adiabatic index (1 for an isothermal gas).
    pub gamma: f64,
    /// Whether the gas has an energy equation (u is set only then).
    pub evolves_energy: bool,
    /// How long the run lasts (a shock tube's inflowing side starts that
    /// much further back).
    pub duration: f64,
}

impl SetupPhysics {
    /// The scene key of a parameter the builders name in their errors
    /// (`SetupError::InvalidParameter::parameter`) when it is one of these
    /// (an error about the physics, not the problem's own keys).
    pub fn scene_key(parameter: &str) -> Option<&'static str> {
        match parameter {
            "gamma" => Some("physics.eos.gamma"),
            "hfact" => Some("physics.hfact"),
            "duration" => Some("run.end_time"),
            _ => None,
        }
    }
}

/// One side of a shock tube.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SideState {
    /// Density.
    pub density: f64,
    /// Pressure.
    pub pressure: f64,
    /// Velocity (x, y, z).
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Magnetic field (x, y, z), mu0 = 1 code units; needs an `[mhd]` section.
    #[serde(default)]
    pub magnetic_field: [f64; 3],
}

impl SideState {
    fn fluid(&self) -> FluidState {
        FluidState {
            density: self.density,
            pressure: self.pressure,
            velocity: Vec3::from_array(self.velocity),
            magnetic_field: Vec3::from_array(self.magnetic_field),
        }
    }
}

fn default_transverse() -> usize {
    10
}
fn one() -> f64 {
    1.0
}
fn default_kh_thickness() -> usize {
    8
}
fn tenth() -> f64 {
    0.1
}
fn default_jitter() -> f64 {
    0.01
}
fn default_seed() -> u64 {
    1
}
fn default_blast_pressure() -> f64 {
    100.0
}
fn default_blast_radius() -> f64 {
    0.125
}
fn default_ot_layers() -> usize {
    16
}
fn boss_bodenheimer_amplitude() -> f64 {
    0.1
}
fn collapse_mu() -> f64 {
    5.0
}
fn collapse_contrast() -> f64 {
    30.0
}
fn collapse_box() -> f64 {
    4.0
}
fn collapse_omega() -> f64 {
    MagnetisedCollapse::PTB12_ANGULAR_VELOCITY
}
fn boss_bodenheimer_beta() -> f64 {
    0.16
}
fn default_loop_layers() -> usize {
    6
}
/// The shock tubes' lattice: PHANTOM's hexagonal close packing (an fcc
/// lattice stretched along x by a rarefaction holds a 4% pressure error in
/// the star region that does not converge away; docs/validation.md).
fn hexagonal() -> LatticeKind {
    LatticeKind::Hexagonal
}
fn close_packed() -> LatticeKind {
    LatticeKind::ClosePacked
}

/// The initial conditions a scene names (`[problem] type = ...`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Problem {
    /// Sod (1978): rho 1 | 0.125, P 1 | 0.1, at rest (PHANTOM's 3D slab).
    Sod {
        /// Particles across the left half.
        resolution: usize,
        /// Slab thickness in particle spacings of the sparse side.
        #[serde(default = "default_transverse")]
        transverse_spacings: usize,
        /// Lattice of both sides.
        #[serde(default = "hexagonal")]
        lattice: LatticeKind,
    },
    /// Any Riemann problem along x: two uniform states meeting at x = 0.
    ShockTube {
        /// Particles across the left half.
        resolution: usize,
        /// State for x < 0.
        left: SideState,
        /// State for x > 0.
        right: SideState,
        /// Slab thickness in particle spacings of the sparse side.
        #[serde(default = "default_transverse")]
        transverse_spacings: usize,
        /// Lattice of both sides.
        #[serde(default = "hexagonal")]
        lattice: LatticeKind,
    },
    /// The 3D Sedov-Taylor blast wave in [-0.5, 0.5]^3.
    Sedov {
        /// Lattice cells per axis.
        cells: usize,
        /// Blast energy.
        #[serde(default = "one")]
        energy: f64,
        /// Ambient density.
        #[serde(default = "one")]
        density: f64,
        /// Lattice.
        #[serde(default = "close_packed")]
        lattice: LatticeKind,
        /// Uniform initial magnetic field (needs `[mhd]` when non-zero).
        #[serde(default)]
        magnetic_field: [f64; 3],
    },
    /// A uniform medium with an over-pressured sphere at the centre of the
    /// periodic box [-0.5, 0.5]^3, optionally magnetised: the preset is
    /// PHANTOM's `mhdblast` (Londrillo & Del Zanna 2000).
    Blast {
        /// Lattice cells per axis.
        cells: usize,
        /// Density everywhere.
        #[serde(default = "one")]
        density: f64,
        /// Pressure of the medium.
        #[serde(default = "one")]
        pressure: f64,
        /// Pressure inside the sphere.
        #[serde(default = "default_blast_pressure")]
        blast_pressure: f64,
        /// Radius of the sphere.
        #[serde(default = "default_blast_radius")]
        radius: f64,
        /// Uniform magnetic field (needs `[mhd]` when non-zero).
        #[serde(default)]
        magnetic_field: [f64; 3],
        /// Lattice.
        #[serde(default = "close_packed")]
        lattice: LatticeKind,
    },
    /// The particles of a file: a PHANTOM dump or a phantom-rs HDF5
    /// snapshot (positions, velocities, masses, h; u, B, psi and alpha
    /// where the scene's physics has them). The domain is the file's, the
    /// physics the scene's, and the clock starts at 0. The driver reads it;
    /// [`Problem::build`] refuses it.
    File {
        /// The file, relative to the working directory of the run.
        path: String,
    },
    /// The Robertson et al. (2010) Kelvin-Helmholtz shear layer.
    KelvinHelmholtz {
        /// Columns along x.
        cells: usize,
        /// Slab thickness in columns.
        #[serde(default = "default_kh_thickness")]
        thickness_cells: usize,
        /// Seed amplitude of v_y.
        #[serde(default = "tenth")]
        perturbation: f64,
    },
    /// Brio & Wu (1988): rho 1 | 0.125, P 1 | 0.1, B = (0.75, +-1, 0), gamma 2.
    BrioWu {
        /// Particles across the left half.
        resolution: usize,
        /// Slab thickness in particle spacings of the sparse side.
        #[serde(default = "default_transverse")]
        transverse_spacings: usize,
        /// Lattice of both sides.
        #[serde(default = "hexagonal")]
        lattice: LatticeKind,
        /// Width of the smoothed jump in left-side spacings (a sharp jump
        /// launches a spurious fast pulse).
        #[serde(default = "one")]
        smoothing: f64,
    },
    /// The circularly polarised Alfven wave along x (Toth 2000): period 1.
    AlfvenWave {
        /// Lattice cells per wavelength.
        cells_per_wavelength: usize,
        /// Lattice cells across y and z.
        #[serde(default = "default_transverse")]
        transverse_cells: usize,
        /// Amplitude of B_perp and v_perp.
        #[serde(default = "tenth")]
        amplitude: f64,
        /// Gas pressure (beta = 2P).
        #[serde(default = "tenth")]
        pressure: f64,
    },
    /// Uniform field B = (1, 0, 0) at rest on a jittered lattice (tensile instability).
    TensileTest {
        /// Lattice cells per side.
        cells: usize,
        /// Plasma beta 2P/B^2.
        #[serde(default = "tenth")]
        beta: f64,
        /// Jitter as a fraction of the spacing.
        #[serde(default = "default_jitter")]
        jitter: f64,
        /// Seed of the jitter.
        #[serde(default = "default_seed")]
        seed: u64,
    },
    /// The Orszag-Tang vortex in a thin periodic slab.
    OrszagTang {
        /// Lattice cells along x and y.
        cells: usize,
        /// Lattice cells through the slab.
        #[serde(default = "default_ot_layers")]
        layers: usize,
    },
    /// The MHD rotor (Balsara & Spicer 1999) in a thin periodic slab.
    MhdRotor {
        /// Lattice cells along x and y outside the disc.
        cells: usize,
        /// Lattice cells through the slab outside the disc.
        #[serde(default = "default_transverse")]
        layers: usize,
    },
    /// The field loop of Gardiner & Stone (2005): a passive loop of B
    /// advected diagonally across a thin periodic slab [-1, 1] x [-0.5, 0.5].
    FieldLoop {
        /// Close-packed cells along y (twice as many along x).
        cells: usize,
        /// Close-packed cells through the slab.
        #[serde(default = "default_loop_layers")]
        layers: usize,
        /// Lattice jitter in spacings.
        #[serde(default)]
        jitter: f64,
    },
    /// Evrard (1988, MNRAS 235, 911): a cold gas sphere, M = R = G = 1,
    /// rho = 1/(2 pi r), u = 0.05 G M/R, collapses, bounces and virialises
    /// (needs `[gravity]`, gamma = 5/3).
    Evrard {
        /// About how many particles.
        particles: usize,
    },
    /// The n = 1 polytrope, M = R = G = 1, P = K rho^2 with K = 2/pi, in
    /// hydrostatic equilibrium (needs `[gravity]` and gamma = 2).
    Polytrope {
        /// About how many particles.
        particles: usize,
    },
    /// Boss & Bodenheimer's (1979) rotating cloud, M = R = G = 1: uniform,
    /// in solid-body rotation about z with rho = rho_0 (1 + A cos 2 phi)
    /// (`RotatingCloud`); collapses to a bar and a binary (needs
    /// `[gravity]` and an isothermal or barotropic gas, whose sound speed
    /// sets alpha = 5 c_s^2 / 2; the preset's is 0.26).
    BossBodenheimer {
        /// About how many particles.
        particles: usize,
        /// A, the m = 2 perturbation's amplitude.
        #[serde(default = "boss_bodenheimer_amplitude")]
        amplitude: f64,
        /// beta = E_rot / |E_grav|.
        #[serde(default = "boss_bodenheimer_beta")]
        beta: f64,
    },
    /// Price, Tricco & Bate's (2012) magnetised rotating cloud, M = R = G
    /// = 1 (`MagnetisedCollapse`): a uniform sphere in solid-body rotation
    /// about z and a uniform field along z, in a cube of a less dense
    /// medium (needs `[gravity]`, a barotropic gas with a warm medium, and
    /// `[mhd]` unless mu = inf).
    MagnetisedCollapse {
        /// About how many particles in the sphere.
        particles: usize,
        /// mu, the sphere's mass-to-flux ratio over the critical one (inf: no field).
        #[serde(default = "collapse_mu")]
        mu: f64,
        /// rho_sphere / rho_medium.
        #[serde(default = "collapse_contrast")]
        density_contrast: f64,
        /// The cube's side in sphere radii.
        #[serde(default = "collapse_box")]
        box_size: f64,
        /// Omega about z in code units (default: 1.77e-13 rad/s for 1 Msun, 4e16 cm).
        #[serde(default = "collapse_omega")]
        angular_velocity: f64,
    },
    /// A uniform gas in the unit periodic box, at rest or in uniform motion.
    Uniform {
        /// Lattice cells per axis.
        cells: usize,
        /// Density.
        #[serde(default = "one")]
        density: f64,
        /// Velocity of every particle.
        #[serde(default)]
        velocity: [f64; 3],
        /// Specific internal energy (adiabatic EOS only).
        #[serde(default = "one")]
        internal_energy: f64,
        /// Lattice.
        #[serde(default = "close_packed")]
        lattice: LatticeKind,
        /// Uniform magnetic field (needs `[mhd]` when non-zero).
        #[serde(default)]
        magnetic_field: [f64; 3],
    },
}

/// The planar vector potential A_z of a problem, from which its Euler
/// potentials alpha_E = A_z, beta_E = z follow (Price 2012 Eqs. 21-22).
#[derive(Debug, Clone, Copy)]
pub struct PlanarPotential {
    /// A_z on the particles.
    pub a_z: fn(Vec3) -> f64,
    /// A uniform gradient of alpha_E carried apart from the particles' values
    /// (`EulerPotentialParams::background[0]`): the rotor's uniform B_x.
    pub background: Vec3,
}

/// A builder of the problem, with the physics filled in.
#[derive(Debug, Clone, Copy)]
enum Builder {
    Tube(ShockTube),
    Sedov(Sedov),
    Blast(Blast),
    KelvinHelmholtz(KelvinHelmholtz),
    Alfven(AlfvenWave),
    Tensile(TensileTest),
    OrszagTang(OrszagTang),
    Rotor(MhdRotor),
    FieldLoop(FieldLoop),
    Uniform(Uniform),
    Sphere(Sphere),
    RotatingCloud(RotatingCloud),
    SphereInBox(MagnetisedCollapse),
}

impl Builder {
    fn validate(&self) -> Result<(), SetupError> {
        match self {
            Builder::Tube(b) => b.validate(),
            Builder::Sedov(b) => b.validate(),
            Builder::Blast(b) => b.validate(),
            Builder::KelvinHelmholtz(b) => b.validate(),
            Builder::Alfven(b) => b.validate(),
            Builder::Tensile(b) => b.validate(),
            Builder::OrszagTang(b) => b.validate(),
            Builder::Rotor(b) => b.validate(),
            Builder::FieldLoop(b) => b.validate(),
            Builder::Uniform(b) => b.validate(),
            Builder::Sphere(b) => b.validate(),
            Builder::RotatingCloud(b) => b.validate(),
            Builder::SphereInBox(b) => b.validate(),
        }
    }

    fn build(&self) -> Result<InitialConditions, SetupError> {
        match self {
            Builder::Tube(b) => b.build(),
            Builder::Sedov(b) => b.build(),
            Builder::Blast(b) => b.build(),
            Builder::KelvinHelmholtz(b) => b.build(),
            Builder::Alfven(b) => b.build(),
            Builder::Tensile(b) => b.build(),
            Builder::OrszagTang(b) => b.build(),
            Builder::Rotor(b) => b.build(),
            Builder::FieldLoop(b) => b.build(),
            Builder::Uniform(b) => b.build(),
            Builder::Sphere(b) => b.build(),
            Builder::RotatingCloud(b) => b.build(),
            Builder::SphereInBox(b) => b.build(),
        }
    }
}

/// A zero field means no field: the arrays exist only with `[mhd]`.
fn field(b: [f64; 3]) -> Option<Vec3> {
    (b != [0.0; 3]).then(|| Vec3::from_array(b))
}

impl Problem {
    /// The problem's `type` name.
    pub fn type_name(&self) -> &'static str {
        match self {
            Problem::Sod { .. } => "sod",
            Problem::ShockTube { .. } => "shock-tube",
            Problem::Sedov { .. } => "sedov",
            Problem::KelvinHelmholtz { .. } => "kelvin-helmholtz",
            Problem::Uniform { .. } => "uniform",
            Problem::Evrard { .. } => "evrard",
            Problem::Polytrope { .. } => "polytrope",
            Problem::BossBodenheimer { .. } => "boss-bodenheimer",
            Problem::MagnetisedCollapse { .. } => "magnetised-collapse",
            Problem::BrioWu { .. } => "brio-wu",
            Problem::AlfvenWave { .. } => "alfven-wave",
            Problem::TensileTest { .. } => "tensile-test",
            Problem::OrszagTang { .. } => "orszag-tang",
            Problem::MhdRotor { .. } => "mhd-rotor",
            Problem::FieldLoop { .. } => "field-loop",
            Problem::Blast { .. } => "blast",
            Problem::File { .. } => "file",
        }
    }

    /// The planar vector potential, for problems that define one (and so
    /// can run with Euler potentials): `orszag-tang`, `field-loop`,
    /// `mhd-rotor`.
    pub fn planar_potential(&self) -> Option<PlanarPotential> {
        let plain = |a_z| PlanarPotential {
            a_z,
            background: Vec3::ZERO,
        };
        match self {
            Problem::OrszagTang { .. } => Some(plain(OrszagTang::vector_potential)),
            Problem::FieldLoop { .. } => Some(plain(FieldLoop::vector_potential)),
            // The rotor's uniform B_x is alpha_E = B_x y: all background.
            Problem::MhdRotor { .. } => Some(PlanarPotential {
                a_z: |_| 0.0,
                background: MhdRotor::potential_background(),
            }),
            _ => None,
        }
    }

    /// The slab thickness of a shock tube (`None` for other problems).
    pub fn transverse_spacings(&self) -> Option<usize> {
        match self {
            Problem::Sod {
                transverse_spacings,
                ..
            }
            | Problem::ShockTube {
                transverse_spacings,
                ..
            }
            | Problem::BrioWu {
                transverse_spacings,
                ..
            } => Some(*transverse_spacings),
            _ => None,
        }
    }

    /// Whether the problem sets a magnetic field (and so needs `[mhd]`).
    pub fn magnetised(&self) -> bool {
        match self {
            Problem::ShockTube { left, right, .. } => {
                left.magnetic_field != [0.0; 3] || right.magnetic_field != [0.0; 3]
            }
            Problem::Sedov { magnetic_field, .. }
            | Problem::Uniform { magnetic_field, .. }
            | Problem::Blast { magnetic_field, .. } => *magnetic_field != [0.0; 3],
            Problem::MagnetisedCollapse { mu, .. } => mu.is_finite(),
            Problem::BrioWu { .. }
            | Problem::AlfvenWave { .. }
            | Problem::TensileTest { .. }
            | Problem::OrszagTang { .. }
            | Problem::MhdRotor { .. }
            | Problem::FieldLoop { .. } => true,
            Problem::Sod { .. }
            | Problem::KelvinHelmholtz { .. }
            | Problem::File { .. }
            | Problem::Evrard { .. }
            | Problem::Polytrope { .. }
            | Problem::BossBodenheimer { .. } => false,
        }
    }

    /// Whether the problem is defined by pressures (and so needs an adiabatic gas).
    pub fn needs_energy_equation(&self) -> bool {
        !matches!(
            self,
            Problem::Uniform { .. }
                | Problem::File { .. }
                | Problem::BossBodenheimer { .. }
                | Problem::MagnetisedCollapse { .. }
        )
    }

    /// Check the problem's parameters with its builder's rules, every key
    /// whether or not the physics uses it (a uniform gas's internal energy
    /// is checked for an isothermal gas too). An error names a key of the
    /// `[problem]` table, or a parameter [`SetupPhysics::scene_key`] maps
    /// when the physics is at fault.
    pub fn validate(&self, physics: &SetupPhysics) -> Result<(), SetupError> {
        let every_key = SetupPhysics {
            evolves_energy: true,
            ..*physics
        };
        match self {
            Problem::File { path } if path.trim().is_empty() => Err(invalid(
                "path",
                "must name a PHANTOM dump or an HDF5 snapshot",
            )),
            Problem::Polytrope { .. } if physics.gamma != 2.0 => Err(invalid(
                "gamma",
                format!(
                    "{}: the n = 1 polytrope (P = K rho^2) is in equilibrium only with gamma = 2",
                    physics.gamma
                ),
            )),
            Problem::BossBodenheimer { .. } if physics.evolves_energy => Err(invalid(
                "gamma",
                "the boss-bodenheimer cloud is isothermal, then barotropic: its temperature \
                 is the EOS's sound speed (use an isothermal or barotropic eos)",
            )),
            Problem::MagnetisedCollapse { .. } if physics.evolves_energy => Err(invalid(
                "gamma",
                "the magnetised-collapse cloud is barotropic (use a barotropic eos with its \
                 warm medium for the box)",
            )),
            _ => self.builder(&every_key).map_or(Ok(()), |b| b.validate()),
        }
    }

    /// Build the particles (a `file` problem is read by the driver, not
    /// built: an error).
    pub fn build(&self, physics: &SetupPhysics) -> Result<InitialConditions, SetupError> {
        self.builder(physics)
            .ok_or_else(|| invalid("type", "a `file` problem is read from its file, not built"))?
            .build()
    }

    /// The problem's builder, its physics parameters from `physics`: the
    /// one mapping from scene keys to builder fields.
    fn builder(&self, physics: &SetupPhysics) -> Option<Builder> {
        let &SetupPhysics {
            kernel,
            hfact,
            gamma,
            evolves_energy,
            duration,
        } = physics;
        let tube = |resolution, transverse_spacings, lattice| ShockTube {
            transverse_spacings,
            lattice,
            hfact,
            duration,
            ..ShockTube::sod(resolution, gamma, kernel)
        };
        Some(match self {
            Problem::Sod {
                resolution,
                transverse_spacings,
                lattice,
            } => Builder::Tube(tube(*resolution, *transverse_spacings, *lattice)),
            Problem::ShockTube {
                resolution,
                left,
                right,
                transverse_spacings,
                lattice,
            } => Builder::Tube(ShockTube {
                left: left.fluid(),
                right: right.fluid(),
                ..tube(*resolution, *transverse_spacings, *lattice)
            }),
            Problem::BrioWu {
                resolution,
                transverse_spacings,
                lattice,
                smoothing,
            } => Builder::Tube(ShockTube {
                transverse_spacings: *transverse_spacings,
                lattice: *lattice,
                hfact,
                smoothing: *smoothing,
                gamma,
                ..ShockTube::brio_wu(*resolution, kernel)
            }),
            Problem::Sedov {
                cells,
                energy,
                density,
                lattice,
                magnetic_field,
            } => Builder::Sedov(Sedov {
                energy: *energy,
                density: *density,
                lattice: *lattice,
                hfact,
                magnetic_field: field(*magnetic_field),
                ..Sedov::new(*cells, kernel)
            }),
            Problem::Blast {
                cells,
                density,
                pressure,
                blast_pressure,
                radius,
                magnetic_field,
                lattice,
            } => Builder::Blast(Blast {
                cells: *cells,
                lattice: *lattice,
                density: *density,
                pressure: *pressure,
                blast_pressure: *blast_pressure,
                radius: *radius,
                magnetic_field: field(*magnetic_field),
                gamma,
                hfact,
            }),
            Problem::File { .. } => return None,
            Problem::Evrard { particles } => Builder::Sphere(Sphere::evrard(*particles, hfact)),
            Problem::Polytrope { particles } => {
                Builder::Sphere(Sphere::polytrope(*particles, hfact))
            }
            Problem::BossBodenheimer {
                particles,
                amplitude,
                beta,
            } => Builder::RotatingCloud(RotatingCloud {
                amplitude: *amplitude,
                rotational_ratio: *beta,
                ..RotatingCloud::boss_bodenheimer(*particles, hfact)
            }),
            Problem::MagnetisedCollapse {
                particles,
                mu,
                density_contrast,
                box_size,
                angular_velocity,
            } => Builder::SphereInBox(MagnetisedCollapse {
                particles: *particles,
                density_contrast: *density_contrast,
                box_size: *box_size,
                angular_velocity: *angular_velocity,
                mass_to_flux: *mu,
                hfact,
            }),
            Problem::KelvinHelmholtz {
                cells,
                thickness_cells,
                perturbation,
            } => Builder::KelvinHelmholtz(KelvinHelmholtz {
                thickness_cells: *thickness_cells,
                perturbation: *perturbation,
                gamma,
                hfact,
                ..KelvinHelmholtz::new(*cells, kernel)
            }),
            Problem::AlfvenWave {
                cells_per_wavelength,
                transverse_cells,
                amplitude,
                pressure,
            } => Builder::Alfven(AlfvenWave {
                transverse_cells: *transverse_cells,
                amplitude: *amplitude,
                pressure: *pressure,
                gamma,
                ..AlfvenWave::new(*cells_per_wavelength, hfact)
            }),
            Problem::TensileTest {
                cells,
                beta,
                jitter,
                seed,
            } => Builder::Tensile(TensileTest {
                beta: *beta,
                jitter: *jitter,
                seed: *seed,
                gamma,
                ..TensileTest::new(*cells, hfact)
            }),
            Problem::OrszagTang { cells, layers } => Builder::OrszagTang(OrszagTang {
                cells: *cells,
                layers: *layers,
                gamma,
                hfact,
            }),
            Problem::MhdRotor { cells, layers } => Builder::Rotor(MhdRotor {
                cells: *cells,
                layers: *layers,
                gamma,
                hfact,
            }),
            Problem::FieldLoop {
                cells,
                layers,
                jitter,
            } => Builder::FieldLoop(FieldLoop {
                cells: *cells,
                layers: *layers,
                jitter: *jitter,
                hfact,
                gamma,
            }),
            Problem::Uniform {
                cells,
                density,
                velocity,
                internal_energy,
                lattice,
                magnetic_field,
            } => Builder::Uniform(Uniform {
                cells: *cells,
                lattice: *lattice,
                density: *density,
                velocity: Vec3::from_array(*velocity),
                internal_energy: evolves_energy.then_some(*internal_energy),
                hfact,
                magnetic_field: field(*magnetic_field),
            }),
        })
    }

    /// The one-line doc of each key of this problem's table, for the
    /// commented scene `phantom-rs setup` writes.
    pub fn key_docs(&self) -> &'static [(&'static str, &'static str)] {
        const TUBE: [(&str, &str); 3] = [
            (
                "resolution",
                "lattice x spacings across the left half (hexagonal: particles along a row, PHANTOM's nx)",
            ),
            (
                "transverse_spacings",
                "slab thickness in spacings of the sparse side",
            ),
            (
                "lattice",
                "hexagonal (PHANTOM's close packing) | close-packed (fcc) | cubic",
            ),
        ];
        const LATTICE: (&str, &str) = ("lattice", "close-packed | cubic");
        const TYPE: (&str, &str) = (
            "type",
            "sod | shock-tube | sedov | blast | kelvin-helmholtz | uniform | brio-wu | alfven-wave | tensile-test | orszag-tang | mhd-rotor | field-loop | evrard | polytrope | boss-bodenheimer | magnetised-collapse | file",
        );
        match self {
            Problem::Sod { .. } => &[TYPE, TUBE[0], TUBE[1], TUBE[2]],
            Problem::ShockTube { .. } => &[
                TYPE,
                TUBE[0],
                TUBE[1],
                TUBE[2],
                (
                    "left",
                    "state for x < 0: density, pressure, velocity, magnetic_field (non-zero needs [mhd])",
                ),
                ("right", "state for x > 0"),
            ],
            Problem::BrioWu { .. } => &[
                TYPE,
                TUBE[0],
                TUBE[1],
                TUBE[2],
                (
                    "smoothing",
                    "width of the smoothed jump, in left-side spacings",
                ),
            ],
            Problem::Sedov { .. } => &[
                TYPE,
                ("cells", "lattice cells per axis in [-0.5, 0.5]^3"),
                ("energy", "blast energy E"),
                ("density", "ambient density"),
                LATTICE,
                ("magnetic_field", "uniform initial B (non-zero needs [mhd])"),
            ],
            Problem::Blast { .. } => &[
                TYPE,
                ("cells", "lattice cells per axis in [-0.5, 0.5]^3"),
                ("density", "everywhere"),
                ("pressure", "of the medium"),
                ("blast_pressure", "inside the sphere"),
                ("radius", "of the sphere"),
                (
                    "magnetic_field",
                    "uniform B (non-zero needs [mhd]; [0, 0, 0] and no [mhd]: a hydro blast)",
                ),
                LATTICE,
            ],
            Problem::File { .. } => &[
                TYPE,
                (
                    "path",
                    "a PHANTOM dump or a phantom-rs HDF5 snapshot, relative to where the run starts",
                ),
            ],
            Problem::KelvinHelmholtz { .. } => &[
                TYPE,
                ("cells", "columns along x in the unit box"),
                ("thickness_cells", "slab thickness in z, in columns"),
                ("perturbation", "amplitude of v_y = A sin(2 pi x)"),
            ],
            Problem::AlfvenWave { .. } => &[
                TYPE,
                (
                    "cells_per_wavelength",
                    "lattice cells per wavelength (box [0, 1] along x)",
                ),
                ("transverse_cells", "lattice cells across y and z"),
                ("amplitude", "of B_perp and v_perp (B_parallel = 1)"),
                ("pressure", "gas pressure (beta = 2P)"),
            ],
            Problem::TensileTest { .. } => &[
                TYPE,
                (
                    "cells",
                    "close-packed lattice cells per side of the unit box",
                ),
                ("beta", "plasma beta 2P/B^2 with B = (1, 0, 0)"),
                ("jitter", "position jitter, in spacings"),
                ("seed", "seed of the jitter"),
            ],
            Problem::OrszagTang { .. } | Problem::MhdRotor { .. } => &[
                TYPE,
                ("cells", "lattice cells along x and y"),
                ("layers", "lattice cells through the thin periodic slab"),
            ],
            Problem::FieldLoop { .. } => &[
                TYPE,
                (
                    "cells",
                    "close-packed cells along y (twice as many along x)",
                ),
                (
                    "layers",
                    "close-packed cells through the thin periodic slab",
                ),
                ("jitter", "position jitter, in spacings"),
            ],
            Problem::Evrard { .. } | Problem::Polytrope { .. } => &[
                TYPE,
                (
                    "particles",
                    "about how many (a close-packed lattice cut to the sphere, stretched to the profile)",
                ),
            ],
            Problem::BossBodenheimer { .. } => &[
                TYPE,
                (
                    "particles",
                    "about how many (a close-packed lattice cut to the sphere)",
                ),
                (
                    "amplitude",
                    "A of rho = rho_0 (1 + A cos 2 phi) (Boss & Bodenheimer 1979: 0.1 as Bate & Burkert 1997)",
                ),
                ("beta", "E_rot/|E_grav| of the rotation about z (0.16)"),
            ],
            Problem::MagnetisedCollapse { .. } => &[
                TYPE,
                (
                    "particles",
                    "about how many in the sphere (close-packed; the medium adds ~0.48 as many)",
                ),
                (
                    "mu",
                    "mass-to-flux ratio over the critical one; B along z (inf: no field, no [mhd])",
                ),
                ("density_contrast", "rho_sphere / rho_medium (30)"),
                ("box_size", "the medium's cube side in sphere radii (4)"),
                (
                    "angular_velocity",
                    "Omega about z, code units (0.12291572 = 1.77e-13 rad/s for 1 Msun, 4e16 cm)",
                ),
            ],
            Problem::Uniform { .. } => &[
                TYPE,
                ("cells", "lattice cells per axis in the unit box"),
                ("density", "everywhere"),
                ("velocity", "of every particle"),
                ("internal_energy", "specific u (adiabatic EOS only)"),
                LATTICE,
                ("magnetic_field", "uniform B (non-zero needs [mhd])"),
            ],
        }
    }
}
