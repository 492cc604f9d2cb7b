//! The one place that picks the solver a flight uses.
//!
//! [`SolverKind`] names the implementations; [`SolverChoice`] (a kind and
//! an optional Newton iteration count) makes the per-axis and planar
//! solvers, as [`AxisSolver`] and [`PlanarSolver`]: enums over the
//! implementations that themselves implement the control loop's
//! [`Mpc`] trait, so the flight code is the same whichever flies. Adding an
//! implementation (issue 10's f32 solvers) is one variant here and one arm
//! in `dispatch!` (the macro below).
//!
//! - [`generated`]: the generated modules (`fastmpc_generated::{ardrone_axis,
//!   ardrone_planar}`) through the adapter of `fastmpc-control`
//!   (`fastmpc_control::adapter`).
//! - [`reference`][mod@reference]: `fastmpc_codegen::reference::ReferenceSolver` (run-time
//!   sizes) on the same shipped specs; it equals the generated solvers bit
//!   for bit, so flights with it are a cross-check.

pub mod generated;
pub mod reference;

use std::time::{Duration, Instant};

use fastmpc_control::mpc::{AxisMpc, Model, Mpc, PlanarMpc, Setup, SolveStatus};

use generated::{GeneratedAxis, GeneratedAxisF32, GeneratedPlanar, GeneratedPlanarF32};
use reference::{ReferenceAxis, ReferencePlanar};

/// Runs `$body` with `$s` bound to the implementation inside a solver enum.
macro_rules! dispatch {
    ($solver:expr, $s:ident => $body:expr) => {
        match $solver {
            AxisOrPlanar::Generated($s) => $body,
            AxisOrPlanar::GeneratedF32($s) => $body,
            AxisOrPlanar::Reference($s) => $body,
        }
    };
}

/// Horizon of the shipped specs.
pub const HORIZON: usize = fastmpc_generated::ardrone_axis::HORIZON;

/// Most Newton iterations a flight may ask for (both kinds take the same).
pub const MAX_ITERATIONS: usize = fastmpc_generated::ardrone_axis::MAX_ITERATIONS;

/// Which implementation a flight uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SolverKind {
    /// The generated modules (the default).
    Generated,
    /// The same specs generated in f32 (`fastmpc_generated::f32`); the
    /// controller around them stays f64.
    GeneratedF32,
    /// The reference solver (run-time sizes), for cross-checks.
    Reference,
}

impl SolverKind {
    /// The CLI's and the JSON's name: `generated`, `reference`.
    pub fn key(self) -> &'static str {
        match self {
            SolverKind::Generated => "generated",
            SolverKind::GeneratedF32 => "generated-f32",
            SolverKind::Reference => "reference",
        }
    }

    /// What it is, for the table's header.
    pub fn describe(self) -> &'static str {
        match self {
            SolverKind::Generated => "generated (fastmpc_generated::ardrone_axis, ardrone_planar)",
            SolverKind::GeneratedF32 => {
                "generated in f32 (fastmpc_generated::f32::ardrone_axis, ardrone_planar)"
            }
            SolverKind::Reference => "reference (fastmpc_codegen::reference::ReferenceSolver)",
        }
    }
}

/// The solvers a flight asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolverChoice {
    pub kind: SolverKind,
    /// Newton iterations per solve, 1 to [`MAX_ITERATIONS`]; `None`: the spec's.
    pub iterations: Option<usize>,
}

impl SolverChoice {
    pub const GENERATED: SolverChoice = SolverChoice {
        kind: SolverKind::Generated,
        iterations: None,
    };

    pub fn new(kind: SolverKind) -> SolverChoice {
        SolverChoice {
            kind,
            iterations: None,
        }
    }

    fn check_iterations(&self) -> Result<(), String> {
        match self.iterations {
            Some(n) if n == 0 || n > MAX_ITERATIONS => Err(format!(
                "expected 1 to {MAX_ITERATIONS} Newton iterations, found {n}"
            )),
            _ => Ok(()),
        }
    }

