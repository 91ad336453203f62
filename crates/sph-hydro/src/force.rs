//! The momentum and energy equations in PHANTOM's form.
//!
//! Price (2012) Eq. 30 with the artificial viscosity of Eqs. 31-32:
//!
//! dv_a/dt = -sum_b m_b [ (P_a + q_a^ab)/(Omega_a rho_a^2) grad_a W_ab(h_a)
//!                       + (P_b + q_b^ab)/(Omega_b rho_b^2) grad_a W_ab(h_b) ],
//!
//! q_a^ab = 1/2 rho_a v_sig,a |v_ab . r_ab| for approaching pairs, 0 otherwise.
//! Each pair is split into two *halves*: the half of particle a depends only
//! on a's own state and the pair velocity, so the seed's single-loop form can
//! compute it once and give its reaction to b. The energy equation (Eq. 7)
//! gets the PdV term, the viscous heating that makes the viscosity conserve
//! total energy exactly, and artificial conductivity with signal speed
//! sqrt(|P_a - P_b|/rho_ab) (PHYSICS_REFERENCE §15), or |v_ab . r_hat|
//! with self-gravity ([`ConductivitySignal`]).
//!
//! Notation: `f_a = dW/dr(r_ab, h_a) <= 0`, so grad_a W_ab(h_a) = r_hat f_a
//! with r_hat pointing from b to a.

use crate::eos::ThermoState;
use serde::{Deserialize, Serialize};
use sph_core::Vec3;

/// Which particle quantities the viscous signal speed multiplies by alpha.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ViscositySignalSpeed {
    /// v_sig,a = alpha_a c_a + beta |v_ab . r_hat| (PHANTOM; Price et al. 2018
    /// Eq. 41): the beta term survives when a switch drives alpha to zero.
    #[default]
    Phantom,
    /// q_a = 1/2 alpha_a rho_a (c_a + beta |v_ab . r_hat|) |v_ab . r_hat|
    /// (Price 2012, Eqs. 31-32 as printed).
    Price2012,
}

/// The signal speed of the artificial conductivity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ConductivitySignal {
    /// v_sig,u = sqrt(|P_a - P_b| / rho_ab) (Price 2008; PHANTOM without
    /// gravity): conducts across pressure jumps, so also down the
    /// pressure gradient of a star in equilibrium.
    #[default]
    PressureJump,
    /// v_sig,u = |v_ab . r_hat| (Price et al. 2018 §2.2.8, Wadsley et al.
    /// 2008; PHANTOM's choice with self-gravity): zero in a static
    /// equilibrium, on in shocks.
    Velocity,
}

/// Parameters of the force and energy equations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceParams {
    /// beta_visc, the quadratic viscosity coefficient (2 by default).
    pub beta: f64,
    /// How alpha enters the viscous signal speed.
    pub signal_speed: ViscositySignalSpeed,
    /// alpha_u of the artificial conductivity; `None` turns it off.
    pub conductivity: Option<f64>,
    /// The conductivity's signal speed (the engine picks
    /// [`ConductivitySignal::Velocity`] with self-gravity, as PHANTOM).
    pub conductivity_signal: ConductivitySignal,
}

impl Default for ForceParams {
    fn default() -> Self {
        Self {
            beta: 2.0,
            signal_speed: ViscositySignalSpeed::Phantom,
            conductivity: Some(1.0),
            conductivity_signal: ConductivitySignal::PressureJump,
        }
    }
}

/// What the force terms need from one particle (stored per particle after
/// the density pass, so nothing is recomputed per neighbour).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForceParticle {
    /// Velocity.
    pub velocity: Vec3,
    /// Smoothing length.
    pub smoothing_length: f64,
    /// Density.
    pub density: f64,
    /// Pressure.
    pub pressure: f64,
    /// Sound speed.
    pub sound_speed: f64,
    /// Artificial viscosity alpha.
    pub alpha: f64,
    /// Specific internal energy (for conductivity; 0 when isothermal).
    pub internal_energy: f64,
    /// 1 / (Omega rho^2).
    pub inv_omega_rho2: f64,
}

