//! Complete scenes for the standard problems, with the physics each
//! usually runs with (`phantom-rs setup <problem>`).

use super::sections::{default_progress_every, default_restart_minutes};
use super::{MhdSection, PhysicsSection, Problem, RunSection, Scene, SideState, SnapshotFormat};
use sph_engine::TimestepChoice;
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_setup::LatticeKind;

impl Scene {
    /// A complete scene for `problem` at `resolution`, with the defaults the
    /// problem usually runs with (PHYSICS_REFERENCE §§2, 8).
    pub fn preset(problem: &str, resolution: Option<usize>) -> Option<Self> {
        if problem == "turbulence" {
            return Some(Self::turbulence(resolution.unwrap_or(32)));
        }
        if problem == "turbulence-subsonic" {
            return Some(Self::turbulence_subsonic(resolution.unwrap_or(32)));
        }
        if problem == "boss-bodenheimer" {
            return Some(Self::boss_bodenheimer(resolution.unwrap_or(30_000)));
        }
        if problem == "magnetised-collapse" {
            return Some(Self::magnetised_collapse(resolution.unwrap_or(30_000), 5.0));
        }
        let adiabatic = EquationOfState::Adiabatic { gamma: 5.0 / 3.0 };
        let (problem, eos, end_time) = match problem {
            "sod" => (
                Problem::Sod {
                    resolution: resolution.unwrap_or(128),
                    transverse_spacings: 10,
                    lattice: LatticeKind::Hexagonal,
                },
                adiabatic,
                0.2,
            ),
            "shock-tube" => (
                Problem::ShockTube {
                    resolution: resolution.unwrap_or(128),
                    left: SideState {
                        density: 1.0,
                        pressure: 1.0,
                        velocity: [0.0; 3],
                        magnetic_field: [0.0; 3],
                    },
                    right: SideState {
                        density: 0.125,
                        pressure: 0.1,
                        velocity: [0.0; 3],
                        magnetic_field: [0.0; 3],
                    },
                    transverse_spacings: 10,
                    lattice: LatticeKind::Hexagonal,
                },
                adiabatic,
                0.2,
            ),
            "sedov" => (
                Problem::Sedov {
                    cells: resolution.unwrap_or(32),
                    energy: 1.0,
                    density: 1.0,
                    lattice: LatticeKind::Cubic,
                    magnetic_field: [0.0; 3],
                },
                adiabatic,
                0.1,
            ),
            // PHANTOM's mhdblast: npartx 64 on its close-packed lattice is
            // 32 cells of two spacings.
            "blast" => (
                Problem::Blast {
                    cells: resolution.unwrap_or(32),
                    density: 1.0,
                    pressure: 1.0,
                    blast_pressure: 100.0,
                    radius: 0.125,
                    magnetic_field: [10.0 / 2f64.sqrt(), 0.0, 10.0 / 2f64.sqrt()],
                    lattice: LatticeKind::ClosePacked,
                },
                EquationOfState::Adiabatic { gamma: 1.4 },
                0.02,
            ),
            "kelvin-helmholtz" => (
                Problem::KelvinHelmholtz {
                    cells: resolution.unwrap_or(64),
                    thickness_cells: 8,
                    perturbation: 0.1,
                },
                adiabatic,
                2.0,
            ),
            "uniform" => (
                Problem::Uniform {
                    cells: resolution.unwrap_or(16),
                    density: 1.0,
                    velocity: [0.0; 3],
                    internal_energy: 1.0,
                    lattice: LatticeKind::Cubic,
                    magnetic_field: [0.0; 3],
                },
                EquationOfState::Isothermal { sound_speed: 1.0 },
                0.1,
            ),
            "brio-wu" => (
                Problem::BrioWu {
                    resolution: resolution.unwrap_or(256),
                    transverse_spacings: 10,
                    lattice: LatticeKind::Hexagonal,
                    smoothing: 1.0,
                },
                EquationOfState::Adiabatic { gamma: 2.0 },
                0.1,
            ),
            "alfven-wave" => (
                Problem::AlfvenWave {
                    cells_per_wavelength: resolution.unwrap_or(32),
                    transverse_cells: 8,
                    amplitude: 0.1,
                    pressure: 0.1,
                },
                adiabatic,
                1.0,
            ),
            "tensile-test" => (
                Problem::TensileTest {
                    cells: resolution.unwrap_or(8),
                    beta: 0.1,
                    jitter: 0.01,
                    seed: 1,
                },
                adiabatic,
                1.0,
            ),
            "orszag-tang" => (
                Problem::OrszagTang {
                    cells: resolution.unwrap_or(128),
                    layers: 16,
                },
                adiabatic,
                1.0,
            ),
            "mhd-rotor" => (
                Problem::MhdRotor {
                    cells: resolution.unwrap_or(128),
                    layers: 8,
                },
                EquationOfState::Adiabatic { gamma: 1.4 },
                0.15,
            ),
            "field-loop" => (
                Problem::FieldLoop {
                    cells: resolution.unwrap_or(32),
                    layers: 6,
                    jitter: 0.0,
                },
                adiabatic,
                2.0,
            ),
            // Self-gravitating spheres (G = M = R = 1): Evrard's collapse to
            // t = 3 (Springel 2005's and Price et al. 2018's end time), the
            // n = 1 polytrope for 10 dynamical times sqrt(R^3/GM).
            "evrard" => (
                Problem::Evrard {
                    particles: resolution.unwrap_or(10_000),
                },
                adiabatic,
                3.0,
            ),
            "polytrope" => (
                Problem::Polytrope {
                    particles: resolution.unwrap_or(10_000),
                },
                EquationOfState::Adiabatic { gamma: 2.0 },
                10.0,
            ),
            _ => return None,
        };
        let name = problem.type_name().to_string();
        let self_gravitating =
            matches!(problem, Problem::Evrard { .. } | Problem::Polytrope { .. });
        let mhd = problem.magnetised().then(MhdSection::default);
        let tube = problem.transverse_spacings().is_some();
        // PHANTOM's configuration for its shock-tube and MHD tests: the
        // quintic kernel at hfact 1.0 keeps a lattice at rest or in uniform
        // motion quiet (the cubic one's lattice modes grow, docs/validation.md
        // "Lattices at rest"), and the shock tubes use the Cullen-Dehnen
        // switch; the other problems keep the cubic kernel and alpha = 1.
        let kernel = if tube || problem.magnetised() {
            KernelChoice::QuinticM6
        } else {
            KernelChoice::default()
        };
        let viscosity = if tube {
            ViscositySwitch::CullenDehnen {
                alpha_min: 0.0,
                alpha_max: 1.0,
            }
        } else {
            ViscositySwitch::default()
        };
        Some(Scene {
            name,
            problem,
            mhd,
            driving: None,
            external: None,
            gravity: self_gravitating.then(sph_gravity::GravityParams::default),
            sinks: None,
            units: None,
            physics: PhysicsSection {
                eos,
                kernel,
                viscosity,
                ..PhysicsSection::default()
            },
            run: RunSection {
                end_time,
                max_dt: None,
                timesteps: TimestepChoice::default(),
                ev_every: 1,
                snapshot_every: None,
                final_snapshot: true,
                progress_every: default_progress_every(),
                restart_every_minutes: default_restart_minutes(),
                snapshot_format: SnapshotFormat::default(),
                compress: false,
            },
        })
    }

