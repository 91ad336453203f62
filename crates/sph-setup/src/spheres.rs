//! Self-gravitating spheres: a close-packed lattice cut to a sphere and
//! stretched radially so that each particle keeps its mass fraction, its
//! rank in radius (rank + 1/2)/n, M(r)/M = fraction (the stretch mapping),
//! which gives any radial profile with equal-mass particles and no lattice
//! noise beyond the stretch. Open boundaries; G = 1 (sph-gravity's code
//! units).
//!
//! * [`RadialProfile::Uniform`]: rho = 3M/(4 pi R^3).
//! * [`RadialProfile::InverseR`]: rho = M/(2 pi R^2 r), Evrard's (1988,
//!   MNRAS 235, 911) collapse: M(r)/M = (r/R)^2, so r = R (r0/R)^(3/2).
//! * [`RadialProfile::PolytropeN1`]: the n = 1 polytrope, rho = rho_c
//!   sin(x)/x with x = pi r/R, M(r)/M = (sin x - x cos x)/pi, P = K rho^2
//!   with K = 2 G R^2/pi (Chandrasekhar 1939, ch. IV: the n = 1 Lane-Emden
//!   solution theta = sin(xi)/xi, first zero at xi = pi).
//! * [`RadialProfile::Plummer`]: rho = 3M/(4 pi a^3) (1 + r^2/a^2)^(-5/2)
//!   (Plummer 1911), truncated at R: the n = 5 polytrope, P/rho = -Phi/6
//!   with Phi = -G M/sqrt(r^2 + a^2) (M the untruncated mass).

use crate::problems::{InitialConditions, at_least, invalid, positive};
use crate::{LatticeKind, SetupError, lattice};
use sph_core::{Domain, FieldGroups, Particles, Vec3};
use std::f64::consts::PI;

/// The radial density profile of a [`Sphere`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RadialProfile {
    /// Uniform density.
    Uniform,
    /// rho proportional to 1/r (Evrard 1988).
    InverseR,
    /// The n = 1 polytrope, radius R.
    PolytropeN1,
    /// Plummer's sphere of scale radius `scale_radius`, cut at R.
    Plummer {
        /// The scale radius a.
        scale_radius: f64,
    },
}

impl RadialProfile {
    /// M(r)/M(R) at `s` = r/R in [0, 1].
    pub fn enclosed_fraction(&self, s: f64, radius: f64) -> f64 {
        match *self {
            RadialProfile::Uniform => s * s * s,
            RadialProfile::InverseR => s * s,
            RadialProfile::PolytropeN1 => {
                let x = PI * s;
                (x.sin() - x * x.cos()) / PI
            }
            RadialProfile::Plummer { scale_radius } => {
                let m = |r: f64| r.powi(3) / (r * r + scale_radius * scale_radius).powf(1.5);
                m(s * radius) / m(radius)
            }
        }
    }

    /// The density at `r` of a sphere of mass `mass` (inside R) and radius R.
    pub fn density(&self, r: f64, mass: f64, radius: f64) -> f64 {
        match *self {
            RadialProfile::Uniform => 3.0 * mass / (4.0 * PI * radius.powi(3)),
            RadialProfile::InverseR => mass / (2.0 * PI * radius * radius * r.max(1e-12 * radius)),
            RadialProfile::PolytropeN1 => {
                // rho_c = pi M / (4 R^3) for M = 4 pi rho_c R^3 / pi^2 * pi.
                let x = PI * r / radius;
                let sinc = if x > 1e-8 { x.sin() / x } else { 1.0 };
                PI * mass / (4.0 * radius.powi(3)) * sinc
            }
            RadialProfile::Plummer { scale_radius } => {
                let total = mass / self.enclosed_fraction_of_total(radius);
                3.0 * total / (4.0 * PI * scale_radius.powi(3))
                    * (1.0 + (r / scale_radius).powi(2)).powf(-2.5)
            }
        }
    }

    /// The Plummer sphere's mass fraction inside R of its untruncated mass.
    fn enclosed_fraction_of_total(&self, radius: f64) -> f64 {
        match *self {
            RadialProfile::Plummer { scale_radius } => {
                radius.powi(3) / (radius * radius + scale_radius * scale_radius).powf(1.5)
            }
            _ => 1.0,
        }
    }

    /// The specific internal energy of hydrostatic equilibrium at `r`
    /// where one exists (the polytropes, G = 1), for their gamma (2 for
    /// n = 1, 6/5 for Plummer's n = 5): u = P / ((gamma - 1) rho).
    pub fn equilibrium_energy(&self, r: f64, mass: f64, radius: f64) -> Option<f64> {
        match *self {
            RadialProfile::PolytropeN1 => {
                let k = 2.0 * radius * radius / PI;
                Some(k * self.density(r, mass, radius))
            }
            RadialProfile::Plummer { scale_radius } => {
                let total = mass / self.enclosed_fraction_of_total(radius);
                let phi = -total / (r * r + scale_radius * scale_radius).sqrt();
                Some(-phi / 6.0 / 0.2)
            }
            _ => None,
        }
    }
}

/// A sphere of equal-mass particles with a radial profile, at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// About how many particles (the close-packed lattice's cells are
    /// chosen so that the cut sphere holds about this many).
    pub particles: usize,
    /// Total mass.
    pub mass: f64,
    /// Radius R.
    pub radius: f64,
    /// Density profile.
    pub profile: RadialProfile,
    /// Specific internal energy: a value for every particle, or `None` for
    /// the profile's hydrostatic one (polytropes only).
    pub internal_energy: Option<f64>,
    /// h = hfact (m/rho)^(1/3) from the profile's density.
    pub hfact: f64,
}

