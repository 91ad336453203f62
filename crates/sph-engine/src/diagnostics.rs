//! Global diagnostics: energies, momenta, switch statistics.

use sph_cleaning::CleaningDiagnostics;
use sph_core::Vec3;
use sph_core::module::EvColumns;
use sph_mhd::diagnostics::MagneticDiagnostics;

/// Conserved quantities and statistics after a step, summed serially in
/// particle order so that they are identical for any thread count.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Diagnostics {
    /// Simulation time.
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// The timestep just taken (0 before the first).
    pub dt: f64,
    /// sum 1/2 m v^2.
    pub kinetic_energy: f64,
    /// sum m u (zero for an isothermal gas, which has no energy equation).
    pub thermal_energy: f64,
    /// kinetic + thermal (+ external potential + self-gravity + magnetic).
    pub total_energy: f64,
    /// sum m Phi in the body forces' potentials (an external potential),
    /// when the physics has one; part of the total energy.
    pub potential_energy: Option<f64>,
    /// Self-gravity's potential energy 1/2 sum m Phi (Price & Monaghan
    /// 2007, the kernel self-energies included), with self-gravity, plus
    /// the sinks' (gas-sink sum m Phi_sink and sink-sink), with sinks;
    /// part of the total energy.
    pub gravitational_energy: Option<f64>,
    /// sum m v (sinks included).
    pub linear_momentum: Vec3,
    /// sum m x cross v about the origin, sinks' spins included (not
    /// conserved in periodic boxes).
    pub angular_momentum: Vec3,
    /// Largest artificial-viscosity alpha.
    pub alpha_max: f64,
    /// Mean alpha.
    pub alpha_mean: f64,
    /// Mean density evaluations per particle in the last h solve.
    pub h_evaluations_mean: f64,
    /// Largest number of density evaluations for one particle.
    pub h_evaluations_max: u32,
    /// Mean neighbours per particle (self included).
    pub neighbours_mean: f64,
    /// Largest density.
    pub density_max: f64,
    /// The MHD module's: magnetic energy (part of the total energy) and
    /// the divergence error, when the physics has MHD.
    pub magnetic: Option<MagneticDiagnostics>,
    /// The cleaning module's: the psi energy (not in the total energy, as
    /// in PHANTOM), when the physics cleans.
    pub cleaning: Option<CleaningDiagnostics>,
    /// With individual timesteps: the particle updates and the deepest
    /// occupied bin.
    pub timesteps: Option<TimestepDiagnostics>,
    /// The SPH forces' net impulse (always, from a simulation; `None` in a
    /// default record).
    pub impulse: Option<ImpulseDiagnostics>,
    /// The sinks' count and mass, with `[sinks]` (their kinetic energy,
    /// momenta and potential energy are in the totals above).
    pub sinks: Option<SinkDiagnostics>,
}

/// The sink particles' `.ev` columns.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SinkDiagnostics {
    /// Sinks present.
    pub count: usize,
    /// Their total mass.
    pub mass: f64,
}

impl EvColumns for SinkDiagnostics {
    fn ev_columns(&self) -> Vec<(&'static str, f64)> {
        vec![("nsink", self.count as f64), ("msink", self.mass)]
    }
}

/// The individual timesteps' `.ev` columns.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimestepDiagnostics {
    /// Particle updates (the active particles of every substep) since the
    /// simulation was created or resumed ([`crate::Simulation::particle_updates`]):
    /// rows are written only where the bins synchronise, where the last
    /// substep's count would always be every particle.
    pub updates: u64,
    /// The deepest occupied bin (steps of `block / 2^bin`).
    pub deepest_bin: u8,
}

impl EvColumns for TimestepDiagnostics {
    fn ev_columns(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("updates", self.updates as f64),
            ("bin_max", f64::from(self.deepest_bin)),
        ]
    }
}

/// The momentum budget's `.ev` columns: what the SPH forces' kicks gave.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImpulseDiagnostics {
    /// The net impulse sum m dt a_SPH of the SPH (hydro and MHD) forces'
    /// kicks since the simulation was created or resumed
    /// ([`crate::Simulation::sph_impulse`], summed over ranks): the share
    /// of the momentum error that is not gravity's or a body force's. The
    /// pair forces cancel, so it is what is not pairwise: the tensile
    /// correction with MHD (Price 2012 Sec. II-C), and with individual
    /// steps the pairs' halves taken at different times.
    pub sph_impulse: Vec3,
}

impl EvColumns for ImpulseDiagnostics {
    fn ev_columns(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("dpx_sph", self.sph_impulse.x),
            ("dpy_sph", self.sph_impulse.y),
            ("dpz_sph", self.sph_impulse.z),
        ]
    }
}

