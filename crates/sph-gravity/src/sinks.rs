//! Sink particles: the pure rules of their creation and of accretion
//! (Bate, Bonnell & Price 1995, MNRAS 277, 362, hereafter BBP95, §2; as
//! PHANTOM's `ptmass.F90`), tested alone; the engine finds the candidates
//! and the gas inside r_acc, integrates the sinks and removes the accreted
//! gas (`sph_engine`'s sinks module).
//!
//! A gas particle becomes a sink when (BBP95 §2.2.1; PHANTOM's
//! `ptmass_create`), with `group` the gas within r_acc of it:
//!
//! 1. its density exceeds the threshold;
//! 2. h < r_acc/2, so its neighbours lie inside the accretion radius;
//! 3. it is farther than r_acc + r_acc,sink from every sink;
//! 4. the flow converges: div v < 0;
//! 5. alpha = E_therm / |E_grav| <= 1/2 for the group;
//! 6. alpha + beta <= 1, with beta = E_rot / |E_grav|;
//! 7. the group is bound: E_kin + E_therm + E_grav < 0 (kinetic about
//!    the group's centre of mass).
//!
//! E_grav is the group's own pairwise potential energy, softened as the
//! gas is ([`crate::Softening`]). A gas particle inside r_acc of a sink is
//! accreted without checks inside f_acc r_acc (PHANTOM's `f_acc`, 0.8 by
//! default), and between there and r_acc when it is bound to the sink
//! (v^2/2 - G M/r < 0 relative to it) and its specific angular momentum is
//! below that of a circular orbit at r_acc (BBP95 §2.2.2's checks (i) and
//! (iii); the "more bound to this sink than to another" check (ii) is the
//! caller's when there are several).
//! Accretion moves the sink to the centre of mass of the two, with their
//! total momentum, and keeps the orbital angular momentum about that point
//! as the sink's spin: mass, momentum and angular momentum (orbital + spin)
//! are conserved exactly (to round-off); a sink carries nothing magnetic.

use crate::Softening;
pub use sph_core::Sink;
use sph_core::Vec3;
use std::fmt;

/// One gas particle as the sink rules see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GasParticle {
    /// Position.
    pub position: Vec3,
    /// Velocity.
    pub velocity: Vec3,
    /// Mass.
    pub mass: f64,
    /// Smoothing length (its softening length too).
    pub smoothing_length: f64,
    /// Specific thermal energy (for an isothermal or barotropic gas,
    /// P / ((gamma - 1) rho) with the gamma the caller deems right; PHANTOM
    /// takes 3/2 c_s^2, gamma = 5/3).
    pub thermal_energy: f64,
}

/// Why a candidate did not become a sink: the first check it failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Refusal {
    /// Its density is below the threshold.
    BelowThreshold,
    /// h >= r_acc/2.
    SmoothingLengthTooLarge,
    /// Within r_acc + r_acc,sink of the sink with this id.
    NearSink(u64),
    /// div v >= 0.
    Diverging,
    /// alpha = E_therm/|E_grav| > 1/2.
    ThermallySupported {
        /// The value of alpha.
        alpha: f64,
    },
    /// alpha + beta > 1.
    SupportedWithRotation {
        /// alpha + beta.
        alpha_plus_beta: f64,
    },
    /// E_kin + E_therm + E_grav >= 0.
    Unbound {
        /// The total energy of the group.
        energy: f64,
    },
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::BelowThreshold => write!(f, "density below the threshold"),
            Refusal::SmoothingLengthTooLarge => write!(f, "h >= r_acc/2"),
            Refusal::NearSink(id) => write!(f, "within reach of sink {id}"),
            Refusal::Diverging => write!(f, "div v >= 0"),
            Refusal::ThermallySupported { alpha } => write!(f, "alpha = {alpha:.3} > 1/2"),
            Refusal::SupportedWithRotation { alpha_plus_beta } => {
                write!(f, "alpha + beta = {alpha_plus_beta:.3} > 1")
            }
            Refusal::Unbound { energy } => write!(f, "unbound (E = {energy:e})"),
        }
    }
}

