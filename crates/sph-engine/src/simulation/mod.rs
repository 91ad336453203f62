//! The simulation state and the kick-drift-kick leapfrog: this file holds
//! the state, its construction and the step; `evaluate` the derivatives,
//! `checks` the particles' checks, `diagnostics` the run's sums, `state`
//! the restart's integrator state.

mod checks;
mod diagnostics;
mod evaluate;
mod individual;
mod sinks;
mod state;

use checks::check_particles;
pub use evaluate::MIN_SINGLE_LOOP_GROUPS;
use individual::{Schedule, Stepping};
pub use sinks::CANDIDATES_PER_STEP;
use sinks::SinkFieldUse;
pub(crate) use sinks::SinkSystem;
pub use state::{IntegratorState, ParticleRates, ScheduleState};

use crate::modules::{body_forces, self_gravity, sink_system};
use crate::parallel::{self, Communicator, ParallelStats, World};
use crate::passes::{
    AlphaSource, BinNeighbours, CleaningRecordsOutput, DensityContext, DensityOutputs,
    DensityResult, EulerInputs, ForceInputs, ForceOutputs, ForceResult, GravityZetaOutput,
    HeatingResult, MagneticInputs, MhdInputs, MhdOutputs, MhdRecordsOutput, PassFailure,
    PassInputs, PassOutputs, PassPhysics, PredictedVelocity, TRIAL_HEADROOM, TimeSpans,
    density_pass, force_pass, single_loop,
};
use crate::{
    Diagnostics, EngineError, ImpulseDiagnostics, LoopForm, Physics, SinkDiagnostics, StepTimings,
    Timesteps,
};
use sph_core::module::BodyForce;
use sph_core::{
    Domain, EvolvedField, FieldGroups, MagneticFields, MagneticVariable, Particles, Vec3,
};
use sph_gravity::{GravityField, GravitySources, SelfGravity};
use sph_hydro::density::SmoothingLengthSolver;
use sph_hydro::eos::{EquationOfState, ThermoState};
use sph_hydro::force::ForceParticle;
use sph_hydro::timestep::CourantSignal;
use sph_kernels::{Kernel, with_kernel};
use sph_mhd::{AlphaBInputs, MhdParticle, Resistivity};
use sph_neighbours::NeighbourGrid;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

/// `physics` refused over ranks when `comm` is given (the rule is
/// [`Physics::distributed_refusal`]).
fn refuse_distributed(
    physics: &Physics,
    comm: Option<&Arc<dyn Communicator>>,
) -> Result<(), EngineError> {
    match (comm, physics.distributed_refusal()) {
        (Some(_), Some(refusal)) => Err(EngineError::Module(refusal)),
        _ => Ok(()),
    }
}

/// The grid is built for this much more than the largest trial reach; a
/// particle that needs more makes the grid grow by [`GRID_GROWTH_STEP`].
const GRID_MARGIN: f64 = 1.1;
const GRID_GROWTH_STEP: f64 = 1.3;

/// A running SPH simulation: particles in cell order, the domain, the
/// physics, and the time integration state.
#[derive(Debug, Clone)]
pub struct Simulation {
    physics: Physics,
    domain: Domain,
    particles: Particles,
    /// What the last evaluation computed per particle.
    results: EvaluationResults,
    time: f64,
    steps: u64,
    last_dt: f64,
    dt_next: f64,
    max_dt: f64,
    grid_growth: f64,
    /// The body forces (driving, an external potential), in the order
    /// their accelerations are added ([`crate::modules::body_forces`]).
    body_forces: Vec<Box<dyn BodyForce>>,
    /// Self-gravity (`None` without it), added after the body forces.
    gravity: Option<SelfGravity>,
    /// The sink particles (`None` without `[sinks]`), whose pull is added
    /// after self-gravity.
    sink_system: Option<SinkSystem>,
    /// The time the next evaluation is at (the end of the step being taken).
    evaluation_time: f64,
    /// B = grad alpha_E x grad beta_E from the last evaluation (empty
    /// without Euler potentials).
    euler_field: Vec<Vec3>,
    /// Wall time per phase (not part of the state: a restart starts at zero).
    timings: StepTimings,
    /// Per-evaluation buffers, kept between steps so a step allocates no
    /// particle-sized arrays (not part of the state).
    scratch: EvaluationScratch,
    /// The individual timesteps' schedule (`None`: global steps).
    schedule: Option<Schedule>,
    /// Particles evaluated by the steps since the simulation was built or
    /// resumed (N per global step; the active ones per individual substep).
    particle_updates: u64,
    /// The net impulse sum m dt a_SPH the kicks gave with the SPH forces
    /// (hydro and MHD, the part of each acceleration the force pass makes)
    /// since the simulation was built or resumed, summed in particle order:
    /// the momentum error's share of the pair forces (their non-pairwise
    /// tensile correction with any steps; with individual ones also the
    /// pairs' halves taken at different times).
    sph_impulse: Vec3,
    /// The other ranks of a distributed run (`None`: this process holds
    /// every particle).
    world: Option<World>,
}

