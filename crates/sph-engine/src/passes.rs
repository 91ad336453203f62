//! The loops over cells, particles and neighbours: the only ones in phantom-rs.
//!
//! Particles are kept in neighbour-grid cell order, so each cell's particles
//! are a contiguous index range and every pass writes disjoint slices: no
//! atomics, no locks, no unsafe. Each cell builds ONE trial list shared by its
//! particles (Price 2012, §III.B, design choice 3); each particle first copies
//! the candidates inside its reach into a short local list, so the
//! Newton-Raphson iterations for h touch only those.

use crate::force_terms::{
    Cleaning, ForceTerms, Hydro, InductionOnly, Mhd, PairContext, PotentialDissipation, SharedSums,
};
use rayon::prelude::*;
use sph_cleaning::euler::PotentialGradientSums;
use sph_cleaning::{CleaningParams, EulerPotentialParams};
use sph_core::Vec3;
use sph_hydro::density::{
    DensitySums, HSolveOutcome, SmoothingLengthSolver, VelocityDerivatives, VelocityGradientSums,
    density_from_h, omega,
};
use sph_hydro::eos::EquationOfState;
use sph_hydro::force::{ForceParams, ForceParticle, PairGeometry, half_pair};
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::Kernel;
use sph_mhd::{MhdParams, MhdParticle};
use sph_neighbours::{NeighbourError, NeighbourGrid, ScatterRadii, TrialList};

/// The trial list reaches this much beyond the current kernel support, so h
/// can grow during the iteration without a new neighbour search (Price 2012,
/// §III.B: "search to a slightly larger radius than strictly necessary").
pub(crate) const TRIAL_HEADROOM: f64 = 1.05;

/// Per-particle results of the density pass that outlive it (curl v and
/// d(div v)/dt are used by the viscosity switch as each particle finishes,
/// and not kept). The density is not kept either: it is a function of h,
/// rho = m (hfact/h)^3 ([`DensityResult::density`], the same expression the
/// pass evaluated, so bit for bit the same value).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct DensityResult {
    pub h: f64,
    pub omega: f64,
    pub div_v: f64,
    pub evaluations: u32,
    pub neighbours: u32,
}

impl DensityResult {
    /// rho = m (hfact/h)^3 of a particle of `mass`: the relation
    /// h = hfact (m/rho)^(1/3) that the h iteration solves together with
    /// the summation density (PHANTOM's grad-h form).
    #[inline]
    pub fn density(&self, mass: f64, hfact: f64) -> f64 {
        density_from_h(mass, self.h, hfact)
    }
}

/// Per-particle results of the force pass.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ForceResult {
    pub acceleration: Vec3,
    pub signal_speed: f64,
}

/// The parts of du/dt of one particle, kept only where u is evolved (an
/// isothermal run stores none).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct HeatingResult {
    pub du_pdv: f64,
    pub du_viscous: f64,
    pub du_conductive: f64,
    pub du_resistive: f64,
}

impl HeatingResult {
    pub fn du_dt(&self) -> f64 {
        self.du_pdv + self.du_viscous + self.du_conductive + self.du_resistive
    }
}

/// Where the force pass writes its MHD results, in cell order: the field's
/// derivatives (the difference operators of PHYSICS_REFERENCE §5, not the
/// 9-component gradient sum they come from) and d(B/rho)/dt straight into
/// the particles' own arrays, no copy kept.
pub(crate) struct MhdOutputs<'a> {
    /// d(B/rho)/dt: on entry the previous evaluation's rates, which the
    /// prediction of B reads before the force pass starts; the force pass
    /// overwrites them with the new ones.
    pub b_over_rho_rate: &'a mut [Vec3],
    /// |grad B| (Frobenius), for the resistivity switch.
    pub grad_b_norm: &'a mut [f64],
    /// div B (difference form).
    pub div_b: &'a mut [f64],
    /// curl B (difference form).
    pub curl_b: &'a mut [Vec3],
}

impl<'a> MhdOutputs<'a> {
    /// The same outputs, borrowed for a shorter time.
    pub fn reborrow(&mut self) -> MhdOutputs<'_> {
        MhdOutputs {
            b_over_rho_rate: self.b_over_rho_rate,
            grad_b_norm: self.grad_b_norm,
            div_b: self.div_b,
            curl_b: self.curl_b,
        }
    }
}