/// The energies of a group of gas particles (BBP95 §2.2.1): kinetic and
/// rotational about its centre of mass, thermal, and its own softened
/// gravitational energy (G = 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupEnergies {
    /// sum m |v - v_cm|^2 / 2.
    pub kinetic: f64,
    /// sum m |(r - r_cm) x (v - v_cm)|^2 / (2 |r - r_cm|^2): the kinetic
    /// energy of the motion perpendicular to the radius from the centre of mass.
    pub rotational: f64,
    /// sum m u.
    pub thermal: f64,
    /// sum over pairs m_a m_b phi_ab (softened; negative).
    pub gravitational: f64,
}

impl GroupEnergies {
    /// The energies of `group`.
    pub fn of(group: &[GasParticle], softening: &Softening) -> Self {
        let mass: f64 = group.iter().map(|p| p.mass).sum();
        let com = group.iter().map(|p| p.position * p.mass).sum::<Vec3>() / mass;
        let vcm = group.iter().map(|p| p.velocity * p.mass).sum::<Vec3>() / mass;
        let (mut kinetic, mut rotational, mut thermal, mut gravitational) = (0.0, 0.0, 0.0, 0.0);
        for (i, a) in group.iter().enumerate() {
            let (r, v) = (a.position - com, a.velocity - vcm);
            kinetic += 0.5 * a.mass * v.length_squared();
            let r2 = r.length_squared();
            if r2 > 0.0 {
                rotational += 0.5 * a.mass * r.cross(v).length_squared() / r2;
            }
            thermal += a.mass * a.thermal_energy;
            for b in &group[i + 1..] {
                let separation = (a.position - b.position).length();
                let (_, phi) = softening.pair(separation, a.smoothing_length, b.smoothing_length);
                gravitational += a.mass * b.mass * phi;
            }
        }
        Self {
            kinetic,
            rotational,
            thermal,
            gravitational,
        }
    }
}

/// What the creation check needs of the candidate itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Its density.
    pub density: f64,
    /// Its smoothing length.
    pub smoothing_length: f64,
    /// Its position.
    pub position: Vec3,
    /// div v at it.
    pub div_v: f64,
}

/// The parameters of sink creation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CreationRule {
    /// The density above which a particle may become a sink.
    pub density_threshold: f64,
    /// The new sink's accretion radius.
    pub accretion_radius: f64,
}

/// BBP95's checks 1-7 (module doc) for `candidate` with `group` (the gas
/// within r_acc of it, itself included), against the existing `sinks`.
pub fn creation_check(
    candidate: &Candidate,
    group: &[GasParticle],
    sinks: &[Sink],
    rule: &CreationRule,
    softening: &Softening,
) -> Result<GroupEnergies, Refusal> {
    if candidate.density <= rule.density_threshold {
        return Err(Refusal::BelowThreshold);
    }
    if candidate.smoothing_length >= 0.5 * rule.accretion_radius {
        return Err(Refusal::SmoothingLengthTooLarge);
    }
    if let Some(s) = sinks.iter().find(|s| {
        (s.position - candidate.position).length() < s.accretion_radius + rule.accretion_radius
    }) {
        return Err(Refusal::NearSink(s.id));
    }
    if candidate.div_v >= 0.0 {
        return Err(Refusal::Diverging);
    }
    let e = GroupEnergies::of(group, softening);
    let binding = e.gravitational.abs();
    let alpha = e.thermal / binding;
    if alpha > 0.5 {
        return Err(Refusal::ThermallySupported { alpha });
    }
    let alpha_plus_beta = alpha + e.rotational / binding;
    if alpha_plus_beta > 1.0 {
        return Err(Refusal::SupportedWithRotation { alpha_plus_beta });
    }
    let energy = e.kinetic + e.thermal + e.gravitational;
    if energy >= 0.0 {
        return Err(Refusal::Unbound { energy });
    }
    Ok(e)
}

/// Whether gas particle `gas` inside the sink's r_acc is accreted by it:
/// without checks inside `unconditional_fraction` r_acc (PHANTOM's
/// `f_acc`, Price et al. 2018 §2.8.4: gas that deep has nowhere else to
/// go, and a sink that has accreted less than the gas around it could
/// not hold it bound alone), otherwise when (BBP95 §2.2.2) (i) it is bound
/// to the sink and (iii) its specific angular momentum is below a circular
/// orbit's at r_acc (G = 1). A particle outside r_acc never is.
pub fn accretes(sink: &Sink, gas: &GasParticle, unconditional_fraction: f64) -> bool {
    let (r, v) = (gas.position - sink.position, gas.velocity - sink.velocity);
    let distance = r.length();
    if distance >= sink.accretion_radius {
        return false;
    }
    if distance < unconditional_fraction * sink.accretion_radius {
        return true;
    }
    let bound = 0.5 * v.length_squared() - sink.mass / distance < 0.0;
    let circular = (sink.mass * sink.accretion_radius).sqrt();
    bound && r.cross(v).length() < circular
}

