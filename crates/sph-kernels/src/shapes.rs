//! The six kernel shapes. Forms and constants: PHANTOM `src/main/kernel_*.f90`
//! (PHYSICS_REFERENCE.md §1); the Wendland functions are Wendland (1995) in
//! the 2D/3D form with support 2h, as in Dehnen & Aly (2012).

use crate::{Kernel, KernelChoice};
use std::f64::consts::PI;

/// Cubic B-spline M4 (Monaghan & Lattanzio 1985): support 2h.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CubicM4;

impl Kernel for CubicM4 {
    const NAME: &'static str = "cubic";
    const RADIUS: f64 = 2.0;
    const NORMALISATION: f64 = 1.0 / PI;
    const DEFAULT_HFACT: f64 = 1.2;
    const CHOICE: KernelChoice = KernelChoice::CubicM4;

    #[inline]
    fn shape_and_derivative(&self, q: f64) -> (f64, f64) {
        if q < 1.0 {
            let q2 = q * q;
            (1.0 - 1.5 * q2 + 0.75 * q2 * q, q * (-3.0 + 2.25 * q))
        } else if q < 2.0 {
            let t = 2.0 - q;
            (0.25 * t * t * t, -0.75 * t * t)
        } else {
            (0.0, 0.0)
        }
    }
}

/// Quartic B-spline M5: support 2.5h.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QuarticM5;

impl Kernel for QuarticM5 {
    const NAME: &'static str = "quartic";
    const RADIUS: f64 = 2.5;
    const NORMALISATION: f64 = 1.0 / (20.0 * PI);
    const DEFAULT_HFACT: f64 = 1.1;
    const CHOICE: KernelChoice = KernelChoice::QuarticM5;

    #[inline]
    fn shape_and_derivative(&self, q: f64) -> (f64, f64) {
        if q >= 2.5 {
            return (0.0, 0.0);
        }
        let t1 = 2.5 - q;
        let mut f = t1 * t1 * t1 * t1;
        let mut df = -4.0 * t1 * t1 * t1;
        if q < 1.5 {
            let t2 = 1.5 - q;
            f -= 5.0 * t2 * t2 * t2 * t2;
            df += 20.0 * t2 * t2 * t2;
            if q < 0.5 {
                let t3 = 0.5 - q;
                f += 10.0 * t3 * t3 * t3 * t3;
                df -= 40.0 * t3 * t3 * t3;
            }
        }
        (f, df)
    }
}

/// Quintic B-spline M6: support 3h.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QuinticM6;

impl Kernel for QuinticM6 {
    const NAME: &'static str = "quintic";
    const RADIUS: f64 = 3.0;
    const NORMALISATION: f64 = 1.0 / (120.0 * PI);
    const DEFAULT_HFACT: f64 = 1.0;
    const CHOICE: KernelChoice = KernelChoice::QuinticM6;

    #[inline]
    fn shape_and_derivative(&self, q: f64) -> (f64, f64) {
        if q >= 3.0 {
            return (0.0, 0.0);
        }
        let t1 = 3.0 - q;
        let t1_4 = t1 * t1 * t1 * t1;
        let mut f = t1_4 * t1;
        let mut df = -5.0 * t1_4;
        if q < 2.0 {
            let t2 = 2.0 - q;
            let t2_4 = t2 * t2 * t2 * t2;
            f -= 6.0 * t2_4 * t2;
            df += 30.0 * t2_4;
            if q < 1.0 {
                let t3 = 1.0 - q;
                let t3_4 = t3 * t3 * t3 * t3;
                f += 15.0 * t3_4 * t3;
                df -= 75.0 * t3_4;
            }
        }
        (f, df)
    }
}

/// Wendland C2, f = (1 - q/2)^4 (2q + 1): support 2h.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WendlandC2;

impl Kernel for WendlandC2 {
    const NAME: &'static str = "wendland-c2";
    const RADIUS: f64 = 2.0;
    const NORMALISATION: f64 = 21.0 / (16.0 * PI);
    const DEFAULT_HFACT: f64 = 1.3;
    const CHOICE: KernelChoice = KernelChoice::WendlandC2;

    #[inline]
    fn shape_and_derivative(&self, q: f64) -> (f64, f64) {
        if q >= 2.0 {
            return (0.0, 0.0);
        }
        let t = 1.0 - 0.5 * q;
        let t3 = t * t * t;
        // df/dq = -5 q t^3.
        (t3 * t * (2.0 * q + 1.0), -5.0 * q * t3)
    }
}

/// Wendland C4, f = (1 - q/2)^6 (35 q^2/12 + 3 q + 1): support 2h.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WendlandC4;

impl Kernel for WendlandC4 {
    const NAME: &'static str = "wendland-c4";
    const RADIUS: f64 = 2.0;
    const NORMALISATION: f64 = 495.0 / (256.0 * PI);
    const DEFAULT_HFACT: f64 = 1.5;
    const CHOICE: KernelChoice = KernelChoice::WendlandC4;

    #[inline]
    fn shape_and_derivative(&self, q: f64) -> (f64, f64) {
        if q >= 2.0 {
            return (0.0, 0.0);
        }
        let t = 1.0 - 0.5 * q;
        let t2 = t * t;
        let t5 = t2 * t2 * t;
        let poly = (35.0 / 12.0 * q + 3.0) * q + 1.0;
        // df/dq = -(14/3) q (1 + 5q/2) t^5.
        (t5 * t * poly, -(14.0 / 3.0) * q * (1.0 + 2.5 * q) * t5)
    }
}

/// Wendland C6, f = (1 - q/2)^8 (4 q^3 + 25 q^2/4 + 4 q + 1): support 2h.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WendlandC6;

impl Kernel for WendlandC6 {
    const NAME: &'static str = "wendland-c6";
    const RADIUS: f64 = 2.0;
    const NORMALISATION: f64 = 1365.0 / (512.0 * PI);
    const DEFAULT_HFACT: f64 = 1.6;
    const CHOICE: KernelChoice = KernelChoice::WendlandC6;

    #[inline]
    fn shape_and_derivative(&self, q: f64) -> (f64, f64) {
        if q >= 2.0 {
            return (0.0, 0.0);
        }
        let t = 1.0 - 0.5 * q;
        let t2 = t * t;
        let t4 = t2 * t2;
        let t7 = t4 * t2 * t;
        let poly = ((4.0 * q + 6.25) * q + 4.0) * q + 1.0;
        // df/dq = -(11/2) q (4 q^2 + 7q/2 + 1) t^7.
        (t7 * t * poly, -5.5 * q * ((4.0 * q + 3.5) * q + 1.0) * t7)
    }
}
