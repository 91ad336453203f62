//! Scene files: a TOML document that fully describes a run.
//!
//! ```toml
//! name = "sod"                       # output files are <name>.ev, ...
//!
//! [problem]
//! type = "sod"                       # sod | shock-tube | sedov | kelvin-helmholtz | uniform
//! resolution = 256                   # particles across the left half
//!
//! [physics]
//! kernel = "cubic"
//! eos = { type = "adiabatic", gamma = 1.6666666666666667 }
//! viscosity = { type = "constant", alpha = 1.0 }
//!
//! [run]
//! end_time = 0.2
//! ```
//!
//! Only the physics a scene names is allocated and evaluated. Every key is
//! checked when the file is read ([`Scene::parse`]): unknown keys, wrong
//! types and impossible values are a [`SceneError`] naming the key and its
//! line. `phantom-rs setup` writes a complete scene with every default
//! spelled out and commented ([`Scene::to_commented_toml`]).

use serde::{Deserialize, Serialize};
use sph_cleaning::{CleaningParams, Conjugacy, EulerPotentialParams};
use sph_core::module::SceneSection;
use sph_hydro::density::{H_TOLERANCE_RANGE, HFACT_RANGE};
use sph_hydro::eos::EquationOfState;
use sph_hydro::force::ViscositySignalSpeed;
use sph_hydro::switches::ViscositySwitch;
use sph_hydro::timestep::TimestepFactors;
use sph_kernels::KernelChoice;
use sph_mhd::{MhdParams, ResistiveSignalSpeed, Resistivity, TensileCorrection};
use std::fmt;

/// A scene: what to simulate, with which physics, for how long.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Run name; output files are `<name>.ev` (and snapshots `<name>_NNNNN.h5`).
    pub name: String,
    /// Initial conditions.
    pub problem: Problem,
    /// Equations and their numerical parameters.
    #[serde(default)]
    pub physics: PhysicsSection,
    /// End time and output cadence.
    pub run: RunSection,
    /// Magnetohydrodynamics; without this section no B array exists and
    /// the hydro-only loop runs.
    #[serde(default)]
    pub mhd: Option<MhdSection>,
    /// Turbulence driving (sph-driving: an Ornstein-Uhlenbeck force on the
    /// modes 1 <= kL/2pi <= 3 of a periodic box); absent: no driving.
    #[serde(default)]
    pub driving: Option<sph_driving::DrivingParams>,
    /// A fixed external gravitational potential (sph-external: a softened
    /// point mass, or a uniform field); absent: none.
    #[serde(default)]
    pub external: Option<sph_external::ExternalPotential>,
}

/// The `[mhd]` section: the MHD terms' options (sph-mhd), PHANTOM's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MhdSection {
    /// Tensile-instability correction: phantom | always | never | morris.
    #[serde(default)]
    pub tensile: TensileCorrection,
    /// Artificial resistivity: none | constant (alpha) | tricco-price
    /// (alpha_max) | source-term (alpha_min, alpha_max, decay).
    #[serde(default)]
    pub resistivity: Resistivity,
    /// Resistive signal speed: v-cross-r | alfven.
    #[serde(default)]
    pub resistive_signal_speed: ResistiveSignalSpeed,
    /// How div B is controlled.
    #[serde(default)]
    pub divergence: DivergenceControl,
    /// sigma and the overclean factor of the cleaning.
    #[serde(default)]
    pub cleaning: CleaningParams,
}

/// Which divergence-control mechanisms run (Price 2012 §II.E). `tensile`
/// and `resistivity` choose the form of the source term and of the
/// resistivity where a mode turns them on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DivergenceControl {
    /// Nothing: the conservative force, ideal induction.
    None,
    /// The Borve source term only.
    SourceTerm,
    /// Source term and artificial resistivity (as Burzle et al.).
    Resistivity,
    /// Source term, resistivity and constrained hyperbolic/parabolic
    /// cleaning (Tricco & Price 2012; PHANTOM's default).
    #[default]
    Cleaning,
    /// As `cleaning` with the difference gradient of psi (not conjugate):
    /// kept only to show why conjugacy matters.
    CleaningNonconjugate,
    /// B = grad alpha_E x grad beta_E from advected Euler potentials
    /// (Price 2012 Eqs. 21-22): no divergence to clean; `resistivity`'s
    /// constant alpha dissipates the potentials instead of B. Only for
    /// problems that define a planar vector potential A_z (`orszag-tang`,
    /// `field-loop`, `mhd-rotor`).
    EulerPotentials,
}

impl MhdSection {
    /// The parameters of the MHD terms and of the cleaning, as the
    /// divergence mode turns them on.
    pub fn params(&self) -> (MhdParams, Option<CleaningParams>) {
        use DivergenceControl as D;
        let tensile = match self.divergence {
            D::None => TensileCorrection::Never,
            _ => self.tensile,
        };
        let resistivity = match self.divergence {
            D::None | D::SourceTerm | D::EulerPotentials => Resistivity::None,
            _ => self.resistivity,
        };
        let cleaning = match self.divergence {
            D::Cleaning => Some(CleaningParams {
                conjugacy: Conjugacy::Symmetric,
                ..self.cleaning
            }),
            D::CleaningNonconjugate => Some(CleaningParams {
                conjugacy: Conjugacy::Difference,
                ..self.cleaning
            }),
            _ => None,
        };
        let mhd = MhdParams {
            tensile,
            resistivity,
            resistive_signal_speed: self.resistive_signal_speed,
        };
        (mhd, cleaning)
    }

    /// The Euler-potential parameters when the mode is `euler-potentials`:
    /// the planar potentials alpha_E = A_z, beta_E = z, dissipated with the
    /// constant alpha of `resistivity` (0 for `none`).
    pub fn euler_potentials(&self) -> Option<EulerPotentialParams> {
        (self.divergence == DivergenceControl::EulerPotentials).then(|| {
            EulerPotentialParams::planar(match self.resistivity {
                Resistivity::Constant { alpha } => alpha,
                _ => 0.0,
            })
        })
    }
}

/// The lattice the particles start on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LatticeChoice {
    /// Simple cubic.
    Cubic,
    /// Face-centred cubic (close-packed), its (100) planes normal to x.
    #[default]
    ClosePacked,
    /// Hexagonal close-packed with rows along x: PHANTOM's `closepacked`,
    /// the shock tubes' default (an fcc lattice stretched along x by a
    /// rarefaction holds a 4% pressure error in the star region that does
    /// not converge away; docs/validation.md).
    Hexagonal,
}

/// The shock tubes' lattice: PHANTOM's hexagonal close packing.
fn default_tube_lattice() -> LatticeChoice {
    LatticeChoice::Hexagonal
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

fn default_loop_layers() -> usize {
    6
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
fn default_kh_perturbation() -> f64 {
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

fn close_packed() -> LatticeChoice {
    LatticeChoice::ClosePacked
}

fn default_ot_layers() -> usize {
    16
}

/// The initial conditions (`sph-setup` builds them).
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
        #[serde(default = "default_tube_lattice")]
        lattice: LatticeChoice,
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
        #[serde(default = "default_tube_lattice")]
        lattice: LatticeChoice,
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
        #[serde(default)]
        lattice: LatticeChoice,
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
        lattice: LatticeChoice,
    },
    /// The particles of a file: a PHANTOM dump or a phantom-rs HDF5
    /// snapshot (positions, velocities, masses, h; u, B, psi and alpha
    /// where the scene's physics has them). The domain is the file's, the
    /// physics the scene's, and the clock starts at 0.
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
        #[serde(default = "default_kh_perturbation")]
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
        #[serde(default = "default_tube_lattice")]
        lattice: LatticeChoice,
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
        #[serde(default = "default_kh_perturbation")]
        amplitude: f64,
        /// Gas pressure (beta = 2P).
        #[serde(default = "default_kh_perturbation")]
        pressure: f64,
    },
    /// Uniform field B = (1, 0, 0) at rest on a jittered lattice (tensile instability).
    TensileTest {
        /// Lattice cells per side.
        cells: usize,
        /// Plasma beta 2P/B^2.
        #[serde(default = "default_kh_perturbation")]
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
        #[serde(default)]
        lattice: LatticeChoice,
        /// Uniform magnetic field (needs `[mhd]` when non-zero).
        #[serde(default)]
        magnetic_field: [f64; 3],
    },
}

