//! The physics a simulation evolves, chosen once when it is built.

use crate::EngineError;
use serde::{Deserialize, Serialize};
use sph_cleaning::{CleaningParams, EulerPotentialParams};
use sph_core::MagneticVariable;
use sph_core::module::{ParamError, SceneSection, require_non_negative};
use sph_driving::DrivingParams;
use sph_external::ExternalPotential;
use sph_gravity::{GravityParams, SinkParams};
use sph_hydro::density::{H_TOLERANCE_RANGE, HFACT_RANGE};
use sph_hydro::eos::EquationOfState;
use sph_hydro::force::{ConductivitySignal, ForceParams};
use sph_hydro::switches::ViscositySwitch;
use sph_hydro::timestep::{CourantSignal, TimestepFactors};
use sph_kernels::KernelChoice;
use sph_mhd::MhdParams;

/// How the density and force sums are organised (Price 2012, §III.B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoopForm {
    /// A density pass, then a force pass; each particle sums its own terms
    /// (every pair is visited from both sides). Bit-identical for any thread
    /// count.
    #[default]
    TwoPass,
    /// The seed paper's single global loop: per cell, the density of a on the
    /// cached trial list, then a's half of each pair force kept and its
    /// reaction given to the neighbour. One neighbour search and one kernel
    /// evaluation per pair per step (about 1.5x faster than the two-pass
    /// form; `cargo xtask bench`). The reactions are summed in a fixed number
    /// of cell groups (4 up to 4 threads), so results are bit-identical for
    /// any thread count up to 4 and differ at round-off level beyond. Reads
    /// nothing of a neighbour's density, so artificial conductivity (whose
    /// signal speed uses P_b) is not available, and MHD only evolving B
    /// ([`Physics::single_loop_refusal`]).
    SingleLoop,
}

/// The loop form a scene asks for (`[physics] loop`): `auto` is resolved
/// against the physics by [`Physics::loop_form_for`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoopChoice {
    /// The faster form the physics allows: the single loop, unless
    /// [`Physics::single_loop_refusal`] or individual timesteps need the two
    /// passes.
    #[default]
    Auto,
    /// [`LoopForm::TwoPass`].
    TwoPass,
    /// [`LoopForm::SingleLoop`].
    SingleLoop,
}

impl LoopForm {
    /// The faster form that the physics allows: the single loop, unless
    /// `needs_two_pass` (a term that reads the neighbour's density or
    /// pressure, known only after a density pass).
    pub fn preferred(needs_two_pass: bool) -> Self {
        if needs_two_pass {
            LoopForm::TwoPass
        } else {
            LoopForm::SingleLoop
        }
    }
}

/// How a simulation chooses its steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Timesteps {
    /// Every particle takes the smallest step of all.
    Global,
    /// Each particle its own, in power-of-two bins below the block.
    Individual,
}

/// The timesteps a scene asks for (`[run] timesteps`), before
/// [`Physics::timesteps_for`] resolves `auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimestepChoice {
    /// Individual timesteps where the physics supports them, global ones
    /// otherwise ([`Physics::individual_refusal`]: the single loop asked
    /// for by name).
    #[default]
    Auto,
    /// [`Timesteps::Global`].
    Global,
    /// [`Timesteps::Individual`].
    Individual,
}

/// The magnetic variable a scene asks for (`[mhd] variable`), before
/// [`Physics::magnetic_variable_for`] resolves `auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MagneticVariableChoice {
    /// B where that lets the single loop evaluate the step (global
    /// timesteps and MHD terms it can split), B/rho otherwise, so a
    /// two-pass run keeps PHANTOM's variable.
    #[default]
    Auto,
    /// [`MagneticVariable::BOverRho`].
    BOverRho,
    /// [`MagneticVariable::Field`].
    B,
}

