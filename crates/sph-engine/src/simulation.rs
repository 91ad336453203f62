//! The simulation state and the kick-drift-kick leapfrog.

use crate::modules::body_forces;
use crate::passes::{
    AlphaSource, DensityContext, DensityOutputs, DensityResult, EulerInputs, ForceInputs,
    ForceOutputs, ForceResult, HeatingResult, MagneticInputs, MhdInputs, MhdOutputs, PassFailure,
    PassInputs, PassOutputs, PassPhysics, PredictedVelocity, TRIAL_HEADROOM, density_pass,
    force_pass, single_loop,
};
use crate::{Diagnostics, EngineError, LoopForm, MagneticDiagnostics, Physics, StepTimings};
use rayon::prelude::*;
use sph_cleaning::{psi_energy, psi_rate};
use sph_core::divergence::divergence_error;
use sph_core::module::BodyForce;
use sph_core::{Domain, FieldGroups, Particles, Vec3};
use sph_hydro::density::SmoothingLengthSolver;
use sph_hydro::eos::{EquationOfState, ThermoState};
use sph_hydro::force::ForceParticle;
use sph_kernels::{Kernel, with_kernel};
use sph_mhd::{AlphaBInputs, MhdParticle, Resistivity};
use sph_neighbours::NeighbourGrid;
use std::time::Instant;

/// The grid is built for this much more than the largest trial reach; a
/// particle that needs more makes the grid grow by [`GRID_GROWTH_STEP`].
const GRID_MARGIN: f64 = 1.1;
const GRID_GROWTH_STEP: f64 = 1.3;

/// The parts of du/dt of one particle from the last force evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ParticleRates {
    /// PdV work.
    pub du_pdv: f64,
    /// Viscous heating (>= 0).
    pub du_viscous: f64,
    /// Artificial conductivity (sums to zero over all particles).
    pub du_conductive: f64,
    /// Resistive heating (>= 0; zero without MHD).
    pub du_resistive: f64,
    /// div v from the density pass (so d rho/dt = -rho div v).
    pub div_v: f64,
    /// 1/Omega (PHANTOM's gradh).
    pub inverse_omega: f64,
    /// Density evaluations in the last h solve.
    pub h_evaluations: u32,
}

/// Everything besides the particles that a restart needs to continue a run
/// bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IntegratorState {
    /// Simulation time.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// The last timestep taken.
    pub last_dt: f64,
    /// The timestep the limits allow next.
    pub dt_next: f64,
    /// The cap on every step.
    pub max_dt: f64,
    /// The neighbour grid's growth factor (it sets the cells, and so the
    /// order of every sum).
    pub grid_growth: f64,
}

impl IntegratorState {
    /// Names and values, for a self-describing restart file.
    pub fn to_pairs(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("time", self.time),
            ("steps", self.steps as f64),
            ("last_dt", self.last_dt),
            ("dt_next", self.dt_next),
            ("max_dt", self.max_dt),
            ("grid_growth", self.grid_growth),
        ]
    }

    /// From names and values; the error names a missing one.
    pub fn from_pairs(pairs: &[(String, f64)]) -> Result<Self, String> {
        let get = |name: &str| {
            pairs
                .iter()
                .find(|(k, _)| k == name)
                .map(|(_, v)| *v)
                .ok_or_else(|| format!("the restart has no `{name}`"))
        };
        Ok(Self {
            time: get("time")?,
            steps: get("steps")? as u64,
            last_dt: get("last_dt")?,
            dt_next: get("dt_next")?,
            max_dt: get("max_dt")?,
            grid_growth: get("grid_growth")?,
        })
    }
}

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
}

impl EvaluationResults {
    fn new(physics: &Physics, particles: &Particles) -> Self {
        let n = particles.len();
        let sized = |on: bool| if on { n } else { 0 };
        Self {
            density: vec![DensityResult::default(); n],
            force: vec![ForceResult::default(); n],
            heating: vec![HeatingResult::default(); sized(particles.thermal().is_some())],
            grad_b_norm: vec![0.0; sized(physics.mhd.is_some())],
            potential_rates: vec![[0.0; 2]; sized(physics.euler_potentials.is_some())],
        }
    }
}

/// The buffers one evaluation fills before or during its passes: the
/// predicted values the passes read and the new viscosity alphas. Their
/// contents are dead between evaluations; only the capacity is kept.
#[derive(Debug, Clone, Default)]
struct EvaluationScratch {
    internal_energy: Vec<f64>,
    psi_over_ch: Vec<f64>,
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
    /// The kernel supports R h at the new h.
    support: Vec<f64>,
}

