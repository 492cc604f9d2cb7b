//! The generated Rust solvers of the axis model at the bench-only horizons
//! (T = 10, 30, 60) and of every shipped spec with each factorisation named
//! (`<name>_schur`, `<name>_riccati`), written by `runtime/bench/build.rs`
//! as `fastmpc_codegen::Builder` writes them for the `fastmpc-generated`
//! crate. The shipped specs as they are come from `fastmpc_generated`. The
//! bench uses a part of each module's API only.
#![allow(dead_code)]

include!(concat!(env!("OUT_DIR"), "/ardrone_axis_t10.rs"));
include!(concat!(env!("OUT_DIR"), "/ardrone_axis_t30.rs"));
include!(concat!(env!("OUT_DIR"), "/ardrone_axis_t60.rs"));
include!(concat!(env!("OUT_DIR"), "/ardrone_axis_schur.rs"));
include!(concat!(env!("OUT_DIR"), "/ardrone_axis_riccati.rs"));
include!(concat!(env!("OUT_DIR"), "/ardrone_planar_schur.rs"));
include!(concat!(env!("OUT_DIR"), "/ardrone_planar_riccati.rs"));
include!(concat!(env!("OUT_DIR"), "/masses_schur.rs"));
include!(concat!(env!("OUT_DIR"), "/masses_riccati.rs"));
include!(concat!(env!("OUT_DIR"), "/crazyflie_schur.rs"));
include!(concat!(env!("OUT_DIR"), "/crazyflie_riccati.rs"));
include!(concat!(env!("OUT_DIR"), "/crazyflie_t20_schur.rs"));
include!(concat!(env!("OUT_DIR"), "/crazyflie_t20_riccati.rs"));
