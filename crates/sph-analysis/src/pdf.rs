//! Density PDFs of s = ln(rho/rho0) and the sigma_s - Mach relation.
//!
//! For supersonic isothermal turbulence the volume-weighted PDF of s is close
//! to a lognormal with mean -sigma_s^2/2, and sigma_s^2 = ln(1 + b^2 M^2)
//! with b = 1/3 for solenoidal driving (Price & Federrath 2010; Price,
//! Federrath & Brunt 2011; seed §III.C; `../shared/PHYSICS_REFERENCE.md` §9).
//! SPH particles sample the mass, so the volume-weighted PDF weights each
//! particle by its volume m/rho; the mass-weighted PDF has mean +sigma_s^2/2.
//! A grid's cells all have the same volume, so a deposited density gives the
//! volume-weighted PDF directly.

use crate::AnalysisError;
use ndarray::Array3;

/// What each sample counts for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Weighting {
    /// By volume: m/rho for a particle, 1 for a grid cell.
    #[default]
    Volume,
    /// By mass: m for a particle, rho for a grid cell.
    Mass,
}

impl Weighting {
    /// "volume" or "mass".
    pub fn name(self) -> &'static str {
        match self {
            Self::Volume => "volume",
            Self::Mass => "mass",
        }
    }
}

/// Equal-width bins in s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bins {
    /// Lower edge of the first bin.
    pub min: f64,
    /// Upper edge of the last bin.
    pub max: f64,
    /// Number of bins.
    pub count: usize,
}

impl Default for Bins {
    /// s from -10 to 6 in 0.1 wide bins: Mach 10 turbulence spans s of
    /// about -8 to +5.
    fn default() -> Self {
        Self {
            min: -10.0,
            max: 6.0,
            count: 160,
        }
    }
}

impl Bins {
    fn validate(&self) -> Result<(), AnalysisError> {
        if self.count == 0 || !(self.min.is_finite() && self.max.is_finite() && self.max > self.min)
        {
            return Err(AnalysisError::Parameter(format!(
                "bins [{}, {}] x {} are not a range",
                self.min, self.max, self.count
            )));
        }
        Ok(())
    }

    /// The bin centres.
    pub fn centres(&self) -> Vec<f64> {
        let width = self.width();
        (0..self.count)
            .map(|i| self.min + (i as f64 + 0.5) * width)
            .collect()
    }

    /// The bin width.
    pub fn width(&self) -> f64 {
        (self.max - self.min) / self.count as f64
    }
}

/// A density PDF with the moments of s computed from the samples
/// themselves (not from the histogram).
#[derive(Debug, Clone, PartialEq)]
pub struct DensityPdf {
    /// The bins.
    pub bins: Bins,
    /// Probability density per unit s in each bin (integrates to the
    /// fraction of the weight inside the bins).
    pub pdf: Vec<f64>,
    /// Weighted mean `<s>`.
    pub mean: f64,
    /// Weighted standard deviation sigma_s.
    pub sigma: f64,
    /// The fraction of the weight outside the bins.
    pub outside: f64,
    /// How samples were weighted.
    pub weighting: Weighting,
}

/// The PDF of s = ln(density/rho0) with one weight per sample.
pub fn weighted_pdf(
    density: &[f64],
    weight: &[f64],
    rho0: f64,
    bins: Bins,
    weighting: Weighting,
) -> Result<DensityPdf, AnalysisError> {
    bins.validate()?;
    if density.len() != weight.len() || density.is_empty() {
        return Err(AnalysisError::Parameter(format!(
            "{} densities with {} weights",
            density.len(),
            weight.len()
        )));
    }
    if !(rho0.is_finite() && rho0 > 0.0) {
        return Err(AnalysisError::Parameter(format!(
            "rho0 = {rho0} must be positive"
        )));
    }
    let mut histogram = vec![0.0; bins.count];
    let (mut total, mut sum_s, mut outside) = (0.0, 0.0, 0.0);
    for (a, (&rho, &w)) in density.iter().zip(weight).enumerate() {
        if !(rho.is_finite() && rho > 0.0 && w.is_finite() && w >= 0.0) {
            return Err(AnalysisError::Particle {
                index: a,
                message: format!("density {rho} with weight {w}"),
            });
        }
        let s = (rho / rho0).ln();
        total += w;
        sum_s += w * s;
        let bin = ((s - bins.min) / bins.width()).floor();
        if bin >= 0.0 && (bin as usize) < bins.count {
            histogram[bin as usize] += w;
        } else {
            outside += w;
        }
    }
    let mean = sum_s / total;
    let variance = density
        .iter()
        .zip(weight)
        .map(|(&rho, &w)| w * ((rho / rho0).ln() - mean).powi(2))
        .sum::<f64>()
        / total;
    let norm = 1.0 / (total * bins.width());
    Ok(DensityPdf {
        bins,
        pdf: histogram.into_iter().map(|h| h * norm).collect(),
        mean,
        sigma: variance.sqrt(),
        outside: outside / total,
        weighting,
    })
}

