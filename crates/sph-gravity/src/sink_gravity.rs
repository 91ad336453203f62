//! Gravity between sinks and gas, and among sinks: each pair softened by
//! the sinks' one softening length (PHANTOM's `h_soft_sinkgas` and
//! `h_soft_sinksink`, Price et al. 2018, PASA 35, e031, §2.8.2), with the
//! kernel softening of PM07 Eq. 12 (plain 1/r^2 when the length is 0);
//! the scene's `[sinks]` section ([`SinkParams`]).
//!
//! Every pair's terms are one function ([`SinkGravity::pair`]) applied to
//! both bodies with opposite signs, so with equal kicks the total momentum
//! of gas and sinks changes by round-off only.

use crate::Softening;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sph_core::module::{ParamError, SceneSection};
use sph_core::{Sink, Vec3};
use sph_kernels::{KernelChoice, with_kernel};

/// The sink particles' parameters: the scene section `[sinks]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SinkParams {
    /// The density (code units) above which gas may form a sink (BBP95's
    /// checks, [`crate::sinks::creation_check`]); `None`: no sink is
    /// created (the ones placed in the initial state still act).
    pub density_threshold: Option<f64>,
    /// A new sink's accretion radius r_acc (PHANTOM's `h_acc`).
    pub accretion_radius: f64,
    /// Gas inside this fraction of r_acc is accreted without the bound and
    /// angular-momentum checks (PHANTOM's `f_acc`, default 0.8).
    pub unconditional_fraction: f64,
    /// The softening length of sink-gas and sink-sink gravity (0: none,
    /// PHANTOM's default; gas is accreted before it comes close).
    pub softening: f64,
}

impl Default for SinkParams {
    fn default() -> Self {
        Self {
            density_threshold: None,
            accretion_radius: 0.0,
            unconditional_fraction: 0.8,
            softening: 0.0,
        }
    }
}

impl SceneSection for SinkParams {
    const SECTION: &'static str = "sinks";

