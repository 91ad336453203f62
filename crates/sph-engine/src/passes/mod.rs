//! The loops over cells, particles and neighbours: the only ones in phantom-rs.
//!
//! Particles are kept in neighbour-grid cell order, so each cell's particles
//! are a contiguous index range and every pass writes disjoint slices: no
//! atomics, no locks, no unsafe. Each cell builds ONE trial list shared by its
//! particles (Price 2012, §III.B, design choice 3); each particle first copies
//! the candidates inside its reach into a short local list, so the
//! Newton-Raphson iterations for h touch only those.

mod density;
mod force;
mod single_loop;

use density::density_cell;
pub(crate) use density::{
    CleaningRecordsOutput, DensityOutputs, GravityZetaOutput, MhdRecordsOutput, density_pass,
};
pub(crate) use force::{ForceOutputs, force_pass};
pub(crate) use single_loop::single_loop;

use crate::force_terms::{
    Cleaning, ForceTerms, Hydro, InductionOnly, Mhd, PairContext, PotentialDissipation, SharedSums,
};
use rayon::prelude::*;
use sph_cleaning::{CleaningParams, EulerPotentialParams};
use sph_core::Vec3;
use sph_hydro::density::{
    DensitySums, HSolveOutcome, SmoothingLengthSolver, VelocityDerivatives, density_from_h, omega,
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
#[derive(Debug, Clone, Copy, Default, PartialEq)]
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
    /// The explicit diffusion's rate lambda (1/time) of the particle's own
    /// value: the artificial resistivity's (`sph_mhd::MhdPairTerms::
    /// resistive_rate` summed), which `TimestepFactors::limit` bounds.
    pub diffusion_rate: f64,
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
    pub evolved_rate: &'a mut [Vec3],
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
            evolved_rate: self.evolved_rate,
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
    /// Another rank's pass failed for good (a distributed run).
    OnAnotherRank {
        rank: usize,
    },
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
    /// The particles whose h and density the pass solves (`None`: all); an
    /// inactive particle is only a neighbour, its outputs are left as they
    /// were and it is not visited. (An active particle's result is that of
    /// the pass over all unless its cell's trial list had to grow for a
    /// particle the subset skips: the h iteration's bracket is the reach.)
    pub active: Option<&'a [bool]>,
    /// With individual timesteps: the bins, for the neighbour limiter.
    pub bins: Option<BinNeighbours<'a>>,
}

/// The timestep bins of the particles and, filled by the density pass, the
/// deepest bin among each particle's neighbours (Saitoh & Makino 2009's
/// limiter; `time_bins`). For each active particle a and each neighbour b
/// within its support, b's entry takes a's bin and a's takes b's; a maximum
/// is the same in any order, so the result does not depend on the threads.
#[derive(Clone, Copy)]
pub(crate) struct BinNeighbours<'a> {
    pub bins: &'a [u8],
    pub deepest: &'a [std::sync::atomic::AtomicU8],
}

impl BinNeighbours<'_> {
    /// Particle `a` (active) and its neighbours `local` see each other's bins.
    fn meet(&self, a: usize, local: &[Local]) {
        use std::sync::atomic::Ordering::Relaxed;
        let bin_a = self.bins[a];
        let mut deepest = 0u8;
        for n in local {
            let b = n.index as usize;
            self.deepest[b].fetch_max(bin_a, Relaxed);
            deepest = deepest.max(self.bins[b]);
        }
        self.deepest[a].fetch_max(deepest, Relaxed);
    }
}

/// A time span of each particle: one for all (a global step) or each its
/// own (individual timesteps: how far a particle's evolved fields are
/// predicted from its half-kicked state to the evaluation, t - t_mid, and
/// the step its switches evolve over).
#[derive(Debug, Clone, Copy)]
pub(crate) enum TimeSpans<'a> {
    Uniform(f64),
    PerParticle(&'a [f64]),
}

impl TimeSpans<'_> {
    /// Particle `i`'s span.
    #[inline]
    pub fn at(&self, i: usize) -> f64 {
        match self {
            TimeSpans::Uniform(dt) => *dt,
            TimeSpans::PerParticle(dt) => dt[i],
        }
    }

    /// A field of particle `i` predicted over its span: `value + rate dt`,
    /// or `value` itself for a fixed particle (which has no rates of its
    /// own). The one prediction every evolved field uses.
    #[inline]
    pub fn predict<T>(&self, i: usize, value: T, rate: T, fixed: bool) -> T
    where
        T: std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
    {
        if fixed {
            value
        } else {
            value + rate * self.at(i)
        }
    }
}

