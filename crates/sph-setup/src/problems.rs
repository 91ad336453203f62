//! The standard hydrodynamics test problems (PHYSICS_REFERENCE.md §§2, 8).

use crate::riemann::{ExactRiemann, Primitive};
use crate::{LatticeKind, SetupError, lattice, sedov_xi0};
use sph_core::{Boundary, Domain, FieldGroups, Particles, Vec3};
use sph_kernels::KernelChoice;

/// Particles and domain ready for a simulation.
#[derive(Debug, Clone)]
pub struct InitialConditions {
    /// The domain.
    pub domain: Domain,
    /// The particles, with internal energy when the problem sets one.
    pub particles: Particles,
}

pub(crate) fn invalid(parameter: &'static str, reason: impl Into<String>) -> SetupError {
    SetupError::InvalidParameter {
        parameter,
        reason: reason.into(),
    }
}

/// `Ok` when `value` is at least `min`.
pub(crate) fn at_least(
    parameter: &'static str,
    value: usize,
    min: usize,
) -> Result<(), SetupError> {
    if value < min {
        Err(invalid(
            parameter,
            format!("{value} must be at least {min}"),
        ))
    } else {
        Ok(())
    }
}

/// `Ok` when `value` is finite and >= 0.
pub(crate) fn non_negative(parameter: &'static str, value: f64) -> Result<(), SetupError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(
            parameter,
            format!("{value} must be finite and >= 0"),
        ))
    }
}

/// `Ok` when every component of `value` is finite.
pub(crate) fn finite(parameter: &'static str, value: Vec3) -> Result<(), SetupError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid(parameter, format!("{value:?} must be finite")))
    }
}

/// `Ok` when `gamma` is finite and > 1 (a gas set up by its pressure).
pub(crate) fn above_one(parameter: &'static str, gamma: f64) -> Result<(), SetupError> {
    if gamma.is_finite() && gamma > 1.0 {
        Ok(())
    } else {
        Err(invalid(
            parameter,
            format!("{gamma} must be finite and greater than 1"),
        ))
    }
}

/// `Ok` when the lattice tiles a cube: the hexagonal cell (1 x sqrt 3 x
/// 2 sqrt(2/3)) does not, so it serves only the shock tubes' slabs.
pub(crate) fn cubic_box_lattice(
    parameter: &'static str,
    kind: LatticeKind,
) -> Result<(), SetupError> {
    if kind == LatticeKind::Hexagonal {
        Err(invalid(
            parameter,
            "the hexagonal lattice does not tile a cubic box; use close-packed or cubic",
        ))
    } else {
        Ok(())
    }
}

/// `Ok` when a jitter, in lattice spacings, is in [0, 0.5).
pub(crate) fn jitter_fraction(parameter: &'static str, jitter: f64) -> Result<(), SetupError> {
    if jitter.is_finite() && (0.0..0.5).contains(&jitter) {
        Ok(())
    } else {
        Err(invalid(
            parameter,
            format!("{jitter} must be in [0, 0.5) lattice spacings"),
        ))
    }
}

pub(crate) fn positive(parameter: &'static str, value: f64) -> Result<f64, SetupError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(invalid(
            parameter,
            format!("{value} must be finite and positive"),
        ))
    }
}

/// One side of a Riemann problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidState {
    /// Density.
    pub density: f64,
    /// Pressure.
    pub pressure: f64,
    /// Velocity.
    pub velocity: Vec3,
    /// Magnetic field (mu0 = 1 code units); zero for hydrodynamics.
    pub magnetic_field: Vec3,
}

