//! Which solvers the runtime flies with, and a timing wrapper.
//!
//! The flights use the generated modules (`fastmpc_generated::{ardrone_axis,
//! ardrone_planar}`) through [`crate::generated_adapter`]. The reference
//! solver ([`crate::reference_adapter`]) implements the same traits; pointing
//! the aliases below at it is all it takes to fly with it instead.

use std::time::{Duration, Instant};

use fastmpc_control::mpc::{Model, Mpc, Setup, SolveStatus};

use crate::generated_adapter::{GeneratedAxis, GeneratedPlanar};
use crate::reference_adapter::{ReferenceAxis, ReferencePlanar, axis_problem, planar_problem};

/// Horizon of the shipped specs.
pub const HORIZON: usize = fastmpc_generated::ardrone_axis::HORIZON;

/// The per-axis solver the flights use.
pub type AxisSolver = GeneratedAxis;
/// The planar solver the flights use.
pub type PlanarSolver = GeneratedPlanar;
/// Named in reports.
pub const SOLVER_NAME: &str = "generated (fastmpc_generated::ardrone_axis, ardrone_planar)";

pub fn axis_solver() -> AxisSolver {
    GeneratedAxis::new()
}

pub fn planar_solver() -> PlanarSolver {
    GeneratedPlanar::new()
}

/// A per-axis solver doing `iterations` Newton iterations per solve
/// (the paper's Fig. 7 study).
pub fn axis_solver_with_iterations(iterations: usize) -> AxisSolver {
    let mut s = GeneratedAxis::new();
    s.set_iterations(iterations);
    s
}

/// Which implementation a flight uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolverKind {
    /// The generated modules (the default).
    Generated,
    /// The reference solver (run-time sizes), for cross-checks.
    Reference,
}

impl SolverKind {
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::Generated => SOLVER_NAME,
            SolverKind::Reference => "reference (fastmpc_codegen::reference::ReferenceSolver)",
        }
    }
}

pub fn reference_axis_solver() -> ReferenceAxis<HORIZON> {
    ReferenceAxis::new(&axis_problem()).expect("the shipped axis spec fits the axis loop")
}

pub fn reference_planar_solver() -> ReferencePlanar<HORIZON> {
    ReferencePlanar::new(&planar_problem()).expect("the shipped planar spec fits the planar loop")
}

/// Wraps a solver and adds up the wall-clock time of its solves.
#[derive(Debug, Clone)]
pub struct Timed<S> {
    pub inner: S,
    elapsed: Duration,
}

impl<S> Timed<S> {
    pub fn new(inner: S) -> Self {
        Timed {
            inner,
            elapsed: Duration::ZERO,
        }
    }

    /// Time spent solving since the last call.
    pub fn take_elapsed(&mut self) -> Duration {
        std::mem::take(&mut self.elapsed)
    }
}

impl<const NX: usize, const NU: usize, const NY: usize, const H: usize, S: Mpc<NX, NU, NY, H>>
    Mpc<NX, NU, NY, H> for Timed<S>
{
    type Constraints = S::Constraints;

    fn model(&self) -> &Model<NX, NU, NY> {
        self.inner.model()
    }

    fn target_state(&self, setpoint: &[f64; NY], w: &[f64; NX]) -> [f64; NX] {
        self.inner.target_state(setpoint, w)
    }

    fn solve(&mut self, setup: &Setup<NX>, constraints: &Self::Constraints) -> SolveStatus {
        let start = Instant::now();
        let status = self.inner.solve(setup, constraints);
        self.elapsed += start.elapsed();
        status
    }

    fn inputs(&self) -> &[[f64; NU]; H] {
        self.inner.inputs()
    }

    fn states(&self) -> &[[f64; NX]; H] {
        self.inner.states()
    }

    fn reset(&mut self) {
        self.inner.reset()
    }
}