impl Sphere {
    /// Evrard's (1988) cold collapse: M = R = 1, rho ~ 1/r, u = 0.05 G M/R.
    pub fn evrard(particles: usize, hfact: f64) -> Self {
        Self {
            particles,
            mass: 1.0,
            radius: 1.0,
            profile: RadialProfile::InverseR,
            internal_energy: Some(0.05),
            hfact,
        }
    }

    /// The n = 1 polytrope of M = R = 1 in hydrostatic equilibrium (gamma = 2).
    pub fn polytrope(particles: usize, hfact: f64) -> Self {
        Self {
            particles,
            mass: 1.0,
            radius: 1.0,
            profile: RadialProfile::PolytropeN1,
            internal_energy: None,
            hfact,
        }
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        at_least("particles", self.particles, 100)?;
        positive("mass", self.mass)?;
        positive("radius", self.radius)?;
        positive("hfact", self.hfact)?;
        if let RadialProfile::Plummer { scale_radius } = self.profile {
            positive("scale_radius", scale_radius)?;
        }
        match self.internal_energy {
            Some(u) if !(u.is_finite() && u >= 0.0) => Err(invalid(
                "internal_energy",
                format!("{u} must be finite and >= 0"),
            )),
            None if self.profile.equilibrium_energy(0.5, 1.0, 1.0).is_none() => Err(invalid(
                "internal_energy",
                "this profile has no hydrostatic energy of its own: give one",
            )),
            _ => Ok(()),
        }
    }

    /// Build the particles (open domain, centred on the origin).
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let r = self.radius;
        // Four particles per close-packed cell; the sphere fills pi/6 of the cube.
        let cells = ((self.particles as f64 * 6.0 / (4.0 * PI)).cbrt().round() as usize).max(2);
        let cube = Domain::periodic_cube(-r, r).map_err(|e| invalid("radius", e.to_string()))?;
        let grid = lattice(&cube, LatticeKind::ClosePacked, cells)?;
        let inside: Vec<Vec3> = grid
            .positions
            .into_iter()
            .filter(|x| x.length() < r)
            .collect();
        let n = inside.len();
        let m = self.mass / n as f64;
        let mut particles = Particles::new(
            n,
            FieldGroups {
                thermal: true,
                ..FieldGroups::default()
            },
        );
        // Each particle keeps its rank in radius as its mass fraction,
        // (rank + 1/2)/n: the cut lattice holds a few per cent more or fewer
        // particles than its nominal density times the sphere's volume, and
        // (r0/R)^3 would carry that into the density as an offset.
        let mut by_radius: Vec<usize> = (0..n).collect();
        by_radius.sort_by(|&a, &b| {
            inside[a]
                .length()
                .total_cmp(&inside[b].length())
                .then(a.cmp(&b))
        });
        let mut fraction = vec![0.0; n];
        for (rank, &i) in by_radius.iter().enumerate() {
            fraction[i] = (rank as f64 + 0.5) / n as f64;
        }
        for (i, x0) in inside.into_iter().enumerate() {
            let s0 = x0.length() / r;
            let s = self.stretched_radius(fraction[i]);
            let x = if s0 > 0.0 { x0 * (s / s0) } else { x0 };
            let rho = self.profile.density(s * r, self.mass, r);
            particles.position[i] = x;
            particles.mass[i] = m;
            particles.density[i] = rho;
            particles.smoothing_length[i] = self.hfact * (m / rho).cbrt();
            let u = self
                .internal_energy
                .or_else(|| self.profile.equilibrium_energy(s * r, self.mass, r))
                .unwrap_or(0.0);
            if let Some(t) = particles.thermal_mut() {
                t.internal_energy[i] = u;
            }
        }
        Ok(InitialConditions {
            domain: Domain::open(),
            particles,
        })
    }

    /// s = r/R with M(r)/M = `fraction`, by bisection (the fraction is
    /// monotonic in s).
    fn stretched_radius(&self, fraction: f64) -> f64 {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.profile.enclosed_fraction(mid, self.radius) < fraction {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stretch_gives_the_profile() {
        for profile in [
            RadialProfile::Uniform,
            RadialProfile::InverseR,
            RadialProfile::PolytropeN1,
            RadialProfile::Plummer { scale_radius: 0.3 },
        ] {
            let sphere = Sphere {
                particles: 20_000,
                mass: 2.0,
                radius: 1.5,
                profile,
                internal_energy: Some(0.1),
                hfact: 1.2,
            };
            let ic = sphere.build().unwrap();
            let p = &ic.particles;
            let n = p.len();
            assert!((n as f64 / 20_000.0 - 1.0).abs() < 0.1, "{n}");
            let total: f64 = p.mass.iter().sum();
            assert!((total - 2.0).abs() < 1e-12);
            // The mass inside half the radius is the profile's (to a shell's worth).
            let inside = p.position.iter().filter(|x| x.length() < 0.75).count() as f64 / n as f64;
            let expected = profile.enclosed_fraction(0.5, 1.5);
            assert!(
                (inside - expected).abs() < 0.02,
                "{profile:?}: {inside} vs {expected}"
            );
        }
    }

    #[test]
    fn the_polytrope_density_integrates_to_its_mass() {
        let p = RadialProfile::PolytropeN1;
        let steps = 20_000;
        let mass: f64 = (0..steps)
            .map(|k| {
                let r = (k as f64 + 0.5) / steps as f64;
                4.0 * PI * r * r * p.density(r, 1.0, 1.0) / steps as f64
            })
            .sum();
        assert!((mass - 1.0).abs() < 1e-6, "{mass}");
    }
}
