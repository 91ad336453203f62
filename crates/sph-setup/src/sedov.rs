//! The Sedov-Taylor similarity constant xi0(gamma) of the 3D point blast.
//!
//! A strong point explosion of energy E in a cold gas of uniform density
//! rho0 drives a spherical shock R(t) = xi0 (E t^2 / rho0)^(1/5) (Sedov 1959,
//! *Similarity and Dimensional Methods in Mechanics*, ch. IV; Landau &
//! Lifshitz, *Fluid Mechanics*, 2nd ed., §106; Kamm & Timmes 2007, *On
//! efficient generation of numerically robust Sedov solutions*, LA-UR-07-2849,
//! the case j = 3, omega = 0). [`sedov_xi0`] computes xi0 for 1 < gamma < 7
//! by integrating the similarity ODEs numerically; its documentation gives
//! the equations.

use crate::SetupError;
use crate::problems::invalid;
use std::f64::consts::PI;

/// The largest RK4 step, in u = ln(V - 1/gamma) and in ln xi alike (the
/// step is h = STEP / max(1, d ln xi / du)). Halving it changes xi0 by
/// < 1e-10 (tested).
const STEP: f64 = 2e-3;

/// The integration starts where V - 1/gamma is e^-DEPTH times its value
/// at the shock; the profile there is a pure power law to O(e^-DEPTH).
/// Raising DEPTH from 36 to 46 changes xi0 by < 1e-10 (tested).
const DEPTH: f64 = 36.0;

/// Smallest accepted gamma - 1: closer to 1, 1/gamma - 1 and the
/// Rankine-Hugoniot ratios lose digits to round-off.
const MIN_GAMMA_MINUS_ONE: f64 = 1e-6;

/// One point of the similarity profile, in Landau & Lifshitz's variables
/// (§106): v = (2 r / 5 t) V, rho = rho0 G, c^2 = (4 r^2 / 25 t^2) Z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ProfilePoint {
    /// ln xi, xi = r / R(t): 0 at the shock, negative inside.
    pub ln_xi: f64,
    /// V.
    pub v: f64,
    /// ln(V - 1/gamma), the integration variable (V alone loses it to
    /// round-off near the centre).
    pub ln_dv: f64,
    /// ln G.
    pub ln_g: f64,
    /// ln Z.
    pub ln_z: f64,
}

/// One integration of the similarity ODEs.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Similarity {
    /// The profile at every step, from the centre out to the shock, in
    /// the normalisation xi = 1 and G = (gamma+1)/(gamma-1) at the shock.
    pub profile: Vec<ProfilePoint>,
    /// alpha = E t^2 / (rho0 R^5).
    pub alpha: f64,
    /// The share of alpha from the power-law core below the first point.
    pub core_fraction: f64,
}

impl Similarity {
    /// xi0 = alpha^(-1/5).
    pub fn xi0(&self) -> f64 {
        self.alpha.powf(-0.2)
    }
}

fn check_gamma(gamma: f64) -> Result<(), SetupError> {
    if !gamma.is_finite() {
        return Err(invalid("gamma", format!("{gamma} must be finite")));
    }
    if gamma <= 1.0 {
        return Err(invalid(
            "gamma",
            format!("{gamma}: the Sedov solution needs gamma > 1"),
        ));
    }
    if gamma - 1.0 < MIN_GAMMA_MINUS_ONE {
        return Err(invalid(
            "gamma",
            format!(
                "{gamma}: gamma - 1 below {MIN_GAMMA_MINUS_ONE:e} is not supported (round-off \
                 in 1/gamma - 1)"
            ),
        ));
    }
    if gamma >= 7.0 {
        return Err(invalid(
            "gamma",
            format!(
                "{gamma}: for gamma >= 7 the uniform-density solution is the singular \
                 (gamma = 7) or vacuum (gamma > 7, an evacuated core) case of Kamm & Timmes \
                 2007, which is not implemented"
            ),
        ));
    }
    Ok(())
}

