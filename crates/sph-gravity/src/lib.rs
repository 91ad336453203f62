//! Self-gravity for SPH: kernel-softened gravity with the softening length
//! equal to each particle's h and its grad-h correction (Price & Monaghan
//! 2007, MNRAS 374, 1347: "PM07"), summed by an octree with quadrupole
//! moments, with direct summation as the tree's oracle.
//!
//! * [`softening`]: the softened potential phi(r, h), its force and
//!   d phi/dh of every kernel of sph-kernels, tabulated exactly once
//!   (PM07 Eqs. 12, 21; Appendix A for the cubic spline).
//! * [`tree`]: the octree (Morton order, leaves of at most
//!   [`tree::LEAF_SIZE`] particles, monopole + quadrupole, PHANTOM's
//!   opening criterion with a per-leaf walk).
//! * [`field`]: the pair terms (PM07 Eq. 27 with zeta of Eq. 26), the tree
//!   walk and the direct sum.
//! * [`sinks`]: sink particles' creation checks and accretion (Bate,
//!   Bonnell & Price 1995), pure functions the engine calls.
//! * [`sink_gravity`]: softened sink-gas and sink-sink gravity and the
//!   scene section `[sinks]` ([`SinkParams`]).
//! * [`SelfGravity`]: the module the engine composes: its parameters
//!   ([`GravityParams`], the scene section `[gravity]`), and one call from
//!   the particles to their accelerations and potentials.
//!
//! Code units have G = 1 (as sph-external's): a scene in physical units
//! picks its length and mass units and the time unit follows
//! (`sph_core::units::CodeUnits::with_unit_gravity`). Boundaries are open:
//! periodic gravity (Ewald summation) is not here, and the engine refuses
//! a periodic domain with self-gravity unless the scene asks for gravity
//! without images ([`PeriodicGravity::Isolated`]: an isolated cloud in a
//! periodic gas, PHANTOM's sphere-in-box).
//!
//! Two particles of unit mass and equal h, at a separation inside the
//! kernel, attract each other less than point masses; outside, exactly as
//! point masses:
//!
//! ```
//! use sph_gravity::{GravityInput, GravityParams, SelfGravity, SofteningChoice};
//! use sph_kernels::KernelChoice;
//! use sph_core::Vec3;
//!
//! // Two lone particles have no consistent SPH density, so this example
//! // leaves out the grad-h term (which needs rho and Omega from the density pass).
//! let params = GravityParams { softening: SofteningChoice::AdaptiveWithoutGradH, ..Default::default() };
//! let gravity = SelfGravity::new(params, KernelChoice::CubicM4);
//! let field_at = |r: f64| {
//!     let x = [Vec3::ZERO, Vec3::new(r, 0.0, 0.0)];
//!     let input = GravityInput {
//!         position: &x, mass: &[1.0, 1.0], smoothing_length: &[0.5, 0.5],
//!         density: &[1.0, 1.0], omega: &[1.0, 1.0], previous_acceleration: None,
//!     };
//!     gravity.evaluate(&input, None)
//! };
//! let far = field_at(3.0);
//! assert!((far.acceleration[0].x - 1.0 / 9.0).abs() < 1e-12); // G m / r^2 towards b
//! let near = field_at(0.5);
//! // r = h: phi~'(1)/h^2 = (19/30)/h^2 (PM07 Eq. A2), below G m / r^2 = 4.
//! assert!((near.acceleration[0].x - 19.0 / 30.0 / 0.25).abs() < 1e-12);
//! // Momentum: the pair terms are antisymmetric.
//! assert_eq!(near.acceleration[0].x, -near.acceleration[1].x);
//! ```

pub mod field;
pub mod sink_gravity;
pub mod sinks;
pub mod softening;
pub mod tree;

pub use field::{GravityField, GravitySources, PairTerms};
pub use sink_gravity::{GasField, PointMasses, SinkGravity, SinkParams};
pub use softening::Softening;
pub use tree::GravityTree;

use serde::{Deserialize, Serialize};
use sph_core::Vec3;
use sph_core::module::{ParamError, SceneSection};
use sph_kernels::{KernelChoice, with_kernel};

/// How the tree takes a distant node: the scene's `multipoles`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MultipoleChoice {
    /// Monopole only (cheaper per node, less accurate at a given theta).
    Monopole,
    /// Monopole and quadrupole (PHANTOM's, GADGET's default order).
    #[default]
    Quadrupole,
    /// Monopole, quadrupole and octupole: the error falls one more power
    /// of the opening angle; at theta = 0.5 it halves the error for
    /// 1.5-1.8x the walk's time, about what theta = 0.3 with quadrupoles
    /// costs for a 2.5x smaller one (docs/performance.md).
    Octupole,
}