    /// Boss & Bodenheimer's (1979) rotating cloud as Burkert & Bodenheimer
    /// (1993) and Bate & Burkert (1997) ran it (`sph_setup::RotatingCloud`):
    /// M = 1 Msun, R = 5e16 cm as the code units (G = 1: a code time is
    /// 9.70e11 s, t_ff = pi/(2 sqrt 2) = 1.111 code times = 1.08e12 s),
    /// A = 0.1, beta = 0.16, PHANTOM's barotropic EOS (`ieos = 8`) with
    /// c_s = 1.66e4 cm/s (alpha = 0.26) and its critical densities;
    /// self-gravity; sinks above PHANTOM's default rho_crit = 1e-10 g/cm^3
    /// with r_acc = 5 au (a choice: the bar's fragments are ~100 au
    /// apart); to t = 1.5 t_ff in blocks (max_dt) of t_ff/50.
    pub fn boss_bodenheimer(particles: usize) -> Self {
        let mut scene = Self::preset("evrard", Some(particles)).expect("evrard is a preset");
        scene.name = "boss-bodenheimer".into();
        scene.problem = Problem::BossBodenheimer {
            particles,
            amplitude: 0.1,
            beta: 0.16,
        };
        let units = super::UnitsSection {
            length: super::Measure::Written("5e16 cm".into()),
            mass: super::Measure::Written("1 msun".into()),
        };
        let code = units.code_units().expect("the preset's units are valid");
        scene.units = Some(units);
        scene.physics.eos = EquationOfState::phantom_barotropic(&code, 1.66e4);
        scene.sinks = Some(sph_gravity::SinkParams {
            density_threshold: Some(1e-10 / code.density_cgs()),
            accretion_radius: 5.0 * sph_core::units::AU_CM / code.length_cm,
            ..sph_gravity::SinkParams::default()
        });
        let free_fall = std::f64::consts::PI / (2.0 * std::f64::consts::SQRT_2);
        scene.run.end_time = 1.5 * free_fall;
        // Blocks of t_ff/50: an .ev row (and a chance to synchronise) each.
        scene.run.max_dt = Some(free_fall / 50.0);
        scene
    }

