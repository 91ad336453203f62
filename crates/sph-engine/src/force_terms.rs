//! The physics modules of the force pass: each is a type that holds its
//! per-evaluation inputs (what the pass reads of a neighbour, by particle
//! index), accumulates its own per-particle sums, adds to the sums every
//! module shares (acceleration, du/dt, signal speed) and writes its own
//! outputs. The pair loop (`passes::force_pass_with`) is written once,
//! generic over a composition of them; the composition is chosen once per
//! evaluation (`passes::force_pass`), so a module that is off costs nothing
//! in the loop and none is checked per pair (SWIFT's per-scheme `iact`
//! functions, PHANTOM's one force pass).
//!
//! A composition is a tuple `(A, B)`: A's terms of a pair are added before
//! B's, which fixes the order of every floating-point sum (the results are
//! bit-identical to the hand-written pass they replaced).
//!
//! * [`Hydro`]: pressure, artificial viscosity and conductivity
//!   (`sph_hydro::force::pair_force`; Price 2012 Eqs. 5, 18-20).
//! * [`Mhd`]: the Maxwell stress, the tensile correction, induction and
//!   artificial resistivity (`sph_mhd::mhd_pair`; Price 2012 Eqs. 4, 6-13),
//!   with its own sub-terms of the field's equations ([`FieldTerms`]):
//!   [`Cleaning`] (the psi gradient, Tricco & Price 2012, and once div B is
//!   complete d(psi/c_h)/dt and c_h in the signal speed) and
//!   [`PotentialDissipation`] (the Euler potentials' dissipation, Price
//!   2012 §IV.B).

use crate::passes::{DensityResult, ForceResult, HeatingResult, MhdOutputs, split_by_lengths};
use sph_cleaning::euler::dissipation_pair;
use sph_cleaning::{
    CleaningParams, CleaningParticle, EulerPotentialParams, gradient_pair, psi_rate,
};
use sph_core::{Mat3, Vec3};
use sph_hydro::force::{ForceParams, ForceParticle, PairGeometry, pair_force};
use sph_mhd::{MagneticVariable, MhdParams, MhdParticle, MhdSide, field_derivatives, mhd_pair};

/// One pair (a, b) as the force pass sees it, from a's side.
pub(crate) struct PairContext<'p> {
    /// Index of the particle whose sums are being made.
    pub a: usize,
    /// Index of its neighbour.
    pub b: usize,
    /// The hydro records of both (density, Omega, velocity, pressure,
    /// signal speed).
    pub hydro_a: &'p ForceParticle,
    pub hydro_b: &'p ForceParticle,
    /// Separation, unit vector and both kernel derivatives.
    pub geometry: &'p PairGeometry,
    /// Whether b is inside a's own support (r < R h_a).
    pub inside_a: bool,
    /// b's mass.
    pub m_b: f64,
}

/// The per-particle sums every module adds to, in composition order.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SharedSums {
    /// Acceleration and signal speed.
    pub force: ForceResult,
    /// The parts of du/dt.
    pub heating: HeatingResult,
}

/// A physics module's terms in the force pass.
pub(crate) trait ForceTerms: Sync {
    /// Its per-particle sums over neighbours.
    type Sums: Copy + Default;
    /// Where it writes its results, for one cell (slices in cell order).
    type Out<'o>: Send;

    /// Before particle a's neighbours are summed.
    #[inline]
    fn start(&self, _hydro_a: &ForceParticle, _shared: &mut SharedSums) {}

    /// Add neighbour b's terms.
    fn pair(&self, pair: &PairContext<'_>, shared: &mut SharedSums, sums: &mut Self::Sums);

    /// After every neighbour: complete particle a (its `k`-th slot in the
    /// cell's outputs).
    fn finish(
        &self,
        a: usize,
        hydro_a: &ForceParticle,
        sums: &Self::Sums,
        shared: &mut SharedSums,
        out: &mut Self::Out<'_>,
        k: usize,
    );

    /// The outputs split into consecutive cells of `lengths` particles.
    fn split<'o>(out: Self::Out<'o>, lengths: &[usize]) -> Vec<Self::Out<'o>>;
}

