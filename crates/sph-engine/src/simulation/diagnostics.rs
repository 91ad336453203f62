//! The run's diagnostics: energies, momenta and statistics, summed in
//! particle order.

use super::*;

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
        if let Some(m) = p.magnetic() {
            let mut magnetic = MagneticDiagnostics::default();
            let mut counted = 0usize;
            let field = |i: usize| (m.b_over_rho[i] * p.density[i]).length();
            let largest = (0..p.len()).map(field).fold(0.0, f64::max);
            for i in 0..p.len() {
                let b = m.b_over_rho[i] * p.density[i];
                magnetic.energy += 0.5 * p.mass[i] * b.length_squared() / p.density[i];
                let error =
                    divergence_error(p.smoothing_length[i], m.div_b[i], b.length(), largest);
                if let Some(error) = error {
                    magnetic.div_b_mean += error;
                    magnetic.div_b_max = magnetic.div_b_max.max(error);
                    counted += 1;
                }
            }
            magnetic.div_b_mean /= counted.max(1) as f64;
            if let Some(c) = p.cleaning() {
                magnetic.psi_energy = Some(
                    (0..p.len())
                        .map(|i| psi_energy(p.mass[i], c.psi_over_ch[i], p.density[i]))
                        .sum(),
                );
            }
            d.total_energy += magnetic.energy;
            d.magnetic = Some(magnetic);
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
        d
    }
}
