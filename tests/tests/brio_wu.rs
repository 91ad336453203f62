//! The Brio & Wu (1988) MHD shock tube against the reference plateaus of
//! PHYSICS_REFERENCE §3 (splash's `exact_mhdshock`, from Brio & Wu and Ryu
//! & Jones), the positions of the contact and the slow shock, and the
//! tensile instability in the low-beta (0.13) right state.

use sph_core::Particles;
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_kernels::KernelChoice;
use sph_mhd::{MhdParams, TensileCorrection};
use sph_setup::ShockTube;

/// (name, x range at t = 0.1, rho, P, v_x, v_y, B_y, tolerance) of the flat
/// parts. The two plateaus either side of the slow shock carry 15%: there
/// the Borve term's momentum error (proportional to div B, Price 2012 §II.C)
/// shifts the states, by 12% without divergence cleaning and 8% with it (the
/// same run with the conservative force gives them within 3% but clumps).
/// (name, x range, [rho, P, v_x, v_y, B_y], tolerance).
type Plateau = (&'static str, (f64, f64), [f64; 5], f64);

const PLATEAUS: [Plateau; 5] = [
    ("left state", (-0.5, -0.18), [1.0, 1.0, 0.0, 0.0, 1.0], 0.05),
    (
        "after the fast rarefaction",
        (-0.08, -0.03),
        [0.676, 0.447, 0.637, -0.233, 0.592],
        0.05,
    ),
    (
        "left of the contact",
        (-0.005, 0.06),
        [0.696, 0.516, 0.600, -1.584, -0.536],
        0.05,
    ),
    (
        "contact to slow shock",
        (0.06, 0.147),
        [0.235, 0.516, 0.600, -1.584, -0.536],
        0.15,
    ),
    (
        "after the slow shock",
        (0.147, 0.33),
        [0.117, 0.0876, -0.24, -0.166, -0.917],
        0.15,
    ),
];

fn run(
    resolution: usize,
    tensile: TensileCorrection,
) -> Result<Particles, sph_engine::EngineError> {
    // The jump smoothed over one left-side spacing: a sharp one launches a
    // fast compressive pulse (v_x = +0.12 at the fast front) that the exact
    // solution does not have.
    let tube = ShockTube {
        smoothing: 1.0,
        ..ShockTube::brio_wu(resolution, KernelChoice::CubicM4)
    };
    let ic = tube.build().unwrap();
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: 2.0 },
    );
    physics.mhd = Some(MhdParams {
        tensile,
        ..MhdParams::default()
    });
    // PHANTOM's default divergence control: the source term, resistivity
    // and constrained cleaning.
    physics.cleaning = Some(sph_cleaning::CleaningParams::default());
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    sim.advance_to(0.1, |_| {})?;
    Ok(sim.particles().clone())
}

/// rho, P, v_x, v_y, B_y of a particle.
fn state(p: &Particles, i: usize) -> [f64; 5] {
    let rho = p.density[i];
    let b = p.magnetic().unwrap().b_over_rho[i] * rho;
    let u = p.thermal().unwrap().internal_energy[i];
    [
        rho,
        (2.0 - 1.0) * rho * u,
        p.velocity[i].x,
        p.velocity[i].y,
        b.y,
    ]
}

/// Where the binned density first falls through `level` in [x0, x1].
fn crossing(p: &Particles, level: f64, x0: f64, x1: f64) -> Option<f64> {
    // Bins of about a smoothing length, so each holds hundreds of particles.
    let bins = ((x1 - x0) / 0.004).round() as usize;
    let width = (x1 - x0) / bins as f64;
    let mut sums = vec![(0.0, 0usize); bins];
    for i in (0..p.len()).filter(|&i| !p.is_fixed(i)) {
        let x = p.position[i].x;
        if x >= x0 && x < x1 {
            let k = ((x - x0) / width) as usize;
            sums[k.min(bins - 1)].0 += p.density[i];
            sums[k.min(bins - 1)].1 += 1;
        }
    }
    let profile: Vec<f64> = sums.iter().map(|(s, n)| s / (*n).max(1) as f64).collect();
    profile.windows(2).enumerate().find_map(|(k, w)| {
        (w[0] >= level && w[1] < level)
            .then(|| x0 + (k as f64 + 0.5 + (w[0] - level) / (w[0] - w[1])) * width)
    })
}