/// What the MHD terms of the force pass read, in cell order.
#[derive(Clone, Copy)]
pub(crate) struct MhdInputs<'a> {
    pub particles: &'a [MhdParticle],
    /// The density pass's Omega and rho (for div B and curl B).
    pub density: &'a [DensityResult],
    pub params: &'a MhdParams,
    /// Divergence cleaning: the predicted psi/c_h of each particle and the
    /// parameters; psi = (psi/c_h) c_h is formed where it is read, with c_h
    /// from the fast speed in the force record (no psi array).
    pub cleaning: Option<(&'a [f64], &'a CleaningParams)>,
    /// Euler potentials: their dissipation joins the same pair loop.
    pub euler: Option<EulerInputs<'a>>,
}

/// The predicted Euler potentials (remainders beyond the background) and
/// their parameters, in cell order.
#[derive(Clone, Copy)]
pub(crate) struct EulerInputs<'a> {
    pub potentials: &'a [[f64; 2]],
    pub params: &'a EulerPotentialParams,
}

impl EulerInputs<'_> {
    /// grad alpha_E and grad beta_E of particle `a` at its converged h, from
    /// its final neighbour list (the density pass's last sums).
    fn gradients<K: Kernel>(
        &self,
        kernel: K,
        mass: &[f64],
        a: usize,
        d: &DensityResult,
        rho: f64,
        local: &[Local],
    ) -> [Vec3; 2] {
        let mut sums = PotentialGradientSums::default();
        for n in local {
            if n.r == 0.0 {
                continue;
            }
            let b = n.index as usize;
            let a_minus_b =
                self.params
                    .difference(self.potentials[a], self.potentials[b], n.separation);
            let grad_w = n.separation * (kernel.dw_dr(n.r, d.h) / n.r);
            sums.add(mass[b], a_minus_b, n.separation, grad_w);
        }
        sums.finish(d.omega, rho)
    }
}

/// Why a pass stopped.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum PassFailure {
    /// Particle `index` needs more neighbours than the grid's cells can hold.
    NeedsLargerGrid {
        index: usize,
    },
    /// The h iteration failed for particle `index`.
    SmoothingLength {
        index: usize,
        h: f64,
    },
    Neighbours(NeighbourError),
}

impl From<NeighbourError> for PassFailure {
    fn from(e: NeighbourError) -> Self {
        PassFailure::Neighbours(e)
    }
}

/// Everything a pass reads, in cell order.
pub(crate) struct PassInputs<'a> {
    pub mass: &'a [f64],
    /// h from the previous step: the starting guess.
    pub h: &'a [f64],
    /// Velocities predicted to the evaluation, formed where they are read;
    /// its accelerations (from the previous force evaluation) also give
    /// d(div v)/dt.
    pub velocity: PredictedVelocity<'a>,
    /// Predicted internal energies (`None` when isothermal: u = 0).
    pub internal_energy: Option<&'a [f64]>,
    /// alpha before this step's switch update.
    pub alpha: AlphaSource<'a>,
    /// Fixed boundary particles keep the h and density they were given
    /// (Omega = 1): they continue the lattice beyond a wall exactly.
    pub fixed: Option<&'a [bool]>,
    /// Predicted B/rho and alpha_B, with MHD.
    pub magnetic: Option<MagneticInputs<'a>>,
    /// Predicted Euler potentials, with B from them.
    pub euler: Option<EulerInputs<'a>>,
}

/// v + a dt of each particle at the start of the step, formed where it is
/// read instead of stored (a fixed particle keeps its own v): the passes
/// already load a for d(div v)/dt, and the copy would cost 24 bytes per
/// particle.
#[derive(Clone, Copy)]
pub(crate) struct PredictedVelocity<'a> {
    pub velocity: &'a [Vec3],
    pub acceleration: &'a [Vec3],
    pub dt: f64,
    pub fixed: Option<&'a [bool]>,
}

impl PredictedVelocity<'_> {
    /// The predicted velocity of particle `i`.
    #[inline]
    pub fn at(&self, i: usize) -> Vec3 {
        if self.fixed.is_some_and(|f| f[i]) {
            self.velocity[i]
        } else {
            self.velocity[i] + self.acceleration[i] * self.dt
        }
    }
}

/// The magnetic inputs of a pass, in cell order.
#[derive(Clone, Copy)]
pub(crate) struct MagneticInputs<'a> {
    /// B/rho at the start of the step: the prediction is made where it is
    /// used (no predicted copy of the array), with the rates the force pass
    /// will overwrite ([`MhdOutputs::b_over_rho_rate`]).
    pub b_over_rho: &'a [Vec3],
    pub predict_dt: f64,
    pub alpha_b: &'a [f64],
    pub params: &'a MhdParams,
    /// Predicted psi/c_h and the cleaning parameters, with cleaning.
    pub cleaning: Option<(&'a [f64], &'a CleaningParams)>,
}

