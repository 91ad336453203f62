//! The accuracy-cost atlas (`cargo xtask accuracy`): each standard problem
//! as a function from a configuration (kernel, resolution, and one option
//! that trades accuracy for time) to its error against the exact or
//! published answer and what it cost (wall time, particle-steps).
//!
//! * Sod (gamma 5/3, t = 0.2): particle-averaged L1 error of rho against the
//!   exact Riemann solution over |x| <= 0.5 (PHYSICS_REFERENCE §2);
//! * the circularly polarised Alfven wave (one period): L2 error of B_perp
//!   (PHYSICS_REFERENCE §4);
//! * Sedov (t = 0.1): |R_peak - R_s|/R_s with R_s = 1.15167 (E t^2/rho)^(1/5)
//!   and R_peak the density peak of 100 radial bins refined by a parabola
//!   through the three bins about the maximum (PHYSICS_REFERENCE §8);
//! * Orszag-Tang (t = 0.5): the time-mean of the mean h|div B|/|B|
//!   (PHYSICS_REFERENCE §5).

use crate::l1_error;
use crate::riemann::{ExactRiemann, sod_states};
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_setup::{AlfvenWave, OrszagTang, Sedov, ShockTube};
use std::time::Instant;

/// The option of a run that trades accuracy for time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Knob {
    /// The problem's defaults.
    Default,
    /// The Cullen-Dehnen viscosity switch (alpha in [0, 1]) in place of
    /// constant alpha = 1.
    ViscositySwitch,
    /// A looser h-rho tolerance (the default is 1e-4).
    HTolerance(f64),
    /// A divergence-control mode (Orszag-Tang only).
    Divergence(sph_io::scene::DivergenceControl),
    /// Individual timesteps (power-of-two bins below the largest limit)
    /// in place of global ones.
    IndividualTimesteps,
}

impl Knob {
    /// A short label for tables and legends.
    pub fn label(&self) -> String {
        match self {
            Knob::Default => "default".into(),
            Knob::ViscositySwitch => "viscosity switch".into(),
            Knob::HTolerance(t) => format!("h tolerance {t:e}"),
            Knob::Divergence(d) => format!("{d:?}"),
            Knob::IndividualTimesteps => "individual timesteps".into(),
        }
    }
}

/// One configuration of one problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Kernel.
    pub kernel: KernelChoice,
    /// Resolution: particles across the left half (Sod), per wavelength
    /// (Alfven wave), lattice cells per axis (Sedov, Orszag-Tang).
    pub resolution: usize,
    /// The traded option.
    pub knob: Knob,
}

/// The error of one run and its cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// The problem's error measure (see the module documentation).
    pub error: f64,
    /// Wall time of the run, set-up included, on the threads rayon has.
    pub wall_seconds: f64,
    /// Particles.
    pub particles: usize,
    /// Steps.
    pub steps: u64,
}

impl Outcome {
    /// Particles times steps.
    pub fn particle_steps(&self) -> f64 {
        self.particles as f64 * self.steps as f64
    }
}

fn apply(physics: &mut Physics, knob: Knob) {
    match knob {
        Knob::ViscositySwitch => {
            physics.viscosity = ViscositySwitch::CullenDehnen {
                alpha_min: 0.0,
                alpha_max: 1.0,
            }
        }
        Knob::HTolerance(t) => physics.h_tolerance = t,
        Knob::IndividualTimesteps => physics.timesteps = sph_engine::Timesteps::Individual,
        Knob::Default | Knob::Divergence(_) => {}
    }
}

/// The kernel's usual hfact (PHANTOM's default: M4 1.2, M6 1.0, C4 1.5).
fn hfact(kernel: KernelChoice) -> f64 {
    kernel.default_hfact()
}

/// Whether the kernel reaches past 2.4 spacings (R hfact), so that thin
/// periodic slabs need more cells across (the search radius must stay below
/// half the box).
fn wide_support(kernel: KernelChoice) -> bool {
    kernel.radius() * hfact(kernel) > 2.4
}