/// Everything that decides the equations a simulation solves.
#[derive(Debug, Clone, PartialEq)]
pub struct Physics {
    /// Smoothing kernel.
    pub kernel: KernelChoice,
    /// h = hfact (m/rho)^(1/3).
    pub hfact: f64,
    /// Relative tolerance of the h-rho iteration.
    pub h_tolerance: f64,
    /// Equation of state.
    pub eos: EquationOfState,
    /// Artificial viscosity alpha and its switch.
    pub viscosity: ViscositySwitch,
    /// beta, the signal-speed form and conductivity.
    pub force: ForceParams,
    /// Courant and force timestep factors.
    pub timestep: TimestepFactors,
    /// Two-pass or single-loop.
    pub loop_form: LoopForm,
    /// Global or individual timesteps (`[run] timesteps`).
    pub timesteps: Timesteps,
    /// Magnetohydrodynamics; `None` for hydrodynamics (no B array exists).
    pub mhd: Option<MhdParams>,
    /// Divergence cleaning (needs `mhd`); `None`: no psi array exists.
    pub cleaning: Option<CleaningParams>,
    /// Turbulence driving (needs a periodic box); `None`: no driving force.
    pub driving: Option<DrivingParams>,
    /// B from Euler potentials (needs `mhd`, excludes `cleaning`); `None`:
    /// B/rho or B is evolved by the induction equation.
    pub euler_potentials: Option<EulerPotentialParams>,
    /// A fixed external gravitational potential; `None`: none.
    pub external: Option<ExternalPotential>,
    /// Self-gravity (sph-gravity: kernel-softened, by a tree; needs an open
    /// domain); `None`: none.
    pub gravity: Option<GravityParams>,
    /// Sink particles (Bate, Bonnell & Price 1995: created above a density
    /// threshold, accreting bound gas inside r_acc, felt by the gas through
    /// softened gravity; needs an open domain); `None`: no sinks exist.
    pub sinks: Option<SinkParams>,
}

impl Physics {
    /// PHANTOM's defaults for the given kernel and equation of state:
    /// the kernel's hfact, tolh = 1e-4, alpha = 1, beta = 2, conductivity
    /// alpha_u = 1 when adiabatic, C_cour = 0.3, C_force = 0.25; the
    /// faster loop form the physics allows ([`LoopForm::preferred`]); and
    /// global timesteps, the form a library caller (and every test built
    /// on it) reproduces exactly. A scene's `auto` picks individual ones
    /// where the modules allow ([`Physics::timesteps_for`]).
    pub fn new(kernel: KernelChoice, eos: EquationOfState) -> Self {
        Self {
            kernel,
            hfact: kernel.default_hfact(),
            h_tolerance: 1e-4,
            eos,
            viscosity: ViscositySwitch::default(),
            force: ForceParams {
                conductivity: eos.evolves_energy().then_some(1.0),
                ..ForceParams::default()
            },
            timestep: TimestepFactors::default(),
            loop_form: LoopForm::preferred(eos.evolves_energy()),
            timesteps: Timesteps::Global,
            mhd: None,
            cleaning: None,
            driving: None,
            euler_potentials: None,
            external: None,
            gravity: None,
            sinks: None,
        }
    }

    /// The force pass's parameters as the physics runs them: `force`, with
    /// the conductivity's signal speed |v_ab . r_hat| under self-gravity
    /// (Price et al. 2018 §2.2.8, as PHANTOM: a star in hydrostatic
    /// equilibrium must not conduct down its own pressure gradient) and
    /// the pressure jump otherwise.
    pub fn force_params(&self) -> ForceParams {
        ForceParams {
            conductivity_signal: if self.gravity.is_some() {
                ConductivitySignal::Velocity
            } else {
                ConductivitySignal::PressureJump
            },
            ..self.force
        }
    }

