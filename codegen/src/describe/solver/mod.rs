//! The Fast MPC solve written once, over symbols: tracing it yields the
//! [`Program`]. Follows the algorithm pinned in `crate::reference` exactly
//! (same start, same residuals, same Newton step, same line search), in the
//! same order of operations as `reference/newton.rs` and
//! `reference/riccati.rs`: folding uses exact identities only, so the two
//! agree bit for bit. Reordering a sum here needs the same change there (the
//! multipliers inherit the Newton system's conditioning).
//!
//! One module per phase of the solve (docs/method.md sections 2, 3 and 8; the
//! modules are private, so their names are plain text here):
//! - `workspace`: the arrays, scalars and parameters;
//! - `start`: x(0), the tracking cost, warm or cold start, pull inside,
//!   soft slacks, the residual at the start;
//! - `residual`: the residual of a point (and of a trial point);
//! - per Newton iteration (`Desc::iterate_fn`, below): the stage systems
//!   (soft rows eliminated into Phi_k and rt_d), the step `(dz, dnu)` by one
//!   of the factorisations of `factor` (Schur complement or Riccati
//!   recursion), the shared rest of the `step` (ds, dt, the step bound), the
//!   `line_search`, the `update`;
//! - `status`: the residual norms and finiteness of the returned point.

// Index loops here read as the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::ir::*;
use super::trace::{Knowledge, Tracer};
use crate::spec::problem::{Factorization, Problem, Softness, Value, Var};

mod check;
mod dense;
mod factor;
mod line_search;
mod newton_system;
mod phase1;
mod program;
mod residual;
mod stage_terms;
mod start;
mod status;
mod step;
mod update;
mod workspace;

use workspace::{Arrays, Params, Scalars};

pub(super) use stage_terms::{ModelParams, WeightParams, model_syms, state_weight_syms};
use stage_terms::{pos, store_packed};

/// Options of the description.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Options {
    /// Unroll the horizon too: every stage gets its own straight-line code.
    pub unroll_horizon: bool,
    /// The solver's floating-point type, overriding `solver.precision`
    /// (the Builder's and `generate --precision`'s choice).
    pub precision: Option<crate::spec::problem::Precision>,
    /// Fused multiply-adds, overriding `solver.fma` (`generate --fma`).
    pub fma: Option<bool>,
    /// Where dense blocks become loop kernels ([`Kernels`]).
    pub kernels: Kernels,
}

/// Where the description runs a dense block as a loop kernel
/// (`describe/kernel.rs`) instead of unrolled scalar code.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Kernels {
    /// Per block: a loop where it is dense and has at least
    /// [`MIN_KERNEL_WORK`] multiplications ([`MIN_RICCATI_KERNEL_WORK`] for
    /// the Riccati recursion's `P A`), unrolled code elsewhere.
    #[default]
    Auto,
    /// Every block that has a kernel (for tests on small models).
    Always,
    /// Unrolled code everywhere.
    Never,
}

/// The dense multiplications (rows x inner x cols) from which a
/// matrix-vector product with A or B runs as a loop kernel under
/// [`Kernels::Auto`]. Measured (README of commit 820cd87, "Budgets"; docs/internals.md): at n = 48 the `B u`
/// and `B' nu` products (576 multiplications each) must be loops for gcc
/// to compile the masses within 30 s; at n = 12 (144) unrolled code is
/// kept, as every shipped model is.
pub const MIN_KERNEL_WORK: usize = 512;

/// The multiplications of `P A` (n^3) from which the Riccati recursion runs
/// on loop kernels under [`Kernels::Auto`]: n >= 12. Measured (README of
/// commit 820cd87, "Budgets"; docs/internals.md): with the register-blocked kernels the masses at n = 12
/// (N = 6) solve 1.8 to 3.9 times faster on kernels than as the unrolled
/// Schur complement on the host (C and Rust), and 23 % fewer instructions
/// on the Cortex-M4F in f32, in a quarter of the code, although the dense
/// products skip no structural zero (16 % more flops); at n = 8 unrolled
/// code is still faster (1.7 times, before the register blocking). The
/// quadrotor (n = 12) stays unrolled: its A is sparse (18 % non-zero,
/// below `MIN_DENSITY`, 50 %).
pub const MIN_RICCATI_KERNEL_WORK: usize = 1728;

/// Fraction of structurally non-zero entries from which a constant operand
/// (A, B) counts as dense.
const MIN_DENSITY: f64 = 0.5;

/// Indices of the model's A and B in [`Program::consts`].
pub(crate) const CONST_A: ConstId = ConstId(0);
pub(crate) const CONST_B: ConstId = ConstId(1);

/// Passes of the structural fixed point before [`describe`] gives up: each
/// pass can only grow the set of written elements, and the shipped models
/// settle in 3 to 5, so this is a bug guard, not a limit a spec can reach.
pub const MAX_PASSES: usize = 64;