/// The softening: the scene's `softening`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SofteningChoice {
    /// Softening length = h with PM07's grad-h term (energy-conserving).
    #[default]
    Adaptive,
    /// Softening length = h without the grad-h term: not energy-conserving
    /// (PM07 §3); a control, to measure what the term buys.
    AdaptiveWithoutGradH,
}

/// What self-gravity does in a periodic box: the scene's `periodic`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PeriodicGravity {
    /// A periodic domain is refused: periodic gravity (Ewald sums) is not
    /// implemented.
    #[default]
    Refuse,
    /// The particles are summed as they lie in the box, without periodic
    /// images, and sinks measure distances the same way: an isolated,
    /// self-gravitating system in a periodic gas, as PHANTOM's
    /// sphere-in-box set-up runs a cloud. Valid only while everything that
    /// gravity or a sink acts on strongly stays far from the faces: a
    /// particle crossing a face moves to the far side as gravity sees it
    /// (its potential jumps; the pairwise forces stay antisymmetric, so
    /// the momentum does not).
    Isolated,
}

/// The self-gravity module's parameters: the scene section `[gravity]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GravityParams {
    /// The tree's opening angle theta (PHANTOM's `tree_accuracy`).
    pub theta: f64,
    /// The multipole order of distant nodes.
    pub multipoles: MultipoleChoice,
    /// The softening.
    pub softening: SofteningChoice,
    /// GADGET's relative opening criterion alpha (its ErrTolForceAcc): a
    /// node is also opened unless its truncation error is at most alpha of
    /// the smallest previous acceleration in the target leaf (tree.rs's
    /// module doc); 0: the geometric criterion alone.
    pub force_tolerance: f64,
    /// In a periodic box: refuse, or gravity without images.
    pub periodic: PeriodicGravity,
}

impl Default for GravityParams {
    fn default() -> Self {
        Self {
            theta: 0.5,
            multipoles: MultipoleChoice::Quadrupole,
            softening: SofteningChoice::Adaptive,
            force_tolerance: 0.0,
            periodic: PeriodicGravity::Refuse,
        }
    }
}

impl GravityParams {
    /// Whether the softening has PM07's grad-h term (zeta is then needed).
    pub fn with_grad_h(&self) -> bool {
        self.softening == SofteningChoice::Adaptive
    }
}

impl SceneSection for GravityParams {
    const SECTION: &'static str = "gravity";

    fn key_docs(&self) -> &'static [(&'static str, &'static str)] {
        &[
            (
                "theta",
                "tree opening angle: a node is summed whole beyond bmax/theta (0 < theta <= 1; 0.5 as PHANTOM)",
            ),
            (
                "multipoles",
                "order of distant nodes: \"monopole\" | \"quadrupole\" (default) | \"octupole\" (more accurate at the same theta)",
            ),
            (
                "softening",
                "\"adaptive\" (softening length h with the grad-h term, energy-conserving) or \"adaptive-without-grad-h\" (a control)",
            ),
            (
                "force_tolerance",
                "relative opening criterion alpha (GADGET's ErrTolForceAcc): each node taken whole errs by at most alpha |a_old| as well; 0 = theta alone",
            ),
            (
                "periodic",
                "in a periodic box: \"refuse\" (default: no Ewald sums) | \"isolated\" (no images: an isolated cloud in a periodic gas, PHANTOM's sphere-in-box; sinks too)",
            ),
        ]
    }

    fn validate(&self) -> Result<(), ParamError> {
        if !(self.theta > 0.0 && self.theta <= 1.0) {
            return Err(ParamError::new(
                "theta",
                format!(
                    "{} must be in (0, 1]: above 1 a node can be taken whole by a particle inside it",
                    self.theta
                ),
            ));
        }
        if !(self.force_tolerance >= 0.0 && self.force_tolerance.is_finite()) {
            return Err(ParamError::new(
                "force_tolerance",
                format!(
                    "{} must be finite and >= 0 (0 turns the relative criterion off)",
                    self.force_tolerance
                ),
            ));
        }
        Ok(())
    }
}

/// The particles as the engine gives them to the module.
#[derive(Debug, Clone, Copy)]
pub struct GravityInput<'a> {
    /// Positions.
    pub position: &'a [Vec3],
    /// Masses.
    pub mass: &'a [f64],
    /// Smoothing lengths.
    pub smoothing_length: &'a [f64],
    /// SPH densities (for zeta's dh/drho).
    pub density: &'a [f64],
    /// The density pass's Omega (grad-h factor).
    pub omega: &'a [f64],
    /// |a| of each particle at its previous evaluation, for the relative
    /// opening criterion (`force_tolerance`); `None`, or 0 for a particle,
    /// where none is known.
    pub previous_acceleration: Option<&'a [f64]>,
}

/// Self-gravity: the parameters and the kernel's softening tables.
#[derive(Debug, Clone)]
pub struct SelfGravity {
    /// The parameters.
    pub params: GravityParams,
    kernel: KernelChoice,
    softening: Softening,
}

