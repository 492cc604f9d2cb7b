//! Fast MPC solvers generated from `generated/models/*.toml` by
//! fastmpc-codegen's build-script API: one module per spec, named by its
//! `name` (`ardrone_axis`, `ardrone_planar`, `crazyflie`, `crazyflie_t20`,
//! `masses`), each `no_std`, with no allocation, no `unsafe`, fixed-size
//! arrays and bounded loops only.
#![no_std]
#![forbid(unsafe_code)]

// `build.rs` lists `models/`: a spec added there is a module here.
include!(concat!(env!("OUT_DIR"), "/models.rs"));

/// The same solvers in single precision (`solver.precision = "f32"`): for
/// single-precision FPUs (Cortex-M4F), checked bit for bit against the
/// interpreter in f32 and measured against the f64 solvers.
pub mod f32 {
    include!(concat!(env!("OUT_DIR"), "/f32/models.rs"));
}

/// `(spec, text)` of each f64 module, as the build script generated and
/// this crate compiled it, so a test can check the text is what the
/// generator prints now (tests/tests/rust_snapshot.rs). Constants only:
/// nothing of it is in a binary that does not read it.
#[doc(hidden)]
pub mod sources {
    include!(concat!(env!("OUT_DIR"), "/sources.rs"));
}