/// Whether the Riccati recursion of `problem` runs on dense loop kernels
/// with `kernels` (dense A, `P A` of at least [`MIN_RICCATI_KERNEL_WORK`]
/// multiplications under [`Kernels::Auto`]); where it does, `auto` takes
/// Riccati without counting flops.
pub fn riccati_on_kernels(problem: &Problem, kernels: Kernels) -> bool {
    dense::riccati_is_dense(problem, kernels)
}

/// Describe the solver for `problem` with the factorisation its settings
/// name; `auto` takes the one the host's cost model
/// ([`crate::describe::cost::HOST`]) predicts faster among those that
/// apply (Schur on a tie), predicted on the looped description with the
/// default kernels, so the choice does not depend on
/// `options` (`--kernels` and `--unroll-horizon` change the code's layout,
/// never the factorisation).
pub fn describe(problem: &Problem, options: Options) -> Result<Program, DescribeError> {
    match problem.settings.factorization {
        Factorization::Auto => {
            let looped = Options::default();
            let chosen = auto_choice(problem, looped)?;
            if options == looped {
                Ok(chosen)
            } else {
                describe_with(problem, options, chosen.factorization)
            }
        }
        f => describe_with(problem, options, f),
    }
}

/// The description `auto` picks, traced with `looped` (the default options).
fn auto_choice(problem: &Problem, looped: Options) -> Result<Program, DescribeError> {
    // Dense kernels are written for the Riccati recursion: where its P A is
    // a kernel, the Schur complement (all unrolled) is not traced at all, so
    // it costs neither time nor a choice.
    if dense::riccati_is_dense(problem, looped.kernels) {
        return match describe_with(problem, looped, Factorization::Riccati) {
            Err(DescribeError::Singular(_)) => describe_with(problem, looped, Factorization::Schur),
            done => done,
        };
    }
    let riccati = describe_with(problem, looped, Factorization::Riccati);
    let cost = |p: &Program| crate::describe::cost::HOST.predict(p, p.layout.solve);
    match describe_with(problem, looped, Factorization::Schur) {
        Ok(schur) => match riccati {
            Ok(r) if cost(&r) < cost(&schur) => Ok(r),
            _ => Ok(schur),
        },
        Err(DescribeError::Singular(_)) => riccati,
        Err(e) => Err(e),
    }
}

/// Describe the solver with factorisation `f` (Schur or Riccati).
///
/// Fails when a pivot of the Newton system is structurally zero (for the
/// Schur complement: a variable with no cost and no constraint row makes Phi
/// singular).
pub fn describe_with(
    problem: &Problem,
    options: Options,
    f: Factorization,
) -> Result<Program, DescribeError> {
    let mut program = describe_unscheduled(problem, options, f)?;
    super::schedule::schedule(&mut program);
    Ok(program)
}

/// [`describe_with`] in the order the tracer wrote the statements, before
/// [`super::schedule`] moves each pure operation to its first use: the same
/// values, for the tests that check the order changes no bit.
pub fn describe_unscheduled(
    problem: &Problem,
    options: Options,
    f: Factorization,
) -> Result<Program, DescribeError> {
    let mut known: Knowledge = Knowledge::new();
    for _ in 0..MAX_PASSES {
        let (program, written, singular) = trace_once(problem, options, f, known.clone());
        if written == known {
            if let Some(s) = singular.into_iter().next() {
                return Err(DescribeError::Singular(s));
            }
            let mut program = program;
            super::prune::prune(&mut program);
            if program.fma {
                super::fuse::fuse(&mut program);
            }
            return Ok(program);
        }
        known = written;
    }
    Err(DescribeError::NoFixedPoint { passes: MAX_PASSES })
}

/// Why a problem has no description.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DescribeError {
    /// The Newton system is structurally singular for the factorisation.
    Singular(Singular),
    /// The structural fixed point did not settle (a bug in the generator).
    NoFixedPoint { passes: usize },
}

impl std::fmt::Display for DescribeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DescribeError::Singular(s) => s.fmt(f),
            DescribeError::NoFixedPoint { passes } => write!(
                f,
                "internal error: the structural fixed point of the description did not settle in {passes} passes"
            ),
        }
    }
}

impl std::error::Error for DescribeError {}

/// A structurally singular Newton system.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Singular {
    /// The variable whose pivot is zero.
    pub variable: String,
    pub stage: usize,
    /// The factorisation that met it.
    pub factorization: Factorization,
    /// Why the pivot is zero.
    pub cause: SingularCause,
}

