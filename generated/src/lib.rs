//! Fast MPC solvers generated from `generated/models/*.toml` by
//! fastmpc-codegen's build-script API: one module per spec, named by its
//! `name` (`ardrone_axis`, `ardrone_planar`, `crazyflie`, `crazyflie_t20`,
//! `masses`), each `no_std`, with no allocation, no `unsafe`, fixed-size
//! arrays and bounded loops only.
#![no_std]
#![forbid(unsafe_code)]

// `build.rs` lists `models/`: a spec added there is a module here.
include!(concat!(env!("OUT_DIR"), "/models.rs"));
