//! Magnetised test problems (PHYSICS_REFERENCE §§4, 5, 7), all in periodic
//! boxes with B/rho set on every particle. Brio & Wu is
//! [`crate::ShockTube::brio_wu`].

use crate::problems::{
    InitialConditions, above_one, at_least, cubic_box_lattice, invalid, jitter_fraction, positive,
};
use crate::{LatticeKind, SetupError, lattice, perturb};
use sph_core::{Domain, FieldGroups, Particles, Vec3};
use std::f64::consts::PI;

/// Equal-mass particles at `positions` with density, pressure, velocity and
/// field given as functions of position; u from the pressure, h from the
/// density (h = hfact (m/rho)^(1/3)).
struct Magnetised<'a> {
    positions: Vec<Vec3>,
    hfact: f64,
    density: &'a dyn Fn(Vec3) -> f64,
    pressure: &'a dyn Fn(Vec3) -> f64,
    gamma: f64,
    velocity: &'a dyn Fn(Vec3) -> Vec3,
    field: &'a dyn Fn(Vec3) -> Vec3,
    mass: f64,
}

impl Magnetised<'_> {
    fn particles(self) -> Particles {
        let n = self.positions.len();
        let groups = FieldGroups {
            thermal: true,
            magnetic: true,
            ..FieldGroups::default()
        };
        let mut p = Particles::new(n, groups);
        let mut u = Vec::with_capacity(n);
        let mut b_over_rho = Vec::with_capacity(n);
        for (i, &x) in self.positions.iter().enumerate() {
            let rho = (self.density)(x);
            p.position[i] = x;
            p.velocity[i] = (self.velocity)(x);
            p.mass[i] = self.mass;
            p.density[i] = rho;
            p.smoothing_length[i] = self.hfact * (self.mass / rho).cbrt();
            u.push((self.pressure)(x) / ((self.gamma - 1.0) * rho));
            b_over_rho.push((self.field)(x) / rho);
        }
        if let Some(t) = p.thermal_mut() {
            t.internal_energy = u;
        }
        if let Some(m) = p.magnetic_mut() {
            m.set_b_over_rho(b_over_rho);
        }
        p
    }
}

/// The rules of a thin periodic slab of `cells` x `cells` x `layers`
/// (Orszag-Tang, the rotor): at least 8 cells across, so the flow's
/// smallest structures (a quarter of the box) span two cells.
fn validate_slab(cells: usize, layers: usize, gamma: f64, hfact: f64) -> Result<(), SetupError> {
    at_least("cells", cells, 8)?;
    at_least("layers", layers, 1)?;
    above_one("gamma", gamma)?;
    positive("hfact", hfact)?;
    Ok(())
}

fn slab(length_x: f64, length_y: f64, thickness: f64, origin: Vec3) -> Result<Domain, SetupError> {
    Domain::periodic(origin, origin + Vec3::new(length_x, length_y, thickness))
        .map_err(|e| invalid("domain", e.to_string()))
}

/// The circularly polarised Alfven wave (Toth 2000; PHYSICS_REFERENCE §4)
/// along x in the periodic slab [0, 1] x [0, T] x [0, T]: rho = 1, P = 0.1,
/// gamma = 5/3, B = (1, A sin 2 pi x, A cos 2 pi x), v = (0, B_y, B_z)
/// (v_perp = +B_perp: the wave travels along -x at v_A = 1, period 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlfvenWave {
    /// Lattice cells per wavelength (= particles per wavelength on a cubic
    /// lattice, twice that in layers on a close-packed one).
    pub cells_per_wavelength: usize,
    /// Lattice cells across y and z.
    pub transverse_cells: usize,
    /// Lattice kind.
    pub lattice: LatticeKind,
    /// Amplitude A of B_perp and v_perp.
    pub amplitude: f64,
    /// Gas pressure.
    pub pressure: f64,
    /// Adiabatic index.
    pub gamma: f64,
    /// h = hfact x spacing.
    pub hfact: f64,
}

impl AlfvenWave {
    /// Toth's parameters on a cubic lattice, 6 cells across.
    pub fn new(cells_per_wavelength: usize, hfact: f64) -> Self {
        Self {
            cells_per_wavelength,
            transverse_cells: 6,
            lattice: LatticeKind::Cubic,
            amplitude: 0.1,
            pressure: 0.1,
            gamma: 5.0 / 3.0,
            hfact,
        }
    }

