//! Turbulence driving: a stochastic force on the large-scale Fourier modes
//! of a periodic box, evolved as an Ornstein-Uhlenbeck (OU) process
//! (Federrath et al. 2010, A&A 512, A81; Price & Federrath 2010; the seed
//! paper §III.A; PHANTOM's `forcing.f90`; `../shared/PHYSICS_REFERENCE.md`
//! §9).
//!
//! * Modes: every integer wave vector n (k = 2 pi n / L) with
//!   `k_min <= |n| <= k_max` (default 1-3) in a half space (n and -n give one
//!   real force), with the parabolic amplitude `1 - ((|n| - k_c)/(dk))^2`,
//!   1 at the centre `k_c = (k_min + k_max)/2` and 0 at the edges.
//! * Each mode carries a complex 3-vector of OU amplitudes, updated every
//!   `update_interval` by the exact OU step
//!   `f <- f e^(-dt/T) + sigma sqrt(1 - e^(-2 dt/T)) N(0, 1)` with variance
//!   `sigma^2 = energy / decay_time` and autocorrelation time T.
//! * The force is the projection `zeta P_perp + (1 - zeta) P_par` of the
//!   amplitudes (zeta = 1 solenoidal, 0 compressive), times
//!   `sqrt(3) / sqrt(1 - 2 zeta + 3 zeta^2)`, which keeps the rms force
//!   independent of zeta (PHANTOM's `st_solweightnorm` in 3D):
//!   `a(x) = 2 N_zeta sum_m A_m [P f_m^re cos(k.x) - P f_m^im sin(k.x)]`.
//! * The mass-weighted mean of the force over the particles is removed
//!   ([`Driving::accelerations`]), so the driving injects no net momentum.
//!
//! The random numbers are the crate's own: xoshiro256** (sph-core) seeded
//! by splitmix64, normal deviates by Box-Muller with `libm`'s portable `ln`
//! and `cos`, so a seed gives the same forcing on every machine. The state
//! after `n` updates is a function of the seed and `n` alone; a restart
//! rebuilds it by replaying the updates to the restart time
//! ([`Driving::at_time`], microseconds), so a restarted run drives
//! identically.
//!
//! ```
//! use sph_driving::{Driving, DrivingParams};
//! use sph_core::Vec3;
//! let params = DrivingParams::default();
//! let mut driving = Driving::new(params, Vec3::splat(-0.5), Vec3::ONE).unwrap();
//! driving.advance_to(0.1);
//! assert_eq!(driving.updates(), 10); // every 0.01
//! // A restart at t = 0.1 replays the same state.
//! let replayed = Driving::at_time(params, Vec3::splat(-0.5), Vec3::ONE, 0.1).unwrap();
//! assert_eq!(driving.acceleration(Vec3::ZERO), replayed.acceleration(Vec3::ZERO));
//! ```

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sph_core::module::{
    BodyForce, GlobalSum, OneProcess, ParamError, SceneSection, require_non_negative,
    require_positive,
};
use sph_core::rng::Xoshiro256StarStar;
use sph_core::{Boundary, Domain, Vec3};

/// The driving's parameters (PHANTOM's `st_*` options; defaults as its
/// turbulence set-up except the energy, calibrated for Mach 10 in this
/// normalisation: see docs/turbulence.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivingParams {
    /// Smallest driven |k| L / 2 pi (PHANTOM's st_stirmin = 2 pi).
    #[serde(default = "default_k_min")]
    pub k_min: f64,
    /// Largest driven |k| L / 2 pi (st_stirmax = 6 pi).
    #[serde(default = "default_k_max")]
    pub k_max: f64,
    /// Solenoidal weight zeta in [0, 1] (st_solweight): 1 solenoidal,
    /// 0 compressive.
    #[serde(default = "default_zeta")]
    pub solenoidal_weight: f64,
    /// Autocorrelation time T of the OU process (st_decay; L/(2 M c_s), the
    /// turbulent crossing time, at Mach 10 in a unit box: 0.05).
    #[serde(default = "default_decay")]
    pub decay_time: f64,
    /// Energy input rate parameter (st_energy): the OU variance is
    /// energy / decay_time.
    #[serde(default = "default_energy")]
    pub energy: f64,
    /// Time between OU updates (st_dtfreq).
    #[serde(default = "default_interval")]
    pub update_interval: f64,
    /// Seed of the random sequence.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_k_min() -> f64 {
    1.0
}
fn default_k_max() -> f64 {
    3.0
}
fn default_zeta() -> f64 {
    1.0
}
fn default_decay() -> f64 {
    0.05
}
fn default_energy() -> f64 {
    DrivingParams::MACH_10_ENERGY
}
fn default_interval() -> f64 {
    0.01
}
fn default_seed() -> u64 {
    1
}

