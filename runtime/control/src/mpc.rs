//! What the control loop needs from an MPC solver, whoever implements it
//! (the generated modules through [`crate::generated_axis_mpc!`] and
//! [`crate::generated_planar_mpc!`], or an adapter around the reference solver).
//!
//! Sizes are const generics so the loop stays allocation-free: `NX` states,
//! `NU` decisions (input changes), `NY` outputs (positions), horizon `H`.

/// States of one axis: `(p, v, a, u)`, `u` the last applied input (paper eq. 6).
pub const AXIS_NX: usize = 4;
/// States of the planar model: both axes stacked, `(p_x v_x a_x u_x p_y v_y a_y u_y)`.
pub const PLANAR_NX: usize = 8;

/// The discrete model `x+ = A x + B du + w`, `r = C x` (row-major).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Model<const NX: usize, const NU: usize, const NY: usize> {
    pub a: [[f64; NX]; NX],
    pub b: [[f64; NU]; NX],
    pub c: [[f64; NX]; NY],
}

/// The run-time vectors of one solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setup<const NX: usize> {
    /// Current state estimate x(0).
    pub x0: [f64; NX],
    /// Disturbance estimate, added to every predicted step.
    pub w: [f64; NX],
    /// Target state xS (eq. 10).
    pub target: [f64; NX],
}

/// The outcome of one solve, as the loop sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveStatus {
    /// Finite, and the residual did not grow: the plan may be used.
    pub good: bool,
    pub finite: bool,
    pub iterations: u32,
    pub primal_residual: f64,
    pub dual_residual: f64,
    pub start_residual: f64,
}

/// Run-time position bounds of one axis (the operating rectangle's sides).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionBounds {
    pub lower: f64,
    pub upper: f64,
}

/// Run-time polytope rows on `(p_x, p_y)` per stage `k = 1..=H` (index
/// `k - 1`): `a[k][i] . (p_x, p_y) <= b[k][i]`, `R` rows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Polytopes<const R: usize, const H: usize> {
    pub a: [[[f64; 2]; R]; H],
    pub b: [[f64; R]; H],
}

impl<const R: usize, const H: usize> Polytopes<R, H> {
    /// Rows `0 <= 1` everywhere (no constraint).
    pub const fn open() -> Self {
        Polytopes {
            a: [[[0.0; 2]; R]; H],
            b: [[1.0; R]; H],
        }
    }
}

/// A fixed-size MPC solver with warm start.
pub trait Mpc<const NX: usize, const NU: usize, const NY: usize, const H: usize> {
    /// The run-time constraint data besides x0, w and xS.
    type Constraints;

    fn model(&self) -> &Model<NX, NU, NY>;

    /// Eq. 10: the target state for a position setpoint and disturbance estimate.
    fn target_state(&self, setpoint: &[f64; NY], w: &[f64; NX]) -> [f64; NX];

    /// One solve (warm-started from the previous one when the solver does that).
    fn solve(&mut self, setup: &Setup<NX>, constraints: &Self::Constraints) -> SolveStatus;

    /// Planned input changes du(0..H) of the last solve.
    fn inputs(&self) -> &[[f64; NU]; H];

    /// Predicted states x(1..=H) of the last solve.
    fn states(&self) -> &[[f64; NX]; H];

    /// Forget the warm start.
    fn reset(&mut self);
}

/// A per-axis solver: state `(p, v, a, u)`, run-time bounds on `p`.
pub trait AxisMpc<const H: usize>: Mpc<AXIS_NX, 1, 1, H, Constraints = PositionBounds> {}
impl<const H: usize, T: Mpc<AXIS_NX, 1, 1, H, Constraints = PositionBounds>> AxisMpc<H> for T {}

/// The planar solver: both axes, 4 run-time polytope rows per stage on the positions.
pub trait PlanarMpc<const H: usize>:
    Mpc<PLANAR_NX, 2, 2, H, Constraints = Polytopes<{ crate::polygon::FACES }, H>>
{
}
impl<const H: usize, T> PlanarMpc<H> for T where
    T: Mpc<PLANAR_NX, 2, 2, H, Constraints = Polytopes<{ crate::polygon::FACES }, H>>
{
}

/// Wraps a generated per-axis module in a new type `$name` implementing
/// [`AxisMpc`]. Assumes only the generator's module API: `Params` (with
/// `zeroed()` and the fields `x0`, `w`, `target`, `lower_p`, `upper_p`),
/// `Solver` (`new`, `solve_with_iterations`, `inputs`, `states`, `reset`),
/// `Status` (`is_good()` and its fields), `target_state`, and the constants
/// `A`, `B`, `C`, `NX`, `NU`, `NY`, `HORIZON`, `ITERATIONS`,
/// `MAX_ITERATIONS`. The plan is copied out after each solve (so
/// `inputs`/`states` may return arrays or references).
///
/// Every solve runs `iterations()` Newton iterations: the spec's
/// `ITERATIONS` until `set_iterations` changes it (1 to `MAX_ITERATIONS`;
/// other counts are refused, never silently ignored).
///
/// `fastmpc_control::generated_axis_mpc!(pub AxisSolver, fastmpc_generated::ardrone_axis);`
#[macro_export]
macro_rules! generated_axis_mpc {
    ($vis:vis $name:ident, $($m:ident)::+) => {
        $crate::generated_mpc!(@wrap $vis $name, [$($m)::+], $crate::mpc::PositionBounds,
            |params, c| { params.lower_p = c.lower; params.upper_p = c.upper; });
    };
}