    fn key_docs(&self) -> &'static [(&'static str, &'static str)] {
        &[
            (
                "density_threshold",
                "density above which gas may form a sink (BBP95's checks; absent: no sink is created)",
            ),
            (
                "accretion_radius",
                "a new sink's accretion radius r_acc (code units; > 0 where sinks are created)",
            ),
            (
                "unconditional_fraction",
                "gas inside this fraction of r_acc is accreted without checks (PHANTOM's f_acc)",
            ),
            (
                "softening",
                "softening length of sink-gas and sink-sink gravity (0: point masses, PHANTOM's default)",
            ),
        ]
    }

    fn validate(&self) -> Result<(), ParamError> {
        if !(self.softening.is_finite() && self.softening >= 0.0) {
            return Err(ParamError::new(
                "softening",
                format!("{} must be finite and >= 0", self.softening),
            ));
        }
        if !(0.0..=1.0).contains(&self.unconditional_fraction) {
            return Err(ParamError::new(
                "unconditional_fraction",
                format!("{} must lie in [0, 1]", self.unconditional_fraction),
            ));
        }
        if let Some(threshold) = self.density_threshold {
            if !(threshold.is_finite() && threshold > 0.0) {
                return Err(ParamError::new(
                    "density_threshold",
                    format!("{threshold} must be finite and positive"),
                ));
            }
            if !(self.accretion_radius.is_finite() && self.accretion_radius > 0.0) {
                return Err(ParamError::new(
                    "accretion_radius",
                    format!(
                        "{} must be finite and positive where sinks are created",
                        self.accretion_radius
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The gas as sink gravity sees it.
#[derive(Debug, Clone, Copy)]
pub struct PointMasses<'a> {
    /// Positions.
    pub position: &'a [Vec3],
    /// Masses.
    pub mass: &'a [f64],
}

/// Where one evaluation of sink gravity writes the gas's part: one entry
/// per gas particle, overwritten at the targets and left alone elsewhere
/// (the caller's arrays, kept between evaluations).
#[derive(Debug)]
pub struct GasField<'a> {
    /// The acceleration of each gas particle from the sinks.
    pub acceleration: &'a mut [Vec3],
    /// The specific potential of each gas particle from the sinks.
    pub potential: &'a mut [f64],
}

/// Gas particles per partial sum of the sinks' accelerations: fixed, so
/// the sums and their order do not depend on the thread count.
const CHUNK: usize = 1024;

/// Sink gravity: the softening tables and the length.
#[derive(Debug, Clone)]
pub struct SinkGravity {
    softening: Softening,
    length: f64,
}

impl SinkGravity {
    /// Sink gravity softened by `length` with `kernel`'s softening.
    pub fn new(kernel: KernelChoice, length: f64) -> Self {
        Self {
            softening: with_kernel!(kernel, |k| Softening::for_kernel(k)),
            length,
        }
    }

    /// (g, phi) of a pair at separation `r`: the acceleration of body a
    /// from b is -m_b g (x_a - x_b), its specific potential m_b phi (PM07
    /// Eq. 12 with softening length `length`; 1/r^3 and -1/r unsoftened).
    #[inline]
    pub fn pair(&self, r: f64) -> (f64, f64) {
        if self.length == 0.0 {
            (1.0 / (r * r * r), -1.0 / r)
        } else {
            self.softening.pair(r, self.length, self.length)
        }
    }

    /// The softening of the kernel (also the gas's own: the engine's
    /// creation checks sum a candidate group's energy with it).
    pub fn softening(&self) -> &Softening {
        &self.softening
    }

    /// The field at the gas `targets` (all when `None`) from the sinks,
    /// written into `out`, and returned: the acceleration of every sink
    /// from all the gas and the other sinks (G = 1).
    pub fn field(
        &self,
        sinks: &[Sink],
        gas: &PointMasses<'_>,
        targets: Option<&[bool]>,
        out: GasField<'_>,
    ) -> Vec<Vec3> {
        let mut sink_acceleration = vec![Vec3::ZERO; sinks.len()];
        out.acceleration
            .par_iter_mut()
            .zip(out.potential.par_iter_mut())
            .enumerate()
            .filter(|(i, _)| targets.is_none_or(|t| t[*i]))
            .for_each(|(i, (a, phi))| {
                (*a, *phi) = (Vec3::ZERO, 0.0);
                for s in sinks {
                    let d = gas.position[i] - s.position;
                    let (g, p) = self.pair(d.length());
                    *a -= s.mass * g * d;
                    *phi += s.mass * p;
                }
            });
        // Every gas particle pulls every sink (the pair's other half).
        let partial: Vec<Vec<Vec3>> = gas
            .position
            .par_chunks(CHUNK)
            .zip(gas.mass.par_chunks(CHUNK))
            .map(|(x, m)| {
                sinks
                    .iter()
                    .map(|s| {
                        let mut a = Vec3::ZERO;
                        for (xj, mj) in x.iter().zip(m) {
                            let d = s.position - *xj;
                            let (g, _) = self.pair(d.length());
                            a -= mj * g * d;
                        }
                        a
                    })
                    .collect()
            })
            .collect();
        for chunk in &partial {
            for (a, c) in sink_acceleration.iter_mut().zip(chunk) {
                *a += *c;
            }
        }
        for (k, s) in sinks.iter().enumerate() {
            for (l, o) in sinks.iter().enumerate() {
                if k != l {
                    let d = s.position - o.position;
                    let (g, _) = self.pair(d.length());
                    sink_acceleration[k] -= o.mass * g * d;
                }
            }
        }
        sink_acceleration
    }

    /// The sinks' mutual potential energy, sum over pairs m_k m_l phi_kl.
    pub fn sink_sink_energy(&self, sinks: &[Sink]) -> f64 {
        let mut energy = 0.0;
        for (k, s) in sinks.iter().enumerate() {
            for o in &sinks[k + 1..] {
                energy += s.mass * o.mass * self.pair((s.position - o.position).length()).1;
            }
        }
        energy
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sink(x: Vec3, mass: f64) -> Sink {
        Sink {
            id: 0,
            position: x,
            velocity: Vec3::ZERO,
            mass,
            spin: Vec3::ZERO,
            accretion_radius: 0.1,
        }
    }

    #[test]
    fn the_pair_forces_cancel_and_match_point_masses_outside_the_softening() {
        let gravity = SinkGravity::new(KernelChoice::CubicM4, 0.1);
        let sinks = [sink(Vec3::ZERO, 2.0), sink(Vec3::new(1.0, 0.5, 0.0), 0.5)];
        let x: Vec<Vec3> = (0..3000)
            .map(|i| {
                let t = i as f64 * 0.37;
                Vec3::new(t.sin(), (1.3 * t).cos(), (0.7 * t).sin()) * 1.5
            })
            .collect();
        let m = vec![1e-3; x.len()];
        let (mut gas_acceleration, mut gas_potential) =
            (vec![Vec3::ZERO; x.len()], vec![0.0; x.len()]);
        let sink_acceleration = gravity.field(
            &sinks,
            &PointMasses {
                position: &x,
                mass: &m,
            },
            None,
            GasField {
                acceleration: &mut gas_acceleration,
                potential: &mut gas_potential,
            },
        );
        let mut momentum_rate = Vec3::ZERO;
        for (i, a) in gas_acceleration.iter().enumerate() {
            momentum_rate += m[i] * *a;
        }
        for (s, a) in sinks.iter().zip(&sink_acceleration) {
            momentum_rate += s.mass * *a;
        }
        let scale: f64 = sink_acceleration
            .iter()
            .zip(&sinks)
            .map(|(a, s)| s.mass * a.length())
            .sum();
        assert!(momentum_rate.length() < 1e-13 * scale, "{momentum_rate}");
        // Beyond twice the softening length (the cubic's support) the pull is 1/r^2.
        let (g, phi) = gravity.pair(0.5);
        assert!((g * 0.125 - 1.0).abs() < 1e-12 && (phi * 0.5 + 1.0).abs() < 1e-12);
        let (g0, _) = SinkGravity::new(KernelChoice::CubicM4, 0.0).pair(0.05);
        assert!((g0 - 1.0 / 0.05f64.powi(3)).abs() < 1e-9 * g0);
        // Inside it is softer.
        assert!(gravity.pair(0.05).0 < g0);
        assert_eq!(
            gravity.sink_sink_energy(&sinks),
            2.0 * 0.5 * gravity.pair(1.25f64.sqrt()).1
        );
    }

    #[test]
    fn the_section_parses_and_refuses_creation_without_a_radius() {
        let p: SinkParams =
            toml::from_str("density_threshold = 1e3\naccretion_radius = 0.01").unwrap();
        assert!(p.validate().is_ok());
        let no_radius = SinkParams {
            accretion_radius: 0.0,
            ..p
        };
        assert_eq!(no_radius.validate().unwrap_err().key, "accretion_radius");
        assert!(SinkParams::default().validate().is_ok());
        assert!(toml::from_str::<SinkParams>("radius = 1").is_err());
    }
}
