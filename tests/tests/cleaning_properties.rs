//! Property tests of cleaning energy decay (the user's explicit request;
//! PHYSICS_REFERENCE §6): over random particle sets with density jumps up to
//! 4:1, random smoothing-length factors, random B, psi and (through random
//! u and B) per-particle cleaning speeds, at rest:
//!
//! * sigma = 0: the semi-discrete rate of E_mag + E_psi is zero (to 1e-12);
//! * sigma > 0: it equals -sum m (psi/c_h)^2 sigma c_h/(h rho) and is <= 0;
//! * the cleaning subsystem integrated alone for 200 steps never increases
//!   E_mag + E_psi;
//! * the non-conjugate operator pair breaks the first property at a jump.

use proptest::prelude::*;
use sph_cleaning::{CleaningParams, CleaningParticle, Conjugacy, gradient_pair, psi_rate};
use sph_core::rng::Xoshiro256StarStar;
use sph_core::{Domain, FieldGroups, Particles, Vec3};
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::force::PairGeometry;
use sph_kernels::{CubicM4, Kernel, KernelChoice};
use sph_mhd::{
    MhdParams, MhdParticle, MhdSide, Resistivity, TensileCorrection, field_derivatives, mhd_pair,
};
use sph_neighbours::{Criterion, brute_force};
use sph_setup::{LatticeKind, lattice, perturb};

const GAMMA: f64 = 5.0 / 3.0;

/// A perturbed 8^3 lattice in the unit periodic box; particles with x >= 0.5
/// are `jump` times heavier (a density jump of `jump`:1 at two faces).
fn random_set(seed: u64, jump: f64, hfact: f64) -> (Domain, Particles) {
    let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
    let mut grid = lattice(&domain, LatticeKind::Cubic, 8).unwrap();
    perturb(&mut grid.positions, &domain, 0.2 * grid.spacing, seed);
    let n = grid.positions.len();
    let groups = FieldGroups {
        thermal: true,
        magnetic: true,
        cleaning: true,
        ..FieldGroups::default()
    };
    let mut p = Particles::new(n, groups);
    let mut rng = Xoshiro256StarStar::seed_from_u64(seed ^ 0x5eed);
    for i in 0..n {
        let heavy = grid.positions[i].x >= 0.5;
        p.mass[i] = if heavy { jump } else { 1.0 } / n as f64;
        p.smoothing_length[i] = hfact * grid.spacing;
        p.thermal_mut().unwrap().internal_energy[i] = rng.uniform(0.2, 3.0);
        p.magnetic_mut().unwrap().evolved[i] = Vec3::new(rng.normal(), rng.normal(), rng.normal());
        p.cleaning_mut().unwrap().psi_over_ch[i] = rng.normal();
    }
    p.position = grid.positions;
    (domain, p)
}

fn physics(hfact: f64, cleaning: CleaningParams) -> Physics {
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: GAMMA },
    );
    physics.hfact = hfact;
    physics.mhd = Some(MhdParams {
        tensile: TensileCorrection::Never,
        resistivity: Resistivity::None,
        ..MhdParams::default()
    });
    physics.cleaning = Some(cleaning);
    physics
}

