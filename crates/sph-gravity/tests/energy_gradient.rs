//! The softened acceleration is minus the gradient of the softened
//! potential energy, with every h following the particles through the
//! density (PM07 Eqs. 26-27): the grad-h term is what makes it so. Checked
//! by central differences of E_pot(x) = 1/2 sum m_a Phi_a, each evaluation
//! solving h_a = hfact (m_a/rho_a)^(1/3) afresh, with a negative control
//! (the same without the grad-h term is off by far more).

use sph_core::Vec3;
use sph_core::rng::Xoshiro256StarStar;
use sph_gravity::Softening;
use sph_gravity::field::{GravitySources, PairTerms, direct_field};
use sph_kernels::{CubicM4, Kernel, WendlandC4};

const HFACT: f64 = 1.2;

/// h of every particle from rho_a(h) = m_a (hfact/h)^3 by bisection (to
/// round-off), with rho_a and Omega_a.
fn smoothing_lengths<K: Kernel>(k: K, x: &[Vec3], m: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let density_at = |a: usize, h: f64| -> f64 {
        x.iter()
            .zip(m)
            .map(|(&xb, &mb)| mb * k.w((x[a] - xb).length(), h))
            .sum()
    };
    let mut out = (Vec::new(), Vec::new(), Vec::new());
    for a in 0..x.len() {
        let (mut lo, mut hi) = (1e-3, 10.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            // rho_sum falls slower than m (hfact/h)^3 as h grows: the root is unique.
            if density_at(a, mid) > m[a] * (HFACT / mid).powi(3) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let h = 0.5 * (lo + hi);
        let rho = m[a] * (HFACT / h).powi(3);
        let dw_dh: f64 = x
            .iter()
            .zip(m)
            .map(|(&xb, &mb)| mb * k.dw_dh((x[a] - xb).length(), h))
            .sum();
        out.0.push(h);
        out.1.push(rho);
        out.2.push(1.0 + h / (3.0 * rho) * dw_dh);
    }
    out
}

fn cloud(n: usize) -> (Vec<Vec3>, Vec<f64>) {
    let mut rng = Xoshiro256StarStar::seed_from_u64(2007);
    let x = (0..n)
        .map(|_| Vec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.3)
        .collect();
    let m = (0..n).map(|_| 1.0 + rng.next_f64()).collect();
    (x, m)
}

/// zeta/Omega by PM07 Eq. 26 with its sum over every particle.
fn zeta_over_omega(
    s: &Softening,
    x: &[Vec3],
    m: &[f64],
    h: &[f64],
    rho: &[f64],
    omega: &[f64],
) -> Vec<f64> {
    (0..x.len())
        .map(|a| {
            let sum: f64 = x
                .iter()
                .zip(m)
                .map(|(&xb, &mb)| mb * s.potential_dh((x[a] - xb).length(), h[a]))
                .sum();
            -h[a] / (3.0 * rho[a]) * sum / omega[a]
        })
        .collect()
}

fn worst_gradient_error<K: Kernel>(k: K, grad_h: bool) -> f64 {
    let s = Softening::for_kernel(k);
    let terms = PairTerms {
        softening: &s,
        kernel: k,
    };
    let (x, m) = cloud(60);
    let energy = |x: &[Vec3]| {
        let (h, _, _) = smoothing_lengths(k, x, &m);
        let sources = GravitySources {
            position: x,
            mass: &m,
            smoothing_length: &h,
            zeta_over_omega: None,
        };
        direct_field(terms, &sources, 1.0).potential_energy(&m)
    };
    let (h, rho, omega) = smoothing_lengths(k, &x, &m);
    let zeta = zeta_over_omega(&s, &x, &m, &h, &rho, &omega);
    let sources = GravitySources {
        position: &x,
        mass: &m,
        smoothing_length: &h,
        zeta_over_omega: grad_h.then_some(zeta.as_slice()),
    };
    let field = direct_field(terms, &sources, 1.0);
    let scale = (0..x.len())
        .map(|a| (m[a] * field.acceleration[a]).length())
        .fold(0.0, f64::max);
    let step = 1e-5;
    let mut worst: f64 = 0.0;
    for a in (0..x.len()).step_by(7) {
        for axis in 0..3 {
            let mut plus = x.clone();
            plus[a][axis] += step;
            let mut minus = x.clone();
            minus[a][axis] -= step;
            let force = -(energy(&plus) - energy(&minus)) / (2.0 * step);
            worst = worst.max((force - m[a] * field.acceleration[a][axis]).abs() / scale);
        }
    }
    worst
}

#[test]
fn the_softened_force_is_minus_the_energy_gradient() {
    // Central differences of step 1e-5 on a cloud of size ~0.3: truncation
    // ~1e-10 and round-off of E / step ~1e-11, amplified by the h solves;
    // measured 1.3e-9 (cubic) and 3.5e-9 (Wendland C4): bound 1e-7.
    for (name, worst) in [
        ("cubic", worst_gradient_error(CubicM4, true)),
        ("wendland-c4", worst_gradient_error(WendlandC4, true)),
    ] {
        eprintln!("{name}: {worst:e}");
        assert!(
            worst < 1e-7,
            "{name}: largest |F_fd - m a| / max |m a| = {worst:e}"
        );
    }
}

#[test]
fn without_the_grad_h_term_it_is_not() {
    // Measured 0.39: in a cloud of 60 particles every pair is softened.
    let worst = worst_gradient_error(CubicM4, false);
    eprintln!("control: {worst:e}");
    assert!(
        worst > 1e-3,
        "the control should miss the gradient: {worst:e}"
    );
}