/// Run a simulation to `t_end`, timing it from `start`; `measure` reads the
/// final state. `every` sees each step's diagnostics.
fn timed(
    start: Instant,
    mut sim: Simulation,
    t_end: f64,
    mut every: impl FnMut(&sph_engine::Diagnostics),
    measure: impl FnOnce(&Simulation) -> f64,
) -> Result<Outcome, String> {
    sim.advance_to(t_end, |d| every(d))
        .map_err(|e| format!("stopped at t = {:.4}: {e}", sim.time()))?;
    let error = measure(&sim);
    Ok(Outcome {
        error,
        wall_seconds: start.elapsed().as_secs_f64(),
        particles: sim.particles().len(),
        steps: sim.steps(),
    })
}

/// Sod's three L1 errors (rho, v_x, P) over |x| <= 0.5 of a finished run.
pub fn sod_errors(sim: &Simulation, gamma: f64, t: f64) -> [f64; 3] {
    let (left, right) = sod_states();
    let exact = ExactRiemann::solve(left, right, gamma).expect("Sod has a solution");
    let p = sim.particles();
    let u = &p.thermal().expect("Sod is adiabatic").internal_energy;
    let (mut simulated, mut expected) = ([vec![], vec![], vec![]], [vec![], vec![], vec![]]);
    for i in 0..p.len() {
        let x = p.position[i].x;
        if p.is_fixed(i) || x.abs() > 0.5 {
            continue;
        }
        let e = exact.sample(x / t);
        let values = [
            p.density[i],
            p.velocity[i].x,
            (gamma - 1.0) * p.density[i] * u[i],
        ];
        for (k, v) in values.into_iter().enumerate() {
            simulated[k].push(v);
        }
        for (k, v) in [e.density, e.velocity, e.pressure].into_iter().enumerate() {
            expected[k].push(v);
        }
    }
    [0, 1, 2].map(|k| l1_error(&simulated[k], &expected[k]))
}

/// Sod, gamma 5/3, t = 0.2 (PHANTOM's set-up: hexagonal close-packed slab,
/// walls, alpha = 1, alpha_u = 1); the error is L1(rho). Returns the outcome and
/// all three L1 errors.
pub fn sod(config: Config) -> Result<(Outcome, [f64; 3]), String> {
    let gamma = 5.0 / 3.0;
    let mut setup = ShockTube::sod(config.resolution, gamma, config.kernel);
    if wide_support(config.kernel) {
        // A support of 3 spacings (M6, Wendland C4 at hfact 1.5) needs a
        // thicker slab.
        setup.transverse_spacings = 10;
    }
    let start = Instant::now();
    let ic = setup.build().map_err(|e| e.to_string())?;
    let mut physics = Physics::new(config.kernel, EquationOfState::Adiabatic { gamma });
    apply(&mut physics, config.knob);
    let sim = Simulation::new(ic.domain, ic.particles, physics).map_err(|e| e.to_string())?;
    let t_end = 0.2;
    let mut errors = [0.0; 3];
    let outcome = timed(
        start,
        sim,
        t_end,
        |_| {},
        |sim| {
            errors = sod_errors(sim, gamma, t_end);
            errors[0]
        },
    )?;
    Ok((outcome, errors))
}

/// L2 error of B_perp against the exact wave at time `t`, and the rms
/// amplitude of B_perp over the initial amplitude.
pub fn alfven_errors(wave: &AlfvenWave, sim: &Simulation, t: f64) -> (f64, f64) {
    let p = sim.particles();
    let m = p.magnetic().expect("the wave is magnetised");
    let (mut error, mut power) = (0.0, 0.0);
    for i in 0..p.len() {
        let b = m.field(i, p.density[i]);
        let (by, bz) = wave.exact_b_perp(p.position[i].x, t);
        error += (b.y - by).powi(2) + (b.z - bz).powi(2);
        power += b.y * b.y + b.z * b.z;
    }
    let n = p.len() as f64;
    ((error / n).sqrt(), (power / n).sqrt() / wave.amplitude)
}

