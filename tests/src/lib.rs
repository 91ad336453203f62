//! Workspace-level validation for phantom-rs: tests that span several crates
//! (kernels + neighbour search + lattices today; exact Riemann solvers and the
//! shock-tube, Sedov and MHD suites as the engine lands). The tests live in
//! `tests/tests/*.rs` and run in the optimised test profile.
