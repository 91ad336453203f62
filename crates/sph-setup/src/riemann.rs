//! The exact solution of the Riemann problem for an ideal gas (Toro 2009,
//! *Riemann Solvers and Numerical Methods for Fluid Dynamics*, ch. 4): the
//! star-region pressure by Newton-Raphson on the pressure function
//! f(p) = f_L(p) + f_R(p) + u_R - u_L (Toro Eqs. 4.5-4.8), and the sampled
//! similarity solution (Toro §4.5).

/// Density, velocity and pressure at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    /// Density.
    pub density: f64,
    /// Velocity along the tube.
    pub velocity: f64,
    /// Pressure.
    pub pressure: f64,
}

/// Sod's (1978) states: rho 1 | 0.125, P 1 | 0.1, at rest.
pub fn sod_states() -> (Primitive, Primitive) {
    (
        Primitive {
            density: 1.0,
            velocity: 0.0,
            pressure: 1.0,
        },
        Primitive {
            density: 0.125,
            velocity: 0.0,
            pressure: 0.1,
        },
    )
}

/// A solved Riemann problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactRiemann {
    left: Primitive,
    right: Primitive,
    gamma: f64,
    /// Pressure in the star region.
    pub pressure_star: f64,
    /// Velocity in the star region (the contact speed).
    pub velocity_star: f64,
}

impl ExactRiemann {
    /// Solve the problem with the interface at x = 0 at t = 0. Returns an
    /// error when the states generate a vacuum.
    pub fn solve(left: Primitive, right: Primitive, gamma: f64) -> Result<Self, String> {
        let (c_l, c_r) = (sound_speed(&left, gamma), sound_speed(&right, gamma));
        if 2.0 / (gamma - 1.0) * (c_l + c_r) <= right.velocity - left.velocity {
            return Err("the initial states generate a vacuum".into());
        }
        // Two-rarefaction guess (Toro Eq. 4.46), then Newton-Raphson.
        let z = (gamma - 1.0) / (2.0 * gamma);
        let mut p = ((c_l + c_r - 0.5 * (gamma - 1.0) * (right.velocity - left.velocity))
            / (c_l / left.pressure.powf(z) + c_r / right.pressure.powf(z)))
        .powf(1.0 / z)
        .max(1e-12);
        for _ in 0..100 {
            let (f_l, d_l) = pressure_function(p, &left, gamma);
            let (f_r, d_r) = pressure_function(p, &right, gamma);
            let next = (p - (f_l + f_r + right.velocity - left.velocity) / (d_l + d_r)).max(1e-14);
            let change = 2.0 * (next - p).abs() / (next + p);
            p = next;
            if change < 1e-15 {
                break;
            }
        }
        let (f_l, _) = pressure_function(p, &left, gamma);
        let (f_r, _) = pressure_function(p, &right, gamma);
        Ok(Self {
            left,
            right,
            gamma,
            pressure_star: p,
            velocity_star: 0.5 * (left.velocity + right.velocity) + 0.5 * (f_r - f_l),
        })
    }

    /// The density in the star region on the left and right of the contact.
    pub fn star_densities(&self) -> (f64, f64) {
        (
            star_density(&self.left, self.pressure_star, self.gamma),
            star_density(&self.right, self.pressure_star, self.gamma),
        )
    }

    /// The solution at similarity coordinate xi = x / t.
    pub fn sample(&self, xi: f64) -> Primitive {
        let g = self.gamma;
        let (p_star, u_star) = (self.pressure_star, self.velocity_star);
        // Mirror the right side onto the left: sample(xi) on the right equals
        // the left-side formulas applied to the reflected problem.
        let (state, sign, xi) = if xi <= u_star {
            (self.left, 1.0, xi)
        } else {
            let mut s = self.right;
            s.velocity = -s.velocity;
            (s, -1.0, -xi)
        };
        let u_star = sign * u_star;
        let c = sound_speed(&state, g);
        let ratio = p_star / state.pressure;
        let out = if p_star > state.pressure {
            // Shock.
            let speed =
                state.velocity - c * ((g + 1.0) / (2.0 * g) * ratio + (g - 1.0) / (2.0 * g)).sqrt();
            if xi <= speed {
                state
            } else {
                Primitive {
                    density: star_density(&state, p_star, g),
                    velocity: u_star,
                    pressure: p_star,
                }
            }
        } else {
            // Rarefaction.
            let head = state.velocity - c;
            let c_star = c * ratio.powf((g - 1.0) / (2.0 * g));
            let tail = u_star - c_star;
            if xi <= head {
                state
            } else if xi >= tail {
                Primitive {
                    density: star_density(&state, p_star, g),
                    velocity: u_star,
                    pressure: p_star,
                }
            } else {
                let c_fan = 2.0 / (g + 1.0) * (c + 0.5 * (g - 1.0) * (state.velocity - xi));
                Primitive {
                    density: state.density * (c_fan / c).powf(2.0 / (g - 1.0)),
                    velocity: 2.0 / (g + 1.0) * (c + 0.5 * (g - 1.0) * state.velocity + xi),
                    pressure: state.pressure * (c_fan / c).powf(2.0 * g / (g - 1.0)),
                }
            }
        };
        Primitive {
            velocity: sign * out.velocity,
            ..out
        }
    }