    /// A per-axis solver (`ardrone_axis`) of this kind.
    pub fn axis(&self) -> Result<AxisSolver, String> {
        self.check_iterations()?;
        let mut solver = match self.kind {
            SolverKind::Generated => AxisSolver::Generated(GeneratedAxis::new()),
            SolverKind::GeneratedF32 => AxisSolver::GeneratedF32(GeneratedAxisF32::new()),
            SolverKind::Reference => {
                AxisSolver::Reference(ReferenceAxis::new(&reference::axis_problem())?)
            }
        };
        if let Some(n) = self.iterations {
            dispatch!(&mut solver, s => s.set_iterations(n)).map_err(|e| e.to_string())?;
        }
        Ok(solver)
    }

    /// The planar solver (`ardrone_planar`) of this kind.
    pub fn planar(&self) -> Result<PlanarSolver, String> {
        self.check_iterations()?;
        let mut solver = match self.kind {
            SolverKind::Generated => PlanarSolver::Generated(GeneratedPlanar::new()),
            SolverKind::GeneratedF32 => PlanarSolver::GeneratedF32(GeneratedPlanarF32::new()),
            SolverKind::Reference => {
                PlanarSolver::Reference(ReferencePlanar::new(&reference::planar_problem())?)
            }
        };
        if let Some(n) = self.iterations {
            dispatch!(&mut solver, s => s.set_iterations(n)).map_err(|e| e.to_string())?;
        }
        Ok(solver)
    }
}

/// The per-axis solver of a flight.
pub type AxisSolver = AxisOrPlanar<GeneratedAxis, GeneratedAxisF32, ReferenceAxis<HORIZON>>;
/// The planar solver of a flight.
pub type PlanarSolver = AxisOrPlanar<GeneratedPlanar, GeneratedPlanarF32, ReferencePlanar<HORIZON>>;

/// One solver of any kind (see [`AxisSolver`], [`PlanarSolver`]).
#[derive(Debug, Clone)]
pub enum AxisOrPlanar<G, F, R> {
    Generated(G),
    GeneratedF32(F),
    Reference(R),
}

impl<G, F, R> AxisOrPlanar<G, F, R> {
    /// Which implementation this is.
    pub fn kind(&self) -> SolverKind {
        match self {
            AxisOrPlanar::Generated(_) => SolverKind::Generated,
            AxisOrPlanar::GeneratedF32(_) => SolverKind::GeneratedF32,
            AxisOrPlanar::Reference(_) => SolverKind::Reference,
        }
    }
}

impl<const NX: usize, const NU: usize, const NY: usize, C, G, F, R> Mpc<NX, NU, NY, HORIZON>
    for AxisOrPlanar<G, F, R>
where
    G: Mpc<NX, NU, NY, HORIZON, Constraints = C>,
    F: Mpc<NX, NU, NY, HORIZON, Constraints = C>,
    R: Mpc<NX, NU, NY, HORIZON, Constraints = C>,
{
    type Constraints = C;

    fn model(&self) -> &Model<NX, NU, NY> {
        dispatch!(self, s => s.model())
    }

    fn target_state(&self, setpoint: &[f64; NY], w: &[f64; NX]) -> [f64; NX] {
        dispatch!(self, s => s.target_state(setpoint, w))
    }

    fn solve(&mut self, setup: &Setup<NX>, constraints: &C) -> SolveStatus {
        dispatch!(self, s => s.solve(setup, constraints))
    }

    fn inputs(&self) -> &[[f64; NU]; HORIZON] {
        dispatch!(self, s => s.inputs())
    }

    fn states(&self) -> &[[f64; NX]; HORIZON] {
        dispatch!(self, s => s.states())
    }

    fn reset(&mut self) {
        dispatch!(self, s => s.reset())
    }
}

// The enums are the loop's solver types (checked when this compiles).
const _: fn() = || {
    fn axis<S: AxisMpc<HORIZON>>() {}
    fn planar<S: PlanarMpc<HORIZON>>() {}
    axis::<AxisSolver>();
    planar::<PlanarSolver>();
};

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
