//! The driving against its definition: divergence- or curl-free fields, all
//! power in the driven shells, the OU variance and autocorrelation time, the
//! same sequence for the same seed, restarts that continue it exactly, and
//! no net momentum (issue "turbulence", must-show list).

use ndarray::Array3;
use sph_analysis::spectrum::{power_spectrum, velocity_spectra};
use sph_core::Vec3;
use sph_driving::{Driving, DrivingParams};

const BOX_MIN: Vec3 = Vec3::splat(-0.5);

/// The field sampled at the nodes of an n^3 grid over the box.
fn sampled(driving: &Driving, n: usize) -> [Array3<f64>; 3] {
    let at = |i: usize, j: usize, l: usize| {
        driving.acceleration(BOX_MIN + Vec3::new(i as f64, j as f64, l as f64) / n as f64)
    };
    [0, 1, 2].map(|d| Array3::from_shape_fn((n, n, n), |(i, j, l)| at(i, j, l)[d]))
}

#[test]
fn solenoidal_and_compressive_driving_are_pure() {
    for zeta in [1.0, 0.0] {
        let params = DrivingParams {
            solenoidal_weight: zeta,
            ..DrivingParams::default()
        };
        let mut driving = Driving::new(params, BOX_MIN, Vec3::ONE).unwrap();
        driving.advance_to(0.37);
        let field = sampled(&driving, 16);
        let spectra = velocity_spectra([&field[0], &field[1], &field[2]]).unwrap();
        let (compressive, solenoidal) = (spectra.compressive.total(), spectra.solenoidal.total());
        // The amplitude ratio |div| / |curl| (or the reverse) on the grid.
        let impurity = if zeta == 1.0 {
            compressive / solenoidal
        } else {
            solenoidal / compressive
        };
        eprintln!(
            "zeta = {zeta}: power ratio of the unwanted part {impurity:.2e} (amplitude {:.2e})",
            impurity.sqrt()
        );
        assert!(impurity.sqrt() < 1e-10);
        // All the power in the driven shells 1 <= |k| L/2pi <= 3.
        let total = power_spectrum(&[&field[0], &field[1], &field[2]]).unwrap();
        let outside: f64 = total.power[0] + total.power[4..].iter().sum::<f64>();
        eprintln!(
            "zeta = {zeta}: fraction of the power outside shells 1-3: {:.2e}",
            outside / total.total()
        );
        assert!(outside < 1e-20 * total.total());
    }
}

#[test]
fn the_rms_force_does_not_depend_on_zeta() {
    // The same OU amplitudes (same seed) projected three ways: the mean
    // square force over many updates agrees within the sampling noise.
    let rms = |zeta: f64| {
        let params = DrivingParams {
            solenoidal_weight: zeta,
            ..DrivingParams::default()
        };
        let mut driving = Driving::new(params, BOX_MIN, Vec3::ONE).unwrap();
        let mut sum = 0.0;
        let samples = 400;
        for s in 0..samples {
            driving.advance_to((s as f64 + 1.0) * 0.05);
            let field = sampled(&driving, 8);
            sum += field
                .iter()
                .map(|f| f.iter().map(|v| v * v).sum::<f64>())
                .sum::<f64>()
                / 512.0;
        }
        (sum / samples as f64).sqrt()
    };
    let (solenoidal, mixed, compressive) = (rms(1.0), rms(0.5), rms(0.0));
    eprintln!("rms force: zeta 1 {solenoidal:.3}, 0.5 {mixed:.3}, 0 {compressive:.3}");
    for other in [mixed, compressive] {
        assert!((other / solenoidal - 1.0).abs() < 0.1);
    }
}