/// The per-particle results of the last evaluation, in cell order; an array
/// exists only where its physics is on (empty otherwise).
#[derive(Debug, Clone)]
struct EvaluationResults {
    density: Vec<DensityResult>,
    force: Vec<ForceResult>,
    /// The parts of du/dt (only where u is evolved).
    heating: Vec<HeatingResult>,
    /// |grad B| for the resistivity switch (with MHD; the other MHD
    /// results go straight into the particles).
    grad_b_norm: Vec<f64>,
    /// The Euler potentials' dissipation rates (with them).
    potential_rates: Vec<[f64; 2]>,
    /// Each particle's timestep limit (infinite for a fixed one).
    dt_limit: Vec<f64>,
    /// The specific gravitational potential Phi of each particle at its
    /// last evaluation (with self-gravity).
    gravity_potential: Vec<f64>,
    /// zeta/Omega of each particle from its last density evaluation (with
    /// self-gravity's grad-h term): what the softened force reads of it.
    gravity_zeta: Vec<f64>,
    /// The sinks' part of each particle's acceleration and its specific
    /// potential from them at its last evaluation (with sinks).
    sink_acceleration: Vec<Vec3>,
    sink_potential: Vec<f64>,
}

impl EvaluationResults {
    /// Reorder every per-particle array as the particles were (`order`):
    /// an inactive particle's results are read again (individual steps).
    fn permute(&mut self, order: &[u32], cycles: &sph_core::permutation::Cycles) {
        cycles.apply(&mut self.density, order);
        cycles.apply(&mut self.force, order);
        for_each_nonempty(&mut self.heating, |v| cycles.apply(v, order));
        for_each_nonempty(&mut self.grad_b_norm, |v| cycles.apply(v, order));
        for_each_nonempty(&mut self.potential_rates, |v| cycles.apply(v, order));
        for_each_nonempty(&mut self.gravity_potential, |v| cycles.apply(v, order));
        for_each_nonempty(&mut self.gravity_zeta, |v| cycles.apply(v, order));
        for_each_nonempty(&mut self.sink_acceleration, |v| cycles.apply(v, order));
        for_each_nonempty(&mut self.sink_potential, |v| cycles.apply(v, order));
        cycles.apply(&mut self.dt_limit, order);
    }

    /// Keep the particles `keep` marks (gas accreted by a sink leaves).
    fn retain(&mut self, keep: &[bool]) {
        use sph_core::retain_marked;
        retain_marked(&mut self.density, keep);
        retain_marked(&mut self.force, keep);
        for_each_nonempty(&mut self.heating, |v| retain_marked(v, keep));
        for_each_nonempty(&mut self.grad_b_norm, |v| retain_marked(v, keep));
        for_each_nonempty(&mut self.potential_rates, |v| retain_marked(v, keep));
        for_each_nonempty(&mut self.gravity_potential, |v| retain_marked(v, keep));
        for_each_nonempty(&mut self.gravity_zeta, |v| retain_marked(v, keep));
        for_each_nonempty(&mut self.sink_acceleration, |v| retain_marked(v, keep));
        for_each_nonempty(&mut self.sink_potential, |v| retain_marked(v, keep));
        retain_marked(&mut self.dt_limit, keep);
    }

    /// Every array at `n` entries (new ones default), for particles that
    /// arrived or left between evaluations (global steps: the contents are
    /// made again by the next evaluation).
    fn resize(&mut self, n: usize) {
        fn sized<T: Clone + Default>(v: &mut Vec<T>, n: usize) {
            if !v.is_empty() || n == 0 {
                v.resize(n, T::default());
            }
        }
        self.density.resize(n, DensityResult::default());
        self.force.resize(n, ForceResult::default());
        sized(&mut self.heating, n);
        sized(&mut self.grad_b_norm, n);
        sized(&mut self.potential_rates, n);
        sized(&mut self.gravity_potential, n);
        sized(&mut self.gravity_zeta, n);
        sized(&mut self.sink_acceleration, n);
        sized(&mut self.sink_potential, n);
        self.dt_limit.resize(n, f64::INFINITY);
    }

    fn new(physics: &Physics, particles: &Particles) -> Self {
        let n = particles.len();
        let sized = |on: bool| if on { n } else { 0 };
        Self {
            density: vec![DensityResult::default(); n],
            force: vec![ForceResult::default(); n],
            heating: vec![HeatingResult::default(); sized(particles.thermal().is_some())],
            grad_b_norm: vec![0.0; sized(physics.mhd.is_some())],
            potential_rates: vec![[0.0; 2]; sized(physics.euler_potentials.is_some())],
            dt_limit: vec![f64::INFINITY; n],
            gravity_potential: vec![0.0; sized(physics.gravity.is_some())],
            gravity_zeta: vec![0.0; sized(physics.gravity.is_some_and(|g| g.with_grad_h()))],
            sink_acceleration: vec![Vec3::ZERO; sized(physics.sinks.is_some())],
            sink_potential: vec![0.0; sized(physics.sinks.is_some())],
        }
    }
}

