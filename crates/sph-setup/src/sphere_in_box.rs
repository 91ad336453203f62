//! The magnetised, rotating cloud of Price, Tricco & Bate (2012, MNRAS
//! 423, L45: "PTB12"; the seed's Fig. 1; PHYSICS_REFERENCE.md §11), in
//! the form of PHANTOM's sphere-in-box set-up: a uniform sphere in
//! solid-body rotation about z, threaded by a uniform field along z, inside
//! a cube of a medium `density_contrast` times less dense (in pressure
//! balance through the EOS's warm branch:
//! `sph_hydro::eos::WarmMedium`).
//!
//! Built in G = 1 code units of the sphere's mass and radius (M = R = 1;
//! the scene's `[units]` say what they are in cgs). The defaults are
//! PTB12's (PHANTOM's): M = 1 Msun, R = 4e16 cm, Omega = 1.77e-13 rad/s
//! ([`MagnetisedCollapse::PTB12_ANGULAR_VELOCITY`] in these units),
//! contrast 30, a cube of side 4 R, mu = 5.
//!
//! The field follows from the mass-to-flux ratio in units of the critical
//! one, mu = (M/Phi)/(M/Phi)_crit with Phi = pi R^2 B0 and (Mouschovias &
//! Spitzer 1976) (M/Phi)_crit = (c1/(3 pi)) sqrt(5/G), c1 = 0.53, in
//! Gaussian units; with mu0 = 1 code units (B_code = B_G/sqrt(4 pi)) that
//! is (c1/(3 pi)) sqrt(20 pi / G) = 0.4458 for G = 1
//! ([`critical_mass_to_flux`]). mu = infinity means no field.
//!
//! Both regions are close-packed lattices of equal-mass particles: the
//! sphere's particles m = M/N and the medium's spacing set so that
//! m / (its volume per particle) is the sphere's density over the
//! contrast. The domain is the periodic cube, as in PHANTOM: the gas is
//! periodic and the cloud's gravity isolated (the scene's `[gravity]
//! periodic = "isolated"`; no Ewald sums). In an open cube the medium's
//! faces expand into vacuum at its sound speed from t = 0, and that free
//! surface is the larger source of div B errors (docs/collapse.md).

use crate::problems::{InitialConditions, invalid, positive};
use crate::{LatticeKind, SetupError, lattice};
use sph_core::{Domain, FieldGroups, Particles, Vec3};
use std::f64::consts::PI;

/// Mouschovias & Spitzer's (1976) c1 in (M/Phi)_crit = (c1/(3 pi)) sqrt(5/G).
const MOUSCHOVIAS_SPITZER_C1: f64 = 0.53;

/// The critical mass-to-flux ratio (M/Phi)_crit in G = 1, mu0 = 1 code
/// units: (c1/(3 pi)) sqrt(5/G) Gaussian times sqrt(4 pi) (module doc).
pub fn critical_mass_to_flux() -> f64 {
    MOUSCHOVIAS_SPITZER_C1 / (3.0 * PI) * (20.0 * PI).sqrt()
}

/// The magnetised sphere in a box (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagnetisedCollapse {
    /// About how many particles in the sphere (the medium adds
    /// (box^3/(4 pi/3) - 1)/contrast times as many).
    pub particles: usize,
    /// rho_sphere / rho_medium (> 1).
    pub density_contrast: f64,
    /// The cube's side in sphere radii (> 2).
    pub box_size: f64,
    /// Omega of the sphere's rotation about z (code units; the medium is at rest).
    pub angular_velocity: f64,
    /// mu = (M/Phi)/(M/Phi)_crit of the sphere (> 0; infinity: no field).
    pub mass_to_flux: f64,
    /// h = hfact (m/rho)^(1/3).
    pub hfact: f64,
}

impl MagnetisedCollapse {
    /// Omega = 1.77e-13 rad/s (PTB12, PHANTOM's default) in the code time
    /// of M = 1 Msun, R = 4e16 cm, G = 1: sqrt(R^3 / (G M)) = 6.9444e11 s.
    pub const PTB12_ANGULAR_VELOCITY: f64 = 0.122_915_72;

    /// PTB12's cloud with `particles` in the sphere and mass-to-flux `mu`.
    pub fn ptb12(particles: usize, mass_to_flux: f64, hfact: f64) -> Self {
        Self {
            particles,
            density_contrast: 30.0,
            box_size: 4.0,
            angular_velocity: Self::PTB12_ANGULAR_VELOCITY,
            mass_to_flux,
            hfact,
        }
    }

    /// The sphere's density 3 M / (4 pi R^3) with M = R = 1.
    pub fn sphere_density() -> f64 {
        3.0 / (4.0 * PI)
    }

    /// The free-fall time of the sphere, sqrt(3 pi / (32 G rho)) = pi/(2 sqrt 2).
    pub fn free_fall_time() -> f64 {
        (3.0 * PI / (32.0 * Self::sphere_density())).sqrt()
    }

