//! The pipeline: a spec file -> a validated [`Problem`] ([`crate::spec`]) ->
//! its solver description, a [`Program`] ([`crate::describe`]) -> Rust and C
//! sources ([`crate::emit`]).
//!
//! The doorways are thin and all come through here: the build-script
//! [`crate::Builder`], every command of the `fastmpc-codegen` CLI, the bench
//! and the tests. [`load`] (and [`parse`], for text in memory) is the one
//! function that decides whether a spec is accepted: it validates the file
//! and describes the solver, which refuses a structurally singular Newton
//! system, and checks the description ([`Program::validate`]). So `inspect`, `solve`, `export-qp`, `generate` and the Builder
//! accept and refuse the same specs with the same message.

use std::path::Path;

use crate::describe::interp::param_values;
use crate::describe::{self, Options, Program, Singular};
use crate::emit::c;
use crate::emit::folder::{self, EmittedFile};
use crate::error::{Error, SingularError};
use crate::instance::params_file::default_params;
use crate::spec::{self, Problem, problem::Var};

pub use crate::emit::folder::write_files;

/// A spec every doorway accepts: the validated problem and its solver description.
#[derive(Debug, Clone)]
pub struct Accepted {
    pub problem: Problem,
    pub program: Program,
}

/// Read, validate and describe the spec at `path`; errors name `path` as given.
pub fn load(path: impl AsRef<Path>, options: Options) -> Result<Accepted, Error> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
    parse(&text, &path.display().to_string(), options)
}

/// Validate and describe spec text; `file` names it in errors.
pub fn parse(text: &str, file: &str, options: Options) -> Result<Accepted, Error> {
    let problem = spec::parse(text, file)?;
    check_precision(&problem, options, file)?;
    let program = describe::describe(&problem, options)
        .map_err(|e| describe_error(&problem, file, Some(text), e))?;
    program.validate()?;
    Ok(Accepted::new(problem, program))
}

/// Describe a problem validated elsewhere (a [`Singular`] error then has no
/// line and column: the text is not at hand).
pub fn describe(problem: Problem, options: Options, file: &str) -> Result<Accepted, Error> {
    check_precision(&problem, options, file)?;
    let program = describe::describe(&problem, options)
        .map_err(|e| describe_error(&problem, file, None, e))?;
    program.validate()?;
    Ok(Accepted::new(problem, program))
}

/// An f32 solver (the spec's `solver.precision` or the option's) refuses
/// constants f32 cannot hold ([`spec::f32_range`]).
fn check_precision(problem: &Problem, options: Options, file: &str) -> Result<(), Error> {
    let precision = options.precision.unwrap_or(problem.settings.precision);
    if precision == spec::problem::Precision::F32 {
        spec::f32_range::check(problem, file)?;
    }
    Ok(())
}

/// [`load`]'s validated problem alone, with `solver.factorization` decided
/// (`auto` resolved to the factorisation the generated solver uses), as the
/// reference solver and the run-time instances want it.
pub fn load_problem(path: impl AsRef<Path>) -> Result<Problem, Error> {
    Ok(load(path, Options::default())?.problem)
}

/// [`parse`]'s validated problem alone (see [`load_problem`]).
pub fn parse_problem(text: &str, file: &str) -> Result<Problem, Error> {
    Ok(parse(text, file, Options::default())?.problem)
}

impl Accepted {
    /// The problem as described: `auto` resolved to the factorisation the
    /// description chose, so the reference solver uses the same.
    fn new(mut problem: Problem, program: Program) -> Accepted {
        problem.settings.factorization = program.factorization;
        problem.settings.precision = program.precision;
        problem.settings.fma = program.fma;
        Accepted { problem, program }
    }

    /// Emit under `name` instead of the spec's name (the Rust module and
    /// crate; C takes its prefix from [`c::Config`]).
    pub fn rename(&mut self, name: &str) -> Result<(), Error> {
        c::check_identifier(name).map_err(|e| Error::Usage(format!("prefix: {e}")))?;
        self.problem.name = name.to_string();
        self.program.name = name.to_string();
        Ok(())
    }

    /// The Rust module `pub mod <name> { ... }`; `source` names the spec in its header.
    pub fn rust_module(&self, source: &str) -> Result<String, Error> {
        crate::emit::rust::emit_module(&self.program, source)
    }

    /// A standalone crate: `Cargo.toml` (libm only) and `src/lib.rs` holding
    /// [`Accepted::rust_module`].
    pub fn rust_crate(&self, source: &str) -> Result<Vec<EmittedFile>, Error> {
        folder::rust_crate(&self.problem.name, source, &self.rust_module(source)?)
    }

    /// The C folder (header, source, build files, example on the documented
    /// default parameters, README).
    pub fn c_folder(&self, config: &c::Config) -> Result<Vec<EmittedFile>, Error> {
        let defaults = param_values(&self.problem, &default_params(&self.problem));
        c::emit(&self.program, &defaults, config)
    }

    /// [`Accepted::c_folder`], written into `dir` (created if missing).
    pub fn write_c_folder(
        &self,
        config: &c::Config,
        dir: &Path,
    ) -> Result<Vec<std::path::PathBuf>, Error> {
        write_files(&self.c_folder(config)?, dir)
    }
}

fn describe_error(
    problem: &Problem,
    file: &str,
    text: Option<&str>,
    e: describe::DescribeError,
) -> Error {
    match e {
        describe::DescribeError::Singular(s) => singular_error(problem, file, text, s),
        e @ describe::DescribeError::NoFixedPoint { .. } => Error::Internal(format!("{file}: {e}")),
    }
}

/// Where the user can make the zero pivot positive: the variable's entry of
/// one axis's weight (`cost.qf` for x(T) when it has its own terminal weight).
fn singular_error(problem: &Problem, file: &str, text: Option<&str>, singular: Singular) -> Error {
    let (key, index) = match variable(problem, &singular.variable) {
        Some(Var::State(i)) => {
            let terminal = singular.stage == problem.horizon && problem.qf != problem.q;
            let key = if terminal { "qf" } else { "q" };
            (key, Some(i % (problem.nx() / problem.axes)))
        }
        Some(Var::Input(j)) => ("r", Some(j % (problem.nu() / problem.axes))),
        None => ("q", None),
    };
    let field = match index {
        Some(i) => format!("cost.{key}[{i}]"),
        None => format!("cost.{key}"),
    };
    let line_col = text.and_then(|t| spec::lower::weight_location(t, key, index?));
    Error::Singular(SingularError {
        file: file.to_string(),
        field,
        line_col,
        singular,
    })
}

fn variable(problem: &Problem, name: &str) -> Option<Var> {
    if let Some(i) = problem.state_names.iter().position(|s| s == name) {
        return Some(Var::State(i));
    }
    problem
        .input_names
        .iter()
        .position(|s| s == name)
        .map(Var::Input)
}