/// Two modules: A's terms of each pair, then B's.
impl<A: ForceTerms, B: ForceTerms> ForceTerms for (A, B) {
    type Sums = (A::Sums, B::Sums);
    type Out<'o> = (A::Out<'o>, B::Out<'o>);

    #[inline]
    fn start(&self, hydro_a: &ForceParticle, shared: &mut SharedSums) {
        self.0.start(hydro_a, shared);
        self.1.start(hydro_a, shared);
    }

    #[inline]
    fn pair(&self, pair: &PairContext<'_>, shared: &mut SharedSums, sums: &mut Self::Sums) {
        self.0.pair(pair, shared, &mut sums.0);
        self.1.pair(pair, shared, &mut sums.1);
    }

    #[inline]
    fn finish(
        &self,
        a: usize,
        hydro_a: &ForceParticle,
        sums: &Self::Sums,
        shared: &mut SharedSums,
        out: &mut Self::Out<'_>,
        k: usize,
    ) {
        self.0.finish(a, hydro_a, &sums.0, shared, &mut out.0, k);
        self.1.finish(a, hydro_a, &sums.1, shared, &mut out.1, k);
    }

    fn split<'o>(out: Self::Out<'o>, lengths: &[usize]) -> Vec<Self::Out<'o>> {
        A::split(out.0, lengths)
            .into_iter()
            .zip(B::split(out.1, lengths))
            .collect()
    }
}

/// `count` unit outputs (a module that writes only the shared sums).
fn units(lengths: &[usize]) -> Vec<()> {
    vec![(); lengths.len()]
}

/// The hydrodynamic terms: pressure, viscosity, conductivity and the
/// viscous signal speed (Price 2012 Eqs. 5 and 18-20).
pub(crate) struct Hydro<'a> {
    pub params: &'a ForceParams,
    /// The Courant signal speed from both particles of every pair
    /// (`CourantSignal::Pair`), not only a's own over its support.
    pub pair_signal: bool,
}

impl ForceTerms for Hydro<'_> {
    type Sums = ();
    type Out<'o> = ();

    #[inline]
    fn start(&self, hydro_a: &ForceParticle, shared: &mut SharedSums) {
        shared.force.signal_speed = hydro_a.sound_speed;
    }

    #[inline]
    fn pair(&self, pair: &PairContext<'_>, shared: &mut SharedSums, _sums: &mut ()) {
        let terms = pair_force(pair.hydro_a, pair.hydro_b, pair.geometry, self.params);
        let m_b = pair.m_b;
        shared.force.acceleration += m_b * terms.acceleration;
        shared.heating.du_pdv += m_b * terms.du_pdv;
        shared.heating.du_viscous += m_b * terms.du_viscous;
        shared.heating.du_conductive += m_b * terms.du_conductive;
        if self.pair_signal {
            // terms.signal_speed = c_a + beta |v.r| (approaching): swap c_a
            // for the larger of the two sound speeds.
            let (c_a, c_b) = (pair.hydro_a.sound_speed, pair.hydro_b.sound_speed);
            let signal = terms.signal_speed - c_a + c_a.max(c_b);
            shared.force.signal_speed = shared.force.signal_speed.max(signal);
        } else if pair.inside_a {
            shared.force.signal_speed = shared.force.signal_speed.max(terms.signal_speed);
        }
    }

    #[inline]
    fn finish(
        &self,
        _a: usize,
        _hydro_a: &ForceParticle,
        _sums: &(),
        _shared: &mut SharedSums,
        _out: &mut (),
        _k: usize,
    ) {
    }

    fn split<'o>(_out: Self::Out<'o>, lengths: &[usize]) -> Vec<Self::Out<'o>> {
        units(lengths)
    }
}

/// The MHD terms: Maxwell stress with the tensile correction (Price 2012
/// Eqs. 6-10), induction (Eq. 4), artificial resistivity and its heating
/// (Eq. 13), and the difference div B, curl B and |grad B|; `F` adds the
/// further terms of d(B/rho)/dt.
pub(crate) struct Mhd<'a, F> {
    /// B and alpha_B of each particle at the evaluation.
    pub particles: &'a [MhdParticle],
    /// The density pass's Omega (for the difference derivatives).
    pub density: &'a [DensityResult],
    pub params: &'a MhdParams,
    pub field: F,
}