    /// Price, Tricco & Bate's (2012) magnetised collapse to the first core
    /// (the seed's Fig. 1; `sph_setup::MagnetisedCollapse`), as PHANTOM's
    /// sphere-in-box set-up runs it: M = 1 Msun, R = 4e16 cm as the code
    /// units (G = 1: a code time is 6.94e11 s, t_ff = pi/(2 sqrt 2) = 1.111
    /// code times = 7.71e11 s = 2.44e4 yr), `particles` in the sphere, the
    /// gas periodic in the cube of side 4 R and gravity isolated in it
    /// (`[gravity] periodic = "isolated"`),
    /// mass-to-flux `mu` (infinity: no field and no `[mhd]`), Omega =
    /// 1.77e-13 rad/s, PHANTOM's barotropic EOS with c_s = 2.19e4 cm/s and
    /// the warm medium in pressure balance (`sph_hydro::eos::WarmMedium`),
    /// constrained cleaning with the Borve correction and a constant
    /// alpha_B = 1 resistivity (`[mhd]`'s defaults, PHANTOM's), self-gravity,
    /// sinks above PHANTOM's
    /// rho_crit = 1e-10 g/cm^3 with r_acc = 5 au (a choice, as the
    /// Boss-Bodenheimer preset's), to PHANTOM's t_max = 1.21 t_ff in blocks
    /// (max_dt) of its dtmax = t_ff/100, a snapshot every t_ff/50.
    pub fn magnetised_collapse(particles: usize, mu: f64) -> Self {
        let mut scene = Self::preset("evrard", Some(particles)).expect("evrard is a preset");
        scene.name = "magnetised-collapse".into();
        scene.problem = Problem::MagnetisedCollapse {
            particles,
            mu,
            density_contrast: 30.0,
            box_size: 4.0,
            angular_velocity: sph_setup::MagnetisedCollapse::PTB12_ANGULAR_VELOCITY,
        };
        let units = super::UnitsSection {
            length: super::Measure::Written("4e16 cm".into()),
            mass: super::Measure::Written("1 msun".into()),
        };
        let code = units.code_units().expect("the preset's units are valid");
        scene.units = Some(units);
        let cold_sound_speed = 2.19e4;
        let EquationOfState::Barotropic {
            sound_speed,
            critical_densities,
            gammas,
            ..
        } = EquationOfState::phantom_barotropic(&code, cold_sound_speed)
        else {
            unreachable!("phantom_barotropic is barotropic")
        };
        let medium_density = sph_setup::MagnetisedCollapse::sphere_density() / 30.0;
        scene.physics.eos = EquationOfState::Barotropic {
            sound_speed,
            critical_densities,
            gammas,
            warm_medium: Some(sph_hydro::eos::WarmMedium::pressure_balance(
                sound_speed,
                30.0,
                medium_density,
            )),
        };
        scene.mhd = mu.is_finite().then(MhdSection::default);
        // The periodic gas about an isolated cloud (PHANTOM's box).
        scene.gravity = Some(sph_gravity::GravityParams {
            periodic: sph_gravity::PeriodicGravity::Isolated,
            ..sph_gravity::GravityParams::default()
        });
        scene.sinks = Some(sph_gravity::SinkParams {
            density_threshold: Some(1e-10 / code.density_cgs()),
            accretion_radius: 5.0 * sph_core::units::AU_CM / code.length_cm,
            ..sph_gravity::SinkParams::default()
        });
        let free_fall = sph_setup::MagnetisedCollapse::free_fall_time();
        scene.run.end_time = 1.21 * free_fall;
        scene.run.max_dt = Some(free_fall / 100.0);
        scene.run.snapshot_every = Some(free_fall / 50.0);
        scene
    }