impl Diagnostics {
    /// Column names of the `.ev` time series, in [`Diagnostics::columns`] order.
    pub const COLUMN_NAMES: [&'static str; 17] = [
        "time",
        "step",
        "dt",
        "ekin",
        "etherm",
        "etot",
        "px",
        "py",
        "pz",
        "Lx",
        "Ly",
        "Lz",
        "alphamax",
        "alphamean",
        "h_evals_mean",
        "h_evals_max",
        "rhomax",
    ];

    /// The modules' columns, after the hydrodynamic ones, in composition
    /// order: the body forces' potential energy `epot`, self-gravity's
    /// `egrav`, then each pair module's own ([`EvColumns`]).
    fn module_columns(&self) -> Vec<(&'static str, f64)> {
        let mut columns: Vec<(&'static str, f64)> = self
            .potential_energy
            .map(|w| ("epot", w))
            .into_iter()
            .chain(self.gravitational_energy.map(|w| ("egrav", w)))
            .collect();
        let modules: [Option<&dyn EvColumns>; 5] = [
            self.magnetic.as_ref().map(|m| m as &dyn EvColumns),
            self.cleaning.as_ref().map(|c| c as &dyn EvColumns),
            self.timesteps.as_ref().map(|t| t as &dyn EvColumns),
            self.impulse.as_ref().map(|i| i as &dyn EvColumns),
            self.sinks.as_ref().map(|s| s as &dyn EvColumns),
        ];
        for module in modules.into_iter().flatten() {
            columns.extend(module.ev_columns());
        }
        columns
    }

    /// The `.ev` column names of this run's physics.
    pub fn column_names(&self) -> Vec<&'static str> {
        let mut names = Self::COLUMN_NAMES.to_vec();
        names.extend(self.module_columns().into_iter().map(|(name, _)| name));
        names
    }

    /// The values of one `.ev` row, in [`Diagnostics::column_names`] order.
    pub fn columns(&self) -> Vec<f64> {
        let mut values = self.hydro_columns().to_vec();
        values.extend(self.module_columns().into_iter().map(|(_, value)| value));
        values
    }

    fn hydro_columns(&self) -> [f64; 17] {
        [
            self.time,
            self.step as f64,
            self.dt,
            self.kinetic_energy,
            self.thermal_energy,
            self.total_energy,
            self.linear_momentum.x,
            self.linear_momentum.y,
            self.linear_momentum.z,
            self.angular_momentum.x,
            self.angular_momentum.y,
            self.angular_momentum.z,
            self.alpha_max,
            self.alpha_mean,
            self.h_evaluations_mean,
            self.h_evaluations_max as f64,
            self.density_max,
        ]
    }
}

/// Wall time spent in each part of the steps since the simulation was built
/// (or since [`crate::Simulation::reset_timings`]), for the macro benchmark's
/// split by pass. Measured with `Instant` around each phase: the cost is a
/// few clock reads per step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepTimings {
    /// Steps timed.
    pub steps: u64,
    /// Building the neighbour grid and putting the particles in cell order.
    pub neighbours: std::time::Duration,
    /// The density pass with its h iteration (two-pass form).
    pub density: std::time::Duration,
    /// The force pass (two-pass form), including the MHD and cleaning terms.
    pub force: std::time::Duration,
    /// The single loop (density and force fused).
    pub single_loop: std::time::Duration,
    /// Evaluating the body forces (turbulence driving, an external
    /// potential) at every particle.
    pub body_forces: std::time::Duration,
    /// Self-gravity: the tree and the walk (zeta is summed in the density
    /// pass, in `density`).
    pub gravity: std::time::Duration,
    /// Kicks, drift, predictions, storing results, the timestep and the
    /// finiteness checks.
    pub integration: std::time::Duration,
}

impl StepTimings {
    /// The time spent since an `earlier` reading of the same simulation's
    /// timings.
    pub fn since(&self, earlier: &StepTimings) -> StepTimings {
        let d = |now: std::time::Duration, then: std::time::Duration| now.saturating_sub(then);
        StepTimings {
            steps: self.steps.saturating_sub(earlier.steps),
            neighbours: d(self.neighbours, earlier.neighbours),
            density: d(self.density, earlier.density),
            force: d(self.force, earlier.force),
            single_loop: d(self.single_loop, earlier.single_loop),
            body_forces: d(self.body_forces, earlier.body_forces),
            gravity: d(self.gravity, earlier.gravity),
            integration: d(self.integration, earlier.integration),
        }
    }

    /// Everything timed.
    pub fn total(&self) -> std::time::Duration {
        self.neighbours
            + self.density
            + self.force
            + self.single_loop
            + self.body_forces
            + self.gravity
            + self.integration
    }
}