/// The MHD sums of one particle (times m_b).
#[derive(Debug, Clone, Copy)]
pub(crate) struct MhdSums<S> {
    d_b_over_rho: Vec3,
    /// (div B)_sym / rho (Price 2012 Eq. 11).
    div_b_symmetric: f64,
    /// sum m_b grad_a W_ab(h_a) (outer) (B_a - B_b).
    grad_b: Mat3,
    field: S,
}

impl<S: Default> Default for MhdSums<S> {
    /// Zero sums (glam's `Mat3::default()` is the identity, not zero).
    fn default() -> Self {
        Self {
            d_b_over_rho: Vec3::ZERO,
            div_b_symmetric: 0.0,
            grad_b: Mat3::ZERO,
            field: S::default(),
        }
    }
}

/// Both sides of a magnetic pair, for the field sub-terms.
pub(crate) struct MagneticPair<'s> {
    pub side_a: MhdSide<'s>,
    pub side_b: MhdSide<'s>,
    /// v_a - v_b.
    pub v_ab: Vec3,
    pub params: &'s MhdParams,
}

impl<F: FieldTerms> ForceTerms for Mhd<'_, F> {
    type Sums = MhdSums<F::Sums>;
    type Out<'o> = (MhdOutputs<'o>, F::Out<'o>);

    #[inline]
    fn pair(&self, pair: &PairContext<'_>, shared: &mut SharedSums, sums: &mut Self::Sums) {
        // rho and 1/(Omega rho^2) from the hydro records.
        let (p_a, p_b) = (pair.hydro_a, pair.hydro_b);
        let magnetic = MagneticPair {
            side_a: MhdSide {
                mhd: &self.particles[pair.a],
                density: p_a.density,
                inv_omega_rho2: p_a.inv_omega_rho2,
            },
            side_b: MhdSide {
                mhd: &self.particles[pair.b],
                density: p_b.density,
                inv_omega_rho2: p_b.inv_omega_rho2,
            },
            v_ab: p_a.velocity - p_b.velocity,
            params: self.params,
        };
        let terms = mhd_pair(
            &magnetic.side_a,
            &magnetic.side_b,
            magnetic.v_ab,
            pair.geometry,
            self.params,
        );
        let m_b = pair.m_b;
        shared.force.acceleration += m_b * terms.acceleration;
        shared.heating.du_resistive += m_b * terms.du_resistive;
        shared.force.diffusion_rate += m_b * terms.resistive_rate;
        sums.d_b_over_rho += m_b * terms.d_b_over_rho;
        sums.div_b_symmetric += m_b * terms.div_b_symmetric;
        sums.grad_b += terms.grad_b * m_b;
        self.field
            .pair(pair, &magnetic, &mut sums.d_b_over_rho, &mut sums.field);
    }

    #[inline]
    fn finish(
        &self,
        a: usize,
        hydro_a: &ForceParticle,
        sums: &Self::Sums,
        shared: &mut SharedSums,
        out: &mut Self::Out<'_>,
        k: usize,
    ) {
        let done = mhd_completion(
            &self.particles[a],
            hydro_a,
            &self.density[a],
            self.params,
            sums.d_b_over_rho,
            sums.div_b_symmetric,
            &sums.grad_b,
        );
        shared.force.acceleration -= done.correction;
        let (fields, sub) = out;
        fields.evolved_rate[k] = done.rate;
        fields.grad_b_norm[k] = done.grad_b_norm;
        fields.div_b[k] = done.div_b;
        fields.curl_b[k] = done.curl_b;
        let particle = FieldParticle {
            a,
            hydro_a,
            density: &self.density[a],
            div_b: done.div_b,
        };
        self.field.finish(&particle, &sums.field, shared, sub, k);
    }

    fn split<'o>(out: Self::Out<'o>, lengths: &[usize]) -> Vec<Self::Out<'o>> {
        let (fields, sub) = out;
        let lengths_iter = || lengths.iter().copied();
        split_by_lengths(fields.evolved_rate, lengths_iter())
            .into_iter()
            .zip(split_by_lengths(fields.grad_b_norm, lengths_iter()))
            .zip(split_by_lengths(fields.div_b, lengths_iter()))
            .zip(split_by_lengths(fields.curl_b, lengths_iter()))
            .map(
                |(((evolved_rate, grad_b_norm), div_b), curl_b)| MhdOutputs {
                    evolved_rate,
                    grad_b_norm,
                    div_b,
                    curl_b,
                },
            )
            .zip(F::split(sub, lengths))
            .collect()
    }
}