impl MagneticInputs<'_> {
    /// B/rho of particle `a` predicted to the evaluation with its previous
    /// `rate` (a fixed particle keeps its own).
    #[inline]
    pub fn predicted_b_over_rho(&self, a: usize, rate: Vec3, fixed: bool) -> Vec3 {
        if fixed {
            self.b_over_rho[a]
        } else {
            self.b_over_rho[a] + rate * self.predict_dt
        }
    }
}

/// Where alpha comes from: one constant, or a per-particle array.
#[derive(Debug, Clone, Copy)]
pub(crate) enum AlphaSource<'a> {
    Constant(f64),
    PerParticle(&'a [f64]),
}

impl AlphaSource<'_> {
    #[inline]
    fn get(&self, i: usize) -> f64 {
        match self {
            AlphaSource::Constant(alpha) => *alpha,
            AlphaSource::PerParticle(alpha) => alpha[i],
        }
    }
}

/// The physics a pass applies.
pub(crate) struct PassPhysics<'a> {
    pub solver: SmoothingLengthSolver,
    pub eos: &'a EquationOfState,
    pub viscosity: &'a ViscositySwitch,
    pub force: &'a ForceParams,
    /// The step over which the switch evolves alpha.
    pub switch_dt: f64,
}

impl PassPhysics<'_> {
    /// Updated alpha and force inputs (which carry the thermodynamic state)
    /// of one particle from its density-pass result.
    #[inline]
    pub fn finish_particle(
        &self,
        inputs: &PassInputs<'_>,
        a: usize,
        d: &DensityResult,
        derivatives: &VelocityDerivatives,
    ) -> (f64, ForceParticle) {
        let u = inputs.internal_energy.map_or(0.0, |u| u[a]);
        let rho = d.density(inputs.mass[a], self.solver.hfact);
        let thermo = self.eos.state(rho, u);
        let alpha = self.viscosity.update(
            inputs.alpha.get(a),
            derivatives,
            d.h,
            thermo.sound_speed,
            self.switch_dt,
        );
        let particle =
            ForceParticle::new(inputs.velocity.at(a), d.h, rho, d.omega, thermo, alpha, u);
        (alpha, particle)
    }
}

/// A candidate close enough to matter for one particle.
#[derive(Debug, Clone, Copy)]
struct Local {
    index: u32,
    separation: Vec3,
    r: f64,
}

#[derive(Default)]
struct Scratch {
    trial: TrialList,
    local: Vec<Local>,
}

/// Split `data` (in cell order) into consecutive mutable slices of the
/// given lengths.
pub(crate) fn split_by_lengths<T>(
    mut data: &mut [T],
    lengths: impl ExactSizeIterator<Item = usize>,
) -> Vec<&mut [T]> {
    let mut out = Vec::with_capacity(lengths.len());
    for len in lengths {
        let (head, tail) = data.split_at_mut(len);
        out.push(head);
        data = tail;
    }
    out
}

/// [`split_by_lengths`] of an optional output: `count` `None`s without it.
fn split_optional<T>(
    data: Option<&mut [T]>,
    lengths: impl ExactSizeIterator<Item = usize>,
) -> Vec<Option<&mut [T]>> {
    let count = lengths.len();
    match data {
        Some(d) => split_by_lengths(d, lengths).into_iter().map(Some).collect(),
        None => (0..count).map(|_| None).collect(),
    }
}

/// Particle counts of each group of consecutive occupied cells.
fn group_lengths<'g>(
    grid: &'g NeighbourGrid,
    groups: &'g [Vec<usize>],
) -> impl ExactSizeIterator<Item = usize> + 'g {
    groups
        .iter()
        .map(move |g| g.iter().map(|&c| grid.cell_range(c).len()).sum())
}

/// Particle counts of each occupied cell.
fn cell_lengths<'g>(
    grid: &'g NeighbourGrid,
    cells: &'g [usize],
) -> impl ExactSizeIterator<Item = usize> + Clone + 'g {
    cells.iter().map(move |&c| grid.cell_range(c).len())
}

/// The candidates of `trial` within `reach` of `x`.
#[inline]
fn collect_local(trial: &TrialList, x: Vec3, reach: f64, out: &mut Vec<Local>) {
    out.clear();
    let reach2 = reach * reach;
    for k in 0..trial.len() {
        let separation = x - trial.position(k);
        let r2 = separation.length_squared();
        if r2 < reach2 {
            out.push(Local {
                index: trial.index[k],
                separation,
                r: r2.sqrt(),
            });
        }
    }
}