    /// The Courant signal speed, `auto` resolved: PHANTOM's pair form with
    /// individual timesteps, a particle's own with global ones (the global
    /// form's default is kept so that its results stay as they were
    /// measured; `pair` matches PHANTOM's steps there too).
    pub fn courant_signal(&self) -> CourantSignal {
        match (self.timestep.signal, self.timesteps) {
            (CourantSignal::Auto, Timesteps::Individual) => CourantSignal::Pair,
            (CourantSignal::Auto, Timesteps::Global) => CourantSignal::Own,
            (chosen, _) => chosen,
        }
    }

    /// The timesteps `choice` asks for, `auto` resolved: individual where
    /// this physics, with the loop form `loop_choice` then resolves to,
    /// supports them (no [`Physics::individual_refusal`]), global
    /// otherwise.
    pub fn timesteps_for(&self, choice: TimestepChoice, loop_choice: LoopChoice) -> Timesteps {
        match choice {
            TimestepChoice::Global => Timesteps::Global,
            TimestepChoice::Individual => Timesteps::Individual,
            TimestepChoice::Auto => {
                let individual = Physics {
                    timesteps: Timesteps::Individual,
                    ..self.clone()
                };
                let loop_form = individual.loop_form_for(loop_choice);
                match individual.individual_refusal(loop_form) {
                    None => Timesteps::Individual,
                    Some(_) => Timesteps::Global,
                }
            }
        }
    }

    /// What keeps this physics from individual timesteps with `loop_form`,
    /// as the error that names the key at fault; `None` where every module
    /// supports them. The one place the rule is written: `validate`
    /// refuses an explicit choice with it, and `auto` falls back to global
    /// steps on it.
    pub fn individual_refusal(&self, loop_form: LoopForm) -> Option<ParamError> {
        if loop_form == LoopForm::SingleLoop {
            return Some(ParamError::new(
                "physics.loop",
                "individual timesteps (run.timesteps) evaluate the active particles only, \
                 which the single loop cannot; use \"two-pass\" or \"auto\"",
            ));
        }
        None
    }

    /// What keeps this physics from running over several ranks, as the
    /// error that names the key at fault; `None` where every module it
    /// composes runs distributed (docs/parallel.md). The one place the
    /// rule is written: the distributed constructors refuse with it, and
    /// a driver resolves `auto` choices away from it.
    pub fn distributed_refusal(&self) -> Option<ParamError> {
        let refuse = |key: &str, why: &str| Some(ParamError::new(key, why));
        if self.loop_form == LoopForm::SingleLoop {
            return refuse(
                "physics.loop",
                "the single loop gives each pair's reaction to the neighbour, which on \
                 another rank would have to be sent back: use \"two-pass\" over ranks",
            );
        }
        if self.timesteps == Timesteps::Individual {
            return refuse(
                "run.timesteps",
                "individual timesteps over ranks are not implemented (the active \
                 particles' halo): use \"global\"",
            );
        }
        if self.gravity.is_some() {
            return refuse(
                "gravity",
                "self-gravity over ranks needs a distributed tree (not implemented)",
            );
        }
        if self.sinks.is_some() {
            return refuse("sinks", "sink particles over ranks are not implemented");
        }
        if self.euler_potentials.is_some() {
            return refuse(
                "euler_potentials",
                "Euler potentials over ranks are not implemented",
            );
        }
        None
    }

    /// The loop form `choice` asks for, `auto` resolved to the faster form
    /// this physics allows.
    pub fn loop_form_for(&self, choice: LoopChoice) -> LoopForm {
        match choice {
            LoopChoice::Auto => LoopForm::preferred(
                self.single_loop_refusal().is_some() || self.timesteps == Timesteps::Individual,
            ),
            LoopChoice::TwoPass => LoopForm::TwoPass,
            LoopChoice::SingleLoop => LoopForm::SingleLoop,
        }
    }

