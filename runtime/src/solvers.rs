//! Which solvers the runtime flies with, and a timing wrapper.
//!
//! Until the generated modules (`fastmpc_generated::{ardrone_axis,
//! ardrone_planar}`) exist, the flights use the reference solver through
//! [`crate::reference_adapter`]. Switching is this file only: point
//! [`AxisSolver`] and [`PlanarSolver`] at the wrappers of
//! [`crate::generated_adapter`].

use std::time::{Duration, Instant};

use fastmpc_control::mpc::{Model, Mpc, Setup, SolveStatus};

use crate::reference_adapter::{ReferenceAxis, ReferencePlanar, axis_problem, planar_problem};

/// Horizon of the shipped specs.
pub const HORIZON: usize = 20;

/// The per-axis solver the flights use.
pub type AxisSolver = ReferenceAxis<HORIZON>;
/// The planar solver the flights use.
pub type PlanarSolver = ReferencePlanar<HORIZON>;
/// Named in reports.
pub const SOLVER_NAME: &str = "reference solver (run-time sizes)";

pub fn axis_solver() -> AxisSolver {
    ReferenceAxis::new(&axis_problem()).expect("the shipped axis spec fits the axis loop")
}

pub fn planar_solver() -> PlanarSolver {
    ReferencePlanar::new(&planar_problem()).expect("the shipped planar spec fits the planar loop")
}

/// A per-axis solver whose Newton iteration count is set at run time
/// (the paper's Fig. 7 study).
pub fn axis_solver_with_iterations(iterations: usize) -> ReferenceAxis<HORIZON> {
    let mut s =
        ReferenceAxis::new(&axis_problem()).expect("the shipped axis spec fits the axis loop");
    s.set_iterations(iterations);
    s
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