impl Problem {
    /// Whether the problem defines a planar vector potential A_z (and so
    /// can run with `divergence = "euler-potentials"`).
    pub fn has_vector_potential(&self) -> bool {
        matches!(
            self,
            Problem::OrszagTang { .. } | Problem::FieldLoop { .. } | Problem::MhdRotor { .. }
        )
    }

    /// The problem's `type` name.
    pub fn type_name(&self) -> &'static str {
        match self {
            Problem::Sod { .. } => "sod",
            Problem::ShockTube { .. } => "shock-tube",
            Problem::Sedov { .. } => "sedov",
            Problem::KelvinHelmholtz { .. } => "kelvin-helmholtz",
            Problem::Uniform { .. } => "uniform",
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
            Problem::BrioWu { .. }
            | Problem::AlfvenWave { .. }
            | Problem::TensileTest { .. }
            | Problem::OrszagTang { .. }
            | Problem::MhdRotor { .. }
            | Problem::FieldLoop { .. } => true,
            _ => false,
        }
    }

    /// Whether the problem is defined by pressures (and so needs an adiabatic gas).
    pub fn needs_energy_equation(&self) -> bool {
        !matches!(self, Problem::Uniform { .. } | Problem::File { .. })
    }
}

/// How the density and force sums are organised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoopChoice {
    /// The faster form the physics allows (single loop unless conductivity is on).
    #[default]
    Auto,
    /// Density pass then force pass (bit-identical for any thread count).
    TwoPass,
    /// The seed's single global loop (no conductivity).
    SingleLoop,
}

fn default_tolerance() -> f64 {
    1e-4
}
fn default_eos() -> EquationOfState {
    EquationOfState::Adiabatic { gamma: 5.0 / 3.0 }
}
fn default_beta() -> f64 {
    2.0
}

/// The equations and their numerical parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSection {
    /// Smoothing kernel.
    #[serde(default)]
    pub kernel: KernelChoice,
    /// h = hfact (m/rho)^(1/3); default: the kernel's (PHANTOM's) value.
    #[serde(default)]
    pub hfact: Option<f64>,
    /// Relative tolerance of the h-rho iteration (PHANTOM's tolh).
    #[serde(default = "default_tolerance")]
    pub h_tolerance: f64,
    /// Equation of state.
    #[serde(default = "default_eos")]
    pub eos: EquationOfState,
    /// Artificial viscosity alpha and its switch.
    #[serde(default)]
    pub viscosity: ViscositySwitch,
    /// beta, the quadratic viscosity coefficient.
    #[serde(default = "default_beta")]
    pub beta: f64,
    /// How alpha enters the viscous signal speed.
    #[serde(default)]
    pub signal_speed: ViscositySignalSpeed,
    /// alpha_u of the artificial conductivity (0 = off); default 1 when
    /// adiabatic, 0 when isothermal.
    #[serde(default)]
    pub conductivity: Option<f64>,
    /// Courant and force timestep factors.
    #[serde(default)]
    pub timestep: TimestepFactors,
    /// Loop organisation.
    #[serde(default, rename = "loop")]
    pub loop_form: LoopChoice,
}

impl Default for PhysicsSection {
    fn default() -> Self {
        Self {
            kernel: KernelChoice::default(),
            hfact: None,
            h_tolerance: default_tolerance(),
            eos: default_eos(),
            viscosity: ViscositySwitch::default(),
            beta: default_beta(),
            signal_speed: ViscositySignalSpeed::default(),
            conductivity: None,
            timestep: TimestepFactors::default(),
            loop_form: LoopChoice::default(),
        }
    }
}

impl PhysicsSection {
    /// hfact, resolved to the kernel's default when not given.
    pub fn hfact(&self) -> f64 {
        self.hfact.unwrap_or_else(|| self.kernel.default_hfact())
    }

    /// alpha_u, resolved (None = off).
    pub fn conductivity(&self) -> Option<f64> {
        match self.conductivity {
            Some(alpha_u) if alpha_u > 0.0 => Some(alpha_u),
            Some(_) => None,
            None => self.eos.evolves_energy().then_some(1.0),
        }
    }
}

fn default_ev_every() -> u64 {
    1
}

/// End time and output cadence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Simulation end time.
    pub end_time: f64,
    /// Largest timestep allowed (PHANTOM's dtmax); none by default.
    #[serde(default)]
    pub max_dt: Option<f64>,
    /// Write a row of the .ev file every this many steps.
    #[serde(default = "default_ev_every")]
    pub ev_every: u64,
    /// Write an HDF5 snapshot `<name>_NNNNN.h5` at t = 0 and every this much
    /// simulation time (and at the end); none by default.
    #[serde(default)]
    pub snapshot_every: Option<f64>,
    /// Write a snapshot at the end time even without `snapshot_every` (as
    /// PHANTOM always dumps its last state); on by default.
    #[serde(default = "yes")]
    pub final_snapshot: bool,
    /// Wall-clock seconds between progress lines on stderr when it is not a
    /// terminal (a batch job); `phantom-rs run --progress-every` overrides.
    #[serde(default = "default_progress_every")]
    pub progress_every: f64,
    /// Write a restart file `<name>_restart_NNNNN.h5` every this many minutes
    /// of wall-clock time (and always at the end or when stopped by a
    /// signal); the last two are kept.
    #[serde(default = "default_restart_minutes")]
    pub restart_every_minutes: f64,
    /// The snapshot format(s).
    #[serde(default)]
    pub snapshot_format: SnapshotFormat,
    /// gzip-compress the datasets of HDF5 snapshots (level 4; restarts are
    /// never compressed).
    #[serde(default)]
    pub compress: bool,
}

/// Which files a snapshot is written as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SnapshotFormat {
    /// `<name>_NNNNN.h5`, GADGET-HDF5 layout (yt, h5py).
    #[default]
    Hdf5,
    /// `<name>_NNNNN`, PHANTOM's native dump (splash, sarracen).
    Phantom,
    /// Both.
    Both,
}

impl SnapshotFormat {
    /// Whether HDF5 snapshots are written.
    pub fn hdf5(self) -> bool {
        matches!(self, Self::Hdf5 | Self::Both)
    }

    /// Whether PHANTOM dumps are written.
    pub fn phantom(self) -> bool {
        matches!(self, Self::Phantom | Self::Both)
    }
}

/// PHANTOM-like cadence: a restart every half hour of wall-clock time.
fn default_restart_minutes() -> f64 {
    30.0
}

fn yes() -> bool {
    true
}

/// A batch job's log shows a progress line every half minute.
fn default_progress_every() -> f64 {
    30.0
}

