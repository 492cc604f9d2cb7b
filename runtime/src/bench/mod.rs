//! The benchmark behind `fastmpc bench`: one MPC step (K Newton iterations
//! from a warm start) of the generated solvers against the reference solver,
//! Clarabel, OSQP and tinympc-rs on the same problems.
//!
//! - [`problems`]: the bench problems (the axis model at T = 10, 20, 30, 60,
//!   the planar model at T = 20, the masses at T = 30) and their solvers;
//! - [`instances`]: a fixed closed-loop sequence of realistic instances per
//!   problem, which every solver replays in order (so its warm start is its
//!   own solution of the previous step);
//! - [`solvers`]: one [`solvers::StepSolver`] per row of the table;
//! - [`timing`]: the interleaved measurement, medians;
//! - [`callgrind`]: instructions per step under valgrind;
//! - [`report`]: the table, the JSON and the derived ratios.

pub mod callgrind;
pub mod generated;
pub mod instances;
pub mod problems;
pub mod report;
pub mod solvers;
pub mod timing;
pub mod violation;