/// A shock tube along x: two uniform states meeting at x = 0 in [-0.5, 0.5],
/// as PHANTOM sets it up (`set_shock`): a 3D slab, periodic in y and z,
/// equal-mass particles on a lattice per side with a whole number of cells
/// across the slab and the x spacing chosen so that each side's number
/// density is its density exactly; walls of fixed particles beyond
/// x = +-0.5 continue each lattice for two kernel supports and move with
/// their side's velocity (so states with v_x != 0 keep their walls). The
/// slab's thickness is checked against the kernel's reach at the largest h
/// the flow reaches ([`ShockTube::lowest_density`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShockTube {
    /// State for x < 0.
    pub left: FluidState,
    /// State for x > 0.
    pub right: FluidState,
    /// Adiabatic index.
    pub gamma: f64,
    /// The left half's length (x in [-0.5, 0]) in the lattice's x spacings:
    /// cubic spacings, fcc (100) layers, or hcp rows' particles (PHANTOM's
    /// `nx`). The x spacing is then adjusted by up to a few per cent so that
    /// each side holds its density exactly with equal masses.
    pub resolution: usize,
    /// Slab thickness in y and z, in particle spacings of the lower-density
    /// side; it must hold more than two kernel radii.
    pub transverse_spacings: usize,
    /// Kernel (its support sets the wall thickness and the minimum slab).
    pub kernel: KernelChoice,
    /// Lattice of both sides: PHANTOM's hexagonal close packing by default
    /// (the fcc lattice, stretched along x by a rarefaction, holds a
    /// pressure error that does not converge away: docs/validation.md).
    pub lattice: LatticeKind,
    /// Width of the initial smoothing of pressure and velocity across x = 0,
    /// in left-side particle spacings (0 = a sharp step). The states follow
    /// the Fermi profile q = (q_L + q_R e^(x/w)) / (1 + e^(x/w)) of Monaghan
    /// (1997, JCP 136, 298), as PHANTOM's `smooth_fac`; since w scales with
    /// the spacing, the smoothed problem converges to the sharp one, without
    /// the start-up error an unsmoothed jump in u leaves at the contact.
    pub smoothing: f64,
    /// h = hfact x spacing.
    pub hfact: f64,
    /// How long the tube will run (its end time; 0 = not known): a side
    /// whose state flows into the tube starts that much further back.
    pub duration: f64,
}

impl ShockTube {
    /// Sod (1978) as PHANTOM and ndspmhd run it: rho 1 | 0.125, P 1 | 0.1,
    /// at rest, gamma 5/3 unless given.
    pub fn sod(resolution: usize, gamma: f64, kernel: KernelChoice) -> Self {
        Self {
            left: FluidState {
                density: 1.0,
                pressure: 1.0,
                velocity: Vec3::ZERO,
                magnetic_field: Vec3::ZERO,
            },
            right: FluidState {
                density: 0.125,
                pressure: 0.1,
                velocity: Vec3::ZERO,
                magnetic_field: Vec3::ZERO,
            },
            gamma,
            resolution,
            transverse_spacings: 8,
            kernel,
            lattice: LatticeKind::Hexagonal,
            smoothing: 0.0,
            hfact: kernel.default_hfact(),
            duration: 0.0,
        }
    }

    /// Brio & Wu (1988) (PHYSICS_REFERENCE §3): rho 1 | 0.125, P 1 | 0.1,
    /// B = (0.75, 1, 0) | (0.75, -1, 0), at rest, gamma = 2, run to t = 0.1.
    pub fn brio_wu(resolution: usize, kernel: KernelChoice) -> Self {
        let mut tube = Self::sod(resolution, 2.0, kernel);
        tube.left.magnetic_field = Vec3::new(0.75, 1.0, 0.0);
        tube.right.magnetic_field = Vec3::new(0.75, -1.0, 0.0);
        tube
    }

    /// The lowest density the flow reaches, which sets the largest h: for a
    /// hydrodynamic tube the exact Riemann solution's (Toro 2009 ch. 4; the
    /// lower of the initial and star densities), for a magnetised one the
    /// same solution with the transverse magnetic pressure added to the gas
    /// pressure (an estimate: the MHD solution has more waves). Vacuum-forming
    /// states are refused.
    pub fn lowest_density(&self) -> Result<f64, SetupError> {
        let primitive = |s: &FluidState| {
            let b = s.magnetic_field;
            Primitive {
                density: s.density,
                velocity: s.velocity.x,
                pressure: s.pressure + 0.5 * (b.y * b.y + b.z * b.z),
            }
        };
        let (left, right) = (primitive(&self.left), primitive(&self.right));
        if left.pressure <= 0.0 || right.pressure <= 0.0 {
            // A cold side: no rarefaction below its density can be bounded
            // by the ideal-gas solution; the initial densities stand.
            return Ok(left.density.min(right.density));
        }
        let exact = ExactRiemann::solve(left, right, self.gamma)
            .map_err(|e| invalid("velocity", format!("left and right states: {e}")))?;
        let (star_left, star_right) = exact.star_densities();
        Ok(left
            .density
            .min(right.density)
            .min(star_left)
            .min(star_right))
    }

    /// Check the parameters (the slab's thickness against the kernel is
    /// checked when the particles are built, from the lattice).
    pub fn validate(&self) -> Result<(), SetupError> {
        at_least("resolution", self.resolution, 4)?;
        at_least("transverse_spacings", self.transverse_spacings, 1)?;
        for (keys, s) in [
            (
                [
                    "left.density",
                    "left.pressure",
                    "left.velocity",
                    "left.magnetic_field",
                ],
                &self.left,
            ),
            (
                [
                    "right.density",
                    "right.pressure",
                    "right.velocity",
                    "right.magnetic_field",
                ],
                &self.right,
            ),
        ] {
            positive(keys[0], s.density)?;
            non_negative(keys[1], s.pressure)?;
            finite(keys[2], s.velocity)?;
            finite(keys[3], s.magnetic_field)?;
        }
        non_negative("duration", self.duration)?;
        non_negative("smoothing", self.smoothing)?;
        above_one("gamma", self.gamma)?;
        positive("hfact", self.hfact)?;
        Ok(())
    }