/// A scene that could not be read or is not valid: names the key and, where
/// the key is in the file, its line.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    /// Dotted key path, e.g. `physics.eos.gamma` (empty for syntax errors).
    pub key: String,
    /// 1-based line in the file, when the key is there.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.key.is_empty()) {
            (Some(line), false) => write!(f, "line {line}: `{}`: {}", self.key, self.message),
            (Some(line), true) => write!(f, "line {line}: {}", self.message),
            (None, false) => write!(
                f,
                "`{}` (not in the file; its default): {}",
                self.key, self.message
            ),
            (None, true) => write!(f, "{}", self.message),
        }
    }
}

impl std::error::Error for SceneError {}

impl Scene {
    /// Read and validate a scene from TOML text.
    pub fn parse(source: &str) -> Result<Self, SceneError> {
        let scene: Scene = toml::from_str(source).map_err(|e| {
            let line_at =
                |offset: usize| source[..offset.min(source.len())].matches('\n').count() + 1;
            let mut line = e.span().map(|span| line_at(span.start));
            let mut key = String::new();
            // Inside a tagged table the span is the whole table: find the line
            // holding the offending value, so the error names its key.
            if let (Some(span), Some(value)) = (e.span(), offending_value(e.message())) {
                let first = line_at(span.start);
                // The table runs from the span to the next table header.
                let from = &source[span.start.min(source.len())..];
                let table: Vec<&str> = from
                    .lines()
                    .enumerate()
                    .take_while(|(i, l)| *i == 0 || !l.trim_start().starts_with('['))
                    .map(|(_, l)| l)
                    .collect();
                if let Some((k, text)) = table.iter().enumerate().find(|(_, l)| {
                    l.split_once('=').is_some_and(|(_, v)| {
                        holds_value(v.split('#').next().unwrap_or(""), &value)
                    })
                }) {
                    line = Some(first + k);
                    let name = text
                        .split_once('=')
                        .map(|(k, _)| k.trim().to_string())
                        .unwrap_or_default();
                    // The dotted path: the table's header, then the key.
                    let header = table[0].trim();
                    key = match header.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
                        Some(table) if k > 0 => format!("{}.{name}", table.trim()),
                        _ => name,
                    };
                }
            }
            let text = line
                .and_then(|l| source.lines().nth(l - 1))
                .map(|t| format!(" (in `{}`)", t.trim()))
                .unwrap_or_default();
            SceneError {
                key,
                line,
                message: format!("{}{text}", e.message()),
            }
        })?;
        scene.validate().map_err(|(key, message)| SceneError {
            line: line_of(source, &key),
            key,
            message,
        })?;
        Ok(scene)
    }

    /// Check every value and combination; the error is (dotted key, message).
    pub fn validate(&self) -> Result<(), (String, String)> {
        let fail = |key: &str, message: String| Err((key.to_string(), message));
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        {
            return fail(
                "name",
                format!(
                    "`{}` must be non-empty and use only letters, digits, '-', '_' and '.'",
                    self.name
                ),
            );
        }
        self.validate_problem()?;
        if self.problem.magnetised() && self.mhd.is_none() {
            return fail(
                "problem.type",
                format!(
                    "problem `{}` sets a magnetic field; add an [mhd] section (`[mhd]` alone takes PHANTOM's defaults)",
                    self.problem.type_name()
                ),
            );
        }
        // The modules' own rules, each checked where the module defines it.
        module_section(self.driving.as_ref())?;
        module_section(self.external.as_ref())?;
        if self.driving.is_some() && !matches!(self.problem, Problem::Uniform { .. }) {
            return fail(
                "driving",
                format!(
                    "driving needs a periodic box: use problem `uniform`, not `{}`",
                    self.problem.type_name()
                ),
            );
        }
        if let Some(reason) = self.mhd.and_then(|m| m.resistivity.invalid_reason()) {
            return fail("mhd.resistivity", reason);
        }
        if let Some(m) = self
            .mhd
            .filter(|m| m.divergence == DivergenceControl::EulerPotentials)
        {
            if !self.problem.has_vector_potential() {
                return fail(
                    "mhd.divergence",
                    format!(
                        "`euler-potentials` needs a problem that defines a planar vector potential \
                         (orszag-tang, field-loop, mhd-rotor), not `{}`",
                        self.problem.type_name()
                    ),
                );
            }
            if !matches!(
                m.resistivity,
                Resistivity::None | Resistivity::Constant { .. }
            ) {
                return fail(
                    "mhd.resistivity",
                    "with `euler-potentials` the resistivity must be `none` or `constant` (its \
                     alpha dissipates the potentials)"
                        .into(),
                );
            }
        }
        if let Some(reason) = self.mhd.and_then(|m| m.cleaning.invalid_reason()) {
            let key = if reason.starts_with("sigma") {
                "mhd.cleaning.sigma"
            } else {
                "mhd.cleaning.overclean"
            };
            return fail(key, reason);
        }
        let p = &self.physics;
        if !HFACT_RANGE.contains(&p.hfact()) {
            return fail(
                "physics.hfact",
                format!("{} is outside [0.8, 3.0]", p.hfact()),
            );
        }
        let (lo, hi) = H_TOLERANCE_RANGE;
        if !(p.h_tolerance > lo && p.h_tolerance < hi) {
            return fail(
                "physics.h_tolerance",
                format!("{} is outside ({lo}, {hi})", p.h_tolerance),
            );
        }
        if let Some(reason) = p.eos.invalid_reason() {
            let key = match p.eos {
                EquationOfState::Adiabatic { .. } => "physics.eos.gamma",
                EquationOfState::Isothermal { .. } => "physics.eos.sound_speed",
            };
            return fail(key, reason);
        }
        if let Some(reason) = p.viscosity.invalid_reason() {
            return fail("physics.viscosity", reason);
        }
        if !(p.beta.is_finite() && p.beta >= 0.0) {
            return fail(
                "physics.beta",
                format!("{} must be finite and non-negative", p.beta),
            );
        }
        if let Some(alpha_u) = p.conductivity {
            if !(alpha_u.is_finite() && alpha_u >= 0.0) {
                return fail(
                    "physics.conductivity",
                    format!("{alpha_u} must be finite and non-negative"),
                );
            }
            if alpha_u > 0.0 && !p.eos.evolves_energy() {
                return fail(
                    "physics.conductivity",
                    "an isothermal gas has no energy equation to conduct; set it to 0".into(),
                );
            }
        }
        if p.loop_form == LoopChoice::SingleLoop && p.conductivity().is_some() {
            return fail(
                "physics.loop",
                "\"single-loop\" cannot evaluate artificial conductivity; use \"two-pass\" or \"auto\", or set physics.conductivity = 0".into(),
            );
        }
        if let Some(reason) = p.timestep.invalid_reason() {
            let key = if reason.starts_with("courant") {
                "physics.timestep.courant"
            } else {
                "physics.timestep.force"
            };
            return fail(key, reason);
        }
        if self.problem.needs_energy_equation() && !p.eos.evolves_energy() {
            return fail(
                "physics.eos",
                format!(
                    "problem `{}` is set up by pressures and needs type = \"adiabatic\"",
                    self.problem.type_name()
                ),
            );
        }
        let r = &self.run;
        if !(r.end_time.is_finite() && r.end_time > 0.0) {
            return fail(
                "run.end_time",
                format!("{} must be finite and positive", r.end_time),
            );
        }
        if let Some(dt) = r.max_dt
            && !(dt.is_finite() && dt > 0.0)
        {
            return fail("run.max_dt", format!("{dt} must be finite and positive"));
        }
        if r.ev_every == 0 {
            return fail("run.ev_every", "must be at least 1".into());
        }
        if let Some(dt) = r.snapshot_every
            && !(dt.is_finite() && dt > 0.0)
        {
            return fail(
                "run.snapshot_every",
                format!("{dt} must be finite and positive"),
            );
        }
        if !(r.progress_every.is_finite() && r.progress_every > 0.0) {
            return fail(
                "run.progress_every",
                format!("{} must be finite and positive", r.progress_every),
            );
        }
        if !(r.restart_every_minutes.is_finite() && r.restart_every_minutes > 0.0) {
            return fail(
                "run.restart_every_minutes",
                format!("{} must be finite and positive", r.restart_every_minutes),
            );
        }
        Ok(())
    }

    fn validate_problem(&self) -> Result<(), (String, String)> {
        let fail = |key: &str, message: String| Err((format!("problem.{key}"), message));
        let at_least = |key: &str, value: usize, min: usize| {
            if value < min {
                fail(key, format!("{value} must be at least {min}"))
            } else {
                Ok(())
            }
        };
        let positive = |key: &str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                fail(key, format!("{value} must be finite and positive"))
            }
        };
        let finite = |key: &str, value: &[f64; 3]| {
            if value.iter().all(|v| v.is_finite()) {
                Ok(())
            } else {
                fail(key, format!("{value:?} must be finite"))
            }
        };
        match &self.problem {
            Problem::Sod {
                resolution,
                transverse_spacings,
                ..
            } => {
                at_least("resolution", *resolution, 4)?;
                at_least("transverse_spacings", *transverse_spacings, 1)
            }
            Problem::ShockTube {
                resolution,
                left,
                right,
                transverse_spacings,
                ..
            } => {
                at_least("resolution", *resolution, 4)?;
                at_least("transverse_spacings", *transverse_spacings, 1)?;
                for (side, s) in [("left", left), ("right", right)] {
                    positive(&format!("{side}.density"), s.density)?;
                    if !(s.pressure.is_finite() && s.pressure >= 0.0) {
                        return fail(
                            &format!("{side}.pressure"),
                            format!("{} must be finite and >= 0", s.pressure),
                        );
                    }
                    if !s.velocity.iter().all(|v| v.is_finite()) {
                        return fail(&format!("{side}.velocity"), "must be finite".into());
                    }
                }
                Ok(())
            }
            Problem::Sedov {
                cells,
                energy,
                density,
                magnetic_field,
                ..
            } => {
                at_least("cells", *cells, 8)?;
                positive("energy", *energy)?;
                positive("density", *density)?;
                finite("magnetic_field", magnetic_field)
            }
            Problem::Blast {
                cells,
                density,
                pressure,
                blast_pressure,
                radius,
                magnetic_field,
                ..
            } => {
                at_least("cells", *cells, 8)?;
                positive("density", *density)?;
                positive("pressure", *pressure)?;
                positive("blast_pressure", *blast_pressure)?;
                if !(radius.is_finite() && *radius > 0.0 && *radius < 0.5) {
                    return fail(
                        "radius",
                        format!("{radius} must be in (0, 0.5): the sphere inside the unit box"),
                    );
                }
                finite("magnetic_field", magnetic_field)
            }
            Problem::File { path } => {
                if path.trim().is_empty() {
                    return fail(
                        "path",
                        "must name a PHANTOM dump or an HDF5 snapshot".into(),
                    );
                }
                Ok(())
            }
            Problem::KelvinHelmholtz {
                cells,
                thickness_cells,
                perturbation,
            } => {
                at_least("cells", *cells, 8)?;
                at_least("thickness_cells", *thickness_cells, 1)?;
                if !perturbation.is_finite() {
                    return fail("perturbation", "must be finite".into());
                }
                Ok(())
            }
            Problem::BrioWu {
                resolution,
                transverse_spacings,
                smoothing,
                ..
            } => {
                at_least("resolution", *resolution, 4)?;
                at_least("transverse_spacings", *transverse_spacings, 1)?;
                if !(smoothing.is_finite() && *smoothing >= 0.0) {
                    return fail("smoothing", format!("{smoothing} must be finite and >= 0"));
                }
                Ok(())
            }
            Problem::AlfvenWave {
                cells_per_wavelength,
                transverse_cells,
                amplitude,
                pressure,
            } => {
                at_least("cells_per_wavelength", *cells_per_wavelength, 4)?;
                at_least("transverse_cells", *transverse_cells, 1)?;
                positive("pressure", *pressure)?;
                if !amplitude.is_finite() {
                    return fail("amplitude", "must be finite".into());
                }
                Ok(())
            }
            Problem::TensileTest {
                cells,
                beta,
                jitter,
                ..
            } => {
                at_least("cells", *cells, 4)?;
                positive("beta", *beta)?;
                if !(jitter.is_finite() && (0.0..0.5).contains(jitter)) {
                    return fail("jitter", format!("{jitter} must be in [0, 0.5)"));
                }
                Ok(())
            }
            Problem::OrszagTang { cells, layers } | Problem::MhdRotor { cells, layers } => {
                at_least("cells", *cells, 8)?;
                at_least("layers", *layers, 1)
            }
            Problem::FieldLoop {
                cells,
                layers,
                jitter,
            } => {
                at_least("cells", *cells, 4)?;
                at_least("layers", *layers, 1)?;
                if !(jitter.is_finite() && (0.0..0.5).contains(jitter)) {
                    return fail("jitter", format!("{jitter} must be in [0, 0.5)"));
                }
                Ok(())
            }
            Problem::Uniform {
                cells,
                density,
                velocity,
                internal_energy,
                magnetic_field,
                ..
            } => {
                finite("magnetic_field", magnetic_field)?;
                at_least("cells", *cells, 4)?;
                positive("density", *density)?;
                if !(internal_energy.is_finite() && *internal_energy >= 0.0) {
                    return fail(
                        "internal_energy",
                        format!("{internal_energy} must be finite and >= 0"),
                    );
                }
                if !velocity.iter().all(|v| v.is_finite()) {
                    return fail("velocity", "must be finite".into());
                }
                Ok(())
            }
        }
    }
}