/// What completing a particle's MHD sums gives (both loop forms).
pub(crate) struct MhdCompletion {
    /// f(beta), and the Borve correction (Price 2012 Eq. 10) f(beta) B
    /// (div B)_sym / rho it makes of the summed term, to subtract from the
    /// acceleration.
    pub tensile_factor: f64,
    pub correction: Vec3,
    /// The rate of the evolved variable.
    pub rate: Vec3,
    pub div_b: f64,
    pub curl_b: Vec3,
    pub grad_b_norm: f64,
}

/// Complete particle a's MHD sums (times m_b): `d_b_over_rho` summed
/// d(B/rho)/dt, `div_b_symmetric` (div B)_sym / rho, `grad_b` the
/// difference-gradient sum.
#[inline]
pub(crate) fn mhd_completion(
    own: &MhdParticle,
    hydro_a: &ForceParticle,
    density_a: &DensityResult,
    params: &MhdParams,
    d_b_over_rho: Vec3,
    div_b_symmetric: f64,
    grad_b: &Mat3,
) -> MhdCompletion {
    let f = own.tensile_factor(hydro_a.pressure, params);
    let correction = f * div_b_symmetric * own.b;
    let (div_b, curl_b, grad_b_norm) = field_derivatives(grad_b, density_a.omega, hydro_a.density);
    let rate = match params.variable {
        MagneticVariable::BOverRho => d_b_over_rho,
        // dB/dt = rho d(B/rho)/dt + (B/rho) d rho/dt with the SPH
        // continuity equation d rho/dt = -rho div v, div v the density
        // pass's (the same estimator; `MagneticVariable`).
        MagneticVariable::Field => hydro_a.density * d_b_over_rho - own.b * density_a.div_v,
    };
    MhdCompletion {
        tensile_factor: f,
        correction,
        rate,
        div_b,
        curl_b,
        grad_b_norm,
    }
}

/// The cleaning's completion of a particle once its div B is known:
/// d(psi/c_h)/dt (`sph_cleaning::psi_rate`) and the cleaning speed c_h from
/// the fast speed in its record (its timestep limit).
#[inline]
pub(crate) fn cleaning_completion(
    psi_over_ch: f64,
    div_b: f64,
    density_a: &DensityResult,
    fast_speed: f64,
    params: &CleaningParams,
) -> (f64, f64) {
    let speed = params.cleaning_speed(fast_speed);
    let rate = psi_rate(
        psi_over_ch,
        div_b,
        density_a.div_v,
        speed,
        density_a.h,
        params,
    );
    (rate, speed)
}

/// Particle a as [`Mhd`] completes it, for its field sub-terms' finish.
pub(crate) struct FieldParticle<'p> {
    pub a: usize,
    pub hydro_a: &'p ForceParticle,
    /// The density pass's result (h, Omega, div v).
    pub density: &'p DensityResult,
    /// div B (difference form), complete.
    pub div_b: f64,
}

/// Further terms of the field's equations inside [`Mhd`]'s pair loop (the
/// induction equation's, and fields evolved with B such as psi).
pub(crate) trait FieldTerms: Sync {
    /// Its per-particle sums.
    type Sums: Copy + Default;
    /// Its outputs for one cell.
    type Out<'o>: Send;

    /// Add neighbour b's terms; `d_b_over_rho` is a's sum of d(B/rho)/dt.
    fn pair(
        &self,
        pair: &PairContext<'_>,
        magnetic: &MagneticPair<'_>,
        d_b_over_rho: &mut Vec3,
        sums: &mut Self::Sums,
    );

    /// Write particle a's results (slot `k` of the cell), once its field
    /// derivatives are complete; a module may raise the shared signal speed
    /// (its timestep limit).
    fn finish(
        &self,
        particle: &FieldParticle<'_>,
        sums: &Self::Sums,
        shared: &mut SharedSums,
        out: &mut Self::Out<'_>,
        k: usize,
    );