/// The buffers one evaluation fills before or during its passes: the
/// predicted values the passes read and the new viscosity alphas. Their
/// contents are dead between evaluations; only the capacity is kept.
#[derive(Debug, Clone, Default)]
struct EvaluationScratch {
    /// |a| before the evaluation, for the tree's relative opening criterion.
    previous_acceleration: Vec<f64>,
    internal_energy: Vec<f64>,
    potentials: Vec<[f64; 2]>,
    alpha: Vec<f64>,
    records: PassRecords,
}

/// The force pass's per-particle inputs in the two-pass form, assembled
/// after the density pass. Kept between evaluations (contents dead, capacity
/// kept): freed and allocated again every step, these 88-120 bytes per
/// particle left holes in glibc's heap that it did not give back (kept, the
/// resident stepping peak with MHD and cleaning at 64^3 fell from 528 to 503
/// bytes per particle, `macro-bench --state stirred --cells 64`).
#[derive(Debug, Clone, Default)]
struct PassRecords {
    force: Vec<ForceParticle>,
    /// With MHD.
    mhd: Vec<MhdParticle>,
    /// psi/c_h predicted to the evaluation, with cleaning.
    psi_over_ch: Vec<f64>,
    /// The kernel supports R h at the new h.
    support: Vec<f64>,
}

/// The equation of state at density `rho` and particle `i`'s internal energy
/// as the last evaluation predicted it (`predicted_u`, empty when
/// isothermal: u = 0), exactly as the passes computed it.
fn evaluated_thermo(eos: &EquationOfState, predicted_u: &[f64], i: usize, rho: f64) -> ThermoState {
    eos.state(rho, predicted_u.get(i).copied().unwrap_or(0.0))
}

/// The magnetic field initial conditions mean, by particle id: B itself
/// where they give B, or B/rho with a density (B = (B/rho) x that density:
/// a uniform field across a density jump stays uniform, div B = 0); and,
/// where they give B/rho without a density, B/rho, which the SPH density
/// turns into B.
struct InitialField {
    field: Vec<(u64, Vec3)>,
    b_over_rho: Vec<(u64, Vec3)>,
}

/// A density initial conditions give (positive and finite), if they do.
fn given_density(rho: f64) -> Option<f64> {
    (rho.is_finite() && rho > 0.0).then_some(rho)
}

impl InitialField {
    /// What `p` (holding `m`) means, for physics that evolves `evolved`.
    /// Evolving B, a given B is the state already (the conversion kept it):
    /// only the B/rho without a density is kept.
    fn of(p: &Particles, m: &MagneticFields, evolved: MagneticVariable) -> Self {
        let (mut field, mut b_over_rho) = (Vec::new(), Vec::new());
        for i in 0..p.len() {
            let rho = p.density[i];
            match m.variable {
                MagneticVariable::BOverRho if given_density(rho).is_none() => {
                    b_over_rho.push((p.id[i], m.evolved[i]))
                }
                _ if evolved == MagneticVariable::Field => {}
                _ => field.push((p.id[i], m.field(i, rho))),
            }
        }
        Self { field, b_over_rho }
    }

    /// Once the SPH density is known: the evolved variable of every particle
    /// from the field it was meant to have. Whether the state changed (then
    /// the evaluation is repeated): evolving B/rho, wherever a field was
    /// given (re-derived from the SPH density); evolving B, where only B/rho
    /// was.
    fn restore(self, p: &mut Particles) -> bool {
        let field: HashMap<u64, Vec3> = self.field.into_iter().collect();
        let b_over_rho: HashMap<u64, Vec3> = self.b_over_rho.into_iter().collect();
        let (ids, density) = (p.id.clone(), p.density.clone());
        let Some(m) = p.magnetic_mut() else {
            return false;
        };
        for i in 0..ids.len() {
            let b = match (field.get(&ids[i]), b_over_rho.get(&ids[i]), m.variable) {
                (Some(b), _, _) => *b,
                // Evolving B/rho it is the given B/rho already.
                (None, Some(q), MagneticVariable::Field) => *q * density[i],
                _ => continue,
            };
            m.evolved[i] = m.variable.evolved(b, density[i]);
        }
        match m.variable {
            MagneticVariable::BOverRho => !field.is_empty(),
            MagneticVariable::Field => !b_over_rho.is_empty(),
        }
    }
}

