//! Fast MPC solvers generated from `generated/models/*.toml` by
//! fastmpc-codegen's build-script API: `no_std`, no allocation, no `unsafe`,
//! fixed-size arrays and bounded loops only.
#![no_std]
#![forbid(unsafe_code)]

include!(concat!(env!("OUT_DIR"), "/ardrone_axis.rs"));
include!(concat!(env!("OUT_DIR"), "/ardrone_planar.rs"));
include!(concat!(env!("OUT_DIR"), "/masses.rs"));
