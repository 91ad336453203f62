//! Structure-of-arrays particle storage with optional field groups.

use crate::permutation::Cycles;
use crate::wire::Words;
use crate::{CoreError, Vec3};

/// `$op.$method($borrow array)` on every per-particle array but the
/// positions, in one fixed order: the one list of them that reordering,
/// removal, packing and unpacking walk (`$borrow` is `&` or `&mut`).
macro_rules! each_field {
    ($p:expr, $op:expr, $method:ident, $($borrow:tt)+) => {{
        let p = $p;
        let op = $op;
        op.$method($($borrow)+ p.velocity);
        op.$method($($borrow)+ p.mass);
        op.$method($($borrow)+ p.smoothing_length);
        op.$method($($borrow)+ p.density);
        op.$method($($borrow)+ p.acceleration);
        op.$method($($borrow)+ p.id);
        if let Some(t) = $($borrow)+ p.thermal {
            op.$method($($borrow)+ t.internal_energy);
            op.$method($($borrow)+ t.internal_energy_rate);
        }
        if let Some(v) = $($borrow)+ p.viscosity_switch {
            op.$method($($borrow)+ v.alpha);
        }
        if let Some(m) = $($borrow)+ p.magnetic {
            op.$method($($borrow)+ m.evolved);
            op.$method($($borrow)+ m.evolved_rate);
            op.$method($($borrow)+ m.div_b);
            op.$method($($borrow)+ m.curl_b);
            op.$method($($borrow)+ m.alpha_b);
        }
        if let Some(c) = $($borrow)+ p.cleaning {
            op.$method($($borrow)+ c.psi_over_ch);
            op.$method($($borrow)+ c.psi_over_ch_rate);
        }
        if let Some(b) = $($borrow)+ p.boundary {
            op.$method($($borrow)+ b.fixed);
        }
        if let Some(e) = $($borrow)+ p.euler_potentials {
            op.$method($($borrow)+ e.alpha);
            op.$method($($borrow)+ e.beta);
            op.$method($($borrow)+ e.alpha_rate);
            op.$method($($borrow)+ e.beta_rate);
        }
    }};
}

/// Which optional field groups exist. A group a scene does not enable is never
/// allocated, so it costs neither memory nor time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FieldGroups {
    /// Specific internal energy and its rate (adiabatic equation of state).
    pub thermal: bool,
    /// Per-particle artificial-viscosity parameter (a viscosity switch).
    pub viscosity_switch: bool,
    /// Magnetic field, evolved as B/rho or as B ([`MagneticVariable`];
    /// Price 2012 Eq. 4).
    pub magnetic: bool,
    /// Divergence-cleaning scalar psi/c_h (Tricco, Price & Bate 2016); needs `magnetic`.
    pub cleaning: bool,
    /// A per-particle flag for fixed boundary particles (e.g. the walls of a shock tube).
    pub boundary: bool,
    /// Euler potentials alpha_E, beta_E with B = grad alpha_E x grad beta_E
    /// (Price 2012 Eq. 21); needs `magnetic` (which then holds the derived B/rho).
    pub euler_potentials: bool,
}

impl FieldGroups {
    /// Every group (tests of the arrays: snapshots, restarts, the registry).
    pub const ALL: FieldGroups = FieldGroups {
        thermal: true,
        viscosity_switch: true,
        magnetic: true,
        cleaning: true,
        boundary: true,
        euler_potentials: true,
    };
}

/// Specific internal energy `u` and `du/dt`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ThermalFields {
    /// Specific internal energy u.
    pub internal_energy: Vec<f64>,
    /// du/dt from the last force evaluation.
    pub internal_energy_rate: Vec<f64>,
}

/// Per-particle artificial-viscosity coefficient alpha.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ViscositySwitchFields {
    /// alpha_a, between the switch's alpha_min and alpha_max.
    pub alpha: Vec<f64>,
}

/// The variable the induction equation evolves for the magnetic field.
///
/// The two are the same semi-discrete equations: with the summation density
/// and its grad-h term, the SPH continuity equation
/// d rho_a/dt = -rho_a (div v)_a is an identity of the discretisation, so
/// d(B/rho)_a/dt = (dB_a/dt)/rho_a - (B_a/rho_a^2) d rho_a/dt holds term by
/// term between Price (2012) Eq. 4 in B and its B/rho form. Only the time
/// integration, which advances one or the other, tells them apart (at its
/// truncation error).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MagneticVariable {
    /// B/rho (PHANTOM's `Bevol`): d(B/rho)/dt = ((B/rho) . grad) v. A
    /// neighbour's B needs its density, so MHD runs in the two-pass form.
    #[default]
    BOverRho,
    /// B itself (Price 2012 Eq. 4): dB/dt = (B . grad) v - B div v. A
    /// neighbour's B is known before its density, which lets the single loop
    /// evaluate MHD.
    Field,
}

