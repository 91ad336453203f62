//! Property tests of the six kernels (issue: foundation; PHYSICS_REFERENCE.md §1).

use glam::DVec3;
use proptest::prelude::*;
use sph_kernels::{Kernel, KernelChoice, with_kernel};
use std::f64::consts::PI;

/// Gauss-Legendre nodes and weights on [-1, 1] (Newton iteration on P_n).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let step = p1 / dp;
                x -= step;
                if step.abs() < 1e-16 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// Integral of 4 pi r^2 W(r, h) over [0, R h]: 8-point Gauss-Legendre on 600
/// panels whose edges include the B-splines' breakpoints (multiples of h/2),
/// so every panel integrates a polynomial of degree <= 15 exactly.
fn normalisation_integral<K: Kernel>(k: K, h: f64) -> f64 {
    let nodes = gauss_legendre(8);
    let panels = 600;
    let width = k.support(h) / panels as f64;
    let mut sum = 0.0;
    for p in 0..panels {
        let mid = (p as f64 + 0.5) * width;
        for &(x, w) in &nodes {
            let r = mid + 0.5 * width * x;
            sum += 0.5 * width * w * 4.0 * PI * r * r * k.w(r, h);
        }
    }
    sum
}

fn check_normalisation<K: Kernel>(k: K, h: f64) -> Result<(), TestCaseError> {
    let integral = normalisation_integral(k, h);
    prop_assert!(
        (integral - 1.0).abs() < 1e-10,
        "{}: integral {integral}",
        K::NAME
    );
    Ok(())
}

/// A natural scale for df/dq: f(0) / R.
fn derivative_scale<K: Kernel>(k: K) -> f64 {
    k.shape(0.0) / K::RADIUS
}

fn check_derivative<K: Kernel>(k: K, q_frac: f64) -> Result<(), TestCaseError> {
    let q = q_frac * K::RADIUS;
    let eps = 1e-5;
    let fd = (k.shape(q + eps) - k.shape((q - eps).max(0.0))) / (q + eps - (q - eps).max(0.0));
    let df = k.shape_derivative(q);
    let tol = 1e-6 * df.abs().max(derivative_scale(k));
    // At q < eps the one-sided difference is only first-order: compare with df at its midpoint.
    let df_ref = if q < eps {
        k.shape_derivative(0.5 * (q + eps))
    } else {
        df
    };
    prop_assert!(
        (fd - df_ref).abs() < tol,
        "{} q={q}: fd {fd} vs df/dq {df_ref}",
        K::NAME
    );
    Ok(())
}

fn check_compact_support<K: Kernel>(k: K, beyond: f64, h: f64) -> Result<(), TestCaseError> {
    let q = K::RADIUS + beyond;
    prop_assert_eq!(k.shape(q), 0.0);
    prop_assert_eq!(k.shape_derivative(q), 0.0);
    // Dimensional forms: exactly zero once r/h is past R by more than round-off.
    let r = q * h * (1.0 + 1e-14);
    prop_assert_eq!(k.w(r, h), 0.0);
    prop_assert_eq!(k.dw_dr(r, h), 0.0);
    prop_assert_eq!(k.dw_dh(r, h), 0.0);
    prop_assert_eq!(k.grad_w(DVec3::new(r, 0.0, 0.0), r, h), DVec3::ZERO);
    // At r = R h itself, r/h may round to just below R: W is then zero to
    // round-off (the kernels are continuous, f ~ (R - q)^n there).
    let at = K::RADIUS * h;
    prop_assert!(k.w(at, h).abs() <= 1e-30 * k.w(0.0, h));
    prop_assert!(k.dw_dr(at, h).abs() <= 1e-20 * k.w(0.0, h) / h);
    Ok(())
}

