//! The rows of the tables: one [`StepSolver`] per solver and problem.
//!
//! A solver converts each instance into its own input form when it is
//! handed it ([`StepSolver::push`], not timed), setting itself up on the
//! first; a timed MPC step is then [`StepSolver::step`] on one converted
//! instance, warm-started from the solver's previous step wherever the
//! solver can be. The timing table pushes a whole replayed sequence first
//! ([`StepSolver::prepare`]); a closed loop pushes each step's instance as
//! its own plant reaches it.

use fastmpc_codegen::Problem;
use fastmpc_codegen::spec::problem::Factorization;

use super::instances::Instance;
use super::problems::ProblemId;

pub mod c;
pub mod clarabel;
#[cfg(feature = "osqp")]
pub mod osqp;
pub mod reference;
pub mod rust;
pub mod tinympc;

/// One solver as the benchmark drives it.
pub trait StepSolver {
    /// Forget every converted instance and the set-up solver.
    fn clear(&mut self);
    /// Convert one more instance into the solver's form (not timed), after
    /// those converted before; the first one sets the solver up. Returns
    /// the instance's index for [`StepSolver::step`].
    fn push(&mut self, problem: &Problem, instance: &Instance) -> Result<usize, String>;
    /// Forget the warm start: the next step starts cold.
    fn reset(&mut self);
    /// One MPC step on converted instance `index` (what is timed).
    fn step(&mut self, index: usize);
    /// The decision vector `z = (du(0), x(1), du(1), ..., x(T))` of the last step.
    fn z(&self) -> Vec<f64>;

    /// Steps since the last [`StepSolver::clear`] whose solve reported that
    /// it did not reach its own stopping rule (the solvers that say so).
    fn failed_steps(&self) -> usize {
        0
    }

    /// Convert a whole sequence, in order (its indices are its positions).
    fn prepare(&mut self, problem: &Problem, instances: &[Instance]) -> Result<(), String> {
        self.clear();
        for instance in instances {
            self.push(problem, instance)?;
        }
        Ok(())
    }
}

/// The rows of the table, per problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolverId {
    /// The generated Rust module.
    GeneratedRust,
    /// The generated C at `gcc -O<level>`.
    GeneratedC(u32),
    /// The generated Rust of the shipped spec with this factorisation named
    /// instead of `auto` (`<name>_schur`, `<name>_riccati`).
    FactoredRust(Factorization),
    /// Its generated C at `gcc -O2`.
    FactoredC(Factorization),
    /// The generated Rust of the shipped spec in single precision
    /// (`fastmpc_generated::f32::<name>`, `solver.precision = "f32"`).
    F32Rust,
    /// Its generated C (`float`) at `gcc -O2`.
    F32C,
    /// `fastmpc_codegen::reference::ReferenceSolver` (run-time sizes).
    Reference,
    /// Clarabel: a new solver (setup) and its solve, every step.
    ClarabelSetup,
    /// Clarabel: one solver set up once, its data updated, then solved.
    Clarabel,
    /// OSQP 0.6 at eps 1e-3, warm-started (the `osqp` feature).
    Osqp,
    /// tinympc-rs 0.2 at its defaults (axis and quadrotor models).
    TinympcDefault,
    /// tinympc-rs 0.2 at exactly 500 ADMM iterations (axis and quadrotor).
    Tinympc500,
}

impl SolverId {
    /// Every row, in table order.
    pub const ALL: [SolverId; 15] = [
        SolverId::GeneratedRust,
        SolverId::GeneratedC(2),
        SolverId::GeneratedC(3),
        SolverId::FactoredRust(Factorization::Schur),
        SolverId::FactoredRust(Factorization::Riccati),
        SolverId::FactoredC(Factorization::Schur),
        SolverId::FactoredC(Factorization::Riccati),
        SolverId::F32Rust,
        SolverId::F32C,
        SolverId::Reference,
        SolverId::ClarabelSetup,
        SolverId::Clarabel,
        SolverId::Osqp,
        SolverId::TinympcDefault,
        SolverId::Tinympc500,
    ];