impl Simulation {
    /// Build a simulation and evaluate the initial derivatives. The particle
    /// groups are made to match the physics exactly (internal energy only
    /// for an adiabatic EOS, alpha only with a switch); alpha starts at the
    /// switch's initial value unless the particles bring their own (a
    /// state read from a file).
    pub fn new(
        domain: Domain,
        particles: Particles,
        physics: Physics,
    ) -> Result<Self, EngineError> {
        Self::build(domain, particles, physics, Vec::new(), None)
    }

    /// [`Simulation::new`] for one rank of a distributed run: `particles`
    /// is this rank's part of the system (any part: the system is the union
    /// over the ranks, e.g. all of it on rank 0 and none elsewhere), and
    /// each rank keeps the particles of its share of the box
    /// ([`crate::parallel`]). Collective: every rank of `comm` calls it with
    /// the same domain and physics. Physics that does not run over ranks
    /// is refused ([`Physics::distributed_refusal`]).
    pub fn new_distributed(
        domain: Domain,
        particles: Particles,
        physics: Physics,
        comm: Arc<dyn Communicator>,
    ) -> Result<Self, EngineError> {
        Self::build(domain, particles, physics, Vec::new(), Some(comm))
    }

    /// [`Simulation::new`] with `sinks` ([`Simulation::with_sinks`]), on
    /// the ranks of `comm` when given.
    fn build(
        domain: Domain,
        particles: Particles,
        physics: Physics,
        sinks: Vec<sph_core::Sink>,
        comm: Option<Arc<dyn Communicator>>,
    ) -> Result<Self, EngineError> {
        physics.validate()?;
        refuse_distributed(&physics, comm.as_ref())?;
        let groups = FieldGroups {
            thermal: physics.eos.evolves_energy(),
            viscosity_switch: physics.viscosity.per_particle(),
            magnetic: physics.mhd.is_some(),
            cleaning: physics.cleaning.is_some(),
            boundary: particles.groups().boundary,
            euler_potentials: physics.euler_potentials.is_some(),
        };
        if groups.euler_potentials && !particles.groups().euler_potentials {
            return Err(EngineError::InvalidParameter {
                parameter: "euler_potentials",
                reason: "the particles carry no Euler potentials: the problem must set them \
                         (sph_setup::with_planar_potentials, or a problem that defines A_z)"
                    .into(),
            });
        }
        // Alphas that arrive with the particles (a file's state) are kept;
        // a switch the particles do not carry starts from its initial value.
        let brought_alpha = particles.groups().viscosity_switch;
        let mut particles = particles.with_groups(groups);
        particles.validate()?;
        check_particles(&particles)?;
        for x in &mut particles.position {
            *x = domain.wrap(*x);
        }
        // Each rank keeps its share before anything is made of them.
        let world = comm
            .map(|comm| World::distribute(comm, &domain, &mut particles))
            .transpose()?;
        let initial_alpha = physics.viscosity.initial_alpha();
        if let Some(v) = particles.viscosity_switch_mut()
            && !brought_alpha
        {
            v.alpha.fill(initial_alpha);
        }
        let resistivity = physics.mhd.map(|m| m.resistivity);
        if let (Some(m), Some(r)) = (particles.magnetic_mut(), resistivity) {
            m.alpha_b.fill(r.initial_alpha());
        }
        // The field the initial conditions mean, kept by id until the SPH
        // density is known (with Euler potentials B is derived from them at
        // every evaluation instead).
        let initial_field = match (&physics.mhd, particles.magnetic()) {
            (Some(mhd), Some(m)) if physics.euler_potentials.is_none() => {
                Some(InitialField::of(&particles, m, mhd.variable))
            }
            _ => None,
        };
        // The physics evolves its own variable: converted where the
        // particles' density says what B is, a placeholder where it does not
        // (replaced once the SPH density is known).
        if let Some(variable) = physics.mhd.map(|m| m.variable) {
            let density: Vec<f64> = particles
                .density
                .iter()
                .map(|&rho| given_density(rho).unwrap_or(1.0))
                .collect();
            if let Some(m) = particles.magnetic_mut() {
                m.convert_to(variable, &density);
            }
        }
        let body_forces = body_forces(&physics, &domain, 0.0)?;
        let gravity = self_gravity(&physics, &domain)?;
        let sink_system = sink_system(&physics, &domain, sinks)?;
        let mut sim = Self {
            results: EvaluationResults::new(&physics, &particles),
            sink_system,
            physics,
            domain,
            particles,
            time: 0.0,
            steps: 0,
            last_dt: 0.0,
            dt_next: f64::INFINITY,
            max_dt: f64::INFINITY,
            grid_growth: GRID_MARGIN,
            body_forces,
            gravity,
            evaluation_time: 0.0,
            euler_field: Vec::new(),
            scratch: EvaluationScratch::default(),
            timings: StepTimings::default(),
            schedule: None,
            particle_updates: 0,
            sph_impulse: Vec3::ZERO,
            world,
        };
        sim.schedule = (sim.physics.timesteps == Timesteps::Individual).then(Schedule::default);
        sim.evaluate(Stepping::Global {
            predict: 0.0,
            switch: 0.0,
        })?;
        let mut again = matches!(resistivity, Some(Resistivity::TriccoPrice { .. }));
        if let Some(initial) = initial_field {
            again |= initial.restore(&mut sim.particles);
        }
        if again {
            // Evaluate with the re-derived B/rho (and, for the Tricco-Price
            // switch, with alpha_B from the initial field's grad B).
            sim.evaluate(Stepping::Global {
                predict: 0.0,
                switch: 0.0,
            })?;
        }
        Ok(sim)
    }

