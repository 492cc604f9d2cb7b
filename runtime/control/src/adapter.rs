//! One adapter for every generated solver module: the [`GeneratedSolver`]
//! trait, what the control loop ([`LoopSolver`]), the runtime's solver
//! choice and the bench's Rust rows use of a module.
//!
//! [`crate::generated_solver!`] implements it for one module;
//! `fastmpc_generated::for_each_model!(fastmpc_control::generated_solvers)`
//! for every module the generated crate has, so no crate lists them by hand.
//! The control crate still depends on no generated code: the macros assume
//! only the generator's module API (see [`crate::generated_solver!`]).

use crate::config::ConfigError;
use crate::mpc::{
    AXIS_NX, Model, Mpc, PLANAR_NX, Polytopes, PositionBounds, Setup, SolveStatus, StatusCode,
};
use crate::polygon::FACES;

/// A generated solver module with fixed target: state `NX`, decisions
/// `NU`, outputs `NY`, horizon `H`, its reals (f64 or f32) converted to and
/// from f64 at this interface (rounded once on the way in, widened exactly
/// on the way out).
pub trait GeneratedSolver<const NX: usize, const NU: usize, const NY: usize, const H: usize> {
    /// The spec's Newton iterations per solve, and the most a solve takes.
    const ITERATIONS: usize;
    const MAX_ITERATIONS: usize;
    /// The module's counted flops: one iteration, one solve at `ITERATIONS`.
    const FLOPS_PER_ITERATION: usize;
    const FLOPS_PER_SOLVE: usize;
    /// The run-time bound fields, in the order [`GeneratedSolver::set_bound`] numbers them.
    const BOUND_NAMES: &'static [&'static str];

    /// The module's `Params` and `Status`.
    type Params: Copy;
    type Status: Copy;

    /// A zeroed workspace: the first solve starts cold.
    fn new() -> Self;
    /// Forget the warm start.
    fn reset(&mut self);

    /// The loop's model in f64 (an f32 module's is its f64 twin's: the
    /// spec's numbers, not their rounding).
    fn model() -> &'static Model<NX, NU, NY>;
    /// Eq. 10: the target state for a position setpoint and disturbance estimate.
    fn target_state(setpoint: &[f64; NY], w: &[f64; NX]) -> [f64; NX];

    /// `Params` with `x0`, `w` and `target`, every run-time row zero.
    fn params(x0: &[f64; NX], w: &[f64; NX], target: &[f64; NX]) -> Self::Params;
    /// Run-time bound `slot` (of [`GeneratedSolver::BOUND_NAMES`]) to
    /// `value`; false (nothing set) when there is no such slot.
    fn set_bound(params: &mut Self::Params, slot: usize, value: f64) -> bool;
    /// Row `row` of stage `stage` (0..H) of the polytope group: `a . p <= b`;
    /// false (nothing set) when the module has no such row or `a` has
    /// another length than the group's states.
    fn set_polytope_row(
        params: &mut Self::Params,
        stage: usize,
        row: usize,
        a: &[f64],
        b: f64,
    ) -> bool;

    /// One solve of `iterations` Newton iterations (at most
    /// `MAX_ITERATIONS`), warm-started from the last.
    fn solve(&mut self, params: &Self::Params, iterations: usize) -> Self::Status;
    /// A module's status as the loop reads it.
    fn status(status: &Self::Status) -> SolveStatus;
    /// Planned input changes du(0..H) of the last solve.
    fn inputs(&self) -> [[f64; NU]; H];
    /// Predicted states x(1..=H) of the last solve.
    fn states(&self) -> [[f64; NX]; H];
}

/// A generated solver behind the loop's [`Mpc`]: per-axis
/// ([`crate::mpc::AxisMpc`], run-time bounds `lower_p`, `upper_p`) or
/// planar ([`crate::mpc::PlanarMpc`], one polytope group of
/// [`FACES`] rows on the positions). The plan is copied out in f64 after
/// each solve; every solve runs [`LoopSolver::iterations`] Newton iterations.
#[derive(Clone, Debug)]
pub struct LoopSolver<S, const NX: usize, const NU: usize, const NY: usize, const H: usize> {
    solver: S,
    inputs: [[f64; NU]; H],
    states: [[f64; NX]; H],
    iterations: usize,
}

impl<S, const NX: usize, const NU: usize, const NY: usize, const H: usize>
    LoopSolver<S, NX, NU, NY, H>
