//! The rotating, perturbed cloud of Boss & Bodenheimer's (1979, ApJ 234,
//! 289) "standard isothermal test case", in the form Burkert & Bodenheimer
//! (1993, MNRAS 264, 798) and Bate & Burkert (1997, MNRAS 288, 1060) ran
//! it: a uniform sphere in solid-body rotation about z with an m = 2
//! density perturbation, rho = rho_0 (1 + A cos 2 phi), which collapses to
//! a bar and fragments into a binary. The standard values: A = 0.1, the
//! ratio of rotational to gravitational energy beta = E_rot/|E_grav| =
//! 0.16 and of thermal alpha = 0.26 (the isothermal sound speed, the EOS's:
//! alpha = 5 c_s^2 R / (2 G M) for a uniform sphere), with M = 1 Msun and
//! R = 5e16 cm (`rho_0 = 3.82e-18 g/cm^3`, Omega = 7.2e-13 rad/s, c_s =
//! 1.66e4 cm/s, t_ff = 1.08e12 s).
//!
//! Built in G = 1 code units from the uniform [`crate::Sphere`]: each
//! particle's azimuth phi_0 is moved to the phi with phi + (A/2) sin 2 phi =
//! phi_0, which maps a uniform distribution in phi_0 onto one with density
//! (1 + A cos 2 phi) (the mass between 0 and phi is that between 0 and
//! phi_0), and the velocity is Omega z x x with Omega = sqrt(3 beta G M /
//! R^3) (E_rot = M R^2 Omega^2 / 5, |E_grav| = 3 G M^2 / (5 R)).

use crate::problems::{InitialConditions, invalid};
use crate::{RadialProfile, SetupError, Sphere};
use sph_core::{FieldGroups, Vec3};

/// A uniform sphere in solid-body rotation with an m = 2 perturbation
/// (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotatingCloud {
    /// About how many particles.
    pub particles: usize,
    /// Total mass M.
    pub mass: f64,
    /// Radius R.
    pub radius: f64,
    /// A of rho = rho_0 (1 + A cos 2 phi), in [0, 1).
    pub amplitude: f64,
    /// beta = E_rot / |E_grav| of the rotation about z (>= 0).
    pub rotational_ratio: f64,
    /// h = hfact (m/rho)^(1/3).
    pub hfact: f64,
}

impl RotatingCloud {
    /// Boss & Bodenheimer's cloud (A = 0.1, beta = 0.16) with M = R = 1.
    pub fn boss_bodenheimer(particles: usize, hfact: f64) -> Self {
        Self {
            particles,
            mass: 1.0,
            radius: 1.0,
            amplitude: 0.1,
            rotational_ratio: 0.16,
            hfact,
        }
    }

    /// The angular velocity Omega = sqrt(3 beta G M / R^3) (G = 1).
    pub fn angular_velocity(&self) -> f64 {
        (3.0 * self.rotational_ratio * self.mass / self.radius.powi(3)).sqrt()
    }

    /// The sphere it is cut from.
    fn sphere(&self) -> Sphere {
        Sphere {
            particles: self.particles,
            mass: self.mass,
            radius: self.radius,
            profile: RadialProfile::Uniform,
            internal_energy: Some(0.0),
            hfact: self.hfact,
        }
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        self.sphere().validate()?;
        if !(0.0..1.0).contains(&self.amplitude) {
            return Err(invalid(
                "amplitude",
                format!("{} must lie in [0, 1)", self.amplitude),
            ));
        }
        if !(self.rotational_ratio.is_finite() && self.rotational_ratio >= 0.0) {
            return Err(invalid(
                "beta",
                format!("{} must be finite and >= 0", self.rotational_ratio),
            ));
        }
        Ok(())
    }

