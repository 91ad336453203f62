//! The run's diagnostics: energies, momenta and statistics, summed in
//! particle order.

use super::*;
use sph_cleaning::CleaningDiagnostics;
use sph_mhd::diagnostics::{FieldState, MagneticSums};

impl Simulation {
    /// Energies, momenta and statistics of the current state, summed in
    /// particle order (over ranks: each rank's sums, then their totals in
    /// rank order, the same on every rank). Collective over ranks.
    pub fn diagnostics(&self) -> Diagnostics {
        let p = &self.particles;
        let comm = self.world.as_ref().map(|w| &*w.comm);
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
        for force in &self.body_forces {
            if let Some(w) = force.potential_energy(&p.position, &p.mass) {
                *d.potential_energy.get_or_insert(0.0) += w;
            }
        }
        let field = p.magnetic().map(|m| FieldState {
            mass: &p.mass,
            density: &p.density,
            smoothing_length: &p.smoothing_length,
            variable: m.variable,
            evolved: &m.evolved,
            div_b: &m.div_b,
        });
        let mut magnetic = field.map(|state| {
            let mut largest = [MagneticSums::largest_field(&state)];
            if let Some(comm) = comm {
                parallel::max_over_ranks(comm, &mut largest);
            }
            MagneticSums::measure(&state, largest[0])
        });
        d.cleaning = p
            .cleaning()
            .filter(|_| magnetic.is_some())
            .map(|c| CleaningDiagnostics::measure(&p.mass, &p.density, &c.psi_over_ch));
        let (alpha_max, mut alpha_sum) = match p.viscosity_switch() {
            Some(v) => (
                v.alpha.iter().copied().fold(0.0, f64::max),
                v.alpha.iter().sum::<f64>(),
            ),
            None => (self.physics.viscosity.initial_alpha(), f64::NAN),
        };
        d.alpha_max = alpha_max;
        let mut count = p.len() as f64;
        let (mut evaluations, mut neighbours) = (evaluations as f64, neighbours as f64);
        if let Some(comm) = comm {
            let m = magnetic.get_or_insert_default();
            let c = d.cleaning.get_or_insert_default();
            let mut counted = m.counted as f64;
            let potential = d.potential_energy.as_mut();
            let mut no_potential = 0.0;
            let sums: [&mut f64; 17] = [
                &mut d.kinetic_energy,
                &mut d.thermal_energy,
                potential.unwrap_or(&mut no_potential),
                &mut d.linear_momentum.x,
                &mut d.linear_momentum.y,
                &mut d.linear_momentum.z,
                &mut d.angular_momentum.x,
                &mut d.angular_momentum.y,
                &mut d.angular_momentum.z,
                &mut evaluations,
                &mut neighbours,
                &mut alpha_sum,
                &mut count,
                &mut m.energy,
                &mut m.div_b_sum,
                &mut counted,
                &mut c.psi_energy,
            ];
            let mut values: Vec<f64> = sums.iter().map(|v| **v).collect();
            parallel::sum_in_rank_order(comm, &mut values);
            for (slot, value) in sums.into_iter().zip(values) {
                *slot = value;
            }
            m.counted = counted as u64;
            let mut maxima = [
                d.density_max,
                f64::from(d.h_evaluations_max),
                d.alpha_max,
                m.div_b_max,
            ];
            parallel::max_over_ranks(comm, &mut maxima);
            d.density_max = maxima[0];
            d.h_evaluations_max = maxima[1] as u32;
            d.alpha_max = maxima[2];
            m.div_b_max = maxima[3];
            if field.is_none() {
                magnetic = None;
                d.cleaning = None;
            }
        }
        d.total_energy = d.kinetic_energy + d.thermal_energy;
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
        if let Some(m) = magnetic {
            let m = m.finish();
            d.total_energy += m.energy;
            d.magnetic = Some(m);
        }
        let count = count.max(1.0);
        d.alpha_mean = if p.viscosity_switch().is_some() {
            alpha_sum / count
        } else {
            d.alpha_max
        };
        d.h_evaluations_mean = evaluations / count;
        d.neighbours_mean = neighbours / count;
        let mut sph_impulse = self.sph_impulse;
        if let Some(comm) = comm {
            let mut sums = sph_impulse.to_array();
            parallel::sum_in_rank_order(comm, &mut sums);
            sph_impulse = Vec3::from_array(sums);
        }
        d.impulse = Some(ImpulseDiagnostics { sph_impulse });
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