/// Wraps a generated planar module (as [`crate::generated_axis_mpc!`], with the
/// fields `polytope0_a` and `polytope0_b` instead of the position bounds)
/// in a new type `$name` implementing [`PlanarMpc`].
///
/// `fastmpc_control::generated_planar_mpc!(pub PlanarSolver, fastmpc_generated::ardrone_planar);`
#[macro_export]
macro_rules! generated_planar_mpc {
    ($vis:vis $name:ident, $($m:ident)::+) => {
        $crate::generated_mpc!(@wrap $vis $name, [$($m)::+],
            $crate::mpc::Polytopes<{ $crate::polygon::FACES }, { $($m)::+::HORIZON }>,
            |params, c| { params.polytope0_a = c.a; params.polytope0_b = c.b; });
    };
}

/// The shared body of [`crate::generated_axis_mpc!`] and [`crate::generated_planar_mpc!`].
#[doc(hidden)]
#[macro_export]
macro_rules! generated_mpc {
    (@wrap $vis:vis $name:ident, [$($m:ident)::+], $constraints:ty,
        |$p:ident, $c:ident| $fill:block) => {
        /// A generated solver behind [`fastmpc_control::mpc::Mpc`].
        $vis struct $name {
            solver: $($m)::+::Solver,
            inputs: [[f64; $($m)::+::NU]; $($m)::+::HORIZON],
            states: [[f64; $($m)::+::NX]; $($m)::+::HORIZON],
            iterations: usize,
        }

        #[allow(dead_code)]
        impl $name {
            pub const MODEL: $crate::mpc::Model<{ $($m)::+::NX }, { $($m)::+::NU }, { $($m)::+::NY }> =
                $crate::mpc::Model { a: $($m)::+::A, b: $($m)::+::B, c: $($m)::+::C };

            pub const fn new() -> Self {
                $name {
                    solver: $($m)::+::Solver::new(),
                    inputs: [[0.0; $($m)::+::NU]; $($m)::+::HORIZON],
                    states: [[0.0; $($m)::+::NX]; $($m)::+::HORIZON],
                    iterations: $($m)::+::ITERATIONS,
                }
            }

            /// Newton iterations per solve from now on, 1 to `MAX_ITERATIONS`
            /// (anything else is refused and changes nothing).
            pub fn set_iterations(
                &mut self,
                iterations: usize,
            ) -> ::core::result::Result<(), $crate::config::ConfigError> {
                if iterations == 0 || iterations > $($m)::+::MAX_ITERATIONS {
                    return ::core::result::Result::Err($crate::config::ConfigError {
                        field: "set_iterations",
                        expected: "1 to the module's MAX_ITERATIONS Newton iterations",
                    });
                }
                self.iterations = iterations;
                ::core::result::Result::Ok(())
            }

            /// Newton iterations per solve.
            pub fn iterations(&self) -> usize {
                self.iterations
            }
        }

        impl ::core::default::Default for $name {
            fn default() -> Self {
                Self::new()
            }
        }

        impl $crate::mpc::Mpc<{ $($m)::+::NX }, { $($m)::+::NU }, { $($m)::+::NY }, { $($m)::+::HORIZON }>
            for $name
        {
            type Constraints = $constraints;

            fn model(&self) -> &$crate::mpc::Model<{ $($m)::+::NX }, { $($m)::+::NU }, { $($m)::+::NY }> {
                &Self::MODEL
            }

            fn target_state(
                &self,
                setpoint: &[f64; $($m)::+::NY],
                w: &[f64; $($m)::+::NX],
            ) -> [f64; $($m)::+::NX] {
                $($m)::+::target_state(setpoint, w)
            }

            fn solve(
                &mut self,
                setup: &$crate::mpc::Setup<{ $($m)::+::NX }>,
                constraints: &Self::Constraints,
            ) -> $crate::mpc::SolveStatus {
                let mut params = $($m)::+::Params::zeroed();
                params.x0 = setup.x0;
                params.w = setup.w;
                params.target = setup.target;
                {
                    let $p = &mut params;
                    let $c = constraints;
                    $fill
                }
                let status = self.solver.solve_with_iterations(&params, self.iterations);
                #[allow(clippy::clone_on_copy)]
                {
                    self.inputs = self.solver.inputs().clone();
                    self.states = self.solver.states().clone();
                }
                $crate::mpc::SolveStatus {
                    good: status.is_good(),
                    finite: status.finite,
                    iterations: status.iterations,
                    primal_residual: status.primal_residual,
                    dual_residual: status.dual_residual,
                    start_residual: status.start_residual,
                }
            }

            fn inputs(&self) -> &[[f64; $($m)::+::NU]; $($m)::+::HORIZON] {
                &self.inputs
            }

            fn states(&self) -> &[[f64; $($m)::+::NX]; $($m)::+::HORIZON] {
                &self.states
            }

            fn reset(&mut self) {
                self.solver.reset()
            }
        }
    };
}