    /// The magnetic variable `choice` asks for, `auto` resolved: B where
    /// the loop form `loop_choice` then resolves to the single loop, B/rho
    /// otherwise (the timesteps must be resolved first).
    pub fn magnetic_variable_for(
        &self,
        choice: MagneticVariableChoice,
        loop_choice: LoopChoice,
    ) -> MagneticVariable {
        match choice {
            MagneticVariableChoice::BOverRho => MagneticVariable::BOverRho,
            MagneticVariableChoice::B => MagneticVariable::Field,
            MagneticVariableChoice::Auto => {
                let with_field = Physics {
                    mhd: self.mhd.map(|m| MhdParams {
                        variable: MagneticVariable::Field,
                        ..m
                    }),
                    ..self.clone()
                };
                match with_field.loop_form_for(loop_choice) {
                    LoopForm::SingleLoop => MagneticVariable::Field,
                    LoopForm::TwoPass => MagneticVariable::BOverRho,
                }
            }
        }
    }

    /// What keeps the single loop from evaluating these terms, as the
    /// error that names the key at fault; `None` where it can. The single
    /// loop gives each pair term that carries a's kernel gradient over
    /// Omega_a rho_a^2 to a, and its reaction to b, before b's density is
    /// known: every such term may read of b only what is known at the
    /// start of the step. The one place the rule is written: `validate`
    /// refuses an explicit single loop with it, `auto` picks two passes on
    /// it. (Individual timesteps and the pair Courant signal are refused
    /// on their own keys.)
    pub fn single_loop_refusal(&self) -> Option<ParamError> {
        let refuse = |key: &str, reason: &str| Some(ParamError::new(key, reason));
        if self.force.conductivity.is_some() {
            return refuse(
                "physics.loop",
                "\"single-loop\" cannot evaluate artificial conductivity (its signal speed \
                 needs the neighbour's pressure before that is known); use \"two-pass\" or \
                 \"auto\", or set physics.conductivity = 0",
            );
        }
        if self.gravity.is_some() {
            return refuse(
                "physics.loop",
                "\"single-loop\" cannot evaluate self-gravity (the grad-h term's zeta of every \
                 neighbour comes from the density pass before the forces); use \"two-pass\" or \
                 \"auto\"",
            );
        }
        let Some(mhd) = &self.mhd else {
            return None;
        };
        if mhd.variable == MagneticVariable::BOverRho {
            return refuse(
                "mhd.variable",
                "evolving B/rho, the single loop would need the neighbour's B = rho B/rho \
                 before its density is known; evolve B (\"b\" or \"auto\") or use \
                 physics.loop = \"two-pass\"",
            );
        }
        if mhd.tensile == sph_mhd::TensileCorrection::Morris {
            return refuse(
                "mhd.tensile",
                "the single loop does not split Morris's force; use \"phantom\", \"always\" or \
                 \"never\", or physics.loop = \"two-pass\"",
            );
        }
        if mhd.resistivity != sph_mhd::Resistivity::None
            && mhd.resistive_signal_speed == sph_mhd::ResistiveSignalSpeed::Alfven
        {
            return refuse(
                "mhd.resistive_signal_speed",
                "the Alfven signal speed needs the neighbour's density before the single loop \
                 knows it; use \"v-cross-r\" or physics.loop = \"two-pass\"",
            );
        }
        if self
            .cleaning
            .is_some_and(|c| c.conjugacy == sph_cleaning::Conjugacy::Difference)
        {
            return refuse(
                "mhd.divergence",
                "the difference gradient of psi needs the neighbour's cleaning speed (its \
                 density) before the single loop knows it; use \"cleaning\" or \
                 physics.loop = \"two-pass\"",
            );
        }
        if self.euler_potentials.is_some() {
            return refuse(
                "mhd.divergence",
                "Euler potentials derive B from their gradients, which need every neighbour's \
                 density; use physics.loop = \"two-pass\" or \"auto\"",
            );
        }
        None
    }

    /// Check every parameter and every combination; the error names the
    /// first key at fault as a scene spells it (`physics.eos.gamma`,
    /// `mhd.cleaning.sigma`), so a scene reports it at its line. This is
    /// the one place these rules are written: the scene reader calls it.
    pub fn validate(&self) -> Result<(), EngineError> {
        self.check().map_err(EngineError::Module)
    }