/// The regularised ODEs in u = ln(V - 1/gamma) for y = (ln xi, ln q, ln G)
/// with q = Z (V - 1/gamma): (d ln xi/du, d ln q/du, d ln G/du).
fn derivatives(gamma: f64, u: f64, ln_q: f64) -> [f64; 3] {
    let delta = u.exp();
    let v = 1.0 / gamma + delta;
    let w = v - 1.0;
    let q = ln_q.exp();
    // delta (Z - (V-1)^2), positive (subsonic in the shock frame) throughout.
    let sonic = q - w * w * delta;
    let dxi = sonic / (v * w * (v - 2.5) - 3.0 * q);
    let dg = (delta * (2.0 * v * v - 0.5 * v) - 3.0 * q / (gamma * w)) / sonic;
    let dz = 3.0 / w - 2.0 + (gamma - 1.0) * dg;
    [dxi, dz * dxi + 1.0, dg * dxi]
}

/// The energy integrand per unit u, split as (kinetic, thermal):
/// G V^2/2 xi^5 and G Z / (gamma (gamma-1)) xi^5, times d ln xi / du.
fn energy_density(gamma: f64, u: f64, y: &[f64; 4], dxi: f64) -> (f64, f64) {
    let v = 1.0 / gamma + u.exp();
    let weight = y[2] + 5.0 * y[0];
    let kinetic = 0.5 * v * v * weight.exp();
    let thermal = (weight + y[1] - u).exp() / (gamma * (gamma - 1.0));
    (kinetic * dxi, thermal * dxi)
}

/// The derivative of (ln xi, ln q, ln G, energy integral) with respect to u.
fn rhs(gamma: f64, u: f64, y: &[f64; 4]) -> [f64; 4] {
    let [dxi, dq, dg] = derivatives(gamma, u, y[1]);
    let (kinetic, thermal) = energy_density(gamma, u, y, dxi);
    [dxi, dq, dg, kinetic + thermal]
}

/// Integrate the similarity ODEs with classical RK4 from the power-law
/// core, V - 1/gamma = e^-depth (V_s - 1/gamma), out to the shock; see
/// [`sedov_xi0`].
pub(crate) fn integrate(gamma: f64, step: f64, depth: f64) -> Result<Similarity, SetupError> {
    check_gamma(gamma)?;
    let gp = gamma + 1.0;
    let gm = gamma - 1.0;
    // Rankine-Hugoniot (strong shock) values at xi = 1.
    let v_shock = 2.0 / gp;
    let g_shock = gp / gm;
    let u_shock = (v_shock - 1.0 / gamma).ln(); // ln((gamma-1)/(gamma(gamma+1)))
    // The centre is the fixed point of the regularised system:
    // q -> (gamma-1)^2 / (2 gamma^3), d ln xi/du -> (gamma-1)/(2 gamma+1).
    let mut u = u_shock - depth;
    let mut y = [0.0, (gm * gm / (2.0 * gamma.powi(3))).ln(), 0.0, 0.0];
    // The core below the first point: each part of the integrand is
    // f ~ exp(k ln xi), k = d ln f / d ln xi (-> 3 for the thermal part,
    // whose pressure is uniform there; 5 + 3/(gamma-1) for the kinetic
    // part), so its integral down to xi = 0 is f / k, in the same units
    // as y[3].
    let [dxi, dq, dg] = derivatives(gamma, u, y[1]);
    let (kinetic, thermal) = energy_density(gamma, u, &y, 1.0);
    let v0 = 1.0 / gamma + u.exp();
    let k_kinetic = (dg + 2.0 * u.exp() / v0) / dxi + 5.0;
    let k_thermal = (dg + dq - 1.0) / dxi + 5.0;
    let core = kinetic / k_kinetic + thermal / k_thermal;

    let mut raw = vec![(u, y)];
    while u < u_shock {
        let h = (step / derivatives(gamma, u, y[1])[0].max(1.0)).min(u_shock - u);
        let k1 = rhs(gamma, u, &y);
        let at =
            |k: &[f64; 4], f: f64| -> [f64; 4] { std::array::from_fn(|j| y[j] + f * h * k[j]) };
        let k2 = rhs(gamma, u + 0.5 * h, &at(&k1, 0.5));
        let k3 = rhs(gamma, u + 0.5 * h, &at(&k2, 0.5));
        let k4 = rhs(gamma, u + h, &at(&k3, 1.0));
        y = std::array::from_fn(|j| y[j] + h * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]) / 6.0);
        u = if u_shock - (u + h) < 1e-12 * h {
            u_shock
        } else {
            u + h
        };
        if !y.iter().all(|x| x.is_finite()) {
            return Err(invalid(
                "gamma",
                format!("{gamma}: the similarity integration failed at V - 1/gamma = e^{u}"),
            ));
        }
        raw.push((u, y));
    }
    // Normalise: xi = 1 and G = (gamma+1)/(gamma-1) at the shock. The ODEs
    // are invariant under shifts of ln xi and ln G, and the energy
    // integral scales as G xi^5.
    let [ln_xi_shock, _, ln_g_shock, _] = y;
    let ln_scale = g_shock.ln() - ln_g_shock - 5.0 * ln_xi_shock;
    let integral = ln_scale.exp() * (y[3] + core);
    // E = int_0^R rho (v^2/2 + c^2/(gamma (gamma-1))) 4 pi r^2 dr
    //   = (16 pi / 25) rho0 R^5 / t^2 int_0^1 G (V^2/2 + Z/(gamma (gamma-1))) xi^4 dxi.
    let alpha = 16.0 * PI / 25.0 * integral;
    let profile = raw
        .iter()
        .map(|(u, y)| ProfilePoint {
            ln_xi: y[0] - ln_xi_shock,
            v: 1.0 / gamma + u.exp(),
            ln_dv: *u,
            ln_g: y[2] - ln_g_shock + g_shock.ln(),
            ln_z: y[1] - u,
        })
        .collect();
    Ok(Similarity {
        profile,
        alpha,
        core_fraction: core / (y[3] + core),
    })
}

