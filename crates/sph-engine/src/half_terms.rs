//! The physics modules of the single loop beyond hydrodynamics: each
//! particle, as soon as its density has converged, forms its half of every
//! pair (the terms that carry its own kernel gradient over Omega rho^2),
//! keeps its share and gives the neighbour the reaction (Price 2012
//! §III.B). The loop (`passes::single_loop`) is written once, generic over
//! [`HalfTerms`]: [`HydroOnly`] adds nothing to the hydrodynamic halves,
//! [`MhdHalves`] adds the MHD ones (`sph_mhd::mhd_half_pair`) and the
//! cleaning's gradient of psi (`sph_cleaning::gradient_half`).
//!
//! A half may read of its neighbour only what is known at the start of the
//! step: B (so the field itself must be the evolved variable,
//! `sph_core::MagneticVariable::Field`), alpha_B and v, never its density;
//! `Physics::single_loop_refusal` is where that rule is written.

use crate::force_terms::{cleaning_completion, mhd_completion};
use crate::passes::split_by_lengths;
use crate::passes::{DensityResult, ForceResult, HeatingResult, MagneticInputs, MhdOutputs};
use sph_cleaning::{CleaningParticle, gradient_half};
use sph_core::{MagneticVariable, Mat3, Vec3};
use sph_hydro::force::ForceParticle;
use sph_mhd::{MhdParticle, MhdSide, mhd_half_pair};

/// One pair from the side of the particle whose half is being formed.
pub(crate) struct Half<'p> {
    /// The neighbour.
    pub b: usize,
    /// v_a - v_b.
    pub v_ab: Vec3,
    /// Unit vector from b to a.
    pub r_hat: Vec3,
    /// dW/dr(r_ab, h_a).
    pub f_a: f64,
    pub m_a: f64,
    pub m_b: f64,
    /// a's hydrodynamic record.
    pub hydro_a: &'p ForceParticle,
}

/// What a particle's halves add to its own sums and give its neighbours.
pub(crate) trait HalfTerms: Sync {
    /// What a half gives the neighbour besides the acceleration.
    type Reaction: Copy + Default + Send + Sync + Accumulate;
    /// a's own record for its halves.
    type Own;
    /// a's sums over its neighbours.
    type Sums: Default;
    /// What completing a's received reactions needs of a.
    type Scale: Copy + Default + Send + Sync;
    /// Every particle's outputs (cell order).
    type Whole<'o>: Send;
    /// Whether reactions on particles of the giver's own cell group go
    /// straight into their outputs ([`HalfTerms::gather`], `receive`)
    /// instead of through the group's buffer: less memory (the buffer then
    /// holds only other groups' particles), some 5-8% more time (measured
    /// on PHANTOM's state). Hydro alone keeps the buffer, whose memory is
    /// below PHANTOM's already; MHD, whose buffer slots are 64 bytes, does
    /// not.
    const DIRECT_OWN_REACTIONS: bool;
    /// One group's outputs.
    type Out<'o>: Send;

    /// a's record; may refine its hydrodynamic record (the fast speed in
    /// place of the sound speed). `slot` is a's index in the group's outputs.
    fn own(
        &self,
        a: usize,
        hydro_a: &mut ForceParticle,
        out: &Self::Out<'_>,
        slot: usize,
    ) -> Self::Own;

    /// a's half of `pair`: into a's acceleration, heating and sums, and the
    /// reaction (acceleration, the rest) for b.
    fn half(&self, own: &Self::Own, pair: &Half<'_>, shares: HalfShares<'_, Self>);

    /// After every neighbour: complete a's own share into its outputs,
    /// with what it gathered (the loop has added the acceleration and the
    /// heating).
    #[allow(clippy::too_many_arguments)]
    fn finish(
        &self,
        own: &Self::Own,
        hydro_a: &ForceParticle,
        density_a: &DensityResult,
        sums: &Self::Sums,
        result: &mut ForceResult,
        out: &mut Self::Out<'_>,
        slot: usize,
    ) -> Self::Scale;