#[test]
fn brio_wu_matches_the_reference_and_stays_free_of_clumps() {
    // PHANTOM's resolution: 256 particles across the left half.
    let p = run(256, TensileCorrection::Phantom).unwrap();
    let fluid: Vec<usize> = (0..p.len()).filter(|&i| !p.is_fixed(i)).collect();
    let names = ["rho", "P", "v_x", "v_y", "B_y"];
    for (label, (x0, x1), reference, tolerance) in PLATEAUS {
        // One h clear of the waves bounding each plateau, and the median of
        // each quantity, so the broadened edges of the waves do not count.
        let inside: Vec<usize> = fluid
            .iter()
            .copied()
            .filter(|&i| {
                let margin = p.smoothing_length[i];
                p.position[i].x > x0 + margin && p.position[i].x < x1 - margin
            })
            .collect();
        assert!(!inside.is_empty(), "no particles {label}");
        let mean: [f64; 5] = std::array::from_fn(|k| {
            let mut values: Vec<f64> = inside.iter().map(|&i| state(&p, i)[k]).collect();
            values.sort_by(f64::total_cmp);
            values[values.len() / 2]
        });
        // Relative to the value, or to 0.1 where it is ~0 (the jumps are O(1)).
        let deviation = (0..5)
            .map(|k| (mean[k] - reference[k]).abs() / reference[k].abs().max(0.1))
            .fold(0.0, f64::max);
        let line: Vec<String> = (0..5)
            .map(|k| format!("{} {:.4} ({})", names[k], mean[k], reference[k]))
            .collect();
        eprintln!(
            "Brio-Wu {label}: {}; worst deviation {deviation:.3} (limit {tolerance})",
            line.join(", ")
        );
        assert!(deviation < tolerance, "{label}: deviation {deviation}");
    }
    // Wave positions (density midpoints) within 2 h of the reference.
    for (label, level, (x0, x1), expected) in [
        ("contact", 0.5 * (0.696 + 0.235), (0.0, 0.12), 0.06),
        ("slow shock", 0.5 * (0.235 + 0.117), (0.1, 0.25), 0.147),
    ] {
        let x = crossing(&p, level, x0, x1).expect("the wave is there");
        let h = fluid
            .iter()
            .filter(|&&i| (p.position[i].x - x).abs() < 0.01)
            .map(|&i| p.smoothing_length[i])
            .fold(0.0, f64::max);
        eprintln!(
            "Brio-Wu {label} at x = {x:.4} (reference {expected}, 2h = {:.4})",
            2.0 * h
        );
        assert!((x - expected).abs() < 2.0 * h, "{label} at {x}");
    }
    // The low-beta right state stays a smooth, quiet gas.
    let right: Vec<usize> = fluid
        .iter()
        .copied()
        .filter(|&i| p.position[i].x > 0.36 && p.position[i].x < 0.48)
        .collect();
    let n = right.len() as f64;
    let mean = right.iter().map(|&i| p.density[i]).sum::<f64>() / n;
    let spread = (right
        .iter()
        .map(|&i| (p.density[i] - mean).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let v_y = right
        .iter()
        .map(|&i| p.velocity[i].y.abs())
        .fold(0.0, f64::max);
    eprintln!(
        "Brio-Wu right state: density spread {:.2e}, max |v_y| {v_y:.3}",
        spread / mean
    );
    assert!(spread / mean < 0.02 && v_y < 0.1);
    // Negative control (at 128): the conservative force clumps there, or
    // the run fails outright.
    match run(128, TensileCorrection::Never) {
        Ok(q) => {
            let v_y = (0..q.len())
                .filter(|&i| !q.is_fixed(i) && q.position[i].x > 0.36 && q.position[i].x < 0.48)
                .map(|i| q.velocity[i].y.abs())
                .fold(0.0, f64::max);
            eprintln!(
                "Brio-Wu without the tensile correction: max |v_y| in the right state {v_y:.3}"
            );
            assert!(
                v_y > 0.3,
                "the uncorrected force should go unstable (max |v_y| {v_y})"
            );
        }
        Err(e) => eprintln!("Brio-Wu without the tensile correction failed: {e}"),
    }
}