    /// Build the particles. Internal energies follow from P = (gamma-1) rho u;
    /// the particles carry B/rho when either side has a field.
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let support = self.kernel.radius() * self.hfact;
        let kind = self.lattice;
        let basis = kind.basis();
        let per_cell = basis.len() as f64;
        // The left cell from the resolution (`resolution` x spacings of the
        // lattice across the left half), isotropic in the lattice's shape.
        let cell_left =
            kind.cell_shape() * (0.5 * spacings_per_cell(kind) / self.resolution as f64);
        // Volume per particle at density rho, with the left side's mass.
        let volume_at =
            |rho: f64| cell_left.x * cell_left.y * cell_left.z / per_cell * self.left.density / rho;
        // The sparser side's cell, were it isotropic, sets the slab: a whole
        // number of its cells across y and z.
        let sparse = self.left.density.min(self.right.density);
        let cell_sparse = cell_left * (self.left.density / sparse).cbrt();
        let spacing_sparse = volume_at(sparse).cbrt();
        let across = |edge: f64| {
            (self.transverse_spacings as f64 * spacing_sparse / edge)
                .round()
                .max(1.0)
        };
        let transverse = (
            across(cell_sparse.y) * cell_sparse.y,
            across(cell_sparse.z) * cell_sparse.z,
        );
        // The slab must hold the kernel's search diameter at the largest h
        // the flow reaches (the periodic images of a neighbour must not
        // overlap), with room for h to vary about it.
        let largest_h = self.hfact * volume_at(self.lowest_density()?).cbrt();
        let needed = 2.0 * self.kernel.radius() * largest_h * SLAB_HEADROOM;
        if transverse.0.min(transverse.1) <= needed {
            return Err(invalid(
                "transverse_spacings",
                format!(
                    "{} spacings is too thin for the kernel support at the largest h this \
                     problem reaches ({largest_h:.4}); use at least {}",
                    self.transverse_spacings,
                    (needed / spacing_sparse).floor() as usize + 1
                ),
            ));
        }
        let mass = self.left.density * volume_at(self.left.density);
        // Each side: whole cells across the slab (so the periodic tiling is
        // seamless), and the cell's x edge set from equal masses so that the
        // number density is the requested density exactly (PHANTOM's
        // `set_shock` does the same on its right half). The lattices start
        // half a layer from x = 0 and continue beyond x = +-0.5 as walls of
        // fixed particles at least two kernel supports deep.
        let mut positions = Vec::new();
        let mut sides = Vec::new();
        let mut fixed = Vec::new();
        let mut extent = [0.5; 2];
        for (sign, state) in [(-1.0f64, &self.left), (1.0, &self.right)] {
            let isotropic = cell_left * (self.left.density / state.density).cbrt();
            let n_y = (transverse.0 / isotropic.y).round().max(1.0) as usize;
            let n_z = (transverse.1 / isotropic.z).round().max(1.0) as usize;
            let (a_y, a_z) = (transverse.0 / n_y as f64, transverse.1 / n_z as f64);
            let a_x = per_cell * mass / (state.density * a_y * a_z);
            // A state flowing into the tube is laid out further back by the
            // distance it flows in over the run (PHANTOM's
            // `adjust_shock_boundaries`), so its moving wall ends the run
            // near x = +-0.5 and the waves never reach it.
            let inflow = (-sign * state.velocity.x).max(0.0) * self.duration;
            let fluid_end = 0.5 + inflow;
            let depth = fluid_end + 2.0 * support * (mass / state.density).cbrt();
            let cells_along_x = (depth / a_x).ceil() as usize;
            for i in 0..cells_along_x {
                for k in 0..n_z {
                    for j in 0..n_y {
                        for b in basis {
                            // Cells counted outwards from x = 0 on each side.
                            let x = sign * (i as f64 + b.x) * a_x;
                            if x.abs() >= depth {
                                continue;
                            }
                            positions.push(Vec3::new(
                                x,
                                (j as f64 + b.y) * a_y,
                                (k as f64 + b.z) * a_z,
                            ));
                            sides.push(*state);
                            fixed.push(x.abs() > fluid_end);
                        }
                    }
                }
            }
            extent[usize::from(sign > 0.0)] = depth;
        }
        let domain = Domain::new(
            Vec3::new(-extent[0], 0.0, 0.0),
            Vec3::new(extent[1], transverse.0, transverse.1),
            [Boundary::Open, Boundary::Periodic, Boundary::Periodic],
        )
        .map_err(|e| invalid("domain", e.to_string()))?;
        let magnetised =
            self.left.magnetic_field != Vec3::ZERO || self.right.magnetic_field != Vec3::ZERO;
        let groups = FieldGroups {
            thermal: true,
            boundary: true,
            magnetic: magnetised,
            ..FieldGroups::default()
        };
        let mut particles = Particles::new(positions.len(), groups);
        let mut energies = Vec::with_capacity(positions.len());
        let mut b_over_rho = Vec::with_capacity(positions.len());
        let width = self.smoothing * (mass / self.left.density).cbrt();
        let blend = |x: f64, left: f64, right: f64| {
            if width > 0.0 {
                // Written with exp(-|x|/w) so it cannot overflow.
                let e = (-(x.abs()) / width).exp();
                let right_weight = if x > 0.0 {
                    1.0 / (1.0 + e)
                } else {
                    e / (1.0 + e)
                };
                left + (right - left) * right_weight
            } else if x < 0.0 {
                left
            } else {
                right
            }
        };
        for (i, (x, state)) in positions.into_iter().zip(sides).enumerate() {
            let (l, r) = (&self.left, &self.right);
            let pressure = blend(x.x, l.pressure, r.pressure);
            let density = blend(x.x, l.density, r.density);
            particles.position[i] = x;
            particles.velocity[i] = Vec3::from_array(std::array::from_fn(|k| {
                blend(x.x, l.velocity[k], r.velocity[k])
            }));
            particles.mass[i] = mass;
            particles.smoothing_length[i] = self.hfact * (mass / state.density).cbrt();
            particles.density[i] = state.density;
            energies.push(pressure / ((self.gamma - 1.0) * density));
            let field = Vec3::from_array(std::array::from_fn(|k| {
                blend(x.x, l.magnetic_field[k], r.magnetic_field[k])
            }));
            b_over_rho.push(field / state.density);
        }
        if let Some(t) = particles.thermal_mut() {
            t.internal_energy = energies;
        }
        if let Some(m) = particles.magnetic_mut() {
            m.set_b_over_rho(b_over_rho);
        }
        if let Some(b) = particles.boundary_mut() {
            b.fixed = fixed;
        }
        Ok(InitialConditions { domain, particles })
    }
}