    /// The row's name in the table and the JSON.
    pub fn name(self) -> String {
        match self {
            SolverId::GeneratedRust => "generated-rust".into(),
            SolverId::GeneratedC(level) => format!("generated-c-O{level}"),
            SolverId::FactoredRust(f) => format!("generated-rust-{}", f.name()),
            SolverId::FactoredC(f) => format!("generated-c-O2-{}", f.name()),
            SolverId::F32Rust => "generated-rust-f32".into(),
            SolverId::F32C => "generated-c-O2-f32".into(),
            SolverId::Reference => "reference".into(),
            SolverId::ClarabelSetup => "clarabel+setup".into(),
            SolverId::Clarabel => "clarabel".into(),
            SolverId::Osqp => "osqp".into(),
            SolverId::TinympcDefault => "tinympc-default".into(),
            SolverId::Tinympc500 => "tinympc-500".into(),
        }
    }

    /// The solver named `name` (see [`SolverId::name`]).
    pub fn from_name(name: &str) -> Result<SolverId, String> {
        SolverId::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| {
                let names: Vec<String> = SolverId::ALL.iter().map(|s| s.name()).collect();
                format!(
                    "unknown bench solver `{name}`; expected one of {}",
                    names.join(", ")
                )
            })
    }

    /// Whether this row runs the generated code (the one with a flop count).
    pub fn is_generated(self) -> bool {
        matches!(
            self,
            SolverId::GeneratedRust
                | SolverId::GeneratedC(_)
                | SolverId::FactoredRust(_)
                | SolverId::FactoredC(_)
                | SolverId::F32Rust
                | SolverId::F32C
        )
    }

    /// Whether this row runs a factorisation variant (`<name>_schur`, ...).
    pub fn is_variant(self) -> bool {
        matches!(self, SolverId::FactoredRust(_) | SolverId::FactoredC(_))
    }

    /// Whether this row runs a single-precision solver.
    pub fn is_f32(self) -> bool {
        matches!(self, SolverId::F32Rust | SolverId::F32C)
    }

    /// The counted flops of the generated code of this row on `problem`
    /// (`None` for the rows that do not run it).
    pub fn flops(self, problem: ProblemId) -> Option<rust::Flops> {
        match self {
            SolverId::GeneratedRust | SolverId::GeneratedC(_) => rust::flops(problem),
            // The same description as the spec's f64 solver, printed in f32.
            SolverId::F32Rust | SolverId::F32C => rust::f32_flops(problem),
            SolverId::FactoredRust(f) | SolverId::FactoredC(f) => rust::factored_flops(problem, f),
            _ => None,
        }
    }
}

/// The solver of row `id` for problem `problem`, or why it has none
/// (tinympc on a model other than the axis and the quadrotor, OSQP without
/// its feature, a variant of a bench-only horizon).
pub fn make(id: SolverId, problem: ProblemId) -> Result<Box<dyn StepSolver>, String> {
    Ok(match id {
        SolverId::GeneratedRust => rust::solver(problem, None)?,
        SolverId::GeneratedC(level) => c::solver(problem, level)?,
        SolverId::FactoredRust(f) => rust::factored(problem, f)?,
        SolverId::FactoredC(f) => c::factored(problem, f)?,
        SolverId::F32Rust => rust::single(problem)?,
        SolverId::F32C => c::single(problem)?,
        SolverId::Reference => Box::new(reference::Reference::new(None)),
        SolverId::ClarabelSetup => Box::new(clarabel::ClarabelBench::with_setup()),
        SolverId::Clarabel => Box::new(clarabel::ClarabelBench::solve_only()),
        SolverId::Osqp => osqp_solver()?,
        SolverId::TinympcDefault => tinympc::solver(problem, tinympc::Iterations::Default)?,
        SolverId::Tinympc500 => tinympc::solver(problem, tinympc::Iterations::Fixed(500))?,
    })
}

/// The floating-point type of a generated solver (f64, or f32 for the
/// single-precision rows): what the bench rounds its f64 instances to
/// (once) and widens the solutions back from (exactly). The interpreter's
/// trait, which has just that.
pub use fastmpc_codegen::describe::interp::Float as Real;

/// The OSQP row, once its conversion is checked (the first time it is asked for).
#[cfg(feature = "osqp")]
fn osqp_solver() -> Result<Box<dyn StepSolver>, String> {
    static CHECKED: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    CHECKED
        .get_or_init(osqp::conversion_finds_clarabels_solution)
        .clone()?;
    Ok(Box::new(osqp::OsqpBench::default()))
}

#[cfg(not(feature = "osqp"))]
fn osqp_solver() -> Result<Box<dyn StepSolver>, String> {
    Err(
        "built without the `osqp` feature (cargo run --release -p fastmpc-bench --features osqp)"
            .into(),
    )
}
