//! Fourier power spectra of gridded fields (rustfft), shell-averaged, with
//! the Helmholtz split of velocity into solenoidal and compressive parts.
//!
//! Conventions (`../shared/PHYSICS_REFERENCE.md` §9): the coefficients are
//! `f_k = N^-3 sum_x f(x) exp(-2 pi i k.x / L)`, so Parseval reads
//! `mean |f|^2 = sum_k |f_k|^2`. A shell `k` (in units of 2 pi / L) holds the
//! modes with `k - 1/2 <= |k| < k + 1/2`; shell 0 is the mean. The kinetic
//! energy spectrum is `E(k) = 1/2 sum_shell |v_k|^2`, so `sum_k E(k)` is the
//! grid's mean kinetic energy per unit mass, `<|v|^2>/2`. Price & Federrath
//! (2010) find `E(k) ~ k^-1.95` at Mach 10 (seed §III.C), hence the
//! compensated `k^2 E(k)`; the subsonic case is compared with `k^-5/3`.

use crate::AnalysisError;
use ndarray::{Array3, Zip};
use rayon::prelude::*;
use rustfft::num_complex::Complex64;
use rustfft::{FftDirection, FftPlanner};

/// The integer wave number of FFT index `i` on `n` points.
#[inline]
pub fn wave_number(i: usize, n: usize) -> i64 {
    if i <= n / 2 {
        i as i64
    } else {
        i as i64 - n as i64
    }
}

/// FFT along the last (contiguous) axis of a standard-layout array.
fn fft_last_axis(data: &mut Array3<Complex64>, direction: FftDirection) {
    let n = data.shape()[2];
    let fft = FftPlanner::<f64>::new().plan_fft(n, direction);
    let slice = data
        .as_slice_mut()
        .expect("standard layout: made by as_standard_layout");
    slice.par_chunks_mut(n).for_each_init(
        || vec![Complex64::default(); fft.get_inplace_scratch_len()],
        |scratch, lane| fft.process_with_scratch(lane, scratch),
    );
}

/// The 3D discrete Fourier transform (unnormalised, as rustfft): three
/// passes of 1D transforms along the contiguous axis, each followed by a
/// cyclic transpose that brings the next axis last.
pub fn fft3(mut data: Array3<Complex64>, direction: FftDirection) -> Array3<Complex64> {
    for _ in 0..3 {
        if !data.is_standard_layout() {
            data = data.as_standard_layout().into_owned();
        }
        fft_last_axis(&mut data, direction);
        data = data
            .permuted_axes([2, 0, 1])
            .as_standard_layout()
            .into_owned();
    }
    data
}

/// The Fourier coefficients f_k = N^-3 sum f(x) e^(-ik.x) of a real field
/// on a cubic grid.
pub fn fourier_coefficients(field: &Array3<f64>) -> Result<Array3<Complex64>, AnalysisError> {
    let shape = field.shape();
    if shape[0] != shape[1] || shape[1] != shape[2] || shape[0] == 0 {
        return Err(AnalysisError::Parameter(format!(
            "spectra need a cubic grid, got {shape:?}"
        )));
    }
    let scale = 1.0 / field.len() as f64;
    let complex = field.mapv(|v| Complex64::new(v * scale, 0.0));
    Ok(fft3(complex, FftDirection::Forward))
}

/// The real field with Fourier coefficients `coefficients` (the inverse of
/// [`fourier_coefficients`]; the imaginary part is dropped).
pub fn real_field(coefficients: Array3<Complex64>) -> Array3<f64> {
    fft3(coefficients, FftDirection::Inverse).mapv(|c| c.re)
}

/// A shell-summed power spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    /// Shell wave numbers 0, 1, 2, ... in units of 2 pi / L.
    pub k: Vec<f64>,
    /// Power in each shell.
    pub power: Vec<f64>,
    /// Number of Fourier modes in each shell.
    pub modes: Vec<u64>,
}

impl Spectrum {
    fn empty(n: usize) -> Self {
        // The corner of the cube reaches |k| = sqrt(3) n/2.
        let shells = ((3.0f64).sqrt() * (n / 2) as f64).round() as usize + 2;
        Self {
            k: (0..shells).map(|k| k as f64).collect(),
            power: vec![0.0; shells],
            modes: vec![0; shells],
        }
    }