/// The Sedov-Taylor constant xi0 in R(t) = xi0 (E t^2 / rho0)^(1/5) for the
/// 3D (spherical) strong point explosion in a cold, uniform gas of
/// adiabatic index `gamma`, 1 < gamma < 7: 1.15167 for gamma = 5/3,
/// 1.03278 for 1.4 (0.897231 for 1.2, 1.262329 for 2).
///
/// **Variables** (Landau & Lifshitz §106; Sedov 1959 ch. IV):
/// xi = r / R(t) with R ~ t^(2/5), and
/// v = (2 r / 5 t) V(xi), rho = rho0 G(xi), c^2 = gamma p / rho = (4 r^2 / 25 t^2) Z(xi).
///
/// **ODEs.** Substituting these into the continuity, Euler and adiabatic
/// (entropy) equations of spherical flow gives, with ' = d/d(ln xi),
///
/// - mass: V' + (V - 1) (ln G)' = -3 V,
/// - momentum: (V - 1) V' + (Z/gamma) [(ln G)' + (ln Z)'] = -V^2 + 5V/2 - 2Z/gamma,
/// - entropy (p / rho^gamma constant along a fluid path):
///   (V - 1) [(ln Z)' + (1 - gamma) (ln G)' + 2] = 3,
///
/// (the system of L&L §106 and of Kamm & Timmes 2007 for j = 3, omega = 0,
/// derived afresh here), linear in the three derivatives, whose solution is
/// (ln G)' = [2V^2 - V/2 - 3Z / (gamma (V - 1))] / [Z - (V - 1)^2],
/// V' = [V (V - 1) (V - 5/2) - 3 Z (V - 1/gamma)] / [Z - (V - 1)^2],
/// (ln Z)' = 3 / (V - 1) - 2 + (gamma - 1) (ln G)'.
///
/// **Boundary values**: the strong-shock Rankine-Hugoniot conditions at xi = 1,
/// V = 2/(gamma+1), G = (gamma+1)/(gamma-1), Z = 2 gamma (gamma-1) / (gamma+1)^2
/// (L&L §106). From there V falls monotonically (V'(1) =
/// (7 - gamma)/(gamma + 1)^2 > 0 for gamma < 7) to 1/gamma at the centre,
/// where Z -> infinity as 1 / (V - 1/gamma), G ~ xi^(3/(gamma-1)) and the
/// pressure tends to a constant.
///
/// **Energy.** E = int_0^R rho (v^2/2 + p / ((gamma-1) rho)) 4 pi r^2 dr with
/// p / rho = c^2 / gamma and r = xi R gives E = alpha rho0 R^5 / t^2,
/// alpha = (16 pi / 25) int_0^1 G [V^2/2 + Z / (gamma (gamma-1))] xi^4 dxi,
/// so R = (E t^2 / (alpha rho0))^(1/5) and xi0 = alpha^(-1/5).
///
/// **Integration.** The centre (V, Z) = (1/gamma, infinity) is a saddle
/// point of the ODEs, and the solution its separatrix: integrated inwards
/// from the shock, the off-separatrix errors grow as xi^-3 while
/// V - 1/gamma shrinks as xi^((2 gamma+1)/(gamma-1)), so in double
/// precision V leaves the solution near xi ~ 0.1 (tried for gamma = 5/3
/// and 1.4). Integrated outwards the separatrix attracts instead, so this
/// function integrates outwards, in u = ln(V - 1/gamma), with
/// q = Z (V - 1/gamma), ln xi and ln G as the unknowns: all are smooth,
/// with O(1) scales in u for every gamma (only d ln xi / du grows near the
/// shock as gamma -> 7, which the step rule below follows), and the centre
/// u -> -infinity is a regular fixed point of the system,
/// q -> (gamma-1)^2 / (2 gamma^3), d ln xi / du -> (gamma-1)/(2 gamma+1).
/// Classical RK4 starts with that q at V - 1/gamma = e^-36 (V_s - 1/gamma)
/// and steps in u (at most 2e-3 in u and in ln xi) until V = 2/(gamma+1)
/// exactly. The ODEs are invariant under shifts of ln xi and ln G, so the
/// shock's xi = 1 and G = (gamma+1)/(gamma-1) are set by shifting; its Z
/// is *not* imposed, and comes out equal to the Rankine-Hugoniot value to
/// ~1e-12 (tested). The energy below the first point, where the profile is
/// a power law to O(e^-36), is added analytically (each part of the
/// integrand, f ~ xi^k, contributes f / k).
///
/// Accuracy (tested): halving the step or deepening the start changes xi0
/// by < 1e-10; the profile satisfies the exact energy first integral
/// Z = gamma (gamma-1) (1-V) V^2 / (2 (gamma V - 1)) (L&L §106) to ~1e-12.
///
/// Errors: `gamma` not finite, gamma <= 1, gamma - 1 < 1e-6 (round-off),
/// or gamma >= 7 (the singular case gamma = 7 and the vacuum case
/// gamma > 7 of Kamm & Timmes 2007, which this integration does not treat).
pub fn sedov_xi0(gamma: f64) -> Result<f64, SetupError> {
    Ok(integrate(gamma, STEP, DEPTH)?.xi0())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_values() {
        // PHYSICS_REFERENCE §8: 1.15167 (5/3), 1.03278 (1.4), to six digits.
        let xi53 = sedov_xi0(5.0 / 3.0).unwrap();
        let xi14 = sedov_xi0(1.4).unwrap();
        eprintln!("xi0(5/3) = {xi53:.10}, xi0(1.4) = {xi14:.10}");
        // The integration is converged to 1e-10 (next test), so the
        // margin is the references' last digit.
        assert!((xi53 - 1.15167).abs() < 5e-6, "{xi53}");
        assert!((xi14 - 1.03278).abs() < 5e-6, "{xi14}");
    }

    #[test]
    fn step_and_depth_converged() {
        for gamma in [
            1.0 + 1e-5,
            1.001,
            1.01,
            1.2,
            1.4,
            5.0 / 3.0,
            2.0,
            3.0,
            6.0,
            6.9,
        ] {
            let xi0 = integrate(gamma, STEP, DEPTH).unwrap().xi0();
            let half = integrate(gamma, STEP / 2.0, DEPTH).unwrap().xi0();
            let rough = integrate(gamma, STEP * 8.0, DEPTH).unwrap().xi0();
            let deeper = integrate(gamma, STEP, DEPTH + 10.0).unwrap().xi0();
            eprintln!(
                "gamma {gamma}: xi0 = {xi0:.12}; step / 2: {:+.1e}, step x 8: {:+.1e}, \
                 depth + 10: {:+.1e}",
                half - xi0,
                rough - xi0,
                deeper - xi0
            );
            assert!((half - xi0).abs() < 1e-10, "{gamma}: {half} vs {xi0}");
            assert!((deeper - xi0).abs() < 1e-10, "{gamma}: {deeper} vs {xi0}");
            // Eight times the step is still within 1e-6.
            assert!((rough - xi0).abs() < 1e-6, "{gamma}: {rough} vs {xi0}");
        }
    }

    #[test]
    fn profile_is_exact() {
        for gamma in [1.01, 1.2, 1.4, 5.0 / 3.0, 2.0, 3.0, 6.0] {
            let sim = integrate(gamma, STEP, DEPTH).unwrap();
            let gp = gamma + 1.0;
            let shock = sim.profile.last().unwrap();
            // Rankine-Hugoniot: V is the end point and G the normalisation,
            // but Z is the ODEs' own result.
            assert_eq!(shock.ln_xi, 0.0);
            assert!((shock.v - 2.0 / gp).abs() < 1e-15);
            let z_error = shock.ln_z - (2.0 * gamma * (gamma - 1.0) / (gp * gp)).ln();
            // The energy first integral (L&L §106) along the profile,
            // Z (V - 1/gamma) = (gamma-1) (1-V) V^2 / 2.
            let worst = sim
                .profile
                .iter()
                .map(|p| {
                    let exact = (gamma - 1.0) * (1.0 - p.v) * p.v * p.v / 2.0;
                    (p.ln_z + p.ln_dv - exact.ln()).abs()
                })
                .fold(0.0, f64::max);
            let first = sim.profile[0];
            eprintln!(
                "gamma {gamma}: ln Z(shock) - RH {z_error:+.1e}, |ln Z - ln Z(V)| <= {worst:.1e}, \
                 first point xi = {:.2e}, core share {:.1e}",
                first.ln_xi.exp(),
                sim.core_fraction
            );
            assert!(z_error.abs() < 1e-10, "{gamma}: {z_error}");
            assert!(worst < 1e-10, "{gamma}: {worst}");
            // V and xi fall monotonically to the centre.
            assert!(
                sim.profile
                    .windows(2)
                    .all(|p| p[0].ln_dv < p[1].ln_dv && p[0].ln_xi < p[1].ln_xi)
            );
        }
    }

    #[test]
    fn rises_with_gamma() {
        let gammas = [1.2, 1.4, 5.0 / 3.0, 2.0];
        let values: Vec<f64> = gammas.iter().map(|&g| sedov_xi0(g).unwrap()).collect();
        eprintln!("xi0 at gamma 1.2, 1.4, 5/3, 2: {values:.8?}");
        assert!(values.windows(2).all(|w| w[0] < w[1]), "{values:?}");
        assert!((values[0] - 0.897231).abs() < 1e-6 && (values[3] - 1.262329).abs() < 1e-6);
    }

    #[test]
    fn bad_gamma_is_refused() {
        for gamma in [
            1.0,
            0.5,
            -2.0,
            1.0 + 1e-9,
            7.0,
            8.0,
            f64::NAN,
            f64::INFINITY,
        ] {
            let err = sedov_xi0(gamma).unwrap_err();
            assert!(err.to_string().contains("gamma"), "{err}");
        }
    }
}