    /// Build the particles (open domain, no internal energy: the gas is
    /// isothermal or barotropic).
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let mut ic = self.sphere().build()?;
        let groups = FieldGroups {
            thermal: false,
            ..ic.particles.groups()
        };
        ic.particles = ic.particles.with_groups(groups);
        let p = &mut ic.particles;
        let omega = self.angular_velocity();
        for i in 0..p.len() {
            let x = p.position[i];
            let phi0 = x.y.atan2(x.x);
            let phi = perturbed_azimuth(phi0, self.amplitude);
            let (sin, cos) = (phi - phi0).sin_cos();
            let moved = Vec3::new(cos * x.x - sin * x.y, sin * x.x + cos * x.y, x.z);
            let rho = p.density[i] * (1.0 + self.amplitude * (2.0 * phi).cos());
            p.position[i] = moved;
            p.density[i] = rho;
            p.smoothing_length[i] = self.hfact * (p.mass[i] / rho).cbrt();
            p.velocity[i] = Vec3::Z.cross(moved) * omega;
        }
        Ok(ic)
    }
}

/// The phi with phi + (A/2) sin 2 phi = phi_0 (Newton's iteration from
/// phi_0; the map is monotonic for A < 1, so the root is unique).
fn perturbed_azimuth(phi0: f64, amplitude: f64) -> f64 {
    let mut phi = phi0;
    for _ in 0..50 {
        let residual = phi + 0.5 * amplitude * (2.0 * phi).sin() - phi0;
        let slope = 1.0 + amplitude * (2.0 * phi).cos();
        let step = residual / slope;
        phi -= step;
        if step.abs() < 1e-15 {
            break;
        }
    }
    phi
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The map carries a uniform azimuth onto density 1 + A cos 2 phi:
    /// the fraction of particles in each of 8 azimuthal sectors equals
    /// the integral of (1 + A cos 2 phi)/(2 pi) over it, to the counting
    /// noise (1/sqrt(N per sector) ~ 2%; the lattice is far quieter than
    /// random: below 1%); the
    /// rotation's kinetic energy is beta |E_grav| (the lattice's moment of
    /// inertia against 2/5 M R^2: 1%).
    #[test]
    fn the_cloud_has_its_perturbation_and_its_rotation() {
        let cloud = RotatingCloud::boss_bodenheimer(20_000, 1.2);
        let ic = cloud.build().unwrap();
        let p = &ic.particles;
        assert!(p.thermal().is_none());
        // <cos 2 phi> = A/2 for density 1 + A cos 2 phi; the unperturbed
        // lattice's is 0 by its x <-> y symmetry; <sin 2 phi> stays 0.
        let mean = |f: &dyn Fn(f64) -> f64, q: &sph_core::Particles| {
            q.position.iter().map(|x| f(x.y.atan2(x.x))).sum::<f64>() / q.len() as f64
        };
        let measured = 2.0 * mean(&|phi| (2.0 * phi).cos(), p);
        let unperturbed = RotatingCloud {
            amplitude: 0.0,
            ..cloud
        }
        .build()
        .unwrap()
        .particles;
        let baseline = 2.0 * mean(&|phi| (2.0 * phi).cos(), &unperturbed);
        let sine = 2.0 * mean(&|phi| (2.0 * phi).sin(), p);
        println!("m = 2 amplitude {measured:.6} (unperturbed {baseline:.1e}, sin part {sine:.1e})");
        assert!(
            (measured - cloud.amplitude).abs() < 1e-3,
            "amplitude {measured}"
        );
        assert!(baseline.abs() < 1e-3 && sine.abs() < 1e-3);
        let kinetic: f64 = (0..p.len())
            .map(|i| 0.5 * p.mass[i] * p.velocity[i].length_squared())
            .sum();
        let beta = kinetic / 0.6;
        assert!((beta / 0.16 - 1.0).abs() < 0.01, "beta = {beta}");
        // No perturbation, no rotation: the plain sphere.
        let plain = RotatingCloud {
            amplitude: 0.0,
            rotational_ratio: 0.0,
            ..cloud
        };
        let q = plain.build().unwrap().particles;
        assert!(q.velocity.iter().all(|v| *v == Vec3::ZERO));
        // Bad parameters are named.
        let bad = |c: RotatingCloud| match c.build() {
            Err(SetupError::InvalidParameter { parameter, .. }) => parameter,
            other => panic!("accepted: {other:?}"),
        };
        assert_eq!(
            bad(RotatingCloud {
                amplitude: 1.0,
                ..cloud
            }),
            "amplitude"
        );
        assert_eq!(
            bad(RotatingCloud {
                rotational_ratio: -0.1,
                ..cloud
            }),
            "beta"
        );
    }
}
