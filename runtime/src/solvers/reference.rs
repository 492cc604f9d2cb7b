//! The control loop's solver traits implemented by the reference solver
//! (`fastmpc_codegen::reference::ReferenceSolver`, run-time sizes), on the
//! shipped specs; and what the runtime reads from those specs (the
//! velocity limit the scenarios must match).

use fastmpc_codegen::Problem;
use fastmpc_codegen::instance::params::Params;
use fastmpc_codegen::instance::target::{target_matrix, target_state_with};
use fastmpc_codegen::reference::{ReferenceSolver, Status};
use fastmpc_codegen::spec::problem::{Value, Var};
use fastmpc_control::ConfigError;
use fastmpc_control::mpc::{
    AXIS_NX, Model, Mpc, PLANAR_NX, Polytopes, PositionBounds, Setup, SolveStatus, StatusCode,
};
use fastmpc_control::polygon::FACES;
use nalgebra::{DMatrix, DVector};

/// The shipped per-axis spec.
pub const AXIS_SPEC: &str = include_str!("../../../generated/models/ardrone_axis.toml");
pub const AXIS_SPEC_NAME: &str = "generated/models/ardrone_axis.toml";
/// The shipped planar spec.
pub const PLANAR_SPEC: &str = include_str!("../../../generated/models/ardrone_planar.toml");
pub const PLANAR_SPEC_NAME: &str = "generated/models/ardrone_planar.toml";

/// The problems of the shipped specs.
pub fn axis_problem() -> Problem {
    fastmpc_codegen::spec::parse(AXIS_SPEC, AXIS_SPEC_NAME).expect("the shipped axis spec is valid")
}

pub fn planar_problem() -> Problem {
    fastmpc_codegen::spec::parse(PLANAR_SPEC, PLANAR_SPEC_NAME)
        .expect("the shipped planar spec is valid")
}

/// The fixed upper bound on the velocity `v` (or `v_x`) in a problem, if any.
pub fn velocity_limit(problem: &Problem) -> Option<f64> {
    let v = problem
        .state_names
        .iter()
        .position(|n| n == "v" || n == "v_x")?;
    problem
        .rows
        .iter()
        .find_map(|row| match (row.terms.as_slice(), row.rhs) {
            ([(Var::State(i), Value::Fixed(c))], Value::Fixed(rhs)) if *i == v && *c == 1.0 => {
                Some(rhs)
            }
            _ => None,
        })
}

fn status(s: &Status) -> SolveStatus {
    use fastmpc_codegen::spec::problem::StatusCode as G;
    let code = match s.code {
        G::Ok => StatusCode::Ok,
        G::PrimalResidual => StatusCode::PrimalResidual,
        G::ResidualGrew => StatusCode::ResidualGrew,
        G::Stalled => StatusCode::Stalled,
        G::NotFinite => StatusCode::NotFinite,
        G::InvalidParams => StatusCode::InvalidParams,
        G::HardRowBroken => StatusCode::HardRowBroken,
    };
    SolveStatus {
        code,
        good: s.is_good(),
        finite: s.finite,
        iterations: s.iterations,
        primal_residual: s.primal_residual,
        dual_residual: s.dual_residual,
        start_residual: s.start_residual,
    }
}

fn model<const NX: usize, const NU: usize, const NY: usize>(
    p: &Problem,
) -> Result<Model<NX, NU, NY>, String> {
    let m = &p.model;
    if (m.nx(), m.nu(), m.c.nrows(), m.c.ncols()) != (NX, NU, NY, NX) {
        return Err(format!(
            "{}: expected {NX} states, {NU} decisions and {NY} outputs, found {}, {}, {}",
            p.name,
            m.nx(),
            m.nu(),
            m.c.nrows()
        ));
    }
    Ok(Model {
        a: std::array::from_fn(|i| std::array::from_fn(|j| m.a[(i, j)])),
        b: std::array::from_fn(|i| std::array::from_fn(|j| m.b[(i, j)])),
        c: std::array::from_fn(|i| std::array::from_fn(|j| m.c[(i, j)])),
    })
}

/// Solver, parameters and copies of the last plan, shared by both adapters.
#[derive(Debug, Clone)]
struct Core<const NX: usize, const NU: usize, const NY: usize, const H: usize> {
    solver: ReferenceSolver,
    model: Model<NX, NU, NY>,
    target: DMatrix<f64>,
    params: Params,
    iterations: usize,
    inputs: [[f64; NU]; H],
    states: [[f64; NX]; H],
}

impl<const NX: usize, const NU: usize, const NY: usize, const H: usize> Core<NX, NU, NY, H> {
    fn new(problem: &Problem) -> Result<Self, String> {
        if problem.horizon != H {
            return Err(format!(
                "{}: expected horizon {H}, found {}",
                problem.name, problem.horizon
            ));
        }
        Ok(Core {
            solver: ReferenceSolver::new(problem),
            model: model(problem)?,
            target: target_matrix(problem),
            params: Params::zeros(problem),
            iterations: problem.settings.iterations,
            inputs: [[0.0; NU]; H],
            states: [[0.0; NX]; H],
        })
    }

    /// Newton iterations per solve, as the generated wrappers take them.
    fn set_iterations(&mut self, iterations: usize) -> Result<(), ConfigError> {
        if iterations == 0 || iterations > super::MAX_ITERATIONS {
            return Err(ConfigError {
                field: "set_iterations",
                expected: "1 to MAX_ITERATIONS Newton iterations",
            });
        }
        self.iterations = iterations;
        Ok(())
    }