/// A force record travels between ranks bit for bit (a ghost's record is
/// its owner's).
impl sph_core::wire::Words for ForceParticle {
    const WORDS: usize = 10;
    fn write(self, out: &mut Vec<u64>) {
        self.velocity.write(out);
        for v in [
            self.smoothing_length,
            self.density,
            self.pressure,
            self.sound_speed,
            self.alpha,
            self.internal_energy,
            self.inv_omega_rho2,
        ] {
            v.write(out);
        }
    }
    fn read(w: &[u64]) -> Self {
        let f = |k: usize| f64::from_bits(w[k]);
        Self {
            velocity: Vec3::read(&w[0..3]),
            smoothing_length: f(3),
            density: f(4),
            pressure: f(5),
            sound_speed: f(6),
            alpha: f(7),
            internal_energy: f(8),
            inv_omega_rho2: f(9),
        }
    }
}

impl ForceParticle {
    /// Assemble from the density-pass results.
    pub fn new(
        velocity: Vec3,
        smoothing_length: f64,
        density: f64,
        omega: f64,
        thermo: ThermoState,
        alpha: f64,
        internal_energy: f64,
    ) -> Self {
        Self {
            velocity,
            smoothing_length,
            density,
            pressure: thermo.pressure,
            sound_speed: thermo.sound_speed,
            alpha,
            internal_energy,
            inv_omega_rho2: 1.0 / (omega * density * density),
        }
    }
}

/// Geometry of one pair, computed once and shared by both halves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairGeometry {
    /// Unit vector from b to a (zero for r = 0).
    pub r_hat: Vec3,
    /// dW/dr at h_a (0 outside a's support).
    pub f_a: f64,
    /// dW/dr at h_b (0 outside b's support).
    pub f_b: f64,
}

impl PairGeometry {
    /// From the separation `x_a - x_b` and the two kernel derivatives.
    #[inline]
    pub fn new(separation: Vec3, f_a: f64, f_b: f64) -> Self {
        let r = separation.length();
        let r_hat = if r > 0.0 { separation / r } else { Vec3::ZERO };
        Self { r_hat, f_a, f_b }
    }
}

/// One particle's half of a pair interaction, per unit mass of the other.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HalfPair {
    /// (P + q)/(Omega rho^2) dW/dr: the own particle's acceleration gets
    /// `-m_other * momentum * r_hat`, the other's `+m_own * momentum * r_hat`
    /// (r_hat from other to own).
    pub momentum: f64,
    /// PdV heating of the own particle, per unit m_other (Eq. 7).
    pub du_pdv: f64,
    /// Viscous heating of the own particle, per unit m_other (>= 0).
    pub du_viscous: f64,
    /// Signal speed for the own particle's Courant condition.
    pub signal_speed: f64,
}

/// The own particle's half of the pair: depends only on its own state and
/// the pair's `v_dot_r = (v_own - v_other) . r_hat` (the same from either side).
#[inline]
pub fn half_pair(own: &ForceParticle, v_dot_r: f64, f_own: f64, params: &ForceParams) -> HalfPair {
    let approach = (-v_dot_r).max(0.0);
    // v_sig,own times the alpha factor; q = 1/2 rho v_sig |v.r| (Eqs. 31-32).
    let v_sig = match params.signal_speed {
        ViscositySignalSpeed::Phantom => own.alpha * own.sound_speed + params.beta * approach,
        ViscositySignalSpeed::Price2012 => own.alpha * (own.sound_speed + params.beta * approach),
    };
    let q = 0.5 * own.density * v_sig * approach;
    HalfPair {
        momentum: (own.pressure + q) * own.inv_omega_rho2 * f_own,
        du_pdv: own.pressure * own.inv_omega_rho2 * v_dot_r * f_own,
        du_viscous: -q * approach * own.inv_omega_rho2 * f_own,
        signal_speed: own.sound_speed + params.beta * approach,
    }
}