/// How far past the kernel support at the estimated largest h the slab must
/// reach: the engine searches 1.155 R h_max (its trial headroom 1.05 times
/// its grid margin 1.1), and the particles on a wall's outer face, with
/// half a kernel of neighbours, have h up to 2^(1/3) above the side's.
/// 1.5 holds the first and most of the second; beyond it the run stops
/// with an error that names the key to raise.
const SLAB_HEADROOM: f64 = 1.5;

/// How many of the lattice's x spacings (the unit of
/// [`ShockTube::resolution`]) one cell holds: the cubic spacing, the fcc
/// (100) layers (two per cell), the hcp row spacing (PHANTOM's `dxleft`,
/// the nearest-neighbour distance, one per cell).
fn spacings_per_cell(kind: LatticeKind) -> f64 {
    match kind {
        LatticeKind::Cubic | LatticeKind::Hexagonal => 1.0,
        LatticeKind::ClosePacked => 2.0,
    }
}

/// The 3D Sedov-Taylor blast wave as PHANTOM sets it up (`setup_sedov.f90`):
/// a uniform cold gas in the periodic box [-0.5, 0.5]^3 with the energy E
/// deposited as u_a proportional to W(r_a, h_s), h_s = 2 hfact dx,
/// normalised so that sum m u = E exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sedov {
    /// Lattice cells along each axis.
    pub cells: usize,
    /// Lattice kind.
    pub lattice: LatticeKind,
    /// Blast energy E.
    pub energy: f64,
    /// Ambient density rho0.
    pub density: f64,
    /// Kernel used for the energy deposition (and its hfact).
    pub kernel: KernelChoice,
    /// h = hfact x spacing.
    pub hfact: f64,
    /// A uniform initial magnetic field (none: a hydro blast).
    pub magnetic_field: Option<Vec3>,
}

impl Sedov {
    /// E = 1, rho0 = 1 on a cubic lattice.
    pub fn new(cells: usize, kernel: KernelChoice) -> Self {
        Self {
            cells,
            lattice: LatticeKind::Cubic,
            energy: 1.0,
            density: 1.0,
            kernel,
            hfact: kernel.default_hfact(),
            magnetic_field: None,
        }
    }