    /// B_perp = (B_y, B_z) of the exact solution at `x` and time `t`.
    pub fn exact_b_perp(&self, x: f64, t: f64) -> (f64, f64) {
        let phase = 2.0 * PI * (x + t);
        (self.amplitude * phase.sin(), self.amplitude * phase.cos())
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        at_least("cells_per_wavelength", self.cells_per_wavelength, 4)?;
        at_least("transverse_cells", self.transverse_cells, 1)?;
        positive("pressure", self.pressure)?;
        if !self.amplitude.is_finite() {
            return Err(invalid(
                "amplitude",
                format!("{} must be finite", self.amplitude),
            ));
        }
        above_one("gamma", self.gamma)?;
        positive("hfact", self.hfact)?;
        Ok(())
    }

    /// Build the particles.
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let cell = 1.0 / self.cells_per_wavelength as f64;
        let width = cell * self.transverse_cells as f64;
        let domain = slab(1.0, width, width, Vec3::ZERO)?;
        let grid = lattice(&domain, self.lattice, self.cells_per_wavelength)?;
        let mass = width * width / grid.positions.len() as f64;
        let field = |x: Vec3| {
            let (by, bz) = self.exact_b_perp(x.x, 0.0);
            Vec3::new(1.0, by, bz)
        };
        let particles = Magnetised {
            positions: grid.positions,
            hfact: self.hfact,
            density: &|_| 1.0,
            pressure: &|_| self.pressure,
            gamma: self.gamma,
            velocity: &|x| {
                let b = field(x);
                Vec3::new(0.0, b.y, b.z)
            },
            field: &field,
            mass,
        }
        .particles();
        Ok(InitialConditions { domain, particles })
    }
}

/// The tensile-instability test (PHYSICS_REFERENCE §7): a uniform field
/// B = (1, 0, 0) in a periodic unit box at rest, rho = 1, P = beta/2, the
/// lattice jittered by a fraction of its spacing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TensileTest {
    /// Lattice cells per side.
    pub cells: usize,
    /// Lattice kind.
    pub lattice: LatticeKind,
    /// Plasma beta 2P/B^2.
    pub beta: f64,
    /// Jitter amplitude as a fraction of the particle spacing.
    pub jitter: f64,
    /// Seed of the jitter.
    pub seed: u64,
    /// Adiabatic index.
    pub gamma: f64,
    /// h = hfact x spacing.
    pub hfact: f64,
}

impl TensileTest {
    /// beta = 0.1 with a 1% jitter on a close-packed lattice (the suggested
    /// criterion's set-up, PHANTOM's lattice).
    pub fn new(cells: usize, hfact: f64) -> Self {
        Self {
            cells,
            lattice: LatticeKind::ClosePacked,
            beta: 0.1,
            jitter: 0.01,
            seed: 1,
            gamma: 5.0 / 3.0,
            hfact,
        }
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        at_least("cells", self.cells, 4)?;
        cubic_box_lattice("lattice", self.lattice)?;
        positive("beta", self.beta)?;
        jitter_fraction("jitter", self.jitter)?;
        above_one("gamma", self.gamma)?;
        positive("hfact", self.hfact)?;
        Ok(())
    }

    /// Build the particles.
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let domain =
            Domain::periodic_cube(0.0, 1.0).map_err(|e| invalid("domain", e.to_string()))?;
        let mut grid = lattice(&domain, self.lattice, self.cells)?;
        perturb(
            &mut grid.positions,
            &domain,
            self.jitter * grid.spacing,
            self.seed,
        );
        let mass = 1.0 / grid.positions.len() as f64;
        let pressure = 0.5 * self.beta;
        let particles = Magnetised {
            positions: grid.positions,
            hfact: self.hfact,
            density: &|_| 1.0,
            pressure: &|_| pressure,
            gamma: self.gamma,
            velocity: &|_| Vec3::ZERO,
            field: &|_| Vec3::X,
            mass,
        }
        .particles();
        Ok(InitialConditions { domain, particles })
    }
}

/// The Orszag-Tang vortex (PHYSICS_REFERENCE §5) in a thin periodic slab
/// [-0.5, 0.5]^2 x [0, T]: v = (-sin 2 pi y, sin 2 pi x, 0),
/// B = B0 (-sin 2 pi y, sin 4 pi x, 0) with B0 = 1/sqrt(4 pi),
/// P = 5/(12 pi), rho = 25/(36 pi); gamma = 5/3 in the standard problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrszagTang {
    /// Lattice cells along x and y.
    pub cells: usize,
    /// Lattice cells through the slab.
    pub layers: usize,
    /// Adiabatic index (5/3 in the standard problem).
    pub gamma: f64,
    /// h = hfact x spacing.
    pub hfact: f64,
}