impl Default for DrivingParams {
    fn default() -> Self {
        Self {
            k_min: default_k_min(),
            k_max: default_k_max(),
            solenoidal_weight: default_zeta(),
            decay_time: default_decay(),
            energy: default_energy(),
            update_interval: default_interval(),
            seed: default_seed(),
        }
    }
}

impl DrivingParams {
    /// The energy parameter that gives a steady rms Mach number of about
    /// 10 in an isothermal unit box with c_s = 1 and T = 0.05 (measured:
    /// docs/turbulence.md, `cargo xtask turb-mach10`).
    pub const MACH_10_ENERGY: f64 = 20.0;

    /// The energy parameter that gives a steady rms Mach number of about
    /// 0.3 with T = 5/3, the crossing time at Mach 0.3, at 32^3 (6.5e-4 gave
    /// 0.297 at 16^3 and 0.363 at 32^3; the steady Mach number scales as
    /// energy^0.3, hence 3.5e-4: docs/turbulence.md).
    pub const MACH_0_3_ENERGY: f64 = 3.5e-4;

    /// sqrt(3) / sqrt(1 - 2 zeta + 3 zeta^2): the rms force is then the
    /// same for any zeta (Federrath et al. 2010, Eq. 9 in 3D).
    pub fn projection_norm(&self) -> f64 {
        let z = self.solenoidal_weight;
        3f64.sqrt() / (1.0 - 2.0 * z + 3.0 * z * z).sqrt()
    }
}

impl SceneSection for DrivingParams {
    const SECTION: &'static str = "driving";

    fn key_docs(&self) -> &'static [(&'static str, &'static str)] {
        &[
            ("k_min", "smallest driven |k| L/2pi"),
            (
                "k_max",
                "largest driven |k| L/2pi (parabolic amplitude, peak midway)",
            ),
            ("solenoidal_weight", "zeta: 1 solenoidal, 0 compressive"),
            (
                "decay_time",
                "OU autocorrelation time T (L/(2 M c_s) at the target Mach)",
            ),
            (
                "energy",
                "OU variance = energy / decay_time (20: rms Mach ~10 with c_s = 1)",
            ),
            ("update_interval", "time between OU updates"),
            ("seed", "seed of the driving's random sequence"),
        ]
    }

    fn validate(&self) -> Result<(), ParamError> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !(positive(self.k_min)
            && self.k_max.is_finite()
            && self.k_max > self.k_min
            && self.k_max <= 16.0)
        {
            return Err(ParamError::new(
                "k_min",
                format!(
                    "need 0 < k_min < k_max <= 16, got {} and {}",
                    self.k_min, self.k_max
                ),
            ));
        }
        if !(0.0..=1.0).contains(&self.solenoidal_weight) {
            return Err(ParamError::new(
                "solenoidal_weight",
                format!("{} must be in [0, 1]", self.solenoidal_weight),
            ));
        }
        require_positive("decay_time", self.decay_time)?;
        require_non_negative("energy", self.energy)?;
        require_positive("update_interval", self.update_interval)
    }
}

/// One driven mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// Integer wave vector n (k = 2 pi n / L).
    pub n: [i32; 3],
    /// Parabolic amplitude A(|n|).
    pub amplitude: f64,
}

/// The largest |n| along an axis (k_max <= 16).
const MAX_N: usize = 16;

/// Normal deviates with portable transcendental functions (libm), so the
/// sequence is the same on every machine.
fn normal(rng: &mut Xoshiro256StarStar) -> f64 {
    let u = 1.0 - rng.next_f64();
    let v = rng.next_f64();
    libm::sqrt(-2.0 * libm::log(u)) * libm::cos(std::f64::consts::TAU * v)
}

/// The OU-driven force field.
#[derive(Debug, Clone)]
pub struct Driving {
    params: DrivingParams,
    box_min: Vec3,
    box_length: Vec3,
    modes: Vec<Mode>,
    /// OU amplitudes per mode: real part (0..3) and imaginary part (3..6).
    amplitudes: Vec<[f64; 6]>,
    /// The projected, normalised (real, imaginary) force vectors per mode.
    projected: Vec<(Vec3, Vec3)>,
    rng: Xoshiro256StarStar,
    updates: u64,
    max_n: i32,
    /// The accelerations of the last evaluation as a body force (their
    /// mean is removed before they are added; kept so that a step
    /// allocates no particle-sized array).
    scratch: Vec<Vec3>,
}