fn check_h_derivative<K: Kernel>(k: K, q_frac: f64, h: f64) -> Result<(), TestCaseError> {
    let q = q_frac * K::RADIUS;
    let r = q * h;
    let v = k.evaluate(r, h);
    // dW/dh = -(3 W + q dW/dq) / h with dW/dq = h dW/dr.
    let identity = -(3.0 * v.w + q * h * v.dw_dr) / h;
    let scale = k.w(0.0, h) / h;
    prop_assert!((v.dw_dh - identity).abs() <= 1e-12 * scale, "{}", K::NAME);
    // An independent check: central difference in h at fixed r.
    let dh = 1e-6 * h;
    let fd = (k.w(r, h + dh) - k.w(r, h - dh)) / (2.0 * dh);
    prop_assert!(
        (fd - v.dw_dh).abs() <= 1e-6 * scale,
        "{}: fd {fd} vs {}",
        K::NAME,
        v.dw_dh
    );
    // evaluate() agrees with the separate functions.
    prop_assert!((v.w - k.w(r, h)).abs() <= 1e-14 * k.w(0.0, h));
    prop_assert!((v.dw_dr - k.dw_dr(r, h)).abs() <= 1e-14 * scale);
    prop_assert!((v.dw_dh - k.dw_dh(r, h)).abs() <= 1e-14 * scale);
    Ok(())
}

fn check_gradient<K: Kernel>(k: K, dir: [f64; 3], q_frac: f64) -> Result<(), TestCaseError> {
    let d = DVec3::from_array(dir);
    prop_assume!(d.length() > 1e-3);
    let h = 0.7;
    let dx = d.normalize() * q_frac * K::RADIUS * h;
    let g = k.grad_w(dx, dx.length(), h);
    let eps = 1e-6;
    for i in 0..3 {
        let mut e = DVec3::ZERO;
        e[i] = eps;
        let fd = (k.w((dx + e).length(), h) - k.w((dx - e).length(), h)) / (2.0 * eps);
        prop_assert!(
            (fd - g[i]).abs() <= 1e-6 * k.w(0.0, h) / h,
            "{} axis {i}",
            K::NAME
        );
    }
    // Positive, non-increasing.
    prop_assert!(k.w(dx.length(), h) >= 0.0);
    prop_assert!(k.dw_dr(dx.length(), h) <= 0.0);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn normalised_to_unity(which in 0usize..6, h in 1e-3f64..1e3) {
        with_kernel!(KernelChoice::ALL[which], |k| check_normalisation(k, h))?;
    }

    #[test]
    fn derivative_matches_finite_difference(which in 0usize..6, q in 0.0f64..1.05) {
        with_kernel!(KernelChoice::ALL[which], |k| check_derivative(k, q))?;
    }

    #[test]
    fn vanishes_at_and_beyond_support(which in 0usize..6, beyond in 0.0f64..10.0, h in 1e-3f64..1e3) {
        with_kernel!(KernelChoice::ALL[which], |k| check_compact_support(k, beyond, h))?;
    }

    #[test]
    fn h_derivative_identity(which in 0usize..6, q in 0.0f64..1.0, h in 1e-2f64..1e2) {
        with_kernel!(KernelChoice::ALL[which], |k| check_h_derivative(k, q, h))?;
    }

    #[test]
    fn gradient_matches_finite_difference(
        which in 0usize..6,
        dir in prop::array::uniform3(-1.0f64..1.0),
        q in 0.01f64..0.99,
    ) {
        with_kernel!(KernelChoice::ALL[which], |k| check_gradient(k, dir, q))?;
    }
}

/// W(0) = C f(0) / h^3 with the f(0) of PHYSICS_REFERENCE.md §1, and
/// PHANTOM's identity gradh0 = -3 W(0) (its test_kernel.f90).
#[test]
fn central_values() {
    let f0 = [1.0, 115.0 / 8.0, 66.0, 1.0, 1.0, 1.0];
    let norm = [
        1.0 / PI,
        1.0 / (20.0 * PI),
        1.0 / (120.0 * PI),
        21.0 / (16.0 * PI),
        495.0 / (256.0 * PI),
        1365.0 / (512.0 * PI),
    ];
    let radius = [2.0, 2.5, 3.0, 2.0, 2.0, 2.0];
    for (i, choice) in KernelChoice::ALL.into_iter().enumerate() {
        with_kernel!(choice, |k| {
            assert_eq!(k.shape(0.0), f0[i], "{choice}");
            assert_eq!(k.shape_dh(0.0), -3.0 * k.shape(0.0), "{choice}");
            assert_eq!(k.radius(), radius[i], "{choice}");
            let h: f64 = 0.37;
            let w0 = norm[i] * f0[i] / h.powi(3);
            assert!((k.w(0.0, h) - w0).abs() < 1e-14 * w0, "{choice}");
            assert!((k.dw_dh(0.0, h) + 3.0 * w0 / h).abs() < 1e-14 * w0 / h);
            assert_eq!(k.shape_derivative(0.0), 0.0);
        });
    }
}