impl OrszagTang {
    /// The vector potential of the initial field,
    /// A_z = B0 [cos(2 pi y)/(2 pi) + cos(4 pi x)/(4 pi)], so that
    /// B = grad A_z x z_hat (the alpha_E of [`with_planar_potentials`]).
    pub fn vector_potential(x: Vec3) -> f64 {
        let b0 = 1.0 / (4.0 * PI).sqrt();
        b0 * ((2.0 * PI * x.y).cos() / (2.0 * PI) + (4.0 * PI * x.x).cos() / (4.0 * PI))
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        validate_slab(self.cells, self.layers, self.gamma, self.hfact)
    }

    /// Build the particles (cubic lattice).
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.build_jittered(0.0, 0)
    }

    /// Build the particles on the cubic lattice with each particle displaced
    /// by a uniform random offset of up to `jitter` lattice spacings per axis
    /// (`seed` fixes them), v and B set at the displaced positions. The
    /// lattice is point-symmetric about the box centre and so is the flow:
    /// the net force of the Borve source term (Price 2012 Eq. 10), the
    /// price of its momentum non-conservation, cancels there to round-off;
    /// the jitter breaks that symmetry so the momentum error can be
    /// measured. `jitter` = 0 is [`OrszagTang::build`].
    pub fn build_jittered(&self, jitter: f64, seed: u64) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        jitter_fraction("jitter", jitter)?;
        let cell = 1.0 / self.cells as f64;
        let domain = slab(
            1.0,
            1.0,
            cell * self.layers as f64,
            Vec3::new(-0.5, -0.5, 0.0),
        )?;
        let mut grid = lattice(&domain, LatticeKind::Cubic, self.cells)?;
        if jitter > 0.0 {
            perturb(&mut grid.positions, &domain, jitter * grid.spacing, seed);
        }
        let rho0 = 25.0 / (36.0 * PI);
        let volume = cell * self.layers as f64;
        let mass = rho0 * volume / grid.positions.len() as f64;
        let b0 = 1.0 / (4.0 * PI).sqrt();
        let particles = Magnetised {
            positions: grid.positions,
            hfact: self.hfact,
            density: &|_| rho0,
            pressure: &|_| 5.0 / (12.0 * PI),
            gamma: self.gamma,
            velocity: &|x| Vec3::new(-(2.0 * PI * x.y).sin(), (2.0 * PI * x.x).sin(), 0.0),
            field: &|x| b0 * Vec3::new(-(2.0 * PI * x.y).sin(), (4.0 * PI * x.x).sin(), 0.0),
            mass,
        }
        .particles();
        Ok(InitialConditions { domain, particles })
    }
}

/// The MHD rotor (Balsara & Spicer 1999; PHYSICS_REFERENCE §5) in a thin
/// periodic slab [-0.5, 0.5]^2 x [0, T]: a disc r < 0.1 of density 10 in
/// rigid rotation (v_phi = 2 r/0.1) in gas of density 1 at rest, P = 1,
/// B = (5/sqrt(4 pi), 0, 0), gamma = 1.4 (Toth 2000), no taper (as PHANTOM). Equal
/// masses: the disc's lattice has round(10^(1/3) x layers) cells through
/// the slab and its in-plane spacing set so the density is exactly 10.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MhdRotor {
    /// Lattice cells along x and y outside the disc.
    pub cells: usize,
    /// Lattice cells through the slab outside the disc.
    pub layers: usize,
    /// Adiabatic index (1.4 in the standard problem).
    pub gamma: f64,
    /// h = hfact x spacing.
    pub hfact: f64,
}

impl MhdRotor {
    /// Radius of the disc.
    pub const RADIUS: f64 = 0.1;
    /// The uniform initial B_x, 5/sqrt(4 pi).
    pub const FIELD: f64 = 1.410_473_958_869_390_7;

    /// The Euler potential alpha_E of the uniform field: B_x = d A_z/dy
    /// gives A_z = B_x y, all of it a background gradient (0, B_x, 0) (pass
    /// it as `EulerPotentialParams::background[0]`; the remainder on the
    /// particles is 0: `with_planar_potentials(ic, |_| 0.0)`).
    pub fn potential_background() -> Vec3 {
        Vec3::new(0.0, Self::FIELD, 0.0)
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        validate_slab(self.cells, self.layers, self.gamma, self.hfact)
    }