/// What the density of one cell reads.
#[derive(Clone, Copy)]
pub(crate) struct DensityContext<'a> {
    pub grid: &'a NeighbourGrid,
    pub inputs: &'a PassInputs<'a>,
    pub physics: &'a PassPhysics<'a>,
}

/// What the force pass reads per particle, in cell order.
#[derive(Clone, Copy)]
pub(crate) struct ForceInputs<'a> {
    pub particles: &'a [ForceParticle],
    pub mass: &'a [f64],
    /// Kernel support R h.
    pub support: &'a [f64],
    /// The MHD terms, joined to the same pair loop (no extra pass).
    pub mhd: Option<MhdInputs<'a>>,
}

/// Largest h among a cell's particles.
fn cell_h_max(grid: &NeighbourGrid, cell: usize, h: &[f64]) -> f64 {
    grid.cell_range(cell).map(|a| h[a]).fold(0.0, f64::max)
}

/// Solve h and rho for every particle of one cell; fills `out` (the cell's
/// slice) and leaves each particle's velocity derivatives and final local
/// list to `visit`.
fn density_cell<K: Kernel>(
    kernel: K,
    context: &DensityContext<'_>,
    cell: usize,
    scratch: &mut Scratch,
    out: &mut [DensityResult],
    mut visit: impl FnMut(usize, &DensityResult, &VelocityDerivatives, &[Local]),
) -> Result<(), PassFailure> {
    let DensityContext {
        grid,
        inputs,
        physics,
    } = *context;
    let range = grid.cell_range(cell);
    let positions = grid.cell_positions(cell);
    let mut reach =
        (kernel.support(cell_h_max(grid, cell, inputs.h)) * TRIAL_HEADROOM).min(grid.radius());
    grid.trial_list(cell, reach, None, &mut scratch.trial)?;
    for (k, a) in range.enumerate() {
        let m_a = inputs.mass[a];
        if inputs.fixed.is_some_and(|fixed| fixed[a]) {
            let h = inputs.h[a];
            collect_local(
                &scratch.trial,
                positions[k],
                kernel.support(h),
                &mut scratch.local,
            );
            out[k] = DensityResult {
                h,
                omega: 1.0,
                ..DensityResult::default()
            };
            visit(a, &out[k], &VelocityDerivatives::default(), &scratch.local);
            continue;
        }
        let (h, evaluations) = loop {
            collect_local(&scratch.trial, positions[k], reach, &mut scratch.local);
            let local = &scratch.local;
            let sums = |h: f64| {
                let support = kernel.support(h);
                let mut s = DensitySums::default();
                for n in local {
                    if n.r < support {
                        s.add(inputs.mass[n.index as usize], kernel.evaluate(n.r, h));
                    }
                }
                s
            };
            match physics
                .solver
                .solve(m_a, inputs.h[a], reach / K::RADIUS, sums)
            {
                HSolveOutcome::Converged { h, evaluations } => break (h, evaluations),
                HSolveOutcome::NeedsLargerRadius { .. } => {
                    if reach >= grid.radius() {
                        return Err(PassFailure::NeedsLargerGrid { index: a });
                    }
                    reach = (reach * 1.25).min(grid.radius());
                    grid.trial_list(cell, reach, None, &mut scratch.trial)?;
                }
                HSolveOutcome::NotConverged { h } => {
                    return Err(PassFailure::SmoothingLength { index: a, h });
                }
            }
        };
        // Final sums at the converged h: Omega and the velocity derivatives.
        let support = kernel.support(h);
        let acceleration = inputs.velocity.acceleration;
        let (v_a, acc_a) = (inputs.velocity.at(a), acceleration[a]);
        let mut sums = DensitySums::default();
        let mut gradients = VelocityGradientSums::default();
        scratch.local.retain(|n| n.r < support);
        for n in &scratch.local {
            let b = n.index as usize;
            let kv = kernel.evaluate(n.r, h);
            sums.add(inputs.mass[b], kv);
            if n.r > 0.0 {
                let grad_w = n.separation * (kv.dw_dr / n.r);
                gradients.add(
                    inputs.mass[b],
                    v_a - inputs.velocity.at(b),
                    acc_a - acceleration[b],
                    grad_w,
                );
            }
        }
        let rho = density_from_h(m_a, h, physics.solver.hfact);
        let om = omega(h, rho, sums.drho_dh);
        let derivatives = gradients.finish(om, rho);
        out[k] = DensityResult {
            h,
            omega: om,
            div_v: derivatives.div_v,
            evaluations: evaluations + 1,
            neighbours: sums.neighbours,
        };
        visit(a, &out[k], &derivatives, &scratch.local);
    }
    Ok(())
}

