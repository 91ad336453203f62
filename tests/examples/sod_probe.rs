//! Sod at any gamma, kernel, lattice and resolution, for investigating the
//! scheme rather than testing it: prints the particle-averaged L1 errors
//! and, with `--bins`, 40 bins in x of rho/exact, P/exact, v - exact, h and
//! the rms transverse velocity (lattice noise), as used for
//! docs/validation.md's lattice table.
//!
//! `cargo run --profile test -p phantom-rs-validation --example sod_probe --
//! --gamma 1.4 --res 64 --lattice fcc|hcp|cubic --kernel m4|m6|c4
//! [--hfact H] [--trans N] [--smooth W] [--alphau A] [--cd] [--htol T]
//! [--cour C] [--t T] [--window X] [--bins]`
use phantom_rs_validation::riemann::{ExactRiemann, sod_states};
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_kernels::KernelChoice;
use sph_setup::{LatticeKind, ShockTube};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |k: &str, d: &str| -> String {
        args.iter()
            .position(|a| a == k)
            .map(|i| args[i + 1].clone())
            .unwrap_or(d.to_string())
    };
    let gamma: f64 = get("--gamma", "1.4").parse().unwrap();
    let res: usize = get("--res", "100").parse().unwrap();
    let kernel = match get("--kernel", "m4").as_str() {
        "m6" => KernelChoice::QuinticM6,
        "c4" => KernelChoice::WendlandC4,
        _ => KernelChoice::CubicM4,
    };
    let lattice = match get("--lattice", "hcp").as_str() {
        "cubic" => LatticeKind::Cubic,
        "fcc" => LatticeKind::ClosePacked,
        _ => LatticeKind::Hexagonal,
    };
    let t_end: f64 = get("--t", "0.2").parse().unwrap();
    let window: f64 = get("--window", "0.5").parse().unwrap();
    let mut tube = ShockTube::sod(res, gamma, kernel);
    tube.lattice = lattice;
    tube.transverse_spacings = get("--trans", "8").parse().unwrap();
    tube.smoothing = get("--smooth", "0").parse().unwrap();
    if let Some(h) = args.iter().position(|a| a == "--hfact") {
        tube.hfact = args[h + 1].parse().unwrap();
    }
    let ic = tube.build().unwrap();
    let mut physics = Physics::new(kernel, EquationOfState::Adiabatic { gamma });
    physics.hfact = tube.hfact;
    if let Some(a) = args.iter().position(|a| a == "--alphau") {
        let v: f64 = args[a + 1].parse().unwrap();
        physics.force.conductivity = if v > 0.0 { Some(v) } else { None };
    }
    if args.iter().any(|a| a == "--cd") {
        physics.viscosity = sph_hydro::switches::ViscositySwitch::CullenDehnen {
            alpha_min: 0.0,
            alpha_max: 1.0,
        };
    }
    if let Some(a) = args.iter().position(|a| a == "--htol") {
        physics.h_tolerance = args[a + 1].parse().unwrap();
    }
    if let Some(a) = args.iter().position(|a| a == "--cour") {
        physics.timestep.courant = args[a + 1].parse().unwrap();
    }
    let n = ic.particles.len();
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    let t0 = std::time::Instant::now();
    sim.advance_to(t_end, |_| {}).unwrap();
    let (l, r) = sod_states();
    let exact = ExactRiemann::solve(l, r, gamma).unwrap();
    let p = sim.particles();
    let u = &p.thermal().unwrap().internal_energy;
    let mut l1 = [0.0; 3];
    let mut count = 0.0;
    // windows: (lo, hi) in units of x/t
    let mut bins = vec![(0.0, 0.0, 0.0, 0.0, 0.0, 0.0); 40];
    for i in 0..p.len() {
        let x = p.position[i].x;
        if p.is_fixed(i) || x.abs() > window {
            continue;
        }
        let e = exact.sample(x / t_end);
        let pr = (gamma - 1.0) * p.density[i] * u[i];
        l1[0] += (p.density[i] - e.density).abs();
        l1[1] += (p.velocity[i].x - e.velocity).abs();
        l1[2] += (pr - e.pressure).abs();
        count += 1.0;
        let b = (((x + 0.5) * 40.0) as usize).min(39);
        bins[b].0 += 1.0;
        bins[b].1 += p.density[i] / e.density;
        bins[b].2 += pr / e.pressure;
        bins[b].3 += p.velocity[i].x - e.velocity;
        bins[b].4 += p.smoothing_length[i];
        bins[b].5 += p.velocity[i].y.powi(2) + p.velocity[i].z.powi(2);
    }
    println!(
        "gamma {gamma} res {res} {kernel:?} {lattice:?} N {n} steps {} wall {:.1}s  L1 rho {:.3e} v {:.3e} P {:.3e}",
        sim.steps(),
        t0.elapsed().as_secs_f64(),
        l1[0] / count,
        l1[1] / count,
        l1[2] / count
    );
    if args.iter().any(|a| a == "--bins") {
        for (k, b) in bins.iter().enumerate() {
            if b.0 > 0.0 {
                println!(
                    "x {:+.3}  rho/ex {:.4}  P/ex {:.4}  dv {:+.4} h {:.4} vt {:.2e}",
                    -0.5 + (k as f64 + 0.5) / 40.0,
                    b.1 / b.0,
                    b.2 / b.0,
                    b.3 / b.0,
                    b.4 / b.0,
                    (b.5 / b.0).sqrt()
                );
            }
        }
    }
}
