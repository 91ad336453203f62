//! What a run reports of its particles and what a restart stores of its
//! integrator.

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