/// What the density pass of the two-pass form writes, in cell order.
pub(crate) struct DensityOutputs<'a> {
    pub density: &'a mut [DensityResult],
    pub alpha: &'a mut [f64],
    /// What the force pass reads of each particle (its pressure and sound
    /// speed are the particle's thermodynamic state: none is kept apart).
    pub particles: &'a mut [ForceParticle],
    /// grad alpha_E and grad beta_E (with Euler potentials).
    pub potential_gradients: Option<&'a mut [[Vec3; 2]]>,
}

/// The density pass of the two-pass form, in parallel over cells: h, rho
/// and Omega, then (as each particle converges) its thermodynamic state,
/// new alpha and force inputs; with Euler potentials also grad alpha_E and
/// grad beta_E at the converged h.
pub(crate) fn density_pass<K: Kernel>(
    kernel: K,
    context: &DensityContext<'_>,
    cells: &[usize],
    out: DensityOutputs<'_>,
) -> Result<(), PassFailure> {
    let grid = context.grid;
    let DensityOutputs {
        density,
        alpha,
        particles,
        potential_gradients,
    } = out;
    let density = split_by_lengths(density, cell_lengths(grid, cells));
    let alpha = split_by_lengths(alpha, cell_lengths(grid, cells));
    let particles = split_by_lengths(particles, cell_lengths(grid, cells));
    let gradient_slices = split_optional(potential_gradients, cell_lengths(grid, cells));
    let (inputs, physics) = (context.inputs, context.physics);
    let euler = inputs.euler;
    let mass = inputs.mass;
    cells
        .par_iter()
        .zip(density)
        .zip(alpha)
        .zip(particles)
        .zip(gradient_slices)
        .map_init(
            Scratch::default,
            |scratch, ((((&cell, density), alpha), particles), mut gradients)| {
                let first = grid.cell_range(cell).start;
                density_cell(
                    kernel,
                    context,
                    cell,
                    scratch,
                    density,
                    |a, d, derivatives, local| {
                        let slot = a - first;
                        let (new_alpha, particle) =
                            physics.finish_particle(inputs, a, d, derivatives);
                        alpha[slot] = new_alpha;
                        particles[slot] = particle;
                        if let (Some(e), Some(g)) = (&euler, gradients.as_deref_mut()) {
                            let rho = particles[slot].density;
                            g[slot] = e.gradients(kernel, mass, a, d, rho, local);
                        }
                    },
                )
            },
        )
        .collect::<Result<(), PassFailure>>()
}

/// The force pass of the two-pass form: every particle gathers both halves
/// of each pair with r < max(R h_a, R h_b). The physics set is chosen here,
/// once: the modules the inputs hold are composed into one type
/// (`force_terms`), and the pair loop is compiled for that composition, so
/// a module that is off costs no branch per pair.
pub(crate) fn force_pass<K: Kernel>(
    kernel: K,
    grid: &NeighbourGrid,
    cells: &[usize],
    inputs: &ForceInputs<'_>,
    params: &ForceParams,
    out: ForceOutputs<'_>,
) -> Result<(), PassFailure> {
    let ForceOutputs {
        force,
        heating,
        mhd: mhd_out,
        potential_rates,
    } = out;
    let shared = SharedOutputs { force, heating };
    let hydro = Hydro { params };
    let (Some(m), Some(fields)) = (inputs.mhd.as_ref(), mhd_out) else {
        return force_pass_with(kernel, grid, cells, inputs, &hydro, shared, ());
    };
    let cleaning = m.cleaning.map(|(psi_over_ch, params)| Cleaning {
        psi_over_ch,
        params,
    });
    let dissipation = m
        .euler
        .filter(|e| e.params.dissipation > 0.0)
        .zip(potential_rates)
        .map(|(e, rates)| {
            let terms = PotentialDissipation {
                potentials: e.potentials,
                params: e.params,
            };
            (terms, rates)
        });
    macro_rules! run {
        ($field:expr, $field_out:expr) => {{
            let mhd = Mhd {
                particles: m.particles,
                density: m.density,
                params: m.params,
                field: $field,
            };
            let terms = (hydro, mhd);
            force_pass_with(
                kernel,
                grid,
                cells,
                inputs,
                &terms,
                shared,
                ((), (fields, $field_out)),
            )
        }};
    }
    match (cleaning, dissipation) {
        (None, None) => run!(InductionOnly, ()),
        (Some(c), None) => run!(c, ()),
        (None, Some((d, rates))) => run!(d, rates),
        (Some(c), Some((d, rates))) => run!((c, d), ((), rates)),
    }
}