    /// Continue a run from a restart: the particles exactly as they were
    /// stored (order, accelerations, du/dt, alpha) and the integrator state.
    /// Nothing is re-evaluated, so the next step is bit-identical to the one
    /// the original run would have taken.
    pub fn resume(
        domain: Domain,
        particles: Particles,
        physics: Physics,
        state: IntegratorState,
    ) -> Result<Self, EngineError> {
        Self::resume_on(domain, particles, physics, state, None)
    }

    /// [`Simulation::resume`] for one rank of a distributed run, on any
    /// number of ranks (whatever the number that wrote the restart):
    /// `particles` is this rank's part of the stored system (as for
    /// [`Simulation::new_distributed`]), and each rank keeps its share.
    /// Collective.
    pub fn resume_distributed(
        domain: Domain,
        particles: Particles,
        physics: Physics,
        state: IntegratorState,
        comm: Arc<dyn Communicator>,
    ) -> Result<Self, EngineError> {
        Self::resume_on(domain, particles, physics, state, Some(comm))
    }

    fn resume_on(
        domain: Domain,
        mut particles: Particles,
        physics: Physics,
        state: IntegratorState,
        comm: Option<Arc<dyn Communicator>>,
    ) -> Result<Self, EngineError> {
        physics.validate()?;
        refuse_distributed(&physics, comm.as_ref())?;
        particles.validate()?;
        check_particles(&particles)?;
        let groups = particles.groups();
        let variables = (
            particles.magnetic().map(|m| m.variable),
            physics.mhd.map(|m| m.variable),
        );
        if let (Some(stored), Some(wanted)) = variables
            && stored != wanted
        {
            return Err(EngineError::InvalidParameter {
                parameter: "mhd.variable",
                reason: format!(
                    "the restart evolves {}, the scene {}: a restart continues only with its \
                     own variable (set mhd.variable, or start from a snapshot)",
                    stored.name(),
                    wanted.name()
                ),
            });
        }
        if groups.thermal != physics.eos.evolves_energy()
            || groups.viscosity_switch != physics.viscosity.per_particle()
            || groups.magnetic != physics.mhd.is_some()
            || groups.cleaning != physics.cleaning.is_some()
            || groups.euler_potentials != physics.euler_potentials.is_some()
        {
            return Err(EngineError::InvalidParameter {
                parameter: "restart",
                reason: format!(
                    "the restart's particles (internal energy: {}, per-particle alpha: {}, B/rho: {}, psi/c_h: {}) do not match the scene's physics",
                    groups.thermal, groups.viscosity_switch, groups.magnetic, groups.cleaning
                ),
            });
        }
        let world = comm
            .map(|comm| World::distribute(comm, &domain, &mut particles))
            .transpose()?;
        let body_forces = body_forces(&physics, &domain, state.time)?;
        let gravity = self_gravity(&physics, &domain)?;
        let sink_system = sink_system(&physics, &domain, Vec::new())?;
        // The per-particle limits are not stored: individual timesteps
        // resumed from a restart start every particle at the global limit
        // (the safe side; each then moves to its own bin at its step end).
        let mut results = EvaluationResults::new(&physics, &particles);
        results.dt_limit.fill(state.dt_next);
        // An inactive particle is read with its stored h (and, unless the
        // schedule is restored, Omega = 1 until its first evaluation).
        for (d, &h) in results.density.iter_mut().zip(&particles.smoothing_length) {
            d.h = h;
            d.omega = 1.0;
        }
        let physics_timesteps = physics.timesteps;
        let mut sim = Self {
            body_forces,
            gravity,
            sink_system,
            evaluation_time: state.time,
            results,
            physics,
            domain,
            particles,
            euler_field: Vec::new(),
            scratch: EvaluationScratch::default(),
            timings: StepTimings::default(),
            schedule: (physics_timesteps == Timesteps::Individual).then(Schedule::default),
            particle_updates: 0,
            sph_impulse: Vec3::ZERO,
            world,
            time: state.time,
            steps: state.steps,
            last_dt: state.last_dt,
            dt_next: state.dt_next,
            max_dt: state.max_dt,
            grid_growth: state.grid_growth,
        };
        // The potential is not stored; the diagnostics need it before the
        // first step (the accelerations are the stored ones). With the
        // relative opening criterion it is taken with theta alone here:
        // the accelerations before the stored ones are not kept.
        if let Some(field) = sim.gravity_field(None, None) {
            sim.results.gravity_potential = field.potential;
        }
        // The sinks come back with restore_sinks, which fills their
        // potential and accelerations.
        Ok(sim)
    }