    /// The outputs split into cells.
    fn split<'o>(out: Self::Out<'o>, lengths: &[usize]) -> Vec<Self::Out<'o>>;
}

/// The induction equation alone.
pub(crate) struct InductionOnly;

impl FieldTerms for InductionOnly {
    type Sums = ();
    type Out<'o> = ();

    #[inline]
    fn pair(&self, _: &PairContext<'_>, _: &MagneticPair<'_>, _: &mut Vec3, _: &mut ()) {}

    #[inline]
    fn finish(&self, _: &FieldParticle<'_>, _: &(), _: &mut SharedSums, _: &mut (), _: usize) {}

    fn split<'o>(_out: Self::Out<'o>, lengths: &[usize]) -> Vec<Self::Out<'o>> {
        units(lengths)
    }
}

/// Two sets of field terms: A's, then B's.
impl<A: FieldTerms, B: FieldTerms> FieldTerms for (A, B) {
    type Sums = (A::Sums, B::Sums);
    type Out<'o> = (A::Out<'o>, B::Out<'o>);

    #[inline]
    fn pair(
        &self,
        pair: &PairContext<'_>,
        magnetic: &MagneticPair<'_>,
        d_b_over_rho: &mut Vec3,
        sums: &mut Self::Sums,
    ) {
        self.0.pair(pair, magnetic, d_b_over_rho, &mut sums.0);
        self.1.pair(pair, magnetic, d_b_over_rho, &mut sums.1);
    }

    #[inline]
    fn finish(
        &self,
        particle: &FieldParticle<'_>,
        sums: &Self::Sums,
        shared: &mut SharedSums,
        out: &mut Self::Out<'_>,
        k: usize,
    ) {
        self.0.finish(particle, &sums.0, shared, &mut out.0, k);
        self.1.finish(particle, &sums.1, shared, &mut out.1, k);
    }

    fn split<'o>(out: Self::Out<'o>, lengths: &[usize]) -> Vec<Self::Out<'o>> {
        A::split(out.0, lengths)
            .into_iter()
            .zip(B::split(out.1, lengths))
            .collect()
    }
}

/// Constrained hyperbolic/parabolic cleaning's -grad psi / rho in
/// d(B/rho)/dt (Tricco & Price 2012; Price 2012 §IV.C): psi =
/// (psi/c_h) c_h, with c_h from the fast speed in the hydro record; and,
/// once div B is complete, d(psi/c_h)/dt (`sph_cleaning::psi_rate`,
/// Tricco, Price & Bate 2016) and c_h in the signal speed, its timestep
/// limit.
pub(crate) struct Cleaning<'a> {
    /// The predicted psi/c_h of each particle.
    pub psi_over_ch: &'a [f64],
    pub params: &'a CleaningParams,
}

impl FieldTerms for Cleaning<'_> {
    type Sums = ();
    /// d(psi/c_h)/dt.
    type Out<'o> = &'o mut [f64];

    #[inline]
    fn pair(
        &self,
        pair: &PairContext<'_>,
        _magnetic: &MagneticPair<'_>,
        d_b_over_rho: &mut Vec3,
        _sums: &mut (),
    ) {
        let side = |i: usize, hydro: &ForceParticle| CleaningParticle {
            psi: self.psi_over_ch[i] * self.params.cleaning_speed(hydro.sound_speed),
            inv_omega_rho2: hydro.inv_omega_rho2,
        };
        *d_b_over_rho += pair.m_b
            * gradient_pair(
                &side(pair.a, pair.hydro_a),
                &side(pair.b, pair.hydro_b),
                pair.geometry,
                self.params.conjugacy,
            );
    }

    #[inline]
    fn finish(
        &self,
        particle: &FieldParticle<'_>,
        _sums: &(),
        shared: &mut SharedSums,
        out: &mut &mut [f64],
        k: usize,
    ) {
        let (rate, speed) = cleaning_completion(
            self.psi_over_ch[particle.a],
            particle.div_b,
            particle.density,
            particle.hydro_a.sound_speed,
            self.params,
        );
        shared.force.signal_speed = shared.force.signal_speed.max(speed);
        out[k] = rate;
    }

    fn split<'o>(out: Self::Out<'o>, lengths: &[usize]) -> Vec<Self::Out<'o>> {
        split_by_lengths(out, lengths.iter().copied())
    }
}