/// What the force pass writes of the sums every module shares, in cell
/// order.
struct SharedOutputs<'a> {
    force: &'a mut [ForceResult],
    /// The parts of du/dt (where u is evolved).
    heating: Option<&'a mut [HeatingResult]>,
}

/// What the force pass writes, in cell order.
pub(crate) struct ForceOutputs<'a> {
    pub force: &'a mut [ForceResult],
    /// The parts of du/dt (where u is evolved).
    pub heating: Option<&'a mut [HeatingResult]>,
    /// The MHD results (with MHD).
    pub mhd: Option<MhdOutputs<'a>>,
    /// d/dt of both Euler potentials from their dissipation (with Euler
    /// potentials).
    pub potential_rates: Option<&'a mut [[f64; 2]]>,
}

/// The pair loop of the force pass, once for any composition `M` of
/// modules: per cell one trial list (gather and scatter radii), per
/// particle the sums over its neighbours, then the modules' finish.
fn force_pass_with<K: Kernel, M: ForceTerms>(
    kernel: K,
    grid: &NeighbourGrid,
    cells: &[usize],
    inputs: &ForceInputs<'_>,
    terms: &M,
    out: SharedOutputs<'_>,
    terms_out: M::Out<'_>,
) -> Result<(), PassFailure> {
    let ForceInputs {
        particles: force_particles,
        mass,
        support,
        mhd: _,
    } = *inputs;
    let lengths: Vec<usize> = cell_lengths(grid, cells).collect();
    let slices = split_by_lengths(out.force, lengths.iter().copied());
    let heating_slices = split_optional(out.heating, lengths.iter().copied());
    let term_slices = M::split(terms_out, &lengths);
    let scatter = ScatterRadii::new(support)?;
    cells
        .par_iter()
        .zip(slices)
        .zip(heating_slices)
        .zip(term_slices)
        .map_init(
            || (TrialList::new(), Vec::<(Vec3, u32)>::new()),
            |(trial, candidates), (((&cell, slice), mut heating_slice), mut term_out)| {
                let range = grid.cell_range(cell);
                let gather = range.clone().map(|a| support[a]).fold(0.0, f64::max);
                grid.trial_list(cell, gather, Some(&scatter), trial)?;
                candidates.clear();
                candidates.extend((0..trial.len()).map(|k| (trial.position(k), trial.index[k])));
                for (k, a) in range.enumerate() {
                    let x_a = grid.cell_positions(cell)[k];
                    let p_a = &force_particles[a];
                    let s_a = support[a];
                    let mut shared = SharedSums::default();
                    terms.start(p_a, &mut shared);
                    let mut sums = M::Sums::default();
                    for &(y, b) in candidates.iter() {
                        let b = b as usize;
                        let separation = x_a - y;
                        let r2 = separation.length_squared();
                        let s_b = support[b];
                        let reach = s_a.max(s_b);
                        if r2 >= reach * reach || r2 == 0.0 {
                            continue;
                        }
                        let r = r2.sqrt();
                        let p_b = &force_particles[b];
                        let f_a = if r < s_a {
                            kernel.dw_dr(r, p_a.smoothing_length)
                        } else {
                            0.0
                        };
                        let f_b = if r < s_b {
                            kernel.dw_dr(r, p_b.smoothing_length)
                        } else {
                            0.0
                        };
                        let geometry = PairGeometry::new(separation, f_a, f_b);
                        let pair = PairContext {
                            a,
                            b,
                            hydro_a: p_a,
                            hydro_b: p_b,
                            geometry: &geometry,
                            inside_a: r < s_a,
                            m_b: mass[b],
                        };
                        terms.pair(&pair, &mut shared, &mut sums);
                    }
                    terms.finish(a, p_a, &sums, &mut shared, &mut term_out, k);
                    if let Some(out) = heating_slice.as_deref_mut() {
                        out[k] = shared.heating;
                    }
                    slice[k] = shared.force;
                }
                Ok(())
            },
        )
        .collect::<Result<(), PassFailure>>()
}

/// Per-particle outputs of an evaluation (either loop form), in cell order.
pub(crate) struct PassOutputs<'a> {
    pub density: &'a mut [DensityResult],
    pub force: &'a mut [ForceResult],
    /// The parts of du/dt (where u is evolved).
    pub heating: Option<&'a mut [HeatingResult]>,
    pub alpha: &'a mut [f64],
    /// MHD results (two-pass form only).
    pub mhd: Option<MhdOutputs<'a>>,
    /// d(psi/c_h)/dt (two-pass form, with cleaning): the particles' own
    /// array, written once every particle's div B is complete.
    pub cleaning: Option<&'a mut [f64]>,
    /// Euler potentials' dissipation rates (two-pass form, with them).
    pub potential_rates: Option<&'a mut [[f64; 2]]>,
    /// B = grad alpha_E x grad beta_E (with Euler potentials).
    pub euler_field: Option<&'a mut [Vec3]>,
}