    fn check(&self) -> Result<(), ParamError> {
        let fail = |key: &str, reason: &str| Err(ParamError::new(key, reason));
        if !HFACT_RANGE.contains(&self.hfact) {
            return fail(
                "physics.hfact",
                &format!("{} is outside [0.8, 3.0]", self.hfact),
            );
        }
        let (lo, hi) = H_TOLERANCE_RANGE;
        if !(self.h_tolerance > lo && self.h_tolerance < hi) {
            return fail(
                "physics.h_tolerance",
                &format!("{} is outside ({lo}, {hi})", self.h_tolerance),
            );
        }
        let section = |prefix: &'static str| move |e: ParamError| e.in_section(prefix);
        self.eos.validate().map_err(section("physics.eos"))?;
        self.viscosity
            .validate()
            .map_err(section("physics.viscosity"))?;
        require_non_negative("physics.beta", self.force.beta)?;
        if let Some(alpha_u) = self.force.conductivity {
            require_non_negative("physics.conductivity", alpha_u)?;
            if !self.eos.evolves_energy() {
                return fail(
                    "physics.conductivity",
                    "an isothermal gas has no energy equation to conduct; set it to 0",
                );
            }
        }
        self.timestep
            .validate()
            .map_err(section("physics.timestep"))?;
        // Before the signal speed: with individual steps `auto` picks
        // `pair`, which the single loop would refuse, but the cause is the
        // single loop with individual steps.
        if self.timesteps == Timesteps::Individual
            && let Some(refusal) = self.individual_refusal(self.loop_form)
        {
            return Err(refusal);
        }
        if self.courant_signal() == CourantSignal::Pair && self.loop_form == LoopForm::SingleLoop {
            return fail(
                "physics.timestep.signal",
                "\"pair\" needs the neighbour's sound speed before the single loop knows it; \
                 use \"own\" or the two-pass form",
            );
        }
        if let Some(mhd) = &self.mhd {
            mhd.resistivity
                .validate()
                .map_err(section("mhd.resistivity"))?;
        }
        if self.loop_form == LoopForm::SingleLoop
            && let Some(refusal) = self.single_loop_refusal()
        {
            return Err(refusal);
        }
        if let Some(cleaning) = &self.cleaning {
            if self.mhd.is_none() {
                return fail(
                    "mhd.divergence",
                    "divergence cleaning needs MHD (a magnetic field to clean)",
                );
            }
            cleaning.validate().map_err(section("mhd.cleaning"))?;
        }
        if let Some(euler) = &self.euler_potentials {
            let Some(mhd) = &self.mhd else {
                return fail(
                    "mhd.divergence",
                    "Euler potentials need MHD (they define the magnetic field)",
                );
            };
            if self.cleaning.is_some() {
                return fail(
                    "mhd.divergence",
                    "Euler potentials give a field without a divergence to clean; turn cleaning off",
                );
            }
            if mhd.resistivity != sph_mhd::Resistivity::None {
                return fail(
                    "mhd.resistivity",
                    "with Euler potentials the dissipation acts on the potentials \
                     (EulerPotentialParams::dissipation), not on B: set the MHD resistivity to none",
                );
            }
            euler.validate().map_err(section("mhd.euler_potentials"))?;
        }
        // The body-force modules check their own sections.
        if let Some(driving) = &self.driving {
            driving
                .validate()
                .map_err(section(DrivingParams::SECTION))?;
        }
        if let Some(external) = &self.external {
            external
                .validate()
                .map_err(section(ExternalPotential::SECTION))?;
        }
        if let Some(gravity) = &self.gravity {
            gravity
                .validate()
                .map_err(section(GravityParams::SECTION))?;
        }
        if let Some(sinks) = &self.sinks {
            sinks.validate().map_err(section(SinkParams::SECTION))?;
        }
        Ok(())
    }
}
