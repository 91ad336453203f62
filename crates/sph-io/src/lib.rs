//! Input and output for phantom-rs.
//!
//! * [`scene`]: the scene file, a TOML document that fully describes a run
//!   (problem, resolution, kernel, equation of state, dissipation, end time,
//!   output cadence). Every key is checked when it is read: an unknown or
//!   mistyped key, a wrong type or an impossible value is a [`SceneError`]
//!   that names the key and its line.
//! * [`ev`]: the `.ev` time series of global diagnostics, one header line
//!   naming the columns, as PHANTOM writes it (so `splash -ev` plots it).
//!
//! * [`phantom`]: a reader for PHANTOM's native dump format.
//!
//! * [`fields`]: the one field registry every format is written from.
//! * [`snapshot`]: HDF5 snapshots in the GADGET-HDF5 layout (yt opens them),
//!   written atomically.
//!
//! Restarts, signals and PHANTOM-format export arrive with the rest of the
//! snapshot issue.
//!
//! ```
//! use sph_io::scene::{Problem, Scene};
//! let scene = Scene::parse("name = \"sod\"\n[problem]\ntype = \"sod\"\nresolution = 64\n[run]\nend_time = 0.2\n").unwrap();
//! assert!(matches!(scene.problem, Problem::Sod { resolution: 64, .. }));
//! let err = Scene::parse("name = \"x\"\n[problem]\ntype = \"sod\"\nresolution = 64\n[run]\nend_tme = 0.2\n").unwrap_err();
//! assert!(err.to_string().contains("end_tme") && err.to_string().contains("line 6"), "{err}");
//! ```

pub mod ev;
pub mod fields;
pub mod phantom;
pub mod scene;
pub mod snapshot;

pub use scene::{Scene, SceneError};