/// The literal value in a serde "invalid type: string \"x\", expected ..." message.
/// A module's rules on its own section; the error's key is dotted below
/// the section (`external.mass`).
fn module_section<S: SceneSection>(section: Option<&S>) -> Result<(), (String, String)> {
    match section.map(S::validate) {
        Some(Err(e)) => {
            let e = e.in_section(S::SECTION);
            Err((e.key, e.reason))
        }
        _ => Ok(()),
    }
}

/// A module's section as commented TOML: its header, then each key as the
/// module serialises it, with the module's one-line doc of that key.
fn commented_section<S: SceneSection + Serialize>(section: &S) -> String {
    let body = toml::to_string(section).expect("a module's parameters serialise as a TOML table");
    let docs = section.key_docs();
    let mut out = format!("[{}]", S::SECTION);
    for line in body.lines().filter(|l| !l.trim().is_empty()) {
        out.push('\n');
        out.push_str(line);
        let key = line.split('=').next().unwrap_or("").trim();
        if let Some((_, doc)) = docs.iter().find(|(k, _)| *k == key) {
            out.push_str("  # ");
            out.push_str(doc);
        }
    }
    out
}

fn offending_value(message: &str) -> Option<String> {
    let rest = message
        .strip_prefix("invalid type: ")
        .or_else(|| message.strip_prefix("invalid value: "))?;
    let described = rest.split(", expected").next()?;
    let (_, value) = described.split_once(' ')?;
    Some(value.trim_matches('`').to_string())
}