impl Driving {
    /// The driving at t = 0 for a periodic box `[box_min, box_min +
    /// box_length)`: amplitudes drawn from the OU's stationary distribution.
    pub fn new(params: DrivingParams, box_min: Vec3, box_length: Vec3) -> Result<Self, ParamError> {
        params.validate()?;
        if !(box_length.is_finite() && box_length.min_element() > 0.0 && box_min.is_finite()) {
            return Err(ParamError::new(
                "box",
                format!("driving needs a finite periodic box, got {box_min} + {box_length}"),
            ));
        }
        let max_n = params.k_max.floor() as i32;
        let centre = 0.5 * (params.k_min + params.k_max);
        let half_width = 0.5 * (params.k_max - params.k_min);
        let mut modes = Vec::new();
        for nx in 0..=max_n {
            for ny in -max_n..=max_n {
                for nz in -max_n..=max_n {
                    // Half space: n and -n are one real mode.
                    let upper = nx > 0 || (nx == 0 && (ny > 0 || (ny == 0 && nz > 0)));
                    let k = ((nx * nx + ny * ny + nz * nz) as f64).sqrt();
                    if upper && k >= params.k_min && k <= params.k_max {
                        let amplitude = (1.0 - ((k - centre) / half_width).powi(2)).max(0.0);
                        modes.push(Mode {
                            n: [nx, ny, nz],
                            amplitude,
                        });
                    }
                }
            }
        }
        let mut rng = Xoshiro256StarStar::seed_from_u64(params.seed);
        let sigma = (params.energy / params.decay_time).sqrt();
        let amplitudes = modes
            .iter()
            .map(|_| std::array::from_fn(|_| sigma * normal(&mut rng)))
            .collect();
        let mut driving = Self {
            params,
            box_min,
            box_length,
            projected: vec![(Vec3::ZERO, Vec3::ZERO); modes.len()],
            modes,
            amplitudes,
            rng,
            updates: 0,
            max_n,
            scratch: Vec::new(),
        };
        driving.project();
        Ok(driving)
    }

    /// The driving as a run that started at t = 0 has it at `time` (the
    /// restart path: the updates are replayed from the seed).
    pub fn at_time(
        params: DrivingParams,
        box_min: Vec3,
        box_length: Vec3,
        time: f64,
    ) -> Result<Self, ParamError> {
        let mut driving = Self::new(params, box_min, box_length)?;
        driving.advance_to(time);
        Ok(driving)
    }

    /// The parameters.
    pub fn params(&self) -> &DrivingParams {
        &self.params
    }

    /// The driven modes.
    pub fn modes(&self) -> &[Mode] {
        &self.modes
    }

    /// The OU amplitudes (real 0..3, imaginary 3..6) of each mode.
    pub fn amplitudes(&self) -> &[[f64; 6]] {
        &self.amplitudes
    }

    /// OU updates made so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Makes every OU update due at or before `time` (update j happens at
    /// t = j x update_interval).
    pub fn advance_to(&mut self, time: f64) {
        let interval = self.params.update_interval;
        let damping = (-interval / self.params.decay_time).exp();
        let sigma = (self.params.energy / self.params.decay_time).sqrt();
        let kick = sigma * (1.0 - damping * damping).sqrt();
        let mut advanced = false;
        while ((self.updates + 1) as f64) * interval <= time {
            for a in &mut self.amplitudes {
                for value in a.iter_mut() {
                    *value = *value * damping + kick * normal(&mut self.rng);
                }
            }
            self.updates += 1;
            advanced = true;
        }
        if advanced {
            self.project();
        }
    }

    /// zeta P_perp + (1 - zeta) P_par of each mode's amplitudes, times the
    /// mode amplitude, 2 (for the conjugate mode) and the zeta norm.
    fn project(&mut self) {
        let zeta = self.params.solenoidal_weight;
        let scale = 2.0 * self.params.projection_norm();
        for ((mode, a), out) in self
            .modes
            .iter()
            .zip(&self.amplitudes)
            .zip(&mut self.projected)
        {
            let k = Vec3::new(
                mode.n[0] as f64 / self.box_length.x,
                mode.n[1] as f64 / self.box_length.y,
                mode.n[2] as f64 / self.box_length.z,
            );
            let k_hat = k / k.length();
            let project = |v: Vec3| {
                let parallel = k_hat * k_hat.dot(v);
                zeta * (v - parallel) + (1.0 - zeta) * parallel
            };
            let re = project(Vec3::new(a[0], a[1], a[2]));
            let im = project(Vec3::new(a[3], a[4], a[5]));
            *out = (re * scale * mode.amplitude, im * scale * mode.amplitude);
        }
    }

