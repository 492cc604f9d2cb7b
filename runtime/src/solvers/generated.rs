//! The generated solver modules behind the control loop's traits: one
//! module here per module of `fastmpc_generated` with fixed target (its
//! list, `for_each_model!`), each with the adapters `F64` and `F32`
//! (`fastmpc_control::generated_solvers!`), and the loop's solvers made of
//! the two a flight uses.

use fastmpc_control::LoopSolver;
use fastmpc_control::mpc::{AXIS_NX, PLANAR_NX};

use super::HORIZON;

fastmpc_generated::for_each_model!(fastmpc_control::generated_solvers);

/// `ardrone_axis` in f64, as the loop's per-axis solver.
pub type GeneratedAxis = LoopSolver<ardrone_axis::F64, AXIS_NX, 1, 1, HORIZON>;
/// `ardrone_planar` in f64, as the loop's planar solver.
pub type GeneratedPlanar = LoopSolver<ardrone_planar::F64, PLANAR_NX, 2, 2, HORIZON>;
// The same specs generated in f32; the loop's model stays the f64 module's.
pub type GeneratedAxisF32 = LoopSolver<ardrone_axis::F32, AXIS_NX, 1, 1, HORIZON>;
pub type GeneratedPlanarF32 = LoopSolver<ardrone_planar::F32, PLANAR_NX, 2, 2, HORIZON>;