    /// Wall time per phase of the steps taken since the simulation was built
    /// or the timings were reset.
    pub fn timings(&self) -> StepTimings {
        self.timings
    }

    /// Start the phase timings again from zero (e.g. after warm-up steps).
    pub fn reset_timings(&mut self) {
        self.timings = StepTimings::default();
    }

    /// The integrator state a restart needs (see [`Simulation::resume`]).
    pub fn integrator_state(&self) -> IntegratorState {
        IntegratorState {
            time: self.time,
            steps: self.steps,
            last_dt: self.last_dt,
            dt_next: self.dt_next,
            max_dt: self.max_dt,
            grid_growth: self.grid_growth,
        }
    }

    /// The physics being solved.
    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    /// The domain.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// The particles (in the engine's cell order; use `id` to identify them).
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// Simulation time.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken (substeps, with individual timesteps).
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Particles evaluated by the steps taken since the simulation was
    /// built or resumed: N per global step, the active particles per
    /// individual substep (the measure of work that compares the two).
    pub fn particle_updates(&self) -> u64 {
        self.particle_updates
    }

    /// The net impulse the kicks gave with the SPH forces (hydro and MHD)
    /// since the simulation was built or resumed, on this rank's particles:
    /// zero to round-off for pair forces kicked together; what it is not,
    /// of the total momentum's change, is gravity's and the body forces'.
    pub fn sph_impulse(&self) -> Vec3 {
        self.sph_impulse
    }

    /// The timestep the limits allow next (before `max_dt`).
    pub fn dt_next(&self) -> f64 {
        self.dt_next
    }

    /// Cap every step at `max_dt` (PHANTOM's dtmax).
    pub fn set_max_dt(&mut self, max_dt: f64) {
        self.max_dt = max_dt;
    }

