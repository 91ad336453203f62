//! SPH smoothing kernels in three dimensions.
//!
//! Every kernel is written as `W(r, h) = C / h^3 * f(q)` with `q = r/h`
//! (`../shared/PHYSICS_REFERENCE.md` §1; Price 2012, Eq. 5 uses `W_ab(h_a)`).
//! A kernel supplies only its shape `f(q)`, `df/dq`, its support radius `R`
//! (in units of h), the 3D normalisation `C` and PHANTOM's default `hfact`;
//! the trait derives `W`, `grad W`, `dW/dr` and `dW/dh` from those.
//!
//! | type | kernel | R | C (3D) | default hfact |
//! |---|---|---|---|---|
//! | [`CubicM4`] | cubic B-spline | 2 | 1/pi | 1.2 |
//! | [`QuarticM5`] | quartic B-spline | 2.5 | 1/(20 pi) | 1.1 |
//! | [`QuinticM6`] | quintic B-spline | 3 | 1/(120 pi) | 1.0 |
//! | [`WendlandC2`] | Wendland C2 | 2 | 21/(16 pi) | 1.3 |
//! | [`WendlandC4`] | Wendland C4 | 2 | 495/(256 pi) | 1.5 |
//! | [`WendlandC6`] | Wendland C6 | 2 | 1365/(512 pi) | 1.6 |
//!
//! The forms, constants and default hfact values are PHANTOM's
//! (`src/main/kernel_*.f90`). Each kernel is a zero-sized type, so generic
//! code monomorphises to straight-line arithmetic; [`KernelChoice`] is the
//! run-time selection read from a scene, turned into a concrete type once by
//! [`with_kernel!`].
//!
//! ```
//! use sph_kernels::{CubicM4, Kernel, KernelChoice, with_kernel};
//!
//! let k = CubicM4;
//! let h = 0.1;
//! // Central value: W(0, h) = C f(0) / h^3 = 1 / (pi h^3).
//! assert!((k.w(0.0, h) - 1.0 / (std::f64::consts::PI * h.powi(3))).abs() < 1e-9);
//! // Compact support.
//! assert_eq!(k.w(2.0 * h, h), 0.0);
//! // dW/dh = -(3 W + q dW/dq) / h.
//! let (r, q) = (0.05, 0.5);
//! let dw_dq = k.dw_dr(r, h) * h;
//! assert!((k.dw_dh(r, h) + (3.0 * k.w(r, h) + q * dw_dq) / h).abs() < 1e-9);
//!
//! // A kernel chosen at run time, dispatched once to a concrete type.
//! let choice: KernelChoice = "wendland-c4".parse().unwrap();
//! let hfact = with_kernel!(choice, |kernel| kernel.default_hfact());
//! assert_eq!(hfact, 1.5);
//! ```

use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

mod shapes;
pub use shapes::{CubicM4, QuarticM5, QuinticM6, WendlandC2, WendlandC4, WendlandC6};

/// The kernel value and its derivatives for one separation, evaluated together.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KernelValues {
    /// W(r, h).
    pub w: f64,
    /// dW/dr (<= 0 for the kernels here); grad W = (dx / r) dW/dr.
    pub dw_dr: f64,
    /// dW/dh at fixed r.
    pub dw_dh: f64,
}