/// The Alfven wave after `periods` periods with the given MHD terms
/// (Cullen-Dehnen viscosity, alpha in [0, 1]); the error is L2(B_perp).
/// Returns the outcome and the amplitude kept.
pub fn alfven(
    config: Config,
    mhd: sph_mhd::MhdParams,
    periods: f64,
) -> Result<(Outcome, f64), String> {
    let wave = AlfvenWave {
        transverse_cells: if wide_support(config.kernel) { 8 } else { 6 },
        ..AlfvenWave::new(config.resolution, hfact(config.kernel))
    };
    let start = Instant::now();
    let ic = wave.build().map_err(|e| e.to_string())?;
    let mut physics = Physics::new(
        config.kernel,
        EquationOfState::Adiabatic { gamma: wave.gamma },
    );
    physics.hfact = hfact(config.kernel);
    physics.viscosity = ViscositySwitch::CullenDehnen {
        alpha_min: 0.0,
        alpha_max: 1.0,
    };
    physics.mhd = Some(mhd);
    apply(&mut physics, config.knob);
    let sim = Simulation::new(ic.domain, ic.particles, physics).map_err(|e| e.to_string())?;
    let mut amplitude = 0.0;
    let outcome = timed(
        start,
        sim,
        periods,
        |_| {},
        |sim| {
            let (error, kept) = alfven_errors(&wave, sim, periods);
            amplitude = kept;
            error
        },
    )?;
    Ok((outcome, amplitude))
}