    fn target_state(&self, setpoint: &[f64; NY], w: &[f64; NX]) -> [f64; NX] {
        let x = target_state_with(
            &self.target,
            &DVector::from_column_slice(setpoint),
            &DVector::from_column_slice(w),
        );
        std::array::from_fn(|i| x[i])
    }

    fn solve(&mut self, setup: &Setup<NX>) -> SolveStatus {
        self.params.x0.copy_from_slice(&setup.x0);
        self.params.w.copy_from_slice(&setup.w);
        self.params.target.copy_from_slice(&setup.target);
        let kappa = self.solver.settings().kappa;
        let s = self.solver.solve_with(&self.params, self.iterations, kappa);
        for (dst, src) in self.inputs.iter_mut().zip(self.solver.inputs()) {
            dst.copy_from_slice(src.as_slice());
        }
        for (dst, src) in self.states.iter_mut().zip(self.solver.states()) {
            dst.copy_from_slice(src.as_slice());
        }
        status(&s)
    }
}

/// One axis (`ardrone_axis`): bounds on `p` at run time.
#[derive(Debug, Clone)]
pub struct ReferenceAxis<const H: usize> {
    core: Core<AXIS_NX, 1, 1, H>,
    lower_slot: usize,
    upper_slot: usize,
}

impl<const H: usize> ReferenceAxis<H> {
    pub fn new(problem: &Problem) -> Result<Self, String> {
        let slot = |upper: bool| {
            problem
                .bound_slots
                .iter()
                .position(|s| s.var == Var::State(0) && s.upper == upper)
                .ok_or_else(|| {
                    format!(
                        "{}: expected run-time bounds on the position (state 0)",
                        problem.name
                    )
                })
        };
        Ok(ReferenceAxis {
            core: Core::new(problem)?,
            lower_slot: slot(false)?,
            upper_slot: slot(true)?,
        })
    }

    /// Newton iterations per solve (the spec's by default), 1 to
    /// [`super::MAX_ITERATIONS`]; anything else is refused.
    pub fn set_iterations(&mut self, iterations: usize) -> Result<(), ConfigError> {
        self.core.set_iterations(iterations)
    }
}

impl<const H: usize> Mpc<AXIS_NX, 1, 1, H> for ReferenceAxis<H> {
    type Constraints = PositionBounds;

    fn model(&self) -> &Model<AXIS_NX, 1, 1> {
        &self.core.model
    }

    fn target_state(&self, setpoint: &[f64; 1], w: &[f64; AXIS_NX]) -> [f64; AXIS_NX] {
        self.core.target_state(setpoint, w)
    }

    fn solve(&mut self, setup: &Setup<AXIS_NX>, bounds: &PositionBounds) -> SolveStatus {
        self.core.params.bounds[self.lower_slot] = bounds.lower;
        self.core.params.bounds[self.upper_slot] = bounds.upper;
        self.core.solve(setup)
    }

    fn inputs(&self) -> &[[f64; 1]; H] {
        &self.core.inputs
    }

    fn states(&self) -> &[[f64; AXIS_NX]; H] {
        &self.core.states
    }

    fn reset(&mut self) {
        self.core.solver.reset()
    }
}

/// Both axes (`ardrone_planar`): 4 polytope rows per stage at run time.
#[derive(Debug, Clone)]
pub struct ReferencePlanar<const H: usize> {
    core: Core<PLANAR_NX, 2, 2, H>,
}

impl<const H: usize> ReferencePlanar<H> {
    pub fn new(problem: &Problem) -> Result<Self, String> {
        match problem.polytopes.first() {
            Some(g) if g.rows == FACES && g.states.len() == 2 && problem.polytopes.len() == 1 => {}
            _ => {
                return Err(format!(
                    "{}: expected one polytope group of {FACES} rows on two states",
                    problem.name
                ));
            }
        }
        Ok(ReferencePlanar {
            core: Core::new(problem)?,
        })
    }

    /// As [`ReferenceAxis::set_iterations`].
    pub fn set_iterations(&mut self, iterations: usize) -> Result<(), ConfigError> {
        self.core.set_iterations(iterations)
    }
}

impl<const H: usize> Mpc<PLANAR_NX, 2, 2, H> for ReferencePlanar<H> {
    type Constraints = Polytopes<FACES, H>;

    fn model(&self) -> &Model<PLANAR_NX, 2, 2> {
        &self.core.model
    }

    fn target_state(&self, setpoint: &[f64; 2], w: &[f64; PLANAR_NX]) -> [f64; PLANAR_NX] {
        self.core.target_state(setpoint, w)
    }

    fn solve(&mut self, setup: &Setup<PLANAR_NX>, polytopes: &Polytopes<FACES, H>) -> SolveStatus {
        for (k, stage) in self.core.params.polytopes[0].iter_mut().enumerate() {
            for i in 0..FACES {
                stage.a[(i, 0)] = polytopes.a[k][i][0];
                stage.a[(i, 1)] = polytopes.a[k][i][1];
                stage.b[i] = polytopes.b[k][i];
            }
        }
        self.core.solve(setup)
    }

    fn inputs(&self) -> &[[f64; 2]; H] {
        &self.core.inputs
    }

    fn states(&self) -> &[[f64; PLANAR_NX]; H] {
        &self.core.states
    }

    fn reset(&mut self) {
        self.core.solver.reset()
    }
}
