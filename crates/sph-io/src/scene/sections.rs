//! The scene's own sections: `[physics]` (the equations and their
//! numerical parameters), `[mhd]` (the MHD terms and the divergence
//! control) and `[run]` (end time and output). Each owns its keys'
//! defaults and one-line docs; their rules are checked where they are
//! defined: the physics crates' parameter types and `Physics::validate`
//! for `[physics]` and `[mhd]`, [`RunSection::validate`] for `[run]`.

use serde::{Deserialize, Serialize};
use sph_cleaning::{CleaningParams, Conjugacy, EulerPotentialParams};
use sph_core::module::{ParamError, require_positive};
use sph_engine::{LoopChoice, MagneticVariableChoice, TimestepChoice};
use sph_hydro::eos::EquationOfState;
use sph_hydro::force::ViscositySignalSpeed;
use sph_hydro::switches::ViscositySwitch;
use sph_hydro::timestep::TimestepFactors;
use sph_kernels::KernelChoice;
use sph_mhd::{MagneticVariable, MhdParams, ResistiveSignalSpeed, Resistivity, TensileCorrection};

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
    /// The evolved variable: auto | b-over-rho | b.
    #[serde(default)]
    pub variable: MagneticVariableChoice,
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
    /// Check every key of the section, used by the divergence mode or not
    /// (a key `setup` writes back must be valid): the resistivity's and the
    /// cleaning's own rules, named below `mhd`.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.resistivity
            .validate()
            .map_err(|e| e.in_section("resistivity"))?;
        self.cleaning
            .validate()
            .map_err(|e| e.in_section("cleaning"))
    }

    /// The one-line doc of each key.
    pub const KEY_DOCS: &'static [(&'static str, &'static str)] = &[
        (
            "tensile",
            "phantom (f(beta) B div B/rho) | always | never | morris",
        ),
        (
            "resistivity",
            "none | constant (alpha) | tricco-price (alpha_max: alpha_B = h |grad B|/|B|) | source-term (alpha_min, alpha_max, decay)",
        ),
        (
            "resistive_signal_speed",
            "v-cross-r (|v_ab x r_ab|, PHANTOM) | alfven (Price 2012 Eq. 14)",
        ),
        (
            "divergence",
            "none | source-term | resistivity | cleaning | cleaning-nonconjugate | euler-potentials",
        ),
        (
            "cleaning",
            "decay tau = h/(sigma c_h); c_h = overclean x fast speed",
        ),
        (
            "variable",
            "auto (B where the single loop then runs, else B/rho) | b-over-rho (PHANTOM's) | b (Price 2012 Eq. 4)",
        ),
    ];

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
        // The variable is resolved against the whole physics
        // (`Physics::magnetic_variable_for`); B/rho until then.
        let mhd = MhdParams {
            variable: MagneticVariable::BOverRho,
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

    /// alpha_u, resolved: 0 is off, absent is 1 with an energy equation
    /// and off without; any other value is passed on for
    /// `Physics::validate` to judge.
    pub fn conductivity(&self) -> Option<f64> {
        match self.conductivity {
            Some(0.0) => None,
            Some(alpha_u) => Some(alpha_u),
            None => self.eos.evolves_energy().then_some(1.0),
        }
    }

    /// The one-line doc of each key.
    pub const KEY_DOCS: &'static [(&'static str, &'static str)] = &[
        (
            "kernel",
            "cubic | quartic | quintic | wendland-c2 | wendland-c4 | wendland-c6",
        ),
        (
            "hfact",
            "h = hfact (m/rho)^(1/3); default: the kernel's (PHANTOM's) value",
        ),
        (
            "h_tolerance",
            "relative tolerance of the h-rho iteration (PHANTOM's tolh)",
        ),
        (
            "eos",
            "{ type = \"adiabatic\", gamma } | { type = \"isothermal\", sound_speed } | { type = \"barotropic\", sound_speed, critical_densities = [r1, r2, r3], gammas = [g1, g2, g3], optional warm_medium = { sound_speed, density, transition } } (PHANTOM's ieos 8, code units)",
        ),
        (
            "viscosity",
            "{ type = \"constant\", alpha } | morris-monaghan / cullen-dehnen with alpha_min, alpha_max",
        ),
        ("beta", "quadratic artificial viscosity"),
        (
            "signal_speed",
            "phantom: alpha c + beta |v.r| | price2012: alpha (c + beta |v.r|)",
        ),
        (
            "conductivity",
            "alpha_u of the artificial conductivity; 0 = off (default 1 when adiabatic, 0 when isothermal)",
        ),
        (
            "timestep",
            "dt = min(courant h / v_sig, force sqrt(h/|a|), diffusion / lambda); v_sig from signal = own (c_a) | pair (max(c_a, c_b), PHANTOM's) | auto (pair with individual timesteps); lambda the artificial resistivity's explicit rate (diffusion = 0: no such limit, PHANTOM's)",
        ),
        (
            "loop",
            "auto (the faster form the physics allows) | two-pass | single-loop",
        ),
    ];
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
    /// Individual steps (power-of-two bins below max_dt, PHANTOM's) or
    /// global ones (every particle the smallest); by default individual
    /// where the physics supports them (`TimestepChoice::Auto`).
    #[serde(default)]
    pub timesteps: TimestepChoice,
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

impl RunSection {
    /// The one-line doc of each key.
    pub const KEY_DOCS: &'static [(&'static str, &'static str)] = &[
        ("end_time", "simulation end time"),
        (
            "max_dt",
            "largest timestep (PHANTOM's dtmax); none by default",
        ),
        (
            "timesteps",
            "auto (individual where the physics supports them: not with loop = \"single-loop\") | individual (power-of-two bins below max_dt; two-pass loop) | global (every particle the smallest step)",
        ),
        ("ev_every", "a row of <name>.ev every this many steps"),
        (
            "snapshot_every",
            "a snapshot <name>_NNNNN every this much time; none by default",
        ),
        (
            "final_snapshot",
            "a snapshot at end_time even without snapshot_every",
        ),
        (
            "progress_every",
            "wall-clock seconds between progress lines when stderr is not a terminal",
        ),
        (
            "restart_every_minutes",
            "a restart file <name>_restart_NNNNN.h5 every this much wall-clock time (last two kept)",
        ),
        (
            "snapshot_format",
            "hdf5 (<name>_NNNNN.h5: yt, h5py) | phantom (<name>_NNNNN: splash, sarracen) | both",
        ),
        ("compress", "gzip the datasets of HDF5 snapshots"),
    ];

    /// Values to uncomment for the keys unset by default.
    pub const UNSET_EXAMPLES: &'static [(&'static str, &'static str)] =
        &[("max_dt", "0.01"), ("snapshot_every", "0.05")];

    /// Check the section; the error names the key at fault.
    pub fn validate(&self) -> Result<(), ParamError> {
        require_positive("end_time", self.end_time)?;
        if let Some(dt) = self.max_dt {
            require_positive("max_dt", dt)?;
        }
        if self.ev_every == 0 {
            return Err(ParamError::new("ev_every", "must be at least 1"));
        }
        if let Some(dt) = self.snapshot_every {
            require_positive("snapshot_every", dt)?;
        }
        require_positive("progress_every", self.progress_every)?;
        require_positive("restart_every_minutes", self.restart_every_minutes)
    }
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
pub(super) fn default_restart_minutes() -> f64 {
    30.0
}

fn yes() -> bool {
    true
}

/// A batch job's log shows a progress line every half minute.
pub(super) fn default_progress_every() -> f64 {
    30.0
}