    /// The field B0 along z for the mass-to-flux ratio (0 for mu = infinity):
    /// M / (pi R^2 mu (M/Phi)_crit).
    pub fn field_strength(&self) -> f64 {
        if self.mass_to_flux.is_infinite() {
            0.0
        } else {
            1.0 / (PI * self.mass_to_flux * critical_mass_to_flux())
        }
    }

    /// The medium's cube side and its close-packed cells per side for a
    /// sphere of `sphere_particles`: each cell holds 4 m at the medium's
    /// density (m = 1/`sphere_particles`), and the side is `box_size`
    /// rounded to whole cells (within half a cell), so the lattice tiles
    /// the cube at exactly the medium's density.
    pub fn medium_lattice(&self, sphere_particles: usize) -> (f64, usize) {
        let rho_medium = Self::sphere_density() / self.density_contrast;
        let cell = (4.0 / (sphere_particles as f64 * rho_medium)).cbrt();
        let cells = ((self.box_size / cell).round() as usize).max(1);
        (cells as f64 * cell, cells)
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        crate::problems::at_least("particles", self.particles, 100)?;
        positive("hfact", self.hfact)?;
        if !(self.density_contrast.is_finite() && self.density_contrast > 1.0) {
            return Err(invalid(
                "density_contrast",
                format!("{} must be finite and > 1", self.density_contrast),
            ));
        }
        if !(self.box_size.is_finite() && self.box_size > 2.0) {
            return Err(invalid(
                "box_size",
                format!(
                    "{} must be finite and > 2 (the sphere's diameter)",
                    self.box_size
                ),
            ));
        }
        if !self.angular_velocity.is_finite() {
            return Err(invalid("angular_velocity", "must be finite"));
        }
        if self.mass_to_flux.is_nan() || self.mass_to_flux <= 0.0 {
            return Err(invalid(
                "mu",
                format!("{} must be > 0 (inf: no field)", self.mass_to_flux),
            ));
        }
        Ok(())
    }

    /// Build the particles (the periodic cube, no internal energy: the gas
    /// is barotropic; a magnetic field unless mu = infinity).
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        // Four particles per close-packed cell of side a: N = (4 pi/3) 4/a^3.
        let sphere_cell = (16.0 * PI / (3.0 * self.particles as f64)).cbrt();
        let sphere_cells = 2 * (1.0 / sphere_cell).ceil() as usize;
        let sphere_side = sphere_cells as f64 * sphere_cell;
        let sphere: Vec<Vec3> = cut(sphere_side, sphere_cells, |x| x.length() < 1.0)?;
        let n_sphere = sphere.len();
        let m = 1.0 / n_sphere as f64;
        let rho_sphere = Self::sphere_density();
        let rho_medium = rho_sphere / self.density_contrast;
        let (side, medium_cells) = self.medium_lattice(n_sphere);
        let medium: Vec<Vec3> = cut(side, medium_cells, |x| x.length() >= 1.0)?;
        let n = n_sphere + medium.len();
        let b0 = self.field_strength();
        let groups = FieldGroups {
            thermal: false,
            magnetic: b0 > 0.0,
            ..FieldGroups::default()
        };
        let mut particles = Particles::new(n, groups);
        let mut b_over_rho = Vec::with_capacity(n);
        for (i, (x, rho)) in sphere
            .iter()
            .map(|&x| (x, rho_sphere))
            .chain(medium.iter().map(|&x| (x, rho_medium)))
            .enumerate()
        {
            particles.position[i] = x;
            particles.mass[i] = m;
            particles.density[i] = rho;
            particles.smoothing_length[i] = self.hfact * (m / rho).cbrt();
            if i < n_sphere {
                particles.velocity[i] = Vec3::Z.cross(x) * self.angular_velocity;
            }
            b_over_rho.push(Vec3::new(0.0, 0.0, b0) / rho);
        }
        if let Some(magnetic) = particles.magnetic_mut() {
            magnetic.set_b_over_rho(b_over_rho);
        }
        let domain = Domain::periodic_cube(-0.5 * side, 0.5 * side)
            .map_err(|e| invalid("box_size", e.to_string()))?;
        Ok(InitialConditions { domain, particles })
    }
}

