//! fastmpc-control: the on-board part of the paper's control scheme (Fig. 1)
//! that runs every control step: convexification ([`orthogonal`], section
//! II.A; [`polygon`], section II.B), state estimation ([`estimator`]), the
//! disturbance estimate ([`disturbance`]) and the MPC loop ([`controller`])
//! over any solver implementing [`mpc::Mpc`]; [`adapter`] adapts every
//! generated solver module to it (and to the runtime and the bench).
//! For linear time-varying MPC of a nonlinear vehicle: the quadrotor's
//! rigid body ([`quadrotor`]) and its linearisation along the last plan
//! into one `A(k)`, `B(k)` per stage ([`rti`]).
//!
//! `no_std`, no allocation per step (fixed-size arrays; obstacles are
//! borrowed slices), and no dependency on the generator, the QP solvers used
//! as references or the plotting crates.
#![no_std]
// Matrix and vector formulas read best with explicit indices.
#![allow(clippy::needless_range_loop)]

pub mod adapter;
pub mod config;
pub mod controller;
pub mod disturbance;
pub mod estimator;
mod generated_solver;
pub mod geometry;
pub mod linalg;
pub mod map;
pub mod math;
pub mod mpc;
pub mod orthogonal;
pub mod polygon;
pub mod quadrotor;
pub mod route;
pub mod rti;
pub mod vehicle;

pub use adapter::{GeneratedSolver, LoopSolver};
pub use config::ConfigError;
pub use controller::{
    ControllerConfig, Formulation, OrthogonalController, PolygonController, StepReport,
};
pub use geometry::{HalfPlane, Rect, Segment, Vec2};
pub use map::FaceMap;
pub use mpc::{AxisMpc, Mpc, PlanarMpc, Polytopes, PositionBounds, Setup, SolveStatus};
pub use route::{Carrot, RouteConfig, RoutePlanner, RouteStatus};