/// Artificial conductivity heating of a from b, per unit m_b (antisymmetric
/// under a <-> b, so it conserves energy exactly):
/// 1/2 alpha_u v_sig,u (u_a - u_b) [f_a/(Omega_a rho_a) + f_b/(Omega_b rho_b)],
/// v_sig,u = sqrt(|P_a - P_b| / rho_ab) with rho_ab = (rho_a + rho_b)/2, or
/// |v_ab . r_hat| ([`ConductivitySignal`]; both symmetric in a, b).
#[inline]
pub fn conductivity(
    a: &ForceParticle,
    b: &ForceParticle,
    geometry: &PairGeometry,
    (alpha_u, signal): (f64, ConductivitySignal),
) -> f64 {
    let v_sig = match signal {
        ConductivitySignal::PressureJump => {
            let rho_mean = 0.5 * (a.density + b.density);
            ((a.pressure - b.pressure).abs() / rho_mean).sqrt()
        }
        ConductivitySignal::Velocity => (a.velocity - b.velocity).dot(geometry.r_hat).abs(),
    };
    0.5 * alpha_u
        * v_sig
        * (a.internal_energy - b.internal_energy)
        * (geometry.f_a * a.inv_omega_rho2 * a.density
            + geometry.f_b * b.inv_omega_rho2 * b.density)
}

/// Everything b contributes to a in the gather form, per unit m_b.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairForce {
    /// Acceleration of a.
    pub acceleration: Vec3,
    /// PdV heating of a.
    pub du_pdv: f64,
    /// Viscous heating of a.
    pub du_viscous: f64,
    /// Conductive heating of a.
    pub du_conductive: f64,
    /// Signal speed for a's Courant condition.
    pub signal_speed: f64,
}

/// Both halves of the pair (a, b), from a's side.
#[inline]
pub fn pair_force(
    a: &ForceParticle,
    b: &ForceParticle,
    geometry: &PairGeometry,
    params: &ForceParams,
) -> PairForce {
    let v_dot_r = (a.velocity - b.velocity).dot(geometry.r_hat);
    let own = half_pair(a, v_dot_r, geometry.f_a, params);
    let other = half_pair(b, v_dot_r, geometry.f_b, params);
    PairForce {
        acceleration: -(own.momentum + other.momentum) * geometry.r_hat,
        du_pdv: own.du_pdv,
        du_viscous: own.du_viscous,
        du_conductive: params.conductivity.map_or(0.0, |alpha_u| {
            conductivity(a, b, geometry, (alpha_u, params.conductivity_signal))
        }),
        signal_speed: own.signal_speed,
    }
}

/// The acceleration of a due to b, per unit m_b.
#[inline]
pub fn pair_acceleration(
    a: &ForceParticle,
    b: &ForceParticle,
    geometry: &PairGeometry,
    params: &ForceParams,
) -> Vec3 {
    pair_force(a, b, geometry, params).acceleration
}

#[cfg(test)]
mod tests {
    use super::*;

    fn particle(velocity: Vec3, density: f64, u: f64) -> ForceParticle {
        let thermo = ThermoState {
            pressure: (2.0 / 3.0) * density * u,
            sound_speed: (10.0 / 9.0 * u).sqrt(),
        };
        ForceParticle::new(velocity, 0.1, density, 1.0, thermo, 1.0, u)
    }

    /// Two particles at rest with different pressures: the pressure-jump
    /// signal conducts heat between them, the velocity one does not; an
    /// approaching pair conducts with both, antisymmetrically.
    #[test]
    fn the_velocity_signal_leaves_a_static_pair_alone() {
        let geometry = PairGeometry::new(Vec3::X * 0.1, -1.0, -0.8);
        let back = PairGeometry::new(-Vec3::X * 0.1, -0.8, -1.0);
        let (hot, cold) = (
            particle(Vec3::ZERO, 1.0, 2.0),
            particle(Vec3::ZERO, 1.2, 1.0),
        );
        let pressure = (1.0, ConductivitySignal::PressureJump);
        let velocity = (1.0, ConductivitySignal::Velocity);
        assert!(
            conductivity(&hot, &cold, &geometry, pressure) < 0.0,
            "hot loses heat"
        );
        assert_eq!(conductivity(&hot, &cold, &geometry, velocity), 0.0);
        let approaching = particle(Vec3::X * -0.3, 1.0, 2.0);
        let on_a = conductivity(&approaching, &cold, &geometry, velocity);
        let on_b = conductivity(&cold, &approaching, &back, velocity);
        assert!(on_a < 0.0);
        // Equal and opposite per unit mass pair (m_a = m_b here): energy is conserved.
        assert!((on_a + on_b).abs() < 1e-15 * on_a.abs());
    }
}
