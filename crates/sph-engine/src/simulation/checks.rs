//! The particles' checks: valid initial values, and no NaN or infinity
//! after a step, each error naming the particle.

use super::*;

impl Simulation {
    /// No NaN or infinity in any particle's state after a step: the core
    /// arrays, then every evolved field with its rate (as its group declares
    /// it, `Particles::evolved_fields_mut`); the error names the lowest
    /// particle at fault and the quantity.
    pub(super) fn check_finite(&mut self) -> Result<(), EngineError> {
        let n = self.particles.len();
        let p = &self.particles;
        let core = (0..n).find_map(|i| {
            [
                ("position", p.position[i].max_element()),
                ("velocity", p.velocity[i].length()),
                ("acceleration", p.acceleration[i].length()),
                ("density", p.density[i]),
                ("smoothing length", p.smoothing_length[i]),
            ]
            .into_iter()
            .find(|(_, v)| !v.is_finite())
            .map(|(quantity, value)| (i, quantity, value))
        });
        let (fields, _) = self.particles.evolved_fields_mut();
        let evolved = (0..n).find_map(|i| {
            fields
                .iter()
                .find_map(|f| f.non_finite(i))
                .map(|(quantity, value)| (i, quantity, value))
        });
        drop(fields);
        let first = match (core, evolved) {
            (Some(c), Some(e)) => Some(if e.0 < c.0 { e } else { c }),
            (c, e) => c.or(e),
        };
        match first {
            Some((i, quantity, value)) => Err(EngineError::NonFinite {
                id: self.particles.id[i],
                step: self.steps,
                quantity,
                value,
            }),
            None => Ok(()),
        }
    }
}

/// Every particle's mass and h positive and finite, its velocity and
/// internal energy finite (u >= 0); the error names the particle.
pub(super) fn check_particles(particles: &Particles) -> Result<(), EngineError> {
    for i in 0..particles.len() {
        let (m, h) = (particles.mass[i], particles.smoothing_length[i]);
        if !(m.is_finite() && m > 0.0) {
            return Err(EngineError::NonFinite {
                id: particles.id[i],
                step: 0,
                quantity: "mass (must be positive)",
                value: m,
            });
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(EngineError::NonFinite {
                id: particles.id[i],
                step: 0,
                quantity: "smoothing length (must be positive)",
                value: h,
            });
        }
        if !particles.velocity[i].is_finite() {
            return Err(EngineError::NonFinite {
                id: particles.id[i],
                step: 0,
                quantity: "velocity",
                value: particles.velocity[i].length(),
            });
        }
        if let Some(u) = particles.thermal().map(|t| t.internal_energy[i])
            && !(u.is_finite() && u >= 0.0)
        {
            return Err(EngineError::NonFinite {
                id: particles.id[i],
                step: 0,
                quantity: "internal energy (must be finite and >= 0)",
                value: u,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_kernels::KernelChoice;
    use sph_setup::{LatticeKind, lattice};

    /// An adiabatic gas at rest on a 6^3 lattice (it has u and du/dt).
    fn gas() -> Simulation {
        let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
        let grid = lattice(&domain, LatticeKind::Cubic, 6).unwrap();
        let groups = FieldGroups {
            thermal: true,
            ..FieldGroups::default()
        };
        let mut particles = Particles::new(grid.positions.len(), groups);
        particles.position = grid.positions;
        particles.mass.fill(1.0 / 216.0);
        particles.smoothing_length.fill(1.2 / 6.0);
        if let Some(t) = particles.thermal_mut() {
            t.internal_energy.fill(1.0);
        }
        let eos = EquationOfState::Adiabatic { gamma: 5.0 / 3.0 };
        Simulation::new(domain, particles, Physics::new(KernelChoice::CubicM4, eos)).unwrap()
    }

    /// The error names the lowest particle at fault, whether the fault is
    /// in a core array or in an evolved field's rate; a clean state passes.
    #[test]
    fn the_lowest_particle_at_fault_is_named() {
        let mut sim = gas();
        assert!(sim.check_finite().is_ok());
        sim.particles.density[3] = f64::INFINITY;
        if let Some(t) = sim.particles.thermal_mut() {
            t.internal_energy_rate[2] = f64::NAN;
        }
        let (id_2, id_3) = (sim.particles.id[2], sim.particles.id[3]);
        match sim.check_finite() {
            Err(EngineError::NonFinite { id, quantity, .. }) => {
                assert_eq!((id, quantity), (id_2, "du/dt"));
            }
            other => panic!("expected a non-finite du/dt, got {other:?}"),
        }
        if let Some(t) = sim.particles.thermal_mut() {
            t.internal_energy_rate[2] = 0.0;
        }
        match sim.check_finite() {
            Err(EngineError::NonFinite { id, quantity, .. }) => {
                assert_eq!((id, quantity), (id_3, "density"));
            }
            other => panic!("expected a non-finite density, got {other:?}"),
        }
    }
}