/// (rate of E_mag + E_psi, sum of the magnitudes of its terms, the expected
/// parabolic loss) at the initial evaluation of a static set.
fn energy_rate(seed: u64, jump: f64, hfact: f64, cleaning: CleaningParams) -> (f64, f64, f64) {
    let (domain, p) = random_set(seed, jump, hfact);
    let sim = Simulation::new(domain, p, physics(hfact, cleaning)).unwrap();
    let p = sim.particles();
    let thermo = sim.thermo();
    let (m, c) = (p.magnetic().unwrap(), p.cleaning().unwrap());
    let (mut rate, mut scale, mut loss) = (0.0, 0.0, 0.0);
    for i in 0..p.len() {
        let rho = p.density[i];
        let b = m.field(i, rho);
        let magnetic = p.mass[i] * b.dot(m.evolved_rate[i]);
        let psi = p.mass[i] * c.psi_over_ch[i] * c.psi_over_ch_rate[i] / rho;
        rate += magnetic + psi;
        scale += magnetic.abs() + psi.abs();
        let fast = (thermo[i].sound_speed.powi(2) + b.length_squared() / rho).sqrt();
        loss += sph_cleaning::parabolic_loss(
            p.mass[i],
            c.psi_over_ch[i],
            rho,
            cleaning.cleaning_speed(fast),
            p.smoothing_length[i],
            cleaning.sigma,
        );
    }
    (rate, scale, loss)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn hyperbolic_cleaning_conserves_magnetic_plus_psi_energy(
        seed in 0u64..1_000_000, jump in 1.0..4.0f64, hfact in 1.1..1.4f64,
        overclean in 1.0..2.0f64,
    ) {
        let params = CleaningParams { sigma: 0.0, overclean, ..CleaningParams::default() };
        let (rate, scale, _) = energy_rate(seed, jump, hfact, params);
        prop_assert!(rate.abs() <= 1e-12 * scale, "dE/dt = {rate} of {scale}");
    }

    #[test]
    fn parabolic_cleaning_removes_exactly_its_decay(
        seed in 0u64..1_000_000, jump in 1.0..4.0f64, hfact in 1.1..1.4f64,
        sigma in 0.1..2.0f64,
    ) {
        let params = CleaningParams { sigma, ..CleaningParams::default() };
        let (rate, scale, loss) = energy_rate(seed, jump, hfact, params);
        prop_assert!((rate - loss).abs() <= 1e-12 * (scale + loss.abs()), "{rate} vs {loss}");
        prop_assert!(rate <= 0.0);
    }
}

#[test]
fn the_non_conjugate_pair_is_not_conservative_at_a_density_jump() {
    let params = CleaningParams {
        sigma: 0.0,
        conjugacy: Conjugacy::Difference,
        ..CleaningParams::default()
    };
    let (rate, scale, _) = energy_rate(7, 4.0, 1.2, params);
    eprintln!(
        "non-conjugate cleaning, 4:1 jump: dE/dt / sum|terms| = {:.2e}",
        rate / scale
    );
    assert!(
        rate.abs() > 1e-4 * scale,
        "expected a violation, got {rate} of {scale}"
    );
    let conjugate = CleaningParams {
        sigma: 0.0,
        ..CleaningParams::default()
    };
    let (rate, scale, _) = energy_rate(7, 4.0, 1.2, conjugate);
    eprintln!(
        "conjugate cleaning, 4:1 jump: dE/dt / sum|terms| = {:.2e}",
        rate / scale
    );
}

/// The cleaning subsystem alone on static particles, from the pure
/// functions of sph-mhd and sph-cleaning: d(B/rho)/dt = -grad psi / rho
/// (symmetric) and d(psi/c_h)/dt = -c_h div B - sigma c_h psi/c_h / h, by
/// the midpoint rule at dt = 0.1 min h/c_h.
struct Static {
    neighbours: Vec<Vec<(usize, Vec3, f64, f64)>>,
    mass: Vec<f64>,
    density: Vec<f64>,
    omega: Vec<f64>,
    h: Vec<f64>,
    speed: Vec<f64>,
    params: CleaningParams,
}

impl Static {
    fn rates(&self, evolved: &[Vec3], psi_over_ch: &[f64]) -> (Vec<Vec3>, Vec<f64>) {
        let n = self.mass.len();
        let mhd_params = MhdParams::default();
        let mhd: Vec<MhdParticle> = (0..n)
            .map(|i| MhdParticle::new(evolved[i] * self.density[i], &mhd_params))
            .collect();
        let clean: Vec<CleaningParticle> = (0..n)
            .map(|i| {
                CleaningParticle::new(
                    psi_over_ch[i],
                    self.speed[i],
                    self.density[i],
                    self.omega[i],
                )
            })
            .collect();
        let mut db = vec![Vec3::ZERO; n];
        let mut dpsi = vec![0.0; n];
        for a in 0..n {
            let mut grad_b = sph_core::Mat3::ZERO;
            for &(b, separation, f_a, f_b) in &self.neighbours[a] {
                let geometry = PairGeometry::new(separation, f_a, f_b);
                let side = |i: usize| MhdSide::new(&mhd[i], self.density[i], self.omega[i]);
                grad_b += mhd_pair(&side(a), &side(b), Vec3::ZERO, &geometry, &mhd_params).grad_b
                    * self.mass[b];
                db[a] += self.mass[b]
                    * gradient_pair(&clean[a], &clean[b], &geometry, Conjugacy::Symmetric);
            }
            let (div_b, _, _) = field_derivatives(&grad_b, self.omega[a], self.density[a]);
            dpsi[a] = psi_rate(
                psi_over_ch[a],
                div_b,
                0.0,
                self.speed[a],
                self.h[a],
                &self.params,
            );
        }
        (db, dpsi)
    }