    /// Before the loop: zero the output slots in which a particle gathers
    /// what its own group gives it before it finishes ([`HalfTerms::gather`]).
    fn clear(whole: &mut Self::Whole<'_>);

    /// Gather `received` for particle `slot` of `out`, which has not
    /// finished (its `finish` completes it).
    fn gather(
        &self,
        received: &Self::Reaction,
        force: &mut ForceResult,
        heating: Option<&mut HeatingResult>,
        out: &mut Self::Out<'_>,
        slot: usize,
    );

    /// The outputs split into groups of `lengths` particles.
    fn split<'s>(whole: &'s mut Self::Whole<'_>, lengths: &[usize]) -> Vec<Self::Out<'s>>;

    /// Complete particle `a` (slot `slot` of `out`) with what it received
    /// (summed in group order), scaled by its own `scale`.
    #[allow(clippy::too_many_arguments)]
    fn receive(
        &self,
        a: usize,
        received: &Self::Reaction,
        scale: &Self::Scale,
        force: &mut ForceResult,
        heating: Option<&mut HeatingResult>,
        out: &mut Self::Out<'_>,
        slot: usize,
    );
}

/// A reaction that sums with another of its kind.
pub(crate) trait Accumulate {
    fn accumulate(&mut self, other: &Self);
}

impl Accumulate for () {
    #[inline]
    fn accumulate(&mut self, _: &()) {}
}

/// Where a half adds its terms: a's own acceleration, heating and sums, and
/// the reaction it gives b.
pub(crate) struct HalfShares<'s, T: HalfTerms + ?Sized> {
    pub acceleration: &'s mut Vec3,
    /// a's explicit diffusion rate (`ForceResult::diffusion_rate`).
    pub diffusion_rate: &'s mut f64,
    pub heating: &'s mut HeatingResult,
    pub sums: &'s mut T::Sums,
    pub reaction_acceleration: &'s mut Vec3,
    pub reaction: &'s mut T::Reaction,
}

/// Hydrodynamics alone: the loop's own halves, nothing more.
pub(crate) struct HydroOnly;

impl HalfTerms for HydroOnly {
    type Reaction = ();
    type Own = ();
    type Sums = ();
    type Scale = ();
    type Whole<'o> = ();
    type Out<'o> = ();
    const DIRECT_OWN_REACTIONS: bool = false;

    #[inline]
    fn own(&self, _: usize, _: &mut ForceParticle, _: &(), _: usize) {}

    #[inline]
    fn half(&self, _: &(), _: &Half<'_>, _: HalfShares<'_, Self>) {}

    #[inline]
    fn finish(
        &self,
        _: &(),
        _: &ForceParticle,
        _: &DensityResult,
        _: &(),
        _: &mut ForceResult,
        _: &mut (),
        _: usize,
    ) {
    }

    fn clear(_: &mut ()) {}

    #[inline]
    fn gather(
        &self,
        _: &(),
        _: &mut ForceResult,
        _: Option<&mut HeatingResult>,
        _: &mut (),
        _: usize,
    ) {
    }

    fn split(_: &mut (), lengths: &[usize]) -> Vec<()> {
        vec![(); lengths.len()]
    }

    #[inline]
    fn receive(
        &self,
        _: usize,
        _: &(),
        _: &(),
        _: &mut ForceResult,
        _: Option<&mut HeatingResult>,
        _: &mut (),
        _: usize,
    ) {
    }
}

/// The MHD halves (with the cleaning's, when it is on). B of every particle
/// is predicted to the evaluation before the loop starts, so a half reads a
/// neighbour's B from there while the loop overwrites the rates the
/// prediction used.
pub(crate) struct MhdHalves<'a> {
    pub magnetic: MagneticInputs<'a>,
    /// B of every particle at the evaluation.
    pub field: &'a [Vec3],
    /// Fixed boundary particles (they keep their psi/c_h).
    pub fixed: Option<&'a [bool]>,
}

/// a's MHD record for its halves.
pub(crate) struct MhdOwn {
    record: MhdParticle,
    /// psi/c_h at the evaluation and psi with rho, Omega (with cleaning).
    psi_over_ch: f64,
    cleaning: Option<CleaningParticle>,
}

/// a's MHD sums (times m_b).
#[derive(Clone, Copy)]
pub(crate) struct MhdHalfSums {
    d_b_over_rho: Vec3,
    div_b_symmetric: f64,
    grad_b: Mat3,
}

impl Default for MhdHalfSums {
    /// Zero sums (glam's `Mat3::default()` is the identity).
    fn default() -> Self {
        Self {
            d_b_over_rho: Vec3::ZERO,
            div_b_symmetric: 0.0,
            grad_b: Mat3::ZERO,
        }
    }
}

/// What a particle receives from its neighbours' MHD halves (times m_a):
/// d(B/rho)/dt (resistivity, cleaning), its (div B)_sym / rho part and
/// resistive heating.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct MhdReaction {
    d_b_over_rho: Vec3,
    div_b_symmetric: f64,
    du_resistive: f64,
    /// The resistivity's diffusion rate before the factor rho_b.
    diffusion_rate: f64,
}