/// The density-peak radius of a blast centred on the origin: the maximum of
/// the radially binned mean density (`bins` bins out to 0.5), refined by
/// the vertex of the parabola through it and its two neighbours. Also
/// returns the peak's mean density.
pub fn blast_radius(sim: &Simulation, bins: usize) -> (f64, f64) {
    let p = sim.particles();
    let (mut sum, mut count) = (vec![0.0; bins], vec![0usize; bins]);
    for (x, rho) in p.position.iter().zip(&p.density) {
        let b = (x.length() / 0.5 * bins as f64) as usize;
        if b < bins {
            sum[b] += rho;
            count[b] += 1;
        }
    }
    let mean = |b: usize| sum[b] / count[b].max(1) as f64;
    let peak = (0..bins)
        .max_by(|&a, &b| mean(a).total_cmp(&mean(b)))
        .unwrap_or(0);
    let width = 0.5 / bins as f64;
    let centre = (peak as f64 + 0.5) * width;
    if peak == 0 || peak + 1 >= bins {
        return (centre, mean(peak));
    }
    let (y0, y1, y2) = (mean(peak - 1), mean(peak), mean(peak + 1));
    let curvature = y0 - 2.0 * y1 + y2;
    let shift = if curvature < 0.0 {
        (0.5 * (y0 - y2) / curvature).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    (centre + shift * width, y1)
}

/// Sedov, gamma 5/3, E = 1, t = 0.1, C_cour 0.1 (PHANTOM's `test_sedov`);
/// the error is |R_peak - R_s|/R_s.
pub fn sedov(config: Config) -> Result<Outcome, String> {
    let setup = Sedov::new(config.resolution, config.kernel);
    let start = Instant::now();
    let ic = setup.build().map_err(|e| e.to_string())?;
    let gamma = 5.0 / 3.0;
    let mut physics = Physics::new(config.kernel, EquationOfState::Adiabatic { gamma });
    physics.timestep.courant = 0.1;
    apply(&mut physics, config.knob);
    let sim = Simulation::new(ic.domain, ic.particles, physics).map_err(|e| e.to_string())?;
    let t_end = 0.1;
    let exact = setup
        .shock_radius(t_end, gamma)
        .map_err(|e| e.to_string())?;
    timed(
        start,
        sim,
        t_end,
        |_| {},
        |sim| (blast_radius(sim, 100).0 - exact).abs() / exact,
    )
}

/// Orszag-Tang on `cells`^2 x `layers` with B = grad alpha_E x grad
/// beta_E from the Euler potentials (Price 2012 Eqs. 21-22; no
/// resistivity, no cleaning), M4, adiabatic gamma = 5/3, with `timesteps`.
pub fn orszag_tang_on_euler_potentials(
    cells: usize,
    layers: usize,
    timesteps: sph_engine::Timesteps,
) -> Simulation {
    let ic = OrszagTang {
        cells,
        layers,
        gamma: 5.0 / 3.0,
        hfact: 1.2,
    }
    .build()
    .expect("a valid Orszag-Tang set-up");
    let ic = sph_setup::with_planar_potentials(ic, OrszagTang::vector_potential);
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    physics.mhd = Some(sph_mhd::MhdParams {
        resistivity: sph_mhd::Resistivity::None,
        ..sph_mhd::MhdParams::default()
    });
    physics.euler_potentials = Some(sph_cleaning::EulerPotentialParams::planar(1.0));
    physics.timesteps = timesteps;
    Simulation::new(ic.domain, ic.particles, physics).expect("a valid simulation")
}

/// Orszag-Tang in a slab of 16 layers to t = `t_end`; the error is the
/// time-mean of the mean h|div B|/|B| over the steps. `Knob::Divergence`
/// chooses the mode (cleaning by default).
pub fn orszag_tang(config: Config, t_end: f64) -> Result<Outcome, String> {
    use sph_io::scene::{DivergenceControl, MhdSection};
    let divergence = match config.knob {
        Knob::Divergence(d) => d,
        _ => DivergenceControl::Cleaning,
    };
    let section = MhdSection {
        divergence,
        ..MhdSection::default()
    };
    let start = Instant::now();
    let ic = OrszagTang {
        cells: config.resolution,
        layers: 16,
        gamma: 5.0 / 3.0,
        hfact: hfact(config.kernel),
    }
    .build()
    .map_err(|e| e.to_string())?;
    let ic = if divergence == DivergenceControl::EulerPotentials {
        sph_setup::with_planar_potentials(ic, OrszagTang::vector_potential)
    } else {
        ic
    };
    let mut physics = Physics::new(
        config.kernel,
        EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    physics.hfact = hfact(config.kernel);
    physics.euler_potentials = section.euler_potentials();
    let (mhd, cleaning) = section.params();
    physics.mhd = Some(mhd);
    physics.cleaning = cleaning;
    apply(&mut physics, config.knob);
    let sim = Simulation::new(ic.domain, ic.particles, physics).map_err(|e| e.to_string())?;
    let (sum, count) = (std::cell::Cell::new(0.0), std::cell::Cell::new(0usize));
    timed(
        start,
        sim,
        t_end,
        |d| {
            if let Some(m) = d.magnetic {
                sum.set(sum.get() + m.div_b_mean);
                count.set(count.get() + 1);
            }
        },
        |_| sum.get() / count.get().max(1) as f64,
    )
}

/// The observed convergence order between two resolutions:
/// log(e1/e2)/log(r2/r1).
pub fn order(resolutions: (usize, usize), errors: (f64, f64)) -> f64 {
    (errors.0 / errors.1).ln() / (resolutions.1 as f64 / resolutions.0 as f64).ln()
}

/// The indices of the points on the Pareto front of (cost, error): those no
/// other point beats in both (ties count as beaten), in order of cost.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut front: Vec<usize> = (0..points.len())
        .filter(|&i| {
            !(0..points.len()).any(|j| {
                j != i
                    && points[j].0 <= points[i].0
                    && points[j].1 <= points[i].1
                    && (points[j].0 < points[i].0 || points[j].1 < points[i].1)
            })
        })
        .collect();
    front.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0));
    front
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pareto_front_keeps_only_undominated_points() {
        let points = [(1.0, 5.0), (2.0, 3.0), (3.0, 4.0), (4.0, 1.0), (2.0, 3.0)];
        // (3, 4) is beaten by (2, 3); the duplicate (2, 3) points do not beat
        // each other.
        assert_eq!(pareto_front(&points), vec![0, 1, 4, 3]);
    }

    #[test]
    fn second_order_data_give_order_two() {
        assert!((order((16, 32), (4e-2, 1e-2)) - 2.0).abs() < 1e-12);
    }
}