/// v + a dt of each particle at the start of the step, formed where it is
/// read instead of stored (a fixed particle keeps its own v): the passes
/// already load a for d(div v)/dt, and the copy would cost 24 bytes per
/// particle.
#[derive(Clone, Copy)]
pub(crate) struct PredictedVelocity<'a> {
    pub velocity: &'a [Vec3],
    pub acceleration: &'a [Vec3],
    pub dt: TimeSpans<'a>,
    pub fixed: Option<&'a [bool]>,
}

impl PredictedVelocity<'_> {
    /// The predicted velocity of particle `i`.
    #[inline]
    pub fn at(&self, i: usize) -> Vec3 {
        let fixed = self.fixed.is_some_and(|f| f[i]);
        self.dt
            .predict(i, self.velocity[i], self.acceleration[i], fixed)
    }
}

/// The magnetic inputs of a pass, in cell order.
#[derive(Clone, Copy)]
pub(crate) struct MagneticInputs<'a> {
    /// B/rho or B (`params.variable`) at the start of the step: the
    /// prediction is made where it is used (no predicted copy of the
    /// array), with the rates the force pass will overwrite
    /// ([`MhdOutputs::evolved_rate`]).
    pub evolved: &'a [Vec3],
    pub predict_dt: TimeSpans<'a>,
    pub alpha_b: &'a [f64],
    pub params: &'a MhdParams,
    /// psi/c_h at the start of the step (the cleaning's density module
    /// predicts it into the force pass's records) and the cleaning
    /// parameters, with cleaning.
    pub cleaning: Option<(&'a [f64], &'a CleaningParams)>,
}

impl MagneticInputs<'_> {
    /// The evolved variable of particle `a` predicted to the evaluation
    /// with its previous `rate` (a fixed particle keeps its own).
    #[inline]
    pub fn predicted_evolved(&self, a: usize, rate: Vec3, fixed: bool) -> Vec3 {
        self.predict_dt.predict(a, self.evolved[a], rate, fixed)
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
    pub fn get(&self, i: usize) -> f64 {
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
    pub switch_dt: TimeSpans<'a>,
    /// The Courant signal speed from both particles of each pair.
    pub pair_signal: bool,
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
            self.switch_dt.at(a),
        );
        let particle =
            ForceParticle::new(inputs.velocity.at(a), d.h, rho, d.omega, thermo, alpha, u);
        (alpha, particle)
    }

    /// The force record of a particle the pass does not solve (an inactive
    /// one): its last evaluation's h and Omega (`d`), its `alpha`, and its
    /// velocity and internal energy predicted to the evaluation.
    #[inline]
    pub fn predicted_record(
        &self,
        inputs: &PassInputs<'_>,
        a: usize,
        d: &DensityResult,
        alpha: f64,
    ) -> ForceParticle {
        let u = inputs.internal_energy.map_or(0.0, |u| u[a]);
        let rho = d.density(inputs.mass[a], self.solver.hfact);
        let thermo = self.eos.state(rho, u);
        ForceParticle::new(inputs.velocity.at(a), d.h, rho, d.omega, thermo, alpha, u)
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

/// Whether particle `a` is evaluated by a pass over the subset `active`
/// (`None`: every particle is).
#[inline]
pub(crate) fn is_active(active: Option<&[bool]>, a: usize) -> bool {
    active.is_none_or(|active| active[a])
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
    /// The particles the pass evaluates (`None`: all). An inactive particle
    /// takes part only as a neighbour, read from its record as given (its
    /// state predicted to the evaluation, for individual timesteps); its
    /// outputs are left as they were, and a cell without an active
    /// particle is skipped.
    pub active: Option<&'a [bool]>,
    /// The Courant signal speed from both particles of each pair
    /// (`CourantSignal::Pair`).
    pub pair_signal: bool,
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
    /// Self-gravity's zeta/Omega (two-pass form, with the grad-h term).
    pub gravity_zeta: Option<GravityZetaOutput<'a>>,
}

/// Particle sets for the passes' unit tests.
#[cfg(test)]
pub(crate) mod test_support {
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
}