/// The Euler potentials' artificial dissipation (Price 2012 Eq. 13 for a
/// scalar, with the resistive signal speed): d/dt of both remainders.
pub(crate) struct PotentialDissipation<'a> {
    /// The predicted potentials (remainders beyond the background).
    pub potentials: &'a [[f64; 2]],
    pub params: &'a EulerPotentialParams,
}

impl FieldTerms for PotentialDissipation<'_> {
    type Sums = [f64; 2];
    type Out<'o> = &'o mut [[f64; 2]];

    #[inline]
    fn pair(
        &self,
        pair: &PairContext<'_>,
        magnetic: &MagneticPair<'_>,
        _d_b_over_rho: &mut Vec3,
        sums: &mut [f64; 2],
    ) {
        let v_sig = magnetic.params.resistive_signal_speed.speed(
            &magnetic.side_a,
            &magnetic.side_b,
            magnetic.v_ab,
            pair.geometry.r_hat,
        );
        // The remainders only: the background is linear, its Laplacian
        // zero (its SPH estimate on disordered particles is not).
        let (pa, pb) = (self.potentials[pair.a], self.potentials[pair.b]);
        let (p_a, p_b) = (pair.hydro_a, pair.hydro_b);
        let rates = dissipation_pair(
            [pa[0] - pb[0], pa[1] - pb[1]],
            self.params.dissipation * v_sig,
            pair.geometry,
            [
                p_a.inv_omega_rho2 * p_a.density,
                p_b.inv_omega_rho2 * p_b.density,
            ],
        );
        sums[0] += pair.m_b * rates[0];
        sums[1] += pair.m_b * rates[1];
    }

    #[inline]
    fn finish(
        &self,
        _particle: &FieldParticle<'_>,
        sums: &[f64; 2],
        _shared: &mut SharedSums,
        out: &mut &mut [[f64; 2]],
        k: usize,
    ) {
        out[k] = *sums;
    }

    fn split<'o>(out: Self::Out<'o>, lengths: &[usize]) -> Vec<Self::Out<'o>> {
        split_by_lengths(out, lengths.iter().copied())
    }
}

#[cfg(test)]
mod tests {
    use crate::passes::test_support::lattice_grid;
    use crate::passes::{
        DensityResult, ForceInputs, ForceOutputs, ForceResult, MhdInputs, MhdOutputs, force_pass,
    };
    use sph_core::Vec3;
    use sph_hydro::eos::EquationOfState;
    use sph_hydro::force::{ForceParams, ForceParticle};
    use sph_kernels::{CubicM4, Kernel};
    use sph_mhd::{MhdParams, MhdParticle};

    /// The force pass over a jittered 10^3 lattice with velocities, for the
    /// hydro module alone and for hydro + MHD with the field `b` at every
    /// particle (and alpha_B = 0.5): the accelerations, signal speeds and
    /// (with MHD) d(B/rho)/dt.
    fn evaluate(b: Option<Vec3>) -> (Vec<ForceResult>, Vec<Vec3>) {
        evaluate_active(b, None)
    }