impl MagneticVariable {
    /// B from the evolved value and the density.
    #[inline]
    pub fn field(self, evolved: Vec3, density: f64) -> Vec3 {
        match self {
            MagneticVariable::BOverRho => evolved * density,
            MagneticVariable::Field => evolved,
        }
    }

    /// The evolved value for the field `b` at `density`.
    #[inline]
    pub fn evolved(self, b: Vec3, density: f64) -> Vec3 {
        match self {
            MagneticVariable::BOverRho => b / density,
            MagneticVariable::Field => b,
        }
    }

    /// The variable as the field tables and messages name it.
    pub fn name(self) -> &'static str {
        match self {
            MagneticVariable::BOverRho => "B/rho",
            MagneticVariable::Field => "B",
        }
    }

    /// Its rate's name.
    pub fn rate_name(self) -> &'static str {
        match self {
            MagneticVariable::BOverRho => "d(B/rho)/dt",
            MagneticVariable::Field => "dB/dt",
        }
    }
}

/// The magnetic field as the variable the induction equation evolves (B/rho
/// or B, as `variable` says), its rate of change and the field's derived
/// quantities.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MagneticFields {
    /// Which variable `evolved` holds.
    pub variable: MagneticVariable,
    /// B/rho or B (the evolved variable).
    pub evolved: Vec<Vec3>,
    /// Its rate of change from the last force evaluation.
    pub evolved_rate: Vec<Vec3>,
    /// div B (difference operator) from the last force evaluation.
    pub div_b: Vec<f64>,
    /// curl B (difference operator) from the last force evaluation.
    pub curl_b: Vec<Vec3>,
    /// alpha_B of the artificial resistivity for the next evaluation (a
    /// switch sets it from the last one).
    pub alpha_b: Vec<f64>,
}

impl MagneticFields {
    /// B of particle `i` at `density`.
    #[inline]
    pub fn field(&self, i: usize, density: f64) -> Vec3 {
        self.variable.field(self.evolved[i], density)
    }

    /// Hold B/rho (as initial conditions give it: B over their density),
    /// with zero rates.
    pub fn set_b_over_rho(&mut self, b_over_rho: Vec<Vec3>) {
        self.variable = MagneticVariable::BOverRho;
        self.evolved_rate = vec![Vec3::ZERO; b_over_rho.len()];
        self.evolved = b_over_rho;
    }

    /// Evolve `variable` from now on: the field at each particle's
    /// `density` is kept and the rates are zeroed (the next evaluation
    /// makes them).
    pub fn convert_to(&mut self, variable: MagneticVariable, density: &[f64]) {
        if variable == self.variable {
            return;
        }
        for (value, &rho) in self.evolved.iter_mut().zip(density) {
            *value = variable.evolved(self.variable.field(*value, rho), rho);
        }
        self.evolved_rate.fill(Vec3::ZERO);
        self.variable = variable;
    }
}

/// Divergence-cleaning scalar psi/c_h and its rate of change.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CleaningFields {
    /// psi/c_h (the evolved variable).
    pub psi_over_ch: Vec<f64>,
    /// d(psi/c_h)/dt from the last force evaluation.
    pub psi_over_ch_rate: Vec<f64>,
}

/// The Euler potentials (Price 2012 Eqs. 21-22) and their rates. Each is
/// stored as its part beyond a constant background gradient (the physics
/// holds the gradients), so that a potential such as beta_E = z stays
/// single-valued in a periodic box.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EulerPotentialFields {
    /// alpha_E minus its background.
    pub alpha: Vec<f64>,
    /// beta_E minus its background.
    pub beta: Vec<f64>,
    /// d alpha/dt from the last force evaluation (dissipation and the
    /// advection of the background).
    pub alpha_rate: Vec<f64>,
    /// d beta/dt from the last force evaluation.
    pub beta_rate: Vec<f64>,
}

/// Which particles are fixed boundary particles: they take part in every
/// sum as neighbours but are neither kicked nor drifted.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoundaryFields {
    /// `true` for a fixed particle.
    pub fixed: Vec<bool>,
}