    /// The total power, sum over shells (with shell 0).
    pub fn total(&self) -> f64 {
        self.power.iter().sum()
    }

    /// The shells up to `k_max` (the spherically complete ones end at n/2).
    pub fn truncated(&self, k_max: usize) -> Self {
        let end = (k_max + 1).min(self.k.len());
        Self {
            k: self.k[..end].to_vec(),
            power: self.power[..end].to_vec(),
            modes: self.modes[..end].to_vec(),
        }
    }

    /// The least-squares slope of ln P against ln k over shells
    /// `k_min..=k_max` (a power law P ~ k^slope).
    pub fn slope(&self, k_min: usize, k_max: usize) -> Result<f64, AnalysisError> {
        let points: Vec<(f64, f64)> = (k_min.max(1)..=k_max.min(self.k.len() - 1))
            .filter(|&k| self.power[k] > 0.0)
            .map(|k| (self.k[k].ln(), self.power[k].ln()))
            .collect();
        least_squares_slope(&points).ok_or_else(|| {
            AnalysisError::Parameter(format!(
                "no slope from shells {k_min}..={k_max}: fewer than two with power"
            ))
        })
    }
}

/// The slope of the least-squares line through `points`.
pub fn least_squares_slope(points: &[(f64, f64)]) -> Option<f64> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(sx, sy), (x, y)| (sx + x / n, sy + y / n));
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(sxy, sxx), (x, y)| {
        (sxy + (x - mx) * (y - my), sxx + (x - mx) * (x - mx))
    });
    (sxx > 0.0).then(|| sxy / sxx)
}

/// The shell of each Fourier index, and |k| itself.
fn shell_of(index: [usize; 3], n: usize) -> (usize, [f64; 3]) {
    let k = index.map(|i| wave_number(i, n) as f64);
    let magnitude = (k[0] * k[0] + k[1] * k[1] + k[2] * k[2]).sqrt();
    (magnitude.round() as usize, k)
}

/// Sums `weight(k, coefficients)` over shells; parallel over the first axis
/// with the shell sums of each plane added in plane order (deterministic).
fn shell_sums(
    coefficients: &[Array3<Complex64>],
    weight: impl Fn([f64; 3], &[Complex64]) -> f64 + Sync,
) -> Spectrum {
    let n = coefficients[0].shape()[0];
    let mut spectrum = Spectrum::empty(n);
    let shells = spectrum.k.len();
    let planes: Vec<(Vec<f64>, Vec<u64>)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut power = vec![0.0; shells];
            let mut modes = vec![0u64; shells];
            let mut values = vec![Complex64::default(); coefficients.len()];
            for j in 0..n {
                for l in 0..n {
                    let (shell, k) = shell_of([i, j, l], n);
                    for (value, c) in values.iter_mut().zip(coefficients) {
                        *value = c[[i, j, l]];
                    }
                    power[shell] += weight(k, &values);
                    modes[shell] += 1;
                }
            }
            (power, modes)
        })
        .collect();
    for (power, modes) in planes {
        for s in 0..shells {
            spectrum.power[s] += power[s];
            spectrum.modes[s] += modes[s];
        }
    }
    spectrum
}

/// The power spectrum of a scalar or vector field given component by
/// component: P(k) = sum over the shell and the components of |f_k|^2, so
/// that sum_k P(k) = mean |f|^2.
pub fn power_spectrum(components: &[&Array3<f64>]) -> Result<Spectrum, AnalysisError> {
    if components.is_empty() {
        return Err(AnalysisError::Parameter("no field to transform".into()));
    }
    let coefficients: Vec<Array3<Complex64>> = components
        .iter()
        .map(|c| fourier_coefficients(c))
        .collect::<Result<_, _>>()?;
    Ok(shell_sums(&coefficients, |_, values| {
        values.iter().map(|v| v.norm_sqr()).sum()
    }))
}