    /// [`evaluate`] for the particles `active` marks (all when `None`); the
    /// others' outputs start (and should stay) at a sentinel.
    fn evaluate_active(b: Option<Vec3>, active: Option<&[bool]>) -> (Vec<ForceResult>, Vec<Vec3>) {
        let kernel = CubicM4;
        let side = 10;
        let h = 1.2 / side as f64;
        let grid = lattice_grid(side, kernel.support(h) * 1.05, kernel.support(h) * 1.1);
        let n = grid.n_particles();
        let eos = EquationOfState::Adiabatic { gamma: 5.0 / 3.0 };
        let particles: Vec<ForceParticle> = (0..n)
            .map(|i| {
                let phase = i as f64 * 0.618;
                let velocity = Vec3::new(phase.sin(), (1.7 * phase).cos(), 0.3) * 0.1;
                let (rho, u) = (1.0 + 0.1 * phase.cos(), 1.5);
                ForceParticle::new(velocity, h, rho, 1.0, eos.state(rho, u), 1.0, u)
            })
            .collect();
        let mass = vec![1.0 / n as f64; n];
        let support = vec![kernel.support(h); n];
        let cells = grid.occupied_cells();
        let params = ForceParams::default();
        let mut force = vec![SENTINEL; n];
        let mhd_params = MhdParams::default();
        let magnetic: Vec<MhdParticle> = (0..n)
            .map(|_| MhdParticle {
                b: b.unwrap_or(Vec3::ZERO),
                alpha_b: 0.5,
            })
            .collect();
        let density = vec![
            DensityResult {
                h,
                omega: 1.0,
                ..DensityResult::default()
            };
            n
        ];
        let (mut rate, mut norm, mut div, mut curl) = (
            vec![Vec3::splat(-1.0); n],
            vec![0.0; n],
            vec![0.0; n],
            vec![Vec3::ZERO; n],
        );
        let inputs = ForceInputs {
            particles: &particles,
            mass: &mass,
            support: &support,
            mhd: b.map(|_| MhdInputs {
                particles: &magnetic,
                density: &density,
                params: &mhd_params,
                cleaning: None,
                euler: None,
            }),
            active,
            pair_signal: false,
        };
        let outputs = ForceOutputs {
            force: &mut force,
            heating: None,
            mhd: b.map(|_| MhdOutputs {
                evolved_rate: &mut rate,
                grad_b_norm: &mut norm,
                div_b: &mut div,
                curl_b: &mut curl,
            }),
            psi_rates: None,
            potential_rates: None,
        };
        force_pass(kernel, &grid, &cells, &inputs, &params, outputs).unwrap();
        (force, rate)
    }

    /// The value an output slot holds before the pass.
    const SENTINEL: ForceResult = ForceResult {
        acceleration: Vec3::splat(-1.0),
        signal_speed: -1.0,
        diffusion_rate: -1.0,
    };

    /// The pass over an active subset (every third particle, with MHD):
    /// each active particle's results are bit for bit those of the pass
    /// over all (its neighbours, active or not, are read alike), and an
    /// inactive particle's outputs are untouched.
    #[test]
    fn a_pass_over_an_active_subset_gives_the_active_particles_results() {
        let field = Some(Vec3::new(0.3, 0.1, -0.2));
        let (all, all_rates) = evaluate(field);
        let active: Vec<bool> = (0..all.len()).map(|i| i % 3 == 0).collect();
        let (some, some_rates) = evaluate_active(field, Some(&active));
        for i in 0..all.len() {
            if active[i] {
                assert_eq!(some[i].acceleration, all[i].acceleration, "particle {i}");
                assert_eq!(some[i].signal_speed, all[i].signal_speed, "particle {i}");
                assert_eq!(some_rates[i], all_rates[i], "particle {i}");
            } else {
                assert_eq!(some[i].acceleration, SENTINEL.acceleration, "particle {i}");
                assert_eq!(some_rates[i], Vec3::splat(-1.0), "particle {i}");
            }
        }
    }

    /// A module adds to the shared sums only what its terms are: with B = 0
    /// the MHD module adds exact zeros, so hydro + MHD gives the hydro
    /// module's accelerations bit for bit (and no d(B/rho)/dt); with a
    /// field it changes them (the negative control: the comparison sees
    /// the module).
    #[test]
    fn a_module_with_nothing_to_add_leaves_the_hydro_sums_bit_identical() {
        let (hydro, _) = evaluate(None);
        let (zero_field, rates) = evaluate(Some(Vec3::ZERO));
        for (i, (h, z)) in hydro.iter().zip(&zero_field).enumerate() {
            assert_eq!(h.acceleration, z.acceleration, "particle {i}");
            assert_eq!(h.signal_speed, z.signal_speed, "particle {i}");
            assert_eq!(rates[i], Vec3::ZERO, "particle {i}");
        }
        let (field, rates) = evaluate(Some(Vec3::new(0.3, 0.1, -0.2)));
        let changed = hydro
            .iter()
            .zip(&field)
            .filter(|(h, f)| h.acceleration != f.acceleration)
            .count();
        assert!(
            changed > hydro.len() / 2,
            "a field changed {changed} accelerations"
        );
        assert!(rates.iter().any(|r| *r != Vec3::ZERO));
    }
}
