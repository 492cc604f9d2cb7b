//! Fast MPC solvers generated from `generated/models/*.toml` by
//! fastmpc-codegen's build-script API: `no_std`, no allocation, no `unsafe`,
//! fixed-size arrays and bounded loops only.
#![no_std]
#![forbid(unsafe_code)]

include!(concat!(env!("OUT_DIR"), "/ardrone_axis.rs"));
include!(concat!(env!("OUT_DIR"), "/ardrone_planar.rs"));
include!(concat!(env!("OUT_DIR"), "/masses.rs"));

/// The text of each module as the build script generated and this crate
/// compiled it, so a test can check it is what the generator prints now
/// (tests/tests/rust_snapshot.rs). Constants: nothing of it is in a binary
/// that does not read it.
#[doc(hidden)]
pub mod sources {
    pub const ARDRONE_AXIS: &str = include_str!(concat!(env!("OUT_DIR"), "/ardrone_axis.rs"));
    pub const ARDRONE_PLANAR: &str = include_str!(concat!(env!("OUT_DIR"), "/ardrone_planar.rs"));
    pub const MASSES: &str = include_str!(concat!(env!("OUT_DIR"), "/masses.rs"));
}