/// The equation of state at density `rho` and particle `i`'s internal energy
/// as the last evaluation predicted it (`predicted_u`, empty when
/// isothermal: u = 0), exactly as the passes computed it.
fn evaluated_thermo(eos: &EquationOfState, predicted_u: &[f64], i: usize, rho: f64) -> ThermoState {
    eos.state(rho, predicted_u.get(i).copied().unwrap_or(0.0))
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
        physics.validate()?;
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
        let body_forces = body_forces(&physics, &domain, 0.0)?;
        let mut sim = Self {
            results: EvaluationResults::new(&physics, &particles),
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
            evaluation_time: 0.0,
            euler_field: Vec::new(),
            scratch: EvaluationScratch::default(),
            timings: StepTimings::default(),
        };
        // The field the initial conditions mean is B = (B/rho) x their
        // density (where they give one); once the SPH density is known, B/rho
        // is re-derived from it, so that B is exactly as set up (a uniform
        // field across a density jump stays uniform, div B = 0).
        // With Euler potentials B is derived from them at every evaluation.
        let derives_b = sim.physics.euler_potentials.is_none();
        let intended: Option<Vec<(u64, Vec3)>> =
            sim.particles.magnetic().filter(|_| derives_b).map(|m| {
                let p = &sim.particles;
                (0..p.len())
                    .filter(|&i| p.density[i] > 0.0)
                    .map(|i| (p.id[i], m.b_over_rho[i] * p.density[i]))
                    .collect()
            });
        sim.evaluate(0.0, 0.0)?;
        let mut again = matches!(resistivity, Some(Resistivity::TriccoPrice { .. }));
        if let Some(intended) = intended.filter(|v| !v.is_empty()) {
            let field: std::collections::HashMap<u64, Vec3> = intended.into_iter().collect();
            let p = &mut sim.particles;
            let (ids, density) = (p.id.clone(), p.density.clone());
            if let Some(m) = p.magnetic_mut() {
                for i in 0..ids.len() {
                    if let Some(b) = field.get(&ids[i]) {
                        m.b_over_rho[i] = *b / density[i];
                    }
                }
            }
            again = true;
        }
        if again {
            // Evaluate with the re-derived B/rho (and, for the Tricco-Price
            // switch, with alpha_B from the initial field's grad B).
            sim.evaluate(0.0, 0.0)?;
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
        physics.validate()?;
        particles.validate()?;
        check_particles(&particles)?;
        let groups = particles.groups();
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
        let body_forces = body_forces(&physics, &domain, state.time)?;
        Ok(Self {
            body_forces,
            evaluation_time: state.time,
            results: EvaluationResults::new(&physics, &particles),
            physics,
            domain,
            particles,
            euler_field: Vec::new(),
            scratch: EvaluationScratch::default(),
            timings: StepTimings::default(),
            time: state.time,
            steps: state.steps,
            last_dt: state.last_dt,
            dt_next: state.dt_next,
            max_dt: state.max_dt,
            grid_growth: state.grid_growth,
        })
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

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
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
        let started = Instant::now();
        let before = self.timings;
        let half = 0.5 * dt;
        self.kick(half);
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
        // Fixed (boundary) particles drift too, with the velocity they were
        // given and keep: a wall of a Riemann problem whose state moves
        // travels with it, as PHANTOM moves its boundary particles, instead
        // of opening a gap the fluid's h grows into.
        for i in 0..p.len() {
            p.position[i] = domain.wrap(p.position[i] + dt * p.velocity[i]);
        }
        self.steps += 1;
        self.evaluation_time = self.time + dt;
        self.evaluate(half, dt)?;
        self.kick(half);
        self.time += dt;
        self.last_dt = dt;
        self.check_finite()?;
        // Integration is what the step took beyond the timed passes.
        let passes = self.timings.total() - before.total();
        self.timings.integration += started.elapsed().saturating_sub(passes);
        self.timings.steps += 1;
        Ok(self.diagnostics())
    }

    /// The grid's search radius must stay below half of every periodic box
    /// length; name the particle whose h set it when it does not.
    fn check_box_holds(&self, radius: f64) -> Result<(), EngineError> {
        for axis in sph_core::Axis::ALL {
            let half_length = 0.5 * self.domain.lengths()[axis.index()];
            if self.domain.is_periodic(axis) && radius >= half_length {
                let p = &self.particles;
                let widest = (0..p.len())
                    .max_by(|&a, &b| p.smoothing_length[a].total_cmp(&p.smoothing_length[b]))
                    .unwrap_or(0);
                return Err(EngineError::BoxTooSmall {
                    step: self.steps,
                    id: p.id.get(widest).copied().unwrap_or(0),
                    h: p.smoothing_length.get(widest).copied().unwrap_or(0.0),
                    radius,
                    axis: axis.name(),
                    half_length,
                });
            }
        }
        Ok(())
    }

    fn kick(&mut self, dt: f64) {
        let p = &mut self.particles;
        for i in 0..p.len() {
            if p.is_fixed(i) {
                continue;
            }
            p.velocity[i] += dt * p.acceleration[i];
        }
        if let (Some(t), fixed) = p.thermal_mut_and_fixed() {
            advance(&mut t.internal_energy, &t.internal_energy_rate, fixed, dt);
        }
        if let (Some(m), fixed, _) = p.magnetic_mut_and_fixed() {
            advance(&mut m.b_over_rho, &m.b_over_rho_rate, fixed, dt);
        }
        if let (Some(c), fixed) = p.cleaning_mut_and_fixed() {
            advance(&mut c.psi_over_ch, &c.psi_over_ch_rate, fixed, dt);
        }
        if let (Some(e), fixed) = p.euler_potentials_mut_and_fixed() {
            advance(&mut e.alpha, &e.alpha_rate, fixed, dt);
            advance(&mut e.beta, &e.beta_rate, fixed, dt);
        }
    }

    /// Rebuild the grid, renumber the particles into cell order, and compute
    /// density, h, Omega, switches, accelerations, du/dt and the next dt.
    /// Velocities and energies are predicted `predict_dt` ahead; the switch
    /// evolves alpha over `switch_dt`.
    fn evaluate(&mut self, predict_dt: f64, switch_dt: f64) -> Result<(), EngineError> {
        let kernel = self.physics.kernel;
        let n = self.particles.len();
        loop {
            let grid_started = Instant::now();
            let max_h = self
                .particles
                .smoothing_length
                .iter()
                .copied()
                .fold(0.0, f64::max);
            let radius = kernel.radius() * max_h * TRIAL_HEADROOM * self.grid_growth;
            self.check_box_holds(radius)?;
            // Cells sized for the median particle: in a clustered flow a few
            // particles in voids have a much larger h, and cells sized for
            // them would hold hundreds of particles in the dense regions.
            let cell_size =
                (kernel.radius() * median(&self.particles.smoothing_length) * TRIAL_HEADROOM)
                    .min(radius);
            // The grid holds the only copy of the positions while the passes
            // run (they read them from it); they come back in cell order.
            let mut grid = NeighbourGrid::build_taking_positions(
                &self.domain,
                &mut self.particles.position,
                cell_size,
                radius,
            )?;
            let order = grid.renumber_to_cell_order();
            self.particles.permute_except_positions(&order);
            let cells = grid.occupied_cells();
            self.timings.neighbours += grid_started.elapsed();

            // d(B/rho)/dt, div B and curl B are written by the force pass
            // straight into the particles' arrays (moved out while the passes
            // read the rest; the prediction of B reads the rates first).
            let mut field_derivatives = self.particles.magnetic_mut().map(|m| {
                (
                    std::mem::take(&mut m.b_over_rho_rate),
                    std::mem::take(&mut m.div_b),
                    std::mem::take(&mut m.curl_b),
                )
            });
            let mut psi_rates = self
                .particles
                .cleaning_mut()
                .map(|c| std::mem::take(&mut c.psi_over_ch_rate));
            let p = &self.particles;
            let scratch = &mut self.scratch;
            // Isothermal runs have no internal energy array, and read none.
            let internal_energy = p.thermal().map(|t| {
                let out = &mut scratch.internal_energy;
                predict_into(
                    p,
                    &t.internal_energy,
                    &t.internal_energy_rate,
                    predict_dt,
                    out,
                );
            });
            // (The rates were moved out above: the force pass writes the new
            // ones in their place once this prediction has read them.)
            let psi_over_ch = p.cleaning().zip(psi_rates.as_deref()).map(|(c, rates)| {
                let out = &mut scratch.psi_over_ch;
                predict_into(p, &c.psi_over_ch, rates, predict_dt, out);
            });
            let potentials = p.euler_potentials().map(|e| {
                scratch.potentials.clear();
                scratch.potentials.extend((0..n).map(|i| {
                    if p.is_fixed(i) {
                        [e.alpha[i], e.beta[i]]
                    } else {
                        [
                            e.alpha[i] + e.alpha_rate[i] * predict_dt,
                            e.beta[i] + e.beta_rate[i] * predict_dt,
                        ]
                    }
                }));
            });
            scratch.alpha.resize(n, 0.0);
            let EvaluationScratch {
                internal_energy: predicted_u,
                psi_over_ch: predicted_psi,
                potentials: predicted_potentials,
                alpha: new_alpha,
                records,
            } = scratch;
            let magnetic = match (p.magnetic(), &self.physics.mhd) {
                (Some(m), Some(params)) => Some(MagneticInputs {
                    b_over_rho: &m.b_over_rho,
                    predict_dt,
                    alpha_b: &m.alpha_b,
                    params,
                    cleaning: psi_over_ch
                        .map(|()| predicted_psi.as_slice())
                        .zip(self.physics.cleaning.as_ref()),
                }),
                _ => None,
            };
            let euler = match (potentials, &self.physics.euler_potentials) {
                (Some(()), Some(params)) => Some(EulerInputs {
                    potentials: predicted_potentials,
                    params,
                }),
                _ => None,
            };
            let alpha = match (p.viscosity_switch(), self.physics.viscosity.initial_alpha()) {
                (Some(v), _) => AlphaSource::PerParticle(&v.alpha),
                (None, alpha) => AlphaSource::Constant(alpha),
            };
            let inputs = PassInputs {
                mass: &p.mass,
                h: &p.smoothing_length,
                velocity: PredictedVelocity {
                    velocity: &p.velocity,
                    acceleration: &p.acceleration,
                    dt: predict_dt,
                    fixed: p.boundary().map(|b| b.fixed.as_slice()),
                },
                internal_energy: internal_energy.map(|()| predicted_u.as_slice()),
                alpha,
                fixed: p.boundary().map(|b| b.fixed.as_slice()),
                magnetic,
                euler,
            };
            let physics = PassPhysics {
                solver: SmoothingLengthSolver {
                    hfact: self.physics.hfact,
                    tolerance: self.physics.h_tolerance,
                    max_iterations: 100,
                },
                eos: &self.physics.eos,
                viscosity: &self.physics.viscosity,
                force: &self.physics.force,
                switch_dt,
            };
            if euler.is_some() {
                self.euler_field.resize(n, Vec3::ZERO);
            }
            let context = DensityContext {
                grid: &grid,
                inputs: &inputs,
                physics: &physics,
            };
            let outputs = PassOutputs {
                density: &mut self.results.density,
                force: &mut self.results.force,
                heating: (!self.results.heating.is_empty())
                    .then_some(self.results.heating.as_mut_slice()),
                alpha: new_alpha,
                mhd: field_derivatives
                    .as_mut()
                    .filter(|_| !self.results.grad_b_norm.is_empty())
                    .map(|(b_over_rho_rate, div_b, curl_b)| MhdOutputs {
                        b_over_rho_rate,
                        grad_b_norm: self.results.grad_b_norm.as_mut_slice(),
                        div_b,
                        curl_b,
                    }),
                cleaning: psi_rates.as_deref_mut(),
                potential_rates: (!self.results.potential_rates.is_empty())
                    .then_some(self.results.potential_rates.as_mut_slice()),
                euler_field: euler.map(|_| self.euler_field.as_mut_slice()),
            };
            let timings = &mut self.timings;
            let outcome = match self.physics.loop_form {
                LoopForm::TwoPass => {
                    with_kernel!(kernel, |k| two_pass(
                        k, &context, &cells, outputs, records, timings
                    ))
                }
                LoopForm::SingleLoop => {
                    let started = Instant::now();
                    let groups = cell_groups(&grid, &cells, single_loop_groups());
                    let outcome =
                        with_kernel!(kernel, |k| single_loop(k, &context, &groups, outputs));
                    timings.single_loop += started.elapsed();
                    outcome
                }
            };
            self.particles.position = grid.into_positions();
            if let (Some(m), Some((rates, div_b, curl_b))) =
                (self.particles.magnetic_mut(), field_derivatives)
            {
                (m.b_over_rho_rate, m.div_b, m.curl_b) = (rates, div_b, curl_b);
            }
            if let (Some(c), Some(rates)) = (self.particles.cleaning_mut(), psi_rates) {
                c.psi_over_ch_rate = rates;
            }
            match outcome {
                Ok(()) => {
                    self.grid_growth = (self.grid_growth * 0.99).max(GRID_MARGIN);
                    self.store(switch_dt);
                    return Ok(());
                }
                Err(PassFailure::NeedsLargerGrid { .. }) => self.grid_growth *= GRID_GROWTH_STEP,
                Err(PassFailure::SmoothingLength { index, h }) => {
                    return Err(EngineError::SmoothingLength {
                        id: self.particles.id[index],
                        step: self.steps,
                        h,
                        reason: "did not converge",
                    });
                }
                Err(PassFailure::Neighbours(e)) => return Err(e.into()),
            }
        }
    }

    /// Copy the pass results into the particles and find the next timestep.
    fn store(&mut self, switch_dt: f64) {
        let p = &mut self.particles;
        for (a, f) in p.acceleration.iter_mut().zip(&self.results.force) {
            *a = f.acceleration;
        }
        // The body forces at the evaluation time join the acceleration (and
        // so the force timestep, as in PHANTOM), added in composition order.
        if !self.body_forces.is_empty() {
            let started = Instant::now();
            for force in &mut self.body_forces {
                force.add_accelerations(
                    self.evaluation_time,
                    &p.position,
                    &p.mass,
                    &mut p.acceleration,
                );
            }
            self.timings.body_forces += started.elapsed();
        }
        let mut dt_next = f64::INFINITY;
        for i in 0..p.len() {
            let d = &self.results.density[i];
            p.smoothing_length[i] = d.h;
            p.density[i] = d.density(p.mass[i], self.physics.hfact);
            if p.is_fixed(i) {
                p.acceleration[i] = Vec3::ZERO;
                continue;
            }
            let f = &self.results.force[i];
            let limit =
                self.physics
                    .timestep
                    .limit(d.h, f.signal_speed, p.acceleration[i].length());
            dt_next = dt_next.min(limit);
        }
        let heating = &self.results.heating;
        if let (Some(t), fixed) = p.thermal_mut_and_fixed() {
            for (i, rate) in t.internal_energy_rate.iter_mut().enumerate() {
                *rate = if fixed.is_some_and(|f| f[i]) {
                    0.0
                } else {
                    heating[i].du_dt()
                };
            }
        }
        if let Some(v) = p.viscosity_switch_mut() {
            // The old alphas' buffer becomes the next evaluation's scratch.
            std::mem::swap(&mut v.alpha, &mut self.scratch.alpha);
        }
        if let Some(params) = self.physics.mhd {
            let density = &self.results.density;
            let (eos, predicted_u) = (&self.physics.eos, &self.scratch.internal_energy);
            if let (Some(m), fixed, rho) = p.magnetic_mut_and_fixed() {
                for (i, &norm) in self.results.grad_b_norm.iter().enumerate() {
                    let d = &density[i];
                    let (div, curl) = (m.div_b[i], m.curl_b[i]);
                    let b = m.b_over_rho[i] * rho[i];
                    let sound = evaluated_thermo(eos, predicted_u, i, rho[i]).sound_speed;
                    m.alpha_b[i] = params.resistivity.next_alpha(&AlphaBInputs {
                        alpha: m.alpha_b[i],
                        smoothing_length: d.h,
                        density: rho[i],
                        field: b.length(),
                        grad_b: norm,
                        curl_b: curl.length(),
                        div_b: div.abs(),
                        signal_speed: (sound * sound + b.length_squared() / rho[i]).sqrt(),
                        dt: switch_dt,
                    });
                    if fixed.is_some_and(|f| f[i]) {
                        m.b_over_rho_rate[i] = Vec3::ZERO;
                    }
                }
                // With Euler potentials B/rho is derived, not evolved.
                if !self.euler_field.is_empty() {
                    for i in 0..m.b_over_rho.len() {
                        m.b_over_rho[i] = self.euler_field[i] / rho[i];
                        m.b_over_rho_rate[i] = Vec3::ZERO;
                    }
                }
            }
        }
        if let (Some(e), fixed) = p.euler_potentials_mut_and_fixed() {
            for (i, r) in self.results.potential_rates.iter().enumerate() {
                let moving = !fixed.is_some_and(|f| f[i]);
                e.alpha_rate[i] = if moving { r[0] } else { 0.0 };
                e.beta_rate[i] = if moving { r[1] } else { 0.0 };
            }
        }
        if let (Some(c), Some(fixed)) = p.cleaning_mut_and_fixed() {
            for (rate, _) in c
                .psi_over_ch_rate
                .iter_mut()
                .zip(fixed)
                .filter(|(_, f)| **f)
            {
                *rate = 0.0;
            }
        }
        self.dt_next = dt_next;
    }

    fn check_finite(&self) -> Result<(), EngineError> {
        let p = &self.particles;
        let bad = |quantity: &'static str, i: usize, value: f64| EngineError::NonFinite {
            id: p.id[i],
            step: self.steps,
            quantity,
            value,
        };
        for i in 0..p.len() {
            let checks = [
                ("position", p.position[i].max_element()),
                ("velocity", p.velocity[i].length()),
                ("acceleration", p.acceleration[i].length()),
                ("density", p.density[i]),
                ("smoothing length", p.smoothing_length[i]),
            ];
            for (quantity, value) in checks {
                if !value.is_finite() {
                    return Err(bad(quantity, i, value));
                }
            }
            if let Some(m) = p.magnetic() {
                if !m.b_over_rho[i].is_finite() {
                    return Err(bad("B/rho", i, m.b_over_rho[i].length()));
                }
                if !m.b_over_rho_rate[i].is_finite() {
                    return Err(bad("d(B/rho)/dt", i, m.b_over_rho_rate[i].length()));
                }
            }
            if let Some(c) = p.cleaning()
                && !c.psi_over_ch[i].is_finite()
            {
                return Err(bad("psi/c_h", i, c.psi_over_ch[i]));
            }
            if let Some(e) = p.euler_potentials()
                && !(e.alpha[i].is_finite() && e.beta[i].is_finite())
            {
                return Err(bad("Euler potentials", i, e.alpha[i] + e.beta[i]));
            }
            if let Some(t) = p.thermal() {
                let (u, du) = (t.internal_energy[i], t.internal_energy_rate[i]);
                if !u.is_finite() {
                    return Err(bad("internal energy", i, u));
                }
                if !du.is_finite() {
                    return Err(bad("du/dt", i, du));
                }
            }
        }
        Ok(())
    }

    /// Energies, momenta and statistics of the current state, summed in
    /// particle order.
    pub fn diagnostics(&self) -> Diagnostics {
        let p = &self.particles;
        let mut d = Diagnostics {
            time: self.time,
            step: self.steps,
            dt: self.last_dt,
            ..Diagnostics::default()
        };
        let mut evaluations = 0u64;
        let mut neighbours = 0u64;
        for i in 0..p.len() {
            let (m, x, v) = (p.mass[i], p.position[i], p.velocity[i]);
            d.kinetic_energy += 0.5 * m * v.length_squared();
            d.linear_momentum += m * v;
            d.angular_momentum += m * x.cross(v);
            d.density_max = d.density_max.max(p.density[i]);
            evaluations += u64::from(self.results.density[i].evaluations);
            neighbours += u64::from(self.results.density[i].neighbours);
            d.h_evaluations_max = d.h_evaluations_max.max(self.results.density[i].evaluations);
        }
        if let Some(t) = p.thermal() {
            d.thermal_energy = p
                .mass
                .iter()
                .zip(&t.internal_energy)
                .map(|(m, u)| m * u)
                .sum();
        }
        d.total_energy = d.kinetic_energy + d.thermal_energy;
        for force in &self.body_forces {
            if let Some(w) = force.potential_energy(&p.position, &p.mass) {
                *d.potential_energy.get_or_insert(0.0) += w;
            }
        }
        d.total_energy += d.potential_energy.unwrap_or(0.0);
        if let Some(m) = p.magnetic() {
            let mut magnetic = MagneticDiagnostics::default();
            let mut counted = 0usize;
            let field = |i: usize| (m.b_over_rho[i] * p.density[i]).length();
            let largest = (0..p.len()).map(field).fold(0.0, f64::max);
            for i in 0..p.len() {
                let b = m.b_over_rho[i] * p.density[i];
                magnetic.energy += 0.5 * p.mass[i] * b.length_squared() / p.density[i];
                let error =
                    divergence_error(p.smoothing_length[i], m.div_b[i], b.length(), largest);
                if let Some(error) = error {
                    magnetic.div_b_mean += error;
                    magnetic.div_b_max = magnetic.div_b_max.max(error);
                    counted += 1;
                }
            }
            magnetic.div_b_mean /= counted.max(1) as f64;
            if let Some(c) = p.cleaning() {
                magnetic.psi_energy = Some(
                    (0..p.len())
                        .map(|i| psi_energy(p.mass[i], c.psi_over_ch[i], p.density[i]))
                        .sum(),
                );
            }
            d.total_energy += magnetic.energy;
            d.magnetic = Some(magnetic);
        }
        let count = p.len().max(1) as f64;
        match p.viscosity_switch() {
            Some(v) => {
                d.alpha_max = v.alpha.iter().copied().fold(0.0, f64::max);
                d.alpha_mean = v.alpha.iter().sum::<f64>() / count;
            }
            None => {
                d.alpha_max = self.physics.viscosity.initial_alpha();
                d.alpha_mean = d.alpha_max;
            }
        }
        d.h_evaluations_mean = evaluations as f64 / count;
        d.neighbours_mean = neighbours as f64 / count;
        d
    }
}