/// A 3D SPH smoothing kernel `W(r,h) = C h^-3 f(r/h)` with compact support `R h`.
///
/// Implementors provide the shape `f` with its derivative and five constants;
/// the provided methods give the dimensional kernel. All methods take `q >= 0`
/// (or `r >= 0`, `h > 0`) and return exactly zero at and beyond the support.
pub trait Kernel: Copy + Default + Send + Sync + fmt::Debug + 'static {
    /// Human-readable name, as in scene files.
    const NAME: &'static str;
    /// Support radius R in units of h.
    const RADIUS: f64;
    /// 3D normalisation C, so that the integral of W over space is 1.
    const NORMALISATION: f64;
    /// PHANTOM's default h = hfact (m/rho)^(1/3) factor for this kernel.
    const DEFAULT_HFACT: f64;
    /// The run-time identifier of this kernel.
    const CHOICE: KernelChoice;

    /// The shape f(q) and its derivative df/dq together (one branch on q);
    /// both zero for q >= R. This is the one function a kernel implements.
    fn shape_and_derivative(&self, q: f64) -> (f64, f64);

    /// Shape f(q); zero for q >= R.
    #[inline]
    fn shape(&self, q: f64) -> f64 {
        self.shape_and_derivative(q).0
    }

    /// df/dq; zero for q >= R.
    #[inline]
    fn shape_derivative(&self, q: f64) -> f64 {
        self.shape_and_derivative(q).1
    }

    /// Support radius R in units of h (the value of [`Kernel::RADIUS`]).
    #[inline]
    fn radius(&self) -> f64 {
        Self::RADIUS
    }

    /// Default hfact (the value of [`Kernel::DEFAULT_HFACT`]).
    #[inline]
    fn default_hfact(&self) -> f64 {
        Self::DEFAULT_HFACT
    }

    /// Support radius in length units, R h.
    #[inline]
    fn support(&self, h: f64) -> f64 {
        Self::RADIUS * h
    }

    /// The dimensionless h-derivative shape -(3 f + q df/dq), so that
    /// dW/dh = C h^-4 times this. At q = 0 it is PHANTOM's `gradh0 = -3 f(0)`.
    #[inline]
    fn shape_dh(&self, q: f64) -> f64 {
        let (f, df) = self.shape_and_derivative(q);
        -(3.0 * f + q * df)
    }

    /// W(r, h).
    #[inline]
    fn w(&self, r: f64, h: f64) -> f64 {
        let h_inv = 1.0 / h;
        Self::NORMALISATION * h_inv * h_inv * h_inv * self.shape(r * h_inv)
    }

    /// dW/dr at fixed h.
    #[inline]
    fn dw_dr(&self, r: f64, h: f64) -> f64 {
        let h_inv = 1.0 / h;
        let h_inv2 = h_inv * h_inv;
        Self::NORMALISATION * h_inv2 * h_inv2 * self.shape_derivative(r * h_inv)
    }

    /// grad_a W(|dx|, h) for the separation `dx = x_a - x_b` of length `r`;
    /// zero at r = 0.
    #[inline]
    fn grad_w(&self, dx: DVec3, r: f64, h: f64) -> DVec3 {
        if r > 0.0 {
            dx * (self.dw_dr(r, h) / r)
        } else {
            DVec3::ZERO
        }
    }

    /// dW/dh at fixed r: -(3 W + q dW/dq) / h.
    #[inline]
    fn dw_dh(&self, r: f64, h: f64) -> f64 {
        let h_inv = 1.0 / h;
        let h_inv2 = h_inv * h_inv;
        Self::NORMALISATION * h_inv2 * h_inv2 * self.shape_dh(r * h_inv)
    }

    /// W, dW/dr and dW/dh in one evaluation.
    #[inline]
    fn evaluate(&self, r: f64, h: f64) -> KernelValues {
        let h_inv = 1.0 / h;
        let q = r * h_inv;
        let (f, df) = self.shape_and_derivative(q);
        let c3 = Self::NORMALISATION * h_inv * h_inv * h_inv;
        let c4 = c3 * h_inv;
        KernelValues {
            w: c3 * f,
            dw_dr: c4 * df,
            dw_dh: -c4 * (3.0 * f + q * df),
        }
    }

    /// Nominal neighbour number (4 pi / 3) (R hfact)^3 in 3D.
    #[inline]
    fn nominal_neighbours(&self, hfact: f64) -> f64 {
        4.0 / 3.0 * PI * (Self::RADIUS * hfact).powi(3)
    }
}

/// Run-time kernel selection, as written in scene files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum KernelChoice {
    /// Cubic B-spline, M4.
    #[default]
    #[serde(rename = "cubic", alias = "m4")]
    CubicM4,
    /// Quartic B-spline, M5.
    #[serde(rename = "quartic", alias = "m5")]
    QuarticM5,
    /// Quintic B-spline, M6.
    #[serde(rename = "quintic", alias = "m6")]
    QuinticM6,
    /// Wendland C2.
    #[serde(rename = "wendland-c2")]
    WendlandC2,
    /// Wendland C4.
    #[serde(rename = "wendland-c4")]
    WendlandC4,
    /// Wendland C6.
    #[serde(rename = "wendland-c6")]
    WendlandC6,
}

