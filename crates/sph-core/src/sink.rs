//! A sink particle's state (Bate, Bonnell & Price 1995, MNRAS 277, 362):
//! a point mass that accretes gas. Kept here, beside [`crate::Particles`],
//! so that snapshots and restarts can carry sinks without the gravity
//! crate; the rules of creation and accretion are `sph_gravity::sinks`.

use crate::Vec3;

/// A sink particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sink {
    /// Persistent id (the gas particle's it formed from).
    pub id: u64,
    /// Position.
    pub position: Vec3,
    /// Velocity.
    pub velocity: Vec3,
    /// Mass.
    pub mass: f64,
    /// Spin: the angular momentum of what it accreted about its own centre.
    pub spin: Vec3,
    /// Accretion radius r_acc.
    pub accretion_radius: f64,
}

impl Sink {
    /// Its orbital plus spin angular momentum about the origin.
    pub fn angular_momentum(&self) -> Vec3 {
        self.position.cross(self.velocity) * self.mass + self.spin
    }
}