    /// Speed of the shock on the right (None if the right wave is a rarefaction).
    pub fn right_shock_speed(&self) -> Option<f64> {
        let (s, g) = (&self.right, self.gamma);
        (self.pressure_star > s.pressure).then(|| {
            s.velocity
                + sound_speed(s, g)
                    * ((g + 1.0) / (2.0 * g) * self.pressure_star / s.pressure
                        + (g - 1.0) / (2.0 * g))
                        .sqrt()
        })
    }
}

fn sound_speed(s: &Primitive, gamma: f64) -> f64 {
    (gamma * s.pressure / s.density).sqrt()
}

/// Toro Eqs. 4.6-4.7 and their derivative (4.37).
fn pressure_function(p: f64, s: &Primitive, gamma: f64) -> (f64, f64) {
    let c = sound_speed(s, gamma);
    if p > s.pressure {
        let a = 2.0 / ((gamma + 1.0) * s.density);
        let b = (gamma - 1.0) / (gamma + 1.0) * s.pressure;
        let q = (a / (p + b)).sqrt();
        (
            (p - s.pressure) * q,
            q * (1.0 - 0.5 * (p - s.pressure) / (b + p)),
        )
    } else {
        let ratio = p / s.pressure;
        (
            2.0 * c / (gamma - 1.0) * (ratio.powf((gamma - 1.0) / (2.0 * gamma)) - 1.0),
            1.0 / (s.density * c) * ratio.powf(-(gamma + 1.0) / (2.0 * gamma)),
        )
    }
}

/// Density behind the left/right wave (Toro Eqs. 4.50 and 4.53).
fn star_density(s: &Primitive, p_star: f64, gamma: f64) -> f64 {
    let ratio = p_star / s.pressure;
    if p_star > s.pressure {
        let g6 = (gamma - 1.0) / (gamma + 1.0);
        s.density * (ratio + g6) / (g6 * ratio + 1.0)
    } else {
        s.density * ratio.powf(1.0 / gamma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use super::sod_states as sod;

    /// PHYSICS_REFERENCE §2 (gamma = 5/3) and Toro's Table 4.3 test 1 (gamma = 1.4).
    #[test]
    fn sod_star_state() {
        let (l, r) = sod();
        let s = ExactRiemann::solve(l, r, 5.0 / 3.0).unwrap();
        let (rho_l, rho_r) = s.star_densities();
        assert!(
            (s.pressure_star - 0.293945).abs() < 1e-6,
            "{}",
            s.pressure_star
        );
        assert!((s.velocity_star - 0.841195).abs() < 1e-6);
        assert!((rho_l - 0.479689).abs() < 1e-6 && (rho_r - 0.229806).abs() < 1e-6);
        assert!((s.right_shock_speed().unwrap() - 1.844473).abs() < 1e-6);
        let toro = ExactRiemann::solve(l, r, 1.4).unwrap();
        assert!(
            (toro.pressure_star - 0.30313).abs() < 1e-5
                && (toro.velocity_star - 0.92745).abs() < 1e-5
        );
    }

    #[test]
    fn sampling_is_continuous_through_the_fan() {
        let (l, r) = sod();
        let s = ExactRiemann::solve(l, r, 5.0 / 3.0).unwrap();
        // Head and tail of the rarefaction (-1.290994, -0.169401 for gamma 5/3).
        assert_eq!(s.sample(-1.3).density, 1.0);
        let near_tail = s.sample(-0.169401 + 1e-7);
        assert!((near_tail.density - 0.479689).abs() < 1e-5);
        assert!((s.sample(-1.290994 + 1e-9).density - 1.0).abs() < 1e-6);
        assert_eq!(s.sample(2.0).density, 0.125);
        assert!((s.sample(1.0).density - 0.229806).abs() < 1e-6);
    }
}