/// The particles one group of the single loop can give reactions to: a
/// circular run of `len` indices from `start` (particles are in cell order,
/// so a group of consecutive cells reaches only the cells around it, not the
/// whole box). Each group's reaction buffer holds only this run: 24 bytes
/// per particle in reach instead of per particle.
#[derive(Debug, Clone, Copy)]
struct ReactionWindow {
    start: usize,
    len: usize,
}

impl ReactionWindow {
    /// The circular run of particles every cell of the group can find
    /// neighbours in (at the grid's largest radius, so it holds for any h the
    /// density iteration reaches); the whole box when that is all of them.
    fn of_group(grid: &NeighbourGrid, cells: &[usize]) -> Self {
        let n = grid.n_particles();
        match (cells.first(), cells.last()) {
            (Some(&first), Some(&last)) => grid.reachable_slots(first, last, grid.radius()).map_or(
                Self { start: 0, len: n },
                |(start, len)| Self { start, len },
            ),
            _ => Self { start: 0, len: n },
        }
    }

    /// Index of particle `i` in the buffer, if the window holds it.
    #[inline]
    fn slot(&self, i: usize, n: usize) -> Option<usize> {
        let k = self.offset_of(i, n);
        (k < self.len).then_some(k)
    }

    /// Index of particle `i` in the buffer; past its end (an index panic,
    /// never a wrong slot) when the window does not hold `i`.
    #[inline]
    fn offset_of(&self, i: usize, n: usize) -> usize {
        let k = i + n - self.start;
        if k >= n { k - n } else { k }
    }
}

/// One group's share of the single loop's outputs.
struct GroupOutputs<'a> {
    density: &'a mut [DensityResult],
    force: &'a mut [ForceResult],
    heating: Option<&'a mut [HeatingResult]>,
    alpha: &'a mut [f64],
    /// Reactions given to the particles of `window`.
    received: &'a mut [Vec3],
    window: ReactionWindow,
}