/// Every particle's mass and h positive and finite, its velocity and
/// internal energy finite (u >= 0); the error names the particle.
fn check_particles(particles: &Particles) -> Result<(), EngineError> {
    for i in 0..particles.len() {
        let (m, h) = (particles.mass[i], particles.smoothing_length[i]);
        if !(m.is_finite() && m > 0.0) {
            return Err(EngineError::NonFinite {
                id: particles.id[i],
                step: 0,
                quantity: "mass (must be positive)",
                value: m,
            });
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(EngineError::NonFinite {
                id: particles.id[i],
                step: 0,
                quantity: "smoothing length (must be positive)",
                value: h,
            });
        }
        if !particles.velocity[i].is_finite() {
            return Err(EngineError::NonFinite {
                id: particles.id[i],
                step: 0,
                quantity: "velocity",
                value: particles.velocity[i].length(),
            });
        }
        if let Some(u) = particles.thermal().map(|t| t.internal_energy[i])
            && !(u.is_finite() && u >= 0.0)
        {
            return Err(EngineError::NonFinite {
                id: particles.id[i],
                step: 0,
                quantity: "internal energy (must be finite and >= 0)",
                value: u,
            });
        }
    }
    Ok(())
}

/// values += dt rates for every particle but the fixed ones (the kicks of
/// the kick-drift-kick for u, B/rho and psi/c_h).
fn advance<T>(values: &mut [T], rates: &[T], fixed: Option<&[bool]>, dt: f64)
where
    T: Copy + std::ops::AddAssign + std::ops::Mul<f64, Output = T>,
{
    for (i, (value, rate)) in values.iter_mut().zip(rates).enumerate() {
        if !fixed.is_some_and(|f| f[i]) {
            *value += *rate * dt;
        }
    }
}