where
    S: GeneratedSolver<NX, NU, NY, H>,
{
    /// A cold solver at the spec's iterations.
    pub fn new() -> Self {
        LoopSolver {
            solver: S::new(),
            inputs: [[0.0; NU]; H],
            states: [[0.0; NX]; H],
            iterations: S::ITERATIONS,
        }
    }

    /// Newton iterations per solve from now on, 1 to `MAX_ITERATIONS`
    /// (anything else is refused and changes nothing).
    pub fn set_iterations(&mut self, iterations: usize) -> Result<(), ConfigError> {
        if iterations == 0 || iterations > S::MAX_ITERATIONS {
            return Err(ConfigError {
                field: "set_iterations",
                expected: "1 to the module's MAX_ITERATIONS Newton iterations",
            });
        }
        self.iterations = iterations;
        Ok(())
    }

    /// Newton iterations per solve.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The solve of both shapes once their rows are in `params`.
    fn solve_params(&mut self, params: &S::Params) -> SolveStatus {
        let status = self.solver.solve(params, self.iterations);
        self.inputs = self.solver.inputs();
        self.states = self.solver.states();
        S::status(&status)
    }
}

impl<S, const NX: usize, const NU: usize, const NY: usize, const H: usize> Default
    for LoopSolver<S, NX, NU, NY, H>
where
    S: GeneratedSolver<NX, NU, NY, H>,
{
    fn default() -> Self {
        Self::new()
    }
}

/// What a solve whose rows the module cannot take returns: nothing
/// computed, the warm start kept (the generated solvers' own refusal).
const REFUSED: SolveStatus = SolveStatus {
    code: StatusCode::InvalidParams,
    good: false,
    finite: true,
    iterations: 0,
    primal_residual: 0.0,
    dual_residual: 0.0,
    start_residual: 0.0,
};

/// The slot of the bound field `name`.
fn bound_slot(names: &[&str], name: &str) -> Option<usize> {
    names.iter().position(|n| *n == name)
}

/// The `Mpc` methods both shapes share.
macro_rules! shared_mpc_methods {
    ($nx:expr, $nu:expr, $ny:expr) => {
        fn model(&self) -> &Model<{ $nx }, { $nu }, { $ny }> {
            S::model()
        }

        fn target_state(&self, setpoint: &[f64; $ny], w: &[f64; $nx]) -> [f64; $nx] {
            S::target_state(setpoint, w)
        }

        fn inputs(&self) -> &[[f64; $nu]; H] {
            &self.inputs
        }

        fn states(&self) -> &[[f64; $nx]; H] {
            &self.states
        }

        fn reset(&mut self) {
            self.solver.reset()
        }
    };
}

impl<S, const H: usize> Mpc<AXIS_NX, 1, 1, H> for LoopSolver<S, AXIS_NX, 1, 1, H>
where
    S: GeneratedSolver<AXIS_NX, 1, 1, H>,
{
    type Constraints = PositionBounds;

    shared_mpc_methods!(AXIS_NX, 1, 1);

    /// A module without the bound fields `lower_p` and `upper_p` is refused.
    fn solve(&mut self, setup: &Setup<AXIS_NX>, bounds: &PositionBounds) -> SolveStatus {
        let mut params = S::params(&setup.x0, &setup.w, &setup.target);
        let lower = bound_slot(S::BOUND_NAMES, "lower_p");
        let upper = bound_slot(S::BOUND_NAMES, "upper_p");
        match (lower, upper) {
            (Some(lower), Some(upper))
                if S::set_bound(&mut params, lower, bounds.lower)
                    && S::set_bound(&mut params, upper, bounds.upper) =>
            {
                self.solve_params(&params)
            }
            _ => REFUSED,
        }
    }
}

impl<S, const H: usize> Mpc<PLANAR_NX, 2, 2, H> for LoopSolver<S, PLANAR_NX, 2, 2, H>
where
    S: GeneratedSolver<PLANAR_NX, 2, 2, H>,
{
    type Constraints = Polytopes<FACES, H>;

    shared_mpc_methods!(PLANAR_NX, 2, 2);

    /// A module without a polytope group of [`FACES`] rows on two states is refused.
    fn solve(&mut self, setup: &Setup<PLANAR_NX>, polytopes: &Polytopes<FACES, H>) -> SolveStatus {
        let mut params = S::params(&setup.x0, &setup.w, &setup.target);
        for (stage, (a, b)) in polytopes.a.iter().zip(&polytopes.b).enumerate() {
            for (row, (a, &b)) in a.iter().zip(b).enumerate() {
                if !S::set_polytope_row(&mut params, stage, row, a, b) {
                    return REFUSED;
                }
            }
        }
        self.solve_params(&params)
    }
}

/// A generated solver's reals to and from the loop's f64 (the controller
/// stays f64 whatever the solver's precision): f64 as is, f32 rounded once
/// on the way in and widened exactly on the way out; arrays element-wise.
pub trait Convert<T> {
    fn convert(&self) -> T;
}

impl Convert<f64> for f64 {
    fn convert(&self) -> f64 {
        *self
    }
}

impl Convert<f32> for f64 {
    fn convert(&self) -> f32 {
        *self as f32
    }
}

impl Convert<f64> for f32 {
    fn convert(&self) -> f64 {
        f64::from(*self)
    }
}

impl<A: Convert<B>, B, const N: usize> Convert<[B; N]> for [A; N] {
    fn convert(&self) -> [B; N] {
        core::array::from_fn(|i| self[i].convert())
    }
}