impl Accumulate for MhdReaction {
    #[inline]
    fn accumulate(&mut self, other: &Self) {
        self.d_b_over_rho += other.d_b_over_rho;
        self.div_b_symmetric += other.div_b_symmetric;
        self.du_resistive += other.du_resistive;
        self.diffusion_rate += other.diffusion_rate;
    }
}

/// What the received terms need of a particle besides its B: f(beta) of
/// the Borve correction and rho, which turns d(B/rho)/dt into dB/dt.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct MhdScale {
    tensile_factor: f64,
    density: f64,
}

/// The MHD outputs of every particle and d(psi/c_h)/dt (with cleaning): on
/// entry the previous rates of psi/c_h, read by each particle before its own
/// is written.
pub(crate) struct MhdWhole<'o> {
    pub fields: MhdOutputs<'o>,
    pub psi_rates: Option<&'o mut [f64]>,
}

impl HalfTerms for MhdHalves<'_> {
    type Reaction = MhdReaction;
    type Own = MhdOwn;
    type Sums = MhdHalfSums;
    type Scale = MhdScale;
    type Whole<'o> = MhdWhole<'o>;
    type Out<'o> = MhdWhole<'o>;
    const DIRECT_OWN_REACTIONS: bool = true;

    #[inline]
    fn own(
        &self,
        a: usize,
        hydro_a: &mut ForceParticle,
        out: &MhdWhole<'_>,
        slot: usize,
    ) -> MhdOwn {
        let record = MhdParticle {
            b: self.field[a],
            alpha_b: self.magnetic.alpha_b[a],
        };
        // As the density module of the two-pass form makes the record.
        hydro_a.sound_speed = record.fast_speed(hydro_a.sound_speed, hydro_a.density);
        let (psi_over_ch, cleaning) = match (self.magnetic.cleaning, &out.psi_rates) {
            // The previous rate, read before `finish` writes the new one.
            (Some((psi, params)), Some(rates)) => {
                let fixed = self.fixed.is_some_and(|f| f[a]);
                let psi_over_ch = self
                    .magnetic
                    .predict_dt
                    .predict(a, psi[a], rates[slot], fixed);
                let particle = CleaningParticle {
                    psi: psi_over_ch * params.cleaning_speed(hydro_a.sound_speed),
                    inv_omega_rho2: hydro_a.inv_omega_rho2,
                };
                (psi_over_ch, Some(particle))
            }
            _ => (0.0, None),
        };
        MhdOwn {
            record,
            psi_over_ch,
            cleaning,
        }
    }

    #[inline]
    fn half(&self, own: &MhdOwn, pair: &Half<'_>, shares: HalfShares<'_, Self>) {
        let side_a = MhdSide {
            mhd: &own.record,
            density: pair.hydro_a.density,
            inv_omega_rho2: pair.hydro_a.inv_omega_rho2,
        };
        let b = MhdParticle {
            b: self.field[pair.b],
            alpha_b: self.magnetic.alpha_b[pair.b],
        };
        let t = mhd_half_pair(
            &side_a,
            &b,
            pair.v_ab,
            pair.r_hat,
            pair.f_a,
            self.magnetic.params,
        );
        let (m_a, m_b) = (pair.m_a, pair.m_b);
        *shares.acceleration += m_b * t.acceleration;
        *shares.reaction_acceleration -= m_a * t.acceleration;
        shares.heating.du_resistive += m_b * t.du_resistive;
        *shares.diffusion_rate += m_b * t.resistive_rate;
        let (sums, reaction) = (shares.sums, shares.reaction);
        reaction.du_resistive += m_a * t.du_resistive;
        reaction.diffusion_rate += m_a * t.reaction_resistive_rate;
        sums.d_b_over_rho += m_b * t.d_b_over_rho;
        reaction.d_b_over_rho += m_a * t.reaction_d_b_over_rho;
        sums.div_b_symmetric += m_b * t.div_b_symmetric;
        reaction.div_b_symmetric -= m_a * t.div_b_symmetric;
        sums.grad_b += t.grad_b * m_b;
        if let Some(c) = &own.cleaning {
            let g = gradient_half(c, pair.f_a, pair.r_hat);
            sums.d_b_over_rho += m_b * g;
            reaction.d_b_over_rho -= m_a * g;
        }
    }

    #[inline]
    fn finish(
        &self,
        own: &MhdOwn,
        hydro_a: &ForceParticle,
        density_a: &DensityResult,
        sums: &MhdHalfSums,
        result: &mut ForceResult,
        out: &mut MhdWhole<'_>,
        slot: usize,
    ) -> MhdScale {
        debug_assert_eq!(self.magnetic.params.variable, MagneticVariable::Field);
        let done = mhd_completion(
            &own.record,
            hydro_a,
            density_a,
            self.magnetic.params,
            sums.d_b_over_rho,
            sums.div_b_symmetric,
            &sums.grad_b,
        );
        // What the group gave a before it finished, completed with a's own
        // rho and f(beta) as `receive` does.
        let (gathered_rate, gathered_div) = (out.fields.evolved_rate[slot], out.fields.div_b[slot]);
        result.acceleration -= done.correction;
        result.acceleration -= done.tensile_factor * gathered_div * own.record.b;
        out.fields.evolved_rate[slot] = done.rate + hydro_a.density * gathered_rate;
        out.fields.grad_b_norm[slot] = done.grad_b_norm;
        out.fields.div_b[slot] = done.div_b;
        out.fields.curl_b[slot] = done.curl_b;
        if let (Some((_, params)), Some(rates)) =
            (self.magnetic.cleaning, out.psi_rates.as_deref_mut())
        {
            let (rate, speed) = cleaning_completion(
                own.psi_over_ch,
                done.div_b,
                density_a,
                hydro_a.sound_speed,
                params,
            );
            result.signal_speed = result.signal_speed.max(speed);
            rates[slot] = rate;
        }
        MhdScale {
            tensile_factor: done.tensile_factor,
            density: hydro_a.density,
        }
    }

    /// Before it finishes, a particle's dB/dt slot gathers d(B/rho)/dt and
    /// its div B slot (div B)_sym / rho, as received (the heating slot the
    /// resistive heating; the loop clears that).
    fn clear(whole: &mut MhdWhole<'_>) {
        whole.fields.evolved_rate.fill(Vec3::ZERO);
        whole.fields.div_b.fill(0.0);
    }

    #[inline]
    fn gather(
        &self,
        received: &MhdReaction,
        force: &mut ForceResult,
        heating: Option<&mut HeatingResult>,
        out: &mut MhdWhole<'_>,
        slot: usize,
    ) {
        out.fields.evolved_rate[slot] += received.d_b_over_rho;
        out.fields.div_b[slot] += received.div_b_symmetric;
        // Completed with rho_a where a finishes, as the rate above.
        force.diffusion_rate += received.diffusion_rate;
        if let Some(h) = heating {
            h.du_resistive += received.du_resistive;
        }
    }

    fn split<'s>(whole: &'s mut MhdWhole<'_>, lengths: &[usize]) -> Vec<MhdWhole<'s>> {
        let lengths_iter = || lengths.iter().copied();
        let f = &mut whole.fields;
        let rates = split_by_lengths(&mut *f.evolved_rate, lengths_iter());
        let norms = split_by_lengths(&mut *f.grad_b_norm, lengths_iter());
        let divs = split_by_lengths(&mut *f.div_b, lengths_iter());
        let curls = split_by_lengths(&mut *f.curl_b, lengths_iter());
        let psi: Vec<Option<&mut [f64]>> = match whole.psi_rates.as_deref_mut() {
            Some(p) => split_by_lengths(p, lengths_iter())
                .into_iter()
                .map(Some)
                .collect(),
            None => lengths.iter().map(|_| None).collect(),
        };
        rates
            .into_iter()
            .zip(norms)
            .zip(divs)
            .zip(curls)
            .zip(psi)
            .map(
                |((((evolved_rate, grad_b_norm), div_b), curl_b), psi_rates)| MhdWhole {
                    fields: MhdOutputs {
                        evolved_rate,
                        grad_b_norm,
                        div_b,
                        curl_b,
                    },
                    psi_rates,
                },
            )
            .collect()
    }

    #[inline]
    fn receive(
        &self,
        a: usize,
        received: &MhdReaction,
        scale: &MhdScale,
        force: &mut ForceResult,
        heating: Option<&mut HeatingResult>,
        out: &mut MhdWhole<'_>,
        slot: usize,
    ) {
        force.acceleration -= scale.tensile_factor * received.div_b_symmetric * self.field[a];
        force.diffusion_rate += scale.density * received.diffusion_rate;
        out.fields.evolved_rate[slot] += scale.density * received.d_b_over_rho;
        if let Some(h) = heating {
            h.du_resistive += received.du_resistive;
        }
    }
}