    /// The driving acceleration at a point (before the mean is removed).
    pub fn acceleration(&self, x: Vec3) -> Vec3 {
        let m = self.max_n as usize;
        // e^(i 2 pi n x_d / L_d) for n = 0..=max_n, by repeated products
        // (a fixed array: no allocation per particle; k_max <= 16).
        let phases = |d: usize| -> [(f64, f64); MAX_N + 1] {
            let theta = std::f64::consts::TAU * (x[d] - self.box_min[d]) / self.box_length[d];
            let (s, c) = theta.sin_cos();
            let mut out = [(0.0, 0.0); MAX_N + 1];
            out[0] = (1.0, 0.0);
            for j in 1..=m {
                let (pr, pi) = out[j - 1];
                out[j] = (pr * c - pi * s, pr * s + pi * c);
            }
            out
        };
        let (ex, ey, ez) = (phases(0), phases(1), phases(2));
        let get = |table: &[(f64, f64)], n: i32| {
            let (re, im) = table[n.unsigned_abs() as usize];
            if n < 0 { (re, -im) } else { (re, im) }
        };
        let mut a = Vec3::ZERO;
        for (mode, (re, im)) in self.modes.iter().zip(&self.projected) {
            let (xr, xi) = get(&ex, mode.n[0]);
            let (yr, yi) = get(&ey, mode.n[1]);
            let (zr, zi) = get(&ez, mode.n[2]);
            let (pr, pi) = (xr * yr - xi * yi, xr * yi + xi * yr);
            let (cos, sin) = (pr * zr - pi * zi, pr * zi + pi * zr);
            a += *re * cos - *im * sin;
        }
        a
    }

    /// The driving acceleration of each particle with the mass-weighted
    /// mean removed, so sum m a = 0: the driving injects no net momentum
    /// (PHANTOM's correct_bulk_motion). The mean is summed in particle
    /// order, so the result does not depend on the thread count.
    pub fn accelerations(&self, positions: &[Vec3], mass: &[f64]) -> Vec<Vec3> {
        let mut out = vec![Vec3::ZERO; positions.len()];
        self.accelerations_into(positions, mass, &mut out);
        out
    }

    /// [`Self::accelerations`] written into `out`, for a caller that owns
    /// the array (`out` and `mass` as long as `positions`).
    pub fn accelerations_into(&self, positions: &[Vec3], mass: &[f64], out: &mut [Vec3]) {
        self.accelerations_across(positions, mass, out, &OneProcess);
    }

    /// [`Driving::accelerations_into`] for one rank's share of the
    /// particles: the mean removed is that of every particle, its momentum
    /// and mass summed across the ranks by `sums`.
    pub fn accelerations_across(
        &self,
        positions: &[Vec3],
        mass: &[f64],
        out: &mut [Vec3],
        sums: &dyn GlobalSum,
    ) {
        let n = positions.len().min(out.len());
        let out = &mut out[..n];
        out.par_iter_mut()
            .zip(positions.par_iter())
            .for_each(|(a, &x)| *a = self.acceleration(x));
        let (momentum, total) = out
            .iter()
            .zip(mass)
            .fold((Vec3::ZERO, 0.0), |(p, t), (a, m)| (p + *a * *m, t + m));
        let mut totals = [momentum.x, momentum.y, momentum.z, total];
        sums.sum(&mut totals);
        let [px, py, pz, total] = totals;
        if total > 0.0 {
            let mean = Vec3::new(px, py, pz) / total;
            for a in out.iter_mut() {
                *a -= mean;
            }
        }
    }
}

impl Driving {
    /// The driving of a periodic `domain` at `time` (the box is the
    /// domain's; every axis must be periodic: the modes are its Fourier
    /// modes).
    pub fn for_domain(
        params: DrivingParams,
        domain: &Domain,
        time: f64,
    ) -> Result<Self, ParamError> {
        if domain.boundaries().iter().any(|b| *b != Boundary::Periodic) {
            return Err(ParamError::new(
                "type",
                "turbulence driving needs a box periodic along x, y and z",
            ));
        }
        Self::at_time(params, domain.min(), domain.lengths(), time)
    }
}

/// The driving as a body force of the engine: the accelerations of
/// [`Driving::accelerations_into`] (mean removed) at the evaluation's time,
/// added to the hydrodynamic ones. It has no potential.
impl BodyForce for Driving {
    fn name(&self) -> &'static str {
        DrivingParams::SECTION
    }

    fn add_accelerations(
        &mut self,
        time: f64,
        x: &[Vec3],
        mass: &[f64],
        acceleration: &mut [Vec3],
    ) {
        self.add_accelerations_across(time, x, mass, acceleration, &OneProcess);
    }

    fn add_accelerations_across(
        &mut self,
        time: f64,
        x: &[Vec3],
        mass: &[f64],
        acceleration: &mut [Vec3],
        sums: &dyn GlobalSum,
    ) {
        self.advance_to(time);
        let mut scratch = std::mem::take(&mut self.scratch);
        scratch.resize(x.len(), Vec3::ZERO);
        self.accelerations_across(x, mass, &mut scratch, sums);
        for (a, drive) in acceleration.iter_mut().zip(&scratch) {
            *a += *drive;
        }
        self.scratch = scratch;
    }

    fn boxed_clone(&self) -> Box<dyn BodyForce> {
        Box::new(self.clone())
    }
}