    /// Per-particle parts of du/dt and the grad-h term from the last evaluation.
    pub fn rates(&self) -> Vec<ParticleRates> {
        self.results
            .density
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let f = self.results.heating.get(i).copied().unwrap_or_default();
                ParticleRates {
                    du_pdv: f.du_pdv,
                    du_viscous: f.du_viscous,
                    du_conductive: f.du_conductive,
                    du_resistive: f.du_resistive,
                    div_v: d.div_v,
                    inverse_omega: 1.0 / d.omega,
                    h_evaluations: d.evaluations,
                    diffusion_rate: self.results.force.get(i).map_or(0.0, |f| f.diffusion_rate),
                }
            })
            .collect()
    }

    /// Pressure and sound speed of every particle as the last evaluation
    /// used them (from its density and its internal energy predicted to the
    /// evaluation; after [`Simulation::resume`], before a step, from the
    /// internal energy as stored). Computed on demand: the passes keep no
    /// copy.
    pub fn thermo(&self) -> Vec<ThermoState> {
        let p = &self.particles;
        let predicted_u = match p.thermal() {
            Some(t) if self.scratch.internal_energy.len() != p.len() => &t.internal_energy,
            _ => &self.scratch.internal_energy,
        };
        (0..p.len())
            .map(|i| evaluated_thermo(&self.physics.eos, predicted_u, i, p.density[i]))
            .collect()
    }

    /// Take one step with the timestep the limits allow (capped by `max_dt`).
    pub fn step(&mut self) -> Result<Diagnostics, EngineError> {
        if self.schedule.is_some() {
            return self.step_individual(f64::INFINITY);
        }
        self.step_with_dt(self.dt_next.min(self.max_dt))
    }

    /// Advance to `t_end` exactly (the last step is shortened), calling
    /// `on_step` after every step.
    pub fn advance_to(
        &mut self,
        t_end: f64,
        mut on_step: impl FnMut(&Diagnostics),
    ) -> Result<Diagnostics, EngineError> {
        let mut last = self.diagnostics();
        while !self.reached(t_end) {
            last = self.step_towards(t_end)?;
            on_step(&last);
        }
        Ok(last)
    }

    /// Whether the time has reached `t` (to a relative 1e-12, so that round-off
    /// in the summed timesteps never leaves a sliver of a step).
    pub fn reached(&self, t: f64) -> bool {
        self.time >= t * (1.0 - 1e-12)
    }

    /// One step with the timestep the limits allow, shortened so as not to
    /// pass `t_end`. A driver that must be able to stop between steps (on a
    /// signal, or to write a restart) loops over this until [`Self::reached`].
    pub fn step_towards(&mut self, t_end: f64) -> Result<Diagnostics, EngineError> {
        if self.schedule.is_some() {
            return self.step_individual(t_end);
        }
        let dt = self.dt_next.min(self.max_dt).min(t_end - self.time);
        self.step_with_dt(dt)
    }

    /// One kick-drift-kick step of length `dt`:
    /// v += dt/2 a; x += dt v; evaluate a, du/dt at the new positions with the
    /// predicted v + dt/2 a; v += dt/2 a (and the same for u).
    pub fn step_with_dt(&mut self, dt: f64) -> Result<Diagnostics, EngineError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(EngineError::InvalidParameter {
                parameter: "dt",
                reason: format!(
                    "timestep {dt} at step {} must be finite and positive",
                    self.steps
                ),
            });
        }
        if self.schedule.is_some() {
            return Err(EngineError::InvalidParameter {
                parameter: "dt",
                reason: "a step of a given length needs global timesteps".into(),
            });
        }
        let started = Instant::now();
        let before = self.timings;
        let half = 0.5 * dt;
        self.kick(TimeSpans::Uniform(half));
        self.kick_sinks(half);
        self.drift(dt);
        self.drift_sinks(dt);
        self.redistribute()?;
        self.accrete_and_create(None, None)?;
        self.steps += 1;
        self.evaluation_time = self.time + dt;
        self.evaluate(Stepping::Global {
            predict: half,
            switch: dt,
        })?;
        self.kick(TimeSpans::Uniform(half));
        self.kick_sinks(half);
        self.particle_updates += self.total_particles();
        self.time += dt;
        self.finish_step(dt, started, before)
    }

    /// The end of every step of length `dt`: the finiteness check, the
    /// integration's share of the wall time (what the step took beyond the
    /// timed passes since `before`), the diagnostics.
    fn finish_step(
        &mut self,
        dt: f64,
        started: Instant,
        before: StepTimings,
    ) -> Result<Diagnostics, EngineError> {
        self.last_dt = dt;
        let finite = self.check_finite();
        self.agree_on(finite)?;
        let passes = self.timings.total() - before.total();
        self.timings.integration += started.elapsed().saturating_sub(passes);
        self.timings.steps += 1;
        Ok(self.diagnostics())
    }

    /// Between the drift and the evaluation of a distributed run: re-cut
    /// the box when the work per rank has drifted apart (by the neighbour
    /// counts and h iterations of the last evaluation), then move every particle that left
    /// this rank's cells to its owner. Collective; nothing without ranks.
    fn redistribute(&mut self) -> Result<(), EngineError> {
        let Some(world) = &mut self.world else {
            return Ok(());
        };
        let weights: Vec<u64> = (self.results.density.iter())
            .map(|d| parallel::particle_work(d.neighbours, d.evaluations))
            .collect();
        if weights.len() == self.particles.len() {
            world.rebalance_if_needed(&self.particles.position, &weights);
        }
        world.migrate(&mut self.particles)?;
        self.results.resize(self.particles.len());
        Ok(())
    }

    /// The particles of the whole system (over every rank).
    pub fn total_particles(&self) -> u64 {
        let local = self.particles.len() as u64;
        match &self.world {
            None => local,
            Some(world) => {
                let mut count = [local];
                parallel::sum_counts(&*world.comm, &mut count);
                count[0]
            }
        }
    }

    /// Collective: `result` of this rank, unless another rank failed
    /// (then [`EngineError::OnAnotherRank`]), so that every rank stops
    /// together. Without ranks, `result` itself.
    fn agree_on(&self, result: Result<(), EngineError>) -> Result<(), EngineError> {
        let Some(world) = &self.world else {
            return result;
        };
        let local = if result.is_ok() {
            parallel::halo::Outcome::Done
        } else {
            parallel::halo::Outcome::Failed
        };
        let (worst, rank) = parallel::halo::agree(&*world.comm, local);
        match (result, worst) {
            (Err(e), _) => Err(e),
            (Ok(()), parallel::halo::Outcome::Done) => Ok(()),
            (Ok(()), _) => Err(EngineError::OnAnotherRank {
                rank,
                step: self.steps,
            }),
        }
    }

    /// Re-cut the box whenever the busiest rank carries more than
    /// `threshold` over the mean work (a fraction;
    /// [`parallel::REBALANCE_THRESHOLD`] by default; 0 re-cuts at every
    /// imbalance). Nothing without ranks.
    pub fn set_rebalance_threshold(&mut self, threshold: f64) {
        if let Some(world) = &mut self.world {
            world.threshold = threshold.max(0.0);
        }
    }

    /// This rank's share of a distributed run (`None` without ranks).
    pub fn parallel_stats(&self) -> Option<ParallelStats> {
        self.world.as_ref().map(|w| w.stats)
    }

    /// Every rank's particles, gathered on rank 0 in id order (`None` on
    /// the other ranks); without ranks, a copy of the particles in id
    /// order. For output: a snapshot of a distributed run is one file.
    /// Collective.
    pub fn gather_particles(&self) -> Result<Option<Particles>, EngineError> {
        let mut all = match &self.world {
            None => self.particles.clone(),
            Some(world) => {
                let comm = &*world.comm;
                let mut outgoing = vec![Vec::new(); comm.size()];
                let indices: Vec<usize> = (0..self.particles.len()).collect();
                self.particles.pack(&indices, &mut outgoing[0]);
                let incoming = comm.exchange(outgoing);
                if comm.rank() != 0 {
                    return Ok(None);
                }
                let per_particle = self.particles.words_per_particle().max(1);
                let mut all = self.particles.clone();
                all.retain(&vec![false; all.len()]);
                for words in &incoming {
                    all.append_packed(words, words.len() / per_particle)?;
                }
                all
            }
        };
        let mut order: Vec<u32> = (0..all.len() as u32).collect();
        order.sort_by_key(|&i| all.id[i as usize]);
        all.permute(&order);
        Ok(Some(all))
    }

    /// Move every particle with its velocity over `dt` (fixed boundary
    /// particles too, with the velocity they were given and keep: a wall of
    /// a Riemann problem whose state moves travels with it, as PHANTOM
    /// moves its boundary particles, instead of opening a gap the fluid's h
    /// grows into).
    fn drift(&mut self, dt: f64) {
        let domain = self.domain;
        let p = &mut self.particles;
        // A full Euler potential g.x + remainder is constant along the
        // particle's path (Price 2012 Eq. 22): the remainder takes up the
        // background's change over the drift, exactly.
        if let Some(params) = &self.physics.euler_potentials {
            let shifts: Vec<[f64; 2]> = (0..p.len())
                .map(|i| {
                    let moved = dt * p.velocity[i];
                    [
                        params.background[0].dot(moved),
                        params.background[1].dot(moved),
                    ]
                })
                .collect();
            if let Some(e) = p.euler_potentials_mut() {
                for (i, shift) in shifts.iter().enumerate() {
                    e.alpha[i] -= shift[0];
                    e.beta[i] -= shift[1];
                }
            }
        }
        for i in 0..p.len() {
            p.position[i] = domain.wrap(p.position[i] + dt * p.velocity[i]);
        }
    }

    /// v += dt a and the same for every evolved field, with each
    /// particle's span (fixed particles keep theirs).
    fn kick(&mut self, dt: TimeSpans<'_>) {
        let p = &mut self.particles;
        let sph = &self.results.force;
        let mut sph_impulse = Vec3::ZERO;
        for i in 0..p.len() {
            if p.is_fixed(i) {
                continue;
            }
            p.velocity[i] += dt.at(i) * p.acceleration[i];
            // The force pass's part of a (the rest is gravity's and the
            // body forces'), as the kick gives it.
            if let Some(f) = sph.get(i) {
                sph_impulse += (p.mass[i] * dt.at(i)) * f.acceleration;
            }
        }
        self.sph_impulse += sph_impulse;
        // Every evolved field its group declares, kicked alike.
        let (fields, fixed) = p.evolved_fields_mut();
        for field in fields {
            match field {
                EvolvedField::Scalar { value, rate, .. } => advance(value, rate, fixed, dt),
                EvolvedField::Vector { value, rate, .. } => advance(value, rate, fixed, dt),
            }
        }
    }
}

