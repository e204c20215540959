//! The host-side integration tests of railgreen: table kernel vs direct
//! convolution vs FE, the kernel on the Cortex-M7 and from C, the onboard
//! estimator, the speed-scheduled kernel.
//!
//! One module per file and one test binary for all of them: one link
//! instead of one per file, and the harness runs every file's tests in
//! parallel. Run one file's tests by its module path, e.g.
//! `cargo test --workspace --test integration kernel_vs_fe::`.

mod c_abi;
mod contact_vs_fe;
mod estimate_bounds;
mod estimator;
mod firmware;
mod kernel_vs_direct;
mod kernel_vs_fe;
mod load_positions;
mod modal_tail;
mod module_graph;
mod speed_profile;
mod static_deflection;
