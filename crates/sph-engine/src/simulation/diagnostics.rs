//! The run's diagnostics: energies, momenta and statistics, summed in
//! particle order.

use super::*;
use sph_cleaning::CleaningDiagnostics;
use sph_mhd::diagnostics::{FieldState, MagneticDiagnostics};

impl Simulation {
    /// Energies, momenta and statistics of the current state, summed in
    /// particle order.
    pub fn diagnostics(&self) -> Diagnostics {
        let p = &self.particles;
        let mut d = Diagnostics {
            time: self.time,
            step: self.steps,
            dt: self.last_dt,
            ..Diagnostics::default()
        };
        let mut evaluations = 0u64;
        let mut neighbours = 0u64;
        for i in 0..p.len() {
            let (m, x, v) = (p.mass[i], p.position[i], p.velocity[i]);
            d.kinetic_energy += 0.5 * m * v.length_squared();
            d.linear_momentum += m * v;
            d.angular_momentum += m * x.cross(v);
            d.density_max = d.density_max.max(p.density[i]);
            evaluations += u64::from(self.results.density[i].evaluations);
            neighbours += u64::from(self.results.density[i].neighbours);
            d.h_evaluations_max = d.h_evaluations_max.max(self.results.density[i].evaluations);
        }
        if let Some(t) = p.thermal() {
            d.thermal_energy = p
                .mass
                .iter()
                .zip(&t.internal_energy)
                .map(|(m, u)| m * u)
                .sum();
        }
        d.total_energy = d.kinetic_energy + d.thermal_energy;
        for force in &self.body_forces {
            if let Some(w) = force.potential_energy(&p.position, &p.mass) {
                *d.potential_energy.get_or_insert(0.0) += w;
            }
        }
        d.total_energy += d.potential_energy.unwrap_or(0.0);
        if self.gravity.is_some() {
            let w = 0.5
                * p.mass
                    .iter()
                    .zip(&self.results.gravity_potential)
                    .map(|(m, phi)| m * phi)
                    .sum::<f64>();
            d.gravitational_energy = Some(w);
            d.total_energy += w;
        }
        if let Some(system) = &self.sink_system {
            self.add_sinks(system, &mut d);
        }
        if let Some(m) = p.magnetic() {
            let magnetic = MagneticDiagnostics::measure(&FieldState {
                mass: &p.mass,
                density: &p.density,
                smoothing_length: &p.smoothing_length,
                variable: m.variable,
                evolved: &m.evolved,
                div_b: &m.div_b,
            });
            d.total_energy += magnetic.energy;
            d.magnetic = Some(magnetic);
            d.cleaning = p
                .cleaning()
                .map(|c| CleaningDiagnostics::measure(&p.mass, &p.density, &c.psi_over_ch));
        }
        let count = p.len().max(1) as f64;
        match p.viscosity_switch() {
            Some(v) => {
                d.alpha_max = v.alpha.iter().copied().fold(0.0, f64::max);
                d.alpha_mean = v.alpha.iter().sum::<f64>() / count;
            }
            None => {
                d.alpha_max = self.physics.viscosity.initial_alpha();
                d.alpha_mean = d.alpha_max;
            }
        }
        d.h_evaluations_mean = evaluations as f64 / count;
        d.neighbours_mean = neighbours as f64 / count;
        d.timesteps = self
            .schedule
            .as_ref()
            .map(|s| s.diagnostics(self.particle_updates));
        d
    }

    /// The sinks' kinetic energy, momenta (spin included), their potential
    /// energy with the gas (sum m Phi_sink, each pair once) and each
    /// other's, and their count and mass.
    fn add_sinks(&self, system: &SinkSystem, d: &mut Diagnostics) {
        let mut kinetic = 0.0;
        for s in &system.sinks {
            kinetic += 0.5 * s.mass * s.velocity.length_squared();
            d.linear_momentum += s.mass * s.velocity;
            d.angular_momentum += s.angular_momentum();
        }
        d.kinetic_energy += kinetic;
        let gas_sink: f64 = (self.particles.mass.iter())
            .zip(&self.results.sink_potential)
            .map(|(m, phi)| m * phi)
            .sum();
        let w = gas_sink + system.sink_sink_energy();
        *d.gravitational_energy.get_or_insert(0.0) += w;
        d.total_energy += kinetic + w;
        d.sinks = Some(SinkDiagnostics {
            count: system.sinks.len(),
            mass: system.sinks.iter().map(|s| s.mass).sum(),
        });
    }
}