    /// The analytic shock radius R = xi0(gamma) (E t^2 / rho0)^(1/5) at `time`
    /// for a gas of adiabatic index `gamma`, with xi0 from the similarity
    /// solution ([`sedov_xi0`]: 1.15167 for gamma = 5/3, 1.03278 for 1.4;
    /// PHYSICS_REFERENCE §8). Errors: `gamma` outside 1 < gamma < 7 (see
    /// [`sedov_xi0`]).
    pub fn shock_radius(&self, time: f64, gamma: f64) -> Result<f64, SetupError> {
        Ok(sedov_xi0(gamma)? * (self.energy * time * time / self.density).powf(0.2))
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        at_least("cells", self.cells, 8)?;
        cubic_box_lattice("lattice", self.lattice)?;
        positive("energy", self.energy)?;
        positive("density", self.density)?;
        positive("hfact", self.hfact)?;
        finite("magnetic_field", self.magnetic_field.unwrap_or(Vec3::ZERO))
    }

    /// Build the particles.
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let domain =
            Domain::periodic_cube(-0.5, 0.5).map_err(|e| invalid("domain", e.to_string()))?;
        let grid = lattice(&domain, self.lattice, self.cells)?;
        let n = grid.positions.len();
        let mass = self.density * domain.volume() / n as f64;
        let h = self.hfact * grid.spacing;
        let h_blast = 2.0 * h;
        let weights: Vec<f64> = grid
            .positions
            .iter()
            .map(|x| self.kernel.w(x.length(), h_blast))
            .collect();
        let total: f64 = weights.iter().map(|w| mass * w).sum();
        let mut particles = Particles::new(
            n,
            FieldGroups {
                thermal: true,
                ..FieldGroups::default()
            },
        );
        particles.position = grid.positions;
        particles.mass.fill(mass);
        particles.smoothing_length.fill(h);
        particles.density.fill(self.density);
        if let Some(t) = particles.thermal_mut() {
            t.internal_energy = weights.iter().map(|w| self.energy * w / total).collect();
        }
        with_uniform_field(InitialConditions { domain, particles }, self.magnetic_field)
    }
}

/// A uniform gas on a lattice in a periodic box, at rest or in uniform motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uniform {
    /// Lattice cells along x (the box is `[0, 1] x [0, 1] x [0, 1]`).
    pub cells: usize,
    /// Lattice kind.
    pub lattice: LatticeKind,
    /// Density.
    pub density: f64,
    /// Velocity of every particle.
    pub velocity: Vec3,
    /// Specific internal energy, if the gas has an energy equation.
    pub internal_energy: Option<f64>,
    /// h = hfact x spacing.
    pub hfact: f64,
    /// A uniform magnetic field (none: no field arrays at all).
    pub magnetic_field: Option<Vec3>,
}

impl Uniform {
    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        at_least("cells", self.cells, 4)?;
        cubic_box_lattice("lattice", self.lattice)?;
        positive("density", self.density)?;
        positive("hfact", self.hfact)?;
        finite("velocity", self.velocity)?;
        if let Some(u) = self.internal_energy {
            non_negative("internal_energy", u)?;
        }
        finite("magnetic_field", self.magnetic_field.unwrap_or(Vec3::ZERO))
    }

    /// Build the particles.
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let domain =
            Domain::periodic_cube(0.0, 1.0).map_err(|e| invalid("domain", e.to_string()))?;
        let grid = lattice(&domain, self.lattice, self.cells)?;
        let n = grid.positions.len();
        let groups = FieldGroups {
            thermal: self.internal_energy.is_some(),
            ..FieldGroups::default()
        };
        let mut particles = Particles::new(n, groups);
        particles.position = grid.positions;
        particles.velocity.fill(self.velocity);
        particles.mass.fill(self.density / n as f64);
        particles.smoothing_length.fill(self.hfact * grid.spacing);
        particles.density.fill(self.density);
        if let (Some(t), Some(u)) = (particles.thermal_mut(), self.internal_energy) {
            t.internal_energy.fill(u);
        }
        with_uniform_field(InitialConditions { domain, particles }, self.magnetic_field)
    }
}

/// The same initial conditions threaded by a uniform field B (B/rho set
/// from each particle's density); `None` leaves them unmagnetised.
pub fn with_uniform_field(
    ic: InitialConditions,
    field: Option<Vec3>,
) -> Result<InitialConditions, SetupError> {
    let Some(field) = field else {
        return Ok(ic);
    };
    if !field.is_finite() {
        return Err(invalid("magnetic_field", "must be finite"));
    }
    let InitialConditions {
        domain,
        mut particles,
    } = ic;
    let groups = FieldGroups {
        magnetic: true,
        ..particles.groups()
    };
    particles = particles.with_groups(groups);
    let b_over_rho: Vec<Vec3> = particles.density.iter().map(|&rho| field / rho).collect();
    if let Some(m) = particles.magnetic_mut() {
        m.set_b_over_rho(b_over_rho);
    }
    Ok(InitialConditions { domain, particles })
}