    /// Build the particles (cubic lattices).
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let dx = 1.0 / self.cells as f64;
        let thickness = dx * self.layers as f64;
        let origin = Vec3::new(-0.5, -0.5, 0.0);
        let domain = slab(1.0, 1.0, thickness, origin)?;
        let mass = dx * dx * dx;
        let (r0, contrast) = (Self::RADIUS, 10.0f64);
        let mut positions = Vec::new();
        let in_disc = |p: Vec3| p.x * p.x + p.y * p.y < r0 * r0;
        for p in lattice(&domain, LatticeKind::Cubic, self.cells)?.positions {
            if !in_disc(p) {
                positions.push(p);
            }
        }
        // The disc: nz layers, in-plane spacing giving rho = 10 exactly.
        let nz = (contrast.cbrt() * self.layers as f64).round().max(1.0) as usize;
        let dz = thickness / nz as f64;
        let d_plane = (mass / (contrast * dz)).sqrt();
        let half = (r0 / d_plane).ceil() as i64 + 1;
        for k in 0..nz {
            for j in -half..half {
                for i in -half..half {
                    let p = Vec3::new(
                        (i as f64 + 0.5) * d_plane,
                        (j as f64 + 0.5) * d_plane,
                        (k as f64 + 0.5) * dz,
                    );
                    if in_disc(p) {
                        positions.push(p);
                    }
                }
            }
        }
        let omega = 2.0 / r0;
        let particles = Magnetised {
            positions,
            hfact: self.hfact,
            density: &|p| if in_disc(p) { contrast } else { 1.0 },
            pressure: &|_| 1.0,
            gamma: self.gamma,
            velocity: &|p| {
                if in_disc(p) {
                    omega * Vec3::new(-p.y, p.x, 0.0)
                } else {
                    Vec3::ZERO
                }
            },
            field: &|_| Vec3::new(Self::FIELD, 0.0, 0.0),
            mass,
        }
        .particles();
        Ok(InitialConditions { domain, particles })
    }
}

/// The divergence-advection test (Dedner et al. 2002; PHYSICS_REFERENCE
/// §6.4a) in a thin periodic slab [-0.5, 1.5]^2 x [0, T]: rho = 1, P = 6,
/// gamma 5/3, v = (1, 1, 0) (or at rest), B_z = 1/sqrt(4 pi) and the
/// non-solenoidal bump B_x = (1/sqrt(4 pi)) [(r/r0)^8 - 2 (r/r0)^4 + 1] for
/// r < r0 = 1/sqrt(8) about (0.5, 0.5). With `density_jump` > 1 the
/// particles with x > 0.5 are that much heavier (a density jump at x = 0.5
/// and at the periodic face), at the same pressure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DivbAdvection {
    /// Lattice cells along x and y (the box is 2 long).
    pub cells: usize,
    /// Lattice cells through the slab.
    pub layers: usize,
    /// Advect at v = (1, 1, 0), or keep the gas at rest.
    pub moving: bool,
    /// Density ratio across x = 0.5 (1 = uniform).
    pub density_jump: f64,
    /// h = hfact x spacing.
    pub hfact: f64,
}