/// `out = values + dt rates` for every particle but the fixed ones (the
/// prediction of the kick-drift-kick's force evaluation), reusing `out`'s
/// allocation.
fn predict_into<T>(particles: &Particles, values: &[T], rates: &[T], dt: f64, out: &mut Vec<T>)
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
{
    out.clear();
    out.extend((0..values.len()).map(|i| {
        if particles.is_fixed(i) {
            values[i]
        } else {
            values[i] + rates[i] * dt
        }
    }));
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

/// Both passes of the two-pass form.
fn two_pass<K: Kernel>(
    kernel: K,
    context: &DensityContext<'_>,
    cells: &[usize],
    outputs: PassOutputs<'_>,
    records: &mut PassRecords,
    timings: &mut StepTimings,
) -> Result<(), PassFailure> {
    let density_started = Instant::now();
    let PassOutputs {
        density,
        force,
        heating,
        alpha,
        mhd: mhd_out,
        cleaning: cleaning_out,
        potential_rates,
        euler_field,
    } = outputs;
    let mut gradients = context
        .inputs
        .euler
        .map(|_| vec![[Vec3::ZERO; 2]; density.len()]);
    let PassRecords {
        force: particles,
        mhd: magnetic_records,
        support,
    } = records;
    particles.clear();
    particles.resize(density.len(), ForceParticle::default());
    density_pass(
        kernel,
        context,
        cells,
        DensityOutputs {
            density: &mut *density,
            alpha,
            particles,
            potential_gradients: gradients.as_deref_mut(),
        },
    )?;
    let density = &*density;
    timings.density += density_started.elapsed();
    let force_started = Instant::now();
    // With Euler potentials B = grad alpha_E x grad beta_E (Price 2012
    // Eq. 21) replaces rho (B/rho).
    let potential_field: Option<&[Vec3]> = match (&gradients, euler_field) {
        (Some(gradients), Some(field)) => {
            for (b, g) in field.iter_mut().zip(gradients) {
                *b = sph_cleaning::euler::field(*g);
            }
            Some(field)
        }
        _ => None,
    };
    let (inputs, physics) = (context.inputs, context.physics);
    // With MHD, B = rho (B/rho) and the fast magnetosonic speed replaces the
    // sound speed in the viscosity and the timestep.
    let magnetic: Option<&[MhdParticle]> = inputs.magnetic.map(|m| {
        // The previous rates, read here before the force pass overwrites them.
        let rates: &[Vec3] = mhd_out.as_ref().map_or(&[], |o| &*o.b_over_rho_rate);
        magnetic_records.clear();
        magnetic_records.extend((0..density.len()).map(|a| {
            let rho = particles[a].density;
            MhdParticle {
                b: potential_field.map_or_else(
                    || {
                        let fixed = inputs.fixed.is_some_and(|f| f[a]);
                        m.predicted_b_over_rho(a, rates[a], fixed) * rho
                    },
                    |b| b[a],
                ),
                alpha_b: m.alpha_b[a],
            }
        }));
        &magnetic_records[..]
    });
    if let Some(magnetic) = magnetic {
        for (p, m) in particles.iter_mut().zip(magnetic) {
            p.sound_speed = m.fast_speed(p.sound_speed, p.density);
        }
    }
    // Cleaning: psi = (psi/c_h) c_h with c_h = overclean x the fast speed
    // (now in `sound_speed`), formed by the force pass where it is read.
    let cleaning_inputs = inputs.magnetic.and_then(|m| m.cleaning);
    support.clear();
    support.extend(density.iter().map(|d| kernel.support(d.h)));
    let particles = &*particles;
    let force_inputs = ForceInputs {
        particles,
        mass: inputs.mass,
        support,
        mhd: match (magnetic, inputs.magnetic) {
            (Some(particles), Some(m)) => Some(MhdInputs {
                particles,
                density,
                params: m.params,
                cleaning: cleaning_inputs,
                euler: inputs.euler,
            }),
            _ => None,
        },
    };
    let mut mhd_out = mhd_out;
    force_pass(
        kernel,
        context.grid,
        cells,
        &force_inputs,
        physics.force,
        ForceOutputs {
            force: &mut *force,
            heating,
            mhd: mhd_out.as_mut().map(MhdOutputs::reborrow),
            potential_rates,
        },
    )?;
    // d(psi/c_h)/dt needs the particle's complete div B; c_h joins the
    // signal speed of the timestep.
    if let (Some((psi, params)), Some(mhd), Some(out)) = (cleaning_inputs, mhd_out, cleaning_out) {
        let particles = &particles;
        out.par_iter_mut()
            .zip(force.par_iter_mut())
            .enumerate()
            .for_each(|(a, (rate, f))| {
                let d = &density[a];
                let speed = params.cleaning_speed(particles[a].sound_speed);
                f.signal_speed = f.signal_speed.max(speed);
                *rate = psi_rate(psi[a], mhd.div_b[a], d.div_v, speed, d.h, params);
            });
    }
    timings.force += force_started.elapsed();
    Ok(())
}

/// The number of cell groups of the single loop: at least
/// [`MIN_SINGLE_LOOP_GROUPS`], more (a power of two) only with more threads.
/// The reactions are summed group by group, so the result depends on the
/// number of groups, not on the number of threads: any thread count up to
/// `MIN_SINGLE_LOOP_GROUPS` gives bit-identical results.
fn single_loop_groups() -> usize {
    rayon::current_num_threads()
        .next_power_of_two()
        .max(MIN_SINGLE_LOOP_GROUPS)
}

/// The fewest cell groups the single loop sums its reactions in (more, a
/// power of two, only with more threads): the result depends on the number
/// of groups, so any thread count up to this one gives bit-identical
/// results. Each group holds a reaction buffer of 24 bytes per particle its
/// cells can reach (its own and the cells around them) while the loop runs.
pub const MIN_SINGLE_LOOP_GROUPS: usize = 4;

/// Occupied cells split into `count` runs of consecutive cells with about
/// equal numbers of particles (deterministic for a given count).
fn cell_groups(grid: &NeighbourGrid, cells: &[usize], count: usize) -> Vec<Vec<usize>> {
    let total = grid.n_particles().max(1);
    let count = count.max(1);
    let mut groups = vec![Vec::new(); count];
    let mut seen = 0usize;
    for &cell in cells {
        let group = (seen * count / total).min(count - 1);
        groups[group].push(cell);
        seen += grid.cell_range(cell).len();
    }
    groups.retain(|g| !g.is_empty());
    groups
}