/// A blast: a uniform medium in the periodic box [-0.5, 0.5]^3 with an
/// over-pressured sphere at the centre, optionally threaded by a uniform
/// field. Its preset is PHANTOM's `mhdblast` (`setup_mhdblast.f90`), the
/// MHD blast of Londrillo & Del Zanna (2000, ApJ 530, 508, §4.3) in 3D:
/// rho = 1, P = 1 outside and 100 inside r < 0.125, B = (10, 0, 10)/sqrt 2
/// (plasma beta 2 inside, 0.02 outside), gamma = 1.4, on a close-packed
/// lattice, the pressure a sharp step (u set per particle), to t = 0.02.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blast {
    /// Lattice cells per axis.
    pub cells: usize,
    /// Lattice kind.
    pub lattice: LatticeKind,
    /// Density everywhere.
    pub density: f64,
    /// Pressure of the medium.
    pub pressure: f64,
    /// Pressure inside the sphere.
    pub blast_pressure: f64,
    /// Radius of the sphere.
    pub radius: f64,
    /// Uniform magnetic field (none: a hydro blast).
    pub magnetic_field: Option<Vec3>,
    /// Adiabatic index.
    pub gamma: f64,
    /// h = hfact x spacing.
    pub hfact: f64,
}

impl Blast {
    /// PHANTOM's `mhdblast` at `cells` per axis (PHANTOM's npartx 64 is
    /// `cells = 32` on the close-packed lattice, two spacings per cell).
    pub fn mhd_blast(cells: usize, hfact: f64) -> Self {
        let b = 10.0 / 2f64.sqrt();
        Self {
            cells,
            lattice: LatticeKind::ClosePacked,
            density: 1.0,
            pressure: 1.0,
            blast_pressure: 100.0,
            radius: 0.125,
            magnetic_field: Some(Vec3::new(b, 0.0, b)),
            gamma: 1.4,
            hfact,
        }
    }

    /// Check the parameters (that the sphere holds a particle is checked
    /// when the lattice is built).
    pub fn validate(&self) -> Result<(), SetupError> {
        at_least("cells", self.cells, 8)?;
        cubic_box_lattice("lattice", self.lattice)?;
        positive("density", self.density)?;
        positive("pressure", self.pressure)?;
        positive("blast_pressure", self.blast_pressure)?;
        positive("hfact", self.hfact)?;
        above_one("gamma", self.gamma)?;
        if !(self.radius.is_finite() && self.radius > 0.0 && self.radius < 0.5) {
            return Err(invalid(
                "radius",
                format!(
                    "{} must be in (0, 0.5): the sphere inside the box",
                    self.radius
                ),
            ));
        }
        finite("magnetic_field", self.magnetic_field.unwrap_or(Vec3::ZERO))
    }

    /// Build the particles.
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let domain =
            Domain::periodic_cube(-0.5, 0.5).map_err(|e| invalid("domain", e.to_string()))?;
        let grid = lattice(&domain, self.lattice, self.cells)?;
        let n = grid.positions.len();
        if !grid.positions.iter().any(|x| x.length() < self.radius) {
            return Err(invalid(
                "radius",
                format!(
                    "{} holds no particle at this resolution (spacing {:.3e})",
                    self.radius, grid.spacing
                ),
            ));
        }
        let mut particles = Particles::new(
            n,
            FieldGroups {
                thermal: true,
                ..FieldGroups::default()
            },
        );
        let u = |p: f64| p / ((self.gamma - 1.0) * self.density);
        let internal_energy = grid
            .positions
            .iter()
            .map(|x| {
                u(if x.length() < self.radius {
                    self.blast_pressure
                } else {
                    self.pressure
                })
            })
            .collect();
        particles.position = grid.positions;
        particles
            .mass
            .fill(self.density * domain.volume() / n as f64);
        particles.smoothing_length.fill(self.hfact * grid.spacing);
        particles.density.fill(self.density);
        if let Some(t) = particles.thermal_mut() {
            t.internal_energy = internal_energy;
        }
        with_uniform_field(InitialConditions { domain, particles }, self.magnetic_field)
    }
}