/// The seed's single global loop (Price 2012, §III.B): per cell, the density
/// of each particle on the cached trial list, then its half of every pair
/// force, kept for itself and given (as a reaction) to its neighbour.
///
/// Cells are split into `groups` of consecutive cells, one per thread, each
/// with its own buffers for the reactions it gives; the buffers are then
/// added in group order, so the result is deterministic for a given number of
/// groups but not independent of it.
pub(crate) fn single_loop<K: Kernel>(
    kernel: K,
    context: &DensityContext<'_>,
    groups: &[Vec<usize>],
    outputs: PassOutputs<'_>,
) -> Result<(), PassFailure> {
    let DensityContext {
        grid,
        inputs,
        physics,
    } = *context;
    let n = inputs.mass.len();
    let PassOutputs {
        density,
        force: force_out,
        heating,
        alpha,
        mhd: _,
        cleaning: _,
        potential_rates: _,
        euler_field: _,
    } = outputs;
    let density = split_by_lengths(density, group_lengths(grid, groups));
    let force = split_by_lengths(&mut *force_out, group_lengths(grid, groups));
    let alpha = split_by_lengths(alpha, group_lengths(grid, groups));
    let heating = split_optional(heating, group_lengths(grid, groups));
    let windows: Vec<ReactionWindow> = groups
        .par_iter()
        .map(|cells| ReactionWindow::of_group(grid, cells))
        .collect();
    // Allocated here, on the calling thread, and freed here: buffers made
    // and dropped on worker threads would be kept by their allocator arenas
    // (resident memory that no step reuses).
    let mut reactions: Vec<Vec<Vec3>> = windows.iter().map(|w| vec![Vec3::ZERO; w.len]).collect();
    let mut work: Vec<GroupOutputs<'_>> = Vec::with_capacity(groups.len());
    let slices = density.into_iter().zip(force).zip(alpha);
    for (((((density, force), alpha), heating), received), window) in
        slices.zip(heating).zip(reactions.iter_mut()).zip(&windows)
    {
        work.push(GroupOutputs {
            density,
            force,
            heating,
            alpha,
            received,
            window: *window,
        });
    }
    groups
        .par_iter()
        .zip(work)
        .map(|(cells, out)| {
            let GroupOutputs {
                density,
                force,
                mut heating,
                alpha,
                received,
                window,
            } = out;
            let mut scratch = Scratch::default();
            let first = cells.first().map_or(0, |&c| grid.cell_range(c).start);
            let mut offset = 0;
            for &cell in cells {
                let len = grid.cell_range(cell).len();
                let cell_density = &mut density[offset..offset + len];
                density_cell(
                    kernel,
                    context,
                    cell,
                    &mut scratch,
                    cell_density,
                    |a, d, derivatives, local| {
                        let (new_alpha, p_a) = physics.finish_particle(inputs, a, d, derivatives);
                        let slot = a - first;
                        alpha[slot] = new_alpha;
                        let m_a = inputs.mass[a];
                        let mut result = ForceResult {
                            signal_speed: p_a.sound_speed,
                            ..ForceResult::default()
                        };
                        let mut heat = HeatingResult::default();
                        for nb in local {
                            if nb.r == 0.0 {
                                continue;
                            }
                            let b = nb.index as usize;
                            let r_hat = nb.separation / nb.r;
                            let v_dot_r = (p_a.velocity - inputs.velocity.at(b)).dot(r_hat);
                            let half =
                                half_pair(&p_a, v_dot_r, kernel.dw_dr(nb.r, d.h), physics.force);
                            let m_b = inputs.mass[b];
                            result.acceleration -= (m_b * half.momentum) * r_hat;
                            received[window.offset_of(b, n)] += (m_a * half.momentum) * r_hat;
                            heat.du_pdv += m_b * half.du_pdv;
                            heat.du_viscous += m_b * half.du_viscous;
                            result.signal_speed = result.signal_speed.max(half.signal_speed);
                        }
                        force[slot] = result;
                        if let Some(h) = heating.as_deref_mut() {
                            h[slot] = heat;
                        }
                    },
                )?;
                offset += len;
            }
            Ok(())
        })
        .collect::<Result<(), PassFailure>>()?;
    // Reactions, added in group order for every particle.
    force_out
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, result)| {
            for (window, received) in windows.iter().zip(reactions.iter()) {
                if let Some(k) = window.slot(i, n) {
                    result.acceleration += received[k];
                }
            }
        });
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use sph_core::{Boundary, Domain};

    /// A jittered lattice of `side`^3 particles in the periodic unit box,
    /// renumbered into cell order, with its grid.
    pub(crate) fn lattice_grid(side: usize, cell_size: f64, radius: f64) -> NeighbourGrid {
        let domain = Domain::new(Vec3::ZERO, Vec3::ONE, [Boundary::Periodic; 3]).unwrap();
        let spacing = 1.0 / side as f64;
        let mut state = 12345u64;
        let mut jitter = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.4 * spacing
        };
        let mut positions = Vec::new();
        for k in 0..side {
            for j in 0..side {
                for i in 0..side {
                    let x = Vec3::new(i as f64, j as f64, k as f64) * spacing;
                    positions.push(x + Vec3::new(jitter(), jitter(), jitter()));
                }
            }
        }
        let mut grid =
            NeighbourGrid::build_with_cell_size(&domain, &positions, cell_size, radius).unwrap();
        grid.renumber_to_cell_order();
        grid
    }

    /// Every candidate any cell of a group can meet (at the grid's largest
    /// radius) falls inside the group's reaction window, and the window is
    /// smaller than the box when the box is many cells across (else the
    /// test could pass with whole-box windows).
    #[test]
    fn reaction_windows_hold_every_neighbour_of_their_group() {
        for (side, cell_size, radius) in [(24, 0.1, 0.1), (24, 0.06, 0.13), (10, 0.3, 0.3)] {
            let grid = lattice_grid(side, cell_size, radius);
            let n = grid.n_particles();
            let cells = grid.occupied_cells();
            let per_group = cells.len().div_ceil(crate::MIN_SINGLE_LOOP_GROUPS);
            let mut trial = TrialList::new();
            let mut smaller = false;
            for group in cells.chunks(per_group) {
                let window = ReactionWindow::of_group(&grid, group);
                smaller |= window.len < n;
                for &cell in group {
                    grid.trial_list(cell, grid.radius(), None, &mut trial)
                        .unwrap();
                    for &b in &trial.index {
                        assert!(
                            window.slot(b as usize, n).is_some(),
                            "particle {b} (a candidate of cell {cell}) is outside the window \
                             {window:?} of {n} (side {side}, cells {cell_size}, radius {radius})"
                        );
                    }
                }
            }
            if side == 24 {
                assert!(smaller, "every window is the whole box at side {side}");
            }
        }
    }
}
