//! The generated Rust solvers of the axis model at the bench-only horizons
//! (T = 10, 30, 60), written by `runtime/bench/build.rs` with the same
//! `fastmpc_codegen::Builder` the `fastmpc-generated` crate uses. The
//! shipped ones (`ardrone_axis` at T = 20, `ardrone_planar`, `masses`) come
//! from `fastmpc_generated`. The bench uses a part of each module's API only.
#![allow(dead_code)]

include!(concat!(env!("OUT_DIR"), "/ardrone_axis_t10.rs"));
include!(concat!(env!("OUT_DIR"), "/ardrone_axis_t30.rs"));
include!(concat!(env!("OUT_DIR"), "/ardrone_axis_t60.rs"));