/// The Kelvin-Helmholtz shear layer in the form of Robertson et al. (2010)
/// (PHYSICS_REFERENCE §8): a central band 0.25 < y < 0.75 of density
/// `inner_density` moving at +shear_velocity/2 through gas of density
/// `outer_density` moving at -shear_velocity/2, both smoothed by
/// R(y) = [1 + exp(2(y - 0.75)/delta)]^-1 [1 + exp(2(0.25 - y)/delta)]^-1,
/// pressure uniform, seeded with v_y = A sin(2 pi x). Equal-mass particles:
/// columns in x and z, with the y positions placed by inverting the
/// cumulative mass, so the smoothed density is represented exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KelvinHelmholtz {
    /// Columns along x (spacing 1/cells in the outer gas).
    pub cells: usize,
    /// Slab thickness in z, in columns.
    pub thickness_cells: usize,
    /// Density of the band (2).
    pub inner_density: f64,
    /// Density outside (1).
    pub outer_density: f64,
    /// Velocity difference across the layers (1).
    pub shear_velocity: f64,
    /// Uniform pressure (2.5).
    pub pressure: f64,
    /// Ramp width delta (0.05).
    pub ramp_width: f64,
    /// Seed amplitude A of v_y (0.1).
    pub perturbation: f64,
    /// Adiabatic index (5/3).
    pub gamma: f64,
    /// h = hfact x spacing.
    pub hfact: f64,
}

impl KelvinHelmholtz {
    /// The Robertson et al. (2010) parameters at the given resolution.
    pub fn new(cells: usize, kernel: KernelChoice) -> Self {
        Self {
            cells,
            thickness_cells: 8,
            inner_density: 2.0,
            outer_density: 1.0,
            shear_velocity: 1.0,
            pressure: 2.5,
            ramp_width: 0.05,
            perturbation: 0.1,
            gamma: 5.0 / 3.0,
            hfact: kernel.default_hfact(),
        }
    }

    fn ramp(&self, y: f64) -> f64 {
        let d = self.ramp_width;
        1.0 / ((1.0 + (2.0 * (y - 0.75) / d).exp()) * (1.0 + (2.0 * (0.25 - y) / d).exp()))
    }