/// One evolved per-particle field with its rate of change, as its group
/// declares it: the integrator kicks it (value += dt rate, fixed particles
/// skipped) and checks both for finiteness, with no code of its own per
/// field. The names are those of errors (`"B/rho"`, `"d(B/rho)/dt"`).
pub enum EvolvedField<'a> {
    /// A scalar field (u, psi/c_h, an Euler potential).
    Scalar {
        /// The value's name.
        name: &'static str,
        /// The rate's name.
        rate_name: &'static str,
        /// The values.
        value: &'a mut [f64],
        /// Their rates from the last force evaluation.
        rate: &'a [f64],
    },
    /// A vector field (B/rho).
    Vector {
        /// The value's name.
        name: &'static str,
        /// The rate's name.
        rate_name: &'static str,
        /// The values.
        value: &'a mut [Vec3],
        /// Their rates from the last force evaluation.
        rate: &'a [Vec3],
    },
}

impl EvolvedField<'_> {
    /// The name and value of the first non-finite entry of particle `i`
    /// (value, then rate), if either is not finite.
    pub fn non_finite(&self, i: usize) -> Option<(&'static str, f64)> {
        match self {
            EvolvedField::Scalar {
                name,
                rate_name,
                value,
                rate,
            } => [(*name, value[i]), (*rate_name, rate[i])]
                .into_iter()
                .find(|(_, v)| !v.is_finite()),
            EvolvedField::Vector {
                name,
                rate_name,
                value,
                rate,
            } => [(*name, value[i]), (*rate_name, rate[i])]
                .into_iter()
                .find(|(_, v)| !v.is_finite())
                .map(|(n, v)| (n, v.length())),
        }
    }
}

/// Particle storage as structure of arrays.
///
/// The always-present arrays are public fields so that a loop can borrow
/// several of them at once; the optional groups are reached through accessors
/// that return `None` when the group was not enabled.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Particles {
    /// Positions.
    pub position: Vec<Vec3>,
    /// Velocities.
    pub velocity: Vec<Vec3>,
    /// Masses.
    pub mass: Vec<f64>,
    /// Smoothing lengths h (the kernel support is `radius * h`).
    pub smoothing_length: Vec<f64>,
    /// Densities from the last density evaluation.
    pub density: Vec<f64>,
    /// Accelerations from the last force evaluation.
    pub acceleration: Vec<Vec3>,
    /// Persistent particle identifiers (storage order may change; ids do not).
    pub id: Vec<u64>,
    thermal: Option<ThermalFields>,
    viscosity_switch: Option<ViscositySwitchFields>,
    magnetic: Option<MagneticFields>,
    cleaning: Option<CleaningFields>,
    boundary: Option<BoundaryFields>,
    euler_potentials: Option<EulerPotentialFields>,
}

impl Particles {
    /// `n` particles at the origin with zero mass, velocity and h, and the
    /// requested optional groups allocated (zero-filled).
    pub fn new(n: usize, groups: FieldGroups) -> Self {
        Self {
            position: vec![Vec3::ZERO; n],
            velocity: vec![Vec3::ZERO; n],
            mass: vec![0.0; n],
            smoothing_length: vec![0.0; n],
            density: vec![0.0; n],
            acceleration: vec![Vec3::ZERO; n],
            id: (0..n as u64).collect(),
            thermal: groups.thermal.then(|| ThermalFields {
                internal_energy: vec![0.0; n],
                internal_energy_rate: vec![0.0; n],
            }),
            viscosity_switch: groups.viscosity_switch.then(|| ViscositySwitchFields {
                alpha: vec![0.0; n],
            }),
            magnetic: groups.magnetic.then(|| MagneticFields {
                variable: MagneticVariable::default(),
                evolved: vec![Vec3::ZERO; n],
                evolved_rate: vec![Vec3::ZERO; n],
                div_b: vec![0.0; n],
                curl_b: vec![Vec3::ZERO; n],
                alpha_b: vec![0.0; n],
            }),
            cleaning: groups.cleaning.then(|| CleaningFields {
                psi_over_ch: vec![0.0; n],
                psi_over_ch_rate: vec![0.0; n],
            }),
            boundary: groups.boundary.then(|| BoundaryFields {
                fixed: vec![false; n],
            }),
            euler_potentials: groups.euler_potentials.then(|| EulerPotentialFields {
                alpha: vec![0.0; n],
                beta: vec![0.0; n],
                alpha_rate: vec![0.0; n],
                beta_rate: vec![0.0; n],
            }),
        }
    }

