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

mod commented;
mod locate;
mod presets;
mod sections;
#[cfg(test)]
mod tests;
mod units;
pub use units::{Measure, UnitsSection};

pub use locate::line_of;
pub use sections::{DivergenceControl, MhdSection, PhysicsSection, RunSection, SnapshotFormat};
pub use sph_setup::{Problem, SideState};

use serde::{Deserialize, Serialize};
use sph_engine::{EngineError, Physics};
use sph_hydro::eos::EquationOfState;
use sph_mhd::{MhdParams, Resistivity};
use sph_setup::{SetupError, SetupPhysics};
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
    /// Self-gravity (sph-gravity: kernel-softened with softening length h
    /// and its grad-h term, summed by an octree; open boundaries only);
    /// absent: none.
    #[serde(default)]
    pub gravity: Option<sph_gravity::GravityParams>,
    /// Sink particles (sph-gravity: created from gas above a density
    /// threshold, accreting the bound gas inside their radius; open
    /// boundaries only); absent: none.
    #[serde(default)]
    pub sinks: Option<sph_gravity::SinkParams>,
    /// The physical size of the code units (length and mass; G = 1);
    /// absent: dimensionless (every unit 1).
    #[serde(default)]
    pub units: Option<UnitsSection>,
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
            if let (Some(span), Some(value)) = (e.span(), locate::offending_value(e.message())) {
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
                        locate::holds_value(v.split('#').next().unwrap_or(""), &value)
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
            line: locate::line_of(source, &key),
            key,
            message,
        })?;
        Ok(scene)
    }

    /// Check every value and every combination; the error is (dotted key,
    /// message). Each rule is written once, by the part it belongs to: the
    /// problem's builder (`sph_setup::Problem::validate`), the physics
    /// (`Physics::validate`, which calls each module's own), the `[mhd]`
    /// keys whatever the mode uses (`MhdSection::validate`), the run
    /// section; what is written here is only how the sections fit together.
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
        let problem = self.problem.type_name();
        if self.problem.needs_energy_equation() && !self.physics.eos.evolves_energy() {
            return fail(
                "physics.eos",
                format!(
                    "problem `{problem}` is set up by pressures and needs type = \"adiabatic\""
                ),
            );
        }
        if let Some(units) = &self.units {
            units.code_units()?;
        }
        if self.problem.magnetised() && self.mhd.is_none() {
            return fail(
                "problem.type",
                format!(
                    "problem `{problem}` sets a magnetic field; add an [mhd] section (`[mhd]` alone takes PHANTOM's defaults)"
                ),
            );
        }
        if self.driving.is_some() && !matches!(self.problem, Problem::Uniform { .. }) {
            return fail(
                "driving",
                format!("driving needs a periodic box: use problem `uniform`, not `{problem}`"),
            );
        }
        if let Some(m) = &self.mhd {
            m.validate()
                .map_err(|e| (format!("mhd.{}", e.key), e.reason))?;
        }
        if let Some(m) = self
            .mhd
            .filter(|m| m.divergence == DivergenceControl::EulerPotentials)
        {
            if self.problem.planar_potential().is_none() {
                return fail(
                    "mhd.divergence",
                    format!(
                        "`euler-potentials` needs a problem that defines a planar vector potential \
                         (orszag-tang, field-loop, mhd-rotor), not `{problem}`"
                    ),
                );
            }
            // The scene's own mapping: a constant alpha dissipates the potentials.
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
        self.run
            .validate()
            .map_err(|e| (format!("run.{}", e.key), e.reason))?;
        match self.physics().validate() {
            Err(EngineError::Module(e)) => return Err((e.key, e.reason)),
            Err(other) => return fail("physics", other.to_string()),
            Ok(()) => {}
        }
        // The problem last: its builder also guards the physics it is given
        // (gamma, hfact), whose own rules are reported first, above.
        self.problem.validate(&self.setup_physics()).map_err(
            |SetupError::InvalidParameter { parameter, reason }| {
                let key = SetupPhysics::scene_key(parameter)
                    .map_or_else(|| format!("problem.{parameter}"), str::to_string);
                (key, reason)
            },
        )
    }

    /// What the problem's set-up takes from the physics and the run.
    pub fn setup_physics(&self) -> SetupPhysics {
        let p = &self.physics;
        SetupPhysics {
            kernel: p.kernel,
            hfact: p.hfact(),
            gamma: match p.eos {
                EquationOfState::Adiabatic { gamma } => gamma,
                EquationOfState::Isothermal { .. } | EquationOfState::Barotropic { .. } => 1.0,
            },
            evolves_energy: p.eos.evolves_energy(),
            duration: self.run.end_time,
        }
    }

    /// The code units' physical size: `[units]`, or every unit 1.
    pub fn code_units(&self) -> sph_core::units::CodeUnits {
        self.units
            .as_ref()
            .and_then(|u| u.code_units().ok())
            .unwrap_or_default()
    }

    /// The physics the scene names, as the engine runs it (not yet
    /// validated: [`Scene::validate`] does that through
    /// `Physics::validate`).
    pub fn physics(&self) -> Physics {
        let p = &self.physics;
        let mut physics = Physics::new(p.kernel, p.eos);
        physics.hfact = p.hfact();
        physics.h_tolerance = p.h_tolerance;
        physics.viscosity = p.viscosity;
        physics.force.beta = p.beta;
        physics.force.signal_speed = p.signal_speed;
        physics.force.conductivity = p.conductivity();
        physics.timestep = p.timestep;
        if let Some(section) = &self.mhd {
            let (mhd, cleaning) = section.params();
            physics.mhd = Some(mhd);
            physics.cleaning = cleaning;
            physics.euler_potentials = section.euler_potentials().map(|mut e| {
                if let Some(potential) = self.problem.planar_potential() {
                    e.background[0] = potential.background;
                }
                e
            });
        }
        physics.driving = self.driving;
        physics.external = self.external;
        physics.gravity = self.gravity;
        physics.sinks = self.sinks;
        physics.timesteps = physics.timesteps_for(self.run.timesteps, p.loop_form);
        if let (Some(mhd), Some(section)) = (physics.mhd, &self.mhd) {
            let variable = physics.magnetic_variable_for(section.variable, p.loop_form);
            physics.mhd = Some(MhdParams { variable, ..mhd });
        }
        physics.loop_form = physics.loop_form_for(p.loop_form);
        physics
    }
}