#[test]
fn the_ou_process_has_the_right_variance_and_correlation_time() {
    let params = DrivingParams::default();
    let mut driving = Driving::new(params, BOX_MIN, Vec3::ONE).unwrap();
    let sigma2 = params.energy / params.decay_time;
    let steps = 20_000;
    let (mut sum2, mut lag, mut count) = (0.0, 0.0, 0.0);
    let mut previous: Vec<[f64; 6]> = driving.amplitudes().to_vec();
    for step in 1..=steps {
        driving.advance_to(step as f64 * params.update_interval);
        for (now, before) in driving.amplitudes().iter().zip(&previous) {
            for c in 0..6 {
                sum2 += now[c] * now[c];
                lag += now[c] * before[c];
                count += 1.0;
            }
        }
        previous = driving.amplitudes().to_vec();
    }
    let variance = sum2 / count;
    let correlation = lag / sum2;
    let measured_t = -params.update_interval / correlation.ln();
    eprintln!(
        "OU: variance {variance:.3} (expected {sigma2:.3}), correlation time {measured_t:.5} (expected {}), {} modes",
        params.decay_time,
        driving.modes().len()
    );
    assert!((variance / sigma2 - 1.0).abs() < 0.05);
    assert!((measured_t / params.decay_time - 1.0).abs() < 0.05);
}

#[test]
fn the_sequence_is_fixed_by_the_seed_and_a_restart_continues_it() {
    let params = DrivingParams::default();
    let run = |seed: u64| {
        let mut d = Driving::new(DrivingParams { seed, ..params }, BOX_MIN, Vec3::ONE).unwrap();
        d.advance_to(0.3);
        d.amplitudes().to_vec()
    };
    assert_eq!(run(1), run(1));
    assert_ne!(run(1), run(2));
    // A run to 0.25 then continued to 0.6, against a restart at 0.25.
    let mut straight = Driving::new(params, BOX_MIN, Vec3::ONE).unwrap();
    straight.advance_to(0.25);
    let mut restarted = Driving::at_time(params, BOX_MIN, Vec3::ONE, 0.25).unwrap();
    straight.advance_to(0.6);
    restarted.advance_to(0.6);
    assert_eq!(straight.amplitudes(), restarted.amplitudes());
    let x = Vec3::new(0.1, -0.2, 0.3);
    assert_eq!(straight.acceleration(x), restarted.acceleration(x));
    // The first numbers of seed 1, as a regression anchor for portability.
    let first = Driving::new(params, BOX_MIN, Vec3::ONE)
        .unwrap()
        .amplitudes()[0][0];
    eprintln!("seed 1, first amplitude: {first:.17e}");
}

#[test]
fn the_driving_injects_no_net_momentum() {
    let driving = Driving::at_time(DrivingParams::default(), BOX_MIN, Vec3::ONE, 0.2).unwrap();
    let mut rng = sph_core::rng::Xoshiro256StarStar::seed_from_u64(3);
    let positions: Vec<Vec3> = (0..5000)
        .map(|_| {
            Vec3::new(
                rng.uniform(-0.5, 0.5),
                rng.uniform(-0.5, 0.5),
                rng.uniform(-0.5, 0.5),
            )
        })
        .collect();
    let mass: Vec<f64> = (0..5000).map(|_| rng.uniform(0.5, 2.0)).collect();
    let a = driving.accelerations(&positions, &mass);
    let momentum: Vec3 = a.iter().zip(&mass).map(|(a, m)| *a * *m).sum();
    let scale: f64 = a.iter().zip(&mass).map(|(a, m)| a.length() * m).sum();
    eprintln!(
        "net driving force / sum m|a| = {:.2e}",
        momentum.length() / scale
    );
    assert!(momentum.length() < 1e-14 * scale);
}

#[test]
fn impossible_parameters_name_the_key() {
    let bad = DrivingParams {
        solenoidal_weight: 1.5,
        ..DrivingParams::default()
    };
    let err = Driving::new(bad, BOX_MIN, Vec3::ONE).unwrap_err();
    assert!(err.to_string().contains("solenoidal_weight"), "{err}");
    let bad = DrivingParams {
        decay_time: 0.0,
        ..DrivingParams::default()
    };
    assert!(
        Driving::new(bad, BOX_MIN, Vec3::ONE)
            .unwrap_err()
            .to_string()
            .contains("decay_time")
    );
}