/// Whether the TOML value text `written` is `value` or an array holding it
/// as an element.
fn holds_value(written: &str, value: &str) -> bool {
    let written = written.trim();
    written == value
        || (written.starts_with('[')
            && written
                .trim_matches(|c| c == '[' || c == ']')
                .split(',')
                .any(|element| element.trim() == value))
}

/// The scene lines every shock tube shares (for `Scene::to_commented_toml`).
fn tube_keys(resolution: usize, transverse_spacings: usize, lattice: &str) -> [String; 3] {
    [
        format!(
            "resolution = {resolution}  # lattice x spacings across the left half (hexagonal: particles along a row, PHANTOM's nx)"
        ),
        format!(
            "transverse_spacings = {transverse_spacings}  # slab thickness in spacings of the sparse side"
        ),
        format!(
            "lattice = {lattice:?}  # hexagonal (PHANTOM's close packing) | close-packed (fcc) | cubic"
        ),
    ]
}

/// The 1-based line of a dotted key (`table.sub.key`) in TOML text, looking
/// in `[table.sub]` sections, inline tables `sub = { key = ... }` under
/// `[table]`, and dotted keys; falls back to the line of the nearest table.
pub fn line_of(source: &str, path: &str) -> Option<usize> {
    let parts: Vec<&str> = path.split('.').collect();
    let mut current: Vec<String> = Vec::new();
    let mut table_line = None;
    for (i, raw) in source.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.starts_with('[') {
            current = line
                .trim_matches(|c| c == '[' || c == ']')
                .split('.')
                .map(|s| s.trim().to_string())
                .collect();
            if path.starts_with(&current.join(".")) {
                table_line = Some(i + 1);
            }
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            continue;
        };
        let mut full: Vec<String> = current.clone();
        full.extend(key.trim().split('.').map(|s| s.trim().to_string()));
        let full_path = full.join(".");
        if full_path == path {
            return Some(i + 1);
        }
        // An inline table holding the key: `eos = { type = "adiabatic", gamma = -1 }`.
        if path.starts_with(&format!("{full_path}.")) && value.trim_start().starts_with('{') {
            let rest = &path[full_path.len() + 1..];
            if value.contains(rest.split('.').next_back().unwrap_or(rest)) {
                return Some(i + 1);
            }
        }
    }
    let _ = parts;
    table_line
}

impl Scene {
    /// A complete scene for `problem` at `resolution`, with the defaults the
    /// problem usually runs with (PHYSICS_REFERENCE §§2, 8).
    pub fn preset(problem: &str, resolution: Option<usize>) -> Option<Self> {
        if problem == "turbulence" {
            return Some(Self::turbulence(resolution.unwrap_or(32)));
        }
        if problem == "turbulence-subsonic" {
            return Some(Self::turbulence_subsonic(resolution.unwrap_or(32)));
        }
        let adiabatic = EquationOfState::Adiabatic { gamma: 5.0 / 3.0 };
        let (problem, eos, end_time) = match problem {
            "sod" => (
                Problem::Sod {
                    resolution: resolution.unwrap_or(128),
                    transverse_spacings: 10,
                    lattice: LatticeChoice::Hexagonal,
                },
                adiabatic,
                0.2,
            ),
            "shock-tube" => (
                Problem::ShockTube {
                    resolution: resolution.unwrap_or(128),
                    left: SideState {
                        density: 1.0,
                        pressure: 1.0,
                        velocity: [0.0; 3],
                        magnetic_field: [0.0; 3],
                    },
                    right: SideState {
                        density: 0.125,
                        pressure: 0.1,
                        velocity: [0.0; 3],
                        magnetic_field: [0.0; 3],
                    },
                    transverse_spacings: 10,
                    lattice: LatticeChoice::Hexagonal,
                },
                adiabatic,
                0.2,
            ),
            "sedov" => (
                Problem::Sedov {
                    cells: resolution.unwrap_or(32),
                    energy: 1.0,
                    density: 1.0,
                    lattice: LatticeChoice::Cubic,
                    magnetic_field: [0.0; 3],
                },
                adiabatic,
                0.1,
            ),
            // PHANTOM's mhdblast: npartx 64 on its close-packed lattice is
            // 32 cells of two spacings.
            "blast" => (
                Problem::Blast {
                    cells: resolution.unwrap_or(32),
                    density: 1.0,
                    pressure: 1.0,
                    blast_pressure: default_blast_pressure(),
                    radius: default_blast_radius(),
                    magnetic_field: [10.0 / 2f64.sqrt(), 0.0, 10.0 / 2f64.sqrt()],
                    lattice: LatticeChoice::ClosePacked,
                },
                EquationOfState::Adiabatic { gamma: 1.4 },
                0.02,
            ),
            "kelvin-helmholtz" => (
                Problem::KelvinHelmholtz {
                    cells: resolution.unwrap_or(64),
                    thickness_cells: 8,
                    perturbation: 0.1,
                },
                adiabatic,
                2.0,
            ),
            "uniform" => (
                Problem::Uniform {
                    cells: resolution.unwrap_or(16),
                    density: 1.0,
                    velocity: [0.0; 3],
                    internal_energy: 1.0,
                    lattice: LatticeChoice::Cubic,
                    magnetic_field: [0.0; 3],
                },
                EquationOfState::Isothermal { sound_speed: 1.0 },
                0.1,
            ),
            "brio-wu" => (
                Problem::BrioWu {
                    resolution: resolution.unwrap_or(256),
                    transverse_spacings: 10,
                    lattice: LatticeChoice::Hexagonal,
                    smoothing: 1.0,
                },
                EquationOfState::Adiabatic { gamma: 2.0 },
                0.1,
            ),
            "alfven-wave" => (
                Problem::AlfvenWave {
                    cells_per_wavelength: resolution.unwrap_or(32),
                    transverse_cells: 8,
                    amplitude: 0.1,
                    pressure: 0.1,
                },
                adiabatic,
                1.0,
            ),
            "tensile-test" => (
                Problem::TensileTest {
                    cells: resolution.unwrap_or(8),
                    beta: 0.1,
                    jitter: 0.01,
                    seed: 1,
                },
                adiabatic,
                1.0,
            ),
            "orszag-tang" => (
                Problem::OrszagTang {
                    cells: resolution.unwrap_or(128),
                    layers: 16,
                },
                adiabatic,
                1.0,
            ),
            "mhd-rotor" => (
                Problem::MhdRotor {
                    cells: resolution.unwrap_or(128),
                    layers: 8,
                },
                EquationOfState::Adiabatic { gamma: 1.4 },
                0.15,
            ),
            "field-loop" => (
                Problem::FieldLoop {
                    cells: resolution.unwrap_or(32),
                    layers: 6,
                    jitter: 0.0,
                },
                adiabatic,
                2.0,
            ),
            _ => return None,
        };
        let name = problem.type_name().to_string();
        let mhd = problem.magnetised().then(MhdSection::default);
        let tube = problem.transverse_spacings().is_some();
        // PHANTOM's configuration for its shock-tube and MHD tests: the
        // quintic kernel at hfact 1.0 keeps a lattice at rest or in uniform
        // motion quiet (the cubic one's lattice modes grow, docs/validation.md
        // "Lattices at rest"), and the shock tubes use the Cullen-Dehnen
        // switch; the other problems keep the cubic kernel and alpha = 1.
        let kernel = if tube || problem.magnetised() {
            KernelChoice::QuinticM6
        } else {
            KernelChoice::default()
        };
        let viscosity = if tube {
            ViscositySwitch::CullenDehnen {
                alpha_min: 0.0,
                alpha_max: 1.0,
            }
        } else {
            ViscositySwitch::default()
        };
        Some(Scene {
            name,
            problem,
            mhd,
            driving: None,
            external: None,
            physics: PhysicsSection {
                eos,
                kernel,
                viscosity,
                ..PhysicsSection::default()
            },
            run: RunSection {
                end_time,
                max_dt: None,
                ev_every: 1,
                snapshot_every: None,
                final_snapshot: true,
                progress_every: default_progress_every(),
                restart_every_minutes: default_restart_minutes(),
                snapshot_format: SnapshotFormat::default(),
                compress: false,
            },
        })
    }

