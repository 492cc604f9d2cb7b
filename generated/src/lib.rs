//! Fast MPC solvers generated from `generated/models/*.toml` by
//! fastmpc-codegen's build-script API: one module per spec, named by its
//! `name` (`ardrone_axis`, `ardrone_planar`, `crazyflie`, `crazyflie_t20`,
//! `masses`), each `no_std`, with no allocation, no `unsafe`, fixed-size
//! arrays and bounded loops only.
//!
//! `for_each_model!(path::to::callback)` calls `callback!` once with every
//! module, in file-name order, one entry each:
//! `name { f64: $crate::name, f32: $crate::f32::name, params: kind }`.
//! `kind` says what the module's `Params` takes besides `x0`, `w` and one
//! `target` state: `bounds` (its run-time bounds only), `polytope` (and one
//! polytope group, `polytope0_a`, `polytope0_b`), or `other` (more arrives
//! at run time: a per-stage target, weights or matrices, which the
//! fixed-target adapter of `fastmpc-control` does not take). The
//! controller's, the runtime's and the bench's solver adapters iterate it,
//! so a spec added to `models/` is in every one of them with no list edited
//! by hand.
#![no_std]
#![forbid(unsafe_code)]

// `build.rs` lists `models/`: a spec added there is a module here.
include!(concat!(env!("OUT_DIR"), "/models.rs"));

// `for_each_model!`, written by `build.rs` from the specs themselves.
include!(concat!(env!("OUT_DIR"), "/list.rs"));

/// The same solvers in single precision (`solver.precision = "f32"`): for
/// single-precision FPUs (Cortex-M4F), checked bit for bit against the
/// interpreter in f32 and measured against the f64 solvers.
pub mod f32 {
    include!(concat!(env!("OUT_DIR"), "/f32/models.rs"));
}

/// `(spec, text)` of each f64 module, as the build script generated and
/// this crate compiled it, so a test can check the text is what the
/// generator prints now (tests/tests/suite/rust_snapshot.rs). Constants only:
/// nothing of it is in a binary that does not read it.
#[doc(hidden)]
pub mod sources {
    include!(concat!(env!("OUT_DIR"), "/sources.rs"));
}