    /// Driven isothermal supersonic turbulence (Price & Federrath 2010;
    /// seed §III; PHYSICS_REFERENCE §9): a unit periodic box of `cells`^3
    /// particles at rest, c_s = 1, rho0 = 1, Cullen-Dehnen viscosity
    /// (alpha 0.05-1), solenoidal driving calibrated for Mach 10, to 20
    /// crossing times T = L/(2 M c_s) = 0.05 with a snapshot every 0.1 T.
    pub fn turbulence(cells: usize) -> Self {
        let mut scene = Self::preset("uniform", Some(cells)).expect("uniform is a preset");
        scene.name = "turbulence".into();
        scene.physics.viscosity = ViscositySwitch::CullenDehnen {
            alpha_min: 0.05,
            alpha_max: 1.0,
        };
        scene.driving = Some(sph_driving::DrivingParams::default());
        scene.run.end_time = 1.0;
        scene.run.snapshot_every = Some(0.005);
        scene.run.ev_every = 10;
        scene
    }

    /// Driven subsonic turbulence at Mach 0.3 (Price 2012, MNRAS 420, L33;
    /// seed §III.D, Fig. 4; PHYSICS_REFERENCE §10): as [`Scene::turbulence`]
    /// with the crossing time T = L/(2 M c_s) = 5/3 as the autocorrelation
    /// time, the energy scaled for M = 0.3, and the Cullen-Dehnen switch
    /// from alpha = 0 (the switch is what lets an inertial range appear), to
    /// 10 T with a snapshot every 0.1 T.
    pub fn turbulence_subsonic(cells: usize) -> Self {
        let mut scene = Self::turbulence(cells);
        scene.name = "turbulence-subsonic".into();
        scene.physics.viscosity = ViscositySwitch::CullenDehnen {
            alpha_min: 0.0,
            alpha_max: 1.0,
        };
        let crossing = 1.0 / (2.0 * 0.3);
        scene.driving = Some(sph_driving::DrivingParams {
            decay_time: crossing,
            energy: sph_driving::DrivingParams::MACH_0_3_ENERGY,
            update_interval: crossing / 5.0,
            ..sph_driving::DrivingParams::default()
        });
        scene.run.end_time = 10.0 * crossing;
        scene.run.snapshot_every = Some(0.1 * crossing);
        scene
    }

    /// The problem names [`Scene::preset`] knows.
    pub const PRESETS: [&'static str; 18] = [
        "turbulence",
        "turbulence-subsonic",
        "sod",
        "shock-tube",
        "sedov",
        "blast",
        "kelvin-helmholtz",
        "uniform",
        "brio-wu",
        "alfven-wave",
        "tensile-test",
        "orszag-tang",
        "mhd-rotor",
        "field-loop",
        "evrard",
        "polytrope",
        "boss-bodenheimer",
        "magnetised-collapse",
    ];
}
