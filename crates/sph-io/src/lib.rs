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
//! * [`fields`]: the one field registry every format is written from.
//! * [`snapshot`]: HDF5 snapshots in the GADGET-HDF5 layout (yt opens them)
//!   and restart files (the same layout plus `/Restart`).
//! * [`phantom`]: PHANTOM's native dump format, read and written (splash and
//!   sarracen open what it writes).
//! * [`gadget_ic`]: initial-condition files in the GADGET-HDF5 layout that
//!   SWIFT, GIZMO and GADGET set-up tools write, read.
//! * [`atomic`]: every file is replaced atomically (temporary name, fsync,
//!   rename), so a killed run never leaves a half-written file under a final
//!   name.
//!
//! ```
//! use sph_io::scene::{Problem, Scene};
//! let scene = Scene::parse("name = \"sod\"\n[problem]\ntype = \"sod\"\nresolution = 64\n[run]\nend_time = 0.2\n").unwrap();
//! assert!(matches!(scene.problem, Problem::Sod { resolution: 64, .. }));
//! let err = Scene::parse("name = \"x\"\n[problem]\ntype = \"sod\"\nresolution = 64\n[run]\nend_tme = 0.2\n").unwrap_err();
//! assert!(err.to_string().contains("end_tme") && err.to_string().contains("line 6"), "{err}");
//! ```

pub mod atomic;
pub mod ev;
pub mod fields;
pub mod gadget_ic;
pub mod phantom;
pub mod scene;
mod sink_datasets;
pub mod snapshot;

pub use scene::{Scene, SceneError};