/// Why a pivot of the Newton system is zero when the solver is described.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SingularCause {
    /// The variable has no cost and no constraint row: its Phi pivot is an
    /// exact zero (Schur).
    NoCostNoRow,
    /// The constant weights of the variables without constraint rows are
    /// singular in floating point (a rank-deficient full `cost.q`): Phi is
    /// singular although each of them has a weight (Schur).
    SingularWeights,
    /// A pivot of the Riccati recursion is structurally zero.
    RiccatiPivot,
}

impl std::fmt::Display for Singular {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.factorization {
            Factorization::Riccati => write!(
                f,
                "the Newton system is singular at `{}` (stage {}) for the Riccati recursion; expected a positive definite `cost.r` and terminal rows that the inputs can reach",
                self.variable, self.stage
            ),
            _ if self.cause == SingularCause::SingularWeights => write!(
                f,
                "the weights of the variables without constraint rows are singular at `{}` (stage {}): `cost.q`/`cost.qf` is rank-deficient there, so Phi is singular and the Schur complement does not apply; expected `solver.factorization = \"riccati\"` (or \"auto\"), a positive definite weight on those variables, or a box on `{}`",
                self.variable, self.stage, self.variable
            ),
            _ => write!(
                f,
                "`{}` at stage {} has no cost and no constraint row, so Phi is singular and the Schur complement does not apply; expected `solver.factorization = \"riccati\"` (or \"auto\"), a positive weight on it in `cost.q`/`cost.qf`, or a box on it",
                self.variable, self.stage
            ),
        }
    }
}

/// One row of a stage, resolved to uniform columns.
#[derive(Debug, Clone)]
struct Row {
    terms: Vec<(usize, Value)>,
    rhs: Value,
    soft: Option<(Softness, usize)>,
}

struct Desc<'p> {
    p: &'p Problem,
    t: Tracer,
    a: Arrays,
    /// The kernels' single-stage arrays.
    k: dense::KernelArrays,
    s: Scalars,
    par: Params,
    nx: usize,
    nu: usize,
    nf: usize,
    horizon: usize,
    options: Options,
    /// Schur or Riccati.
    factorization: Factorization,
    /// Rows of each stage 0..=T.
    rows: Vec<Vec<Row>>,
    /// Structurally zero pivots found.
    singular: Vec<Singular>,
}

fn trace_once(
    problem: &Problem,
    options: Options,
    factorization: Factorization,
    known: Knowledge,
) -> (Program, Knowledge, Vec<Singular>) {
    let mut t = Tracer::new(known);
    // start, iterate, finish, check, solve; then those traced out of line
    t.first_extra = 5;
    let (nx, nu, nf, th) = (
        problem.nx(),
        problem.nu(),
        problem.terminal.len(),
        problem.horizon,
    );
    let _n = nx + nu;
    let rows: Vec<Vec<Row>> = (0..=th)
        .map(|k| {
            let mut soft_i = 0;
            problem
                .stage_rows(k)
                .into_iter()
                .map(|r| {
                    let soft = r.soft.map(|s| {
                        soft_i += 1;
                        (s, soft_i - 1)
                    });
                    Row {
                        terms: r
                            .terms
                            .iter()
                            .map(|&(v, val)| {
                                let col = match v {
                                    Var::State(i) => i,
                                    Var::Input(j) => nx + j,
                                };
                                (col, val)
                            })
                            .collect(),
                        rhs: r.rhs,
                        soft,
                    }
                })
                .collect()
        })
        .collect();
    let full_p = factorization == Factorization::Riccati
        && dense::riccati_is_dense(problem, options.kernels);
    let (a, s, par) = workspace::allocate(&mut t, problem, &rows, full_p);
    let k = dense::allocate(&mut t, nx, nu);
    let mut d = Desc {
        p: problem,
        t,
        a,
        k,
        s,
        par,
        nx,
        nu,
        nf,
        horizon: th,
        options,
        factorization,
        rows,
        singular: Vec::new(),
    };
    let program = d.build();
    let written = std::mem::take(&mut d.t.written);
    (program, written, d.singular)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_models::model;

    /// `--kernels` and `--unroll-horizon` change the code's layout only:
    /// `auto` resolves to the same factorisation under every option, on
    /// every shipped model (the masses take Riccati, the quadrotor and the
    /// AR.Drone models each their cheaper one).
    #[test]
    fn auto_picks_the_same_factorisation_under_every_option() {
        for name in [
            "ardrone_axis",
            "ardrone_planar",
            "crazyflie",
            "crazyflie_t20",
            "masses",
        ] {
            let mut problem = model(name);
            problem.settings.factorization = Factorization::Auto;
            let chosen = describe(&problem, Options::default())
                .expect("describes")
                .factorization;
            for kernels in [Kernels::Auto, Kernels::Always, Kernels::Never] {
                let options = Options {
                    kernels,
                    ..Options::default()
                };
                let program = describe(&problem, options).expect("describes");
                assert_eq!(program.factorization, chosen, "{name} with {kernels:?}");
            }
        }
    }
}
