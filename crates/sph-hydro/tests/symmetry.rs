//! SWIFT-style symmetry test of the pair functions: evaluating (a, b) and
//! (b, a) gives equal and opposite momentum exchange, and the pair on its
//! own conserves total (kinetic + thermal) energy to round-off.

use proptest::prelude::*;
use sph_core::Vec3;
use sph_hydro::eos::EquationOfState;
use sph_hydro::force::{
    ForceParams, ForceParticle, PairGeometry, ViscositySignalSpeed, pair_force,
};

fn particle(v: [f64; 3], h: f64, rho: f64, omega: f64, u: f64, alpha: f64) -> ForceParticle {
    let thermo = EquationOfState::Adiabatic { gamma: 5.0 / 3.0 }.state(rho, u);
    ForceParticle::new(Vec3::from_array(v), h, rho, omega, thermo, alpha, u)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn pair_is_antisymmetric_and_conserves_energy(
        va in prop::array::uniform3(-3.0f64..3.0),
        vb in prop::array::uniform3(-3.0f64..3.0),
        dx in prop::array::uniform3(-1.0f64..1.0),
        (rho_a, rho_b) in (0.1f64..10.0, 0.1f64..10.0),
        (u_a, u_b) in (0.01f64..5.0, 0.01f64..5.0),
        (omega_a, omega_b) in (0.8f64..1.2, 0.8f64..1.2),
        (f_a, f_b) in (-5.0f64..0.0, -5.0f64..0.0),
        (alpha_a, alpha_b) in (0.0f64..1.0, 0.0f64..1.0),
        (m_a, m_b) in (0.1f64..2.0, 0.1f64..2.0),
        price2012 in any::<bool>(),
    ) {
        let separation = Vec3::from_array(dx);
        prop_assume!(separation.length() > 1e-3);
        let a = particle(va, 0.1, rho_a, omega_a, u_a, alpha_a);
        let b = particle(vb, 0.2, rho_b, omega_b, u_b, alpha_b);
        let params = ForceParams {
            signal_speed: if price2012 { ViscositySignalSpeed::Price2012 } else { ViscositySignalSpeed::Phantom },
            ..ForceParams::default()
        };
        let on_a = pair_force(&a, &b, &PairGeometry::new(separation, f_a, f_b), &params);
        let on_b = pair_force(&b, &a, &PairGeometry::new(-separation, f_b, f_a), &params);
        let scale = (on_a.acceleration.length() + on_b.acceleration.length()) * m_a * m_b + 1e-300;
        // Momentum: m_a (m_b acc_a) + m_b (m_a acc_b) = 0.
        let net = m_a * m_b * (on_a.acceleration + on_b.acceleration);
        prop_assert!(net.length() <= 1e-14 * scale, "net momentum {net:?}");
        // Conduction moves heat between the two.
        let heat = m_a * m_b * (on_a.du_conductive + on_b.du_conductive);
        prop_assert!(heat.abs() <= 1e-14 * (m_a * m_b * on_a.du_conductive.abs() + 1e-300));
        // Energy: kinetic work + PdV + viscous heating cancel for the pair.
        let work = m_a * m_b * (a.velocity.dot(on_a.acceleration) + b.velocity.dot(on_b.acceleration));
        let thermal = m_a * m_b * (on_a.du_pdv + on_a.du_viscous + on_b.du_pdv + on_b.du_viscous);
        // Scale: the individual terms, which cancel against each other.
        let energy_scale = m_a * m_b
            * (a.velocity.length() * on_a.acceleration.length()
                + b.velocity.length() * on_b.acceleration.length()
                + on_a.du_pdv.abs() + on_a.du_viscous.abs() + on_b.du_pdv.abs() + on_b.du_viscous.abs())
            + 1e-300;
        prop_assert!((work + thermal).abs() <= 1e-13 * energy_scale, "work {work} thermal {thermal}");
        // Dissipation is positive definite.
        prop_assert!(on_a.du_viscous >= 0.0 && on_b.du_viscous >= 0.0);
    }
}