    /// The same particles with exactly the groups in `groups`: missing groups
    /// are allocated zero-filled, groups not asked for are dropped.
    pub fn with_groups(mut self, groups: FieldGroups) -> Self {
        let fresh = Particles::new(self.len(), groups);
        let keep = |have: bool, want: bool| have && want;
        let current = self.groups();
        self.thermal = if keep(current.thermal, groups.thermal) {
            self.thermal
        } else {
            fresh.thermal
        };
        self.viscosity_switch = if keep(current.viscosity_switch, groups.viscosity_switch) {
            self.viscosity_switch
        } else {
            fresh.viscosity_switch
        };
        self.magnetic = if keep(current.magnetic, groups.magnetic) {
            self.magnetic
        } else {
            fresh.magnetic
        };
        self.cleaning = if keep(current.cleaning, groups.cleaning) {
            self.cleaning
        } else {
            fresh.cleaning
        };
        self.boundary = if keep(current.boundary, groups.boundary) {
            self.boundary
        } else {
            fresh.boundary
        };
        self.euler_potentials = if keep(current.euler_potentials, groups.euler_potentials) {
            self.euler_potentials
        } else {
            fresh.euler_potentials
        };
        self
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Which optional groups are allocated.
    pub fn groups(&self) -> FieldGroups {
        FieldGroups {
            thermal: self.thermal.is_some(),
            viscosity_switch: self.viscosity_switch.is_some(),
            magnetic: self.magnetic.is_some(),
            cleaning: self.cleaning.is_some(),
            boundary: self.boundary.is_some(),
            euler_potentials: self.euler_potentials.is_some(),
        }
    }

    /// Thermal fields, if the scene evolves internal energy.
    pub fn thermal(&self) -> Option<&ThermalFields> {
        self.thermal.as_ref()
    }
    /// Mutable thermal fields.
    pub fn thermal_mut(&mut self) -> Option<&mut ThermalFields> {
        self.thermal.as_mut()
    }
    /// Viscosity-switch fields, if alpha varies per particle.
    pub fn viscosity_switch(&self) -> Option<&ViscositySwitchFields> {
        self.viscosity_switch.as_ref()
    }
    /// Mutable viscosity-switch fields.
    pub fn viscosity_switch_mut(&mut self) -> Option<&mut ViscositySwitchFields> {
        self.viscosity_switch.as_mut()
    }
    /// Magnetic fields, if the scene has MHD.
    pub fn magnetic(&self) -> Option<&MagneticFields> {
        self.magnetic.as_ref()
    }
    /// Mutable magnetic fields.
    pub fn magnetic_mut(&mut self) -> Option<&mut MagneticFields> {
        self.magnetic.as_mut()
    }
    /// Cleaning fields, if the scene cleans div B.
    pub fn cleaning(&self) -> Option<&CleaningFields> {
        self.cleaning.as_ref()
    }
    /// Mutable cleaning fields.
    pub fn cleaning_mut(&mut self) -> Option<&mut CleaningFields> {
        self.cleaning.as_mut()
    }

    /// Euler potentials, if the scene evolves B through them.
    pub fn euler_potentials(&self) -> Option<&EulerPotentialFields> {
        self.euler_potentials.as_ref()
    }
    /// Mutable Euler potentials.
    pub fn euler_potentials_mut(&mut self) -> Option<&mut EulerPotentialFields> {
        self.euler_potentials.as_mut()
    }

    /// Boundary flags, if the scene has fixed particles.
    pub fn boundary(&self) -> Option<&BoundaryFields> {
        self.boundary.as_ref()
    }
    /// Mutable boundary flags.
    pub fn boundary_mut(&mut self) -> Option<&mut BoundaryFields> {
        self.boundary.as_mut()
    }

    /// The thermal fields (mutable) together with the boundary flags, so a
    /// loop can update u while skipping fixed particles without copying
    /// the flags.
    pub fn thermal_mut_and_fixed(&mut self) -> (Option<&mut ThermalFields>, Option<&[bool]>) {
        (
            self.thermal.as_mut(),
            self.boundary.as_ref().map(|b| b.fixed.as_slice()),
        )
    }

    /// The magnetic fields (mutable) with the boundary flags and densities,
    /// as [`Particles::thermal_mut_and_fixed`].
    pub fn magnetic_mut_and_fixed(
        &mut self,
    ) -> (Option<&mut MagneticFields>, Option<&[bool]>, &[f64]) {
        (
            self.magnetic.as_mut(),
            self.boundary.as_ref().map(|b| b.fixed.as_slice()),
            &self.density,
        )
    }

    /// The cleaning fields (mutable) with the boundary flags.
    pub fn cleaning_mut_and_fixed(&mut self) -> (Option<&mut CleaningFields>, Option<&[bool]>) {
        (
            self.cleaning.as_mut(),
            self.boundary.as_ref().map(|b| b.fixed.as_slice()),
        )
    }

    /// The Euler potentials (mutable) with the boundary flags.
    pub fn euler_potentials_mut_and_fixed(
        &mut self,
    ) -> (Option<&mut EulerPotentialFields>, Option<&[bool]>) {
        (
            self.euler_potentials.as_mut(),
            self.boundary.as_ref().map(|b| b.fixed.as_slice()),
        )
    }

    /// Every evolved field of the groups present (internal energy, B/rho or B,
    /// psi/c_h, the Euler potentials), with the boundary flags; each group
    /// declares its own here, once.
    pub fn evolved_fields_mut(&mut self) -> (Vec<EvolvedField<'_>>, Option<&[bool]>) {
        let mut fields = Vec::new();
        if let Some(t) = self.thermal.as_mut() {
            fields.push(EvolvedField::Scalar {
                name: "internal energy",
                rate_name: "du/dt",
                value: &mut t.internal_energy,
                rate: &t.internal_energy_rate,
            });
        }
        if let Some(m) = self.magnetic.as_mut() {
            fields.push(EvolvedField::Vector {
                name: m.variable.name(),
                rate_name: m.variable.rate_name(),
                value: &mut m.evolved,
                rate: &m.evolved_rate,
            });
        }
        if let Some(c) = self.cleaning.as_mut() {
            fields.push(EvolvedField::Scalar {
                name: "psi/c_h",
                rate_name: "d(psi/c_h)/dt",
                value: &mut c.psi_over_ch,
                rate: &c.psi_over_ch_rate,
            });
        }
        if let Some(e) = self.euler_potentials.as_mut() {
            fields.push(EvolvedField::Scalar {
                name: "Euler potential alpha_E",
                rate_name: "d alpha_E/dt",
                value: &mut e.alpha,
                rate: &e.alpha_rate,
            });
            fields.push(EvolvedField::Scalar {
                name: "Euler potential beta_E",
                rate_name: "d beta_E/dt",
                value: &mut e.beta,
                rate: &e.beta_rate,
            });
        }
        (fields, self.boundary.as_ref().map(|b| b.fixed.as_slice()))
    }

    /// Whether particle `i` is a fixed boundary particle.
    #[inline]
    pub fn is_fixed(&self, i: usize) -> bool {
        self.boundary.as_ref().is_some_and(|b| b.fixed[i])
    }

    /// Reorder every array so that new index `k` holds old index `order[k]`
    /// (`order` must be a permutation of `0..len`). Used to keep particles in
    /// neighbour-grid cell order, so each cell's particles are contiguous.
    pub fn permute(&mut self, order: &[u32]) {
        debug_assert_eq!(order.len(), self.len());
        let cycles = Cycles::of(order);
        cycles.apply(&mut self.position, order);
        self.permute_fields(order, &cycles);
    }

    /// [`Particles::permute`] for every array but the positions: for a caller
    /// that has moved them out (`std::mem::take`, to a neighbour grid that
    /// sorts them into the same order) and puts them back itself. Until it
    /// does, [`Particles::len`] is 0.
    pub fn permute_except_positions(&mut self, order: &[u32]) {
        debug_assert_eq!(order.len(), self.velocity.len());
        self.permute_fields(order, &Cycles::of(order));
    }

    /// Keep the particles `keep` marks, in their order, and drop the rest
    /// (accretion onto a sink removes gas this way). Every array of every
    /// group shrinks alike; `keep` must have one entry per particle.
    pub fn retain(&mut self, keep: &[bool]) {
        debug_assert_eq!(keep.len(), self.len());
        struct Retain<'k>(&'k [bool]);
        impl ArrayOp for Retain<'_> {
            fn apply<T: Words>(&mut self, values: &mut Vec<T>) {
                retain_marked(values, self.0);
            }
        }
        let mut op = Retain(keep);
        op.apply(&mut self.position);
        self.for_each_field(&mut op);
    }

    /// Every array but the positions, in place along `cycles` of `order`.
    fn permute_fields(&mut self, order: &[u32], cycles: &Cycles) {
        struct Permute<'a>(&'a Cycles, &'a [u32]);
        impl ArrayOp for Permute<'_> {
            fn apply<T: Words>(&mut self, values: &mut Vec<T>) {
                self.0.apply(values, self.1);
            }
        }
        self.for_each_field(&mut Permute(cycles, order));
    }

    /// `op` on every per-particle array but the positions (the one list
    /// of them that reordering, removal and packing walk).
    fn for_each_field(&mut self, op: &mut impl ArrayOp) {
        each_field!(self, op, apply, &mut);
    }

    /// The number of [`Words`] one particle packs into (every array of
    /// every allocated group, positions included).
    pub fn words_per_particle(&self) -> usize {
        struct Count(usize);
        impl ArrayRead for Count {
            fn read<T: Words>(&mut self, _values: &[T]) {
                self.0 += T::WORDS;
            }
        }
        let mut count = Count(Vec3::WORDS);
        each_field!(self, &mut count, read, &);
        count.0
    }

    /// Append the particles `indices` names, every array of every
    /// allocated group, to `out` as words: field by field, each field's
    /// values in the order of `indices` ([`Particles::append_packed`]
    /// reads them back; a message between ranks carries them).
    pub fn pack(&self, indices: &[usize], out: &mut Vec<u64>) {
        struct Pack<'a> {
            indices: &'a [usize],
            out: &'a mut Vec<u64>,
        }
        impl ArrayRead for Pack<'_> {
            fn read<T: Words>(&mut self, values: &[T]) {
                for &i in self.indices {
                    values[i].write(self.out);
                }
            }
        }
        let mut op = Pack { indices, out };
        op.read(&self.position);
        each_field!(self, &mut op, read, &);
    }

    /// Append the `count` particles [`Particles::pack`] wrote into `words`
    /// (packed from particles with the same groups) and return how many
    /// words they took; an error names the field where `words` ran out.
    pub fn append_packed(&mut self, words: &[u64], count: usize) -> Result<usize, CoreError> {
        struct Unpack<'a> {
            words: &'a [u64],
            at: usize,
            count: usize,
            short: Option<usize>,
        }
        impl ArrayOp for Unpack<'_> {
            fn apply<T: Words>(&mut self, values: &mut Vec<T>) {
                let need = self.count * T::WORDS;
                let Some(chunk) = self.words.get(self.at..self.at + need) else {
                    self.short.get_or_insert(self.words.len());
                    return;
                };
                values.extend(chunk.chunks_exact(T::WORDS).map(T::read));
                self.at += need;
            }
        }
        let before = self.len();
        let mut op = Unpack {
            words,
            at: 0,
            count,
            short: None,
        };
        op.apply(&mut self.position);
        self.for_each_field(&mut op);
        if let Some(found) = op.short {
            // Undo a partial append: every array back to its old length.
            self.truncate_arrays(before);
            return Err(CoreError::ShortMessage {
                expected: count * self.words_per_particle(),
                found,
            });
        }
        Ok(op.at)
    }

    /// Cut every array back to `len` entries after a failed append.
    fn truncate_arrays(&mut self, len: usize) {
        struct Truncate(usize);
        impl ArrayOp for Truncate {
            fn apply<T: Words>(&mut self, values: &mut Vec<T>) {
                values.truncate(self.0);
            }
        }
        let mut op = Truncate(len);
        op.apply(&mut self.position);
        self.for_each_field(&mut op);
    }

    /// Check that every allocated array has one entry per particle and that
    /// every position is finite; the error names the field or the particle.
    pub fn validate(&self) -> Result<(), CoreError> {
        let n = self.len();
        let check = |field: &'static str, found: usize| {
            if found == n {
                Ok(())
            } else {
                Err(CoreError::LengthMismatch {
                    field,
                    expected: n,
                    found,
                })
            }
        };
        check("velocity", self.velocity.len())?;
        check("mass", self.mass.len())?;
        check("smoothing_length", self.smoothing_length.len())?;
        check("density", self.density.len())?;
        check("acceleration", self.acceleration.len())?;
        check("id", self.id.len())?;
        if let Some(t) = &self.thermal {
            check("internal_energy", t.internal_energy.len())?;
            check("internal_energy_rate", t.internal_energy_rate.len())?;
        }
        if let Some(v) = &self.viscosity_switch {
            check("alpha", v.alpha.len())?;
        }
        if let Some(m) = &self.magnetic {
            check("evolved", m.evolved.len())?;
            check("evolved_rate", m.evolved_rate.len())?;
            check("div_b", m.div_b.len())?;
            check("curl_b", m.curl_b.len())?;
            check("alpha_b", m.alpha_b.len())?;
        }
        if let Some(c) = &self.cleaning {
            check("psi_over_ch", c.psi_over_ch.len())?;
            check("psi_over_ch_rate", c.psi_over_ch_rate.len())?;
        }
        if let Some(b) = &self.boundary {
            check("fixed", b.fixed.len())?;
        }
        if let Some(e) = &self.euler_potentials {
            check("euler_alpha", e.alpha.len())?;
            check("euler_beta", e.beta.len())?;
            check("euler_alpha_rate", e.alpha_rate.len())?;
            check("euler_beta_rate", e.beta_rate.len())?;
        }
        if let Some(index) = self.position.iter().position(|x| !x.is_finite()) {
            return Err(CoreError::NonFinitePosition {
                index,
                value: format!("{:?}", self.position[index]),
            });
        }
        Ok(())
    }

    /// Bytes held by the particle arrays (capacity, not length), for the
    /// memory-per-particle figures of the benchmarks.
    pub fn heap_bytes(&self) -> usize {
        fn b<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        let mut total = b(&self.position)
            + b(&self.velocity)
            + b(&self.mass)
            + b(&self.smoothing_length)
            + b(&self.density)
            + b(&self.acceleration)
            + b(&self.id);
        if let Some(t) = &self.thermal {
            total += b(&t.internal_energy) + b(&t.internal_energy_rate);
        }
        if let Some(v) = &self.viscosity_switch {
            total += b(&v.alpha);
        }
        if let Some(m) = &self.magnetic {
            total += b(&m.evolved) + b(&m.evolved_rate) + b(&m.curl_b);
            total += b(&m.div_b) + b(&m.alpha_b);
        }
        if let Some(c) = &self.cleaning {
            total += b(&c.psi_over_ch) + b(&c.psi_over_ch_rate);
        }
        if let Some(f) = &self.boundary {
            total += b(&f.fixed);
        }
        if let Some(e) = &self.euler_potentials {
            total += b(&e.alpha) + b(&e.beta) + b(&e.alpha_rate) + b(&e.beta_rate);
        }
        total
    }
}