/// The PDF of particle densities, weighted by volume (m/rho) or by mass.
pub fn particle_pdf(
    density: &[f64],
    mass: &[f64],
    rho0: f64,
    weighting: Weighting,
    bins: Bins,
) -> Result<DensityPdf, AnalysisError> {
    if density.len() != mass.len() {
        return Err(AnalysisError::Parameter(format!(
            "{} densities with {} masses",
            density.len(),
            mass.len()
        )));
    }
    let weight: Vec<f64> = match weighting {
        Weighting::Volume => mass.iter().zip(density).map(|(m, rho)| m / rho).collect(),
        Weighting::Mass => mass.to_vec(),
    };
    weighted_pdf(density, &weight, rho0, bins, weighting)
}

/// The PDF of a gridded density (every cell the same volume). Empty cells
/// (rho = 0, no particle's kernel reaches them: deep voids) have s = -inf:
/// they count in `outside` and not in the moments.
pub fn grid_pdf(
    density: &Array3<f64>,
    rho0: f64,
    weighting: Weighting,
    bins: Bins,
) -> Result<DensityPdf, AnalysisError> {
    let values: Vec<f64> = density.iter().copied().filter(|&r| r != 0.0).collect();
    let empty = density.len() - values.len();
    if values.is_empty() {
        return Err(AnalysisError::Parameter("every grid cell is empty".into()));
    }
    let weight = match weighting {
        Weighting::Volume => vec![1.0; values.len()],
        Weighting::Mass => values.clone(),
    };
    let mut pdf = weighted_pdf(&values, &weight, rho0, bins, weighting)?;
    if weighting == Weighting::Volume && empty > 0 {
        let kept = values.len() as f64 / density.len() as f64;
        for p in &mut pdf.pdf {
            *p *= kept;
        }
        pdf.outside = pdf.outside * kept + (1.0 - kept);
    }
    Ok(pdf)
}

/// sigma_s predicted by sigma_s^2 = ln(1 + b^2 M^2).
pub fn predicted_sigma(b: f64, mach: f64) -> f64 {
    (1.0 + b * b * mach * mach).ln().sqrt()
}

/// b from sigma_s^2 = ln(1 + b^2 M^2): b = sqrt(exp(sigma_s^2) - 1) / M.
pub fn fitted_b(sigma: f64, mach: f64) -> f64 {
    (sigma * sigma).exp_m1().sqrt() / mach
}

/// The lognormal PDF of s with standard deviation sigma, centred where the
/// weighting puts it: -sigma^2/2 by volume, +sigma^2/2 by mass.
pub fn lognormal(s: f64, sigma: f64, weighting: Weighting) -> f64 {
    let mean = match weighting {
        Weighting::Volume => -0.5 * sigma * sigma,
        Weighting::Mass => 0.5 * sigma * sigma,
    };
    (-(s - mean).powi(2) / (2.0 * sigma * sigma)).exp()
        / (sigma * (2.0 * std::f64::consts::PI).sqrt())
}

/// The rms Mach number sqrt(sum w |v|^2 / sum w) / c_s with particle
/// weights w (masses for the mass-weighted value PHANTOM reports, m/rho for
/// the volume-weighted one).
pub fn rms_mach(velocity: &[sph_core::Vec3], weight: &[f64], sound_speed: f64) -> f64 {
    let (sum, total) = velocity
        .iter()
        .zip(weight)
        .fold((0.0, 0.0), |(s, t), (v, w)| {
            (s + w * v.length_squared(), t + w)
        });
    (sum / total).sqrt() / sound_speed
}

/// Averages PDFs over snapshots: mean and spread per bin, and the mean of
/// the per-snapshot `<s>` and sigma_s.
#[derive(Debug, Clone, PartialEq)]
pub struct AveragedPdf {
    /// The bins.
    pub bins: Bins,
    /// Mean PDF per bin.
    pub mean: Vec<f64>,
    /// Standard deviation per bin.
    pub spread: Vec<f64>,
    /// Mean over snapshots of `<s>`.
    pub mean_s: f64,
    /// Mean over snapshots of sigma_s.
    pub sigma: f64,
    /// Standard deviation over snapshots of sigma_s.
    pub sigma_spread: f64,
    /// Number of snapshots.
    pub samples: usize,
    /// The weighting of the PDFs.
    pub weighting: Weighting,
}

/// Averages PDFs with the same bins.
pub fn average(pdfs: &[DensityPdf]) -> Result<AveragedPdf, AnalysisError> {
    let first = pdfs
        .first()
        .ok_or_else(|| AnalysisError::Parameter("no PDFs to average".into()))?;
    if pdfs
        .iter()
        .any(|p| p.bins != first.bins || p.weighting != first.weighting)
    {
        return Err(AnalysisError::Parameter(
            "PDFs with different bins or weightings cannot be averaged".into(),
        ));
    }
    let count = pdfs.len() as f64;
    let mean_of = |f: &dyn Fn(&DensityPdf) -> f64| pdfs.iter().map(f).sum::<f64>() / count;
    let mean: Vec<f64> = (0..first.bins.count)
        .map(|i| mean_of(&|p| p.pdf[i]))
        .collect();
    let spread = (0..first.bins.count)
        .map(|i| mean_of(&|p| (p.pdf[i] - mean[i]).powi(2)).sqrt())
        .collect();
    let sigma = mean_of(&|p| p.sigma);
    Ok(AveragedPdf {
        bins: first.bins,
        mean,
        spread,
        mean_s: mean_of(&|p| p.mean),
        sigma,
        sigma_spread: mean_of(&|p| (p.sigma - sigma).powi(2)).sqrt(),
        samples: pdfs.len(),
        weighting: first.weighting,
    })
}