/// Turn a [`KernelChoice`] into a concrete zero-sized kernel bound to a name,
/// then evaluate an expression with it. The expression is monomorphised once
/// per kernel, so hot loops inside it see a concrete type.
///
/// ```
/// use sph_kernels::{Kernel, KernelChoice, with_kernel};
/// let radius = with_kernel!(KernelChoice::QuinticM6, |k| k.support(1.0));
/// assert_eq!(radius, 3.0);
/// ```
#[macro_export]
macro_rules! with_kernel {
    ($choice:expr, |$k:ident| $body:expr) => {
        match $choice {
            $crate::KernelChoice::CubicM4 => {
                let $k = $crate::CubicM4;
                $body
            }
            $crate::KernelChoice::QuarticM5 => {
                let $k = $crate::QuarticM5;
                $body
            }
            $crate::KernelChoice::QuinticM6 => {
                let $k = $crate::QuinticM6;
                $body
            }
            $crate::KernelChoice::WendlandC2 => {
                let $k = $crate::WendlandC2;
                $body
            }
            $crate::KernelChoice::WendlandC4 => {
                let $k = $crate::WendlandC4;
                $body
            }
            $crate::KernelChoice::WendlandC6 => {
                let $k = $crate::WendlandC6;
                $body
            }
        }
    };
}

impl KernelChoice {
    /// All six kernels.
    pub const ALL: [KernelChoice; 6] = [
        KernelChoice::CubicM4,
        KernelChoice::QuarticM5,
        KernelChoice::QuinticM6,
        KernelChoice::WendlandC2,
        KernelChoice::WendlandC4,
        KernelChoice::WendlandC6,
    ];

    /// Name used in scene files.
    pub fn name(self) -> &'static str {
        with_kernel!(self, |k| kernel_name(k))
    }

    /// Support radius R in units of h.
    pub fn radius(self) -> f64 {
        with_kernel!(self, |k| k.radius())
    }

    /// PHANTOM's default hfact.
    pub fn default_hfact(self) -> f64 {
        with_kernel!(self, |k| k.default_hfact())
    }

    /// W(r, h), dispatched at run time (for set-up and analysis, not hot loops).
    pub fn w(self, r: f64, h: f64) -> f64 {
        with_kernel!(self, |k| k.w(r, h))
    }

    /// W, dW/dr and dW/dh, dispatched at run time.
    pub fn evaluate(self, r: f64, h: f64) -> KernelValues {
        with_kernel!(self, |k| k.evaluate(r, h))
    }
}

fn kernel_name<K: Kernel>(_: K) -> &'static str {
    K::NAME
}

impl fmt::Display for KernelChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown kernel name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownKernel(pub String);

impl fmt::Display for UnknownKernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<_> = KernelChoice::ALL.iter().map(|k| k.name()).collect();
        write!(
            f,
            "unknown kernel `{}`; expected one of: {}",
            self.0,
            names.join(", ")
        )
    }
}

impl std::error::Error for UnknownKernel {}

impl FromStr for KernelChoice {
    type Err = UnknownKernel;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let lower = s.to_ascii_lowercase();
        let aliases = [
            ("m4", Self::CubicM4),
            ("m5", Self::QuarticM5),
            ("m6", Self::QuinticM6),
        ];
        KernelChoice::ALL
            .iter()
            .copied()
            .find(|k| k.name() == lower)
            .or_else(|| aliases.iter().find(|(a, _)| *a == lower).map(|(_, k)| *k))
            .ok_or_else(|| UnknownKernel(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for k in KernelChoice::ALL {
            assert_eq!(k.name().parse::<KernelChoice>().unwrap(), k);
            assert_eq!(with_kernel!(k, |kernel| kernel_choice(kernel)), k);
        }
        assert_eq!(
            "M6".parse::<KernelChoice>().unwrap(),
            KernelChoice::QuinticM6
        );
        let err = "gaussian".parse::<KernelChoice>().unwrap_err().to_string();
        assert!(
            err.contains("gaussian") && err.contains("wendland-c6"),
            "{err}"
        );
    }

    fn kernel_choice<K: Kernel>(_: K) -> KernelChoice {
        K::CHOICE
    }

    #[test]
    fn phantom_defaults() {
        let expect = [1.2, 1.1, 1.0, 1.3, 1.5, 1.6];
        for (k, h) in KernelChoice::ALL.iter().zip(expect) {
            assert_eq!(k.default_hfact(), h, "{k}");
        }
    }
}