impl DivbAdvection {
    /// The bump's peak B_x (and the uniform B_z).
    pub const B0: f64 = 0.282_094_791_773_878_14; // 1/sqrt(4 pi)

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        at_least("cells", self.cells, 8)?;
        at_least("layers", self.layers, 1)?;
        positive("density_jump", self.density_jump)?;
        positive("hfact", self.hfact)?;
        Ok(())
    }

    /// Build the particles (cubic lattice).
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let cell = 2.0 / self.cells as f64;
        let domain = slab(
            2.0,
            2.0,
            cell * self.layers as f64,
            Vec3::new(-0.5, -0.5, 0.0),
        )?;
        let grid = lattice(&domain, LatticeKind::Cubic, self.cells)?;
        let n = grid.positions.len();
        let jump = self.density_jump;
        let heavy = |x: Vec3| x.x > 0.5;
        let density = |x: Vec3| if heavy(x) { jump } else { 1.0 };
        let volume = domain.lengths().element_product();
        let base_mass = volume / n as f64;
        let r0 = 1.0 / 8f64.sqrt();
        let field = |x: Vec3| {
            let r = ((x.x - 0.5).powi(2) + (x.y - 0.5).powi(2)).sqrt() / r0;
            let bump = if r < 1.0 {
                r.powi(8) - 2.0 * r.powi(4) + 1.0
            } else {
                0.0
            };
            Vec3::new(Self::B0 * bump, 0.0, Self::B0)
        };
        let velocity = if self.moving {
            Vec3::new(1.0, 1.0, 0.0)
        } else {
            Vec3::ZERO
        };
        let mut particles = Magnetised {
            positions: grid.positions,
            hfact: self.hfact,
            density: &density,
            pressure: &|_| 6.0,
            gamma: 5.0 / 3.0,
            velocity: &|_| velocity,
            field: &field,
            mass: base_mass,
        }
        .particles();
        // Heavier particles carry the jump; h follows from their density.
        for i in 0..particles.len() {
            let x = particles.position[i];
            if heavy(x) {
                particles.mass[i] = base_mass * jump;
                particles.smoothing_length[i] = self.hfact * (base_mass / 1.0).cbrt();
            }
        }
        Ok(InitialConditions { domain, particles })
    }
}

/// Give magnetised initial conditions Euler potentials for a field in the
/// x-y plane, B = grad A_z x z_hat: alpha_E = A_z (carried by the
/// particles) and beta_E = z (the background gradient of
/// `sph_cleaning::EulerPotentialParams::planar`, so the stored remainder is
/// 0). PHYSICS_REFERENCE §12. B/rho is left as set: the engine derives B from
/// the potentials at every evaluation.
pub fn with_planar_potentials(
    mut ic: InitialConditions,
    vector_potential: impl Fn(Vec3) -> f64,
) -> InitialConditions {
    let groups = FieldGroups {
        euler_potentials: true,
        ..ic.particles.groups()
    };
    let mut particles = ic.particles.with_groups(groups);
    let alpha: Vec<f64> = particles
        .position
        .iter()
        .map(|&x| vector_potential(x))
        .collect();
    if let Some(e) = particles.euler_potentials_mut() {
        e.alpha = alpha;
    }
    ic.particles = particles;
    ic
}

/// The field loop (Gardiner & Stone 2005) in a thin periodic slab
/// [-1, 1] x [-0.5, 0.5] x [0, T]: rho = 1, P = 1, gamma 5/3, the whole gas
/// moving at v = (2, 1, 0) (one crossing of the box per unit time along
/// both axes), B = grad A_z x z_hat with A_z = A0 (R - r) inside r < R =
/// 0.3 about the origin, A0 = 1e-3: |B| = A0 inside the loop and 0 outside,
/// plasma beta 2e6 (a passive field). The loop's energy is
/// A0^2 pi R^2 T / 2 for any advection scheme that keeps it; a lattice
/// jitter makes the particles move relative to each other, so dissipation
/// has something to act on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldLoop {
    /// Close-packed lattice cells along y (twice as many along x; 4
    /// particles each).
    pub cells: usize,
    /// Close-packed cells through the slab.
    pub layers: usize,
    /// Jitter amplitude as a fraction of the spacing (0: a perfect lattice).
    pub jitter: f64,
    /// h = hfact x spacing.
    pub hfact: f64,
    /// Adiabatic index: u is set so that P = 1 for it.
    pub gamma: f64,
}

impl FieldLoop {
    /// A0.
    pub const AMPLITUDE: f64 = 1e-3;
    /// R.
    pub const RADIUS: f64 = 0.3;

    /// The vector potential A_z (the alpha_E of [`with_planar_potentials`]).
    pub fn vector_potential(x: Vec3) -> f64 {
        let r = (x.x * x.x + x.y * x.y).sqrt();
        Self::AMPLITUDE * (Self::RADIUS - r).max(0.0)
    }

    /// B = grad A_z x z_hat = A0 (-y, x, 0)/r inside the loop.
    pub fn field(x: Vec3) -> Vec3 {
        let r = (x.x * x.x + x.y * x.y).sqrt();
        if r < Self::RADIUS && r > 0.0 {
            Self::AMPLITUDE * Vec3::new(-x.y, x.x, 0.0) / r
        } else {
            Vec3::ZERO
        }
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        at_least("cells", self.cells, 4)?;
        at_least("layers", self.layers, 1)?;
        jitter_fraction("jitter", self.jitter)?;
        above_one("gamma", self.gamma)?;
        positive("hfact", self.hfact)?;
        Ok(())
    }