/// One operation applied alike to each per-particle array, whatever its
/// element type ([`Particles::retain`], [`Particles::permute`]).
trait ArrayOp {
    fn apply<T: Words>(&mut self, values: &mut Vec<T>);
}

/// One reading operation applied alike to each per-particle array
/// ([`Particles::pack`], [`Particles::words_per_particle`]).
trait ArrayRead {
    fn read<T: Words>(&mut self, values: &[T]);
}

/// Keep the entries of `values` that `keep` marks, in order (one array of
/// [`Particles::retain`], and of any per-particle array kept beside the
/// particles).
pub fn retain_marked<T>(values: &mut Vec<T>, keep: &[bool]) {
    let mut index = 0;
    values.retain(|_| {
        let kept = keep[index];
        index += 1;
        kept
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Particles with every group, each array filled with distinct values,
    /// packed (a subset, out of order) and appended to an empty set with
    /// the same groups, are exactly those particles; a message cut short
    /// is refused and leaves the receiver as it was.
    #[test]
    fn packed_particles_come_back_exactly_and_short_messages_are_refused() {
        let all = FieldGroups {
            thermal: true,
            viscosity_switch: true,
            magnetic: true,
            cleaning: true,
            boundary: true,
            euler_potentials: true,
        };
        let mut p = Particles::new(5, all);
        struct Fill(f64);
        impl ArrayOp for Fill {
            fn apply<T: Words>(&mut self, values: &mut Vec<T>) {
                // Distinct words per array and per particle, whatever T is.
                let mut words = Vec::new();
                for v in values.iter_mut() {
                    words.clear();
                    for k in 0..T::WORDS {
                        self.0 += 1.0;
                        words.push(if T::WORDS == 1 && std::mem::size_of::<T>() == 1 {
                            (self.0 as u64) % 2
                        } else {
                            (self.0 + 0.25 * k as f64).to_bits()
                        });
                    }
                    *v = T::read(&words);
                }
            }
        }
        let mut fill = Fill(0.0);
        fill.apply(&mut p.position);
        p.for_each_field(&mut fill);
        let picked = [3, 0, 4];
        let mut words = Vec::new();
        p.pack(&picked, &mut words);
        assert_eq!(words.len(), picked.len() * p.words_per_particle());
        let mut q = Particles::new(0, all);
        assert_eq!(q.append_packed(&words, picked.len()).unwrap(), words.len());
        let mut expected = p.clone();
        let keep = [true, false, false, true, true];
        expected.retain(&keep);
        expected.permute(&[1, 0, 2]);
        assert_eq!(q, expected);
        let mut r = Particles::new(1, all);
        let before = r.clone();
        let cut = &words[..words.len() - 1];
        assert!(matches!(
            r.append_packed(cut, picked.len()),
            Err(CoreError::ShortMessage { .. })
        ));
        assert_eq!(r, before);
        r.validate().unwrap();
    }

    /// Each group present declares its evolved fields once (none for a
    /// hydro-only isothermal gas, five with u, B/rho, psi/c_h and both
    /// Euler potentials), and a bad value is found before its rate.
    #[test]
    fn evolved_fields_are_those_of_the_groups_present() {
        let mut hydro = Particles::new(4, FieldGroups::default());
        assert!(hydro.evolved_fields_mut().0.is_empty());
        let all = FieldGroups {
            thermal: true,
            magnetic: true,
            cleaning: true,
            euler_potentials: true,
            ..FieldGroups::default()
        };
        let mut p = Particles::new(4, all);
        if let Some(c) = p.cleaning_mut() {
            c.psi_over_ch[1] = f64::NAN;
            c.psi_over_ch_rate[1] = f64::INFINITY;
        }
        let (fields, fixed) = p.evolved_fields_mut();
        assert!(fixed.is_none());
        assert_eq!(fields.len(), 5);
        let faults: Vec<_> = fields.iter().filter_map(|f| f.non_finite(1)).collect();
        assert_eq!(faults.len(), 1);
        assert_eq!(faults[0].0, "psi/c_h");
        assert!(fields.iter().all(|f| f.non_finite(0).is_none()));
    }

    #[test]
    fn only_requested_groups_are_allocated() {
        let hydro = Particles::new(100, FieldGroups::default());
        let mhd = Particles::new(
            100,
            FieldGroups {
                thermal: true,
                magnetic: true,
                cleaning: true,
                viscosity_switch: true,
                boundary: false,
                euler_potentials: false,
            },
        );
        assert_eq!(hydro.groups(), FieldGroups::default());
        assert!(hydro.magnetic().is_none() && hydro.cleaning().is_none());
        assert_eq!(mhd.magnetic().unwrap().evolved.len(), 100);
        // 7 always-present arrays: 3 Vec3 + 3 f64 + a u64 id = 104 bytes per particle.
        assert_eq!(hydro.heap_bytes(), 100 * 104);
        assert!(mhd.heap_bytes() > hydro.heap_bytes());
        hydro.validate().unwrap();
        mhd.validate().unwrap();
    }

    #[test]
    fn permute_moves_every_group_together() {
        let groups = FieldGroups {
            thermal: true,
            boundary: true,
            ..FieldGroups::default()
        };
        let mut p = Particles::new(3, groups);
        for i in 0..3 {
            p.position[i] = Vec3::splat(i as f64);
            p.thermal_mut().unwrap().internal_energy[i] = 10.0 * i as f64;
        }
        p.boundary_mut().unwrap().fixed[2] = true;
        p.permute(&[2, 0, 1]);
        assert_eq!(p.id, vec![2, 0, 1]);
        assert_eq!(p.position[0], Vec3::splat(2.0));
        assert_eq!(p.thermal().unwrap().internal_energy, vec![20.0, 0.0, 10.0]);
        assert!(p.is_fixed(0) && !p.is_fixed(1));
        let q = p.with_groups(FieldGroups {
            viscosity_switch: true,
            boundary: true,
            ..FieldGroups::default()
        });
        assert!(q.thermal().is_none() && q.is_fixed(0));
        assert_eq!(q.viscosity_switch().unwrap().alpha.len(), 3);
    }

    #[test]
    fn validate_names_the_culprit() {
        let mut p = Particles::new(4, FieldGroups::default());
        p.mass.pop();
        assert_eq!(
            p.validate(),
            Err(CoreError::LengthMismatch {
                field: "mass",
                expected: 4,
                found: 3
            })
        );
        let mut p = Particles::new(4, FieldGroups::default());
        p.position[2].y = f64::NAN;
        let err = p.validate().unwrap_err();
        assert!(matches!(err, CoreError::NonFinitePosition { index: 2, .. }));
        assert!(err.to_string().contains("particle 2"));
    }

    #[test]
    fn retain_keeps_the_marked_particles_of_every_group_in_order() {
        let mut p = Particles::new(5, FieldGroups::ALL);
        for i in 0..5 {
            p.mass[i] = i as f64;
            p.thermal_mut().unwrap().internal_energy[i] = 10.0 + i as f64;
            p.magnetic_mut().unwrap().alpha_b[i] = 20.0 + i as f64;
        }
        p.retain(&[true, false, true, false, true]);
        p.validate().unwrap();
        assert_eq!(p.id, vec![0, 2, 4]);
        assert_eq!(p.mass, vec![0.0, 2.0, 4.0]);
        assert_eq!(p.thermal().unwrap().internal_energy, vec![10.0, 12.0, 14.0]);
        assert_eq!(p.magnetic().unwrap().alpha_b, vec![20.0, 22.0, 24.0]);
        assert_eq!(p.boundary().unwrap().fixed.len(), 3);
    }
}