    fn density_at(&self, y: f64) -> f64 {
        self.outer_density + (self.inner_density - self.outer_density) * self.ramp(y)
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetupError> {
        at_least("cells", self.cells, 8)?;
        at_least("thickness_cells", self.thickness_cells, 1)?;
        positive("inner_density", self.inner_density)?;
        positive("outer_density", self.outer_density)?;
        positive("pressure", self.pressure)?;
        positive("ramp_width", self.ramp_width)?;
        positive("hfact", self.hfact)?;
        above_one("gamma", self.gamma)?;
        if !(self.shear_velocity.is_finite() && self.perturbation.is_finite()) {
            let key = if self.perturbation.is_finite() {
                "shear_velocity"
            } else {
                "perturbation"
            };
            return Err(invalid(key, "must be finite"));
        }
        Ok(())
    }

    /// Build the particles.
    pub fn build(&self) -> Result<InitialConditions, SetupError> {
        self.validate()?;
        let dx = 1.0 / self.cells as f64;
        let thickness = self.thickness_cells as f64 * dx;
        // Cumulative mass per unit area M(y) on a fine table.
        let table = 20_000;
        let mut cumulative = vec![0.0; table + 1];
        for i in 0..table {
            let (y0, y1) = (i as f64 / table as f64, (i + 1) as f64 / table as f64);
            cumulative[i + 1] =
                cumulative[i] + 0.5 * (self.density_at(y0) + self.density_at(y1)) * (y1 - y0);
        }
        let column_mass = cumulative[table];
        let layers = (column_mass / (self.outer_density * dx)).round() as usize;
        let layer_mass = column_mass / layers as f64;
        let y_of_mass = |m: f64| {
            let i = cumulative.partition_point(|&c| c < m).clamp(1, table);
            let (c0, c1) = (cumulative[i - 1], cumulative[i]);
            ((i - 1) as f64 + (m - c0) / (c1 - c0)) / table as f64
        };
        let mut particles = Particles::new(
            self.cells * self.thickness_cells * layers,
            FieldGroups {
                thermal: true,
                ..FieldGroups::default()
            },
        );
        let mass = layer_mass * dx * dx;
        let mut energies = Vec::with_capacity(particles.len());
        let mut i = 0;
        for j in 0..layers {
            let y = y_of_mass((j as f64 + 0.5) * layer_mass);
            let rho = self.density_at(y);
            // Stagger alternate layers by half a column, so the lattice is not
            // a stack of aligned rows.
            let shift = if j % 2 == 0 { 0.25 } else { 0.75 };
            for k in 0..self.thickness_cells {
                for c in 0..self.cells {
                    let x = (c as f64 + shift) * dx;
                    particles.position[i] = Vec3::new(x, y, (k as f64 + shift) * dx);
                    particles.velocity[i] = Vec3::new(
                        self.shear_velocity * (self.ramp(y) - 0.5),
                        self.perturbation * (std::f64::consts::TAU * x).sin(),
                        0.0,
                    );
                    particles.mass[i] = mass;
                    particles.density[i] = rho;
                    particles.smoothing_length[i] = self.hfact * (mass / rho).cbrt();
                    energies.push(self.pressure / ((self.gamma - 1.0) * rho));
                    i += 1;
                }
            }
        }
        if let Some(t) = particles.thermal_mut() {
            t.internal_energy = energies;
        }
        let domain = Domain::periodic(Vec3::ZERO, Vec3::new(1.0, 1.0, thickness))
            .map_err(|e| invalid("domain", e.to_string()))?;
        Ok(InitialConditions { domain, particles })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sod_has_equal_masses_and_the_right_densities() {
        let ic = ShockTube::sod(32, 5.0 / 3.0, KernelChoice::CubicM4)
            .build()
            .unwrap();
        let p = &ic.particles;
        assert!(p.mass.iter().all(|&m| m == p.mass[0]));
        let fixed = p.boundary().unwrap().fixed.iter().filter(|&&f| f).count();
        assert!(fixed > 0);
        // Left half: 32 particles across x in [-0.5, 0], mass m = rho dx^3.
        let left = (0..p.len())
            .filter(|&i| !p.is_fixed(i) && p.position[i].x < 0.0)
            .count();
        let right = (0..p.len())
            .filter(|&i| !p.is_fixed(i) && p.position[i].x > 0.0)
            .count();
        let m = p.mass[0];
        let area = ic.domain.lengths().y * ic.domain.lengths().z;
        assert!((left as f64 * m / (0.5 * area) - 1.0).abs() < 1e-12);
        assert!((right as f64 * m / (0.5 * area) - 0.125).abs() < 1e-12);
        let u = &p.thermal().unwrap().internal_energy;
        for i in 0..p.len() {
            let x = p.position[i].x;
            let expected = if x < 0.0 {
                1.0 / (2.0 / 3.0)
            } else {
                0.1 / (2.0 / 3.0 * 0.125)
            };
            assert!((u[i] - expected).abs() < 1e-12, "u at x = {x}");
        }
        // Smoothed: the far states are kept.
        let mut smooth = ShockTube::sod(32, 5.0 / 3.0, KernelChoice::CubicM4);
        smooth.smoothing = 2.0;
        let ic = smooth.build().unwrap();
        let q = &ic.particles;
        let u = &q.thermal().unwrap().internal_energy;
        for i in 0..q.len() {
            let x = q.position[i].x;
            if x.abs() > 0.45 {
                let far = if x < 0.0 { 1.5 } else { 1.2 };
                // The Fermi tail at |x| = 0.45 is e^(-11.5) of the jump.
                assert!(
                    (u[i] / far - 1.0).abs() < 1e-4,
                    "u at x = {x}: {} vs {far}",
                    u[i]
                );
            }
        }
        let err = ShockTube {
            transverse_spacings: 2,
            ..ShockTube::sod(32, 1.4, KernelChoice::CubicM4)
        }
        .build()
        .unwrap_err();
        assert!(err.to_string().contains("transverse_spacings"), "{err}");
    }

    #[test]
    fn sedov_energy_is_exact() {
        let ic = Sedov::new(16, KernelChoice::CubicM4).build().unwrap();
        let p = &ic.particles;
        let e: f64 = p
            .mass
            .iter()
            .zip(&p.thermal().unwrap().internal_energy)
            .map(|(m, u)| m * u)
            .sum();
        assert!((e - 1.0).abs() < 1e-14);
        // PHYSICS_REFERENCE §8: R_s(0.1) = 0.4585 (gamma 5/3), 0.4112 (1.4).
        let sedov = Sedov::new(16, KernelChoice::CubicM4);
        assert!((sedov.shock_radius(0.1, 5.0 / 3.0).unwrap() - 0.4585).abs() < 1e-4);
        assert!((sedov.shock_radius(0.1, 1.4).unwrap() - 0.4112).abs() < 1e-4);
        assert!(sedov.shock_radius(0.1, 1.0).is_err());
    }

    #[test]
    fn kelvin_helmholtz_masses_and_mean_density() {
        let kh = KelvinHelmholtz::new(32, KernelChoice::CubicM4);
        let ic = kh.build().unwrap();
        let p = &ic.particles;
        let total: f64 = p.mass.iter().sum();
        // Mean density of the smoothed profile is (1 + 2)/2 = 1.5 (to the ramp's tails).
        assert!(
            (total / ic.domain.volume() - 1.5).abs() < 1e-3,
            "{}",
            total / ic.domain.volume()
        );
        assert!(p.mass.iter().all(|&m| m == p.mass[0]));
    }
}
