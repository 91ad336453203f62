//! The physics a simulation evolves, chosen once when it is built.

use crate::EngineError;
use serde::{Deserialize, Serialize};
use sph_cleaning::{CleaningParams, EulerPotentialParams};
use sph_core::module::SceneSection;
use sph_driving::DrivingParams;
use sph_external::ExternalPotential;
use sph_hydro::density::{H_TOLERANCE_RANGE, HFACT_RANGE};
use sph_hydro::eos::EquationOfState;
use sph_hydro::force::ForceParams;
use sph_hydro::switches::ViscositySwitch;
use sph_hydro::timestep::TimestepFactors;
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
    /// any thread count up to 4 and differ at round-off level beyond. Needs
    /// nothing of a neighbour's density, so artificial conductivity (whose
    /// signal speed uses P_b) is not available.
    SingleLoop,
}

impl LoopForm {
    /// The faster form that the physics allows: the single loop, unless
    /// artificial conductivity or MHD is on (`needs_two_pass`: both use
    /// the neighbour's density or pressure, known only after a density pass).
    pub fn preferred(needs_two_pass: bool) -> Self {
        if needs_two_pass {
            LoopForm::TwoPass
        } else {
            LoopForm::SingleLoop
        }
    }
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
    /// Magnetohydrodynamics; `None` for hydrodynamics (no B array exists).
    pub mhd: Option<MhdParams>,
    /// Divergence cleaning (needs `mhd`); `None`: no psi array exists.
    pub cleaning: Option<CleaningParams>,
    /// Turbulence driving (needs a periodic box); `None`: no driving force.
    pub driving: Option<DrivingParams>,
    /// B from Euler potentials (needs `mhd`, excludes `cleaning`); `None`:
    /// B/rho is evolved by the induction equation.
    pub euler_potentials: Option<EulerPotentialParams>,
    /// A fixed external gravitational potential; `None`: none.
    pub external: Option<ExternalPotential>,
}

impl Physics {
    /// PHANTOM's defaults for the given kernel and equation of state:
    /// the kernel's hfact, tolh = 1e-4, alpha = 1, beta = 2, conductivity
    /// alpha_u = 1 when adiabatic, C_cour = 0.3, C_force = 0.25; and the
    /// faster loop form the physics allows ([`LoopForm::preferred`]).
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
            mhd: None,
            cleaning: None,
            driving: None,
            euler_potentials: None,
            external: None,
        }
    }

    /// Check every parameter; the error names the first bad one.
    pub fn validate(&self) -> Result<(), EngineError> {
        let invalid =
            |parameter, reason: String| Err(EngineError::InvalidParameter { parameter, reason });
        if !HFACT_RANGE.contains(&self.hfact) {
            return invalid("hfact", format!("{} is outside [0.8, 3.0]", self.hfact));
        }
        if !(self.h_tolerance > H_TOLERANCE_RANGE.0 && self.h_tolerance < H_TOLERANCE_RANGE.1) {
            return invalid(
                "h_tolerance",
                format!("{} is outside (0, 0.1)", self.h_tolerance),
            );
        }
        if let Some(reason) = self.eos.invalid_reason() {
            return invalid("eos", reason);
        }
        if let Some(reason) = self.viscosity.invalid_reason() {
            return invalid("viscosity", reason);
        }
        // The body-force modules check their own parameters.
        if let Some(driving) = &self.driving {
            driving
                .validate()
                .map_err(|e| EngineError::module(DrivingParams::SECTION, e))?;
        }
        if let Some(external) = &self.external {
            external
                .validate()
                .map_err(|e| EngineError::module(ExternalPotential::SECTION, e))?;
        }
        if !(self.force.beta.is_finite() && self.force.beta >= 0.0) {
            return invalid(
                "beta",
                format!("{} must be finite and non-negative", self.force.beta),
            );
        }
        if let Some(alpha_u) = self.force.conductivity {
            if !(alpha_u.is_finite() && alpha_u >= 0.0) {
                return invalid(
                    "conductivity",
                    format!("alpha_u = {alpha_u} must be finite and non-negative"),
                );
            }
            if !self.eos.evolves_energy() {
                return invalid(
                    "conductivity",
                    "artificial conductivity needs an energy equation; the isothermal EOS has none"
                        .into(),
                );
            }
            if self.loop_form == LoopForm::SingleLoop {
                return invalid(
                    "loop",
                    "the single-loop form cannot evaluate conductivity (its signal speed needs the \
                     neighbour's pressure before that is known); use loop = \"two-pass\" or turn \
                     conductivity off"
                        .into(),
                );
            }
        }
        if let Some(mhd) = &self.mhd {
            if let Some(reason) = mhd.resistivity.invalid_reason() {
                return invalid("resistivity", reason);
            }
            if self.loop_form == LoopForm::SingleLoop {
                return invalid(
                    "loop",
                    "MHD needs the two-pass form (the resistivity and the difference div B use the \
                     neighbour's B = rho B/rho, known only after the density pass); use loop = \
                     \"two-pass\""
                        .into(),
                );
            }
        }
        if let Some(cleaning) = &self.cleaning {
            if self.mhd.is_none() {
                return invalid(
                    "cleaning",
                    "divergence cleaning needs MHD (a magnetic field to clean)".into(),
                );
            }
            if let Some(reason) = cleaning.invalid_reason() {
                return invalid("cleaning", reason);
            }
        }
        if let Some(euler) = &self.euler_potentials {
            let Some(mhd) = &self.mhd else {
                return invalid(
                    "euler_potentials",
                    "Euler potentials need MHD (they define the magnetic field)".into(),
                );
            };
            if self.cleaning.is_some() {
                return invalid(
                    "euler_potentials",
                    "Euler potentials give a field without a divergence to clean; turn cleaning off"
                        .into(),
                );
            }
            if mhd.resistivity != sph_mhd::Resistivity::None {
                return invalid(
                    "euler_potentials",
                    "with Euler potentials the dissipation acts on the potentials \
                     (EulerPotentialParams::dissipation), not on B: set the MHD resistivity to none"
                        .into(),
                );
            }
            if let Some(reason) = euler.invalid_reason() {
                return invalid("euler_potentials", reason);
            }
        }
        if let Some(reason) = self.timestep.invalid_reason() {
            return invalid("timestep", reason);
        }
        Ok(())
    }
}
