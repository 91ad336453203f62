//! The divergence-advection test (Dedner et al. 2002; PHYSICS_REFERENCE
//! §6.4a): a non-solenoidal B_x bump. With cleaning the divergence error
//! decays on a time of order h/(sigma c_h); without it, it stays; with a 4:1
//! density jump the cleaning stays stable.

use sph_cleaning::CleaningParams;
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_kernels::KernelChoice;
use sph_mhd::MhdParams;
use sph_setup::DivbAdvection;

/// The time series (t, mean h|div B|/|B|, E_mag + E_psi) and tau = h/(sigma c_h).
fn run(
    moving: bool,
    density_jump: f64,
    cleaning: Option<CleaningParams>,
    taus: f64,
) -> (Vec<(f64, f64, f64, f64)>, f64) {
    let cells = 32;
    let ic = DivbAdvection {
        cells,
        layers: 8,
        moving,
        density_jump,
        hfact: 1.2,
    }
    .build()
    .unwrap();
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    physics.mhd = Some(MhdParams::default());
    physics.cleaning = cleaning;
    // c_h: the fast speed of the uniform state, sqrt(gamma P/rho + B^2/rho).
    let b2 = 2.0 * DivbAdvection::B0 * DivbAdvection::B0;
    let fast = (5.0 / 3.0 * 6.0 + b2).sqrt();
    let h = 1.2 * 2.0 / cells as f64;
    let sigma = cleaning.map_or(1.0, |c| c.sigma);
    let tau = h / (sigma * fast);
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    let record = |d: &sph_engine::Diagnostics| {
        let m = d.magnetic.unwrap();
        (
            d.time,
            m.div_b_mean,
            m.energy + d.cleaning.map_or(0.0, |c| c.psi_energy),
            m.div_b_max,
        )
    };
    let mut series = vec![record(&sim.diagnostics())];
    sim.advance_to(taus * tau, |d| series.push(record(d)))
        .unwrap();
    (series, tau)
}

/// The mean error at the first sample at or after time t.
fn at(series: &[(f64, f64, f64, f64)], t: f64) -> f64 {
    series.iter().find(|s| s.0 >= t).map_or(f64::NAN, |s| s.1)
}

#[test]
fn cleaning_removes_the_divergence_on_its_decay_time() {
    let (cleaned, tau) = run(false, 1.0, Some(CleaningParams::default()), 10.0);
    let (plain, _) = run(false, 1.0, None, 10.0);
    let start = cleaned[0].1;
    eprintln!(
        "divb-advection (static, 32^2 x 8), tau = h/(sigma c_h) = {tau:.4}; mean h|div B|/|B| at 0, 1, 2, 5, 10 tau:"
    );
    for (label, series) in [("cleaning", &cleaned), ("resistivity only", &plain)] {
        let values: Vec<String> = [0.0, 1.0, 2.0, 5.0, 10.0]
            .iter()
            .map(|k| {
                format!(
                    "{:.3e} (max {:.3e})",
                    at(series, k * tau),
                    series
                        .iter()
                        .find(|s| s.0 >= k * tau)
                        .map_or(f64::NAN, |s| s.3)
                )
            })
            .collect();
        eprintln!("  {label}: {}", values.join(", "));
    }
    // The peak error (the bump's monopole) decays exponentially on a time of
    // order tau; the mean falls more slowly, as the hyperbolic part first
    // spreads the divergence over the box, and ends well below the
    // uncleaned run's.
    let peak = |t: f64| cleaned.iter().find(|s| s.0 >= t).map_or(f64::NAN, |s| s.3);
    let e_folding = 10.0 / (peak(0.0) / peak(10.0 * tau)).ln();
    eprintln!("  peak error e-folding time: {e_folding:.2} tau");
    assert!(
        (0.5..5.0).contains(&e_folding),
        "e-folding time {e_folding} tau"
    );
    assert!(at(&cleaned, 10.0 * tau) < 0.6 * start);
    assert!(at(&cleaned, 10.0 * tau) < 0.6 * at(&plain, 10.0 * tau));
    // The cleaning removes field energy (the gas barely moves: beta ~ 75).
    let (e0, e1) = (cleaned[0].2, cleaned.last().unwrap().2);
    eprintln!("  E_mag + E_psi {e0:.6e} -> {e1:.6e}");
    assert!(e1 < e0);
}

#[test]
fn cleaning_stays_stable_across_a_density_jump() {
    let (series, tau) = run(true, 4.0, Some(CleaningParams::default()), 10.0);
    let start = series[0].1;
    let end = series.last().unwrap().1;
    let worst = series.iter().map(|s| s.1).fold(0.0, f64::max);
    eprintln!(
        "divb-advection (moving, 4:1 jump): mean h|div B|/|B| {start:.3e} -> {end:.3e} over {:.3} (10 tau), largest {worst:.3e}",
        10.0 * tau
    );
    assert!(end < start && worst < 2.0 * start);
}
