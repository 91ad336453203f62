//! Statistics of the divergence error h|div B|/|B| (Price 2012 §II.E; the
//! measure PHANTOM logs and aborts on, `../shared/PHYSICS_REFERENCE.md` §5),
//! over the particles whose field is at least 1e-3 of the largest
//! ([`sph_core::divergence`], the same rule as the engine's `.ev` columns).

use crate::AnalysisError;
use sph_core::Vec3;
use sph_core::divergence::divergence_error;

/// Mean, maximum and a histogram of log10(h|div B|/|B|).
#[derive(Debug, Clone, PartialEq)]
pub struct DivergenceStatistics {
    /// Mean over the particles with |B| >= 1e-3 max |B|
    /// ([`sph_core::divergence::FIELD_FLOOR`]).
    pub mean: f64,
    /// Maximum.
    pub max: f64,
    /// The particles counted (|B| at or above the floor).
    pub counted: usize,
    /// Lower edges of the log10 bins, from -8 in steps of 0.25.
    pub log10_edges: Vec<f64>,
    /// Fraction of the counted particles in each bin (values below the first
    /// edge count in the first bin, above the last in the last).
    pub fraction: Vec<f64>,
}

/// The statistics of h|div B|/|B| for particles with h, div B and B.
pub fn divergence_statistics(
    smoothing_length: &[f64],
    div_b: &[f64],
    magnetic_field: &[Vec3],
) -> Result<DivergenceStatistics, AnalysisError> {
    let n = smoothing_length.len();
    if div_b.len() != n || magnetic_field.len() != n {
        return Err(AnalysisError::Parameter(format!(
            "{n} smoothing lengths, {} div B and {} B values",
            div_b.len(),
            magnetic_field.len()
        )));
    }
    let edges: Vec<f64> = (0..=40).map(|i| -8.0 + 0.25 * i as f64).collect();
    let mut counts = vec![0usize; edges.len()];
    let (mut sum, mut max, mut counted) = (0.0, 0.0f64, 0usize);
    let largest = magnetic_field
        .iter()
        .map(|b| b.length())
        .filter(|b| !b.is_nan())
        .fold(0.0, f64::max);
    for a in 0..n {
        let b = magnetic_field[a].length();
        if b.is_nan() {
            continue;
        }
        let Some(error) = divergence_error(smoothing_length[a], div_b[a], b, largest) else {
            continue;
        };
        if !error.is_finite() {
            return Err(AnalysisError::Particle {
                index: a,
                message: format!("h|div B|/|B| = {error}"),
            });
        }
        sum += error;
        max = max.max(error);
        counted += 1;
        let bin = ((error.log10() + 8.0) / 0.25)
            .floor()
            .clamp(0.0, (edges.len() - 1) as f64);
        counts[bin as usize] += 1;
    }
    if counted == 0 {
        return Err(AnalysisError::Parameter("no particle has B != 0".into()));
    }
    Ok(DivergenceStatistics {
        mean: sum / counted as f64,
        max,
        counted,
        log10_edges: edges,
        fraction: counts.iter().map(|&c| c as f64 / counted as f64).collect(),
    })
}
