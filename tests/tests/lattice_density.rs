//! Density, smoothing length and grad-h term on perfect lattices, from the
//! kernels, the neighbour grid and the lattices together, against the values
//! in PHYSICS_REFERENCE.md §1 ("Unit-test numbers for the density / grad-h
//! implementation"), which reproduce PHANTOM's own test_derivs value
//! 1/Omega = 1.01948 for M4 on a cubic lattice.
//!
//! On a perfect lattice every particle is the same, so one particle's h can
//! be iterated to the fixed point h = hfact (m / rho(h))^(1/3) directly; the
//! production Newton-Raphson solver (sph-hydro) is tested against these same
//! numbers.

use sph_core::{Domain, Vec3};
use sph_kernels::{Kernel, KernelChoice, with_kernel};
use sph_neighbours::{Criterion, Neighbour, NeighbourGrid};
use sph_setup::{LatticeKind, lattice};

struct Converged {
    h_over_h0: f64,
    rho_over_rho0: f64,
    inverse_omega: f64,
    neighbours_excluding_self: usize,
}

fn converge<K: Kernel>(kernel: K, kind: LatticeKind, cells: usize) -> Converged {
    let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
    let grid_points = lattice(&domain, kind, cells).unwrap();
    let hfact = kernel.default_hfact();
    let (rho0, spacing) = (1.0, grid_points.spacing);
    let mass = rho0 * spacing.powi(3);
    let h0 = hfact * spacing;
    // Search 10% beyond the initial support so the iteration can grow h.
    let reach = 1.1 * kernel.support(h0);
    let grid = NeighbourGrid::build(&domain, &grid_points.positions, reach).unwrap();
    let lists = grid
        .neighbour_lists(&vec![reach; grid_points.positions.len()], Criterion::Gather)
        .unwrap();
    let candidates: &[Neighbour] = &lists[0];

    let density = |h: f64| -> (f64, f64) {
        candidates.iter().fold((0.0, 0.0), |(rho, drho_dh), n| {
            let v = kernel.evaluate(n.separation.length(), h);
            (rho + mass * v.w, drho_dh + mass * v.dw_dh)
        })
    };
    let mut h = h0;
    for _ in 0..200 {
        let (rho, _) = density(h);
        let next = hfact * (mass / rho).cbrt();
        let converged = (next - h).abs() < 1e-14 * h;
        h = next;
        if converged {
            break;
        }
    }
    assert!(kernel.support(h) < reach, "h grew beyond the search radius");
    let (rho, drho_dh) = density(h);
    // Omega = 1 - (dh/drho) sum_b m_b dW/dh, with dh/drho = -h / (3 rho).
    let omega = 1.0 + h / (3.0 * rho) * drho_dh;
    let support = kernel.support(h);
    let inside = candidates
        .iter()
        .filter(|n| n.separation.length() < support)
        .count();
    Converged {
        h_over_h0: h / h0,
        rho_over_rho0: rho / rho0,
        inverse_omega: 1.0 / omega,
        neighbours_excluding_self: inside - 1,
    }
}

/// (kernel, lattice, cells across the box, h/h0, rho/rho0, 1/Omega, neighbours).
const REFERENCE: &[(KernelChoice, LatticeKind, usize, f64, f64, f64, usize)] = &[
    (
        KernelChoice::CubicM4,
        LatticeKind::Cubic,
        10,
        0.999725,
        1.000825,
        1.019477,
        56,
    ),
    (
        KernelChoice::CubicM4,
        LatticeKind::ClosePacked,
        6,
        1.000653,
        0.998044,
        0.977963,
        54,
    ),
    (
        KernelChoice::QuinticM6,
        LatticeKind::Cubic,
        10,
        1.000007,
        0.999980,
        0.998980,
        122,
    ),
    (
        KernelChoice::WendlandC2,
        LatticeKind::Cubic,
        10,
        0.996754,
        1.009802,
        1.031802,
        80,
    ),
    (
        KernelChoice::WendlandC4,
        LatticeKind::Cubic,
        10,
        0.999026,
        1.002927,
        1.009795,
        92,
    ),
    (
        KernelChoice::WendlandC6,
        LatticeKind::Cubic,
        10,
        0.999330,
        1.002014,
        1.006249,
        146,
    ),
];

#[test]
fn lattice_values_match_reference() {
    for &(choice, kind, cells, h_ref, rho_ref, inv_omega_ref, count_ref) in REFERENCE {
        let got = with_kernel!(choice, |k| converge(k, kind, cells));
        // The reference values are quoted to 6 decimals.
        let tol = 1e-6;
        let label = format!("{choice} on {kind:?}");
        assert!(
            (got.h_over_h0 - h_ref).abs() < tol,
            "{label}: h/h0 {}",
            got.h_over_h0
        );
        assert!(
            (got.rho_over_rho0 - rho_ref).abs() < tol,
            "{label}: rho/rho0 {}",
            got.rho_over_rho0
        );
        assert!(
            (got.inverse_omega - inv_omega_ref).abs() < tol,
            "{label}: 1/Omega {}",
            got.inverse_omega
        );
        assert_eq!(got.neighbours_excluding_self, count_ref, "{label}");
    }
}

/// PHANTOM's test_derivs tolerances for M4 on a cubic lattice: h within 3.6e-4
/// of h0 and 1/Omega = 1.01948 +- 1e-5.
#[test]
fn phantom_test_derivs_tolerances() {
    let got = converge(sph_kernels::CubicM4, LatticeKind::Cubic, 10);
    assert!((got.h_over_h0 - 1.0).abs() < 3.6e-4);
    assert!((got.inverse_omega - 1.01948).abs() < 1e-5);
}

/// Every particle of a lattice sees the same density: the grid's periodic
/// images make the box edges invisible.
#[test]
fn lattice_density_is_uniform_across_periodic_faces() {
    let domain = Domain::periodic(Vec3::new(-0.5, -0.25, 0.0), Vec3::new(0.5, 0.25, 0.5)).unwrap();
    let points = lattice(&domain, LatticeKind::ClosePacked, 8).unwrap();
    let k = sph_kernels::WendlandC4;
    let h = k.default_hfact() * points.spacing;
    let mass = points.spacing.powi(3);
    let radius = k.support(h);
    let grid = NeighbourGrid::build(&domain, &points.positions, radius).unwrap();
    let lists = grid
        .neighbour_lists(&vec![radius; points.positions.len()], Criterion::Gather)
        .unwrap();
    let rho: Vec<f64> = lists
        .iter()
        .map(|l| l.iter().map(|n| mass * k.w(n.separation.length(), h)).sum())
        .collect();
    let (lo, hi) = rho.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &r| {
        (lo.min(r), hi.max(r))
    });
    assert!((hi - lo) / lo < 1e-12, "density spread {lo}..{hi}");
}