/// The sink after accreting `gas`: at the centre of mass of the two, with
/// their total mass and momentum, and the orbital angular momentum of the
/// pair about that centre added to its spin. Conserves mass, momentum and
/// angular momentum (orbital + spin) exactly.
pub fn accrete(sink: &Sink, gas: &GasParticle) -> Sink {
    let mass = sink.mass + gas.mass;
    let position = (sink.position * sink.mass + gas.position * gas.mass) / mass;
    let velocity = (sink.velocity * sink.mass + gas.velocity * gas.mass) / mass;
    // Orbital angular momenta about the new centre, each relative to its motion.
    let relative = |x: Vec3, v: Vec3, m: f64| (x - position).cross(v - velocity) * m;
    let spin = sink.spin
        + relative(sink.position, sink.velocity, sink.mass)
        + relative(gas.position, gas.velocity, gas.mass);
    Sink {
        position,
        velocity,
        mass,
        spin,
        ..*sink
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_core::rng::Xoshiro256StarStar;
    use sph_kernels::CubicM4;

    fn random_vec(rng: &mut Xoshiro256StarStar) -> Vec3 {
        Vec3::new(rng.normal(), rng.normal(), rng.normal())
    }

    #[test]
    fn accretion_conserves_mass_momentum_and_angular_momentum() {
        let mut rng = Xoshiro256StarStar::seed_from_u64(1995);
        for _ in 0..1000 {
            let sink = Sink {
                id: 1,
                position: random_vec(&mut rng),
                velocity: random_vec(&mut rng),
                mass: 1.0 + rng.next_f64(),
                spin: random_vec(&mut rng) * 0.1,
                accretion_radius: 0.1,
            };
            let gas = GasParticle {
                position: sink.position + random_vec(&mut rng) * 0.05,
                velocity: random_vec(&mut rng),
                mass: 1e-3 * (1.0 + rng.next_f64()),
                smoothing_length: 0.01,
                thermal_energy: 0.1,
            };
            let after = accrete(&sink, &gas);
            assert!((after.mass - sink.mass - gas.mass).abs() <= 1e-15 * after.mass);
            let p_before = sink.velocity * sink.mass + gas.velocity * gas.mass;
            let p_after = after.velocity * after.mass;
            assert!((p_after - p_before).length() <= 1e-14 * p_before.length().max(1.0));
            let l_before = sink.angular_momentum() + gas.position.cross(gas.velocity) * gas.mass;
            let l_after = after.angular_momentum();
            assert!(
                (l_after - l_before).length() <= 1e-14 * l_before.length().max(1.0),
                "{l_before} -> {l_after}"
            );
        }
    }

    #[test]
    fn only_bound_slow_gas_inside_the_radius_is_accreted() {
        let sink = Sink {
            id: 7,
            position: Vec3::ZERO,
            velocity: Vec3::ZERO,
            mass: 1.0,
            spin: Vec3::ZERO,
            accretion_radius: 0.1,
        };
        let at = |x: Vec3, v: Vec3| GasParticle {
            position: x,
            velocity: v,
            mass: 1e-4,
            smoothing_length: 0.01,
            thermal_energy: 0.0,
        };
        // Escape speed at r = 0.05 is sqrt(2/0.05) = 6.32; a circular orbit
        // at r_acc has specific angular momentum sqrt(0.1) = 0.316.
        assert!(accretes(&sink, &at(Vec3::X * 0.05, Vec3::ZERO), 0.0));
        assert!(
            !accretes(&sink, &at(Vec3::X * 0.05, Vec3::X * 7.0), 0.0),
            "unbound"
        );
        assert!(
            !accretes(&sink, &at(Vec3::X * 0.05, Vec3::Y * 6.4), 0.0),
            "unbound, tangential"
        );
        // At r = 0.09 a tangential 4.0 is bound (escape 4.71) but carries
        // j = 0.36, more than a circular orbit at r_acc: not accreted; 3.3 (j = 0.297) is.
        assert!(
            !accretes(&sink, &at(Vec3::X * 0.09, Vec3::Y * 4.0), 0.0),
            "too much angular momentum"
        );
        assert!(accretes(&sink, &at(Vec3::X * 0.09, Vec3::Y * 3.3), 0.0));
        assert!(
            !accretes(&sink, &at(Vec3::X * 0.15, Vec3::ZERO), 0.0),
            "outside r_acc"
        );
        // Inside f_acc r_acc nothing is checked: with f_acc = 0.8 the
        // unbound particles at r = 0.05 < 0.08 are accreted, the one at
        // 0.09 is still checked, and r_acc still bounds everything.
        assert!(accretes(&sink, &at(Vec3::X * 0.05, Vec3::X * 7.0), 0.8));
        assert!(accretes(&sink, &at(Vec3::X * 0.05, Vec3::Y * 6.4), 0.8));
        assert!(!accretes(&sink, &at(Vec3::X * 0.09, Vec3::Y * 4.0), 0.8));
        assert!(!accretes(&sink, &at(Vec3::X * 0.15, Vec3::ZERO), 1.0));
    }

    /// A cold, collapsing, compact clump passes; each check refuses when its
    /// quantity is pushed past its limit.
    #[test]
    fn each_creation_check_refuses_on_its_own_ground() {
        let softening = Softening::for_kernel(CubicM4);
        let mut rng = Xoshiro256StarStar::seed_from_u64(77);
        let clump = |u: f64, spin: f64, rng: &mut Xoshiro256StarStar| -> Vec<GasParticle> {
            (0..60)
                .map(|_| {
                    let x = random_vec(rng) * 0.02;
                    GasParticle {
                        position: x,
                        // Infall plus solid-body rotation about z.
                        velocity: -x * 0.5 + Vec3::Z.cross(x) * spin,
                        mass: 1.0 / 60.0,
                        smoothing_length: 0.01,
                        thermal_energy: u,
                    }
                })
                .collect()
        };
        let rule = CreationRule {
            density_threshold: 10.0,
            accretion_radius: 0.05,
        };
        let candidate = Candidate {
            density: 100.0,
            smoothing_length: 0.01,
            position: Vec3::ZERO,
            div_v: -1.5,
        };
        let cold = clump(1e-3, 0.0, &mut rng);
        let energies = creation_check(&candidate, &cold, &[], &rule, &softening).unwrap();
        assert!(energies.gravitational < 0.0 && energies.thermal > 0.0);
        let refuse = |c: &Candidate, g: &[GasParticle], s: &[Sink]| {
            creation_check(c, g, s, &rule, &softening).unwrap_err()
        };
        assert_eq!(
            refuse(
                &Candidate {
                    density: 5.0,
                    ..candidate
                },
                &cold,
                &[]
            ),
            Refusal::BelowThreshold
        );
        assert_eq!(
            refuse(
                &Candidate {
                    smoothing_length: 0.03,
                    ..candidate
                },
                &cold,
                &[]
            ),
            Refusal::SmoothingLengthTooLarge
        );
        let near = Sink {
            id: 3,
            position: Vec3::X * 0.08,
            velocity: Vec3::ZERO,
            mass: 1.0,
            spin: Vec3::ZERO,
            accretion_radius: 0.05,
        };
        assert_eq!(refuse(&candidate, &cold, &[near]), Refusal::NearSink(3));
        assert_eq!(
            refuse(
                &Candidate {
                    div_v: 0.5,
                    ..candidate
                },
                &cold,
                &[]
            ),
            Refusal::Diverging
        );
        let hot = clump(energies.gravitational.abs() * 0.6 / 1.0, 0.0, &mut rng);
        assert!(matches!(
            refuse(&candidate, &hot, &[]),
            Refusal::ThermallySupported { .. }
        ));
        let spinning = clump(1e-3, 250.0, &mut rng);
        assert!(matches!(
            refuse(&candidate, &spinning, &[]),
            Refusal::SupportedWithRotation { .. }
        ));
        // Fast infall, no rotation, cool: alpha and beta pass, the kinetic energy unbinds it.
        let fast: Vec<GasParticle> = cold
            .iter()
            .map(|p| GasParticle {
                velocity: p.position * -400.0,
                ..*p
            })
            .collect();
        assert!(matches!(
            refuse(&candidate, &fast, &[]),
            Refusal::Unbound { .. }
        ));
    }
}