    fn energy(&self, evolved: &[Vec3], psi_over_ch: &[f64]) -> f64 {
        (0..self.mass.len())
            .map(|i| {
                let rho = self.density[i];
                0.5 * self.mass[i] * rho * evolved[i].length_squared()
                    + sph_cleaning::psi_energy(self.mass[i], psi_over_ch[i], rho)
            })
            .sum()
    }
}

#[test]
fn the_cleaning_subsystem_alone_never_increases_the_energy() {
    let (domain, p) = random_set(11, 4.0, 1.2);
    let params = CleaningParams::default();
    let sim = Simulation::new(domain, p, physics(1.2, params)).unwrap();
    let p = sim.particles();
    let n = p.len();
    let kernel = CubicM4;
    let radii: Vec<f64> = p
        .smoothing_length
        .iter()
        .map(|&h| kernel.support(h))
        .collect();
    let lists =
        brute_force::neighbour_lists(&domain, &p.position, &radii, Criterion::Symmetric).unwrap();
    let neighbours = (0..n)
        .map(|a| {
            lists[a]
                .iter()
                .filter(|nb| nb.separation.length() > 0.0)
                .map(|nb| {
                    let b = nb.index as usize;
                    let r = nb.separation.length();
                    let f = |h: f64| {
                        if r < kernel.support(h) {
                            kernel.dw_dr(r, h)
                        } else {
                            0.0
                        }
                    };
                    (
                        b,
                        nb.separation,
                        f(p.smoothing_length[a]),
                        f(p.smoothing_length[b]),
                    )
                })
                .collect()
        })
        .collect();
    let m = p.magnetic().unwrap();
    let thermo = sim.thermo();
    let speed: Vec<f64> = (0..n)
        .map(|i| {
            let b = m.field(i, p.density[i]);
            params.cleaning_speed(
                (thermo[i].sound_speed.powi(2) + b.length_squared() / p.density[i]).sqrt(),
            )
        })
        .collect();
    let system = Static {
        neighbours,
        mass: p.mass.clone(),
        density: p.density.clone(),
        omega: sim.rates().iter().map(|r| 1.0 / r.inverse_omega).collect(),
        h: p.smoothing_length.clone(),
        speed,
        params,
    };
    let dt = 0.1
        * (0..n)
            .map(|i| system.h[i] / system.speed[i])
            .fold(f64::INFINITY, f64::min);
    let mut b = m.evolved.clone();
    let mut psi = p.cleaning().unwrap().psi_over_ch.clone();
    let start = system.energy(&b, &psi);
    let mut previous = start;
    for step in 0..200 {
        let (db, dpsi) = system.rates(&b, &psi);
        let half_b: Vec<Vec3> = (0..n).map(|i| b[i] + 0.5 * dt * db[i]).collect();
        let half_psi: Vec<f64> = (0..n).map(|i| psi[i] + 0.5 * dt * dpsi[i]).collect();
        let (db, dpsi) = system.rates(&half_b, &half_psi);
        for i in 0..n {
            b[i] += dt * db[i];
            psi[i] += dt * dpsi[i];
        }
        let energy = system.energy(&b, &psi);
        assert!(
            energy <= previous,
            "step {step}: E_mag + E_psi rose from {previous} to {energy}"
        );
        previous = energy;
    }
    eprintln!(
        "cleaning alone, 4:1 jump, sigma = 1, 200 steps of 0.1 h/c_h: E_mag + E_psi {start:.6e} -> {previous:.6e} (monotone)"
    );
}