    /// Build the particles (close-packed lattice) with B/rho set; add the
    /// potentials with [`with_planar_potentials`] and
    /// [`FieldLoop::vector_potential`].
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let cell = 1.0 / self.cells as f64;
        let domain = slab(
            2.0,
            1.0,
            cell * self.layers as f64,
            Vec3::new(-1.0, -0.5, 0.0),
        )?;
        // Close-packed: a perfect cubic lattice in uniform motion drifts off
        // its equilibrium (velocity noise 3e-2 after two crossings at 32
        // cells, against 8e-5 close-packed), and the noise then drives the
        // dissipation.
        let mut grid = lattice(&domain, LatticeKind::ClosePacked, 2 * self.cells)?;
        perturb(&mut grid.positions, &domain, self.jitter * grid.spacing, 7);
        let mass = domain.lengths().element_product() / grid.positions.len() as f64;
        let particles = Magnetised {
            positions: grid.positions,
            hfact: self.hfact,
            density: &|_| 1.0,
            pressure: &|_| 1.0,
            gamma: self.gamma,
            velocity: &|_| Vec3::new(2.0, 1.0, 0.0),
            field: &Self::field,
            mass,
        }
        .particles();
        Ok(InitialConditions { domain, particles })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rotor_field_constant_is_five_over_root_four_pi() {
        assert!((MhdRotor::FIELD - 5.0 / (4.0 * PI).sqrt()).abs() < 1e-15);
    }

    #[test]
    fn problems_have_the_stated_fields_and_masses() {
        let wave = AlfvenWave::new(16, 1.2).build().unwrap();
        assert_eq!(wave.particles.len(), 16 * 6 * 6);
        let total: f64 = wave.particles.mass.iter().sum();
        assert!((total - wave.domain.lengths().element_product()).abs() < 1e-12);
        let m = wave.particles.magnetic().unwrap();
        assert!(m.evolved.iter().all(|b| b.x == 1.0));
        let rotor = MhdRotor {
            cells: 32,
            layers: 2,
            gamma: 1.4,
            hfact: 1.2,
        }
        .build()
        .unwrap();
        let p = &rotor.particles;
        let disc_mass: f64 = (0..p.len())
            .filter(|&i| p.density[i] > 5.0)
            .map(|i| p.mass[i])
            .sum();
        // 10 x the disc volume (pi r0^2 T), to the lattice's discreteness.
        let expected = 10.0 * PI * 0.01 * rotor.domain.lengths().z;
        assert!(
            (disc_mass / expected - 1.0).abs() < 0.05,
            "{disc_mass} vs {expected}"
        );
        let ot = OrszagTang {
            cells: 16,
            layers: 2,
            gamma: 5.0 / 3.0,
            hfact: 1.2,
        }
        .build()
        .unwrap();
        assert_eq!(ot.particles.len(), 16 * 16 * 2);
    }

    #[test]
    fn jittered_orszag_tang_sets_the_flow_at_the_displaced_positions() {
        let setup = OrszagTang {
            cells: 16,
            layers: 2,
            gamma: 5.0 / 3.0,
            hfact: 1.2,
        };
        let lattice = setup.build().unwrap();
        let jittered = setup.build_jittered(0.1, 5).unwrap();
        assert_eq!(
            setup.build_jittered(0.0, 5).unwrap().particles,
            lattice.particles
        );
        let (a, b) = (&lattice.particles, &jittered.particles);
        let spacing = 1.0 / 16.0;
        let mut largest: f64 = 0.0;
        for i in 0..a.len() {
            let d = jittered.domain.separation(b.position[i], a.position[i]);
            largest = largest.max(d.abs().max_element());
            let x = b.position[i];
            let v = Vec3::new(-(2.0 * PI * x.y).sin(), (2.0 * PI * x.x).sin(), 0.0);
            assert!((b.velocity[i] - v).length() < 1e-14);
        }
        assert!(largest > 0.05 * spacing && largest <= 0.1 * spacing + 1e-15);
        // Deterministic, and refused outside [0, 0.5).
        assert_eq!(setup.build_jittered(0.1, 5).unwrap().particles, *b);
        assert!(setup.build_jittered(0.5, 5).is_err());
        assert!(setup.build_jittered(f64::NAN, 5).is_err());
    }
}