impl SelfGravity {
    /// The module for `params` with the run's `kernel`.
    pub fn new(params: GravityParams, kernel: KernelChoice) -> Self {
        let softening = with_kernel!(kernel, |k| Softening::for_kernel(k));
        Self {
            params,
            kernel,
            softening,
        }
    }

    /// The softening tables.
    pub fn softening(&self) -> &Softening {
        &self.softening
    }

    /// The acceleration and potential at the `targets` (all when `None`)
    /// from every particle, G = 1. Deterministic for any thread count.
    pub fn evaluate(&self, input: &GravityInput<'_>, targets: Option<&[bool]>) -> GravityField {
        let tree = GravityTree::build(input.position, input.mass, input.smoothing_length);
        let zeta = self.zeta_over_omega(&tree, input);
        let sources = input.sources(zeta.as_deref());
        self.tree_field(&tree, &sources, input.previous_acceleration, targets)
    }

    /// The tree walk of `sources` on `tree`, the one both evaluations run.
    fn tree_field(
        &self,
        tree: &GravityTree,
        sources: &GravitySources<'_>,
        previous_acceleration: Option<&[f64]>,
        targets: Option<&[bool]>,
    ) -> GravityField {
        with_kernel!(self.kernel, |kernel| field::tree_field(
            self.pair_terms(kernel),
            tree,
            sources,
            targets,
            &self.walk(previous_acceleration),
        ))
    }

    /// The walk these parameters ask for, with the previous accelerations
    /// where the relative criterion is on and they are known.
    fn walk<'p>(&self, previous_acceleration: Option<&'p [f64]>) -> field::TreeWalk<'p> {
        field::TreeWalk {
            theta: self.params.theta,
            multipoles: self.params.multipoles,
            relative: previous_acceleration
                .filter(|_| self.params.force_tolerance > 0.0)
                .map(|previous| field::RelativeCriterion {
                    tolerance: self.params.force_tolerance,
                    previous_acceleration: previous,
                }),
            constant: 1.0,
        }
    }

    /// [`Self::evaluate`] of `sources` whose zeta/Omega is given (a density
    /// pass's, [`field::zeta_over_omega_of`] of its sums; `None` leaves the
    /// grad-h term out, as only the control
    /// [`SofteningChoice::AdaptiveWithoutGradH`] should).
    /// `previous_acceleration` as [`GravityInput::previous_acceleration`].
    pub fn evaluate_sources(
        &self,
        sources: &GravitySources<'_>,
        previous_acceleration: Option<&[f64]>,
        targets: Option<&[bool]>,
    ) -> GravityField {
        let tree = GravityTree::build(sources.position, sources.mass, sources.smoothing_length);
        self.tree_field(&tree, sources, previous_acceleration, targets)
    }

    /// Whether the softening has PM07's grad-h term (zeta is then needed).
    pub fn with_grad_h(&self) -> bool {
        self.params.with_grad_h()
    }

    /// The same field by direct summation (O(N^2)): the oracle.
    pub fn evaluate_directly(&self, input: &GravityInput<'_>) -> GravityField {
        let tree = GravityTree::build(input.position, input.mass, input.smoothing_length);
        let zeta = self.zeta_over_omega(&tree, input);
        let sources = input.sources(zeta.as_deref());
        with_kernel!(self.kernel, |kernel| field::direct_field(
            self.pair_terms(kernel),
            &sources,
            1.0
        ))
    }

    /// zeta/Omega of every particle when the softening has the grad-h term.
    fn zeta_over_omega(&self, tree: &GravityTree, input: &GravityInput<'_>) -> Option<Vec<f64>> {
        self.with_grad_h()
            .then(|| field::zeta_over_omega(&self.softening, tree, input.density, input.omega))
    }

    fn pair_terms<K: sph_kernels::Kernel>(&self, kernel: K) -> PairTerms<'_, K> {
        PairTerms {
            softening: &self.softening,
            kernel,
        }
    }
}

impl<'a> GravityInput<'a> {
    /// The particles as the field sums see them, with `zeta_over_omega`.
    fn sources(&self, zeta_over_omega: Option<&'a [f64]>) -> GravitySources<'a> {
        GravitySources {
            position: self.position,
            mass: self.mass,
            smoothing_length: self.smoothing_length,
            zeta_over_omega,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_section_parses_and_refuses_a_wide_angle() {
        let p: GravityParams = toml::from_str("theta = 0.7\nmultipoles = \"monopole\"").unwrap();
        assert_eq!(p.theta, 0.7);
        assert_eq!(p.multipoles, MultipoleChoice::Monopole);
        assert!(p.validate().is_ok());
        let wide = GravityParams {
            theta: 1.5,
            ..GravityParams::default()
        };
        assert_eq!(wide.validate().unwrap_err().key, "theta");
        assert!(toml::from_str::<GravityParams>("thetta = 0.5").is_err());
    }
}
