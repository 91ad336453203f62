//! The divergence error of a magnetic field, h |div B| / |B| (Price 2012
//! §II.E; the measure PHANTOM logs), and which particles it is averaged over.
//!
//! Where the field vanishes (outside a field loop, in a current sheet) the
//! ratio is round-off over round-off and would dominate a mean: outside the
//! field loop of `sph-setup` (|B| = 1e-3 inside) it read 1.0-3.3 while the
//! loop itself has ~2e-3. The statistics therefore count only particles
//! whose field is a meaningful fraction of the largest, |B| >=
//! [`FIELD_FLOOR`] max|B| (this code's choice of floor; the mean is then
//! the loop's own).
//!
//! ```
//! use sph_core::divergence::divergence_error;
//!
//! // Inside the field: counted.
//! assert_eq!(divergence_error(0.1, 2e-3, 1e-3, 1e-3), Some(0.2));
//! // Round-off field outside a loop: not counted.
//! assert_eq!(divergence_error(0.1, 1e-18, 1e-19, 1e-3), None);
//! ```

/// The fraction of the largest |B| below which a particle's divergence
/// error is not counted.
pub const FIELD_FLOOR: f64 = 1e-3;

/// h |div B| / |B| for a particle with smoothing length `h`, divergence
/// `div_b` and field magnitude `field`, or `None` where the field is below
/// [`FIELD_FLOOR`] times `largest_field` (or zero).
#[inline]
pub fn divergence_error(h: f64, div_b: f64, field: f64, largest_field: f64) -> Option<f64> {
    (field > 0.0 && field >= FIELD_FLOOR * largest_field).then(|| h * div_b.abs() / field)
}