/// The close-packed lattice of `cells` per side over the cube of side
/// `side` centred on the origin, kept where `keep` holds.
fn cut(side: f64, cells: usize, keep: impl Fn(Vec3) -> bool) -> Result<Vec<Vec3>, SetupError> {
    let cube = Domain::periodic_cube(-0.5 * side, 0.5 * side)
        .map_err(|e| invalid("box_size", e.to_string()))?;
    let grid = lattice(&cube, LatticeKind::ClosePacked, cells)?;
    Ok(grid.positions.into_iter().filter(|x| keep(*x)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cloud's numbers against PTB12's (PHYSICS_REFERENCE.md §11):
    /// M = 1 in the sphere exactly, the medium's density 1/30 of it to the
    /// sphere's cut (the lattice's points against the particles inside
    /// the surface: 2% bound), the cube's side 4 R to half a medium cell, B0
    /// from mu = 5 in Gauss 1.6e-4 (the reference's own arithmetic, 1%),
    /// beta_rot = Omega^2 R^3/(3 G M) = 0.005 to the lattice's moment of
    /// inertia (1%); mu = infinity leaves no field at all.
    #[test]
    fn the_cloud_has_ptb12s_mass_field_rotation_and_contrast() {
        let cloud = MagnetisedCollapse::ptb12(20_000, 5.0, 1.2);
        let ic = cloud.build().unwrap();
        let p = &ic.particles;
        let in_sphere: Vec<usize> = (0..p.len())
            .filter(|&i| p.position[i].length() < 1.0)
            .collect();
        let sphere_mass: f64 = in_sphere.iter().map(|&i| p.mass[i]).sum();
        assert!(
            (sphere_mass - 1.0).abs() < 1e-12,
            "sphere mass {sphere_mass}"
        );
        assert!(p.mass.iter().all(|&m| m == p.mass[0]), "equal masses");
        let medium_mass = p.mass.iter().sum::<f64>() - sphere_mass;
        let (side, _) = cloud.medium_lattice(in_sphere.len());
        assert!((side / cloud.box_size - 1.0).abs() < 0.05, "side {side}");
        let medium_volume = side.powi(3) - 4.0 * PI / 3.0;
        assert!(ic.domain.any_periodic() && (ic.domain.lengths().x - side).abs() < 1e-12);
        let contrast = MagnetisedCollapse::sphere_density() / (medium_mass / medium_volume);
        println!(
            "{} in the sphere, {} in the medium; contrast {contrast:.3}",
            in_sphere.len(),
            p.len() - in_sphere.len()
        );
        assert!((contrast / 30.0 - 1.0).abs() < 0.02, "contrast {contrast}");
        assert!(
            (in_sphere.len() as f64 / 20_000.0 - 1.0).abs() < 0.05,
            "{} in the sphere",
            in_sphere.len()
        );
        // The field in Gauss with the collapse's units (1 Msun, 4e16 cm).
        let units =
            sph_core::units::CodeUnits::with_unit_gravity(4e16, sph_core::units::SOLAR_MASS_G);
        let gauss = cloud.field_strength() * units.magnetic_field_gauss();
        println!("B0 = {gauss:.4e} G");
        assert!((gauss / 1.6e-4 - 1.0).abs() < 0.02, "B0 = {gauss} G");
        let b = p.magnetic().unwrap();
        assert!((b.field(0, p.density[0]).z - cloud.field_strength()).abs() < 1e-14);
        // Rotation: the sphere's kinetic energy over |E_grav| = 3/5.
        let omega_seconds = MagnetisedCollapse::PTB12_ANGULAR_VELOCITY / units.time_s;
        assert!(
            (omega_seconds / 1.77e-13 - 1.0).abs() < 1e-5,
            "Omega {omega_seconds}"
        );
        let kinetic: f64 = in_sphere
            .iter()
            .map(|&i| 0.5 * p.mass[i] * p.velocity[i].length_squared())
            .sum();
        let beta = kinetic / 0.6;
        let expected = cloud.angular_velocity.powi(2) / 3.0;
        assert!(
            (beta / expected - 1.0).abs() < 0.01,
            "beta_rot {beta} vs {expected}"
        );
        assert!((expected - 0.005).abs() < 1e-4);
        assert!(
            (0..p.len())
                .filter(|i| !in_sphere.contains(i))
                .all(|i| p.velocity[i] == Vec3::ZERO),
            "the medium is at rest"
        );
        // mu = infinity: no magnetic arrays.
        let unmagnetised = MagnetisedCollapse {
            mass_to_flux: f64::INFINITY,
            ..cloud
        };
        assert!(unmagnetised.build().unwrap().particles.magnetic().is_none());
        // Bad parameters are named.
        let bad = |c: MagnetisedCollapse| match c.build() {
            Err(SetupError::InvalidParameter { parameter, .. }) => parameter,
            other => panic!("accepted: {other:?}"),
        };
        assert_eq!(
            bad(MagnetisedCollapse {
                mass_to_flux: 0.0,
                ..cloud
            }),
            "mu"
        );
        assert_eq!(
            bad(MagnetisedCollapse {
                mass_to_flux: f64::NAN,
                ..cloud
            }),
            "mu"
        );
        assert_eq!(
            bad(MagnetisedCollapse {
                box_size: 1.5,
                ..cloud
            }),
            "box_size"
        );
        assert_eq!(
            bad(MagnetisedCollapse {
                density_contrast: 1.0,
                ..cloud
            }),
            "density_contrast"
        );
    }
}
