//! Analysis of SPH snapshots: what turns a turbulence run into the seed
//! paper's Figs. 2-4 (Price 2012 §III.C-D; `../shared/PHYSICS_REFERENCE.md`
//! §§9-10).
//!
//! * [`grid`]: deposition of particle quantities onto a uniform (periodic)
//!   grid with the SPH kernel, mass-conserving to round-off, parallel and
//!   deterministic;
//! * [`spectrum`]: power spectra (rustfft), the solenoidal/compressive
//!   split, time averages, power-law slopes;
//! * [`pdf`]: density PDFs of s = ln(rho/rho0), volume- and mass-weighted,
//!   and the b of sigma_s^2 = ln(1 + b^2 M^2);
//! * [`divergence`]: statistics of h|div B|/|B|;
//! * [`map`]: column-density projections and slices with the SPH kernel;
//! * [`outflow`]: the bipolar outflow of a collapsing core (speeds, mass,
//!   momentum and opening angle above and below the disc);
//! * [`plot`]: PNG maps with a colour bar and line plots (plotters with an
//!   embedded DejaVu Sans font, so nothing is needed from the system).
//!
//! The crate reads plain slices ([`grid::ParticleView`]), never the
//! engine: it analyses a phantom-rs snapshot, a PHANTOM dump or anyone's
//! particles.
//!
//! ```
//! use sph_analysis::grid::{deposit, GridSpec, Normalisation, ParticleView};
//! use sph_analysis::spectrum::velocity_spectra;
//! use sph_core::Vec3;
//! use sph_kernels::CubicM4;
//!
//! // A 16^3 lattice moving with v = sin(2 pi x) y-hat: a pure shear wave.
//! let n = 16;
//! let dx = 1.0 / n as f64;
//! let position: Vec<Vec3> = (0..n * n * n)
//!     .map(|i| Vec3::new((i / (n * n)) as f64 + 0.5, ((i / n) % n) as f64 + 0.5, (i % n) as f64 + 0.5) * dx)
//!     .collect();
//! let vy: Vec<f64> = position.iter().map(|x| (2.0 * std::f64::consts::PI * x.x).sin()).collect();
//! let zero = vec![0.0; vy.len()];
//! let mass = vec![dx.powi(3); vy.len()];
//! let (h, rho) = (vec![1.2 * dx; vy.len()], vec![1.0; vy.len()]);
//! let particles = ParticleView { position: &position, mass: &mass, smoothing_length: &h, density: &rho };
//! let grid = GridSpec::periodic_cube(Vec3::ZERO, 1.0, n).unwrap();
//! let out = deposit(CubicM4, &particles, &grid, &[&zero, &vy, &zero], Normalisation::Shepard).unwrap();
//! let spectra = velocity_spectra([&out.fields[0], &out.fields[1], &out.fields[2]]).unwrap();
//! // All of the power is in shell k = 1, and it is solenoidal.
//! assert!(spectra.total.power[1] > 0.999 * spectra.total.total());
//! assert!(spectra.compressive_fraction() < 1e-12);
//! ```

pub mod divergence;
pub mod grid;
pub mod map;
pub mod outflow;
pub mod pdf;
pub mod plot;
pub mod spectrum;

/// Why an analysis could not be made.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// An impossible parameter or mismatched inputs.
    #[error("{0}")]
    Parameter(String),
    /// A particle with a value that cannot be analysed.
    #[error("particle {index}: {message}")]
    Particle {
        /// Its index in the input arrays.
        index: usize,
        /// What is wrong with it.
        message: String,
    },
    /// A plot could not be drawn or encoded.
    #[error("plot: {0}")]
    Plot(String),
}