/// values += dt rates for every particle but the fixed ones (the kicks of
/// the kick-drift-kick for every evolved field).
fn advance<T>(values: &mut [T], rates: &[T], fixed: Option<&[bool]>, dt: TimeSpans<'_>)
where
    T: Copy + std::ops::AddAssign + std::ops::Mul<f64, Output = T>,
{
    for (i, (value, rate)) in values.iter_mut().zip(rates).enumerate() {
        if !fixed.is_some_and(|f| f[i]) {
            *value += *rate * dt.at(i);
        }
    }
}

/// `f(v)` unless `v` is empty (a result array of physics that is off).
fn for_each_nonempty<T>(v: &mut Vec<T>, f: impl FnOnce(&mut Vec<T>)) {
    if !v.is_empty() {
        f(v);
    }
}

/// `out = values + dt rates` for every particle but the fixed ones (the
/// prediction of the kick-drift-kick's force evaluation), reusing `out`'s
/// allocation.
fn predict_into<T>(
    particles: &Particles,
    values: &[T],
    rates: &[T],
    dt: TimeSpans<'_>,
    out: &mut Vec<T>,
) where
    T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
{
    out.clear();
    out.extend(
        (0..values.len()).map(|i| dt.predict(i, values[i], rates[i], particles.is_fixed(i))),
    );
}

/// The median of `values` (0 when empty), in O(N).
fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut copy = values.to_vec();
    let mid = copy.len() / 2;
    *copy.select_nth_unstable_by(mid, f64::total_cmp).1
}