    /// Driven isothermal supersonic turbulence (Price & Federrath 2010;
    /// seed §III; PHYSICS_REFERENCE §9): a unit periodic box of `cells`^3
    /// particles at rest, c_s = 1, rho0 = 1, Cullen-Dehnen viscosity
    /// (alpha 0.05-1), solenoidal driving calibrated for Mach 10, to 20
    /// crossing times T = L/(2 M c_s) = 0.05 with a snapshot every 0.1 T.
    pub fn turbulence(cells: usize) -> Self {
        let mut scene = Self::preset("uniform", Some(cells)).expect("uniform is a preset");
        scene.name = "turbulence".into();
        scene.physics.viscosity = ViscositySwitch::CullenDehnen {
            alpha_min: 0.05,
            alpha_max: 1.0,
        };
        scene.driving = Some(sph_driving::DrivingParams::default());
        scene.run.end_time = 1.0;
        scene.run.snapshot_every = Some(0.005);
        scene.run.ev_every = 10;
        scene
    }

    /// Driven subsonic turbulence at Mach 0.3 (Price 2012, MNRAS 420, L33;
    /// seed §III.D, Fig. 4; PHYSICS_REFERENCE §10): as [`Scene::turbulence`]
    /// with the crossing time T = L/(2 M c_s) = 5/3 as the autocorrelation
    /// time, the energy scaled for M = 0.3, and the Cullen-Dehnen switch
    /// from alpha = 0 (the switch is what lets an inertial range appear), to
    /// 10 T with a snapshot every 0.1 T.
    pub fn turbulence_subsonic(cells: usize) -> Self {
        let mut scene = Self::turbulence(cells);
        scene.name = "turbulence-subsonic".into();
        scene.physics.viscosity = ViscositySwitch::CullenDehnen {
            alpha_min: 0.0,
            alpha_max: 1.0,
        };
        let crossing = 1.0 / (2.0 * 0.3);
        scene.driving = Some(sph_driving::DrivingParams {
            decay_time: crossing,
            energy: sph_driving::DrivingParams::MACH_0_3_ENERGY,
            update_interval: crossing / 5.0,
            ..sph_driving::DrivingParams::default()
        });
        scene.run.end_time = 10.0 * crossing;
        scene.run.snapshot_every = Some(0.1 * crossing);
        scene
    }

    /// The problem names [`Scene::preset`] knows.
    pub const PRESETS: [&'static str; 14] = [
        "turbulence",
        "turbulence-subsonic",
        "sod",
        "shock-tube",
        "sedov",
        "blast",
        "kelvin-helmholtz",
        "uniform",
        "brio-wu",
        "alfven-wave",
        "tensile-test",
        "orszag-tang",
        "mhd-rotor",
        "field-loop",
    ];

