//! What a run reports of its particles and what a restart stores of its
//! integrator.

use sph_core::Vec3;

/// The parts of du/dt of one particle from the last force evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ParticleRates {
    /// PdV work.
    pub du_pdv: f64,
    /// Viscous heating (>= 0).
    pub du_viscous: f64,
    /// Artificial conductivity (sums to zero over all particles).
    pub du_conductive: f64,
    /// Resistive heating (>= 0; zero without MHD).
    pub du_resistive: f64,
    /// div v from the density pass (so d rho/dt = -rho div v).
    pub div_v: f64,
    /// 1/Omega (PHANTOM's gradh).
    pub inverse_omega: f64,
    /// Density evaluations in the last h solve.
    pub h_evaluations: u32,
    /// The artificial resistivity's explicit rate lambda (1/time; zero
    /// without it), which the timestep bounds by C_diff / lambda.
    pub diffusion_rate: f64,
}

/// Everything besides the particles that a restart needs to continue a run
/// bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IntegratorState {
    /// Simulation time.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// The last timestep taken.
    pub last_dt: f64,
    /// The timestep the limits allow next.
    pub dt_next: f64,
    /// The cap on every step.
    pub max_dt: f64,
    /// The neighbour grid's growth factor (it sets the cells, and so the
    /// order of every sum).
    pub grid_growth: f64,
}

impl IntegratorState {
    /// Names and values, for a self-describing restart file.
    pub fn to_pairs(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("time", self.time),
            ("steps", self.steps as f64),
            ("last_dt", self.last_dt),
            ("dt_next", self.dt_next),
            ("max_dt", self.max_dt),
            ("grid_growth", self.grid_growth),
        ]
    }

    /// From names and values; the error names a missing one.
    pub fn from_pairs(pairs: &[(String, f64)]) -> Result<Self, String> {
        let get = |name: &str| {
            pairs
                .iter()
                .find(|(k, _)| k == name)
                .map(|(_, v)| *v)
                .ok_or_else(|| format!("the restart has no `{name}`"))
        };
        Ok(Self {
            time: get("time")?,
            steps: get("steps")? as u64,
            last_dt: get("last_dt")?,
            dt_next: get("dt_next")?,
            max_dt: get("max_dt")?,
            grid_growth: get("grid_growth")?,
        })
    }
}

/// The individual timesteps' per-particle state at a synchronisation point
/// (a block's end, where restarts are written), in the particles' order:
/// what the next block's bins are chosen from, and what an inactive
/// particle is read with until its first evaluation (its Omega and div v).
/// A restart that carries it continues bit for bit.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScheduleState {
    /// Each particle's bin.
    pub bin: Vec<u8>,
    /// Its step in the block that ended.
    pub previous_dt: Vec<f64>,
    /// Its timestep limit from its last evaluation.
    pub dt_limit: Vec<f64>,
    /// The deepest bin among its neighbours at the last evaluation.
    pub neighbour_bin: Vec<u8>,
    /// Omega of its last evaluation.
    pub omega: Vec<f64>,
    /// div v of its last evaluation (which predicts its h while inactive).
    pub div_v: Vec<f64>,
    /// With Euler potentials, B = grad alpha_E x grad beta_E of its last
    /// evaluation: what an active neighbour reads of it while it is
    /// inactive (B/rho alone would round it differently).
    pub potential_field: Option<Vec<Vec3>>,
    /// With self-gravity's grad-h term, zeta/Omega of its last evaluation:
    /// what the softened force reads of it while it is inactive.
    pub gravity_zeta: Option<Vec<f64>>,
}

impl ScheduleState {
    const NAMES: [&'static str; 6] = [
        "bin",
        "previous_dt",
        "dt_limit",
        "neighbour_bin",
        "omega",
        "div_v",
    ];

    /// The array of [`ScheduleState::gravity_zeta`].
    const ZETA_NAME: &'static str = "gravity_zeta_over_omega";

    /// The arrays of [`ScheduleState::potential_field`], one per component.
    const FIELD_NAMES: [&'static str; 3] = [
        "potential_field_x",
        "potential_field_y",
        "potential_field_z",
    ];

    /// Named per-particle arrays, for a self-describing restart file.
    pub fn to_arrays(&self) -> Vec<(&'static str, Vec<f64>)> {
        let small = |v: &[u8]| v.iter().map(|&b| f64::from(b)).collect();
        let mut arrays: Vec<(&'static str, Vec<f64>)> = Self::NAMES
            .into_iter()
            .zip([
                small(&self.bin),
                self.previous_dt.clone(),
                self.dt_limit.clone(),
                small(&self.neighbour_bin),
                self.omega.clone(),
                self.div_v.clone(),
            ])
            .collect();
        if let Some(field) = &self.potential_field {
            for (axis, name) in Self::FIELD_NAMES.into_iter().enumerate() {
                arrays.push((name, field.iter().map(|b| b[axis]).collect()));
            }
        }
        if let Some(zeta) = &self.gravity_zeta {
            arrays.push((Self::ZETA_NAME, zeta.clone()));
        }
        arrays
    }

    /// From named arrays of `n` particles: `None` when there are none (a
    /// run with global steps), an error naming a missing or malformed one.
    pub fn from_arrays(arrays: &[(String, Vec<f64>)], n: usize) -> Result<Option<Self>, String> {
        if arrays.is_empty() {
            return Ok(None);
        }
        let get = |name: &str| {
            let values = arrays
                .iter()
                .find(|(k, _)| k == name)
                .map(|(_, v)| v.clone())
                .ok_or_else(|| format!("the restart has no `{name}`"))?;
            if values.len() != n {
                return Err(format!(
                    "the restart's `{name}` has {} values for {n} particles",
                    values.len()
                ));
            }
            Ok(values)
        };
        let small = |name: &str| -> Result<Vec<u8>, String> {
            get(name)?
                .into_iter()
                .map(|v| {
                    if (0.0..=f64::from(crate::time_bins::MAX_BIN)).contains(&v) && v.fract() == 0.0
                    {
                        Ok(v as u8)
                    } else {
                        Err(format!("the restart's `{name}` holds {v}, not a bin"))
                    }
                })
                .collect()
        };
        Ok(Some(Self {
            bin: small("bin")?,
            previous_dt: get("previous_dt")?,
            dt_limit: get("dt_limit")?,
            neighbour_bin: small("neighbour_bin")?,
            omega: get("omega")?,
            div_v: get("div_v")?,
            potential_field: if arrays
                .iter()
                .any(|(k, _)| Self::FIELD_NAMES.contains(&k.as_str()))
            {
                let [x, y, z] = Self::FIELD_NAMES.map(get);
                let (x, y, z) = (x?, y?, z?);
                Some((0..n).map(|i| Vec3::new(x[i], y[i], z[i])).collect())
            } else {
                None
            },
            gravity_zeta: if arrays.iter().any(|(k, _)| k == Self::ZETA_NAME) {
                Some(get(Self::ZETA_NAME)?)
            } else {
                None
            },
        }))
    }
}