/// Kinetic-energy spectra of a velocity field: total, solenoidal
/// (k . v_k = 0) and compressive (v_k parallel to k) parts, each
/// E(k) = 1/2 sum |.|^2 over the shell. Shell 0 (the mean flow) is in
/// `total` only, so total = solenoidal + compressive + mean flow.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocitySpectra {
    /// E(k) of the whole field.
    pub total: Spectrum,
    /// E(k) of the divergence-free part.
    pub solenoidal: Spectrum,
    /// E(k) of the curl-free part.
    pub compressive: Spectrum,
}

impl VelocitySpectra {
    /// The fraction of the fluctuating power that is compressive.
    pub fn compressive_fraction(&self) -> f64 {
        let compressive = self.compressive.total();
        let solenoidal = self.solenoidal.total();
        compressive / (compressive + solenoidal)
    }
}

/// [`VelocitySpectra`] of the gridded velocity components.
pub fn velocity_spectra(velocity: [&Array3<f64>; 3]) -> Result<VelocitySpectra, AnalysisError> {
    let coefficients: Vec<Array3<Complex64>> = velocity
        .iter()
        .map(|c| fourier_coefficients(c))
        .collect::<Result<_, _>>()?;
    let total = shell_sums(&coefficients, |_, v| {
        0.5 * v.iter().map(|c| c.norm_sqr()).sum::<f64>()
    });
    let parallel = |k: [f64; 3], v: &[Complex64]| {
        let k2 = k[0] * k[0] + k[1] * k[1] + k[2] * k[2];
        if k2 == 0.0 {
            return 0.0;
        }
        let projection = (v[0] * k[0] + v[1] * k[1] + v[2] * k[2]) / k2.sqrt();
        0.5 * projection.norm_sqr()
    };
    let compressive = shell_sums(&coefficients, parallel);
    // |k_hat x v_k|^2 directly (not |v_k|^2 minus the parallel part, which
    // leaves round-off of the whole power in a curl-free field).
    let solenoidal = shell_sums(&coefficients, |k, v| {
        let k2 = k[0] * k[0] + k[1] * k[1] + k[2] * k[2];
        if k2 == 0.0 {
            return 0.0;
        }
        let cross = [
            v[2] * k[1] - v[1] * k[2],
            v[0] * k[2] - v[2] * k[0],
            v[1] * k[0] - v[0] * k[1],
        ];
        0.5 * cross.iter().map(|c| c.norm_sqr()).sum::<f64>() / k2
    });
    Ok(VelocitySpectra {
        total,
        solenoidal,
        compressive,
    })
}

/// Mean and standard deviation per shell over several spectra (the time
/// average of the steady state; the spread gives the error bars).
#[derive(Debug, Clone, PartialEq)]
pub struct AveragedSpectrum {
    /// Shell wave numbers.
    pub k: Vec<f64>,
    /// Mean power per shell.
    pub mean: Vec<f64>,
    /// Standard deviation per shell (0 for a single spectrum).
    pub spread: Vec<f64>,
    /// Number of spectra averaged.
    pub samples: usize,
}

/// Averages spectra of equal length.
pub fn average(spectra: &[Spectrum]) -> Result<AveragedSpectrum, AnalysisError> {
    let first = spectra
        .first()
        .ok_or_else(|| AnalysisError::Parameter("no spectra to average".into()))?;
    if spectra.iter().any(|s| s.k.len() != first.k.len()) {
        return Err(AnalysisError::Parameter(
            "spectra of different grids cannot be averaged".into(),
        ));
    }
    let count = spectra.len() as f64;
    let mean: Vec<f64> = (0..first.k.len())
        .map(|s| spectra.iter().map(|p| p.power[s]).sum::<f64>() / count)
        .collect();
    let spread = (0..first.k.len())
        .map(|s| {
            let variance = spectra
                .iter()
                .map(|p| (p.power[s] - mean[s]).powi(2))
                .sum::<f64>()
                / count;
            variance.sqrt()
        })
        .collect();
    Ok(AveragedSpectrum {
        k: first.k.clone(),
        mean,
        spread,
        samples: spectra.len(),
    })
}

/// The mean of a field over the grid, for Parseval checks.
pub fn mean_square(components: &[&Array3<f64>]) -> f64 {
    components
        .iter()
        .map(|c| {
            let mut sum = 0.0;
            Zip::from(*c).for_each(|v| sum += v * v);
            sum / c.len() as f64
        })
        .sum()
}