    /// The scene as TOML with every default spelled out and a comment on each key.
    pub fn to_commented_toml(&self) -> String {
        let mut out = String::new();
        let mut put = |line: String| {
            out.push_str(&line);
            out.push('\n');
        };
        let p = &self.physics;
        put(
            "# phantom-rs scene: every key is listed with its value; see the crate docs of sph-io."
                .into(),
        );
        put(format!("name = {:?}  # output files: <name>.ev", self.name));
        put(String::new());
        put("[problem]".into());
        put(format!(
            "type = {:?}  # sod | shock-tube | sedov | blast | kelvin-helmholtz | uniform | brio-wu | alfven-wave | tensile-test | orszag-tang | mhd-rotor | field-loop | file",
            self.problem.type_name()
        ));
        let lattice = |l: &LatticeChoice| match l {
            LatticeChoice::Cubic => "cubic",
            LatticeChoice::ClosePacked => "close-packed",
            LatticeChoice::Hexagonal => "hexagonal",
        };
        let vec3 = |v: &[f64; 3]| format!("[{:?}, {:?}, {:?}]", v[0], v[1], v[2]);
        match &self.problem {
            Problem::Sod {
                resolution,
                transverse_spacings,
                lattice: l,
            } => tube_keys(*resolution, *transverse_spacings, lattice(l))
                .into_iter()
                .for_each(&mut put),
            Problem::ShockTube {
                resolution,
                left,
                right,
                transverse_spacings,
                lattice: l,
            } => {
                tube_keys(*resolution, *transverse_spacings, lattice(l))
                    .into_iter()
                    .for_each(&mut put);
                for (name, s) in [("left", left), ("right", right)] {
                    put(format!(
                        "{name} = {{ density = {:?}, pressure = {:?}, velocity = {}, magnetic_field = {} }}  # state for x {} 0",
                        s.density,
                        s.pressure,
                        vec3(&s.velocity),
                        vec3(&s.magnetic_field),
                        if name == "left" { "<" } else { ">" }
                    ));
                }
            }
            Problem::Sedov {
                cells,
                energy,
                density,
                lattice: l,
                magnetic_field,
            } => {
                put(format!(
                    "cells = {cells}  # lattice cells per axis in [-0.5, 0.5]^3"
                ));
                put(format!("energy = {energy:?}  # blast energy E"));
                put(format!("density = {density:?}  # ambient density"));
                put(format!(
                    "lattice = {:?}  # cubic | close-packed",
                    lattice(l)
                ));
                put(format!(
                    "magnetic_field = {}  # uniform initial B (non-zero needs [mhd])",
                    vec3(magnetic_field)
                ));
            }
            Problem::Blast {
                cells,
                density,
                pressure,
                blast_pressure,
                radius,
                magnetic_field,
                lattice: l,
            } => {
                put(format!(
                    "cells = {cells}  # lattice cells per axis in [-0.5, 0.5]^3"
                ));
                put(format!("density = {density:?}  # everywhere"));
                put(format!("pressure = {pressure:?}  # of the medium"));
                put(format!(
                    "blast_pressure = {blast_pressure:?}  # inside the sphere"
                ));
                put(format!("radius = {radius:?}  # of the sphere"));
                put(format!(
                    "magnetic_field = {}  # uniform B (non-zero needs [mhd]; [0, 0, 0] and no [mhd]: a hydro blast)",
                    vec3(magnetic_field)
                ));
                put(format!(
                    "lattice = {:?}  # cubic | close-packed",
                    lattice(l)
                ));
            }
            Problem::File { path } => {
                put(format!(
                    "path = {path:?}  # a PHANTOM dump or a phantom-rs HDF5 snapshot, relative to where the run starts"
                ));
            }
            Problem::KelvinHelmholtz {
                cells,
                thickness_cells,
                perturbation,
            } => {
                put(format!(
                    "cells = {cells}  # columns along x in the unit box"
                ));
                put(format!(
                    "thickness_cells = {thickness_cells}  # slab thickness in z, in columns"
                ));
                put(format!(
                    "perturbation = {perturbation:?}  # amplitude of v_y = A sin(2 pi x)"
                ));
            }
            Problem::BrioWu {
                resolution,
                transverse_spacings,
                lattice: l,
                smoothing,
            } => {
                tube_keys(*resolution, *transverse_spacings, lattice(l))
                    .into_iter()
                    .for_each(&mut put);
                put(format!(
                    "smoothing = {smoothing:?}  # width of the smoothed jump, in left-side spacings"
                ));
            }
            Problem::AlfvenWave {
                cells_per_wavelength,
                transverse_cells,
                amplitude,
                pressure,
            } => {
                put(format!(
                    "cells_per_wavelength = {cells_per_wavelength}  # lattice cells per wavelength (box [0, 1] along x)"
                ));
                put(format!(
                    "transverse_cells = {transverse_cells}  # lattice cells across y and z"
                ));
                put(format!(
                    "amplitude = {amplitude:?}  # of B_perp and v_perp (B_parallel = 1)"
                ));
                put(format!(
                    "pressure = {pressure:?}  # gas pressure (beta = 2P)"
                ));
            }
            Problem::TensileTest {
                cells,
                beta,
                jitter,
                seed,
            } => {
                put(format!(
                    "cells = {cells}  # close-packed lattice cells per side of the unit box"
                ));
                put(format!(
                    "beta = {beta:?}  # plasma beta 2P/B^2 with B = (1, 0, 0)"
                ));
                put(format!(
                    "jitter = {jitter:?}  # position jitter, in spacings"
                ));
                put(format!("seed = {seed}  # seed of the jitter"));
            }
            Problem::OrszagTang { cells, layers } | Problem::MhdRotor { cells, layers } => {
                put(format!("cells = {cells}  # lattice cells along x and y"));
                put(format!(
                    "layers = {layers}  # lattice cells through the thin periodic slab"
                ));
            }
            Problem::FieldLoop {
                cells,
                layers,
                jitter,
            } => {
                put(format!(
                    "cells = {cells}  # close-packed cells along y (twice as many along x)"
                ));
                put(format!(
                    "layers = {layers}  # close-packed cells through the thin periodic slab"
                ));
                put(format!(
                    "jitter = {jitter:?}  # position jitter, in spacings"
                ));
            }
            Problem::Uniform {
                cells,
                density,
                velocity,
                internal_energy,
                lattice: l,
                magnetic_field,
            } => {
                put(format!(
                    "cells = {cells}  # lattice cells per axis in the unit box"
                ));
                put(format!("density = {density:?}"));
                put(format!("velocity = {}  # every particle", vec3(velocity)));
                put(format!(
                    "internal_energy = {internal_energy:?}  # specific u (adiabatic EOS only)"
                ));
                put(format!(
                    "lattice = {:?}  # cubic | close-packed",
                    lattice(l)
                ));
                put(format!(
                    "magnetic_field = {}  # uniform B (non-zero needs [mhd])",
                    vec3(magnetic_field)
                ));
            }
        }
        put(String::new());
        put("[physics]".into());
        put(format!(
            "kernel = {:?}  # cubic | quartic | quintic | wendland-c2 | wendland-c4 | wendland-c6",
            p.kernel.name()
        ));
        put(format!(
            "hfact = {:?}  # h = hfact (m/rho)^(1/3); the kernel's default",
            p.hfact()
        ));
        put(format!(
            "h_tolerance = {:?}  # relative tolerance of the h-rho iteration",
            p.h_tolerance
        ));
        put(match p.eos {
            EquationOfState::Adiabatic { gamma } => format!(
                "eos = {{ type = \"adiabatic\", gamma = {gamma:?} }}  # or {{ type = \"isothermal\", sound_speed = ... }}"
            ),
            EquationOfState::Isothermal { sound_speed } => format!(
                "eos = {{ type = \"isothermal\", sound_speed = {sound_speed:?} }}  # or {{ type = \"adiabatic\", gamma = ... }}"
            ),
        });
        put(match p.viscosity {
            ViscositySwitch::Constant { alpha } => format!(
                "viscosity = {{ type = \"constant\", alpha = {alpha:?} }}  # or morris-monaghan / cullen-dehnen with alpha_min, alpha_max"
            ),
            ViscositySwitch::MorrisMonaghan {
                alpha_min,
                alpha_max,
            } => format!(
                "viscosity = {{ type = \"morris-monaghan\", alpha_min = {alpha_min:?}, alpha_max = {alpha_max:?} }}"
            ),
            ViscositySwitch::CullenDehnen {
                alpha_min,
                alpha_max,
            } => format!(
                "viscosity = {{ type = \"cullen-dehnen\", alpha_min = {alpha_min:?}, alpha_max = {alpha_max:?} }}"
            ),
        });
        put(format!(
            "beta = {:?}  # quadratic artificial viscosity",
            p.beta
        ));
        put(format!(
            "signal_speed = {:?}  # phantom: alpha c + beta |v.r| | price2012: alpha (c + beta |v.r|)",
            if p.signal_speed == ViscositySignalSpeed::Phantom {
                "phantom"
            } else {
                "price2012"
            }
        ));
        put(format!(
            "conductivity = {:?}  # alpha_u of the artificial conductivity; 0 = off",
            p.conductivity().unwrap_or(0.0)
        ));
        put(format!(
            "timestep = {{ courant = {:?}, force = {:?} }}  # dt = min(C_cour h / v_sig, C_force sqrt(h/|a|))",
            p.timestep.courant, p.timestep.force
        ));
        put(format!(
            "loop = {:?}  # auto | two-pass | single-loop",
            match p.loop_form {
                LoopChoice::Auto => "auto",
                LoopChoice::TwoPass => "two-pass",
                LoopChoice::SingleLoop => "single-loop",
            }
        ));
        put(String::new());
        put("[run]".into());
        put(format!("end_time = {:?}", self.run.end_time));
        if let Some(dt) = self.run.max_dt {
            put(format!("max_dt = {dt:?}  # largest timestep"));
        } else {
            put("# max_dt = 0.01  # largest timestep (none by default)".into());
        }
        put(format!(
            "ev_every = {}  # a row of <name>.ev every this many steps",
            self.run.ev_every
        ));
        if let Some(dt) = self.run.snapshot_every {
            put(format!(
                "snapshot_every = {dt:?}  # an HDF5 snapshot <name>_NNNNN.h5 every this much time"
            ));
        } else {
            put("# snapshot_every = 0.05  # an HDF5 snapshot <name>_NNNNN.h5 every this much time (none by default)".into());
        }
        put(format!(
            "final_snapshot = {}  # a snapshot at end_time even without snapshot_every",
            self.run.final_snapshot
        ));
        put(format!(
            "progress_every = {:?}  # wall-clock seconds between progress lines when stderr is not a terminal",
            self.run.progress_every
        ));
        put(format!(
            "restart_every_minutes = {:?}  # a restart file <name>_restart_NNNNN.h5 every this much wall-clock time (last two kept)",
            self.run.restart_every_minutes
        ));
        put(format!(
            "snapshot_format = {:?}  # hdf5 (<name>_NNNNN.h5: yt, h5py) | phantom (<name>_NNNNN: splash, sarracen) | both",
            match self.run.snapshot_format {
                SnapshotFormat::Hdf5 => "hdf5",
                SnapshotFormat::Phantom => "phantom",
                SnapshotFormat::Both => "both",
            }
        ));
        put(format!(
            "compress = {}  # gzip the datasets of HDF5 snapshots",
            self.run.compress
        ));
        for section in [
            self.driving.as_ref().map(commented_section),
            self.external.as_ref().map(commented_section),
        ]
        .into_iter()
        .flatten()
        {
            put(String::new());
            put(section);
        }
        if let Some(m) = &self.mhd {
            put(String::new());
            put("[mhd]".into());
            put(format!(
                "tensile = {:?}  # phantom (f(beta) B div B/rho) | always | never | morris",
                match m.tensile {
                    TensileCorrection::Phantom => "phantom",
                    TensileCorrection::Always => "always",
                    TensileCorrection::Never => "never",
                    TensileCorrection::Morris => "morris",
                }
            ));
            put(match m.resistivity {
                Resistivity::None => {
                    "resistivity = { type = \"none\" }  # or constant (alpha) | tricco-price (alpha_max)".into()
                }
                Resistivity::Constant { alpha } => format!(
                    "resistivity = {{ type = \"constant\", alpha = {alpha:?} }}  # or none | tricco-price (alpha_max)"
                ),
                Resistivity::TriccoPrice { alpha_max } => format!(
                    "resistivity = {{ type = \"tricco-price\", alpha_max = {alpha_max:?} }}  # alpha_B = h |grad B|/|B|"
                ),
                Resistivity::SourceTerm {
                    alpha_min,
                    alpha_max,
                    decay,
                } => format!(
                    "resistivity = {{ type = \"source-term\", alpha_min = {alpha_min:?}, alpha_max = {alpha_max:?}, decay = {decay:?} }}  # evolved, source max(|curl B|, |div B|)/sqrt(rho)"
                ),
            });
            put(format!(
                "resistive_signal_speed = {:?}  # v-cross-r (|v_ab x r_ab|, PHANTOM) | alfven (Price 2012 Eq. 14)",
                match m.resistive_signal_speed {
                    ResistiveSignalSpeed::VCrossR => "v-cross-r",
                    ResistiveSignalSpeed::Alfven => "alfven",
                }
            ));
            put(format!(
                "divergence = {:?}  # none | source-term | resistivity | cleaning | cleaning-nonconjugate | euler-potentials",
                match m.divergence {
                    DivergenceControl::None => "none",
                    DivergenceControl::SourceTerm => "source-term",
                    DivergenceControl::Resistivity => "resistivity",
                    DivergenceControl::Cleaning => "cleaning",
                    DivergenceControl::CleaningNonconjugate => "cleaning-nonconjugate",
                    DivergenceControl::EulerPotentials => "euler-potentials",
                }
            ));
            put(format!(
                "cleaning = {{ sigma = {:?}, overclean = {:?} }}  # decay tau = h/(sigma c_h); c_h = overclean x fast speed",
                m.cleaning.sigma, m.cleaning.overclean
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_round_trip_through_the_commented_file() {
        for name in Scene::PRESETS {
            let scene = Scene::preset(name, None).unwrap();
            let text = scene.to_commented_toml();
            let back = Scene::parse(&text).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
            // hfact and conductivity are written resolved.
            let mut expected = scene.clone();
            expected.physics.hfact = Some(scene.physics.hfact());
            expected.physics.conductivity = Some(scene.physics.conductivity().unwrap_or(0.0));
            assert_eq!(back, expected, "{name}");
        }
    }

    fn error_of(text: &str) -> SceneError {
        Scene::parse(text).unwrap_err()
    }

    const SOD: &str = "name = \"sod\"\n[problem]\ntype = \"sod\"\nresolution = 64\n[physics]\neos = { type = \"adiabatic\", gamma = 1.4 }\n[run]\nend_time = 0.2\n";

    #[test]
    fn bad_scenes_name_the_key_and_line() {
        Scene::parse(SOD).unwrap();
        // Unknown key.
        let e = error_of(&SOD.replace("end_time", "end_tme"));
        assert!(
            e.to_string().contains("end_tme") && e.line == Some(8),
            "{e}"
        );
        // Wrong type.
        let e = error_of(&SOD.replace("resolution = 64", "resolution = \"many\""));
        assert_eq!(e.line, Some(4), "{e}");
        assert!(e.to_string().contains("resolution"), "{e}");
        // Impossible values.
        let e = error_of(&SOD.replace("gamma = 1.4", "gamma = -1.0"));
        assert_eq!(
            (e.key.as_str(), e.line),
            ("physics.eos.gamma", Some(6)),
            "{e}"
        );
        let e = error_of(&SOD.replace("[physics]\n", "[physics]\nhfact = 7.0\n"));
        assert_eq!((e.key.as_str(), e.line), ("physics.hfact", Some(6)), "{e}");
        let e = error_of(&SOD.replace("[run]\n", "[physics.timestep]\ncourant = 1.5\n[run]\n"));
        assert_eq!(e.key, "physics.timestep.courant", "{e}");
        assert_eq!(e.line, Some(8), "{e}");
        // Incompatible combinations.
        let e = error_of(&SOD.replace(
            "{ type = \"adiabatic\", gamma = 1.4 }",
            "{ type = \"isothermal\", sound_speed = 1.0 }",
        ));
        assert_eq!(e.key, "physics.eos", "{e}");
        let e = error_of(&SOD.replace("[physics]\n", "[physics]\nloop = \"single-loop\"\n"));
        assert_eq!((e.key.as_str(), e.line), ("physics.loop", Some(6)), "{e}");
        let e = error_of(&SOD.replace("[problem]", "[problem]\nunknown_option = 3"));
        assert!(e.to_string().contains("unknown_option"), "{e}");
        let e = error_of(&SOD.replace("type = \"sod\"", "type = \"sodd\""));
        assert!(e.to_string().contains("sodd"), "{e}");
    }

    #[test]
    fn euler_potentials_need_a_vector_potential_and_a_constant_alpha() {
        let with_mode = |scene: &Scene, extra: &str| {
            let text = scene.to_commented_toml().replace(
                "divergence = \"cleaning\"",
                "divergence = \"euler-potentials\"",
            );
            Scene::parse(&format!("{text}{extra}"))
        };
        let field_loop = Scene::preset("field-loop", Some(8)).unwrap();
        let parsed = with_mode(&field_loop, "").unwrap();
        let params = parsed.mhd.unwrap().euler_potentials().unwrap();
        assert_eq!(params.dissipation, 1.0);
        assert_eq!(
            parsed.mhd.unwrap().params().0.resistivity,
            Resistivity::None
        );
        let tube = Scene::preset("brio-wu", Some(16)).unwrap();
        let e = with_mode(&tube, "").unwrap_err();
        assert_eq!(e.key, "mhd.divergence", "{e}");
        let switched = field_loop
            .to_commented_toml()
            .replace(
                "divergence = \"cleaning\"",
                "divergence = \"euler-potentials\"",
            )
            .replace(
                "resistivity = { type = \"constant\", alpha = 1.0 }",
                "resistivity = { type = \"tricco-price\", alpha_max = 1.0 }",
            );
        let e = Scene::parse(&switched).unwrap_err();
        assert_eq!(e.key, "mhd.resistivity", "{e}");
    }
}
